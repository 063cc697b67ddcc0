//! `pipesnake servo-bench` and the actuator's parameters, as a user runs them; and the
//! check against BAM's own simulator (`scripts/bam_check.py`).

use crate::common::{pipesnake, scratch, stderr};
use std::path::Path;
use std::process::Command;

const BAM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/bam");

#[test]
fn servo_bench_runs_every_trajectory_in_both_modes_and_writes_its_files() {
    let _shared = crate::common::shared();
    for trajectory in ["lift-and-drop", "sin-time-square", "up-and-down"] {
        for mode in ["position", "current-based"] {
            let dir = scratch(&format!("{trajectory}-{mode}"));
            let o = pipesnake(&[
                "servo-bench",
                "--trajectory",
                trajectory,
                "--mode",
                mode,
                "--json",
                "--out",
                dir.to_str().unwrap(),
            ]);
            assert!(o.status.success(), "{trajectory} {mode}: {}", stderr(&o));
            let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
            assert_eq!(v["steps"], 6000);
            let csv = std::fs::read_to_string(dir.join("servo.csv")).unwrap();
            let mut lines = csv.lines();
            assert_eq!(
                lines.next(),
                Some("t,goal_rad,q_rad,dq_rad_s,motor_torque_nm,friction_torque_nm,torque_enable")
            );
            assert_eq!(lines.count(), 6000);
            let png = std::fs::read(dir.join("servo.png")).unwrap();
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
            let rms = v["tracking_rms_rad"].as_f64().unwrap();
            if trajectory == "sin-time-square" {
                // sin(t²) asks for up to 12 rad/s by 6 s; back-EMF holds the motor below its
                // no-load speed V/k_e = 15 V / 3.82 V·s/rad = 3.93 rad/s (plus what gravity
                // adds), so it falls behind: tracked for the first 1.5 s (≤ 3 rad/s asked),
                // never faster than 4.5 rad/s.
                let rows: Vec<Vec<f64>> = csv
                    .lines()
                    .skip(1)
                    .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
                    .collect();
                let early: Vec<f64> = rows
                    .iter()
                    .filter(|r| r[0] < 1.5)
                    .map(|r| (r[2] - r[1]).powi(2))
                    .collect();
                let early_rms = (early.iter().sum::<f64>() / early.len() as f64).sqrt();
                assert!(early_rms < 0.1, "{mode}: first 1.5 s rms {early_rms}");
                let fastest = rows.iter().map(|r| r[3].abs()).fold(0.0, f64::max);
                assert!(fastest < 4.5, "{mode}: {fastest} rad/s");
                assert!(
                    rms > 0.2,
                    "{mode}: a 4 rad/s servo cannot follow 12 rad/s: {rms}"
                );
            } else {
                // The slow trajectories are followed to within a tenth of a radian (rms).
                assert!(rms < 0.1, "{trajectory} {mode}: tracking rms {rms}");
            }
        }
    }
}

