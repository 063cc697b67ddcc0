//! `pipesnake compare A B`: two recordings' joint states lined up (`state::compare`), a table
//! per joint, and with `--out` its CSV and figure.

use crate::cli::args::CompareArgs;
use crate::cli::error::CliError;
use crate::cli::{error, write_atomic};
use std::io::Write;

pub(in crate::cli) fn compare(a: CompareArgs) -> Result<(), CliError> {
    use crate::state::compare;
    if let Some(dir) = &a.out {
        error::out_dir("--out", dir)?;
    }
    let ra = compare::read_joint_states(&a.a)?;
    let rb = compare::read_joint_states(&a.b)?;
    let c = compare::compare(&ra, &rb);
    if c.joints.is_empty() {
        return Err(CliError::BadInput(format!(
            "compare: {} and {} have no joint name in common",
            a.a.display(),
            a.b.display()
        )));
    }
    if let Some(dir) = &a.out {
        write_atomic(&dir.join("compare.csv"), &compare::csv(&c))?;
        let fig = crate::experiment::figures::CompareFigure {
            title: format!("{} against {}", name_of(&a.a), name_of(&a.b)),
            comparison: c.clone(),
        };
        crate::experiment::figures::save(dir, "compare", &fig)?;
    }
    if a.json {
        outln!("{}", serde_json::to_string(&c)?);
        return Ok(());
    }
    outln!(
        "{} joint states of {} ({:.2} s) against {} ({:.2} s): {} compared, {} outside B's span",
        ra.len(),
        a.a.display(),
        c.duration_s.0,
        a.b.display(),
        c.duration_s.1,
        c.compared_samples,
        c.outside_samples
    );
    outln!(
        "{:<12} {:>8} {:>14} {:>14} {:>14} {:>14}",
        "joint",
        "samples",
        "angle rms rad",
        "angle max rad",
        "torque rms Nm",
        "torque max Nm"
    );
    for j in &c.joints {
        outln!(
            "{:<12} {:>8} {:>14.6} {:>14.6} {:>14.6} {:>14.6}",
            j.joint,
            j.samples,
            j.angle_rms_rad,
            j.angle_max_rad,
            j.torque_rms_nm,
            j.torque_max_nm
        );
    }
    for (which, names) in [("A", &c.only_in_a), ("B", &c.only_in_b)] {
        if !names.is_empty() {
            outln!("only in {which}: {}", names.join(", "));
        }
    }
    if let Some(dir) = &a.out {
        outln!("wrote {}/compare.csv and compare.png", dir.display());
    }
    Ok(())
}

fn name_of(p: &std::path::Path) -> String {
    p.file_name().map_or_else(
        || p.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}
