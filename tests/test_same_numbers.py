"""The same drive gives the same numbers through Python, Rust and the CLI (to 1e-9)."""

from __future__ import annotations

import csv
import pathlib
import subprocess

import numpy as np
import pytest

import wsnav
from wsnav import _wsnav

from conftest import ROOT

TOL = 1e-9
COLUMNS = ("stamp_ns", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps", "radius_left_m", "radius_right_m", "lat_deg", "lon_deg")


@pytest.mark.parametrize("filter_name", wsnav.FILTERS)
def test_python_run_matches_core_run_study(garage60: wsnav.Drive, filter_name: str) -> None:
    """`wsnav.run` (arrays -> Runner) against `wsnav_core::study::run_study` on the core's own drive."""
    result = wsnav.run(garage60, filter=filter_name, gnss_outage_s=(30, -5))
    ref = _wsnav._study_reference("garage", 3, 60.0, filter_name, (30.0, -5.0))
    assert len(result) == len(ref["stamp_ns"]) > 500
    for k in COLUMNS:
        np.testing.assert_allclose(getattr(result, k), ref[k], rtol=0, atol=TOL, err_msg=k)
    np.testing.assert_allclose(result.state, ref["state"], rtol=0, atol=TOL)
    np.testing.assert_allclose(result.covariance_diagonal, ref["covariance_diagonal"], rtol=0, atol=TOL)
    assert result.metrics is not None and ref["metrics"] is not None
    for k, v in ref["metrics"].items():
        assert result.metrics[k] == pytest.approx(v, abs=TOL, nan_ok=True), k
    np.testing.assert_allclose(result.errors.position_m, ref["errors"]["position_m"], rtol=0, atol=TOL)
    assert result.stats["refused"] == ref["stats"]["refused"] == 0
    assert result.stats["gnss_withheld"] == ref["stats"]["gnss_withheld"] > 0


@pytest.mark.parametrize("cls,filter_name", [(wsnav.WheelspeedFilter, "wheelspeed"), (wsnav.GyroFilter, "gyro"),
                                             (wsnav.FusedFilter, "fused")])
def test_streaming_class_matches_run(short_drive: wsnav.Drive, cls: type, filter_name: str) -> None:
    """A hand-written loop over a streaming class ends in the state `wsnav.run` ends in."""
    d = short_drive
    assert len(d.gyro_stamp_ns) > 0
    f = cls(config=d.config)
    events = (
        [(t, 0, i) for i, t in enumerate(d.wheel_stamp_ns)]
        + [(t, 1, i) for i, t in enumerate(d.gyro_stamp_ns)]
        + [(t, 2, i) for i, t in enumerate(d.fix_stamp_ns)]
        + [(t, 3, i) for i, t in enumerate(d.velocity_stamp_ns)]
    )
    events.sort()
    outcomes = set()
    for t, kind, i in events:
        t = int(t)
        if kind == 0:
            outcomes.add(f.push_wheels(t, left_rad=float(d.wheel_left[i]), right_rad=float(d.wheel_right[i])))
        elif kind == 1:
            outcomes.add(f.push_gyro(t, yaw_rate_radps=float(d.gyro_yaw_rate_radps[i])))
        elif kind == 2:
            outcomes.add(f.push_gnss_fix(t, lat_deg=float(d.fix_lat_deg[i]), lon_deg=float(d.fix_lon_deg[i]), alt_m=float(d.fix_alt_m[i]),
                                         sigma_east_m=float(d.fix_sigma_east_m[i]), sigma_north_m=float(d.fix_sigma_north_m[i])))
        else:
            outcomes.add(f.push_gnss_velocity(t, east_mps=float(d.velocity_east_mps[i]), north_mps=float(d.velocity_north_mps[i]),
                                              sigma_mps=float(d.velocity_sigma_mps[i])))
    assert {"propagated", "accepted", "initialised"} <= outcomes
    result = wsnav.run(d, filter=filter_name, output_rate_hz=10_000)
    assert f.state is not None and f.covariance is not None
    np.testing.assert_allclose(f.state, result.state[-1], rtol=0, atol=TOL)
    np.testing.assert_allclose(np.diag(f.covariance), result.covariance_diagonal[-1], rtol=0, atol=TOL)
    est = f.estimate()
    assert est is not None and est["stamp_ns"] == result.stamp_ns[-1]
    assert est["lat_deg"] == pytest.approx(result.lat_deg[-1], abs=TOL)
    assert f.stats["fixes_used"] == result.stats["fixes_used"]


def _read_cli_csv(path: pathlib.Path) -> dict:
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    header, body = rows[0], rows[1:]
    return {name: [r[j] for r in body] for j, name in enumerate(header)}


CLI_COLUMNS = ("stamp_ns", "lat_deg", "lon_deg", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps",
               "radius_left_m", "radius_right_m")


@pytest.mark.parametrize("filter_name", ["wheelspeed", "gyro"])
def test_cli_run_matches_python_on_a_simulated_log(cli: pathlib.Path, tmp_path: pathlib.Path, filter_name: str) -> None:
    """`wsnav-cli simulate` writes a ROS 2 log; `wsnav-cli run --gnss-outage 30:-5 --csv` and
    `wsnav.run(wsnav.read_mcap(log), gnss_outage_s=(30, -5))` give the same estimates (1e-9)."""
    log = tmp_path / "garage.mcap"
    sim = subprocess.run([str(cli), "simulate", "--scenario", "garage", "--seed", "3", "--duration", "60", "--out", str(log)],
                         capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stderr
    out = tmp_path / "estimates.csv"
    proc = subprocess.run([str(cli), "run", str(log), "--filter", filter_name, "--gnss-outage", "30:-5", "--csv", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    table = _read_cli_csv(out)
    result = wsnav.run(wsnav.read_mcap(log), filter=filter_name, gnss_outage_s=(30, -5), reference="gnss")
    assert len(table["stamp_ns"]) == len(result) > 500
    assert set(table.get("filter", [filter_name])) == {filter_name}
    np.testing.assert_array_equal(np.array(table["stamp_ns"], dtype=np.int64), result.stamp_ns)
    for name in CLI_COLUMNS[1:]:
        np.testing.assert_allclose(np.array(table[name], dtype=float), getattr(result, name), rtol=0, atol=TOL, err_msg=name)
    np.testing.assert_array_equal(np.array(table["gnss_used"], dtype=int).astype(bool), result.gnss_used)


def test_cli_run_matches_python_on_a_foreign_log(cli: pathlib.Path, tmp_path: pathlib.Path) -> None:
    """The same on the ROS 2 log written by the PyPI mcap-ros2-support writer."""
    log = ROOT / "tests" / "data" / "ros2_foreign_zstd.mcap"
    out = tmp_path / "estimates.csv"
    proc = subprocess.run([str(cli), "run", str(log), "--filter", "wheelspeed", "--csv", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    table = _read_cli_csv(out)
    result = wsnav.run(wsnav.read_mcap(log), filter="wheelspeed", reference="gnss")
    assert len(table["stamp_ns"]) == len(result) > 0
    for name in CLI_COLUMNS[1:]:
        np.testing.assert_allclose(np.array(table[name], dtype=float), getattr(result, name), rtol=0, atol=TOL, err_msg=name)
