//! What the `wsnav-cli` binary is built from, apart from its argument parsing: the report and
//! its plots, the fleet summary as Parquet. The run itself is the engine's ([`wsnav_run`]), log
//! reading and writing [`wsnav_io`]'s, the filters [`wsnav_core`]'s.
//!
//! - [`report`] and [`plot`]: the paper's table beside the paper's numbers, and SVG plots (the
//!   plots draw a report; the report knows no plot).
//! - [`fleet`]: the fleet summary as Parquet.
//!
//! Time is integer nanoseconds; the measurement time is the message's header stamp.

pub mod fleet;
pub mod plot;
pub mod report;
