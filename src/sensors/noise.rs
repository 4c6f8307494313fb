//! The sensor-noise model: independent Gaussian errors whose standard
//! deviations are the stated sensor accuracies, and the covariance of the
//! external device's pose reading implied by the target points it
//! measures. Simulation draws from it; calibration weights by it.

use nalgebra::{Matrix3, Vector3};

/// Standard deviations of every sensor (internal units: mm, rad).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct NoiseModel {
    /// Leg-sensor standard deviation (sensor units; mm for gain 1).
    pub leg: f64,
    /// Encoder standard deviation (rad).
    pub encoder: f64,
    /// Standard deviation of each coordinate of each target point the
    /// pose-measuring device sees (mm).
    pub device_point: f64,
    /// Radius of the device's three-point target around `b0` (mm).
    pub device_radius: f64,
    /// Standard deviation of each coordinate of a position-only device's
    /// point reading (laser tracker, `p1.x ...`), mm.
    pub point: f64,
    /// The measuring device the device values describe, when they are a
    /// preset's.
    pub device: Option<Device>,
}

/// A kind of external measuring device, with documented default
/// accuracies (`--device`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Device {
    /// Coordinate measuring machine: 5 um per target-point coordinate (the
    /// paper's cell).
    Cmm,
    /// Laser tracker: 15 um per point coordinate (about 2 m from the
    /// tracker: 15 um + 6 um/m maximum permissible error, taken as one
    /// standard deviation); a 6-DoF probe as three points 100 mm apart.
    LaserTracker,
    /// Optical motion capture: 0.15 mm per marker coordinate, a rigid body
    /// as three markers 100 mm from its origin.
    Mocap,
}

impl Device {
    /// Standard deviation of one point coordinate (mm).
    pub fn point_sigma(self) -> f64 {
        match self {
            Device::Cmm => 0.005,
            Device::LaserTracker => 0.015,
            Device::Mocap => 0.15,
        }
    }

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Device::Cmm => "cmm",
            Device::LaserTracker => "laser-tracker",
            Device::Mocap => "mocap",
        }
    }
}

/// Covariance of a device pose reading `(T0, R0)`: isotropic position and
/// a rotation covariance diagonal in the `b0` axes (rotation errors
/// `R0 <- exp(R0 w) R0`, `w` about the `b0` axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DevicePoseNoise {
    /// Variance of each position coordinate (mm^2).
    pub position: f64,
    /// Rotation variances about the `b0` axes x, y, z (rad^2).
    pub rotation: [f64; 3],
}

impl DevicePoseNoise {
    /// The rotation covariance in the `a0` frame for a reading `R0`.
    pub fn rotation_in_a0(&self, r0: &Matrix3<f64>) -> Matrix3<f64> {
        r0 * Matrix3::from_diagonal(&Vector3::from(self.rotation)) * r0.transpose()
    }
}

impl NoiseModel {
    /// The paper's cell: leg sensors 4 um, encoders 0.001 deg, coordinate
    /// measuring machine 5 um per point (three points at 100 mm from
    /// `b0`); a laser tracker's points also at 5 um.
    pub fn paper() -> NoiseModel {
        NoiseModel {
            leg: 0.004,
            encoder: 0.001f64.to_radians(),
            device_point: 0.005,
            device_radius: 100.0,
            point: 0.005,
            device: Some(Device::Cmm),
        }
    }

    /// The default noise model of a measurement set-up: the paper's, with
    /// a laser tracker's accuracies for a position-only (`points`) device.
    /// `simulate`, `plan`, `observe` and `calibrate` share it, so that
    /// clean simulated data fit at `s^2` near 1.
    pub fn for_device(device: crate::method::DeviceKind) -> NoiseModel {
        match device {
            crate::method::DeviceKind::Points => NoiseModel::with_device(Device::LaserTracker),
            _ => NoiseModel::paper(),
        }
    }

    /// The paper's leg and encoder sensors with a device's accuracies.
    pub fn with_device(device: Device) -> NoiseModel {
        NoiseModel {
            device_point: device.point_sigma(),
            point: device.point_sigma(),
            device: Some(device),
            ..NoiseModel::paper()
        }
    }

    /// No noise at all.
    pub fn none() -> NoiseModel {
        NoiseModel {
            leg: 0.0,
            encoder: 0.0,
            device_point: 0.0,
            device_radius: 100.0,
            point: 0.0,
            device: None,
        }
    }

