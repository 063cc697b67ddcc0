//! `pipesnake ensemble`: the paper's experiment over many parameter sets drawn from the
//! distributions of the fields no source gives, with global sensitivity indices (Morris'
//! screening, then Sobol' on the few that matter), the probability of each of the paper's
//! claims over the ensemble, sharded for job arrays and merged.
//!
//! Every set runs every controller `trials` times up and as many down, on the same seeds in
//! every set, so the sets differ by their parameters alone. The outputs: `design.csv` (each
//! set's unit coordinates), `samples.csv` (each set's values and outcomes, appended as sets
//! finish), `indices.csv` and `indices.json`, `claims.csv`, `ensemble.json` and figures.

pub mod design;
pub mod indices;
pub mod outcomes;

use super::{ExperimentError, out_err, prepare_out_dir, run_parallel, write_atomic};
use crate::control::Mode;
use crate::gait::Direction;
use crate::scene::Scene;
use crate::sim::trial::TrialSpec;
use design::Dist;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

/// Whose unknown a factor is: the robot's (a measurement would settle it) or one of the
/// project's own modelling choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FactorKind {
    /// A property of the robot or its rack that no source gives.
    Robot,
    /// A choice of the simulator (a gait's shape, the solver's settings).
    Ours,
}

/// One varied scene field.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Factor {
    /// The scene field (`sim.friction`).
    pub field: String,
    /// Its distribution.
    pub dist: Dist,
    /// The robot's unknown or our choice.
    pub kind: FactorKind,
    /// Where the range comes from (a datasheet, a friction table, the authors' code).
    pub source: String,
}

/// An ensemble spec file (RON).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleSpec {
    /// The base scene, relative to the spec file (default: the paper's).
    #[serde(default)]
    pub scene: Option<String>,
    /// The controllers each set runs (default: all four).
    #[serde(default = "all_modes")]
    pub controllers: Vec<Mode>,
    /// Trials per controller and direction in each set.
    #[serde(default = "default_trials")]
    pub trials: usize,
    /// The trials' first seed (the same seeds in every set) and the design's seed.
    #[serde(default)]
    pub seed: u64,
    /// The varied fields.
    pub factors: Vec<Factor>,
}

fn all_modes() -> Vec<Mode> {
    vec![
        Mode::Hybrid,
        Mode::Impedance,
        Mode::Admittance,
        Mode::Position,
    ]
}

fn default_trials() -> usize {
    2
}

/// The design of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// Morris' elementary effects: `n` trajectories on `levels` levels (screening).
    Morris {
        /// Trajectories.
        n: usize,
        /// Grid levels (even).
        levels: usize,
    },
    /// Saltelli's design for Sobol' indices: `n` base rows.
    Sobol {
        /// Base rows.
        n: usize,
    },
}

impl Method {
    /// The design's rows over `k` factors, seeded.
    pub fn rows(&self, k: usize, seed: u64) -> design::Rows {
        match *self {
            Method::Morris { n, levels } => design::morris(k, n, levels, seed),
            Method::Sobol { n } => design::saltelli(k, n, seed),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            Method::Morris { .. } => "morris",
            Method::Sobol { .. } => "sobol",
        }
    }
}

/// A run: the spec (its factors, perhaps only some), the base scene, the design.
#[derive(Debug, Clone)]
pub struct EnsembleRun {
    /// The spec.
    pub spec: EnsembleSpec,
    /// The scene every set starts from.
    pub base: Scene,
    /// The design.
    pub method: Method,
    /// Which factors vary (indices into `spec.factors`); the others stay at the base
    /// scene's value.
    pub varied: Vec<usize>,
    /// (index, count): this run does the sets s with s % count == index.
    pub shard: (usize, usize),
}

/// The spec file's errors name the file.
fn bad(file: &str, why: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::BadInput(format!("{file}: {why}"))
}

