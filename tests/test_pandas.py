"""``to_pandas`` of a result, its errors and a drive: a UTC DatetimeIndex from ``stamp_ns``
plus ``t_s``, ``attrs`` with the run's filter, origin, config and metrics, no column twice."""

from __future__ import annotations

import numpy as np
import pytest

import wsnav

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def run() -> "tuple[wsnav.Drive, wsnav.Result]":
    drive = wsnav.simulate("garage", seed=2, duration_s=40)
    return drive, wsnav.run(drive, filter="gyro", gnss_outage_s=(20, -5), config={"output": {"rate_hz": 5.0}})


def test_result_to_pandas_index_t_s_attrs_and_no_duplicates(run) -> None:
    drive, r = run
    df = r.to_pandas()
    assert isinstance(df.index, pd.DatetimeIndex) and str(df.index.tz) == "UTC" and df.index.name == "time"
    assert (df.index.asi8 == r.stamp_ns).all()
    np.testing.assert_allclose(df.t_s.to_numpy(), (r.stamp_ns - r.stamp_ns[0]) * 1e-9)
    assert list(df.columns[:2]) == ["stamp_ns", "t_s"]
    assert not df.columns.duplicated().any()
    # A state that is a column already is there once, under its own name, and equal to it.
    for i, name in enumerate(r.state_names):
        if name in wsnav.Result._COLUMNS:
            assert f"state_{name}" not in df
            np.testing.assert_allclose(r.state[:, i], getattr(r, name), rtol=0, atol=1e-9, err_msg=name)
        else:
            assert f"state_{name}" in df
        assert f"var_{name}" in df
    assert df.attrs["filter"] == "gyro" and df.attrs["metrics"] == r.metrics and df.attrs["reference"] == "truth"
    assert df.attrs["output_origin"] == r.output_origin and df.attrs["config"]["output"]["rate_hz"] == 5.0
    plain = r.to_pandas(index=None)
    assert isinstance(plain.index, pd.RangeIndex) and list(plain.columns) == list(df.columns)
    with pytest.raises(ValueError, match="index"):
        r.to_pandas(index="stamp")  # type: ignore[arg-type]


def test_state_values_equal_their_columns_for_every_filter() -> None:
    drive = wsnav.simulate("garage", seed=3, duration_s=20)
    for name in wsnav.FILTERS:
        r = wsnav.run(drive, filter=name)
        for i, s in enumerate(r.state_names):
            if s in wsnav.Result._COLUMNS:
                np.testing.assert_allclose(r.state[:, i], getattr(r, s), rtol=0, atol=1e-9, err_msg=f"{name} {s}")


def test_errors_to_pandas(run) -> None:
    _, r = run
    e = r.errors.to_pandas()
    assert len(e) == len(r.errors.stamp_ns) > 0
    assert list(e.columns) == ["stamp_ns", "t_s", "position_m", "heading_rad"]
    assert (e.index.asi8 == r.errors.stamp_ns).all()
    np.testing.assert_array_equal(e.position_m.to_numpy(), r.errors.position_m)


def test_drive_to_pandas_one_frame_per_stream(run) -> None:
    drive, _ = run
    frames = drive.to_pandas()
    assert set(frames) == {"wheel", "fix", "velocity", "speed", "gyro", "truth"}
    w = frames["wheel"]
    assert len(w) == len(drive.wheel_stamp_ns) and w.attrs["wheel_kind"] == drive.wheel_kind
    np.testing.assert_array_equal(w.wheel_left.to_numpy(), drive.wheel_left)
    assert (frames["fix"].index.asi8 == drive.fix_stamp_ns).all()
    assert "truth_radius_left_m" in frames["truth"] and "fix_lat_deg" in frames["fix"]
    bare = wsnav.Drive.from_arrays(wheel_stamp_ns=[0, 10], wheel_left=[0.0, 0.1], wheel_right=[0.0, 0.1])
    assert "truth" not in bare.to_pandas() and len(bare.to_pandas(index=None)["fix"]) == 0


def test_truth_to_pandas_round_trips_through_run(run) -> None:
    drive, r = run
    assert drive.truth_stamp_ns is not None
    t = wsnav.Truth(drive.truth_stamp_ns, {"lat_deg": drive.truth_lat_deg, "lon_deg": drive.truth_lon_deg,
                                           "yaw_rad": drive.truth_yaw_rad})
    df = t.to_pandas()
    assert isinstance(df.index, pd.DatetimeIndex) and "t_s" in df
    back = wsnav.truth.as_truth(df)
    np.testing.assert_array_equal(back.stamp_ns, t.stamp_ns)
    np.testing.assert_array_equal(back.lat_deg, t.lat_deg)
