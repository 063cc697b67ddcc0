//! The world's tests: contacts and the skin, the multibody mass matrix, wide joint rows,
//! the start pose; the vendored rapier's patches (1, 3, 6–10) each held by a test here.

use super::*;
use crate::gait::{Direction, Gait};

/// A 1 kg body that can only move vertically, resting crosswise on a fixed pipe (both
/// capsules of radius 5 cm, so the axes are 0.1 m apart at contact), stepped as a trial
/// steps (1 kHz, one substep of 4 PGS iterations, 240 Hz pipe contacts), on an impulse
/// joint's body or on a one-link multibody, let go touching the pipe at rest: its depth
/// into the pipe after each of `steps` steps.
fn depths(spring: Option<(f32, f32)>, multibody: bool, steps: usize) -> Vec<f32> {
    let mut w = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        ..PhysicsWorld::default()
    };
    let ip = &mut w.integration_parameters;
    ip.dt = 0.001;
    ip.num_internal_pgs_iterations = 4;
    ip.static_contact_softness.natural_frequency = 240.0;
    let pipe = w.bodies.insert(RigidBodyBuilder::fixed());
    w.colliders
        .insert_with_parent(ColliderBuilder::capsule_x(0.5, 0.05), pipe, &mut w.bodies);
    let start = Vector::new(0.0, 0.0, 0.1);
    let link = if multibody {
        // A prismatic joint along z from a fixed base: the same 1-DoF drop.
        let base = w
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(start));
        let link = w
            .bodies
            .insert(RigidBodyBuilder::dynamic().translation(start));
        let joint = PrismaticJointBuilder::new(Vector::Z).build();
        w.multibody_joints
            .insert(base, link, joint, true)
            .expect("a one-link multibody");
        link
    } else {
        w.bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(start)
                .lock_rotations()
                .enabled_translations(false, false, true),
        )
    };
    w.bodies[link].set_linear_damping(0.0);
    w.bodies[link].set_angular_damping(0.0);
    let mut col = ColliderBuilder::capsule_y(0.05, 0.05).mass(1.0);
    if let Some((k, c)) = spring {
        col = col.contact_spring(k, c);
    }
    w.colliders.insert_with_parent(col, link, &mut w.bodies);
    (0..steps)
        .map(|_| {
            w.step();
            0.1 - w.bodies[link].translation().z
        })
        .collect()
}

fn resting_depth(spring: Option<(f32, f32)>, multibody: bool) -> f32 {
    depths(spring, multibody, 3000)[2999]
}

