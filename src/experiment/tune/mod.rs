//! `pipesnake tune`: a search over scene fields (r, the gains, the wave, …) for the values that
//! climb best, each evaluation a batch of trials run in parallel, the best point re-measured
//! on seeds the search never used.
//!
//! The optimiser is argmin's particle swarm (bounded, derivative-free, global, seeded; the
//! one `servo-fit` uses). Every evaluation runs the same seeds (common random numbers), so the
//! objective is a deterministic function of the point and the search is the same for the
//! same seed. The objective is explicit ([`Objective`]) and maximised.

use super::stats::{Z95, wilson};
use super::{ExperimentError, out_err, prepare_out_dir, run_parallel, write_atomic};
use crate::control::Mode;
use crate::gait::Direction;
use crate::optim::{self, Interval, Search};
use crate::scene::Scene;
use crate::sim::trial::{TrialResult, TrialSpec};
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

pub mod over;

/// One searched field and its range, `FIELD=LO:HI`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamRange {
    /// The scene field's path, e.g. `controller.ratio_r`.
    pub field: String,
    /// The lowest value searched.
    pub lo: f64,
    /// The highest value searched.
    pub hi: f64,
}

/// Parses `FIELD=LO:HI` (LO < HI, both finite).
pub fn parse_param(arg: &str) -> Result<ParamRange, ExperimentError> {
    let bad = |why: &str| ExperimentError::BadInput(format!("--param {arg}: {why}"));
    let (field, range) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected FIELD=LO:HI"))?;
    let field = field.trim();
    if field.is_empty() {
        return Err(bad("no field named"));
    }
    let (lo, hi) = range
        .split_once(':')
        .ok_or_else(|| bad("a range is LO:HI"))?;
    let num = |s: &str, what: &str| -> Result<f64, ExperimentError> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| bad(&format!("{what} is not a number")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(bad(&format!("{what} must be finite")))
        }
    };
    let (lo, hi) = (num(lo, "LO")?, num(hi, "HI")?);
    if lo >= hi {
        return Err(bad("LO must be below HI"));
    }
    Ok(ParamRange {
        field: field.to_string(),
        lo,
        hi,
    })
}

/// What the search maximises, from one evaluation's trials (n trials, s of them reaching the
/// end; W₋ the lower end of the success rate's 95 % Wilson interval; L̄ the mean motor load,
/// N·m; v̄ the mean head velocity, a failed trial counting 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// W₋ − 10⁻³·L̄: the success rate that the trials show with confidence; the load only
    /// breaks ties (a trial's step in W₋ is worth far more than any load).
    Success,
    /// −L̄ − 10·max(0, ½ − W₋): the lowest load among points where at least half the trials
    /// succeed with confidence; 10 N·m for each point of the interval below ½.
    Load,
    /// v̄, m/s: climbing speed, failures counted as standing still.
    Speed,
}

impl Objective {
    /// The objective's value for one evaluation's figures.
    pub fn value(self, e: &Measured) -> f64 {
        let (lo, _) = wilson(e.successes, e.trials, Z95);
        match self {
            Objective::Success => lo - 1e-3 * e.load_nm,
            Objective::Load => -e.load_nm - 10.0 * (0.5 - lo).max(0.0),
            Objective::Speed => e.velocity_mps,
        }
    }
}

/// What one batch of trials measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Measured {
    /// Trials run (both directions).
    pub trials: usize,
    /// Those that reached the end.
    pub successes: usize,
    /// The success rate's 95 % Wilson interval.
    pub success_ci95: (f64, f64),
    /// Mean motor load, N·m.
    pub load_nm: f64,
    /// Mean head velocity, m/s (a failed trial counts 0).
    pub velocity_mps: f64,
}

