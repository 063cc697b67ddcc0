//! Dynamixel XH430-W350 units and their SI conversions, in one place.
//!
//! Position: 4096 pulses per revolution, 2048 at the centre. Velocity: 0.229 rev/min per
//! unit. Current: 2.69 mA per unit. Gains: KPP = register / 128, KPD = register / 16 act on
//! the position error in pulses and drive the PWM (885 = 100 %); at stall, full PWM gives
//! the stall torque k_t·V/R, which fixes the SI equivalent of a register gain
//! ([`TorqueBasis`]: every SI ↔ register conversion in one table).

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

/// The torque basis of every SI ↔ register conversion of one servo, in one table:
///
/// | register | its unit (e-manual) | SI | through |
/// |---|---|---|---|
/// | Position P Gain (84), modes 3 and 5 | KPP = value/128: PWM units per pulse of error | N·m/rad | τ_stall/885 per PWM unit, 4096/2π pulses per rad |
/// | Position D Gain (80), modes 3 and 5 | KPD = value/16: PWM units per pulse/ms of error rate | N·m·s/rad | the same, 1000 ms per s |
/// | Goal PWM (100), PWM Limit (36) | 885 = 100 % duty | duty 0–1 | — |
/// | Goal Current (102), Current Limit (38), Present Current (126) | 2.69 mA | N·m | k_t, N·m/A |
///
/// τ_stall = k_t·V/R is the torque of 100 % duty at zero speed: the supply voltage V over
/// the winding resistance R drives the stall current, which k_t turns into torque (the
/// paper's 15 V with the XH430-W350's datasheet R = 14.8 V/1.5 A and k_t = 4.8 N·m over
/// the Current Limit's 1.743 A: 4.186 N·m). The firmware's position PID is one block whose
/// output is PWM in position mode (3); in current-based position mode (5) the same block's
/// output is limited by Goal Current (e-manual, the modes' control diagrams): ROBOTIS does
/// not publish a separate scale for mode 5, so both modes' gains are read on this one basis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueBasis {
    /// k_t, N·m/A.
    pub kt_nm_per_a: f64,
    /// τ_stall = k_t·V/R, the torque of 100 % PWM at zero speed, N·m.
    pub stall_torque_nm: f64,
    /// KPP = Position P Gain / this: 128 on the XH430 (e-manual), 256 on the XL330 as BAM
    /// measured it (`servo::family::Family::kp_divisor`).
    pub kp_divisor: f64,
}

impl TorqueBasis {
    /// The basis of a servo with torque constant k_t (N·m/A) at supply voltage V (V) with
    /// winding resistance R (Ω).
    pub fn new(kt_nm_per_a: f64, supply_voltage_v: f64, resistance_ohm: f64) -> Self {
        Self {
            kt_nm_per_a,
            stall_torque_nm: kt_nm_per_a * supply_voltage_v / resistance_ohm,
            kp_divisor: 128.0,
        }
    }

    /// The same with KPP = register / `divisor`.
    pub fn with_kp_divisor(mut self, divisor: f64) -> Self {
        self.kp_divisor = divisor;
        self
    }

    /// Torque per PWM unit of error output at stall, N·m.
    fn per_pwm_unit(&self) -> f64 {
        self.stall_torque_nm / PWM_FULL
    }

    /// Position P Gain register → N·m/rad.
    pub fn kp_to_si(&self, register: u16) -> f64 {
        register as f64 / self.kp_divisor * self.per_pwm_unit() * (PULSES_PER_REV / (2.0 * PI))
    }

    /// N·m/rad → Position P Gain register (rounded, saturated to 0..=16383).
    pub fn kp_to_register(&self, kp_nm_per_rad: f64) -> u16 {
        (kp_nm_per_rad / self.kp_to_si(1))
            .round()
            .clamp(0.0, 16383.0) as u16
    }

    /// Position D Gain register → N·m·s/rad (one pulse per millisecond is 1000 pulses/s).
    pub fn kd_to_si(&self, register: u16) -> f64 {
        register as f64 / 16.0 * self.per_pwm_unit() * (PULSES_PER_REV / (2.0 * PI)) / 1000.0
    }

