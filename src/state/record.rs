//! MCAP recordings (`--mcap FILE`): one file per run, trial or drive, that Foxglove, its fork
//! Lichtblick or Rerun open as they are, written with the Foxglove SDK's MCAP writer.
//!
//! What a [`Recorder`] writes (all at the control rate unless said):
//!
//! | topic | schema (encoding) | what |
//! |---|---|---|
//! | `/joint_states` | `pipesnake.JointState` (JSON) | per joint: name, position, velocity, effort — what the servos report, SI (the fields of ROS's `sensor_msgs/JointState`) |
//! | `/controller` | `pipesnake.Controller` (JSON) | controller and r; per joint the nominal, goal and actual angle, nominal, goal and input torque, the external torque of Eq. 6 (Figures 7–10) |
//! | `/tf` | `foxglove.FrameTransforms` (protobuf) | `world` → `link00` … `linkNN` (the URDF's link names) (sim: the physics; robot: the estimated pose) |
//! | `/scene` | `foxglove.SceneUpdate` (protobuf) | once: the pipes in `world`, each link's capsule in its own frame |
//! | `/contacts` | `pipesnake.Contacts` (JSON) | link–pipe contacts: point, normal, force (sim) |
//! | `/motors` | `pipesnake.Motors` (JSON) | per servo: the torque it applies and whether it reports a hardware error |
//! | `/bus` | `pipesnake.Bus` (JSON) | cycles, failed cycles, bytes out and in, rate (robot, mirror) |
//! | `/events` | `foxglove.Log` (protobuf) | start, operator actions, the end and its reason |
//!
//! Metadata record `pipesnake` (program version, command, seed, controller, direction, which
//! clock stamps the messages); attachments `scene.ron` (the scene as run) and, at the end,
//! `result.json` where there is one.
//!
//! The same channels can be served live (`--foxglove`, a [`LiveView`] on the recorder's
//! context: the `foxglove-live` feature's WebSocket server), with or without a file.
//!
//! The file is written as `FILE.part` and renamed to `FILE` when it is finished, so a `FILE`
//! that exists is a whole recording; an interrupted run (Ctrl-C) finishes it as a clean end
//! does. A write that fails mid-run (a full disk, a removed drive) stops the recording, removes
//! the part file and is reported by [`Recorder::finish`]; the run itself goes on, so its own
//! CSV and JSON results are never lost to it.

use super::{Contact, LinkPose, Pipe, PoseSource, Snapshot};
use crate::control::Mode;
use crate::gait::Drive;
use crate::scene::Scene;
use crate::scene::urdf::joint_name;
use crate::teleop::Setting;
use foxglove::bytes::BufMut;
use foxglove::messages::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, Log, Pose, Quaternion, SceneEntity,
    SceneUpdate, SpherePrimitive, Timestamp, Vector3, log::Level,
};
use foxglove::{Context, Encode, McapWriteOptions, McapWriterHandle, Schema, SinkId};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A recording that could not be made or finished.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file cannot be created (checked before anything runs).
    #[error("--mcap {path}: cannot create the recording: {source}")]
    Create {
        /// The recording's path.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// `--mcap` names a directory.
    #[error("--mcap {path}: is a directory; name the file to write")]
    IsDir {
        /// The path given.
        path: PathBuf,
    },
    /// Writing failed mid-run; the recording was stopped and its part file removed.
    #[error(
        "--mcap {path}: the recording stopped at t = {t:.2} s: {reason}; {path} was not written"
    )]
    Write {
        /// The recording's path.
        path: PathBuf,
        /// The time of the first message that could not be written, s.
        t: f64,
        /// The write error.
        reason: String,
    },
    /// The MCAP writer refused (set-up or the final summary).
    #[error("--mcap {path}: {reason}")]
    Mcap {
        /// The recording's path.
        path: PathBuf,
        /// The writer's error.
        reason: String,
    },
}

/// Which clock stamps the messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordClock {
    /// Simulation time since the start (a trial): log time 0 is the start.
    Simulation,
    /// Wall time (the robot, the mirror, the virtual bus): nanoseconds since the Unix epoch
    /// when the message is logged.
    Wall,
}

impl RecordClock {
    fn name(self) -> &'static str {
        match self {
            RecordClock::Simulation => "simulation time since the start",
            RecordClock::Wall => "wall time (Unix epoch)",
        }
    }
}

/// What a recording is of (its `pipesnake` metadata record).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordInfo {
    /// The command, e.g. `run`, `robot`, `experiment`.
    pub command: String,
    /// The trial's seed, where there is one.
    pub seed: Option<u64>,
    /// The controller, where one runs.
    pub controller: Option<String>,
    /// `up` or `down`, where a gait runs.
    pub direction: Option<String>,
    /// Which clock stamps the messages.
    pub clock: RecordClock,
}

/// The bus's counters at one cycle (robot, mirror), for `/bus`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BusRecord {
    /// Control (or read) cycles so far.
    pub cycles: u64,
    /// Cycles in which some servo did not answer.
    pub failed_cycles: u64,
    /// Bytes sent so far.
    pub bytes_out: u64,
    /// Bytes received so far.
    pub bytes_in: u64,
    /// Cycles per second so far.
    pub rate_hz: f64,
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordSummary {
    /// Where it is.
    pub path: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Its size, bytes.
    pub bytes: u64,
    /// Wall time spent recording (building, encoding, compressing and writing), s.
    pub seconds: f64,
}

