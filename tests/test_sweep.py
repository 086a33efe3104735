"""``wsnav.sweep``: software outages slid across a drive or a log, scored, with a verdict; the
CLI's ``wsnav-cli sweep`` in Python (the same table, byte for byte, on the same log)."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np
import pytest

import wsnav

from test_faces import _need_cli


def test_a_drive_with_truth_is_scored_against_it(garage60: wsnav.Drive) -> None:
    s = wsnav.sweep(garage60, outage_s=(10, 20), step_s=10, warmup_s=20)
    assert s.reference == "truth" and s.filter in wsnav.FILTERS
    assert [l["length_s"] for l in s.stats] == [10.0, 20.0]
    assert [l["outages"] for l in s.stats] == [3, 2]
    assert s.verdict is not None and s.verdict.startswith(f"use {s.filter}: ")
    assert "against the truth file" in s.verdict
    f = s.stats[0]["filters"][0]
    assert f["filter"] == "fused"
    end = f["end_pct"]
    assert 0 <= end["p50"] <= end["p80"] <= end["max"] < 5, end
    df = s.to_pandas()
    assert len(df) == 5 * 3 and set(df["filter"]) == {"fused", "wheelspeed", "gyro"}
    assert np.isfinite(df["end_pct"]).all() and (df["growth_m_10s"].isna() == (df["length_s"] == 10)).all()
    assert "SweepResult('drive'" in repr(s) and str(s) == s.table


def test_the_table_is_the_clis_on_the_same_log(tmp_path: pathlib.Path) -> None:
    cli = _need_cli()
    log = tmp_path / "drive.mcap"
    subprocess.run([str(cli), "simulate", "--scenario", "garage", "--duration", "90", "--seed", "4", "--out", str(log)], check=True, capture_output=True)
    out = subprocess.run([str(cli), "sweep", str(log), "--outage", "10,30", "--step", "15"], check=True, capture_output=True, text=True).stdout
    s = wsnav.sweep(log, outage_s=(10, 30), step_s=15)
    assert s.reference == "withheld_gnss"
    assert s.table == out


def test_bad_sweeps_are_input_errors(garage60: wsnav.Drive) -> None:
    with pytest.raises(wsnav.InputError, match="--outage lengths must be positive"):
        wsnav.sweep(garage60, outage_s=(-5,))
    with pytest.raises(wsnav.InputError, match="unknown filter|filter must be one of"):
        wsnav.sweep(garage60, filter="kalman")
    s = wsnav.sweep(garage60, outage_s=(100,))
    assert s.verdict is None and s.json["too_long_s"] == [100.0] and s.outages == []
