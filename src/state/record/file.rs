//! The recording's file: written through a guard that keeps the first I/O error (and can be
//! made to fail, `PIPESNAKE_MCAP_FULL_AFTER`, for the tests), renamed when finished.

use super::RecordError;
use foxglove::McapWriterHandle;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::PathBuf;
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
    pub(super) path: PathBuf,
    pub(super) part: PathBuf,
}

impl McapFile {
    /// Removes the part file (never the named file itself when written in place).
    pub(super) fn remove_part(&self) {
        if self.part != self.path {
            let _ = std::fs::remove_file(&self.part);
        }
    }

    pub(super) fn write_error(&self) -> RecordError {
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
