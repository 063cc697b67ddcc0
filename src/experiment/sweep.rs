//! `pipesnake sweep`: any grid over scene fields, sharded for job arrays, and merged.

use super::figures::save;
use super::heatmap::{Cell, GridAxis, HeatMap, Scale};
use super::{
    ExperimentError, RESULTS_HEADER, out_err, prepare_out_dir, progress_bar, result_row,
    run_parallel, write_atomic,
};
use crate::control::Mode;
use crate::gait::Direction;
use crate::scene::Scene;
use crate::sim::trial::{TrialResult, TrialSpec};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

/// Trials per direction at every grid point when none is given (the CLI's and Python's).
pub const DEFAULT_TRIALS: usize = 3;

/// One swept field and its values (as text, the way `--set` takes them).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Axis {
    /// The scene field's path, e.g. `rack.gap_m`.
    pub field: String,
    /// Its values.
    pub values: Vec<String>,
}

/// Parses `FIELD=START:STOP:COUNT`, `FIELD=V1,V2,...` or `FIELD=V`.
pub fn parse_axis(arg: &str) -> Result<Axis, ExperimentError> {
    let bad = |why: &str| ExperimentError::BadInput(format!("--set {arg}: {why}"));
    let (field, spec) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected FIELD=VALUES"))?;
    let field = field.trim().to_string();
    let spec = spec.trim();
    if field.is_empty() {
        return Err(bad("no field named"));
    }
    if spec.is_empty() {
        return Err(bad("no values"));
    }
    let values = if spec.contains(':') && !spec.contains('(') {
        let parts: Vec<&str> = spec.split(':').collect();
        if parts.len() != 3 {
            return Err(bad("a range is START:STOP:COUNT"));
        }
        let start: f64 = parts[0]
            .trim()
            .parse()
            .map_err(|_| bad("START is not a number"))?;
        let stop: f64 = parts[1]
            .trim()
            .parse()
            .map_err(|_| bad("STOP is not a number"))?;
        let count: usize = parts[2]
            .trim()
            .parse()
            .map_err(|_| bad("COUNT is not a whole number"))?;
        if !(start.is_finite() && stop.is_finite()) {
            return Err(bad("START and STOP must be finite"));
        }
        if count == 0 {
            return Err(bad("the range is empty (COUNT = 0)"));
        }
        if count == 1 && start != stop {
            return Err(bad(
                "COUNT = 1 would run START alone: give COUNT >= 2 for the range, or the one value",
            ));
        }
        (0..count)
            .map(|i| {
                let v = if count == 1 {
                    start
                } else {
                    start + (stop - start) * i as f64 / (count - 1) as f64
                };
                // Round away floating-point noise (0.1 + 2·0.05 → 0.2).
                let v = (v * 1e9).round() / 1e9;
                format!("{v}")
            })
            .collect()
    } else {
        let vals: Vec<String> = spec.split(',').map(|v| v.trim().to_string()).collect();
        if vals.iter().any(|v| v.is_empty()) {
            return Err(bad("an empty value in the list"));
        }
        vals
    };
    Ok(Axis { field, values })
}

/// Refuses a grid whose rows would not say what ran: a field given twice (the second
/// `--set` would run under the first one's labels), a value given twice in one field, or a
/// field the controller never reads (every value would run the same trials).
pub fn check_axes(axes: &[Axis], controller: Mode) -> Result<(), ExperimentError> {
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| b.field == a.field) {
            return Err(ExperimentError::BadInput(format!(
                "--set {}: the field is given twice; give it once with all its values (--set {}=V1,V2,...)",
                a.field, a.field
            )));
        }
        for (j, v) in a.values.iter().enumerate() {
            let same = |w: &String| match (v.parse::<f64>(), w.parse::<f64>()) {
                (Ok(x), Ok(y)) => x == y,
                _ => v.eq_ignore_ascii_case(w),
            };
            if a.values[..j].iter().any(same) {
                return Err(ExperimentError::BadInput(format!(
                    "--set {}: the value {v} is given twice",
                    a.field
                )));
            }
        }
        if let Some(why) = crate::control::unread_field(controller, &a.field) {
            return Err(ExperimentError::BadInput(format!(
                "--set {}: --controller {} never reads this field ({why}); every value would run the same trials",
                a.field,
                controller.name()
            )));
        }
    }
    Ok(())
}

