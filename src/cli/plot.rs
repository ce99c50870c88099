//! Charts for the analyses and the studies, PNG or SVG (plotters, a system TrueType font).

use anyhow::{Context, Result};
use plotters::prelude::*;
use std::path::Path;

const FONTS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        let candidates: Vec<String> = std::env::var("POREPSH_FONT").into_iter().chain(FONTS.iter().map(|s| s.to_string())).collect();
        for path in &candidates {
            if let Ok(bytes) = std::fs::read(path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).map_err(|_| format!("{path} is not a usable TrueType font"));
            }
        }
        Err(format!("--plot needs a TrueType font: none of {candidates:?} exists (set POREPSH_FONT to a .ttf file)"))
    })
    .clone()
    .map_err(anyhow::Error::msg)
}

/// Size and lettering of a figure: `--size` in pixels (a PNG's resolution; an SVG's nominal
/// size) and `--font-scale` (2 for a slide seen from the back of the room).
#[derive(Debug, Clone, Copy)]
pub struct Style {
    pub size: (u32, u32),
    pub font_scale: f64,
}

impl Default for Style {
    fn default() -> Self {
        Style {
            size: (1000, 620),
            font_scale: 1.0,
        }
    }
}

impl Style {
    fn font(&self, px: f64) -> u32 {
        (px * self.font_scale).round().max(6.0) as u32
    }
}

/// What a line is: measured data, a fit to it, or a reference drawn for comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LineKind {
    Data,
    Fit,
    Guide,
}

pub struct Line {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub kind: LineKind,
}

impl Line {
    pub fn data(name: &str, x: &[f64], y: &[f64]) -> Self {
        Line {
            name: name.to_string(),
            points: x.iter().copied().zip(y.iter().copied()).collect(),
            kind: LineKind::Data,
        }
    }
    pub fn fit(name: &str, x: &[f64], f: impl Fn(f64) -> f64) -> Self {
        Line {
            name: name.to_string(),
            points: x.iter().map(|&x| (x, f(x))).collect(),
            kind: LineKind::Fit,
        }
    }
    pub fn guide(name: &str, points: Vec<(f64, f64)>) -> Self {
        Line {
            name: name.to_string(),
            points,
            kind: LineKind::Guide,
        }
    }
}

/// One chart: a title in words, a subtitle (the equation, the window), axis labels with units.
pub struct Panel {
    pub title: String,
    pub subtitle: String,
    pub x_label: String,
    pub y_label: String,
    pub loglog: bool,
    pub lines: Vec<Line>,
}

/// Writes the panels side by side, each with its legend to its right, outside the data;
/// PNG or SVG by the file's extension.
pub fn figure(path: &Path, style: &Style, panels: &[Panel]) -> Result<()> {
    register_font()?;
    match path.extension().and_then(|e| e.to_str()) {
        Some("png") => draw_figure(
            BitMapBackend::new(path, style.size).into_drawing_area(),
            style,
            panels,
        ),
        Some("svg") => draw_figure(
            SVGBackend::new(path, style.size).into_drawing_area(),
            style,
            panels,
        ),
        _ => anyhow::bail!("--plot {}: give a .png or .svg file", path.display()),
    }
    .with_context(|| format!("cannot draw {}", path.display()))
}

fn draw_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    style: &Style,
    panels: &[Panel],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, style, panel)?;
    }
    root.present()?;
    Ok(())
}