impl EnsembleSpec {
    /// Reads a spec file and its base scene (relative to the file).
    pub fn load(path: &Path) -> Result<(Self, Scene), ExperimentError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| bad(&file, e))?;
        let spec: Self = ron::from_str(&text).map_err(|e| bad(&file, e))?;
        let base = match &spec.scene {
            Some(s) => {
                let p = path.parent().unwrap_or(Path::new("")).join(s);
                Scene::load(&p).map_err(|e| bad(&file, format!("scene: {e}")))?
            }
            None => Scene::paper(),
        };
        Ok((spec, base))
    }
}

impl EnsembleRun {
    /// The names of the varied factors.
    pub fn factor_names(&self) -> Vec<String> {
        self.varied
            .iter()
            .map(|&i| self.spec.factors[i].field.clone())
            .collect()
    }

    /// Refuses, before anything runs, a run that could not mean anything: no factor, a
    /// field given twice or unknown, a distribution without a range, a value the field
    /// does not take, a field none of the controllers reads, a design too small.
    pub fn check(&self, file: &str) -> Result<(), ExperimentError> {
        let s = &self.spec;
        if self.varied.is_empty() {
            return Err(bad(file, "no factor to vary"));
        }
        if s.trials == 0 {
            return Err(bad(file, "trials must be at least 1"));
        }
        if s.controllers.is_empty() {
            return Err(bad(file, "no controller"));
        }
        for (i, f) in s.factors.iter().enumerate() {
            if s.factors[..i].iter().any(|g| g.field == f.field) {
                return Err(bad(file, format!("{}: the field is given twice", f.field)));
            }
            if let Some(why) = f.dist.refusal() {
                return Err(bad(file, format!("{}: {why}", f.field)));
            }
            if s.controllers
                .iter()
                .all(|&m| crate::control::unread_field(m, &f.field).is_some())
            {
                return Err(bad(
                    file,
                    format!(
                        "{}: none of the controllers reads this field; every value would run the same trials",
                        f.field
                    ),
                ));
            }
            for v in f.dist.probes() {
                self.base
                    .clone()
                    .set_field(&f.field, &v, file)
                    .map_err(|e| ExperimentError::BadInput(e.to_string()))?;
            }
        }
        let k = self.varied.len();
        match self.method {
            Method::Morris { n, levels } => {
                if n < 2 {
                    return Err(bad(
                        file,
                        format!("--samples {n}: Morris' σ needs at least 2 trajectories"),
                    ));
                }
                if levels < 2 || levels % 2 == 1 {
                    return Err(bad(
                        file,
                        format!("--levels {levels}: an even number of levels, at least 2"),
                    ));
                }
            }
            Method::Sobol { n } => {
                if n < 8 {
                    return Err(bad(
                        file,
                        format!(
                            "--samples {n}: Sobol' indices of {k} factors need at least 8 base rows (the bootstrap resamples them)"
                        ),
                    ));
                }
            }
        }
        let (i, c) = self.shard;
        if c == 0 || i >= c {
            return Err(bad(file, format!("--shard {i}/{c}: needs 0 <= I < N")));
        }
        Ok(())
    }

    /// The design's rows (unit coordinates of the varied factors).
    pub fn rows(&self) -> design::Rows {
        self.method.rows(self.varied.len(), self.spec.seed)
    }

    /// The values of set `row` for every varied factor, as `--set` takes them.
    pub fn values(&self, row: &[f64]) -> Vec<String> {
        self.varied
            .iter()
            .zip(row)
            .map(|(&i, &u)| self.spec.factors[i].dist.value(u))
            .collect()
    }

    /// The scene of set `row`.
    pub fn scene(&self, row: &[f64]) -> Result<Scene, ExperimentError> {
        let names = self.factor_names();
        let values = self.values(row);
        let fields: Vec<(&str, &str)> = names
            .iter()
            .map(String::as_str)
            .zip(values.iter().map(String::as_str))
            .collect();
        let mut scene = self.base.clone();
        scene
            .set_fields(&fields, "ensemble")
            .map_err(|e| ExperimentError::BadInput(e.to_string()))?;
        Ok(scene)
    }

