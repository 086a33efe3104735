"""wsnav: vehicle position, heading and yaw rate from GNSS and differential wheel speeds.

The estimators of Carlson, Gerdes and Powell ("Practical Position and Yaw Rate Estimation with
GPS and Differential Wheelspeeds"), over numpy arrays and MCAP logs. Every number comes from
the Rust core (``wsnav-core``) through the same loop the command line runs, so Python, the CLI
and Rust give the same numbers for the same input.

Conventions: ENU frame (x east, y north, metres), yaw counter-clockwise from east (rad),
time stamps in integer nanoseconds, units in every name (``speed_mps``, ``lat_deg``).

>>> import wsnav
>>> drive = wsnav.simulate("garage", seed=1, duration_s=60)
>>> result = wsnav.run(drive, filter="wheelspeed", gnss_outage_s=(30, -5))
>>> result.lat_deg.shape == result.stamp_ns.shape
True
>>> sorted(result.metrics)[:3]
['duration_s', 'heading_change_rad', 'heading_error_pct']
>>> result.metrics["position_error_m"] < 5.0
True
"""

from __future__ import annotations

import json
import math
import os
import warnings
from typing import TYPE_CHECKING, Any, Dict, List, Literal, Mapping, NamedTuple, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import _wsnav

if TYPE_CHECKING:
    import pandas as pd
from ._wsnav import (
    FILTERS,
    GYRO_FILTERS,
    SCENARIOS,
    ConfigError,
    GyroEquivalentFilter,
    GyroFilter,
    InputError,
    McapError,
    NumericalError,
    WheelspeedEquivalentFilter,
    WheelspeedFilter,
    WsnavError,
    WsnavWarning,
)

__version__: str = _wsnav.__version__

__all__ = [
    "FILTERS",
    "GYRO_FILTERS",
    "ConfigKey",
    "FilterName",
    "LogInfo",
    "SCENARIOS",
    "ConfigError",
    "Drive",
    "ErrorSeries",
    "GyroEquivalentFilter",
    "GyroFilter",
    "InputError",
    "McapError",
    "NumericalError",
    "Result",
    "WheelspeedEquivalentFilter",
    "WheelspeedFilter",
    "WsnavError",
    "WsnavWarning",
    "config_keys",
    "default_config",
    "describe_config",
    "enu_from_ecef_vector",
    "enu_from_geodetic",
    "geodetic_from_ecef",
    "geodetic_from_enu",
    "info",
    "outage_metrics",
    "read_can",
    "read_mcap",
    "read_truth",
    "run",
    "simulate",
    "Truth",
]

PathLike = Union[str, bytes, "os.PathLike[str]", "os.PathLike[bytes]"]
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
#: The filters ``run(filter=...)`` takes (``wsnav.FILTERS`` at run time).
FilterName = Literal["fused", "wheelspeed", "gyro", "wheelspeed-eq", "gyro-eq"]
ConfigLike = Union[None, PathLike, Mapping[str, Any]]
CalibrationLike = Union[None, PathLike, Mapping[str, Any]]

_WHEEL_KINDS = ("angle_rad", "rate_radps", "speed_mps")

# Streams: (stamp key, [(column key, required, nan allowed, default)]).
_STREAMS: Dict[str, List[Tuple[str, bool, bool, float]]] = {
    "wheel": [("wheel_left", True, False, 0.0), ("wheel_right", True, False, 0.0)],
    "fix": [
        ("fix_lat_deg", True, False, 0.0),
        ("fix_lon_deg", True, False, 0.0),
        ("fix_alt_m", False, True, 0.0),
        ("fix_sigma_east_m", False, True, np.nan),
        ("fix_sigma_north_m", False, True, np.nan),
    ],
    "velocity": [
        ("velocity_east_mps", True, False, 0.0),
        ("velocity_north_mps", True, False, 0.0),
        ("velocity_sigma_mps", False, True, np.nan),
    ],
    "speed": [
        ("speed_mps", True, False, 0.0),
        ("speed_sigma_mps", False, True, np.nan),
    ],
    "gyro": [("gyro_yaw_rate_radps", True, False, 0.0)],
    "truth": [
        ("truth_east_m", True, False, 0.0),
        ("truth_north_m", True, False, 0.0),
        ("truth_yaw_rad", False, True, np.nan),
        ("truth_speed_mps", False, True, np.nan),
    ],
}
_SIM_TRUTH_EXTRA = (
    "truth_yaw_rate_radps",
    "truth_distance_m",
    "truth_radius_left_m",
    "truth_radius_right_m",
    "truth_lat_deg",
    "truth_lon_deg",
    "truth_alt_m",
)


def _as_array(name: str, value: Any, *, stamps: bool, nan_ok: bool) -> np.ndarray:
    """One validated 1-D array: int64 stamps or finite float64 values."""
    try:
        a = np.asarray(value)
    except Exception as e:  # noqa: BLE001 - ragged lists and the like
        raise InputError(f"{name}: cannot be converted to an array: {e}") from None
    if a.ndim != 1:
        raise InputError(f"{name} must be 1-D, got shape {a.shape}")
    kind = a.dtype.kind
    if stamps:
        if kind in "iu":
            if kind == "u" and a.size and a.max() > np.iinfo(np.int64).max:
                raise InputError(f"{name} does not fit int64 nanoseconds")
            return np.ascontiguousarray(a, dtype=np.int64)
        if kind == "f":
            if not np.all(np.isfinite(a)):
                raise InputError(f"{name} contains NaN or infinite stamps")
            # 2**63 itself and beyond do not fit: the cast would give garbage (and a RuntimeWarning).
            big = np.flatnonzero(np.abs(a) >= 2.0**63)
            if big.size:
                i = int(big[0])
                raise InputError(f"{name} does not fit int64 nanoseconds: index {i} is {a[i]:.6g}")
            if not np.all(a == np.round(a)):
                raise InputError(f"{name} must hold integer nanoseconds, not fractions")
            return np.ascontiguousarray(a, dtype=np.int64)
        raise InputError(f"{name} must be integer nanoseconds (int64), not dtype {a.dtype}")
    if kind not in "iuf":
        raise InputError(f"{name} must be numeric (float64), not dtype {a.dtype}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    bad = np.isinf(a) if nan_ok else ~np.isfinite(a)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{name} is not finite at index {i} ({a[i]})")
    return a


