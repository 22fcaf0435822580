//! fsp-synth: synthetic ground truth: videos of a talking head with known FSP and pose, the accuracy
//! yardstick of the tracker.
//!
//! To avoid the "inverse crime" it shares none of the tracker's simplifications:
//! * the head is ICT-FaceKit's whole renderable mesh (21,451 vertices: face, back of the head,
//!   mouth socket, eye sockets, gums, tongue, teeth), not the 10,064-vertex tracking mesh;
//! * its shape is a blend of ICT expressions, including motion outside the model's 4-mode
//!   subspace (smile, left/right asymmetry, sideways mouth motion);
//! * it is textured with a real photograph (scikit-image's astronaut) by a frontal projection,
//!   lit by Lambert shading from each frame's own normals, with drifting light direction and
//!   intensity, rendered by the plain-CPU reference rasteriser, supersampled, over a non-flat
//!   background, with Gaussian pixel noise, quantised to 8 bits (and H.264 in the video).
//!
//! Truth: FSP = a_rest + pinv(Φ₄)(X_frame − X_rest) over the tracking model's vertices (through
//! `source_index`), X_rest = neutral + identity + mouthPress 0.15, kept within ±[`FSP_LIMIT`] σ;
//! pose = the pose used to render (model frame → camera frame, as the tracker's `Pose`).
//!
//! ```
//! use fsp_synth::{synthesize, SynthOptions};
//!
//! // Two small frames of a talking head, with the truth they were rendered from.
//! let opts = SynthOptions { frames: 2, width: 160, height: 128, ..SynthOptions::default() };
//! let mut frames = Vec::new();
//! let seq = synthesize(&opts, |f| {
//!     frames.push(f);
//!     Ok(())
//! })
//! .unwrap();
//! assert_eq!(seq.truth.len(), 2);
//! assert_eq!(frames[0].image.dimensions(), (160, 128));
//! ```

mod eval;
mod head;
mod motion;
mod plan;
mod render;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fsp_core::landmarks::{Landmarks, LandmarksError};
use fsp_core::{Camera, Pose, SpeechModel};
use image::RgbImage;

use fsp_io::track_file::{OutputError, CSV_COLUMNS};
use fsp_io::video::{VideoError, VideoWriter, VideoWriterOptions};
use fsp_io::write_atomic;

pub use eval::{compare_with_truth, TruthErrors};
pub use head::{
    astronaut, atlas, builtin_atlas, part_of, surface_point_on_head, write_builtin_head,
    Expression, Part, SynthHead, ASTRONAUT_LANDMARKS_JSON, ASTRONAUT_PNG, DEFAULT_HEAD_BYTES,
    EXPRESSIONS, GUMS_RGB, MOUTH_SOCKET_RGB, REST_PRESS, TEETH_RGB,
};
pub use motion::{rest_weights, trajectory, HeadMotion, LightState, SmoothNoise, Trajectory};
pub use plan::{FspProjector, SynthPlan, FSP_LIMIT, N_FSP};
pub use render::{background, project, render_frame, FrameStyle, AMBIENT, DIFFUSE};

