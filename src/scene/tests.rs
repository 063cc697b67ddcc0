use super::*;

fn load(text: &str) -> Result<Scene, SceneError> {
    Scene::from_bytes(text.as_bytes(), "t.ron")
}

fn err(text: &str) -> SceneError {
    load(text).expect_err("scene should be rejected")
}

#[test]
fn defaults_are_the_paper_tables() {
    let s = Scene::paper();
    assert_eq!(s.robot.n, 12);
    assert_eq!(s.robot.links(), 25);
    assert!((s.robot.length_m() - 1.5).abs() < 1e-12);
    assert!((s.rack.pitch_m() - 0.2216).abs() < 1e-12);
    assert!((s.omega_lambda_rad_per_m() - 15.58).abs() < 1e-12);
    assert!((s.eq3_omega_lambda_rad_per_m() - 14.177).abs() < 1e-3);
    assert!((s.amplitude_rad() - 0.09555).abs() < 1e-12);
    assert!((s.wave_speed_mps() - 0.0558).abs() < 1e-4);
    assert!(s.validate("default").is_ok());
    // The defaults' servo constants are the register, datasheet and current-limit
    // conversions: R = 14.8 V / 1.5 A, k_e = 14.8 V / 37 rpm, and the position-mode gain is
    // register 900 at full PWM's stall torque k_t·15 V/R.
    assert!((s.servo.resistance_ohm - 14.8 / 1.5).abs() < 1e-12);
    // The same as the family's datasheet electrics (servo::family).
    let (r, ke, _) = crate::servo::family::Family::Xh430W350.datasheet_electrics();
    assert_eq!(
        (s.servo.resistance_ohm, s.servo.back_emf_v_s_per_rad),
        (r, ke)
    );
    assert!(
        (s.servo.back_emf_v_s_per_rad - 14.8 / (37.0 * std::f64::consts::PI / 30.0)).abs() < 1e-12
    );
    let stall = s.servo.torque_constant_nm_per_a * 15.0 / s.servo.resistance_ohm;
    assert!((s.torque_basis().stall_torque_nm - stall).abs() < 1e-12);
    assert!((s.servo.position_mode_kp_nm_per_rad - s.torque_basis().kp_to_si(900)).abs() < 1e-9);
    assert_eq!(
        s.torque_basis()
            .kp_to_register(s.servo.position_mode_kp_nm_per_rad),
        900
    );
    // The actuator is the paper's own identification (Table 3, Eq. 7).
    assert_eq!(s.servo.armature_kgm2, s.controller.friction.inertia);
    assert_eq!(
        s.servo.friction.coulomb_nm,
        s.controller.friction.coulomb_nm
    );
    assert_eq!(
        s.servo.friction.viscous_nms_per_rad,
        s.controller.friction.damping
    );
    assert!((s.servo.torque_constant_nm_per_a - 4.8 / (648.0 * 0.00269)).abs() < 1e-3);
    // The default servo is the geared one, its rotor behind a gear that the stall torque
    // (k_t·15 V/R = 4.19 N·m) winds by less than one encoder count (2π/4096 rad).
    assert_eq!(s.servo.model, ServoModel::Geared);
    assert_eq!(s.sim.joints, JointKind::Rotor);
    assert!(stall / s.sim.gear_stiffness_nm_per_rad < 2.0 * std::f64::consts::PI / 4096.0);
}

#[test]
fn no_armature_is_refused_only_on_rotor_joints() {
    // A rotor without inertia cannot be integrated; the other techniques take armature 0,
    // and so does the ideal servo, which has no rotor.
    assert!(load("(servo: (armature_kgm2: 0.0))").is_err());
    // Whatever gave the armature: a BAM file's is checked the same way once applied.
    let mut s = Scene::paper();
    s.servo.bam_params = Some("mx106-m1.json".into());
    s.servo.armature_kgm2 = 0.0;
    assert_eq!(s.validate("t").unwrap_err().field(), "servo.armature_kgm2");
    for ok in [
        "(servo: (armature_kgm2: 0.0), sim: (joints: Multibody))",
        "(servo: (armature_kgm2: 0.0), sim: (joints: Impulse))",
        "(servo: (armature_kgm2: 0.0, model: Ideal))",
    ] {
        assert!(load(ok).is_ok(), "{ok}");
    }
}