def _check_sorted(name: str, stamps: np.ndarray) -> None:
    if stamps.size > 1:
        d = np.diff(stamps)
        if np.any(d < 0):
            i = int(np.flatnonzero(d < 0)[0])
            raise InputError(f"{name} is not sorted: index {i + 1} ({stamps[i + 1]}) is before index {i} ({stamps[i]})")


def _merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> Dict[str, Any]:
    """``over`` laid on ``base``, section by section (one level deep, like the TOML file)."""
    out: Dict[str, Any] = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in base.items()}
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = dict(v) if isinstance(v, Mapping) else v
    return out


def _path(path: Any) -> str:
    """A path as ``open()`` takes it (``str``, ``bytes``, ``os.PathLike``), as text for the
    extension; anything else is a ``TypeError``."""
    return os.fsdecode(path)


def _config_dict(config: ConfigLike) -> Tuple[Dict[str, Any], str]:
    """The configuration as a dict and the name errors will use for it."""
    if config is None:
        return {}, "config"
    if isinstance(config, (str, bytes, os.PathLike)):
        path = _path(config)
        cfg = dict(_wsnav._load_config(path))
        can = cfg.get("can")
        if isinstance(can, dict) and isinstance(can.get("dbc"), str) and not os.path.isabs(can["dbc"]):
            # A relative DBC path is relative to the config file, as the CLI takes it.
            cfg["can"] = {**can, "dbc": os.path.join(os.path.dirname(os.path.abspath(path)), can["dbc"])}
        return cfg, path
    if isinstance(config, Mapping):
        for k in config:
            if not isinstance(k, str):
                raise ConfigError(f"config keys must be strings, not {type(k).__name__} ({k!r})")
        return {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in config.items()}, "config"
    raise ConfigError(f"config must be a path to a TOML file or a dict, not {type(config).__name__}")


