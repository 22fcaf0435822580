//! The whole job, from a video and landmarks (or a saved subject) to per-frame records: what the
//! `fsp` command line and the Python package call.
//!
//! 1. [`adapt_on_frame`]: adapt the model on one frame from its landmarks (paper §3.2), or load a
//!    [`SubjectFile`] saved earlier — optionally re-posed and re-textured on the new clip from
//!    its own landmarks ([`repose_on_frame`]), so that every clip of one speaker shares one
//!    μ_new.
//! 2. [`track_source`]: stream the frames through the [`Tracker`], re-initialising from the
//!    landmarks (when the file has them for later frames) after a lost frame, and return one
//!    [`FrameRecord`] per frame.

use std::path::{Path, PathBuf};

use fsp_core::adapt::{adapt, adapt_named, AdaptError, Subject};
use fsp_core::camera::{Camera, Pose};
use fsp_core::landmarks::{Landmarks, LandmarksError, Scheme};
use fsp_core::SpeechModel;
use fsp_render::{GpuContext, RenderError};
use image::RgbImage;

use fsp_io::video::{Frame, FrameRange, VideoError, VideoSource};
use fsp_io::{FrameRecord, OutputError, SubjectFile, SubjectFileError, SubjectOrigin};
use fsp_track::landmark_fit::{fit_landmarks, FitError, LandmarkFit, LandmarkFitOptions};
use fsp_track::tracker::{BackendChoice, TrackError, Tracker, TrackerOptions};

