//! ROS 2 bags (`--rosbag DIR`) and the recordings in third-party readers: the bag directory
//! read by `rosbags` (its rosbag2 reader and CDR decoder, `scripts/rosbag_read.py`, with the
//! `pipesnake_msgs` types registered from the shipped `.msg` files) against the run's own
//! `timeseries.csv`; both kinds of recording converted by Rerun's command line
//! (`scripts/rerun_read.py`) with joint states, transforms and the robot description
//! decoded and the frames the URDF's links; bad `--rosbag` paths refused before the run.

use crate::common::{csv_column, peer, pipesnake, record_trial, scratch, script, stderr};

/// The URDF of `pipesnake urdf`: its link and joint names.
fn urdf_names() -> (Vec<String>, Vec<String>) {
    let u = pipesnake(&["urdf"]);
    assert!(u.status.success(), "{}", stderr(&u));
    let robot = urdf_rs::read_from_string(&String::from_utf8_lossy(&u.stdout)).unwrap();
    (
        robot.links.iter().map(|l| l.name.clone()).collect(),
        robot.joints.iter().map(|j| j.name.clone()).collect(),
    )
}

fn strings(v: &serde_json::Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect()
}

#[test]
fn a_runs_bag_reads_in_rosbags_as_its_timeseries() {
    let _shared = crate::common::shared();
    let Some(py) = peer("rosbags.rosbag2") else {
        return;
    };
    let dir = scratch("run");
    let bag = dir.join("trial");
    let o = pipesnake(&[
        "run",
        "--seed",
        "2",
        "--seconds",
        "1",
        "--out",
        dir.to_str().unwrap(),
        "--rosbag",
        bag.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // rosbag2's layout: metadata.yaml and NAME_0.mcap, nothing else; no part left.
    let mut files: Vec<String> = std::fs::read_dir(&bag)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files, ["metadata.yaml", "trial_0.mcap"]);
    assert!(!dir.join("trial.part").exists());

    let v = crate::common::rosbag_read(&py, &bag);
    let topics = v["topics"].as_object().unwrap();
    let types: Vec<(&str, &str)> = topics
        .iter()
        .map(|(k, t)| (k.as_str(), t["type"].as_str().unwrap()))
        .collect();
    assert_eq!(
        types,
        [
            ("/bus", "pipesnake_msgs/msg/Bus"),
            ("/contacts", "pipesnake_msgs/msg/Contacts"),
            ("/controller", "pipesnake_msgs/msg/Controller"),
            ("/events", "rcl_interfaces/msg/Log"),
            ("/joint_states", "sensor_msgs/msg/JointState"),
            ("/motors", "pipesnake_msgs/msg/Motors"),
            ("/robot_description", "std_msgs/msg/String"),
            ("/tf", "tf2_msgs/msg/TFMessage"),
        ]
    );
    // metadata.yaml's counts are what the file holds; the robot model is offered latched
    // (transient local, as robot_state_publisher offers it), the rest with the player's
    // defaults.
    for (k, t) in topics {
        assert_eq!(t["metadata_count"], t["read"], "{k}");
        let want = if k == "/robot_description" {
            serde_json::json!([{"durability": "TRANSIENT_LOCAL", "reliability": "RELIABLE", "depth": 1}])
        } else {
            serde_json::json!([])
        };
        assert_eq!(t["qos"], want, "{k}");
    }
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert_eq!(topics["/joint_states"]["read"], rows as u64);
    assert_eq!(topics["/controller"]["read"], rows as u64);
    // /tf and /contacts every other control cycle; the robot model once; a simulated run
    // has no bus.
    assert_eq!(topics["/tf"]["read"], rows.div_ceil(2) as u64);
    assert_eq!(topics["/robot_description"]["read"], 1);
    assert_eq!(topics["/bus"]["read"], 0);

    let (links, joints) = urdf_names();
    let js = &v["joint_states"];
    assert_eq!(strings(&js["name"]), joints);
    let t = csv_column(&csv, "t_s");
    let actual = csv_column(&csv, "j04_pitch_actual_angle_rad");
    let nominal = csv_column(&csv, "j04_pitch_nominal_angle_rad");
    for k in 0..rows {
        let stamp = js["stamps_ns"][k].as_u64().unwrap() as f64 * 1e-9;
        assert!((stamp - t[k]).abs() < 1e-6, "row {k}: {stamp} vs {}", t[k]);
        let p4 = js["position"][k][4].as_f64().unwrap();
        assert!(
            (p4 - actual[k]).abs() <= 0.6e-5,
            "row {k}: {p4} vs {}",
            actual[k]
        );
        let n4 = v["controller"]["nominal_angle"][k][4].as_f64().unwrap();
        assert!(
            (n4 - nominal[k]).abs() <= 0.6e-5,
            "row {k}: {n4} vs {}",
            nominal[k]
        );
        assert_eq!(v["controller"]["r"][k], 0.8);
    }
    // Every link's frame, under the URDF's names, in the world.
    assert_eq!(v["tf"]["parents"], serde_json::json!(["world"]));
    assert_eq!(strings(&v["tf"]["children"]), links);
    let u = pipesnake(&["urdf"]);
    assert_eq!(v["robot_description_len"], u.stdout.len() as u64);
    // Foxglove's mcap-ros2-support decodes the bag's file too, /tf included.
    if let Some(py) = peer("mcap_ros2.reader") {
        let f = script(&py, "ros2_read.py", &[&bag.join("trial_0.mcap")]);
        assert_eq!(f["joint_states"]["count"], rows as u64);
        assert_eq!(f["tf"]["count"], rows.div_ceil(2) as u64);
        assert_eq!(strings(&f["tf"]["children"]), links);
        assert_eq!(f["controller"]["count"], rows as u64);
    }
    // The end of the trial, a warning (it ran out of time), as rcl_interfaces' Log.WARN.
    let last = v["events"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["level"], 30, "{last}");
    assert!(
        last["msg"].as_str().unwrap().contains("time_limit"),
        "{last}"
    );
}

#[test]
fn rerun_decodes_joint_states_transforms_and_the_robot_of_both_recordings() {
    let _shared = crate::common::shared();
    let Some(py) = peer("rerun.chunk") else {
        return;
    };
    let dir = scratch("rerun");
    let file = dir.join("r.mcap");
    let bag = dir.join("b");
    let csv = record_trial(&dir, "3", "0.5", &[("--mcap", &file), ("--rosbag", &bag)]);
    let rows = csv.lines().count() - 1;
    let first = csv_column(&csv, "j04_pitch_actual_angle_rad")[0];
    let (links, _) = urdf_names();
    for (name, mcap) in [
        ("the MCAP file", file.clone()),
        ("the bag", bag.join("b_0.mcap")),
    ] {
        let v = script(&py, "rerun_read.py", &[&mcap, &dir.join("out.rrd")]);
        let e = &v["entities"];
        assert!(
            strings(&e["/joint_states/position"]).contains(&"Scalars:scalars".into()),
            "{name}: {e}"
        );
        assert_eq!(v["joint_position_rows"], rows as u64, "{name}");
        let p4 = v["joint_position_first"][4].as_f64().unwrap();
        assert!((p4 - first).abs() <= 0.6e-5, "{name}: {p4} vs {first}");
        assert!(
            strings(&e["/tf"]).contains(&"Transform3D:child_frame".into()),
            "{name}: {e}"
        );
        assert_eq!(strings(&v["tf_children"]), links, "{name}");
        assert!(
            strings(&e["/robot_description"]).contains(&"TextDocument:text".into()),
            "{name}: {e}"
        );
        assert!(
            strings(&e["/events"]).contains(&"TextLog:text".into()),
            "{name}: {e}"
        );
        // Our own channels decode too (pipesnake_msgs, by the schema the file carries).
        for (topic, col) in [
            ("/controller", "pipesnake_msgs.msg.Controller:message"),
            ("/motors", "pipesnake_msgs.msg.Motors:message"),
            ("/contacts", "pipesnake_msgs.msg.Contacts:message"),
        ] {
            assert_eq!(strings(&e[topic]), [col], "{name}: {e}");
        }
    }
}

#[test]
fn an_experiment_writes_one_bag_per_trial() {
    let _shared = crate::common::shared();
    let Some(py) = peer("rosbags.rosbag2") else {
        return;
    };
    let dir = scratch("exp");
    let o = pipesnake(&[
        "experiment",
        "--trials",
        "1",
        "--seed",
        "4",
        "--set",
        "sim.time_limit_s=0.5",
        "--out",
        dir.to_str().unwrap(),
        "--rosbag-dir",
        dir.join("bags").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut bags: Vec<String> = std::fs::read_dir(dir.join("bags"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    bags.sort();
    assert_eq!(bags.len(), 8, "{bags:?}");
    assert_eq!(bags[0], "admittance-down-seed4");
    let v = crate::common::rosbag_read(&py, &dir.join("bags/hybrid-up-seed4"));
    // One joint state per control cycle of the trial's simulated time (results.csv's).
    let results = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let row = crate::common::csv_rows(&results)
        .into_iter()
        .find(|r| r["controller"] == "hybrid" && r["direction"] == "up")
        .unwrap();
    let sim_s: f64 = row["sim_seconds"].parse().unwrap();
    let n = v["topics"]["/joint_states"]["read"].as_u64().unwrap() as f64;
    assert!((n - sim_s * 100.0).abs() <= 2.0, "{n} for {sim_s} s");
}

#[test]
fn a_bag_that_exists_or_cannot_be_made_is_refused_before_the_run() {
    let _shared = crate::common::shared();
    let dir = scratch("bad");
    let exists = dir.join("there");
    std::fs::create_dir_all(&exists).unwrap();
    let o = pipesnake(&[
        "run",
        "--seconds",
        "0.1",
        "--rosbag",
        exists.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("--rosbag") && e.contains("exists"), "{e}");
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    // A parent that does not exist: nothing is left behind.
    let deep = dir.join("no/such/bag");
    let o = pipesnake(&[
        "run",
        "--seconds",
        "0.1",
        "--rosbag",
        deep.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot create"), "{}", stderr(&o));
    assert!(!dir.join("no").exists());
    // --mcap and --rosbag are one or the other.
    let o = pipesnake(&[
        "run",
        "--mcap",
        dir.join("a.mcap").to_str().unwrap(),
        "--rosbag",
        dir.join("b").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!dir.join("a.mcap").exists() && !dir.join("b").exists());
}
