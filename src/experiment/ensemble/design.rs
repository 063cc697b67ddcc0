//! The ensemble's designs: where in the unit hypercube each parameter set lies, and how a
//! unit coordinate becomes a field's value.
//!
//! - **Morris** (Morris 1991; the trajectories as SALib's `morris.sample` builds them, the
//!   classic one-at-a-time walk): `r` trajectories of k + 1 points on a grid of `p` levels
//!   {0, 1/(p−1), …, 1}; each trajectory starts at a random grid point that a step of
//!   Δ = p / (2(p − 1)) can leave in some direction, then moves every factor once, in a
//!   random order, by +Δ or −Δ (whichever stays in [0, 1]).
//! - **Saltelli** (Saltelli et al. 2010, without second order): N base rows of two
//!   independent uniform matrices A and B; for each base row j the block A_j, AB_j^1 …
//!   AB_j^k (A_j with factor i from B_j), B_j — N (k + 2) rows, in the order SALib's
//!   `sobol.analyze` reads them.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How a factor's unit coordinate u ∈ [0, 1] becomes its value.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Dist {
    /// Uniform on [lo, hi].
    Uniform(f64, f64),
    /// Log-uniform on [lo, hi] (0 < lo < hi): uniform in ln.
    LogUniform(f64, f64),
    /// A normal of `mean` and `sd` truncated to [lo, hi] (its quantile function on
    /// [Φ(lo), Φ(hi)]).
    Normal {
        /// The mean.
        mean: f64,
        /// The standard deviation.
        sd: f64,
        /// The lowest value taken.
        lo: f64,
        /// The highest value taken.
        hi: f64,
    },
    /// One of these values (as a scene field takes it: `Woven`, `Paper`), each with
    /// probability 1/n.
    Choice(Vec<String>),
}

impl Dist {
    /// Why the distribution means nothing, or `None`.
    pub fn refusal(&self) -> Option<String> {
        let ordered = |lo: f64, hi: f64| lo.is_finite() && hi.is_finite() && lo < hi;
        match self {
            Dist::Uniform(lo, hi) if !ordered(*lo, *hi) => {
                Some(format!("Uniform({lo}, {hi}): an empty or inverted range"))
            }
            Dist::LogUniform(lo, hi) if !ordered(*lo, *hi) => Some(format!(
                "LogUniform({lo}, {hi}): an empty or inverted range"
            )),
            Dist::LogUniform(lo, hi) if *lo <= 0.0 => Some(format!(
                "LogUniform({lo}, {hi}): a log-uniform range must lie above 0"
            )),
            Dist::Normal { mean, sd, lo, hi } => {
                if !ordered(*lo, *hi) {
                    Some(format!(
                        "Normal: lo {lo} to hi {hi} is an empty or inverted range"
                    ))
                } else if !(sd.is_finite() && *sd > 0.0 && mean.is_finite()) {
                    Some(format!("Normal: mean {mean}, sd {sd}: sd must be above 0"))
                } else {
                    None
                }
            }
            Dist::Choice(v) if v.len() < 2 => Some("Choice: needs at least two values".to_string()),
            _ => None,
        }
    }

    /// The value at unit coordinate `u` (clamped to [0, 1]), as `--set` takes it.
    pub fn value(&self, u: f64) -> String {
        let u = if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let number = |v: f64| format!("{}", (v * 1e12).round() / 1e12);
        match self {
            Dist::Uniform(lo, hi) => number(lo + u * (hi - lo)),
            Dist::LogUniform(lo, hi) => number((lo.ln() + u * (hi / lo).ln()).exp()),
            Dist::Normal { mean, sd, lo, hi } => {
                let (a, b) = (phi((lo - mean) / sd), phi((hi - mean) / sd));
                let p = (a + u * (b - a)).clamp(1e-15, 1.0 - 1e-15);
                number((mean + sd * phi_inv(p)).clamp(*lo, *hi))
            }
            Dist::Choice(v) => {
                let i = ((u * v.len() as f64) as usize).min(v.len() - 1);
                v[i].clone()
            }
        }
    }

    /// The values a test of the field tries before anything runs: both ends and the middle.
    pub fn probes(&self) -> Vec<String> {
        match self {
            Dist::Choice(v) => v.clone(),
            _ => [0.0, 0.5, 1.0].iter().map(|&u| self.value(u)).collect(),
        }
    }
}

