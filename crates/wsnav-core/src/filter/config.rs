//! Vehicle geometry and filter tuning, with the paper's tables (section 6) as a named preset.

use core::f64::consts::TAU;

use crate::calibration::VehicleId;
use crate::error::{Error, Result};
use crate::geo::Geodetic;

/// Vehicle geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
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

impl Vehicle {
    /// [`Vehicle::default`] as a constant (for a `static` [`Config`] in flash: [`ConfigStore`]).
    pub const DEFAULT: Self =
        Self { track_m: 1.6, wheel_radius_m: 0.31, antenna_m: [0.0, 0.0], id: VehicleId::NONE };
}

impl Default for Vehicle {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One tuning value, for adapters that parse, document or validate tuning by name: its name,
/// unit, one-line description, the paper's value where the paper gives one, and its valid range.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TuningField {
    /// The field's name, as in config files (`tuning.<name>`).
    pub name: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// What it is, in one line.
    pub doc: &'static str,
    /// The paper's value (section 6), where it gives one, in this field's unit.
    pub paper: Option<f64>,
    /// Smallest valid value.
    pub min: f64,
    /// Largest valid value (may be infinite).
    pub max: f64,
}

macro_rules! tuning {
    ($( $(#[doc = $doc:literal])+ $name:ident: $unit:literal, $default:expr, paper $paper:expr, range [$min:expr, $max:expr]; )+) => {
        /// Noise levels, initial uncertainties, gates and limits. Sigmas are 1-sigma; process noise
        /// values are densities applied as `Q dt` (paper eq. 34), per square-root second, or per
        /// square-root metre where they grow with the distance driven (`_per_sqrt_m`: the paper's
        /// per-second density at its ~10 m/s divided by sqrt(10)). Every field is listed with its
        /// unit, description and range in [`Tuning::FIELDS`].
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        pub struct Tuning {
            $( $(#[doc = $doc])+ pub $name: f64, )+
        }

        impl Tuning {
            /// Every field: name, unit, description, the paper's value and the valid range.
            pub const FIELDS: &'static [TuningField] = &[
                $( TuningField { name: stringify!($name), unit: $unit, doc: concat!($($doc),+), paper: $paper, min: $min, max: $max }, )+
            ];

            /// Every field's name, unit and valid range, in [`Tuning::FIELDS`]' order, without
            /// the descriptions: what [`Tuning::validate`] reads (a firmware image then holds no
            /// description: FIELDS' 4 KB of them stay out of its flash).
            const RANGES: &'static [(&'static str, &'static str, f64, f64)] = &[
                $( (stringify!($name), $unit, $min, $max), )+
            ];

            /// Every field's value, in [`Tuning::RANGES`]' order.
            fn values(&self) -> [f64; Self::RANGES.len()] {
                [$( self.$name, )+]
            }

            /// Settings before the paper's section-6 values are applied: see [`Tuning::default`].
            const fn practical() -> Self {
                Self { $( $name: $default, )+ }
            }

            /// The field called `name`, to set it (config files, Python dicts).
            pub fn field_mut(&mut self, name: &str) -> Option<&mut f64> {
                match name {
                    $( stringify!($name) => Some(&mut self.$name), )+
                    _ => None,
                }
            }

            /// The value of the field called `name`.
            pub fn field(&self, name: &str) -> Option<f64> {
                match name {
                    $( stringify!($name) => Some(self.$name), )+
                    _ => None,
                }
            }

            /// The paper's tables of section 6, with the practical settings of [`Tuning::default`].
            pub fn paper() -> Self {
                let mut t = Self::practical();
                $( if let Some(v) = $paper { t.$name = v; } )+
                t
            }
        }
    };
}

/// sqrt(10): the paper's per-second densities at its ~10 m/s, per square-root metre.
const SQRT_10: f64 = 3.162_277_660_168_379_5;

tuning! {
    /// GNSS position noise per axis when the fix carries none.
    gnss_position_sigma_m: "m", 0.06, paper Some(0.06), range [1e-4, 1e3];
    /// GNSS course noise.
    gnss_course_sigma_rad: "rad", 0.02, paper Some(0.02), range [1e-5, 3.2];
    /// GNSS speed noise per axis when the message carries none.
    gnss_speed_sigma_mps: "m/s", 0.02, paper Some(0.02), range [1e-5, 100.0];
    /// Gyro-versus-wheel yaw-rate noise of the gyro filter's wheel-differential measurement (eq. 43, 45).
    /// Wider than the paper's so that bumps do not drag the gyro calibration (commercial loop 1.0 % -> 0.12 %).
    yaw_rate_sigma_radps: "rad/s", 0.05, paper Some(0.01), range [1e-6, 10.0];
    /// Process noise on east and north, driven by distance (paper 0.04 m/sqrt(s) at 10 m/s).
    process_position_m_per_sqrt_m: "m/sqrt(m)", 0.04 / SQRT_10, paper Some(0.04 / SQRT_10), range [0.0, 10.0];
    /// Process noise on the wheel-speed heading filter's yaw, driven by distance (paper 0.06 rad/sqrt(s) at 10 m/s).
    /// Lower than the paper's: heading then carries the differential radius it implies, and the radius is learnt steadily.
    process_yaw_wheelspeed_rad_per_sqrt_m: "rad/sqrt(m)", 0.005 / SQRT_10, paper Some(0.06 / SQRT_10), range [0.0, 10.0];
    /// Process noise on the gyro filter's yaw.
    /// Lower than the paper's: the heading is held by the gyro rather than by each course fix.
    process_yaw_gyro_rad_per_sqrt_s: "rad/sqrt(s)", 0.005, paper Some(0.02), range [0.0, 10.0];
    /// Random walk of each wheel radius.
    process_radius_m_per_sqrt_s: "m/sqrt(s)", 1.0e-6, paper Some(1.0e-6), range [0.0, 0.01];
    /// Random walk of the effective track (wheel-speed and fused filters): tyre wear and load.
    process_track_m_per_sqrt_s: "m/sqrt(s)", 1.0e-5, paper None, range [0.0, 0.01];
    /// Random walk of the inverse gyro scale `1/a`.
    /// Far lower than the paper's: a gyro's scale is a constant, and a wandering one costs heading in every turn.
    process_inv_gyro_scale_per_sqrt_s: "1/sqrt(s)", 1.0e-5, paper Some(5.0e-4), range [0.0, 1.0];
    /// Random walk of `b/a`.
    process_gyro_bias_radps_per_sqrt_s: "rad/s/sqrt(s)", 5.0e-5, paper Some(5.0e-5), range [0.0, 1.0];
    /// Initial 1-sigma of east and north beyond the first fix's own noise.
    initial_position_sigma_m: "m", 0.5, paper None, range [0.0, 1e4];
    /// Initial 1-sigma of yaw beyond the first course's own noise.
    initial_yaw_sigma_rad: "rad", 0.05, paper None, range [0.0, 3.2];
    /// Initial 1-sigma of each wheel radius around the nominal one.
    initial_radius_sigma_m: "m", 0.01, paper None, range [0.0, 0.1];
    /// Initial 1-sigma of the effective track around the configured one (a spec sheet is cm off;
    /// tyre scrub makes the effective track a few per cent under the geometric one).
    initial_track_sigma_m: "m", 0.05, paper None, range [0.0, 1.0];
    /// Initial 1-sigma of `1/a`.
    initial_inv_gyro_scale_sigma: "1", 0.05, paper None, range [0.0, 0.5];
    /// Initial 1-sigma of `b/a`.
    initial_gyro_bias_sigma_radps: "rad/s", 0.02, paper None, range [0.0, 1.0];
    /// Wheel encoder resolution in the quantisation noise of windowed wheel travel (section 3); 0 for wheel speeds.
    wheel_tick_rad: "rad", TAU / 100.0, paper None, range [0.0, 1.0];
    /// GNSS course is used only above this speed.
    course_min_speed_mps: "m/s", 2.0, paper None, range [0.0, 50.0];
    /// Length of the window over which mean GNSS speed and wheel travel are compared.
    speed_window_s: "s", 1.0, paper None, range [0.05, 60.0];
    /// Longest gap between two GNSS velocities inside a speed window.
    speed_window_max_s: "s", 1.05, paper None, range [0.05, 60.0];
    /// Length of the gyro filter's wheel-differential yaw window (and the interval of the fused
    /// filter's wheel-heading updates).
    yaw_window_s: "s", 0.5, paper None, range [0.01, 60.0];
    /// Fused filter: the gyro's heading noise is its white noise learnt from the samples (second
    /// differences), as an angle random walk, times this factor on the variance.
    fused_gyro_noise_factor: "1", 1.0, paper None, range [0.1, 1e4];
    /// Fused filter: the wheels' heading noise is the one learnt from how their heading and the
    /// gyro's drift apart (per metre), times this factor on the variance.
    fused_wheel_noise_factor: "1", 1.0, paper None, range [0.01, 1e4];
    /// Fused filter: the least angle random walk the gyro is taken to have, however quiet.
    fused_gyro_noise_floor_rad_per_sqrt_s: "rad/sqrt(s)", 2e-4, paper None, range [0.0, 1.0];
    /// Chi-square gate on position NIS (2 d.o.f.; 18.4 = 0.9999; infinite disables).
    position_gate_nis: "1", 18.4, paper None, range [1.0, f64::INFINITY];
    /// Chi-square gate on speed, course and yaw-window NIS (1 d.o.f.; 15.1 = 0.9999; infinite disables).
    scalar_gate_nis: "1", 15.1, paper None, range [1.0, f64::INFINITY];
    /// After GNSS positions or courses were gated continuously this long, re-acquire on GNSS.
    reacquire_after_s: "s", 10.0, paper None, range [0.1, 3600.0];
    /// A wheel step faster than this is a glitch or a counter wrap.
    max_wheel_rate_radps: "rad/s", 400.0, paper None, range [1.0, 1e4];
    /// A gap between wheel samples longer than this is not integrated.
    max_wheel_gap_s: "s", 1.0, paper None, range [1e-3, 60.0];
    /// Warm start: 1-sigma change of both radii together between drives (tyre temperature, load).
    warm_radius_sigma_m: "m", 3e-4, paper None, range [0.0, 0.1];
    /// Warm start: 1-sigma change of the radii's difference between drives.
    warm_differential_sigma_m: "m", 2e-5, paper None, range [0.0, 0.1];
    /// Warm start: 1-sigma change of the effective track between drives (load, tyre pressure).
    warm_track_sigma_m: "m", 0.005, paper None, range [0.0, 1.0];
    /// Warm start: 1-sigma change of `1/a` between drives.
    warm_inv_gyro_scale_sigma: "1", 1e-3, paper None, range [0.0, 0.5];
    /// Warm start: 1-sigma change of the gyro bias between power cycles.
    warm_gyro_bias_sigma_radps: "rad/s", 2e-3, paper None, range [0.0, 1.0];
}

impl Tuning {
    /// Check every field against its range ([`Tuning::FIELDS`]); the error names the field, its
    /// value and the range.
    pub fn validate(&self) -> Result<()> {
        for (&(field, unit, min, max), value) in Self::RANGES.iter().zip(self.values()) {
            if !within(value, min, max) {
                return Err(Error::OutOfBounds { field, value, min, max, unit });
            }
        }
        if self.speed_window_max_s < self.speed_window_s * 0.5 {
            return Err(Error::InvalidConfig {
                field: "speed_window_max_s",
                reason: "must be at least half of speed_window_s",
            });
        }
        Ok(())
    }
}

/// `x`'s place in the order of the doubles, by its bits: the magnitude's bits, negated for a
/// negative `x` (both zeros 0); `None` for NaN. For doubles that are not NaN, `order(a) <=
/// order(b)` exactly when `a <= b`: a range check without software `f64` comparisons (a
/// single-precision firmware validates its `f64` configuration in integers).
fn order(x: f64) -> Option<i64> {
    let magnitude = (x.to_bits() & !(1 << 63)) as i64;
    if magnitude > f64::INFINITY.to_bits() as i64 {
        None
    } else if x.is_sign_negative() {
        Some(-magnitude)
    } else {
        Some(magnitude)
    }
}

/// `min <= x && x <= max` (false for NaN), by [`order`].
fn within(x: f64, min: f64, max: f64) -> bool {
    matches!((order(x), order(min), order(max)), (Some(x), Some(min), Some(max)) if min <= x && x <= max)
}

/// `min < x && x < max` for finite bounds (false for NaN and the infinities), by [`order`].
fn finite_between(x: f64, min: f64, max: f64) -> bool {
    matches!((order(x), order(min), order(max)), (Some(x), Some(min), Some(max)) if min < x && x < max)
}

impl Tuning {
    /// [`Tuning::default`] as a constant (for a `static` [`Config`] in flash: [`ConfigStore`]).
    pub const DEFAULT: Self = Self::practical();
}

impl Default for Tuning {
    /// The default tuning: the paper's tables, except where a field's description says why not
    /// (the README's studies give the numbers).
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Everything a filter needs besides its measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Config {
    /// Vehicle geometry.
    pub vehicle: Vehicle,
    /// Noise and gates.
    pub tuning: Tuning,
    /// ENU origin; `None` takes the first accepted fix.
    pub origin: Option<Geodetic>,
}

impl Default for Config {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl Config {
    /// [`Config::default`] as a constant (for a `static` configuration in flash: [`ConfigStore`]).
    pub const DEFAULT: Self = Self { vehicle: Vehicle::DEFAULT, tuning: Tuning::DEFAULT, origin: None };

    /// Check ranges; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let v = &self.vehicle;
        if !finite_between(v.track_m, 0.1, 10.0) {
            return Err(Error::InvalidConfig { field: "vehicle.track_m", reason: "must be in (0.1, 10) m" });
        }
        if !finite_between(v.wheel_radius_m, 0.05, 2.0) {
            return Err(Error::InvalidConfig {
                field: "vehicle.wheel_radius_m",
                reason: "must be in (0.05, 2) m",
            });
        }
        if !v.antenna_m.iter().all(|&a| finite_between(a, -20.0, 20.0)) {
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

/// Where a [`Filter`](super::Filter)'s configuration lives, the filter's last type parameter:
/// in the filter ([`Config`] itself, the default: 384 bytes of its state), or outside it, e.g. a
/// firmware's constant configuration in flash, through a zero-sized type whose
/// [`ConfigStore::get`] returns a `static` (the filter then holds none of it), or a
/// `&'static Config` (a pointer; such a filter snapshots, but restores only with a store that
/// deserializes). The filter reads every value where it is, in `f64`, so the store moves no
/// result in either scalar.
///
/// ```
/// use wsnav_core::filter::{Config, ConfigStore, Fused};
/// use wsnav_core::Filter;
///
/// static CONFIG: Config = Config::DEFAULT;
/// #[derive(Clone, Copy, Debug, Default)]
/// struct Flash;
/// impl ConfigStore for Flash {
///     fn get(&self) -> &Config {
///         &CONFIG
///     }
/// }
/// let filter = Filter::<9, Fused, f32, Flash>::with_config(Flash).unwrap();
/// assert_eq!(filter.config(), &CONFIG);
/// assert_eq!(core::mem::size_of_val(&Flash), 0);
/// ```
pub trait ConfigStore: Clone + core::fmt::Debug {
    /// The configuration (validated once, when the filter is made). It must be the same value
    /// at every call: the filter checks it and builds its ENU frame from its origin only once,
    /// so a store that changed it behind the filter (interior mutability) would run unchecked.
    fn get(&self) -> &Config;
}

impl ConfigStore for Config {
    #[inline]
    fn get(&self) -> &Config {
        self
    }
}

impl ConfigStore for &'static Config {
    #[inline]
    fn get(&self) -> &Config {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ranges_validate_reads_are_the_fields_ones() {
        let tuning = Tuning::default();
        let values = tuning.values();
        assert_eq!(Tuning::RANGES.len(), Tuning::FIELDS.len());
        for ((&(name, unit, min, max), value), f) in Tuning::RANGES.iter().zip(values).zip(Tuning::FIELDS) {
            assert_eq!((name, unit), (f.name, f.unit));
            assert_eq!((min.to_bits(), max.to_bits()), (f.min.to_bits(), f.max.to_bits()));
            assert_eq!(Some(value), tuning.field(name));
        }
        let mut bad = tuning;
        bad.gnss_course_sigma_rad = f64::NAN;
        assert!(matches!(bad.validate(), Err(Error::OutOfBounds { field: "gnss_course_sigma_rad", .. })));
    }

    #[test]
    fn the_range_checks_by_bits_are_the_float_comparisons() {
        let values = [
            f64::NEG_INFINITY,
            -f64::MAX,
            -20.0,
            -1.0,
            -f64::MIN_POSITIVE,
            -5e-324,
            -0.0,
            0.0,
            5e-324,
            f64::MIN_POSITIVE,
            0.05,
            0.1,
            1.0,
            2.0,
            10.0,
            20.0,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        for x in values {
            for min in values {
                for max in values {
                    assert_eq!(super::within(x, min, max), min <= x && x <= max, "{x} in [{min}, {max}]");
                    if min.is_finite() && max.is_finite() {
                        assert_eq!(
                            super::finite_between(x, min, max),
                            min < x && x < max,
                            "{x} in ({min}, {max})"
                        );
                    }
                }
            }
        }
    }
}
