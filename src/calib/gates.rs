//! Stage 5, sanity gates: reasons not to trust a calibration that ran to
//! its end. Input that parses but cannot be right (lengths in metres read
//! as millimetres, radians read as degrees, swapped columns, a quaternion
//! in another order) gives a fit that looks like an answer; these checks
//! catch it and name the likely causes. The result is still written; the
//! command's exit status says it is not to be trusted. A large correction
//! on a fit that agrees with the noise model is no mistake: it is a
//! [`Note`], not a warning.

use super::analysis::Held;
use super::options::CalibrationOptions;
use super::result::{Calibration, ParameterResult};
use super::verdict::{Cause, Gate, GateWarning, Note, NoteKind};
use crate::io::table::Dataset;
use crate::kinematics::Kinematics;
use crate::method::{DeviceKind, JointStatus, MethodSpec};
use crate::params::amplitudes::amplitudes;
use crate::params::{param_kind, ParamKind, ParamSpace, Tolerance};
use crate::robot::Robot;
use crate::sensors::NoiseModel;

/// The default design tolerance of a parameter (internal units; `None`:
/// no default, the gate skips it): the paper's error amplitudes, 1 % of a
/// gain. The device frames (`a0`, `ra0`, `b0`, `rb0`) are where the user
/// put the device, not design values, and have none.
pub fn default_tolerance(i: usize, base: &[f64], amp: &[f64]) -> Option<f64> {
    match param_kind(i) {
        ParamKind::A0 | ParamKind::Ra0 | ParamKind::B0 | ParamKind::Rb0 => None,
        ParamKind::Gain => Some(0.01 * base[i].abs()),
        _ => Some(amp[i]).filter(|a| *a > 0.0),
    }
}

/// What the gates found: the reasons for distrust, and the notes.
#[derive(Clone, Debug, Default)]
pub struct Findings {
    /// Failed gates.
    pub warnings: Vec<GateWarning>,
    /// Remarks that are no reason for distrust.
    pub notes: Vec<Note>,
}

/// Run every gate on a finished calibration. `file` is the robot file as
/// given, `start` the start of the fit (its device frame registered from
/// the data). `structural` lists the unknowns the method's table never
/// identifies (the [`super::structural`] stage), which are no reason for
/// distrust.
pub fn check(
    file: &Robot,
    start: &Robot,
    data: &Dataset,
    cal: &Calibration,
    opts: &CalibrationOptions,
    structural: &[Held],
) -> Findings {
    use super::signatures as sig;
    let mut w = Vec::new();
    w.extend(stroke_gate(start, data, opts));
    w.extend(convergence_gate(cal));
    w.extend(s2_gate(cal, opts));
    w.extend(sig::signature_gates(file, data, cal));
    w.extend(outlier_gate(cal, opts));
    w.extend(rank_gate(cal, structural));
    let mut notes = large_corrections(file, cal, opts);
    notes.extend(noise_free(cal));
    notes.extend(held_by_method(cal, structural));
    Findings { warnings: w, notes }
}

/// A fit with zero residuals: its standard deviations are 0.
fn noise_free(cal: &Calibration) -> Option<Note> {
    if !matches!(cal.lm.termination, super::lm::Termination::ZeroResidual) {
        return None;
    }
    Some(Note {
        kind: NoteKind::NoiseFree,
        parameter: None,
        message: "the data are noise-free (every residual is zero): the standard deviations are 0"
            .into(),
    })
}

fn convergence_gate(cal: &Calibration) -> Option<GateWarning> {
    if cal.lm.termination.converged() {
        return None;
    }
    Some(GateWarning {
        gate: Gate::NotConverged,
        message: format!(
            "the solver did not converge ({:?} after {} iterations); the written parameters are the last accepted iterate",
            cal.lm.termination, cal.lm.iterations
        ),
        likely_causes: vec![
            Cause::Units,
            Cause::Radians,
            Cause::QuaternionOrder,
            Cause::ColumnOrder,
            Cause::StartRobot,
        ],
        advice: vec!["check the gates below and the file's conventions; --max-iterations raises the limit".into()],
    })
}

/// The `--sigma-*` options that describe what a method measures, with
/// their values.
fn sigma_advice(method: &MethodSpec, n: &NoiseModel) -> Vec<String> {
    let mut v = Vec::new();
    let legs = method.joints.iter().any(|l| l[2] == JointStatus::Measured);
    let enc = method
        .joints
        .iter()
        .any(|l| l[0] == JointStatus::Measured || l[1] == JointStatus::Measured);
    if legs {
        v.push(format!("--sigma-leg (now {} in sensor units)", n.leg));
    }
    if enc {
        v.push(format!(
            "--sigma-encoder (now {} deg)",
            n.encoder.to_degrees()
        ));
    }
    match method.device {
        DeviceKind::Pose => v.push(format!(
            "--sigma-device (now {} mm per target-point coordinate{}), or --device cmm|laser-tracker|mocap",
            n.device_point,
            n.device.map_or(String::new(), |d| format!(", {}", d.name()))
        )),
        DeviceKind::Points => v.push(format!(
            "--sigma-point (now {} mm), or --device cmm|laser-tracker|mocap",
            n.point
        )),
        DeviceKind::None => {}
    }
    v
}