class Drive:
    """Sensor streams of one drive as numpy arrays, one group per sensor.

    Attributes (each stream's arrays share a length; stamps in ns, sorted):

    - wheels: ``wheel_stamp_ns``, ``wheel_left``, ``wheel_right`` and ``wheel_kind``: the two
      columns are cumulative rear wheel angles (``"angle_rad"``), wheel rates
      (``"rate_radps"``) or speeds over ground (``"speed_mps"``, divided by the configured
      nominal radius ``vehicle.wheel_radius_m`` at run time);
    - GNSS fixes: ``fix_stamp_ns``, ``fix_lat_deg``, ``fix_lon_deg``, ``fix_alt_m``,
      ``fix_sigma_east_m``, ``fix_sigma_north_m`` (NaN: use the configured default);
    - GNSS velocity: ``velocity_stamp_ns``, ``velocity_east_mps``, ``velocity_north_mps``,
      ``velocity_sigma_mps``;
    - GNSS speed without a course (a body-frame velocity's magnitude): ``speed_stamp_ns``,
      ``speed_mps``, ``speed_sigma_mps``;
    - yaw gyro: ``gyro_stamp_ns``, ``gyro_yaw_rate_radps`` (counter-clockwise positive);
    - optional ground truth of the rear-axle centre, in the ENU frame of the configured
      ``origin``: ``truth_stamp_ns``, ``truth_east_m``, ``truth_north_m``, ``truth_yaw_rad``,
      ``truth_speed_mps`` (None when absent); simulated drives add ``truth_yaw_rate_radps``,
      ``truth_distance_m``, ``truth_radius_left_m``, ``truth_radius_right_m`` and
      ``vehicle_truth`` (the simulated car's true radii, gyro scale and bias, ...).

    ``config`` is the configuration dict that fits the drive (the simulated car's, or the one
    the log was read with); :func:`run` lays its own ``config`` over it. ``skipped`` lists
    messages a log reader skipped; ``error`` says why reading stopped early, if it did.
    ``topics`` (logs read with :func:`read_mcap`) says what was used, found by message type or
    named in the config: the topic of each sensor (``wheels``, ``gnss_fix``, ``gnss_velocity``,
    ``imu``; None when the log has none) and the joint names ``left_joint`` and
    ``right_joint``; None for drives not read from a log.

    >>> import numpy as np, wsnav
    >>> t = np.arange(5) * 10_000_000
    >>> d = wsnav.Drive.from_arrays(wheel_stamp_ns=t, wheel_left=np.zeros(5), wheel_right=np.zeros(5))
    >>> d.wheel_kind, len(d.fix_stamp_ns), d.has_truth
    ('angle_rad', 0, False)
    """

    wheel_stamp_ns: IntArray
    wheel_left: FloatArray
    wheel_right: FloatArray
    wheel_kind: str
    fix_stamp_ns: IntArray
    fix_lat_deg: FloatArray
    fix_lon_deg: FloatArray
    fix_alt_m: FloatArray
    fix_sigma_east_m: FloatArray
    fix_sigma_north_m: FloatArray
    velocity_stamp_ns: IntArray
    velocity_east_mps: FloatArray
    velocity_north_mps: FloatArray
    velocity_sigma_mps: FloatArray
    speed_stamp_ns: IntArray
    speed_mps: FloatArray
    speed_sigma_mps: FloatArray
    gyro_stamp_ns: IntArray
    gyro_yaw_rate_radps: FloatArray
    truth_stamp_ns: Optional[IntArray]
    truth_east_m: Optional[FloatArray]
    truth_north_m: Optional[FloatArray]
    truth_yaw_rad: Optional[FloatArray]
    truth_speed_mps: Optional[FloatArray]
    config: Dict[str, Any]
    vehicle_truth: Optional[Dict[str, Any]]
    skipped: List[str]
    error: Optional[str]
    clock: Optional[Dict[str, Any]]
    topics: Optional[Dict[str, Optional[str]]]

    def __init__(self, arrays: Mapping[str, Any]) -> None:
        """Low level: use :meth:`from_arrays`, :func:`simulate` or :func:`read_mcap`."""
        self.wheel_kind = str(arrays.get("wheel_kind", "angle_rad"))
        for group, columns in _STREAMS.items():
            key = f"{group}_stamp_ns"
            stamps = arrays.get(key)
            if stamps is None and group == "truth":
                for column, *_ in columns:
                    setattr(self, column, None)
                self.truth_stamp_ns = None
                continue
            stamps = np.asarray(stamps if stamps is not None else [], dtype=np.int64)
            setattr(self, key, stamps)
            for column, _, _, default in columns:
                v = arrays.get(column)
                setattr(self, column, np.full(stamps.shape, default) if v is None else np.asarray(v, dtype=np.float64))
        for column in _SIM_TRUTH_EXTRA:
            v = arrays.get(column)
            setattr(self, column, None if v is None else np.asarray(v, dtype=np.float64))
        self.config = dict(arrays.get("config") or {})
        self.vehicle_truth = arrays.get("vehicle_truth")
        self.skipped = list(arrays.get("skipped") or [])
        self.error = arrays.get("error")
        self.clock = arrays.get("clock")
        self.topics = arrays.get("topics")

    @classmethod
    def from_arrays(
        cls,
        *,
        wheel_stamp_ns: Any,
        wheel_left: Any,
        wheel_right: Any,
        wheel_kind: str = "angle_rad",
        fix_stamp_ns: Any = None,
        fix_lat_deg: Any = None,
        fix_lon_deg: Any = None,
        fix_alt_m: Any = None,
        fix_sigma_east_m: Any = None,
        fix_sigma_north_m: Any = None,
        velocity_stamp_ns: Any = None,
        velocity_east_mps: Any = None,
        velocity_north_mps: Any = None,
        velocity_sigma_mps: Any = None,
        speed_stamp_ns: Any = None,
        speed_mps: Any = None,
        speed_sigma_mps: Any = None,
        gyro_stamp_ns: Any = None,
        gyro_yaw_rate_radps: Any = None,
        truth_stamp_ns: Any = None,
        truth_east_m: Any = None,
        truth_north_m: Any = None,
        truth_yaw_rad: Any = None,
        truth_speed_mps: Any = None,
        config: ConfigLike = None,
    ) -> "Drive":
        """A drive from your own arrays (keyword-only), validated.

        Each array must be 1-D and convertible to float64 (stamps: to int64 nanoseconds),
        finite (sigmas and truth yaw may be NaN: unknown), of its stream's length, and each
        stream's stamps sorted (non-decreasing). A bad array raises :class:`InputError` naming
        the argument. Streams left out are empty; ``fix_alt_m`` defaults to 0 and sigmas to NaN.
        ``config`` (a dict or a path to the CLI's TOML file) becomes ``drive.config``.

        >>> import numpy as np, wsnav
        >>> wsnav.Drive.from_arrays(wheel_stamp_ns=[0, 2, 1], wheel_left=[0, 0, 0], wheel_right=[0, 0, 0])
        Traceback (most recent call last):
        ...
        wsnav.InputError: wheel_stamp_ns is not sorted: index 2 (1) is before index 1 (2)
        """
        given = dict(locals())
        given.pop("cls")
        if wheel_kind not in _WHEEL_KINDS:
            raise InputError(f"wheel_kind must be one of {_WHEEL_KINDS}, not {wheel_kind!r}")
        arrays: Dict[str, Any] = {"wheel_kind": wheel_kind}
        for group, columns in _STREAMS.items():
            key = f"{group}_stamp_ns"
            names = [key] + [c for c, *_ in columns]
            if given[key] is None:
                extra = [n for n in names[1:] if given[n] is not None]
                if extra:
                    raise InputError(f"{extra[0]} given without {key}")
                continue
            stamps = _as_array(key, given[key], stamps=True, nan_ok=False)
            arrays[key] = stamps
            for column, required, nan_ok, _ in columns:
                v = given[column]
                if v is None:
                    if required:
                        raise InputError(f"{column} is required with {key}")
                    continue
                a = _as_array(column, v, stamps=False, nan_ok=nan_ok)
                if a.shape != stamps.shape:
                    raise InputError(f"{column} has {a.size} values but {key} has {stamps.size}")
                arrays[column] = a
            _check_sorted(key, stamps)
        for column, limit in (("fix_lat_deg", 90.0), ("fix_lon_deg", 360.0)):
            degrees = arrays.get(column)
            if degrees is not None:
                bad = np.flatnonzero(np.abs(degrees) > limit)
                if bad.size:
                    i = int(bad[0])
                    raise InputError(
                        f"{column} is out of range at index {i} ({degrees[i]}): it must be within -{limit:g}..{limit:g} deg"
                    )
        cfg, origin = _config_dict(config)
        if cfg:
            _wsnav._check_config(cfg, origin)
        arrays["config"] = cfg
        return cls(arrays)

    @property
    def has_truth(self) -> bool:
        """True when the drive carries ground truth."""
        return self.truth_stamp_ns is not None

    @property
    def duration_s(self) -> float:
        """Time from the earliest to the latest sensor stamp (s)."""
        stamps = [s for s in (self.wheel_stamp_ns, self.fix_stamp_ns, self.velocity_stamp_ns, self.speed_stamp_ns, self.gyro_stamp_ns) if s.size]
        if not stamps:
            return 0.0
        return float(max(s[-1] for s in stamps) - min(s[0] for s in stamps)) * 1e-9

    def _streams(self) -> Dict[str, Any]:
        d: Dict[str, Any] = {"wheel_kind": self.wheel_kind}
        for group, columns in _STREAMS.items():
            key = f"{group}_stamp_ns"
            stamps = getattr(self, key)
            if stamps is None:
                continue
            d[key] = np.ascontiguousarray(stamps, dtype=np.int64)
            for column, *_ in columns:
                d[column] = np.ascontiguousarray(getattr(self, column), dtype=np.float64)
        for column in ("truth_lat_deg", "truth_lon_deg", "truth_alt_m"):
            v = getattr(self, column, None)
            if v is not None and self.truth_stamp_ns is not None and len(v) == len(self.truth_stamp_ns):
                d[column] = np.ascontiguousarray(v, dtype=np.float64)
        return d

    def __repr__(self) -> str:
        return (
            f"Drive({self.duration_s:.1f} s: {len(self.wheel_stamp_ns)} wheel ({self.wheel_kind}), "
            f"{len(self.fix_stamp_ns)} fix, {len(self.velocity_stamp_ns)} velocity, "
            + (f"{len(self.speed_stamp_ns)} speed, " if len(self.speed_stamp_ns) else "")
            + f"{len(self.gyro_stamp_ns)} gyro, truth={self.has_truth})"
        )

    def to_pandas(self, index: Optional[Literal["datetime"]] = "datetime") -> Dict[str, "pd.DataFrame"]:
        """One DataFrame per stream: ``{"wheel": ..., "fix": ..., "velocity": ..., "speed": ...,
        "gyro": ..., "truth": ...}`` (``truth`` only when the drive has it, with a simulated
        drive's extra columns), each with ``stamp_ns``, ``t_s`` (seconds since the stream's
        first sample) and the stream's columns by their attribute names (``wheel_left``,
        ``fix_lat_deg``, ...). ``index="datetime"`` (default): a UTC ``DatetimeIndex`` named
        ``time`` from ``stamp_ns``; ``None``: a ``RangeIndex``. Each frame's ``attrs`` has
        ``stream`` and, for ``wheel``, ``wheel_kind``. Needs pandas."""
        from ._pandas import frame, require

        require("Drive.to_pandas()")
        out: Dict[str, Any] = {}
        for group, columns in _STREAMS.items():
            stamps = getattr(self, f"{group}_stamp_ns")
            if stamps is None:
                continue
            data: Dict[str, Any] = {"stamp_ns": stamps}
            data.update({c: getattr(self, c) for c, *_ in columns})
            if group == "truth":
                for c in _SIM_TRUTH_EXTRA:
                    v = getattr(self, c, None)
                    if v is not None and len(v) == len(stamps):
                        data[c] = v
            df = frame(data, stamps, index, "Drive.to_pandas()")
            df.attrs["stream"] = group
            if group == "wheel":
                df.attrs["wheel_kind"] = self.wheel_kind
            out[group] = df
        return out