/// What went wrong making a synthetic sequence.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error("synthetic head: {0}")]
    Head(String),
    #[error("synthetic sequence: {0}")]
    Options(String),
    #[error(transparent)]
    Render(#[from] fsp_render::RenderError),
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Landmarks(#[from] LandmarksError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("image {path}: {source}")]
    Image {
        path: PathBuf,
        source: image::ImageError,
    },
}

/// Settings of a synthetic sequence.
#[derive(Debug, Clone)]
pub struct SynthOptions {
    pub frames: usize,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// The head; None = [`SynthHead::builtin`] (identity 0, astronaut texture).
    pub head: Option<Arc<SynthHead>>,
    /// The texture atlas the head's uvs point into ([`atlas`] of its photo); None = the
    /// astronaut's ([`builtin_atlas`]).
    pub atlas: Option<Arc<image::RgbaImage>>,
    /// σ of the Gaussian pixel noise in [0, 1] units (default 2/255).
    pub noise: f64,
    pub seed: u64,
    /// Drift the light's direction and intensity over the sequence.
    pub lighting_change: bool,
    /// Samples per pixel along each axis (default 3).
    pub supersample: u32,
    /// Forehead-to-chin height as a fraction of the frame height at frame 0 (default 0.4).
    pub face_fraction: f64,
    /// Scale of the expression motion (1 = default, 0 = the rest shape throughout).
    pub motion: f64,
    /// Scale of the smile and sideways mouth motion, outside the model's subspace (1 = default).
    pub off_subspace: f64,
    /// Diagnostic: move only the model's vertices, by the truth's 4-mode shape (no motion
    /// outside the subspace; an "inverse crime" apart from the head, texture and renderer).
    pub in_subspace: bool,
    /// Diagnostic: false = no Lambert shading (each pixel the texture times the light's
    /// intensity), so the face's shading does not change with its shape, pose or the light's
    /// direction.
    pub lambert: bool,
    /// Scale of the head motion (1 = up to ±15° and a few cm, 0 = still at the frontal pose).
    pub head_motion: f64,
    /// Amplitudes of the head's rotations about x, y and z (pitch, yaw, roll; degrees, before
    /// `head_motion`'s scale; default 9, 13, 6).
    pub rotation_amplitude_deg: [f64; 3],
    /// Each head rotation is clamped to ± this (degrees; default 15).
    pub rotation_limit_deg: [f64; 3],
    /// Expressions added on top of the trajectory's (e.g. smiles and raised brows, which speech
    /// does not make), each with its weight on every frame; default none. They are not speech:
    /// the truth's FSP leave them out (those of the trajectory's shape alone), so that a track
    /// that reads a smile as a jaw or lip movement is wrong by as much. Frame 0's landmarks
    /// leave them out too.
    pub extra_expressions: Vec<ExtraExpression>,
}

/// An expression [`SynthOptions::extra_expressions`] adds to a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraExpression {
    /// What it is (for messages), e.g. ICT's `mouthSmile_L`.
    pub name: String,
    /// Its displacement of every head vertex (mm, model frame), at weight 1.
    pub delta: Arc<Vec<[f32; 3]>>,
    /// Its weight on each frame (one per frame).
    pub weights: Vec<f32>,
}

impl ExtraExpression {
    /// ICT expression `name` (e.g. `mouthSmile_L`) on `head`, weighted by `weights`.
    pub fn from_ict(
        ict: &fsp_core::ict::IctData,
        head: &SynthHead,
        name: &str,
        weights: Vec<f32>,
    ) -> Result<ExtraExpression, SynthError> {
        let d = ict
            .expressions
            .get(name)
            .ok_or_else(|| SynthError::Options(format!("ICT-FaceKit has no expression {name}")))?;
        let delta = d
            .iter()
            .take(head.n_vertices())
            .map(|p| p.map(|c| c as f32))
            .collect();
        Ok(ExtraExpression {
            name: name.to_string(),
            delta: Arc::new(delta),
            weights,
        })
    }
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            frames: 60,
            width: 360,
            height: 288,
            fps: 25.0,
            head: None,
            atlas: None,
            noise: 2.0 / 255.0,
            seed: 1,
            lighting_change: true,
            supersample: 3,
            face_fraction: 0.4,
            motion: 1.0,
            head_motion: 1.0,
            rotation_amplitude_deg: [9.0, 13.0, 6.0],
            rotation_limit_deg: [15.0; 3],
            off_subspace: 1.0,
            in_subspace: false,
            lambert: true,
            extra_expressions: Vec::new(),
        }
    }
}

impl SynthOptions {
    /// Checks sizes and ranges.
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |m: String| Err(SynthError::Options(m));
        if self.frames == 0 {
            return bad("frames must be at least 1".into());
        }
        if self.width < 16 || self.height < 16 {
            return bad(format!(
                "frame size {}x{} is below 16x16",
                self.width, self.height
            ));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad(format!("fps must be positive, got {}", self.fps));
        }
        if !(self.noise.is_finite() && (0.0..=0.5).contains(&self.noise)) {
            return bad(format!("noise σ must be in [0, 0.5], got {}", self.noise));
        }
        if !(1..=8).contains(&self.supersample) {
            return bad(format!(
                "supersample must be 1..=8, got {}",
                self.supersample
            ));
        }
        if !(self.face_fraction > 0.05 && self.face_fraction <= 1.0) {
            return bad(format!(
                "face_fraction must be in (0.05, 1], got {}",
                self.face_fraction
            ));
        }
        if !(self.motion >= 0.0 && self.head_motion >= 0.0 && self.off_subspace >= 0.0) {
            return bad("motion scales must be ≥ 0".into());
        }
        if !self
            .rotation_limit_deg
            .iter()
            .all(|l| *l > 0.0 && *l <= 90.0)
        {
            return bad(format!(
                "rotation limits must be in (0, 90] degrees, got {:?}",
                self.rotation_limit_deg
            ));
        }
        if !self
            .rotation_amplitude_deg
            .iter()
            .all(|a| *a >= 0.0 && a.is_finite())
        {
            return bad(format!(
                "rotation amplitudes must be finite and ≥ 0, got {:?}",
                self.rotation_amplitude_deg
            ));
        }
        let nv = self.head().n_vertices();
        for e in &self.extra_expressions {
            if e.weights.len() != self.frames || e.delta.len() != nv {
                return bad(format!(
                    "extra expression {}: {} weights for {} frames, {} displacements for {nv} \
                     head vertices",
                    e.name,
                    e.weights.len(),
                    self.frames,
                    e.delta.len()
                ));
            }
            if e.weights.iter().any(|w| !w.is_finite()) {
                return bad(format!(
                    "extra expression {}: a weight is not finite",
                    e.name
                ));
            }
        }
        Ok(())
    }

    /// The head these options use.
    pub fn head(&self) -> &SynthHead {
        match &self.head {
            Some(h) => h,
            None => SynthHead::builtin(),
        }
    }
}

