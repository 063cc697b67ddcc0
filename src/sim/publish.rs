//! What a simulated trial publishes: its MCAP recording (the recorder's systems: each
//! control sample, the trial's start and end, the operator's live settings) and the
//! viewer's snapshot of it.

use crate::control::JointTrace;
use crate::sim::trial::EndReason;
use crate::sim::world::SimWorld;
use crate::sim::{Brain, Physics, Servos, TrialState, trial};
use bevy::prelude::*;

/// An MCAP recording of the trial ([`crate::state::record`]), when one is made.
#[derive(Resource)]
pub struct Recording {
    /// The recording.
    pub recorder: crate::state::record::Recorder,
    started: bool,
    ended: bool,
    created: std::time::Instant,
}

impl Recording {
    /// Records the trial into `recorder`.
    pub fn new(recorder: crate::state::record::Recorder) -> Self {
        Self {
            recorder,
            started: false,
            ended: false,
            created: std::time::Instant::now(),
        }
    }

    /// The trial's end event (once), a warning unless it reached the end.
    fn end(&mut self, t: f64, end: &EndReason) {
        if !self.ended {
            self.ended = true;
            let text = format!("trial end at {t:.3} s: {end}");
            self.recorder.event(t, *end != EndReason::ReachedEnd, &text);
        }
    }
}

/// Whether this step is a sample of the control rate: a control cycle, or every control
/// period when the servos are driven over a bus.
pub(super) fn control_sample(w: &SimWorld, brain: &Brain, state: &TrialState) -> bool {
    if state.spec.external {
        !state.held && w.steps().is_multiple_of(brain.steps_per_control as u64)
    } else {
        brain.cycled
    }
}

/// 6. The recording: the trial's snapshot at every control sample (the rows of the time
///    series), its start and its end.
pub fn record(
    physics: Res<Physics>,
    servos: Res<Servos>,
    brain: Res<Brain>,
    state: Res<TrialState>,
    mut rec: ResMut<Recording>,
) {
    if rec.ended || state.paused {
        return;
    }
    let began = std::time::Instant::now();
    let t = state.sim_time;
    if !rec.started {
        rec.started = true;
        let text = trial_start_text(&state);
        rec.recorder.event(t, false, &text);
    }
    if control_sample(&physics.0, &brain, &state) {
        let snap = snapshot("sim", &physics.0, &brain, &servos, &state);
        rec.recorder.snapshot(&snap);
    }
    if let Some(end) = &state.end {
        rec.end(t, end);
    }
    rec.recorder.count_time(began.elapsed());
}

fn trial_start_text(state: &TrialState) -> String {
    let s = &state.spec;
    format!(
        "trial start: {} {} seed {}{}",
        s.mode.name(),
        s.direction.name(),
        s.seed,
        if s.external {
            " (servos driven over the bus)"
        } else {
            ""
        }
    )
}

/// How a recording ended: its summary (None: no file, a live view only) or why it failed.
pub type Finished =
    Result<Option<crate::state::record::RecordSummary>, crate::state::record::RecordError>;

/// Where [`finish_recording_on_exit`] leaves the recording's outcome for the command that
/// ran the app (whose `App::run` gives the world away).
#[derive(Resource, Clone, Default)]
pub struct RecordOutcome(pub std::sync::Arc<std::sync::Mutex<Option<Finished>>>);

/// On the frame the app exits (the viewer closed, Ctrl-C), ends the trial's recording with
/// its result attached and leaves the outcome in [`RecordOutcome`] (`view --mcap`).
pub fn finish_recording_on_exit(world: &mut World) {
    let exiting = world
        .get_resource::<Messages<AppExit>>()
        .is_some_and(|m| !m.is_empty());
    if !exiting {
        return;
    }
    let Some(rec) = world.remove_resource::<Recording>() else {
        return;
    };
    let result = trial::result_of(world, rec.created.elapsed().as_secs_f64());
    let json = serde_json::to_string_pretty(&result).ok();
    let out = rec.recorder.finish(json.as_deref());
    if let Some(slot) = world.get_resource::<RecordOutcome>()
        && let Ok(mut s) = slot.0.lock()
    {
        *s = Some(out);
    }
}

