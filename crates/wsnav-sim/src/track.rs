//! Tracks for the rear-axle centre, defined by curvature as a function of arc length, and the
//! speed profile driven along the paper's closed tracks.
//!
//! A track is a sequence of straights and corners rounded by clothoid - arc - clothoid (curvature
//! ramps linearly from 0 to 1/R over the clothoid, so the yaw rate is continuous). The paper's
//! tracks come from a polygon of corner points ([`Track::from_polygon`]): the straights are what
//! is left of each polygon side. Routes ([`Track::from_legs`]) list their straights and signed
//! turns directly, may be open or closed, and may be driven backwards in places. Positions are
//! exact: closed form on straights and arcs, 8-point Gauss-Legendre on clothoids (the heading is a
//! quadratic in arc length there, so the quadrature error is far below a nanometre).
//!
//! Arc length `s` is the path length driven (it always grows); on a reversed segment the vehicle
//! moves backwards along the path, its yaw is the path tangent plus pi, and the signed distance
//! (forward positive) falls as `s` grows.

use libm::{cos, sin, sqrt};
use std::vec::Vec;

use wsnav_core::Error;

use crate::route::Leg;

/// Gauss-Legendre nodes on [0, 1] and weights (8 points).
const GL_NODES: [f64; 8] = [
    0.019_855_071_751_231_856,
    0.101_666_761_293_186_64,
    0.237_233_795_041_835_5,
    0.408_282_678_752_175_1,
    0.591_717_321_247_825,
    0.762_766_204_958_164_5,
    0.898_333_238_706_813_4,
    0.980_144_928_248_768_2,
];
const GL_WEIGHTS: [f64; 8] = [
    0.050_614_268_145_188_13,
    0.111_190_517_226_687_24,
    0.156_853_322_938_943_63,
    0.181_341_891_689_180_97,
    0.181_341_891_689_180_97,
    0.156_853_322_938_943_63,
    0.111_190_517_226_687_24,
    0.050_614_268_145_188_13,
];

/// How curvature varies along one segment.
#[derive(Clone, Copy, Debug)]
enum Shape {
    Straight,
    /// Constant curvature (1/m, left positive).
    Arc(f64),
    /// Curvature k0 + dk * u (1/m and 1/m^2).
    Clothoid {
        k0: f64,
        dk: f64,
    },
}

#[derive(Clone, Copy, Debug)]
struct Segment {
    /// Arc length at the segment start within the lap (m).
    s0: f64,
    length_m: f64,
    east0_m: f64,
    north0_m: f64,
    /// Direction of travel along the path at the start (rad); the yaw, unless reversed.
    yaw0_rad: f64,
    shape: Shape,
    /// Driven backwards: yaw = direction of travel - pi.
    reverse: bool,
    /// Signed distance (forward positive) at the segment start within the lap (m).
    signed_s0: f64,
}

/// Pose of the rear-axle centre on the track.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pose {
    pub east_m: f64,
    pub north_m: f64,
    /// Unwrapped yaw (rad, counter-clockwise from east).
    pub yaw_rad: f64,
    /// Path curvature (1/m, left positive).
    pub curvature_per_m: f64,
    /// True on a straight (used for the road crown).
    pub on_straight: bool,
    /// Signed distance driven, forward positive (m); routes only (0 on the paper's tracks).
    pub signed_s_m: f64,
    /// Driven backwards here.
    pub reverse: bool,
}

impl Segment {
    fn local(&self, u: f64) -> (f64, f64, f64, f64) {
        match self.shape {
            Shape::Straight => (u * cos(self.yaw0_rad), u * sin(self.yaw0_rad), self.yaw0_rad, 0.0),
            Shape::Arc(k) => {
                let yaw = self.yaw0_rad + k * u;
                ((sin(yaw) - sin(self.yaw0_rad)) / k, (cos(self.yaw0_rad) - cos(yaw)) / k, yaw, k)
            }
            Shape::Clothoid { k0, dk } => {
                let (mut de, mut dn) = (0.0, 0.0);
                for (x, w) in GL_NODES.iter().zip(GL_WEIGHTS.iter()) {
                    let w_m = x * u;
                    let yaw = self.yaw0_rad + k0 * w_m + 0.5 * dk * w_m * w_m;
                    de += w * cos(yaw);
                    dn += w * sin(yaw);
                }
                (de * u, dn * u, self.yaw0_rad + k0 * u + 0.5 * dk * u * u, k0 + dk * u)
            }
        }
    }

