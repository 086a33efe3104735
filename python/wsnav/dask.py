"""Fleets on a Dask cluster: every log a task, run where the workers are.

>>> from distributed import Client                               # doctest: +SKIP
>>> import wsnav.dask
>>> client = Client("tcp://scheduler:8786")                      # doctest: +SKIP
>>> fleet = wsnav.dask.run_logs(["/data/drives/a.mcap", "/data/drives/b.mcap"], client=client)  # doctest: +SKIP
>>> fleet.summary[["log", "filter", "radius_left_m", "radius_left_sigma_m"]]  # doctest: +SKIP
>>> fleet.estimates.groupby("log").speed_mps.mean().compute()   # doctest: +SKIP

Each task reads its log on the worker (:func:`wsnav.read_mcap`) and runs the filters there
(:func:`wsnav.run`, the GIL released): a worker is handed a path, never the data, so **the
paths must be visible to the workers** (a shared file system, or a path each node has). The
module imports without Dask; using it without ``dask[distributed]``, ``dask[dataframe]`` and
pandas raises an ImportError that says what to install (``pip install "wsnav[dask]"``).
"""

from __future__ import annotations

import operator
import os
import pathlib
import time
import warnings
from typing import TYPE_CHECKING, Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

if TYPE_CHECKING:
    from . import FilterName

__all__ = ["FleetRun", "run_log", "run_logs", "SUMMARY_COLUMNS", "ESTIMATE_COLUMNS"]

PathLike = Union[str, "os.PathLike[str]"]

#: Columns of the estimates, after ``log`` and ``filter`` (one row per estimate).
ESTIMATE_COLUMNS = (
    "stamp_ns", "lat_deg", "lon_deg", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps",
    "radius_left_m", "radius_right_m", "gyro_scale", "gyro_bias_radps", "gnss_used",
)

_OUTAGE = (
    "position_error_m", "position_error_rate_mps", "position_error_pct", "heading_error_rad",
    "heading_error_rate_radps", "heading_error_pct", "duration_s", "path_length_m", "heading_change_rad",
)

#: Columns of the summary (``outage_*`` only when an outage was asked for), as the CLI's
#: ``OUT/summary.csv`` names them; no GNSS latency (the CLI's own estimate is not in Python).
SUMMARY_COLUMNS = (
    "log", "path", "vehicle", "filter", "status", "error", "start_ns", "duration_s", "distance_m", "estimates",
    "fixes_used", "fixes_gated", "velocities_used", "velocities_gated", "reacquisitions", "calibration_reopened",
    "radius_left_m", "radius_left_sigma_m", "radius_right_m", "radius_right_sigma_m",
    "gyro_scale", "gyro_scale_sigma", "gyro_bias_radps", "gyro_bias_sigma_radps", "warnings", "wall_s",
)


class FleetRun(NamedTuple):
    """What :func:`run_logs` returns."""

    #: The estimates: a ``dask.dataframe.DataFrame``, one partition per log (in the order of
    #: the paths), columns ``log``, ``filter`` and :data:`ESTIMATE_COLUMNS`; lazily kept on the
    #: workers until computed. A failed log's partition is empty.
    estimates: Any
    #: The summary: a ``pandas.DataFrame``, one row per log and filter (one row for a log that
    #: failed, with ``status == "failed"`` and its ``error``).
    summary: Any


