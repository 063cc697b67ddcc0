//! `soak sim` and `soak bus`.

use crate::cli::args::{SoakBusArgs, SoakSimArgs};
use crate::cli::error::CliError;
use crate::cli::{Stop, catch_ctrl_c, positive_seconds};
use std::io::Write;

/// Checks an optional `--seconds`.
pub(in crate::cli) fn soak_sim(a: SoakSimArgs, stop: &Stop) -> Result<(), CliError> {
    let scene = a.scene.load()?;
    positive_seconds(Some(a.seconds))?;
    catch_ctrl_c(stop);
    let s = crate::soak::sim(&scene, a.controller, a.seed, a.seconds, stop);
    if a.json {
        outln!("{}", serde_json::to_string(&s)?);
    } else {
        out!("{s}");
    }
    if s.invalid_physics > 0 {
        return Err(CliError::Soak(format!(
            "soak sim: the physics became invalid in {} trial(s)",
            s.invalid_physics
        )));
    }
    Ok(())
}

pub(in crate::cli) fn soak_bus(a: SoakBusArgs, stop: &Stop) -> Result<(), CliError> {
    let scene = a.scene.load()?;
    positive_seconds(Some(a.seconds))?;
    catch_ctrl_c(stop);
    let s = crate::soak::bus(&scene, a.seed, a.seconds, stop)
        .map_err(|e| CliError::Soak(format!("soak bus: {e}")))?;
    if a.json {
        outln!("{}", serde_json::to_string(&s)?);
    } else {
        out!("{s}");
    }
    if !s.drive.end.is_clean() {
        return Err(CliError::DriveStopped(s.drive.end.clone()));
    }
    Ok(())
}