/// A sweep: the base scene, its axes and what to run at each grid point.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepSpec {
    /// The swept fields.
    pub axes: Vec<Axis>,
    /// The controller at every point.
    pub controller: Mode,
    /// Trials per point and direction.
    pub trials: usize,
    /// Seed of each point's first trial.
    pub seed: u64,
    /// (index, count): this run does the grid points p with p % count == index.
    pub shard: (usize, usize),
}

/// The grid points: for each, the value index on every axis (first axis fastest).
pub fn grid(axes: &[Axis]) -> Vec<Vec<usize>> {
    let total: usize = axes.iter().map(|a| a.values.len()).product();
    (0..total)
        .map(|mut p| {
            axes.iter()
                .map(|a| {
                    let i = p % a.values.len();
                    p /= a.values.len();
                    i
                })
                .collect()
        })
        .collect()
}

/// The scene of one grid point.
pub fn point_scene(base: &Scene, axes: &[Axis], point: &[usize]) -> Result<Scene, ExperimentError> {
    let mut s = base.clone();
    let fields: Vec<(&str, &str)> = axes
        .iter()
        .zip(point)
        .map(|(a, &i)| (a.field.as_str(), a.values[i].as_str()))
        .collect();
    s.set_fields(&fields, "--set")
        .map_err(|e| ExperimentError::BadInput(e.to_string()))?;
    Ok(s)
}

/// One row of `sweep.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointResult {
    /// The grid point's index.
    pub point: usize,
    /// Its fields' values.
    pub values: Vec<String>,
    /// Trials run (both directions).
    pub trials: usize,
    /// Trials that reached the end.
    pub successes: usize,
    /// Mean velocity of the successes, m/s (none: no success).
    pub velocity_mps: Option<f64>,
    /// Mean motor load, N·m.
    pub load_nm: f64,
    /// Mean head travel, m.
    pub travel_m: f64,
    /// Mean simulated time of its trials after settling, s.
    pub sim_seconds: f64,
    /// Mean sign changes a second of the 3rd pitch joint's torque adjustment (the chatter).
    pub chatter_per_s: f64,
    /// Mean rms of that adjustment, N·m.
    pub chatter_rms_nm: f64,
    /// The control loop's period, s (longer than `controller.rate_hz`'s where the bus
    /// stretched it).
    pub period_s: f64,
    /// The point's resolved scene, relative to the sweep's folder (`points/point-0003.ron`):
    /// what its trials ran.
    pub scene_file: String,
}

/// The resolved scene of grid point `p`, relative to the sweep's folder.
pub fn point_file(p: usize) -> String {
    format!("points/point-{p:04}.ron")
}

/// The columns after the fields' values in `sweep.csv`.
pub const CSV_COLUMNS: &str = "trials_both_directions,successes,success_rate,success_ci95_low,success_ci95_high,mean_velocity_mps,mean_load_nm,mean_travel_m,mean_sim_seconds,mean_chatter_sign_changes_per_s,mean_chatter_rms_nm,control_period_s,scene_file";

fn csv_header(axes: &[Axis]) -> String {
    let mut h = String::from("point");
    for a in axes {
        h += &format!(",{}", a.field);
    }
    h + "," + CSV_COLUMNS
}

fn csv_row(p: &PointResult) -> String {
    let mut r = format!("{}", p.point);
    for v in &p.values {
        r += &format!(",{v}");
    }
    let (lo, hi) = super::stats::wilson(p.successes, p.trials, super::stats::Z95);
    r + &format!(
        ",{},{},{:.4},{:.4},{:.4},{},{:.4},{:.4},{:.3},{:.3},{:.4},{:.4},{}",
        p.trials,
        p.successes,
        p.successes as f64 / p.trials.max(1) as f64,
        lo,
        hi,
        p.velocity_mps.map_or(String::new(), |v| format!("{v:.5}")),
        p.load_nm,
        p.travel_m,
        p.sim_seconds,
        p.chatter_per_s,
        p.chatter_rms_nm,
        p.period_s,
        p.scene_file
    )
}

