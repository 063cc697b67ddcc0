//! The named builders of [`SimWorld::new`](super::SimWorld::new): the physics world and its
//! solver settings, the pipe rack, the body's joint points, the links, the servo joints.

use super::{Joint, Link, PIPE_GROUP, Pipe, SNAKE_GROUP, v};
use crate::gait::woven::P2;
use crate::scene::Scene;
use crate::sim::servo_joint::{self, JointSets, ServoJoint};
use bevy_rapier3d::rapier::math::Vector;
use bevy_rapier3d::rapier::prelude::*;

/// The physics world of a trial: gravity, the step and the solver's settings from the
/// scene's `sim` section, contact prediction and CCD as the snake needs them.
pub(super) fn physics_world(scene: &Scene) -> PhysicsWorld {
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -(scene.sim.gravity_mps2 as f32)),
        ..PhysicsWorld::default()
    };
    let ip = &mut world.integration_parameters;
    ip.dt = (1.0 / scene.sim.physics_hz) as f32;
    ip.num_solver_iterations = scene.sim.solver_iterations;
    ip.static_contact_softness.natural_frequency = scene.sim.contact_hz as f32;
    ip.num_internal_pgs_iterations = scene.sim.pgs_iterations;
    // Predict contacts 2 mm ahead (the default 2 cm doubles the solver contacts).
    ip.normalized_prediction_distance = 0.002;
    // No continuous collision detection. Rapier 0.35 tests every dynamic body after each
    // step for motion over half its CCD thickness (a capsule's radius: 25 mm in one step
    // for a link, 25 m/s at 1 kHz) and sweeps those; a link never comes near that (the
    // body climbs at centimetres a second), so the test only ever cost time (a rotation's
    // scaled axis per body, 4–5 % of the step) and never changed a trajectory. A link
    // sunk into a pipe still ends the trial as invalid physics (`max_penetration_m`).
    ip.max_ccd_substeps = 0;

    world
}

/// The rack's pipes, fixed capsules along x at the scene's heights (each moved by the
/// trial's `variation`), colliding with the snake only, with surface friction `friction`.
pub(super) fn rack(
    world: &mut PhysicsWorld,
    scene: &Scene,
    variation: &super::WorldVariation,
    friction: f32,
) -> Vec<Pipe> {
    let mut pipes = Vec::with_capacity(scene.rack.pipes);
    for k in 0..scene.rack.pipes {
        let off = variation.pipe_offsets.get(k).copied().unwrap_or([0.0, 0.0]);
        let pipe = Pipe {
            y: off[0],
            z: scene.rack.pipe_z_m(k) + off[1],
            radius: scene.rack.pipe_radius_m,
            length: scene.rack.pipe_length_m,
        };
        let body = world
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(v(pipe.y, pipe.z)));
        let col = ColliderBuilder::capsule_x((pipe.length / 2.0) as f32, pipe.radius as f32)
            .friction(friction)
            .restitution(0.0)
            .collision_groups(InteractionGroups::new(
                PIPE_GROUP,
                SNAKE_GROUP,
                InteractionTestMode::And,
            ));
        world
            .colliders
            .insert_with_parent(col, body, &mut world.bodies);
        pipes.push(pipe);
    }

    pipes
}

/// The body's joint points in the body plane, head to tail: the pitch joints from the
/// polyline (head end, `n` pitch joints, tail end), a yaw joint `ds` m after each pitch
/// joint along its chord.
pub(super) fn joint_points(polyline: &[P2], n: usize, ds: f64) -> Vec<P2> {
    let mut points: Vec<P2> = vec![polyline[0]];
    for k in 0..n {
        let a = polyline[k + 1];
        let b = polyline[k + 2];
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let f = ds / len;
        points.push(a);
        points.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
    }
    points.push(polyline[n + 1]);
    points
}

/// One capsule link between each two consecutive joint points, of the robot's radius and
/// link mass, colliding with the pipes only, with the skin's contact spring when the scene
/// has one.
pub(super) fn links(
    world: &mut PhysicsWorld,
    scene: &Scene,
    points: &[P2],
    friction: f32,
) -> Vec<Link> {
    let robot = &scene.robot;
    let link_mass = robot.link_mass_kg() as f32;
    let mut links = Vec::with_capacity(robot.links());
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let phi = (b[1] - a[1]).atan2(b[0] - a[0]);
        let rb = RigidBodyBuilder::dynamic()
            .translation(v(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])))
            .rotation(Vector::X * phi as f32)
            .can_sleep(false);
        let body = world.bodies.insert(rb);
        let mut col = ColliderBuilder::capsule_y((len / 2.0) as f32, robot.radius_m as f32)
            .mass(link_mass)
            .friction(friction)
            .restitution(0.0)
            .collision_groups(InteractionGroups::new(
                SNAKE_GROUP,
                PIPE_GROUP,
                InteractionTestMode::And,
            ));
        if scene.sim.skin_stiffness_npm > 0.0 {
            // The rings' compliant skin (the paper's sponge rubber, §4.1): the vendored
            // rapier's contact spring, F = k·δ + c·δ̇ per contact point whatever the
            // link's mass, in place of rapier's mass-scaled softness at `sim.contact_hz`.
            col = col.contact_spring(
                scene.sim.skin_stiffness_npm as f32,
                scene.sim.skin_damping_nspm as f32,
            );
        }
        world
            .colliders
            .insert_with_parent(col, body, &mut world.bodies);
        links.push(Link {
            body,
            half_len: len / 2.0,
        });
    }

    links
}

/// A revolute servo joint between each two consecutive links (pitch about x, yaw about z,
/// alternating), limited to ±θ_max, each of the scene's kind ([`ServoJoint::insert_for`]),
/// multibody joints placed at the links' start angles.
pub(super) fn joints(world: &mut PhysicsWorld, scene: &Scene, links: &[Link]) -> Vec<Joint> {
    let robot = &scene.robot;
    let theta_max = robot.theta_max_rad as f32;
    let mut joints: Vec<Joint> = Vec::with_capacity(robot.joints());
    let mut start_angles = Vec::with_capacity(robot.joints());
    for j in 0..robot.joints() {
        let axis = if crate::scene::Robot::is_pitch(j) {
            Vector::X
        } else {
            Vector::Z
        };
        let (p, c) = (j, j + 1);
        start_angles.push(
            servo_joint::joint_angle_rate(
                &world.bodies[links[p].body],
                &world.bodies[links[c].body],
                axis,
            )
            .0,
        );
        let joint = RevoluteJointBuilder::new(axis)
            .local_anchor1(Vector::Y * links[p].half_len as f32)
            .local_anchor2(Vector::Y * -(links[c].half_len as f32))
            .limits([-theta_max, theta_max])
            .contacts_enabled(false)
            .build();
        let servo = ServoJoint::insert_for(
            &mut JointSets::of(world),
            scene,
            links[p].body,
            links[c].body,
            joint.data,
            axis,
        );
        joints.push(Joint {
            servo,
            parent: p,
            child: c,
            axis,
        });
    }

    let servos: Vec<ServoJoint> = joints.iter().map(|j| j.servo).collect();
    servo_joint::place_multibody(&mut JointSets::of(world), &servos, &start_angles);

    joints
}
