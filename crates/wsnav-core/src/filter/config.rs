//! Vehicle geometry and filter tuning, with the paper's tables (section 6) as a named preset.

use core::f64::consts::TAU;

use crate::calibration::VehicleId;
use crate::error::{Error, Result};
use crate::geo::Geodetic;

/// Vehicle geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle {
    /// Rear track width `tw_r` (m).
    pub track_m: f64,
    /// Initial estimate of both rear wheel effective radii (m).
    pub wheel_radius_m: f64,
    /// GNSS antenna position from the rear-axle centre in the body frame, `[x forward, y left]` (m).
    pub antenna_m: [f64; 2],
    /// Which vehicle this is: calibrations carry it, and a warm start from another vehicle's
    /// calibration is refused.
    pub id: VehicleId,
}

impl Default for Vehicle {
    fn default() -> Self {
        Self { track_m: 1.6, wheel_radius_m: 0.31, antenna_m: [0.0, 0.0], id: VehicleId::default() }
    }
}

/// Noise levels, initial uncertainties and gates. Sigmas are 1-sigma; process noise values are
/// densities (per square-root second), applied as `Q dt` (paper eq. 34).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tuning {
    /// GNSS position noise per axis when the fix carries none (m). Paper: 0.06.
    pub gnss_position_sigma_m: f64,
    /// GNSS course noise (rad). Paper: 0.02.
    pub gnss_course_sigma_rad: f64,
    /// GNSS speed noise per axis when the message carries none (m/s). Paper: 0.02.
    pub gnss_speed_sigma_mps: f64,
    /// Gyro-versus-wheel yaw-rate noise for the gyro filter's wheel-differential measurement
    /// (rad/s, paper eq. 43 and 45). Paper: 0.01.
    pub yaw_rate_sigma_radps: f64,
    /// Process noise on east and north (m/sqrt(s)). Paper: 0.04.
    pub process_position_m: f64,
    /// Process noise on yaw for the wheel-speed heading filter (rad/sqrt(s)). Paper: 0.06.
    pub process_yaw_wheelspeed_rad: f64,
    /// Process noise on yaw for the gyro filter (rad/sqrt(s)). Paper: 0.02.
    pub process_yaw_gyro_rad: f64,
    /// Random walk of each wheel radius (m/sqrt(s)). Paper: 1e-6.
    pub process_radius_m: f64,
    /// Random walk of the inverse gyro scale `1/a` (1/sqrt(s)). Paper: 5e-4.
    pub process_inv_gyro_scale: f64,
    /// Random walk of `b/a` (rad/s/sqrt(s)). Paper: 5e-5.
    pub process_gyro_bias_radps: f64,
    /// Initial 1-sigma of east and north beyond the first fix's own noise (m).
    pub initial_position_sigma_m: f64,
    /// Initial 1-sigma of yaw beyond the first course's own noise (rad).
    pub initial_yaw_sigma_rad: f64,
    /// Initial 1-sigma of each wheel radius (m).
    pub initial_radius_sigma_m: f64,
    /// Initial 1-sigma of `1/a`.
    pub initial_inv_gyro_scale_sigma: f64,
    /// Initial 1-sigma of `b/a` (rad/s).
    pub initial_gyro_bias_sigma_radps: f64,
    /// Wheel encoder resolution (rad per tick) used in the quantisation noise of windowed wheel
    /// travel (paper section 3). 100 ticks/rev: 2 pi / 100. Zero for wheel-speed (rate) inputs.
    pub wheel_tick_rad: f64,
    /// GNSS course is used only above this speed (m/s).
    pub course_min_speed_mps: f64,
    /// Length of the window over which mean GNSS speed and wheel travel are compared (s).
    pub speed_window_s: f64,
    /// Longest gap between two GNSS velocities inside a speed window (s).
    pub speed_window_max_s: f64,
    /// Length of the gyro filter's wheel-differential yaw window (s).
    pub yaw_window_s: f64,
    /// Chi-square gate on position NIS (2 d.o.f.); infinite disables. 18.4 = 0.9999.
    pub position_gate_nis: f64,
    /// Chi-square gate on speed, course and yaw-window NIS (1 d.o.f.); 15.1 = 0.9999.
    pub scalar_gate_nis: f64,
    /// After GNSS positions were gated continuously this long, re-acquire on GNSS (s).
    pub reacquire_after_s: f64,
    /// A wheel step faster than this is a glitch or a counter wrap (rad/s).
    pub max_wheel_rate_radps: f64,
    /// A gap between wheel samples longer than this is not integrated (s).
    pub max_wheel_gap_s: f64,
    /// Warm start: 1-sigma change of both radii together between drives (tyre temperature,
    /// load), added to the calibration's covariance (m).
    pub warm_radius_sigma_m: f64,
    /// Warm start: 1-sigma change of the radii's difference between drives (m).
    pub warm_differential_sigma_m: f64,
    /// Warm start: 1-sigma change of `1/a` between drives.
    pub warm_inv_gyro_scale_sigma: f64,
    /// Warm start: 1-sigma change of the gyro bias between power cycles (rad/s).
    pub warm_gyro_bias_sigma_radps: f64,
}

