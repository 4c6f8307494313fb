//! `hexcal demo`: the paper's experiment in simulation on the built-in robot.

use super::CliError;
use hexcal::calib::gauge::gauge_transforms;
use hexcal::calib::{calibrate, observe, Calibration, CalibrationOptions, Method};
use hexcal::io::{atomic::write_atomic, robot_file::robot_to_toml, table};
use hexcal::kinematics::Kinematics;
use hexcal::params::N_PARAMS;
use hexcal::robot::{example_robot, Pose};
use hexcal::sim::{self, NoiseModel};
use hexcal::validate::{fk_error, improvement, PoseError};
use std::path::Path;
use std::time::Instant;

fn progress(t0: &Instant, msg: &str) {
    eprintln!("[{:6.2} s] {msg}", t0.elapsed().as_secs_f64());
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), CliError> {
    write_atomic(&dir.join(name), text.as_bytes())?;
    Ok(())
}

fn measurement_csv(samples: &[sim::Sample]) -> String {
    let mut header = table::leg_columns();
    header.extend(table::encoder_columns());
    header.extend(table::POSE_COLUMNS.iter().map(|s| s.to_string()));
    table::write_csv(
        &header,
        samples.iter().map(|s| {
            let mut row = table::readings_row(&s.readings);
            row.extend(s.device.to_file_row());
            row
        }),
    )
}

