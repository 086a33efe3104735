//! The speed plan along a route, as a function of time: stretches between stops with v^2
//! piecewise linear in arc length (constant acceleration per cell, as on the paper's tracks),
//! dwells standing still at the stops, and a final rest at the end of an open route.
//!
//! Between two stops the speed limit is the target speed (cruise, or the reversing speed on
//! reversed segments) and the lateral-acceleration limit in curves; a backward pass brakes for
//! what is ahead at the braking (or coasting) deceleration, a forward pass accelerates at the
//! throttle acceleration. Cells of equal acceleration are merged, so a long cruise or a ramp is
//! one piece.

use libm::{ceil, sqrt};
use std::vec::Vec;

use crate::track::{DrivingStyle, Marks, Track};

/// One piece of constant acceleration (or a dwell: length 0).
#[derive(Clone, Copy, Debug)]
struct Piece {
    /// Start time from the drive's start (s).
    t0_s: f64,
    /// Arc length at the start (m).
    s0_m: f64,
    /// Speed at the start (m/s, >= 0).
    v0_mps: f64,
    /// Rate of change of the speed magnitude (m/s^2).
    accel_mps2: f64,
    /// Duration (s); infinite for the final rest.
    duration_s: f64,
    /// Arc length covered (m).
    length_m: f64,
}

/// Where the vehicle is on the plan at one instant.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Motion {
    /// Arc length driven (m).
    pub s_m: f64,
    /// Speed magnitude (m/s).
    pub speed_mps: f64,
    /// Rate of change of the speed magnitude (m/s^2): negative when slowing down.
    pub accel_mps2: f64,
}

/// See the module docs.
#[derive(Clone, Debug)]
pub(crate) struct Plan {
    pieces: Vec<Piece>,
}

