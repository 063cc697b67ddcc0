//! The rapier world of one trial: the pipe rack and the snake, built from a scene.
//!
//! World frame: x along the pipes, y across the rack, z up. The body lies in the y–z plane;
//! each link's local Y axis runs along the body from head to tail, so a pitch joint turns
//! about x and a yaw joint about the link's local z. Links are capsules of radius r_r that
//! run joint to joint (adjacent capsules overlap at the joints, as the rings do); they
//! collide with the pipes only.
//!
//! Joints are rapier impulse joints, each driven by its geared servo ([`ServoJoint`]: the
//! PD law, armature, back-EMF, voltage and current limits and gear friction as implicit
//! motor rows, `MotorModel::ForceBased`, so gains are N·m/rad and N·m·s/rad). Implicit,
//! because an explicit torque with kd = 0.3 N·m·s/rad on a 0.12 kg link is unstable at
//! 1 kHz. The servo model works out each step's rows from the sensed state and reports the
//! same motor torque as its current. Why impulse joints, not multibody: see docs/physics.md.

mod build;
mod health;
#[cfg(test)]
mod tests;

use super::servo_joint::{JointSets, ServoJoint};
use crate::gait::woven::P2;
use crate::scene::Scene;
use crate::servo::JointDrive;
pub(crate) use crate::state::{Contact, LinkPose, Pipe};
use bevy_rapier3d::rapier::math::Vector;
use bevy_rapier3d::rapier::prelude::*;
pub(crate) use health::Invalid;

const SNAKE_GROUP: Group = Group::GROUP_1;
const PIPE_GROUP: Group = Group::GROUP_2;

/// Per-trial physical variations (drawn by the trial from the scene's randomization).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WorldVariation {
    /// Friction coefficient added to the scene's.
    pub friction_delta: f64,
    /// Offset (dy, dz) of each pipe's axis, m.
    pub pipe_offsets: Vec<[f64; 2]>,
}

struct Link {
    body: RigidBodyHandle,
    half_len: f64,
}

struct Joint {
    servo: ServoJoint,
    parent: usize,
    child: usize,
    /// Rotation axis in both links' local frames.
    axis: Vector,
}

/// The physics of one trial.
pub struct SimWorld {
    world: PhysicsWorld,
    links: Vec<Link>,
    joints: Vec<Joint>,
    pipes: Vec<Pipe>,
    robot_radius: f64,
    dt: f64,
    steps: u64,
}

fn v(y: f64, z: f64) -> Vector {
    Vector::new(0.0, y as f32, z as f32)
}

impl SimWorld {
    /// Builds the rack and the snake lying on `polyline` (head end, pitch joints, tail end,
    /// in the body plane; see `gait::Gait::start_polyline`).
    pub fn new(scene: &Scene, polyline: &[P2], variation: &WorldVariation) -> Self {
        let robot = &scene.robot;
        assert_eq!(polyline.len(), robot.n + 2, "head, n pitch joints, tail");
        let mut world = build::physics_world(scene);
        let friction = (scene.sim.friction + variation.friction_delta).max(0.0) as f32;
        let pipes = build::rack(&mut world, scene, variation, friction);
        let points = build::joint_points(polyline, robot.n, robot.link_spacing_m);
        debug_assert_eq!(points.len(), robot.links() + 1);
        let links = build::links(&mut world, scene, &points, friction);
        let joints = build::joints(&mut world, scene, &links);
        Self {
            world,
            links,
            joints,
            pipes,
            robot_radius: robot.radius_m,
            dt: 1.0 / scene.sim.physics_hz,
            steps: 0,
        }
    }

    /// Joints in the chain.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// The rack's pipes as built.
    pub fn pipes(&self) -> &[Pipe] {
        &self.pipes
    }

    /// The robot's radius, m.
    pub fn robot_radius(&self) -> f64 {
        self.robot_radius
    }

    /// The physics step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Joint j's angle (child relative to parent about the joint axis) and rate, rad, rad/s.
    pub fn joint_state(&self, j: usize) -> (f64, f64) {
        let jt = &self.joints[j];
        super::servo_joint::joint_angle_rate(
            &self.world.bodies[self.links[jt.parent].body],
            &self.world.bodies[self.links[jt.child].body],
            jt.axis,
        )
    }

