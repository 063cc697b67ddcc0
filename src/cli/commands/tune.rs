//! `pipesnake tune`: the search of `experiment::tune` (or, with `--over`, one search per value
//! of a held field) with a progress line per evaluation.

use crate::cli::args::TuneArgs;
use crate::cli::error::CliError;
use crate::cli::{Stop, catch_ctrl_c, jobs, load_scene};
use std::io::Write;

pub(in crate::cli) fn tune(a: TuneArgs, stop: &Stop) -> Result<(), CliError> {
    use crate::experiment::tune::{self, TuneSpec};
    let base = load_scene(a.scene.as_deref(), &a.set)?;
    let params = a
        .param
        .iter()
        .map(|s| tune::parse_param(s))
        .collect::<Result<Vec<_>, _>>()?;
    let spec = TuneSpec {
        params,
        objective: a.objective,
        budget: a.budget,
        trials: a.trials,
        check_trials: a.check_trials,
        controller: a.controller,
        seed: a.seed,
    };
    // Every bad range is refused before the progress bar or any trial.
    tune::check(&base, &spec)?;
    if let Some(over) = &a.over {
        let axis = tune::over::parse_over(over)?;
        tune::over::check_over(&base, &spec, &axis)?;
        return tune_over(&a, &base, &spec, &axis, stop);
    }
    catch_ctrl_c(stop);
    let bar = crate::experiment::progress_bar(spec.budget, !a.json);
    let shown = |e: &tune::Evaluation| {
        bar.set_message(format!(
            "{}: {}/{} succeeded, objective {:.4}",
            shown_values(&spec, &e.values).join(" "),
            e.measured.successes,
            e.measured.trials,
            e.objective
        ));
        bar.inc(1);
    };
    let result = tune::run(&base, &spec, &a.out, jobs(a.jobs)?, stop, &shown);
    bar.finish_and_clear();
    let t = result?;
    let best = &t.history[t.best];
    let values = shown_values(&spec, &best.values);
    if a.json {
        outln!(
            "{}",
            serde_json::json!({
                "objective": spec.objective,
                "evaluations": t.history.len(),
                "best": best,
                "held_out": t.held_out,
                "held_out_objective": t.held_out_objective,
                "out": a.out,
            })
        );
    } else {
        outln!(
            "best of {} evaluations: {} (objective {:.4})",
            t.history.len(),
            values.join(" "),
            best.objective
        );
        outln!("  in the search: {}", interval(&best.measured));
        outln!(
            "  held out (seeds from {}): {} (objective {:.4})",
            spec.seed + tune::HELD_OUT_SEEDS,
            interval(&t.held_out),
            t.held_out_objective
        );
        outln!(
            "wrote {}/history.csv, best.ron, tune.json and the figures",
            a.out.display()
        );
    }
    Ok(())
}

/// "m/n succeeded (95 % interval lo–hi), mean load …, mean velocity …".
fn interval(m: &crate::experiment::tune::Measured) -> String {
    format!(
        "{}/{} succeeded (95 % interval {:.2}–{:.2}), mean load {:.3} N·m, mean velocity {:.5} m/s",
        m.successes, m.trials, m.success_ci95.0, m.success_ci95.1, m.load_nm, m.velocity_mps
    )
}

/// "field=value" for each searched field.
fn shown_values(spec: &crate::experiment::tune::TuneSpec, values: &[f64]) -> Vec<String> {
    spec.params
        .iter()
        .zip(values)
        .map(|(p, v)| format!("{}={v:.4}", p.field))
        .collect()
}

/// `tune --over`: the search at each value, one line (or one JSON object) for all.
fn tune_over(
    a: &TuneArgs,
    base: &crate::scene::Scene,
    spec: &crate::experiment::tune::TuneSpec,
    axis: &crate::experiment::sweep::Axis,
    stop: &Stop,
) -> Result<(), CliError> {
    use crate::experiment::tune;
    catch_ctrl_c(stop);
    let bar = crate::experiment::progress_bar(spec.budget * axis.values.len(), !a.json);
    let shown = |k: usize, e: &tune::Evaluation| {
        bar.set_message(format!(
            "{}={}: {}: {}/{} succeeded, objective {:.4}",
            axis.field,
            axis.values[k],
            shown_values(spec, &e.values).join(" "),
            e.measured.successes,
            e.measured.trials,
            e.objective
        ));
        bar.inc(1);
    };
    let result = tune::over::run_over(base, spec, axis, &a.out, jobs(a.jobs)?, stop, &shown);
    bar.finish_and_clear();
    let rows = result?;
    if a.json {
        outln!(
            "{}",
            serde_json::json!({
                "over": axis.field,
                "objective": spec.objective,
                "values": rows.iter().map(tune::over::OverRow::summary).collect::<Vec<_>>(),
                "out": a.out,
            })
        );
    } else {
        for r in &rows {
            let best = &r.tuned.history[r.tuned.best];
            outln!(
                "{}={}: best {} (objective {:.4}); held out: {}",
                axis.field,
                r.value,
                shown_values(spec, &best.values).join(" "),
                best.objective,
                interval(&r.tuned.held_out)
            );
        }
        outln!(
            "wrote {}/over.csv, over.json, the figure over.png and each search in at-NN/",
            a.out.display()
        );
    }
    Ok(())
}
