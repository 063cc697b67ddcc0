//! The paper's experiment (§4.3): four controllers × N upward + N downward trials, run in
//! parallel, written as `results.csv`, `summary.json`, Figures 5–11 and a report; and
//! sweeps over scene fields beyond the paper.

pub mod ensemble;
pub mod figures;
pub mod heatmap;
pub mod report;
pub mod stats;
pub mod sweep;
pub mod tune;

use crate::control::Mode;
use crate::gait::Direction;
use crate::scene::Scene;
use crate::sim::trial::{self, TrialResult, TrialSpec};
use crate::state::Sample;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

/// Why an experiment or sweep could not be completed.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("{0}")]
    /// A bad setting (trials, jobs, an output folder that is a file, …).
    BadInput(String),
    #[error("{path}: {source}")]
    /// An output could not be written.
    Output {
        /// The file or folder.
        path: String,
        /// What failed (an I/O, JSON or drawing error).
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("interrupted after {done} of {total} trials; their rows are in {csv}")]
    /// Ctrl-C: the whole rows so far are kept.
    Interrupted {
        /// Trials finished.
        done: usize,
        /// Trials asked for.
        total: usize,
        /// The results file.
        csv: String,
    },
    #[error("interrupted {}after {done} of {total} evaluations; their rows are in {csv}", if *held_out { "during the held-out check " } else { "" })]
    /// Ctrl-C during `tune`: the evaluations so far are kept.
    SearchInterrupted {
        /// Evaluations finished.
        done: usize,
        /// The budget.
        total: usize,
        /// The history file.
        csv: String,
        /// Stopped while the best point was re-measured on held-out seeds (the search had
        /// finished).
        held_out: bool,
    },
    #[error("interrupted at --over value {} of {values} ({field}={value}): {finished} finished, their rows are in {over_csv}; the search under way: {search}", finished + 1)]
    /// Ctrl-C during `tune --over`: the values finished are in `over.csv`, the search under
    /// way keeps its history.
    OverInterrupted {
        /// Values whose search finished (their rows are in `over_csv`).
        finished: usize,
        /// Values asked for.
        values: usize,
        /// The field held at each value.
        field: String,
        /// The value whose search was stopped.
        value: String,
        /// `over.csv`.
        over_csv: String,
        /// The stopped search's own message.
        search: String,
    },
}

pub(crate) fn out_err(
    path: &Path,
    e: impl Into<Box<dyn std::error::Error + Send + Sync>>,
) -> ExperimentError {
    ExperimentError::Output {
        path: path.display().to_string(),
        source: e.into(),
    }
}

