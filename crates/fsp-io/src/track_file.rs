//! Result writers: one [`FrameRecord`] per tracked frame, as CSV or JSON, written atomically.
//!
//! CSV: a header of exactly [`CSV_COLUMNS`], one row per frame; `converged` is `1`/`0`; a value
//! that is NaN in memory (a lost frame's parameters) is an empty cell; `low_confidence` is `1`/`0`.
//! Files written before the occlusion columns (the first [`CSV_COLUMNS_BEFORE_OCCLUSION`]) are
//! read too, with `mouth_outliers` NaN and `low_confidence` false, and files written before the
//! expression columns (the first [`CSV_COLUMNS_BEFORE_EXPRESSIONS`]) or before `mouth_left` and
//! `smile_left` (the first [`CSV_COLUMNS_BEFORE_SIDEWAYS`]) with those NaN. JSON:
//! `{"meta": TrackMeta, "columns": [...], "frames": [{column: value, ...}, ...]}` with NaN
//! written as `null`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize};

pub use crate::atomic::write_atomic;
use fsp_core::model::{EXPRESSION_NAMES, N_EXPRESSIONS};

/// The CSV columns before the expressions, in order.
const BASE_COLUMNS: [&str; CSV_COLUMNS_BEFORE_EXPRESSIONS] = [
    "frame",
    "time_s",
    "jaw_opening",
    "lip_rounding",
    "lip_closure",
    "lip_raising",
    "rot_x_deg",
    "rot_y_deg",
    "rot_z_deg",
    "tx",
    "ty",
    "tz",
    "cost",
    "iterations",
    "pixels",
    "converged",
    "lip_aperture_mm",
    "lip_width_mm",
    "lip_protrusion_mm",
    "jaw_drop_mm",
    "mouth_outliers",
    "low_confidence",
];
/// The CSV columns, in order: [`BASE_COLUMNS`], then the expressions that are not speech
/// ([`fsp_core::model::EXPRESSION_NAMES`]: `smile` … `smile_left`).
pub const CSV_COLUMNS: [&str; CSV_COLUMNS_BEFORE_EXPRESSIONS + N_EXPRESSIONS] = {
    let mut c = [""; CSV_COLUMNS_BEFORE_EXPRESSIONS + N_EXPRESSIONS];
    let mut i = 0;
    while i < c.len() {
        c[i] = if i < CSV_COLUMNS_BEFORE_EXPRESSIONS {
            BASE_COLUMNS[i]
        } else {
            EXPRESSION_NAMES[i - CSV_COLUMNS_BEFORE_EXPRESSIONS]
        };
        i += 1;
    }
    c
};
/// How many of [`CSV_COLUMNS`] a file written before `mouth_outliers` and `low_confidence` has.
pub const CSV_COLUMNS_BEFORE_OCCLUSION: usize = 20;
/// How many of [`CSV_COLUMNS`] a file written before the expression columns has.
pub const CSV_COLUMNS_BEFORE_EXPRESSIONS: usize = 22;
/// How many of [`CSV_COLUMNS`] a file written before `mouth_left` and `smile_left` has.
pub const CSV_COLUMNS_BEFORE_SIDEWAYS: usize = 28;

