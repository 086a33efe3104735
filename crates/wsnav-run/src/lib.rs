//! wsnav-run: the run engine. Every face (the CLI's `run`, Python's `wsnav.run`, Dask, the
//! fleet pool) builds a [`RunSpec`] and calls [`run`] (or [`run_source`] with measurements of
//! its own), picking [`Sink`]s for the outputs; the rules of a run (the outage window, which
//! sensors a filter needs, the default filters, the configuration's precedence, a warning's
//! text) are written once, here.
//!
//! - [`spec`]: [`RunSpec`] and its options ([`spec::DEFAULT_FILTERS`], `both`/`all`, the outage
//!   window, [`spec::resolve_config`], the option table [`spec::OPTIONS`]).
//! - [`engine`]: the reader thread, one thread per filter over a
//!   [`wsnav_core::session::Session`], the sinks fed on the caller's thread.
//! - [`sink`]: the [`Sink`] trait (one required method, [`Sink::estimate`]) and the outputs:
//!   CSV, Foxglove MCAP (feature `write`), tyre events, calibrations, columns (Python), series
//!   (the CLI's report).
//! - [`report`]: [`RunReport`], what a run did; [`warning`]: its warnings as one typed list.
//! - [`output`]: outputs that never destroy data: every output path checked against every input
//!   and every other output before anything is written, each written to a temporary file and
//!   renamed into place.
//! - [`memory`]: measurements held in memory (Python's drives) as a source.
//! - [`fleet`]: many logs: which, their folders, identical drives, vehicles, the summary.
//! - `simulate` (feature `sim`): the simulator's options as every face takes them.
//! - [`sweep`]: software outages of several lengths slid across one log, scored, on all cores.
//! - [`verdict`]: which filter to trust, in one sentence backed by its numbers.
//! - [`error`]: [`RunError`], one typed error for every face.
//!
//! Time is integer nanoseconds; a measurement's time is its header stamp.
//!
//! ```no_run
//! use wsnav_run::{Input, NoProgress, RunSpec, Sink, sink::csv::CsvSink};
//! let mut spec = RunSpec::new(Input::Log("drive.mcap".into()), Default::default());
//! spec.outputs.csv = Some("drive.csv".into());
//! let report = wsnav_run::run(&spec, &mut [], &mut NoProgress)?;
//! for w in report.warnings() {
//!     eprintln!("warning: {w}");
//! }
//! # Ok::<(), wsnav_run::RunError>(())
//! ```

pub mod engine;
pub mod error;
pub mod finding;
pub mod fleet;
pub mod memory;
pub mod output;
pub mod report;
#[cfg(feature = "sim")]
pub mod simulate;
pub mod sink;
pub mod spec;
pub mod sweep;
pub mod verdict;
pub mod warning;

pub use engine::{NoProgress, Opened, Progress, open_input, run, run_source};
pub use error::{ErrorClass, RunError};
pub use report::{FilterReport, RunReport};
pub use sink::{Sink, SinkEstimate};
pub use spec::{FilterChoice, Input, OutageSpec, RunSpec};
pub use verdict::Verdict;
pub use warning::Warning;
