//! SVG line plots (plotters, SVG backend only: no fonts or system libraries needed).
//!
//! Contract: one chart per file, axes fitted to the data with a margin, one colour per series in
//! a fixed order, a legend when there is more than one series, markers when asked (sweeps).
//! Non-finite points are skipped. Deterministic output for the same data. Each chart is drawn
//! into a string and written with `files::write_atomic`: a failed write leaves no half a file.

use plotters::prelude::*;
use std::path::Path;

pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * (lo.abs() + hi.abs()).max(1e-300) {
        let pad = if lo == 0.0 { 1.0 } else { 0.05 * lo.abs() };
        return (lo - pad, hi + pad);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Stacked bars of positive parts, one bar per (label, parts), bottom to top; a part's colour
/// is the same in every bar, and the legend names each part once.
pub fn stacked_bars(
    path: &Path,
    title: &str,
    y_label: &str,
    bars: &[(String, Vec<(String, f64)>)],
) -> Result<(), String> {
    let width = (320 + 200 * bars.len() as u32).max(640);
    let mut svg = String::new();
    draw_bars(&mut svg, (width, 520), title, y_label, bars)
        .map_err(|e| format!("cannot draw {}: {e}", path.display()))?;
    write_svg(path, &svg)
}

/// The file, whole, or an error naming it.
fn write_svg(path: &Path, svg: &str) -> Result<(), String> {
    super::files::write_svg(path, svg)
}

fn draw_bars(
    svg: &mut String,
    size: (u32, u32),
    title: &str,
    y_label: &str,
    bars: &[(String, Vec<(String, f64)>)],
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let root = SVGBackend::with_string(svg, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let total = bars
        .iter()
        .map(|(_, parts)| parts.iter().map(|p| p.1.max(0.0)).sum::<f64>())
        .fold(1e-300, f64::max);
    let mut names: Vec<&str> = Vec::new();
    for (_, parts) in bars {
        for (name, _) in parts {
            if !names.contains(&name.as_str()) {
                names.push(name);
            }
        }
    }
    let n = bars.len() as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .y_label_area_size(70)
        .x_label_area_size(40)
        .build_cartesian_2d(0.0..(n + 1.6), 0.0..total * 1.1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(y_label)
        .draw()
        .map_err(|e| err(&e))?;
    for (k, (label, parts)) in bars.iter().enumerate() {
        let x = 0.3 + k as f64;
        let mut base = 0.0;
        for (name, value) in parts {
            let h = value.max(0.0);
            let i = names.iter().position(|x| x == name).unwrap_or(0);
            let colour = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x, base), (x + 0.7, base + h)],
                    colour.filled(),
                )))
                .map_err(|e| err(&e))?;
            base += h;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                label.clone(),
                (x, -total * 0.04),
                ("sans-serif", 14),
            )))
            .map_err(|e| err(&e))?;
    }
    for (i, name) in names.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
            .map_err(|e| err(&e))?
            .label(name.to_string())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Draws the series into an SVG file.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    markers: bool,
) -> Result<(), String> {
    let mut svg = String::new();
    draw_lines(&mut svg, title, x_label, y_label, series, markers)
        .map_err(|e| format!("cannot draw {}: {e}", path.display()))?;
    write_svg(path, &svg)
}

fn draw_lines(
    svg: &mut String,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    markers: bool,
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let root = SVGBackend::with_string(svg, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (x0, x1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (y0, y1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, s) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let drawn = chart
            .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
            .map_err(|e| err(&e))?;
        if series.len() > 1 {
            drawn.label(s.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
        if markers {
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 3, colour.filled())))
                .map_err(|e| err(&e))?;
        }
    }
    if series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
