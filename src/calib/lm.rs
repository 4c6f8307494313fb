//! Levenberg-Marquardt on normal equations (Moré's parameter scaling,
//! Nielsen's damping update). The problem supplies `J^T J` and `J^T r`
//! accumulated configuration by configuration, so `J` is never stored. A
//! step at which the model cannot be evaluated is rejected like a step that
//! raises the cost. The solver always returns a report with a reason.

use nalgebra::{DMatrix, DVector};

/// A nonlinear least-squares problem `min sum r(x)^2`.
pub trait LeastSquares {
    /// Number of unknowns.
    fn dim(&self) -> usize;
    /// Hard bounds `(lower, upper)` on the unknowns, if any: the solver
    /// never leaves them (steps are projected).
    fn bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        None
    }
    /// The cost, `J^T J` and `J^T r` at `x`.
    fn normal_equations(
        &self,
        x: &DVector<f64>,
    ) -> Result<(f64, DMatrix<f64>, DVector<f64>), String>;
}

/// Solver settings.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct LmOptions {
    /// Iteration limit (accepted or rejected steps).
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub ftol: f64,
    /// Stop when the scaled step is below this fraction of the scaled unknowns.
    pub xtol: f64,
    /// Stop when the largest cosine between the residual and a Jacobian
    /// column is below this.
    pub gtol: f64,
    /// Initial damping relative to the largest diagonal of `J^T J`.
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 200,
            ftol: 1e-10,
            xtol: 1e-13,
            gtol: 1e-13,
            initial_damping: 1e-9,
        }
    }
}

/// Why the solver stopped.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The residual is exactly zero.
    ZeroResidual,
    /// The relative cost reduction fell below `ftol`.
    CostConverged,
    /// The scaled step fell below `xtol`.
    StepConverged,
    /// The gradient (residual orthogonal to the Jacobian) fell below `gtol`.
    GradientConverged,
    /// The iteration limit was reached.
    MaxIterations,
    /// No step could lower the cost even with very large damping.
    NoProgress,
    /// The model cannot be evaluated at the start.
    NotComputableAtStart(String),
}

impl Termination {
    /// Whether this is a converged state.
    pub fn converged(&self) -> bool {
        matches!(
            self,
            Termination::ZeroResidual
                | Termination::CostConverged
                | Termination::StepConverged
                | Termination::GradientConverged
        )
    }
}

/// What the solver did.
#[derive(Clone, Debug)]
pub struct LmReport {
    /// The final unknowns.
    pub x: DVector<f64>,
    /// The final cost.
    pub cost: f64,
    /// Why it stopped.
    pub termination: Termination,
    /// Accepted steps.
    pub iterations: usize,
    /// Cost at the start and after every accepted step.
    pub cost_history: Vec<f64>,
    /// Steps rejected because the model could not be evaluated there.
    pub rejected_not_computable: usize,
    /// `J^T J` at the final unknowns (empty if the start was not computable).
    pub jtj: DMatrix<f64>,
}

/// Normal equations at a point: cost, `J^T J`, `J^T r`.
pub type NormalEquations = (f64, DMatrix<f64>, DVector<f64>);

/// Minimise from `x0`.
pub fn minimize(problem: &dyn LeastSquares, x0: DVector<f64>, opts: &LmOptions) -> LmReport {
    minimize_from(problem, x0, None, opts)
}

