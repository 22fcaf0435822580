//! The per-frame tracking loop (paper §4): coarse-to-fine LM on the photometric problem, starting
//! from the previous frame's solution, its head pose moved on by the last frame-to-frame change
//! ([`TrackerOptions::pose_prediction`]), with loss detection and restart from the last good one.
//!
//! Pyramid: level 0 is the coarsest; level `l` of `L` is the frame box-filtered by
//! `k = 2^(L−1−l)` (k × k blocks, the remainder cropped), seen by the camera with `fx, fy, cx, cy`
//! divided by k (pixel centres at `i + 0.5` map exactly). The default `L = 2` is half and full
//! resolution.
//!
//! A frame is marked lost ([`FrameResult::lost`]) when, at full resolution:
//! * the cost is not finite or the final point is infeasible;
//! * the model covers fewer than `min_pixel_fraction` (30 %) of the pixels it covered on the
//!   first tracked frame;
//! * an FSP is pinned at its ±3σ bound;
//! * more than `max_outside_fraction` (20 %) of the projected vertices lie outside the image;
//! * the cost (mean Geman–McClure ρ ∈ [0, 1)) exceeds `max_cost` (default 0.6: most covered
//!   pixels are then outliers, residuals beyond √σ).
//!
//! The next frame then starts from the last good solution ([`Tracker::reinit`] sets it from a
//! landmark fit).

use fsp_core::adapt::{adapt, AdaptError, Subject};
use fsp_core::camera::{Camera, Pose, N_PARAMS};
use fsp_core::SpeechModel;
use fsp_render::{GpuContext, RenderError, RobustParams};
use image::{RgbImage, RgbaImage};
use nalgebra::DVector;

use rayon::prelude::*;

use crate::illumination::{fit_gain, Normals};
use crate::lm::{minimize, Bounds, LmConfig, LmError};
use crate::multitex::Textures;
use crate::photometric::{
    cpu_render, params_of, pose_of, Backend, JacobianMode, LipContact, PhotometricProblem,
    Reference, ReferenceInfo, TexturedFace, N_FSP, PARAM_SCALES,
};
use fsp_io::FrameRecord;

/// FSP bound (σ units).
pub const FSP_BOUND: f64 = 3.0;

/// Which backend a tracker renders with.
#[derive(Debug)]
pub enum BackendChoice {
    Gpu(Box<GpuContext>),
    Cpu,
}

/// LM stops on a level when no parameter moves by more than this fraction of its scale
/// ([`PARAM_SCALES`]: 0.002 rad, 0.2 mm, 0.02 σ, well under the accuracy wanted), or when an
/// accepted step lowers the cost by less than [`COST_TOLERANCE`] of it. Measured on GRID
/// bbaf2n and bwbt8p and the `fsp demo` sequence against 1e-3 / 1e-6: LM iterations per frame
/// 18.8 → 6.5 on GRID (2.3× less time) with the same lip-landmark agreement with MediaPipe
/// (1.23 → 1.24 % of the eye distance on bbaf2n) and demo FSP errors within 0.05 σ.
pub const STEP_TOLERANCE: f64 = 0.2;
/// See [`STEP_TOLERANCE`].
pub const COST_TOLERANCE: f64 = 1e-3;

/// [`TrackerOptions::pose_prediction`]'s default. LM stops on a level within its tolerances of
/// the optimum, on the side it came from, so a search that starts at the previous pose lags a
/// turning head, and the lag leaks into the FSP; starting at the constant-velocity prediction
/// removes most of it and leaves LM less to do. The FSP are not predicted: at 25 frames/s the
/// lips reverse within a few frames (predicting them too lowered the labiodental AUC on GRID;
/// the README's tracking section has the figures).
pub const DEFAULT_POSE_PREDICTION: f64 = 1.0;

