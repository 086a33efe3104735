"""Issue 12, "no silent wrong answers", through the Python face: every hostile input gives the
right result, an exception naming what is wrong, or a :class:`wsnav.WsnavWarning` saying what
happened (docs/hostile-input.md)."""

from __future__ import annotations

import json
import math
import pathlib
import warnings

import numpy as np
import pytest

import wsnav

from conftest import DATA

FOREIGN = DATA / "ros2_foreign_zstd.mcap"


def _args(d: wsnav.Drive, **kw):
    args = dict(
        wheel_stamp_ns=d.wheel_stamp_ns, wheel_left=d.wheel_left, wheel_right=d.wheel_right,
        fix_stamp_ns=d.fix_stamp_ns, fix_lat_deg=d.fix_lat_deg, fix_lon_deg=d.fix_lon_deg, fix_alt_m=d.fix_alt_m,
        velocity_stamp_ns=d.velocity_stamp_ns, velocity_east_mps=d.velocity_east_mps,
        velocity_north_mps=d.velocity_north_mps,
        gyro_stamp_ns=d.gyro_stamp_ns, gyro_yaw_rate_radps=d.gyro_yaw_rate_radps,
        truth_stamp_ns=d.truth_stamp_ns, truth_east_m=d.truth_east_m, truth_north_m=d.truth_north_m,
        truth_yaw_rad=d.truth_yaw_rad,
        config=d.config,
    )
    args.update(kw)
    return args


def _end_error_m(r: wsnav.Result, d: wsnav.Drive) -> float:
    """Distance of the last estimate from the truth at its stamp (ENU of the simulator's origin)."""
    assert d.truth_stamp_ns is not None and d.truth_east_m is not None and d.truth_north_m is not None
    i = int(np.searchsorted(d.truth_stamp_ns, r.stamp_ns[-1]))
    i = min(i, len(d.truth_stamp_ns) - 1)
    return float(math.hypot(r.east_m[-1] - d.truth_east_m[i], r.north_m[-1] - d.truth_north_m[i]))


def test_wsnav_warning_is_a_user_warning_exported_by_the_package() -> None:
    assert issubclass(wsnav.WsnavWarning, UserWarning)
    assert wsnav.WsnavWarning.__module__ == "wsnav"
    assert "WsnavWarning" in wsnav.__all__


def test_a_clean_run_warns_nothing(garage60: wsnav.Drive) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = wsnav.run(garage60, filter="gyro")
    for key in ("wheel_wraps", "wheel_stuck", "direction_changes", "frame_moves", "calibration_reopened", "null_island"):
        assert r.stats[key] == 0, key
    assert set(r.stats["refused_by_kind"]) == {"wheels", "gyro", "gnss_fix", "gnss_velocity"}


# ---- item 1: long drives ----


def test_a_long_drive_moves_the_plane_without_a_warning_and_stays_on_truth() -> None:
    d = wsnav.simulate("highway", seed=2, duration_s=150, wheel_rate_hz=100)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = wsnav.run(d, filter="gyro")
    assert r.stats["frame_moves"] >= 1
    assert d.truth_lat_deg is not None and d.truth_lon_deg is not None  # type: ignore[attr-defined]
    i = int(np.searchsorted(d.truth_stamp_ns, r.stamp_ns[-1]))
    north = math.radians(r.lat_deg[-1] - d.truth_lat_deg[i]) * 6_378_137.0  # type: ignore[attr-defined]
    east = math.radians(r.lon_deg[-1] - d.truth_lon_deg[i]) * 6_378_137.0 * math.cos(math.radians(r.lat_deg[-1]))  # type: ignore[attr-defined]
    assert math.hypot(east, north) < 1.0


# ---- item 2: fixes without altitude ----


