//! The trust catalogue: exit 0 means "you can trust this". Plausible input
//! mistakes on M-I, M-II, M-III and a three-reflector method never give a
//! trusted verdict, and clean simulated runs on four geometries always do.
//! Where two mistakes look alike (a mirrored device and legs in mirror
//! order on a design with mirror symmetry) either name is accepted.

use crate::common;
use hexcal::calib::verdict::Gate;
use hexcal::calib::{
    calibrate, CalibrationOptions, DeviceKind, JointStatus, Method, MethodSpec, Verdict,
};
use hexcal::generate::{self, Design, JointAngles, LegZero};
use hexcal::kinematics::Kinematics;
use hexcal::params::Target;
use hexcal::robot::{example_robot, Pose, Robot};
use hexcal::rotation::{euler, euler_angles};
use hexcal::sim::{self, NoiseModel, Sample};
use nalgebra::{Matrix3, Vector3};

/// The four set-ups of the catalogue.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Setup {
    M1,
    M2,
    M3,
    Points,
}

const SETUPS: [Setup; 4] = [Setup::M1, Setup::M2, Setup::M3, Setup::Points];

fn options(s: Setup) -> CalibrationOptions {
    match s {
        Setup::M1 => CalibrationOptions::new(Method::M1),
        Setup::M2 => CalibrationOptions::new(Method::M2),
        Setup::M3 => CalibrationOptions::new(Method::M3),
        Setup::Points => {
            use JointStatus::*;
            let mut o = CalibrationOptions::for_spec(
                MethodSpec {
                    name: "three reflectors".into(),
                    device: DeviceKind::Points,
                    joints: [[Free, Free, Measured]; 6],
                    builtin: None,
                }
                .recognised(),
            );
            // The catalogue's data have the paper's noise (`samples`),
            // points at 5 um: weighted by it, not by the laser-tracker
            // default of a points device.
            o.weights = Some(NoiseModel::paper());
            o
        }
    }
}

/// Three reflectors on the platform, scaled to its size.
fn reflectors(r: &mut Robot) {
    let s = r.geometry.legs.iter().map(|l| l.b.norm()).sum::<f64>() / 6.0 / 250.0;
    r.geometry.target.points = vec![
        Vector3::new(150.0, 20.0, 40.0) * s,
        Vector3::new(-90.0, 120.0, 35.0) * s,
        Vector3::new(-60.0, -140.0, 50.0) * s,
    ];
}

fn design(name: &str, radii: [f64; 2], halves: [f64; 3], home: f64, stroke: [f64; 2]) -> Design {
    Design {
        name: name.into(),
        base_radius: radii[0],
        platform_radius: radii[1],
        angles: JointAngles::Pairs {
            first: halves[0],
            base_half: halves[1],
            platform_half: halves[2],
        },
        home_height: home,
        stroke,
        ..generate::example_design()
    }
}

/// The four geometries: the example robot, a non-planar one, a large
/// machine with gains of 2, and a Jugglebot-like design with gains near
/// 72 and zero readings at home.
fn geometries() -> Vec<Robot> {
    let big = Design {
        gains: [2.0; 6],
        xyz: [[-150.0, 150.0], [-150.0, 150.0], [-120.0, 120.0]],
        target: Target {
            a0: Vector3::new(60.0, -40.0, 25.0),
            ..Target::default()
        },
        ..design(
            "large",
            [1200.0, 700.0],
            [0.0, 8.0, 52.0],
            1500.0,
            [1379.0, 2154.8],
        )
    };
    let juggle = Design {
        gains: [75.69212, 71.19667, 72.34184, 70.80093, 70.62112, 71.26226],
        zero: LegZero::Home,
        xyz: [[-50.0, 50.0], [-50.0, 50.0], [0.0, 250.0]],
        ..design(
            "jugglebot-like",
            [410.0, 219.075],
            [210.0, 10.0, 55.6987777],
            565.0,
            [640.0, 1000.0],
        )
    };
    let mut v = vec![
        example_robot(),
        common::other_robot(),
        generate::robot(&big).unwrap(),
        generate::robot(&juggle).unwrap(),
    ];
    v.iter_mut().for_each(reflectors);
    v
}