impl Measured {
    /// From trials' results.
    pub fn of(rs: &[TrialResult]) -> Self {
        let n = rs.len().max(1) as f64;
        let successes = rs.iter().filter(|r| r.reached_end).count();
        Self {
            trials: rs.len(),
            successes,
            success_ci95: wilson(successes, rs.len(), Z95),
            load_nm: rs.iter().map(|r| r.mean_load_nm).sum::<f64>() / n,
            velocity_mps: rs
                .iter()
                .filter(|r| r.reached_end)
                .map(|r| r.mean_velocity_mps.unwrap_or(0.0))
                .sum::<f64>()
                / n,
        }
    }
}

/// A search.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneSpec {
    /// The searched fields.
    pub params: Vec<ParamRange>,
    /// What is maximised.
    pub objective: Objective,
    /// Evaluations of the objective.
    pub budget: usize,
    /// Trials per direction at each evaluation.
    pub trials: usize,
    /// Trials per direction when the best point is re-measured on new seeds.
    pub check_trials: usize,
    /// The controller.
    pub controller: Mode,
    /// The swarm's seed; the evaluations' trials use seeds `seed …`, the re-measurement
    /// seeds from `seed + HELD_OUT_SEEDS`.
    pub seed: u64,
}

/// The re-measurement's seeds start this far from the search's.
pub const HELD_OUT_SEEDS: u64 = 1_000_000;

/// One evaluation of the search (a row of `history.csv`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Evaluation {
    /// Its number, from 0.
    pub index: usize,
    /// The fields' values.
    pub values: Vec<f64>,
    /// What its trials measured.
    pub measured: Measured,
    /// The objective.
    pub objective: f64,
}

/// What a search found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Tuned {
    /// Every evaluation, in order.
    pub history: Vec<Evaluation>,
    /// The best evaluation's index.
    pub best: usize,
    /// The best point re-measured on seeds the search never used.
    pub held_out: Measured,
    /// The objective on the held-out trials.
    pub held_out_objective: f64,
}

/// The scene at `values` of `params`, each set as `--set` would.
pub fn point_scene(
    base: &Scene,
    params: &[ParamRange],
    values: &[f64],
) -> Result<Scene, ExperimentError> {
    let mut s = base.clone();
    for (p, v) in params.iter().zip(values) {
        s.set_field(&p.field, &format!("{v}"), "--param")
            .map_err(|e| ExperimentError::BadInput(e.to_string()))?;
    }
    Ok(s)
}

/// Refuses a search that could not mean anything, before anything runs: no field, a field
/// given twice, a field the controller never reads, a field that does not take the range's
/// ends and middle (unknown, not a number, out of its valid range).
pub fn check(base: &Scene, spec: &TuneSpec) -> Result<(), ExperimentError> {
    if spec.params.is_empty() {
        return Err(ExperimentError::BadInput(
            "tune needs at least one --param FIELD=LO:HI".into(),
        ));
    }
    if spec.budget == 0 || spec.trials == 0 || spec.check_trials == 0 {
        return Err(ExperimentError::BadInput(
            "--budget, --trials and --check-trials must be at least 1".into(),
        ));
    }
    for (i, p) in spec.params.iter().enumerate() {
        if spec.params[..i].iter().any(|q| q.field == p.field) {
            return Err(ExperimentError::BadInput(format!(
                "--param {}: the field is given twice",
                p.field
            )));
        }
        if let Some(why) = crate::control::unread_field(spec.controller, &p.field) {
            return Err(ExperimentError::BadInput(format!(
                "--param {}: --controller {} never reads this field ({why}); every value would run the same trials",
                p.field,
                spec.controller.name()
            )));
        }
        for v in [p.lo, 0.5 * (p.lo + p.hi), p.hi] {
            base.clone()
                .set_field(&p.field, &format!("{v}"), "--param")
                .map_err(|e| ExperimentError::BadInput(e.to_string()))?;
        }
        // The swarm moves continuously: a field that takes only some values of its range
        // (a whole number, `robot.n`) cannot be searched; a sweep takes its values.
        let between = ((p.lo + 0.371 * (p.hi - p.lo)) * 1e6).round() / 1e6;
        if let Err(e) = base
            .clone()
            .set_field(&p.field, &format!("{between}"), "--param")
        {
            return Err(ExperimentError::BadInput(format!(
                "--param {}={}:{}: the search moves through every value of the range, and this field does not take them all ({e}); sweep its values instead (`pipesnake sweep --set {}=V1,V2,...`)",
                p.field, p.lo, p.hi, p.field
            )));
        }
    }
    Ok(())
}