fn range(v: impl Iterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    let (lo, hi) = v
        .filter(|x| x.is_finite() && (!log || *x > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return None;
    }
    Some(if log {
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo / 2.0, lo * 2.0)
        };
        (lo / 1.15, hi * 1.15)
    } else {
        let pad = if hi > lo {
            0.05 * (hi - lo)
        } else {
            lo.abs().max(1e-30) * 0.05
        };
        (lo - pad, hi + pad)
    })
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    style: &Style,
    p: &Panel,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let lines: Vec<&Line> = p.lines.iter().filter(|l| !l.points.is_empty()).collect();
    anyhow::ensure!(!lines.is_empty(), "nothing to plot in the window");
    let colours = colours(&lines);
    // the legend under the chart, outside the data, two entries a row
    let (w, h) = area.dim_in_pixel();
    let row = style.font(22.0);
    let legend_h = (lines.len().div_ceil(2) as u32 * row + row / 2).min(h / 3);
    let (plot_area, legend_area) = area.split_vertically(h.saturating_sub(legend_h));
    let header = plot_area.titled(&p.title, ("sans-serif", style.font(22.0)))?;
    let (sub, body) = header.split_vertically(style.font(22.0));
    sub.draw(&Text::new(
        p.subtitle.clone(),
        (style.font(10.0) as i32, 0),
        ("sans-serif", style.font(14.0))
            .into_font()
            .color(&RGBColor(90, 90, 90)),
    ))?;
    // a log axis over less than a decade would carry no labelled tick: draw it linear
    let xs = || lines.iter().flat_map(|l| l.points.iter().map(|q| q.0));
    let ys = || lines.iter().flat_map(|l| l.points.iter().map(|q| q.1));
    let decade = |r: Option<(f64, f64)>| r.is_some_and(|(a, b)| b / a >= 10.0);
    let (xlog, ylog) = (
        p.loglog && decade(range(xs(), true)),
        p.loglog && decade(range(ys(), true)),
    );
    let (x0, x1) = range(xs(), xlog).context("no finite x")?;
    let (y0, y1) = range(ys(), ylog).context("no finite y")?;
    let mut builder = ChartBuilder::on(&body);
    builder
        .margin(style.font(10.0))
        .x_label_area_size(style.font(50.0))
        .y_label_area_size(style.font(85.0));
    let label_font = ("sans-serif", style.font(15.0));
    let tick_font = ("sans-serif", style.font(13.0));
    macro_rules! chart {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(p.x_label.as_str())
                .y_desc(p.y_label.as_str())
                .axis_desc_style(label_font)
                .label_style(tick_font)
                .x_labels(7)
                .y_labels(7)
                .x_label_formatter(&|v: &f64| tick(&snap(*v, x1 - x0)))
                .y_label_formatter(&|v: &f64| tick(&snap(*v, y1 - y0)))
                .light_line_style(RGBColor(238, 238, 238))
                .draw()?;
            for (l, c) in lines.iter().zip(&colours) {
                let pts = l.points.iter().copied().filter(|q| {
                    q.0.is_finite()
                        && q.1.is_finite()
                        && (!xlog || q.0 > 0.0)
                        && (!ylog || q.1 > 0.0)
                });
                match l.kind {
                    LineKind::Data => chart.draw_series(LineSeries::new(pts, c.stroke_width(2)))?,
                    LineKind::Fit => {
                        chart.draw_series(DashedLineSeries::new(pts, 10, 5, c.stroke_width(2)))?
                    }
                    LineKind::Guide => {
                        chart.draw_series(DashedLineSeries::new(pts, 3, 4, c.stroke_width(1)))?
                    }
                };
            }
        }};
    }
    let (kx, ky) = (log_keys(x0, x1), log_keys(y0, y1));
    match (xlog, ylog) {
        (true, true) => chart!(builder.build_cartesian_2d(
            (x0..x1).log_scale().with_key_points(kx),
            (y0..y1).log_scale().with_key_points(ky)
        )?),
        (true, false) => {
            chart!(builder.build_cartesian_2d((x0..x1).log_scale().with_key_points(kx), y0..y1)?)
        }
        (false, true) => {
            chart!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale().with_key_points(ky))?)
        }
        (false, false) => chart!(builder.build_cartesian_2d(x0..x1, y0..y1)?),
    }
    let col_w = (w / 2) as i32;
    for (k, (l, c)) in lines.iter().zip(&colours).enumerate() {
        let (x, y) = (
            if k % 2 == 0 {
                style.font(60.0) as i32
            } else {
                col_w + style.font(10.0) as i32
            },
            (k / 2) as i32 * row as i32 + row as i32 / 2,
        );
        let width = if l.kind == LineKind::Guide { 1 } else { 2 };
        let sample: Vec<(i32, i32)> = vec![(x, y), (x + style.font(30.0) as i32, y)];
        match l.kind {
            LineKind::Data => legend_area.draw(&PathElement::new(sample, c.stroke_width(width)))?,
            _ => legend_area.draw(&plotters::element::DashedPathElement::new(
                sample,
                6,
                3,
                c.stroke_width(width),
            ))?,
        }
        legend_area.draw(&Text::new(
            l.name.clone(),
            (x + style.font(36.0) as i32, y - style.font(7.0) as i32),
            ("sans-serif", style.font(13.0)),
        ))?;
    }
    Ok(())
}

