//! The validation report: per-pose errors, per-axis statistics before and
//! after calibration, ISO 9283 accuracy and repeatability, as terminal
//! text and as the JSON of `hexcal validate --report`.

use crate::validate::iso9283::PoseAccuracy;
use crate::validate::points::{PointComparison, PointStats};
use crate::validate::stats::{AxisStats, Stats};
use crate::validate::{improvement, Comparison, ModelErrors, ModelStats};
use serde::Serialize;
use std::fmt::Write as _;

/// One pose's row in the JSON report.
#[derive(Serialize)]
struct PoseRow {
    before: ModelRow,
    after: ModelRow,
    improvement_position_pct: f64,
    improvement_orientation_pct: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pose_id: Option<i64>,
}

#[derive(Serialize)]
struct ModelRow {
    position_mm: f64,
    orientation_deg: f64,
    position_error_mm: [f64; 3],
    orientation_error_deg: [f64; 3],
    leg_residuals_mm: [f64; 6],
}

impl From<&ModelErrors> for ModelRow {
    fn from(m: &ModelErrors) -> Self {
        ModelRow {
            position_mm: m.pose.position,
            orientation_deg: m.pose.orientation.to_degrees(),
            position_error_mm: [m.position[0], m.position[1], m.position[2]],
            orientation_error_deg: std::array::from_fn(|k| m.rotation[k].to_degrees()),
            leg_residuals_mm: m.leg_residuals,
        }
    }
}

/// The mean of a pose error (position mm, orientation deg).
#[derive(Serialize)]
struct Mean {
    position_mm: f64,
    orientation_deg: f64,
}

/// One comparison in the JSON report.
#[derive(Serialize)]
pub struct ComparisonReport {
    /// How the target frames were obtained.
    targets: &'static str,
    poses: Vec<PoseRow>,
    mean_before: Mean,
    mean_after: Mean,
    leg_rms_before_mm: f64,
    leg_rms_after_mm: f64,
    stats_before: ModelStats,
    stats_after: ModelStats,
}

/// The JSON of one comparison; `targets` says how the target frames were
/// obtained (`carried over` or `re-identified`).
pub fn comparison_report(c: &Comparison, targets: &'static str) -> ComparisonReport {
    let (mb, ma) = c.means();
    let (lb, la) = c.leg_rms();
    ComparisonReport {
        targets,
        poses: c
            .poses
            .iter()
            .zip(c.improvements())
            .enumerate()
            .map(|(k, ((b, a), (ip, io)))| PoseRow {
                before: b.into(),
                after: a.into(),
                improvement_position_pct: ip,
                improvement_orientation_pct: io,
                pose_id: c.pose_ids.as_ref().map(|ids| ids[k]),
            })
            .collect(),
        mean_before: Mean {
            position_mm: mb.position,
            orientation_deg: mb.orientation.to_degrees(),
        },
        mean_after: Mean {
            position_mm: ma.position,
            orientation_deg: ma.orientation.to_degrees(),
        },
        leg_rms_before_mm: lb,
        leg_rms_after_mm: la,
        stats_before: c.stats(false),
        stats_after: c.stats(true),
    }
}

/// The per-pose table.
fn pose_table(s: &mut String, c: &Comparison) {
    let _ = writeln!(
        s,
        "{:>6} {:>12} {:>12} {:>12} {:>12} {:>10} {:>10}",
        "pose", "before mm", "after mm", "before deg", "after deg", "impr. pos", "impr. ori"
    );
    for (k, ((b, a), (ip, io))) in c.poses.iter().zip(c.improvements()).enumerate() {
        let _ = writeln!(
            s,
            "{:>6} {:>12.5} {:>12.5} {:>12.6} {:>12.6} {:>9.2}% {:>9.2}%",
            k + 1,
            b.pose.position,
            a.pose.position,
            b.pose.orientation.to_degrees(),
            a.pose.orientation.to_degrees(),
            ip,
            io
        );
    }
    let (mb, ma) = c.means();
    let _ = writeln!(
        s,
        "{:>6} {:>12.5} {:>12.5} {:>12.6} {:>12.6} {:>9.2}% {:>9.2}%",
        "mean",
        mb.position,
        ma.position,
        mb.orientation.to_degrees(),
        ma.orientation.to_degrees(),
        improvement(mb.position, ma.position),
        improvement(mb.orientation, ma.orientation)
    );
}

fn stats_row(s: &mut String, name: &str, b: &Stats, a: &Stats) {
    let _ = writeln!(
        s,
        "  {name:<22} {:>9.4} {:>9.4} {:>9.4} {:>9.4}   {:>9.4} {:>9.4} {:>9.4} {:>9.4}",
        b.mean, b.rms, b.max, b.p95, a.mean, a.rms, a.max, a.p95
    );
}

