"""Fleets on a Dask cluster: every log a task, run where the workers are.

>>> from distributed import Client                               # doctest: +SKIP
>>> import wsnav.dask
>>> client = Client("tcp://scheduler:8786")                      # doctest: +SKIP
>>> fleet = wsnav.dask.run_logs(["/data/drives/a.mcap", "/data/drives/b.mcap"], client=client)  # doctest: +SKIP
>>> fleet.summary[["log", "filter", "radius_left_m", "radius_left_sigma_m"]]  # doctest: +SKIP
>>> fleet.estimates.groupby("log").speed_mps.mean().compute()   # doctest: +SKIP

Each task runs its log on the worker through the run engine of ``wsnav-cli run`` (the GIL
released): a worker is handed a path, never the data, so **the paths must be visible to the
workers** (a shared file system, or a path each node has). The fleet's rules are the CLI's:
the same logs of a directory (a link that cannot be opened is a failed row, not a missing
one), identical drives counted once (a ``duplicate`` row), each log's config by the one
precedence rule (``config`` given wins over a ``<stem>.toml`` beside the log), the vehicle
from its metadata; and the summary is the CLI's ``OUT/summary.csv``, row for row:
:meth:`FleetRun.summary_csv` is its bytes (but ``wall_s``). The
module imports without Dask; using it without ``dask[distributed]``, ``dask[dataframe]`` and
pandas raises an ImportError that says what to install (``pip install "wsnav[dask]"``).
"""

from __future__ import annotations

import operator
import os
import pathlib
from typing import TYPE_CHECKING, Any, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

if TYPE_CHECKING:
    pass

__all__ = ["FleetRun", "run_log", "run_logs", "summary_columns", "ESTIMATE_COLUMNS", "SUMMARY_COLUMNS"]

PathLike = Union[str, "os.PathLike[str]"]

#: Columns of the estimates, after ``log`` and ``filter`` (one row per estimate).
ESTIMATE_COLUMNS = (
    "stamp_ns", "lat_deg", "lon_deg", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps",
    "radius_left_m", "radius_right_m", "gyro_scale", "gyro_bias_radps", "gnss_used",
)


def summary_columns(outage: bool = False) -> Tuple[str, ...]:
    """The summary's columns, the CLI's ``OUT/summary.csv`` header (``outage_*`` with an outage)."""
    from . import _wsnav

    return tuple(_wsnav._summary_header(outage).split(","))


#: The summary's columns without an outage (see :func:`summary_columns`).
SUMMARY_COLUMNS = summary_columns(False)


class FleetRun(NamedTuple):
    """What :func:`run_logs` returns."""

    #: The estimates: a ``dask.dataframe.DataFrame``, one partition per log (in the order of
    #: the logs), columns ``log``, ``filter`` and :data:`ESTIMATE_COLUMNS`; lazily kept on the
    #: workers until computed. A failed or duplicate log's partition is empty.
    estimates: Any
    #: The summary: a ``pandas.DataFrame``, one row per log and filter (one row for a log that
    #: failed, with ``status == "failed"`` and its ``error``, or that is a duplicate).
    summary: Any
    #: The summary's CSV lines (no header), the CLI's bytes.
    csv_lines: Tuple[str, ...] = ()
    #: With the outage columns.
    outage: bool = False

    def summary_csv(self) -> str:
        """The summary as CSV: the bytes the CLI writes to ``OUT/summary.csv`` for the same logs
        and options (but ``wall_s``, each run's own)."""
        return ",".join(summary_columns(self.outage)) + "\n" + "".join(self.csv_lines)

    def write_summary(self, path: PathLike) -> None:
        """Write :meth:`summary_csv` to ``path``."""
        pathlib.Path(path).write_text(self.summary_csv(), encoding="utf-8")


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


def _rows(summary: Dict[str, Any]) -> List[Dict[str, Any]]:
    rows = [dict(zip(summary["columns"], row)) for row in summary["rows"]]
    lines = summary["csv"].splitlines(keepends=True)
    for row, line in zip(rows, lines):
        row["_csv"] = line
    return rows


