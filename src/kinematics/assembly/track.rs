//! Following one solution path of the homotopy from `s = 0` to `s = 1`: a
//! fourth-order Runge-Kutta predictor on `dz/ds = −H_z⁻¹ H_s`, a Newton
//! corrector that must contract fast (so that a step never lands on a
//! neighbouring path), the step doubled after two successes and halved
//! after a failure. After each step the point is scaled to unit length and
//! the chart becomes `z̄·z = 1`, the chart in which Newton's updates are
//! orthogonal to the point: the system stays as well conditioned as the
//! path allows however far it travels in a fixed chart.

use super::homotopy::{norm, Frozen, Homotopy};
use super::lu::Lu8;
use super::study::{Z, ZERO};

/// The longest step in `s`.
const MAX_STEP: f64 = 0.25;
/// The first step.
const FIRST_STEP: f64 = 0.05;
/// A path whose step falls below this stalls there,
const MIN_STEP: f64 = 1e-13;
/// and so does one within this of `s = 1` whose step falls below
/// `END_STEP` times what remains: it is entering a singular end point or
/// infinity, which the classification recognises from there.
const NEAR_END: f64 = 1e-4;
const END_STEP: f64 = 1e-3;
/// Steps (accepted and refused) after which a path stalls.
const MAX_STEPS: usize = 2000;
/// Newton iterations of one correction.
const CORRECTOR_ITERATIONS: usize = 3;
/// A correction converges when its update is below this, relative to `|z|`.
const CORRECTOR_TOLERANCE: f64 = 1e-7;
/// Largest first update of a correction, relative to `|z|`.
const FIRST_UPDATE: f64 = 0.05;
/// The predictor error (first update relative to `|z|`) the step size
/// aims at.
const TARGET_ERROR: f64 = 1e-2;
/// Each Newton update of a correction must be at most this fraction of the
/// one before,
const CONTRACTION: f64 = 0.1;
/// unless both are below this, relative to `|z|`: Newton has reached the
/// rounding floor of an ill-conditioned point (near the set `e = 0`,
/// `g·g = 0` that solves every leg equation).
const NOISE_FLOOR: f64 = 1e-7;

/// Where a path ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Outcome {
    /// At `s = 1`.
    Reached,
    /// Before `s = 1`: the step fell below the smallest (the path nears a
    /// singular point or infinity) or the step count ran out.
    Stalled,
}

/// The end of one path.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PathEnd {
    /// The last point reached.
    pub z: Z,
    /// Its `s`.
    pub s: f64,
    /// Steps tried.
    pub steps: usize,
    /// How it ended.
    pub outcome: Outcome,
}

/// The tangent `dz/ds` at `(z, s)`, or `None` where `H_z` is singular.
#[inline(always)]
fn tangent(at: &Frozen, z: &Z, chart: &Z) -> Option<Z> {
    let mut jac = [[ZERO; 8]; 8];
    at.eval(z, chart, &mut jac);
    let lu = Lu8::factor(jac)?;
    Some(lu.solve(&at.ds(z)).map(|x| -x))
}

/// `a + k b`.
#[inline(always)]
fn add(a: &Z, k: f64, b: &Z) -> Z {
    std::array::from_fn(|i| a[i] + b[i] * k)
}

/// The Runge-Kutta prediction at `s + ds`, from `here`, the system at `s`,
/// with the system at `s + ds`.
#[inline(always)]
fn predict(h: &Homotopy, here: &Frozen, z: &Z, s: f64, ds: f64, chart: &Z) -> Option<(Z, Frozen)> {
    let (mid, end) = (h.at(s + ds / 2.0), h.at(s + ds));
    let k1 = tangent(here, z, chart)?;
    let k2 = tangent(&mid, &add(z, ds / 2.0, &k1), chart)?;
    let k3 = tangent(&mid, &add(z, ds / 2.0, &k2), chart)?;
    let k4 = tangent(&end, &add(z, ds, &k3), chart)?;
    let next = std::array::from_fn(|i| z[i] + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * (ds / 6.0));
    Some((next, end))
}

