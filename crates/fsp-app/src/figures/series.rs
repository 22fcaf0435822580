//! A figure's data: one [`Series`] per track (its times, warped onto the first track's words
//! when aligned, and its four FSP), the intervals drawn under the panels, the time range and the
//! title.

use std::path::Path;

use fsp_io::align::Interval;
use fsp_io::FrameRecord;
use plotters::style::RGBColor;

use super::inputs::track_end;
use super::{FigureError, PlotOptions};

/// Track colours, as the paper's Figs. 5 and 6 (subject 1 red, 2 blue, 3 black), then more.
const COLOURS: [RGBColor; 6] = [
    RGBColor(215, 25, 28),
    RGBColor(30, 80, 200),
    RGBColor(0, 0, 0),
    RGBColor(0, 140, 60),
    RGBColor(230, 130, 0),
    RGBColor(140, 40, 170),
];

/// One track as drawn: its name, times (warped when aligned) and the four FSP (NaN: lost).
#[derive(Debug)]
pub(super) struct Series {
    pub name: String,
    pub times: Vec<f64>,
    pub fsp: [Vec<f64>; 4],
    pub colour: RGBColor,
}

/// Everything a figure shows.
#[derive(Debug)]
pub(super) struct Figure {
    pub title: String,
    pub series: Vec<Series>,
    /// The intervals drawn under the panels (the first track's alignment).
    pub intervals: Vec<Interval>,
    pub x_range: (f64, f64),
    pub size: (u32, u32),
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

fn words(al: &[Interval]) -> Vec<&Interval> {
    al.iter().filter(|i| !i.is_silence()).collect()
}

fn fsp_columns(track: &[FrameRecord]) -> [Vec<f64>; 4] {
    [
        track.iter().map(|r| r.jaw_opening).collect(),
        track.iter().map(|r| r.lip_rounding).collect(),
        track.iter().map(|r| r.lip_closure).collect(),
        track.iter().map(|r| r.lip_raising).collect(),
    ]
}

/// The figure of `tracks` with their alignments `aligns` (the same order as `o.tracks` and
/// `o.alignments`).
pub(super) fn figure(
    o: &PlotOptions,
    tracks: &[Vec<FrameRecord>],
    aligns: &[Vec<Interval>],
) -> Result<Figure, FigureError> {
    let n = tracks.len();
    let aligned = n > 1 && !aligns.is_empty();
    let mut series = Vec::with_capacity(n);
    for (i, track) in tracks.iter().enumerate() {
        let mut times: Vec<f64> = track.iter().map(|r| r.time_s).collect();
        if aligned && i > 0 {
            let (al, reference) = (&o.alignments[i], &o.alignments[0]);
            let map = warp(&aligns[i], al, &aligns[0], reference, o.any_words)?;
            for t in &mut times {
                *t = map.apply(*t);
            }
        }
        series.push(Series {
            name: stem(&o.tracks[i]),
            times,
            fsp: fsp_columns(track),
            colour: if n == 1 {
                RGBColor(0, 0, 0)
            } else {
                COLOURS[i % COLOURS.len()]
            },
        });
    }
    let intervals = aligns.first().cloned().unwrap_or_default();
    let x_range = time_range(&series, tracks, &intervals)?;
    let title = o.title.clone().unwrap_or_else(|| {
        if aligned {
            format!(
                "{} tracks time-aligned on the words of {}",
                n,
                stem(&o.alignments[0])
            )
        } else {
            series
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        }
    });
    Ok(Figure {
        title,
        series,
        intervals,
        x_range,
        size: (o.width, o.height),
    })
}

/// The time axis: every series from its first frame to one frame past its last, and the
/// intervals; at least a millisecond.
fn time_range(
    series: &[Series],
    tracks: &[Vec<FrameRecord>],
    intervals: &[Interval],
) -> Result<(f64, f64), FigureError> {
    let mut x0 = f64::INFINITY;
    let mut x1 = f64::NEG_INFINITY;
    for (s, track) in series.iter().zip(tracks) {
        let first = s.times.iter().copied().find(|t| t.is_finite());
        let last = s.times.iter().rev().copied().find(|t| t.is_finite());
        if let (Some(f), Some(l)) = (first, last) {
            x0 = x0.min(f);
            x1 = x1.max(l + (track_end(track) - track.last().map_or(l, |r| r.time_s)));
        }
    }
    if let (Some(f), Some(l)) = (intervals.first(), intervals.last()) {
        x0 = x0.min(f.start_s);
        x1 = x1.max(l.end_s);
    }
    if !x0.is_finite() || !x1.is_finite() {
        return Err(FigureError::NoTimes);
    }
    if x1 - x0 < 1e-3 {
        x1 = x0 + 1e-3;
    }
    Ok((x0, x1))
}

/// A monotone piecewise-linear time map through anchor points (shifted beyond the ends).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Warp {
    anchors: Vec<(f64, f64)>,
}

