//! Constraint equations: per configuration, residuals and their analytic
//! Jacobian with respect to the full parameter vector (MODEL.md section 3).
//!
//! Each method eliminates the free joint variables of its row of Table I
//! in closed form: `m1` (inverse-kinematics residuals), `m2` (Procrustes
//! elimination of the platform pose), `m2_distance` (the paper's pairwise
//! distances), `m3` (loop closure through the measurement chain).
//!
//! Residuals are weighted by the sensor-noise model when one is given:
//! each configuration's residual vector is whitened by the Cholesky factor
//! of its covariance, propagated from the sensors' standard deviations
//! through the measurement Jacobian evaluated at fixed reference
//! parameters (so the weights, and therefore the cost function, do not
//! change during a fit and the analytic Jacobian stays exact).

pub mod m1;
pub mod m2;
pub mod m2_distance;
pub mod m3;

use crate::calib::model::CalibModel;
use crate::params::N_PARAMS;
use crate::robot::Pose;
use crate::sim::NoiseModel;

/// Most residuals one configuration gives (M-II Procrustes, M-III).
pub const MAX_RESIDUALS: usize = 18;
/// Measurement columns of one configuration: `L1..L6`, `phi1.1..phi6.2`,
/// device position (3) and device small rotation (3).
pub const N_MEAS: usize = 24;

/// Why the equations cannot be evaluated at some parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// Pose `pose` (0-based) is not computable (e.g. degenerate leg points).
    #[error("configuration {pose}: {reason}")]
    NotComputable {
        /// 0-based pose index.
        pose: usize,
        /// What failed.
        reason: String,
    },
}

/// The measurements the equations read (internal units).
#[derive(Clone, Copy)]
pub struct Data<'a> {
    /// Leg readings per pose.
    pub legs: &'a [[f64; 6]],
    /// Encoder readings per pose (rad), if the method uses them.
    pub phi: Option<&'a [[[f64; 2]; 6]]>,
    /// Device readings per pose, if the method uses them.
    pub device: Option<&'a [Pose]>,
}

impl Data<'_> {
    /// Number of poses.
    pub fn len(&self) -> usize {
        self.legs.len()
    }

    /// Whether there are no poses.
    pub fn is_empty(&self) -> bool {
        self.legs.is_empty()
    }
}

/// Scratch space for one configuration's residuals and Jacobians, reused
/// across poses so that the inner loop does not allocate.
pub struct Block {
    /// Number of residuals used.
    pub m: usize,
    /// Residuals.
    pub r: [f64; MAX_RESIDUALS],
    /// `dr / dP` (row per residual, full parameter vector).
    pub jac: [[f64; N_PARAMS]; MAX_RESIDUALS],
    /// `dr / d(measurements)` at the reference parameters.
    pub jm: [[f64; N_MEAS]; MAX_RESIDUALS],
    /// The residuals before whitening (mm), when `whitened`.
    pub raw: [f64; MAX_RESIDUALS],
    /// Whether `r` was whitened (then `raw` holds the residuals in mm).
    pub whitened: bool,
}

impl Block {
    /// The residuals in mm (before any whitening).
    pub fn residuals_mm(&self) -> &[f64] {
        if self.whitened {
            &self.raw[..self.m]
        } else {
            &self.r[..self.m]
        }
    }
}

impl Block {
    /// A zeroed block on the heap (it is about 20 kB).
    pub fn new() -> Box<Block> {
        Box::new(Block {
            m: 0,
            r: [0.0; MAX_RESIDUALS],
            jac: [[0.0; N_PARAMS]; MAX_RESIDUALS],
            jm: [[0.0; N_MEAS]; MAX_RESIDUALS],
            raw: [0.0; MAX_RESIDUALS],
            whitened: false,
        })
    }

    /// Zero the first `m` rows and set the residual count.
    pub fn reset(&mut self, m: usize, jac: bool) {
        self.m = m;
        self.whitened = false;
        self.r[..m].fill(0.0);
        if jac {
            for row in &mut self.jac[..m] {
                row.fill(0.0);
            }
        }
        for row in &mut self.jm[..m] {
            row.fill(0.0);
        }
    }
}

/// Constraint equations of one method over a data set.
pub trait Equations: Sync {
    /// Residuals per configuration.
    fn residuals_per_pose(&self) -> usize;
    /// Number of configurations.
    fn poses(&self) -> usize;
    /// Degrees of freedom each configuration's residuals lose to the
    /// elimination of free variables (6 for a fitted platform pose), so
    /// that the residual variance `s^2 = cost / dof` uses the right count.
    fn lost_per_pose(&self) -> usize {
        0
    }
    /// Residuals of configuration `k` (whitened when weighted) and, if
    /// `jac`, their Jacobian with respect to the full parameter vector.
    fn eval(
        &self,
        model: &CalibModel,
        k: usize,
        block: &mut Block,
        jac: bool,
    ) -> Result<(), EvalError>;
}

/// Covariance of one configuration's measurements, from a noise model.
#[derive(Clone, Copy, Debug)]
pub struct MeasurementNoise {
    /// Variance of each leg reading.
    pub leg: f64,
    /// Variance of each encoder reading.
    pub encoder: f64,
    /// Variance of each device position coordinate.
    pub device_position: f64,
    /// Device rotation variances about the `b0` axes x, y, z (rad^2).
    pub device_rotation: [f64; 3],
}