def simulate(
    scenario: str = "garage",
    seed: int = 0,
    duration_s: Optional[float] = None,
    wheel_rate_hz: Optional[float] = None,
    ticks_per_rev: Optional[int] = None,
    gnss_rate_hz: Optional[float] = None,
    puncture: Optional[Tuple[str, float, float, float]] = None,
    tyre_change: Optional[Tuple[str, float, float]] = None,
) -> Drive:
    """Simulate a drive with the core's seeded simulator (see ``wsnav.SCENARIOS``).

    ``puncture=(wheel, start_s, duration_s, drop_m)``: a slow puncture, the radius of
    ``"left"``, ``"right"`` or ``"both"`` rear wheels falling by ``drop_m`` over ``duration_s``
    from ``start_s`` on. ``tyre_change=(wheel, at_s, step_m)``: at the first standstill from
    ``at_s`` on, that radius steps by ``step_m`` (the paper's loops never stop: use
    ``"stop-and-go"``).

    ``None`` keeps the scenario's default (garage: 230 s, 1 kHz wheels at 100 ticks/rev,
    10 Hz GNSS, 100 Hz gyro). The drive carries ground truth and ``drive.config``, the
    configuration a user of that car would write (true track and antenna, nominal 0.31 m
    radius, the encoder's tick, the simulator's origin as ENU origin).

    >>> import wsnav
    >>> d = wsnav.simulate("garage", seed=0, duration_s=10)
    >>> d.wheel_kind, d.has_truth, round(d.duration_s, 3)
    ('angle_rad', True, 10.0)
    >>> d.vehicle_truth["radius_left_m"]
    0.315
    """
    seed = int(seed)
    if seed < 0:
        raise InputError(f"seed must be non-negative, not {seed}")
    def tup(value: Any, n: int, what: str) -> Any:
        if value is None:
            return None
        try:
            wheel, *numbers = value
            numbers = [float(v) for v in numbers]
        except (TypeError, ValueError):
            raise InputError(f"{what} must be a (wheel, {n} numbers) tuple, not {value!r}") from None
        if len(numbers) != n:
            raise InputError(f"{what} must be a (wheel, {n} numbers) tuple, not {value!r}")
        return (str(wheel), *numbers)

    return Drive(
        _wsnav._simulate(
            scenario, seed, duration_s, wheel_rate_hz, ticks_per_rev, gnss_rate_hz,
            tup(puncture, 3, "puncture"), tup(tyre_change, 2, "tyre_change"),
        )
    )


