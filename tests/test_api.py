"""The Python API: drives, runs, results, metrics, geodesy, MCAP, plots, threads."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

import wsnav

from conftest import DATA


def test_simulated_drive_has_streams_truth_and_config(short_drive: wsnav.Drive) -> None:
    d = short_drive
    assert d.wheel_kind == "angle_rad"
    assert d.wheel_stamp_ns.dtype == np.int64 and d.wheel_left.dtype == np.float64
    assert len(d.wheel_stamp_ns) == 20_001 and len(d.fix_stamp_ns) == 200 and len(d.gyro_stamp_ns) == 2_001
    assert d.has_truth and d.truth_east_m is not None and len(d.truth_east_m) == len(d.truth_stamp_ns)
    assert d.vehicle_truth is not None and d.vehicle_truth["scenario"] == "garage"
    assert d.config["vehicle"]["wheel_radius_m"] == 0.31
    assert set(d.config) == {"vehicle", "tuning", "origin"}
    assert d.duration_s == pytest.approx(20.0)
    assert "Drive(20.0 s" in repr(d)


def test_simulate_options() -> None:
    d = wsnav.simulate("ticks-2000", seed=5, duration_s=5, wheel_rate_hz=500, gnss_rate_hz=5)
    assert len(d.wheel_stamp_ns) == 2_501 and len(d.fix_stamp_ns) == 25
    assert d.config["tuning"]["wheel_tick_rad"] == pytest.approx(2 * math.pi / 2000)
    a, b = wsnav.simulate(seed=7, duration_s=3), wsnav.simulate(seed=7, duration_s=3)
    np.testing.assert_array_equal(a.wheel_left, b.wheel_left)
    assert set(wsnav.SCENARIOS) >= {"garage", "commercial", "spare-tyre"}


def test_result_columns(garage60: wsnav.Drive) -> None:
    r = wsnav.run(garage60, filter="gyro", gnss_outage_s=(30, -5))
    n = len(r)
    assert n == 600
    for name in ("stamp_ns", "lat_deg", "lon_deg", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps",
                 "radius_left_m", "radius_right_m", "gyro_scale", "gyro_bias_radps", "gnss_used"):
        assert getattr(r, name).shape == (n,), name
    assert r.gnss_used.dtype == bool
    assert r.state.shape == r.covariance_diagonal.shape == (n, 7)
    assert r.state_names[:3] == ["east_m", "north_m", "yaw_rad"]
    assert np.all(np.diff(r.stamp_ns) >= 100_000_000 - 1_000_000)
    assert np.isin(r.stamp_ns, garage60.wheel_stamp_ns).all()  # stamps are wheel-sample stamps
    assert r.origin == pytest.approx((37.4275, -122.1697, 30.0))
    # GNSS is cut from 30 s after the first stamp to 5 s before the last.
    t0 = min(garage60.wheel_stamp_ns[0], garage60.fix_stamp_ns[0])
    assert r.outage_ns == (t0 + 30_000_000_000, garage60.wheel_stamp_ns[-1] - 5_000_000_000)
    assert not r.gnss_used[(r.stamp_ns > r.outage_ns[0] + 1_100_000_000) & (r.stamp_ns < r.outage_ns[1])].any()
    assert r.gnss_used[-1]
    assert r.metrics is not None and set(r.metrics) >= {
        "position_error_m", "position_error_rate_mps", "position_error_pct", "heading_error_rad",
        "heading_error_rate_radps", "heading_error_pct", "duration_s", "path_length_m"}
    assert r.metrics["duration_s"] == pytest.approx(25.0)
    assert r.metrics["position_error_m"] < 2.0
    assert r.errors.position_m.size > 0 and r.errors.position_m[-1] == pytest.approx(r.metrics["position_error_m"])
    assert np.isfinite(r.gyro_scale).all() and r.gyro_scale[-1] == pytest.approx(1.01, abs=0.01)
    assert "gyro: 600 estimates" in repr(r)


def test_output_rate_and_reference(short_drive: wsnav.Drive) -> None:
    r1 = wsnav.run(short_drive, output_rate_hz=1)
    assert len(r1) == 20
    r_gnss = wsnav.run(short_drive, gnss_outage_s=(10, -3), reference="gnss")
    r_truth = wsnav.run(short_drive, gnss_outage_s=(10, -3))
    assert r_gnss.metrics is not None and r_truth.metrics is not None
    assert r_gnss.metrics["position_error_m"] != r_truth.metrics["position_error_m"]
    assert len(wsnav.run(short_drive, config={"output": {"rate_hz": 2}})) == 40


def test_config_overlays_the_drive_config(short_drive: wsnav.Drive, tmp_path) -> None:
    base = wsnav.run(short_drive)
    paper = wsnav.run(short_drive, config={"tuning": {"preset": "paper"}})
    assert len(paper) == len(base)
    p = tmp_path / "cfg.toml"
    p.write_text('[tuning]\npreset = "paper"\n')
    from_file = wsnav.run(short_drive, config=p)
    np.testing.assert_array_equal(from_file.east_m, paper.east_m)
    # the drive's origin and vehicle are kept under the overlay
    assert from_file.origin == base.origin


# np.gradient of 100-tick encoder angles at 1 kHz is far noisier than the model's wheels: half
# the fixes are gated, as the run rightly warns (issue 20); this test is about the arithmetic.
@pytest.mark.filterwarnings("ignore:.*GNSS fixes were gated:wsnav.WsnavWarning")
def test_wheel_speeds_in_mps_match_rates(short_drive: wsnav.Drive) -> None:
    """`speed_mps` wheels are divided by the configured nominal radius: the same as rates."""
    d = short_drive
    t = d.wheel_stamp_ns
    rate = np.gradient(d.wheel_left, t * 1e-9)
    kw = dict(fix_stamp_ns=d.fix_stamp_ns, fix_lat_deg=d.fix_lat_deg, fix_lon_deg=d.fix_lon_deg, fix_alt_m=d.fix_alt_m,
              velocity_stamp_ns=d.velocity_stamp_ns, velocity_east_mps=d.velocity_east_mps,
              velocity_north_mps=d.velocity_north_mps)
    cfg = {"vehicle": dict(d.config["vehicle"], wheel_radius_m=0.25), "origin": d.config["origin"]}
    as_rates = wsnav.Drive.from_arrays(wheel_stamp_ns=t, wheel_left=rate, wheel_right=rate, wheel_kind="rate_radps", config=cfg, **kw)
    as_speeds = wsnav.Drive.from_arrays(wheel_stamp_ns=t, wheel_left=rate * 0.25, wheel_right=rate * 0.25, wheel_kind="speed_mps", config=cfg, **kw)
    a, b = wsnav.run(as_rates, filter="wheelspeed"), wsnav.run(as_speeds, filter="wheelspeed")
    assert len(a) == len(b) > 0
    np.testing.assert_allclose(a.east_m, b.east_m, atol=1e-6)


def test_to_pandas(short_drive: wsnav.Drive) -> None:
    r = wsnav.run(short_drive, filter="wheelspeed-eq")
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install pandas"):
            r.to_pandas()
        return
    df = r.to_pandas()
    assert len(df) == len(r) and "lat_deg" in df and "state_radius_m" in df and "var_yaw_rad" in df


def test_outage_metrics_from_result_and_from_arrays(garage60: wsnav.Drive) -> None:
    r = wsnav.run(garage60, gnss_outage_s=(30, -5), output_rate_hz=1000)
    table = wsnav.outage_metrics(r)
    assert table == r.metrics
    d = garage60
    assert d.truth_stamp_ns is not None and d.truth_east_m is not None and d.truth_north_m is not None
    again = wsnav.outage_metrics(
        stamp_ns=r.stamp_ns, east_m=r.east_m, north_m=r.north_m, yaw_rad=r.yaw_rad, speed_mps=r.speed_mps,
        reference_stamp_ns=d.truth_stamp_ns, reference_east_m=d.truth_east_m, reference_north_m=d.truth_north_m,
        reference_yaw_rad=d.truth_yaw_rad, outage_ns=r.outage_ns,
    )
    # At one estimate per wheel sample the arrays carry what the run's tracker saw. The run takes
    # truth through WGS-84 (ECEF coordinates resolve ~1e-9 m), the arrays as they are.
    for k, v in table.items():
        assert again[k] == pytest.approx(v, rel=1e-9, abs=1e-8, nan_ok=True), k
    no_outage = wsnav.run(garage60)
    with pytest.raises(wsnav.InputError, match="gnss_outage_s"):
        wsnav.outage_metrics(no_outage)
    with pytest.raises(wsnav.InputError, match="outage_ns"):
        wsnav.outage_metrics(stamp_ns=r.stamp_ns)


def test_geodesy_round_trip() -> None:
    origin = (37.4275, -122.1697, 30.0)
    lat = np.array([37.4275, 37.43, 37.5])
    lon = np.array([-122.1697, -122.16, -122.0])
    alt = np.array([30.0, 10.0, 100.0])
    e, n, u = wsnav.enu_from_geodetic(lat, lon, alt, origin=origin)
    assert e[0] == pytest.approx(0, abs=1e-6) and n[2] > 8000
    # ECEF of the same points from the ENU rotation, back to geodetic
    import wsnav._wsnav as low

    x, y, z = low._enu(e, n, u, *origin, True)  # rotation only (a vector), sanity: norm preserved
    np.testing.assert_allclose(np.sqrt(x**2 + y**2 + z**2), np.sqrt(e**2 + n**2 + u**2), rtol=1e-12)
    la, lo, al = wsnav.geodetic_from_ecef([-2712087.5168], [-4261670.0560], [3881014.4539])
    assert la[0] == pytest.approx(37.72099, abs=1e-4) and lo[0] == pytest.approx(-122.47231, abs=1e-4)


def test_read_mcap() -> None:
    d = wsnav.read_mcap(DATA / "ros2_foreign_zstd.mcap")
    assert d.wheel_kind == "angle_rad"
    assert (len(d.wheel_stamp_ns), len(d.fix_stamp_ns), len(d.velocity_stamp_ns), len(d.gyro_stamp_ns)) == (300, 14, 15, 150)
    assert d.skipped == ["/gps/fix message 7: NavSatFix status -1 means no fix"]
    assert d.error is None and not d.has_truth
    for s in (d.wheel_stamp_ns, d.fix_stamp_ns, d.velocity_stamp_ns, d.gyro_stamp_ns):
        assert np.all(np.diff(s) >= 0)
    r = wsnav.run(d, filter="wheelspeed")
    assert len(r) == 10 and r.stats["fixes_used"] > 0
    d2 = wsnav.read_mcap(str(DATA / "ros2_foreign_zstd.mcap"), config={"output": {"rate_hz": 20}})
    assert d2.config == {"output": {"rate_hz": 20}}
    assert len(wsnav.run(d2, filter="wheelspeed")) == 20


def test_run_releases_the_gil() -> None:
    """While one thread runs a long drive, another thread keeps running Python.

    With the GIL held for the whole run, the main loop below could not run until the worker had
    finished (a tick or two); released, it spins thousands of times during the ~0.3 s run. The
    bound (10) leaves orders of magnitude either way, so the test does not hinge on speed."""
    drive = wsnav.simulate(duration_s=3600)
    ticks = 0
    started = threading.Event()
    done = threading.Event()

    def work() -> None:
        started.set()
        wsnav.run(drive)
        done.set()

    th = threading.Thread(target=work)
    th.start()
    started.wait()
    while not done.is_set():
        ticks += 1
        time.sleep(0)
    th.join()
    assert ticks > 10, ticks


def test_streaming_filters_basics() -> None:
    for cls, n in ((wsnav.FusedFilter, 9), (wsnav.WheelspeedFilter, 6), (wsnav.GyroFilter, 7), (wsnav.WheelspeedEquivalentFilter, 4), (wsnav.GyroEquivalentFilter, 6)):
        f = cls()
        assert f.state is None and f.covariance is None and f.estimate() is None
        assert len(f.state_names) == n and f.name in wsnav.FILTERS
        assert f.push_wheels(0, left_rad=0.0, right_rad=0.0) in {"waiting", "propagated"}
        assert f.push_gyro(1, yaw_rate_radps=0.0) in {"propagated", "waiting", "unused"}
        assert f.stats["wheel_samples"] >= 0
        assert "initialised=False" in repr(f)


def test_plots(garage60: wsnav.Drive, tmp_path) -> None:
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    import wsnav.plot

    r = wsnav.run(garage60, filter="gyro", gnss_outage_s=(30, -5))
    for fig in (wsnav.plot.trajectory(r, garage60), wsnav.plot.outage_error(r), wsnav.plot.convergence(r)):
        fig.savefig(tmp_path / "p.png")
        plt.close(fig)
    fig, ax = plt.subplots()
    assert wsnav.plot.convergence(wsnav.run(garage60), ax=ax) is fig
    plt.close(fig)
