//! FSP curves over time (`fsp plot`, Python's `fsp.plot`): the four FSP of a track in four
//! stacked panels that share the time axis (paper Fig. 5), with the words or phones of an
//! alignment drawn under them; or several tracks time-aligned on the same words (paper Fig. 6):
//! each track's time is warped, piecewise linearly between word boundaries, onto the first
//! track's alignment. And the model's own figure (paper Fig. 1, `fsp model figure`,
//! [`model_figure`]).
//!
//! PNG or SVG (by the extension of [`PlotOptions::out`]), drawn with plotters. Text uses the
//! font embedded in the binary (assets/DejaVuSans.ttf), never the system's, so figures look the
//! same everywhere. Everything is drawn in memory and written atomically: a failure leaves no
//! file behind.
//!
//! # Layout
//! This file holds the options, the warnings, the errors and [`plot`]; `inputs.rs` reads the
//! tracks and alignments; `series.rs` makes the figure's data (the curves, the time warp, the
//! time range, the title); `draw.rs` draws it; `model.rs` renders the model's modes (Fig. 1).
//!
//! ```
//! use fsp_app::figures::{plot, FigureError, PlotOptions};
//!
//! // The image type comes from the output's extension, checked before any input is read.
//! let options = PlotOptions::new(vec!["a.csv".into()], "fsp.jpg");
//! let e = plot(&options, |_| {}).unwrap_err();
//! assert!(matches!(e, FigureError::Format { .. }));
//! ```

mod draw;
mod inputs;
mod model;
mod series;

use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

use fsp_io::align::AlignError;
use fsp_io::OutputError;

pub use inputs::{read_alignment, read_track};
pub use model::{model_figure, write_model_figure};

/// The widths a figure may have, in pixels.
pub const WIDTHS: RangeInclusive<u32> = 400..=8000;
/// The heights a figure may have, in pixels.
pub const HEIGHTS: RangeInclusive<u32> = 300..=8000;

/// What [`plot`] draws, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotOptions {
    /// Result CSVs of `fsp track`/`fsp batch`; several are drawn together, one colour each, and
    /// time-aligned on words when each has an alignment.
    pub tracks: Vec<PathBuf>,
    /// Word or phone alignments (GRID `.align` or Praat TextGrid): one per track, in the same
    /// order, or none.
    pub alignments: Vec<PathBuf>,
    /// The TextGrid interval tier to draw and align on (`None`: the first interval tier).
    pub tier: Option<String>,
    /// The image: `.png` or `.svg`.
    pub out: PathBuf,
    /// Match the words of several tracks by position only (labels may differ).
    pub any_words: bool,
    /// Title above the panels (`None`: the tracks' file names, or what they are aligned on).
    pub title: Option<String>,
    /// Image width in pixels ([`WIDTHS`]).
    pub width: u32,
    /// Image height in pixels ([`HEIGHTS`]).
    pub height: u32,
}

impl PlotOptions {
    /// `tracks` drawn into `out` with the defaults: no alignment, 1200×900 pixels.
    pub fn new(tracks: Vec<PathBuf>, out: impl Into<PathBuf>) -> PlotOptions {
        PlotOptions {
            tracks,
            alignments: Vec::new(),
            tier: None,
            out: out.into(),
            any_words: false,
            title: None,
            width: 1200,
            height: 900,
        }
    }
}

/// An image type [`plot`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    Svg,
}

/// Something [`plot`] draws anyway but the user should know.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotWarning {
    #[error("{}: every frame is lost; its curves are empty", track.display())]
    AllLost { track: PathBuf },
    #[error("{}: a GRID alignment has no tiers; --tier {tier:?} is ignored for it", alignment.display())]
    TierIgnored { alignment: PathBuf, tier: String },
    #[error("{}: intervals run to {end_s:.3} s, past the end of {} ({track_end_s:.3} s); drawn anyway", alignment.display(), track.display())]
    PastEnd {
        alignment: PathBuf,
        end_s: f64,
        track: PathBuf,
        track_end_s: f64,
    },
}

