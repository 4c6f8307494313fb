//! Every configuration's residuals as a pass of the normal equations
//! computed them ([`super::Problem::with_residual_records`]): the solve
//! stage reads its normalised residuals from the last accepted pass
//! instead of evaluating every configuration once more (a fifth pass
//! over the data, 6 % of M-III's time at 100,000 poses).

use super::ConfigResiduals;
use crate::calib::forms::EvalError;

/// The residuals of some configurations: per chunk of the pass, flat
/// stores (no allocation per configuration, and no copy when the chunks
/// are gathered).
#[derive(Clone, Default)]
pub struct ResidualRecords {
    parts: Vec<Part>,
}

/// One chunk's records, configuration by configuration: its index, its
/// whitened sum of squares (latent eliminated) and the end of its
/// residuals in `raw`; a configuration that could not be evaluated has
/// no residuals, a NaN sum and its failure in `failed`.
#[derive(Clone, Default)]
struct Part {
    config: Vec<usize>,
    sum: Vec<f64>,
    end: Vec<usize>,
    raw: Vec<f64>,
    failed: Vec<(usize, EvalError)>,
}

impl std::fmt::Debug for ResidualRecords {
    /// The counts only: a record holds every configuration's residuals.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let count = |f: fn(&Part) -> usize| self.parts.iter().map(f).sum::<usize>();
        f.debug_struct("ResidualRecords")
            .field("configurations", &count(|p| p.config.len()))
            .field("residuals", &count(|p| p.raw.len()))
            .finish()
    }
}

impl ResidualRecords {
    /// Room for `configs` configurations of `rows` residuals each.
    pub(super) fn with_capacity(configs: usize, rows: usize) -> ResidualRecords {
        ResidualRecords {
            parts: vec![Part {
                config: Vec::with_capacity(configs),
                sum: Vec::with_capacity(configs),
                end: Vec::with_capacity(configs),
                raw: Vec::with_capacity(configs * rows),
                failed: Vec::new(),
            }],
        }
    }

    /// Record configuration `config`: its sum of squares and unweighted
    /// residuals, or its failure.
    pub(super) fn push(&mut self, config: usize, value: Result<(f64, &[f64]), EvalError>) {
        if self.parts.is_empty() {
            self.parts.push(Part::default());
        }
        let part = self.parts.last_mut().expect("a part to write to");
        let index = part.config.len();
        let sum = match value {
            Ok((sum, raw)) => {
                part.raw.extend_from_slice(raw);
                sum
            }
            Err(e) => {
                part.failed.push((index, e));
                f64::NAN
            }
        };
        part.config.push(config);
        part.sum.push(sum);
        part.end.push(part.raw.len());
    }

    /// Append the records of `other` (the next chunk), without copying.
    pub(super) fn append(&mut self, other: ResidualRecords) {
        self.parts.extend(other.parts);
    }

    /// Each of the `configs` configurations' residuals, as
    /// [`super::Problem::config_residuals`] gives them; `None` unless every
    /// configuration was recorded exactly once.
    pub fn config_residuals(
        &self,
        configs: usize,
    ) -> Option<Vec<Result<ConfigResiduals, EvalError>>> {
        let mut slot: Vec<Option<Result<ConfigResiduals, EvalError>>> = vec![None; configs];
        for part in &self.parts {
            let mut failed = part.failed.iter().peekable();
            let mut start = 0;
            for (i, (&k, &sum)) in part.config.iter().zip(&part.sum).enumerate() {
                let end = part.end[i];
                let value = match failed.next_if(|(f, _)| *f == i) {
                    Some((_, e)) => Err(e.clone()),
                    None => Ok(ConfigResiduals {
                        sum_squares: sum,
                        raw: part.raw[start..end].to_vec(),
                    }),
                };
                start = end;
                if slot.get_mut(k)?.replace(value).is_some() {
                    return None;
                }
            }
        }
        slot.into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::forms::EvalFailure;

    /// Chunks appended out of order come back by configuration, with
    /// their residuals and failures; a missing or doubled configuration
    /// gives none.
    #[test]
    fn records_come_back_by_configuration() {
        let mut a = ResidualRecords::default();
        a.push(2, Ok((4.0, &[1.0, 2.0])));
        a.push(0, Err(EvalFailure::NonFinite.at(0)));
        let mut b = ResidualRecords::default();
        b.push(1, Ok((9.0, &[3.0])));
        a.append(b);
        let got = a.config_residuals(3).expect("all three recorded");
        assert!(matches!(&got[0], Err(e) if e.config == 0));
        let one = got[1].as_ref().unwrap();
        assert_eq!((one.sum_squares, one.raw.as_slice()), (9.0, &[3.0][..]));
        let two = got[2].as_ref().unwrap();
        assert_eq!(
            (two.sum_squares, two.raw.as_slice()),
            (4.0, &[1.0, 2.0][..])
        );
        assert!(a.config_residuals(4).is_none(), "configuration 3 missing");
        assert!(
            a.config_residuals(2).is_none(),
            "configuration 2 out of range"
        );
        let mut c = a.clone();
        c.push(1, Ok((1.0, &[])));
        assert!(c.config_residuals(3).is_none(), "configuration 1 twice");
    }
}
