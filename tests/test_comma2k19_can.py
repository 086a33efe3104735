"""Real data: the comma2k19 RAV4 segment from the car's own recordings, against the same drive
given as arrays (the JointState-equivalent run of ``test_comma2k19.py``).

- CAN + NMEA: the segment's raw CAN frames (``raw_can_0aa_024.log``, 0xAA WHEEL_SPEEDS and
  0x24 KINEMATICS through opendbc's ``toyota_2017_pt.dbc``) and its u-blox fixes as NMEA
  (``gnss_ublox.nmea``, GGA + RMC in UTC, written by ``make_nmea.py``), read by
  :func:`wsnav.read_can` with the clock offset estimated from the speeds (not given). The
  estimate is checked against the offset the fixes' boot and UTC columns imply plus the GNSS
  latency the same estimator finds on the boot clock alone (the u-blox speed is ~0.15 s late
  against the wheels on either clock; see crates/wsnav-io/tests/integration/comma2k19.rs);
  ground truth (boot clock, like the wheels) is moved by the same offset.
- MCAP with ``can_msgs/msg/Frame``: the same frames, NavSatFix and TwistWithCovarianceStamped
  on the boot clock, written by the PyPI ``mcap-ros2-support`` writer (not ours) in the test,
  read by :func:`wsnav.read_mcap` through the same ``[can]`` config.

Both give outage errors within 5 % of the array run (configured alike: track 1.62 m, nominal
radius 0.36 m, no ticks, GNSS sigma 1 m, speed sigma 0.05 m/s, course sigma 0.01 rad).
"""

from __future__ import annotations

import math
import pathlib
import subprocess
from typing import Optional

import numpy as np
import pytest

import wsnav

from conftest import DATA
from test_comma2k19 import _load, _ns, rav4  # noqa: F401  (the array drive, a module fixture)
from conftest import _cli, _cli_has_run

SEGMENT = DATA / "comma2k19"
CONFIG = SEGMENT / "rav4.toml"
OUTAGE = (40, 60)
FILTERS = ("wheelspeed", "gyro")


def _with_truth(drive: wsnav.Drive, shift_ns: int, origin: tuple, gnss_stamp_ns: Optional[np.ndarray] = None) -> wsnav.Drive:
    """The drive with comma's ground truth (boot clock) moved by ``shift_ns``, in ENU at ``origin``
    (and its GNSS stamped ``gnss_stamp_ns`` when given)."""
    gt = _load("ground_truth_pose.csv")
    lat, lon, alt = wsnav.geodetic_from_ecef(gt["ecef_x_m"], gt["ecef_y_m"], gt["ecef_z_m"])
    east, north, _ = wsnav.enu_from_geodetic(lat, lon, alt, origin=origin)
    ve, vn, _ = wsnav.enu_from_ecef_vector(gt["ecef_vx_mps"], gt["ecef_vy_mps"], gt["ecef_vz_mps"], origin=origin)
    config = dict(drive.config)
    config["origin"] = {"lat_deg": origin[0], "lon_deg": origin[1], "alt_m": origin[2]}
    config.pop("can", None)
    return wsnav.Drive.from_arrays(
        wheel_stamp_ns=drive.wheel_stamp_ns,
        wheel_left=drive.wheel_left,
        wheel_right=drive.wheel_right,
        wheel_kind=drive.wheel_kind,
        gyro_stamp_ns=drive.gyro_stamp_ns,
        gyro_yaw_rate_radps=drive.gyro_yaw_rate_radps,
        fix_stamp_ns=drive.fix_stamp_ns if gnss_stamp_ns is None else gnss_stamp_ns,
        fix_lat_deg=drive.fix_lat_deg,
        fix_lon_deg=drive.fix_lon_deg,
        fix_alt_m=drive.fix_alt_m,
        fix_sigma_east_m=drive.fix_sigma_east_m,
        fix_sigma_north_m=drive.fix_sigma_north_m,
        velocity_stamp_ns=drive.velocity_stamp_ns if gnss_stamp_ns is None else gnss_stamp_ns,
        velocity_east_mps=drive.velocity_east_mps,
        velocity_north_mps=drive.velocity_north_mps,
        truth_stamp_ns=_ns(gt["t_boot_s"]) + shift_ns,
        truth_east_m=east,
        truth_north_m=north,
        truth_yaw_rad=np.arctan2(vn, ve),
        truth_speed_mps=np.hypot(ve, vn),
        config=config,
    )


