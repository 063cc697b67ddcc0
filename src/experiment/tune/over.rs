//! `pipesnake tune --over FIELD=V1,V2,…`: the whole search again at each value of a field the
//! search does not vary (a pipe spacing, a pipe radius, the robot's length), each value's
//! best point re-measured on the same held-out seeds, so a researcher moving the robot to
//! another rack gets the best r (or gains) per rack with intervals, not one r for all.
//!
//! Each value's search is [`super::run`] on the base scene with the field set, in a folder of
//! its own (`at-00`, `at-01`, …: its `history.csv`, `best.ron`, `tune.json` and figures);
//! `over.csv` gets one row per value as its search finishes, `over.json` and the figure
//! `over.png|svg` (the best value of each searched field, and the held-out success rate with
//! its interval, against the field's value) come at the end.

use super::{Measured, TuneSpec, Tuned, check};
use crate::experiment::sweep::{Axis, check_axes, parse_axis};
use crate::experiment::{ExperimentError, out_err, prepare_out_dir, write_atomic};
use crate::scene::Scene;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// One value of `--over` and what its search found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OverRow {
    /// The value, as given.
    pub value: String,
    /// The folder of its search, relative to `--out`.
    pub dir: String,
    /// Its search.
    pub tuned: Tuned,
}

impl OverRow {
    /// The row as `over.json` and `tune --over --json` give it: the value, its folder, the
    /// best evaluation, the held-out measurement and objective.
    pub fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "value": self.value,
            "dir": self.dir,
            "best": self.tuned.history[self.tuned.best],
            "held_out": self.tuned.held_out,
            "held_out_objective": self.tuned.held_out_objective,
        })
    }
}

/// The sweep's refusal of an axis, worded for the flag the user gave (`--over`, not `--set`).
fn as_over(e: ExperimentError) -> ExperimentError {
    match e {
        ExperimentError::BadInput(m) => {
            ExperimentError::BadInput(m.replacen("--set ", "--over ", 1))
        }
        other => other,
    }
}

/// Parses `--over FIELD=V1,V2,…` (or `FIELD=START:STOP:COUNT`), as `sweep --set` does.
pub fn parse_over(arg: &str) -> Result<Axis, ExperimentError> {
    parse_axis(arg).map_err(as_over)
}

/// The base scene with `axis.field` set to `value`.
fn scene_at(base: &Scene, axis: &Axis, value: &str) -> Result<Scene, ExperimentError> {
    let mut s = base.clone();
    s.set_field(&axis.field, value, "--over")
        .map_err(|e| ExperimentError::BadInput(e.to_string()))?;
    Ok(s)
}

/// Refuses an `--over` that could not mean anything, before anything runs: a field that is
/// also searched, a value given twice, a field the controller never reads, a value the field
/// does not take, or a search that is refused at any of the values.
pub fn check_over(base: &Scene, spec: &TuneSpec, axis: &Axis) -> Result<(), ExperimentError> {
    if spec.params.iter().any(|p| p.field == axis.field) {
        return Err(ExperimentError::BadInput(format!(
            "--over {}: the field is also searched (--param); a field is searched or held at values, not both",
            axis.field
        )));
    }
    check_axes(std::slice::from_ref(axis), spec.controller).map_err(as_over)?;
    for v in &axis.values {
        check(&scene_at(base, axis, v)?, spec)?;
    }
    Ok(())
}

/// The header of `over.csv`: the field, each searched field's best value, the search's own
/// measurement of the best point, the held-out one, and the search's folder.
fn over_header(axis: &Axis, spec: &TuneSpec) -> String {
    let mut h = axis.field.clone();
    for p in &spec.params {
        h += &format!(",best_{}", p.field);
    }
    h + ",objective,search_trials,search_successes,search_ci95_lo,search_ci95_hi,\
         held_out_trials,held_out_successes,held_out_success_rate,held_out_ci95_lo,\
         held_out_ci95_hi,held_out_mean_load_nm,held_out_mean_velocity_mps,held_out_objective,dir"
}

fn over_row(r: &OverRow) -> String {
    let best = &r.tuned.history[r.tuned.best];
    let (s, h) = (&best.measured, &r.tuned.held_out);
    let mut line = r.value.clone();
    for v in &best.values {
        line += &format!(",{v}");
    }
    line + &format!(
        ",{:.6},{},{},{:.4},{:.4},{},{},{:.4},{:.4},{:.4},{:.4},{:.5},{:.6},{}",
        best.objective,
        s.trials,
        s.successes,
        s.success_ci95.0,
        s.success_ci95.1,
        h.trials,
        h.successes,
        h.successes as f64 / h.trials.max(1) as f64,
        h.success_ci95.0,
        h.success_ci95.1,
        h.load_nm,
        h.velocity_mps,
        r.tuned.held_out_objective,
        r.dir
    )
}