    /// The trials of one set, in order: each controller, up then down, each seed.
    pub fn trials(&self, scene: &Scene) -> Vec<TrialSpec> {
        let mut v = Vec::new();
        for &m in &self.spec.controllers {
            for d in [Direction::Up, Direction::Down] {
                for i in 0..self.spec.trials {
                    v.push(TrialSpec::new(
                        scene.clone(),
                        m,
                        d,
                        self.spec.seed + i as u64,
                    ));
                }
            }
        }
        v
    }
}

/// One set's row: its index, unit coordinates, values and outcomes.
#[derive(Debug, Clone, PartialEq)]
pub struct SetRow {
    /// The set's index in the design.
    pub set: usize,
    /// Its unit coordinates.
    pub unit: Vec<f64>,
    /// Its values, as set.
    pub values: Vec<String>,
    /// Its outcomes ([`outcomes::names`]).
    pub outcomes: Vec<f64>,
}

/// `samples.csv`'s header.
pub fn samples_header(run: &EnsembleRun) -> String {
    let mut h = vec!["set".to_string()];
    h.extend(run.factor_names());
    h.extend(outcomes::names(&run.spec.controllers));
    h.join(",")
}

fn samples_line(r: &SetRow) -> String {
    let mut f = vec![r.set.to_string()];
    f.extend(r.values.iter().cloned());
    f.extend(r.outcomes.iter().map(|v| format!("{v}")));
    f.join(",")
}

fn design_header(run: &EnsembleRun) -> String {
    let mut h = vec!["set".to_string()];
    h.extend(run.factor_names().iter().map(|n| format!("u_{n}")));
    h.join(",")
}

fn design_line(r: &SetRow) -> String {
    let mut f = vec![r.set.to_string()];
    f.extend(r.unit.iter().map(|u| format!("{u}")));
    f.join(",")
}