/// Maximises `objective` over the box `params` with at most `budget` evaluations
/// ([`Search::for_budget`]); `evaluate` is called once per point and returns the objective.
/// Returns the best point and its objective.
pub fn maximise(
    params: &[ParamRange],
    budget: usize,
    seed: u64,
    evaluate: &(dyn Fn(&[f64]) -> f64 + Sync),
) -> Result<(Vec<f64>, f64), ExperimentError> {
    let bounds: Vec<Interval> = params
        .iter()
        .map(|p| Interval {
            min: p.lo,
            max: p.hi,
        })
        .collect();
    optim::maximise(evaluate, &bounds, Search::for_budget(budget, seed), &|| {})
        .map_err(|e| ExperimentError::BadInput(format!("tune: {e}")))
}

fn trials_at(scene: &Scene, controller: Mode, k: usize, seed: u64) -> Vec<TrialSpec> {
    let seeds: Vec<u64> = (0..k as u64).map(|i| seed + i).collect();
    trials_of(scene, controller, &seeds)
}

/// One trial up and one down on each of `seeds`: ups first, then downs.
fn trials_of(scene: &Scene, controller: Mode, seeds: &[u64]) -> Vec<TrialSpec> {
    let mut v = Vec::with_capacity(2 * seeds.len());
    for direction in [Direction::Up, Direction::Down] {
        for &seed in seeds {
            v.push(TrialSpec::new(scene.clone(), controller, direction, seed));
        }
    }
    v
}

/// One evaluation as the search makes it, for an optimiser of the caller's own (Optuna from
/// Python: `pipesnake.evaluate`): `scene` with `values` set (field path → value, as `--set`
/// takes them), one trial up and one down on each of `seeds`, run in parallel; what they
/// measured. Refused before anything runs: no seed, a field that does not take its value, or
/// one the controller never reads.
pub fn evaluate(
    scene: &Scene,
    values: &[(String, String)],
    controller: Mode,
    seeds: &[u64],
    jobs: usize,
    stop: &AtomicBool,
) -> Result<Measured, ExperimentError> {
    if seeds.is_empty() || jobs == 0 {
        return Err(ExperimentError::BadInput(
            "evaluate: needs at least one seed and one job".into(),
        ));
    }
    let mut s = scene.clone();
    for (field, value) in values {
        if let Some(why) = crate::control::unread_field(controller, field) {
            return Err(ExperimentError::BadInput(format!(
                "{field}: the {} controller never reads this field ({why})",
                controller.name()
            )));
        }
        s.set_field(field, value, "evaluate")
            .map_err(|e| ExperimentError::BadInput(e.to_string()))?;
    }
    let specs = trials_of(&s, controller, seeds);
    match run_all(&specs, jobs, stop)? {
        Some(results) => Ok(Measured::of(&results)),
        None => Err(ExperimentError::SearchInterrupted {
            done: 0,
            total: 1,
            csv: "(nothing written)".into(),
            held_out: false,
        }),
    }
}

/// Runs `specs` and returns their results in order, or `None` if stopped.
fn run_all(
    specs: &[TrialSpec],
    jobs: usize,
    stop: &AtomicBool,
) -> Result<Option<Vec<TrialResult>>, ExperimentError> {
    let mut done = run_parallel(specs, jobs, stop, &|_, _| {})?;
    if done.len() < specs.len() {
        return Ok(None);
    }
    done.sort_by_key(|(i, _, _)| *i);
    Ok(Some(done.into_iter().map(|(_, r, _)| r).collect()))
}

