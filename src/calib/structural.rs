//! Before the solve, when the data leave unknowns unidentifiable: which of
//! them the method's table itself never identifies, whatever the
//! configurations. The gates hold only the others against the data.

use super::identifiability;
use super::options::CalibrationOptions;
use super::setup::Setup;
use crate::robot::Robot;

/// Configurations drawn to tell the method's own dependencies from the
/// data's.
pub const STRUCTURAL_DRAWS: usize = 60;

/// The unknowns the method's table cannot identify whatever the
/// configurations: those not identifiable on [`STRUCTURAL_DRAWS`] drawn
/// reachable configurations with exact readings at the start robot
/// (`None` when they cannot be drawn or analysed).
pub fn assess(start: &Robot, opts: &CalibrationOptions) -> Option<Vec<String>> {
    let data = crate::sim::drawn_dataset(start, &opts.method.constrained(), STRUCTURAL_DRAWS, 8, 1)
        .ok()?;
    let mut o = opts.clone();
    o.min_poses = Some(1);
    let setup = Setup::new(start, &data, &o).ok()?;
    let ident = identifiability::assess(&setup).ok()?;
    let (obs, labels) = (
        identifiability::observability(&setup, &ident),
        setup.labels(),
    );
    Some(
        obs.dependent
            .iter()
            .map(|d| labels[d.coordinate].clone())
            .collect(),
    )
}
