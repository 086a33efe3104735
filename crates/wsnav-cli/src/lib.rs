//! What the `wsnav-cli` binary is built from, apart from its argument parsing: the `run` loop
//! and the report. Log reading and writing live in [`wsnav_io`], the filters in [`wsnav_core`].
//!
//! - [`pipeline`]: the `run` loop, a reader thread feeding one [`wsnav_core::session::Session`]
//!   per filter from a [`wsnav_io::Source`].
//! - [`report`] and [`plot`]: the paper's table beside the paper's numbers, and SVG plots.
//!
//! Time is integer nanoseconds; the measurement time is the message's header stamp.

pub mod fleet;
pub mod pipeline;
pub mod plot;
pub mod report;
