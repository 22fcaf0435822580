//! Landmark files: 2-D facial landmarks of one image or of every frame of a video.
//!
//! The format used by the whole project is JSON, coordinates in pixels, origin at the top-left
//! corner of the image, x to the right, y down:
//!
//! ```json
//! {"scheme": "mediapipe468", "image_size": [360, 288], "points": [[x, y], ...]}
//! {"scheme": "mediapipe468", "image_size": [360, 288],
//!  "frames": [{"frame": 0, "points": [[x, y], ...]}, {"frame": 1, "points": null}]}
//! ```
//!
//! `points: null` marks a frame where no face was found. With `"scheme": "named"` a `"names"`
//! array gives each point's feature name, taken from [`FEATURE_NAMES`]; [`MEDIAPIPE468_INDEX`]
//! and [`MULTIPIE68_INDEX`] map each named feature onto the other schemes. "right" and "left"
//! are the subject's: on a frontal face the subject's right eye is on the image's left.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Points may lie this fraction of the image size outside it (faces can be partly out of frame).
pub const OUTSIDE_MARGIN: f64 = 0.1;

/// MediaPipe FaceMesh's lip contour points (outer, then inner), indices into its 468.
pub const MEDIAPIPE_LIPS: [usize; 40] = [
    61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291, 409, 270, 269, 267, 0, 37, 39, 40, 185, 78,
    95, 88, 178, 87, 14, 317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81, 80, 191,
];
/// MediaPipe FaceMesh's face oval (its `FACEMESH_FACE_OVAL` points): the silhouette of the
/// cheeks, jaw and forehead, which slides over the head as it turns.
pub const MEDIAPIPE_FACE_OVAL: [usize; 36] = [
    10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152,
    148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67, 109,
];
/// MediaPipe FaceMesh's outer eye corners (right eye of the subject, left eye).
pub const MEDIAPIPE_OUTER_EYE_CORNERS: [usize; 2] = [33, 263];
/// MediaPipe FaceMesh's points that expressions and speech move least: the four eye corners and
/// the nose from its bridge to its tip (where the head is, whatever the mouth does).
pub const MEDIAPIPE_RIGID: [usize; 11] = [33, 133, 362, 263, 168, 6, 197, 195, 5, 4, 1];

/// The named facial features of the `named` scheme ("right"/"left" are the subject's).
pub const FEATURE_NAMES: [&str; 16] = [
    "right_eye_outer",
    "right_eye_inner",
    "left_eye_inner",
    "left_eye_outer",
    "nose_bridge",
    "nose_tip",
    "subnasale",
    "mouth_right",
    "mouth_left",
    "mouth_right_inner",
    "mouth_left_inner",
    "upper_lip_top",
    "upper_lip_inner",
    "lower_lip_inner",
    "lower_lip_bottom",
    "chin",
];

/// For each of [`FEATURE_NAMES`], its index among MediaPipe FaceMesh's 468 (and 478) landmarks.
pub const MEDIAPIPE468_INDEX: [usize; 16] = [
    33, 133, 362, 263, 168, 1, 2, 61, 291, 78, 308, 0, 13, 14, 17, 152,
];

/// For each of [`FEATURE_NAMES`], its 0-based index among the 68 Multi-PIE (iBUG/dlib) points.
pub const MULTIPIE68_INDEX: [usize; 16] = [
    36, 39, 42, 45, 27, 30, 33, 48, 54, 60, 64, 51, 62, 66, 57, 8,
];

/// Index of a named feature in [`FEATURE_NAMES`], or None for an unknown name.
pub fn feature_index(name: &str) -> Option<usize> {
    FEATURE_NAMES.iter().position(|n| *n == name)
}

/// A landmark scheme: which points there are and in which order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scheme {
    /// MediaPipe FaceMesh with irises (`refine_landmarks=True`): 468 + 10 iris points.
    MediaPipe478,
    /// MediaPipe FaceMesh without irises.
    MediaPipe468,
    /// The 68 points of Multi-PIE / iBUG 300-W (dlib's shape predictor), 0-based.
    MultiPie68,
    /// Any subset of [`FEATURE_NAMES`], listed in the file's `names`.
    Named,
}

impl Scheme {
    pub const ALL: [Scheme; 4] = [
        Scheme::MediaPipe478,
        Scheme::MediaPipe468,
        Scheme::MultiPie68,
        Scheme::Named,
    ];