    /// Whether every standard deviation is zero.
    pub fn is_none(&self) -> bool {
        self.leg == 0.0 && self.encoder == 0.0 && self.device_point == 0.0 && self.point == 0.0
    }

    /// The three target points the pose-measuring device sees, in the `b0`
    /// frame: a circle of radius `device_radius` in its xy plane.
    pub fn device_target(&self) -> [Vector3<f64>; 3] {
        let r = self.device_radius;
        std::array::from_fn(|j| {
            let t = 2.0 * std::f64::consts::PI * j as f64 / 3.0;
            Vector3::new(r * t.cos(), r * t.sin(), 0.0)
        })
    }

    /// The covariance of the pose fitted to the device's target points,
    /// each coordinate with variance `s^2`: the centroid has `s^2 / N` per
    /// axis and the rotation `s^2 (sum_j |x_j|^2 I - x_j x_j^T)^-1` (points
    /// about their centroid). For the three-point circle that is
    /// `s^2/(1.5 r^2)` about x and y and `s^2/(3 r^2)` about z.
    pub fn device_pose(&self) -> DevicePoseNoise {
        let pts = self.device_target();
        let c = pts.iter().sum::<Vector3<f64>>() / 3.0;
        let mut m = Matrix3::zeros();
        for x in &pts {
            let d = x - c;
            m += Matrix3::identity() * d.norm_squared() - d * d.transpose();
        }
        let s2 = self.device_point * self.device_point;
        // The three points lie in the xy plane of b0, so m is diagonal.
        DevicePoseNoise {
            position: s2 / 3.0,
            rotation: [s2 / m[(0, 0)], s2 / m[(1, 1)], s2 / m[(2, 2)]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_point_target_covariance() {
        let n = NoiseModel::paper();
        let d = n.device_pose();
        let (s2, r2) = (0.005f64 * 0.005, 100.0f64 * 100.0);
        assert!((d.position - s2 / 3.0).abs() < 1e-18);
        assert!((d.rotation[0] - s2 / (1.5 * r2)).abs() < 1e-20);
        assert!((d.rotation[1] - s2 / (1.5 * r2)).abs() < 1e-20);
        assert!((d.rotation[2] - s2 / (3.0 * r2)).abs() < 1e-20);
    }
}

/// User overrides of a noise model: a device preset, then standard
/// deviations (mm; the encoder's in deg), as `--device` and `--sigma-*`
/// give them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SigmaOverrides {
    /// Device preset (sets the device and point accuracies).
    pub device: Option<Device>,
    /// Leg sensor (sensor units; mm for gain 1).
    pub leg: Option<f64>,
    /// Encoders (deg).
    pub encoder: Option<f64>,
    /// Pose device, per target-point coordinate (mm).
    pub device_point: Option<f64>,
    /// Position-only device, per point coordinate (mm).
    pub point: Option<f64>,
}

/// Which standard deviation an override sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sigma {
    /// The leg sensor's.
    Leg,
    /// The encoders'.
    Encoder,
    /// The pose device's.
    DevicePoint,
    /// The position-only device's.
    Point,
}

/// An override that is not a usable standard deviation.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("expected a finite standard deviation {}, found {value}", if *allow_zero { ">= 0" } else { "> 0" })]
pub struct BadSigma {
    /// Which one.
    pub which: Sigma,
    /// The value given.
    pub value: f64,
    /// Whether zero was allowed.
    pub allow_zero: bool,
}

impl SigmaOverrides {
    /// Apply the preset, then the values; zero is accepted only when
    /// `allow_zero` (exact simulated readings, never as weights).
    pub fn apply(&self, n: &mut NoiseModel, allow_zero: bool) -> Result<(), BadSigma> {
        if let Some(d) = self.device {
            n.device_point = d.point_sigma();
            n.point = d.point_sigma();
            n.device = Some(d);
        }
        for (which, v, slot, to_internal) in [
            (Sigma::Leg, self.leg, &mut n.leg, 1.0),
            (
                Sigma::Encoder,
                self.encoder,
                &mut n.encoder,
                1f64.to_radians(),
            ),
            (
                Sigma::DevicePoint,
                self.device_point,
                &mut n.device_point,
                1.0,
            ),
            (Sigma::Point, self.point, &mut n.point, 1.0),
        ] {
            if let Some(value) = v {
                if !(value.is_finite() && (value > 0.0 || (allow_zero && value == 0.0))) {
                    return Err(BadSigma {
                        which,
                        value,
                        allow_zero,
                    });
                }
                *slot = value * to_internal;
            }
        }
        Ok(())
    }
}
