//! Unit tests of `servo_joint`.

use super::*;
use crate::servo::GearFriction;

const H: f64 = 0.001;

fn drive(armature: f64, budget: f64) -> JointDrive {
    JointDrive {
        armature_kgm2: armature,
        friction_budget_nm: budget,
        ..JointDrive::FREE
    }
}

/// The paper's armature under a PD spring of `k` towards `target` and damping `b`.
fn pd(k: f64, target: f64, b: f64, budget: f64) -> JointDrive {
    JointDrive {
        stiffness: k,
        target_rad: target,
        damping: b,
        ..drive(0.007, budget)
    }
}

fn rotor() -> Rotor {
    Rotor {
        stiffness: 3000.0,
        ..Rotor::default()
    }
}

#[test]
fn the_rotor_starts_on_the_shaft_and_feels_the_gear() {
    // Torque off, no friction, I_a = 0.007, at 2 rad/s, the links pushing back with
    // 0.5 N·m: ω⁺ = (7·2 − 0.5)/7 = 1.928571…, θ⁺ = 0.3 + h·ω⁺; the gear row aims at
    // θ before the advance with c_g = 2·√(3000·0.007).
    let mut r = rotor();
    let (row, f) = r.advance(&drive(0.007, 0.0), (0.3, 2.0), 0.5, H);
    assert_eq!(f, 0.0);
    assert!((row.rate - 13.5 / 7.0).abs() < 1e-12, "{row:?}");
    assert!((row.target_rad - 0.3).abs() < 1e-12);
    assert!((r.angle - (0.3 + H * 13.5 / 7.0)).abs() < 1e-12);
    assert!((row.damping - 2.0 * (21.0_f64).sqrt()).abs() < 1e-12);
    assert_eq!(row.stiffness, 3000.0);
}

/// Backlash: inside the play the gear row passes nothing; beyond it the row aims at the
/// play's nearer edge; with none (the default) the row is the one without the model.
#[test]
fn backlash_is_a_dead_band_centred_on_the_rotor() {
    let lash = |b: f64| Rotor {
        backlash: b,
        ..rotor()
    };
    // The rotor placed at 0.3 (its first step), the output at 0.3 + 0.004: inside a
    // 0.01 rad play (±0.005).
    let mut r = lash(0.01);
    r.advance(&drive(0.007, 0.0), (0.3, 0.0), 0.0, H);
    let (row, _) = r.advance(&drive(0.007, 0.0), (0.304, 0.0), 0.0, H);
    assert_eq!((row.stiffness, row.damping), (0.0, 0.0), "{row:?}");
    // Beyond it, 0.008 above the rotor: the row pulls to θ + 0.005.
    let (row, _) = r.advance(&drive(0.007, 0.0), (r.angle + 0.008, 0.0), 0.0, H);
    assert_eq!(row.stiffness, 3000.0);
    assert!(
        (row.target_rad - (r.angle + 0.005)).abs() < 1e-12,
        "{row:?} {}",
        r.angle
    );
    // And below it: θ − 0.005.
    let (row, _) = r.advance(&drive(0.007, 0.0), (r.angle - 0.02, 0.0), 0.0, H);
    assert!(
        (row.target_rad - (r.angle - 0.005)).abs() < 1e-12,
        "{row:?}"
    );
    // No backlash: every field as without the model.
    let (mut a, mut b) = (lash(0.0), rotor());
    for q in [(0.3, 2.0), (0.31, 1.0), (0.2, -1.0)] {
        let (ra, fa) = a.advance(&drive(0.007, 0.002), q, 0.4, H);
        let (rb, fb) = b.advance(&drive(0.007, 0.002), q, 0.4, H);
        assert_eq!(
            (ra.stiffness, ra.damping, ra.target_rad, ra.rate, fa),
            (rb.stiffness, rb.damping, rb.target_rad, rb.rate, fb)
        );
    }
}

