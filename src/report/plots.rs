//! SVG plots (plotters, SVG backend; text is laid out by the browser, so
//! no font files are needed).

use plotters::coord::Shift;
use plotters::prelude::*;

/// Plot width and height (px): at least 900 wide, so that a report is
/// readable at a glance.
const W: u32 = 960;
const H: u32 = 400;
/// Width of the legend column right of the data.
const LEGEND_W: u32 = 170;
/// Tick labels, axis descriptions and captions, in plotters' font units
/// (its SVG backend writes `size / 1.24` px: 15 gives 12.1 px, above the
/// 11 px that scripts/check-report.sh requires).
const TICK: u32 = 15;
const DESC: u32 = 16;
const CAPTION: u32 = 20;

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Mark {
    Line,
    Dot,
    Ring,
    Bar,
    Cross,
}

/// A legend column outside the data: one marker and name per entry.
fn legend(area: &DrawingArea<SVGBackend<'_>, Shift>, items: &[(String, RGBColor, Mark)]) {
    for (k, (name, c, mark)) in items.iter().enumerate() {
        let y = 50 + 22 * k as i32;
        let _ = match mark {
            Mark::Line => area.draw(&PathElement::new(vec![(8, y), (28, y)], c.stroke_width(2))),
            Mark::Dot => area.draw(&Circle::new((18, y), 4, c.filled())),
            Mark::Ring => area.draw(&Circle::new((18, y), 4, c.stroke_width(2))),
            Mark::Bar => area.draw(&Rectangle::new([(10, y - 6), (26, y + 6)], c.filled())),
            Mark::Cross => area.draw(&Cross::new((18, y), 5, c.stroke_width(2))),
        };
        let _ = area.draw(&Text::new(
            name.clone(),
            (34, y - 7),
            ("sans-serif", TICK).into_font(),
        ));
    }
}

/// The data area and the legend column of a plot.
type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;

fn areas<'a>(root: &Area<'a>) -> (Area<'a>, Area<'a>) {
    root.split_horizontally(W - LEGEND_W)
}

/// An integer tick label, or none between integers.
fn integer_label(v: &f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{:.0}", v)
    } else {
        String::new()
    }
}

fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    C[i % C.len()]
}

fn finish(svg: String) -> String {
    // plotters writes a standalone document; inline it as an element.
    svg.trim_start_matches("<?xml version=\"1.0\" encoding=\"UTF-8\"?>")
        .trim()
        .to_string()
}

/// Cost against iteration, one line per method, logarithmic cost axis
/// (the paper's Figures 11 and 12).
pub fn cost_history(series: &[(String, Vec<f64>)]) -> String {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (W, H)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (data, side) = areas(&root);
        let n = series
            .iter()
            .map(|(_, v)| v.len())
            .max()
            .unwrap_or(1)
            .max(2);
        let pos: Vec<f64> = series
            .iter()
            .flat_map(|(_, v)| v.iter().copied())
            .filter(|c| *c > 0.0 && c.is_finite())
            .collect();
        let lo = pos
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .max(1e-300);
        let hi = pos.iter().copied().fold(0.0, f64::max).max(lo * 10.0);
        let Ok(mut chart) = ChartBuilder::on(&data)
            .caption("cost against iteration", ("sans-serif", CAPTION))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(0f64..(n - 1) as f64, (lo / 2.0..hi * 2.0).log_scale())
        else {
            return String::new();
        };
        let _ = chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("cost")
            .x_labels((n - 1).clamp(2, 12))
            .x_label_formatter(&integer_label)
            .y_labels(7)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", TICK))
            .axis_desc_style(("sans-serif", DESC))
            .draw();
        let mut items = Vec::new();
        for (k, (name, v)) in series.iter().enumerate() {
            let c = palette(k);
            let pts: Vec<(f64, f64)> = v
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0.0)
                .map(|(i, c)| (i as f64, *c))
                .collect();
            let _ = chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)));
            let _ = chart.draw_series(pts.iter().map(|p| Circle::new(*p, 3, c.filled())));
            items.push((name.clone(), c, Mark::Line));
        }
        legend(&side, &items);
        let _ = root.present();
    }
    finish(s)
}

