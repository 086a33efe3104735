"""Hostile input through the Python face (docs/hostile-input.md): damaged MCAP files, non-finite
and implausible arrays, arbitrary values pushed into the streaming filters. Every case raises a
documented ``wsnav`` exception or is handled (gated, refused and counted); nothing crashes the
interpreter (the random cases run in a child interpreter to prove it)."""

from __future__ import annotations

import math
import pathlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import wsnav

from conftest import DATA

FOREIGN = DATA / "ros2_foreign_zstd.mcap"


# ---- damaged files ----


@pytest.mark.parametrize("frac", [0.0, 0.001, 0.05, 0.2, 0.5, 0.8, 0.95, 0.999])
def test_truncated_anywhere_raises_mcap_error_or_keeps_a_prefix(tmp_path: pathlib.Path, frac: float) -> None:
    whole = FOREIGN.read_bytes()
    full = wsnav.read_mcap(FOREIGN)
    cut = tmp_path / f"cut-{frac}.mcap"
    cut.write_bytes(whole[: int(len(whole) * frac)])
    with pytest.raises(wsnav.McapError, match=f"cut-{frac}.mcap"):
        wsnav.read_mcap(cut)
    try:
        d = wsnav.read_mcap(cut, strict=False)
    except wsnav.McapError as e:  # nothing readable at all: not MCAP / no channels
        assert f"cut-{frac}.mcap" in str(e)
        return
    assert d.error is not None and f"cut-{frac}.mcap" in d.error
    n = len(d.wheel_stamp_ns)
    assert n <= len(full.wheel_stamp_ns)
    np.testing.assert_array_equal(d.wheel_stamp_ns, full.wheel_stamp_ns[:n])
    np.testing.assert_array_equal(d.wheel_left, full.wheel_left[:n])


def _corrupt_copy(tmp_path: pathlib.Path) -> pathlib.Path:
    whole = bytearray(FOREIGN.read_bytes())
    mid = len(whole) // 2
    for i in range(mid, mid + 32):
        whole[i] ^= 0x5A
    bad = tmp_path / "bad-chunk.mcap"
    bad.write_bytes(bytes(whole))
    return bad


def test_corrupt_chunk_raises_or_loses_nothing_silently(tmp_path: pathlib.Path) -> None:
    """32 bytes scrambled in the middle of the zstd chunk: an McapError naming the file, or every
    message that is missing is listed in ``skipped`` (never silently different data)."""
    bad = _corrupt_copy(tmp_path)
    full = wsnav.read_mcap(FOREIGN)
    try:
        d = wsnav.read_mcap(bad)
    except wsnav.McapError as e:
        assert "bad-chunk.mcap" in str(e)
        d = wsnav.read_mcap(bad, strict=False)
        assert len(d.wheel_stamp_ns) <= len(full.wheel_stamp_ns)
        return
    lost = len(full.wheel_stamp_ns) - len(d.wheel_stamp_ns)
    assert lost >= 0 and len(d.skipped) - len(full.skipped) >= lost, (lost, d.skipped)
    kept = np.isin(full.wheel_stamp_ns, d.wheel_stamp_ns)
    np.testing.assert_array_equal(d.wheel_left, full.wheel_left[kept])


def test_corrupt_chunk_is_a_file_error(tmp_path: pathlib.Path) -> None:
    with pytest.raises(wsnav.McapError, match="bad-chunk.mcap"):
        wsnav.read_mcap(_corrupt_copy(tmp_path))