// ---------------------------------------------------------------------------------------
// Messages of our own, as JSON with a JSON schema (Foxglove plots them by field path).

/// A message type of ours: a JSON object with a JSON Schema.
trait JsonMessage: Serialize {
    const NAME: &'static str;
    const SCHEMA: &'static str;
}

/// A JSON message, for a Foxglove channel.
struct Json<T>(T);

impl<T: JsonMessage> Encode for Json<T> {
    type Error = serde_json::Error;
    fn get_schema() -> Option<Schema> {
        Some(Schema::new(T::NAME, "jsonschema", T::SCHEMA.as_bytes()))
    }
    fn get_message_encoding() -> String {
        "json".into()
    }
    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        serde_json::to_writer(buf.writer(), &self.0)
    }
}

/// A channel of messages of type `T`, logged through a buffer of our own: the SDK's typed
/// [`foxglove::Channel::log`] builds a 256 KiB stack buffer per message, whose copy cost
/// more than all our encoding (measured: 5–8 µs a message).
struct Topic<T> {
    raw: Arc<foxglove::RawChannel>,
    _type: std::marker::PhantomData<fn(T)>,
}

/// How a message goes into the buffer: JSON straight into the `Vec` (serde_json's fast
/// path; through [`BufMut`]'s writer every comma is a call), protobuf by prost.
trait Payload: Encode {
    fn write_to(&self, buf: &mut Vec<u8>) -> bool;
}

impl<T: JsonMessage> Payload for Json<T> {
    fn write_to(&self, buf: &mut Vec<u8>) -> bool {
        let mut ser = serde_json::Serializer::with_formatter(buf, FixedPoint);
        self.0.serialize(&mut ser).is_ok()
    }
}

/// JSON numbers in fixed point, at most six decimals, trailing zeros dropped: the values are
/// rounded to 10⁻⁶ (or coarser) before, so this is exact for them, and it is several times
/// faster than the shortest round-trip form of every double (which dominated the cost of a
/// recording, measured with perf: docs/recordings.md).
struct FixedPoint;

impl serde_json::ser::Formatter for FixedPoint {
    fn write_f64<W: ?Sized + std::io::Write>(&mut self, w: &mut W, v: f64) -> std::io::Result<()> {
        write_fixed6(w, v)
    }
}

/// `v` with six decimals, trailing zeros and a bare point dropped (`-0.25`, `3`, `1e-6` as
/// `0.000001`). Beyond ±9·10¹² (never a joint or contact value) it falls back to the
/// shortest form.
fn write_fixed6<W: ?Sized + std::io::Write>(w: &mut W, v: f64) -> std::io::Result<()> {
    let scaled = (v * 1e6).round();
    if !scaled.is_finite() || scaled.abs() > 9e18 {
        return write!(w, "{v}");
    }
    let n = scaled as i64;
    let mut out = [0u8; 32];
    let mut i = out.len();
    let neg = n < 0;
    let mut u = n.unsigned_abs();
    let frac = u % 1_000_000;
    u /= 1_000_000;
    if frac != 0 {
        let mut f = frac;
        let mut digits = 6;
        while f.is_multiple_of(10) {
            f /= 10;
            digits -= 1;
        }
        for _ in 0..digits {
            i -= 1;
            out[i] = b'0' + (f % 10) as u8;
            f /= 10;
        }
        i -= 1;
        out[i] = b'.';
    }
    loop {
        i -= 1;
        out[i] = b'0' + (u % 10) as u8;
        u /= 10;
        if u == 0 {
            break;
        }
    }
    if neg {
        i -= 1;
        out[i] = b'-';
    }
    w.write_all(&out[i..])
}

macro_rules! protobuf_payload {
    ($($t:ty),*) => {$(
        impl Payload for $t {
            fn write_to(&self, buf: &mut Vec<u8>) -> bool {
                self.encode(buf).is_ok()
            }
        }
    )*};
}
protobuf_payload!(FrameTransforms, SceneUpdate, Log);

impl<T: Payload> Topic<T> {
    fn new(ctx: &Arc<Context>, topic: &str) -> Result<Self, foxglove::FoxgloveError> {
        Ok(Self {
            raw: ctx
                .channel_builder(topic)
                .schema(T::get_schema())
                .message_encoding(T::get_message_encoding())
                .build_raw()?,
            _type: std::marker::PhantomData,
        })
    }

    fn log(&self, msg: &T, buf: &mut Vec<u8>, ns: u64) {
        self.log_to(msg, buf, ns, None);
    }

    /// To one sink only (`Some`: a live client), or to all.
    fn log_to(&self, msg: &T, buf: &mut Vec<u8>, ns: u64, sink: Option<SinkId>) {
        buf.clear();
        // Our messages (numbers, strings, arrays) always encode into a growing Vec.
        if msg.write_to(buf) {
            self.raw
                .log_with_meta_to_sink(buf, foxglove::PartialMetadata::with_log_time(ns), sink);
        }
    }
}

/// A value as logged: rounded to 10⁻⁶ of its unit (finer than the encoder's 0.0015 rad, the
/// current's 2.69 mA and the CSV's 10⁻⁵); short numbers compress far better. Not finite
/// (nothing to report, as a mirror's goals): `null`.
fn r6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

#[derive(Serialize)]
struct Stamp {
    sec: u32,
    nsec: u32,
}