/// The vendored rapier's patches 7 and 8 (`vendor/rapier3d-patches/`): the
/// joint-space mass matrix M that rapier now forms by the composite rigid-body algorithm,
/// and its explicit inverse, checked against the kinetic energy summed body by body
/// (½·Σ mᵢ|vᵢ|² + ωᵢ·Iᵢωᵢ with each body's velocity Jᵢ·q̇ from its body Jacobian — the
/// stock code's definition, M = Σ Jᵢᵀ·diag(m, I)·Jᵢ) and against rapier's LU
/// factorization, on a tree with a free root (two branches: revolute, revolute,
/// spherical; revolute, revolute) and on a fixed-root chain, each moved away from its
/// start pose first so that no joint sits at zero.
fn check_mass_matrix(free_root: bool) {
    let mut w = PhysicsWorld {
        gravity: Vector::ZERO,
        ..PhysicsWorld::default()
    };
    w.integration_parameters.dt = 0.001;
    // Bodies without colliders (nothing touches), their mass given directly: principal
    // inertias of unequal size, each link's centre of mass off its axis.
    let mprops = |com: Vector, mass: f32, inertia: Vector| {
        RigidBodyBuilder::dynamic()
            .additional_mass_properties(MassProperties::new(com, mass, inertia))
    };
    let root = w.bodies.insert(if free_root {
        mprops(Vector::ZERO, 1.3, Vector::new(0.002, 0.003, 0.004))
    } else {
        RigidBodyBuilder::fixed()
    });
    // (parent, joint, half length, mass): links along x, anchored at their ends.
    let x = Vector::X;
    let revolute =
        |axis: Vector| -> GenericJoint { RevoluteJointBuilder::new(axis).build().into() };
    let specs: [(usize, GenericJoint, f32, f32); 5] = [
        (0, revolute(Vector::Y), 0.08, 0.4),
        (1, revolute(Vector::Z), 0.06, 0.3),
        (2, SphericalJointBuilder::new().build().into(), 0.05, 0.2),
        (0, revolute(Vector::Z), 0.07, 0.5),
        (4, revolute(Vector::X), 0.04, 0.25),
    ];
    let mut bodies = vec![root];
    let mut handle = None;
    for (i, (parent, joint, half, mass)) in specs.iter().enumerate() {
        let body = w.bodies.insert(mprops(
            Vector::new(0.1 * half, 0.01, -0.005 * i as f32),
            *mass,
            Vector::new(0.0004 * mass, 0.01 * mass * half, 0.008 * mass * half),
        ));
        // Anchors at the links' ends, 0.05 m from the root's centre, the second branch to
        // its −x side (any layout serves: nothing collides).
        let parent_half = if *parent == 0 {
            0.05
        } else {
            specs[parent - 1].2
        };
        let side = if i == 3 { -1.0 } else { 1.0 };
        let mut joint = *joint;
        joint
            .set_local_anchor1(x * (side * parent_half))
            .set_local_anchor2(x * (-side * half));
        handle = w
            .multibody_joints
            .insert(bodies[*parent], body, joint, true);
        assert!(handle.is_some(), "link {i} joins the multibody");
        bodies.push(body);
    }
    let handle = handle.expect("a multibody");
    // (The first step settles the root: a dynamic root gains its six free DoFs then.)
    w.step();
    {
        let (mb, _) = w.multibody_joints.get_mut(handle).expect("the multibody");
        mb.damping_mut().fill(0.0);
        let n = mb.ndofs();
        assert_eq!(n, if free_root { 6 } else { 0 } + 1 + 1 + 3 + 1 + 1);
        let mut v = mb.generalized_velocity_mut();
        for j in 0..n {
            v[j] = 0.7 * ((j as f32) * 1.37).sin() + 0.3;
        }
    }
    for _ in 0..300 {
        w.step();
    }
    let (mb, _) = w.multibody_joints.get_mut(handle).expect("the multibody");
    let n = mb.ndofs();
    // M at the current pose (dt = 0: no damping or spring terms; armature 0).
    let diag_inv = mb.dof_inverse_inertia(&w.bodies);
    let energy = |q: &bevy_rapier3d::rapier::na::DVector<f32>| -> f64 {
        (0..mb.num_links())
            .map(|i| {
                let rb = &w.bodies[mb.link(i).expect("a link").rigid_body_handle()];
                let vel = mb.body_jacobian(i) * q;
                let lin = Vector::new(vel[0], vel[1], vel[2]);
                let ang = Vector::new(vel[3], vel[4], vel[5]);
                let inertia = rb.mass_properties().effective_angular_inertia();
                (rb.mass() * lin.length_squared() + ang.dot(inertia * ang)) as f64
            })
            .sum()
    };
    for trial in 0..6 {
        let b = bevy_rapier3d::rapier::na::DVector::<f32>::from_fn(n, |j, _| {
            ((j * 7 + trial * 13) as f32 * 0.91).cos()
        });
        let mut x = b.clone();
        assert!(mb.inv_augmented_mass().solve_mut(&mut x));
        // xᵀ·M·x with M·x = b, against the bodies' kinetic energy (twice it).
        let by_matrix = x.dot(&b) as f64;
        let by_bodies = energy(&x);
        assert!(
            (by_matrix - by_bodies).abs() <= 2e-4 * by_bodies.abs(),
            "free root {free_root}, trial {trial}: xᵀMx {by_matrix} vs Σ bodies {by_bodies}"
        );
    }
    for j in 0..n {
        let explicit = mb.inv_augmented_mass_diagonal(j).expect("a factorization");
        assert!(
            (explicit - diag_inv[j]).abs() <= 1e-4 * diag_inv[j].abs(),
            "(M⁻¹)_{j}{j}: explicit {explicit} vs LU {}",
            diag_inv[j]
        );
    }
}

