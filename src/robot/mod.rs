//! The real robot over a Dynamixel bus: `drive` runs the same gait and controller as the
//! sim (they see the same servo units), `mirror` only reads. Torque is switched off on every
//! servo at the end of a drive, whatever ends it: done, Ctrl-C, a lost servo, a timeout
//! streak, an overload, an error or a panic.

pub mod pose;

use crate::control::{Applied, ControlLoop, Mode};
use crate::dynamixel::client::{Bus, BusError, Port};
use crate::dynamixel::table;
use crate::gait::{Direction, Gait};
use crate::scene::Scene;
use crate::servo::{Present, units};
use crate::state::{Sample, live, rack_pipes};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Consecutive failed cycles that stop a drive.
pub const TIMEOUT_STREAK: u32 = 5;

/// Why a drive could not run or stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("{0}")]
    Bus(#[from] BusError),
    #[error("{0}")]
    Setup(String),
    #[error("{path}: {reason}")]
    Log { path: String, reason: String },
}

/// What to drive.
#[derive(Debug, Clone)]
pub struct DriveSpec {
    pub scene: Scene,
    pub mode: Mode,
    pub r: Option<f64>,
    pub direction: Direction,
    /// Servo IDs in body order (joint 0, the pitch joint next to the head, first).
    pub ids: Vec<u8>,
    /// Stop after this long, s (None: until Ctrl-C).
    pub seconds: Option<f64>,
    /// Per-cycle CSV log (the columns of `pipesnake run --out`'s timeseries.csv).
    pub log: Option<PathBuf>,
    /// Read teleop keys from the terminal (when stdin is one).
    pub keyboard: bool,
    /// Read gamepads directly (feature `gamepad`; off when the viewer reads them).
    pub gamepad: bool,
    /// Bus Watchdog, ms (0: off): the servos stop by themselves (hold their position) when
    /// no packet arrives for this long — a crashed, killed or unplugged controller.
    pub watchdog_ms: u32,
}

/// The Bus Watchdog register for `ms` (20 ms units, rounded up; 0 = off), or why not.
pub fn watchdog_units(ms: u32) -> Result<u8, String> {
    match ms {
        0 => Ok(0),
        20..=2540 => Ok(ms.div_ceil(20) as u8),
        _ => Err(format!(
            "--watchdog-ms {ms}: 0 (off) or 20 to 2540 ms (the XH430's 20 ms units, 1 to 127)"
        )),
    }
}

/// Keyboard teleop in the terminal, with the viewer's keys (`teleop::BINDINGS`); the robot
/// obeys the actions of [`crate::teleop::robot_action`], q, Esc and Ctrl-C stop it. Raw mode
/// is on while the drive runs and restored when this is dropped, however the drive ends.
struct TerminalKeys {
    on: bool,
}

impl TerminalKeys {
    fn new(enable: bool) -> Self {
        use std::io::IsTerminal;
        let on = enable
            && std::io::stdin().is_terminal()
            && crossterm::terminal::enable_raw_mode().is_ok();
        Self { on }
    }

    /// The actions pressed since the last call; `true` when the operator asked to stop
    /// (q, Esc or Ctrl-C, which raw mode delivers as a key).
    fn poll(&mut self) -> (Vec<crate::teleop::Action>, bool) {
        use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
        let mut actions = Vec::new();
        if !self.on {
            return (actions, false);
        }
        while event::poll(Duration::ZERO).unwrap_or(false) {
            let Ok(Event::Key(k)) = event::read() else {
                continue;
            };
            if k.kind != KeyEventKind::Press {
                continue;
            }
            use crate::teleop::Key;
            let key = match k.code {
                KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => {
                    return (actions, true);
                }
                KeyCode::Char('q') | KeyCode::Esc => return (actions, true),
                KeyCode::Char(' ') => Key::Space,
                KeyCode::Up => Key::ArrowUp,
                KeyCode::Down => Key::ArrowDown,
                KeyCode::Char('=') | KeyCode::Char('+') => Key::Plus,
                KeyCode::Char('-') => Key::Minus,
                KeyCode::Char(']') => Key::BracketRight,
                KeyCode::Char('[') => Key::BracketLeft,
                KeyCode::F(12) => Key::F12,
                KeyCode::Char(c) if c.is_ascii_alphabetic() => Key::Letter(c.to_ascii_uppercase()),
                _ => continue,
            };
            let Some(a) = crate::teleop::key_action(key) else {
                continue;
            };
            actions.push(a);
        }
        (actions, false)
    }
}

impl Drop for TerminalKeys {
    fn drop(&mut self) {
        if self.on {
            let _ = crossterm::terminal::disable_raw_mode();
        }
    }
}