#[derive(Serialize)]
struct JointStateMsg {
    timestamp: Stamp,
    name: Vec<String>,
    position: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}
impl JsonMessage for JointStateMsg {
    const NAME: &'static str = "pipesnake.JointState";
    const SCHEMA: &'static str = r#"{"title":"pipesnake.JointState","description":"What the servos report, SI: the fields of ROS's sensor_msgs/JointState","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"name":{"type":"array","items":{"type":"string"}},"position":{"type":"array","items":{"type":"number"},"description":"present position, rad"},"velocity":{"type":"array","items":{"type":"number"},"description":"present velocity, rad/s"},"effort":{"type":"array","items":{"type":"number"},"description":"torque from present current, N·m"}}}"#;
}

/// The controller, one array per quantity (index: the joint, as in `/joint_states`).
#[derive(Serialize)]
struct ControllerMsg {
    timestamp: Stamp,
    controller: String,
    r: f64,
    nominal_angle: Vec<f64>,
    goal_angle: Vec<f64>,
    actual_angle: Vec<f64>,
    nominal_torque: Vec<f64>,
    goal_torque: Vec<f64>,
    input_torque: Vec<f64>,
    external_torque: Vec<f64>,
}
impl JsonMessage for ControllerMsg {
    const NAME: &'static str = "pipesnake.Controller";
    const SCHEMA: &'static str = r#"{"title":"pipesnake.Controller","description":"The hybrid controller (Wang & Kamegawa 2022, Eq. 1-9; Figures 7-10), SI, one array per quantity indexed by joint as in /joint_states; null where this side runs no controller (a mirror)","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"controller":{"type":"string"},"r":{"type":["number","null"]},"nominal_angle":{"type":"array","items":{"type":["number","null"]},"description":"P0, rad"},"goal_angle":{"type":"array","items":{"type":["number","null"]},"description":"P_d^r, rad"},"actual_angle":{"type":"array","items":{"type":["number","null"]},"description":"P, rad"},"nominal_torque":{"type":"array","items":{"type":["number","null"]},"description":"T0, N·m"},"goal_torque":{"type":"array","items":{"type":["number","null"]},"description":"T_d^r, N·m"},"input_torque":{"type":"array","items":{"type":["number","null"]},"description":"from present current, N·m"},"external_torque":{"type":"array","items":{"type":["number","null"]},"description":"T_e (Eq. 6), N·m"}}}"#;
}

#[derive(Serialize)]
struct ContactMsg {
    point: [f64; 3],
    normal: [f64; 3],
    force_n: f64,
}

#[derive(Serialize)]
struct ContactsMsg {
    timestamp: Stamp,
    count: usize,
    total_force_n: f64,
    contacts: Vec<ContactMsg>,
}
impl JsonMessage for ContactsMsg {
    const NAME: &'static str = "pipesnake.Contacts";
    const SCHEMA: &'static str = r#"{"title":"pipesnake.Contacts","description":"Link-pipe contacts (world frame, m; normal from the pipe into the link; normal force, N)","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"count":{"type":"integer"},"total_force_n":{"type":"number"},"contacts":{"type":"array","items":{"type":"object","properties":{"point":{"type":"array","items":{"type":"number"}},"normal":{"type":"array","items":{"type":"number"}},"force_n":{"type":"number"}}}}}}"#;
}

#[derive(Serialize)]
struct MotorsMsg {
    timestamp: Stamp,
    torque_nm: Vec<f64>,
    hardware_error: Vec<bool>,
    in_error: usize,
}
impl JsonMessage for MotorsMsg {
    const NAME: &'static str = "pipesnake.Motors";
    const SCHEMA: &'static str = r#"{"title":"pipesnake.Motors","description":"Per servo (index: the joint, as in /joint_states): the torque the motor applies, N·m, and whether it reports a hardware error (Hardware Error Status, the alert bit)","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"torque_nm":{"type":"array","items":{"type":"number"}},"hardware_error":{"type":"array","items":{"type":"boolean"}},"in_error":{"type":"integer"}}}"#;
}

#[derive(Serialize)]
struct BusMsg {
    timestamp: Stamp,
    #[serde(flatten)]
    bus: BusRecord,
}
impl JsonMessage for BusMsg {
    const NAME: &'static str = "pipesnake.Bus";
    const SCHEMA: &'static str = r#"{"title":"pipesnake.Bus","description":"The Dynamixel bus's counters since the start","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"cycles":{"type":"integer"},"failed_cycles":{"type":"integer"},"bytes_out":{"type":"integer"},"bytes_in":{"type":"integer"},"rate_hz":{"type":"number"}}}"#;
}

// ---------------------------------------------------------------------------------------
// The file: written through a guard that keeps the first I/O error.

/// The recording's file, keeping the first write error (the MCAP writer's own errors are
/// logged inside the SDK and do not reach the caller).
struct Guarded {
    inner: BufWriter<File>,
    failure: Arc<Mutex<Option<String>>>,
    /// Bytes written so far.
    written: u64,
    /// Fault injection for the tests (`PIPESNAKE_MCAP_FULL_AFTER`): writes beyond this many
    /// bytes fail as on a full disk.
    full_after: Option<u64>,
}

/// The environment variable of the full-disk fault injection (a byte count).
pub const FULL_AFTER_ENV: &str = "PIPESNAKE_MCAP_FULL_AFTER";