#[test]
fn the_paper_scene_file_is_the_default_and_scenes_load() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes");
    let paper = Scene::load(std::path::Path::new(&format!("{dir}/paper.ron"))).unwrap();
    assert_eq!(paper, Scene::paper());
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "ron") {
            Scene::load(&p).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 4);
}

#[test]
fn partial_scene_takes_defaults() {
    let s = load("(rack: (gap_m: 0.2), controller: (ratio_r: 0.5))").unwrap();
    assert_eq!(s.rack.gap_m, 0.2);
    assert_eq!(s.controller.ratio_r, 0.5);
    assert_eq!(s.rack.pipes, 10);
    assert_eq!(s.robot, Robot::default());
    assert_eq!(load("()").unwrap(), Scene::paper());
}

#[test]
fn empty_and_truncated() {
    assert!(err("").to_string().contains("empty"));
    assert!(err("   \n").to_string().starts_with("t.ron: "));
    let e = err("(rack: (gap_m: 0.2)");
    assert!(e.to_string().starts_with("t.ron: "), "{e}");
    let e = err("(rack: (gap_m: ");
    assert!(e.to_string().contains("rack.gap_m"), "{e}");
}

#[test]
fn unknown_field_names_its_path() {
    let e = err("(rack: (gap_mm: 0.2))");
    assert_eq!(e.field(), "rack.gap_mm");
    assert!(e.to_string().contains("gap_mm"), "{e}");
    let e = err("(rocket: ())");
    assert!(e.to_string().contains("rocket"), "{e}");
}

#[test]
fn wrong_type_names_its_path() {
    let e = err("(robot: (radius_m: \"thick\"))");
    assert_eq!(e.field(), "robot.radius_m", "{e}");
    let e = err("(robot: (n: \"x\"))");
    assert_eq!(e.field(), "robot.n", "{e}");
    let e = err("(robot: (n: 12.5))");
    assert!(e.field().starts_with("robot"), "{e}");
    let e = err("(gait: (shape: Spiral))");
    assert_eq!(e.field(), "gait.shape", "{e}");
}

