"""The Dask benchmark of docs/fleet.md: LOGS simulated garage drives of DURATION s on a
distributed.LocalCluster (processes, one thread each) of 1 and of 2 workers, interleaved over
RUNS rounds, with wsnav.dask.run_logs(filter="both") computing every partition; the speed-up is
the median of the per-round ratios.

    .venv/bin/python scripts/bench-dask.py            # 20 logs of 300 s (the CLI bench's logs), 3 rounds
    LOGS=20 DURATION=300 RUNS=5 .venv/bin/python scripts/bench-dask.py
"""

from __future__ import annotations

import os
import pathlib
import statistics
import subprocess
import time

import distributed

import wsnav.dask

ROOT = pathlib.Path(__file__).resolve().parent.parent
LOGS, DURATION, RUNS = int(os.environ.get("LOGS", 20)), int(os.environ.get("DURATION", 300)), int(os.environ.get("RUNS", 3))


def main() -> None:
    cli = ROOT / "target" / "release" / "wsnav-cli"
    logs = ROOT / "target" / "bench" / f"fleet-{LOGS}-{DURATION}" / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(1, LOGS + 1):
        p = logs / f"drive{i:03d}.mcap"
        if not p.exists():
            subprocess.run([str(cli), "simulate", "--scenario", "garage", "--seed", str(i), "--duration", str(DURATION),
                            "--out", str(p)], check=True, stdout=subprocess.DEVNULL)
        paths.append(str(p))
    clusters = {n: distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                            silence_logs=40)
                for n in (1, 2)}
    clients = {n: distributed.Client(c) for n, c in clusters.items()}

    def timed(n: int) -> float:
        start = time.perf_counter()
        fleet = wsnav.dask.run_logs(paths, client=clients[n], filter="both")
        # On the client whose workers hold the partitions (two clients live side by side here).
        rows = len(clients[n].compute(fleet.estimates.map_partitions(len)).result())
        assert rows == LOGS and (fleet.summary.status == "ok").all()
        return time.perf_counter() - start

    for n in clients:  # warm-up: imports on the workers, page cache
        timed(n)
    load = os.getloadavg()[0]
    times: dict = {1: [], 2: []}
    for _ in range(RUNS):
        for n in clients:
            times[n].append(timed(n))
    ratio = statistics.median(a / b for a, b in zip(times[1], times[2]))
    print(f"logs:        {LOGS} x {DURATION} s, filter both; {RUNS} rounds (interleaved); "
          f"load average {load:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} CPUs)")
    for n, t in times.items():
        print(f"{n} worker{'s' if n > 1 else ' '}:   {statistics.median(t):.3f} s (median; {', '.join(f'{x:.3f}' for x in t)})")
    print(f"speed-up:    {ratio:.2f}x (median of per-round ratios; goal >= 1.6x)")
    for c in clients.values():
        c.close()
    for c in clusters.values():
        c.close()


if __name__ == "__main__":
    main()
