//! Outliers: robust losses applied per configuration by iteratively
//! reweighted least squares (the normalised residual itself, RMS of a
//! configuration's whitened residuals over its degrees of freedom, is
//! computed in [`super::solve`]).

/// A robust loss on each configuration's normalised residual.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// Ordinary least squares.
    None,
    /// Huber: quadratic up to the scale, linear beyond.
    Huber(f64),
    /// Cauchy (Lorentzian): strongly down-weights large residuals.
    Cauchy(f64),
}

impl Loss {
    /// IRLS weight of a configuration with normalised residual `z`.
    pub fn weight(self, z: f64) -> f64 {
        match self {
            Loss::None => 1.0,
            Loss::Huber(c) => {
                if z <= c {
                    1.0
                } else {
                    c / z
                }
            }
            Loss::Cauchy(c) => 1.0 / (1.0 + (z / c).powi(2)),
        }
    }
}

/// Median of a non-empty list (robust scale of unweighted residuals).
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_follow_the_losses() {
        assert_eq!(Loss::Huber(3.0).weight(2.0), 1.0);
        assert!((Loss::Huber(3.0).weight(6.0) - 0.5).abs() < 1e-15);
        assert!((Loss::Cauchy(2.0).weight(2.0) - 0.5).abs() < 1e-15);
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
    }
}
