//! Scene files: every parameter of the paper's Tables 2 and 3, plus what the simulator needs.
//!
//! A scene is a RON file whose every field is optional: what it leaves out comes from
//! [`Scene::default`], which *is* the paper's scene (`scenes/paper.ron` spells it out in full).
//! All quantities are SI; the unit is part of each field's name. Loading ([`Scene::load`])
//! rejects unknown fields, wrong types and physically meaningless values with one message
//! that names the file, the field path and the reason (see [`SceneError`]).
//!
//! Table 3 of the paper gives the impedance and admittance parameters in linear units
//! (N/m, Ns/m, kg) but applies them per joint, to joint angles: here they carry the
//! matching angular units (N·m/rad, N·m·s/rad, N·m·s²/rad) with the paper's numbers.

pub mod bam;
pub mod bus;
pub mod urdf;
mod validate;

pub use crate::servo::actuator::GearFriction;
use crate::servo::actuator::{Actuator, Electrics};
pub use crate::servo::family::Family;
pub use bus::{Bus, BusModel, ReadKind, WriteKind};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use validate::{SceneError, field_unit};

/// The paper's Table 3 value of the spatial frequency ω_λ.
pub const TABLE3_OMEGA_LAMBDA_RAD_PER_M: f64 = 15.58;
/// The paper's travel distance of the head through its rack (§4.3).
pub const PAPER_TRAVEL_M: f64 = 1.11;
/// Table 2's printed body length (see [`Robot::end_link_m`] for why it is not used).
pub const TABLE2_LENGTH_M: f64 = 0.165;

/// A whole scene: robot, rack, gait, controller, servo, simulator, randomization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// The snake robot (Table 2).
    pub robot: Robot,
    /// The pipe rack (§2, Table 2).
    pub rack: Rack,
    /// The gait (Eq. 1–4, Table 3).
    pub gait: Gait,
    /// The hybrid controller (Eq. 4–9, Table 3).
    pub controller: Controller,
    /// The XH430-W350 servo and its actuator.
    pub servo: Servo,
    /// The simulator's physics.
    pub sim: Sim,
    /// The Dynamixel bus the control loop runs on.
    pub bus: Bus,
    /// Per-trial randomization.
    pub randomize: Randomize,
}

/// The snake robot (§2.1, Table 2): 2n + 1 links, 2n joints δs apart, pitch and yaw alternating.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Robot {
    /// n: number of pitch joints (= number of yaw joints). Table 2: 12.
    pub n: usize,
    /// δs: distance between adjacent joints, m. Table 2: 60 mm.
    pub link_spacing_m: f64,
    /// r_r: trunk radius (the sponge-rubber ring), m. Table 2: 51 mm.
    pub radius_m: f64,
    /// m: total mass, kg. Table 2: 3 kg.
    pub mass_kg: f64,
    /// θ_max: joint angle limit, rad. Table 2: 1.57 rad.
    pub theta_max_rad: f64,
    /// τ_max: maximum joint torque, N·m. Table 2: 4.8 N·m.
    pub tau_max_nm: f64,
    /// Length of the head link and of the tail link from the body's end to their joint, m.
    ///
    /// Paper inconsistency (2): Table 2 prints L = 165 mm, which cannot be the length of
    /// 25 links of 60 mm (1.5 m); 1650 mm would need 135 mm end links. We keep the 25 modules
    /// of δs = 60 mm the paper describes, so this defaults to δs and L = (2n+1)·δs = 1.5 m.
    pub end_link_m: f64,
}

impl Default for Robot {
    fn default() -> Self {
        Self {
            n: 12,
            link_spacing_m: 0.060,
            radius_m: 0.051,
            mass_kg: 3.0,
            theta_max_rad: 1.57,
            tau_max_nm: 4.8,
            end_link_m: 0.060,
        }
    }
}