/// How a drive or mirror went.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Report {
    pub end: String,
    pub cycles: u64,
    pub seconds: f64,
    pub rate_hz: f64,
    /// The rate asked for (the scene's control rate, or the mirror's --rate), Hz.
    pub target_hz: f64,
    pub failed_cycles: u64,
    pub overloaded: Vec<u8>,
    /// Servos that reported a hardware error (Alert bit, then Hardware Error Status), with
    /// its bits in words.
    pub hardware_errors: Vec<HardwareError>,
    pub bytes_out_per_cycle: f64,
    pub bytes_in_per_cycle: f64,
    /// The fewest bytes the instructions of one cycle can take (no stuffing, no echo).
    pub min_bytes_per_cycle: f64,
    /// Wire time of one cycle's bytes at 1 and 4 Mbit/s (10 bits per byte), ms.
    pub wire_ms_1mbps: f64,
    pub wire_ms_4mbps: f64,
    pub torque_off_at_end: bool,
}

/// One servo's hardware error.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HardwareError {
    pub id: u8,
    pub status: u8,
    pub what: String,
}

/// Reads Hardware Error Status of the servos whose status carried the Alert bit.
fn hardware_errors<P: Port>(bus: &mut Bus<P>, alerts: &[u8]) -> Vec<HardwareError> {
    alerts
        .iter()
        .filter_map(|&id| {
            let status = bus
                .read(id, table::HARDWARE_ERROR_STATUS.addr, 1)
                .map(|r| r.data[0])
                .ok()?;
            (status != 0).then(|| HardwareError {
                id,
                status,
                what: table::describe_hardware_error(status),
            })
        })
        .collect()
}

impl Report {
    /// A warning when the loop ran measurably slower than asked (over a run long enough to
    /// tell): the gait and the controller assume the asked rate, so a slow bus slows the wave
    /// and distorts the admittance dynamics.
    pub fn rate_warning(&self) -> Option<String> {
        (self.seconds > 1.0 && self.rate_hz < 0.95 * self.target_hz).then(|| {
            format!(
                "warning: the loop ran at {:.1} Hz, below the {:.0} Hz asked for ({:.2} ms of wire time per cycle at 1 Mbit/s): \
                 use a faster baud rate (4 Mbit/s: {:.2} ms) or a lower controller.rate_hz",
                self.rate_hz, self.target_hz, self.wire_ms_1mbps, self.wire_ms_4mbps
            )
        })
    }
}

/// Bytes of the present-state sync read (current, velocity, position: 126..136).
const READ_ADDR: u16 = table::PRESENT_CURRENT.addr;
const READ_LEN: u16 = 10;

fn decode(data: &[u8]) -> (i32, i32, i32) {
    let c = i16::from_le_bytes([data[0], data[1]]) as i32;
    let v = i32::from_le_bytes([data[2], data[3], data[4], data[5]]);
    let p = i32::from_le_bytes([data[6], data[7], data[8], data[9]]);
    (c, v, p)
}

/// The fewest bytes of one control cycle for `n` servos: sync write goal current (2 bytes),
/// sync write goal position (4 bytes), sync read of 10 bytes and its `n` status replies.
pub fn min_cycle_bytes(n: usize) -> usize {
    // Header 4, ID 1, LEN 2, instruction 1, address and length 4, CRC 2: 14 bytes.
    let sync_write = |len: usize| 14 + n * (1 + len);
    let sync_read = 14 + n;
    // Header 4, ID 1, LEN 2, instruction 1, error 1, data, CRC 2.
    let status = 11 + READ_LEN as usize;
    sync_write(2) + sync_write(4) + sync_read + n * status
}

/// One sync read of present current, velocity and position into `present` (a servo that did
/// not answer keeps its last values). Returns the errors, and the IDs whose status carried the
/// Alert bit.
fn sense<P: Port>(
    bus: &mut Bus<P>,
    ids: &[u8],
    present: &mut [Present],
) -> Result<(Vec<String>, Vec<u8>), BusError> {
    let mut errors = Vec::new();
    let mut alerts = Vec::new();
    for (j, r) in bus
        .sync_read(READ_ADDR, READ_LEN, ids)?
        .into_iter()
        .enumerate()
    {
        match r {
            Ok(rep) => {
                let (c, v, p) = decode(&rep.data);
                present[j] = Present {
                    position: p,
                    velocity: v,
                    current: c,
                    hardware_error: if rep.alert { 0x80 } else { 0 },
                };
                if rep.alert {
                    alerts.push(ids[j]);
                }
            }
            Err(e) => errors.push(e.to_string()),
        }
    }
    Ok((errors, alerts))
}

/// Sleeps until the next period starts (without trying to catch up when late).
fn wait_for(next: &mut Instant, period: Duration) {
    *next += period;
    let now = Instant::now();
    if *next > now {
        std::thread::sleep(*next - now);
    } else {
        *next = now;
    }
}

/// Appends one row to a cycle log.
fn log_row(
    file: &mut Option<std::fs::File>,
    path: &Option<PathBuf>,
    sample: Sample,
) -> Result<(), RobotError> {
    let Some(f) = file.as_mut() else {
        return Ok(());
    };
    f.write_all(sample.csv_row().as_bytes())
        .map_err(|e| RobotError::Log {
            path: path
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string()),
            reason: e.to_string(),
        })
}

