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

/// One curve of a Bode plot: (frequency in Hz, magnitude in dB, phase in degrees) a point.
pub struct BodeCurve {
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
}

/// A decade's tick label: 1, 10, 100, 1k, 10k, 100k, 1M ...; 0.1, 0.01, 0.001, then 1e-4 ...
pub fn decade_label(decade: i32) -> String {
    match decade {
        0..=2 => format!("{}", 10i64.pow(decade as u32)),
        3..=5 => format!("{}k", 10i64.pow(decade as u32 - 3)),
        6..=8 => format!("{}M", 10i64.pow(decade as u32 - 6)),
        9..=11 => format!("{}G", 10i64.pow(decade as u32 - 9)),
        -3..=-1 => format!("{}", 10f64.powi(decade)),
        _ => format!("1e{decade}"),
    }
}

/// The decades of a log10 range as key points, and the 2..9 of each as light ones.
fn decade_points(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (first, last) = (lo.ceil() as i32, hi.floor() as i32);
    let bold: Vec<f64> = (first..=last).map(f64::from).collect();
    let mut light = Vec::new();
    for d in (lo.floor() as i32)..=(hi.ceil() as i32) {
        for k in 2..10 {
            let x = f64::from(d) + (k as f64).log10();
            if x >= lo && x <= hi {
                light.push(x);
            }
        }
    }
    (bold, light)
}

/// A linear f64 axis with the ticks given (bold: labelled, light: grid lines only); plotters'
/// own `WithKeyPoints` over f64 cannot be given a label formatter.
#[derive(Clone)]
struct Ticks {
    lo: f64,
    hi: f64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl Ticks {
    fn new(lo: f64, hi: f64, bold: Vec<f64>, light: Vec<f64>) -> Ticks {
        Ticks {
            lo,
            hi,
            bold,
            light,
        }
    }
}

impl plotters::coord::ranged1d::Ranged for Ticks {
    type ValueType = f64;
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let f = (value - self.lo) / (self.hi - self.lo);
        limit.0 + (f * (limit.1 - limit.0) as f64).round() as i32
    }
    fn key_points<H: plotters::coord::ranged1d::KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// Multiples of `step` within a range.
fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let (a, b) = ((lo / step).ceil() as i64, (hi / step).floor() as i64);
    (a..=b).map(|k| k as f64 * step).collect()
}

/// A Bode plot: magnitude (dB) above phase (degrees), two panels sharing a logarithmic
/// frequency axis with a tick at every decade (labelled 1, 10, 100, 1k ... Hz), one colour
/// per curve in both panels, a legend when there is more than one curve. `magnitude_label`
/// names the magnitude axis with its units (`dB re 1 (m/s)/N`). The phases are drawn as given
/// (the caller unwraps them).
pub fn bode_plot(
    path: &Path,
    title: &str,
    magnitude_label: &str,
    curves: &[BodeCurve],
) -> Result<(), String> {
    let mut svg = String::new();
    draw_bode(&mut svg, title, magnitude_label, curves)
        .map_err(|e| format!("cannot draw {}: {e}", path.display()))?;
    write_svg(path, &svg)
}

