//! wsnav-core: position, heading and yaw rate of a road vehicle from GNSS and the rear ABS wheel
//! speed sensors, with an optional yaw gyro (Carlson, Gerdes and Powell, "Practical Position and
//! Yaw Rate Estimation with GPS and Differential Wheelspeeds").
#![no_std]
#![deny(missing_docs)]
#![warn(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

#[cfg(feature = "std")]
extern crate std;

pub mod analysis;
pub mod ekf;
pub mod error;
pub mod filter;
pub mod geo;
pub mod measurement;
pub mod metrics;
pub mod rng;
pub mod runner;
#[cfg(feature = "sim")]
pub mod study;
#[cfg(feature = "sim")] pub mod sim;

pub use error::{Error, Result};
pub use filter::{
    Config, Estimate, Filter, GyroEquivalentFilter, GyroFilter, Outcome, Tuning, Vehicle,
    WheelspeedEquivalentFilter, WheelspeedFilter,
};
