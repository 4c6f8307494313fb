//! Forward kinematics: the platform pose from the six leg readings by
//! Newton's method, or in closed form from leg readings plus U-joint
//! encoders (each `B_i` known in `o`, then a proper-rotation Procrustes fit).

use super::{Kinematics, KinematicsError};
use crate::robot::Pose;
use crate::rotation::{exp_so3, kabsch};
use nalgebra::{Matrix3, Vector3, Vector6};

/// Why forward kinematics gave no pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FkError {
    /// Newton's method did not reach the tolerance.
    #[error("Newton forward kinematics did not converge: leg residual {residual:.3e} mm after {iterations} iterations")]
    Diverged {
        /// Iterations done.
        iterations: usize,
        /// Largest leg residual reached (mm).
        residual: f64,
    },
    /// The Jacobian became singular (a singular configuration).
    #[error("singular configuration at Newton iteration {iteration}: the leg Jacobian is not invertible")]
    Singular {
        /// Iteration at which it happened.
        iteration: usize,
    },
    /// The start pose itself cannot be evaluated.
    #[error("start pose is not computable: {0}")]
    Start(KinematicsError),
    /// The six leg points do not determine a rotation.
    #[error("the leg points are degenerate (collinear): no rotation can be fitted")]
    Degenerate,
    /// A reading was NaN or infinite.
    #[error("a reading is not a finite number")]
    NonFinite,
}

/// Settings of Newton's method.
#[derive(Clone, Copy, Debug)]
pub struct NewtonOptions {
    /// Convergence when every leg residual is at most this (mm).
    pub tolerance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        NewtonOptions {
            tolerance: 1e-10,
            max_iterations: 50,
        }
    }
}

/// A converged forward-kinematics solution.
#[derive(Clone, Copy, Debug)]
pub struct FkSolution {
    /// The platform pose.
    pub pose: Pose,
    /// Newton iterations used.
    pub iterations: usize,
    /// Largest leg residual at the solution (mm).
    pub residual: f64,
    /// Whether the solution lies in another assembly mode than the start:
    /// the leg Jacobian's determinant has the other sign there (the
    /// iteration crossed a singularity).
    pub mode_changed: bool,
}

/// A 6 x 6 matrix by rows.
type Rows = [[f64; 6]; 6];

/// Leg residuals `q_i3(pose) - (gain L_i + l_i)` with the `q_i3`
/// themselves and, when asked, the 6x6 Jacobian by rows with respect to
/// `(dp, dw)` (pose update `p + dp`, `exp(dw) R`), the six legs side by
/// side.
#[inline(always)]
fn leg_residuals(
    kin: &Kinematics,
    targets: &[f64; 6],
    pose: &Pose,
    jac: Option<&mut Rows>,
) -> Result<(Vector6<f64>, [f64; 6]), KinematicsError> {
    let vals = kin
        .lanes
        .eval(pose, jac.is_some())
        .map_err(|(i, reason)| KinematicsError::NoInverse { leg: i + 1, reason })?;
    if let Some(jm) = jac {
        for (i, row) in jm.iter_mut().enumerate() {
            let n = Vector3::new(vals.n[0][i], vals.n[1][i], vals.n[2][i]);
            let rb = Vector3::new(vals.rb[0][i], vals.rb[1][i], vals.rb[2][i]);
            let w = rb.cross(&n);
            *row = [n[0], n[1], n[2], w[0], w[1], w[2]];
        }
    }
    let q3 = std::array::from_fn(|i| vals.q3[i]);
    Ok((Vector6::from_fn(|i, _| q3[i] - targets[i]), q3))
}

#[inline(always)]
fn max_abs(v: &Vector6<f64>) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `exp(w) R`, exact: for a small rotation vector, Rodrigues on each
/// column `r` of `R` (`r + a w x r + b w x (w x r)`), which costs a third
/// of forming `exp(w)` and multiplying.
#[inline(always)]
fn rotate(w: &Vector3<f64>, r: &Matrix3<f64>) -> Matrix3<f64> {
    let t2 = w.norm_squared();
    if t2 > 1e-4 {
        return exp_so3(w) * r;
    }
    // sin(t)/t = 1 - t^2/6 + t^4/120 - t^6/5040 ... and (1 - cos t)/t^2
    // = 1/2 - t^2/24 + t^4/720 - t^6/40320 ..., to t^4: for t < 0.01 the
    // first terms left out, below 2e-16 and 3e-17, multiply vectors no
    // longer than 0.01 and 1e-4, so the update is exact to rounding. No
    // division and two products deep: the update is on the iteration's
    // chain of dependent operations.
    let t4 = t2 * t2;
    let a = (1.0 - t2 * (1.0 / 6.0)) + t4 * (1.0 / 120.0);
    let b = (0.5 - t2 * (1.0 / 24.0)) + t4 * (1.0 / 720.0);
    let mut out = *r;
    for j in 0..3 {
        let c = Vector3::new(r[(0, j)], r[(1, j)], r[(2, j)]);
        let u = w.cross(&c);
        let v = w.cross(&u);
        out.set_column(j, &(c + u * a + v * b));
    }
    out
}

/// LU factorisation with partial pivoting of a 6 x 6 matrix, on the
/// stack, with the matrix it factorised kept beside it (the assembly
/// mode's certificate compares Jacobians with it, [`mode_at`]). Written
/// out because the generic factorisation costs about
/// 180 ns at this size (this one about 50 ns inside the AVX-512 build),
/// and Newton forward kinematics does little else.
#[derive(Clone)]
struct Lu6 {
    /// The matrix factorised, by rows (set it, then [`Self::factor`]).
    matrix: Rows,
    /// `L` below the diagonal; above it, `U`'s rows each divided by its
    /// diagonal entry (the pivot, which is on the diagonal): in the back
    /// substitution, each unknown then waits on one product and one
    /// difference, not on a row's sum.
    a: Rows,
    /// The reciprocals of `U`'s diagonal.
    inv: [f64; 6],
    perm: [usize; 6],
    positive: bool,
}

impl Lu6 {
    /// `matrix`, not yet factorised.
    #[inline(always)]
    fn unfactorised(matrix: Rows) -> Lu6 {
        Lu6 {
            matrix,
            a: [[0.0; 6]; 6],
            inv: [0.0; 6],
            perm: [0; 6],
            positive: true,
        }
    }