/// What went wrong, naming the input and the fix.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error(transparent)]
    Landmarks(#[from] LandmarksError),
    #[error("adaptation failed: {0}")]
    Adapt(#[from] AdaptError),
    #[error("landmark fit failed: {0}")]
    Fit(#[from] FitError),
    #[error(transparent)]
    Track(#[from] TrackError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("the landmarks are for a {lw}x{lh} image but {what} is {w}x{h}: make the landmarks from this video")]
    LandmarkSize {
        what: String,
        lw: u32,
        lh: u32,
        w: u32,
        h: u32,
    },
    #[error(
        "the landmarks file has no entry for frame {0}: choose a frame it covers (frames {1})"
    )]
    NoLandmarkFrame(usize, String),
    #[error("the landmarks file marks frame {0} as having no face: choose another frame with --adapt-frame/--frame")]
    NoFace(usize),
    #[error(transparent)]
    SubjectFile(#[from] SubjectFileError),
    #[error("the subject was adapted on a {sw}x{sh} video but {path} is {w}x{h}: adapt a subject on this video (fsp adapt), or give --landmarks too so it is re-posed on this clip")]
    SubjectSize {
        path: PathBuf,
        sw: u32,
        sh: u32,
        w: u32,
        h: u32,
    },
    #[error("multi-texture tracking: {0}")]
    Textures(String),
    #[error("synthetic sequence: {0}")]
    Synth(String),
    #[error("no frame in the range was decoded: check --start/--end against the video's length")]
    NoFrames,
    #[error(transparent)]
    Face(#[from] crate::faces::FaceError),
    #[error(transparent)]
    Option(#[from] fsp_track::tracker::OptionError),
    #[error("landmarks {path}: {source}")]
    LandmarksFile {
        path: PathBuf,
        source: LandmarksError,
    },
    #[error("focal must be a positive number of pixels, got {0}")]
    Focal(f64),
    #[error("end {end} must be greater than start {start} (start inclusive, end exclusive)")]
    Range { start: usize, end: usize },
    #[error("--focal {focal} differs from the subject's camera (focal {subject}): drop --focal, or re-pose the subject with --landmarks")]
    FocalMismatch { focal: f64, subject: f64 },
    #[error("the face was never tracked: all {frames} frames were lost. Check that the landmarks belong to this video and show the face at rest on frame {adapt_frame}")]
    NeverTracked { frames: usize, adapt_frame: usize },
}

type Result<T> = std::result::Result<T, PipelineError>;

/// The camera of a `width`×`height` video: focal `focal` px, or [`Camera::default_for`].
pub fn camera_for(width: u32, height: u32, focal: Option<f64>) -> Camera {
    match focal {
        Some(f) => Camera::with_focal(width, height, f),
        None => Camera::default_for(width, height),
    }
}

/// Checks that `landmarks` were made on an image of `size`.
pub fn check_landmark_size(landmarks: &Landmarks, size: (u32, u32), what: &str) -> Result<()> {
    let [lw, lh] = landmarks.image_size;
    if (lw, lh) != size {
        return Err(PipelineError::LandmarkSize {
            what: what.into(),
            lw,
            lh,
            w: size.0,
            h: size.1,
        });
    }
    Ok(())
}

/// The points of `frame` (a one-image file gives its points for any frame).
pub fn landmarks_at(landmarks: &Landmarks, frame: usize) -> Result<&[[f64; 2]]> {
    if landmarks.single_image {
        return landmarks.frames[0]
            .1
            .as_deref()
            .ok_or(PipelineError::NoFace(frame));
    }
    match landmarks.frames.binary_search_by_key(&frame, |(f, _)| *f) {
        Ok(k) => landmarks.frames[k]
            .1
            .as_deref()
            .ok_or(PipelineError::NoFace(frame)),
        Err(_) => {
            let range = match (landmarks.frames.first(), landmarks.frames.last()) {
                (Some(a), Some(b)) => format!("{}..={}", a.0, b.0),
                _ => "none".into(),
            };
            Err(PipelineError::NoLandmarkFrame(frame, range))
        }
    }
}

/// Adapts `model` to `points` of `landmarks`' scheme.
pub fn adapt_points(
    model: &SpeechModel,
    landmarks: &Landmarks,
    points: &[[f64; 2]],
    camera: &Camera,
) -> Result<Subject> {
    Ok(match (landmarks.scheme, &landmarks.names) {
        (Scheme::Named, Some(names)) => adapt_named(model, names, points, camera)?,
        (scheme, _) => adapt(model, scheme.name(), points, camera)?,
    })
}

/// Fits FSP and pose of `subject` (or the model's mean) to `points` of `landmarks`.
pub fn fit_points(
    model: &SpeechModel,
    mean: Option<&[[f32; 3]]>,
    landmarks: &Landmarks,
    points: &[[f64; 2]],
    camera: &Camera,
    initial_pose: Option<Pose>,
) -> Result<LandmarkFit> {
    let options = LandmarkFitOptions {
        initial_pose,
        ..LandmarkFitOptions::default()
    };
    let fit = match (landmarks.scheme, &landmarks.names) {
        (Scheme::Named, Some(names)) => {
            let full = named_to_mediapipe478(names, points);
            fit_landmarks(model, mean, camera, "mediapipe478", &full, &options)?
        }
        (scheme, _) => fit_landmarks(model, mean, camera, scheme.name(), points, &options)?,
    };
    Ok(fit)
}

/// Named points spread into MediaPipe's 478-point order (NaN where no point is given).
fn named_to_mediapipe478(names: &[String], points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = vec![[f64::NAN; 2]; 478];
    for (name, q) in names.iter().zip(points) {
        if let Some(k) = fsp_core::landmarks::feature_index(name) {
            out[fsp_core::landmarks::MEDIAPIPE468_INDEX[k]] = *q;
        }
    }
    out
}

/// What adapting or re-posing on one frame starts from: the frame's landmark points, its image,
/// the camera, and where they came from.
struct FrameInput<'a> {
    points: &'a [[f64; 2]],
    image: RgbImage,
    camera: Camera,
    origin: SubjectOrigin,
}

fn frame_input<'a>(
    source: &VideoSource,
    landmarks: &'a Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<FrameInput<'a>> {
    let info = source.info();
    let name = source.path().display().to_string();
    check_landmark_size(landmarks, (info.width, info.height), &name)?;
    Ok(FrameInput {
        points: landmarks_at(landmarks, frame)?,
        image: source.read_frame(frame)?.image,
        camera: camera_for(info.width, info.height, focal),
        origin: SubjectOrigin {
            source: name,
            frame,
            landmarks: landmarks_path.display().to_string(),
        },
    })
}

/// Adapts a subject on frame `frame` of `source` from `landmarks`.
pub fn adapt_on_frame(
    model: &SpeechModel,
    source: &VideoSource,
    landmarks: &Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<SubjectFile> {
    let input = frame_input(source, landmarks, landmarks_path, frame, focal)?;
    let subject = adapt_points(model, landmarks, input.points, &input.camera)?;
    Ok(SubjectFile {
        subject,
        texture: input.image,
        origin: input.origin,
    })
}

/// Re-poses a saved subject on frame `frame` of another clip of the same speaker: its μ_new is
/// kept; pose and FSP are fitted to the clip's landmarks, and the texture is taken from that
/// frame (uvs: the fitted shape projected into it). Returns the subject and the fit.
pub fn repose_on_frame(
    model: &SpeechModel,
    saved: &SubjectFile,
    source: &VideoSource,
    landmarks: &Landmarks,
    landmarks_path: &Path,
    frame: usize,
    focal: Option<f64>,
) -> Result<(SubjectFile, LandmarkFit)> {
    let FrameInput {
        points,
        image,
        camera,
        origin,
    } = frame_input(source, landmarks, landmarks_path, frame, focal)?;
    let fit = fit_points(
        model,
        Some(&saved.subject.mean),
        landmarks,
        points,
        &camera,
        None,
    )?;
    let shape = model.shape_with_mean_f64(&saved.subject.mean, &fit.fsp);
    let uv = shape
        .iter()
        .map(|x| {
            let q = fit.pose.project(&camera, *x);
            [
                (q[0] / f64::from(camera.width)) as f32,
                (q[1] / f64::from(camera.height)) as f32,
            ]
        })
        .collect();
    let mut subject = saved.subject.clone();
    subject.uv = uv;
    subject.pose = fit.pose;
    subject.camera = camera;
    subject.rms_px = fit.rms_px;
    Ok((
        SubjectFile {
            subject,
            texture: image,
            origin,
        },
        fit,
    ))
}

/// Which renderer tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendKind {
    /// A hardware GPU when wgpu finds one, else the CPU renderer (faster than a software
    /// Vulkan driver such as lavapipe).
    #[default]
    Auto,
    /// wgpu on whatever adapter it finds (lavapipe included); an error when none.
    Gpu,
    /// The CPU reference renderer.
    Cpu,
}

/// Makes the backend `kind` asks for; the string describes it.
pub fn make_backend(kind: BackendKind) -> Result<(BackendChoice, String)> {
    match kind {
        BackendKind::Cpu => Ok((BackendChoice::Cpu, "cpu".into())),
        BackendKind::Gpu => {
            let ctx = GpuContext::new()?;
            let d = format!("gpu: {}", ctx.describe());
            Ok((BackendChoice::Gpu(Box::new(ctx)), d))
        }
        BackendKind::Auto => match GpuContext::new() {
            Ok(ctx) if ctx.info.device_type != fsp_render::wgpu::DeviceType::Cpu => {
                let d = format!("gpu: {}", ctx.describe());
                Ok((BackendChoice::Gpu(Box::new(ctx)), d))
            }
            Ok(ctx) => Ok((
                BackendChoice::Cpu,
                format!("cpu (the only GPU adapter is software: {})", ctx.info.name),
            )),
            Err(e) => {
                // One line per process (a batch makes many trackers).
                static WARNED: std::sync::Once = std::sync::Once::new();
                WARNED.call_once(|| {
                    eprintln!(
                        "warning: tracking with the CPU renderer: {e} (--backend cpu chooses it \
                         without this warning)"
                    )
                });
                Ok((BackendChoice::Cpu, "cpu (no GPU adapter)".into()))
            }
        },
    }
}

/// Progress of [`track_source`]: frames done and the expected total.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    pub done: usize,
    pub total: Option<usize>,
}

/// What [`track_source`] did besides the records.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackSummary {
    pub frames: usize,
    pub lost: usize,
    /// Frames re-initialised from landmarks after a loss.
    pub reinitialised: usize,
    /// Multi-texture tracking: the references blended; empty with one texture.
    pub references: Vec<fsp_track::photometric::ReferenceInfo>,
    /// Multi-texture tracking: frames lost in the first, single-texture pass.
    pub first_pass_lost: Option<usize>,
}

/// Finds landmarks on a frame after a lost one: returns one-image landmarks of that frame, or
/// None (no face, or none known for it).
pub type Relocator<'a> = dyn FnMut(&Frame) -> Option<Landmarks> + 'a;

/// A [`Relocator`] that reads per-frame landmarks from a file (one-image files give nothing:
/// their points belong to one frame only).
pub fn landmarks_file_relocator(l: &Landmarks) -> impl FnMut(&Frame) -> Option<Landmarks> + '_ {
    move |frame: &Frame| {
        if l.single_image {
            return None;
        }
        let points = l.frame(frame.index)?.to_vec();
        let mut one = Landmarks::image(l.scheme, l.image_size, points);
        one.names = l.names.clone();
        Some(one)
    }
}