    fn end(&self) -> (f64, f64, f64) {
        let (e, n, yaw, _) = self.local(self.length_m);
        (self.east0_m + e, self.north0_m + n, yaw)
    }
}

/// A track; see the module docs.
#[derive(Clone, Debug)]
pub(crate) struct Track {
    segments: Vec<Segment>,
    length_m: f64,
    /// Yaw gained per lap (rad): 2 pi for a counter-clockwise simple loop.
    turn_per_lap_rad: f64,
    /// Lap arc length of the middle of the first straight (m), where drives start.
    start_s_m: f64,
    /// Laps repeat; an open track ends at `length_m`.
    closed: bool,
    /// Signed distance gained per lap (m).
    signed_per_lap_m: f64,
}

/// Where a route's stops, speed changes and bumps fall, by arc length within the lap (m).
#[derive(Clone, Debug, Default)]
pub(crate) struct Marks {
    /// `(s, dwell)`: the vehicle comes to rest at `s` and stands for `dwell` (s). Gear changes
    /// are stops; stops at the same place are merged (their dwells add). Sorted by `s`.
    pub stops: Vec<(f64, f64)>,
    /// `(s, cruise speed)` from `s` on (m, m/s). Sorted by `s`.
    pub cruise: Vec<(f64, f64)>,
    /// Bump positions. Sorted.
    pub bumps: Vec<f64>,
}

/// Shapes of one corner of deflection `turn` (rad, left positive).
fn corner_shapes(turn: f64, radius_m: f64, clothoid_m: f64) -> [(Shape, f64); 3] {
    let k = turn.signum() / radius_m;
    let arc_m = radius_m * (turn.abs() - clothoid_m / radius_m);
    [
        (Shape::Clothoid { k0: 0.0, dk: k / clothoid_m }, clothoid_m),
        (Shape::Arc(k), arc_m),
        (Shape::Clothoid { k0: k, dk: -k / clothoid_m }, clothoid_m),
    ]
}

/// Tangent length (m) from the polygon vertex to where a symmetric corner starts.
pub(crate) fn corner_tangent_m(turn: f64, radius_m: f64, clothoid_m: f64) -> f64 {
    let (mut e, mut n, mut yaw) = (0.0, 0.0, 0.0);
    for (shape, length_m) in corner_shapes(turn, radius_m, clothoid_m) {
        let seg = Segment {
            s0: 0.0,
            length_m,
            east0_m: e,
            north0_m: n,
            yaw0_rad: yaw,
            shape,
            reverse: false,
            signed_s0: 0.0,
        };
        (e, n, yaw) = seg.end();
    }
    e - n / libm::tan(turn)
}