    /// Factorise `self.matrix` into `self.a`; `false` when singular or not
    /// finite.
    #[inline(always)]
    fn factor(&mut self) -> bool {
        // On locals: no aliasing through `self` in the inner loops.
        let mut a = Split::from(&self.matrix);
        let mut inv = [0.0; 6];
        let mut perm = [0, 1, 2, 3, 4, 5];
        let mut positive = true;
        let done = eliminate::<0>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<1>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<2>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<3>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<4>(&mut a, &mut inv, &mut perm, &mut positive)
            && eliminate::<5>(&mut a, &mut inv, &mut perm, &mut positive);
        if done {
            for (i, &d) in inv.iter().enumerate() {
                a.map_row(i, |j, x| if j > i { x * d } else { x });
            }
            (self.a, self.inv, self.perm, self.positive) = (a.rows(), inv, perm, positive);
        }
        done
    }

    /// [`Self::factor`], or the singular-Jacobian error of iteration `it`.
    #[inline(always)]
    fn factor_at(&mut self, it: usize) -> Result<(), FkError> {
        if self.factor() {
            Ok(())
        } else {
            Err(FkError::Singular { iteration: it })
        }
    }

    /// Factorise the leg Jacobian at `pose` (iteration `it`).
    #[inline(always)]
    fn refresh(
        &mut self,
        kin: &Kinematics,
        targets: &[f64; 6],
        pose: &Pose,
        it: usize,
    ) -> Result<(), FkError> {
        leg_residuals(kin, targets, pose, Some(&mut self.matrix)).map_err(FkError::Start)?;
        self.factor_at(it)
    }

    /// Solve `M x = b` with the factorisation.
    #[inline(always)]
    fn solve(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let a = &self.a;
        let mut x = [0.0; 6];
        for i in 0..6 {
            let mut s = b[self.perm[i]];
            for j in 0..i {
                s -= a[i][j] * x[j];
            }
            x[i] = s;
        }
        // `x_i = y_i / u_ii - sum_j>i (u_ij / u_ii) x_j`, the unknown found
        // last subtracted last.
        for i in (0..6).rev() {
            let mut s = x[i] * self.inv[i];
            for j in (i + 1..6).rev() {
                s -= a[i][j] * x[j];
            }
            x[i] = s;
        }
        Vector6::from(x)
    }
}

/// A 6 x 6 matrix by rows, each row as its columns 0 to 3 and 4 to 5, so
/// that a row operation is whole vector registers (one of four lanes, one
/// of two).
#[derive(Clone, Copy)]
struct Split {
    lo: [[f64; 4]; 6],
    hi: [[f64; 2]; 6],
}

impl Split {
    /// The matrix `rows`, split.
    #[inline(always)]
    fn from(rows: &Rows) -> Split {
        Split {
            lo: rows.map(|r| [r[0], r[1], r[2], r[3]]),
            hi: rows.map(|r| [r[4], r[5]]),
        }
    }

    /// The matrix by whole rows.
    #[inline(always)]
    fn rows(&self) -> Rows {
        std::array::from_fn(|i| {
            let (l, h) = (self.lo[i], self.hi[i]);
            [l[0], l[1], l[2], l[3], h[0], h[1]]
        })
    }

    /// Entry `(i, j)`.
    #[inline(always)]
    fn at(&self, i: usize, j: usize) -> f64 {
        if j < 4 {
            self.lo[i][j]
        } else {
            self.hi[i][j - 4]
        }
    }

    /// Row `i` minus `f` times row `k`.
    #[inline(always)]
    fn sub_row(&mut self, i: usize, k: usize, f: f64) {
        let (lo, hi) = (self.lo[k], self.hi[k]);
        for c in 0..4 {
            self.lo[i][c] -= f * lo[c];
        }
        for c in 0..2 {
            self.hi[i][c] -= f * hi[c];
        }
    }

    /// Row `i`'s entries replaced by `f(column, entry)`.
    #[inline(always)]
    fn map_row(&mut self, i: usize, f: impl Fn(usize, f64) -> f64) {
        for c in 0..4 {
            self.lo[i][c] = f(c, self.lo[i][c]);
        }
        for c in 0..2 {
            self.hi[i][c] = f(c + 4, self.hi[i][c]);
        }
    }
}

/// Step `K` of the LU factorisation: the pivot of column `K` (the first
/// largest, chosen without branches), the row swap, and the elimination
/// below it. `K` a constant makes every loop's length one, so the compiler
/// unrolls them. `false` when the pivot is zero or not finite.
#[inline(always)]
fn eliminate<const K: usize>(
    a: &mut Split,
    inv_diag: &mut [f64; 6],
    perm: &mut [usize; 6],
    positive: &mut bool,
) -> bool {
    let mut p = K;
    let mut best = a.at(K, K).abs();
    for i in K + 1..6 {
        let v = a.at(i, K).abs();
        let larger = v > best;
        best = if larger { v } else { best };
        p = if larger { i } else { p };
    }
    if !(best > 0.0 && best.is_finite()) {
        return false;
    }
    // The swap of rows `K` and `p` by selects on every row below `K`: no
    // index known only at run time, so the rows need not go to memory.
    let (lo_k, hi_k) = (a.lo[K], a.hi[K]);
    let perm_k = perm[K];
    let (mut pivot_lo, mut pivot_hi) = (lo_k, hi_k);
    for i in K + 1..6 {
        let take = i == p;
        let (x, y) = (a.lo[i], a.hi[i]);
        pivot_lo = if take { x } else { pivot_lo };
        pivot_hi = if take { y } else { pivot_hi };
        a.lo[i] = if take { lo_k } else { x };
        a.hi[i] = if take { hi_k } else { y };
        let q = perm[i];
        perm[K] = if take { q } else { perm[K] };
        perm[i] = if take { perm_k } else { q };
    }
    (a.lo[K], a.hi[K]) = (pivot_lo, pivot_hi);
    let pivot = Split {
        lo: [pivot_lo; 6],
        hi: [pivot_hi; 6],
    };
    let pivot_kk = pivot.at(0, K);
    *positive ^= p != K;
    *positive ^= pivot_kk < 0.0;
    let inv = 1.0 / pivot_kk;
    inv_diag[K] = inv;
    for i in K + 1..6 {
        let f = a.at(i, K) * inv;
        // Whole rows: the columns left of `K` (`L`, kept) and `K` itself
        // (its multiplier) chosen by constant masks.
        a.map_row(i, |j, x| {
            let updated = x - f * pivot.at(0, j);
            if j > K {
                updated
            } else if j == K {
                f
            } else {
                x
            }
        });
    }
    true
}