/// Minimise from `x0`, reusing its normal equations when the caller has
/// them already.
pub fn minimize_from(
    problem: &dyn LeastSquares,
    x0: DVector<f64>,
    start: Option<NormalEquations>,
    opts: &LmOptions,
) -> LmReport {
    let n = problem.dim();
    let bounds = problem.bounds();
    let mut x = x0;
    if let Some((lo, hi)) = &bounds {
        for i in 0..n {
            x[i] = x[i].clamp(lo[i], hi[i]);
        }
    }
    let start = match start {
        Some(s) => Ok(s),
        None => problem.normal_equations(&x),
    };
    let (mut cost, mut a, mut g) = match start {
        Ok(v) => v,
        Err(e) => {
            return LmReport {
                x,
                cost: f64::NAN,
                termination: Termination::NotComputableAtStart(e),
                iterations: 0,
                cost_history: vec![],
                rejected_not_computable: 0,
                jtj: DMatrix::zeros(0, 0),
            }
        }
    };
    macro_rules! report {
        ($x:expr, $cost:expr, $t:expr, $it:expr, $h:expr, $rej:expr) => {
            LmReport {
                x: $x,
                cost: $cost,
                termination: $t,
                iterations: $it,
                cost_history: $h,
                rejected_not_computable: $rej,
                jtj: a,
            }
        };
    }
    let mut history = vec![cost];
    if n == 0 || cost == 0.0 {
        return report!(x, cost, Termination::ZeroResidual, 0, history, 0);
    }
    // Moré scaling: running maximum of the column norms.
    let mut diag: Vec<f64> = (0..n).map(|j| a[(j, j)].max(1e-300)).collect();
    let mut mu = opts.initial_damping;
    let mut nu = 2.0;
    let mut iterations = 0;
    let mut rejected = 0;
    let mut tries = 0;
    loop {
        if tries >= opts.max_iterations {
            return report!(
                x,
                cost,
                Termination::MaxIterations,
                iterations,
                history,
                rejected
            );
        }
        tries += 1;
        // Gradient test: cosine between r and each column of J.
        let gmax = (0..n)
            .map(|j| g[j].abs() / (a[(j, j)].max(1e-300) * cost).sqrt())
            .fold(0.0, f64::max);
        if gmax <= opts.gtol {
            return report!(
                x,
                cost,
                Termination::GradientConverged,
                iterations,
                history,
                rejected
            );
        }
        // Solve (A + mu * D) dx = -g in scaled variables.
        let s: Vec<f64> = diag.iter().map(|d| 1.0 / d.sqrt()).collect();
        let mut m = DMatrix::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] = a[(i, j)] * s[i] * s[j];
            }
            m[(i, i)] += mu;
        }
        let rhs = DVector::from_fn(n, |i, _| -g[i] * s[i]);
        let Some(chol) = m.cholesky() else {
            mu *= nu;
            nu *= 2.0;
            continue;
        };
        let dy = chol.solve(&rhs);
        let mut dx = DVector::from_fn(n, |i, _| dy[i] * s[i]);
        if let Some((lo, hi)) = &bounds {
            // Projected step: the solver never leaves the bounds.
            for i in 0..n {
                dx[i] = (x[i] + dx[i]).clamp(lo[i], hi[i]) - x[i];
            }
        }
        let dy = DVector::from_fn(n, |i, _| dx[i] / s[i]);
        let xnorm: f64 = (0..n).map(|i| (x[i] / s[i]).powi(2)).sum::<f64>().sqrt();
        if dy.norm() <= opts.xtol * (xnorm + opts.xtol) {
            return report!(
                x,
                cost,
                Termination::StepConverged,
                iterations,
                history,
                rejected
            );
        }
        let xt = &x + &dx;
        // Predicted reduction of the quadratic model.
        let pred = -(2.0 * dx.dot(&g) + (&a * &dx).dot(&dx));
        // One pass gives the trial cost and, if it is accepted, the next
        // normal equations (most LM steps are accepted).
        match problem.normal_equations(&xt) {
            Ok((ct, a2, g2)) if ct.is_finite() && ct < cost => {
                let rho = if pred > 0.0 { (cost - ct) / pred } else { 1.0 };
                let rel = (cost - ct) / cost;
                x = xt;
                cost = ct;
                a = a2;
                g = g2;
                iterations += 1;
                history.push(cost);
                for (j, d) in diag.iter_mut().enumerate() {
                    *d = d.max(a[(j, j)]);
                }
                mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                nu = 2.0;
                if cost == 0.0 {
                    return report!(
                        x,
                        cost,
                        Termination::ZeroResidual,
                        iterations,
                        history,
                        rejected
                    );
                }
                if rel <= opts.ftol {
                    return report!(
                        x,
                        cost,
                        Termination::CostConverged,
                        iterations,
                        history,
                        rejected
                    );
                }
            }
            Ok(_) => {
                mu *= nu;
                nu *= 2.0;
            }
            Err(_) => {
                rejected += 1;
                mu *= nu;
                nu *= 2.0;
            }
        }
        if mu > 1e20 {
            return report!(
                x,
                cost,
                Termination::NoProgress,
                iterations,
                history,
                rejected
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as least squares: r = (10 (y - x^2), 1 - x), with the
    /// region x > 1.5 made non-computable to exercise step rejection.
    struct Rosen;
    impl LeastSquares for Rosen {
        fn dim(&self) -> usize {
            2
        }
        fn normal_equations(
            &self,
            x: &DVector<f64>,
        ) -> Result<(f64, DMatrix<f64>, DVector<f64>), String> {
            if x[0] > 1.5 {
                return Err("outside".into());
            }
            let r = DVector::from_vec(vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]]);
            let c = r.norm_squared();
            let j = DMatrix::from_row_slice(2, 2, &[-20.0 * x[0], 10.0, -1.0, 0.0]);
            Ok((c, j.transpose() * &j, j.transpose() * r))
        }
    }

    #[test]
    fn solves_rosenbrock_and_reports_why() {
        let rep = minimize(
            &Rosen,
            DVector::from_vec(vec![-1.2, 1.0]),
            &LmOptions::default(),
        );
        assert!(rep.termination.converged(), "{:?}", rep.termination);
        assert!(
            (rep.x[0] - 1.0).abs() < 1e-10 && (rep.x[1] - 1.0).abs() < 1e-10,
            "{}",
            rep.x
        );
        assert!(rep.cost_history.windows(2).all(|w| w[1] <= w[0]));
    }

    #[test]
    fn start_not_computable_is_reported() {
        let rep = minimize(
            &Rosen,
            DVector::from_vec(vec![2.0, 1.0]),
            &LmOptions::default(),
        );
        assert!(matches!(
            rep.termination,
            Termination::NotComputableAtStart(_)
        ));
    }
}
