#!/usr/bin/env bash
# Bounded fuzzing of the input paths (see docs/hostile-input.md).
#
#   scripts/fuzz.sh                 # proptest byte fuzzing, 5000 cases per target (a few minutes)
#   CASES=20000 scripts/fuzz.sh     # longer
#   LIBFUZZER_SECONDS=60 scripts/fuzz.sh   # also libFuzzer (cargo-fuzz + a nightly toolchain), 60 s per target
#
# Stage 1 (always; stable Rust): the proptest targets in crates/wsnav-io/tests/integration/fuzz/
# (CDR decoders, McapSource over mutated logs, candump/NMEA/CAN text) and crates/wsnav-core/tests/integration/fuzz.rs
# (the filters' push API) with PROPTEST_CASES=$CASES, under `timeout` ($TIMEOUT s, default 900).
# `cargo test` runs the same targets with 64 cases.
# Stage 2 (only with LIBFUZZER_SECONDS > 0, `cargo +nightly` and `cargo fuzz` on PATH): a
# throwaway cargo-fuzz crate in a temp directory with coverage-guided targets for
# `decode::measurement_from_cdr` and `McapSource` (open + iterate), each run for
# LIBFUZZER_SECONDS. A crash leaves its input under that directory's artifacts/ and fails the
# script; turn it into a named regression test with the input in crates/wsnav-io/tests/fixtures/.
# RSS is limited to 2 GB and single allocations to 512 MB (the record limit is 256 MB).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
cases="${CASES:-5000}"
limit="${TIMEOUT:-900}"
seconds="${LIBFUZZER_SECONDS:-0}"

echo "== proptest fuzz targets, $cases cases each (timeout ${limit} s)"
start=$(date +%s)
PROPTEST_CASES="$cases" PROPTEST_SEED="${PROPTEST_SEED:-random}" timeout "$limit" \
    cargo test --release -p wsnav-io -p wsnav-core --test integration fuzz:: -- --include-ignored
echo "== proptest fuzz targets: $(( $(date +%s) - start )) s"

if [ "$seconds" -gt 0 ]; then
    if ! cargo +nightly --version >/dev/null 2>&1 || ! command -v cargo-fuzz >/dev/null 2>&1; then
        echo "== libFuzzer stage skipped: needs a nightly toolchain and cargo-fuzz (cargo install cargo-fuzz)"
        exit 0
    fi
    dir="${LIBFUZZER_DIR:-$(mktemp -d)}"
    mkdir -p "$dir/fuzz_targets"
    cat > "$dir/Cargo.toml" <<TOML
[package]
name = "wsnav-libfuzz"
version = "0.0.0"
publish = false
edition = "2024"

[package.metadata]
cargo-fuzz = true

[dependencies]
libfuzzer-sys = "0.4"
wsnav-io = { path = "$root/crates/wsnav-io" }

[[bin]]
name = "cdr"
path = "fuzz_targets/cdr.rs"
test = false
doc = false
bench = false

[[bin]]
name = "mcap"
path = "fuzz_targets/mcap.rs"
test = false
doc = false
bench = false

[workspace]
TOML
    cat > "$dir/fuzz_targets/cdr.rs" <<'RS'
#![no_main]
use libfuzzer_sys::fuzz_target;
use wsnav_io::decode::{DecodeConfig, measurement_from_cdr};
use wsnav_io::schema::MessageType;

fuzz_target!(|data: &[u8]| {
    let c = DecodeConfig::default();
    for kind in MessageType::ALL {
        let _ = measurement_from_cdr(kind, data, &c);
    }
});
RS
    cat > "$dir/fuzz_targets/mcap.rs" <<'RS'
#![no_main]
use libfuzzer_sys::fuzz_target;
use wsnav_io::{McapSource, TopicConfig};

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("wsnav-libfuzz-{}.mcap", std::process::id()));
    std::fs::write(&path, data).unwrap();
    if let Ok(source) = McapSource::open(&path, &TopicConfig::default()) {
        for (i, _) in source.enumerate() {
            assert!(i < 10_000_000, "iteration does not end");
        }
    }
});
RS
    # Seed the MCAP corpus with the fixtures (valid logs the mutator starts from).
    mkdir -p "$dir/corpus/mcap" "$dir/corpus/cdr"
    cp crates/wsnav-io/tests/fixtures/*.mcap "$dir/corpus/mcap/" 2>/dev/null || true
    for target in cdr mcap; do
        echo "== libFuzzer $target, ${seconds} s ($dir)"
        (cd "$dir" && cargo +nightly fuzz run --fuzz-dir . --target-dir "$dir/target" "$target" \
            "corpus/$target" -- -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=512 -max_len=1048576)
    done
fi
