//! One trial: its specification, the seeded randomization, the headless runner and its
//! result.

use super::world::{Invalid, SimWorld, WorldVariation};
use super::{Brain, Physics, Sample, SensorNoise, Servos, SimPlugin, TrialState};
use crate::control::{ControlLoop, Mode};
use crate::gait::{Direction, Gait};
use crate::scene::Scene;
use crate::servo::{Goal, Present, Xh430, units};
use crate::state::record::Recorder;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The joint whose goal torque the chatter figures watch: the 3rd pitch joint from the head
/// (joints 0, 2, 4 are pitch), the joint of the paper's Figures 7–10.
pub const CHATTER_JOINT: usize = 4;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSpec {
    /// The scene.
    pub scene: Scene,
    /// The controller.
    pub mode: Mode,
    /// Overrides the hybrid r (only the hybrid mode has a free r).
    pub r: Option<f64>,
    /// Up or down.
    pub direction: Direction,
    /// The trial's seed (randomization, noise).
    pub seed: u64,
    /// Overrides the scene's time limit (after settling), s.
    pub seconds: Option<f64>,
    /// Keep a time series at the control rate.
    pub record: bool,
    /// Servos driven from outside (a Dynamixel bus, `pipesnake virtual-bus`): no built-in
    /// controller; the servos start as powered on (torque off, position mode) and the body
    /// is held in its start pose, as by hand, until a servo's torque is first enabled.
    pub external: bool,
}

impl TrialSpec {
    /// A trial of `mode` in `direction` with `seed` on `scene`, defaults otherwise.
    pub fn new(scene: Scene, mode: Mode, direction: Direction, seed: u64) -> Self {
        Self {
            scene,
            mode,
            r: None,
            direction,
            seed,
            seconds: None,
            record: false,
            external: false,
        }
    }
}

/// Why a trial ended.
#[derive(Debug, Clone, PartialEq)]
pub enum EndReason {
    /// The head travelled the rack's whole travel distance.
    ReachedEnd,
    /// A servo entered overload (Hardware Error Status 0x20) and switched its torque off.
    Overload {
        /// The joint.
        joint: usize,
    },
    /// The physics became invalid.
    Invalid(Invalid),
    /// The body left the rack: it fell below the lowest pipe or slid off the pipes' ends.
    FellOut,
    /// The time limit passed.
    TimeLimit,
    /// Stopped from outside (Ctrl-C, SIGTERM) before any other end.
    Interrupted,
}

impl EndReason {
    /// A short machine-readable name.
    pub fn name(&self) -> String {
        match self {
            EndReason::ReachedEnd => "reached_end".into(),
            EndReason::Overload { .. } => "overload".into(),
            EndReason::Invalid(Invalid::NotFinite) => "physics_nan".into(),
            EndReason::Invalid(Invalid::Penetration { .. }) => "link_in_pipe".into(),
            EndReason::Invalid(Invalid::JointGap { .. }) => "joint_torn".into(),
            EndReason::FellOut => "fell_out".into(),
            EndReason::TimeLimit => "time_limit".into(),
            EndReason::Interrupted => "interrupted".into(),
        }
    }
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EndReason::Overload { joint } => write!(f, "overload (joint {joint})"),
            EndReason::Invalid(i) => write!(f, "{i}"),
            other => f.write_str(&other.name()),
        }
    }
}

/// How a trial ended, in words for a title or the HUD: `reached the end`, `fell out of the rack`, …
pub fn end_words(end_reason: &str, end_detail: &str) -> String {
    match end_reason {
        "reached_end" => "reached the end".into(),
        "fell_out" => "fell out of the rack".into(),
        "time_limit" => "time limit".into(),
        "interrupted" => "interrupted".into(),
        "overload" => end_detail.replace("overload", "servo overload"),
        "physics_nan" => "the physics became invalid (not finite)".into(),
        "link_in_pipe" => end_detail.replace("link_in_pipe", "a link inside a pipe"),
        "joint_torn" => end_detail.replace("joint_torn", "a joint pulled apart"),
        other => other.replace('_', " "),
    }
}

