//! One servo joint in rapier: the revolute joint and the geared actuator that drives it.
//!
//! A servo's [`JointDrive`] (from the servo model, `servo::Xh430::update`) is applied every
//! physics step, in one of three ways (`sim.joints`, docs/physics.md, "The geared servo"):
//!
//! * **Rotor** (the default): the joint is a rapier impulse joint with one motor row, the
//!   gear, a stiff spring–damper aimed at the servo's rotor, which is its own 1-DoF state
//!   integrated here before rapier's step (armature, the drive, BAM's friction exact on the
//!   rotor, and the gear's reaction read back from rapier a step late: `Rotor`). The ideal
//!   servo, which has no rotor, gets a plain impulse joint.
//! * **Multibody**: the joint is a rapier multibody joint (reduced coordinates). The
//!   armature is the DoF's `armature` and the servo's D gain and back-EMF its `damping`, both
//!   in the joint-space mass matrix (exact, implicit); the PD law's spring, or a saturated
//!   servo's constant torque, is the joint's motor. Gear friction is BAM's own scheme
//!   (`bam/simulate.py`): the torque that would stop the joint within the step, clipped to
//!   the friction budget, computed from the joint-space inertia (1 / (M⁻¹)_jj of the
//!   multibody's mass matrix) and applied as a torque pair on the two links. On a one-joint
//!   pendulum that *is* BAM's simulator; in the chain it treats the joint as if the rest of
//!   the body moved with it during the step.
//! * **Impulse**: the joint is a rapier impulse joint (maximal coordinates), and the
//!   actuator is three motor rows on its axis: a drive row (the PD spring, D gain, back-EMF
//!   and the armature as damping I_a/dt towards the velocity before the step, i.e. backward
//!   Euler on the rotor), a torque row (a saturated servo's constant torque) and a rigid
//!   friction row bounded by the friction budget. Measured: an armature row is stiff, and
//!   against the pipe contacts rapier's PGS iterations deliver only a fraction of the servo's
//!   torque (docs/physics.md); kept for comparison. With the ideal servo only the drive row is made.
//!
//! The rows change every physics step, which rapier's `ImpulseJointSet::get_mut` would pay
//! for with a full re-stage of the joint assembly; the vendored rapier's `motors_mut`
//! changes motor parameters without one (`vendor/rapier3d-patches/`).

use crate::servo::JointDrive;
use bevy_rapier3d::rapier::math::{Real, Rotation, Vector};
use bevy_rapier3d::rapier::prelude::*;

/// A velocity far beyond any joint's: a row aimed at it always sits at its bound.
const FAR_VELOCITY: f32 = 1.0e4;
/// "Unbounded" for a motor row, N·m.
const UNBOUNDED: f32 = 1.0e9;

/// The rapier sets a servo joint touches.
pub(crate) struct JointSets<'a> {
    /// The rigid bodies.
    pub bodies: &'a mut RigidBodySet,
    /// The impulse joints.
    pub impulse: &'a mut ImpulseJointSet,
    /// The multibody joints.
    pub multibody: &'a mut MultibodyJointSet,
}

impl<'a> JointSets<'a> {
    /// The sets of a rapier world.
    pub(crate) fn of(world: &'a mut PhysicsWorld) -> Self {
        Self {
            bodies: &mut world.bodies,
            impulse: &mut world.impulse_joints,
            multibody: &mut world.multibody_joints,
        }
    }
}

/// How the revolute joint itself is made.
#[derive(Debug, Clone, Copy)]
enum Main {
    /// An impulse joint with its torque and friction rows.
    Impulse {
        main: ImpulseJointHandle,
        torque: ImpulseJointHandle,
        friction: ImpulseJointHandle,
    },
    /// A multibody joint (the child link's handle).
    Multibody(MultibodyJointHandle),
    /// An impulse joint whose one motor row is the gear: a stiff spring–damper that pulls
    /// the output towards the rotor, integrated by [`Rotor`] outside rapier's solver.
    Rotor(ImpulseJointHandle),
}

