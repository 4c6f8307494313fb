//! Identifiability and uncertainty: numerical rank of the column-scaled
//! identification Jacobian (from `J^T J`), the dependent unknowns and the
//! groups they are tied to (pivoted Cholesky of the scaled `J^T J`, which
//! makes the same choices as QR with column pivoting on `J`), observability
//! indices, and the covariance `s^2 (J^T J)^-1`.

use nalgebra::{DMatrix, DVector};

/// Remaining relative column norm below which an unknown is dependent on
/// the ones chosen before it (singular values of the scaled Jacobian
/// below about this fraction of its column norms).
pub const RANK_TOLERANCE: f64 = 1e-6;

/// Why the data cannot identify an unknown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Why {
    /// Its column is a combination of the kept unknowns' columns.
    Tied,
    /// It has no effect on the readings (its column is zero, for example
    /// a rotation about a free joint's axis).
    NoEffect,
    /// The per-configuration platform poses absorb it.
    AbsorbedByPoses,
    /// The per-experiment lock values absorb it.
    AbsorbedByLocks,
}

impl Why {
    /// The reason in words.
    pub fn text(self) -> &'static str {
        match self {
            Why::Tied => "tied to other unknowns",
            Why::NoEffect => "no effect on the readings of this method",
            Why::AbsorbedByPoses => "absorbed by the unknown platform poses",
            Why::AbsorbedByLocks => "absorbed by the unknown lock values of the experiments",
        }
    }
}

/// An unknown that the data cannot separate from others.
#[derive(Clone, Debug, PartialEq)]
pub struct Dependency {
    /// The dependent unknown (index into the analysed set).
    pub coordinate: usize,
    /// Unknowns it is tied to, with the coefficient of the scaled column
    /// combination (largest first).
    pub tied_to: Vec<(usize, f64)>,
    /// Why it is not identifiable.
    pub why: Why,
}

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

/// Set the reasons of dependencies from the diagonal of `J^T J` before any
/// elimination, after the latent's, and at the end.
pub fn explain(
    deps: &mut [Dependency],
    before: &DVector<f64>,
    after_latent: &DVector<f64>,
    reduced: &DMatrix<f64>,
) {
    let mut positive: Vec<f64> = before.iter().copied().filter(|v| *v > 0.0).collect();
    positive.sort_by(|a, b| a.total_cmp(b));
    let typical = positive.get(positive.len() / 2).copied().unwrap_or(0.0);
    for d in deps.iter_mut() {
        let j = d.coordinate;
        d.why = if !(before[j] > ZERO_FRACTION * typical) {
            Why::NoEffect
        } else if !(after_latent[j] > LOST_FRACTION * before[j]) {
            Why::AbsorbedByPoses
        } else if !(reduced[(j, j)] > LOST_FRACTION * after_latent[j]) {
            Why::AbsorbedByLocks
        } else if d.tied_to.is_empty() {
            Why::NoEffect
        } else {
            Why::Tied
        };
    }
}

/// What the identification Jacobian says about the unknowns.
#[derive(Clone, Debug)]
pub struct Observability {
    /// Number of unknowns analysed.
    pub parameters: usize,
    /// Number of residuals.
    pub residuals: usize,
    /// Numerical rank.
    pub rank: usize,
    /// Singular values of the column-scaled Jacobian, largest first,
    /// divided by the largest.
    pub singular_values: Vec<f64>,
    /// Unknowns kept (identifiable), in pivot order.
    pub kept: Vec<usize>,
    /// Unknowns left at their file values, with their groups.
    pub dependent: Vec<Dependency>,
    /// Condition number of the scaled Jacobian restricted to the kept unknowns.
    pub condition_number: f64,
    /// Borm-Menq index O1 (geometric mean of the kept scaled singular
    /// values over the square root of the residual count).
    pub borm_menq_o1: f64,
    /// Nahvi-Hollerbach noise amplification index O4 (`s_min^2 / s_max`).
    pub noise_amplification_o4: f64,
}

fn scales(jtj: &DMatrix<f64>) -> Vec<f64> {
    (0..jtj.nrows())
        .map(|j| {
            let d = jtj[(j, j)];
            if d > 0.0 {
                1.0 / d.sqrt()
            } else {
                0.0
            }
        })
        .collect()
}

fn scaled(jtj: &DMatrix<f64>, s: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(jtj.nrows(), jtj.ncols(), |i, j| jtj[(i, j)] * s[i] * s[j])
}