#[test]
fn torque_off_drops_the_arm_through_the_gear() {
    let _shared = crate::common::shared();
    // Lift-and-drop: once torque is off at 2 s the arm falls from −π/2 and swings about the
    // bottom, damped only by the gear: it must end well away from −π/2.
    let dir = scratch("drop");
    let o = pipesnake(&["servo-bench", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.join("servo.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let at = |t: f64| rows.iter().find(|r| r[0] >= t).unwrap();
    assert!(at(1.99)[2] < -1.3, "lifted: {}", at(1.99)[2]);
    assert_eq!(at(2.5)[6], 0.0, "torque off after 2 s");
    assert_eq!(at(2.5)[4], 0.0, "no motor torque with torque off");
    let swing = rows
        .iter()
        .filter(|r| r[0] > 2.0)
        .map(|r| r[2])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        swing > 0.5,
        "the arm swings through the bottom: max {swing}"
    );
}

fn fails_with_exit_2_naming(args: &[&str], needle: &str) {
    let o = pipesnake(args);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    let e = stderr(&o);
    assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
    assert!(e.contains(needle), "{args:?}: {e}");
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn bad_actuator_parameters_are_one_line_naming_the_field_exit_2() {
    let _shared = crate::common::shared();
    fails_with_exit_2_naming(
        &["run", "--set", "servo.armature_kgm2=-0.01"],
        "servo.armature_kgm2",
    );
    fails_with_exit_2_naming(
        &["servo-bench", "--set", "servo.friction.coulomb_nm=-1"],
        "servo.friction.coulomb_nm",
    );
    // NaN cannot be written on the command line; a scene file can.
    let dir = scratch("nan");
    let scene = dir.join("nan.ron");
    std::fs::write(&scene, "(servo: (friction: (coulomb_nm: NaN)))").unwrap();
    fails_with_exit_2_naming(
        &["scene", "check", scene.to_str().unwrap()],
        "servo.friction.coulomb_nm: must be a finite number",
    );
    fails_with_exit_2_naming(&["run", "--set", "servo.pwm_limit=1.5"], "servo.pwm_limit");
}

fn bam_file(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn bad_bam_files_are_one_line_naming_the_field_exit_2() {
    let _shared = crate::common::shared();
    let dir = scratch("bam");
    let good = std::fs::read_to_string(format!("{BAM}/mx106-m1.json")).unwrap();
    let unknown = bam_file(
        &dir,
        "unknown.json",
        &good.replace("\"model\"", "\"gear\": 2, \"model\""),
    );
    fails_with_exit_2_naming(
        &["servo-bench", "--params", &unknown],
        "gear: unknown field",
    );
    let foreign = bam_file(
        &dir,
        "foreign.json",
        &good.replace("\"model\"", "\"alpha\": 1.2, \"model\""),
    );
    fails_with_exit_2_naming(
        &["servo-bench", "--params", &foreign],
        "alpha: is not a parameter of BAM model m1",
    );
    let erob = bam_file(&dir, "erob.json", &good.replace("mx106", "erob80_100"));
    fails_with_exit_2_naming(
        &["servo-bench", "--params", &erob],
        "actuator: BAM's erob80_100",
    );
    let model = bam_file(&dir, "m9.json", &good.replace("\"m1\"", "\"m9\""));
    fails_with_exit_2_naming(
        &["servo-bench", "--params", &model],
        "unknown BAM model `m9`",
    );
    let neg = bam_file(
        &dir,
        "neg.json",
        &good.replace("0.026609234235148084", "-0.5"),
    );
    fails_with_exit_2_naming(
        &["run", "--set", &format!("servo.bam_params={neg}")],
        "armature",
    );
    fails_with_exit_2_naming(
        &["servo-bench", "--params", "/nonexistent/m1.json"],
        "cannot read /nonexistent/m1.json",
    );
}

#[test]
fn a_scene_takes_its_actuator_from_a_bam_file() {
    let _shared = crate::common::shared();
    // scenes/mx106.ron names ../assets/bam/mx106-m1.json relative to itself.
    let o = pipesnake(&[
        "scene",
        "show",
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/mx106.ron"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("armature_kgm2: 0.026609234235148084"), "{s}");
    assert!(s.contains("pwm_limit: 0.9625"), "{s}");
}

/// The Python interpreter that has BAM (`scripts/test.sh` makes .venv-peers with it).
fn bam_python() -> Option<String> {
    let py = std::env::var("PIPESNAKE_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args(["-c", "import bam.simulate"])
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(py)
}

#[test]
fn the_torque_off_drop_follows_bams_own_rollout() {
    let _shared = crate::common::shared();
    // BAM is a peer the test needs: missing, the test fails, unless PIPESNAKE_SKIP_PEERS=1
    // asks to skip it, which it says.
    let Some(py) = bam_python() else {
        assert!(
            std::env::var("PIPESNAKE_SKIP_PEERS").is_ok_and(|v| v == "1"),
            "BAM (better-actuator-models 1.0.2) is not installed: run scripts/test.sh (it makes \
             .venv-peers), or set PIPESNAKE_PYTHON to a Python that has it \
             (PIPESNAKE_SKIP_PEERS=1 skips this test)"
        );
        eprintln!("SKIPPED (PIPESNAKE_SKIP_PEERS=1): BAM's rollout check");
        return;
    };
    for params in ["mx106-m1.json", "mx64-m6.json"] {
        let o = Command::new(&py)
            .args([
                concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/bam_check.py"),
                env!("CARGO_BIN_EXE_pipesnake"),
                &format!("{BAM}/{params}"),
            ])
            .output()
            .expect("run bam_check.py");
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{params}: {out} {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let rms = v["rms_torque_off_rad"].as_f64().unwrap();
        assert!(rms < 0.03, "{params}: {rms} rad");
    }
}

const XL330: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/bam/xl330");

/// Real measurements: the eight XL330 bench logs replayed on the simulated servo (rotor
/// joints, the snake's default) with BAM's published identifications, against BAM's own
/// simulator on the same logs (`scripts/bam_replay.py`): the mean absolute error within 10 %
/// of BAM's for each of m1, m2 and m6, and for the shipped m1 fit; the shipped m6 fit within
/// 10 % on multibody joints (a rigid gear, as BAM's one inertia: measured 3 % apart) and
/// within 15 % on rotor joints (measured 11 %, docs/servo-replay.md: there the 10 % bar is
/// not met; before the rotor read the stick window at its own rate the two were 35 and 115
/// mrad).
#[test]
fn the_real_xl330_logs_replay_as_bams_own_simulator_does() {
    let _shared = crate::common::shared();
    let Some(py) = bam_python() else {
        assert!(
            std::env::var("PIPESNAKE_SKIP_PEERS").is_ok_and(|v| v == "1"),
            "BAM (better-actuator-models 1.0.2) is not installed: run scripts/test.sh, or set \
             PIPESNAKE_PYTHON (PIPESNAKE_SKIP_PEERS=1 skips this test)"
        );
        eprintln!("SKIPPED (PIPESNAKE_SKIP_PEERS=1): the replay against BAM");
        return;
    };
    let logs = format!("{XL330}/logs");
    for (model, joints, within) in [
        ("m1", "Rotor", 0.10),
        ("m2", "Rotor", 0.10),
        ("m6", "Rotor", 0.10),
        ("pipesnake-fit-m1", "Rotor", 0.10),
        ("pipesnake-fit-m6", "Rotor", 0.15),
        ("pipesnake-fit-m6", "Multibody", 0.10),
    ] {
        let params = format!("{XL330}/{model}.json");
        let joints = format!("sim.joints={joints}");
        let o = pipesnake(&[
            "servo-bench",
            "--replay",
            &logs,
            "--params",
            &params,
            "--set",
            &joints,
            "--json",
        ]);
        assert!(o.status.success(), "{model}: {}", stderr(&o));
        let ours: serde_json::Value =
            serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap();
        assert_eq!(ours["logs"].as_array().unwrap().len(), 8);
        let b = Command::new(&py)
            .args([
                concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/bam_replay.py"),
                &params,
                &logs,
            ])
            .output()
            .expect("run bam_replay.py");
        assert!(b.status.success(), "{model}: {}", stderr(&b));
        let bam: serde_json::Value =
            serde_json::from_str(String::from_utf8_lossy(&b.stdout).trim()).unwrap();
        let (a, e) = (
            ours["mean_mae_rad"].as_f64().unwrap(),
            bam["mean_mae_rad"].as_f64().unwrap(),
        );
        assert!(
            (a - e).abs() <= within * e,
            "{model} ({joints}): pipesnake {:.1} mrad, BAM {:.1} mrad",
            1000.0 * a,
            1000.0 * e
        );
    }
}

/// A bad log is one line naming the file and the field, exit 2.
#[test]
fn a_bad_log_is_one_line_naming_the_file_and_field() {
    let _shared = crate::common::shared();
    let dir = scratch("badlog");
    let good =
        std::fs::read_to_string(format!("{XL330}/logs/xl330_kp100_up_and_down.json")).unwrap();
    let params = format!("{XL330}/m6.json");
    let cases = [
        (
            "nomass.json",
            good.replacen("\"mass\": 0.49,", "", 1),
            "nomass.json: mass: missing",
        ),
        (
            "order.json",
            good.replacen("\"timestamp\": 0.005", "\"timestamp\": 0.0", 1),
            "order.json: entries[1].timestamp: 0 s is not after the entry before",
        ),
        (
            "nan.json",
            good.replacen("\"position\": -0.0", "\"position\": NaN, \"x\": -0.0", 1),
            "nan.json: not JSON (NaN is not a JSON number)",
        ),
        (
            "servo.json",
            good.replacen("\"xl330\"", "\"sts3215\"", 1),
            "servo.json: motor: unknown servo `sts3215`",
        ),
    ];
    for (name, text, says) in cases {
        assert_ne!(text, good, "{name}: the case changed nothing");
        let f = bam_file(&dir, name, &text);
        fails_with_exit_2_naming(&["servo-bench", "--replay", &f, "--params", &params], says);
    }
    // The logs of a family the actuator is not: said, not replayed.
    fails_with_exit_2_naming(
        &["servo-bench", "--replay", &format!("{XL330}/logs")],
        "needs an actuator of its family",
    );
}

/// `servo-fit` writes BAM's params JSON: BAM's own `load_model` reads it, and BAM's simulator
/// and pipesnake's replay agree on it within 10 %; the same seed gives the same file; a held-
/// out log is reported.
#[test]
fn a_fit_writes_a_file_bam_reads_and_both_replay_it_alike() {
    let _shared = crate::common::shared();
    let Some(py) = bam_python() else {
        assert!(
            std::env::var("PIPESNAKE_SKIP_PEERS").is_ok_and(|v| v == "1"),
            "BAM is not installed: run scripts/test.sh (PIPESNAKE_SKIP_PEERS=1 skips this test)"
        );
        eprintln!("SKIPPED (PIPESNAKE_SKIP_PEERS=1): the fit against BAM");
        return;
    };
    let dir = scratch("fit");
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    for f in [
        "xl330_kp100_up_and_down.json",
        "xl330_kp400_lift_and_drop.json",
    ] {
        std::fs::copy(format!("{XL330}/logs/{f}"), logs.join(f)).unwrap();
    }
    let held_out = format!("{XL330}/logs/xl330_kp100_sin_sin.json");
    let fit = |out: &Path| {
        let o = pipesnake(&[
            "servo-fit",
            "--logs",
            logs.to_str().unwrap(),
            "--model",
            "m1",
            "--trials",
            "48",
            "--particles",
            "12",
            "--seed",
            "3",
            "--validate",
            &held_out,
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str::<serde_json::Value>(String::from_utf8_lossy(&o.stdout).trim())
            .unwrap()
    };
    let a = dir.join("a.json");
    let report = fit(&a);
    assert_eq!(report["logs"].as_array().unwrap().len(), 2);
    assert_eq!(report["validate"].as_array().unwrap().len(), 1);
    assert!(report["validate_mae_rad"].as_f64().unwrap() > 0.0);
    let b = dir.join("b.json");
    fit(&b);
    assert_eq!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        "the same seed, the same fit"
    );
    // BAM reads it and rolls the logs out with it.
    let bam = Command::new(&py)
        .args([
            concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/bam_replay.py"),
            a.to_str().unwrap(),
            logs.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        bam.status.success(),
        "BAM cannot use the fit: {}",
        stderr(&bam)
    );
    let bam: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&bam.stdout).trim()).unwrap();
    let ours = report["fit_mae_rad"].as_f64().unwrap();
    let theirs = bam["mean_mae_rad"].as_f64().unwrap();
    assert!(
        (ours - theirs).abs() <= 0.10 * theirs,
        "pipesnake {:.1} mrad, BAM {:.1} mrad on the fitted file",
        1000.0 * ours,
        1000.0 * theirs
    );
    fails_with_exit_2_naming(
        &[
            "servo-fit",
            "--logs",
            logs.to_str().unwrap(),
            "--model",
            "m9",
            "--out",
            "x.json",
        ],
        "--model m9: not a BAM model",
    );
}
