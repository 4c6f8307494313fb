//! The parameter homotopy `H(z, s) = F(z; p(s))` from the start geometry
//! (`s = 0`) to the target (`s = 1`) along the straight line of base
//! points, platform points and squared lengths, with the affine chart
//! `c·z = 1`. Row 0 is the Study quadric, rows 1..6 the legs, row 7 the
//! chart. Along the line a leg's `E` is quadratic in `s` and its `G`
//! linear, so each is stored by its coefficients.

use super::study::{dot, LegQuadric, C, Z, ZERO};

/// A 4x4 complex block.
type Block = [[C; 4]; 4];

/// One leg's quadric along the path: `E(s) = E0 + s E1 + s² E2`,
/// `G(s) = G0 + s G1`.
#[derive(Clone, Copy, Debug)]
struct LegPath {
    e: [Block; 3],
    g: [Block; 2],
}

/// The Study quadric and six leg quadrics, moving with `s`; with a chart
/// `c·z = 1` (given at each evaluation) a square system.
#[derive(Clone, Debug)]
pub(crate) struct Homotopy {
    legs: [LegPath; 6],
}

/// `a + k b` blockwise.
#[inline(always)]
fn axpy(a: &Block, k: f64, b: &Block) -> Block {
    std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] + b[i][j] * k))
}

impl Homotopy {
    /// The homotopy through the quadrics at `s = 0`, `1/2` and `1`.
    pub fn new(
        start: &[LegQuadric; 6],
        middle: &[LegQuadric; 6],
        target: &[LegQuadric; 6],
    ) -> Homotopy {
        let legs = std::array::from_fn(|i| {
            let (s, m, t) = (&start[i], &middle[i], &target[i]);
            // E(1) − E0 = E1 + E2, E(1/2) − E0 = E1/2 + E2/4.
            let a = axpy(&t.e, -1.0, &s.e);
            let b = axpy(&m.e, -1.0, &s.e);
            let e2 = axpy(&a.map(|r| r.map(|x| x * 2.0)), -4.0, &b);
            let e1 = axpy(&b.map(|r| r.map(|x| x * 4.0)), -1.0, &a);
            LegPath {
                e: [s.e, e1, e2],
                g: [s.g, axpy(&t.g, -1.0, &s.g)],
            }
        });
        Homotopy { legs }
    }

    /// A system that does not move: `F(z)` of `quadrics` at every `s`.
    pub fn fixed(quadrics: &[LegQuadric; 6]) -> Homotopy {
        Homotopy::new(quadrics, quadrics, quadrics)
    }

    /// The leg quadrics at `s`.
    #[cfg(test)]
    pub fn quadrics_at(&self, s: f64) -> [LegQuadric; 6] {
        let f = self.at(s);
        std::array::from_fn(|i| LegQuadric {
            e: f.e[i],
            g: f.g[i],
        })
    }

    /// The system frozen at `s`: each leg's `E`, `G` and their
    /// `s`-derivatives, computed once for every evaluation at that `s`.
    #[inline(always)]
    pub fn at(&self, s: f64) -> Frozen {
        let mut f = Frozen {
            e: [[[ZERO; 4]; 4]; 6],
            g: [[[ZERO; 4]; 4]; 6],
            de: [[[ZERO; 4]; 4]; 6],
            dg: [[[ZERO; 4]; 4]; 6],
        };
        for (i, l) in self.legs.iter().enumerate() {
            f.e[i] = axpy(&l.e[0], s, &axpy(&l.e[1], s, &l.e[2]));
            f.de[i] = axpy(&l.e[1], 2.0 * s, &l.e[2]);
            f.g[i] = axpy(&l.g[0], s, &l.g[1]);
            f.dg[i] = l.g[1];
        }
        f
    }

    /// `H(z, s)` in the chart `c·z = 1`, with `dH/dz` written into `jac`
    /// and `dH/ds` returned second.
    pub fn eval(&self, z: &Z, s: f64, chart: &Z, jac: &mut [[C; 8]; 8]) -> (Z, Z) {
        let at = self.at(s);
        let h = at.eval(z, chart, jac);
        (h, at.ds(z))
    }
}

/// The homotopy at one `s`.
#[derive(Clone, Debug)]
pub(crate) struct Frozen {
    e: [Block; 6],
    g: [Block; 6],
    de: [Block; 6],
    dg: [Block; 6],
}

