//! `experiment` and `sweep` (with its shards).

use crate::cli::args::{ExperimentArgs, SweepArgs, SweepCommand};
use crate::cli::error::CliError;
use crate::cli::{Stop, catch_ctrl_c, jobs, load_scene};
use crate::control::Mode;
use std::io::Write;
use std::path::Path;

pub(in crate::cli) fn experiment(a: ExperimentArgs, stop: &Stop) -> Result<(), CliError> {
    let scene = load_scene(a.scene.as_deref(), &a.set)?;
    if a.trials == 0 {
        return Err(CliError::BadInput("--trials must be at least 1".into()));
    }
    let spec = crate::experiment::ExperimentSpec {
        scene,
        trials: a.trials,
        seed: a.seed,
        jobs: jobs(a.jobs)?,
        out: a.out.to_path_buf(),
        modes: Mode::ALL.to_vec(),
        mcap: a
            .mcap_dir
            .as_deref()
            .or(a.rosbag_dir.as_deref())
            .map(Path::to_path_buf),
        rosbag: a.rosbag_dir.is_some(),
    };
    if let Some(dir) = &spec.mcap {
        crate::experiment::check_recordings(
            dir,
            &crate::experiment::trial_specs(&spec),
            spec.rosbag,
        )?;
    }
    catch_ctrl_c(stop);
    eprintln!(
        "experiment: {} trials on {} threads -> {}",
        8 * a.trials,
        spec.jobs,
        a.out.display()
    );
    let outcome = crate::experiment::run(&spec, stop, true)?;
    out!(
        "{}",
        crate::experiment::report::summary_table(&outcome.summary)
    );
    for c in crate::experiment::report::comparisons(&outcome.summary) {
        outln!(
            "{:<22} {} ({})",
            format!("{}:", c.verdict.word()),
            c.claim,
            c.detail
        );
    }
    outln!(
        "{} trials in {:.1} s; report: {}",
        outcome.results.len(),
        outcome.wall_seconds,
        a.out.join("report.md").display()
    );
    Ok(())
}

pub(in crate::cli) fn parse_shard(s: &str) -> Result<(usize, usize), CliError> {
    let bad = || CliError::BadInput(format!("--shard {s}: expected I/N with 0 <= I < N"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

pub(in crate::cli) fn sweep(a: SweepArgs, stop: &Stop) -> Result<(), CliError> {
    use crate::experiment::sweep;
    if let Some(SweepCommand::Merge { dirs, out }) = a.merge {
        let rows = sweep::merge(&dirs, &out)?;
        outln!(
            "merged {} grid points from {} shards into {}",
            rows.len(),
            dirs.len(),
            out.display()
        );
        return Ok(());
    }
    let r = a.run;
    let mut base = load_scene(r.scene.as_deref(), &[])?;
    if let Some(h) = r.hold.iter().find(|h| !h.contains('=')) {
        return Err(CliError::BadInput(format!(
            "--hold {h}: expected FIELD=VALUE"
        )));
    }
    base.apply_sets(&r.hold, "--hold")?;
    let axes = r
        .set
        .iter()
        .map(|s| sweep::parse_axis(s))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some((h, a)) = r.hold.iter().find_map(|h| {
        let field = h.split_once('=').map_or(h.as_str(), |(f, _)| f.trim());
        axes.iter().find(|a| a.field == field).map(|a| (h, a))
    }) {
        return Err(CliError::BadInput(format!(
            "--hold {h}: {} is also swept (--set {}=…); a field is held or swept, not both",
            a.field, a.field
        )));
    }
    if r.trials == 0 {
        return Err(CliError::BadInput("--trials must be at least 1".into()));
    }
    let shard = match &r.shard {
        Some(s) => parse_shard(s)?,
        None => (0, 1),
    };
    let spec = sweep::SweepSpec {
        axes,
        controller: r.controller,
        trials: r.trials,
        seed: r.seed,
        shard,
    };
    catch_ctrl_c(stop);
    let rows = sweep::run(&base, &spec, &r.out, jobs(r.jobs)?, stop, true)?;
    outln!(
        "{:<8} {:<30} {:>9} {:>14} {:>10}",
        "point",
        "values",
        "success",
        "velocity m/s",
        "load N·m"
    );
    for p in &rows {
        outln!(
            "{:<8} {:<30} {:>9} {:>14} {:>10.3}",
            p.point,
            p.values.join(", "),
            format!("{}/{}", p.successes, p.trials),
            p.velocity_mps.map_or("—".into(), |v| format!("{v:.4}")),
            p.load_nm
        );
    }
    outln!("wrote {}", r.out.join("sweep.csv").display());
    Ok(())
}
