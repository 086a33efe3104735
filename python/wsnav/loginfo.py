"""``wsnav.info(path)``: what ``wsnav-cli info`` prints about a log, as data."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, TypedDict

from . import _wsnav

__all__ = ["ChannelInfo", "LogInfo", "info"]


class ChannelInfo(TypedDict):
    """One channel of the log."""

    id: int
    topic: str
    type: str  # the schema name, e.g. "sensor_msgs/msg/JointState"
    schema_encoding: str
    encoding: str  # the message encoding ("cdr")
    messages: Optional[int]
    first_log_time_ns: Optional[int]
    last_log_time_ns: Optional[int]
    rate_hz: Optional[float]
    sensor: Optional[str]  # the sensor the channel maps to ("wheels", "gnss_fix", ...), or None


class LogInfo(TypedDict):
    """A log's summary, as ``wsnav-cli info`` prints it."""

    file: str
    size_bytes: int
    profile: Optional[str]
    library: Optional[str]
    indexed: bool  # a summary and chunk index; False: the file was scanned
    summary_problem: Optional[str]
    compressions: List[str]
    message_count: Optional[int]
    start_log_time_ns: Optional[int]
    end_log_time_ns: Optional[int]
    duration_s: Optional[float]
    channels: List[ChannelInfo]
    sensors_without_channel: List[str]
    mapping_problem: Optional[str]  # why the sensor mapping failed (ambiguous channels, ...)
    scan_error: Optional[str]  # the file is damaged here; what is above was read before it


def info(path: Any, config: Any = None) -> LogInfo:
    """The summary of an MCAP log that ``wsnav-cli info`` prints: channels with their types,
    message counts, rates and the sensor each maps to (by message type, or by the topics of
    ``config``), the log's time span, index and compression.

    A damaged file is not an error here (as ``info`` lists what it could read): see
    ``scan_error``. A file that is not MCAP raises :class:`wsnav.McapError`.
    """
    from . import _config_dict, _path  # noqa: PLC0415 - the package imports this module

    cfg, origin = _config_dict(config)
    out: Dict[str, Any] = dict(_wsnav._info(_path(path), cfg, origin))
    return LogInfo(**out)  # type: ignore[typeddict-item]
