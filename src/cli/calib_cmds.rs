//! Commands of calibration: `calibrate`, `observe`.

use super::{check_outputs, emit, load_robot, warn, CliError};
use clap::{Args, ValueEnum};
use hexcal::calib::analysis::Observability;
use hexcal::calib::calibrate::PoseStatus;
use hexcal::calib::{calibrate, observe, Calibration, CalibrationOptions, Method};
use hexcal::io::robot_file::robot_to_toml;
use hexcal::report;
use hexcal::sim::NoiseModel;
use std::path::PathBuf;

/// Method names on the command line.
#[derive(Clone, Copy, ValueEnum)]
pub enum MethodArg {
    /// M-I: external pose + leg lengths.
    M1,
    /// M-II: leg lengths + U-joint encoders (Procrustes form).
    M2,
    /// M-II in the paper's pairwise-distance form.
    #[value(name = "m2-distance")]
    M2Distance,
    /// M-III: external pose + leg lengths + U-joint encoders.
    M3,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Method {
        match m {
            MethodArg::M1 => Method::M1,
            MethodArg::M2 => Method::M2,
            MethodArg::M2Distance => Method::M2Distance,
            MethodArg::M3 => Method::M3,
        }
    }
}

/// Residual weighting choice.
#[derive(Clone, Copy, ValueEnum)]
pub enum WeightsArg {
    /// The paper's sensor accuracies (leg 4 um, encoder 0.001 deg, device 5 um per point).
    Paper,
    /// Unweighted residuals in mm.
    None,
}

/// Options shared by `calibrate` and `observe`.
#[derive(Args)]
pub struct ProblemArgs {
    /// Robot file: nominal (or current) parameters, the start of the fit.
    #[arg(long)]
    robot: PathBuf,
    /// Measurement file.
    #[arg(long)]
    data: PathBuf,
    /// Unit of the position columns of the input files (default: the
    /// file's `# units:` comment, else mm).
    #[arg(long, value_enum)]
    units: Option<super::UnitsArg>,
    /// Calibration method.
    #[arg(long, value_enum)]
    method: MethodArg,
    /// Hold these parameters at their file values (names or globs: "a*.z", "theta*").
    #[arg(long, num_args = 1.., value_name = "NAME")]
    fix: Vec<String>,
    /// Identify these parameters too (names or globs: "gain*", "theta*.1").
    #[arg(long, num_args = 1.., value_name = "NAME")]
    free: Vec<String>,
    /// Do not identify the U-joint defects beta_i, d_i (M-II, M-III).
    #[arg(long)]
    no_ujoint_defects: bool,
    /// Weighting of the residuals.
    #[arg(long, value_enum, default_value = "paper")]
    weights: WeightsArg,
    /// Standard deviations of the weights.
    #[command(flatten)]
    sigma: super::SigmaArgs,
    /// Robust loss on each configuration's normalised residual.
    #[arg(long, value_enum)]
    loss: Option<LossArg>,
    /// Scale of the robust loss, in normalised-residual units (sigma with
    /// noise weights; median configuration without).
    #[arg(long, default_value_t = 3.0)]
    loss_scale: f64,
    /// Reject, one at a time, the configuration whose normalised residual is
    /// largest while it exceeds K (sigma), refitting each time.
    #[arg(long, value_name = "K")]
    reject: Option<f64>,
    /// Prior file with [prior] and [bounds] tables (added to the robot file's).
    #[arg(long, value_name = "FILE")]
    prior: Option<PathBuf>,
}

/// Robust losses on the command line.
#[derive(Clone, Copy, ValueEnum)]
pub enum LossArg {
    /// Huber: quadratic up to the scale, linear beyond.
    Huber,
    /// Cauchy: strongly down-weights large residuals.
    Cauchy,
}

impl ProblemArgs {
    fn options(&self, robot: &hexcal::robot::Robot) -> Result<CalibrationOptions, CliError> {
        let mut o = CalibrationOptions::new(self.method.into());
        o.priors = robot.priors.clone();
        o.bounds = robot.bounds.clone();
        if let Some(pf) = &self.prior {
            let (p, b) = hexcal::io::robot_file::read_priors(pf)?;
            o.priors.extend(p);
            o.bounds.extend(b);
        }
        if !(self.loss_scale.is_finite() && self.loss_scale > 0.0) {
            return Err(CliError(format!(
                "--loss-scale: expected a positive number, found {}",
                self.loss_scale
            )));
        }
        o.loss = match self.loss {
            None => hexcal::calib::robust::Loss::None,
            Some(LossArg::Huber) => hexcal::calib::robust::Loss::Huber(self.loss_scale),
            Some(LossArg::Cauchy) => hexcal::calib::robust::Loss::Cauchy(self.loss_scale),
        };
        if let Some(k) = self.reject {
            if !(k.is_finite() && k > 0.0) {
                return Err(CliError(format!(
                    "--reject: expected a positive number of sigma, found {k}"
                )));
            }
        }
        o.reject = self.reject;
        o.fix = self.fix.clone();
        o.free = self.free.clone();
        o.ujoint_defects = !self.no_ujoint_defects;
        o.weights = match self.weights {
            WeightsArg::None => None,
            WeightsArg::Paper => {
                let mut n = NoiseModel::paper();
                self.sigma.apply(&mut n, false)?;
                Some(n)
            }
        };
        Ok(o)
    }
}

