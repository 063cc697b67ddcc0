//! MCAP recordings (`--mcap`), read back with the MCAP library itself (what Foxglove's own
//! tools use): channels, schemas, message counts and rates, metadata and attachments, and a
//! joint's logged angles against the same run's `timeseries.csv`.

use crate::common::{csv_column, joint_state, json, pipesnake, read, scratch, stderr};
use foxglove::Decode;
use foxglove::messages::{FrameTransforms, SceneUpdate};
use std::path::Path;
use std::process::Command;

/// One naming: the URDF's links are the recording's frames, its joints the recording's
/// joint states and the prefixes of the time series' columns (a URDF viewer fed the
/// recording finds its frames).
#[test]
fn the_urdf_the_recording_and_the_csv_name_links_and_joints_alike() {
    let _shared = crate::common::shared();
    let dir = scratch("names");
    let file = dir.join("n.mcap");
    let o = pipesnake(&[
        "run",
        "--seconds",
        "0.2",
        "--out",
        dir.to_str().unwrap(),
        "--mcap",
        file.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let u = pipesnake(&["urdf"]);
    assert!(u.status.success(), "{}", stderr(&u));
    let robot = urdf_rs::read_from_string(&String::from_utf8_lossy(&u.stdout)).unwrap();
    let links: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
    let joints: Vec<String> = robot.joints.iter().map(|j| j.name.clone()).collect();
    let r = read(&file);
    let tf = FrameTransforms::decode(&r.topics["/tf"][0].1[..]).unwrap();
    let frames: Vec<String> = tf
        .transforms
        .iter()
        .map(|t| t.child_frame_id.clone())
        .collect();
    assert_eq!(frames, links);
    let js = joint_state(&r.topics["/joint_states"][0].1);
    let states: Vec<String> = js["name"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    assert_eq!(states, joints);
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for j in &joints {
        assert!(
            header.contains(&format!(",{j}_actual_angle_rad")),
            "{j} in {header}"
        );
    }
}

#[test]
fn a_run_records_every_channel_at_its_rate_and_matches_its_timeseries() {
    let _shared = crate::common::shared();
    let dir = scratch("run");
    let file = dir.join("t.mcap");
    let o = pipesnake(&[
        "run",
        "--seed",
        "1",
        "--seconds",
        "4",
        "--out",
        dir.to_str().unwrap(),
        "--mcap",
        file.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("recorded"), "{}", stderr(&o));
    assert!(!dir.join("t.mcap.part").exists());
    let r = read(&file);

    // Channels and their schemas.
    for (topic, schema, encoding) in [
        ("/joint_states", "sensor_msgs/msg/JointState", "cdr"),
        ("/robot_description", "std_msgs/msg/String", "cdr"),
        ("/controller", "pipesnake_msgs/msg/Controller", "cdr"),
        ("/tf", "foxglove.FrameTransforms", "protobuf"),
        ("/scene", "foxglove.SceneUpdate", "protobuf"),
        ("/contacts", "pipesnake_msgs/msg/Contacts", "cdr"),
        ("/motors", "pipesnake_msgs/msg/Motors", "cdr"),
        ("/events", "foxglove.Log", "protobuf"),
    ] {
        let (name, schema_enc, msg_enc) = r
            .schemas
            .get(topic)
            .unwrap_or_else(|| panic!("no {topic}: {:?}", r.schemas.keys()));
        assert_eq!(name, schema, "{topic}");
        assert_eq!(msg_enc, encoding, "{topic}");
        assert_eq!(
            schema_enc,
            match encoding {
                "cdr" => "ros2msg",
                _ => "protobuf",
            }
        );
    }
    let total: usize = r.topics.values().map(Vec::len).sum();
    assert_eq!(r.message_count, total as u64);

    // One joint state and one controller message per row of the time series, 10 ms apart
    // (the paper's 100 Hz), stamped with simulation time.
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    let js = &r.topics["/joint_states"];
    assert_eq!(js.len(), rows);
    assert_eq!(r.topics["/controller"].len(), rows);
    assert_eq!(r.topics["/motors"].len(), rows);
    let t_csv = csv_column(&csv, "t_s");
    for ((ns, _), t) in js.iter().zip(&t_csv) {
        assert!((*ns as f64 / 1e9 - t).abs() < 1e-3, "{ns} ns vs {t} s");
    }
    for w in js.windows(2) {
        assert_eq!(w[1].0 - w[0].0, 10_000_000, "100 Hz");
    }
    // /tf and /contacts every other cycle, the first included.
    assert_eq!(r.topics["/tf"].len(), rows.div_ceil(2));
    assert_eq!(r.topics["/contacts"].len(), rows.div_ceil(2));

    // The 3rd pitch joint's angles and goal torque equal timeseries.csv's (its 5 and 4
    // decimals).
    let actual = csv_column(&csv, "j04_pitch_actual_angle_rad");
    let goal_t = csv_column(&csv, "j04_pitch_goal_torque_nm");
    for (k, (_, data)) in js.iter().enumerate() {
        let m = joint_state(data);
        assert_eq!(m["name"].as_array().unwrap().len(), 24);
        assert_eq!(m["name"][4], "j04_pitch");
        let p = m["position"][4].as_f64().unwrap();
        assert!(
            (p - actual[k]).abs() <= 0.6e-5,
            "row {k}: {p} vs {}",
            actual[k]
        );
    }
    // Our own channels decode by the schema the file carries (crate::common::ros2: driven by the
    // ros2msg text alone), to the values of timeseries.csv.
    for (k, (_, data)) in r.topics["/controller"].iter().enumerate() {
        let m = r.ros2("/controller", data);
        assert_eq!(m["controller"], "hybrid");
        assert!((m["r"].as_f64().unwrap() - 0.8).abs() < 1e-12);
        let g = m["goal_torque"][4].as_f64().unwrap();
        assert!(
            (g - goal_t[k]).abs() <= 0.6e-4,
            "row {k}: {g} vs {}",
            goal_t[k]
        );
        assert_eq!(m["external_torque"].as_array().unwrap().len(), 24);
    }

    // 25 links' frames from `world`; the scene once, with the rack's 10 pipes and 25 links.
    let tf = FrameTransforms::decode(&r.topics["/tf"][0].1[..]).unwrap();
    assert_eq!(tf.transforms.len(), 25);
    assert!(tf.transforms.iter().all(|t| t.parent_frame_id == "world"));
    assert_eq!(tf.transforms[0].child_frame_id, "link00");
    assert_eq!(tf.transforms[24].child_frame_id, "link24");
    let scene = &r.topics["/scene"];
    assert_eq!(scene.len(), 1);
    let su = SceneUpdate::decode(&scene[0].1[..]).unwrap();
    assert_eq!(su.entities.len(), 26);
    assert_eq!(su.entities[0].cylinders.len(), 10);
    let (x, r_pipe) = (&su.entities[0].cylinders[0], 0.04455);
    assert!((x.size.unwrap().x - 2.0 * r_pipe).abs() < 1e-9);
    // Contacts: the body touches the pipes once it is released (after the 1 s settle).
    let last = r.last_ros2("/contacts");
    assert!(last["count"].as_u64().unwrap() > 0, "{last}");
    assert!(last["total_force_n"].as_f64().unwrap() > 0.0);

    // The Foxglove layout in assets/ plots only what a recording has: each plot path's
    // topic is recorded and its field is in the topic's last message.
    let layout: serde_json::Value = serde_json::from_str(include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/foxglove-layout.json"
    )))
    .unwrap();
    let mut plotted = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().unwrap();
            let (topic, field) = path.split_once('.').unwrap();
            let field = field.split('[').next().unwrap();
            let data = &r.topics[topic].last().unwrap().1;
            let last = if topic == "/joint_states" {
                joint_state(data)
            } else {
                r.ros2(topic, data)
            };
            assert!(last.get(field).is_some(), "{id}: {path} not in {last}");
            plotted += 1;
        }
        for key in ["topicToRender", "topicPath"] {
            if let Some(t) = panel[key].as_str() {
                assert!(r.topics.contains_key(t), "{id}: {t}");
            }
        }
        // A 3D layer fed by a topic (the URDF of /robot_description) has it recorded.
        for (name, layer) in panel["layers"].as_object().into_iter().flatten() {
            if let Some(t) = layer["topic"].as_str() {
                assert!(r.topics.contains_key(t), "{id} layer {name}: {t}");
                assert_eq!(layer["sourceType"], "topic", "{id} layer {name}");
            }
        }
    }
    assert_eq!(plotted, 8);
    assert!(r.topics.contains_key("/scene"));
    assert_eq!(
        layout["configById"]["3D!pipesnake"]["layers"]["urdf"]["topic"],
        "/robot_description"
    );

    // Events: the start and the end with its reason.
    let events = &r.topics["/events"];
    assert_eq!(events.len(), 2);
    let end = foxglove::messages::Log::decode(&events[1].1[..]).unwrap();
    assert!(end.message.contains("time_limit"), "{}", end.message);

    // Metadata and attachments: the program, its version, seed, clock; the scene as run
    // and the trial's result, equal to result.json.
    assert_eq!(r.meta["program"], "pipesnake");
    assert_eq!(r.meta["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(r.meta["seed"], "1");
    assert_eq!(r.meta["controller"], "hybrid");
    assert_eq!(r.meta["direction"], "up");
    assert!(r.meta["clock"].starts_with("simulation"));
    let scene_ron = String::from_utf8(r.attachments["scene.ron"].clone()).unwrap();
    assert!(scene_ron.contains("pipe_radius_m"), "{scene_ron}");
    let result: serde_json::Value = serde_json::from_slice(&r.attachments["result.json"]).unwrap();
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(result, on_disk);
}

#[test]
fn an_unwritable_recording_fails_before_the_run() {
    let _shared = crate::common::shared();
    let dir = scratch("bad");
    for (path, says) in [
        (dir.join("no/such/dir/t.mcap"), "no directory"),
        (dir.to_path_buf(), "is a directory"),
    ] {
        let o = pipesnake(&[
            "run",
            "--seconds",
            "60",
            "--out",
            dir.join("out").to_str().unwrap(),
            "--mcap",
            path.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains("--mcap") && e.contains(says), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
        // Nothing ran: no trial output, and a 60 s trial would not return this soon anyway.
        assert!(!dir.join("out/result.json").exists());
    }
}

/// A device (Linux's /dev/full, a disk that is always full) is refused by the output rule
/// before the run, not written in place.
#[test]
fn a_device_as_the_recording_is_refused_before_the_run() {
    let _shared = crate::common::shared();
    assert!(
        Path::new("/dev/full").exists(),
        "this test needs Linux's /dev/full"
    );
    let dir = scratch("devfull");
    let o = pipesnake(&[
        "run",
        "--seconds",
        "60",
        "--out",
        dir.to_str().unwrap(),
        "--mcap",
        "/dev/full",
    ]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("--mcap /dev/full: is a character device, not a regular file"),
        "{e}"
    );
    assert!(!dir.join("result.json").exists());
}

#[test]
fn a_disk_that_fills_mid_run_ends_the_recording_but_keeps_the_trials_results() {
    let _shared = crate::common::shared();
    let dir = scratch("full");
    let file = dir.join("f.mcap");
    // The recorder's fault injection: writes past 300 kB fail as on a full disk (ENOSPC).
    let o = Command::new(env!("CARGO_BIN_EXE_pipesnake"))
        .args([
            "run",
            "--seed",
            "2",
            "--seconds",
            "4",
            "--out",
            dir.to_str().unwrap(),
            "--mcap",
            file.to_str().unwrap(),
        ])
        .env("PIPESNAKE_MCAP_FULL_AFTER", "300000")
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("the recording stopped at t =") && e.contains("No space left on device"),
        "{e}"
    );
    assert!(e.contains("was not written"), "{e}");
    // No half-written recording is left behind, under either name.
    assert!(!file.exists());
    assert!(!dir.join("f.mcap.part").exists());
    // The trial ran to its end and its own results are whole.
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["end_reason"], "time_limit");
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 501, "5 s at 100 Hz and the header");
}

#[test]
fn ctrl_c_finishes_a_valid_recording() {
    let _shared = crate::common::shared();
    let dir = scratch("int");
    let file = dir.join("i.mcap");
    let child = Command::new(env!("CARGO_BIN_EXE_pipesnake"))
        .args([
            "run",
            "--seconds",
            "300",
            // A slow wave: the climb would take minutes.
            "--set",
            "gait.temporal_frequency_rad_per_s=0.1",
            "--mcap",
            file.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Let it record a while (the part file grows), then interrupt it as Ctrl-C does.
    let part = dir.join("i.mcap.part");
    let started = std::time::Instant::now();
    while std::fs::metadata(&part).map_or(0, |m| m.len()) < 100_000 {
        assert!(
            started.elapsed().as_secs() < 120,
            "the recording never grew"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{e}");
    assert!(e.contains("interrupted"), "{e}");
    let r = read(&file);
    assert!(r.topics["/joint_states"].len() > 50);
    let events = &r.topics["/events"];
    let end = foxglove::messages::Log::decode(&events.last().unwrap().1[..]).unwrap();
    assert!(end.message.contains("interrupted"), "{}", end.message);
    let result: serde_json::Value = serde_json::from_slice(&r.attachments["result.json"]).unwrap();
    assert_eq!(result["end_reason"], "interrupted");
}

#[test]
fn an_experiment_records_one_file_per_trial() {
    let _shared = crate::common::shared();
    let dir = scratch("exp");
    let o = pipesnake(&[
        "experiment",
        "--trials",
        "1",
        "--seed",
        "4",
        "--set",
        "sim.time_limit_s=1.5",
        "--out",
        dir.to_str().unwrap(),
        "--mcap-dir",
        dir.join("mcap").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let mut files: Vec<String> = std::fs::read_dir(dir.join("mcap"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "admittance-down-seed4.mcap",
            "admittance-up-seed4.mcap",
            "hybrid-down-seed4.mcap",
            "hybrid-up-seed4.mcap",
            "impedance-down-seed4.mcap",
            "impedance-up-seed4.mcap",
            "position-down-seed4.mcap",
            "position-up-seed4.mcap",
        ]
    );
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (controller, direction, seed, end) = (f[0], f[1], f[2], f[4]);
        let r = read(&dir.join(format!("mcap/{controller}-{direction}-seed{seed}.mcap")));
        let result: serde_json::Value =
            serde_json::from_slice(&r.attachments["result.json"]).unwrap();
        assert_eq!(result["end_reason"], end, "{line}");
        assert_eq!(r.meta["command"], "experiment");
        assert_eq!(r.meta["controller"], controller);
        // One joint state per control cycle of the trial (100 Hz over its simulated time).
        let sim_s = result["sim_seconds"].as_f64().unwrap();
        let n = r.topics["/joint_states"].len() as f64;
        assert!(
            (n - sim_s * 100.0).abs() <= 2.0,
            "{line}: {n} for {sim_s} s"
        );
    }
    // Foxglove's and Rerun's readers decode a trial's file whole.
    let one = dir.join("mcap/hybrid-up-seed4.mcap");
    crate::common::peers_decode(&one, read(&one).topics["/joint_states"].len());
}

/// The ROS 2 channels decode in an independent reader, Foxglove's `mcap-ros2-support`
/// (`scripts/ros2_read.py`, its CDR decoder driven by the file's ros2msg schemas):
/// `/joint_states` as `sensor_msgs/msg/JointState` with the URDF's joint names, one per row
/// of `timeseries.csv` with its angles, `/robot_description` once, the URDF that
/// `pipesnake urdf` prints, and `/controller` as `pipesnake_msgs/msg/Controller`.
#[test]
fn the_ros2_channels_decode_in_foxglove_s_mcap_ros2_reader() {
    let _shared = crate::common::shared();
    let Some(py) = crate::common::peer("mcap_ros2.reader") else {
        return;
    };
    let dir = scratch("ros2");
    let file = dir.join("r.mcap");
    let o = pipesnake(&[
        "run",
        "--seed",
        "2",
        "--seconds",
        "1",
        "--out",
        dir.to_str().unwrap(),
        "--mcap",
        file.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = crate::common::script(&py, "ros2_read.py", &[&file]);
    let u = pipesnake(&["urdf"]);
    assert!(u.status.success(), "{}", stderr(&u));
    let urdf = String::from_utf8_lossy(&u.stdout).into_owned();
    let robot = urdf_rs::read_from_string(&urdf).unwrap();
    let joints: Vec<String> = robot.joints.iter().map(|j| j.name.clone()).collect();

    let js = &v["joint_states"];
    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert_eq!(js["count"].as_u64().unwrap() as usize, rows);
    let names: Vec<String> = js["name"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    assert_eq!(names, joints);
    // The header's stamps are the messages' log times (simulation time).
    let r = read(&file);
    let logged: Vec<u64> = r.topics["/joint_states"].iter().map(|m| m.0).collect();
    let stamps: Vec<u64> = js["stamps_ns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert_eq!(stamps, logged);
    let actual = csv_column(&csv, "j04_pitch_actual_angle_rad");
    for (k, p) in js["position"].as_array().unwrap().iter().enumerate() {
        let p = p.as_array().unwrap();
        assert_eq!(p.len(), 24);
        let p4 = p[4].as_f64().unwrap();
        assert!(
            (p4 - actual[k]).abs() <= 0.6e-5,
            "row {k}: {p4} vs {}",
            actual[k]
        );
        assert_eq!(js["velocity"][k].as_array().unwrap().len(), 24);
        assert_eq!(js["effort"][k].as_array().unwrap().len(), 24);
    }
    let desc = &v["robot_description"];
    assert_eq!(desc["count"], 1);
    assert_eq!(desc["data"].as_str().unwrap(), urdf);
    // Our own channels decode by the schema they carry (pipesnake_msgs).
    assert_eq!(v["controller"]["count"].as_u64().unwrap() as usize, rows);
    assert_eq!(v["controller"]["controller"], "hybrid");
    assert_eq!(v["controller"]["r"], 0.8);
}

/// `compare`: a recording against itself is 0 everywhere; two seeds' recordings differ, by
/// what their own `timeseries.csv` files say (an independent path: the CSV's columns, not
/// the MCAP's CDR); a rosbag2 directory reads as its file; bad input is exit 2 naming it.
#[test]
fn compare_lines_up_two_recordings_and_agrees_with_their_timeseries() {
    let _shared = crate::common::shared();
    let dir = scratch("compare");
    let mut files = Vec::new();
    for seed in ["1", "2"] {
        let out = dir.join(format!("s{seed}"));
        let file = dir.join(format!("s{seed}.mcap"));
        let o = pipesnake(&[
            "run",
            "--seed",
            seed,
            "--seconds",
            "2",
            "--out",
            out.to_str().unwrap(),
            "--mcap",
            file.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        files.push((
            file,
            std::fs::read_to_string(out.join("timeseries.csv")).unwrap(),
        ));
    }
    let (a, b) = (files[0].0.to_str().unwrap(), files[1].0.to_str().unwrap());
    let compared = |x: &str, y: &str, more: &[&str]| -> serde_json::Value {
        let mut args = vec!["compare", x, y, "--json"];
        args.extend_from_slice(more);
        let o = pipesnake(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        json(&o.stdout)
    };
    let same = compared(a, a, &[]);
    let joints = same["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 24, "{same}");
    assert_eq!(same["outside_samples"], 0);
    for j in joints {
        for f in ["angle_max_rad", "torque_max_nm"] {
            assert_eq!(j[f].as_f64(), Some(0.0), "{j}");
        }
    }
    let figs = dir.join("figs");
    let two = compared(a, b, &["--out", figs.to_str().unwrap()]);
    for f in ["compare.csv", "compare.png", "compare.svg"] {
        assert!(figs.join(f).is_file(), "{f}");
    }
    // The same trials' CSV rows are the same control samples as the joint states: the RMS of
    // the actual angles' difference, column by column, is compare's figure (to the CSV's
    // printed digits).
    let mut differs = 0;
    for (k, j) in two["joints"].as_array().unwrap().iter().enumerate() {
        let name = j["joint"].as_str().unwrap();
        assert_eq!(
            name,
            format!("j{k:02}_{}", if k % 2 == 0 { "pitch" } else { "yaw" })
        );
        let col = format!("{name}_actual_angle_rad");
        let (qa, qb) = (csv_column(&files[0].1, &col), csv_column(&files[1].1, &col));
        assert_eq!(qa.len(), qb.len());
        let rms = (qa
            .iter()
            .zip(&qb)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            / qa.len() as f64)
            .sqrt();
        let got = j["angle_rms_rad"].as_f64().unwrap();
        assert!(
            (got - rms).abs() <= 1e-5,
            "{name}: compare {got}, CSV {rms}"
        );
        assert_eq!(j["samples"].as_u64().unwrap() as usize, qa.len(), "{name}");
        if got > 1e-3 {
            differs += 1;
        }
    }
    assert!(differs >= 6, "two seeds differ: {two}");
    // A rosbag2 directory (metadata.yaml beside its MCAP) reads as the MCAP itself.
    let bag = dir.join("bag");
    std::fs::create_dir_all(&bag).unwrap();
    std::fs::copy(&files[1].0, bag.join("bag_0.mcap")).unwrap();
    std::fs::write(
        bag.join("metadata.yaml"),
        "rosbag2_bagfile_information: {}\n",
    )
    .unwrap();
    let via_bag = compared(a, bag.to_str().unwrap(), &[]);
    assert_eq!(via_bag["joints"], two["joints"]);
    // Bad input: one line, exit 2, naming the file.
    let csv = dir.join("s1/timeseries.csv");
    for (x, says) in [
        (csv.to_str().unwrap(), "not an MCAP file"),
        ("/nonexistent/r.mcap", "/nonexistent/r.mcap"),
        (dir.to_str().unwrap(), "metadata.yaml"),
    ] {
        let o = pipesnake(&["compare", x, a]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{x}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{x}: {e}");
        assert!(e.contains(says) && e.contains(x), "{x}: {e}");
    }
}
