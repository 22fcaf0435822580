//! `fsp track`, `fsp adapt`, `fsp fit`.
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use fsp_app::job::{adapt_on_first_face, TrackJob, TrackOutcome};
use fsp_app::pipeline::{
    adapt_on_frame, camera_for, check_landmark_size, fit_points, landmarks_at, BackendKind,
    Progress,
};
use fsp_core::landmarks::Landmarks;
use fsp_core::SpeechModel;
use fsp_io::check_writable;
use fsp_io::video::VideoSource;
use fsp_track::multitex::Textures;
use fsp_track::photometric::JacobianMode;
use fsp_track::tracker::{ExpressionTracking, TrackerOptions};
use serde_json::json;

/// How the Jacobian of the photometric residuals is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum JacobianArg {
    /// Image gradient × projection Jacobians: one render per iteration.
    Analytic,
    /// The paper's finite differences: 11 renders per iteration.
    Fd,
}

/// Which renderer tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// A hardware GPU through wgpu when there is one, else the CPU renderer.
    Auto,
    /// wgpu on any adapter, software (lavapipe) included; fails when there is none.
    Gpu,
    /// The CPU reference renderer.
    Cpu,
}

impl From<BackendKind> for BackendArg {
    fn from(b: BackendKind) -> BackendArg {
        match b {
            BackendKind::Auto => BackendArg::Auto,
            BackendKind::Gpu => BackendArg::Gpu,
            BackendKind::Cpu => BackendArg::Cpu,
        }
    }
}

impl From<BackendArg> for BackendKind {
    fn from(b: BackendArg) -> BackendKind {
        match b {
            BackendArg::Auto => BackendKind::Auto,
            BackendArg::Gpu => BackendKind::Gpu,
            BackendArg::Cpu => BackendKind::Cpu,
        }
    }
}

/// How each frame is fitted: the options `fsp track` and `fsp batch` share.
#[derive(Debug, Clone, Args)]
pub struct TuningArgs {
    /// Jacobian of the photometric residuals.
    #[arg(long, value_enum, default_value_t = JacobianArg::Analytic)]
    pub jacobian: JacobianArg,
    /// Pyramid levels (1 = full resolution only).
    #[arg(long, value_name = "L", default_value_t = TrackerOptions::default().levels)]
    pub levels: usize,
    /// Levenberg–Marquardt iterations per pyramid level.
    #[arg(long, value_name = "N", default_value_t = TrackerOptions::default().max_iterations)]
    pub iterations: usize,
    /// Track at 1/K of the video's resolution (default: max(width, height) / 640, at least 1).
    #[arg(long, value_name = "K")]
    pub downscale: Option<u32>,
    /// Weight of the Gaussian FSP prior β Σ (a − c)² added to the photometric cost (0 = bounds
    /// only; c: see --prior-rest-frames).
    #[arg(long, value_name = "BETA", allow_negative_numbers = true,
        default_value_t = TrackerOptions::default().fsp_prior)]
    pub fsp_prior: f64,
    /// The FSP prior's centre starts at a_rest and moves to the mean FSP of the frames tracked
    /// so far, a_rest counting as this many frames; `inf` keeps it at a_rest.
    #[arg(long, value_name = "W", allow_negative_numbers = true,
        default_value_t = TrackerOptions::default().prior_rest_frames)]
    pub prior_rest_frames: f64,
    /// Weight of the lips' non-penetration penalty κ min(0, gap − 0.05 mm)² (gap: the inner-lip
    /// midline gap, the CSV's lip_aperture_mm; 0 = off, the lips may then pass through each
    /// other).
    #[arg(long, value_name = "KAPPA", allow_negative_numbers = true,
        default_value_t = TrackerOptions::default().lip_contact)]
    pub lip_contact: f64,
    /// Start each frame's search with the head pose at the previous solution plus this fraction
    /// of its last frame-to-frame change (constant-velocity prediction; the FSP at the previous
    /// solution; 0 = the whole previous solution, as the paper; 0..=1).
    #[arg(long, value_name = "F", allow_negative_numbers = true,
        default_value_t = TrackerOptions::default().pose_prediction)]
    pub pose_prediction: f64,
    /// Flag a frame `low_confidence` when more than this share of the mouth is outside the
    /// image or unmatched by the model (robust-error outliers: a hand or a microphone over it,
    /// a broad smile); 0..=1, 1 never flags.
    #[arg(long, value_name = "SHARE", allow_negative_numbers = true,
        default_value_t = TrackerOptions::default().max_mouth_outliers)]
    pub max_mouth_outliers: f64,
    /// Weight of the landmark term: the model's lips drawn towards those of fsp's Face
    /// Landmarker network (MediaPipe's, embedded) on every frame, beside the photometric error;
    /// 0 tracks on the photometric error alone, as the paper does (≥ 0).
    #[arg(long, value_name = "W", allow_negative_numbers = true,
        default_value_t = TrackerOptions::default().landmark_weight)]
    pub landmark_weight: f64,
    /// The expressions that are not speech (smile, frown, cheek_raise, eye_closure,
    /// brow_raise, brow_lower, mouth_left, smile_left), tracked from the landmarks of each frame
    /// so that they move the mesh instead of the FSP and the head pose; their weights are the
    /// CSV's last eight columns.
    /// `auto`, the default, tracks a clip with them on every frame when an expression other
    /// than frown and cheek_raise (which speech itself moves) holds at 0.4 or more for 12
    /// frames in a row somewhere in it (none of GRID's neutral clips does: the clip is then
    /// tracked again from its first frame, and otherwise without them, the columns empty);
    /// `on` tracks them always, `off` never.
    #[arg(long, value_name = "off|auto|on", default_value = "auto",
        value_parser = ExpressionTracking::parse, action = clap::ArgAction::Set)]
    pub expressions: ExpressionTracking,
    /// Leave the normal (shading) terms out of the gain fit: only g₀ + g₁u + g₂v absorbs
    /// lighting changes (how fsp tracked before they were added).
    #[arg(long)]
    pub no_shading: bool,
}

