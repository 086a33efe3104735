"""Issue 10, bugs and silent failures: no argument ignored, no outage without a word, refusals
warned, streaming filters copyable and picklable."""

from __future__ import annotations

import copy
import pickle
import warnings
import zlib

import numpy as np
import pytest

import wsnav


def _truth_reference(d: wsnav.Drive, east_offset_m: float = 0.0) -> dict:
    assert d.truth_stamp_ns is not None and d.truth_east_m is not None
    return {
        "reference_stamp_ns": d.truth_stamp_ns,
        "reference_east_m": d.truth_east_m + east_offset_m,
        "reference_north_m": d.truth_north_m,
        "reference_yaw_rad": d.truth_yaw_rad,
    }


def test_outage_metrics_scores_a_result_against_the_reference_given(garage60: wsnav.Drive) -> None:
    r = wsnav.run(garage60, gnss_outage_s=(30, -5), output_rate_hz=1000)
    own = wsnav.outage_metrics(r)
    # The run scored against truth: the same reference gives the same table.
    same = wsnav.outage_metrics(r, **_truth_reference(garage60))
    for k, v in own.items():
        assert same[k] == pytest.approx(v, rel=1e-6, abs=1e-6), k
    # A reference 10 m east: the arrays are used, not the result's own table.
    shifted = wsnav.outage_metrics(r, **_truth_reference(garage60, 10.0))
    # (|e + 10 m| is within |e| of 10 m, whichever way the run's own error e points.)
    assert shifted["position_error_m"] == pytest.approx(10.0, abs=own["position_error_m"] + 0.01)
    assert shifted["position_error_m"] > 10.0 - own["position_error_m"] - 0.01 > own["position_error_m"] + 8.0
    assert shifted["heading_error_rad"] == pytest.approx(own["heading_error_rad"])
    # A shorter window by outage_ns: the duration follows it.
    start, end = r.outage_ns or (0, 0)
    half = wsnav.outage_metrics(r, **_truth_reference(garage60), outage_ns=(start, start + (end - start) // 2))
    assert half["duration_s"] == pytest.approx(own["duration_s"] / 2, abs=0.01)


def test_outage_metrics_refuses_arguments_it_would_ignore(garage60: wsnav.Drive) -> None:
    r = wsnav.run(garage60, gnss_outage_s=(30, -5))
    with pytest.raises(TypeError, match="stamp_ns given with a result"):
        wsnav.outage_metrics(r, stamp_ns=r.stamp_ns)
    with pytest.raises(TypeError, match="outage_ns with a result needs reference"):
        wsnav.outage_metrics(r, outage_ns=r.outage_ns)
    with pytest.raises(TypeError, match="must be a wsnav.Result"):
        wsnav.outage_metrics(garage60)  # type: ignore[arg-type]
    # Part of a reference is not a reference.
    with pytest.raises(wsnav.InputError, match="reference_north_m is required"):
        wsnav.outage_metrics(r, reference_stamp_ns=garage60.truth_stamp_ns, reference_east_m=garage60.truth_east_m)
    # A result without an outage scores against a reference only with outage_ns.
    plain = wsnav.run(garage60)
    with pytest.raises(wsnav.InputError, match="no outage"):
        wsnav.outage_metrics(plain, **_truth_reference(garage60))
    assert wsnav.outage_metrics(plain, **_truth_reference(garage60), outage_ns=r.outage_ns)["duration_s"] > 20


@pytest.mark.parametrize("window", [(100, 200), (-10, -5), (0, -30), (25, -1)])
def test_an_outage_outside_the_drive_names_its_span(short_drive: wsnav.Drive, window: tuple) -> None:
    with pytest.raises(wsnav.InputError, match=r"spans 0\.\.20\.0 s"):
        wsnav.run(short_drive, gnss_outage_s=window)


def test_refused_measurements_warn_with_count_and_first_stamp(short_drive: wsnav.Drive) -> None:
    d = copy.deepcopy(short_drive)
    d.fix_lat_deg = d.fix_lat_deg.copy()
    d.fix_lat_deg[[5, 9, 30]] = np.nan
    d.gyro_yaw_rate_radps = d.gyro_yaw_rate_radps.copy()
    d.gyro_yaw_rate_radps[100] = np.inf
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = wsnav.run(d, filter="gyro")
    messages = [str(w.message) for w in caught if issubclass(w.category, wsnav.WsnavWarning)]
    fix = [m for m in messages if "gnss_fix measurements refused" in m]
    gyro = [m for m in messages if "gyro measurements refused" in m]
    # The CLI's warning lines, word for word: the stream, the index, seconds from the first stamp.
    t0 = min(int(s[0]) for s in (d.wheel_stamp_ns, d.fix_stamp_ns, d.gyro_stamp_ns))
    at = lambda stamp: f"{(int(stamp) - t0) * 1e-9:.3f} s"  # noqa: E731
    assert len(fix) == 1 and fix[0].startswith("gyro: 3 gnss_fix") and f"first fix message 5 at {at(d.fix_stamp_ns[5])}" in fix[0], messages
    assert len(gyro) == 1 and "1 gyro" in gyro[0] and f"first gyro message 100 at {at(d.gyro_stamp_ns[100])}" in gyro[0], messages
    assert r.stats["refused"] == 4


def _feed(f, d: wsnav.Drive, until_ns: int, since_ns: int = -1) -> None:
    """Push a drive's measurements with since_ns < stamp <= until_ns, in stamp order."""
    events = []
    for i, t in enumerate(d.wheel_stamp_ns):
        events.append((int(t), 0, "w", i))
    for i, t in enumerate(d.gyro_stamp_ns):
        events.append((int(t), 1, "g", i))
    for i, t in enumerate(d.fix_stamp_ns):
        events.append((int(t), 2, "f", i))
    for i, t in enumerate(d.velocity_stamp_ns):
        events.append((int(t), 3, "v", i))
    for t, _, kind, i in sorted(events):
        if not since_ns < t <= until_ns:
            continue
        if kind == "w":
            f.push_wheels(t, left_rad=float(d.wheel_left[i]), right_rad=float(d.wheel_right[i]))
        elif kind == "g":
            f.push_gyro(t, yaw_rate_radps=float(d.gyro_yaw_rate_radps[i]))
        elif kind == "f":
            f.push_gnss_fix(t, lat_deg=float(d.fix_lat_deg[i]), lon_deg=float(d.fix_lon_deg[i]), alt_m=float(d.fix_alt_m[i]))
        else:
            f.push_gnss_velocity(t, east_mps=float(d.velocity_east_mps[i]), north_mps=float(d.velocity_north_mps[i]))


@pytest.mark.parametrize("cls", [wsnav.FusedFilter, wsnav.WheelspeedFilter, wsnav.GyroFilter, wsnav.WheelspeedEquivalentFilter, wsnav.GyroEquivalentFilter])
def test_streaming_filters_copy_and_pickle_exactly(short_drive: wsnav.Drive, cls) -> None:
    d = short_drive
    t0 = int(d.wheel_stamp_ns[0])
    mid, end = t0 + 8_000_000_000, t0 + 12_000_000_000
    f = cls(config={"vehicle": {"track_m": 1.55}})
    _feed(f, d, mid)
    assert f.state is not None
    snapshot_state = f.state.copy()
    deep, shallow = copy.deepcopy(f), copy.copy(f)
    pickled = pickle.loads(pickle.dumps(f))
    every_protocol = [pickle.loads(pickle.dumps(f, protocol=p)) for p in range(pickle.HIGHEST_PROTOCOL + 1)]
    for g in (deep, shallow, pickled, *every_protocol):
        assert type(g) is cls and g is not f
        assert np.array_equal(g.state, snapshot_state) and np.array_equal(g.covariance, f.covariance)
        assert g.stats == f.stats and g.measurement_count == f.measurement_count
    # "What if": the original goes on with GNSS, the copies without; the copies stay independent.
    _feed(f, d, end, mid)
    assert not np.array_equal(f.state, snapshot_state)
    assert np.array_equal(deep.state, snapshot_state)
    # The same measurements into a copy and into an unpickled filter: the same bits as the original.
    _feed(deep, d, end, mid)
    _feed(pickled, d, end, mid)
    assert np.array_equal(deep.state, f.state) and np.array_equal(pickled.state, f.state)
    assert np.array_equal(pickled.covariance, f.covariance)
    # The configuration travels with the pickle.
    assert pickle.loads(pickle.dumps(cls(config={"vehicle": {"track_m": 1.55}}))).name == f.name
    # A pickle is the filter's snapshot: a few KiB however long the stream (not a replay log).
    short = len(pickle.dumps(f))
    _feed(f, d, t0 + 30_000_000_000, end)
    assert f.measurement_count > 20_000
    assert len(pickle.dumps(f)) <= 8 * 1024 + 512 and abs(len(pickle.dumps(f)) - short) < 2048


def test_a_pickle_of_an_older_format_is_refused_naming_its_version(short_drive: wsnav.Drive) -> None:
    # Snapshot format version 13 keeps an f32 filter's wheel health in f32 (an f64 filter's body is
    # version 12's); version 12 keeps the learners in the filter's scalar; version 11 adds the yaw
    # noise's path into position within a covariance batch to version 10, which keeps an f32
    # filter's cumulative angles in f32 (an f64 filter's body is version 9's); version 9 adds the
    # fused filter's weight of the gyro's turn to version 8, which keeps the wheel history without
    # the latency scan in one ring and the ENU frame's rotation as four sines and cosines, version 7
    # a coarse ring and the whole rotation; version 7 keeps a warm start's calibration and the
    # initialisation's fixes in the EKF's place and the latest wheel sample once, version 6 in
    # fields of their own; version 6 keeps the wheel history's stamps as offsets, version 5 as i64;
    # version 5 keeps a warm start's calibration and the gyro-bias walk in another form than version
    # 4, which keeps the wheel history's angles in the filter's scalar and the wheel steps summed
    # since the last time update, version 3 neither, versions 1 and 2 a pending batch of wheel steps
    # by its rows: those are refused, naming the version, never misread.
    # Version 1 is version 2's form without bytes 7 and 8 (scalar, feature set); the CRC-32
    # (zlib's) is over the rest.
    d = short_drive
    t0 = int(d.wheel_stamp_ns[0])
    f = wsnav.FusedFilter()
    _feed(f, d, t0 + 8_000_000_000)
    config, v13, count = f.__getstate__()
    assert v13[:5] == b"WSNS\x0d" and v13[7] == 0  # version 13, f64
    older = [bytes(v13[:4]) + bytes([v]) + bytes(v13[5:-4]) for v in (12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2)]
    older.append(bytes(v13[:4]) + b"\x01" + bytes(v13[5:7]) + bytes(v13[9:-4]))
    for old in older:
        g = wsnav.FusedFilter()
        with pytest.raises(wsnav.InputError, match="older snapshot format version"):
            g.__setstate__((config, old + zlib.crc32(old).to_bytes(4, "little"), count))
    with pytest.raises(wsnav.InputError, match="version"):
        wsnav.FusedFilter().__setstate__((config, bytes(v13[:4]) + b"\x0e" + bytes(v13[5:]), count))


def test_pickled_filter_keeps_refusals_and_rejects_garbage() -> None:
    f = wsnav.GyroFilter()
    f.push_wheels(0, left_rad=0.0, right_rad=0.0)
    with pytest.raises(wsnav.InputError):
        f.push_gyro(10, yaw_rate_radps=float("nan"))
    g = pickle.loads(pickle.dumps(f))
    assert g.stats == f.stats and g.measurement_count == 2
    bad = wsnav.GyroFilter()
    state = f.__getstate__()
    with pytest.raises(wsnav.InputError, match="not a wsnav snapshot"):
        bad.__setstate__((state[0], b"\x00" * 7, 2))
    damaged = bytearray(state[1])
    damaged[len(damaged) // 2] ^= 1
    with pytest.raises(wsnav.InputError, match="damaged"):
        bad.__setstate__((state[0], bytes(damaged), 2))
    with pytest.raises(wsnav.InputError, match="another configuration"):
        bad.__setstate__(({"vehicle": {"track_m": 1.7}}, state[1], 2))
    with pytest.raises(wsnav.InputError, match="snapshot of the gyro filter, not of the wheelspeed filter"):
        wsnav.WheelspeedFilter().__setstate__(state)
    with pytest.raises(wsnav.InputError, match="config dict, snapshot bytes, count"):
        bad.__setstate__((1, 2))  # type: ignore[arg-type]
    with pytest.raises(wsnav.ConfigError):
        bad.__setstate__(({"vehicle": {"track": 1.0}}, state[1], 2))
