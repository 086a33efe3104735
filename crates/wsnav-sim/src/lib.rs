//! Seeded drive simulator: ground truth of the rear-axle centre and the sensor streams the filters
//! take (rear wheel encoders, GNSS position and velocity at the antenna, yaw gyro).
//!
//! Same [`SimConfig`] (seed included) gives the same drive bit for bit on every platform: all
//! randomness comes from [`wsnav_core::rng::Rng`], all maths from `libm`, and all physics runs on a
//! fixed 1 ms grid of integer-nanosecond nodes, so the sensor schedule does not change the truth.
//! Each random process has its own generator derived from the seed (surface, braking, bumps,
//! encoder phases, gyro, GNSS, multipath jumps; and the configuration and route draws of
//! [`SimConfig::random`]), so changing one sensor's configuration leaves the others alone.
//!
//! Frames and units are the crate's (DESIGN.md): ENU metres, yaw counter-clockwise from east
//! (rad, unwrapped), yaw rate positive turning left, body x forward / y left, time in integer ns.
//!
//! Vehicle model: the rear-axle centre follows its path exactly (kinematic, no lateral slip at
//! the rear axle): yaw is the path tangent (plus pi when reversing) and yaw rate = curvature x
//! signed speed. Each rear wheel rolls its own path, (v -/+ r track/2) dt, times (1 + slip), over
//! its momentary effective radius; reversing, v < 0 and the encoder angles fall. [`Simulator`]
//! streams the drive; [`simulate`] collects it.
//!
//! Two kinds of path:
//! - **The paper's tracks** ([`Scenario::PAPER`], `SimConfig::route == None`): closed
//!   counter-clockwise polygons with clothoid-rounded corners, laid out in the tangent plane at
//!   `origin`, driven at a speed that is a function of the place on the lap. GNSS fixes are that
//!   plane's points converted with [`EnuFrame::geodetic_from_enu`]; far from the origin they rise
//!   above the ellipsoid (the plane does not curve with the Earth). Memory is flat in duration.
//! - **Routes** ([`Route`], every other scenario): straights and signed turns, stops, gear
//!   changes and bumps, open or closed, driven by a time plan (stops with dwells, braking,
//!   reversing). They are laid out **on the WGS-84 ellipsoid** from `origin` (at its height):
//!   latitude and longitude are integrated from the route's local east/north increments with the
//!   meridian and prime-vertical radii of curvature, heading relative to local north, so
//!   straights are geodesics and path lengths are lengths on the surface (module `earth`). GNSS
//!   fixes are the antenna's geodetic position plus noise in its local east/north/up. The plan and
//!   the layout are precomputed (a few MB per 100 km driven), the events stream.
//!
//! [`TruthSample`] carries the rear-axle centre both ways: `lat_deg`/`lon_deg`/`alt_m` on the
//! Earth, `east_m`/`north_m` in the tangent plane at `origin` (for the paper's tracks the plane
//! point is the truth and the geodetic position is computed exactly from it; for routes the
//! geodetic position is the truth and the plane point is its projection). `yaw_rad` is relative
//! to local east at the vehicle; on the plane tracks that is the plane's east.

/// The README's Rust examples, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
struct ReadmeDoctests;

mod earth;
mod plan;
mod random;
mod route;
mod scenario;
pub mod study;
mod track;

use libm::{cos, exp, floor, sin, sqrt};
use nalgebra::{Matrix3, Vector3};
use std::collections::VecDeque;
use std::vec::Vec;

use wsnav_core::Error;
use wsnav_core::geo::{EnuFrame, Geodetic};
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::rng::Rng;

use plan::Plan;
pub use route::{Leg, Route, RouteFamily};
pub use scenario::Scenario;
pub use track::DrivingStyle;
use track::{SpeedProfile, Track};

/// Physics grid step (ns): slip processes and bump onsets change only on these nodes.
const NODE_NS: i64 = 1_000_000;
/// Standard gravity (m/s^2).
const GRAVITY_MPS2: f64 = 9.81;

/// True vehicle geometry (what the filters estimate or are configured with).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleTruth {
    /// Rear track width (m).
    pub track_m: f64,
    /// True rear-left effective rolling radius (m), before surface effects (road crown).
    pub radius_left_m: f64,
    /// True rear-right effective rolling radius (m), before surface effects (road crown).
    pub radius_right_m: f64,
    /// GNSS antenna lever arm from the rear-axle centre, body frame `[x forward, y left]` (m).
    pub antenna_m: [f64; 2],
}

/// True gyro error model: r_meas = a r + b(t) + white noise (paper eq. 38).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GyroTruth {
    /// Scale factor `a` (dimensionless, 1 = perfect).
    pub scale: f64,
    /// Initial bias `b` (rad/s).
    pub bias_radps: f64,
    /// White noise per sample, 1-sigma (rad/s).
    pub noise_radps: f64,
    /// Bias random walk (rad/s per sqrt(s)).
    pub bias_walk_radps_per_sqrt_s: f64,
}

/// True GNSS error model and the sigmas the receiver reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssNoise {
    /// White position noise per horizontal axis, 1-sigma (m).
    pub white_m: f64,
    /// First-order Gauss-Markov position error per horizontal axis, stationary 1-sigma (m).
    pub markov_m: f64,
    /// Correlation time of the Gauss-Markov error (s).
    pub markov_tau_s: f64,
    /// White velocity noise per horizontal axis, 1-sigma (m/s).
    pub velocity_mps: f64,
    /// Position 1-sigma written into each fix (m).
    pub reported_sigma_m: f64,
    /// Velocity 1-sigma written into each velocity message (m/s).
    pub reported_sigma_mps: f64,
}

/// A multipath jump: the fixes are offset for a while (reflections in an urban canyon), the
/// velocity unaffected or briefly noisy. Added to the ordinary noise; within an outage nothing is
/// sent anyway.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssJump {
    /// Start (s from the drive's start).
    pub start_s: f64,
    /// Duration (s, > 0); fixes in `start ..= start + duration` are offset.
    pub duration_s: f64,
    /// Position offset `[east, north]` (m).
    pub offset_m: [f64; 2],
    /// Extra white velocity noise per horizontal axis during the jump, 1-sigma (m/s); 0 leaves
    /// the velocity unaffected.
    pub velocity_sigma_mps: f64,
    /// Position 1-sigma the receiver reports during the jump (m); `None` when it does not notice
    /// and reports its usual sigma.
    pub reported_sigma_m: Option<f64>,
}

/// Which rear wheel a tyre event concerns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RearWheel {
    /// Rear left.
    Left,
    /// Rear right.
    Right,
    /// Both rear wheels.
    Both,
}

impl RearWheel {
    /// `[left, right]` factors: 1 for a wheel concerned, 0 otherwise.
    fn mask(self) -> [f64; 2] {
        match self {
            Self::Left => [1.0, 0.0],
            Self::Right => [0.0, 1.0],
            Self::Both => [1.0, 1.0],
        }
    }
}

/// A slow puncture: the effective radius falls linearly by `drop_m` over `duration_s`, starting
/// `start_s` after the drive's start, and stays down.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Puncture {
    /// The wheel (or both) losing pressure.
    pub wheel: RearWheel,
    /// Start (s from the drive's start, >= 0).
    pub start_s: f64,
    /// Time over which the radius falls (s, > 0).
    pub duration_s: f64,
    /// Radius lost at the end (m), 0..=0.05.
    pub drop_m: f64,
}

/// A tyre change at a stop: at the first node at or after `at_s` where the vehicle stands still,
/// the radius of `wheel` steps by `step_m` (and a puncture on it is repaired). On the paper's
/// loops the vehicle never stops, so the change never happens there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TyreChange {
    /// The wheel (or both) changed.
    pub wheel: RearWheel,
    /// Earliest time (s from the drive's start, >= 0).
    pub at_s: f64,
    /// Radius step (m), within 0.1 m: the new tyre's radius minus the old tyre's unpunctured one.
    pub step_m: f64,
}

/// Tyre events over the drive; none by default. The truth's `radius_left_m`/`radius_right_m`
/// follow them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tyres {
    /// A slow puncture.
    pub puncture: Option<Puncture>,
    /// A tyre change at a stop.
    pub change: Option<TyreChange>,
}

/// Tyre-road effects on the rear wheels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// Rough-surface micro-slip per wheel: first-order Gauss-Markov slip ratio, stationary
    /// 1-sigma (fraction of the wheel's ground speed; 0.002 = 0.2 %). Independent per wheel.
    pub micro_slip: f64,
    /// Correlation time of the micro-slip (s).
    pub micro_slip_tau_s: f64,
    /// Longitudinal slip stiffness: braking slip ratio = -(braking decel) / (g x stiffness), so
    /// 30 gives ~1 % slip at 3 m/s^2. Braking decel is the deceleration beyond coasting.
    pub slip_stiffness: f64,
    /// Relative spread of the braking slip between braking events, common to both wheels, 1-sigma.
    pub brake_slip_spread: f64,
    /// Relative spread of the braking slip between the two wheels, 1-sigma.
    pub brake_slip_differential: f64,
    /// Mean extra rolling distance of the left wheel over one bump (m): path over the bump and
    /// wheel hop. Left is the inside of the (counter-clockwise) loops.
    pub bump_extra_left_m: f64,
    /// Mean extra rolling distance of the right wheel over one bump (m).
    pub bump_extra_right_m: f64,
    /// Random part of each wheel's extra distance per bump, 1-sigma (m), independent per wheel.
    pub bump_extra_sigma_m: f64,
    /// Time over which a bump's extra distance is rolled (s).
    pub bump_duration_s: f64,
    /// Effective-radius offset on crowned sections (the straights), `[left, right]` (m).
    pub crown_radius_offset_m: [f64; 2],
}