/// Call `$entry` of the register build this processor runs (AVX-512, then
/// AVX2; see `register_build!`), or `$plain`, the plain build, on a
/// processor with neither.
macro_rules! dispatch {
    ($entry:ident($($arg:expr),*), $plain:expr) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the processor supports AVX-512F (checked just above).
                return unsafe { avx512::$entry($($arg),*) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor supports AVX2 (checked just above).
                return unsafe { avx2::$entry($($arg),*) };
            }
        }
        $plain
    }};
}

/// A pose prepared as a Newton start: its leg lengths and its factorised
/// leg Jacobian. Preparing costs one Jacobian and one factorisation; a
/// prepared pose serves any number of rows (every row from home), and each
/// solution comes prepared for the next row of a trajectory.
#[derive(Clone)]
pub struct Prepared {
    pose: Pose,
    q3: [f64; 6],
    lu: Lu6,
}

impl Prepared {
    /// Prepare `pose`.
    pub fn new(kin: &Kinematics, pose: &Pose) -> Result<Prepared, FkError> {
        dispatch!(prepare(kin, pose), Prepared::new_body(kin, pose))
    }

    /// [`Self::new`] without the dispatch.
    #[inline(always)]
    fn new_body(kin: &Kinematics, pose: &Pose) -> Result<Prepared, FkError> {
        let mut lu = Lu6::unfactorised([[0.0; 6]; 6]);
        let (_, q3) =
            leg_residuals(kin, &[0.0; 6], pose, Some(&mut lu.matrix)).map_err(FkError::Start)?;
        lu.factor_at(0)?;
        Ok(Prepared {
            pose: *pose,
            q3,
            lu,
        })
    }

    /// The pose.
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// The assembly mode: the sign of the leg Jacobian's determinant.
    pub fn positive(&self) -> bool {
        self.lu.positive
    }
}

/// Pose from the six leg readings by Newton's method from `start` (see
/// [`newton_from`]).
pub fn newton(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Pose,
    opts: &NewtonOptions,
) -> Result<FkSolution, FkError> {
    dispatch!(
        newton(kin, legs, start, opts),
        newton_body(kin, legs, start, opts)
    )
}

/// The entries compiled for one instruction set (`$feature`), in a module
/// of their own (`$name`): the legs' lanes, the LU and the solves inlined
/// and built with its instructions. The results are the same to the bit
/// in every build (no fused multiply-adds in any). [`newton`] has its own
/// entry, rather than [`Prepared::new`] then [`newton_from`]: the two calls
/// took 0.85 against 0.79 us from home (fastest batches, alternated, the
/// AVX-512 build). The AVX2 build, for processors without AVX-512, took a
/// nearby solve from 0.91 to 0.70 us on one (criterion medians).
macro_rules! register_build {
    ($name:ident, $feature:literal) => {
        #[cfg(target_arch = "x86_64")]
        mod $name {
            use super::{
                newton_body, newton_from_body, solve_from_body, FkError, FkSolution, Kinematics,
                NewtonOptions, Pose, Prepared,
            };

            /// [`Prepared::new`] in this build.
            #[target_feature(enable = $feature)]
            pub(super) unsafe fn prepare(
                kin: &Kinematics,
                pose: &Pose,
            ) -> Result<Prepared, FkError> {
                Prepared::new_body(kin, pose)
            }

            /// [`super::newton`] in this build.
            #[target_feature(enable = $feature)]
            pub(super) unsafe fn newton(
                kin: &Kinematics,
                legs: &[f64; 6],
                start: &Pose,
                opts: &NewtonOptions,
            ) -> Result<FkSolution, FkError> {
                newton_body(kin, legs, start, opts)
            }

            /// [`super::solve_from`] in this build.
            #[target_feature(enable = $feature)]
            pub(super) unsafe fn solve_from(
                kin: &Kinematics,
                legs: &[f64; 6],
                start: &Prepared,
                opts: &NewtonOptions,
            ) -> Result<FkSolution, FkError> {
                solve_from_body(kin, legs, start, opts)
            }

            /// [`super::newton_from`] in this build.
            #[target_feature(enable = $feature)]
            pub(super) unsafe fn newton_from(
                kin: &Kinematics,
                legs: &[f64; 6],
                start: &Prepared,
                opts: &NewtonOptions,
            ) -> Result<(FkSolution, Prepared), FkError> {
                newton_from_body(kin, legs, start, opts)
            }
        }
    };
}

register_build!(avx512, "avx512f");
register_build!(avx2, "avx2");

/// The readings' check, before any evaluation: non-finite readings are
/// that error, whatever the start.
#[inline(always)]
fn finite(legs: &[f64; 6]) -> Result<(), FkError> {
    if legs.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(FkError::NonFinite)
    }
}

/// [`newton`] without the dispatch. The solution is not factorised: its
/// assembly mode is certified from its Jacobian where it can be
/// ([`mode_at`]).
#[inline(always)]
fn newton_body(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Pose,
    opts: &NewtonOptions,
) -> Result<FkSolution, FkError> {
    finite(legs)?;
    let prepared = Prepared::new_body(kin, start)?;
    let start_positive = prepared.positive();
    let end = iterate::<false>(kin, legs, prepared, opts)?;
    Ok(end.solution(end.positive != start_positive))
}

/// Pose from the six leg readings by Newton's method from a prepared
/// start, as [`newton_from`], where the solution need not come prepared
/// (rows solved independently from one start, as from home): its
/// assembly mode is certified from its Jacobian rather than factorising
/// it, where the certificate holds ([`mode_at`]). The same pose as
/// [`newton_from`]'s, to the bit, and the same flag.
pub fn solve_from(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Prepared,
    opts: &NewtonOptions,
) -> Result<FkSolution, FkError> {
    dispatch!(
        solve_from(kin, legs, start, opts),
        solve_from_body(kin, legs, start, opts)
    )
}

