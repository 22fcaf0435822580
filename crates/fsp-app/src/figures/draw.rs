//! Drawing a [`Figure`]: the title and legend, four FSP panels on a shared time axis, the
//! alignment's intervals under them; into PNG bytes or SVG text.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::series::Figure;
use super::FigureError;

/// The font every figure's text is drawn with (Bitstream Vera licence, see assets/NOTICE).
static FONT: &[u8] = include_bytes!("../../../../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// The four FSP's panel labels.
const LABELS: [&str; 4] = [
    "FSP1 jaw opening",
    "FSP2 lip rounding",
    "FSP3 lip closure",
    "FSP4 lip raising",
];

/// Registers the embedded font with plotters, once.
fn register_font() -> Result<(), FigureError> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if !ok {
        return Err(FigureError::Font);
    }
    Ok(())
}

fn draw_error(e: impl std::fmt::Display) -> FigureError {
    FigureError::Draw(e.to_string())
}

/// The figure as PNG bytes.
pub(super) fn render_png(fig: &Figure) -> Result<Vec<u8>, FigureError> {
    register_font()?;
    let (w, h) = fig.size;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root, fig).map_err(draw_error)?;
        root.present().map_err(draw_error)?;
    }
    let img = image::RgbImage::from_raw(w, h, rgb).ok_or(FigureError::Buffer)?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    Ok(bytes)
}

/// The figure as SVG text.
pub(super) fn render_svg(fig: &Figure) -> Result<String, FigureError> {
    register_font()?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, fig.size).into_drawing_area();
        draw(&root, fig).map_err(draw_error)?;
        root.present().map_err(draw_error)?;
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
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Sizes in pixels, scaled with the image (1 at 1200×900).
#[derive(Debug, Clone, Copy)]
struct Scale(f64);

impl Scale {
    fn of(fig: &Figure) -> Scale {
        let (w, h) = fig.size;
        Scale((h as f64 / 900.0).min(w as f64 / 1200.0).max(0.5))
    }

    fn px(self, v: f64) -> u32 {
        (v * self.0).round().max(1.0) as u32
    }

    fn font(self, size: f64) -> FontDesc<'static> {
        (FAMILY, size * self.0).into_font()
    }
}

/// Heights and widths of a figure's parts, in pixels.
#[derive(Debug, Clone, Copy)]
struct Layout {
    s: Scale,
    has_strip: bool,
    axis_h: u32,
    y_area: u32,
    right: u32,
    panel_h: u32,
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let s = Scale::of(fig);
    let title_h = s.px(44.0);
    let has_strip = !fig.intervals.is_empty();
    let strip_h = if has_strip { s.px(58.0) } else { 0 };
    let axis_h = s.px(52.0);
    let layout = Layout {
        s,
        has_strip,
        axis_h,
        y_area: s.px(78.0),
        right: s.px(24.0),
        panel_h: (fig
            .size
            .1
            .saturating_sub(title_h + strip_h + axis_h + s.px(8.0))
            / 4)
        .max(10),
    };
    let (title_area, rest) = root.split_vertically(title_h);
    draw_title(&title_area, fig, s)?;
    let word_bounds: Vec<f64> = fig
        .intervals
        .iter()
        .filter(|i| !i.is_silence())
        .flat_map(|i| [i.start_s, i.end_s])
        .collect();
    let mut area = rest;
    for k in 0..LABELS.len() {
        let last_panel = k == 3 && !has_strip;
        let height = if last_panel {
            layout.panel_h + axis_h
        } else {
            layout.panel_h
        };
        let (panel, below) = area.split_vertically(height);
        area = below;
        draw_panel(root, &panel, fig, k, &layout, &word_bounds)?;
    }
    if has_strip {
        draw_strip(root, &area, fig, &layout)?;
    }
    Ok(())
}