impl Track {
    /// A track through the polygon `vertices` (ENU m, counter-clockwise), every corner rounded with
    /// `radius_m` and clothoids of `clothoid_m`; `bumps` are not part of the geometry.
    pub(crate) fn from_polygon(vertices: &[[f64; 2]], radius_m: f64, clothoid_m: f64) -> Result<Self, Error> {
        let n = vertices.len();
        let bad = |reason| Error::InvalidConfig { field: "track", reason };
        if n < 3 || radius_m.is_nan() || radius_m <= 0.0 || clothoid_m.is_nan() || clothoid_m <= 0.0 {
            return Err(bad("needs 3 or more vertices and positive radius and clothoid length"));
        }
        let heading = |i: usize| {
            let a = vertices[i % n];
            let b = vertices[(i + 1) % n];
            (libm::atan2(b[1] - a[1], b[0] - a[0]), libm::hypot(b[0] - a[0], b[1] - a[1]))
        };
        // Deflection at vertex i (between side i-1 and side i), wrapped to (-pi, pi].
        let turn_at = |i: usize| {
            let mut d = heading(i).0 - heading(i + n - 1).0;
            while d > core::f64::consts::PI {
                d -= core::f64::consts::TAU;
            }
            while d <= -core::f64::consts::PI {
                d += core::f64::consts::TAU;
            }
            d
        };
        let mut turns = Vec::with_capacity(n);
        let mut tangents = Vec::with_capacity(n);
        for i in 0..n {
            let turn = turn_at(i);
            if turn.abs() < clothoid_m / radius_m + 1e-3 || turn.abs() > 3.0 {
                return Err(bad("a corner is too shallow for its clothoids, or too sharp"));
            }
            turns.push(turn);
            tangents.push(corner_tangent_m(turn, radius_m, clothoid_m));
        }
        let (yaw0, _) = heading(0);
        let first_tangent = tangents[0];
        let mut e = vertices[0][0] + first_tangent * cos(yaw0);
        let mut north = vertices[0][1] + first_tangent * sin(yaw0);
        let mut yaw = yaw0;
        let mut s = 0.0;
        let mut segments = Vec::with_capacity(4 * n);
        let mut start_s_m = 0.0;
        for i in 0..n {
            let (_, side_m) = heading(i);
            let straight_m = side_m - tangents[i] - tangents[(i + 1) % n];
            if straight_m <= 1.0 {
                return Err(bad("a side is too short for its corners"));
            }
            if i == 0 {
                start_s_m = 0.5 * straight_m;
            }
            let mut pieces = Vec::with_capacity(4);
            pieces.push((Shape::Straight, straight_m));
            pieces.extend(corner_shapes(turns[(i + 1) % n], radius_m, clothoid_m));
            for (shape, length_m) in pieces {
                let seg = Segment {
                    s0: s,
                    length_m,
                    east0_m: e,
                    north0_m: north,
                    yaw0_rad: yaw,
                    shape,
                    reverse: false,
                    signed_s0: 0.0,
                };
                (e, north, yaw) = seg.end();
                s += length_m;
                segments.push(seg);
            }
        }
        Ok(Self {
            segments,
            length_m: s,
            turn_per_lap_rad: yaw - yaw0,
            start_s_m,
            closed: true,
            signed_per_lap_m: 0.0,
        })
    }

    /// A route from `legs` (see [`Leg`]) starting at the origin with yaw `start_yaw_rad`; `closed`
    /// repeats it lap after lap (it must then end where it started, with the same heading and
    /// gear). Legs are checked by the caller ([`crate::route::Route::check`]).
    pub(crate) fn from_legs(start_yaw_rad: f64, legs: &[Leg], closed: bool) -> Result<(Self, Marks), Error> {
        let bad = |reason| Error::InvalidConfig { field: "route.legs", reason };
        let mut segments = Vec::with_capacity(legs.len() * 2);
        let mut marks = Marks::default();
        let (mut e, mut n, mut dir) = (0.0, 0.0, start_yaw_rad);
        let (mut s, mut signed) = (0.0, 0.0);
        let mut reverse = false;
        let stop_at = |marks: &mut Marks, s: f64, dwell_s: f64| match marks.stops.last_mut() {
            Some(last) if last.0.to_bits() == s.to_bits() => last.1 += dwell_s,
            _ => marks.stops.push((s, dwell_s)),
        };
        for leg in legs {
            let pieces: Vec<(Shape, f64)> = match *leg {
                Leg::Straight { length_m } => std::vec![(Shape::Straight, length_m)],
                Leg::Turn { angle_rad, radius_m, clothoid_m } => {
                    corner_shapes(angle_rad, radius_m, clothoid_m).to_vec()
                }
                Leg::Stop { dwell_s } => {
                    stop_at(&mut marks, s, dwell_s);
                    continue;
                }
                Leg::Gear { reverse: r } => {
                    if r != reverse {
                        stop_at(&mut marks, s, 0.0);
                        dir += if r { core::f64::consts::PI } else { -core::f64::consts::PI };
                        reverse = r;
                    }
                    continue;
                }
                Leg::Cruise { speed_mps } => {
                    marks.cruise.push((s, speed_mps));
                    continue;
                }
                Leg::Bump => {
                    marks.bumps.push(s);
                    continue;
                }
            };
            for (shape, length_m) in pieces {
                let seg = Segment {
                    s0: s,
                    length_m,
                    east0_m: e,
                    north0_m: n,
                    yaw0_rad: dir,
                    shape,
                    reverse,
                    signed_s0: signed,
                };
                (e, n, dir) = seg.end();
                s += length_m;
                signed += if reverse { -length_m } else { length_m };
                segments.push(seg);
            }
        }
        if segments.is_empty() || s < 1.0 {
            return Err(bad("a route needs at least 1 m of straights and turns"));
        }
        let yaw_end = if reverse { dir - core::f64::consts::PI } else { dir };
        if closed {
            let turn = yaw_end - start_yaw_rad;
            let laps = libm::round(turn / core::f64::consts::TAU);
            if reverse || libm::hypot(e, n) > 0.5 || (turn - laps * core::f64::consts::TAU).abs() > 1e-3 {
                return Err(bad(
                    "a closed route must end where it starts (within 0.5 m), heading the same way, in forward gear",
                ));
            }
        }
        let track = Self {
            segments,
            length_m: s,
            turn_per_lap_rad: yaw_end - start_yaw_rad,
            start_s_m: 0.0,
            closed,
            signed_per_lap_m: signed,
        };
        Ok((track, marks))
    }

