//! Progress on stderr: a spinner with the current step and the elapsed
//! time when stderr is a terminal, timestamped lines otherwise; nothing
//! with `--quiet` (warnings and errors are still printed).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

static QUIET: AtomicBool = AtomicBool::new(false);

/// Silence progress and informational lines for the whole process.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

/// Whether `--quiet` was given.
pub fn quiet() -> bool {
    QUIET.load(Ordering::Relaxed)
}

/// An informational line on stderr (not with `--quiet`).
pub fn info(msg: &str) {
    if !quiet() {
        eprintln!("hexcal: {msg}");
    }
}

/// The progress of one long command.
pub struct Progress {
    bar: Option<ProgressBar>,
    t0: Instant,
    steps: u64,
}

impl Progress {
    /// Progress of a task named `task`: a spinner on a terminal.
    pub fn new(task: &str) -> Progress {
        let bar = (!quiet() && std::io::stderr().is_terminal()).then(|| {
            let b = ProgressBar::new_spinner();
            b.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {prefix}: step {pos}: {wide_msg}",
                )
                .expect("a valid template"),
            );
            b.set_prefix(task.to_string());
            b.enable_steady_tick(Duration::from_millis(120));
            b
        });
        Progress {
            bar,
            t0: Instant::now(),
            steps: 0,
        }
    }

    /// A step done: the spinner's message, or a timestamped line.
    pub fn step(&mut self, msg: &str) {
        self.steps += 1;
        match &self.bar {
            Some(b) => {
                b.set_position(self.steps);
                b.set_message(msg.to_string());
            }
            None if !quiet() => {
                eprintln!("[{:6.2} s] {msg}", self.t0.elapsed().as_secs_f64());
            }
            None => {}
        }
    }

    /// A running figure (no new step): only shown on a terminal.
    pub fn status(&self, msg: &str) {
        if let Some(b) = &self.bar {
            b.set_message(msg.to_string());
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// A solver observer that shows the iteration and the cost.
pub struct LmProgress<'a>(pub &'a Progress);

impl hexcal::calib::lm::Observer for LmProgress<'_> {
    fn observe(&mut self, r: &hexcal::calib::lm::IterationRecord) {
        self.0.status(&format!(
            "iteration {} (trial {}), cost {:.6e}",
            r.iterations, r.tries, r.cost
        ));
    }
}
