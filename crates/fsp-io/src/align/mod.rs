//! Readers of time alignments: GRID `.align` word alignments and Praat TextGrids (what `fsp plot`
//! draws under the curves and time-warps several tracks on).
//!
//! * GRID: one `START END WORD` a line, integer times in 1/1000 of a 25 fps frame (seconds =
//!   value / 25000), as `eval/evaluate.py` reads them; `sil` is silence and `sp` a short pause.
//! * Praat TextGrid, text formats "long" (`xmin = 0`, `item [1]:`, `intervals [1]:` …) and
//!   "short" (the values alone), in UTF-8 (with or without a byte-order mark), UTF-16 with a
//!   byte-order mark (as Praat writes non-ASCII text), or Latin-1 (older files: bytes that are
//!   not UTF-8). Strings double their quotes (`"say ""hi"""`). Interval tiers are returned;
//!   point tiers (TextTier) are read and skipped.
//!
//! Every time is checked: finite, start ≤ end, and each interval starting no earlier than the one
//! before it ended. Errors carry the 1-based line number.
//!
//! One file per format: `grid` (GRID `.align`), `textgrid` (Praat), and `encoding` (the text of
//! a file's bytes); here the intervals, tiers, errors and the checks they share.

mod encoding;
mod grid;
mod textgrid;

pub use encoding::decode_text;
pub use grid::parse_grid_align;
pub use textgrid::{looks_like_textgrid, parse_textgrid, parse_textgrid_bytes};

/// One labelled stretch of time.
#[derive(Debug, Clone, PartialEq)]
pub struct Interval {
    pub start_s: f64,
    pub end_s: f64,
    pub label: String,
}

impl Interval {
    /// The stretch from `start_s` to `end_s` (seconds) labelled `label`.
    pub fn new(start_s: f64, end_s: f64, label: impl Into<String>) -> Self {
        Interval {
            start_s,
            end_s,
            label: label.into(),
        }
    }

    /// True for a label that marks no speech: empty, `sil` or `sp` (any case, spaces ignored).
    pub fn is_silence(&self) -> bool {
        is_silence(&self.label)
    }
}

/// True for a label that marks no speech: empty, `sil` or `sp` (any case, spaces ignored).
pub fn is_silence(label: &str) -> bool {
    let l = label.trim();
    l.is_empty() || l.eq_ignore_ascii_case("sil") || l.eq_ignore_ascii_case("sp")
}

/// A TextGrid interval tier.
#[derive(Debug, Clone, PartialEq)]
pub struct Tier {
    pub name: String,
    pub intervals: Vec<Interval>,
}

/// Why an alignment could not be read: the 1-based line and what was wrong there.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: {message}")]
pub struct AlignError {
    pub line: usize,
    pub message: String,
}

fn err<T>(line: usize, message: impl Into<String>) -> Result<T, AlignError> {
    Err(AlignError {
        line,
        message: message.into(),
    })
}

/// Tolerance (s) on "each interval starts no earlier than the one before ended": text times
/// rounded differently on either side of a boundary are not an overlap.
const OVERLAP_TOLERANCE_S: f64 = 1e-6;

fn check_interval(
    line: usize,
    prev_end: Option<f64>,
    start: f64,
    end: f64,
) -> Result<(), AlignError> {
    if !start.is_finite() || !end.is_finite() {
        return err(
            line,
            format!("time {start} .. {end} is not a finite number"),
        );
    }
    if start > end {
        return err(
            line,
            format!("interval starts ({start} s) after it ends ({end} s)"),
        );
    }
    if let Some(p) = prev_end {
        if start < p - OVERLAP_TOLERANCE_S {
            return err(
                line,
                format!(
                    "interval starts at {start} s, before the previous one ended ({p} s); \
                     intervals must be in time order without overlaps"
                ),
            );
        }
    }
    Ok(())
}
