# Stubs of the compiled module (crates/wsnav-py); checked by `python -m mypy.stubtest wsnav._wsnav`.
from typing import Any, Dict, List, Optional, Tuple, final

from typing_extensions import Self

import numpy as np
import numpy.typing as npt

__all__ = [
    "ConfigError",
    "FILTERS",
    "GyroEquivalentFilter",
    "GyroFilter",
    "InputError",
    "McapError",
    "NumericalError",
    "SCENARIOS",
    "WheelspeedEquivalentFilter",
    "WheelspeedFilter",
    "WsnavError",
    "WsnavWarning",
    "__version__",
    "_check_config",
    "_enu",
    "_geodetic_from_ecef",
    "_load_config",
    "_outage_metrics",
    "_read_can",
    "_read_mcap",
    "_run",
    "_simulate",
    "_study_reference",
]

__version__: str
FILTERS: List[str]
SCENARIOS: List[str]

class WsnavError(Exception): ...
class InputError(WsnavError, ValueError): ...
class ConfigError(WsnavError, ValueError): ...
class McapError(WsnavError, OSError): ...
class NumericalError(WsnavError, ArithmeticError): ...
class WsnavWarning(UserWarning): ...

def _load_config(path: str) -> Dict[str, Any]: ...
def _check_config(config: Dict[str, Any], origin: str = "config") -> None: ...
def _simulate(
    scenario: str,
    seed: int,
    duration_s: Optional[float],
    wheel_rate_hz: Optional[float],
    ticks_per_rev: Optional[int],
    gnss_rate_hz: Optional[float],
    puncture: Optional[Tuple[str, float, float, float]] = None,
    tyre_change: Optional[Tuple[str, float, float]] = None,
) -> Dict[str, Any]: ...
def _read_mcap(path: str, config: Optional[Dict[str, Any]], config_origin: str) -> Dict[str, Any]: ...
def _read_can(
    can: Optional[str],
    nmea: Optional[str],
    config: Optional[Dict[str, Any]],
    config_origin: str,
    config_path: Optional[str],
    time_offset_s: Optional[float],
) -> Dict[str, Any]: ...
def _run(
    streams: Dict[str, Any],
    filter: str,
    config: Optional[Dict[str, Any]],
    config_origin: str,
    gnss_outage_s: Optional[Tuple[float, float]],
    output_rate_hz: Optional[float],
    reference: str,
    calibration_json: Optional[str] = None,
    calibration_path: Optional[str] = None,
    smooth: bool = False,
    tyre_events: bool = False,
) -> Dict[str, Any]: ...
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

@final
class WheelspeedFilter:
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...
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
        sigma_east_m: float = ...,
        sigma_north_m: float = ...,
    ) -> str: ...
    def push_gnss_velocity(self, stamp_ns: int, *, east_mps: float, north_mps: float, sigma_mps: float = ...) -> str: ...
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

@final
class GyroFilter:
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...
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
        sigma_east_m: float = ...,
        sigma_north_m: float = ...,
    ) -> str: ...
    def push_gnss_velocity(self, stamp_ns: int, *, east_mps: float, north_mps: float, sigma_mps: float = ...) -> str: ...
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

@final
class WheelspeedEquivalentFilter:
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...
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
        sigma_east_m: float = ...,
        sigma_north_m: float = ...,
    ) -> str: ...
    def push_gnss_velocity(self, stamp_ns: int, *, east_mps: float, north_mps: float, sigma_mps: float = ...) -> str: ...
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

@final
class GyroEquivalentFilter:
    def __new__(cls, config: Optional[Dict[str, Any]] = None) -> Self: ...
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
        sigma_east_m: float = ...,
        sigma_north_m: float = ...,
    ) -> str: ...
    def push_gnss_velocity(self, stamp_ns: int, *, east_mps: float, north_mps: float, sigma_mps: float = ...) -> str: ...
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
