//! A single self-contained HTML report (inline CSS and SVG, no network):
//! robot and method summary, parameter tables with uncertainties and flags,
//! observability, and the plots of [`super::plots`].

use super::plots;
use crate::calib::Calibration;
use crate::robot::Robot;
use crate::validate::Comparison;
use std::fmt::Write as _;

/// Escape text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// An HTML page under construction.
pub struct Page {
    title: String,
    body: String,
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}\
th{background:#f0f0f0}td.l,th.l{text-align:left}.flag{color:#b00;font-weight:bold}figure{margin:1em 0}\
.plot svg{max-width:100%;height:auto;border:1px solid #ddd}code{background:#f4f4f4;padding:0 3px}";

/// Script run on load: counts the plots that were laid out with a
/// non-empty size and records the count (and any error) on the body, so
/// a headless browser can check that the report rendered.
const CHECK: &str = "window.addEventListener('load',function(){try{var n=0;\
document.querySelectorAll('.plot svg').forEach(function(s){var b=s.getBBox();if(b.width>0&&b.height>0)n++;});\
document.body.setAttribute('data-plots-rendered',String(n));}catch(e){document.body.setAttribute('data-error',String(e));}});";

impl Page {
    /// A new page.
    pub fn new(title: &str) -> Page {
        Page {
            title: title.to_string(),
            body: String::new(),
        }
    }

    /// A heading.
    pub fn h(&mut self, level: u8, text: &str) {
        let _ = writeln!(self.body, "<h{level}>{}</h{level}>", esc(text));
    }

    /// A paragraph of text.
    pub fn p(&mut self, text: &str) {
        let _ = writeln!(self.body, "<p>{}</p>", esc(text));
    }

    /// Preformatted text.
    pub fn pre(&mut self, text: &str) {
        let _ = writeln!(self.body, "<pre>{}</pre>", esc(text));
    }

    /// A table; the first column is left-aligned. Cells are escaped; a
    /// cell starting with `!` is marked as a flag.
    pub fn table(&mut self, header: &[&str], rows: &[Vec<String>]) {
        self.body.push_str("<table><tr>");
        for (i, h) in header.iter().enumerate() {
            let _ = write!(
                self.body,
                "<th{}>{}</th>",
                if i == 0 { " class=\"l\"" } else { "" },
                esc(h)
            );
        }
        self.body.push_str("</tr>\n");
        for r in rows {
            self.body.push_str("<tr>");
            for (i, c) in r.iter().enumerate() {
                let (class, text) = match c.strip_prefix('!') {
                    Some(t) => (" class=\"flag\"", t),
                    None => (if i == 0 { " class=\"l\"" } else { "" }, c.as_str()),
                };
                let _ = write!(self.body, "<td{class}>{}</td>", esc(text));
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</table>\n");
    }

    /// An inline SVG plot with a caption.
    pub fn plot(&mut self, svg: &str, caption: &str) {
        let _ = writeln!(
            self.body,
            "<figure class=\"plot\">{svg}<figcaption>{}</figcaption></figure>",
            esc(caption)
        );
    }

    /// The complete document.
    pub fn finish(&self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style><script>{CHECK}</script></head>\n<body>\n<h1>{}</h1>\n{}<p><small>Written by hexcal {}.</small></p>\n</body></html>\n",
            esc(&self.title),
            esc(&self.title),
            self.body,
            env!("CARGO_PKG_VERSION")
        )
    }
}

/// The robot summary.
pub fn robot_section(page: &mut Page, robot: &Robot, label: &str) {
    page.h(2, &format!("{label}: {}", robot.name));
    let l = &robot.limits;
    page.p(&format!(
        "Stroke {} to {} mm, U-joint limit {:.1} deg, spherical-joint limit {:.1} deg; home at ({:.1}, {:.1}, {:.1}) mm.",
        l.stroke[0],
        l.stroke[1],
        l.ujoint.to_degrees(),
        l.sjoint.to_degrees(),
        robot.workspace.home_p[0],
        robot.workspace.home_p[1],
        robot.workspace.home_p[2]
    ));
}

fn fmt(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e-3 && x.abs() < 1e5 {
        format!("{x:.6}")
    } else {
        format!("{x:.3e}")
    }
}

/// One calibration: summary, observability, parameters, residual plot.
pub fn calibration_section(page: &mut Page, name: &str, cal: &Calibration) {
    page.h(2, &format!("Calibration {name}"));
    page.p(&format!(
        "{} poses, {} residuals; solver: {:?} after {} iterations, cost {:.6e}, RMS residual {:.6} mm, s^2 = {:.4}. Weights: {}.",
        cal.residuals.len(),
        cal.residual_count,
        cal.lm.termination,
        cal.lm.iterations,
        cal.lm.cost,
        cal.rms_mm,
        cal.s2,
        cal.weights.map_or("none (mm)".to_string(), |n| format!("leg {} mm, encoder {:.4} deg, device {} mm per point", n.leg, n.encoder.to_degrees(), n.device_point))
    ));
    let o = &cal.observability;
    page.p(&format!(
        "Observability: rank {} of {} unknowns; condition number {:.3e}; Borm-Menq O1 {:.3e}; noise amplification O4 {:.3e}.",
        o.rank, o.parameters, o.condition_number, o.borm_menq_o1, o.noise_amplification_o4
    ));
    if !cal.start_dependent.is_empty() {
        let rows: Vec<Vec<String>> = cal
            .start_dependent
            .iter()
            .map(|d| {
                vec![
                    cal.coordinates[d.coordinate].clone(),
                    d.tied_to
                        .iter()
                        .map(|(c, w)| format!("{} ({w:+.3})", cal.coordinates[*c]))
                        .collect::<Vec<_>>()
                        .join(", "),
                ]
            })
            .collect();
        page.p("Not identifiable from this data (held at their file values):");
        page.table(&["parameter", "tied to"], &rows);
    }
    let rows: Vec<Vec<String>> = cal
        .parameters
        .iter()
        .filter(|p| p.identified())
        .map(|p| {
            vec![
                p.name.clone(),
                p.unit.to_string(),
                fmt(p.nominal),
                fmt(p.value),
                fmt(p.value - p.nominal),
                fmt(p.std),
                if p.flagged {
                    "!std > |change|".into()
                } else {
                    String::new()
                },
            ]
        })
        .collect();
    page.table(
        &[
            "parameter",
            "unit",
            "nominal",
            "calibrated",
            "change",
            "std",
            "flag",
        ],
        &rows,
    );
    let flagged_poses: Vec<Vec<String>> = cal
        .poses
        .iter()
        .filter(|p| p.status != crate::calib::calibrate::PoseStatus::Used)
        .map(|p| {
            vec![
                p.index.to_string(),
                p.line.to_string(),
                format!("{:?}", p.status).to_lowercase(),
                format!("{:.4}", p.weight),
                format!("{:.2}", p.normalised_residual),
            ]
        })
        .collect();
    if !flagged_poses.is_empty() {
        page.p("Configurations rejected or down-weighted as outliers:");
        page.table(
            &[
                "configuration",
                "line",
                "status",
                "weight",
                "normalised residual",
            ],
            &flagged_poses,
        );
    }
    if !cal.priors.is_empty() {
        let rows: Vec<Vec<String>> = cal
            .priors
            .iter()
            .map(|p| {
                vec![
                    p.name.clone(),
                    fmt(p.sigma),
                    format!("{:+.2}", p.pull_sigmas),
                    format!("{:.2}", p.prior_share),
                    if p.decided_by_prior {
                        "!decided by the prior".into()
                    } else {
                        String::new()
                    },
                ]
            })
            .collect();
        page.p("Priors: pull in prior standard deviations, and share (posterior/prior variance; near 1 when the data do not identify the parameter).");
        page.table(&["parameter", "prior std", "pull", "share", ""], &rows);
    }
    let per_leg = match cal.residuals.first().map_or(0, |r| r.len()) {
        18 => 3,
        _ => 1,
    };
    page.plot(
        &plots::residuals(
            &format!("{name}: residuals per pose and leg"),
            &cal.residuals,
            per_leg,
            "mm",
        ),
        &format!("{name}: unweighted residuals at the solution, coloured by leg."),
    );
}

/// Cost histories of several calibrations on one plot.
pub fn cost_plot(page: &mut Page, runs: &[(String, &Calibration)]) {
    let series: Vec<(String, Vec<f64>)> = runs
        .iter()
        .map(|(n, c)| (n.clone(), c.lm.cost_history.clone()))
        .collect();
    page.plot(&plots::cost_history(&series), "Cost (weighted sum of squares) at the start and after every accepted Levenberg-Marquardt step.");
}

/// Top view of nominal and calibrated attachment points.
pub fn top_view(page: &mut Page, nominal: &Robot, calibrated: &Robot, name: &str) {
    let pts = |r: &Robot| -> Vec<(f64, f64, bool)> {
        r.geometry
            .legs
            .iter()
            .map(|l| (l.a[0], l.a[1], false))
            .chain(r.geometry.legs.iter().map(|l| (l.b[0], l.b[1], true)))
            .collect()
    };
    let (n, c) = (pts(nominal), pts(calibrated));
    let dev = n
        .iter()
        .zip(&c)
        .map(|(a, b)| (a.0 - b.0).hypot(a.1 - b.1))
        .fold(0.0, f64::max);
    let gain = if dev > 0.0 {
        (40.0 / dev).clamp(1.0, 1000.0).round()
    } else {
        1.0
    };
    page.plot(&plots::top_view(&n, &c, gain), &format!("{name}: nominal (rings) and calibrated (dots) attachment points, deviations magnified {gain} times; base points in o, platform points in c."));
}

/// Validation: errors per pose before and after, with the table.
pub fn validation_section(page: &mut Page, name: &str, c: &Comparison) {
    page.h(2, &format!("Validation {name}"));
    let groups: Vec<String> = (1..=c.poses.len()).map(|k| format!("pose {k}")).collect();
    let before_p: Vec<f64> = c.poses.iter().map(|(b, _)| b.pose.position).collect();
    let after_p: Vec<f64> = c.poses.iter().map(|(_, a)| a.pose.position).collect();
    let before_o: Vec<f64> = c
        .poses
        .iter()
        .map(|(b, _)| b.pose.orientation.to_degrees())
        .collect();
    let after_o: Vec<f64> = c
        .poses
        .iter()
        .map(|(_, a)| a.pose.orientation.to_degrees())
        .collect();
    page.plot(
        &plots::bars(
            "position error",
            "mm",
            &groups,
            &[("before".into(), before_p), ("after".into(), after_p)],
        ),
        "Position error of forward kinematics against the measured pose.",
    );
    page.plot(
        &plots::bars(
            "orientation error",
            "deg",
            &groups,
            &[("before".into(), before_o), ("after".into(), after_o)],
        ),
        "Orientation error.",
    );
    let rows: Vec<Vec<String>> = c
        .poses
        .iter()
        .zip(c.improvements())
        .enumerate()
        .map(|(k, ((b, a), (ip, io)))| {
            vec![
                format!("{}", k + 1),
                format!("{:.5}", b.pose.position),
                format!("{:.5}", a.pose.position),
                format!("{:.6}", b.pose.orientation.to_degrees()),
                format!("{:.6}", a.pose.orientation.to_degrees()),
                format!("{ip:.2} %"),
                format!("{io:.2} %"),
            ]
        })
        .collect();
    page.table(
        &[
            "pose",
            "before mm",
            "after mm",
            "before deg",
            "after deg",
            "improvement position",
            "improvement orientation",
        ],
        &rows,
    );
}