/// [`TrackerOptions::prior_rest_frames`]'s default: a_rest counts as one second of video at
/// 25 frames/s. The prior shrinks the FSP toward its centre: on the synthetic sequences
/// (`synth_eval`, ICT identities 0, 5, 11, analytic Jacobian) a line fitted to tracked against
/// true FSP has slopes of 0.48–0.85. A centre held at a_rest turns that into an offset toward
/// a_rest wherever a clip's FSP sit away from it; the moving centre lies nearer them. The mean
/// FSP RMSE over the three went 0.397 / 0.155 / 0.247 / 0.463 → 0.326 / 0.137 / 0.247 /
/// 0.337 σ and the worst rotation RMSE 0.53 → 0.44° (finite differences 0.53 → 0.46°), while
/// the GRID word AUCs moved by at most 0.016 and LatentSync still tracked all 250 frames
/// (`eval/run.sh`). The README's tracking section has the figures.
pub const DEFAULT_PRIOR_REST_FRAMES: f64 = 25.0;

/// [`TrackerOptions::lip_contact`]'s default (cost per mm² of lip penetration). Without it the
/// linear modes moved the lips through each other on 30 % of the frames of GRID s1 and
/// LatentSync, by up to 5.1 mm (the CSV's `lip_aperture_mm` < 0); at 0.1 that is 0.4 % of
/// frames, by at most 0.39 mm, while the word AUCs moved by at most 0.013 and the lip
/// landmarks' distance to MediaPipe's went 1.35 → 1.34 % of the eye distance (`eval/run.sh`;
/// the README's tracking section).
pub const DEFAULT_LIP_CONTACT: f64 = 0.1;

/// Tracker settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerOptions {
    pub jacobian: JacobianMode,
    /// Pyramid levels (≥ 1); 2 = half and full resolution.
    pub levels: usize,
    /// LM iterations per level.
    pub max_iterations: usize,
    /// Geman–McClure σ (squared colour units).
    pub robust_sigma: f32,
    /// Loss: cost above this.
    pub max_cost: f64,
    /// Loss: covered pixels below this fraction of the first frame's.
    pub min_pixel_fraction: f64,
    /// Loss: more than this fraction of the vertices projected outside the image.
    pub max_outside_fraction: f64,
    /// Weight β of the FSP prior β Σ (a − c)² added to the cost (mean Geman–McClure ρ per pixel).
    pub fsp_prior: f64,
    /// The prior's centre c: `(w a_rest + Σ a_t) / (w + n)` over the n frames this tracker has
    /// tracked (lost ones left out; [`Tracker::restart`] keeps them, so the blended pass of
    /// multi-texture tracking starts with the first pass's frames), with `w` this value (> 0, in
    /// frames). The centre thus starts at a_rest and moves to the clip's mean FSP as frames come
    /// in: a hierarchical prior whose centre is itself estimated, with a_rest as its prior worth
    /// `w` frames. `f64::INFINITY` keeps the centre at a_rest. See
    /// [`DEFAULT_PRIOR_REST_FRAMES`].
    pub prior_rest_frames: f64,
    /// Weight κ of the lips' non-penetration penalty κ min(0, gap − margin)² (gap in mm, the
    /// inner-lip midline gap; [`LipContact`]); 0 leaves it out. See [`DEFAULT_LIP_CONTACT`].
    pub lip_contact: f64,
    /// Working resolution: the finest pyramid level is the frame box-filtered by this factor
    /// (1 = full resolution). Large videos track as fast as small ones at a small cost in
    /// precision; see [`auto_downscale`].
    pub downscale: u32,
    /// Compensate global lighting changes before each level ([`crate::illumination`]).
    pub illumination: bool,
    /// With `illumination`: also the shading change from the model's normals (a face that turns
    /// or deforms under a fixed light, a light that swings; [`crate::illumination`]).
    pub shading: bool,
    /// Where each frame's search starts: the head pose at the previous frame's solution plus
    /// this fraction (0..=1) of its change between the two frames before (constant-velocity
    /// prediction), the FSP at the previous solution; 0 starts from the previous solution, as
    /// the paper does. Used only when those two frames were both tracked. See
    /// [`DEFAULT_POSE_PREDICTION`].
    pub pose_prediction: f64,
    /// One texture, or blended reference textures ([`crate::multitex`]); the two-pass
    /// schedule of the latter is run by the application layer (`fsp_app`), the tracker
    /// itself blends what
    /// [`Tracker::set_references`] gives it.
    pub textures: Textures,
}

