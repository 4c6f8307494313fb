//! The vocabulary of trust: the sanity gates a result can fail
//! ([`Gate`]), their likely causes ([`Cause`]) and the warning each failed
//! gate gives ([`GateWarning`]). The gates stage (`gates.rs`) decides them.

use serde::Serialize;

/// Which gate a warning comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Gate {
    /// The solver stopped without converging.
    NotConverged,
    /// `s^2` far above 1: residuals far above the noise model.
    ResidualsAboveNoise,
    /// Parameters moved far beyond their design tolerance.
    BeyondTolerance,
    /// At the start, legs outside their stroke in most configurations.
    LegsOutsideStroke,
    /// Unknowns the data cannot identify were held at their file values.
    RankDeficient,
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