def test_fixes_without_altitude_are_used(garage60: wsnav.Drive) -> None:
    d = garage60
    drive = wsnav.Drive.from_arrays(**_args(d, fix_alt_m=np.full(len(d.fix_stamp_ns), np.nan)))
    assert np.isnan(drive.fix_alt_m).all()
    r = wsnav.run(drive, filter="gyro")
    assert r.stats["refused"] == 0 and r.stats["fixes_used"] > 550
    assert _end_error_m(r, d) < 0.5
    with pytest.raises(wsnav.InputError, match="fix_alt_m is not finite"):
        wsnav.Drive.from_arrays(**_args(d, fix_alt_m=np.full(len(d.fix_stamp_ns), np.inf)))


# ---- item 3: Null Island ----


def test_fixes_at_null_island_are_refused_counted_warned_and_the_rest_used(garage60: wsnav.Drive) -> None:
    d = garage60
    lat, lon = d.fix_lat_deg.copy(), d.fix_lon_deg.copy()
    early = (d.fix_stamp_ns - d.fix_stamp_ns[0]) < 3_000_000_000
    lat[early], lon[early] = 0.0, 0.0
    drive = wsnav.Drive.from_arrays(**_args(d, fix_lat_deg=lat, fix_lon_deg=lon))
    with pytest.warns(wsnav.WsnavWarning, match=f"{early.sum()} GNSS fixes at latitude 0, longitude 0 exactly refused"):
        r = wsnav.run(drive, filter="gyro")
    assert r.stats["null_island"] == early.sum()
    assert r.stats["null_island_first_stamp_ns"] == d.fix_stamp_ns[0]
    assert r.stats["fixes_gated"] == 0 and r.stats["fixes_used"] + early.sum() + 3 >= len(d.fix_stamp_ns)
    assert _end_error_m(r, d) < 0.5


# ---- item 4: wrapped wheel angles ----


def test_wrapped_wheel_angles_are_unwrapped_and_warned(garage60: wsnav.Drive) -> None:
    d = garage60
    drive = wsnav.Drive.from_arrays(**_args(d, wheel_left=np.mod(d.wheel_left, 2 * math.pi), wheel_right=np.mod(d.wheel_right, 2 * math.pi)))
    with pytest.warns(wsnav.WsnavWarning, match="wheel angle wraps unwrapped"):
        r = wsnav.run(drive, filter="gyro")
    assert r.stats["wheel_wraps"] > 100
    plain = wsnav.run(d, filter="gyro")
    assert math.hypot(r.east_m[-1] - plain.east_m[-1], r.north_m[-1] - plain.north_m[-1]) < 0.01


# ---- items 13, 14: bounds and outage windows ----


def test_no_negative_or_non_finite_radius_at_the_top_of_the_ranges(short_drive: wsnav.Drive) -> None:
    tuning = {"initial_radius_sigma_m": 0.1, "process_radius_m_per_sqrt_s": 0.01}
    r = wsnav.run(short_drive, filter="gyro", config={"tuning": tuning})
    for radius in (r.radius_left_m, r.radius_right_m):
        assert np.isfinite(radius).all() and (radius > 0).all()


# ---- item 16: arrays and paths ----


def test_float_stamps_beyond_int64_are_refused_without_a_numpy_warning() -> None:
    t = np.arange(5, dtype=float) * 1e7 + 1e19
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning from the cast
        with pytest.raises(wsnav.InputError, match="wheel_stamp_ns does not fit int64 nanoseconds: index 0 is 1e\\+19"):
            wsnav.Drive.from_arrays(wheel_stamp_ns=t, wheel_left=np.zeros(5), wheel_right=np.zeros(5))
    with pytest.raises(wsnav.InputError, match="fix_stamp_ns does not fit"):
        wsnav.Drive.from_arrays(
            wheel_stamp_ns=[0, 1], wheel_left=[0, 0], wheel_right=[0, 0],
            fix_stamp_ns=[0.0, -2.0**63 * 1.5], fix_lat_deg=[1, 1], fix_lon_deg=[1, 1],
        )


