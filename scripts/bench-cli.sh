#!/usr/bin/env bash
# The CLI benchmark of docs/cli.md: a simulated 1-hour drive (1 kHz wheels, 100 Hz gyro, 10 Hz
# GNSS fix and velocity, ~4 M messages), `wsnav-cli run --filter both` against the floor
# (mcap_floor: decompress and visit every message with the mcap crate alone), in the same run.
# Prints both times, their ratio, the real-time factor and the peak RSS.
#
#   scripts/bench-cli.sh            # uses hyperfine when installed (apt-get install hyperfine)
#   RUNS=10 scripts/bench-cli.sh
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-5}
DIR=target/bench
LOG=$DIR/hour.mcap
mkdir -p "$DIR"
cargo build --release -q -p wsnav-cli --bin wsnav-cli
cargo build --release -q -p wsnav-benches --bin mcap_floor
CLI=target/release/wsnav-cli
FLOOR=target/release/mcap_floor
if [ ! -s "$LOG" ]; then
    echo "simulating the 1-hour drive into $LOG ..." >&2
    "$CLI" simulate --scenario garage --seed 1 --duration 3600 --out "$LOG" >&2
fi
RUN=("$CLI" run "$LOG" --filter both --csv "$DIR/hour.csv")
median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
if command -v hyperfine >/dev/null; then
    hyperfine --warmup 1 --runs "$RUNS" --export-json "$DIR/hyperfine.json" \
        -n floor "$FLOOR $LOG" -n "run --filter both" "${RUN[*]}" >&2
    read -r floor run < <(python3 -c "
import json; r = json.load(open('$DIR/hyperfine.json'))['results']
print(r[0]['median'], r[1]['median'])")
else
    floor=$(for _ in $(seq "$RUNS"); do /usr/bin/time -f %e "$FLOOR" "$LOG" 2>&1 >/dev/null | tail -1; done | median)
    run=$(for _ in $(seq "$RUNS"); do /usr/bin/time -f %e "${RUN[@]}" 2>&1 >/dev/null | tail -1; done | median)
fi
rss_kb=$(/usr/bin/time -f %M "${RUN[@]}" 2>&1 >/dev/null | tail -1)
messages=$("$FLOOR" "$LOG" | awk '{print $1}')
python3 - "$floor" "$run" "$rss_kb" "$messages" <<'PY'
import sys
floor, run, rss_kb, n = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
print(f"messages:              {n}")
print(f"floor (mcap alone):    {floor:.3f} s (median)")
print(f"run --filter both:     {run:.3f} s (median)")
print(f"ratio to the floor:    {run / floor:.2f}x (goal <= 2x, aim 1.5x)")
print(f"real-time factor:      {3600 / run:.0f}x (goal >= 1000x)")
print(f"peak RSS:              {rss_kb / 1024:.1f} MB (goal < 100 MB)")
PY
