//! The start system: a generic complex geometry (base points, platform
//! points, squared lengths, in the homotopy's units) and its 40 roots in
//! the chart `c·z = 1`, solved once and stored in `start_system.rs`.
//!
//! The roots were made by the generator below: the 40 real postures of
//! Dietmaier's platform, found by many-start Newton, followed by the
//! homotopy to the generic geometry. Regenerate with
//! `HEXCAL_WRITE_START=1 cargo test --release --lib assembly::start::generate -- --ignored`.

use super::params::Params;
use super::study::{C, Z};

mod data {
    include!("start_system.rs");
}

/// A stored complex number.
fn c(x: (f64, f64)) -> C {
    C::new(x.0, x.1)
}

/// The start geometry.
pub(crate) fn params() -> Params {
    Params {
        base: data::BASE.map(|p| p.map(c)),
        platform: data::PLATFORM.map(|p| p.map(c)),
        len2: data::LEN2.map(c),
    }
}

/// The chart `c` of the start roots.
#[cfg(test)]
pub(crate) fn chart() -> Z {
    data::CHART.map(c)
}

/// The 40 start roots.
pub(crate) fn roots() -> [Z; 40] {
    data::ROOTS.map(|z| z.map(c))
}

/// A generic complex geometry and its 40 roots, each scaled to unit
/// length (any chart).
#[derive(Clone, Debug)]
pub(crate) struct StartSystem {
    /// The geometry.
    pub params: Params,
    /// Its roots.
    pub roots: [Z; 40],
}

/// Seeds of the further start systems.
const FURTHER_SEEDS: [u64; 2] = [7, 11];

/// The stored start system, then further ones derived from it once per
/// process (each a random complex geometry, its roots followed there from
/// the stored ones, kept only when all 40 arrive and pass the alpha test
/// as distinct roots).
pub(crate) fn systems() -> &'static [StartSystem] {
    static SYSTEMS: std::sync::OnceLock<Vec<StartSystem>> = std::sync::OnceLock::new();
    SYSTEMS.get_or_init(|| {
        let stored = StartSystem {
            params: params(),
            roots: roots(),
        };
        let further = FURTHER_SEEDS
            .iter()
            .filter_map(|&seed| derived(&stored, seed));
        std::iter::once(stored.clone()).chain(further).collect()
    })
}

/// A random complex geometry of seed `seed`.
fn random_params(seed: u64) -> Params {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut c = || C::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
    Params {
        base: std::array::from_fn(|_| std::array::from_fn(|_| c())),
        platform: std::array::from_fn(|_| std::array::from_fn(|_| c())),
        len2: std::array::from_fn(|_| c()),
    }
}