/// Everything that defines a drive. Build with [`SimConfig::new`], [`SimConfig::random`] or
/// [`SimConfig::highway`] and adjust fields.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Which track, driving style and surface the defaults came from.
    pub scenario: Scenario,
    /// Seed of every random process.
    pub seed: u64,
    /// Drive length (s); streams cover stamps `start_ns ..= start_ns + duration`.
    pub duration_s: f64,
    /// Wheel encoder sample rate (Hz), 50..=1000.
    pub wheel_rate_hz: f64,
    /// Encoder ticks per wheel revolution, >= 10.
    pub ticks_per_rev: u32,
    /// GNSS fix and velocity rate (Hz), 1..=20.
    pub gnss_rate_hz: f64,
    /// Offset of the GNSS stamps from the wheel grid (ns), 0 <= offset < GNSS period.
    pub gnss_offset_ns: i64,
    /// Gyro sample rate (Hz), 1..=1000.
    pub gyro_rate_hz: f64,
    /// Ground-truth sample rate (Hz), 1..=1000.
    pub truth_rate_hz: f64,
    /// Stamp of the first sample (ns).
    pub start_ns: i64,
    /// ENU origin for the GNSS fixes: the paper's tracks are laid out around it in its tangent
    /// plane, routes start at it on the ellipsoid (|lat| <= 80 deg) and keep its height.
    pub origin: Geodetic,
    /// True vehicle geometry.
    pub vehicle: VehicleTruth,
    /// GNSS error model.
    pub gnss: GnssNoise,
    /// Gyro error model.
    pub gyro: GyroTruth,
    /// Windows `(start, end)` in seconds from the start where the log has no GNSS (both kinds).
    pub gnss_outages_s: Vec<(f64, f64)>,
    /// Speed profile parameters.
    pub driving: DrivingStyle,
    /// Tyre-road effects.
    pub surface: Surface,
    /// The route driven on the ellipsoid; `None` drives the scenario's paper track in the
    /// tangent plane (see the crate docs).
    pub route: Option<Route>,
    /// Multipath jumps of the GNSS fixes; none by default.
    pub gnss_jumps: Vec<GnssJump>,
    /// Slow puncture and tyre change; none by default.
    pub tyres: Tyres,
}

impl SimConfig {
    /// The scenario's defaults. Common to all: 230 s, wheels 1000 Hz with 100 ticks/rev, GNSS
    /// 10 Hz offset 0.37 ms, gyro and truth 100 Hz, origin at Stanford (37.4275, -122.1697, 30 m),
    /// track 1.6 m, radii 0.3150 / 0.3162 m, antenna over the rear axle, gyro a = 1.01,
    /// b = 0.004 rad/s, 0.01 rad/s noise, 1e-5 rad/s/sqrt(s) bias walk; GNSS 0.03 m white +
    /// 0.05 m Gauss-Markov (tau 100 s), 0.02 m/s velocity noise, reported 0.06 m / 0.02 m/s;
    /// smooth surface (0.02 % micro-slip). Per scenario see [`Scenario`]: wide lot 300 s, 0.1 %
    /// micro-slip and 1.5 / 1.2 cm bumps; commercial 350 s, 0.2 % micro-slip, 4 / 2.8 cm speed
    /// bumps and +/-20 um crown; the stress cases change only their one parameter. The route
    /// families (town, highway, stop-and-go, reversing, figure-eight) keep these sensors and set
    /// their own route, driving style, surface and duration (see [`Scenario::description`]); their
    /// routes are fixed, only the noise follows the seed. [`Scenario::Random`] is
    /// [`SimConfig::random`].
    pub fn new(scenario: Scenario, seed: u64) -> Self {
        if scenario == Scenario::Random {
            return Self::random(seed);
        }
        let smooth = Surface {
            micro_slip: 0.0002,
            micro_slip_tau_s: 0.1,
            slip_stiffness: 30.0,
            brake_slip_spread: 0.2,
            brake_slip_differential: 0.05,
            bump_extra_left_m: 0.0,
            bump_extra_right_m: 0.0,
            bump_extra_sigma_m: 0.0,
            bump_duration_s: 0.3,
            crown_radius_offset_m: [0.0, 0.0],
        };
        let mut config = Self {
            scenario,
            seed,
            duration_s: 230.0,
            wheel_rate_hz: 1000.0,
            ticks_per_rev: 100,
            gnss_rate_hz: 10.0,
            gnss_offset_ns: 370_000,
            gyro_rate_hz: 100.0,
            truth_rate_hz: 100.0,
            start_ns: 1_700_000_000_000_000_000,
            origin: Geodetic { lat_deg: 37.4275, lon_deg: -122.1697, alt_m: 30.0 },
            vehicle: VehicleTruth {
                track_m: 1.6,
                radius_left_m: 0.3150,
                radius_right_m: 0.3162,
                antenna_m: [0.0, 0.0],
            },
            gnss: GnssNoise {
                white_m: 0.03,
                markov_m: 0.05,
                markov_tau_s: 100.0,
                velocity_mps: 0.02,
                reported_sigma_m: 0.06,
                reported_sigma_mps: 0.02,
            },
            gyro: GyroTruth {
                scale: 1.01,
                bias_radps: 0.004,
                noise_radps: 0.01,
                bias_walk_radps_per_sqrt_s: 1e-5,
            },
            gnss_outages_s: Vec::new(),
            driving: scenario::driving_style(scenario),
            surface: smooth,
            route: None,
            gnss_jumps: Vec::new(),
            tyres: Tyres::default(),
        };
        match scenario {
            Scenario::Garage | Scenario::GarageBraking => {}
            Scenario::WideLot => {
                config.duration_s = 300.0;
                config.surface.micro_slip = 0.001;
                config.surface.bump_extra_left_m = 0.015;
                config.surface.bump_extra_right_m = 0.012;
                config.surface.bump_extra_sigma_m = 0.006;
            }
            Scenario::Commercial => {
                config.duration_s = 350.0;
                config.surface.micro_slip = 0.002;
                config.surface.bump_extra_left_m = 0.04;
                config.surface.bump_extra_right_m = 0.028;
                config.surface.bump_extra_sigma_m = 0.01;
                config.surface.crown_radius_offset_m = [20e-6, -20e-6];
            }
            Scenario::SpareTyre => config.vehicle.radius_right_m = 0.3150 - 0.05,
            Scenario::Ticks2000 => config.ticks_per_rev = 2000,
            Scenario::AntennaOverCg => config.vehicle.antenna_m = [1.4, 0.0],
            Scenario::GyroMiscalibrated => {
                config.gyro.scale = 1.02;
                config.gyro.bias_radps = 0.01;
            }
            Scenario::Town
            | Scenario::Highway
            | Scenario::StopAndGo
            | Scenario::Reversing
            | Scenario::FigureEight
            | Scenario::Random => scenario::family_defaults(&mut config),
        }
        config
    }

