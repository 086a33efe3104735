"""Issue 21: the faces agree. The CLI, Python and Dask share the run's defaults, option names and
units (one table, ``wsnav-run``'s ``OPTIONS``), and give byte-identical estimates and summaries
for the same logs and options: the RAV4 (its CAN frames as ``can_msgs/msg/Frame`` in an MCAP) and
three paper scenarios, with a negative outage END."""

from __future__ import annotations

import inspect
import pathlib
import re
import subprocess
import warnings

import numpy as np
import pytest

import wsnav
import wsnav.dask
from wsnav import _wsnav

from conftest import _cli

OUTAGE = (20.0, -5.0)
RATE_HZ = 2.0


def _need_cli() -> pathlib.Path:
    cli = _cli()
    if not cli.exists():
        pytest.skip(f"{cli} is not built (cargo build --release --bin wsnav-cli)")
    return cli


def _help(command: str) -> str:
    return subprocess.run([str(_need_cli()), command, "--help"], capture_output=True, text=True, check=True).stdout


def test_the_faces_share_option_names_units_and_defaults() -> None:
    run_help = _help("run")
    run_params = inspect.signature(wsnav.run).parameters
    dask_params = inspect.signature(wsnav.dask.run_logs).parameters
    for spec, flag, kw, unit, default in _wsnav._run_options():
        assert re.search(rf"\s{re.escape(flag)}\b", run_help), f"{spec}: the CLI has no {flag}"
        assert kw in run_params, f"{spec}: wsnav.run has no {kw}"
        if unit:
            assert kw.endswith("_" + unit.lower()), f"{kw}: the unit {unit} is not in its name"
        p = run_params[kw]
        if default in ("-", "default", "10"):
            assert p.default is None, f"{kw} defaults to {p.default!r}: the engine's default is None here"
        elif default == "false":
            assert p.default is False, kw
        # Dask takes the run's options by the same names.
        if kw in ("filter", "config", "gnss_outage_s", "output_rate_hz"):
            assert kw in dask_params and dask_params[kw].default == p.default, kw
    assert wsnav.default_config()["output"]["rate_hz"] == 10.0
    sim_help = _help("simulate")
    sim_params = inspect.signature(wsnav.simulate).parameters
    for flag, kw, _unit in _wsnav._simulate_options():
        assert re.search(rf"\s{re.escape(flag)}\b", sim_help), flag
        if kw != "-":
            assert kw in sim_params, f"wsnav.simulate has no {kw} (the CLI's {flag})"
    assert "DROP_MM" in sim_help and "STEP_MM" in sim_help


def test_the_default_filters_are_the_engines_everywhere(tmp_path: pathlib.Path) -> None:
    with_gyro, without = _wsnav._default_filters()
    drive = wsnav.simulate(duration_s=20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wsnav.WsnavWarning)
        r = wsnav.run(drive)
    assert list(r.results) == with_gyro and r.filter == with_gyro[0]
    assert list(wsnav.run(drive, filter="both").results) == ["wheelspeed", "gyro"]
    assert list(wsnav.run(drive, filter="all").results) == list(wsnav.FILTERS)
    log = tmp_path / "d.mcap"
    cli = _need_cli()
    subprocess.run([str(cli), "simulate", "--scenario", "garage", "--duration", "20", "--out", str(log)], check=True,
                   capture_output=True)
    out = subprocess.run([str(cli), "run", str(log)], capture_output=True, text=True, check=True).stdout
    assert [line.split(":")[0] for line in out.splitlines() if ": GNSS fixes used" in line] == with_gyro
    assert with_gyro == ["fused"] and without == ["fused"]


