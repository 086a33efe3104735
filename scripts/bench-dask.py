"""The Dask benchmark of docs/fleet.md: LOGS simulated garage drives of DURATION s on a
distributed.LocalCluster (processes, one thread each) of 1 and of 2 workers, interleaved over
RUNS rounds, with wsnav.dask.run_logs(filter="both") computing every partition; the speed-up is
the median of the per-round ratios. Both read paths in the same run: run_logs' default
(prefetch=False: chunks decompressed on the task's thread) and prefetch=True (read_mcap's
default: a chunk thread per log, so one worker is ~1.25 cores).

    .venv/bin/python scripts/bench-dask.py            # 20 logs of 300 s (the CLI bench's logs), 3 rounds
    WSNAV_CLI=/path/to/wsnav-cli .venv/bin/python scripts/bench-dask.py   # simulate the logs with that CLI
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


def cpu_stat() -> "tuple[int, int, int]":
    """(idle, steal, total) jiffies of all CPUs from /proc/stat (Linux), zeros elsewhere."""
    try:
        v = [int(x) for x in pathlib.Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except OSError:
        return 0, 0, 0
    return v[3] + v[4], v[7] if len(v) > 7 else 0, sum(v[:8])


def main() -> None:
    cli = pathlib.Path(os.environ.get("WSNAV_CLI", ROOT / "target" / "release" / "wsnav-cli"))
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

    cpu: dict = {}

    def worker_cpu(n: int) -> float:
        """CPU seconds of the cluster's worker processes, all their threads."""
        return sum(clients[n].run(time.process_time).values())

    def timed(n: int, prefetch: bool) -> float:
        cpu0 = worker_cpu(n)
        start = time.perf_counter()
        fleet = wsnav.dask.run_logs(paths, client=clients[n], filter="both", prefetch=prefetch)
        # On the client whose workers hold the partitions (two clients live side by side here).
        rows = len(clients[n].compute(fleet.estimates.map_partitions(len)).result())
        assert rows == LOGS and (fleet.summary.status == "ok").all()
        wall = time.perf_counter() - start
        cpu.setdefault((n, prefetch), []).append(worker_cpu(n) - cpu0)
        return wall

    modes = (False, True)
    for n in clients:  # warm-up: imports on the workers, page cache
        timed(n, False)
    cpu.clear()
    load = os.getloadavg()[0]
    stat0 = cpu_stat()
    times: dict = {(n, p): [] for p in modes for n in clients}
    for _ in range(RUNS):
        for p in modes:
            for n in clients:
                times[(n, p)].append(timed(n, p))
    idle, steal, total = (b - a for a, b in zip(stat0, cpu_stat()))
    print(f"logs:        {LOGS} x {DURATION} s, filter both; {RUNS} rounds (interleaved); "
          f"load average {load:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} CPUs); "
          f"during the rounds the CPUs were {100 * idle / max(total, 1):.0f} % idle, {100 * steal / max(total, 1):.0f} % stolen (hypervisor)")
    for p in modes:
        label = "prefetch=False (run_logs' default)" if not p else "prefetch=True (a chunk thread per log)"
        print(label)
        for n in clients:
            t = times[(n, p)]
            c = statistics.median(cpu[(n, p)])
            print(f"  {n} worker{'s' if n > 1 else ' '}: {statistics.median(t):.3f} s (median; {', '.join(f'{x:.3f}' for x in t)}); "
                  f"workers' CPU {c:.3f} s (median), {c / statistics.median(t) / n:.2f} cores per worker")
        ratio = statistics.median(a / b for a, b in zip(times[(1, p)], times[(2, p)]))
        print(f"  speed-up:  {ratio:.2f}x (median of per-round ratios; goal >= 1.6x)")
    for c in clients.values():
        c.close()
    for c in clusters.values():
        c.close()


if __name__ == "__main__":
    main()
