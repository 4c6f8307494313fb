//! The demo's tables (terminal) and page (HTML), rendered from a
//! [`Study`]: the Table II, III and IV analogues beside the paper's figures.

use super::html::{self, Cell, Page};
use crate::calib::summary::Provenance;
use crate::study::{paper_column, Study, PAPER_RANKS, PAPER_TABLE_III, PAPER_TABLE_IV};
use std::fmt::Write as _;

/// A tracker run's report provenance as the demo writes it.
pub fn tracker_provenance(study: &Study, t: &crate::study::TrackerRun) -> Provenance {
    Provenance {
        seed: study.options.seed,
        robot: format!("nominal-tracker-{}.toml", t.reflectors),
        data: format!("data-tracker-{}.csv", t.reflectors),
    }
}

/// The run's report provenance as the demo writes it.
pub fn provenance(study: &Study, run: &crate::study::Run) -> Provenance {
    Provenance {
        seed: study.options.seed,
        robot: "nominal.toml".into(),
        data: format!("data-{}.csv", run.method.name()),
    }
}

fn table2_rows(study: &Study) -> Vec<Vec<String>> {
    study
        .ranks
        .iter()
        .zip(PAPER_RANKS)
        .map(|(r, paper)| {
            vec![
                r.method.paper_name().to_string(),
                r.unknowns.to_string(),
                r.rank.to_string(),
                paper.to_string(),
            ]
        })
        .collect()
}

fn table3_rows(study: &Study) -> Vec<Vec<String>> {
    study
        .cross
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let mut r = vec![row.criterion.paper_name().to_string()];
            r.extend(
                row.percent
                    .iter()
                    .enumerate()
                    .map(|(j, p)| format!("{p:.2} [{:.2}]", PAPER_TABLE_III[i][j])),
            );
            r
        })
        .collect()
}

fn table4_rows(study: &Study) -> Vec<Vec<String>> {
    let mut rows: Vec<Vec<String>> = (0..5)
        .map(|k| {
            vec![if k < 4 {
                format!("validation {}", k + 1)
            } else {
                "mean of 16 calibration poses".into()
            }]
        })
        .collect();
    for run in &study.runs {
        let pc = paper_column(run.method);
        for (k, (ip, io)) in run.validation.iter().enumerate() {
            rows[k].push(format!(
                "{ip:.2} / {io:.2} [{:.1}/{:.1}]",
                PAPER_TABLE_IV[k][pc].0, PAPER_TABLE_IV[k][pc].1
            ));
        }
        let (mp, mo) = run.calibration_mean;
        rows[4].push(format!(
            "{mp:.2} / {mo:.2} [{:.1}/{:.1}]",
            PAPER_TABLE_IV[4][pc].0, PAPER_TABLE_IV[4][pc].1
        ));
    }
    rows
}

fn intro(study: &Study, files: &str, s: &mut String) {
    let seed = study.options.seed;
    let _ = writeln!(
        s,
        "hexcal demo (seed {seed}): the paper's experiment in simulation on the built-in robot"
    );
    let _ = writeln!(
        s,
        "robot: {}; actual robot = nominal + the paper's uniform errors",
        study.nominal.name
    );
    let _ = writeln!(s, "per method: 16 poses planned by DETMAX from {} candidates; 4 random validation poses; paper sensor noise", study.options.candidates);
    let _ = writeln!(s, "(leg 4 um, encoder 0.001 deg, device 5 um per point). Files in {files}/ (robots, poses, data, reports, report.html)");
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Table II analogue: unknowns and numerical rank (theta_i.1 freed for M-II, M-III)"
    );
    let _ = writeln!(
        s,
        "{:<8} {:>10} {:>6} {:>12}",
        "method", "unknowns", "rank", "paper rank"
    );
    for r in table2_rows(study) {
        let _ = writeln!(s, "{:<8} {:>10} {:>6} {:>12}", r[0], r[1], r[2], r[3]);
    }
}

