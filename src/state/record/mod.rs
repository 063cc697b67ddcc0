//! MCAP recordings (`--mcap FILE`): one file per run, trial or drive, that Foxglove, its fork
//! Lichtblick or Rerun open as they are, written with the Foxglove SDK's MCAP writer.
//!
//! What a [`Recorder`] writes (all at the control rate unless said):
//!
//! | topic | schema (encoding) | what |
//! |---|---|---|
//! | `/joint_states` | `sensor_msgs/msg/JointState` (ros2msg, CDR) | per joint: name, position, velocity, effort — what the servos report, SI |
//! | `/robot_description` | `std_msgs/msg/String` (ros2msg, CDR) | once, at the start: the URDF of `pipesnake urdf` |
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

mod encoding;
mod file;
mod live;
mod messages;
mod ros2;

use crate::scene::Scene;
use crate::scene::urdf::joint_name;
use crate::teleop::Setting;
use encoding::{Json, Topic};
pub use file::FULL_AFTER_ENV;
use file::{Guarded, McapFile};
use foxglove::messages::{FrameTransforms, Log, SceneUpdate, Timestamp, log::Level};
use foxglove::{Context, McapWriteOptions};
pub use live::LiveView;
use messages::{BusMsg, ContactsMsg, ControllerMsg, MotorsMsg, Stamp};
use ros2::{JointState, RosString};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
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
/// `/tf` and `/contacts` are written on every this many control cycles (the first included).
pub const FRAME_EVERY: u64 = 2;

/// A recording shared with the thread that writes it (the bus thread of `robot`, `mirror`);
/// the command finishes it once that thread is done.
pub type SharedRecorder = Arc<Mutex<Recorder>>;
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
    joint_states: Topic<JointState>,
    robot_description: Topic<RosString>,
    /// The URDF for `/robot_description`, until it is logged.
    urdf: String,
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
            robot_description: Topic::new(&ctx, "/robot_description")?,
            urdf: scene.urdf(crate::scene::urdf::DEFAULT_PORT),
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
#[cfg(test)]
mod tests {
    use super::encoding::{JsonMessage, Payload, write_fixed6};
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