/// Simulated samples of `truth` at `n` random reachable poses.
fn samples(truth: &Robot, n: usize, seed: u64) -> Vec<Sample> {
    let kin = Kinematics::new(truth);
    let poses = common::poses(truth, n, seed);
    let mut rng = sim::rng(seed + 1);
    poses
        .iter()
        .map(|p| sim::simulate_pose(&kin, p, &NoiseModel::paper(), &mut rng).unwrap())
        .collect()
}

/// The verdict and the failed gates (`None`: refused with an error, which
/// is no confident answer either).
fn verdict(nominal: &Robot, s: &[Sample], o: &CalibrationOptions) -> (Verdict, Option<Vec<Gate>>) {
    match calibrate(nominal, &sim::dataset(s, "<catalogue>"), o) {
        Ok(c) => (
            c.verdict(),
            Some(c.warnings.iter().map(|w| w.gate).collect()),
        ),
        Err(_) => (Verdict::Untrusted, None),
    }
}

/// A mistake: its name, the set-ups it applies to, what it does to the
/// samples, and the options it needs.
struct Mistake {
    name: &'static str,
    setups: &'static [Setup],
    apply: fn(&mut Vec<Sample>),
    free_gains: bool,
}

const DEVICE: &[Setup] = &[Setup::M1, Setup::M3, Setup::Points];
const POSE_DEVICE: &[Setup] = &[Setup::M1, Setup::M3];
const ENCODERS: &[Setup] = &[Setup::M2, Setup::M3];
const ALL: &[Setup] = &SETUPS;

fn mirror_matrix(axis: usize) -> Matrix3<f64> {
    let mut d = Vector3::new(1.0, 1.0, 1.0);
    d[axis] = -1.0;
    Matrix3::from_diagonal(&d)
}

fn mirror(s: &mut [Sample], axis: usize) {
    let m = mirror_matrix(axis);
    for x in s {
        x.device = Pose {
            r: m * x.device.r * m,
            p: m * x.device.p,
        };
        x.points.iter_mut().for_each(|p| *p = m * *p);
    }
}

fn permute(s: &mut [Sample], order: [usize; 6]) {
    for x in s {
        let r = x.readings;
        for (i, o) in order.iter().enumerate() {
            x.readings.legs[i] = r.legs[o - 1];
            x.readings.phi[i] = r.phi[o - 1];
        }
    }
}

fn device_positions(s: &mut [Sample], f: f64) {
    for x in s {
        x.device.p *= f;
        x.points.iter_mut().for_each(|p| *p *= f);
    }
}

fn device_angles(s: &mut [Sample], f: impl Fn(Vector3<f64>) -> Vector3<f64>) {
    for x in s {
        x.device.r = euler(&f(euler_angles(&x.device.r)));
    }
}

fn legs(s: &mut [Sample], f: impl Fn(usize, f64) -> f64) {
    for x in s {
        for i in 0..6 {
            x.readings.legs[i] = f(i, x.readings.legs[i]);
        }
    }
}

