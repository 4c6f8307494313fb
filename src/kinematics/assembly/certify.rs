//! Smale's alpha test for a root of the Study system in a real chart
//! `l·z = 1`: with `beta = |DF(z)⁻¹ F(z)|` and, the system being
//! quadratic, `gamma = |DF(z)⁻¹ D²F / 2| <= |DF(z)⁻¹|_F (sum_i |Q_i|_F²)^½`,
//! `alpha = beta gamma < (13 − 3√17)/4` proves that Newton's method from
//! `z` converges quadratically to a root `ζ` with `|z − ζ| <= 2 beta`: the
//! root exists, is regular (isolated), and lies in that ball. The test
//! runs in floating point, with `F(z)` enlarged by a bound on its rounding
//! error and the inverse's norm by a safety factor; it is not interval
//! arithmetic.

use super::homotopy::{norm, Homotopy};
use super::lu::Lu8;
use super::study::{study_matrix, LegQuadric, C, Z, ZERO};
use super::track::newton_step;

/// Smale's constant `(13 − 3√17)/4`.
const ALPHA_0: f64 = 0.157_670_780_786_754_6;
/// Safety factor on `|DF⁻¹|` for the error of the computed inverse.
const INVERSE_SAFETY: f64 = 1.01;
/// Newton iterations of the polish before the test.
const POLISH_ITERATIONS: usize = 6;

/// A root that passed the alpha test.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Certified {
    /// The polished root in the chart.
    pub z: Z,
    /// Radius of the ball around `z` that holds the true root (`2 beta`).
    pub radius: f64,
}

/// The bound `(sum_i |Q_i|_F²)^½` of the system's second derivative.
fn second_derivative_bound(quadrics: &[LegQuadric; 6]) -> f64 {
    let frob = |q: &[[C; 8]; 8]| q.iter().flatten().map(|x| x.norm_sqr()).sum::<f64>();
    let study = frob(&study_matrix());
    (study + quadrics.iter().map(|q| frob(&q.matrix())).sum::<f64>()).sqrt()
}

/// A bound on the rounding error of each row of `F(z)`: a multiple of the
/// unit round-off times `|z|^T |Q| |z|`.
fn rounding_bound(quadrics: &[LegQuadric; 6], chart: &Z, z: &Z) -> f64 {
    let eps = f64::EPSILON * 64.0;
    let a: Vec<f64> = z.iter().map(|x| x.norm()).collect();
    let quad = |q: &[[C; 8]; 8]| -> f64 {
        (0..8)
            .map(|i| (0..8).map(|j| a[i] * q[i][j].norm() * a[j]).sum::<f64>())
            .sum()
    };
    let mut sum = quad(&study_matrix()).powi(2);
    for q in quadrics {
        sum += quad(&q.matrix()).powi(2);
    }
    let lin: f64 = (0..8).map(|i| chart[i].norm() * a[i]).sum::<f64>() + 1.0;
    eps * (sum + lin * lin).sqrt()
}

/// Polish `z` by Newton in the system `h` (at `s = 1`) in `chart`.
pub(crate) fn polish(h: &Homotopy, chart: &Z, mut z: Z) -> Z {
    let at = h.at(1.0);
    for _ in 0..POLISH_ITERATIONS {
        match newton_step(&at, &z, chart) {
            Some((next, du)) if du.is_finite() => {
                z = next;
                if du <= 1e-16 * norm(&z) {
                    break;
                }
            }
            _ => break,
        }
    }
    z
}

/// The alpha test at `z` of the fixed system `h` with leg quadrics
/// `quadrics`, in `chart`.
pub(crate) fn alpha_test(
    h: &Homotopy,
    quadrics: &[LegQuadric; 6],
    chart: &Z,
    z: &Z,
) -> Option<Certified> {
    let mut jac = [[ZERO; 8]; 8];
    let (f, _) = h.eval(z, 1.0, chart, &mut jac);
    let lu = Lu8::factor(jac)?;
    let inv = lu.inverse();
    let inv_norm = inv
        .iter()
        .flatten()
        .map(|x| x.norm_sqr())
        .sum::<f64>()
        .sqrt()
        * INVERSE_SAFETY;
    let step = norm(&lu.solve(&f));
    let beta = step + inv_norm * rounding_bound(quadrics, chart, z);
    let gamma = inv_norm * second_derivative_bound(quadrics);
    let alpha = beta * gamma;
    (alpha.is_finite() && alpha < ALPHA_0).then_some(Certified {
        z: *z,
        radius: 2.0 * beta,
    })
}