impl Default for TrackerOptions {
    fn default() -> Self {
        TrackerOptions {
            jacobian: JacobianMode::Analytic,
            levels: 2,
            max_iterations: 10,
            robust_sigma: 0.01,
            max_cost: 0.6,
            min_pixel_fraction: 0.3,
            max_outside_fraction: 0.2,
            illumination: true,
            shading: true,
            downscale: 1,
            fsp_prior: 0.002,
            prior_rest_frames: DEFAULT_PRIOR_REST_FRAMES,
            lip_contact: DEFAULT_LIP_CONTACT,
            pose_prediction: DEFAULT_POSE_PREDICTION,
            textures: Textures::Single,
        }
    }
}

/// An option out of its range: the option's name (as Python spells it, `snake_case`; the
/// command line writes it `--kebab-case`) and what it must be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{name} {requirement}")]
pub struct OptionError {
    /// `levels`, `iterations`, `downscale`, `fsp_prior`, `prior_rest_frames`, `lip_contact`,
    /// `pose_prediction` or `robust_sigma`.
    pub name: &'static str,
    /// "must be 1..=6, got 9".
    pub requirement: String,
}

impl OptionError {
    fn new(name: &'static str, requirement: String) -> OptionError {
        OptionError { name, requirement }
    }

    /// The message with the option as the command line spells it: `--levels must be …`.
    pub fn for_cli(&self) -> String {
        format!("--{} {}", self.name.replace('_', "-"), self.requirement)
    }
}

impl TrackerOptions {
    /// Checks every value's range: the one check the command line and Python both call.
    pub fn validate(&self) -> Result<(), OptionError> {
        if !(1..=6).contains(&self.levels) {
            let got = self.levels;
            return Err(OptionError::new(
                "levels",
                format!("must be 1..=6, got {got}"),
            ));
        }
        if self.max_iterations == 0 {
            return Err(OptionError::new(
                "iterations",
                "must be at least 1, got 0".into(),
            ));
        }
        if !(1..=16).contains(&self.downscale) {
            let got = self.downscale;
            return Err(OptionError::new(
                "downscale",
                format!("must be 1..=16, got {got}"),
            ));
        }
        if !(self.fsp_prior >= 0.0 && self.fsp_prior.is_finite()) {
            let got = self.fsp_prior;
            let req = format!("must be a finite number ≥ 0, got {got}");
            return Err(OptionError::new("fsp_prior", req));
        }
        if self.prior_rest_frames.is_nan() || self.prior_rest_frames <= 0.0 {
            let got = self.prior_rest_frames;
            let req = format!("must be a number > 0 (or infinity), got {got}");
            return Err(OptionError::new("prior_rest_frames", req));
        }
        if !(self.lip_contact >= 0.0 && self.lip_contact.is_finite()) {
            let got = self.lip_contact;
            let req = format!("must be a finite number ≥ 0, got {got}");
            return Err(OptionError::new("lip_contact", req));
        }
        if !(0.0..=1.0).contains(&self.pose_prediction) {
            let got = self.pose_prediction;
            let req = format!("must be a number from 0 to 1, got {got}");
            return Err(OptionError::new("pose_prediction", req));
        }
        if !(self.robust_sigma > 0.0 && self.robust_sigma.is_finite()) {
            let got = self.robust_sigma;
            let req = format!("must be a finite number > 0, got {got}");
            return Err(OptionError::new("robust_sigma", req));
        }
        Ok(())
    }
}

