//! The Dynamixel X-series servos a scene can name (`servo.family`): what differs between
//! them at the register interface and in the firmware's position law. The motor's own
//! constants (k_t, R, armature, friction) are the scene's `servo` fields or a BAM
//! identification; a family gives the units and the firmware.

use serde::{Deserialize, Serialize};

/// A servo family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Family {
    /// ROBOTIS XH430-W350 (the paper's robot, §4): 353.5:1, 4.2 N·m stall at 14.8 V / 1.5 A,
    /// 37 rpm no-load at 14.8 V (ROBOTIS e-manual, XH430-W350 specifications; the facts in
    /// `docs/design/xh430-w350.md`); Current 2.69 mA a unit, Current Limit 648; KPP = Position
    /// P Gain / 128 (e-manual, X-series control table). Its position mode (3) drives PWM with
    /// no firmware current limit (the e-manual's Current Limit bounds Goal Current in mode 5).
    #[default]
    Xh430W350,
    /// ROBOTIS XM430-W350: the same 353.5:1 gear and control table as the XH430-W350, a
    /// stronger motor: 4.1 N·m stall at 12 V / 2.3 A, 46 rpm no-load at 12 V (ROBOTIS e-manual,
    /// XM430-W350 specifications); Current Limit 1193 (3.21 A) at 2.69 mA a unit; KPP /128.
    Xm430W350,
    /// ROBOTIS XL330-M288-T: 288.35:1, 0.52 N·m stall at 5 V / 1.47 A, 103 rpm no-load at 5 V
    /// (ROBOTIS e-manual, XL330-M288 specifications); Current 1 mA a unit, Current Limit 1750.
    /// Its firmware, as BAM measured it (`bam/dynamixel/actuator.py`, `XL330Actuator`): the P
    /// gain acts as KPP = Position P Gain / 256 ("empirically observed; the manual mentions
    /// 128"), the duty is clamped to 100 % and to the window that holds the motor current
    /// within 1.75 A (a firmware current limiter in position mode).
    Xl330M288,
    /// ROBOTIS MX-106 on Protocol 2.0 (firmware 2.0): 225:1, 8.0 N·m stall at 12 V / 5.2 A,
    /// 45 rpm no-load at 12 V (ROBOTIS e-manual, MX-106(2.0) specifications); Current 3.36 mA a
    /// unit, Current Limit 2047; KPP /128. BAM's MX model drives PWM up to 96.25 % duty
    /// (`MXActuator`, measured with an oscilloscope), no current limiter.
    Mx106,
}

impl Family {
    /// Every family.
    pub const ALL: [Family; 4] = [
        Family::Xh430W350,
        Family::Xm430W350,
        Family::Xl330M288,
        Family::Mx106,
    ];

    /// The divisor of Position P Gain: KPP = register / this (PWM units per pulse of error).
    pub fn kp_divisor(self) -> f64 {
        match self {
            Family::Xl330M288 => 256.0,
            _ => 128.0,
        }
    }

    /// Amperes per Goal/Present Current unit.
    pub fn amps_per_current_unit(self) -> f64 {
        match self {
            Family::Xh430W350 | Family::Xm430W350 => 0.00269,
            Family::Xl330M288 => 0.001,
            Family::Mx106 => 0.00336,
        }
    }

    /// The factory Current Limit (register 38), units.
    pub fn current_limit_units(self) -> i32 {
        match self {
            Family::Xh430W350 => 648,
            Family::Xm430W350 => 1193,
            Family::Xl330M288 => 1750,
            Family::Mx106 => 2047,
        }
    }

    /// The firmware's current limit in position mode (3), A, where it has one (`None`: the
    /// PWM duty alone bounds the drive).
    pub fn position_mode_current_limit_a(self) -> Option<f64> {
        match self {
            Family::Xl330M288 => Some(1.75),
            _ => None,
        }
    }

    /// The datasheet's stall point: (torque N·m, voltage V, current A).
    pub fn stall(self) -> (f64, f64, f64) {
        match self {
            Family::Xh430W350 => (4.2, 14.8, 1.5),
            Family::Xm430W350 => (4.1, 12.0, 2.3),
            Family::Xl330M288 => (0.52, 5.0, 1.47),
            Family::Mx106 => (8.0, 12.0, 5.2),
        }
    }

    /// The datasheet's no-load speed: (rpm, at voltage V).
    pub fn no_load(self) -> (f64, f64) {
        match self {
            Family::Xh430W350 => (37.0, 14.8),
            Family::Xm430W350 => (46.0, 12.0),
            Family::Xl330M288 => (103.0, 5.0),
            Family::Mx106 => (45.0, 12.0),
        }
    }

    /// The datasheet's electrics at the output shaft: R = V_stall / I_stall (Ω),
    /// k_e = V_no-load / ω_no-load (V·s/rad), k_t = τ_stall / I_stall (N·m/A).
    pub fn datasheet_electrics(self) -> (f64, f64, f64) {
        let (tau, v, i) = self.stall();
        let (rpm, vn) = self.no_load();
        (v / i, vn / (rpm * std::f64::consts::PI / 30.0), tau / i)
    }

    /// The family a BAM log or params file names (`motor` / `actuator`: `xl330`, `mx106`).
    pub fn of_bam(name: &str) -> Option<Family> {
        match name {
            "xl330" => Some(Family::Xl330M288),
            "mx106" => Some(Family::Mx106),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datasheet_electrics_worked_by_hand() {
        // XH430-W350: R = 14.8/1.5 = 9.8667 Ω, k_e = 14.8/(37·π/30) = 3.8197 V·s/rad (the
        // paper scene's defaults), k_t = 4.2/1.5 = 2.8 N·m/A.
        let (r, ke, kt) = Family::Xh430W350.datasheet_electrics();
        assert!((r - 9.866667).abs() < 1e-5 && (ke - 3.819719).abs() < 1e-5);
        assert!((kt - 2.8).abs() < 1e-12);
        // (The paper scene's defaults are these values: `scene::tests`.)
        assert_eq!(r, 9.866666666666667);
        assert_eq!(ke, 3.819718634205488);
        // XL330-M288: R = 5/1.47 = 3.4014 Ω, k_e = 5/(103·π/30) = 0.46355 V·s/rad.
        let (r, ke, _) = Family::Xl330M288.datasheet_electrics();
        assert!((r - 3.401361).abs() < 1e-5 && (ke - 0.463559).abs() < 1e-5);
        // The XL330's factory Current Limit is its firmware limit: 1750 × 1 mA = 1.75 A.
        let f = Family::Xl330M288;
        assert!(
            (f.current_limit_units() as f64 * f.amps_per_current_unit()
                - f.position_mode_current_limit_a().unwrap())
            .abs()
                < 1e-12
        );
        assert_eq!(Family::of_bam("xl330"), Some(Family::Xl330M288));
        assert_eq!(Family::of_bam("sts3215"), None);
    }
}