    /// Number of points, or None for `Named` (there it is the number of names).
    pub fn point_count(self) -> Option<usize> {
        match self {
            Scheme::MediaPipe478 => Some(478),
            Scheme::MediaPipe468 => Some(468),
            Scheme::MultiPie68 => Some(68),
            Scheme::Named => None,
        }
    }

    /// The name used in files: `mediapipe478`, `mediapipe468`, `multipie68`, `named`.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::MediaPipe478 => "mediapipe478",
            Scheme::MediaPipe468 => "mediapipe468",
            Scheme::MultiPie68 => "multipie68",
            Scheme::Named => "named",
        }
    }

    /// Parses a file's scheme name.
    pub fn from_name(name: &str) -> Result<Scheme, LandmarksError> {
        Scheme::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| LandmarksError::UnknownScheme(name.to_string()))
    }

    /// Index of a named feature in this scheme (None for `Named`: use the file's names).
    pub fn feature_point(self, feature: &str) -> Option<usize> {
        let k = feature_index(feature)?;
        match self {
            Scheme::MediaPipe478 | Scheme::MediaPipe468 => Some(MEDIAPIPE468_INDEX[k]),
            Scheme::MultiPie68 => Some(MULTIPIE68_INDEX[k]),
            Scheme::Named => None,
        }
    }
}

impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What is wrong with a landmarks file, and how to fix it.
#[derive(Debug, thiserror::Error)]
pub enum LandmarksError {
    #[error("landmarks file {0} does not exist: check the path, or make one with tools/mediapipe_landmarks.py")]
    Missing(PathBuf),
    #[error("cannot read landmarks file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write landmarks file {path}: {source}; check that the folder exists and is writable")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("malformed landmarks JSON at line {line}, column {column}: {message}; expected {{\"scheme\", \"image_size\", \"points\" or \"frames\"}}")]
    Json {
        line: usize,
        column: usize,
        message: String,
    },
    #[error(
        "unknown landmark scheme {0:?}: use one of mediapipe478, mediapipe468, multipie68, named"
    )]
    UnknownScheme(String),
    #[error(
        "landmarks have neither \"points\" (one image) nor \"frames\" (a video): add one of them"
    )]
    NoPoints,
    #[error("landmarks have both \"points\" and \"frames\": keep \"points\" for one image or \"frames\" for a video")]
    BothPointsAndFrames,
    #[error("scheme \"named\" needs a \"names\" array giving each point's feature name")]
    MissingNames,
    #[error("\"names\" is only allowed with scheme \"named\", not {0}: remove it or set \"scheme\": \"named\"")]
    UnexpectedNames(Scheme),
    #[error("unknown feature name {0:?} in \"names\": use names from fsp_core::landmarks::FEATURE_NAMES ({list})", list = FEATURE_NAMES.join(", "))]
    UnknownFeature(String),
    #[error("feature name {0:?} appears twice in \"names\": each feature once")]
    DuplicateFeature(String),
    #[error("{context}: scheme {scheme} expects {expected} points, got {got}; check the scheme name or the landmark detector's output")]
    PointCount {
        context: String,
        scheme: Scheme,
        expected: usize,
        got: usize,
    },
    #[error("{context}: point {point} = ({x}, {y}) is not finite; write only finite pixel coordinates (use \"points\": null for a frame without a face)")]
    NonFinite {
        context: String,
        point: usize,
        x: f64,
        y: f64,
    },
    #[error("{context}: point {point} = ({x}, {y}) lies outside the {w}x{h} image by more than {pct}% of its size; check image_size and that coordinates are pixels, not normalised to [0, 1]", pct = OUTSIDE_MARGIN * 100.0)]
    OutsideImage {
        context: String,
        point: usize,
        x: f64,
        y: f64,
        w: u32,
        h: u32,
    },
    #[error("{context}: every point lies in [0, 1] × [0, 1] of the {w}x{h} image: the coordinates look normalised; multiply x by the width and y by the height to give pixels")]
    Normalised { context: String, w: u32, h: u32 },
    #[error("image_size {0}x{1} is empty: give the image's width and height in pixels")]
    EmptyImage(u32, u32),
    #[error("frame numbers must increase: frame {got} follows frame {previous}; sort the frames")]
    FrameOrder { previous: usize, got: usize },
}

