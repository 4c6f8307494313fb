//! Stage 3, uncertainty: observability at the solution, the residual
//! variance factor `s^2`, the covariance `s^2 (J^T J)^-1` mapped to every
//! named parameter, the most correlated pairs, and what each prior did.

use super::analysis::{self, Observability};
use super::blocks::Eval;
use super::error::CalibError;
use super::identifiability::Identifiability;
use super::setup::Setup;
use super::solve::Solved;
use crate::params::{param_name, param_unit};
use nalgebra::DMatrix;

/// What a prior did to a parameter.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PriorReport {
    /// Parameter name.
    pub name: String,
    /// Prior standard deviation (file units).
    pub sigma: f64,
    /// Change from the file value in prior standard deviations.
    pub pull_sigmas: f64,
    /// `(posterior std / prior std)^2`: near 1 when the prior alone
    /// determines the parameter, near 0 when the data do.
    pub prior_share: f64,
    /// `prior_share > 0.5`: the data do not identify this parameter; the
    /// prior decided it.
    pub decided_by_prior: bool,
}

/// The uncertainty of a solution.
pub struct Uncertainty {
    /// Observability of every unknown at the solution.
    pub observability: Observability,
    /// Residual count (configurations in use and priors).
    pub residuals: usize,
    /// Residual degrees of freedom.
    pub dof: i64,
    /// `s^2 = cost / dof` (NaN without degrees of freedom).
    pub s2: f64,
    /// `(J^T J)^-1` of the active unknowns, if regular.
    pub inverse: Option<DMatrix<f64>>,
    /// Per named parameter: variance from the noise model alone
    /// (internal units; NaN when `(J^T J)^-1` is singular), `None` when it
    /// does not move.
    pub variance: Vec<Option<f64>>,
    /// Most correlated pairs of active unknowns (labels, coefficient).
    pub correlations: Vec<(String, String, f64)>,
    /// What each prior did.
    pub priors: Vec<PriorReport>,
}

/// Components `(active index, weight)` of every named parameter.
fn components(setup: &Setup, active: &[usize]) -> Vec<Vec<(usize, f64)>> {
    let mut comps = vec![vec![]; setup.space.len()];
    for (a, &c) in active.iter().enumerate() {
        for &(i, w) in &setup.param.coords[c].components {
            comps[i].push((a, w));
        }
    }
    comps
}

/// Everything at the solution of `solved`.
pub fn assess(
    setup: &Setup,
    ident: &Identifiability,
    solved: &Solved,
) -> Result<Uncertainty, CalibError> {
    let report = &solved.report;
    let normal = report
        .normal
        .as_ref()
        .ok_or_else(|| CalibError::SolveNotStarted(report.termination.clone()))?;
    let active = &ident.active;
    let z = setup.problem(active.clone())?.full(report.x.as_slice());
    let full = if active.len() == setup.param.coords.len() {
        normal.clone()
    } else {
        setup
            .problem(setup.all())?
            .with_status(solved.status.clone())
            .normal(&z, Eval::WithJacobian)
            .map_err(CalibError::StartNotComputable)?
    };
    let m = normal.residuals;
    let lost = analysis::lost_columns(&full.jtj, &full.diag_before);
    let mut observability = analysis::observability(
        &analysis::without_columns(&full.jtj, &lost),
        m,
        &setup.priority,
    );
    analysis::explain(
        &mut observability.dependent,
        &full.diag_before,
        &full.diag_after_latent,
        &full.jtj,
    );
    let used = solved.status.iter().filter(|s| s.weight() > 0.0).count();
    let locks = setup
        .form
        .experiments()
        .map_or(0, |e| e.slots * e.groups.len());
    let dof = m as i64
        - active.len() as i64
        - (setup.eliminated_per_config() * used) as i64
        - locks as i64;
    let s2 = if dof > 0 {
        report.cost / dof as f64
    } else {
        f64::NAN
    };
    let inverse = analysis::inverse_normal(&normal.jtj);
    let comps = components(setup, active);
    let variance = comps
        .iter()
        .map(|c| (!c.is_empty()).then(|| combined_variance(c, inverse.as_ref())))
        .collect::<Vec<_>>();
    let labels = setup.labels();
    Ok(Uncertainty {
        correlations: correlations(inverse.as_ref(), active, &labels),
        priors: prior_reports(setup, &variance, &z),
        observability,
        residuals: m,
        dof,
        s2,
        inverse,
        variance,
    })
}

/// The covariance of the named parameters that move, in file units.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ParamCovariance {
    /// Parameter names, in the order of the rows and columns.
    pub names: Vec<String>,
    /// `k S (J^T J)^-1 S^T` (`k`: `s^2`, or 1 for the noise model alone),
    /// scaled to file units (mm, deg, 1); rows in the report.
    #[serde(serialize_with = "rows")]
    pub matrix: DMatrix<f64>,
}

/// A matrix as its rows.
fn rows<S: serde::Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(m.nrows()))?;
    for r in 0..m.nrows() {
        let row: Vec<f64> = m.row(r).iter().copied().collect();
        seq.serialize_element(&row)?;
    }
    seq.end()
}

