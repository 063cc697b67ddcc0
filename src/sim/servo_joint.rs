//! One servo joint in rapier: the revolute joint and the geared actuator that drives it.
//!
//! A servo's [`JointDrive`] (from the servo model, `servo::Xh430::update`) becomes three
//! motor rows on the joint's axis, each solved implicitly with the bodies every step:
//!
//! 1. the **drive row**, the revolute joint's own motor: the servo's PD law when it is not
//!    saturated, the armature (damping I_a/dt towards the velocity before the step, i.e.
//!    backward Euler on the rotor) and back-EMF damping, as one spring–damper row
//!    (`MotorModel::ForceBased`, unbounded). Putting them in one row matters: a heavy
//!    armature row and a servo row on the same axis converge slowly under 4 PGS iterations;
//! 2. the **torque row**, the motor of a second joint between the same two bodies with no
//!    locked axis: the constant torque of a saturated servo (PWM or current limit), a
//!    velocity row driven far past its bound so that it always delivers exactly ±τ;
//! 3. the **friction row**, the motor of a third such joint: target velocity 0, rigid,
//!    bounded by ± the friction budget — true stick–slip, BAM's "stopping torque clipped to
//!    the budget" solved with the whole body at once (rapier's MJCF importer maps MuJoCo's
//!    `frictionloss` the same way).
//!
//! The rows change every physics step (the armature's target is the velocity before the
//! step, the friction budget depends on speed and load), which rapier's `get_mut` would
//! pay for with a full re-stage of the joint assembly each step; the vendored rapier's
//! `ImpulseJointSet::motors_mut` changes motor parameters without one
//! (`vendor/rapier3d/PIPESNAKE-PATCH.md`).

use crate::servo::JointDrive;
use bevy_rapier3d::rapier::math::{Rotation, Vector};
use bevy_rapier3d::rapier::prelude::*;

/// A velocity far beyond any joint's: a row aimed at it always sits at its bound.
const FAR_VELOCITY: f32 = 1.0e4;
/// "Unbounded" for a motor row, N·m.
const UNBOUNDED: f32 = 1.0e9;

/// The three joints of one servo joint.
#[derive(Debug, Clone, Copy)]
pub struct ServoJoint {
    /// The revolute joint (its angle is the servo's), with the drive row.
    pub main: ImpulseJointHandle,
    torque: ImpulseJointHandle,
    friction: ImpulseJointHandle,
}

fn free_motor_joint(revolute: &GenericJoint) -> GenericJoint {
    let mut j = *revolute;
    j.row_passes = 1;
    j.locked_axes = JointAxesMask::empty();
    j.limit_axes = JointAxesMask::empty();
    j.coupled_axes = JointAxesMask::empty();
    j.contacts_enabled = false;
    j.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
    j.set_motor(JointAxis::AngX, 0.0, 0.0, 0.0, 0.0);
    j.set_motor_max_force(JointAxis::AngX, 0.0);
    j
}

impl ServoJoint {
    /// Inserts the servo joint `revolute` (a revolute joint about its local AngX axis)
    /// between `parent` and `child`, with its actuator rows, all idle. The revolute joint's
    /// rows (locked axes, limits, drive row) are solved `row_passes` times in each PGS
    /// iteration (`sim.joint_row_passes`).
    pub fn insert(
        joints: &mut ImpulseJointSet,
        parent: RigidBodyHandle,
        child: RigidBodyHandle,
        revolute: GenericJoint,
        row_passes: usize,
    ) -> Self {
        let mut main = revolute;
        main.row_passes = row_passes.clamp(1, u8::MAX as usize) as u8;
        main.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
        main.set_motor(JointAxis::AngX, 0.0, 0.0, 0.0, 0.0);
        main.set_motor_max_force(JointAxis::AngX, 0.0);
        let torque = free_motor_joint(&main);
        let friction = free_motor_joint(&main);
        Self {
            main: joints.insert(parent, child, main, true),
            torque: joints.insert(parent, child, torque, true),
            friction: joints.insert(parent, child, friction, true),
        }
    }

    /// Sets the rows for the coming step from the servo's drive (no re-stage). The armature
    /// joins the drive row as damping I_a/dt towards the velocity before the step.
    pub fn apply(&self, joints: &mut ImpulseJointSet, d: &JointDrive, dt: f64) {
        let ax = JointAxis::AngX as usize;
        let arm = d.armature_kgm2 / dt;
        let damping = d.damping + arm;
        let target_velocity = if damping > 0.0 {
            arm * d.velocity_before / damping
        } else {
            0.0
        };
        if let Some(m) = joints.motors_mut(self.main) {
            let m = &mut m[ax];
            m.stiffness = d.stiffness as f32;
            m.damping = damping as f32;
            m.target_pos = d.target_rad as f32;
            m.target_vel = target_velocity as f32;
            // Stiffness and damping 0 would make a rigid row: off instead.
            m.max_force = if d.stiffness > 0.0 || damping > 0.0 {
                UNBOUNDED
            } else {
                0.0
            };
        }
        if let Some(m) = joints.motors_mut(self.torque) {
            let m = &mut m[ax];
            m.damping = 1.0;
            m.target_vel = FAR_VELOCITY.copysign(d.constant_torque as f32);
            m.max_force = d.constant_torque.abs() as f32;
        }
        if let Some(m) = joints.motors_mut(self.friction) {
            let m = &mut m[ax];
            m.target_vel = 0.0;
            m.max_force = d.friction_budget_nm.max(0.0) as f32;
        }
    }

    fn row_torque(joints: &ImpulseJointSet, handle: ImpulseJointHandle, dt: f64) -> f64 {
        // The torque on the child relative to the parent about the axis: −impulse / dt
        // (one substep; rapier writes back the substep's accumulated impulse).
        joints.get(handle).map_or(0.0, |j| {
            -(j.data.motors[JointAxis::AngX as usize].impulse as f64) / dt
        })
    }

    /// The torque the drive and torque rows applied in the last step, N·m: motor torque,
    /// back-EMF and armature together.
    pub fn drive_torque(&self, joints: &ImpulseJointSet, dt: f64) -> f64 {
        Self::row_torque(joints, self.main, dt) + Self::row_torque(joints, self.torque, dt)
    }

    /// The gear friction torque applied in the last step, N·m.
    pub fn friction_torque(&self, joints: &ImpulseJointSet, dt: f64) -> f64 {
        Self::row_torque(joints, self.friction, dt)
    }
}

/// The angle (rad, wrapped to ±π) and rate (rad/s) of `child` relative to `parent` about
/// `axis` (in the parent's frame): what the servo's encoder sees.
pub fn joint_angle_rate(parent: &RigidBody, child: &RigidBody, axis: Vector) -> (f64, f64) {
    let rel: Rotation = parent.rotation().inverse() * *child.rotation();
    let s = rel.x * axis.x + rel.y * axis.y + rel.z * axis.z;
    let angle = crate::gait::woven::wrap(2.0 * (s as f64).atan2(rel.w as f64));
    let axis_world = *parent.rotation() * axis;
    let rate = (child.angvel() - parent.angvel()).dot(axis_world) as f64;
    (angle, rate)
}