/// Why a figure cannot be drawn. The message names the input and the fix.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    #[error("--out {}: unknown image type; name the output .png or .svg", out.display())]
    Format { out: PathBuf },
    #[error("the image is {width}x{height} pixels: give a width of 400 to 8000 and a height of 300 to 8000")]
    Size { width: u32, height: u32 },
    #[error("{tracks} track(s) but {alignments} --align file(s): give one --align per track, in the same order as the tracks, or none")]
    AlignmentCount { tracks: usize, alignments: usize },
    #[error("{}: no such file; give a result CSV written by `fsp track` or `fsp batch`", path.display())]
    NoTrack { path: PathBuf },
    /// A track file that is not an fsp result CSV.
    #[error(transparent)]
    Track(OutputError),
    #[error("{}: the track has no frames; give a result CSV of a tracked video", path.display())]
    EmptyTrack { path: PathBuf },
    #[error("cannot read --align {}; give a GRID .align file or a Praat TextGrid", path.display())]
    ReadAlignment {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} {error}; save it as UTF-8 or UTF-16 text", path.display())]
    Encoding { path: PathBuf, error: AlignError },
    #[error("{} {error}; expected a Praat TextGrid (long or short text format)", path.display())]
    TextGrid { path: PathBuf, error: AlignError },
    #[error("{}: the TextGrid has no interval tier; add one in Praat (words or phones)", path.display())]
    NoIntervalTier { path: PathBuf },
    #[error("{}: no interval tier named {tier:?}; its interval tiers are {names}; pass one of them to --tier", path.display())]
    NoSuchTier {
        path: PathBuf,
        tier: String,
        /// The file's interval tiers, quoted, comma-separated.
        names: String,
    },
    #[error("{} {error}; expected a GRID .align file or a Praat TextGrid", path.display())]
    GridAlign { path: PathBuf, error: AlignError },
    #[error("the tracks have no frame with a time; give result CSVs of tracked videos")]
    NoTimes,
    #[error("{}: no words (only silences) to align the other tracks on", path.display())]
    NoWords { path: PathBuf },
    #[error("{}: word {number} is {label:?} where {} has {reference_label:?} ({reference_start_s:.3} s); {ALIGN_HINT}", path.display(), reference.display())]
    WordMismatch {
        path: PathBuf,
        /// 1-based.
        number: usize,
        label: String,
        reference: PathBuf,
        reference_label: String,
        reference_start_s: f64,
    },
    #[error("{} has {words} words and {} has {reference_words}: word {number} ({label:?}) is in {} only; {ALIGN_HINT}", path.display(), reference.display(), only_in.display())]
    WordCount {
        path: PathBuf,
        words: usize,
        reference: PathBuf,
        reference_words: usize,
        /// 1-based: the first word the other alignment lacks.
        number: usize,
        label: String,
        only_in: PathBuf,
    },
    #[error("the embedded font does not load (a broken build)")]
    Font,
    #[error("drawing the figure: {0}")]
    Draw(String),
    #[error("image buffer size")]
    Buffer,
    #[error(transparent)]
    Encode(#[from] image::ImageError),
    /// The image could not be written.
    #[error(transparent)]
    Write(OutputError),
}

const ALIGN_HINT: &str = "tracks are aligned on the same words in the same order; give alignments \
                          of the same sentence, or --any-words to match words by position";

/// The image type of `out`, by its extension.
pub fn image_format(out: &Path) -> Result<ImageFormat, FigureError> {
    match out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
    {
        Some(e) if e == "png" => Ok(ImageFormat::Png),
        Some(e) if e == "svg" => Ok(ImageFormat::Svg),
        _ => Err(FigureError::Format {
            out: out.to_path_buf(),
        }),
    }
}

/// Draws the figure `options` describe and writes it atomically to `options.out`. `warn` hears
/// of what is drawn anyway (an all-lost track, intervals past a track's end), as it is found.
pub fn plot(options: &PlotOptions, mut warn: impl FnMut(PlotWarning)) -> Result<(), FigureError> {
    let format = image_format(&options.out)?;
    let (tracks, alignments) = (&options.tracks, &options.alignments);
    if !alignments.is_empty() && alignments.len() != tracks.len() {
        return Err(FigureError::AlignmentCount {
            tracks: tracks.len(),
            alignments: alignments.len(),
        });
    }
    if !WIDTHS.contains(&options.width) || !HEIGHTS.contains(&options.height) {
        return Err(FigureError::Size {
            width: options.width,
            height: options.height,
        });
    }
    let records: Vec<_> = tracks
        .iter()
        .map(|p| read_track(p, &mut warn))
        .collect::<Result<_, _>>()?;
    let intervals: Vec<_> = alignments
        .iter()
        .map(|p| read_alignment(p, options.tier.as_deref(), &mut warn))
        .collect::<Result<_, _>>()?;
    for ((track, path), (al, al_path)) in records
        .iter()
        .zip(tracks)
        .zip(intervals.iter().zip(alignments))
    {
        let end = inputs::track_end(track);
        if let Some(last) = al.last() {
            if last.end_s > end + 1e-6 {
                warn(PlotWarning::PastEnd {
                    alignment: al_path.clone(),
                    end_s: last.end_s,
                    track: path.clone(),
                    track_end_s: end,
                });
            }
        }
    }
    let fig = series::figure(options, &records, &intervals)?;
    let bytes = match format {
        ImageFormat::Png => draw::render_png(&fig)?,
        ImageFormat::Svg => draw::render_svg(&fig)?.into_bytes(),
    };
    fsp_io::write_atomic(&options.out, &bytes).map_err(FigureError::Write)
}