/// [`solve_from`] without the dispatch.
#[inline(always)]
fn solve_from_body(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Prepared,
    opts: &NewtonOptions,
) -> Result<FkSolution, FkError> {
    finite(legs)?;
    let end = iterate::<false>(kin, legs, start.clone(), opts)?;
    Ok(end.solution(end.positive != start.positive()))
}

/// Where Newton's method stopped: the solution, its assembly mode and the
/// last factorised Jacobian.
struct Iterated {
    pose: Pose,
    q3: [f64; 6],
    iterations: usize,
    residual: f64,
    /// The sign of the solution's Jacobian's determinant.
    positive: bool,
    /// The last factorised Jacobian: the solution's when the iteration
    /// factorises it (`FACTOR_LAST`), maybe an earlier iterate's
    /// otherwise.
    lu: Lu6,
}

impl Iterated {
    /// The solution, with whether its assembly mode is another than the
    /// start's.
    fn solution(&self, mode_changed: bool) -> FkSolution {
        FkSolution {
            pose: self.pose,
            iterations: self.iterations,
            residual: self.residual,
            mode_changed,
        }
    }
}

/// The sign of the leg Jacobian `jac`'s determinant: `lu`'s where it is
/// certified to be the same without factorising `jac`, else from
/// factorising it (iteration `it`). With `J0 = lu.matrix`, `X = J0^-1 jac
/// - I` and `D` a positive diagonal, the matrices `J0 + t (jac - J0)`,
/// `t` in `[0, 1]`, are all invertible when `|D^-1 X D|_inf < 1` (it bounds
/// `X`'s spectral radius), so the determinant cannot change sign between
/// them. Two bounds on that norm are tried, the cheap one first
/// ([`InverseBound::apart`] with `bound`, `lu`'s, then [`solved_apart`]);
/// each must be below `1/2`, so that rounding cannot decide it.
#[inline(always)]
fn mode_at(lu: &Lu6, bound: &InverseBound, jac: &Rows, it: usize) -> Result<bool, FkError> {
    if bound.apart(&lu.matrix, jac) < 0.5 {
        Ok(lu.positive)
    } else {
        mode_solved(lu.clone(), *jac, it)
    }
}

/// [`mode_at`] past its cheap bound, out of line: compiled in, this path
/// kept the matrices in memory on the common one (about 270 more
/// instructions a solve, and about 13 % more time from a nearby start).
#[cold]
#[inline(never)]
fn mode_solved(mut lu: Lu6, jac: Rows, it: usize) -> Result<bool, FkError> {
    if solved_apart(&lu, &jac) < 0.5 {
        return Ok(lu.positive);
    }
    lu.matrix = jac;
    lu.factor_at(it)?;
    Ok(lu.positive)
}

/// The cheap bound on `|D^-1 X D|_inf` ([`mode_at`]):
/// `|D^-1 J0^-1|_inf |(jac - J0) D|_inf`, its first factor computed once
/// per factorisation (one substitution), the second per Jacobian. `D`
/// weighs the rotation columns by one over `J0`'s largest entry there (a
/// lever arm, in mm), so that they count like the translation columns:
/// on the bench's nearby starts the bound was at most 0.039 so, and 6.6
/// unscaled, where the 1/2 asked fails. The
/// inverse's norm is bounded through the comparison matrices: `|T^-1| <=
/// M(T)^-1` for a triangular `T` (`M(T)` its diagonal's magnitudes and its
/// other entries' negated magnitudes), so `|J0^-1| e <= M(U)^-1 M(L)^-1 e`.
#[derive(Clone, Copy)]
struct InverseBound {
    /// `|D^-1 J0^-1|_inf`, bounded.
    inverse: f64,
    /// One over the lever arm: `D`'s rotation entries.
    per_arm: f64,
}

impl InverseBound {
    /// The bound for the factorisation `lu`. Not finite (so no
    /// certificate) when the lever arm is zero.
    #[inline(always)]
    fn new(lu: &Lu6) -> InverseBound {
        let arm = lu.matrix.iter().fold(0.0f64, |m, r| {
            m.max(r[3].abs()).max(r[4].abs()).max(r[5].abs())
        });
        let a = &lu.a;
        let mut y = [0.0; 6];
        for i in 0..6 {
            let mut s = 1.0;
            for j in 0..i {
                s += a[i][j].abs() * y[j];
            }
            y[i] = s;
        }
        for i in (0..6).rev() {
            let mut s = y[i] * lu.inv[i].abs();
            for j in (i + 1..6).rev() {
                s += a[i][j].abs() * y[j];
            }
            y[i] = s;
        }
        InverseBound {
            inverse: y[0].max(y[1]).max(y[2]).max(arm * y[3].max(y[4]).max(y[5])),
            per_arm: 1.0 / arm,
        }
    }

    /// The bound on `|D^-1 X D|_inf` for `jac`, `j0` the factorised matrix.
    #[inline(always)]
    fn apart(&self, j0: &Rows, jac: &Rows) -> f64 {
        let mut change = 0.0f64;
        for i in 0..6 {
            let d = |c: usize| (jac[i][c] - j0[i][c]).abs();
            change = change.max((d(0) + d(1) + d(2)) + (d(3) + d(4) + d(5)) * self.per_arm);
        }
        self.inverse * change
    }
}

/// `|X|_inf` ([`mode_at`], `D = I`), from six solves with the
/// factorisation.
#[inline(always)]
fn solved_apart(lu: &Lu6, jac: &Rows) -> f64 {
    let mut x = Split::from(&std::array::from_fn(|i| jac[lu.perm[i]]));
    for i in 1..6 {
        for k in 0..i {
            x.sub_row(i, k, lu.a[i][k]);
        }
    }
    for i in (0..6).rev() {
        let inv = lu.inv[i];
        x.map_row(i, |_, v| v * inv);
        // The rows solved last come last, so that each waits least.
        for k in (i + 1..6).rev() {
            x.sub_row(i, k, lu.a[i][k]);
        }
    }
    let delta = |i: usize, c: usize| f64::from(u8::from(i == c));
    let mut norm = 0.0f64;
    for i in 0..6 {
        let mut sum = 0.0;
        for c in 0..6 {
            sum += (x.at(i, c) - delta(i, c)).abs();
        }
        norm = norm.max(sum);
    }
    norm
}

