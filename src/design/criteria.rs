//! The plan criteria (docs/model.md section 9, "Test-pose criteria"): D-optimality
//! (DETMAX, [`super::detmax`]), and the test-pose criteria `i` and `g`,
//! which minimise the mean and the maximum over an evaluation set of
//! `position_mm^2 + (rho * orientation_rad)^2`, the pose variance a
//! calibration at the design leaves (`rho`: the platform radius).
//!
//! Each evaluation pose `e` has a 6 x n map `E_e` from the plan's
//! column-scaled unknowns to the tool position (mm) and `rho` times the
//! rotation vector (rad); with `M` the design's information matrix, its
//! variance is `v_e = tr(E_e M^-1 E_e^T)`. The exchange starts from the
//! DETMAX design and swaps one pose at a time while the criterion falls.

use super::candidates::CandidateSet;
use super::predict::{sensitivities, PredictOptions};
use crate::robot::{Pose, Robot};
use nalgebra::{DMatrix, SymmetricEigen};

/// What a plan optimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// D-optimal: the largest `det(J^T J)` (DETMAX).
    D,
    /// The smallest mean pose variance over the evaluation set.
    I,
    /// The smallest maximum pose variance over the evaluation set.
    G,
}

/// The evaluation set of the `i` and `g` criteria: each pose's map `E_e`
/// (6 x n, column-scaled unknowns).
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// One map per reachable evaluation pose.
    pub maps: Vec<DMatrix<f64>>,
}

impl Evaluation {
    /// `v_e = tr(E_e G E_e^T)` at every evaluation pose, for `G = M^-1`.
    pub fn variances(&self, g: &DMatrix<f64>) -> Vec<f64> {
        self.maps
            .iter()
            .map(|e| (e * g).component_mul(e).sum())
            .collect()
    }
}

/// The platform radius `rho` (mm): the mean distance of the platform
/// joints `B_i` from the platform frame's origin. It turns the rotation
/// into a length in the `i` and `g` criteria.
pub fn platform_radius(robot: &Robot) -> f64 {
    robot.geometry.legs.iter().map(|l| l.b.norm()).sum::<f64>() / 6.0
}

/// The evaluation maps at `at` for unknowns that move the parameters by
/// `components` (index, weight; internal units) per column-scaled unit
/// times `scale`, and the evaluation poses (0-based) out of reach.
pub fn evaluation(
    robot: &Robot,
    components: &[Vec<(usize, f64)>],
    scale: &[f64],
    at: &[Pose],
    o: &PredictOptions,
) -> (Evaluation, Vec<usize>) {
    let mut index: Vec<usize> = components.iter().flatten().map(|c| c.0).collect();
    index.sort_unstable();
    index.dedup();
    let rho = platform_radius(robot);
    let (mut maps, mut unreachable) = (Vec::new(), Vec::new());
    for (k, s) in sensitivities(robot, &index, at, o).into_iter().enumerate() {
        let Some(s) = s else {
            unreachable.push(k);
            continue;
        };
        let mut e = DMatrix::zeros(6, components.len());
        for (j, (comp, f)) in components.iter().zip(scale).enumerate() {
            for &(p, w) in comp {
                let col = index.binary_search(&p).expect("collected");
                for r in 0..6 {
                    let unit = if r < 3 { 1.0 } else { rho };
                    e[(r, j)] += f * w * unit * s.params[(r, col)];
                }
            }
        }
        maps.push(e);
    }
    (Evaluation { maps }, unreachable)
}