/// Panel `k`: FSP `k` of every series over time, the word boundaries, the zero line, its label.
fn draw_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panel: &DrawingArea<DB, Shift>,
    fig: &Figure,
    k: usize,
    l: &Layout,
    word_bounds: &[f64],
) -> DrawResult<DB> {
    let s = l.s;
    let (x0, x1) = fig.x_range;
    let last_panel = k == 3 && !l.has_strip;
    let r = y_range(fig, k);
    let mut chart = ChartBuilder::on(panel)
        .margin_right(l.right)
        .margin_top(s.px(22.0))
        .y_label_area_size(l.y_area)
        .x_label_area_size(if last_panel { l.axis_h } else { 0 })
        .build_cartesian_2d(x0..x1, -r..r)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_labels(if r <= 3.0 { 7 } else { 5 })
        .y_label_formatter(&|v| format!("{v:.0}"))
        .x_label_formatter(&|v| format!("{v:.1}"))
        .y_desc("σ")
        .label_style(s.font(15.0))
        .axis_desc_style(s.font(16.0))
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
    for &b in word_bounds {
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
            let style = sr.colour.stroke_width(s.px(2.0));
            if run.len() == 1 {
                chart.draw_series(std::iter::once(Circle::new(
                    run[0],
                    s.px(2.5),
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
        LABELS[k].to_string(),
        (px0 + s.px(8.0) as i32, py0 + s.px(6.0) as i32),
        s.font(16.0)
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Top)),
    ))?;
    Ok(())
}

/// The strip under the panels: the time axis and the alignment's intervals.
fn draw_strip<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    strip: &DrawingArea<DB, Shift>,
    fig: &Figure,
    l: &Layout,
) -> DrawResult<DB> {
    let s = l.s;
    let (x0, x1) = fig.x_range;
    let mut chart = ChartBuilder::on(strip)
        .margin_right(l.right)
        .margin_top(s.px(4.0))
        .y_label_area_size(l.y_area)
        .x_label_area_size(l.axis_h)
        .build_cartesian_2d(x0..x1, 0.0..1.0)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .disable_y_axis()
        .disable_x_mesh()
        .x_label_formatter(&|v| format!("{v:.1}"))
        .x_desc("time (s)")
        .label_style(s.font(15.0))
        .axis_desc_style(s.font(16.0))
        .draw()?;
    draw_intervals(root, &mut chart, fig, s)
}

fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    fig: &Figure,
    s: Scale,
) -> DrawResult<DB> {
    let (w, h) = area.dim_in_pixel();
    let y = (h / 2) as i32;
    area.draw(&Text::new(
        fig.title.clone(),
        (s.px(78.0) as i32, y),
        s.font(21.0)
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center)),
    ))?;
    if fig.series.len() < 2 {
        return Ok(());
    }
    // Legend, right-aligned: a short line in each track's colour and its file stem.
    let style = s
        .font(15.0)
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let mut x = w as i32 - s.px(24.0) as i32;
    for sr in fig.series.iter().rev() {
        let (tw, _) = area.estimate_text_size(&sr.name, &style)?;
        x -= tw as i32;
        area.draw(&Text::new(sr.name.clone(), (x, y), style.clone()))?;
        x -= s.px(32.0) as i32;
        area.draw(&PathElement::new(
            vec![(x, y), (x + s.px(24.0) as i32, y)],
            sr.colour.stroke_width(s.px(3.0)),
        ))?;
        x -= s.px(20.0) as i32;
    }
    Ok(())
}

/// The intervals as boxes (silences grey), each labelled inside, or above and below in turn
/// when too narrow.
fn draw_intervals<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &mut Chart<'_, DB>,
    fig: &Figure,
    s: Scale,
) -> DrawResult<DB> {
    let (x0, x1) = fig.x_range;
    let mut stagger = false;
    for iv in &fig.intervals {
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
            let style = s
                .font(size)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center));
            let (tw, _) = root.estimate_text_size(&label, &style)?;
            if tw + s.px(4.0) <= room {
                root.draw(&Text::new(label.clone(), ((pa + pb) / 2, pm), style))?;
                drawn = true;
                break;
            }
        }
        if !drawn {
            // Too narrow: small text, alternately above and below the middle.
            let style = s
                .font(11.0)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center));
            let dy = s.px(11.0) as i32 * if stagger { 1 } else { -1 };
            root.draw(&Text::new(label, ((pa + pb) / 2, pm + dy), style))?;
            stagger = !stagger;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