impl Robot {
    /// Number of joints, 2n.
    pub fn joints(&self) -> usize {
        2 * self.n
    }
    /// Number of links, 2n + 1.
    pub fn links(&self) -> usize {
        2 * self.n + 1
    }
    /// Body length L = (2n − 1)·δs + 2·end link, m.
    pub fn length_m(&self) -> f64 {
        (self.joints() as f64 - 1.0) * self.link_spacing_m + 2.0 * self.end_link_m
    }
    /// Mass of one link, kg (the mass is spread evenly).
    pub fn link_mass_kg(&self) -> f64 {
        self.mass_kg / self.links() as f64
    }
    /// Joint j (0-based) is a pitch joint when j is even: the joint next to the head is pitch.
    pub fn is_pitch(j: usize) -> bool {
        j.is_multiple_of(2)
    }
    /// ζ_j: distance of joint j (0-based) from the head joint along the body, m (Eq. 1).
    pub fn zeta_m(&self, j: usize) -> f64 {
        j as f64 * self.link_spacing_m
    }
}

/// The crowded pipes (§2.2, Table 2): p horizontal pipes stacked vertically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rack {
    /// p: number of pipes. Table 2: 10.
    pub pipes: usize,
    /// r_p: pipe radius, m. Table 2: 44.55 mm.
    pub pipe_radius_m: f64,
    /// d_p: gap between adjacent pipes (surface to surface), m. Table 2: 132.5 mm.
    pub gap_m: f64,
    /// w_p: the rack's movable distance in the vertical direction, m. Table 2: 2481 mm.
    /// Shown for reference; the simulated travel distance is derived from the geometry.
    pub movable_height_m: f64,
    /// Length of each pipe along its axis, m (long enough that the snake cannot slip off).
    pub pipe_length_m: f64,
    /// Height of the lowest pipe's axis above the floor, m.
    pub bottom_z_m: f64,
}

impl Default for Rack {
    fn default() -> Self {
        Self {
            pipes: 10,
            pipe_radius_m: 0.04455,
            gap_m: 0.1325,
            movable_height_m: 2.481,
            pipe_length_m: 1.2,
            bottom_z_m: 0.3,
        }
    }
}

impl Rack {
    /// Pipe pitch s = 2 r_p + d_p, m: the distance between adjacent pipe axes.
    pub fn pitch_m(&self) -> f64 {
        2.0 * self.pipe_radius_m + self.gap_m
    }
    /// Height of pipe k's axis, m.
    pub fn pipe_z_m(&self, k: usize) -> f64 {
        self.bottom_z_m + k as f64 * self.pitch_m()
    }
}

/// Which nominal body shape the gait follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Shape {
    /// Eq. 1–3 exactly as written: θ_i = A_θ sin(ω_λ ζ_i − ω_η t) on the pitch joints.
    Paper,
    /// A backbone woven through the rack (arcs of radius r_p + r_r + clearance around each
    /// pipe on alternating sides, joined by common tangents), slid along itself.
    Woven,
}

/// Paper inconsistency (1): the spatial frequency ω_λ of Eq. 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SpatialFrequency {
    /// Table 3's value, 15.58 rad/m (what the robot ran, by the paper's table).
    Table3,
    /// Eq. 3: π / (2 r_p + d_p) = 14.18 rad/m for the paper's rack.
    Eq3,
    /// Any other value, rad/m.
    RadPerM(f64),
}

/// Paper inconsistency (3): Eq. 2 sets the joint-angle amplitude A_θ to a length, r_p + r_r.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Amplitude {
    /// Eq. 2 literally: the number r_p + r_r (metres) used as radians (0.0955 rad).
    Eq2Literal,
    /// Any other amplitude, rad.
    Rad(f64),
}