/// The header of `history.csv`.
fn history_header(params: &[ParamRange]) -> String {
    let mut h = String::from("evaluation");
    for p in params {
        h += &format!(",{}", p.field);
    }
    h + ",trials_both_directions,successes,success_rate,success_ci95_low,success_ci95_high,mean_load_nm,mean_velocity_mps,objective"
}

fn history_row(e: &Evaluation) -> String {
    let mut r = format!("{}", e.index);
    for v in &e.values {
        r += &format!(",{v}");
    }
    let m = &e.measured;
    r + &format!(
        ",{},{},{:.4},{:.4},{:.4},{:.4},{:.5},{:.6}",
        m.trials,
        m.successes,
        m.successes as f64 / m.trials.max(1) as f64,
        m.success_ci95.0,
        m.success_ci95.1,
        m.load_nm,
        m.velocity_mps,
        e.objective
    )
}

/// Runs the search: each evaluation's row appended to `out/history.csv` as it finishes (so a
/// stopped search keeps what it measured), then the best point re-measured on held-out
/// seeds, `best.ron` (its resolved scene), `tune.json` and the figures. `progress` is called
/// after each evaluation with it. Stopped (`stop`): the history so far stays and the error is
/// [`ExperimentError::SearchInterrupted`].
pub fn run(
    base: &Scene,
    spec: &TuneSpec,
    out: &Path,
    jobs: usize,
    stop: &AtomicBool,
    progress: &(dyn Fn(&Evaluation) + Sync),
) -> Result<Tuned, ExperimentError> {
    check(base, spec)?;
    prepare_out_dir(out)?;
    let history_path = out.join("history.csv");
    let file = crate::state::create_output(&history_path).map_err(|e| out_err(&history_path, e))?;
    let history: Mutex<(std::fs::File, Vec<Evaluation>, Option<ExperimentError>)> =
        Mutex::new((file, Vec::new(), None));
    {
        let mut h = history.lock().unwrap_or_else(|p| p.into_inner());
        writeln!(h.0, "{}", history_header(&spec.params)).map_err(|e| out_err(&history_path, e))?;
    }
    let evaluate = |x: &[f64]| -> f64 {
        if stop.load(Ordering::Relaxed) {
            return f64::NEG_INFINITY;
        }
        let fail = |e: ExperimentError| {
            let mut h = history.lock().unwrap_or_else(|p| p.into_inner());
            h.2.get_or_insert(e);
            f64::NEG_INFINITY
        };
        let scene = match point_scene(base, &spec.params, x) {
            Ok(s) => s,
            Err(e) => return fail(e),
        };
        let results = match run_all(
            &trials_at(&scene, spec.controller, spec.trials, spec.seed),
            jobs,
            stop,
        ) {
            Ok(Some(r)) => r,
            Ok(None) => return f64::NEG_INFINITY,
            Err(e) => return fail(e),
        };
        let measured = Measured::of(&results);
        let objective = spec.objective.value(&measured);
        let mut h = history.lock().unwrap_or_else(|p| p.into_inner());
        let e = Evaluation {
            index: h.1.len(),
            values: x.to_vec(),
            measured,
            objective,
        };
        let line = history_row(&e);
        let written = writeln!(h.0, "{line}").and_then(|_| h.0.flush());
        if let Err(err) = written {
            h.2.get_or_insert(out_err(&history_path, err));
        }
        progress(&e);
        h.1.push(e);
        objective
    };
    let searched = maximise(&spec.params, spec.budget, spec.seed, &evaluate);
    let (_, evaluations, failed) = history.into_inner().unwrap_or_else(|p| p.into_inner());
    if let Some(e) = failed {
        return Err(e);
    }
    if stop.load(Ordering::Relaxed) {
        return Err(ExperimentError::SearchInterrupted {
            done: evaluations.len(),
            total: spec.budget,
            csv: history_path.display().to_string(),
            held_out: false,
        });
    }
    searched?;
    // The best evaluation as measured (the swarm's own best is the same point).
    let best = evaluations
        .iter()
        .max_by(|a, b| {
            a.objective
                .total_cmp(&b.objective)
                .then(b.index.cmp(&a.index))
        })
        .ok_or_else(|| ExperimentError::BadInput("tune: no evaluation ran".into()))?
        .clone();
    let scene = point_scene(base, &spec.params, &best.values)?;
    let Some(results) = run_all(
        &trials_at(
            &scene,
            spec.controller,
            spec.check_trials,
            spec.seed + HELD_OUT_SEEDS,
        ),
        jobs,
        stop,
    )?
    else {
        return Err(ExperimentError::SearchInterrupted {
            done: evaluations.len(),
            total: spec.budget,
            csv: history_path.display().to_string(),
            held_out: true,
        });
    };
    let held_out = Measured::of(&results);
    let tuned = Tuned {
        held_out_objective: spec.objective.value(&held_out),
        held_out,
        best: best.index,
        history: evaluations,
    };
    write_outputs(out, spec, &scene, &tuned)?;
    Ok(tuned)
}