def read_mcap(path: PathLike, config: ConfigLike = None, *, strict: bool = True, prefetch: bool = True) -> Drive:
    """Read a ROS 2 MCAP log into a drive with the CLI's decoder (``wsnav_io::McapSource``).

    ``config`` is a path to the CLI's TOML file or a dict with the same keys (``topics``,
    ``joints``, ``input``, ``vehicle``, ...). Messages that could not be decoded are listed in
    ``drive.skipped``. A truncated or corrupt file raises :class:`McapError` unless
    ``strict=False``, which returns what was read before the damage with ``drive.error`` set.
    With ``input.wheel_velocity_unit = "mps"`` the wheels are kept as ``"speed_mps"``. ``path``
    is what ``open()`` takes: ``str``, ``bytes`` or ``os.PathLike``. ``prefetch`` (default
    True) reads and decompresses the file's chunks ahead on a thread of their own, the fastest
    for one log; ``prefetch=False`` does it inline on the calling thread, one thread per log, for
    many logs read side by side (``wsnav.dask.run_logs`` does that): the same drive either way.
    """
    path = _path(path)
    cfg, origin = _config_dict(config)
    out = _wsnav._read_mcap(path, cfg, origin, bool(prefetch))
    if out["error"] is not None and strict:
        raise McapError(f"{out['error']} (pass strict=False to keep the {len(out['wheel_stamp_ns'])} wheel samples read before it)")
    out["config"] = cfg
    return Drive(out)


class ErrorSeries(NamedTuple):
    """Errors against the reference at each reference sample inside the outage."""

    stamp_ns: IntArray
    position_m: FloatArray
    heading_rad: FloatArray

    def to_pandas(self, index: Optional[Literal["datetime"]] = "datetime") -> "pd.DataFrame":
        """The errors as a DataFrame: ``stamp_ns``, ``t_s`` (seconds since the first error
        sample), ``position_m``, ``heading_rad``; ``index="datetime"`` (default) a UTC
        ``DatetimeIndex`` named ``time``, ``None`` a ``RangeIndex``. Needs pandas."""
        from ._pandas import frame

        return frame(
            {"stamp_ns": self.stamp_ns, "position_m": self.position_m, "heading_rad": self.heading_rad},
            self.stamp_ns, index, "ErrorSeries.to_pandas()",
        )


