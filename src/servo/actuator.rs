//! The geared DC motor inside each servo: armature, gear friction and electrics, in joint
//! space and SI (facts and sources: `docs/design/geared-servo.md`).
//!
//! The joint obeys (I_load + I_a)·q̈ = τ_m + τ_ext + τ_fric, where
//!
//! * I_a is the **armature**, the rotor's inertia reflected through the gear (N²·I_rotor).
//!   It acts on the joint's *relative* acceleration only;
//! * τ_m = k_t·i is the **motor torque**. In position mode (3) the firmware's PD output is
//!   a PWM duty d, so i = (d·V − k_e·q̇)/R: the duty limit bounds the torque and back-EMF
//!   damps the joint by k_t·k_e/R. In current-based position mode (5) the PD output is a
//!   current, clamped to |Goal Current|, that the current loop holds until the voltage it
//!   needs exceeds the supply (then the motor is PWM-saturated, as in mode 3). With torque
//!   off the windings are open: no motor torque and no back-EMF;
//! * τ_fric is the **gear friction**, in the friction-budget form of BAM (Duclusaud &
//!   Passault, "Better Actuator Models", ICRA 2025; `bam/model.py` of
//!   `better-actuator-models` 1.0.2): the friction resists with whatever torque stops the
//!   joint within the step, up to a budget that grows with the torques the gear carries and
//!   with speed — true stick–slip. [`GearFriction::budget`] is BAM's
//!   `Model.compute_frictions` for its models m1–m6.
//!
//! [`JointDrive`] is what one servo asks of the physics for one step; the simulator solves it
//! implicitly together with the bodies (`sim::world`).

use thiserror::Error;

/// Gear friction in BAM's friction-budget form (models m1–m6). All fields ≥ 0; a model that
/// lacks a term has it at 0. Also the scene's `servo.friction` section.
///
/// budget = F_c + |τ_e·l_e − τ_m·l_m| + s(q̇)·(F_s + |τ_e·l_es − τ_m·l_ms|) + quad + b·|q̇|,
/// s(q̇) = exp(−|q̇/q̇_s|^α), τ_m the motor's torque, τ_e the external (load) torque.
/// BAM's non-directional models m3 and m4 are the case l_m = l_e (and l_ms = l_es).
///
/// The defaults are the paper's identification of the XH430-W350 (Table 3, Eq. 7, from its
/// ref. \[20\]): Coulomb T_f0 = 0.006 N·m and viscous G = 0.012 N·m·s/rad, nothing else.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GearFriction {
    /// F_c, Coulomb friction, N·m (BAM `friction_base`; the paper's T_f0 = 0.006 N·m).
    pub coulomb_nm: f64,
    /// b, viscous friction, N·m·s/rad (BAM `friction_viscous`; the paper's G = 0.012).
    pub viscous_nms_per_rad: f64,
    /// F_s, extra friction at rest (Stribeck), N·m (BAM `friction_stribeck`).
    pub stribeck_nm: f64,
    /// q̇_s, the Stribeck velocity, rad/s (BAM `dtheta_stribeck`).
    pub stribeck_velocity_rad_per_s: f64,
    /// α, the Stribeck curve's exponent (BAM `alpha`).
    pub stribeck_exponent: f64,
    /// l_m, friction per N·m of motor torque through the gear (BAM `load_friction_motor`).
    pub load_motor: f64,
    /// l_e, friction per N·m of external torque (BAM `load_friction_external`).
    pub load_external: f64,
    /// l_ms, the same at rest (BAM `load_friction_motor_stribeck`).
    pub load_motor_stribeck: f64,
    /// l_es (BAM `load_friction_external_stribeck`).
    pub load_external_stribeck: f64,
    /// BAM `load_friction_motor_quad`, 1/N·m (its model m6).
    pub load_motor_quadratic_per_nm: f64,
    /// BAM `load_friction_external_quad`, 1/N·m (its model m6).
    pub load_external_quadratic_per_nm: f64,
}

impl Default for GearFriction {
    fn default() -> Self {
        Self::coulomb_viscous(0.006, 0.012)
    }
}

impl GearFriction {
    /// Coulomb and viscous only (BAM's m1, the paper's Eq. 7 without the inertia term).
    pub fn coulomb_viscous(coulomb_nm: f64, viscous_nms_per_rad: f64) -> Self {
        Self {
            coulomb_nm,
            viscous_nms_per_rad,
            ..Self::NONE
        }
    }