impl Tuning {
    /// The paper's tables of section 6, with the practical settings of [`Tuning::default`].
    pub fn paper() -> Self {
        Self {
            gnss_position_sigma_m: 0.06,
            gnss_course_sigma_rad: 0.02,
            gnss_speed_sigma_mps: 0.02,
            yaw_rate_sigma_radps: 0.01,
            process_position_m: 0.04,
            process_yaw_wheelspeed_rad: 0.06,
            process_yaw_gyro_rad: 0.02,
            process_radius_m: 1.0e-6,
            process_inv_gyro_scale: 5.0e-4,
            process_gyro_bias_radps: 5.0e-5,
            ..Self::practical()
        }
    }

    /// Settings the paper does not give: initial uncertainty, gates, input sanity limits.
    fn practical() -> Self {
        Self {
            gnss_position_sigma_m: 0.06,
            gnss_course_sigma_rad: 0.02,
            gnss_speed_sigma_mps: 0.02,
            // Paper: 0.01. Wider, the wheel-differential measurement no longer drags the gyro
            // calibration with every bump (README: commercial 1.0 % -> 0.12 % of distance).
            yaw_rate_sigma_radps: 0.05,
            process_position_m: 0.04,
            // Paper: 0.06. Lower, the differential radius is learnt faster and more stably.
            process_yaw_wheelspeed_rad: 0.02,
            // Paper: 0.02. Closer to a MEMS gyro's real angle random walk, the heading is held by
            // the gyro rather than by each course fix, and bias and scale are learnt better.
            process_yaw_gyro_rad: 0.005,
            process_radius_m: 1.0e-6,
            process_inv_gyro_scale: 5.0e-4,
            process_gyro_bias_radps: 5.0e-5,
            initial_position_sigma_m: 0.5,
            initial_yaw_sigma_rad: 0.05,
            initial_radius_sigma_m: 0.01,
            initial_inv_gyro_scale_sigma: 0.05,
            initial_gyro_bias_sigma_radps: 0.02,
            wheel_tick_rad: TAU / 100.0,
            course_min_speed_mps: 2.0,
            speed_window_s: 1.0,
            speed_window_max_s: 1.05,
            yaw_window_s: 0.5,
            position_gate_nis: 18.4,
            scalar_gate_nis: 15.1,
            reacquire_after_s: 10.0,
            max_wheel_rate_radps: 400.0,
            max_wheel_gap_s: 1.0,
            warm_radius_sigma_m: 3e-4,
            warm_differential_sigma_m: 2e-5,
            warm_inv_gyro_scale_sigma: 1e-3,
            warm_gyro_bias_sigma_radps: 2e-3,
        }
    }