/// Runs this shard's sets: every set's trials on `jobs` threads, a row appended to
/// `samples.csv` and `design.csv` as each set finishes. Stopped (`stop`): the finished sets
/// stay and the error says so. Returns the finished rows in design order.
pub fn run_sets(
    run: &EnsembleRun,
    out: &Path,
    jobs: usize,
    stop: &AtomicBool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<SetRow>, ExperimentError> {
    let rows = run.rows();
    let (index, count) = run.shard;
    let mine: Vec<usize> = (0..rows.len()).filter(|s| s % count == index).collect();
    // Every set's scene is valid before any trial runs.
    let mut scenes = Vec::with_capacity(mine.len());
    for &s in &mine {
        scenes.push(run.scene(&rows[s])?);
    }
    prepare_out_dir(out)?;
    let samples_path = out.join("samples.csv");
    let design_path = out.join("design.csv");
    let open = |p: &Path, header: String| -> Result<std::fs::File, ExperimentError> {
        let mut f = crate::state::create_output(p).map_err(|e| out_err(p, e))?;
        writeln!(f, "{header}").map_err(|e| out_err(p, e))?;
        Ok(f)
    };
    let files = Mutex::new((
        open(&samples_path, samples_header(run))?,
        open(&design_path, design_header(run))?,
        None::<std::io::Error>,
    ));
    let mut trials = Vec::new();
    let mut owner = Vec::new();
    for (k, scene) in scenes.iter().enumerate() {
        for t in run.trials(scene) {
            trials.push(t);
            owner.push(k);
        }
    }
    let per_set = trials.len() / mine.len().max(1);
    let results: Mutex<Vec<Vec<crate::sim::trial::TrialResult>>> =
        Mutex::new(vec![Vec::new(); mine.len()]);
    let done_sets = std::sync::atomic::AtomicUsize::new(0);
    let finished_rows: Mutex<Vec<SetRow>> = Mutex::new(Vec::new());
    let finished = run_parallel(&trials, jobs, stop, &|i, r| {
        let k = owner[i];
        let mut all = results.lock().unwrap_or_else(|p| p.into_inner());
        all[k].push(r.clone());
        if all[k].len() < per_set {
            return;
        }
        let row = SetRow {
            set: mine[k],
            unit: rows[mine[k]].clone(),
            values: run.values(&rows[mine[k]]),
            outcomes: outcomes::of(&run.spec.controllers, &all[k]),
        };
        drop(all);
        let mut f = files.lock().unwrap_or_else(|p| p.into_inner());
        let written = writeln!(f.0, "{}", samples_line(&row))
            .and_then(|_| f.0.flush())
            .and_then(|_| writeln!(f.1, "{}", design_line(&row)))
            .and_then(|_| f.1.flush());
        if let Err(e) = written {
            f.2.get_or_insert(e);
        }
        drop(f);
        finished_rows
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(row);
        let n = done_sets.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(n, mine.len());
    })?;
    let (_, _, failed) = files.into_inner().unwrap_or_else(|p| p.into_inner());
    if let Some(e) = failed {
        return Err(out_err(&samples_path, e));
    }
    let mut done = finished_rows
        .into_inner()
        .unwrap_or_else(|p| p.into_inner());
    done.sort_by_key(|r| r.set);
    if finished.len() < trials.len() {
        return Err(ExperimentError::Interrupted {
            done: finished.len(),
            total: trials.len(),
            csv: format!(
                "{} ({} of {} parameter sets whole)",
                samples_path.display(),
                done.len(),
                mine.len()
            ),
        });
    }
    // In design order, the files as a one-machine run writes them.
    write_rows(out, run, &done)?;
    Ok(done)
}

/// `samples.csv` and `design.csv` of `rows`, in their order.
fn write_rows(out: &Path, run: &EnsembleRun, rows: &[SetRow]) -> Result<(), ExperimentError> {
    let mut samples = samples_header(run) + "\n";
    let mut design = design_header(run) + "\n";
    for r in rows {
        samples += &(samples_line(r) + "\n");
        design += &(design_line(r) + "\n");
    }
    write_atomic(&out.join("samples.csv"), samples.as_bytes())?;
    write_atomic(&out.join("design.csv"), design.as_bytes())
}

/// One factor's indices for one outcome.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IndexRow {
    /// The outcome.
    pub outcome: String,
    /// The factor.
    pub factor: String,
    /// Sobol' indices (a Sobol' run).
    pub sobol: Option<indices::Sobol>,
    /// Morris' measures (a Morris run).
    pub morris: Option<indices::Morris>,
}

impl IndexRow {
    /// How strongly the factor drives the outcome: ST (Sobol') or μ* (Morris); 0 where the
    /// index is undefined (an outcome that never changes).
    pub fn strength(&self) -> f64 {
        self.sobol
            .map(|s| s.st)
            .or(self.morris.map(|m| m.mu_star))
            .filter(|v| v.is_finite())
            .unwrap_or(0.0)
    }
}

/// The probability that a claim holds over the ensemble.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClaimRate {
    /// The claim's column.
    pub claim: String,
    /// In words.
    pub words: String,
    /// Sets where it holds.
    pub holds: usize,
    /// Sets.
    pub sets: usize,
    /// Its 95 % Wilson interval.
    pub ci95: (f64, f64),
}

/// What an ensemble's analysis found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Analysis {
    /// Every outcome × factor.
    pub indices: Vec<IndexRow>,
    /// Each claim's rate (with every controller run).
    pub claims: Vec<ClaimRate>,
}

/// Bootstrap resamples of every interval.
pub const RESAMPLES: usize = 500;

