//! Typical design errors: the paper's error amplitudes (its simulation
//! protocol), used to perturb robots in simulation and to scale the random
//! restarts of a calibration.

use super::{
    leg_offset, target_offset, Geometry, ParamVector, LEG_PARAMS, N_PARAMS, TARGET_OFFSET,
};

/// Error amplitude of a target point's coordinates (mm), like the target
/// frame origins: a reflector's position on the platform is known to a few
/// millimetres.
pub const POINT_AMPLITUDE: f64 = 5.0;

/// The paper's error amplitudes for a geometry: [`paper_amplitudes`] and
/// [`POINT_AMPLITUDE`] on every coordinate of its target points.
pub fn amplitudes(g: &Geometry) -> ParamVector {
    let mut v = paper_amplitudes();
    v.resize(g.space().len(), POINT_AMPLITUDE);
    v
}

/// The paper's error amplitudes (internal units), per parameter of a robot
/// without target points: 5 mm on `a0`, `b0`; 1 deg on `ra0`, `rb0`; 1 mm
/// on `a_i`, `b_i`, `l_i`; 0.1 deg on `ra_i` and the encoder offsets;
/// 0.01 mm on `d_i`; 0.01 deg on `beta_i`; gains are not perturbed.
pub fn paper_amplitudes() -> ParamVector {
    use leg_offset::*;
    let mut v = vec![0.0; N_PARAMS];
    let deg = f64::to_radians;
    for i in 0..6 {
        let o = i * LEG_PARAMS;
        for k in 0..3 {
            v[o + A + k] = 1.0;
            v[o + B + k] = 1.0;
            v[o + RA + k] = deg(0.1);
        }
        v[o + L] = 1.0;
        v[o + THETA1] = deg(0.1);
        v[o + THETA2] = deg(0.1);
        v[o + D] = 0.01;
        v[o + BETA] = deg(0.01);
    }
    for k in 0..3 {
        v[TARGET_OFFSET + target_offset::A0 + k] = 5.0;
        v[TARGET_OFFSET + target_offset::B0 + k] = 5.0;
        v[TARGET_OFFSET + target_offset::RA0 + k] = deg(1.0);
        v[TARGET_OFFSET + target_offset::RB0 + k] = deg(1.0);
    }
    v
}
