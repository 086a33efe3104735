//! `--out`: estimates as MCAP for Foxglove ([`wsnav_io::FoxgloveWriter`]), tyre events as
//! `foxglove.Log` messages; staged and renamed into place.

use std::path::Path;

use wsnav_io::FoxgloveWriter;
use wsnav_io::foxglove::LogLevel;

use crate::output::{OutputError, Staged};
use crate::report::RunReport;
use crate::sink::{Sink, SinkError, SinkEstimate, staged_error};

/// Writes every estimate on its filter's Foxglove channels.
#[derive(Debug)]
pub struct FoxgloveSink {
    staged: Staged,
    writer: Option<FoxgloveWriter>,
}

impl FoxgloveSink {
    /// A Foxglove MCAP at `path`.
    pub fn create(path: &Path) -> Result<Self, SinkError> {
        let staged = Staged::create(path).map_err(staged_error)?;
        let writer = FoxgloveWriter::new(path, staged.file().map_err(staged_error)?)?;
        Ok(Self { staged, writer: Some(writer) })
    }

    /// Rename the finished file into place.
    pub fn commit(self) -> Result<(), OutputError> {
        self.staged.commit()
    }
}

impl Sink for FoxgloveSink {
    fn estimate(&mut self, e: &SinkEstimate<'_>) -> Result<(), SinkError> {
        let Some(w) = self.writer.as_mut() else { return Ok(()) };
        w.write(e.kind.name(), e.output)?;
        if let Some(f) = e.forward {
            w.write_forward(e.kind.name(), f)?;
        }
        Ok(())
    }

    fn finish(&mut self, report: &RunReport) -> Result<(), SinkError> {
        let Some(mut w) = self.writer.take() else { return Ok(()) };
        for f in &report.filters {
            let name = f.kind().name();
            for e in &f.events {
                let level = if e.kind == wsnav_core::tyre::TyreEventKind::RadiiNotObservable {
                    LogLevel::Info
                } else {
                    LogLevel::Warning
                };
                w.write_log(e.stamp_ns, level, name, &wsnav_io::events::event_text(name, e))?;
            }
        }
        w.finish()
    }
}