    /// Check every field: ranges as documented on each field, NaN and infinities rejected.
    /// The error is [`Error::InvalidConfig`] naming the first bad field.
    pub fn validate(&self) -> Result<(), Error> {
        fn check(ok: bool, field: &'static str, reason: &'static str) -> Result<(), Error> {
            if ok { Ok(()) } else { Err(Error::InvalidConfig { field, reason }) }
        }
        fn within(x: f64, lo: f64, hi: f64) -> bool {
            x.is_finite() && x >= lo && x <= hi
        }
        fn non_negative(x: f64) -> bool {
            x.is_finite() && x >= 0.0
        }
        check(within(self.duration_s, 0.0, 1e6), "duration_s", "must be in 0..=1e6 s")?;
        check(within(self.wheel_rate_hz, 50.0, 1000.0), "wheel_rate_hz", "must be in 50..=1000 Hz")?;
        check(self.ticks_per_rev >= 10, "ticks_per_rev", "must be at least 10")?;
        check(within(self.gnss_rate_hz, 1.0, 20.0), "gnss_rate_hz", "must be in 1..=20 Hz")?;
        check(
            (0..period_ns(self.gnss_rate_hz.clamp(1.0, 20.0))).contains(&self.gnss_offset_ns),
            "gnss_offset_ns",
            "must be in 0..GNSS period",
        )?;
        check(within(self.gyro_rate_hz, 1.0, 1000.0), "gyro_rate_hz", "must be in 1..=1000 Hz")?;
        check(within(self.truth_rate_hz, 1.0, 1000.0), "truth_rate_hz", "must be in 1..=1000 Hz")?;
        check(
            self.start_ns.checked_add(4_000_000_000_000_000).is_some(),
            "start_ns",
            "too close to the end of the i64 range",
        )?;
        check(self.origin.is_valid(), "origin", "must be finite with |lat| <= 90 deg")?;
        let v = &self.vehicle;
        check(within(v.track_m, 0.5, 3.0), "vehicle.track_m", "must be in 0.5..=3 m")?;
        check(within(v.radius_left_m, 0.1, 1.0), "vehicle.radius_left_m", "must be in 0.1..=1 m")?;
        check(within(v.radius_right_m, 0.1, 1.0), "vehicle.radius_right_m", "must be in 0.1..=1 m")?;
        check(
            v.antenna_m.iter().all(|x| within(*x, -10.0, 10.0)),
            "vehicle.antenna_m",
            "must be finite and within 10 m",
        )?;
        let g = &self.gnss;
        check(non_negative(g.white_m), "gnss.white_m", "must be finite and >= 0")?;
        check(non_negative(g.markov_m), "gnss.markov_m", "must be finite and >= 0")?;
        check(g.markov_tau_s.is_finite() && g.markov_tau_s > 0.0, "gnss.markov_tau_s", "must be > 0")?;
        check(non_negative(g.velocity_mps), "gnss.velocity_mps", "must be finite and >= 0")?;
        check(
            g.reported_sigma_m.is_finite() && g.reported_sigma_m > 0.0,
            "gnss.reported_sigma_m",
            "must be > 0",
        )?;
        check(
            g.reported_sigma_mps.is_finite() && g.reported_sigma_mps > 0.0,
            "gnss.reported_sigma_mps",
            "must be > 0",
        )?;
        let y = &self.gyro;
        check(within(y.scale, 0.5, 2.0), "gyro.scale", "must be in 0.5..=2")?;
        check(within(y.bias_radps, -1.0, 1.0), "gyro.bias_radps", "must be within 1 rad/s")?;
        check(non_negative(y.noise_radps), "gyro.noise_radps", "must be finite and >= 0")?;
        check(
            non_negative(y.bias_walk_radps_per_sqrt_s),
            "gyro.bias_walk_radps_per_sqrt_s",
            "must be finite and >= 0",
        )?;
        check(
            self.gnss_outages_s.iter().all(|(a, b)| a.is_finite() && b.is_finite() && a <= b),
            "gnss_outages_s",
            "each window must be finite with start <= end",
        )?;
        let d = &self.driving;
        check(within(d.cruise_speed_mps, 1.0, 50.0), "driving.cruise_speed_mps", "must be 1..=50 m/s")?;
        check(
            within(d.lateral_accel_mps2, 0.5, 10.0),
            "driving.lateral_accel_mps2",
            "must be in 0.5..=10 m/s^2",
        )?;
        check(
            within(d.throttle_accel_mps2, 0.1, 10.0),
            "driving.throttle_accel_mps2",
            "must be in 0.1..=10 m/s^2",
        )?;
        check(
            within(d.coast_decel_mps2, 0.05, 10.0),
            "driving.coast_decel_mps2",
            "must be in 0.05..=10 m/s^2",
        )?;
        check(within(d.brake_decel_mps2, 0.0, 10.0), "driving.brake_decel_mps2", "must be 0..=10 m/s^2")?;
        let s = &self.surface;
        check(within(s.micro_slip, 0.0, 0.1), "surface.micro_slip", "must be in 0..=0.1")?;
        check(within(s.micro_slip_tau_s, 1e-3, 100.0), "surface.micro_slip_tau_s", "must be 1e-3..=100 s")?;
        check(within(s.slip_stiffness, 1.0, 1000.0), "surface.slip_stiffness", "must be in 1..=1000")?;
        check(within(s.brake_slip_spread, 0.0, 1.0), "surface.brake_slip_spread", "must be 0..=1")?;
        check(
            within(s.brake_slip_differential, 0.0, 1.0),
            "surface.brake_slip_differential",
            "must be in 0..=1",
        )?;
        check(within(s.bump_extra_left_m, 0.0, 0.5), "surface.bump_extra_left_m", "must be 0..=0.5 m")?;
        check(within(s.bump_extra_right_m, 0.0, 0.5), "surface.bump_extra_right_m", "must be 0..=0.5 m")?;
        check(within(s.bump_extra_sigma_m, 0.0, 0.5), "surface.bump_extra_sigma_m", "must be 0..=0.5 m")?;
        check(within(s.bump_duration_s, 0.01, 2.0), "surface.bump_duration_s", "must be 0.01..=2 s")?;
        check(
            s.crown_radius_offset_m.iter().all(|x| within(*x, -0.01, 0.01)),
            "surface.crown_radius_offset_m",
            "must be within 1 cm",
        )?;
        check(within(d.reverse_speed_mps, 0.5, 5.0), "driving.reverse_speed_mps", "must be in 0.5..=5 m/s")?;
        for j in &self.gnss_jumps {
            check(
                within(j.start_s, 0.0, 1e6) && within(j.duration_s, 0.0, 1e6) && j.duration_s > 0.0,
                "gnss_jumps",
                "start must be in 0..=1e6 s and duration in (0, 1e6] s",
            )?;
            check(
                j.offset_m.iter().all(|x| within(*x, -1e4, 1e4)),
                "gnss_jumps",
                "offset must be within 10 km",
            )?;
            check(
                within(j.velocity_sigma_mps, 0.0, 100.0),
                "gnss_jumps",
                "velocity sigma must be 0..=100 m/s",
            )?;
            check(
                j.reported_sigma_m.is_none_or(|x| x.is_finite() && x > 0.0),
                "gnss_jumps",
                "reported sigma must be > 0",
            )?;
        }
        let min_radius = v.radius_left_m.min(v.radius_right_m);
        if let Some(p) = &self.tyres.puncture {
            check(
                within(p.start_s, 0.0, 1e6) && within(p.duration_s, 0.0, 1e6) && p.duration_s > 0.0,
                "tyres.puncture",
                "start must be in 0..=1e6 s and duration in (0, 1e6] s",
            )?;
            check(within(p.drop_m, 0.0, 0.05), "tyres.puncture", "drop must be in 0..=0.05 m")?;
        }
        if let Some(c) = &self.tyres.change {
            check(within(c.at_s, 0.0, 1e6), "tyres.change", "time must be in 0..=1e6 s")?;
            check(
                within(c.step_m, -0.1, 0.1) && min_radius + c.step_m.min(0.0) >= 0.1,
                "tyres.change",
                "step must be within 0.1 m and leave a radius of at least 0.1 m",
            )?;
        }
        if let Some(route) = &self.route {
            route.check()?;
            check(
                self.origin.lat_deg.abs() <= 80.0,
                "origin",
                "a route must start within 80 deg of the equator",
            )?;
            let top_mps = route.legs.iter().fold(d.cruise_speed_mps, |top, leg| match leg {
                Leg::Cruise { speed_mps } => top.max(*speed_mps),
                _ => top,
            });
            let drive_m = if route.closed { self.duration_s * top_mps } else { route.length_m() };
            check(drive_m <= 1e7, "route.legs", "the drive must be at most 10,000 km")?;
        }
        Ok(())
    }
}

/// Ground truth of the rear-axle centre at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthSample {
    /// Time (ns).
    pub stamp_ns: i64,
    /// East position of the rear-axle centre in the ENU tangent plane at `origin` (m). On a route
    /// this is the projection of the geodetic truth (`lat_deg`, `lon_deg`, `alt_m`) into that
    /// plane; far from the origin the plane and the Earth part (see the crate docs).
    pub east_m: f64,
    /// North position of the rear-axle centre in the tangent plane at `origin` (m).
    pub north_m: f64,
    /// Yaw (rad, counter-clockwise from local east at the vehicle), unwrapped and continuous. On a
    /// route it differs from the direction in the origin's tangent plane by the meridian
    /// convergence (about (lon - lon0) sin(lat)), and `yaw_rate_radps` integrates to it only up to
    /// that convergence: the yaw rate is the body's rotation over the ground.
    pub yaw_rad: f64,
    /// Signed forward speed of the rear-axle centre (m/s): negative when reversing.
    pub speed_mps: f64,
    /// Yaw rate (rad/s, positive turning left): path curvature x signed speed, what an ideal
    /// gyro sees (Earth rotation left out).
    pub yaw_rate_radps: f64,
    /// Path length driven since the start (m), forwards and backwards alike.
    pub distance_m: f64,
    /// Momentary effective rear-left radius (m): road crown, puncture and tyre change included.
    pub radius_left_m: f64,
    /// Momentary effective rear-right radius (m): road crown, puncture and tyre change included.
    pub radius_right_m: f64,
    /// The gyro's bias at this instant (rad/s, `r_meas = a r + b`): its configured value plus
    /// its random walk so far (what a dead reckoning "with the true gyro" starts from).
    pub gyro_bias_radps: f64,
    /// Latitude of the rear-axle centre (deg, WGS-84). On the paper's tracks computed from the
    /// tangent-plane point (`east_m`, `north_m`, up 0), exactly (closed form, equal to
    /// [`EnuFrame::geodetic_from_east_north`] to 1e-12 deg and 0.1 um).
    pub lat_deg: f64,
    /// Longitude of the rear-axle centre (deg, WGS-84, continuous: not wrapped at +-180).
    pub lon_deg: f64,
    /// Height of the rear-axle centre above the ellipsoid (m): the origin's on a route.
    pub alt_m: f64,
}

/// One item of the simulated log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimEvent {
    /// A sensor measurement, as a filter would take it.
    Measurement(Stamped<Measurement>),
    /// Ground truth.
    Truth(TruthSample),
}

impl SimEvent {
    /// The event's stamp (ns).
    pub fn stamp_ns(&self) -> i64 {
        match self {
            Self::Measurement(m) => m.stamp_ns,
            Self::Truth(t) => t.stamp_ns,
        }
    }
}

fn period_ns(rate_hz: f64) -> i64 {
    libm::round(1e9 / rate_hz) as i64
}

/// Seed of an independent random stream.
fn stream_seed(seed: u64, stream: u64) -> u64 {
    seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03).rotate_left(17)
}

/// Smooth 0 -> 1 ramp over x in [0, 1].
fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

#[derive(Clone, Copy, Debug)]
struct ActiveBump {
    start_ns: i64,
    left_m: f64,
    right_m: f64,
}

/// Physics state on a node of the 1 ms grid.
#[derive(Clone, Debug)]
struct Node {
    /// Offset from the start (ns), a multiple of NODE_NS.
    t_ns: i64,
    /// Cumulative arc length on the track (m).
    s_m: f64,
    /// Cumulative true wheel angles (rad).
    angle_left_rad: f64,
    angle_right_rad: f64,
    /// Slip ratios held over the cell that starts at this node.
    slip_left: f64,
    slip_right: f64,
    /// Effective radii held over the cell (m).
    radius_left_m: f64,
    radius_right_m: f64,
    /// Plane yaw and signed distance at the node (routes only).
    yaw_rad: f64,
    signed_s_m: f64,
}