    /// True when laps repeat.
    pub(crate) fn closed(&self) -> bool {
        self.closed
    }

    /// Arc lengths (m) within the lap where the segments start, with each segment's length.
    pub(crate) fn segment_spans(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.segments.iter().map(|seg| (seg.s0, seg.length_m))
    }

    /// Displacement (m, east and north in the track's plane) from lap arc length `s_a` to `s_b`,
    /// both inside segment `index` (`s_a <= s_b`): exact, from the segment's own closed form.
    pub(crate) fn displacement_in_segment(&self, index: usize, s_a: f64, s_b: f64) -> (f64, f64) {
        let seg = &self.segments[index];
        let ua = (s_a - seg.s0).clamp(0.0, seg.length_m);
        let ub = (s_b - seg.s0).clamp(0.0, seg.length_m);
        let (ea, na, _, _) = seg.local(ua);
        let (eb, nb, _, _) = seg.local(ub);
        (eb - ea, nb - na)
    }

    /// Lap length (m).
    pub(crate) fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Lap arc length where drives start (m).
    pub(crate) fn start_s_m(&self) -> f64 {
        self.start_s_m
    }

    /// Pose at cumulative arc length `s_m` (any number of laps; yaw unwrapped). An open track
    /// holds its end pose beyond its end.
    pub(crate) fn pose(&self, s_m: f64) -> Pose {
        let laps = if self.closed { libm::floor(s_m / self.length_m) } else { 0.0 };
        let s_in = s_m - laps * self.length_m;
        let seg = self.segment(s_in);
        let u = (s_in - seg.s0).clamp(0.0, seg.length_m);
        let (e, n, yaw, k) = seg.local(u);
        let (yaw, curvature_per_m, signed) = if seg.reverse {
            (yaw - core::f64::consts::PI, -k, seg.signed_s0 - u)
        } else {
            (yaw, k, seg.signed_s0 + u)
        };
        Pose {
            east_m: seg.east0_m + e,
            north_m: seg.north0_m + n,
            yaw_rad: yaw + laps * self.turn_per_lap_rad,
            curvature_per_m,
            on_straight: matches!(seg.shape, Shape::Straight),
            signed_s_m: signed + laps * self.signed_per_lap_m,
            reverse: seg.reverse,
        }
    }