/// The width of a legend column for names of these lengths.
fn legend_width(lengths: impl Iterator<Item = usize>, style: &Style, total: u32) -> u32 {
    let longest = lengths.max().unwrap_or(8) as f64;
    (((longest * 7.5 + 60.0) * style.font_scale) as u32).min(total / 3)
}

/// A legend in its own column, outside the data: a line sample (dashed when `dashed`) and a name
/// an entry.
fn legend_column<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    entries: &[(String, RGBColor, bool)],
    style: &Style,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let row = style.font(24.0) as i32;
    let top = style.font(70.0) as i32;
    for (k, (name, c, dashed)) in entries.iter().enumerate() {
        let y = top + k as i32 * row;
        let sample = vec![(4, y), (4 + style.font(26.0) as i32, y)];
        if *dashed {
            area.draw(&plotters::element::DashedPathElement::new(
                sample,
                6,
                3,
                c.stroke_width(2),
            ))?;
        } else {
            area.draw(&PathElement::new(sample, c.stroke_width(3)))?;
        }
        area.draw(&Text::new(
            name.clone(),
            (8 + style.font(28.0) as i32, y - style.font(7.0) as i32),
            ("sans-serif", style.font(13.0)),
        ))?;
    }
    Ok(())
}

/// A tick at zero computed as float noise (-3.4e-21 on an axis 8e-5 long) reads 0.
fn snap(v: f64, span: f64) -> f64 {
    if v.abs() < 1e-9 * span.abs() {
        0.0
    } else {
        v
    }
}

/// Labelled ticks of a log axis: 1, 2 and 5 of every decade the range spans (1 alone past
/// three decades), so that even a short window carries labels.
fn log_keys(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo) {
        return vec![];
    }
    let steps: &[f64] = if hi / lo > 1e3 {
        &[1.0]
    } else {
        &[1.0, 2.0, 5.0]
    };
    let mut keys = Vec::new();
    for e in lo.log10().floor() as i32..=hi.log10().ceil() as i32 {
        for m in steps {
            let v = m * 10f64.powi(e);
            if v >= lo && v <= hi {
                keys.push(v);
            }
        }
    }
    keys
}

/// Data lines take the palette in turn; a fit takes the colour of the data before it (the data
/// it fits); guides are grey.
fn colours(lines: &[&Line]) -> Vec<RGBColor> {
    let mut k = 0;
    let mut last = PALETTE[0];
    lines
        .iter()
        .map(|l| match l.kind {
            LineKind::Data => {
                last = PALETTE[k % PALETTE.len()];
                k += 1;
                last
            }
            LineKind::Fit => last,
            LineKind::Guide => RGBColor(120, 120, 120),
        })
        .collect()
}

