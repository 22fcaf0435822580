//! Videos for people (paper Fig. 7): `fsp render` and `fsp animate`, Python's
//! `fsp.render_video` and `fsp.animate`.
//!
//! [`render`] shows, side by side for each tracked frame, the original frame, the textured model
//! (the subject's mesh at the frame's FSP and pose, textured from its adaptation frame, or
//! blended from a multi-texture track's references), the wire-frame of the mesh over the frame
//! and the shaded (lit, untextured) model; the input's audio is kept. [`animate`] makes a still
//! photo speak: the photo's subject, textured from the photo, driven by a track's FSP and head
//! motion. Both write H.264 mp4 through ffmpeg; frames are drawn on all cores, a batch at a
//! time, and written in order.
//!
//! # Layout
//! This file holds the errors, the track reader and the checks both share, and the parallel
//! map; `render.rs` the side-by-side video (its inputs, the crop, the panels of a frame, the
//! encoding loop); `animate.rs` the animated photo (its pose, the photo's affine motion).
//!
//! ```
//! use fsp_app::overlay::{render, OverlayError, RenderOptions};
//!
//! // The options are checked before any file is opened.
//! let mut options = RenderOptions::new("clip.json", "clip.mp4", "overlay.mp4");
//! options.supersample = 9;
//! let e = render(&options, |_| {}).unwrap_err();
//! assert!(matches!(e, OverlayError::Supersample(9)));
//! ```

mod animate;
mod render;

use std::path::{Path, PathBuf};

use fsp_core::landmarks::LandmarksError;
use fsp_io::track_file::{self, FrameRecord, TrackMeta};
use fsp_io::video::VideoError;
use fsp_io::{check_writable, OutputError, SubjectFileError};

pub use animate::{animate, animated_pose, fit_affine, AnimateOptions, Animated};
pub use render::{render, Crop, Panel, RenderEvent, RenderOptions, Rendered};

/// Why an overlay video cannot be made. The message names the input and the fix.
#[derive(Debug, thiserror::Error)]
pub enum OverlayError {
    #[error("--supersample must be 1 to 4, got {0}")]
    Supersample(u32),
    #[error("--scale must be 1 to 4, got {0}")]
    Scale(u32),
    #[error("--fps must be a positive number up to 1000, got {0}")]
    Fps(f64),
    #[error("--layout needs at least one panel: original, textured, wire, shaded")]
    EmptyLayout,
    #[error("--out {} must end in .mp4 (fsp writes H.264 mp4 videos)", path.display())]
    NotMp4 { path: PathBuf },
    /// The output cannot be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("the track {} does not exist: {TRACK_FIX}", path.display())]
    NoTrack { path: PathBuf },
    #[error("reading the track {}: {TRACK_FIX}", path.display())]
    ReadTrack { path: PathBuf, source: OutputError },
    #[error("the track {} has no tracked frame ({rows} rows, all lost): nothing to draw", path.display())]
    NothingTracked { path: PathBuf, rows: usize },
    #[error("cannot tell the track's frame rate from its time_s column: give --fps")]
    NoFrameRate,
    #[error("{} is a CSV, which does not carry the subject: give the track's JSON (`fsp track --json`), or the subject with --subject S.json", track.display())]
    NoSubject { track: PathBuf },
    /// The track JSON's embedded subject is missing or damaged.
    #[error("the track {} {message}", track.display())]
    TrackSubject { track: PathBuf, message: String },
    #[error(transparent)]
    SubjectFile(#[from] SubjectFileError),
    #[error("the track {}: meta.options.references is damaged ({message}): track the clip again", track.display())]
    DamagedReferences { track: PathBuf, message: String },
    #[error("the track {}'s reference textures: {message}", track.display())]
    References { track: PathBuf, message: String },
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error("the subject was adapted on a {}x{} image but {} is {}x{}: give the video that was tracked", subject.0, subject.1, video.display(), size.0, size.1)]
    VideoSize {
        subject: (u32, u32),
        video: PathBuf,
        size: (u32, u32),
    },
    #[error("no frame of {} puts the face in front of the camera: is it a track of this subject?", track.display())]
    NotInFront { track: PathBuf },
    #[error("{} ended after {drawn} of the track's {frames} frames: give the video that was tracked", video.display())]
    ShortVideo {
        video: PathBuf,
        drawn: usize,
        frames: usize,
    },
    #[error("landmarks {}", path.display())]
    Landmarks {
        path: PathBuf,
        source: LandmarksError,
    },
    #[error(transparent)]
    Face(#[from] crate::faces::FaceError),
    /// Adapting the model to the photo failed.
    #[error(transparent)]
    Pipeline(#[from] crate::PipelineError),
    #[error(transparent)]
    Render(#[from] fsp_render::RenderError),
    #[error("a drawing thread panicked")]
    Panicked,
}

const TRACK_FIX: &str = "give a track made by `fsp track` or `fsp batch` (its .csv or .json)";

type Result<T> = std::result::Result<T, OverlayError>;

/// The track at `path` (a CSV, or a JSON with its meta) with at least one tracked frame.
pub fn read_track(path: &Path) -> Result<(Option<TrackMeta>, Vec<FrameRecord>)> {
    if !path.exists() {
        return Err(OverlayError::NoTrack {
            path: path.to_path_buf(),
        });
    }
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let read = if is_json {
        track_file::read_json(path).map(|(m, r)| (Some(m), r))
    } else {
        track_file::read_csv(path).map(|r| (None, r))
    };
    let (meta, records) = read.map_err(|source| OverlayError::ReadTrack {
        path: path.to_path_buf(),
        source,
    })?;
    if records.iter().all(FrameRecord::is_lost) {
        return Err(OverlayError::NothingTracked {
            path: path.to_path_buf(),
            rows: records.len(),
        });
    }
    Ok((meta, records))
}

fn check_supersample(n: u32) -> Result<()> {
    if !(1..=4).contains(&n) {
        return Err(OverlayError::Supersample(n));
    }
    Ok(())
}

/// `path` ends in `.mp4` and its folder is writable.
fn check_mp4(path: &Path) -> Result<()> {
    let ok = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mp4"));
    if !ok {
        return Err(OverlayError::NotMp4 {
            path: path.to_path_buf(),
        });
    }
    check_writable(path)?;
    Ok(())
}

fn rgba(img: &image::RgbImage) -> image::RgbaImage {
    image::DynamicImage::ImageRgb8(img.clone()).into_rgba8()
}

/// Frames drawn at a time by [`par_map`].
const BATCH: usize = 16;

/// `f` over `items` on all cores (scoped threads, contiguous shares), results in order; the
/// first error wins.
fn par_map<T: Sync, R: Send>(items: &[T], f: &(dyn Fn(&T) -> Result<R> + Sync)) -> Result<Vec<R>> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(items.len())
        .max(1);
    let share = items.len().div_ceil(threads);
    let parts: Vec<Result<Vec<R>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = items
            .chunks(share)
            .map(|chunk| scope.spawn(move || chunk.iter().map(f).collect::<Result<Vec<R>>>()))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or(Err(OverlayError::Panicked)))
            .collect()
    });
    let mut out = Vec::with_capacity(items.len());
    for p in parts {
        out.extend(p?);
    }
    Ok(out)
}