#[test]
fn gear_friction_sticks_within_its_budget_and_slips_beyond() {
    // At rest under a 0.004 N·m spring (K = 0.04 N·m/rad, 0.1 rad of error): a budget
    // of 0.006 N·m holds the rotor (friction −0.004, ω⁺ = 0).
    let mut r = rotor();
    let (row, f) = r.advance(&pd(0.04, 0.1, 0.0, 0.006), (0.0, 0.0), 0.0, H);
    assert!((f + 0.004).abs() < 1e-12, "{f}");
    assert_eq!(row.rate, 0.0);
    // Moving at 2 rad/s with the same budget: it slips, friction −0.006 and
    // ω⁺ = (7·2 − 0.006)/7.
    let mut r = rotor();
    let (row, f) = r.advance(&drive(0.007, 0.006), (0.0, 2.0), 0.0, H);
    assert!((f + 0.006).abs() < 1e-12, "{f}");
    assert!((row.rate - (14.0 - 0.006) / 7.0).abs() < 1e-12);
}

#[test]
fn the_stick_window_is_read_at_the_rotor_rate_not_the_shaft_rate() {
    // BAM m6's narrow window (q̇_s = 0.01 rad/s, α = 1) with 0.3 N·m of extra friction at
    // rest and 0.01 N·m of Coulomb friction. The rotor is stuck (ω = 0) while the output
    // rings at 0.05 rad/s on the gear: the servo's budget, worked out on the shaft's
    // rate, is 0.01 + 0.3·e⁻⁵ = 0.01202 N·m; read at the rotor's rate it is 0.31 N·m.
    // Under a 0.2 N·m spring (K = 2 N·m/rad on 0.1 rad) the gear holds: friction −0.2,
    // ω⁺ = 0; on the shaft's budget it would slip, ω⁺ = h·(0.2 − 0.01202)/I_a.
    let friction = GearFriction {
        coulomb_nm: 0.01,
        stribeck_nm: 0.3,
        stribeck_velocity_rad_per_s: 0.01,
        stribeck_exponent: 1.0,
        ..GearFriction::NONE
    };
    let shaft_budget = friction.budget(0.2, 0.0, 0.05);
    assert!((shaft_budget - (0.01 + 0.3 * (-5.0_f64).exp())).abs() < 1e-12);
    let d = JointDrive {
        friction,
        motor_torque_nm: 0.2,
        velocity_before: 0.05,
        ..pd(2.0, 0.1, 0.0, shaft_budget)
    };
    let mut r = rotor();
    r.advance(&drive(0.007, 0.0), (0.0, 0.0), 0.0, H);
    assert_eq!(r.rate, 0.0);
    let (row, f) = r.advance(&d, (0.0, 0.05), 0.0, H);
    assert!((f + 0.2).abs() < 1e-12, "{f}");
    assert_eq!(row.rate, 0.0);
}

#[test]
fn the_drive_is_implicit_in_the_rotor_rate() {
    // K = 21.68 N·m/rad on 0.1 rad of error, b = 1.07 N·m·s/rad, from rest:
    // ω⁺ = 2.168 / (7 + 1.07); the motor torque is K·e − b·ω⁺.
    let mut r = rotor();
    let (row, _) = r.advance(&pd(21.68, 0.1, 1.07, 0.0), (0.0, 0.0), 0.0, H);
    let w = 2.168 / 8.07;
    assert!((row.rate - w).abs() < 1e-12, "{row:?}");
    assert!((r.motor_nm - (2.168 - 1.07 * w)).abs() < 1e-12);
    // A saturated drive: its constant torque, less back-EMF.
    let mut r = rotor();
    let d = JointDrive {
        constant_torque: 4.19,
        ..pd(0.0, 0.0, 1.07, 0.0)
    };
    let (row, _) = r.advance(&d, (0.0, 1.0), 0.0, H);
    let w = (7.0 + 4.19) / 8.07;
    assert!((row.rate - w).abs() < 1e-12);
    assert!((r.motor_nm - (4.19 - 1.07 * w)).abs() < 1e-12);
}

#[test]
fn a_rotor_without_inertia_or_damping_rides_the_shaft() {
    let mut r = rotor();
    r.advance(&drive(0.0, 0.0), (0.2, 1.0), 0.0, H);
    let (row, f) = r.advance(&drive(0.0, 0.0), (0.25, 1.5), 0.3, H);
    assert_eq!((f, row.rate, r.angle, r.motor_nm), (0.0, 1.5, 0.25, 0.0));
}
