//! A single self-contained HTML report (inline CSS and SVG, no network):
//! robot and method summary, parameter tables with uncertainties and flags,
//! observability, and the plots of [`super::plots`].

use super::plots;
use crate::calib::summary::CalibrationSummary;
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

/// One table cell: text, possibly marked as a flag.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// The text (escaped when written).
    pub text: String,
    /// Whether it is a warning.
    pub flag: bool,
}

impl Cell {
    /// A plain cell.
    pub fn text(t: &str) -> Cell {
        Cell {
            text: t.to_string(),
            flag: false,
        }
    }

    /// A flag cell.
    pub fn flag(t: &str) -> Cell {
        Cell {
            text: t.to_string(),
            flag: true,
        }
    }

    /// A row of plain cells.
    pub fn row<S: AsRef<str>>(cells: &[S]) -> Vec<Cell> {
        cells.iter().map(|c| Cell::text(c.as_ref())).collect()
    }
}

/// An HTML page under construction.
pub struct Page {
    title: String,
    body: String,
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}\
th{background:#f0f0f0}td.l,th.l{text-align:left}.flag{color:#b00;font-weight:bold}figure{margin:1em 0}\
.plot svg{max-width:100%;height:auto;border:1px solid #ddd}.warnings{border:2px solid #b00;padding:0 1em;margin:1em 0}code{background:#f4f4f4;padding:0 3px}";

/// Script run on load: counts the plots that were laid out with a
/// non-empty size and records the count on the body, with an error for a
/// plot narrower than 900 px, text below 11 px or overlapping labels, so
/// a headless browser can check that the report rendered readably.
const CHECK: &str = "window.addEventListener('load',function(){try{var n=0,bad=[];\
document.querySelectorAll('.plot svg').forEach(function(s,k){var b=s.getBBox();if(b.width>0&&b.height>0)n++;\
if(parseFloat(s.getAttribute('width'))<900)bad.push('plot '+(k+1)+' narrower than 900 px');\
var t=Array.prototype.slice.call(s.querySelectorAll('text')).filter(function(e){return e.textContent.trim().length>0;});\
var r=t.map(function(e){if(parseFloat(getComputedStyle(e).fontSize)<11)bad.push('plot '+(k+1)+': text \"'+e.textContent.trim()+'\" below 11 px');return e.getBoundingClientRect();});\
for(var i=0;i<r.length;i++)for(var j=i+1;j<r.length;j++){var a=r[i],c=r[j];\
var w=Math.min(a.right,c.right)-Math.max(a.left,c.left),h=Math.min(a.bottom,c.bottom)-Math.max(a.top,c.top);\
if(w>1&&h>1)bad.push('plot '+(k+1)+': labels \"'+t[i].textContent.trim()+'\" and \"'+t[j].textContent.trim()+'\" overlap');}});\
document.body.setAttribute('data-plots-rendered',String(n));\
if(bad.length)document.body.setAttribute('data-error',bad.join('; '));}catch(e){document.body.setAttribute('data-error',String(e));}});";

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

    /// A table; the first column is left-aligned. Cells are escaped; flag
    /// cells are marked.
    pub fn table(&mut self, header: &[&str], rows: &[Vec<Cell>]) {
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
                let class = match (c.flag, i) {
                    (true, _) => " class=\"flag\"",
                    (false, 0) => " class=\"l\"",
                    _ => "",
                };
                let _ = write!(self.body, "<td{class}>{}</td>", esc(&c.text));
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
pub fn calibration_section(page: &mut Page, name: &str, cal: &CalibrationSummary) {
    page.h(2, &format!("Calibration {name}"));
    let weights = cal.weights.describe();
    page.p(&format!(
        "{} poses, {} residuals; solver: {:?} after {} iterations, cost {:.6e}, RMS residual {:.6} mm, s^2 = {:.4}. Weights: {weights}.",
        cal.poses,
        cal.residual_count,
        cal.termination,
        cal.iterations,
        cal.cost,
        cal.rms_residual_mm,
        cal.s2,
    ));
    warnings_list(page, cal);
    notes_list(page, cal);
    let o = &cal.observability;
    page.p(&format!(
        "Observability: rank {} of {} unknowns; condition number {:.3e}; Borm-Menq O1 {:.3e}; noise amplification O4 {:.3e}.",
        o.rank, o.parameters, o.condition_number, o.borm_menq_o1, o.noise_amplification_o4
    ));
    if !cal.not_identifiable_at_start.is_empty() {
        let rows: Vec<Vec<Cell>> = cal
            .not_identifiable_at_start
            .iter()
            .map(|d| {
                vec![
                    Cell::text(&d.parameter),
                    Cell::text(
                        &d.tied_to
                            .iter()
                            .map(|t| format!("{} ({:+.3})", t.parameter, t.coefficient))
                            .collect::<Vec<_>>()
                            .join(", "),
                    ),
                ]
            })
            .collect();
        page.p("Not identifiable from this data (held at their file values):");
        page.table(&["parameter", "tied to"], &rows);
    }
    parameter_table(page, cal);
    outlier_table(page, cal);
    prior_table(page, cal);
    page.plot(
        &plots::residuals(
            &format!("{name}: residuals per pose and leg"),
            cal.residuals_mm,
            cal.rows_per_leg(),
            "mm",
        ),
        &format!("{name}: unweighted residuals at the solution, coloured by leg."),
    );
}

/// The sanity gates that failed, with their likely causes and advice.
fn warnings_list(page: &mut Page, cal: &CalibrationSummary) {
    if cal.warnings.is_empty() {
        page.p("Sanity gates: all passed.");
        return;
    }
    page.body.push_str("<div class=\"warnings\"><p class=\"flag\">Do not trust this result without checking:</p><ul>");
    for w in cal.warnings {
        let causes: Vec<&str> = w.likely_causes.iter().map(|c| c.text()).collect();
        let _ = write!(
            page.body,
            "<li><span class=\"flag\">{}</span>",
            esc(&w.message)
        );
        if !causes.is_empty() {
            let _ = write!(page.body, "<br>likely causes: {}", esc(&causes.join("; ")));
        }
        for a in &w.advice {
            let _ = write!(page.body, "<br>{}", esc(a));
        }
        page.body.push_str("</li>");
    }
    page.body.push_str("</ul></div>\n");
}

/// The notes: remarks that are no reason for distrust.
fn notes_list(page: &mut Page, cal: &CalibrationSummary) {
    if cal.notes.is_empty() {
        return;
    }
    page.body
        .push_str("<p>Notes (no reason for distrust):</p><ul>");
    for n in cal.notes {
        let _ = write!(page.body, "<li>{}</li>", esc(&n.message));
    }
    page.body.push_str("</ul>\n");
}

/// How a parameter took part, in words.
fn status_text(s: crate::calib::ParamStatus) -> &'static str {
    use crate::calib::ParamStatus;
    match s {
        ParamStatus::Identified => "identified",
        ParamStatus::GaugeFixed => "fixed by the gauge",
        ParamStatus::Held => "held (not an unknown)",
        ParamStatus::Dependent => "held: not identifiable from this data",
    }
}

/// Every parameter with its status; a standard deviation only where the
/// parameter was identified.
fn parameter_table(page: &mut Page, cal: &CalibrationSummary) {
    use crate::calib::ParamStatus;
    let rows: Vec<Vec<Cell>> = cal
        .parameters
        .iter()
        .map(|p| {
            let identified = p.param_status == ParamStatus::Identified;
            vec![
                Cell::text(&p.name),
                Cell::text(p.unit),
                Cell::text(&fmt(p.nominal)),
                Cell::text(&fmt(p.value)),
                Cell::text(&fmt(p.value - p.nominal)),
                Cell::text(&if identified {
                    fmt(p.std)
                } else {
                    String::new()
                }),
                match p.param_status {
                    ParamStatus::Dependent => Cell::flag(status_text(p.param_status)),
                    s => Cell::text(status_text(s)),
                },
                match p.flag_kind {
                    Some(f) => Cell::flag(f.short()),
                    None => Cell::text(""),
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
            "status",
            "remark",
        ],
        &rows,
    );
}

fn outlier_table(page: &mut Page, cal: &CalibrationSummary) {
    let rows: Vec<Vec<Cell>> = cal
        .outlying()
        .map(|p| {
            vec![
                Cell::text(&p.index.to_string()),
                Cell::text(&p.line.to_string()),
                Cell::text(p.status),
                Cell::text(&format!("{:.4}", p.weight)),
                Cell::text(&format!("{:.2}", p.normalised_residual)),
            ]
        })
        .collect();
    if !rows.is_empty() {
        page.p("Configurations rejected or down-weighted as outliers:");
        page.table(
            &[
                "configuration",
                "line",
                "status",
                "weight",
                "normalised residual",
            ],
            &rows,
        );
    }
}

fn prior_table(page: &mut Page, cal: &CalibrationSummary) {
    if cal.priors.is_empty() {
        return;
    }
    let rows: Vec<Vec<Cell>> = cal
        .priors
        .iter()
        .map(|p| {
            vec![
                Cell::text(&p.name),
                Cell::text(&fmt(p.sigma)),
                Cell::text(&format!("{:+.2}", p.pull_sigmas)),
                Cell::text(&format!("{:.2}", p.prior_share)),
                if p.decided_by_prior {
                    Cell::flag("decided by the prior")
                } else {
                    Cell::text("")
                },
            ]
        })
        .collect();
    page.p("Priors: pull in prior standard deviations, and share (posterior/prior variance; near 1 when the data do not identify the parameter).");
    page.table(&["parameter", "prior std", "pull", "share", ""], &rows);
}

/// The page of one calibration (`calibrate --html`): the start robot, the
/// calibration, its cost history and the top view of the attachment points.
pub fn calibration_page(
    start: &Robot,
    calibrated: &Robot,
    name: &str,
    data: &str,
    summary: &CalibrationSummary,
    accuracy: Option<&crate::design::accuracy::CalibrationAccuracy>,
) -> String {
    let mut page = Page::new(&format!("hexcal calibration: {name} on {data}"));
    robot_section(&mut page, start, "Start robot");
    calibration_section(&mut page, name, summary);
    if let Some(a) = accuracy {
        accuracy_section(&mut page, a);
    }
    cost_plot(&mut page, &[(name.to_string(), summary.cost_history)]);
    top_view(&mut page, start, calibrated, name);
    page.finish()
}

/// The predicted accuracy of a calibration: per frame over the workspace
/// grid, and where the calibrated robot puts the home pose.
pub fn accuracy_section(page: &mut Page, a: &crate::design::accuracy::CalibrationAccuracy) {
    page.h(3, "Predicted accuracy");
    if a.frames.is_empty() {
        page.p("Not available: the covariance is singular.");
    } else {
        page.p(&format!(
            "From the covariance s^2 (J^T J)^-1, propagated through forward kinematics at {} poses of the workspace grid ({} per axis of x, y, z; rotations at home).",
            a.evaluation_poses, a.grid
        ));
        let rows: Vec<Vec<Cell>> = a
            .frames
            .iter()
            .map(|f| {
                Cell::row(&[
                    format!("{:?}", f.frame).to_lowercase(),
                    format!("{:.4}", f.position_mm.mean),
                    format!("{:.4}", f.position_mm.p95),
                    format!("{:.4}", f.position_mm.max),
                    format!("{:.5}", f.orientation_deg.mean),
                    format!("{:.5}", f.orientation_deg.max),
                ])
            })
            .collect();
        page.table(
            &[
                "frame",
                "position mean (mm)",
                "p95",
                "max",
                "orientation mean (deg)",
                "max",
            ],
            &rows,
        );
    }
    if let Some(h) = &a.home {
        page.p(&format!(
            "Home: from the start file's home leg readings the calibrated robot reaches {:.4} mm (dx {:+.4}, dy {:+.4}, dz {:+.4} mm) and {:.5} deg from the file's home{}.",
            h.distance_mm,
            h.offset_mm[0],
            h.offset_mm[1],
            h.offset_mm[2],
            h.rotation_deg,
            h.predicted.as_ref().map_or(String::new(), |p| format!(
                ", with a predicted error of {:.4} mm and {:.5} deg",
                p.position_mm, p.orientation_deg
            ))
        ));
    }
}

/// One slice of the workspace for [`prediction_slices`].
pub struct SliceMap {
    /// Its title.
    pub title: String,
    /// The names of its two axes.
    pub axes: (&'static str, &'static str),
    /// The grid spacing along them (mm).
    pub step: (f64, f64),
    /// `(a, b, error)` per cell.
    pub cells: Vec<(f64, f64, f64)>,
    /// The planned poses projected onto the slice.
    pub marks: Vec<(f64, f64)>,
}

/// Slices of the workspace coloured by the predicted position error, on
/// one colour scale.
pub fn prediction_slices(page: &mut Page, slices: &[SliceMap]) {
    let all = slices.iter().flat_map(|s| s.cells.iter().map(|c| c.2));
    let range = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    for s in slices {
        page.plot(
            &plots::slice_map(
                &s.title,
                s.axes,
                &s.cells,
                s.step,
                range,
                "mm",
                &s.marks,
                "planned pose",
            ),
            &format!("{}: predicted position error (blue: smallest, red: largest, one scale for every slice); crosses: the planned poses projected onto the slice.", s.title),
        );
    }
}

/// Cost histories of several calibrations on one plot.
pub fn cost_plot(page: &mut Page, runs: &[(String, &[f64])]) {
    let series: Vec<(String, Vec<f64>)> =
        runs.iter().map(|(n, c)| (n.clone(), c.to_vec())).collect();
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
    axis_plot(page, c);
    let map: Vec<(f64, f64, f64)> = c
        .poses
        .iter()
        .map(|(_, a)| (a.measured.p.x, a.measured.p.y, a.pose.position))
        .collect();
    page.plot(
        &plots::error_map("position error after calibration over the workspace", &map, "mm"),
        "Each validation pose at its measured position (top view), coloured by the calibrated robot's position error.",
    );
    let rows: Vec<Vec<Cell>> = c
        .poses
        .iter()
        .zip(c.improvements())
        .enumerate()
        .map(|(k, ((b, a), (ip, io)))| {
            Cell::row(&[
                format!("{}", k + 1),
                format!("{:.5}", b.pose.position),
                format!("{:.5}", a.pose.position),
                format!("{:.6}", b.pose.orientation.to_degrees()),
                format!("{:.6}", a.pose.orientation.to_degrees()),
                format!("{ip:.2} %"),
                format!("{io:.2} %"),
            ])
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

/// RMS error per axis, before and after.
fn axis_plot(page: &mut Page, c: &Comparison) {
    let rms = |after: bool| -> Vec<f64> {
        let st = c.stats(after);
        let (p, o) = (&st.position_mm, &st.orientation_deg);
        vec![p.x.rms, p.y.rms, p.z.rms, o.x.rms, o.y.rms, o.z.rms]
    };
    let groups: Vec<String> = [
        "x (mm)",
        "y (mm)",
        "z (mm)",
        "about x (deg)",
        "about y (deg)",
        "about z (deg)",
    ]
    .iter()
    .map(|g| g.to_string())
    .collect();
    page.plot(
        &plots::bars(
            "RMS error per axis",
            "RMS error (mm, deg)",
            &groups,
            &[("before".into(), rms(false)), ("after".into(), rms(true))],
        ),
        "Root-mean-square position error along each base axis (mm) and orientation error about it (deg), before and after calibration.",
    );
}
