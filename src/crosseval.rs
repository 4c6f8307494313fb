//! Cross-evaluation (the paper's Table III): each method's criterion
//! evaluated with each method's parameters. Only `a_i`, `b_i`, `l_i` are
//! carried over; the criterion's other unknowns are re-identified with them
//! held. Reported as % of the way from the nominal parameters (0 %) to the
//! criterion's own minimum (100 %).

use crate::calib::{calibrate, CalibError, CalibrationOptions, Method};
use crate::io::table::Dataset;
use crate::params::{ParamKind, ParamSet};
use crate::robot::Robot;

/// `nominal` with the `a_i`, `b_i`, `l_i` of `source`.
pub fn transfer(nominal: &Robot, source: &Robot) -> Robot {
    let mut r = nominal.clone();
    for (dst, src) in r.geometry.legs.iter_mut().zip(&source.geometry.legs) {
        dst.a = src.a;
        dst.b = src.b;
        dst.l = src.l;
    }
    r
}

/// Cost of criterion `opts.method` on `data` when `a_i`, `b_i`, `l_i` are
/// those of `robot` and the criterion's other unknowns are re-identified.
pub fn criterion_cost(
    nominal: &Robot,
    robot: &Robot,
    data: &Dataset,
    opts: &CalibrationOptions,
) -> Result<f64, CalibError> {
    let mut o = opts.clone();
    o.fix = o.fix.union(&ParamSet::kinds(&[
        ParamKind::A,
        ParamKind::B,
        ParamKind::L,
    ]));
    o.restarts = 0;
    Ok(calibrate(&transfer(nominal, robot), data, &o)?.lm.cost)
}

/// One row of Table III: a criterion and its value at each parameter set.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CrossRow {
    /// The criterion's method.
    pub criterion: Method,
    /// Cost at the nominal `a, b, l`.
    pub cost_nominal: f64,
    /// Cost at the criterion's own minimum.
    pub cost_own: f64,
    /// % of the way from nominal to own minimum, per parameter set.
    pub percent: Vec<f64>,
}

/// Table III over `runs` (method, its calibrated robot, its data).
pub fn cross_evaluate(
    nominal: &Robot,
    runs: &[(Method, Robot, &Dataset)],
    base: &CalibrationOptions,
) -> Result<Vec<CrossRow>, CalibError> {
    runs.iter()
        .map(|(crit, own, data)| {
            let mut o = base.clone();
            o.method = crit.spec();
            let c0 = criterion_cost(nominal, nominal, data, &o)?;
            let cown = criterion_cost(nominal, own, data, &o)?;
            let percent = runs
                .iter()
                .map(|(_, r, _)| {
                    Ok(100.0 * (c0 - criterion_cost(nominal, r, data, &o)?) / (c0 - cown))
                })
                .collect::<Result<Vec<f64>, CalibError>>()?;
            Ok(CrossRow {
                criterion: *crit,
                cost_nominal: c0,
                cost_own: cown,
                percent,
            })
        })
        .collect()
}
