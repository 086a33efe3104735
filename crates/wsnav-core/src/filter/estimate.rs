//! What the filters report: the outcome of each push, their counters and their estimates.

use crate::real::Real;

/// What a push did.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Outcome {
    /// The state was propagated (wheel sample) or the input was recorded (gyro).
    Propagated,
    /// Bookkeeping only: the filter waits for a GNSS fix and course to initialise.
    Waiting,
    /// This measurement completed the initialisation.
    Initialised,
    /// At least one measurement update was applied; the largest NIS among them.
    Accepted {
        /// Normalised innovation squared.
        nis: f64,
    },
    /// The chi-square gate rejected the measurement (state unchanged).
    Gated {
        /// Normalised innovation squared.
        nis: f64,
    },
    /// Valid, but carried nothing usable now (duplicate stamp, too slow for a course...).
    Unused,
}

impl Outcome {
    /// Short name for adapters (`"accepted"`, `"gated"`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Propagated => "propagated",
            Self::Waiting => "waiting",
            Self::Initialised => "initialised",
            Self::Accepted { .. } => "accepted",
            Self::Gated { .. } => "gated",
            Self::Unused => "unused",
        }
    }

    /// The NIS of an accepted or gated update.
    pub fn nis(&self) -> Option<f64> {
        match *self {
            Self::Accepted { nis } | Self::Gated { nis } => Some(nis),
            _ => None,
        }
    }

    /// The outcome of a message that made several updates: accepted if any was (with the largest
    /// accepted NIS), else the last one's.
    pub(crate) fn merge(self, other: Self) -> Self {
        match (self, other) {
            (Self::Accepted { nis: a }, Self::Accepted { nis: b }) => Self::Accepted { nis: a.max(b) },
            (Self::Accepted { nis }, _) | (_, Self::Accepted { nis }) => Self::Accepted { nis },
            (_, o) => o,
        }
    }
}

/// Counters and the latest innovation statistics. The `last_*_nis` are NaN until the first
/// update of their kind.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Stats {
    /// Wheel samples propagated.
    pub wheel_samples: u64,
    /// GNSS positions applied.
    pub fixes_used: u64,
    /// GNSS positions rejected by the gate.
    pub fixes_gated: u64,
    /// GNSS velocities applied (course and/or speed).
    pub velocities_used: u64,
    /// GNSS velocity components rejected by the gate.
    pub velocities_gated: u64,
    /// GNSS speeds without a course pushed (body-frame velocities): no course updates from them.
    pub speeds_without_course: u64,
    /// Wheel-differential yaw-window updates applied (gyro models).
    pub yaw_windows_used: u64,
    /// Yaw windows rejected by the gate.
    pub yaw_windows_gated: u64,
    /// Times the filter re-acquired on GNSS after a long run of gated fixes or courses.
    pub reacquisitions: u64,
    /// Times the gyro was declared faulty (its yaw disagreed with the wheels' for 1 s).
    pub gyro_faults: u64,
    /// Times the wheel clock jumped back and the filter re-anchored its clocks.
    pub clock_resets: u64,
    /// GNSS messages ignored as duplicates or older than the previous one.
    pub gnss_duplicates: u64,
    /// Times a calibration (radii or gyro) was reopened because the innovations contradicted it.
    pub calibration_reopened: u64,
    /// Times the ENU frame's origin moved to keep the plane local (long drives).
    pub frame_moves: u64,
    /// Wheel angle wraps (modulo 2 pi counters) unwrapped.
    pub wheel_wraps: u64,
    /// Times a wheel sensor stuck while the other turned (its turn was then rebuilt).
    pub wheel_stuck: u64,
    /// Times unsigned wheels were found to drive the other way (the GNSS course turned round).
    pub direction_changes: u64,
    /// Times the filter took a value from the configuration check where the configuration was
    /// implausible (a radius, a track, a gyro scale: [`crate::check`]).
    pub followed_data: u64,
    /// Times a warm start's calibration was dropped for the cold start (it disagreed with the
    /// GNSS: another car's).
    pub calibration_dropped: u64,
    /// Times the radii were reopened after a standstill because the innovations said they had
    /// stepped (a tyre changed).
    pub radius_steps: u64,
    /// Latest position NIS (2 d.o.f.).
    pub last_position_nis: f64,
    /// Latest speed NIS (1 d.o.f.).
    pub last_speed_nis: f64,
    /// Latest course NIS (1 d.o.f.).
    pub last_course_nis: f64,
    /// Latest yaw-window NIS (1 d.o.f.).
    pub last_yaw_nis: f64,
    /// Fused filter: wheel-heading updates applied (the wheels' heading taken as a heading).
    pub wheel_heading_used: u64,
    /// Fused filter: wheel-heading updates rejected by the gate (a bump, a slide)...
    pub wheel_heading_gated: u64,
    /// ...and the restarts of the wheel heading from the filter's they led to (or a gyro fault).
    pub wheel_heading_restarts: u64,
    /// Fused filter: latest wheel-heading NIS (1 d.o.f.).
    pub last_wheel_heading_nis: f64,
    /// Fused filter: the wheel heading's noise learnt from the wheels' and the gyro's headings
    /// (rad/sqrt(m) driven; NaN until learnt).
    pub wheel_heading_noise_rad_per_sqrt_m: f64,
    /// The factor on the wheel heading's tuned process variance, matched to the course
    /// innovations (1: the tuned noise fits; see `adaptive`).
    pub heading_noise_scale: f64,
    /// Fused filter: the factor on the gyro bias's tuned random-walk variance, matched to how
    /// the GNSS-aided bias estimate moves (1 until matched; see `bias_walk`).
    pub gyro_bias_walk_factor: f64,
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            wheel_samples: 0,
            fixes_used: 0,
            fixes_gated: 0,
            velocities_used: 0,
            speeds_without_course: 0,
            velocities_gated: 0,
            yaw_windows_used: 0,
            yaw_windows_gated: 0,
            reacquisitions: 0,
            gyro_faults: 0,
            clock_resets: 0,
            gnss_duplicates: 0,
            calibration_reopened: 0,
            frame_moves: 0,
            wheel_wraps: 0,
            wheel_stuck: 0,
            direction_changes: 0,
            followed_data: 0,
            calibration_dropped: 0,
            radius_steps: 0,
            last_position_nis: f64::NAN,
            last_speed_nis: f64::NAN,
            last_course_nis: f64::NAN,
            last_yaw_nis: f64::NAN,
            wheel_heading_used: 0,
            wheel_heading_gated: 0,
            wheel_heading_restarts: 0,
            last_wheel_heading_nis: f64::NAN,
            wheel_heading_noise_rad_per_sqrt_m: f64::NAN,
            heading_noise_scale: 1.0,
            gyro_bias_walk_factor: 1.0,
        }
    }
}