/// Tracks frames `range` of `source` with `subject`; after a lost frame, asks `relocate` for
/// landmarks of each following frame and re-initialises from a landmark fit when it gives some.
pub fn track_source(
    model: &SpeechModel,
    source: &VideoSource,
    subject: &SubjectFile,
    initial: Option<(Pose, [f64; 4])>,
    range: FrameRange,
    options: TrackerOptions,
    backend: BackendChoice,
    mut relocate: Option<&mut Relocator<'_>>,
    mut progress: impl FnMut(Progress),
) -> Result<(Vec<FrameRecord>, TrackSummary)> {
    let info = source.info();
    let cam = subject.subject.camera;
    if (cam.width, cam.height) != (info.width, info.height) {
        return Err(PipelineError::SubjectSize {
            path: source.path().to_path_buf(),
            sw: cam.width,
            sh: cam.height,
            w: info.width,
            h: info.height,
        });
    }
    let mut tracker = Tracker::new(
        model,
        &subject.subject,
        &subject.texture,
        cam,
        backend,
        options,
    )?;
    let passes = if tracker.options().textures.is_multi() {
        2
    } else {
        1
    };
    let total = info.estimated_frames().map(|n| {
        let end = range.end.map_or(n as usize, |e| e.min(n as usize));
        passes * end.saturating_sub(range.start)
    });
    progress(Progress { done: 0, total });
    if let Some((pose, fsp)) = initial {
        tracker.reinit(pose, fsp);
    }
    let mut done = 0;
    let passes = run_passes(
        model,
        subject,
        &mut tracker,
        initial,
        |tracker| {
            let (records, s) = track_pass(
                model,
                source,
                subject,
                range,
                tracker,
                relocate.as_deref_mut(),
                &mut |n| {
                    progress(Progress {
                        done: done + n,
                        total,
                    })
                },
            )?;
            done += s.frames;
            Ok((records, s))
        },
        |i| {
            source
                .read_frame(i)
                .map(|f| f.image)
                .map_err(|e| e.to_string())
        },
    )?;
    let mut summary = passes.info;
    summary.first_pass_lost = passes.first.map(|(_, s)| s.lost);
    summary.references = passes.references;
    Ok((passes.records, summary))
}