/// Creates `dir` and proves it writable, before any trial runs.
pub fn prepare_out_dir(dir: &Path) -> Result<(), ExperimentError> {
    let bad = |what: &str, e: std::io::Error| {
        ExperimentError::BadInput(format!("--out {}: {what}: {e}", dir.display()))
    };
    if dir.exists() && !dir.is_dir() {
        return Err(ExperimentError::BadInput(format!(
            "--out {}: is a file, not a directory",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| bad("cannot create the output directory", e))?;
    let probe = dir.join(".pipesnake-write-test");
    std::fs::write(&probe, b"").map_err(|e| bad("cannot write in the output directory", e))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Writes a file through a temporary beside it: whole or not at all.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ExperimentError> {
    crate::state::write_atomic(path, bytes).map_err(|e| out_err(path, e))
}

/// What to run.
#[derive(Debug, Clone)]
pub struct ExperimentSpec {
    /// The scene every trial starts from.
    pub scene: Scene,
    /// Trials per controller and direction (the paper: 10).
    pub trials: usize,
    /// Trial i of every controller and direction uses seed + i: the same placements for
    /// every controller, as the paper placed its robot in the same initial position.
    pub seed: u64,
    /// Worker threads.
    pub jobs: usize,
    /// The output folder.
    pub out: PathBuf,
    /// The controllers to run.
    pub modes: Vec<Mode>,
    /// Record every trial as MCAP into this folder (`experiment --mcap-dir DIR`), one file
    /// each ([`trial_mcap_name`]); or, with `rosbag`, one ROS 2 bag directory each
    /// (`--rosbag-dir DIR`: the name without `.mcap`).
    pub mcap: Option<PathBuf>,
    /// The recordings in `mcap` are ROS 2 bags.
    pub rosbag: bool,
}

/// The recording of a trial in an experiment's `mcap/` folder: `hybrid-up-seed3.mcap`.
pub fn trial_mcap_name(s: &TrialSpec) -> String {
    format!(
        "{}-{}-seed{}.mcap",
        s.mode.name(),
        s.direction.name(),
        s.seed
    )
}

/// Where a trial's recording goes in `dir`: `hybrid-up-seed3.mcap`, or the bag directory
/// `hybrid-up-seed3/` (`rosbag`).
pub fn trial_recording(dir: &Path, s: &TrialSpec, rosbag: bool) -> PathBuf {
    let name = trial_mcap_name(s);
    match name.strip_suffix(".mcap") {
        Some(stem) if rosbag => dir.join(stem),
        _ => dir.join(&name),
    }
}

/// Refuses, before any trial runs, recordings that would land on ones already there (a
/// recording is never overwritten: an earlier run's, or its `.part` left by an interrupted
/// one).
pub fn check_recordings(
    dir: &Path,
    specs: &[TrialSpec],
    rosbag: bool,
) -> Result<(), ExperimentError> {
    let flag = if rosbag { "--rosbag-dir" } else { "--mcap-dir" };
    let taken: Vec<PathBuf> = specs
        .iter()
        .map(|s| trial_recording(dir, s, rosbag))
        .filter(|p| {
            let part = crate::state::record::part_path(p);
            std::fs::symlink_metadata(p).is_ok() || std::fs::symlink_metadata(part).is_ok()
        })
        .collect();
    match taken.first() {
        None => Ok(()),
        Some(first) => Err(ExperimentError::BadInput(format!(
            "{flag} {}: {} of this run's {} recordings are there already ({}{}); recordings are never overwritten: remove them or give another folder",
            dir.display(),
            taken.len(),
            specs.len(),
            first.display(),
            if taken.len() > 1 { ", …" } else { "" }
        ))),
    }
}

/// The columns of `results.csv`.
pub const RESULTS_HEADER: &str = "controller,direction,seed,reached_end,end_reason,travel_m,mean_velocity_mps,mean_load_nm,load_std_nm,overloads,noslip_velocity_mps,sim_seconds,wall_seconds,chatter_sign_changes_per_s,chatter_rms_nm,velocity_jitter_radps";

/// One `results.csv` row.
pub fn result_row(r: &TrialResult) -> String {
    format!(
        "{},{},{},{},{},{:.4},{},{:.4},{:.4},{},{:.5},{:.3},{:.3},{:.2},{:.4},{:.4}",
        r.controller,
        r.direction,
        r.seed,
        r.reached_end,
        r.end_reason,
        r.travel_m,
        r.mean_velocity_mps
            .map_or(String::new(), |v| format!("{v:.5}")),
        r.mean_load_nm,
        r.load_std_nm,
        r.overloads,
        r.noslip_velocity_mps,
        r.sim_seconds,
        r.wall_seconds,
        r.chatter_sign_changes_per_s,
        r.chatter_rms_nm,
        r.velocity_jitter_radps
    )
}

/// Everything an experiment produced.
#[derive(Debug, Clone)]
pub struct ExperimentOutcome {
    /// Every trial's result, in order.
    pub results: Vec<TrialResult>,
    /// The recorded trial (first upward trial) of each controller, for Figures 7–10.
    pub traces: BTreeMap<String, Vec<Sample>>,
    /// Per controller and direction, and per controller.
    pub summary: Vec<GroupSummary>,
    /// Wall time of the whole experiment, s.
    pub wall_seconds: f64,
}

/// Statistics of one controller in one direction (or both).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GroupSummary {
    /// The controller.
    pub controller: String,
    /// `up`, `down` or `both`.
    pub direction: String,
    /// Trials in the group.
    pub trials: usize,
    /// Trials that reached the end of the course.
    pub successes: usize,
    /// successes / trials.
    pub success_rate: f64,
    /// The lower end of the success rate's 95 % Wilson interval.
    pub success_ci95_low: f64,
    /// Its upper end.
    pub success_ci95_high: f64,
    /// Mean head travel, m.
    pub travel_mean_m: f64,
    /// Its standard deviation, m.
    pub travel_std_m: f64,
    /// Mean motor load (mean |τ| over joints and time), N·m.
    pub load_mean_nm: f64,
    /// Its standard deviation, N·m.
    pub load_std_nm: f64,
    /// Over the trials that reached the end (none: null).
    pub velocity_mean_mps: Option<f64>,
    /// Their standard deviation.
    pub velocity_std_mps: Option<f64>,
    /// Trials that ended in a servo overload.
    pub overloads: usize,
    /// Mean over the trials of the 3rd pitch joint's goal-torque sign changes per second.
    pub chatter_sign_changes_per_s: f64,
    /// Mean over the trials of the rms of that joint's T_d^r − T₀, N·m.
    pub chatter_rms_nm: f64,
    /// Mean over the trials of the rms change of present velocity between control cycles,
    /// rad/s.
    pub velocity_jitter_radps: f64,
    /// How the trials ended: reason → count.
    pub end_reasons: BTreeMap<String, usize>,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

fn mean_of(rs: &[&TrialResult], f: impl Fn(&TrialResult) -> f64) -> f64 {
    rs.iter().map(|r| f(r)).sum::<f64>() / rs.len().max(1) as f64
}

/// Summarises results per controller and direction, then per controller over both.
pub fn summarize(results: &[TrialResult], modes: &[Mode]) -> Vec<GroupSummary> {
    let mut out = Vec::new();
    for mode in modes {
        for dir in ["up", "down", "both"] {
            let rs: Vec<&TrialResult> = results
                .iter()
                .filter(|r| r.controller == mode.name() && (dir == "both" || r.direction == dir))
                .collect();
            if rs.is_empty() {
                continue;
            }
            let succ: Vec<f64> = rs
                .iter()
                .filter(|r| r.reached_end)
                .map(|r| r.mean_velocity_mps.unwrap_or(0.0))
                .collect();
            let (tm, ts) = mean_std(&rs.iter().map(|r| r.travel_m).collect::<Vec<_>>());
            let (lm, ls) = mean_std(&rs.iter().map(|r| r.mean_load_nm).collect::<Vec<_>>());
            let (vm, vs) = mean_std(&succ);
            let mut reasons = BTreeMap::new();
            for r in &rs {
                *reasons.entry(r.end_reason.clone()).or_insert(0) += 1;
            }
            out.push(GroupSummary {
                controller: mode.name().into(),
                direction: dir.into(),
                trials: rs.len(),
                successes: succ.len(),
                success_rate: succ.len() as f64 / rs.len() as f64,
                success_ci95_low: stats::wilson(succ.len(), rs.len(), stats::Z95).0,
                success_ci95_high: stats::wilson(succ.len(), rs.len(), stats::Z95).1,
                travel_mean_m: tm,
                travel_std_m: ts,
                load_mean_nm: lm,
                load_std_nm: ls,
                velocity_mean_mps: (!succ.is_empty()).then_some(vm),
                velocity_std_mps: (!succ.is_empty()).then_some(vs),
                overloads: rs.iter().filter(|r| r.end_reason == "overload").count(),
                chatter_sign_changes_per_s: mean_of(&rs, |r| r.chatter_sign_changes_per_s),
                chatter_rms_nm: mean_of(&rs, |r| r.chatter_rms_nm),
                velocity_jitter_radps: mean_of(&rs, |r| r.velocity_jitter_radps),
                end_reasons: reasons,
            });
        }
    }
    out
}

/// The trials of an experiment, in canonical order.
pub fn trial_specs(spec: &ExperimentSpec) -> Vec<TrialSpec> {
    let mut v = Vec::new();
    for &mode in &spec.modes {
        for direction in [Direction::Up, Direction::Down] {
            for i in 0..spec.trials {
                let mut t =
                    TrialSpec::new(spec.scene.clone(), mode, direction, spec.seed + i as u64);
                t.record = i == 0 && direction == Direction::Up;
                v.push(t);
            }
        }
    }
    v
}

/// Runs trials in parallel on `jobs` threads, calling `done` (under a lock) as each one
/// finishes. Trials not started when `stop` is set are skipped. Returns the finished ones in
/// the order of `specs`.
pub fn run_parallel(
    specs: &[TrialSpec],
    jobs: usize,
    stop: &AtomicBool,
    done: &(dyn Fn(usize, &TrialResult) + Sync),
) -> Result<Vec<(usize, TrialResult, Vec<Sample>)>, ExperimentError> {
    run_parallel_recorded(specs, jobs, stop, None, false, done, &|_| {})
}

/// [`run_parallel`], recording each trial as MCAP into `mcap_dir` ([`trial_mcap_name`]), or
/// as a ROS 2 bag directory there (`rosbag`); a recording that cannot be made or finished
/// goes to `failed` (the trial's result is kept).
#[allow(clippy::too_many_arguments)]
pub fn run_parallel_recorded(
    specs: &[TrialSpec],
    jobs: usize,
    stop: &AtomicBool,
    mcap_dir: Option<&Path>,
    rosbag: bool,
    done: &(dyn Fn(usize, &TrialResult) + Sync),
    failed: &(dyn Fn(crate::state::record::RecordError) + Sync),
) -> Result<Vec<(usize, TrialResult, Vec<Sample>)>, ExperimentError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| {
            ExperimentError::BadInput(format!("cannot start {jobs} worker threads: {e}"))
        })?;
    let finished = Mutex::new(Vec::with_capacity(specs.len()));
    pool.install(|| {
        specs.par_iter().enumerate().for_each(|(i, s)| {
            if stop.load(Ordering::SeqCst) {
                return;
            }
            let recorder = mcap_dir.and_then(|d| {
                let info = crate::state::record::RecordInfo {
                    command: "experiment".into(),
                    seed: Some(s.seed),
                    controller: Some(s.mode.name().into()),
                    direction: Some(s.direction.name().into()),
                    clock: crate::state::record::RecordClock::Simulation,
                };
                let path = trial_recording(d, s, rosbag);
                let to = if rosbag {
                    crate::state::record::RecordTo::Rosbag(&path)
                } else {
                    crate::state::record::RecordTo::Mcap(&path)
                };
                crate::state::record::Recorder::open_to(Some(to), &s.scene, &info)
                    .map_err(failed)
                    .ok()
            });
            // A trial that has started runs to its end (Ctrl-C only skips the ones not begun).
            let (r, samples, recorder) = trial::run_recorded(s, recorder, None, false);
            if let Some(rec) = recorder {
                let json = serde_json::to_string_pretty(&r).ok();
                if let Err(e) = rec.finish(json.as_deref()) {
                    failed(e);
                }
            }
            let mut f = finished.lock().unwrap_or_else(|p| p.into_inner());
            done(i, &r);
            f.push((i, r, samples));
        })
    });
    let mut f = finished.into_inner().unwrap_or_else(|p| p.into_inner());
    f.sort_by_key(|(i, _, _)| *i);
    Ok(f)
}

/// Runs the experiment and writes everything to `spec.out`.
pub fn run(
    spec: &ExperimentSpec,
    stop: &AtomicBool,
    progress: bool,
) -> Result<ExperimentOutcome, ExperimentError> {
    if spec.trials == 0 {
        return Err(ExperimentError::BadInput(
            "--trials must be at least 1".into(),
        ));
    }
    if spec.jobs == 0 {
        return Err(ExperimentError::BadInput(
            "--jobs must be at least 1".into(),
        ));
    }
    let specs = trial_specs(spec);
    if let Some(dir) = &spec.mcap {
        check_recordings(dir, &specs, spec.rosbag)?;
    }
    if let Some(mcap_dir) = &spec.mcap {
        std::fs::create_dir_all(mcap_dir).map_err(|e| {
            ExperimentError::BadInput(format!(
                "{} {}: cannot create the folder: {e}",
                if spec.rosbag {
                    "--rosbag-dir"
                } else {
                    "--mcap-dir"
                },
                mcap_dir.display()
            ))
        })?;
    }
    prepare_out_dir(&spec.out)?;
    let started = std::time::Instant::now();
    let csv_path = spec.out.join("results.csv");
    // Rows are appended as trials finish, so an interrupted run keeps them; each row is one
    // write of one whole line. The finished file is rewritten in canonical order.
    let mut file = crate::state::create_output(&csv_path).map_err(|e| out_err(&csv_path, e))?;
    writeln!(file, "{RESULTS_HEADER}").map_err(|e| out_err(&csv_path, e))?;
    let csv = Mutex::new(file);
    let bar = progress_bar(specs.len(), progress);
    let write_error = Mutex::new(None);
    let record_error = Mutex::new(None);
    let finished = run_parallel_recorded(
        &specs,
        spec.jobs,
        stop,
        spec.mcap.as_deref(),
        spec.rosbag,
        &|_, r| {
            let line = result_row(r) + "\n";
            let mut f = csv.lock().unwrap_or_else(|p| p.into_inner());
            if let Err(e) = f.write_all(line.as_bytes()).and_then(|_| f.flush()) {
                *write_error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
            }
            bar.inc(1);
        },
        &|e| {
            let mut first = record_error.lock().unwrap_or_else(|p| p.into_inner());
            if first.is_none() {
                *first = Some(e);
            }
        },
    )?;
    bar.finish_and_clear();
    if let Some(e) = write_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(out_err(&csv_path, e));
    }
    if finished.len() < specs.len() {
        return Err(ExperimentError::Interrupted {
            done: finished.len(),
            total: specs.len(),
            csv: csv_path.display().to_string(),
        });
    }
    let mut results = Vec::with_capacity(finished.len());
    let mut traces = BTreeMap::new();
    for (_, r, samples) in finished {
        if !samples.is_empty() {
            traces.insert(r.controller.clone(), samples);
        }
        results.push(r);
    }
    let mut text = String::from(RESULTS_HEADER) + "\n";
    for r in &results {
        text += &(result_row(r) + "\n");
    }
    write_atomic(&csv_path, text.as_bytes())?;
    let summary = summarize(&results, &spec.modes);
    let outcome = ExperimentOutcome {
        results,
        traces,
        summary,
        wall_seconds: started.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "scene": spec.scene,
        "trials_per_direction": spec.trials,
        "seed": spec.seed,
        "wall_seconds": outcome.wall_seconds,
        "groups": outcome.summary,
    }))
    .map_err(|e| out_err(&spec.out.join("summary.json"), e))?;
    write_atomic(&spec.out.join("summary.json"), (json + "\n").as_bytes())?;
    figures::experiment_figures(&spec.out, &outcome, &spec.scene)?;
    report::write_report(&spec.out, spec, &outcome)?;
    // Every other output is written: a recording that failed is reported last.
    if let Some(e) = record_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(ExperimentError::Output {
            path: spec
                .mcap
                .as_ref()
                .map_or(String::new(), |d| d.display().to_string()),
            source: Box::new(e),
        });
    }
    Ok(outcome)
}