/// The standard normal CDF Φ(x), by the complementary error function (Numerical Recipes'
/// Chebyshev fit `erfc`, |error| < 1.2e-7).
pub fn phi(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// The standard normal quantile Φ⁻¹(p), 0 < p < 1 (Acklam's rational approximation,
/// relative error below 1.2e-9).
pub fn phi_inv(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// A design's rows: each a point of the unit hypercube (one coordinate per factor).
pub type Rows = Vec<Vec<f64>>;

/// Morris' Δ for `levels` grid levels: p / (2(p − 1)).
pub fn morris_delta(levels: usize) -> f64 {
    levels as f64 / (2.0 * (levels as f64 - 1.0))
}

/// `trajectories` Morris trajectories over `k` factors on `levels` levels (see the module's
/// doc), `trajectories · (k + 1)` rows, seeded.
pub fn morris(k: usize, trajectories: usize, levels: usize, seed: u64) -> Rows {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let delta = morris_delta(levels);
    let step = 1.0 / (levels as f64 - 1.0);
    let mut rows = Vec::with_capacity(trajectories * (k + 1));
    for _ in 0..trajectories {
        // A start on the grid; each factor then steps up where it can, down where it must.
        let mut x: Vec<f64> = (0..k)
            .map(|_| rng.random_range(0..levels) as f64 * step)
            .collect();
        rows.push(x.clone());
        let mut order: Vec<usize> = (0..k).collect();
        for i in (1..k).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        for i in order {
            let up = x[i] + delta <= 1.0 + 1e-12;
            let down = x[i] - delta >= -1e-12;
            let go_up = match (up, down) {
                (true, true) => rng.random_bool(0.5),
                (true, false) => true,
                _ => false,
            };
            x[i] = if go_up { x[i] + delta } else { x[i] - delta };
            x[i] = (x[i] * (levels as f64 - 1.0)).round() / (levels as f64 - 1.0);
            rows.push(x.clone());
        }
    }
    rows
}

/// Saltelli's design without second order over `k` factors from `n` base rows (see the
/// module's doc): `n · (k + 2)` rows, seeded.
pub fn saltelli(k: usize, n: usize, seed: u64) -> Rows {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut rows = Vec::with_capacity(n * (k + 2));
    for _ in 0..n {
        let a: Vec<f64> = (0..k).map(|_| rng.random::<f64>()).collect();
        let b: Vec<f64> = (0..k).map(|_| rng.random::<f64>()).collect();
        rows.push(a.clone());
        for i in 0..k {
            let mut ab = a.clone();
            ab[i] = b[i];
            rows.push(ab);
        }
        rows.push(b);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normal_by_its_known_quantiles() {
        // Φ⁻¹(0.975) = 1.959964, Φ⁻¹(0.5) = 0, Φ⁻¹(0.001) = −3.090232 (tables).
        assert!((phi_inv(0.975) - 1.959_964).abs() < 1e-6);
        assert!(phi_inv(0.5).abs() < 1e-12);
        assert!((phi_inv(0.001) + 3.090_232).abs() < 1e-6);
        assert!((phi(1.959_964) - 0.975).abs() < 1e-6);
        assert!((phi(0.0) - 0.5).abs() < 1e-7);
    }

    #[test]
    fn unit_coordinates_become_values() {
        assert_eq!(Dist::Uniform(0.3, 1.0).value(0.5), "0.65");
        // ln-midpoint of 1000 and 10000: 3162.28.
        let v: f64 = Dist::LogUniform(1000.0, 10000.0)
            .value(0.5)
            .parse()
            .unwrap();
        assert!((v - 3_162.277_660_168).abs() < 1e-6, "{v}");
        // A normal truncated symmetrically: its median is its mean.
        let n = Dist::Normal {
            mean: 5.0,
            sd: 1.0,
            lo: 3.0,
            hi: 7.0,
        };
        let m: f64 = n.value(0.5).parse().unwrap();
        assert!((m - 5.0).abs() < 1e-6, "{m}");
        assert_eq!(n.value(0.0), "3");
        let c = Dist::Choice(vec!["Woven".into(), "Paper".into()]);
        assert_eq!(
            (c.value(0.2).as_str(), c.value(1.0).as_str()),
            ("Woven", "Paper")
        );
        for bad in [
            Dist::Uniform(1.0, 1.0),
            Dist::Uniform(2.0, 1.0),
            Dist::LogUniform(0.0, 1.0),
            Dist::Choice(vec!["a".into()]),
        ] {
            assert!(bad.refusal().is_some(), "{bad:?}");
        }
    }

    #[test]
    fn morris_moves_one_factor_a_step_at_a_time() {
        let (k, r, p) = (5, 6, 4);
        let rows = morris(k, r, p, 3);
        assert_eq!(rows.len(), r * (k + 1));
        let delta = morris_delta(p);
        for t in rows.chunks(k + 1) {
            let mut moved = vec![false; k];
            for w in t.windows(2) {
                let changed: Vec<usize> = (0..k)
                    .filter(|&i| (w[1][i] - w[0][i]).abs() > 1e-12)
                    .collect();
                assert_eq!(changed.len(), 1, "{w:?}");
                assert!(((w[1][changed[0]] - w[0][changed[0]]).abs() - delta).abs() < 1e-12);
                moved[changed[0]] = true;
            }
            assert!(moved.iter().all(|&m| m));
            assert!(t.iter().flatten().all(|&u| (0.0..=1.0).contains(&u)));
        }
    }

    #[test]
    fn saltelli_blocks_as_salib_reads_them() {
        let (k, n) = (3, 4);
        let rows = saltelli(k, n, 1);
        assert_eq!(rows.len(), n * (k + 2));
        for b in rows.chunks(k + 2) {
            let (a, bb) = (&b[0], &b[k + 1]);
            for i in 0..k {
                for j in 0..k {
                    let want = if i == j { bb[j] } else { a[j] };
                    assert_eq!(b[1 + i][j], want);
                }
            }
        }
    }
}