/// Logs the end of a trial that was ended from outside the schedule (an interrupt).
pub fn record_end(world: &mut World) {
    let Some(end) = world.resource::<TrialState>().end.clone() else {
        return;
    };
    let t = world.resource::<TrialState>().sim_time;
    if let Some(mut rec) = world.get_resource_mut::<Recording>() {
        rec.end(t, &end);
    }
}

/// 2a. A live view's settings (`--foxglove`: a client set r, the wave speed or the
///     direction) into the control loop, as the viewer's keys reach it, each one an event.
pub fn live_settings(mut rec: ResMut<Recording>, mut brain: ResMut<Brain>, state: Res<TrialState>) {
    for setting in rec.recorder.take_settings(state.sim_time) {
        brain.core.set(setting);
        let text = format!("operator (Foxglove): {}", setting.describe());
        rec.recorder.event(state.sim_time, false, &text);
    }
}

/// What the viewer shows of a simulated trial (`source` names it in the HUD). When the
/// servos are driven over a bus, the joints' goals are the goal registers the client wrote.
pub fn snapshot(
    source: &str,
    physics: &SimWorld,
    brain: &Brain,
    servos: &Servos,
    state: &TrialState,
) -> crate::state::Snapshot {
    use crate::servo::units;
    let mut s = crate::state::Snapshot::new(source, physics.pipes().to_vec(), physics.link_poses());
    s.t = state.sim_time;
    s.measured = true;
    s.joints = if state.spec.external {
        let kt = brain.controller.torque_constant();
        servos
            .units
            .iter()
            .zip(&servos.state)
            .zip(&servos.present)
            .map(|((u, &(theta, _)), p)| {
                let g = u.goal();
                JointTrace {
                    nominal_angle: f64::NAN,
                    goal_angle: units::pulses_to_rad(g.position),
                    actual_angle: theta,
                    nominal_torque: f64::NAN,
                    goal_torque: units::current_units_to_torque(g.current, kt),
                    input_torque: units::current_units_to_torque(p.current, kt),
                    velocity: units::units_to_radps(p.velocity),
                    external_torque: f64::NAN,
                }
            })
            .collect()
    } else {
        brain.controller.trace().to_vec()
    };
    s.torques = servos.units.iter().map(|u| u.torque_nm()).collect();
    s.alerts = servos.units.iter().map(|u| u.alert()).collect();
    s.contacts = physics.contacts();
    if !state.spec.external {
        s.controller = Some((brain.controller.mode(), brain.controller.r()));
        s.drive = Some(brain.drive);
    }
    s.status = match &state.end {
        Some(e) => format!("ended: {}", trial::end_words(&e.name(), &e.to_string())),
        None if state.held => "held in the start pose (torque off)".into(),
        None if !state.spec.external && !brain.drive.running => "wave stopped".into(),
        None => "running".into(),
    };
    s.ended = state.end.is_some();
    s.travel_m = state.travel_m;
    s.course_travel_m = state.course_travel_m;
    let wave_t = state.wave_time(brain.gait.settle_s());
    s.velocity_mps = if wave_t > 0.0 {
        state.travel_m / wave_t
    } else {
        0.0
    };
    s.noslip_mps = brain.gait.noslip_velocity_mps()
        * if state.spec.external {
            1.0
        } else {
            brain.drive.speed
        };
    s.detail = format!(
        "seed {}   motors in overload: {}",
        state.spec.seed,
        s.alerts.iter().filter(|&&a| a).count()
    );
    s
}

/// [`snapshot`] of the trial in `world`.
pub fn snapshot_of(world: &World, source: &str) -> crate::state::Snapshot {
    snapshot(
        source,
        &world.resource::<Physics>().0,
        world.resource::<Brain>(),
        world.resource::<Servos>(),
        world.resource::<TrialState>(),
    )
}
