//! Levenberg-Marquardt on normal equations (Moré's parameter scaling,
//! Nielsen's damping update). The problem supplies `J^T J` and `J^T r`
//! accumulated configuration by configuration, so `J` is never stored. A
//! step at which the model cannot be evaluated is rejected like a step that
//! raises the cost. The solver is a state ([`LevenbergMarquardt`]) whose
//! iteration is a sequence of named steps; it always ends with a
//! [`Termination`], and observers see every iteration (cost history,
//! progress).

use super::forms::EvalError;
use super::normal::{Bounds, NormalEquations, Problem};
use nalgebra::{DMatrix, DVector};

/// A nonlinear least-squares problem `min sum r(x)^2`.
pub trait LeastSquares: Sync {
    /// Number of unknowns.
    fn dim(&self) -> usize;
    /// Hard bounds on the unknowns, if any: the solver never leaves them
    /// (steps are projected).
    fn bounds(&self) -> Option<&Bounds>;
    /// The cost, `J^T J` and `J^T r` at `x`.
    fn normal_equations(&self, x: &DVector<f64>) -> Result<NormalEquations, EvalError>;
}

impl LeastSquares for Problem<'_> {
    fn dim(&self) -> usize {
        Problem::dim(self)
    }

    fn bounds(&self) -> Option<&Bounds> {
        Problem::bounds(self)
    }

    fn normal_equations(&self, x: &DVector<f64>) -> Result<NormalEquations, EvalError> {
        self.normal(x.as_slice(), super::blocks::Eval::WithJacobian)
    }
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
    /// Stop with a zero residual when the cost is at most this many times
    /// the residual count (0: only an exactly zero cost).
    pub zero_cost_per_residual: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 200,
            ftol: 1e-10,
            xtol: 1e-13,
            gtol: 1e-13,
            initial_damping: 1e-9,
            zero_cost_per_residual: 0.0,
        }
    }
}

/// For calibrations: a cost at most this many times the residual count is
/// zero: the RMS residual is below 1e-10 of the noise (of a millimetre
/// when unweighted). Rounding leaves about 5e-22 per residual with 600 mm
/// legs and 4 um sensors; below 1e-20 only rounding decides further steps.
pub const ZERO_COST_PER_RESIDUAL: f64 = 1e-20;

/// Why the solver stopped.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The residual is zero (to within 1e-10 of the noise per residual).
    ZeroResidual,
    /// The relative cost reduction fell below `ftol`: that of the last
    /// accepted step, or that of the Gauss-Newton step from the current
    /// point as its quadratic model predicts it (no step is then tried).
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
    NotComputableAtStart(#[serde(serialize_with = "as_text")] EvalError),
}

fn as_text<S: serde::Serializer>(e: &EvalError, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&e.to_string())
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

    /// Whether the solver reached a point at all (it may not have converged).
    pub fn usable(&self) -> bool {
        !matches!(self, Termination::NotComputableAtStart(_))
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
    /// Normal equations at the final unknowns (`None` if the start was
    /// not computable).
    pub normal: Option<NormalEquations>,
}

/// One iteration as an observer sees it.
#[derive(Clone, Copy, Debug)]
pub struct IterationRecord {
    /// Trial steps so far.
    pub tries: usize,
    /// Accepted steps so far.
    pub iterations: usize,
    /// Cost at the current point.
    pub cost: f64,
    /// Whether this trial was accepted.
    pub accepted: bool,
    /// Damping after the trial.
    pub damping: f64,
}

/// Something that watches the iterations (progress bars, logs).
pub trait Observer {
    /// Called after every trial step.
    fn observe(&mut self, record: &IterationRecord);
}

/// An observer that watches nothing.
pub struct Silent;

impl Observer for Silent {
    fn observe(&mut self, _: &IterationRecord) {}
}

/// The outcome of one trial step.
enum Trial {
    Better(NormalEquations),
    Worse,
    NotComputable,
}

/// The Levenberg-Marquardt state.
pub struct LevenbergMarquardt<'p, P: LeastSquares + ?Sized> {
    problem: &'p P,
    opts: LmOptions,
    x: DVector<f64>,
    normal: NormalEquations,
    /// Moré scaling: running maximum of the column norms squared.
    diag: Vec<f64>,
    mu: f64,
    nu: f64,
    iterations: usize,
    tries: usize,
    rejected: usize,
    history: Vec<f64>,
    /// Whether the current point's model has yet to be asked
    /// [`Self::model_converged`] (a rejected trial leaves the point, and
    /// so the answer, unchanged).
    model_unchecked: bool,
}