fn draw_bode(
    svg: &mut String,
    title: &str,
    magnitude_label: &str,
    curves: &[BodeCurve],
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let root = SVGBackend::with_string(svg, (800, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| err(&e))?;
    let (upper, lower) = root.split_vertically(370);
    let finite =
        |p: &&(f64, f64, f64)| p.0 > 0.0 && p.0.is_finite() && p.1.is_finite() && p.2.is_finite();
    let all = || curves.iter().flat_map(|c| c.points.iter().filter(finite));
    let (mut x0, mut x1) = range(all().map(|p| p.0.log10()));
    if let (Some(lo), Some(hi)) = (
        all().map(|p| p.0.log10()).reduce(f64::min),
        all().map(|p| p.0.log10()).reduce(f64::max),
    ) {
        if hi > lo {
            (x0, x1) = (lo, hi);
        }
    }
    let (m0, m1) = range(all().map(|p| p.1));
    let (p0, p1) = range(all().map(|p| p.2));
    let (bold, light) = decade_points(x0, x1);
    let phase_step = if p1 - p0 > 720.0 {
        180.0
    } else if p1 - p0 > 200.0 {
        90.0
    } else {
        45.0
    };
    let decade_text = |x: &f64| {
        if (x - x.round()).abs() < 1e-9 {
            decade_label(x.round() as i32)
        } else {
            String::new()
        }
    };
    let mut magnitude = ChartBuilder::on(&upper)
        .margin(15)
        .x_label_area_size(20)
        .y_label_area_size(70)
        .build_cartesian_2d(Ticks::new(x0, x1, bold.clone(), light.clone()), m0..m1)
        .map_err(|e| err(&e))?;
    magnitude
        .configure_mesh()
        .x_label_formatter(&|_| String::new())
        .y_desc(magnitude_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    let mut phase = ChartBuilder::on(&lower)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            Ticks::new(x0, x1, bold, light),
            Ticks::new(p0, p1, multiples(p0, p1, phase_step), Vec::new()),
        )
        .map_err(|e| err(&e))?;
    phase
        .configure_mesh()
        .x_label_formatter(&decade_text)
        .y_label_formatter(&|y| format!("{y:.0}"))
        .x_desc("frequency [Hz]")
        .y_desc("phase [deg]")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, c) in curves.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let pts: Vec<&(f64, f64, f64)> = c.points.iter().filter(finite).collect();
        let drawn = magnitude
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0.log10(), p.1)),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
        if curves.len() > 1 {
            drawn.label(c.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
        phase
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0.log10(), p.2)),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
    }
    if curves.len() > 1 {
        magnitude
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

/// A Nyquist plot: Re against Im of each curve (one point per frequency, low to high), with
/// arrowheads along each curve pointing the way frequency rises and its first and last
/// frequencies written at its ends; the critical point -1 marked when `minus_one` (a
/// dimensionless transfer function, where -1 means something).
pub fn nyquist_plot(
    path: &Path,
    title: &str,
    axis_unit: &str,
    curves: &[Series],
    frequencies: &[(f64, f64)],
    minus_one: bool,
) -> Result<(), String> {
    let mut svg = String::new();
    draw_nyquist(&mut svg, title, axis_unit, curves, frequencies, minus_one)
        .map_err(|e| format!("cannot draw {}: {e}", path.display()))?;
    write_svg(path, &svg)
}

fn draw_nyquist(
    svg: &mut String,
    title: &str,
    axis_unit: &str,
    curves: &[Series],
    frequencies: &[(f64, f64)],
    minus_one: bool,
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let (width, height) = (760u32, 700u32);
    let root = SVGBackend::with_string(svg, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let pts = || {
        curves
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite())
    };
    let extra = if minus_one { vec![(-1.0, 0.0)] } else { vec![] };
    let (x0, x1) = range(
        pts()
            .map(|p| p.0)
            .chain(extra.iter().map(|p| p.0))
            .chain([0.0]),
    );
    let (y0, y1) = range(
        pts()
            .map(|p| p.1)
            .chain(extra.iter().map(|p| p.1))
            .chain([0.0]),
    );
    let suffix = if axis_unit.is_empty() {
        String::new()
    } else {
        format!(" [{axis_unit}]")
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(format!("Re{suffix}"))
        .y_desc(format!("Im{suffix}"))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    // Pixels per data unit, to draw arrowheads of a fixed size in any scale.
    let (px0, py0) = chart.backend_coord(&(x0, y0));
    let (px1, py1) = chart.backend_coord(&(x1, y1));
    let sx = (px1 - px0) as f64 / (x1 - x0);
    let sy = (py1 - py0) as f64 / (y1 - y0);
    for (i, s) in curves.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let p: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let drawn = chart
            .draw_series(LineSeries::new(p.clone(), colour.stroke_width(2)))
            .map_err(|e| err(&e))?;
        drawn.label(s.label.clone()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
        });
        // Arrowheads at a fifth, two fifths ... of the curve's length on screen.
        let screen: Vec<(f64, f64)> = p.iter().map(|q| (q.0 * sx, q.1 * sy)).collect();
        let mut along = vec![0.0];
        for w in screen.windows(2) {
            let d = ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt();
            along.push(along.last().copied().unwrap_or(0.0) + d);
        }
        let total = along.last().copied().unwrap_or(0.0);
        if total > 0.0 {
            let mut heads = Vec::new();
            for f in [0.2, 0.4, 0.6, 0.8] {
                let target = f * total;
                let Some(k) = along.iter().position(|&a| a >= target) else {
                    continue;
                };
                let k = k.clamp(1, p.len() - 1);
                let (dx, dy) = (screen[k].0 - screen[k - 1].0, screen[k].1 - screen[k - 1].1);
                let len = (dx * dx + dy * dy).sqrt();
                if len == 0.0 {
                    continue;
                }
                let (ux, uy) = (dx / len, dy / len);
                let size = 9.0;
                let tip = (screen[k].0, screen[k].1);
                let back = (tip.0 - size * ux, tip.1 - size * uy);
                let corner = |side: f64| {
                    let c = (
                        back.0 - side * 0.5 * size * uy,
                        back.1 + side * 0.5 * size * ux,
                    );
                    (c.0 / sx, c.1 / sy)
                };
                heads.push(Polygon::new(
                    vec![(tip.0 / sx, tip.1 / sy), corner(1.0), corner(-1.0)],
                    colour.filled(),
                ));
            }
            chart.draw_series(heads).map_err(|e| err(&e))?;
        }
        if let (Some(first), Some(last), Some(&(f_lo, f_hi))) =
            (p.first(), p.last(), frequencies.get(i))
        {
            chart
                .draw_series([
                    Text::new(
                        crate::output::format_sig(f_lo, "Hz", 3),
                        *first,
                        ("sans-serif", 13).into_font().color(&colour),
                    ),
                    Text::new(
                        crate::output::format_sig(f_hi, "Hz", 3),
                        *last,
                        ("sans-serif", 13).into_font().color(&colour),
                    ),
                ])
                .map_err(|e| err(&e))?;
        }
    }
    if minus_one {
        chart
            .draw_series([Cross::new((-1.0, 0.0), 6, RED.stroke_width(2))])
            .map_err(|e| err(&e))?;
        chart
            .draw_series([Text::new("-1", (-1.0, 0.0), ("sans-serif", 14))])
            .map_err(|e| err(&e))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
