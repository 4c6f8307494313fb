//! DETMAX (Mitchell 1974): exchange one pose at a time, adding the candidate
//! that raises `log det(M)` most and removing the design pose whose removal
//! lowers it least, with `M = sum_k J_k^T J_k`. Every trial uses the rank-m
//! block update `det(M +- J_c^T J_c) = det(M) det(I +- J_c M^-1 J_c^T)`
//! (m residuals per pose), never a full recomputation.

use nalgebra::{DMatrix, DMatrixView};

/// Column-scaled Jacobian blocks of every candidate pose, stacked.
#[derive(Clone, Debug)]
pub struct CandidateSet {
    /// `m` rows per candidate, one column per unknown.
    pub j: DMatrix<f64>,
    /// Rows per candidate.
    pub m: usize,
}

impl CandidateSet {
    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.j.nrows() / self.m.max(1)
    }

    /// Whether there are no candidates.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Candidate `c`'s block.
    pub fn block(&self, c: usize) -> DMatrixView<'_, f64> {
        self.j.rows(c * self.m, self.m)
    }

    /// Information matrix `sum J_c^T J_c` of a design.
    pub fn information(&self, design: &[usize]) -> DMatrix<f64> {
        let n = self.j.ncols();
        let mut m = DMatrix::zeros(n, n);
        for &c in design {
            let b = self.block(c);
            m.gemm_tr(1.0, &b, &b, 1.0);
        }
        m
    }
}

/// `log det` of a symmetric positive-definite matrix, `None` otherwise.
pub fn log_det(m: &DMatrix<f64>) -> Option<f64> {
    let ch = m.clone().cholesky()?;
    Some(2.0 * ch.l().diagonal().iter().map(|d| d.ln()).sum::<f64>())
}

/// `log det(I + sign * B G B^T)` for a block `B` and `G = M^-1`: the change
/// of `log det(M)` when `B` is added (`sign = 1`) or removed (`-1`).
/// `-inf` when the update leaves `M` singular.
pub fn update(g: &DMatrix<f64>, b: &DMatrixView<'_, f64>, sign: f64) -> f64 {
    let bg = b * g;
    let mut k = &bg * b.transpose() * sign;
    for i in 0..k.nrows() {
        k[(i, i)] += 1.0;
    }
    log_det(&k).unwrap_or(f64::NEG_INFINITY)
}

/// Gains of adding each candidate in `0..len` to the design with inverse
/// information `g`, computed in chunks (one matrix product per chunk) over
/// the available threads.
fn add_gains(cands: &CandidateSet, g: &DMatrix<f64>) -> Vec<f64> {
    let n = cands.len();
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(8);
    let per = n.div_ceil(threads.max(1));
    let work = |range: std::ops::Range<usize>| -> Vec<f64> {
        let mut out = Vec::with_capacity(range.len());
        const CHUNK: usize = 256;
        let mut start = range.start;
        while start < range.end {
            let end = (start + CHUNK).min(range.end);
            let rows = cands.j.rows(start * cands.m, (end - start) * cands.m);
            let jg = rows * g;
            for c in 0..end - start {
                let a = jg.rows(c * cands.m, cands.m);
                let b = rows.rows(c * cands.m, cands.m);
                let mut k = a * b.transpose();
                for i in 0..cands.m {
                    k[(i, i)] += 1.0;
                }
                out.push(log_det(&k).unwrap_or(f64::NEG_INFINITY));
            }
            start = end;
        }
        out
    };
    if threads < 2 || n < 512 {
        return work(0..n);
    }
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let r = (t * per).min(n)..((t + 1) * per).min(n);
                s.spawn(move || work(r))
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("gain thread panicked"))
            .collect()
    })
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
}

fn inverse(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    m.clone().cholesky().map(|c| c.inverse())
}

/// Run DETMAX from `start` (distinct candidate indices). A singular start
/// is regularised with a tiny ridge until it becomes non-singular.
pub fn detmax(cands: &CandidateSet, start: Vec<usize>, max_exchanges: usize) -> DetmaxReport {
    let n = cands.j.ncols();
    let mut design = start;
    let mut in_design = vec![false; cands.len()];
    for &c in &design {
        in_design[c] = true;
    }
    let mut info = cands.information(&design);
    let ridge = 1e-9 * (0..n).map(|j| info[(j, j)]).sum::<f64>().max(1e-300) / n.max(1) as f64;
    let regularised = |m: &DMatrix<f64>| {
        if log_det(m).is_some() {
            m.clone()
        } else {
            m + DMatrix::identity(n, n) * ridge
        }
    };
    let mut history = vec![log_det(&regularised(&info)).unwrap_or(f64::NEG_INFINITY)];
    let mut exchanges = 0;
    let mut converged = false;
    while exchanges < max_exchanges {
        let Some(g) = inverse(&regularised(&info)) else {
            break;
        };
        let gains = add_gains(cands, &g);
        let add = (0..cands.len())
            .filter(|&c| !in_design[c])
            .max_by(|&a, &b| gains[a].total_cmp(&gains[b]));
        let Some(add) = add else {
            converged = true;
            break;
        };
        let b = cands.block(add);
        let mut bigger = info.clone();
        bigger.gemm_tr(1.0, &b, &b, 1.0);
        let Some(g2) = inverse(&regularised(&bigger)) else {
            break;
        };
        // Removal that lowers log det least, among the design and the added pose.
        let mut best_remove = add;
        let mut best_loss = -update(&g2, &cands.block(add), -1.0);
        for &s in &design {
            let loss = -update(&g2, &cands.block(s), -1.0);
            if loss < best_loss {
                best_loss = loss;
                best_remove = s;
            }
        }
        if best_remove == add {
            converged = true;
            break;
        }
        let rb = cands.block(best_remove);
        bigger.gemm_tr(-1.0, &rb, &rb, 1.0);
        info = bigger;
        in_design[best_remove] = false;
        in_design[add] = true;
        let pos = design
            .iter()
            .position(|&d| d == best_remove)
            .expect("in design");
        design[pos] = add;
        exchanges += 1;
        history.push(log_det(&regularised(&info)).unwrap_or(f64::NEG_INFINITY));
    }
    DetmaxReport {
        design,
        log_det_history: history,
        exchanges,
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_set(k: usize, m: usize, n: usize) -> CandidateSet {
        // Deterministic pseudo-random blocks.
        let mut x = 0.123_f64;
        let j = DMatrix::from_fn(k * m, n, |_, _| {
            x = (x * 3.7 + 0.31).fract();
            x - 0.5
        });
        CandidateSet { j, m }
    }

    #[test]
    fn block_update_equals_recomputation() {
        let c = random_set(40, 3, 6);
        let design: Vec<usize> = (0..5).collect();
        let info = c.information(&design);
        let g = info.clone().cholesky().unwrap().inverse();
        for cand in [7, 20, 33] {
            let mut plus = info.clone();
            let b = c.block(cand);
            plus.gemm_tr(1.0, &b, &b, 1.0);
            let direct = log_det(&plus).unwrap() - log_det(&info).unwrap();
            assert!((update(&g, &b, 1.0) - direct).abs() < 1e-10);
            assert!((add_gains(&c, &g)[cand] - direct).abs() < 1e-10);
        }
        let mut minus = info.clone();
        let b = c.block(2);
        minus.gemm_tr(-1.0, &b, &b, 1.0);
        let direct = log_det(&minus).unwrap() - log_det(&info).unwrap();
        assert!((update(&g, &b, -1.0) - direct).abs() < 1e-10);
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