    /// No friction at all (the ideal servo's, and [`JointDrive::FREE`]'s).
    pub const NONE: GearFriction = GearFriction {
        coulomb_nm: 0.0,
        viscous_nms_per_rad: 0.0,
        stribeck_nm: 0.0,
        // BAM's starting values; unused while the Stribeck terms are 0.
        stribeck_velocity_rad_per_s: 0.2,
        stribeck_exponent: 1.35,
        load_motor: 0.0,
        load_external: 0.0,
        load_motor_stribeck: 0.0,
        load_external_stribeck: 0.0,
        load_motor_quadratic_per_nm: 0.0,
        load_external_quadratic_per_nm: 0.0,
    };

    /// The friction budget, N·m: the largest torque the gear's friction resists with at
    /// joint velocity `velocity` (rad/s) while the motor applies `motor_torque` and the load
    /// `external_torque` (N·m). BAM's `frictionloss + damping·|q̇|`.
    pub fn budget(&self, motor_torque: f64, external_torque: f64, velocity: f64) -> f64 {
        self.budget_with_gear_rate(motor_torque, external_torque, velocity, velocity)
    }

    /// Whether any term scales with the Stribeck factor (F_s, l_ms, l_es or m6's quadratic
    /// coupling): only then does the rate the factor is read at matter.
    pub fn has_rest_terms(&self) -> bool {
        self.stribeck_nm != 0.0
            || self.load_motor_stribeck != 0.0
            || self.load_external_stribeck != 0.0
            || self.load_external_quadratic_per_nm != 0.0
            || self.load_motor_quadratic_per_nm != 0.0
    }

    /// [`GearFriction::budget`] with the Stribeck factor s(·) read at `gear_rate` and the
    /// viscous term at `velocity`, rad/s. BAM's single joint has one rate; a joint whose
    /// gear has a rate of its own (the rotor joint: exactly 0 while the gear sticks, where
    /// the output shaft still rings on the gear's spring) reads the stick window on it.
    pub fn budget_with_gear_rate(
        &self,
        motor_torque: f64,
        external_torque: f64,
        velocity: f64,
        gear_rate: f64,
    ) -> f64 {
        let (tm, te) = (motor_torque, external_torque);
        let gear = (te * self.load_external - tm * self.load_motor).abs();
        let gear_rest = (te * self.load_external_stribeck - tm * self.load_motor_stribeck).abs();
        // The Stribeck factor only scales terms that are exactly 0 without Stribeck or
        // quadratic-load parameters (the paper's actuator, BAM's m1-m3): skip its pow and exp
        // there (the same sum bit for bit: rest · 0 = 0). They sit in a function of their own
        // that is never inlined: LLVM may compute `powf` and `exp` inline on both sides of
        // the test and select (they are speculatable), which left them in every step.
        let rest = if self.stribeck_nm == 0.0
            && gear_rest == 0.0
            && self.load_external_quadratic_per_nm == 0.0
            && self.load_motor_quadratic_per_nm == 0.0
        {
            0.0
        } else {
            self.stribeck_factor(gear_rate)
        };
        // BAM m6's quadratic coupling, as `bam/model.py` writes it (note that its
        // "motor" term uses the external quadratic coefficient and vice versa), only when
        // the two torques have opposite signs.
        let quad = if sign(te) != sign(tm) {
            let motor_side = if te.abs() < tm.abs() {
                self.load_external_quadratic_per_nm * te * te
            } else {
                0.0
            };
            let external_side = if te.abs() > tm.abs() {
                self.load_motor_quadratic_per_nm * tm * tm
            } else {
                0.0
            };
            rest * (motor_side + external_side)
        } else {
            0.0
        };
        self.coulomb_nm
            + gear
            + rest * (self.stribeck_nm + gear_rest)
            + quad
            + self.viscous_nms_per_rad * velocity.abs()
    }

    /// BAM's Stribeck factor exp(−|q̇/q̇_s|^α) at joint velocity `velocity`, rad/s.
    #[inline(never)]
    fn stribeck_factor(&self, velocity: f64) -> f64 {
        (-(velocity / self.stribeck_velocity_rad_per_s)
            .abs()
            .powf(self.stribeck_exponent))
        .exp()
    }