/// Errors of the tracker (losing the face is not one: see [`FrameResult::lost`]).
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    #[error("render: {0}")]
    Render(#[from] RenderError),
    #[error("solver: {0}")]
    Lm(#[from] LmError),
    #[error("frame is {got:?}, the camera expects {expected:?}")]
    FrameSize {
        got: (u32, u32),
        expected: (u32, u32),
    },
    #[error("invalid option {0}")]
    Option(&'static str),
    #[error("invalid option: {0}")]
    OptionRange(#[from] OptionError),
}

/// Outcome of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameResult {
    pub fsp: [f64; N_FSP],
    pub pose: Pose,
    /// E at full resolution (eq. 9), with the FSP prior and the lip-contact penalty.
    pub cost: f64,
    /// LM iterations over all levels.
    pub iterations: usize,
    /// Covered pixels at full resolution.
    pub pixels: u64,
    /// The LM met a convergence test at the last level.
    pub converged: bool,
    pub lost: bool,
}

impl FrameResult {
    /// The CSV row: rotations in degrees, measures from `model.measures(mean, fsp)`; a lost
    /// frame is [`FrameRecord::lost`].
    pub fn to_record(
        &self,
        model: &SpeechModel,
        mean: &[[f32; 3]],
        frame: usize,
        time_s: f64,
    ) -> FrameRecord {
        if self.lost {
            return FrameRecord::lost(frame, time_s);
        }
        let m = model.measures(mean, &self.fsp);
        let [rx, ry, rz] = self.pose.rotation.map(f64::to_degrees);
        let [tx, ty, tz] = self.pose.translation;
        FrameRecord {
            frame,
            time_s,
            jaw_opening: self.fsp[0],
            lip_rounding: self.fsp[1],
            lip_closure: self.fsp[2],
            lip_raising: self.fsp[3],
            rot_x_deg: rx,
            rot_y_deg: ry,
            rot_z_deg: rz,
            tx,
            ty,
            tz,
            cost: self.cost,
            iterations: self.iterations as u32,
            pixels: self.pixels,
            converged: self.converged,
            lip_aperture_mm: m.lip_aperture_mm,
            lip_width_mm: m.lip_width_mm,
            lip_protrusion_mm: m.lip_protrusion_mm,
            jaw_drop_mm: m.jaw_drop_mm,
        }
    }
}

/// The working-resolution factor for a `width`×`height` video: `max(w, h) / 640` rounded down,
/// at least 1 (1080p → 3, 720p → 2, GRID's 360×288 → 1).
pub fn auto_downscale(width: u32, height: u32) -> u32 {
    (width.max(height) / 640).clamp(1, 16)
}

/// Box-filter downsampling by `k` (k × k blocks, remainder cropped, each channel the rounded
/// mean) to RGBA with alpha 255; `k = 1` converts. Output rows in parallel. Summing each output
/// row's k source rows column by column first, and converting `k = 1` without sums, took
/// (medians of 200, 2 cores) 50 against 310 µs at k = 1 and 88 against 110 µs at k = 2 on a
/// 360×288 frame, 1.02 against 1.33 ms at k = 3 and 0.51 against 0.79 ms at k = 6 on a
/// 1080×1920 one, with the same pixels.
pub fn downsample(img: &RgbImage, k: u32) -> RgbaImage {
    let k = k.max(1);
    let (w, h) = (img.width() / k, img.height() / k);
    let (kk, n) = (k as usize, k * k);
    let src = img.as_raw();
    let stride = 3 * img.width() as usize;
    // The source bytes of a row that whole blocks cover.
    let wide = 3 * kk * w as usize;
    let mut out = RgbaImage::new(w, h);
    if w == 0 {
        return out;
    }
    if kk == 1 {
        out.par_chunks_mut(4 * w as usize)
            .zip(src.par_chunks(stride))
            .for_each(|(row, line)| {
                for (px, p) in row.chunks_exact_mut(4).zip(line.chunks_exact(3)) {
                    px.copy_from_slice(&[p[0], p[1], p[2], 255]);
                }
            });
        return out;
    }
    // Per output row: the k source rows summed column by column (contiguous adds), then each
    // block's k columns.
    out.par_chunks_mut(4 * w as usize)
        .enumerate()
        .for_each_init(
            || vec![0u32; wide],
            |col, (y, row)| {
                col.fill(0);
                for dy in 0..kk {
                    let line = &src[(y * kk + dy) * stride..][..wide];
                    for (c, &v) in col.iter_mut().zip(line) {
                        *c += u32::from(v);
                    }
                }
                for (px, block) in row.chunks_exact_mut(4).zip(col.chunks_exact(3 * kk)) {
                    let mut s = [0u32; 3];
                    for p in block.chunks_exact(3) {
                        for c in 0..3 {
                            s[c] += p[c];
                        }
                    }
                    let m = s.map(|v| ((v + n / 2) / n) as u8);
                    px.copy_from_slice(&[m[0], m[1], m[2], 255]);
                }
            },
        );
    out
}

/// The camera of a frame downsampled by `k`.
pub fn scaled_camera(camera: &Camera, k: u32) -> Camera {
    let s = f64::from(k);
    Camera {
        fx: camera.fx / s,
        fy: camera.fy / s,
        cx: camera.cx / s,
        cy: camera.cy / s,
        width: camera.width / k,
        height: camera.height / k,
    }
}

/// Adapts `model` to landmarks synthesised by projecting its mediapipe points (rest shape) at
/// `pose`: a subject for synthetic tests and benchmarks.
pub fn synthetic_subject(
    model: &SpeechModel,
    camera: &Camera,
    pose: &Pose,
) -> Result<Subject, AdaptError> {
    let map = model
        .landmark_map("mediapipe468")
        .ok_or_else(|| AdaptError::UnknownScheme("mediapipe468".into()))?;
    let rest = model.rest_shape();
    let pts: Vec<[f64; 2]> = map[..468]
        .iter()
        .map(|sp| match sp {
            Some(sp) => pose.project(camera, model.surface_point(&rest, sp).map(f64::from)),
            None => [f64::NAN; 2],
        })
        .collect();
    // Unmapped points are ignored by adapt only if mapped ones are finite; replace NaN by 0.
    let pts: Vec<[f64; 2]> = pts
        .into_iter()
        .map(|q| if q[0].is_finite() { q } else { [0.0, 0.0] })
        .collect();
    adapt(model, "mediapipe468", &pts, camera)
}

/// Camera-frame vertex normals of `face` at parameters `p`.
fn camera_normals(face: &TexturedFace, p: &[f64]) -> Vec<[f32; 3]> {
    let x = face.shape(&p[6..]);
    let pose = pose_of(p);
    let r = pose.rotation_matrix();
    let t = pose.translation;
    // On one thread: splitting this and `vertex_normals` across the cores (as the photometric
    // problem's per-vertex work is) changed the frame time by less than the machine's noise
    // (11.3–12.6 against 11.6–13.7 ms, six alternating runs), so it is not done.
    let cam: Vec<[f32; 3]> = x
        .iter()
        .map(|v| {
            let v = v.map(f64::from);
            std::array::from_fn(|i| {
                (r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2] + t[i]) as f32
            })
        })
        .collect();
    fsp_render::images::vertex_normals(&cam, &face.triangles)
}

/// Σ_k w_k n_k per vertex.
fn blend_normals(normals: &[Vec<[f32; 3]>], weights: &[f32]) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; normals.first().map_or(0, Vec::len)];
    for (n, &w) in normals.iter().zip(weights) {
        for (o, v) in out.iter_mut().zip(n) {
            for c in 0..3 {
                o[c] += w * v[c];
            }
        }
    }
    out
}

