//! `hexcal demo`: runs the library's study ([`hexcal::study`]) on the
//! built-in robot, writes every file it used or produced, and prints its
//! tables.

use super::CliError;
use hexcal::io::{atomic::write_atomic, robot_file::robot_to_toml, table};
use hexcal::report::{self, study as render};
use hexcal::study::{self, Study, StudyOptions};
use std::path::Path;

fn write(dir: &Path, name: &str, text: &str) -> Result<(), CliError> {
    write_atomic(&dir.join(name), text.as_bytes())?;
    Ok(())
}

/// Every file of the study: robots, poses, data, calibrated robots, reports.
fn write_files(s: &Study, out: &Path) -> Result<(), CliError> {
    write(out, "nominal.toml", &robot_to_toml(&s.nominal))?;
    write(out, "actual.toml", &robot_to_toml(&s.actual))?;
    write(
        out,
        "validation-poses.csv",
        &table::poses_to_csv(&s.validation.poses),
    )?;
    write(out, "validation.csv", &s.validation.csv)?;
    for c in &s.campaigns {
        let m = c.method.name();
        write(
            out,
            &format!("poses-{m}.csv"),
            &table::poses_to_csv(&c.poses),
        )?;
        write(out, &format!("data-{m}.csv"), &c.csv)?;
    }
    write(
        out,
        "poses-random.csv",
        &table::poses_to_csv(&s.random.poses),
    )?;
    write(out, "data-random.csv", &s.random.csv)?;
    for run in &s.runs {
        let stem = Study::file_stem(run);
        write(
            out,
            &format!("calibrated-{stem}.toml"),
            &robot_to_toml(&run.cal.robot),
        )?;
        let summary = run.cal.summary(&render::provenance(s, run));
        write(
            out,
            &format!("report-{stem}.json"),
            &report::calibration_json(
                &summary,
                hexcal::design::accuracy::calibration_accuracy(&s.nominal, &run.cal)
                    .ok()
                    .as_ref(),
            ),
        )?;
    }
    for t in &s.trackers {
        let k = t.reflectors;
        write(
            out,
            &format!("method-tracker-{k}.toml"),
            &hexcal::io::method_file::method_to_toml(&t.method),
        )?;
        write(
            out,
            &format!("nominal-tracker-{k}.toml"),
            &robot_to_toml(&t.nominal),
        )?;
        write(
            out,
            &format!("poses-tracker-{k}.csv"),
            &table::poses_to_csv(&t.campaign.poses),
        )?;
        write(out, &format!("data-tracker-{k}.csv"), &t.campaign.csv)?;
        write(
            out,
            &format!("calibrated-tracker-{k}.toml"),
            &robot_to_toml(&t.cal.robot),
        )?;
        let summary = t.cal.summary(&render::tracker_provenance(s, t));
        write(
            out,
            &format!("report-tracker-{k}.json"),
            &report::calibration_json(
                &summary,
                hexcal::design::accuracy::calibration_accuracy(&t.nominal, &t.cal)
                    .ok()
                    .as_ref(),
            ),
        )?;
    }
    write(out, "report.html", &render::page(s))
}

pub fn run(opts: &StudyOptions, out: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(out)
        .map_err(|e| CliError(format!("{}: cannot create folder: {e}", out.display())))?;
    let mut progress = super::progress::Progress::new("demo");
    let s = study::run(opts, &mut |msg| progress.step(msg))?;
    write_files(&s, out)?;
    progress.step(&format!("wrote {}", out.join("report.html").display()));
    drop(progress);
    super::print(&render::terminal(&s, &out.display().to_string()))
}
