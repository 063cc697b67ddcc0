//! Dynamixel XH430-W350 units and their SI conversions, in one place.
//!
//! Position: 4096 pulses per revolution, 2048 at the centre. Velocity: 0.229 rev/min per
//! unit. Current: 2.69 mA per unit. Gains: KPP = register / 128, KPD = register / 16 act on
//! the position error in pulses and drive the PWM (885 = 100 %); at stall, full PWM gives
//! τ_max, which fixes the SI equivalent of a register gain.

use std::f64::consts::PI;

/// Pulses per revolution of the 12-bit encoder.
pub const PULSES_PER_REV: f64 = 4096.0;
/// Present/goal position of a joint at 0 rad.
pub const CENTER_PULSES: i32 = 2048;
/// rev/min per velocity unit.
pub const RPM_PER_UNIT: f64 = 0.229;
/// Amperes per current unit.
pub const AMPS_PER_UNIT: f64 = 0.00269;
/// PWM units for 100 % duty.
pub const PWM_FULL: f64 = 885.0;
/// Factory Current Limit (register 38), units.
pub const CURRENT_LIMIT_UNITS: i32 = 648;

/// rad → pulses (rounded, centred at 2048).
pub fn rad_to_pulses(rad: f64) -> i32 {
    CENTER_PULSES + (rad * PULSES_PER_REV / (2.0 * PI)).round() as i32
}

/// pulses → rad.
pub fn pulses_to_rad(pulses: i32) -> f64 {
    (pulses - CENTER_PULSES) as f64 * 2.0 * PI / PULSES_PER_REV
}

/// rad/s → velocity units (rounded).
pub fn radps_to_units(radps: f64) -> i32 {
    (radps * 60.0 / (2.0 * PI) / RPM_PER_UNIT).round() as i32
}

/// velocity units → rad/s.
pub fn units_to_radps(units: i32) -> f64 {
    units as f64 * RPM_PER_UNIT * 2.0 * PI / 60.0
}

/// torque → current units through the torque constant k_t (N·m/A), rounded.
pub fn torque_to_current_units(torque_nm: f64, kt_nm_per_a: f64) -> i32 {
    (torque_nm / kt_nm_per_a / AMPS_PER_UNIT).round() as i32
}

/// current units → torque through k_t.
pub fn current_units_to_torque(units: i32, kt_nm_per_a: f64) -> f64 {
    units as f64 * AMPS_PER_UNIT * kt_nm_per_a
}

/// Position P gain register (KPP = value/128, PWM per pulse of error) → N·m/rad,
/// taking full PWM at stall as `tau_max_nm`.
pub fn kp_register_to_si(register: u16, tau_max_nm: f64) -> f64 {
    register as f64 / 128.0 * (tau_max_nm / PWM_FULL) * (PULSES_PER_REV / (2.0 * PI))
}

/// N·m/rad → Position P gain register (rounded, saturated to 0..=16383).
pub fn kp_si_to_register(kp_nm_per_rad: f64, tau_max_nm: f64) -> u16 {
    let per_register = kp_register_to_si(1, tau_max_nm);
    (kp_nm_per_rad / per_register).round().clamp(0.0, 16383.0) as u16
}

/// Position D gain register (KPD = value/16, PWM per pulse/ms of error rate) → N·m·s/rad.
pub fn kd_register_to_si(register: u16, tau_max_nm: f64) -> f64 {
    // One pulse per millisecond is 1000 pulses/s.
    register as f64 / 16.0 * (tau_max_nm / PWM_FULL) * (PULSES_PER_REV / (2.0 * PI)) / 1000.0
}

/// N·m·s/rad → Position D gain register (rounded, saturated to 0..=16383).
pub fn kd_si_to_register(kd_nms_per_rad: f64, tau_max_nm: f64) -> u16 {
    let per_register = kd_register_to_si(1, tau_max_nm);
    (kd_nms_per_rad / per_register).round().clamp(0.0, 16383.0) as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_round_trip_and_centre() {
        assert_eq!(rad_to_pulses(0.0), 2048);
        assert_eq!(rad_to_pulses(PI), 4096);
        assert_eq!(rad_to_pulses(-PI / 2.0), 1024);
        assert!((pulses_to_rad(3072) - PI / 2.0).abs() < 1e-12);
        // One pulse is 0.088°.
        assert!((pulses_to_rad(2049).to_degrees() - 0.087890625).abs() < 1e-9);
    }

    #[test]
    fn velocity_units() {
        // 1 unit = 0.229 rev/min = 0.02398 rad/s.
        assert!((units_to_radps(1) - 0.229 * 2.0 * PI / 60.0).abs() < 1e-12);
        assert_eq!(radps_to_units(0.229 * 2.0 * PI / 60.0 * 100.0), 100);
    }

    #[test]
    fn current_units_match_the_current_limit() {
        let kt = 4.8 / (648.0 * 0.00269);
        assert_eq!(torque_to_current_units(4.8, kt), 648);
        assert!((current_units_to_torque(324, kt) - 2.4).abs() < 1e-9);
    }

    #[test]
    fn gain_registers() {
        // Factory KPP 900: 7.03 PWM units per pulse, full PWM after 125.9 pulses (0.193 rad).
        let kp = kp_register_to_si(900, 4.8);
        assert!((kp - 4.8 / (885.0 / (900.0 / 128.0) * 2.0 * PI / 4096.0)).abs() < 1e-9);
        assert!((kp - 24.87).abs() < 0.01);
        assert_eq!(kp_si_to_register(kp, 4.8), 900);
        assert_eq!(kd_si_to_register(kd_register_to_si(160, 4.8), 4.8), 160);
    }
}