@pytest.mark.parametrize(
    ("name", "data"),
    [
        ("empty.mcap", b""),
        ("garbage.mcap", bytes(range(256)) * 4),
        ("text.mcap", b"stamp,left,right\n1,2,3\n"),
        ("png.mcap", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR"),
        ("magic-prefix.mcap", b"\x89MCAP0\r"),
    ],
)
def test_not_mcap_raises_mcap_error_naming_the_file(tmp_path: pathlib.Path, name: str, data: bytes) -> None:
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(wsnav.McapError, match=name.replace(".", r"\.")):
        wsnav.read_mcap(p)
    with pytest.raises(wsnav.McapError):
        wsnav.read_mcap(p, strict=False)


def test_a_directory_is_an_os_error(tmp_path: pathlib.Path) -> None:
    with pytest.raises(IsADirectoryError):
        wsnav.read_mcap(tmp_path)


def test_skipped_messages_are_listed_with_topic_and_index() -> None:
    d = wsnav.read_mcap(FOREIGN)
    # The fixture holds one NavSatFix without a fix.
    assert any("/gps/fix message" in s and "no fix" in s for s in d.skipped), d.skipped


def test_random_damage_never_crashes_the_interpreter(tmp_path: pathlib.Path) -> None:
    """400 random byte flips, truncations, duplications and length fields set huge, read in a
    child interpreter: it must exit normally (every failure a McapError)."""
    script = textwrap.dedent(
        f"""
        import pathlib, random, struct, wsnav
        whole = pathlib.Path({str(FOREIGN)!r}).read_bytes()
        rng = random.Random(5)
        out = pathlib.Path({str(tmp_path)!r}) / "m.mcap"
        counts = {{"ok": 0, "error": 0}}
        for case in range(400):
            b = bytearray(whole)
            for _ in range(rng.randint(1, 4)):
                k = rng.randrange(4)
                if k == 0 and b:
                    b[rng.randrange(len(b))] ^= rng.randint(1, 255)
                elif k == 1:
                    del b[rng.randrange(len(b) + 1):]
                elif k == 2 and len(b) > 16:
                    i = rng.randrange(len(b) - 8)
                    b[i:i] = b[i:i + rng.randint(1, 64)]
                elif len(b) > 16:
                    i = rng.randrange(8, len(b) - 8)
                    b[i:i + 8] = struct.pack("<Q", rng.choice([2**64 - 1, 2**40, 2**32, 2**31]))
            out.write_bytes(bytes(b))
            for strict in (True, False):
                try:
                    wsnav.read_mcap(out, strict=strict)
                    counts["ok"] += 1
                except wsnav.McapError:
                    counts["error"] += 1
        print(counts)
        """
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "error" in r.stdout


# ---- arrays ----

T = np.arange(200, dtype=np.int64) * 10_000_000


def _drive(**kw):
    d = wsnav.simulate("garage", seed=2, duration_s=20)
    args = dict(
        wheel_stamp_ns=d.wheel_stamp_ns, wheel_left=d.wheel_left, wheel_right=d.wheel_right,
        fix_stamp_ns=d.fix_stamp_ns, fix_lat_deg=d.fix_lat_deg, fix_lon_deg=d.fix_lon_deg, fix_alt_m=d.fix_alt_m,
        velocity_stamp_ns=d.velocity_stamp_ns, velocity_east_mps=d.velocity_east_mps,
        velocity_north_mps=d.velocity_north_mps,
        gyro_stamp_ns=d.gyro_stamp_ns, gyro_yaw_rate_radps=d.gyro_yaw_rate_radps,
        config=d.config,
    )
    args.update(kw)
    return d, args


@pytest.mark.parametrize(
    "field",
    ["wheel_left", "wheel_right", "fix_lat_deg", "fix_lon_deg", "fix_alt_m", "velocity_east_mps",
     "velocity_north_mps", "gyro_yaw_rate_radps"],
)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_values_in_every_array_raise_input_error_naming_it(field: str, bad: float) -> None:
    if field == "fix_alt_m" and math.isnan(bad):
        pytest.skip("a NaN altitude is a fix without altitude: test_fixes_without_altitude_are_used")
    d, args = _drive()
    a = np.array(args[field], dtype=float)
    a[len(a) // 2] = bad
    args[field] = a
    with pytest.raises(wsnav.InputError, match=field):
        wsnav.Drive.from_arrays(**args)


@pytest.mark.parametrize("field", ["wheel_stamp_ns", "fix_stamp_ns", "velocity_stamp_ns", "gyro_stamp_ns"])
def test_time_going_backwards_raises_input_error(field: str) -> None:
    d, args = _drive()
    t = np.array(args[field])
    t[len(t) // 2] = t[len(t) // 2 - 5]
    t[len(t) // 2 + 1] = t[0] - 1
    args[field] = t
    with pytest.raises(wsnav.InputError, match=field):
        wsnav.Drive.from_arrays(**args)


def test_duplicate_stamps_gaps_and_clock_jumps_run() -> None:
    d, args = _drive()
    w = np.array(args["wheel_stamp_ns"])
    minute, year = 60_000_000_000, 365 * 86_400_000_000_000
    for name, shift in [("gap", 3 * minute), ("clock jump", 3 * year)]:
        a = dict(args)
        for k in ("wheel_stamp_ns", "fix_stamp_ns", "velocity_stamp_ns", "gyro_stamp_ns"):
            t = np.array(args[k])
            t[t > w[len(w) // 2]] += shift
            a[k] = t
        r = wsnav.run(wsnav.Drive.from_arrays(**a), filter="gyro")
        assert len(r) > 100, name
        assert np.isfinite(r.east_m).all() and np.isfinite(r.north_m).all(), name
    # Duplicate fix stamps: ignored and counted, not an error.
    a = dict(args)
    f = np.array(args["fix_stamp_ns"])
    f[50] = f[49]
    a["fix_stamp_ns"] = f
    r = wsnav.run(wsnav.Drive.from_arrays(**a))
    assert r.stats["gnss_duplicates"] >= 1


def test_gnss_jumps_are_gated() -> None:
    d, args = _drive()
    lat = np.array(args["fix_lat_deg"], dtype=float)
    t = (np.array(args["fix_stamp_ns"]) - args["fix_stamp_ns"][0]) * 1e-9
    jump = (t > 12) & (t < 15)
    lat[jump] += 50.0 / 6_378_137.0 * 180 / math.pi  # 50 m north
    args["fix_lat_deg"] = lat
    for name in ("wheelspeed", "gyro"):
        r = wsnav.run(wsnav.Drive.from_arrays(**args), filter=name)
        assert r.stats["fixes_gated"] >= jump.sum() - 2, (name, r.stats)
        assert np.isfinite(r.east_m).all()


def test_negative_or_zero_sigma_falls_back_to_the_configured_sigma() -> None:
    d, args = _drive()
    n = len(args["fix_stamp_ns"])
    runs = []
    for sigma in (np.full(n, np.nan), np.full(n, -1.0), np.zeros(n)):
        a = dict(args, fix_sigma_east_m=sigma, fix_sigma_north_m=sigma)
        runs.append(wsnav.run(wsnav.Drive.from_arrays(**a), filter="gyro"))
    np.testing.assert_array_equal(runs[0].east_m, runs[1].east_m)
    np.testing.assert_array_equal(runs[0].east_m, runs[2].east_m)


def test_stalled_wrapped_wheels_and_a_stuck_gyro_are_handled() -> None:
    d, args = _drive()
    left = np.array(args["wheel_left"], dtype=float)
    left[8000:12000] = left[8000]  # stalled counter
    gyro = np.array(args["gyro_yaw_rate_radps"], dtype=float)
    gyro[400:800] = 0.3  # stuck
    a = dict(args, wheel_left=left, gyro_yaw_rate_radps=gyro)
    for name in ("wheelspeed", "gyro"):
        with pytest.warns(wsnav.WsnavWarning) as caught:
            r = wsnav.run(wsnav.Drive.from_arrays(**a), filter=name)
        assert np.isfinite(r.east_m).all() and len(r) > 100
        messages = [str(w.message) for w in caught]
        assert any("a wheel sensor stuck" in m for m in messages), messages
        assert r.stats["wheel_stuck"] >= 1
    wrapped = np.array(args["wheel_left"], dtype=float)
    wrapped[10000:] -= 65536 * 2 * math.pi / 100  # a 16-bit tick counter wrapping
    with pytest.warns(wsnav.WsnavWarning, match="1 wheels measurements refused"):
        r = wsnav.run(wsnav.Drive.from_arrays(**dict(args, wheel_left=wrapped)))
    assert r.stats["refused"] >= 1 and np.isfinite(r.east_m).all()


# ---- streaming filters ----


@pytest.mark.parametrize("cls", [wsnav.WheelspeedFilter, wsnav.GyroFilter, wsnav.WheelspeedEquivalentFilter, wsnav.GyroEquivalentFilter])
def test_streaming_filters_take_arbitrary_values_without_crashing(cls) -> None:
    rng = np.random.default_rng(7)
    specials = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 0.0, -0.0, 1e300]
    f = cls()
    t = 1_000_000_000
    left = right = 0.0
    numerical = 0
    for i in range(3000):
        t += int(rng.integers(-5_000_000, 20_000_000)) if rng.random() > 0.01 else int(rng.integers(-2**62, 2**62))
        t = max(-(2**63), min(2**63 - 1, t))
        v = lambda scale: float(rng.choice(specials)) if rng.random() < 0.1 else float(rng.normal(0, scale))  # noqa: E731
        k = i % 5
        try:
            if k in (0, 1):
                left += abs(v(0.3))
                right += abs(v(0.3))
                f.push_wheels(t, left_rad=left, right_rad=right)
            elif k == 2:
                f.push_gyro(t, yaw_rate_radps=v(0.2))
            elif k == 3:
                f.push_gnss_fix(t, lat_deg=37.4 + v(1e-4), lon_deg=-122.1 + v(1e-4), alt_m=v(10))
            else:
                f.push_gnss_velocity(t, east_mps=v(10), north_mps=v(10), sigma_mps=abs(v(0.1)))
        except wsnav.InputError:
            pass  # refused: the state is unchanged
        except wsnav.NumericalError:
            numerical += 1  # e.g. an altitude of 1e308: the geodetic conversion overflows
        if f.covariance is not None:
            assert np.isfinite(f.covariance).all(), i
    assert numerical < 300
    for bad_stamp in (2**63, -(2**63) - 1, 2**70):
        with pytest.raises((OverflowError, TypeError, wsnav.InputError)):
            f.push_gyro(bad_stamp, yaw_rate_radps=0.0)