/// Traffic since `from`, and the report.
#[allow(clippy::too_many_arguments)]
fn report(
    end: String,
    cycles: u64,
    target_hz: f64,
    began: Instant,
    failed: u64,
    hw: Vec<HardwareError>,
    traffic: (u64, u64),
    min_bytes: usize,
    torque_off_at_end: bool,
) -> Report {
    let seconds = began.elapsed().as_secs_f64();
    let per = |b: u64| {
        if cycles > 0 {
            b as f64 / cycles as f64
        } else {
            0.0
        }
    };
    let (bo, bi) = (per(traffic.0), per(traffic.1));
    Report {
        end,
        cycles,
        seconds,
        rate_hz: cycles as f64 / seconds.max(1e-9),
        target_hz,
        failed_cycles: failed,
        overloaded: hw
            .iter()
            .filter(|e| e.status & crate::servo::HW_ERROR_OVERLOAD != 0)
            .map(|e| e.id)
            .collect(),
        hardware_errors: hw,
        bytes_out_per_cycle: bo,
        bytes_in_per_cycle: bi,
        min_bytes_per_cycle: min_bytes as f64,
        wire_ms_1mbps: (bo + bi) * 10.0 / 1e6 * 1e3,
        wire_ms_4mbps: (bo + bi) * 10.0 / 4e6 * 1e3,
        torque_off_at_end,
    }
}

/// Switches torque off on every servo when dropped.
struct TorqueGuard<'a, P: Port> {
    bus: &'a mut Bus<P>,
    ids: Vec<u8>,
    off: bool,
}

impl<P: Port> TorqueGuard<'_, P> {
    fn torque_off(&mut self) -> bool {
        let data: Vec<(u8, Vec<u8>)> = self.ids.iter().map(|&id| (id, vec![0])).collect();
        let sync = self
            .bus
            .sync_write(table::TORQUE_ENABLE.addr, 1, &data)
            .is_ok();
        // And the Bus Watchdog off (it only watches with torque on; 0 also clears an error).
        let _ = self.bus.sync_write(table::BUS_WATCHDOG.addr, 1, &data);
        // Confirm servo by servo; a sync write has no reply.
        let mut all = sync;
        for &id in &self.ids {
            all &= self.bus.write(id, table::TORQUE_ENABLE.addr, &[0]).is_ok();
        }
        self.off = true;
        all
    }
}

impl<P: Port> Drop for TorqueGuard<'_, P> {
    fn drop(&mut self) {
        if !self.off {
            self.torque_off();
        }
    }
}

/// Pings every ID and checks the model.
pub fn check_chain<P: Port>(bus: &mut Bus<P>, ids: &[u8]) -> Result<(), RobotError> {
    for &id in ids {
        // A servo just powered (or a bus just opened) may miss the first ping.
        let mut info = bus.ping(id);
        for _ in 0..2 {
            if info.is_ok() {
                break;
            }
            info = bus.ping(id);
        }
        let info = info?;
        if info.model != table::MODEL_XH430_W350 {
            return Err(BusError::Model {
                id,
                model: info.model,
                expected: table::MODEL_XH430_W350,
            }
            .into());
        }
    }
    Ok(())
}

fn open_log(path: &Option<PathBuf>, joints: usize) -> Result<Option<std::fs::File>, RobotError> {
    let Some(p) = path else { return Ok(None) };
    let err = |e: std::io::Error| RobotError::Log {
        path: p.display().to_string(),
        reason: e.to_string(),
    };
    let mut f = std::fs::File::create(p).map_err(err)?;
    f.write_all(Sample::csv_header(joints).as_bytes())
        .map_err(err)?;
    Ok(Some(f))
}

/// Position P and D gain registers for a controller mode (position mode: the factory gains
/// of mode 3; the others: the scene's servo gains).
fn gain_registers(s: &Scene, mode: Mode) -> ([u8; 2], [u8; 2]) {
    let (kp, kd) = match mode {
        Mode::Position => (
            s.servo.position_mode_kp_nm_per_rad,
            s.servo.position_mode_kd_nms_per_rad,
        ),
        _ => (s.servo.kp_nm_per_rad, s.servo.kd_nms_per_rad),
    };
    (
        units::kp_si_to_register(kp, s.robot.tau_max_nm).to_le_bytes(),
        units::kd_si_to_register(kd, s.robot.tau_max_nm).to_le_bytes(),
    )
}

fn same_for_all(ids: &[u8], data: &[u8]) -> Vec<(u8, Vec<u8>)> {
    ids.iter().map(|&id| (id, data.to_vec())).collect()
}

