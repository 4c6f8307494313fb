//! DETMAX (Mitchell 1974): exchange one pose at a time, adding the candidate
//! that raises `log det(M)` most and removing the design pose whose removal
//! lowers it least, with `M = sum_k J_k^T J_k`. Every trial uses the rank-m
//! block update `det(M +- J_c^T J_c) = det(M) det(I +- J_c M^-1 J_c^T)`
//! (m residuals per pose), never a full recomputation.

use super::candidates::CandidateSet;
use super::gains::{gains, largest_share, scores, Factor};
use nalgebra::DMatrix;

/// `log det` of a symmetric positive-definite matrix, `None` otherwise.
pub fn log_det(m: &DMatrix<f64>) -> Option<f64> {
    let ch = m.clone().cholesky()?;
    Some(2.0 * ch.l().diagonal().iter().map(|d| d.ln()).sum::<f64>())
}

/// `log det(I + sign * B G B^T)` for a block `B` and `G = M^-1`: the change
/// of `log det(M)` when `B` is added (`sign = 1`) or removed (`-1`).
/// `-inf` when the update leaves `M` singular.
pub fn update(g: &DMatrix<f64>, b: &DMatrix<f64>, sign: f64) -> f64 {
    let bg = b * g;
    let mut k = &bg * b.transpose() * sign;
    for i in 0..k.nrows() {
        k[(i, i)] += 1.0;
    }
    log_det(&k).unwrap_or(f64::NEG_INFINITY)
}

/// What the exchange did.
#[derive(Clone, Debug)]
pub struct DetmaxReport {
    /// The chosen candidates.
    pub design: Vec<usize>,
    /// `log det(M)` of the start and after every exchange.
    pub log_det_history: Vec<f64>,
    /// Exchanges made.
    pub exchanges: usize,
    /// Whether it stopped because no exchange improves the design.
    pub converged: bool,
    /// Candidate gains computed for the additions (the bounds spare the
    /// rest; scoring every candidate at every exchange would be
    /// `candidates x (exchanges + 1)`).
    pub scored: usize,
}

/// Candidates whose gains are computed per round of the best-first search.
const ROUND: usize = 256;

/// Upper bounds on every candidate's gain and trace at the current design
/// (infinite until first scored).
#[derive(Clone)]
struct Bounds {
    /// Bounds on `log det(I + B_c M^-1 B_c^T)`.
    gain: Vec<f64>,
    /// Bounds on `tr(B_c M^-1 B_c^T)`.
    trace: Vec<f64>,
}

impl Bounds {
    fn unknown(len: usize) -> Bounds {
        Bounds {
            gain: vec![f64::INFINITY; len],
            trace: vec![f64::INFINITY; len],
        }
    }

    fn reset(&mut self) {
        self.gain.fill(f64::INFINITY);
        self.trace.fill(f64::INFINITY);
    }
}

/// The candidate to add: the largest gain `log det(I + B_c M^-1 B_c^T)`
/// over the candidates outside the design (ties to the largest index),
/// with `M = L L^T` factorised in `f`. Candidates are scored best bound
/// first, in rounds, and the search stops once every bound left is below
/// the best gain found: the choice is the one full scoring would make.
/// Scored candidates' bounds become their gains and traces.
fn best_addition(
    cands: &CandidateSet,
    f: &Factor,
    in_design: &[bool],
    bounds: &mut Bounds,
    scored: &mut usize,
) -> Option<usize> {
    let mut order: Vec<usize> = (0..cands.len()).filter(|&c| !in_design[c]).collect();
    let bound = &bounds.gain;
    order.sort_by(|&a, &b| bound[b].total_cmp(&bound[a]).then(b.cmp(&a)));
    let mut best: Option<(f64, usize)> = None;
    for round in order.chunks(ROUND) {
        if let Some((g, _)) = best {
            // Margin for rounding in the gains and bounds.
            if bounds.gain[round[0]] < g - 1e-6 * (1.0 + g.abs()) {
                break;
            }
        }
        *scored += round.len();
        for (&c, s) in round.iter().zip(scores(cands, f, round, 1.0)) {
            bounds.gain[c] = s.gain;
            bounds.trace[c] = s.trace;
            if best.is_none_or(|(bg, bc)| s.gain.total_cmp(&bg).then(c.cmp(&bc)).is_gt()) {
                best = Some((s.gain, c));
            }
        }
    }
    best.map(|(_, c)| c)
}