/// Runs the search at each value of `axis` (see the module's doc). `progress` is called
/// after every evaluation of every search with the value's index. Stopped (`stop`): the
/// values finished stay in `over.csv`, the one under way keeps its `history.csv`, and the
/// error is the search's [`ExperimentError::SearchInterrupted`].
pub fn run_over(
    base: &Scene,
    spec: &TuneSpec,
    axis: &Axis,
    out: &Path,
    jobs: usize,
    stop: &AtomicBool,
    progress: &(dyn Fn(usize, &super::Evaluation) + Sync),
) -> Result<Vec<OverRow>, ExperimentError> {
    check_over(base, spec, axis)?;
    prepare_out_dir(out)?;
    let csv_path = out.join("over.csv");
    let mut csv = crate::state::create_output(&csv_path).map_err(|e| out_err(&csv_path, e))?;
    writeln!(csv, "{}", over_header(axis, spec)).map_err(|e| out_err(&csv_path, e))?;
    let mut rows = Vec::with_capacity(axis.values.len());
    for (k, value) in axis.values.iter().enumerate() {
        let dir = format!("at-{k:02}");
        let scene = scene_at(base, axis, value)?;
        let tuned = super::run(&scene, spec, &out.join(&dir), jobs, stop, &|e| {
            progress(k, e)
        })
        .map_err(|e| match e {
            ExperimentError::SearchInterrupted { .. } => ExperimentError::OverInterrupted {
                finished: k,
                values: axis.values.len(),
                field: axis.field.clone(),
                value: value.clone(),
                over_csv: csv_path.display().to_string(),
                search: e.to_string(),
            },
            e => e,
        })?;
        let row = OverRow {
            value: value.clone(),
            dir,
            tuned,
        };
        writeln!(csv, "{}", over_row(&row))
            .and_then(|_| csv.flush())
            .map_err(|e| out_err(&csv_path, e))?;
        rows.push(row);
    }
    let summary = serde_json::json!({
        "over": axis.field,
        "objective": spec.objective,
        "controller": spec.controller.name(),
        "params": spec.params.iter().map(|p| serde_json::json!({"field": p.field, "lo": p.lo, "hi": p.hi})).collect::<Vec<_>>(),
        "budget": spec.budget,
        "trials_per_direction": spec.trials,
        "seed": spec.seed,
        "held_out_seeds_from": spec.seed + super::HELD_OUT_SEEDS,
        "held_out_trials_per_direction": spec.check_trials,
        "values": rows.iter().map(OverRow::summary).collect::<Vec<_>>(),
    });
    write_atomic(
        &out.join("over.json"),
        serde_json::to_string_pretty(&summary)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    crate::experiment::figures::save(
        out,
        "over",
        &crate::experiment::figures::TuneOverFigure {
            field: axis.field.clone(),
            params: spec
                .params
                .iter()
                .map(|p| (p.field.clone(), p.lo, p.hi))
                .collect(),
            points: rows
                .iter()
                .map(|r| {
                    let best = &r.tuned.history[r.tuned.best];
                    (
                        r.value.clone(),
                        best.values.clone(),
                        best.measured.clone(),
                        r.tuned.held_out.clone(),
                    )
                })
                .collect::<Vec<(String, Vec<f64>, Measured, Measured)>>(),
        },
    )?;
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::super::{Objective, ParamRange};
    use super::*;
    use crate::control::Mode;

    fn spec(field: &str) -> TuneSpec {
        TuneSpec {
            params: vec![ParamRange {
                field: field.into(),
                lo: 0.0,
                hi: 1.0,
            }],
            objective: Objective::Success,
            budget: 2,
            trials: 1,
            check_trials: 1,
            controller: Mode::Hybrid,
            seed: 0,
        }
    }

    fn refused(arg: &str, spec: &TuneSpec) -> String {
        let base = Scene::paper();
        match parse_over(arg).and_then(|a| check_over(&base, spec, &a)) {
            Err(ExperimentError::BadInput(m)) => m,
            other => panic!("{arg}: expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn an_over_that_could_not_mean_anything_is_refused_naming_it() {
        let s = spec("controller.ratio_r");
        assert!(refused("controller.ratio_r=0.2,0.4", &s).contains("also searched"));
        assert!(refused("rack.gap_m=0.13,0.13", &s).contains("given twice"));
        assert!(refused("rack.gap_m=", &s).starts_with("--over rack.gap_m="));
        assert!(refused("rack.no_such=1,2", &s).contains("no_such"));
        assert!(refused("rack.gap_m=0.13,wide", &s).contains("gap_m"));
        let mut p = spec("controller.ratio_r");
        p.controller = Mode::Position;
        p.params[0].field = "gait.temporal_frequency_rad_per_s".into();
        assert!(refused("controller.ratio_r=0.2,0.4", &p).contains("never reads"));
        // And a sound one passes, every value of it.
        let base = Scene::paper();
        let a = parse_over("rack.gap_m=0.12:0.18:4").unwrap();
        assert_eq!(a.values, ["0.12", "0.14", "0.16", "0.18"]);
        assert!(check_over(&base, &s, &a).is_ok());
    }

    #[test]
    fn the_table_names_each_value_and_its_search() {
        // A row worked out by hand from one evaluation and its held-out measurement.
        let m = |trials, successes, ci: (f64, f64)| Measured {
            trials,
            successes,
            success_ci95: ci,
            load_nm: 0.5,
            velocity_mps: 0.05,
        };
        let row = OverRow {
            value: "0.16".into(),
            dir: "at-01".into(),
            tuned: Tuned {
                history: vec![super::super::Evaluation {
                    index: 0,
                    values: vec![0.75],
                    measured: m(6, 6, (0.61, 1.0)),
                    objective: 0.6095,
                }],
                best: 0,
                held_out: m(20, 19, (0.76, 0.99)),
                held_out_objective: 0.7634,
            },
        };
        let s = spec("controller.ratio_r");
        let a = parse_over("rack.gap_m=0.13,0.16").unwrap();
        let header = over_header(&a, &s);
        let line = over_row(&row);
        assert_eq!(header.split(',').count(), line.split(',').count());
        assert!(header.starts_with("rack.gap_m,best_controller.ratio_r,objective,"));
        assert_eq!(
            line,
            "0.16,0.75,0.609500,6,6,0.6100,1.0000,20,19,0.9500,0.7600,0.9900,0.5000,0.05000,0.763400,at-01"
        );
    }
}
