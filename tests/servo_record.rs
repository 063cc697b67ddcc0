//! `pipesnake servo-record` against `pipesnake virtual-bus --bench` (one simulated servo on
//! BAM's pendulum, on a pseudo-terminal, in real time): the log it writes, and torque off on
//! every way out — the end, Ctrl-C, SIGTERM, the arm leaving its range — and a clear error
//! when the port vanishes.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_pipesnake");
const M1: &str = "assets/bam/xl330/m1.json";

use crate::common::{scratch, serial, signal};

/// The virtual bench (BAM's published XL330 m1 at 7.4 V, its 0.49 kg at 0.1 m) on `link`.
fn bench(link: &Path) -> Child {
    let child = Command::new(BIN)
        .args([
            "virtual-bus",
            "--bench",
            "--mass",
            "0.49",
            "--length",
            "0.1",
            "--params",
            M1,
            "--vin",
            "7.4",
            "--json",
            "--link",
            link.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    crate::common::wait_for_link(link);
    child
}

/// Stops the bench with SIGINT and returns its final JSON.
fn bench_end(child: Child) -> serde_json::Value {
    signal(&child, "INT");
    crate::common::last_json(&child.wait_with_output().unwrap())
}

fn record(link: &Path, out: &Path, trajectory: &str, more: &[&str]) -> Command {
    record_with(link, out, trajectory, &[], more)
}

/// `servo-record` with the bench's flags, `set` replacing a flag's value (or adding it).
fn record_with(
    link: &Path,
    out: &Path,
    trajectory: &str,
    set: &[(&str, &str)],
    more: &[&str],
) -> Command {
    let mut flags: Vec<(String, String)> = [
        ("--port", link.to_str().unwrap()),
        ("--mass", "0.49"),
        ("--length", "0.1"),
        ("--kp", "400"),
        ("--trajectory", trajectory),
        ("--vin", "7.4"),
        ("--out", out.to_str().unwrap()),
    ]
    .iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    for (k, v) in set {
        match flags.iter_mut().find(|(f, _)| f == k) {
            Some(f) => f.1 = v.to_string(),
            None => flags.push((k.to_string(), v.to_string())),
        }
    }
    let mut c = Command::new(BIN);
    c.arg("servo-record");
    for (k, v) in flags {
        c.args([k, v]);
    }
    c.args(more).stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn a_recording_on_the_virtual_bench_is_a_log_that_replays_on_its_own_servo() {
    let _one = serial();
    let d = scratch("whole");
    let link = d.join("bench");
    let b = bench(&link);
    let out = d.join("kp400-sin-time-square.json");
    let o = record(&link, &out, "sin-time-square", &["--json"])
        .output()
        .unwrap();
    let end = bench_end(b);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(end["torque_on"], false, "{end}");
    // BAM's processed log: 6 s at 5 ms, its header as BAM's recorder writes it.
    let log: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let entries = log["entries"].as_array().unwrap();
    assert!((1195..=1201).contains(&entries.len()), "{}", entries.len());
    assert_eq!(log["kp"], 400);
    assert_eq!(log["motor"], "xl330");
    assert_eq!(log["trajectory"], "sin_time_square");
    assert_eq!(log["dt"], 0.005);
    for k in ["position", "speed", "load", "goal_position", "timestamp"] {
        assert!(entries[100][k].is_number(), "{k}: {}", entries[100]);
    }
    // The goal of sin(t²) at t = 1.5 s is sin(2.25) = 0.778 rad, as BAM's trajectory gives.
    let e = &entries[300];
    assert!((e["timestamp"].as_f64().unwrap() - 1.5).abs() < 1e-9);
    assert!(
        (e["goal_position"].as_f64().unwrap() - 2.25f64.sin()).abs() < 0.02,
        "{e}"
    );
    // Replayed on the servo that made it, the log agrees with itself within the bus's
    // timing (measured 8 mrad; a servo of other parameters, the XH430 default, is far off).
    let replay = |params: &str| {
        let o = Command::new(BIN)
            .args(["servo-bench", "--replay", out.to_str().unwrap()])
            .args(["--params", params, "--json"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["mean_mae_rad"].as_f64().unwrap()
    };
    let own = replay(M1);
    assert!(own < 0.02, "own servo: {own} rad");
    let other = replay("assets/bam/xl330/m6.json");
    assert!(other > own, "m6 {other} vs m1 {own}");
}

#[test]
fn ctrl_c_and_sigterm_stop_with_torque_off_and_no_log() {
    let _one = serial();
    for sig in ["INT", "TERM"] {
        let d = scratch(&format!("sig-{sig}"));
        let link = d.join("bench");
        let b = bench(&link);
        let out = d.join("log.json");
        // A reply waited 200 ms, not 20: this test is of the signals, and a loaded machine
        // (a build beside it) once made the bench miss a 20 ms reply before the signal came.
        let child = record(&link, &out, "up-and-down", &["--timeout-ms", "200"])
            .spawn()
            .unwrap();
        // Into the trajectory (1 s hold, then up to π/2 over 3 s): torque is on.
        std::thread::sleep(Duration::from_millis(2500));
        signal(&child, sig);
        let o = child.wait_with_output().unwrap();
        let end = bench_end(b);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(130), "{sig}: {t}");
        assert!(t.contains("stopped at") && t.contains("torque off"), "{t}");
        assert!(!out.exists(), "{sig}: a log was written");
        assert_eq!(end["torque_on"], false, "{sig}: {end}");
        assert!(
            end["max_abs_angle_rad"].as_f64().unwrap() > 0.1,
            "{sig}: the arm never moved: {end}"
        );
    }
}

#[test]
fn an_arm_beyond_its_range_stops_with_torque_off() {
    let _one = serial();
    let d = scratch("range");
    let link = d.join("bench");
    let b = bench(&link);
    let out = d.join("log.json");
    // up-and-down rises to π/2: a range of 0.5 rad is crossed within the trajectory.
    let o = record(&link, &out, "up-and-down", &["--range", "0.5"])
        .output()
        .unwrap();
    let end = bench_end(b);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(
        t.contains("beyond the range ±0.5 rad") && t.contains("torque off"),
        "{t}"
    );
    assert!(!out.exists());
    assert_eq!(end["torque_on"], false, "{end}");
}

#[test]
fn a_vanished_port_is_an_error_that_names_the_servo_and_writes_nothing() {
    let _one = serial();
    let d = scratch("vanish");
    let link = d.join("bench");
    let mut b = bench(&link);
    let out = d.join("log.json");
    let child = record(&link, &out, "sin-sin", &[]).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(2000));
    b.kill().unwrap(); // the bench (the servo's end of the wire) is gone
    let _ = b.wait();
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("servo 1:"), "{t}");
    // Nothing could carry the torque off: the message says so.
    assert!(t.contains("TORQUE OFF NOT CONFIRMED"), "{t}");
    assert!(!out.exists());
}

#[test]
fn bad_flags_are_refused_before_the_port_is_opened() {
    let d = scratch("flags");
    let nowhere = d.join("no-such-port");
    let file = d.join("log.json");
    let dir = d.to_str().unwrap();
    for (flag, value, says) in [
        ("--kp", "20000", "20000"),
        ("--out", dir, "is a directory"),
        ("--motor", "sts3215", "--motor sts3215"),
        ("--mass", "-1", "--mass -1"),
        ("--range", "4", "--range 4"),
        ("--dt-ms", "0", "--dt-ms 0"),
        ("--watchdog-ms", "5", "--watchdog-ms 5"),
    ] {
        let o = record_with(&nowhere, &file, "sin-sin", &[(flag, value)], &[])
            .output()
            .unwrap();
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {t}");
        assert!(t.contains(says), "{flag} {value}: {t}");
        assert!(
            !t.contains("no-such-port"),
            "{flag} {value} opened the port: {t}"
        );
    }
    // A port that is not there: exit 2, naming it.
    let o = record(&nowhere, &file, "sin-sin", &[]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("no-such-port"));
    // --bench needs the pendulum.
    let o = Command::new(BIN)
        .args(["virtual-bus", "--bench", "--mass", "0.5"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--length"), "{}", text(&o));
}