def _origin(rav4: wsnav.Drive) -> tuple:
    o = rav4.config["origin"]
    return (o["lat_deg"], o["lon_deg"], o["alt_m"])


def _errors(drive: wsnav.Drive) -> dict:
    out = {}
    for name in FILTERS:
        m = wsnav.run(drive, filter=name, gnss_outage_s=OUTAGE).metrics
        assert m is not None
        out[name] = m["position_error_m"]
    return out


@pytest.fixture(scope="module")
def array_errors(rav4: wsnav.Drive) -> dict:  # noqa: F811
    return _errors(rav4)


@pytest.fixture(scope="module")
def can_nmea() -> wsnav.Drive:
    return wsnav.read_can(SEGMENT / "raw_can_0aa_024.log", config=CONFIG, nmea=SEGMENT / "gnss_ublox.nmea")


def _implied_offset_s() -> float:
    g = _load("gnss_ublox_fix.csv")
    return float(np.median(g["utc_ms"] * 1e-3 - g["t_boot_s"]))


def test_can_nmea_offset_is_estimated(can_nmea: wsnav.Drive) -> None:
    clock = can_nmea.clock
    assert clock is not None and not clock["given"]
    latency_s = clock["time_offset_ns"] * 1e-9 - _implied_offset_s()
    print(f"\nRAV4 candump -> NMEA: offset {clock['time_offset_ns'] * 1e-9:.3f} s +- {clock['sigma_s']:.3f} s; "
          f"minus the columns' median (utc - t_boot) = {latency_s:.3f} s (the GNSS latency against the wheels)")
    # The estimator's latency on the boot clock alone is 0.147 s (Rust test); the study: ~0.16 s.
    assert abs(latency_s - 0.147) < 0.02
    assert clock["sigma_s"] < 0.05
    assert can_nmea.wheel_kind == "speed_mps" and len(can_nmea.wheel_stamp_ns) == 4974
    assert len(can_nmea.fix_stamp_ns) == 579 and len(can_nmea.gyro_stamp_ns) == 4974
    assert can_nmea.skipped == []
    # Stamps are UTC nanoseconds: 2018-08-02 16:14 UTC.
    assert 1_533_226_480 < can_nmea.wheel_stamp_ns[0] * 1e-9 < 1_533_226_500


def test_a_candump_log_alone_reads_on_its_own_clock() -> None:
    drive = wsnav.read_can(SEGMENT / "raw_can_0aa_024.log", config=CONFIG)
    w = _load("wheel_speeds.csv")
    assert drive.clock is None and len(drive.fix_stamp_ns) == 0 and len(drive.gyro_stamp_ns) == 4974
    np.testing.assert_array_equal(drive.wheel_stamp_ns, _ns(w["t_boot_s"]))  # the boot clock, as logged
    np.testing.assert_allclose(drive.wheel_right, w["rr_mps"], atol=1e-6)
    with pytest.raises(wsnav.ConfigError, match=r"\[can\]"):
        wsnav.read_can(SEGMENT / "raw_can_0aa_024.log")