impl Guarded {
    fn check<T>(&mut self, r: std::io::Result<T>) -> std::io::Result<T> {
        if let Err(e) = &r
            && let Ok(mut f) = self.failure.lock()
            && f.is_none()
        {
            *f = Some(e.to_string());
        }
        r
    }
    fn failed(&self) -> bool {
        self.failure.lock().map(|f| f.is_some()).unwrap_or(true)
    }
}

impl Write for Guarded {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.failed() {
            return Err(std::io::Error::other("an earlier write failed"));
        }
        if self
            .full_after
            .is_some_and(|n| self.written + buf.len() as u64 > n)
        {
            let r = Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
            return self.check(r);
        }
        let r = self.inner.write(buf);
        if let Ok(n) = &r {
            self.written += *n as u64;
        }
        self.check(r)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        if self.failed() {
            return Err(std::io::Error::other("an earlier write failed"));
        }
        let r = self.inner.flush();
        self.check(r)
    }
}

impl Seek for Guarded {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        let r = self.inner.seek(pos);
        self.check(r)
    }
}

/// `/tf` and `/contacts` are written on every this many control cycles (the first included).
pub const FRAME_EVERY: u64 = 2;

/// A recording shared with the thread that writes it (the bus thread of `robot`, `mirror`);
/// the command finishes it once that thread is done.
pub type SharedRecorder = Arc<Mutex<Recorder>>;

/// A live view of a recorder's channels (`--foxglove`: the `foxglove-live` feature's
/// WebSocket server, a second sink on [`Recorder::context`]), and the way back from its
/// clients to the world's control loop.
pub trait LiveView: Send + Sync {
    /// The clients (their sinks) that subscribed to `/scene` since the last call: the scene
    /// is logged once, so each is sent it when it subscribes.
    fn scene_wanted(&self) -> Vec<SinkId>;
    /// The clients' settings since the last call, oldest first.
    fn settings(&self) -> Vec<Setting>;
    /// The sets refused since the last call (read-only: a robot without
    /// `--foxglove-control`, the mirror), each in words, oldest first.
    fn refusals(&self) -> Vec<String>;
    /// The run's settable values as they stand after a snapshot (the clients are told when
    /// they change).
    fn show(&mut self, controller: Option<(Mode, f64)>, drive: Option<&Drive>);
    /// Stops serving (the clients are disconnected).
    fn stop(self: Box<Self>);
}

/// The MCAP file of a recording.
struct McapFile {
    handle: Option<McapWriterHandle<Guarded>>,
    failure: Arc<Mutex<Option<String>>>,
    failed_at: Option<f64>,
    path: PathBuf,
    part: PathBuf,
}

impl McapFile {
    /// Removes the part file (never the named file itself when written in place).
    fn remove_part(&self) {
        if self.part != self.path {
            let _ = std::fs::remove_file(&self.part);
        }
    }

    fn write_error(&self) -> RecordError {
        RecordError::Write {
            path: self.path.clone(),
            t: self.failed_at.unwrap_or(f64::NAN),
            reason: self
                .failure
                .lock()
                .ok()
                .and_then(|f| f.clone())
                .unwrap_or_else(|| "the recording was stopped".into()),
        }
    }
}

/// An MCAP recording in progress, and/or a live view of the same channels.
pub struct Recorder {
    /// The channels' context: its sinks are the MCAP file and the live view, if any.
    ctx: Arc<Context>,
    file: Option<McapFile>,
    live: Option<Box<dyn LiveView>>,
    epoch_ns: u64,
    clock: RecordClock,
    names: Vec<String>,
    frames: Vec<String>,
    link_radius: f64,
    pipes_sent: bool,
    cycles: u64,
    messages: u64,
    spent: std::time::Duration,
    buf: Vec<u8>,
    joint_states: Topic<Json<JointStateMsg>>,
    controller: Topic<Json<ControllerMsg>>,
    tf: Topic<FrameTransforms>,
    scene: Topic<SceneUpdate>,
    contacts: Topic<Json<ContactsMsg>>,
    motors: Topic<Json<MotorsMsg>>,
    bus: Topic<Json<BusMsg>>,
    events: Topic<Log>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.file.as_ref().map(|f| &f.path))
            .field("messages", &self.messages)
            .field("recording", &self.recording())
            .field("live", &self.live.is_some())
            .finish_non_exhaustive()
    }
}

/// `FILE.part`: where a recording is written until it is finished.
pub fn part_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(".part");
    PathBuf::from(s)
}

/// The frame of link `i` (0: the head): the URDF's link name ([`crate::scene::urdf::link_name`]).
pub fn link_frame(i: usize) -> String {
    crate::scene::urdf::link_name(i)
}

impl Recorder {
    /// Opens `path` (as `path.part`) and writes the metadata and `scene.ron`. Fails here,
    /// before anything runs, when the file cannot be created.
    pub fn create(path: &Path, scene: &Scene, info: &RecordInfo) -> Result<Self, RecordError> {
        Self::open(Some(path), scene, info)
    }

    /// The channels without a file (a live view only, [`Recorder::attach_live`]).
    pub fn unrecorded(scene: &Scene, info: &RecordInfo) -> Self {
        let ctx = Context::new();
        let epoch_ns = match info.clock {
            RecordClock::Simulation => 0,
            RecordClock::Wall => unix_ns_now(),
        };
        // A context without a file: the builder fails only on a duplicate topic (none).
        Self::with_channels(ctx, None, epoch_ns, scene, info)
            .expect("the channels of a recorder have distinct topics")
    }

