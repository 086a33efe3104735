"""Issue 10, plots an analyst would put in a report: checked on the figures' own structure
(panels, limits, legends, colours); the PNGs were looked at when they were made."""

from __future__ import annotations

import numpy as np
import pytest

import wsnav

mpl = pytest.importorskip("matplotlib")
mpl.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import wsnav.plot  # noqa: E402


@pytest.fixture(scope="module")
def garage() -> wsnav.Drive:
    return wsnav.simulate("garage", seed=1, duration_s=120)


@pytest.fixture(scope="module")
def runs(garage: wsnav.Drive) -> dict:
    return {f: wsnav.run(garage, filter=f, gnss_outage_s=(80, -5)) for f in ("wheelspeed", "gyro")}


def _legend_outside(fig, ax) -> bool:
    fig.canvas.draw()
    legend = ax.get_legend()
    return legend is not None and legend.get_window_extent().x0 >= ax.get_window_extent().x1


def test_convergence_has_a_panel_per_parameter_with_truth_outage_and_steady_limits(garage: wsnav.Drive, runs: dict) -> None:
    r = runs["gyro"]
    fig = wsnav.plot.convergence(r, garage)
    radii, scale, bias = fig.axes
    assert "radius" in radii.get_ylabel() and "scale" in scale.get_ylabel() and "bias" in bias.get_ylabel()
    truth = garage.vehicle_truth or {}
    for ax, key in ((scale, "gyro_scale"), (bias, "gyro_bias_radps")):
        labels = [line.get_label() for line in ax.get_lines()]
        assert any("truth" in label for label in labels), labels
        lo, hi = ax.get_ylim()
        assert lo < truth[key] < hi
        assert any(p.get_label() == "GNSS outage" for p in ax.patches)
        assert _legend_outside(fig, ax)
    # The bias has its own axis: its range is the bias's, not the scale's (it was a flat line at 0).
    lo, hi = bias.get_ylim()
    assert 0 < lo and hi - lo < 0.01
    # The y-range is the steady state's: the radii's start (the nominal 0.31 m) is clipped.
    lo, hi = radii.get_ylim()
    assert r.radius_left_m[0] < lo and lo < truth["radius_left_m"] < hi and hi - lo < 0.01
    assert any("transient clipped" in t.get_text() for t in radii.texts)
    plt.close(fig)
    # Without a gyro: one panel.
    fig = wsnav.plot.convergence(runs["wheelspeed"], garage)
    assert len(fig.axes) == 1
    plt.close(fig)


def test_trajectory_two_filters_share_gnss_and_truth_and_show_the_error(garage: wsnav.Drive, runs: dict) -> None:
    fig = wsnav.plot.trajectory(runs["wheelspeed"], garage)
    ax, err = fig.axes
    wsnav.plot.trajectory(runs["gyro"], garage, ax=ax)
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels.count("GNSS fixes") == 1 and labels.count("truth") == 1, labels
    colour = {line.get_label(): line.get_color() for line in ax.get_lines()}
    assert colour["wheelspeed (GNSS outage)"] != colour["gyro (GNSS outage)"]
    assert colour["wheelspeed (GNSS outage)"] != colour["truth"]
    for f in ("wheelspeed", "gyro"):
        assert f"{f} outage start" in labels and f"{f} outage end" in labels
    # The outage is drawn over the truth.
    z = {line.get_label(): line.get_zorder() for line in ax.get_lines()}
    assert z["gyro (GNSS outage)"] > z["truth"]
    # The error panel holds both filters' errors, against truth.
    assert [line.get_label() for line in err.get_lines()] == ["wheelspeed", "gyro"]
    assert "against truth" in err.get_ylabel()
    assert _legend_outside(fig, ax)
    assert ax.get_aspect() == 1.0  # a loop: equal axes
    plt.close(fig)


def test_a_long_straight_drive_is_not_a_hairline() -> None:
    n = 6000  # 60 s at 100 Hz, 10 m/s due east
    t = np.arange(n, dtype=np.int64) * 10_000_000
    angle = np.arange(n) * 0.1 / 0.31
    k = np.arange(0, n, 10)
    east = k * 0.1
    lat0, lon0 = 37.0, -122.0
    lon = lon0 + np.degrees(east / (6378137.0 * np.cos(np.radians(lat0))))
    d = wsnav.Drive.from_arrays(
        wheel_stamp_ns=t, wheel_left=angle, wheel_right=angle,
        fix_stamp_ns=t[k], fix_lat_deg=np.full(k.size, lat0), fix_lon_deg=lon,
        velocity_stamp_ns=t[k], velocity_east_mps=np.full(k.size, 10.0), velocity_north_mps=np.zeros(k.size),
    )
    r = wsnav.run(d, filter="wheelspeed", gnss_outage_s=(30, -5))
    fig = wsnav.plot.trajectory(r, d)
    assert fig.axes[0].get_aspect() == "auto"
    plt.close(fig)


def test_outage_error_says_what_the_error_is_against(garage: wsnav.Drive, runs: dict) -> None:
    fig = wsnav.plot.outage_error(runs["gyro"])
    assert fig.axes[0].get_ylabel() == "position error against truth (m)"
    plt.close(fig)
    gnss = wsnav.run(garage, filter="gyro", gnss_outage_s=(80, -5), reference="gnss")
    assert gnss.reference == "gnss" and runs["gyro"].reference == "truth"
    fig = wsnav.plot.outage_error(gnss)
    assert fig.axes[0].get_ylabel() == "position error against GNSS (m)"
    plt.close(fig)
