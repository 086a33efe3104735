//! Routes beyond the paper's loops: a sequence of straights and signed turns (clothoid - arc -
//! clothoid corners, as on the paper's tracks), stops, gear changes and bumps, open or closed, and
//! the generators of the route families (town grid, highway, stop-and-go, reversing out of a
//! parking space, figure of eight, garage-like loop).
//!
//! A route is laid out on the WGS-84 ellipsoid from the configuration's origin (see the crate
//! docs): its lengths are path lengths on the surface, its curvature is geodesic curvature, so a
//! straight is a geodesic.

use core::f64::consts::{FRAC_PI_2, PI, TAU};
use std::vec::Vec;

use wsnav_core::Error;
use wsnav_core::rng::Rng;

use crate::track::corner_tangent_m;

/// One piece of a [`Route`], in driving order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Leg {
    /// A straight of `length_m` (m, > 0).
    Straight {
        /// Length (m).
        length_m: f64,
    },
    /// A corner over which the yaw changes by `angle_rad` (rad, left / counter-clockwise positive,
    /// in either gear; `|angle| <= 2 pi`): a clothoid of `clothoid_m`, an arc of `radius_m` and a
    /// clothoid of `clothoid_m` back to straight. The arc must be longer than 0:
    /// `|angle| > clothoid / radius`.
    Turn {
        /// Yaw change over the corner (rad, left positive).
        angle_rad: f64,
        /// Radius of the arc (m), 1..=1e5.
        radius_m: f64,
        /// Length of each clothoid (m), > 0.
        clothoid_m: f64,
    },
    /// The vehicle comes to rest here and stands for `dwell_s` (s, >= 0). On a closed route the
    /// stop recurs every lap.
    Stop {
        /// Standing time (s).
        dwell_s: f64,
    },
    /// The following legs are driven backwards (`reverse: true`) or forwards. A change of gear is
    /// a stop (the vehicle comes to rest at the cusp; add a [`Leg::Stop`] for a dwell). While
    /// reversing the rear wheels turn backwards, the speed is negative and the target speed is
    /// [`DrivingStyle::reverse_speed_mps`](crate::DrivingStyle::reverse_speed_mps).
    Gear {
        /// Drive backwards from here.
        reverse: bool,
    },
    /// Target speed from here on (m/s, 1..=50), replacing
    /// [`DrivingStyle::cruise_speed_mps`](crate::DrivingStyle::cruise_speed_mps). On a closed
    /// route the last change of the lap holds from the lap's start to its first change.
    Cruise {
        /// Target speed (m/s).
        speed_mps: f64,
    },
    /// A bump here (drainage channel, speed bump, expansion joint): both rear wheels roll the
    /// extra distance of [`Surface`](crate::Surface)'s bump model.
    Bump,
}

/// The kind of route, for reports: which generator made it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RouteFamily {
    /// Town grid: blocks of 60-200 m, left and right turns at intersections, stops at some.
    Town,
    /// Highway stretch: 25-33 m/s, gentle curves of radius 500-2000 m, speed changes.
    Highway,
    /// Stop-and-go traffic: short moves between stops, a turn now and then.
    StopAndGo,
    /// Reversing a few metres out of a parking space with a turn, then a town drive.
    Reversing,
    /// A figure of eight: one lobe turned right, the other left, crossing in the middle.
    FigureEight,
    /// A garage-like rectangular loop, counter-clockwise or clockwise.
    GarageLoop,
    /// Built by hand.
    Custom,
}

impl RouteFamily {
    /// Every generated family, in a fixed order.
    pub const GENERATED: [RouteFamily; 6] =
        [Self::Town, Self::Highway, Self::StopAndGo, Self::Reversing, Self::FigureEight, Self::GarageLoop];

    /// Short kebab-case name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Town => "town",
            Self::Highway => "highway",
            Self::StopAndGo => "stop-and-go",
            Self::Reversing => "reversing",
            Self::FigureEight => "figure-eight",
            Self::GarageLoop => "garage-loop",
            Self::Custom => "custom",
        }
    }

    /// True for the families whose routes are closed loops.
    pub fn is_closed(&self) -> bool {
        matches!(self, Self::FigureEight | Self::GarageLoop)
    }
}

/// A route for the rear-axle centre, starting at the configuration's origin. See the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    /// Which generator made it.
    pub family: RouteFamily,
    /// The legs in driving order.
    pub legs: Vec<Leg>,
    /// Repeat lap after lap; the legs must then end where they start, heading the same way, in
    /// forward gear (within 0.5 m and 1 mrad). An open route ends with the vehicle standing still.
    pub closed: bool,
    /// Yaw at the start (rad, counter-clockwise from local east).
    pub start_yaw_rad: f64,
    /// The drive starts standing still (else at the speed the route allows at its start).
    pub start_at_rest: bool,
}

