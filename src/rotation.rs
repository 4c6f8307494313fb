//! Small rotation helpers: elementary rotations, the `Euler(az, ay, ax) =
//! Rz(az) Ry(ay) Rx(ax)` convention of the robot file, its partial
//! derivatives, and the inverse map from a rotation matrix to angles.

use nalgebra::{Matrix3, Vector3};

/// Rotation about x by `a` radians.
pub fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation about y by `a` radians.
pub fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about z by `a` radians.
pub fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `Rz(az) Ry(ay) Rx(ax)` for angles stored as `(az, ay, ax)` in radians.
pub fn euler(angles: &Vector3<f64>) -> Matrix3<f64> {
    rz(angles[0]) * ry(angles[1]) * rx(angles[2])
}

/// The Euler rotation and its three partial derivatives with respect to
/// `az`, `ay`, `ax`.
pub fn euler_with_derivatives(angles: &Vector3<f64>) -> (Matrix3<f64>, [Matrix3<f64>; 3]) {
    let (z, y, x) = (rz(angles[0]), ry(angles[1]), rx(angles[2]));
    let r = z * y * x;
    let d_az = skew(&Vector3::z()) * r;
    let d_ay = z * skew(&Vector3::y()) * y * x;
    let d_ax = r * skew(&Vector3::x());
    (r, [d_az, d_ay, d_ax])
}

/// Angles `(az, ay, ax)` of a rotation matrix in the `Rz Ry Rx` convention,
/// with `ay` in [-pi/2, pi/2].
pub fn euler_angles(r: &Matrix3<f64>) -> Vector3<f64> {
    let ay = (-r[(2, 0)]).atan2(r[(0, 0)].hypot(r[(1, 0)]));
    let az = r[(1, 0)].atan2(r[(0, 0)]);
    let ax = r[(2, 1)].atan2(r[(2, 2)]);
    Vector3::new(az, ay, ax)
}

/// Cross-product matrix: `skew(a) * b == a.cross(&b)`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// Rotation matrix of a rotation vector (axis times angle, radians).
pub fn exp_so3(w: &Vector3<f64>) -> Matrix3<f64> {
    *nalgebra::Rotation3::new(*w).matrix()
}

/// Rotation vector of a rotation matrix (inverse of [`exp_so3`]), accurate
/// near the identity (angle from `atan2`, not `acos`).
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let w = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let s = w.norm();
    let c = (r.trace() - 1.0) * 0.5;
    let angle = s.atan2(c);
    if angle < 1e-3 {
        // sin(angle)/angle ~ 1 - angle^2/6
        return w * (1.0 + angle * angle / 6.0);
    }
    if std::f64::consts::PI - angle > 1e-6 {
        return w * (angle / s);
    }
    nalgebra::Rotation3::from_matrix_unchecked(*r).scaled_axis()
}

/// The inverse of the left Jacobian of SO(3) at rotation vector `phi`:
/// `log(exp(d) exp(phi)) = phi + J_l^-1(phi) d + O(d^2)`.
pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let k = skew(phi);
    let c = if t < 1e-4 {
        // 1/t^2 - (1 + cos t) / (2 t sin t) = 1/12 + t^2/720 + ...
        1.0 / 12.0 + t * t / 720.0
    } else {
        1.0 / (t * t) - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

/// The vector of a skew-symmetric matrix (inverse of [`skew`]).
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) * 0.5
}

/// Angle in radians of the rotation `a^T b` (distance between two rotations).
pub fn angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    log_so3(&(a.transpose() * b)).norm()
}

/// Proper-rotation least-squares fit (Kabsch): the `(R, p)` minimising
/// `sum |y_i - (p + R x_i)|^2`. Returns `None` when the points are degenerate
/// (collinear or coincident), where the rotation is not determined.
///
/// The rotation is the unit quaternion of largest eigenvalue of Horn's 4x4
/// matrix, found by Newton's method on its characteristic polynomial and
/// the adjugate (Theobald's QCP): a few dozen flops against a 3x3 SVD.
/// Where that eigenvalue is not well separated from the next (nearly
/// degenerate points) the SVD decides instead.
pub fn kabsch(x: &[Vector3<f64>], y: &[Vector3<f64>]) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let n = x.len() as f64;
    let cx = x.iter().sum::<Vector3<f64>>() / n;
    let cy = y.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    let mut spread = 0.0;
    for (xi, yi) in x.iter().zip(y) {
        let (dx, dy) = (xi - cx, yi - cy);
        h += dy * dx.transpose();
        spread += dx.norm_squared() + dy.norm_squared();
    }
    let r = match quaternion_rotation(&h, 0.5 * spread) {
        Some(r) => r,
        None => svd_rotation(&h)?,
    };
    Some((r, cy - r * cx))
}

