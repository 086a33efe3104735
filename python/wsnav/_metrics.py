"""``wsnav.outage_metrics``: the paper's outage table (section 7) of a result or of arrays,
through the core's ``OutageTracker``."""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

import numpy as np

from . import _wsnav
from ._drive import _as_array, _check_sorted
from ._result import Result
from ._run import _config_origin
from ._wsnav import InputError
from .geodesy import enu_from_geodetic
from .truth import as_truth

def outage_metrics(
    result: Optional[Result] = None,
    *,
    stamp_ns: Any = None,
    east_m: Any = None,
    north_m: Any = None,
    yaw_rad: Any = None,
    speed_mps: Any = None,
    reference_stamp_ns: Any = None,
    reference_east_m: Any = None,
    reference_north_m: Any = None,
    reference_yaw_rad: Any = None,
    outage_ns: Optional[Tuple[int, int]] = None,
    truth: Any = None,
) -> Dict[str, float]:
    """The paper's outage table (section 7) as a dict.

    Keys: ``position_error_m``, ``position_error_rate_mps``, ``position_error_pct``,
    ``heading_error_rad``, ``heading_error_rate_radps``, ``heading_error_pct``,
    ``heading_change_rad``, ``duration_s``, ``path_length_m``.

    - ``outage_metrics(result)``: the result's own table (run with ``gnss_outage_s``), computed in
      the run at every wheel sample against the run's ``reference``.
    - ``outage_metrics(result, reference_stamp_ns=..., reference_east_m=..., reference_north_m=...,
      reference_yaw_rad=...)``: the result's estimates scored against that reference (ground
      truth, another filter, a survey), east and north in the frame of ``result.east_m`` /
      ``result.north_m``; ``outage_ns`` defaults to the result's outage. The heading change
      (the denominator of ``heading_error_pct``) is the reference's when it has yaw.
    - ``outage_metrics(result, truth=...)``: against ground truth (what ``run(truth=...)``
      takes: a :class:`Truth`, a DataFrame or a dict), its positions brought into the frame of
      ``result.east_m`` (``result.output_origin``); not with ``reference_*`` too.
    - Without a result: estimate arrays ``stamp_ns, east_m, north_m, yaw_rad, speed_mps``, a
      reference ``reference_*`` and ``outage_ns=(start_ns, end_ns)``.

    Either way, the core's ``OutageTracker`` over the arrays: estimates up to each reference
    stamp are pushed before it. An argument that would be ignored (estimate arrays beside a
    result, ``outage_ns`` with a result but no reference) is a ``TypeError``.

    >>> import wsnav
    >>> r = wsnav.run(wsnav.simulate(duration_s=40), gnss_outage_s=(20, -5))
    >>> round(wsnav.outage_metrics(r)["duration_s"], 6)
    15.0
    """
    estimates = {"stamp_ns": stamp_ns, "east_m": east_m, "north_m": north_m, "yaw_rad": yaw_rad, "speed_mps": speed_mps}
    references = {
        "reference_stamp_ns": reference_stamp_ns, "reference_east_m": reference_east_m,
        "reference_north_m": reference_north_m, "reference_yaw_rad": reference_yaw_rad,
    }
    given_refs = [k for k, v in references.items() if v is not None]
    if truth is not None:
        if given_refs:
            raise TypeError(f"outage_metrics: truth= and {', '.join(given_refs)} are two references: pass one")
        if result is None or result.output_origin is None:
            raise TypeError("outage_metrics: truth= scores a result (with estimates): pass the result too")
        t = as_truth(truth)
        lat, lon = t.geodetic(_config_origin(result.config))
        # At the origin's altitude, as the CLI draws its truth track (the scoring is horizontal).
        east, north, _ = enu_from_geodetic(lat, lon, np.full(lat.shape, result.output_origin[2]), origin=result.output_origin)
        references = {
            "reference_stamp_ns": t.stamp_ns, "reference_east_m": east, "reference_north_m": north,
            "reference_yaw_rad": t.yaw(),
        }
        reference_yaw_rad = references["reference_yaw_rad"]
        given_refs = list(references)
    if result is not None:
        if not isinstance(result, Result):
            raise TypeError(f"outage_metrics: result must be a wsnav.Result, not {type(result).__name__}")
        given = [k for k, v in estimates.items() if v is not None]
        if given:
            raise TypeError(
                f"outage_metrics: {', '.join(given)} given with a result, whose estimates are scored: "
                "pass either a result or estimate arrays"
            )
        if not given_refs:
            if outage_ns is not None:
                raise TypeError("outage_metrics: outage_ns with a result needs reference_* arrays to score against")
            if result.metrics is None:
                raise InputError("result has no outage metrics: run it with gnss_outage_s=(start, end) reaching the outage")
            return dict(result.metrics)
        estimates = {k: getattr(result, k) for k in estimates}
        if outage_ns is None:
            if result.outage_ns is None:
                raise InputError("outage_metrics: the result had no outage: pass outage_ns=(start_ns, end_ns)")
            outage_ns = result.outage_ns
    if outage_ns is None:
        raise InputError("outage_metrics needs a result, or arrays and outage_ns=(start_ns, end_ns)")
    args = {**estimates, **{k: v for k, v in references.items() if k != "reference_yaw_rad"}}
    for k, v in args.items():
        if v is None:
            raise InputError(f"outage_metrics: {k} is required " + ("with reference arrays" if result is not None else "with explicit arrays"))
    a = {k: _as_array(k, v, stamps=k.endswith("stamp_ns"), nan_ok=False) for k, v in args.items()}
    ref_yaw = np.full(a["reference_stamp_ns"].shape, np.nan) if reference_yaw_rad is None else _as_array(
        "reference_yaw_rad", reference_yaw_rad, stamps=False, nan_ok=True
    )
    for group in ("", "reference_"):
        n = a[f"{group}stamp_ns"].size
        for k in [k for k in a if k.startswith(group) and (group or not k.startswith("reference_"))]:
            if a[k].size != n:
                raise InputError(f"outage_metrics: {k} has {a[k].size} values but {group}stamp_ns has {n}")
    if ref_yaw.size != a["reference_stamp_ns"].size:
        raise InputError(f"outage_metrics: reference_yaw_rad has {ref_yaw.size} values but reference_stamp_ns has {a['reference_stamp_ns'].size}")
    _check_sorted("stamp_ns", a["stamp_ns"])
    _check_sorted("reference_stamp_ns", a["reference_stamp_ns"])
    start_ns, end_ns = (int(x) for x in outage_ns)
    out = _wsnav._outage_metrics(
        a["stamp_ns"], a["east_m"], a["north_m"], a["yaw_rad"], a["speed_mps"],
        a["reference_stamp_ns"], a["reference_east_m"], a["reference_north_m"], ref_yaw,
        start_ns, end_ns,
    )
    if out["metrics"] is None:
        raise InputError("no reference sample inside outage_ns met an estimate")
    return dict(out["metrics"])


