//! Proptest-driven fuzzing (cargo-fuzz needs nightly plus libFuzzer; this runs on stable, in
//! `cargo test`): the CDR decoders and `McapSource` over mutated logs, and the text inputs
//! (candump, NMEA, CAN frames through a DBC). The filters' push API
//! has its own target in `crates/wsnav-core/tests/integration/fuzz.rs`.
//!
//! The case count is `PROPTEST_CASES` (default 64, so `cargo test` stays fast); `scripts/fuzz.sh`
//! runs every target with thousands of cases. Every failure found is kept as a named
//! regression test next to its target.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

mod cdr;
mod mcap;
mod text;

/// Cases per property: `PROPTEST_CASES`, default 64.
pub fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)
}

/// The seed: `PROPTEST_SEED` (a number, or `random`); a fixed default, so that `cargo test` in CI
/// checks the same cases every run while `scripts/fuzz.sh` explores new ones.
pub fn seed() -> RngSeed {
    match std::env::var("PROPTEST_SEED").as_deref() {
        Ok("random") => RngSeed::Random,
        Ok(v) => v.parse().unwrap_or(RngSeed::Fixed(DEFAULT_SEED)),
        Err(_) => RngSeed::Fixed(DEFAULT_SEED),
    }
}

const DEFAULT_SEED: u64 = 0x005E_ED0F_3A5D;

/// The proptest configuration of every target: `cases()` cases from `seed()`, no persistence
/// files (failures become named regression tests instead).
pub fn config() -> Config {
    Config { cases: cases(), failure_persistence: None, rng_seed: seed(), ..Config::default() }
}

/// Values that break arithmetic.
pub const SPECIAL_F64: [f64; 14] = [
    f64::NAN,
    -f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    -f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    0.0,
    -0.0,
    1e300,
    -1e300,
];

/// Any f64: mostly plausible, often special, sometimes any bit pattern.
pub fn wild_f64(plausible: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -plausible..plausible,
        1 => prop::sample::select(SPECIAL_F64.to_vec()),
        1 => any::<u64>().prop_map(f64::from_bits),
    ]
}