    /// The same friction scaled by `factor` (a unit-to-unit spread).
    pub fn scaled(mut self, factor: f64) -> Self {
        self.coulomb_nm *= factor;
        self.viscous_nms_per_rad *= factor;
        self.stribeck_nm *= factor;
        self.load_motor *= factor;
        self.load_external *= factor;
        self.load_motor_stribeck *= factor;
        self.load_external_stribeck *= factor;
        self.load_motor_quadratic_per_nm *= factor;
        self.load_external_quadratic_per_nm *= factor;
        self
    }
}

/// The sign of `x` as numpy's `sign` has it: −1, 0 or +1 (`f64::signum` gives ±1 for ±0).
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The motor's electrics (output-shaft referred, SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Electrics {
    /// V, the supply voltage, V.
    pub supply_voltage_v: f64,
    /// R, the winding resistance, Ω.
    pub resistance_ohm: f64,
    /// k_e, the back-EMF constant at the output shaft, V·s/rad.
    pub back_emf_v_s_per_rad: f64,
    /// The largest PWM duty the firmware applies, 0–1 (PWM Limit / 885).
    pub pwm_limit: f64,
    /// The firmware's motor-current limit in position mode, A (`f64::INFINITY`: none, the
    /// XH430's case): the duty is held to the window that keeps |I| = |V·d − k_e·ω|/R within
    /// it (`servo::family::Family::position_mode_current_limit_a`).
    pub current_limit_a: f64,
}

impl Electrics {
    /// The torque at the largest duty and zero speed, k_t·V·d_max/R, N·m.
    pub fn pwm_torque_nm(&self, kt: f64) -> f64 {
        kt * self.supply_voltage_v * self.pwm_limit / self.resistance_ohm
    }
    /// Back-EMF damping k_t·k_e/R, N·m·s/rad.
    pub fn back_emf_damping(&self, kt: f64) -> f64 {
        kt * self.back_emf_v_s_per_rad / self.resistance_ohm
    }
}

/// The motor and gear of one servo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuator {
    /// I_a, the armature (reflected rotor inertia), kg·m².
    pub armature_kgm2: f64,
    /// The gear's friction (BAM's model and parameters).
    pub friction: GearFriction,
    /// The motor's electrics (supply, resistance, back-EMF, torque constant, PWM limit).
    pub electrics: Electrics,
}

/// What one servo asks of its joint for the next physics step, joint space, SI.
///
/// The physics applies, solved implicitly with the bodies (θ', ω' the joint's angle and
/// rate after the step):
/// τ = stiffness·(target − θ') − damping·ω' + constant_torque − armature·(ω' − ω)/dt,
/// and gear friction up to ±`friction_budget_nm` that stops the joint if it can.
/// `damping` holds the servo's D gain and, when the motor is PWM-driven, back-EMF;
/// `armature` is the rotor's reflected inertia, acting on the joint's relative acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointDrive {
    /// Spring constant of the drive, N·m/rad (the servo's P gain, 0 when saturated or off).
    pub stiffness: f64,
    /// The spring's target angle, rad.
    pub target_rad: f64,
    /// Viscous damping, N·m·s/rad (D gain and back-EMF).
    pub damping: f64,
    /// A torque applied as is, N·m (the saturated drive).
    pub constant_torque: f64,
    /// I_a, the reflected rotor inertia, kg·m².
    pub armature_kgm2: f64,
    /// The most gear friction can resist, N·m (≥ 0).
    pub friction_budget_nm: f64,
    /// The joint's rate before the step, rad/s (where the armature's backward Euler starts).
    pub velocity_before: f64,
    /// The motor torque the servo reports for the state before the step, N·m.
    pub motor_torque_nm: f64,
    /// The ideal servo's limit on the spring–damper row's torque, N·m (the row clamps it
    /// implicitly); unbounded for the geared servo, which saturates by `constant_torque`.
    pub max_torque_nm: f64,
    /// The gear's friction model, for a joint that knows the gear's own rate and works the
    /// budget out on it ([`GearFriction::budget_with_gear_rate`]).
    pub friction: GearFriction,
    /// The external torque on the output the budget was worked out with, N·m.
    pub load_torque_nm: f64,
}

impl JointDrive {
    /// Nothing at all: a free, massless, frictionless joint.
    pub const FREE: JointDrive = JointDrive {
        stiffness: 0.0,
        target_rad: 0.0,
        damping: 0.0,
        constant_torque: 0.0,
        armature_kgm2: 0.0,
        friction_budget_nm: 0.0,
        velocity_before: 0.0,
        motor_torque_nm: 0.0,
        max_torque_nm: f64::INFINITY,
        friction: GearFriction::NONE,
        load_torque_nm: 0.0,
    };
}

