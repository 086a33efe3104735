"""Plots of a :class:`wsnav.Result` (matplotlib, the optional extra ``pip install ".[plot]"``).

Each function draws on ``ax`` (a new figure when None) and returns the matplotlib Figure.

>>> import wsnav, wsnav.plot  # doctest: +SKIP
>>> drive = wsnav.simulate(duration_s=60)  # doctest: +SKIP
>>> result = wsnav.run(drive, gnss_outage_s=(30, -5))  # doctest: +SKIP
>>> fig = wsnav.plot.trajectory(result, drive)  # doctest: +SKIP
>>> fig.savefig("trajectory.png")  # doctest: +SKIP
"""

from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np

from . import Drive, Result, enu_from_geodetic

__all__ = ["convergence", "outage_error", "trajectory"]


def _axes(ax: Any) -> Tuple[Any, Any]:
    if ax is not None:
        return ax.figure, ax
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise ImportError('wsnav.plot needs matplotlib: pip install ".[plot]" (or pip install matplotlib)') from None
    fig, ax = plt.subplots(figsize=(7, 5))
    return fig, ax


def _seconds(result: Result, stamp_ns: np.ndarray) -> np.ndarray:
    t0 = result.stamp_ns[0] if len(result) else (stamp_ns[0] if len(stamp_ns) else 0)
    return (np.asarray(stamp_ns, dtype=np.int64) - t0) * 1e-9


def _in_outage(result: Result, stamp_ns: np.ndarray) -> np.ndarray:
    if result.outage_ns is None:
        return np.zeros(len(stamp_ns), dtype=bool)
    start, end = result.outage_ns
    return (stamp_ns >= start) & (stamp_ns < end)


def trajectory(result: Result, drive: Optional[Drive] = None, *, ax: Any = None) -> Any:
    """Estimated rear-axle track (ENU) against the GNSS fixes and, when the drive has it, the
    ground truth; the estimate during the GNSS outage is drawn in a second colour."""
    fig, ax = _axes(ax)
    if drive is not None and len(drive.fix_stamp_ns) and result.origin is not None:
        e, n, _ = enu_from_geodetic(drive.fix_lat_deg, drive.fix_lon_deg, drive.fix_alt_m, origin=result.origin)
        ax.plot(e, n, ".", ms=2, color="0.6", label="GNSS fixes (all, incl. the cut ones)")
    if drive is not None and drive.has_truth:
        ax.plot(drive.truth_east_m, drive.truth_north_m, "-", lw=1, color="k", label="truth")
    out = _in_outage(result, result.stamp_ns)
    ax.plot(np.where(out, np.nan, result.east_m), np.where(out, np.nan, result.north_m), "-", lw=1.5, label=f"{result.filter} (GNSS)")
    if out.any():
        ax.plot(result.east_m[out], result.north_m[out], "-", lw=1.5, label=f"{result.filter} (GNSS outage)")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize="small")
    ax.set_title("trajectory")
    return fig


def outage_error(result: Result, *, ax: Any = None) -> Any:
    """Position error against the reference during the GNSS outage, over time since it began."""
    fig, ax = _axes(ax)
    e = result.errors
    t0 = result.outage_ns[0] if result.outage_ns is not None else (e.stamp_ns[0] if len(e.stamp_ns) else 0)
    ax.plot((e.stamp_ns - t0) * 1e-9, e.position_m, label=result.filter)
    ax.set_xlabel("time since GNSS was cut (s)")
    ax.set_ylabel("position error (m)")
    ax.set_title("error growth during the outage")
    ax.legend(loc="best", fontsize="small")
    return fig


def convergence(result: Result, *, ax: Any = None) -> Any:
    """Wheel radius estimates over time and, for the gyro filters, gyro scale and bias
    (on a second y axis)."""
    fig, ax = _axes(ax)
    t = _seconds(result, result.stamp_ns)
    ax.plot(t, result.radius_left_m, label="radius left (m)")
    ax.plot(t, result.radius_right_m, label="radius right (m)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("effective radius (m)")
    ax.set_title("parameter convergence")
    lines, labels = ax.get_legend_handles_labels()
    if np.isfinite(result.gyro_scale).any():
        ax2 = ax.twinx()
        ax2.plot(t, result.gyro_scale, "--", color="C2", label="gyro scale a")
        ax2.plot(t, result.gyro_bias_radps, ":", color="C3", label="gyro bias b (rad/s)")
        ax2.set_ylabel("gyro scale / bias")
        more = ax2.get_legend_handles_labels()
        lines, labels = lines + more[0], labels + more[1]
    ax.legend(lines, labels, loc="best", fontsize="small")
    return fig
