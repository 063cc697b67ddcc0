//! Headless trials through the bevy app (no window, no GPU): what the physics issue
//! requires the simulator to show. Figures behind these seeds are in docs/fidelity.md and docs/physics.md.

use pipesnake::control::Mode;
use pipesnake::gait::Direction;
use pipesnake::scene::{Scene, Shape};
use pipesnake::sim::trial::{self, TrialResult, TrialSpec};

fn run(scene: &Scene, mode: Mode, direction: Direction, seed: u64) -> TrialResult {
    trial::run(&TrialSpec::new(scene.clone(), mode, direction, seed)).0
}

fn assert_valid(r: &TrialResult) {
    assert!(
        !["physics_nan", "link_in_pipe", "joint_torn"].contains(&r.end_reason.as_str()),
        "{r:?}"
    );
    assert!(
        r.max_penetration_m < 0.005,
        "link {:.1} mm inside a pipe: {r:?}",
        r.max_penetration_m * 1e3
    );
    assert!(
        r.max_joint_gap_m < 0.002,
        "joint pulled {:.2} mm apart: {r:?}",
        r.max_joint_gap_m * 1e3
    );
    assert!(r.travel_m.is_finite() && r.mean_load_nm.is_finite());
}

#[test]
fn hybrid_climbs_the_paper_rack_up_and_down() {
    let _shared = crate::common::shared();
    let scene = Scene::paper();
    for seed in 1..=4 {
        for direction in [Direction::Up, Direction::Down] {
            let r = run(&scene, Mode::Hybrid, direction, seed);
            assert!(r.reached_end, "{r:?}");
            assert_eq!(r.overloads, 0);
            assert!(r.travel_m >= r.course_travel_m);
            // At least 80 % of the no-slip speed of the woven shape, and of the paper's order.
            let v = r.mean_velocity_mps.expect("a climb to the end has a speed");
            assert!(v >= 0.8 * r.noslip_velocity_mps, "{r:?}");
            assert!((0.035..=0.065).contains(&v), "{r:?}");
            assert_valid(&r);
        }
    }
}

#[test]
fn position_control_overloads_before_the_top() {
    let _shared = crate::common::shared();
    // The paper: pure position control jams after the first cycle and the motors reset.
    // Here too: with the default randomization the stiff, full-torque servos overload.
    let scene = Scene::paper();
    for seed in 1..=3 {
        let r = run(&scene, Mode::Position, Direction::Up, seed);
        assert_eq!(r.end_reason, "overload", "{r:?}");
        assert!(r.overloads >= 1);
        assert!(r.travel_m < 0.5 * r.course_travel_m, "{r:?}");
        assert!(r.sim_seconds < 10.0, "{r:?}");
        assert_valid(&r);
    }
}

#[test]
fn physics_stays_valid_in_every_mode() {
    let _shared = crate::common::shared();
    let mut scene = Scene::paper();
    scene.sim.time_limit_s = 12.0;
    for mode in Mode::ALL {
        for direction in [Direction::Up, Direction::Down] {
            let r = run(&scene, mode, direction, 7);
            assert_valid(&r);
        }
    }
}

#[test]
fn same_seed_same_result() {
    let _shared = crate::common::shared();
    let mut scene = Scene::paper();
    scene.sim.time_limit_s = 6.0;
    let a = run(&scene, Mode::Hybrid, Direction::Up, 42);
    let b = run(&scene, Mode::Hybrid, Direction::Up, 42);
    let c = run(&scene, Mode::Hybrid, Direction::Up, 43);
    let strip = |mut r: TrialResult| {
        r.wall_seconds = 0.0;
        r
    };
    assert_eq!(strip(a.clone()), strip(b));
    assert_ne!(strip(a).travel_m, strip(c).travel_m);
}

