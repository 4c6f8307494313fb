//! The vocabulary of trust: the sanity gates a result can fail
//! ([`Gate`]), their likely causes ([`Cause`]), the warning each failed
//! gate gives ([`GateWarning`]), the notes that are no reason for distrust
//! ([`Note`]) and the verdict they add up to ([`Verdict`]). The gates stage
//! (`gates.rs`, `signatures.rs`) decides them.

use serde::Serialize;

/// Which gate a warning comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Gate {
    /// The solver stopped without converging.
    NotConverged,
    /// `s^2` far above 1: residuals far above the noise model.
    ResidualsAboveNoise,
    /// At the start, legs outside their stroke in most configurations.
    LegsOutsideStroke,
    /// Unknowns the data cannot identify were held at their file values.
    RankDeficient,
    /// The calibrated joints match the robot file's better mirrored than
    /// rotated: a left-handed device, or legs wired in mirror order.
    Reflection,
    /// The calibrated legs match the robot file's legs in another order, or
    /// the device frame turned by one of the design's symmetry angles.
    LegPermutation,
    /// A gain or size changed by a unit factor (1000, 100, 10, 25.4, 57.3).
    UnitScale,
    /// The fit slid to a degenerate answer: gains or sizes collapsing
    /// towards 0, or standard deviations that cannot be computed.
    DegenerateFit,
    /// Identical rows: their weight makes the standard deviations too
    /// small.
    RepeatedRows,
    /// Rejection would remove more than `--max-reject` of the
    /// configurations.
    TooManyOutliers,
}

impl Gate {
    /// The gate's name in reports and robot files (`snake_case`).
    pub fn name(self) -> &'static str {
        match self {
            Gate::NotConverged => "not_converged",
            Gate::ResidualsAboveNoise => "residuals_above_noise",
            Gate::LegsOutsideStroke => "legs_outside_stroke",
            Gate::RankDeficient => "rank_deficient",
            Gate::Reflection => "reflection",
            Gate::LegPermutation => "leg_permutation",
            Gate::UnitScale => "unit_scale",
            Gate::DegenerateFit => "degenerate_fit",
            Gate::RepeatedRows => "repeated_rows",
            Gate::TooManyOutliers => "too_many_outliers",
        }
    }
}

/// A likely cause of a failed gate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// Lengths in another unit than read.
    Units,
    /// Angles in radians read as degrees (or the reverse).
    Radians,
    /// Columns whose names do not match their content.
    ColumnOrder,
    /// A quaternion in x, y, z, w order under the names qw, qx, qy, qz.
    QuaternionOrder,
    /// Sensors less accurate than the noise model says.
    SensorAccuracy,
    /// A robot file far from the real robot.
    StartRobot,
    /// Too few or too similar configurations.
    Data,
    /// A device whose frame is left-handed (one axis negated).
    MirroredDevice,
    /// Leg channels L1..L6 wired to the legs in another order.
    LegOrder,
    /// Rows copied into the file more than once.
    RepeatedRows,
    /// A method that cannot identify what was freed (no length scale).
    Unidentifiable,
}

impl Cause {
    /// What to check, in a line.
    pub fn text(self) -> &'static str {
        match self {
            Cause::Units => "lengths in metres read as millimetres, or the reverse (give --units m, or a '# units: m' line)",
            Cause::Radians => "angles in radians read as degrees, or the reverse (give --angles rad)",
            Cause::ColumnOrder => "columns whose names do not match their content (legs L1..L6 swapped, x/y/z exchanged)",
            Cause::QuaternionOrder => "a quaternion written x, y, z, w under the names qw, qx, qy, qz",
            Cause::SensorAccuracy => "sensors less accurate than the noise model",
            Cause::StartRobot => "a robot file far from the real robot (geometry, leg offsets or gains)",
            Cause::Data => "too few configurations, or configurations too alike",
            Cause::MirroredDevice => "a device frame that is left-handed (one axis, with its rotations, negated)",
            Cause::LegOrder => "leg channels L1..L6 (and their encoders) wired to the legs in another order",
            Cause::RepeatedRows => "rows pasted into the file more than once",
            Cause::Unidentifiable => "unknowns freed that the method cannot identify (for example gains with no external length: M-II has no scale)",
        }
    }
}

/// One failed gate: what was seen, and the likely causes, most likely
/// first.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GateWarning {
    /// The gate.
    pub gate: Gate,
    /// What was seen, with the figures.
    pub message: String,
    /// Likely causes, most likely first.
    pub likely_causes: Vec<Cause>,
    /// What to set or check, in words.
    pub advice: Vec<String>,
}

/// What kind of remark a [`Note`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NoteKind {
    /// A parameter moved far from the robot file's value, on a fit that
    /// agrees with the noise model: what calibration is for.
    LargeCorrection,
    /// Noise-free data: every residual is zero and so is every standard
    /// deviation.
    NoiseFree,
    /// An unknown the method itself cannot identify was held at its file
    /// value.
    HeldByMethod,
    /// The device frame was registered from the data before the solve (or
    /// could not be).
    DeviceRegistered,
}

/// A remark that is no reason for distrust.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Note {
    /// What kind of remark.
    pub kind: NoteKind,
    /// The parameter it is about, where one applies.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub parameter: Option<String>,
    /// The remark, with its figures.
    pub message: String,
}

/// What the gates add up to: whether the result can be trusted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every gate passed: exit status 0.
    Trusted,
    /// A gate found a reason for distrust: exit status 3.
    Untrusted,
    /// Unknowns the data cannot identify were held: exit status 4.
    RankDeficient,
}

impl Verdict {
    /// The verdict of a list of failed gates.
    pub fn of(warnings: &[GateWarning]) -> Verdict {
        if warnings.iter().any(|w| w.gate != Gate::RankDeficient) {
            Verdict::Untrusted
        } else if warnings.is_empty() {
            Verdict::Trusted
        } else {
            Verdict::RankDeficient
        }
    }

    /// The command's exit status.
    pub fn exit_status(self) -> i32 {
        match self {
            Verdict::Trusted => 0,
            Verdict::Untrusted => 3,
            Verdict::RankDeficient => 4,
        }
    }

    /// The word a robot file's `[calibration] verdict` records: only a
    /// trusted result is `trusted`.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Trusted => "trusted",
            Verdict::Untrusted | Verdict::RankDeficient => "untrusted",
        }
    }
}