/// The covariance of every named parameter that moves, times `scale`
/// (`s^2` for the reported one, 1 for the noise model's), `None` when
/// `(J^T J)^-1` is singular. Its diagonal gives the reported std.
pub fn named_covariance(
    setup: &Setup,
    active: &[usize],
    unc: &Uncertainty,
    scale: f64,
) -> Option<ParamCovariance> {
    let inv = unc.inverse.as_ref()?;
    let comps = components(setup, active);
    let idx: Vec<usize> = (0..comps.len()).filter(|&i| !comps[i].is_empty()).collect();
    let f: Vec<f64> = idx
        .iter()
        .map(|&i| crate::params::param_unit(i).to_file())
        .collect();
    let matrix = DMatrix::from_fn(idx.len(), idx.len(), |a, b| {
        let v: f64 = comps[idx[a]]
            .iter()
            .flat_map(|&(p, wp)| {
                comps[idx[b]]
                    .iter()
                    .map(move |&(q, wq)| wp * wq * inv[(p, q)])
            })
            .sum();
        v * scale * f[a] * f[b]
    });
    Some(ParamCovariance {
        names: idx
            .iter()
            .map(|&i| crate::params::param_name(i).to_string())
            .collect(),
        matrix,
    })
}

/// `Var(P_i) = S_i Cov S_i^T` for `P = base + S z` (noise-model variance).
fn combined_variance(comps: &[(usize, f64)], inv: Option<&DMatrix<f64>>) -> f64 {
    match inv {
        Some(inv) => comps
            .iter()
            .flat_map(|&(a, wa)| comps.iter().map(move |&(b, wb)| wa * wb * inv[(a, b)]))
            .sum::<f64>()
            .max(0.0),
        None => f64::NAN,
    }
}

/// The ten most correlated pairs of active unknowns, largest `|r|` first
/// (ties in pair order). Only those ten are labelled.
fn correlations(
    inv: Option<&DMatrix<f64>>,
    active: &[usize],
    labels: &[String],
) -> Vec<(String, String, f64)> {
    const KEEP: usize = 10;
    let Some(inv) = inv else { return vec![] };
    let n = active.len();
    let mut pairs = Vec::with_capacity(n * n.saturating_sub(1) / 2);
    for a in 0..n {
        for b in a + 1..n {
            let c = inv[(a, b)] / (inv[(a, a)] * inv[(b, b)]).sqrt();
            pairs.push((a, b, c));
        }
    }
    let order = |x: &(usize, usize, f64), y: &(usize, usize, f64)| {
        y.2.abs()
            .total_cmp(&x.2.abs())
            .then((x.0, x.1).cmp(&(y.0, y.1)))
    };
    if pairs.len() > KEEP {
        pairs.select_nth_unstable_by(KEEP - 1, order);
        pairs.truncate(KEEP);
    }
    pairs.sort_unstable_by(order);
    pairs
        .into_iter()
        .map(|(a, b, c)| (labels[active[a]].clone(), labels[active[b]].clone(), c))
        .collect()
}

/// What each prior on a moving parameter did.
fn prior_reports(setup: &Setup, variance: &[Option<f64>], z: &[f64]) -> Vec<PriorReport> {
    let pv = setup.param.params(z);
    let nominal = &setup.param.base;
    setup
        .priors
        .iter()
        .filter_map(|p| {
            let var = variance[p.param]?;
            let f = param_unit(p.param).to_file();
            let share = var / (p.sigma * p.sigma);
            Some(PriorReport {
                name: param_name(p.param).to_string(),
                sigma: p.sigma * f,
                pull_sigmas: (pv[p.param] - nominal[p.param]) / p.sigma,
                prior_share: share,
                decided_by_prior: share > 0.5,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ten pairs are those of a full stable sort by `|r|`, ties kept in
    /// pair order: here 45 pairs whose correlations repeat in threes.
    #[test]
    fn correlations_are_the_ten_largest_in_pair_order() {
        let n = 10;
        let mut inv = DMatrix::<f64>::identity(n, n);
        let mut k = 0;
        for a in 0..n {
            for b in a + 1..n {
                let c =
                    [0.9, -0.5, 0.7, -0.9, 0.3][(k / 3) % 5] * if k % 2 == 0 { 1.0 } else { -1.0 };
                inv[(a, b)] = c;
                inv[(b, a)] = c;
                k += 1;
            }
        }
        let labels: Vec<String> = (0..n).map(|i| format!("p{i}")).collect();
        let active: Vec<usize> = (0..n).collect();
        let mut all = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                all.push((labels[a].clone(), labels[b].clone(), inv[(a, b)]));
            }
        }
        all.sort_by(|x, y| y.2.abs().total_cmp(&x.2.abs()));
        all.truncate(10);
        let got = correlations(Some(&inv), &active, &labels);
        assert_eq!(got, all);
        assert_eq!(got[0], ("p0".to_string(), "p1".to_string(), 0.9));
        assert!(got.iter().all(|p| p.2.abs() == 0.9));
    }
}