/// `hexcal calibrate`
#[derive(Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    /// Output robot file with the calibrated parameters.
    #[arg(long)]
    out: PathBuf,
    /// JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Self-contained HTML report with plots.
    #[arg(long)]
    html: Option<PathBuf>,
    /// Extra solves from randomly perturbed starts, to check they agree.
    #[arg(long, default_value_t = 0)]
    restarts: usize,
    /// Seed of the restarts.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Iteration limit of Levenberg-Marquardt.
    #[arg(long, default_value_t = 200)]
    max_iterations: usize,
}

fn print_observability(obs: &Observability, labels: &[String]) {
    println!(
        "rank: {} of {} unknowns ({} residuals); condition number {:.3e}, Borm-Menq O1 {:.3e}, noise amplification O4 {:.3e}",
        obs.rank, obs.parameters, obs.residuals, obs.condition_number, obs.borm_menq_o1, obs.noise_amplification_o4
    );
    let lo = obs.rank.saturating_sub(3);
    let hi = (obs.rank + 3).min(obs.singular_values.len());
    let sv: Vec<String> = (lo..hi)
        .map(|k| {
            format!(
                "{}{:.2e}",
                if k == obs.rank { "| " } else { "" },
                obs.singular_values[k]
            )
        })
        .collect();
    println!(
        "scaled singular values {}..{} (relative, cut at |): {}",
        lo + 1,
        hi,
        sv.join(" ")
    );
    if !obs.dependent.is_empty() {
        println!("not identifiable from this data (held at their file values):");
        for d in &obs.dependent {
            let tied: Vec<String> = d
                .tied_to
                .iter()
                .map(|(c, w)| format!("{} ({:+.3})", labels[*c], w))
                .collect();
            println!(
                "  {:<12} tied to {}",
                labels[d.coordinate],
                if tied.is_empty() {
                    "nothing (no effect on the residuals)".into()
                } else {
                    tied.join(", ")
                }
            );
        }
    }
}

fn print_calibration(cal: &Calibration, data_path: &str) {
    println!(
        "hexcal calibrate: {} ({}) on {}: {} poses, {} residuals",
        cal.method.paper_name(),
        cal.method.name(),
        data_path,
        cal.residuals.len(),
        cal.residual_count
    );
    match &cal.weights {
        Some(n) => println!(
            "weights: sensor noise model (leg {} mm, encoder {} deg, device {} mm per point)",
            n.leg,
            n.encoder.to_degrees(),
            n.device_point
        ),
        None => println!("weights: none (residuals in mm)"),
    }
    let h = &cal.lm.cost_history;
    println!(
        "solver: {:?} after {} iterations; cost {:.6e} -> {:.6e}; RMS residual {:.6} mm; s^2 = {:.4}",
        cal.lm.termination,
        cal.lm.iterations,
        h.first().copied().unwrap_or(f64::NAN),
        cal.lm.cost,
        cal.rms_mm,
        cal.s2
    );
    print_observability(&cal.observability, &cal.coordinates);
    println!();
    println!(
        "{:<10} {:>14} {:>14} {:>12} {:>11}  flag",
        "parameter", "nominal", "calibrated", "change", "std"
    );
    for p in cal.parameters.iter().filter(|p| p.identified()) {
        println!(
            "{:<10} {:>14.6} {:>14.6} {:>12.6} {:>11.3e}  {}",
            p.name,
            p.nominal,
            p.value,
            p.value - p.nominal,
            p.std,
            if p.flagged { "std > |change|" } else { "" }
        );
    }
    let flagged: Vec<&str> = cal
        .parameters
        .iter()
        .filter(|p| p.flagged)
        .map(|p| p.name.as_str())
        .collect();
    if !flagged.is_empty() {
        println!(
            "{} parameters have a standard deviation larger than their change from nominal (not identifiable from this data): {}",
            flagged.len(),
            flagged.join(" ")
        );
    }
    if let Some((a, b, r)) = cal.correlations.first() {
        println!("most correlated pair: {a} / {b}: r = {r:+.4}");
    }
    let rejected: Vec<String> = cal
        .poses
        .iter()
        .filter(|p| p.status == PoseStatus::Rejected)
        .map(|p| {
            format!(
                "{} (line {}, {:.1})",
                p.index, p.line, p.normalised_residual
            )
        })
        .collect();
    let down: Vec<String> = cal
        .poses
        .iter()
        .filter(|p| p.status == PoseStatus::Downweighted)
        .map(|p| format!("{} (weight {:.3})", p.index, p.weight))
        .collect();
    if !rejected.is_empty() {
        println!(
            "rejected configurations (normalised residual): {}",
            rejected.join(", ")
        );
    }
    if !down.is_empty() {
        println!("down-weighted configurations: {}", down.join(", "));
    }
    if let Some(worst) = cal
        .poses
        .iter()
        .filter(|p| p.status != PoseStatus::Rejected)
        .max_by(|a, b| a.normalised_residual.total_cmp(&b.normalised_residual))
    {
        println!(
            "largest normalised residual in use: configuration {} (line {}): {:.2}",
            worst.index, worst.line, worst.normalised_residual
        );
    }
    let decided: Vec<&str> = cal
        .priors
        .iter()
        .filter(|p| p.decided_by_prior)
        .map(|p| p.name.as_str())
        .collect();
    if !cal.priors.is_empty() {
        let pulled = cal
            .priors
            .iter()
            .max_by(|a, b| a.pull_sigmas.abs().total_cmp(&b.pull_sigmas.abs()))
            .expect("non-empty");
        println!(
            "priors on {} parameters; largest pull {} = {:+.2} prior sigma; decided by the prior (data do not identify them): {}",
            cal.priors.len(),
            pulled.name,
            pulled.pull_sigmas,
            if decided.is_empty() { "none".to_string() } else { decided.join(" ") }
        );
    }
    if !cal.restarts.is_empty() {
        let agree = cal.restarts.iter().filter(|r| r.agrees).count();
        println!(
            "restarts: {agree} of {} reach the same minimum",
            cal.restarts.len()
        );
    }
}

