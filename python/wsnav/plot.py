"""Plots of a :class:`wsnav.Result` (matplotlib, the optional extra ``pip install ".[plot]"``).

Each function returns the matplotlib Figure. With ``ax=None`` it makes its own figure (with
its panels); with ``ax`` it draws on that axes, so that several results share one plot: call
:func:`trajectory` once per filter on the same ``ax`` and the GNSS fixes and the truth are
drawn once, each filter in its own colour.

>>> import wsnav, wsnav.plot  # doctest: +SKIP
>>> drive = wsnav.simulate(duration_s=60)  # doctest: +SKIP
>>> result = wsnav.run(drive, gnss_outage_s=(30, -5))  # doctest: +SKIP
>>> fig = wsnav.plot.trajectory(result, drive)  # doctest: +SKIP
>>> fig.savefig("trajectory.png")  # doctest: +SKIP
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import Drive, Result, _wsnav, enu_from_geodetic

__all__ = ["convergence", "outage_error", "trajectory"]

#: One colour per filter, the same in every plot and in the HTML report's charts
#: (``wsnav_report::plot::FILTER_STYLES``, the one table both draw from).
COLORS: Dict[str, str] = {name: color for name, color, _ in _wsnav._FILTER_STYLES}
TRUTH_COLOR = "k"
GNSS_COLOR = "0.55"
OUTAGE_SHADE = "0.92"


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        raise ImportError('wsnav.plot needs matplotlib: pip install ".[plot]" (or pip install matplotlib)') from None
    return plt


def _color(result: Result) -> str:
    return COLORS.get(result.filter, "C5")


def _t0(result: Result, drive: Optional[Drive] = None) -> int:
    if len(result):
        return int(result.stamp_ns[0])
    if drive is not None and len(drive.wheel_stamp_ns):
        return int(drive.wheel_stamp_ns[0])
    return 0


def _seconds(stamp_ns: Any, t0: int) -> np.ndarray:
    return (np.asarray(stamp_ns, dtype=np.int64) - t0) * 1e-9


def _in_outage(result: Result, stamp_ns: np.ndarray) -> np.ndarray:
    if result.outage_ns is None:
        return np.zeros(len(stamp_ns), dtype=bool)
    start, end = result.outage_ns
    return (stamp_ns >= start) & (stamp_ns <= end)


def _has_label(ax: Any, label: str) -> bool:
    return any(line.get_label() == label for line in ax.get_lines())


def _reference_name(result: Result) -> str:
    return "truth" if getattr(result, "reference", "gnss") == "truth" else "GNSS"


def _shade_outage(ax: Any, result: Result, t0: int) -> None:
    if result.outage_ns is None:
        return
    a, b = _seconds(np.array(result.outage_ns), t0)
    label = "GNSS outage"
    already = any(p.get_label() == label for p in ax.patches)
    ax.axvspan(a, b, color=OUTAGE_SHADE, zorder=0, label=None if already else label)


def _steady_limits(values: Sequence[np.ndarray], t: np.ndarray, *, min_span: float) -> Optional[Tuple[float, float]]:
    """A y-range from the steady state: the values after the first quarter of the time (the
    start-up transient clipped), padded; at least ``min_span`` wide so a flat line shows."""
    if not len(t):
        return None
    late = t >= t[0] + 0.25 * (t[-1] - t[0])
    pts = np.concatenate([np.asarray(v)[late] if len(v) == len(t) else np.asarray(v) for v in values])
    pts = pts[np.isfinite(pts)]
    if not pts.size:
        return None
    lo, hi = float(pts.min()), float(pts.max())
    pad = max(0.25 * (hi - lo), 0.5 * min_span)
    return lo - pad, hi + pad


def trajectory(result: Result, drive: Optional[Drive] = None, *, ax: Any = None, error_panel: bool = True) -> Any:
    """The estimated rear-axle track (ENU) against the GNSS fixes and, when the drive has it,
    the ground truth. The stretch driven without GNSS is drawn thick, over the truth, with its
    start (circle) and end (cross) marked; the rest of the estimate thin. With ``ax=None`` a
    second panel below shows the position error during the outage over time, so that a 1 m
    error on a 100 m loop can be seen (``error_panel=False``: no panel).

    Several filters on one plot: ``fig = trajectory(r1, drive)``, then
    ``trajectory(r2, drive, ax=fig.axes[0])``: the fixes and the truth are drawn once, each
    filter in its colour (``wsnav.plot.COLORS``), and its error joins the error panel. The
    aspect is always equal (a metre is a metre on both axes, as in the HTML report), so that a
    lateral error is not drawn 25 times larger on a long straight road; the error panel shows
    the error's size over time.
    """
    plt = _pyplot()
    err_ax = None
    if ax is None:
        if error_panel and result.outage_ns is not None:
            fig, (ax, err_ax) = plt.subplots(2, 1, figsize=(7.5, 8.5), height_ratios=[3, 1], layout="constrained")
        else:
            fig, ax = plt.subplots(figsize=(7.5, 6.5), layout="constrained")
        fig._wsnav_error_axes = {id(ax): err_ax}
    else:
        fig = ax.figure
        err_ax = getattr(fig, "_wsnav_error_axes", {}).get(id(ax))
    color = _color(result)
    origin = result.output_origin or result.origin
    if drive is not None and len(drive.fix_stamp_ns) and origin is not None and not _has_label(ax, "GNSS fixes"):
        e, n, _ = enu_from_geodetic(drive.fix_lat_deg, drive.fix_lon_deg, drive.fix_alt_m, origin=origin)
        ax.plot(e, n, ".", ms=2, color=GNSS_COLOR, label="GNSS fixes", zorder=1)
    if drive is not None and drive.has_truth and not _has_label(ax, "truth"):
        ax.plot(drive.truth_east_m, drive.truth_north_m, "-", lw=0.8, color=TRUTH_COLOR, label="truth", zorder=2)
    out = _in_outage(result, result.stamp_ns)
    ax.plot(result.east_m, result.north_m, "-", lw=0.9, alpha=0.6, color=color, label=f"{result.filter} (with GNSS)", zorder=3)
    if out.any():
        e, n = result.east_m[out], result.north_m[out]
        ax.plot(e, n, "-", lw=2.4, color=color, label=f"{result.filter} (GNSS outage)", zorder=4)
        ax.plot(e[0], n[0], "o", ms=8, mfc=color, mec="k", zorder=5, label=f"{result.filter} outage start")
        ax.plot(e[-1], n[-1], "X", ms=10, mfc=color, mec="k", zorder=5, label=f"{result.filter} outage end")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("trajectory")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", borderaxespad=0.0)
    if err_ax is not None:
        outage_error(result, ax=err_ax)
        err_ax.set_title("")
    return fig


def outage_error(result: Result, *, ax: Any = None) -> Any:
    """Position error during the GNSS outage over the time since GNSS was cut, against the
    run's reference (the y-label says which: truth or GNSS)."""
    if ax is None:
        fig, ax = _pyplot().subplots(figsize=(7, 4), layout="constrained")
    else:
        fig = ax.figure
    e = result.errors
    t0 = result.outage_ns[0] if result.outage_ns is not None else (e.stamp_ns[0] if len(e.stamp_ns) else 0)
    ax.plot((e.stamp_ns - t0) * 1e-9, e.position_m, color=_color(result), label=result.filter)
    ax.set_xlabel("time since GNSS was cut (s)")
    ax.set_ylabel(f"position error against {_reference_name(result)} (m)")
    ax.set_title("error growth during the outage")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize="small")
    return fig