/// A 12-link chain of capsules hanging from a fixed base by revolute joints (axes
/// alternating y and z, as the snake's pitch and yaw), each with a soft position motor
/// of bounded torque and ±0.3 rad limits, let go horizontal and stepped `steps` times
/// (1 kHz, 4 PGS iterations) with `joint_interleave`: every body's pose after each step,
/// as bits, and whether any limit row ever pushed.
fn hanging_chain(joint_interleave: usize, steps: usize) -> (Vec<Vec<u32>>, bool) {
    let mut w = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        ..PhysicsWorld::default()
    };
    w.integration_parameters.dt = 0.001;
    w.integration_parameters.num_internal_pgs_iterations = 4;
    // On this test's thread only (the steps run on the caller's thread).
    bevy_rapier3d::rapier::dynamics::set_joint_interleave(joint_interleave);
    let half = 0.03;
    let mut parent = w.bodies.insert(RigidBodyBuilder::fixed());
    let mut links = Vec::new();
    for i in 0..12 {
        let x = (2 * i + 1) as f32 * half;
        let link = w
            .bodies
            .insert(RigidBodyBuilder::dynamic().translation(Vector::new(x, 0.0, 0.0)));
        w.colliders.insert_with_parent(
            ColliderBuilder::capsule_x(half, 0.02).density(1000.0),
            link,
            &mut w.bodies,
        );
        let axis = if i % 2 == 0 { Vector::Y } else { Vector::Z };
        let anchor1 = if i == 0 {
            Vector::ZERO
        } else {
            Vector::X * half
        };
        let joint = RevoluteJointBuilder::new(axis)
            .local_anchor1(anchor1)
            .local_anchor2(Vector::X * -half)
            .limits([-0.3, 0.3])
            .motor_position(0.05, 2.0, 0.05)
            .motor_max_force(0.5)
            .contacts_enabled(false)
            .build();
        w.impulse_joints.insert(parent, link, joint, true);
        links.push(link);
        parent = link;
    }
    let mut limit_pushed = false;
    let poses = (0..steps)
        .map(|_| {
            w.step();
            limit_pushed |= w
                .impulse_joints
                .iter()
                .any(|(_, j)| j.data.limits.iter().any(|l| l.impulse != 0.0));
            links
                .iter()
                .flat_map(|l| {
                    let p = w.bodies[*l].position();
                    let (t, r) = (p.translation, p.rotation);
                    [t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(f32::to_bits)
                })
                .collect()
        })
        .collect();
    bevy_rapier3d::rapier::dynamics::set_joint_interleave(4);
    (poses, limit_pushed)
}

