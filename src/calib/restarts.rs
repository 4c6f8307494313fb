//! After the solve: extra solves from randomly perturbed starts (the
//! paper's error amplitudes, seeded), each compared with the solution in
//! standard deviations.

use super::error::CalibError;
use super::identifiability::Identifiability;
use super::lm;
use super::options::CalibrationOptions;
use super::result::Restart;
use super::setup::Setup;
use super::solve::Solved;
use super::uncertainty::Uncertainty;
use crate::params::amplitudes::amplitudes;
use crate::params::Geometry;
use nalgebra::DVector;
use rand::Rng;

/// Extra solves from randomly perturbed starts (the paper's amplitudes).
pub fn restarts(
    setup: &Setup,
    ident: &Identifiability,
    solved: &Solved,
    unc: &Uncertainty,
    opts: &CalibrationOptions,
) -> Result<Vec<Restart>, CalibError> {
    if opts.restarts == 0 {
        return Ok(Vec::new());
    }
    let problem = setup
        .problem(ident.active.clone())?
        .with_status(solved.status.clone());
    let amp = amplitudes(&Geometry::from_vector(&setup.param.base));
    let mut rng = crate::sim::rng(opts.seed);
    let x = &solved.report.x;
    let n = ident.active.len();
    Ok((0..opts.restarts)
        .map(|_| {
            let x0 = DVector::from_fn(n, |a, _| {
                let c = &setup.param.coords[ident.active[a]];
                let scale = if c.components.len() > 1 {
                    1.0
                } else {
                    amp[c.components[0].0].max(1e-3)
                };
                rng.random_range(-1.0..=1.0) * scale
            });
            let rr = lm::minimize(&problem, x0, &opts.lm);
            let max_difference = (0..n)
                .map(|a| {
                    let sd = unc
                        .inverse
                        .as_ref()
                        .map_or(0.0, |inv| (inv[(a, a)] * unc.s2).sqrt());
                    let d = (rr.x[a] - x[a]).abs();
                    if sd > 1e-9 {
                        d / sd
                    } else {
                        d
                    }
                })
                .fold(0.0, f64::max);
            Restart {
                cost: rr.cost,
                agrees: rr.termination.converged() && max_difference < 1e-3,
                termination: rr.termination,
                max_difference,
            }
        })
        .collect())
}