pub fn run(seed: u64, out: &Path) -> Result<(), CliError> {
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
    let mut rng = sim::rng(seed.wrapping_add(1));
    let poses = sim::random_poses(&kin_act, &actual.workspace, 16, &mut rng)?;
    let val_poses = sim::random_poses(&kin_act, &actual.workspace, 4, &mut rng)?;
    write(out, "poses.csv", &table::poses_to_csv(&poses))?;
    write(
        out,
        "validation-poses.csv",
        &table::poses_to_csv(&val_poses),
    )?;
    let noise = NoiseModel::paper();
    let mut nrng = sim::rng(seed.wrapping_add(2));
    let simulate = |ps: &[Pose], rng: &mut sim::SimRng| -> Result<Vec<sim::Sample>, CliError> {
        ps.iter()
            .map(|p| sim::simulate_pose(&kin_act, p, &noise, rng).map_err(CliError::from))
            .collect()
    };
    let data = simulate(&poses, &mut nrng)?;
    let val = simulate(&val_poses, &mut nrng)?;
    write(out, "data.csv", &measurement_csv(&data))?;
    write(out, "validation.csv", &measurement_csv(&val))?;
    progress(
        &t0,
        "simulated 16 calibration and 4 validation poses with the paper's sensor noise",
    );

    println!(
        "hexcal demo (seed {seed}): the paper's experiment in simulation on the built-in robot"
    );
    println!(
        "robot: {}; actual robot = nominal + the paper's uniform errors (seed {seed})",
        nominal.name
    );
    println!("16 random calibration poses and 4 validation poses, paper sensor noise (leg 4 um, encoder 0.001 deg, device 5 um per point)");
    println!("files in {}/: nominal.toml actual.toml poses.csv data.csv validation-poses.csv validation.csv, calibrated-*.toml, report-*.json", out.display());
    let ds = read_back(out, "data.csv")?;

    // Table II: identifiability (theta_i.1 freed for M-II and M-III).
    println!();
    println!("Table II analogue: parameters and numerical rank (theta_i.1 freed for M-II, M-III)");
    println!(
        "{:<8} {:>10} {:>6} {:>12}",
        "method", "unknowns", "rank", "paper rank"
    );
    for (m, free, paper) in [
        (Method::M1, vec![], 42),
        (Method::M2, vec!["theta*.1".to_string()], 66),
        (Method::M3, vec!["theta*.1".to_string()], 78),
    ] {
        let mut o = CalibrationOptions::new(m);
        o.free = free;
        let (obs, _) = observe(&nominal, &ds, &o)?;
        println!(
            "{:<8} {:>10} {:>6} {:>12}",
            m.paper_name(),
            obs.parameters,
            obs.rank,
            paper
        );
    }

    // Calibrations.
    let mut runs: Vec<(String, Calibration)> = Vec::new();
    for m in [Method::M1, Method::M2, Method::M3] {
        let cal = calibrate(&nominal, &ds, &CalibrationOptions::new(m))?;
        progress(
            &t0,
            &format!(
                "calibrated with {} ({} iterations, {:?})",
                m.paper_name(),
                cal.lm.iterations,
                cal.lm.termination
            ),
        );
        let flagged_defects = cal
            .parameters
            .iter()
            .any(|p| p.flagged && (p.name.starts_with("beta") || p.name.starts_with('d')));
        runs.push((m.paper_name().to_string(), cal));
        if m != Method::M1 && flagged_defects {
            let mut o = CalibrationOptions::new(m);
            o.ujoint_defects = false;
            let cal = calibrate(&nominal, &ds, &o)?;
            progress(
                &t0,
                &format!("calibrated with {} without U-joint defects", m.paper_name()),
            );
            runs.push((format!("{} no-defects", m.paper_name()), cal));
        }
    }
    println!();
    println!("Calibrations (weighted by the sensor noise model):");
    println!(
        "{:<20} {:>8} {:>6} {:>11} {:>13} {:>9}  termination",
        "method", "unknowns", "rank", "iterations", "RMS resid mm", "flagged"
    );
    for (name, cal) in &runs {
        let flagged = cal.parameters.iter().filter(|p| p.flagged).count();
        println!(
            "{:<20} {:>8} {:>6} {:>11} {:>13.6} {:>9}  {:?}",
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
        let j = hexcal::report::calibration_json(cal, seed, "nominal.toml", "data.csv");
        write(
            out,
            &format!("report-{file}.json"),
            &(serde_json::to_string_pretty(&j).expect("json") + "\n"),
        )?;
    }

    // Table IV: pose accuracy by forward kinematics from the measured leg
    // readings, against the actual pose (expressed in the nominal gauge).
    let (tb, tp) = gauge_transforms(&actual.geometry, &nominal.geometry);
    let truth = |p: &Pose| tb.compose(p).compose(&tp.inverse());
    let errors = |kin: &Kinematics,
                  samples: &[sim::Sample],
                  ps: &[Pose]|
     -> Result<Vec<PoseError>, CliError> {
        samples
            .iter()
            .zip(ps)
            .map(|(s, p)| fk_error(kin, &s.readings.legs, &truth(p)).map_err(CliError::from))
            .collect()
    };
    let before_val = errors(&kin_nom, &val, &val_poses)?;
    let before_cal = errors(&kin_nom, &data, &poses)?;
    let mean = |v: &[PoseError]| {
        let n = v.len() as f64;
        (
            v.iter().map(|e| e.position).sum::<f64>() / n,
            v.iter().map(|e| e.orientation).sum::<f64>() / n,
        )
    };
    println!();
    println!("Pose error of the nominal model (before calibration), mm / deg:");
    for (k, e) in before_val.iter().enumerate() {
        println!(
            "  validation {}: {:.4} / {:.5}",
            k + 1,
            e.position,
            e.orientation.to_degrees()
        );
    }
    let (bp, bo) = mean(&before_cal);
    println!(
        "  mean of the 16 calibration poses: {bp:.4} / {:.5}",
        bo.to_degrees()
    );
    println!();
    println!("Table IV analogue: accuracy improvement 1 - after/before in position / orientation (%), paper's Hexapode 300 in brackets");
    let paper: [[(f64, f64); 3]; 5] = [
        [(90.63, 71.95), (96.92, 90.71), (98.77, 91.10)],
        [(87.95, 66.66), (96.77, 90.67), (98.98, 90.48)],
        [(87.00, 71.04), (96.02, 79.73), (97.70, 80.34)],
        [(92.11, 85.04), (98.58, 96.99), (98.35, 97.09)],
        [(92.50, 80.96), (96.61, 81.46), (97.34, 81.79)],
    ];
    print!("{:<22}", "poses");
    for (name, _) in &runs {
        print!(" {:>30}", name);
    }
    println!();
    let mut table: Vec<Vec<(f64, f64)>> = vec![vec![]; 5];
    for (_, cal) in &runs {
        let kin = Kinematics::new(&cal.robot);
        let after_val = errors(&kin, &val, &val_poses)?;
        let after_cal = errors(&kin, &data, &poses)?;
        for k in 0..4 {
            table[k].push((
                improvement(before_val[k].position, after_val[k].position),
                improvement(before_val[k].orientation, after_val[k].orientation),
            ));
        }
        let (ap, ao) = mean(&after_cal);
        table[4].push((improvement(bp, ap), improvement(bo, ao)));
    }
    for (k, row) in table.iter().enumerate() {
        let label = if k < 4 {
            format!("validation {}", k + 1)
        } else {
            "mean of 16 calib poses".to_string()
        };
        print!("{label:<22}");
        for ((name, _), (p, o)) in runs.iter().zip(row) {
            let col = if name.starts_with("M-III") {
                2
            } else if name.starts_with("M-II") {
                1
            } else {
                0
            };
            let (pp, po) = paper[k][col];
            print!(" {:>30}", format!("{p:.2} / {o:.2} [{pp:.1}/{po:.1}]"));
        }
        println!();
    }
    progress(&t0, "done");
    Ok(())
}

fn read_back(dir: &Path, name: &str) -> Result<hexcal::io::table::Dataset, CliError> {
    Ok(table::read_dataset(&dir.join(name))?)
}