/// Minimise from `x0`.
pub fn minimize(problem: &dyn LeastSquares, x0: DVector<f64>, opts: &LmOptions) -> LmReport {
    minimize_from(problem, x0, None, opts, &mut Silent)
}

/// Minimise from `x0`, reusing its normal equations when the caller has
/// them already, with an observer.
pub fn minimize_from(
    problem: &dyn LeastSquares,
    x0: DVector<f64>,
    start: Option<NormalEquations>,
    opts: &LmOptions,
    observer: &mut dyn Observer,
) -> LmReport {
    match LevenbergMarquardt::start(problem, x0, start, opts) {
        Ok(lm) => lm.run(observer),
        Err(report) => *report,
    }
}

/// The damping's factor after an accepted step with gain ratio `rho`
/// (actual over predicted reduction): a third wherever the model predicted
/// at least a quarter of the reduction, else Nielsen's smooth rule, which
/// raises it as `rho` falls towards 0. Nielsen's rule alone barely lowers
/// the damping at `rho` near 0.6; along a curved valley (a weak direction
/// whose eigenvalue is far below the damping) that holds the step at a
/// fraction of what the model allows, and the solve crawls: 187 accepted
/// steps, against 7 with this rule, on a three-reflector calibration at
/// condition number 7.5e4.
fn damping_factor(rho: f64) -> f64 {
    if rho > 0.25 {
        1.0 / 3.0
    } else {
        (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3))
    }
}

impl<'p, P: LeastSquares + ?Sized> LevenbergMarquardt<'p, P> {
    /// The state at `x0` (projected onto the bounds), or the report of a
    /// start that cannot be evaluated.
    pub fn start(
        problem: &'p P,
        x0: DVector<f64>,
        start: Option<NormalEquations>,
        opts: &LmOptions,
    ) -> Result<Self, Box<LmReport>> {
        let mut x = x0;
        if let Some(b) = problem.bounds() {
            for i in 0..x.len() {
                x[i] = x[i].clamp(b.lower[i], b.upper[i]);
            }
        }
        let normal = match start.map_or_else(|| problem.normal_equations(&x), Ok) {
            Ok(n) => n,
            Err(e) => {
                return Err(Box::new(LmReport {
                    x,
                    cost: f64::NAN,
                    termination: Termination::NotComputableAtStart(e),
                    iterations: 0,
                    cost_history: vec![],
                    rejected_not_computable: 0,
                    normal: None,
                }))
            }
        };
        let diag = (0..x.len())
            .map(|j| normal.jtj[(j, j)].max(1e-300))
            .collect();
        Ok(LevenbergMarquardt {
            problem,
            opts: *opts,
            history: vec![normal.cost],
            model_unchecked: true,
            x,
            normal,
            diag,
            mu: opts.initial_damping,
            nu: 2.0,
            iterations: 0,
            tries: 0,
            rejected: 0,
        })
    }

    /// Iterate until a termination.
    pub fn run(mut self, observer: &mut dyn Observer) -> LmReport {
        let zero =
            self.normal.cost <= self.opts.zero_cost_per_residual * self.normal.residuals as f64;
        let termination = if self.x.is_empty() || zero {
            Termination::ZeroResidual
        } else {
            loop {
                if let Some(t) = self.next_iter(observer) {
                    break t;
                }
            }
        };
        self.report(termination)
    }

    /// One trial step; `Some` when the solver stops.
    pub fn next_iter(&mut self, observer: &mut dyn Observer) -> Option<Termination> {
        if self.tries >= self.opts.max_iterations {
            return Some(Termination::MaxIterations);
        }
        self.tries += 1;
        if self.gradient_converged() {
            return Some(Termination::GradientConverged);
        }
        if std::mem::take(&mut self.model_unchecked) && self.model_converged() {
            return Some(Termination::CostConverged);
        }
        let Some(dx) = self.damped_step() else {
            self.increase_damping();
            return None;
        };
        if self.step_converged(&dx) {
            return Some(Termination::StepConverged);
        }
        let xt = &self.x + &dx;
        let pred = self.predicted_reduction(&dx);
        let (accepted, done) = match self.evaluate(&xt) {
            Trial::Better(n) => (true, self.accept(xt, n, pred)),
            Trial::Worse => (false, self.increase_damping()),
            Trial::NotComputable => {
                self.rejected += 1;
                (false, self.increase_damping())
            }
        };
        observer.observe(&IterationRecord {
            tries: self.tries,
            iterations: self.iterations,
            cost: self.normal.cost,
            accepted,
            damping: self.mu,
        });
        done
    }

