//! Before the solve: the unknowns the method's table itself never
//! identifies, whatever the configurations (drawn configurations with
//! exact readings at the start robot). They are held before the data's
//! own rank is assessed, so the solve cannot slide along them: a method
//! without an external length (M-II) has no scale, and with its gains free
//! its cost falls without bound towards a robot of size 0.

use super::analysis::Held;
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
pub fn assess(start: &Robot, opts: &CalibrationOptions) -> Option<Vec<Held>> {
    let data = crate::sim::drawn_dataset(start, &opts.method.constrained(), STRUCTURAL_DRAWS, 8, 1)
        .ok()?;
    let mut o = opts.clone();
    o.min_poses = Some(1);
    let setup = Setup::new(start, &data, &o).ok()?;
    let ident = identifiability::assess(&setup, &[]).ok()?;
    let obs = identifiability::observability(&setup, &ident);
    let labels = setup.labels();
    Some(
        obs.dependent
            .iter()
            .map(|d| Held {
                name: labels[d.coordinate].clone(),
                tied_to: d
                    .tied_to
                    .iter()
                    .map(|(c, f)| (labels[*c].clone(), *f))
                    .collect(),
                why: d.why,
            })
            .collect(),
    )
}
