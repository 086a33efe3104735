//! wsnav-cli integration tests at the process boundary (`CARGO_BIN_EXE_wsnav-cli`): one binary,
//! one module per area. The library's own tests (sources, sinks, fuzzing) are in
//! `crates/wsnav-io/tests/integration/`.

mod can;
mod cli;
mod faults;
mod fleet;
mod hostile;
mod outputs;
mod selfcheck;
mod silent;
mod smooth_events;
mod sweep;
mod util;
