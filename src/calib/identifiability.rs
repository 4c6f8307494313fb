//! Stage 1, identifiability: the rank of the column-scaled identification
//! Jacobian at the start parameters, and the unknowns held because the data
//! cannot identify them (with the groups they are tied to). Columns that
//! the elimination of the per-configuration unknowns empties are held
//! first (docs/model.md, the third trap).

use super::analysis::Held;
use super::analysis::{self, Dependency};
use super::blocks::Eval;
use super::error::CalibError;
use super::normal::NormalEquations;
use super::setup::Setup;

/// What the data identify at the start.
#[derive(Clone, Debug)]
pub struct Identifiability {
    /// The normal equations of every unknown at the start.
    pub normal: NormalEquations,
    /// The unknowns solved for (sorted).
    pub active: Vec<usize>,
    /// Unknowns held at their file values, with their groups.
    pub held: Vec<Dependency>,
    /// Unknowns whose columns the elimination emptied.
    pub lost: Vec<usize>,
}

impl Identifiability {
    /// Number of unknowns solved for.
    pub fn rank(&self) -> usize {
        self.active.len()
    }

    /// The start's normal equations restricted to the active unknowns.
    pub fn start(&self) -> NormalEquations {
        self.normal.restrict(&self.active)
    }

    /// The start of the active unknowns.
    pub fn start_point(&self, setup: &super::setup::Setup) -> Vec<f64> {
        self.active.iter().map(|&c| setup.start[c]).collect()
    }
}

/// Observability of every unknown at the start (the rank without holding
/// any), with the groups of those not identifiable.
pub fn observability(setup: &Setup, ident: &Identifiability) -> analysis::Observability {
    let m = ident.normal.residuals;
    let jtj = analysis::without_columns(&ident.normal.jtj, &ident.lost);
    let mut obs = analysis::observability(&jtj, m, &setup.priority);
    let n = &ident.normal;
    analysis::explain(
        &mut obs.dependent,
        &n.diag_before,
        &n.diag_after_latent,
        &n.jtj,
    );
    obs
}

/// Rank-revealing analysis of every unknown at the start parameters, the
/// unknowns the method itself cannot identify (`own`, from the
/// [`structural`](super::structural) stage) held first.
pub fn assess(setup: &Setup, own: &[Held]) -> Result<Identifiability, CalibError> {
    let all = setup.all();
    let problem = setup.problem(all)?;
    let normal = problem
        .normal(&setup.start, Eval::WithJacobian)
        .map_err(CalibError::StartNotComputable)?;
    let lost = analysis::lost_columns(&normal.jtj, &normal.diag_before);
    let labels = setup.labels();
    let index = |name: &str| labels.iter().position(|l| l == name);
    let structural: Vec<usize> = own.iter().filter_map(|h| index(&h.name)).collect();
    let mut excluded = lost.clone();
    excluded.extend(&structural);
    let jtj = analysis::without_columns(&normal.jtj, &excluded);
    let (mut active, mut held) = analysis::rank_revealing(&jtj, &setup.priority);
    analysis::explain(
        &mut held,
        &normal.diag_before,
        &normal.diag_after_latent,
        &normal.jtj,
    );
    for d in held.iter_mut() {
        if let Some(h) = own.iter().find(|h| index(&h.name) == Some(d.coordinate)) {
            d.tied_to = h
                .tied_to
                .iter()
                .filter_map(|(n, f)| Some((index(n)?, *f)))
                .collect();
            d.why = h.why;
        }
    }
    active.sort_unstable();
    Ok(Identifiability {
        normal,
        active,
        held,
        lost,
    })
}
