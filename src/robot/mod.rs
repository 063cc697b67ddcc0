//! The real robot over a Dynamixel bus: [`drive`] runs the control loop of every world
//! ([`ControlLoop`]: the same gait and controller as the sim, seeing the same servo units),
//! [`mirror`] only reads. Torque is switched off on every servo at the end of a drive,
//! whatever ends it: done, Ctrl-C, a lost servo, a timeout streak, an overload, an error or a
//! panic ([`chain::ServoChain`]'s `Drop`).
//!
//! By responsibility: [`chain`] (the servos on the bus), [`report`] (how it went, the typed
//! end), [`log`] (the CSV log), [`args`] (ID lists, watchdog), [`pose`] (the body placed
//! from joint angles); terminal keys are `teleop::terminal`, beside the gamepad.

pub mod args;
pub mod bench_record;
pub mod chain;
pub mod log;
pub mod pose;
pub mod report;

pub use args::{ArgError, parse_ids, watchdog_units};
pub use chain::{ServoChain, min_cycle_bytes};
pub use report::{DriveEnd, HardwareError, MissedReadings, Report};

use crate::clock::{RobotClock, WallClock, wait_for};
use crate::control::{Applied, ControlLoop, JointTrace, Mode};
use crate::dynamixel::client::{Bus, BusError, Port};
use crate::gait::{Direction, Gait};
use crate::scene::Scene;
use crate::servo::{Present, units};
use crate::state::record::{BusRecord, Recorder, SharedRecorder};
use crate::state::{LiveTx, PoseSource, Sample, Snapshot, rack_pipes};
use crate::teleop::Action;
use log::CycleLog;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Consecutive cycles without a reading from one servo that stop a drive (a servo that
/// misses a reading now and then, answering in between, is not lost).
pub const TIMEOUT_STREAK: u32 = 5;

/// Why a drive or mirror could not run, or stopped on an error.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The bus or a servo failed (the error names the servo or the port).
    #[error("{0}")]
    Bus(#[from] BusError),
    /// As many IDs as the scene's robot has joints are needed.
    #[error("{ids} servo IDs for a robot of {joints} joints (scene robot.n = {n})")]
    IdCount {
        /// IDs given.
        ids: usize,
        /// Joints of the scene's robot (2n).
        joints: usize,
        /// The scene's n.
        n: usize,
    },
    /// A servo did not take the operating mode it was switched to.
    #[error("servo {id}: operating mode is {got} after switching to {mode} (expected {expected})")]
    ModeNotTaken {
        /// The servo.
        id: u8,
        /// The mode register read back.
        got: u8,
        /// The controller switched to.
        mode: &'static str,
        /// The register value it needs.
        expected: u8,
    },
    /// Servos that answered the ping but gave no reading: nothing was commanded.
    #[error(
        "no reading from servo {} in {tries} sync reads: the drive did not start (nothing commanded)",
        ids.iter().map(u8::to_string).collect::<Vec<_>>().join(", ")
    )]
    NoReading {
        /// The servos.
        ids: Vec<u8>,
        /// Sync reads tried.
        tries: u32,
    },
    /// Fast Sync Read was asked of servos whose firmware lacks it.
    #[error(
        "--fast-read: a servo has firmware {firmware}; Fast Sync Read needs {} or later (nothing commanded)",
        chain::FAST_READ_FIRMWARE
    )]
    NoFastRead {
        /// The lowest firmware version on the bus.
        firmware: u8,
    },
    /// A bad argument (IDs, watchdog).
    #[error("{0}")]
    Arg(#[from] ArgError),
    /// The cycle log could not be written.
    #[error("{}: {source}", path.display())]
    Log {
        /// The log file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
}

/// What to drive.
#[derive(Debug, Clone)]
pub struct DriveSpec {
    /// The robot, the gait and the controller's parameters.
    pub scene: Scene,
    /// The controller to start with.
    pub mode: Mode,
    /// r for the hybrid controller (None: the scene's).
    pub r: Option<f64>,
    /// Up or down the rack.
    pub direction: Direction,
    /// Servo IDs in body order (joint 0, the pitch joint next to the head, first).
    pub ids: Vec<u8>,
    /// Stop after this long, s (None: until Ctrl-C).
    pub seconds: Option<f64>,
    /// Per-cycle CSV log (the columns of `pipesnake run --out`'s timeseries.csv).
    pub log: Option<PathBuf>,
    /// Read teleop keys from the terminal (when stdin is one).
    pub keyboard: bool,
    /// Read a gamepad (feature `gamepad`).
    pub gamepad: bool,
    /// Bus Watchdog, ms (0: off): the servos stop by themselves (hold their position) when
    /// no packet arrives for this long — a crashed, killed or unplugged controller.
    pub watchdog_ms: u32,
    /// Shuttle up and down the rack ([`crate::gait::Drive::shuttle`]): the direction turns
    /// at each end of the course by the gait's no-slip progress (`--shuttle`, the bus soak).
    pub shuttle: bool,
    /// Read the present state by Fast Sync Read (`--fast-read`; XH430 firmware 45 or later):
    /// one combined reply instead of one per servo.
    pub fast_read: bool,
    /// An MCAP recording of the drive (`--mcap`): every cycle, stamped with wall time.
    pub recorder: Option<SharedRecorder>,
}

/// Per servo: readings missed, whether one was ever made, and the current run of misses.
struct Readings {
    ids: Vec<u8>,
    missed: Vec<u64>,
    seen: Vec<bool>,
    streak: Vec<u32>,
    /// Readings a re-read recovered.
    reread: u64,
    /// Cycles whose Fast Sync Read reply did not come whole (read again by Sync Read).
    fast_fallbacks: u64,
}

impl Readings {
    fn new(ids: &[u8]) -> Self {
        Self {
            ids: ids.to_vec(),
            missed: vec![0; ids.len()],
            seen: vec![false; ids.len()],
            streak: vec![0; ids.len()],
            reread: 0,
            fast_fallbacks: 0,
        }
    }

    /// The errors of this cycle's servos that have now missed [`TIMEOUT_STREAK`] readings in
    /// a row (none: no servo is lost).
    fn lost(&self, sensed: &chain::Sensed) -> Option<Vec<String>> {
        let errors: Vec<String> = sensed
            .missing
            .iter()
            .zip(&sensed.errors)
            .filter(|(id, _)| {
                self.ids
                    .iter()
                    .position(|i| i == *id)
                    .is_some_and(|j| self.streak[j] >= TIMEOUT_STREAK)
            })
            .map(|(_, e)| e.clone())
            .collect();
        (!errors.is_empty()).then_some(errors)
    }

    fn note(&mut self, sensed: &chain::Sensed) {
        self.reread += sensed.reread.len() as u64;
        self.fast_fallbacks += sensed.fast_fallback as u64;
        for (j, id) in self.ids.iter().enumerate() {
            if sensed.missing.contains(id) {
                self.missed[j] += 1;
                self.streak[j] += 1;
            } else {
                self.seen[j] = true;
                self.streak[j] = 0;
            }
        }
    }

    fn unseen(&self) -> Vec<u8> {
        self.ids
            .iter()
            .zip(&self.seen)
            .filter(|(_, s)| !**s)
            .map(|(&id, _)| id)
            .collect()
    }

    fn report(&self) -> Vec<MissedReadings> {
        self.ids
            .iter()
            .zip(&self.missed)
            .filter(|(_, m)| **m > 0)
            .map(|(&id, &missed)| MissedReadings { id, missed })
            .collect()
    }
}

/// No command from a reading that was never made: sync reads, a period apart, until every
/// servo has answered one (up to [`TIMEOUT_STREAK`] tries; else the servos that never
/// answered are the error, and nothing has been commanded).
fn first_readings<P: Port>(
    chain: &mut ServoChain<'_, P>,
    present: &mut [Present],
    readings: &mut Readings,
    clock: &dyn RobotClock,
    period: Duration,
) -> Result<(), RobotError> {
    let mut next = clock.now();
    for tries in 1..=TIMEOUT_STREAK {
        readings.note(&chain.sense(present)?);
        if readings.unseen().is_empty() {
            return Ok(());
        }
        if tries < TIMEOUT_STREAK {
            wait_for(clock, &mut next, period);
        }
    }
    Err(RobotError::NoReading {
        ids: readings.unseen(),
        tries: TIMEOUT_STREAK,
    })
}

/// The viewer's snapshot is refreshed at most this often.
const PUBLISH_PERIOD: Duration = Duration::from_millis(33);

/// The operator's inputs of one cycle: terminal keys, a headless gamepad and the viewer.
struct Teleop {
    keys: crate::teleop::terminal::TerminalKeys,
    #[cfg(feature = "gamepad")]
    pads: Option<crate::teleop::gamepad::Pads>,
}

impl Teleop {
    fn new(keyboard: bool, _gamepad: bool) -> Self {
        Self {
            keys: crate::teleop::terminal::TerminalKeys::new(keyboard),
            #[cfg(feature = "gamepad")]
            pads: if _gamepad {
                match crate::teleop::gamepad::Pads::new() {
                    Ok(p) => {
                        let names = p.connected();
                        eprintln!(
                            "gamepads: {}",
                            if names.is_empty() {
                                "none connected yet (plug one in any time)".to_string()
                            } else {
                                names.join(", ")
                            }
                        );
                        Some(p)
                    }
                    Err(e) => {
                        eprintln!("note: {e}; keyboard only");
                        None
                    }
                }
            } else {
                None
            },
        }
    }

    /// The actions of this cycle, and whether the operator asked to stop.
    fn poll(&mut self, live: Option<&LiveTx>) -> (Vec<Action>, bool) {
        let (mut actions, quit) = self.keys.poll();
        #[cfg(feature = "gamepad")]
        if let Some(p) = self.pads.as_mut() {
            actions.extend(p.poll());
        }
        if let Some(l) = live {
            actions.extend(l.actions());
        }
        (actions, quit)
    }
}

/// The HUD's view of a drive or a mirror, with the body placed by `robot::pose`.
struct Publisher {
    est: pose::PoseEstimator,
    kt: f64,
    head_start_z: Option<f64>,
    /// +1 up, −1 down: the sign of travel.
    sign: f64,
    last: Option<Duration>,
}

impl Publisher {
    fn new(scene: &Scene, u_head_start: f64, sign: f64) -> Self {
        Self {
            est: pose::PoseEstimator::new(scene, u_head_start),
            kt: scene.servo.torque_constant_nm_per_a,
            head_start_z: None,
            sign,
            last: None,
        }
    }

    /// Whether a snapshot is due at `now` (at most one per [`PUBLISH_PERIOD`]).
    fn due(&mut self, now: Duration) -> bool {
        let due = self.last.is_none_or(|p| now >= p + PUBLISH_PERIOD);
        if due {
            self.last = Some(now);
        }
        due
    }

    /// The measured part of a snapshot: the estimated pose, time, rate, the motors' torques
    /// and alerts, travel.
    fn fill(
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

    fn publish(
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
    fn publish_drive(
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
    fn drive_snapshot(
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
fn drive_fields(snap: &mut Snapshot, core: &ControlLoop) {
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

/// Drives the robot on the wall clock: set-up, then the control loop at the scene's control
/// rate. With `live`, the viewer sees the robot (pose estimated from the joint angles) and
/// its teleop reaches the drive.
pub fn drive<P: Port>(
    bus: &mut Bus<P>,
    spec: &DriveSpec,
    stop: &AtomicBool,
    live: Option<&LiveTx>,
) -> Result<Report, RobotError> {
    drive_on(bus, spec, stop, live, &WallClock::new())
}

/// [`drive`] on `clock` (a test's [`crate::clock::ManualClock`] runs it without sleeping).
pub fn drive_on<P: Port>(
    bus: &mut Bus<P>,
    spec: &DriveSpec,
    stop: &AtomicBool,
    live: Option<&LiveTx>,
    clock: &dyn RobotClock,
) -> Result<Report, RobotError> {
    let n = spec.ids.len();
    if n != spec.scene.robot.joints() {
        return Err(RobotError::IdCount {
            ids: n,
            joints: spec.scene.robot.joints(),
            n: spec.scene.robot.n,
        });
    }
    let watchdog = watchdog_units(spec.watchdog_ms)?;
    let mut chain = ServoChain::check(bus, &spec.ids)?;
    let mut log = CycleLog::open(spec.log.as_deref(), n)?;
    let started = clock.now();
    let res = drive_loop(&mut chain, spec, watchdog, stop, live, &mut log, clock);
    let torque_off = chain.torque_off();
    let end = match &res {
        Ok(r) => r.end.to_string(),
        Err(e) => e.to_string(),
    };
    mark_ended(
        live,
        format!(
            "ended: {end}; {}",
            if torque_off {
                "torque off on every servo"
            } else {
                "TORQUE OFF NOT CONFIRMED: check the robot"
            }
        ),
    );
    record(spec.recorder.as_ref(), |r| {
        let t = (clock.now() - started).as_secs_f64();
        let clean = res.as_ref().is_ok_and(|r| r.end.is_clean());
        r.event(
            t,
            !clean || !torque_off,
            &format!(
                "drive end: {end}; {}",
                if torque_off {
                    "torque off on every servo"
                } else {
                    "TORQUE OFF NOT CONFIRMED"
                }
            ),
        );
    });
    let mut r = res?;
    r.torque_off_at_end = torque_off;
    Ok(r)
}

/// `f` on the recording, when there is one (a poisoned lock: a panic elsewhere already
/// ended the run; the recording is left as it is).
fn record(rec: Option<&SharedRecorder>, f: impl FnOnce(&mut Recorder)) {
    if let Some(mut r) = rec.and_then(|r| r.lock().ok()) {
        f(&mut r);
    }
}

/// One operator action on the robot, through the control loop of every world; a change of
/// controller that changes the operating mode switches the servos too. Returns what to tell
/// the operator.
fn apply_action<P: Port>(
    chain: &mut ServoChain<'_, P>,
    core: &mut ControlLoop,
    s: &Scene,
    a: Action,
    present: &[Present],
) -> Result<Option<String>, RobotError> {
    let applied = match core.apply(a) {
        // The robot's physics cannot pause: Pause stops (or restarts) the wave.
        Applied::Pause => core.apply(Action::ToggleWave),
        other => other,
    };
    let Applied::Mode { from, to } = applied else {
        return Ok(None);
    };
    Ok(Some(if to.operating_mode() != from.operating_mode() {
        let off = chain.switch_mode(s, to, present)?;
        format!(
            "controller {}: operating mode {} (torque off for {off} bytes: {:.1} ms at 1 Mbit/s)",
            to.name(),
            to.operating_mode().register(),
            off as f64 * 10.0 / 1e3
        )
    } else {
        format!("controller {}", to.name())
    }))
}

fn drive_loop<P: Port>(
    chain: &mut ServoChain<'_, P>,
    spec: &DriveSpec,
    watchdog: u8,
    stop: &AtomicBool,
    live: Option<&LiveTx>,
    log: &mut CycleLog,
    clock: &dyn RobotClock,
) -> Result<Report, RobotError> {
    let s = &spec.scene;
    let gait = Gait::new(s, spec.direction, 0.0, 0.0);
    let mut publisher = Publisher::new(s, gait.course.u_head_start, spec.direction.sign());
    let period = Duration::from_secs_f64(1.0 / s.controller.rate_hz);
    let mut present = vec![Present::default(); spec.ids.len()];
    let mut readings = Readings::new(&spec.ids);
    first_readings(chain, &mut present, &mut readings, clock, period)?;
    if spec.fast_read {
        chain
            .use_fast_read()
            .map_err(|firmware| RobotError::NoFastRead { firmware })?;
    }
    chain.set_up(s, spec.mode, gait.start_angles().as_slice(), watchdog)?;
    // The control loop of every world: gait, clock, drive, controller.
    let mut core = ControlLoop::new(s, spec.mode, spec.r, gait, spec.direction);
    core.asked.shuttle = spec.shuttle;
    // A powered robot follows what the operator asks at a bounded rate.
    core.ramp = Some(crate::control::control_loop::ROBOT_RAMP);
    let mut teleop = Teleop::new(spec.keyboard, spec.gamepad);
    let mut note = (String::new(), Duration::ZERO);
    let (mut failed, mut cycles) = (0u64, 0u64);
    let mut hw = Vec::new();
    let from = (chain.bus().stats.bytes_out, chain.bus().stats.bytes_in);
    let began = clock.now();
    let mut next = began;
    let mut rec_snap = start_snapshot(s, spec.direction, String::new());
    record(spec.recorder.as_ref(), |r| {
        r.event(
            0.0,
            false,
            &format!(
                "drive start: {} {} on {} servos{}",
                spec.mode.name(),
                spec.direction.name(),
                spec.ids.len(),
                if chain.fast_read() { ", fast read" } else { "" }
            ),
        )
    });
    // Each cycle's read latency and period, ms (at most a million of each: 2.8 h at 100 Hz).
    let (mut latency_ms, mut period_ms) = (Vec::new(), Vec::new());
    let mut last_start: Option<Duration> = None;
    let end = loop {
        let now = clock.now() - began;
        if stop.load(Ordering::SeqCst) {
            break DriveEnd::Interrupted;
        }
        if let Some(l) = last_start
            && period_ms.len() < 1_000_000
        {
            period_ms.push((now - l).as_secs_f64() * 1e3);
        }
        last_start = Some(now);
        if spec.seconds.is_some_and(|s| now.as_secs_f64() >= s) {
            break DriveEnd::Time;
        }
        // Teleop.
        let (actions, quit) = teleop.poll(live);
        if quit {
            // Also closes a viewer showing this drive.
            stop.store(true, Ordering::SeqCst);
            break DriveEnd::Interrupted;
        }
        for a in actions {
            if let Some(msg) = apply_action(chain, &mut core, s, a, &present)? {
                record(spec.recorder.as_ref(), |r| {
                    r.event(now.as_secs_f64(), false, &msg)
                });
                // (\r: the terminal may be in raw mode for the keys.)
                eprint!("{msg}\r\n");
                note = (msg, now);
            }
        }
        // A live view's settings (`--foxglove`), as the keys' actions.
        let mut settings = Vec::new();
        record(spec.recorder.as_ref(), |r| {
            settings = r.take_settings(now.as_secs_f64())
        });
        for setting in settings {
            core.set(setting);
            let msg = format!("operator (Foxglove): {}", setting.describe());
            record(spec.recorder.as_ref(), |r| {
                r.event(now.as_secs_f64(), false, &msg)
            });
            eprint!("{msg}\r\n");
            note = (msg, now);
        }
        // Sense (a servo that does not answer keeps its last reading, counted).
        let asked = clock.now();
        let sensed = chain.sense(&mut present);
        if latency_ms.len() < 1_000_000 {
            latency_ms.push((clock.now() - asked).as_secs_f64() * 1e3);
        }
        let sensed = match sensed {
            Ok(s) => s,
            Err(BusError::Port(e)) => {
                break DriveEnd::PortLost {
                    error: e.to_string(),
                };
            }
            Err(e) => return Err(e.into()),
        };
        readings.note(&sensed);
        failed += u64::from(!sensed.errors.is_empty());
        if let Some(errors) = readings.lost(&sensed) {
            break DriveEnd::LostServos { errors };
        }
        // A servo with a hardware error has switched its own torque off: stop the drive.
        hw = chain.hardware_errors(&sensed.alerts);
        if !hw.is_empty() {
            break DriveEnd::of_hardware(&hw);
        }
        // Control and act.
        let goals = core.cycle(&present);
        match chain.command(&goals) {
            Ok(()) => {}
            Err(BusError::Port(e)) => {
                break DriveEnd::PortLost {
                    error: e.to_string(),
                };
            }
            Err(e) => return Err(e.into()),
        }
        cycles += 1;
        let t = (clock.now() - began).as_secs_f64();
        log.row(&Sample {
            t,
            head: [f64::NAN; 3],
            joints: core.controller.trace().to_vec(),
        })?;
        if let Some(rec) = &spec.recorder {
            let rate_hz = cycles as f64 / t.max(1e-9);
            publisher.drive_snapshot(&mut rec_snap, &present, &core, t, rate_hz);
            let bus = bus_record(chain.bus(), from, cycles, failed, rate_hz);
            record(Some(rec), |r| {
                r.snapshot(&rec_snap);
                r.bus(t, bus);
            });
        }
        if let Some(l) = live.filter(|_| publisher.due(clock.now())) {
            let note_text =
                if clock.now() - began < note.1 + Duration::from_secs(4) && !note.0.is_empty() {
                    note.0.clone()
                } else {
                    String::new()
                };
            let stats = &chain.bus().stats;
            let detail = format!(
                "{} cycles, {} failed   bus {:.0} bytes/cycle",
                cycles,
                failed,
                (stats.bytes_out - from.0 + stats.bytes_in - from.1) as f64 / cycles as f64
            );
            let rate_hz = cycles as f64 / t.max(1e-9);
            publisher.publish_drive(l, &present, &core, t, rate_hz, detail, note_text);
        }
        wait_for(clock, &mut next, period);
    };
    let stats = &chain.bus().stats;
    let traffic = (stats.bytes_out - from.0, stats.bytes_in - from.1);
    let mut report = Report::new(
        end,
        cycles,
        (clock.now() - began).as_secs_f64(),
        1.0 / core.dt(),
        failed,
        hw,
        traffic,
        if chain.fast_read() {
            chain::min_cycle_bytes_fast(spec.ids.len())
        } else {
            min_cycle_bytes(spec.ids.len())
        },
    );
    report.read_latency_ms = report::Percentiles::of(&latency_ms);
    report.period_ms = report::Percentiles::of(&period_ms);
    let mut bus = crate::dynamixel::timing::BusParams::of(&s.bus);
    bus.return_delay_s = 0.0;
    bus.read = if chain.fast_read() {
        crate::scene::ReadKind::FastSyncRead
    } else {
        crate::scene::ReadKind::SyncRead
    };
    bus.write = crate::scene::WriteKind::SyncWrite;
    report.bus_limit_ms = crate::dynamixel::timing::cycle(&bus, spec.ids.len()).busy_s * 1e3;
    report.missed_readings = readings.report();
    report.reread_readings = readings.reread;
    report.fast_read = chain.fast_read();
    report.fast_read_fallbacks = readings.fast_fallbacks;
    Ok(report)
}

/// What to mirror.
#[derive(Debug, Clone)]
pub struct MirrorSpec {
    /// The robot's and the rack's geometry (the 3D pose), the torque constant (the log).
    pub scene: Scene,
    /// Servo IDs in body order.
    pub ids: Vec<u8>,
    /// Reads per second, Hz.
    pub rate_hz: f64,
    /// Where the robot was placed: the pose starts tracking where a trial in this direction
    /// starts.
    pub start: Direction,
    /// Stop after this long, s (None: until Ctrl-C).
    pub seconds: Option<f64>,
    /// Per-read CSV log.
    pub log: Option<PathBuf>,
    /// An MCAP recording of the readings (`--mcap`), stamped with wall time.
    pub recorder: Option<SharedRecorder>,
}

/// Tells a viewer that the driver has stopped, and how.
fn mark_ended(live: Option<&LiveTx>, status: String) {
    if let Some(l) = live {
        l.update(|s| {
            s.ended = true;
            s.status = status;
        });
    }
}

/// Reads the robot without commanding it (torque untouched) and logs its state, on the wall
/// clock. With `live`, the viewer shows it (pose estimated from the joint angles); `each`
/// sees every reading.
pub fn mirror<P: Port>(
    bus: &mut Bus<P>,
    spec: &MirrorSpec,
    stop: &AtomicBool,
    live: Option<&LiveTx>,
    each: impl FnMut(&[Present]),
) -> Result<Report, RobotError> {
    mirror_on(bus, spec, stop, live, each, &WallClock::new())
}

/// [`mirror`] on `clock`.
pub fn mirror_on<P: Port>(
    bus: &mut Bus<P>,
    spec: &MirrorSpec,
    stop: &AtomicBool,
    live: Option<&LiveTx>,
    mut each: impl FnMut(&[Present]),
    clock: &dyn RobotClock,
) -> Result<Report, RobotError> {
    let res = mirror_loop(bus, spec, stop, live, &mut each, clock);
    let end = match &res {
        Ok(r) => r.end.to_string(),
        Err(e) => e.to_string(),
    };
    mark_ended(live, format!("ended: {end}"));
    res
}

fn mirror_loop<P: Port>(
    bus: &mut Bus<P>,
    spec: &MirrorSpec,
    stop: &AtomicBool,
    live: Option<&LiveTx>,
    each: &mut impl FnMut(&[Present]),
    clock: &dyn RobotClock,
) -> Result<Report, RobotError> {
    let MirrorSpec {
        scene,
        ids,
        rate_hz,
        start,
        seconds,
        log,
        recorder,
    } = spec;
    let (rate_hz, start, seconds) = (*rate_hz, *start, *seconds);
    let mut chain = ServoChain::check(bus, ids)?;
    let kt = scene.servo.torque_constant_nm_per_a;
    let mut file = CycleLog::open(log.as_deref(), ids.len())?;
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut present = vec![Present::default(); ids.len()];
    let mut readings = Readings::new(ids);
    first_readings(&mut chain, &mut present, &mut readings, clock, period)?;
    let (mut failed, mut cycles) = (0u64, 0u64);
    let mut publisher = Publisher::new(scene, crate::gait::course(scene, start).u_head_start, 1.0);
    let mut last_alerts = Vec::new();
    let from = (chain.bus().stats.bytes_out, chain.bus().stats.bytes_in);
    let began = clock.now();
    let mut next = began;
    let mut rec_snap = start_snapshot(scene, start, String::new());
    record(recorder.as_ref(), |r| {
        r.event(
            0.0,
            false,
            &format!(
                "mirror start: {} servos, read only, {rate_hz} Hz",
                ids.len()
            ),
        )
    });
    let end = loop {
        if stop.load(Ordering::SeqCst) {
            break DriveEnd::Interrupted;
        }
        if seconds.is_some_and(|s| (clock.now() - began).as_secs_f64() >= s) {
            break DriveEnd::Time;
        }
        let sensed = chain.sense(&mut present)?;
        readings.note(&sensed);
        failed += u64::from(!sensed.errors.is_empty());
        if let Some(errors) = readings.lost(&sensed) {
            break DriveEnd::LostServos { errors };
        }
        last_alerts = sensed.alerts;
        cycles += 1;
        each(&present);
        let joints: Vec<_> = present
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
            .collect();
        let t = (clock.now() - began).as_secs_f64();
        if let Some(rec) = recorder {
            let rate = cycles as f64 / t.max(1e-9);
            publisher.fill(&mut rec_snap, &present, None, t, rate);
            rec_snap.joints = joints.clone();
            rec_snap.status = "mirroring".into();
            let bus = bus_record(chain.bus(), from, cycles, failed, rate);
            record(Some(rec), |r| {
                r.snapshot(&rec_snap);
                r.bus(t, bus);
            });
        }
        if let Some(l) = live.filter(|_| publisher.due(clock.now())) {
            let trace = joints.clone();
            let detail = format!("{cycles} reads, {failed} failed   torque untouched (read only)");
            publisher.publish(l, &present, None, t, cycles as f64 / t.max(1e-9), |snap| {
                snap.joints = trace;
                snap.status = "mirroring".into();
                snap.detail = detail;
            });
        }
        file.row(&Sample {
            t,
            head: [f64::NAN; 3],
            joints,
        })?;
        wait_for(clock, &mut next, period);
    };
    let stats = &chain.bus().stats;
    let traffic = (stats.bytes_out - from.0, stats.bytes_in - from.1);
    // What the servos alerting at the end report (read only: nothing is cleared).
    let hw = chain.hardware_errors(&last_alerts);
    let mut report = Report::new(
        end,
        cycles,
        (clock.now() - began).as_secs_f64(),
        rate_hz,
        failed,
        hw,
        traffic,
        chain::min_read_bytes(ids.len()),
    );
    report.missed_readings = readings.report();
    report.reread_readings = readings.reread;
    record(recorder.as_ref(), |r| {
        let t = (clock.now() - began).as_secs_f64();
        r.event(
            t,
            !report.end.is_clean(),
            &format!("mirror end: {}", report.end),
        );
    });
    Ok(report)
}

/// The bus's counters since `from` (bytes out, in), for a recording.
fn bus_record<P: Port>(
    bus: &Bus<P>,
    from: (u64, u64),
    cycles: u64,
    failed: u64,
    rate_hz: f64,
) -> BusRecord {
    BusRecord {
        cycles,
        failed_cycles: failed,
        bytes_out: bus.stats.bytes_out - from.0,
        bytes_in: bus.stats.bytes_in - from.1,
        rate_hz,
    }
}

/// What the viewer shows before the first reading: the body in the course's start pose.
pub fn start_snapshot(scene: &Scene, direction: Direction, source: String) -> Snapshot {
    let gait = Gait::new(scene, direction, 0.0, 0.0);
    let angles: Vec<f64> = gait.start_angles().iter().copied().collect();
    let e = pose::PoseEstimator::new(scene, gait.course.u_head_start).estimate(&angles, None);
    let mut s = Snapshot::new(source, rack_pipes(scene), e.links);
    s.pose = PoseSource::Estimated { rms_m: e.rms_m };
    s.course_travel_m = gait.course.travel_m;
    s.status = "connecting".into();
    s
}

/// The FTDI USB-serial latency timer of `port` (USB2Dynamixel and U2D2 are FTDI chips), read
/// from sysfs under `sys` (`/sys` on Linux): a warning when it is above 1 ms. The driver's
/// default is 16 ms, so the 24 status replies of a sync read trickle in 16 ms apart and a
/// 100 Hz loop cannot keep up. `None` when the port is not a USB serial port or all is well.
pub fn latency_warning(port: &std::path::Path, sys: &std::path::Path) -> Option<String> {
    let dev = std::fs::canonicalize(port).ok()?;
    let name = dev.file_name()?.to_str()?;
    let file = sys
        .join("bus/usb-serial/devices")
        .join(name)
        .join("latency_timer");
    let ms: u32 = std::fs::read_to_string(&file).ok()?.trim().parse().ok()?;
    (ms > 1).then(|| {
        format!(
            "warning: {} has a USB latency timer of {ms} ms; a sync read of many servos waits that long per burst. \
             Set it to 1 ms: echo 1 | sudo tee {}",
            port.display(),
            file.display()
        )
    })
}

#[cfg(test)]
mod tests;
