#!/usr/bin/env bash
# The fleet check of docs/fleet.md: VEHICLES simulated vehicles (different rear radii, gyro
# scales and biases), DRIVES garage drives of DURATION s each, the files named in no useful
# order (a shuffled number), the vehicle id in each log's metadata (`simulate --vehicle-id`).
# One command runs them all with per-vehicle warm starts:
#
#   wsnav-cli run DIR --out-dir OUT --calibration-dir CAL --filter both
#
# then OUT/vehicles.csv (each vehicle's mean over its drives) and each vehicle's last drive in
# OUT/summary.csv are compared with the simulator's truth.
#
#   scripts/fleet-radii.sh                              # 5 vehicles x 40 drives of 120 s
#   VEHICLES=5 DRIVES=40 DURATION=120 JOBS=2 scripts/fleet-radii.sh
set -euo pipefail
cd "$(dirname "$0")/.."
VEHICLES=${VEHICLES:-5}
DRIVES=${DRIVES:-40}
DURATION=${DURATION:-120}
JOBS=${JOBS:-2}
DIR=target/bench/fleet-radii-$VEHICLES-$DRIVES-$DURATION
cargo build --release -q -p wsnav-cli --bin wsnav-cli
CLI=$PWD/target/release/wsnav-cli
python3 - "$CLI" "$DIR" "$VEHICLES" "$DRIVES" "$DURATION" "$JOBS" <<'PY'
import csv, os, random, shutil, statistics, subprocess, sys, time

cli, root, vehicles, drives, duration, jobs = sys.argv[1], sys.argv[2], *map(int, sys.argv[3:5]), float(sys.argv[5]), sys.argv[6]
rng = random.Random(14)
truth = {}
for v in range(vehicles):
    truth[f"car-{v:02d}"] = dict(
        radius_left=round(rng.uniform(0.29, 0.34), 5),
        radius_right=round(rng.uniform(0.29, 0.34), 5),
        gyro_scale=round(rng.uniform(0.97, 1.03), 4),
        gyro_bias=round(rng.uniform(-0.01, 0.01), 4),
    )
logs = os.path.join(root, "logs")
os.makedirs(logs, exist_ok=True)
names = rng.sample(range(100000, 999999), vehicles * drives)
made = 0
for i, (vehicle, t) in enumerate((v, t) for v in truth for t in range(drives)):
    v = truth[vehicle]
    path = os.path.join(logs, f"drive-{names[i]}.mcap")
    if os.path.exists(path):
        continue
    subprocess.run([cli, "simulate", "--scenario", "garage", "--seed", str(i + 1), "--duration", str(duration),
                    "--out", path, "--vehicle-id", vehicle,
                    "--start", str(1_700_000_000 + t * 86_400 + list(truth).index(vehicle) * 600),
                    "--radius-left", str(v["radius_left"]), "--radius-right", str(v["radius_right"]),
                    "--gyro-scale", str(v["gyro_scale"]), "--gyro-bias", str(v["gyro_bias"])],
                   check=True, stdout=subprocess.DEVNULL)
    made += 1
print(f"{made} logs simulated into {logs} ({vehicles} vehicles x {drives} drives of {duration:.0f} s)")
out, cal = os.path.join(root, "out"), os.path.join(root, "cal")
shutil.rmtree(cal, ignore_errors=True)
command = [cli, "run", logs, "--out-dir", out, "--replace", "--calibration-dir", cal, "--filter", "both", "--jobs", jobs]
print("$ " + " ".join(command))
start = time.perf_counter()
subprocess.run(command, check=True)
wall = time.perf_counter() - start
with open(os.path.join(out, "summary.csv")) as f:
    rows = list(csv.DictReader(f))
print(f"wall time: {wall:.2f} s for {len(rows)} summary rows")
worst = 0.0
for filt in ["wheelspeed", "gyro"]:
    print(f"{filt}: vehicle, drives, true radii (m), last drive's radii - truth (um), sigma (um)"
          + (", gyro scale - truth, bias - truth (rad/s)" if filt == "gyro" else ""))
    for vehicle, v in truth.items():
        mine = sorted((r for r in rows if r["vehicle"] == vehicle and r["filter"] == filt), key=lambda r: int(r["start_ns"]))
        assert all(r["status"] == "ok" for r in mine), vehicle
        assert mine[0]["warm_start"] == "" and all(b["warm_start"] == a["log"] for a, b in zip(mine, mine[1:])), vehicle
        last = mine[-1]
        dl = (float(last["radius_left_m"]) - v["radius_left"]) * 1e6
        dr = (float(last["radius_right_m"]) - v["radius_right"]) * 1e6
        worst = max(worst, abs(dl), abs(dr))
        line = (f"  {vehicle}, {len(mine)}, {v['radius_left']:.5f}/{v['radius_right']:.5f}, {dl:+.1f}/{dr:+.1f}, "
                f"{float(last['radius_left_sigma_m']) * 1e6:.1f}/{float(last['radius_right_sigma_m']) * 1e6:.1f}")
        if filt == "gyro":
            line += f", {float(last['gyro_scale']) - v['gyro_scale']:+.5f}, {float(last['gyro_bias_radps']) - v['gyro_bias']:+.6f}"
        print(line)
print(f"worst radius error of a vehicle's last drive: {worst:.1f} um (one drive's own estimate)")
with open(os.path.join(out, "vehicles.csv")) as f:
    fleet = list(csv.DictReader(f))
worst_mean = 0.0
for filt in ["wheelspeed", "gyro"]:
    print(f"{filt}: vehicles.csv: vehicle, drives in the mean, mean radii - truth (um), standard error (um)"
          + (", mean gyro scale - truth, bias - truth (rad/s)" if filt == "gyro" else ""))
    for r in (r for r in fleet if r["filter"] == filt):
        v = truth[r["vehicle"]]
        dl = (float(r["radius_left_mean_m"]) - v["radius_left"]) * 1e6
        dr = (float(r["radius_right_mean_m"]) - v["radius_right"]) * 1e6
        worst_mean = max(worst_mean, abs(dl), abs(dr))
        line = (f"  {r['vehicle']}, {r['drives_in_mean']}, {dl:+.1f}/{dr:+.1f}, "
                f"{float(r['radius_left_sem_m']) * 1e6:.1f}/{float(r['radius_right_sem_m']) * 1e6:.1f}")
        if filt == "gyro":
            line += f", {float(r['gyro_scale_mean']) - v['gyro_scale']:+.5f}, {float(r['gyro_bias_mean_radps']) - v['gyro_bias']:+.6f}"
        print(line)
print(f"worst radius error of a vehicle's fleet estimate (vehicles.csv): {worst_mean:.1f} um (goal <= 20 um)")
PY
