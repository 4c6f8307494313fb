//! Forward kinematics: the platform pose from the six leg readings by
//! Newton's method, or in closed form from leg readings plus U-joint
//! encoders (each `B_i` known in `o`, then a proper-rotation Procrustes fit).
//!
//! The fast Newton is in pieces: the LU of the leg Jacobian ([`lu`]), the
//! certificate of the assembly mode ([`certificate`]) and the iteration
//! ([`iteration`]); this module holds the entries, each compiled for
//! AVX-512, AVX2 and plain processors. [`reference`] is the textbook
//! Newton they are tested against.

mod certificate;
mod iteration;
mod lu;
pub mod reference;

use super::{Kinematics, KinematicsError};
use crate::robot::Pose;
use crate::rotation::kabsch;
use iteration::{iterate, leg_residuals};
use lu::Lu6;
use nalgebra::Vector3;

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

/// What the tests of the pieces share.
#[cfg(test)]
pub(crate) mod test_support {
    use crate::kinematics::Kinematics;
    use crate::robot::Pose;

    /// The example robot's kinematics and `n` random reachable poses.
    pub(crate) fn example_and_poses(n: usize, seed: u64) -> (Kinematics, Vec<Pose>) {
        let robot = crate::robot::example_robot();
        let kin = Kinematics::new(&robot);
        let poses = crate::sim::random_poses(&kin, &robot.workspace, n, &mut crate::sim::rng(seed))
            .expect("the example robot reaches random poses");
        (kin, poses)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::exp_so3;
    use test_support::example_and_poses;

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
}
