//! Commands of calibration: `calibrate`, `observe`.

use super::{check_outputs, emit, load_method, load_robot, CliError, Outcome};
use clap::{Args, ValueEnum};
use hexcal::calib::request::{LossKind, Weights};
use hexcal::calib::summary::{ObservabilityReport, Provenance};
use hexcal::calib::{
    calibrate, calibrate_observed, observe, CalibrationOptions, CalibrationRequest, RequestError,
    Route,
};
use hexcal::io::robot_file::robot_to_toml;
use hexcal::report::{self, html, terminal};
use hexcal::sensors::NoiseModel;
use std::path::PathBuf;

/// Residual weighting choice.
#[derive(Clone, Copy, ValueEnum)]
pub enum WeightsArg {
    /// The paper's sensor accuracies (leg 4 um, encoder 0.001 deg, device 5 um per point).
    Paper,
    /// Unweighted residuals in mm.
    None,
}

impl WeightsArg {
    /// The noise model of the weights for a set-up with `device`, with the
    /// `--sigma-*` overrides (a `points` device defaults to a laser
    /// tracker's accuracies).
    pub fn noise(
        self,
        sigma: &super::SigmaArgs,
        device: hexcal::method::DeviceKind,
    ) -> Result<Option<NoiseModel>, CliError> {
        match self {
            WeightsArg::None => Ok(None),
            WeightsArg::Paper => {
                let mut n = NoiseModel::for_device(device);
                sigma.apply(&mut n, false)?;
                Ok(Some(n))
            }
        }
    }
}

/// Route choice on the command line.
#[derive(Clone, Copy, ValueEnum)]
pub enum RouteArg {
    /// The paper's closed forms for its tables, the general formulation otherwise.
    Auto,
    /// The general formulation for every table.
    General,
}

impl From<RouteArg> for Route {
    fn from(r: RouteArg) -> Route {
        match r {
            RouteArg::Auto => Route::Auto,
            RouteArg::General => Route::General,
        }
    }
}

/// Robust losses on the command line.
#[derive(Clone, Copy, ValueEnum)]
pub enum LossArg {
    /// Huber: quadratic up to the scale, linear beyond.
    Huber,
    /// Cauchy: strongly down-weights large residuals.
    Cauchy,
}

/// Options shared by `calibrate` and `observe`.
#[derive(Args)]
pub struct ProblemArgs {
    /// Robot file: nominal (or current) parameters, the start of the fit.
    #[arg(long)]
    pub robot: PathBuf,
    #[command(flatten)]
    pub files: super::FileArgs,
    /// Calibration method: m1, m2, m2-distance, m3, or a method file.
    #[arg(long, value_name = "m1|m2|m2-distance|m3|FILE")]
    pub method: String,
    /// Equations: the paper's closed forms where they apply, or the general formulation.
    #[arg(long, value_enum, default_value = "auto")]
    pub route: RouteArg,
    /// Hold these parameters at their file values (names or globs: "a*.z", "theta*").
    #[arg(long, num_args = 1.., value_name = "NAME")]
    pub fix: Vec<String>,
    /// Identify these parameters too (names or globs: "gain*", "theta*.1").
    #[arg(long, num_args = 1.., value_name = "NAME")]
    pub free: Vec<String>,
    /// Do not identify the U-joint defects beta_i, d_i.
    #[arg(long)]
    pub no_ujoint_defects: bool,
    /// Weighting of the residuals.
    #[arg(long, value_enum, default_value = "paper")]
    pub weights: WeightsArg,
    /// Standard deviations of the weights.
    #[command(flatten)]
    pub sigma: super::SigmaArgs,
    /// Robust loss on each configuration's normalised residual.
    #[arg(long, value_enum, conflicts_with = "reject")]
    pub loss: Option<LossArg>,
    /// Scale of the robust loss, in robust scales of the normalised
    /// residuals (their median, about 1 sigma on clean weighted data).
    #[arg(long, default_value_t = 3.0)]
    pub loss_scale: f64,
    /// Reject, one at a time, the configuration whose normalised residual is
    /// largest while it exceeds K robust scales, refitting each time.
    #[arg(long, value_name = "K")]
    pub reject: Option<f64>,
    /// Largest fraction of the configurations --reject may remove; beyond
    /// it the result is untrusted (gate too_many_outliers).
    #[arg(long, default_value_t = 0.2, value_name = "FRACTION")]
    pub max_reject: f64,
    /// Prior file with [prior] and [bounds] tables (added to the robot file's).
    #[arg(long, value_name = "FILE")]
    pub prior: Option<PathBuf>,
    /// Largest s^2 (weighted residuals over the noise model) accepted
    /// before the result is flagged (exit status 3).
    #[arg(long, default_value_t = 25.0)]
    pub max_s2: f64,
    /// Largest change of a parameter, in design tolerances, before it is
    /// noted as a large correction (a note, not a failed gate).
    #[arg(long, default_value_t = 10.0)]
    pub max_change: f64,
}

