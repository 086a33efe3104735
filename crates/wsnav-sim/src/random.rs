//! The randomised generator ([`SimConfig::random`]) and the long highway drive
//! ([`SimConfig::highway`]).

use core::f64::consts::TAU;
use libm::{pow, sqrt};
use std::vec::Vec;

use wsnav_core::geo::Geodetic;
use wsnav_core::rng::Rng;

use crate::plan::Plan;
use crate::scenario::{FAMILY_ROUTE_SEED, route_length_m};
use crate::track::Track;
use crate::{DrivingStyle, GnssJump, Route, RouteFamily, Scenario, SimConfig, period_ns, stream_seed};

/// Stream of the configuration draws (the drive's own processes use streams 1-7).
const CONFIG_STREAM: u64 = 100;
/// Stream of the route draws.
const ROUTE_STREAM: u64 = 101;
/// Stream of [`SimConfig::random_wide`]'s sensor draws.
const WIDE_STREAM: u64 = 102;

/// One of `items`, uniformly.
fn pick<T: Copy>(rng: &mut Rng, items: &[T]) -> T {
    items[(rng.next_u64() % items.len() as u64) as usize]
}

/// Log-uniform in `[lo, hi)`.
fn log_uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    lo * pow(hi / lo, rng.uniform())
}

/// Either sign, even odds.
fn signed(rng: &mut Rng, x: f64) -> f64 {
    if rng.uniform() < 0.5 { x } else { -x }
}

/// Time (s) the vehicle takes to drive the open `route` to its end and come to rest there.
fn arrival_s(route: &Route, driving: &DrivingStyle) -> f64 {
    match Track::from_legs(route.start_yaw_rad, &route.legs, route.closed) {
        Ok((track, marks)) => {
            Plan::new(&track, &marks, driving, route.start_at_rest, track.length_m()).arrival_s()
        }
        Err(_) => 0.0,
    }
}

