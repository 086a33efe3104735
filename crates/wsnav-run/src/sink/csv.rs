//! `--csv`: the estimate CSV ([`wsnav_io::csv::EstimateCsv`]), staged and renamed into place.

use std::fs::File;
use std::path::Path;

use wsnav_core::session::FilterKind;
use wsnav_io::csv::EstimateCsv;

use crate::output::{OutputError, Staged};
use crate::report::RunReport;
use crate::sink::{Sink, SinkError, SinkEstimate};

/// Writes every estimate as a CSV row.
#[derive(Debug)]
pub struct CsvSink {
    staged: Staged,
    csv: Option<EstimateCsv<File>>,
}

impl CsvSink {
    /// A CSV at `path` for `kinds` (`smoothed`: with the forward columns).
    pub fn create(path: &Path, kinds: &[FilterKind], smoothed: bool) -> Result<Self, OutputError> {
        let staged = Staged::create(path)?;
        let csv = EstimateCsv::new(path, staged.file()?, kinds, smoothed);
        Ok(Self { staged, csv: Some(csv) })
    }

    /// Rename the finished file into place.
    pub fn commit(self) -> Result<(), OutputError> {
        self.staged.commit()
    }
}

impl Sink for CsvSink {
    fn estimate(&mut self, e: &SinkEstimate<'_>) -> Result<(), SinkError> {
        match self.csv.as_mut() {
            Some(c) => c.write(e.kind, e.output, e.forward),
            None => Ok(()),
        }
    }

    fn finish(&mut self, _report: &RunReport) -> Result<(), SinkError> {
        if let Some(c) = self.csv.take() {
            c.finish()?;
        }
        Ok(())
    }
}
