#!/usr/bin/env bash
# The CLI benchmark of docs/cli.md: a simulated 1-hour drive (1 kHz wheels, 100 Hz gyro, 10 Hz
# GNSS fix and velocity, ~4 M messages), `wsnav-cli run --filter both` against the floor
# (mcap_floor: decompress and visit every message with the mcap crate alone), in the same run.
# Prints both times, their ratio, the real-time factor and the peak RSS; with taskset, the same
# run pinned to one core too (the reader, chunk and filter threads then share it).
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
ONE=()
command -v taskset >/dev/null && ONE=(taskset -c 0)
if command -v hyperfine >/dev/null; then
    names=(-n floor "$FLOOR $LOG" -n "run --filter both" "${RUN[*]}")
    [ ${#ONE[@]} -gt 0 ] && names+=(-n "run --filter both, one core" "${ONE[*]} ${RUN[*]}")
    hyperfine --warmup 1 --runs "$RUNS" --export-json "$DIR/hyperfine.json" "${names[@]}" >&2
    read -r floor run one < <(python3 -c "
import json; r = json.load(open('$DIR/hyperfine.json'))['results']
print(r[0]['median'], r[1]['median'], r[2]['median'] if len(r) > 2 else 0)")
else
    timed() { for _ in $(seq "$RUNS"); do /usr/bin/time -f %e "$@" 2>&1 >/dev/null | tail -1; done | median; }
    floor=$(timed "$FLOOR" "$LOG")
    run=$(timed "${RUN[@]}")
    one=0
    [ ${#ONE[@]} -gt 0 ] && one=$(timed "${ONE[@]}" "${RUN[@]}")
fi
rss_kb=$(/usr/bin/time -f %M "${RUN[@]}" 2>&1 >/dev/null | tail -1)
messages=$("$FLOOR" "$LOG" | awk '{print $1}')
python3 - "$floor" "$run" "$rss_kb" "$messages" "$one" <<'PY'
import sys
floor, run, rss_kb, n, one = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
print(f"messages:              {n}")
print(f"floor (mcap alone):    {floor:.3f} s (median)")
print(f"run --filter both:     {run:.3f} s (median)")
print(f"ratio to the floor:    {run / floor:.2f}x (goal <= 2x, aim 1.5x)")
print(f"real-time factor:      {3600 / run:.0f}x (goal >= 1000x)")
print(f"peak RSS:              {rss_kb / 1024:.1f} MB (goal < 100 MB)")
if one > 0:
    print(f"on one core (taskset): {one:.3f} s (median), {one / floor:.2f}x the floor, {3600 / one:.0f}x real time")
PY