@pytest.mark.parametrize(("column", "value"), [("fix_lat_deg", 91.0), ("fix_lat_deg", -90.5), ("fix_lon_deg", 361.0)])
def test_latitudes_and_longitudes_out_of_range_are_refused(short_drive: wsnav.Drive, column: str, value: float) -> None:
    a = getattr(short_drive, column).copy()
    a[7] = value
    with pytest.raises(wsnav.InputError, match=f"{column} is out of range at index 7"):
        wsnav.Drive.from_arrays(**_args(short_drive, **{column: a}))


def test_read_mcap_takes_what_open_takes() -> None:
    by_str = wsnav.read_mcap(str(FOREIGN))
    for path in (bytes(FOREIGN), FOREIGN, pathlib.PurePath(FOREIGN)):
        d = wsnav.read_mcap(path)  # type: ignore[arg-type]
        np.testing.assert_array_equal(d.wheel_stamp_ns, by_str.wheel_stamp_ns)
    with pytest.raises(TypeError):
        wsnav.read_mcap(42)  # type: ignore[arg-type]


def test_config_paths_take_bytes(tmp_path: pathlib.Path, short_drive: wsnav.Drive) -> None:
    p = tmp_path / "c.toml"
    p.write_text("[vehicle]\ntrack_m = 1.6\n")
    wsnav.run(short_drive, config=bytes(p))


# ---- calibration (issue 9): warm starts ----


def test_the_calibration_when_the_outage_ended(garage60: wsnav.Drive) -> None:
    """Nothing measures the wheel-speed filter's radii inside an outage: at its end they are
    the values it began with, their sigmas grown by the process noise; None when the drive ends
    inside the outage."""
    r = wsnav.run(garage60, filter="wheelspeed", gnss_outage_s=(30, 45))
    pre, post, final = (r.calibration[k] for k in ("pre_outage", "post_outage", "final"))
    assert pre is not None and post is not None and final is not None
    assert r.outage_ns is not None and pre["stamp_ns"] < r.outage_ns[1] <= post["stamp_ns"] + 10_000_000
    for side in ("left", "right"):
        assert post[f"radius_{side}_m"] == pre[f"radius_{side}_m"]
        assert post[f"radius_{side}_sigma_m"] > pre[f"radius_{side}_sigma_m"]
    assert final["stamp_ns"] > post["stamp_ns"]
    to_the_end = wsnav.run(garage60, filter="wheelspeed", gnss_outage_s=(30, garage60.duration_s + 10))
    assert to_the_end.calibration["post_outage"] is None