impl Criterion {
    /// The criterion's value over the variances (mean or maximum; `d` has
    /// none here).
    pub fn value(self, v: &[f64]) -> f64 {
        match self {
            Criterion::D => f64::NAN,
            Criterion::I => v.iter().sum::<f64>() / v.len().max(1) as f64,
            Criterion::G => v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// Weights of the evaluation poses in the candidates' ranking: uniform
    /// for `i`; for `g`, concentrated on the poses near the maximum.
    fn weights(self, v: &[f64]) -> Vec<f64> {
        let n = v.len().max(1) as f64;
        match self {
            Criterion::G => {
                let max = self.value(v);
                let w: Vec<f64> = v.iter().map(|x| ((x - max) / (0.05 * max)).exp()).collect();
                let s: f64 = w.iter().sum();
                w.into_iter().map(|x| x / s).collect()
            }
            _ => vec![1.0 / n; v.len()],
        }
    }

    /// Candidates whose swaps are evaluated exactly per exchange.
    fn shortlist(self) -> usize {
        match self {
            Criterion::G => 16,
            _ => 4,
        }
    }
}

/// What the exchange did.
#[derive(Clone, Debug)]
pub struct ExchangeReport {
    /// The chosen candidates.
    pub design: Vec<usize>,
    /// The criterion at the start and after every exchange.
    pub history: Vec<f64>,
    /// Exchanges made.
    pub exchanges: usize,
    /// Whether it stopped because no swap lowers the criterion.
    pub converged: bool,
}

/// `M^-1` of a design, `None` when singular.
fn inverse(cands: &CandidateSet, design: &[usize]) -> Option<DMatrix<f64>> {
    cands.information(design).cholesky().map(|c| c.inverse())
}

/// A root `R` of `W = sum_e w_e E_e^T E_e` (`W = R R^T`).
fn weighted_root(eval: &Evaluation, w: &[f64], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n);
    for (e, &we) in eval.maps.iter().zip(w) {
        m.gemm_tr(we, e, e, 1.0);
    }
    let eig = SymmetricEigen::new(m);
    let mut r = eig.eigenvectors;
    for (j, l) in eig.eigenvalues.iter().enumerate() {
        r.column_mut(j).scale_mut(l.max(0.0).sqrt());
    }
    r
}

/// Every candidate's ranking score at `G = M^-1`: the fall of the
/// weighted criterion `tr(W M^-1)` when it joins, `tr(S^-1 V V^T)` with
/// `S = I + B G B^T` and `V = B G R` (`-inf` inside the design).
fn ranking(
    cands: &CandidateSet,
    g: &DMatrix<f64>,
    root: &DMatrix<f64>,
    in_design: &[bool],
) -> Vec<f64> {
    let gr = g * root;
    let chunks = crate::parallel::chunks(cands.len(), 512);
    crate::parallel::map_chunks(&chunks, |r| {
        r.map(|c| {
            if in_design[c] {
                return f64::NEG_INFINITY;
            }
            let b = cands.block(c);
            let p = &b * g;
            let mut s = &p * b.transpose();
            for i in 0..s.nrows() {
                s[(i, i)] += 1.0;
            }
            let v = &b * &gr;
            match s.cholesky() {
                Some(ch) => (ch.solve(&v).component_mul(&v)).sum(),
                None => f64::NEG_INFINITY,
            }
        })
        .collect::<Vec<_>>()
    })
    .into_iter()
    .flatten()
    .collect()
}

/// `G` after the block `b` joins (`sign = 1`) or leaves (`-1`): the
/// rank-m update `G - sign G B^T (I + sign B G B^T)^-1 B G`; `None` when
/// the result is singular.
fn updated(g: &DMatrix<f64>, b: &DMatrix<f64>, sign: f64) -> Option<DMatrix<f64>> {
    let u = g * b.transpose();
    let mut s = b * &u * sign;
    for i in 0..s.nrows() {
        s[(i, i)] += 1.0;
    }
    let ch = s.cholesky()?;
    let x = ch.solve(&u.transpose());
    Some(g - u * x * sign)
}

/// The best swap with `c` joining: the design pose whose leaving gives
/// the lowest criterion, with that value. With `G1` the inverse once `c`
/// has joined and `H_e = E_e G1`, removing `B` gives `G2 = G1 + U S^-1
/// U^T` (`U = G1 B^T`, `S = I - B G1 B^T`), so each variance rises by
/// `tr(T S^-1 T^T)` with `T = H_e B^T` (6 x m): no `n x n` work per
/// design pose beyond `U`.
fn best_removal(
    cands: &CandidateSet,
    eval: &Evaluation,
    criterion: Criterion,
    g: &DMatrix<f64>,
    c: usize,
    design: &[usize],
) -> Option<(f64, usize)> {
    let g1 = updated(g, &cands.block(c), 1.0)?;
    let h: Vec<DMatrix<f64>> = eval.maps.iter().map(|e| e * &g1).collect();
    let v1: Vec<f64> = h
        .iter()
        .zip(&eval.maps)
        .map(|(he, e)| he.component_mul(e).sum())
        .collect();
    let mut best: Option<(f64, usize)> = None;
    let mut v2 = vec![0.0; v1.len()];
    for &d in design {
        let b = cands.block(d);
        let mut s = -(&b * &g1 * b.transpose());
        for i in 0..s.nrows() {
            s[(i, i)] += 1.0;
        }
        let Some(ch) = s.cholesky() else {
            continue; // removing it leaves the design singular
        };
        for ((out, he), v) in v2.iter_mut().zip(&h).zip(&v1) {
            let tt = &b * he.transpose(); // T^T, m x 6
            *out = v + ch.solve(&tt).component_mul(&tt).sum();
        }
        let value = criterion.value(&v2);
        if best.is_none_or(|(bv, _)| value < bv) {
            best = Some((value, d));
        }
    }
    best
}

/// Swap poses of `start` (a non-singular design, DETMAX's) for candidates
/// while `criterion` (`i` or `g`) falls, at most `max_exchanges` times.
pub fn exchange(
    cands: &CandidateSet,
    eval: &Evaluation,
    criterion: Criterion,
    start: Vec<usize>,
    max_exchanges: usize,
) -> ExchangeReport {
    let n = cands.unknowns();
    let mut design = start;
    let mut in_design = vec![false; cands.len()];
    for &c in &design {
        in_design[c] = true;
    }
    let mut g = inverse(cands, &design);
    let mut history = vec![g
        .as_ref()
        .map_or(f64::INFINITY, |g| criterion.value(&eval.variances(g)))];
    let (mut exchanges, mut converged) = (0, false);
    while let Some(gm) = g.as_ref().filter(|_| exchanges < max_exchanges) {
        let current = *history.last().expect("start value");
        let root = weighted_root(eval, &criterion.weights(&eval.variances(gm)), n);
        let scores = ranking(cands, gm, &root, &in_design);
        let mut order: Vec<usize> = (0..cands.len()).filter(|&c| !in_design[c]).collect();
        order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
        let swaps: Vec<(f64, usize, usize)> = order
            .iter()
            .take(criterion.shortlist())
            .filter_map(|&c| {
                best_removal(cands, eval, criterion, gm, c, &design).map(|(v, d)| (v, c, d))
            })
            .collect();
        let best = swaps
            .into_iter()
            .min_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        let Some((v, add, remove)) = best.filter(|s| s.0 < current * (1.0 - 1e-9)) else {
            converged = true;
            break;
        };
        let pos = design.iter().position(|&d| d == remove).expect("in design");
        design[pos] = add;
        in_design[remove] = false;
        in_design[add] = true;
        exchanges += 1;
        // Recomputed, not updated, so that rounding does not build up.
        g = inverse(cands, &design);
        history.push(
            g.as_ref()
                .map_or(v, |g| criterion.value(&eval.variances(g))),
        );
    }
    ExchangeReport {
        design,
        history,
        exchanges,
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random candidates and evaluation maps.
    fn fixture(k: usize, m: usize, n: usize, poses: usize) -> (CandidateSet, Evaluation) {
        let mut x = 0.271_f64;
        let mut next = || {
            x = (x * 3.7 + 0.31).fract();
            x - 0.5
        };
        let mut data: Vec<f64> = (0..k * m * n).map(|_| next()).collect();
        for (i, v) in data.iter_mut().enumerate() {
            *v *= 0.2 + 2.0 * ((i / (m * n)) as f64 * 0.618_034).fract();
        }
        let maps = (0..poses)
            .map(|_| DMatrix::from_fn(6, n, |_, _| next()))
            .collect();
        (CandidateSet::from_blocks(data, m, n), Evaluation { maps })
    }

    #[test]
    fn rank_m_update_equals_recomputed_inverse() {
        let (c, _) = fixture(30, 3, 7, 1);
        let design: Vec<usize> = (0..6).collect();
        let g = inverse(&c, &design).unwrap();
        let mut with = design.clone();
        with.push(12);
        let direct = inverse(&c, &with).unwrap();
        let up = updated(&g, &c.block(12), 1.0).unwrap();
        assert!((up - &direct).abs().max() < 1e-10 * direct.abs().max());
        let down = updated(&direct, &c.block(12), -1.0).unwrap();
        assert!((down - &g).abs().max() < 1e-10 * g.abs().max());
    }

    #[test]
    fn ranking_score_is_the_fall_of_the_weighted_criterion() {
        let (c, e) = fixture(40, 3, 8, 5);
        let design: Vec<usize> = (0..6).collect();
        let mut in_design = vec![false; c.len()];
        design.iter().for_each(|&d| in_design[d] = true);
        let g = inverse(&c, &design).unwrap();
        let w = Criterion::I.weights(&e.variances(&g));
        let root = weighted_root(&e, &w, 8);
        let scores = ranking(&c, &g, &root, &in_design);
        for cand in [9, 21, 37] {
            let mut with = design.clone();
            with.push(cand);
            let fall = Criterion::I.value(&e.variances(&g))
                - Criterion::I.value(&e.variances(&inverse(&c, &with).unwrap()));
            assert!((scores[cand] - fall).abs() < 1e-9 * fall.abs(), "{cand}");
        }
        assert_eq!(scores[3], f64::NEG_INFINITY);
    }

    #[test]
    fn best_removal_is_the_best_swap_by_recomputation() {
        let (c, e) = fixture(60, 3, 8, 7);
        let design: Vec<usize> = (0..9).collect();
        let g = inverse(&c, &design).unwrap();
        for crit in [Criterion::I, Criterion::G] {
            let (v, d) = best_removal(&c, &e, crit, &g, 40, &design).unwrap();
            let swapped = |out: usize| {
                let mut s: Vec<usize> = design.iter().copied().filter(|&x| x != out).collect();
                s.push(40);
                crit.value(&e.variances(&inverse(&c, &s).unwrap()))
            };
            assert!(
                (v - swapped(d)).abs() < 1e-10 * v,
                "{crit:?}: {v} against {}",
                swapped(d)
            );
            for &other in &design {
                assert!(
                    swapped(other) >= v - 1e-10 * v,
                    "{crit:?}: {other} is better"
                );
            }
        }
    }

    #[test]
    fn exchange_lowers_its_criterion_monotonically() {
        let (c, e) = fixture(300, 3, 8, 20);
        for crit in [Criterion::I, Criterion::G] {
            let r = exchange(&c, &e, crit, (0..10).collect(), 200);
            assert!(r.converged && r.exchanges >= 3, "{crit:?}: {}", r.exchanges);
            for w in r.history.windows(2) {
                assert!(w[1] < w[0], "{crit:?}: {} -> {}", w[0], w[1]);
            }
            let direct = crit.value(&e.variances(&inverse(&c, &r.design).unwrap()));
            let last = *r.history.last().unwrap();
            assert!((direct - last).abs() < 1e-12 * last);
        }
    }
}
