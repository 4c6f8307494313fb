//! `hexcal plan`: optimal measurement poses by DETMAX.

use super::calib_cmds::WeightsArg;
use super::{check_outputs, emit, load_method, load_robot, CliError};
use clap::Args;
use hexcal::calib::CalibrationOptions;
use hexcal::design::criteria::Criterion;
use hexcal::design::{plan, PlanOptions};
use hexcal::io::table;
use std::path::PathBuf;

/// `hexcal plan`
#[derive(Args)]
pub struct PlanArgs {
    /// Robot file (nominal parameters, limits, workspace box).
    #[arg(long)]
    robot: PathBuf,
    /// Calibration method the poses are for: m1, m2, m2-distance, m3, or a method file.
    #[arg(long, value_name = "m1|m2|m2-distance|m3|FILE")]
    method: String,
    /// Number of poses to choose.
    #[arg(long)]
    count: usize,
    /// Number of random reachable candidate poses to choose from.
    #[arg(long, default_value_t = 10_000)]
    candidates: usize,
    /// Seed of the candidates and of the start design.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Do not count the U-joint defects among the unknowns (M-II, M-III).
    #[arg(long)]
    no_ujoint_defects: bool,
    /// Weighting of the residuals (as for calibrate).
    #[arg(long, value_enum, default_value = "paper")]
    weights: WeightsArg,
    /// Standard deviations of the weights.
    #[command(flatten)]
    sigma: super::SigmaArgs,
    /// Keep every chosen pose this many percent of the stroke range from
    /// either end of the stroke (the real robot differs from the file).
    #[arg(long, value_name = "PERCENT", default_value_t = 2.0)]
    margin: f64,
    /// Keep every chosen pose this many degrees from each U-joint and
    /// spherical-joint limit.
    #[arg(long, value_name = "DEG", default_value_t = 0.5)]
    angle_margin: f64,
    /// What the plan optimises: d (D-optimal, det(J^T J)), i (the mean over
    /// the evaluation poses of position_mm^2 + (rho orientation_rad)^2,
    /// rho the platform radius) or g (its maximum); i and g evaluate at
    /// --at or --grid poses, in --frame, at --tool.
    #[arg(long, value_enum, default_value = "d")]
    criterion: Criterion,
    /// The evaluation poses, frame and tool point of --criterion i|g.
    #[command(flatten)]
    eval: super::EvaluationArgs,
    #[command(flatten)]
    write: super::WriteArgs,
    /// Output pose file.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn plan_cmd(a: PlanArgs) -> Result<(), CliError> {
    let mut inputs = vec![("--robot", a.robot.as_path())];
    if let Some(at) = &a.eval.at {
        inputs.push(("--at", at.as_path()));
    }
    check_outputs(&[&a.out], &inputs)?;
    let robot = load_robot(&a.robot)?;
    if a.eval.at.is_some() && a.criterion == Criterion::D {
        return Err(CliError(
            "--at: the evaluation poses are those of --criterion i or g; the D criterion has none"
                .into(),
        ));
    }
    let mut calib = CalibrationOptions::for_spec(load_method(&a.method)?);
    calib.ujoint_defects = !a.no_ujoint_defects;
    calib.weights = a.weights.noise(&a.sigma, calib.method.device)?;
    let mut o = PlanOptions::new(calib, a.count);
    o.candidates = a.candidates;
    o.seed = a.seed;
    for (flag, v) in [("--margin", a.margin), ("--angle-margin", a.angle_margin)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CliError(format!(
                "{flag}: expected a finite number >= 0, found {v}"
            )));
        }
    }
    if a.criterion != Criterion::D {
        o.criterion = a.criterion;
        o.at = a.eval.poses(&robot, &super::FileArgs::default().read())?;
        o.frame = a.eval.frame;
        o.tool = a.eval.tool();
    }
    o.stroke_margin = a.margin / 100.0;
    o.angle_margin = a.angle_margin.to_radians();
    let mut progress = super::progress::Progress::new("plan");
    let p = plan(&robot, &o, &mut |msg| progress.step(msg))?;
    drop(progress);
    let rl = median(p.random.iter().map(|q| q.log_det).collect());
    if !super::progress::quiet() {
        print_summary(&a, &o, &p);
    }
    if let Some(t) = &p.test_poses {
        if !t.unreachable.is_empty() {
            let list: Vec<String> = t.unreachable.iter().map(|k| (k + 1).to_string()).collect();
            super::warn(&format!(
                "evaluation poses {} are out of reach and left out of --criterion {}",
                list.join(", "),
                criterion_name(a.criterion)
            ));
        }
    }
    let text = format!(
        "# hexcal plan --method {} --count {} --candidates {} --seed {} --criterion {}: log det {:.6} (random median {:.6}){}\n{}",
        a.method,
        a.count,
        a.candidates,
        a.seed,
        criterion_name(a.criterion),
        p.quality.log_det,
        rl,
        p.test_poses.as_ref().map_or(String::new(), |t| format!(
            "; criterion {:.6e} mm^2 (DETMAX start {:.6e})",
            t.value, t.start
        )),
        table::poses_text(&p.poses, &a.write.format())
    );
    emit(&a.out, &inputs, &text)
}

