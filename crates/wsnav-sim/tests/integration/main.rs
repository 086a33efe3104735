//! wsnav-sim integration tests: the paper's claims on simulated drives, the filters' consistency
//! and their behaviour under hostile measurement sequences. Run in release (`cargo test
//! --release`): each scenario is a few hundred thousand 1 kHz wheel samples.

mod consistency;
mod geometry;
mod hostile;
mod latency;
mod paper_bits;
mod routes;
mod scalar;
mod scenarios;
mod selfcheck;
mod sensors;
mod smoother;
mod snapshot;
mod tyre;
mod warm;
