//! PNG charts with plotters and an embedded font (no system fonts needed).

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::ReportError;

/// Chart size in pixels.
pub const SIZE: (u32, u32) = (900, 540);

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Colour `i` of the palette.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Fails only if a font was registered under this name before, which cannot happen here.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

fn err(path: &Path) -> impl Fn(String) -> ReportError + '_ {
    move |message| ReportError::Plot { path: path.to_path_buf(), message }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Opens a white canvas at `path`.
fn canvas(path: &Path, size: (u32, u32)) -> Result<Area<'_>, ReportError> {
    font();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path)(e.to_string()))?;
    Ok(root)
}

/// A named line (or scatter) series.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Draw dots instead of a line. A line of at most [`MARKED`] points also marks each point (so
    /// a one-point series, e.g. one data budget of a scaling study, is visible).
    pub dots: bool,
}

/// The most points a line series has for its points to be marked.
pub const MARKED: usize = 20;

/// One chart panel: title, axis names, series.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title.
    pub title: String,
    /// x axis.
    pub x: String,
    /// y axis.
    pub y: String,
    /// Series.
    pub series: Vec<Series>,
}

fn range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if (hi - lo).abs() < 1e-12 {
        (lo - 0.5, hi + 0.5)
    } else {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    }
}

fn draw_panel(area: &Area<'_>, p: &Panel) -> Result<(), String> {
    let pts = || p.series.iter().flat_map(|s| s.points.iter().copied());
    let (x0, x1) = range(pts().map(|q| q.0));
    let (y0, y1) = range(pts().map(|q| q.1));
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart.configure_mesh().x_desc(&p.x).y_desc(&p.y).draw().map_err(|e| e.to_string())?;
    for (i, s) in p.series.iter().enumerate() {
        let c = color(i);
        let anno = if s.dots {
            chart
                .draw_series(s.points.iter().map(|&q| Circle::new(q, 4, c.filled())))
                .map_err(|e| e.to_string())?
        } else {
            if s.points.len() <= MARKED {
                chart
                    .draw_series(s.points.iter().map(|&q| Circle::new(q, 3, c.filled())))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                .map_err(|e| e.to_string())?
        };
        anno.label(&s.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    if p.series.len() > 1 || p.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Panels in a `rows × cols` grid into `path`.
pub fn panels_png(path: &Path, grid: (usize, usize), panels: &[Panel]) -> Result<(), ReportError> {
    let size = (SIZE.0 * grid.1 as u32, SIZE.1 * grid.0 as u32);
    let root = canvas(path, size)?;
    let areas = root.split_evenly(grid);
    for (a, p) in areas.iter().zip(panels) {
        draw_panel(a, p).map_err(err(path))?;
    }
    root.present().map_err(|e| err(path)(e.to_string()))
}

/// One bar with a 95 % interval and an optional reference value (drawn as a black tick).
#[derive(Debug, Clone)]
pub struct Bar {
    /// Category.
    pub label: String,
    /// Value.
    pub value: f64,
    /// Interval.
    pub interval: (f64, f64),
    /// Reference value (e.g. the study's).
    pub reference: Option<f64>,
}

/// A bar chart with intervals; `percent`: values are fractions shown in percent on 0–105, else
/// raw values on 0 to 1.1× the largest.
pub fn bars_png(path: &Path, title: &str, y: &str, bars: &[Bar], percent: bool) -> Result<(), ReportError> {
    let root = canvas(path, SIZE)?;
    let k = if percent { 100.0 } else { 1.0 };
    let top = if percent {
        105.0
    } else {
        1.1 * bars.iter().map(|b| b.value.max(b.interval.1)).fold(1e-9, f64::max)
    };
    let n = bars.len().max(1);
    let labels: Vec<String> = bars.iter().map(|b| b.label.clone()).collect();
    let draw = || -> Result<(), String> {
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), 0f64..top)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            // Bold lines at the labelled values only: minor lines crowd a 0–105 % axis.
            .max_light_lines(0)
            .x_labels(n)
            .x_label_formatter(&|v| {
                let i = v.round();
                if (v - i).abs() < 1e-6 && i >= 0.0 {
                    labels.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc(y)
            .draw()
            .map_err(|e| e.to_string())?;
        for (i, b) in bars.iter().enumerate() {
            let x = i as f64;
            let c = color(0); // one colour for every bar: red is the reference tick's
            chart
                .draw_series([Rectangle::new(
                    [(x - 0.35, 0.0), (x + 0.35, k * b.value)],
                    c.mix(0.7).filled(),
                )])
                .map_err(|e| e.to_string())?;
            let (lo, hi) = (k * b.interval.0, k * b.interval.1);
            chart
                .draw_series([
                    PathElement::new(vec![(x, lo), (x, hi)], BLACK.stroke_width(2)),
                    PathElement::new(vec![(x - 0.1, lo), (x + 0.1, lo)], BLACK.stroke_width(2)),
                    PathElement::new(vec![(x - 0.1, hi), (x + 0.1, hi)], BLACK.stroke_width(2)),
                ])
                .map_err(|e| e.to_string())?;
            if let Some(r) = b.reference {
                chart
                    .draw_series([PathElement::new(
                        vec![(x - 0.35, k * r), (x + 0.35, k * r)],
                        RED.stroke_width(3),
                    )])
                    .map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    };
    draw().map_err(err(path))?;
    root.present().map_err(|e| err(path)(e.to_string()))
}

/// Step-line histograms of several groups over common bins.
pub fn histogram_png(
    path: &Path,
    title: &str,
    x: &str,
    groups: &[(String, Vec<f64>)],
    bins: usize,
) -> Result<(), ReportError> {
    let (lo, hi) = range(groups.iter().flat_map(|g| g.1.iter().copied()));
    let w = (hi - lo) / bins as f64;
    let series = groups
        .iter()
        .map(|(name, v)| {
            let mut counts = vec![0usize; bins];
            for &x in v {
                counts[(((x - lo) / w) as usize).min(bins - 1)] += 1;
            }
            let mut points = Vec::new();
            for (i, &c) in counts.iter().enumerate() {
                points.push((lo + i as f64 * w, c as f64));
                points.push((lo + (i + 1) as f64 * w, c as f64));
            }
            Series { name: name.clone(), points, dots: false }
        })
        .collect();
    panels_png(path, (1, 1), &[Panel { title: title.into(), x: x.into(), y: "episodes".into(), series }])
}

/// A heat map: column j at x = `xs[j]` shows `columns[j]` (counts over `bins` rows spanning
/// `y_range`), each column scaled to its own maximum.
pub fn heatmap_png(
    path: &Path,
    title: &str,
    x: &str,
    y: &str,
    xs: &[f64],
    columns: &[Vec<u64>],
    y_range: (f64, f64),
) -> Result<(), ReportError> {
    let root = canvas(path, SIZE)?;
    let draw = || -> Result<(), String> {
        let (x0, x1) = (xs.first().copied().unwrap_or(0.0), xs.last().copied().unwrap_or(1.0));
        let dx = if xs.len() > 1 { (x1 - x0) / (xs.len() - 1) as f64 } else { 1.0 };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0 - dx / 2.0)..(x1 + dx / 2.0), y_range.0..y_range.1)
            .map_err(|e| e.to_string())?;
        chart.configure_mesh().x_desc(x).y_desc(y).draw().map_err(|e| e.to_string())?;
        for (&xc, col) in xs.iter().zip(columns) {
            let max = col.iter().copied().max().unwrap_or(1).max(1) as f64;
            let bh = (y_range.1 - y_range.0) / col.len().max(1) as f64;
            chart
                .draw_series(col.iter().enumerate().map(|(i, &c)| {
                    let t = c as f64 / max;
                    let shade = RGBColor((255.0 * (1.0 - t)) as u8, (255.0 * (1.0 - 0.6 * t)) as u8, 255);
                    let yb = y_range.0 + i as f64 * bh;
                    Rectangle::new([(xc - dx / 2.0, yb), (xc + dx / 2.0, yb + bh)], shade.filled())
                }))
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    };
    draw().map_err(err(path))?;
    root.present().map_err(|e| err(path)(e.to_string()))
}

/// Top view of the task: each stick's start region (outline), goal band (filled) and sampled
/// start poses (segments of the stick's length), coloured per stick.
pub fn geometry_png(path: &Path, cfg: &wiresort_env::EnvConfig, samples: usize) -> Result<(), ReportError> {
    let root = canvas(path, (700, 700))?;
    let draw = || -> Result<(), String> {
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("Task geometry, N = {} (top view)", cfg.objects), ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.35f64..0.35f64, -0.35f64..0.35f64)
            .map_err(|e| e.to_string())?;
        chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw().map_err(|e| e.to_string())?;
        if cfg.task == wiresort_env::TaskKind::Cables {
            return draw_wire_layouts(&mut chart, cfg, samples);
        }
        for (i, (r, g)) in cfg.init_regions().iter().zip(cfg.goal_regions()).enumerate() {
            let c = color(i);
            chart
                .draw_series([Rectangle::new([(r.x[0], r.y[0]), (r.x[1], r.y[1])], c.stroke_width(2))])
                .map_err(|e| e.to_string())?
                .label(format!("stick {i} start region / goal band"))
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.filled()));
            chart
                .draw_series([Rectangle::new([(g.x[0], g.y[0]), (g.x[1], g.y[1])], c.mix(0.5).filled())])
                .map_err(|e| e.to_string())?;
        }
        for s in 0..samples as u64 {
            let p = wiresort_env::reset::sample_placement(cfg, s).map_err(|e| e.to_string())?;
            for (i, st) in p.sticks.iter().enumerate() {
                let q = st.quat;
                let yaw = (2.0 * (q[0] * q[3] + q[1] * q[2])).atan2(1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]));
                let (dx, dy) = (0.1 * yaw.cos(), 0.1 * yaw.sin());
                let (x, y) = (st.pos[0], st.pos[1]);
                chart
                    .draw_series([PathElement::new(
                        vec![(x - dx, y - dy), (x + dx, y + dy)],
                        color(i).mix(0.6).stroke_width(1),
                    )])
                    .map_err(|e| e.to_string())?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        Ok(())
    };
    draw().map_err(err(path))?;
    root.present().map_err(|e| err(path)(e.to_string()))
}

/// The wire task's geometry on `chart`: per wire, the planned centre lines (clamp to free end,
/// before the settle) of `samples` resets, and its slot with the direction its end must point.
fn draw_wire_layouts<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    cfg: &wiresort_env::EnvConfig,
    samples: usize,
) -> Result<(), String> {
    let c = cfg.cable_task();
    let n = cfg.objects;
    for s in 0..samples as u64 {
        let layout = wiresort_env::cable_layout::sample_layout(cfg, s, 0).map_err(|e| e.to_string())?;
        for (i, line) in layout.polylines.iter().enumerate() {
            chart
                .draw_series([PathElement::new(
                    line.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>(),
                    color(i).mix(0.35).stroke_width(1),
                )])
                .map_err(|e| e.to_string())?;
        }
    }
    for i in 0..n {
        let ([x, y], h) = (c.slot_xy(i, n), c.slot_heading(i, n));
        let col = color(i);
        chart
            .draw_series([PathElement::new(
                vec![(x - 0.03 * h.cos(), y - 0.03 * h.sin()), (x + 0.03 * h.cos(), y + 0.03 * h.sin())],
                col.stroke_width(4),
            )])
            .map_err(|e| e.to_string())?
            .label(format!("wire {i}: slot (thick) and {samples} sampled layouts"))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], col.filled()));
        chart.draw_series([Circle::new((x, y), 5, col.filled())]).map_err(|e| e.to_string())?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}
