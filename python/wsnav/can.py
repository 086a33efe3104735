"""CAN logs and NMEA files as drives: :func:`read_can`."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Optional, Union

from . import _wsnav

if TYPE_CHECKING:
    from . import ConfigLike, Drive

PathLike = Union[str, "os.PathLike[str]"]


def read_can(
    path: Optional[PathLike],
    config: "ConfigLike" = None,
    nmea: Optional[PathLike] = None,
    *,
    time_offset_s: Optional[float] = None,
) -> "Drive":
    """Read a candump log (``candump -l``) and/or an NMEA 0183 file into a drive.

    The candump frames are decoded through the ``[can]`` table of ``config`` (a path to the
    CLI's TOML file, whose relative ``dbc`` is taken from the file's folder, or a dict with the
    same keys): rear wheel speeds, and the car's yaw rate as the gyro. With ``nmea`` the GNSS
    comes from the NMEA file (UTC) and the candump stamps are moved onto its clock by the offset
    estimated from wheel and GNSS speed (or by ``time_offset_s``: GNSS time minus candump time);
    ``drive.clock`` then holds ``time_offset_ns`` and the estimate (``estimate_ns``, ``sigma_s``,
    ``correlation``, ...). ``path=None`` reads the NMEA file alone. Lines that gave no
    measurement are listed in ``drive.skipped``. MCAP logs with ``can_msgs/msg/Frame`` are read
    by :func:`read_mcap` through the same ``config``.
    """
    from . import Drive, _config_dict

    config_path = os.fsdecode(config) if isinstance(config, (str, bytes, os.PathLike)) else None
    cfg, origin = _config_dict(config)
    out = _wsnav._read_can(
        None if path is None else os.fspath(path),
        None if nmea is None else os.fspath(nmea),
        None if config_path is not None else cfg,
        origin,
        config_path,
        time_offset_s,
    )
    out["config"] = cfg
    return Drive(out)
