//! The inner fit of the general formulation: with the parameters held, the
//! platform pose of every configuration (and the lock values of every
//! experiment) that best explain the readings, by damped Gauss-Newton.
//! The result is cached per unit with the stamp of the parameters, so a
//! pass over the data solves each unit once, warm-started from the
//! previous parameters' solution.

use super::{General, UnitState};
use crate::calib::blocks::{ConfigWork, Eval};
use crate::calib::forms::EvalFailure;
use crate::calib::model::CalibModel;
use crate::method::DeviceKind;
use crate::robot::Pose;
use crate::rotation::{exp_so3, kabsch};
use nalgebra::{DMatrix, DVector, Matrix6, Vector3, Vector6};

/// Gauss-Newton iterations of one pose or experiment fit at most.
const MAX_ITERATIONS: usize = 100;

/// The pose update `(p + dp, exp(dw) R)`.
fn retract(x: &Pose, d: &Vector6<f64>) -> Pose {
    Pose {
        r: exp_so3(&Vector3::new(d[3], d[4], d[5])) * x.r,
        p: x.p + Vector3::new(d[0], d[1], d[2]),
    }
}

/// Whether a step no longer changes the pose beyond rounding.
fn negligible(d: &Vector6<f64>, x: &Pose) -> bool {
    let dp = Vector3::new(d[0], d[1], d[2]).norm();
    let dw = Vector3::new(d[3], d[4], d[5]).norm();
    dp <= 1e-13 * (1.0 + x.p.norm()) && dw <= 1e-14
}

/// `U^T U` (its lower triangle, all that [`damped`] reads; the rest zero)
/// and `U^T r` of a configuration's rows.
fn normal6(work: &ConfigWork) -> (Matrix6<f64>, Vector6<f64>) {
    // By columns, as `Matrix6::from` reads it: `h[j][i]` is entry (i, j).
    let mut h = [[0.0; 6]; 6];
    let mut g = [0.0; 6];
    for (u, r) in work.jz.chunks_exact(6).zip(&work.r) {
        for i in 0..6 {
            for j in 0..=i {
                h[j][i] += u[i] * u[j];
            }
            g[i] += u[i] * r;
        }
    }
    (Matrix6::from(h), Vector6::from(g))
}

/// A pose fit stops when the undamped Gauss-Newton step `d` is predicted
/// to lower the configuration's cost `r^T r` by at most this fraction (the
/// quadratic model's gain, `-g.d = g^T H^-1 g`, with `g = U^T r` and `H =
/// U^T U`): the cost is then within 1e-12 of its least over the pose, or
/// of its rounding when that is larger. That is 100 times below the outer
/// solver's `ftol`, and the outer step is exact to first order in the rest
/// (the Schur complement accounts for the pose's gradient).
const SETTLED: f64 = 1e-12;

/// The contraction of the predicted gain per Gauss-Newton step assumed
/// before one is seen. Poses near their minimum contract by 1e-11 to 1e-8
/// per step (small residuals); far from it, or with large residuals, by
/// 1e-4 or less, which the observed ratio then shows.
const FIRST_CONTRACTION: f64 = 1e-10;

/// Whether the step with relative predicted gain `gain` will likely land
/// on a settled pose: the gain after it, `gain` times the contraction of
/// the last undamped step (or [`FIRST_CONTRACTION`]), is below
/// [`SETTLED`]. Only the speed depends on this guess: a wrong one costs
/// the Jacobian part of one evaluation, or one more evaluation.
fn likely_last(gain: f64, previous: Option<f64>) -> bool {
    let contraction = previous.map_or(FIRST_CONTRACTION, |p| (gain / p).min(1.0));
    gain * contraction <= SETTLED
}

/// `-(H + mu diag(H))^-1 g`, or `None` when singular.
fn damped(h: &Matrix6<f64>, g: &Vector6<f64>, mu: f64) -> Option<Vector6<f64>> {
    let mut a = *h;
    for i in 0..6 {
        a[(i, i)] *= 1.0 + mu;
    }
    crate::calib::chol6::Chol6::new(&a).map(|c| -c.solve(g))
}

