"""Ground truth: the CSV that ``wsnav-cli simulate --truth`` writes, and any table like it.

:func:`read_truth` reads a truth CSV with the CLI's parser (the CLI's own truth file, and the
common shapes of others) into a :class:`Truth`.
``wsnav.run(drive, truth=...)`` and ``wsnav.outage_metrics(result, truth=...)`` take a
:class:`Truth`, a pandas DataFrame or a dict of arrays with ``stamp_ns`` and either
``lat_deg``/``lon_deg`` or ``east_m``/``north_m`` (ENU at ``origin``: a ``(lat, lon, alt)``
key, ``df.attrs["origin"]``, or else the run's configured origin), ``yaw_rad`` optional. They
score against it as ``wsnav-cli run --truth`` does: the truth's geodetic positions, its yaw.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from . import _wsnav
from ._wsnav import InputError

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Truth", "read_truth"]

FloatArray = Any


class Truth:
    """Ground truth of the rear-axle centre, one row per sample (numpy arrays).

    ``stamp_ns`` (int64, the log's clock), ``lat_deg``, ``lon_deg``, and the columns the file
    had besides (``east_m``, ``north_m`` in the frame of ``origin``, ``yaw_rad``, ``speed_mps``,
    ``yaw_rate_radps``, ``distance_m``, ``radius_left_m``, ``radius_right_m``; absent ones are
    None). ``origin``: the ``# origin`` line's ``(lat, lon, alt)``, or None.
    """

    stamp_ns: Any
    lat_deg: Optional[FloatArray]
    lon_deg: Optional[FloatArray]
    east_m: Optional[FloatArray]
    north_m: Optional[FloatArray]
    yaw_rad: Optional[FloatArray]
    speed_mps: Optional[FloatArray]
    yaw_rate_radps: Optional[FloatArray]
    distance_m: Optional[FloatArray]
    radius_left_m: Optional[FloatArray]
    radius_right_m: Optional[FloatArray]
    origin: Optional[Tuple[float, float, float]]
    #: Which columns a file was read from (``read_truth``), else empty.
    layout: str = ""

    COLUMNS = (
        "lat_deg", "lon_deg", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps", "distance_m",
        "radius_left_m", "radius_right_m",
    )

    def __init__(self, stamp_ns: Any, columns: Mapping[str, Any], origin: Optional[Tuple[float, float, float]] = None) -> None:
        self.stamp_ns = np.asarray(stamp_ns, dtype=np.int64).reshape(-1)
        n = self.stamp_ns.size
        for c in self.COLUMNS:
            v = columns.get(c)
            if v is not None:
                v = np.asarray(v, dtype=np.float64).reshape(-1)
                if v.size != n:
                    raise InputError(f"truth: {c} has {v.size} values but stamp_ns has {n}")
            setattr(self, c, v)
        self.origin = None if origin is None else (float(origin[0]), float(origin[1]), float(origin[2]))
        if n > 1 and np.any(np.diff(self.stamp_ns) < 0):
            i = int(np.argmax(np.diff(self.stamp_ns) < 0)) + 1
            raise InputError(f"truth: stamp_ns goes back at row {i} ({self.stamp_ns[i - 1]} then {self.stamp_ns[i]})")
        has_geo = self.lat_deg is not None and self.lon_deg is not None
        has_enu = self.east_m is not None and self.north_m is not None
        if not (has_geo or has_enu):
            raise InputError("truth needs lat_deg and lon_deg, or east_m and north_m, beside stamp_ns")

    def __len__(self) -> int:
        return int(self.stamp_ns.size)

    def __repr__(self) -> str:
        have = [c for c in self.COLUMNS if getattr(self, c) is not None]
        return f"Truth({len(self)} samples: {', '.join(have)}; origin {self.origin})"

    def geodetic(self, config_origin: Optional[Tuple[float, float, float]] = None) -> Tuple[FloatArray, FloatArray]:
        """``(lat_deg, lon_deg)``: as given, or from east/north at ``origin`` (else
        ``config_origin``)."""
        if self.lat_deg is not None and self.lon_deg is not None:
            return self.lat_deg, self.lon_deg
        origin = self.origin or config_origin
        if origin is None:
            raise InputError(
                "truth has east_m / north_m but no origin they are in: give lat_deg / lon_deg, an origin "
                "(dict key 'origin', DataFrame attrs['origin']) or a config origin"
            )
        from .geodesy import geodetic_from_enu

        assert self.east_m is not None and self.north_m is not None  # __init__ checks one pair is there

        lat, lon, _ = geodetic_from_enu(self.east_m, self.north_m, origin=origin)
        return np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)

    def yaw(self) -> FloatArray:
        """``yaw_rad``, NaN where unknown (no heading scored then)."""
        return np.full(self.stamp_ns.shape, np.nan) if self.yaw_rad is None else self.yaw_rad

    def to_pandas(self, index: str = "datetime") -> "pd.DataFrame":
        """The truth as a DataFrame: ``stamp_ns`` and the columns it has; ``index="datetime"``
        (default) indexes it by UTC time from ``stamp_ns`` (as ``Result.to_pandas``), ``None``
        by row. ``attrs["origin"]`` is :attr:`origin`."""
        from ._pandas import frame

        data: Dict[str, Any] = {"stamp_ns": self.stamp_ns}
        data.update({c: getattr(self, c) for c in self.COLUMNS if getattr(self, c) is not None})
        df = frame(data, self.stamp_ns, index)
        df.attrs["origin"] = self.origin
        return df


def read_truth(path: Any, origin: Optional[Tuple[float, float, float]] = None) -> Truth:
    """Read a ground-truth CSV with the CLI's parser (``wsnav-cli run --truth`` reads it so too):
    the file ``wsnav-cli simulate --truth FILE`` writes, and the common shapes of a truth file
    from elsewhere. Time as integer ns (``stamp_ns``, ``t_ns``, ...) or seconds (``t_unix``,
    ``time_s``, ...; a bare ``time`` or ``timestamp`` by its first value), position as
    ``lat_deg``/``lon_deg`` (or ``lat``/``lon``, ``latitude``/``longitude``) or as
    ``east_m``/``north_m`` in the frame of the file's ``# origin`` line (else of ``origin``),
    yaw (``yaw_rad``, ``yaw``, ``yaw_deg``) optional; empty fields are NaN. ``truth.layout``
    says which columns were used. A file that lacks a time or a position column, or a row that
    does not parse, is a :class:`wsnav.TruthError` naming the file, the line and what is
    missing; a file that cannot be opened is Python's ``OSError`` (``FileNotFoundError``, ...).
    """
    p = os.fsdecode(os.fspath(path))
    out = _wsnav._read_truth(p, origin)
    columns = {c: out.get(c) for c in Truth.COLUMNS}
    t = Truth(out["stamp_ns"], columns, out["origin"])
    t.layout = str(out["layout"])
    return t


def as_truth(truth: Any) -> Truth:
    """A :class:`Truth` from what ``truth=`` takes (see the module's doc)."""
    if isinstance(truth, Truth):
        return truth
    if isinstance(truth, (str, bytes, os.PathLike)):
        raise InputError("truth= takes a Truth, a DataFrame or a dict, not a path: wsnav.read_truth(path) reads the CSV")
    origin = None
    columns: Any
    if hasattr(truth, "columns") and hasattr(truth, "attrs"):  # a pandas DataFrame
        origin = truth.attrs.get("origin")
        columns = {str(c): truth[c].to_numpy() for c in truth.columns}
        if "stamp_ns" not in columns and getattr(truth.index, "name", None) == "stamp_ns":
            columns["stamp_ns"] = truth.index.to_numpy()
    elif isinstance(truth, Mapping):
        columns = dict(truth)
        origin = columns.pop("origin", None)
    else:
        raise InputError(f"truth must be a wsnav.Truth, a pandas DataFrame or a dict of arrays, not {type(truth).__name__}")
    if "stamp_ns" not in columns:
        raise InputError(f"truth needs a stamp_ns column (it has {', '.join(map(str, columns))})")
    return Truth(columns["stamp_ns"], columns, origin)