/// The identifiable unknowns (in pivot order) and the dependent ones with
/// their groups, by pivoted Cholesky of the column-scaled `J^T J`.
/// `keep_priority[j]` breaks ties between equally informative unknowns:
/// the one with the lower value is kept (so that, e.g., an encoder offset
/// rather than a frame angle is the one held fixed).
pub fn rank_revealing(jtj: &DMatrix<f64>, keep_priority: &[u32]) -> (Vec<usize>, Vec<Dependency>) {
    rank_revealing_with(jtj, keep_priority, None)
}

/// [`rank_revealing`] with the scaled eigenvalues (largest first) when the
/// caller has them already.
fn rank_revealing_with(
    jtj: &DMatrix<f64>,
    keep_priority: &[u32],
    eigen: Option<&[f64]>,
) -> (Vec<usize>, Vec<Dependency>) {
    let n = jtj.nrows();
    let s = scales(jtj);
    let c = scaled(jtj, &s);
    let mut l = DMatrix::<f64>::zeros(n, n);
    let mut d: Vec<f64> = (0..n).map(|j| c[(j, j)]).collect();
    let mut chosen: Vec<usize> = Vec::new();
    let mut pivots: Vec<f64> = Vec::new();
    let mut remaining: Vec<usize> = (0..n).collect();
    while !remaining.is_empty() {
        let best = remaining.iter().map(|&j| d[j]).fold(f64::MIN, f64::max);
        if !(best > RANK_TOLERANCE * RANK_TOLERANCE) {
            break;
        }
        let pick = *remaining
            .iter()
            .filter(|&&j| d[j] >= best * (1.0 - 1e-9))
            .min_by_key(|&&j| (keep_priority.get(j).copied().unwrap_or(0), j))
            .expect("non-empty");
        let k = chosen.len();
        let piv = d[pick].sqrt();
        pivots.push(piv);
        l[(pick, k)] = piv;
        remaining.retain(|&j| j != pick);
        for &j in &remaining {
            let mut v = c[(j, pick)];
            for t in 0..k {
                v -= l[(j, t)] * l[(pick, t)];
            }
            let v = v / piv;
            l[(j, k)] = v;
            d[j] -= v * v;
        }
        chosen.push(pick);
    }
    // The numerical rank is the number of scaled singular values above
    // the tolerance (docs/model.md section 6). Pivoting keeps the best columns
    // first; when a pivot is small, nearly dependent groups can hide
    // singular values below any single pivot (by up to a factor ~100 in
    // practice), so below a pivot of 1e-4 the cut is taken
    // from the singular values and the last pivots are dropped.
    let min_pivot = pivots.iter().copied().fold(f64::INFINITY, f64::min);
    if min_pivot < 1e-4 && !chosen.is_empty() {
        let ev = match eigen {
            Some(e) => e.to_vec(),
            None => eigenvalues(&c),
        };
        let top = ev.first().copied().unwrap_or(0.0).max(1e-300);
        let svd_rank = ev
            .iter()
            .filter(|l| (*l / top).sqrt() > RANK_TOLERANCE)
            .count();
        while chosen.len() > svd_rank {
            remaining.push(chosen.pop().expect("non-empty"));
        }
        remaining.sort_unstable();
    }
    let rank = chosen.len();
    // Groups: express each dependent scaled column in the kept ones.
    let mut dependent = Vec::new();
    if !remaining.is_empty() {
        let ckk = DMatrix::from_fn(rank, rank, |a, b| c[(chosen[a], chosen[b])]);
        let ckk_chol = ckk.cholesky();
        for &j in &remaining {
            let rhs = DVector::from_fn(rank, |a, _| c[(chosen[a], j)]);
            let mut tied: Vec<(usize, f64)> = match &ckk_chol {
                Some(ch) => {
                    let coef = ch.solve(&rhs);
                    (0..rank)
                        .map(|a| (chosen[a], coef[a]))
                        .filter(|(_, w)| w.abs() > 0.01)
                        .collect()
                }
                None => vec![],
            };
            tied.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            tied.truncate(8);
            let why = if tied.is_empty() {
                Why::NoEffect
            } else {
                Why::Tied
            };
            dependent.push(Dependency {
                coordinate: j,
                tied_to: tied,
                why,
            });
        }
    }
    (chosen, dependent)
}

fn eigenvalues(c: &DMatrix<f64>) -> Vec<f64> {
    // Eigenvalues only: no eigenvectors are accumulated.
    let mut ev: Vec<f64> = c
        .symmetric_eigenvalues()
        .iter()
        .map(|l| l.max(0.0))
        .collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    ev
}

