//! `hexcal demo`: the paper's whole experiment in simulation on the
//! built-in robot: perturb, plan 16 poses per method (DETMAX), simulate
//! them and 4 validation poses with the paper's sensor noise, calibrate
//! with M-I, M-II, M-III (and without U-joint defects when flagged), and
//! print the Table II, III and IV analogues beside the paper's figures.

use super::CliError;
use hexcal::calib::gauge::gauge_transforms;
use hexcal::calib::{calibrate, observe, Calibration, CalibrationOptions, Method};
use hexcal::crosseval::cross_evaluate;
use hexcal::design::{plan, PlanOptions};
use hexcal::io::{atomic::write_atomic, robot_file::robot_to_toml, table};
use hexcal::kinematics::Kinematics;
use hexcal::params::N_PARAMS;
use hexcal::report::html::{self, Page};
use hexcal::robot::{example_robot, Pose, Robot};
use hexcal::sim::{self, NoiseModel, Sample};
use hexcal::validate::{fk_error, improvement, Comparison, ModelErrors};
use std::path::Path;
use std::time::Instant;

fn progress(t0: &Instant, msg: &str) {
    eprintln!("[{:6.2} s] {msg}", t0.elapsed().as_secs_f64());
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), CliError> {
    write_atomic(&dir.join(name), text.as_bytes())?;
    Ok(())
}

fn measurement_csv(samples: &[Sample]) -> String {
    table::write_csv(
        &table::measurement_header(),
        samples
            .iter()
            .map(|s| table::measurement_row(&s.readings, &s.device)),
    )
}

/// The paper's Table IV (position, orientation %) per pose row and method
/// column (M-I, M-II, M-III); the last row is the mean of the 16
/// calibration poses.
const PAPER_TABLE_IV: [[(f64, f64); 3]; 5] = [
    [(90.63, 71.95), (96.92, 90.71), (98.77, 91.10)],
    [(87.95, 66.66), (96.77, 90.67), (98.98, 90.48)],
    [(87.00, 71.04), (96.02, 79.73), (97.70, 80.34)],
    [(92.11, 85.04), (98.58, 96.99), (98.35, 97.09)],
    [(92.50, 80.96), (96.61, 81.46), (97.34, 81.79)],
];

/// The paper's Table III: rows criteria M-I, M-II, M-III; columns the
/// parameters of M-I, M-II, M-III.
const PAPER_TABLE_III: [[f64; 3]; 3] = [
    [100.00, 97.88, 98.17],
    [72.07, 100.00, 99.97],
    [54.79, 99.90, 100.00],
];

fn paper_column(m: Method) -> usize {
    match m {
        Method::M1 => 0,
        Method::M2 | Method::M2Distance => 1,
        Method::M3 => 2,
    }
}

/// Errors of FK from the measured legs against the actual pose (in the
/// nominal gauge), and leg residuals at that pose, for one robot model.
fn truth_errors(
    kin: &Kinematics,
    samples: &[Sample],
    truth: &[Pose],
) -> Result<Vec<ModelErrors>, CliError> {
    samples
        .iter()
        .zip(truth)
        .map(|(s, t)| {
            let pose = fk_error(kin, &s.readings.legs, t)?;
            let pred = kin.readings(&kin.inverse(t)?).legs;
            Ok(ModelErrors {
                pose,
                leg_residuals: std::array::from_fn(|i| s.readings.legs[i] - pred[i]),
            })
        })
        .collect()
}

fn mean(v: &[ModelErrors]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    (
        v.iter().map(|e| e.pose.position).sum::<f64>() / n,
        v.iter().map(|e| e.pose.orientation).sum::<f64>() / n,
    )
}

struct Campaign {
    method: Method,
    poses: Vec<Pose>,
    samples: Vec<Sample>,
    data: table::Dataset,
}