pub fn calibrate_cmd(a: CalibrateArgs) -> Result<(), CliError> {
    let p = &a.problem;
    let inputs = [("--robot", p.robot.as_path()), ("--data", p.data.as_path())];
    let out = Some(a.out.clone());
    check_outputs(&[&out, &a.report, &a.html], &inputs)?;
    if a.report.as_ref() == Some(&a.out)
        || a.html.as_ref() == Some(&a.out)
        || (a.html.is_some() && a.html == a.report)
    {
        return Err(CliError(
            "--out, --report and --html must name different files".into(),
        ));
    }
    let robot = load_robot(&p.robot)?;
    let data = super::load_data(&robot, &p.data, p.units)?;
    let mut o = p.options(&robot)?;
    o.restarts = a.restarts;
    o.seed = a.seed;
    o.lm.max_iterations = a.max_iterations;
    eprintln!(
        "hexcal: calibrating with {} on {} poses ...",
        o.method.paper_name(),
        data.len()
    );
    let t0 = std::time::Instant::now();
    let cal = calibrate(&robot, &data, &o)?;
    eprintln!("hexcal: done in {:.3} s", t0.elapsed().as_secs_f64());
    print_calibration(&cal, &p.data.display().to_string());
    let text = format!(
        "# hexcal calibrate --method {} --data {} (termination {:?}, rank {})\n{}",
        o.method.name(),
        p.data.display(),
        cal.lm.termination,
        cal.observability.rank,
        robot_to_toml(&cal.robot)
    );
    emit(&out, &inputs, &text)?;
    if let Some(rp) = &a.report {
        let j = report::calibration_json(
            &cal,
            a.seed,
            &p.robot.display().to_string(),
            &p.data.display().to_string(),
        );
        emit(
            &Some(rp.clone()),
            &inputs,
            &(serde_json::to_string_pretty(&j).expect("json") + "\n"),
        )?;
    }
    if let Some(hp) = &a.html {
        use hexcal::report::html;
        let mut page = html::Page::new(&format!(
            "hexcal calibration: {} on {}",
            cal.method.paper_name(),
            p.data.display()
        ));
        html::robot_section(&mut page, &robot, "Start robot");
        html::calibration_section(&mut page, cal.method.paper_name(), &cal);
        html::cost_plot(&mut page, &[(cal.method.paper_name().to_string(), &cal)]);
        html::top_view(&mut page, &robot, &cal.robot, cal.method.paper_name());
        emit(&Some(hp.clone()), &inputs, &page.finish())?;
    }
    if !cal.lm.termination.converged() {
        warn(&format!("the solver did not converge ({:?}); the written parameters are the last accepted iterate", cal.lm.termination));
    }
    Ok(())
}

/// `hexcal observe`
#[derive(Args)]
pub struct ObserveArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    /// JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
}

pub fn observe_cmd(a: ObserveArgs) -> Result<(), CliError> {
    let p = &a.problem;
    let inputs = [("--robot", p.robot.as_path()), ("--data", p.data.as_path())];
    check_outputs(&[&a.report], &inputs)?;
    let robot = load_robot(&p.robot)?;
    let data = super::load_data(&robot, &p.data, p.units)?;
    let o = p.options(&robot)?;
    let (obs, labels) = observe(&robot, &data, &o)?;
    println!(
        "hexcal observe: {} on {} ({} poses), at the robot file's parameters",
        o.method.paper_name(),
        p.data.display(),
        data.len()
    );
    print_observability(&obs, &labels);
    if let Some(rp) = &a.report {
        let mut j = report::observability_json(&obs, &labels);
        j["format"] = "hexcal-report/1".into();
        j["command"] = "observe".into();
        j["method"] = o.method.name().into();
        j["unknowns"] = labels.into();
        emit(
            &Some(rp.clone()),
            &inputs,
            &(serde_json::to_string_pretty(&j).expect("json") + "\n"),
        )?;
    }
    Ok(())
}
