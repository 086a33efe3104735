//! What the `wsnav-cli` binary is built from, apart from its argument parsing: the report and
//! its plots, the fleet summary as Parquet. The run itself is the engine's ([`wsnav_run`]), log
//! reading and writing [`wsnav_io`]'s, the filters [`wsnav_core`]'s.
//!
//! - [`report`] and [`plot`]: the report (verdict, table, definitions, charts, the HTML page):
//!   [`wsnav_report`]'s, which Python shares; re-exported here.
//! - [`fleet`]: the fleet summary as Parquet; `parquet`: the estimates as Parquet (`run --parquet`).
//!
//! Time is integer nanoseconds; the measurement time is the message's header stamp.

pub mod fleet;
#[cfg(feature = "parquet")]
pub mod parquet;
pub use wsnav_report::{html, plot, report, svg};
