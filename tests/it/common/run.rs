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

/// A fresh, empty folder for one test, named after the test (the test
/// harness names each test's thread by its path) and `name`.
pub fn tmpdir(name: &str) -> PathBuf {
    let test = std::thread::current()
        .name()
        .unwrap_or("main")
        .replace("::", "-");
    let d = std::env::temp_dir().join(format!("hexcal-it-{}-{test}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A command's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Run `hexcal args` in `dir`, require exit status 0, and return stdout.
pub fn ok(args: &[&str], dir: &Path) -> String {
    let o = hexcal(args, dir);
    assert_eq!(o.status.code(), Some(0), "hexcal {args:?}: {}", stderr(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}
