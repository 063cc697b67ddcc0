//! `pipesnake tune`: the search of `experiment::tune` with a progress line per evaluation.

use super::super::*;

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
    catch_ctrl_c(stop);
    let bar = crate::experiment::progress_bar(spec.budget, !a.json);
    let fields: Vec<String> = spec.params.iter().map(|p| p.field.clone()).collect();
    let shown = |e: &tune::Evaluation| {
        let values: Vec<String> = fields
            .iter()
            .zip(&e.values)
            .map(|(f, v)| format!("{f}={v:.4}"))
            .collect();
        bar.set_message(format!(
            "{}: {}/{} succeeded, objective {:.4}",
            values.join(" "),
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
    let interval = |m: &tune::Measured| {
        format!(
            "{}/{} succeeded (95 % interval {:.2}–{:.2}), mean load {:.3} N·m, mean velocity {:.5} m/s",
            m.successes, m.trials, m.success_ci95.0, m.success_ci95.1, m.load_nm, m.velocity_mps
        )
    };
    let values: Vec<String> = fields
        .iter()
        .zip(&best.values)
        .map(|(f, v)| format!("{f}={v:.4}"))
        .collect();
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