fn catalogue() -> Vec<Mistake> {
    fn m(name: &'static str, setups: &'static [Setup], apply: fn(&mut Vec<Sample>)) -> Mistake {
        Mistake {
            name,
            setups,
            apply,
            free_gains: false,
        }
    }
    vec![
        m("device mirrored in y", DEVICE, |s| mirror(s, 1)),
        m("device mirrored in x", DEVICE, |s| mirror(s, 0)),
        m("device mirrored in z", DEVICE, |s| mirror(s, 2)),
        m("legs in cyclic order 3,4,5,6,1,2", DEVICE, |s| {
            permute(s, [3, 4, 5, 6, 1, 2])
        }),
        m("legs in cyclic order 5,6,1,2,3,4", DEVICE, |s| {
            permute(s, [5, 6, 1, 2, 3, 4])
        }),
        // M-II has no frame outside the robot: legs relabelled by a symmetry
        // of the design (cyclic, or mirror orders on a mirror-symmetric one)
        // give the data of the same robot, so it cannot tell them.
        m("legs in mirror order 2,1,6,5,4,3", DEVICE, |s| {
            permute(s, [2, 1, 6, 5, 4, 3])
        }),
        m("legs 2 and 3 swapped", ALL, |s| {
            permute(s, [1, 3, 2, 4, 5, 6])
        }),
        m("legs 1 and 4 swapped", ALL, |s| {
            permute(s, [4, 2, 3, 1, 5, 6])
        }),
        m("legs in reverse order", DEVICE, |s| {
            permute(s, [6, 5, 4, 3, 2, 1])
        }),
        m("device in metres read as mm", DEVICE, |s| {
            device_positions(s, 1e-3)
        }),
        m("device in cm read as mm", DEVICE, |s| {
            device_positions(s, 0.1)
        }),
        m(
            "device angles in radians read as degrees",
            POSE_DEVICE,
            |s| device_angles(s, |a| a.map(f64::to_radians)),
        ),
        m("device Euler angles in reverse order", POSE_DEVICE, |s| {
            device_angles(s, |a| Vector3::new(a.z, a.y, a.x))
        }),
        m("device x and y columns swapped", DEVICE, |s| {
            for x in s {
                x.device.p = Vector3::new(x.device.p.y, x.device.p.x, x.device.p.z);
                x.points
                    .iter_mut()
                    .for_each(|p| *p = Vector3::new(p.y, p.x, p.z));
            }
        }),
        m("legs in cm read as mm", ALL, |s| legs(s, |_, l| 0.1 * l)),
        m("leg 3 with its sign reversed", ALL, |s| {
            legs(s, |i, l| if i == 2 { -l } else { l })
        }),
        m("encoders in radians read as degrees", ENCODERS, |s| {
            for x in s {
                for p in x.readings.phi.iter_mut() {
                    *p = [p[0].to_radians(), p[1].to_radians()];
                }
            }
        }),
        m("encoders of legs 1 and 2 swapped", ENCODERS, |s| {
            for x in s {
                x.readings.phi.swap(0, 1);
            }
        }),
        m("eight rows pasted twice", ALL, |s| {
            let copy: Vec<Sample> = s[..8].to_vec();
            s.extend(copy);
        }),
        m(
            "two rows mis-joined (legs of one pose, device of another)",
            DEVICE,
            |s| {
                let (a, b) = (s[20].clone(), s[25].clone());
                s[5].device = a.device;
                s[5].points = a.points;
                s[12].device = b.device;
                s[12].points = b.points;
            },
        ),
        Mistake {
            free_gains: true,
            ..m("legs in inches read as mm, gains free", DEVICE, |s| {
                legs(s, |_, l| l / 25.4)
            })
        },
        Mistake {
            free_gains: true,
            ..m("legs in cm read as mm, gains free", DEVICE, |s| {
                legs(s, |_, l| 0.1 * l)
            })
        },
    ]
}

#[test]
fn no_plausible_mistake_exits_0() {
    let nominal = geometries().remove(0);
    let truth = common::actual(&nominal, 1, &[]);
    let clean = samples(&truth, 30, 2);
    let mut runs = 0;
    let mut missed = Vec::new();
    let kinds = catalogue();
    for k in &kinds {
        for &s in k.setups {
            let mut data = clean.clone();
            (k.apply)(&mut data);
            let mut o = options(s);
            if k.free_gains {
                o.free = hexcal::params::ParamSet::parse(["gain*"]).unwrap();
            }
            let (v, gates) = verdict(&nominal, &data, &o);
            runs += 1;
            if v == Verdict::Trusted {
                missed.push(format!("{} on {s:?}", k.name));
            }
            // Where the fit agrees with the noise (no encoders to contradict
            // the mistake), the signature gate must name it.
            let gates = gates.unwrap_or_default();
            let fits = !gates.is_empty()
                && !gates
                    .iter()
                    .any(|g| matches!(g, Gate::NotConverged | Gate::ResidualsAboveNoise));
            if k.name.starts_with("legs in cyclic") && fits {
                assert!(
                    gates.contains(&Gate::LegPermutation),
                    "{} on {s:?}: {gates:?}",
                    k.name
                );
            }
            if (k.name.starts_with("device mirrored") || k.name.contains("mirror order")) && fits {
                assert!(
                    gates
                        .iter()
                        .any(|g| matches!(g, Gate::Reflection | Gate::LegPermutation)),
                    "{} on {s:?}: {gates:?}",
                    k.name
                );
            }
        }
    }
    assert_eq!((kinds.len(), runs), (22, 67), "mistakes and runs");
    assert!(
        missed.is_empty(),
        "trusted ({} of {runs}): {missed:?}",
        missed.len()
    );
}