    /// Gradient test: the cosine between `r` and each column of `J`.
    fn gradient_converged(&self) -> bool {
        let (a, g, cost) = (&self.normal.jtj, &self.normal.jtr, self.normal.cost);
        let gmax = (0..self.x.len())
            .map(|j| g[j].abs() / (a[(j, j)].max(1e-300) * cost).sqrt())
            .fold(0.0, f64::max);
        gmax <= self.opts.gtol
    }

    fn scales(&self) -> Vec<f64> {
        self.diag.iter().map(|d| 1.0 / d.sqrt()).collect()
    }

    /// Whether no step can lower the cost by more than `ftol` of it: the
    /// reduction of the quadratic model at its own minimum (the
    /// Gauss-Newton step) is below `ftol * cost`. Asked once per point
    /// (the start and each accepted step) before a trial, it ends the
    /// search where a further trial could only move the cost by its
    /// rounding (each trial costs a full pass of the normal equations).
    fn model_converged(&self) -> bool {
        if self.reduction_floor(1e-12) > 2.0 * self.opts.ftol * self.normal.cost {
            // The exact test below would answer `false`: skip its factorisation.
            return false;
        }
        self.step_with_damping(1e-12)
            .is_some_and(|dx| self.predicted_reduction(&dx) <= self.opts.ftol * self.normal.cost)
    }

    /// A lower bound on the reduction predicted for the damped step with
    /// damping `mu`, without solving for it: in scaled variables (`A`,
    /// `g`), the step `-(A + mu I)^-1 g` predicts `g^T (A + mu I)^-1 (A +
    /// 2 mu I) (A + mu I)^-1 g >= |g|^2 / (lambda_max + mu)`, and
    /// `lambda_max <= trace A`. Zero with bounds, which can shorten the
    /// step.
    fn reduction_floor(&self, mu: f64) -> f64 {
        if self.problem.bounds().is_some() {
            return 0.0;
        }
        let s = self.scales();
        let (a, g) = (&self.normal.jtj, &self.normal.jtr);
        let n = self.x.len();
        let gg: f64 = (0..n).map(|i| (g[i] * s[i]).powi(2)).sum();
        let trace: f64 = (0..n).map(|i| a[(i, i)] * s[i] * s[i]).sum();
        let floor = gg / (trace + mu);
        if floor.is_finite() {
            floor
        } else {
            0.0
        }
    }

    /// Solve `(A + mu D) dx = -g` in scaled variables and project onto the
    /// bounds; `None` when the damped matrix is not positive definite.
    fn damped_step(&self) -> Option<DVector<f64>> {
        self.step_with_damping(self.mu)
    }

