//! wsnav-core integration tests: the paper's claims on simulated drives, and the filters'
//! invariants as property tests. Run in release (`cargo test --release`): each scenario is a
//! few hundred thousand 1 kHz wheel samples.

mod consistency;
mod hostile;
mod properties;
mod scenarios;