/// The rotor of the `Rotor` technique (`sim.joints: Rotor`): the armature as its own 1-DoF
/// state (angle and rate, reflected to the output, relative to the parent link), joined to
/// the output shaft by a stiff gear: one rapier spring–damper motor row on the joint axis
/// (k_g = `sim.gear_stiffness_nm_per_rad`, c_g = 2·√(k_g·I_a)) aimed at the rotor.
///
/// Each step the rotor is integrated first, outside rapier's solver ([`Rotor::advance`]):
///
/// I_a·(ω⁺ − ω)/h = K·(q_goal − q) − b·ω⁺ + τ_c + τ_f − τ_gear
///
/// (K, b, τ_c the servo's drive: P gain, D gain with back-EMF, saturated torque; q the
/// output's angle, what the encoder reads), backward Euler in ω, with BAM's gear friction
/// τ_f — the torque that stops the rotor within the step, clipped to the budget, exact here
/// because the rotor's inertia is known — and τ_gear the torque the gear row put on the
/// links over the last step, read from rapier (so the rotor feels the links' reaction one
/// step late; equal and opposite, so momentum is kept). Then the links see only the gear
/// row, implicit on their side. The solver never has to converge the armature's inertia
/// against the pipe contacts (the motor-row technique's failure, docs/physics.md): a contact that
/// stops the links winds the gear up, and the rotor feels it next step.
#[derive(Debug, Clone, Copy, Default)]
struct Rotor {
    /// Gear stiffness, N·m/rad (`sim.gear_stiffness_nm_per_rad`).
    stiffness: f64,
    /// The gear's backlash, rad (`sim.gear_backlash_rad`): the width of the dead band
    /// centred on the rotor within which the output moves freely.
    backlash: f64,
    /// θ, rad (output side, relative to the parent).
    angle: f64,
    /// ω, rad/s.
    rate: f64,
    /// Whether the rotor has been put where the output shaft is (at its first step).
    placed: bool,
    /// The output's inertia about the axis, kg·m² ([`output_inertia`]), once rapier has
    /// the child's mass properties (after the first step): fixed by the geometry.
    output_inertia_kgm2: Option<f64>,
    /// The motor torque of the last step, N·m.
    motor_nm: f64,
}

/// What the gear row is aimed at for the coming step.
#[derive(Debug, Clone, Copy)]
struct GearRow {
    /// k_g, N·m/rad.
    stiffness: f64,
    /// c_g = 2·√(k_g·I_a), N·m·s/rad.
    damping: f64,
    /// The row's target angle, rad.
    target_rad: f64,
    /// The row's target rate, rad/s (the rotor's ω⁺).
    rate: f64,
}

