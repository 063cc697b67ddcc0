//! The `pipesnake` command line: parsing and dispatch. Each command's work lives in the
//! library; this module only turns arguments into calls and results into output.

use crate::control::Mode;
use crate::gait::{self, Direction, Gait};
use crate::scene::{PAPER_TRAVEL_M, Scene, SceneError, Shape, TABLE2_LENGTH_M};
use crate::sim::trial::{self, TrialSpec};
use crate::state::Sample;
use crate::view::{Source as ViewSource, display_available};
use clap::{Parser, Subcommand};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Exit status for bad input (a scene, a flag, a path).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit status for a command that is not built yet.
pub const EXIT_NOT_BUILT: u8 = 3;

#[derive(Parser, Debug)]
#[command(
    name = "pipesnake",
    version,
    about = "Snake robot climbing crowded pipes with hybrid impedance/admittance control (Wang & Kamegawa, Sensors 2022): simulator and robot driver"
)]
pub struct Cli {
    /// What to do (default: `view`).
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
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
    /// One servo of the simulator's joint code on BAM's pendulum testbench.
    ServoBench(ServoBenchArgs),
    /// Drive the real robot over a Dynamixel Protocol 2.0 bus with the sim's controller.
    Robot(RobotArgs),
    /// Read the real robot's state live without commanding it (torque untouched).
    Mirror(MirrorArgs),
    /// Expose the simulated robot's servos as a Dynamixel chain on a pseudo-terminal.
    VirtualBus(VirtualBusArgs),
    /// Check or show scene files.
    #[command(subcommand)]
    Scene(SceneCommand),
}

/// The scene and controller of a trial, a drive or the viewer.
#[derive(clap::Args, Debug)]
pub struct ControlArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Controller.
    #[arg(long, value_enum, default_value = "hybrid")]
    pub controller: Mode,
    /// Impedance/admittance ratio r for the hybrid controller (default: the scene's).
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
        if let Some(r) = self.r
            && (!(0.0..=1.0).contains(&r) || self.controller != Mode::Hybrid)
        {
            return Err(CliError::BadInput(format!(
                "--r {r}: must be in [0, 1], with --controller hybrid"
            )));
        }
        load_scene(self.scene.as_deref(), &self.set)
    }
}

#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    #[command(flatten)]
    pub control: ControlArgs,
    /// Random seed of the trial's variations and sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Start paused (P resumes, N steps).
    #[arg(long)]
    pub paused: bool,
    #[command(flatten)]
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
    #[arg(long, default_value_t = 90)]
    pub frames: u32,
    /// Window size, WxH.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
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
    pub window: WindowArgs,
}

#[derive(Subcommand, Debug)]
pub enum SceneCommand {
    /// Validate a scene file: prints `ok: FILE` (exit 0) or the error (exit 2).
    Check { file: PathBuf },
    /// Print the resolved parameters and derived quantities (the paper's scene by default).
    Show { file: Option<PathBuf> },
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub control: ControlArgs,
    /// Time limit after settling, s (default: the scene's).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Random seed of the trial's variations and sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Also write DIR/timeseries.csv and DIR/result.json.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct ExperimentArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Trials per controller and direction (the paper: 10).
    #[arg(long, default_value_t = 10)]
    pub trials: usize,
    /// Seed of trial 0; trial i uses seed + i for every controller.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "out/experiment")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override a scene field (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub merge: Option<SweepCommand>,
    #[command(flatten)]
    pub run: SweepRunArgs,
}

#[derive(Subcommand, Debug)]
pub enum SweepCommand {
    /// Join the outputs of a sweep's shards.
    Merge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the merged sweep.csv and heat maps.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(clap::Args, Debug)]