/// Four capsule pendulums on a fixed base, each on a revolute joint about y with ±lim
/// limits (0.2, 0.5, 0.8, 1.1 rad) and a soft position motor of bounded torque whose
/// target is changed every step through `motors_mut` (as the servos' are), let go
/// horizontal and stepped `steps` times (1 kHz, one substep of 4 PGS iterations). The
/// four joints share no dynamic body, so they are one color of four: with `wide`
/// (`GenericJoint::wide_rows`, the vendored rapier's patch 10) one SIMD chunk, without it
/// rapier's own scalar rows. Every body's position after each step, and whether a limit
/// and a saturated motor pushed.
fn pendulums(wide: bool, steps: usize) -> (Vec<Vec<f32>>, bool, bool) {
    let mut w = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        ..PhysicsWorld::default()
    };
    w.integration_parameters.dt = 0.001;
    w.integration_parameters.num_internal_pgs_iterations = 4;
    // One substep, as the scenes' (`sim.solver_iterations`): a row's impulse bound is
    // then max_force·dt.
    w.integration_parameters.num_solver_iterations = 1;
    let half = 0.05;
    let max_torque = |i: usize| 0.05 + 0.05 * i as f32;
    let base = w.bodies.insert(RigidBodyBuilder::fixed());
    let mut links = Vec::new();
    let mut joints = Vec::new();
    for i in 0..4 {
        let y = i as f32 * 0.2;
        let link = w
            .bodies
            .insert(RigidBodyBuilder::dynamic().translation(Vector::new(half, y, 0.0)));
        w.colliders.insert_with_parent(
            ColliderBuilder::capsule_x(half, 0.02).density(1000.0),
            link,
            &mut w.bodies,
        );
        let lim = 0.2 + 0.3 * i as f32;
        let mut joint: GenericJoint = RevoluteJointBuilder::new(Vector::Y)
            .local_anchor1(Vector::new(0.0, y, 0.0))
            .local_anchor2(Vector::X * -half)
            .limits([-lim, lim])
            .motor_model(MotorModel::ForceBased)
            .motor_position(0.0, 0.5, 0.02)
            .motor_max_force(max_torque(i))
            .contacts_enabled(false)
            .build()
            .into();
        joint.wide_rows = wide;
        joints.push(w.impulse_joints.insert(base, link, joint, true));
        links.push(link);
    }
    let (mut limit_pushed, mut saturated) = (false, false);
    let out = (0..steps)
        .map(|step| {
            for (i, h) in joints.iter().enumerate() {
                if let Some(m) = w.impulse_joints.motors_mut(*h) {
                    let m = &mut m[JointAxis::AngX as usize];
                    m.target_pos = 0.6 * ((step as f32) * 0.004 + i as f32).sin();
                    m.stiffness = 0.5 + 0.1 * i as f32;
                }
            }
            w.step();
            for (i, h) in joints.iter().enumerate() {
                let Some(j) = w.impulse_joints.get(*h).map(|j| j.data) else {
                    continue;
                };
                limit_pushed |= j.limits[JointAxis::AngX as usize].impulse != 0.0;
                let max = max_torque(i) * 0.001;
                let imp = j.motors[JointAxis::AngX as usize].impulse.abs();
                saturated |= (imp - max).abs() < 1e-9;
            }
            links
                .iter()
                .flat_map(|l| {
                    let t = w.bodies[*l].translation();
                    [t.x, t.y, t.z]
                })
                .collect()
        })
        .collect();
    (out, limit_pushed, saturated)
}

/// The vendored rapier's patch 10: a small color of joints with an AngX motor and
/// limits solved as one SIMD chunk gives rapier's scalar rows' results to rounding
/// (they are the same rows, computed four lanes at a time), motors changed every step
/// included. Not chaotic (each pendulum alone, damped by its motor), so rounding stays
/// rounding: within 10 µm over 1.5 s, while some step differs in its bits (the wide
/// path really ran).
#[test]
fn wide_joint_rows_match_rapiers_scalar_rows() {
    let (scalar, limit_pushed, saturated) = pendulums(false, 1500);
    assert!(limit_pushed, "no limit engaged: limit rows not covered");
    assert!(saturated, "no motor saturated: motor bounds not covered");
    let swing = scalar.iter().map(|p| p[2].abs()).fold(0.0f32, f32::max);
    assert!(swing > 0.01, "the pendulums did not swing ({swing} m)");
    let (wide, _, _) = pendulums(true, 1500);
    let mut differs = false;
    for (step, (a, b)) in scalar.iter().zip(&wide).enumerate() {
        let d = a
            .iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0f32, f32::max);
        assert!(
            d < 1e-5,
            "step {step}: wide and scalar rows differ by {d} m"
        );
        differs |= a != b;
    }
    assert!(differs, "bit-identical: the SIMD chunk was not used");
}