fn calibrations(study: &Study, s: &mut String) {
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Calibrations (residuals weighted by the sensor noise model):"
    );
    let _ = writeln!(
        s,
        "{:<18} {:>8} {:>6} {:>10} {:>13} {:>8}  termination",
        "method", "unknowns", "rank", "iterations", "RMS resid mm", "flagged"
    );
    for run in &study.runs {
        let cal = &run.cal;
        let flagged = cal.parameters.iter().filter(|p| p.is_flagged()).count();
        let _ = writeln!(
            s,
            "{:<18} {:>8} {:>6} {:>10} {:>13.6} {:>8}  {:?}",
            run.name,
            cal.coordinates.len(),
            cal.observability.rank,
            cal.lm.iterations,
            cal.rms_mm,
            flagged,
            cal.lm.termination
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "Table III analogue: each criterion with each method's a_i, b_i, l_i (others re-identified), % from nominal (0) to own minimum (100); paper in brackets");
    let _ = writeln!(
        s,
        "{:<10} {:>22} {:>22} {:>22}",
        "criterion", "params of M-I", "params of M-II", "params of M-III"
    );
    for r in table3_rows(study) {
        let _ = writeln!(s, "{:<10} {:>22} {:>22} {:>22}", r[0], r[1], r[2], r[3]);
    }
}

