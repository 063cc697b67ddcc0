//! The per-cycle CSV log of a drive or mirror (`--log FILE`): the columns of `pipesnake run
//! --out`'s timeseries.csv, one row per cycle, written as the cycles run.

use super::RobotError;
use crate::state::Sample;
use std::io::Write;
use std::path::{Path, PathBuf};

/// An open cycle log, or none (no `--log`).
pub struct CycleLog {
    file: Option<(std::fs::File, PathBuf)>,
}

impl CycleLog {
    /// Creates `path` with the header for `joints` joints; `None`: no log.
    pub fn open(path: Option<&Path>, joints: usize) -> Result<Self, RobotError> {
        let Some(p) = path else {
            return Ok(Self { file: None });
        };
        let err = |e: std::io::Error| RobotError::Log {
            path: p.to_path_buf(),
            source: e,
        };
        let mut f = std::fs::File::create(p).map_err(err)?;
        f.write_all(Sample::csv_header(joints).as_bytes())
            .map_err(err)?;
        Ok(Self {
            file: Some((f, p.to_path_buf())),
        })
    }

    /// Appends one row.
    pub fn row(&mut self, sample: &Sample) -> Result<(), RobotError> {
        let Some((f, path)) = self.file.as_mut() else {
            return Ok(());
        };
        f.write_all(sample.csv_row().as_bytes())
            .map_err(|e| RobotError::Log {
                path: path.clone(),
                source: e,
            })
    }
}