impl Plan {
    /// The plan over `track` (a closed track unrolled over enough laps for `distance_m`, an open
    /// one to its end) with its `marks` and the driver's `style`.
    pub(crate) fn new(
        track: &Track,
        marks: &Marks,
        style: &DrivingStyle,
        start_at_rest: bool,
        distance_m: f64,
    ) -> Self {
        let lap_m = track.length_m();
        let laps = if track.closed() { (ceil(distance_m / lap_m) as usize).max(1) } else { 1 };
        let total_m = laps as f64 * lap_m;
        // Stops along the unrolled route, the end included (an infinite rest).
        let mut stops: Vec<(f64, f64)> = Vec::new();
        if start_at_rest && marks.stops.first().is_none_or(|s| s.0 > 0.0) {
            stops.push((0.0, 0.0));
        }
        for lap in 0..laps {
            let base = lap as f64 * lap_m;
            stops.extend(marks.stops.iter().map(|&(s, dwell)| (base + s, dwell)));
        }
        stops.push((total_m, f64::INFINITY));
        // From the style alone, and cells laid from each stretch's start: a longer route (more
        // legs after the same ones) plans the same drive up to where the two differ.
        let cell_m = (0.02 * style.cruise_speed_mps).clamp(0.1, 1.0);
        let decel = style.brake_decel_mps2.max(style.coast_decel_mps2);
        let target = |s: f64| {
            let s_in = if track.closed() { s - libm::floor(s / lap_m) * lap_m } else { s };
            let i = marks.cruise.partition_point(|c| c.0 <= s_in);
            let cruise = match (i, marks.cruise.last()) {
                (0, Some(last)) if track.closed() => last.1,
                (0, _) => style.cruise_speed_mps,
                _ => marks.cruise[i - 1].1,
            };
            if track.pose(s).reverse { cruise.min(style.reverse_speed_mps) } else { cruise }
        };
        let limit2 = |s: f64, s_next: f64| {
            let lap_s =
                |x: f64| if track.closed() { x - libm::floor(x / lap_m) * lap_m } else { x.min(lap_m) };
            let k = track
                .curvature_in_lap(lap_s(s))
                .abs()
                .max(track.curvature_in_lap(lap_s(0.5 * (s + s_next))).abs());
            let v = target(s);
            if k > 0.0 { (v * v).min(style.lateral_accel_mps2 / k) } else { v * v }
        };
        let mut pieces: Vec<Piece> = Vec::new();
        let (mut t_s, mut from_m, mut from_is_stop) = (0.0, 0.0, start_at_rest);
        let mut v2 = Vec::new();
        for &(to_m, dwell_s) in &stops {
            if to_m > from_m {
                // Cells of `cell_m` from the stretch's start, the last one 0.5-1.5 cells long;
                // two halves for a stretch shorter than two cells (so it has a moving middle).
                let length_m = to_m - from_m;
                let (cells, step_m) = if length_m < 2.0 * cell_m {
                    (2, 0.5 * length_m)
                } else {
                    let whole = libm::floor(length_m / cell_m) as usize;
                    let rest = length_m - whole as f64 * cell_m;
                    (if rest > 0.5 * cell_m { whole + 1 } else { whole }, cell_m)
                };
                let at = |i: usize| if i >= cells { to_m } else { from_m + i as f64 * step_m };
                v2.clear();
                v2.extend((0..=cells).map(|i| limit2(at(i), at(i + 1))));
                if from_is_stop {
                    v2[0] = 0.0;
                }
                v2[cells] = 0.0;
                for i in (0..cells).rev() {
                    v2[i] = v2[i].min(v2[i + 1] + 2.0 * decel * (at(i + 1) - at(i)));
                }
                for i in 0..cells {
                    v2[i + 1] = v2[i + 1].min(v2[i] + 2.0 * style.throttle_accel_mps2 * (at(i + 1) - at(i)));
                }
                let slope = |i: usize| (v2[i + 1] - v2[i]) / (at(i + 1) - at(i));
                let mut i = 0;
                while i < cells {
                    // Merge a run of cells of the same acceleration (v^2 on one line: a cruise,
                    // a throttle or braking ramp) into one piece; equal to rounding.
                    let first = slope(i);
                    let mut j = i + 1;
                    while j < cells && (slope(j) - first).abs() <= 1e-9 * first.abs() {
                        j += 1;
                    }
                    let (s0_m, s1_m) = (at(i), at(j));
                    let length_m = s1_m - s0_m;
                    let (v0, v1) = (sqrt(v2[i]), sqrt(v2[j]));
                    let duration_s = 2.0 * length_m / (v0 + v1);
                    pieces.push(Piece {
                        t0_s: t_s,
                        s0_m,
                        v0_mps: v0,
                        accel_mps2: 0.5 * (v2[j] - v2[i]) / length_m,
                        duration_s,
                        length_m,
                    });
                    t_s += duration_s;
                    i = j;
                }
            }
            if dwell_s > 0.0 || pieces.is_empty() {
                pieces.push(Piece {
                    t0_s: t_s,
                    s0_m: to_m,
                    v0_mps: 0.0,
                    accel_mps2: 0.0,
                    duration_s: dwell_s,
                    length_m: 0.0,
                });
                t_s += dwell_s;
            }
            from_m = to_m;
            from_is_stop = true;
        }
        Self { pieces }
    }

    /// Where the vehicle is at `t_s` seconds from the drive's start (`t_s >= 0`).
    pub(crate) fn at(&self, t_s: f64) -> Motion {
        let i = self.pieces.partition_point(|p| p.t0_s <= t_s).saturating_sub(1);
        let p = &self.pieces[i];
        let tau = (t_s - p.t0_s).clamp(0.0, p.duration_s);
        if p.length_m == 0.0 {
            return Motion { s_m: p.s0_m, speed_mps: 0.0, accel_mps2: 0.0 };
        }
        let ds = (p.v0_mps * tau + 0.5 * p.accel_mps2 * tau * tau).clamp(0.0, p.length_m);
        Motion {
            s_m: p.s0_m + ds,
            speed_mps: (p.v0_mps + p.accel_mps2 * tau).max(0.0),
            accel_mps2: p.accel_mps2,
        }
    }

    /// Time from the start until the vehicle comes to rest at the end of the route (s).
    pub(crate) fn arrival_s(&self) -> f64 {
        self.pieces.last().map_or(0.0, |p| p.t0_s)
    }

