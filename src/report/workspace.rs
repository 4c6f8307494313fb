//! The HTML page of `hexcal workspace --html`: the scan's figures, slices
//! of the box through its centre coloured by the leg Jacobian's condition
//! number and by the distance to the nearest other assembly mode, the
//! singularity crossings marked, and the grid edges that cross.

use super::html::{Cell, Page};
use super::plots;
use crate::kinematics::workspace::{GridPose, Scan};

/// The three position planes shown: (axis a, axis b, names).
const PLANES: [(usize, usize, (&str, &str)); 3] = [
    (0, 1, ("x offset (mm)", "y offset (mm)")),
    (0, 2, ("x offset (mm)", "z offset (mm)")),
    (1, 2, ("y offset (mm)", "z offset (mm)")),
];

/// The grid poses of the plane `(a, b)` through the box's centre (every
/// other axis at its middle index).
fn plane(s: &Scan, a: usize, b: usize) -> Vec<&GridPose> {
    let mid = s.grid / 2;
    s.poses
        .iter()
        .filter(|g| (0..6).all(|k| k == a || k == b || g.index[k] == mid))
        .collect()
}

/// The grid step along axis `k` (mm; 1 for a single point).
fn step(s: &Scan, k: usize) -> f64 {
    let (lo, hi) = s
        .poses
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), g| {
            (l.min(g.offsets[k]), h.max(g.offsets[k]))
        });
    if s.grid > 1 && hi > lo {
        (hi - lo) / (s.grid - 1) as f64
    } else {
        1.0
    }
}

/// One figure: a value over each plane, on one colour scale.
fn slices(
    page: &mut Page,
    s: &Scan,
    value: impl Fn(&GridPose) -> Option<f64>,
    what: &str,
    unit: &str,
) {
    let marks_of = |a: usize, b: usize| -> Vec<(f64, f64)> {
        s.crossings.iter().map(|c| (c.at[a], c.at[b])).collect()
    };
    let all: Vec<f64> = s
        .poses
        .iter()
        .filter_map(&value)
        .filter(|v| v.is_finite())
        .collect();
    let range = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(*v), h.max(*v))
        });
    if !range.0.is_finite() {
        return;
    }
    for (a, b, axes) in PLANES {
        let cells: Vec<(f64, f64, f64)> = plane(s, a, b)
            .iter()
            .filter_map(|g| value(g).map(|v| (g.offsets[a], g.offsets[b], v.min(range.1))))
            .collect();
        let title = format!(
            "{what}, {} - {} plane through the centre",
            &axes.0[..1],
            &axes.1[..1]
        );
        page.plot(
            &plots::slice_map(&title, axes, &cells, (step(s, a), step(s, b)), range, unit, &marks_of(a, b), "singularity crossing"),
            &format!("{what} at the grid poses of this plane (the other four axes at the box's centre; blue: smallest, red: largest, one scale for the three planes); crosses: where the leg Jacobian's determinant vanishes on a grid edge, projected onto the plane."),
        );
    }
}

/// The page of a scan of `robot`'s box.
pub fn page(robot: &str, s: &Scan, radius: f64) -> String {
    let mut page = Page::new("hexcal workspace scan");
    page.h(1, "Workspace scan");
    page.p(&format!(
        "Robot {robot}: {} grid poses ({} per axis of x, y, z, rz, ry, rx), {} within the joint limits.",
        s.poses.len(),
        s.grid,
        s.poses.iter().filter(|g| g.within_limits).count()
    ));
    let mut rows = Vec::new();
    if let Some(w) = s.worst_condition() {
        rows.push(Cell::row(&[
            "worst leg-Jacobian condition number".to_string(),
            format!("{:.4e}", w.condition),
        ]));
    }
    if let Some((mm, deg)) = s.nearest_other_mode(radius).and_then(|g| g.other_mode) {
        rows.push(Cell::row(&[
            "nearest other assembly mode".to_string(),
            format!("{mm:.3} mm, {deg:.3} deg"),
        ]));
    }
    let crossing = if s.crossings.is_empty() {
        Cell::text("none")
    } else {
        Cell::flag(&format!("{} grid edges", s.crossings.len()))
    };
    rows.push(vec![
        Cell::text("singularity crossings in the box"),
        crossing,
    ]);
    page.table(&["figure", "value"], &rows);
    slices(
        &mut page,
        s,
        |g| Some(g.condition),
        "Leg-Jacobian condition number",
        "",
    );
    slices(
        &mut page,
        s,
        |g| g.other_mode.map(|m| m.0),
        "Distance to the nearest other assembly mode (position)",
        "mm",
    );
    if !s.crossings.is_empty() {
        page.h(2, "Grid edges across the singularity surface");
        let rows: Vec<Vec<Cell>> = s
            .crossings
            .iter()
            .take(50)
            .map(|c| {
                let o = c.at;
                Cell::row(&[format!(
                    "{:.3}, {:.3}, {:.3} mm; {:.4}, {:.4}, {:.4} deg",
                    o[0],
                    o[1],
                    o[2],
                    o[3].to_degrees(),
                    o[4].to_degrees(),
                    o[5].to_degrees()
                )])
            })
            .collect();
        page.table(
            &["crossing (offsets from home: x, y, z, rz, ry, rx)"],
            &rows,
        );
    }
    page.finish()
}