def run_log(
    path: PathLike,
    filter: Optional[str] = None,
    config: Any = None,
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: Optional[float] = None,
    prefetch: bool = False,
    threads: bool = False,
    *,
    stem: Optional[str] = None,
    folder: Optional[str] = None,
) -> Tuple[Any, List[Dict[str, Any]]]:
    """One log, where it is called (a Dask task): ``(estimates, summary rows)``.

    The estimates are a pandas DataFrame (``log``, ``filter``, :data:`ESTIMATE_COLUMNS`), the
    rows dicts of :func:`summary_columns` (and ``_csv``, the row's line of the CLI's
    ``summary.csv``). A log that cannot be read or run gives no estimates and one row with
    ``status = "failed"``, its ``exit_code`` and the error: it never raises for its input.
    ``filter`` is a name of ``wsnav.FILTERS``, ``"both"``, ``"all"``, or None for the default
    (the CLI's). ``config`` (a dict or a TOML path) wins over a ``<stem>.toml`` beside the log,
    as in the CLI. The defaults here make a task one core, all of it on the calling thread:
    ``threads=False`` runs the reader and the filters one after the other there (``wsnav.run``
    and the CLI run each on a thread of its own: ``threads=True``), and ``prefetch=False`` reads
    the log's chunks there too (``True``: on a chunk thread). The same numbers either way.
    """
    from . import _config_dict, _path, _wsnav

    path = os.fspath(path)
    stem = stem if stem is not None else _wsnav._fleet_logs([path])[0][1]
    folder = folder if folder is not None else _wsnav._fleet_logs([path])[0][2]
    kwargs: Dict[str, Any] = {}
    if isinstance(config, (str, bytes, os.PathLike)):
        kwargs["config_path"] = _path(config)
    elif config is not None:
        cfg, origin = _config_dict(config)
        kwargs.update(config=cfg, config_origin=origin)
    result, summary = _wsnav._run_log(
        path, stem, folder, filter=filter,
        gnss_outage_s=None if gnss_outage_s is None else (float(gnss_outage_s[0]), float(gnss_outage_s[1])),
        output_rate_hz=output_rate_hz, prefetch=prefetch, threads=threads, **kwargs,
    )
    frames = [] if result is None else [_frame(stem, f["filter"], f) for f in result["filters"]]
    import pandas as pd

    estimates = pd.concat(frames, ignore_index=True) if frames else _meta()
    return estimates, _rows(summary)


def _logs(paths: Union[PathLike, Sequence[PathLike]]) -> List[Tuple[str, str, str, Optional[str]]]:
    from . import _wsnav

    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    given = [os.fspath(p) for p in paths]
    if not given:
        raise ValueError("run_logs: no paths")
    return _wsnav._fleet_logs(given)


def run_logs(
    paths: Union[PathLike, Sequence[PathLike]],
    client: Any = None,
    filter: Optional[str] = None,
    config: Any = None,
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: Optional[float] = None,
    prefetch: bool = False,
    threads: bool = False,
) -> FleetRun:
    """Run many logs on a Dask cluster: one task per log (:func:`run_log` on a worker).

    ``paths``: log paths, or directories of ``*.mcap`` logs (their entries in name order), as
    the workers see them. ``client``: a ``distributed.Client``; None takes the current one
    (``distributed.get_client()``), and without one runs the logs on local threads. The other
    arguments are :func:`run_log`'s. Returns a :class:`FleetRun`: the estimates as a
    ``dask.dataframe`` (one partition per log, kept on the workers) and the summary as pandas
    (the tasks have run when this returns). A failing log is a ``failed`` row, never an
    exception; a log with the content of an earlier one is a ``duplicate`` row, not run.

    A task is one core (``threads=False, prefetch=False``); a worker's event loop adds Dask's
    periodic work, about 0.03 of a core with Dask's defaults, a third of it the profiler. For
    CPU-bound fleets, before the cluster starts (or in ``distributed.yaml``)::

        dask.config.set({"distributed.worker.profile.enabled": False,
                         "distributed.admin.tick.interval": "1s",
                         "distributed.admin.system-monitor.interval": "5s",
                         "distributed.worker.memory.monitor-interval": "1s"})
    """
    _require()
    import dask
    import dask.dataframe as dd
    import pandas as pd

    from . import _wsnav

    logs = _logs(paths)
    outage = gnss_outage_s is not None
    kwargs = dict(filter=filter, config=config, gnss_outage_s=gnss_outage_s, output_rate_hz=output_rate_hz,
                  prefetch=prefetch, threads=threads)
    todo = [(p, stem, folder) for p, stem, folder, dup in logs if dup is None]
    if client is None:
        from distributed import get_client

        try:
            client = get_client()
        except ValueError:
            client = None
    if client is not None:
        # pure=False: a log may change on disk between two calls with the same path.
        futures = [client.submit(run_log, p, stem=stem, folder=folder, pure=False, **kwargs) for p, stem, folder in todo]
        parts = client.map(operator.itemgetter(0), futures, pure=False)
        done_rows = client.gather(client.map(operator.itemgetter(1), futures, pure=False))
        part_of = dict(zip([t[0] for t in todo], parts))
    else:
        done = dask.compute(*[dask.delayed(run_log)(p, stem=stem, folder=folder, **kwargs) for p, stem, folder in todo],
                            scheduler="threads")
        done_rows = [r for _, r in done]
        part_of = {t[0]: dask.delayed(e) for t, (e, _) in zip(todo, done)}
    rows_of = dict(zip([t[0] for t in todo], done_rows))
    rows: List[Dict[str, Any]] = []
    partitions = []
    for p, stem, folder, dup in logs:
        if dup is None:
            rows.extend(rows_of[p])
            partitions.append(part_of[p])
        else:
            rows.extend(_rows(_wsnav._duplicate_rows(p, stem, folder, dup, outage)))
            partitions.append(dask.delayed(_meta)())
    estimates = dd.from_delayed(partitions, meta=_meta(), verify_meta=False)
    lines = tuple(r.pop("_csv") for r in rows)
    return FleetRun(estimates=estimates, summary=pd.DataFrame(rows, columns=list(summary_columns(outage))),
                    csv_lines=lines, outage=outage)
