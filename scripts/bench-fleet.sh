#!/usr/bin/env bash
# The fleet benchmark of docs/fleet.md: LOGS simulated garage drives of DURATION s each (1 kHz
# wheels, 100 Hz gyro, 10 Hz GNSS fix and velocity), `wsnav-cli run DIR --out-dir OUT
# --filter both --csv estimates.csv` with `--jobs 2` against `--jobs 1` pinned to CPU 0
# (`taskset -c 0`), in the same run.
#
# The two are interleaved (jobs 1 pinned, jobs 2; RUNS rounds), so that the drift of a shared
# machine hits both alike; the speed-up is the median of the per-round ratios. Prints the
# medians, the ratio, messages/s and the real-time factor per core, and the peak RSS of one job.
#
#   scripts/bench-fleet.sh                      # 20 logs of 300 s, 3 rounds
#   LOGS=20 DURATION=600 RUNS=5 scripts/bench-fleet.sh
#   NICE=-10 scripts/bench-fleet.sh             # both runs at nice -10 (root) on a shared machine
set -euo pipefail
cd "$(dirname "$0")/.."
LOGS=${LOGS:-20}
DURATION=${DURATION:-300}
RUNS=${RUNS:-3}
DIR=target/bench/fleet-$LOGS-$DURATION
mkdir -p "$DIR/logs"
cargo build --release -q -p wsnav-cli --bin wsnav-cli
CLI=$PWD/target/release/wsnav-cli
for i in $(seq 1 "$LOGS"); do
    log=$DIR/logs/drive$(printf %03d "$i").mcap
    if [ ! -s "$log" ]; then
        "$CLI" simulate --scenario garage --seed "$i" --duration "$DURATION" --out "$log" >/dev/null
    fi
done
command -v taskset >/dev/null || { echo "taskset is needed (util-linux)" >&2; exit 1; }
PRE=""
[ -n "${NICE:-}" ] && PRE="nice -n $NICE "
ONE="${PRE}taskset -c 0 $CLI run $DIR/logs --out-dir $DIR/out1 --replace --filter both --csv estimates.csv --jobs 1"
TWO="${PRE}$CLI run $DIR/logs --out-dir $DIR/out2 --replace --filter both --csv estimates.csv --jobs 2"
rss_kb=$(/usr/bin/time -f %M "$CLI" run "$DIR/logs/drive001.mcap" --filter both --csv "$DIR/one.csv" 2>&1 >/dev/null | tail -1)
python3 - "$RUNS" "$LOGS" "$DURATION" "$rss_kb" "$ONE" "$TWO" "$DIR/out2/summary.csv" <<'PY'
import csv, os, resource, statistics, subprocess, sys, time

runs, logs, duration, rss_kb = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
commands = {"jobs 1 (taskset -c 0)": sys.argv[5], "jobs 2": sys.argv[6]}

cpu = {name: [] for name in commands}

def timed(command, name=None):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, shell=True, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if name:
        cpu[name].append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return wall

for command in commands.values():  # warm-up: page cache, CPU frequency
    timed(command)
load_before = os.getloadavg()[0]
times = {name: [] for name in commands}
for _ in range(runs):
    for name, command in commands.items():
        times[name].append(timed(command, name))
load_after = os.getloadavg()[0]
one, two = (statistics.median(t) for t in times.values())
ratio = statistics.median(a / b for a, b in zip(*times.values()))
with open(sys.argv[7]) as f:
    rows = [r for r in csv.DictReader(f) if r["filter"] == "wheelspeed"]
messages = sum(int(r["messages"]) for r in rows)
hours = logs * duration / 3600
print(f"logs:                  {logs} x {duration:.0f} s ({messages} messages, {hours:.2f} h of driving)")
print(f"rounds:                {runs} (interleaved); load average {load_before:.2f} before, {load_after:.2f} after ({os.cpu_count()} CPUs)")
for name, t in times.items():
    print(f"{name + ':':22} {statistics.median(t):.3f} s (median; {', '.join(f'{x:.3f}' for x in t)}); "
          f"CPU {statistics.median(cpu[name]):.3f} s (user + sys, median)")
print(f"speed-up:              {ratio:.2f}x (median of per-round ratios; goal >= 1.8x)")
c1, c2 = statistics.median(cpu["jobs 1 (taskset -c 0)"]), statistics.median(cpu["jobs 2"])
print(f"CPU per round:         jobs 2 {c2:.3f} s against jobs 1 {c1:.3f} s ({c2 / c1:.2f}x: the work added by running two at once)")
print(f"cores kept busy:       jobs 1 {c1 / one:.2f}, jobs 2 {c2 / two:.2f} (CPU s / wall s; 1.00 and 2.00 on an idle machine)")
print(f"per CPU-second:        {messages / c1:.0f} messages, {hours * 3600 / c1:.0f} s of driving (jobs 1); "
      f"{messages / c2:.0f} messages (jobs 2)")
print(f"one core:              {messages / one:.0f} messages/s, {hours * 3600 / one:.0f}x real time, "
      f"{one / hours * 1e3 / 3600:.3f} core-ms per second of driving")
print(f"two jobs:              {messages / two:.0f} messages/s, {hours * 3600 / two:.0f}x real time")
print(f"peak RSS of one log:   {rss_kb / 1024:.1f} MB")
PY
