//! `hexcal demo`: the paper's experiment in simulation on the built-in robot.

use super::CliError;
use hexcal::io::{atomic::write_atomic, robot_file::robot_to_toml, table};
use hexcal::kinematics::{fk, Kinematics};
use hexcal::params::N_PARAMS;
use hexcal::robot::{example_robot, Pose};
use hexcal::sim::{self, NoiseModel};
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
        "hexcal demo (seed {seed}) on the built-in robot: {}",
        nominal.name
    );
    println!("files in {}: nominal.toml actual.toml poses.csv data.csv validation-poses.csv validation.csv", out.display());
    println!();
    println!("Pose error of the nominal model (Newton FK from the measured leg readings vs the actual pose):");
    println!(
        "{:>10} {:>14} {:>16}",
        "pose", "position (mm)", "orientation (deg)"
    );
    let opts = fk::NewtonOptions::default();
    for (k, (s, p)) in val.iter().zip(&val_poses).enumerate() {
        let sol = fk::newton(&kin_nom, &s.readings.legs, &kin_nom.home, &opts)?;
        let (dp, dr) = sol.pose.distance(p);
        println!(
            "{:>10} {:>14.4} {:>16.5}",
            format!("val {}", k + 1),
            dp,
            dr.to_degrees()
        );
    }
    Ok(())
}