fn aggregate(point: usize, values: Vec<String>, rs: &[&TrialResult]) -> PointResult {
    let succ: Vec<f64> = rs
        .iter()
        .filter(|r| r.reached_end)
        .map(|r| r.mean_velocity_mps.unwrap_or(0.0))
        .collect();
    let n = rs.len().max(1) as f64;
    PointResult {
        point,
        values,
        trials: rs.len(),
        successes: succ.len(),
        velocity_mps: (!succ.is_empty()).then(|| succ.iter().sum::<f64>() / succ.len() as f64),
        load_nm: rs.iter().map(|r| r.mean_load_nm).sum::<f64>() / n,
        travel_m: rs.iter().map(|r| r.travel_m).sum::<f64>() / n,
        sim_seconds: rs.iter().map(|r| r.sim_seconds).sum::<f64>() / n,
        chatter_per_s: rs.iter().map(|r| r.chatter_sign_changes_per_s).sum::<f64>() / n,
        chatter_rms_nm: rs.iter().map(|r| r.chatter_rms_nm).sum::<f64>() / n,
        period_s: rs.iter().map(|r| r.control_period_s).sum::<f64>() / n,
        scene_file: point_file(point),
    }
}

/// Runs this shard of the sweep; writes `sweep.csv`, `sweep.json` and the heat maps.
pub fn run(
    base: &Scene,
    spec: &SweepSpec,
    out: &Path,
    jobs: usize,
    stop: &AtomicBool,
    progress: bool,
) -> Result<Vec<PointResult>, ExperimentError> {
    if spec.axes.is_empty() {
        return Err(ExperimentError::BadInput(
            "sweep needs at least one --set FIELD=VALUES".into(),
        ));
    }
    if spec.trials == 0 || jobs == 0 {
        return Err(ExperimentError::BadInput(
            "--trials and --jobs must be at least 1".into(),
        ));
    }
    check_axes(&spec.axes, spec.controller)?;
    let (index, count) = spec.shard;
    if count == 0 || index >= count {
        return Err(ExperimentError::BadInput(format!(
            "--shard {index}/{count}: needs 0 <= I < N"
        )));
    }
    let points: Vec<(usize, Vec<usize>)> = grid(&spec.axes)
        .into_iter()
        .enumerate()
        .filter(|(p, _)| p % count == index)
        .collect();
    // Every grid point's scene must be valid before any trial runs.
    let mut scenes = Vec::with_capacity(points.len());
    for (_, pt) in &points {
        scenes.push(point_scene(base, &spec.axes, pt)?);
    }
    prepare_out_dir(out)?;
    write_point_scenes(out, &spec.axes, &points, &scenes)?;
    let mut trials = Vec::new();
    let mut owner = Vec::new();
    for (k, scene) in scenes.iter().enumerate() {
        for direction in [Direction::Up, Direction::Down] {
            for i in 0..spec.trials {
                trials.push(TrialSpec::new(
                    scene.clone(),
                    spec.controller,
                    direction,
                    spec.seed + i as u64,
                ));
                owner.push(k);
            }
        }
    }
    // Every trial's row is appended to trials.csv as it finishes (one write of one whole
    // line), so Ctrl-C keeps them; the finished file is rewritten in canonical order.
    let trials_path = out.join(TRIALS_CSV);
    let file = crate::state::create_output(&trials_path).map_err(|e| out_err(&trials_path, e))?;
    let csv = Mutex::new(file);
    let write_error = Mutex::new(None);
    {
        let mut f = csv.lock().unwrap_or_else(|p| p.into_inner());
        writeln!(f, "point,{RESULTS_HEADER}").map_err(|e| out_err(&trials_path, e))?;
    }
    let trial_row =
        |i: usize, r: &TrialResult| format!("{},{}\n", points[owner[i]].0, result_row(r));
    let bar = progress_bar(trials.len(), progress);
    let finished = run_parallel(&trials, jobs, stop, &|i, r| {
        let mut f = csv.lock().unwrap_or_else(|p| p.into_inner());
        if let Err(e) = f
            .write_all(trial_row(i, r).as_bytes())
            .and_then(|_| f.flush())
        {
            *write_error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
        }
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    drop(csv);
    if let Some(e) = write_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(out_err(&trials_path, e));
    }
    // The grid points whose trials all finished (all of them unless interrupted).
    let per_point = 2 * spec.trials;
    let mut results = Vec::new();
    for (k, (p, pt)) in points.iter().enumerate() {
        let rs: Vec<&TrialResult> = finished
            .iter()
            .filter(|(i, _, _)| owner[*i] == k)
            .map(|(_, r, _)| r)
            .collect();
        if rs.len() < per_point {
            continue;
        }
        let values = spec
            .axes
            .iter()
            .zip(pt)
            .map(|(a, &i)| a.values[i].clone())
            .collect();
        results.push(aggregate(*p, values, &rs));
    }
    if finished.len() < trials.len() {
        write_table(out, spec, &results)?;
        return Err(ExperimentError::Interrupted {
            done: finished.len(),
            total: trials.len(),
            csv: format!(
                "{} (and the {} of {} grid points whose trials all finished in {})",
                trials_path.display(),
                results.len(),
                points.len(),
                out.join("sweep.csv").display()
            ),
        });
    }
    let mut text = format!("point,{RESULTS_HEADER}\n");
    for (i, r, _) in &finished {
        text += &trial_row(*i, r);
    }
    write_atomic(&trials_path, text.as_bytes())?;
    write_outputs(out, spec, &results)?;
    Ok(results)
}

/// Every trial of a sweep, a row each as it finishes: `point` and `results.csv`'s columns.
pub const TRIALS_CSV: &str = "trials.csv";

/// Writes each grid point's resolved scene as `points/point-NNNN.ron`, headed by the
/// overrides that made it, before any trial runs: the scene every trial of that row ran.
fn write_point_scenes(
    out: &Path,
    axes: &[Axis],
    points: &[(usize, Vec<usize>)],
    scenes: &[Scene],
) -> Result<(), ExperimentError> {
    let dir = out.join("points");
    std::fs::create_dir_all(&dir).map_err(|e| out_err(&dir, e))?;
    for ((p, pt), scene) in points.iter().zip(scenes) {
        let mut text = format!("// pipesnake sweep, grid point {p}:");
        for (a, &i) in axes.iter().zip(pt) {
            text += &format!(" --set {}={}", a.field, a.values[i]);
        }
        text += "\n";
        text += &scene.to_ron();
        write_atomic(&out.join(point_file(*p)), text.as_bytes())?;
    }
    Ok(())
}

/// `sweep.csv` (a row per grid point) and `sweep.json` (the sweep's spec).
fn write_table(
    out: &Path,
    spec: &SweepSpec,
    results: &[PointResult],
) -> Result<(), ExperimentError> {
    let mut text = csv_header(&spec.axes) + "\n";
    for r in results {
        text += &(csv_row(r) + "\n");
    }
    write_atomic(&out.join("sweep.csv"), text.as_bytes())?;
    let meta =
        serde_json::to_string_pretty(spec).map_err(|e| out_err(&out.join("sweep.json"), e))?;
    write_atomic(&out.join("sweep.json"), (meta + "\n").as_bytes())
}

fn write_outputs(
    out: &Path,
    spec: &SweepSpec,
    results: &[PointResult],
) -> Result<(), ExperimentError> {
    write_table(out, spec, results)?;
    heat_maps(out, spec, results)
}

/// The heat maps' file names and what they show, for a sweep over `axes`: with one or two
/// fields `sweep` (success rate) and `sweep_speed` (mean velocity of the successes); with more,
/// one pair of maps per pair of fields (`sweep_A_B`, `sweep_speed_A_B`), pooled over the others.
pub fn heat_map_names(axes: &[Axis]) -> Vec<(String, usize, Option<usize>)> {
    let slug = |a: &Axis| a.field.replace('.', "-");
    match axes.len() {
        0 => Vec::new(),
        1 => vec![(String::new(), 0, None)],
        2 => vec![(String::new(), 0, Some(1))],
        n => (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .map(|(i, j)| {
                (
                    format!("_{}_{}", slug(&axes[i]), slug(&axes[j])),
                    i,
                    Some(j),
                )
            })
            .collect(),
    }
}

/// The results pooled onto one (x, y) pair of axes: per cell (trials, successes, summed
/// velocity of the successes).
fn pooled(
    axes: &[Axis],
    results: &[PointResult],
    xi: usize,
    yi: Option<usize>,
) -> Vec<Vec<(usize, usize, f64)>> {
    let grid_pts = grid(axes);
    let ny = yi.map_or(1, |y| axes[y].values.len());
    let mut cells = vec![vec![(0, 0, 0.0); axes[xi].values.len()]; ny];
    for r in results {
        let Some(pt) = grid_pts.get(r.point) else {
            continue;
        };
        let c = &mut cells[yi.map_or(0, |y| pt[y])][pt[xi]];
        c.0 += r.trials;
        c.1 += r.successes;
        c.2 += r.velocity_mps.unwrap_or(0.0) * r.successes as f64;
    }
    cells
}

fn heat_maps(out: &Path, spec: &SweepSpec, results: &[PointResult]) -> Result<(), ExperimentError> {
    let axes = &spec.axes;
    let per_point = format!(
        "{} up + {} down per point",
        super::figures::count(spec.trials, "trial"),
        spec.trials
    );
    for (suffix, xi, yi) in heat_map_names(axes) {
        let others: Vec<&str> = (0..axes.len())
            .filter(|&k| k != xi && Some(k) != yi)
            .map(|k| axes[k].field.as_str())
            .collect();
        let pooled_note = if others.is_empty() {
            String::new()
        } else {
            format!(" (pooled over {})", others.join(", "))
        };
        let cells = pooled(axes, results, xi, yi);
        let axis = |k: usize| GridAxis {
            field: axes[k].field.clone(),
            values: axes[k].values.clone(),
        };
        let rate: Vec<Vec<Cell>> = cells
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&(n, ok, _)| Cell::rate(ok, n, "not run"))
                    .collect()
            })
            .collect();
        let speeds: Vec<Vec<Cell>> = cells
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&(n, ok, sum)| {
                        if ok == 0 {
                            Cell::Missing(format!("no success\n(0 of {n})"))
                        } else {
                            let v = sum / ok as f64;
                            Cell::Value(v, format!("{v:.4}\n({ok} of {n})"))
                        }
                    })
                    .collect()
            })
            .collect();
        let (vlo, vhi) = speeds
            .iter()
            .flatten()
            .filter_map(|c| match c {
                Cell::Value(v, _) => Some(*v),
                Cell::Missing(_) => None,
            })
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let (vlo, vhi) = if vlo.is_finite() {
            (vlo, vhi)
        } else {
            (0.0, 0.0)
        };
        let name = spec.controller.name();
        for (file, what, cells, scale) in [
            (
                format!("sweep{suffix}"),
                "success rate (reached the end)",
                rate,
                Scale {
                    label: "success rate".into(),
                    lo: 0.0,
                    hi: 1.0,
                    percent: true,
                },
            ),
            (
                format!("sweep_speed{suffix}"),
                "mean velocity of the successful trials",
                speeds,
                Scale {
                    label: "mean velocity [m/s]".into(),
                    lo: vlo,
                    hi: vhi,
                    percent: false,
                },
            ),
        ] {
            save(
                out,
                &file,
                &HeatMap {
                    title: format!("{name}: {what}{pooled_note}, {per_point}"),
                    x: axis(xi),
                    y: yi.map(axis),
                    cells,
                    scale,
                },
            )?;
        }
    }
    Ok(())
}