/// The gait: nominal angle (Eq. 1–3, or the woven backbone) and nominal torque (Eq. 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gait {
    /// Which nominal shape (see [`Shape`]).
    pub shape: Shape,
    /// ω_λ for the `Paper` shape and its torque phase (Eq. 1, 3, 4).
    pub spatial_frequency: SpatialFrequency,
    /// A_θ for the `Paper` shape (Eq. 2).
    pub amplitude: Amplitude,
    /// ω_η: temporal frequency, rad/s. Table 3: 0.87 rad/s.
    pub temporal_frequency_rad_per_s: f64,
    /// A_τ: nominal torque amplitude (Eq. 4), N·m. Table 3: 4.8 N·m.
    pub torque_amplitude_nm: f64,
    /// Woven shape: extra clearance δ of the backbone beyond r_p + r_r, m; the arc radius is
    /// capped at 99 % of half the pipe pitch so the tangents between arcs exist.
    pub clearance_m: f64,
    /// Time the start pose is held (the robot "placed by hand") before the wave starts, s.
    pub settle_s: f64,
    /// Time over which the wave speed ramps from 0 to full after settling, s.
    pub ramp_s: f64,
}

impl Default for Gait {
    fn default() -> Self {
        Self {
            shape: Shape::Woven,
            spatial_frequency: SpatialFrequency::Table3,
            amplitude: Amplitude::Eq2Literal,
            temporal_frequency_rad_per_s: 0.87,
            torque_amplitude_nm: 4.8,
            clearance_m: 0.025,
            settle_s: 1.0,
            ramp_s: 1.0,
        }
    }
}

/// Impedance parameters of Eq. 5 (Table 3: M, B, K), applied to joint angles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Impedance {
    /// M, N·m·s²/rad (Table 3: 0.1 "kg").
    pub inertia: f64,
    /// B, N·m·s/rad (Table 3: 2.0 "Ns/m").
    pub damping: f64,
    /// K, N·m/rad (Table 3: 2.0 "N/m").
    pub stiffness: f64,
}

impl Default for Impedance {
    fn default() -> Self {
        Self {
            inertia: 0.1,
            damping: 2.0,
            stiffness: 2.0,
        }
    }
}

/// Admittance parameters of Eq. 8 (Table 3: M_d, B_d, K_d), applied to joint angles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Admittance {
    /// M_d, N·m·s²/rad (Table 3: 0.4 "kg").
    pub inertia: f64,
    /// B_d, N·m·s/rad (Table 3: 20.0 "Ns/m").
    pub damping: f64,
    /// K_d, N·m/rad (Table 3: 4.0 "N/m").
    pub stiffness: f64,
}

impl Default for Admittance {
    fn default() -> Self {
        Self {
            inertia: 0.4,
            damping: 20.0,
            stiffness: 4.0,
        }
    }
}

/// The motor friction model of Eq. 7 (Table 3: I, G, T_f0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Friction {
    /// I, N·m·s²/rad (Table 3: 0.007 "Ns²").
    pub inertia: f64,
    /// G, N·m·s/rad (Table 3: 0.012 "Ns").
    pub damping: f64,
    /// T_f0, N·m (Table 3: 0.006 Nm), applied with the sign of the joint velocity.
    pub coulomb_nm: f64,
}

impl Default for Friction {
    fn default() -> Self {
        Self {
            inertia: 0.007,
            damping: 0.012,
            coulomb_nm: 0.006,
        }
    }
}