fn accuracy(study: &Study, s: &mut String) {
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "Pose error of the nominal model before calibration, mm / deg:"
    );
    for (k, e) in study.before_validation.iter().enumerate() {
        let _ = writeln!(
            s,
            "  validation {}: {:.4} / {:.5}",
            k + 1,
            e.pose.position,
            e.pose.orientation.to_degrees()
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "Table IV analogue: accuracy improvement 1 - after/before, position / orientation (%); paper's Hexapode 300 in brackets");
    let _ = write!(s, "{:<20}", "poses");
    for run in &study.runs {
        let _ = write!(s, " {:>27}", run.name);
    }
    let _ = writeln!(s);
    for row in table4_rows(study) {
        let label = if row[0].starts_with("mean") {
            "mean of 16 calib."
        } else {
            &row[0]
        };
        let _ = write!(s, "{label:<20}");
        for cell in &row[1..] {
            let _ = write!(s, " {cell:>27}");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
    predicted_rows(s, study);
    let _ = writeln!(
        s,
        "For comparison, M-I on 16 random poses instead of planned ones: mean validation improvement {:.2} % in position (condition number {:.3e} against {:.3e} planned).",
        study.random_improvement,
        study.random_m1.observability.condition_number,
        study.runs[0].cal.observability.condition_number
    );
}

/// The RMS pose error after calibration on the validation poses: the
/// covariance's prediction (with the validation legs' noise) against the
/// simulation's, both in the base frame the gauge fixes.
pub fn simulated_rms(run: &crate::study::Run) -> (f64, f64) {
    let n = run.comparison.poses.len().max(1) as f64;
    let (mut p, mut o) = (0.0, 0.0);
    for (_, after) in &run.comparison.poses {
        p += after.position.norm_squared();
        o += after.rotation.norm_squared();
    }
    ((p / n).sqrt(), (o / n).sqrt().to_degrees())
}

fn predicted_rows(s: &mut String, study: &Study) {
    let _ = writeln!(s, "Predicted against simulated: RMS pose error after calibration on the validation poses, position mm / orientation deg (base frame; predicted from each calibration's covariance with the legs' noise)");
    for (label, of) in [("predicted", true), ("simulated", false)] {
        let _ = write!(s, "{label:<20}");
        for run in &study.runs {
            let cell = match (of, run.predicted) {
                (true, Some((p, o))) => format!("{p:.4} / {o:.5}"),
                (true, None) => "singular".to_string(),
                (false, _) => {
                    let (p, o) = simulated_rms(run);
                    format!("{p:.4} / {o:.5}")
                }
            };
            let _ = write!(s, " {cell:>27}");
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
}

/// The laser-tracker rows beside M-I: unknowns, rank, mean improvement
/// over the validation poses and over the calibration poses.
fn tracker_rows(study: &Study) -> Vec<Vec<String>> {
    let mean = |v: &[(f64, f64)]| {
        let n = v.len().max(1) as f64;
        (
            v.iter().map(|x| x.0).sum::<f64>() / n,
            v.iter().map(|x| x.1).sum::<f64>() / n,
        )
    };
    let m1 = study
        .runs
        .iter()
        .find(|r| r.method == crate::calib::Method::M1);
    let mut rows = Vec::new();
    if let Some(r) = m1 {
        let (vp, vo) = mean(&r.validation);
        rows.push(row(
            "M-I (pose device)",
            &r.cal,
            (vp, vo),
            r.calibration_mean,
        ));
    }
    for t in &study.trackers {
        rows.push(row(
            &t.method.name,
            &t.cal,
            mean(&t.validation),
            t.calibration_mean,
        ));
    }
    rows
}

fn row(
    name: &str,
    cal: &crate::calib::Calibration,
    val: (f64, f64),
    cal_mean: (f64, f64),
) -> Vec<String> {
    vec![
        name.to_string(),
        cal.coordinates.len().to_string(),
        cal.observability.rank.to_string(),
        format!("{:.6}", cal.rms_mm),
        format!("{:.2} / {:.2}", val.0, val.1),
        format!("{:.2} / {:.2}", cal_mean.0, cal_mean.1),
    ]
}

const TRACKER_HEADER: [&str; 6] = [
    "method",
    "unknowns",
    "rank",
    "RMS resid mm",
    "validation % pos / ori",
    "calibration % pos / ori",
];

fn trackers(study: &Study, s: &mut String) {
    let _ = writeln!(s);
    let _ = writeln!(s, "Laser-tracker study (beyond the paper): a position-only device sees 1 or 3 reflectors on the platform (5 um per coordinate), legs measured, 16 planned poses; mean accuracy improvement beside M-I");
    let h = TRACKER_HEADER;
    let _ = writeln!(
        s,
        "{:<32} {:>8} {:>5} {:>13} {:>23} {:>24}",
        h[0], h[1], h[2], h[3], h[4], h[5]
    );
    for r in tracker_rows(study) {
        let _ = writeln!(
            s,
            "{:<32} {:>8} {:>5} {:>13} {:>23} {:>24}",
            r[0], r[1], r[2], r[3], r[4], r[5]
        );
    }
}

/// The demo's standard output; `files` names the output folder.
pub fn terminal(study: &Study, files: &str) -> String {
    let mut s = String::new();
    intro(study, files, &mut s);
    calibrations(study, &mut s);
    accuracy(study, &mut s);
    trackers(study, &mut s);
    s
}

fn cells(rows: Vec<Vec<String>>) -> Vec<Vec<Cell>> {
    rows.iter().map(|r| Cell::row(r)).collect()
}

/// The demo's HTML report.
pub fn page(study: &Study) -> String {
    let seed = study.options.seed;
    let mut page = Page::new(&format!("hexcal demo (seed {seed})"));
    html::robot_section(&mut page, &study.nominal, "Nominal robot");
    page.p(&format!("Actual robot: nominal plus the paper's uniform errors (seed {seed}). 16 poses per method planned by DETMAX from {} candidates, 4 random validation poses, paper sensor noise.", study.options.candidates));
    page.h(2, "Table II analogue: identifiability");
    page.table(
        &["method", "unknowns", "rank", "paper rank"],
        &cells(table2_rows(study)),
    );
    page.h(
        2,
        "Table III analogue: cross-evaluation (%, paper in brackets)",
    );
    page.table(
        &[
            "criterion",
            "params of M-I",
            "params of M-II",
            "params of M-III",
        ],
        &cells(table3_rows(study)),
    );
    page.h(
        2,
        "Table IV analogue: accuracy improvement (%, position / orientation, paper in brackets)",
    );
    let mut header = vec!["poses".to_string()];
    header.extend(study.runs.iter().map(|r| r.name.clone()));
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    page.table(&header, &cells(table4_rows(study)));
    page.h(2, "Convergence");
    let costs: Vec<(String, &[f64])> = study
        .runs
        .iter()
        .map(|r| (r.name.clone(), r.cal.lm.cost_history.as_slice()))
        .collect();
    html::cost_plot(&mut page, &costs);
    for run in &study.runs {
        let summary = run.cal.summary(&provenance(study, run));
        html::calibration_section(&mut page, &run.name, &summary);
        html::validation_section(
            &mut page,
            &format!("{} (validation poses, against the actual pose)", run.name),
            &run.comparison,
        );
    }
    if let Some(run) = study
        .runs
        .iter()
        .find(|r| r.method == crate::calib::Method::M3)
    {
        page.h(2, "Attachment points");
        html::top_view(&mut page, &study.nominal, &run.cal.robot, &run.name);
    }
    page.finish()
}