/// The start system at the random geometry of `seed`, followed from `from`.
fn derived(from: &StartSystem, seed: u64) -> Option<StartSystem> {
    use super::certify::{alpha_test, polish};
    use super::homotopy::{norm, Homotopy};
    use super::track::{track, Outcome};
    let target = random_params(seed);
    let h = Homotopy::new(
        &from.params.quadrics(),
        &from.params.midpoint(&target).quadrics(),
        &target.quadrics(),
    );
    let fixed = Homotopy::fixed(&target.quadrics());
    let mut roots = Vec::with_capacity(40);
    for z in &from.roots {
        let end = track(&h, z);
        if end.outcome != Outcome::Reached {
            return None;
        }
        let chart = end.z.map(|x| x.conj());
        let z = polish(&fixed, &chart, end.z);
        let certified = alpha_test(&fixed, &target.quadrics(), &chart, &z)?;
        roots.push(certified);
    }
    if !super::all_distinct(&roots) {
        return None;
    }
    let roots: Vec<Z> = roots.iter().map(|c| c.z.map(|x| x / norm(&c.z))).collect();
    Some(StartSystem {
        params: target,
        roots: roots.try_into().ok()?,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::super::certify::{alpha_test, polish};
    use super::super::dietmaier;
    use super::super::homotopy::Homotopy;
    use super::super::params::Normalised;
    use super::super::reference::many_start;
    use super::super::study::{dot, from_pose, C, Z};
    use super::super::track::{track, Outcome};
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Every start system has its 40 roots.
    #[test]
    fn every_start_system_is_complete() {
        assert_eq!(systems().len(), 1 + FURTHER_SEEDS.len());
    }

    /// The stored roots are 40 distinct regular roots of the stored start
    /// system (alpha test), which has no more: a generic 6-6 geometry has
    /// 40 (Raghavan 1993; Wampler 1996).
    #[test]
    fn the_start_roots_are_forty_distinct_certified_roots() {
        let p = params();
        let h = Homotopy::fixed(&p.quadrics());
        let certified: Vec<_> = roots()
            .iter()
            .map(|z| alpha_test(&h, &p.quadrics(), &chart(), z).expect("certified"))
            .collect();
        for (i, a) in certified.iter().enumerate() {
            for b in &certified[i + 1..] {
                let d: f64 = (0..8)
                    .map(|k| (a.z[k] - b.z[k]).norm_sqr())
                    .sum::<f64>()
                    .sqrt();
                assert!(d > a.radius + b.radius);
            }
        }
    }

    fn text(x: C) -> String {
        format!("({:?}, {:?})", x.re, x.im)
    }

    /// Writes `start_system.rs` (with `HEXCAL_WRITE_START=1`): Dietmaier's
    /// 40 real postures by many-start Newton, tracked to a random complex
    /// geometry (seed 2026).
    #[test]
    #[ignore = "generator of start_system.rs"]
    fn generate() {
        let (model, lengths) = dietmaier();
        let found = many_start(&model, &lengths, 200_000, 2.0, 1);
        assert_eq!(found.len(), 40, "Dietmaier's real postures found");
        let norm = Normalised::new(&model.base, &model.platform, &lengths).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
        let chart: Z = std::array::from_fn(|_| {
            C::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
        });
        let target = random_params(2027);
        let h = Homotopy::new(
            &norm.params.quadrics(),
            &norm.params.midpoint(&target).quadrics(),
            &target.quadrics(),
        );
        let fixed = Homotopy::fixed(&target.quadrics());
        let mut roots = Vec::new();
        for pose in &found {
            let t = (pose.p + pose.r * norm.platform_centre - norm.base_centre) / norm.unit;
            let z = from_pose(&pose.r, &t);
            let k = dot(&chart, &z);
            let end = track(&h, &z.map(|x| x / k));
            assert_eq!(end.outcome, Outcome::Reached);
            let k = dot(&chart, &end.z);
            let z = polish(&fixed, &chart, end.z.map(|x| x / k));
            alpha_test(&fixed, &target.quadrics(), &chart, &z).expect("a regular root");
            roots.push(z);
        }
        let mut out = String::from(
            "// Generated by `HEXCAL_WRITE_START=1 cargo test --release --lib \
             assembly::start::generate -- --ignored`; see start.rs.\n",
        );
        let list3 = |p: &[[C; 3]; 6]| {
            p.iter()
                .map(|v| format!("    [{}],\n", v.map(text).join(", ")))
                .collect::<String>()
        };
        out += &format!(
            "pub(super) const BASE: [[(f64, f64); 3]; 6] = [\n{}];\n",
            list3(&target.base)
        );
        out += &format!(
            "pub(super) const PLATFORM: [[(f64, f64); 3]; 6] = [\n{}];\n",
            list3(&target.platform)
        );
        out += &format!(
            "pub(super) const LEN2: [(f64, f64); 6] = [{}];\n",
            target.len2.map(text).join(", ")
        );
        out += &format!(
            "#[cfg(test)]\npub(super) const CHART: [(f64, f64); 8] = [{}];\n",
            chart.map(text).join(", ")
        );
        out += "pub(super) const ROOTS: [[(f64, f64); 8]; 40] = [\n";
        for z in &roots {
            out += &format!("    [{}],\n", z.map(text).join(", "));
        }
        out += "];\n";
        if std::env::var("HEXCAL_WRITE_START").is_ok() {
            let path = concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/src/kinematics/assembly/start_system.rs"
            );
            std::fs::write(path, out).unwrap();
        }
    }
}
