//! Calibration: the methods of Table I ([`spec`]), their constraint
//! equations ([`equations`]), the gauge and unknowns ([`gauge`]), the
//! identification problem ([`problem`]), the solver ([`lm`]), rank and
//! uncertainty ([`analysis`]), and the whole run ([`calibrate`]).

pub mod analysis;
pub mod calibrate;
pub mod equations;
pub mod gauge;
pub mod lm;
pub mod model;
pub mod problem;
pub mod robust;
pub mod spec;

pub use calibrate::{calibrate, observe, CalibError, Calibration, CalibrationOptions};
pub use spec::Method;
