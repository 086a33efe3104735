"""Speed of `wsnav.run` on a simulated 1-hour drive, against a numpy peer and the core loop.

    python benches/python/bench_run.py            # after scripts/python-tests.sh (or pip install .)
    python benches/python/bench_run.py --peer-s 30 --duration-s 600   # quicker

Three timings, same drive (`wsnav.simulate("garage", seed=0, duration_s=3600)`):

1. `wsnav.run` for the wheel-speed and the gyro filter (arrays in, arrays out, GIL released);
2. the Rust core loop alone: `wsnav_core::study::run_study` on the core's own drive, timed inside
   Rust (`wsnav._wsnav._study_reference`, `loop_s`) -- what the CLI's loop costs; target
   `wsnav.run` / core <= 1.5;
3. a pure-numpy peer of the SAME wheel-speed heading filter (below: the same propagation over
   wheel-angle increments with the mid-step yaw, the same top-rows covariance prediction, the same
   GNSS position, course and windowed-speed updates in Joseph form, the same initialisation),
   run on the first `--peer-s` seconds and extrapolated per wheel sample; target >= 100x.
   Its state at the end of the slice is compared with `wsnav.run`'s (to 1e-6; the peer has
   no gates, no re-acquisition and no input checks, which never trigger on this drive).
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any, Dict, List, Tuple

import numpy as np

import wsnav
from wsnav import _wsnav

# Pinned tuning, given to both wsnav and the peer (the core's defaults at the time of writing).
TUNING: Dict[str, float] = {
    "gnss_position_sigma_m": 0.06,
    "gnss_course_sigma_rad": 0.02,
    "gnss_speed_sigma_mps": 0.02,
    "process_position_m": 0.04,
    "process_yaw_wheelspeed_rad": 0.06,
    "process_radius_m": 1.0e-6,
    "initial_position_sigma_m": 0.5,
    "initial_yaw_sigma_rad": 0.05,
    "initial_radius_sigma_m": 0.01,
    "course_min_speed_mps": 2.0,
    "speed_window_s": 1.0,
    "speed_window_max_s": 1.05,
    # no gating in the peer: open the gates in both
    "position_gate_nis": 1e12,
    "scalar_gate_nis": 1e12,
}

# A wheel-angle sample: (stamp_ns, left_rad, right_rad).
Angles = Tuple[int, float, float]


def wrap(a: float) -> float:
    a = math.fmod(a + math.pi, 2 * math.pi)
    return a + math.pi if a <= 0 else a - math.pi


class NumpyWheelspeedFilter:
    """The paper's wheel-speed heading filter, state [E, N, yaw, R_r, R_l], in numpy (antenna at
    the rear-axle centre, as in the garage scenario)."""

    def __init__(self, track_m: float, radius_m: float, tick_rad: float, t: Dict[str, float]) -> None:
        self.track, self.radius, self.tick, self.t = track_m, radius_m, tick_rad, t
        self.x = np.zeros(5)
        self.P = np.zeros((5, 5))
        # Deferred covariance propagation, as the core batches it: the composite transition's top
        # rows and the summed process noise over up to 16 wheel steps.
        self.phi: np.ndarray = np.eye(3, 5)
        self.qsum = np.zeros(5)
        self.steps = 0
        self.ready = False
        self.wheels: Tuple[int, float, float] | None = None
        self.window: List[Tuple[int, float, float]] = []  # entries >= 10 ms apart, at most 32
        self.pending_fix: Tuple[int, np.ndarray, float] | None = None
        self.speed_window: Dict[str, Any] | None = None
        self.pending_speed: Tuple[Angles, float] | None = None
        self.out: List[Tuple[int, float, float, float, float, float]] = []

    # -- helpers mirroring the core's bookkeeping (rates over ~0.2 s of wheel travel)
    def _push_window(self, a: Tuple[int, float, float]) -> None:
        self.latest = a
        if self.window and a[0] - self.window[-1][0] < 10_000_000:
            return
        self.window.append(a)
        if len(self.window) > 32:
            self.window.pop(0)

    def _rates(self) -> Tuple[float, float] | None:
        if not self.window:
            return None
        latest = self.latest
        base = None
        for e in reversed(self.window):
            base = e
            if latest[0] - e[0] >= 200_000_000:
                break
        assert base is not None
        dt = (latest[0] - base[0]) * 1e-9
        if dt <= 0:
            return None
        return (latest[1] - base[1]) / dt, (latest[2] - base[2]) / dt

    def _speed_yaw_rate(self) -> Tuple[float, float]:
        r = self._rates()
        if not self.ready or r is None:
            return 0.0, 0.0
        rr, rl = self.x[3], self.x[4]
        return 0.5 * (r[1] * rr + r[0] * rl), (r[1] * rr - r[0] * rl) / self.track

    def _angles_at(self, stamp_ns: int) -> Tuple[int, float, float] | None:
        if self.wheels is None:
            return None
        w = self.wheels
        dt = (stamp_ns - w[0]) * 1e-9
        r = self._rates() or (0.0, 0.0)
        return stamp_ns, w[1] + r[0] * dt, w[2] + r[1] * dt

    def _flush(self) -> None:
        if self.steps:
            A = self.phi @ self.P
            P = self.P.copy()
            P[:3, :] = A
            P[:, :3] = A.T
            P[:3, :3] = A @ self.phi.T
            P[np.diag_indices(5)] += self.qsum
            self.P = 0.5 * (P + P.T)
        self.phi = np.eye(3, 5)
        self.qsum = np.zeros(5)
        self.steps = 0

    def _update(self, innovation: np.ndarray, H: np.ndarray, R: np.ndarray) -> None:
        self._flush()
        PHt = self.P @ H.T
        S = H @ PHt + R
        S = 0.5 * (S + S.T)
        K = np.linalg.solve(S, PHt.T).T
        self.x = self.x + K @ innovation
        IKH = np.eye(5) - K @ H
        P = IKH @ self.P @ IKH.T + K @ R @ K.T
        self.P = 0.5 * (P + P.T)

    def _extend_speed_window(self, stamp_ns: int, speed_g: float) -> Tuple[Dict[str, Any], Angles] | None:
        """The core's speed window, fed one epoch late: this epoch's angles and speed wait, the
        previous epoch's extend the window; returns the closed window and its end."""
        now = self._angles_at(stamp_ns)
        if now is None:
            return None
        previous, self.pending_speed = self.pending_speed, (now, speed_g)
        if previous is None or previous[0][0] >= stamp_ns:
            return None
        angles, speed = previous
        t = self.t
        w = self.speed_window
        extended = False
        if w is not None:
            dt = (angles[0] - w["last_ns"]) * 1e-9
            if 0 < dt <= t["speed_window_max_s"]:
                w["dist"] += 0.5 * (w["last_v"] + speed) * dt
                fin = w["last_w"] + 0.5 * dt
                w["sum_w2"] += fin * fin
                w["last_w"] = 0.5 * dt
                w["last_ns"], w["last_v"] = angles[0], speed
                extended = True
        start = {"start": angles, "dist": 0.0, "last_ns": angles[0], "last_v": speed, "sum_w2": 0.0, "last_w": 0.0}
        if w is not None and extended:
            if (angles[0] - w["start"][0]) * 1e-9 < t["speed_window_s"]:
                return None
            self.speed_window = start
            return w, angles
        self.speed_window = start
        return None

    # -- measurements
    def push_wheels(self, stamp_ns: int, left: float, right: float) -> None:
        if self.wheels is None:
            self.wheels = (stamp_ns, left, right)
            self._push_window(self.wheels)
            return
        t0, l0, r0 = self.wheels
        if stamp_ns == t0:
            return
        dt = (stamp_ns - t0) * 1e-9
        dl, dr = left - l0, right - r0
        if self.ready:
            x = self.x
            rr, rl = x[3], x[4]
            ds = 0.5 * (dr * rr + dl * rl)
            dyaw = (dr * rr - dl * rl) / self.track
            mid = x[2] + 0.5 * dyaw
            s, c = math.sin(mid), math.cos(mid)
            F = np.zeros((3, 5))
            F[0, 0] = F[1, 1] = F[2, 2] = 1.0
            F[0, 2], F[1, 2] = -ds * s, ds * c
            for col, d_ds, d_dyaw in ((3, 0.5 * dr, dr / self.track), (4, 0.5 * dl, -dl / self.track)):
                F[0, col] += d_ds * c - ds * s * 0.5 * d_dyaw
                F[1, col] += d_ds * s + ds * c * 0.5 * d_dyaw
                F[2, col] += d_dyaw
            t = self.t
            # distance-driven noise on position and yaw (densities specified at 10 m/s), time-driven on the radii
            travel_s = abs(ds) / 10.0
            q = np.array([t["process_position_m"] ** 2 * travel_s, t["process_position_m"] ** 2 * travel_s,
                          t["process_yaw_wheelspeed_rad"] ** 2 * travel_s, t["process_radius_m"] ** 2 * dt,
                          t["process_radius_m"] ** 2 * dt])
            # compose the step into the deferred transition: Phi = F Phi
            a = self.phi.copy()
            self.phi[0, :] = a[0, :] + F[0, 2] * a[2, :]
            self.phi[1, :] = a[1, :] + F[1, 2] * a[2, :]
            self.phi[:, 3:] += F[:, 3:]
            self.qsum += q
            self.steps += 1
            if self.steps >= 16:
                self._flush()
            nxt = x.copy()
            nxt[0] += ds * c
            nxt[1] += ds * s
            nxt[2] += dyaw
            if not -math.pi <= nxt[2] <= math.pi:
                nxt[2] = wrap(nxt[2])
            self.x = nxt
        self.wheels = (stamp_ns, left, right)
        self._push_window(self.wheels)

    def push_fix(self, stamp_ns: int, enu: np.ndarray) -> None:
        var = self.t["gnss_position_sigma_m"] ** 2
        if not self.ready:
            self.pending_fix = (stamp_ns, enu, var)
            return
        speed, yaw_rate = self._speed_yaw_rate()
        assert self.wheels is not None
        tau = (stamp_ns - self.wheels[0]) * 1e-9
        yaw = self.x[2]
        s, c = math.sin(yaw), math.cos(yaw)
        predicted = np.array([self.x[0] + speed * tau * c, self.x[1] + speed * tau * s])
        H = np.zeros((2, 5))
        H[0, 0] = H[1, 1] = 1.0
        H[0, 2], H[1, 2] = -speed * tau * s, speed * tau * c
        # the extrapolation's speed depends on the radii too: speed = (w_r R_r + w_l R_l) / 2
        rates = self._rates()
        if rates is not None:
            H[0, 3], H[0, 4] = 0.5 * rates[1] * tau * c, 0.5 * rates[0] * tau * c
            H[1, 3], H[1, 4] = 0.5 * rates[1] * tau * s, 0.5 * rates[0] * tau * s
        self._update(enu - predicted, H, np.eye(2) * var)

    def push_velocity(self, stamp_ns: int, ve: float, vn: float, sigma_v: float) -> None:
        t = self.t
        speed_g = math.hypot(ve, vn)
        course_g = math.atan2(vn, ve)
        closed = self._extend_speed_window(stamp_ns, speed_g)
        if not self.ready:
            self._initialise(stamp_ns, speed_g, course_g, sigma_v)
            return
        if speed_g >= t["course_min_speed_mps"]:
            speed, yaw_rate = self._speed_yaw_rate()
            if speed > 0:
                assert self.wheels is not None
                tau = (stamp_ns - self.wheels[0]) * 1e-9
                predicted = self.x[2] + yaw_rate * tau
                H = np.zeros((1, 5))
                H[0, 2] = 1.0
                # the extrapolation's yaw rate depends on the radii: (w_r R_r - w_l R_l) / track
                rates = self._rates()
                if rates is not None:
                    H[0, 3], H[0, 4] = tau * rates[1] / self.track, -tau * rates[0] / self.track
                R = np.array([[t["gnss_course_sigma_rad"] ** 2 + (sigma_v / speed_g) ** 2]])
                self._update(np.array([wrap(course_g - predicted)]), H, R)
        if closed is not None:
            closed, end = closed
            a = closed["start"]
            ts = (end[0] - a[0]) * 1e-9
            rr, rl = self.x[3], self.x[4]
            dl, dr = end[1] - a[1], end[2] - a[2]
            z = closed["dist"] / ts
            v = 0.5 * (dr * rr + dl * rl) / ts
            if not (abs(v) < 0.2 and z < 0.2):
                predicted = max(abs(v), 1e-6)
                dh_dv = v / predicted
                H = np.zeros((1, 5))
                H[0, 3] = dh_dv * 0.5 * dr / ts
                H[0, 4] = dh_dv * 0.5 * dl / ts
                r_mean = 0.5 * (rr + rl)
                quant = self.tick**2 / 6.0 * r_mean * r_mean / (2.0 * ts * ts)
                w2 = closed["sum_w2"] + closed["last_w"] ** 2
                R = np.array([[sigma_v * sigma_v * w2 / (ts * ts) + quant]])
                self._update(np.array([z - predicted]), H, R)

    def _initialise(self, stamp_ns: int, speed_g: float, course_g: float, sigma_v: float) -> None:
        t = self.t
        if self.pending_fix is None or self.wheels is None:
            return
        fix_ns, enu, var = self.pending_fix
        if speed_g < t["course_min_speed_mps"] or abs(stamp_ns - fix_ns) > 2_000_000_000:
            return
        s, c = math.sin(course_g), math.cos(course_g)
        back = (self.wheels[0] - fix_ns) * 1e-9 * speed_g
        self.x = np.array([enu[0] + back * c, enu[1] + back * s, wrap(course_g), self.radius, self.radius])
        pos = t["initial_position_sigma_m"] ** 2
        self.P = np.diag([var + pos, var + pos,
                          t["initial_yaw_sigma_rad"] ** 2 + t["gnss_course_sigma_rad"] ** 2 + (sigma_v / speed_g) ** 2,
                          t["initial_radius_sigma_m"] ** 2, t["initial_radius_sigma_m"] ** 2])
        self.ready = True
        self.pending_fix = None


