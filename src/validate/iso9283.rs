//! ISO 9283 pose accuracy (AP) and repeatability (RP) over repeated visits
//! of the same commanded pose (`pose_id`). The commanded pose is the one the
//! robot model puts at the leg readings (forward kinematics: what a
//! controller with this model commands to reach it); the attained pose is
//! the measured one.
//!
//! Per commanded pose visited `n >= 2` times: `AP_p = |mean(attained) -
//! mean(commanded)|`, `RP_l = mean(l_j) + 3 S_l` with `l_j` the distance of
//! visit `j` from the attained barycentre and `S_l` its standard deviation
//! (`n - 1`); per rotation axis (the rotation vector of the orientation
//! deviation, base axes) `AP_a = |mean(a_j)|` and `RP_a = 3 S_a`.

use nalgebra::Vector3;
use serde::Serialize;

/// One visit: the commanded and attained positions (mm) and the attained
/// orientation's deviation from the commanded one (rotation vector, rad).
#[derive(Clone, Copy, Debug)]
pub struct Visit {
    /// Commanded position.
    pub commanded: Vector3<f64>,
    /// Attained (measured) position.
    pub attained: Vector3<f64>,
    /// Attained orientation relative to the commanded one.
    pub rotation: Vector3<f64>,
}

/// AP and RP of one commanded pose.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PoseAccuracy {
    /// The `pose_id`.
    pub pose_id: i64,
    /// Visits.
    pub visits: usize,
    /// Position accuracy `AP_p` (mm).
    pub ap_position_mm: f64,
    /// Position repeatability `RP_l` (mm).
    pub rp_position_mm: f64,
    /// Orientation accuracy about x, y, z (deg).
    pub ap_orientation_deg: [f64; 3],
    /// Orientation repeatability about x, y, z (deg).
    pub rp_orientation_deg: [f64; 3],
}

fn mean(v: &[Vector3<f64>]) -> Vector3<f64> {
    v.iter().sum::<Vector3<f64>>() / v.len() as f64
}

fn std_dev(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt()
}

/// AP and RP of one commanded pose's visits (`None` below two visits).
pub fn accuracy(pose_id: i64, visits: &[Visit]) -> Option<PoseAccuracy> {
    if visits.len() < 2 {
        return None;
    }
    let attained: Vec<Vector3<f64>> = visits.iter().map(|v| v.attained).collect();
    let commanded: Vec<Vector3<f64>> = visits.iter().map(|v| v.commanded).collect();
    let bary = mean(&attained);
    let l: Vec<f64> = attained.iter().map(|a| (a - bary).norm()).collect();
    let lm = l.iter().sum::<f64>() / l.len() as f64;
    let rot: Vec<Vector3<f64>> = visits.iter().map(|v| v.rotation).collect();
    let rm = mean(&rot);
    let axis = |k: usize| rot.iter().map(|r| r[k]).collect::<Vec<_>>();
    Some(PoseAccuracy {
        pose_id,
        visits: visits.len(),
        ap_position_mm: (bary - mean(&commanded)).norm(),
        rp_position_mm: lm + 3.0 * std_dev(&l),
        ap_orientation_deg: std::array::from_fn(|k| rm[k].abs().to_degrees()),
        rp_orientation_deg: std::array::from_fn(|k| 3.0 * std_dev(&axis(k)).to_degrees()),
    })
}

/// AP and RP of every `pose_id` with at least two visits, in increasing
/// `pose_id`.
pub fn by_pose_id(ids: &[i64], visits: &[Visit]) -> Vec<PoseAccuracy> {
    let mut order: Vec<i64> = ids.to_vec();
    order.sort_unstable();
    order.dedup();
    order
        .into_iter()
        .filter_map(|id| {
            let v: Vec<Visit> = ids
                .iter()
                .zip(visits)
                .filter(|(i, _)| **i == id)
                .map(|(_, v)| *v)
                .collect();
            accuracy(id, &v)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accuracy_and_repeatability_of_known_visits() {
        // Attained at +-1 mm in x around (10, 0, 0); commanded at the origin.
        let v = |x: f64| Visit {
            commanded: Vector3::zeros(),
            attained: Vector3::new(10.0 + x, 0.0, 0.0),
            rotation: Vector3::new(0.0, 0.0, 0.001 * x),
        };
        let a = accuracy(7, &[v(1.0), v(-1.0)]).unwrap();
        assert_eq!(a.ap_position_mm, 10.0);
        // l = [1, 1]: mean 1, S_l = 0.
        assert_eq!(a.rp_position_mm, 1.0);
        // Rotations +-0.001 rad about z: S = sqrt(2e-6) (n - 1 = 1).
        let want = (3.0 * 2e-6f64.sqrt()).to_degrees();
        assert!((a.rp_orientation_deg[2] - want).abs() < 1e-12);
        assert_eq!(a.ap_orientation_deg[2], 0.0);
        assert!(accuracy(1, &[v(0.0)]).is_none());
    }
}
