//! Outputs of a run: the engine pushes, the sink decides (ripgrep's searcher and its printers).
//!
//! A [`Sink`] has one required method, [`Sink::estimate`], called with every estimate of every
//! filter in one order: by stamp, equal stamps in filter order (see [`crate::engine`]); the
//! others have defaults that do nothing. The engine never knows an output format; a face only
//! picks sinks:
//!
//! - [`csv::CsvSink`] (`--csv`), [`foxglove::FoxgloveSink`] (`--out`, feature `write`),
//!   [`events::EventsSink`] (`--events`), [`calibration::CalibrationSink`]
//!   (`--calibration-out`): files, each written to a [`crate::output::Staged`] file and renamed
//!   into place when the run ends;
//! - [`columns::ColumnsSink`]: the estimates as columns (Python's arrays);
//! - [`series::SeriesSink`]: what the report plots (estimates at the output rate, errors).

use wsnav_core::metrics::PoseError;
use wsnav_core::session::{FilterKind, Output};
use wsnav_core::tyre::TyreEvent;

use crate::report::RunReport;

pub mod calibration;
pub mod columns;
pub mod csv;
pub mod events;
#[cfg(feature = "write")]
pub mod foxglove;
pub mod series;

/// An output's failure.
pub type SinkError = wsnav_io::Error;

/// One estimate handed to the sinks.
#[derive(Clone, Copy, Debug)]
pub struct SinkEstimate<'a> {
    /// The filter.
    pub kind: FilterKind,
    /// The estimate, with its geodetic position, output frame, NIS and full state (smoothed in a
    /// smoothed run).
    pub output: &'a Output,
    /// In a smoothed run, the forward pass's estimate of the same epoch.
    pub forward: Option<&'a Output>,
}

/// Where a run's results go.
pub trait Sink {
    /// One estimate (in stamp order, equal stamps in filter order).
    fn estimate(&mut self, estimate: &SinkEstimate<'_>) -> Result<(), SinkError>;

    /// The error of filter `kind` against the reference inside the outage (GNSS or truth), as
    /// the filter computes it.
    fn pose_error(&mut self, _kind: FilterKind, _error: &PoseError) -> Result<(), SinkError> {
        Ok(())
    }

    /// A tyre event of filter `kind` (with [`crate::RunSpec::tyre_events`]).
    fn tyre_event(&mut self, _kind: FilterKind, _event: &TyreEvent) -> Result<(), SinkError> {
        Ok(())
    }

    /// The run is over: `report` is what it did. A file sink flushes here (the engine renames its
    /// file into place after this returns `Ok`).
    fn finish(&mut self, _report: &RunReport) -> Result<(), SinkError> {
        Ok(())
    }
}

/// An output error of a staged file as a sink error.
pub(crate) fn staged_error(e: crate::output::OutputError) -> SinkError {
    match e {
        crate::output::OutputError::Io { file, action, source } => SinkError::Io { file, action, source },
        other => SinkError::Write { file: std::path::PathBuf::new(), topic: None, what: other.to_string() },
    }
}
