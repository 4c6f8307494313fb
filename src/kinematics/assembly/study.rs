//! Study coordinates of a rigid motion and the leg equations in them
//! (docs/model.md, "Every assembly mode").
//!
//! A motion `v -> R v + t` is the point `z = (e, g)` of complex projective
//! 7-space with `R v = e v ē / (e·e)` and `t = 2 g ē / (e·e)` (quaternion
//! products, `e·e` the bilinear square, not the Hermitian norm) on the
//! Study quadric `e·g = 0`. Multiplied by `e·e`, the squared length of the
//! leg from base point `X` to platform point `x` is a quadric in `z`:
//!
//! `(x·x + X·X − L²) e·e − 2 (e x)·(X e) + 4 (e x)·g − 4 g·(X e) + 4 g·g = 0`,
//!
//! that is `e^T E e + e^T G g + 4 g·g` with `E` symmetric. Every term is a
//! polynomial, so the same formulas hold for complex points and complex
//! geometries (the start system of the homotopy is one).

use nalgebra::Complex;

/// A complex number.
pub(crate) type C = Complex<f64>;

/// Zero.
pub(crate) const ZERO: C = C::new(0.0, 0.0);

/// A point of the Study coordinates: `e` in 0..4, `g` in 4..8.
pub(crate) type Z = [C; 8];

/// A quaternion `(w, x, y, z)`.
type Quat = [C; 4];

/// The pure quaternion of a vector.
fn pure(v: &[C; 3]) -> Quat {
    [ZERO, v[0], v[1], v[2]]
}

/// `L(a)`: `a b = L(a) b`.
fn left(a: &Quat) -> [[C; 4]; 4] {
    [
        [a[0], -a[1], -a[2], -a[3]],
        [a[1], a[0], -a[3], a[2]],
        [a[2], a[3], a[0], -a[1]],
        [a[3], -a[2], a[1], a[0]],
    ]
}

/// `R(b)`: `a b = R(b) a`.
fn right(b: &Quat) -> [[C; 4]; 4] {
    [
        [b[0], -b[1], -b[2], -b[3]],
        [b[1], b[0], b[3], -b[2]],
        [b[2], -b[3], b[0], b[1]],
        [b[3], b[2], -b[1], b[0]],
    ]
}

/// The quaternion product `a b`.
fn mul(a: &Quat, b: &Quat) -> Quat {
    let l = left(a);
    std::array::from_fn(|i| (0..4).map(|k| l[i][k] * b[k]).sum())
}

/// The conjugate `ā`.
fn conj(a: &Quat) -> Quat {
    [a[0], -a[1], -a[2], -a[3]]
}

/// The bilinear dot product of two complex vectors.
pub(crate) fn dot<const N: usize>(a: &[C; N], b: &[C; N]) -> C {
    (0..N).map(|k| a[k] * b[k]).sum()
}

/// One leg's quadric `e^T E e + e^T G g + 4 g·g`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct LegQuadric {
    /// `E` (symmetric).
    pub e: [[C; 4]; 4],
    /// `G`.
    pub g: [[C; 4]; 4],
}

impl LegQuadric {
    /// The quadric of the leg from base point `base` to platform point
    /// `platform` of squared length `len2`.
    pub fn new(base: &[C; 3], platform: &[C; 3], len2: C) -> LegQuadric {
        let (xq, bq) = (pure(platform), pure(base));
        let (rx, lx) = (right(&xq), left(&bq));
        let alpha = dot(platform, platform) + dot(base, base) - len2;
        let mut e = [[ZERO; 4]; 4];
        let mut g = [[ZERO; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                // (e x)·(X e) = e^T R(x)^T L(X) e, symmetrised.
                let m_ij: C = (0..4).map(|k| rx[k][i] * lx[k][j]).sum();
                let m_ji: C = (0..4).map(|k| rx[k][j] * lx[k][i]).sum();
                e[i][j] = -(m_ij + m_ji);
                // 4 (e x)·g − 4 g·(X e) = e^T (4 R(x)^T − 4 L(X)^T) g.
                g[i][j] = (rx[j][i] - lx[j][i]) * 4.0;
            }
            e[i][i] += alpha;
        }
        LegQuadric { e, g }
    }

    /// The quadric's value at `z`.
    #[cfg(test)]
    pub fn value(&self, z: &Z) -> C {
        let mut f = ZERO;
        for i in 0..4 {
            let mut row = ZERO;
            for j in 0..4 {
                row += self.e[i][j] * z[j] + self.g[i][j] * z[4 + j];
            }
            f += z[i] * row + z[4 + i] * z[4 + i] * 4.0;
        }
        f
    }