    /// [`Recorder::create`] for `Some(path)`, [`Recorder::unrecorded`] for `None`.
    pub fn open(
        path: Option<&Path>,
        scene: &Scene,
        info: &RecordInfo,
    ) -> Result<Self, RecordError> {
        let Some(path) = path else {
            return Ok(Self::unrecorded(scene, info));
        };
        if path.is_dir() {
            return Err(RecordError::IsDir {
                path: path.to_path_buf(),
            });
        }
        // A device or other non-regular file (`/dev/full`) is written in place: it cannot
        // be renamed onto.
        let special = std::fs::metadata(path).is_ok_and(|m| !m.is_file());
        let part = if special {
            path.to_path_buf()
        } else {
            part_path(path)
        };
        let file = File::create(&part).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let failure = Arc::new(Mutex::new(None));
        let writer = Guarded {
            inner: BufWriter::new(file),
            failure: failure.clone(),
            written: 0,
            full_after: std::env::var(FULL_AFTER_ENV)
                .ok()
                .and_then(|v| v.parse().ok()),
        };
        let ctx = Context::new();
        // While setting up, a write the file refused (a full disk, `/dev/full`) is the
        // reason, named as the OS does; the writer's own message hides it.
        let mcap_err = |e: foxglove::FoxgloveError| {
            if !special {
                let _ = std::fs::remove_file(&part);
            }
            match failure.lock().ok().and_then(|f| f.clone()) {
                Some(reason) => RecordError::Create {
                    path: path.to_path_buf(),
                    source: std::io::Error::other(reason),
                },
                None => RecordError::Mcap {
                    path: path.to_path_buf(),
                    reason: e.to_string(),
                },
            }
        };
        let handle = ctx
            .mcap_writer_with_options(
                McapWriteOptions::new()
                    .compression(Some(foxglove::McapCompression::Zstd))
                    // zstd's fastest level: a third of the time of its default for a few
                    // per cent more bytes (docs/recordings.md).
                    .compression_level(1)
                    // On this thread: an experiment already runs a trial on every core.
                    .compression_threads(0),
            )
            .create(writer)
            .map_err(mcap_err)?;
        let epoch_ns = match info.clock {
            RecordClock::Simulation => 0,
            RecordClock::Wall => unix_ns_now(),
        };
        let mut meta = BTreeMap::new();
        meta.insert("program".into(), "pipesnake".into());
        meta.insert("version".into(), env!("CARGO_PKG_VERSION").into());
        meta.insert("command".into(), info.command.clone());
        meta.insert("clock".into(), info.clock.name().into());
        meta.insert("log_time_zero_unix_ns".into(), epoch_ns.to_string());
        if let Some(s) = info.seed {
            meta.insert("seed".into(), s.to_string());
        }
        if let Some(c) = &info.controller {
            meta.insert("controller".into(), c.clone());
        }
        if let Some(d) = &info.direction {
            meta.insert("direction".into(), d.clone());
        }
        meta.insert("joints".into(), scene.robot.joints().to_string());
        meta.insert(
            "control_rate_hz".into(),
            scene.controller.rate_hz.to_string(),
        );
        handle.write_metadata("pipesnake", meta).map_err(mcap_err)?;
        handle
            .attach(&foxglove::McapAttachment {
                log_time: epoch_ns,
                create_time: epoch_ns,
                name: "scene.ron".into(),
                media_type: "text/plain".into(),
                data: std::borrow::Cow::Owned(scene.to_ron().into_bytes()),
            })
            .map_err(mcap_err)?;
        // The header, metadata and scene reach the file now: a path that cannot take them
        // (a full disk, `/dev/full`) fails here, before anything runs.
        let flushed = handle.flush();
        let failed = failure.lock().ok().and_then(|f| f.clone());
        if let Some(reason) = failed {
            let _ = handle.close();
            if !special {
                let _ = std::fs::remove_file(&part);
            }
            return Err(RecordError::Create {
                path: path.to_path_buf(),
                source: std::io::Error::other(reason),
            });
        }
        flushed.map_err(mcap_err)?;
        let file = McapFile {
            handle: Some(handle),
            failure: failure.clone(),
            failed_at: None,
            path: path.to_path_buf(),
            part: part.clone(),
        };
        Self::with_channels(ctx, Some(file), epoch_ns, scene, info).map_err(mcap_err)
    }

    fn with_channels(
        ctx: Arc<Context>,
        file: Option<McapFile>,
        epoch_ns: u64,
        scene: &Scene,
        info: &RecordInfo,
    ) -> Result<Self, foxglove::FoxgloveError> {
        let names = (0..scene.robot.joints()).map(joint_name).collect();
        let frames = (0..scene.robot.joints() + 1).map(link_frame).collect();
        let r = Self {
            joint_states: Topic::new(&ctx, "/joint_states")?,
            controller: Topic::new(&ctx, "/controller")?,
            tf: Topic::new(&ctx, "/tf")?,
            scene: Topic::new(&ctx, "/scene")?,
            contacts: Topic::new(&ctx, "/contacts")?,
            motors: Topic::new(&ctx, "/motors")?,
            bus: Topic::new(&ctx, "/bus")?,
            events: Topic::new(&ctx, "/events")?,
            ctx,
            file,
            live: None,
            epoch_ns,
            clock: info.clock,
            names,
            frames,
            link_radius: scene.robot.radius_m,
            pipes_sent: false,
            cycles: 0,
            messages: 0,
            spent: std::time::Duration::ZERO,
            buf: Vec::with_capacity(16 * 1024),
        };
        Ok(r)
    }

