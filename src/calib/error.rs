//! Why a calibration could not start ([`CalibError`]), and the priors or
//! bounds that cannot be used ([`BoundError`]).

use super::forms::EvalError;
use super::lm::Termination;
use crate::io::table::MissingColumns;
use crate::params::{GeometryError, PatternError};

/// Why a calibration could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibError {
    /// Fewer poses than the method needs.
    #[error("{path}: method {method} needs at least {need} poses, the file has {have}")]
    TooFewPoses {
        /// Data file.
        path: String,
        /// Method name.
        method: String,
        /// Poses in the file.
        have: usize,
        /// Minimum.
        need: usize,
    },
    /// As many unknowns as residuals: no degree of freedom is left.
    #[error("{path}: {residuals} residuals for {unknowns} unknowns leave no degree of freedom to estimate the noise; add at least {more} more pose{}", if *more == 1 { "" } else { "s" })]
    NoDegreesOfFreedom {
        /// Data file.
        path: String,
        /// Residual count.
        residuals: usize,
        /// Unknowns (parameters and eliminated ones).
        unknowns: usize,
        /// Configurations to add.
        more: usize,
    },
    /// Missing measurement columns.
    #[error(transparent)]
    Columns(#[from] MissingColumns),
    /// Target-point columns the robot file does not define.
    #[error("{path}:{line}:{column}: the file has target-point columns for {found} points, but the robot file defines {defined} ([target] points)")]
    TooManyPoints {
        /// Data file.
        path: String,
        /// Header line.
        line: usize,
        /// Field of the first extra column.
        column: usize,
        /// Points in the data.
        found: usize,
        /// Points in the robot file.
        defined: usize,
    },
    /// A `--fix` / `--free` pattern names nothing.
    #[error("{option}: {source}")]
    Pattern {
        /// Which option.
        option: &'static str,
        /// The error.
        #[source]
        source: PatternError,
    },
    /// The robot's geometry cannot be calibrated.
    #[error("the robot geometry is degenerate: {0}")]
    Degenerate(#[from] GeometryError),
    /// A prior or bound is not usable.
    #[error(transparent)]
    Bound(#[from] BoundError),
    /// The data or the robot do not fit the method (experiments, points),
    /// or the method identifies nothing.
    #[error(transparent)]
    Data(#[from] super::forms::general::DataError),
    /// No parameter is left to identify.
    #[error("no parameter is left to identify (check --fix)")]
    NothingToIdentify,
    /// The equations cannot be evaluated at the start parameters.
    #[error("the model cannot be evaluated at the robot file's parameters: {0}")]
    StartNotComputable(#[source] EvalError),
    /// The solver never started.
    #[error("the solver could not start: {0:?}")]
    SolveNotStarted(Termination),
}

/// A prior or bound that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BoundError {
    /// The robot file's value lies outside its bounds.
    #[error("{name} = {value} in the robot file lies outside its bounds [{}, {}]", bounds[0], bounds[1])]
    OutsideAtStart {
        /// Parameter.
        name: String,
        /// Its file value.
        value: f64,
        /// The bounds.
        bounds: [f64; 2],
    },
    /// A bound on a coordinate that moves along a gauge line or plane.
    #[error("bounds on {name} are not supported: it moves along a gauge line or plane ({direction}); use a prior")]
    OnGaugeDirection {
        /// Parameter.
        name: String,
        /// The gauge direction.
        direction: String,
    },
    /// A prior whose standard deviation is not positive.
    #[error("'{pattern}' gives {name} a tolerance of {value}; a prior needs a positive standard deviation (a relative tolerance on a zero value is zero)")]
    NonPositivePrior {
        /// The pattern.
        pattern: String,
        /// Parameter.
        name: String,
        /// The tolerance in file units.
        value: f64,
    },
}