/// Stream indices in tie-break order for equal stamps.
const TRUTH: usize = 0;
const WHEELS: usize = 1;
const GYRO: usize = 2;
const GNSS: usize = 3;

/// A route laid out on the ellipsoid with its time plan.
#[derive(Debug)]
struct RouteCourse {
    track: Track,
    plan: Plan,
    earth: earth::Earth,
    /// Bump positions along the unrolled route (m), sorted.
    bumps_m: Vec<f64>,
    /// First bump not yet reached.
    next_bump: usize,
}

/// The path and how it is driven.
#[derive(Debug)]
enum Course {
    /// A paper track in the tangent plane, speed a function of the place on the lap.
    Paper { track: Track, profile: SpeedProfile, bumps_m: Vec<f64> },
    /// A route on the ellipsoid.
    Route(Box<RouteCourse>),
}

/// Seconds from the start of an offset in ns.
fn seconds(t_ns: i64) -> f64 {
    t_ns as f64 * 1e-9
}

/// The streaming simulator: an iterator of [`SimEvent`] in non-decreasing stamp order (truth,
/// wheels, gyro, GNSS fix, GNSS velocity at equal stamps). Memory does not grow with the
/// events; a route's plan and layout are precomputed (see the crate docs).
///
/// Stream `k`-th stamps are `start_ns + offset + k * period_ns`, `period_ns = round(1e9 / rate)`,
/// offset 0 except GNSS (`gnss_offset_ns`), up to and including `start_ns + duration`.
/// Wheel angles are encoder readings: `floor((angle + phase) / tick) * tick` with
/// `tick = 2 pi / ticks_per_rev` and a random `phase` in `[0, tick)` per wheel, so the first
/// reading is 0, every reading is a whole number of ticks and the error lies in `(phase - tick,
/// phase]`. GNSS epochs inside an outage are dropped after their noise is drawn, so an outage
/// changes nothing else in the log.
#[derive(Debug)]
pub struct Simulator {
    config: SimConfig,
    course: Course,
    frame: EnuFrame,
    /// The origin in ECEF (m) and the tangent plane's axes in ECEF (the truth's geodetic
    /// position on the paper's tracks).
    origin_ecef_m: Vector3<f64>,
    ecef_from_enu: Matrix3<f64>,
    end_ns: i64,
    periods_ns: [i64; 4],
    offsets_ns: [i64; 4],
    counts: [i64; 4],
    pending: VecDeque<SimEvent>,
    node: Node,
    s_start_m: f64,
    bumps: Vec<ActiveBump>,
    micro_left: f64,
    micro_right: f64,
    braking: bool,
    brake_factor: [f64; 2],
    surface_rng: Rng,
    brake_rng: Rng,
    bump_rng: Rng,
    encoder_phase_rad: [f64; 2],
    gyro_rng: Rng,
    gyro_bias_radps: f64,
    gnss_rng: Rng,
    gnss_markov_m: [f64; 2],
    jump_rng: Rng,
    /// Node time at which the tyre change happened (ns), once it has.
    tyre_changed_ns: Option<i64>,
}

impl Simulator {
    /// Validate `config` and set up the drive.
    pub fn new(config: SimConfig) -> Result<Self, Error> {
        config.validate()?;
        let course = match &config.route {
            None => {
                let layout = scenario::layout(config.scenario);
                let track = Track::from_polygon(&layout.vertices, layout.radius_m, layout.clothoid_m)?;
                let profile = SpeedProfile::new(&track, &config.driving);
                let bumps_m = layout.bump_fractions.iter().map(|f| f * track.length_m()).collect();
                Course::Paper { track, profile, bumps_m }
            }
            Some(route) => Course::Route(Box::new(route_course(route, &config)?)),
        };
        let frame = EnuFrame::new(config.origin);
        let end_ns = libm::round(config.duration_s * 1e9) as i64;
        let periods_ns = [
            period_ns(config.truth_rate_hz),
            period_ns(config.wheel_rate_hz),
            period_ns(config.gyro_rate_hz),
            period_ns(config.gnss_rate_hz),
        ];
        let seed = config.seed;
        let mut surface_rng = Rng::new(stream_seed(seed, 1));
        let mut phase_rng = Rng::new(stream_seed(seed, 4));
        let tick = core::f64::consts::TAU / f64::from(config.ticks_per_rev);
        let encoder_phase_rad = [phase_rng.uniform() * tick, phase_rng.uniform() * tick];
        let micro_left = config.surface.micro_slip * surface_rng.normal();
        let micro_right = config.surface.micro_slip * surface_rng.normal();
        let s_start_m = match &course {
            Course::Paper { track, .. } => track.start_s_m(),
            Course::Route(_) => 0.0,
        };
        let (yaw_rad, signed_s_m) = match &course {
            Course::Paper { .. } => (0.0, 0.0),
            Course::Route(r) => {
                let pose = r.track.pose(0.0);
                (pose.yaw_rad, pose.signed_s_m)
            }
        };
        let mut sim = Self {
            course,
            frame,
            origin_ecef_m: wsnav_core::geo::ecef_from_geodetic(&config.origin),
            ecef_from_enu: frame.ecef_from_enu_rotation(),
            end_ns,
            periods_ns,
            offsets_ns: [0, 0, 0, config.gnss_offset_ns],
            counts: [0; 4],
            pending: VecDeque::with_capacity(2),
            node: Node {
                t_ns: 0,
                s_m: s_start_m,
                angle_left_rad: 0.0,
                angle_right_rad: 0.0,
                slip_left: 0.0,
                slip_right: 0.0,
                radius_left_m: config.vehicle.radius_left_m,
                radius_right_m: config.vehicle.radius_right_m,
                yaw_rad,
                signed_s_m,
            },
            s_start_m,
            bumps: Vec::new(),
            micro_left,
            micro_right,
            braking: false,
            brake_factor: [1.0, 1.0],
            surface_rng,
            brake_rng: Rng::new(stream_seed(seed, 2)),
            bump_rng: Rng::new(stream_seed(seed, 3)),
            encoder_phase_rad,
            gyro_rng: Rng::new(stream_seed(seed, 5)),
            gyro_bias_radps: config.gyro.bias_radps,
            gnss_rng: Rng::new(stream_seed(seed, 6)),
            gnss_markov_m: [0.0; 2],
            jump_rng: Rng::new(stream_seed(seed, 7)),
            tyre_changed_ns: None,
            config,
        };
        let m = sim.config.gnss.markov_m;
        sim.gnss_markov_m = [m * sim.gnss_rng.normal(), m * sim.gnss_rng.normal()];
        sim.update_cell();
        Ok(sim)
    }

    /// The configuration this drive was built from.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Length of one lap of the scenario's track or route (m); of the whole route when it is
    /// open.
    pub fn lap_length_m(&self) -> f64 {
        match &self.course {
            Course::Paper { track, .. } => track.length_m(),
            Course::Route(r) => r.track.length_m(),
        }
    }

    /// Time from the start until the vehicle comes to rest at the end of an open route (s);
    /// `None` on a paper track, and later than any drive on a closed route.
    pub fn route_arrival_s(&self) -> Option<f64> {
        match &self.course {
            Course::Paper { .. } => None,
            Course::Route(r) => Some(r.plan.arrival_s()),
        }
    }

    /// Radius offsets `[left, right]` (m) of the tyre events at node time `t_ns`, or `None`
    /// without tyre events (so the paper's drives do not even add zeros).
    fn tyre_offsets_m(&self, t_ns: i64) -> Option<[f64; 2]> {
        let tyres = self.config.tyres;
        if tyres.puncture.is_none() && tyres.change.is_none() {
            return None;
        }
        let mut offsets = [0.0, 0.0];
        let changed = match (tyres.change, self.tyre_changed_ns) {
            (Some(c), Some(_)) => c.wheel.mask(),
            _ => [0.0, 0.0],
        };
        if let Some(p) = tyres.puncture {
            let f = ((seconds(t_ns) - p.start_s) / p.duration_s).clamp(0.0, 1.0);
            let mask = p.wheel.mask();
            for i in 0..2 {
                // A changed tyre is a new one: its puncture is gone.
                offsets[i] -= p.drop_m * f * mask[i] * (1.0 - changed[i]);
            }
        }
        if let Some(c) = tyres.change {
            for i in 0..2 {
                offsets[i] += c.step_m * changed[i];
            }
        }
        Some(offsets)
    }

