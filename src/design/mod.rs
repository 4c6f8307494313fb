//! Choosing the measurement poses (docs/model.md section 9): candidate poses in
//! the joint workspace, their per-pose identification-Jacobian blocks, and
//! an exchange algorithm ([`detmax`]) maximising `det(J^T J)`.

pub mod accuracy;
pub mod candidates;
pub mod criteria;
pub mod detmax;
mod gains;
pub mod observe;
pub mod plan;
pub mod predict;

pub use plan::{plan, Plan, PlanError, PlanOptions};