impl ProblemArgs {
    /// The request these arguments make (restarts and the solver's limit
    /// are `calibrate`'s own).
    fn request(&self) -> Result<CalibrationRequest, CliError> {
        let mut r = CalibrationRequest::new(load_method(&self.method)?);
        r.route = self.route.into();
        r.fix = self.fix.clone();
        r.free = self.free.clone();
        r.ujoint_defects = !self.no_ujoint_defects;
        r.weights = match self.weights {
            WeightsArg::Paper => Weights::Paper,
            WeightsArg::None => Weights::None,
        };
        r.sigmas = self.sigma.overrides();
        r.reject = self.reject;
        r.loss = self.loss.map(|l| match l {
            LossArg::Huber => LossKind::Huber,
            LossArg::Cauchy => LossKind::Cauchy,
        });
        r.loss_scale = self.loss_scale;
        r.max_reject = self.max_reject;
        r.prior = self.prior.clone();
        r.max_s2 = self.max_s2;
        r.max_change = self.max_change;
        Ok(r)
    }

    /// The calibration options for `robot`.
    pub fn options(&self, robot: &hexcal::robot::Robot) -> Result<CalibrationOptions, CliError> {
        self.request()?.options(robot).map_err(request_error)
    }
}

/// A request error with the command line's flag.
fn request_error(e: RequestError) -> CliError {
    use hexcal::calib::RequestOption as O;
    let flag = |o: O| match o {
        O::LossScale => "--loss-scale",
        O::Reject => "--reject",
        O::MaxReject => "--max-reject",
        O::MaxS2 => "--max-s2",
        O::MaxChange => "--max-change",
        O::Fix => "--fix",
        O::Free => "--free",
    };
    CliError(match &e {
        RequestError::NotPositive { option, .. }
        | RequestError::NotFraction { option, .. }
        | RequestError::Pattern { option, .. } => format!("{}: {e}", flag(*option)),
        RequestError::Sigma(s) => format!("{}: {e}", super::sigma_flag(s.which)),
        RequestError::RejectAndLoss => "--reject and --loss exclude each other".into(),
        RequestError::Prior(_) => e.to_string(),
    })
}

/// Configurations above which `calibrate` shows its progress.
const LARGE: usize = 10_000;

/// `hexcal calibrate`
#[derive(Args)]
pub struct CalibrateArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    /// Measurement file.
    #[arg(long)]
    data: PathBuf,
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