#[test]
fn bad_values_name_their_path() {
    let cases = [
        (
            "(robot: (radius_m: -0.05))",
            "robot.radius_m",
            "greater than zero",
        ),
        (
            "(robot: (link_spacing_m: 0.0))",
            "robot.link_spacing_m",
            "greater than zero",
        ),
        ("(robot: (mass_kg: NaN))", "robot.mass_kg", "finite"),
        ("(rack: (gap_m: inf))", "rack.gap_m", "finite"),
        (
            "(controller: (ratio_r: 1.5))",
            "controller.ratio_r",
            "[0, 1]",
        ),
        (
            "(controller: (ratio_r: -0.1))",
            "controller.ratio_r",
            "[0, 1]",
        ),
        (
            "(robot: (radius_m: 0.07))",
            "robot.radius_m",
            "does not fit",
        ),
        ("(robot: (theta_max_rad: 3.5))", "robot.theta_max_rad", "π"),
        ("(robot: (n: 0))", "robot.n", "1 to 64"),
        ("(rack: (pipes: 1))", "rack.pipes", "2 to 100"),
        (
            "(sim: (solver_iterations: 0))",
            "sim.solver_iterations",
            "1 to 64",
        ),
        (
            "(controller: (rate_hz: 5000))",
            "controller.rate_hz",
            "physics_hz",
        ),
        (
            "(gait: (torque_amplitude_nm: 6.0))",
            "gait.torque_amplitude_nm",
            "tau_max",
        ),
        (
            "(gait: (spatial_frequency: RadPerM(-1)))",
            "gait.spatial_frequency",
            "greater than zero",
        ),
        (
            "(gait: (amplitude: Rad(2.0)))",
            "gait.amplitude",
            "theta_max",
        ),
        (
            "(randomize: (friction: 0.9))",
            "randomize.friction",
            "negative friction",
        ),
        (
            "(sim: (gear_stiffness_nm_per_rad: 0.0))",
            "sim.gear_stiffness_nm_per_rad",
            "greater than zero",
        ),
        (
            "(sim: (gear_stiffness_nm_per_rad: NaN))",
            "sim.gear_stiffness_nm_per_rad",
            "finite",
        ),
        (
            "(servo: (armature_kgm2: 0.0))",
            "servo.armature_kgm2",
            "needs an armature above 0",
        ),
        (
            "(sim: (skin_stiffness_npm: -20000))",
            "sim.skin_stiffness_npm",
            "must not be negative",
        ),
        (
            "(sim: (skin_damping_nspm: NaN))",
            "sim.skin_damping_nspm",
            "finite",
        ),
        (
            "(controller: (admittance: (inertia: 0)))",
            "controller.admittance.inertia",
            "greater",
        ),
    ];
    for (text, field, reason) in cases {
        let e = err(text);
        assert_eq!(e.field(), field, "{text}: {e}");
        let msg = e.to_string();
        assert!(msg.contains(reason), "{text}: {msg}");
        assert!(msg.starts_with("t.ron: "), "{msg}");
        assert!(!msg.contains('\n'), "one line: {msg}");
    }
}

#[test]
fn never_panics_on_arbitrary_bytes() {
    let seeds: [&[u8]; 6] = [
        b"(robot: (n: 12))",
        b"\xff\xfe\x00",
        b"((((((((",
        b"(rack: (gap_m: 1e400))",
        b"[1, 2, 3]",
        b"(robot: (n: -3))",
    ];
    for s in seeds {
        let _ = Scene::from_bytes(s, "x");
    }
    // Every prefix and one-byte mutation of the paper scene file.
    let text = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/paper.ron")).unwrap();
    for cut in (0..text.len()).step_by(7) {
        let _ = Scene::from_bytes(&text[..cut], "x");
        let mut m = text.clone();
        m[cut] = m[cut].wrapping_add(13);
        let _ = Scene::from_bytes(&m, "x");
    }
}

#[test]
fn missing_file_is_an_io_error() {
    let e = Scene::load(std::path::Path::new("/nonexistent/scene.ron")).unwrap_err();
    assert!(matches!(e, SceneError::Io { .. }));
    assert!(
        e.to_string()
            .starts_with("/nonexistent/scene.ron: cannot read")
    );
}

#[test]
fn set_field_by_path() {
    let mut s = Scene::paper();
    s.set_field("rack.gap_m", "0.15", "--set").unwrap();
    assert_eq!(s.rack.gap_m, 0.15);
    s.set_field("rack.pipes", "8", "--set").unwrap();
    assert_eq!(s.rack.pipes, 8);
    s.set_field("gait.shape", "Paper", "--set").unwrap();
    assert_eq!(s.gait.shape, Shape::Paper);
    s.set_field("gait.spatial_frequency", "RadPerM(14.2)", "--set")
        .unwrap();
    assert_eq!(s.gait.spatial_frequency, SpatialFrequency::RadPerM(14.2));
    s.set_field("gait.spatial_frequency", "Eq3", "--set")
        .unwrap();
    assert_eq!(s.gait.spatial_frequency, SpatialFrequency::Eq3);
    let before = s.clone();
    for (path, value) in [
        ("rack.gapp", "1"),
        ("rack", "1"),
        ("controller.ratio_r", "1.5"),
        ("rack.pipes", "2.5"),
        ("rack.gap_m", "wide"),
    ] {
        let e = s.set_field(path, value, "--set").unwrap_err();
        assert!(e.to_string().contains(path), "{e}");
        assert_eq!(s, before, "a failed set leaves the scene unchanged");
    }
}