    /// The quadric as one symmetric 8x8 matrix `Q`, `f = z^T Q z`.
    pub fn matrix(&self) -> [[C; 8]; 8] {
        let mut q = [[ZERO; 8]; 8];
        for i in 0..4 {
            for j in 0..4 {
                q[i][j] = self.e[i][j];
                q[i][4 + j] = self.g[i][j] * 0.5;
                q[4 + j][i] = self.g[i][j] * 0.5;
            }
            q[4 + i][4 + i] = C::new(4.0, 0.0);
        }
        q
    }
}

/// The Study quadric `e·g` as a symmetric 8x8 matrix.
pub(crate) fn study_matrix() -> [[C; 8]; 8] {
    let mut q = [[ZERO; 8]; 8];
    for i in 0..4 {
        q[i][4 + i] = C::new(0.5, 0.0);
        q[4 + i][i] = C::new(0.5, 0.0);
    }
    q
}

/// The Study coordinates of a real motion (`e` the unit quaternion of `r`).
#[cfg(test)]
pub(crate) fn from_pose(r: &nalgebra::Matrix3<f64>, t: &nalgebra::Vector3<f64>) -> Z {
    let q = nalgebra::UnitQuaternion::from_matrix(r);
    let e: Quat = [q.w, q.i, q.j, q.k].map(|x| C::new(x, 0.0));
    let tq = pure(&[t.x, t.y, t.z].map(|x| C::new(x, 0.0)));
    let g = mul(&tq, &e).map(|x| x * 0.5);
    [e[0], e[1], e[2], e[3], g[0], g[1], g[2], g[3]]
}

/// The complex rotation and translation of Study coordinates (any scale),
/// or `None` where `e·e` vanishes (a point at infinity).
pub(crate) fn to_motion(z: &Z) -> Option<([[C; 3]; 3], [C; 3])> {
    let e: Quat = [z[0], z[1], z[2], z[3]];
    let g: Quat = [z[4], z[5], z[6], z[7]];
    let n = dot(&e, &e);
    let scale: f64 = z.iter().map(|x| x.norm_sqr()).sum::<f64>();
    if n.norm() <= 1e-300 || n.norm() < 1e-14 * scale {
        return None;
    }
    let inv = n.inv();
    let ec = conj(&e);
    let mut r = [[ZERO; 3]; 3];
    for (c, unit) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        .iter()
        .enumerate()
    {
        let v = pure(&unit.map(|x| C::new(x, 0.0)));
        let rv = mul(&mul(&e, &v), &ec);
        for k in 0..3 {
            r[k][c] = rv[k + 1] * inv;
        }
    }
    let tq = mul(&g, &ec);
    let t = [tq[1] * inv * 2.0, tq[2] * inv * 2.0, tq[3] * inv * 2.0];
    Some((r, t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::euler;
    use nalgebra::Vector3;

    fn c3(v: &Vector3<f64>) -> [C; 3] {
        [v.x, v.y, v.z].map(|x| C::new(x, 0.0))
    }

    /// The leg quadric is `(|R x + t − X|² − L²) e·e` at a real motion, and
    /// the motion comes back from its Study coordinates.
    #[test]
    fn the_leg_quadric_is_the_squared_length_times_e_dot_e() {
        let r = euler(&Vector3::new(0.3, -0.7, 1.1));
        let t = Vector3::new(0.4, -1.2, 2.5);
        let z0 = from_pose(&r, &t);
        // Any scale of the coordinates is the same motion.
        let k = C::new(0.8, -1.9);
        let z = z0.map(|x| x * k);
        let base = Vector3::new(0.9, 0.2, -0.3);
        let platform = Vector3::new(-0.4, 0.6, 0.1);
        let len2 = 3.7;
        let quadric = LegQuadric::new(&c3(&base), &c3(&platform), C::new(len2, 0.0));
        let e: [C; 4] = [z[0], z[1], z[2], z[3]];
        let want = C::new((r * platform + t - base).norm_squared() - len2, 0.0) * dot(&e, &e);
        assert!((quadric.value(&z) - want).norm() < 1e-12 * want.norm().max(1.0));
        let q = quadric.matrix();
        let by_matrix: C = (0..8)
            .map(|i| (0..8).map(|j| z[i] * q[i][j] * z[j]).sum::<C>())
            .sum();
        assert!((by_matrix - want).norm() < 1e-12 * want.norm().max(1.0));
        let g: [C; 4] = [z[4], z[5], z[6], z[7]];
        assert!(dot(&e, &g).norm() < 1e-14);
        let (rc, tc) = to_motion(&z).unwrap();
        for i in 0..3 {
            assert!((tc[i] - C::new(t[i], 0.0)).norm() < 1e-13);
            for j in 0..3 {
                assert!((rc[i][j] - C::new(r[(i, j)], 0.0)).norm() < 1e-13);
            }
        }
    }
}