pub fn calibrate_cmd(a: CalibrateArgs) -> Result<Outcome, CliError> {
    let p = &a.problem;
    let inputs = [("--robot", p.robot.as_path()), ("--data", a.data.as_path())];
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
    let data = super::load_data(&robot, &a.data, &p.files.read())?;
    let mut request = p.request()?;
    request.restarts = a.restarts;
    request.seed = a.seed;
    request.max_iterations = Some(a.max_iterations);
    let o = request.options(&robot).map_err(request_error)?;
    super::progress::info(&format!(
        "calibrating with {} on {} poses ...",
        o.method.name,
        data.len()
    ));
    let t0 = std::time::Instant::now();
    let cal = if data.len() > LARGE {
        let progress = super::progress::Progress::new("calibrate");
        calibrate_observed(
            &robot,
            &data,
            &o,
            &mut super::progress::LmProgress(&progress),
        )?
    } else {
        calibrate(&robot, &data, &o).map_err(|e| explain_start(e, &robot, &data, &o))?
    };
    super::progress::info(&format!("done in {:.3} s", t0.elapsed().as_secs_f64()));
    let summary = cal.summary(&Provenance {
        seed: a.seed,
        robot: p.robot.display().to_string(),
        data: a.data.display().to_string(),
    });
    let accuracy = hexcal::design::accuracy::calibration_accuracy(&robot, &cal)?;
    let text = format!(
        "# hexcal calibrate --method {} --data {} (termination {:?}, rank {})\n{}",
        p.method,
        a.data.display(),
        cal.lm.termination,
        cal.observability.rank,
        robot_to_toml(&cal.robot)
    );
    // Every output to its temporary first, then renamed: the report and
    // the page before the robot file, so that a robot file never exists
    // without its report.
    use hexcal::io::atomic;
    let mut staged = Vec::new();
    if let Some(rp) = &a.report {
        atomic::check_not_input(rp, &inputs)?;
        staged.push(atomic::stage_streamed(rp, |w| {
            report::write_json(
                w,
                &report::CalibrationReport {
                    summary: &summary,
                    predicted_accuracy: Some(&accuracy),
                },
            )
        })?);
    }
    if let Some(hp) = &a.html {
        let page = html::calibration_page(
            &robot,
            &cal.robot,
            &cal.method.name,
            &a.data.display().to_string(),
            &summary,
            Some(&accuracy),
        );
        atomic::check_not_input(hp, &inputs)?;
        staged.push(atomic::stage(hp, page.as_bytes())?);
    }
    atomic::check_not_input(&a.out, &inputs)?;
    staged.push(atomic::stage(&a.out, text.as_bytes())?);
    for s in staged {
        s.commit()?;
    }
    super::print(&terminal::calibration(&summary))?;
    super::print(&terminal::accuracy(&accuracy))?;
    super::warn_gates(&cal.warnings);
    if cal.verdict() == hexcal::calib::Verdict::RankDeficient {
        fewest_configurations(&robot, &o, data.len(), cal.observability.rank);
    }
    Ok(Outcome::from(cal.verdict()))
}

/// A model that cannot be evaluated at the file's parameters: the error,
/// then the checks made on the data and what each suggests.
fn explain_start(
    e: hexcal::calib::CalibError,
    robot: &hexcal::robot::Robot,
    data: &hexcal::io::table::Dataset,
    o: &CalibrationOptions,
) -> CliError {
    if !matches!(e, hexcal::calib::CalibError::StartNotComputable(_)) {
        return CliError::from(e);
    }
    let checks = hexcal::calib::diagnose::start_checks(robot, data, &o.method);
    let lines: Vec<String> = checks
        .iter()
        .map(|c| {
            format!(
                "  [{}] {}",
                if c.passed { "ok" } else { "FAILED" },
                c.finding
            )
        })
        .collect();
    CliError(format!(
        "{e}\nchecks made on {}:\n{}",
        data.path,
        lines.join("\n")
    ))
}

/// After a rank-deficient calibration: how many configurations the
/// set-up needs, found as `observe` finds it (60 drawn configurations),
/// when the data has fewer.
fn fewest_configurations(
    robot: &hexcal::robot::Robot,
    o: &CalibrationOptions,
    configs: usize,
    rank: usize,
) {
    use hexcal::design::observe::{observe_table, DrawOptions};
    let draw = DrawOptions {
        count: 60,
        per_experiment: 8,
        seed: 1,
    };
    let Ok(t) = observe_table(robot, o, &draw) else {
        return;
    };
    let full = t.observability.rank;
    if full > rank && t.minimal > configs {
        super::warn(&format!(
            "this set-up identifies {full} unknowns from {} configurations at the fewest (as hexcal observe finds on 60 drawn ones); the data has {configs}: measure at least {} (add a margin for noise; hexcal plan --count N chooses them)",
            t.minimal, t.minimal
        ));
    }
}