fn s2_gate(cal: &Calibration, opts: &CalibrationOptions) -> Option<GateWarning> {
    let noise = cal.weights?;
    let max = opts.gates.max_s2;
    // With a robust loss the down-weighted outliers still inflate s^2
    // (Huber's linear tail): the majority's agreement with the noise model
    // is the robust scale's square.
    let (s2, what) = match (opts.outliers, cal.robust_scale) {
        (super::options::OutlierPolicy::Robust(_), Some(r)) => (r * r, "the robust scale squared"),
        _ => (cal.s2, "s^2"),
    };
    if !(s2 > max) {
        return None;
    }
    // Far above: a misread file; a little above: the accuracies.
    let gross = s2 > 1e4;
    let likely_causes = if gross {
        vec![
            Cause::Units,
            Cause::Radians,
            Cause::ColumnOrder,
            Cause::QuaternionOrder,
            Cause::SensorAccuracy,
        ]
    } else {
        vec![Cause::SensorAccuracy, Cause::ColumnOrder, Cause::StartRobot]
    };
    let mut advice = vec![format!(
        "if the data are right, the sensors are about {:.3} times less accurate than the noise model: set {}",
        s2.sqrt(),
        sigma_advice(&cal.method, &noise).join("; ")
    )];
    advice.push(format!("--max-s2 changes the threshold ({max})"));
    Some(GateWarning {
        gate: Gate::ResidualsAboveNoise,
        message: format!(
            "{what} = {s2:.4e}: the residuals are {:.3} times the noise model's standard deviations (threshold s^2 <= {max})",
            s2.sqrt()
        ),
        likely_causes,
        advice,
    })
}

/// Design tolerance of every parameter (internal units), from the
/// options' tolerances, else the priors, else [`default_tolerance`].
fn tolerances(start: &Robot, opts: &CalibrationOptions) -> Vec<Option<f64>> {
    let g = &start.geometry;
    let space: ParamSpace = g.space();
    let base = g.to_vector();
    let amp = amplitudes(g);
    let mut tol: Vec<Option<f64>> = (0..space.len())
        .map(|i| default_tolerance(i, &base, &amp))
        .collect();
    for list in [&opts.priors, &opts.gates.tolerances] {
        for (set, t) in list {
            let Ok(indices) = set.resolve(&space) else {
                continue;
            };
            for i in indices {
                let f = crate::params::param_unit(i).to_file();
                let file = match *t {
                    Tolerance::Absolute(a) => a,
                    Tolerance::Relative(r) => r * (base[i] * f).abs(),
                };
                tol[i] = Some(file / f).filter(|x| *x > 0.0);
            }
        }
    }
    tol
}

/// The two-sided normal quantile `z` with `P(|N(0,1)| > z) = p`, by
/// bisection on `erfc`.
pub fn two_sided_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0_f64, 40.0_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if libm::erfc(mid / std::f64::consts::SQRT_2) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The chance that a clean run notes any one parameter by chance.
pub const FAMILY_FALSE_ALARM: f64 = 1e-3;

/// Parameters that moved beyond `--max-change` design tolerances and
/// beyond what the noise allows: each a note. The change and its standard
/// deviation are both in the gauge frame (like with like), and the
/// threshold is Bonferroni's over the parameters tested, so that a clean
/// run notes any at all with a chance of at most [`FAMILY_FALSE_ALARM`].
fn large_corrections(start: &Robot, cal: &Calibration, opts: &CalibrationOptions) -> Vec<Note> {
    let tol = tolerances(start, opts);
    let k = opts.gates.max_change;
    let tested: Vec<(usize, &ParameterResult, f64)> = cal
        .parameters
        .iter()
        .enumerate()
        .filter(|(_, p)| p.identified())
        .filter_map(|(i, p)| Some((i, p, tol.get(i).copied().flatten()?)))
        .collect();
    let z = two_sided_quantile(FAMILY_FALSE_ALARM / tested.len().max(1) as f64);
    let mut far: Vec<(f64, Note)> = Vec::new();
    for (i, p, t) in tested {
        let t_file = t * crate::params::param_unit(i).to_file();
        let change = p.value - p.nominal;
        let sigma = p.std_model.unwrap_or(p.std);
        if change.abs() > k * t_file && change.abs() > z * sigma {
            let std = if p.std >= 0.01 {
                format!("{:.3}", p.std)
            } else {
                format!("{:.2e}", p.std)
            };
            let message = format!(
                "{} moved {:.4} {} from the robot file (std {std} {}, tolerance {} {})",
                p.name, change, p.unit, p.unit, t_file, p.unit
            );
            far.push((
                change.abs() / t_file,
                Note {
                    kind: NoteKind::LargeCorrection,
                    parameter: Some(p.name.clone()),
                    message,
                },
            ));
        }
    }
    far.sort_by(|a, b| b.0.total_cmp(&a.0));
    far.into_iter().map(|(_, n)| n).collect()
}

