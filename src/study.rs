//! The paper's whole experiment in simulation (what `hexcal demo` runs):
//! perturb the built-in robot with the paper's error amplitudes, plan 16
//! poses per method by DETMAX, simulate them and 4 validation poses with the
//! paper's sensor noise, calibrate with M-I, M-II and M-III (and again
//! without U-joint defects when their uncertainties flag them), and compute
//! the analogues of the paper's Tables II (ranks), III (cross-evaluation)
//! and IV (accuracy improvement). Rendered by [`crate::report::study`].

use crate::calib::gauge::gauge_transforms;
use crate::calib::{calibrate, observe, CalibError, Calibration, CalibrationOptions, Method};
use crate::crosseval::{cross_evaluate, CrossRow};
use crate::design::{plan, PlanError, PlanOptions};
use crate::io::{table, FileError};
use crate::kinematics::fk::FkError;
use crate::kinematics::{Kinematics, KinematicsError};
use crate::method::MethodSpec;
use crate::params::{ParamKind, ParamSet};
use crate::robot::{example_robot, Pose, Robot};
use crate::sensors::NoiseModel;
use crate::sim::{self, NotEnoughPoses, Sample};
use crate::validate::{errors_at, improvement, Comparison, ErrorsAt, ModelErrors};

/// The paper's Table IV (position, orientation %) per pose row and method
/// column (M-I, M-II, M-III); the last row is the mean of the 16
/// calibration poses.
pub const PAPER_TABLE_IV: [[(f64, f64); 3]; 5] = [
    [(90.63, 71.95), (96.92, 90.71), (98.77, 91.10)],
    [(87.95, 66.66), (96.77, 90.67), (98.98, 90.48)],
    [(87.00, 71.04), (96.02, 79.73), (97.70, 80.34)],
    [(92.11, 85.04), (98.58, 96.99), (98.35, 97.09)],
    [(92.50, 80.96), (96.61, 81.46), (97.34, 81.79)],
];

/// The paper's Table III: rows criteria M-I, M-II, M-III; columns the
/// parameters of M-I, M-II, M-III.
pub const PAPER_TABLE_III: [[f64; 3]; 3] = [
    [100.00, 97.88, 98.17],
    [72.07, 100.00, 99.97],
    [54.79, 99.90, 100.00],
];

/// The paper's Table II ranks of M-I, M-II, M-III.
pub const PAPER_RANKS: [usize; 3] = [42, 66, 78];

/// The column of a method in the paper's tables.
pub fn paper_column(m: Method) -> usize {
    match m {
        Method::M1 => 0,
        Method::M2 | Method::M2Distance => 1,
        Method::M3 => 2,
    }
}