/// The proper rotation maximising `tr(R^T h)` (`h = sum dy dx^T`) from the
/// dominant eigenvector of Horn's matrix; `None` when the eigenvalue is
/// not separated enough for the adjugate to give it accurately. `bound`
/// is `(sum |dx|^2 + |dy|^2) / 2`, at or above the largest eigenvalue.
fn quaternion_rotation(h: &Matrix3<f64>, bound: f64) -> Option<Matrix3<f64>> {
    // S[a][b] = sum dx_a dy_b.
    let s = h.transpose();
    let (sxx, sxy, sxz) = (s[(0, 0)], s[(0, 1)], s[(0, 2)]);
    let (syx, syy, syz) = (s[(1, 0)], s[(1, 1)], s[(1, 2)]);
    let (szx, szy, szz) = (s[(2, 0)], s[(2, 1)], s[(2, 2)]);
    let k = nalgebra::Matrix4::new(
        sxx + syy + szz,
        syz - szy,
        szx - sxz,
        sxy - syx,
        syz - szy,
        sxx - syy - szz,
        sxy + syx,
        szx + sxz,
        szx - sxz,
        sxy + syx,
        -sxx + syy - szz,
        syz + szy,
        sxy - syx,
        szx + sxz,
        syz + szy,
        -sxx - syy + szz,
    );
    // det(K - l I) = l^4 + c2 l^2 + c1 l + c0 (K is traceless).
    let c2 = -2.0 * s.norm_squared();
    let c1 = -8.0 * s.determinant();
    let c0 = k.determinant();
    let mut l = bound;
    for _ in 0..50 {
        let p = ((l * l + c2) * l + c1) * l + c0;
        let dp = (4.0 * l * l + 2.0 * c2) * l + c1;
        if !(dp.abs() > 0.0) {
            return None;
        }
        let step = p / dp;
        l -= step;
        if step.abs() <= 1e-14 * l.abs() {
            break;
        }
    }
    let a = k - nalgebra::Matrix4::identity() * l;
    let adj = (0..4)
        .map(|j| adjugate_column(&a, j))
        .max_by(|u, v| u.norm_squared().total_cmp(&v.norm_squared()))?;
    // |adj| is the product of the three other eigenvalues' gaps: demand
    // that they are not small against the scale of K.
    let scale = bound.max(1e-300);
    if !(adj.norm() > 1e-6 * scale * scale * scale) {
        return None;
    }
    let q = adj.normalize();
    let (w, qx, qy, qz) = (q[0], q[1], q[2], q[3]);
    Some(Matrix3::new(
        w * w + qx * qx - qy * qy - qz * qz,
        2.0 * (qx * qy - w * qz),
        2.0 * (qx * qz + w * qy),
        2.0 * (qx * qy + w * qz),
        w * w - qx * qx + qy * qy - qz * qz,
        2.0 * (qy * qz - w * qx),
        2.0 * (qx * qz - w * qy),
        2.0 * (qy * qz + w * qx),
        w * w - qx * qx - qy * qy + qz * qz,
    ))
}

/// Column `j` of the adjugate of `a` (its cofactors along row `j`; `a`
/// symmetric): a null vector of a singular `a` of rank 3.
fn adjugate_column(a: &nalgebra::Matrix4<f64>, j: usize) -> nalgebra::Vector4<f64> {
    let others =
        |skip: usize| -> [usize; 3] { std::array::from_fn(|t| if t < skip { t } else { t + 1 }) };
    let rows = others(j);
    nalgebra::Vector4::from_fn(|i, _| {
        let cols = others(i);
        let m = Matrix3::from_fn(|r, c| a[(rows[r], cols[c])]);
        let sign = if (i + j).is_multiple_of(2) { 1.0 } else { -1.0 };
        sign * m.determinant()
    })
}