/// The photometric tracker of one subject.
#[derive(Debug)]
pub struct Tracker {
    face: TexturedFace,
    camera: Camera,
    backend: Backend,
    options: TrackerOptions,
    config: Vec<LmConfig>,
    /// Start of the next frame.
    current: [f64; N_PARAMS],
    /// Last good solution.
    good: [f64; N_PARAMS],
    /// The pose (rotation, translation) of `good` minus that of the frame before, when both
    /// frames were tracked.
    velocity: Option<[f64; 6]>,
    /// Whether the last frame was tracked (not lost, not restarted since).
    tracked_last: bool,
    first_pixels: Option<u64>,
    /// The model's rest FSP (centre of the prior).
    rest: [f64; N_FSP],
    /// Sum and number of the FSP of the frames tracked so far (the prior's centre).
    fsp_sum: [f64; N_FSP],
    fsp_n: f64,
    /// Where tracking starts (the subject's pose, `a_rest`).
    start: [f64; N_PARAMS],
    /// Camera-frame vertex normals at `start`, where the texture was taken.
    normals0: Vec<[f32; 3]>,
    /// The same for each reference texture, at its own alignment (multi-texture tracking).
    reference_normals: Vec<Vec<[f32; 3]>>,
    /// The lips' non-penetration penalty ([`TrackerOptions::lip_contact`]), when on.
    lip_contact: Option<LipContact>,
}