/// The hybrid controller (§3.2, Table 3, §4.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Controller {
    /// r: impedance/admittance ratio factor of Eq. 9 for the `hybrid` mode, in [0, 1]. 0.8.
    pub ratio_r: f64,
    /// Eq. 5's M, B, K.
    pub impedance: Impedance,
    /// Eq. 8's M_d, B_d, K_d.
    pub admittance: Admittance,
    /// Eq. 7's I, G, T_f0.
    pub friction: Friction,
    /// §4.2: admittance input torques below this are filtered out, N·m. 0.5 N·m.
    pub torque_deadband_nm: f64,
    /// §4.2: impedance input angle errors below this are filtered out, rad. 0.02 rad.
    pub angle_deadband_rad: f64,
    /// Control rate, Hz: what a 24-servo RS485 bus allows (sync write + sync read).
    pub rate_hz: f64,
    /// Cut-off of the first-order filter on the differentiated velocity (P̈), Hz.
    pub accel_filter_hz: f64,
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            ratio_r: 0.8,
            impedance: Impedance::default(),
            admittance: Admittance::default(),
            friction: Friction::default(),
            torque_deadband_nm: 0.5,
            angle_deadband_rad: 0.02,
            rate_hz: 100.0,
            accel_filter_hz: 10.0,
        }
    }
}

/// The Dynamixel XH430-W350R servo model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Servo {
    /// Position P gain in current-based position mode (5), N·m/rad.
    ///
    /// Paper inconsistency (4): Table 3 gives K_p^m = 1.8 "N/m" and K_d^m = 0.3 "Ns/m".
    /// Read as SI joint gains, 1.8 N·m/rad cannot hold the 3 kg body (measured: the joints
    /// lag by up to 1 rad and the robot falls out of the rack, `scenes/table3-gains.ron`).
    /// The default, 24.86 N·m/rad, is register 1032 on the torque basis every register
    /// conversion uses (`servo::units::TorqueBasis`: full PWM at stall, k_t·V/R =
    /// 4.19 N·m), 115 % of the factory 900; it was first set as "register 900" on a
    /// τ_max = 4.8 N·m basis, and kept so that no trajectory moves. K_d^m = 0.3 is kept,
    /// read as N·m·s/rad (register 1557).
    pub kp_nm_per_rad: f64,
    /// Position D gain in current-based position mode (5), N·m·s/rad (Table 3's K_d^m).
    pub kd_nms_per_rad: f64,
    /// Position P gain in position mode (3), N·m/rad of stall torque: the stiff factory
    /// setting (register 84 = 900: full PWM after 0.193 rad of error, see `servo::units`)
    /// times the torque of full PWM at stall, k_t·V/R = 4.19 N·m at 15 V: 21.68 N·m/rad.
    pub position_mode_kp_nm_per_rad: f64,
    /// Position D gain in position mode (3), N·m·s/rad.
    pub position_mode_kd_nms_per_rad: f64,
    /// Torque per ampere, N·m/A: τ_max over the Current Limit (648 × 2.69 mA = 1.743 A).
    pub torque_constant_nm_per_a: f64,
    /// Overload: a load of at least this fraction of τ_max ...
    pub overload_fraction: f64,
    /// ... held for longer than this switches the torque off (bit 0x20), s.
    pub overload_time_s: f64,
    /// I_a, the armature (the rotor's inertia reflected through the 353.5:1 gear), kg·m².
    /// The paper's Table 3 I = 0.007 (Eq. 7, its identification of the XH430, ref. \[20\]).
    pub armature_kgm2: f64,
    /// Gear friction (BAM's friction budget; defaults: the paper's T_f0 and G).
    pub friction: GearFriction,
    /// V, the supply voltage, V: the paper powers the robot at 15 V (§4).
    pub supply_voltage_v: f64,
    /// R, the winding resistance, Ω: 14.8 V / 1.5 A, the XH430-W350's stall current at
    /// 14.8 V (ROBOTIS datasheet, `docs/design/xh430-w350.md`).
    pub resistance_ohm: f64,
    /// k_e, the back-EMF constant at the output, V·s/rad: 14.8 V over the no-load speed of
    /// 37 rpm at 14.8 V (datasheet). It gives the datasheet's no-load speed; with R and
    /// `torque_constant_nm_per_a` it damps position mode by k_t·k_e/R = 1.07 N·m·s/rad.
    pub back_emf_v_s_per_rad: f64,
    /// The largest PWM duty, 0–1: PWM Limit (36) = 885 = 100 % (factory).
    pub pwm_limit: f64,
    /// An actuator identified by BAM (`better-actuator-models`: a `bam/params/<servo>/m*.json`
    /// file), relative to the scene file. When set, its values replace `armature_kgm2`,
    /// `friction`, `torque_constant_nm_per_a`, `resistance_ohm`, `back_emf_v_s_per_rad`
    /// (BAM's k_e = k_t) and `pwm_limit` (the actuator's firmware duty limit); fields set
    /// after it (`--set`) override them again.
    pub bam_params: Option<String>,
    /// Which servo the snake's joints get: `Geared` (the motor and gear above: armature,
    /// friction, electrics) or `Ideal` (the massless, frictionless torque source of earlier
    /// versions: the PD law clamped to τ_max, or to |Goal Current| in mode 5). The default is
    /// `Ideal` for now: the geared joint is validated on BAM's pendulum
    /// (`pipesnake servo-bench`), but in the snake it does not yet give physics we trust
    /// (docs/physics.md, "The geared servo: where it stands").
    pub model: ServoModel,
    /// Which servo family (`servo::family::Family`): its register units, P-gain divisor
    /// and position-mode current limit. The paper's `Xh430W350` by default.
    pub family: Family,
}

