//! Intervals a reader can trust: the 95 % Wilson score interval of a success rate, the 95 %
//! normal interval of a mean, and the three-way verdict of a claim held against them.

/// z of a two-sided 95 % normal interval (the 97.5 % quantile of the standard normal).
pub const Z95: f64 = 1.959_963_984_540_054;

/// A success rate with its 95 % Wilson score interval (Wilson 1927; the interval
/// recommended for small n by Brown, Cai & DasGupta 2001): k successes of n trials.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Rate {
    /// Successes.
    pub successes: usize,
    /// Trials.
    pub trials: usize,
    /// k / n (0 when n = 0).
    pub rate: f64,
    /// The interval's lower end.
    pub low: f64,
    /// The interval's upper end.
    pub high: f64,
}

impl Rate {
    /// k of n with its 95 % Wilson interval; n = 0 gives the uninformative [0, 1].
    pub fn wilson95(successes: usize, trials: usize) -> Rate {
        let (low, high) = wilson(successes, trials, Z95);
        Rate {
            successes,
            trials,
            rate: if trials == 0 {
                0.0
            } else {
                successes as f64 / trials as f64
            },
            low,
            high,
        }
    }

    /// `k/n = p % [lo–hi %]`, as the report and sweep print it.
    pub fn describe(&self) -> String {
        format!(
            "{}/{} = {:.0} % (95 % CI {:.0}–{:.0} %)",
            self.successes,
            self.trials,
            100.0 * self.rate,
            100.0 * self.low,
            100.0 * self.high
        )
    }
}

/// The Wilson score interval of k successes in n trials at normal quantile z:
/// (p + z²/2n ± z·√(p(1−p)/n + z²/4n²)) / (1 + z²/n).
pub fn wilson(successes: usize, trials: usize, z: f64) -> (f64, f64) {
    if trials == 0 {
        return (0.0, 1.0);
    }
    let n = trials as f64;
    let p = successes.min(trials) as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// The 95 % normal interval of a mean from n values with sample standard deviation sd
/// (mean ± z·sd/√n); `None` for fewer than two values (no spread is known).
pub fn mean_interval95(mean: f64, sd: f64, n: usize) -> Option<(f64, f64)> {
    if n < 2 || !mean.is_finite() || !sd.is_finite() {
        return None;
    }
    let half = Z95 * sd / (n as f64).sqrt();
    Some((mean - half, mean + half))
}

/// A claim held against a measurement with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// The whole interval is on the claim's side of its threshold.
    Agrees,
    /// The whole interval is on the other side.
    Disagrees,
    /// The interval straddles the threshold: these trials cannot tell (n trials).
    Undecided {
        /// The trials the measurement rests on.
        n: usize,
    },
}

impl Verdict {
    /// A plain yes/no (a count claim, such as "no overload", has no interval).
    pub fn of(ok: bool) -> Verdict {
        if ok {
            Verdict::Agrees
        } else {
            Verdict::Disagrees
        }
    }

    /// The claim "the value is below `threshold`", held against an interval of it.
    pub fn below(interval: (f64, f64), threshold: f64, n: usize) -> Verdict {
        if interval.1 < threshold {
            Verdict::Agrees
        } else if interval.0 >= threshold {
            Verdict::Disagrees
        } else {
            Verdict::Undecided { n }
        }
    }

    /// The claim "the value lies within [lo, hi]", held against an interval of it.
    pub fn within(interval: (f64, f64), lo: f64, hi: f64, n: usize) -> Verdict {
        if interval.0 >= lo && interval.1 <= hi {
            Verdict::Agrees
        } else if interval.1 < lo || interval.0 > hi {
            Verdict::Disagrees
        } else {
            Verdict::Undecided { n }
        }
    }

    /// The claim "the value equals `value`", held against an interval of it: agrees when
    /// the interval contains it.
    pub fn contains(interval: (f64, f64), value: f64) -> Verdict {
        Verdict::of(interval.0 <= value && value <= interval.1)
    }

    /// The word the terminal, the report and the JSON print.
    pub fn word(&self) -> String {
        match self {
            Verdict::Agrees => "agrees".into(),
            Verdict::Disagrees => "DISAGREES".into(),
            Verdict::Undecided { n } => format!("undecided (n = {n})"),
        }
    }
}