/// Landmarks of one image (`single_image`, one frame numbered 0) or of a video's frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmarks {
    pub scheme: Scheme,
    /// `[width, height]` in pixels.
    pub image_size: [u32; 2],
    /// Feature names of scheme `Named` (from [`FEATURE_NAMES`]), None otherwise.
    pub names: Option<Vec<String>>,
    /// `(frame number, points or None when no face was found)`, frame numbers increasing.
    pub frames: Vec<(usize, Option<Vec<[f64; 2]>>)>,
    /// Written as `"points"` (one image) rather than `"frames"`.
    pub single_image: bool,
}

#[derive(Serialize, Deserialize)]
struct RawFrame {
    frame: usize,
    points: Option<Vec<[f64; 2]>>,
}

#[derive(Serialize, Deserialize)]
struct RawLandmarks {
    scheme: String,
    image_size: [u32; 2],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    names: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    points: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frames: Option<Vec<RawFrame>>,
}

/// A [`LandmarksError::Json`] for serde's error `e` on `text`, with a hint where the text holds
/// what JSON cannot spell (NaN, Infinity, written by Python's `json.dump`) or a null coordinate.
fn json_error(text: &str, e: &serde_json::Error) -> LandmarksError {
    let (line, column) = (e.line(), e.column());
    let full = e.to_string();
    let mut message = full
        .strip_suffix(&format!(" at line {line} column {column}"))
        .unwrap_or(&full)
        .to_string();
    // The text from the error's position on (serde's column is 1-based, in bytes).
    let rest = text
        .split('\n')
        .nth(line.saturating_sub(1))
        .and_then(|l| l.get(column.saturating_sub(1)..))
        .unwrap_or("");
    let non_finite = ["NaN", "Infinity", "-Infinity", "-NaN"]
        .iter()
        .any(|w| rest.starts_with(w));
    if non_finite || message.starts_with("invalid type: null, expected f64") {
        message.push_str(
            " (a coordinate is NaN, Infinity or null: write finite pixel coordinates, and \"points\": null for a frame without a face)",
        );
    }
    LandmarksError::Json {
        line,
        column,
        message,
    }
}

impl Landmarks {
    /// Landmarks of one image.
    pub fn image(scheme: Scheme, image_size: [u32; 2], points: Vec<[f64; 2]>) -> Landmarks {
        Landmarks {
            scheme,
            image_size,
            names: None,
            frames: vec![(0, Some(points))],
            single_image: true,
        }
    }

    /// Landmarks of a video's frames.
    pub fn video(
        scheme: Scheme,
        image_size: [u32; 2],
        frames: Vec<(usize, Option<Vec<[f64; 2]>>)>,
    ) -> Landmarks {
        Landmarks {
            scheme,
            image_size,
            names: None,
            frames,
            single_image: false,
        }
    }

