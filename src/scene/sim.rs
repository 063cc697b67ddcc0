//! The scene's `sim` and `randomize` sections: the simulator's settings and the per-trial
//! randomization.

use serde::{Deserialize, Serialize};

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
    /// The gear's stiffness in `joints: Rotor`, N·m/rad. Not from a source (ROBOTIS
    /// publishes none): a numerical choice, stiff enough that the geared servo's stall
    /// torque (4.19 N·m) winds the gear by less than one encoder count (0.088°, so
    /// k_g ≥ 2 730 N·m/rad), damped critically against the armature (2·√(k_g·I_a)).
    pub gear_stiffness_nm_per_rad: f64,
    /// The gear's backlash in `joints: Rotor`, rad: the play between rotor and output
    /// within which the gear passes no torque (a dead band of this width centred on the
    /// rotor, as Isaac Lab's BAM drive model has one). Not from a source (ROBOTIS publishes
    /// none for the XH430); 0, none, by default.
    pub gear_backlash_rad: f64,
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
            gear_stiffness_nm_per_rad: 3000.0,
            gear_backlash_rad: 0.0,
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