    /// Slip ratios and radii for the cell starting at the current node.
    fn update_cell(&mut self) {
        let surface = self.config.surface;
        let (on_straight, accel, standing) = match &self.course {
            Course::Paper { track, profile, .. } => {
                let pose = track.pose(self.node.s_m);
                let (_, accel) = profile.speed_accel(self.node.s_m);
                (pose.on_straight, accel, false)
            }
            Course::Route(r) => {
                let motion = r.plan.at(seconds(self.node.t_ns));
                (r.track.pose(self.node.s_m).on_straight, motion.accel_mps2, motion.speed_mps == 0.0)
            }
        };
        let braking_decel = -accel - self.config.driving.coast_decel_mps2;
        let is_braking = braking_decel > 1e-6;
        if is_braking && !self.braking {
            let common = 1.0 + surface.brake_slip_spread * self.brake_rng.normal();
            let dl = surface.brake_slip_differential * self.brake_rng.normal();
            let dr = surface.brake_slip_differential * self.brake_rng.normal();
            self.brake_factor = [(common + dl).max(0.0), (common + dr).max(0.0)];
        }
        self.braking = is_braking;
        let brake_slip =
            if is_braking { -braking_decel / (GRAVITY_MPS2 * surface.slip_stiffness) } else { 0.0 };
        self.node.slip_left = self.micro_left + brake_slip * self.brake_factor[0];
        self.node.slip_right = self.micro_right + brake_slip * self.brake_factor[1];
        let crown = if on_straight { surface.crown_radius_offset_m } else { [0.0, 0.0] };
        self.node.radius_left_m = self.config.vehicle.radius_left_m + crown[0];
        self.node.radius_right_m = self.config.vehicle.radius_right_m + crown[1];
        if let Some(change) = self.config.tyres.change
            && self.tyre_changed_ns.is_none()
            && standing
            && seconds(self.node.t_ns) >= change.at_s
        {
            self.tyre_changed_ns = Some(self.node.t_ns);
        }
        if let Some([l, r]) = self.tyre_offsets_m(self.node.t_ns) {
            self.node.radius_left_m += l;
            self.node.radius_right_m += r;
        }
    }

    /// Wheel angle increments (rad) over `[t0, t1]` from bumps.
    fn bump_increments(&self, t0_ns: i64, t1_ns: i64) -> (f64, f64) {
        let dur_ns = self.config.surface.bump_duration_s * 1e9;
        let (mut l, mut r) = (0.0, 0.0);
        for b in &self.bumps {
            let f0 = smoothstep((t0_ns - b.start_ns) as f64 / dur_ns);
            let f1 = smoothstep((t1_ns - b.start_ns) as f64 / dur_ns);
            l += b.left_m * (f1 - f0);
            r += b.right_m * (f1 - f0);
        }
        (l / self.node.radius_left_m, r / self.node.radius_right_m)
    }

    /// Arc length, wheel angles, plane yaw and signed distance at offset `t_ns` within the
    /// current cell (`t_ns >= node`). The last two are the node's on a paper track.
    fn state_at(&self, t_ns: i64) -> (f64, f64, f64, f64, f64) {
        let n = &self.node;
        if t_ns == n.t_ns {
            return (n.s_m, n.angle_left_rad, n.angle_right_rad, n.yaw_rad, n.signed_s_m);
        }
        let half = 0.5 * self.config.vehicle.track_m;
        let (bl, br) = self.bump_increments(n.t_ns, t_ns);
        match &self.course {
            Course::Paper { track, profile, .. } => {
                let dt_s = (t_ns - n.t_ns) as f64 * 1e-9;
                let s1 = profile.advance(n.s_m, dt_s);
                let ds = s1 - n.s_m;
                let dyaw = track.pose(s1).yaw_rad - track.pose(n.s_m).yaw_rad;
                let left = n.angle_left_rad + (ds - half * dyaw) * (1.0 + n.slip_left) / n.radius_left_m + bl;
                let right =
                    n.angle_right_rad + (ds + half * dyaw) * (1.0 + n.slip_right) / n.radius_right_m + br;
                (s1, left, right, n.yaw_rad, n.signed_s_m)
            }
            Course::Route(r) => {
                let s1 = r.plan.at(seconds(t_ns)).s_m;
                let pose = r.track.pose(s1);
                let ds = pose.signed_s_m - n.signed_s_m;
                let dyaw = pose.yaw_rad - n.yaw_rad;
                let left = n.angle_left_rad + (ds - half * dyaw) * (1.0 + n.slip_left) / n.radius_left_m + bl;
                let right =
                    n.angle_right_rad + (ds + half * dyaw) * (1.0 + n.slip_right) / n.radius_right_m + br;
                (s1, left, right, pose.yaw_rad, pose.signed_s_m)
            }
        }
    }

    /// A new bump's extra rolling distances `(left, right)` (m).
    fn draw_bump(&mut self) -> (f64, f64) {
        let sf = self.config.surface;
        let left_m = (sf.bump_extra_left_m + sf.bump_extra_sigma_m * self.bump_rng.normal()).max(0.0);
        let right_m = (sf.bump_extra_right_m + sf.bump_extra_sigma_m * self.bump_rng.normal()).max(0.0);
        (left_m, right_m)
    }

    /// Step the physics grid to the last node at or before `t_ns`.
    fn advance_nodes(&mut self, t_ns: i64) {
        while self.node.t_ns + NODE_NS <= t_ns {
            let t1 = self.node.t_ns + NODE_NS;
            let (s1, left, right, yaw, signed) = self.state_at(t1);
            let s0 = self.node.s_m;
            self.node.t_ns = t1;
            self.node.s_m = s1;
            self.node.angle_left_rad = left;
            self.node.angle_right_rad = right;
            self.node.yaw_rad = yaw;
            self.node.signed_s_m = signed;
            let dur_ns = (self.config.surface.bump_duration_s * 1e9) as i64;
            self.bumps.retain(|b| t1 - b.start_ns < dur_ns);
            let mut reached = 0;
            match &mut self.course {
                Course::Paper { track, bumps_m, .. } => {
                    let lap = track.length_m();
                    reached =
                        bumps_m.iter().filter(|&&b| floor((s1 - b) / lap) > floor((s0 - b) / lap)).count();
                }
                Course::Route(r) => {
                    while r.bumps_m.get(r.next_bump).is_some_and(|&b| b < s1) {
                        r.next_bump += 1;
                        reached += 1;
                    }
                }
            }
            for _ in 0..reached {
                let (left_m, right_m) = self.draw_bump();
                self.bumps.push(ActiveBump { start_ns: t1, left_m, right_m });
            }
            let surface = self.config.surface;
            let phi = exp(-(NODE_NS as f64 * 1e-9) / surface.micro_slip_tau_s);
            let q = surface.micro_slip * sqrt(1.0 - phi * phi);
            self.micro_left = phi * self.micro_left + q * self.surface_rng.normal();
            self.micro_right = phi * self.micro_right + q * self.surface_rng.normal();
            self.update_cell();
        }
    }

    /// The truth at `t_ns`, arc length `s_m`; with `placed` false (for the gyro) the position
    /// fields that cost a geodetic conversion are NaN.
    fn truth_at(&self, t_ns: i64, s_m: f64, placed: bool) -> TruthSample {
        let unplaced = Geodetic { lat_deg: f64::NAN, lon_deg: f64::NAN, alt_m: f64::NAN };
        match &self.course {
            Course::Paper { track, profile, .. } => {
                let pose = track.pose(s_m);
                let (speed_mps, _) = profile.speed_accel(s_m);
                let geo = if placed {
                    // The plane point, as EnuFrame::geodetic_from_east_north has it, converted
                    // in closed form (the iteration there costs a fifth of a paper drive).
                    let p = self.origin_ecef_m
                        + self.ecef_from_enu * Vector3::new(pose.east_m, pose.north_m, 0.0);
                    let (lat_deg, lon_deg, alt_m) = earth::geodetic_from_ecef(p.x, p.y, p.z);
                    Geodetic { lat_deg, lon_deg, alt_m }
                } else {
                    unplaced
                };
                TruthSample {
                    stamp_ns: self.config.start_ns + t_ns,
                    east_m: pose.east_m,
                    north_m: pose.north_m,
                    yaw_rad: pose.yaw_rad,
                    speed_mps,
                    yaw_rate_radps: pose.curvature_per_m * speed_mps,
                    distance_m: s_m - self.s_start_m,
                    radius_left_m: self.node.radius_left_m,
                    radius_right_m: self.node.radius_right_m,
                    gyro_bias_radps: self.gyro_bias_radps,
                    lat_deg: geo.lat_deg,
                    lon_deg: geo.lon_deg,
                    alt_m: geo.alt_m,
                }
            }
            Course::Route(r) => {
                let motion = r.plan.at(seconds(t_ns));
                let pose = r.track.pose(s_m);
                let speed_mps = if pose.reverse { -motion.speed_mps } else { motion.speed_mps };
                let (geo, enu, gamma_rad) = if placed {
                    let on_earth = r.earth.at(&r.track, s_m);
                    let geo = Geodetic {
                        lat_deg: on_earth.lat_rad.to_degrees(),
                        lon_deg: on_earth.lon_rad.to_degrees(),
                        alt_m: self.config.origin.alt_m,
                    };
                    (geo, self.frame.enu_from_geodetic(&geo), on_earth.gamma_rad)
                } else {
                    (unplaced, Vector3::repeat(f64::NAN), f64::NAN)
                };
                TruthSample {
                    stamp_ns: self.config.start_ns + t_ns,
                    east_m: enu.x,
                    north_m: enu.y,
                    yaw_rad: pose.yaw_rad + gamma_rad,
                    speed_mps,
                    yaw_rate_radps: pose.curvature_per_m * speed_mps,
                    distance_m: s_m,
                    radius_left_m: self.node.radius_left_m,
                    radius_right_m: self.node.radius_right_m,
                    gyro_bias_radps: self.gyro_bias_radps,
                    lat_deg: geo.lat_deg,
                    lon_deg: geo.lon_deg,
                    alt_m: geo.alt_m,
                }
            }
        }
    }

    fn in_outage(&self, t_ns: i64) -> bool {
        let t_s = t_ns as f64 * 1e-9;
        self.config.gnss_outages_s.iter().any(|&(a, b)| t_s >= a && t_s <= b)
    }

    /// The multipath jump active at `t_ns`, if any (the first listed when several overlap).
    fn jump_at(&self, t_ns: i64) -> Option<GnssJump> {
        let t_s = seconds(t_ns);
        self.config.gnss_jumps.iter().find(|j| t_s >= j.start_s && t_s <= j.start_s + j.duration_s).copied()
    }