impl Default for TuningArgs {
    fn default() -> TuningArgs {
        let t = TrackerOptions::default();
        TuningArgs {
            jacobian: JacobianArg::Analytic,
            levels: t.levels,
            iterations: t.max_iterations,
            downscale: None,
            fsp_prior: t.fsp_prior,
            prior_rest_frames: t.prior_rest_frames,
            lip_contact: t.lip_contact,
            pose_prediction: t.pose_prediction,
            max_mouth_outliers: t.max_mouth_outliers,
            landmark_weight: t.landmark_weight,
            expressions: t.expressions,
            no_shading: !t.shading,
        }
    }
}

impl TuningArgs {
    /// Checks every value's range, naming the option and the range it must be in
    /// ([`TrackerOptions::validate`], the check Python makes too).
    pub fn check(&self) -> Result<()> {
        let mut o = self.options(&Textures::Single);
        o.downscale = self.downscale.unwrap_or(1);
        o.validate().map_err(|e| anyhow::anyhow!(e.for_cli()))
    }

    /// The tracker's options with appearance `textures` (the downscale is the job's choice:
    /// `--downscale`, else `auto_downscale` of the video's size).
    pub fn options(&self, textures: &Textures) -> TrackerOptions {
        TrackerOptions {
            jacobian: match self.jacobian {
                JacobianArg::Analytic => JacobianMode::Analytic,
                JacobianArg::Fd => JacobianMode::FiniteDifference,
            },
            levels: self.levels,
            max_iterations: self.iterations,
            fsp_prior: self.fsp_prior,
            prior_rest_frames: self.prior_rest_frames,
            lip_contact: self.lip_contact,
            pose_prediction: self.pose_prediction,
            max_mouth_outliers: self.max_mouth_outliers,
            landmark_weight: self.landmark_weight,
            expressions: self.expressions,
            textures: textures.clone(),
            shading: !self.no_shading,
            ..TrackerOptions::default()
        }
    }
}