impl Warp {
    /// Where time `t` goes (NaN stays NaN).
    pub(super) fn apply(&self, t: f64) -> f64 {
        let a = &self.anchors;
        if !t.is_finite() || a.is_empty() {
            return t;
        }
        if t <= a[0].0 {
            return t + (a[0].1 - a[0].0);
        }
        let last = a[a.len() - 1];
        if t >= last.0 {
            return t + (last.1 - last.0);
        }
        let k = a.partition_point(|p| p.0 <= t).clamp(1, a.len() - 1);
        let (p, q) = (a[k - 1], a[k]);
        p.1 + (t - p.0) * (q.1 - p.1) / (q.0 - p.0)
    }
}

/// The map of `al`'s time onto `reference`'s: word starts and ends to word starts and ends,
/// words matched in order (by label unless `any_words`). The paths name the alignments in
/// errors.
pub(super) fn warp(
    al: &[Interval],
    al_path: &Path,
    reference: &[Interval],
    ref_path: &Path,
    any_words: bool,
) -> Result<Warp, FigureError> {
    let (w, r) = (words(al), words(reference));
    if r.is_empty() {
        return Err(FigureError::NoWords {
            path: ref_path.to_path_buf(),
        });
    }
    if !any_words {
        for (k, (x, y)) in w.iter().zip(&r).enumerate() {
            if !x.label.trim().eq_ignore_ascii_case(y.label.trim()) {
                return Err(FigureError::WordMismatch {
                    path: al_path.to_path_buf(),
                    number: k + 1,
                    label: x.label.clone(),
                    reference: ref_path.to_path_buf(),
                    reference_label: y.label.clone(),
                    reference_start_s: y.start_s,
                });
            }
        }
    }
    if w.len() != r.len() {
        let k = r.len().min(w.len());
        let (longer, path) = if w.len() > r.len() {
            (&w, al_path)
        } else {
            (&r, ref_path)
        };
        return Err(FigureError::WordCount {
            path: al_path.to_path_buf(),
            words: w.len(),
            reference: ref_path.to_path_buf(),
            reference_words: r.len(),
            number: k + 1,
            label: longer[k].label.clone(),
            only_in: path.to_path_buf(),
        });
    }
    let mut anchors: Vec<(f64, f64)> = Vec::with_capacity(2 * w.len());
    for (x, y) in w.iter().zip(&r) {
        for p in [(x.start_s, y.start_s), (x.end_s, y.end_s)] {
            match anchors.last() {
                Some(l) if p.0 <= l.0 || p.1 < l.1 => {}
                _ => anchors.push(p),
            }
        }
    }
    Ok(Warp { anchors })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warp_maps_word_boundaries_onto_the_reference() {
        let reference = vec![
            Interval::new(0.0, 0.5, "sil"),
            Interval::new(0.5, 1.0, "bin"),
            Interval::new(1.0, 2.0, "blue"),
        ];
        let other = vec![
            Interval::new(0.0, 0.2, "sil"),
            Interval::new(0.2, 0.4, "bin"),
            Interval::new(0.4, 0.6, "blue"),
            Interval::new(0.6, 1.0, "sp"),
        ];
        let (p, q) = (Path::new("b.align"), Path::new("a.align"));
        let m = warp(&other, p, &reference, q, false).unwrap();
        for (t, want) in [
            (0.2, 0.5),
            (0.3, 0.75),
            (0.4, 1.0),
            (0.5, 1.5),
            (0.6, 2.0),
            (0.0, 0.3),
            (1.0, 2.4),
        ] {
            assert!(
                (m.apply(t) - want).abs() < 1e-12,
                "{t} -> {} != {want}",
                m.apply(t)
            );
        }
        assert!(m.apply(f64::NAN).is_nan());
        let mismatch = vec![
            Interval::new(0.2, 0.4, "bin"),
            Interval::new(0.4, 0.6, "red"),
        ];
        let e = warp(&mismatch, p, &reference, q, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("word 2 is \"red\"") && e.contains("\"blue\"") && e.contains("b.align"),
            "{e}"
        );
        assert!(warp(&mismatch, p, &reference, q, true).is_ok());
        let short = vec![Interval::new(0.2, 0.4, "bin")];
        let e = warp(&short, p, &reference, q, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("word 2 (\"blue\") is in a.align only"), "{e}");
    }
}
