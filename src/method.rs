//! Calibration methods as measured / constrained / free tables (the paper's
//! Table I and its stated perspective): which joint variables are read by a
//! sensor, fixed by a mechanism, or unknown, and what the external device
//! measures. The paper's three methods are three [`MethodSpec`] values;
//! any other table is a method too (see `docs/model.md`).

use crate::params::{ParamKind, ParamSet, ParamSpace};

/// What is known of one joint variable in every configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointStatus {
    /// Read by a sensor in each configuration.
    Measured,
    /// Fixed by a mechanism: the same unknown value in every configuration
    /// of one experiment.
    Constrained,
    /// Unknown and varying: eliminated from the equations.
    Free,
}

impl JointStatus {
    /// The method-file spelling.
    pub fn name(self) -> &'static str {
        match self {
            JointStatus::Measured => "measured",
            JointStatus::Constrained => "constrained",
            JointStatus::Free => "free",
        }
    }
}

/// What the external device (the measurement chain, leg 0) measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceKind {
    /// The pose of target frame `b0` in frame `a0`.
    Pose,
    /// The positions, in frame `a0`, of target points fixed on the platform.
    Points,
    /// Nothing external.
    None,
}

impl DeviceKind {
    /// The method-file spelling.
    pub fn name(self) -> &'static str {
        match self {
            DeviceKind::Pose => "pose",
            DeviceKind::Points => "points",
            DeviceKind::None => "none",
        }
    }
}

/// The paper's calibration methods (and M-II's distance form).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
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

/// The one table of built-in method names: (method, command-line name,
/// paper name, fewest poses).
const METHODS: [(Method, &str, &str, usize); 4] = [
    (Method::M1, "m1", "M-I", 7),
    (Method::M2, "m2", "M-II", 6),
    (Method::M2Distance, "m2-distance", "M-II (distance form)", 6),
    (Method::M3, "m3", "M-III", 5),
];

impl Method {
    /// Every built-in method.
    pub const ALL: [Method; 4] = [Method::M1, Method::M2, Method::M2Distance, Method::M3];

    fn row(self) -> &'static (Method, &'static str, &'static str, usize) {
        METHODS
            .iter()
            .find(|r| r.0 == self)
            .expect("every method has a row")
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        self.row().1
    }

    /// The paper's name.
    pub fn paper_name(self) -> &'static str {
        self.row().2
    }

    /// Fewest poses with which the method can identify its parameters
    /// (docs/model.md, identifiability).
    pub fn min_poses(self) -> usize {
        self.row().3
    }

    /// The method's measured / constrained / free table.
    pub fn spec(self) -> MethodSpec {
        use JointStatus::*;
        let (device, leg) = match self {
            Method::M1 => (DeviceKind::Pose, [Free, Free, Measured]),
            Method::M2 | Method::M2Distance => (DeviceKind::None, [Measured; 3]),
            Method::M3 => (DeviceKind::Pose, [Measured; 3]),
        };
        MethodSpec {
            name: self.paper_name().to_string(),
            device,
            joints: [leg; 6],
            builtin: Some(self),
        }
    }
}

/// A name that is not a built-in method.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown method '{0}': expected m1, m2, m2-distance, m3 or a method file")]
pub struct UnknownMethod(pub String);

impl std::str::FromStr for Method {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Method, UnknownMethod> {
        METHODS
            .iter()
            .find(|r| r.1 == s)
            .map(|r| r.0)
            .ok_or_else(|| UnknownMethod(s.to_string()))
    }
}

impl clap::ValueEnum for Method {
    fn value_variants<'a>() -> &'a [Self] {
        &Method::ALL
    }
    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()).help(self.paper_name()))
    }
}

/// A calibration method: what the device measures and the status of the
/// joint variables `q1` (first U-joint axis), `q2` (second U-joint axis)
/// and `q3` (the leg) of every leg. The spherical joints `q4..q6` are
/// always free.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MethodSpec {
    /// Free-form name (the paper's name for the built-ins).
    pub name: String,
    /// What the external device measures.
    pub device: DeviceKind,
    /// `joints[leg][j]`: status of `q_{leg+1, j+1}`.
    pub joints: [[JointStatus; 3]; 6],
    /// The built-in method with this table, whose closed-form equations
    /// are the fast route.
    pub builtin: Option<Method>,
}

/// The measured / constrained / free table of legs 0 (measurement chain)
/// to 6 and joint variables `q1..q6`, as the reports show it.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Specification {
    /// `joints[leg][j]` for leg 0..6 and joint variable q1..q6.
    pub joints: [[JointStatus; 6]; 7],
}

impl Specification {
    /// Number of free joint variables per configuration.
    pub fn free_per_pose(&self) -> usize {
        self.joints
            .iter()
            .flatten()
            .filter(|s| **s == JointStatus::Free)
            .count()
    }
}

impl MethodSpec {
    /// The same table with its built-in method recognised (a method file
    /// equal to m1, m2 or m3 takes that method's closed-form route).
    pub fn recognised(mut self) -> MethodSpec {
        self.builtin = [Method::M1, Method::M2, Method::M3].into_iter().find(|m| {
            let s = m.spec();
            s.device == self.device && s.joints == self.joints
        });
        self
    }

    /// The command-line name: the built-in's, or `file` for a method file.
    pub fn cli_name(&self) -> &str {
        self.builtin.map_or("file", Method::name)
    }

