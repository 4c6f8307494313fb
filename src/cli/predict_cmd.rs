//! `hexcal predict`: the pose accuracy a calibration will leave, before
//! measuring (or of a calibration, from its report's covariance).

use super::calib_cmds::WeightsArg;
use super::{check_outputs, emit, load_method, load_robot, CliError};
use clap::Args;
use hexcal::calib::uncertainty::ParamCovariance;
use hexcal::calib::CalibrationOptions;
use hexcal::design::predict::{self, PlanCovariance, PredictOptions, Predicted};
use nalgebra::DMatrix;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// `hexcal predict`
#[derive(Args)]
pub struct PredictArgs {
    /// Robot file (nominal parameters, workspace box).
    #[arg(long)]
    robot: PathBuf,
    /// The calibration method (m1, m2, m2-distance, m3, or a method file).
    #[arg(
        long,
        value_name = "m1|m2|m2-distance|m3|FILE",
        required_unless_present = "calibration"
    )]
    method: Option<String>,
    /// The planned poses the calibration will measure.
    #[arg(long, value_name = "PLAN.csv", required_unless_present_any = ["calibration", "counts"])]
    poses: Option<PathBuf>,
    /// Plan each of these pose counts (as `plan` does, seed 1) and tabulate
    /// the predicted mean and maximum error: how many poses are needed.
    #[arg(long, value_delimiter = ',', value_name = "8,12,16,30,60", conflicts_with_all = ["poses", "calibration"])]
    counts: Vec<usize>,
    /// Use this calibration report's covariance instead of a plan's.
    #[arg(long, value_name = "REPORT.json", conflicts_with_all = ["method", "poses"])]
    calibration: Option<PathBuf>,
    #[command(flatten)]
    eval: super::EvaluationArgs,
    /// Weighting of the residuals (as for calibrate).
    #[arg(long, value_enum, default_value = "paper")]
    weights: WeightsArg,
    /// Standard deviations of the noise model.
    #[command(flatten)]
    sigma: super::SigmaArgs,
    #[command(flatten)]
    files: super::FileArgs,
    /// JSON report (stdout gets the summary).
    #[arg(long)]
    report: Option<PathBuf>,
    /// HTML page: three slices of the workspace through home coloured by
    /// the predicted position error, with the planned poses marked.
    #[arg(long, value_name = "p.html", conflicts_with = "counts")]
    html: Option<PathBuf>,
}

/// The covariance of a calibration report (`covariance`: names, rows).
fn report_covariance(path: &Path) -> Result<ParamCovariance, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError(format!("{}: cannot read: {e}", path.display())))?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| CliError(format!("{}: not a JSON report: {e}", path.display())))?;
    let bad = |what: &str| {
        CliError(format!(
            "{}: key 'covariance': {what} (a calibration report of this version has names and matrix rows; null when singular)",
            path.display()
        ))
    };
    let c = &v["covariance"];
    let names: Vec<String> = c["names"]
        .as_array()
        .ok_or_else(|| bad("no names"))?
        .iter()
        .map(|n| {
            n.as_str()
                .map(String::from)
                .ok_or_else(|| bad("a name is not text"))
        })
        .collect::<Result<_, _>>()?;
    let rows = c["matrix"].as_array().ok_or_else(|| bad("no matrix"))?;
    let n = names.len();
    let mut m = DMatrix::zeros(n, n);
    for (a, row) in rows.iter().enumerate().take(n) {
        for b in 0..n {
            m[(a, b)] = row[b]
                .as_f64()
                .ok_or_else(|| bad("a value is not a number"))?;
        }
    }
    if rows.len() != n {
        return Err(bad("the matrix is not square with the names"));
    }
    Ok(ParamCovariance { names, matrix: m })
}