impl Rotor {
    /// Integrates the rotor over one step of `h` s under the servo's drive, the output's
    /// state `(q, q̇)` and the gear torque `gear_nm` the row put on the output over the last
    /// step: I_a·(ω⁺ − ω)/h = K·(q_goal − q) − b·ω⁺ + τ_c + τ_f − τ_gear, backward Euler in
    /// ω (the drive's damping implicit), with BAM's clipped stopping torque as τ_f. Returns
    /// the gear row and the friction torque, N·m.
    fn advance(
        &mut self,
        d: &JointDrive,
        (q, dq): (f64, f64),
        gear_nm: f64,
        h: f64,
    ) -> (GearRow, f64) {
        if !self.placed {
            (self.angle, self.rate, self.placed) = (q, dq, true);
        }
        let ia = d.armature_kgm2.max(0.0);
        let spring = if d.stiffness != 0.0 {
            d.stiffness * crate::gait::woven::wrap(d.target_rad - q)
        } else {
            0.0
        };
        let rhs = ia / h * self.rate + spring + d.constant_torque - gear_nm;
        let lhs = ia / h + d.damping.max(0.0);
        // The gear's stick window (BAM's Stribeck factor) read at the rotor's own rate,
        // which is exactly 0 while the gear sticks; the output shaft's rate, which the
        // servo's budget was worked out on, still rings on the gear's spring then, and a
        // narrow window (the m6 fit's q̇_s = 0.01 rad/s) would read that as slipping.
        // Without Stribeck terms the two budgets are the same number.
        let budget = if d.friction.has_rest_terms() {
            d.friction
                .budget_with_gear_rate(
                    d.motor_torque_nm,
                    d.load_torque_nm,
                    d.velocity_before,
                    self.rate,
                )
                .max(0.0)
        } else {
            d.friction_budget_nm.max(0.0)
        };
        // The torque that stops the rotor within the step, clipped to the budget.
        let friction = (-rhs).clamp(-budget, budget);
        let rate = (rhs + friction) / lhs;
        // The row is aimed at the rotor's angle before this step's advance, with the new
        // rate as its target velocity: rapier's soft motor row leads its target by the
        // target velocity within the step. Aimed at the advanced angle instead, the pendulum
        // strays further from the multibody joint (lift-and-drop: 0.0050 against 0.0022 rad
        // rms).
        let target_rad = self.angle;
        let friction = if rate.is_finite() {
            self.rate = rate;
            self.angle = crate::gait::woven::wrap(self.angle + h * rate);
            self.motor_nm = spring - d.damping * rate + d.constant_torque;
            friction
        } else {
            // No inertia and no damping (armature 0, torque off): the rotor rides the shaft.
            (self.angle, self.rate, self.motor_nm) = (q, dq, 0.0);
            0.0
        };
        let mut row = GearRow {
            stiffness: self.stiffness,
            damping: 2.0 * (self.stiffness * ia).sqrt(),
            target_rad,
            rate: self.rate,
        };
        // Backlash: inside the play (|q − θ| ≤ b/2) the gear passes no torque; beyond it
        // the row pulls the output to the play's nearer edge, θ ± b/2.
        if self.backlash > 0.0 {
            let half = 0.5 * self.backlash;
            let e = crate::gait::woven::wrap(q - target_rad);
            if e.abs() <= half {
                (row.stiffness, row.damping) = (0.0, 0.0);
            } else {
                row.target_rad = crate::gait::woven::wrap(target_rad + half.copysign(e));
            }
        }
        (row, friction)
    }
}

/// One servo joint.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ServoJoint {
    main: Main,
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    /// The joint axis in the parent's frame.
    axis: Vector,
    /// The gear friction torque applied in the last step (multibody), N·m.
    friction_nm: f64,
    /// The joint-space inertia of the last step, kg·m² (multibody: 1/(M⁻¹)_jj; impulse:
    /// the armature, the links' inertia being the bodies').
    inertia_kgm2: f64,
    /// The last raw estimate of the load on the shaft, N·m.
    last_load_nm: f64,
    /// The rotor (the `Rotor` technique only).
    rotor: Rotor,
}

fn idle_motor(joint: &mut GenericJoint) {
    joint.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
    joint.set_motor(JointAxis::AngX, 0.0, 0.0, 0.0, 0.0);
    joint.set_motor_max_force(JointAxis::AngX, 0.0);
}

/// The inertia of `child` about the joint's axis, kg·m²: its own about its centre of mass
/// plus m·d², d the centre's distance from the axis through the joint's anchor (parallel
/// axes), from the body's mass properties (its colliders and additional mass), which rapier
/// computes at the first step: `None` before (no mass yet). In a chain this is the child
/// link alone; the links beyond it act on it through their joints, as external torque.
fn output_inertia(
    bodies: &RigidBodySet,
    child: RigidBodyHandle,
    joint: &GenericJoint,
) -> Option<f64> {
    let body = bodies.get(child)?;
    if body.mass_properties().local_mprops.mass() <= 0.0 {
        return None;
    }
    let props = &body.mass_properties().local_mprops;
    let axis = joint.local_frame2.rotation * Vector::X;
    let from_anchor = props.local_com - joint.local_frame2.translation;
    let off_axis = from_anchor - axis * from_anchor.dot(axis);
    let own = axis.dot(props.reconstruct_inertia_matrix() * axis);
    let inertia = f64::from(own) + f64::from(props.mass()) * f64::from(off_axis.length_squared());
    inertia.is_finite().then_some(inertia)
}

fn free_motor_joint(revolute: &GenericJoint) -> GenericJoint {
    let mut j = *revolute;
    j.locked_axes = JointAxesMask::empty();
    j.limit_axes = JointAxesMask::empty();
    j.coupled_axes = JointAxesMask::empty();
    j.contacts_enabled = false;
    idle_motor(&mut j);
    j
}

