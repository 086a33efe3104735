"""Issue 10, configuration you can discover: defaults, descriptions, docs/config.md from the
parser's schema, nearest-key suggestions, the topics auto-detection chose, wsnav.info."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np
import pytest

import wsnav
import wsnav.config

from conftest import DATA, ROOT
from conftest import _cli, _cli_has_run

LOG = DATA / "ros2_foreign_zstd.mcap"


def test_default_config_lists_every_key_and_reads_back(short_drive: wsnav.Drive) -> None:
    cfg = wsnav.default_config()
    keys = wsnav.config_keys()
    assert set(cfg) == {"vehicle", "topics", "joints", "input", "tuning", "origin", "output", "can"}
    assert {f"{t}.{k}" for t, table in cfg.items() for k in table} == set(keys)
    assert cfg["vehicle"]["track_m"] == 1.6 and cfg["joints"]["left"] == "rear_left_wheel_joint"
    assert cfg["topics"]["wheels"] is None and cfg["origin"]["lat_deg"] is None and cfg["can"]["dbc"] is None
    # Every tuning field of the core is there, with its value.
    assert len(cfg["tuning"]) == 1 + sum(1 for k in keys.values() if k.table == "tuning" and k.name != "preset")
    assert cfg["tuning"]["yaw_rate_sigma_radps"] == 0.05
    paper = wsnav.default_config(preset="paper")
    assert paper["tuning"]["preset"] == "paper" and paper["tuning"]["yaw_rate_sigma_radps"] == 0.01
    # The paper preset's table is the paper preset.
    paper_run = wsnav.run(short_drive, config={"tuning": paper["tuning"]})
    named_run = wsnav.run(short_drive, config={"tuning": {"preset": "paper"}})
    np.testing.assert_array_equal(paper_run.state, named_run.state)
    with pytest.raises(wsnav.ConfigError, match="preset"):
        wsnav.default_config("fast")  # type: ignore[arg-type]


def test_default_config_is_the_run_default(short_drive: wsnav.Drive) -> None:
    # A drive without config of its own: the full default config changes nothing.
    d = wsnav.Drive.from_arrays(**{k: getattr(short_drive, k) for k in (
        "wheel_stamp_ns", "wheel_left", "wheel_right", "fix_stamp_ns", "fix_lat_deg", "fix_lon_deg",
        "velocity_stamp_ns", "velocity_east_mps", "velocity_north_mps", "gyro_stamp_ns", "gyro_yaw_rate_radps")})
    a = wsnav.run(d, filter="gyro")
    b = wsnav.run(d, filter="gyro", config=wsnav.default_config())
    np.testing.assert_array_equal(a.state, b.state)
    c = wsnav.run(d, filter="gyro", config=wsnav.default_config("paper"))
    assert not np.array_equal(a.state, c.state)


def test_describe_config_has_a_line_with_unit_per_key() -> None:
    d = wsnav.describe_config()
    assert set(d) == set(wsnav.config_keys())
    assert d["vehicle.track_m"] == "rear track width (m)"
    assert d["tuning.process_yaw_gyro_rad_per_sqrt_s"].endswith("(rad/sqrt(s))")
    assert all(line and "\n" not in line for line in d.values())
    for name, key in wsnav.config_keys().items():
        if key.unit:
            assert d[name].endswith(f"({key.unit})"), name


def test_docs_config_md_is_generated_from_the_parser_schema() -> None:
    path = ROOT / "docs" / "config.md"
    assert path.read_text(encoding="utf-8") == wsnav.config.config_markdown(), (
        "docs/config.md is stale: WSNAV_BLESS=1 cargo test -p wsnav-io --lib config"
    )
    text = path.read_text(encoding="utf-8")
    for name in wsnav.config_keys():
        table, key = name.split(".")
        assert f"## `[{table}]`" in text and f"| `{key}` |" in text, name


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"tuning": {"process_yaw_gyro": 0.01}}, r"unknown key tuning\.process_yaw_gyro \(did you mean tuning\.process_yaw_gyro_rad_per_sqrt_s\?\); the keys of \[tuning\] are: preset, gnss_position_sigma_m"),
        ({"vehicle": {"track": 1.6}}, r"did you mean vehicle\.track_m\?\); the keys of \[vehicle\] are: id, track_m, wheel_radius_m, antenna_m"),
        ({"joints": {"lefft": "a"}}, r"did you mean joints\.left\?"),
        ({"tunning": {}}, r"unknown table \[tunning\] \(did you mean \[tuning\]\?\); the tables are: vehicle, topics"),
    ],
)
def test_unknown_nested_keys_list_the_table_and_suggest_the_nearest(config: dict, message: str, tmp_path: pathlib.Path) -> None:
    with pytest.raises(wsnav.ConfigError, match=message):
        wsnav.run(wsnav.simulate(duration_s=2), config=config)
    # The TOML file gets the same words (and the line).
    table, inner = next(iter(config.items()))
    body = "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in inner.items())
    toml = tmp_path / "car.toml"
    toml.write_text(f"[{table}]\n{body}")
    with pytest.raises(wsnav.ConfigError, match=message):
        wsnav.read_mcap(LOG, config=toml)


def test_drive_topics_say_what_auto_detection_chose() -> None:
    d = wsnav.read_mcap(LOG)
    found = {
        "wheels": "/joint_states", "gnss_fix": "/gps/fix", "gnss_velocity": "/gps/fix_velocity", "imu": "/imu/data",
        "left_joint": "rear_left_wheel_joint", "right_joint": "rear_right_wheel_joint",
    }
    assert d.topics == found
    # Named in the config: the same topics, said the same way.
    named = wsnav.read_mcap(LOG, config={"topics": {"imu": "/imu/data", "wheels": "/joint_states"}})
    assert named.topics == found
    # A topic the log does not have is an error, not an empty stream.
    with pytest.raises(wsnav.McapError):
        wsnav.read_mcap(LOG, config={"topics": {"imu": "/nope"}})
    i = wsnav.info(LOG)
    by_sensor = {c["sensor"]: c["topic"] for c in i["channels"] if c["sensor"]}
    assert d.topics is not None
    for sensor, topic in by_sensor.items():
        assert d.topics[sensor] == topic
    assert wsnav.simulate(duration_s=1).topics is None


def test_info_is_what_the_cli_prints() -> None:
    i = wsnav.info(LOG)
    assert i["file"].endswith("ros2_foreign_zstd.mcap") and i["size_bytes"] == LOG.stat().st_size
    assert i["profile"] == "ros2" and i["scan_error"] is None and i["mapping_problem"] is None
    assert i["duration_s"] is not None and 2.5 < i["duration_s"] < 3.5
    types = {c["topic"]: c["type"] for c in i["channels"]}
    assert types["/imu/data"] == "sensor_msgs/msg/Imu" and types["/gps/fix_velocity"].startswith("geometry_msgs/msg/Twist")
    counts = {c["sensor"]: c["messages"] for c in i["channels"]}
    assert counts == {"wheels": 300, "gnss_fix": 15, "gnss_velocity": 15, "imu": 150}
    rates = {c["sensor"]: c["rate_hz"] for c in i["channels"]}
    assert rates["wheels"] == pytest.approx(100, rel=0.01) and rates["imu"] == pytest.approx(50, rel=0.01)
    assert i["message_count"] == 480 and i["compressions"] == ["zstd"] and i["indexed"]
    assert i["sensors_without_channel"] == []
    cli = _cli()
    if not _cli_has_run(cli):
        pytest.skip(f"{cli} is not built (cargo build --release -p wsnav-cli)")
    out = subprocess.run([str(cli), "info", str(LOG)], capture_output=True, text=True, timeout=60).stdout
    assert f"size:        {i['size_bytes']} bytes" in out and f"messages:    {i['message_count']}" in out
    for c in i["channels"]:
        line = next(line for line in out.splitlines() if f" {c['topic']} " in line)
        assert c["type"] in line and str(c["messages"]) in line and (c["sensor"] or "-") in line.split()[-1]
        assert f"{c['rate_hz']:.2f}" in line


def test_info_refuses_what_is_not_mcap(tmp_path: pathlib.Path) -> None:
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(wsnav.McapError):
        wsnav.info(bad)
    with pytest.raises(wsnav.ConfigError, match="did you mean topics.wheels"):
        wsnav.info(LOG, config={"topics": {"wheel": "/x"}})