/// What [`run_passes`] gives: the last pass's records and what it said about them (`info`),
/// and, with blended textures, the first pass's and the references blended in the second.
#[derive(Debug)]
pub struct Passes<P> {
    pub records: Vec<FrameRecord>,
    pub info: P,
    pub first: Option<(Vec<FrameRecord>, P)>,
    pub references: Vec<fsp_track::photometric::ReferenceInfo>,
}

/// The one- or two-pass schedule of paper §5, for every source of frames (a video, frames in
/// memory, a synthetic sequence): `pass` tracks every frame once with the tracker as it is.
/// With one texture that is all. With blended textures, the first pass's records choose the
/// reference frames (read with `frame`), the tracker restarts from `initial` with them
/// blended, and `pass` runs again.
pub fn run_passes<P>(
    model: &SpeechModel,
    subject: &SubjectFile,
    tracker: &mut Tracker,
    initial: Option<(Pose, [f64; 4])>,
    mut pass: impl FnMut(&mut Tracker) -> Result<(Vec<FrameRecord>, P)>,
    frame: impl FnMut(usize) -> std::result::Result<RgbImage, String>,
) -> Result<Passes<P>> {
    let (records, info) = pass(tracker)?;
    if !tracker.options().textures.is_multi() {
        return Ok(Passes {
            records,
            info,
            first: None,
            references: Vec::new(),
        });
    }
    let textures = tracker.options().textures.clone();
    let refs = fsp_track::multitex::build_references(
        model,
        &subject.subject,
        &subject.texture,
        subject.origin.frame,
        &records,
        &textures,
        frame,
    )
    .map_err(PipelineError::Textures)?;
    let references = tracker.start_blended_pass(refs, initial)?;
    let (second, second_info) = pass(tracker)?;
    Ok(Passes {
        records: second,
        info: second_info,
        first: Some((records, info)),
        references,
    })
}