impl Route {
    /// A random route of `family` drawn from `seed`: open families `length_m` long (m, at least
    /// 10; the last straight or curve is cut to fit), closed families one lap (`length_m` is then
    /// unused). [`RouteFamily::Custom`] gives a straight of `length_m`. The driving style is not
    /// part of the route.
    pub fn generate(family: RouteFamily, seed: u64, length_m: f64) -> Self {
        let mut rng = Rng::new(seed);
        let start_yaw_rad = rng.uniform_in(-PI, PI);
        let length_m = if length_m.is_finite() { length_m.max(10.0) } else { 10.0 };
        let (mut legs, start_at_rest) = match family {
            RouteFamily::Town => (town(&mut rng, length_m, true), true),
            RouteFamily::Highway => (highway(&mut rng, length_m), false),
            RouteFamily::StopAndGo => (stop_and_go(&mut rng, length_m), true),
            RouteFamily::Reversing => (reversing(&mut rng, length_m), true),
            RouteFamily::FigureEight => (figure_eight(&mut rng), true),
            RouteFamily::GarageLoop => (garage_loop(&mut rng), true),
            RouteFamily::Custom => (std::vec![Leg::Straight { length_m }], false),
        };
        if !family.is_closed() {
            trim(&mut legs, length_m);
        }
        Self { family, legs, closed: family.is_closed(), start_yaw_rad, start_at_rest }
    }

    /// Path length of the legs (m): one lap of a closed route.
    pub fn length_m(&self) -> f64 {
        self.legs
            .iter()
            .map(|leg| match *leg {
                Leg::Straight { length_m } => length_m,
                Leg::Turn { angle_rad, radius_m, clothoid_m } => angle_rad.abs() * radius_m + clothoid_m,
                _ => 0.0,
            })
            .sum()
    }

