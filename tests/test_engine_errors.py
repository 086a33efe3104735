"""Issue 21 in Python: an exception class per kind of problem (a config value of the wrong type
names its key; a bad DBC, NMEA or calibration file is no McapError; a missing file or an
unwritable output is Python's own OSError), outputs that never destroy an input, the streaming
classes' one base with ``push_gnss_speed``, and truth files of other shapes."""

from __future__ import annotations

import copy
import pathlib
import pickle
import warnings

import numpy as np
import pytest

import wsnav

from conftest import DATA

SEGMENT = DATA / "comma2k19"


def test_a_config_value_of_the_wrong_type_names_its_key(short_drive: wsnav.Drive) -> None:
    with pytest.raises(wsnav.ConfigError, match=r"vehicle\.track_m: invalid type: string \"1\.6\"") as e:
        wsnav.run(short_drive, config={"vehicle": {"track_m": "1.6"}})
    assert e.value.key == "vehicle.track_m"


def test_text_logs_and_dbcs_have_their_own_classes(tmp_path: pathlib.Path) -> None:
    config = SEGMENT / "rav4.toml"
    with pytest.raises(FileNotFoundError, match="missing.log") as e:
        wsnav.read_can(tmp_path / "missing.log", config)
    assert e.value.filename.endswith("missing.log") and not isinstance(e.value, wsnav.McapError)
    bad_dbc = tmp_path / "bad.dbc"
    bad_dbc.write_text("this is no DBC\n")
    cfg = (SEGMENT / "rav4.toml").read_text().replace('dbc = "toyota_2017_pt.dbc"', f'dbc = "{bad_dbc}"')
    (tmp_path / "car.toml").write_text(cfg)
    with pytest.raises(wsnav.DbcError, match="bad.dbc") as d:
        wsnav.read_can(SEGMENT / "raw_can_0aa_024.log", tmp_path / "car.toml")
    assert isinstance(d.value, ValueError) and not isinstance(d.value, wsnav.McapError)
    empty = tmp_path / "empty.nmea"
    empty.write_text("no sentences here\n")
    with pytest.raises(wsnav.TextLogError, match="empty.nmea"):
        wsnav.read_can(None, None, nmea=empty)


def test_an_unwritable_output_is_an_os_error_and_an_input_is_never_an_output(
        short_drive: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    r = wsnav.run(short_drive, filter="wheelspeed")
    with pytest.raises(FileNotFoundError, match="cannot create") as e:
        r.to_csv(tmp_path / "missing_dir" / "x.csv")
    assert e.value.filename.endswith("x.csv")
    log = tmp_path / "d.mcap"
    log.write_bytes((DATA / "ros2_foreign_zstd.mcap").read_bytes())
    before = log.read_bytes()
    with pytest.raises(wsnav.OutputError, match="is the log"):
        wsnav.run(log, filter="wheelspeed", csv=log)
    assert log.read_bytes() == before
    with pytest.raises(wsnav.OutputError, match="--events .* is --csv"):
        wsnav.run(log, filter="wheelspeed", csv=tmp_path / "x", events=tmp_path / "x")


def test_the_streaming_classes_share_one_base_with_push_gnss_speed(short_drive: wsnav.Drive) -> None:
    classes = (wsnav.FusedFilter, wsnav.WheelspeedFilter, wsnav.GyroFilter, wsnav.WheelspeedEquivalentFilter, wsnav.GyroEquivalentFilter)
    for cls, name in zip(classes, wsnav.FILTERS):
        f = cls()
        assert isinstance(f, wsnav.StreamingFilter) and f.name == name
        assert wsnav.StreamingFilter(name).name == name
    d = short_drive
    f = wsnav.GyroFilter(config=d.config, picklable=True)
    outcomes = set()
    for i in range(2000):
        f.push_wheels(int(d.wheel_stamp_ns[i]), left_rad=float(d.wheel_left[i]), right_rad=float(d.wheel_right[i]))
        if i % 100 == 0:
            j = i // 100
            f.push_gnss_fix(int(d.fix_stamp_ns[j]), lat_deg=float(d.fix_lat_deg[j]), lon_deg=float(d.fix_lon_deg[j]))
            speed = float(np.hypot(d.velocity_east_mps[j], d.velocity_north_mps[j]))
            outcomes.add(f.push_gnss_speed(int(d.velocity_stamp_ns[j]), speed_mps=speed))
    assert "accepted" in outcomes, outcomes
    assert f.stats["speeds_without_course"] > 0
    for clone in (copy.copy(f), copy.deepcopy(f), pickle.loads(pickle.dumps(f))):
        assert type(clone) is wsnav.GyroFilter
        np.testing.assert_array_equal(clone.state, f.state)
    base = wsnav.StreamingFilter("wheelspeed", picklable=True)
    assert type(pickle.loads(pickle.dumps(base))) is wsnav.StreamingFilter


def test_truth_files_of_other_shapes(tmp_path: pathlib.Path) -> None:
    drive = wsnav.simulate(duration_s=40)
    t = drive.truth_stamp_ns[::10]
    lat, lon = drive.truth_lat_deg[::10], drive.truth_lon_deg[::10]  # type: ignore[index]
    p = tmp_path / "t.csv"
    rows = "\n".join(f"{int(ns) // 10**9}.{int(ns) % 10**9:09d},{float(a)!r},{float(b)!r}" for ns, a, b in zip(t, lat, lon))
    p.write_text("t_unix,latitude,longitude\n" + rows + "\n")
    truth = wsnav.read_truth(p)
    assert truth.layout.startswith("time 't_unix' (s), position 'latitude', 'longitude'")
    np.testing.assert_array_equal(truth.stamp_ns, t)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wsnav.WsnavWarning)
        scored = wsnav.run(drive, filter="wheelspeed", gnss_outage_s=(20, -5), truth=truth)
        own = wsnav.run(drive, filter="wheelspeed", gnss_outage_s=(20, -5))
    assert scored.metrics is not None and own.metrics is not None
    assert scored.metrics["position_error_m"] == pytest.approx(own.metrics["position_error_m"], abs=0.05)
