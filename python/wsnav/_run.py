"""``wsnav.run``: a drive or a log through the run engine (``wsnav-run``, the CLI's), with the
GIL released; the same defaults, options, warnings and numbers as ``wsnav-cli run``."""

from __future__ import annotations

import json
import os
import warnings
from typing import TYPE_CHECKING, Any, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _wsnav
from ._drive import CalibrationLike, ConfigLike, Drive, PathLike, _config_dict, _merge, _path
from ._result import Result
from ._wsnav import InputError, WsnavWarning

if TYPE_CHECKING:
    from .truth import Truth

#: What ``run(filter=...)`` takes: a filter's name (``wsnav.FILTERS``), ``"both"`` (the paper's
#: two) or ``"all"``; None is the default (the CLI's).
FilterOption = Literal["fused", "wheelspeed", "gyro", "wheelspeed-eq", "gyro-eq", "both", "all"]


def _outage_arg(gnss_outage_s: Any) -> Optional[Tuple[float, float]]:
    if gnss_outage_s is None:
        return None
    try:
        start, end = gnss_outage_s
        return float(start), float(end)
    except (TypeError, ValueError):
        raise InputError(f"gnss_outage_s must be a (start_s, end_s) pair, not {gnss_outage_s!r}") from None


def _calibration_arg(calibration: CalibrationLike) -> Tuple[Optional[str], Optional[str]]:
    """``(json_text, path)`` of a calibration dict or file."""
    if calibration is None:
        return None, None
    if isinstance(calibration, Mapping):
        try:
            return json.dumps(dict(calibration), allow_nan=False), None
        except (TypeError, ValueError) as e:
            raise InputError(f"calibration: cannot be written as JSON: {e}") from None
    if isinstance(calibration, (str, bytes, os.PathLike)):
        return None, _path(calibration)
    raise InputError(
        f"calibration must be a dict (a result's calibration) or a path to a JSON file, not {type(calibration).__name__}"
    )


def _config_origin(cfg: Mapping[str, Any]) -> Optional[Tuple[float, float, float]]:
    o = cfg.get("origin") or {}
    if o.get("lat_deg") is None or o.get("lon_deg") is None:
        return None
    return float(o["lat_deg"]), float(o["lon_deg"]), float(o.get("alt_m") or 0.0)


def _truth_rows(truth: "Truth", cfg: Mapping[str, Any]) -> Dict[str, Any]:
    """The truth as the engine takes it: geodetic, as the CLI's ``--truth`` (altitude unknown)."""
    lat, lon = truth.geodetic(_config_origin(cfg))
    return {
        "stamp_ns": np.ascontiguousarray(truth.stamp_ns, dtype=np.int64),
        "lat_deg": np.ascontiguousarray(lat, dtype=np.float64),
        "lon_deg": np.ascontiguousarray(lon, dtype=np.float64),
        "yaw_rad": np.ascontiguousarray(truth.yaw(), dtype=np.float64),
    }


def _drive_truth(drive: Drive, cfg: Mapping[str, Any]) -> Optional[Dict[str, Any]]:
    """A drive's own truth: its geodetic columns (simulated drives), else east/north in the
    configured origin's frame; None without truth."""
    if drive.truth_stamp_ns is None:
        return None
    t = drive.truth_stamp_ns
    lat, lon = getattr(drive, "truth_lat_deg", None), getattr(drive, "truth_lon_deg", None)
    if lat is not None and lon is not None and len(lat) == len(t):
        alt = getattr(drive, "truth_alt_m", None)
        rows = {"stamp_ns": t, "lat_deg": lat, "lon_deg": lon, "yaw_rad": drive.truth_yaw_rad}
        if alt is not None and len(alt) == len(t):
            rows["alt_m"] = alt
    else:
        origin = _config_origin(cfg)
        if origin is None:
            raise InputError("truth_east_m / truth_north_m need the ENU origin they are in: set config origin")
        from .geodesy import geodetic_from_enu

        assert drive.truth_east_m is not None and drive.truth_north_m is not None
        lat, lon, _ = geodetic_from_enu(drive.truth_east_m, drive.truth_north_m, origin=origin)
        rows = {"stamp_ns": t, "lat_deg": lat, "lon_deg": lon, "yaw_rad": drive.truth_yaw_rad}
    return {k: np.ascontiguousarray(v, dtype=np.int64 if k == "stamp_ns" else np.float64) for k, v in rows.items()}