/// A tick label as a person writes the number: at least three significant digits, no float noise
/// (0.0100000000000001 reads 0.01), exponent form below 1e-3 and from 1e5.
fn tick(v: &f64) -> String {
    let v = *v;
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    let e = v.abs().log10().floor() as i32;
    if !(-3..5).contains(&e) {
        let s = format!("{v:.2e}");
        let (m, x) = s.split_once('e').unwrap();
        return format!("{}e{x}", trim(m.to_string()));
    }
    trim(format!("{:.*}", (2 - e).max(0) as usize, v))
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Error against wall time, log-log, one line per series, the Pareto front circled and joined.
/// Writes `stem.png` and `stem.svg`.
pub fn speed_accuracy(
    stem: &Path,
    title: &str,
    rows: &[poresph::study::speed_accuracy::Row],
    style: &Style,
) -> Result<()> {
    register_font()?;
    let ok: Vec<&poresph::study::speed_accuracy::Row> = rows
        .iter()
        .filter(|r| r.wall_seconds > 0.0 && r.error > 0.0 && r.error.is_finite())
        .collect();
    anyhow::ensure!(!ok.is_empty(), "no finished runs to chart");
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for r in &ok {
        x0 = x0.min(r.wall_seconds);
        x1 = x1.max(r.wall_seconds);
        y0 = y0.min(r.error);
        y1 = y1.max(r.error);
    }
    let (x0, x1, y0, y1) = (x0 / 1.5, x1 * 1.5, y0 / 1.5, y1 * 1.5);
    let mut names: Vec<&str> = vec![];
    for r in &ok {
        if !names.contains(&r.series.as_str()) {
            names.push(&r.series);
        }
    }
    macro_rules! draw {
        ($root:expr) => {{
            let root = $root.into_drawing_area();
            root.fill(&WHITE)?;
            let (w, _) = root.dim_in_pixel();
            let (plot, legend) = root.split_horizontally(
                w - legend_width(names.iter().map(|n| n.len()).chain([12]), style, w),
            );
            let mut chart = ChartBuilder::on(&plot)
                .caption(title, ("sans-serif", style.font(22.0)))
                .margin(style.font(15.0))
                .x_label_area_size(style.font(50.0))
                .y_label_area_size(style.font(85.0))
                .build_cartesian_2d(
                    (x0..x1).log_scale().with_key_points(log_keys(x0, x1)),
                    (y0..y1).log_scale().with_key_points(log_keys(y0, y1)),
                )?;
            chart
                .configure_mesh()
                .x_desc("wall time of the run, s (one thread)")
                .y_desc("relative error against the exact solution")
                .axis_desc_style(("sans-serif", style.font(15.0)))
                .label_style(("sans-serif", style.font(13.0)))
                .x_label_formatter(&tick)
                .y_label_formatter(&tick)
                .draw()?;
            let mut entries: Vec<(String, RGBColor, bool)> = Vec::new();
            for (k, name) in names.iter().enumerate() {
                let c = PALETTE[k % PALETTE.len()];
                let mut pts: Vec<(f64, f64)> = ok
                    .iter()
                    .filter(|r| r.series == *name)
                    .map(|r| (r.wall_seconds, r.error))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?;
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
                entries.push((name.to_string(), c, false));
            }
            let mut front: Vec<(f64, f64)> = ok
                .iter()
                .filter(|r| r.pareto)
                .map(|r| (r.wall_seconds, r.error))
                .collect();
            front.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart.draw_series(DashedLineSeries::new(
                front.clone(),
                6,
                4,
                BLACK.stroke_width(1),
            ))?;
            chart.draw_series(
                front
                    .iter()
                    .map(|&p| Circle::new(p, 8, BLACK.stroke_width(2))),
            )?;
            entries.push(("Pareto front".to_string(), BLACK, true));
            legend_column(&legend, &entries, style)?;
            root.present()?;
        }};
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw!(BitMapBackend::new(&png, style.size));
    draw!(SVGBackend::new(&svg, style.size));
    Ok(())
}

/// Outcome grid: time-step coefficient (x) against kernel (y), coloured by outcome.
pub fn outcome_grid(
    stem: &Path,
    title: &str,
    cells: &[(f64, usize, poresph::study::stability::Outcome)],
    kernels: &[&str],
    style: &Style,
) -> Result<()> {
    use poresph::study::stability::Outcome;
    register_font()?;
    let xs: Vec<f64> = cells.iter().map(|c| c.0).collect();
    let (x0, x1) = (
        xs.iter().cloned().fold(f64::INFINITY, f64::min) / 1.4,
        xs.iter().cloned().fold(0.0, f64::max) * 1.4,
    );
    let kernels: Vec<String> = kernels.iter().map(|s| s.to_string()).collect();
    let colour = |o: Outcome| match o {
        Outcome::Stable => RGBColor(44, 160, 44),
        Outcome::Noisy => RGBColor(255, 160, 0),
        Outcome::Unstable => RGBColor(214, 39, 40),
    };
    macro_rules! draw {
        ($root:expr) => {{
            let root = $root.into_drawing_area();
            root.fill(&WHITE)?;
            let ks = kernels.clone();
            let (w, _) = root.dim_in_pixel();
            let (plot, legend) =
                root.split_horizontally(w - legend_width([8usize].into_iter(), style, w));
            let mut chart = ChartBuilder::on(&plot)
                .caption(title, ("sans-serif", style.font(20.0)))
                .margin(style.font(15.0))
                .x_label_area_size(style.font(50.0))
                .y_label_area_size(style.font(90.0))
                .build_cartesian_2d((x0..x1).log_scale(), -0.5f64..(kernels.len() as f64 - 0.5))?;
            chart
                .configure_mesh()
                .axis_desc_style(("sans-serif", style.font(15.0)))
                .label_style(("sans-serif", style.font(13.0)))
                .x_desc("viscous_coeff of eq 3.47 (tau = coeff h'^2 / nu)")
                .x_label_formatter(&|x: &f64| {
                    format!("{:.4}", x)
                        .trim_end_matches('0')
                        .trim_end_matches('.')
                        .to_string()
                })
                .y_labels(kernels.len())
                .y_label_formatter(&move |y: &f64| {
                    let k = y.round();
                    if (y - k).abs() < 0.01 && k >= 0.0 && (k as usize) < ks.len() {
                        ks[k as usize].clone()
                    } else {
                        String::new()
                    }
                })
                .draw()?;
            let mut entries = Vec::new();
            for o in [Outcome::Stable, Outcome::Noisy, Outcome::Unstable] {
                let c = colour(o);
                let pts: Vec<(f64, f64)> = cells
                    .iter()
                    .filter(|x| x.2 == o)
                    .map(|x| (x.0, x.1 as f64))
                    .collect();
                chart.draw_series(pts.iter().map(|&p| {
                    Rectangle::new(
                        [(p.0 / 1.12, p.1 - 0.3), (p.0 * 1.12, p.1 + 0.3)],
                        c.filled(),
                    )
                }))?;
                entries.push((o.name().to_string(), c, false));
            }
            legend_column(&legend, &entries, style)?;
            root.present()?;
        }};
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let size = (style.size.0, style.size.0 * 42 / 90);
    draw!(BitMapBackend::new(&png, size));
    draw!(SVGBackend::new(&svg, size));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::tick;

    #[test]
    fn tick_labels_read_as_written_numbers() {
        for (v, want) in [
            (0.0100000000000001, "0.01"),
            (0.1, "0.1"),
            (1.0, "1"),
            (25.0, "25"),
            (1234.0, "1234"),
            (0.00012, "1.2e-4"),
            (2.0e6, "2e6"),
            (0.0625, "0.0625"),
            (-0.5, "-0.5"),
        ] {
            assert_eq!(tick(&v), want, "{v}");
        }
    }
}
