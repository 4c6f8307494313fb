//! `hexcal join`: a leg log and a tracker's sightings into one measurement
//! file.

use super::progress::info;
use super::{emit, warn, CliError};
use clap::Args;
use hexcal::io::join::{join, JoinOptions};
use hexcal::io::table::{DecimalMark, LengthUnit, ReadOptions};
use std::path::PathBuf;

/// `hexcal join`
#[derive(Args)]
pub struct JoinArgs {
    /// The controller's leg log: `config`, `L1..L6`, optional encoders,
    /// `pose_id` and `experiment`.
    #[arg(long, value_name = "LEGS.csv")]
    legs: PathBuf,
    /// The tracker's long table: one row per sighting with `config`,
    /// `point` (p1..pN), `x`, `y`, `z`.
    #[arg(long, value_name = "POINTS.csv")]
    points: PathBuf,
    /// The measurement file written (stdout without it).
    #[arg(long, value_name = "DATA.csv")]
    out: Option<PathBuf>,
    /// Keep configurations in which some reflector was not seen: their
    /// cells are left empty (read only by points methods).
    #[arg(long)]
    allow_missing: bool,
    /// The robot file: its `[target] points` fix the number of reflectors
    /// (otherwise the highest pK sighted).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Unit of the sightings' x, y, z (default: their `# units:` line,
    /// else mm).
    #[arg(long, value_enum)]
    units: Option<LengthUnit>,
    /// Decimal mark of both files (default: comma in ';'-delimited files,
    /// else point).
    #[arg(long, value_enum)]
    decimal: Option<DecimalMark>,
}

pub fn join_cmd(a: JoinArgs) -> Result<(), CliError> {
    let points_expected = match &a.robot {
        Some(r) => Some(super::load_robot(r)?.geometry.target.points.len()),
        None => None,
    };
    let opts = JoinOptions {
        points: ReadOptions {
            units: a.units,
            decimal: a.decimal,
            ..ReadOptions::default()
        },
        legs: ReadOptions {
            decimal: a.decimal,
            ..ReadOptions::default()
        },
        allow_missing: a.allow_missing,
        points_expected,
    };
    super::check_outputs(&[&a.out], &inputs(&a))?;
    let joined = join(&a.legs, &a.points, &opts)?;
    joined.warnings.iter().for_each(|w| warn(w));
    if !joined.missing.is_empty() {
        let shown: Vec<String> = joined
            .missing
            .iter()
            .take(8)
            .map(|(c, p)| format!("config {c} {p}"))
            .collect();
        let more = joined.missing.len().saturating_sub(shown.len());
        let tail = if more > 0 {
            format!(" and {more} more")
        } else {
            String::new()
        };
        warn(&format!(
            "{} sightings missing, left empty: {}{tail}",
            joined.missing.len(),
            shown.join(", ")
        ));
    }
    emit(&a.out, &inputs(&a), &joined.text)?;
    info(&format!(
        "joined {} configurations with {} target points each",
        joined.configs, joined.points
    ));
    Ok(())
}

fn inputs(a: &JoinArgs) -> Vec<(&'static str, &std::path::Path)> {
    let mut v = vec![
        ("--legs", a.legs.as_path()),
        ("--points", a.points.as_path()),
    ];
    if let Some(r) = &a.robot {
        v.push(("--robot", r.as_path()));
    }
    v
}