/// One Newton update at `(z, s)` in `chart`: the new point and the
/// update's norm.
#[inline(always)]
pub(crate) fn newton_step(at: &Frozen, z: &Z, chart: &Z) -> Option<(Z, f64)> {
    let mut jac = [[ZERO; 8]; 8];
    let r = at.eval(z, chart, &mut jac);
    let lu = Lu8::factor(jac)?;
    let dz = lu.solve(&r);
    let next = std::array::from_fn(|i| z[i] - dz[i]);
    Some((next, norm(&dz)))
}

/// The corrected point in the system `at` with the size of the first
/// update relative to `|z|` (the predictor's error), or `None` where
/// Newton does not contract.
#[inline(always)]
fn correct(at: &Frozen, mut z: Z, chart: &Z) -> Option<(Z, f64)> {
    let mut last = f64::INFINITY;
    let mut first = 0.0;
    for k in 0..CORRECTOR_ITERATIONS {
        let (next, du) = newton_step(at, &z, chart)?;
        let scale = norm(&next);
        if !du.is_finite() || (k == 0 && du > FIRST_UPDATE * scale) {
            return None;
        }
        if k == 0 {
            first = du / scale;
        }
        if du > CONTRACTION * last {
            let floor = NOISE_FLOOR * scale;
            return (du <= floor && last <= floor).then_some((z, first));
        }
        z = next;
        if du <= CORRECTOR_TOLERANCE * scale {
            return Some((z, first));
        }
        last = du;
    }
    None
}

/// `z` scaled to unit length, with its chart `z̄`.
#[inline(always)]
fn recharted(z: &Z) -> (Z, Z) {
    let n = norm(z);
    let unit = z.map(|x| x / n);
    (unit, unit.map(|x| x.conj()))
}

/// Follow the path from `start` at `s = 0`, in the AVX2 build where the
/// processor has AVX2 (the same results to the bit: no fused
/// multiply-adds, no reordered sums; only wider registers).
pub(crate) fn track(h: &Homotopy, start: &Z) -> PathEnd {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor supports AVX2 (checked just above).
            return unsafe { track_avx2(h, start) };
        }
    }
    track_body(h, start)
}

/// [`track`] compiled with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn track_avx2(h: &Homotopy, start: &Z) -> PathEnd {
    track_body(h, start)
}

/// [`track`] without the dispatch.
#[inline(always)]
pub(crate) fn track_body(h: &Homotopy, start: &Z) -> PathEnd {
    let (mut z, mut chart) = recharted(start);
    let mut s = 0.0;
    let mut here = h.at(0.0);
    let mut step = FIRST_STEP;
    for steps in 1..=MAX_STEPS {
        let next_s = if s + step >= 1.0 { 1.0 } else { s + step };
        let predicted = predict(h, &here, &z, s, next_s - s, &chart);
        match predicted.and_then(|(p, end)| Some((correct(&end, p, &chart)?, end))) {
            Some(((next, error), end)) => {
                (z, chart) = recharted(&next);
                s = next_s;
                here = end;
                if s == 1.0 {
                    return PathEnd {
                        z,
                        s,
                        steps,
                        outcome: Outcome::Reached,
                    };
                }
                // The predictor's error grows as step^5.
                let grow = 0.9 * (TARGET_ERROR / error.max(1e-300)).powf(0.2);
                step = (step * grow.clamp(0.5, 2.0)).min(MAX_STEP);
            }
            None => {
                step /= 2.0;
                let rest = 1.0 - s;
                if step < MIN_STEP || (rest < NEAR_END && step < END_STEP * rest) {
                    return PathEnd {
                        z,
                        s,
                        steps,
                        outcome: Outcome::Stalled,
                    };
                }
            }
        }
    }
    PathEnd {
        z,
        s,
        steps: MAX_STEPS,
        outcome: Outcome::Stalled,
    }
}
