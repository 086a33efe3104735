//! Sensor measurements as the filters take them: plain values with units in their names.
//!
//! Time stamps are integer nanoseconds (the message header stamp, as MCAP stores it) and travel
//! beside the value in [`Stamped`]. NaN or infinite fields are rejected by the filters with an
//! [`Error`](crate::Error) and leave the state untouched.

use crate::geo::Geodetic;

/// A value with its measurement time.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Stamped<T> {
    /// Measurement time (ns); the message's header stamp.
    pub stamp_ns: i64,
    /// The measurement.
    pub value: T,
}

/// One sample of the two rear (undriven) wheels.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WheelSample {
    /// Cumulative wheel angles (rad, forward positive), typically quantised encoder counts.
    Angles {
        /// Rear-left wheel angle (rad).
        left_rad: f64,
        /// Rear-right wheel angle (rad).
        right_rad: f64,
    },
    /// Wheel angular rates (rad/s, forward positive).
    Rates {
        /// Rear-left wheel rate (rad/s).
        left_radps: f64,
        /// Rear-right wheel rate (rad/s).
        right_radps: f64,
    },
    /// Wheel speeds over ground (m/s, forward positive), as a car's CAN bus gives them: the
    /// ECU's own rate times its own nominal radius. The filters take them as rates at
    /// [`Vehicle::wheel_radius_m`](crate::Vehicle::wheel_radius_m), so their radius states hold the
    /// true effective radii (times `wheel_radius_m / ECU radius`, which is 1 when the configured
    /// nominal radius is the ECU's).
    Speeds {
        /// Rear-left wheel speed (m/s).
        left_mps: f64,
        /// Rear-right wheel speed (m/s).
        right_mps: f64,
    },
}

impl WheelSample {
    /// Rates (rad/s) of a [`WheelSample::Speeds`] at `nominal_radius_m`; other samples as they are.
    #[must_use]
    pub fn at_nominal_radius(self, nominal_radius_m: f64) -> Self {
        match self {
            Self::Speeds { left_mps, right_mps } => Self::Rates {
                left_radps: left_mps / nominal_radius_m,
                right_radps: right_mps / nominal_radius_m,
            },
            other => other,
        }
    }

    /// True when both fields are finite.
    pub fn is_finite(&self) -> bool {
        match *self {
            Self::Angles { left_rad, right_rad } => left_rad.is_finite() && right_rad.is_finite(),
            Self::Rates { left_radps, right_radps } => left_radps.is_finite() && right_radps.is_finite(),
            Self::Speeds { left_mps, right_mps } => left_mps.is_finite() && right_mps.is_finite(),
        }
    }
}

/// A GNSS position fix (antenna position).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GnssFix {
    /// Antenna position on WGS-84.
    pub position: Geodetic,
    /// 1-sigma east error (m); NaN or non-positive means "unknown, use the configured default".
    pub sigma_east_m: f64,
    /// 1-sigma north error (m); NaN or non-positive means "unknown, use the configured default".
    pub sigma_north_m: f64,
}

/// A GNSS velocity (antenna velocity over ground, ENU).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GnssVelocity {
    /// East velocity (m/s).
    pub east_mps: f64,
    /// North velocity (m/s).
    pub north_mps: f64,
    /// 1-sigma error per horizontal axis (m/s); NaN or non-positive means "use the default".
    pub sigma_mps: f64,
}

/// A GNSS speed over ground with no course (m/s): a receiver's velocity in the vehicle's body
/// frame (`frame_id = base_link`), whose magnitude is the speed and whose direction says nothing
/// about heading.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GnssSpeed {
    /// Speed over ground (m/s, >= 0).
    pub speed_mps: f64,
    /// 1-sigma error (m/s); NaN or non-positive means "use the default".
    pub sigma_mps: f64,
}

/// Any measurement a filter takes, for adapters that merge sensor streams into one time line.
///
/// Streams merge by stamp; equal stamps go in [`Measurement::rank`] order (wheels, gyro, fix,
/// velocity), the order the simulator emits, so every adapter feeds the filters identically.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Measurement {
    /// Rear wheel encoders.
    Wheels(WheelSample),
    /// GNSS position.
    GnssFix(GnssFix),
    /// GNSS velocity.
    GnssVelocity(GnssVelocity),
    /// GNSS speed without a course.
    GnssSpeed(GnssSpeed),
    /// Yaw gyro rate (rad/s, counter-clockwise positive), raw: r_meas = a r + b (paper eq. 38).
    Gyro {
        /// Measured yaw rate (rad/s).
        yaw_rate_radps: f64,
    },
}

impl Measurement {
    /// Order among measurements with equal stamps: wheels 0, gyro 1, GNSS fix 2, velocity (or
    /// speed) 3.
    pub fn rank(&self) -> u8 {
        match self {
            Self::Wheels(_) => 0,
            Self::Gyro { .. } => 1,
            Self::GnssFix(_) => 2,
            Self::GnssVelocity(_) | Self::GnssSpeed(_) => 3,
        }
    }
}