/// The truth of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SynthTruth {
    pub frame: usize,
    pub time_s: f64,
    /// jaw_opening, lip_rounding, lip_closure, lip_raising (σ units).
    pub fsp: [f64; 4],
    /// The pose the head was rendered at.
    pub pose: Pose,
}

impl SynthTruth {
    /// Rotation in degrees.
    pub fn rotation_deg(&self) -> [f64; 3] {
        self.pose.rotation.map(f64::to_degrees)
    }
}

/// Columns of `truth.csv`: the first 12 columns of the tracker's CSV (frame … tz).
pub const TRUTH_COLUMNS: &[&str] = CSV_COLUMNS.split_at(12).0;

/// The CSV text of truth records (header [`TRUTH_COLUMNS`]).
pub fn truth_csv(truth: &[SynthTruth]) -> String {
    let rows = truth.iter().map(|t| {
        let r = t.rotation_deg();
        let p = t.pose.translation;
        let v = [
            t.time_s, t.fsp[0], t.fsp[1], t.fsp[2], t.fsp[3], r[0], r[1], r[2], p[0], p[1], p[2],
        ];
        std::iter::once(t.frame.to_string()).chain(v.map(|x| format!("{x}")))
    });
    fsp_io::csv_text::write_rows(TRUTH_COLUMNS, rows)
}

/// Parses [`truth_csv`]'s text.
pub fn parse_truth_csv(text: &str) -> Result<Vec<SynthTruth>, SynthError> {
    let rows = fsp_io::csv_text::read_rows(text)
        .map_err(|(line, e)| SynthError::Options(format!("truth CSV line {line}: {e}")))?;
    let mut rows = rows.into_iter();
    let header = rows.next().map(|(_, h)| h).unwrap_or_default();
    if header != TRUTH_COLUMNS {
        return Err(SynthError::Options(format!(
            "truth CSV header is {:?}, expected {}",
            header.join(","),
            TRUTH_COLUMNS.join(",")
        )));
    }
    let mut out = Vec::new();
    for (line, cells) in rows {
        let v: Vec<f64> = cells
            .iter()
            .map(|c| c.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| SynthError::Options(format!("truth CSV line {line}: {e}")))?;
        if v.len() != TRUTH_COLUMNS.len() {
            return Err(SynthError::Options(format!(
                "truth CSV line {line} has {} cells",
                v.len()
            )));
        }
        out.push(SynthTruth {
            frame: v[0] as usize,
            time_s: v[1],
            fsp: [v[2], v[3], v[4], v[5]],
            pose: Pose {
                rotation: [v[6], v[7], v[8]].map(f64::to_radians),
                translation: [v[9], v[10], v[11]],
            },
        });
    }
    Ok(out)
}

/// One rendered frame, handed to the sink of [`synthesize`].
#[derive(Debug, Clone)]
pub struct SynthFrame {
    pub index: usize,
    pub time_s: f64,
    pub image: RgbImage,
    pub truth: SynthTruth,
}

/// What [`synthesize`] returns besides the frames.
#[derive(Debug, Clone)]
pub struct SynthSequence {
    pub camera: Camera,
    pub truth: Vec<SynthTruth>,
    /// MediaPipe-468 landmarks of frame 0, projected from the head.
    pub landmarks0: Landmarks,
    /// Factor the expression motion was scaled by to keep the truth within ±[`FSP_LIMIT`].
    pub motion_scale: f64,
}

/// Renders the sequence of `opts` with the built-in tracking model's truth, handing each frame
/// to `sink` as soon as it is drawn (frames are not kept).
pub fn synthesize(
    opts: &SynthOptions,
    sink: impl FnMut(SynthFrame) -> Result<(), SynthError>,
) -> Result<SynthSequence, SynthError> {
    synthesize_with_model(opts, SpeechModel::builtin(), sink)
}