pub struct SweepRunArgs {
    /// A swept field: FIELD=START:STOP:COUNT or FIELD=V1,V2,... (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUES")]
    pub set: Vec<String>,
    /// Scene file the grid varies (default: the paper's scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Controller run at every grid point.
    #[arg(long, value_enum, default_value = "hybrid")]
    pub controller: Mode,
    /// Trials per direction at every grid point.
    #[arg(long, default_value_t = 3)]
    pub trials: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Run only slice I of N of the grid (0 <= I < N), e.g. a job array's task index.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

#[derive(clap::Args, Debug)]
pub struct BusArgs {
    /// Serial port (USB2Dynamixel/U2D2, or a `pipesnake virtual-bus` pty).
    #[arg(long)]
    pub port: PathBuf,
    /// Baud rate.
    #[arg(long, default_value_t = 1_000_000)]
    pub baud: u32,
    /// Servo IDs in body order, head first (e.g. `1-24`).
    #[arg(long, default_value = "1-24")]
    pub ids: String,
    /// Reply timeout, ms.
    #[arg(long, default_value_t = 20)]
    pub timeout_ms: u64,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Log every cycle to this CSV file (the columns of `run --out`'s timeseries.csv).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Print the final report as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
pub struct RobotArgs {
    #[command(flatten)]
    pub bus: BusArgs,
    #[command(flatten)]
    pub control: ControlArgs,
    #[command(flatten)]
    pub display: DisplayArgs,
    /// Reboot this servo (clears an overload; torque comes back off) and exit.
    #[arg(long, value_name = "ID")]
    pub reboot: Option<u8>,
    /// Do not read teleop keys from the terminal.
    #[arg(long)]
    pub no_keys: bool,
    /// Bus Watchdog: the servos stop by themselves (hold their position) when no packet
    /// arrives for this long, ms — a crashed, killed or unplugged controller. 0: off.
    #[arg(long, default_value_t = 100)]
    pub watchdog_ms: u32,
}

#[derive(clap::Args, Debug)]
pub struct MirrorArgs {
    #[command(flatten)]
    pub bus: BusArgs,
    /// Read rate, Hz.
    #[arg(long, default_value_t = 50.0)]
    pub rate: f64,
    /// Scene file: the robot's and the rack's geometry for the 3D pose (default: the
    /// paper's).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Where the robot was placed, for the 3D pose: at the bottom of the rack (up) or at
    /// the top (down).
    #[arg(long, value_enum, default_value = "up")]
    pub direction: Direction,
    #[command(flatten)]
    pub display: DisplayArgs,
}

#[derive(clap::Args, Debug)]
pub struct VirtualBusArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Also make a symlink to the pty here.
    #[arg(long)]
    pub link: Option<PathBuf>,
    /// Baud rate a client may set (a pty has no baud limit; accepted for compatibility).
    #[arg(long, default_value_t = 1_000_000)]
    pub baud: u32,
    /// Exit after this much simulated time after the first torque enable, s (default:
    /// until Ctrl-C).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Start pose: at the bottom (up) or top (down) of the rack.
    #[arg(long, value_enum, default_value = "up")]
    pub direction: Direction,
    /// Seed of the rack's and servos' variations and sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the final state as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub display: DisplayArgs,
}

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Scene file (default: the paper's scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Simulated seconds to run (after settling).
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    /// Trial seed (seed 1 climbs the whole 20 s; a trial that falls ends early).
    #[arg(long, default_value_t = 1)]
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
    /// The actuator from a BAM params file (`bam/params/<servo>/m*.json`).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Scene file (its `servo` section and physics rate; default: the paper's scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Write DIR/servo.csv (at the physics rate) and DIR/servo.png.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
    /// Override a scene field (repeatable).
    #[arg(long = "set", value_name = "FIELD=VALUE")]
    pub set: Vec<String>,
}

/// The servo bench's operating modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchMode {
    Position,
    CurrentBased,
}

/// A command's failure: what to print and the exit status.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{0}")]
    Scene(#[from] SceneError),
    #[error("{0}")]
    BadInput(String),
    #[error("{0}")]
    Output(String),
    #[error(
        "pipesnake {0}: this binary was built without the 3D viewer; build it with `cargo build --release --features render` and run `target/release/pipesnake {0}` (README, \"Viewer\"), or add --headless where the command has it"
    )]
    NotBuilt(&'static str),
    #[error("{0}")]
    NoDisplay(String),
    #[error("{0}")]
    Experiment(#[from] crate::experiment::ExperimentError),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::NotBuilt(_) | CliError::NoDisplay(_) => EXIT_NOT_BUILT,
            CliError::Output(_) => 1,
            CliError::Experiment(crate::experiment::ExperimentError::Output { .. }) => 1,
            CliError::Experiment(crate::experiment::ExperimentError::Interrupted { .. }) => 130,
            _ => EXIT_BAD_INPUT,
        }
    }
}

/// Loads the scene (or the paper's) and applies `--set` overrides.
pub fn load_scene(path: Option<&Path>, sets: &[String]) -> Result<Scene, CliError> {
    let mut scene = match path {
        Some(p) => Scene::load(p)?,
        None => Scene::paper(),
    };
    apply_sets(&mut scene, sets)?;
    Ok(scene)
}

/// Applies `--set FIELD=VALUE` overrides in order.
fn apply_sets(scene: &mut Scene, sets: &[String]) -> Result<(), CliError> {
    for s in sets {
        let (field, value) = s
            .split_once('=')
            .ok_or_else(|| CliError::BadInput(format!("--set {s}: expected FIELD=VALUE")))?;
        scene.set_field(field.trim(), value, "--set")?;
    }
    Ok(())
}