impl Tracker {
    /// A tracker for `subject` (adapted from `model` on `texture`) in a video seen by `camera`,
    /// starting from the subject's pose and `a_rest`.
    pub fn new(
        model: &SpeechModel,
        subject: &Subject,
        texture: &RgbImage,
        camera: Camera,
        backend: BackendChoice,
        options: TrackerOptions,
    ) -> Result<Tracker, TrackError> {
        options.validate()?;
        let tex = image::DynamicImage::ImageRgb8(texture.clone()).to_rgba8();
        let face = TexturedFace::new(model, subject, &tex);
        let backend = match backend {
            BackendChoice::Gpu(ctx) => Backend::gpu(*ctx, &face)?,
            BackendChoice::Cpu => Backend::cpu(),
        };
        let mut lo = DVector::from_element(N_PARAMS, f64::NEG_INFINITY);
        let mut hi = DVector::from_element(N_PARAMS, f64::INFINITY);
        for i in 6..N_PARAMS {
            lo[i] = -FSP_BOUND;
            hi[i] = FSP_BOUND;
        }
        let lm = LmConfig::default()
            .with_max_iterations(options.max_iterations.max(1))?
            .with_scales(DVector::from_row_slice(&PARAM_SCALES))?
            .with_gradient_tolerance(1e-7)?
            .with_step_tolerance(STEP_TOLERANCE)?
            .with_cost_tolerance(COST_TOLERANCE)?
            .with_bounds(Bounds::new(lo, hi)?);
        let mut fsp = [0.0; N_FSP];
        for (f, r) in fsp.iter_mut().zip(&model.rest) {
            *f = f64::from(*r);
        }
        let start = params_of(&subject.pose, &fsp);
        let normals0 = camera_normals(&face, &start);
        let lip_contact =
            (options.lip_contact > 0.0).then(|| LipContact::new(options.lip_contact, &model.lips));
        Ok(Tracker {
            normals0,
            reference_normals: Vec::new(),
            lip_contact,
            face,
            camera,
            backend,
            config: vec![lm; options.levels],
            options,
            current: start,
            good: start,
            velocity: None,
            tracked_last: false,
            first_pixels: None,
            rest: fsp,
            fsp_sum: [0.0; N_FSP],
            fsp_n: 0.0,
            start,
        })
    }

    /// The textured mesh (μ_new, modes, padded texture).
    pub fn face(&self) -> &TexturedFace {
        &self.face
    }

    pub fn backend(&self) -> &Backend {
        &self.backend
    }

    pub fn options(&self) -> &TrackerOptions {
        &self.options
    }

    /// Parameters the next frame starts from.
    pub fn params(&self) -> [f64; N_PARAMS] {
        self.current
    }

    /// Blend `references` from now on (empty: back to the single texture); uploads them to the
    /// GPU backend. All references must have the same texture size.
    pub fn set_references(&mut self, references: Vec<Reference>) -> Result<(), TrackError> {
        if references.len() > fsp_render::MAX_TEXTURES
            || references
                .iter()
                .any(|r| r.texture.dimensions() != references[0].texture.dimensions())
        {
            return Err(TrackError::Option(
                "references (at most 6, all of one texture size)",
            ));
        }
        let start_pose = pose_of(&self.start);
        self.reference_normals = references
            .iter()
            .map(|r| {
                camera_normals(
                    &self.face,
                    &params_of(&r.pose.unwrap_or(start_pose), &r.fsp),
                )
            })
            .collect();
        self.face.references = references;
        self.backend.set_face(&self.face)?;
        Ok(())
    }

    /// The blended pass of multi-texture tracking: blends `references` and goes back to the
    /// start of the clip (`initial`, else the state of [`Tracker::new`]), keeping the first
    /// pass's frames in the FSP prior's centre. Returns what a track records of the references.
    pub fn start_blended_pass(
        &mut self,
        references: Vec<Reference>,
        initial: Option<(Pose, [f64; N_FSP])>,
    ) -> Result<Vec<ReferenceInfo>, TrackError> {
        let infos = references.iter().map(Reference::info).collect();
        self.set_references(references)?;
        self.restart();
        if let Some((pose, fsp)) = initial {
            self.reinit(pose, fsp);
        }
        Ok(infos)
    }