fn write_outputs(
    out: &Path,
    spec: &TuneSpec,
    best_scene: &Scene,
    t: &Tuned,
) -> Result<(), ExperimentError> {
    let best = &t.history[t.best];
    let mut head = String::from("// pipesnake tune: the best point of the search,");
    for (p, v) in spec.params.iter().zip(&best.values) {
        head += &format!(" {}={v}", p.field);
    }
    head += "\n";
    write_atomic(
        &out.join("best.ron"),
        (head + &best_scene.to_ron()).as_bytes(),
    )?;
    let summary = serde_json::json!({
        "objective": spec.objective,
        "controller": spec.controller.name(),
        "params": spec.params.iter().map(|p| serde_json::json!({"field": p.field, "lo": p.lo, "hi": p.hi})).collect::<Vec<_>>(),
        "budget": spec.budget,
        "evaluations": t.history.len(),
        "trials_per_direction": spec.trials,
        "seed": spec.seed,
        "best": best,
        "held_out": {
            "seeds_from": spec.seed + HELD_OUT_SEEDS,
            "trials_per_direction": spec.check_trials,
            "measured": t.held_out,
            "objective": t.held_out_objective,
        },
    });
    write_atomic(
        &out.join("tune.json"),
        serde_json::to_string_pretty(&summary)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    super::figures::save(
        out,
        "objective",
        &super::figures::TuneObjectiveFigure {
            objective: format!("{:?}", spec.objective).to_lowercase(),
            values: t.history.iter().map(|e| e.objective).collect(),
        },
    )?;
    for (k, p) in spec.params.iter().enumerate() {
        super::figures::save(
            out,
            &format!("param-{}", p.field.replace('.', "-")),
            &super::figures::TuneParamFigure {
                field: p.field.clone(),
                range: (p.lo, p.hi),
                points: t
                    .history
                    .iter()
                    .map(|e| (e.values[k], e.measured.clone()))
                    .collect(),
            },
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn range(field: &str, lo: f64, hi: f64) -> ParamRange {
        ParamRange {
            field: field.into(),
            lo,
            hi,
        }
    }

    #[test]
    fn the_search_finds_a_known_optimum_and_is_the_same_for_a_seed() {
        // −(x − 0.3)² − (y + 1.2)² on [0, 1] × [−2, 2]: the optimum (0.3, −1.2), value 0.
        let f = |x: &[f64]| -(x[0] - 0.3).powi(2) - (x[1] + 1.2).powi(2);
        let params = [range("a", 0.0, 1.0), range("b", -2.0, 2.0)];
        let (x, v) = maximise(&params, 200, 7, &f).unwrap();
        assert!(
            (x[0] - 0.3).abs() < 0.02 && (x[1] + 1.2).abs() < 0.02,
            "{x:?}"
        );
        assert!(v > -1e-3, "{v}");
        assert_eq!(maximise(&params, 200, 7, &f).unwrap(), (x, v));
        // An optimum on the box's edge: x = 1 (the range's end).
        let g = |x: &[f64]| x[0];
        let (x, _) = maximise(&[range("a", 0.0, 1.0)], 40, 1, &g).unwrap();
        assert!(x[0] > 0.98, "{x:?}");
    }

    #[test]
    fn the_budget_bounds_the_evaluations() {
        let n = std::sync::atomic::AtomicUsize::new(0);
        let f = |x: &[f64]| {
            n.fetch_add(1, Ordering::Relaxed);
            -x[0] * x[0]
        };
        maximise(&[range("a", -1.0, 1.0)], 24, 0, &f).unwrap();
        let used = n.load(Ordering::Relaxed);
        assert!((16..=24).contains(&used), "{used} evaluations of 24");
    }

    #[test]
    fn ranges_parse_and_bad_ones_are_refused() {
        assert_eq!(
            parse_param("controller.ratio_r=0.2:1").unwrap(),
            range("controller.ratio_r", 0.2, 1.0)
        );
        for (arg, why) in [
            ("controller.ratio_r", "FIELD=LO:HI"),
            ("controller.ratio_r=1:0.2", "LO must be below HI"),
            ("controller.ratio_r=0.5:0.5", "LO must be below HI"),
            ("controller.ratio_r=a:1", "LO is not a number"),
            ("controller.ratio_r=0:inf", "HI must be finite"),
            ("=0:1", "no field"),
            ("controller.ratio_r=0.5", "LO:HI"),
        ] {
            let e = parse_param(arg).unwrap_err().to_string();
            assert!(e.contains(why), "{arg}: {e}");
        }
    }

    #[test]
    fn a_search_that_cannot_mean_anything_is_refused_before_it_runs() {
        let base = Scene::paper();
        let spec = |params: Vec<ParamRange>, controller: Mode| TuneSpec {
            params,
            objective: Objective::Success,
            budget: 4,
            trials: 1,
            check_trials: 1,
            controller,
            seed: 0,
        };
        let ok = spec(vec![range("controller.ratio_r", 0.0, 1.0)], Mode::Hybrid);
        assert!(check(&base, &ok).is_ok());
        for (s, why) in [
            (
                spec(vec![range("controller.no_such", 0.0, 1.0)], Mode::Hybrid),
                "no_such",
            ),
            (
                spec(vec![range("controller.ratio_r", 0.0, 1.0)], Mode::Position),
                "never reads",
            ),
            (
                spec(vec![range("controller.ratio_r", 0.0, 2.0)], Mode::Hybrid),
                "ratio_r",
            ),
            (
                spec(
                    vec![
                        range("rack.gap_m", 0.15, 0.2),
                        range("rack.gap_m", 0.15, 0.2),
                    ],
                    Mode::Hybrid,
                ),
                "twice",
            ),
            (spec(vec![], Mode::Hybrid), "at least one --param"),
            // 6, 9 and 12 are whole numbers; the swarm's 10.386 would not be.
            (
                spec(vec![range("robot.n", 6.0, 12.0)], Mode::Hybrid),
                "does not take them all",
            ),
        ] {
            let e = check(&base, &s).unwrap_err().to_string();
            assert!(e.contains(why), "{why}: {e}");
        }
    }

    #[test]
    fn the_objectives_are_as_documented() {
        // 8 of 10 succeed: Wilson's 95 % interval from 0.4902 (by its formula, z = 1.96).
        let m = Measured {
            trials: 10,
            successes: 8,
            success_ci95: wilson(8, 10, Z95),
            load_nm: 1.5,
            velocity_mps: 0.004,
        };
        let lo = m.success_ci95.0;
        assert!((lo - 0.4902).abs() < 1e-3, "{lo}");
        assert!((Objective::Success.value(&m) - (lo - 0.0015)).abs() < 1e-12);
        assert!((Objective::Load.value(&m) - (-1.5 - 10.0 * (0.5 - lo))).abs() < 1e-12);
        assert_eq!(Objective::Speed.value(&m), 0.004);
    }
}