    /// Produce the events of `stream` at offset `t_ns` into `pending`.
    fn emit(&mut self, stream: usize, t_ns: i64) {
        self.advance_nodes(t_ns);
        let (s_m, left, right, _, _) = self.state_at(t_ns);
        let stamp_ns = self.config.start_ns + t_ns;
        let measurement = |value| SimEvent::Measurement(Stamped { stamp_ns, value });
        match stream {
            TRUTH => self.pending.push_back(SimEvent::Truth(self.truth_at(t_ns, s_m, true))),
            WHEELS => {
                let tick = core::f64::consts::TAU / f64::from(self.config.ticks_per_rev);
                let quantise = |angle: f64, phase: f64| floor((angle + phase) / tick) * tick;
                self.pending.push_back(measurement(Measurement::Wheels(WheelSample::Angles {
                    left_rad: quantise(left, self.encoder_phase_rad[0]),
                    right_rad: quantise(right, self.encoder_phase_rad[1]),
                })));
            }
            GYRO => {
                let truth = self.truth_at(t_ns, s_m, false);
                let g = self.config.gyro;
                let dt_s = self.periods_ns[GYRO] as f64 * 1e-9;
                if self.counts[GYRO] > 0 {
                    self.gyro_bias_radps +=
                        g.bias_walk_radps_per_sqrt_s * sqrt(dt_s) * self.gyro_rng.normal();
                }
                let yaw_rate_radps = g.scale * truth.yaw_rate_radps
                    + self.gyro_bias_radps
                    + g.noise_radps * self.gyro_rng.normal();
                self.pending.push_back(measurement(Measurement::Gyro { yaw_rate_radps }));
            }
            _ => {
                let truth = self.truth_at(t_ns, s_m, true);
                let g = self.config.gnss;
                if self.counts[GNSS] > 0 {
                    let dt_s = self.periods_ns[GNSS] as f64 * 1e-9;
                    let phi = exp(-dt_s / g.markov_tau_s);
                    let q = g.markov_m * sqrt(1.0 - phi * phi);
                    for m in &mut self.gnss_markov_m {
                        *m = phi * *m + q * self.gnss_rng.normal();
                    }
                }
                let noise: [f64; 5] = core::array::from_fn(|_| self.gnss_rng.normal());
                let jump = self.jump_at(t_ns);
                // Drawn whether or not the epoch is sent, so an outage changes nothing after it.
                let jump_noise = match jump {
                    Some(j) if j.velocity_sigma_mps > 0.0 => [
                        j.velocity_sigma_mps * self.jump_rng.normal(),
                        j.velocity_sigma_mps * self.jump_rng.normal(),
                    ],
                    _ => [0.0, 0.0],
                };
                if self.in_outage(t_ns) {
                    return;
                }
                let [lx, ly] = self.config.vehicle.antenna_m;
                let (c, s) = (cos(truth.yaw_rad), sin(truth.yaw_rad));
                let up = 2.0 * g.white_m * noise[2];
                let offset_m = jump.map_or([0.0, 0.0], |j| j.offset_m);
                let position = match &self.course {
                    Course::Paper { .. } => {
                        // In the tangent plane, in the order of additions the paper's drives were
                        // recorded with (they stay bit-identical).
                        let mut east =
                            truth.east_m + c * lx - s * ly + self.gnss_markov_m[0] + g.white_m * noise[0];
                        let mut north =
                            truth.north_m + s * lx + c * ly + self.gnss_markov_m[1] + g.white_m * noise[1];
                        if jump.is_some() {
                            east += offset_m[0];
                            north += offset_m[1];
                        }
                        self.frame.geodetic_from_enu(&Vector3::new(east, north, up))
                    }
                    Course::Route(_) => {
                        // In the local east/north/up at the rear-axle centre.
                        let east =
                            c * lx - s * ly + self.gnss_markov_m[0] + g.white_m * noise[0] + offset_m[0];
                        let north =
                            s * lx + c * ly + self.gnss_markov_m[1] + g.white_m * noise[1] + offset_m[1];
                        let here =
                            Geodetic { lat_deg: truth.lat_deg, lon_deg: truth.lon_deg, alt_m: truth.alt_m };
                        EnuFrame::new(here).geodetic_from_enu(&Vector3::new(east, north, up))
                    }
                };
                let sigma_m = jump.and_then(|j| j.reported_sigma_m).unwrap_or(g.reported_sigma_m);
                self.pending.push_back(measurement(Measurement::GnssFix(GnssFix {
                    position,
                    sigma_east_m: sigma_m,
                    sigma_north_m: sigma_m,
                })));
                // Antenna velocity over ground: R(yaw) [v - r ly, r lx].
                let (v, r) = (truth.speed_mps, truth.yaw_rate_radps);
                let (bx, by) = (v - r * ly, r * lx);
                let mut east_mps = c * bx - s * by + g.velocity_mps * noise[3];
                let mut north_mps = s * bx + c * by + g.velocity_mps * noise[4];
                if jump.is_some_and(|j| j.velocity_sigma_mps > 0.0) {
                    east_mps += jump_noise[0];
                    north_mps += jump_noise[1];
                }
                self.pending.push_back(measurement(Measurement::GnssVelocity(GnssVelocity {
                    east_mps,
                    north_mps,
                    sigma_mps: g.reported_sigma_mps,
                })));
            }
        }
    }
}

/// Lay a route out and plan its drive.
fn route_course(route: &Route, config: &SimConfig) -> Result<RouteCourse, Error> {
    let (track, marks) = Track::from_legs(route.start_yaw_rad, &route.legs, route.closed)?;
    let top_mps = marks.cruise.iter().map(|c| c.1).fold(config.driving.cruise_speed_mps, f64::max);
    // A bound on the distance driven (a closed route is unrolled that far).
    let distance_m = config.duration_s * top_mps + 1.0;
    let plan = Plan::new(&track, &marks, &config.driving, route.start_at_rest, distance_m);
    let total_m = plan.total_m();
    let origin = config.origin;
    let earth = earth::Earth::new(
        &track,
        origin.lat_deg.to_radians(),
        origin.lon_deg.to_radians(),
        origin.alt_m,
        total_m,
    );
    let lap_m = track.length_m();
    let laps = if track.closed() { libm::round(total_m / lap_m) as usize } else { 1 };
    let bumps_m = (0..laps).flat_map(|lap| marks.bumps.iter().map(move |b| lap as f64 * lap_m + b)).collect();
    Ok(RouteCourse { track, plan, earth, bumps_m, next_bump: 0 })
}

impl Iterator for Simulator {
    type Item = SimEvent;

    fn next(&mut self) -> Option<SimEvent> {
        loop {
            if let Some(event) = self.pending.pop_front() {
                return Some(event);
            }
            let mut best: Option<(i64, usize)> = None;
            for stream in 0..4 {
                let t = self.offsets_ns[stream] + self.counts[stream] * self.periods_ns[stream];
                if t <= self.end_ns && best.is_none_or(|(bt, _)| t < bt) {
                    best = Some((t, stream));
                }
            }
            let (t_ns, stream) = best?;
            self.emit(stream, t_ns);
            self.counts[stream] += 1;
        }
    }
}

/// A whole drive in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Drive {
    /// The configuration it was simulated from.
    pub config: SimConfig,
    /// All measurements in stamp order.
    pub measurements: Vec<Stamped<Measurement>>,
    /// Ground truth at `truth_rate_hz`, in stamp order.
    pub truth: Vec<TruthSample>,
}

/// Run a [`Simulator`] to the end and collect its events.
pub fn simulate(config: SimConfig) -> Result<Drive, Error> {
    let sim = Simulator::new(config.clone())?;
    let mut measurements = Vec::new();
    let mut truth = Vec::new();
    for event in sim {
        match event {
            SimEvent::Measurement(m) => measurements.push(m),
            SimEvent::Truth(t) => truth.push(t),
        }
    }
    Ok(Drive { config, measurements, truth })
}

impl Drive {
    /// Truth at `stamp_ns`, linearly interpolated between the neighbouring samples (yaw is
    /// unwrapped, so this is safe); `None` outside the drive. Radii are the earlier sample's.
    pub fn truth_at(&self, stamp_ns: i64) -> Option<TruthSample> {
        let i = self.truth.partition_point(|t| t.stamp_ns <= stamp_ns);
        if i == 0 {
            return None;
        }
        let a = self.truth[i - 1];
        if a.stamp_ns == stamp_ns {
            return Some(a);
        }
        let b = *self.truth.get(i)?;
        let w = (stamp_ns - a.stamp_ns) as f64 / (b.stamp_ns - a.stamp_ns) as f64;
        let lerp = |x: f64, y: f64| x + w * (y - x);
        Some(TruthSample {
            stamp_ns,
            east_m: lerp(a.east_m, b.east_m),
            north_m: lerp(a.north_m, b.north_m),
            yaw_rad: lerp(a.yaw_rad, b.yaw_rad),
            speed_mps: lerp(a.speed_mps, b.speed_mps),
            yaw_rate_radps: lerp(a.yaw_rate_radps, b.yaw_rate_radps),
            distance_m: lerp(a.distance_m, b.distance_m),
            radius_left_m: a.radius_left_m,
            radius_right_m: a.radius_right_m,
            gyro_bias_radps: a.gyro_bias_radps,
            lat_deg: lerp(a.lat_deg, b.lat_deg),
            lon_deg: lerp(a.lon_deg, b.lon_deg),
            alt_m: lerp(a.alt_m, b.alt_m),
        })
    }