/// A residual must fall by this factor per step for the Jacobian to be
/// kept (chord steps); otherwise it is refreshed at the current iterate.
const CONTRACTION: f64 = 0.25;

/// Above this largest leg residual (mm), every step refreshes the Jacobian
/// (full Newton); below it, the Jacobian is kept while it contracts.
const CHORD_BELOW: f64 = 0.5;

/// Pose from the six leg readings by Newton's method from a prepared
/// start, with an exact rotation update: full Newton steps far from the
/// solution; near it, the factorised Jacobian kept while the residual
/// falls fast, each step solved with it for the current Jacobian by one
/// refinement, and refreshed when the residual does not fall fast; step
/// halving when a fresh Jacobian's step does not reduce the residual.
/// The solution comes prepared (its Jacobian factorised), which gives its
/// assembly mode: `mode_changed` compares the determinant's sign there
/// and at the start.
/// Divergence is an error, never a wrong pose.
pub fn newton_from(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Prepared,
    opts: &NewtonOptions,
) -> Result<(FkSolution, Prepared), FkError> {
    dispatch!(
        newton_from(kin, legs, start, opts),
        newton_from_body(kin, legs, start, opts)
    )
}

/// [`newton_from`] without the dispatch.
#[inline(always)]
fn newton_from_body(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: &Prepared,
    opts: &NewtonOptions,
) -> Result<(FkSolution, Prepared), FkError> {
    finite(legs)?;
    let end = iterate::<true>(kin, legs, start.clone(), opts)?;
    let solution = end.solution(end.positive != start.positive());
    let solved = Prepared {
        pose: end.pose,
        q3: end.q3,
        lu: end.lu,
    };
    Ok((solution, solved))
}

/// The iteration of [`newton_from`], from finite readings: full Newton
/// steps while the largest residual is above [`CHORD_BELOW`]; below it,
/// the factorised Jacobian is kept, and each step is Newton's step at the
/// current iterate (whose Jacobian the last evaluation gave) solved with
/// it by one refinement. The solution's Jacobian is evaluated; it is
/// factorised when `FACTOR_LAST`; otherwise its assembly mode is
/// certified against the kept factorisation where it can be
/// ([`mode_at`]), there, where the Jacobian is.
#[inline(always)]
fn iterate<const FACTOR_LAST: bool>(
    kin: &Kinematics,
    legs: &[f64; 6],
    start: Prepared,
    opts: &NewtonOptions,
) -> Result<Iterated, FkError> {
    let targets: [f64; 6] = std::array::from_fn(|i| kin.legs[i].q3_from_reading(legs[i]));
    let Prepared {
        mut pose,
        mut q3,
        mut lu,
    } = start;
    let mut r = Vector6::from_fn(|i, _| q3[i] - targets[i]);
    let mut err = max_abs(&r);
    // `lu` is the factorised Jacobian at `pose` while `fresh`; otherwise
    // it is an earlier iterate's, and `at_pose` the one here, evaluated.
    let mut fresh = true;
    let mut at_pose = [[0.0; 6]; 6];
    // The kept factorisation's bound for the mode's certificate, computed
    // when it is first kept, off the next step's chain.
    let mut kept = InverseBound {
        inverse: f64::NAN,
        per_arm: f64::NAN,
    };
    let mut it = 0;
    let mut jac = [[0.0; 6]; 6];
    while err > opts.tolerance {
        if it == opts.max_iterations {
            return Err(FkError::Diverged {
                iterations: it,
                residual: err,
            });
        }
        it += 1;
        let mut step = lu.solve(&r);
        if !fresh {
            // Newton's step at `pose`, `J step = r`, with the kept
            // Jacobian as preconditioner: one refinement. Its error is
            // the step's times |I - J_kept^-1 J|, squared.
            let rho = r - times(&at_pose, &step);
            step += lu.solve(&rho);
        }
        if !step.iter().all(|x| x.is_finite()) {
            return Err(FkError::Singular { iteration: it });
        }
        let full = err > CHORD_BELOW;
        let trial = update(&pose, &step, 1.0);
        if let Ok((rt, qt)) = leg_residuals(kin, &targets, &trial, Some(&mut jac)) {
            let et = max_abs(&rt);
            if et <= opts.tolerance && !FACTOR_LAST {
                // Here, where `jac` is: moving it out to certify it cost
                // more than the certificate.
                return Ok(Iterated {
                    pose: trial,
                    q3: qt,
                    iterations: it,
                    residual: et,
                    positive: mode_at(
                        &lu,
                        &if fresh { InverseBound::new(&lu) } else { kept },
                        &jac,
                        it,
                    )?,
                    lu,
                });
            }
            if (full && et < err) || et <= opts.tolerance {
                lu.matrix = jac;
                lu.factor_at(it)?;
                (pose, q3, r, err, fresh) = (trial, qt, rt, et, true);
                continue;
            }
            if !full && (et <= CONTRACTION * err || (fresh && et < err)) {
                if fresh && !FACTOR_LAST {
                    kept = InverseBound::new(&lu);
                }
                at_pose = jac;
                (pose, q3, r, err, fresh) = (trial, qt, rt, et, false);
                continue;
            }
        }
        if !fresh {
            // The kept Jacobian no longer contracts: factorise the one here.
            lu.matrix = at_pose;
            lu.factor_at(it)?;
            fresh = true;
            continue;
        }
        let (tp, tr, tq, te) =
            try_steps(kin, &targets, &pose, &step, err, opts).ok_or(FkError::Diverged {
                iterations: it,
                residual: err,
            })?;
        lu.refresh(kin, &targets, &tp, it)?;
        (pose, q3, r, err, fresh) = (tp, tq, tr, te, true);
    }
    Ok(Iterated {
        pose,
        q3,
        iterations: it,
        residual: err,
        positive: lu.positive,
        lu,
    })
}

/// `J x`, `J` by rows, each row's sum as a tree.
#[inline(always)]
fn times(j: &Rows, x: &Vector6<f64>) -> Vector6<f64> {
    Vector6::from_fn(|i, _| {
        let r = &j[i];
        (r[0] * x[0] + r[1] * x[1]) + (r[2] * x[2] + r[3] * x[3]) + (r[4] * x[4] + r[5] * x[5])
    })
}