/// The indices and claim rates of a whole design's rows (every set, in design order).
pub fn analyse(run: &EnsembleRun, rows: &[SetRow]) -> Result<Analysis, ExperimentError> {
    let design = run.rows();
    if rows.len() != design.len() || rows.iter().enumerate().any(|(i, r)| r.set != i) {
        return Err(ExperimentError::BadInput(format!(
            "the analysis needs every one of the design's {} sets ({} given: missing shards?)",
            design.len(),
            rows.len()
        )));
    }
    let names = outcomes::names(&run.spec.controllers);
    let factors = run.factor_names();
    let k = factors.len();
    let mut out = Vec::new();
    for (o, name) in names.iter().enumerate() {
        let y: Vec<f64> = rows.iter().map(|r| r.outcomes[o]).collect();
        let seed = run.spec.seed ^ (o as u64).wrapping_mul(0x9E37_79B9);
        match run.method {
            Method::Sobol { .. } => {
                for (f, s) in indices::sobol(&y, k, RESAMPLES, seed)
                    .into_iter()
                    .enumerate()
                {
                    out.push(IndexRow {
                        outcome: name.clone(),
                        factor: factors[f].clone(),
                        sobol: Some(s),
                        morris: None,
                    });
                }
            }
            Method::Morris { levels, .. } => {
                let m = indices::morris(
                    &design,
                    &y,
                    k,
                    design::morris_delta(levels),
                    RESAMPLES,
                    seed,
                );
                for (f, s) in m.into_iter().enumerate() {
                    out.push(IndexRow {
                        outcome: name.clone(),
                        factor: factors[f].clone(),
                        sobol: None,
                        morris: Some(s),
                    });
                }
            }
        }
    }
    let claims = outcomes::CLAIMS
        .iter()
        .map(|(c, w)| (*c, *w))
        .chain(std::iter::once(("claims_all", "all eight claims at once")))
        .filter_map(|(c, words)| {
            let o = names.iter().position(|n| n == c)?;
            let holds = rows.iter().filter(|r| r.outcomes[o] > 0.5).count();
            Some(ClaimRate {
                claim: c.into(),
                words: words.into(),
                holds,
                sets: rows.len(),
                ci95: super::stats::wilson(holds, rows.len(), super::stats::Z95),
            })
        })
        .collect();
    Ok(Analysis {
        indices: out,
        claims,
    })
}

/// Writes `indices.csv`, `indices.json`, `claims.csv` and the figures of an analysis.
pub fn write_analysis(
    out: &Path,
    run: &EnsembleRun,
    a: &Analysis,
    rows: &[SetRow],
) -> Result<(), ExperimentError> {
    let mut csv = String::from(
        "outcome,factor,method,s1,s1_lo,s1_hi,st,st_lo,st_hi,mu,mu_star,mu_star_lo,mu_star_hi,sigma\n",
    );
    let f = |v: f64| {
        if v.is_finite() {
            format!("{v:.6}")
        } else {
            String::new()
        }
    };
    for r in &a.indices {
        let (s, m) = (r.sobol, r.morris);
        let cells = [
            s.map(|s| s.s1),
            s.map(|s| s.s1_ci.0),
            s.map(|s| s.s1_ci.1),
            s.map(|s| s.st),
            s.map(|s| s.st_ci.0),
            s.map(|s| s.st_ci.1),
            m.map(|m| m.mu),
            m.map(|m| m.mu_star),
            m.map(|m| m.mu_star_ci.0),
            m.map(|m| m.mu_star_ci.1),
            m.map(|m| m.sigma),
        ];
        csv += &format!(
            "{},{},{},{}\n",
            r.outcome,
            r.factor,
            run.method.name(),
            cells
                .iter()
                .map(|c| c.map_or(String::new(), f))
                .collect::<Vec<_>>()
                .join(",")
        );
    }
    write_atomic(&out.join("indices.csv"), csv.as_bytes())?;
    let json =
        serde_json::to_string_pretty(a).map_err(|e| out_err(&out.join("indices.json"), e))?;
    write_atomic(&out.join("indices.json"), (json + "\n").as_bytes())?;
    let mut claims = String::from("claim,holds,sets,probability,ci95_low,ci95_high,words\n");
    for c in &a.claims {
        claims += &format!(
            "{},{},{},{:.4},{:.4},{:.4},\"{}\"\n",
            c.claim,
            c.holds,
            c.sets,
            c.holds as f64 / c.sets.max(1) as f64,
            c.ci95.0,
            c.ci95.1,
            c.words
        );
    }
    write_atomic(&out.join("claims.csv"), claims.as_bytes())?;
    figures::write(out, run, a, rows)
}