/// A clean run's variant: free gains, leg offsets 10 to 20 mm off the
/// design file, a tracker 2 m away turned 147 deg where the robot file
/// says nothing of it, or one turned upside down (seeds 1, 5 and 3).
fn clean_truth(nominal: &Robot, seed: u64) -> (Robot, Robot, bool) {
    let mut truth = common::actual(nominal, 100 + seed, &[]);
    let t = &mut truth.geometry.target;
    match seed % 4 {
        1 => {
            t.a0 = Vector3::new(2000.0, 300.0, -400.0);
            t.ra0 = Vector3::new(147f64.to_radians(), 0.0, 0.0);
        }
        3 => {
            t.a0 = Vector3::new(-300.0, 200.0, 1800.0);
            t.ra0 = Vector3::new(37f64.to_radians(), 0.0, 180f64.to_radians());
        }
        _ => {}
    }
    if seed.is_multiple_of(2) {
        for (i, l) in truth.geometry.legs.iter_mut().enumerate() {
            l.l += 10.0 + 2.0 * i as f64;
        }
    }
    (nominal.clone(), truth, seed.is_multiple_of(3))
}

#[test]
fn clean_runs_on_four_geometries_all_exit_0() {
    let mut runs = 0;
    let mut alarms = Vec::new();
    for (g, nominal) in geometries().iter().enumerate() {
        for seed in 0..7u64 {
            let (nominal, truth, free) = clean_truth(nominal, seed);
            let data = samples(&truth, 30, 10 * seed + g as u64);
            for s in SETUPS {
                let mut o = options(s);
                if free && s != Setup::M2 {
                    o.free = hexcal::params::ParamSet::parse(["gain*"]).unwrap();
                }
                let c = calibrate(&nominal, &sim::dataset(&data, "<clean>"), &o).unwrap();
                runs += 1;
                if c.verdict() != Verdict::Trusted || c.lm.iterations > 20 {
                    let gates: Vec<Gate> = c.warnings.iter().map(|w| w.gate).collect();
                    let steps = c.lm.iterations;
                    alarms.push(format!(
                        "geometry {g} seed {seed} {s:?}: {gates:?} in {steps}"
                    ));
                }
            }
        }
    }
    assert_eq!(runs, 112);
    assert!(alarms.is_empty(), "{} of {runs}: {alarms:#?}", alarms.len());
}

