//! What one parameter set of an ensemble gives: per controller its success rate, travel,
//! load, overloads, speed and angle error; the statistics a recording of the robot would
//! show; and whether each of the paper's eight claims holds, by the claim's own condition on
//! the set's trials.

use crate::control::Mode;
use crate::sim::trial::TrialResult;

/// The paper's claims as conditions on one set's trials (the report's claims, each by its
/// own condition: an ensemble asks how often a claim holds, not whether one set's trials
/// decide it).
pub const CLAIMS: [(&str, &str); 8] = [
    (
        "claim_hybrid_every_trial",
        "hybrid control reaches the end in every trial, both ways",
    ),
    (
        "claim_hybrid_no_overload",
        "hybrid control never overloads a motor",
    ),
    (
        "claim_hybrid_lowest_load",
        "hybrid control has the lowest mean motor load",
    ),
    (
        "claim_hybrid_tightest_load",
        "hybrid control has the smallest spread of motor load across trials",
    ),
    (
        "claim_hybrid_speed",
        "hybrid control climbs at 0.035–0.065 m/s (the mean of its successes)",
    ),
    (
        "claim_impedance_some",
        "impedance control succeeds in some trials but not all",
    ),
    (
        "claim_admittance_overloads",
        "admittance control fails mostly (under half succeed), most failures by overload",
    ),
    (
        "claim_position_jams",
        "position control hardly moves (under half succeed)",
    ),
];

/// Per controller, the outcomes' names without the controller (`hybrid_success`).
const PER_CONTROLLER: [&str; 7] = [
    "success",
    "travel",
    "load_nm",
    "overload",
    "speed_mps",
    "angle_error_rad",
    "joints_angle_error_rad",
];

/// The outcomes' names for `controllers`, in the columns' order: per controller (see
/// `PER_CONTROLLER`), then the hybrid's chatter, then the claims (with all four
/// controllers) and `claims_all`.
pub fn names(controllers: &[Mode]) -> Vec<String> {
    let mut v = Vec::new();
    for c in controllers {
        for o in PER_CONTROLLER {
            v.push(format!("{}_{o}", c.name()));
        }
    }
    if controllers.contains(&Mode::Hybrid) {
        v.push("hybrid_chatter_nm".into());
    }
    if has_all(controllers) {
        v.extend(CLAIMS.iter().map(|(n, _)| n.to_string()));
        v.push("claims_all".into());
    }
    v
}

fn has_all(controllers: &[Mode]) -> bool {
    Mode::ALL.iter().all(|m| controllers.contains(m))
}