/// The pose after a Newton step scaled by `t`.
#[inline(always)]
fn update(pose: &Pose, step: &Vector6<f64>, t: f64) -> Pose {
    let dp = Vector3::new(step[0], step[1], step[2]) * t;
    let dw = Vector3::new(step[3], step[4], step[5]) * t;
    Pose {
        r: rotate(&(-dw), &pose.r),
        p: pose.p - dp,
    }
}

/// The first of the halved steps that reduces the largest residual.
#[inline(always)]
fn try_steps(
    kin: &Kinematics,
    targets: &[f64; 6],
    pose: &Pose,
    step: &Vector6<f64>,
    err: f64,
    opts: &NewtonOptions,
) -> Option<(Pose, Vector6<f64>, [f64; 6], f64)> {
    let mut t = 0.5;
    for _ in 0..12 {
        let trial = update(pose, step, t);
        if let Ok((rt, q3)) = leg_residuals(kin, targets, &trial, None) {
            let et = max_abs(&rt);
            if et < err || et <= opts.tolerance {
                return Some((trial, rt, q3, et));
            }
        }
        t *= 0.5;
    }
    None
}

/// Pose in closed form from leg readings (mm) and U-joint encoders (rad):
/// each `B_i = a_i + Ra_i T_i(q)` is known in `o`, and the pose is the
/// proper-rotation least-squares fit of the platform points onto them.
pub fn closed_form(
    kin: &Kinematics,
    legs: &[f64; 6],
    phi: &[[f64; 2]; 6],
) -> Result<Pose, FkError> {
    if legs
        .iter()
        .chain(phi.iter().flatten())
        .any(|x| !x.is_finite())
    {
        return Err(FkError::NonFinite);
    }
    let world: [Vector3<f64>; 6] = std::array::from_fn(|i| {
        let q = kin.joints_from_readings(i, legs[i], phi[i]);
        kin.legs[i].point(&q)
    });
    let local: [Vector3<f64>; 6] = std::array::from_fn(|i| kin.legs[i].b);
    let (r, p) = kabsch(&local, &world).ok_or(FkError::Degenerate)?;
    Ok(Pose { r, p })
}

/// Where each row's Newton iteration starts.
#[derive(Clone, Copy, Debug)]
pub enum Starts<'a> {
    /// Every row from the robot's home pose.
    Home,
    /// Row `k` from pose `k`.
    PerRow(&'a [Pose]),
    /// Each row from the previous row's solution, as a controller following
    /// a trajectory; the first from this pose.
    Track(Pose),
}

/// A row whose forward kinematics failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("row {row}: {source}")]
pub struct RowError {
    /// 0-based row.
    pub row: usize,
    /// Why.
    pub source: FkError,
}

/// Rows per chunk of parallel work.
const FK_CHUNK: usize = 4096;

