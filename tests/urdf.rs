//! `pipesnake urdf`: the URDF parses (the `urdf-rs` crate, as ROS's tools read it) and
//! matches the scene — links, joints, limits, masses — and each link's inertia is the one
//! parry (rapier's geometry) works out for the same capsule.

use bevy_rapier3d::rapier::math::Vector;
use bevy_rapier3d::rapier::parry::mass_properties::MassProperties;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_pipesnake");

fn urdf(args: &[&str]) -> (String, urdf_rs::Robot) {
    let out = Command::new(BIN).arg("urdf").args(args).output().unwrap();
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8(out.stdout).unwrap();
    let robot = urdf_rs::read_from_string(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    (text, robot)
}

#[test]
fn the_urdf_is_the_papers_robot() {
    let _shared = crate::common::shared();
    let (text, robot) = urdf(&[]);
    assert_eq!(robot.name, "pipesnake");
    assert_eq!(robot.links.len(), 25);
    assert_eq!(robot.joints.len(), 24);
    // Table 2: 3 kg in all, θ_max = 1.57 rad, τ_max = 4.8 N·m; 60 mm between joints.
    let mass: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
    assert!((mass - 3.0).abs() < 1e-9, "{mass}");
    for (j, joint) in robot.joints.iter().enumerate() {
        assert!(matches!(joint.joint_type, urdf_rs::JointType::Revolute));
        assert_eq!(joint.parent.link, format!("link{j:02}"));
        assert_eq!(joint.child.link, format!("link{:02}", j + 1));
        let axis = if j % 2 == 0 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        };
        assert_eq!(*joint.axis.xyz, axis, "{}", joint.name);
        assert_eq!((joint.limit.lower, joint.limit.upper), (-1.57, 1.57));
        assert_eq!(joint.limit.effort, 4.8);
        // The factory Velocity Limit, 130 × 0.229 rev/min.
        assert!((joint.limit.velocity - 130.0 * 0.229 * std::f64::consts::TAU / 60.0).abs() < 1e-9);
        assert!((joint.origin.xyz[1] - 0.06).abs() < 1e-12, "{}", joint.name);
    }
    assert_eq!(robot.joints[4].name, "j04_pitch");
    assert_eq!(robot.joints[5].name, "j05_yaw");
    // The body: 25 links of 60 mm (the paper's scene), 1.5 m.
    let length: f64 = robot.joints.iter().map(|j| j.origin.xyz[1]).sum::<f64>() + 0.06;
    assert!((length - 1.5).abs() < 1e-9);
    // Collision: a cylinder and two spheres of the trunk radius, 51 mm.
    for l in &robot.links {
        assert_eq!(l.collision.len(), 3, "{}", l.name);
        assert!(l.collision.iter().all(|c| match &c.geometry {
            urdf_rs::Geometry::Cylinder { radius, length } => *radius == 0.051 && *length == 0.06,
            urdf_rs::Geometry::Sphere { radius } => *radius == 0.051,
            _ => false,
        }));
    }
    // The ros2_control block: 24 servos, IDs 1-24, current-based position mode.
    assert!(
        text.contains("<plugin>dynamixel_hardware_interface/DynamixelHardwareInterface</plugin>")
    );
    assert!(text.contains("<param name=\"port_name\">/tmp/pipesnake-bus</param>"));
    for id in 1..=24 {
        assert!(
            text.contains(&format!("<param name=\"ID\">{id}</param>")),
            "{id}"
        );
    }
    assert_eq!(
        text.matches("<param name=\"Operating Mode\">5</param>")
            .count(),
        24
    );
}

#[test]
fn each_link_has_the_inertia_parry_gives_its_capsule() {
    let _shared = crate::common::shared();
    let (_, robot) = urdf(&[]);
    let (m, h, r) = (0.12f64, 0.06f64, 0.051f64);
    // parry, at unit density, scaled to the link's mass (f32).
    let p = MassProperties::from_capsule(
        1.0,
        Vector::new(0.0, -(h / 2.0) as f32, 0.0),
        Vector::new(0.0, (h / 2.0) as f32, 0.0),
        r as f32,
    );
    let scale = m / p.mass() as f64;
    let i = p.principal_inertia();
    let (transverse, axial) = (i.x as f64 * scale, i.y as f64 * scale);
    for l in &robot.links {
        let got = &l.inertial.inertia;
        assert!((l.inertial.mass.value - m).abs() < 1e-12);
        assert!(
            (got.ixx - transverse).abs() < 1e-5 * transverse,
            "{} {transverse}",
            got.ixx
        );
        assert!((got.izz - transverse).abs() < 1e-5 * transverse);
        assert!(
            (got.iyy - axial).abs() < 1e-5 * axial,
            "{} {axial}",
            got.iyy
        );
        assert_eq!((got.ixy, got.ixz, got.iyz), (0.0, 0.0, 0.0));
        // Its centre of mass is the segment's middle.
        assert!((l.inertial.origin.xyz[1] - h / 2.0).abs() < 1e-12);
    }
}

#[test]
fn the_urdf_follows_the_scene_and_writes_its_file() {
    let _shared = crate::common::shared();
    let (_, robot) = urdf(&[
        "--set",
        "robot.n=6",
        "--set",
        "robot.theta_max_rad=1.2",
        "--port",
        "/dev/ttyUSB0",
    ]);
    assert_eq!((robot.links.len(), robot.joints.len()), (13, 12));
    assert!(robot.joints.iter().all(|j| j.limit.upper == 1.2));
    let dir = crate::common::scratch("urdf");
    let file = dir.join("robot.urdf");
    let o = Command::new(BIN)
        .args(["urdf", "--out", file.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success() && o.stdout.is_empty(), "{o:?}");
    assert_eq!(urdf_rs::read_file(&file).unwrap().joints.len(), 24);
    // Bad input: one line, exit 2, no file.
    let bad = dir.join("bad.urdf");
    let o = Command::new(BIN)
        .args(["urdf", "--set", "robot.n=0", "--out", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(!bad.exists());
}