/// The vendored rapier's patch 9 (`vendor/rapier3d-patches/`): solving the rows
/// of body-disjoint joints in turn gives exactly rapier's own order's results, bit for
/// bit, on a chain whose motors saturate and whose limits engage.
#[test]
fn interleaved_joint_rows_give_rapiers_results_bit_for_bit() {
    let (sequential, limit_pushed) = hanging_chain(1, 400);
    assert!(
        limit_pushed,
        "no limit engaged: the test would not cover limit rows"
    );
    let tip_drop = -f32::from_bits(sequential[399][11 * 7 + 2]);
    assert!(
        tip_drop > 0.05,
        "the chain did not swing (tip {tip_drop} m down)"
    );
    for n in [2, 4, 8] {
        let (interleaved, _) = hanging_chain(n, 400);
        for (step, (a, b)) in sequential.iter().zip(&interleaved).enumerate() {
            assert!(
                a == b,
                "joint_interleave {n}: poses differ after step {step}"
            );
        }
    }
}

#[test]
fn the_multibody_mass_matrix_is_the_bodies_kinetic_energy() {
    check_mass_matrix(true);
    check_mass_matrix(false);
}

#[test]
fn the_scene_skin_is_on_every_link_and_never_on_the_pipes() {
    let mut scene = Scene::paper();
    let gait = Gait::new(&scene, Direction::Up, 0.0, 0.0);
    let springs = |scene: &Scene| {
        let w = SimWorld::new(scene, &gait.start_polyline(), &WorldVariation::default());
        let mut links = Vec::new();
        let mut pipes = Vec::new();
        for (_, c) in w.world.colliders.iter() {
            let fixed = c.parent().is_some_and(|b| w.world.bodies[b].is_fixed());
            let spring = c.contact_spring().map(|s| (s.stiffness, s.damping));
            if fixed {
                pipes.push(spring)
            } else {
                links.push(spring)
            }
        }
        (links, pipes)
    };
    let (links, pipes) = springs(&scene);
    assert_eq!(links.len(), 25);
    assert!(
        links.iter().chain(&pipes).all(Option::is_none),
        "rigid by default"
    );
    scene.sim.skin_stiffness_npm = 20_000.0;
    scene.sim.skin_damping_nspm = 30.0;
    let (links, pipes) = springs(&scene);
    assert!(
        links.iter().all(|s| *s == Some((20_000.0, 30.0))),
        "{links:?}"
    );
    assert!(pipes.iter().all(Option::is_none));
}