    /// Check every leg's numbers (see [`Leg`]); closure of a closed route is checked when it is
    /// laid out. The error is [`Error::InvalidConfig`] naming `route.legs` or `route.start_yaw_rad`.
    pub fn check(&self) -> Result<(), Error> {
        let bad = |reason| Err(Error::InvalidConfig { field: "route.legs", reason });
        if !self.start_yaw_rad.is_finite() {
            return Err(Error::InvalidConfig { field: "route.start_yaw_rad", reason: "must be finite" });
        }
        if self.legs.len() > 10_000_000 {
            return bad("at most 10 million legs");
        }
        for leg in &self.legs {
            match *leg {
                Leg::Straight { length_m }
                    if !(length_m.is_finite() && length_m > 0.0 && length_m <= 1e7) =>
                {
                    return bad("a straight must be longer than 0 and at most 1e7 m");
                }
                Leg::Turn { angle_rad, radius_m, clothoid_m } => {
                    if !(radius_m.is_finite() && (1.0..=1e5).contains(&radius_m)) {
                        return bad("a turn radius must be in 1..=1e5 m");
                    }
                    if !(clothoid_m.is_finite() && clothoid_m > 0.0) {
                        return bad("a turn's clothoids must be longer than 0");
                    }
                    if !(angle_rad.is_finite() && angle_rad.abs() <= TAU)
                        || angle_rad.abs() < clothoid_m / radius_m + 1e-3
                    {
                        return bad("a turn must satisfy clothoid / radius + 1e-3 <= |angle| <= 2 pi");
                    }
                }
                Leg::Stop { dwell_s } if !(dwell_s.is_finite() && (0.0..=1e6).contains(&dwell_s)) => {
                    return bad("a stop's dwell must be in 0..=1e6 s");
                }
                Leg::Cruise { speed_mps }
                    if !(speed_mps.is_finite() && (1.0..=50.0).contains(&speed_mps)) =>
                {
                    return bad("a cruise speed must be in 1..=50 m/s");
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// Cut `legs` to `length_m` of path: the leg that crosses it becomes a straight to that length
/// (a curve crossing it is replaced by a straight), everything after is dropped.
fn trim(legs: &mut Vec<Leg>, length_m: f64) {
    let mut total = 0.0;
    for i in 0..legs.len() {
        let len = match legs[i] {
            Leg::Straight { length_m } => length_m,
            turn @ Leg::Turn { .. } => turn_length_m(&turn),
            _ => 0.0,
        };
        if len > 0.0 && total + len >= length_m {
            legs[i] = Leg::Straight { length_m: length_m - total };
            legs.truncate(i + 1);
            if length_m - total <= 0.0 {
                legs.pop();
            }
            return;
        }
        total += len;
    }
}

/// A 90-degree corner for a street intersection: radius 7-15 m, clothoids 2-5 m.
fn street_corner(rng: &mut Rng, angle_rad: f64) -> Leg {
    Leg::Turn { angle_rad, radius_m: rng.uniform_in(7.0, 15.0), clothoid_m: rng.uniform_in(2.0, 5.0) }
}

/// Push a straight of `length_m`, with a bump somewhere in it with probability `bump_p`.
fn straight(rng: &mut Rng, legs: &mut Vec<Leg>, length_m: f64, bump_p: f64) {
    if rng.uniform() < bump_p {
        let f = rng.uniform_in(0.2, 0.8);
        legs.push(Leg::Straight { length_m: f * length_m });
        legs.push(Leg::Bump);
        legs.push(Leg::Straight { length_m: (1.0 - f) * length_m });
    } else {
        legs.push(Leg::Straight { length_m });
    }
}

fn turn_length_m(leg: &Leg) -> f64 {
    match *leg {
        Leg::Turn { angle_rad, radius_m, clothoid_m } => angle_rad.abs() * radius_m + clothoid_m,
        _ => 0.0,
    }
}

/// Town grid blocks until `length_m`: straight on (30 %), left or right (35 % each) at each
/// intersection, a stop (stop sign, light) before 35 % of them for 1-25 s, bumps in 25 % of the
/// blocks.
fn town(rng: &mut Rng, length_m: f64, start_at_rest: bool) -> Vec<Leg> {
    let mut legs = Vec::new();
    if start_at_rest {
        legs.push(Leg::Stop { dwell_s: rng.uniform_in(2.0, 6.0) });
    }
    let (mut total, mut tangent_before) = (0.0, 0.0);
    while total < length_m {
        let block_m = rng.uniform_in(60.0, 200.0);
        let u = rng.uniform();
        let corner = if u < 0.3 {
            None
        } else {
            Some(street_corner(rng, if u < 0.65 { FRAC_PI_2 } else { -FRAC_PI_2 }))
        };
        let tangent_after = match corner {
            Some(Leg::Turn { angle_rad, radius_m, clothoid_m }) => {
                corner_tangent_m(angle_rad, radius_m, clothoid_m)
            }
            _ => 0.0,
        };
        let straight_m = (block_m - tangent_before - tangent_after).max(5.0);
        straight(rng, &mut legs, straight_m, 0.25);
        if rng.uniform() < 0.35 {
            legs.push(Leg::Stop { dwell_s: rng.uniform_in(1.0, 25.0) });
        }
        total += straight_m;
        if let Some(c) = corner {
            total += turn_length_m(&c);
            legs.push(c);
        }
        tangent_before = tangent_after;
    }
    legs
}

/// A highway until `length_m`: straights of 300-3000 m, curves of 3-30 degrees at radius
/// 500-2000 m with 60-150 m clothoids, the target speed (25-33 m/s) changing at a fifth of the
/// curves, an expansion joint (bump) in a tenth of the straights. Curves lean back towards the
/// starting direction (the further off, the likelier), so a long trip goes somewhere.
fn highway(rng: &mut Rng, length_m: f64) -> Vec<Leg> {
    let mut legs = std::vec![Leg::Cruise { speed_mps: rng.uniform_in(25.0, 33.0) }];
    let (mut total, mut heading) = (0.0, 0.0_f64);
    while total < length_m {
        let straight_m = rng.uniform_in(300.0, 3000.0);
        straight(rng, &mut legs, straight_m, 0.1);
        let angle = rng.uniform_in(3.0_f64.to_radians(), 30.0_f64.to_radians());
        let p_left = (0.5 - heading / 1.2).clamp(0.1, 0.9);
        let angle_rad = if rng.uniform() < p_left { angle } else { -angle };
        heading += angle_rad;
        let radius_m = rng.uniform_in(500.0, 2000.0);
        let clothoid_m = rng.uniform_in(60.0, 150.0).min(0.45 * angle * radius_m);
        let curve = Leg::Turn { angle_rad, radius_m, clothoid_m };
        total += straight_m + turn_length_m(&curve);
        legs.push(curve);
        if rng.uniform() < 0.2 {
            legs.push(Leg::Cruise { speed_mps: rng.uniform_in(25.0, 33.0) });
        }
    }
    legs
}

/// Stop-and-go traffic until `length_m`: moves of 15-120 m, a stop of 2-30 s after 75 % of them,
/// a street corner after 25 %, bumps in 15 %.
fn stop_and_go(rng: &mut Rng, length_m: f64) -> Vec<Leg> {
    let mut legs = std::vec![Leg::Stop { dwell_s: rng.uniform_in(2.0, 5.0) }];
    let mut total = 0.0;
    while total < length_m {
        let straight_m = rng.uniform_in(15.0, 120.0);
        straight(rng, &mut legs, straight_m, 0.15);
        total += straight_m;
        if rng.uniform() < 0.75 {
            legs.push(Leg::Stop { dwell_s: rng.uniform_in(2.0, 30.0) });
        }
        if rng.uniform() < 0.25 {
            let angle_rad = if rng.uniform() < 0.5 { FRAC_PI_2 } else { -FRAC_PI_2 };
            let c = street_corner(rng, angle_rad);
            total += turn_length_m(&c);
            legs.push(c);
        }
    }
    legs
}

/// Out of a parking space backwards: 0.5-2.5 m straight, a 50-90 degree turn of radius 4-6.5 m
/// (either way), 0.3-1.5 m straight, a stop of 1-3 s, then forward into a town drive.
fn reversing(rng: &mut Rng, length_m: f64) -> Vec<Leg> {
    let mut legs = std::vec![
        Leg::Stop { dwell_s: rng.uniform_in(2.0, 6.0) },
        Leg::Gear { reverse: true },
        Leg::Straight { length_m: rng.uniform_in(0.5, 2.5) },
    ];
    let angle = rng.uniform_in(50.0_f64.to_radians(), 90.0_f64.to_radians());
    legs.push(Leg::Turn {
        angle_rad: if rng.uniform() < 0.5 { angle } else { -angle },
        radius_m: rng.uniform_in(4.0, 6.5),
        clothoid_m: rng.uniform_in(0.8, 1.5),
    });
    legs.push(Leg::Straight { length_m: rng.uniform_in(0.3, 1.5) });
    legs.push(Leg::Stop { dwell_s: rng.uniform_in(1.0, 3.0) });
    legs.push(Leg::Gear { reverse: false });
    legs.push(Leg::Straight { length_m: rng.uniform_in(5.0, 20.0) });
    legs.extend(town(rng, length_m, false));
    legs
}

/// A figure of eight, one lap: two lobes of deflection pi + (60-120 degrees), radius 15-35 m,
/// 4-8 m clothoids, the first turned right and the second left, whose tangents all pass through
/// the crossing (so the straights from the crossing to each lobe are set by the corner geometry:
/// R cot(crossing / 2) for a pure arc). Closes exactly by symmetry.
fn figure_eight(rng: &mut Rng) -> Vec<Leg> {
    let crossing = rng.uniform_in(60.0_f64.to_radians(), 120.0_f64.to_radians());
    let radius_m = rng.uniform_in(15.0, 35.0);
    let clothoid_m = rng.uniform_in(4.0, 8.0);
    let turn = PI + crossing;
    // The corner starts past its vertex (the crossing): the tangent length is negative.
    let half_m = -corner_tangent_m(-turn, radius_m, clothoid_m);
    let lobe = |angle_rad| Leg::Turn { angle_rad, radius_m, clothoid_m };
    std::vec![
        Leg::Straight { length_m: half_m },
        lobe(-turn),
        Leg::Straight { length_m: 2.0 * half_m },
        lobe(turn),
        Leg::Straight { length_m: half_m },
    ]
}

/// A garage-like rectangle, one lap: sides of 50-110 m, corners of radius 9-14 m with 4-7 m
/// clothoids, counter-clockwise or clockwise (even odds), a speed bump on a side with
/// probability 0.3 each.
fn garage_loop(rng: &mut Rng) -> Vec<Leg> {
    let sides = [rng.uniform_in(50.0, 110.0), rng.uniform_in(50.0, 110.0)];
    let radius_m = rng.uniform_in(9.0, 14.0);
    let clothoid_m = rng.uniform_in(4.0, 7.0);
    let angle_rad = if rng.uniform() < 0.5 { FRAC_PI_2 } else { -FRAC_PI_2 };
    let tangent = corner_tangent_m(angle_rad, radius_m, clothoid_m);
    let mut legs = Vec::new();
    for i in 0..4 {
        straight(rng, &mut legs, sides[i % 2] - 2.0 * tangent, 0.3);
        legs.push(Leg::Turn { angle_rad, radius_m, clothoid_m });
    }
    legs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::Track;

    #[test]
    fn generated_routes_check_and_lay_out_and_closed_ones_close() {
        for family in RouteFamily::GENERATED {
            for seed in 0..40 {
                let route = Route::generate(family, seed, 5000.0);
                route.check().unwrap();
                let (track, _) = Track::from_legs(route.start_yaw_rad, &route.legs, route.closed)
                    .unwrap_or_else(|e| panic!("{} {seed}: {e}", family.name()));
                if !route.closed {
                    assert!((track.length_m() - 5000.0).abs() < 1e-6, "{}", family.name());
                }
                assert!((track.length_m() - route.length_m()).abs() < 1e-6 * track.length_m());
                let a = track.pose(0.0);
                let b = track.pose(track.length_m() * (1.0 - 1e-15));
                if route.closed {
                    let gap = libm::hypot(a.east_m - b.east_m, a.north_m - b.north_m);
                    assert!(gap < 1e-6, "{} {seed}: {gap}", family.name());
                }
            }
        }
    }
}
