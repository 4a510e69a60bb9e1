//! The run's figures as PNG: one joint's angle, velocity, acceleration and
//! jerk; the end-effector path; the spike raster. Text uses the bundled
//! DejaVu Sans, so no system font is needed.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use crate::run::{HostError, Trajectory};

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // A bundled font cannot be invalid; if it were, text would be missing, not the plot.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

fn err(path: &Path) -> impl Fn(String) -> HostError + '_ {
    move |e| HostError::Io { path: path.display().to_string(), err: std::io::Error::other(e) }
}

fn diff(x: &[f64], dt: f64) -> Vec<f64> {
    let mut d: Vec<f64> = x.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
    d.insert(0, d.first().copied().unwrap_or(0.0));
    d
}

fn range(v: &[f64]) -> std::ops::Range<f64> {
    let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if !lo.is_finite() || hi <= lo {
        return (lo.min(0.0) - 1.0)..(hi.max(0.0) + 1.0);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad)..(hi + pad)
}

/// Joint `j`'s angle (with its target), velocity, acceleration and jerk.
pub fn joint(path: &Path, rec: &Trajectory, j: usize, dt: f64) -> Result<(), HostError> {
    let angle: Vec<f64> = rec.q.iter().map(|q| q[j]).collect();
    let target: Vec<f64> = rec.target_now.iter().map(|q| q[j]).collect();
    let vel = diff(&angle, dt);
    let acc = diff(&vel, dt);
    let jerk = diff(&acc, dt);
    let over_t = |ys: &[f64]| rec.t.iter().copied().zip(ys.iter().copied()).collect::<Vec<_>>();
    let panel = |name: &str, unit: &str, lines: Vec<Line>| Panel {
        title: format!("joint {} {name}", j + 1),
        x: "t (s)".into(),
        y: unit.into(),
        lines,
        marks: Vec::new(),
        bands: Vec::new(),
    };
    let one = |ys: &[f64]| vec![Line { label: String::new(), points: over_t(ys) }];
    panels(
        path,
        &[
            panel(
                "angle",
                "rad",
                vec![
                    Line { label: "angle".into(), points: over_t(&angle) },
                    Line { label: "target".into(), points: over_t(&target) },
                ],
            ),
            panel("velocity", "rad/s", one(&vel)),
            panel("acceleration", "rad/s²", one(&acc)),
            panel("jerk", "rad/s³", one(&jerk)),
        ],
        900,
        250,
    )
}