    /// N·m·s/rad → Position D Gain register (rounded, saturated to 0..=16383).
    pub fn kd_to_register(&self, kd_nms_per_rad: f64) -> u16 {
        (kd_nms_per_rad / self.kd_to_si(1))
            .round()
            .clamp(0.0, 16383.0) as u16
    }

    /// Torque → Goal Current / Current Limit units (rounded).
    pub fn current_units(&self, torque_nm: f64) -> i32 {
        torque_to_current_units(torque_nm, self.kt_nm_per_a)
    }

    /// Current units → torque, N·m.
    pub fn current_torque(&self, units: i32) -> f64 {
        current_units_to_torque(units, self.kt_nm_per_a)
    }
}

/// Duty (0–1) → Goal PWM / PWM Limit units (rounded; 885 = 100 %).
pub fn duty_to_pwm_units(duty: f64) -> i32 {
    (duty * PWM_FULL).round() as i32
}

/// PWM units → duty (0–1).
pub fn pwm_units_to_duty(units: i32) -> f64 {
    units as f64 / PWM_FULL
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

    /// The paper's servo: k_t = 4.8 N·m / (648 × 2.69 mA) = 2.753683 N·m/A (Current Limit
    /// at τ_max), 15 V, R = 14.8 V / 1.5 A = 9.8667 Ω (datasheet).
    fn paper() -> TorqueBasis {
        TorqueBasis::new(4.8 / (648.0 * 0.00269), 15.0, 14.8 / 1.5)
    }

    #[test]
    fn the_torque_basis_worked_by_hand_from_the_e_manual() {
        let b = paper();
        // k_t = 4.8/1.74312 = 2.753683 N·m/A; τ_stall = 2.753683 · 15 / 9.866667 = 4.186342 N·m.
        assert!((b.stall_torque_nm - 4.186342).abs() < 1e-5);
        // Factory KPP 900: 900/128 = 7.03125 PWM units per pulse; one PWM unit at stall is
        // 4.186342/885 = 4.730330e-3 N·m; 4096/2π = 651.898648 pulses per rad:
        // 7.03125 · 4.730330e-3 · 651.898648 = 21.682 N·m/rad (full PWM after 125.9 pulses).
        let kp = b.kp_to_si(900);
        assert!((kp - 21.6824).abs() < 1e-3, "{kp}");
        assert_eq!(b.kp_to_register(21.682371238457364), 900);
        // The mode-5 default 24.8605 N·m/rad on the same basis: 24.8605/0.0240915 = 1031.9.
        assert_eq!(b.kp_to_register(24.8605), 1032);
        // KPD: one register is 1/16 · 4.730330e-3 · 651.898648 / 1000 = 1.92730e-4
        // N·m·s/rad; 0.3 N·m·s/rad is 1556.6 → 1557.
        assert!((b.kd_to_si(1) - 1.92730e-4).abs() < 1e-8);
        assert_eq!(b.kd_to_register(0.3), 1557);
        assert_eq!(b.kd_to_register(b.kd_to_si(160)), 160);
        // Current: τ_max 4.8 N·m is the factory Current Limit 648 (1.743 A); 1 N·m is
        // 1/2.753683/0.00269 = 135.0 units.
        assert_eq!(b.current_units(4.8), 648);
        assert_eq!(b.current_units(1.0), 135);
        assert!((b.current_torque(648) - 4.8).abs() < 1e-9);
        // PWM: the factory PWM Limit 885 is 100 %; 0.113 % per unit.
        assert_eq!(duty_to_pwm_units(1.0), 885);
        assert_eq!(duty_to_pwm_units(0.5), 443);
        assert!((pwm_units_to_duty(1) - 0.00113).abs() < 1e-5);
        // Saturation at the register's range.
        assert_eq!(b.kp_to_register(1e9), 16383);
        assert_eq!(b.kp_to_register(-1.0), 0);
    }
}
