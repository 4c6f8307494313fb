//! Stage 5, sanity gates: reasons not to trust a calibration that ran to
//! its end. Input that parses but cannot be right (lengths in metres read
//! as millimetres, radians read as degrees, swapped columns, a quaternion
//! in another order) gives a fit that looks like an answer; these checks
//! catch it and name the likely causes. The result is still written; the
//! command's exit status says it is not to be trusted.

use super::options::{CalibrationOptions, GateOptions};
use super::result::{Calibration, ParameterResult};
use super::verdict::{Cause, Gate, GateWarning};
use crate::io::table::Dataset;
use crate::kinematics::Kinematics;
use crate::method::{DeviceKind, JointStatus, MethodSpec};
use crate::params::amplitudes::amplitudes;
use crate::params::{param_kind, Geometry, ParamKind, ParamSpace, Tolerance};
use crate::robot::Robot;
use crate::rotation::{euler, euler_angles, kabsch};
use crate::sensors::NoiseModel;
use nalgebra::{Matrix3, Vector3};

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

/// Run every gate on a finished calibration.
/// `structural` lists the unknowns the method's table never identifies
/// (the [`super::structural`] stage), which are no reason for distrust.
pub fn check(
    start: &Robot,
    data: &Dataset,
    cal: &Calibration,
    opts: &CalibrationOptions,
    structural: &[String],
) -> Vec<GateWarning> {
    let mut w = Vec::new();
    w.extend(stroke_gate(start, data, &opts.gates));
    w.extend(convergence_gate(cal));
    w.extend(s2_gate(cal, opts));
    w.extend(tolerance_gate(start, cal, opts));
    w.extend(rank_gate(cal, structural));
    w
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
    if !(cal.s2 > max) {
        return None;
    }
    // Far above: a misread file; a little above: the accuracies.
    let gross = cal.s2 > 1e4;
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
        cal.s2.sqrt(),
        sigma_advice(&cal.method, &noise).join("; ")
    )];
    advice.push(format!("--max-s2 changes the threshold ({max})"));
    Some(GateWarning {
        gate: Gate::ResidualsAboveNoise,
        message: format!(
            "s^2 = {:.4e}: the residuals are {:.3} times the noise model's standard deviations (threshold s^2 <= {max})",
            cal.s2,
            cal.s2.sqrt()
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

/// A change counts only beyond this many standard deviations.
pub const SIGNIFICANT: f64 = 3.0;

/// The calibrated geometry moved rigidly onto the start's: the base-side
/// parameters (`a_i`, `ra_i`) by the best rigid fit of the `a_i`, the
/// platform-side ones (`b_i`, target points) by that of the `b_i`. What is
/// left is the change of shape the design tolerances are about; the frame
/// convention (gauge) moves every joint rigidly, by as much as several
/// millimetres far from the joints that fix it.
pub fn aligned(start: &Geometry, cal: &Geometry) -> Geometry {
    let fit = |f: fn(&crate::params::Leg) -> Vector3<f64>| {
        let from: Vec<Vector3<f64>> = cal.legs.iter().map(f).collect();
        let to: Vec<Vector3<f64>> = start.legs.iter().map(f).collect();
        kabsch(&from, &to).unwrap_or((Matrix3::identity(), Vector3::zeros()))
    };
    let (ra, ta) = fit(|l| l.a);
    let (rb, tb) = fit(|l| l.b);
    let mut g = cal.clone();
    for leg in g.legs.iter_mut() {
        leg.a = ra * leg.a + ta;
        leg.ra = euler_angles(&(ra * euler(&leg.ra)));
        leg.b = rb * leg.b + tb;
    }
    for t in g.target.points.iter_mut() {
        *t = rb * *t + tb;
    }
    g
}

fn tolerance_gate(
    start: &Robot,
    cal: &Calibration,
    opts: &CalibrationOptions,
) -> Option<GateWarning> {
    let tol = tolerances(start, opts);
    let k = opts.gates.max_change;
    let base = start.geometry.to_vector();
    let shape = aligned(&start.geometry, &cal.robot.geometry).to_vector();
    let mut far: Vec<(f64, &ParameterResult, f64)> = Vec::new();
    for (i, p) in cal.parameters.iter().enumerate() {
        let Some(t) = tol.get(i).copied().flatten() else {
            continue;
        };
        let f = crate::params::param_unit(i).to_file();
        let t_file = t * f;
        let change = (shape[i] - base[i]).abs() * f;
        // Beyond the tolerance, and beyond what the data's noise allows
        // (the noise model's standard deviation, not scaled by s^2, which a
        // misread file inflates).
        let sigma = p.std_model.unwrap_or(p.std);
        if p.identified() && change > k * t_file && change > SIGNIFICANT * sigma {
            far.push((change / t_file, p, t_file));
        }
    }
    if far.is_empty() {
        return None;
    }
    far.sort_by(|a, b| b.0.total_cmp(&a.0));
    let list: Vec<String> = far
        .iter()
        .take(5)
        .map(|(ratio, p, t)| {
            format!(
                "{} by {:.4} {} (tolerance {} {})",
                p.name,
                ratio * t,
                p.unit,
                t,
                p.unit
            )
        })
        .collect();
    Some(GateWarning {
        gate: Gate::BeyondTolerance,
        message: format!(
            "{} parameter{} moved more than {k} times {} design tolerance (and more than {SIGNIFICANT} standard deviations; joints compared after the best rigid fit of the base and platform): {}{}",
            far.len(),
            if far.len() == 1 { "" } else { "s" },
            if far.len() == 1 { "its" } else { "their" },
            list.join(", "),
            if far.len() > 5 { ", ..." } else { "" }
        ),
        likely_causes: vec![
            Cause::Units,
            Cause::ColumnOrder,
            Cause::StartRobot,
            Cause::Data,
        ],
        advice: vec!["if the change is real, give the parameter's tolerance in the robot file's [tolerance] table".into()],
    })
}

/// At the start robot, the configurations with a leg outside its stroke
/// (by more than a tenth of the stroke), judged from the device pose and
/// from the leg readings.
fn stroke_gate(start: &Robot, data: &Dataset, g: &GateOptions) -> Option<GateWarning> {
    let kin = Kinematics::new(start);
    let s = start.limits.stroke;
    let margin = 0.1 * (s[1] - s[0]);
    let outside = |q: f64| !(q >= s[0] - margin && q <= s[1] + margin);
    let n = data.len();
    let chunks = crate::parallel::chunks(n, 8192);
    let counts = crate::parallel::map_chunks(&chunks, |range| {
        let mut c = [0usize; 3];
        for k in range {
            let pose_out = data.device.as_ref().is_some_and(|d| {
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

/// Unknowns held because this data cannot identify them, beyond those the
/// method's table never identifies (which the report lists with their
/// reasons, and which are no reason for distrust).
fn rank_gate(cal: &Calibration, own: &[String]) -> Option<GateWarning> {
    if cal.start_dependent.is_empty() {
        return None;
    }
    let names: Vec<&str> = cal
        .start_dependent
        .iter()
        .map(|d| cal.coordinates[d.coordinate].as_str())
        .filter(|n| !own.iter().any(|o| o == n))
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
