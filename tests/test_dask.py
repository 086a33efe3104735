"""wsnav.dask on a real ``distributed.LocalCluster(n_workers=2, processes=True)``: one partition
per log, the same numbers as ``wsnav.run`` (and as the CLI, when it is built), a failing log as
a row; and the module imports without Dask."""

from __future__ import annotations

import pathlib
import subprocess
import sys

import numpy as np
import pytest

import wsnav
import wsnav.dask

from conftest import ROOT, _cli


def test_imports_without_dask_and_says_what_to_install() -> None:
    script = (
        "import sys; sys.modules['dask'] = None; sys.modules['distributed'] = None\n"
        "import wsnav.dask\n"
        "try:\n"
        "    wsnav.dask.run_logs(['x.mcap'])\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert 'pip install "wsnav[dask]"' in r.stdout


distributed = pytest.importorskip("distributed")
pytest.importorskip("dask.dataframe")
pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> list:
    root = tmp_path_factory.mktemp("dask-logs")
    paths = []
    for seed in (1, 2, 3):
        path = root / f"drive{seed}.mcap"
        _simulate_cli(seed, path)
        paths.append(path)
    broken = root / "broken.mcap"
    broken.write_bytes(b"not an mcap file")
    return paths + [broken]


def _simulate_cli(seed: int, path: pathlib.Path) -> None:
    cli = _cli()
    if not cli.exists():
        pytest.skip(f"{cli} is not built (cargo build --release --bin wsnav-cli): it writes the test logs")
    subprocess.run([str(cli), "simulate", "--scenario", "garage", "--seed", str(seed), "--duration", "30",
                    "--out", str(path)], check=True, capture_output=True, timeout=120)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_run_logs_on_a_local_cluster(logs: list, client) -> None:
    fleet = wsnav.dask.run_logs(logs, client=client, filter="both", gnss_outage_s=(20, -3))
    est = fleet.estimates
    assert est.npartitions == len(logs)
    assert list(est.columns) == ["log", "filter", *wsnav.dask.ESTIMATE_COLUMNS]
    s = fleet.summary
    assert list(s.columns) == list(wsnav.dask.summary_columns(outage=True))
    assert len(s) == 3 * 2 + 1
    broken = s[s.log == "broken"].iloc[0]
    assert broken.status == "failed" and "broken.mcap" in broken.error
    ok = s[s.status == "ok"]
    assert (ok.fixes_used > 100).all() and (ok.radius_left_sigma_m > 0).all()
    assert ok.outage_position_error_m.notna().all()
    assert ok[ok["filter"] == "gyro"].gyro_scale_sigma.notna().all()
    # One partition per log, in the order of the paths; the broken log's is empty.
    sizes = [len(est.get_partition(i).compute()) for i in range(est.npartitions)]
    assert sizes[-1] == 0 and all(n > 0 for n in sizes[:-1])
    first = est.get_partition(0).compute()
    assert set(first["log"]) == {"drive1"} and set(first["filter"]) == {"wheelspeed", "gyro"}
    # The same numbers as wsnav.run on the log, here.
    drive = wsnav.read_mcap(str(logs[0]))
    for name in ("wheelspeed", "gyro"):
        with _no_fail():
            r = wsnav.run(drive, filter=name, gnss_outage_s=(20, -3))
        mine = first[first["filter"] == name]
        np.testing.assert_array_equal(mine.stamp_ns.to_numpy(), r.stamp_ns)
        np.testing.assert_allclose(mine.lat_deg.to_numpy(), r.lat_deg, rtol=0, atol=1e-9)
        np.testing.assert_allclose(mine.lon_deg.to_numpy(), r.lon_deg, rtol=0, atol=1e-9)
        row = s[(s.log == "drive1") & (s["filter"] == name)].iloc[0]
        assert row.radius_left_m == r.calibration["final"]["radius_left_m"]
    # A computation on the cluster over all partitions.
    per_log = est.groupby("log").speed_mps.count().compute()
    assert per_log.to_dict() == {f"drive{i}": sizes[i - 1] for i in (1, 2, 3)}


def test_the_same_numbers_as_the_cli(logs: list, client, tmp_path: pathlib.Path) -> None:
    cli = _cli()
    if not cli.exists():
        pytest.skip(f"{cli} is not built")
    out = tmp_path / "est.csv"
    subprocess.run([str(cli), "run", str(logs[1]), "--filter", "wheelspeed", "--csv", str(out)], check=True,
                   capture_output=True, timeout=120)
    cli_est = pd.read_csv(out)
    fleet = wsnav.dask.run_logs([logs[1]], client=client, filter="wheelspeed")
    mine = fleet.estimates.compute()
    np.testing.assert_array_equal(mine.stamp_ns.to_numpy(), cli_est.stamp_ns.to_numpy())
    np.testing.assert_allclose(mine.lat_deg.to_numpy(), cli_est.lat_deg.to_numpy(), rtol=0, atol=1e-9)
    np.testing.assert_allclose(mine.lon_deg.to_numpy(), cli_est.lon_deg.to_numpy(), rtol=0, atol=1e-9)


def test_without_a_client_on_local_threads(logs: list) -> None:
    fleet = wsnav.dask.run_logs(logs[:2], filter="wheelspeed")
    assert fleet.estimates.npartitions == 2
    assert list(fleet.summary.status) == ["ok", "ok"]


class _no_fail:
    """Warnings of a run are not failures here (pytest's filterwarnings = error)."""

    def __enter__(self) -> None:
        import warnings

        self._cm = warnings.catch_warnings()
        self._cm.__enter__()
        warnings.simplefilter("ignore", wsnav.WsnavWarning)

    def __exit__(self, *exc: object) -> None:
        self._cm.__exit__(*exc)


def _without_imu(src: pathlib.Path, dst: pathlib.Path) -> None:
    """A copy of an MCAP log without its Imu channel (schemas, channels, messages copied)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        w = Writer(out)
        w.start(profile="ros2", library="test")
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if schema is not None and schema.name == "sensor_msgs/msg/Imu":
                continue
            if channel.id not in channels:
                if schema.id not in schemas:
                    schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, schemas[schema.id])
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()


def test_a_log_without_a_gyro_runs_the_wheels_by_default_and_fails_whole_for_both(tmp_path: pathlib.Path) -> None:
    """As the CLI: the default runs the fused filter, which without a gyro is the wheel-speed
    filter with the effective track (and says so); "both" is refused before any filter runs (the
    CLI's "no IMU channel, needed by gyro"), with the CLI's exit code."""
    from wsnav.dask import run_log

    pytest.importorskip("mcap")
    path = tmp_path / "wheels.mcap"
    _without_imu(ROOT / "tests" / "data" / "ros2_foreign_zstd.mcap", path)
    estimates, rows = run_log(path)
    assert [r["filter"] for r in rows] == ["fused"] and rows[0]["status"] == "ok" and len(estimates) > 0
    assert rows[0]["warnings"] >= 1, rows[0]  # the count; the CLI's warning line says "fused is the wheel-speed filter..."
    estimates, rows = run_log(path, filter="both")
    assert len(rows) == 1 and rows[0]["status"] == "failed" and len(estimates) == 0
    assert "needed by gyro" in rows[0]["error"] and rows[0]["exit_code"] == 1, rows[0]


def test_one_thread_is_the_threads_bit_for_bit(logs: list, tmp_path: pathlib.Path) -> None:
    """run_log's default (threads=False, prefetch=False: all on the calling thread) against the
    reader and filters on threads of their own, and the chunk thread: the same frames, exactly,
    and the same rows but the wall time; a log cut in half (a fatal read error) too."""
    cut = tmp_path / "cut.mcap"
    data = logs[0].read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    for path in (logs[0], cut, logs[-1]):
        runs = [wsnav.dask.run_log(path, filter="all", gnss_outage_s=(10, -3), threads=t, prefetch=p)
                for t, p in ((False, False), (True, False), (True, True))]
        (one, rows), others = runs[0], runs[1:]
        if path != logs[-1]:
            assert len(one) > 100, path
        for est, their_rows in others:
            pd.testing.assert_frame_equal(one, est, check_exact=True)
            assert len(rows) == len(their_rows), path
            for mine, theirs in zip(rows, their_rows):
                mine, theirs = dict(mine), dict(theirs)
                assert mine.pop("wall_s") >= 0 and theirs.pop("wall_s") >= 0
                mine.pop("_csv"), theirs.pop("_csv")
                assert mine == theirs or all(
                    a == b or (a != a and b != b) for a, b in zip(mine.values(), theirs.values())), path