/// Why the study stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// A calibration could not run.
    #[error(transparent)]
    Calib(#[from] CalibError),
    /// Not enough reachable poses.
    #[error(transparent)]
    Poses(#[from] NotEnoughPoses),
    /// A pose is not reachable.
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// Forward kinematics failed.
    #[error(transparent)]
    Fk(#[from] FkError),
    /// A simulated measurement file did not read back.
    #[error(transparent)]
    File(#[from] FileError),
}

/// Settings of the study.
#[derive(Clone, Copy, Debug)]
pub struct StudyOptions {
    /// Seed of every random step.
    pub seed: u64,
    /// Candidate poses for planning each method's 16 poses.
    pub candidates: usize,
    /// Planning margin from each stroke end (fraction of the stroke).
    pub stroke_margin: f64,
    /// Planning margin from each joint-angle limit (rad).
    pub angle_margin: f64,
}

impl StudyOptions {
    /// Plan options for 16 poses of `calib`, with this study's candidates
    /// and margins.
    fn plan_options(&self, calib: CalibrationOptions, seed: u64) -> PlanOptions {
        let mut po = PlanOptions::new(calib, 16);
        po.candidates = self.candidates;
        po.seed = seed;
        po.stroke_margin = self.stroke_margin;
        po.angle_margin = self.angle_margin;
        po
    }
}

/// One method's measurement campaign.
pub struct Campaign {
    /// The method the poses were planned for.
    pub method: Method,
    /// The measured poses.
    pub poses: Vec<Pose>,
    /// What the cell reported.
    pub samples: Vec<Sample>,
    /// The measurement file's text.
    pub csv: String,
    /// The data as read back from that text.
    pub data: table::Dataset,
    /// `log det` of the planned design and its poses on a limit, if planned.
    pub planned: Option<(f64, usize)>,
}

/// One calibration of the study.
pub struct Run {
    /// Its name in the tables (`M-I`, `M-II no-defects`, ...).
    pub name: String,
    /// The method.
    pub method: Method,
    /// Index of its campaign.
    pub campaign: usize,
    /// The result.
    pub cal: Calibration,
    /// Accuracy improvement (position, orientation %) on each validation pose.
    pub validation: Vec<(f64, f64)>,
    /// Mean improvement over the campaign's calibration poses.
    pub calibration_mean: (f64, f64),
    /// FK errors on the validation poses, before and after.
    pub comparison: Comparison,
    /// The RMS over the validation poses of the position (mm) and
    /// orientation (deg) error its covariance predicts, with the
    /// validation legs' noise, base frame (`None`: singular).
    pub predicted: Option<(f64, f64)>,
}

/// A row of the Table II analogue.
pub struct RankRow {
    /// The method.
    pub method: Method,
    /// Unknowns (with `theta_i.1` freed for M-II, M-III).
    pub unknowns: usize,
    /// Numerical rank.
    pub rank: usize,
}

/// A laser-tracker calibration: a position-only device seeing reflectors
/// on the platform, legs measured.
pub struct TrackerRun {
    /// Number of reflectors.
    pub reflectors: usize,
    /// The nominal robot with its reflectors.
    pub nominal: Robot,
    /// Its method table.
    pub method: MethodSpec,
    /// Its campaign (16 planned poses).
    pub campaign: Campaign,
    /// The calibration.
    pub cal: Calibration,
    /// Accuracy improvement on each validation pose (position, orientation %).
    pub validation: Vec<(f64, f64)>,
    /// Mean improvement over the campaign's poses.
    pub calibration_mean: (f64, f64),
}

/// The design positions of the reflectors (platform frame, mm).
pub const REFLECTORS: [[f64; 3]; 3] = [
    [150.0, 20.0, 40.0],
    [-90.0, 120.0, 35.0],
    [-60.0, -140.0, 50.0],
];

/// The laser-tracker method: points device, legs measured.
pub fn tracker_method(reflectors: usize) -> MethodSpec {
    use crate::method::{DeviceKind, JointStatus};
    MethodSpec {
        name: format!(
            "laser tracker, {reflectors} reflector{}",
            if reflectors == 1 { "" } else { "s" }
        ),
        device: DeviceKind::Points,
        joints: [[JointStatus::Free, JointStatus::Free, JointStatus::Measured]; 6],
        builtin: None,
    }
}

/// Everything the study computed.
pub struct Study {
    /// Its settings.
    pub options: StudyOptions,
    /// The built-in robot.
    pub nominal: Robot,
    /// The perturbed (actual) robot.
    pub actual: Robot,
    /// The validation poses and their measurement file.
    pub validation: Campaign,
    /// The planned campaigns of M-I, M-II, M-III.
    pub campaigns: Vec<Campaign>,
    /// 16 random poses, for comparison.
    pub random: Campaign,
    /// Table II analogue.
    pub ranks: Vec<RankRow>,
    /// Every calibration.
    pub runs: Vec<Run>,
    /// M-I on the random poses.
    pub random_m1: Calibration,
    /// Mean validation improvement in position of M-I on random poses (%).
    pub random_improvement: f64,
    /// Table III analogue.
    pub cross: Vec<CrossRow>,
    /// FK errors of the nominal robot on the validation poses.
    pub before_validation: Vec<ModelErrors>,
    /// The laser-tracker study: one and three reflectors.
    pub trackers: Vec<TrackerRun>,
}

/// One laser-tracker calibration: reflectors at their design positions on
/// the nominal robot, perturbed by 5 mm on the actual one; 16 poses
/// planned for the tracker table, simulated with the paper's noise.
fn tracker_run(
    k: usize,
    nominal: &Robot,
    actual: &Robot,
    opts: &StudyOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<TrackerRun, StudyError> {
    let method = tracker_method(k);
    let mut nom = nominal.clone();
    nom.geometry.target.points = REFLECTORS[..k]
        .iter()
        .map(|p| nalgebra::Vector3::from(*p))
        .collect();
    nom.name = format!("{} with {}", nominal.name, method.name);
    let mut act = actual.clone();
    let mut rng = sim::rng(opts.seed.wrapping_add(40 + k as u64));
    act.geometry.target.points = nom
        .geometry
        .target
        .points
        .iter()
        .map(|p| {
            p + nalgebra::Vector3::from_fn(|_, _| {
                sim::POINT_AMPLITUDE * rand::Rng::random_range(&mut rng, -1.0..=1.0)
            })
        })
        .collect();
    let po = opts.plan_options(
        CalibrationOptions::for_spec(method.clone()),
        opts.seed.wrapping_add(30 + k as u64),
    );
    let planned = plan(&nom, &po, &mut |_| {})?;
    let kin = Kinematics::new(&act);
    let mut srng = sim::rng(opts.seed.wrapping_add(50 + k as u64));
    let noise = NoiseModel::for_device(method.device);
    let samples = planned
        .poses
        .iter()
        .map(|p| sim::simulate_pose(&kin, p, &noise, &mut srng))
        .collect::<Result<Vec<_>, _>>()?;
    let csv = table::write_csv(
        &table::method_columns(&method, k, &table::PoseFormat::default()),
        samples.iter().map(|s| {
            table::method_row(
                &method,
                &s.readings,
                &s.device,
                &s.points,
                None,
                &table::PoseFormat::default(),
            )
        }),
    );
    let name = format!("data-tracker-{k}.csv");
    let data = table::parse_dataset(csv.as_bytes(), &name, &Default::default())?;
    let cal = calibrate(&nom, &data, &CalibrationOptions::for_spec(method.clone()))?;
    progress(&format!(
        "planned, simulated and calibrated the {}",
        method.name
    ));
    let campaign = Campaign {
        method: Method::M1,
        poses: planned.poses,
        samples,
        csv,
        data,
        planned: Some((planned.quality.log_det, planned.on_boundary)),
    };
    Ok(TrackerRun {
        reflectors: k,
        nominal: nom,
        method,
        campaign,
        cal,
        validation: vec![],
        calibration_mean: (0.0, 0.0),
    })
}

/// The tracker runs' accuracy, like the paper methods'.
fn tracker_accuracy(
    run: &mut TrackerRun,
    validation: &Campaign,
    truth: &Truth,
    kin_nom: &Kinematics,
    before_val: &[ModelErrors],
) -> Result<(), StudyError> {
    let kin = Kinematics::new(&run.cal.robot);
    let after = truth_errors(&kin, &validation.samples, &truth.of(&validation.poses))?;
    run.validation = before_val
        .iter()
        .zip(&after)
        .map(|(b, a)| {
            (
                improvement(b.pose.position, a.pose.position),
                improvement(b.pose.orientation, a.pose.orientation),
            )
        })
        .collect();
    let cal_truth = truth.of(&run.campaign.poses);
    let (bp, bo) = mean(&truth_errors(kin_nom, &run.campaign.samples, &cal_truth)?);
    let (ap, ao) = mean(&truth_errors(&kin, &run.campaign.samples, &cal_truth)?);
    run.calibration_mean = (improvement(bp, ap), improvement(bo, ao));
    Ok(())
}

fn measurement_csv(samples: &[Sample]) -> String {
    table::write_csv(
        &table::measurement_header(&table::PoseFormat::default()),
        samples
            .iter()
            .map(|s| table::measurement_row(&s.readings, &s.device, &table::PoseFormat::default())),
    )
}

/// Simulate `poses` on `kin` with the paper's noise and read the file back.
fn simulated(
    kin: &Kinematics,
    method: Method,
    poses: Vec<Pose>,
    seed: u64,
    name: &str,
) -> Result<Campaign, StudyError> {
    let mut rng = sim::rng(seed);
    let noise = NoiseModel::paper();
    let samples = poses
        .iter()
        .map(|p| sim::simulate_pose(kin, p, &noise, &mut rng))
        .collect::<Result<Vec<_>, _>>()?;
    let csv = measurement_csv(&samples);
    let data = table::parse_dataset(csv.as_bytes(), name, &Default::default())?;
    Ok(Campaign {
        method,
        poses,
        samples,
        csv,
        data,
        planned: None,
    })
}

/// Errors of FK from the measured legs against the actual pose (in the
/// nominal gauge), and leg residuals at that pose, for one robot model.
fn truth_errors(
    kin: &Kinematics,
    samples: &[Sample],
    truth: &[Pose],
) -> Result<Vec<ModelErrors>, StudyError> {
    samples
        .iter()
        .zip(truth)
        .map(|(s, t)| {
            errors_at(kin, &s.readings.legs, t).map_err(|e| match e {
                ErrorsAt::Fk(e) => StudyError::Fk(e),
                ErrorsAt::Unreachable(e) => StudyError::Kinematics(e),
            })
        })
        .collect()
}

/// Mean position and orientation error.
pub fn mean(v: &[ModelErrors]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    (
        v.iter().map(|e| e.pose.position).sum::<f64>() / n,
        v.iter().map(|e| e.pose.orientation).sum::<f64>() / n,
    )
}

/// Plan 16 poses per method on the nominal robot and measure them.
fn campaigns(
    nominal: &Robot,
    kin_act: &Kinematics,
    opts: &StudyOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Campaign>, StudyError> {
    let mut out = Vec::new();
    for (k, m) in [Method::M1, Method::M2, Method::M3].into_iter().enumerate() {
        let po = opts.plan_options(
            CalibrationOptions::new(m),
            opts.seed.wrapping_add(10 + k as u64),
        );
        let p = plan(nominal, &po, &mut |_| {})?;
        let name = format!("data-{}.csv", m.name());
        let mut c = simulated(
            kin_act,
            m,
            p.poses,
            opts.seed.wrapping_add(20 + k as u64),
            &name,
        )?;
        c.planned = Some((p.quality.log_det, p.on_boundary));
        progress(&format!("planned 16 poses for {} from {} candidates (log det {:.2}, {} on the boundary) and simulated them", m.paper_name(), opts.candidates, p.quality.log_det, p.on_boundary));
        out.push(c);
    }
    Ok(out)
}

/// Table II analogue: the rank of every method's unknowns, `theta_i.1`
/// freed for M-II and M-III.
fn ranks(nominal: &Robot, campaigns: &[Campaign]) -> Result<Vec<RankRow>, StudyError> {
    campaigns
        .iter()
        .map(|c| {
            let mut o = CalibrationOptions::new(c.method);
            if c.method != Method::M1 {
                o.free = ParamSet::kinds(&[ParamKind::Theta1]);
            }
            let (obs, _) = observe(nominal, &c.data, &o)?;
            Ok(RankRow {
                method: c.method,
                unknowns: obs.parameters,
                rank: obs.rank,
            })
        })
        .collect()
}

/// Calibrate every campaign, and M-II / M-III again without U-joint
/// defects when their uncertainties flag them.
fn calibrations(
    nominal: &Robot,
    campaigns: &[Campaign],
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<(String, Method, usize, Calibration)>, StudyError> {
    let mut runs = Vec::new();
    for (ci, c) in campaigns.iter().enumerate() {
        let cal = calibrate(nominal, &c.data, &CalibrationOptions::new(c.method))?;
        let flagged_defects = cal
            .parameters
            .iter()
            .any(|p| p.is_flagged() && p.kind.is_ujoint_defect());
        progress(&format!(
            "calibrated with {} ({} iterations)",
            c.method.paper_name(),
            cal.lm.iterations
        ));
        runs.push((c.method.paper_name().to_string(), c.method, ci, cal));
        if c.method != Method::M1 && flagged_defects {
            let mut o = CalibrationOptions::new(c.method);
            o.ujoint_defects = false;
            let cal = calibrate(nominal, &c.data, &o)?;
            progress(&format!(
                "calibrated with {} without U-joint defects (their uncertainties flagged them)",
                c.method.paper_name()
            ));
            runs.push((
                format!("{} no-defects", c.method.paper_name()),
                c.method,
                ci,
                cal,
            ));
        }
    }
    Ok(runs)
}

/// The actual poses in the nominal gauge (the frame results are reported in).
struct Truth {
    base: Pose,
    platform: Pose,
}

impl Truth {
    fn of(&self, ps: &[Pose]) -> Vec<Pose> {
        ps.iter()
            .map(|p| self.base.compose(p).compose(&self.platform.inverse()))
            .collect()
    }
}

/// Table IV analogue of one calibration.
fn accuracy(
    run: (String, Method, usize, Calibration),
    campaigns: &[Campaign],
    validation: &Campaign,
    truth: &Truth,
    kin_nom: &Kinematics,
    before_val: &[ModelErrors],
) -> Result<Run, StudyError> {
    let (name, method, ci, cal) = run;
    let kin = Kinematics::new(&cal.robot);
    let val_truth = truth.of(&validation.poses);
    let predicted = predicted_rms(&cal, &val_truth);
    let after_val = truth_errors(&kin, &validation.samples, &val_truth)?;
    let c = &campaigns[ci];
    let cal_truth = truth.of(&c.poses);
    let (bp, bo) = mean(&truth_errors(kin_nom, &c.samples, &cal_truth)?);
    let (ap, ao) = mean(&truth_errors(&kin, &c.samples, &cal_truth)?);
    let validation_impr = before_val
        .iter()
        .zip(&after_val)
        .map(|(b, a)| {
            (
                improvement(b.pose.position, a.pose.position),
                improvement(b.pose.orientation, a.pose.orientation),
            )
        })
        .collect();
    Ok(Run {
        name,
        method,
        campaign: ci,
        cal,
        validation: validation_impr,
        calibration_mean: (improvement(bp, ap), improvement(bo, ao)),
        comparison: Comparison {
            poses: before_val.iter().copied().zip(after_val).collect(),
            pose_ids: None,
        },
        predicted,
    })
}

/// The RMS over `poses` of the position (mm) and orientation (deg)
/// error that `cal`'s covariance predicts with the validation legs'
/// noise (the paper's), base frame; `None` when the covariance is
/// singular.
fn predicted_rms(cal: &Calibration, poses: &[Pose]) -> Option<(f64, f64)> {
    use crate::design::predict::{predict, Frame, PredictOptions};
    let o = PredictOptions {
        frame: Frame::Base,
        tool: nalgebra::Vector3::zeros(),
        leg_sigma: NoiseModel::paper().leg,
    };
    let p = predict(&cal.robot, cal.covariance.as_ref()?, poses, &o)
        .ok()?
        .with_sensor_noise;
    let rms = |f: fn(&crate::design::predict::PosePrediction) -> f64| {
        (p.iter().map(|x| f(x).powi(2)).sum::<f64>() / p.len().max(1) as f64).sqrt()
    };
    Some((rms(|x| x.position_mm), rms(|x| x.orientation_deg)))
}

/// Run the whole study; `progress` hears of every step.
pub fn run(opts: &StudyOptions, progress: &mut dyn FnMut(&str)) -> Result<Study, StudyError> {
    let nominal = example_robot();
    let mut actual = nominal.clone();
    actual.geometry = sim::perturb(
        &nominal.geometry,
        &sim::amplitudes(&nominal.geometry),
        &vec![false; nominal.geometry.space().len()],
        &mut sim::rng(opts.seed),
    );
    actual.name = format!("{} (actual: perturbed, seed {})", nominal.name, opts.seed);
    progress("perturbed the built-in robot with the paper's error amplitudes");
    let kin_nom = Kinematics::new(&nominal);
    let kin_act = Kinematics::new(&actual);
    let ws = &actual.workspace;
    let val_poses = sim::random_poses(&kin_act, ws, 4, &mut sim::rng(opts.seed.wrapping_add(1)))?;
    let validation = simulated(
        &kin_act,
        Method::M1,
        val_poses,
        opts.seed.wrapping_add(2),
        "validation.csv",
    )?;
    let campaigns = campaigns(&nominal, &kin_act, opts, progress)?;
    let rand_poses = sim::random_poses(&kin_act, ws, 16, &mut sim::rng(opts.seed.wrapping_add(3)))?;
    let random = simulated(
        &kin_act,
        Method::M1,
        rand_poses,
        opts.seed.wrapping_add(4),
        "data-random.csv",
    )?;
    let ranks = ranks(&nominal, &campaigns)?;
    let cals = calibrations(&nominal, &campaigns, progress)?;
    let random_m1 = calibrate(&nominal, &random.data, &CalibrationOptions::new(Method::M1))?;
    let main: Vec<(Method, Robot, &table::Dataset)> = cals
        .iter()
        .filter(|(n, ..)| !n.contains("no-defects"))
        .map(|(_, m, ci, cal)| (*m, cal.robot.clone(), &campaigns[*ci].data))
        .collect();
    let cross = cross_evaluate(&nominal, &main, &CalibrationOptions::new(Method::M1))?;
    progress("cross-evaluated the three criteria");
    let (base, platform) = gauge_transforms(&actual.geometry, &nominal.geometry);
    let truth = Truth { base, platform };
    let before_validation =
        truth_errors(&kin_nom, &validation.samples, &truth.of(&validation.poses))?;
    let runs = cals
        .into_iter()
        .map(|r| {
            accuracy(
                r,
                &campaigns,
                &validation,
                &truth,
                &kin_nom,
                &before_validation,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let after_r = truth_errors(
        &Kinematics::new(&random_m1.robot),
        &validation.samples,
        &truth.of(&validation.poses),
    )?;
    let random_improvement = improvement(mean(&before_validation).0, mean(&after_r).0);
    let mut trackers = Vec::new();
    for k in [1, 3] {
        let mut run = tracker_run(k, &nominal, &actual, opts, progress)?;
        tracker_accuracy(&mut run, &validation, &truth, &kin_nom, &before_validation)?;
        trackers.push(run);
    }
    Ok(Study {
        options: *opts,
        nominal,
        actual,
        validation,
        campaigns,
        random,
        ranks,
        runs,
        random_m1,
        random_improvement,
        cross,
        before_validation,
        trackers,
    })
}

impl Study {
    /// The file stem of a run's outputs (`m-i`, `m-ii-no-defects`, ...).
    pub fn file_stem(run: &Run) -> String {
        run.name.to_lowercase().replace(' ', "-")
    }
}
