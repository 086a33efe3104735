//! `--events`: tyre events as JSON lines ([`wsnav_io::events`]), each filter's in time order,
//! filters in output order; staged and renamed into place.

use std::path::Path;

use crate::output::{OutputError, Staged};
use crate::report::RunReport;
use crate::sink::{Sink, SinkError, SinkEstimate, staged_error};

/// Writes the run's tyre events at its end.
#[derive(Debug)]
pub struct EventsSink {
    staged: Staged,
}

impl EventsSink {
    /// An events file at `path`.
    pub fn create(path: &Path) -> Result<Self, OutputError> {
        Ok(Self { staged: Staged::create(path)? })
    }

    /// Rename the finished file into place.
    pub fn commit(self) -> Result<(), OutputError> {
        self.staged.commit()
    }
}

impl Sink for EventsSink {
    fn estimate(&mut self, _e: &SinkEstimate<'_>) -> Result<(), SinkError> {
        Ok(())
    }

    fn finish(&mut self, report: &RunReport) -> Result<(), SinkError> {
        let mut w = wsnav_io::events::EventsWriter::new(
            self.staged.name(),
            self.staged.file().map_err(staged_error)?,
        );
        for f in &report.filters {
            for e in &f.events {
                w.write(f.kind().name(), e)?;
            }
        }
        w.finish()?;
        Ok(())
    }
}