#[test]
fn the_skin_rings_as_a_damped_spring() {
    // A mass let go on a Kelvin–Voigt spring under gravity, by hand: m = 1 kg,
    // k = 2000 N/m, c = 10 N·s/m: ω = √(k/m) = 44.72 rad/s, ζ = c/(2√(km)) = 0.1118,
    // ω_d = ω√(1 − ζ²) = 44.44 rad/s; the first peak comes at π/ω_d = 70.7 ms, at
    // 1 + exp(−ζπ/√(1 − ζ²)) = 1.702 times the static depth mg/k.
    let (m, k, c, g) = (1.0f64, 2000.0f64, 10.0f64, 9.81f64);
    let omega = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    let omega_d = omega * (1.0 - zeta * zeta).sqrt();
    let t_peak = std::f64::consts::PI / omega_d;
    let overshoot = 1.0 + (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
    let static_depth = m * g / k;
    for multibody in [false, true] {
        let d = depths(Some((k as f32, c as f32)), multibody, 150);
        let (i, peak) = d
            .iter()
            .enumerate()
            .fold((0, f32::MIN), |a, (i, &x)| if x > a.1 { (i, x) } else { a });
        let t = (i + 1) as f64 * 0.001;
        assert!(
            (t - t_peak).abs() < 0.05 * t_peak,
            "multibody {multibody}: peak at {t} s, by hand {t_peak} s"
        );
        let ratio = peak as f64 / static_depth;
        assert!(
            (ratio - overshoot).abs() < 0.03 * overshoot,
            "multibody {multibody}: peak {ratio}× the static depth, by hand {overshoot}×"
        );
    }
}

#[test]
fn the_skin_sinks_in_by_weight_over_stiffness() {
    // Hooke's law by hand: 1 kg · 9.81 m/s² on the one contact point sinks the skin
    // 9.81 N / k, on either kind of joint and whatever the damping.
    for multibody in [false, true] {
        let rigid = resting_depth(None, multibody);
        assert!(rigid.abs() < 0.002, "rigid contact {rigid} m deep");
        for (k, c) in [
            (2_000.0, 10.0),
            (2_000.0, 100.0),
            (20_000.0, 100.0),
            (50_000.0, 500.0),
        ] {
            let sunk = resting_depth(Some((k, c)), multibody);
            let hooke = 9.81 / k;
            assert!(
                (sunk - hooke).abs() < 0.03 * hooke,
                "k = {k} N/m, c = {c} N·s/m (multibody {multibody}): sank {sunk} m, Hooke's law {hooke} m"
            );
        }
    }
}

#[test]
fn the_deepest_penetration_is_found_whichever_pipe_and_link_it_is() {
    let scene = Scene::paper();
    let gait = Gait::new(&scene, Direction::Up, 0.0, 0.0);
    let mut w = SimWorld::new(&scene, &gait.start_polyline(), &WorldVariation::default());
    // R = r_p + r_r = 0.04455 + 0.051 m: a link lying along y at height z_k + R − δ right
    // over pipe k's axis is δ inside it. Link 3 goes 8 mm into pipe 2, link 10 9 mm into
    // pipe 7 (deeper than anything the start pose has, < 6 mm), then link 10 is moved
    // 1 m out of the rack sideways and link 3's pipe is the deepest again.
    let r = scene.rack.pipe_radius_m + scene.robot.radius_m;
    let put = |w: &mut SimWorld, link: usize, pipe: usize, depth: f64, aside: f64| {
        let p = w.pipes[pipe];
        let body = &mut w.world.bodies[w.links[link].body];
        body.set_rotation(Rotation::IDENTITY, false);
        body.set_translation(v(p.y + aside, p.z + r - depth), false);
    };
    put(&mut w, 3, 2, 0.008, 0.0);
    put(&mut w, 10, 7, 0.009, 0.0);
    let (link, pipe, depth) = w.deepest_penetration();
    assert_eq!((link, pipe), (10, 7));
    assert!((depth - 0.009).abs() < 1e-6, "{depth}");
    put(&mut w, 10, 7, 0.009, 1.0);
    let (link, pipe, depth) = w.deepest_penetration();
    assert_eq!((link, pipe), (3, 2));
    assert!((depth - 0.008).abs() < 1e-6, "{depth}");
}

#[test]
fn built_on_the_start_pose_with_matching_joint_angles() {
    let scene = Scene::paper();
    let gait = Gait::new(&scene, Direction::Up, 0.0, 0.0);
    let w = SimWorld::new(&scene, &gait.start_polyline(), &WorldVariation::default());
    assert_eq!(w.joint_count(), 24);
    for j in 0..24 {
        let (a, r) = w.joint_state(j);
        assert!(
            (a - gait.start_angles()[j]).abs() < 1e-4,
            "joint {j}: {a} vs {}",
            gait.start_angles()[j]
        );
        assert_eq!(r, 0.0);
    }
    // No joint gap, and the inscribed polyline sits at most a few mm into the clearance.
    assert!(w.largest_joint_gap().1 < 1e-5);
    let (_, _, depth) = w.deepest_penetration();
    assert!(depth < 0.006, "{depth}");
    // The head is the body's front: above the tail for the up start.
    assert!(w.head()[2] > w.tail()[2] + 0.8);
}

/// A pendulum (0.1 m, 1 kg at its tip) on one revolute joint with a velocity motor whose
/// target changes every step, set through `motors_mut` (the vendored rapier's patch 1: no
/// re-stage) or through `get_mut` (rapier's own way, which re-stages every joint), or held
/// at its first value: the tip's angle after each of `steps` steps (on a multibody joint,
/// a servo's position motor instead: the link's rate of turn).
fn motor_driven(how: &str, multibody: bool, steps: usize) -> Vec<f32> {
    let mut w = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -9.81),
        ..PhysicsWorld::default()
    };
    w.integration_parameters.dt = 0.001;
    let base = w.bodies.insert(RigidBodyBuilder::fixed());
    let link = w
        .bodies
        .insert(RigidBodyBuilder::dynamic().translation(Vector::new(0.1, 0.0, 0.0)));
    w.colliders
        .insert_with_parent(ColliderBuilder::ball(0.01).mass(1.0), link, &mut w.bodies);
    let joint = |target_vel: f32| -> GenericJoint {
        RevoluteJointBuilder::new(Vector::Y)
            .local_anchor2(Vector::X * -0.1)
            .motor_model(MotorModel::ForceBased)
            .motor_velocity(target_vel, 5.0)
            .motor_max_force(10.0)
            .contacts_enabled(false)
            .build()
            .into()
    };
    let target = |step: usize| 2.0 * ((step as f32) * 0.01).sin();
    if multibody {
        // A servo's spring–damper: soft, as pipesnake's gear motors are.
        let servo: GenericJoint = RevoluteJointBuilder::new(Vector::Y)
            .local_anchor2(Vector::X * -0.1)
            .motor_model(MotorModel::ForceBased)
            .motor_position(0.0, 0.5, 0.02)
            .motor_max_force(1000.0)
            .contacts_enabled(false)
            .build()
            .into();
        // Several PGS iterations a step, as the scenes' (`sim.pgs_iterations`).
        w.integration_parameters.num_internal_pgs_iterations = 4;
        w.multibody_joints
            .insert(base, link, servo, true)
            .expect("a one-link multibody");
    } else {
        let h = w.impulse_joints.insert(base, link, joint(target(0)), true);
        return (0..steps)
            .map(|step| {
                match how {
                    "motors_mut" => {
                        if let Some(m) = w.impulse_joints.motors_mut(h) {
                            m[JointAxis::AngX as usize].target_vel = target(step);
                        }
                    }
                    "get_mut" => {
                        if let Some(j) = w.impulse_joints.get_mut(h, false) {
                            j.data.motors[JointAxis::AngX as usize].target_vel = target(step);
                        }
                    }
                    _ => {}
                }
                w.step();
                let p = w.bodies[link].translation();
                p.z.atan2(p.x)
            })
            .collect();
    }
    // The multibody pendulum: its rate of turn, rad/s.
    (0..steps)
        .map(|_| {
            w.step();
            w.bodies[link].angvel().length()
        })
        .collect()
}