/// The outcome of one trial (`pipesnake run --json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrialResult {
    /// The controller.
    pub controller: String,
    /// `up` or `down`.
    pub direction: String,
    /// The seed.
    pub seed: u64,
    /// r in force at the end.
    pub r: f64,
    /// The gait's shape.
    pub shape: String,
    /// The head travelled the whole course.
    pub reached_end: bool,
    /// Why it ended (`reached_end`, `overload`, `fell_out`, …).
    pub end_reason: String,
    /// The same in words.
    pub end_detail: String,
    /// Vertical head travel in the trial's direction, m.
    pub travel_m: f64,
    /// The travel distance of the rack (the end condition), m.
    pub course_travel_m: f64,
    /// Travel over the time since the wave started, m/s; `None` where the wave ran less than
    /// one of its periods (a speed over no meaningful time is none).
    pub mean_velocity_mps: Option<f64>,
    /// The speed the head would have if the body slid along its own shape, m/s.
    pub noslip_velocity_mps: f64,
    /// Mean over time of the motors' mean |torque| (from present current), N·m.
    pub mean_load_nm: f64,
    /// Standard deviation over time of the motors' mean |torque|, N·m.
    pub load_std_nm: f64,
    /// Servos in overload at the end.
    pub overloads: u32,
    /// Sign changes per second of the goal torque T_d^r of the 3rd pitch joint (Figures
    /// 7–10), over the wave.
    pub chatter_sign_changes_per_s: f64,
    /// The rms of that joint's torque adjustment T_d^r − T₀, N·m.
    pub chatter_rms_nm: f64,
    /// The rms change of present velocity between control cycles, all joints, rad/s.
    pub velocity_jitter_radps: f64,
    /// The rms of the 3rd pitch joint's angle error P − P_d^r over the control cycles after
    /// the settle, rad (the error of Figures 7–10).
    pub angle_error_rms_rad: f64,
    /// The rms of every joint's angle error P − P_d^r, rad: what a recording of the robot's
    /// present and goal positions shows.
    pub joints_angle_error_rms_rad: f64,
    /// Deepest link-in-pipe penetration seen, m (negative: never touched that deep).
    pub max_penetration_m: f64,
    /// Largest joint anchor gap seen, m.
    pub max_joint_gap_m: f64,
    /// Simulated seconds.
    pub sim_seconds: f64,
    /// Wall seconds.
    pub wall_seconds: f64,
    /// Physics steps run.
    pub physics_steps: u64,
    /// The bus the loop ran on: `Ideal` or `Timed`.
    pub bus: String,
    /// The control loop's period, s: `controller.rate_hz`'s, or longer where the bus could
    /// not keep it.
    pub control_period_s: f64,
    /// Whether the bus stretched the period beyond `controller.rate_hz`'s.
    pub period_stretched: bool,
    /// The oldest reading the controller saw each cycle, at the physics step's resolution,
    /// ms (0: the ideal bus).
    pub reading_age_max_ms: f64,
    /// From the computation to the last goal's landing, ms (0: the ideal bus).
    pub goal_delay_ms: f64,
    /// From the read instruction to the host holding every reading, ms, exact (what
    /// `robot` reports as `read_latency_ms` against the paced virtual bus; 0: the ideal bus).
    pub read_latency_ms: f64,
}

/// The resources of a trial, built from its spec.
pub struct Parts {
    /// The physics.
    pub physics: Physics,
    /// The servos.
    pub servos: Servos,
    /// The control loop.
    pub brain: Brain,
    /// Sensor noise.
    pub noise: SensorNoise,
    /// The trial's bookkeeping.
    pub state: TrialState,
}

fn symmetric(rng: &mut ChaCha8Rng, half_width: f64) -> f64 {
    if half_width > 0.0 {
        rng.random_range(-half_width..=half_width)
    } else {
        0.0
    }
}

