//! `--calibration-out FILE`: each filter's calibration at the end of the log (the smoothed
//! drive's in a smoothed run) as JSON ([`wsnav_io::calibration`]), FILE for one filter,
//! `FILE.<filter>.json` for each of more ([`crate::spec::calibration_path`]); staged and renamed
//! into place.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use wsnav_core::session::FilterKind;

use crate::output::{OutputError, Staged};
use crate::report::RunReport;
use crate::sink::{Sink, SinkError, SinkEstimate, staged_error};
use crate::spec::calibration_path;

/// Writes the calibrations when the run ends.
#[derive(Debug)]
pub struct CalibrationSink {
    file: PathBuf,
    kinds: Vec<FilterKind>,
    staged: Vec<(Staged, FilterKind)>,
}

impl CalibrationSink {
    /// Calibrations of `kinds` at `file` (see the module docs).
    pub fn new(file: &Path, kinds: &[FilterKind]) -> Self {
        Self { file: file.to_path_buf(), kinds: kinds.to_vec(), staged: Vec::new() }
    }

    /// The files it writes.
    pub fn paths(&self) -> Vec<PathBuf> {
        self.kinds.iter().map(|&k| calibration_path(&self.file, k, &self.kinds)).collect()
    }

    /// Rename the finished files into place; each file and its filter.
    pub fn commit(self) -> Result<Vec<(PathBuf, FilterKind)>, OutputError> {
        let mut written = Vec::new();
        for (s, kind) in self.staged {
            written.push((s.name().to_path_buf(), kind));
            s.commit()?;
        }
        Ok(written)
    }
}

impl Sink for CalibrationSink {
    fn estimate(&mut self, _e: &SinkEstimate<'_>) -> Result<(), SinkError> {
        Ok(())
    }

    fn finish(&mut self, report: &RunReport) -> Result<(), SinkError> {
        for f in &report.filters {
            let path = calibration_path(&self.file, f.kind(), &self.kinds);
            let Some(c) = f.calibration() else {
                return Err(SinkError::Write {
                    file: path,
                    topic: None,
                    what: format!(
                        "--calibration-out: {} never initialised (no GNSS fix and course): no calibration to write",
                        f.kind().name()
                    ),
                });
            };
            let staged = Staged::create(&path).map_err(staged_error)?;
            let mut file = staged.file().map_err(staged_error)?;
            file.write_all(wsnav_io::calibration::to_json(c).as_bytes()).map_err(|source| SinkError::Io {
                file: path.clone(),
                action: "write",
                source,
            })?;
            self.staged.push((staged, f.kind()));
        }
        Ok(())
    }
}
