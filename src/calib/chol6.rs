//! Cholesky factorisation of a 6x6 symmetric positive definite matrix on
//! the stack, written out. Every configuration with a latent (its platform
//! pose, or the device's noise) factors one per pass, and a weighted M-II
//! pose fit one per Gauss-Newton step; nalgebra's generic factorisation
//! costs several times more at this size. The reciprocals of the pivots
//! are kept, so that the solves, run once per residual row, multiply
//! instead of dividing.

use nalgebra::{Matrix6, Vector6};

/// `A = L L^T` with `L` lower-triangular (row-major, upper part zero).
#[derive(Clone, Copy, Debug)]
pub struct Chol6 {
    l: [[f64; 6]; 6],
    /// `1 / L[i][i]`.
    inv: [f64; 6],
}

impl Chol6 {
    /// Factor `a` (its lower triangle is read); `None` unless every pivot
    /// is positive.
    pub fn new(a: &Matrix6<f64>) -> Option<Chol6> {
        let mut l = [[0.0; 6]; 6];
        let mut inv = [0.0; 6];
        for j in 0..6 {
            let mut d = a[(j, j)];
            for k in 0..j {
                d -= l[j][k] * l[j][k];
            }
            if !(d > 0.0) {
                return None;
            }
            let ljj = d.sqrt();
            l[j][j] = ljj;
            inv[j] = 1.0 / ljj;
            for i in j + 1..6 {
                let mut s = a[(i, j)];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                l[i][j] = s * inv[j];
            }
        }
        Some(Chol6 { l, inv })
    }

    /// The smallest diagonal element of `L`.
    pub fn min_diagonal(&self) -> f64 {
        (0..6).map(|i| self.l[i][i]).fold(f64::INFINITY, f64::min)
    }

    /// `L^-1 b`.
    pub fn solve_lower(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let mut x = *b;
        for i in 0..6 {
            let mut s = x[i];
            for k in 0..i {
                s -= self.l[i][k] * x[k];
            }
            x[i] = s * self.inv[i];
        }
        x
    }

    /// `A^-1 b`.
    pub fn solve(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let mut x = self.solve_lower(b);
        for i in (0..6).rev() {
            let mut s = x[i];
            for k in i + 1..6 {
                s -= self.l[k][i] * x[k];
            }
            x[i] = s * self.inv[i];
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against nalgebra on a positive definite matrix with a condition
    /// number of about 1e6; an indefinite one is refused.
    #[test]
    fn factor_and_solves_match_the_generic_cholesky() {
        let b =
            Matrix6::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0 + (i == j) as u8 as f64);
        let a = b * b.transpose()
            + Matrix6::from_diagonal(&Vector6::from_fn(|i, _| 1e-3 * (i + 1) as f64));
        let rhs = Vector6::new(1.0, -2.0, 0.5, 3.0, -1.0, 2.0);
        let c = Chol6::new(&a).unwrap();
        let want = a.cholesky().unwrap();
        let x = c.solve(&rhs);
        assert!((x - want.solve(&rhs)).norm() < 1e-9 * x.norm(), "{x}");
        assert!((a * x - rhs).norm() < 1e-8);
        let y = c.solve_lower(&rhs);
        assert!((want.l() * y - rhs).norm() < 1e-10);
        let lmin = want.l().diagonal().min();
        assert!((c.min_diagonal() - lmin).abs() < 1e-12 * lmin.max(1.0));
        let mut indefinite = a;
        indefinite[(3, 3)] = -1.0;
        assert!(Chol6::new(&indefinite).is_none());
    }
}
