//! `view`, and the viewer as the other commands open it (`--view`, `--screenshot`).

use crate::cli::args::{DisplayArgs, ViewArgs, WindowArgs};
use crate::cli::commands::Live;
#[cfg(feature = "render")]
use crate::cli::commands::print_recorded;
use crate::cli::commands::trial_info;
use crate::cli::commands::{LiveControl, open_outputs};
use crate::cli::error::CliError;
use crate::cli::{Stop, catch_ctrl_c};
use crate::scene::Scene;
use crate::serial::SerialPlugin;
use crate::sim::trial::TrialSpec;
use crate::state::record::RecordTo;
use crate::view::{Source as ViewSource, display_available};
use std::sync::atomic::Ordering;

/// Parses `WxH`.
pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), CliError> {
    let bad = || {
        CliError::BadInput(format!(
            "--size {s}: expected WxH, e.g. 1280x720, each 64 to 8192"
        ))
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(64..=8192).contains(&w) || !(64..=8192).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

pub(in crate::cli) fn view(a: ViewArgs, stop: &Stop) -> Result<(), CliError> {
    let scene = a.control.scene()?;
    let size = a.window.check()?;
    let mut spec = TrialSpec::new(
        scene.clone(),
        a.control.controller,
        a.control.direction,
        a.seed,
    );
    spec.r = a.control.r;
    let live = Live::new(a.foxglove.as_deref(), a.allow_remote, LiveControl::Settable)?;
    let recorder = open_outputs(
        RecordTo::from_flags(a.mcap.as_deref(), a.rosbag.as_deref()),
        live,
        &spec.scene,
        trial_info("view", &spec),
    )?;
    catch_ctrl_c(stop);
    view_impl(
        ViewSource::Sim(spec),
        scene,
        a.paused,
        &a.window,
        size,
        Some(stop.clone()),
        recorder,
    )
}

/// Whether to open the viewer for a robot, mirror or virtual bus: `--headless` never;
/// `--view` or `--screenshot` always (an error where it cannot); else where the build has
/// the viewer and a display is set.
pub(in crate::cli) fn wants_viewer(
    d: &DisplayArgs,
    command: &'static str,
) -> Result<bool, CliError> {
    d.window.check()?;
    if d.headless {
        return Ok(false);
    }
    let asked = d.view || d.window.screenshot.is_some();
    if !cfg!(feature = "render") {
        return if asked {
            Err(CliError::NotBuilt(command))
        } else {
            Ok(false)
        };
    }
    if display_available() {
        return Ok(true);
    }
    if asked {
        return Err(CliError::NoDisplay(format!(
            "pipesnake {command} --view: no display (DISPLAY or WAYLAND_DISPLAY); run it under xvfb-run with --screenshot, or with --headless"
        )));
    }
    eprintln!(
        "note: no display: running headless (--headless says so; --view insists on the viewer)"
    );
    Ok(false)
}

/// Runs `work` on the bus thread of a [`SerialPlugin`], in the viewer's app when `show`
/// (the viewer shows `rx`), else in a headless one; when the app ends (the viewer closed,
/// Ctrl-C) `stop` ends the work (a driven robot then turns torque off) and its result is
/// returned.
pub(in crate::cli) fn with_viewer<T: Send + 'static>(
    stop: &Stop,
    rx: crate::state::LiveRx,
    show: Option<(Scene, &WindowArgs)>,
    work: impl FnOnce() -> Result<T, CliError> + Send + 'static,
) -> Result<T, CliError> {
    let size = show.as_ref().map(|(_, w)| w.check()).transpose()?;
    let (plugin, outcome) =
        SerialPlugin::spawn(stop.clone(), rx, work).map_err(CliError::BusThread)?;
    let (Some((scene, window)), Some(size)) = (show, size) else {
        return crate::serial::run_headless(plugin, outcome)
            .map_err(|_| CliError::BusThreadPanicked)?;
    };
    // The viewer opens on the first measured snapshot (the servos answered the set-up, or
    // the virtual bus has built its sim); if the work fails first (no servo answers, a wrong
    // model), its error is the result and no window opens.
    if !plugin.wait_measured(std::time::Duration::from_secs(60)) {
        plugin.stop();
        return outcome
            .take()
            .ok_or(CliError::BusThreadPanicked)?
            .map_err(|_| CliError::BusThreadPanicked)?;
    }
    // A viewer that panics (no GPU adapter, a driver bug) must not take the bus thread down
    // with it before that thread has switched torque off: the unwinding drops the app, whose
    // serial plugin stops and joins the thread.
    let shown = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        show_live(plugin, scene, window, size, stop.clone())
    }))
    .unwrap_or(Err(CliError::ViewerCrashed));
    stop.store(true, Ordering::SeqCst);
    let res = outcome
        .take()
        .ok_or(CliError::BusThreadPanicked)?
        .map_err(|_| CliError::BusThreadPanicked)?;
    shown?;
    res
}

