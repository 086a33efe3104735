"""The Dask benchmark of docs/fleet.md: LOGS simulated garage drives of DURATION s on a
distributed.LocalCluster (processes, one thread each) of 1 and of 2 workers, interleaved over
RUNS rounds, with wsnav.dask.run_logs(filter="both") computing every partition; the speed-up is
the median of the per-round ratios. Three ways of running a task, in the same run: run_logs'
default (threads=False, prefetch=False: the reader, the filters and the chunks' decompression
one after the other on the task's thread), threads=True (the reader and each filter on a
thread of its own, as wsnav.run and the CLI run a log) and threads=True, prefetch=True (a chunk
thread per log too).

Then the CPU of one worker taken apart by thread (load-independent: CPU seconds, not wall),
in a pass of its own with a 5 ms sampler of /proc/self/task (the engine's threads live one log
each; what they spent after their last sample is counted apart): the worker's threads and
this process's (the scheduler, the client and, in a LocalCluster, the nannies); and the same
run_log calls in this process without Dask.

    .venv/bin/python scripts/bench-dask.py            # 20 logs of 300 s (the CLI bench's logs), 3 rounds
    WSNAV_CLI=/path/to/wsnav-cli .venv/bin/python scripts/bench-dask.py   # simulate the logs with that CLI
    LOGS=20 DURATION=300 RUNS=5 .venv/bin/python scripts/bench-dask.py
    QUIET=0 .venv/bin/python scripts/bench-dask.py    # Dask's defaults (profiler on, 20 ms ticks; see QUIET_CONFIG)
    RUNS=0 .venv/bin/python scripts/bench-dask.py     # the accounting only

Linux only for the accounting (/proc and per-thread CPU clocks); the timings run anywhere.
"""

from __future__ import annotations

import collections
import logging
import os
import pathlib
import re
import statistics
import subprocess
import threading
import time

import dask
import distributed

import wsnav.dask

ROOT = pathlib.Path(__file__).resolve().parent.parent
LOGS, DURATION, RUNS = int(os.environ.get("LOGS", 20)), int(os.environ.get("DURATION", 300)), int(os.environ.get("RUNS", 3))
QUIET = os.environ.get("QUIET", "1") == "1"
QUIET_CONFIG = {
    "distributed.worker.profile.enabled": False,  # stack samples of every thread every 10 ms
    "distributed.admin.tick.interval": "1s",  # the event loop's blocked-loop check, 20 ms
    "distributed.admin.system-monitor.interval": "5s",  # the dashboard's CPU and memory, 500 ms
    "distributed.worker.memory.monitor-interval": "1s",  # the nanny's memory check, 100 ms
}
# name -> run_logs' keywords.
MODES = {
    "threads=False, prefetch=False (run_logs' default)": dict(threads=False, prefetch=False),
    "threads=True,  prefetch=False": dict(threads=True, prefetch=False),
    "threads=True,  prefetch=True  (wsnav.run's way)": dict(threads=True, prefetch=True),
}
SAMPLE_S = 0.005
IDLE_S = 5.0


