"""Issue 13 in Python: ``run(..., smooth=True)`` (smoothed arrays, ``result.forward``) and
``run(..., events=True)`` (``result.events``, ``result.events_to_pandas()``)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import wsnav


@pytest.fixture(scope="module")
def gap_drive() -> wsnav.Drive:
    return wsnav.simulate("garage", seed=2, duration_s=120)


@pytest.fixture(scope="module")
def punctured() -> wsnav.Drive:
    # Half a millimetre off the left rear tyre from 300 s to 360 s.
    return wsnav.simulate("garage", seed=3, duration_s=480, puncture=("left", 300.0, 60.0, 0.5))


def test_smoothed_arrays_with_the_forward_pass_beside_them(gap_drive: wsnav.Drive) -> None:
    plain = wsnav.run(gap_drive, filter="gyro", gnss_outage_s=(40, 80))
    r = wsnav.run(gap_drive, filter="gyro", gnss_outage_s=(40, 80), smooth=True)
    assert r.smoothed and not plain.smoothed and plain.forward is None
    f = r.forward
    assert f is not None and f.forward is None and len(f) == len(r) == len(plain)
    # Recording changes nothing: the forward pass is the plain run's, bit for bit.
    for k in ("stamp_ns", "east_m", "north_m", "yaw_rad", "radius_left_m", "gyro_scale"):
        np.testing.assert_array_equal(getattr(f, k), getattr(plain, k), err_msg=k)
    np.testing.assert_array_equal(r.stamp_ns, plain.stamp_ns)
    assert r.state.shape == plain.state.shape and r.state_names == plain.state_names
    # Inside the gap the smoothed track is closer to the truth than the forward one at its worst.
    t = gap_drive
    inside = (r.stamp_ns >= t.truth_stamp_ns[0] + 40e9) & (r.stamp_ns <= t.truth_stamp_ns[0] + 80e9)
    east = np.interp(r.stamp_ns, t.truth_stamp_ns, t.truth_east_m)
    north = np.interp(r.stamp_ns, t.truth_stamp_ns, t.truth_north_m)
    err = lambda x: np.hypot(x.east_m - east, x.north_m - north)[inside].max()  # noqa: E731
    assert err(r) < err(f), (err(r), err(f))
    # The last epoch is the forward one: nothing comes after it to smooth with.
    assert np.abs(r.east_m[-1] - f.east_m[-1]) < 1e-6
    assert r.metrics == plain.metrics


def test_a_slow_puncture_is_an_event_of_that_wheel(punctured: wsnav.Drive) -> None:
    for name in ("wheelspeed", "gyro"):
        r = wsnav.run(punctured, filter=name, events=True)
        assert r.tyre_monitor
        alerts = [e for e in r.events if e["kind"] != "radii_not_observable"]
        assert alerts, r.events
        e = alerts[0]
        assert set(e) == {"stamp_ns", "kind", "wheel", "radius_change_m", "sigma_m", "baseline_radius_m", "filter"}
        assert e["kind"] == "tyre_radius_drop" and e["wheel"] == "rear_left" and e["filter"] == name
        t_s = (e["stamp_ns"] - punctured.truth_stamp_ns[0]) * 1e-9
        assert 300 <= t_s <= 360 + 120, t_s
        assert -1e-3 < e["radius_change_m"] < 0 and 0 < e["sigma_m"] < -e["radius_change_m"]
        assert abs(e["baseline_radius_m"] - 0.315) < 1e-3
        assert all(a["wheel"] == "rear_left" for a in alerts)
    quiet = wsnav.run(punctured, filter="gyro")
    assert quiet.events == [] and not quiet.tyre_monitor


def test_events_to_pandas(punctured: wsnav.Drive) -> None:
    pd = pytest.importorskip("pandas")
    r = wsnav.run(punctured, filter="gyro", events=True)
    df = r.events_to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == len(r.events) > 0
    assert list(df.columns) == ["stamp_ns", "t_s", "kind", "wheel", "radius_change_m", "sigma_m", "baseline_radius_m", "filter"]
    # The UTC DatetimeIndex of every other frame.
    assert isinstance(df.index, pd.DatetimeIndex) and str(df.index.tz) == "UTC" and df.index.name == "time"
    assert (df.index.asi8 == df["stamp_ns"].to_numpy()).all()
    flat = r.events_to_pandas(index=None)
    assert isinstance(flat.index, pd.RangeIndex) and len(flat) == len(df)
    empty = wsnav.run(punctured, filter="gyro").events_to_pandas()
    assert len(empty) == 0 and "kind" in empty.columns and isinstance(empty.index, pd.DatetimeIndex)


def test_events_to_pandas_without_pandas_says_what_to_install(
    punctured: wsnav.Drive, monkeypatch: pytest.MonkeyPatch
) -> None:
    r = wsnav.run(punctured, filter="gyro", events=True)
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="pip install pandas"):
        r.events_to_pandas()


def test_bad_puncture_arguments_are_input_errors() -> None:
    with pytest.raises(wsnav.InputError, match="wheel"):
        wsnav.simulate("garage", duration_s=5, puncture=("front", 1.0, 1.0, 1e-3))
    with pytest.raises(wsnav.InputError, match="puncture"):
        wsnav.simulate("garage", duration_s=5, puncture=("left", 1.0))
    with pytest.raises(wsnav.InputError):
        wsnav.simulate("garage", duration_s=5, puncture=("left", 1.0, 1.0, 100.0))  # 100 mm: out of range