    /// Reads and validates a landmarks file.
    pub fn load(path: impl AsRef<Path>) -> Result<Landmarks, LandmarksError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                LandmarksError::Missing(path.to_path_buf())
            } else {
                LandmarksError::Read {
                    path: path.to_path_buf(),
                    source,
                }
            }
        })?;
        Landmarks::from_json_str(&text)
    }

    /// Parses and validates landmarks JSON.
    pub fn from_json_str(text: &str) -> Result<Landmarks, LandmarksError> {
        let raw: RawLandmarks = serde_json::from_str(text).map_err(|e| json_error(text, &e))?;
        let scheme = Scheme::from_name(&raw.scheme)?;
        let (frames, single_image) = match (raw.points, raw.frames) {
            (Some(points), None) => (vec![(0, Some(points))], true),
            (None, Some(frames)) => (
                frames.into_iter().map(|f| (f.frame, f.points)).collect(),
                false,
            ),
            (None, None) => return Err(LandmarksError::NoPoints),
            (Some(_), Some(_)) => return Err(LandmarksError::BothPointsAndFrames),
        };
        let landmarks = Landmarks {
            scheme,
            image_size: raw.image_size,
            names: raw.names,
            frames,
            single_image,
        };
        landmarks.validate()?;
        Ok(landmarks)
    }

    /// Validates and writes compact JSON.
    pub fn to_json_string(&self) -> Result<String, LandmarksError> {
        self.validate()?;
        let (points, frames) = if self.single_image {
            (self.frames[0].1.clone(), None)
        } else {
            let frames = self
                .frames
                .iter()
                .map(|(frame, points)| RawFrame {
                    frame: *frame,
                    points: points.clone(),
                })
                .collect();
            (None, Some(frames))
        };
        let raw = RawLandmarks {
            scheme: self.scheme.name().to_string(),
            image_size: self.image_size,
            names: self.names.clone(),
            points,
            frames,
        };
        Ok(serde_json::to_string(&raw).expect("landmarks serialise"))
    }

    /// Validates and writes the file atomically (a temporary file in the same folder, renamed).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), LandmarksError> {
        let path = path.as_ref();
        let text = self.to_json_string()?;
        let bytes = [text.as_bytes(), b"\n"].concat();
        crate::atomic::write_atomic(path, &bytes).map_err(|source| LandmarksError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Number of points per frame (the scheme's count, or the number of names).
    pub fn point_count(&self) -> usize {
        match self.scheme.point_count() {
            Some(n) => n,
            None => self.names.as_ref().map_or(0, Vec::len),
        }
    }

    /// The points of frame number `frame`, None when the frame is absent or has no face.
    pub fn frame(&self, frame: usize) -> Option<&[[f64; 2]]> {
        let k = self.frames.binary_search_by_key(&frame, |(f, _)| *f).ok()?;
        self.frames[k].1.as_deref()
    }

    /// The first frame with a face: `(frame number, points)`.
    pub fn first_with_face(&self) -> Option<(usize, &[[f64; 2]])> {
        self.frames
            .iter()
            .find_map(|(f, p)| p.as_deref().map(|p| (*f, p)))
    }

    /// Index of a named feature in each frame's points, whatever the scheme.
    pub fn feature_point(&self, feature: &str) -> Option<usize> {
        match &self.names {
            Some(names) => names.iter().position(|n| n == feature),
            None => self.scheme.feature_point(feature),
        }
    }

    /// Checks the scheme, names, point counts, finiteness, image bounds and frame order.
    pub fn validate(&self) -> Result<(), LandmarksError> {
        let [w, h] = self.image_size;
        if w == 0 || h == 0 {
            return Err(LandmarksError::EmptyImage(w, h));
        }
        match (self.scheme, &self.names) {
            (Scheme::Named, None) => return Err(LandmarksError::MissingNames),
            (Scheme::Named, Some(names)) => {
                let mut seen = HashSet::new();
                for name in names {
                    if feature_index(name).is_none() {
                        return Err(LandmarksError::UnknownFeature(name.clone()));
                    }
                    if !seen.insert(name.as_str()) {
                        return Err(LandmarksError::DuplicateFeature(name.clone()));
                    }
                }
            }
            (s, Some(_)) => return Err(LandmarksError::UnexpectedNames(s)),
            (_, None) => {}
        }
        if self.frames.is_empty() && self.single_image {
            return Err(LandmarksError::NoPoints);
        }
        let expected = self.point_count();
        let (mx, my) = (OUTSIDE_MARGIN * w as f64, OUTSIDE_MARGIN * h as f64);
        let mut previous: Option<usize> = None;
        for (frame, points) in &self.frames {
            if let Some(p) = previous {
                if *frame <= p {
                    return Err(LandmarksError::FrameOrder {
                        previous: p,
                        got: *frame,
                    });
                }
            }
            previous = Some(*frame);
            let Some(points) = points else { continue };
            let context = if self.single_image {
                "image".to_string()
            } else {
                format!("frame {frame}")
            };
            if points.len() != expected {
                return Err(LandmarksError::PointCount {
                    context,
                    scheme: self.scheme,
                    expected,
                    got: points.len(),
                });
            }
            // A face covering at most one pixel of an image larger than a thumbnail is a file
            // of coordinates normalised to [0, 1] (MediaPipe's raw output), not pixels.
            let unit = |v: f64| (0.0..=1.0).contains(&v);
            if w > 16
                && h > 16
                && points.len() >= 3
                && points.iter().all(|&[x, y]| unit(x) && unit(y))
            {
                return Err(LandmarksError::Normalised { context, w, h });
            }
            for (point, &[x, y]) in points.iter().enumerate() {
                if !x.is_finite() || !y.is_finite() {
                    return Err(LandmarksError::NonFinite {
                        context,
                        point,
                        x,
                        y,
                    });
                }
                if x < -mx || x > w as f64 + mx || y < -my || y > h as f64 + my {
                    return Err(LandmarksError::OutsideImage {
                        context,
                        point,
                        x,
                        y,
                        w,
                        h,
                    });
                }
            }
        }
        Ok(())
    }
}