/// The PD spring or the saturated constant torque as a motor (no damping: that is the
/// DoF's own damping on a multibody joint, or added by the caller on an impulse joint).
fn set_motor(m: &mut JointMotor, d: &JointDrive, damping: f64, target_velocity: f64) {
    if d.constant_torque != 0.0 && d.stiffness == 0.0 && damping == 0.0 {
        m.stiffness = 0.0;
        m.damping = 1.0;
        m.target_pos = 0.0;
        m.target_vel = FAR_VELOCITY.copysign(d.constant_torque as f32);
        m.max_force = d.constant_torque.abs() as f32;
        return;
    }
    m.stiffness = d.stiffness as f32;
    m.damping = damping as f32;
    m.target_pos = d.target_rad as f32;
    m.target_vel = target_velocity as f32;
    // Stiffness and damping 0 would make a rigid row: off instead.
    m.max_force = if d.stiffness > 0.0 || damping > 0.0 {
        UNBOUNDED.min(d.max_torque_nm as f32)
    } else {
        0.0
    };
}

impl ServoJoint {
    /// Inserts the servo joint `revolute` (a revolute joint about its local AngX axis,
    /// `axis` in the parent's frame) between `parent` and `child` as an impulse joint with
    /// its torque and friction rows, all idle. Without `geared` (the ideal servo) the torque
    /// and friction rows are left out.
    pub(crate) fn insert(
        sets: &mut JointSets<'_>,
        parent: RigidBodyHandle,
        child: RigidBodyHandle,
        revolute: GenericJoint,
        axis: Vector,
        geared: bool,
    ) -> Self {
        let mut main = revolute;
        idle_motor(&mut main);
        let torque = free_motor_joint(&main);
        let friction = free_motor_joint(&main);
        let main = sets.impulse.insert(parent, child, main, true);
        // The ideal servo needs neither row (each costs solver time even when idle).
        let (torque, friction) = if geared {
            (
                sets.impulse.insert(parent, child, torque, true),
                sets.impulse.insert(parent, child, friction, true),
            )
        } else {
            (ImpulseJointHandle::invalid(), ImpulseJointHandle::invalid())
        };
        Self::with(
            Main::Impulse {
                main,
                torque,
                friction,
            },
            parent,
            child,
            axis,
        )
    }

    fn with(main: Main, parent: RigidBodyHandle, child: RigidBodyHandle, axis: Vector) -> Self {
        Self {
            main,
            parent,
            child,
            axis,
            friction_nm: 0.0,
            inertia_kgm2: 0.0,
            last_load_nm: 0.0,
            rotor: Rotor::default(),
        }
    }

    /// The same as an impulse joint with the rotor as its own state behind a gear spring of
    /// `gear_stiffness` N·m/rad (`Rotor`): one motor row, the gear.
    pub(crate) fn insert_rotor(
        sets: &mut JointSets<'_>,
        parent: RigidBodyHandle,
        child: RigidBodyHandle,
        revolute: GenericJoint,
        axis: Vector,
        gear_stiffness: f64,
        gear_backlash: f64,
    ) -> Self {
        let mut main = revolute;
        idle_motor(&mut main);
        // The servo joints' rows in SIMD lanes, four joints at a time (the vendored rapier's
        // patch 10: the snake's 24 joints make two colors of 12, which rapier would solve
        // one joint at a time; the same rows, 30-37 % faster steps, docs/performance.md).
        main.wide_rows = true;
        let main = sets.impulse.insert(parent, child, main, true);
        let mut j = Self::with(Main::Rotor(main), parent, child, axis);
        j.rotor.stiffness = gear_stiffness;
        j.rotor.backlash = gear_backlash;
        j
    }

    /// The same as a multibody joint (`child` becomes a link of `parent`'s multibody).
    /// `None` when rapier refuses the joint (it would close a loop).
    pub(crate) fn insert_multibody(
        sets: &mut JointSets<'_>,
        parent: RigidBodyHandle,
        child: RigidBodyHandle,
        revolute: GenericJoint,
        axis: Vector,
    ) -> Option<Self> {
        let mut main = revolute;
        idle_motor(&mut main);
        let handle = sets.multibody.insert(parent, child, main, true)?;
        Some(Self::with(Main::Multibody(handle), parent, child, axis))
    }

