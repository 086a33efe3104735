"""``wsnav.sweep``: how far off the estimate gets after N seconds without GNSS, on this car.

The engine's outage sweep (``wsnav-cli sweep``): software outages of each length slide across a
drive or a log, each filter is scored against what the outage withheld (or ground truth), and
the statistics and the verdict come back as :class:`SweepResult`.
"""

from __future__ import annotations

import json
import os
import warnings
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence, Union

from . import _wsnav
from ._drive import ConfigLike, Drive, PathLike, _config_dict, _merge, _path
from ._run import _drive_truth, _truth_rows
from ._wsnav import InputError, WsnavWarning

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SweepResult", "sweep"]


class SweepResult:
    """What :func:`sweep` found: the CLI's ``sweep --json`` as attributes.

    ``table`` is the CLI's printed table; ``verdict`` the one sentence naming the filter to use
    and the numbers it rests on (None without enough outages), ``filter`` that filter's name;
    ``reference`` ``"withheld_gnss"`` or ``"truth"``; ``stats`` per outage length and filter the
    P50 / P80 / max of the error and of its growth since the cut at 10/30/60/120 s into the
    outage (m), and at its end (% of the distance driven); ``outages`` every outage's scores;
    ``warnings`` the warnings of one run over the whole drive with GNSS throughout (the
    configuration check's among them: the CLI's ``warning:`` lines, also warned as
    :class:`WsnavWarning`); ``json`` the whole report as a dict.
    """

    def __init__(self, out: Dict[str, Any]) -> None:
        self.json: Dict[str, Any] = json.loads(out["json"])
        self.table: str = out["table"]
        verdict = self.json.get("verdict")
        self.verdict: Optional[str] = verdict["text"] if verdict else None
        self.filter: Optional[str] = verdict["filter"] if verdict else None
        self.reference: str = self.json["reference"]
        self.stats: List[Dict[str, Any]] = self.json["stats"]
        self.outages: List[Dict[str, Any]] = self.json["outages"]
        self.warnings: List[str] = list(self.json.get("warnings", []))

    def __repr__(self) -> str:
        lengths = ", ".join(f"{s['length_s']:g} s x {s['outages']}" for s in self.stats)
        return f"SweepResult({self.json['input']!r}, outages {lengths}, reference {self.reference!r}, use {self.filter!r})"

    def __str__(self) -> str:
        return self.table

    def to_pandas(self) -> "pd.DataFrame":
        """One row per outage and filter: ``length_s``, ``start_s``, ``filter``, ``end_pct``,
        ``end_growth_pct``, ``path_m``, and ``error_m_<t>s`` / ``growth_m_<t>s`` at each checkpoint
        (NaN past the outage's end). Needs pandas."""
        import pandas as pd

        rows = []
        checkpoints = self.json["checkpoints_s"]
        for o in self.outages:
            for s in o["scores"]:
                row: Dict[str, Any] = {
                    "length_s": o["length_s"],
                    "start_s": o["start_s"],
                    "filter": s["filter"],
                    "end_pct": _num(s["end_pct"]),
                    "end_growth_pct": _num(s["end_growth_pct"]),
                    "path_m": _num(s["path_m"]),
                }
                for t, c in zip(checkpoints, s["at"]):
                    row[f"error_m_{t:g}s"] = _num(c["error_m"]) if c else float("nan")
                    row[f"growth_m_{t:g}s"] = _num(c["growth_m"]) if c else float("nan")
                rows.append(row)
        return pd.DataFrame(rows)


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def sweep(
    drive: Union[Drive, PathLike],
    outage_s: Sequence[float] = (10, 30, 60, 120),
    step_s: float = 20.0,
    warmup_s: float = 30.0,
    filter: Optional[str] = None,
    config: ConfigLike = None,
    truth: Any = None,
    *,
    time_offset_s: Union[None, float, str] = None,
    jobs: Optional[int] = None,
    report: Optional[PathLike] = None,
) -> SweepResult:
    """Slide software GNSS outages of each length in ``outage_s`` (s) across ``drive`` (a
    :class:`Drive` or the path of an MCAP log), every ``step_s`` where one fits after
    ``warmup_s`` of calibration, and score each filter: the CLI's ``wsnav-cli sweep``, on
    ``jobs`` threads (default: every core), the GIL released.

    ``filter`` as :func:`run` takes it (default ``"fused,both"``: the fused filter and the
    paper's two). The reference is ``truth`` when given (a :class:`Truth`, DataFrame or dict as
    :func:`run` takes it), else a drive's own truth, else the GNSS fixes each outage withheld.
    Positions are compared in one frame, never re-aligned per outage; beside each error is its
    growth since the cut (the error at the cut is an offset the outage did not cause), and the
    verdict ranks the filters by the P80 of that growth at the end of the longest outages.
    ``report`` writes the CLI's ``sweep --report DIR``: ``index.html`` (the verdict, the tables
    and the plot on one page), ``sweep.svg`` and ``sweep.md``.

    >>> import wsnav
    >>> s = wsnav.sweep(wsnav.simulate(duration_s=120), outage_s=(10, 30), step_s=20)
    >>> s.filter in wsnav.FILTERS, s.reference
    (True, 'truth')
    """
    is_log = isinstance(drive, (str, bytes, os.PathLike))
    if not is_log and not isinstance(drive, Drive):
        raise InputError(f"drive must be a wsnav.Drive or the path of a log, not {type(drive).__name__}")
    if filter is not None:
        _wsnav._filters_of(str(filter))
    kwargs: Dict[str, Any] = dict(
        filter=None if filter is None else str(filter),
        time_offset_s=time_offset_s,
        lengths_s=[float(x) for x in outage_s],
        step_s=float(step_s),
        warmup_s=float(warmup_s),
        jobs=None if jobs is None else int(jobs),
        report=None if report is None else _path(report),
    )
    user, origin = _config_dict(config)
    if is_log:
        if isinstance(config, (str, bytes, os.PathLike)):
            kwargs.update(config_path=_path(config))
        elif config is not None:
            kwargs.update(config=user, config_origin=origin)
        truth_rows = None
        if truth is not None:
            from .truth import as_truth

            truth_rows = _truth_rows(as_truth(truth), user)
        out = _wsnav._sweep(log=_path(drive), truth=truth_rows, **kwargs)
    else:
        assert isinstance(drive, Drive)
        cfg = _merge(drive.config, user)
        if truth is not None:
            from .truth import as_truth

            truth_rows = _truth_rows(as_truth(truth), cfg)
        else:
            truth_rows = _drive_truth(drive, cfg) if drive.has_truth else None
        out = _wsnav._sweep(streams=drive._streams(), config=cfg, config_origin=origin, truth=truth_rows, **kwargs)
    result = SweepResult(out)
    for w in result.warnings:
        warnings.warn(w, WsnavWarning, stacklevel=2)
    return result
