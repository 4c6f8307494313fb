//! `hexcal method show NAME|FILE`: a built-in method, or a method file
//! read and written back normalised.

use super::{emit, CliError};
use clap::{Args, Subcommand};
use hexcal::io::method_file::method_to_toml;
use hexcal::method::Method;
use std::path::Path;
use std::path::PathBuf;

/// `hexcal method`
#[derive(Args)]
pub struct MethodArgs {
    #[command(subcommand)]
    action: MethodAction,
}

#[derive(Subcommand)]
enum MethodAction {
    /// Print a built-in method, or a method file normalised (every joint
    /// entry, legs that differ, comments dropped), as a method file
    /// (hexcal-method/1).
    Show {
        /// m1, m2, m2-distance or m3, or a method file's path.
        #[arg(value_name = "NAME|FILE")]
        name: String,
        /// Write to this file instead of stdout.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

pub fn method_cmd(a: MethodArgs) -> Result<(), CliError> {
    match a.action {
        MethodAction::Show { name, out } => {
            let spec = hexcal::io::method_file::method_by_name_or_file(&name)?;
            let note = if name.parse::<Method>() == Ok(Method::M2Distance) {
                "# The table of M-II; m2-distance is M-II's pairwise-distance form of it.\n"
            } else {
                ""
            };
            let inputs: Vec<(&str, &Path)> = if Path::new(&name).exists() {
                vec![("the method file", Path::new(&name))]
            } else {
                vec![]
            };
            emit(&out, &inputs, &format!("{note}{}", method_to_toml(&spec)))
        }
    }
}