def run_peer(drive: wsnav.Drive, until_ns: int) -> Tuple[NumpyWheelspeedFilter, int, float]:
    cfg = drive.config
    origin = (cfg["origin"]["lat_deg"], cfg["origin"]["lon_deg"], cfg["origin"]["alt_m"])
    e, n, _ = wsnav.enu_from_geodetic(drive.fix_lat_deg, drive.fix_lon_deg, drive.fix_alt_m, origin=origin)
    f = NumpyWheelspeedFilter(cfg["vehicle"]["track_m"], cfg["vehicle"]["wheel_radius_m"], cfg["tuning"]["wheel_tick_rad"], TUNING)
    events = [(int(s), 0, i) for i, s in enumerate(drive.wheel_stamp_ns) if s <= until_ns]
    events += [(int(s), 2, i) for i, s in enumerate(drive.fix_stamp_ns) if s <= until_ns]
    events += [(int(s), 3, i) for i, s in enumerate(drive.velocity_stamp_ns) if s <= until_ns]
    events.sort()
    wl, wr = drive.wheel_left.tolist(), drive.wheel_right.tolist()
    ve, vn, vs = drive.velocity_east_mps.tolist(), drive.velocity_north_mps.tolist(), drive.velocity_sigma_mps.tolist()
    start = time.perf_counter()
    wheel_samples = 0
    for stamp, kind, i in events:
        if kind == 0:
            f.push_wheels(stamp, wl[i], wr[i])
            wheel_samples += 1
        elif kind == 2:
            f.push_fix(stamp, np.array([e[i], n[i]]))
        else:
            sv = vs[i] if math.isfinite(vs[i]) and vs[i] > 0 else TUNING["gnss_speed_sigma_mps"]
            f.push_velocity(stamp, ve[i], vn[i], sv)
    return f, wheel_samples, time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration-s", type=float, default=3600.0)
    ap.add_argument("--peer-s", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    t0 = time.perf_counter()
    drive = wsnav.simulate("garage", seed=0, duration_s=args.duration_s)
    n_wheel = len(drive.wheel_stamp_ns)
    n_all = n_wheel + len(drive.fix_stamp_ns) + len(drive.velocity_stamp_ns) + len(drive.gyro_stamp_ns)
    print(f"drive: garage seed 0, {args.duration_s:.0f} s, {n_wheel} wheel samples, {n_all} measurements "
          f"(simulated in {time.perf_counter() - t0:.2f} s)")

    config = {"tuning": TUNING}
    ws_per_sample = None
    for filt in ("wheelspeed", "gyro"):
        best_run, best_core = math.inf, math.inf
        for _ in range(args.repeat):
            t = time.perf_counter()
            wsnav.run(drive, filter=filt)  # drive.config: the same Config run_study uses
            best_run = min(best_run, time.perf_counter() - t)
            ref = _wsnav._study_reference("garage", 0, args.duration_s, filt, None)
            best_core = min(best_core, ref["loop_s"])
        per = best_run / n_wheel * 1e9
        if filt == "wheelspeed":
            ws_per_sample = best_run / n_wheel
        print(f"{filt:>10}: wsnav.run {best_run:.3f} s ({per:.0f} ns per wheel sample, {args.duration_s / best_run:.0f}x real time); "
              f"core run_study loop {best_core:.3f} s; wsnav.run / core = {best_run / best_core:.2f} (target <= 1.5)")

    until = int(drive.wheel_stamp_ns[0] + args.peer_s * 1e9)
    peer, peer_samples, peer_s = run_peer(drive, until)
    peer_per_sample = peer_s / peer_samples
    assert ws_per_sample is not None
    print(f"numpy peer: {peer_s:.2f} s for the first {args.peer_s:.0f} s ({peer_samples} wheel samples, "
          f"{peer_per_sample * 1e6:.1f} us per sample; extrapolated {peer_per_sample * n_wheel:.0f} s for the whole drive); "
          f"wsnav.run is {peer_per_sample / ws_per_sample:.0f}x faster (target >= 100)")

    # Agreement on the slice: the peer's final state against wsnav's estimate at the same wheel sample.
    r = wsnav.run(drive, filter="wheelspeed", config=config, output_rate_hz=10_000)
    k = int(np.searchsorted(r.stamp_ns, peer.wheels[0] if peer.wheels else 0))
    diff = np.abs(peer.x - r.state[k])
    diff[2] = abs(wrap(peer.x[2] - r.state[k, 2]))
    tol = np.full(5, 1e-6)  # m, rad, m: same model, same order of operations
    ok = bool(np.all(diff <= tol))
    names = r.state_names
    print("peer vs wsnav at t = {:.0f} s: ".format(args.peer_s)
          + ", ".join(f"{nm} {d:.2e} (tol {tl:.0e})" for nm, d, tl in zip(names, diff, tol))
          + (" -> agree" if ok else " -> DISAGREE"))
    if not ok:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