/// A bad actuator parameter: the field and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field}: {reason}")]
pub struct ParamError {
    /// The field at fault.
    pub field: String,
    /// Why.
    pub reason: String,
}

/// Checks that `value` is finite and ≥ 0 (or > 0 when `positive`).
pub fn check_param(field: &str, value: f64, positive: bool) -> Result<(), ParamError> {
    let bad = |reason: &str| {
        Err(ParamError {
            field: field.to_string(),
            reason: format!("{reason} (got {value})"),
        })
    };
    if !value.is_finite() {
        return bad("must be a finite number");
    }
    if positive && value <= 0.0 {
        return bad("must be greater than 0");
    }
    if value < 0.0 {
        return bad("must not be negative");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m6() -> GearFriction {
        // BAM's mx64/m6.json (better-actuator-models 1.0.2).
        GearFriction {
            coulomb_nm: 6.217919698787649e-07,
            viscous_nms_per_rad: 0.02533701181690149,
            stribeck_nm: 0.12269525980968875,
            stribeck_velocity_rad_per_s: 2.575277366960116,
            stribeck_exponent: 0.8409018066017007,
            load_motor: 0.3114720375111298,
            load_external: 2.0462014258729542e-08,
            load_motor_stribeck: 0.18774381222411038,
            load_external_stribeck: 0.014065853481003015,
            load_motor_quadratic_per_nm: 0.006908512882777861,
            load_external_quadratic_per_nm: 0.009999980627672081,
        }
    }

    #[test]
    fn coulomb_viscous_budget_by_hand() {
        let f = GearFriction::coulomb_viscous(0.006, 0.012);
        assert!((f.budget(3.0, -1.0, 0.0) - 0.006).abs() < 1e-15);
        assert!((f.budget(0.0, 0.0, -2.0) - (0.006 + 0.024)).abs() < 1e-15);
    }

    #[test]
    fn bam_m6_budget_matches_bam_compute_frictions() {
        // Values printed by bam.model.load_model("mx64/m6").compute_frictions(tm, te, dq)
        // (frictionloss + damping·|dq|), better-actuator-models 1.0.2, numpy 2.3.
        let f = m6();
        let cases = [
            // (motor torque, external torque, dq, BAM's budget)
            (1.0, -0.5, 0.0, 0.6314446635),
            (1.0, -0.5, 1.0, 0.5405525261),
            (-0.3, -0.2, 0.5, 0.2430653138),
            (0.0, 2.0, 0.0, 0.1508276295),
            (2.0, -3.0, 3.0, 0.8811686819),
            (0.5, 0.5, -0.1, 0.3545968102),
        ];
        for (tm, te, dq, want) in cases {
            let got = f.budget(tm, te, dq);
            assert!(
                (got - want).abs() < 1e-8,
                "({tm}, {te}, {dq}): {got} vs {want}"
            );
        }
    }

    #[test]
    fn electrics_of_the_xh430_at_15_v() {
        // k_t = 2.7537 N·m/A, R = 14.8 V / 1.5 A, k_e = 14.8 V / 37 rpm, 15 V, full PWM.
        let e = Electrics {
            supply_voltage_v: 15.0,
            resistance_ohm: 14.8 / 1.5,
            back_emf_v_s_per_rad: 14.8 / (37.0 * 2.0 * std::f64::consts::PI / 60.0),
            pwm_limit: 1.0,
            current_limit_a: f64::INFINITY,
        };
        assert!((e.pwm_torque_nm(2.7537) - 2.7537 * 15.0 * 1.5 / 14.8).abs() < 1e-12);
        // k_t k_e / R = 2.7537 × 3.8197 / 9.8667 = 1.0661 N·m·s/rad.
        assert!((e.back_emf_damping(2.7537) - 1.0661).abs() < 1e-3);
    }

    #[test]
    fn bad_parameters_are_named() {
        assert!(check_param("servo.armature_kgm2", 0.0, false).is_ok());
        let e = check_param("servo.armature_kgm2", -0.1, false).unwrap_err();
        assert_eq!(e.field, "servo.armature_kgm2");
        assert!(e.reason.contains("negative"));
        assert!(check_param("x", f64::NAN, false).is_err());
        assert!(check_param("x", 0.0, true).is_err());
    }
}