    /// Time from the first to the last truth sample (s).
    pub fn duration_s(&self) -> f64 {
        match (self.truth.first(), self.truth.last()) {
            (Some(a), Some(b)) => (b.stamp_ns - a.stamp_ns) as f64 * 1e-9,
            _ => 0.0,
        }
    }

    /// Path length driven (m).
    pub fn distance_m(&self) -> f64 {
        self.truth.last().map_or(0.0, |t| t.distance_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wsnav_core::measurement::Measurement as M;

    fn short(scenario: Scenario, seed: u64, duration_s: f64) -> SimConfig {
        let mut c = SimConfig::new(scenario, seed);
        c.duration_s = duration_s;
        c
    }

    fn bits(e: &SimEvent) -> Vec<u64> {
        let mut v = std::vec![e.stamp_ns() as u64];
        match e {
            SimEvent::Truth(t) => {
                v.extend([t.east_m, t.north_m, t.yaw_rad, t.speed_mps].map(f64::to_bits));
            }
            SimEvent::Measurement(m) => match m.value {
                M::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                    v.extend([left_rad.to_bits(), right_rad.to_bits()]);
                }
                M::Wheels(WheelSample::Rates { .. } | WheelSample::Speeds { .. }) => v.push(1),
                M::GnssFix(f) => {
                    v.extend([f.position.lat_deg, f.position.lon_deg, f.position.alt_m].map(f64::to_bits));
                }
                M::GnssVelocity(g) => v.extend([g.east_mps, g.north_mps].map(f64::to_bits)),
                M::GnssSpeed(g) => v.push(g.speed_mps.to_bits()),
                M::Gyro { yaw_rate_radps } => v.push(yaw_rate_radps.to_bits()),
            },
        }
        v
    }

    #[test]
    fn scenario_names_round_trip() {
        for s in Scenario::ALL {
            assert_eq!(Scenario::from_name(s.name()), Some(s));
            assert!(!s.description().is_empty());
            Simulator::new(short(s, 1, 1.0)).unwrap();
        }
        assert_eq!(Scenario::from_name("nope"), None);
    }

    #[test]
    fn distances_and_durations() {
        for (s, km) in [
            (Scenario::Garage, 2.02),
            (Scenario::GarageBraking, 2.1),
            (Scenario::Commercial, 4.07),
            (Scenario::WideLot, 2.8),
        ] {
            let mut c = SimConfig::new(s, 3);
            c.truth_rate_hz = 10.0;
            c.wheel_rate_hz = 50.0;
            c.gyro_rate_hz = 1.0;
            c.gnss_rate_hz = 1.0;
            let sim = Simulator::new(c.clone()).unwrap();
            let lap = sim.lap_length_m();
            let d = simulate(c).unwrap();
            let (heading_error, distance_error) = wheel_errors_of(&d);
            std::println!(
                "{}: wheel heading error {heading_error:.4} rad, wheel distance error {distance_error:.3} m",
                s.name()
            );
            let vmin = d.truth.iter().map(|t| t.speed_mps).fold(f64::MAX, f64::min);
            let vmax = d.truth.iter().map(|t| t.speed_mps).fold(0.0, f64::max);
            std::println!(
                "{}: lap {lap:.1} m, {:.1} m in {:.1} s, speed {vmin:.2}..{vmax:.2} m/s",
                s.name(),
                d.distance_m(),
                d.duration_s()
            );
            assert!((d.distance_m() / 1000.0 - km).abs() < 0.15 * km, "{}", d.distance_m());
        }
    }

    fn take(config: SimConfig, n: usize) -> Vec<SimEvent> {
        Simulator::new(config).unwrap().take(n).collect()
    }

    #[test]
    fn same_seed_same_drive_other_seed_differs() {
        let a = take(short(Scenario::Commercial, 11, 20.0), 6000);
        let b = take(short(Scenario::Commercial, 11, 20.0), 6000);
        assert_eq!(a.len(), 6000);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(bits(x), bits(y));
        }
        let c = take(short(Scenario::Commercial, 12, 20.0), 6000);
        let differing = a.iter().zip(&c).filter(|(x, y)| bits(x) != bits(y)).count();
        assert!(differing > 1000, "{differing}");
    }

    #[test]
    fn stamps_are_ordered_and_on_their_grids() {
        let c = short(Scenario::Garage, 5, 3.0);
        let start = c.start_ns;
        let events = take(c, usize::MAX);
        assert!(events.windows(2).all(|w| w[0].stamp_ns() <= w[1].stamp_ns()));
        let (mut wheels, mut gyro, mut fixes, mut vels, mut truth) = (0, 0, 0, 0, 0);
        for e in &events {
            let t = e.stamp_ns() - start;
            match e {
                SimEvent::Truth(_) => {
                    truth += 1;
                    assert_eq!(t % 10_000_000, 0);
                }
                SimEvent::Measurement(m) => match m.value {
                    M::Wheels(_) => {
                        wheels += 1;
                        assert_eq!(t % 1_000_000, 0);
                    }
                    M::Gyro { .. } => {
                        gyro += 1;
                        assert_eq!(t % 10_000_000, 0);
                    }
                    M::GnssFix(_) => {
                        fixes += 1;
                        assert_eq!(t % 100_000_000, 370_000);
                    }
                    M::GnssVelocity(_) | M::GnssSpeed(_) => vels += 1,
                },
            }
        }
        assert_eq!((wheels, gyro, truth), (3001, 301, 301));
        assert_eq!((fixes, vels), (30, 30));
    }

    #[test]
    fn wheel_angles_are_quantised_to_ticks() {
        for scenario in [Scenario::Garage, Scenario::Ticks2000] {
            let c = short(scenario, 9, 2.0);
            let tick = core::f64::consts::TAU / f64::from(c.ticks_per_rev);
            let mut last = [0.0, 0.0];
            for e in take(c, usize::MAX) {
                if let SimEvent::Measurement(Stamped {
                    value: M::Wheels(WheelSample::Angles { left_rad, right_rad }),
                    ..
                }) = e
                {
                    for (i, a) in [left_rad, right_rad].into_iter().enumerate() {
                        let ticks = a / tick;
                        assert!((ticks - libm::round(ticks)).abs() < 1e-6, "{ticks}");
                        assert!(a >= last[i], "encoder went backwards");
                        last[i] = a;
                    }
                }
            }
            // ~20 m in 2 s on a 0.315 m wheel.
            assert!(last[0] > 55.0 && last[0] < 75.0, "{}", last[0]);
        }
    }

    #[test]
    fn gnss_absent_inside_outages_only() {
        let mut c = short(Scenario::Garage, 2, 6.0);
        c.gnss_outages_s = std::vec![(1.0, 2.5), (4.0, 4.45)];
        let start = c.start_ns;
        let mut seen = Vec::new();
        for e in take(c, usize::MAX) {
            if let SimEvent::Measurement(Stamped { stamp_ns, value: M::GnssFix(_) | M::GnssVelocity(_) }) = e
            {
                seen.push((stamp_ns - start) as f64 * 1e-9);
            }
        }
        assert!(seen.iter().all(|t| !((1.0..=2.5).contains(t) || (4.0..=4.45).contains(t))));
        // 60 epochs, 15 in the first window and 5 in the second; two messages each.
        assert_eq!(seen.len(), 2 * (60 - 15 - 5));
        // Outages do not change the noise of the fixes after them.
        let with = take(short(Scenario::Garage, 2, 6.0), usize::MAX);
        let last_fix = |v: &[SimEvent]| {
            v.iter()
                .rev()
                .find(|e| matches!(e, SimEvent::Measurement(Stamped { value: M::GnssFix(_), .. })))
                .map(bits)
        };
        let mut c = short(Scenario::Garage, 2, 6.0);
        c.gnss_outages_s = std::vec![(1.0, 2.5)];
        assert_eq!(last_fix(&with), last_fix(&take(c, usize::MAX)));
    }

    fn noiseless(scenario: Scenario, duration_s: f64) -> SimConfig {
        let mut c = short(scenario, 4, duration_s);
        c.gnss.white_m = 0.0;
        c.gnss.markov_m = 0.0;
        c.gnss.velocity_mps = 0.0;
        c.gnss_offset_ns = 0;
        c.truth_rate_hz = 1000.0;
        c.surface.micro_slip = 0.0;
        c
    }

    #[test]
    fn antenna_velocity_is_the_derivative_of_antenna_position() {
        for scenario in [Scenario::AntennaOverCg, Scenario::Garage] {
            let mut c = noiseless(scenario, 12.0);
            c.vehicle.antenna_m[1] = 0.3;
            let frame = EnuFrame::new(c.origin);
            let [lx, ly] = c.vehicle.antenna_m;
            let drive = simulate(c).unwrap();
            let antenna = |t: &TruthSample| {
                let (cy, sy) = (cos(t.yaw_rad), sin(t.yaw_rad));
                [t.east_m + cy * lx - sy * ly, t.north_m + sy * lx + cy * ly]
            };
            let mut checked = 0;
            for m in &drive.measurements {
                match m.value {
                    M::GnssVelocity(v) if m.stamp_ns > drive.truth[0].stamp_ns => {
                        let (Some(a), Some(b)) =
                            (drive.truth_at(m.stamp_ns - 1_000_000), drive.truth_at(m.stamp_ns + 1_000_000))
                        else {
                            continue;
                        };
                        let (pa, pb) = (antenna(&a), antenna(&b));
                        let ve = (pb[0] - pa[0]) / 2e-3;
                        let vn = (pb[1] - pa[1]) / 2e-3;
                        assert!(
                            (ve - v.east_mps).abs() < 1e-3 && (vn - v.north_mps).abs() < 1e-3,
                            "{ve} {vn} {v:?}"
                        );
                        checked += 1;
                    }
                    M::GnssFix(f) => {
                        let t = drive.truth_at(m.stamp_ns).unwrap();
                        let p = frame.enu_from_geodetic(&f.position);
                        let q = antenna(&t);
                        assert!((p[0] - q[0]).abs() < 1e-6 && (p[1] - q[1]).abs() < 1e-6);
                    }
                    _ => {}
                }
            }
            assert!(checked > 100);
        }
    }

