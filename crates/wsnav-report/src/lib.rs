//! wsnav-report: what a person reads after a run. One implementation for the CLI (`run
//! --report DIR`, `demo --report DIR`, the fleet's `OUT/index.html`) and Python
//! (`wsnav.run(..., report="DIR")`), so that both show the same verdict, table and charts.
//!
//! - [`report`]: [`report::Report`], the run's verdict ([`wsnav_run::verdict`]), the paper's
//!   outage table beside the accuracy while GNSS was used, every metric defined; as text,
//!   Markdown, JSON and an HTML page.
//! - [`plot`]: the report's charts and the report directory (`index.html`, the tables, one SVG
//!   per chart).
//! - [`fleet`]: the fleet's page (a row per log and per vehicle, the verdicts, radius trends,
//!   the error distribution per filter).
//! - [`sweep`]: the outage sweep's tables, chart and verdict, as a section of the run's page or
//!   a page of its own.
//! - [`html`]: one self-contained page of sections (title, text, tables, SVG): no script, no
//!   network; other commands add their sections ([`html::Section`]).
//! - [`svg`]: a small SVG chart (lines, points, markers, shaded spans, equal aspect).
//!
//! Time is integer nanoseconds on the log's clock; the charts' time axes are seconds from the
//! first stamp of the run.

pub mod fleet;
pub mod html;
pub mod plot;
pub mod report;
pub mod svg;
pub mod sweep;
