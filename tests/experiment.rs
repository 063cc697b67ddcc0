//! `pipesnake experiment`, `pipesnake sweep` and `pipesnake ensemble` as a user runs them.

use crate::common::{pipesnake, scratch_path};

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn png_size(p: &Path) -> (u32, u32) {
    let b = std::fs::read(p).unwrap();
    assert_eq!(&b[1..4], b"PNG", "{} is not a PNG", p.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

#[test]
fn experiment_writes_results_summary_figures_and_report() {
    let _shared = crate::common::shared();
    let out = scratch_path("full");
    let o = pipesnake(&[
        "experiment",
        "--trials",
        "1",
        "--seed",
        "3",
        "--jobs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("hybrid") && stdout.contains("success"),
        "{stdout}"
    );

    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "controller,direction,seed,reached_end,end_reason,travel_m,mean_velocity_mps,mean_load_nm,load_std_nm,overloads,noslip_velocity_mps,sim_seconds,wall_seconds,chatter_sign_changes_per_s,chatter_rms_nm,velocity_jitter_radps"
    );
    assert_eq!(lines.len(), 1 + 4 * 2);
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), 16, "{l}");
        assert!(l.contains(",3,"), "seed 3: {l}");
    }

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let groups = summary["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 4 * 3);
    for g in groups {
        for k in [
            "success_rate",
            "travel_mean_m",
            "travel_std_m",
            "load_mean_nm",
            "load_std_nm",
            "overloads",
            "chatter_sign_changes_per_s",
            "chatter_rms_nm",
            "velocity_jitter_radps",
        ] {
            assert!(g.get(k).is_some(), "{k} missing");
        }
        // Position control sends Goal Current = τ_max every cycle: its goal torque never
        // changes sign; every controller's joints move, so the velocity jitter is positive.
        if g["controller"] == "position" {
            assert_eq!(g["chatter_sign_changes_per_s"].as_f64(), Some(0.0));
        }
        assert!(g["velocity_jitter_radps"].as_f64().unwrap() > 0.0, "{g}");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("## Torque chatter and velocity jitter"),
        "{report}"
    );

    for fig in [
        "fig5_up",
        "fig6_down",
        "fig7_position",
        "fig8_admittance",
        "fig9_impedance",
        "fig10_hybrid",
        "fig11_velocity",
    ] {
        let (w, h) = png_size(&out.join(format!("{fig}.png")));
        assert!(w >= 800 && h >= 500, "{fig}: {w}x{h}");
        let svg = std::fs::read_to_string(out.join(format!("{fig}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "{fig}.svg");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("fig5_up.png") && md.contains("| hybrid |") && md.contains("0.050"),
        "{md}"
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<table>") && html.matches("<svg").count() >= 7);
    assert!(
        !html.contains("src=\""),
        "the HTML report must be self-contained"
    );
    // No temporary files left behind.
    for e in std::fs::read_dir(&out).unwrap() {
        let n = e.unwrap().file_name().into_string().unwrap();
        assert!(!n.contains("tmp~") && !n.starts_with(".pipesnake"), "{n}");
    }
}

#[test]
fn experiment_rejects_bad_input_before_running() {
    let _shared = crate::common::shared();
    let cases: Vec<Vec<String>> = vec![
        vec!["--trials".into(), "0".into()],
        vec!["--jobs".into(), "0".into()],
        vec!["--set".into(), "rack.gapp=0.1".into()],
        vec!["--out".into(), "/proc/pipesnake-cannot-write".into()],
    ];
    for extra in cases {
        let mut args = vec!["experiment".to_string()];
        args.extend(extra.clone());
        if !extra.contains(&"--out".to_string()) {
            args.extend(["--out".into(), scratch_path("bad").to_str().unwrap().into()]);
        }
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let started = std::time::Instant::now();
        let o = pipesnake(&a);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{extra:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(
            started.elapsed().as_secs_f64() < 5.0,
            "{extra:?} ran trials before failing"
        );
    }
}

#[test]
fn interrupted_experiment_keeps_finished_rows() {
    let _shared = crate::common::shared();
    let out = scratch_path("interrupt");
    let mut child = Command::new(env!("CARGO_BIN_EXE_pipesnake"))
        .args([
            "experiment",
            "--trials",
            "10",
            "--jobs",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let csv = out.join("results.csv");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    loop {
        let n = std::fs::read_to_string(&csv).map_or(0, |s| s.lines().count());
        if n >= 3 || std::time::Instant::now() > deadline {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(text.ends_with('\n'));
    assert!(lines.len() >= 3 && lines.len() < 81, "{}", lines.len());
    assert!(lines[0].starts_with("controller,direction,seed"));
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), 16, "partial row: {l}");
    }
    assert!(!out.join("summary.json").exists());
}

#[test]
fn sweep_shards_merge_to_the_whole() {
    let _shared = crate::common::shared();
    let whole = scratch_path("sweep-whole");
    let base = [
        "sweep",
        "--set",
        "rack.gap_m=0.125,0.15",
        "--set",
        "controller.ratio_r=0.8",
        "--trials",
        "1",
        "--jobs",
        "2",
    ];
    let run = |extra: &[&str], out: &Path| {
        let mut a: Vec<&str> = base.to_vec();
        a.extend_from_slice(extra);
        a.extend(["--out", out.to_str().unwrap()]);
        let o = pipesnake(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&[], &whole);
    let s0 = scratch_path("sweep-s0");
    let s1 = scratch_path("sweep-s1");
    run(&["--shard", "0/2"], &s0);
    run(&["--shard", "1/2"], &s1);
    let merged = scratch_path("sweep-merged");
    let o = pipesnake(&[
        "sweep",
        "merge",
        s0.to_str().unwrap(),
        s1.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a = std::fs::read_to_string(whole.join("sweep.csv")).unwrap();
    let b = std::fs::read_to_string(merged.join("sweep.csv")).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        a.lines().next().unwrap(),
        "point,rack.gap_m,controller.ratio_r,trials_both_directions,successes,success_rate,success_ci95_low,success_ci95_high,mean_velocity_mps,mean_load_nm,mean_travel_m,mean_sim_seconds,mean_chatter_sign_changes_per_s,mean_chatter_rms_nm,control_period_s,scene_file"
    );
    // The merged sweep carries every point's scene.
    for p in ["points/point-0000.ron", "points/point-0001.ron"] {
        assert_eq!(
            std::fs::read(whole.join(p)).unwrap(),
            std::fs::read(merged.join(p)).unwrap(),
            "{p}"
        );
    }
    assert_eq!(a.lines().count(), 3);
    // Every trial's row, the same but for wall time (column 14 of 17).
    let trials = |d: &Path| -> Vec<String> {
        std::fs::read_to_string(d.join("trials.csv"))
            .unwrap()
            .lines()
            .map(|l| {
                let mut f: Vec<&str> = l.split(',').collect();
                f.remove(13);
                f.join(",")
            })
            .collect()
    };
    assert_eq!(trials(&whole), trials(&merged));
    assert_eq!(trials(&whole).len(), 1 + 2 * 2);
    assert!(trials(&whole)[0].starts_with("point,controller,"));
    for f in [
        "sweep.png",
        "sweep.svg",
        "sweep_speed.png",
        "sweep_speed.svg",
    ] {
        assert!(merged.join(f).exists(), "{f}");
    }
    // Merging a shard twice is refused.
    let o = pipesnake(&[
        "sweep",
        "merge",
        s0.to_str().unwrap(),
        s0.to_str().unwrap(),
        "--out",
        scratch_path("dup").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
}

/// Every row's label is the value its trials ran: the time limit swept is the trials' own
/// simulated time (after the 1 s settle), and each row's scene file holds its label.
#[test]
fn every_sweep_row_is_labelled_with_what_its_trials_ran() {
    let _shared = crate::common::shared();
    let out = scratch_path("sweep-labels");
    let o = pipesnake(&[
        "sweep",
        "--set",
        "sim.time_limit_s=0.5,1.5",
        "--set",
        "rack.gap_m=0.14,0.15",
        "--trials",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let settle = pipesnake::scene::Scene::paper().gait.settle_s;
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 4);
    for r in &rows {
        let limit: f64 = r[col("sim.time_limit_s")].parse().unwrap();
        let ran: f64 = r[col("mean_sim_seconds")].parse().unwrap();
        assert!((ran - settle - limit).abs() < 0.011, "{r:?}");
        let scene =
            pipesnake::scene::Scene::load(&out.join(&r[col("scene_file")])).expect("its scene");
        assert_eq!(scene.sim.time_limit_s, limit, "{r:?}");
        let gap: f64 = r[col("rack.gap_m")].parse().unwrap();
        assert_eq!(scene.rack.gap_m, gap, "{r:?}");
    }
}

#[test]
fn sweep_refuses_a_field_twice_and_a_field_the_controller_never_reads() {
    let _shared = crate::common::shared();
    for (args, what) in [
        (
            vec!["--set", "rack.gap_m=0.13,0.15", "--set", "rack.gap_m=0.14"],
            "rack.gap_m: the field is given twice",
        ),
        (
            vec![
                "--set",
                "controller.ratio_r=0,1",
                "--controller",
                "position",
            ],
            "--controller position never reads",
        ),
    ] {
        let out = scratch_path("sweep-refused");
        let mut a = vec!["sweep", "--trials", "1", "--out", out.to_str().unwrap()];
        a.extend(args);
        let o = pipesnake(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(what), "{err}");
        assert!(!out.exists(), "nothing is written");
    }
}

#[test]
fn sweep_rejects_bad_grids_before_running() {
    let _shared = crate::common::shared();
    for set in [
        "rack.gapp=0.1:0.2:3",
        "rack.gap_m=0.1:0.2:0",
        "robot.radius_m=0.03,0.08",
        "rack.gap_m",
    ] {
        let out = scratch_path("sweep-bad");
        let o = pipesnake(&["sweep", "--set", set, "--out", out.to_str().unwrap()]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{set}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!out.join("sweep.csv").exists());
    }
    let o = pipesnake(&["sweep", "--set", "rack.gap_m=0.15", "--shard", "2/2"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A small ensemble spec in `dir`: three factors (one a choice of ours), `controllers`, on
/// the paper's scene with trials of 8 s (the spec's base scene, beside it).
fn ensemble_spec(dir: &Path, controllers: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("short.ron"), "(sim: (time_limit_s: 8.0))").unwrap();
    let p = dir.join("spec.ron");
    std::fs::write(
        &p,
        format!(
            r#"(
    scene: Some("short.ron"),
    controllers: [{controllers}],
    trials: 1,
    factors: [
        (field: "sim.friction", dist: Uniform(0.3, 0.9), kind: Robot, source: "rubber on PVC"),
        (field: "servo.overload_time_s", dist: Uniform(0.5, 3.0), kind: Robot, source: "not published"),
        (field: "gait.shape", dist: Choice(["Woven", "Paper"]), kind: Ours, source: "ours"),
    ],
)"#
        ),
    )
    .unwrap();
    p
}

/// The files a merged ensemble shares with the one-machine run, byte for byte.
const ENSEMBLE_FILES: [&str; 4] = ["samples.csv", "design.csv", "indices.csv", "claims.csv"];

/// The ensemble's shards, run as a job array on a real Slurm on this machine (Debian's
/// slurm-wlm and munge: scripts/slurm/one_node.sh starts and stops the daemons), merge to
/// what the one-machine run writes, but for wall time.
#[test]
fn ensemble_shards_from_a_slurm_array_merge_to_the_one_machine_run() {
    let _shared = crate::common::shared();
    let d = scratch_path("ensemble-slurm");
    let spec = ensemble_spec(&d, "hybrid, impedance");
    let whole = d.join("whole");
    let o = pipesnake(&[
        "ensemble",
        spec.to_str().unwrap(),
        "--samples",
        "3",
        "--out",
        whole.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = std::fs::read_to_string(whole.join("samples.csv")).unwrap();
    // 3 trajectories of 3 factors: 3 · 4 sets.
    assert_eq!(rows.lines().count(), 1 + 12, "{rows}");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let array = d.join("array");
    let slurm = Command::new(root.join("scripts/slurm/one_node.sh"))
        .arg(d.join("slurm"))
        .args(["sbatch", "--wait", "--array=0-1", "--chdir"])
        .arg(&d)
        .arg(root.join("scripts/slurm/ensemble-array.sbatch"))
        .arg(&spec)
        .arg(&array)
        .args(["--samples", "3"])
        .env("PIPESNAKE", env!("CARGO_BIN_EXE_pipesnake"))
        .output()
        .expect("scripts/slurm/one_node.sh");
    assert!(
        slurm.status.success(),
        "Slurm: {}\n{}",
        String::from_utf8_lossy(&slurm.stdout),
        String::from_utf8_lossy(&slurm.stderr)
    );
    let merged = d.join("merged");
    let o = pipesnake(&[
        "ensemble",
        "merge",
        array.join("shard-0").to_str().unwrap(),
        array.join("shard-1").to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ENSEMBLE_FILES {
        assert_eq!(
            std::fs::read_to_string(whole.join(f)).unwrap(),
            std::fs::read_to_string(merged.join(f)).unwrap(),
            "{f}"
        );
    }
    // The shards split the sets between them.
    let n = |s: &str| {
        std::fs::read_to_string(array.join(s).join("samples.csv"))
            .unwrap()
            .lines()
            .count()
            - 1
    };
    assert_eq!((n("shard-0"), n("shard-1")), (6, 6));
    // A shard merged twice, or a shard as the output, is refused.
    let s0 = array.join("shard-0");
    let o = pipesnake(&[
        "ensemble",
        "merge",
        s0.to_str().unwrap(),
        s0.to_str().unwrap(),
        "--out",
        d.join("twice").to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// SALib (PyPI SALib 1.6, the independent peer) computes the same Sobol' and Morris indices
/// from the same files.
#[test]
fn salib_computes_the_same_indices_from_the_same_samples() {
    let _shared = crate::common::shared();
    let py = crate::common::peer("SALib");
    let d = scratch_path("ensemble-salib");
    let spec = ensemble_spec(&d, "hybrid");
    for (method, samples) in [("sobol", "8"), ("morris", "4")] {
        let out = d.join(method);
        let o = pipesnake(&[
            "ensemble",
            spec.to_str().unwrap(),
            "--method",
            method,
            "--samples",
            samples,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let Some(py) = py.as_deref() else {
            continue;
        };
        let theirs = crate::common::script(py, "salib_indices.py", &[&out]);
        let ours = std::fs::read_to_string(out.join("indices.csv")).unwrap();
        let rows = crate::common::csv_rows(&ours);
        let mut compared = 0;
        for r in &rows {
            let t = &theirs[&r["outcome"]][&r["factor"]];
            let pairs: &[(&str, &str)] = if method == "sobol" {
                &[("s1", "s1"), ("st", "st")]
            } else {
                &[("mu", "mu"), ("mu_star", "mu_star"), ("sigma", "sigma")]
            };
            for (ours_col, their_key) in pairs {
                let (Ok(a), Some(b)) = (r[*ours_col].parse::<f64>(), t[*their_key].as_f64()) else {
                    // An outcome that never changes: no index (ours empty, SALib's 0 or NaN).
                    continue;
                };
                assert!(
                    (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
                    "{method} {} {}: {ours_col} ours {a} SALib {b}",
                    r["outcome"],
                    r["factor"]
                );
                compared += 1;
            }
        }
        assert!(compared >= 20, "{method}: only {compared} values compared");
    }
}

/// Ctrl-C (SIGTERM here) keeps every finished parameter set and exits 130 naming the file.
#[test]
fn a_stopped_ensemble_keeps_its_finished_sets() {
    let _shared = crate::common::shared();
    let d = scratch_path("ensemble-stop");
    let spec = ensemble_spec(&d, "hybrid");
    let out = d.join("out");
    let child = Command::new(env!("CARGO_BIN_EXE_pipesnake"))
        .args([
            "ensemble",
            spec.to_str().unwrap(),
            "--samples",
            "20",
            "--jobs",
            "1",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let began = std::time::Instant::now();
    while std::fs::read_to_string(out.join("samples.csv")).map_or(0, |t| t.lines().count()) < 2 {
        assert!(began.elapsed().as_secs() < 300, "no set finished");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    crate::common::signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("samples.csv") && e.contains("parameter sets whole"),
        "{e}"
    );
    let rows = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    assert!(
        rows.lines().count() >= 2 && rows.lines().count() < 81,
        "{rows}"
    );
}