impl MeasurementNoise {
    /// The covariance implied by a noise model: the device measures three
    /// points at `device_radius` around `b0` in its xy plane, so its
    /// position (their centroid) has variance `s^2/3` per axis and its
    /// rotation `s^2/(1.5 r^2)` about x and y, `s^2/(3 r^2)` about z.
    pub fn from_model(n: &NoiseModel) -> MeasurementNoise {
        let s2 = n.device_point * n.device_point;
        let r2 = n.device_radius * n.device_radius;
        MeasurementNoise {
            leg: n.leg * n.leg,
            encoder: n.encoder * n.encoder,
            device_position: s2 / 3.0,
            device_rotation: [s2 / (1.5 * r2), s2 / (1.5 * r2), s2 / (3.0 * r2)],
        }
    }
}

/// Weighting of the residuals.
pub struct Weighting {
    /// Measurement covariance.
    pub noise: MeasurementNoise,
    /// Parameters at which the measurement Jacobians (and so the weights)
    /// are evaluated.
    pub reference: CalibModel,
}

/// Whiten the first `m` residuals and Jacobian rows of `block` with the
/// covariance `Jm S Jm^T`, where `S` is the measurement covariance and
/// `device_r` the device rotation of this pose (for the rotation block).
/// With `diagonal`, only the variances are used (each residual divided by
/// its standard deviation), for residual sets whose covariance is singular.
pub fn whiten(
    block: &mut Block,
    noise: &MeasurementNoise,
    device_r: Option<&nalgebra::Matrix3<f64>>,
    pose: usize,
    jac: bool,
    diagonal: bool,
) -> Result<(), EvalError> {
    let m = block.m;
    block.raw[..m].copy_from_slice(&block.r[..m]);
    block.whitened = true;
    let mut rot = nalgebra::Matrix3::zeros();
    if let Some(r0) = device_r {
        let c = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::from(noise.device_rotation));
        rot = r0 * c * r0.transpose();
    }
    let mut var = [0.0; 21];
    var[..6].fill(noise.leg);
    var[6..18].fill(noise.encoder);
    var[18..21].fill(noise.device_position);
    let mut cov = [[0.0; MAX_RESIDUALS]; MAX_RESIDUALS];
    for a in 0..m {
        for b in 0..=a {
            let (ja, jb) = (&block.jm[a], &block.jm[b]);
            let mut s = 0.0;
            for j in 0..21 {
                s += var[j] * ja[j] * jb[j];
            }
            for j in 0..3 {
                for l in 0..3 {
                    s += ja[21 + j] * rot[(j, l)] * jb[21 + l];
                }
            }
            cov[a][b] = s;
            cov[b][a] = s;
        }
    }
    if diagonal {
        for a in 0..m {
            for b in 0..m {
                if a != b {
                    cov[a][b] = 0.0;
                }
            }
        }
    }
    let l = cholesky(&mut cov, m).ok_or_else(|| EvalError::NotComputable {
        pose,
        reason: "the residual covariance from the noise model is singular (a sensor the method uses has zero noise); give it a standard deviation".into(),
    })?;
    // Forward substitution: r <- L^-1 r, J <- L^-1 J.
    for a in 0..m {
        let mut ra = block.r[a];
        for b in 0..a {
            ra -= l[a][b] * block.r[b];
        }
        block.r[a] = ra / l[a][a];
    }
    if !jac {
        return Ok(());
    }
    for a in 0..m {
        for b in 0..a {
            let f = l[a][b];
            if f != 0.0 {
                let (head, tail) = block.jac.split_at_mut(a);
                let (src, dst) = (&head[b], &mut tail[0]);
                for c in 0..N_PARAMS {
                    dst[c] -= f * src[c];
                }
            }
        }
        let inv = 1.0 / l[a][a];
        for c in 0..N_PARAMS {
            block.jac[a][c] *= inv;
        }
    }
    Ok(())
}

/// In-place lower Cholesky factor of the leading `m x m` block; `None` if
/// not positive definite.
fn cholesky(
    a: &mut [[f64; MAX_RESIDUALS]; MAX_RESIDUALS],
    m: usize,
) -> Option<[[f64; MAX_RESIDUALS]; MAX_RESIDUALS]> {
    let scale = (0..m).map(|i| a[i][i]).fold(0.0, f64::max);
    if !(scale > 0.0) {
        return None;
    }
    for j in 0..m {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if !(d > 1e-14 * scale) {
            return None;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..m {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
        for k in j + 1..m {
            a[j][k] = 0.0;
        }
    }
    Some(*a)
}

/// Write a 3-vector into column `col` of rows `row..row+3` of the Jacobian.
#[inline]
pub(crate) fn put_col(
    jac: &mut [[f64; N_PARAMS]; MAX_RESIDUALS],
    row: usize,
    col: usize,
    v: &nalgebra::Vector3<f64>,
    sign: f64,
) {
    for k in 0..3 {
        jac[row + k][col] += sign * v[k];
    }
}
