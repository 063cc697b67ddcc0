//! `run`: one trial, its outputs (CSV, JSON, MCAP) and the live view on it.

use crate::cli::args::RunArgs;
use crate::cli::error::CliError;
use crate::cli::{Stop, catch_ctrl_c, error, positive_seconds, timeseries_csv, write_atomic};
use crate::scene::Scene;
use crate::sim::trial;
use crate::sim::trial::TrialSpec;
use crate::state::record::RecordTo;
use std::io::Write;

pub(in crate::cli) fn run_trial(a: RunArgs, stop: &Stop) -> Result<(), CliError> {
    let scene = a.control.scene()?;
    positive_seconds(a.seconds)?;
    if let Some(dir) = &a.out {
        error::out_dir("--out", dir)?;
    }
    let mut spec = TrialSpec::new(scene, a.control.controller, a.control.direction, a.seed);
    spec.r = a.control.r;
    spec.seconds = a.seconds;
    spec.record = a.out.is_some();
    let live = Live::new(a.foxglove.as_deref(), a.allow_remote, LiveControl::Settable)?;
    let recorder = open_outputs(
        RecordTo::from_flags(a.mcap.as_deref(), a.rosbag.as_deref()),
        live,
        &spec.scene,
        trial_info("run", &spec),
    )?;
    if recorder.is_some() {
        // Ctrl-C ends the trial (and its recording) cleanly.
        catch_ctrl_c(stop);
    }
    // Live, the trial runs at real time (a client watches it and sets its parameters).
    let realtime = a.foxglove.is_some();
    let (result, samples, recorder) = trial::run_recorded(&spec, recorder, Some(stop), realtime);
    let json = serde_json::to_string_pretty(&result)?;
    if let Some(dir) = &a.out {
        write_atomic(&dir.join("timeseries.csv"), &timeseries_csv(&samples))?;
        write_atomic(&dir.join("result.json"), &(json.clone() + "\n"))?;
    }
    // The trial's own results are written first: a recording that failed loses nothing else.
    let recorded = recorder.map(|r| r.finish(Some(&json)));
    if a.json {
        outln!("{}", serde_json::to_string(&result)?);
    } else {
        outln!(
            "{} {} seed {}: {} after {:.1} s, travel {} / {:.3} m, {} (no-slip {:.4} m/s), load {:.3} ± {:.3} N·m, {:.1}× real time",
            result.controller,
            result.direction,
            result.seed,
            result.end_detail,
            result.sim_seconds,
            crate::plot::fixed(result.travel_m, 3),
            result.course_travel_m,
            result.mean_velocity_mps.map_or(
                "no speed (the wave ran under one of its periods)".into(),
                |v| format!("{} m/s", crate::plot::fixed(v, 4))
            ),
            result.noslip_velocity_mps,
            result.mean_load_nm,
            result.load_std_nm,
            result.sim_seconds / result.wall_seconds.max(1e-9)
        );
    }
    if let Some(r) = recorded {
        print_recorded(r.map_err(CliError::Record)?);
    }
    if result.end_reason == "interrupted" {
        return Err(CliError::Interrupted("run".into()));
    }
    Ok(())
}

/// Whether a live client may set a run's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(in crate::cli) enum LiveControl {
    /// A simulated controller (`run`, `view`) or `robot --foxglove-control`.
    Settable,
    /// A powered robot without `--foxglove-control`: read-only.
    Robot,
    /// The mirror: it only reads the servos.
    Mirror,
}

/// `--foxglove [ADDR]`, checked before anything runs (the lean build only refuses it).
#[cfg_attr(not(feature = "foxglove-live"), allow(dead_code))]
pub(in crate::cli) struct Live<'a> {
    addr: &'a str,
    control: LiveControl,
}