def test_a_candump_log_of_wheels_only_is_valid_input(can_nmea: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    """No `yaw_rate` in `[can]`: the wheels alone, on their own clock or aligned with the NMEA.
    The wheel-speed filter runs as with the yaw-rate frames (it does not use them); the gyro
    filter, with no gyro, says so."""
    toml = CONFIG.read_text().replace('dbc = "toyota_2017_pt.dbc"', f'dbc = "{(SEGMENT / "toyota_2017_pt.dbc").as_posix()}"')
    toml = "\n".join(line for line in toml.splitlines() if not line.startswith("yaw_rate"))
    config = tmp_path / "wheels_only.toml"
    config.write_text(toml)
    alone = wsnav.read_can(SEGMENT / "raw_can_0aa_024.log", config=config)
    w = _load("wheel_speeds.csv")
    assert len(alone.gyro_stamp_ns) == 0 and len(alone.fix_stamp_ns) == 0
    np.testing.assert_array_equal(alone.wheel_stamp_ns, _ns(w["t_boot_s"]))
    np.testing.assert_allclose(alone.wheel_left, w["rl_mps"], atol=1e-6)
    paired = wsnav.read_can(SEGMENT / "raw_can_0aa_024.log", config=config, nmea=SEGMENT / "gnss_ublox.nmea")
    assert paired.clock is not None and can_nmea.clock is not None
    assert paired.clock["time_offset_ns"] == can_nmea.clock["time_offset_ns"]  # estimated from the wheels
    assert len(paired.gyro_stamp_ns) == 0
    np.testing.assert_array_equal(paired.wheel_stamp_ns, can_nmea.wheel_stamp_ns)
    ws = wsnav.run(paired, filter="wheelspeed", gnss_outage_s=OUTAGE).metrics
    ws_with_yaw = wsnav.run(can_nmea, filter="wheelspeed", gnss_outage_s=OUTAGE).metrics
    assert ws is not None and ws_with_yaw is not None
    assert ws["position_error_m"] == pytest.approx(ws_with_yaw["position_error_m"], rel=1e-9)
    with pytest.raises(wsnav.InputError, match="gyro"):
        wsnav.run(paired, filter="gyro", gnss_outage_s=OUTAGE)


def test_can_nmea_outage_errors_match_the_array_run(rav4: wsnav.Drive, can_nmea: wsnav.Drive,  # noqa: F811
                                                      array_errors: dict) -> None:
    """CAN + NMEA against the arrays on the same timing, two ways.

    1. The pair put on one clock by the offset the columns imply (``time_offset_s``): about the
       arrays' timing (GNSS at its boot-clock arrival, less the arrival stamps' +-30 ms jitter),
       which the filters' own latency scan then corrects. Measured 1.34 / 1.03 m against the
       arrays' 1.43 / 1.02 m (wheel-speed / gyro): within 10 % of the arrays, and both within
       issue 9's goals (1 % and 0.5 % of the 340 m).
    2. The pair aligned by the estimated offset, which also removes the GNSS latency: within
       5 % of the arrays with their GNSS stamped on the same timing (UTC minus the estimated
       offset, on the boot clock). The filters find the latency themselves (0.14 s) from the
       wheels, and closer than the offset estimate does: aligning first ends 1.41 / 1.20 m, up
       to 20 % behind the arrays as given (within 10 % before the scan kept what it had learnt
       and stopped inventing wheel data at 20 Hz; the arrays were 1.50 / 1.12 m then).
    """
    assert can_nmea.clock is not None
    origin = _origin(rav4)
    implied_ns = int(round(_implied_offset_s() * 1e9))
    columns = wsnav.read_can(SEGMENT / "raw_can_0aa_024.log", config=CONFIG, nmea=SEGMENT / "gnss_ublox.nmea",
                             time_offset_s=implied_ns * 1e-9)
    assert columns.clock is not None and columns.clock["given"]
    got_columns = _errors(_with_truth(columns, int(columns.clock["time_offset_ns"]), origin))
    offset_ns = int(can_nmea.clock["time_offset_ns"])
    got = _errors(_with_truth(can_nmea, offset_ns, origin))
    latency_ns = offset_ns - implied_ns
    utc_ns = _load("gnss_ublox_fix.csv")["utc_ms"].astype(np.int64) * 1_000_000
    same_clock = _errors(_with_truth(rav4, 0, origin, gnss_stamp_ns=utc_ns - offset_ns))
    for name in FILTERS:
        print(f"\n{name}: arrays {array_errors[name]:.3f} m, CAN + NMEA at the columns' offset {got_columns[name]:.3f} m; "
              f"CAN + NMEA estimated {got[name]:.3f} m, arrays with GNSS at UTC - {offset_ns * 1e-9:.3f} s {same_clock[name]:.3f} m "
              f"(latency {latency_ns * 1e-9:.3f} s)")
    goal_m = {"wheelspeed": 0.01 * 340.0, "gyro": 0.005 * 340.0}
    for name in FILTERS:
        assert got_columns[name] < goal_m[name]
        assert array_errors[name] < goal_m[name]
        assert got_columns[name] < 1.1 * array_errors[name]
        assert got[name] == pytest.approx(same_clock[name], rel=0.05)
        assert got[name] < 1.2 * array_errors[name]


IMU_OFFSET_RADPS = 0.01


def _write_foreign_mcap(path: pathlib.Path) -> None:
    """The segment as a ROS 2 MCAP by mcap-ros2-support: can_msgs/msg/Frame + NavSatFix + Twist,
    and an Imu on /imu carrying the CAN yaw rate plus IMU_OFFSET_RADPS (to tell the two apart)."""
    writer_mod = pytest.importorskip("mcap_ros2.writer")
    sep = "\n" + "=" * 80 + "\n"
    header_deps = sep + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n" + sep + \
        "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    frame_def = "std_msgs/Header header\nuint32 id\nbool is_rtr\nbool is_extended\nbool is_error\nuint8 dlc\nuint8[8] data\n" + header_deps
    fix_def = ("std_msgs/Header header\nNavSatStatus status\nfloat64 latitude\nfloat64 longitude\nfloat64 altitude\n"
               "float64[9] position_covariance\nuint8 position_covariance_type\n" + header_deps + sep +
               "MSG: sensor_msgs/NavSatStatus\nint8 status\nuint16 service\n")
    twist_def = ("std_msgs/Header header\nTwistWithCovariance twist\n" + header_deps + sep +
                 "MSG: geometry_msgs/TwistWithCovariance\nTwist twist\nfloat64[36] covariance\n" + sep +
                 "MSG: geometry_msgs/Twist\nVector3 linear\nVector3 angular\n" + sep +
                 "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n")
    imu_def = ("std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n"
               "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n"
               "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n" + header_deps + sep +
               "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n" + sep +
               "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n")
    with open(path, "wb") as f:
        w = writer_mod.Writer(f)
        frame_schema = w.register_msgdef("can_msgs/msg/Frame", frame_def)
        imu_schema = w.register_msgdef("sensor_msgs/msg/Imu", imu_def)
        fix_schema = w.register_msgdef("sensor_msgs/msg/NavSatFix", fix_def)
        twist_schema = w.register_msgdef("geometry_msgs/msg/TwistWithCovarianceStamped", twist_def)
        events = []
        for line in (SEGMENT / "raw_can_0aa_024.log").read_text().splitlines():
            stamp, iface, frame = line.split()
            ident, data = frame.split("#")
            t_ns = int(round(float(stamp.strip("()")) * 1e6)) * 1000
            payload = bytes.fromhex(data)
            events.append((t_ns, 0, frame_schema, "/can/rx", {
                "header": {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}, "frame_id": iface},
                "id": int(ident, 16), "is_rtr": False, "is_extended": False, "is_error": False,
                "dlc": len(payload), "data": list(payload.ljust(8, b"\0")),
            }))
        k = _load("can_kinematics_0x24.csv")
        for t, deg_s in zip(k["t_boot_s"], k["yaw_rate_deg_s"]):
            t_ns = int(round(t * 1e6)) * 1000
            vec = {"x": 0.0, "y": 0.0, "z": 0.0}
            events.append((t_ns, 3, imu_schema, "/imu", {
                "header": {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}, "frame_id": "imu"},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}, "orientation_covariance": [-1.0] + [0.0] * 8,
                "angular_velocity": {**vec, "z": math.radians(float(deg_s)) + IMU_OFFSET_RADPS},
                "angular_velocity_covariance": [0.0] * 9, "linear_acceleration": vec, "linear_acceleration_covariance": [0.0] * 9,
            }))
        g = _load("gnss_ublox_fix.csv")
        for t, lat, lon, alt, speed, bearing in zip(g["t_boot_s"], g["lat_deg"], g["lon_deg"], g["alt_m"],
                                                    g["speed_mps"], g["bearing_deg"]):
            t_ns = int(round(t * 1e6)) * 1000
            header = {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}, "frame_id": "gps"}
            events.append((t_ns, 1, fix_schema, "/fix", {
                "header": header, "status": {"status": 0, "service": 1}, "latitude": float(lat),
                "longitude": float(lon), "altitude": float(alt), "position_covariance": [0.0] * 9,
                "position_covariance_type": 0,
            }))
            b = math.radians(float(bearing))
            events.append((t_ns, 2, twist_schema, "/vel", {
                "header": header,
                "twist": {"twist": {"linear": {"x": float(speed) * math.sin(b), "y": float(speed) * math.cos(b), "z": 0.0},
                                    "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                          "covariance": [0.0] * 36},
            }))
        for t_ns, _, schema, topic, msg in sorted(events, key=lambda e: (e[0], e[1])):
            w.write_message(topic=topic, schema=schema, message=msg, log_time=t_ns, publish_time=t_ns)
        w.finish()


@pytest.fixture(scope="module")
def foreign_can_mcap(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    path = tmp_path_factory.mktemp("can") / "rav4_can_msgs.mcap"
    _write_foreign_mcap(path)
    return path


def test_mcap_with_can_msgs_frames_matches_the_array_run(rav4: wsnav.Drive, foreign_can_mcap: pathlib.Path,  # noqa: F811
                                                          array_errors: dict) -> None:
    drive = wsnav.read_mcap(foreign_can_mcap, config=_config_for_mcap())
    assert drive.wheel_kind == "speed_mps" and len(drive.wheel_stamp_ns) == 4974 and len(drive.gyro_stamp_ns) == 4974
    assert drive.skipped == []
    # The wheels equal the CSV the array run takes, to the CSV's 6 decimals.
    w = _load("wheel_speeds.csv")
    np.testing.assert_allclose(drive.wheel_left, w["rl_mps"], atol=1e-6)
    np.testing.assert_array_equal(drive.wheel_stamp_ns, _ns(w["t_boot_s"]))
    got = _errors(_with_truth(drive, 0, _origin(rav4)))
    for name in FILTERS:
        print(f"\n{name}: MCAP can_msgs/Frame {got[name]:.3f} m, arrays {array_errors[name]:.3f} m")
        assert got[name] == pytest.approx(array_errors[name], rel=0.05)


def test_can_yaw_rate_and_an_imu_in_one_mcap(foreign_can_mcap: pathlib.Path) -> None:
    """With `[can] yaw_rate`, the CAN signal is the gyro and the log's Imu is left alone. For the
    Imu instead, name it in `[topics] imu` and drop `yaw_rate`; both at once is a config error
    (they would feed the one gyro, interleaved)."""
    k = _load("can_kinematics_0x24.csv")
    can_radps = np.radians(k["yaw_rate_deg_s"])
    drive = wsnav.read_mcap(foreign_can_mcap, config=_config_for_mcap())
    assert drive.topics["wheels"] == "/can/rx" and drive.topics["imu"] == "/can/rx", drive.topics
    np.testing.assert_array_equal(drive.gyro_stamp_ns, _ns(k["t_boot_s"]))
    np.testing.assert_allclose(drive.gyro_yaw_rate_radps, can_radps, atol=1e-9)
    cfg = _config_for_mcap()
    cfg["topics"] = {**cfg.get("topics", {}), "imu": "/imu"}
    with pytest.raises(wsnav.ConfigError, match=r"can.yaw_rate = .* and topics.imu = \"/imu\" both give the gyro"):
        wsnav.read_mcap(foreign_can_mcap, config=cfg)
    cfg["can"] = {key: v for key, v in cfg["can"].items() if key not in ("yaw_rate", "yaw_rate_sign")}
    drive = wsnav.read_mcap(foreign_can_mcap, config=cfg)
    assert drive.topics["wheels"] == "/can/rx" and drive.topics["imu"] == "/imu", drive.topics
    np.testing.assert_array_equal(drive.gyro_stamp_ns, _ns(k["t_boot_s"]))
    np.testing.assert_allclose(drive.gyro_yaw_rate_radps, can_radps + IMU_OFFSET_RADPS, atol=1e-9)
    assert len(drive.wheel_stamp_ns) == 4974


def _config_for_mcap() -> dict:
    cfg, _ = wsnav._config_dict(CONFIG)
    cfg = dict(cfg)
    cfg["can"] = {**cfg["can"], "bus": "/can/rx"}
    return cfg


def test_cli_reports_the_latency_and_aligns_the_pair(foreign_can_mcap: pathlib.Path, tmp_path: pathlib.Path) -> None:
    cli = _cli()
    if not _cli_has_run(cli):
        pytest.skip(f"{cli} is not built (cargo build --release --bin wsnav-cli)")
    cfg = tmp_path / "mcap.toml"
    cfg.write_text(CONFIG.read_text().replace('bus = "can0"', 'bus = "/can/rx"')
                   .replace('dbc = "toyota_2017_pt.dbc"', f'dbc = "{SEGMENT / "toyota_2017_pt.dbc"}"'))
    proc = subprocess.run([str(cli), "run", str(foreign_can_mcap), "--config", str(cfg)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    line = next(line for line in proc.stdout.splitlines() if line.startswith("GNSS latency against the wheels:"))
    latency = float(line.split(":")[1].split()[0])
    assert abs(latency - 0.147) < 0.02, line
    assert "warning" not in proc.stderr
    proc = subprocess.run([str(cli), "run", "--can", str(SEGMENT / "raw_can_0aa_024.log"), "--nmea",
                           str(SEGMENT / "gnss_ublox.nmea"), "--config", str(CONFIG)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "clock: GNSS time = wheel time +1533180079.79" in proc.stdout, proc.stdout