pub fn run(cli: Cli) -> Result<(), CliError> {
    let Some(command) = cli.command else {
        // No command: the viewer, with its defaults.
        return run(Cli::parse_from(["pipesnake", "view"]));
    };
    match command {
        Command::Scene(SceneCommand::Check { file }) => {
            Scene::load(&file)?;
            println!("ok: {}", file.display());
            Ok(())
        }
        Command::Scene(SceneCommand::Show { file }) => {
            let scene = load_scene(file.as_deref(), &[])?;
            print!("{}", show_scene(&scene, file.as_deref()));
            Ok(())
        }
        Command::Run(a) => run_trial(a),
        Command::Bench(a) => bench(a),
        Command::ServoBench(a) => servo_bench(a),
        Command::View(a) => view(a),
        Command::Experiment(a) => experiment(a),
        Command::Sweep(a) => sweep(a),
        Command::Robot(a) => robot(a),
        Command::Mirror(a) => mirror(a),
        Command::VirtualBus(a) => virtual_bus(a),
    }
}

/// `pipesnake scene show`: resolved parameters and derived quantities.
pub fn show_scene(scene: &Scene, file: Option<&Path>) -> String {
    let name = file.map_or("(the paper's scene)".to_string(), |p| {
        p.display().to_string()
    });
    let up = gait::course(scene, Direction::Up);
    let g = Gait::new(scene, Direction::Up, 0.0, 0.0);
    let b = g.backbone();
    let r = &scene.robot;
    let k = &scene.rack;
    let mut s = format!("scene {name}\n\n");
    s += &format!(
        "robot: n = {} ({} joints, {} links), δs = {:.1} mm, r_r = {:.2} mm, m = {} kg\n",
        r.n,
        r.joints(),
        r.links(),
        r.link_spacing_m * 1e3,
        r.radius_m * 1e3,
        r.mass_kg
    );
    s += &format!(
        "       θ_max = {} rad, τ_max = {} N·m, L = {:.3} m (Table 2 prints {} m)\n",
        r.theta_max_rad,
        r.tau_max_nm,
        r.length_m(),
        TABLE2_LENGTH_M
    );
    s += &format!(
        "rack:  p = {}, r_p = {:.2} mm, d_p = {:.1} mm, pitch 2r_p + d_p = {:.1} mm, w_p = {} m\n",
        k.pipes,
        k.pipe_radius_m * 1e3,
        k.gap_m * 1e3,
        k.pitch_m() * 1e3,
        k.movable_height_m
    );
    s += &format!(
        "       clearance between robot and pipes when centred: {:.1} mm each side\n",
        scene.gap_clearance_m() * 500.0
    );
    s += &format!(
        "gait:  shape {:?}, ω_η = {} rad/s, A_τ = {} N·m\n",
        scene.gait.shape, scene.gait.temporal_frequency_rad_per_s, scene.gait.torque_amplitude_nm
    );
    s += &format!(
        "       Eq. 2 A_θ = r_p + r_r = {:.4} (used as {:.4} rad by the Paper shape)\n",
        gait::amplitude_eq2(k.pipe_radius_m, r.radius_m),
        scene.amplitude_rad()
    );
    s += &format!(
        "       Eq. 3 ω_λ = π/(2r_p + d_p) = {:.2} rad/m; Table 3 ω_λ = 15.58 rad/m; in use {:.2} rad/m ({:?})\n",
        scene.eq3_omega_lambda_rad_per_m(),
        scene.omega_lambda_rad_per_m(),
        scene.gait.spatial_frequency
    );
    s += &format!(
        "       wave speed ω_η/ω_λ = {:.4} m/s\n",
        scene.wave_speed_mps()
    );
    s += &format!(
        "woven: arc radius ρ = {:.2} mm, tangent points at α = {:.1}°, body per two pipes S = {:.3} m\n",
        b.rho * 1e3,
        b.alpha.to_degrees(),
        b.period()
    );
    s += &format!(
        "       no-slip vertical speed ω_η·2s/2π = {:.4} m/s\n",
        scene.gait.temporal_frequency_rad_per_s * 2.0 * k.pitch_m() / (2.0 * std::f64::consts::PI)
    );
    s += &format!(
        "course: head travel {:.3} m from the bottom to the top pipe (the paper reports {PAPER_TRAVEL_M} m)\n",
        up.travel_m
    );
    s += &format!(
        "controller: r = {}, M/B/K = {}/{}/{}, M_d/B_d/K_d = {}/{}/{}, I/G/T_f0 = {}/{}/{}, deadbands {} N·m, {} rad, {} Hz\n",
        scene.controller.ratio_r,
        scene.controller.impedance.inertia,
        scene.controller.impedance.damping,
        scene.controller.impedance.stiffness,
        scene.controller.admittance.inertia,
        scene.controller.admittance.damping,
        scene.controller.admittance.stiffness,
        scene.controller.friction.inertia,
        scene.controller.friction.damping,
        scene.controller.friction.coulomb_nm,
        scene.controller.torque_deadband_nm,
        scene.controller.angle_deadband_rad,
        scene.controller.rate_hz
    );
    s += &format!(
        "servo: mode 5 kp = {} N·m/rad, kd = {} N·m·s/rad; mode 3 kp = {:.2} N·m/rad (register {}), kt = {:.4} N·m/A\n",
        scene.servo.kp_nm_per_rad,
        scene.servo.kd_nms_per_rad,
        scene.servo.position_mode_kp_nm_per_rad,
        crate::servo::units::kp_si_to_register(
            scene.servo.position_mode_kp_nm_per_rad,
            r.tau_max_nm
        ),
        scene.servo.torque_constant_nm_per_a
    );
    s += &format!(
        "       overload: ≥ {:.0} % of τ_max for > {} s\n",
        scene.servo.overload_fraction * 100.0,
        scene.servo.overload_time_s
    );
    s += &format!(
        "sim:   {} Hz physics, {} solver iterations, μ = {}, pipe contacts {} Hz, time limit {} s\n",
        scene.sim.physics_hz,
        scene.sim.solver_iterations,
        scene.sim.friction,
        scene.sim.contact_hz,
        scene.sim.time_limit_s
    );
    s += "\nresolved scene (RON):\n";
    s += &scene.to_ron();
    s.push('\n');
    s
}