mod figures;

/// The outcomes that get a figure and a line of the command's report.
pub fn figures_headline() -> impl Iterator<Item = &'static str> {
    figures::HEADLINE.into_iter()
}

/// `ensemble.json`: the run as given (spec, base scene, design, shard) and its wall time.
pub fn write_meta(
    out: &Path,
    run: &EnsembleRun,
    wall_seconds: f64,
    trials: usize,
) -> Result<(), ExperimentError> {
    let meta = serde_json::json!({
        "spec": run.spec,
        "method": run.method,
        "varied": run.factor_names(),
        "shard": run.shard,
        "sets": run.rows().len(),
        "trials_run": trials,
        "wall_seconds": wall_seconds,
        "trials_per_second": trials as f64 / wall_seconds.max(1e-9),
        "base_scene": run.base,
    });
    let text =
        serde_json::to_string_pretty(&meta).map_err(|e| out_err(&out.join("ensemble.json"), e))?;
    write_atomic(&out.join("ensemble.json"), (text + "\n").as_bytes())
}

/// Reads a run's rows back from its `samples.csv` and `design.csv` (a shard's or a whole
/// run's), checked against `run`'s design.
pub fn read_rows(dir: &Path, run: &EnsembleRun) -> Result<Vec<SetRow>, ExperimentError> {
    let read = |name: &str| {
        let p = dir.join(name);
        std::fs::read_to_string(&p)
            .map_err(|e| ExperimentError::BadInput(format!("{}: {e}", p.display())))
    };
    let (samples, design_text) = (read("samples.csv")?, read("design.csv")?);
    let k = run.varied.len();
    let names = outcomes::names(&run.spec.controllers);
    let rows = run.rows();
    let mut out = Vec::new();
    let s_path = dir.join("samples.csv").display().to_string();
    if samples.lines().next() != Some(samples_header(run).as_str()) {
        return Err(ExperimentError::BadInput(format!(
            "{s_path}: its columns are not this ensemble's"
        )));
    }
    if samples.lines().count() != design_text.lines().count() {
        return Err(ExperimentError::BadInput(format!(
            "{s_path}: not as many rows as its design.csv"
        )));
    }
    for (ln, (s, d)) in samples
        .lines()
        .skip(1)
        .zip(design_text.lines().skip(1))
        .enumerate()
    {
        let bad_row = || ExperimentError::BadInput(format!("{s_path}:{}: not a set's row", ln + 2));
        let f: Vec<&str> = s.split(',').collect();
        if f.len() != 1 + k + names.len() {
            return Err(bad_row());
        }
        let set: usize = f[0].parse().map_err(|_| bad_row())?;
        let unit = rows.get(set).ok_or_else(bad_row)?.clone();
        if !d.starts_with(&format!("{set},")) {
            return Err(bad_row());
        }
        out.push(SetRow {
            set,
            unit,
            values: f[1..1 + k].iter().map(|v| v.to_string()).collect(),
            outcomes: f[1 + k..]
                .iter()
                .map(|v| v.parse().map_err(|_| bad_row()))
                .collect::<Result<_, _>>()?,
        });
    }
    Ok(out)
}

/// Runs the ensemble (this shard) and, when it is the whole design, its analysis; writes
/// everything to `out`.
pub fn run(
    run: &EnsembleRun,
    out: &Path,
    jobs: usize,
    stop: &AtomicBool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Vec<SetRow>, Option<Analysis>), ExperimentError> {
    let started = std::time::Instant::now();
    let rows = run_sets(run, out, jobs, stop, progress)?;
    let trials: usize = rows.len() * run.trials(&run.base).len();
    write_meta(out, run, started.elapsed().as_secs_f64(), trials)?;
    if run.shard.1 > 1 {
        return Ok((rows, None));
    }
    let a = analyse(run, &rows)?;
    write_analysis(out, run, &a, &rows)?;
    Ok((rows, Some(a)))
}

