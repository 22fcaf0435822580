//! `fsp plot`: the four FSP of a track over time, in four stacked panels that share the time axis
//! (paper Fig. 5), with the words or phones of an alignment drawn under them; or several tracks
//! time-aligned on the same words (paper Fig. 6): each track's time is warped, piecewise
//! linearly between word boundaries, onto the first track's alignment.
//!
//! PNG or SVG (by the extension of `--out`), drawn with plotters. Text uses the font embedded in
//! the binary (assets/DejaVuSans.ttf), never the system's, so figures look the same everywhere.
//! Everything is drawn in memory and written atomically: a failure leaves no file behind.
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use fsp_io::align::{self, Interval};
use fsp_io::track_file::FrameRecord;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// `fsp plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Result CSV(s) of `fsp track`/`fsp batch`. Several: drawn together, one colour each,
    /// time-aligned on words when each has an --align.
    #[arg(required = true, value_name = "TRACK.csv")]
    pub tracks: Vec<PathBuf>,
    /// A word or phone alignment: a GRID `.align` file (`START END WORD`, 1/25000 s) or a Praat
    /// TextGrid. One per track, in the same order as the tracks, or none.
    #[arg(long, value_name = "FILE")]
    pub align: Vec<PathBuf>,
    /// The TextGrid interval tier to draw and align on (default: the first interval tier).
    #[arg(long, value_name = "NAME")]
    pub tier: Option<String>,
    /// Output image: `.png` or `.svg`.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Match the words of several tracks by position only (the same number of words, labels may
    /// differ): takes of the same sentence structure with other words, e.g. GRID sentences.
    #[arg(long)]
    pub any_words: bool,
    /// Title above the panels (default: the track's file name, or what the tracks are aligned on).
    #[arg(long)]
    pub title: Option<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(400..=8000))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 900, value_parser = clap::value_parser!(u32).range(300..=8000))]
    pub height: u32,
}

/// The font every figure's text is drawn with (Bitstream Vera licence, see assets/NOTICE).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// The four FSP: column, panel label.
const FSP: [(&str, &str); 4] = [
    ("jaw_opening", "FSP1 jaw opening"),
    ("lip_rounding", "FSP2 lip rounding"),
    ("lip_closure", "FSP3 lip closure"),
    ("lip_raising", "FSP4 lip raising"),
];

/// Track colours, as the paper's Figs. 5 and 6 (subject 1 red, 2 blue, 3 black), then more.
const COLOURS: [RGBColor; 6] = [
    RGBColor(215, 25, 28),
    RGBColor(30, 80, 200),
    RGBColor(0, 0, 0),
    RGBColor(0, 140, 60),
    RGBColor(230, 130, 0),
    RGBColor(140, 40, 170),
];

#[derive(Debug, Clone, Copy, PartialEq)]
enum Format {
    Png,
    Svg,
}

/// One track as drawn: its name, times (warped when aligned) and the four FSP (NaN: lost).
#[derive(Debug)]
struct Series {
    name: String,
    times: Vec<f64>,
    fsp: [Vec<f64>; 4],
    colour: RGBColor,
}

/// Everything a figure shows.
#[derive(Debug)]
struct Figure {
    title: String,
    series: Vec<Series>,
    /// The intervals drawn under the panels (the first track's alignment).
    intervals: Vec<Interval>,
    x_range: (f64, f64),
    size: (u32, u32),
}

