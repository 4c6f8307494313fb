//! The terminal tables of `calibrate` and `observe`, rendered from the
//! summary (nothing is recomputed here).

use crate::calib::analysis::Why;
use crate::calib::summary::{CalibrationSummary, ObservabilityReport};
use crate::calib::ParamFlag;
use std::fmt::Write as _;

/// The rank, the singular values around the cut, and what is not
/// identifiable.
pub fn observability(obs: &ObservabilityReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "rank: {} of {} unknowns ({} residuals); condition number {:.3e}, Borm-Menq O1 {:.3e}, noise amplification O4 {:.3e}",
        obs.rank, obs.parameters, obs.residuals, obs.condition_number, obs.borm_menq_o1, obs.noise_amplification_o4
    );
    let around = &obs.singular_values_around_cut;
    let sv: Vec<String> = around
        .iter()
        .map(|v| {
            format!(
                "{}{:.2e}",
                if v.index == obs.rank + 1 { "| " } else { "" },
                v.value
            )
        })
        .collect();
    let (lo, hi) = (
        around.first().map_or(0, |v| v.index),
        around.last().map_or(0, |v| v.index),
    );
    let _ = writeln!(
        s,
        "scaled singular values {lo}..{hi} (relative, cut at |): {}",
        sv.join(" ")
    );
    if !obs.not_identifiable.is_empty() {
        let _ = writeln!(
            s,
            "not identifiable from this data (held at their file values):"
        );
        for d in &obs.not_identifiable {
            let tied: Vec<String> = d
                .tied_to
                .iter()
                .map(|t| format!("{} ({:+.3})", t.parameter, t.coefficient))
                .collect();
            let _ = match d.why {
                Why::Tied => writeln!(s, "  {:<12} tied to {}", d.parameter, tied.join(", ")),
                other => writeln!(s, "  {:<12} {}", d.parameter, other.text()),
            };
        }
    }
    s
}

/// The header lines: method, data, weights, solver.
fn header(c: &CalibrationSummary, s: &mut String) {
    let _ = writeln!(
        s,
        "hexcal calibrate: {} ({}) on {}: {} poses, {} residuals",
        c.method_paper, c.method, c.data, c.poses, c.residual_count
    );
    let _ = writeln!(s, "weights: {}", c.weights.describe());
    let _ = writeln!(
        s,
        "solver: {:?} after {} iterations; cost {:.6e} -> {:.6e}; RMS residual {:.6} mm; s^2 = {:.4}",
        c.termination,
        c.iterations,
        c.cost_history.first().copied().unwrap_or(f64::NAN),
        c.cost,
        c.rms_residual_mm,
        c.s2
    );
}

/// The table of identified parameters and the flagged ones.
fn parameters(c: &CalibrationSummary, s: &mut String) {
    let _ = writeln!(
        s,
        "{:<10} {:>14} {:>14} {:>12} {:>11}  flag",
        "parameter", "nominal", "calibrated", "change", "std"
    );
    for p in c.identified_parameters() {
        let _ = writeln!(
            s,
            "{:<10} {:>14.6} {:>14.6} {:>12.6} {:>11.3e}  {}",
            p.name,
            p.nominal,
            p.value,
            p.value - p.nominal,
            p.std,
            p.flag_kind.map_or("", ParamFlag::short)
        );
    }
    let flagged: Vec<&str> = c
        .parameters
        .iter()
        .filter(|p| p.flag_kind == Some(ParamFlag::StdExceedsChange))
        .map(|p| p.name.as_str())
        .collect();
    if !flagged.is_empty() {
        let _ = writeln!(
            s,
            "{} parameters have a standard deviation larger than their change from nominal (the data do not resolve their change): {}",
            flagged.len(),
            flagged.join(" ")
        );
    }
    if let Some(r) = c.correlations.first() {
        let _ = writeln!(
            s,
            "most correlated pair: {} / {}: r = {:+.4}",
            r.a, r.b, r.r
        );
    }
}