    /// Status of joint `j` (0-based: q1, q2, q3) of leg `leg` (0-based).
    pub fn joint(&self, leg: usize, j: usize) -> JointStatus {
        self.joints[leg][j]
    }

    /// Whether any joint is constrained (the data then need experiments).
    pub fn has_constraints(&self) -> bool {
        self.joints
            .iter()
            .flatten()
            .any(|s| *s == JointStatus::Constrained)
    }

    /// The constrained joints `(leg, j)` in leg order.
    pub fn constrained(&self) -> Vec<(usize, usize)> {
        (0..6)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .filter(|&(i, j)| self.joints[i][j] == JointStatus::Constrained)
            .collect()
    }

    /// Readings per configuration: measured joints plus the device's
    /// values (6 for a pose, 3 per point).
    pub fn readings_per_config(&self, points: usize) -> usize {
        let joints = self
            .joints
            .iter()
            .flatten()
            .filter(|s| **s == JointStatus::Measured)
            .count();
        joints
            + match self.device {
                DeviceKind::Pose => 6,
                DeviceKind::Points => 3 * points,
                DeviceKind::None => 0,
            }
    }

    /// The 7 x 6 table of the reports.
    pub fn specification(&self) -> Specification {
        use JointStatus::*;
        let device = match self.device {
            DeviceKind::Pose => [Measured; 6],
            DeviceKind::Points => [Measured, Measured, Measured, Free, Free, Free],
            DeviceKind::None => [Free; 6],
        };
        let mut joints = [[Free; 6]; 7];
        joints[0] = device;
        for i in 0..6 {
            joints[i + 1][..3].copy_from_slice(&self.joints[i]);
        }
        Specification { joints }
    }

    /// Parameters identified by default: `a_i`, `b_i` and, for a leg whose
    /// `q3` is measured, `l_i`; for a leg with a measured or constrained
    /// U-joint angle also `ra_i`, `beta_i`, `d_i` (unless `ujoint_defects`
    /// is off) and, when `q2` is measured, `theta_i.2` (`theta_i.1` is held:
    /// it acts on the same axis as `ra_i.ax`); `a0, ra0, b0, rb0` for a pose
    /// device, `a0, ra0` and every `t_k` for a points device. Gains are held.
    pub fn default_free(&self, space: &ParamSpace, ujoint_defects: bool) -> Vec<bool> {
        let mut free = vec![false; space.len()];
        for (i, f) in free.iter_mut().enumerate() {
            let info = crate::params::param_info(i);
            *f = match info.kind {
                ParamKind::A | ParamKind::B => true,
                ParamKind::L => self.leg_measures(info.number - 1, 2),
                ParamKind::Ra => self.ujoint_known(info.number - 1),
                ParamKind::Beta | ParamKind::D => {
                    ujoint_defects && self.ujoint_known(info.number - 1)
                }
                ParamKind::Theta2 => self.leg_measures(info.number - 1, 1),
                ParamKind::A0 | ParamKind::Ra0 => self.device != DeviceKind::None,
                ParamKind::B0 | ParamKind::Rb0 => self.device == DeviceKind::Pose,
                ParamKind::Point => self.device == DeviceKind::Points,
                ParamKind::Gain | ParamKind::Theta1 => false,
            };
        }
        free
    }

    fn leg_measures(&self, leg: usize, j: usize) -> bool {
        self.joints[leg][j] == JointStatus::Measured
    }

    fn ujoint_known(&self, leg: usize) -> bool {
        self.joints[leg][..2]
            .iter()
            .any(|s| *s != JointStatus::Free)
    }

    /// The default unknowns as a parameter set, for reports.
    pub fn default_set(&self, space: &ParamSpace, ujoint_defects: bool) -> ParamSet {
        let free = self.default_free(space, ujoint_defects);
        let names: Vec<&str> = (0..space.len())
            .filter(|&i| free[i])
            .map(|i| space.names()[i].as_str())
            .collect();
        ParamSet::parse(names).expect("parameter names are valid patterns")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_i_free_variables_per_configuration() {
        // M-I: q1, q2, q4..q6 free on six legs; M-II: the pose (leg 0) and
        // q4..q6; M-III: q4..q6 only.
        assert_eq!(Method::M1.spec().specification().free_per_pose(), 30);
        assert_eq!(Method::M2.spec().specification().free_per_pose(), 24);
        assert_eq!(Method::M3.spec().specification().free_per_pose(), 18);
        assert_eq!(
            Method::M3.spec().specification().joints[0],
            [JointStatus::Measured; 6]
        );
    }

    #[test]
    fn default_unknowns_of_the_paper_tables() {
        let s = ParamSpace::new(0);
        let count = |m: Method| {
            m.spec()
                .default_free(&s, true)
                .iter()
                .filter(|f| **f)
                .count()
        };
        // Before the gauge removes 12: 54, 78, 90.
        assert_eq!(count(Method::M1), 54);
        assert_eq!(count(Method::M2), 78);
        assert_eq!(count(Method::M3), 90);
        let mut file = Method::M3.spec();
        file.builtin = None;
        assert_eq!(file.recognised().builtin, Some(Method::M3));
        assert_eq!("m2-distance".parse::<Method>(), Ok(Method::M2Distance));
    }
}
