//! Finding the face fsp tracks, with its own face landmarker (`fsp-detect`): on the first frame
//! that shows it, and again after a lost frame. The command line and Python both search here,
//! so they start on the same frame with the same points.

use fsp_core::landmarks::{Landmarks, Scheme, OUTSIDE_MARGIN};
use fsp_detect::{DetectError, FaceFinder};
use fsp_io::video::{Frame, FrameRange, VideoError, VideoSource};

/// Frames searched for a first face, from the adaptation frame on.
pub const SEARCH_FRAMES: usize = 250;

/// What a subject's origin names as its landmarks when fsp found them.
pub const FOUND_BY_FSP: &str = "(found by fsp's face landmarker)";

/// Why no face was found, naming the input and the fix.
#[derive(Debug, thiserror::Error)]
pub enum FaceError {
    #[error("loading the embedded face detector and landmark networks: {0}")]
    Load(DetectError),
    #[error("frame {frame}: {source}")]
    Detect { frame: usize, source: DetectError },
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error("{} found in frames {start}..={last} of {path}: check that the video shows {}, or give landmarks (--landmarks L.json)",
        if *face > 0 { format!("face {face} (counting from 0, largest first)") } else { "no face".into() },
        if *face > 0 { "that many faces" } else { "a face" })]
    NotFound {
        face: usize,
        start: usize,
        last: usize,
        path: String,
    },
}

/// The face finder (its networks are embedded; loading takes tens of milliseconds).
pub fn load_finder() -> Result<FaceFinder, FaceError> {
    FaceFinder::new().map_err(FaceError::Load)
}

/// Whether every point lies within the landmarks format's margin around the frame.
pub fn inside(frame: &Frame, p: &[[f64; 2]]) -> bool {
    let (w, h) = frame.image.dimensions();
    let (w, h) = (f64::from(w), f64::from(h));
    let (mx, my) = (OUTSIDE_MARGIN * w, OUTSIDE_MARGIN * h);
    p.iter()
        .all(|q| q[0] >= -mx && q[0] <= w + mx && q[1] >= -my && q[1] <= h + my)
}

/// Face `face`'s points in `frame` (0 = the largest), None when there is no such face or it
/// lies partly outside the frame (beyond the landmarks format's margin).
pub fn points_in(
    finder: &FaceFinder,
    frame: &Frame,
    face: usize,
) -> Result<Option<Vec<[f64; 2]>>, FaceError> {
    let found = finder
        .find(&frame.image, face)
        .map_err(|source| FaceError::Detect {
            frame: frame.index,
            source,
        })?;
    Ok(found
        .map(|l| refined(&frame.image, &l.points))
        .filter(|p| inside(frame, p)))
}

/// FaceMesh's 468 points `points` on `img` replaced by those of MediaPipe Face Landmarker's
/// network (fsp-detect's `LandmarkerV2`, run in the region of FaceMesh's points), whose lips
/// are the ones the tracker's landmark term reads: a subject adapted on them has the lips the
/// term draws it to. FaceMesh's own points when that network sees no face there.
pub fn refined(img: &image::RgbImage, points: &[[f32; 3]]) -> Vec<[f64; 2]> {
    let v2 = crate::pipeline::landmarker()
        .ok()
        .and_then(|net| net.landmarks(img, points).ok())
        .filter(|(_, presence)| *presence >= fsp_detect::MIN_PRESENCE);
    let p = match &v2 {
        Some((p, _)) => &p[..468],
        None => points,
    };
    p.iter()
        .map(|q| [f64::from(q[0]), f64::from(q[1])])
        .collect()
}

/// The first frame from `start` on, over at most [`SEARCH_FRAMES`] frames and before `end`,
/// that shows face `face`, with its landmarks. The frame is kept in `source`'s cache, so that
/// the adaptation reads it without decoding again.
pub fn first_face(
    finder: &FaceFinder,
    source: &VideoSource,
    start: usize,
    end: Option<usize>,
    face: usize,
) -> Result<(usize, Landmarks), FaceError> {
    let info = source.info();
    let end = end.unwrap_or(usize::MAX).min(start + SEARCH_FRAMES);
    let mut last = start;
    for frame in source.frames(FrameRange::new(start, Some(end.max(start + 1))))? {
        let frame = frame?;
        last = frame.index;
        if let Some(p) = points_in(finder, &frame, face)? {
            source.remember(&frame);
            let size = [info.width, info.height];
            return Ok((frame.index, Landmarks::image(Scheme::MediaPipe468, size, p)));
        }
    }
    Err(FaceError::NotFound {
        face,
        start,
        last,
        path: source.path().display().to_string(),
    })
}

/// A relocator (see [`crate::pipeline::Relocator`]) that finds face `face` again.
pub fn relocator(finder: &FaceFinder, face: usize) -> impl FnMut(&Frame) -> Option<Landmarks> + '_ {
    move |frame: &Frame| {
        let p = finder.find(&frame.image, face).ok().flatten()?;
        let (w, h) = frame.image.dimensions();
        let points = refined(&frame.image, &p.points);
        Some(Landmarks::image(Scheme::MediaPipe468, [w, h], points))
    }
}
