//! Validation on reflector data (a `points` device): each target point's
//! position predicted by forward kinematics from the leg readings against
//! the measured one, in the device frame, for the nominal and the
//! calibrated robot. Per reflector and axis: mean, RMS, maximum, p95. The
//! platform pose fitted to the reflectors seen (three or more) gives the
//! leg residuals and, where `pose_id` repeats, ISO 9283 accuracy and
//! repeatability (commanded: the model's FK pose; attained: the fitted).

use super::iso9283::{self, PoseAccuracy, Visit};
use super::stats::{AxisStats, Stats};
use super::ValidateError;
use crate::io::table::{Dataset, Group};
use crate::kinematics::fk::{self, NewtonOptions};
use crate::kinematics::Kinematics;
use crate::robot::{Pose, Robot};
use crate::rotation::kabsch;
use nalgebra::Vector3;

/// One model's errors at one configuration.
#[derive(Clone, Debug)]
pub struct PointErrors {
    /// Predicted minus measured position of each target point (device
    /// frame, mm); `None` where the point was not seen.
    pub points: Vec<Option<Vector3<f64>>>,
    /// The model's FK pose from the leg readings.
    pub commanded: Pose,
    /// The pose fitted to the points seen, when three or more were.
    pub attained: Option<Pose>,
    /// `gain_i (L_i - L_i^model)` at the fitted pose (mm), when it exists.
    pub leg_residuals: Option<[f64; 6]>,
}

/// One model's statistics over the configurations.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PointStats {
    /// Per target point: the error along each device axis and its norm (mm).
    pub points_mm: Vec<AxisStats>,
    /// Every point's error together (mm).
    pub all_points_mm: AxisStats,
    /// Leg residuals at the fitted poses (mm).
    pub leg_residuals_mm: Stats,
    /// ISO 9283 accuracy and repeatability per repeated `pose_id`.
    pub iso9283: Vec<PoseAccuracy>,
}

/// The nominal and calibrated robots' errors on every configuration.
#[derive(Clone, Debug)]
pub struct PointComparison {
    /// Per configuration: (nominal, calibrated).
    pub configs: Vec<(PointErrors, PointErrors)>,
    /// The `pose_id` of every configuration, when the file has the column.
    pub pose_ids: Option<Vec<i64>>,
    /// Target points per configuration.
    pub point_count: usize,
}

/// Compare the nominal and calibrated robots on reflector data (needs
/// `L1..L6` and the robot's target-point columns).
pub fn compare_points(
    nominal: &Robot,
    calibrated: &Robot,
    data: &Dataset,
) -> Result<PointComparison, ValidateError> {
    data.require(&[Group::Legs], "validate")?;
    let n = calibrated.geometry.target.points.len();
    let columns = crate::io::table::point_columns(n);
    data.require_columns(&columns, "validate with a points method")?;
    let (kn, kc) = (Kinematics::new(nominal), Kinematics::new(calibrated));
    let configs = (0..data.len())
        .map(|k| {
            Ok((
                point_errors(&kn, data, k, "nominal")?,
                point_errors(&kc, data, k, "calibrated")?,
            ))
        })
        .collect::<Result<Vec<_>, ValidateError>>()?;
    Ok(PointComparison {
        configs,
        pose_ids: data.pose_id.clone(),
        point_count: n,
    })
}

fn point_errors(
    kin: &Kinematics,
    data: &Dataset,
    k: usize,
    model: &'static str,
) -> Result<PointErrors, ValidateError> {
    let legs = &data.legs.as_ref().expect("checked")[k];
    let fk_err = |source| ValidateError::Fk {
        path: data.path.clone(),
        line: data.lines[k],
        model,
        source,
    };
    let commanded = fk::newton(kin, legs, &kin.home, &NewtonOptions::default())
        .map_err(fk_err)?
        .pose;
    let seen = data.points_at(k);
    let predicted = kin.device_points(&commanded);
    let points = predicted
        .iter()
        .zip(seen)
        .map(|(p, s)| s.x.is_finite().then(|| p - s))
        .collect();
    let attained = fitted_pose(kin, seen);
    let leg_residuals = attained.as_ref().and_then(|x| {
        let joints = kin.inverse(x).ok()?;
        Some(std::array::from_fn(|i| {
            kin.legs[i].q3_from_reading(legs[i]) - joints.q[i][2]
        }))
    });
    Ok(PointErrors {
        points,
        commanded,
        attained,
        leg_residuals,
    })
}

/// The platform pose that puts the model's target points on the seen ones
/// (three or more, not collinear).
fn fitted_pose(kin: &Kinematics, seen: &[Vector3<f64>]) -> Option<Pose> {
    let (t, s): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) = kin
        .points
        .iter()
        .zip(seen)
        .filter(|(_, s)| s.x.is_finite())
        .map(|(t, s)| (*t, *s))
        .unzip();
    if t.len() < 3 {
        return None;
    }
    let (r, p) = kabsch(&t, &s)?;
    Some(kin.a0.compose(&Pose { r, p }))
}

impl PointComparison {
    /// The statistics of the nominal (`after = false`) or calibrated model.
    pub fn stats(&self, after: bool) -> PointStats {
        let e: Vec<&PointErrors> = self
            .configs
            .iter()
            .map(|(b, a)| if after { a } else { b })
            .collect();
        let per_point =
            |j: usize| -> Vec<Vector3<f64>> { e.iter().filter_map(|m| m.points[j]).collect() };
        let all: Vec<Vector3<f64>> = (0..self.point_count).flat_map(per_point).collect();
        let legs: Vec<f64> = e.iter().filter_map(|m| m.leg_residuals).flatten().collect();
        PointStats {
            points_mm: (0..self.point_count)
                .map(|j| AxisStats::of(&per_point(j)))
                .collect(),
            all_points_mm: AxisStats::of(&all),
            leg_residuals_mm: Stats::of(&legs),
            iso9283: self.iso(&e),
        }
    }

    fn iso(&self, e: &[&PointErrors]) -> Vec<PoseAccuracy> {
        let Some(ids) = &self.pose_ids else {
            return Vec::new();
        };
        let (ids, visits): (Vec<i64>, Vec<Visit>) = ids
            .iter()
            .zip(e)
            .filter_map(|(&id, m)| {
                let a = m.attained?;
                Some((
                    id,
                    Visit {
                        commanded: m.commanded.p,
                        attained: a.p,
                        rotation: crate::rotation::log_so3(&(a.r * m.commanded.r.transpose())),
                    },
                ))
            })
            .unzip();
        iso9283::by_pose_id(&ids, &visits)
    }
}