/// One pass of [`track_source`] over `range`; `progress` gets the frames done.
fn track_pass(
    model: &SpeechModel,
    source: &VideoSource,
    subject: &SubjectFile,
    range: FrameRange,
    tracker: &mut Tracker,
    mut relocate: Option<&mut Relocator<'_>>,
    progress: &mut dyn FnMut(usize),
) -> Result<(Vec<FrameRecord>, TrackSummary)> {
    let cam = subject.subject.camera;
    let mut records = Vec::new();
    let mut summary = TrackSummary::default();
    let mut previous_lost = false;
    for frame in source.frames(range)? {
        let frame = frame?;
        if previous_lost {
            if let Some(find) = relocate.as_mut() {
                if let Some(l) = find(&frame) {
                    let start = fsp_track::photometric::pose_of(&tracker.params());
                    let fit = landmarks_at(&l, frame.index).and_then(|points| {
                        fit_points(
                            model,
                            Some(&subject.subject.mean),
                            &l,
                            points,
                            &cam,
                            Some(start),
                        )
                    });
                    if let Ok(fit) = fit {
                        tracker.reinit(fit.pose, fit.fsp);
                        summary.reinitialised += 1;
                    }
                }
            }
        }
        let result = tracker.step(&frame.image)?;
        previous_lost = result.lost;
        summary.lost += usize::from(result.lost);
        summary.frames += 1;
        records.push(result.to_record(model, &subject.subject.mean, frame.index, frame.time_s));
        progress(summary.frames);
    }
    if records.is_empty() {
        return Err(PipelineError::NoFrames);
    }
    Ok((records, summary))
}

/// The landmarks of `scheme` projected from the subject's shape `mean + Φ₄ fsp` at `pose`
/// (NaN where the model has no counterpart): the fitted model seen as a landmark detector.
pub fn project_landmarks(
    model: &SpeechModel,
    mean: &[[f32; 3]],
    fsp: &[f64; 4],
    pose: &Pose,
    camera: &Camera,
    scheme: &str,
) -> Option<Vec<[f64; 2]>> {
    let map = model.scheme_points(scheme)?;
    let shape: Vec<[f32; 3]> = model
        .shape_with_mean_f64(mean, fsp)
        .iter()
        .map(|p| p.map(|c| c as f32))
        .collect();
    Some(
        map.iter()
            .map(|sp| match sp {
                Some(sp) => pose.project(camera, model.surface_point(&shape, sp).map(f64::from)),
                None => [f64::NAN; 2],
            })
            .collect(),
    )
}

/// MediaPipe FaceMesh's lip contour points (outer, then inner), indices into its 468.
pub const MEDIAPIPE_LIPS: [usize; 40] = [
    61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291, 409, 270, 269, 267, 0, 37, 39, 40, 185, 78,
    95, 88, 178, 87, 14, 317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81, 80, 191,
];
/// MediaPipe FaceMesh's outer eye corners (right eye of the subject, left eye).
pub const MEDIAPIPE_OUTER_EYE_CORNERS: [usize; 2] = [33, 263];

/// Per frame of `records`: the largest distance between the projected lip points and `reference`'s
/// (MediaPipe 468/478 landmarks of the same frames), divided by the reference's outer-eye-corner
/// distance; with `outer_only`, the outer contour alone (the first 20 of [`MEDIAPIPE_LIPS`]).
/// `None` for a lost frame or one without reference landmarks.
pub fn lip_errors(
    model: &SpeechModel,
    mean: &[[f32; 3]],
    camera: &Camera,
    records: &[FrameRecord],
    reference: &Landmarks,
    outer_only: bool,
) -> Vec<(usize, Option<f64>)> {
    let lips = if outer_only {
        &MEDIAPIPE_LIPS[..20]
    } else {
        &MEDIAPIPE_LIPS[..]
    };
    records
        .iter()
        .map(|r| {
            if r.is_lost() {
                return (r.frame, None);
            }
            let Some(refp) = reference.frame(r.frame) else {
                return (r.frame, None);
            };
            let Some(p) =
                project_landmarks(model, mean, &r.fsp(), &r.pose(), camera, "mediapipe468")
            else {
                return (r.frame, None);
            };
            let [a, b] = MEDIAPIPE_OUTER_EYE_CORNERS.map(|k| refp[k]);
            let eye = (a[0] - b[0]).hypot(a[1] - b[1]);
            let worst = lips
                .iter()
                .map(|&k| (p[k][0] - refp[k][0]).hypot(p[k][1] - refp[k][1]))
                .fold(0.0, f64::max);
            (r.frame, Some(worst / eye))
        })
        .collect()
}
