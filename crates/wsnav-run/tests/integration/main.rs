//! wsnav-run's integration tests: runs over simulated logs written in memory-backed temp
//! files (the engine's order, its outputs, what it says when nothing comes out).

mod engine;
mod golden;
mod util;