/// `mean ± sd` with `digits` decimals, or the mean alone where one value gives no spread.
pub fn mean_pm(mean: f64, sd: f64, n: usize, digits: usize) -> String {
    if n < 2 {
        crate::plot::fixed(mean, digits)
    } else {
        format!(
            "{} ± {}",
            crate::plot::fixed(mean, digits),
            crate::plot::fixed(sd, digits)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: (f64, f64), b: (f64, f64)) -> bool {
        (a.0 - b.0).abs() < 5e-5 && (a.1 - b.1).abs() < 5e-5
    }

    #[test]
    fn no_minus_sign_on_zero() {
        use crate::plot::fixed;
        assert_eq!(fixed(-0.000001, 5), "0.00000");
        assert_eq!(fixed(-0.0, 3), "0.000");
        assert_eq!(fixed(-0.0006, 3), "-0.001");
        assert_eq!(mean_pm(-0.00001, 0.0, 3, 3), "0.000 ± 0.000");
    }

    #[test]
    fn wilson_intervals_worked_by_hand() {
        // 5 of 10: p = 0.5, z²/n = 0.384146; centre (0.5 + 0.192073)/1.384146 = 0.5;
        // half 1.959964/1.384146·√(0.025 + 0.009604) = 1.416012·0.186020 = 0.263406.
        assert!(close(wilson(5, 10, Z95), (0.236594, 0.763406)));
        // 20 of 20: centre 1.096037/1.192073 = 0.919437, half 1.644168·√(3.841459/1600)
        // = 1.644168·0.048999 = 0.080563: [0.838874, 1].
        assert!(close(wilson(20, 20, Z95), (0.838874, 1.0)));
        // 0 of 10: [0, 2·0.192073/1.384146 = 0.277533].
        assert!(close(wilson(0, 10, Z95), (0.0, 0.277533)));
        // 1 of 1: centre 2.920732/4.841459 = 0.603273, half 1.959964/4.841459·√(0.960365)
        // = 0.404829·0.979982 = 0.396726: [0.206547, 1].
        assert!(close(wilson(1, 1, Z95), (0.206547, 1.0)));
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
        let r = Rate::wilson95(11, 20);
        assert_eq!((r.successes, r.trials), (11, 20));
        assert!((r.rate - 0.55).abs() < 1e-12);
        // 11 of 20: centre (0.55 + 0.096037)/1.192073 = 0.541944; half
        // 1.644168·√(0.012375 + 0.0024009) = 1.644168·0.121556 = 0.199859.
        assert!(close((r.low, r.high), (0.342085, 0.741802)));
        assert_eq!(r.describe(), "11/20 = 55 % (95 % CI 34–74 %)");
    }

    #[test]
    fn verdicts_straddle_and_decide() {
        // 2 of 20 fail mostly: [0.027866, 0.301029] < 0.5.
        assert_eq!(Verdict::below(wilson(2, 20, Z95), 0.5, 20), Verdict::Agrees);
        // 9 of 20: [0.258, 0.658] straddles 0.5.
        assert_eq!(
            Verdict::below(wilson(9, 20, Z95), 0.5, 20),
            Verdict::Undecided { n: 20 }
        );
        assert_eq!(
            Verdict::below(wilson(18, 20, Z95), 0.5, 20),
            Verdict::Disagrees
        );
        assert_eq!(
            Verdict::within((0.04, 0.06), 0.035, 0.065, 10),
            Verdict::Agrees
        );
        assert_eq!(
            Verdict::within((0.03, 0.06), 0.035, 0.065, 10),
            Verdict::Undecided { n: 10 }
        );
        assert_eq!(
            Verdict::within((0.07, 0.08), 0.035, 0.065, 10),
            Verdict::Disagrees
        );
        assert_eq!(
            Verdict::contains(wilson(20, 20, Z95), 0.55),
            Verdict::Disagrees
        );
        assert_eq!(
            Verdict::contains(wilson(11, 20, Z95), 0.55),
            Verdict::Agrees
        );
        assert_eq!(Verdict::Undecided { n: 7 }.word(), "undecided (n = 7)");
    }

    #[test]
    fn one_value_prints_no_spread() {
        assert_eq!(mean_pm(0.25, 0.0, 1, 3), "0.250");
        assert_eq!(mean_pm(0.25, 0.01, 3, 3), "0.250 ± 0.010");
        assert_eq!(mean_interval95(1.0, 0.5, 1), None);
        // 1 ± 1.959964·0.5/2.
        let (lo, hi) = mean_interval95(1.0, 0.5, 4).unwrap();
        assert!((lo - 0.510009).abs() < 1e-6 && (hi - 1.489991).abs() < 1e-6);
    }
}