    /// The channels' context (for a second sink: the live view).
    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    /// Serves the channels live as well (`--foxglove`), until [`Recorder::finish`].
    pub fn attach_live(&mut self, view: Box<dyn LiveView>) {
        if let Some(old) = self.live.replace(view) {
            old.stop();
        }
    }

    /// The live clients' settings since the last call (none without a live view): the world
    /// hands each to its control loop ([`crate::control::ControlLoop::set`]). Sets the live
    /// view refused since then are logged here, at `t`, as warnings on `/events`.
    pub fn take_settings(&mut self, t: f64) -> Vec<Setting> {
        let Some(live) = self.live.as_ref() else {
            return Vec::new();
        };
        let (settings, refused) = (live.settings(), live.refusals());
        for why in refused {
            self.event(t, true, &format!("refused: {why}"));
        }
        settings
    }

    /// The file is still being written.
    fn recording(&self) -> bool {
        self.file.as_ref().is_some_and(|f| f.handle.is_some())
    }

    /// Something takes the messages: the file, or a live view.
    fn on(&self) -> bool {
        self.recording() || self.live.is_some()
    }

    /// Adds wall time a caller spent for the recording (e.g. building its snapshots) to
    /// [`RecordSummary::seconds`].
    pub fn count_time(&mut self, d: std::time::Duration) {
        self.spent += d;
    }

    /// A message's log time: simulation time `t` after the start, or, on the wall clock,
    /// the time it is logged (so two recordings of one drive, the robot's and the virtual
    /// bus's, line up whatever each one's set-up took).
    fn ns(&self, t: f64) -> u64 {
        match self.clock {
            RecordClock::Simulation => self.epoch_ns + (t.max(0.0) * 1e9).round() as u64,
            RecordClock::Wall => unix_ns_now(),
        }
    }

