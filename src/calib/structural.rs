//! Before the solve: the unknowns the method's table itself never
//! identifies, whatever the configurations (drawn configurations with
//! exact readings at the start robot). They are held before the data's
//! own rank is assessed, so the solve cannot slide along them: a method
//! without an external length (M-II) has no scale, and with its gains free
//! its cost falls without bound towards a robot of size 0.

use super::analysis::Why;
use super::identifiability;
use super::options::CalibrationOptions;
use super::result::Calibration;
use super::setup::Setup;
use super::verdict::{Note, NoteKind};
use crate::robot::Robot;

/// Configurations drawn to tell the method's own dependencies from the
/// data's.
pub const STRUCTURAL_DRAWS: usize = 60;

/// An unknown the method cannot identify, with what it is tied to.
#[derive(Clone, Debug, PartialEq)]
pub struct Held {
    /// The unknown's label.
    pub name: String,
    /// The labels of the unknowns it is tied to, with their coefficients.
    pub tied_to: Vec<(String, f64)>,
    /// Why it is not identifiable.
    pub why: Why,
}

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

/// Notes on the unknowns the method holds.
pub fn notes(cal: &Calibration, own: &[Held]) -> Vec<Note> {
    own.iter()
        .filter(|h| cal.coordinates.contains(&h.name))
        .map(|h| {
            let tied: Vec<&str> = h.tied_to.iter().take(4).map(|(n, _)| n.as_str()).collect();
            Note {
                kind: NoteKind::HeldByMethod,
                parameter: Some(h.name.clone()),
                message: format!(
                    "{} held at its file value: the method cannot identify it whatever the configurations ({}{})",
                    h.name,
                    h.why.text(),
                    if tied.is_empty() { String::new() } else { format!(": {}", tied.join(", ")) }
                ),
            }
        })
        .collect()
}