/// A counter as the filter keeps it ([`KeptStats`]): 32 bits, saturating at `u32::MAX` (a
/// count of GNSS epochs or updates reaches it after 13 years at 10 Hz), reported as `u64`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(transparent))]
pub(crate) struct Count(u32);

impl core::ops::AddAssign<u32> for Count {
    fn add_assign(&mut self, n: u32) {
        self.0 = self.0.saturating_add(n);
    }
}

impl PartialEq<u32> for Count {
    fn eq(&self, n: &u32) -> bool {
        self.0 == *n
    }
}

impl PartialOrd<u32> for Count {
    fn partial_cmp(&self, n: &u32) -> Option<core::cmp::Ordering> {
        Some(self.0.cmp(n))
    }
}

macro_rules! kept_stats {
    (wide: $($w:ident),*; counts: $($c:ident),*; values: $($v:ident),* $(,)?) => {
        /// [`Stats`] as a filter keeps them: the same fields, the counters of events at most
        /// GNSS-rate in 32 bits ([`Count`]), the wheel samples (1 kHz: `u32` would last 50 days
        /// of driving) in 64, the values in the filter's scalar (the NIS are `S` values: kept
        /// exactly; in f32 the learnt noise scales are reported to f32's precision).
        /// [`KeptStats::stats`] gives the public form.
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        #[cfg_attr(
            feature = "serde",
            serde(bound(
                serialize = "S: Real + serde::Serialize",
                deserialize = "S: Real + serde::Deserialize<'de>"
            ))
        )]
        pub(crate) struct KeptStats<S: Real = f64> {
            $(pub $w: u64,)*
            $(pub $c: Count,)*
            $(pub $v: S,)*
        }

        impl<S: Real> Default for KeptStats<S> {
            fn default() -> Self {
                let s = Stats::default();
                Self { $($w: s.$w,)* $($c: Count(s.$c as u32),)* $($v: S::of(s.$v),)* }
            }
        }

        impl<S: Real> KeptStats<S> {
            /// The public form.
            pub fn stats(&self) -> Stats {
                Stats { $($w: self.$w,)* $($c: u64::from(self.$c.0),)* $($v: self.$v.to_f64(),)* }
            }
        }
    };
}

