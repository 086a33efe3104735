//! wsnav-core integration tests: the filters' invariants as property tests, and the push API
//! fuzzed with arbitrary values.

mod fuzz;
mod properties;
mod snapshot;