    /// Path curvature (1/m, magnitude is what matters for speed) at lap arc length `s_in` in
    /// [0, length).
    pub(crate) fn curvature_in_lap(&self, s_in: f64) -> f64 {
        let seg = self.segment(s_in);
        let u = (s_in - seg.s0).clamp(0.0, seg.length_m);
        match seg.shape {
            Shape::Straight => 0.0,
            Shape::Arc(k) => k,
            Shape::Clothoid { k0, dk } => k0 + dk * u,
        }
    }

    fn segment(&self, s_in: f64) -> &Segment {
        let i = self.segments.partition_point(|seg| seg.s0 <= s_in);
        &self.segments[i.saturating_sub(1)]
    }
}

/// How the driver takes the track.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrivingStyle {
    /// Target speed on straights (m/s).
    pub cruise_speed_mps: f64,
    /// Lateral acceleration the driver accepts in turns (m/s^2); turn speed = sqrt(a / curvature).
    pub lateral_accel_mps2: f64,
    /// Throttle acceleration out of turns (m/s^2).
    pub throttle_accel_mps2: f64,
    /// Deceleration when coasting, rolling resistance and drag only (m/s^2).
    pub coast_decel_mps2: f64,
    /// Deceleration when braking before a turn (m/s^2); at or below `coast_decel_mps2` the driver
    /// never brakes and coasts into turns. On routes also for stops.
    pub brake_decel_mps2: f64,
    /// Target speed when reversing on a route (m/s), 0.5..=5; unused on the paper's tracks.
    pub reverse_speed_mps: f64,
}

/// Speed along one lap: v^2 piecewise linear in arc length (constant acceleration per cell).
#[derive(Clone, Debug)]
pub(crate) struct SpeedProfile {
    cell_m: f64,
    /// v^2 (m^2/s^2) at the cell boundaries, `cells + 1` values, last == first.
    v2: Vec<f64>,
    length_m: f64,
}

impl SpeedProfile {
    /// Forward-backward pass over a periodic speed limit.
    pub(crate) fn new(track: &Track, style: &DrivingStyle) -> Self {
        let length_m = track.length_m();
        let cells = libm::ceil(length_m / 0.25) as usize;
        let cell_m = length_m / cells as f64;
        let cruise2 = style.cruise_speed_mps * style.cruise_speed_mps;
        let mut v2: Vec<f64> = (0..cells)
            .map(|i| {
                let k = track.curvature_in_lap(i as f64 * cell_m).abs();
                if k > 0.0 { cruise2.min(style.lateral_accel_mps2 / k) } else { cruise2 }
            })
            .collect();
        let decel = style.brake_decel_mps2.max(style.coast_decel_mps2);
        for _ in 0..2 {
            for i in (0..cells).rev() {
                let next = v2[(i + 1) % cells];
                v2[i] = v2[i].min(next + 2.0 * decel * cell_m);
            }
        }
        for _ in 0..2 {
            for i in 0..cells {
                let prev = v2[i];
                let j = (i + 1) % cells;
                v2[j] = v2[j].min(prev + 2.0 * style.throttle_accel_mps2 * cell_m);
            }
        }
        v2.push(v2[0]);
        Self { cell_m, v2, length_m }
    }

    fn cell(&self, s_m: f64) -> (usize, f64) {
        let laps = libm::floor(s_m / self.length_m);
        let s_in = s_m - laps * self.length_m;
        let i = ((s_in / self.cell_m) as usize).min(self.v2.len() - 2);
        (i, s_in - i as f64 * self.cell_m)
    }

    /// Speed (m/s) and acceleration (m/s^2) at cumulative arc length `s_m`.
    pub(crate) fn speed_accel(&self, s_m: f64) -> (f64, f64) {
        let (i, u) = self.cell(s_m);
        let a = 0.5 * (self.v2[i + 1] - self.v2[i]) / self.cell_m;
        (sqrt((self.v2[i] + 2.0 * a * u).max(0.0)), a)
    }

