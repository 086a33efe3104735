"""What a person reads after a run: the verdict, the HTML report (the CLI's, from Python), the
exports a colleague opens (CSV with plain pandas, Parquet), and the small things (reprs,
``dir(wsnav)``, the events' index)."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np
import pytest

import wsnav

from conftest import _cli, _cli_has_run


@pytest.fixture(scope="module")
def runs(garage60: wsnav.Drive) -> wsnav.Result:
    return wsnav.run(garage60, filter="fused,wheelspeed,gyro", gnss_outage_s=(30, -5))


def test_the_verdict_names_a_filter_of_the_run_and_says_why(runs: wsnav.Result) -> None:
    v = runs.verdict
    assert isinstance(v, wsnav.Verdict)
    assert v.filter in runs.results and set(v.scores) == set(runs.results)
    assert str(v) == v.text and v.text.startswith(f"use {v.filter}")
    assert all(np.isfinite(x) and x >= 0 for x in v.scores.values())
    # Every filter's result of one run carries the run's verdict.
    assert all(r.verdict == v for r in runs.results.values())
    assert f"use {v.filter}" in repr(runs)
    # The fused filter is kept unless another beats it by more than 10 %.
    if v.filter != "fused":
        assert v.scores[v.filter] < 0.9 * v.scores["fused"]


def test_no_outage_and_no_truth_gives_no_verdict_and_says_so(garage60: wsnav.Drive) -> None:
    r = wsnav.run(garage60, filter="fused,gyro", reference="gnss")
    assert r.verdict.filter is None and r.verdict.text
    assert "outage" in r.verdict.text


def test_without_an_outage_truth_decides(garage60: wsnav.Drive) -> None:
    r = wsnav.run(garage60, filter="fused,wheelspeed")
    assert r.reference == "truth" and r.verdict.filter in ("fused", "wheelspeed"), r.verdict


def test_run_report_writes_the_cli_report_directory(garage60: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "report"
    r = wsnav.run(garage60, filter="fused,gyro", gnss_outage_s=(30, -5), report=out)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        ["index.html", "table.md", "table.json", "trajectory.svg", "error_growth.svg", "heading_error.svg",
         "calibration.svg", "tyre_events.svg"]
    )
    html = (out / "index.html").read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>") and "<script" not in html
    assert r.verdict.text.split(":")[0] in html  # "use fused"
    assert "id=\"trajectory\"" in html and html.count("<svg") >= 6
    import json

    table = json.loads((out / "table.json").read_text())
    assert table["verdict"]["filter"] == r.verdict.filter
    assert [f["filter"] for f in table["filters"]] == list(r.results)


def test_report_refuses_to_overwrite_an_input(garage60: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    # A report directory whose index.html is the CSV written by the same run: refused before
    # anything is written.
    out = tmp_path / "r"
    with pytest.raises(wsnav.OutputError):
        wsnav.run(garage60, filter="gyro", csv=out / "index.html", report=out)


def test_the_csv_reads_with_plain_pandas(runs: wsnav.Result, tmp_path: pathlib.Path) -> None:
    pd = pytest.importorskip("pandas")
    path = tmp_path / "estimates.csv"
    runs.to_csv(path)
    df = pd.read_csv(path)
    assert list(df.columns[:6]) == ["stamp_ns", "time_utc", "lat_deg", "lon_deg", "east_m", "north_m"]
    assert list(df.columns[-4:]) == ["origin_lat_deg", "origin_lon_deg", "origin_alt_m", "filter"]  # several filters: a filter column
    assert df["stamp_ns"].dtype == np.int64 and df["east_m"].dtype == np.float64
    t = pd.to_datetime(df["time_utc"], utc=True)
    assert (t.dt.as_unit("ms").astype("int64") == df["stamp_ns"] // 1_000_000).all(), "time_utc is stamp_ns to the millisecond"
    origin = runs.output_origin or runs.origin
    assert np.allclose(df["origin_lat_deg"], origin[0]) and np.allclose(df["origin_lon_deg"], origin[1])


def test_to_parquet_is_the_csv_typed(runs: wsnav.Result, tmp_path: pathlib.Path) -> None:
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    runs.to_csv(tmp_path / "e.csv")
    runs.to_parquet(tmp_path / "e.parquet")
    a = pd.read_csv(tmp_path / "e.csv")
    b = pd.read_parquet(tmp_path / "e.parquet")
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == sum(len(r) for r in runs.results.values())
    assert str(b["time_utc"].dtype) == "datetime64[ns, UTC]"
    assert (b["time_utc"].astype("int64") == b["stamp_ns"]).all()
    assert b["gnss_used"].dtype == bool or str(b["gnss_used"].dtype) == "boolean"
    assert (b["filter"] == a["filter"]).all()
    for c in a.columns:
        if a[c].dtype == np.float64:
            np.testing.assert_allclose(b[c].astype(float), a[c], rtol=1e-12, atol=0, equal_nan=True, err_msg=c)


def test_run_parquet_and_the_cli_parquet_agree(garage60: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    r = wsnav.run(garage60, filter="gyro", gnss_outage_s=(30, -5), parquet=tmp_path / "py.parquet")
    mine = pd.read_parquet(tmp_path / "py.parquet")
    assert len(mine) == len(r)
    cli = _cli()
    if not _cli_has_run(cli):
        pytest.skip(f"{cli} is not built (cargo build --release -p wsnav-cli)")
    log = tmp_path / "g.mcap"
    sim = subprocess.run([str(cli), "simulate", "--scenario", "garage", "--seed", "3", "--duration", "40", "--out", str(log)],
                         capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stderr
    theirs = tmp_path / "cli.parquet"
    proc = subprocess.run([str(cli), "run", str(log), "--filter", "both", "--gnss-outage", "20:-5", "--parquet", str(theirs)],
                          capture_output=True, text=True, timeout=300)
    if "without the parquet feature" in proc.stderr:
        pytest.skip("wsnav-cli built without its parquet feature")
    assert proc.returncode == 0, proc.stderr
    res = wsnav.run(wsnav.read_mcap(log), filter="wheelspeed,gyro", gnss_outage_s=(20, -5), reference="gnss")
    res.to_parquet(tmp_path / "python.parquet")
    a, b = pd.read_parquet(theirs), pd.read_parquet(tmp_path / "python.parquet")
    assert list(a.columns) == list(b.columns)
    assert [str(t) for t in a.dtypes] == [str(t) for t in b.dtypes]
    pd.testing.assert_frame_equal(a, b)


def test_error_series_repr_is_one_short_line(runs: wsnav.Result) -> None:
    e = runs.errors
    assert e is not None and len(e.stamp_ns) > 10
    text = repr(e)
    assert text.startswith("ErrorSeries(") and "\n" not in text and len(text) < 100, text
    assert f"{len(e.stamp_ns)} samples" in text


def test_dir_wsnav_is_the_public_api() -> None:
    names = dir(wsnav)
    for leaked in ("np", "os", "json", "Any", "annotations", "_wsnav", "_drive", "_config_dict", "_path"):
        assert leaked not in names, leaked
    for public in ("run", "simulate", "Result", "Verdict", "ErrorSeries", "read_mcap", "plot", "export", "__version__"):
        assert public in names, public
    assert set(wsnav.__all__) <= set(names)


def test_run_with_sweep_s_puts_the_sweep_on_the_report_page(garage60: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "report"
    r = wsnav.run(garage60, filter="fused,gyro", gnss_outage_s=(30, -5), report=out, sweep_s=(10,))
    assert r.sweep is not None and r.sweep.stats[0]["length_s"] == 10 and r.sweep.stats[0]["outages"] == 1
    assert r.results["gyro"].sweep is r.sweep
    html = (out / "index.html").read_text(encoding="utf-8")
    assert 'id="sweep"' in html and "10 s outages (1 of them)" in html
    assert (out / "sweep.svg").exists() and (out / "sweep.md").exists()
    assert wsnav.run(garage60, filter="gyro").sweep is None
    with pytest.raises(wsnav.InputError, match="report="):
        wsnav.run(garage60, filter="gyro", sweep_s=(10,))
    with pytest.raises(wsnav.InputError, match="sweep_s="):
        wsnav.run(garage60, filter="gyro", report=tmp_path / "r2", sweep_s=(-1,))


def test_sweep_report_writes_its_own_page(garage60: wsnav.Drive, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "sweep"
    s = wsnav.sweep(garage60, outage_s=(10,), step_s=5, report=out)
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "sweep.md", "sweep.svg"]
    html = (out / "index.html").read_text(encoding="utf-8")
    assert 'id="sweep"' in html and "<script" not in html
    assert (s.verdict or "no verdict").split(":")[0] in html


def test_the_first_rav4_estimate_has_the_wheels_speed() -> None:
    # The filter starts from a fix three wheel-speed samples in, before its rate window spans
    # 50 ms: the first estimate reports the latest wheel speeds, not a car standing still.
    from conftest import DATA

    d = DATA / "comma2k19"
    drive = wsnav.read_can(d / "raw_can_0aa_024.log", config=d / "rav4.toml", nmea=d / "gnss_ublox.nmea")
    r = wsnav.run(drive, filter="gyro")
    assert 7.5 < r.speed_mps[0] < 8.5 and abs(r.speed_mps[1] - r.speed_mps[0]) < 0.5, r.speed_mps[:3]