/// The proper rotation maximising `tr(R^T h)` by the SVD of `h` (the
/// rotation nearest `h`); `None` for degenerate points (a second singular
/// value below 1e-12 of the first).
pub fn svd_rotation(h: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let s = svd.singular_values;
    if !(s[1] > 1e-12 * s[0].max(1e-300)) {
        return None;
    }
    let det = (u * vt).determinant();
    let d = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, det.signum()));
    Some(u * d * vt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn euler_round_trip_and_derivatives() {
        let a = Vector3::new(0.3, -0.4, 1.1);
        let r = euler(&a);
        assert!((euler_angles(&r) - a).norm() < 1e-14);
        let nal = nalgebra::Rotation3::from_euler_angles(a[2], a[1], a[0]);
        assert!((nal.matrix() - r).norm() < 1e-14);
        let (_, d) = euler_with_derivatives(&a);
        for k in 0..3 {
            let h = 1e-6;
            let mut ap = a;
            ap[k] += h;
            let mut am = a;
            am[k] -= h;
            let fd = (euler(&ap) - euler(&am)) / (2.0 * h);
            assert!((fd - d[k]).norm() < 1e-9, "derivative {k}");
        }
    }

    #[test]
    fn log_is_the_inverse_of_exp() {
        for w in [
            Vector3::new(1e-9, -2e-9, 3e-10),
            Vector3::new(0.01, 0.2, -0.3),
            Vector3::new(1.0, -2.0, 0.5),
            Vector3::new(0.0, 0.0, 3.1),
        ] {
            let back = log_so3(&exp_so3(&w));
            assert!(
                (back - w).norm() <= 1e-12 * w.norm().max(1e-3),
                "{w:?} -> {back:?}"
            );
        }
    }

    #[test]
    fn left_jacobian_inverse_matches_finite_differences() {
        for phi in [
            Vector3::new(0.3, -0.2, 0.5),
            Vector3::new(1e-6, 2e-6, -1e-6),
        ] {
            let j = left_jacobian_inverse(&phi);
            for k in 0..3 {
                let h = 1e-7;
                let mut d = Vector3::zeros();
                d[k] = h;
                let plus = log_so3(&(exp_so3(&d) * exp_so3(&phi)));
                let minus = log_so3(&(exp_so3(&(-d)) * exp_so3(&phi)));
                let fd = (plus - minus) / (2.0 * h);
                assert!((fd - j.column(k)).norm() < 1e-7, "{phi:?} column {k}");
            }
        }
    }

    #[test]
    fn kabsch_recovers_rigid_motion() {
        let r = euler(&Vector3::new(0.2, 0.1, -0.3));
        let p = Vector3::new(1.0, 2.0, 3.0);
        let x: Vec<_> = (0..5)
            .map(|i| Vector3::new(i as f64, (i * i) as f64, (i as f64).sin()))
            .collect();
        let y: Vec<_> = x.iter().map(|xi| p + r * xi).collect();
        let (rr, pp) = kabsch(&x, &y).unwrap();
        assert!((rr - r).norm() < 1e-12 && (pp - p).norm() < 1e-12);
        let line: Vec<_> = (0..4).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        assert!(kabsch(&line, &line).is_none());
    }

    /// The quaternion rotation equals the SVD one (to 1e-12) on noisy
    /// point sets, including half turns and mirrored targets (where the
    /// best proper rotation is not the best orthogonal one), and a nearly
    /// collinear set goes to the SVD.
    #[test]
    fn quaternion_rotation_matches_the_svd() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut checked = 0;
        for case in 0..400 {
            let axis = Vector3::new(rng.random(), rng.random(), rng.random()).normalize();
            let angle = if case % 10 == 0 {
                std::f64::consts::PI
            } else {
                6.0 * rng.random::<f64>()
            };
            let r =
                nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
            let x: Vec<Vector3<f64>> = (0..6)
                .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()) * 400.0)
                .collect();
            let noise = [0.0, 0.01, 30.0][case % 3];
            let mirror = if case % 7 == 0 { -1.0 } else { 1.0 };
            let y: Vec<Vector3<f64>> = x
                .iter()
                .map(|xi| {
                    let e = Vector3::new(rng.random(), rng.random(), rng.random()) * noise;
                    (r * xi) * mirror + e
                })
                .collect();
            let mut h = Matrix3::zeros();
            let mut spread = 0.0;
            let (cx, cy) = (
                x.iter().sum::<Vector3<f64>>() / 6.0,
                y.iter().sum::<Vector3<f64>>() / 6.0,
            );
            for (xi, yi) in x.iter().zip(&y) {
                h += (yi - cy) * (xi - cx).transpose();
                spread += (xi - cx).norm_squared() + (yi - cy).norm_squared();
            }
            let want = svd_rotation(&h).unwrap();
            if let Some(got) = quaternion_rotation(&h, 0.5 * spread) {
                assert!(
                    (got - want).norm() < 1e-12,
                    "case {case}: {}",
                    (got - want).norm()
                );
                assert!((got.determinant() - 1.0).abs() < 1e-12);
                checked += 1;
            }
        }
        assert!(checked >= 395, "the fast path decided {checked} of 400");
        let nearly: Vec<_> = (0..4)
            .map(|i| Vector3::new(i as f64, 1e-13 * (i * i) as f64, 0.0))
            .collect();
        let mut h = Matrix3::zeros();
        for xi in &nearly {
            h += xi * xi.transpose();
        }
        assert!(quaternion_rotation(&h, 14.0).is_none());
    }
}