/// Bounds after `remove` leaves the design factorised in `f` (whatever
/// joins it). With `C_R = B_R L^-T` and `s` the largest eigenvalue of `C_R
/// C_R^T`, each gain rises by at most the smaller of the loss of removing
/// `remove` there and `s / (1 - s)` times the candidate's trace, and each
/// trace grows by at most the factor `1 / (1 - s)`; a gain is also at most
/// `m ln(1 + t / m)` for its trace's bound `t` and `m` rows (docs/model.md).
/// The removed candidate's own bounds are unknown.
fn raise_bounds(bounds: &mut Bounds, cands: &CandidateSet, f: &Factor, remove: usize) {
    let loss = -gains(cands, f, &[remove], -1.0)[0];
    let s = largest_share(cands, f, remove);
    if !(s < 1.0) {
        // Removing it leaves `M` singular: no bound survives.
        bounds.reset();
        return;
    }
    let rho = s / (1.0 - s);
    let m = cands.rows() as f64;
    for (g, t) in bounds.gain.iter_mut().zip(bounds.trace.iter_mut()) {
        // A candidate never scored has no finite trace.
        *g += if t.is_finite() {
            loss.min(rho * *t)
        } else {
            loss
        };
        *t *= 1.0 + rho;
        // The gain is `sum ln(1 + lambda_i)` over the `m` eigenvalues of
        // `B_c M^-1 B_c^T`, whose sum is the trace: by concavity at most
        // `m ln(1 + t / m)`.
        if t.is_finite() {
            *g = g.min(m * (*t / m).ln_1p());
        }
    }
    bounds.gain[remove] = f64::INFINITY;
    bounds.trace[remove] = f64::INFINITY;
}