    /// Inserts a servo joint as the scene asks: a multibody or an impulse joint
    /// (`sim.joints`), with the geared servo's rows or not
    /// (`servo.model`). Where rapier refuses a multibody joint (the bodies would close a
    /// loop) it becomes an impulse joint.
    pub(crate) fn insert_for(
        sets: &mut JointSets<'_>,
        scene: &crate::scene::Scene,
        parent: RigidBodyHandle,
        child: RigidBodyHandle,
        revolute: GenericJoint,
        axis: Vector,
    ) -> Self {
        let geared = scene.servo.model == crate::scene::ServoModel::Geared;
        if geared && scene.sim.joints == crate::scene::JointKind::Rotor {
            let (k, b) = (
                scene.sim.gear_stiffness_nm_per_rad,
                scene.sim.gear_backlash_rad,
            );
            return Self::insert_rotor(sets, parent, child, revolute, axis, k, b);
        }
        if scene.sim.joints == crate::scene::JointKind::Multibody
            && let Some(j) = Self::insert_multibody(sets, parent, child, revolute, axis)
        {
            return j;
        }
        Self::insert(sets, parent, child, revolute, axis, geared)
    }

    /// A multibody joint's handle (None for an impulse joint).
    pub(crate) fn multibody_handle(&self) -> Option<MultibodyJointHandle> {
        match self.main {
            Main::Multibody(h) => Some(h),
            Main::Impulse { .. } | Main::Rotor(_) => None,
        }
    }

    /// Sets the joint up for the coming step from the servo's drive (no re-stage).
    /// `load_nm` is the load on the output shaft the servo last estimated (for the
    /// stopping torque of the multibody friction); `(q, dq)` the joint's angle and rate now
    /// ([`joint_angle_rate`] of its bodies as they are), which the rotor is integrated against.
    pub(crate) fn apply(
        &mut self,
        sets: &mut JointSets<'_>,
        d: &JointDrive,
        load_nm: f64,
        (q, dq): (f64, f64),
        dt: f64,
    ) {
        let ax = JointAxis::AngX as usize;
        match self.main {
            Main::Impulse {
                main,
                torque,
                friction,
            } => {
                self.inertia_kgm2 = d.armature_kgm2;
                let arm = d.armature_kgm2 / dt;
                let damping = d.damping + arm;
                let target_velocity = if damping > 0.0 {
                    arm * d.velocity_before / damping
                } else {
                    0.0
                };
                let spring = JointDrive {
                    constant_torque: 0.0,
                    ..*d
                };
                if let Some(m) = sets.impulse.motors_mut(main) {
                    set_motor(&mut m[ax], &spring, damping, target_velocity);
                }
                if let Some(m) = sets.impulse.motors_mut(torque) {
                    let m = &mut m[ax];
                    m.damping = 1.0;
                    m.target_vel = FAR_VELOCITY.copysign(d.constant_torque as f32);
                    m.max_force = d.constant_torque.abs() as f32;
                }
                if let Some(m) = sets.impulse.motors_mut(friction) {
                    let m = &mut m[ax];
                    m.target_vel = 0.0;
                    m.max_force = d.friction_budget_nm.max(0.0) as f32;
                }
            }
            Main::Rotor(main) => {
                // The gear's torque on the output over the step just taken (rapier's row).
                let gear = Self::row_torque(sets.impulse, main, dt);
                let (rotor, friction) = self.rotor.advance(d, (q, dq), gear, dt);
                self.friction_nm = friction;
                self.inertia_kgm2 = d.armature_kgm2;
                if let Some(m) = sets.impulse.motors_mut(main) {
                    let m = &mut m[ax];
                    m.stiffness = rotor.stiffness as f32;
                    m.damping = rotor.damping as f32;
                    m.target_pos = rotor.target_rad as f32;
                    m.target_vel = rotor.rate as f32;
                    m.max_force = UNBOUNDED;
                }
            }
            Main::Multibody(h) => {
                let Some((mb, link)) = sets.multibody.get_mut_internal(h) else {
                    return;
                };
                let Some(dof) = mb.link(link).map(|l| l.assembly_id()) else {
                    return;
                };
                if let Some(l) = mb.link_mut(link) {
                    set_motor(&mut l.joint.data.motors[ax], d, 0.0, 0.0);
                }
                if let Some(a) = mb.armature_mut().get_mut(dof) {
                    *a = d.armature_kgm2 as Real;
                }
                if let Some(b) = mb.damping_mut().get_mut(dof) {
                    *b = d.damping as Real;
                }
                // The joint-space inertia of this DoF in the last mass matrix (armature and
                // damping·dt included): 1 / (M⁻¹)_jj.
                // (The vendored rapier's patch 8: a diagonal entry of the explicit inverse;
                // `None` before the first step, when rapier has no factorization yet.)
                let inertia = match mb.inv_augmented_mass_diagonal(dof) {
                    Some(inv) if inv > 0.0 => 1.0 / inv as f64 - d.damping * dt,
                    _ => d.armature_kgm2,
                };
                // BAM's friction: the torque that stops the joint within the step, clipped
                // to the budget. The motor torque here is the explicit one the servo reports.
                self.inertia_kgm2 = inertia;
                let stop = inertia / dt * d.velocity_before + d.motor_torque_nm + load_nm;
                let friction = -stop.signum() * stop.abs().min(d.friction_budget_nm.max(0.0));
                self.friction_nm = if friction.is_finite() { friction } else { 0.0 };
                let axis_world = sets.bodies[self.parent].rotation() * self.axis;
                let t = axis_world * self.friction_nm as Real;
                if let Some(b) = sets.bodies.get_mut(self.child) {
                    b.add_torque(t, false);
                }
                if let Some(b) = sets.bodies.get_mut(self.parent) {
                    b.add_torque(-t, false);
                }
            }
        }
    }

