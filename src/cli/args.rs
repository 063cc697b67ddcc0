//! The command line's types (clap): commands, their arguments and flags.

use super::{CliError, load_scene, parse_size};
use crate::control::Mode;
use crate::gait::Direction;
use crate::scene::Scene;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "pipesnake",
    version,
    about = "Snake robot climbing crowded pipes with hybrid impedance/admittance control (Wang & Kamegawa, Sensors 2022): simulator and robot driver"
)]
/// The command line.
pub struct Cli {
    /// What to do (default: `view`).
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
/// The commands.
pub enum Command {
    /// 3D viewer with HUD and keyboard/gamepad teleoperation (the default command).
    View(ViewArgs),
    /// Run one headless trial and report it.
    Run(RunArgs),
    /// Reproduce the paper's experiment (§4.3): Figures 5-11, results, summary, report.
    Experiment(ExperimentArgs),
    /// Sweep any grid of scene fields beyond the paper (shardable), or merge shards.
    Sweep(SweepArgs),
    /// Measure simulation speed headless, one thread.
    Bench(BenchArgs),
    /// One servo of the simulator's joint code on BAM's pendulum testbench, or real bench
    /// logs replayed on it.
    ServoBench(ServoBenchArgs),
    /// Identify a servo's parameters (a BAM friction model) from real bench logs; writes
    /// BAM's params JSON.
    ServoFit(ServoFitArgs),
    /// Record BAM's identification trajectories on one real servo on a pendulum bench
    /// through the Dynamixel bus; writes BAM's processed log (torque off on every way out).
    ServoRecord(ServoRecordArgs),
    /// Drive the real robot over a Dynamixel Protocol 2.0 bus with the sim's controller.
    Robot(RobotArgs),
    /// Read the real robot's state live without commanding it (torque untouched).
    Mirror(MirrorArgs),
    /// Expose the simulated robot's servos as a Dynamixel chain on a pseudo-terminal.
    VirtualBus(VirtualBusArgs),
    /// Check or show scene files.
    #[command(subcommand)]
    Scene(SceneCommand),
    /// The scene's robot as URDF (links, joints and limits, a ros2_control block for
    /// ROBOTIS's dynamixel_hardware_interface), for RViz, Foxglove and ROS 2.
    Urdf(UrdfArgs),
    /// Long runs with memory and rate figures: the simulator, or robot <-> virtual bus.
    #[command(subcommand)]
    Soak(SoakCommand),
}

/// `pipesnake soak sim|bus`.
#[derive(Subcommand, Debug)]
pub enum SoakCommand {
    /// The controller shuttling up and down the rack headless for a simulated time: invalid
    /// physics, trials that ended early, memory (RSS) and steps/s at 1 minute and the end.
    Sim(SoakSimArgs),
    /// `robot` against `virtual-bus` in one process for a wall time, at the scene's rate,
    /// shuttling: failed cycles, bytes, the rate, memory at the start and the end.
    Bus(SoakBusArgs),
}

/// A scene file and `--set` overrides, for the commands that take nothing else of a trial.
#[derive(clap::Args, Debug)]
pub struct SceneArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Override a scene field, e.g. `--set rack.gap_m=0.15` (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
}

/// A seed, a count or a time in whole units: a whole number, 0 or more (a negative or
/// fractional value gets this message, not clap's "invalid digit").
pub fn whole_u64(s: &str) -> Result<u64, String> {
    s.trim()
        .parse()
        .map_err(|_| format!("must be a whole number, 0 or more (got {s})"))
}

/// [`whole_u64`] for counts held as `usize`.
pub fn whole_usize(s: &str) -> Result<usize, String> {
    whole_u64(s).and_then(|v| usize::try_from(v).map_err(|_| format!("{s} is too large")))
}

/// [`whole_u64`] for values held as `u32`.
pub fn whole_u32(s: &str) -> Result<u32, String> {
    whole_u64(s).and_then(|v| u32::try_from(v).map_err(|_| format!("{s} is too large")))
}

impl SceneArgs {
    /// The scene with its overrides.
    pub fn load(&self) -> Result<Scene, CliError> {
        load_scene(self.scene.as_deref(), &self.set)
    }
}

#[derive(clap::Args, Debug)]
/// `pipesnake urdf`.
pub struct UrdfArgs {
    #[command(flatten)]
    /// Scene file and overrides.
    pub scene: SceneArgs,
    /// The serial port in the ros2_control block (a U2D2, or `virtual-bus --link PATH`).
    #[arg(long, default_value = "/tmp/pipesnake-bus")]
    pub port: String,
    /// Write to this file (whole or not at all) instead of printing.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
/// `pipesnake soak sim`.
pub struct SoakSimArgs {
    #[command(flatten)]
    /// Scene file and overrides.
    pub scene: SceneArgs,
    /// Simulated seconds.
    #[arg(long, default_value_t = 3600.0)]
    pub seconds: f64,
    /// The first trial's seed (a trial that ends early is followed by the next seed).
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    pub seed: u64,
    /// Controller.
    #[arg(long, value_enum, default_value = "hybrid")]
    pub controller: Mode,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
/// `pipesnake soak bus`.
pub struct SoakBusArgs {
    #[command(flatten)]
    /// Scene file and overrides (the scene's `controller.rate_hz` is the drive's rate).
    pub scene: SceneArgs,
    /// Wall seconds of driving.
    #[arg(long, default_value_t = 1800.0)]
    pub seconds: f64,
    /// The simulated robot's seed.
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The scene and controller of a trial, a drive or the viewer.
#[derive(clap::Args, Debug)]
pub struct ControlArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Controller.
    #[arg(long, value_enum, default_value = "hybrid")]
    pub controller: Mode,
    /// Impedance/admittance ratio r, 0 to 1, of the hybrid controller (only); default: the
    /// scene's `controller.ratio_r`.
    #[arg(long)]
    pub r: Option<f64>,
    /// Direction of travel.
    #[arg(long, value_enum, default_value = "up")]
    pub direction: Direction,
    /// Override a scene field, e.g. `--set rack.gap_m=0.15` (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
}

impl ControlArgs {
    /// The scene with its overrides, after checking `--r`.
    pub fn scene(&self) -> Result<Scene, CliError> {
        if let Some(r) = self.r {
            if self.controller != Mode::Hybrid {
                return Err(CliError::BadInput(format!(
                    "--r {r}: --r applies to the hybrid controller only (--controller {} runs at r = {})",
                    self.controller.name(),
                    self.controller.ratio(r)
                )));
            }
            if !(r.is_finite() && (0.0..=1.0).contains(&r)) {
                return Err(CliError::BadInput(format!("--r {r}: must be in [0, 1]")));
            }
        }
        load_scene(self.scene.as_deref(), &self.set)
    }
}

#[derive(clap::Args, Debug)]
/// `pipesnake view`.
pub struct ViewArgs {
    #[command(flatten)]
    /// Scene, controller, r, direction, --set.
    pub control: ControlArgs,
    /// Random seed of the trial's variations and sensor noise.
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    pub seed: u64,
    /// Start paused (P resumes, N steps).
    #[arg(long)]
    pub paused: bool,
    /// Record the trial shown as MCAP (as `run --mcap`); written when the viewer closes.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Serve it live to Foxglove over its WebSocket protocol at ADDR (default
    /// 127.0.0.1:8765; port 0: any free port): the channels of --mcap, and r, wave_speed and
    /// direction as parameters a client can set. Needs the `foxglove-live` build.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    /// Let --foxglove serve on an address beyond this machine (not loopback): without it
    /// such an address is refused.
    #[arg(long, requires = "foxglove")]
    pub allow_remote: bool,
    #[command(flatten)]
    /// Window size and screenshot.
    pub window: WindowArgs,
}

/// The viewer's window.
#[derive(clap::Args, Debug, Clone)]
pub struct WindowArgs {
    /// Render --frames frames, save the last as this PNG and close the viewer (needs an X
    /// server; use xvfb-run on a machine without a screen).
    #[arg(long, value_name = "FILE.png")]
    pub screenshot: Option<PathBuf>,
    /// Frames to render before the screenshot.
    #[arg(long, default_value_t = 90, value_parser = whole_u32)]
    pub frames: u32,
    /// Window size, WxH.
    #[arg(long, value_name = "WxH", default_value = "1280x720")]
    pub size: String,
    /// Open in the fixed side view, along the pipes as the paper's photographs (V toggles).
    #[arg(long)]
    pub side_view: bool,
}

impl WindowArgs {
    /// Checks the flags; returns the window size.
    pub fn check(&self) -> Result<(u32, u32), CliError> {
        let size = parse_size(&self.size)?;
        if self.frames == 0 {
            return Err(CliError::BadInput("--frames must be at least 1".into()));
        }
        if let Some(p) = &self.screenshot {
            let ok = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
            if !ok {
                return Err(CliError::BadInput(format!(
                    "--screenshot {}: must be a .png file",
                    p.display()
                )));
            }
            if let Some(dir) = p
                .parent()
                .filter(|d| !d.as_os_str().is_empty() && !d.is_dir())
            {
                return Err(CliError::BadInput(format!(
                    "--screenshot {}: no directory {}",
                    p.display(),
                    dir.display()
                )));
            }
        }
        Ok(size)
    }
}

/// Whether a robot, mirror or virtual bus is shown in the viewer.
#[derive(clap::Args, Debug, Clone)]
pub struct DisplayArgs {
    /// Run without the 3D viewer (the default where the build has no viewer or there is no
    /// display).
    #[arg(long, conflicts_with_all = ["view", "screenshot"])]
    pub headless: bool,
    /// Show it in the 3D viewer (the default where the build has the viewer and a display
    /// is set); an error where it cannot.
    #[arg(long)]
    pub view: bool,
    #[command(flatten)]
    /// Window size and screenshot.
    pub window: WindowArgs,
}

#[derive(Subcommand, Debug)]
/// `pipesnake scene …`.
pub enum SceneCommand {
    /// Validate a scene file: prints `ok: FILE` (exit 0) or the error (exit 2).
    Check {
        /// The scene file.
        file: PathBuf,
    },
    /// Print the resolved parameters and derived quantities (the paper's scene by default).
    Show {
        /// The scene file (default: the paper's scene).
        file: Option<PathBuf>,
    },
}

#[derive(clap::Args, Debug)]
/// `pipesnake run`.
pub struct RunArgs {
    #[command(flatten)]
    /// Scene, controller, r, direction, --set.
    pub control: ControlArgs,
    /// Time limit after settling, s (default: the scene's).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Random seed of the trial's variations and sensor noise.
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    pub seed: u64,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Also write DIR/timeseries.csv and DIR/result.json.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Record the trial as MCAP (Foxglove, Lichtblick, Rerun): joint states, the controller,
    /// the links' frames, the 3D scene, contacts, events; stamped with simulation time.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Serve it live to Foxglove over its WebSocket protocol at ADDR (default
    /// 127.0.0.1:8765; port 0: any free port): the channels of --mcap, and r, wave_speed and
    /// direction as parameters a client can set. The trial then runs at real time. Needs the
    /// `foxglove-live` build.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    /// Let --foxglove serve on an address beyond this machine (not loopback): without it
    /// such an address is refused.
    #[arg(long, requires = "foxglove")]
    pub allow_remote: bool,
}

#[derive(clap::Args, Debug)]
/// `pipesnake experiment`.
pub struct ExperimentArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Trials per controller and direction (the paper: 10).
    #[arg(long, default_value_t = 10, value_parser = whole_usize)]
    pub trials: usize,
    /// Seed of trial 0; trial i uses seed + i for every controller.
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/experiment")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = whole_usize)]
    pub jobs: Option<usize>,
    /// Override a scene field (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
    /// Also record every trial as MCAP, one file each in DIR:
    /// DIR/CONTROLLER-DIRECTION-seedN.mcap.
    #[arg(long, value_name = "DIR")]
    pub mcap_dir: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
/// `pipesnake sweep` (or `sweep merge`).
pub struct SweepArgs {
    #[command(subcommand)]
    /// `sweep merge DIR… --out DIR`.
    pub merge: Option<SweepCommand>,
    #[command(flatten)]
    /// The sweep itself.
    pub run: SweepRunArgs,
}

#[derive(Subcommand, Debug)]
/// `pipesnake sweep`'s subcommand.
pub enum SweepCommand {
    /// Join the outputs of a sweep's shards.
    Merge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the merged sweep.csv and heat maps.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

#[derive(clap::Args, Debug)]
/// The grid, trials and output of a sweep.
pub struct SweepRunArgs {
    /// A swept field: FIELD=START:STOP:COUNT or FIELD=V1,V2,... (repeatable, each field
    /// once).
    #[arg(long = "set", value_name = "FIELD=VALUES")]
    pub set: Vec<String>,
    /// Scene file the grid varies (default: the paper's scene).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Controller run at every grid point.
    #[arg(long, value_enum, default_value = "hybrid")]
    pub controller: Mode,
    /// Trials per direction at every grid point (each point runs this many up and as many
    /// down: sweep.csv's `trials_both_directions` is twice it).
    #[arg(long, default_value_t = crate::experiment::sweep::DEFAULT_TRIALS, value_parser = whole_usize)]
    pub trials: usize,
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    /// Seed of the first trial.
    pub seed: u64,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/sweep")]
    pub out: PathBuf,
    /// Run only slice I of N of the grid (0 <= I < N), e.g. a job array's task index.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = whole_usize)]
    pub jobs: Option<usize>,
}

#[derive(clap::Args, Debug)]
/// The serial bus: port, baud, IDs, timing, log.
pub struct BusArgs {
    /// Serial port (USB2Dynamixel/U2D2, or a `pipesnake virtual-bus` pty).
    #[arg(long, value_name = "PORT")]
    pub port: PathBuf,
    /// Baud rate.
    #[arg(long, default_value_t = 1_000_000, value_parser = whole_u32)]
    pub baud: u32,
    /// Servo IDs in body order, head first (e.g. `1-24`).
    #[arg(long, default_value = "1-24")]
    pub ids: String,
    /// Reply timeout, ms.
    #[arg(long, default_value_t = 20, value_parser = whole_u64)]
    pub timeout_ms: u64,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Log every cycle to this CSV file (the columns of `run --out`'s timeseries.csv).
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Print the final report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Record every cycle as MCAP (joint states, controller, estimated pose, motors, bus
    /// statistics, events), stamped with wall time; the report is attached at the end.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Serve it live to Foxglove over its WebSocket protocol at ADDR (default
    /// 127.0.0.1:8765; port 0: any free port): the channels of --mcap, read-only (robot:
    /// --foxglove-control lets clients set r, wave_speed and direction). Needs the
    /// `foxglove-live` build.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    /// Let --foxglove serve on an address beyond this machine (not loopback): without it
    /// such an address is refused, as the WebSocket has no authentication or encryption.
    #[arg(long, requires = "foxglove")]
    pub allow_remote: bool,
}

#[derive(clap::Args, Debug)]
/// `pipesnake robot`.
pub struct RobotArgs {
    #[command(flatten)]
    /// The serial bus.
    pub bus: BusArgs,
    #[command(flatten)]
    /// Scene, controller, r, direction, --set.
    pub control: ControlArgs,
    #[command(flatten)]
    /// Viewer or headless.
    pub display: DisplayArgs,
    /// Let --foxglove clients set r, wave_speed and direction of this powered robot (each
    /// change ramps, as the keys' do); without it the live view only shows.
    #[arg(long, requires = "foxglove")]
    pub foxglove_control: bool,
    /// Reboot this servo (clears an overload; torque comes back off) and exit.
    #[arg(long, value_name = "ID")]
    pub reboot: Option<u8>,
    /// Do not read teleop keys from the terminal.
    #[arg(long)]
    pub no_keys: bool,
    /// Bus Watchdog: the servos stop by themselves (hold their position) when no packet
    /// arrives for this long, ms — a crashed, killed or unplugged controller. 0: off.
    #[arg(long, default_value_t = 100, value_parser = whole_u32)]
    pub watchdog_ms: u32,
    /// Climb up and down the rack until stopped: the direction turns by itself at each end
    /// of the course, as the gait's no-slip progress puts them (a slipping body turns early).
    #[arg(long)]
    pub shuttle: bool,
    /// Read the servos by Fast Sync Read (one combined reply, XH430 firmware 45 or later):
    /// 344 bytes in per cycle instead of 504 for 24 servos; a reply that does not come whole
    /// is read again by Sync Read in the same cycle.
    #[arg(long)]
    pub fast_read: bool,
}

#[derive(clap::Args, Debug)]
/// `pipesnake mirror`.
pub struct MirrorArgs {
    #[command(flatten)]
    /// The serial bus.
    pub bus: BusArgs,
    /// Read rate, Hz.
    #[arg(long, default_value_t = 50.0)]
    pub rate: f64,
    /// Scene file: the robot's and the rack's geometry for the 3D pose (default: the
    /// paper's).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Where the robot was placed, for the 3D pose: at the bottom of the rack (up) or at
    /// the top (down).
    #[arg(long, value_enum, default_value = "up")]
    pub direction: Direction,
    #[command(flatten)]
    /// Viewer or headless.
    pub display: DisplayArgs,
}

#[derive(clap::Args, Debug)]
/// `pipesnake virtual-bus`.
pub struct VirtualBusArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Also make a symlink to the pty here.
    #[arg(long, value_name = "PATH")]
    pub link: Option<PathBuf>,
    /// The bus's baud rate the replies are paced at (a pty itself has no baud limit).
    #[arg(long, default_value_t = 1_000_000, value_parser = whole_u32)]
    pub baud: u32,
    /// The USB adapter's latency timer the replies wait, ms (default: the scene's
    /// `bus.latency_timer_ms`, 1).
    #[arg(long, value_name = "MS")]
    pub latency_ms: Option<f64>,
    /// Send replies at once instead of pacing them as a real bus would (the instruction's and
    /// each reply's bytes at the baud rate, each servo's Return Delay Time, the latency
    /// timer): for fast tests.
    #[arg(long)]
    pub no_pace: bool,
    /// Exit after this much simulated time, s, counted from the first torque enable: the
    /// simulated robot is held in its start pose (and its clock stands) until a client
    /// first turns a servo's torque on, so with no client it waits (default: until Ctrl-C).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Start pose: at the bottom (up) or top (down) of the rack.
    #[arg(long, value_enum, default_value = "up")]
    pub direction: Direction,
    /// Seed of the rack's and servos' variations and sensor noise (and of the faults).
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    pub seed: u64,
    /// Inject faults, e.g. `drop=0.01,corrupt=0.001,delay-ms=3,silent-id=7@10s,overload=3@5s,
    /// unplug@30s` (probabilities per reply; times in s after the client's first instruction).
    #[arg(long, value_name = "SPEC")]
    pub faults: Option<String>,
    /// Print the final state as JSON.
    #[arg(long)]
    pub json: bool,
    /// Record the simulated robot as MCAP (joint states and goals as the client wrote them,
    /// the physics' frames, contacts, motors, events), stamped with wall time.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    #[command(flatten)]
    /// Viewer or headless.
    pub display: DisplayArgs,
    /// Serve one servo on BAM's pendulum bench instead of the snake (the world of
    /// `servo-bench`, in real time): for `servo-record`, BAM's recorder or any SDK client.
    /// Needs --mass and --length; the servo is the scene's or --params'.
    #[arg(long, requires_all = ["mass", "length"], conflicts_with_all = ["faults", "mcap", "direction"])]
    pub bench: bool,
    /// The bench's tip mass, kg.
    #[arg(long, requires = "bench")]
    pub mass: Option<f64>,
    /// The bench's arm length, m.
    #[arg(long, requires = "bench")]
    pub length: Option<f64>,
    /// The bench's arm mass, kg (default 0: a tip mass alone, as BAM's XL330 logs).
    #[arg(long = "arm-mass", requires = "bench")]
    pub arm_mass: Option<f64>,
    /// The bench's servo from a BAM params file (`assets/bam/xl330/m1.json`; its `q_offset`
    /// is the bench's angle offset).
    #[arg(long, value_name = "FILE", requires = "bench")]
    pub params: Option<PathBuf>,
    /// The bench's supply voltage, V (default: the scene's servo's).
    #[arg(long, requires = "bench")]
    pub vin: Option<f64>,
    /// The bench servo's ID.
    #[arg(long, requires = "bench", value_parser = clap::value_parser!(u8).range(0..=252))]
    pub id: Option<u8>,
}

#[derive(clap::Args, Debug)]
/// `pipesnake servo-record`.
pub struct ServoRecordArgs {
    /// Serial port (U2D2/USB2Dynamixel, or a `virtual-bus --bench` pty).
    #[arg(long, value_name = "PORT")]
    pub port: PathBuf,
    /// Baud rate.
    #[arg(long, default_value_t = 1_000_000, value_parser = whole_u32)]
    pub baud: u32,
    /// The servo's ID.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(0..=252))]
    pub id: u8,
    /// Tip mass, kg (as weighed).
    #[arg(long)]
    pub mass: f64,
    /// Arm length, shaft to the tip mass's centre, m.
    #[arg(long)]
    pub length: f64,
    /// Arm mass, kg.
    #[arg(long = "arm-mass", default_value_t = 0.0)]
    pub arm_mass: f64,
    /// Position P Gain to write (register units, 0-16383).
    #[arg(long, value_parser = clap::value_parser!(u16).range(0..=16383))]
    pub kp: u16,
    /// BAM's trajectory (6 s).
    #[arg(long, value_enum)]
    pub trajectory: crate::sim::bench::Trajectory,
    /// The servo as BAM names it in the log.
    #[arg(long, value_name = "xl330|mx106", default_value = "xl330")]
    pub motor: String,
    /// The supply voltage to write in the log, V (default: the mean Present Input Voltage
    /// read).
    #[arg(long)]
    pub vin: Option<f64>,
    /// The log's sampling period, ms (BAM's process.py default: 5).
    #[arg(long, default_value_t = 5.0)]
    pub dt_ms: f64,
    /// The recording cycle's period, ms (each cycle writes the goal and reads the servo).
    #[arg(long, default_value_t = 2.0)]
    pub cycle_ms: f64,
    /// The largest |angle| allowed, rad (0 = hanging): beyond it torque goes off and the
    /// recording stops, exit 1.
    #[arg(long, default_value_t = 2.5)]
    pub range: f64,
    /// Bus Watchdog, ms (0 off; 20-2540): the servo holds still if the host stops talking.
    #[arg(long, default_value_t = 100, value_parser = whole_u32)]
    pub watchdog_ms: u32,
    /// Reply timeout, ms.
    #[arg(long, default_value_t = 20, value_parser = whole_u64)]
    pub timeout_ms: u64,
    /// Write the processed log here (BAM's JSON; written only when the recording completed).
    #[arg(long, value_name = "LOG.json")]
    pub out: PathBuf,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
/// `pipesnake bench`.
pub struct BenchArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Simulated seconds of climbing, after the scene's settle (the paper's scene: 1 s, so
    /// `--seconds 5` simulates 6 s; a trial that falls ends early and says so).
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    /// Trial seed.
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    pub seed: u64,
    /// Controller.
    #[arg(long, value_enum, default_value = "hybrid")]
    pub controller: Mode,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Override a scene field (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
}

#[derive(clap::Args, Debug)]
/// `pipesnake servo-bench`.
pub struct ServoBenchArgs {
    /// Tip mass, kg.
    #[arg(long, default_value_t = 0.5)]
    pub mass: f64,
    /// Arm mass, kg.
    #[arg(long = "arm-mass", default_value_t = 0.1)]
    pub arm_mass: f64,
    /// Arm length, m.
    #[arg(long, default_value_t = 0.15)]
    pub length: f64,
    /// BAM's trajectory (6 s).
    #[arg(long, value_enum, default_value = "lift-and-drop")]
    pub trajectory: crate::sim::bench::Trajectory,
    /// Operating mode: position (3) or current-based position (5, Goal Current = limit).
    #[arg(long, value_enum, default_value = "position")]
    pub mode: BenchMode,
    /// The actuator from a BAM params file (`bam/params/<servo>/m*.json`; with --replay its
    /// `q_offset` is the bench's angle offset).
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// Replay real bench logs (BAM's processed-log JSON, a file or a folder of them) on the
    /// simulated servo, closed loop, and report the mean absolute angle error per log and
    /// over all (the other pendulum and trajectory flags do not apply).
    #[arg(long, value_name = "LOG.json|DIR")]
    pub replay: Option<PathBuf>,
    /// Scene file (its `servo` section and physics rate; default: the paper's scene).
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Write DIR/servo.csv (at the physics rate) and DIR/servo.png.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    /// Override a scene field (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
}

#[derive(clap::Args, Debug)]
/// `pipesnake servo-fit`.
pub struct ServoFitArgs {
    /// The bench logs to fit (BAM's processed-log JSON, a file or a folder).
    #[arg(long, value_name = "LOG.json|DIR")]
    pub logs: PathBuf,
    /// BAM's friction model: m1 (Coulomb–viscous) … m6 (load-dependent, directional,
    /// quadratic).
    #[arg(long, value_name = "m1..m6")]
    pub model: String,
    /// The servo family the logs must be of (default: what the logs name).
    #[arg(long, value_name = "xl330|mx106")]
    pub actuator: Option<String>,
    /// Write the fitted parameters here, as BAM's params JSON.
    #[arg(long, value_name = "FILE.json")]
    pub out: PathBuf,
    /// Evaluations of the loss (each replays every log): the swarm's budget.
    #[arg(long, default_value_t = 2000, value_parser = whole_u64)]
    pub trials: u64,
    /// Particles in the swarm.
    #[arg(long, default_value_t = 32, value_parser = whole_usize)]
    pub particles: usize,
    /// The swarm's seed (the same seed, the same fit).
    #[arg(long, default_value_t = 0, value_parser = whole_u64)]
    pub seed: u64,
    /// Also report the error on these logs, which the fit did not see.
    #[arg(long, value_name = "LOG.json|DIR")]
    pub validate: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The servo bench's operating modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchMode {
    /// Position control mode (3): PWM-driven, back-EMF damps it.
    Position,
    /// Current-based position control mode (5): current held to |Goal Current|.
    CurrentBased,
}