/// `fsp track`.
#[derive(Debug, Args)]
pub struct TrackArgs {
    /// A video file ffmpeg reads (.mpg, .mp4, .mov, .avi, ...), a folder of numbered images,
    /// or one image.
    pub video: PathBuf,
    /// Landmarks JSON (one image or per frame) to adapt the subject on `--adapt-frame`
    /// (`fsp landmarks` makes one). Per-frame landmarks also re-initialise the tracker after a
    /// lost frame. Without this and --subject, fsp finds the face itself on the first frame
    /// that shows one, and again after a lost frame.
    #[arg(long, value_name = "L.json")]
    pub landmarks: Option<PathBuf>,
    /// A subject saved by `fsp adapt` (same speaker). With `--landmarks` too, it is re-posed and
    /// re-textured on this clip's adaptation frame, keeping its shape.
    #[arg(long, value_name = "S.json")]
    pub subject: Option<PathBuf>,
    /// With --subject and without --landmarks: find the face on the adaptation frame and
    /// re-pose and re-texture the subject there, keeping its shape (clips of one speaker
    /// recorded apart). Without it the clip starts from the subject's saved pose and texture.
    #[arg(long, requires = "subject")]
    pub repose: bool,
    /// Frame to adapt on (default: the first tracked frame, `--start`).
    #[arg(long, value_name = "N")]
    pub adapt_frame: Option<usize>,
    /// When fsp finds the face itself and there are several: 0 = the largest, 1 = the next, ...
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub face: usize,
    /// Per-frame results as CSV.
    #[arg(long, value_name = "FILE", default_value = "track.csv")]
    pub out: PathBuf,
    /// Per-frame results and metadata as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Renderer.
    #[arg(long, value_enum, default_value_t = BackendArg::Auto)]
    pub backend: BackendArg,
    /// Focal length in pixels (default: max(width, height), about a 53° field of view).
    #[arg(long, value_name = "PX")]
    pub focal: Option<f64>,
    /// First frame to track (inclusive).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub start: usize,
    /// Frame to stop before (exclusive; default: the end).
    #[arg(long, value_name = "N")]
    pub end: Option<usize>,
    #[command(flatten)]
    pub tuning: TuningArgs,
    /// Appearance: `single` (the adaptation frame's texture), `auto` (paper §5: a first pass,
    /// then the frames closest to the rest position, [a], [i], [u], [p] and [f] are blended),
    /// or chosen frames as FRAME:VISEME pairs, e.g. `0:rest,31:a,52:u` (visemes rest, a, i,
    /// u, p, f). Blending tracks the clip twice.
    #[arg(long, value_name = "SPEC", default_value = "single")]
    pub textures: Textures,
    /// No progress bar or summary.
    #[arg(long, short)]
    pub quiet: bool,
}

impl TrackArgs {
    /// `fsp track VIDEO --out OUT --json JSON --quiet` with every other option at its default.
    pub(crate) fn defaults(video: PathBuf, out: PathBuf, json: PathBuf) -> TrackArgs {
        TrackArgs {
            video,
            landmarks: None,
            subject: None,
            repose: false,
            adapt_frame: None,
            face: 0,
            out,
            json: Some(json),
            backend: BackendArg::Auto,
            focal: None,
            start: 0,
            end: None,
            tuning: TuningArgs::default(),
            textures: Textures::Single,
            quiet: true,
        }
    }
}

/// `fsp adapt`.
#[derive(Debug, Args)]
pub struct AdaptArgs {
    /// The image or video to adapt on.
    pub input: PathBuf,
    /// Landmarks JSON of the image (or per frame of the video); default: found by fsp.
    #[arg(long, value_name = "L.json")]
    pub landmarks: Option<PathBuf>,
    /// Frame of a video to adapt on; without --landmarks, the first frame from N on that shows
    /// the face (at most 250 frames), as `fsp track` starts.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub frame: usize,
    /// When fsp finds the face itself and there are several: 0 = the largest, 1 = the next, ...
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub face: usize,
    /// Focal length in pixels (default: max(width, height)).
    #[arg(long, value_name = "PX")]
    pub focal: Option<f64>,
    /// The subject file to write.
    #[arg(long, value_name = "S.json")]
    pub out: PathBuf,
}