/// Run DETMAX from `start` (distinct candidate indices). A singular start
/// is regularised with a tiny ridge until it becomes non-singular.
///
/// Each exchange needs the candidate with the largest gain. Every
/// candidate's gain has an upper bound: after `M' = M + A^T A - R^T R`
/// (`A` added, `R` removed), `gain(M') <= gain(M) + loss_R(M)` with
/// `loss_R(M) = -log det(I - R M^-1 R^T)` (adding `A` only lowers gains;
/// removing `R` raises them by at most `loss_R`), and also by at most
/// `rho_R tr(B_c M^-1 B_c^T)` with `rho_R = s / (1 - s)`, `s` the largest
/// eigenvalue of `R M^-1 R^T`; so most candidates need no scoring once the
/// first exchange has scored them all.
pub fn detmax(cands: &CandidateSet, start: Vec<usize>, max_exchanges: usize) -> DetmaxReport {
    let n = cands.unknowns();
    let mut design = start;
    let mut in_design = vec![false; cands.len()];
    for &c in &design {
        in_design[c] = true;
    }
    let mut info = cands.information(&design);
    let ridge = 1e-9 * (0..n).map(|j| info[(j, j)]).sum::<f64>().max(1e-300) / n.max(1) as f64;
    // The factor of `m`, else of `m` with the ridge (and whether it took it).
    let factorise = |m: &DMatrix<f64>| match Factor::new(m) {
        Some(f) => Some((f, false)),
        None => Factor::new(&(m + DMatrix::identity(n, n) * ridge)).map(|f| (f, true)),
    };
    let log_det_of =
        |f: &Option<(Factor, bool)>| f.as_ref().map_or(f64::NEG_INFINITY, |f| f.0.log_det());
    let mut current = factorise(&info);
    let mut ridged = current.as_ref().is_some_and(|f| f.1);
    let mut history = vec![log_det_of(&current)];
    let mut bounds = Bounds::unknown(cands.len());
    let (mut exchanges, mut scored) = (0, 0);
    let mut converged = false;
    while exchanges < max_exchanges {
        let Some((f, r)) = current else {
            break;
        };
        if r != ridged {
            // The bounds hold between matrices regularised alike.
            bounds.reset();
            ridged = r;
        }
        let Some(add) = best_addition(cands, &f, &in_design, &mut bounds, &mut scored) else {
            converged = true;
            break;
        };
        let b = cands.block(add);
        let mut bigger = info.clone();
        bigger.gemm_tr(1.0, &b, &b, 1.0);
        let Some((f2, _)) = factorise(&bigger) else {
            break;
        };
        // Removal that lowers log det least, among the design and the added
        // pose (ties to the added pose, then the earliest in the design).
        let mut which = vec![add];
        which.extend_from_slice(&design);
        // The change of log det on removal is minus the loss: keep the largest.
        let changes = gains(cands, &f2, &which, -1.0);
        let mut best = 0;
        for (i, c) in changes.iter().enumerate().skip(1) {
            if *c > changes[best] {
                best = i;
            }
        }
        let remove = which[best];
        if remove == add {
            converged = true;
            break;
        }
        raise_bounds(&mut bounds, cands, &f, remove);
        let rb = cands.block(remove);
        bigger.gemm_tr(-1.0, &rb, &rb, 1.0);
        info = bigger;
        in_design[remove] = false;
        in_design[add] = true;
        let pos = design.iter().position(|&d| d == remove).expect("in design");
        design[pos] = add;
        exchanges += 1;
        current = factorise(&info);
        history.push(log_det_of(&current));
    }
    DetmaxReport {
        design,
        log_det_history: history,
        exchanges,
        converged,
        scored,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_set(k: usize, m: usize, n: usize) -> CandidateSet {
        // Deterministic pseudo-random blocks.
        let mut x = 0.123_f64;
        let data = (0..k * m * n)
            .map(|_| {
                x = (x * 3.7 + 0.31).fract();
                x - 0.5
            })
            .collect();
        CandidateSet::from_blocks(data, m, n)
    }

    #[test]
    fn block_update_equals_recomputation() {
        let c = random_set(40, 3, 6);
        let design: Vec<usize> = (0..5).collect();
        let info = c.information(&design);
        let g = info.clone().cholesky().unwrap().inverse();
        let f = Factor::new(&info).unwrap();
        for cand in [7, 20, 33] {
            let mut plus = info.clone();
            let b = c.block(cand);
            plus.gemm_tr(1.0, &b, &b, 1.0);
            let direct = log_det(&plus).unwrap() - log_det(&info).unwrap();
            assert!((update(&g, &b, 1.0) - direct).abs() < 1e-10);
            assert!((gains(&c, &f, &[cand], 1.0)[0] - direct).abs() < 1e-10);
        }
        let mut minus = info.clone();
        let b = c.block(2);
        minus.gemm_tr(-1.0, &b, &b, 1.0);
        let direct = log_det(&minus).unwrap() - log_det(&info).unwrap();
        assert!((update(&g, &b, -1.0) - direct).abs() < 1e-10);
    }

    /// DETMAX as first written: every candidate scored at every exchange
    /// with `G = M^-1`.
    fn detmax_scoring_all(cands: &CandidateSet, start: Vec<usize>, max: usize) -> Vec<usize> {
        let mut design = start;
        for _ in 0..max {
            let info = cands.information(&design);
            let g = info.clone().cholesky().unwrap().inverse();
            let add = (0..cands.len())
                .filter(|c| !design.contains(c))
                .max_by(|&a, &b| {
                    let (ga, gb) = (
                        update(&g, &cands.block(a), 1.0),
                        update(&g, &cands.block(b), 1.0),
                    );
                    ga.total_cmp(&gb)
                })
                .unwrap();
            let mut bigger = info.clone();
            bigger.gemm_tr(1.0, &cands.block(add), &cands.block(add), 1.0);
            let g2 = bigger.clone().cholesky().unwrap().inverse();
            let mut remove = add;
            let mut least = -update(&g2, &cands.block(add), -1.0);
            for &s in &design {
                let loss = -update(&g2, &cands.block(s), -1.0);
                if loss < least {
                    (least, remove) = (loss, s);
                }
            }
            if remove == add {
                break;
            }
            let pos = design.iter().position(|&d| d == remove).unwrap();
            design[pos] = add;
        }
        design
    }

    #[test]
    fn bounds_choose_what_scoring_every_candidate_chooses() {
        for (k, m, n, start) in [(600, 3, 8, 6), (900, 2, 12, 9), (400, 4, 10, 5)] {
            // Candidates of unequal strength (scaled 0.2 to 2.2), as real
            // poses are, so that the bounds spare some of the scoring.
            let mut c = random_set(k, m, n);
            for (i, v) in c.blocks_mut().iter_mut().enumerate() {
                *v *= 0.2 + 2.0 * ((i / (m * n)) as f64 * 0.618_034).fract();
            }
            let r = detmax(&c, (0..start).collect(), 200);
            assert!(r.converged && r.exchanges >= 4, "{} exchanges", r.exchanges);
            assert_eq!(r.design, detmax_scoring_all(&c, (0..start).collect(), 200));
            let all = k * (r.exchanges + 1);
            // Scoring goes in rounds of 256: at least one round was spared.
            assert!(r.scored + ROUND <= all, "{} of {all} scored", r.scored);
        }
    }

    #[test]
    fn raised_bounds_hold_over_exchanges() {
        let (k, m, n) = (300, 3, 8);
        let mut c = random_set(k, m, n);
        for (i, v) in c.blocks_mut().iter_mut().enumerate() {
            *v *= 0.2 + 2.0 * ((i / (m * n)) as f64 * 0.618_034).fract();
        }
        let all: Vec<usize> = (0..k).collect();
        let mut design: Vec<usize> = (0..8).collect();
        let mut f = Factor::new(&c.information(&design)).unwrap();
        let first = scores(&c, &f, &all, 1.0);
        let mut bounds = Bounds {
            gain: first.iter().map(|s| s.gain).collect(),
            trace: first.iter().map(|s| s.trace).collect(),
        };
        // The bounds of the loss term alone, as before the trace term, and
        // of both terms without the concavity bound.
        let mut loss_only = bounds.gain.clone();
        let mut additive = bounds.clone();
        let (mut rose, mut tighter, mut concave) = (0, 0, 0);
        // Four exchanges without rescoring: (in, out).
        for (add, remove) in [(100, 3), (150, 5), (200, 0), (250, 7)] {
            let loss = -gains(&c, &f, &[remove], -1.0)[0];
            loss_only.iter_mut().for_each(|x| *x += loss);
            let rho = {
                let share = largest_share(&c, &f, remove);
                share / (1.0 - share)
            };
            for (g, t) in additive.gain.iter_mut().zip(additive.trace.iter_mut()) {
                *g += if t.is_finite() {
                    loss.min(rho * *t)
                } else {
                    loss
                };
                *t *= 1.0 + rho;
            }
            raise_bounds(&mut bounds, &c, &f, remove);
            let before = gains(&c, &f, &all, 1.0);
            let pos = design.iter().position(|&d| d == remove).unwrap();
            design[pos] = add;
            f = Factor::new(&c.information(&design)).unwrap();
            let after = scores(&c, &f, &all, 1.0);
            for i in (8..k).filter(|i| !design.contains(i) && ![3, 5, 0, 7].contains(i)) {
                let (g, t) = (after[i].gain, after[i].trace);
                assert!(g <= bounds.gain[i] + 1e-12, "{i}: {g} > {}", bounds.gain[i]);
                assert!(
                    t <= bounds.trace[i] + 1e-12,
                    "{i}: {t} > {}",
                    bounds.trace[i]
                );
                rose += usize::from(g > before[i]);
                tighter += usize::from(bounds.gain[i] < loss_only[i] - 1e-9);
                concave += usize::from(bounds.gain[i] < additive.gain[i] - 1e-9);
            }
            assert_eq!(bounds.gain[remove], f64::INFINITY);
        }
        // Some gains rose, so bounds left at the old gains would be wrong;
        // the trace term tightens some bounds, and the concavity bound some
        // more.
        assert!(
            rose > 0 && tighter > 0 && concave > 0,
            "{rose} rose, {tighter} tighter, {concave} tighter by concavity"
        );
    }

    #[test]
    fn exchange_never_lowers_log_det() {
        let c = random_set(200, 3, 8);
        let r = detmax(&c, (0..6).collect(), 100);
        assert!(r.converged);
        assert!(r.exchanges > 0);
        for w in r.log_det_history.windows(2) {
            assert!(w[1] >= w[0] - 1e-12, "{} -> {}", w[0], w[1]);
        }
        let direct = log_det(&c.information(&r.design)).unwrap();
        assert!((direct - r.log_det_history.last().unwrap()).abs() < 1e-9);
    }
}
