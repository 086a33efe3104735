"""wsnav: vehicle position, heading and yaw rate from GNSS and differential wheel speeds.

The estimators of Carlson, Gerdes and Powell ("Practical Position and Yaw Rate Estimation with
GPS and Differential Wheelspeeds"), over numpy arrays and MCAP logs. Every number comes from
the Rust core (``wsnav-core``) through the run engine the command line runs (``wsnav-run``),
so Python, the CLI and Rust give the same numbers for the same input.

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

from . import _wsnav
from ._drive import (
    BoolArray,
    CalibrationLike,
    ConfigLike,
    Drive,
    FilterName,
    FloatArray,
    IntArray,
    PathLike,
    _config_dict,
    _path,
    read_mcap,
    simulate,
)
from ._result import ErrorSeries, Result
from ._run import FilterOption, run
from ._wsnav import (
    FILTERS,
    GYRO_FILTERS,
    SCENARIOS,
    CalibrationError,
    ConfigError,
    DbcError,
    FusedFilter,
    GyroEquivalentFilter,
    GyroFilter,
    InputError,
    McapError,
    NumericalError,
    OutputError,
    StreamingFilter,
    TextLogError,
    TruthError,
    WheelspeedEquivalentFilter,
    WheelspeedFilter,
    WsnavError,
    WsnavWarning,
)

__version__: str = _wsnav.__version__

from ._metrics import outage_metrics  # noqa: E402  (it builds on Result and the truth module)
from .can import read_can  # noqa: E402  (it builds on Drive and _config_dict above)
from .config import ConfigKey, config_keys, default_config, describe_config  # noqa: E402
from .geodesy import enu_from_ecef_vector, enu_from_geodetic, geodetic_from_ecef, geodetic_from_enu  # noqa: E402
from .loginfo import LogInfo, info  # noqa: E402
from ._sweep import SweepResult, sweep  # noqa: E402  (it builds on the run module)
from .truth import Truth, as_truth, read_truth  # noqa: E402

__all__ = [
    "FILTERS",
    "GYRO_FILTERS",
    "SCENARIOS",
    "BoolArray",
    "CalibrationError",
    "CalibrationLike",
    "ConfigError",
    "ConfigKey",
    "ConfigLike",
    "DbcError",
    "Drive",
    "ErrorSeries",
    "FilterName",
    "FilterOption",
    "FloatArray",
    "FusedFilter",
    "GyroEquivalentFilter",
    "GyroFilter",
    "InputError",
    "IntArray",
    "LogInfo",
    "McapError",
    "NumericalError",
    "OutputError",
    "PathLike",
    "Result",
    "StreamingFilter",
    "SweepResult",
    "TextLogError",
    "Truth",
    "TruthError",
    "WheelspeedEquivalentFilter",
    "WheelspeedFilter",
    "WsnavError",
    "WsnavWarning",
    "as_truth",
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
    "sweep",
]