/// `fsp fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// The image (or a video; see --frame).
    pub image: PathBuf,
    /// Landmarks JSON of the image.
    #[arg(long, value_name = "L.json")]
    pub landmarks: PathBuf,
    /// Frame of a video (or of per-frame landmarks).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub frame: usize,
    /// Focal length in pixels (default: max(width, height)).
    #[arg(long, value_name = "PX")]
    pub focal: Option<f64>,
    /// Also write the result as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

fn load_landmarks(path: &Path) -> Result<Landmarks> {
    Landmarks::load(path).with_context(|| format!("landmarks {}", path.display()))
}

fn open_video(path: &Path) -> Result<VideoSource> {
    Ok(VideoSource::open(path)?)
}

fn check_focal(focal: Option<f64>) -> Result<()> {
    if let Some(f) = focal {
        if !(f.is_finite() && f > 0.0) {
            bail!("--focal must be a positive number of pixels, got {f}");
        }
    }
    Ok(())
}

pub fn run_track(a: TrackArgs) -> Result<()> {
    let quiet = a.quiet;
    let out = track(&a)?;
    if !quiet && !out.summary.references.is_empty() {
        let refs: Vec<String> = out
            .summary
            .references
            .iter()
            .map(|r| format!("{} = frame {}", r.viseme, r.frame))
            .collect();
        eprintln!(
            "blended {} reference textures ({}); the first, single-texture pass lost {} frames",
            refs.len(),
            refs.join(", "),
            out.summary.first_pass_lost.unwrap_or(0)
        );
    }
    if !quiet {
        eprintln!(
            "tracked {} frames in {:.1} s ({:.1} frames/s, {}): {} lost, {} low-confidence, {} re-initialised; wrote {}{}",
            out.summary.frames,
            out.seconds,
            out.summary.frames as f64 / out.seconds.max(1e-9),
            out.backend,
            out.summary.lost,
            out.summary.low_confidence,
            out.summary.reinitialised,
            a.out.display(),
            a.json
                .as_ref()
                .map(|j| format!(" and {}", j.display()))
                .unwrap_or_default()
        );
    }
    Ok(())
}

/// The job `fsp track`'s options describe.
fn job(a: &TrackArgs) -> TrackJob {
    TrackJob {
        video: a.video.clone(),
        landmarks: a.landmarks.clone(),
        subject: a.subject.clone(),
        repose: a.repose,
        adapt_frame: a.adapt_frame,
        face: a.face,
        backend: a.backend.into(),
        focal: a.focal,
        start: a.start,
        end: a.end,
        options: a.tuning.options(&a.textures),
        downscale: a.tuning.downscale,
    }
}

pub(crate) fn track(a: &TrackArgs) -> Result<TrackOutcome> {
    check_focal(a.focal)?;
    if let Some(end) = a.end {
        if end <= a.start {
            bail!(
                "--end {end} must be greater than --start {} (start inclusive, end exclusive)",
                a.start
            );
        }
    }
    a.tuning.check()?;
    let model = SpeechModel::builtin();
    let job = job(a);
    let bar = crate::progress_bar(
        a.quiet,
        if job.options.textures.is_multi() {
            "tracking twice (one texture, then blended)"
        } else {
            "tracking"
        },
    );
    let result = job.run_to_files(
        model,
        &a.out,
        a.json.as_deref(),
        |frame| {
            if !a.quiet {
                bar.suspend(|| eprintln!("first face found on frame {frame}"));
            }
        },
        |p: Progress| {
            if let Some(t) = p.total {
                bar.set_length(t as u64);
            }
            bar.set_position(p.done as u64);
        },
    );
    bar.finish_and_clear();
    Ok(result?)
}