/// A progress bar on stderr (hidden when `show` is false or stderr is not a terminal).
pub fn progress_bar(len: usize, show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} trials, {eta} left",
    ) {
        bar.set_style(style);
    }
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(
        controller: &str,
        direction: &str,
        reached: bool,
        travel: f64,
        v: f64,
        load: f64,
        end: &str,
    ) -> TrialResult {
        TrialResult {
            controller: controller.into(),
            direction: direction.into(),
            seed: 0,
            r: 0.8,
            shape: "Woven".into(),
            reached_end: reached,
            end_reason: end.into(),
            end_detail: end.into(),
            travel_m: travel,
            course_travel_m: 1.0,
            mean_velocity_mps: Some(v),
            noslip_velocity_mps: 0.06,
            mean_load_nm: load,
            load_std_nm: 0.1,
            overloads: u32::from(end == "overload"),
            chatter_sign_changes_per_s: 0.0,
            chatter_rms_nm: 0.0,
            velocity_jitter_radps: 0.0,
            angle_error_rms_rad: 0.0,
            joints_angle_error_rms_rad: 0.0,
            max_penetration_m: 0.0,
            max_joint_gap_m: 0.0,
            sim_seconds: 10.0,
            wall_seconds: 1.0,
            physics_steps: 10_000,
            bus: "Timed".into(),
            control_period_s: 0.01,
            period_stretched: false,
            reading_age_max_ms: 6.0,
            goal_delay_ms: 3.0,
            read_latency_ms: 6.42,
        }
    }

    #[test]
    fn summary_statistics_by_hand() {
        let rs = vec![
            result("hybrid", "up", true, 1.0, 0.05, 0.6, "reached_end"),
            result("hybrid", "up", true, 1.0, 0.07, 0.8, "reached_end"),
            result("hybrid", "down", false, 0.4, 0.02, 1.0, "overload"),
        ];
        let s = summarize(&rs, &[Mode::Hybrid]);
        assert_eq!(s.len(), 3);
        let up = &s[0];
        assert_eq!((up.trials, up.successes), (2, 2));
        assert!((up.velocity_mean_mps.unwrap() - 0.06).abs() < 1e-12);
        // Sample std of 0.05 and 0.07: 0.01414.
        assert!((up.velocity_std_mps.unwrap() - 0.014142).abs() < 1e-6);
        assert!((up.load_mean_nm - 0.7).abs() < 1e-12);
        let down = &s[1];
        assert_eq!(down.successes, 0);
        assert_eq!(down.velocity_mean_mps, None);
        assert_eq!(down.overloads, 1);
        let both = &s[2];
        assert_eq!(both.trials, 3);
        assert!((both.success_rate - 2.0 / 3.0).abs() < 1e-12);
        assert!((both.travel_mean_m - 0.8).abs() < 1e-12);
        assert_eq!(both.end_reasons["overload"], 1);
    }

    #[test]
    fn trial_specs_pair_seeds_across_controllers_and_record_one_each() {
        let spec = ExperimentSpec {
            scene: Scene::paper(),
            trials: 3,
            seed: 100,
            jobs: 1,
            out: PathBuf::from("/tmp"),
            modes: Mode::ALL.to_vec(),
            mcap: None,
            rosbag: false,
        };
        let v = trial_specs(&spec);
        assert_eq!(v.len(), 4 * 2 * 3);
        assert_eq!(v.iter().filter(|t| t.record).count(), 4);
        let seeds: Vec<u64> = v
            .iter()
            .filter(|t| t.mode == Mode::Hybrid && t.direction == Direction::Down)
            .map(|t| t.seed)
            .collect();
        assert_eq!(seeds, vec![100, 101, 102]);
    }
}
