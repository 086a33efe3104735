//! wsnav-core integration tests: the filters' invariants as property tests.

mod properties;
