//! wsnav-io integration tests: one binary, one module per area. The tests that run the
//! `wsnav-cli` binary are in `crates/wsnav-cli/tests/integration/`.

mod bursts;
mod chunks;
mod comma2k19;
mod corrupt;
mod foreign;
mod foxglove;
mod fuzz;
mod roundtrip;
mod speed;
mod stamps;
mod util;