    /// Back to the state of [`Tracker::new`]: the start pose and FSP, no frame seen yet. The
    /// FSP prior's centre keeps the frames tracked before ([`TrackerOptions::prior_rest_frames`]).
    pub fn restart(&mut self) {
        self.current = self.start;
        self.good = self.start;
        self.velocity = None;
        self.tracked_last = false;
        self.first_pixels = None;
    }

    /// The FSP prior's centre ([`TrackerOptions::prior_rest_frames`]).
    fn prior_centre(&self) -> [f64; N_FSP] {
        let w = self.options.prior_rest_frames;
        if w.is_infinite() || self.fsp_n == 0.0 {
            return self.rest;
        }
        std::array::from_fn(|k| (w * self.rest[k] + self.fsp_sum[k]) / (w + self.fsp_n))
    }

    /// Restart from `pose` and `fsp` (e.g. a landmark fit), which become the last good solution.
    pub fn reinit(&mut self, pose: Pose, fsp: [f64; N_FSP]) {
        self.current = params_of(&pose, &fsp);
        self.good = self.current;
        self.velocity = None;
        self.tracked_last = false;
    }

    /// Track one frame (the camera's size) from the previous solution (the pose predicted,
    /// [`TrackerOptions::pose_prediction`]).
    ///
    /// Called from outside rayon's pool, the whole step runs on one of its workers: the
    /// renderer's, the reduction's and the gain fit's parallel loops (several in each LM
    /// evaluation) then fork inside the pool instead of each being injected from this thread
    /// and waited for (a futex wake-up and wait each). Measured on the tracking sequence at
    /// 360×288 (2 cores): 12.3–13.4 against 13.7–15.7 ms a frame, six alternating runs.
    pub fn step(&mut self, frame: &RgbImage) -> Result<FrameResult, TrackError> {
        if rayon::current_thread_index().is_none() {
            return rayon::scope(|_| self.step_in_pool(frame));
        }
        self.step_in_pool(frame)
    }

    fn step_in_pool(&mut self, frame: &RgbImage) -> Result<FrameResult, TrackError> {
        let expected = (self.camera.width, self.camera.height);
        if frame.dimensions() != expected {
            return Err(TrackError::FrameSize {
                got: frame.dimensions(),
                expected,
            });
        }
        let robust = RobustParams {
            sigma: self.options.robust_sigma,
        };
        let mut p = DVector::from_row_slice(&self.start_of_search());
        let mut iterations = 0;
        let mut converged = false;
        let mut cost = f64::NAN;
        let mut pixels = 0;
        let mut infeasible = false;
        let levels = self.options.levels;
        let centre = self.prior_centre();
        for level in 0..levels {
            let k = self.options.downscale.max(1) << (levels - 1 - level);
            let mut img = downsample(frame, k);
            let cam = scaled_camera(&self.camera, k);
            if self.options.illumination {
                let sigma = f64::from(self.options.robust_sigma);
                // The face at the current parameters (by the CPU renderer on either backend);
                // on the CPU backend that render also serves the LM's first evaluation.
                let positions = self.face.screen_positions(&cam, p.as_slice());
                let weights = self.face.blend_weights(&p.as_slice()[6..]);
                let out = positions
                    .as_ref()
                    .and_then(|pos| cpu_render(&self.face, pos, &weights, img.dimensions()).ok());
                if let (Some(positions), Some(out)) = (positions, out) {
                    // The texture's own normals: the adaptation frame's, or the references'
                    // blended with the textures' weights; both only with the shading terms.
                    let shading = self.options.shading.then(|| {
                        let adaptation = (!self.reference_normals.is_empty())
                            .then(|| blend_normals(&self.reference_normals, &weights));
                        (camera_normals(&self.face, p.as_slice()), adaptation)
                    });
                    let normals = shading.as_ref().map(|(current, blended)| Normals {
                        triangles: &self.face.triangles,
                        current,
                        adaptation: blended.as_deref().unwrap_or(&self.normals0),
                    });
                    if let Some(g) = fit_gain(&out, &img, sigma, normals) {
                        img = g.apply_inverse(&img);
                    }
                    self.backend
                        .prime(positions, weights, img.dimensions(), out);
                }
            }
            self.backend.set_frame(&img)?;
            let mut problem = PhotometricProblem::new(
                &self.face,
                cam,
                &mut self.backend,
                self.options.jacobian,
                robust,
            )
            .with_prior(self.options.fsp_prior, centre)
            .with_lip_contact(self.lip_contact.as_ref());
            let report = minimize(&mut problem, &p, &self.config[level])?;
            iterations += report.iterations;
            p = report.params.clone();
            if level + 1 == levels {
                converged = report.termination.converged();
                cost = report.final_cost;
                pixels = problem.stats.best_pixels;
                infeasible = problem.stats.best_cost.is_none();
            }
        }
        let ps: [f64; N_PARAMS] = std::array::from_fn(|i| p[i]);
        let lost = infeasible || !cost.is_finite() || self.is_lost(&ps, pixels, cost);
        if lost {
            self.current = self.good;
            self.velocity = None;
            self.tracked_last = false;
        } else {
            self.first_pixels.get_or_insert(pixels);
            // The pose's change (the first six parameters: rotation, translation).
            self.velocity = self
                .tracked_last
                .then(|| std::array::from_fn(|i| ps[i] - self.good[i]));
            self.tracked_last = true;
            self.current = ps;
            self.good = ps;
            for k in 0..N_FSP {
                self.fsp_sum[k] += ps[6 + k];
            }
            self.fsp_n += 1.0;
        }
        Ok(FrameResult {
            fsp: std::array::from_fn(|i| ps[6 + i]),
            pose: pose_of(&ps),
            cost,
            iterations,
            pixels,
            converged,
            lost,
        })
    }