def convergence(result: Result, drive: Optional[Drive] = None, *, ax: Any = None) -> Any:
    """The calibration over time: the wheel radii in one panel and, for the gyro filters, the
    gyro scale ``a`` and bias ``b`` each in its own panel. The truth is drawn where it is known
    (a simulated ``drive``), the GNSS outage shaded, the y-range set from the steady state (the
    first quarter's start-up transient clipped: the axes say so) and the legends outside the
    data.

    With ``ax`` (one axes), only the radii are drawn there.
    """
    t0 = _t0(result, drive)
    t = _seconds(result.stamp_ns, t0)
    gyro = bool(np.isfinite(result.gyro_scale).any())
    if ax is None:
        rows = 3 if gyro else 1
        fig, axes = _pyplot().subplots(rows, 1, figsize=(8, 2.6 * rows + 0.6), sharex=True, layout="constrained", squeeze=False)
        panels: List[Any] = list(axes[:, 0])
    else:
        fig, panels = ax.figure, [ax]
        gyro = False
    truth = drive.vehicle_truth if drive is not None and drive.vehicle_truth else None
    truth_t = _seconds(drive.truth_stamp_ns, t0) if drive is not None and drive.truth_stamp_ns is not None else None

    def truth_series(column: str, key: str) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        v = getattr(drive, column, None) if drive is not None else None
        if v is not None and truth_t is not None and len(v) == len(truth_t):
            return truth_t, np.asarray(v)
        if truth is not None and key in truth and len(t):
            return np.array([t[0], t[-1]]), np.full(2, float(truth[key]))
        return None

    def panel(a: Any, series: Sequence[Tuple[np.ndarray, str, str]], truths: Sequence[Tuple[Optional[Tuple[np.ndarray, np.ndarray]], str, str]],
              ylabel: str, min_span: float) -> None:
        _shade_outage(a, result, t0)
        for values, label, color in series:
            a.plot(t, values, "-", lw=1.3, color=color, label=label)
        for tr, label, color in truths:
            if tr is not None:
                a.plot(tr[0], tr[1], "--", lw=1.0, color=color, label=label)
        lim = _steady_limits([v for v, _, _ in series] + [tr[1] for tr, _, _ in truths if tr is not None], t, min_span=min_span)
        if lim is not None:
            a.set_ylim(*lim)
            clipped = any(np.nanmin(v) < lim[0] or np.nanmax(v) > lim[1] for v, _, _ in series if np.isfinite(v).any())
            if clipped:
                a.text(0.005, 0.97, "start-up transient clipped", transform=a.transAxes, fontsize="x-small", va="top", color="0.4")
        a.set_ylabel(ylabel)
        a.grid(alpha=0.3)
        a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", borderaxespad=0.0)

    panel(
        panels[0],
        [(result.radius_left_m, "left (estimate)", "C0"), (result.radius_right_m, "right (estimate)", "C1")],
        [(truth_series("truth_radius_left_m", "radius_left_m"), "left (truth)", "C0"),
         (truth_series("truth_radius_right_m", "radius_right_m"), "right (truth)", "C1")],
        "effective radius (m)",
        min_span=2e-3,
    )
    panels[0].set_title(f"calibration: {result.filter}")
    if gyro:
        panel(panels[1], [(result.gyro_scale, "scale a (estimate)", "C2")], [(truth_series("", "gyro_scale"), "scale a (truth)", "C2")],
              "gyro scale a", min_span=2e-3)
        panel(panels[2], [(result.gyro_bias_radps, "bias b (estimate)", "C3")], [(truth_series("", "gyro_bias_radps"), "bias b (truth)", "C3")],
              "gyro bias b (rad/s)", min_span=1e-3)
    panels[-1].set_xlabel("time (s)")
    return fig
