# Stubs of the compiled module (crates/wsnav-py); checked by `python -m mypy.stubtest wsnav._wsnav`.
from typing import Any, Dict, List, Optional, Tuple, Union, final

from typing_extensions import Self, disjoint_base

import numpy as np
import numpy.typing as npt

__all__ = [
    "CalibrationError",
    "ConfigError",
    "DbcError",
    "FILTERS",
    "GYRO_FILTERS",
    "GyroEquivalentFilter",
    "FusedFilter",
    "GyroFilter",
    "InputError",
    "McapError",
    "NumericalError",
    "OutputError",
    "SCENARIOS",
    "StreamingFilter",
    "TextLogError",
    "TruthError",
    "WheelspeedEquivalentFilter",
    "WheelspeedFilter",
    "WsnavError",
    "WsnavWarning",
    "__version__",
    "_beside",
    "_check_config",
    "_config_keys",
    "_config_markdown",
    "_default_config",
    "_default_filters",
    "_duplicate_rows",
    "_enu",
    "_filters_of",
    "_fleet_logs",
    "_geodetic_from_ecef",
    "_geodetic_from_enu",
    "_info",
    "_load_config",
    "_outage_metrics",
    "_read_can",
    "_read_mcap",
    "_read_truth",
    "_run",
    "_run_log",
    "_run_options",
    "_simulate",
    "_simulate_options",
    "_study_reference",
    "_sweep",
    "_summary_header",
    "_write_csv",
    "_estimate_table",
    "_FILTER_STYLES",
]

__version__: str
FILTERS: List[str]
GYRO_FILTERS: List[str]
SCENARIOS: List[str]
_FILTER_STYLES: List[Tuple[str, str, Optional[str]]]

class WsnavError(Exception): ...
class InputError(WsnavError, ValueError): ...
class ConfigError(WsnavError, ValueError):
    key: Optional[str]
class McapError(WsnavError, OSError): ...
class DbcError(WsnavError, ValueError): ...
class TextLogError(WsnavError, ValueError): ...
class CalibrationError(WsnavError, ValueError): ...
class TruthError(WsnavError, ValueError): ...
class OutputError(WsnavError, ValueError): ...
class NumericalError(WsnavError, ArithmeticError): ...
class WsnavWarning(UserWarning): ...

def _load_config(path: str) -> Dict[str, Any]: ...
def _check_config(config: Dict[str, Any], origin: str = "config") -> None: ...
def _default_config(preset: str = "default") -> Dict[str, Any]: ...
def _config_keys() -> Tuple[List[Tuple[str, str, str, str, str]], List[Tuple[str, str]]]: ...
def _config_markdown() -> str: ...
def _info(path: str, config: Optional[Dict[str, Any]], config_origin: str) -> Dict[str, Any]: ...
def _write_csv(path: str, filters: List[Dict[str, Any]]) -> None: ...
def _estimate_table(filters: List[Dict[str, Any]]) -> List[Tuple[str, str, Any]]: ...
def _geodetic_from_enu(
    east_m: npt.NDArray[np.float64],
    north_m: npt.NDArray[np.float64],
    up_m: npt.NDArray[np.float64],
    origin_lat_deg: float,
    origin_lon_deg: float,
    origin_alt_m: float,
) -> List[npt.NDArray[np.float64]]: ...
def _simulate(
    scenario: str,
    seed: int,
    duration_s: Optional[float] = None,
    wheel_rate_hz: Optional[float] = None,
    ticks_per_rev: Optional[int] = None,
    gnss_rate_hz: Optional[float] = None,
    puncture: Optional[str] = None,
    tyre_change: Optional[str] = None,
    radius_left_m: Optional[float] = None,
    radius_right_m: Optional[float] = None,
    gyro_scale: Optional[float] = None,
    gyro_bias_radps: Optional[float] = None,
    start_s: Optional[float] = None,
    vehicle_id: Optional[str] = None,
) -> Dict[str, Any]: ...
def _read_mcap(path: str, config: Optional[Dict[str, Any]], config_origin: str, prefetch: bool = True) -> Dict[str, Any]: ...
def _read_can(
    can: Optional[str],
    nmea: Optional[str],
    config: Optional[Dict[str, Any]],
    config_origin: str,
    config_path: Optional[str],
    time_offset_s: Optional[float],
) -> Dict[str, Any]: ...
def _run(
    *,
    streams: Optional[Dict[str, Any]] = None,
    log: Optional[str] = None,
    can: Optional[str] = None,
    nmea: Optional[str] = None,
    filter: Optional[str] = None,
    config: Optional[Dict[str, Any]] = None,
    config_origin: str = "config",
    config_path: Optional[str] = None,
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: Optional[float] = None,
    truth: Optional[Dict[str, Any]] = None,
    calibration_json: Optional[str] = None,
    calibration_path: Optional[str] = None,
    smooth: bool = False,
    tyre_events: bool = False,
    time_offset_s: Union[None, float, str] = None,
    csv: Optional[str] = None,
    events_path: Optional[str] = None,
    prefetch: bool = True,
    end_ns: Optional[int] = None,
    name: str = "drive",
    report: Optional[str] = None,
    parquet: Optional[str] = None,
    sweep_s: Optional[List[float]] = None,
    scalar: str = "f64",
) -> Dict[str, Any]: ...
def _sweep(
    *,
    streams: Optional[Dict[str, Any]] = None,
    log: Optional[str] = None,
    can: Optional[str] = None,
    nmea: Optional[str] = None,
    filter: Optional[str] = None,
    config: Optional[Dict[str, Any]] = None,
    config_origin: str = "config",
    config_path: Optional[str] = None,
    truth: Optional[Dict[str, Any]] = None,
    time_offset_s: Union[None, float, str] = None,
    lengths_s: Optional[List[float]] = None,
    step_s: float = 20.0,
    warmup_s: float = 30.0,
    jobs: Optional[int] = None,
    name: str = "drive",
    report: Optional[str] = None,
) -> Dict[str, str]: ...
def _study_reference(
    scenario: str = "garage",
    seed: int = 0,
    duration_s: Optional[float] = None,
    filter: str = "wheelspeed",
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: float = 10.0,
) -> Dict[str, Any]: ...
def _outage_metrics(
    stamp_ns: npt.NDArray[np.int64],
    east_m: npt.NDArray[np.float64],
    north_m: npt.NDArray[np.float64],
    yaw_rad: npt.NDArray[np.float64],
    speed_mps: npt.NDArray[np.float64],
    reference_stamp_ns: npt.NDArray[np.int64],
    reference_east_m: npt.NDArray[np.float64],
    reference_north_m: npt.NDArray[np.float64],
    reference_yaw_rad: npt.NDArray[np.float64],
    outage_start_ns: int,
    outage_end_ns: int,
) -> Dict[str, Any]: ...
def _geodetic_from_ecef(
    x_m: npt.NDArray[np.float64], y_m: npt.NDArray[np.float64], z_m: npt.NDArray[np.float64]
) -> List[npt.NDArray[np.float64]]: ...
def _enu(
    a: npt.NDArray[np.float64],
    b: npt.NDArray[np.float64],
    c: npt.NDArray[np.float64],
    origin_lat_deg: float,
    origin_lon_deg: float,
    origin_alt_m: float,
    vectors: bool = False,
) -> List[npt.NDArray[np.float64]]: ...
def _read_truth(path: str, origin: Optional[Tuple[float, float, float]] = None) -> Dict[str, Any]: ...
def _beside(path: str) -> Optional[str]: ...
def _run_options() -> List[Tuple[str, str, str, str, str]]: ...
def _simulate_options() -> List[Tuple[str, str, str]]: ...
def _default_filters() -> Tuple[List[str], List[str]]: ...
def _filters_of(text: str) -> List[str]: ...
def _fleet_logs(paths: List[str]) -> List[Tuple[str, str, str, Optional[str]]]: ...
def _summary_header(with_outage: bool) -> str: ...
def _duplicate_rows(path: str, stem: str, folder: str, of: str, with_outage: bool) -> Dict[str, Any]: ...
def _run_log(
    path: str,
    stem: str,
    folder: str,
    filter: Optional[str] = None,
    config: Optional[Dict[str, Any]] = None,
    config_origin: str = "config",
    config_path: Optional[str] = None,
    gnss_outage_s: Optional[Tuple[float, float]] = None,
    output_rate_hz: Optional[float] = None,
    prefetch: bool = False,
    threads: bool = False,
) -> Tuple[Optional[Dict[str, Any]], Dict[str, Any]]: ...