/// [`synthesize`] with the truth projected on `model`'s first four modes (its landmark tables
/// give frame 0's landmarks and the face size). The model must be cut from ICT's topology.
pub fn synthesize_with_model(
    opts: &SynthOptions,
    model: &SpeechModel,
    mut sink: impl FnMut(SynthFrame) -> Result<(), SynthError>,
) -> Result<SynthSequence, SynthError> {
    let head = opts.head();
    let plan = SynthPlan::new(head, model, opts)?;
    let landmarks0 = plan.landmarks(head, model, 0)?;
    let bg = background(opts.width, opts.height, opts.seed);
    let atlas_img: &image::RgbaImage = match &opts.atlas {
        Some(a) => a,
        None => builtin_atlas(),
    };
    if atlas_img.dimensions() != head.atlas_size {
        return Err(SynthError::Head(format!(
            "the head's uvs are for a {:?} atlas, the texture's is {:?}: make head and atlas from the same photo",
            head.atlas_size,
            atlas_img.dimensions()
        )));
    }
    let style = FrameStyle {
        camera: &plan.camera,
        triangles: &head.triangles,
        uv: &head.uv,
        atlas: atlas_img,
        background: &bg,
        supersample: opts.supersample,
        noise: opts.noise,
        lambert: opts.lambert,
    };
    for (k, truth) in plan.truth.iter().enumerate() {
        let mut shape = head.shape(&plan.trajectory.weights[k]);
        for e in &opts.extra_expressions {
            let w = e.weights[k];
            if w != 0.0 {
                for (p, d) in shape.iter_mut().zip(e.delta.iter()) {
                    for c in 0..3 {
                        p[c] += w * d[c];
                    }
                }
            }
        }
        if opts.in_subspace {
            // Diagnostic: the truth's own 4-mode shape on the model's vertices, the rest
            // shape elsewhere (no motion outside the subspace).
            shape = head.rest_shape();
            for (m, &hv) in model.source_index.iter().enumerate() {
                for (j, basis) in model.basis.iter().take(4).enumerate() {
                    let da = (truth.fsp[j] - f64::from(model.rest[j])) as f32;
                    for c in 0..3 {
                        shape[hv as usize][c] += da * basis[m][c];
                    }
                }
            }
        }
        let noise_seed = opts.seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (k as u64 + 1);
        let image = render_frame(
            &style,
            &shape,
            &truth.pose,
            &plan.trajectory.lights[k],
            noise_seed,
        )?;
        sink(SynthFrame {
            index: k,
            time_s: truth.time_s,
            image,
            truth: *truth,
        })?;
    }
    Ok(SynthSequence {
        camera: plan.camera,
        truth: plan.truth,
        landmarks0,
        motion_scale: plan.motion_scale,
    })
}

/// Writes `DIR/video.mp4`, `DIR/truth.csv`, `DIR/landmarks0.json` and, with `png_frames`,
/// `DIR/frames/frame_0001.png …` (1-based). Each file appears complete or not at all (the PNG
/// folder is written beside and renamed into place).
pub fn write_synth_dir(
    dir: &Path,
    opts: &SynthOptions,
    png_frames: bool,
) -> Result<SynthSequence, SynthError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SynthError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let video_opts = VideoWriterOptions {
        crf: 14,
        ..VideoWriterOptions::default()
    };
    let mut writer = VideoWriter::create(
        dir.join("video.mp4"),
        opts.width,
        opts.height,
        opts.fps,
        &video_opts,
    )?;
    let frames_tmp = if png_frames {
        Some(
            tempfile::Builder::new()
                .prefix(".fsp-synth-frames-")
                .tempdir_in(dir)
                .map_err(io(dir))?,
        )
    } else {
        None
    };
    let seq = synthesize(opts, |f| {
        writer.write_frame(&f.image)?;
        if let Some(tmp) = &frames_tmp {
            let path = tmp.path().join(format!("frame_{:04}.png", f.index + 1));
            f.image
                .save(&path)
                .map_err(|source| SynthError::Image { path, source })?;
        }
        Ok(())
    })?;
    writer.finish()?;
    write_atomic(&dir.join("truth.csv"), truth_csv(&seq.truth).as_bytes())?;
    write_atomic(
        &dir.join("landmarks0.json"),
        seq.landmarks0.to_json_string()?.as_bytes(),
    )?;
    if let Some(tmp) = frames_tmp {
        let target = dir.join("frames");
        if target.exists() {
            std::fs::remove_dir_all(&target).map_err(io(&target))?;
        }
        let tmp = tmp.keep();
        std::fs::rename(&tmp, &target).map_err(io(&target))?;
    }
    Ok(seq)
}
