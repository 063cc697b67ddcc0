//! `ensemble` (with its shards) and `ensemble merge`.

use crate::cli::commands::parse_shard;
use crate::cli::{
    CliError, EnsembleArgs, EnsembleCommand, EnsembleMethod, Stop, catch_ctrl_c, jobs,
};
use crate::experiment::ensemble::{self, Analysis, EnsembleRun, EnsembleSpec, Method};
use std::io::Write;
use std::path::Path;

/// The claims' rates and the strongest factors of the headline outcomes, as text.
fn report(a: &Analysis, json: bool) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    if json {
        let v = serde_json::to_string(a)?;
        writeln!(out, "{v}").map_err(CliError::stdout)?;
        return Ok(());
    }
    for c in &a.claims {
        writeln!(
            out,
            "{:<28} holds in {:>4} of {:<4} sets ({:.0} %, 95 % CI {:.0}–{:.0} %): {}",
            c.claim,
            c.holds,
            c.sets,
            100.0 * c.holds as f64 / c.sets.max(1) as f64,
            100.0 * c.ci95.0,
            100.0 * c.ci95.1,
            c.words
        )
        .map_err(CliError::stdout)?;
    }
    for o in ensemble::figures_headline() {
        let mut rows: Vec<&ensemble::IndexRow> =
            a.indices.iter().filter(|r| r.outcome == o).collect();
        if rows.is_empty() {
            continue;
        }
        rows.sort_by(|a, b| b.strength().total_cmp(&a.strength()));
        let top: Vec<String> = rows
            .iter()
            .take(3)
            .map(|r| match (r.sobol, r.morris) {
                (Some(s), _) => format!(
                    "{} (ST {:.2}, {:.2}–{:.2})",
                    r.factor, s.st, s.st_ci.0, s.st_ci.1
                ),
                (_, Some(m)) => format!("{} (μ* {:.3}, σ {:.3})", r.factor, m.mu_star, m.sigma),
                _ => r.factor.clone(),
            })
            .collect();
        writeln!(out, "{o:<28} driven most by {}", top.join(", ")).map_err(CliError::stdout)?;
    }
    Ok(())
}

pub(in crate::cli) fn ensemble(a: EnsembleArgs, stop: &Stop) -> Result<(), CliError> {
    if let Some(EnsembleCommand::Merge { dirs, out }) = a.merge {
        let (run, analysis) = ensemble::merge(&dirs, &out)?;
        report(&analysis, false)?;
        let mut o = std::io::stdout().lock();
        writeln!(
            o,
            "merged {} sets from {} shards into {}",
            run.rows().len(),
            dirs.len(),
            out.display()
        )
        .map_err(CliError::stdout)?;
        return Ok(());
    }
    let r = a.run;
    let path = r.spec.as_deref().ok_or_else(|| {
        CliError::BadInput(
            "ensemble needs a SPEC file (scenes/ensembles/paper.ron is the paper's)".into(),
        )
    })?;
    let file = path.display().to_string();
    let (mut spec, base) = EnsembleSpec::load(path)?;
    if let Some(t) = r.trials {
        spec.trials = t;
    }
    let varied: Vec<usize> = if r.only.is_empty() {
        (0..spec.factors.len()).collect()
    } else {
        r.only
            .iter()
            .map(|f| {
                spec.factors
                    .iter()
                    .position(|g| &g.field == f)
                    .ok_or_else(|| {
                        CliError::BadInput(format!("--only {f}: not a factor of {file}"))
                    })
            })
            .collect::<Result<_, _>>()?
    };
    let method = match r.method {
        EnsembleMethod::Morris => Method::Morris {
            n: r.samples,
            levels: r.levels,
        },
        EnsembleMethod::Sobol => Method::Sobol { n: r.samples },
    };
    let shard = match &r.shard {
        Some(s) => parse_shard(s)?,
        None => (0, 1),
    };
    let run = EnsembleRun {
        spec,
        base,
        method,
        varied,
        shard,
    };
    run.check(&file)?;
    let jobs = jobs(r.jobs)?;
    let sets = run.rows().len();
    let mine = (0..sets).filter(|s| s % shard.1 == shard.0).count();
    catch_ctrl_c(stop);
    eprintln!(
        "ensemble: {mine} of {sets} parameter sets × {} trials on {jobs} threads -> {}",
        run.trials(&run.base).len(),
        r.out.display()
    );
    let bar = crate::experiment::progress_bar(mine, !r.json);
    let (rows, analysis) = ensemble::run(&run, Path::new(&*r.out), jobs, stop, &|_, _| bar.inc(1))?;
    bar.finish_and_clear();
    match analysis {
        Some(a) => report(&a, r.json)?,
        None => {
            let mut o = std::io::stdout().lock();
            writeln!(
                o,
                "shard {}/{}: {} sets in {}; join the shards with `pipesnake ensemble merge`",
                shard.0,
                shard.1,
                rows.len(),
                r.out.display()
            )
            .map_err(CliError::stdout)?;
        }
    }
    Ok(())
}
