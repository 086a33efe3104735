"""Drives: sensor streams as numpy arrays (:class:`Drive`), from your arrays, the simulator
(:func:`simulate`) or an MCAP log (:func:`read_mcap`)."""

from __future__ import annotations

import os
import warnings
from typing import TYPE_CHECKING, Any, Dict, List, Literal, Mapping, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import _wsnav
from ._wsnav import ConfigError, InputError, McapError, WsnavWarning

if TYPE_CHECKING:
    import pandas as pd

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
    log_end_ns: Optional[int]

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
        # The log's end as the engine takes it for a negative outage END (a drive read from a log).
        end = arrays.get("log_end_ns")
        self.log_end_ns = None if end is None else int(end)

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


def _wheel_numbers(value: Any, n: int, what: str) -> Optional[str]:
    """A ``(wheel, numbers...)`` tuple or the CLI's ``WHEEL:N:N...`` text as that text."""
    if value is None:
        return None
    if isinstance(value, str):
        return value
    try:
        wheel, *numbers = value
        numbers = [float(v) for v in numbers]
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a (wheel, {n} numbers) tuple or 'wheel:...' text, not {value!r}") from None
    if len(numbers) != n:
        raise InputError(f"{what} must be a (wheel, {n} numbers) tuple or 'wheel:...' text, not {value!r}")
    return ":".join([str(wheel)] + [repr(v) for v in numbers])


def simulate(
    scenario: str = "garage",
    seed: int = 0,
    duration_s: Optional[float] = None,
    wheel_rate_hz: Optional[float] = None,
    ticks_per_rev: Optional[int] = None,
    gnss_rate_hz: Optional[float] = None,
    puncture: Union[None, str, Tuple[str, float, float, float]] = None,
    tyre_change: Union[None, str, Tuple[str, float, float]] = None,
    *,
    radius_left_m: Optional[float] = None,
    radius_right_m: Optional[float] = None,
    gyro_scale: Optional[float] = None,
    gyro_bias_radps: Optional[float] = None,
    start_s: Optional[float] = None,
    vehicle_id: Optional[str] = None,
) -> Drive:
    """Simulate a drive with the core's seeded simulator (see ``wsnav.SCENARIOS``): the options
    of ``wsnav-cli simulate``, the same names (with their units) and the same checks.

    ``puncture=(wheel, start_s, duration_s, drop_mm)`` (or the CLI's ``"left:300:60:0.5"``): a
    slow puncture, the radius of ``"left"``, ``"right"`` or ``"both"`` rear wheels falling by
    ``drop_mm`` millimetres over ``duration_s`` from ``start_s`` on. ``tyre_change=(wheel, at_s,
    step_mm)``: at the first standstill from ``at_s`` on, that radius steps by ``step_mm`` mm
    (the paper's loops never stop: use ``"stop-and-go"``). ``radius_left_m``,
    ``radius_right_m``, ``gyro_scale`` and ``gyro_bias_radps`` set the simulated car's true
    values, ``start_s`` the first stamp (seconds since the Unix epoch), ``vehicle_id`` its id
    (``drive.config["vehicle"]["id"]``: calibrations carry it).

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
    arrays = _wsnav._simulate(
        scenario, seed, duration_s, wheel_rate_hz, ticks_per_rev, gnss_rate_hz,
        _wheel_numbers(puncture, 3, "puncture"), _wheel_numbers(tyre_change, 2, "tyre_change"),
        radius_left_m, radius_right_m, gyro_scale, gyro_bias_radps, start_s, vehicle_id,
    )
    # An event asked for outside the drive (a puncture after its end): said, as the CLI does.
    for w in arrays.pop("warnings", None) or []:
        warnings.warn(f"simulate {scenario}: {w}", WsnavWarning, stacklevel=2)
    return Drive(arrays)


def read_mcap(path: PathLike, config: ConfigLike = None, *, strict: bool = True, prefetch: bool = True) -> Drive:
    """Read a ROS 2 MCAP log into a drive with the CLI's decoder (``wsnav_io::McapSource``).

    ``config`` is a path to the CLI's TOML file or a dict with the same keys (``topics``,
    ``joints``, ``input``, ``vehicle``, ...); without one, a ``<stem>.toml`` beside the log is
    its configuration, as for the CLI. Messages that could not be decoded are listed in
    ``drive.skipped``. A truncated or corrupt file raises :class:`McapError` unless
    ``strict=False``, which returns what was read before the damage with ``drive.error`` set.
    With ``input.wheel_velocity_unit = "mps"`` the wheels are kept as ``"speed_mps"``. ``path``
    is what ``open()`` takes: ``str``, ``bytes`` or ``os.PathLike``. ``prefetch`` (default
    True) reads and decompresses the file's chunks ahead on a thread of their own, the fastest
    for one log; ``prefetch=False`` does it inline on the calling thread, one thread per log, for
    many logs read side by side (``wsnav.dask.run_logs`` does that): the same drive either way.
    """
    path = _path(path)
    if config is None:
        # The one precedence rule: a <stem>.toml beside the log configures it unless one is given.
        config = _wsnav._beside(path)
    cfg, origin = _config_dict(config)
    out = _wsnav._read_mcap(path, cfg, origin, bool(prefetch))
    if out["error"] is not None and strict:
        raise McapError(f"{out['error']} (pass strict=False to keep the {len(out['wheel_stamp_ns'])} wheel samples read before it)")
    out["config"] = cfg
    return Drive(out)


