//! Unit tests of `servo`.

use super::*;

const KT: f64 = 4.8 / (648.0 * 0.00269);
const R: f64 = 14.8 / 1.5;
const KE: f64 = 3.8197;

fn params() -> Xh430Params {
    Xh430Params {
        kp: 1.8,
        kd: 0.3,
        kp_position_mode: 25.0,
        kd_position_mode: 0.3,
        tau_max: 4.8,
        kt: KT,
        overload_fraction: 0.95,
        overload_time_s: 1.0,
        actuator: Actuator {
            armature_kgm2: 0.007,
            friction: GearFriction::coulomb_viscous(0.006, 0.012),
            electrics: Electrics {
                supply_voltage_v: 15.0,
                resistance_ohm: R,
                back_emf_v_s_per_rad: KE,
                pwm_limit: 1.0,
                current_limit_a: f64::INFINITY,
            },
        },
        ideal: false,
        kp_divisor: 128.0,
    }
}

/// Full PWM at stall at 15 V, k_t·V/R, N·m.
fn tau_pwm() -> f64 {
    KT * 15.0 / R
}

/// Back-EMF damping k_t·k_e/R, N·m·s/rad.
fn b_emf() -> f64 {
    KT * KE / R
}

fn enabled(mode: OperatingMode) -> Xh430 {
    let mut s = Xh430::new(params());
    s.set_mode(mode).unwrap();
    s.set_torque_enabled(true);
    s
}

#[test]
fn torque_off_applies_nothing() {
    let mut s = Xh430::new(params());
    s.set_goal(Goal {
        position: 3000,
        current: 648,
    });
    assert_eq!(s.update(0.0, 0.0, 0.001), 0.0);
    assert!(s.law().is_none());
}

#[test]
fn position_mode_pd_drives_pwm_with_back_emf() {
    let mut s = enabled(OperatingMode::Position);
    // 0.1 rad error: 25 × 0.1 = 2.5 N·m; minus kd·ω = 0.3 × 1 = 0.3 → 2.2 N·m of drive,
    // minus back-EMF k_t·k_e/R × 1 rad/s = 1.066 N·m.
    s.set_goal(Goal {
        position: units::rad_to_pulses(0.1),
        current: 0,
    });
    let target = units::pulses_to_rad(s.goal().position);
    let t = s.update(0.0, 1.0, 0.001);
    assert!((t - (25.0 * target - 0.3 - b_emf())).abs() < 1e-9);
    assert!((b_emf() - 1.0660).abs() < 1e-3);
    // The drive the physics gets: the spring, D gain plus back-EMF as damping, armature.
    let d = s.drive();
    assert_eq!((d.stiffness, d.damping), (25.0, 0.3 + b_emf()));
    assert_eq!(
        (d.armature_kgm2, d.velocity_before, d.constant_torque),
        (0.007, 1.0, 0.0)
    );
    // The goal current does not limit position mode: a 1 rad error saturates the duty,
    // at k_t·V/R = 4.19 N·m (15 V, 9.87 Ω), not at τ_max.
    s.set_goal(Goal {
        position: units::rad_to_pulses(1.0),
        current: 10,
    });
    let t = s.update(0.0, 0.0, 0.001);
    assert!((t - tau_pwm()).abs() < 1e-12 && (tau_pwm() - 4.1863).abs() < 1e-3);
    assert_eq!(s.drive().constant_torque, tau_pwm());
    assert_eq!(s.drive().stiffness, 0.0);
    assert_eq!(s.saturation(), 1.0);
}

#[test]
fn current_based_mode_saturates_in_voltage_at_speed() {
    let mut s = enabled(OperatingMode::CurrentBasedPosition);
    // A 4 N·m command (goal current at the limit, PD demand above it) needs
    // 4/k_t × R = 14.33 V at rest: held. At 1 rad/s back-EMF adds 3.82 V: beyond 15 V,
    // so the motor runs at full duty: τ = k_t·15/R − k_t·k_e/R × 1 = 3.12 N·m.
    s.set_goal(Goal {
        position: units::rad_to_pulses(3.0),
        current: units::torque_to_current_units(4.0, KT),
    });
    let limit = units::current_units_to_torque(s.goal().current, KT);
    let at_rest = s.update(0.0, 0.0, 0.001);
    assert!((at_rest - limit).abs() < 1e-12, "{at_rest} vs {limit}");
    assert_eq!(s.drive().constant_torque, limit);
    let moving = s.update(0.0, 1.0, 0.001);
    assert!((moving - (tau_pwm() - b_emf())).abs() < 1e-12, "{moving}");
    assert_eq!(s.saturation(), 1.0);
}

#[test]
fn torque_off_leaves_armature_and_friction() {
    let mut s = Xh430::new(params());
    s.set_load_torque(-0.5);
    assert_eq!(s.update(0.3, 2.0, 0.001), 0.0);
    let d = s.drive();
    assert_eq!((d.stiffness, d.damping, d.constant_torque), (0.0, 0.0, 0.0));
    assert_eq!(d.armature_kgm2, 0.007);
    // Coulomb 0.006 + viscous 0.012 × 2 rad/s: back-drivable through 0.03 N·m.
    assert!((d.friction_budget_nm - 0.030).abs() < 1e-12);
}