/// See [`Servo::model`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ServoModel {
    /// The geared XH430: armature, gear friction, PWM and back-EMF (`servo.model = Geared`).
    Geared,
    /// A PD law clamped to τ_max: no armature, friction or electrics.
    Ideal,
}

impl Default for Servo {
    fn default() -> Self {
        Self {
            kp_nm_per_rad: 24.8605,
            kd_nms_per_rad: 0.3,
            // kp_register_to_si(900, k_t·V/R) (tested in scene::tests).
            position_mode_kp_nm_per_rad: 21.682371238457364,
            position_mode_kd_nms_per_rad: 0.3,
            torque_constant_nm_per_a: 2.7537,
            overload_fraction: 0.95,
            overload_time_s: 1.0,
            armature_kgm2: 0.007,
            friction: GearFriction::default(),
            supply_voltage_v: 15.0,
            // 14.8 V / 1.5 A and 14.8 V / (37 rpm) (tested in scene::tests).
            resistance_ohm: 9.866666666666667,
            back_emf_v_s_per_rad: 3.819718634205488,
            pwm_limit: 1.0,
            bam_params: None,
            model: ServoModel::Geared,
            family: Family::Xh430W350,
        }
    }
}

impl Servo {
    /// The motor and gear these fields describe.
    pub fn actuator(&self) -> Actuator {
        Actuator {
            armature_kgm2: self.armature_kgm2,
            friction: self.friction,
            electrics: Electrics {
                supply_voltage_v: self.supply_voltage_v,
                resistance_ohm: self.resistance_ohm,
                back_emf_v_s_per_rad: self.back_emf_v_s_per_rad,
                pwm_limit: self.pwm_limit,
                current_limit_a: self
                    .family
                    .position_mode_current_limit_a()
                    .unwrap_or(f64::INFINITY),
            },
        }
    }
}

/// How the simulator builds the servo joints (docs/physics.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum JointKind {
    /// rapier impulse joints (maximal coordinates): the armature is a motor row.
    Impulse,
    /// rapier multibody joints (reduced coordinates): the armature is in the joint-space
    /// mass matrix.
    Multibody,
    /// rapier impulse joints with the geared servo's rotor as its own state behind a stiff
    /// gear spring (`sim.gear_stiffness_nm_per_rad`), integrated outside rapier's solver;
    /// the ideal servo, which has no rotor, gets plain impulse joints.
    Rotor,
}