impl SimConfig {
    /// A drive drawn from `seed` alone (every draw on its own stream, independent of the drive's
    /// noise processes, which use the same seed as always):
    /// - route family uniformly among [`RouteFamily::GENERATED`] (town grid, highway stretch,
    ///   stop-and-go, reversing out of a space then town, figure of eight, garage-like loop in
    ///   either direction), with a driving style to match (braking 1.5-3.5 m/s^2); 200-600 s;
    /// - origin anywhere within 60 deg of the equator, 0-1500 m up;
    /// - lever arm uniform in x within +-2 m, y within +-1 m;
    /// - GNSS at 1, 2, 4, 5, 8, 10 or 20 Hz, white 0.02-0.5 m (log-uniform), Gauss-Markov 0-0.5 m
    ///   (none in 15 % of drives) with tau 10-100 s, velocity noise 0.02-0.1 m/s, reported sigmas
    ///   0.7-1.5 x (position) and 0.8-1.5 x (velocity) the true ones; 0-4 multipath jumps of 2-20 m
    ///   lasting 1-10 s, half with noisy velocity (0.2-1.5 m/s), half reported with a larger sigma;
    /// - gyro grade g uniform in [0, 1] from automotive (g = 0: noise 0.003 rad/s per sample at
    ///   100 Hz, bias within 0.005 rad/s, scale within 0.5 %, bias walk 1e-5 rad/s/sqrt(s)) to
    ///   cheap MEMS (g = 1: 0.03 rad/s, 0.03 rad/s, 3 %, 1e-4), noise log-interpolated, at 50, 100
    ///   or 200 Hz with the same noise density;
    /// - rear radii 0.31 m +-3 %, unequal by up to 1.5 mm, one 5 cm smaller (spare tyre) in 4 % of
    ///   drives; track 1.4-1.7 m; 100 ticks/rev (48 and 2000 in 10 % each); wheels at 50, 100, 200,
    ///   500 or 1000 Hz;
    /// - micro-slip 0.01-0.3 % (log-uniform), slip stiffness 20-40, bumps of 0-4 cm extra roll per
    ///   wheel, road crown up to +-30 um on half the drives.
    ///
    /// No outages, punctures or tyre changes (add them to the result). Same seed, same config.
    pub fn random(seed: u64) -> Self {
        let mut rng = Rng::new(stream_seed(seed, CONFIG_STREAM));
        let mut c = Self::new(Scenario::Garage, seed);
        c.scenario = Scenario::Random;
        let family = pick(&mut rng, &RouteFamily::GENERATED);
        c.duration_s = rng.uniform_in(200.0, 600.0);
        c.origin = Geodetic {
            lat_deg: rng.uniform_in(-60.0, 60.0),
            lon_deg: rng.uniform_in(-170.0, 170.0),
            alt_m: rng.uniform_in(0.0, 1500.0),
        };
        c.vehicle.antenna_m = [rng.uniform_in(-2.0, 2.0), rng.uniform_in(-1.0, 1.0)];

        c.gnss_rate_hz = pick(&mut rng, &[1.0, 2.0, 4.0, 5.0, 8.0, 10.0, 20.0]);
        c.gnss_offset_ns = ((rng.uniform() * period_ns(c.gnss_rate_hz) as f64) as i64)
            .clamp(0, period_ns(c.gnss_rate_hz) - 1);
        let g = &mut c.gnss;
        g.white_m = log_uniform(&mut rng, 0.02, 0.5);
        g.markov_m = if rng.uniform() < 0.15 { 0.0 } else { rng.uniform_in(0.0, 0.5) };
        g.markov_tau_s = rng.uniform_in(10.0, 100.0);
        g.velocity_mps = log_uniform(&mut rng, 0.02, 0.1);
        g.reported_sigma_m =
            (sqrt(g.white_m * g.white_m + g.markov_m * g.markov_m) * rng.uniform_in(0.7, 1.5)).max(0.01);
        g.reported_sigma_mps = (g.velocity_mps * rng.uniform_in(0.8, 1.5)).max(0.01);
        let jumps = rng.next_u64() % 5;
        c.gnss_jumps = (0..jumps)
            .map(|_| {
                let size_m = rng.uniform_in(2.0, 20.0);
                let direction = rng.uniform_in(0.0, TAU);
                GnssJump {
                    start_s: rng.uniform_in(5.0, c.duration_s - 12.0),
                    duration_s: rng.uniform_in(1.0, 10.0),
                    offset_m: [size_m * libm::cos(direction), size_m * libm::sin(direction)],
                    velocity_sigma_mps: if rng.uniform() < 0.5 { 0.0 } else { rng.uniform_in(0.2, 1.5) },
                    reported_sigma_m: if rng.uniform() < 0.5 {
                        None
                    } else {
                        Some(size_m * rng.uniform_in(0.3, 1.0))
                    },
                }
            })
            .collect::<Vec<_>>();

        let grade = rng.uniform();
        c.gyro_rate_hz = pick(&mut rng, &[50.0, 100.0, 200.0]);
        let y = &mut c.gyro;
        y.noise_radps = 0.003 * pow(10.0, grade) * sqrt(c.gyro_rate_hz / 100.0);
        y.bias_radps = rng.uniform_in(-1.0, 1.0) * (0.005 + 0.025 * grade);
        y.scale = 1.0 + rng.uniform_in(-1.0, 1.0) * (0.005 + 0.025 * grade);
        y.bias_walk_radps_per_sqrt_s = 1e-5 * pow(10.0, grade);

        let v = &mut c.vehicle;
        let nominal_m = 0.31 * (1.0 + rng.uniform_in(-0.03, 0.03));
        let unequal_m = rng.uniform_in(-1.5e-3, 1.5e-3);
        v.radius_left_m = nominal_m + 0.5 * unequal_m;
        v.radius_right_m = nominal_m - 0.5 * unequal_m;
        if rng.uniform() < 0.04 {
            if rng.uniform() < 0.5 {
                v.radius_left_m -= 0.05;
            } else {
                v.radius_right_m -= 0.05;
            }
        }
        v.track_m = rng.uniform_in(1.4, 1.7);
        let u = rng.uniform();
        c.ticks_per_rev = if u < 0.1 {
            48
        } else if u < 0.2 {
            2000
        } else {
            100
        };
        c.wheel_rate_hz = pick(&mut rng, &[50.0, 100.0, 200.0, 500.0, 1000.0]);

        let s = &mut c.surface;
        s.micro_slip = log_uniform(&mut rng, 1e-4, 3e-3);
        s.micro_slip_tau_s = rng.uniform_in(0.05, 0.5);
        s.slip_stiffness = rng.uniform_in(20.0, 40.0);
        s.bump_extra_left_m = rng.uniform_in(0.0, 0.04);
        s.bump_extra_right_m = rng.uniform_in(0.0, 0.04);
        s.bump_extra_sigma_m = rng.uniform_in(0.0, 0.01);
        s.bump_duration_s = rng.uniform_in(0.2, 0.4);
        let crown = if rng.uniform() < 0.5 {
            let size = rng.uniform_in(0.0, 30e-6);
            signed(&mut rng, size)
        } else {
            0.0
        };
        s.crown_radius_offset_m = [crown, -crown];

        let brake = |rng: &mut Rng| rng.uniform_in(1.5, 3.5);
        let coasting_or_brake =
            |rng: &mut Rng| if rng.uniform() < 0.5 { 0.0 } else { rng.uniform_in(1.5, 3.0) };
        let d = &mut c.driving;
        d.coast_decel_mps2 = rng.uniform_in(0.3, 0.6);
        d.reverse_speed_mps = rng.uniform_in(1.0, 2.0);
        let (cruise, lateral, throttle, braking) = match family {
            RouteFamily::Highway => {
                (30.0, rng.uniform_in(1.5, 2.5), rng.uniform_in(0.5, 1.2), rng.uniform_in(1.5, 3.0))
            }
            RouteFamily::StopAndGo => (
                rng.uniform_in(6.0, 12.0),
                rng.uniform_in(2.5, 4.0),
                rng.uniform_in(1.0, 2.5),
                brake(&mut rng),
            ),
            RouteFamily::FigureEight => (
                rng.uniform_in(7.0, 12.0),
                rng.uniform_in(3.0, 4.5),
                rng.uniform_in(0.8, 1.5),
                coasting_or_brake(&mut rng),
            ),
            RouteFamily::GarageLoop => (
                rng.uniform_in(8.0, 11.0),
                rng.uniform_in(3.5, 4.5),
                rng.uniform_in(0.8, 1.5),
                coasting_or_brake(&mut rng),
            ),
            _ => (
                rng.uniform_in(8.0, 14.0),
                rng.uniform_in(2.5, 4.0),
                rng.uniform_in(0.8, 2.0),
                brake(&mut rng),
            ),
        };
        d.cruise_speed_mps = cruise;
        d.lateral_accel_mps2 = lateral;
        d.throttle_accel_mps2 = throttle;
        d.brake_decel_mps2 = braking;
        let top_mps = if family == RouteFamily::Highway { 33.0 } else { cruise };
        let length_m = route_length_m(c.duration_s, top_mps);
        c.route = Some(Route::generate(family, stream_seed(seed, ROUTE_STREAM), length_m));
        c
    }

