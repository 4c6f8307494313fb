//! The robot file (`format = "hexcal-robot/1"`, TOML; documented in
//! `docs/formats.md`): reading with line-precise errors, and writing.

use super::{Checker, FileError};
use crate::params::{Geometry, Leg, ParamSet, ParamSpace, Target, Tolerance, MAX_POINTS};
use crate::robot::{CalibrationSetup, Limits, Robot, SensorMaps, Workspace};
use nalgebra::Vector3;
use serde::Deserialize;
use std::fmt::Write as _;
use std::path::Path;
use toml::Spanned;

/// The format tag every robot file starts with.
pub const FORMAT: &str = "hexcal-robot/1";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    format: Spanned<String>,
    name: String,
    leg: Spanned<Vec<Spanned<RawLeg>>>,
    target: Option<RawTarget>,
    limits: RawLimits,
    workspace: RawWorkspace,
    prior: RawPriors,
    bounds: RawBounds,
    tolerance: RawPriors,
    calibration: Option<RawCalibration>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCalibration {
    method: String,
    data: String,
    targets_identified: bool,
    verdict: Option<toml::Spanned<String>>,
    exit_status: Option<i32>,
    #[serde(default)]
    gates: Vec<String>,
    run_id: Option<String>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawTolerance {
    Number(f64),
    Text(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLeg {
    a: Spanned<[f64; 3]>,
    ra: Spanned<[f64; 3]>,
    b: Spanned<[f64; 3]>,
    l: Spanned<f64>,
    gain: Option<Spanned<f64>>,
    theta1: Spanned<f64>,
    theta2: Spanned<f64>,
    beta: Spanned<f64>,
    d: Spanned<f64>,
    poly_l: Option<Spanned<Vec<f64>>>,
    poly_phi1: Option<Spanned<Vec<f64>>>,
    poly_phi2: Option<Spanned<Vec<f64>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTarget {
    a0: Option<Spanned<[f64; 3]>>,
    ra0: Option<Spanned<[f64; 3]>>,
    b0: Option<Spanned<[f64; 3]>>,
    rb0: Option<Spanned<[f64; 3]>>,
    points: Option<Spanned<Vec<[f64; 3]>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimits {
    stroke: Spanned<[f64; 2]>,
    ujoint: Spanned<f64>,
    sjoint: Spanned<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorkspace {
    home: Spanned<[f64; 6]>,
    x: Spanned<[f64; 2]>,
    y: Spanned<[f64; 2]>,
    z: Spanned<[f64; 2]>,
    rz: Spanned<[f64; 2]>,
    ry: Spanned<[f64; 2]>,
    rx: Spanned<[f64; 2]>,
}

fn vec3(v: [f64; 3]) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

fn rad3(v: [f64; 3]) -> Vector3<f64> {
    vec3(v).map(f64::to_radians)
}

type RawPriors = Option<std::collections::BTreeMap<String, Spanned<RawTolerance>>>;
type RawBounds = Option<std::collections::BTreeMap<String, Spanned<[f64; 2]>>>;

/// Priors and bounds, in the order of their (sorted) keys.
pub type PriorsAndBounds = (Vec<(ParamSet, Tolerance)>, Vec<(ParamSet, [f64; 2])>);

/// A key of `[prior]` or `[bounds]` as a parameter set of `space`.
fn key_set(
    ck: &Checker,
    table: &str,
    pat: &str,
    at: usize,
    space: &ParamSpace,
) -> Result<ParamSet, FileError> {
    let set = ParamSet::parse([pat]).map_err(|e| ck.at(at, format!("[{table}]: {e}")))?;
    set.resolve(space)
        .map_err(|e| ck.at(at, format!("[{table}]: {e}")))?;
    Ok(set)
}

/// A `[prior]` or `[tolerance]` table: parameter sets and tolerances.
fn convert_tolerances(
    ck: &Checker,
    table: &str,
    raw: &RawPriors,
    space: &ParamSpace,
) -> Result<Vec<(ParamSet, Tolerance)>, FileError> {
    let mut priors = Vec::new();
    for (pat, v) in raw.iter().flatten() {
        let set = key_set(ck, table, pat, v.span().start, space)?;
        let bad = || {
            ck.at(v.span().start, format!("[{table}] '{pat}': expected a positive tolerance in the parameter's unit (2.0) or a percentage (\"10%\")"))
        };
        let tol = match v.get_ref() {
            RawTolerance::Number(x) if *x > 0.0 && x.is_finite() => Tolerance::Absolute(*x),
            RawTolerance::Text(t) => match t
                .trim()
                .strip_suffix('%')
                .and_then(|p| p.trim().parse::<f64>().ok())
            {
                Some(p) if p > 0.0 && p.is_finite() => Tolerance::Relative(p / 100.0),
                _ => return Err(bad()),
            },
            _ => return Err(bad()),
        };
        priors.push((set, tol));
    }
    Ok(priors)
}

fn convert_priors(
    ck: &Checker,
    prior: &RawPriors,
    bounds: &RawBounds,
    space: &ParamSpace,
) -> Result<PriorsAndBounds, FileError> {
    let priors = convert_tolerances(ck, "prior", prior, space)?;
    let mut out_bounds = Vec::new();
    for (pat, v) in bounds.iter().flatten() {
        let set = key_set(ck, "bounds", pat, v.span().start, space)?;
        out_bounds.push((set, ck.range(&format!("bounds.{pat}"), v)?));
    }
    Ok((priors, out_bounds))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPriorFile {
    prior: RawPriors,
    bounds: RawBounds,
}

/// Read a prior file (`--prior FILE`): `[prior]` and `[bounds]` tables as in
/// the robot file, for a robot with parameters `space`.
pub fn read_priors(path: &Path, space: &ParamSpace) -> Result<PriorsAndBounds, FileError> {
    let label = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Read {
        path: label.clone(),
        source,
    })?;
    let ck = Checker {
        path: &label,
        text: &text,
    };
    let raw: RawPriorFile = ck.parse()?;
    convert_priors(&ck, &raw.prior, &raw.bounds, space)
}

/// Read a robot file from disk.
pub fn read_robot(path: &Path) -> Result<Robot, FileError> {
    let label = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Read {
        path: label.clone(),
        source,
    })?;
    parse_robot(&text, &label)
}

/// Parse the text of a robot file; `path` labels the errors.
pub fn parse_robot(text: &str, path: &str) -> Result<Robot, FileError> {
    let ck = Checker { path, text };
    let raw: RawRobot = ck.parse()?;
    ck.format_tag(&raw.format, FORMAT)?;
    let legs_raw = raw.leg.get_ref();
    if legs_raw.len() != 6 {
        return Err(ck.at(
            raw.leg.span().start,
            format!(
                "expected exactly six [[leg]] tables (legs 1..6 in order), found {}",
                legs_raw.len()
            ),
        ));
    }
    let mut legs = Vec::with_capacity(6);
    let mut sensors: [SensorMaps; 6] = Default::default();
    for (i, sl) in legs_raw.iter().enumerate() {
        let (leg, maps) = convert_leg(&ck, i + 1, sl)?;
        legs.push(leg);
        sensors[i] = maps;
    }
    let target = match &raw.target {
        Some(t) => convert_target(&ck, t)?,
        None => Target::default(),
    };
    let limits = convert_limits(&ck, &raw.limits)?;
    let workspace = convert_workspace(&ck, &raw.workspace)?;
    let legs: [Leg; 6] = legs.try_into().expect("six legs checked above");
    let geometry = Geometry { legs, target };
    if let Err(why) = crate::params::degenerate(&geometry) {
        let points = raw.target.as_ref().and_then(|t| t.points.as_ref());
        let (at, place) = match (&why, points) {
            (crate::params::GeometryError::CoincidentPoints { .. }, Some(p)) => {
                (p.span().start, "[target] points")
            }
            _ => (raw.leg.span().start, "[[leg]] tables"),
        };
        return Err(ck.at(at, format!("{place}: {why}")));
    }
    let (priors, bounds) = convert_priors(&ck, &raw.prior, &raw.bounds, &geometry.space())?;
    let tolerances = convert_tolerances(&ck, "tolerance", &raw.tolerance, &geometry.space())?;
    let robot = Robot {
        name: raw.name,
        geometry,
        limits,
        workspace,
        setup: CalibrationSetup {
            priors,
            bounds,
            tolerances,
            sensors,
        },
        calibration: raw
            .calibration
            .map(|c| convert_calibration(&ck, c))
            .transpose()?,
    };
    let faults = crate::kinematics::design_check::design_faults(&robot);
    if !faults.is_empty() {
        let list: Vec<String> = faults.iter().map(|f| f.to_string()).collect();
        return Err(FileError::Content {
            path: path.to_string(),
            message: format!("the design cannot work: {}", list.join("; ")),
        });
    }
    Ok(robot)
}

/// The `[calibration]` table; `verdict` is `trusted` or `untrusted`.
fn convert_calibration(
    ck: &Checker,
    c: RawCalibration,
) -> Result<crate::robot::CalibrationRecord, FileError> {
    if let Some(v) = &c.verdict {
        if !matches!(v.get_ref().as_str(), "trusted" | "untrusted") {
            return Err(ck.at(
                v.span().start,
                format!(
                    "[calibration] verdict: expected \"trusted\" or \"untrusted\", found {:?}",
                    v.get_ref()
                ),
            ));
        }
    }
    Ok(crate::robot::CalibrationRecord {
        method: c.method,
        data: c.data,
        targets_identified: c.targets_identified,
        verdict: c.verdict.map(|v| v.into_inner()),
        exit_status: c.exit_status,
        gates: c.gates,
        run_id: c.run_id,
    })
}

/// One `[[leg]]` table: the leg's parameters and its sensor maps.
fn convert_leg(
    ck: &Checker,
    n: usize,
    sl: &Spanned<RawLeg>,
) -> Result<(Leg, SensorMaps), FileError> {
    let rl = sl.get_ref();
    let key = |k: &str| format!("leg {n}: {k}");
    let gain = match &rl.gain {
        Some(g) => ck.scalar(&key("gain"), g)?,
        None => 1.0,
    };
    if gain == 0.0 {
        return Err(ck.at(
            rl.gain.as_ref().map_or(sl.span().start, |g| g.span().start),
            format!("key 'leg {n}: gain': expected a non-zero gain"),
        ));
    }
    let poly = |k: &str, v: &Option<Spanned<Vec<f64>>>| -> Result<Vec<f64>, FileError> {
        let Some(v) = v else { return Ok(Vec::new()) };
        let c = v.get_ref();
        if c.len() < 2 || c.len() > 10 || c.iter().any(|x| !x.is_finite()) {
            return Err(ck.at(v.span().start, format!("key 'leg {n}: {k}': expected 2 to 10 finite polynomial coefficients [c0, c1, ...]")));
        }
        Ok(c.clone())
    };
    let maps = SensorMaps {
        leg: poly("poly_l", &rl.poly_l)?,
        phi1: poly("poly_phi1", &rl.poly_phi1)?,
        phi2: poly("poly_phi2", &rl.poly_phi2)?,
    };
    let leg = Leg {
        a: vec3(ck.finite(&key("a"), &rl.a)?),
        ra: rad3(ck.finite(&key("ra"), &rl.ra)?),
        b: vec3(ck.finite(&key("b"), &rl.b)?),
        l: ck.scalar(&key("l"), &rl.l)?,
        gain,
        theta1: ck.scalar(&key("theta1"), &rl.theta1)?.to_radians(),
        theta2: ck.scalar(&key("theta2"), &rl.theta2)?.to_radians(),
        beta: ck.scalar(&key("beta"), &rl.beta)?.to_radians(),
        d: ck.scalar(&key("d"), &rl.d)?,
    };
    Ok((leg, maps))
}

/// The `[target]` table (each key defaults to zero / identity / no points).
fn convert_target(ck: &Checker, t: &RawTarget) -> Result<Target, FileError> {
    let mut target = Target::default();
    if let Some(v) = &t.a0 {
        target.a0 = vec3(ck.finite("target.a0", v)?);
    }
    if let Some(v) = &t.ra0 {
        target.ra0 = rad3(ck.finite("target.ra0", v)?);
    }
    if let Some(v) = &t.b0 {
        target.b0 = vec3(ck.finite("target.b0", v)?);
    }
    if let Some(v) = &t.rb0 {
        target.rb0 = rad3(ck.finite("target.rb0", v)?);
    }
    if let Some(v) = &t.points {
        target.points = target_points(ck, v)?;
    }
    Ok(target)
}

fn convert_limits(ck: &Checker, lim: &RawLimits) -> Result<Limits, FileError> {
    let stroke = ck.range("limits.stroke", &lim.stroke)?;
    let angle_limit = |key: &str, v: &Spanned<f64>| -> Result<f64, FileError> {
        let x = ck.scalar(key, v)?;
        if !(x > 0.0 && x <= 90.0) {
            return Err(ck.at(
                v.span().start,
                format!("key '{key}': expected an angle in (0, 90] deg, found {x}"),
            ));
        }
        Ok(x.to_radians())
    };
    Ok(Limits {
        stroke,
        ujoint: angle_limit("limits.ujoint", &lim.ujoint)?,
        sjoint: angle_limit("limits.sjoint", &lim.sjoint)?,
    })
}

fn convert_workspace(ck: &Checker, ws: &RawWorkspace) -> Result<Workspace, FileError> {
    let home = ck.finite("workspace.home", &ws.home)?;
    let deg2 = |r: [f64; 2]| [r[0].to_radians(), r[1].to_radians()];
    Ok(Workspace {
        home_p: Vector3::new(home[0], home[1], home[2]),
        home_angles: Vector3::new(home[3], home[4], home[5]).map(f64::to_radians),
        xyz: [
            ck.range("workspace.x", &ws.x)?,
            ck.range("workspace.y", &ws.y)?,
            ck.range("workspace.z", &ws.z)?,
        ],
        angles: [
            deg2(ck.range("workspace.rz", &ws.rz)?),
            deg2(ck.range("workspace.ry", &ws.ry)?),
            deg2(ck.range("workspace.rx", &ws.rx)?),
        ],
    })
}

/// The `[target] points` list: finite coordinates, at most [`MAX_POINTS`].
fn target_points(ck: &Checker, v: &Spanned<Vec<[f64; 3]>>) -> Result<Vec<Vector3<f64>>, FileError> {
    let pts = v.get_ref();
    if pts.len() > MAX_POINTS {
        return Err(ck.at(
            v.span().start,
            format!(
                "key 'target.points': at most {MAX_POINTS} points, found {}",
                pts.len()
            ),
        ));
    }
    if let Some(x) = pts.iter().flatten().find(|x| !x.is_finite()) {
        return Err(ck.at(
            v.span().start,
            format!("key 'target.points': expected finite numbers, found {x}"),
        ));
    }
    Ok(pts.iter().map(|p| vec3(*p)).collect())
}

fn num(x: f64) -> String {
    // Debug formatting is the shortest text that reads back to the same f64.
    let x = if x == 0.0 { 0.0 } else { x }; // no "-0.0"
    format!("{x:?}")
}

fn arr(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|&x| num(x)).collect();
    format!("[{}]", items.join(", "))
}

fn deg3(v: &Vector3<f64>) -> [f64; 3] {
    [v[0].to_degrees(), v[1].to_degrees(), v[2].to_degrees()]
}

/// The text of a robot file for `robot` (full precision: reading it back
/// gives the same numbers to the last bit in mm, to 1 ulp in angles).
pub fn robot_to_toml(robot: &Robot) -> String {
    let mut s = String::new();
    let g = &robot.geometry;
    let _ = writeln!(s, "format = \"{FORMAT}\"");
    let _ = writeln!(s, "name = {}", toml_string(&robot.name));
    for (i, leg) in g.legs.iter().enumerate() {
        let _ = writeln!(s, "\n[[leg]]");
        let _ = writeln!(s, "a = {}", arr(leg.a.as_slice()));
        let _ = writeln!(s, "ra = {}", arr(&deg3(&leg.ra)));
        let _ = writeln!(s, "b = {}", arr(leg.b.as_slice()));
        let _ = writeln!(s, "l = {}", num(leg.l));
        let _ = writeln!(s, "gain = {}", num(leg.gain));
        let _ = writeln!(s, "theta1 = {}", num(leg.theta1.to_degrees()));
        let _ = writeln!(s, "theta2 = {}", num(leg.theta2.to_degrees()));
        let _ = writeln!(s, "beta = {}", num(leg.beta.to_degrees()));
        let _ = writeln!(s, "d = {}", num(leg.d));
        let maps = &robot.setup.sensors[i];
        for (k, c) in [
            ("poly_l", &maps.leg),
            ("poly_phi1", &maps.phi1),
            ("poly_phi2", &maps.phi2),
        ] {
            if !c.is_empty() {
                let _ = writeln!(s, "{k} = {}", arr(c));
            }
        }
    }
    let t = &g.target;
    let _ = writeln!(s, "\n[target]");
    let _ = writeln!(s, "a0 = {}", arr(t.a0.as_slice()));
    let _ = writeln!(s, "ra0 = {}", arr(&deg3(&t.ra0)));
    let _ = writeln!(s, "b0 = {}", arr(t.b0.as_slice()));
    let _ = writeln!(s, "rb0 = {}", arr(&deg3(&t.rb0)));
    if !t.points.is_empty() {
        let pts: Vec<String> = t.points.iter().map(|p| arr(p.as_slice())).collect();
        let _ = writeln!(s, "points = [{}]", pts.join(", "));
    }
    let l = &robot.limits;
    let _ = writeln!(s, "\n[limits]");
    let _ = writeln!(s, "stroke = {}", arr(&l.stroke));
    let _ = writeln!(s, "ujoint = {}", num(l.ujoint.to_degrees()));
    let _ = writeln!(s, "sjoint = {}", num(l.sjoint.to_degrees()));
    let w = &robot.workspace;
    let _ = writeln!(s, "\n[workspace]");
    let h = deg3(&w.home_angles);
    let _ = writeln!(
        s,
        "home = {}",
        arr(&[w.home_p[0], w.home_p[1], w.home_p[2], h[0], h[1], h[2]])
    );
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(s, "{name} = {}", arr(&w.xyz[k]));
    }
    for (k, name) in ["rz", "ry", "rx"].iter().enumerate() {
        let r = w.angles[k];
        let _ = writeln!(
            s,
            "{name} = {}",
            arr(&[r[0].to_degrees(), r[1].to_degrees()])
        );
    }
    if let Some(c) = &robot.calibration {
        let _ = writeln!(s, "\n[calibration]");
        let _ = writeln!(s, "method = {}", toml_string(&c.method));
        let _ = writeln!(s, "data = {}", toml_string(&c.data));
        let _ = writeln!(s, "targets_identified = {}", c.targets_identified);
        if let Some(v) = &c.verdict {
            let _ = writeln!(s, "verdict = {}", toml_string(v));
        }
        if let Some(e) = c.exit_status {
            let _ = writeln!(s, "exit_status = {e}");
        }
        if c.verdict.is_some() {
            let g: Vec<String> = c.gates.iter().map(|g| toml_string(g)).collect();
            let _ = writeln!(s, "gates = [{}]", g.join(", "));
        }
        if let Some(r) = &c.run_id {
            let _ = writeln!(s, "run_id = {}", toml_string(r));
        }
    }
    let setup = &robot.setup;
    write_tolerances(&mut s, "prior", &setup.priors);
    write_tolerances(&mut s, "tolerance", &setup.tolerances);
    if !setup.bounds.is_empty() {
        let _ = writeln!(s, "\n[bounds]");
        for (set, b) in &setup.bounds {
            let _ = writeln!(s, "{} = {}", toml_string(&set.describe().join(",")), arr(b));
        }
    }
    s
}

/// A `[prior]` or `[tolerance]` table (nothing when empty).
fn write_tolerances(s: &mut String, table: &str, list: &[(ParamSet, Tolerance)]) {
    if list.is_empty() {
        return;
    }
    let _ = writeln!(s, "\n[{table}]");
    for (set, t) in list {
        let pat = toml_string(&set.describe().join(","));
        match t {
            Tolerance::Absolute(x) => {
                let _ = writeln!(s, "{pat} = {}", num(*x));
            }
            Tolerance::Relative(r) => {
                let _ = writeln!(s, "{pat} = \"{}%\"", r * 100.0);
            }
        }
    }
}

fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::example_robot;

    #[test]
    fn round_trip_example() {
        let r = example_robot();
        let text = robot_to_toml(&r);
        let back = parse_robot(&text, "x.toml").unwrap();
        let (a, b) = (r.geometry.to_vector(), back.geometry.to_vector());
        for k in 0..a.len() {
            assert!((a[k] - b[k]).abs() <= 1e-15 * a[k].abs().max(1.0), "{k}");
        }
        assert_eq!(back.name, r.name);
    }
}
