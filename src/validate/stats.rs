//! Summary statistics of validation errors: per axis and for the norm,
//! mean, RMS, maximum and 95th percentile.

use serde::Serialize;

/// Statistics of a sample of errors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Mean of the values (signed for an axis, the norm's mean otherwise).
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
    /// Largest absolute value.
    pub max: f64,
    /// 95th percentile of the absolute values (nearest rank: the value at
    /// rank `ceil(0.95 n)` in increasing order).
    pub p95: f64,
}

impl Stats {
    /// The statistics of `values` (NaN for an empty sample).
    pub fn of(values: &[f64]) -> Stats {
        let n = values.len();
        if n == 0 {
            return Stats {
                mean: f64::NAN,
                rms: f64::NAN,
                max: f64::NAN,
                p95: f64::NAN,
            };
        }
        let nf = n as f64;
        let mut abs: Vec<f64> = values.iter().map(|v| v.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let rank = ((0.95 * nf).ceil() as usize).clamp(1, n);
        Stats {
            mean: values.iter().sum::<f64>() / nf,
            rms: (values.iter().map(|v| v * v).sum::<f64>() / nf).sqrt(),
            max: abs[n - 1],
            p95: abs[rank - 1],
        }
    }

    /// The same statistics scaled (unit conversion).
    pub fn scaled(self, k: f64) -> Stats {
        Stats {
            mean: self.mean * k,
            rms: self.rms * k,
            max: self.max * k,
            p95: self.p95 * k,
        }
    }
}

/// Statistics of a vector error: each axis of the base frame and the norm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AxisStats {
    /// Along (or about) x.
    pub x: Stats,
    /// Along (or about) y.
    pub y: Stats,
    /// Along (or about) z.
    pub z: Stats,
    /// Of the norm.
    pub norm: Stats,
}

impl AxisStats {
    /// The statistics of a list of vectors.
    pub fn of(v: &[nalgebra::Vector3<f64>]) -> AxisStats {
        let axis = |k: usize| Stats::of(&v.iter().map(|e| e[k]).collect::<Vec<_>>());
        AxisStats {
            x: axis(0),
            y: axis(1),
            z: axis(2),
            norm: Stats::of(&v.iter().map(|e| e.norm()).collect::<Vec<_>>()),
        }
    }

    /// Scaled (unit conversion).
    pub fn scaled(self, k: f64) -> AxisStats {
        AxisStats {
            x: self.x.scaled(k),
            y: self.y.scaled(k),
            z: self.z.scaled(k),
            norm: self.norm.scaled(k),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_a_known_sample() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        let s = Stats::of(&v);
        assert_eq!(s.mean, 10.5);
        assert_eq!(s.max, 20.0);
        assert_eq!(s.p95, 19.0); // rank ceil(19) = 19
        assert!((s.rms - (2870.0f64 / 20.0).sqrt()).abs() < 1e-12);
        let signed = Stats::of(&[-3.0, 1.0]);
        assert_eq!((signed.mean, signed.max), (-1.0, 3.0));
    }
}
