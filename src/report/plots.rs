//! SVG plots (plotters, SVG backend; text is laid out by the browser, so
//! no font files are needed).

use plotters::prelude::*;

const W: u32 = 640;
const H: u32 = 320;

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
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption("cost against iteration", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..(n - 1) as f64, (lo / 2.0..hi * 2.0).log_scale())
        else {
            return String::new();
        };
        let _ = chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("cost")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw();
        for (k, (name, v)) in series.iter().enumerate() {
            let c = palette(k);
            let pts: Vec<(f64, f64)> = v
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0.0)
                .map(|(i, c)| (i as f64, *c))
                .collect();
            if let Ok(a) = chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))) {
                a.label(name.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2))
                });
            }
            let _ = chart.draw_series(pts.iter().map(|p| Circle::new(*p, 3, c.filled())));
        }
        let _ = chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw();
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
        let amax = residuals
            .iter()
            .flatten()
            .fold(0.0f64, |m, r| m.max(r.abs()))
            .max(1e-12)
            * 1.1;
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(0.5f64..residuals.len() as f64 + 0.5, -amax..amax)
        else {
            return String::new();
        };
        let _ = chart
            .configure_mesh()
            .x_desc("pose")
            .y_desc(format!("residual ({unit})"))
            .draw();
        for leg in 0..6 {
            let c = palette(leg);
            let pts: Vec<(f64, f64)> = residuals
                .iter()
                .enumerate()
                .flat_map(|(k, r)| {
                    let per = per_leg.max(1);
                    r.iter()
                        .enumerate()
                        .filter(move |(i, _)| (i / per) % 6 == leg)
                        .map(move |(i, v)| {
                            (
                                k as f64
                                    + 1.0
                                    + ((i % (6 * per)) as f64 / (6 * per) as f64 - 0.5) * 0.6,
                                *v,
                            )
                        })
                })
                .collect();
            if let Ok(a) = chart.draw_series(pts.iter().map(|p| Circle::new(*p, 2, c.filled()))) {
                a.label(format!("leg {}", leg + 1))
                    .legend(move |(x, y)| Circle::new((x + 8, y), 3, c.filled()));
            }
        }
        let _ = chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw();
        let _ = root.present();
    }
    finish(s)
}

/// Grouped bars: one group per pose, one bar per series, logarithmic axis.
pub fn bars(title: &str, y_desc: &str, groups: &[String], series: &[(String, Vec<f64>)]) -> String {
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (W, H)).into_drawing_area();
        let _ = root.fill(&WHITE);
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
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(0f64..ng as f64, (lo..hi).log_scale())
        else {
            return String::new();
        };
        let labels = groups.to_vec();
        let _ = chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(ng)
            .x_label_formatter(&|x| labels.get(x.floor() as usize).cloned().unwrap_or_default())
            .y_desc(y_desc)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw();
        let ns = series.len().max(1) as f64;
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
            if let Ok(a) = chart.draw_series(rects) {
                a.label(name.clone()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled())
                });
            }
        }
        let _ = chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw();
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
        let root = SVGBackend::with_string(&mut s, (W, W)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let pts: Vec<(f64, f64)> = nominal
            .iter()
            .zip(calibrated)
            .flat_map(|(n, c)| {
                [
                    (n.0, n.1),
                    (n.0 + gain * (c.0 - n.0), n.1 + gain * (c.1 - n.1)),
                ]
            })
            .collect();
        let r = pts
            .iter()
            .fold(1.0f64, |m, p| m.max(p.0.abs()).max(p.1.abs()))
            * 1.1;
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(
                format!("attachment points, top view (deviations x{gain})"),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(-r..r, -r..r)
        else {
            return String::new();
        };
        let _ = chart
            .configure_mesh()
            .x_desc("x (mm)")
            .y_desc("y (mm)")
            .draw();
        for (which, name, color) in [
            (false, "base a_i", palette(0)),
            (true, "platform b_i", palette(1)),
        ] {
            let sel: Vec<_> = nominal
                .iter()
                .zip(calibrated)
                .filter(|(n, _)| n.2 == which)
                .collect();
            if let Ok(a) = chart.draw_series(
                sel.iter()
                    .map(|(n, _)| Circle::new((n.0, n.1), 4, color.stroke_width(2))),
            ) {
                a.label(format!("{name} nominal"))
                    .legend(move |(x, y)| Circle::new((x + 8, y), 4, color.stroke_width(2)));
            }
            let tips: Vec<(f64, f64)> = sel
                .iter()
                .map(|(n, c)| (n.0 + gain * (c.0 - n.0), n.1 + gain * (c.1 - n.1)))
                .collect();
            let _ =
                chart.draw_series(sel.iter().zip(&tips).map(|((n, _), t)| {
                    PathElement::new(vec![(n.0, n.1), *t], color.stroke_width(1))
                }));
            if let Ok(a) =
                chart.draw_series(tips.iter().map(|t| Circle::new(*t, 3, color.filled())))
            {
                a.label(format!("{name} calibrated"))
                    .legend(move |(x, y)| Circle::new((x + 8, y), 3, color.filled()));
            }
        }
        let _ = chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw();
        let _ = root.present();
    }
    finish(s)
}