kept_stats! {
    wide: wheel_samples;
    counts: fixes_used, fixes_gated, velocities_used, velocities_gated, speeds_without_course,
        yaw_windows_used, yaw_windows_gated, reacquisitions, gyro_faults, clock_resets,
        gnss_duplicates, calibration_reopened, frame_moves, wheel_wraps, wheel_stuck,
        direction_changes, followed_data, calibration_dropped, radius_steps, wheel_heading_used,
        wheel_heading_gated, wheel_heading_restarts;
    values: last_position_nis, last_speed_nis, last_course_nis, last_yaw_nis,
        last_wheel_heading_nis, wheel_heading_noise_rad_per_sqrt_m, heading_noise_scale,
        gyro_bias_walk_factor,
}

impl Stats {
    /// Every counter and statistic by name, for adapters that print or export them.
    pub fn fields(&self) -> [(&'static str, f64); 31] {
        [
            ("wheel_samples", self.wheel_samples as f64),
            ("fixes_used", self.fixes_used as f64),
            ("fixes_gated", self.fixes_gated as f64),
            ("velocities_used", self.velocities_used as f64),
            ("velocities_gated", self.velocities_gated as f64),
            ("speeds_without_course", self.speeds_without_course as f64),
            ("yaw_windows_used", self.yaw_windows_used as f64),
            ("yaw_windows_gated", self.yaw_windows_gated as f64),
            ("reacquisitions", self.reacquisitions as f64),
            ("gyro_faults", self.gyro_faults as f64),
            ("clock_resets", self.clock_resets as f64),
            ("gnss_duplicates", self.gnss_duplicates as f64),
            ("calibration_reopened", self.calibration_reopened as f64),
            ("frame_moves", self.frame_moves as f64),
            ("wheel_wraps", self.wheel_wraps as f64),
            ("wheel_stuck", self.wheel_stuck as f64),
            ("direction_changes", self.direction_changes as f64),
            ("followed_data", self.followed_data as f64),
            ("calibration_dropped", self.calibration_dropped as f64),
            ("radius_steps", self.radius_steps as f64),
            ("last_position_nis", self.last_position_nis),
            ("last_speed_nis", self.last_speed_nis),
            ("last_course_nis", self.last_course_nis),
            ("last_yaw_nis", self.last_yaw_nis),
            ("wheel_heading_used", self.wheel_heading_used as f64),
            ("wheel_heading_gated", self.wheel_heading_gated as f64),
            ("wheel_heading_restarts", self.wheel_heading_restarts as f64),
            ("last_wheel_heading_nis", self.last_wheel_heading_nis),
            ("wheel_heading_noise_rad_per_sqrt_m", self.wheel_heading_noise_rad_per_sqrt_m),
            ("heading_noise_scale", self.heading_noise_scale),
            ("gyro_bias_walk_factor", self.gyro_bias_walk_factor),
        ]
    }
}

/// One estimate of the rear-axle centre, in the filter's ENU frame. The full state and its
/// covariance are [`Filter::ekf`](super::Filter::ekf)'s. In `f64` ([`Filter::estimate`]), or in
/// the filter's scalar (`T = S`: [`Filter::estimate_in`], for a firmware that reads it in `f32`).
///
/// [`Filter::estimate`]: super::Filter::estimate
/// [`Filter::estimate_in`]: super::Filter::estimate_in
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Estimate<T = f64> {
    /// Time of the last wheel sample (ns).
    pub stamp_ns: i64,
    /// East (m).
    pub east_m: T,
    /// North (m).
    pub north_m: T,
    /// Yaw, counter-clockwise from east, wrapped to (-pi, pi] (rad).
    pub yaw_rad: T,
    /// Speed over ~0.2 s of wheel travel (m/s).
    pub speed_mps: T,
    /// Yaw rate, positive left (rad/s): corrected gyro for gyro models, wheel difference otherwise.
    pub yaw_rate_radps: T,
    /// Left rear effective radius (m).
    pub radius_left_m: T,
    /// Right rear effective radius (m).
    pub radius_right_m: T,
    /// Gyro scale `a` of eq. 38 (gyro models).
    pub gyro_scale: Option<T>,
    /// Gyro bias `b` of eq. 38 (rad/s, gyro models).
    pub gyro_bias_radps: Option<T>,
    /// The effective rear track and its 1-sigma (m), where the filter learns it (wheel-speed
    /// and fused filters).
    pub track_and_sigma_m: Option<(T, T)>,
    /// A GNSS update was accepted within the last second.
    pub gnss_used: bool,
    /// 1-sigma of east and north (m).
    pub sigma_east_north_m: [T; 2],
    /// 1-sigma of yaw (rad).
    pub sigma_yaw_rad: T,
    /// State names, in order ([`Model::STATE_NAMES`](super::Model::STATE_NAMES)).
    #[cfg_attr(feature = "serde", serde(with = "crate::snapshot::state_names"))]
    pub state_names: &'static [&'static str],
}
