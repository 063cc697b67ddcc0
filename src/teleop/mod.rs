//! Teleoperation actions and their keyboard and gamepad mapping: one table, shown in the
//! viewer's help overlay and the README, so an operator learns it once.

/// What an operator can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Action {
    ToggleWave,
    Up,
    Down,
    Faster,
    Slower,
    RUp,
    RDown,
    CycleMode,
    Reset,
    Pause,
    Step,
    SlowMotion,
    ToggleOverlays,
    Screenshot,
    Help,
    FollowHead,
    SideView,
}

/// Each action, its keyboard key, its gamepad button (Xbox / PlayStation names) and what it
/// does.
pub const MAPPING: [(Action, &str, &str, &str); 17] = [
    (
        Action::ToggleWave,
        "Space",
        "Start / Options",
        "start or stop the wave",
    ),
    (Action::Up, "Up arrow", "D-pad up", "travel up the rack"),
    (
        Action::Down,
        "Down arrow",
        "D-pad down",
        "travel down the rack",
    ),
    (Action::Faster, "= / +", "D-pad right", "wave speed +10 %"),
    (Action::Slower, "-", "D-pad left", "wave speed −10 %"),
    (Action::RUp, "]", "RB / R1", "ratio r + 0.1 (hybrid)"),
    (Action::RDown, "[", "LB / L1", "ratio r − 0.1 (hybrid)"),
    (
        Action::CycleMode,
        "M",
        "Y / Triangle",
        "next controller mode",
    ),
    (Action::Reset, "R", "Back / Share", "reset the trial"),
    (
        Action::Pause,
        "P",
        "B / Circle",
        "pause or resume the simulation",
    ),
    (
        Action::Step,
        "N",
        "X / Square",
        "one physics step (while paused)",
    ),
    (
        Action::SlowMotion,
        "T",
        "A / Cross",
        "slow motion (¼ speed) on or off",
    ),
    (
        Action::ToggleOverlays,
        "O",
        "RT / R2",
        "contacts, torque heat map, backbone",
    ),
    (Action::Screenshot, "F12", "LT / L2", "save a screenshot"),
    (Action::Help, "H", "Guide / PS", "show or hide this help"),
    (
        Action::FollowHead,
        "F",
        "R3 (right stick press)",
        "camera follows the head",
    ),
    (
        Action::SideView,
        "V",
        "L3 (left stick press)",
        "fixed side view along the pipes",
    ),
];

/// The help text: one line per action.
pub fn help_text() -> String {
    let mut s = String::from("key            gamepad                 action\n");
    for (_, key, pad, what) in MAPPING {
        s += &format!("{key:<14} {pad:<23} {what}\n");
    }
    s
}

/// Wave speed after `Faster`/`Slower`: ±10 %, within 0.1–3× the scene's.
pub fn adjust_speed(speed: f64, faster: bool) -> f64 {
    let s = if faster { speed * 1.1 } else { speed / 1.1 };
    s.clamp(0.1, 3.0)
}

/// r after `RUp`/`RDown`: ±0.1 within [0, 1], rounded to tenths.
pub fn adjust_r(r: f64, up: bool) -> f64 {
    let r = if up { r + 0.1 } else { r - 0.1 };
    (r.clamp(0.0, 1.0) * 10.0).round() / 10.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_action_once_and_distinct_keys() {
        let mut keys: Vec<&str> = MAPPING.iter().map(|m| m.1).collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), MAPPING.len());
        let mut pads: Vec<&str> = MAPPING.iter().map(|m| m.2).collect();
        pads.sort();
        pads.dedup();
        assert_eq!(pads.len(), MAPPING.len());
        assert_eq!(help_text().lines().count(), MAPPING.len() + 1);
    }

    #[test]
    fn speed_and_r_steps() {
        assert!((adjust_speed(1.0, true) - 1.1).abs() < 1e-12);
        assert_eq!(adjust_speed(3.0, true), 3.0);
        assert_eq!(adjust_r(0.8, true), 0.9);
        assert_eq!(adjust_r(1.0, true), 1.0);
        assert_eq!(adjust_r(0.05, false), 0.0);
    }
}