/// At the start robot, the configurations with a leg outside its stroke
/// (by more than a tenth of the stroke), judged from the device pose and
/// from the leg readings.
fn stroke_gate(start: &Robot, data: &Dataset, opts: &CalibrationOptions) -> Option<GateWarning> {
    let g = &opts.gates;
    // Device columns a method does not use (M-II's) say nothing of it.
    let device = data
        .device
        .as_ref()
        .filter(|_| opts.method.device == DeviceKind::Pose);
    let kin = Kinematics::new(start);
    let s = start.limits.stroke;
    let margin = 0.1 * (s[1] - s[0]);
    let outside = |q: f64| !(q >= s[0] - margin && q <= s[1] + margin);
    let n = data.len();
    let chunks = crate::parallel::chunks(n, 8192);
    let counts = crate::parallel::map_chunks(&chunks, |range| {
        let mut c = [0usize; 3];
        for k in range {
            let pose_out = device.is_some_and(|d| {
                let pose = kin.pose_from_device(&d[k]);
                (0..6).any(|i| kin.leg_length(i, &pose).map_or(true, outside))
            });
            let reading_out = data.legs.as_ref().is_some_and(|l| {
                (0..6).any(|i| l[k][i].is_finite() && outside(kin.legs[i].q3_from_reading(l[k][i])))
            });
            c[0] += pose_out as usize;
            c[1] += reading_out as usize;
            c[2] += (pose_out || reading_out) as usize;
        }
        c
    });
    let [by_pose, by_reading, either] = counts
        .iter()
        .fold([0; 3], |a, c| [a[0] + c[0], a[1] + c[1], a[2] + c[2]]);
    if n == 0 || (either as f64) <= g.stroke_fraction * n as f64 {
        return None;
    }
    let mut likely_causes = vec![Cause::Units];
    if by_pose > by_reading {
        likely_causes.extend([Cause::QuaternionOrder, Cause::Radians]);
    }
    likely_causes.push(Cause::StartRobot);
    Some(GateWarning {
        gate: Gate::LegsOutsideStroke,
        message: format!(
            "at the start, a leg is outside its stroke [{}, {}] mm in {either} of {n} configurations ({by_pose} by the device poses, {by_reading} by the leg readings)",
            s[0], s[1]
        ),
        likely_causes,
        advice: vec!["check the units of the device and leg columns, and the robot file's leg offsets l_i and gains".into()],
    })
}

/// Rejection stopped at `--max-reject`: more configurations look wrong
/// than a few outliers explain.
fn outlier_gate(cal: &Calibration, opts: &CalibrationOptions) -> Option<GateWarning> {
    let allowed = cal.reject_limit?;
    Some(GateWarning {
        gate: Gate::TooManyOutliers,
        message: format!(
            "rejection stopped at --max-reject {} ({allowed} of {} configurations rejected) with configurations still beyond the threshold: more of the data look wrong than a few outliers explain",
            opts.max_reject,
            cal.poses.len()
        ),
        likely_causes: vec![Cause::ColumnOrder, Cause::Units, Cause::StartRobot],
        advice: vec!["check how the rows were joined and the file's conventions; --max-reject raises the limit".into()],
    })
}

/// Unknowns held because this data cannot identify them, beyond those the
/// method's table never identifies (which the report lists with their
/// reasons, and which are no reason for distrust).
fn rank_gate(cal: &Calibration, own: &[Held]) -> Option<GateWarning> {
    if cal.start_dependent.is_empty() {
        return None;
    }
    let names: Vec<&str> = cal
        .start_dependent
        .iter()
        .map(|d| cal.coordinates[d.coordinate].as_str())
        .filter(|n| !own.iter().any(|o| o.name == *n))
        .collect();
    if names.is_empty() {
        return None;
    }
    Some(GateWarning {
        gate: Gate::RankDeficient,
        message: format!(
            "{} of the {} unknowns are not identifiable from this data (though the method identifies them from other configurations) and were held at their file values: {}",
            names.len(),
            cal.coordinates.len(),
            names.join(", ")
        ),
        likely_causes: vec![Cause::Data],
        advice: vec!["--fix them to make the set identifiable, or measure more varied configurations (hexcal plan)".into()],
    })
}

/// Notes on the unknowns the method holds.
fn held_by_method(cal: &Calibration, own: &[Held]) -> Vec<Note> {
    own.iter()
        .filter(|h| cal.coordinates.contains(&h.name))
        .map(|h| {
            let tied: Vec<&str> = h.tied_to.iter().take(4).map(|(n, _)| n.as_str()).collect();
            Note {
                kind: NoteKind::HeldByMethod,
                parameter: Some(h.name.clone()),
                message: format!(
                    "{} held at its file value: the method cannot identify it whatever the configurations ({}{})",
                    h.name,
                    h.why.text(),
                    if tied.is_empty() { String::new() } else { format!(": {}", tied.join(", ")) }
                ),
            }
        })
        .collect()
}