    fn row_torque(joints: &ImpulseJointSet, handle: ImpulseJointHandle, dt: f64) -> f64 {
        // The torque on the child relative to the parent about the axis: −impulse / dt
        // (one substep; rapier writes back the substep's accumulated impulse).
        joints.get(handle).map_or(0.0, |j| {
            -(j.data.motors[JointAxis::AngX as usize].impulse as f64) / dt
        })
    }

    /// The motor torque (with back-EMF) delivered in the last step under `drive`, N·m; the
    /// joint's state `after` it. On an impulse joint, from the rows' impulses (less the
    /// armature's −I_a·(ω' − ω)/dt that the drive row also carries). A multibody joint's
    /// motor does not report its impulse (rapier 0.35), so there the law the motor and
    /// damping solve is evaluated at the state after the step.
    pub(crate) fn delivered_torque(
        &self,
        joints: &ImpulseJointSet,
        dt: f64,
        drive: &JointDrive,
        after: (f64, f64),
    ) -> f64 {
        match self.main {
            Main::Impulse { main, torque, .. } => {
                let accel = (after.1 - drive.velocity_before) / dt;
                Self::row_torque(joints, main, dt)
                    + Self::row_torque(joints, torque, dt)
                    + drive.armature_kgm2 * accel
            }
            Main::Rotor(_) => self.rotor.motor_nm,
            Main::Multibody(_) => {
                let spring = if drive.stiffness > 0.0 {
                    drive.stiffness * crate::gait::woven::wrap(drive.target_rad - after.0)
                } else {
                    0.0
                };
                (spring - drive.damping * after.1).clamp(-drive.max_torque_nm, drive.max_torque_nm)
                    + drive.constant_torque
            }
        }
    }

    /// The gear friction torque applied in the last step, N·m.
    pub(crate) fn friction_torque(&self, joints: &ImpulseJointSet, dt: f64) -> f64 {
        match self.main {
            Main::Impulse { friction, .. } => Self::row_torque(joints, friction, dt),
            Main::Multibody(_) | Main::Rotor(_) => self.friction_nm,
        }
    }

