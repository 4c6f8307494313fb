//! `hexcal plan`: draw reachable candidate poses, compute their weighted,
//! column-scaled identification-Jacobian blocks at the robot file's
//! parameters, and choose `count` of them by DETMAX; compare the result
//! with random designs of the same size.

use super::candidates::CandidateSet;
use super::criteria::{self, Criterion};
use super::detmax::{detmax, log_det};
use super::predict::{Frame, PredictOptions};
use crate::calib::analysis;
use crate::calib::blocks::ConfigWork;
use crate::calib::forms::EvalError;
use crate::calib::setup::Setup;
use crate::calib::{CalibError, CalibrationOptions, Method};
use crate::kinematics::Kinematics;
use crate::robot::{Pose, Robot};
use crate::rotation::euler_angles;
use crate::sensors::NoiseModel;
use crate::sim::{self, NotEnoughPoses};
use rand::seq::index::sample;

/// Settings of a plan.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    /// Unknowns and weights, as for the calibration that will use the poses.
    pub calib: CalibrationOptions,
    /// Poses to choose.
    pub count: usize,
    /// Candidate poses to draw.
    pub candidates: usize,
    /// Seed of the candidates, the start design and the random designs.
    pub seed: u64,
    /// Random designs to compare with.
    pub random_designs: usize,
    /// Exchange limit.
    pub max_exchanges: usize,
    /// For half of the candidates, the probability that each workspace
    /// offset is at a bound of the box.
    pub boundary_share: f64,
    /// Candidates keep this fraction of the stroke range from either end of
    /// the stroke, so the real robot (whose geometry differs from the file)
    /// reaches them too.
    pub stroke_margin: f64,
    /// Candidates keep this angle (rad) from every U-joint and spherical
    /// joint limit.
    pub angle_margin: f64,
    /// What the plan optimises.
    pub criterion: Criterion,
    /// The evaluation poses of the `i` and `g` criteria.
    pub at: Vec<Pose>,
    /// The frame and tool point of the `i` and `g` criteria.
    pub frame: Frame,
    /// The tool point (platform frame, mm).
    pub tool: nalgebra::Vector3<f64>,
}

impl PlanOptions {
    /// Defaults: 10,000 candidates, 20 random designs for comparison.
    pub fn new(calib: CalibrationOptions, count: usize) -> PlanOptions {
        PlanOptions {
            calib,
            count,
            candidates: 10_000,
            seed: 1,
            random_designs: 20,
            max_exchanges: 1000,
            boundary_share: 0.8,
            stroke_margin: 0.02,
            angle_margin: 0.5f64.to_radians(),
            criterion: Criterion::D,
            at: Vec::new(),
            frame: Frame::Base,
            tool: nalgebra::Vector3::zeros(),
        }
    }
}