fn servo_bench(a: ServoBenchArgs) -> Result<(), CliError> {
    use crate::sim::bench::{self, BenchSpec};
    for (flag, v, positive) in [
        ("--mass", a.mass, false),
        ("--arm-mass", a.arm_mass, false),
        ("--length", a.length, true),
    ] {
        if !v.is_finite() || v < 0.0 || (positive && v == 0.0) {
            return Err(CliError::BadInput(format!(
                "{flag} {v}: must be a {} number",
                if positive { "positive" } else { "non-negative" }
            )));
        }
    }
    if a.mass + a.arm_mass <= 0.0 {
        return Err(CliError::BadInput(
            "--mass and --arm-mass: the pendulum needs some mass".into(),
        ));
    }
    let mut scene = match a.scene.as_deref() {
        Some(p) => Scene::load(p)?,
        None => Scene::paper(),
    };
    // The bench is for the geared servo, on a multibody joint (its armature in the joint-space
    // mass matrix); `--set servo.model=Ideal` or `--set sim.joints=Impulse` compare.
    scene.servo.model = crate::scene::ServoModel::Geared;
    scene.sim.joints = crate::scene::JointKind::Multibody;
    if let Some(p) = &a.params {
        scene.apply_bam_params(p, "--params")?;
    }
    apply_sets(&mut scene, &a.set)?;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Output(format!("--out {}: {e}", dir.display())))?;
    }
    let spec = BenchSpec {
        mass_kg: a.mass,
        arm_mass_kg: a.arm_mass,
        length_m: a.length,
        trajectory: a.trajectory,
        mode: match a.mode {
            BenchMode::Position => crate::servo::OperatingMode::Position,
            BenchMode::CurrentBased => crate::servo::OperatingMode::CurrentBasedPosition,
        },
        scene,
    };
    let started = Instant::now();
    let rows = bench::run(&spec);
    let wall = started.elapsed().as_secs_f64();
    if let Some(dir) = &a.out {
        let mut csv = String::from(bench::CSV_HEADER) + "\n";
        for r in &rows {
            csv += &r.csv();
            csv.push('\n');
        }
        write_atomic(&dir.join("servo.csv"), &csv)?;
        let fig = crate::experiment::figures::ServoBenchFigure {
            title: format!(
                "servo bench: {:?}, {:?} mode, m {} kg, arm {} kg, l {} m{}",
                spec.trajectory,
                a.mode,
                a.mass,
                a.arm_mass,
                a.length,
                a.params
                    .as_ref()
                    .map_or(String::new(), |p| format!(", {}", p.display()))
            ),
            rows: rows.clone(),
        };
        crate::experiment::figures::save(dir, "servo", &fig)?;
    }
    let last = rows.last().copied();
    let rms_err = (rows
        .iter()
        .filter(|r| r.torque_enable)
        .map(|r| (r.q_rad - r.goal_rad).powi(2))
        .sum::<f64>()
        / rows.iter().filter(|r| r.torque_enable).count().max(1) as f64)
        .sqrt();
    let summary = serde_json::json!({
        "trajectory": spec.trajectory,
        "mode": format!("{:?}", a.mode).to_lowercase(),
        "steps": rows.len(),
        "physics_hz": spec.scene.sim.physics_hz,
        "final_q_rad": last.map_or(0.0, |r| r.q_rad),
        "tracking_rms_rad": rms_err,
        "armature_kgm2": spec.scene.servo.armature_kgm2,
        "wall_seconds": wall,
    });
    if a.json {
        println!("{summary}");
    } else {
        println!(
            "servo bench: {:?}, {:?} mode: {} steps at {} Hz, tracking rms {:.4} rad while torque on, final angle {:.4} rad{}",
            spec.trajectory,
            a.mode,
            rows.len(),
            spec.scene.sim.physics_hz,
            rms_err,
            last.map_or(0.0, |r| r.q_rad),
            a.out.as_ref().map_or(String::new(), |d| format!(
                "; wrote {}/servo.csv and servo.png",
                d.display()
            ))
        );
    }
    Ok(())
}