def cpu_stat() -> "tuple[int, int, int]":
    """(idle, steal, total) jiffies of all CPUs from /proc/stat (Linux), zeros elsewhere."""
    try:
        v = [int(x) for x in pathlib.Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except OSError:
        return 0, 0, 0
    return v[3] + v[4], v[7] if len(v) > 7 else 0, sum(v[:8])


def thread_cpu(names: "dict | None" = None) -> dict:
    """{tid: (name, CPU s)} of this process's live threads: Linux per-thread CPU clocks
    (clockid ~tid << 3 | 6, ns), Python's thread names where Python has one, else the kernel's
    (comm: the Rust threads' names). ``names`` caches tid -> name; a new thread has the
    process's name until it sets its own, so that one is read again."""
    names = {} if names is None else names
    for t in threading.enumerate():
        if t.native_id is not None:
            names.setdefault(t.native_id, t.name)
    inherited = pathlib.Path("/proc/self/comm").read_text().strip()
    out = {}
    for d in os.listdir("/proc/self/task"):
        tid = int(d)
        try:
            cpu = time.clock_gettime((~tid << 3) | 6)
            if names.get(tid, inherited) == inherited:
                names[tid] = pathlib.Path(f"/proc/self/task/{d}/comm").read_text().strip()
        except OSError:
            continue  # exited meanwhile
        out[tid] = (names[tid], cpu)
    return out


def proc_cpu(pid: int) -> float:
    """CPU seconds (user + system) of process ``pid``, all its threads, from /proc/PID/stat."""
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def label(name: str, worker: bool) -> str:
    """A thread's name without its numbers, said what it is where that is not plain."""
    if "Dask-Default-Threads" in name:
        return "task thread"
    if name == "MainThread":
        return "event loop (MainThread)" if worker else "client (MainThread)"
    if name == "IO loop":
        return "scheduler, nannies, client comms (IO loop)"
    return re.sub(r"([-_ ]?\d+)+$", "", name)


class Sampler:
    """CPU per thread name between start() and stop(), threads that came and went included: the
    live threads are read at both ends, the short-lived ones every SAMPLE_S by a thread of its
    own (named cpu-sampler, its cost counted too); what exited threads spent after their last
    sample is the process's CPU (CLOCK_PROCESS_CPUTIME_ID) less all the rest."""

    def __init__(self, worker: bool = False) -> None:
        self.worker = worker

    def start(self) -> "Sampler":
        self.names: dict = {}
        self.halt = threading.Event()
        self.p0 = time.process_time()
        self.nanny0 = proc_cpu(os.getppid())
        self.first = thread_cpu(self.names)
        self.last = dict(self.first)
        self.thread = threading.Thread(target=self._loop, name="cpu-sampler", daemon=True)
        self.thread.start()
        return self

    def _loop(self) -> None:
        while not self.halt.wait(SAMPLE_S):
            self.last.update(thread_cpu(self.names))

    def stop(self) -> dict:
        """{thread name (trailing numbers dropped): CPU s}, '(exited after their last sample)',
        '(process)' (the total) and '(parent process)' (a worker's nanny)."""
        self.halt.set()
        self.thread.join()
        self.last.update(thread_cpu(self.names))
        total = time.process_time() - self.p0
        per: "collections.Counter[str]" = collections.Counter()
        for tid, (name, cpu) in self.last.items():
            per[label(name, self.worker)] += cpu - self.first.get(tid, (name, 0.0))[1]
        per["(exited after their last sample)"] = total - sum(per.values())
        per["(process)"] = total
        per["(parent process)"] = proc_cpu(os.getppid()) - self.nanny0
        per["(parent pid)"] = os.getppid()
        return dict(per)


def worker_start(dask_worker) -> None:
    dask_worker._wsnav_sampler = Sampler(worker=True).start()


def worker_stop(dask_worker) -> dict:
    return dask_worker._wsnav_sampler.stop()


def rounds(clients: dict, timed, cpu: dict) -> None:
    """The timed rounds: every mode on 1 and 2 workers, interleaved, RUNS times."""
    load = os.getloadavg()[0]
    stat0 = cpu_stat()
    times: dict = {(n, m): [] for m in MODES for n in clients}
    for _ in range(RUNS):
        for m in MODES:
            for n in clients:
                times[(n, m)].append(timed(n, m))
    idle, steal, total = (b - a for a, b in zip(stat0, cpu_stat()))
    print(f"logs:        {LOGS} x {DURATION} s, filter both; {RUNS} rounds (interleaved); "
          f"load average {load:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} CPUs); "
          f"during the rounds the CPUs were {100 * idle / max(total, 1):.0f} % idle, {100 * steal / max(total, 1):.0f} % stolen (hypervisor); "
          f"Dask {'quieter (QUIET_CONFIG)' if QUIET else 'defaults (QUIET=0)'}")
    for m in MODES:
        print(m)
        for n in clients:
            t = times[(n, m)]
            c = statistics.median(cpu[(n, m)])
            print(f"  {n} worker{'s' if n > 1 else ' '}: {statistics.median(t):.3f} s (median; {', '.join(f'{x:.3f}' for x in t)}); "
                  f"workers' CPU {c:.3f} s (median), {c / statistics.median(t) / n:.2f} cores per worker")
        ratio = statistics.median(a / b for a, b in zip(times[(1, m)], times[(2, m)]))
        print(f"  speed-up:  {ratio:.2f}x (median of per-round ratios; goal >= 1.5x)")



def show(per: dict, wall: float) -> str:
    """Threads by CPU: seconds, and cores over the wall time."""
    return ", ".join(f"{k} {v:.3f} s ({v / wall:.2f})" for k, v in sorted(per.items(), key=lambda kv: -kv[1])
                     if abs(v) >= 0.0005)


def account(paths: list, client, fleet) -> None:
    """The CPU of one worker by thread, a pass per mode; then the same calls without Dask."""
    print(f"one worker's CPU by thread over the {LOGS} logs (CPU s and, in brackets, cores over the pass's wall time; "
          f"a pass per mode with a {SAMPLE_S * 1e3:.0f} ms sampler):")
    here = Sampler()
    for m in MODES:
        client.run(worker_start)
        here.start()
        start = time.perf_counter()
        fleet(1, MODES[m])
        wall = time.perf_counter() - start
        ours = here.stop()
        (theirs,) = client.run(worker_stop).values()
        parent, parent_pid = theirs.pop("(parent process)"), theirs.pop("(parent pid)")
        process = theirs.pop("(process)")
        sampler = theirs.get("cpu-sampler", 0.0)
        cores = (process - sampler) / wall
        print(f"  {m}: wall {wall:.3f} s; the worker {process:.3f} s, {cores:.2f} cores without the sampler "
              + (f"(two workers on {os.cpu_count()} cores: at most {min(2, os.cpu_count() or 1) / cores:.2f}x)" if cores > 1
                 else "(a core or less: one thread, or a busy machine)"))
        print(f"    worker: {show(theirs, wall)}")
        for k in ("(process)", "(parent process)", "(parent pid)"):
            ours.pop(k)
        where = ("with the nannies (LocalCluster's nannies live in this process, the worker's parent)"
                 if parent_pid == os.getpid() else f"the nanny (pid {parent_pid}) {parent:.3f} s")
        print(f"    scheduler + client process {sum(ours.values()):.3f} s, {where}: {show(ours, wall)}")
    # Dask's own periodic work: the 1-worker cluster with nothing to do.
    client.run(worker_start)
    here.start()
    time.sleep(IDLE_S)
    ours = here.stop()
    (theirs,) = client.run(worker_stop).values()
    print(f"  idle, {IDLE_S:.0f} s: the worker {1e3 * (theirs['(process)'] - theirs.get('cpu-sampler', 0.0)) / IDLE_S:.1f} ms of CPU a second, "
          f"this process {1e3 * (ours['(process)'] - ours.get('cpu-sampler', 0.0)) / IDLE_S:.1f} (both clusters' schedulers and nannies; "
          f"the samplers left out)")
    print("the same wsnav.dask.run_log calls in this process, without Dask (the clusters idle meanwhile):")
    for m in MODES:
        here.start()
        start = time.perf_counter()
        for p in paths:
            wsnav.dask.run_log(p, filter="both", **MODES[m])
        wall = time.perf_counter() - start
        ours = here.stop()
        process, sampler = ours.pop("(process)"), ours.get("cpu-sampler", 0.0)
        ours.pop("(parent process)")
        ours.pop("(parent pid)")
        print(f"  {m}: wall {wall:.3f} s; {process:.3f} s, {(process - sampler) / wall:.2f} cores without the sampler: "
              f"{show(ours, wall)}")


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
    # Dask's periodic work, quieter as a user running CPU-bound tasks would set it (docs/fleet.md;
    # distributed.yaml or DASK_DISTRIBUTED__... variables): an idle worker 33 -> 4 ms of CPU a second.
    if QUIET:
        dask.config.set(QUIET_CONFIG)
    clusters = {n: distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                            silence_logs=40)
                for n in (1, 2)}
    clients = {n: distributed.Client(c) for n, c in clusters.items()}

    cpu: dict = {}

    def worker_cpu(n: int) -> float:
        """CPU seconds of the cluster's worker processes, all their threads."""
        return sum(clients[n].run(time.process_time).values())

    def fleet(n: int, mode: dict) -> None:
        out = wsnav.dask.run_logs(paths, client=clients[n], filter="both", **mode)
        # On the client whose workers hold the partitions (two clients live side by side here).
        rows = len(clients[n].compute(out.estimates.map_partitions(len)).result())
        assert rows == LOGS and (out.summary.status == "ok").all()

    def timed(n: int, name: str) -> float:
        cpu0 = worker_cpu(n)
        start = time.perf_counter()
        fleet(n, MODES[name])
        wall = time.perf_counter() - start
        cpu.setdefault((n, name), []).append(worker_cpu(n) - cpu0)
        return wall

    first = next(iter(MODES))
    for n in clients:  # warm-up: imports on the workers, page cache
        timed(n, first)
    cpu.clear()
    if RUNS > 0:
        rounds(clients, timed, cpu)
    else:
        print(f"logs:        {LOGS} x {DURATION} s, filter both; RUNS=0: the accounting only; "
              f"load average {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs); Dask {'quieter (QUIET_CONFIG)' if QUIET else 'defaults (QUIET=0)'}")
    # The accounting: one pass per mode on one worker, the sampler running there.
    try:
        thread_cpu()
    except (OSError, AttributeError):
        print("(no per-thread accounting: needs Linux's /proc/self/task)")
    else:
        account(paths, clients[1], fleet)
    logging.getLogger("distributed").setLevel(logging.ERROR)  # the closing's INFO lines
    for c in clients.values():
        c.close()
    for c in clusters.values():
        c.close()


if __name__ == "__main__":
    main()
