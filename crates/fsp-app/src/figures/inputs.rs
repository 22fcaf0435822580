//! The inputs of a figure: result CSVs and word or phone alignments (GRID `.align`, Praat
//! TextGrid).

use std::path::Path;

use fsp_io::align::{self, Interval};
use fsp_io::FrameRecord;

use super::{FigureError, PlotWarning};

/// The records of the result CSV at `path`, which must have frames (an all-lost track is drawn,
/// with a warning).
pub fn read_track(
    path: &Path,
    mut warn: impl FnMut(PlotWarning),
) -> Result<Vec<FrameRecord>, FigureError> {
    if !path.exists() {
        return Err(FigureError::NoTrack {
            path: path.to_path_buf(),
        });
    }
    let records = fsp_io::track_file::read_csv(path).map_err(FigureError::Track)?;
    if records.is_empty() {
        return Err(FigureError::EmptyTrack {
            path: path.to_path_buf(),
        });
    }
    if records.iter().all(FrameRecord::is_lost) {
        warn(PlotWarning::AllLost {
            track: path.to_path_buf(),
        });
    }
    Ok(records)
}

/// The end of a track in seconds: its last frame's time plus one frame (the median step).
pub(super) fn track_end(track: &[FrameRecord]) -> f64 {
    let times: Vec<f64> = track
        .iter()
        .map(|r| r.time_s)
        .filter(|t| t.is_finite())
        .collect();
    let mut steps: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    steps.sort_by(f64::total_cmp);
    let frame = steps.get(steps.len() / 2).copied().unwrap_or(0.04);
    times.last().copied().unwrap_or(0.0) + frame
}

/// The intervals of a GRID `.align` or of a Praat TextGrid's tier `tier` (default: its first
/// interval tier); the two are told apart by content. A GRID file has no tiers: `tier` is then
/// ignored, with a warning.
pub fn read_alignment(
    path: &Path,
    tier: Option<&str>,
    mut warn: impl FnMut(PlotWarning),
) -> Result<Vec<Interval>, FigureError> {
    let bytes = std::fs::read(path).map_err(|source| FigureError::ReadAlignment {
        path: path.to_path_buf(),
        source,
    })?;
    let text = align::decode_text(&bytes).map_err(|error| FigureError::Encoding {
        path: path.to_path_buf(),
        error,
    })?;
    if align::looks_like_textgrid(&text) {
        return textgrid_tier(path, &text, tier);
    }
    if let Some(name) = tier {
        warn(PlotWarning::TierIgnored {
            alignment: path.to_path_buf(),
            tier: name.to_string(),
        });
    }
    align::parse_grid_align(&text).map_err(|error| FigureError::GridAlign {
        path: path.to_path_buf(),
        error,
    })
}

/// The intervals of the TextGrid `text`'s tier `tier` (default: the first interval tier).
fn textgrid_tier(
    path: &Path,
    text: &str,
    tier: Option<&str>,
) -> Result<Vec<Interval>, FigureError> {
    let tiers = align::parse_textgrid(text).map_err(|error| FigureError::TextGrid {
        path: path.to_path_buf(),
        error,
    })?;
    if tiers.is_empty() {
        return Err(FigureError::NoIntervalTier {
            path: path.to_path_buf(),
        });
    }
    let chosen = match tier {
        None => &tiers[0],
        Some(name) => {
            tiers
                .iter()
                .find(|t| t.name == name)
                .ok_or_else(|| FigureError::NoSuchTier {
                    path: path.to_path_buf(),
                    tier: name.to_string(),
                    names: tiers
                        .iter()
                        .map(|t| format!("{:?}", t.name))
                        .collect::<Vec<_>>()
                        .join(", "),
                })?
        }
    };
    Ok(chosen.intervals.clone())
}