@disjoint_base
class StreamingFilter:
    """One measurement at a time into a core filter of any kind (``wsnav.FILTERS``); the named
    classes below are its subclasses."""

    def __new__(cls, filter: str, config: Optional[Dict[str, Any]] = None) -> Self: ...
    def push_wheels(self, stamp_ns: int, *, left_rad: float, right_rad: float) -> str: ...
    def push_wheel_rates(self, stamp_ns: int, *, left_radps: float, right_radps: float) -> str: ...
    def push_wheel_speeds(self, stamp_ns: int, *, left_mps: float, right_mps: float) -> str: ...
    def push_gnss_fix(
        self,
        stamp_ns: int,
        *,
        lat_deg: float,
        lon_deg: float,
        alt_m: float = 0.0,
        sigma_east_m: Optional[float] = None,
        sigma_north_m: Optional[float] = None,
    ) -> str: ...
    def push_gnss_velocity(self, stamp_ns: int, *, east_mps: float, north_mps: float, sigma_mps: Optional[float] = None) -> str: ...
    def push_gnss_speed(self, stamp_ns: int, *, speed_mps: float, sigma_mps: Optional[float] = None) -> str: ...
    def push_gyro(self, stamp_ns: int, *, yaw_rate_radps: float) -> str: ...
    @property
    def state(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def covariance(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def state_names(self) -> List[str]: ...
    @property
    def name(self) -> str: ...
    @property
    def stats(self) -> Dict[str, Any]: ...
    def estimate(self) -> Optional[Dict[str, Any]]: ...
    @property
    def measurement_count(self) -> int: ...
    def __copy__(self) -> Self: ...
    def __deepcopy__(self, _memo: Optional[Any] = None) -> Self: ...
    def __getstate__(self) -> Tuple[Dict[str, Any], bytes, int]: ...
    def __setstate__(self, state: Tuple[Dict[str, Any], bytes, int]) -> None: ...
    def __reduce__(self) -> Tuple[type, Tuple[str, ...], Tuple[Dict[str, Any], bytes, int]]: ...

@final
class FusedFilter(StreamingFilter):
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...

@final
class WheelspeedFilter(StreamingFilter):
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...

@final
class GyroFilter(StreamingFilter):
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...

@final
class WheelspeedEquivalentFilter(StreamingFilter):
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...

@final
class GyroEquivalentFilter(StreamingFilter):
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...