    /// The torque the load exerted on the output shaft over the step just taken, N·m, from
    /// the joint's balance I·q̈ = τ_m + τ_fric + τ_load (I the joint-space inertia, q̈ from
    /// the rates before and after the step, τ_m the servo's motor torque). The estimate
    /// feeds the next step's friction, so it lags by a step; averaged over the last two
    /// steps, which removes the period-2 ripple that lag otherwise sustains in a stuck gear.
    pub(crate) fn estimate_load(
        &mut self,
        bodies: &RigidBodySet,
        joints: &ImpulseJointSet,
        dt: f64,
        rate_before: f64,
        rate_after: f64,
        motor_nm: f64,
    ) -> f64 {
        if let Main::Rotor(main) = self.main {
            // The output's balance I_out·q̈ = τ_gear + τ_load, τ_gear the gear row's torque
            // on the output (rapier's, measured): the load is what acts on the output
            // besides the gear, BAM's external torque (gravity on its bench), not the
            // torque the gear passes on (which carries the output's own inertial reaction).
            let gear = Self::row_torque(joints, main, dt);
            if self.rotor.output_inertia_kgm2.is_none() {
                self.rotor.output_inertia_kgm2 = joints
                    .get(main)
                    .and_then(|j| output_inertia(bodies, self.child, &j.data));
            }
            let inertia = self.rotor.output_inertia_kgm2.unwrap_or(0.0);
            return inertia * (rate_after - rate_before) / dt - gear;
        }
        let raw = self.inertia_kgm2 * (rate_after - rate_before) / dt
            - motor_nm
            - self.friction_torque(joints, dt);
        let load = 0.5 * (raw + self.last_load_nm);
        self.last_load_nm = raw;
        load
    }

    /// The joint's angle and rate: what the servo's encoder sees.
    pub(crate) fn state(&self, bodies: &RigidBodySet) -> (f64, f64) {
        joint_angle_rate(&bodies[self.parent], &bodies[self.child], self.axis)
    }
}

/// Clears the torques [`ServoJoint::apply`] put on the bodies in the last step (multibody
/// friction); call before applying the drives of a new step.
pub(crate) fn clear_friction_torques<'a>(
    bodies: &mut RigidBodySet,
    joints: impl IntoIterator<Item = &'a ServoJoint>,
) {
    for j in joints
        .into_iter()
        .filter(|j| j.multibody_handle().is_some())
    {
        for h in [j.parent, j.child] {
            if let Some(b) = bodies.get_mut(h) {
                b.reset_torques(false);
            }
        }
    }
}

/// Puts a multibody built from bodies at rest in the pose it was built in: rapier starts
/// every multibody joint at coordinate 0, so each joint is displaced to `angles[j]` (the
/// angle its bodies had), the default damping rapier gives angular DoFs (0.1 N·m·s/rad,
/// not part of any servo) is removed, and the bodies are placed by forward kinematics.
pub(crate) fn place_multibody(sets: &mut JointSets<'_>, joints: &[ServoJoint], angles: &[f64]) {
    let Some(first) = joints.iter().find_map(|j| j.multibody_handle()) else {
        return;
    };
    for (j, angle) in joints.iter().zip(angles) {
        if let Some(h) = j.multibody_handle()
            && let Some((mb, link)) = sets.multibody.get_mut_internal(h)
            && let Some(l) = mb.link_mut(link)
        {
            l.joint.apply_displacement(&[*angle as Real]);
        }
    }
    if let Some((mb, _)) = sets.multibody.get_mut_internal(first) {
        mb.damping_mut().fill(0.0);
        mb.forward_kinematics(sets.bodies, true);
        mb.update_rigid_bodies(sets.bodies, false);
    }
}

/// The angle (rad, wrapped to ±π) and rate (rad/s) of `child` relative to `parent` about
/// `axis` (in the parent's frame): what the servo's encoder sees.
pub(crate) fn joint_angle_rate(parent: &RigidBody, child: &RigidBody, axis: Vector) -> (f64, f64) {
    let rel: Rotation = parent.rotation().inverse() * *child.rotation();
    let s = rel.x * axis.x + rel.y * axis.y + rel.z * axis.z;
    let angle = crate::gait::woven::wrap(2.0 * (s as f64).atan2(rel.w as f64));
    let axis_world = *parent.rotation() * axis;
    let rate = (child.angvel() - parent.angvel()).dot(axis_world) as f64;
    (angle, rate)
}

#[cfg(test)]
mod tests;
