#!/usr/bin/env bash
# Every test of the project, on a fresh machine: Rust (fmt, clippy, unit, integration, property
# and doc tests, wsnav-io's pure-Rust build, the no_std proof, a demo smoke run, the firmware under QEMU, the MQTT service's load test) then Python (a .venv with maturin, numpy,
# pytest; the extension built into it; pytest). One shared cargo target directory, release
# profile throughout, so everything is compiled once.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"

# Each step's start is stamped with the seconds since the script began (bash's SECONDS), so a
# CI log shows where its time went.
step() { printf '\n== [%ds] %s\n' "$SECONDS" "$*"; }

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy (pedantic, -D warnings)"
cargo clippy --workspace --all-targets --release -- -D warnings

step "cargo test (release)"
cargo test --workspace --release

step "wsnav-io without default features (no writers; zstd through ruzstd, not libzstd)"
# Only wsnav-io (and wsnav-py, checked) recompile: the rest comes from the steps above.
cargo clippy -p wsnav-io --no-default-features --lib --release -- -D warnings
cargo clippy -p wsnav-io --no-default-features --all-targets --release -- -D warnings
cargo clippy -p wsnav-py --no-default-features --release -- -D warnings
cargo test -p wsnav-io --no-default-features --release

step "the Python build compiles no CLI-only crate (nor the mcap crate and its lz4)"
cli_only=$(cargo tree -p wsnav-py -e normal,build --prefix none | awk '{print $1}' | sort -u | grep -E '^(clap|clap_builder|plotters|indicatif|wsnav-cli|mcap|lz4|lz4-sys|binrw)$' || true)
if [ -n "$cli_only" ]; then
    echo "wsnav-py builds crates the wheel does not need: $cli_only" >&2
    exit 1
fi

step "no_std proof: wsnav-core in a #![no_std] staticlib, built alone with panic=abort"
CARGO_TARGET_DIR="$CARGO_TARGET_DIR/nostd" cargo build --manifest-path crates/nostd-check/Cargo.toml --release

step "demo smoke run"
# The binary the tests just built (cargo run would rebuild it with wsnav-cli's own feature set).
"$CARGO_TARGET_DIR/release/wsnav-cli" demo > /dev/null

step "firmware: the filters on a Cortex-M4F under QEMU (skips with a message where the target or qemu cannot be had)"
scripts/embedded.sh

step "the service under load and faults: mosquitto on 127.0.0.1, 1,000 vehicles, kill -9, a broker restart (skips with a message without mosquitto)"
scripts/service-test.sh

step "Python"
scripts/python-tests.sh

printf '\n== [%ds] all tests passed\n' "$SECONDS"