/// Simulator settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sim {
    /// Physics (and servo model) rate, Hz.
    pub physics_hz: f64,
    /// Rapier solver iterations (substeps) per physics step.
    pub solver_iterations: usize,
    /// Rapier PGS iterations inside each substep (rapier's default is 1).
    pub pgs_iterations: usize,
    /// Impulse or multibody joints.
    pub joints: JointKind,
    /// Passes over each servo joint's own rows per PGS iteration (the vendored rapier's
    /// `num_joint_row_passes`; 1 = plain rapier). The armature makes the drive row stiff,
    /// and a stiff row converges slowly against the joint's locked rows (docs/physics.md).
    pub joint_row_passes: usize,
    /// The gear's stiffness in `joints: Rotor`, N·m/rad. Not from a source (ROBOTIS
    /// publishes none): a numerical choice, stiff enough that the geared servo's stall
    /// torque (4.19 N·m) winds the gear by less than one encoder count (0.088°, so
    /// k_g ≥ 2 730 N·m/rad), damped critically against the armature (2·√(k_g·I_a)).
    pub gear_stiffness_nm_per_rad: f64,
    /// Friction coefficient between the rubber rings and the pipes.
    pub friction: f64,
    /// Natural frequency of the pipe contacts' softness, Hz (rapier's default is 60 Hz;
    /// the pipes must be stiffer than that or the rubber sinks in and the body jams).
    pub contact_hz: f64,
    /// Stiffness of the links' compliant skin (the sponge-rubber rings, §4.1) per contact
    /// point, N/m; 0 = rigid rings. The paper gives the rings no thickness or stiffness: a
    /// swept parameter, off by default (docs/physics.md, "The geared servo").
    pub skin_stiffness_npm: f64,
    /// Damping of the skin, N·s/m (Kelvin–Voigt: F = k·δ + c·δ̇); not from a source either.
    pub skin_damping_nspm: f64,
    /// Trial time limit (after settling), s.
    pub time_limit_s: f64,
    /// Gravity, m/s² (downwards).
    pub gravity_mps2: f64,
    /// A link more than this inside a pipe makes the physics invalid, m.
    pub max_penetration_m: f64,
    /// A joint pulled apart by more than this makes the physics invalid, m.
    pub max_joint_gap_m: f64,
}

impl Default for Sim {
    fn default() -> Self {
        Self {
            physics_hz: 1000.0,
            solver_iterations: 1,
            pgs_iterations: 4,
            joints: JointKind::Rotor,
            joint_row_passes: 1,
            gear_stiffness_nm_per_rad: 3000.0,
            friction: 0.5,
            contact_hz: 240.0,
            skin_stiffness_npm: 0.0,
            skin_damping_nspm: 100.0,
            time_limit_s: 40.0,
            gravity_mps2: 9.81,
            max_penetration_m: 0.010,
            max_joint_gap_m: 0.002,
        }
    }
}

/// Trial-to-trial randomization: each seeded trial draws uniformly within these ranges
/// (a value of 0 turns that effect off). Seed 0 with all ranges 0 is the ideal trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomize {
    /// Initial placement along the backbone, ± m.
    pub placement_m: f64,
    /// Initial phase of the wave, ± rad.
    pub phase_rad: f64,
    /// Friction coefficient, ± (absolute).
    pub friction: f64,
    /// Standard deviation of the position sensor noise, rad.
    pub position_noise_rad: f64,
    /// Standard deviation of the current sensor noise, as torque, N·m.
    pub torque_noise_nm: f64,
    /// Servo gain and torque-constant spread, ± fraction.
    pub servo_spread: f64,
    /// Pipe axis position errors (vertical and horizontal), ± m.
    pub pipe_position_m: f64,
    /// Per-servo spread of the armature and, drawn separately, of the gear friction, ±
    /// fraction (not from a source: unit-to-unit spread is not published).
    pub actuator_spread: f64,
}

impl Default for Randomize {
    fn default() -> Self {
        Self {
            placement_m: 0.01,
            phase_rad: 0.1,
            friction: 0.1,
            position_noise_rad: 0.002,
            torque_noise_nm: 0.05,
            servo_spread: 0.05,
            pipe_position_m: 0.003,
            actuator_spread: 0.1,
        }
    }
}