/// The clean run that crawls in the documented gauge: the Jugglebot-like
/// design with free gains, M-I, its tracker upside down 1.8 m above it.
/// Finished in the device's gauge it converges within 20 accepted steps
/// to the minimum that Levenberg-Marquardt in the documented gauge alone
/// reaches only after hundreds (662 on this machine), the same to 1e-9
/// of the cost and 1e-3 standard deviations of every unknown.
#[test]
fn a_curved_gauge_valley_is_finished_in_the_device_gauge() {
    use hexcal::calib::{identifiability, lm, registration, setup, structural};
    let (nominal, truth, free) = clean_truth(&geometries()[3], 3);
    assert!(free);
    let data = sim::dataset(&samples(&truth, 30, 33), "<crawl>");
    let mut o = options(Setup::M1);
    o.free = hexcal::params::ParamSet::parse(["gain*"]).unwrap();
    let c = calibrate(&nominal, &data, &o).unwrap();
    assert!(
        c.lm.termination.converged() && c.lm.iterations <= 20,
        "{:?} in {}",
        c.lm.termination,
        c.lm.iterations
    );
    assert_eq!(c.verdict(), Verdict::Trusted, "{:?}", c.warnings);
    // The oracle: the documented gauge alone, with 20,000 trials.
    let (registered, _) = registration::register(&nominal, &data, &o);
    let setup = setup::Setup::new(&registered, &data, &o).unwrap();
    let own = structural::assess(&registered, &o).unwrap_or_default();
    let ident = identifiability::assess(&setup, &own).unwrap();
    let problem = setup.problem(ident.active.clone()).unwrap();
    let long_opts = lm::LmOptions {
        max_iterations: 20_000,
        ..o.lm
    };
    let x0 = nalgebra::DVector::from_vec(ident.start_point(&setup));
    let long = lm::minimize(&problem, x0, &long_opts);
    assert!(
        long.termination.converged() && long.iterations > 200,
        "{:?} in {}",
        long.termination,
        long.iterations
    );
    assert!(
        (c.lm.cost - long.cost).abs() <= 1e-9 * long.cost,
        "{} against {}",
        c.lm.cost,
        long.cost
    );
    let labels = setup.labels();
    let mut compared = 0;
    for (j, &k) in ident.active.iter().enumerate() {
        let Some(p) = c.parameters.iter().find(|p| p.name == labels[k]) else {
            continue;
        };
        let to_file = setup.param.coords[k].to_file;
        let mut d = c.lm.x[j] - long.x[j];
        if to_file != 1.0 {
            d = (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        }
        assert!(
            (d * to_file).abs() <= 1e-3 * p.std,
            "{}: {} against {} (std {})",
            p.name,
            c.lm.x[j],
            long.x[j],
            p.std
        );
        compared += 1;
    }
    // Every named unknown (the gauge directions, such as "a2 along A1A2",
    // are not parameters of their own).
    let named = ident
        .active
        .iter()
        .filter(|&&k| setup.param.coords[k].components.len() == 1)
        .count();
    assert_eq!((compared, named), (42, 42));
}

/// M-I data with configurations 6 and 13 mis-joined: the legs of one pose
/// with the device reading of another.
fn mis_joined() -> (Robot, hexcal::io::table::Dataset) {
    let nominal = example_robot();
    let truth = common::actual(&nominal, 1, &[]);
    let mut s = samples(&truth, 30, 2);
    s[5].device = s[20].device;
    s[12].device = s[25].device;
    (nominal, sim::dataset(&s, "<mis-joined>"))
}

#[test]
fn a_robust_scale_isolates_exactly_the_two_mis_joined_rows() {
    use hexcal::calib::robust::Loss;
    use hexcal::calib::{OutlierPolicy, PoseStatus};
    let (nominal, data) = mis_joined();
    for policy in [
        OutlierPolicy::Reject(3.0),
        OutlierPolicy::Robust(Loss::Cauchy(3.0)),
        OutlierPolicy::Robust(Loss::Huber(3.0)),
    ] {
        let mut o = options(Setup::M1);
        o.outliers = policy;
        let c = calibrate(&nominal, &data, &o).unwrap();
        let low: Vec<usize> = c
            .poses
            .iter()
            .filter(|p| p.weight() < 0.2)
            .map(|p| p.index)
            .collect();
        assert_eq!(low, [6, 13], "{policy:?}");
        let others = c.poses.iter().filter(|p| p.index != 6 && p.index != 13);
        assert!(others.clone().all(|p| p.weight() > 0.5), "{policy:?}");
        if let OutlierPolicy::Reject(_) = policy {
            assert!(
                c.poses
                    .iter()
                    .filter(|p| p.status == PoseStatus::Rejected)
                    .count()
                    == 2
            );
        }
        assert_eq!(
            c.verdict(),
            Verdict::Trusted,
            "{policy:?}: {:?}",
            c.warnings
        );
    }
}

#[test]
fn rejection_stops_at_max_reject_and_says_so() {
    use hexcal::calib::OutlierPolicy;
    let nominal = example_robot();
    let truth = common::actual(&nominal, 1, &[]);
    let mut s = samples(&truth, 30, 2);
    // 9 of 30 configurations (30 %) with the device 0.2 mm off, each in
    // its own direction.
    for k in 0..9 {
        let mut d = Vector3::zeros();
        d[k % 3] = if k % 2 == 0 { 0.2 } else { -0.2 };
        s[3 * k].device.p += d;
    }
    let mut o = options(Setup::M1);
    o.outliers = OutlierPolicy::Reject(3.0);
    let c = calibrate(&nominal, &sim::dataset(&s, "<30 % wrong>"), &o).unwrap();
    assert_eq!(c.reject_limit, Some(6), "0.2 of 30");
    let rejected = c.poses.iter().filter(|p| p.weight() == 0.0).count();
    assert_eq!(rejected, 6);
    assert!(c.warnings.iter().any(|w| w.gate == Gate::TooManyOutliers));
    assert_ne!(c.verdict(), Verdict::Trusted);
}

#[test]
fn noise_free_fits_end_as_zero_residual_within_20_iterations_with_std_0() {
    for (g, nominal) in geometries().iter().enumerate() {
        let truth = common::actual(nominal, 500 + g as u64, &["d*", "beta*"]);
        let data = common::dataset(
            &truth,
            &common::poses(&truth, 30, 501),
            &NoiseModel::none(),
            502,
        );
        for s in SETUPS {
            let c = calibrate(nominal, &data, &options(s)).unwrap();
            let what = format!(
                "geometry {g} {s:?}: {:?} after {}",
                c.lm.termination, c.lm.iterations
            );
            assert!(
                matches!(
                    c.lm.termination,
                    hexcal::calib::lm::Termination::ZeroResidual
                ),
                "{what}"
            );
            assert!(c.lm.iterations <= 20, "{what}");
            assert!(
                c.parameters.iter().all(|p| p.std == 0.0 || !p.identified()),
                "{what}: std not 0"
            );
            assert!(
                c.notes
                    .iter()
                    .any(|n| n.kind == hexcal::calib::NoteKind::NoiseFree),
                "{what}"
            );
        }
    }
}

#[test]
fn m2_with_free_gains_holds_the_scale_it_cannot_see() {
    // M-II has no external length: with every gain free its cost falls
    // towards a robot of size 0. The structural stage holds one gain.
    let nominal = example_robot();
    let truth = common::actual(&nominal, 1, &["gain*"]);
    let data = sim::dataset(&samples(&truth, 30, 2), "<m2>");
    let mut o = options(Setup::M2);
    o.free = hexcal::params::ParamSet::parse(["gain*"]).unwrap();
    let c = calibrate(&nominal, &data, &o).unwrap();
    let gains: Vec<f64> = c
        .parameters
        .iter()
        .filter(|p| p.kind == hexcal::params::ParamKind::Gain)
        .map(|p| p.value)
        .collect();
    assert!(gains.iter().all(|g| (g - 1.0).abs() < 1e-3), "{gains:?}");
    let held: Vec<&hexcal::calib::Note> = c
        .notes
        .iter()
        .filter(|n| n.kind == hexcal::calib::NoteKind::HeldByMethod)
        .collect();
    assert_eq!(held.len(), 1, "{:?}", c.notes);
    assert!(held[0].parameter.as_deref().unwrap().starts_with("gain"));
    assert_eq!(c.verdict(), Verdict::Trusted, "{:?}", c.warnings);
    assert!(c.s2 > 0.5 && c.s2 < 2.0, "s^2 {}", c.s2);
}

/// issue 31's ill-conditioned campaign in `d`: a Jugglebot-like design
/// with three reflectors (`j.toml`, `tracker.toml`), perturb seed 64,
/// poses seed 164, simulate seed 264 (`d.csv`).
fn tracker_campaign(d: &std::path::Path) {
    use crate::common::run::{hexcal, stderr};
    let ok = |args: &[&str]| {
        let o = hexcal(args, d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    };
    ok(&[
        "new-robot",
        "--base-radius",
        "410",
        "--platform-radius",
        "219.075",
        "--base-half-angle",
        "10",
        "--platform-half-angle",
        "55.6987777",
        "--home-height",
        "565",
        "--stroke",
        "640",
        "1000",
        "--first-pair",
        "210",
        "--gain",
        "75.69212",
        "71.19667",
        "72.34184",
        "70.80093",
        "70.62112",
        "71.26226",
        "--zero",
        "home",
        "--x",
        "-50",
        "50",
        "--y",
        "-50",
        "50",
        "--z",
        "0",
        "250",
        "--out",
        "j0.toml",
    ]);
    let text = std::fs::read_to_string(d.join("j0.toml")).unwrap();
    let points = "points = [[131.445, 0, 30], [-65.7225, 113.919, 25], [-65.7225, -113.919, 40]]";
    let text = if text.contains("[target]") {
        text.replacen("[target]", &format!("[target]\n{points}"), 1)
    } else {
        format!("{text}\n[target]\n{points}\n")
    };
    std::fs::write(d.join("j.toml"), text).unwrap();
    std::fs::write(
        d.join("tracker.toml"),
        "format = \"hexcal-method/1\"\nname = \"three reflectors\"\n[device]\nkind = \"points\"\n[joints]\nq1 = \"free\"\nq2 = \"free\"\nq3 = \"measured\"\n",
    )
    .unwrap();
    ok(&[
        "perturb", "--robot", "j.toml", "--seed", "64", "--out", "ja.toml",
    ]);
    ok(&[
        "poses", "--robot", "ja.toml", "--count", "30", "--seed", "164", "--out", "p.csv",
    ]);
    ok(&[
        "simulate",
        "--robot",
        "ja.toml",
        "--poses",
        "p.csv",
        "--seed",
        "264",
        "--method",
        "tracker.toml",
        "--noise",
        "paper",
        "--out",
        "d.csv",
    ]);
}

#[test]
fn the_issues_ill_conditioned_tracker_converges_within_50_iterations() {
    // issue 31's case: a Jugglebot-like design with three reflectors,
    // perturb seed 64, poses seed 164, simulate seed 264; it stopped at 188
    // iterations (MaxIterations), condition number 3.1e5.
    use crate::common::run::{hexcal, stderr, tmpdir};
    let d = tmpdir("tracker");
    tracker_campaign(&d);
    let o = hexcal(
        &[
            "calibrate",
            "--robot",
            "j.toml",
            "--data",
            "d.csv",
            "--method",
            "tracker.toml",
            "--out",
            "c.toml",
            "--report",
            "c.json",
            "--quiet",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("c.json")).unwrap()).unwrap();
    let its = r["iterations"].as_u64().unwrap();
    let cond = r["observability"]["condition_number"].as_f64().unwrap();
    assert!(cond > 1e5, "condition number {cond:e}");
    assert!(
        r["converged"].as_bool().unwrap() && its <= 50,
        "{} after {its}",
        r["termination"]
    );
}

/// A workspace a fifth of the example robot's, its tracker 2 m away
/// turned 147 deg: the rank analysis holds `a0.z` (tied to the leg
/// offsets), so the device's gauge cannot simply swap the frame for the
/// gauge joints. It holds the whole frame, drops what its own rank
/// analysis finds dependent, and the polish in the documented gauge
/// converges: a reported rank deficiency (exit 4) instead of a solve
/// that stops after 200 trials.
#[test]
fn a_partly_held_device_frame_still_converges_through_the_device_gauge() {
    let (nominal, mut truth, free) = clean_truth(&geometries()[0], 1);
    assert!(!free);
    let w = &mut truth.workspace;
    for r in w.xyz.iter_mut().chain(w.angles.iter_mut()) {
        *r = [r[0] * 0.2, r[1] * 0.2];
    }
    let data = sim::dataset(&samples(&truth, 30, 10), "<small>");
    let c = calibrate(&nominal, &data, &options(Setup::M1)).unwrap();
    let held: Vec<&str> = c
        .parameters
        .iter()
        .filter(|p| p.is_dependent())
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(held, ["a0.z"]);
    assert!(
        c.lm.termination.converged() && c.lm.iterations <= 50,
        "{:?} in {}",
        c.lm.termination,
        c.lm.iterations
    );
    assert_eq!(c.verdict(), Verdict::RankDeficient, "{:?}", c.warnings);
}