#[test]
fn the_paper_literal_shape_jams() {
    let _shared = crate::common::shared();
    // Eq. 1-2 as written: A_θ = 0.0955 rad leaves the body nearly straight; it cannot weave.
    let mut scene = Scene::paper();
    scene.gait.shape = Shape::Paper;
    scene.sim.time_limit_s = 20.0;
    let r = run(&scene, Mode::Hybrid, Direction::Up, 1);
    assert!(!r.reached_end, "{r:?}");
    assert!(r.travel_m.abs() < 0.2, "{r:?}");
    assert_valid(&r);
    let r = run(&scene, Mode::Position, Direction::Up, 1);
    assert_eq!(r.end_reason, "overload", "{r:?}");
}

#[test]
fn table3_gains_cannot_hold_the_body() {
    let _shared = crate::common::shared();
    // Table 3's K_p^m = 1.8 read as N·m/rad: the body sags out of the weave and falls.
    let scene = Scene::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/table3-gains.ron"
    )))
    .unwrap();
    let r = run(&scene, Mode::Hybrid, Direction::Up, 1);
    assert_eq!(r.end_reason, "fell_out", "{r:?}");
}

#[test]
fn time_series_is_recorded_at_the_control_rate() {
    let _shared = crate::common::shared();
    let mut scene = Scene::paper();
    scene.sim.time_limit_s = 2.0;
    let mut spec = TrialSpec::new(scene, Mode::Hybrid, Direction::Up, 3);
    spec.record = true;
    let (r, samples) = trial::run(&spec);
    // 1 s settling + 2 s at 100 Hz.
    assert!(
        (samples.len() as f64 - 100.0 * r.sim_seconds).abs() <= 2.0,
        "{}",
        samples.len()
    );
    assert_eq!(samples[0].joints.len(), 24);
    let last = samples.last().unwrap();
    // The controller's goal stays within the robot's limits; the nominal follows the gait.
    for j in &last.joints {
        assert!(j.goal_angle.abs() <= 1.57 + 1e-9 && j.goal_torque.abs() <= 4.8 + 1e-9);
    }
}

#[test]
fn start_pose_is_clear_of_the_pipes() {
    let _shared = crate::common::shared();
    // Placed by hand: no link inside a pipe at t = 0, in the paper rack and a tight one.
    for gap in [0.1325, 0.12] {
        let mut scene = Scene::paper();
        scene.rack.gap_m = gap;
        for (seed, direction) in [(1, Direction::Up), (2, Direction::Down)] {
            let app = trial::headless_app(
                &TrialSpec::new(scene.clone(), Mode::Hybrid, direction, seed),
                1,
            );
            let world = &app.world().resource::<pipesnake::sim::Physics>().0;
            let (link, pipe, depth) = world.deepest_penetration();
            assert!(
                depth <= 0.0,
                "gap {gap}: link {link} {:.2} mm inside pipe {pipe}",
                depth * 1e3
            );
            assert!(world.largest_joint_gap().1 < 1e-5);
        }
    }
}

#[test]
fn frame_pacing_does_not_change_the_physics() {
    let _shared = crate::common::shared();
    // The viewer steps the fixed-step sim a varying number of times per frame; the physics
    // must come out the same as headless.
    let mut scene = Scene::paper();
    scene.sim.time_limit_s = 3.0;
    let spec = TrialSpec::new(scene, Mode::Hybrid, Direction::Up, 11);
    let finish = |steps_per_update: u32| {
        let mut app = trial::headless_app(&spec, steps_per_update);
        while app
            .world()
            .resource::<pipesnake::sim::TrialState>()
            .end
            .is_none()
        {
            app.update();
        }
        let mut r = trial::result(&app, 0.0);
        r.wall_seconds = 0.0;
        r
    };
    let a = finish(10);
    assert_eq!(a, finish(1));
    assert_eq!(a, finish(7));
}