    /// Check ranges; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("gnss_position_sigma_m", self.gnss_position_sigma_m),
            ("gnss_course_sigma_rad", self.gnss_course_sigma_rad),
            ("gnss_speed_sigma_mps", self.gnss_speed_sigma_mps),
            ("yaw_rate_sigma_radps", self.yaw_rate_sigma_radps),
            ("speed_window_s", self.speed_window_s),
            ("speed_window_max_s", self.speed_window_max_s),
            ("yaw_window_s", self.yaw_window_s),
            ("position_gate_nis", self.position_gate_nis),
            ("scalar_gate_nis", self.scalar_gate_nis),
            ("reacquire_after_s", self.reacquire_after_s),
            ("max_wheel_rate_radps", self.max_wheel_rate_radps),
            ("max_wheel_gap_s", self.max_wheel_gap_s),
        ];
        let non_negative = [
            ("process_position_m", self.process_position_m),
            ("process_yaw_wheelspeed_rad", self.process_yaw_wheelspeed_rad),
            ("process_yaw_gyro_rad", self.process_yaw_gyro_rad),
            ("process_radius_m", self.process_radius_m),
            ("process_inv_gyro_scale", self.process_inv_gyro_scale),
            ("process_gyro_bias_radps", self.process_gyro_bias_radps),
            ("initial_position_sigma_m", self.initial_position_sigma_m),
            ("initial_yaw_sigma_rad", self.initial_yaw_sigma_rad),
            ("initial_radius_sigma_m", self.initial_radius_sigma_m),
            ("initial_inv_gyro_scale_sigma", self.initial_inv_gyro_scale_sigma),
            ("initial_gyro_bias_sigma_radps", self.initial_gyro_bias_sigma_radps),
            ("wheel_tick_rad", self.wheel_tick_rad),
            ("course_min_speed_mps", self.course_min_speed_mps),
            ("warm_radius_sigma_m", self.warm_radius_sigma_m),
            ("warm_differential_sigma_m", self.warm_differential_sigma_m),
            ("warm_inv_gyro_scale_sigma", self.warm_inv_gyro_scale_sigma),
            ("warm_gyro_bias_sigma_radps", self.warm_gyro_bias_sigma_radps),
        ];
        for (field, value) in positive {
            if value.is_nan() || value <= 0.0 {
                return Err(Error::InvalidConfig { field, reason: "must be positive" });
            }
        }
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::InvalidConfig { field, reason: "must be finite and non-negative" });
            }
        }
        Ok(())
    }
}

impl Default for Tuning {
    /// The default tuning: the paper's tables, except where the scenario benchmarks in the
    /// README show a better choice (see there for the numbers).
    fn default() -> Self {
        Self::practical()
    }
}

/// Everything a filter needs besides its measurements.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Config {
    /// Vehicle geometry.
    pub vehicle: Vehicle,
    /// Noise and gates.
    pub tuning: Tuning,
    /// ENU origin; `None` takes the first accepted fix.
    pub origin: Option<Geodetic>,
}

impl Config {
    /// Check ranges; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let v = &self.vehicle;
        if !(v.track_m.is_finite() && v.track_m > 0.1 && v.track_m < 10.0) {
            return Err(Error::InvalidConfig { field: "vehicle.track_m", reason: "must be in (0.1, 10) m" });
        }
        if !(v.wheel_radius_m.is_finite() && v.wheel_radius_m > 0.05 && v.wheel_radius_m < 2.0) {
            return Err(Error::InvalidConfig {
                field: "vehicle.wheel_radius_m",
                reason: "must be in (0.05, 2) m",
            });
        }
        if !v.antenna_m.iter().all(|a| a.is_finite() && a.abs() < 20.0) {
            return Err(Error::InvalidConfig {
                field: "vehicle.antenna_m",
                reason: "must be finite, within 20 m",
            });
        }
        if self.origin.is_some_and(|o| !o.is_valid()) {
            return Err(Error::InvalidConfig { field: "origin", reason: "not a valid geodetic point" });
        }
        self.tuning.validate()
    }
}