/// `hexcal observe`
#[derive(Args)]
pub struct ObserveArgs {
    #[command(flatten)]
    problem: ProblemArgs,
    /// Measurement file; without it, reachable configurations are drawn.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Configurations to draw without --data.
    #[arg(long, default_value_t = 60)]
    count: usize,
    /// Configurations per experiment, drawn on their locks (constrained joints).
    #[arg(long, default_value_t = 8)]
    per_experiment: usize,
    /// Seed of the drawn configurations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// JSON report.
    #[arg(long)]
    report: Option<PathBuf>,
}

fn observe_report(
    o: &CalibrationOptions,
    labels: &[String],
    rep: &ObservabilityReport,
    rp: &std::path::Path,
    inputs: &[(&str, &std::path::Path)],
) -> Result<(), CliError> {
    let j = report::ObserveReport::new(&o.method, labels, rep.clone());
    emit(&Some(rp.to_path_buf()), inputs, &report::json_text(&j))
}

/// Exit 4 when some unknowns are not identifiable.
fn observed(rep: &ObservabilityReport) -> Outcome {
    if rep.rank < rep.parameters {
        Outcome::RankDeficient
    } else {
        Outcome::Trusted
    }
}

pub fn observe_cmd(a: ObserveArgs) -> Result<Outcome, CliError> {
    let p = &a.problem;
    let mut inputs = vec![("--robot", p.robot.as_path())];
    if let Some(d) = &a.data {
        inputs.push(("--data", d.as_path()));
    }
    check_outputs(&[&a.report], &inputs)?;
    let robot = load_robot(&p.robot)?;
    let o = p.options(&robot)?;
    let Some(data_path) = &a.data else {
        return observe_drawn(&a, &robot, &o, &inputs);
    };
    let data = super::load_data(&robot, data_path, &p.files.read())?;
    let (obs, labels) = observe(&robot, &data, &o)?;
    let rep = ObservabilityReport::new(&obs, &labels);
    if let Some(rp) = &a.report {
        observe_report(&o, &labels, &rep, rp, &inputs)?;
    }
    super::print(&format!(
        "hexcal observe: {} on {} ({} poses), at the robot file's parameters\n{}",
        o.method.name,
        data_path.display(),
        data.len(),
        terminal::observability(&rep)
    ))?;
    Ok(observed(&rep))
}

/// `observe` without data: drawn configurations and the fewest that reach
/// the rank.
fn observe_drawn(
    a: &ObserveArgs,
    robot: &hexcal::robot::Robot,
    o: &CalibrationOptions,
    inputs: &[(&str, &std::path::Path)],
) -> Result<Outcome, CliError> {
    use hexcal::design::observe::{observe_table, DrawOptions};
    let draw = DrawOptions {
        count: a.count,
        per_experiment: a.per_experiment,
        seed: a.seed,
    };
    let t = observe_table(robot, o, &draw)?;
    let rep = ObservabilityReport::new(&t.observability, &t.labels);
    if let Some(rp) = &a.report {
        observe_report(o, &t.labels, &rep, rp, inputs)?;
    }
    let locks = if o.method.has_constraints() {
        format!(
            ", in experiments of {} on their locks",
            a.per_experiment.max(2)
        )
    } else {
        String::new()
    };
    super::print(&format!(
        "hexcal observe: {} on {} drawn reachable configurations{locks} (seed {}), exact readings at the robot file's parameters\n{}smallest number of configurations reaching rank {}: {} (the first of the drawn ones; add a margin for noise)\n",
        o.method.name,
        t.configurations,
        a.seed,
        terminal::observability(&rep),
        t.observability.rank,
        t.minimal
    ))?;
    Ok(observed(&rep))
}