pub fn predict_cmd(a: PredictArgs) -> Result<(), CliError> {
    let mut inputs = vec![("--robot", a.robot.as_path())];
    for (flag, p) in [
        ("--poses", &a.poses),
        ("--at", &a.eval.at),
        ("--calibration", &a.calibration),
    ] {
        if let Some(p) = p {
            inputs.push((flag, p.as_path()));
        }
    }
    check_outputs(&[&a.report, &a.html], &inputs)?;
    if a.html.is_some() && a.html == a.report {
        return Err(CliError(
            "--report and --html must name different files".into(),
        ));
    }
    let robot = load_robot(&a.robot)?;
    let at = a.eval.poses(&robot, &a.files.read())?;
    if !a.counts.is_empty() {
        return counts(&a, &robot, &at, &inputs);
    }
    let (cov, noise, planned) = covariance(&a, &robot)?;
    let result = predict::predict_for(&robot, &cov, &at, &options(&a, noise))?;
    let report = predict::report(a.eval.frame, &at, &result);
    let text = match &result {
        Predicted::Unbounded(names) => format!(
            "hexcal predict: the plan cannot identify {}: the predicted error is unbounded\n",
            names.join(", ")
        ),
        Predicted::Bounded(p) => {
            if !p.unreachable.is_empty() {
                let list: Vec<usize> = p.unreachable.iter().map(|k| k + 1).collect();
                super::warn(&format!(
                    "{} evaluation poses not reachable, skipped: {list:?}",
                    list.len()
                ));
            }
            let s = &report["summary"];
            let f = |a: &str, b: &str| s[a][b].as_f64().unwrap_or(f64::NAN);
            format!(
                "hexcal predict: {} evaluation poses, {:?} frame: position error mean {:.4} mm, p95 {:.4}, max {:.4}; orientation mean {:.5} deg, max {:.5}\n",
                p.calibration.len(),
                a.eval.frame,
                f("position_mm", "mean"),
                f("position_mm", "p95"),
                f("position_mm", "max"),
                f("orientation_deg", "mean"),
                f("orientation_deg", "max"),
            )
        }
    };
    if let Some(rp) = &a.report {
        emit(
            &Some(rp.clone()),
            &inputs,
            &hexcal::report::json_text(&report),
        )?;
    }
    if let Some(hp) = &a.html {
        let page = html_page(&a, &robot, &cov, &options(&a, noise), &planned, &text)?;
        emit(&Some(hp.clone()), &inputs, &page)?;
    }
    super::print(&text)
}

/// Grid points per axis of the HTML page's slices.
const SLICE_POINTS: usize = 15;

/// The HTML page: the summary, and the three slices through home
/// coloured by the predicted position error, planned poses marked.
fn html_page(
    a: &PredictArgs,
    robot: &hexcal::robot::Robot,
    cov: &PlanCovariance,
    o: &PredictOptions,
    planned: &[hexcal::robot::Pose],
    summary: &str,
) -> Result<String, CliError> {
    use hexcal::report::html::{self, Page};
    let mut page = Page::new(&format!("hexcal predict: {}", a.robot.display()));
    page.p(summary.trim());
    let PlanCovariance::Bounded(c) = cov else {
        return Ok(page.finish());
    };
    const AXES: [&str; 3] = ["x", "y", "z"];
    let mut slices = Vec::new();
    for sl in predict::slices(robot, SLICE_POINTS) {
        let p = predict::predict(robot, c, &sl.poses, o)?;
        let reached = (0..sl.poses.len()).filter(|k| !p.unreachable.contains(k));
        let cells = reached
            .zip(&p.calibration)
            .map(|(k, e)| {
                let x = &sl.poses[k].p;
                (x[sl.axes.0], x[sl.axes.1], e.position_mm)
            })
            .collect();
        let marks = planned
            .iter()
            .map(|q| (q.p[sl.axes.0], q.p[sl.axes.1]))
            .collect();
        let (u, v) = (AXES[sl.axes.0], AXES[sl.axes.1]);
        let title = format!("{u}-{v} slice through home ({:?} frame)", a.eval.frame).to_lowercase();
        slices.push(html::SliceMap {
            title,
            axes: (u, v),
            step: sl.step,
            cells,
            marks,
        });
    }
    html::prediction_slices(&mut page, &slices);
    Ok(page.finish())
}