fn axis_rows(s: &mut String, what: &str, unit: &str, b: &AxisStats, a: &AxisStats) {
    for (axis, sb, sa) in [
        ("x", &b.x, &a.x),
        ("y", &b.y, &a.y),
        ("z", &b.z, &a.z),
        ("norm", &b.norm, &a.norm),
    ] {
        stats_row(s, &format!("{what} {axis} ({unit})"), sb, sa);
    }
}

/// Statistics before and after, and ISO 9283 figures when poses repeat.
fn statistics(s: &mut String, c: &Comparison) {
    let (b, a) = (c.stats(false), c.stats(true));
    pose_statistics(s, c, &b, &a);
    iso_rows(s, &b.iso9283, &a.iso9283, "measured");
}

fn pose_statistics(s: &mut String, c: &Comparison, b: &ModelStats, a: &ModelStats) {
    let _ = writeln!(
        s,
        "  {:<22} {:>39}   {:>39}",
        format!("over {} poses", c.poses.len()),
        "before: mean, RMS, max, p95",
        "after: mean, RMS, max, p95"
    );
    axis_rows(s, "position", "mm", &b.position_mm, &a.position_mm);
    axis_rows(
        s,
        "orientation",
        "deg",
        &b.orientation_deg,
        &a.orientation_deg,
    );
    stats_row(
        s,
        "leg residual (mm)",
        &b.leg_residuals_mm,
        &a.leg_residuals_mm,
    );
}

/// ISO 9283 figures per repeated `pose_id`, before and after.
fn iso_rows(s: &mut String, b: &[PoseAccuracy], a: &[PoseAccuracy], attained: &str) {
    if !a.is_empty() {
        let _ = writeln!(
            s,
            "ISO 9283 per repeated pose_id (commanded: FK of the model; attained: {attained}):"
        );
        let _ = writeln!(
            s,
            "{:>8} {:>7} {:>14} {:>14} {:>10} {:>22} {:>22}",
            "pose_id",
            "visits",
            "AP_p before mm",
            "AP_p after mm",
            "RP_l mm",
            "AP_a,b,c after deg",
            "RP_a,b,c deg"
        );
        for (pb, pa) in b.iter().zip(a) {
            let f3 = |v: &[f64; 3]| format!("{:.4} {:.4} {:.4}", v[0], v[1], v[2]);
            let _ = writeln!(
                s,
                "{:>8} {:>7} {:>14.4} {:>14.4} {:>10.4} {:>22} {:>22}",
                pa.pose_id,
                pa.visits,
                pb.ap_position_mm,
                pa.ap_position_mm,
                pa.rp_position_mm,
                f3(&pa.ap_orientation_deg),
                f3(&pa.rp_orientation_deg)
            );
        }
    }
}

/// The terminal text of one comparison under a title.
pub fn text(c: &Comparison, title: &str) -> String {
    let mut s = format!("{title}\n");
    pose_table(&mut s, c);
    statistics(&mut s, c);
    let (lb, la) = c.leg_rms();
    let _ = writeln!(
        s,
        "leg-length residual RMS (gains applied): {lb:.5} mm before, {la:.5} mm after"
    );
    s
}

/// The JSON of a comparison on reflector data.
#[derive(Serialize)]
pub struct PointReport {
    /// How the target frames were obtained.
    targets: &'static str,
    configurations: usize,
    stats_before: PointStats,
    stats_after: PointStats,
}

/// The JSON of one reflector comparison; `targets` as for
/// [`comparison_report`].
pub fn point_report(c: &PointComparison, targets: &'static str) -> PointReport {
    PointReport {
        targets,
        configurations: c.configs.len(),
        stats_before: c.stats(false),
        stats_after: c.stats(true),
    }
}

/// The terminal text of one reflector comparison under a title.
pub fn points_text(c: &PointComparison, title: &str) -> String {
    let (b, a) = (c.stats(false), c.stats(true));
    let mut s = format!("{title}\n");
    let _ = writeln!(
        s,
        "  {:<22} {:>39}   {:>39}",
        format!("over {} configurations", c.configs.len()),
        "before: mean, RMS, max, p95",
        "after: mean, RMS, max, p95"
    );
    for (j, (pb, pa)) in b.points_mm.iter().zip(&a.points_mm).enumerate() {
        axis_rows(&mut s, &format!("p{}", j + 1), "mm", pb, pa);
    }
    axis_rows(
        &mut s,
        "all points",
        "mm",
        &b.all_points_mm,
        &a.all_points_mm,
    );
    stats_row(
        &mut s,
        "leg residual (mm)",
        &b.leg_residuals_mm,
        &a.leg_residuals_mm,
    );
    iso_rows(&mut s, &b.iso9283, &a.iso9283, "fitted to the reflectors");
    s
}
