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
//!
//! The parts: adapting or re-posing a subject on a frame (`subject`), the renderer
//! ([`make_backend`], `backend`), the tracking passes (`passes`), and the fitted model's
//! landmarks and lip errors (`projection`); here the errors and the inputs they share.
//!
//! [`SubjectFile`]: fsp_io::SubjectFile
//! [`Tracker`]: fsp_track::tracker::Tracker
//! [`FrameRecord`]: fsp_io::FrameRecord

mod backend;
mod guide;
mod passes;
mod projection;
mod subject;

use fsp_core::adapt::AdaptError;
use fsp_core::camera::Camera;
use fsp_core::landmarks::{Landmarks, LandmarksError};
use fsp_render::RenderError;
use std::path::PathBuf;

use fsp_io::video::VideoError;
use fsp_io::{OutputError, SubjectFileError};
use fsp_track::landmark_fit::FitError;
use fsp_track::tracker::TrackError;

pub use backend::{make_backend, BackendKind};
pub use guide::{landmarker, Guide};
pub use passes::{
    landmarks_file_relocator, run_passes, second_try, step_guided, track_source, PassRecorder,
    Passes, Progress, Relocator, TrackSummary, REDO_POSE_DISAGREEMENT,
};
pub use projection::{
    expressed_mean, lip_distances, lip_errors, project_landmarks, record_landmarks, MEDIAPIPE_LIPS,
    MEDIAPIPE_OUTER_EYE_CORNERS,
};
pub use subject::{adapt_on_frame, adapt_points, fit_points, repose_on_frame};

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
    #[error("loading the embedded landmark network of the landmark term: {0}")]
    Landmarker(String),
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
