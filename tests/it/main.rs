//! The integration tests, in one binary: each module is one area of the
//! library or command line (one binary links once, where one per file
//! linked the library twenty times).

mod calibration;
mod cli;
mod common;
mod conventions;
mod design;
mod export;
mod fk_all_cli;
mod fk_cli;
mod formats;
mod gates;
mod general;
mod hostile;
mod jacobians;
mod jugglebot;
mod kinematics;
mod large_input;
mod layers;
mod methods;
mod new_robot;
mod outputs;
mod predict;
mod real_data;
mod residual_records;
mod tracker;
mod trust;
mod uncertainty;
mod validate_cli;
mod validation;
mod workspace;