pub fn run_adapt(a: AdaptArgs) -> Result<()> {
    check_focal(a.focal)?;
    check_writable(&a.out)?;
    let model = SpeechModel::builtin();
    let source = open_video(&a.input)?;
    let (s, frame, lpath) = match &a.landmarks {
        Some(p) => {
            let l = load_landmarks(p)?;
            let s = adapt_on_frame(model, &source, &l, p, a.frame, a.focal)?;
            (s, a.frame, p.clone())
        }
        None => {
            let finder = fsp_app::faces::load_finder()?;
            let (s, frame) =
                adapt_on_first_face(model, &finder, &source, a.frame, None, a.face, a.focal)?;
            (s, frame, PathBuf::from(fsp_app::faces::FOUND_BY_FSP))
        }
    };
    s.save(&a.out)?;
    let [rx, ry, rz] = s.subject.pose.rotation.map(f64::to_degrees);
    println!(
        "adapted on frame {} of {} ({} landmarks, {}): reprojection RMS {:.2} px, scale {:.3}, rotation ({rx:.1}, {ry:.1}, {rz:.1})°; wrote {}",
        frame,
        a.input.display(),
        s.subject.scheme,
        lpath.display(),
        s.subject.rms_px,
        s.subject.scale,
        a.out.display()
    );
    Ok(())
}

pub fn run_fit(a: FitArgs) -> Result<()> {
    check_focal(a.focal)?;
    if let Some(j) = &a.json {
        check_writable(j)?;
    }
    let model = SpeechModel::builtin();
    let landmarks = load_landmarks(&a.landmarks)?;
    // Only the image size is needed; read it from the image or video.
    let source = open_video(&a.image)?;
    let info = source.info();
    check_landmark_size(
        &landmarks,
        (info.width, info.height),
        &a.image.display().to_string(),
    )?;
    if a.frame > 0 {
        // Fail clearly on a frame past the end.
        source.read_frame(a.frame)?;
    }
    let camera = camera_for(info.width, info.height, a.focal);
    let points = landmarks_at(&landmarks, a.frame)?;
    let fit = fit_points(model, None, &landmarks, points, &camera, None)?;
    let rot = fit.pose.rotation.map(f64::to_degrees);
    let names = ["jaw_opening", "lip_rounding", "lip_closure", "lip_raising"];
    println!(
        "{} frame {} ({} landmarks used, reprojection RMS {:.2} px, {})",
        a.image.display(),
        a.frame,
        fit.n_points,
        fit.rms_px,
        if fit.report.termination.converged() {
            "converged"
        } else {
            "NOT converged"
        }
    );
    println!("  {:<14} {:>9}", "parameter", "value");
    for (n, v) in names.iter().zip(fit.fsp) {
        println!("  {n:<14} {v:>+8.3}σ");
    }
    for (n, v) in ["rot_x", "rot_y", "rot_z"].iter().zip(rot) {
        println!("  {n:<14} {v:>+8.2}°");
    }
    for (n, v) in ["tx", "ty", "tz"].iter().zip(fit.pose.translation) {
        println!("  {n:<14} {v:>+8.1} mm");
    }
    if let Some(j) = &a.json {
        let doc = json!({
            "fsp_version": env!("CARGO_PKG_VERSION"),
            "model_id": model.id,
            "image": a.image.display().to_string(),
            "frame": a.frame,
            "landmarks": a.landmarks.display().to_string(),
            "camera": {"fx": camera.fx, "fy": camera.fy, "cx": camera.cx, "cy": camera.cy,
                       "width": camera.width, "height": camera.height},
            "jaw_opening": fit.fsp[0], "lip_rounding": fit.fsp[1],
            "lip_closure": fit.fsp[2], "lip_raising": fit.fsp[3],
            "rot_x_deg": rot[0], "rot_y_deg": rot[1], "rot_z_deg": rot[2],
            "tx": fit.pose.translation[0], "ty": fit.pose.translation[1],
            "tz": fit.pose.translation[2],
            "rms_px": fit.rms_px, "n_points": fit.n_points,
            "converged": fit.report.termination.converged(),
        });
        let mut text = serde_json::to_string_pretty(&doc)?;
        text.push('\n');
        fsp_io::track_file::write_atomic(j, text.as_bytes())?;
    }
    Ok(())
}