/// `pipesnake sweep merge`: joins the outputs of a sweep's shards into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PointResult>, ExperimentError> {
    if dirs.is_empty() {
        return Err(ExperimentError::BadInput(
            "sweep merge needs at least one shard directory".into(),
        ));
    }
    // The merged sweep is written beside the shards, never over one of them.
    if let Ok(o) = std::fs::canonicalize(out)
        && let Some(d) = dirs
            .iter()
            .find(|d| std::fs::canonicalize(d).is_ok_and(|d| d == o))
    {
        return Err(ExperimentError::BadInput(format!(
            "sweep merge --out {}: is the shard {} it reads; give a folder of its own",
            out.display(),
            d.display()
        )));
    }
    let mut spec: Option<SweepSpec> = None;
    let mut rows: Vec<PointResult> = Vec::new();
    // Every shard's trials.csv rows (None once a shard has none: a shard of an older sweep).
    let mut trial_rows: Option<Vec<(usize, String)>> = Some(Vec::new());
    let mut scenes: Vec<(String, Vec<u8>)> = Vec::new();
    for d in dirs {
        let meta_path = d.join("sweep.json");
        let meta = std::fs::read_to_string(&meta_path)
            .map_err(|e| ExperimentError::BadInput(format!("{}: {e}", meta_path.display())))?;
        let s: SweepSpec = serde_json::from_str(&meta)
            .map_err(|e| ExperimentError::BadInput(format!("{}: {e}", meta_path.display())))?;
        if let Some(first) = &spec
            && (
                &first.axes,
                first.controller,
                first.trials,
                first.seed,
                first.shard.1,
            ) != (&s.axes, s.controller, s.trials, s.seed, s.shard.1)
        {
            return Err(ExperimentError::BadInput(format!(
                "{}: a shard of a different sweep",
                d.display()
            )));
        }
        match std::fs::read_to_string(d.join(TRIALS_CSV)) {
            Ok(t) => {
                if let Some(all) = trial_rows.as_mut() {
                    for line in t.lines().skip(1) {
                        let point = line
                            .split_once(',')
                            .and_then(|(p, _)| p.parse().ok())
                            .ok_or_else(|| {
                                ExperimentError::BadInput(format!(
                                    "{}: not a trial row: {line}",
                                    d.join(TRIALS_CSV).display()
                                ))
                            })?;
                        all.push((point, line.to_string()));
                    }
                }
            }
            Err(_) => trial_rows = None,
        }
        let csv_path = d.join("sweep.csv");
        let text = std::fs::read_to_string(&csv_path)
            .map_err(|e| ExperimentError::BadInput(format!("{}: {e}", csv_path.display())))?;
        for (ln, line) in text.lines().enumerate().skip(1) {
            let row = parse_row(line, s.axes.len()).ok_or_else(|| {
                ExperimentError::BadInput(format!(
                    "{}:{}: not a sweep row",
                    csv_path.display(),
                    ln + 1
                ))
            })?;
            let scene_path = d.join(&row.scene_file);
            let scene = std::fs::read(&scene_path).map_err(|e| {
                ExperimentError::BadInput(format!(
                    "{}: the scene of grid point {}: {e}",
                    scene_path.display(),
                    row.point
                ))
            })?;
            scenes.push((row.scene_file.clone(), scene));
            rows.push(row);
        }
        spec = Some(s);
    }
    let mut spec = spec.expect("at least one directory");
    rows.sort_by_key(|r| r.point);
    if let Some(w) = rows.windows(2).find(|w| w[0].point == w[1].point) {
        return Err(ExperimentError::BadInput(format!(
            "grid point {} appears in two shards",
            w[0].point
        )));
    }
    let total: usize = spec.axes.iter().map(|a| a.values.len()).product();
    if rows.len() < total {
        eprintln!(
            "note: {} of {total} grid points present (missing shards?)",
            rows.len()
        );
    }
    spec.shard = (0, 1);
    prepare_out_dir(out)?;
    let points = out.join("points");
    std::fs::create_dir_all(&points).map_err(|e| out_err(&points, e))?;
    for (file, bytes) in &scenes {
        write_atomic(&out.join(file), bytes)?;
    }
    if let Some(mut all) = trial_rows {
        // By grid point, each point's trials in the order its shard wrote them.
        all.sort_by_key(|(p, _)| *p);
        let mut text = format!("point,{RESULTS_HEADER}\n");
        for (_, line) in all {
            text += &line;
            text.push('\n');
        }
        write_atomic(&out.join(TRIALS_CSV), text.as_bytes())?;
    }
    write_outputs(out, &spec, &rows)?;
    Ok(rows)
}

fn parse_row(line: &str, n_axes: usize) -> Option<PointResult> {
    let f: Vec<&str> = line.split(',').collect();
    if f.len() != 1 + n_axes + CSV_COLUMNS.split(',').count() {
        return None;
    }
    let k = 1 + n_axes;
    Some(PointResult {
        point: f[0].parse().ok()?,
        values: f[1..k].iter().map(|s| s.to_string()).collect(),
        trials: f[k].parse().ok()?,
        successes: f[k + 1].parse().ok()?,
        velocity_mps: if f[k + 5].is_empty() {
            None
        } else {
            Some(f[k + 5].parse().ok()?)
        },
        load_nm: f[k + 6].parse().ok()?,
        travel_m: f[k + 7].parse().ok()?,
        sim_seconds: f[k + 8].parse().ok()?,
        chatter_per_s: f[k + 9].parse().ok()?,
        chatter_rms_nm: f[k + 10].parse().ok()?,
        period_s: f[k + 11].parse().ok()?,
        scene_file: f[k + 12].to_string(),
    })
}

#[cfg(test)]
mod tests;