/// The parameters' covariance (a plan's or a calibration's) and the leg
/// sigma at use time, with the planned poses (none for a calibration).
fn covariance(
    a: &PredictArgs,
    robot: &hexcal::robot::Robot,
) -> Result<(PlanCovariance, f64, Vec<hexcal::robot::Pose>), CliError> {
    if let Some(c) = &a.calibration {
        let noise = a
            .weights
            .noise(&a.sigma, hexcal::method::DeviceKind::Pose)?;
        return Ok((
            PlanCovariance::Bounded(report_covariance(c)?),
            noise.map_or(0.0, |n| n.leg),
            Vec::new(),
        ));
    }
    let (calib, noise) = calibration_options(a)?;
    let poses =
        super::load_poses(a.poses.as_ref().expect("required by clap"), &a.files.read())?.poses;
    Ok((
        predict::plan_covariance(robot, &calib, &poses)?,
        noise,
        poses,
    ))
}

/// The calibration a plan is for (`--method`, the noise options), and
/// the leg sigma at use time.
fn calibration_options(a: &PredictArgs) -> Result<(CalibrationOptions, f64), CliError> {
    let spec = load_method(a.method.as_deref().expect("required by clap"))?;
    let mut calib = CalibrationOptions::for_spec(spec);
    let Some(noise) = a.weights.noise(&a.sigma, calib.method.device)? else {
        return Err(CliError(
            "--weights none: a prediction needs the noise model".into(),
        ));
    };
    calib.weights = Some(noise);
    Ok((calib, noise.leg))
}

/// The prediction's frame, tool and leg sigma.
fn options(a: &PredictArgs, leg_sigma: f64) -> PredictOptions {
    PredictOptions {
        frame: a.eval.frame,
        tool: a.eval.tool(),
        leg_sigma,
    }
}

/// `--counts`: a plan per count, and its predicted mean and maximum error.
fn counts(
    a: &PredictArgs,
    robot: &hexcal::robot::Robot,
    at: &[hexcal::robot::Pose],
    inputs: &[(&str, &Path)],
) -> Result<(), CliError> {
    let (calib, noise) = calibration_options(a)?;
    let opts = options(a, noise);
    let mut rows = Vec::new();
    let mut text = format!(
        "hexcal predict: {} evaluation poses, {:?} frame, by planned pose count\n{:>6} {:>14} {:>14} {:>16} {:>16}\n",
        at.len(), a.eval.frame, "poses", "mean mm", "max mm", "mean deg", "max deg"
    );
    for &count in &a.counts {
        let plan = hexcal::design::plan::plan(
            robot,
            &hexcal::design::PlanOptions::new(calib.clone(), count),
            &mut |_| {},
        )?;
        let cov = predict::plan_covariance(robot, &calib, &plan.poses)?;
        let r = predict::report(
            a.eval.frame,
            at,
            &predict::predict_for(robot, &cov, at, &opts)?,
        );
        let f = |q: &str, k: &str| r["summary"][q][k].as_f64();
        let cell =
            |v: Option<f64>, d: usize| v.map_or("unbounded".to_string(), |x| format!("{x:.d$}"));
        text += &format!(
            "{count:>6} {:>14} {:>14} {:>16} {:>16}\n",
            cell(f("position_mm", "mean"), 4),
            cell(f("position_mm", "max"), 4),
            cell(f("orientation_deg", "mean"), 5),
            cell(f("orientation_deg", "max"), 5)
        );
        rows.push(serde_json::json!({"count": count, "summary": r["summary"], "unbounded": r["unbounded"]}));
    }
    if let Some(rp) = &a.report {
        let report = serde_json::json!({"format": "hexcal-report/1", "command": "predict", "frame": a.eval.frame, "evaluation_poses": at.len(), "counts": rows});
        emit(
            &Some(rp.clone()),
            inputs,
            &hexcal::report::json_text(&report),
        )?;
    }
    super::print(&text)
}
