//! `pipesnake tune` as a user runs it: bad ranges refused with one line (exit 2) before
//! anything runs; a short search writes its history, best scene, summary and figures, the
//! same for the same seed; Ctrl-C keeps the history measured so far.

use crate::common::{pipesnake, scratch, stderr};
use std::process::{Command, Stdio};

#[test]
fn bad_ranges_exit_2_with_one_line() {
    let _shared = crate::common::shared();
    let dir = scratch("bad");
    for (param, extra, says) in [
        ("controller.ratio_r=1:0.2", &[][..], "LO must be below HI"),
        ("controller.no_such_field=0:1", &[][..], "no_such_field"),
        (
            "controller.ratio_r=0:1",
            &["--controller", "position"][..],
            "never reads",
        ),
        ("controller.ratio_r=0:2", &[][..], "ratio_r"),
        ("controller.ratio_r", &[][..], "FIELD=LO:HI"),
        (
            "controller.ratio_r=0:1",
            &["--over", "controller.ratio_r=0.2,0.4"][..],
            "also searched",
        ),
        (
            "controller.ratio_r=0:1",
            &["--over", "rack.gap_m=0.13,0.13"][..],
            "given twice",
        ),
        (
            "controller.ratio_r=0:1",
            &["--over", "rack.gap_m=0.13,-1"][..],
            "gap_m",
        ),
    ] {
        let out = dir.join("o");
        let mut args = vec!["tune", "--param", param, "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = pipesnake(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{param}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{param}: {err}");
        assert!(err.contains(says), "{param}: {err}");
        assert!(!out.exists(), "{param}: nothing is written");
    }
}

/// A short search (2 evaluations of 1 trial each way, 3 s of climbing) on the paper's scene,
/// with more flags after.
fn search_with(out: &std::path::Path, more: &[&str]) -> std::process::Output {
    let mut args = vec![
        "tune",
        "--param",
        "controller.ratio_r=0.2:1",
        "--budget",
        "2",
        "--trials",
        "1",
        "--check-trials",
        "1",
        "--seed",
        "5",
        "--set",
        "sim.time_limit_s=3",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ];
    args.extend_from_slice(more);
    pipesnake(&args)
}

fn search(out: &std::path::Path) -> std::process::Output {
    search_with(out, &[])
}

fn json_of(o: &std::process::Output) -> serde_json::Value {
    serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap()
}

#[test]
fn a_search_over_a_field_runs_at_each_value_and_each_row_says_what_ran() {
    let _shared = crate::common::shared();
    let out = scratch("over");
    let o = search_with(&out, &["--over", "rack.gap_m=0.13,0.16"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json_of(&o);
    assert_eq!(v["over"], "rack.gap_m");
    assert_eq!(v["values"].as_array().unwrap().len(), 2, "{v}");
    let table = std::fs::read_to_string(out.join("over.csv")).unwrap();
    let rows = crate::common::csv_rows(&table);
    assert_eq!(rows.len(), 2, "{table}");
    for f in ["over.json", "over.png", "over.svg"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    for (k, (gap, row)) in ["0.13", "0.16"].iter().zip(&rows).enumerate() {
        assert_eq!(row["rack.gap_m"], *gap);
        let dir = out.join(&row["dir"]);
        assert_eq!(row["dir"], format!("at-{k:02}"));
        // The row's best is its own search's best, and that search ran at the row's gap:
        // its best scene holds the gap and loads as a scene file.
        let t: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("tune.json")).unwrap()).unwrap();
        let r: f64 = row["best_controller.ratio_r"].parse().unwrap();
        assert_eq!(t["best"]["values"][0].as_f64().unwrap(), r);
        assert_eq!(
            t["held_out"]["measured"]["successes"].to_string(),
            row["held_out_successes"]
        );
        let best = std::fs::read_to_string(dir.join("best.ron")).unwrap();
        assert!(best.contains(&format!("gap_m: {gap}")), "{best}");
        let c = pipesnake(&["scene", "check", dir.join("best.ron").to_str().unwrap()]);
        assert!(c.status.success(), "{}", stderr(&c));
    }
    // A value of --over runs the search that --set of the same value runs.
    let alone = scratch("over-alone");
    let o = search_with(&alone, &["--set", "rack.gap_m=0.16"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(alone.join("history.csv")).unwrap(),
        std::fs::read_to_string(out.join("at-01/history.csv")).unwrap()
    );
}

#[test]
fn a_search_writes_its_history_and_best_and_is_the_same_for_a_seed() {
    let _shared = crate::common::shared();
    let (a, b) = (scratch("a"), scratch("b"));
    let o = search(&a);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json_of(&o);
    assert_eq!(v["evaluations"], 2);
    let r = v["best"]["values"][0].as_f64().unwrap();
    assert!((0.2..=1.0).contains(&r), "{r}");
    assert_eq!(v["held_out"]["trials"], 2);
    let history = std::fs::read_to_string(a.join("history.csv")).unwrap();
    let lines: Vec<&str> = history.lines().collect();
    assert_eq!(lines.len(), 3, "{history}");
    assert!(lines[0].starts_with("evaluation,controller.ratio_r,"));
    for f in [
        "best.ron",
        "tune.json",
        "objective.png",
        "param-controller-ratio_r.png",
    ] {
        assert!(a.join(f).is_file(), "{f}");
    }
    // The best scene is a scene file that loads, with the best r in it.
    let c = pipesnake(&["scene", "check", a.join("best.ron").to_str().unwrap()]);
    assert!(c.status.success(), "{}", stderr(&c));
    assert!(
        std::fs::read_to_string(a.join("best.ron"))
            .unwrap()
            .contains(&format!("controller.ratio_r={r}"))
    );
    let o = search(&b);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(b.join("history.csv")).unwrap(),
        history,
        "the same seed, the same search"
    );
}

#[test]
fn ctrl_c_keeps_the_history_measured_so_far() {
    let _shared = crate::common::shared();
    let out = scratch("int");
    let child = Command::new(env!("CARGO_BIN_EXE_pipesnake"))
        .args([
            "tune",
            "--param",
            "controller.ratio_r=0.2:1",
            "--budget",
            "40",
            "--trials",
            "1",
            "--set",
            "sim.time_limit_s=3",
            "--jobs",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the first evaluation's row, then SIGINT.
    let history = out.join("history.csv");
    let began = std::time::Instant::now();
    while std::fs::read_to_string(&history).map_or(0, |h| h.lines().count()) < 2 {
        assert!(
            began.elapsed().as_secs() < 120,
            "no evaluation in 2 minutes"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let kept = std::fs::read_to_string(&history).unwrap();
    let rows = kept.lines().count() - 1;
    assert!((1..40).contains(&rows), "{rows} rows kept:\n{kept}");
    assert!(kept.lines().all(|l| l.split(',').count() == 10), "{kept}");
    assert!(
        !out.join("best.ron").exists(),
        "no best of a search cut short"
    );
}