    /// [`Self::damped_step`] with damping `mu`.
    fn step_with_damping(&self, mu: f64) -> Option<DVector<f64>> {
        let n = self.x.len();
        let s = self.scales();
        let (a, g) = (&self.normal.jtj, &self.normal.jtr);
        // Column by column, as nalgebra stores it.
        let mut m = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * s[i] * s[j]);
        for i in 0..n {
            m[(i, i)] += mu;
        }
        let rhs = DVector::from_fn(n, |i, _| -g[i] * s[i]);
        let dy = m.cholesky()?.solve(&rhs);
        let mut dx = DVector::from_fn(n, |i, _| dy[i] * s[i]);
        if let Some(b) = self.problem.bounds() {
            for i in 0..n {
                dx[i] = (self.x[i] + dx[i]).clamp(b.lower[i], b.upper[i]) - self.x[i];
            }
        }
        Some(dx)
    }

    /// The scaled step is below `xtol` of the scaled unknowns.
    fn step_converged(&self, dx: &DVector<f64>) -> bool {
        let s = self.scales();
        let n = self.x.len();
        let dy: f64 = (0..n).map(|i| (dx[i] / s[i]).powi(2)).sum::<f64>().sqrt();
        let xnorm: f64 = (0..n)
            .map(|i| (self.x[i] / s[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        dy <= self.opts.xtol * (xnorm + self.opts.xtol)
    }

    /// Reduction of the quadratic model for step `dx`.
    fn predicted_reduction(&self, dx: &DVector<f64>) -> f64 {
        -(2.0 * dx.dot(&self.normal.jtr) + (&self.normal.jtj * dx).dot(dx))
    }

    /// One pass gives the trial cost and, if it is accepted, the next
    /// normal equations (most steps are accepted).
    fn evaluate(&self, xt: &DVector<f64>) -> Trial {
        match self.problem.normal_equations(xt) {
            Ok(n) if n.cost.is_finite() && n.cost < self.normal.cost => Trial::Better(n),
            Ok(_) => Trial::Worse,
            Err(_) => Trial::NotComputable,
        }
    }

    /// Move to an accepted trial point; `Some` when that converges.
    fn accept(&mut self, xt: DVector<f64>, n: NormalEquations, pred: f64) -> Option<Termination> {
        let cost = self.normal.cost;
        let rho = if pred > 0.0 {
            (cost - n.cost) / pred
        } else {
            1.0
        };
        let rel = (cost - n.cost) / cost;
        self.x = xt;
        self.normal = n;
        self.iterations += 1;
        self.history.push(self.normal.cost);
        self.model_unchecked = true;
        for (j, d) in self.diag.iter_mut().enumerate() {
            *d = d.max(self.normal.jtj[(j, j)]);
        }
        self.mu *= damping_factor(rho);
        self.nu = 2.0;
        if self.normal.cost <= self.opts.zero_cost_per_residual * self.normal.residuals as f64 {
            Some(Termination::ZeroResidual)
        } else if rel <= self.opts.ftol {
            Some(Termination::CostConverged)
        } else {
            None
        }
    }

    /// Raise the damping after a rejected trial; `Some` when it is hopeless.
    fn increase_damping(&mut self) -> Option<Termination> {
        self.mu *= self.nu;
        self.nu *= 2.0;
        (self.mu > 1e20).then_some(Termination::NoProgress)
    }

    fn report(self, termination: Termination) -> LmReport {
        LmReport {
            cost: self.normal.cost,
            x: self.x,
            termination,
            iterations: self.iterations,
            cost_history: self.history,
            rejected_not_computable: self.rejected,
            normal: Some(self.normal),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::forms::EvalFailure;

    /// Rosenbrock as least squares: r = (10 (y - x^2), 1 - x), with the
    /// region x > 1.5 made non-computable to exercise step rejection.
    struct Rosen;
    impl LeastSquares for Rosen {
        fn dim(&self) -> usize {
            2
        }
        fn bounds(&self) -> Option<&Bounds> {
            None
        }
        fn normal_equations(&self, x: &DVector<f64>) -> Result<NormalEquations, EvalError> {
            if x[0] > 1.5 {
                return Err(EvalFailure::NonFinite.at(0));
            }
            let r = DVector::from_vec(vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]]);
            let j = DMatrix::from_row_slice(2, 2, &[-20.0 * x[0], 10.0, -1.0, 0.0]);
            let jtj = j.transpose() * &j;
            Ok(NormalEquations {
                cost: r.norm_squared(),
                diag_before: jtj.diagonal(),
                diag_after_latent: jtj.diagonal(),
                jtj,
                jtr: j.transpose() * r,
                residuals: 2,
                records: None,
            })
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

    /// The floor that lets the convergence test skip its factorisation is
    /// below the reduction the solved step predicts, at points near and
    /// far from the minimum and for small and large damping; at each of
    /// these points (none a minimum) the skip is taken.
    #[test]
    fn the_reduction_floor_is_below_every_predicted_reduction() {
        let opts = LmOptions::default();
        let mut skipped = 0;
        for (x, y) in [
            (-1.2, 1.0),
            (0.3, -0.4),
            (0.9, 0.8),
            (1.0 + 1e-7, 1.0),
            (1.4, 0.2),
        ] {
            let lm = LevenbergMarquardt::start(&Rosen, DVector::from_vec(vec![x, y]), None, &opts)
                .unwrap_or_else(|_| panic!("computable at ({x}, {y})"));
            for mu in [1e-12, 1e-3, 1.0, 1e3] {
                let floor = lm.reduction_floor(mu);
                let pred = lm.predicted_reduction(&lm.step_with_damping(mu).unwrap());
                assert!(
                    floor > 0.0 && floor <= pred,
                    "({x}, {y}), mu {mu}: {floor} > {pred}"
                );
            }
            if lm.reduction_floor(1e-12) > 2.0 * opts.ftol * lm.normal.cost {
                skipped += 1;
            }
        }
        assert_eq!(
            skipped, 5,
            "every one of these points is far from converged"
        );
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
        assert!(!rep.termination.usable());
    }
}