def test_a_calibration_round_trips_into_a_warm_start(garage60: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    first = wsnav.run(garage60, filter="gyro", gnss_outage_s=(30, -5))
    cal = first.calibration
    assert set(cal) == {"pre_outage", "post_outage", "final"}
    final, pre = cal["final"], cal["pre_outage"]
    assert final is not None and pre is not None and pre["stamp_ns"] < final["stamp_ns"]
    for key in ("radius_left_m", "radius_right_m", "radius_left_sigma_m", "radius_right_sigma_m", "radius_covariance_m2", "vehicle"):
        assert key in final, key
    assert final["radius_left_sigma_m"] == pytest.approx(math.sqrt(final["radius_covariance_m2"][1][1]))
    assert final["gyro"]["scale"] == pytest.approx(1.01, abs=0.005)
    g = final["gyro"]
    assert g["inv_scale_sigma"] > 0
    # Scale and bias sigmas are the states' [1/a, b/a] covariance carried through a and b.
    a, b, p = g["scale"], g["bias_radps"], g["state_covariance"]
    assert g["scale_sigma"] == pytest.approx(a * a * math.sqrt(p[0][0]), rel=1e-9)
    var_b = (a * b) ** 2 * p[0][0] + a * a * p[1][1] - 2 * a * a * b * p[0][1]
    assert g["bias_sigma_radps"] == pytest.approx(math.sqrt(var_b), rel=1e-9)
    # Learnt: well inside the initial sigmas (0.05 on 1/a, 0.02 rad/s on the bias).
    assert 0 < g["scale_sigma"] < 0.01 and 0 < g["bias_sigma_radps"] < 0.002
    assert abs(final["radius_left_m"] - 0.315) < 2e-3
    # Warm: the next drive starts from it (a dict, or the JSON file the CLI writes).
    later = wsnav.simulate("garage", seed=9, duration_s=30)
    warm = wsnav.run(later, filter="gyro", calibration=final)
    cold = wsnav.run(later, filter="gyro")
    assert abs(warm.radius_left_m[0] - final["radius_left_m"]) < 1e-3
    assert abs(cold.radius_left_m[0] - 0.31) < 1e-9
    assert warm.covariance_diagonal[0, 3] < cold.covariance_diagonal[0, 3]
    path = tmp_path / "car.json"
    path.write_text(json.dumps(final))
    from_file = wsnav.run(later, filter="gyro", calibration=path)
    np.testing.assert_array_equal(from_file.east_m, warm.east_m)


def test_another_vehicles_calibration_is_refused_naming_both(short_drive: wsnav.Drive) -> None:
    cfg = {"vehicle": {"id": "car-A"}}
    cal = wsnav.run(short_drive, filter="wheelspeed", config=cfg).calibration["final"]
    assert cal is not None and cal["vehicle"] == "car-A"
    with pytest.raises(wsnav.ConfigError, match="calibration of vehicle 'car-A' \\(this run's vehicle.id: 'car-B'\\).*another vehicle"):
        wsnav.run(short_drive, filter="wheelspeed", config={"vehicle": {"id": "car-B"}}, calibration=cal)


def test_a_bad_calibration_is_a_calibration_error_naming_it(short_drive: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    p = tmp_path / "bad.json"
    p.write_text("{\"radius_left_m\": 1}")
    with pytest.raises(wsnav.CalibrationError, match="bad.json: not a wsnav calibration"):
        wsnav.run(short_drive, calibration=p)
    assert issubclass(wsnav.CalibrationError, ValueError) and not issubclass(wsnav.CalibrationError, wsnav.McapError)
    with pytest.raises(FileNotFoundError, match="missing.json"):
        wsnav.run(short_drive, calibration=tmp_path / "missing.json")
    with pytest.raises(wsnav.CalibrationError, match="calibration radius"):
        wsnav.run(short_drive, calibration={
            "vehicle": "", "stamp_ns": 0, "radius_right_m": 5.0, "radius_left_m": 0.3,
            "radius_covariance_m2": [[0, 0], [0, 0]], "gyro": None,
        })
    with pytest.raises(wsnav.InputError, match="calibration must be a dict"):
        wsnav.run(short_drive, calibration=3)  # type: ignore[arg-type]


def test_the_learnt_track_is_in_the_calibration_and_warm_starts_the_next_drive(short_drive: wsnav.Drive) -> None:
    # The fused filter learns the effective track: the calibration carries it (the CLI's JSON
    # "track" part), a gyro filter's has none, and a warm start begins from it.
    r = wsnav.run(short_drive, filter="fused")
    final = r.calibration["final"]
    assert final is not None and final["track"] is not None
    t = final["track"]
    assert t["track_m"] == pytest.approx(float(r.track_m[-1]), abs=1e-12)
    assert t["track_sigma_m"] == pytest.approx(math.sqrt(t["variance_m2"]))
    assert wsnav.run(short_drive, filter="gyro").calibration["final"]["track"] is None
    later = wsnav.simulate("garage", seed=9, duration_s=30)
    warm = wsnav.run(later, filter="fused", calibration=final)
    cold = wsnav.run(later, filter="fused")
    i = warm.state_names.index("track_m")
    assert warm.state[0, i] == pytest.approx(t["track_m"], abs=1e-6)
    assert cold.state[0, i] == pytest.approx(later.config["vehicle"]["track_m"], abs=1e-6)
    assert warm.covariance_diagonal[0, i] < cold.covariance_diagonal[0, i]
