//! A calibration as a user asks for it ([`CalibrationRequest`]): the
//! choices of the command line's `calibrate` and `observe` and of Python's
//! `calibrate`, with their names as text (`FromStr`), turned into
//! [`CalibrationOptions`] in one place. Each front end parses its own
//! syntax into a request and spells the option an error names
//! ([`RequestOption`]) its own way (`--loss-scale`, `loss_scale`).

use super::options::{CalibrationOptions, OutlierPolicy, Route};
use super::robust::Loss;
use crate::io::FileError;
use crate::method::MethodSpec;
use crate::params::{ParamSet, PatternError};
use crate::robot::Robot;
use crate::sensors::{BadSigma, NoiseModel, SigmaOverrides};
use std::path::PathBuf;
use std::str::FromStr;

/// How the residuals are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Weights {
    /// By the sensors' noise model (the paper's accuracies, or the
    /// device's, with the overrides).
    Paper,
    /// Not at all: residuals in mm.
    None,
}

/// A robust loss's shape (its scale is separate).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossKind {
    /// Quadratic up to the scale, linear beyond.
    Huber,
    /// Strongly down-weights large residuals.
    Cauchy,
}

/// A name that is none of a choice's words.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("expected {expected}, found \"{found}\"")]
pub struct UnknownName {
    /// The words accepted, quoted and joined.
    pub expected: &'static str,
    /// The text given.
    pub found: String,
}

fn parse_name<T: Copy>(
    s: &str,
    words: &[(&str, T)],
    expected: &'static str,
) -> Result<T, UnknownName> {
    words
        .iter()
        .find(|(w, _)| *w == s)
        .map(|(_, v)| *v)
        .ok_or_else(|| UnknownName {
            expected,
            found: s.to_string(),
        })
}

impl FromStr for Weights {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let words = [("paper", Weights::Paper), ("none", Weights::None)];
        parse_name(s, &words, "\"paper\" or \"none\"")
    }
}

impl FromStr for LossKind {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let words = [("huber", LossKind::Huber), ("cauchy", LossKind::Cauchy)];
        parse_name(s, &words, "\"huber\" or \"cauchy\"")
    }
}

impl FromStr for Route {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, UnknownName> {
        let words = [("auto", Route::Auto), ("general", Route::General)];
        parse_name(s, &words, "\"auto\" or \"general\"")
    }
}

/// The option a [`RequestError`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RequestOption {
    /// The robust loss's scale.
    LossScale,
    /// The rejection threshold.
    Reject,
    /// The largest fraction rejected.
    MaxReject,
    /// The largest accepted `s^2`.
    MaxS2,
    /// The largest change before a note.
    MaxChange,
    /// The parameters held.
    Fix,
    /// The parameters freed.
    Free,
}