impl<'a> Live<'a> {
    /// The live view of `--foxglove ADDR` (None without the flag). An address beyond this
    /// machine (not loopback) is refused unless `--allow-remote` (exit 2, before any port
    /// or bus is touched); with it, one warning line says who can now see (and, with
    /// control, move) what it serves.
    pub(in crate::cli) fn new(
        addr: Option<&'a str>,
        allow_remote: bool,
        control: LiveControl,
    ) -> Result<Option<Live<'a>>, CliError> {
        let Some(addr) = addr else {
            return Ok(None);
        };
        let Ok(sock) = addr.parse::<std::net::SocketAddr>() else {
            return Err(CliError::BadInput(format!(
                "--foxglove {addr}: not an address (HOST:PORT, e.g. 127.0.0.1:8765)"
            )));
        };
        if !sock.ip().is_loopback() {
            let what = match control {
                LiveControl::Settable => "see and steer it (r, wave speed, direction)",
                LiveControl::Robot | LiveControl::Mirror => "see it",
            };
            if !allow_remote {
                return Err(CliError::BadInput(format!(
                    "--foxglove {addr}: serves beyond this machine, without authentication or encryption: any client that reaches the port could {what}; add --allow-remote to mean it, or serve on 127.0.0.1 and reach it through an SSH tunnel (ssh -L 8765:127.0.0.1:8765 THIS-HOST)"
                )));
            }
            let port = match sock.port() {
                0 => "the port it serves on".to_string(),
                p => format!("port {p}"),
            };
            eprintln!(
                "warning: --foxglove {addr} --allow-remote: anyone who can reach {port} of this machine can {what} (no authentication, no encryption)"
            );
        }
        Ok(Some(Live { addr, control }))
    }
}

/// The recorder of `--mcap FILE` or `--rosbag DIR` and/or `--foxglove [ADDR]` (None:
/// neither), opened before anything runs.
pub(in crate::cli) fn open_outputs(
    to: Option<RecordTo<'_>>,
    live: Option<Live<'_>>,
    scene: &Scene,
    info: crate::state::record::RecordInfo,
) -> Result<Option<crate::state::record::Recorder>, CliError> {
    if to.is_none() && live.is_none() {
        return Ok(None);
    }
    let rec =
        crate::state::record::Recorder::open_to(to, scene, &info).map_err(CliError::Record)?;
    serve_live(rec, live).map(Some)
}

#[cfg(feature = "foxglove-live")]
pub(in crate::cli) fn serve_live(
    mut rec: crate::state::record::Recorder,
    live: Option<Live<'_>>,
) -> Result<crate::state::record::Recorder, CliError> {
    use crate::foxglove_live::Control;
    if let Some(live) = live {
        let control = match live.control {
            LiveControl::Settable => Control::Settable,
            LiveControl::Robot => Control::ReadOnly(
                "read-only: this live view shows a powered robot; start `pipesnake robot` with --foxglove-control to let clients set r, wave_speed and direction".into(),
            ),
            LiveControl::Mirror => Control::ReadOnly(
                "read-only: the mirror only reads the servos; nothing can be set".into(),
            ),
        };
        let at = crate::foxglove_live::serve(&mut rec, live.addr, control)
            .map_err(|e| CliError::Live(e.to_string()))?;
        eprintln!(
            "foxglove: serving ws://{at} (Foxglove: Open connection, Foxglove WebSocket){}",
            match live.control {
                LiveControl::Settable => "; parameters r, wave_speed, direction",
                LiveControl::Robot => "; read-only (--foxglove-control lets clients steer)",
                LiveControl::Mirror => "; read-only",
            }
        );
    }
    Ok(rec)
}

#[cfg(not(feature = "foxglove-live"))]
pub(in crate::cli) fn serve_live(
    rec: crate::state::record::Recorder,
    live: Option<Live<'_>>,
) -> Result<crate::state::record::Recorder, CliError> {
    match live {
        Some(_) => Err(CliError::NoLiveView),
        None => Ok(rec),
    }
}

/// The recording's metadata for a trial.
pub(in crate::cli) fn trial_info(
    command: &str,
    spec: &TrialSpec,
) -> crate::state::record::RecordInfo {
    crate::state::record::RecordInfo {
        command: command.into(),
        seed: Some(spec.seed),
        controller: Some(spec.mode.name().into()),
        direction: Some(spec.direction.name().into()),
        clock: crate::state::record::RecordClock::Simulation,
    }
}

/// `recorded FILE: N messages, B bytes` on stderr, when a file was written (not for a live
/// view alone).
pub(in crate::cli) fn print_recorded(s: Option<crate::state::record::RecordSummary>) {
    if let Some(s) = s {
        eprintln!(
            "recorded {}: {} messages, {} bytes, {:.3} s spent recording",
            s.path.display(),
            s.messages,
            s.bytes,
            s.seconds
        );
    }
}
