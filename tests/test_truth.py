"""Ground truth from the CLI's truth CSV (``simulate --truth``): ``read_truth``, ``run(truth=)``,
``outage_metrics(result, truth=)``, and truth as a DataFrame or a dict."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np
import pytest

import wsnav

COLUMNS = ["stamp_ns", "lat_deg", "lon_deg", "east_m", "north_m", "yaw_rad", "speed_mps", "yaw_rate_radps",
           "distance_m", "radius_left_m", "radius_right_m"]


def _write_truth_csv(drive: wsnav.Drive, path: pathlib.Path) -> None:
    """The simulated drive's truth in the CLI's format (crates/wsnav-io TruthCsv)."""
    o = drive.config["origin"]
    cols = [drive.truth_stamp_ns, drive.truth_lat_deg, drive.truth_lon_deg, drive.truth_east_m, drive.truth_north_m,
            drive.truth_yaw_rad, drive.truth_speed_mps, drive.truth_yaw_rate_radps, drive.truth_distance_m,
            drive.truth_radius_left_m, drive.truth_radius_right_m]
    lines = [f"# origin lat_deg={o['lat_deg']!r} lon_deg={o['lon_deg']!r} alt_m={o.get('alt_m', 0.0)!r}", ",".join(COLUMNS)]
    for i in range(len(drive.truth_stamp_ns)):
        lines.append(",".join([str(int(cols[0][i]))] + [repr(float(c[i])) for c in cols[1:]]))
    path.write_text("\n".join(lines) + "\n")


def _without_truth(drive: wsnav.Drive) -> wsnav.Drive:
    d = wsnav.Drive.__new__(wsnav.Drive)
    d.__dict__.update(drive.__dict__)
    for k in ("truth_stamp_ns", "truth_east_m", "truth_north_m", "truth_yaw_rad", "truth_speed_mps", "truth_yaw_rate_radps",
              "truth_distance_m", "truth_radius_left_m", "truth_radius_right_m", "truth_lat_deg", "truth_lon_deg", "truth_alt_m"):
        setattr(d, k, None)
    assert not d.has_truth
    return d


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory):
    drive = wsnav.simulate("garage", seed=4, duration_s=60)
    path = tmp_path_factory.mktemp("truth") / "truth.csv"
    _write_truth_csv(drive, path)
    return drive, path


def test_read_truth_reads_the_clis_csv(sim) -> None:
    drive, path = sim
    t = wsnav.read_truth(path)
    assert len(t) == len(drive.truth_stamp_ns) > 100
    np.testing.assert_array_equal(t.stamp_ns, drive.truth_stamp_ns)
    np.testing.assert_array_equal(t.lat_deg, drive.truth_lat_deg)
    np.testing.assert_array_equal(t.yaw_rad, drive.truth_yaw_rad)
    np.testing.assert_array_equal(t.radius_left_m, drive.truth_radius_left_m)
    o = drive.config["origin"]
    assert t.origin == (o["lat_deg"], o["lon_deg"], o.get("alt_m", 0.0))


def test_run_with_truth_scores_as_the_drives_own_truth(sim) -> None:
    drive, path = sim
    own = wsnav.run(drive, filter="gyro", gnss_outage_s=(30, -5))
    bare = _without_truth(drive)
    assert wsnav.run(bare, filter="gyro", gnss_outage_s=(30, -5)).reference == "gnss"
    given = wsnav.run(bare, filter="gyro", gnss_outage_s=(30, -5), truth=wsnav.read_truth(path))
    assert given.reference == "truth" and given.metrics is not None and own.metrics is not None
    # The drive's own truth has its altitude; the CSV (as the CLI reads it) has none: the
    # scoring is horizontal, so the same table to rounding.
    for k, v in own.metrics.items():
        assert given.metrics[k] == pytest.approx(v, rel=1e-9, abs=1e-9), k
    np.testing.assert_array_equal(given.lat_deg, own.lat_deg)
    with pytest.raises(TypeError, match="ignore"):
        wsnav.run(bare, gnss_outage_s=(30, -5), truth=wsnav.read_truth(path), reference="gnss")


def test_truth_as_dataframe_dict_or_enu_gives_the_same_table(sim) -> None:
    drive, path = sim
    t = wsnav.read_truth(path)
    bare = _without_truth(drive)
    ref = wsnav.run(bare, filter="wheelspeed", gnss_outage_s=(30, -5), truth=t).metrics
    assert ref is not None
    as_dict = {"stamp_ns": t.stamp_ns, "lat_deg": t.lat_deg, "lon_deg": t.lon_deg, "yaw_rad": t.yaw_rad}
    enu = {"stamp_ns": t.stamp_ns, "east_m": t.east_m, "north_m": t.north_m, "yaw_rad": t.yaw_rad, "origin": t.origin}
    variants = [as_dict, enu]
    pd = None
    try:
        import pandas as pd
    except ImportError:
        pass
    if pd is not None:
        variants.append(t.to_pandas())
    for v in variants:
        m = wsnav.run(bare, filter="wheelspeed", gnss_outage_s=(30, -5), truth=v).metrics
        assert m is not None
        for k in ref:
            # ENU through WGS-84 and back: ~1e-9 m.
            assert m[k] == pytest.approx(ref[k], rel=1e-7, abs=1e-7), (type(v), k)


def test_outage_metrics_against_truth(sim) -> None:
    drive, path = sim
    t = wsnav.read_truth(path)
    r = wsnav.run(drive, filter="gyro", gnss_outage_s=(30, -5), output_rate_hz=1000)
    m = wsnav.outage_metrics(r, truth=t)
    assert r.metrics is not None
    # At one estimate per wheel sample, scoring the arrays afterwards is the run's own table.
    for k, v in r.metrics.items():
        assert m[k] == pytest.approx(v, rel=1e-6, abs=1e-6), k
    with pytest.raises(TypeError, match="two references"):
        wsnav.outage_metrics(r, truth=t, reference_stamp_ns=t.stamp_ns)
    with pytest.raises(TypeError, match="result"):
        wsnav.outage_metrics(truth=t)


def test_bad_truth_files_say_where(tmp_path: pathlib.Path) -> None:
    p = tmp_path / "t.csv"
    # No yaw: read, the heading simply not scored.
    p.write_text("stamp_ns,lat_deg,lon_deg\n1,2,3\n")
    t = wsnav.read_truth(p)
    assert t.yaw_rad is None and "no yaw" in t.layout
    p.write_text("stamp_ns,yaw_rad\n1,2\n")
    with pytest.raises(wsnav.TruthError, match=r"t\.csv: truth: no position columns .*the header has: stamp_ns, yaw_rad"):
        wsnav.read_truth(p)
    p.write_text("# origin lat_deg=1 lon_deg=2 alt_m=0\nstamp_ns,lat_deg,lon_deg,yaw_rad\n1,2,3,0\n2,x,3,0\n")
    with pytest.raises(wsnav.TruthError, match=r"t\.csv: truth: line 4: column 'lat_deg'"):
        wsnav.read_truth(p)
    p.write_text("stamp_ns,lat_deg,lon_deg,yaw_rad\n5,2,3,0\n4,2,3,0\n")
    with pytest.raises(wsnav.TruthError, match="before the previous row"):
        wsnav.read_truth(p)
    with pytest.raises(FileNotFoundError, match="cannot open"):
        wsnav.read_truth(tmp_path / "missing.csv")
    with pytest.raises(wsnav.InputError, match="read_truth"):
        wsnav.run(wsnav.simulate(duration_s=5), truth=str(p))
    enu_only = wsnav.Truth([1, 2], {"east_m": [0.0, 1.0], "north_m": [0.0, 0.0]})
    with pytest.raises(wsnav.InputError, match="no origin"):
        enu_only.geodetic(None)
    with pytest.raises(wsnav.InputError, match="lat_deg and lon_deg, or east_m and north_m"):
        wsnav.Truth([1, 2], {"lat_deg": [0.0, 1.0]})


def test_the_clis_truth_csv_and_numbers(cli: pathlib.Path, tmp_path: pathlib.Path) -> None:
    log, csv, report = tmp_path / "d.mcap", tmp_path / "truth.csv", tmp_path / "report"
    subprocess.run([str(cli), "simulate", "--scenario", "garage", "--seed", "5", "--duration", "60", "--out", str(log),
                    "--truth", str(csv)], check=True, capture_output=True, timeout=120)
    t = wsnav.read_truth(csv)
    assert t.origin is not None and len(t) > 100
    run = subprocess.run([str(cli), "run", str(log), "--filter", "gyro", "--gnss-outage", "30:-5", "--truth", str(csv),
                          "--report", str(report)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    import json

    cli_metrics = json.loads((report / "table.json").read_text())
    r = wsnav.run(wsnav.read_mcap(log), filter="gyro", gnss_outage_s=(30, -5), truth=t)
    assert r.metrics is not None
    (row,) = [f for f in cli_metrics["filters"] if f["filter"] == "gyro"]
    assert cli_metrics["reference"] == "truth"
    for k, v in row["metrics"].items():
        assert r.metrics[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    assert r.metrics["path_length_m"] == pytest.approx(row["path_length_m"], rel=1e-9)