impl Scene {
    /// The servo of this scene in SI: gains, limits and torque constant from `servo` and
    /// `robot.tau_max_nm`, the actuator (armature, friction, electrics) from `servo`.
    pub fn xh430_params(&self) -> crate::servo::Xh430Params {
        let s = &self.servo;
        crate::servo::Xh430Params {
            kp: s.kp_nm_per_rad,
            kd: s.kd_nms_per_rad,
            kp_position_mode: s.position_mode_kp_nm_per_rad,
            kd_position_mode: s.position_mode_kd_nms_per_rad,
            tau_max: self.robot.tau_max_nm,
            kt: s.torque_constant_nm_per_a,
            overload_fraction: s.overload_fraction,
            overload_time_s: s.overload_time_s,
            actuator: s.actuator(),
            ideal: s.model == ServoModel::Ideal,
            kp_divisor: s.family.kp_divisor(),
        }
    }

    /// The paper's scene (Tables 2 and 3 with the simulator defaults).
    pub fn paper() -> Self {
        Self::default()
    }

    /// Reads, parses and validates a scene file (at most [`MAX_FILE_BYTES`]).
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let bytes = read_bounded(path).map_err(|e| SceneError::Io {
            file: path.display().to_string(),
            reason: e.to_string(),
        })?;
        let file = path.display().to_string();
        let mut scene = Self::from_bytes(&bytes, &file)?;
        if let Some(bam) = scene.servo.bam_params.clone() {
            let base = path.parent().unwrap_or(Path::new(""));
            scene.apply_bam_params(&base.join(bam), &file)?;
        }
        Ok(scene)
    }

    /// Takes the actuator from a BAM params file (see [`Servo::bam_params`] and
    /// [`bam::apply`]) and re-validates; `file` names the scene in errors.
    pub fn apply_bam_params(&mut self, bam_file: &Path, file: &str) -> Result<(), SceneError> {
        let name = bam_file.display().to_string();
        let invalid = |path: String, reason: String| SceneError::Invalid {
            file: file.to_string(),
            path,
            reason,
        };
        let text = read_bounded(bam_file)
            .and_then(|b| {
                String::from_utf8(b)
                    .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
            })
            .map_err(|e| {
                invalid(
                    "servo.bam_params".into(),
                    format!("cannot read {name}: {e}"),
                )
            })?;
        self.apply_bam_text(&text, &name, file)
    }

    /// [`Scene::apply_bam_params`] on a params file's text; `name` names the file in
    /// errors, `file` the scene (or flag) that asked for it.
    pub fn apply_bam_text(&mut self, text: &str, name: &str, file: &str) -> Result<(), SceneError> {
        let invalid = |path: String, reason: String| SceneError::Invalid {
            file: file.to_string(),
            path,
            reason,
        };
        bam::apply(text, &mut self.servo).map_err(|(field, reason)| {
            let at = if field.is_empty() {
                String::new()
            } else {
                format!("{field}: ")
            };
            invalid("servo.bam_params".into(), format!("{name}: {at}{reason}"))
        })?;
        self.servo.bam_params = Some(name.to_string());
        self.validate(file)
    }

    /// Parses and validates scene text; `file` names it in errors.
    pub fn from_bytes(bytes: &[u8], file: &str) -> Result<Self, SceneError> {
        let text = std::str::from_utf8(bytes).map_err(|e| SceneError::Parse {
            file: file.to_string(),
            path: String::new(),
            reason: format!("not UTF-8 text ({e})"),
        })?;
        let scene = validate::parse(text, file)?;
        scene.validate(file)?;
        Ok(scene)
    }

    /// Checks every field; the first problem is returned with its field path.
    pub fn validate(&self, file: &str) -> Result<(), SceneError> {
        validate::check(self, file)
    }

    /// Serializes this scene as pretty RON.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("/* cannot serialize: {e} */"))
    }

    /// Applies one `FIELD=VALUE` assignment (the text of a `--set`), as [`Scene::set_field`];
    /// the scene is unchanged when it is refused.
    pub fn apply_set(&mut self, assignment: &str, file: &str) -> Result<(), SceneError> {
        let (field, value) = assignment
            .split_once('=')
            .ok_or_else(|| SceneError::Invalid {
                file: file.to_string(),
                path: assignment.trim().to_string(),
                reason: "expected FIELD=VALUE".into(),
            })?;
        self.set_field(field.trim(), value, file)
    }

    /// Sets one field from text, by its dotted path (`rack.gap_m`, `controller.ratio_r`),
    /// then re-validates. Used by command-line overrides and sweeps.
    pub fn set_field(&mut self, path: &str, value: &str, file: &str) -> Result<(), SceneError> {
        validate::set_field(self, path, value, file)
    }

    /// The torque basis of this scene's servo's registers (`servo::units::TorqueBasis`):
    /// its k_t, supply voltage and winding resistance.
    pub fn torque_basis(&self) -> crate::servo::units::TorqueBasis {
        crate::servo::units::TorqueBasis::new(
            self.servo.torque_constant_nm_per_a,
            self.servo.supply_voltage_v,
            self.servo.resistance_ohm,
        )
        .with_kp_divisor(self.servo.family.kp_divisor())
    }

    /// The value of the field at a dotted path (`rack.gap_m`) as a JSON value (a number,
    /// a variant name, or a section as an object); `None` for an unknown path.
    pub fn field_value(&self, path: &str) -> Option<serde_json::Value> {
        let mut node = serde_json::to_value(self).ok()?;
        for part in path.split('.') {
            node = node.as_object_mut()?.remove(part)?;
        }
        Some(node)
    }

    /// ω_λ in use (Eq. 1, 3, 4), rad/m.
    pub fn omega_lambda_rad_per_m(&self) -> f64 {
        match self.gait.spatial_frequency {
            SpatialFrequency::Table3 => TABLE3_OMEGA_LAMBDA_RAD_PER_M,
            SpatialFrequency::Eq3 => self.eq3_omega_lambda_rad_per_m(),
            SpatialFrequency::RadPerM(v) => v,
        }
    }

    /// Eq. 3: ω_λ = π / (2 r_p + d_p), rad/m.
    pub fn eq3_omega_lambda_rad_per_m(&self) -> f64 {
        std::f64::consts::PI / self.rack.pitch_m()
    }

    /// A_θ in use for the `Paper` shape (Eq. 2), rad.
    pub fn amplitude_rad(&self) -> f64 {
        match self.gait.amplitude {
            Amplitude::Eq2Literal => self.rack.pipe_radius_m + self.robot.radius_m,
            Amplitude::Rad(v) => v,
        }
    }

    /// Wave speed along the body ω_η / ω_λ, m/s (the paper's 0.0558 m/s).
    pub fn wave_speed_mps(&self) -> f64 {
        self.gait.temporal_frequency_rad_per_s / self.omega_lambda_rad_per_m()
    }

    /// Clearance between the robot's body and the pipes when centred in a gap, m.
    pub fn gap_clearance_m(&self) -> f64 {
        self.rack.gap_m - 2.0 * self.robot.radius_m
    }
}

/// The largest scene or BAM params file read (4 MiB: the paper's scene is 5 kB). A larger
/// file, or one without end (`/dev/zero`), is refused rather than read into memory.
pub const MAX_FILE_BYTES: u64 = 4 << 20;

/// Reads a whole file of at most [`MAX_FILE_BYTES`].
fn read_bounded(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "larger than {} MiB: not a scene or params file",
                MAX_FILE_BYTES >> 20
            ),
        ));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests;
