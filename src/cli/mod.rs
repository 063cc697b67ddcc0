//! The `pipesnake` command line: parsing and dispatch. Each command's work lives in the
//! library; this module only turns arguments into calls and results into output.

use crate::control::Mode;
use crate::gait;
use crate::scene::{Scene, Shape};
use crate::serial::SerialPlugin;
use crate::sim::trial::{self, TrialSpec};
use crate::state::Sample;
use crate::view::{Source as ViewSource, display_available};
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Exit status for bad input (a scene, a flag, a path).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit status for a command that is not built yet.
pub const EXIT_NOT_BUILT: u8 = 3;

/// `println!` that returns [`CliError::StdoutClosed`] when the reader has gone instead of
/// panicking (Rust ignores SIGPIPE, so `println!` panics on a closed pipe).
macro_rules! outln {
    ($($arg:tt)*) => {
        writeln!(std::io::stdout().lock(), $($arg)*).map_err(CliError::stdout)?
    };
}

/// `print!` as [`outln!`] is `println!`.
macro_rules! out {
    ($($arg:tt)*) => {
        write!(std::io::stdout().lock(), $($arg)*).map_err(CliError::stdout)?
    };
}

mod args;
mod error;
mod help;
mod servo;
pub use args::*;
pub use error::CliError;
pub use help::{command, parse, parse_from};
use servo::{servo_bench, servo_fit, servo_record, virtual_bench};

/// Loads the scene (or the paper's) and applies `--set` overrides.
pub fn load_scene(path: Option<&Path>, sets: &[String]) -> Result<Scene, CliError> {
    let mut scene = match path {
        Some(p) => Scene::load(p)?,
        None => Scene::paper(),
    };
    apply_sets(&mut scene, sets)?;
    let file = path.map_or("the paper's scene".into(), |p| p.display().to_string());
    crate::sim::bus_clock::check_strict(&scene, &file)?;
    Ok(scene)
}

/// Applies `--set FIELD=VALUE` overrides in order.
fn apply_sets(scene: &mut Scene, sets: &[String]) -> Result<(), CliError> {
    for s in sets {
        if !s.contains('=') {
            return Err(CliError::BadInput(format!(
                "--set {s}: expected FIELD=VALUE"
            )));
        }
        scene.apply_set(s, "--set")?;
    }
    Ok(())
}

/// Runs one parsed command line (no command: the viewer).
pub fn run(cli: Cli) -> Result<(), CliError> {
    let Some(command) = cli.command else {
        // No command: the viewer, with its defaults, where the build has one; else the usage.
        if cfg!(feature = "render") {
            return run(parse_from(["pipesnake", "view"]));
        }
        return Err(CliError::NoCommand(
            help::command().render_help().to_string(),
        ));
    };
    let stop: Stop = Arc::new(AtomicBool::new(false));
    match command {
        Command::Scene(SceneCommand::Check { file }) => {
            Scene::load(&file)?;
            outln!("ok: {}", file.display());
            Ok(())
        }
        Command::Scene(SceneCommand::Show { file }) => {
            let scene = load_scene(file.as_deref(), &[])?;
            let mut summary = gait::SceneSummary::new(&scene, file.as_deref());
            summary.bus_timing = crate::sim::bus_clock::of(&scene).map(|c| c.describe());
            out!("{summary}");
            Ok(())
        }
        Command::Run(a) => run_trial(a, &stop),
        Command::Urdf(a) => {
            if let Some(f) = &a.out {
                error::out_file("--out", f)?;
            }
            let scene = a.scene.load()?;
            let urdf = scene.urdf(&a.port);
            match &a.out {
                Some(path) => write_atomic(path, &urdf)?,
                None => out!("{urdf}"),
            }
            Ok(())
        }
        Command::Soak(SoakCommand::Sim(a)) => soak_sim(a, &stop),
        Command::Soak(SoakCommand::Bus(a)) => soak_bus(a, &stop),
        Command::Bench(a) => bench(a),
        Command::ServoBench(a) => servo_bench(a),
        Command::ServoFit(a) => servo_fit(a),
        Command::ServoRecord(a) => servo_record(a, &stop),
        Command::View(a) => view(a, &stop),
        Command::Experiment(a) => experiment(a, &stop),
        Command::Sweep(a) => sweep(a, &stop),
        Command::Robot(a) => robot(a, &stop),
        Command::Mirror(a) => mirror(a, &stop),
        Command::VirtualBus(a) => virtual_bus(a, &stop),
    }
}