    /// Hands each joint its servo's drive for the coming step (every step: see
    /// `ServoJoint`), with the load on its shaft the servo last estimated, N·m, and the
    /// joint's state now ([`SimWorld::joint_state`], read since the last step); one per
    /// joint, in order.
    pub fn set_drives(&mut self, drives: impl Iterator<Item = (JointDrive, f64, (f64, f64))>) {
        let bodies = &mut self.world.bodies;
        super::servo_joint::clear_friction_torques(bodies, self.joints.iter().map(|j| &j.servo));
        let mut sets = JointSets::of(&mut self.world);
        for (jt, (d, load, state)) in self.joints.iter_mut().zip(drives) {
            jt.servo.apply(&mut sets, &d, load, state, self.dt);
        }
    }

    /// The load on joint j's shaft over the step just taken (`ServoJoint::estimate_load`),
    /// from its rates before and after it ([`SimWorld::joint_state`]).
    pub fn estimate_load(
        &mut self,
        j: usize,
        rate_before: f64,
        rate_after: f64,
        motor_nm: f64,
    ) -> f64 {
        let (bodies, joints, dt) = (&self.world.bodies, &self.world.impulse_joints, self.dt);
        self.joints[j]
            .servo
            .estimate_load(bodies, joints, dt, rate_before, rate_after, motor_nm)
    }

    /// The motor torque (with back-EMF) joint j's rows delivered in the last step under
    /// `drive`, N·m (`ServoJoint::delivered_torque`), the joint now in `state` (its
    /// [`SimWorld::joint_state`]).
    pub fn delivered_torque(&self, j: usize, drive: &JointDrive, state: (f64, f64)) -> f64 {
        self.joints[j]
            .servo
            .delivered_torque(&self.world.impulse_joints, self.dt, drive, state)
    }

    /// The gear friction torque joint j's friction row applied in the last step, N·m.
    pub fn friction_torque(&self, j: usize) -> f64 {
        self.joints[j]
            .servo
            .friction_torque(&self.world.impulse_joints, self.dt)
    }

    /// One physics step.
    pub fn step(&mut self) {
        self.world.step();
        self.steps += 1;
    }

    /// The link's body axis (head → tail) and centre.
    fn link_frame(&self, i: usize) -> (Vector, Vector) {
        let b = &self.world.bodies[self.links[i].body];
        (b.translation(), *b.rotation() * Vector::Y)
    }

    /// The head end of the body (front of link 0), m.
    pub fn head(&self) -> [f64; 3] {
        let (c, t) = self.link_frame(0);
        let h = c - t * self.links[0].half_len as f32;
        [h.x as f64, h.y as f64, h.z as f64]
    }

    /// The tail end of the body, m.
    pub fn tail(&self) -> [f64; 3] {
        let i = self.links.len() - 1;
        let (c, t) = self.link_frame(i);
        let h = c + t * self.links[i].half_len as f32;
        [h.x as f64, h.y as f64, h.z as f64]
    }

    /// Centre of mass height, m.
    pub fn com_z(&self) -> f64 {
        let n = self.links.len() as f64;
        self.links
            .iter()
            .map(|l| self.world.bodies[l.body].translation().z as f64)
            .sum::<f64>()
            / n
    }

    /// Poses of all links.
    pub fn link_poses(&self) -> Vec<LinkPose> {
        self.links
            .iter()
            .map(|l| {
                let b = &self.world.bodies[l.body];
                let t = b.translation();
                let r = b.rotation();
                LinkPose {
                    center: [t.x as f64, t.y as f64, t.z as f64],
                    rotation: [r.x as f64, r.y as f64, r.z as f64, r.w as f64],
                    half_len: l.half_len,
                }
            })
            .collect()
    }

    /// The contacts between links and pipes this step: point, normal (from the pipe into
    /// the link), and normal force (N, from the solver's impulse).
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out = Vec::new();
        for pair in self.world.narrow_phase.contact_pairs() {
            let Some(c1) = self.world.colliders.get(pair.collider1) else {
                continue;
            };
            for m in &pair.manifolds {
                for p in &m.points {
                    let w = c1.position() * p.local_p1;
                    let n = m.data.normal;
                    out.push(Contact {
                        point: [w.x as f64, w.y as f64, w.z as f64],
                        normal: [n.x as f64, n.y as f64, n.z as f64],
                        force_n: p.data.impulse as f64 / self.dt,
                    });
                }
            }
        }
        out
    }
}
