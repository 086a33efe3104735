//! wsnav-cli integration tests: one binary, one module per area.

mod chunks;
mod cli;
mod corrupt;
mod foreign;
mod foxglove;
mod fuzz;
mod hostile;
mod roundtrip;
mod speed;
mod util;