/// The viewer's options for `source` and the window flags.
#[cfg(feature = "render")]
pub(in crate::cli) fn view_options(
    source: ViewSource,
    scene: Scene,
    paused: bool,
    window: &WindowArgs,
    size: (u32, u32),
    close_when: Option<Stop>,
) -> crate::view::ViewOptions {
    crate::view::ViewOptions {
        source,
        scene,
        paused,
        screenshot: window.screenshot.clone().map(|p| p.0),
        frames: window.frames,
        size,
        close_when,
        side_view: window.side_view,
    }
}

/// The viewer's app with the serial plugin: shows the bus thread's live snapshots.
#[cfg(feature = "render")]
pub(in crate::cli) fn show_live<T: Send + 'static>(
    plugin: SerialPlugin<T>,
    scene: Scene,
    window: &WindowArgs,
    size: (u32, u32),
    stop: Stop,
) -> Result<(), CliError> {
    let source = ViewSource::Live(plugin.live.clone());
    let opts = view_options(source, scene, false, window, size, Some(stop));
    let mut app = crate::view::app(opts)?;
    app.add_plugins(plugin);
    Ok(crate::view::run_app(app)?)
}

#[cfg(not(feature = "render"))]
pub(in crate::cli) fn show_live<T: Send + 'static>(
    plugin: SerialPlugin<T>,
    _: Scene,
    _: &WindowArgs,
    _: (u32, u32),
    _: Stop,
) -> Result<(), CliError> {
    plugin.stop();
    Err(CliError::NotBuilt("view"))
}

#[cfg(feature = "render")]
pub(in crate::cli) fn view_impl(
    source: ViewSource,
    scene: Scene,
    paused: bool,
    window: &WindowArgs,
    size: (u32, u32),
    close_when: Option<Stop>,
    recorder: Option<crate::state::record::Recorder>,
) -> Result<(), CliError> {
    let opts = view_options(source, scene, paused, window, size, close_when);
    let mut app = crate::view::app(opts)?;
    let outcome = crate::sim::RecordOutcome::default();
    if let Some(r) = recorder {
        app.insert_resource(crate::sim::Recording::new(r))
            .insert_resource(outcome.clone())
            .add_systems(bevy::app::Last, crate::sim::finish_recording_on_exit);
    }
    crate::view::run_app(app)?;
    let finished = outcome.0.lock().ok().and_then(|mut o| o.take());
    if let Some(r) = finished {
        print_recorded(r.map_err(CliError::Record)?);
    }
    Ok(())
}

#[cfg(not(feature = "render"))]
pub(in crate::cli) fn view_impl(
    _: ViewSource,
    _: Scene,
    _: bool,
    _: &WindowArgs,
    _: (u32, u32),
    _: Option<Stop>,
    _: Option<crate::state::record::Recorder>,
) -> Result<(), CliError> {
    Err(CliError::NotBuilt("view"))
}