/// Changes the servos' operating mode mid-drive, as the XH430 allows it only with torque
/// off: torque off, mode and gains, goal position = present position, torque on, then a
/// sync read confirms the mode. Sync writes only, so torque is off only for the bytes between
/// the torque-off and torque-on packets (for 24 servos 430 bytes: 4.3 ms at 1 Mbit/s, in
/// which the body sags about 0.1 mm). Returns those bytes.
fn switch_operating_mode<P: Port>(
    bus: &mut Bus<P>,
    ids: &[u8],
    s: &Scene,
    mode: Mode,
    present: &[Present],
) -> Result<u64, RobotError> {
    let (kp, kd) = gain_registers(s, mode);
    bus.sync_write(table::TORQUE_ENABLE.addr, 1, &same_for_all(ids, &[0]))?;
    let off_from = bus.stats.bytes_out;
    bus.sync_write(
        table::OPERATING_MODE.addr,
        1,
        &same_for_all(ids, &[mode.operating_mode().register()]),
    )?;
    bus.sync_write(table::POSITION_P_GAIN.addr, 2, &same_for_all(ids, &kp))?;
    bus.sync_write(table::POSITION_D_GAIN.addr, 2, &same_for_all(ids, &kd))?;
    let hold: Vec<(u8, Vec<u8>)> = ids
        .iter()
        .zip(present)
        .map(|(&id, p)| (id, p.position.to_le_bytes().to_vec()))
        .collect();
    bus.sync_write(table::GOAL_POSITION.addr, 4, &hold)?;
    bus.sync_write(table::TORQUE_ENABLE.addr, 1, &same_for_all(ids, &[1]))?;
    let off = bus.stats.bytes_out - off_from;
    for (j, r) in bus
        .sync_read(table::OPERATING_MODE.addr, 1, ids)?
        .into_iter()
        .enumerate()
    {
        let got = r.map_err(RobotError::Bus)?.data[0];
        if got != mode.operating_mode().register() {
            return Err(RobotError::Setup(format!(
                "servo {}: operating mode is {got} after switching to {} (expected {})",
                ids[j],
                mode.name(),
                mode.operating_mode().register()
            )));
        }
    }
    Ok(off)
}

/// The viewer's snapshot is refreshed at most this often.
const PUBLISH_PERIOD: Duration = Duration::from_millis(33);

/// The operator's inputs of one cycle: terminal keys, a headless gamepad and the viewer.
struct Teleop {
    keys: TerminalKeys,
    #[cfg(feature = "gamepad")]
    pads: Option<crate::teleop::gamepad::Pads>,
}

