"""`wsnav-cli run DIR --out-dir OUT`: OUT/summary.parquet and OUT/vehicles.parquet read back by
pyarrow, typed, equal to the CSV beside them (the CLI is the one `cargo build --release` made)."""

from __future__ import annotations

import csv
import pathlib
import subprocess

import pytest

from conftest import _cli


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    cli = _cli()
    if not cli.exists():
        pytest.skip(f"{cli} is not built (cargo build --release --bin wsnav-cli)")
    probe = subprocess.run([str(cli), "run", "--help"], capture_output=True, text=True, timeout=60)
    if "--out-dir" not in probe.stdout:
        pytest.skip(f"{cli} has no fleet run (rebuild it)")
    root = tmp_path_factory.mktemp("fleet")
    logs = root / "logs"
    logs.mkdir()
    for i, vehicle in enumerate(["A", "A", "B"]):
        subprocess.run([str(cli), "simulate", "--scenario", "garage", "--duration", "30", "--seed", str(i + 1),
                        "--out", str(logs / f"d{i}.mcap"), "--vehicle-id", vehicle,
                        "--start", str(1_700_000_000 + 1000 * i)], check=True, capture_output=True, timeout=120)
    (logs / "broken.mcap").write_bytes(b"not an mcap file")
    out = root / "out"
    proc = subprocess.run([str(cli), "run", str(logs), "--out-dir", str(out), "--calibration-dir", str(root / "cal"),
                           "--gnss-outage", "20:-3", "--jobs", "2"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, proc.stderr  # the broken log's code, the others ran
    if not (out / "summary.parquet").exists():
        pytest.skip("the CLI was built without the parquet feature")
    return out


def _csv(path: pathlib.Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_summary_parquet_reads_back_typed(fleet: pathlib.Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    pa = pytest.importorskip("pyarrow")
    table = pq.read_table(fleet / "summary.parquet")
    rows = _csv(fleet / "summary.csv")
    assert table.column_names == list(rows[0].keys())
    assert table.num_rows == len(rows) == 4  # 3 logs x the default (fused) filter, and the broken log's one row
    schema = table.schema
    assert schema.field("log").type == pa.string()
    assert schema.field("start_ns").type == pa.timestamp("ns", tz="UTC")
    assert schema.field("exit_code").type == pa.int64()
    assert schema.field("radius_left_m").type == pa.float64()
    assert schema.field("outage_position_error_m").type == pa.float64()
    meta = pq.read_metadata(fleet / "summary.parquet").metadata
    assert b"wsnav.command" in meta and b"--out-dir" in meta[b"wsnav.command"]
    data = table.to_pylist()
    for got, want in zip(data, rows):
        for name, text in want.items():
            value = got[name]
            if text == "":
                assert value is None, (name, value)
            elif name == "start_ns":
                assert value.timestamp() == pytest.approx(int(text) * 1e-9)
            elif schema.field(name).type == pa.float64():
                assert value == float(text), name  # the CSV's floats round-trip
            elif schema.field(name).type == pa.int64():
                assert value == int(text), name
            else:
                assert value == text, name
    broken = [r for r in data if r["log"] == "broken"]
    assert broken[0]["status"] == "failed" and broken[0]["exit_code"] == 3
    assert "broken.mcap" in broken[0]["error"]


def test_vehicles_parquet(fleet: pathlib.Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(fleet / "vehicles.parquet").to_pylist()
    rows = _csv(fleet / "vehicles.csv")
    assert [(r["vehicle"], r["filter"], r["drives"]) for r in table] == [
        (r["vehicle"], r["filter"], int(r["drives"])) for r in rows
    ]
    a = [r for r in table if r["vehicle"] == "A" and r["filter"] == "fused"][0]
    assert a["drives"] == 2 and (a["first_log"], a["last_log"]) == ("d0", "d1")
    assert abs(a["radius_left_mean_m"] - 0.3150) < 2e-3