/// A unit's fitted unknowns, and whether `work` holds the rows at them.
pub(super) struct Fitted {
    pub pose: Pose,
    pub locks: Vec<f64>,
    /// The fit ended on an evaluation at `pose` in the requested mode, so
    /// `work` already holds the configuration's rows there.
    pub rows_ready: bool,
}

/// One Gauss-Newton step of an experiment: the poses' and the lock values'
/// updates, and the cost reduction its quadratic model predicts.
struct ExperimentStep {
    dx: Vec<Vector6<f64>>,
    dc: DVector<f64>,
    predicted: f64,
}

impl General<'_> {
    /// The fitted pose of configuration `k` and its experiment's lock
    /// values at the parameters of `model`; a fit run by this call
    /// evaluates in `mode`, so its last evaluation can serve the caller.
    pub(super) fn solved(
        &self,
        model: &CalibModel,
        k: usize,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<Fitted, EvalFailure> {
        let (u, pos) = self.unit_of[k];
        let mut st = self.cache[u]
            .lock()
            .expect("no thread panics while holding a pose cache");
        let mut rows_ready = false;
        if st.stamp != model.stamp {
            rows_ready = self.solve_unit(model, u, &mut st, work, mode)?;
            st.stamp = model.stamp;
        }
        let pose = match st.single {
            Some(p) => p,
            None => st.poses[pos],
        };
        let locks = if st.locks.is_empty() {
            Vec::new()
        } else {
            st.locks.clone()
        };
        Ok(Fitted {
            pose,
            locks,
            rows_ready,
        })
    }

    /// Fit unit `u`; whether `work` holds the rows at the fitted pose.
    fn solve_unit(
        &self,
        model: &CalibModel,
        u: usize,
        st: &mut UnitState,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<bool, EvalFailure> {
        let Some(e) = &self.experiments else {
            let x0 = st.single.unwrap_or_else(|| self.initial_pose(model, u));
            let (pose, ready) = self.fit_config(model, u, x0, work, mode)?;
            st.single = Some(pose);
            return Ok(ready);
        };
        let configs = &e.groups[u];
        if st.poses.len() != configs.len() {
            st.poses = configs
                .iter()
                .map(|&k| self.initial_pose(model, k))
                .collect();
        }
        if st.locks.len() != e.slots {
            st.locks = self.initial_locks(model, configs, &st.poses)?;
        }
        self.fit_experiment(model, configs, st, work)?;
        Ok(false)
    }

    /// A first guess of configuration `k`'s pose from its readings: through
    /// the device's pose, a fit to three or more target points, or the
    /// home pose.
    fn initial_pose(&self, model: &CalibModel, k: usize) -> Pose {
        match self.device_kind {
            DeviceKind::Pose => {
                let a0 = Pose {
                    r: model.ra0,
                    p: model.a0,
                };
                let b0 = Pose {
                    r: model.rb0,
                    p: model.b0,
                };
                a0.compose(&self.device[k]).compose(&b0.inverse())
            }
            DeviceKind::Points if self.point_count >= 3 => {
                let seen: Vec<usize> = (0..self.point_count).filter(|&j| self.seen(k, j)).collect();
                let measured: Vec<Vector3<f64>> = seen
                    .iter()
                    .map(|&j| model.a0 + model.ra0 * self.points[k * self.point_count + j])
                    .collect();
                let target: Vec<Vector3<f64>> = seen.iter().map(|&j| model.points[j]).collect();
                if seen.len() < 3 {
                    return self.home;
                }
                kabsch(&target, &measured).map_or(self.home, |(r, p)| Pose { r, p })
            }
            _ => self.home,
        }
    }

    /// Damped Gauss-Newton on one configuration's pose. A rejected trial
    /// keeps the normal equations of the current pose, so it costs one
    /// evaluation. The fit stops at an evaluated pose when the undamped
    /// step's predicted gain is below [`SETTLED`] of the cost, or after a
    /// negligible step. A trial predicted to be the last is evaluated in
    /// `mode` ([`likely_last`]); when it is, `work` holds the rows at the
    /// returned pose (`true`). The mode of a trial never changes its
    /// residuals, so the fitted pose does not depend on the prediction.
    fn fit_config(
        &self,
        model: &CalibModel,
        k: usize,
        x0: Pose,
        work: &mut ConfigWork,
        mode: Eval,
    ) -> Result<(Pose, bool), EvalFailure> {
        let mut x = x0;
        self.rows(model, k, &x, &[], work, Eval::Residuals)?;
        let mut cost = work.sum_squares();
        let (mut h, mut g) = normal6(work);
        let mut ready = !mode.jacobian();
        let mut previous_gain = None;
        let mut mu = 0.0;
        for _ in 0..MAX_ITERATIONS {
            let d = damped(&h, &g, mu).ok_or(EvalFailure::SingularPoseFit)?;
            let predicted = -g.dot(&d);
            if mu == 0.0 && predicted <= SETTLED * cost {
                return Ok((x, ready)); // also a zero cost
            }
            let gain = predicted / cost;
            if negligible(&d, &x) {
                return Ok((retract(&x, &d), false));
            }
            let xt = retract(&x, &d);
            let trial = if likely_last(gain, previous_gain) {
                mode
            } else {
                Eval::Residuals
            };
            let better =
                self.rows(model, k, &xt, &[], work, trial).is_ok() && work.sum_squares() <= cost;
            if better {
                x = xt;
                cost = work.sum_squares();
                (h, g) = normal6(work);
                ready = trial == mode;
                previous_gain = (mu == 0.0).then_some(gain);
                mu = if mu < 1e-9 { 0.0 } else { mu / 10.0 };
            } else {
                ready = false;
                mu = (mu * 10.0).max(1e-6);
                if mu > 1e12 {
                    return Ok((x, false)); // no step lowers the cost: the minimum
                }
            }
        }
        Err(EvalFailure::PoseFitDiverged)
    }

    /// The lock values at the first guesses: the mean of each constrained
    /// joint over the experiment's configurations.
    fn initial_locks(
        &self,
        model: &CalibModel,
        configs: &[usize],
        poses: &[Pose],
    ) -> Result<Vec<f64>, EvalFailure> {
        let locked: Vec<(usize, usize)> = self
            .kinds
            .iter()
            .filter_map(|k| match *k {
                super::RowKind::Lock { leg, joint, .. } => Some((leg, joint)),
                _ => None,
            })
            .collect();
        let mut sums = vec![0.0; locked.len()];
        for (pos, _) in configs.iter().enumerate() {
            for (s, &(leg, joint)) in locked.iter().enumerate() {
                sums[s] += super::rows::LegState::at(model, leg, &poses[pos])?.q[joint];
            }
        }
        Ok(sums.iter().map(|s| s / configs.len() as f64).collect())
    }

    /// Damped Gauss-Newton on an experiment's poses and lock values (the
    /// poses eliminated by a Schur complement at every step).
    fn fit_experiment(
        &self,
        model: &CalibModel,
        configs: &[usize],
        st: &mut UnitState,
        work: &mut ConfigWork,
    ) -> Result<(), EvalFailure> {
        let mut cost = self.experiment_cost(model, configs, &st.poses, &st.locks, work)?;
        let mut mu = 0.0;
        for _ in 0..MAX_ITERATIONS {
            let ExperimentStep { dx, dc, predicted } =
                self.experiment_step(model, configs, st, mu, work)?;
            if mu == 0.0 && predicted <= SETTLED * cost {
                return Ok(()); // also a zero cost
            }
            let small = dx.iter().zip(&st.poses).all(|(d, x)| negligible(d, x))
                && dc.iter().all(|d| d.abs() <= 1e-14 * (1.0 + d.abs()));
            let poses: Vec<Pose> = st
                .poses
                .iter()
                .zip(&dx)
                .map(|(x, d)| retract(x, d))
                .collect();
            let locks: Vec<f64> = st.locks.iter().zip(dc.iter()).map(|(c, d)| c + d).collect();
            if small {
                st.poses = poses;
                st.locks = locks;
                return Ok(());
            }
            match self.experiment_cost(model, configs, &poses, &locks, work) {
                Ok(c) if c <= cost => {
                    (st.poses, st.locks, cost) = (poses, locks, c);
                    mu = if mu < 1e-9 { 0.0 } else { mu / 10.0 };
                }
                _ => {
                    mu = (mu * 10.0).max(1e-6);
                    if mu > 1e12 {
                        return Ok(());
                    }
                }
            }
        }
        Err(EvalFailure::PoseFitDiverged)
    }

    fn experiment_cost(
        &self,
        model: &CalibModel,
        configs: &[usize],
        poses: &[Pose],
        locks: &[f64],
        work: &mut ConfigWork,
    ) -> Result<f64, EvalFailure> {
        let mut cost = 0.0;
        for (pos, &k) in configs.iter().enumerate() {
            self.rows(model, k, &poses[pos], locks, work, Eval::Residuals)?;
            cost += work.sum_squares();
        }
        Ok(cost)
    }

    /// One damped Gauss-Newton step of an experiment's poses and locks, with
    /// the cost reduction its quadratic model predicts (`-g.d`).
    fn experiment_step(
        &self,
        model: &CalibModel,
        configs: &[usize],
        st: &UnitState,
        mu: f64,
        work: &mut ConfigWork,
    ) -> Result<ExperimentStep, EvalFailure> {
        let s = st.locks.len();
        let mut reduced = DMatrix::zeros(s, s);
        let mut rhs = DVector::zeros(s);
        let mut g_locks = DVector::zeros(s);
        let mut blocks = Vec::with_capacity(configs.len());
        for (pos, &k) in configs.iter().enumerate() {
            self.rows(model, k, &st.poses[pos], &st.locks, work, Eval::Residuals)?;
            let (mut h, g) = normal6(work);
            h.fill_upper_triangle_with_lower_triangle();
            for i in 0..6 {
                h[(i, i)] *= 1.0 + mu;
            }
            let hinv = h.try_inverse().ok_or(EvalFailure::SingularPoseFit)?;
            let mut y = DMatrix::<f64>::zeros(6, s);
            let mut cc = DMatrix::<f64>::zeros(s, s);
            let mut gc = DVector::<f64>::zeros(s);
            for &(row, slot, d) in &work.locks {
                for z in 0..6 {
                    y[(z, slot)] += work.jz[row * 6 + z] * d;
                }
                cc[(slot, slot)] += d * d;
                gc[slot] += d * work.r[row];
            }
            g_locks += &gc;
            let hy = DMatrix::from_iterator(6, 6, hinv.iter().copied()) * &y;
            reduced += cc - y.transpose() * &hy;
            let g_dyn = DVector::from_column_slice(g.as_slice());
            rhs += gc - hy.transpose() * &g_dyn;
            blocks.push((hinv, y, g));
        }
        for i in 0..s {
            reduced[(i, i)] *= 1.0 + mu;
        }
        let dc = reduced
            .cholesky()
            .ok_or(EvalFailure::SingularLocks)?
            .solve(&(-rhs));
        let dx: Vec<Vector6<f64>> = blocks
            .iter()
            .map(|(hinv, y, g)| {
                let ydc = y * &dc;
                -(hinv * (g + Vector6::from_column_slice(ydc.as_slice())))
            })
            .collect();
        let g_dot_d = blocks
            .iter()
            .zip(&dx)
            .map(|((_, _, g), d)| g.dot(d))
            .sum::<f64>()
            + g_locks.dot(&dc);
        Ok(ExperimentStep {
            dx,
            dc,
            predicted: -g_dot_d,
        })
    }
}
