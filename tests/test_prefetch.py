"""``read_mcap(path, prefetch=False)``: the chunks decompressed on the calling thread, not a
thread of their own. The same drive, array for array, and the same errors, as the default."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import wsnav

ROOT = pathlib.Path(__file__).resolve().parent.parent
LOG = ROOT / "tests" / "data" / "ros2_foreign_zstd.mcap"

ARRAYS = [
    "wheel_stamp_ns", "wheel_left", "wheel_right", "fix_stamp_ns", "fix_lat_deg", "fix_lon_deg", "fix_alt_m",
    "velocity_stamp_ns", "velocity_east_mps", "velocity_north_mps", "gyro_stamp_ns", "gyro_yaw_rate_radps",
]


def _same(a: wsnav.Drive, b: wsnav.Drive) -> None:
    for k in ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert a.skipped == b.skipped and a.error == b.error and a.topics == b.topics


def test_inline_reads_the_same_drive_as_the_prefetch_thread() -> None:
    threaded = wsnav.read_mcap(LOG)
    inline = wsnav.read_mcap(LOG, prefetch=False)
    assert len(inline.wheel_stamp_ns) > 100
    _same(threaded, inline)
    a = wsnav.run(threaded, filter="wheelspeed")
    b = wsnav.run(inline, filter="wheelspeed")
    np.testing.assert_array_equal(a.lat_deg, b.lat_deg)


def test_a_damaged_chunk_is_the_same_error_either_way(tmp_path: pathlib.Path) -> None:
    data = bytearray(LOG.read_bytes())
    # Flip bytes in the middle of the data section (inside a chunk); the summary stays intact.
    mid = len(data) // 3
    for i in range(mid, mid + 64):
        data[i] ^= 0xFF
    bad = tmp_path / "damaged.mcap"
    bad.write_bytes(bytes(data))
    results = []
    for prefetch in (True, False):
        with pytest.raises(wsnav.McapError) as e:
            wsnav.read_mcap(bad, prefetch=prefetch)
        results.append((str(e.value), wsnav.read_mcap(bad, strict=False, prefetch=prefetch)))
    (msg_t, d_t), (msg_i, d_i) = results
    assert msg_t == msg_i and "damaged.mcap" in msg_t
    _same(d_t, d_i)