#[test]
fn apply_set_splits_at_the_first_equals_sign() {
    let mut s = Scene::paper();
    s.apply_set(" rack.gap_m =0.15", "--set").unwrap();
    assert_eq!(s.rack.gap_m, 0.15);
    let before = s.clone();
    let e = s.apply_set("rack.gap_m", "--set").unwrap_err();
    assert_eq!(e.to_string(), "--set: rack.gap_m: expected FIELD=VALUE");
    // `a=b=c`: the value is `b=c`, which is not a number.
    let e = s.apply_set("rack.gap_m=0.1=2", "--set").unwrap_err();
    assert!(e.to_string().contains("`0.1=2` is not a number"), "{e}");
    assert_eq!(s, before);
}

#[test]
fn a_file_without_end_is_refused_not_read_into_memory() {
    // /dev/zero never ends: the loader stops after MAX_FILE_BYTES (4 MiB).
    let e = Scene::load(std::path::Path::new("/dev/zero")).unwrap_err();
    assert!(e.to_string().contains("larger than 4 MiB"), "{e}");
    let e = Scene::paper()
        .apply_set("servo.bam_params=/dev/zero", "--set")
        .unwrap_err();
    assert!(e.to_string().contains("larger than 4 MiB"), "{e}");
    assert_eq!(e.field(), "servo.bam_params");
}

#[test]
fn overrides_that_hold_only_together_are_accepted_in_either_order() {
    // An armature of 0 is refused on rotor joints (the default) and allowed on multibody
    // joints: the scene is checked once, after every override.
    for sets in [
        ["servo.armature_kgm2=0", "sim.joints=Multibody"],
        ["sim.joints=Multibody", "servo.armature_kgm2=0"],
    ] {
        let mut s = Scene::paper();
        s.apply_sets(&sets, "--set").unwrap();
        assert_eq!(s.servo.armature_kgm2, 0.0);
        assert_eq!(s.sim.joints, JointKind::Multibody);
    }
    // Alone, the armature is refused, naming its field; so is a bad value among good ones,
    // and either way the scene is left as it was.
    let mut s = Scene::paper();
    let before = s.clone();
    let e = s
        .apply_sets(&["servo.armature_kgm2=0"], "--set")
        .unwrap_err();
    assert_eq!(e.field(), "servo.armature_kgm2");
    let e = s
        .apply_sets(&["sim.joints=Multibody", "rack.gap_m=wide"], "--set")
        .unwrap_err();
    assert_eq!(e.field(), "rack.gap_m");
    let e = s.apply_sets(&["rack.gap_m"], "--set").unwrap_err();
    assert_eq!(e.to_string(), "--set: rack.gap_m: expected FIELD=VALUE");
    assert_eq!(s, before);
}

#[test]
fn a_fraction_for_a_whole_number_field_says_so() {
    let e = err("(rack: (pipes: 10.5))").to_string();
    assert!(
        e.contains("a whole number is expected here, got 10.5"),
        "{e}"
    );
    assert!(!e.contains("Expected comma"), "{e}");
    // A plain syntax error keeps RON's words.
    let e = err("(rack: (pipes: 10 gap_m: 0.1))").to_string();
    assert!(!e.contains("whole number"), "{e}");
}

#[test]
fn a_bam_file_not_found_names_the_folder_it_was_looked_for_in() {
    let dir = std::env::temp_dir().join(format!("pipesnake-bamrel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("copied.ron");
    std::fs::write(
        &scene,
        "(servo: (bam_params: Some(\"../assets/bam/mx106-m1.json\")))",
    )
    .unwrap();
    let e = Scene::load(&scene).unwrap_err().to_string();
    assert!(
        e.contains("resolved from the scene file's folder")
            && e.contains(
                &dir.join("../assets/bam/mx106-m1.json")
                    .display()
                    .to_string()
            ),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