    /// Length of the unrolled route the plan covers (m).
    pub(crate) fn total_m(&self) -> f64 {
        self.pieces.last().map_or(0.0, |p| p.s0_m)
    }

    /// Number of pieces (memory check).
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.pieces.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::route::Leg;

    fn style() -> DrivingStyle {
        DrivingStyle {
            cruise_speed_mps: 10.0,
            lateral_accel_mps2: 3.5,
            throttle_accel_mps2: 1.5,
            coast_decel_mps2: 0.45,
            brake_decel_mps2: 2.5,
            reverse_speed_mps: 1.5,
        }
    }

    #[test]
    fn stops_dwell_and_speed_integrates_to_distance() {
        let legs = [
            Leg::Stop { dwell_s: 3.0 },
            Leg::Straight { length_m: 100.0 },
            Leg::Stop { dwell_s: 5.0 },
            Leg::Turn { angle_rad: 1.5, radius_m: 10.0, clothoid_m: 3.0 },
            Leg::Straight { length_m: 60.0 },
        ];
        let (track, marks) = Track::from_legs(0.0, &legs, false).unwrap();
        let plan = Plan::new(&track, &marks, &style(), true, 1e9);
        assert!((plan.total_m() - track.length_m()).abs() < 1e-9);
        // Standing for the first 3 s.
        assert_eq!(plan.at(2.9).speed_mps.to_bits(), 0);
        let (mut s, mut t, dt) = (0.0, 0.0, 1e-3);
        let mut stopped_s = 0.0;
        let mut vmax = 0.0_f64;
        while t < plan.arrival_s() + 2.0 {
            let (a, b) = (plan.at(t), plan.at(t + dt));
            s += 0.5 * (a.speed_mps + b.speed_mps) * dt;
            assert!(b.s_m >= a.s_m);
            assert!((b.s_m - a.s_m - 0.5 * (a.speed_mps + b.speed_mps) * dt).abs() < 1e-6);
            if a.speed_mps == 0.0 {
                stopped_s += dt;
            }
            vmax = vmax.max(a.speed_mps);
            t += dt;
        }
        assert!((s - track.length_m()).abs() < 1e-3, "{s}");
        assert!(stopped_s > 3.0 + 5.0 + 1.9 && stopped_s < 8.0 + 2.1, "{stopped_s}");
        assert!(vmax <= 10.0 + 1e-9 && vmax > 9.0);
    }

    #[test]
    fn a_longer_route_plans_the_same_drive_up_to_where_it_differs() {
        let legs = |n: usize| {
            let mut v = std::vec![Leg::Cruise { speed_mps: 12.0 }];
            for i in 0..n {
                v.push(Leg::Straight { length_m: 123.4 + i as f64 });
                v.push(Leg::Turn {
                    angle_rad: if i % 3 == 0 { 1.5 } else { -1.2 },
                    radius_m: 12.0,
                    clothoid_m: 4.0,
                });
                if i == 1 {
                    v.push(Leg::Stop { dwell_s: 3.0 });
                }
            }
            v
        };
        let plan = |n| {
            let (track, marks) = Track::from_legs(0.3, &legs(n), false).unwrap();
            Plan::new(&track, &marks, &style(), true, 1e9)
        };
        let (short, long) = (plan(10), plan(30));
        let mut t = 0.0;
        while t < 0.8 * short.arrival_s() {
            let (a, b) = (short.at(t), long.at(t));
            assert_eq!([a.s_m, a.speed_mps].map(f64::to_bits), [b.s_m, b.speed_mps].map(f64::to_bits), "{t}");
            t += 0.01;
        }
    }

    #[test]
    fn a_long_cruise_is_few_pieces() {
        let legs = [Leg::Straight { length_m: 500_000.0 }];
        let (track, marks) = Track::from_legs(0.0, &legs, false).unwrap();
        let mut st = style();
        st.cruise_speed_mps = 30.0;
        let plan = Plan::new(&track, &marks, &st, false, 1e9);
        assert!(plan.len() < 10, "{}", plan.len());
        assert!((plan.arrival_s() - 500_000.0 / 30.0).abs() < 30.0);
    }
}