impl Frozen {
    /// `H(z)` in the chart `c·z = 1`, with `dH/dz` written into `jac`.
    #[inline(always)]
    pub fn eval(&self, z: &Z, chart: &Z, jac: &mut [[C; 8]; 8]) -> Z {
        let (e, g) = split(z);
        let mut h = [ZERO; 8];
        h[0] = dot(&e, &g);
        jac[0] = [g[0], g[1], g[2], g[3], e[0], e[1], e[2], e[3]];
        for i in 0..6 {
            let (em, gm) = (&self.e[i], &self.g[i]);
            let row = &mut jac[i + 1];
            let mut f = ZERO;
            for k in 0..4 {
                let ee = em[k][0] * e[0] + em[k][1] * e[1] + em[k][2] * e[2] + em[k][3] * e[3];
                let gg = gm[k][0] * g[0] + gm[k][1] * g[1] + gm[k][2] * g[2] + gm[k][3] * g[3];
                let gte = gm[0][k] * e[0] + gm[1][k] * e[1] + gm[2][k] * e[2] + gm[3][k] * e[3];
                f += e[k] * (ee + gg) + g[k] * g[k] * 4.0;
                row[k] = ee * 2.0 + gg;
                row[4 + k] = gte + g[k] * 8.0;
            }
            h[i + 1] = f;
        }
        h[7] = dot(chart, z) - C::new(1.0, 0.0);
        jac[7] = *chart;
        h
    }

    /// `dH/ds` at `z`.
    #[inline(always)]
    pub fn ds(&self, z: &Z) -> Z {
        let (e, g) = split(z);
        let mut hs = [ZERO; 8];
        for i in 0..6 {
            let (dem, dgm) = (&self.de[i], &self.dg[i]);
            let mut fs = ZERO;
            for k in 0..4 {
                let mut row = ZERO;
                for j in 0..4 {
                    row += dem[k][j] * e[j] + dgm[k][j] * g[j];
                }
                fs += e[k] * row;
            }
            hs[i + 1] = fs;
        }
        hs
    }
}

/// `(e, g)` of a point.
#[inline(always)]
pub(crate) fn split(z: &Z) -> ([C; 4], [C; 4]) {
    ([z[0], z[1], z[2], z[3]], [z[4], z[5], z[6], z[7]])
}

/// `|z|`, the Hermitian norm.
#[inline(always)]
pub(crate) fn norm(z: &Z) -> f64 {
    z.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::super::params::Params;
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_params(rng: &mut impl Rng) -> Params {
        let mut c = || C::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        Params {
            base: std::array::from_fn(|_| [c(), c(), c()]),
            platform: std::array::from_fn(|_| [c(), c(), c()]),
            len2: std::array::from_fn(|_| c()),
        }
    }

    /// The analytic `dH/dz` and `dH/ds` equal central differences, and the
    /// homotopy passes through its three quadrics.
    #[test]
    fn derivatives_equal_finite_differences() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let (start, target) = (random_params(&mut rng), random_params(&mut rng));
        let (a, b, c) = (
            start.quadrics(),
            start.midpoint(&target).quadrics(),
            target.quadrics(),
        );
        let chart: Z = std::array::from_fn(|_| C::new(rng.random(), rng.random()));
        let h = Homotopy::new(&a, &b, &c);
        for (s, q) in [(0.0, &a), (0.5, &b), (1.0, &c)] {
            let at = h.quadrics_at(s);
            for i in 0..6 {
                for r in 0..4 {
                    for k in 0..4 {
                        assert!((at[i].e[r][k] - q[i].e[r][k]).norm() < 1e-14);
                        assert!((at[i].g[r][k] - q[i].g[r][k]).norm() < 1e-14);
                    }
                }
            }
        }
        let z: Z = std::array::from_fn(|_| C::new(rng.random(), rng.random()));
        let s = 0.37;
        let mut jac = [[ZERO; 8]; 8];
        let (h0, hs) = h.eval(&z, s, &chart, &mut jac);
        let mut scratch = [[ZERO; 8]; 8];
        let step = 1e-6;
        for col in 0..8 {
            let mut zp = z;
            let mut zm = z;
            zp[col] += step;
            zm[col] -= step;
            let (fp, _) = h.eval(&zp, s, &chart, &mut scratch);
            let (fm, _) = h.eval(&zm, s, &chart, &mut scratch);
            for row in 0..8 {
                let fd = (fp[row] - fm[row]) / (2.0 * step);
                assert!((fd - jac[row][col]).norm() < 1e-8, "{row} {col}");
            }
        }
        let (fp, _) = h.eval(&z, s + step, &chart, &mut scratch);
        let (fm, _) = h.eval(&z, s - step, &chart, &mut scratch);
        for row in 0..8 {
            let fd = (fp[row] - fm[row]) / (2.0 * step);
            assert!((fd - hs[row]).norm() < 1e-8, "{row}");
        }
        // The value equals the quadrics' own at s.
        let at = h.quadrics_at(s);
        for i in 0..6 {
            assert!((h0[i + 1] - at[i].value(&z)).norm() < 1e-13);
        }
    }
}