    /// [`SimConfig::random`] with the sensor ranges of the fused-filter study widened to those
    /// of an independent check (the routes, GNSS, lever arms and surfaces are `random`'s):
    /// - gyro noise 0.005-0.03 rad/s per sample at 100 Hz (log-uniform, whatever the grade),
    ///   bias uniform within +-0.02 rad/s, scale uniform in 0.97-1.03, bias walk
    ///   1e-5-1e-4 rad/s/sqrt(s) (log-uniform);
    /// - 48, 60, 80, 96 or 100 ticks per revolution, read at 100 Hz or 1 kHz (or at `random`'s
    ///   50-1000 Hz with 100 or 2000 ticks in a fifth of the drives).
    ///
    /// Draws on a stream of its own: the drive's route and noise are `random(seed)`'s.
    pub fn random_wide(seed: u64) -> Self {
        let mut c = Self::random(seed);
        let mut rng = Rng::new(stream_seed(seed, WIDE_STREAM));
        c.gyro_rate_hz = pick(&mut rng, &[50.0, 100.0, 200.0]);
        let at_100_hz = log_uniform(&mut rng, 0.005, 0.03);
        let y = &mut c.gyro;
        y.noise_radps = at_100_hz * sqrt(c.gyro_rate_hz / 100.0);
        y.bias_radps = rng.uniform_in(-0.02, 0.02);
        y.scale = rng.uniform_in(0.97, 1.03);
        y.bias_walk_radps_per_sqrt_s = log_uniform(&mut rng, 1e-5, 1e-4);
        if rng.uniform() < 0.8 {
            c.ticks_per_rev = pick(&mut rng, &[48, 60, 80, 96, 100]);
            c.wheel_rate_hz = pick(&mut rng, &[100.0, 1000.0]);
        }
        c
    }

