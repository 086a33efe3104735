//! What the report plots, per filter: the estimates at the output rate (the forward ones in a
//! smoothed run) and the errors against the reference; the engine moves them into each
//! [`crate::report::FilterReport::series`] (with the GNSS and truth tracks the filter kept).

use wsnav_core::Estimate;
use wsnav_core::metrics::PoseError;
use wsnav_core::session::FilterKind;

use crate::sink::{Sink, SinkError, SinkEstimate};

/// Collects the report's series.
#[derive(Debug, Default)]
pub struct SeriesSink {
    /// Per filter: estimates and errors.
    pub by_filter: Vec<(FilterKind, Vec<Estimate>, Vec<PoseError>)>,
}

impl SeriesSink {
    fn slot(&mut self, kind: FilterKind) -> &mut (FilterKind, Vec<Estimate>, Vec<PoseError>) {
        let i = if let Some(i) = self.by_filter.iter().position(|(k, ..)| *k == kind) {
            i
        } else {
            self.by_filter.push((kind, Vec::new(), Vec::new()));
            self.by_filter.len() - 1
        };
        &mut self.by_filter[i]
    }
}

impl Sink for SeriesSink {
    fn estimate(&mut self, e: &SinkEstimate<'_>) -> Result<(), SinkError> {
        self.slot(e.kind).1.push(e.forward.unwrap_or(e.output).estimate);
        Ok(())
    }

    fn pose_error(&mut self, kind: FilterKind, error: &PoseError) -> Result<(), SinkError> {
        self.slot(kind).2.push(*error);
        Ok(())
    }
}
