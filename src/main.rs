//! The `hexcal` command line: the only place that prints. Library errors are
//! turned into one-line messages and a non-zero exit status.

#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

mod cli;

/// Large blocks on transparent huge pages (Linux): fewer page faults on
/// large files, nothing else changes.
#[global_allocator]
static ALLOC: hexcal::huge_pages::HugePages = hexcal::huge_pages::HugePages;

fn main() {
    std::process::exit(cli::run());
}