/// The end effector's path seen from above (x–y), with its start and end.
pub fn path_xy(path: &Path, rec: &Trajectory) -> Result<(), HostError> {
    fonts();
    let e = err(path);
    let root = BitMapBackend::new(path, (700, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let xs: Vec<f64> = rec.ee.iter().map(|p| p[0]).collect();
    let ys: Vec<f64> = rec.ee.iter().map(|p| p[1]).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption("end-effector path (x–y)", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(range(&xs), range(&ys))
        .map_err(|x| e(x.to_string()))?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw().map_err(|x| e(x.to_string()))?;
    chart
        .draw_series(LineSeries::new(xs.iter().copied().zip(ys.iter().copied()), &BLUE))
        .map_err(|x| e(x.to_string()))?;
    let ends = [(xs[0], ys[0], GREEN), (xs[xs.len() - 1], ys[ys.len() - 1], RED)];
    chart
        .draw_series(ends.iter().map(|&(x, y, c)| Circle::new((x, y), 5, c.filled())))
        .map_err(|x| e(x.to_string()))?;
    root.present().map_err(|x| e(x.to_string()))
}

/// The spike raster: one row per spike probe whose name starts with
/// `prefix` (all with `""`), spikes binned per pixel column and shaded by
/// count.
pub fn raster(path: &Path, rec: &Trajectory, prefix: &str) -> Result<(), HostError> {
    fonts();
    let e = err(path);
    let shown: Vec<usize> = (0..rec.probes.len()).filter(|&k| rec.probes[k].starts_with(prefix)).collect();
    let rows = shown.len().max(1);
    let root = BitMapBackend::new(path, (900, 120 + 22 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let end = rec.t.last().copied().unwrap_or(1.0).max(1e-3);
    let mut chart = ChartBuilder::on(&root)
        .caption("spike raster", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(120)
        .build_cartesian_2d(0.0..end, -0.5..rows as f64 - 0.5)
        .map_err(|x| e(x.to_string()))?;
    let names: Vec<String> = shown.iter().map(|&k| rec.probes[k].clone()).collect();
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_labels(rows)
        .y_label_formatter(&|y| names.get(y.round() as usize).cloned().unwrap_or_default())
        .draw()
        .map_err(|x| e(x.to_string()))?;
    // One cell per pixel column: a 0.8 ms tick is narrower than a pixel, so
    // single ticks alias into sparse marks; a cell's shade is its spike
    // count, darkest for the busiest cell of the figure.
    let columns = 760usize;
    let width = end / columns as f64;
    let mut counts = vec![vec![0u32; columns]; rows];
    for &(step, k, n) in &rec.spikes {
        if let Some(row) = shown.iter().position(|&s| s == k) {
            let col = ((step as f64 * 1e-3 / width) as usize).min(columns - 1);
            counts[row][col] += n;
        }
    }
    let busiest = counts.iter().flatten().copied().max().unwrap_or(0).max(1) as f64;
    let cells = counts.iter().enumerate().flat_map(|(row, cols)| {
        cols.iter().enumerate().filter(|(_, &n)| n > 0).map(move |(col, &n)| {
            let shade = (200.0 * (1.0 - n as f64 / busiest)) as u8;
            Rectangle::new(
                [(col as f64 * width, row as f64 - 0.35), ((col + 1) as f64 * width, row as f64 + 0.35)],
                RGBColor(shade, shade, shade).filled(),
            )
        })
    });
    chart.draw_series(cells).map_err(|x| e(x.to_string()))?;
    root.present().map_err(|x| e(x.to_string()))
}

/// One line of a figure.
pub struct Line {
    /// Legend text.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
}

/// One panel of a figure: a title, axis labels and its lines.
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// x-axis label.
    pub x: String,
    /// y-axis label.
    pub y: String,
    /// The lines, drawn in the palette's order.
    pub lines: Vec<Line>,
    /// Points marked with a cross and numbered in order (targets); the
    /// lines' starts are marked with a dot when there are marks.
    pub marks: Vec<(f64, f64)>,
    /// Horizontal reference lines (label, y), drawn in purple.
    pub bands: Vec<(String, f64)>,
}

const PALETTE: [RGBColor; 5] = [BLUE, RED, RGBColor(0, 140, 0), BLACK, RGBColor(200, 120, 0)];

/// Panels stacked vertically, each with a legend.
pub fn panels(path: &Path, panels: &[Panel], width: u32, height_each: u32) -> Result<(), HostError> {
    fonts();
    let e = err(path);
    let root = BitMapBackend::new(path, (width, height_each * panels.len().max(1) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    for (area, p) in root.split_evenly((panels.len().max(1), 1)).iter().zip(panels) {
        let all = |f: fn(&(f64, f64)) -> f64| -> Vec<f64> {
            p.lines.iter().flat_map(|l| l.points.iter().map(f)).chain(p.marks.iter().map(f)).collect()
        };
        let xs = range(&all(|q| q.0));
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(64)
            .build_cartesian_2d(xs.clone(), range(&[all(|q| q.1), p.bands.iter().map(|b| b.1).collect()].concat()))
            .map_err(|x| e(x.to_string()))?;
        chart.configure_mesh().x_desc(p.x.as_str()).y_desc(p.y.as_str()).draw().map_err(|x| e(x.to_string()))?;
        for (k, line) in p.lines.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            chart
                // One pixel: thick strokes miter into spikes on dense zig-zags (jerk).
                .draw_series(LineSeries::new(line.points.iter().copied(), color))
                .map_err(|x| e(x.to_string()))?
                .label(line.label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        let purple = RGBColor(160, 60, 160);
        for (label, y) in &p.bands {
            chart.draw_series(LineSeries::new([(xs.start, *y), (xs.end, *y)], purple)).map_err(|x| e(x.to_string()))?;
            chart
                .draw_series([Text::new(label.clone(), (xs.start, *y), ("sans-serif", 12).into_font().color(&purple))])
                .map_err(|x| e(x.to_string()))?;
        }
        chart
            .draw_series(p.marks.iter().map(|&(x, y)| Cross::new((x, y), 7, BLACK.stroke_width(2))))
            .map_err(|x| e(x.to_string()))?;
        chart
            .draw_series(p.marks.iter().enumerate().map(|(k, &(x, y))| {
                EmptyElement::at((x, y)) + Text::new(format!("{}", k + 1), (8, -20), ("sans-serif", 15).into_font())
            }))
            .map_err(|x| e(x.to_string()))?;
        if !p.marks.is_empty() {
            let starts = p.lines.iter().filter_map(|l| l.points.first()).map(|&pt| Circle::new(pt, 5, GREEN.filled()));
            chart.draw_series(starts).map_err(|x| e(x.to_string()))?;
        }
        if p.lines.iter().any(|l| !l.label.is_empty()) {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|x| e(x.to_string()))?;
        }
    }
    root.present().map_err(|x| e(x.to_string()))
}