/// Rejected and down-weighted configurations, the worst one in use.
fn configurations(c: &CalibrationSummary, s: &mut String) {
    let rejected: Vec<String> = c
        .configurations
        .iter()
        .filter(|p| p.status == "rejected")
        .map(|p| {
            format!(
                "{} (line {}, {:.1})",
                p.index, p.line, p.normalised_residual
            )
        })
        .collect();
    let down: Vec<String> = c
        .configurations
        .iter()
        .filter(|p| p.status == "downweighted")
        .map(|p| format!("{} (weight {:.3})", p.index, p.weight))
        .collect();
    if !rejected.is_empty() {
        let _ = writeln!(
            s,
            "rejected configurations (normalised residual): {}",
            rejected.join(", ")
        );
    }
    if !down.is_empty() {
        let _ = writeln!(s, "down-weighted configurations: {}", down.join(", "));
    }
    if let Some(worst) = c
        .configurations
        .iter()
        .filter(|p| p.status != "rejected")
        .max_by(|a, b| a.normalised_residual.total_cmp(&b.normalised_residual))
    {
        let _ = writeln!(
            s,
            "largest normalised residual in use: configuration {} (line {}): {:.2}",
            worst.index, worst.line, worst.normalised_residual
        );
    }
}

/// Priors and restarts.
fn priors_and_restarts(c: &CalibrationSummary, s: &mut String) {
    if let Some(pulled) = c
        .priors
        .iter()
        .max_by(|a, b| a.pull_sigmas.abs().total_cmp(&b.pull_sigmas.abs()))
    {
        let decided: Vec<&str> = c
            .priors
            .iter()
            .filter(|p| p.decided_by_prior)
            .map(|p| p.name.as_str())
            .collect();
        let _ = writeln!(
            s,
            "priors on {} parameters; largest pull {} = {:+.2} prior sigma; decided by the prior (data do not identify them): {}",
            c.priors.len(),
            pulled.name,
            pulled.pull_sigmas,
            if decided.is_empty() { "none".to_string() } else { decided.join(" ") }
        );
    }
    if !c.restarts.is_empty() {
        let agree = c.restarts.iter().filter(|r| r.agrees).count();
        let _ = writeln!(
            s,
            "restarts: {agree} of {} reach the same minimum",
            c.restarts.len()
        );
    }
}

/// The whole calibration table.
pub fn calibration(c: &CalibrationSummary) -> String {
    let mut s = String::new();
    header(c, &mut s);
    s.push_str(&observability(&c.observability));
    s.push('\n');
    parameters(c, &mut s);
    configurations(c, &mut s);
    priors_and_restarts(c, &mut s);
    verdict(c, &mut s);
    s
}

/// The notes, then the verdict with its exit status and run id.
fn verdict(c: &CalibrationSummary, s: &mut String) {
    if !c.notes.is_empty() {
        s.push_str("notes (no reason for distrust):\n");
        for n in c.notes {
            let _ = writeln!(s, "  {}", n.message);
        }
    }
    let gates: Vec<&str> = c.warnings.iter().map(|w| w.gate.name()).collect();
    let _ = writeln!(
        s,
        "verdict: {} (exit {}{}); run id {}",
        c.verdict.word(),
        c.exit_status,
        if gates.is_empty() {
            String::new()
        } else {
            format!("; failed gates: {}", gates.join(", "))
        },
        c.run_id
    );
}

/// The predicted accuracy of a calibration, in millimetres and degrees:
/// over the workspace grid per frame, and at home.
pub fn accuracy(a: &crate::design::accuracy::CalibrationAccuracy) -> String {
    let mut s = String::new();
    if a.frames.is_empty() {
        let _ = writeln!(
            s,
            "predicted accuracy: not available (the covariance is singular)"
        );
    } else {
        let _ = writeln!(
            s,
            "predicted accuracy (covariance s^2 (J^T J)^-1, workspace grid of {} per axis, {} poses):",
            a.grid, a.evaluation_poses
        );
    }
    for f in &a.frames {
        let _ = writeln!(
            s,
            "  {:<6} frame: position mean {:.4} mm, p95 {:.4}, max {:.4}; orientation mean {:.5} deg, max {:.5}",
            format!("{:?}", f.frame).to_lowercase(),
            f.position_mm.mean,
            f.position_mm.p95,
            f.position_mm.max,
            f.orientation_deg.mean,
            f.orientation_deg.max
        );
    }
    if let Some(h) = &a.home {
        let predicted = h.predicted.as_ref().map_or(String::new(), |p| {
            format!(
                " (predicted error {:.4} mm, {:.5} deg)",
                p.position_mm, p.orientation_deg
            )
        });
        let _ = writeln!(
            s,
            "home: from the start file's home leg readings the calibrated robot reaches {:.4} mm (dx {:+.4}, dy {:+.4}, dz {:+.4}) and {:.5} deg from the file's home{predicted}",
            h.distance_mm, h.offset_mm[0], h.offset_mm[1], h.offset_mm[2], h.rotation_deg
        );
    }
    s
}