/// The field `key` of a shard's `ensemble.json`, read as `T`; the error names the file and key.
fn meta_field<T: serde::de::DeserializeOwned>(
    meta: &serde_json::Value,
    key: &str,
    file: &Path,
) -> Result<T, ExperimentError> {
    let v = meta
        .get(key)
        .cloned()
        .ok_or_else(|| ExperimentError::BadInput(format!("{}: no `{key}`", file.display())))?;
    serde_json::from_value(v)
        .map_err(|e| ExperimentError::BadInput(format!("{}: {key}: {e}", file.display())))
}

/// `ensemble merge`: joins the shards in `dirs` (each `ensemble.json` of the same run) into
/// `out`, as the one-machine run writes it but for wall time.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(EnsembleRun, Analysis), ExperimentError> {
    let mut run: Option<(EnsembleRun, serde_json::Value)> = None;
    let mut all = Vec::new();
    let mut wall = 0.0;
    let mut trials = 0;
    for d in dirs {
        if std::fs::canonicalize(d).ok() == std::fs::canonicalize(out).ok() {
            return Err(ExperimentError::BadInput(format!(
                "ensemble merge --out {}: is the shard {} it reads; give a folder of its own",
                out.display(),
                d.display()
            )));
        }
        let p = d.join("ensemble.json");
        let text = std::fs::read_to_string(&p)
            .map_err(|e| ExperimentError::BadInput(format!("{}: {e}", p.display())))?;
        let meta: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| ExperimentError::BadInput(format!("{}: {e}", p.display())))?;
        let spec: EnsembleSpec = meta_field(&meta, "spec", &p)?;
        let method: Method = meta_field(&meta, "method", &p)?;
        let varied: Vec<String> = meta_field(&meta, "varied", &p)?;
        let base: Scene = meta_field(&meta, "base_scene", &p)?;
        let shard: (usize, usize) = meta_field(&meta, "shard", &p)?;
        let idx = varied
            .iter()
            .map(|v| {
                spec.factors
                    .iter()
                    .position(|f| &f.field == v)
                    .ok_or_else(|| {
                        ExperimentError::BadInput(format!(
                            "{}: varied: {v} is not a factor of its spec",
                            p.display()
                        ))
                    })
            })
            .collect::<Result<Vec<usize>, _>>()?;
        let this = EnsembleRun {
            spec,
            base,
            method,
            varied: idx,
            shard: (0, 1),
        };
        let key = serde_json::json!([this.spec, this.method, varied, shard.1, this.base]);
        match &run {
            Some((_, k)) if *k != key => {
                return Err(ExperimentError::BadInput(format!(
                    "{}: a shard of a different ensemble",
                    d.display()
                )));
            }
            Some(_) => {}
            None => run = Some((this.clone(), key)),
        }
        all.extend(read_rows(d, &this)?);
        wall += meta
            .get("wall_seconds")
            .and_then(|v| v.as_f64())
            .unwrap_or(0.0);
        trials += meta.get("trials_run").and_then(|v| v.as_u64()).unwrap_or(0) as usize;
    }
    let (run, _) = run.ok_or_else(|| {
        ExperimentError::BadInput("ensemble merge needs at least one shard directory".into())
    })?;
    all.sort_by_key(|r| r.set);
    if let Some(w) = all.windows(2).find(|w| w[0].set == w[1].set) {
        return Err(ExperimentError::BadInput(format!(
            "set {} appears in two shards",
            w[0].set
        )));
    }
    let a = analyse(&run, &all)?;
    prepare_out_dir(out)?;
    write_rows(out, &run, &all)?;
    write_meta(out, &run, wall, trials)?;
    write_analysis(out, &run, &a, &all)?;
    Ok((run, a))
}

#[cfg(test)]
mod tests;
