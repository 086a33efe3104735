"""Issue 20 through Python, as an analyst tries it: arrays in the wrong unit handed to
``Drive.from_arrays`` are caught by the configuration check (a ``ConfigError`` naming the
argument and the value the data imply) instead of ending far off with a warning-free result,
the same arrays in the right units say nothing, and the tyre monitor says when it never left
its learning phase (``result.tyre_monitor``, a ``WsnavWarning``)."""

from __future__ import annotations

import warnings
from typing import Any, Dict

import numpy as np
import pytest

import wsnav

# The town drive starts from rest: the filters start at its first GNSS course, 5.4 s in, which
# the run says (a true warning, not about the configuration).
FROM_REST = "no estimates for the first 5.4 s"
pytestmark = pytest.mark.filterwarnings(f"ignore:.*{FROM_REST}:wsnav.WsnavWarning")


@pytest.fixture(scope="module")
def town() -> wsnav.Drive:
    """Turns of up to 0.3 rad/s (17 rad/s in deg/s, within the filters' 20 rad/s)."""
    return wsnav.simulate("town", seed=7, duration_s=120)


def arrays(d: wsnav.Drive, **changes: Any) -> Dict[str, Any]:
    """The drive's streams as `from_arrays` takes them, with `changes`."""
    a: Dict[str, Any] = dict(
        wheel_stamp_ns=d.wheel_stamp_ns,
        wheel_left=d.wheel_left,
        wheel_right=d.wheel_right,
        wheel_kind=d.wheel_kind,
        fix_stamp_ns=d.fix_stamp_ns,
        fix_lat_deg=d.fix_lat_deg,
        fix_lon_deg=d.fix_lon_deg,
        fix_alt_m=d.fix_alt_m,
        velocity_stamp_ns=d.velocity_stamp_ns,
        velocity_east_mps=d.velocity_east_mps,
        velocity_north_mps=d.velocity_north_mps,
        gyro_stamp_ns=d.gyro_stamp_ns,
        gyro_yaw_rate_radps=d.gyro_yaw_rate_radps,
        config={"vehicle": d.config["vehicle"]},
    )
    a.update(changes)
    return a


def speeds(d: wsnav.Drive, factor: float) -> Dict[str, Any]:
    """Wheel speeds as a car's ABS reports them (each wheel's turn times one nominal radius, in
    m/s over the ground at the truth's 100 Hz), times `factor`: 3.6 is km/h handed over as
    `speed_mps`."""
    assert d.truth_yaw_rate_radps is not None and d.truth_radius_left_m is not None and d.truth_radius_right_m is not None
    v, r = d.truth_speed_mps, d.truth_yaw_rate_radps
    half = 0.5 * d.config["vehicle"]["track_m"]
    nominal = d.config["vehicle"]["wheel_radius_m"]
    return dict(
        wheel_stamp_ns=d.truth_stamp_ns,
        wheel_left=(v - r * half) * nominal / d.truth_radius_left_m * factor,
        wheel_right=(v + r * half) * nominal / d.truth_radius_right_m * factor,
        wheel_kind="speed_mps",
        config={"vehicle": dict(d.config["vehicle"]), "tuning": {"wheel_tick_rad": 0.0}},
    )


def run_quietly(drive: wsnav.Drive) -> wsnav.Result:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = wsnav.run(drive)
    said = [str(w.message) for w in caught if issubclass(w.category, wsnav.WsnavWarning)]
    assert all(FROM_REST in w for w in said), said
    return r


def test_the_right_units_say_nothing(town: wsnav.Drive) -> None:
    for d in (wsnav.Drive.from_arrays(**arrays(town)), wsnav.Drive.from_arrays(**arrays(town, **speeds(town, 1.0)))):
        r = run_quietly(d)
        assert all(FROM_REST in w for w in r.warnings), r.warnings
        assert "configuration check: GNSS/wheel speed" in r.summary


def test_wheel_speeds_in_km_h_as_speed_mps_are_an_error_naming_the_argument(town: wsnav.Drive) -> None:
    d = wsnav.Drive.from_arrays(**arrays(town, **speeds(town, 3.6)))
    with pytest.raises(wsnav.ConfigError, match=r"the wheel speeds read 3\.[5-7]\d times the GNSS speed \(km/h read as m/s\)") as e:
        wsnav.run(d)
    assert "divide km/h by 3.6" in str(e.value)
    assert e.value.key == "wheel_left"


def test_latitude_and_longitude_in_radians_are_an_error(town: wsnav.Drive) -> None:
    d = wsnav.Drive.from_arrays(**arrays(town, fix_lat_deg=np.radians(town.fix_lat_deg), fix_lon_deg=np.radians(town.fix_lon_deg)))
    with pytest.raises(wsnav.ConfigError, match="latitude and longitude in radians") as e:
        wsnav.run(d)
    assert "fix_lat_deg and fix_lon_deg take degrees" in str(e.value)
    assert e.value.key == "fix_lat_deg"


def test_a_gyro_in_deg_s_is_an_error_not_a_scale_of_57(town: wsnav.Drive) -> None:
    d = wsnav.Drive.from_arrays(**arrays(town, gyro_yaw_rate_radps=np.degrees(town.gyro_yaw_rate_radps)))
    with pytest.raises(wsnav.ConfigError, match=r"the gyro's yaw rate is the GNSS course rate times 5\d\.\d+ .*\(deg/s read as rad/s\)") as e:
        wsnav.run(d)
    assert "gyro_yaw_rate_radps takes rad/s" in str(e.value)
    assert e.value.key == "gyro_yaw_rate_radps"


def test_exchanged_wheel_arrays_are_an_error(town: wsnav.Drive) -> None:
    d = wsnav.Drive.from_arrays(**arrays(town, wheel_left=town.wheel_right, wheel_right=town.wheel_left))
    with pytest.raises(wsnav.ConfigError, match="rear_left and rear_right look exchanged.*exchange wheel_left and wheel_right"):
        wsnav.run(d)


def test_the_tyre_monitor_says_it_is_still_learning(town: wsnav.Drive) -> None:
    with pytest.warns(wsnav.WsnavWarning, match="the tyre monitor was still learning its baseline at the end of the drive"):
        r = wsnav.run(town, events=True)
    assert r.tyre_monitor == {"state": "learning", "since_ns": None}
    assert r.events == [] or all(e["kind"] == "radii_not_observable" for e in r.events)
    # A puncture after the drive's end is said when the drive is simulated.
    with pytest.warns(wsnav.WsnavWarning, match="the puncture starts at 300 s, after the drive ends"):
        wsnav.simulate("garage", duration_s=120, puncture=("left", 300, 60, 1.0))


def test_a_sweep_says_the_checks_warnings(town: wsnav.Drive) -> None:
    cfg = {"vehicle": dict(town.config["vehicle"], track_m=1.36)}
    d = wsnav.Drive.from_arrays(**arrays(town, config=cfg))
    with pytest.warns(wsnav.WsnavWarning, match=r"vehicle\.track_m = 1\.36 m, but the wheels imply an effective track of 1\.6"):
        s = wsnav.sweep(d, outage_s=(10,), jobs=2)
    assert any("vehicle.track_m = 1.36 m" in w for w in s.warnings), s.warnings
    swapped = wsnav.Drive.from_arrays(**arrays(town, wheel_left=town.wheel_right, wheel_right=town.wheel_left))
    with pytest.raises(wsnav.ConfigError, match="rear_left and rear_right look exchanged"):
        wsnav.sweep(swapped, outage_s=(10,), jobs=2)