pub fn run(seed: u64, out: &Path, candidates: usize) -> Result<(), CliError> {
    let t0 = Instant::now();
    std::fs::create_dir_all(out)
        .map_err(|e| CliError(format!("{}: cannot create folder: {e}", out.display())))?;
    let nominal = example_robot();
    let mut actual = nominal.clone();
    actual.geometry = sim::perturb(
        &nominal.geometry,
        &sim::paper_amplitudes(),
        &[false; N_PARAMS],
        &mut sim::rng(seed),
    );
    actual.name = format!("{} (actual: perturbed, seed {seed})", nominal.name);
    write(out, "nominal.toml", &robot_to_toml(&nominal))?;
    write(out, "actual.toml", &robot_to_toml(&actual))?;
    progress(
        &t0,
        "perturbed the built-in robot with the paper's error amplitudes",
    );

    let kin_nom = Kinematics::new(&nominal);
    let kin_act = Kinematics::new(&actual);
    let noise = NoiseModel::paper();
    let simulate = |ps: &[Pose], s: u64| -> Result<Vec<Sample>, CliError> {
        let mut rng = sim::rng(s);
        ps.iter()
            .map(|p| sim::simulate_pose(&kin_act, p, &noise, &mut rng).map_err(CliError::from))
            .collect()
    };
    let val_poses = sim::random_poses(
        &kin_act,
        &actual.workspace,
        4,
        &mut sim::rng(seed.wrapping_add(1)),
    )?;
    let val = simulate(&val_poses, seed.wrapping_add(2))?;
    write(
        out,
        "validation-poses.csv",
        &table::poses_to_csv(&val_poses),
    )?;
    write(out, "validation.csv", &measurement_csv(&val))?;

    // Plan 16 poses per method on the nominal robot, then measure them.
    let mut campaigns: Vec<Campaign> = Vec::new();
    for (k, m) in [Method::M1, Method::M2, Method::M3].into_iter().enumerate() {
        let mut po = PlanOptions::new(CalibrationOptions::new(m), 16);
        po.candidates = candidates;
        po.seed = seed.wrapping_add(10 + k as u64);
        let p = plan(&nominal, &po, &mut |_| {})?;
        let samples = simulate(&p.poses, seed.wrapping_add(20 + k as u64))?;
        write(
            out,
            &format!("poses-{}.csv", m.name()),
            &table::poses_to_csv(&p.poses),
        )?;
        write(
            out,
            &format!("data-{}.csv", m.name()),
            &measurement_csv(&samples),
        )?;
        let data = table::read_dataset(&out.join(format!("data-{}.csv", m.name())))?;
        progress(&t0, &format!("planned 16 poses for {} from {} candidates (log det {:.2}, {} on the boundary) and simulated them", m.paper_name(), candidates, p.quality.log_det, p.on_boundary));
        campaigns.push(Campaign {
            method: m,
            poses: p.poses,
            samples,
            data,
        });
    }
    // Random poses, for comparison.
    let rand_poses = sim::random_poses(
        &kin_act,
        &actual.workspace,
        16,
        &mut sim::rng(seed.wrapping_add(3)),
    )?;
    let rand_samples = simulate(&rand_poses, seed.wrapping_add(4))?;
    write(out, "poses-random.csv", &table::poses_to_csv(&rand_poses))?;
    write(out, "data-random.csv", &measurement_csv(&rand_samples))?;
    let rand_data = table::read_dataset(&out.join("data-random.csv"))?;

    println!(
        "hexcal demo (seed {seed}): the paper's experiment in simulation on the built-in robot"
    );
    println!(
        "robot: {}; actual robot = nominal + the paper's uniform errors",
        nominal.name
    );
    println!("per method: 16 poses planned by DETMAX from {candidates} candidates; 4 random validation poses; paper sensor noise");
    println!("(leg 4 um, encoder 0.001 deg, device 5 um per point). Files in {}/ (robots, poses, data, reports, report.html)", out.display());

    // Table II.
    println!();
    println!("Table II analogue: unknowns and numerical rank (theta_i.1 freed for M-II, M-III)");
    println!(
        "{:<8} {:>10} {:>6} {:>12}",
        "method", "unknowns", "rank", "paper rank"
    );
    let mut table2 = Vec::new();
    for (c, paper) in campaigns.iter().zip([42, 66, 78]) {
        let mut o = CalibrationOptions::new(c.method);
        if c.method != Method::M1 {
            o.free = vec!["theta*.1".to_string()];
        }
        let (obs, _) = observe(&nominal, &c.data, &o)?;
        println!(
            "{:<8} {:>10} {:>6} {:>12}",
            c.method.paper_name(),
            obs.parameters,
            obs.rank,
            paper
        );
        table2.push(vec![
            c.method.paper_name().to_string(),
            obs.parameters.to_string(),
            obs.rank.to_string(),
            paper.to_string(),
        ]);
    }

    // Calibrations.
    let mut runs: Vec<(String, Method, usize, Calibration)> = Vec::new();
    for (ci, c) in campaigns.iter().enumerate() {
        let cal = calibrate(&nominal, &c.data, &CalibrationOptions::new(c.method))?;
        let flagged_defects = cal
            .parameters
            .iter()
            .any(|p| p.flagged && (p.name.starts_with("beta") || p.name.starts_with('d')));
        progress(
            &t0,
            &format!(
                "calibrated with {} ({} iterations)",
                c.method.paper_name(),
                cal.lm.iterations
            ),
        );
        runs.push((c.method.paper_name().to_string(), c.method, ci, cal));
        if c.method != Method::M1 && flagged_defects {
            let mut o = CalibrationOptions::new(c.method);
            o.ujoint_defects = false;
            let cal = calibrate(&nominal, &c.data, &o)?;
            progress(
                &t0,
                &format!(
                    "calibrated with {} without U-joint defects (their uncertainties flagged them)",
                    c.method.paper_name()
                ),
            );
            runs.push((
                format!("{} no-defects", c.method.paper_name()),
                c.method,
                ci,
                cal,
            ));
        }
    }
    let random_m1 = calibrate(&nominal, &rand_data, &CalibrationOptions::new(Method::M1))?;
    println!();
    println!("Calibrations (residuals weighted by the sensor noise model):");
    println!(
        "{:<18} {:>8} {:>6} {:>10} {:>13} {:>8}  termination",
        "method", "unknowns", "rank", "iterations", "RMS resid mm", "flagged"
    );
    for (name, _, _, cal) in &runs {
        let flagged = cal.parameters.iter().filter(|p| p.flagged).count();
        println!(
            "{:<18} {:>8} {:>6} {:>10} {:>13.6} {:>8}  {:?}",
            name,
            cal.coordinates.len(),
            cal.observability.rank,
            cal.lm.iterations,
            cal.rms_mm,
            flagged,
            cal.lm.termination
        );
        let file = name.to_lowercase().replace(' ', "-");
        write(
            out,
            &format!("calibrated-{file}.toml"),
            &robot_to_toml(&cal.robot),
        )?;
        let j = hexcal::report::calibration_json(
            cal,
            seed,
            "nominal.toml",
            &format!("data-{}.csv", cal.method.name()),
        );
        write(
            out,
            &format!("report-{file}.json"),
            &(serde_json::to_string_pretty(&j).expect("json") + "\n"),
        )?;
    }

    // Table III: cross-evaluation over the three main methods.
    let main: Vec<(Method, Robot, &table::Dataset)> = runs
        .iter()
        .filter(|(n, ..)| !n.contains("no-defects"))
        .map(|(_, m, ci, cal)| (*m, cal.robot.clone(), &campaigns[*ci].data))
        .collect();
    let cross = cross_evaluate(&nominal, &main, &CalibrationOptions::new(Method::M1))?;
    progress(&t0, "cross-evaluated the three criteria");
    println!();
    println!("Table III analogue: each criterion with each method's a_i, b_i, l_i (others re-identified), % from nominal (0) to own minimum (100); paper in brackets");
    println!(
        "{:<10} {:>22} {:>22} {:>22}",
        "criterion", "params of M-I", "params of M-II", "params of M-III"
    );
    let mut table3 = Vec::new();
    for (i, row) in cross.iter().enumerate() {
        let cells: Vec<String> = row
            .percent
            .iter()
            .enumerate()
            .map(|(j, p)| format!("{p:.2} [{:.2}]", PAPER_TABLE_III[i][j]))
            .collect();
        println!(
            "{:<10} {:>22} {:>22} {:>22}",
            row.criterion.paper_name(),
            cells[0],
            cells[1],
            cells[2]
        );
        let mut r = vec![row.criterion.paper_name().to_string()];
        r.extend(cells);
        table3.push(r);
    }

    // Table IV: FK from the measured legs against the actual pose (in the
    // nominal gauge, the frame results are reported in).
    let (tb, tp) = gauge_transforms(&actual.geometry, &nominal.geometry);
    let truth = |ps: &[Pose]| -> Vec<Pose> {
        ps.iter()
            .map(|p| tb.compose(p).compose(&tp.inverse()))
            .collect()
    };
    let val_truth = truth(&val_poses);
    let before_val = truth_errors(&kin_nom, &val, &val_truth)?;
    println!();
    println!("Pose error of the nominal model before calibration, mm / deg:");
    for (k, e) in before_val.iter().enumerate() {
        println!(
            "  validation {}: {:.4} / {:.5}",
            k + 1,
            e.pose.position,
            e.pose.orientation.to_degrees()
        );
    }
    println!();
    println!("Table IV analogue: accuracy improvement 1 - after/before, position / orientation (%); paper's Hexapode 300 in brackets");
    print!("{:<20}", "poses");
    for (name, ..) in &runs {
        print!(" {:>27}", name);
    }
    println!();
    let mut rows4: Vec<Vec<String>> = (0..5)
        .map(|k| {
            vec![if k < 4 {
                format!("validation {}", k + 1)
            } else {
                "mean of 16 calibration poses".into()
            }]
        })
        .collect();
    let mut comparisons = Vec::new();
    for (name, m, ci, cal) in &runs {
        let kin = Kinematics::new(&cal.robot);
        let after_val = truth_errors(&kin, &val, &val_truth)?;
        let c = &campaigns[*ci];
        let cal_truth = truth(&c.poses);
        let (bp, bo) = mean(&truth_errors(&kin_nom, &c.samples, &cal_truth)?);
        let (ap, ao) = mean(&truth_errors(&kin, &c.samples, &cal_truth)?);
        let pc = paper_column(*m);
        for k in 0..4 {
            let (ip, io) = (
                improvement(before_val[k].pose.position, after_val[k].pose.position),
                improvement(
                    before_val[k].pose.orientation,
                    after_val[k].pose.orientation,
                ),
            );
            rows4[k].push(format!(
                "{ip:.2} / {io:.2} [{:.1}/{:.1}]",
                PAPER_TABLE_IV[k][pc].0, PAPER_TABLE_IV[k][pc].1
            ));
        }
        rows4[4].push(format!(
            "{:.2} / {:.2} [{:.1}/{:.1}]",
            improvement(bp, ap),
            improvement(bo, ao),
            PAPER_TABLE_IV[4][pc].0,
            PAPER_TABLE_IV[4][pc].1
        ));
        comparisons.push((
            name.clone(),
            Comparison {
                poses: before_val.iter().copied().zip(after_val).collect(),
            },
        ));
    }
    for row in &rows4 {
        print!(
            "{:<20}",
            if row[0].starts_with("mean") {
                "mean of 16 calib."
            } else {
                &row[0]
            }
        );
        for cell in &row[1..] {
            print!(" {cell:>27}");
        }
        println!();
    }
    let kin_r = Kinematics::new(&random_m1.robot);
    let after_r = truth_errors(&kin_r, &val, &val_truth)?;
    let (rb, _) = mean(&before_val);
    let (ra, _) = mean(&after_r);
    println!();
    println!(
        "For comparison, M-I on 16 random poses instead of planned ones: mean validation improvement {:.2} % in position (condition number {:.3e} against {:.3e} planned).",
        improvement(rb, ra),
        random_m1.observability.condition_number,
        runs[0].3.observability.condition_number
    );

    // The HTML report.
    let mut page = Page::new(&format!("hexcal demo (seed {seed})"));
    html::robot_section(&mut page, &nominal, "Nominal robot");
    page.p(&format!("Actual robot: nominal plus the paper's uniform errors (seed {seed}). 16 poses per method planned by DETMAX from {candidates} candidates, 4 random validation poses, paper sensor noise."));
    page.h(2, "Table II analogue: identifiability");
    page.table(&["method", "unknowns", "rank", "paper rank"], &table2);
    page.h(
        2,
        "Table III analogue: cross-evaluation (%, paper in brackets)",
    );
    page.table(
        &[
            "criterion",
            "params of M-I",
            "params of M-II",
            "params of M-III",
        ],
        &table3,
    );
    page.h(
        2,
        "Table IV analogue: accuracy improvement (%, position / orientation, paper in brackets)",
    );
    let mut header4 = vec!["poses".to_string()];
    header4.extend(runs.iter().map(|(n, ..)| n.clone()));
    let header4: Vec<&str> = header4.iter().map(String::as_str).collect();
    page.table(&header4, &rows4);
    let cost_runs: Vec<(String, &Calibration)> =
        runs.iter().map(|(n, _, _, c)| (n.clone(), c)).collect();
    page.h(2, "Convergence");
    html::cost_plot(&mut page, &cost_runs);
    for ((name, _, _, cal), (_, cmp)) in runs.iter().zip(&comparisons) {
        html::calibration_section(&mut page, name, cal);
        html::validation_section(
            &mut page,
            &format!("{name} (validation poses, against the actual pose)"),
            cmp,
        );
    }
    if let Some((name, _, _, cal)) = runs.iter().find(|(_, m, ..)| *m == Method::M3) {
        page.h(2, "Attachment points");
        html::top_view(&mut page, &nominal, &cal.robot, name);
    }
    write(out, "report.html", &page.finish())?;
    progress(&t0, &format!("wrote {}", out.join("report.html").display()));
    Ok(())
}