/// Residuals of every configuration: one point per residual, one colour
/// per leg (`per_leg` residuals per leg and pose, in leg order).
pub fn residuals(title: &str, residuals: &[Vec<f64>], per_leg: usize, unit: &str) -> String {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (W, H)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (data, side) = areas(&root);
        let amax = residuals
            .iter()
            .flatten()
            .fold(0.0f64, |m, r| m.max(r.abs()))
            .max(1e-12)
            * 1.1;
        let Ok(mut chart) = ChartBuilder::on(&data)
            .caption(title, ("sans-serif", CAPTION))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(0.5f64..residuals.len() as f64 + 0.5, -amax..amax)
        else {
            return String::new();
        };
        let _ = chart
            .configure_mesh()
            .x_desc("pose")
            .y_desc(format!("residual ({unit})"))
            .x_labels(residuals.len().clamp(1, 20))
            .x_label_formatter(&integer_label)
            .label_style(("sans-serif", TICK))
            .axis_desc_style(("sans-serif", DESC))
            .draw();
        let per = per_leg.max(1);
        let mut items = Vec::new();
        for leg in 0..6 {
            let c = palette(leg);
            let pts: Vec<(f64, f64)> = residuals
                .iter()
                .enumerate()
                .flat_map(|(k, r)| {
                    r.iter()
                        .enumerate()
                        .filter(move |(i, _)| (i / per) % 6 == leg)
                        .map(move |(i, v)| {
                            let dx = ((i % (6 * per)) as f64 / (6 * per) as f64 - 0.5) * 0.6;
                            (k as f64 + 1.0 + dx, *v)
                        })
                })
                .collect();
            let _ = chart.draw_series(pts.iter().map(|p| Circle::new(*p, 2, c.filled())));
            items.push((format!("leg {}", leg + 1), c, Mark::Dot));
        }
        legend(&side, &items);
        let _ = root.present();
    }
    finish(s)
}

/// Grouped bars: one group per label, one bar per series, logarithmic axis.
pub fn bars(title: &str, y_desc: &str, groups: &[String], series: &[(String, Vec<f64>)]) -> String {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (W, H)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (data, side) = areas(&root);
        let vals: Vec<f64> = series
            .iter()
            .flat_map(|(_, v)| v.iter().copied())
            .filter(|v| *v > 0.0)
            .collect();
        let lo = vals
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .max(1e-300)
            / 3.0;
        let hi = vals.iter().copied().fold(0.0, f64::max).max(lo * 10.0) * 3.0;
        let ng = groups.len().max(1);
        let Ok(mut chart) = ChartBuilder::on(&data)
            .caption(title, ("sans-serif", CAPTION))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(0f64..ng as f64, (lo..hi).log_scale())
        else {
            return String::new();
        };
        let labels = groups.to_vec();
        // At most 16 group labels, evenly spaced, so they never overlap.
        let every = ng.div_ceil(16);
        let _ = chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(ng * 2 + 1)
            .x_label_formatter(&|x| {
                let g = (x - 0.5).round();
                if (x - 0.5 - g).abs() > 1e-6 || g < 0.0 || !(g as usize).is_multiple_of(every) {
                    return String::new();
                }
                labels.get(g as usize).cloned().unwrap_or_default()
            })
            .y_desc(y_desc)
            .y_labels(7)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", TICK))
            .axis_desc_style(("sans-serif", DESC))
            .draw();
        let ns = series.len().max(1) as f64;
        let mut items = Vec::new();
        for (k, (name, v)) in series.iter().enumerate() {
            let c = palette(k);
            let rects: Vec<Rectangle<(f64, f64)>> = v
                .iter()
                .enumerate()
                .filter(|(_, y)| **y > 0.0)
                .map(|(g, y)| {
                    let x0 = g as f64 + 0.1 + 0.8 * k as f64 / ns;
                    Rectangle::new([(x0, lo), (x0 + 0.8 / ns, *y)], c.filled())
                })
                .collect();
            let _ = chart.draw_series(rects);
            items.push((name.clone(), c, Mark::Bar));
        }
        legend(&side, &items);
        let _ = root.present();
    }
    finish(s)
}

