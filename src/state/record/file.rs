//! The recording's file (an MCAP file, or the one in a bag): made before anything runs,
//! written through a guard that keeps the first I/O error (and can be made to fail,
//! `PIPESNAKE_MCAP_FULL_AFTER`, for the tests), renamed when finished.

use super::{RecordClock, RecordError, RecordInfo, RecordSummary, Recorder, bag, unix_ns_now};
use crate::scene::Scene;
use foxglove::{Context, McapWriteOptions, McapWriterHandle};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

// ---------------------------------------------------------------------------------------
// The file: written through a guard that keeps the first I/O error.

/// The recording's file, keeping the first write error (the MCAP writer's own errors are
/// logged inside the SDK and do not reach the caller).
pub(super) struct Guarded {
    pub(super) inner: BufWriter<File>,
    pub(super) failure: Arc<Mutex<Option<String>>>,
    /// Bytes written so far.
    pub(super) written: u64,
    /// Fault injection for the tests (`PIPESNAKE_MCAP_FULL_AFTER`): writes beyond this many
    /// bytes fail as on a full disk.
    pub(super) full_after: Option<u64>,
}

/// The environment variable of the full-disk fault injection (a byte count).
pub const FULL_AFTER_ENV: &str = "PIPESNAKE_MCAP_FULL_AFTER";

impl Guarded {
    pub(super) fn check<T>(&mut self, r: std::io::Result<T>) -> std::io::Result<T> {
        if let Err(e) = &r
            && let Ok(mut f) = self.failure.lock()
            && f.is_none()
        {
            *f = Some(e.to_string());
        }
        r
    }
    pub(super) fn failed(&self) -> bool {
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

/// The MCAP file of a recording.
pub(super) struct McapFile {
    pub(super) handle: Option<McapWriterHandle<Guarded>>,
    pub(super) failure: Arc<Mutex<Option<String>>>,
    pub(super) failed_at: Option<f64>,
    /// What the user named: the file, or the bag's directory.
    pub(super) path: PathBuf,
    /// The file being written (`FILE.part`, `FILE` itself when written in place, or the
    /// MCAP file inside a bag's `DIR.part`).
    pub(super) part: PathBuf,
    /// The bag this file is in (`--rosbag`).
    pub(super) bag: Option<super::bag::Bag>,
    /// `--mcap` or `--rosbag`, for the errors.
    pub(super) flag: &'static str,
}

impl McapFile {
    /// Removes the part file, or the bag's `DIR.part` (never the named file itself when
    /// written in place).
    pub(super) fn remove_part(&self) {
        if let Some(bag) = &self.bag {
            bag.remove();
        } else if self.part != self.path {
            let _ = std::fs::remove_file(&self.part);
        }
    }

    pub(super) fn write_error(&self) -> RecordError {
        RecordError::Write {
            flag: self.flag,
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

// ---------------------------------------------------------------------------------------
// A recording's file: made before anything runs, finished (renamed) at the end.

impl Recorder {
    /// Creates `part` (the file written until it is finished) for the recording the user
    /// named `path`, and writes the header, metadata and `scene.ron`.
    pub(super) fn write_file(
        path: &Path,
        part: PathBuf,
        bag: Option<bag::Bag>,
        scene: &Scene,
        info: &RecordInfo,
    ) -> Result<Self, RecordError> {
        let flag = if bag.is_some() { "--rosbag" } else { "--mcap" };
        let discard = |bag: &Option<bag::Bag>| match bag {
            Some(b) => b.remove(),
            None if part != path => {
                let _ = std::fs::remove_file(&part);
            }
            None => {}
        };
        let file = match File::create(&part) {
            Ok(f) => f,
            Err(source) => {
                discard(&bag);
                return Err(RecordError::Create {
                    flag,
                    path: path.to_path_buf(),
                    source,
                });
            }
        };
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
        let mcap_err = |e: foxglove::FoxgloveError, bag: &Option<bag::Bag>| {
            discard(bag);
            match failure.lock().ok().and_then(|f| f.clone()) {
                Some(reason) => RecordError::Create {
                    flag,
                    path: path.to_path_buf(),
                    source: std::io::Error::other(reason),
                },
                None => RecordError::Mcap {
                    flag,
                    path: path.to_path_buf(),
                    reason: e.to_string(),
                },
            }
        };
        let mut options = McapWriteOptions::new()
            .compression(Some(foxglove::McapCompression::Zstd))
            // zstd's fastest level: a third of the time of its default for a few
            // per cent more bytes (docs/recordings.md).
            .compression_level(1)
            // On this thread: an experiment already runs a trial on every core.
            .compression_threads(0);
        if bag.is_some() {
            // rosbag2's MCAP storage: readers check the profile.
            options = options.profile("ros2");
        }
        let handle = ctx
            .mcap_writer_with_options(options)
            .create(writer)
            .map_err(|e| mcap_err(e, &bag))?;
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
        handle
            .write_metadata("pipesnake", meta)
            .map_err(|e| mcap_err(e, &bag))?;
        handle
            .attach(&foxglove::McapAttachment {
                log_time: epoch_ns,
                create_time: epoch_ns,
                name: "scene.ron".into(),
                media_type: "text/plain".into(),
                data: std::borrow::Cow::Owned(scene.to_ron().into_bytes()),
            })
            .map_err(|e| mcap_err(e, &bag))?;
        // The header, metadata and scene reach the file now: a path that cannot take them
        // (a full disk, `/dev/full`) fails here, before anything runs.
        let flushed = handle.flush();
        let failed = failure.lock().ok().and_then(|f| f.clone());
        if let Some(reason) = failed {
            let _ = handle.close();
            discard(&bag);
            return Err(RecordError::Create {
                flag,
                path: path.to_path_buf(),
                source: std::io::Error::other(reason),
            });
        }
        flushed.map_err(|e| mcap_err(e, &bag))?;
        let mut file = McapFile {
            handle: Some(handle),
            failure: failure.clone(),
            failed_at: None,
            path: path.to_path_buf(),
            part: part.clone(),
            bag,
            flag,
        };
        // The channels of a fresh context: the builder fails only on a duplicate topic.
        let ros = file.bag.is_some();
        let channels = Self::with_channels(ctx, None, epoch_ns, ros, scene, info);
        match channels {
            Ok(mut r) => {
                r.file = Some(file);
                Ok(r)
            }
            Err(e) => {
                let _ = file.handle.take().map(|h| h.close());
                Err(mcap_err(e, &file.bag))
            }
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
        let flag = file.flag;
        let mcap_err = |path: &Path, e: foxglove::FoxgloveError| RecordError::Mcap {
            flag,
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
                    flag,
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
        let topics = self.topic_stats();
        let renamed = synced.and_then(|_| match &file.bag {
            // The bag: its metadata.yaml, then `DIR.part` renamed to `DIR`.
            Some(bag) => bag.finish(&topics),
            None if file.part != file.path => std::fs::rename(&file.part, &file.path),
            None => Ok(()),
        });
        if let Err(e) = renamed {
            file.remove_part();
            return Err(RecordError::Write {
                flag,
                path: file.path.clone(),
                t: f64::NAN,
                reason: e.to_string(),
            });
        }
        let written_file = match &file.bag {
            Some(bag) => bag.dir.join(&bag.file_name),
            None => file.path.clone(),
        };
        let bytes = std::fs::metadata(&written_file)
            .map(|m| m.len())
            .unwrap_or(0);
        Ok(Some(RecordSummary {
            path: file.path,
            messages: self.messages,
            bytes,
            seconds: (self.spent + began.elapsed()).as_secs_f64(),
        }))
    }
}