impl Teleop {
    fn new(keyboard: bool, _gamepad: bool) -> Self {
        Self {
            keys: TerminalKeys::new(keyboard),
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
    fn poll(&mut self, live: Option<&live::LiveTx>) -> (Vec<crate::teleop::Action>, bool) {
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
#[allow(clippy::too_many_arguments)]
fn publish(
    live: &live::LiveTx,
    est: &mut pose::PoseEstimator,
    present: &[Present],
    prior: Option<f64>,
    kt: f64,
    t: f64,
    rate_hz: f64,
    head_start_z: &mut Option<f64>,
    sign: f64,
    update: impl FnOnce(&mut live::Snapshot),
) {
    let angles: Vec<f64> = present
        .iter()
        .map(|p| units::pulses_to_rad(p.position))
        .collect();
    let e = est.estimate(&angles, prior);
    let z0 = *head_start_z.get_or_insert(e.head[2]);
    live.update(|s| {
        s.measured = true;
        s.links = e.links;
        s.pose = live::PoseSource::Estimated { rms_m: e.rms_m };
        s.t = t;
        s.rate_hz = rate_hz;
        s.torques = present
            .iter()
            .map(|p| units::current_units_to_torque(p.current, kt))
            .collect();
        s.alerts = present.iter().map(|p| p.hardware_error != 0).collect();
        s.travel_m = (e.head[2] - z0) * sign;
        update(s);
    });
}

/// Drives the robot: set-up, then the controller at the scene's control rate. With `live`,
/// the viewer sees the robot (pose estimated from the joint angles) and its teleop reaches
/// the drive.
pub fn drive<P: Port>(
    bus: &mut Bus<P>,
    spec: &DriveSpec,
    stop: &AtomicBool,
    live: Option<&live::LiveTx>,
) -> Result<Report, RobotError> {
    let n = spec.ids.len();
    if n != spec.scene.robot.joints() {
        return Err(RobotError::Setup(format!(
            "{} servo IDs for a robot of {} joints (scene robot.n = {})",
            n,
            spec.scene.robot.joints(),
            spec.scene.robot.n
        )));
    }
    check_chain(bus, &spec.ids)?;
    let mut log = open_log(&spec.log, n)?;
    let mut guard = TorqueGuard {
        bus,
        ids: spec.ids.clone(),
        off: false,
    };
    let bus = &mut *guard.bus;
    let res = drive_loop(bus, spec, stop, live, &mut log);
    let torque_off = guard.torque_off();
    let end = match &res {
        Ok(r) => r.end.clone(),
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
    let mut r = res?;
    r.torque_off_at_end = torque_off;
    Ok(r)
}

fn drive_loop<P: Port>(
    bus: &mut Bus<P>,
    spec: &DriveSpec,
    stop: &AtomicBool,
    live: Option<&live::LiveTx>,
    log: &mut Option<std::fs::File>,
) -> Result<Report, RobotError> {
    let n = spec.ids.len();
    // Set-up with torque off: no return delay, the operating mode, the gains.
    bus.sync_write(table::TORQUE_ENABLE.addr, 1, &same_for_all(&spec.ids, &[0]))?;
    let s = &spec.scene;
    let (kp_reg, kd_reg) = gain_registers(s, spec.mode);
    for &id in &spec.ids {
        bus.write(id, table::RETURN_DELAY_TIME.addr, &[0])?;
        bus.write(
            id,
            table::OPERATING_MODE.addr,
            &[spec.mode.operating_mode().register()],
        )?;
        bus.write(id, table::POSITION_P_GAIN.addr, &kp_reg)?;
        bus.write(id, table::POSITION_D_GAIN.addr, &kd_reg)?;
    }

    let gait = Gait::new(s, spec.direction, 0.0, 0.0);
    let course_start = gait.course.u_head_start;
    let start = gait.start_angles().clone();
    // The control loop of every world (`ControlLoop`): gait, clock, drive, controller.
    let mut core = ControlLoop::new(s, spec.mode, spec.r, gait, spec.direction);
    let kt = s.servo.torque_constant_nm_per_a;
    let limit = units::torque_to_current_units(s.robot.tau_max_nm, kt);
    let pos: Vec<(u8, Vec<u8>)> = spec
        .ids
        .iter()
        .enumerate()
        .map(|(j, &id)| (id, units::rad_to_pulses(start[j]).to_le_bytes().to_vec()))
        .collect();
    bus.sync_write(
        table::GOAL_CURRENT.addr,
        2,
        &same_for_all(&spec.ids, &(limit as i16).to_le_bytes()),
    )?;
    bus.sync_write(table::GOAL_POSITION.addr, 4, &pos)?;
    let wd = watchdog_units(spec.watchdog_ms).map_err(RobotError::Setup)?;
    bus.sync_write(table::BUS_WATCHDOG.addr, 1, &same_for_all(&spec.ids, &[wd]))?;
    bus.sync_write(table::TORQUE_ENABLE.addr, 1, &same_for_all(&spec.ids, &[1]))?;

    let dt = core.dt();
    let period = Duration::from_secs_f64(dt);
    let mut teleop = Teleop::new(spec.keyboard, spec.gamepad);
    let mut est = pose::PoseEstimator::new(s, course_start);
    let mut head_start_z = None;
    let mut last_pub: Option<Instant> = None;
    let mut note = (String::new(), Instant::now());
    let mut present = vec![Present::default(); n];
    let (mut streak, mut failed, mut cycles) = (0, 0u64, 0u64);
    let mut hw = Vec::new();
    let from = (bus.stats.bytes_out, bus.stats.bytes_in);
    let began = Instant::now();
    let mut next = began;
    let end = loop {
        if stop.load(Ordering::SeqCst) {
            break "interrupted".to_string();
        }
        if spec
            .seconds
            .is_some_and(|s| began.elapsed().as_secs_f64() >= s)
        {
            break "time".to_string();
        }
        // Teleop.
        let (actions, quit) = teleop.poll(live);
        if quit {
            // Also closes a viewer showing this drive.
            stop.store(true, Ordering::SeqCst);
            break "interrupted".to_string();
        }
        for a in actions {
            let applied = match core.apply(a) {
                // The robot's physics cannot pause: Pause stops (or restarts) the wave.
                Applied::Pause => core.apply(crate::teleop::Action::ToggleWave),
                other => other,
            };
            if let Applied::Mode { from, to } = applied {
                let msg = if to.operating_mode() != from.operating_mode() {
                    let off = switch_operating_mode(bus, &spec.ids, s, to, &present)?;
                    format!(
                        "controller {}: operating mode {} (torque off for {off} bytes: {:.1} ms at 1 Mbit/s)",
                        to.name(),
                        to.operating_mode().register(),
                        off as f64 * 10.0 / 1e3
                    )
                } else {
                    format!("controller {}", to.name())
                };
                // (\r: the terminal may be in raw mode for the keys.)
                eprint!("{msg}\r\n");
                note = (msg, Instant::now());
            }
        }
        // Sense.
        let (errors, alerts) = sense(bus, &spec.ids, &mut present)?;
        if errors.is_empty() {
            streak = 0;
        } else {
            streak += 1;
            failed += 1;
            if streak >= TIMEOUT_STREAK {
                break format!(
                    "lost servos for {TIMEOUT_STREAK} cycles: {}",
                    errors.join("; ")
                );
            }
        }
        // A servo with a hardware error has switched its own torque off: stop the drive.
        hw = hardware_errors(bus, &alerts);
        if !hw.is_empty() {
            break if hw
                .iter()
                .all(|e| e.status == crate::servo::HW_ERROR_OVERLOAD)
            {
                let ids: Vec<String> = hw.iter().map(|e| e.id.to_string()).collect();
                format!("overload (servo {})", ids.join(", "))
            } else {
                format!(
                    "hardware error ({})",
                    hw.iter()
                        .map(|e| format!("servo {}: {}", e.id, e.what))
                        .collect::<Vec<_>>()
                        .join("; ")
                )
            };
        }
        // Control.
        let goals = core.cycle(&present);
        // Act.
        let cur: Vec<(u8, Vec<u8>)> = spec
            .ids
            .iter()
            .zip(&goals)
            .map(|(&id, g)| (id, (g.current as i16).to_le_bytes().to_vec()))
            .collect();
        let pos: Vec<(u8, Vec<u8>)> = spec
            .ids
            .iter()
            .zip(&goals)
            .map(|(&id, g)| (id, g.position.to_le_bytes().to_vec()))
            .collect();
        bus.sync_write(table::GOAL_CURRENT.addr, 2, &cur)?;
        bus.sync_write(table::GOAL_POSITION.addr, 4, &pos)?;
        cycles += 1;
        let t = began.elapsed().as_secs_f64();
        let sample = Sample {
            t,
            head: [f64::NAN; 3],
            joints: core.controller.trace().to_vec(),
        };
        log_row(log, &spec.log, sample)?;
        if let Some(l) = live.filter(|_| last_pub.is_none_or(|p| p.elapsed() >= PUBLISH_PERIOD)) {
            last_pub = Some(Instant::now());
            let wave_t = (core.clock.t - core.gait.settle_s()).max(0.0);
            let trace = core.controller.trace().to_vec();
            let (mode, r) = (core.controller.mode(), core.controller.r());
            let drive = core.drive;
            let noslip = core.gait.noslip_velocity_mps() * drive.speed;
            let note_text = if note.1.elapsed() < Duration::from_secs(4) {
                note.0.clone()
            } else {
                String::new()
            };
            let detail = format!(
                "{} cycles, {} failed   bus {:.0} bytes/cycle",
                cycles,
                failed,
                (bus.stats.bytes_out - from.0 + bus.stats.bytes_in - from.1) as f64 / cycles as f64
            );
            publish(
                l,
                &mut est,
                &present,
                Some(core.gait.nominal_u_head(&core.clock)),
                kt,
                t,
                cycles as f64 / t.max(1e-9),
                &mut head_start_z,
                spec.direction.sign(),
                |snap| {
                    snap.joints = trace;
                    snap.controller = Some((mode, r));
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
                    snap.noslip_mps = noslip;
                    snap.detail = detail;
                    snap.note = note_text;
                },
            );
        }
        wait_for(&mut next, period);
    };
    let traffic = (bus.stats.bytes_out - from.0, bus.stats.bytes_in - from.1);
    Ok(report(
        end,
        cycles,
        1.0 / dt,
        began,
        failed,
        hw,
        traffic,
        min_cycle_bytes(n),
        false,
    ))
}

/// What to mirror.
#[derive(Debug, Clone)]
pub struct MirrorSpec {
    /// The robot's and the rack's geometry (the 3D pose), the torque constant (the log).
    pub scene: Scene,
    pub ids: Vec<u8>,
    pub rate_hz: f64,
    /// Where the robot was placed: the pose starts tracking where a trial in this direction
    /// starts.
    pub start: Direction,
    pub seconds: Option<f64>,
    pub log: Option<PathBuf>,
}

/// Tells a viewer that the driver has stopped, and how.
fn mark_ended(live: Option<&live::LiveTx>, status: String) {
    if let Some(l) = live {
        l.update(|s| {
            s.ended = true;
            s.status = status;
        });
    }
}

/// Reads the robot without commanding it (torque untouched) and logs its state. With
/// `live`, the viewer shows it (pose estimated from the joint angles); `each` sees every
/// reading.
pub fn mirror<P: Port>(
    bus: &mut Bus<P>,
    spec: &MirrorSpec,
    stop: &AtomicBool,
    live: Option<&live::LiveTx>,
    mut each: impl FnMut(&[Present]),
) -> Result<Report, RobotError> {
    let res = mirror_loop(bus, spec, stop, live, &mut each);
    let end = match &res {
        Ok(r) => r.end.clone(),
        Err(e) => e.to_string(),
    };
    mark_ended(live, format!("ended: {end}"));
    res
}

fn mirror_loop<P: Port>(
    bus: &mut Bus<P>,
    spec: &MirrorSpec,
    stop: &AtomicBool,
    live: Option<&live::LiveTx>,
    each: &mut impl FnMut(&[Present]),
) -> Result<Report, RobotError> {
    let MirrorSpec {
        scene,
        ids,
        rate_hz,
        start,
        seconds,
        log,
    } = spec;
    let (rate_hz, start, seconds) = (*rate_hz, *start, *seconds);
    check_chain(bus, ids)?;
    let kt = scene.servo.torque_constant_nm_per_a;
    let mut file = open_log(log, ids.len())?;
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let mut present = vec![Present::default(); ids.len()];
    let (mut streak, mut failed, mut cycles) = (0, 0u64, 0u64);
    let mut est = pose::PoseEstimator::new(scene, crate::gait::course(scene, start).u_head_start);
    let mut last_alerts = Vec::new();
    let mut head_start_z = None;
    let mut last_pub: Option<Instant> = None;
    let from = (bus.stats.bytes_out, bus.stats.bytes_in);
    let began = Instant::now();
    let mut next = began;
    let end = loop {
        if stop.load(Ordering::SeqCst) {
            break "interrupted".to_string();
        }
        if seconds.is_some_and(|s| began.elapsed().as_secs_f64() >= s) {
            break "time".to_string();
        }
        let (errors, alerts) = sense(bus, ids, &mut present)?;
        last_alerts = alerts;
        streak = if errors.is_empty() { 0 } else { streak + 1 };
        failed += u64::from(!errors.is_empty());
        if streak >= TIMEOUT_STREAK {
            break format!(
                "lost servos for {TIMEOUT_STREAK} cycles: {}",
                errors.join("; ")
            );
        }
        cycles += 1;
        each(&present);
        let joints: Vec<_> = present
            .iter()
            .map(|p| crate::control::JointTrace {
                actual_angle: units::pulses_to_rad(p.position),
                input_torque: units::current_units_to_torque(p.current, kt),
                nominal_angle: f64::NAN,
                goal_angle: f64::NAN,
                nominal_torque: f64::NAN,
                goal_torque: f64::NAN,
            })
            .collect();
        let t = began.elapsed().as_secs_f64();
        if let Some(l) = live.filter(|_| last_pub.is_none_or(|p| p.elapsed() >= PUBLISH_PERIOD)) {
            last_pub = Some(Instant::now());
            let trace = joints.clone();
            let detail = format!("{cycles} reads, {failed} failed   torque untouched (read only)");
            publish(
                l,
                &mut est,
                &present,
                None,
                kt,
                t,
                cycles as f64 / t.max(1e-9),
                &mut head_start_z,
                1.0,
                |snap| {
                    snap.joints = trace;
                    snap.status = "mirroring".into();
                    snap.detail = detail;
                },
            );
        }
        log_row(
            &mut file,
            log,
            Sample {
                t,
                head: [f64::NAN; 3],
                joints,
            },
        )?;
        wait_for(&mut next, period);
    };
    let traffic = (bus.stats.bytes_out - from.0, bus.stats.bytes_in - from.1);
    let min = 14 + ids.len() + ids.len() * (11 + READ_LEN as usize);
    // What the servos alerting at the end report (read only: nothing is cleared).
    let hw = hardware_errors(bus, &last_alerts);
    Ok(report(
        end, cycles, rate_hz, began, failed, hw, traffic, min, false,
    ))
}

/// What the viewer shows before the first reading: the body in the course's start pose.
pub fn start_snapshot(scene: &Scene, direction: Direction, source: String) -> live::Snapshot {
    let gait = Gait::new(scene, direction, 0.0, 0.0);
    let angles: Vec<f64> = gait.start_angles().iter().copied().collect();
    let e = pose::PoseEstimator::new(scene, gait.course.u_head_start).estimate(&angles, None);
    let mut s = live::Snapshot::new(source, rack_pipes(scene), e.links);
    s.pose = live::PoseSource::Estimated { rms_m: e.rms_m };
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

/// Parses an ID list: `1-24`, `1,2,5-8`.
pub fn parse_ids(s: &str) -> Result<Vec<u8>, String> {
    let mut ids = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        let a: u8 = a
            .trim()
            .parse()
            .map_err(|_| format!("--ids {s}: `{part}` is not an ID or range"))?;
        let b: u8 = b
            .trim()
            .parse()
            .map_err(|_| format!("--ids {s}: `{part}` is not an ID or range"))?;
        if a > b || b > 252 {
            return Err(format!(
                "--ids {s}: `{part}`: IDs are 0 to 252, low to high"
            ));
        }
        ids.extend(a..=b);
    }
    let mut sorted = ids.clone();
    sorted.sort();
    sorted.dedup();
    if sorted.len() != ids.len() {
        return Err(format!("--ids {s}: an ID appears twice"));
    }
    if ids.is_empty() {
        return Err(format!("--ids {s}: no IDs"));
    }
    Ok(ids)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamixel::client::Loopback;
    use crate::dynamixel::device::VirtualChain;
    use crate::servo::Xh430;

    fn bus(n: usize) -> Bus<Loopback> {
        let scene = Scene::paper();
        let ids: Vec<u8> = (1..=n as u8).collect();
        Bus::new(
            Loopback::new(
                VirtualChain::new(&ids, 4.8),
                (0..n).map(|_| Xh430::new(scene.xh430_params())).collect(),
            ),
            Duration::from_millis(5),
        )
    }

    #[test]
    fn the_usb_latency_timer_is_checked() {
        let dir = std::env::temp_dir().join(format!("pipesnake-sys-{}", std::process::id()));
        let dev = dir.join("dev");
        let sysfs = dir.join("sys");
        let timer = sysfs.join("bus/usb-serial/devices/ttyUSB7");
        std::fs::create_dir_all(&dev).unwrap();
        std::fs::create_dir_all(&timer).unwrap();
        let port = dev.join("ttyUSB7");
        std::fs::write(&port, "").unwrap();
        std::fs::write(timer.join("latency_timer"), "16\n").unwrap();
        // Through a by-id style link, too.
        let link = dev.join("usb-FTDI_USB2Dynamixel");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&port, &link).unwrap();
        let w = latency_warning(&link, &sysfs).unwrap();
        assert!(w.contains("16 ms") && w.contains("echo 1"), "{w}");
        std::fs::write(timer.join("latency_timer"), "1\n").unwrap();
        assert_eq!(latency_warning(&link, &sysfs), None);
        // Not a USB serial port (a pty, a missing path): nothing to say.
        assert_eq!(latency_warning(&dir.join("nope"), &sysfs), None);
        assert_eq!(latency_warning(&dev, &sysfs), None);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The paper's robot, hybrid, upwards, on IDs 1..=n for `seconds`.
    fn spec(n: u8, seconds: f64) -> DriveSpec {
        DriveSpec {
            scene: Scene::paper(),
            mode: Mode::Hybrid,
            r: None,
            direction: Direction::Up,
            ids: (1..=n).collect(),
            seconds: Some(seconds),
            log: None,
            keyboard: false,
            gamepad: false,
            watchdog_ms: 100,
        }
    }

    #[test]
    fn ids() {
        assert_eq!(parse_ids("1-3,7").unwrap(), vec![1, 2, 3, 7]);
        assert!(
            parse_ids("3-1").is_err()
                && parse_ids("1,1").is_err()
                && parse_ids("x").is_err()
                && parse_ids("").is_err()
                && parse_ids("250-260").is_err()
        );
    }

    #[test]
    fn drive_sets_up_runs_and_ends_with_torque_off() {
        let mut b = bus(24);
        let spec = spec(24, 0.2);
        let stop = AtomicBool::new(false);
        let rep = drive(&mut b, &spec, &stop, None).unwrap();
        assert_eq!(rep.end, "time");
        assert!(rep.cycles >= 10, "{rep:?}");
        assert!(rep.torque_off_at_end);
        for u in &b.port_ref().units {
            assert!(!u.torque_enabled());
            assert_eq!(u.mode(), crate::servo::OperatingMode::CurrentBasedPosition);
        }
        assert_eq!(rep.failed_cycles, 0);
        // At the asked rate: no warning; a loop 20 % slow over a long run gets one.
        assert_eq!(rep.target_hz, 100.0);
        assert_eq!(rep.rate_warning(), None, "{rep:?}");
        let slow = Report {
            seconds: 10.0,
            rate_hz: 80.0,
            ..rep.clone()
        };
        let w = slow.rate_warning().unwrap();
        assert!(w.contains("80.0 Hz") && w.contains("4 Mbit/s"), "{w}");
        // What we sent per cycle is the minimum for these instructions (nothing stuffed).
        assert!(
            (rep.bytes_out_per_cycle + rep.bytes_in_per_cycle - rep.min_bytes_per_cycle).abs()
                <= 8.0,
            "{rep:?}"
        );
    }

    #[test]
    fn the_viewer_sees_the_drive_and_its_mode_change_reaches_the_servos() {
        use crate::teleop::Action;
        let mut b = bus(24);
        let scene = Scene::paper();
        let spec = spec(24, 0.8);
        let (tx, rx) = live::channel(start_snapshot(&scene, Direction::Up, "test".into()));
        let stop = AtomicBool::new(false);
        let rep = std::thread::scope(|sc| {
            let (b, spec, stop) = (&mut b, &spec, &stop);
            let h = sc.spawn(move || drive(b, spec, stop, Some(&tx)).unwrap());
            std::thread::sleep(Duration::from_millis(300));
            let mid = rx.latest().unwrap();
            assert_eq!(mid.controller.map(|c| c.0), Some(Mode::Hybrid));
            assert_eq!(mid.links.len(), scene.robot.links());
            // (The loopback servos do not move: a straight body, fitted as well as it can be.)
            assert!(matches!(mid.pose, live::PoseSource::Estimated { rms_m } if rms_m.is_finite()));
            assert!(mid.rate_hz > 50.0 && !mid.ended, "{mid:?}");
            // Hybrid → position: operating mode 5 → 3, torque back on.
            rx.send(Action::CycleMode);
            std::thread::sleep(Duration::from_millis(200));
            let after = rx.latest().unwrap();
            assert_eq!(after.controller.map(|c| c.0), Some(Mode::Position));
            assert!(after.note.contains("operating mode 3"), "{}", after.note);
            h.join().unwrap()
        });
        assert_eq!(rep.end, "time");
        assert!(rep.torque_off_at_end && rep.failed_cycles == 0);
        for u in &b.port_ref().units {
            assert_eq!(u.mode(), crate::servo::OperatingMode::Position);
            assert!(!u.torque_enabled());
        }
        let last = rx.latest().unwrap();
        assert!(
            last.ended && last.status.contains("torque off on every servo"),
            "{}",
            last.status
        );
    }

    #[test]
    fn wrong_model_or_missing_servo_refuses_to_start() {
        let mut b = bus(23);
        let spec = spec(24, 0.1);
        let e = drive(&mut b, &spec, &AtomicBool::new(false), None).unwrap_err();
        assert!(e.to_string().starts_with("servo 24:"), "{e}");
        let spec = DriveSpec {
            ids: (1..=23).collect(),
            ..spec
        };
        assert!(
            drive(&mut b, &spec, &AtomicBool::new(false), None)
                .unwrap_err()
                .to_string()
                .contains("23 servo IDs")
        );
    }

    #[test]
    fn a_panic_mid_drive_still_turns_torque_off() {
        let mut b = bus(2);
        b.write(1, 64, &[1]).unwrap();
        b.write(2, 64, &[1]).unwrap();
        let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let _g = TorqueGuard {
                bus: &mut b,
                ids: vec![1, 2],
                off: false,
            };
            panic!("controller bug");
        }));
        assert!(res.is_err());
        assert!(b.port_ref().units.iter().all(|u| !u.torque_enabled()));
    }
}
