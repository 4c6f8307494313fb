//! Running the `hexcal` binary from the integration tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Run `hexcal args` in `dir`.
pub fn hexcal(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hexcal"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run hexcal")
}

/// A fresh, empty folder for one test, named after the test crate.
pub fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "hexcal-{}-{}-{name}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A command's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