    fn stamp(&self, t: f64) -> Stamp {
        let ns = self.ns(t);
        Stamp {
            sec: (ns / 1_000_000_000) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }

    fn timestamp(&self, t: f64) -> Timestamp {
        let s = self.stamp(t);
        Timestamp::new(s.sec, s.nsec)
    }

    /// After each batch of messages: a failed write stops the recording here.
    fn check(&mut self, t: f64) {
        let Some(file) = self.file.as_mut().filter(|f| f.handle.is_some()) else {
            return;
        };
        let failed = file.failure.lock().map(|f| f.is_some()).unwrap_or(true);
        if failed {
            file.failed_at = Some(t);
            // Unregisters the sink; the finish itself fails on the broken file. A live
            // view goes on.
            if let Some(h) = file.handle.take() {
                let _ = h.close();
            }
            file.remove_part();
        }
    }

    /// One control cycle, from the snapshot every world makes of itself: joint states, the
    /// controller, the links' frames, contacts, the motors, and (once) the 3D scene.
    pub fn snapshot(&mut self, s: &Snapshot) {
        if !self.on() {
            return;
        }
        let t = s.t;
        let ns = self.ns(t);
        // Clients that subscribed to the scene since the last cycle: the first cycle's scene
        // reaches them with everyone else's.
        let wanted = self
            .live
            .as_ref()
            .map(|l| l.scene_wanted())
            .unwrap_or_default();
        if !self.pipes_sent {
            self.pipes_sent = true;
            let update = self.scene_update(&s.pipes, &s.links, t);
            self.scene.log(&update, &mut self.buf, ns);
            self.messages += 1;
        } else if !wanted.is_empty() {
            let update = self.scene_update(&s.pipes, &s.links, t);
            for sink in wanted {
                self.scene.log_to(&update, &mut self.buf, ns, Some(sink));
            }
        }
        let js = JointStateMsg {
            timestamp: self.stamp(t),
            name: self.names.clone(),
            position: s.joints.iter().map(|j| r6(j.actual_angle)).collect(),
            velocity: s.joints.iter().map(|j| r6(j.velocity)).collect(),
            effort: s.joints.iter().map(|j| r6(j.input_torque)).collect(),
        };
        self.joint_states.log(&Json(js), &mut self.buf, ns);
        let (controller, r) = match s.controller {
            Some((m, r)) => (m.name().to_string(), r),
            None => ("none".to_string(), f64::NAN),
        };
        let col = |f: fn(&crate::control::JointTrace) -> f64| -> Vec<f64> {
            s.joints.iter().map(|j| r6(f(j))).collect()
        };
        let ctl = ControllerMsg {
            timestamp: self.stamp(t),
            controller,
            r: r6(r),
            nominal_angle: col(|j| j.nominal_angle),
            goal_angle: col(|j| j.goal_angle),
            actual_angle: col(|j| j.actual_angle),
            nominal_torque: col(|j| j.nominal_torque),
            goal_torque: col(|j| j.goal_torque),
            input_torque: col(|j| j.input_torque),
            external_torque: col(|j| j.external_torque),
        };
        self.controller.log(&Json(ctl), &mut self.buf, ns);
        // The 3D view's data every other control cycle (50 Hz at the paper's 100 Hz): a
        // third of the recording's cost, and the 3D panel interpolates between frames.
        if self.cycles.is_multiple_of(FRAME_EVERY) {
            let tf = FrameTransforms {
                transforms: s
                    .links
                    .iter()
                    .enumerate()
                    .map(|(i, l)| FrameTransform {
                        timestamp: Some(self.timestamp(t)),
                        parent_frame_id: "world".into(),
                        child_frame_id: self
                            .frames
                            .get(i)
                            .cloned()
                            .unwrap_or_else(|| link_frame(i)),
                        translation: Some(vec3(l.center)),
                        rotation: Some(Quaternion {
                            x: l.rotation[0],
                            y: l.rotation[1],
                            z: l.rotation[2],
                            w: l.rotation[3],
                        }),
                    })
                    .collect(),
            };
            self.tf.log(&tf, &mut self.buf, ns);
            self.messages += 1;
            // Contacts are the physics' (a robot senses none).
            if s.pose == PoseSource::Simulated {
                let contacts = ContactsMsg {
                    timestamp: self.stamp(t),
                    count: s.contacts.len(),
                    total_force_n: r6(s.contacts.iter().map(|c| c.force_n).sum()),
                    contacts: s.contacts.iter().map(contact_msg).collect(),
                };
                self.contacts.log(&Json(contacts), &mut self.buf, ns);
                self.messages += 1;
            }
        }
        self.cycles += 1;
        let motors = MotorsMsg {
            timestamp: self.stamp(t),
            torque_nm: s.torques.iter().map(|&t| r6(t)).collect(),
            hardware_error: s.alerts.clone(),
            in_error: s.alerts.iter().filter(|&&a| a).count(),
        };
        self.motors.log(&Json(motors), &mut self.buf, ns);
        self.messages += 3;
        self.check(t);
        if let Some(l) = self.live.as_mut() {
            l.show(s.controller, s.drive.as_ref());
        }
    }

    /// The bus's counters (robot, mirror).
    pub fn bus(&mut self, t: f64, bus: BusRecord) {
        if !self.on() {
            return;
        }
        let msg = BusMsg {
            timestamp: self.stamp(t),
            bus,
        };
        let ns = self.ns(t);
        self.bus.log(&Json(msg), &mut self.buf, ns);
        self.messages += 1;
        self.check(t);
    }

    /// An event: the start, an operator's action, the end and its reason.
    pub fn event(&mut self, t: f64, warning: bool, text: &str) {
        if !self.on() {
            return;
        }
        let log = Log {
            timestamp: Some(self.timestamp(t)),
            level: if warning { Level::Warning } else { Level::Info } as i32,
            message: text.into(),
            name: "pipesnake".into(),
            file: String::new(),
            line: 0,
        };
        let ns = self.ns(t);
        self.events.log(&log, &mut self.buf, ns);
        self.messages += 1;
        self.check(t);
    }

    fn scene_update(&self, pipes: &[Pipe], links: &[LinkPose], t: f64) -> SceneUpdate {
        let stamp = Some(self.timestamp(t));
        let grey = Color {
            r: 0.62,
            g: 0.64,
            b: 0.68,
            a: 1.0,
        };
        let orange = Color {
            r: 0.95,
            g: 0.55,
            b: 0.15,
            a: 1.0,
        };
        let q = std::f64::consts::FRAC_1_SQRT_2;
        // A cylinder's axis is its z: the pipes' is x (a quarter turn about y), a link's is
        // its own y (a quarter turn about x).
        let pipes = SceneEntity {
            timestamp: stamp,
            frame_id: "world".into(),
            id: "pipes".into(),
            cylinders: pipes
                .iter()
                .map(|p| CylinderPrimitive {
                    pose: Some(Pose {
                        position: Some(vec3([0.0, p.y, p.z])),
                        orientation: Some(Quaternion {
                            x: 0.0,
                            y: q,
                            z: 0.0,
                            w: q,
                        }),
                    }),
                    size: Some(vec3([2.0 * p.radius, 2.0 * p.radius, p.length])),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(grey),
                })
                .collect(),
            ..Default::default()
        };
        let rho = self.link_radius;
        let mut entities = vec![pipes];
        for (i, l) in links.iter().enumerate() {
            let sphere = |y: f64| SpherePrimitive {
                pose: Some(Pose {
                    position: Some(vec3([0.0, y, 0.0])),
                    orientation: Some(Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.0,
                        w: 1.0,
                    }),
                }),
                size: Some(vec3([2.0 * rho; 3])),
                color: Some(orange),
            };
            entities.push(SceneEntity {
                timestamp: stamp,
                frame_id: link_frame(i),
                id: link_frame(i),
                frame_locked: true,
                cylinders: vec![CylinderPrimitive {
                    pose: Some(Pose {
                        position: Some(vec3([0.0; 3])),
                        orientation: Some(Quaternion {
                            x: q,
                            y: 0.0,
                            z: 0.0,
                            w: q,
                        }),
                    }),
                    size: Some(vec3([2.0 * rho, 2.0 * rho, 2.0 * l.half_len])),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(orange),
                }],
                spheres: vec![sphere(-l.half_len), sphere(l.half_len)],
                ..Default::default()
            });
        }
        SceneUpdate {
            deletions: Vec::new(),
            entities,
        }
    }