fn run_trial(a: RunArgs, stop: &Stop) -> Result<(), CliError> {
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
        a.mcap.as_deref(),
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
            "{} {} seed {}: {} after {:.1} s, travel {:.3} / {:.3} m, {:.4} m/s (no-slip {:.4}), load {:.3} ± {:.3} N·m, {:.1}× real time",
            result.controller,
            result.direction,
            result.seed,
            result.end_detail,
            result.sim_seconds,
            result.travel_m,
            result.course_travel_m,
            result.mean_velocity_mps,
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
enum LiveControl {
    /// A simulated controller (`run`, `view`) or `robot --foxglove-control`.
    Settable,
    /// A powered robot without `--foxglove-control`: read-only.
    Robot,
    /// The mirror: it only reads the servos.
    Mirror,
}

/// `--foxglove [ADDR]`, checked before anything runs (the lean build only refuses it).
#[cfg_attr(not(feature = "foxglove-live"), allow(dead_code))]
struct Live<'a> {
    addr: &'a str,
    control: LiveControl,
}

impl<'a> Live<'a> {
    /// The live view of `--foxglove ADDR` (None without the flag). An address beyond this
    /// machine (not loopback) is refused unless `--allow-remote` (exit 2, before any port
    /// or bus is touched); with it, one warning line says who can now see (and, with
    /// control, move) what it serves.
    fn new(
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

/// The recorder of `--mcap FILE` and/or `--foxglove [ADDR]` (None: neither), opened before
/// anything runs.
fn open_outputs(
    mcap: Option<&Path>,
    live: Option<Live<'_>>,
    scene: &Scene,
    info: crate::state::record::RecordInfo,
) -> Result<Option<crate::state::record::Recorder>, CliError> {
    if mcap.is_none() && live.is_none() {
        return Ok(None);
    }
    let rec = crate::state::record::Recorder::open(mcap, scene, &info).map_err(CliError::Record)?;
    serve_live(rec, live).map(Some)
}

#[cfg(feature = "foxglove-live")]
fn serve_live(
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
fn serve_live(
    rec: crate::state::record::Recorder,
    live: Option<Live<'_>>,
) -> Result<crate::state::record::Recorder, CliError> {
    match live {
        Some(_) => Err(CliError::NoLiveView),
        None => Ok(rec),
    }
}

/// The recording's metadata for a trial.
fn trial_info(command: &str, spec: &TrialSpec) -> crate::state::record::RecordInfo {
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
fn print_recorded(s: Option<crate::state::record::RecordSummary>) {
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

/// A command-line value in words (`lift-and-drop` → `lift and drop`).
fn value_words(v: &impl clap::ValueEnum) -> String {
    v.to_possible_value()
        .map_or(String::new(), |p| p.get_name().replace('-', " "))
}

/// Checks an optional `--seconds`.
fn soak_sim(a: SoakSimArgs, stop: &Stop) -> Result<(), CliError> {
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

fn soak_bus(a: SoakBusArgs, stop: &Stop) -> Result<(), CliError> {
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

fn positive_seconds(seconds: Option<f64>) -> Result<(), CliError> {
    match seconds {
        Some(s) if !(s.is_finite() && s > 0.0) => Err(CliError::BadInput(format!(
            "--seconds {s}: must be a positive number"
        ))),
        _ => Ok(()),
    }
}

/// Writes a file through a temporary beside it, so a failed or interrupted run never leaves
/// a half-written file.
fn write_atomic(path: &Path, text: &str) -> Result<(), CliError> {
    crate::state::write_atomic(path, text.as_bytes()).map_err(|e| CliError::Output {
        what: path.display().to_string(),
        source: e,
    })
}

/// The time series as CSV (see [`crate::state::Sample::csv_header`]).
pub fn timeseries_csv(samples: &[Sample]) -> String {
    let joints = samples.first().map_or(0, |s| s.joints.len());
    let mut out = Sample::csv_header(joints);
    for s in samples {
        out += &s.csv_row();
    }
    out
}

/// Set when a stop signal (Ctrl-C, SIGTERM, SIGHUP) arrived, as opposed to the viewer
/// closing: a command stopped by one exits 130.
static SIGNALLED: AtomicBool = AtomicBool::new(false);

/// The command's stop flag: set by Ctrl-C (experiments and sweeps start no new trials, a
/// drive ends with torque off) or by the viewer closing.
type Stop = Arc<AtomicBool>;

/// Ctrl-C, SIGTERM and SIGHUP set `stop` (once per process: the first command's flag), so
/// a stop signal is a clean stop: a drive ends with its report and torque off, an experiment
/// keeps its whole rows, the viewer closes.
fn catch_ctrl_c(stop: &Stop) {
    static ONCE: std::sync::Once = std::sync::Once::new();
    let stop = stop.clone();
    ONCE.call_once(move || {
        if let Err(e) = ctrlc::set_handler(move || {
            SIGNALLED.store(true, Ordering::SeqCst);
            stop.store(true, Ordering::SeqCst);
        }) {
            eprintln!("warning: Ctrl-C and SIGTERM will not stop cleanly: {e}");
        }
    });
}

fn jobs(j: Option<usize>) -> Result<usize, CliError> {
    match j {
        Some(0) => Err(CliError::BadInput("--jobs must be at least 1".into())),
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

fn experiment(a: ExperimentArgs, stop: &Stop) -> Result<(), CliError> {
    let scene = load_scene(a.scene.as_deref(), &a.set)?;
    if a.trials == 0 {
        return Err(CliError::BadInput("--trials must be at least 1".into()));
    }
    let spec = crate::experiment::ExperimentSpec {
        scene,
        trials: a.trials,
        seed: a.seed,
        jobs: jobs(a.jobs)?,
        out: a.out.clone(),
        modes: Mode::ALL.to_vec(),
        mcap: a.mcap_dir.clone(),
    };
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

fn parse_shard(s: &str) -> Result<(usize, usize), CliError> {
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

fn sweep(a: SweepArgs, stop: &Stop) -> Result<(), CliError> {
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
    let base = load_scene(r.scene.as_deref(), &[])?;
    let axes = r
        .set
        .iter()
        .map(|s| sweep::parse_axis(s))
        .collect::<Result<Vec<_>, _>>()?;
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

/// Parses `WxH`.
pub fn parse_size(s: &str) -> Result<(u32, u32), CliError> {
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

fn view(a: ViewArgs, stop: &Stop) -> Result<(), CliError> {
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
        a.mcap.as_deref(),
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
fn wants_viewer(d: &DisplayArgs, command: &'static str) -> Result<bool, CliError> {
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
fn with_viewer<T: Send + 'static>(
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
fn view_options(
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
        screenshot: window.screenshot.clone(),
        frames: window.frames,
        size,
        close_when,
        side_view: window.side_view,
    }
}

/// The viewer's app with the serial plugin: shows the bus thread's live snapshots.
#[cfg(feature = "render")]
fn show_live<T: Send + 'static>(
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
fn show_live<T: Send + 'static>(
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
fn view_impl(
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
fn view_impl(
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

/// A serial-port bus and the IDs on it.
type SerialBus = (
    crate::dynamixel::client::Bus<Box<dyn serialport::SerialPort>>,
    Vec<u8>,
);

fn open_bus(a: &BusArgs) -> Result<SerialBus, CliError> {
    let ids = crate::robot::parse_ids(&a.ids)?;
    if let Some(f) = &a.log {
        error::out_file("--log", f)?;
    }
    positive_seconds(a.seconds)?;
    Ok((open_port(&a.port, a.baud, a.timeout_ms)?, ids))
}

/// The bus on serial port `port` at `baud`, each reply awaited `timeout_ms`; warns when the
/// port is an FTDI adapter whose latency timer is not 1 ms.
fn open_port(
    port: &Path,
    baud: u32,
    timeout_ms: u64,
) -> Result<crate::dynamixel::client::Bus<Box<dyn serialport::SerialPort>>, CliError> {
    if timeout_ms == 0 {
        return Err(CliError::BadInput("--timeout-ms must be at least 1".into()));
    }
    if let Some(w) = crate::robot::latency_warning(port, Path::new("/sys")) {
        eprintln!("{w}");
    }
    let timeout = std::time::Duration::from_millis(timeout_ms);
    let serial = serialport::new(port.to_string_lossy(), baud)
        .timeout(timeout)
        .open()
        .map_err(|e| CliError::Port {
            port: port.to_path_buf(),
            source: e,
        })?;
    Ok(crate::dynamixel::client::Bus::new(serial, timeout))
}

fn print_report(
    r: &crate::robot::Report,
    json: bool,
    bus: &crate::dynamixel::client::BusStats,
) -> Result<(), CliError> {
    if json {
        outln!("{}", serde_json::to_string(r)?);
    } else {
        outln!(
            "ended: {} after {:.1} s; {} cycles at {:.1} Hz, {} failed; per cycle {:.0} bytes out + {:.0} in (minimum {:.0}): {:.2} ms of wire time at 1 Mbit/s, {:.2} ms at 4 Mbit/s; bus: {} timeouts, {} CRC errors, {} garbage bytes, {} echoes",
            r.end,
            r.seconds,
            r.cycles,
            r.rate_hz,
            r.failed_cycles,
            r.bytes_out_per_cycle,
            r.bytes_in_per_cycle,
            r.min_bytes_per_cycle,
            r.wire_ms_1mbps,
            r.wire_ms_4mbps,
            bus.timeouts,
            bus.crc_errors,
            bus.garbage_bytes,
            bus.echoes
        );
        for e in &r.hardware_errors {
            outln!("servo {}: hardware error {}", e.id, e.what);
        }
        if let Some(w) = r.rate_warning() {
            outln!("{w}");
        }
        if r.fast_read {
            outln!(
                "read by Fast Sync Read; {} cycles read again by Sync Read (their combined reply did not come whole)",
                r.fast_read_fallbacks
            );
        }
        if r.torque_off_at_end {
            outln!("torque off on every servo");
        }
    }
    Ok(())
}

fn robot(a: RobotArgs, stop: &Stop) -> Result<(), CliError> {
    let scene = a.control.scene()?;
    crate::robot::watchdog_units(a.watchdog_ms)?;
    let show = a.reboot.is_none() && wants_viewer(&a.display, "robot")?;
    // A powered robot's live view reads unless its operator lets clients steer it.
    let control = if a.foxglove_control {
        LiveControl::Settable
    } else {
        LiveControl::Robot
    };
    let live = Live::new(a.bus.foxglove.as_deref(), a.bus.allow_remote, control)?;
    let recorder = match a.reboot {
        None => open_outputs(
            a.bus.mcap.as_deref(),
            live,
            &scene,
            bus_info(
                "robot",
                Some(a.control.controller.name()),
                Some(a.control.direction),
            ),
        )?
        .map(shared),
        Some(_) => None,
    };
    let (mut bus, ids) = open_bus(&a.bus)?;
    if let Some(id) = a.reboot {
        bus.reboot(id)?;
        outln!("servo {id} rebooted (torque off)");
        return Ok(());
    }
    catch_ctrl_c(stop);
    let keyboard = !a.no_keys && std::io::IsTerminal::is_terminal(&std::io::stdin());
    if keyboard {
        eprintln!(
            "keys: Space/P start or stop the wave, Up/Down direction, +/- speed, ]/[ r, M controller, q/Esc/Ctrl-C stop (torque off)"
        );
    }
    let source = format!("robot on {} ({} servos)", a.bus.port.display(), ids.len());
    let spec = crate::robot::DriveSpec {
        scene: scene.clone(),
        mode: a.control.controller,
        r: a.control.r,
        direction: a.control.direction,
        ids,
        seconds: a.bus.seconds,
        log: a.bus.log.clone(),
        keyboard,
        // With the viewer, its own gamepad backend reads the pads.
        gamepad: !show,
        watchdog_ms: a.watchdog_ms,
        shuttle: a.shuttle,
        fast_read: a.fast_read,
        recorder: recorder.clone(),
    };
    let (tx, rx) = crate::state::channel(crate::robot::start_snapshot(
        &scene,
        a.control.direction,
        source,
    ));
    let json = a.bus.json;
    // The report is printed by the bus thread, so it is there even if the viewer fails.
    let flag = stop.clone();
    let report = with_viewer(
        stop,
        rx,
        show.then_some((scene, &a.display.window)),
        move || {
            let report = crate::robot::drive(&mut bus, &spec, &flag, show.then_some(&tx))?;
            print_report(&report, json, &bus.stats)?;
            if !report.torque_off_at_end && !json {
                outln!(
                    "TORQUE OFF NOT CONFIRMED by every servo{}: check the robot{}",
                    if matches!(report.end, crate::robot::DriveEnd::PortLost { .. }) {
                        " (the port is gone, nothing could be sent)"
                    } else {
                        ""
                    },
                    if spec.watchdog_ms > 0 {
                        format!(
                            "; with the Bus Watchdog on, each servo that got no packet for {} ms has stopped by itself, holding its position (torque still on)",
                            spec.watchdog_ms
                        )
                    } else {
                        "; the Bus Watchdog is off (--watchdog-ms 0): servos hold their last goal"
                            .to_string()
                    }
                );
            }
            Ok(report)
        },
    );
    finish_shared(recorder, report.as_ref().ok())?;
    let report = report?;
    if !report.end.is_clean() {
        return Err(CliError::DriveStopped(report.end));
    }
    Ok(())
}

/// A recording for the bus thread.
fn shared(r: crate::state::record::Recorder) -> crate::state::record::SharedRecorder {
    Arc::new(std::sync::Mutex::new(r))
}

/// The recording's metadata for a robot, mirror or virtual bus (wall time).
fn bus_info(
    command: &str,
    controller: Option<&str>,
    direction: Option<crate::gait::Direction>,
) -> crate::state::record::RecordInfo {
    crate::state::record::RecordInfo {
        command: command.into(),
        seed: None,
        controller: controller.map(Into::into),
        direction: direction.map(|d| d.name().into()),
        clock: crate::state::record::RecordClock::Wall,
    }
}

/// Finishes the bus thread's recording (it is done with it) with the report attached.
fn finish_shared(
    recorder: Option<crate::state::record::SharedRecorder>,
    report: Option<&crate::robot::Report>,
) -> Result<(), CliError> {
    let Some(rec) = recorder else {
        return Ok(());
    };
    let Some(rec) = Arc::into_inner(rec).and_then(|m| m.into_inner().ok()) else {
        return Err(CliError::BadInput(
            "--mcap: the recording is still held by the bus thread".into(),
        ));
    };
    let json = report.and_then(|r| serde_json::to_string_pretty(r).ok());
    print_recorded(rec.finish(json.as_deref()).map_err(CliError::Record)?);
    Ok(())
}

fn mirror(a: MirrorArgs, stop: &Stop) -> Result<(), CliError> {
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 1000.0) {
        return Err(CliError::BadInput(format!(
            "--rate {}: must be in (0, 1000] Hz",
            a.rate
        )));
    }
    let scene = load_scene(a.scene.as_deref(), &[])?;
    let show = wants_viewer(&a.display, "mirror")?;
    let live = Live::new(
        a.bus.foxglove.as_deref(),
        a.bus.allow_remote,
        LiveControl::Mirror,
    )?;
    let recorder = open_outputs(
        a.bus.mcap.as_deref(),
        live,
        &scene,
        bus_info("mirror", None, Some(a.direction)),
    )?
    .map(shared);
    let (mut bus, ids) = open_bus(&a.bus)?;
    catch_ctrl_c(stop);
    let source = format!(
        "mirror of {} ({} servos, read only)",
        a.bus.port.display(),
        ids.len()
    );
    let (tx, rx) = crate::state::channel(crate::robot::start_snapshot(&scene, a.direction, source));
    let json = a.bus.json;
    let spec = crate::robot::MirrorSpec {
        scene: scene.clone(),
        ids,
        rate_hz: a.rate,
        start: a.direction,
        seconds: a.bus.seconds,
        log: a.bus.log.clone(),
        recorder: recorder.clone(),
    };
    let flag = stop.clone();
    let report = with_viewer(
        stop,
        rx,
        show.then_some((scene, &a.display.window)),
        move || {
            let mut last = Instant::now();
            let report =
                crate::robot::mirror(&mut bus, &spec, &flag, show.then_some(&tx), |present| {
                    if !json && !show && last.elapsed().as_secs_f64() >= 1.0 {
                        last = Instant::now();
                        let angles: Vec<String> = present
                            .iter()
                            .step_by(2)
                            .map(|p| {
                                format!("{:+.2}", crate::servo::units::pulses_to_rad(p.position))
                            })
                            .collect();
                        // A closed stdout does not stop the mirror (it only watches).
                        let _ = writeln!(
                            std::io::stdout().lock(),
                            "pitch angles [rad]: {}",
                            angles.join(" ")
                        );
                    }
                })?;
            print_report(&report, json, &bus.stats)?;
            Ok(report)
        },
    );
    finish_shared(recorder, report.as_ref().ok())?;
    report.map(|_| ())
}

fn virtual_bus(a: VirtualBusArgs, stop: &Stop) -> Result<(), CliError> {
    if a.bench {
        return virtual_bench(&a, stop);
    }
    let scene = load_scene(a.scene.as_deref(), &[])?;
    positive_seconds(a.seconds)?;
    let show = wants_viewer(&a.display, "virtual-bus")?;
    let joints = scene.robot.joints();
    let ids: Vec<u8> = (1..=joints as u8).collect();
    let faults = match &a.faults {
        Some(spec) => crate::sim::faults::Faults::parse(spec)
            .map_err(|e| CliError::BadInput(e.to_string()))?,
        None => Default::default(),
    };
    let mut bus = crate::sim::bus::VirtualBus::open(&ids)?.with_faults(faults, a.seed);
    if !a.no_pace {
        let mut pacing = crate::sim::bus::Pacing::of(&scene.bus);
        crate::scene::bus::check_baud(a.baud)
            .map_err(|why| CliError::BadInput(format!("--baud: {why}")))?;
        pacing.baud = a.baud;
        if let Some(ms) = a.latency_ms {
            if !(ms.is_finite() && (0.0..=255.0).contains(&ms)) {
                return Err(CliError::BadInput(format!(
                    "--latency-ms {ms}: must be 0 to 255 ms"
                )));
            }
            pacing.latency_s = ms * 1e-3;
        }
        bus = bus.with_pacing(pacing);
    }
    let path = bus.path.clone();
    let mut spec = TrialSpec::new(scene.clone(), Mode::Hybrid, a.direction, a.seed);
    spec.seconds = Some(a.seconds.unwrap_or(f64::INFINITY));
    let mut info = bus_info("virtual-bus", None, Some(a.direction));
    info.seed = Some(a.seed);
    let recorder = open_outputs(a.mcap.as_deref(), None, &scene, info)?;
    catch_ctrl_c(stop);
    // The viewer's first snapshot comes from the sim thread once it is built.
    let source = format!("virtual bus on {path}");
    let (tx, rx) = crate::state::channel(crate::state::Snapshot::new(
        source.clone(),
        Vec::new(),
        Vec::new(),
    ));
    let flag = stop.clone();
    with_viewer(
        stop,
        rx,
        show.then_some((scene, &a.display.window)),
        move || {
            let mut app = crate::sim::bus::app(&spec, bus);
            if let Some(r) = recorder {
                app.insert_resource(crate::sim::Recording::new(r));
            }
            if show {
                tx.publish(crate::sim::bus::snapshot(&app, &source));
            }
            // Link only once the sim is built and about to serve, so a client never waits on it.
            if let Some(link) = &a.link {
                make_link(&path, link)?;
            }
            outln!(
                "virtual bus: {joints} XH430-W350 servos (IDs 1-{joints}, model 1000) on {path}{}",
                a.link
                    .as_ref()
                    .map_or(String::new(), |l| format!(" (link {})", l.display()))
            );
            let _ = std::io::stdout().flush();
            let mut last = Instant::now();
            let res = crate::sim::bus::run_realtime(
                &mut app,
                a.seconds.unwrap_or(f64::INFINITY),
                &flag,
                |app| {
                    if show && last.elapsed() >= std::time::Duration::from_millis(33) {
                        last = Instant::now();
                        tx.publish(crate::sim::bus::snapshot(app, &source));
                    }
                },
            );
            if let Some(link) = &a.link {
                let _ = std::fs::remove_file(link);
            }
            if show {
                let mut s = crate::sim::bus::snapshot(&app, &source);
                s.ended = true;
                s.status = format!("virtual bus closed ({})", s.status);
                tx.publish(s);
            }
            let recording = app
                .world_mut()
                .remove_resource::<crate::sim::Recording>()
                .map(|r| r.recorder);
            let summary = crate::sim::bus::Summary::of(&app);
            if let Some(r) = recording {
                let s = r
                    .finish(summary.json().ok().map(|j| j.to_string()).as_deref())
                    .map_err(CliError::Record)?;
                print_recorded(s);
            }
            res?;
            virtual_bus_report(&summary, a.json)?;
            if SIGNALLED.load(Ordering::SeqCst) {
                return Err(CliError::Interrupted("virtual-bus".into()));
            }
            Ok(())
        },
    )
}

/// `--link PATH`: a symlink to the pty at `path` (replacing what was there).
fn make_link(path: &str, link: &Path) -> Result<(), CliError> {
    let _ = std::fs::remove_file(link);
    std::os::unix::fs::symlink(path, link).map_err(|e| CliError::Input {
        what: format!("--link {}", link.display()),
        source: e,
    })
}

fn virtual_bus_report(r: &crate::sim::bus::Summary, json: bool) -> Result<(), CliError> {
    if json {
        outln!("{}", r.json()?);
    } else {
        outln!("{r}");
    }
    Ok(())
}

fn bench(a: BenchArgs) -> Result<(), CliError> {
    positive_seconds(Some(a.seconds))?;
    let scene = load_scene(a.scene.as_deref(), &a.set)?;
    let out = crate::sim::speed::SpeedBench::run(&scene, a.controller, a.seed, a.seconds);
    if a.json {
        outln!("{}", serde_json::to_string(&out)?);
    } else {
        out!("{out}");
        if matches!(scene.gait.shape, Shape::Woven) && cfg!(debug_assertions) {
            outln!(
                "note: this is a debug build; run `cargo run --release -- bench` for the real figure"
            );
        }
    }
    Ok(())
}