    /// Arc length reached from `s_m` after `dt_s` seconds, exact for the piecewise-constant
    /// acceleration. Cells are stepped by index, so the result is exact at any distance.
    pub(crate) fn advance(&self, s_m: f64, mut dt_s: f64) -> f64 {
        let cells = self.v2.len() - 1;
        let mut lap_base_m = libm::floor(s_m / self.length_m) * self.length_m;
        let (mut i, mut u) = self.cell(s_m);
        loop {
            let a = 0.5 * (self.v2[i + 1] - self.v2[i]) / self.cell_m;
            let v0 = sqrt((self.v2[i] + 2.0 * a * u).max(0.0));
            let to_end_m = (self.cell_m - u).max(0.0);
            let t_end = 2.0 * to_end_m / (v0 + sqrt(self.v2[i + 1])).max(1e-9);
            if t_end >= dt_s {
                return lap_base_m + i as f64 * self.cell_m + u + v0 * dt_s + 0.5 * a * dt_s * dt_s;
            }
            dt_s -= t_end;
            u = 0.0;
            i += 1;
            if i == cells {
                i = 0;
                lap_base_m += self.length_m;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_closes_and_turns_once() {
        let t =
            Track::from_polygon(&[[0.0, 0.0], [80.0, 0.0], [80.0, 60.0], [0.0, 60.0]], 12.0, 6.0).unwrap();
        let a = t.pose(0.0);
        let b = t.pose(t.length_m() - 1e-9);
        assert!((a.east_m - b.east_m).abs() < 1e-6 && (a.north_m - b.north_m).abs() < 1e-6);
        assert!((b.yaw_rad - a.yaw_rad - core::f64::consts::TAU).abs() < 1e-6);
        // Yaw is the path tangent: finite-difference heading matches.
        for s in [5.0, 70.0, 77.0, 90.0, 150.0] {
            let (p, q) = (t.pose(s - 1e-4), t.pose(s + 1e-4));
            let yaw = libm::atan2(q.north_m - p.north_m, q.east_m - p.east_m);
            let d = libm::remainder(yaw - t.pose(s).yaw_rad, core::f64::consts::TAU);
            assert!(d.abs() < 1e-6, "{s} {d}");
        }
    }

    #[test]
    fn profile_advance_matches_speed() {
        let t =
            Track::from_polygon(&[[0.0, 0.0], [80.0, 0.0], [80.0, 60.0], [0.0, 60.0]], 12.0, 6.0).unwrap();
        let style = DrivingStyle {
            cruise_speed_mps: 10.0,
            lateral_accel_mps2: 3.5,
            throttle_accel_mps2: 1.0,
            coast_decel_mps2: 0.45,
            brake_decel_mps2: 2.5,
            reverse_speed_mps: 1.5,
        };
        let p = SpeedProfile::new(&t, &style);
        let mut s = 3.0;
        for _ in 0..30_000 {
            let s1 = p.advance(s, 1e-3);
            let (va, _) = p.speed_accel(s);
            let (vb, _) = p.speed_accel(s1);
            assert!(((s1 - s) / 1e-3 - 0.5 * (va + vb)).abs() < 1e-3);
            s = s1;
        }
    }

    #[test]
    fn advance_is_exact_across_cells_and_laps() {
        let t =
            Track::from_polygon(&[[0.0, 0.0], [80.0, 0.0], [80.0, 60.0], [0.0, 60.0]], 12.0, 6.0).unwrap();
        let style = DrivingStyle {
            cruise_speed_mps: 10.0,
            lateral_accel_mps2: 3.5,
            throttle_accel_mps2: 1.0,
            coast_decel_mps2: 0.45,
            brake_decel_mps2: 0.0,
            reverse_speed_mps: 1.5,
        };
        let p = SpeedProfile::new(&t, &style);
        // Far from the origin (~40 km), where a 1e-12 m nudge would be below one ulp.
        let s0 = 150.0 * t.length_m() + 0.3;
        let mut s = s0;
        for _ in 0..100_000 {
            s = p.advance(s, 1e-3);
        }
        let direct = p.advance(s0, 100.0);
        assert!((s - direct).abs() < 1e-6 && s - s0 > 500.0, "{s} {direct}");
    }
}
