#!/usr/bin/env bash
# Two builds of wsnav-cli against each other and against the floor, interleaved in the same
# rounds (docs/cli.md, "Speed and memory"): floor, then for each build `run --filter both`,
# `run --filter fused` and `run --filter both` pinned to one core (taskset -c 0). Prints the
# medians and the medians of the per-round ratios to the floor, of the wall time and of the CPU
# time (user + system, of the process and its threads: less disturbed by other work on a shared
# machine than the wall time), and the ratio of the best (shortest) rounds. Checks first that the two builds write byte-identical CSV.
#
#   scripts/bench-ab.sh BASE_BIN NEW_BIN [LOG]      # RUNS=5 rounds by default
#
# LOG defaults to target/bench/hour.mcap (scripts/bench-cli.sh simulates it).
set -euo pipefail
cd "$(dirname "$0")/.."
BASE=$1
NEW=$2
LOG=${3:-target/bench/hour.mcap}
RUNS=${RUNS:-5}
FLOOR=${FLOOR:-target/release/mcap_floor}
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
ONE=""
command -v taskset >/dev/null && ONE="taskset -c 0"
python3 - "$RUNS" "$FLOOR $LOG" "$BASE" "$NEW" "$LOG" "$OUT" "$ONE" <<'PY'
import os, statistics, subprocess, sys, time

runs, floor, base, new, log, out, one = sys.argv[1:8]
runs = int(runs)
commands = {"floor": floor}
for tag, binary in (("base", base), ("new", new)):
    commands[f"{tag} both"] = f"{binary} run {log} --filter both --csv {out}/{tag}-both.csv"
    commands[f"{tag} fused"] = f"{binary} run {log} --filter fused --csv {out}/{tag}-fused.csv"
    if one:
        commands[f"{tag} both, one core"] = f"{one} {binary} run {log} --filter both --csv {out}/{tag}-one.csv"

cpu = {name: [] for name in commands}

def timed(command, name=None):
    start = time.perf_counter()
    p = subprocess.Popen(command, shell=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - start
    if status != 0:
        sys.exit(f"failed: {command}")
    if name:
        cpu[name].append(usage.ru_utime + usage.ru_stime)
    return wall

for command in commands.values():  # warm-up: page cache, CPU frequency
    timed(command)
for kind in ("both", "fused"):
    same = subprocess.run(["cmp", f"{out}/base-{kind}.csv", f"{out}/new-{kind}.csv"]).returncode == 0
    print(f"CSV --filter {kind}: {'byte-identical' if same else 'DIFFERENT'}")
times = {name: [] for name in commands}
for _ in range(runs):
    for name, command in commands.items():
        times[name].append(timed(command, name))
print(f"rounds: {runs} (interleaved), log {log}")
for name, t in times.items():
    ratio = statistics.median(a / f for a, f in zip(t, times["floor"]))
    c = statistics.median(cpu[name])
    c_ratio = statistics.median(a / f for a, f in zip(cpu[name], cpu["floor"]))
    best = min(t) / min(times["floor"])
    print(
        f"{name:22s} wall {statistics.median(t):6.3f} s {ratio:5.2f}x the floor (best of rounds {best:5.2f}x); "
        f"CPU {c:6.3f} s {c_ratio:5.2f}x"
    )
PY