def test_a_puncture_is_in_millimetres_in_both_faces(tmp_path: pathlib.Path) -> None:
    cli = _need_cli()
    log, truth = tmp_path / "p.mcap", tmp_path / "p.csv"
    subprocess.run([str(cli), "simulate", "--scenario", "garage", "--duration", "20", "--puncture", "left:5:10:1.0",
                    "--radius-right", "0.32", "--gyro-scale", "1.02", "--start", "1600000000", "--out", str(log),
                    "--truth", str(truth)], check=True, capture_output=True)
    theirs = wsnav.read_truth(truth)
    d = wsnav.simulate("garage", duration_s=20, puncture=("left", 5, 10, 1.0), radius_right_m=0.32, gyro_scale=1.02,
                       start_s=1600000000)
    assert d.truth_radius_left_m is not None and theirs.radius_left_m is not None
    assert d.truth_radius_left_m[-1] == pytest.approx(0.315 - 1e-3, abs=1e-12)
    np.testing.assert_array_equal(d.truth_radius_left_m, theirs.radius_left_m)
    assert d.vehicle_truth is not None and d.vehicle_truth["radius_right_m"] == 0.32
    assert d.vehicle_truth["gyro_scale"] == 1.02 and int(d.wheel_stamp_ns[0]) == 1_600_000_000 * 10**9


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """Three paper scenarios (60 s, CLI-simulated) and the RAV4 as can_msgs/Frame in an MCAP,
    its config beside it."""
    cli = _need_cli()
    logs = tmp_path_factory.mktemp("faces") / "logs"
    logs.mkdir()
    for seed, scenario in enumerate(("garage", "wide-lot", "commercial"), start=1):
        subprocess.run([str(cli), "simulate", "--scenario", scenario, "--seed", str(seed), "--duration", "60",
                        "--out", str(logs / f"{scenario}.mcap")], check=True, capture_output=True, timeout=120)
    from test_comma2k19_can import CONFIG, SEGMENT, _write_foreign_mcap

    _write_foreign_mcap(logs / "rav4.mcap")
    (logs / "rav4.toml").write_text(
        CONFIG.read_text().replace('bus = "can0"', 'bus = "/can/rx"')
        .replace('dbc = "toyota_2017_pt.dbc"', f'dbc = "{SEGMENT / "toyota_2017_pt.dbc"}"'))
    return logs


def _warning_lines(stderr: str) -> list:
    return [line.removeprefix("warning: ") for line in stderr.splitlines() if line.startswith("warning: ")]


@pytest.mark.parametrize("name", ["garage", "wide-lot", "commercial", "rav4"])
def test_the_cli_and_python_give_the_same_bytes(fleet: pathlib.Path, tmp_path: pathlib.Path, name: str) -> None:
    log = fleet / f"{name}.mcap"
    theirs = tmp_path / "cli.csv"
    proc = subprocess.run([str(_cli()), "run", str(log), "--gnss-outage", f"{OUTAGE[0]:g}:{OUTAGE[1]:g}", "--output-rate",
                           f"{RATE_HZ:g}", "--csv", str(theirs)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    ours, again = tmp_path / "python.csv", tmp_path / "drive.csv"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", wsnav.WsnavWarning)
        r = wsnav.run(log, gnss_outage_s=OUTAGE, output_rate_hz=RATE_HZ, csv=ours)
    # The same estimates, byte for byte: written by the engine, and from the result's arrays.
    assert theirs.read_bytes() == ours.read_bytes()
    r.to_csv(again)
    assert theirs.read_bytes() == again.read_bytes()
    # The same summary and warnings, word for word.
    assert proc.stdout.startswith(r.summary), (proc.stdout, r.summary)
    assert [str(w.message) for w in caught] == _warning_lines(proc.stderr) == r.warnings
    # A drive read from the log runs to the same numbers (its outage END from the log's end).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wsnav.WsnavWarning)
        d = wsnav.run(wsnav.read_mcap(log), gnss_outage_s=OUTAGE, output_rate_hz=RATE_HZ)
    d.to_csv(again)
    assert theirs.read_bytes() == again.read_bytes()
    assert [d[k].metrics for k in d.results] == [r[k].metrics for k in r.results]


def test_the_cli_fleet_and_dask_give_the_same_summary(fleet: pathlib.Path, tmp_path: pathlib.Path) -> None:
    pytest.importorskip("dask.dataframe")
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    proc = subprocess.run([str(_cli()), "run", str(fleet), "--out-dir", str(out), "--gnss-outage",
                           f"{OUTAGE[0]:g}:{OUTAGE[1]:g}", "--output-rate", f"{RATE_HZ:g}"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    run = wsnav.dask.run_logs(str(fleet), gnss_outage_s=OUTAGE, output_rate_hz=RATE_HZ)

    def without_wall(text: str) -> list:
        lines = text.splitlines()
        i = lines[0].split(",").index("wall_s")
        return [",".join(f for j, f in enumerate(line.split(",")) if j != i) for line in lines]

    cli_rows = without_wall((out / "summary.csv").read_text())
    dask_rows = without_wall(run.summary_csv())
    assert len(cli_rows) == 1 + 4 * 1, cli_rows  # the default: the fused filter alone
    assert cli_rows == dask_rows
    assert list(run.summary.columns) == (out / "summary.csv").read_text().splitlines()[0].split(",")
    est = run.estimates.compute()
    for name in ("garage", "rav4"):
        mine = est[(est["log"] == name) & (est["filter"] == "fused")]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", wsnav.WsnavWarning)
            r = wsnav.run(fleet / f"{name}.mcap", gnss_outage_s=OUTAGE, output_rate_hz=RATE_HZ)["fused"]
        np.testing.assert_array_equal(mine.stamp_ns.to_numpy(), r.stamp_ns)
        np.testing.assert_array_equal(mine.lat_deg.to_numpy(), r.lat_deg)