/// The vendored rapier's patch 1: a motor changed through `motors_mut` acts from the next
/// step, exactly as one changed through `get_mut` (which re-stages the solver's joints):
/// the same trajectory bit for bit, and not the one of a motor left at its first target
/// (without the patch's refresh of the recycled builders it is that one: measured with the
/// refresh removed).
#[test]
fn motors_changed_without_a_restage_act_from_the_next_step() {
    let (fast, slow, held) = (
        motor_driven("motors_mut", false, 800),
        motor_driven("get_mut", false, 800),
        motor_driven("held", false, 800),
    );
    assert_eq!(fast, slow);
    let apart = fast
        .iter()
        .zip(&held)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max);
    assert!(
        apart > 0.05,
        "the changed motor made no difference: {apart} rad"
    );
}

/// The vendored rapier's patch 3: a soft (force-based) motor on a multibody joint — a
/// servo's spring–damper (0.5 N·m/rad, 0.02 N·m·s/rad: its softness 1/(h²k + hc) ≈ 4.9·10⁴
/// against the row's effective mass 1/I = 100) — is solved as a soft row: the pendulum let
/// go level swings no faster than a free fall allows. Without the patch each PGS iteration
/// multiplied the motor's impulse by 1 − cfm/lhs ≈ −487 (clamped only by its bound) and the
/// link spun at 26 rad/s (measured with the patch reverted).
#[test]
fn a_soft_motor_on_a_multibody_joint_stays_bounded() {
    // Let go level, it falls and swings: no faster than a free fall from level gives,
    // √(2g/L) = 14 rad/s.
    let rates = motor_driven("held", true, 2000);
    let fastest = rates.iter().fold(0.0f32, |m, r| m.max(*r));
    assert!(fastest.is_finite() && fastest < 14.1, "{fastest} rad/s");
    assert!(fastest > 1.0, "it did not swing: {fastest} rad/s");
}
