//! The sensors: their noise model ([`noise`]) and their maps, polynomials
//! from raw sensor readings to the values the model uses
//! ([`crate::robot::SensorMaps`]), applied to measurement data when it is
//! read and inverted when readings are simulated.

pub mod noise;

pub use noise::{BadSigma, Device, DevicePoseNoise, NoiseModel, Sigma, SigmaOverrides};

use crate::kinematics::Readings;
use crate::robot::SensorMaps;

/// `sum_k c_k x^k` (Horner); the identity for no coefficients.
pub fn poly(c: &[f64], x: f64) -> f64 {
    if c.is_empty() {
        return x;
    }
    c.iter().rev().fold(0.0, |acc, &ck| acc * x + ck)
}

fn poly_derivative(c: &[f64], x: f64) -> f64 {
    if c.is_empty() {
        return 1.0;
    }
    c.iter()
        .enumerate()
        .skip(1)
        .rev()
        .fold(0.0, |acc, (k, &ck)| acc * x + k as f64 * ck)
}

/// The raw reading `x` with `poly(c, x) = y`, by Newton's method from `y`;
/// `None` when it does not converge (a map that is not monotone there).
pub fn poly_inverse(c: &[f64], y: f64) -> Option<f64> {
    if c.is_empty() {
        return Some(y);
    }
    let mut x = y;
    for _ in 0..100 {
        let f = poly(c, x) - y;
        if f.abs() <= 1e-12 * (1.0 + y.abs()) {
            return Some(x);
        }
        let d = poly_derivative(c, x);
        if !(d.abs() > 1e-300) || !d.is_finite() {
            return None;
        }
        x -= f / d;
        if !x.is_finite() {
            return None;
        }
    }
    None
}

/// A sensor map that cannot be applied or inverted.
#[derive(Debug, thiserror::Error)]
#[error("leg {leg}: the {sensor} map cannot be inverted at {value} (not monotone there)")]
pub struct MapError {
    /// Leg 1..6.
    pub leg: usize,
    /// `leg sensor`, `encoder 1`, `encoder 2`.
    pub sensor: &'static str,
    /// The value.
    pub value: f64,
}

/// The raw readings a sensor with these maps reports for model readings `r`.
pub fn raw(maps: &[SensorMaps; 6], r: &Readings) -> Result<Readings, MapError> {
    let mut out = *r;
    for i in 0..6 {
        let m = &maps[i];
        let inv = |c: &[f64], v: f64, sensor| {
            poly_inverse(c, v).ok_or(MapError {
                leg: i + 1,
                sensor,
                value: v,
            })
        };
        out.legs[i] = inv(&m.leg, r.legs[i], "leg sensor")?;
        out.phi[i][0] = inv(&m.phi1, r.phi[i][0].to_degrees(), "encoder 1")?.to_radians();
        out.phi[i][1] = inv(&m.phi2, r.phi[i][1].to_degrees(), "encoder 2")?.to_radians();
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_and_its_inverse() {
        let c = [0.1, 1.002, -2e-5, 3e-9, 0.0, 1e-15];
        for x in [-30.0, -1.0, 0.0, 2.5, 35.0] {
            let y = poly(&c, x);
            assert!((poly_inverse(&c, y).unwrap() - x).abs() < 1e-10);
        }
        assert_eq!(poly(&[], 3.0), 3.0);
        assert!(
            poly_inverse(&[1.0, 0.0, 1.0], 0.5).is_none(),
            "x^2 + 1 = 0.5 has no solution"
        );
    }
}