/// The criterion as written on the command line.
fn criterion_name(c: Criterion) -> String {
    use clap::ValueEnum;
    c.to_possible_value()
        .map_or_else(String::new, |v| v.get_name().to_string())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The plan's summary on stderr: planned against random designs.
fn print_summary(a: &PlanArgs, o: &PlanOptions, p: &hexcal::design::plan::Plan) {
    let of = |f: fn(&hexcal::design::plan::DesignQuality) -> f64| {
        median(p.random.iter().map(f).collect())
    };
    let name = &o.calib.method.name;
    eprintln!("hexcal plan: {} poses for {name} ({} unknowns) chosen from {} candidates by DETMAX ({} exchanges{}){}", a.count, p.unknowns, p.candidates, p.exchanges, if p.converged { ", converged" } else { ", exchange limit reached" }, if p.test_poses.is_some() { format!(", then by the {} criterion", criterion_name(a.criterion)) } else { String::new() });
    eprintln!(
        "{:<34} {:>14} {:>20}",
        "",
        "planned",
        format!("random (median of {})", p.random.len())
    );
    eprintln!(
        "{:<34} {:>14.3} {:>20.3}",
        "log det(J^T J), column-scaled",
        p.quality.log_det,
        of(|q| q.log_det)
    );
    eprintln!(
        "{:<34} {:>14.3e} {:>20.3e}",
        "condition number",
        p.quality.condition_number,
        of(|q| q.condition_number)
    );
    eprintln!(
        "{:<34} {:>14.4} {:>20.4}",
        "median std of the lengths (mm)",
        p.quality.median_std_mm,
        of(|q| q.median_std_mm)
    );
    if p.quality.median_std_deg.is_finite() {
        eprintln!(
            "{:<34} {:>14.5} {:>20.5}",
            "median std of the angles (deg)",
            p.quality.median_std_deg,
            of(|q| q.median_std_deg)
        );
    }
    eprintln!(
        "median standard deviation (column-scaled, all unknowns) divided by {:.2} relative to random poses",
        of(|q| q.median_std) / p.quality.median_std
    );
    if let Some(t) = &p.test_poses {
        let what = if t.criterion == Criterion::G {
            "maximum"
        } else {
            "mean"
        };
        eprintln!(
            "--criterion {}: the {what} over {} evaluation poses of position^2 + (rho orientation)^2 (rho = {:.1} mm) is {:.4e} mm^2 (sqrt {:.4} mm), from {:.4e} at the DETMAX design ({} exchanges{})",
            criterion_name(t.criterion),
            t.evaluation_poses,
            t.rho_mm,
            t.value,
            t.value.sqrt(),
            t.start,
            t.exchanges,
            if t.converged { ", converged" } else { ", exchange limit reached" }
        );
    }
    eprintln!(
        "{} of {} chosen poses lie within 2 % of a workspace or joint limit; every one keeps {} % of the stroke and {} deg from the joint limits (--margin, --angle-margin)",
        p.on_boundary,
        p.poses.len(),
        a.margin,
        a.angle_margin
    );
}