    /// Where the next frame's search starts ([`TrackerOptions::pose_prediction`]).
    fn start_of_search(&self) -> [f64; N_PARAMS] {
        let mut p = self.current;
        if let Some(v) = self.velocity {
            for (pi, vi) in p.iter_mut().zip(v) {
                *pi += self.options.pose_prediction * vi;
            }
        }
        p
    }

    fn is_lost(&self, p: &[f64; N_PARAMS], pixels: u64, cost: f64) -> bool {
        if let Some(first) = self.first_pixels {
            if (pixels as f64) < self.options.min_pixel_fraction * first as f64 {
                return true;
            }
        }
        if p[6..].iter().any(|a| a.abs() >= FSP_BOUND - 1e-6) {
            return true;
        }
        if cost > self.options.max_cost {
            return true;
        }
        let Some(pos) = self.face.screen_positions(&self.camera, p) else {
            return true;
        };
        let (w, h) = (self.camera.width as f32, self.camera.height as f32);
        let outside = pos
            .iter()
            .filter(|q| !(q[0] >= 0.0 && q[0] < w && q[1] >= 0.0 && q[1] < h))
            .count();
        outside as f64 > self.options.max_outside_fraction * pos.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`downsample`] against the plain definition, on odd sizes (remainders cropped).
    #[test]
    fn downsample_is_the_rounded_block_mean() {
        let img = RgbImage::from_fn(37, 23, |x, y| {
            image::Rgb([
                (x * 7 + y * 3) as u8,
                (x * y % 251) as u8,
                (200 - x - y) as u8,
            ])
        });
        for k in 1..=4u32 {
            let out = downsample(&img, k);
            assert_eq!(out.dimensions(), (37 / k, 23 / k));
            for (x, y, p) in out.enumerate_pixels() {
                for c in 0..3 {
                    let mut s = 0u32;
                    for dy in 0..k {
                        for dx in 0..k {
                            s += u32::from(img.get_pixel(x * k + dx, y * k + dy).0[c]);
                        }
                    }
                    let n = k * k;
                    assert_eq!(u32::from(p.0[c]), (s + n / 2) / n, "k {k}, ({x}, {y})");
                }
                assert_eq!(p.0[3], 255);
            }
        }
    }
}