    /// Ends the recording: stops the live view, attaches `result` (the trial's or drive's
    /// JSON) where given, writes the summary and renames `FILE.part` to `FILE`. `None`: there
    /// was no file (a live view only). A write that failed during the run is reported here
    /// (the part file is already gone).
    pub fn finish(mut self, result: Option<&str>) -> Result<Option<RecordSummary>, RecordError> {
        let began = std::time::Instant::now();
        if let Some(l) = self.live.take() {
            l.stop();
        }
        let Some(mut file) = self.file.take() else {
            return Ok(None);
        };
        let Some(handle) = file.handle.take() else {
            return Err(file.write_error());
        };
        let mcap_err = |path: &Path, e: foxglove::FoxgloveError| RecordError::Mcap {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        if let Some(json) = result {
            let ns = self.epoch_ns;
            if let Err(e) = handle.attach(&foxglove::McapAttachment {
                log_time: ns,
                create_time: ns,
                name: "result.json".into(),
                media_type: "application/json".into(),
                data: std::borrow::Cow::Owned(json.as_bytes().to_vec()),
            }) {
                let _ = handle.close();
                file.remove_part();
                return Err(mcap_err(&file.path, e));
            }
        }
        let closed = handle.close();
        let failed = file.failure.lock().ok().and_then(|f| f.clone());
        let written = match (closed, failed) {
            (_, Some(reason)) => {
                file.remove_part();
                return Err(RecordError::Write {
                    path: file.path.clone(),
                    t: file.failed_at.unwrap_or(f64::NAN),
                    reason,
                });
            }
            (Err(e), None) => {
                file.remove_part();
                return Err(mcap_err(&file.path, e));
            }
            (Ok(w), None) => w,
        };
        let synced = written
            .inner
            .into_inner()
            .map_err(|e| e.into_error())
            .and_then(|f| {
                if file.part != file.path {
                    f.sync_all()
                } else {
                    Ok(())
                }
            });
        let renamed = synced.and_then(|_| {
            if file.part != file.path {
                std::fs::rename(&file.part, &file.path)
            } else {
                Ok(())
            }
        });
        if let Err(e) = renamed {
            file.remove_part();
            return Err(RecordError::Write {
                path: file.path.clone(),
                t: f64::NAN,
                reason: e.to_string(),
            });
        }
        let bytes = std::fs::metadata(&file.path).map(|m| m.len()).unwrap_or(0);
        Ok(Some(RecordSummary {
            path: file.path,
            messages: self.messages,
            bytes,
            seconds: (self.spent + began.elapsed()).as_secs_f64(),
        }))
    }
}

impl Drop for Recorder {
    /// A recording dropped without [`Recorder::finish`] (an error that unwound past it) is
    /// not a whole one: its part file is removed.
    fn drop(&mut self) {
        if let Some(l) = self.live.take() {
            l.stop();
        }
        if let Some(f) = self.file.as_mut()
            && let Some(h) = f.handle.take()
        {
            let _ = h.close();
            f.remove_part();
        }
    }
}

/// Nanoseconds since the Unix epoch, now (0 on a clock set before 1970).
fn unix_ns_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn vec3(v: [f64; 3]) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

fn contact_msg(c: &Contact) -> ContactMsg {
    // 0.1 mm, 10⁻⁴ and 1 mN: finer than the solver resolves a contact.
    let r4 = |x: f64| (x * 1e4).round() / 1e4;
    ContactMsg {
        point: c.point.map(r4),
        normal: c.normal.map(r4),
        force_n: (c.force_n * 1e3).round() / 1e3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixed(v: f64) -> String {
        let mut out = Vec::new();
        write_fixed6(&mut out, v).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn numbers_are_written_in_fixed_point_as_by_hand() {
        for (v, s) in [
            (0.25, "0.25"),
            (-1.5, "-1.5"),
            (3.0, "3"),
            (0.0, "0"),
            (-0.0, "0"),
            (1e-6, "0.000001"),
            (-4e-7, "0"),
            (123.456_789_1, "123.456789"),
            (-0.000_012_5, "-0.000013"),
            (4.8, "4.8"),
            (1e13, "10000000000000"),
        ] {
            assert_eq!(fixed(v), s, "{v}");
        }
        // The JSON of a message: NaN (nothing to report) is null.
        let mut buf = Vec::new();
        let msg = Json(BusMsg {
            timestamp: Stamp { sec: 1, nsec: 5 },
            bus: BusRecord {
                cycles: 3,
                failed_cycles: 0,
                bytes_out: 10,
                bytes_in: 20,
                rate_hz: f64::NAN,
            },
        });
        assert!(msg.write_to(&mut buf));
        assert_eq!(
            String::from_utf8(buf).unwrap(),
            r#"{"timestamp":{"sec":1,"nsec":5},"cycles":3,"failed_cycles":0,"bytes_out":10,"bytes_in":20,"rate_hz":null}"#
        );
    }

    #[test]
    fn a_recording_is_written_beside_its_name_until_finished() {
        assert_eq!(
            part_path(Path::new("/tmp/a/t.mcap")),
            PathBuf::from("/tmp/a/t.mcap.part")
        );
        assert_eq!(link_frame(7), "link07");
        // Every schema is JSON that parses, titled by its name.
        for (name, schema) in [
            (JointStateMsg::NAME, JointStateMsg::SCHEMA),
            (ControllerMsg::NAME, ControllerMsg::SCHEMA),
            (ContactsMsg::NAME, ContactsMsg::SCHEMA),
            (MotorsMsg::NAME, MotorsMsg::SCHEMA),
            (BusMsg::NAME, BusMsg::SCHEMA),
        ] {
            let v: serde_json::Value = serde_json::from_str(schema).expect(name);
            assert_eq!(v["title"], name);
        }
    }
}
