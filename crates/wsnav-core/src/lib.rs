//! wsnav-core: position, heading and yaw rate of a road vehicle from GNSS and the rear ABS wheel
//! speed sensors, with an optional yaw gyro. It implements, and goes beyond, Carlson, Gerdes and
//! Powell, "Practical Position and Yaw Rate Estimation with GPS and Differential Wheelspeeds".
//!
//! `#![no_std]`, no allocation, no I/O, no clock: measurements go in, estimates come out. Every
//! failure is an [`Error`]; no function panics on input, and a refused measurement leaves the
//! filter exactly as it was.
//!
//! # The filters
//! | type | paper | state |
//! |---|---|---|
//! | [`WheelspeedFilter`] | section 4, eq. 19-27 | `[east, north, yaw, R_right, R_left]` |
//! | [`GyroFilter`] | section 5, eq. 38-45 | adds `[1/a, b/a]` (gyro scale and bias, `r_meas = a r + b`) |
//! | [`WheelspeedEquivalentFilter`], [`GyroEquivalentFilter`] | eq. 46-47 baselines | one equivalent radius |
//!
//! All four are one generic [`Filter<N, M>`](Filter) on the const-generic [`ekf::Ekf<N>`]. Both
//! are generic over the scalar too, `Filter<N, M, S>` and `Ekf<N, S>` ([`Real`]: `f64`, the
//! default, or `f32` for a single-precision FPU): the EKF, the models, their Jacobians and the
//! observations compute in `S`; measurements, configuration, geodesy and estimates stay `f64` at
//! the filter's edges (a degree of latitude in `f32` is a metre), and the position is an offset
//! in an ENU frame that moves with the car (every 2 km, on a fix), so `f32` resolves it to a
//! quarter of a millimetre however far the drive (an outage's dead reckoning moves away from
//! the frame's origin until the next fix).
//! Notation, defined once: `N` is the state size, `M` a measurement size (the EKF's
//! `update::<M>`); the state layout is a [`filter::Model`]. The [`session`] picks a filter by name
//! at run time and is the one run loop every adapter drives.
//!
//! # Frames, units, time
//! - ENU: x east, y north (m), on a tangent plane at the configured origin or the first accepted
//!   fix ([`geo`], WGS-84, exact to well under a millimetre over tens of km).
//! - Yaw: radians counter-clockwise from east (REP-103); paper psi = yaw - pi/2. Yaw rate
//!   positive turning left.
//! - Body: x forward, y left. The estimate is the rear-axle centre; the GNSS antenna sits at
//!   [`Vehicle::antenna_m`] and the measurement models account for it (section 2.2).
//! - Time: integer nanoseconds (the message header stamp). Units are in every name: `_m`,
//!   `_mps`, `_rad`, `_radps`, `_ns`.
//! - Wheels: cumulative angles (rad, forward positive; quantised encoder counts are fine) or
//!   rates (rad/s) or speeds over ground (m/s, as CAN gives them), [`measurement::WheelSample`].
//!
//! # Modules
//! [`ekf`] (the generic EKF), [`real`] (the scalar: `f64`, or `f32` for a single-precision
//! FPU), [`filter`] (models, tuning, estimates), [`measurement`] (inputs),
//! [`geo`] (geodesy), [`metrics`] (the paper's outage table), [`analysis`] (the paper's side
//! analyses: quantisation, eq. 37, eq. 46-47, eq. 5-6), [`session`] (the one run loop), [`rng`]
//! (portable seeded noise), [`tyre`] (tyre alerts from the radii), `smoother` (with `alloc`:
//! fixed-interval smoothing of recorded logs). The simulator and the studies live in the `wsnav-sim` crate (std).
//!
//! # Features
//! - `alloc`: the fixed-interval smoother of recorded logs ([`smoother`], through
//!   `Session::enable_smoothing` and `Session::smooth`); the filters stay allocation-free.
//! - `std`: `std` itself (and `alloc`); the filters never need it.
//! - `full` (the default, and what the main workspace's crates build): every part of the filters.
//!   Without it, the firmware feature set ([`FILTER_FEATURES`] says what an image holds):
//!   - `latency-scan`: the GNSS velocity's latency learnt against the wheels and taken off
//!     velocity stamps (without it none is, and the wheel history is half a second long).
//!   - `reverse-undo`: unsigned wheels found to have driven backwards have the radii learnt over
//!     that stretch undone (the filter at the last two set-offs is kept for it).
//!
//! # Example
//! ```
//! use wsnav_core::geo::Geodetic;
//! use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
//! use wsnav_core::{Config, WheelspeedFilter};
//!
//! let mut filter = WheelspeedFilter::new(Config::default())?;
//! let here = Geodetic { lat_deg: 37.4275, lon_deg: -122.1697, alt_m: 30.0 };
//! let tick = core::f64::consts::TAU / 100.0;
//! // Driving east at ~10 m/s: a wheel sample every millisecond, GNSS at 10 Hz.
//! for k in 0..2_000_i64 {
//!     let stamp_ns = k * 1_000_000;
//!     let angle = (32.0 * k as f64 * 1e-3 / tick).floor() * tick; // quantised, 32 rad/s
//!     let wheels = WheelSample::Angles { left_rad: angle, right_rad: angle };
//!     filter.push(&Stamped { stamp_ns, value: Measurement::Wheels(wheels) })?;
//!     if k % 100 == 0 {
//!         let east_m = 32.0 * 0.31 * k as f64 * 1e-3;
//!         let lon_deg = here.lon_deg + east_m / (111_320.0 * 37.4275_f64.to_radians().cos());
//!         let fix = GnssFix { position: Geodetic { lon_deg, ..here }, sigma_east_m: 0.05, sigma_north_m: 0.05 };
//!         filter.push(&Stamped { stamp_ns, value: Measurement::GnssFix(fix) })?;
//!         let velocity = GnssVelocity { east_mps: 32.0 * 0.31, north_mps: 0.0, sigma_mps: 0.02 };
//!         filter.push(&Stamped { stamp_ns, value: Measurement::GnssVelocity(velocity) })?;
//!     }
//! }
//! let estimate = filter.estimate().expect("initialised by the first fix and course");
//! assert!(estimate.yaw_rad.abs() < 0.05);
//! assert!((estimate.speed_mps - 9.92).abs() < 0.2);
//! # Ok::<(), wsnav_core::Error>(())
//! ```
#![no_std]
#![deny(missing_docs)]
#![warn(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

#[cfg(feature = "alloc")]
extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

pub mod analysis;
#[cfg(feature = "serde")]
mod bounded;
pub mod calibration;
pub mod check;
pub mod ekf;
pub mod error;
pub mod filter;
pub mod geo;
pub mod measurement;
pub mod metrics;
pub mod real;
pub mod rng;
pub mod session;
#[cfg(feature = "alloc")]
pub mod smoother;
#[cfg(feature = "serde")]
pub mod snapshot;
pub mod tyre;

pub use calibration::{Calibration, GyroCalibration, TrackCalibration, VehicleId};
pub use error::{Error, Result};
pub use filter::{
    Config, Estimate, Filter, FusedFilter, GyroEquivalentFilter, GyroFilter, Outcome, Tuning, Vehicle,
    WheelspeedEquivalentFilter, WheelspeedFilter,
};
pub use real::Real;

/// The optional parts of the filters (cargo features, all on with `full`, the default) and
/// whether this build has each: what a firmware image reports it contains.
pub const FILTER_FEATURES: [(&str, bool); 2] =
    [("latency-scan", cfg!(feature = "latency-scan")), ("reverse-undo", cfg!(feature = "reverse-undo"))];