/// The real robot's 3D pose in the viewer is estimated from its joint angles alone
/// (`robot::pose`). Here the simulator knows the truth: the estimate from the servos' noisy,
/// quantized present positions and the gait's no-slip prior must land on the true links.
#[test]
fn pose_from_joint_angles_matches_the_simulated_body() {
    let _shared = crate::common::shared();
    use pipesnake::robot::pose::PoseEstimator;
    use pipesnake::servo::units::pulses_to_rad;
    use pipesnake::sim::{Brain, Physics, Servos, TrialState};
    let scene = Scene::paper();
    for direction in [Direction::Up, Direction::Down] {
        let spec = TrialSpec::new(scene.clone(), Mode::Hybrid, direction, 1);
        let mut app = trial::headless_app(&spec, 100);
        let u0 = app.world().resource::<Brain>().gait.course.u_head_start;
        let mut est = PoseEstimator::new(&scene, u0);
        let (mut worst, mut sum, mut n, mut worst_rms) = (0.0f64, 0.0, 0, 0.0f64);
        // Every 0.5 s for 12 s: settling, the ramp and climbing two pipes.
        for _ in 0..24 {
            for _ in 0..5 {
                app.update();
            }
            let w = app.world();
            assert!(w.resource::<TrialState>().end.is_none());
            let angles: Vec<f64> = w
                .resource::<Servos>()
                .present
                .iter()
                .map(|p| pulses_to_rad(p.position))
                .collect();
            let brain = w.resource::<Brain>();
            let e = est.estimate(&angles, Some(brain.gait.nominal_u_head(&brain.clock)));
            let truth = w.resource::<Physics>().0.link_poses();
            for (a, b) in e.links.iter().zip(&truth) {
                let d = ((a.center[0] - b.center[0]).powi(2)
                    + (a.center[1] - b.center[1]).powi(2)
                    + (a.center[2] - b.center[2]).powi(2))
                .sqrt();
                worst = worst.max(d);
                sum += d;
                n += 1;
            }
            worst_rms = worst_rms.max(e.rms_m);
        }
        let mean = sum / n as f64;
        eprintln!(
            "{direction:?}: link centre error mean {:.1} mm, worst {:.1} mm; fit rms up to {:.1} mm",
            1e3 * mean,
            1e3 * worst,
            1e3 * worst_rms
        );
        // Measured (seed 1): mean 1.9 mm up, 2.3 mm down; worst link 6.6 / 8.5 mm. The backbone
        // fit alone (before `clear_of_pipes`) gave mean 9 mm, worst 7 cm where the body bulges
        // off the weave. A wrong branch of the backbone (half or a whole period off) would put
        // links 0.2–0.7 m away. (Seeds 2 and 3: mean ≤ 3.4 mm, worst ≤ 12 mm. Seed 0 going up
        // sticks and strains for seconds before it slips and falls: mean 47 mm there. docs/physics.md,
        // the bus section, "In the viewer".)
        assert!(
            mean < 0.005 && worst < 0.02,
            "{direction:?}: mean {mean} worst {worst}"
        );
    }
}

#[test]
fn the_geared_servo_keeps_the_physics_valid_and_deterministic() {
    let _shared = crate::common::shared();
    // The geared servo on rotor joints (the default), on multibody joints and on impulse
    // joints (its rows), every controller, 6 s of wave: the physics stays valid (no link in a
    // pipe, no joint torn, all finite), and the same seed gives the same trial to the bit.
    use pipesnake::scene::{JointKind, ServoModel};
    for joints in [JointKind::Rotor, JointKind::Multibody, JointKind::Impulse] {
        let mut scene = Scene::paper();
        scene.servo.model = ServoModel::Geared;
        scene.sim.joints = joints;
        for mode in Mode::ALL {
            let mut spec = TrialSpec::new(scene.clone(), mode, Direction::Up, 2);
            spec.seconds = Some(6.0);
            let a = trial::run(&spec).0;
            assert_valid(&a);
            let b = trial::run(&spec).0;
            assert_eq!(
                (
                    a.travel_m,
                    a.mean_load_nm,
                    a.end_reason.clone(),
                    a.physics_steps
                ),
                (
                    b.travel_m,
                    b.mean_load_nm,
                    b.end_reason.clone(),
                    b.physics_steps
                ),
                "{joints:?} {mode:?}"
            );
        }
    }
}