/// A request that cannot be carried out, before any work.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    /// A number that must be positive.
    #[error("expected a positive number, found {found}")]
    NotPositive {
        /// Which option.
        option: RequestOption,
        /// The value given.
        found: f64,
    },
    /// A fraction outside `[0, 1]`.
    #[error("expected a fraction in [0, 1], found {found}")]
    NotFraction {
        /// Which option.
        option: RequestOption,
        /// The value given.
        found: f64,
    },
    /// A rejection threshold and a robust loss at once.
    #[error("a rejection threshold and a robust loss exclude each other")]
    RejectAndLoss,
    /// A parameter pattern that matches nothing or cannot be read.
    #[error("{source}")]
    Pattern {
        /// Which option.
        option: RequestOption,
        /// Why.
        source: PatternError,
    },
    /// A sensor standard deviation that cannot be one.
    #[error(transparent)]
    Sigma(#[from] BadSigma),
    /// The prior file.
    #[error(transparent)]
    Prior(#[from] FileError),
}

/// One calibration as asked for: every choice of `hexcal calibrate`.
#[derive(Clone, Debug)]
pub struct CalibrationRequest {
    /// The method's table (a built-in method or a method file).
    pub method: MethodSpec,
    /// Closed forms where they apply, or the general formulation.
    pub route: Route,
    /// Parameter patterns held at their file values.
    pub fix: Vec<String>,
    /// Parameter patterns identified too.
    pub free: Vec<String>,
    /// Identify the U-joint defects where the table allows.
    pub ujoint_defects: bool,
    /// Residual weighting.
    pub weights: Weights,
    /// The noise model's overrides (with [`Weights::Paper`]).
    pub sigmas: SigmaOverrides,
    /// Reject configurations above this many robust scales.
    pub reject: Option<f64>,
    /// A robust loss instead.
    pub loss: Option<LossKind>,
    /// The loss's scale, in robust scales.
    pub loss_scale: f64,
    /// Largest fraction of the configurations rejected.
    pub max_reject: f64,
    /// A prior file added to the robot file's priors and bounds.
    pub prior: Option<PathBuf>,
    /// Largest `s^2` of a trusted result.
    pub max_s2: f64,
    /// Largest change, in design tolerances, before a note.
    pub max_change: f64,
    /// The solver's trial limit (`None`: the default).
    pub max_iterations: Option<usize>,
    /// Extra solves from perturbed starts.
    pub restarts: usize,
    /// Seed of the restarts.
    pub seed: u64,
}

impl CalibrationRequest {
    /// The defaults of `hexcal calibrate` for `method`.
    pub fn new(method: MethodSpec) -> CalibrationRequest {
        let o = CalibrationOptions::for_spec(method.clone());
        CalibrationRequest {
            method,
            route: Route::Auto,
            fix: Vec::new(),
            free: Vec::new(),
            ujoint_defects: true,
            weights: Weights::Paper,
            sigmas: SigmaOverrides::default(),
            reject: None,
            loss: None,
            loss_scale: 3.0,
            max_reject: o.max_reject,
            prior: None,
            max_s2: o.gates.max_s2,
            max_change: o.gates.max_change,
            max_iterations: None,
            restarts: 0,
            seed: o.seed,
        }
    }

    /// The options for `robot` (its priors, bounds and tolerances with the
    /// prior file's).
    pub fn options(&self, robot: &Robot) -> Result<CalibrationOptions, RequestError> {
        let mut o = CalibrationOptions::for_spec(self.method.clone());
        o.route = self.route;
        o.priors = robot.setup.priors.clone();
        o.bounds = robot.setup.bounds.clone();
        if let Some(pf) = &self.prior {
            let (p, b) = crate::io::robot_file::read_priors(pf, &robot.geometry.space())?;
            o.priors.extend(p);
            o.bounds.extend(b);
        }
        o.outliers = self.outliers()?;
        o.max_reject = fraction(RequestOption::MaxReject, self.max_reject)?;
        o.fix = patterns(RequestOption::Fix, &self.fix)?;
        o.free = patterns(RequestOption::Free, &self.free)?;
        o.ujoint_defects = self.ujoint_defects;
        o.weights = match self.weights {
            Weights::None => None,
            Weights::Paper => {
                let mut n = NoiseModel::for_device(o.method.device);
                self.sigmas.apply(&mut n, false)?;
                Some(n)
            }
        };
        o.gates.max_s2 = positive(RequestOption::MaxS2, self.max_s2)?;
        o.gates.max_change = positive(RequestOption::MaxChange, self.max_change)?;
        o.gates.tolerances = robot.setup.tolerances.clone();
        o.restarts = self.restarts;
        o.seed = self.seed;
        if let Some(n) = self.max_iterations {
            o.lm.max_iterations = n;
        }
        Ok(o)
    }

    fn outliers(&self) -> Result<OutlierPolicy, RequestError> {
        let scale = positive(RequestOption::LossScale, self.loss_scale)?;
        Ok(match (self.reject, self.loss) {
            (Some(_), Some(_)) => return Err(RequestError::RejectAndLoss),
            (Some(k), None) => OutlierPolicy::Reject(positive(RequestOption::Reject, k)?),
            (None, Some(LossKind::Huber)) => OutlierPolicy::Robust(Loss::Huber(scale)),
            (None, Some(LossKind::Cauchy)) => OutlierPolicy::Robust(Loss::Cauchy(scale)),
            (None, None) => OutlierPolicy::None,
        })
    }
}

fn positive(option: RequestOption, found: f64) -> Result<f64, RequestError> {
    if found.is_finite() && found > 0.0 {
        Ok(found)
    } else {
        Err(RequestError::NotPositive { option, found })
    }
}

fn fraction(option: RequestOption, found: f64) -> Result<f64, RequestError> {
    if found.is_finite() && (0.0..=1.0).contains(&found) {
        Ok(found)
    } else {
        Err(RequestError::NotFraction { option, found })
    }
}

fn patterns(option: RequestOption, p: &[String]) -> Result<ParamSet, RequestError> {
    ParamSet::parse(p).map_err(|source| RequestError::Pattern { option, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::Method;

    #[test]
    fn names_parse_and_unknown_ones_say_what_is_expected() {
        assert_eq!("general".parse::<Route>(), Ok(Route::General));
        assert_eq!("cauchy".parse::<LossKind>(), Ok(LossKind::Cauchy));
        assert_eq!("none".parse::<Weights>(), Ok(Weights::None));
        let e = "Paper".parse::<Weights>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "expected \"paper\" or \"none\", found \"Paper\""
        );
    }

    #[test]
    fn the_request_gives_the_options_and_refuses_bad_numbers() {
        let robot = crate::robot::example_robot();
        let mut r = CalibrationRequest::new(Method::M3.spec());
        r.loss = Some(LossKind::Huber);
        r.loss_scale = 2.5;
        r.free = vec!["gain*".into()];
        let o = r.options(&robot).unwrap();
        assert_eq!(o.outliers, OutlierPolicy::Robust(Loss::Huber(2.5)));
        assert_eq!(
            o.lm.max_iterations,
            CalibrationOptions::new(Method::M3).lm.max_iterations
        );
        r.reject = Some(3.0);
        assert!(matches!(
            r.options(&robot),
            Err(RequestError::RejectAndLoss)
        ));
        r.loss = None;
        r.max_reject = 1.5;
        assert!(matches!(
            r.options(&robot),
            Err(RequestError::NotFraction { option: RequestOption::MaxReject, found }) if found == 1.5
        ));
    }
}