/// Analyse `J^T J` of `residuals` residuals: rank, dependent groups (see
/// [`rank_revealing`]), singular values and observability indices.
pub fn observability(jtj: &DMatrix<f64>, residuals: usize, keep_priority: &[u32]) -> Observability {
    let n = jtj.nrows();
    let c = scaled(jtj, &scales(jtj));
    let ev_all = if n > 0 { eigenvalues(&c) } else { vec![] };
    let (kept, dependent) = rank_revealing_with(jtj, keep_priority, Some(&ev_all));
    let rank = kept.len();
    let ev_kept = if rank == n {
        ev_all.clone()
    } else {
        eigenvalues(&DMatrix::from_fn(rank, rank, |a, b| c[(kept[a], kept[b])]))
    };
    let top = ev_all.first().copied().unwrap_or(0.0).sqrt().max(1e-300);
    let sv_kept: Vec<f64> = ev_kept.iter().map(|l| l.sqrt()).collect();
    let (smax, smin) = (
        sv_kept.first().copied().unwrap_or(0.0),
        sv_kept.last().copied().unwrap_or(0.0),
    );
    let geo = if rank > 0 {
        (sv_kept.iter().map(|x| x.max(1e-300).ln()).sum::<f64>() / rank as f64).exp()
    } else {
        0.0
    };
    Observability {
        parameters: n,
        residuals,
        rank,
        singular_values: ev_all.iter().map(|l| l.sqrt() / top).collect(),
        kept,
        dependent,
        condition_number: if smin > 0.0 {
            smax / smin
        } else {
            f64::INFINITY
        },
        borm_menq_o1: geo / (residuals.max(1) as f64).sqrt(),
        noise_amplification_o4: smin * smin / smax.max(1e-300),
    }
}

/// A column keeps less than this fraction of its squared norm through the
/// elimination of the per-configuration unknowns: it lost everything and
/// is not identifiable (what is left is rounding, which column scaling
/// would blow up into an apparently identifiable direction).
pub const LOST_FRACTION: f64 = 1e-12;

/// A column whose squared norm before elimination is below this fraction
/// of a typical column's (the median) is zero up to rounding: an
/// analytically vanishing derivative computed from terms of ordinary size
/// (for example `ra_i.ax` when the first U-joint axis is free).
pub const ZERO_FRACTION: f64 = 1e-20;

/// The columns of a reduced `J^T J` that lost almost all their norm to the
/// elimination (`reduced_jj <= LOST_FRACTION * before_jj`), or that were
/// zero to begin with (exactly, or up to rounding against a typical
/// column: [`ZERO_FRACTION`]).
pub fn lost_columns(reduced: &DMatrix<f64>, before: &DVector<f64>) -> Vec<usize> {
    let mut positive: Vec<f64> = before.iter().copied().filter(|v| *v > 0.0).collect();
    positive.sort_by(|a, b| a.total_cmp(b));
    let typical = positive.get(positive.len() / 2).copied().unwrap_or(0.0);
    (0..reduced.nrows())
        .filter(|&j| {
            !(reduced[(j, j)] > LOST_FRACTION * before[j]) || !(before[j] > ZERO_FRACTION * typical)
        })
        .collect()
}

/// `jtj` with the rows and columns `lost` set to zero, so that the rank
/// analysis sees them as no information at all.
pub fn without_columns(jtj: &DMatrix<f64>, lost: &[usize]) -> DMatrix<f64> {
    let mut m = jtj.clone();
    for &j in lost {
        m.row_mut(j).fill(0.0);
        m.column_mut(j).fill(0.0);
    }
    m
}

/// `(J^T J)^-1` computed in scaled form, or `None` if singular.
pub fn inverse_normal(jtj: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let s = scales(jtj);
    if s.contains(&0.0) {
        return None;
    }
    let inv = super::dense::spd_inverse(scaled(jtj, &s))?;
    Some(DMatrix::from_fn(jtj.nrows(), jtj.ncols(), |i, j| {
        inv[(i, j)] * s[i] * s[j]
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicate_column_is_dependent_and_priority_decides() {
        // J columns: c0, c1 = c0, c2 independent.
        let j = DMatrix::from_row_slice(
            4,
            3,
            &[1.0, 1.0, 0.0, 2.0, 2.0, 1.0, 0.0, 0.0, 3.0, 1.0, 1.0, -1.0],
        );
        let jtj = j.transpose() * &j;
        let o = observability(&jtj, 4, &[1, 0, 0]);
        assert_eq!(o.rank, 2);
        assert_eq!(o.dependent.len(), 1);
        assert_eq!(
            o.dependent[0].coordinate, 0,
            "column 0 has the lower keep priority"
        );
        assert_eq!(o.dependent[0].tied_to.len(), 1);
        assert_eq!(o.dependent[0].tied_to[0].0, 1);
        assert!((o.dependent[0].tied_to[0].1 - 1.0).abs() < 1e-9);
        assert!(o.singular_values[2] < 1e-7);
    }
}
