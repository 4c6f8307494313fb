//! `hexcal method show NAME`: the built-in methods as method files.

use super::{emit, CliError};
use clap::{Args, Subcommand};
use hexcal::io::method_file::method_to_toml;
use hexcal::method::Method;
use std::path::PathBuf;

/// `hexcal method`
#[derive(Args)]
pub struct MethodArgs {
    #[command(subcommand)]
    action: MethodAction,
}

#[derive(Subcommand)]
enum MethodAction {
    /// Print a built-in method as a method file (hexcal-method/1).
    Show {
        /// m1, m2, m2-distance or m3.
        #[arg(value_enum)]
        name: Method,
        /// Write to this file instead of stdout.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

pub fn method_cmd(a: MethodArgs) -> Result<(), CliError> {
    match a.action {
        MethodAction::Show { name, out } => {
            let note = if name == Method::M2Distance {
                "# The table of M-II; m2-distance is M-II's pairwise-distance form of it.\n"
            } else {
                ""
            };
            emit(
                &out,
                &[],
                &format!("{note}{}", method_to_toml(&name.spec())),
            )
        }
    }
}