/// Statistics of one controller's trials in a set.
struct Group {
    n: usize,
    successes: usize,
    overloads: usize,
    travel: f64,
    load: f64,
    load_sd: f64,
    speed: f64,
    success_speed: Option<f64>,
    angle_error: f64,
    joints_angle_error: f64,
    chatter: f64,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn group(results: &[&TrialResult]) -> Group {
    let load = mean(results.iter().map(|r| r.mean_load_nm));
    let load_sd = if results.len() > 1 {
        (results
            .iter()
            .map(|r| (r.mean_load_nm - load).powi(2))
            .sum::<f64>()
            / (results.len() - 1) as f64)
            .sqrt()
    } else {
        0.0
    };
    let succ: Vec<f64> = results
        .iter()
        .filter(|r| r.reached_end)
        .map(|r| r.mean_velocity_mps.unwrap_or(0.0))
        .collect();
    Group {
        n: results.len(),
        successes: succ.len(),
        overloads: results
            .iter()
            .filter(|r| r.end_reason == "overload")
            .count(),
        travel: mean(
            results
                .iter()
                .map(|r| r.travel_m / r.course_travel_m.max(1e-9)),
        ),
        load,
        load_sd,
        speed: mean(results.iter().map(|r| r.mean_velocity_mps.unwrap_or(0.0))),
        success_speed: (!succ.is_empty()).then(|| mean(succ.iter().copied())),
        angle_error: mean(results.iter().map(|r| r.angle_error_rms_rad)),
        joints_angle_error: mean(results.iter().map(|r| r.joints_angle_error_rms_rad)),
        chatter: mean(results.iter().map(|r| r.chatter_rms_nm)),
    }
}

/// One set's outcomes, in the order of [`names`], from its trials' results.
pub fn of(controllers: &[Mode], results: &[TrialResult]) -> Vec<f64> {
    let groups: Vec<Group> = controllers
        .iter()
        .map(|c| {
            let rs: Vec<&TrialResult> = results
                .iter()
                .filter(|r| r.controller == c.name())
                .collect();
            group(&rs)
        })
        .collect();
    let mut v = Vec::new();
    for g in &groups {
        let n = g.n.max(1) as f64;
        v.extend([
            g.successes as f64 / n,
            g.travel,
            g.load,
            g.overloads as f64 / n,
            g.speed,
            g.angle_error,
            g.joints_angle_error,
        ]);
    }
    let of_mode = |m: Mode| controllers.iter().position(|c| *c == m).map(|i| &groups[i]);
    if let Some(h) = of_mode(Mode::Hybrid) {
        v.push(h.chatter);
    }
    if has_all(controllers) {
        let h = of_mode(Mode::Hybrid).expect("every controller");
        let i = of_mode(Mode::Impedance).expect("every controller");
        let a = of_mode(Mode::Admittance).expect("every controller");
        let p = of_mode(Mode::Position).expect("every controller");
        let others = [i, a, p];
        let holds = [
            h.successes == h.n,
            h.overloads == 0,
            others.iter().all(|o| h.load < o.load),
            others.iter().all(|o| h.load_sd < o.load_sd),
            h.success_speed
                .is_some_and(|s| (0.035..=0.065).contains(&s)),
            i.successes > 0 && i.successes < i.n,
            2 * a.successes < a.n && 2 * a.overloads > a.n - a.successes,
            2 * p.successes < p.n,
        ];
        v.extend(holds.iter().map(|&b| f64::from(u8::from(b))));
        v.push(f64::from(u8::from(holds.iter().all(|&b| b))));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(c: &str, reached: bool, end: &str, load: f64, v: f64) -> TrialResult {
        let mut t: TrialResult = serde_json::from_value(serde_json::json!({
            "controller": c, "direction": "up", "seed": 0, "r": 0.8, "shape": "Woven",
            "reached_end": reached, "end_reason": end, "end_detail": end,
            "travel_m": if reached { 1.0 } else { 0.25 }, "course_travel_m": 1.0,
            "mean_velocity_mps": v, "noslip_velocity_mps": 0.06, "mean_load_nm": load,
            "load_std_nm": 0.1, "overloads": u32::from(end == "overload"),
            "chatter_sign_changes_per_s": 0.0, "chatter_rms_nm": 0.5,
            "velocity_jitter_radps": 0.0, "angle_error_rms_rad": 0.1,
            "joints_angle_error_rms_rad": 0.05, "max_penetration_m": 0.0,
            "max_joint_gap_m": 0.0, "sim_seconds": 10.0, "wall_seconds": 1.0,
            "physics_steps": 10, "bus": "Timed", "control_period_s": 0.01,
            "period_stretched": false, "reading_age_max_ms": 0.0, "goal_delay_ms": 0.0,
            "read_latency_ms": 0.0
        }))
        .unwrap();
        t.mean_velocity_mps = Some(v);
        t
    }

    /// A set as the paper saw it holds every claim; one overload of the hybrid breaks two.
    #[test]
    fn the_claims_by_hand() {
        let mut rs = vec![
            r("hybrid", true, "reached_end", 0.5, 0.05),
            r("hybrid", true, "reached_end", 0.52, 0.05),
            r("impedance", true, "reached_end", 0.8, 0.05),
            r("impedance", false, "overload", 1.0, 0.0),
            r("admittance", false, "overload", 1.0, 0.0),
            r("admittance", false, "overload", 1.2, 0.0),
            r("position", false, "overload", 1.2, 0.0),
            r("position", false, "overload", 1.5, 0.0),
        ];
        let modes = [
            Mode::Hybrid,
            Mode::Impedance,
            Mode::Admittance,
            Mode::Position,
        ];
        let names = names(&modes);
        let v = of(&modes, &rs);
        assert_eq!(names.len(), v.len());
        let get = |v: &[f64], n: &str| v[names.iter().position(|x| x == n).unwrap()];
        assert_eq!(get(&v, "claims_all"), 1.0, "{names:?} {v:?}");
        assert_eq!(get(&v, "hybrid_success"), 1.0);
        assert_eq!(get(&v, "impedance_overload"), 0.5);
        assert!((get(&v, "hybrid_load_nm") - 0.51).abs() < 1e-12);
        rs[1] = r("hybrid", false, "overload", 0.9, 0.0);
        let v = of(&modes, &rs);
        assert_eq!(get(&v, "claim_hybrid_every_trial"), 0.0);
        assert_eq!(get(&v, "claim_hybrid_no_overload"), 0.0);
        assert_eq!(get(&v, "claim_impedance_some"), 1.0);
        assert_eq!(get(&v, "claims_all"), 0.0);
    }
}