/// Top view (x, y) of nominal attachment points and calibrated ones with
/// the deviation magnified `gain` times; base points `a`, platform points
/// `b` (in their own frames).
pub fn top_view(
    nominal: &[(f64, f64, bool)],
    calibrated: &[(f64, f64, bool)],
    gain: f64,
) -> String {
    let mut s = String::new();
    {
        let side_px = W - LEGEND_W;
        let root = SVGBackend::with_string(&mut s, (W, side_px)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (data, side) = areas(&root);
        let tip = |n: &(f64, f64, bool), c: &(f64, f64, bool)| {
            (n.0 + gain * (c.0 - n.0), n.1 + gain * (c.1 - n.1))
        };
        let r = nominal
            .iter()
            .zip(calibrated)
            .flat_map(|(n, c)| [(n.0, n.1), tip(n, c)])
            .fold(1.0f64, |m, p| m.max(p.0.abs()).max(p.1.abs()))
            * 1.1;
        let Ok(mut chart) = ChartBuilder::on(&data)
            .caption(
                format!("attachment points, top view (deviations x{gain})"),
                ("sans-serif", CAPTION),
            )
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(-r..r, -r..r)
        else {
            return String::new();
        };
        let _ = chart
            .configure_mesh()
            .x_desc("x (mm)")
            .y_desc("y (mm)")
            .label_style(("sans-serif", TICK))
            .axis_desc_style(("sans-serif", DESC))
            .draw();
        let mut items = Vec::new();
        for (which, name, color) in [
            (false, "base a_i", palette(0)),
            (true, "platform b_i", palette(1)),
        ] {
            let sel: Vec<_> = nominal
                .iter()
                .zip(calibrated)
                .filter(|(n, _)| n.2 == which)
                .collect();
            let _ = chart.draw_series(
                sel.iter()
                    .map(|(n, _)| Circle::new((n.0, n.1), 4, color.stroke_width(2))),
            );
            let _ = chart.draw_series(sel.iter().map(|(n, c)| {
                PathElement::new(vec![(n.0, n.1), tip(n, c)], color.stroke_width(1))
            }));
            let _ = chart.draw_series(
                sel.iter()
                    .map(|(n, c)| Circle::new(tip(n, c), 3, color.filled())),
            );
            items.push((format!("{name} nominal"), color, Mark::Ring));
            items.push((format!("{name} calibrated"), color, Mark::Dot));
        }
        legend(&side, &items);
        let _ = root.present();
    }
    finish(s)
}

/// The colour of `t` in 0..1 on a blue-to-red scale.
fn heat(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(lerp(49.0, 215.0), lerp(130.0, 48.0), lerp(189.0, 39.0))
}

/// A chart over `xr` x `yr` (mm) with its mesh and axis names, for the
/// maps of an error over the workspace; `None` when plotters refuses the
/// ranges.
fn map_chart<'a, 'b>(
    data: &'a Area<'b>,
    title: &str,
    (xr, yr): (std::ops::Range<f64>, std::ops::Range<f64>),
    (x_desc, y_desc): (&str, &str),
) -> Option<
    ChartContext<
        'a,
        SVGBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
> {
    let mut chart = ChartBuilder::on(data)
        .caption(title, ("sans-serif", CAPTION))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(xr, yr)
        .ok()?;
    let _ = chart
        .configure_mesh()
        .x_desc(format!("{x_desc} (mm)"))
        .y_desc(format!("{y_desc} (mm)"))
        .label_style(("sans-serif", TICK))
        .axis_desc_style(("sans-serif", DESC))
        .draw();
    Some(chart)
}

/// The legend of a heat scale from `e0` to `e1`: five steps.
fn heat_legend(e0: f64, e1: f64, unit: &str, mark: Mark) -> Vec<(String, RGBColor, Mark)> {
    (0..5)
        .map(|k| {
            let t = k as f64 / 4.0;
            (format!("{:.4} {unit}", e0 + t * (e1 - e0)), heat(t), mark)
        })
        .collect()
}

/// A map of an error over the workspace: each pose at its measured
/// (x, y), coloured by its error (blue: smallest, red: largest).
pub fn error_map(title: &str, points: &[(f64, f64, f64)], unit: &str) -> String {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (W, H + 100)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (data, side) = areas(&root);
        let fold = |f: fn(&(f64, f64, f64)) -> f64| {
            points
                .iter()
                .map(f)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                })
        };
        let ((x0, x1), (y0, y1), (e0, e1)) = (fold(|p| p.0), fold(|p| p.1), fold(|p| p.2));
        let pad = |a: f64, b: f64| {
            let m = ((b - a) * 0.08).max(1.0);
            (a - m)..(b + m)
        };
        let (xr, yr) = if points.is_empty() {
            (-1.0..1.0, -1.0..1.0)
        } else {
            (pad(x0, x1), pad(y0, y1))
        };
        let Some(mut chart) = map_chart(&data, title, (xr, yr), ("x", "y")) else {
            return String::new();
        };
        let span = (e1 - e0).max(1e-300);
        let _ = chart.draw_series(
            points
                .iter()
                .map(|p| Circle::new((p.0, p.1), 5, heat((p.2 - e0) / span).filled())),
        );
        legend(&side, &heat_legend(e0, e1, unit, Mark::Dot));
        let _ = root.present();
    }
    finish(s)
}