/// What was measured on one frame. NaN marks a value not measured (a lost frame).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FrameRecord {
    pub frame: usize,
    #[serde(deserialize_with = "nan_if_null")]
    pub time_s: f64,
    /// Facial speech parameters (σ units).
    #[serde(deserialize_with = "nan_if_null")]
    pub jaw_opening: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub lip_rounding: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub lip_closure: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub lip_raising: f64,
    /// Head rotation (degrees) and translation (mm, camera frame).
    #[serde(deserialize_with = "nan_if_null")]
    pub rot_x_deg: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub rot_y_deg: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub rot_z_deg: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub tx: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub ty: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub tz: f64,
    /// Final objective E (eq. 9), LM iterations, pixels the model covered, LM convergence.
    #[serde(deserialize_with = "nan_if_null")]
    pub cost: f64,
    pub iterations: u32,
    pub pixels: u64,
    pub converged: bool,
    /// Articulatory measurements on the fitted mesh (mm).
    #[serde(deserialize_with = "nan_if_null")]
    pub lip_aperture_mm: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub lip_width_mm: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub lip_protrusion_mm: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub jaw_drop_mm: f64,
    /// Share of the mouth that was outside the image or whose pixels were outliers of the robust
    /// error (0–1; NaN in a lost frame and in files written before it was measured).
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub mouth_outliers: f64,
    /// The model did not match the mouth (hidden by a hand, a microphone or the frame's edge, or
    /// a broad smile): the values of this frame are of low confidence.
    #[serde(default)]
    pub low_confidence: bool,
    /// The expressions that are not speech (weights of ICT-FaceKit's expressions, 0 = the
    /// adaptation frame's face, 1 = the full expression; `fsp_core::model::EXPRESSION_RECIPES`):
    /// NaN where they were not tracked (`--expressions off`, `auto` on a clip without them)
    /// and in a lost frame.
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub smile: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub frown: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub cheek_raise: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub eye_closure: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub brow_raise: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub brow_lower: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub mouth_left: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub smile_left: f64,
}

fn nan() -> f64 {
    f64::NAN
}

fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl FrameRecord {
    /// A frame where tracking was lost: every measured value NaN, 0 iterations and pixels.
    pub fn lost(frame: usize, time_s: f64) -> FrameRecord {
        let nan = f64::NAN;
        FrameRecord {
            frame,
            time_s,
            jaw_opening: nan,
            lip_rounding: nan,
            lip_closure: nan,
            lip_raising: nan,
            rot_x_deg: nan,
            rot_y_deg: nan,
            rot_z_deg: nan,
            tx: nan,
            ty: nan,
            tz: nan,
            cost: nan,
            iterations: 0,
            pixels: 0,
            converged: false,
            lip_aperture_mm: nan,
            lip_width_mm: nan,
            lip_protrusion_mm: nan,
            jaw_drop_mm: nan,
            mouth_outliers: nan,
            low_confidence: false,
            smile: nan,
            frown: nan,
            cheek_raise: nan,
            eye_closure: nan,
            brow_raise: nan,
            brow_lower: nan,
            mouth_left: nan,
            smile_left: nan,
        }
    }

    /// The expressions that are not speech, in [`CSV_COLUMNS`]' order (`smile` … `smile_left`).
    pub fn expressions(&self) -> [f64; N_EXPRESSIONS] {
        [
            self.smile,
            self.frown,
            self.cheek_raise,
            self.eye_closure,
            self.brow_raise,
            self.brow_lower,
            self.mouth_left,
            self.smile_left,
        ]
    }

    /// The four FSP (σ units), in [`crate::FSP_NAMES`]'s order; NaN in a lost frame.
    pub fn fsp(&self) -> [f64; 4] {
        [
            self.jaw_opening,
            self.lip_rounding,
            self.lip_closure,
            self.lip_raising,
        ]
    }

    /// The head pose (rotation in radians, translation in mm); NaN in a lost frame.
    pub fn pose(&self) -> fsp_core::camera::Pose {
        fsp_core::camera::Pose {
            rotation: [self.rot_x_deg, self.rot_y_deg, self.rot_z_deg].map(f64::to_radians),
            translation: [self.tx, self.ty, self.tz],
        }
    }

    /// The tracker's parameter vector: rotation (rad), translation (mm), FSP (σ).
    pub fn params(&self) -> [f64; 10] {
        let (r, t, a) = (
            self.pose().rotation,
            [self.tx, self.ty, self.tz],
            self.fsp(),
        );
        [r[0], r[1], r[2], t[0], t[1], t[2], a[0], a[1], a[2], a[3]]
    }

    /// True when the speech parameters were not measured.
    pub fn is_lost(&self) -> bool {
        self.jaw_opening.is_nan()
    }

    /// The f64 columns in CSV order, with the columns before them (`frame`) and the integer and
    /// bool columns left out.
    fn floats(&self) -> [f64; 25] {
        [
            self.time_s,
            self.jaw_opening,
            self.lip_rounding,
            self.lip_closure,
            self.lip_raising,
            self.rot_x_deg,
            self.rot_y_deg,
            self.rot_z_deg,
            self.tx,
            self.ty,
            self.tz,
            self.cost,
            self.lip_aperture_mm,
            self.lip_width_mm,
            self.lip_protrusion_mm,
            self.jaw_drop_mm,
            self.mouth_outliers,
            self.smile,
            self.frown,
            self.cheek_raise,
            self.eye_closure,
            self.brow_raise,
            self.brow_lower,
            self.mouth_left,
            self.smile_left,
        ]
    }

    /// Equal field by field, NaN equal to NaN (for tests and comparisons).
    pub fn same_as(&self, other: &FrameRecord) -> bool {
        let eq = |a: f64, b: f64| a == b || (a.is_nan() && b.is_nan());
        self.frame == other.frame
            && self.iterations == other.iterations
            && self.pixels == other.pixels
            && self.converged == other.converged
            && self.low_confidence == other.low_confidence
            && self
                .floats()
                .iter()
                .zip(other.floats())
                .all(|(&a, b)| eq(a, b))
    }
}