    /// Make this [`SimConfig::random`] drive last `duration_s` (20..=1e6 s): the same sensors,
    /// style and surface, its route family regenerated at its seed for the new length. For
    /// studies that need longer random drives than 200-600 s (the tyre monitor learns for
    /// minutes before it watches). A drive without a generated route only changes its duration.
    pub fn stretch(&mut self, duration_s: f64) {
        self.duration_s = duration_s.clamp(20.0, 1e6);
        if let Some(route) = &self.route {
            let family = route.family;
            let top_mps = if family == RouteFamily::Highway { 33.0 } else { self.driving.cruise_speed_mps };
            let length_m = route_length_m(self.duration_s, top_mps);
            self.route = Some(Route::generate(family, stream_seed(self.seed, ROUTE_STREAM), length_m));
        }
    }

    /// A highway drive of `length_km` (0.1..=10,000 km; a 500 km trip for the tangent-plane
    /// studies): the [`Scenario::Highway`] sensors, style and surface, its route generator at a
    /// fixed seed (the road does not change with `seed`, the noise does), starting at speed, and
    /// a duration that ends 2 s after the vehicle comes to rest at the end of the route.
    pub fn highway(seed: u64, length_km: f64) -> Self {
        let mut c = Self::new(Scenario::Garage, seed);
        c.scenario = Scenario::Highway;
        c.set_highway(length_km);
        c
    }

    /// Make this a [`SimConfig::highway`] drive of `length_km`, keeping the sensors.
    pub(crate) fn set_highway(&mut self, length_km: f64) {
        self.driving = DrivingStyle {
            cruise_speed_mps: 30.0,
            lateral_accel_mps2: 2.0,
            throttle_accel_mps2: 0.8,
            coast_decel_mps2: 0.4,
            brake_decel_mps2: 2.0,
            reverse_speed_mps: 1.5,
        };
        self.surface.micro_slip = 0.0005;
        self.surface.bump_extra_left_m = 0.006;
        self.surface.bump_extra_right_m = 0.006;
        self.surface.bump_extra_sigma_m = 0.002;
        self.surface.crown_radius_offset_m = [20e-6, -20e-6];
        let length_m = (length_km * 1000.0).clamp(100.0, 1e7);
        let route = Route::generate(RouteFamily::Highway, FAMILY_ROUTE_SEED, length_m);
        self.duration_s = arrival_s(&route, &self.driving) + 2.0;
        self.route = Some(route);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_cover_their_ranges() {
        let mut families = std::collections::BTreeMap::new();
        let (mut spare, mut ticks48, mut ticks2000, mut jumps) = (0, 0, 0, 0);
        for seed in 0..600 {
            let c = SimConfig::random(seed);
            c.validate().unwrap();
            assert_eq!(c, SimConfig::new(Scenario::Random, seed));
            let route = c.route.as_ref().unwrap();
            *families.entry(route.family.name()).or_insert(0) += 1;
            assert!((200.0..600.0).contains(&c.duration_s));
            let [x, y] = c.vehicle.antenna_m;
            assert!(x.abs() <= 2.0 && y.abs() <= 1.0);
            assert!((0.02..0.5).contains(&c.gnss.white_m));
            assert!(c.gyro.noise_radps * sqrt(100.0 / c.gyro_rate_hz) <= 0.03 + 1e-12);
            assert!((c.gyro.scale - 1.0).abs() <= 0.03 && c.gyro.bias_radps.abs() <= 0.03);
            spare += usize::from((c.vehicle.radius_left_m - c.vehicle.radius_right_m).abs() > 0.04);
            ticks48 += usize::from(c.ticks_per_rev == 48);
            ticks2000 += usize::from(c.ticks_per_rev == 2000);
            jumps += c.gnss_jumps.len();
        }
        assert_eq!(families.len(), 6, "{families:?}");
        assert!(families.values().all(|&n| n > 60), "{families:?}");
        assert!((10..50).contains(&spare) && ticks48 > 30 && ticks2000 > 30, "{spare} {ticks48} {ticks2000}");
        assert!(jumps > 900 && jumps < 1500, "{jumps}");
    }

    #[test]
    fn highway_length_and_duration() {
        let c = SimConfig::highway(1, 20.0);
        let route = c.route.as_ref().unwrap();
        assert!((route.length_m() - 20_000.0).abs() < 1e-6, "{}", route.length_m());
        // 20 km at 25-33 m/s.
        assert!(c.duration_s > 20_000.0 / 33.0 && c.duration_s < 20_000.0 / 24.0, "{}", c.duration_s);
    }
}
