//! Calibration, from a method's table to a summary:
//!
//! * [`crate::method`]: measured / constrained / free tables (the paper's
//!   Table I and any other) and their default unknowns;
//! * [`model`]: a parameter vector prepared for the residuals;
//! * [`blocks`]: residual blocks over parameter blocks;
//! * [`forms`]: the formulations that write them (the paper's closed forms,
//!   and the general formulation for any table);
//! * [`gauge`]: the frame convention and the unknowns;
//! * [`normal`]: the normal equations with the per-configuration unknowns
//!   eliminated (Schur complement);
//! * [`lm`]: the Levenberg-Marquardt solver;
//! * [`analysis`]: rank, dependent groups, observability, covariance, with
//!   the dense symmetric algebra in [`dense`];
//! * the request [`options`], the errors [`error`], the result [`result`]
//!   and the vocabulary of trust [`verdict`], below every stage;
//! * the pipeline [`calibrate`] of stages [`setup`], [`identifiability`],
//!   [`registration`], [`structural`], [`solve`], [`uncertainty`], [`restarts`], [`assemble`],
//!   [`gates`] and [`signatures`], rendered by [`summary`].

pub mod analysis;
pub mod assemble;
pub mod blocks;
pub mod calibrate;
pub mod chol6;
pub mod dense;
pub mod diagnose;
pub mod error;
pub mod forms;
pub mod gates;
pub mod gauge;
pub mod identifiability;
pub mod lm;
pub mod model;
pub mod normal;
pub mod options;
pub mod regauge;
pub mod registration;
pub mod request;
pub mod restarts;
pub mod result;
pub mod robust;
pub mod setup;
pub mod signatures;
pub mod solve;
pub mod structural;
pub mod summary;
pub mod uncertainty;
pub mod verdict;

pub use crate::method::{DeviceKind, JointStatus, Method, MethodSpec};
pub use calibrate::{calibrate, calibrate_observed, observe};
pub use error::CalibError;
pub use normal::PoseStatus;
pub use options::{CalibrationOptions, OutlierPolicy, Route};
pub use request::{CalibrationRequest, RequestError, RequestOption};
pub use result::{Calibration, ParamFlag, ParamStatus};
pub use verdict::{Note, NoteKind, Verdict};