def _results(out: Mapping[str, Any], cfg: Mapping[str, Any], reference: str) -> Result:
    """The run's first filter's :class:`Result`, the others in its ``results``."""
    results: Dict[str, Result] = {}
    for f in out["filters"]:
        r = Result({**f, "loop_s": out["loop_s"]}, out)
        r.reference = "truth" if reference == "truth" else "gnss"
        r.config = dict(cfg)
        if r.forward is not None:
            r.forward.reference = r.reference
            r.forward.config = r.config
            r.forward.verdict = r.verdict
        results[r.filter] = r
    if not results:
        raise InputError(f"{out['input']}: the run ran no filter")
    for r in results.values():
        r.results = results
    return next(iter(results.values()))


def run(
    drive: Union[Drive, PathLike],
    filter: Optional[FilterOption] = None,
    config: ConfigLike = None,
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: Optional[float] = None,
    reference: Literal["auto", "truth", "gnss"] = "auto",
    calibration: CalibrationLike = None,
    smooth: bool = False,
    events: Union[bool, PathLike] = False,
    truth: Any = None,
    *,
    time_offset_s: Union[None, float, Literal["auto"]] = None,
    csv: Optional[PathLike] = None,
    parquet: Optional[PathLike] = None,
    report: Optional[PathLike] = None,
    sweep_s: Optional[Sequence[float]] = None,
    prefetch: bool = True,
    scalar: Literal["f64", "f32"] = "f64",
) -> Result:
    """Run filters over a drive or an MCAP log, in Rust with the GIL released: the run engine
    of ``wsnav-cli run`` (the same defaults, options, warnings and numbers).

    ``drive`` is a :class:`Drive` or the path of an MCAP log (read by the engine as the CLI reads
    it: ``wsnav.run("drive.mcap")`` gives the CLI's numbers byte for byte). ``filter``: a name of
    ``wsnav.FILTERS``, ``"both"`` (the paper's two), ``"all"``, or None for the default: the
    fused filter (the gyro and the wheels together; without gyro samples, the wheel-speed filter
    with the effective track, and a warning says so); the result is the first filter's, the
    others in ``result.results`` (``result["gyro"]``).

    ``config`` (a dict or a path to the CLI's TOML file): with a drive, laid over
    ``drive.config`` section by section; with a log, it wins over a ``<stem>.toml`` beside the
    log (which configures the log when no ``config`` is given; when both exist and differ, a
    warning names the one not used). ``gnss_outage_s=(start, end)`` removes GNSS from ``start``
    to ``end`` seconds after the earliest sensor stamp, a negative ``end`` counting back from the
    log's end: the CLI's ``--gnss-outage START:END``. ``output_rate_hz`` defaults to the config's
    ``output.rate_hz`` (10 Hz). ``reference`` scores the outage against ``"truth"`` or
    ``"gnss"`` (as the paper does); ``"auto"`` takes truth when the drive has it.
    ``calibration`` starts every filter from a calibration (a warm start): a dict as
    ``result.calibration["final"]`` gives it, or a JSON file as the CLI's ``--calibration-out``
    writes it; a calibration of another vehicle (``vehicle.id`` in the config) is refused.
    ``smooth=True`` smooths the whole drive (fixed-interval, Rauch-Tung-Striebel): the result's
    arrays are smoothed and ``result.forward`` holds the forward pass. ``events=True`` watches
    the rear radii for tyre events (``result.events``); a path also writes them as the CLI's
    ``--events FILE`` does. ``truth`` scores the outage against ground truth as ``--truth``
    does: a :class:`Truth` (:func:`read_truth` reads a truth CSV), a pandas DataFrame or a dict
    of arrays with ``stamp_ns`` and ``lat_deg``/``lon_deg`` (or ``east_m``/``north_m`` and an
    ``origin``), ``yaw_rad`` optional; ``reference`` is then ``"truth"``. ``time_offset_s``:
    GNSS time minus wheel time (seconds, or ``"auto"``), as ``--time-offset``. ``csv`` writes
    the estimates as ``--csv`` does (through a temporary file renamed into place; an output that
    is one of the inputs is refused before anything is written); ``parquet`` writes them as
    ``--parquet`` does (:meth:`Result.to_parquet`, needs pyarrow). ``report`` writes the report
    directory ``--report DIR`` writes, from the same code: ``index.html`` (the verdict, the table
    with its definitions, every plot, for a browser), ``table.md``, ``table.json`` and an SVG per
    plot. ``sweep_s`` (outage lengths in seconds, with ``report``) also runs the outage sweep of
    :func:`wsnav.sweep` over the same input and puts its tables and plot on the report's page
    (the CLI's ``--sweep``); ``result.sweep`` is then its :class:`SweepResult`.
    ``result.verdict`` says which filter to use and why. ``scalar="f32"`` runs the filters in
    single precision, as on a single-precision FPU (the CLI's ``--scalar f32``; measurements and
    results stay float64; not with ``smooth``), so that the accuracy cost of f32 is measured.

    A run that goes on but is not what it seems (measurements refused, wheel angles unwrapped,
    a wheel stuck, a calibration reopened, no estimates for part of the log) warns with
    :class:`WsnavWarning`, one warning per thing, with the text of the CLI's ``warning:`` line;
    ``result.warnings`` has them, ``result.summary`` the CLI's summary.

    >>> import wsnav
    >>> r = wsnav.run(wsnav.simulate(duration_s=30), filter="gyro", output_rate_hz=1)
    >>> len(r), r.state_names[-2:]
    (30, ['inv_gyro_scale', 'gyro_bias_over_scale_radps'])
    """
    is_log = isinstance(drive, (str, bytes, os.PathLike))
    if not is_log and not isinstance(drive, Drive):
        raise InputError(f"drive must be a wsnav.Drive or the path of a log, not {type(drive).__name__}")
    if filter is not None:
        _wsnav._filters_of(str(filter))  # an unknown name is an InputError naming the filters
    if truth is not None and reference == "gnss":
        raise TypeError("run: truth= given with reference='gnss', which would ignore it: drop one")
    if reference not in ("auto", "truth", "gnss"):
        raise InputError(f'reference must be "auto", "truth" or "gnss", not {reference!r}')
    calibration_json, calibration_path = _calibration_arg(calibration)
    kwargs: Dict[str, Any] = dict(
        filter=None if filter is None else str(filter),
        gnss_outage_s=_outage_arg(gnss_outage_s),
        output_rate_hz=None if output_rate_hz is None else float(output_rate_hz),
        calibration_json=calibration_json,
        calibration_path=calibration_path,
        smooth=bool(smooth),
        tyre_events=bool(events),
        time_offset_s=time_offset_s,
        csv=None if csv is None else _path(csv),
        parquet=None if parquet is None else _path(parquet),
        report=None if report is None else _path(report),
        sweep_s=None if sweep_s is None else [float(x) for x in sweep_s],
        events_path=_path(events) if isinstance(events, (str, bytes, os.PathLike)) else None,
        prefetch=bool(prefetch),
        scalar=str(scalar),
    )
    if is_log:
        log = _path(drive)
        user, origin = _config_dict(config)
        if isinstance(config, (str, bytes, os.PathLike)):
            kwargs.update(config_path=_path(config))
        elif config is not None:
            kwargs.update(config=user, config_origin=origin)
        cfg: Dict[str, Any] = user
        truth_rows = None
        if truth is not None:
            from .truth import as_truth

            truth_rows = _truth_rows(as_truth(truth), cfg)
        elif reference == "truth":
            raise InputError('reference="truth" on a log needs truth= (a Truth, DataFrame or dict)')
        out = _wsnav._run(log=log, truth=truth_rows, **kwargs)
        used = "truth" if truth_rows is not None else "gnss"
    else:
        assert isinstance(drive, Drive)
        user, origin = _config_dict(config)
        cfg = _merge(drive.config, user)
        if truth is not None:
            from .truth import as_truth

            truth_rows = _truth_rows(as_truth(truth), cfg)
            used = "truth"
        else:
            used = "truth" if reference == "truth" or (reference == "auto" and drive.has_truth) else "gnss"
            if used == "truth" and not drive.has_truth:
                raise InputError(
                    'reference="truth" needs truth: the drive has none (truth_stamp_ns, truth_east_m, ...); pass truth='
                )
            truth_rows = _drive_truth(drive, cfg) if used == "truth" else None
        out = _wsnav._run(
            streams=drive._streams(), config=cfg, config_origin=origin, truth=truth_rows, end_ns=drive.log_end_ns, **kwargs
        )
    result = _results(out, cfg, used)
    for w in out["warnings"]:
        warnings.warn(w, WsnavWarning, stacklevel=2)
    if "sweep_json" in out:
        from ._sweep import SweepResult

        swept = SweepResult({"json": out["sweep_json"], "table": out["sweep_table"]})
        for r in result.results.values():
            r.sweep = swept
    if parquet is not None and len(result):
        result.to_parquet(parquet)
    return result
