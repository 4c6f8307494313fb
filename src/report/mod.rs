//! Reports: machine-readable JSON (`format = "hexcal-report/1"`, this
//! module) and a self-contained HTML page with SVG plots ([`html`], [`plots`]).

pub mod html;
pub mod plots;

use crate::calib::analysis::Observability;
use crate::calib::Calibration;
use serde_json::{json, Value};

/// Singular values shown on each side of the rank cut.
const AROUND_CUT: usize = 3;

/// The observability part of a report.
pub fn observability_json(obs: &Observability, labels: &[String]) -> Value {
    let lo = obs.rank.saturating_sub(AROUND_CUT);
    let hi = (obs.rank + AROUND_CUT).min(obs.singular_values.len());
    json!({
        "parameters": obs.parameters,
        "rank": obs.rank,
        "residuals": obs.residuals,
        "singular_values_around_cut": (lo..hi).map(|k| json!({"index": k + 1, "value": obs.singular_values[k], "kept": k < obs.rank})).collect::<Vec<_>>(),
        "singular_values": obs.singular_values,
        "condition_number": finite_or_null(obs.condition_number),
        "borm_menq_o1": obs.borm_menq_o1,
        "noise_amplification_o4": obs.noise_amplification_o4,
        "not_identifiable": obs.dependent.iter().map(|d| json!({
            "parameter": labels[d.coordinate],
            "tied_to": d.tied_to.iter().map(|(c, w)| json!({"parameter": labels[*c], "coefficient": w})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

fn finite_or_null(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// The report of `hexcal calibrate`.
pub fn calibration_json(cal: &Calibration, seed: u64, robot_path: &str, data_path: &str) -> Value {
    json!({
        "format": "hexcal-report/1",
        "command": "calibrate",
        "method": cal.method.name(),
        "method_paper": cal.method.paper_name(),
        "specification": {
            "joints": cal.method.specification().joints,
            "legs": "0 (measurement chain) to 6; joints q1..q6 each measured, constrained or free",
            "free_per_pose": cal.method.specification().free_per_pose(),
        },
        "seed": seed,
        "robot": robot_path,
        "data": data_path,
        "poses": cal.residuals.len(),
        "residual_count": cal.residual_count,
        "weights": cal.weights.map_or(json!("none (residuals in mm)"), |n| json!({
            "leg_mm": n.leg, "encoder_deg": n.encoder.to_degrees(), "device_point_mm": n.device_point, "device_radius_mm": n.device_radius,
        })),
        "termination": cal.lm.termination,
        "converged": cal.lm.termination.converged(),
        "iterations": cal.lm.iterations,
        "cost": cal.lm.cost,
        "cost_history": cal.lm.cost_history,
        "rms_residual_mm": cal.rms_mm,
        "s2": finite_or_null(cal.s2),
        "rank": cal.observability.rank,
        "identified": cal.identified,
        "unknowns": cal.coordinates.len(),
        "observability": observability_json(&cal.observability, &cal.coordinates),
        "rank_at_start": cal.start_rank,
        "held_at_start": cal.start_dependent.iter().map(|d| cal.coordinates[d.coordinate].clone()).collect::<Vec<_>>(),
        "parameters": cal.parameters.iter().map(|p| json!({
            "name": p.name,
            "unit": p.unit,
            "nominal": p.nominal,
            "value": p.value,
            "std": finite_or_null(p.std),
            "std_model": p.std_model.map(finite_or_null),
            "status": if p.dependent { "dependent" } else if p.identified() { "identified" } else { "fixed" },
            "role": p.role,
            "flag": p.flagged.then_some("standard deviation exceeds the deviation from nominal: not identifiable from this data"),
        })).collect::<Vec<_>>(),
        "correlations": cal.correlations.iter().map(|(a, b, r)| json!({"a": a, "b": b, "r": r})).collect::<Vec<_>>(),
        "residuals_mm": cal.residuals,
        "restarts": cal.restarts,
        "configurations": cal.poses.iter().zip(&cal.residuals).map(|(p, r)| json!({
            "index": p.index,
            "line": p.line,
            "status": p.status,
            "weight": p.weight,
            "normalised_residual": finite_or_null(p.normalised_residual),
            "residuals_mm": r,
        })).collect::<Vec<_>>(),
        "priors": cal.priors,
    })
}