pub fn run(a: PlotArgs) -> Result<()> {
    let format = out_format(&a.out)?;
    if !a.align.is_empty() && a.align.len() != a.tracks.len() {
        bail!(
            "{} track(s) but {} --align file(s): give one --align per track, in the same order \
             as the tracks, or none",
            a.tracks.len(),
            a.align.len()
        );
    }
    let tracks: Vec<Vec<FrameRecord>> = a
        .tracks
        .iter()
        .map(|p| read_track(p))
        .collect::<Result<_>>()?;
    let aligns: Vec<Vec<Interval>> = a
        .align
        .iter()
        .map(|p| read_alignment(p, a.tier.as_deref()))
        .collect::<Result<_>>()?;
    for ((track, path), (al, al_path)) in tracks
        .iter()
        .zip(&a.tracks)
        .zip(aligns.iter().zip(&a.align))
    {
        let end = track_end(track);
        if let Some(last) = al.last() {
            if last.end_s > end + 1e-6 {
                eprintln!(
                    "warning: {}: intervals run to {:.3} s, past the end of {} ({:.3} s); drawn anyway",
                    al_path.display(),
                    last.end_s,
                    path.display(),
                    end
                );
            }
        }
    }
    let fig = figure(&a, &tracks, &aligns)?;
    let bytes = match format {
        Format::Png => render_png(&fig)?,
        Format::Svg => render_svg(&fig)?.into_bytes(),
    };
    fsp_io::track_file::write_atomic(&a.out, &bytes)?;
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

fn out_format(out: &Path) -> Result<Format> {
    match out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
    {
        Some(e) if e == "png" => Ok(Format::Png),
        Some(e) if e == "svg" => Ok(Format::Svg),
        _ => bail!(
            "--out {}: unknown image type; name the output .png or .svg",
            out.display()
        ),
    }
}

fn read_track(path: &Path) -> Result<Vec<FrameRecord>> {
    if !path.exists() {
        bail!(
            "{}: no such file; give a result CSV written by `fsp track` or `fsp batch`",
            path.display()
        );
    }
    let records = fsp_io::track_file::read_csv(path)?;
    if records.is_empty() {
        bail!(
            "{}: the track has no frames; give a result CSV of a tracked video",
            path.display()
        );
    }
    if records.iter().all(FrameRecord::is_lost) {
        eprintln!(
            "warning: {}: every frame is lost; its curves are empty",
            path.display()
        );
    }
    Ok(records)
}

/// The end of a track in seconds: its last frame's time plus one frame.
fn track_end(track: &[FrameRecord]) -> f64 {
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

/// Reads a GRID `.align` or a Praat TextGrid (told apart by content) and returns the intervals
/// of the chosen tier.
fn read_alignment(path: &Path, tier: Option<&str>) -> Result<Vec<Interval>> {
    let bytes = std::fs::read(path).with_context(|| {
        format!(
            "cannot read --align {}; give a GRID .align file or a Praat TextGrid",
            path.display()
        )
    })?;
    let text = align::decode_text(&bytes)
        .map_err(|e| anyhow!("{} {e}; save it as UTF-8 or UTF-16 text", path.display()))?;
    if align::looks_like_textgrid(&text) {
        let tiers = align::parse_textgrid(&text).map_err(|e| {
            anyhow!(
                "{} {e}; expected a Praat TextGrid (long or short text format)",
                path.display()
            )
        })?;
        if tiers.is_empty() {
            bail!(
                "{}: the TextGrid has no interval tier; add one in Praat (words or phones)",
                path.display()
            );
        }
        let names = || {
            tiers
                .iter()
                .map(|t| format!("{:?}", t.name))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let chosen = match tier {
            None => &tiers[0],
            Some(name) => tiers.iter().find(|t| t.name == name).ok_or_else(|| {
                anyhow!(
                    "{}: no interval tier named {name:?}; its interval tiers are {}; pass one \
                     of them to --tier",
                    path.display(),
                    names()
                )
            })?,
        };
        Ok(chosen.intervals.clone())
    } else {
        if let Some(name) = tier {
            eprintln!(
                "warning: {}: a GRID alignment has no tiers; --tier {name:?} is ignored for it",
                path.display()
            );
        }
        align::parse_grid_align(&text).map_err(|e| {
            anyhow!(
                "{} {e}; expected a GRID .align file or a Praat TextGrid",
                path.display()
            )
        })
    }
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

fn figure(a: &PlotArgs, tracks: &[Vec<FrameRecord>], aligns: &[Vec<Interval>]) -> Result<Figure> {
    let n = tracks.len();
    let colour = |i: usize| {
        if n == 1 {
            RGBColor(0, 0, 0)
        } else {
            COLOURS[i % COLOURS.len()]
        }
    };
    let aligned = n > 1 && !aligns.is_empty();
    let mut series = Vec::with_capacity(n);
    for (i, track) in tracks.iter().enumerate() {
        let mut times: Vec<f64> = track.iter().map(|r| r.time_s).collect();
        if aligned && i > 0 {
            let map = warp(
                &aligns[i],
                &a.align[i],
                &aligns[0],
                &a.align[0],
                a.any_words,
            )?;
            for t in &mut times {
                *t = map.apply(*t);
            }
        }
        series.push(Series {
            name: stem(&a.tracks[i]),
            times,
            fsp: fsp_columns(track),
            colour: colour(i),
        });
    }
    let intervals = aligns.first().cloned().unwrap_or_default();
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
        bail!("the tracks have no frame with a time; give result CSVs of tracked videos");
    }
    if x1 - x0 < 1e-3 {
        x1 = x0 + 1e-3;
    }
    let title = a.title.clone().unwrap_or_else(|| {
        if aligned {
            format!(
                "{} tracks time-aligned on the words of {}",
                n,
                stem(&a.align[0])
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
        x_range: (x0, x1),
        size: (a.width, a.height),
    })
}

/// A monotone piecewise-linear time map through anchor points (shifted beyond the ends).
#[derive(Debug)]
struct Warp {
    anchors: Vec<(f64, f64)>,
}

impl Warp {
    fn apply(&self, t: f64) -> f64 {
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
/// words matched in order (by label unless `any_words`).
fn warp(
    al: &[Interval],
    al_path: &Path,
    reference: &[Interval],
    ref_path: &Path,
    any_words: bool,
) -> Result<Warp> {
    let (w, r) = (words(al), words(reference));
    if r.is_empty() {
        bail!(
            "{}: no words (only silences) to align the other tracks on",
            ref_path.display()
        );
    }
    let hint = "tracks are aligned on the same words in the same order; give alignments of the \
                same sentence, or --any-words to match words by position";
    if !any_words {
        for (k, (x, y)) in w.iter().zip(&r).enumerate() {
            if !x.label.trim().eq_ignore_ascii_case(y.label.trim()) {
                bail!(
                    "{}: word {} is {:?} where {} has {:?} ({:.3} s); {hint}",
                    al_path.display(),
                    k + 1,
                    x.label,
                    ref_path.display(),
                    y.label,
                    y.start_s
                );
            }
        }
    }
    if w.len() != r.len() {
        let (longer, path) = if w.len() > r.len() {
            (&w, al_path)
        } else {
            (&r, ref_path)
        };
        bail!(
            "{} has {} words and {} has {}: word {} ({:?}) is in {} only; {hint}",
            al_path.display(),
            w.len(),
            ref_path.display(),
            r.len(),
            r.len().min(w.len()) + 1,
            longer[r.len().min(w.len())].label,
            path.display()
        );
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

/// Registers the embedded font with plotters, once.
fn register_font() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if !ok {
        bail!("the embedded font does not load (a broken build)");
    }
    Ok(())
}

fn render_png(fig: &Figure) -> Result<Vec<u8>> {
    register_font()?;
    let (w, h) = fig.size;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root, fig).map_err(|e| anyhow!("drawing the figure: {e}"))?;
        root.present()
            .map_err(|e| anyhow!("drawing the figure: {e}"))?;
    }
    let img = image::RgbImage::from_raw(w, h, rgb).context("image buffer size")?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    Ok(bytes)
}

fn render_svg(fig: &Figure) -> Result<String> {
    register_font()?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, fig.size).into_drawing_area();
        draw(&root, fig).map_err(|e| anyhow!("drawing the figure: {e}"))?;
        root.present()
            .map_err(|e| anyhow!("drawing the figure: {e}"))?;
    }
    Ok(text)
}

/// Runs of consecutive frames with finite values: the pieces of a curve between lost frames.
fn runs(times: &[f64], values: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (&t, &v) in times.iter().zip(values) {
        if t.is_finite() && v.is_finite() {
            cur.push((t, v));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// The y range of a panel: ±3σ, widened to whole σ when the values go beyond.
fn y_range(fig: &Figure, k: usize) -> f64 {
    let m = fig
        .series
        .iter()
        .flat_map(|s| s.fsp[k].iter())
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    if m > 3.0 {
        m.ceil().min(1e6)
    } else {
        3.0
    }
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (w, h) = fig.size;
    let s = (h as f64 / 900.0).min(w as f64 / 1200.0).max(0.5);
    let px = |v: f64| (v * s).round().max(1.0) as u32;
    let font = |size: f64| (FAMILY, size * s).into_font();
    let title_h = px(44.0);
    let has_strip = !fig.intervals.is_empty();
    let strip_h = if has_strip { px(58.0) } else { 0 };
    let axis_h = px(52.0);
    let y_area = px(78.0);
    let right = px(24.0);
    let panel_h = (h.saturating_sub(title_h + strip_h + axis_h + px(8.0)) / 4).max(10);

    let (title_area, rest) = root.split_vertically(title_h);
    draw_title(&title_area, fig, &font, px)?;

    let (x0, x1) = fig.x_range;
    let word_bounds: Vec<f64> = fig
        .intervals
        .iter()
        .filter(|i| !i.is_silence())
        .flat_map(|i| [i.start_s, i.end_s])
        .collect();
    let mut area = rest;
    for (k, (_, label)) in FSP.iter().enumerate() {
        let last_panel = k == 3 && !has_strip;
        let height = if last_panel {
            panel_h + axis_h
        } else {
            panel_h
        };
        let (panel, below) = area.split_vertically(height);
        area = below;
        let r = y_range(fig, k);
        let mut chart = ChartBuilder::on(&panel)
            .margin_right(right)
            .margin_top(px(22.0))
            .y_label_area_size(y_area)
            .x_label_area_size(if last_panel { axis_h } else { 0 })
            .build_cartesian_2d(x0..x1, -r..r)?;
        let mut mesh = chart.configure_mesh();
        mesh.y_labels(if r <= 3.0 { 7 } else { 5 })
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_label_formatter(&|v| format!("{v:.1}"))
            .y_desc("σ")
            .label_style(font(15.0))
            .axis_desc_style(font(16.0))
            .max_light_lines(1)
            .light_line_style(RGBColor(248, 248, 248))
            .bold_line_style(RGBColor(228, 228, 228));
        if last_panel {
            mesh.x_desc("time (s)");
        } else {
            mesh.x_labels(0);
        }
        mesh.draw()?;
        // Word boundaries, light, through every panel.
        for &b in &word_bounds {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(b, -r), (b, r)],
                RGBColor(200, 200, 215).stroke_width(1),
            )))?;
        }
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x0, 0.0), (x1, 0.0)],
            RGBColor(150, 150, 150).stroke_width(1),
        )))?;
        for sr in &fig.series {
            for run in runs(&sr.times, &sr.fsp[k]) {
                let style = sr.colour.stroke_width(px(2.0));
                if run.len() == 1 {
                    chart.draw_series(std::iter::once(Circle::new(
                        run[0],
                        px(2.5),
                        sr.colour.filled(),
                    )))?;
                } else {
                    chart.draw_series(LineSeries::new(
                        run.into_iter().map(|(t, v)| (t, v.clamp(-r, r))),
                        style,
                    ))?;
                }
            }
        }
        // The panel's name, top left inside the plot.
        let (px0, py0) = chart.backend_coord(&(x0, r));
        root.draw(&Text::new(
            label.to_string(),
            (px0 + px(8.0) as i32, py0 + px(6.0) as i32),
            font(16.0)
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Top)),
        ))?;
    }
    if has_strip {
        let strip = area;
        let mut chart = ChartBuilder::on(&strip)
            .margin_right(right)
            .margin_top(px(4.0))
            .y_label_area_size(y_area)
            .x_label_area_size(axis_h)
            .build_cartesian_2d(x0..x1, 0.0..1.0)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .disable_x_mesh()
            .x_label_formatter(&|v| format!("{v:.1}"))
            .x_desc("time (s)")
            .label_style(font(15.0))
            .axis_desc_style(font(16.0))
            .draw()?;
        draw_intervals(root, &mut chart, &fig.intervals, (x0, x1), &font, px)?;
    }
    Ok(())
}

fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
    font: &dyn Fn(f64) -> FontDesc<'static>,
    px: impl Fn(f64) -> u32,
) -> DrawResult<DB> {
    let (w, h) = area.dim_in_pixel();
    let y = (h / 2) as i32;
    area.draw(&Text::new(
        fig.title.clone(),
        (px(78.0) as i32, y),
        font(21.0)
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center)),
    ))?;
    if fig.series.len() < 2 {
        return Ok(());
    }
    // Legend, right-aligned: a short line in each track's colour and its file stem.
    let style = font(15.0)
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let mut x = w as i32 - px(24.0) as i32;
    for sr in fig.series.iter().rev() {
        let (tw, _) = area.estimate_text_size(&sr.name, &style)?;
        x -= tw as i32;
        area.draw(&Text::new(sr.name.clone(), (x, y), style.clone()))?;
        x -= px(32.0) as i32;
        area.draw(&PathElement::new(
            vec![(x, y), (x + px(24.0) as i32, y)],
            sr.colour.stroke_width(px(3.0)),
        ))?;
        x -= px(20.0) as i32;
    }
    Ok(())
}

fn draw_intervals<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    intervals: &[Interval],
    (x0, x1): (f64, f64),
    font: &dyn Fn(f64) -> FontDesc<'static>,
    px: impl Fn(f64) -> u32,
) -> DrawResult<DB> {
    let mut stagger = false;
    for iv in intervals {
        let (a, b) = (iv.start_s.max(x0), iv.end_s.min(x1));
        if b <= a {
            continue;
        }
        if iv.is_silence() {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(a, 0.1), (b, 0.9)],
                RGBColor(238, 238, 238).filled(),
            )))?;
            continue;
        }
        chart.draw_series(std::iter::once(Rectangle::new(
            [(a, 0.1), (b, 0.9)],
            RGBColor(250, 250, 255).filled(),
        )))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(a, 0.1), (b, 0.9)],
            RGBColor(90, 90, 110).stroke_width(1),
        )))?;
        let (pa, _) = chart.backend_coord(&(a, 0.5));
        let (pb, pm) = chart.backend_coord(&(b, 0.5));
        let room = (pb - pa) as u32;
        let label = iv.label.trim().to_string();
        let mut drawn = false;
        for size in [16.0, 12.0] {
            let style = font(size)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center));
            let (tw, _) = root.estimate_text_size(&label, &style)?;
            if tw + px(4.0) <= room {
                root.draw(&Text::new(label.clone(), ((pa + pb) / 2, pm), style))?;
                drawn = true;
                break;
            }
        }
        if !drawn {
            // Too narrow: small text, alternately above and below the middle.
            let style = font(11.0)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center));
            let dy = px(11.0) as i32 * if stagger { 1 } else { -1 };
            root.draw(&Text::new(label, ((pa + pb) / 2, pm + dy), style))?;
            stagger = !stagger;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iv(a: f64, b: f64, l: &str) -> Interval {
        Interval {
            start_s: a,
            end_s: b,
            label: l.into(),
        }
    }

    #[test]
    fn warp_maps_word_boundaries_onto_the_reference() {
        let reference = vec![
            iv(0.0, 0.5, "sil"),
            iv(0.5, 1.0, "bin"),
            iv(1.0, 2.0, "blue"),
        ];
        let other = vec![
            iv(0.0, 0.2, "sil"),
            iv(0.2, 0.4, "bin"),
            iv(0.4, 0.6, "blue"),
            iv(0.6, 1.0, "sp"),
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
        let mismatch = vec![iv(0.2, 0.4, "bin"), iv(0.4, 0.6, "red")];
        let e = warp(&mismatch, p, &reference, q, false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("word 2 is \"red\"") && e.contains("\"blue\"") && e.contains("b.align"),
            "{e}"
        );
        assert!(warp(&mismatch, p, &reference, q, true).is_ok());
        let short = vec![iv(0.2, 0.4, "bin")];
        let e = warp(&short, p, &reference, q, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("word 2 (\"blue\") is in a.align only"), "{e}");
    }

    #[test]
    fn lost_frames_split_the_curve() {
        let t = [0.0, 0.04, 0.08, 0.12, 0.16, 0.2];
        let v = [1.0, f64::NAN, 2.0, 3.0, f64::NAN, 4.0];
        let r = runs(&t, &v);
        assert_eq!(
            r,
            vec![
                vec![(0.0, 1.0)],
                vec![(0.08, 2.0), (0.12, 3.0)],
                vec![(0.2, 4.0)]
            ]
        );
    }
}