fn run_trial(a: RunArgs) -> Result<(), CliError> {
    let scene = a.control.scene()?;
    positive_seconds(a.seconds)?;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Output(format!("--out {}: {e}", dir.display())))?;
    }
    let mut spec = TrialSpec::new(scene, a.control.controller, a.control.direction, a.seed);
    spec.r = a.control.r;
    spec.seconds = a.seconds;
    spec.record = a.out.is_some();
    let (result, samples) = trial::run(&spec);
    if let Some(dir) = &a.out {
        write_atomic(&dir.join("timeseries.csv"), &timeseries_csv(&samples))?;
        let json =
            serde_json::to_string_pretty(&result).map_err(|e| CliError::Output(e.to_string()))?;
        write_atomic(&dir.join("result.json"), &(json + "\n"))?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&result).map_err(|e| CliError::Output(e.to_string()))?
        );
    } else {
        println!(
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
    Ok(())
}

/// Checks an optional `--seconds`.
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
pub fn write_atomic(path: &Path, text: &str) -> Result<(), CliError> {
    let tmp = path.with_extension("tmp~");
    let res = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(text.as_bytes()).and_then(|_| f.sync_all()))
        .and_then(|_| std::fs::rename(&tmp, path));
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        CliError::Output(format!("{}: {e}", path.display()))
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

/// Set by Ctrl-C: experiments and sweeps start no new trials.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn catch_ctrl_c() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if let Err(e) = ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::SeqCst))
        {
            eprintln!("warning: Ctrl-C will not stop cleanly: {e}");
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

fn experiment(a: ExperimentArgs) -> Result<(), CliError> {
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
    };
    catch_ctrl_c();
    eprintln!(
        "experiment: {} trials on {} threads -> {}",
        8 * a.trials,
        spec.jobs,
        a.out.display()
    );
    let outcome = crate::experiment::run(&spec, &STOP, true)?;
    print!(
        "{}",
        crate::experiment::report::summary_table(&outcome.summary)
    );
    for (claim, ok, detail) in crate::experiment::report::comparisons(&outcome.summary) {
        println!(
            "{} {claim} ({detail})",
            if ok { "agrees:   " } else { "DISAGREES:" }
        );
    }
    println!(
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

fn sweep(a: SweepArgs) -> Result<(), CliError> {
    use crate::experiment::sweep;
    if let Some(SweepCommand::Merge { dirs, out }) = a.merge {
        let rows = sweep::merge(&dirs, &out)?;
        println!(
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
    catch_ctrl_c();
    let rows = sweep::run(&base, &spec, &r.out, jobs(r.jobs)?, &STOP, true)?;
    println!(
        "{:<8} {:<30} {:>9} {:>14} {:>10}",
        "point", "values", "success", "velocity m/s", "load N·m"
    );
    for p in &rows {
        println!(
            "{:<8} {:<30} {:>9} {:>14} {:>10.3}",
            p.point,
            p.values.join(", "),
            format!("{}/{}", p.successes, p.trials),
            p.velocity_mps.map_or("—".into(), |v| format!("{v:.4}")),
            p.load_nm
        );
    }
    println!("wrote {}", r.out.join("sweep.csv").display());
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

fn view(a: ViewArgs) -> Result<(), CliError> {
    let scene = a.control.scene()?;
    let size = a.window.check()?;
    let mut spec = TrialSpec::new(
        scene.clone(),
        a.control.controller,
        a.control.direction,
        a.seed,
    );
    spec.r = a.control.r;
    view_impl(ViewSource::Sim(spec), scene, a.paused, &a.window, size)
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

/// Runs `work` on its own thread while the viewer shows `rx` on this one; when the viewer
/// closes, `STOP` ends the work (a driven robot then turns torque off) and its result is
/// returned. Without a viewer (`show` false) the work runs here.
fn with_viewer<T: Send + 'static>(
    show: Option<(crate::state::LiveRx, Scene, &WindowArgs)>,
    work: impl FnOnce() -> Result<T, CliError> + Send + 'static,
) -> Result<T, CliError> {
    let Some((rx, scene, window)) = show else {
        return work();
    };
    let size = window.check()?;
    let handle = std::thread::Builder::new()
        .name("bus".into())
        .spawn(work)
        .map_err(|e| CliError::Output(format!("cannot start the bus thread: {e}")))?;
    // The viewer opens on the first measured snapshot (the servos answered the set-up, or
    // the virtual bus has built its sim); if the work fails first (no servo answers, a wrong
    // model), its error is the result and no window opens.
    let began = Instant::now();
    while rx
        .latest()
        .is_none_or(|s| !s.measured || s.links.is_empty())
    {
        if handle.is_finished() || began.elapsed().as_secs() > 60 {
            STOP.store(true, std::sync::atomic::Ordering::SeqCst);
            return handle.join().map_err(|_| {
                CliError::Output("the bus thread panicked (torque was switched off)".into())
            })?;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    // A viewer that panics (no GPU adapter, a driver bug) must not take the bus thread down
    // with it before that thread has switched torque off: catch it, stop, join.
    let shown = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        view_impl(ViewSource::Live(rx), scene, false, window, size)
    }))
    .unwrap_or_else(|_| {
        Err(CliError::Output(
            "the viewer crashed (see above); the bus thread was stopped".into(),
        ))
    });
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
    let res = handle.join().map_err(|_| {
        CliError::Output("the bus thread panicked (torque was switched off)".into())
    })?;
    shown?;
    res
}

#[cfg(feature = "render")]
fn view_impl(
    source: ViewSource,
    scene: Scene,
    paused: bool,
    window: &WindowArgs,
    size: (u32, u32),
) -> Result<(), CliError> {
    let opts = crate::view::ViewOptions {
        source,
        scene,
        paused,
        screenshot: window.screenshot.clone(),
        frames: window.frames,
        size,
        close_when: Some(&STOP),
    };
    if !crate::view::display_available() {
        return Err(CliError::NoDisplay(
            crate::view::run(opts).err().unwrap_or_default(),
        ));
    }
    crate::view::run(opts).map_err(CliError::Output)
}

#[cfg(not(feature = "render"))]
fn view_impl(
    _: ViewSource,
    _: Scene,
    _: bool,
    _: &WindowArgs,
    _: (u32, u32),
) -> Result<(), CliError> {
    Err(CliError::NotBuilt("view"))
}

/// A serial-port bus and the IDs on it.
type SerialBus = (
    crate::dynamixel::client::Bus<Box<dyn serialport::SerialPort>>,
    Vec<u8>,
);

fn open_bus(a: &BusArgs) -> Result<SerialBus, CliError> {
    let ids = crate::robot::parse_ids(&a.ids).map_err(CliError::BadInput)?;
    if let Some(w) = crate::robot::latency_warning(&a.port, std::path::Path::new("/sys")) {
        eprintln!("{w}");
    }
    positive_seconds(a.seconds)?;
    if a.timeout_ms == 0 {
        return Err(CliError::BadInput("--timeout-ms must be at least 1".into()));
    }
    let port = serialport::new(a.port.to_string_lossy(), a.baud)
        .timeout(std::time::Duration::from_millis(a.timeout_ms))
        .open()
        .map_err(|e| {
            CliError::BadInput(format!("{}: cannot open the port: {e}", a.port.display()))
        })?;
    Ok((
        crate::dynamixel::client::Bus::new(port, std::time::Duration::from_millis(a.timeout_ms)),
        ids,
    ))
}

fn print_report(
    r: &crate::robot::Report,
    json: bool,
    bus: &crate::dynamixel::client::BusStats,
) -> Result<(), CliError> {
    if json {
        println!(
            "{}",
            serde_json::to_string(r).map_err(|e| CliError::Output(e.to_string()))?
        );
    } else {
        println!(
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
            println!("servo {}: hardware error {}", e.id, e.what);
        }
        if let Some(w) = r.rate_warning() {
            println!("{w}");
        }
        if r.torque_off_at_end {
            println!("torque off on every servo");
        }
    }
    Ok(())
}

fn robot(a: RobotArgs) -> Result<(), CliError> {
    let scene = a.control.scene()?;
    crate::robot::watchdog_units(a.watchdog_ms).map_err(CliError::BadInput)?;
    let show = a.reboot.is_none() && wants_viewer(&a.display, "robot")?;
    let (mut bus, ids) = open_bus(&a.bus)?;
    if let Some(id) = a.reboot {
        bus.reboot(id)
            .map_err(|e| CliError::Output(e.to_string()))?;
        println!("servo {id} rebooted (torque off)");
        return Ok(());
    }
    catch_ctrl_c();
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
    };
    let (tx, rx) = crate::state::channel(crate::robot::start_snapshot(
        &scene,
        a.control.direction,
        source,
    ));
    let json = a.bus.json;
    // The report is printed by the bus thread, so it is there even if the viewer fails.
    let report = with_viewer(show.then_some((rx, scene, &a.display.window)), move || {
        let report = crate::robot::drive(&mut bus, &spec, &STOP, show.then_some(&tx))
            .map_err(|e| CliError::Output(e.to_string()))?;
        print_report(&report, json, &bus.stats)?;
        Ok(report)
    })?;
    if report.end != "time" && report.end != "interrupted" {
        return Err(CliError::Output(format!(
            "the drive stopped: {}",
            report.end
        )));
    }
    Ok(())
}

fn mirror(a: MirrorArgs) -> Result<(), CliError> {
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 1000.0) {
        return Err(CliError::BadInput(format!(
            "--rate {}: must be in (0, 1000] Hz",
            a.rate
        )));
    }
    let scene = load_scene(a.scene.as_deref(), &[])?;
    let show = wants_viewer(&a.display, "mirror")?;
    let (mut bus, ids) = open_bus(&a.bus)?;
    catch_ctrl_c();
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
    };
    with_viewer(show.then_some((rx, scene, &a.display.window)), move || {
        let mut last = Instant::now();
        let report = crate::robot::mirror(&mut bus, &spec, &STOP, show.then_some(&tx), |present| {
            if !json && !show && last.elapsed().as_secs_f64() >= 1.0 {
                last = Instant::now();
                let angles: Vec<String> = present
                    .iter()
                    .step_by(2)
                    .map(|p| format!("{:+.2}", crate::servo::units::pulses_to_rad(p.position)))
                    .collect();
                println!("pitch angles [rad]: {}", angles.join(" "));
            }
        })
        .map_err(|e| CliError::Output(e.to_string()))?;
        print_report(&report, json, &bus.stats)
    })
}

fn virtual_bus(a: VirtualBusArgs) -> Result<(), CliError> {
    let scene = load_scene(a.scene.as_deref(), &[])?;
    positive_seconds(a.seconds)?;
    let show = wants_viewer(&a.display, "virtual-bus")?;
    let joints = scene.robot.joints();
    let ids: Vec<u8> = (1..=joints as u8).collect();
    let bus = crate::sim::bus::VirtualBus::open(&ids, scene.robot.tau_max_nm)
        .map_err(CliError::Output)?;
    let path = bus.path.clone();
    let mut spec = TrialSpec::new(scene.clone(), Mode::Hybrid, a.direction, a.seed);
    spec.seconds = Some(a.seconds.unwrap_or(f64::INFINITY));
    catch_ctrl_c();
    // The viewer's first snapshot comes from the sim thread once it is built.
    let source = format!("virtual bus on {path}");
    let (tx, rx) = crate::state::channel(crate::state::Snapshot::new(
        source.clone(),
        Vec::new(),
        Vec::new(),
    ));
    with_viewer(show.then_some((rx, scene, &a.display.window)), move || {
        let mut app = crate::sim::bus::app(&spec, bus);
        if show {
            tx.publish(crate::sim::bus::snapshot(&app, &source));
        }
        // Link only once the sim is built and about to serve, so a client never waits on it.
        if let Some(link) = &a.link {
            let _ = std::fs::remove_file(link);
            std::os::unix::fs::symlink(&path, link)
                .map_err(|e| CliError::BadInput(format!("--link {}: {e}", link.display())))?;
        }
        println!(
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
            &STOP,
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
        res.map_err(CliError::Output)?;
        virtual_bus_report(&app, a.json)
    })
}

fn virtual_bus_report(app: &bevy::app::App, json: bool) -> Result<(), CliError> {
    let result = trial::result(app, 0.0);
    let servos = app.world().resource::<crate::sim::Servos>();
    let torque_on = servos.units.iter().filter(|u| u.torque_enabled()).count();
    let vb = app.world().get_non_send::<crate::sim::bus::VirtualBus>();
    let (bytes_in, bytes_out, packets, watchdog) = vb.map_or((0, 0, 0, 0), |b| {
        (
            b.bytes_in,
            b.bytes_out,
            b.chain.stats.packets,
            b.chain.watchdog_errors(),
        )
    });
    if json {
        let mut v = serde_json::to_value(&result).map_err(|e| CliError::Output(e.to_string()))?;
        v["servos_with_torque_on"] = torque_on.into();
        v["bus_bytes_in"] = bytes_in.into();
        v["bus_bytes_out"] = bytes_out.into();
        v["bus_packets"] = packets.into();
        v["servos_stopped_by_watchdog"] = watchdog.into();
        println!("{v}");
    } else {
        println!(
            "simulated robot: {} after {:.1} s, head travel {:.3} / {:.3} m; {} servos with torque on, {} stopped by their bus watchdog; bus: {} packets, {} bytes in, {} out",
            result.end_detail,
            result.sim_seconds,
            result.travel_m,
            result.course_travel_m,
            torque_on,
            watchdog,
            packets,
            bytes_in,
            bytes_out
        );
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct BenchResult {
    controller: String,
    shape: String,
    physics_hz: f64,
    solver_iterations: usize,
    sim_seconds: f64,
    wall_seconds: f64,
    realtime_factor: f64,
    steps_per_second: f64,
    physics_steps: u64,
    end_reason: String,
    /// Mean |τ| of the servo law on the sensed states, N·m.
    law_torque_nm: f64,
    /// Mean |τ| as rapier's motor impulses report it, N·m.
    impulse_torque_nm: f64,
    /// impulse_torque_nm / law_torque_nm: how much of the servo law's torque the physics
    /// delivered.
    fidelity_ratio: f64,
    /// `servo.model` and `sim.joints` of the run.
    servo_model: String,
    joints: String,
}

fn bench(a: BenchArgs) -> Result<(), CliError> {
    positive_seconds(Some(a.seconds))?;
    let mut scene = load_scene(a.scene.as_deref(), &a.set)?;
    // A long rack, so the run is not cut short by reaching the top.
    scene.rack.pipes = scene.rack.pipes.max(60);
    let mut spec = TrialSpec::new(scene.clone(), a.controller, Direction::Up, a.seed);
    spec.seconds = Some(a.seconds);
    let started = Instant::now();
    let app = trial::run_app(&spec);
    let wall = started.elapsed().as_secs_f64();
    let r = trial::result(&app, wall);
    let (law_torque, impulse_torque) = app
        .world()
        .resource::<crate::sim::TrialState>()
        .torque_fidelity();
    let out = BenchResult {
        controller: r.controller,
        shape: format!("{:?}", scene.gait.shape).to_lowercase(),
        physics_hz: scene.sim.physics_hz,
        solver_iterations: scene.sim.solver_iterations,
        sim_seconds: r.sim_seconds,
        wall_seconds: wall,
        realtime_factor: r.sim_seconds / wall,
        steps_per_second: r.physics_steps as f64 / wall,
        physics_steps: r.physics_steps,
        end_reason: r.end_reason,
        law_torque_nm: law_torque,
        impulse_torque_nm: impulse_torque,
        fidelity_ratio: if law_torque > 0.0 {
            impulse_torque / law_torque
        } else {
            0.0
        },
        servo_model: format!("{:?}", scene.servo.model).to_lowercase(),
        joints: format!("{:?}", scene.sim.joints).to_lowercase(),
    };
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&out).map_err(|e| CliError::Output(e.to_string()))?
        );
    } else {
        println!(
            "bench: {:.1} s simulated in {:.2} s wall: {:.1}× real time, {:.0} physics steps/s ({} Hz, {} iterations, {} controller, {}; ended: {})",
            out.sim_seconds,
            out.wall_seconds,
            out.realtime_factor,
            out.steps_per_second,
            out.physics_hz,
            out.solver_iterations,
            out.controller,
            out.shape,
            out.end_reason
        );
        println!(
            "motor fidelity ({} servo, {} joints): mean |τ| {:.3} N·m by the servo law, {:.3} N·m delivered by rapier's motor rows: ratio {:.2}",
            out.servo_model,
            out.joints,
            out.law_torque_nm,
            out.impulse_torque_nm,
            out.fidelity_ratio
        );
        if matches!(scene.gait.shape, Shape::Woven) && cfg!(debug_assertions) {
            println!(
                "note: this is a debug build; run `cargo run --release -- bench` for the real figure"
            );
        }
    }
    Ok(())
}