/// A slice of the workspace coloured by a value in `unit`: one square per
/// grid cell `(a, b, value)` on the axes `axes`, spaced `step` (mm), with
/// the colour scale `range` shared between slices and the `marks`
/// (labelled `mark_label`, projected onto the slice) as black crosses.
#[allow(clippy::too_many_arguments)]
pub fn slice_map(
    title: &str,
    axes: (&str, &str),
    cells: &[(f64, f64, f64)],
    step: (f64, f64),
    range: (f64, f64),
    unit: &str,
    marks: &[(f64, f64)],
    mark_label: &str,
) -> String {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (W, H + 100)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (data, side) = areas(&root);
        let span = |f: fn(&(f64, f64, f64)) -> f64, h: f64| {
            let (a, b) = cells
                .iter()
                .map(f)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
            if a.is_finite() {
                (a - h)..(b + h)
            } else {
                -1.0..1.0
            }
        };
        let (xr, yr) = (span(|c| c.0, 0.5 * step.0), span(|c| c.1, 0.5 * step.1));
        let Some(mut chart) = map_chart(&data, title, (xr, yr), axes) else {
            return String::new();
        };
        let width = (range.1 - range.0).max(1e-300);
        let _ = chart.draw_series(cells.iter().map(|c| {
            let (h0, h1) = (0.5 * step.0, 0.5 * step.1);
            Rectangle::new(
                [(c.0 - h0, c.1 - h1), (c.0 + h0, c.1 + h1)],
                heat((c.2 - range.0) / width).filled(),
            )
        }));
        let _ = chart.draw_series(
            marks
                .iter()
                .map(|m| Cross::new((m.0, m.1), 5, BLACK.stroke_width(2))),
        );
        let mut items = heat_legend(range.0, range.1, unit, Mark::Bar);
        if !marks.is_empty() {
            items.push((mark_label.into(), BLACK, Mark::Cross));
        }
        legend(&side, &items);
        let _ = root.present();
    }
    finish(s)
}