/// Why no plan was made.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// Not enough reachable candidates.
    #[error(transparent)]
    Poses(#[from] NotEnoughPoses),
    /// Bad unknowns (patterns).
    #[error(transparent)]
    Calib(#[from] CalibError),
    /// A candidate's equations could not be evaluated.
    #[error("candidate pose: {0}")]
    NotComputable(#[from] EvalError),
    /// Margins that leave no joint range.
    #[error("margins of {} % of the stroke and {angle_deg} deg from the angle limits leave no joint range", stroke * 100.0)]
    Margin {
        /// Stroke fraction.
        stroke: f64,
        /// Angle margin (deg).
        angle_deg: f64,
    },
    /// A pose leaves no residual once its own unknowns are eliminated, or
    /// there is no unknown: nothing to plan for.
    #[error("a pose carries no information here: {rows} residuals per pose left after eliminating its own unknowns, over {unknowns} unknowns")]
    NoInformation {
        /// Residuals per pose after the elimination.
        rows: usize,
        /// Unknowns of the identification.
        unknowns: usize,
    },
    /// No evaluation pose of the `i` or `g` criterion is reachable.
    #[error("none of the {0} evaluation poses of the criterion is reachable")]
    NoEvaluation(usize),
    /// Planning is not defined for constrained joints.
    #[error("plan chooses free poses; method '{0}' constrains joints, whose experiments must stay on their locks: simulate or measure its poses in experiments instead")]
    Constrained(String),
    /// Fewer poses or candidates than needed.
    #[error("method {method} needs at least {min} poses; asked for {count} out of {candidates} candidates")]
    TooFew {
        /// Method name.
        method: String,
        /// Minimum poses.
        min: usize,
        /// Asked.
        count: usize,
        /// Candidates.
        candidates: usize,
    },
}

/// Quality figures of one design.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct DesignQuality {
    /// `log det(J^T J)` of the column-scaled Jacobian.
    pub log_det: f64,
    /// Condition number of the column-scaled Jacobian.
    pub condition_number: f64,
    /// Median over the unknowns of the standard deviation implied by the
    /// noise model, in column-scaled units (comparable between designs).
    pub median_std: f64,
    /// Median standard deviation of the unknowns in mm (lengths; NaN if
    /// none).
    pub median_std_mm: f64,
    /// Median standard deviation of the angular unknowns in deg (NaN if
    /// none).
    pub median_std_deg: f64,
}

/// The unit of each unknown of the candidates, and the factor from its
/// column-scaled value to it (mm or deg).
#[derive(Clone, Debug)]
struct Columns {
    unit: Vec<crate::params::Unit>,
    to_unit: Vec<f64>,
    /// Each unknown's parameter components (index, weight).
    components: Vec<Vec<(usize, f64)>>,
    /// Each column's scale factor.
    scale: Vec<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// A chosen set of measurement poses.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The chosen poses.
    pub poses: Vec<Pose>,
    /// Its quality.
    pub quality: DesignQuality,
    /// Quality of random designs of the same size, drawn uniformly in the
    /// workspace box.
    pub random: Vec<DesignQuality>,
    /// Chosen poses within 2 % of a workspace-box or joint limit.
    pub on_boundary: usize,
    /// `log det` history of the exchange.
    pub log_det_history: Vec<f64>,
    /// Exchanges made.
    pub exchanges: usize,
    /// Whether the exchange converged.
    pub converged: bool,
    /// Unknowns of the identification.
    pub unknowns: usize,
    /// Candidates drawn.
    pub candidates: usize,
    /// The test-pose criterion's result (`i`, `g`), else `None`.
    pub test_poses: Option<TestPoseResult>,
}

/// What the `i` or `g` exchange did, in the criterion's units: the mean
/// or maximum over the evaluation poses of `position_mm^2 + (rho *
/// orientation_rad)^2` (mm^2; from the noise model when weighted).
#[derive(Clone, Debug, serde::Serialize)]
pub struct TestPoseResult {
    /// The criterion.
    pub criterion: Criterion,
    /// Its value at the DETMAX design the exchange started from.
    pub start: f64,
    /// Its value at the chosen design.
    pub value: f64,
    /// Exchanges made.
    pub exchanges: usize,
    /// Whether the exchange converged.
    pub converged: bool,
    /// Evaluation poses used.
    pub evaluation_poses: usize,
    /// Evaluation poses (0-based) out of reach, left out.
    pub unreachable: Vec<usize>,
    /// The platform radius `rho` (mm).
    pub rho_mm: f64,
}

fn quality(cands: &CandidateSet, cols: &Columns, design: &[usize]) -> DesignQuality {
    use crate::params::Unit;
    let info = cands.information(design);
    let obs = analysis::observability(&info, design.len() * cands.rows(), &[]);
    let scaled: Vec<f64> = analysis::inverse_normal(&info).map_or_else(
        || vec![f64::INFINITY; info.nrows()],
        |inv| {
            (0..inv.nrows())
                .map(|j| inv[(j, j)].max(0.0).sqrt())
                .collect()
        },
    );
    let of_unit = |u: Unit| {
        median(
            (0..scaled.len())
                .filter(|&j| cols.unit[j] == u)
                .map(|j| scaled[j] * cols.to_unit[j])
                .collect(),
        )
    };
    DesignQuality {
        log_det: log_det(&info).unwrap_or(f64::NEG_INFINITY),
        condition_number: obs.condition_number,
        median_std: median(scaled.clone()),
        median_std_mm: of_unit(Unit::Mm),
        median_std_deg: of_unit(Unit::Deg),
    }
}

/// Whether a pose lies within `frac` of its range from a workspace-box or
/// joint limit.
pub fn on_boundary(kin: &Kinematics, robot: &Robot, pose: &Pose, frac: f64) -> bool {
    let ws = &robot.workspace;
    let ang = euler_angles(&pose.r) - ws.home_angles;
    let off = [
        pose.p[0] - ws.home_p[0],
        pose.p[1] - ws.home_p[1],
        pose.p[2] - ws.home_p[2],
        ang[0],
        ang[1],
        ang[2],
    ];
    for (v, r) in off.iter().zip(ws.ranges()) {
        let w = (r[1] - r[0]) * frac;
        if w > 0.0 && (v - r[0] < w || r[1] - v < w) {
            return true;
        }
    }
    let Ok(j) = kin.inverse(pose) else {
        return true;
    };
    let lim = &kin.limits;
    let sw = (lim.stroke[1] - lim.stroke[0]) * frac;
    j.q.iter().any(|q| {
        q[2] - lim.stroke[0] < sw
            || lim.stroke[1] - q[2] < sw
            || q[0].abs() > lim.ujoint * (1.0 - frac)
            || q[1].abs() > lim.ujoint * (1.0 - frac)
    }) || j.sphere.iter().any(|s| *s > lim.sjoint * (1.0 - frac))
}

/// The robot's joint limits narrowed by the plan's margins.
pub fn with_margins(robot: &Robot, opts: &PlanOptions) -> Result<Kinematics, PlanError> {
    let mut r = robot.clone();
    let l = &mut r.limits;
    let s = opts.stroke_margin * (l.stroke[1] - l.stroke[0]);
    l.stroke = [l.stroke[0] + s, l.stroke[1] - s];
    l.ujoint -= opts.angle_margin;
    l.sjoint -= opts.angle_margin;
    if !(opts.stroke_margin >= 0.0 && opts.stroke_margin < 0.5 && l.ujoint > 0.0 && l.sjoint > 0.0)
    {
        return Err(PlanError::Margin {
            stroke: opts.stroke_margin,
            angle_deg: opts.angle_margin.to_degrees(),
        });
    }
    Ok(Kinematics::new(&r))
}

/// Draw `opts.candidates` reachable candidate poses within the margins:
/// half uniform in the workspace box (the random designs compared with
/// are drawn from these), half pushed to its faces; identical poses (the
/// corners of the box) are kept once.
fn candidates(robot: &Robot, opts: &PlanOptions) -> Result<Vec<Pose>, PlanError> {
    let kin = with_margins(robot, opts)?;
    let ws = &robot.workspace;
    let uniform = opts.candidates / 2;
    let mut poses = sim::random_poses(&kin, ws, uniform, &mut sim::rng(opts.seed))?;
    poses.extend(sim::reachable_poses(
        &kin,
        opts.candidates - uniform,
        &mut sim::rng(opts.seed.wrapping_add(3)),
        |rng| sim::random_boundary_pose(ws, opts.boundary_share, rng),
    )?);
    let mut seen = std::collections::HashSet::new();
    poses.retain(|p| {
        let key: Vec<u64> = p.p.iter().chain(p.r.iter()).map(|x| x.to_bits()).collect();
        seen.insert(key)
    });
    Ok(poses)
}

/// The column-scaled information factors of every candidate (each with
/// its per-configuration unknowns eliminated), at the robot file's
/// parameters.
fn candidate_blocks(
    robot: &Robot,
    poses: &[Pose],
    opts: &PlanOptions,
) -> Result<(CandidateSet, Columns), PlanError> {
    let kin = Kinematics::new(robot);
    let mut rng = sim::rng(0);
    let samples: Vec<_> = poses
        .iter()
        .map(|p| sim::simulate_pose(&kin, p, &NoiseModel::none(), &mut rng).expect("reachable"))
        .collect();
    let data = sim::dataset(&samples, "candidates");
    let mut calib = opts.calib.clone();
    calib.min_poses = Some(1);
    let setup = Setup::new(robot, &data, &calib)?;
    let problem = setup.problem(setup.all())?;
    let n = problem.dim();
    let model = problem.model(&vec![0.0; n]);
    let m = problem.information_factor(&model, 0)?.nrows();
    if m == 0 || n == 0 {
        return Err(PlanError::NoInformation {
            rows: m,
            unknowns: n,
        });
    }
    // Each candidate's block by columns, written in place.
    let mut cands = CandidateSet::zeroed(poses.len(), m, n);
    crate::parallel::fill_chunks(cands.blocks_mut(), 256 * m * n, |i, chunk| {
        let mut work = ConfigWork::default();
        for (j, block) in chunk.chunks_exact_mut(m * n).enumerate() {
            problem.information_factor_into(&model, i * 256 + j, &mut work, block)?;
        }
        Ok::<_, PlanError>(())
    })?;
    let scale = cands.scale_columns();
    let coords = &setup.param.coords;
    let cols = Columns {
        unit: coords
            .iter()
            .map(|c| crate::params::names::param_info(c.components[0].0).unit)
            .collect(),
        to_unit: coords
            .iter()
            .zip(&scale)
            .map(|(c, f)| f * c.to_file)
            .collect(),
        components: coords.iter().map(|c| c.components.clone()).collect(),
        scale,
    };
    Ok((cands, cols))
}

/// Choose `opts.count` poses for calibrating `robot` with `opts.calib`.
pub fn plan(
    robot: &Robot,
    opts: &PlanOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Plan, PlanError> {
    let method = &opts.calib.method;
    if method.has_constraints() {
        return Err(PlanError::Constrained(method.name.clone()));
    }
    let min = method.builtin.map_or(1, Method::min_poses);
    if opts.count < min || opts.candidates < opts.count {
        return Err(PlanError::TooFew {
            method: method.cli_name().to_string(),
            min,
            count: opts.count,
            candidates: opts.candidates,
        });
    }
    let kin = Kinematics::new(robot);
    let poses = candidates(robot, opts)?;
    if poses.len() < opts.count {
        return Err(PlanError::TooFew {
            method: method.cli_name().to_string(),
            min,
            count: opts.count,
            candidates: poses.len(),
        });
    }
    progress(&format!(
        "drew {} distinct reachable candidate poses within the margins",
        poses.len()
    ));
    let (cands, cols) = candidate_blocks(robot, &poses, opts)?;
    let n = cands.unknowns();
    progress(&format!(
        "computed the {} x {n} Jacobian block of every candidate",
        cands.rows()
    ));
    let mut srng = sim::rng(opts.seed.wrapping_add(1));
    let start: Vec<usize> = sample(&mut srng, cands.len(), opts.count).into_vec();
    let report =
        crate::parallel::with_waiting_threads(|| detmax(&cands, start, opts.max_exchanges));
    progress(&format!(
        "DETMAX: {} exchanges, {} candidate gains computed, log det {:.3}",
        report.exchanges,
        report.scored,
        report.log_det_history.last().copied().unwrap_or(f64::NAN)
    ));
    let uniform = (opts.candidates / 2).min(poses.len());
    let mut rrng = sim::rng(opts.seed.wrapping_add(2));
    // Drawn in order, then assessed on the threads.
    let designs: Vec<Vec<usize>> = (0..opts.random_designs)
        .map(|_| sample(&mut rrng, uniform.max(opts.count), opts.count).into_vec())
        .collect();
    let random: Vec<DesignQuality> =
        crate::parallel::map_chunks(&crate::parallel::chunks(designs.len(), 1), |r| {
            quality(&cands, &cols, &designs[r.start])
        });
    let (design, test_poses) = match opts.criterion {
        Criterion::D => (report.design, None),
        c => {
            let (design, r) = test_pose_exchange(robot, opts, &cands, &cols, c, report.design)?;
            progress(&format!(
                "{c:?} exchange: {} exchanges, criterion {:.4e} -> {:.4e}",
                r.exchanges, r.start, r.value
            ));
            (design, Some(r))
        }
    };
    let chosen: Vec<Pose> = design.iter().map(|&c| poses[c]).collect();
    let on_boundary = chosen
        .iter()
        .filter(|p| on_boundary(&kin, robot, p, 0.02))
        .count();
    Ok(Plan {
        quality: quality(&cands, &cols, &design),
        poses: chosen,
        random,
        on_boundary,
        log_det_history: report.log_det_history,
        exchanges: report.exchanges,
        converged: report.converged,
        unknowns: n,
        candidates: poses.len(),
        test_poses,
    })
}

/// The `i` or `g` exchange from the DETMAX design `start`.
fn test_pose_exchange(
    robot: &Robot,
    opts: &PlanOptions,
    cands: &CandidateSet,
    cols: &Columns,
    criterion: Criterion,
    start: Vec<usize>,
) -> Result<(Vec<usize>, TestPoseResult), PlanError> {
    let o = PredictOptions {
        frame: opts.frame,
        tool: opts.tool,
        leg_sigma: 0.0,
    };
    let (eval, unreachable) =
        criteria::evaluation(robot, &cols.components, &cols.scale, &opts.at, &o);
    if eval.maps.is_empty() {
        return Err(PlanError::NoEvaluation(opts.at.len()));
    }
    let r = crate::parallel::with_waiting_threads(|| {
        criteria::exchange(cands, &eval, criterion, start, opts.max_exchanges)
    });
    let result = TestPoseResult {
        criterion,
        start: r.history[0],
        value: *r.history.last().expect("start value"),
        exchanges: r.exchanges,
        converged: r.converged,
        evaluation_poses: eval.maps.len(),
        unreachable,
        rho_mm: criteria::platform_radius(robot),
    };
    Ok((r.design, result))
}