/// Pinhole intrinsics (pixels) of the camera the video was tracked with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraMeta {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// What a result file was made from and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackMeta {
    pub fsp_version: String,
    pub model_id: String,
    pub video: String,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    pub camera: CameraMeta,
    /// Subject adaptation details (free form).
    pub subject: serde_json::Value,
    /// Tracking options used (free form).
    pub options: serde_json::Value,
}

/// Why a result file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("cannot write {path}: {source}; check that the folder exists and is writable")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} line {line}: {message}; expected an fsp result CSV with columns {cols}", cols = CSV_COLUMNS.join(","))]
    Csv {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path} is not an fsp result JSON: {message}")]
    Json { path: PathBuf, message: String },
}

fn cell(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

/// The CSV text of `records` (header + one line per record).
pub fn to_csv_string(records: &[FrameRecord]) -> String {
    let rows = records.iter().map(|r| {
        let f = r.floats();
        let mut row: Vec<String> = Vec::with_capacity(CSV_COLUMNS.len());
        row.push(r.frame.to_string());
        row.extend(f[..12].iter().map(|&v| cell(v)));
        row.push(r.iterations.to_string());
        row.push(r.pixels.to_string());
        row.push(if r.converged { "1" } else { "0" }.to_string());
        row.extend(f[12..17].iter().map(|&v| cell(v)));
        row.push(if r.low_confidence { "1" } else { "0" }.to_string());
        row.extend(f[17..].iter().map(|&v| cell(v)));
        row
    });
    crate::csv_text::write_rows(&CSV_COLUMNS, rows)
}

/// Writes `records` as CSV, atomically.
pub fn write_csv(path: impl AsRef<Path>, records: &[FrameRecord]) -> Result<(), OutputError> {
    write_atomic(path.as_ref(), to_csv_string(records).as_bytes())
}

/// Parses a CSV written by [`write_csv`] (empty cells become NaN).
pub fn read_csv(path: impl AsRef<Path>) -> Result<Vec<FrameRecord>, OutputError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| OutputError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_csv(&text).map_err(|(line, message)| OutputError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    })
}

