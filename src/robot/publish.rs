//! What a drive or a mirror publishes to the viewer and the recording: a snapshot every
//! `PUBLISH_PERIOD` (`Publisher`), the drive's fields in it.

use crate::control::{ControlLoop, JointTrace};
use crate::gait::Direction;
use crate::robot::pose;
use crate::scene::Scene;
use crate::servo::{Present, units};
use crate::state::record::{BusRecord, SharedRecorder};
use crate::state::{LiveTx, PoseSource, Snapshot};
use std::time::Duration;

/// The viewer's snapshot is refreshed at most this often.
pub(super) const PUBLISH_PERIOD: Duration = Duration::from_millis(33);

/// The HUD's view of a drive or a mirror, with the body placed by `robot::pose`.
pub(super) struct Publisher {
    est: pose::PoseEstimator,
    kt: f64,
    head_start_z: Option<f64>,
    /// +1 up, −1 down: the sign of travel.
    sign: f64,
    last: Option<Duration>,
}

impl Publisher {
    pub(super) fn new(scene: &Scene, u_head_start: f64, sign: f64) -> Self {
        Self {
            est: pose::PoseEstimator::new(scene, u_head_start),
            kt: scene.servo.torque_constant_nm_per_a,
            head_start_z: None,
            sign,
            last: None,
        }
    }

    /// Whether a snapshot is due at `now` (at most one per [`PUBLISH_PERIOD`]).
    pub(super) fn due(&mut self, now: Duration) -> bool {
        let due = self.last.is_none_or(|p| now >= p + PUBLISH_PERIOD);
        if due {
            self.last = Some(now);
        }
        due
    }

    /// The measured part of a snapshot: the estimated pose, time, rate, the motors' torques
    /// and alerts, travel.
    pub(super) fn fill(
        &mut self,
        s: &mut Snapshot,
        present: &[Present],
        prior: Option<f64>,
        t: f64,
        rate_hz: f64,
    ) {
        let angles: Vec<f64> = present
            .iter()
            .map(|p| units::pulses_to_rad(p.position))
            .collect();
        let e = self.est.estimate(&angles, prior);
        let z0 = *self.head_start_z.get_or_insert(e.head[2]);
        s.measured = true;
        s.links = e.links;
        s.pose = PoseSource::Estimated { rms_m: e.rms_m };
        s.t = t;
        s.rate_hz = rate_hz;
        s.torques = present
            .iter()
            .map(|p| units::current_units_to_torque(p.current, self.kt))
            .collect();
        s.alerts = present.iter().map(|p| p.hardware_error != 0).collect();
        s.travel_m = (e.head[2] - z0) * self.sign;
    }

    pub(super) fn publish(
        &mut self,
        live: &LiveTx,
        present: &[Present],
        prior: Option<f64>,
        t: f64,
        rate_hz: f64,
        update: impl FnOnce(&mut Snapshot),
    ) {
        live.update(|s| {
            self.fill(s, present, prior, t, rate_hz);
            update(s);
        });
    }

    /// The drive's snapshot: the control loop's trace, controller, drive and speeds.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn publish_drive(
        &mut self,
        live: &LiveTx,
        present: &[Present],
        core: &ControlLoop,
        t: f64,
        rate_hz: f64,
        detail: String,
        note: String,
    ) {
        let prior = Some(core.gait.nominal_u_head(&core.clock));
        self.publish(live, present, prior, t, rate_hz, |snap| {
            drive_fields(snap, core);
            snap.detail = detail;
            snap.note = note;
        });
    }

    /// The drive's snapshot, for a recording.
    pub(super) fn drive_snapshot(
        &mut self,
        s: &mut Snapshot,
        present: &[Present],
        core: &ControlLoop,
        t: f64,
        rate_hz: f64,
    ) {
        let prior = Some(core.gait.nominal_u_head(&core.clock));
        self.fill(s, present, prior, t, rate_hz);
        drive_fields(s, core);
    }
}

/// What the control loop adds to a snapshot: its trace, controller, drive and speeds.
pub(super) fn drive_fields(snap: &mut Snapshot, core: &ControlLoop) {
    let wave_t = (core.clock.t - core.gait.settle_s()).max(0.0);
    let drive = core.drive;
    snap.joints = core.controller.trace().to_vec();
    snap.controller = Some((core.controller.mode(), core.controller.r()));
    snap.drive = Some(drive);
    snap.status = if drive.running {
        "running".into()
    } else {
        "wave stopped".into()
    };
    snap.velocity_mps = if wave_t > 0.0 {
        snap.travel_m / wave_t
    } else {
        0.0
    };
    snap.noslip_mps = core.gait.noslip_velocity_mps() * drive.speed;
}

/// What a read-only side (a mirror's readings, a replay's) knows of each joint: what the
/// servo reports, SI; no controller (NaN).
pub(super) fn read_traces(present: &[Present], kt: f64) -> Vec<JointTrace> {
    present
        .iter()
        .map(|p| JointTrace {
            actual_angle: units::pulses_to_rad(p.position),
            input_torque: units::current_units_to_torque(p.current, kt),
            nominal_angle: f64::NAN,
            goal_angle: f64::NAN,
            nominal_torque: f64::NAN,
            goal_torque: f64::NAN,
            velocity: units::units_to_radps(p.velocity),
            external_torque: f64::NAN,
        })
        .collect()
}

/// Where a read-only side's readings go: every one to the recording (with the bus's
/// counters where there is a bus), the viewer's snapshot when one is due.
pub(super) struct ReadOnlyOut {
    publisher: Publisher,
    snap: Snapshot,
    kt: f64,
    status: &'static str,
    recorder: Option<SharedRecorder>,
}

impl ReadOnlyOut {
    pub(super) fn new(
        scene: &Scene,
        start: Direction,
        status: &'static str,
        recorder: Option<SharedRecorder>,
    ) -> Self {
        Self {
            publisher: Publisher::new(scene, crate::gait::course(scene, start).u_head_start, 1.0),
            snap: super::start_snapshot(scene, start, String::new()),
            kt: scene.servo.torque_constant_nm_per_a,
            status,
            recorder,
        }
    }

    /// One reading at `t` (s), `rate_hz` so far: to the recording and (`live`: the viewer,
    /// the clock's now) the viewer, `detail` its HUD line. Returns its joint traces.
    pub(super) fn reading(
        &mut self,
        present: &[Present],
        t: f64,
        rate_hz: f64,
        bus: Option<BusRecord>,
        live: Option<(&LiveTx, Duration)>,
        detail: impl FnOnce() -> String,
    ) -> Vec<JointTrace> {
        let joints = read_traces(present, self.kt);
        if let Some(rec) = &self.recorder {
            self.publisher
                .fill(&mut self.snap, present, None, t, rate_hz);
            self.snap.joints = joints.clone();
            self.snap.status = self.status.into();
            let snap = &self.snap;
            super::record(Some(rec), |r| {
                r.snapshot(snap);
                if let Some(b) = bus {
                    r.bus(t, b);
                }
            });
        }
        if let Some((l, _)) = live.filter(|(_, now)| self.publisher.due(*now)) {
            let (trace, status) = (joints.clone(), self.status);
            self.publisher
                .publish(l, present, None, t, rate_hz, |snap| {
                    snap.joints = trace;
                    snap.status = status.into();
                    snap.detail = detail();
                });
        }
        joints
    }
}
