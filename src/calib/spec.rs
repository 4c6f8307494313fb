//! The measured / constrained / free table of MODEL.md section 3 as a
//! first-class value, and the three methods of the paper built on it.

use crate::io::table::Group;
use crate::params::{leg_offset, LEG_PARAMS, N_PARAMS, TARGET_OFFSET};

/// What is known of one joint variable in every configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointStatus {
    /// Read by a sensor in each configuration.
    Measured,
    /// Fixed by a mechanism: the same unknown value in every configuration.
    Constrained,
    /// Unknown and varying: eliminated from the equations.
    Free,
}

/// Status of the six joint variables of legs 0 (measurement chain) to 6.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Specification {
    /// `joints[leg][j]` for leg 0..6 and joint variable q1..q6.
    pub joints: [[JointStatus; 6]; 7],
}

impl Specification {
    /// Number of free variables per configuration.
    pub fn free_per_pose(&self) -> usize {
        self.joints
            .iter()
            .flatten()
            .filter(|s| **s == JointStatus::Free)
            .count()
    }
}

/// A calibration method: which equations, which data, which parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Method {
    /// M-I: external pose + leg lengths (inverse-kinematics residuals).
    #[serde(rename = "m1")]
    M1,
    /// M-II: self-calibration from leg lengths + U-joint encoders,
    /// Procrustes form (platform pose eliminated in closed form).
    #[serde(rename = "m2")]
    M2,
    /// M-II in the paper's pairwise-distance form (kept for comparison).
    #[serde(rename = "m2-distance")]
    M2Distance,
    /// M-III: external pose + leg lengths + U-joint encoders.
    #[serde(rename = "m3")]
    M3,
}

impl Method {
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Method::M1 => "m1",
            Method::M2 => "m2",
            Method::M2Distance => "m2-distance",
            Method::M3 => "m3",
        }
    }

    /// The paper's name.
    pub fn paper_name(self) -> &'static str {
        match self {
            Method::M1 => "M-I",
            Method::M2 => "M-II",
            Method::M2Distance => "M-II (distance form)",
            Method::M3 => "M-III",
        }
    }

    /// The method's row of Table I.
    pub fn specification(self) -> Specification {
        use JointStatus::*;
        let device = match self {
            Method::M1 | Method::M3 => [Measured; 6],
            Method::M2 | Method::M2Distance => [Free; 6],
        };
        let leg = match self {
            Method::M1 => [Free, Free, Measured, Free, Free, Free],
            _ => [Measured, Measured, Measured, Free, Free, Free],
        };
        let mut joints = [leg; 7];
        joints[0] = device;
        Specification { joints }
    }

    /// The measurement columns the method needs.
    pub fn groups(self) -> &'static [Group] {
        match self {
            Method::M1 => &[Group::Legs, Group::Device],
            Method::M2 | Method::M2Distance => &[Group::Legs, Group::Encoders],
            Method::M3 => &[Group::Legs, Group::Encoders, Group::Device],
        }
    }

    /// Fewest poses with which the method can identify its parameters
    /// (MODEL.md section 4).
    pub fn min_poses(self) -> usize {
        match self {
            Method::M1 => 7,
            Method::M2 | Method::M2Distance => 6,
            Method::M3 => 5,
        }
    }

    /// Parameters identified by default (before the gauge removes 12):
    /// `theta_i.1` is held (it acts on the same axis as `ra_i.ax`), `Rb_i`
    /// never appears, gains are held; `ujoint_defects` adds `beta_i`, `d_i`.
    pub fn default_free(self, ujoint_defects: bool) -> [bool; N_PARAMS] {
        use leg_offset::*;
        let mut f = [false; N_PARAMS];
        for i in 0..6 {
            let o = i * LEG_PARAMS;
            for k in 0..3 {
                f[o + A + k] = true;
                f[o + B + k] = true;
            }
            f[o + L] = true;
            if self != Method::M1 {
                for k in 0..3 {
                    f[o + RA + k] = true;
                }
                f[o + THETA2] = true;
                if ujoint_defects {
                    f[o + BETA] = true;
                    f[o + D] = true;
                }
            }
        }
        if matches!(self, Method::M1 | Method::M3) {
            for k in 0..12 {
                f[TARGET_OFFSET + k] = true;
            }
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_i_free_variables_per_configuration() {
        // M-I: q1, q2, q4..q6 free on six legs; M-II: the pose (leg 0) and
        // q4..q6; M-III: q4..q6 only.
        assert_eq!(Method::M1.specification().free_per_pose(), 30);
        assert_eq!(Method::M2.specification().free_per_pose(), 24);
        assert_eq!(Method::M3.specification().free_per_pose(), 18);
        assert_eq!(
            Method::M3.specification().joints[0],
            [JointStatus::Measured; 6]
        );
    }
}