/// Newton forward kinematics of every row of leg readings; independent
/// rows run in parallel (deterministic: each row's result does not depend
/// on the threads), tracked rows in order. The first failing row is the
/// error.
pub fn batch(
    kin: &Kinematics,
    legs: &[[f64; 6]],
    starts: Starts,
    opts: &NewtonOptions,
) -> Result<Vec<FkSolution>, RowError> {
    let at = |row: usize| move |source| RowError { row, source };
    if let Starts::Track(first) = starts {
        let mut out = Vec::with_capacity(legs.len());
        let mut from = Prepared::new(kin, &first).map_err(at(0))?;
        for (row, l) in legs.iter().enumerate() {
            let (sol, next) = newton_from(kin, l, &from, opts).map_err(at(row))?;
            from = next;
            out.push(sol);
        }
        return Ok(out);
    }
    let home = Prepared::new(kin, &kin.home).map_err(at(0))?;
    // Solved in place: every slot is written, or the batch fails.
    let unsolved = FkSolution {
        pose: kin.home,
        iterations: 0,
        residual: f64::NAN,
        mode_changed: false,
    };
    let mut out = vec![unsolved; legs.len()];
    crate::parallel::fill_chunks(&mut out, FK_CHUNK, |i, chunk| {
        for (j, slot) in chunk.iter_mut().enumerate() {
            let row = i * FK_CHUNK + j;
            *slot = match starts {
                Starts::PerRow(p) => newton(kin, &legs[row], &p[row], opts).map_err(at(row))?,
                _ => solve_from(kin, &legs[row], &home, opts).map_err(at(row))?,
            };
        }
        Ok(())
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The example robot's kinematics and `n` random reachable poses.
    fn example_and_poses(n: usize, seed: u64) -> (Kinematics, Vec<Pose>) {
        let robot = crate::robot::example_robot();
        let kin = Kinematics::new(&robot);
        let poses = crate::sim::random_poses(&kin, &robot.workspace, n, &mut crate::sim::rng(seed))
            .expect("the example robot reaches random poses");
        (kin, poses)
    }

    /// The column-wise Rodrigues update equals `exp(w) R` to rounding, on
    /// both sides of the series' threshold (`|w|^2 = 1e-4`), and keeps `R`
    /// orthonormal.
    #[test]
    fn rotate_equals_the_exponential_times_r() {
        let r = exp_so3(&Vector3::new(0.3, -0.5, 0.9));
        for (k, scale) in [1e-9, 1e-6, 1e-3, 9.9e-3, 1.01e-2, 0.3]
            .into_iter()
            .enumerate()
        {
            let w = Vector3::new(0.6, -0.48, 0.64) * scale;
            let got = rotate(&w, &r);
            let want = exp_so3(&w) * r;
            let err = (got - want).abs().max();
            assert!(err < 4e-16, "case {k}: |w| = {scale}, error {err:e}");
            let ortho = (got.transpose() * got - Matrix3::identity()).abs().max();
            assert!(ortho < 1e-15, "case {k}: orthogonality {ortho:e}");
        }
    }

    /// The solution comes prepared exactly as preparing its pose afresh
    /// would: the LU of the Jacobian that the last step evaluated is the
    /// one at the solution, to the bit, from home and from nearby starts.
    #[test]
    fn the_prepared_solution_equals_preparing_it_afresh() {
        let (kin, poses) = example_and_poses(200, 4);
        let home = Prepared::new(&kin, &kin.home).unwrap();
        let opts = NewtonOptions::default();
        let mut iterated = 0;
        for (k, p) in poses.iter().enumerate() {
            let legs = kin.readings(&kin.inverse(p).unwrap()).legs;
            let near = Prepared::new(
                &kin,
                &Pose {
                    r: exp_so3(&Vector3::new(1e-4, -2e-4, 1e-4)) * p.r,
                    p: p.p + Vector3::new(0.01, -0.02, 0.015),
                },
            )
            .unwrap();
            for start in [&home, &near] {
                let (sol, solved) = newton_from(&kin, &legs, start, &opts).unwrap();
                let afresh = Prepared::new(&kin, &sol.pose).unwrap();
                let bits = |x: &Prepared| {
                    let mut v: Vec<u64> = x.q3.iter().map(|q| q.to_bits()).collect();
                    v.extend(x.lu.a.iter().flatten().map(|a| a.to_bits()));
                    v.extend(x.lu.inv.iter().map(|a| a.to_bits()));
                    (v, x.lu.perm, x.lu.positive, x.pose)
                };
                assert_eq!(bits(&solved), bits(&afresh), "pose {k}");
                assert!(sol.residual <= opts.tolerance);
                iterated += usize::from(sol.iterations > 0);
            }
        }
        assert_eq!(iterated, 400);
    }

    /// The bench's nearby start (0.01 to 0.02 mm and 2.4e-4 rad away, leg
    /// residuals about 0.065 mm) converges in two steps for every one of
    /// 256 poses (three, with plain chord steps), and from home in four,
    /// to the inverse kinematics' pose within 1e-10 mm.
    #[test]
    fn refined_steps_converge_in_two_from_a_nearby_start() {
        let (kin, poses) = example_and_poses(256, 1);
        let opts = NewtonOptions::default();
        let (mut nearby, mut home) = (vec![], vec![]);
        for p in &poses {
            let legs = kin.readings(&kin.inverse(p).unwrap()).legs;
            let near = Pose {
                r: exp_so3(&Vector3::new(1e-4, -2e-4, 1e-4)) * p.r,
                p: p.p + Vector3::new(0.01, -0.02, 0.015),
            };
            for (start, counts) in [(&near, &mut nearby), (&kin.home, &mut home)] {
                let sol = newton(&kin, &legs, start, &opts).unwrap();
                assert!(sol.residual <= opts.tolerance);
                assert!(
                    (sol.pose.p - p.p).abs().max() < 1e-10,
                    "{:?}",
                    sol.pose.p - p.p
                );
                assert!(!sol.mode_changed);
                counts.push(sol.iterations);
            }
        }
        assert!(nearby.iter().all(|&n| n == 2), "{nearby:?}");
        assert!(home.iter().all(|&n| n == 4), "{home:?}");
    }

    /// `|D^-1 (J0^-1 jac - I) D|_inf`, by nalgebra's inverse, with
    /// [`InverseBound`]'s scaling.
    fn scaled_apart(lu: &Lu6, jac: &Rows) -> f64 {
        let m = |r: &Rows| nalgebra::Matrix6::from_fn(|i, k| r[i][k]);
        let x = m(&lu.matrix).try_inverse().unwrap() * m(jac) - nalgebra::Matrix6::identity();
        let arm = lu
            .matrix
            .iter()
            .flat_map(|r| &r[3..])
            .fold(0.0f64, |a, x| a.max(x.abs()));
        let d = |i: usize| if i < 3 { 1.0 } else { 1.0 / arm };
        (0..6)
            .map(|i| (0..6).map(|k| (x[(i, k)] * d(k) / d(i)).abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// [`InverseBound`]'s first factor is at least `|D^-1 J0^-1|_inf`
    /// (nalgebra's inverse), and within 100 times it, for a matrix with
    /// row swaps whose rotation columns are scaled by 0.01 to 100 (so that
    /// either kind of row can give the norm); its `D` is one over the
    /// largest rotation entry.
    #[test]
    fn the_inverse_bound_bounds_the_scaled_inverse() {
        for scale in [0.01, 1.0, 100.0] {
            let a: Rows = std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    let x = (i * 6 + j) as f64;
                    let v = (0.7 * x).sin() + if (i + 1) % 6 == j { 3.0 } else { 0.0 };
                    if j < 3 {
                        v
                    } else {
                        v * scale
                    }
                })
            });
            let mut lu = Lu6::unfactorised(a);
            assert!(lu.factor());
            let inv = nalgebra::Matrix6::from_fn(|i, k| a[i][k])
                .try_inverse()
                .unwrap();
            let arm = a
                .iter()
                .flat_map(|r| &r[3..])
                .fold(0.0f64, |m, x| m.max(x.abs()));
            let exact = (0..6)
                .map(|i| {
                    let row: f64 = (0..6).map(|k| inv[(i, k)].abs()).sum();
                    if i < 3 {
                        row
                    } else {
                        row * arm
                    }
                })
                .fold(0.0, f64::max);
            let bound = InverseBound::new(&lu);
            assert_eq!(bound.per_arm, 1.0 / arm);
            assert!(
                bound.inverse >= exact,
                "scale {scale}: {} < {exact}",
                bound.inverse
            );
            assert!(
                bound.inverse < 100.0 * exact,
                "scale {scale}: {}",
                bound.inverse
            );
        }
    }

    /// The certificates of the assembly mode, for the Jacobian at a
    /// solution against the factorised one at a nearby start:
    /// - the cheap bound is at least the norm it bounds (computed here
    ///   with nalgebra's inverse), and both it and the solved norm are
    ///   below the 1/2 asked, where factorising gives the same sign;
    /// - across a change of sign (one row negated), both are at least 1,
    ///   as they must be, and [`mode_at`] factorises and finds the other
    ///   sign;
    /// - for the start's own Jacobian the bound is 0; for twice it (the
    ///   same sign, `X = I`), neither certifies.
    #[test]
    fn mode_certificates_bound_the_norm_and_never_cross_a_sign_change() {
        let (kin, poses) = example_and_poses(200, 6);
        let mut ratio = 0.0f64;
        for (k, p) in poses.iter().enumerate() {
            let near = Pose {
                r: exp_so3(&Vector3::new(1e-4, -2e-4, 1e-4)) * p.r,
                p: p.p + Vector3::new(0.01, -0.02, 0.015),
            };
            let start = Prepared::new(&kin, &near).unwrap();
            let bound = InverseBound::new(&start.lu);
            let cheap = |jac: &Rows| bound.apart(&start.lu.matrix, jac);
            let at = Prepared::new(&kin, p).unwrap();
            let jac = at.lu.matrix;
            let exact = scaled_apart(&start.lu, &jac);
            assert!(cheap(&jac) >= exact, "pose {k}: {} < {exact}", cheap(&jac));
            assert!(cheap(&jac) < 0.5, "pose {k}: {}", cheap(&jac));
            assert!(solved_apart(&start.lu, &jac) < 0.5, "pose {k}");
            assert_eq!(start.positive(), at.positive(), "pose {k}");
            assert_eq!(mode_at(&start.lu, &bound, &jac, 1), Ok(at.positive()));
            ratio = ratio.max(cheap(&jac) / exact);
            let mut flipped = jac;
            flipped[k % 6] = flipped[k % 6].map(|x| -x);
            assert!(cheap(&flipped) >= 1.0, "pose {k}, flipped");
            assert!(
                solved_apart(&start.lu, &flipped) >= 1.0,
                "pose {k}, flipped"
            );
            assert_eq!(
                mode_at(&start.lu, &bound, &flipped, 1),
                Ok(!start.positive())
            );
            assert_eq!(cheap(&start.lu.matrix), 0.0, "pose {k}, itself");
            assert!(solved_apart(&start.lu, &start.lu.matrix) < 1e-12);
            let twice = start.lu.matrix.map(|r| r.map(|x| 2.0 * x));
            assert!(cheap(&twice) >= 0.5 && solved_apart(&start.lu, &twice) >= 0.5);
        }
        // How loose the cheap bound is, here (135 when written).
        assert!(ratio < 200.0, "{ratio}");
    }

    /// [`newton`] and [`solve_from`] (the mode certified) and
    /// [`newton_from`] (the solution factorised) give the same poses to
    /// the bit and the same assembly flag, from far starts where the mode
    /// often changes.
    #[test]
    fn newton_and_newton_from_agree_on_the_pose_and_the_mode() {
        let (kin, poses) = example_and_poses(40, 7);
        let opts = NewtonOptions::default();
        let (mut solved, mut changed) = (0, 0);
        for (k, p) in poses.iter().enumerate() {
            let legs = kin.readings(&kin.inverse(p).unwrap()).legs;
            for j in 0..20 {
                let t = (k * 20 + j) as f64;
                let start = Pose {
                    r: exp_so3(&Vector3::new(1.3 * t.sin(), 1.1 * (0.7 * t).cos(), 0.9)) * p.r,
                    p: p.p + Vector3::new(0.0, 0.0, 250.0 * (1.9 * t).sin()),
                };
                let Ok(prepared) = Prepared::new(&kin, &start) else {
                    continue;
                };
                let a = newton(&kin, &legs, &start, &opts);
                let b = newton_from(&kin, &legs, &prepared, &opts).map(|(s, _)| s);
                let c = solve_from(&kin, &legs, &prepared, &opts);
                match (&a, &c) {
                    (Ok(a), Ok(c)) => {
                        assert_eq!((a.pose, a.mode_changed), (c.pose, c.mode_changed))
                    }
                    (a, c) => assert_eq!(a.as_ref().err(), c.as_ref().err()),
                }
                match (a, b) {
                    (Ok(a), Ok(b)) => {
                        assert_eq!(a.pose, b.pose, "pose {k}, start {j}");
                        assert_eq!(a.mode_changed, b.mode_changed, "pose {k}, start {j}");
                        solved += 1;
                        changed += usize::from(a.mode_changed);
                    }
                    (Err(a), Err(b)) => assert_eq!(a, b),
                    (a, b) => panic!("pose {k}, start {j}: {a:?} against {b:?}"),
                }
            }
        }
        assert!(
            solved > 400 && changed > 20,
            "{solved} solved, {changed} changed"
        );
        println!("{solved} solved, {changed} changed");
    }

    /// The build the processor runs (for AVX-512 or AVX2) and the plain
    /// build give the same solutions to the bit (on a processor with
    /// neither, both calls run the plain build), from home and tracking.
    #[test]
    fn the_register_build_equals_the_plain_build_to_the_bit() {
        let (kin, poses) = example_and_poses(100, 5);
        let opts = NewtonOptions::default();
        let mut from = Prepared::new_body(&kin, &kin.home).unwrap();
        for (k, p) in poses.iter().enumerate() {
            let legs = kin.readings(&kin.inverse(p).unwrap()).legs;
            let plain = newton_body(&kin, &legs, &kin.home, &opts).unwrap();
            let wide = newton(&kin, &legs, &kin.home, &opts).unwrap();
            assert_eq!(plain.pose, wide.pose, "pose {k} from home");
            assert_eq!(plain.iterations, wide.iterations);
            let (a, next) = newton_from_body(&kin, &legs, &from, &opts).unwrap();
            let (b, _) = newton_from(&kin, &legs, &from, &opts).unwrap();
            assert_eq!(a.pose, b.pose, "pose {k} tracking");
            from = next;
        }
    }

    /// The LU with reciprocal pivots solves a 6 x 6 system that needs row
    /// swaps to 1e-15, and gives the determinant's sign.
    #[test]
    fn lu6_solves_with_pivoting_and_gives_the_sign() {
        let a: Rows = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let x = (i * 6 + j) as f64;
                (0.7 * x).sin() + if (i + 1) % 6 == j { 3.0 } else { 0.0 }
            })
        });
        let m = nalgebra::Matrix6::from_fn(|i, j| a[i][j]);
        let mut lu = Lu6::unfactorised(a);
        assert!(lu.factor());
        assert_ne!(lu.perm, [0, 1, 2, 3, 4, 5], "the test needs row swaps");
        let x = Vector6::new(1.0, -2.0, 0.5, 3.0, -1.5, 2.5);
        let got = lu.solve(&(m * x));
        assert!((got - x).abs().max() < 1e-14, "{got}");
        assert_eq!(lu.positive, m.determinant() > 0.0);
        let mut singular = lu.clone();
        singular.matrix = [[1.0; 6]; 6];
        assert!(!singular.factor());
    }
}
