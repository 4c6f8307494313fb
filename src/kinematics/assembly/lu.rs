//! LU factorisation with partial pivoting of an 8x8 complex matrix: the
//! linear algebra of the path tracker's Newton steps.

use super::study::{C, Z, ZERO};

/// A factorised 8x8 complex matrix `P A = L U`.
#[derive(Clone, Debug)]
pub(crate) struct Lu8 {
    /// `L` below the diagonal (unit diagonal implied), `U` on and above.
    m: [[C; 8]; 8],
    /// Row `k` of `P A` is row `perm[k]` of `A`.
    perm: [usize; 8],
}

/// The 1-norm of a complex number `|re| + |im|`: a cheap pivot size.
#[inline]
fn size(x: C) -> f64 {
    x.re.abs() + x.im.abs()
}

impl Lu8 {
    /// Factorise `a`, or `None` where a pivot is zero or not finite.
    #[inline(always)]
    pub fn factor(mut m: [[C; 8]; 8]) -> Option<Lu8> {
        let mut perm = [0, 1, 2, 3, 4, 5, 6, 7];
        for k in 0..8 {
            let p = (k..8)
                .max_by(|&a, &b| size(m[a][k]).total_cmp(&size(m[b][k])))
                .expect("rows");
            let pivot = m[p][k];
            if !(size(pivot) > 0.0 && size(pivot).is_finite()) {
                return None;
            }
            m.swap(k, p);
            perm.swap(k, p);
            let inv = pivot.inv();
            let (top, rest) = m.split_at_mut(k + 1);
            let row_k = &top[k];
            for row in rest.iter_mut() {
                let f = row[k] * inv;
                row[k] = f;
                for j in k + 1..8 {
                    row[j] -= f * row_k[j];
                }
            }
        }
        Some(Lu8 { m, perm })
    }

    /// Solve `A x = b`.
    #[inline(always)]
    pub fn solve(&self, b: &Z) -> Z {
        let mut x: Z = std::array::from_fn(|k| b[self.perm[k]]);
        for i in 1..8 {
            let mut s = x[i];
            for j in 0..i {
                s -= self.m[i][j] * x[j];
            }
            x[i] = s;
        }
        for i in (0..8).rev() {
            let mut s = x[i];
            for j in i + 1..8 {
                s -= self.m[i][j] * x[j];
            }
            x[i] = s / self.m[i][i];
        }
        x
    }

    /// `A^{-1}`, column by column.
    pub fn inverse(&self) -> [[C; 8]; 8] {
        let mut inv = [[ZERO; 8]; 8];
        for c in 0..8 {
            let mut e = [ZERO; 8];
            e[c] = C::new(1.0, 0.0);
            let col = self.solve(&e);
            for r in 0..8 {
                inv[r][c] = col[r];
            }
        }
        inv
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// `A x = b` is solved to rounding on a random complex matrix, and
    /// `A A^{-1}` is the identity.
    #[test]
    fn the_solution_satisfies_the_system() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut c = || C::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let a: [[C; 8]; 8] = std::array::from_fn(|_| std::array::from_fn(|_| c()));
        let b: Z = std::array::from_fn(|_| c());
        let lu = Lu8::factor(a).unwrap();
        let x = lu.solve(&b);
        for i in 0..8 {
            let ax: C = (0..8).map(|j| a[i][j] * x[j]).sum();
            assert!((ax - b[i]).norm() < 1e-13);
        }
        let inv = lu.inverse();
        for i in 0..8 {
            for j in 0..8 {
                let p: C = (0..8).map(|k| a[i][k] * inv[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((p - C::new(want, 0.0)).norm() < 1e-13);
            }
        }
        let mut singular = a;
        singular[3] = [ZERO; 8];
        assert!(Lu8::factor(singular).is_none());
    }
}
