"""Bad input raises the right exception, naming the argument or key; nothing crashes."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

import wsnav

from conftest import DATA

T = np.arange(5, dtype=np.int64) * 10_000_000
Z = np.zeros(5)


def wheels(**kw):
    args = dict(wheel_stamp_ns=T, wheel_left=Z, wheel_right=Z)
    args.update(kw)
    return wsnav.Drive.from_arrays(**args)


def test_hierarchy() -> None:
    assert issubclass(wsnav.InputError, wsnav.WsnavError) and issubclass(wsnav.InputError, ValueError)
    assert issubclass(wsnav.ConfigError, wsnav.WsnavError) and issubclass(wsnav.ConfigError, ValueError)
    assert issubclass(wsnav.McapError, wsnav.WsnavError) and issubclass(wsnav.McapError, OSError)
    assert issubclass(wsnav.NumericalError, wsnav.WsnavError)
    assert wsnav.InputError.__module__ == "wsnav"


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"wheel_left": np.zeros((5, 1))}, "wheel_left must be 1-D"),
        ({"wheel_left": np.zeros(4)}, "wheel_left has 4 values but wheel_stamp_ns has 5"),
        ({"wheel_left": np.array(["a"] * 5)}, "wheel_left must be numeric"),
        ({"wheel_left": [0, 0, math.nan, 0, 0]}, "wheel_left is not finite at index 2"),
        ({"wheel_right": [0, 0, 0, math.inf, 0]}, "wheel_right is not finite at index 3"),
        ({"wheel_stamp_ns": T[::-1]}, "wheel_stamp_ns is not sorted"),
        ({"wheel_stamp_ns": T + 0.5}, "wheel_stamp_ns must hold integer nanoseconds"),
        ({"wheel_stamp_ns": T.astype(str)}, "wheel_stamp_ns must be integer nanoseconds"),
        ({"wheel_kind": "rpm"}, "wheel_kind must be one of"),
        ({"gyro_stamp_ns": T}, "gyro_yaw_rate_radps is required with gyro_stamp_ns"),
        ({"fix_lat_deg": Z}, "fix_lat_deg given without fix_stamp_ns"),
        ({"fix_stamp_ns": T, "fix_lat_deg": Z, "fix_lon_deg": [0, 0, 0, 0, math.nan]}, "fix_lon_deg is not finite"),
        ({"velocity_stamp_ns": T, "velocity_east_mps": Z, "velocity_north_mps": Z[:3]}, "velocity_north_mps has 3 values"),
        ({"wheel_left": [[0, 1], [2, 3]]}, "wheel_left must be 1-D"),
    ],
)
def test_bad_arrays_raise_input_error_naming_the_argument(kw: dict, needle: str) -> None:
    with pytest.raises(wsnav.InputError, match=needle.replace("(", r"\(")):
        wheels(**kw)


def test_input_error_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        wheels(wheel_left=np.zeros(3))


def test_nan_sigma_is_allowed_infinite_is_not() -> None:
    d = wheels(fix_stamp_ns=T, fix_lat_deg=Z, fix_lon_deg=Z, fix_sigma_east_m=np.full(5, np.nan))
    assert np.isnan(d.fix_sigma_east_m).all()
    with pytest.raises(wsnav.InputError, match="fix_sigma_east_m"):
        wheels(fix_stamp_ns=T, fix_lat_deg=Z, fix_lon_deg=Z, fix_sigma_east_m=np.full(5, np.inf))


@pytest.mark.parametrize(
    ("config", "needle"),
    [
        ({"vehicle": {"bogus": 1}}, "bogus"),
        ({"vehicel": {}}, "vehicel"),
        ({"tuning": {"process_radius": 1.0}}, "tuning.process_radius"),
        ({"tuning": {"initial_radius_sigma_m": 1e150}}, r"initial_radius_sigma_m = 1e\+150 m is outside its range 0\.0 \.\.= 0\.1 m"),
        ({"origin": {"lat_deg": 0, "lon_deg": 0.0}}, "Null Island.*allow_null_island"),
        ({"joints": {"left": "j", "right": "j"}}, "both map to the joint 'j'"),
        ({"topics": {"gnss_velocity_frame": "ned"}}, "gnss_velocity_frame"),
        ({"vehicle": {"track_m": -1.0}}, "track_m"),
        ({"vehicle": {"track_m": "wide"}}, "track_m|string|float"),
        ({"tuning": {"preset": "fast"}}, "preset"),
        ({"vehicle": {"track_m": object()}}, "vehicle.track_m has an unsupported type"),
        ({1: {}}, "keys must be strings"),
    ],
)
def test_bad_config_raises_config_error_naming_the_key(short_drive: wsnav.Drive, config: dict, needle: str) -> None:
    with pytest.raises(wsnav.ConfigError, match=needle):
        wsnav.run(short_drive, config=config)
    with pytest.raises(wsnav.ConfigError, match=needle):
        wsnav.WheelspeedFilter(config=config)


def test_bad_config_file(tmp_path: pathlib.Path, short_drive: wsnav.Drive) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("[vehicle]\ntrack = 1.6\n")
    with pytest.raises(wsnav.ConfigError, match="bad.toml.*track|track.*bad.toml"):
        wsnav.run(short_drive, config=p)
    with pytest.raises(wsnav.ConfigError, match="cannot read"):
        wsnav.run(short_drive, config=tmp_path / "missing.toml")
    with pytest.raises(wsnav.ConfigError, match="path to a TOML file or a dict"):
        wsnav.run(short_drive, config=42)  # type: ignore[arg-type]


def test_bad_run_arguments(short_drive: wsnav.Drive) -> None:
    with pytest.raises(wsnav.InputError, match="unknown filter 'kalman'; one of: fused, wheelspeed"):
        wsnav.run(short_drive, filter="kalman")
    # An outage outside the drive (20 s) names the span; a negative start says why it is refused.
    with pytest.raises(wsnav.InputError, match=r"1000.0..2000.0 s is outside the log, which spans 0..20.0 s"):
        wsnav.run(short_drive, gnss_outage_s=(1000, 2000))
    for window in ((-10, -5), (-0.0, -5), (-10, 20)):
        with pytest.raises(wsnav.InputError, match="start cannot be negative"):
            wsnav.run(short_drive, gnss_outage_s=window)
    with pytest.raises(wsnav.InputError, match="gnss_outage_s"):
        wsnav.run(short_drive, gnss_outage_s=(10, 5))
    with pytest.raises(wsnav.InputError, match="gnss_outage_s"):
        wsnav.run(short_drive, gnss_outage_s=(math.nan, 5))
    with pytest.raises(wsnav.InputError, match="gnss_outage_s must be a"):
        wsnav.run(short_drive, gnss_outage_s=5)  # type: ignore[arg-type]
    with pytest.raises(wsnav.InputError, match="output_rate_hz"):
        wsnav.run(short_drive, output_rate_hz=0)
    with pytest.raises(wsnav.InputError, match="reference"):
        wsnav.run(short_drive, reference="map")
    no_truth = wheels()
    with pytest.raises(wsnav.InputError, match="truth"):
        wsnav.run(no_truth, reference="truth")
    with pytest.raises(wsnav.InputError, match="drive must be"):
        wsnav.run({"wheel_stamp_ns": T})  # type: ignore[arg-type]


def test_bad_simulate_arguments() -> None:
    with pytest.raises(wsnav.InputError, match="unknown scenario 'moon'; one of: garage"):
        wsnav.simulate("moon")
    with pytest.raises(wsnav.InputError, match="duration"):
        wsnav.simulate(duration_s=-1)
    with pytest.raises(wsnav.InputError, match="wheel_rate"):
        wsnav.simulate(duration_s=1, wheel_rate_hz=1e6)
    with pytest.raises(wsnav.InputError, match="seed"):
        wsnav.simulate(seed=-1)


def test_streaming_bad_input_leaves_the_filter_unchanged(short_drive: wsnav.Drive) -> None:
    d = short_drive
    f = wsnav.WheelspeedFilter(config=d.config)
    stamps = sorted(
        [(int(t), 0, i) for i, t in enumerate(d.wheel_stamp_ns[:3000])]
        + [(int(t), 2, i) for i, t in enumerate(d.fix_stamp_ns[:30])]
        + [(int(t), 3, i) for i, t in enumerate(d.velocity_stamp_ns[:30])]
    )
    for t, kind, i in stamps:
        if kind == 0:
            f.push_wheels(t, left_rad=float(d.wheel_left[i]), right_rad=float(d.wheel_right[i]))
        elif kind == 2:
            f.push_gnss_fix(t, lat_deg=float(d.fix_lat_deg[i]), lon_deg=float(d.fix_lon_deg[i]), alt_m=30.0)
        else:
            f.push_gnss_velocity(t, east_mps=float(d.velocity_east_mps[i]), north_mps=float(d.velocity_north_mps[i]))
    before_state, before_cov, before_stats = f.state.copy(), f.covariance.copy(), f.stats
    last = stamps[-1][0]
    with pytest.raises(wsnav.InputError, match="not finite"):
        f.push_wheels(last + 1_000_000, left_rad=math.nan, right_rad=0.0)
    with pytest.raises(wsnav.InputError, match="before the filter time"):
        f.push_wheels(last - 500_000_000, left_rad=0.0, right_rad=0.0)
    with pytest.raises(wsnav.InputError, match="not finite"):
        f.push_gnss_fix(last + 1, lat_deg=math.nan, lon_deg=0.0)
    with pytest.raises(wsnav.InputError):
        f.push_gnss_velocity(last + 1, east_mps=math.inf, north_mps=0.0)
    with pytest.raises(wsnav.InputError, match="gyro"):
        f.push_gyro(last + 1, yaw_rate_radps=math.nan)
    with pytest.raises(TypeError):
        f.push_wheels(last + 1, 0.0, 0.0)  # type: ignore[misc]  # keyword-only
    np.testing.assert_array_equal(f.state, before_state)
    np.testing.assert_array_equal(f.covariance, before_cov)
    assert f.stats == before_stats


def test_batch_run_counts_refused_measurements(short_drive: wsnav.Drive) -> None:
    """Measurements the core refuses (a wheel-counter jump, a fix at Null Island) are counted,
    by kind, the first one reported, and each kind warned about; the run goes on."""
    d = short_drive
    left = d.wheel_left.copy()
    left[10_000:] += 1000.0
    lat, lon = d.fix_lat_deg.copy(), d.fix_lon_deg.copy()
    lat[100], lon[100] = 0.0, 0.0
    bad = wsnav.Drive.from_arrays(
        wheel_stamp_ns=d.wheel_stamp_ns, wheel_left=left, wheel_right=d.wheel_right,
        fix_stamp_ns=d.fix_stamp_ns, fix_lat_deg=lat, fix_lon_deg=lon, fix_alt_m=d.fix_alt_m,
        velocity_stamp_ns=d.velocity_stamp_ns, velocity_east_mps=d.velocity_east_mps, velocity_north_mps=d.velocity_north_mps,
        config=d.config,
    )
    with pytest.warns(wsnav.WsnavWarning) as caught:
        r = wsnav.run(bad, filter="wheelspeed")
    assert r.stats["refused"] == 2
    assert "wheel angle step" in r.stats["first_refusal"]
    assert r.stats["refused_by_kind"]["wheels"]["count"] == 1
    assert r.stats["refused_by_kind"]["wheels"]["first_stamp_ns"] == d.wheel_stamp_ns[10_000]
    assert r.stats["refused_by_kind"]["gnss_fix"]["count"] == 0  # Null Island apart:
    assert r.stats["null_island"] == 1 and r.stats["null_island_first_stamp_ns"] == d.fix_stamp_ns[100]
    messages = [str(w.message) for w in caught]
    assert any("1 wheels measurements refused; first wheel message 10000 at 10.000 s: wheel angle step" in m
               for m in messages), messages
    assert any("1 GNSS fixes at latitude 0, longitude 0 exactly refused" in m for m in messages), messages
    assert len(r) == 200


def test_mcap_errors(tmp_path: pathlib.Path) -> None:
    # A file the OS refuses is Python's own OSError for its errno, the file named once.
    with pytest.raises(FileNotFoundError, match="missing.mcap") as e:
        wsnav.read_mcap(tmp_path / "missing.mcap")
    assert e.value.filename == str(tmp_path / "missing.mcap") and e.value.errno == 2
    assert str(e.value).count("missing.mcap") == 1 and str(e.value).count("No such file") == 1, str(e.value)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file at all")
    with pytest.raises(wsnav.McapError, match="not an MCAP file"):
        wsnav.read_mcap(junk)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(wsnav.McapError):
        wsnav.read_mcap(empty)
    with pytest.raises(wsnav.ConfigError, match="topics.bogus|bogus"):
        wsnav.read_mcap(DATA / "ros2_foreign_zstd.mcap", config={"topics": {"bogus": "/x"}})
    with pytest.raises(wsnav.McapError, match="/nope"):
        wsnav.read_mcap(DATA / "ros2_foreign_zstd.mcap", config={"topics": {"wheels": "/nope"}})


def test_truncated_mcap_keeps_what_was_read(tmp_path: pathlib.Path) -> None:
    whole = (DATA / "ros2_foreign_zstd.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole[: len(whole) * 2 // 3])
    with pytest.raises(wsnav.McapError):
        wsnav.read_mcap(cut)
    d = wsnav.read_mcap(cut, strict=False)
    assert d.error is not None
    full = wsnav.read_mcap(DATA / "ros2_foreign_zstd.mcap")
    assert 0 < len(d.wheel_stamp_ns) < len(full.wheel_stamp_ns)
