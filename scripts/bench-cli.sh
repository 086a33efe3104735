#!/usr/bin/env bash
# The CLI benchmark of docs/cli.md: a simulated 1-hour drive (1 kHz wheels, 100 Hz gyro, 10 Hz
# GNSS fix and velocity, ~4 M messages), `wsnav-cli run --filter both` against the floor
# (mcap_floor: decompress and visit every message with the mcap crate alone), in the same run.
#
# The runs are interleaved (floor, run, run on one core; RUNS rounds), so that the drift of a
# shared machine hits all of them alike; the ratio is the median of the per-round ratios. Prints
# the medians, the ratios, the real-time factor and the peak RSS. "One core" pins the run to
# CPU 0 with taskset (the chunk, reader and filter threads then share it).
#
#   scripts/bench-cli.sh            # 5 rounds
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
ONE=()
command -v taskset >/dev/null && ONE=(taskset -c 0)
rss_kb=$(/usr/bin/time -f %M "${RUN[@]}" 2>&1 >/dev/null | tail -1)
messages=$("$FLOOR" "$LOG" | awk '{print $1}')
python3 - "$RUNS" "$rss_kb" "$messages" "$FLOOR $LOG" "${RUN[*]}" "${ONE[*]:+${ONE[*]} ${RUN[*]}}" <<'PY'
import statistics, subprocess, sys, time

runs, rss_kb, n = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
commands = {"floor": sys.argv[4], "run": sys.argv[5]}
if sys.argv[6]:
    commands["one core"] = sys.argv[6]

def timed(command):
    start = time.perf_counter()
    subprocess.run(command, shell=True, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start

for command in commands.values():  # warm-up: page cache, CPU frequency
    timed(command)
times = {name: [] for name in commands}
for _ in range(runs):
    for name, command in commands.items():
        times[name].append(timed(command))
median = {name: statistics.median(t) for name, t in times.items()}
ratio = {name: statistics.median(t / f for t, f in zip(times[name], times["floor"])) for name in commands}
print(f"messages:              {n}")
print(f"rounds:                {runs} (interleaved)")
print(f"floor (mcap alone):    {median['floor']:.3f} s (median)")
print(f"run --filter both:     {median['run']:.3f} s (median)")
print(f"ratio to the floor:    {ratio['run']:.2f}x (median of per-round ratios; goal <= 2x, aim 1.5x)")
print(f"real-time factor:      {3600 / median['run']:.0f}x (goal >= 1000x)")
print(f"peak RSS:              {rss_kb / 1024:.1f} MB (goal < 100 MB)")
if "one core" in median:
    one = median["one core"]
    print(f"on one core (taskset): {one:.3f} s (median), {ratio['one core']:.2f}x the floor, {3600 / one:.0f}x real time")
PY