class Result:
    """What :func:`run` returns: estimates at the output rate as numpy arrays.

    Columns (one row per estimate): ``stamp_ns`` (a wheel-sample stamp, as the CLI's), ``lat_deg``,
    ``lon_deg``, ``east_m``, ``north_m``, ``yaw_rad``, ``speed_mps``, ``yaw_rate_radps``,
    ``radius_left_m``, ``radius_right_m``, ``gyro_scale``, ``gyro_bias_radps`` (NaN for filters
    without a gyro), ``gnss_used`` (bool), ``state`` and ``covariance_diagonal`` (n x k, in
    ``state_names`` order). ``state_names`` is the core's state vector in the paper's order
    (eq. 38: ``east_m, north_m, yaw_rad, radius_right_m, radius_left_m[, inv_gyro_scale,
    gyro_bias_over_scale_radps]``): right radius before left, unlike the columns
    ``radius_left_m, radius_right_m``. It stays so because ``state``, ``covariance_diagonal``,
    the streaming filters' ``state`` and ``covariance`` and the CLI CSV's ``var_*`` columns all
    follow it; take a state by name (``r.state[:, r.state_names.index("radius_left_m")]``, or
    :meth:`to_pandas`'s named columns), not by position. Also ``metrics`` (the paper's outage table, or None), ``stats``
    (filter counters, GNSS withheld, measurements refused: in all, ``refused_by_kind`` with the
    count, first stamp and first error of each kind, and apart from those the fixes at Null
    Island, ``null_island`` and ``null_island_first_stamp_ns``), ``errors`` (an
    :class:`ErrorSeries`), ``calibration`` (``{"pre_outage": ..., "post_outage": ..., "final": ...}``: the
    radii and gyro calibration with covariances and 1-sigmas when the outage began, when it
    ended (None when the drive ends inside it) and at the end of the drive (the
    gyro's ``scale_sigma`` and ``bias_sigma_radps`` to first order from the covariance of its
    states ``[1/a, b/a]``, which ``state_covariance`` holds), each a
    dict that ``run(calibration=...)`` takes back, or None), ``origin`` (the filter's ENU origin
    lat, lon, alt at the end: its frame moves with the car on long drives), ``output_origin`` (the
    origin of the ``east_m`` / ``north_m`` columns: the configured origin or the first fix; the
    CSV's origin line), ``reference`` (``"truth"`` or ``"gnss"``: what ``metrics`` and ``errors``
    are against) and ``loop_s`` (time of the Rust loop, s). Export with :meth:`to_csv`,
    :meth:`to_geojson`, :meth:`to_kml`.

    With ``run(..., smooth=True)`` the columns are the fixed-interval smoothed estimates (speed
    and yaw rate stay the forward pass's) and ``forward`` is a :class:`Result` with the forward
    pass's columns (the rest shared); else ``forward`` is None. With ``run(..., events=True)``,
    ``events`` is the list of tyre events, dicts with the keys of the CLI's ``run --events``
    lines (``stamp_ns``, ``kind``, ``wheel``, ``radius_change_m``, ``sigma_m``,
    ``baseline_radius_m``, ``filter``; None for unknowns), and :meth:`events_to_pandas` a
    DataFrame of them; without it ``events`` is empty.
    """

    stamp_ns: IntArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    east_m: FloatArray
    north_m: FloatArray
    yaw_rad: FloatArray
    speed_mps: FloatArray
    yaw_rate_radps: FloatArray
    radius_left_m: FloatArray
    radius_right_m: FloatArray
    gyro_scale: FloatArray
    gyro_bias_radps: FloatArray
    gnss_used: BoolArray
    state: FloatArray
    covariance_diagonal: FloatArray
    state_names: List[str]
    filter: FilterName
    metrics: Optional[Dict[str, float]]
    stats: Dict[str, Any]
    errors: ErrorSeries
    calibration: Dict[str, Optional[Dict[str, Any]]]
    origin: Optional[Tuple[float, float, float]]
    output_origin: Optional[Tuple[float, float, float]]
    reference: Literal["truth", "gnss"]
    outage_ns: Optional[Tuple[int, int]]
    config: Dict[str, Any]
    loop_s: float
    forward: Optional["Result"]
    events: List[Dict[str, Any]]

    _COLUMNS = (
        "stamp_ns", "lat_deg", "lon_deg", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps",
        "radius_left_m", "radius_right_m", "gyro_scale", "gyro_bias_radps", "gnss_used",
    )

    def __init__(self, out: Mapping[str, Any]) -> None:
        for k in self._COLUMNS + ("state", "covariance_diagonal"):
            setattr(self, k, out[k])
        self.state_names = list(out["state_names"])
        self.filter = out["filter"]
        self.metrics = out["metrics"]
        self.stats = out["stats"]
        e = out["errors"]
        self.errors = ErrorSeries(e["stamp_ns"], e["position_m"], e["heading_rad"])
        self.calibration = out["calibration"]
        self.origin = out["origin"]
        self.outage_ns = out["outage_ns"]
        self.loop_s = out["loop_s"]
        # The ENU origin of east_m / north_m (the CSV's origin line): the first output's frame.
        self.output_origin = out.get("output_origin", self.origin)
        # What the outage metrics and errors are against (run() sets it from its `reference`).
        self.reference = "truth" if out.get("reference") == "truth" else "gnss"
        # The configuration the run used (run() sets it: drive.config with run's config over it).
        self.config = dict(out.get("config") or {})
        self.events = list(out.get("events") or [])
        self.tyre_monitor = bool(out.get("tyre_monitor", False))
        forward = out.get("forward")
        if forward is not None:
            self.forward = Result({**out, **forward, "forward": None})
        else:
            self.forward = None

    @property
    def smoothed(self) -> bool:
        """True when the columns are smoothed (``run(..., smooth=True)``)."""
        return self.forward is not None

    def events_to_pandas(self) -> Any:
        """The tyre events as a pandas DataFrame, one row per event, the columns of
        :attr:`events` (empty, with those columns, when there were none). Needs pandas
        (``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Result.events_to_pandas() needs pandas: pip install pandas") from None
        columns = ["stamp_ns", "kind", "wheel", "radius_change_m", "sigma_m", "baseline_radius_m", "filter"]
        return pd.DataFrame(self.events, columns=columns)

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def __repr__(self) -> str:
        m = "" if self.metrics is None else f", outage error {self.metrics['position_error_m']:.3f} m"
        return f"Result({self.filter}: {len(self)} estimates{m})"

    def to_csv(self, path: PathLike) -> None:
        """Write the estimates in exactly the CLI's CSV format (``wsnav-cli run --csv`` with one
        filter): the ``# origin`` line, the header, one line per estimate. See
        :func:`wsnav.export.to_csv`."""
        from . import export

        export.to_csv(self, path)

    def to_geojson(self, path: PathLike) -> Dict[str, Any]:
        """Write (and return) a GeoJSON FeatureCollection: the track as a LineString, the GNSS
        outage as its own LineString feature. See :func:`wsnav.export.to_geojson`."""
        from . import export

        return export.to_geojson(self, path)

    def to_kml(self, path: PathLike) -> None:
        """Write a KML 2.2 document: the track and the GNSS outage as two placemarks. See
        :func:`wsnav.export.to_kml`."""
        from . import export

        export.to_kml(self, path)

    def to_pandas(self, index: Optional[Literal["datetime"]] = "datetime") -> "pd.DataFrame":
        """The estimates as a pandas DataFrame. Needs pandas (``pip install pandas``).

        ``index="datetime"`` (default): a UTC ``DatetimeIndex`` named ``time`` from
        ``stamp_ns``; ``index=None``: a ``RangeIndex``. Columns: ``stamp_ns``, ``t_s`` (seconds
        since the first estimate), the result's columns (``lat_deg`` ... ``gnss_used``), then the
        states that are not already a column as ``state_<name>`` (``state_radius_m``,
        ``state_inv_gyro_scale``, ...: ``east_m``, ``yaw_rad``, ``radius_left_m``, ... are there
        once, under their own names), and the covariance diagonal as ``var_<name>`` for every
        state. ``attrs``: ``filter``, ``origin`` and ``output_origin`` (``(lat, lon, alt)``: the
        filter's ENU origin and that of ``east_m``/``north_m``), ``config`` (the run's
        configuration), ``metrics`` (or None), ``reference`` (``"truth"`` or ``"gnss"``),
        ``outage_ns`` and ``smoothed``.
        """
        from ._pandas import frame

        data: Dict[str, Any] = {k: getattr(self, k) for k in self._COLUMNS}
        for i, name in enumerate(self.state_names):
            if name not in data:
                data[f"state_{name}"] = self.state[:, i]
        for i, name in enumerate(self.state_names):
            data[f"var_{name}"] = self.covariance_diagonal[:, i]
        df = frame(data, self.stamp_ns, index, "Result.to_pandas()")
        df.attrs.update(
            filter=self.filter, origin=self.origin, output_origin=self.output_origin, config=self.config,
            metrics=None if self.metrics is None else dict(self.metrics), reference=self.reference,
            outage_ns=self.outage_ns, smoothed=self.smoothed,
        )
        return df


def _outage_arg(gnss_outage_s: Any, span_s: float) -> Optional[Tuple[float, float]]:
    if gnss_outage_s is None:
        return None
    try:
        start, end = gnss_outage_s
        start, end = float(start), float(end)
    except (TypeError, ValueError):
        raise InputError(f"gnss_outage_s must be a (start_s, end_s) pair, not {gnss_outage_s!r}") from None
    if math.copysign(1.0, start) < 0:
        raise InputError(
            f"gnss_outage_s {gnss_outage_s!r}: start cannot be negative: it counts seconds from the first stamp; "
            "only end may count back from the last stamp (e.g. (150, -5) ends 5 s before the end); "
            f"the drive spans 0..{span_s:.1f} s from its first stamp"
        )
    return start, end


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
    raise InputError(f"calibration must be a dict (a result's calibration) or a path to a JSON file, not {type(calibration).__name__}")


def _warn(message: str) -> None:
    warnings.warn(message, WsnavWarning, stacklevel=3)


def _warn_about(result: "Result", drive: Drive) -> None:
    """One :class:`WsnavWarning` per thing that makes the run not what it seems."""
    st, name = result.stats, result.filter
    stamps = [s for s in (drive.wheel_stamp_ns, drive.fix_stamp_ns, drive.velocity_stamp_ns, drive.speed_stamp_ns, drive.gyro_stamp_ns) if s.size]
    t0 = min(int(s[0]) for s in stamps) if stamps else 0
    null = int(st["null_island"])
    if null:
        t = (st["null_island_first_stamp_ns"] - t0) * 1e-9
        _warn(
            f"{name}: {null} GNSS fixes at latitude 0, longitude 0 exactly refused (Null Island: a receiver's default "
            f"before it has a fix); first at {st['null_island_first_stamp_ns']} ns ({t:.3f} s)"
        )
    for kind, r in st["refused_by_kind"].items():
        if r["count"] and r["first_stamp_ns"] is not None:
            t = (r["first_stamp_ns"] - t0) * 1e-9
            _warn(f"{name}: {r['count']} {kind} measurements refused; first at {r['first_stamp_ns']} ns ({t:.3f} s): {r['first_error']}")
    counters = {
        "wheel_wraps": "wheel angle wraps unwrapped (an angle jumped by whole turns where a small step was due: angles modulo 2 pi?)",
        "wheel_stuck": "times a wheel sensor stuck while the other turned; its turns were rebuilt from the other wheel and the yaw",
        "direction_changes": "times the GNSS course turned round after a standstill with unsigned wheels: taken as the car changing direction",
        "calibration_reopened": "times the calibration it started from was reopened: the GNSS contradicted it (another car's, a tyre changed)",
        "clock_resets": "times the wheel clock jumped back; the filter restarted its clock",
        "gyro_faults": "times the gyro disagreed with the wheels and was declared faulty; the wheels took over",
    }
    for key, what in counters.items():
        n = int(st.get(key, 0))
        if n:
            _warn(f"{name}: {n} {what}")


def _config_origin(cfg: Mapping[str, Any]) -> Optional[Tuple[float, float, float]]:
    o = cfg.get("origin") or {}
    if o.get("lat_deg") is None or o.get("lon_deg") is None:
        return None
    return float(o["lat_deg"]), float(o["lon_deg"]), float(o.get("alt_m") or 0.0)


def _with_truth(drive: Drive, truth: "Truth", cfg: Mapping[str, Any]) -> Drive:
    """``drive`` with ``truth`` as its ground truth, geodetic as the CLI's ``--truth`` pushes it
    (altitude unknown: NaN)."""
    lat, lon = truth.geodetic(_config_origin(cfg))
    copy = Drive.__new__(Drive)
    copy.__dict__.update(drive.__dict__)
    n = len(truth)
    copy.truth_stamp_ns = truth.stamp_ns
    # east/north only satisfy the stream's shape: the run takes the geodetic columns.
    copy.truth_east_m = truth.east_m if truth.east_m is not None else np.full(n, np.nan)
    copy.truth_north_m = truth.north_m if truth.north_m is not None else np.full(n, np.nan)
    copy.truth_yaw_rad = truth.yaw()
    copy.truth_speed_mps = truth.speed_mps if truth.speed_mps is not None else np.full(n, np.nan)
    for c in _SIM_TRUTH_EXTRA:
        setattr(copy, c, None)
    for c, v in (("truth_lat_deg", lat), ("truth_lon_deg", lon), ("truth_alt_m", np.full(n, np.nan))):
        setattr(copy, c, v)
    return copy


def run(
    drive: Drive,
    filter: FilterName = "wheelspeed",
    config: ConfigLike = None,
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: Optional[float] = None,
    reference: Literal["auto", "truth", "gnss"] = "auto",
    calibration: CalibrationLike = None,
    smooth: bool = False,
    events: bool = False,
    truth: Any = None,
) -> Result:
    """Run one filter (``wsnav.FILTERS``) over a drive, in Rust with the GIL released.

    ``config`` (a dict or a path to the CLI's TOML file) is laid over ``drive.config`` section
    by section. ``gnss_outage_s=(start, end)`` removes GNSS from ``start`` to ``end`` seconds
    after the earliest sensor stamp, a negative ``end`` counting back from the last stamp: what
    the CLI's ``--gnss-outage START:END`` means. ``output_rate_hz`` defaults to the config's
    ``output.rate_hz`` (10 Hz). ``reference`` scores the outage against ``"truth"`` or
    ``"gnss"`` (as the paper does); ``"auto"`` takes truth when the drive has it.
    ``calibration`` starts the filter from a calibration (a warm start): a dict as
    ``result.calibration["final"]`` gives it, or a JSON file as the CLI's ``--calibration-out``
    writes it; a calibration of another vehicle (``vehicle.id`` in the config) is refused.
    ``smooth=True`` smooths the whole drive (fixed-interval, Rauch-Tung-Striebel): the result's
    arrays are smoothed and ``result.forward`` holds the forward pass (``metrics``, ``errors`` and
    ``calibration`` stay the forward pass's). ``events=True`` watches the rear radii for tyre
    events (a slow puncture, a tyre changed at a stop; ``result.events``), and reopens the radii
    when it sees one, as the CLI's ``run --events`` does. ``truth`` scores the outage against
    ground truth as the CLI's ``run --truth FILE`` does: a :class:`Truth`
    (:func:`read_truth` reads the CLI's truth CSV), a pandas DataFrame or a dict of arrays with
    ``stamp_ns`` and ``lat_deg``/``lon_deg`` (or ``east_m``/``north_m`` and an ``origin``),
    ``yaw_rad`` optional; it replaces any truth the drive carries, and ``reference`` is then
    ``"truth"`` (``reference="gnss"`` with it is a ``TypeError``: it would ignore the truth).

    A run that goes on but is not what it seems (measurements refused, wheel angles unwrapped,
    a wheel stuck, a calibration reopened, the clock reset) warns with :class:`WsnavWarning`, one
    warning per thing, naming how often (and, for refusals, when first); ``result.stats`` has
    the counts.

    >>> import wsnav
    >>> r = wsnav.run(wsnav.simulate(duration_s=30), filter="gyro", output_rate_hz=1)
    >>> len(r), r.state_names[-2:]
    (30, ['inv_gyro_scale', 'gyro_bias_over_scale_radps'])
    """
    if not isinstance(drive, Drive):
        raise InputError(f"drive must be a wsnav.Drive, not {type(drive).__name__}")
    if filter not in FILTERS:
        raise InputError(f"filter must be one of {FILTERS}, not {filter!r}")
    if filter in GYRO_FILTERS and len(drive.gyro_stamp_ns) == 0:
        # Without one, the gyro filter would run on the wheels' heading under its name.
        raise InputError(f"filter={filter!r} needs gyro samples and the drive has none "
                         "(no Imu topic, or no [can] yaw_rate): use 'wheelspeed'")
    user, origin = _config_dict(config)
    cfg = _merge(drive.config, user)
    if truth is not None:
        if reference == "gnss":
            raise TypeError("run: truth= given with reference='gnss', which would ignore it: drop one")
        drive = _with_truth(drive, as_truth(truth), cfg)
        reference = "truth"
    if reference == "auto":
        reference = "truth" if drive.has_truth else "gnss"
    calibration_json, calibration_path = _calibration_arg(calibration)
    result = Result(
        _wsnav._run(
            drive._streams(),
            filter,
            cfg,
            origin,
            _outage_arg(gnss_outage_s, drive.duration_s),
            None if output_rate_hz is None else float(output_rate_hz),
            reference,
            calibration_json,
            calibration_path,
            bool(smooth),
            bool(events),
        )
    )
    result.reference = "truth" if reference == "truth" else "gnss"
    result.config = cfg
    if result.forward is not None:
        result.forward.reference = result.reference
        result.forward.config = cfg
    _warn_about(result, drive)
    return result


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


from .can import read_can  # noqa: E402  (it builds on Drive and _config_dict above)
from .config import ConfigKey, config_keys, default_config, describe_config  # noqa: E402
from .geodesy import enu_from_ecef_vector, enu_from_geodetic, geodetic_from_ecef, geodetic_from_enu  # noqa: E402
from .loginfo import LogInfo, info  # noqa: E402
from .truth import Truth, as_truth, read_truth  # noqa: E402