def _require() -> None:
    missing = []
    for module in ("pandas", "dask", "dask.dataframe", "distributed"):
        try:
            __import__(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise ImportError(
            f"wsnav.dask needs dask[distributed], dask[dataframe] and pandas ({', '.join(missing)} not importable): "
            'pip install "wsnav[dask]"'
        )


def _config_for(path: str, config: Any) -> Any:
    """The CLI's rule: ``<stem>.toml`` beside the log overrides ``config``."""
    beside = pathlib.Path(path).with_suffix(".toml")
    return str(beside) if beside.is_file() else config


def _filters(name: Optional[str], has_gyro: bool) -> Tuple["FilterName", ...]:
    import wsnav

    if name is None:
        return ("wheelspeed", "gyro") if has_gyro else ("wheelspeed",)
    if name == "both":
        return ("wheelspeed", "gyro")
    known: Tuple["FilterName", ...] = ("wheelspeed", "gyro", "wheelspeed-eq", "gyro-eq")
    if name == "all":
        return known
    for k in known:
        if name == k:
            return (k,)
    raise wsnav.InputError(f"filter must be one of {wsnav.FILTERS}, 'both' or 'all', not {name!r}")


def _frame(log: str, filter: str, columns: Dict[str, Any]) -> Any:
    import numpy as np
    import pandas as pd

    n = len(columns["stamp_ns"])
    data: Dict[str, Any] = {
        "log": pd.Series([log] * n, dtype="string"),
        "filter": pd.Series([filter] * n, dtype="string"),
    }
    for c in ESTIMATE_COLUMNS:
        dtype = np.int64 if c == "stamp_ns" else bool if c == "gnss_used" else np.float64
        data[c] = pd.Series(np.asarray(columns[c], dtype=dtype))
    return pd.DataFrame(data)


def _meta() -> Any:
    import numpy as np

    return _frame("", "", {c: np.zeros(0) for c in ESTIMATE_COLUMNS})


def _row(log: str, path: str, filter: Optional[str], outage: bool) -> Dict[str, Any]:
    row: Dict[str, Any] = {c: None for c in SUMMARY_COLUMNS}
    row.update(log=log, path=path, filter=filter, status="ok", warnings=0)
    if outage:
        row.update({f"outage_{m}": None for m in _OUTAGE})
    return row


def run_log(
    path: PathLike,
    filter: Optional[str] = None,
    config: Any = None,
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: Optional[float] = None,
    prefetch: bool = False,
) -> Tuple[Any, List[Dict[str, Any]]]:
    """One log, where it is called (a Dask task): ``(estimates, summary rows)``.

    The estimates are a pandas DataFrame (``log``, ``filter``, :data:`ESTIMATE_COLUMNS`), the
    rows dicts of :data:`SUMMARY_COLUMNS`. A log that cannot be read or run gives no estimates
    and one row with ``status = "failed"`` and the error: it never raises for its input.
    ``filter`` is a name of ``wsnav.FILTERS``, ``"both"``, ``"all"``, or None for the CLI's
    default (both when the log has a gyro). ``config`` is laid under a ``<stem>.toml`` beside
    the log, which wins, as in the CLI. ``prefetch=False`` (the default here) reads the log
    with :func:`wsnav.read_mcap`'s ``prefetch=False``: its chunks decompressed on the task's own
    thread, so that a task is one core and a worker's other logs do not compete with a reader
    thread (the same drive, the same numbers; ``True`` is a single log's fastest way).
    """
    import numpy as np
    import pandas as pd

    import wsnav

    start = time.perf_counter()
    path = os.fspath(path)
    log = pathlib.Path(path).stem
    outage = gnss_outage_s is not None
    frames = []
    rows: List[Dict[str, Any]] = []
    try:
        drive = wsnav.read_mcap(path, _config_for(path, config), prefetch=prefetch)
        vehicle = (drive.config.get("vehicle") or {}).get("id") or None
        stamps = [s for s in (drive.wheel_stamp_ns, drive.fix_stamp_ns, drive.velocity_stamp_ns, drive.speed_stamp_ns,
                              drive.gyro_stamp_ns) if s.size]
        first = min(int(s[0]) for s in stamps) if stamps else None
        last = max(int(s[-1]) for s in stamps) if stamps else None
        names = _filters(filter, drive.gyro_stamp_ns.size > 0)
        if drive.gyro_stamp_ns.size == 0 and any(n in wsnav.GYRO_FILTERS for n in names):
            # Before any filter runs, as the CLI refuses it (nothing computed is thrown away).
            raise wsnav.InputError(f"filter {filter!r} runs {[n for n in names if n in wsnav.GYRO_FILTERS]}, "
                                   "which need a gyro, and the log has none")
        for name in names:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", wsnav.WsnavWarning)
                r = wsnav.run(drive, filter=name, gnss_outage_s=gnss_outage_s, output_rate_hz=output_rate_hz)
            frames.append(_frame(log, name, {c: getattr(r, c) for c in ESTIMATE_COLUMNS}))
            row = _row(log, path, name, outage)
            st = r.stats
            row.update(
                vehicle=vehicle,
                start_ns=first,
                duration_s=None if first is None or last is None else (last - first) * 1e-9,
                distance_m=float(np.sum(np.hypot(np.diff(r.east_m), np.diff(r.north_m)))) if len(r) > 1 else 0.0,
                estimates=len(r),
                warnings=len(caught),
                **{k: int(st[k]) for k in ("fixes_used", "fixes_gated", "velocities_used", "velocities_gated",
                                            "reacquisitions", "calibration_reopened")},
            )
            final = r.calibration.get("final")
            if final is not None:
                row.update(
                    radius_left_m=final["radius_left_m"], radius_left_sigma_m=final["radius_left_sigma_m"],
                    radius_right_m=final["radius_right_m"], radius_right_sigma_m=final["radius_right_sigma_m"],
                )
                if final.get("gyro") is not None:
                    g = final["gyro"]
                    sa, sb = g["scale_sigma"], g["bias_sigma_radps"]
                    row.update(gyro_scale=g["scale"], gyro_scale_sigma=sa, gyro_bias_radps=g["bias_radps"],
                               gyro_bias_sigma_radps=sb)
            if outage and r.metrics is not None:
                row.update({f"outage_{m}": r.metrics[m] for m in _OUTAGE})
            rows.append(row)
    except Exception as e:  # noqa: BLE001 - a bad log is a row of the summary, not the end of the fleet
        frames = []
        row = _row(log, path, None, outage)
        row.update(status="failed", error=f"{type(e).__name__}: {e}")
        rows = [row]
    wall = time.perf_counter() - start
    for row in rows:
        row["wall_s"] = wall
    estimates = pd.concat(frames, ignore_index=True) if frames else _meta()
    return estimates, rows


def _paths(paths: Union[PathLike, Sequence[PathLike]]) -> List[str]:
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out: List[str] = []
    for p in paths:
        p = os.fspath(p)
        if os.path.isdir(p):
            found = sorted(str(f) for f in pathlib.Path(p).glob("*.mcap") if f.is_file())
            if not found:
                raise ValueError(f"{p}: no *.mcap logs in this directory")
            out.extend(found)
        else:
            out.append(p)
    if not out:
        raise ValueError("run_logs: no paths")
    return out


def run_logs(
    paths: Union[PathLike, Sequence[PathLike]],
    client: Any = None,
    filter: Optional[str] = None,
    config: Any = None,
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: Optional[float] = None,
    prefetch: bool = False,
) -> FleetRun:
    """Run many logs on a Dask cluster: one task per log (:func:`run_log` on a worker).

    ``paths``: log paths, or directories of ``*.mcap`` logs (their files in name order), as the
    workers see them. ``client``: a ``distributed.Client``; None takes the current one
    (``distributed.get_client()``), and without one runs the logs on local threads. The other
    arguments are :func:`run_log`'s. Returns a :class:`FleetRun`: the estimates as a
    ``dask.dataframe`` (one partition per log, kept on the workers) and the summary as pandas
    (the tasks have run when this returns). A failing log is a ``failed`` row, never an
    exception.
    """
    _require()
    import dask
    import dask.dataframe as dd
    import pandas as pd

    logs = _paths(paths)
    kwargs = dict(filter=filter, config=config, gnss_outage_s=gnss_outage_s, output_rate_hz=output_rate_hz,
                  prefetch=prefetch)
    if client is None:
        from distributed import get_client

        try:
            client = get_client()
        except ValueError:
            client = None
    if client is not None:
        # pure=False: a log may change on disk between two calls with the same path.
        futures = client.map(run_log, logs, pure=False, **kwargs)
        parts = client.map(operator.itemgetter(0), futures, pure=False)
        rows = client.gather(client.map(operator.itemgetter(1), futures, pure=False))
        estimates = dd.from_delayed(parts, meta=_meta(), verify_meta=False)
    else:
        done = dask.compute(*[dask.delayed(run_log)(p, **kwargs) for p in logs], scheduler="threads")
        rows = [r for _, r in done]
        estimates = dd.from_delayed([dask.delayed(e) for e, _ in done], meta=_meta(), verify_meta=False)
    flat = [row for log_rows in rows for row in log_rows]
    columns = list(SUMMARY_COLUMNS) + ([f"outage_{m}" for m in _OUTAGE] if gnss_outage_s is not None else [])
    return FleetRun(estimates=estimates, summary=pd.DataFrame(flat, columns=columns))