/// Parses CSV text; errors are `(1-based line, message)`.
pub fn parse_csv(text: &str) -> Result<Vec<FrameRecord>, (usize, String)> {
    let rows = crate::csv_text::read_rows(text)?;
    let mut rows = rows.into_iter();
    let header = rows.next().map(|(_, h)| h).unwrap_or_default();
    let n = header.len();
    if !(header == CSV_COLUMNS
        || header == CSV_COLUMNS[..CSV_COLUMNS_BEFORE_SIDEWAYS]
        || header == CSV_COLUMNS[..CSV_COLUMNS_BEFORE_EXPRESSIONS]
        || header == CSV_COLUMNS[..CSV_COLUMNS_BEFORE_OCCLUSION])
    {
        return Err((1, format!("unexpected header {:?}", header.join(","))));
    }
    let mut records = Vec::new();
    for (line_no, cells) in rows {
        if cells.len() != n {
            let msg = format!("{} cells, expected {n}", cells.len());
            return Err((line_no, msg));
        }
        let bad = |col: usize| {
            (
                line_no,
                format!("bad {} value {:?}", CSV_COLUMNS[col], cells[col]),
            )
        };
        let float = |col: usize| -> Result<f64, (usize, String)> {
            match cells[col].as_str() {
                "" => Ok(f64::NAN),
                s => s.parse().map_err(|_| bad(col)),
            }
        };
        let flag = |col: usize| match cells[col].as_str() {
            "1" => Ok(true),
            "0" => Ok(false),
            _ => Err(bad(col)),
        };
        let converged = flag(15)?;
        records.push(FrameRecord {
            frame: cells[0].parse().map_err(|_| bad(0))?,
            time_s: float(1)?,
            jaw_opening: float(2)?,
            lip_rounding: float(3)?,
            lip_closure: float(4)?,
            lip_raising: float(5)?,
            rot_x_deg: float(6)?,
            rot_y_deg: float(7)?,
            rot_z_deg: float(8)?,
            tx: float(9)?,
            ty: float(10)?,
            tz: float(11)?,
            cost: float(12)?,
            iterations: cells[13].parse().map_err(|_| bad(13))?,
            pixels: cells[14].parse().map_err(|_| bad(14))?,
            converged,
            lip_aperture_mm: float(16)?,
            lip_width_mm: float(17)?,
            lip_protrusion_mm: float(18)?,
            jaw_drop_mm: float(19)?,
            mouth_outliers: if n > 20 { float(20)? } else { f64::NAN },
            low_confidence: n > 21 && flag(21)?,
            smile: if n > 22 { float(22)? } else { f64::NAN },
            frown: if n > 23 { float(23)? } else { f64::NAN },
            cheek_raise: if n > 24 { float(24)? } else { f64::NAN },
            eye_closure: if n > 25 { float(25)? } else { f64::NAN },
            brow_raise: if n > 26 { float(26)? } else { f64::NAN },
            brow_lower: if n > 27 { float(27)? } else { f64::NAN },
            mouth_left: if n > 28 { float(28)? } else { f64::NAN },
            smile_left: if n > 29 { float(29)? } else { f64::NAN },
        });
    }
    Ok(records)
}

#[derive(Serialize)]
struct JsonOut<'a> {
    meta: &'a TrackMeta,
    columns: [&'static str; CSV_COLUMNS.len()],
    frames: &'a [FrameRecord],
}

#[derive(Deserialize)]
struct JsonIn {
    meta: TrackMeta,
    frames: Vec<FrameRecord>,
}

/// Writes `{"meta", "columns", "frames"}` JSON (NaN as null), atomically.
pub fn write_json(
    path: impl AsRef<Path>,
    meta: &TrackMeta,
    records: &[FrameRecord],
) -> Result<(), OutputError> {
    let doc = JsonOut {
        meta,
        columns: CSV_COLUMNS,
        frames: records,
    };
    let mut text = serde_json::to_string_pretty(&doc).expect("results serialise");
    text.push('\n');
    write_atomic(path.as_ref(), text.as_bytes())
}

/// Reads a file written by [`write_json`] (null becomes NaN).
pub fn read_json(path: impl AsRef<Path>) -> Result<(TrackMeta, Vec<FrameRecord>), OutputError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| OutputError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_json(&text).map_err(|message| OutputError::Json {
        path: path.to_path_buf(),
        message,
    })
}

/// Parses the text of a file written by [`write_json`] (null becomes NaN); the error is a
/// message without the path.
pub fn parse_json(text: &str) -> Result<(TrackMeta, Vec<FrameRecord>), String> {
    let doc: JsonIn = serde_json::from_str(text).map_err(|e| e.to_string())?;
    Ok((doc.meta, doc.frames))
}