/// Draws the trial's randomization and builds world, servos and controller.
pub fn build(spec: &TrialSpec) -> Parts {
    let scene = &spec.scene;
    let rz = &scene.randomize;
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let placement = symmetric(&mut rng, rz.placement_m);
    let phase = symmetric(&mut rng, rz.phase_rad);
    let variation = WorldVariation {
        friction_delta: symmetric(&mut rng, rz.friction),
        pipe_offsets: (0..scene.rack.pipes)
            .map(|_| {
                [
                    symmetric(&mut rng, rz.pipe_position_m),
                    symmetric(&mut rng, rz.pipe_position_m),
                ]
            })
            .collect(),
    };
    let base = scene.xh430_params();
    let joints = scene.robot.joints();
    let spreads: Vec<(f64, f64)> = (0..joints)
        .map(|_| {
            (
                1.0 + symmetric(&mut rng, rz.servo_spread),
                1.0 + symmetric(&mut rng, rz.servo_spread),
            )
        })
        .collect();
    // Drawn after everything else, so that the draws above do not depend on these.
    let actuator_spreads: Vec<(f64, f64)> = (0..joints)
        .map(|_| {
            (
                1.0 + symmetric(&mut rng, rz.actuator_spread),
                1.0 + symmetric(&mut rng, rz.actuator_spread),
            )
        })
        .collect();

    let mut gait = Gait::new(scene, spec.direction, placement, phase);
    // Placed by hand in the real (perturbed) rack: clear of every pipe by 1 mm.
    let pipes: Vec<[f64; 2]> = (0..scene.rack.pipes)
        .map(|k| {
            let o = variation.pipe_offsets[k];
            [o[0], scene.rack.pipe_z_m(k) + o[1]]
        })
        .collect();
    gait.place_clear(
        &pipes,
        scene.rack.pipe_radius_m + scene.robot.radius_m + 0.001,
    );
    let world = SimWorld::new(scene, &gait.start_polyline(), &variation);

    // Set-up as on the robot: operating mode with torque off, then the start pose as goal
    // and torque on.
    let start = gait.start_angles().clone();
    let units_: Vec<Xh430> = spreads
        .iter()
        .zip(&actuator_spreads)
        .enumerate()
        .map(|(j, (&(g, k), &(a, f)))| {
            let mut s = Xh430::new(base.spread(g, k).actuator_spread(a, f));
            if spec.external {
                return s;
            }
            // A fresh servo has torque off, so the mode change cannot fail.
            let _ = s.set_mode(spec.mode.operating_mode());
            s.set_goal(Goal {
                position: units::rad_to_pulses(start[j]),
                current: s.current_limit_units(),
            });
            s.set_torque_enabled(true);
            s
        })
        .collect();
    let state: Vec<(f64, f64)> = (0..joints).map(|j| world.joint_state(j)).collect();
    let steps_per_control = (scene.sim.physics_hz / scene.controller.rate_hz)
        .round()
        .max(1.0) as u32;
    let head_start_z = world.head()[2];
    let course_travel_m = gait.course.travel_m;

    Parts {
        physics: Physics(world),
        servos: Servos {
            units: units_,
            present: vec![Present::default(); joints],
            state,
            delivered_nm: vec![0.0; joints],
        },
        brain: Brain {
            core: ControlLoop::new(scene, spec.mode, spec.r, gait, spec.direction),
            steps_per_control,
            counter: 0,
            cycled: false,
            bus: super::bus_clock::of(scene),
        },
        noise: SensorNoise::new(
            spec.seed ^ 0x005E_ED0F_5E75,
            rz.position_noise_rad,
            rz.torque_noise_nm,
        ),
        state: TrialState {
            spec: spec.clone(),
            sim_time: 0.0,
            head_start_z,
            travel_m: 0.0,
            course_travel_m,
            end: None,
            paused: false,
            load_sum: 0.0,
            load_sq_sum: 0.0,
            load_n: 0,
            law_torque_sum: 0.0,
            impulse_torque_sum: 0.0,
            max_penetration_m: f64::NEG_INFINITY,
            max_joint_gap_m: 0.0,
            overloads: 0,
            chatter: super::Chatter::new(CHATTER_JOINT),
            record: spec.record,
            held: spec.external,
            samples: Vec::new(),
            time_limit_s: spec.seconds.unwrap_or(scene.sim.time_limit_s),
            floor_z: scene.rack.pipe_z_m(0) - scene.rack.pitch_m(),
            pipe_half_length: scene.rack.pipe_length_m / 2.0,
            max_penetration_allowed: scene.sim.max_penetration_m,
            max_gap_allowed: scene.sim.max_joint_gap_m,
        },
    }
}

/// A headless app (no window, no renderer) running one trial; each `update` advances the
/// fixed-step simulation by `steps_per_update` physics steps.
pub fn headless_app(spec: &TrialSpec, steps_per_update: u32) -> App {
    let mut app = App::new();
    let dt = 1.0 / spec.scene.sim.physics_hz;
    app.add_plugins((bevy::app::TaskPoolPlugin::default(), bevy::time::TimePlugin))
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
            dt * steps_per_update as f64,
        )))
        .add_plugins(SimPlugin { spec: spec.clone() });
    app
}

/// The result of a trial as it stands in `app`.
pub fn result(app: &App, wall_seconds: f64) -> TrialResult {
    result_of(app.world(), wall_seconds)
}

