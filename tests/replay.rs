//! `mirror --from FILE`: a recording played back as if it were the bus. A trial's recording
//! (and its ROS 2 bag) replayed headless at 20× into `--log` gives the trial's own angles
//! back, to the servo's encoder resolution; replayed with `--mcap` it is recorded again;
//! a recording of another robot, a missing file and a bad `--speed` are one line and exit 2.

use crate::common::{csv_column, last_json, pipesnake, record_trial, scratch, stderr};

/// One encoder pulse, rad (4096 a revolution): what the replay's units round to.
const PULSE: f64 = std::f64::consts::TAU / 4096.0;

#[test]
fn a_trials_recording_replays_its_own_angles() {
    let _shared = crate::common::shared();
    let dir = scratch("trial");
    let (file, bag) = (dir.join("t.mcap"), dir.join("bag"));
    let csv = record_trial(&dir, "2", "2", &[("--mcap", &file), ("--rosbag", &bag)]);
    let rows = csv.lines().count() - 1;
    for (name, from) in [("the file", &file), ("the bag", &bag)] {
        let log = dir.join("replayed.csv");
        let again = dir.join("again.mcap");
        let _ = std::fs::remove_file(&again);
        let o = pipesnake(&[
            "mirror",
            "--from",
            from.to_str().unwrap(),
            "--headless",
            "--speed",
            "20",
            "--json",
            "--log",
            log.to_str().unwrap(),
            "--mcap",
            again.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let r = last_json(&o);
        assert_eq!(r["end"], "end of the recording", "{name}: {r}");
        assert_eq!(r["cycles"], rows as u64, "{name}: {r}");
        // Every joint's angle back, rounded to the encoder's pulse as a servo reports it.
        let replayed = std::fs::read_to_string(&log).unwrap();
        assert_eq!(replayed.lines().count() - 1, rows, "{name}");
        for joint in ["j00_pitch", "j04_pitch", "j13_yaw", "j23_yaw"] {
            let col = format!("{joint}_actual_angle_rad");
            let (want, got) = (csv_column(&csv, &col), csv_column(&replayed, &col));
            for (k, (w, g)) in want.iter().zip(&got).enumerate() {
                assert!(
                    (w - g).abs() <= PULSE / 2.0 + 1e-5,
                    "{name} {joint} row {k}: {g} vs {w}"
                );
            }
        }
        // The replay's own recording: one joint state per replayed one, the mirror's events.
        let rec = crate::common::read(&again);
        assert_eq!(rec.topics["/joint_states"].len(), rows, "{name}");
        assert_eq!(rec.meta["command"], "mirror");
        let first = crate::common::joint_state(&rec.topics["/joint_states"][0].1);
        let want = csv_column(&csv, "j04_pitch_actual_angle_rad")[0];
        let got = first["position"][4].as_f64().unwrap();
        assert!(
            (got - want).abs() <= PULSE / 2.0 + 1e-5,
            "{name}: {got} vs {want}"
        );
    }
}

#[test]
fn a_recording_of_another_robot_or_no_recording_is_refused() {
    let _shared = crate::common::shared();
    let dir = scratch("bad");
    let small = dir.join("small.mcap");
    let o = pipesnake(&[
        "run",
        "--seconds",
        "0.2",
        "--set",
        "robot.n=3",
        "--mcap",
        small.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The paper's robot has 24 joints; the recording 6.
    let o = pipesnake(&["mirror", "--from", small.to_str().unwrap(), "--headless"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--from") && e.contains("no joint j06_pitch"),
        "{e}"
    );
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    // A file that is not there, one that is not MCAP, a bad speed.
    let not_mcap = dir.join("x.mcap");
    std::fs::write(&not_mcap, "not a recording").unwrap();
    for (args, says) in [
        (vec!["--from", "/no/such.mcap"], "/no/such.mcap"),
        (
            vec!["--from", not_mcap.to_str().unwrap()],
            "not an MCAP file",
        ),
        (
            vec!["--from", small.to_str().unwrap(), "--speed", "0"],
            "--speed 0",
        ),
    ] {
        let mut a = vec!["mirror", "--headless"];
        a.extend(args);
        let o = pipesnake(&a);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{a:?}: {}", stderr(&o));
    }
    // Without --from, a mirror needs its port.
    let o = pipesnake(&["mirror", "--headless"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--port"), "{}", stderr(&o));
}
