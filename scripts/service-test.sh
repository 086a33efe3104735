#!/usr/bin/env bash
# The service's load and fault test (docs/service.md): a mosquitto on a free 127.0.0.1 port, the
# service, and the load generator (simulated drives), twice: a clean run (counts, lag, memory)
# and a run with the service killed by SIGKILL and the broker restarted mid-stream (estimates
# compared with the clean run's). All traffic on 127.0.0.1; bounded in count and time.
#
#   scripts/service-test.sh [VEHICLES [SECONDS [LOAD OPTIONS...]]]
#
# Defaults: 1000 vehicles, 60 s of drive time, each vehicle publishing a batch a second (100 Hz
# wheels, 50 Hz gyro, 10 Hz GNSS: about 4.1 kB), one estimate a second. Load options (see
# wsnav-serve-load --help): --batch-ms 100 --estimate-hz 10 for ten batches and ten estimates a
# second per vehicle (20,000 messages a second at 1,000 vehicles: more than this 2-core machine
# carries in real time), --speed 0 for as fast as it goes, --distinct-drives 0 for a simulated
# drive per vehicle.
#
# Prints one last line:
#   service: V vehicles, M messages in, E estimates out, lost L, p99 lag N ms, N KiB per vehicle, resumed after kill -9: max difference X m
# Without mosquitto (and no way to install it) it says so and exits 0.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
export CARGO_TERM_COLOR="${CARGO_TERM_COLOR:-never}"
vehicles="${1:-1000}"
seconds="${2:-60}"
shift $(( $# < 2 ? $# : 2 ))
load_options=("$@")
[ ${#load_options[@]} -eq 0 ] && load_options=(--batch-ms 1000 --estimate-hz 1)

mosquitto="${WSNAV_MOSQUITTO:-$(command -v mosquitto || true)}"
[ -z "$mosquitto" ] && [ -x /usr/sbin/mosquitto ] && mosquitto=/usr/sbin/mosquitto
if [ -z "$mosquitto" ]; then
    echo "service-test: mosquitto not found; installing it (apt-get install -y mosquitto)"
    if command -v apt-get >/dev/null && { [ "$(id -u)" = 0 ] || command -v sudo >/dev/null; }; then
        sudo=""; [ "$(id -u)" = 0 ] || sudo=sudo
        { $sudo apt-get install -y mosquitto >/dev/null 2>&1 ||
            { $sudo apt-get update >/dev/null 2>&1 && $sudo apt-get install -y mosquitto >/dev/null 2>&1; }; } || true
    fi
    mosquitto="$(command -v mosquitto || true)"
    [ -z "$mosquitto" ] && [ -x /usr/sbin/mosquitto ] && mosquitto=/usr/sbin/mosquitto
fi
if [ -z "$mosquitto" ]; then
    echo "service-test: skipped: mosquitto is not installed and could not be installed"
    exit 0
fi
# Debian's package starts a system broker on port 1883; this test does not use it (its own
# broker is on a free port).

cargo build --release -p wsnav-serve --bins
dir="$(mktemp -d "${TMPDIR:-/tmp}/wsnav-service-test.XXXXXX")"
trap 'rm -rf "$dir"' EXIT
start=$(date +%s)
set +e
timeout 600 "$CARGO_TARGET_DIR/release/wsnav-serve-load" \
    --vehicles "$vehicles" --seconds "$seconds" --dir "$dir" "${load_options[@]}" \
    --mosquitto "$mosquitto" --service "$CARGO_TARGET_DIR/release/wsnav-serve" | tee "$dir/load.out"
status=${PIPESTATUS[0]}
set -e
echo "service-test: $(( $(date +%s) - start )) s (after the build)"
tail -n 1 "$dir/load.out" | grep -q '^service: ' || { echo "service-test: the load generator failed (exit $status)"; exit 1; }
tail -n 1 "$dir/load.out"
exit "$status"