#[test]
fn current_based_mode_limited_by_goal_current_magnitude() {
    let mut s = enabled(OperatingMode::CurrentBasedPosition);
    // Goal current −100 units = 100 × 2.69 mA × kt = 0.7407 N·m limit, either sign.
    s.set_goal(Goal {
        position: units::rad_to_pulses(1.0),
        current: -100,
    });
    let limit = 100.0 * 0.00269 * (4.8 / (648.0 * 0.00269));
    assert!((s.update(0.0, 0.0, 0.001) - limit).abs() < 1e-9);
    assert!((s.update(2.0, 0.0, 0.001) + limit).abs() < 1e-9);
    // Below the limit: plain PD with the mode-5 gains, 1.8 × 0.1 = 0.18 N·m.
    s.set_goal(Goal {
        position: units::rad_to_pulses(0.1),
        current: 648,
    });
    let target = units::pulses_to_rad(s.goal().position);
    assert!((s.update(0.0, 0.0, 0.001) - 1.8 * target).abs() < 1e-9);
    // Goal current beyond the Current Limit is clamped to it.
    s.set_goal(Goal {
        position: 0,
        current: 5000,
    });
    assert_eq!(s.goal().current, 648);
}

#[test]
fn overload_latches_until_reboot() {
    let mut s = enabled(OperatingMode::Position);
    s.set_goal(Goal {
        position: units::rad_to_pulses(1.5),
        current: 0,
    });
    // At full duty for 1.0 s: still on (the limit is "longer than").
    for _ in 0..999 {
        assert_eq!(s.update(0.0, 0.0, 0.001), tau_pwm());
    }
    assert_eq!(s.hardware_error(), 0);
    // Just past it: off, bit 0x20, Alert.
    let mut t = tau_pwm();
    for _ in 0..3 {
        t = s.update(0.0, 0.0, 0.001);
    }
    assert_eq!(t, 0.0);
    assert_eq!(s.hardware_error(), HW_ERROR_OVERLOAD);
    assert!(s.alert());
    assert!(!s.torque_enabled());
    // Torque enable is refused while the error is latched.
    s.set_torque_enabled(true);
    assert!(!s.torque_enabled());
    assert_eq!(s.update(0.0, 0.0, 0.001), 0.0);
    // Reboot clears it; torque comes back off.
    s.reboot();
    assert_eq!(s.hardware_error(), 0);
    assert!(!s.torque_enabled());
    assert_eq!(s.mode(), OperatingMode::Position);
}

#[test]
fn a_brief_peak_is_not_an_overload() {
    let mut s = enabled(OperatingMode::Position);
    for i in 0..5000 {
        // Saturated for 0.9 s, then relieved for 0.1 s, repeatedly.
        let target = if i % 1000 < 900 { 1.5 } else { 0.0 };
        s.set_goal(Goal {
            position: units::rad_to_pulses(target),
            current: 0,
        });
        s.update(0.0, 0.0, 0.001);
    }
    assert_eq!(s.hardware_error(), 0);
}

#[test]
fn present_is_quantized_in_servo_units() {
    let mut s = enabled(OperatingMode::Position);
    s.set_goal(Goal {
        position: units::rad_to_pulses(0.2),
        current: 0,
    });
    s.update(0.1, 0.0, 0.001);
    let p = s.present(0.1, 1.0, 0.0, 0.0);
    assert_eq!(p.position, 2048 + 65); // 0.1 rad = 65.19 pulses
    assert_eq!(p.velocity, 42); // 1 rad/s = 9.549 rpm = 41.7 units
    assert_eq!(
        p.current,
        units::torque_to_current_units(s.torque_nm(), s.params.kt)
    );
}

#[test]
fn duty_is_the_windings_voltage_over_the_supplys() {
    // Saturated at stall: full duty. A 0.01 rad goal (7 pulses, 0.010738 rad) at kp 25
    // and rest: 0.2685 N·m, so 0.2685·R/k_t = 0.962 V of 15 V = 0.0641. Torque off: 0.
    let mut s = enabled(OperatingMode::Position);
    let goal = |s: &mut Xh430, rad: f64| {
        s.set_goal(Goal {
            position: units::rad_to_pulses(rad),
            current: 0,
        })
    };
    goal(&mut s, 1.0);
    s.update(0.0, 0.0, 0.001);
    assert!((s.duty() - 1.0).abs() < 1e-9, "{}", s.duty());
    // The goal register holds whole pulses: 0.01 rad is 7 pulses, 0.010738 rad.
    goal(&mut s, 0.01);
    let e = units::pulses_to_rad(units::rad_to_pulses(0.01));
    s.update(0.0, 0.0, 0.001);
    let want = 25.0 * e * R / KT / 15.0;
    assert!((s.duty() - want).abs() < 1e-9, "{} vs {want}", s.duty());
    assert!((want - 0.0641).abs() < 1e-3, "{want}");
    s.set_torque_enabled(false);
    s.update(0.0, 1.0, 0.001);
    assert_eq!(s.duty(), 0.0);
}

#[test]
fn mode_change_needs_torque_off_and_resets_goal_current() {
    let mut s = enabled(OperatingMode::Position);
    assert!(s.set_mode(OperatingMode::CurrentBasedPosition).is_err());
    s.set_torque_enabled(false);
    s.set_goal(Goal {
        position: 2048,
        current: 5,
    });
    s.set_mode(OperatingMode::CurrentBasedPosition).unwrap();
    assert_eq!(s.goal().current, 648);
}