/// The result of the trial in `world`.
pub fn result_of(world: &World, wall_seconds: f64) -> TrialResult {
    let state = world.resource::<TrialState>();
    let brain = world.resource::<Brain>();
    let physics = world.resource::<Physics>();
    let settle = brain.gait.settle_s();
    let wave_t = state.wave_time(settle);
    let (mean_load, load_std) = state.load_stats();
    let end = state.end.clone().unwrap_or(EndReason::TimeLimit);
    let period = brain
        .bus
        .as_ref()
        .map_or(brain.controller.dt(), |b| b.period_s());
    TrialResult {
        controller: state.spec.mode.name().into(),
        direction: state.spec.direction.name().into(),
        seed: state.spec.seed,
        r: brain.controller.r(),
        shape: format!("{:?}", state.spec.scene.gait.shape),
        reached_end: end == EndReason::ReachedEnd,
        end_reason: end.name(),
        end_detail: end.to_string(),
        travel_m: state.travel_m,
        course_travel_m: state.course_travel_m,
        mean_velocity_mps: {
            let omega = state.spec.scene.gait.temporal_frequency_rad_per_s * brain.drive.speed;
            let period = std::f64::consts::TAU / omega;
            (omega > 0.0 && wave_t >= period).then(|| state.travel_m / wave_t)
        },
        noslip_velocity_mps: brain.gait.noslip_velocity_mps() * brain.drive.speed,
        mean_load_nm: mean_load,
        load_std_nm: load_std,
        overloads: state.overloads,
        chatter_sign_changes_per_s: state.chatter.sign_changes_per_s(period),
        chatter_rms_nm: state.chatter.adjust_rms_nm(),
        velocity_jitter_radps: state.chatter.velocity_jitter_radps(),
        angle_error_rms_rad: state.chatter.angle_error_rms_rad(),
        joints_angle_error_rms_rad: state.chatter.joints_angle_error_rms_rad(),
        max_penetration_m: state.max_penetration_m,
        max_joint_gap_m: state.max_joint_gap_m,
        // The time summed step by step, given as the whole steps it is (404.4, not
        // 404.3999999999998).
        sim_seconds: {
            let hz = state.spec.scene.sim.physics_hz;
            (state.sim_time * hz).round() / hz
        },
        wall_seconds,
        physics_steps: physics.0.steps(),
        bus: format!("{:?}", state.spec.scene.bus.model),
        control_period_s: period,
        period_stretched: brain.bus.as_ref().is_some_and(|b| b.stretched()),
        reading_age_max_ms: brain
            .bus
            .as_ref()
            .map_or(0.0, |b| b.reading_age_max_s() * 1e3),
        goal_delay_ms: brain.bus.as_ref().map_or(0.0, |b| b.goal_delay_s() * 1e3),
        read_latency_ms: brain
            .bus
            .as_ref()
            .map_or(0.0, |b| b.timing.received_s * 1e3),
    }
}

/// Runs a trial headless to its end and returns the app, for inspection.
pub fn run_app(spec: &TrialSpec) -> App {
    let mut app = headless_app(spec, 10);
    while app.world().resource::<TrialState>().end.is_none() {
        app.update();
    }
    app
}

/// Runs a trial headless to its end. Returns the result and, if recorded, the time series.
pub fn run(spec: &TrialSpec) -> (TrialResult, Vec<Sample>) {
    let started = Instant::now();
    let mut app = run_app(spec);
    let r = result(&app, started.elapsed().as_secs_f64());
    let samples = std::mem::take(&mut app.world_mut().resource_mut::<TrialState>().samples);
    (r, samples)
}

/// [`run`] with an MCAP recording (written at every control cycle, see
/// [`crate::state::record`]) and a stop flag: when `stop` is set the trial ends as
/// [`EndReason::Interrupted`] at the next update. The recorder comes back for the caller to
/// finish once the trial's own results are written.
/// `realtime`: paced to the wall clock (`run --foxglove`).
pub fn run_recorded(
    spec: &TrialSpec,
    recorder: Option<Recorder>,
    stop: Option<&AtomicBool>,
    realtime: bool,
) -> (TrialResult, Vec<Sample>, Option<Recorder>) {
    let started = Instant::now();
    let mut app = headless_app(spec, 10);
    if let Some(r) = recorder {
        app.insert_resource(super::Recording::new(r));
    }
    while app.world().resource::<TrialState>().end.is_none() {
        if stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
            app.world_mut().resource_mut::<TrialState>().end = Some(EndReason::Interrupted);
            super::record_end(app.world_mut());
            break;
        }
        app.update();
        if realtime {
            // Never ahead of the wall clock (behind it, as fast as it can).
            let t = app.world().resource::<TrialState>().sim_time;
            let ahead = t - started.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(Duration::from_secs_f64(ahead));
            }
        }
    }
    let r = result(&app, started.elapsed().as_secs_f64());
    let samples = std::mem::take(&mut app.world_mut().resource_mut::<TrialState>().samples);
    let recorder = app
        .world_mut()
        .remove_resource::<super::Recording>()
        .map(|r| r.recorder);
    (r, samples, recorder)
}
