//! The `hexcal` command line: the only place that prints. Library errors are
//! turned into one-line messages and a non-zero exit status.

mod cli;

fn main() {
    std::process::exit(cli::run());
}