    #[test]
    fn yaw_rate_integrates_to_yaw_and_speed_to_distance() {
        let drive = simulate(noiseless(Scenario::Garage, 40.0)).unwrap();
        let (mut yaw, mut dist) = (0.0, 0.0);
        for w in drive.truth.windows(2) {
            let dt = (w[1].stamp_ns - w[0].stamp_ns) as f64 * 1e-9;
            yaw += 0.5 * (w[0].yaw_rate_radps + w[1].yaw_rate_radps) * dt;
            dist += 0.5 * (w[0].speed_mps + w[1].speed_mps) * dt;
            let step = libm::hypot(w[1].east_m - w[0].east_m, w[1].north_m - w[0].north_m);
            assert!((step - (w[1].distance_m - w[0].distance_m)).abs() < 1e-5);
        }
        let (a, b) = (drive.truth[0], *drive.truth.last().unwrap());
        assert!(b.yaw_rad - a.yaw_rad > 3.0, "should include turns");
        assert!((yaw - (b.yaw_rad - a.yaw_rad)).abs() < 1e-3, "{yaw} {}", b.yaw_rad - a.yaw_rad);
        assert!((dist - drive.distance_m()).abs() < 1e-3);
    }

    /// (heading from wheels - true heading change, wheel distance - true distance) at the end.
    fn wheel_errors(config: SimConfig) -> (f64, f64) {
        wheel_errors_of(&simulate(config).unwrap())
    }

    /// [`wheel_errors`] of a drive already simulated.
    fn wheel_errors_of(drive: &Drive) -> (f64, f64) {
        let v = drive.config.vehicle;
        let (l, r) = drive
            .measurements
            .iter()
            .rev()
            .find_map(|m| match m.value {
                M::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                    Some((left_rad * v.radius_left_m, right_rad * v.radius_right_m))
                }
                _ => None,
            })
            .unwrap();
        let (a, b) = (drive.truth[0], *drive.truth.last().unwrap());
        ((r - l) / v.track_m - (b.yaw_rad - a.yaw_rad), 0.5 * (l + r) - drive.distance_m())
    }

    #[test]
    fn wheel_differential_matches_yaw_on_smooth_ground() {
        let mut c = noiseless(Scenario::Ticks2000, 40.0);
        c.truth_rate_hz = 100.0;
        let (dyaw, dd) = wheel_errors(c);
        assert!(dyaw.abs() < 2e-3 && dd.abs() < 2e-3, "{dyaw} {dd}");
        // Default garage: 100 ticks and 0.02 % micro-slip stay within a few ticks.
        let (dyaw, dd) = wheel_errors(short(Scenario::Garage, 4, 40.0));
        assert!(dyaw.abs() < 0.03 && dd.abs() < 0.05, "{dyaw} {dd}");
    }

    #[test]
    fn braking_slips_and_bumps_and_crown_turn_the_wheel_heading() {
        let mut c = noiseless(Scenario::GarageBraking, 60.0);
        c.truth_rate_hz = 100.0;
        let (_, dd) = wheel_errors(c);
        assert!(dd < -0.3, "braking slip should shorten the wheel distance: {dd}");
        let mut c = noiseless(Scenario::Commercial, 60.0);
        c.truth_rate_hz = 100.0;
        let (dyaw, dd) = wheel_errors(c);
        assert!(dyaw.abs() > 0.03, "bumps and crown: {dyaw} {dd}");
    }

    #[test]
    fn variants_share_the_garage_truth() {
        let base: Vec<_> = simulate(short(Scenario::Garage, 8, 5.0)).unwrap().truth;
        for s in
            [Scenario::SpareTyre, Scenario::Ticks2000, Scenario::AntennaOverCg, Scenario::GyroMiscalibrated]
        {
            let other = simulate(short(s, 8, 5.0)).unwrap().truth;
            let same = |a: &TruthSample, b: &TruthSample| {
                [a.east_m, a.north_m, a.yaw_rad, a.speed_mps, a.distance_m].map(f64::to_bits)
                    == [b.east_m, b.north_m, b.yaw_rad, b.speed_mps, b.distance_m].map(f64::to_bits)
            };
            assert!(base.iter().zip(&other).all(|(a, b)| same(a, b)), "{}", s.name());
        }
        // Changing the GNSS rate leaves the truth and the wheels bit-identical.
        let mut c = short(Scenario::Commercial, 8, 5.0);
        let a = simulate(c.clone()).unwrap();
        c.gnss_rate_hz = 5.0;
        c.gyro_rate_hz = 200.0;
        let b = simulate(c).unwrap();
        // (The gyro's bias walks per gyro sample: its truth follows the gyro's rate.)
        let without_gyro = |d: &Drive| {
            d.truth.iter().map(|t| TruthSample { gyro_bias_radps: 0.0, ..*t }).collect::<Vec<_>>()
        };
        assert_eq!(without_gyro(&a), without_gyro(&b));
        let wheels = |d: &Drive| {
            d.measurements.iter().filter(|m| matches!(m.value, M::Wheels(_))).copied().collect::<Vec<_>>()
        };
        assert_eq!(wheels(&a), wheels(&b));
    }

    #[test]
    fn gyro_is_scaled_and_biased() {
        let c = short(Scenario::GyroMiscalibrated, 6, 30.0);
        let drive = simulate(c).unwrap();
        let (mut sum, mut n) = (0.0, 0.0);
        for m in &drive.measurements {
            if let M::Gyro { yaw_rate_radps } = m.value {
                let t = drive.truth_at(m.stamp_ns).unwrap();
                sum += yaw_rate_radps - 1.02 * t.yaw_rate_radps;
                n += 1.0;
            }
        }
        assert!((sum / n - 0.01).abs() < 2e-3, "{}", sum / n);
    }

    #[test]
    fn truth_at_interpolates() {
        let drive = simulate(short(Scenario::Garage, 1, 2.0)).unwrap();
        let (a, b) = (drive.truth[10], drive.truth[11]);
        let mid = drive.truth_at(i64::midpoint(a.stamp_ns, b.stamp_ns)).unwrap();
        assert!((mid.east_m - 0.5 * (a.east_m + b.east_m)).abs() < 1e-12);
        assert!((mid.yaw_rad - 0.5 * (a.yaw_rad + b.yaw_rad)).abs() < 1e-12);
        assert_eq!(drive.truth_at(a.stamp_ns), Some(a));
        assert_eq!(drive.truth_at(drive.truth[0].stamp_ns - 1), None);
        assert_eq!(drive.truth_at(drive.truth.last().unwrap().stamp_ns + 1), None);
        assert!((drive.duration_s() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn bad_configs_are_rejected_by_name() {
        type Edit = fn(&mut SimConfig);
        let cases: [(&str, Edit); 7] = [
            ("wheel_rate_hz", |c| c.wheel_rate_hz = 2000.0),
            ("ticks_per_rev", |c| c.ticks_per_rev = 5),
            ("gnss_rate_hz", |c| c.gnss_rate_hz = 0.5),
            ("vehicle.radius_left_m", |c| {
                c.vehicle.radius_left_m = f64::NAN;
            }),
            ("gnss.markov_tau_s", |c| c.gnss.markov_tau_s = 0.0),
            ("gnss_outages_s", |c| {
                c.gnss_outages_s = std::vec![(5.0, 1.0)];
            }),
            ("duration_s", |c| c.duration_s = -1.0),
        ];
        for (field, edit) in cases {
            let mut c = SimConfig::new(Scenario::Garage, 0);
            edit(&mut c);
            match Simulator::new(c) {
                Err(Error::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    /// Throughput; run with `cargo test --release -p wsnav-sim tests::throughput -- --ignored --nocapture`.
    #[test]
    #[ignore = "timing, release only"]
    fn throughput() {
        let mut c = SimConfig::new(Scenario::Commercial, 1);
        c.duration_s = 3600.0;
        let start = std::time::Instant::now();
        let n = Simulator::new(c).unwrap().count();
        let secs = start.elapsed().as_secs_f64();
        std::println!("{n} events in {secs:.2} s: {:.2e} events/s", n as f64 / secs);
    }

    /// Throughput of a 500 km highway drive on the ellipsoid (default sensors: 1 kHz wheels);
    /// run with `cargo test --release -p wsnav-sim tests::throughput_highway -- --ignored
    /// --nocapture`.
    #[test]
    #[ignore = "timing, release only"]
    fn throughput_highway_500_km() {
        let start = std::time::Instant::now();
        let c = SimConfig::highway(1, 500.0);
        let start_ns = c.start_ns;
        let sim = Simulator::new(c).unwrap();
        let setup = start.elapsed().as_secs_f64();
        let (mut n, mut last) = (0_u64, None);
        for e in sim {
            n += 1;
            if let SimEvent::Truth(t) = e {
                last = Some(t);
            }
        }
        let secs = start.elapsed().as_secs_f64();
        let t = last.unwrap();
        let driven_s = (t.stamp_ns - start_ns) as f64 * 1e-9;
        std::println!(
            "500 km highway: {driven_s:.0} s driven, {n} events in {secs:.2} s (set-up {setup:.2} s): \
             {:.2e} events/s, {:.0}x real time; ends {:.0} km from the origin",
            n as f64 / secs,
            driven_s / secs,
            libm::hypot(t.east_m, t.north_m) * 1e-3
        );
    }
}
