//! The configuration check: what the data say about the configuration, compared with what it
//! claims (sans IO, no allocation; the [`Session`](crate::session::Session) feeds it).
//!
//! A misconfigured car (the rear wheels exchanged, a wheel speed in km/h read as m/s, a track
//! 40 % off, a gyro in deg/s or turning the wrong way, latitudes in radians, another car's
//! calibration) gives a filter that gates most of its GNSS and ends far off, while every
//! measurement on its own looks fine. The data reveal each of these plainly once the car has
//! driven a little with GNSS: the check compares, block by block (about a second of driving at
//! [`MIN_SPEED_MPS`] or faster, between two GNSS velocity epochs),
//! - the wheel travel at the configured radius with the GNSS distance: their ratio is the *speed
//!   scale* `s` (the effective radius over `vehicle.wheel_radius_m`; 1/3.6 for km/h read as m/s);
//! - the wheel-difference yaw at the configured radius and track, `psi_w`, with the GNSS course
//!   change `psi_c` and the wheel travel `d`: `psi_w = k psi_c + beta d` by a robust least-squares
//!   fit, where `k s` is the effective track over the configured one (negative: the wheels are
//!   exchanged; near zero: they are one wheel twice) and `-beta tw` the radii's relative
//!   difference (`(R_r - R_l) / R`, eq. 26 with unequal radii);
//! - the raw gyro integral `psi_g` with the course change and the time `T`: `psi_g = a psi_c + b T`,
//!   `a` the gyro's scale (negative: it turns the wrong way; 57.3: deg/s read as rad/s);
//! - the displacement between GNSS fixes five seconds or more apart with the GNSS distance over
//!   the same time (0.017: latitude and longitude in radians).
//!
//! The fits are robust: a block whose speed ratio is far from the median (a GNSS velocity
//! disturbed by multipath) is left out, and the yaw fits reweight large residuals (Huber), so
//! that a few seconds of a jumping GNSS course do not bias them. Each quantity is judged once
//! it is known well enough, with a margin of [`MARGIN_SIGMAS`] of its own uncertainty from each
//! threshold, and then no more: a [`Finding`] per quantity at most. The thresholds come from the
//! distributions measured over correct setups (the paper's scenarios, `SimConfig::random` and
//! `random_wide` drives, the RAV4; `crates/wsnav-sim/examples/selfcheck.rs`), beyond their
//! extremes: see each constant.
//!
//! Physically impossible values are [`Severity::Error`] (the run stops, naming the key and the
//! value the data imply); implausible ones [`Severity::Warning`], and the session makes the
//! filter follow the data. A warm start's calibration is compared with the same data
//! ([`Finding::WarmStart`]); the session drops one that disagrees.
//!
//! What it cannot tell: the front wheels mapped as the rear ones (their difference gives the
//! yaw rate as well, and their mean speed exceeds the rear axle's only in tight turns), and a
//! check needs a turn for the yaw quantities: on a straight highway only the speed scale and the
//! position scale are judged. A turn is one the sensor follows (the squared correlation of its
//! levels with the course's at least `MIN_FIT_R2`), or one of a large spread, or one the other
//! sensor confirms: the GNSS course's noise alone (0.06 rad in stop-and-go on a straight road)
//! attenuates a slope toward zero, which would read as one wheel twice or a dead gyro. Wheels
//! that turn apart by more than any axle does (a sensor stuck, or catching up) end a stretch.

use core::cmp::Ordering;

use libm::{fabs, sqrt};

use crate::calibration::Calibration;
use crate::filter::wrap_angle;

/// Blocks are taken at this speed or faster (m/s): slower, the GNSS course is noise.
pub const MIN_SPEED_MPS: f64 = 3.0;
/// A block spans at least this long (s).
pub const BLOCK_S: f64 = 1.0;
/// Driving (blocks) before anything is judged (s).
pub const MIN_DRIVING_S: f64 = 30.0;
/// A quantity is judged once it lies this many of its sigmas beyond a threshold (or inside the
/// band, when it is fine).
pub const MARGIN_SIGMAS: f64 = 4.0;
/// Speed scales outside `[1/x, x]` are implausible (a warning; the filter takes the data's
/// radius). Correct setups measured: 0.95-1.04 (nominal radius 0.31 m against 0.30-0.32 m
/// tyres), 0.89 with a spare tyre 5 cm smaller (the mean of the two radii); the RAV4's CAN
/// speeds 1.00.
pub const SPEED_SCALE_WARN: f64 = 1.18;
/// Speed scales outside `[1/x, x]` are impossible for the configured wheels (an error):
/// 1.609 (mph read as km/h) and beyond, 3.6 (km/h read as m/s), 9.55 (rpm as rad/s).
pub const SPEED_SCALE_ERROR: f64 = 1.5;
/// An effective track more than this fraction above the configured one is implausible (a
/// warning naming both; the filter takes the data's): tyre scrub makes the effective track
/// *smaller* than the geometric one, never larger. Correct simulated setups (the configured
/// track the simulated one): track ratios 0.936-1.027 (61 drives with a turn, the `selfcheck`
/// example, seeds 0-29 at 120 s).
pub const TRACK_WARN_OVER: f64 = 0.10;
/// An effective track more than this fraction under the configured one is implausible (a
/// warning). Real cars' effective tracks are 4-10 % under their spec sheet's (1.35-1.44 m
/// against 1.50 m: the contact patches scrub), and the check's own estimate scatters down to
/// 0.936 on correct simulated setups: together 0.84. A 10 % band would warn on correct setups;
/// 20 % leaves a margin beyond both.
pub const TRACK_WARN_UNDER: f64 = 0.20;
/// An effective track more than this fraction above the configured one is impossible (an
/// error): `track_m = 1.0` on a 1.6 m car is +60 %.
pub const TRACK_ERROR_OVER: f64 = 0.30;
/// An effective track more than this fraction under the configured one is impossible (an
/// error): three times the largest tyre scrub.
pub const TRACK_ERROR_UNDER: f64 = 0.30;
/// A wheel yaw rate below this fraction of the GNSS course rate (or negative) is no rear
/// axle's: the wheels are exchanged (negative) or one wheel twice (near zero).
pub const MIN_WHEEL_YAW_RATIO: f64 = 0.3;
/// Gyro scales more than this fraction from 1 are implausible (a warning; the filter takes the
/// data's). Correct setups measured: within 3.5 % (cheap MEMS gyros of 3 %).
pub const GYRO_SCALE_WARN: f64 = 0.10;
/// Gyro scales outside `[1/x, x]` (or negative) are impossible (an error): deg/s read as rad/s
/// is 57.3, rad/s as deg/s 0.017.
pub const GYRO_SCALE_ERROR: f64 = 1.5;
/// GNSS positions that move less than this fraction of the GNSS distance, or more than its
/// inverse, are impossible (latitude and longitude in radians: 0.017). Correct setups: 0.9-1.05.
pub const POSITION_SCALE_ERROR: f64 = 0.5;
/// A warm start's radii whose mean differs from the data's by more than this fraction (and by
/// [`MARGIN_SIGMAS`]) are another car's (tyres change by a few tenths of a per cent between
/// drives).
pub const WARM_SCALE_TOLERANCE: f64 = 0.01;
/// A warm start's relative radius difference `(R_r - R_l) / R` that differs from the data's by
/// more than this (and by [`MARGIN_SIGMAS`]) is another car's.
pub const WARM_DIFFERENTIAL_TOLERANCE: f64 = 0.001;
/// A warm start's gyro scale that differs from the data's by more than this fraction (and by
/// [`MARGIN_SIGMAS`]) is another gyro's.
pub const WARM_GYRO_TOLERANCE: f64 = 0.02;

/// Blocks kept for the fits: two minutes of driving; beyond, a new block with more turn
/// replaces the one with the least.
const CAPACITY: usize = 128;
/// Epochs further apart than this (ns) end a block.
const MAX_EPOCH_GAP_NS: i64 = 1_500_000_000;
/// Wheel angles older than this at a GNSS epoch (ns) are no measurement of it.
const STALE_WHEELS_NS: i64 = 300_000_000;
/// Metres per degree of latitude (and of longitude on the equator), for the position scale.
const M_PER_DEG: f64 = 111_195.0;
/// Fix pairs at least this far apart in time (ns) give a position-scale sample...
const FIX_SPAN_NS: i64 = 5_000_000_000;
/// ...when the GNSS distance between them is at least this (m).
const FIX_MIN_DISTANCE_M: f64 = 15.0;
/// Position-scale samples before it is judged.
const FIX_SAMPLES: usize = 8;
/// Blocks whose speed ratio is this many robust sigmas from the median are GNSS trouble.
const SPEED_OUTLIER_SIGMAS: f64 = 6.0;
/// Huber's constant (robust sigmas).
const HUBER: f64 = 2.0;
/// Rows kept between two evaluations.
const EVALUATE_EVERY: u32 = 5;
/// A course step faster than this (rad/s, plus 0.5 rad) is a GNSS glitch, not a turn.
const MAX_YAW_RATE_RADPS: f64 = 1.5;
/// Rear wheels turn apart by at most this fraction of their summed turns between two epochs:
/// in the tightest turn a car drives, the inner wheel still turns 70 % as far as the outer
/// (0.18). Beyond, a sensor is stuck or catches up after sticking (the filter rebuilds such a
/// wheel's turn; the check leaves the stretch), whatever the track, radius or unit configured.
const MAX_WHEELS_APART: f64 = 0.5;
/// ...beyond the encoders' quantisation (rad, three ticks at 100 ticks/rev).
const WHEEL_SLACK_RAD: f64 = 0.2;
/// Rows a fit needs.
const MIN_FIT_ROWS: usize = 20;
/// A yaw fit is judged when the sensor follows the course this closely (the squared
/// correlation of their levels beyond each piece's line): the course is then a turn, not the
/// GNSS velocity's noise. With the noise in the course, the slope is attenuated by about this
/// factor, so it bounds the bias toward zero (5 %, within the gyro's 10 % band).
const MIN_FIT_R2: f64 = 0.95;
/// ...or when the course spreads this much (RMS about each piece's line, rad): a course noise
/// of 0.1 rad (multipath, speeds near [`MIN_SPEED_MPS`]) then attenuates the slope by 4 %.
/// Below, a sensor that does not follow the course (one wheel read twice, a gyro that does not
/// turn) is judged only when the other sensor follows it (see [`ConfigCheck::evaluate`]): on a
/// straight road in stop-and-go traffic the course's noise spreads 0.06 rad with neither the
/// wheels nor the gyro turning, and a slope of zero is no finding there.
const SOLE_TURN_SPREAD_RAD: f64 = 0.5;
/// A sensor whose ratio to the course is this far from 1 in magnitude (and that follows it,
/// [`MIN_FIT_R2`]) confirms that the course turned.
const CONFIRMING_RATIO: (f64, f64) = (0.7, 1.4);
/// The course sums must spread this much (RMS about each stretch's mean, rad) before a yaw fit
/// is taken: a turn.
const MIN_TURN_SPREAD_RAD: f64 = 0.05;
/// A stretch is fitted in pieces of at most this long (s), each with its own constant and its
/// own rate of the radii's difference (or the gyro's bias).
const PIECE_S: f64 = 20.0;
/// Groups of the jackknife.
const JACKKNIFE_GROUPS: usize = 8;
/// Reweighting iterations.
const IRLS_ITERATIONS: usize = 5;

/// What a wheel sample carried, for naming the key a finding is about.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WheelKind {
    /// Nothing yet.
    #[default]
    Unknown,
    /// Cumulative angles (rad).
    Angles,
    /// Rates (rad/s).
    Rates,
    /// Speeds over ground (m/s), taken at the nominal radius.
    Speeds,
}

/// How sure a finding is that the configuration is wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Severity {
    /// Implausible: the run goes on, the filter follows the data.
    Warning,
    /// Physically impossible: the run stops.
    Error,
}

/// What the data say about one configured quantity. Ratios are data over configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Finding {
    /// The GNSS distance over the wheel travel at the configured radius (the effective radius
    /// over `vehicle.wheel_radius_m`; for wheel speeds in m/s, their scale error).
    SpeedScale {
        /// Implausible or impossible.
        severity: Severity,
        /// The scale.
        scale: f64,
        /// Its 1-sigma.
        sigma: f64,
        /// The configured radius (m).
        wheel_radius_m: f64,
        /// What the wheel samples were.
        wheels: WheelKind,
    },
    /// The wheel yaw rate (configured radius and track) is `ratio` times the GNSS course rate:
    /// negative, the rear wheels are exchanged; near zero, one wheel is read twice.
    WheelYaw {
        /// The ratio (at the data's radius: the effective track over the configured one).
        ratio: f64,
        /// Its 1-sigma.
        sigma: f64,
    },
    /// The effective track the wheels imply is far from the configured one.
    Track {
        /// Implausible or impossible.
        severity: Severity,
        /// The configured track (m).
        configured_m: f64,
        /// The effective track the data imply (m).
        data_m: f64,
        /// Its 1-sigma (m).
        sigma_m: f64,
    },
    /// The gyro's integral is `scale` times the GNSS course change (its scale `a`; negative:
    /// it turns the other way).
    GyroScale {
        /// Implausible or impossible.
        severity: Severity,
        /// The scale.
        scale: f64,
        /// Its 1-sigma.
        sigma: f64,
    },
    /// GNSS positions move `ratio` times the GNSS distance (0.017: latitude and longitude in
    /// radians).
    PositionScale {
        /// The ratio (median over fix pairs).
        ratio: f64,
    },
    /// The warm start's calibration disagrees with the data: another car's, or tyres changed.
    WarmStart {
        /// Which part.
        part: WarmPart,
        /// The calibration's value.
        calibration: f64,
        /// The data's.
        data: f64,
        /// The data's 1-sigma.
        sigma: f64,
    },
}

/// The part of a calibration that disagrees with the data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum WarmPart {
    /// The mean radius (m).
    MeanRadius,
    /// The relative radius difference `(R_r - R_l) / R`.
    Differential,
    /// The gyro scale.
    GyroScale,
}

impl Finding {
    /// Its severity (a disagreeing warm start is dropped: a warning).
    pub fn severity(&self) -> Severity {
        match self {
            Self::SpeedScale { severity, .. }
            | Self::Track { severity, .. }
            | Self::GyroScale { severity, .. } => *severity,
            Self::WheelYaw { .. } | Self::PositionScale { .. } => Severity::Error,
            Self::WarmStart { .. } => Severity::Warning,
        }
    }
}

/// The findings of a check (at most one per quantity).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Findings {
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<8, _>"))]
    len: usize,
    items: [Option<Finding>; 8],
}

impl Findings {
    /// One finding.
    pub fn of(f: Finding) -> Self {
        let mut all = Self::default();
        all.push(f);
        all
    }

    /// Add one (beyond eight, dropped).
    pub fn push(&mut self, f: Finding) {
        if let Some(slot) = self.items.get_mut(self.len) {
            *slot = Some(f);
            self.len += 1;
        }
    }

    /// The findings, in the order they were made.
    pub fn iter(&self) -> impl Iterator<Item = &Finding> {
        self.items.iter().take(self.len).flatten()
    }

    /// No finding.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The first finding of [`Severity::Error`].
    pub fn error(&self) -> Option<Finding> {
        self.iter().find(|f| f.severity() == Severity::Error).copied()
    }
}

/// The filter's cumulative rear wheel angles (at the nominal radius for wheel speeds) at a GNSS
/// epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WheelAngles {
    /// The stamp of the wheel sample they come from (ns).
    pub wheel_stamp_ns: i64,
    /// Rear-left (rad).
    pub left_rad: f64,
    /// Rear-right (rad).
    pub right_rad: f64,
}

/// The raw gyro's integral, kept by the check itself: every sample counts, also those a filter
/// refuses (a gyro in deg/s reads beyond the filters' 20 rad/s in turns).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct GyroIntegral {
    /// The last sample's stamp (ns) and rate (rad/s), held until the next.
    last: Option<(i64, f64)>,
    angle_rad: f64,
}

/// A gyro silent for longer than this (ns) is not being read.
const GYRO_STALE_NS: i64 = 500_000_000;

/// What the configuration claims.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Claims {
    /// `vehicle.wheel_radius_m` (m).
    pub wheel_radius_m: f64,
    /// `vehicle.track_m` (m).
    pub track_m: f64,
    /// `vehicle.antenna_m` (m): the GNSS course is the antenna's, `yaw + atan2(r lx, v - r ly)`
    /// (section 2.2), which the check takes off.
    pub antenna_m: [f64; 2],
    /// The warm start's calibration.
    pub warm: Option<Calibration>,
}

/// One GNSS velocity epoch with the wheels at it.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Epoch {
    stamp_ns: i64,
    speed_mps: f64,
    course_rad: Option<f64>,
    angles: WheelAngles,
    gyro_rad: Option<f64>,
}

/// The running sums of a stretch of driving since it began (a segment: driving at
/// [`MIN_SPEED_MPS`] or faster with GNSS, without a gap), sampled at one epoch: wheel travel at
/// the configured radius (m), GNSS distance (m), wheel yaw at the configured radius and track
/// (rad), course change (rad; NaN without courses), raw gyro integral (rad; NaN without a
/// gyro), time (s).
///
/// The fits regress these levels, not their increments: the course's noise (and the wheels'
/// quantisation) is that of the two ends alone, however long the stretch, while the turn
/// grows; increments over a second would carry the whole noise of two epochs each, and with
/// little turning bias the slopes toward zero (errors in the regressor).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Row {
    /// The stretch, and the piece of it (see [`levels_fit`]).
    stretch: u32,
    segment: u32,
    wheel_m: f64,
    gnss_m: f64,
    wheel_yaw_rad: f64,
    course_rad: f64,
    gyro_rad: f64,
    time_s: f64,
}

/// A [`Row`] as the store keeps it: the wheel travel and the GNSS distance in f64 (the speed
/// scale takes their differences between consecutive rows, metres out of kilometres, and stays
/// exact), the yaw levels and the time in f32: 40 bytes instead of 56 (the store's 128 rows were
/// 7 KiB of a session's 21). The sums run in f64 ([`Stretch`]); each row is rounded once as it is
/// kept, by half a unit in the 24th bit: 0.1 microradian at 2 rad of course, 0.03 ms at 10
/// minutes, against a course noise of 0.06 rad. Measured over the `selfcheck` example's 133
/// correct drives of 300 s (seeds 0-59), against the f64 rows: the speed scales identical, the
/// track ratio, radius difference and gyro scale within 0.003 of their sigmas (relative 8e-5 at
/// most), no finding changed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Kept {
    stretch: u32,
    segment: u32,
    wheel_m: f64,
    gnss_m: f64,
    wheel_yaw_rad: f32,
    course_rad: f32,
    gyro_rad: f32,
    time_s: f32,
}

impl Kept {
    #[allow(clippy::cast_possible_truncation, reason = "the yaw levels and time are kept in f32, see above")]
    fn of(r: &Row) -> Self {
        Self {
            stretch: r.stretch,
            segment: r.segment,
            wheel_m: r.wheel_m,
            gnss_m: r.gnss_m,
            wheel_yaw_rad: r.wheel_yaw_rad as f32,
            course_rad: r.course_rad as f32,
            gyro_rad: r.gyro_rad as f32,
            time_s: r.time_s as f32,
        }
    }

    fn row(&self) -> Row {
        Row {
            stretch: self.stretch,
            segment: self.segment,
            wheel_m: self.wheel_m,
            gnss_m: self.gnss_m,
            wheel_yaw_rad: f64::from(self.wheel_yaw_rad),
            course_rad: f64::from(self.course_rad),
            gyro_rad: f64::from(self.gyro_rad),
            time_s: f64::from(self.time_s),
        }
    }
}

/// The stretch being driven: its last epoch, its sums, and when a row was last kept.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Stretch {
    last: Epoch,
    sums: Row,
    row_at_s: f64,
    piece_at_s: f64,
}

/// A robust two-parameter fit `y = p0 x0 + p1 x1` and its covariance.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Fit {
    p: [f64; 2],
    cov: [[f64; 2]; 2],
    /// The squared correlation of the sensor's levels with the course's (beyond each piece's
    /// line), and the course's RMS spread (rad).
    r2: f64,
    spread: f64,
}

impl Fit {
    /// The course is a turn by this fit alone.
    fn sees_a_turn(&self) -> bool {
        self.r2 >= MIN_FIT_R2 || self.spread >= SOLE_TURN_SPREAD_RAD
    }

    /// The sensor follows the course at `ratio` (its scale): the course turned.
    fn confirms(&self, ratio: f64) -> bool {
        self.r2 >= MIN_FIT_R2 && fabs(ratio) >= CONFIRMING_RATIO.0 && fabs(ratio) <= CONFIRMING_RATIO.1
    }
}

/// What is judged, once each.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[allow(clippy::struct_excessive_bools, reason = "one flag per quantity judged")]
struct Judged {
    speed: bool,
    yaw: bool,
    gyro: bool,
    position: bool,
    warm_scale: bool,
    warm_differential: bool,
    warm_gyro: bool,
}

/// The configuration check; see the module docs.
///
/// Once nothing is left to judge, the refits that fall due only refresh [`Latest`]: they are
/// not made then but noted ([`Pending`]) and made when the estimates are asked for
/// ([`ConfigCheck::latest`]) or before the store thins its rows, newest first, so that
/// usually one refit stands for many, with the same estimates to the bit.
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize))]
pub struct ConfigCheck {
    claims: Claims,
    wheels: WheelKind,
    gyro: GyroIntegral,
    stretch: Option<Stretch>,
    segments: u32,
    #[cfg_attr(feature = "serde", serde(with = "rows_serde"))]
    rows: [Kept; CAPACITY],
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<CAPACITY, _>"))]
    len: usize,
    /// Rows are kept this far apart (s): [`BLOCK_S`], doubled each time the store fills up.
    spacing_s: f64,
    kept: u32,
    driving_s: f64,
    /// The running GNSS distance (m) and the last velocity epoch's stamp and speed, for the
    /// position scale.
    gnss_distance_m: f64,
    last_velocity: Option<(i64, f64)>,
    /// The last fix kept: stamp, latitude, longitude (deg), GNSS distance then.
    fix: Option<(i64, f64, f64, f64)>,
    position_ratios: [f64; FIX_SAMPLES],
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<FIX_SAMPLES, _>"))]
    position_len: usize,
    judged: Judged,
    findings: Findings,
    /// The latest estimates: speed scale, its sigma; the effective track ratio and the relative
    /// radius difference; the gyro scale. Those of the refits in `pending` are not in it yet.
    latest: Latest,
    /// Refits due but not yet made (nothing left to judge). Not in a snapshot: it keeps
    /// `latest` with them made (the same bytes as had they been made when due).
    #[cfg_attr(feature = "serde", serde(skip))]
    pending: Pending,
}

/// Refits due but not made: the number of rows at each, oldest first. The rows a refit saw are
/// a prefix of the store until it thins them ([`ConfigCheck::keep`]), which makes them first.
#[derive(Clone, Copy, Debug, Default)]
struct Pending {
    len: usize,
    rows: [u8; PENDING],
}

/// Refits noted at most before they are made: a store's rows between two thinnings (at most
/// [`CAPACITY`]) at one refit every [`EVALUATE_EVERY`].
const PENDING: usize = CAPACITY / EVALUATE_EVERY as usize + 1;
// `Pending::rows` holds a row count as a `u8`.
const _: () = assert!(CAPACITY <= 255);

/// A snapshot of a [`ConfigCheck`]: its fields, with `latest` as the pending refits make it.
#[cfg(feature = "serde")]
#[derive(serde::Serialize)]
struct ConfigCheckRef<'a> {
    claims: &'a Claims,
    wheels: &'a WheelKind,
    gyro: &'a GyroIntegral,
    stretch: &'a Option<Stretch>,
    segments: &'a u32,
    #[serde(serialize_with = "rows_serde::serialize")]
    rows: &'a [Kept; CAPACITY],
    len: &'a usize,
    spacing_s: &'a f64,
    kept: &'a u32,
    driving_s: &'a f64,
    gnss_distance_m: &'a f64,
    last_velocity: &'a Option<(i64, f64)>,
    fix: &'a Option<(i64, f64, f64, f64)>,
    position_ratios: &'a [f64; FIX_SAMPLES],
    position_len: &'a usize,
    judged: &'a Judged,
    findings: &'a Findings,
    latest: Latest,
}

#[cfg(feature = "serde")]
impl serde::Serialize for ConfigCheck {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // Every field named (no `..`): one added to `ConfigCheck` (and so to its derived
        // `Deserialize`) does not compile until it is in `ConfigCheckRef` too, in the same place.
        let Self {
            claims,
            wheels,
            gyro,
            stretch,
            segments,
            rows,
            len,
            spacing_s,
            kept,
            driving_s,
            gnss_distance_m,
            last_velocity,
            fix,
            position_ratios,
            position_len,
            judged,
            findings,
            latest: _,
            pending: _,
        } = self;
        ConfigCheckRef {
            claims,
            wheels,
            gyro,
            stretch,
            segments,
            rows,
            len,
            spacing_s,
            kept,
            driving_s,
            gnss_distance_m,
            last_velocity,
            fix,
            position_ratios,
            position_len,
            judged,
            findings,
            latest: self.latest(),
        }
        .serialize(s)
    }
}

/// The check's latest estimates, for reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Latest {
    /// Blocks of driving gathered.
    pub blocks: usize,
    /// GNSS distance over wheel travel at the configured radius, and its 1-sigma.
    pub speed_scale: Option<(f64, f64)>,
    /// The wheel yaw over the course change at the data's radius (the effective track over the
    /// configured one), and its 1-sigma.
    pub track_ratio: Option<(f64, f64)>,
    /// The relative radius difference `(R_r - R_l) / R`, and its 1-sigma.
    pub differential: Option<(f64, f64)>,
    /// The gyro scale, and its 1-sigma.
    pub gyro_scale: Option<(f64, f64)>,
    /// The wheel yaw fit's and the gyro fit's squared correlation with the course and the
    /// course's spread (rad): how clearly the drive turned (see `MIN_FIT_R2`).
    pub fit_quality: [Option<(f64, f64)>; 2],
    /// The median GNSS displacement over GNSS distance.
    pub position_scale: Option<f64>,
}

impl ConfigCheck {
    /// A check of `claims`.
    pub fn new(claims: Claims) -> Self {
        Self {
            claims,
            wheels: WheelKind::Unknown,
            gyro: GyroIntegral::default(),
            stretch: None,
            segments: 0,
            rows: [Kept::default(); CAPACITY],
            len: 0,
            spacing_s: BLOCK_S,
            kept: 0,
            driving_s: 0.0,
            gnss_distance_m: 0.0,
            last_velocity: None,
            fix: None,
            position_ratios: [0.0; FIX_SAMPLES],
            position_len: 0,
            judged: Judged::default(),
            findings: Findings::default(),
            latest: Latest::default(),
            pending: Pending::default(),
        }
    }

    /// What was found so far.
    pub fn findings(&self) -> &Findings {
        &self.findings
    }

    /// The latest estimates (those of the refits due so far).
    pub fn latest(&self) -> Latest {
        let mut latest = self.latest;
        self.apply_pending(&mut latest);
        latest
    }

    /// The refits in `pending` into `latest`, newest first: a refit without a speed scale
    /// changes nothing; the newest one with sets the blocks, the speed scale and the fits'
    /// quality, and the track and radius difference (the gyro scale) come from the newest one
    /// with a wheel yaw (gyro) fit, as they would had each been made when due.
    fn apply_pending(&self, latest: &mut Latest) {
        let (mut base, mut yaw_done, mut gyro_done) = (false, false, false);
        for &len in self.pending.rows[..self.pending.len].iter().rev() {
            let rows = &self.rows[..usize::from(len)];
            let Some(scale) = speed_scale(rows) else { continue };
            let yaw = if yaw_done { None } else { yaw_fit(rows) };
            let gyro = if gyro_done { None } else { gyro_fit(rows) };
            if !base {
                base = true;
                latest.blocks = rows.len();
                latest.speed_scale = Some(scale);
                latest.fit_quality = [yaw.map(|f| (f.r2, f.spread)), gyro.map(|f| (f.r2, f.spread))];
            }
            if let Some(fit) = yaw {
                yaw_done = true;
                let (track, differential) = yaw_estimates(&fit, scale.0, self.claims.track_m);
                latest.track_ratio = Some(track);
                latest.differential = Some(differential);
            }
            if let Some(fit) = gyro {
                gyro_done = true;
                latest.gyro_scale = Some(gyro_estimate(&fit));
            }
            if yaw_done && gyro_done {
                break;
            }
        }
    }

    /// Make the refits that were due but deferred (nothing left to judge): [`ConfigCheck::latest`]
    /// and a snapshot otherwise make the newest of them again on every call.
    pub fn settle(&mut self) {
        if self.pending.len > 0 {
            let mut latest = self.latest;
            self.apply_pending(&mut latest);
            self.latest = latest;
            self.pending.len = 0;
        }
    }

    /// Nothing is left to judge: a refit would only refresh [`Latest`].
    fn nothing_to_judge(&self) -> bool {
        let j = &self.judged;
        j.speed
            && j.yaw
            && j.gyro
            && self
                .claims
                .warm
                .is_none_or(|c| j.warm_scale && j.warm_differential && (c.gyro.is_none() || j.warm_gyro))
    }

    /// The rows gathered, for studies: `[segment, wheel travel at the configured radius (m),
    /// GNSS distance (m), wheel yaw at the configured radius and track (rad), course change
    /// (rad, NaN without courses), raw gyro integral (rad, NaN without a gyro), time (s)]`,
    /// each the sum since its segment (a stretch of driving) began.
    pub fn blocks_gathered(&self) -> impl Iterator<Item = [f64; 7]> + '_ {
        self.rows().iter().map(Kept::row).map(|b| {
            [f64::from(b.segment), b.wheel_m, b.gnss_m, b.wheel_yaw_rad, b.course_rad, b.gyro_rad, b.time_s]
        })
    }

    /// The kind of the wheel samples (for naming keys).
    pub fn note_wheels(&mut self, kind: WheelKind) {
        self.wheels = kind;
    }

    /// A raw gyro sample (rad/s, counter-clockwise positive): integrated, the rate held until
    /// the next sample. Non-finite samples are ignored; a clock that jumps back restarts it.
    pub fn push_gyro(&mut self, stamp_ns: i64, yaw_rate_radps: f64) {
        if !yaw_rate_radps.is_finite() {
            return;
        }
        let g = &mut self.gyro;
        if let Some((t, r)) = g.last
            && stamp_ns > t
            && stamp_ns - t <= GYRO_STALE_NS
        {
            g.angle_rad += r * (stamp_ns - t) as f64 * 1e-9;
        }
        if g.last.is_none_or(|(t, _)| stamp_ns >= t || t - stamp_ns > GYRO_STALE_NS) {
            g.last = Some((stamp_ns, yaw_rate_radps));
        }
    }

    /// The gyro integral at `stamp_ns`, while the gyro is being read.
    fn gyro_at(&self, stamp_ns: i64) -> Option<f64> {
        let (t, r) = self.gyro.last?;
        let ahead = stamp_ns.saturating_sub(t);
        (ahead.abs() <= GYRO_STALE_NS).then_some(self.gyro.angle_rad + r * ahead as f64 * 1e-9)
    }

    /// A GNSS fix (antenna position): for the position scale.
    pub fn push_fix(&mut self, stamp_ns: i64, lat_deg: f64, lon_deg: f64) -> Option<Finding> {
        if self.judged.position || !(lat_deg.is_finite() && lon_deg.is_finite()) {
            return None;
        }
        let recent =
            self.last_velocity.is_some_and(|(t, _)| stamp_ns.saturating_sub(t).abs() <= MAX_EPOCH_GAP_NS);
        if !recent {
            self.fix = None;
            return None;
        }
        let Some((t, lat0, lon0, d0)) = self.fix else {
            self.fix = Some((stamp_ns, lat_deg, lon_deg, self.gnss_distance_m));
            return None;
        };
        if stamp_ns.saturating_sub(t) < FIX_SPAN_NS {
            return None;
        }
        self.fix = Some((stamp_ns, lat_deg, lon_deg, self.gnss_distance_m));
        let travelled_m = self.gnss_distance_m - d0;
        if travelled_m < FIX_MIN_DISTANCE_M {
            return None;
        }
        // A local flat approximation is ample for a ratio judged against 0.5.
        let north_m = (lat_deg - lat0) * M_PER_DEG;
        let east_m =
            wrap_angle((lon_deg - lon0).to_radians()).to_degrees() * M_PER_DEG * libm::cos(lat0.to_radians());
        let ratio = libm::hypot(east_m, north_m) / travelled_m;
        if let Some(slot) = self.position_ratios.get_mut(self.position_len) {
            *slot = ratio;
            self.position_len += 1;
        }
        if self.position_len < FIX_SAMPLES {
            return None;
        }
        self.judged.position = true;
        let mut r = self.position_ratios;
        let median = median(&mut r);
        self.latest.position_scale = Some(median);
        if !(POSITION_SCALE_ERROR..=1.0 / POSITION_SCALE_ERROR).contains(&median) {
            let f = Finding::PositionScale { ratio: median };
            self.findings.push(f);
            return Some(f);
        }
        None
    }

    /// A GNSS velocity (or speed) epoch, with the filter's wheel angles and yaw rate (rad/s)
    /// at its stamp; the findings it completed.
    pub fn push_velocity(
        &mut self,
        stamp_ns: i64,
        speed_mps: f64,
        course_rad: Option<f64>,
        angles: Option<WheelAngles>,
        yaw_rate_radps: f64,
    ) -> Findings {
        let mut out = Findings::default();
        if !speed_mps.is_finite() {
            return out;
        }
        if let Some((t, v)) = self.last_velocity
            && stamp_ns > t
            && stamp_ns.saturating_sub(t) <= MAX_EPOCH_GAP_NS
        {
            self.gnss_distance_m += 0.5 * (v + speed_mps) * (stamp_ns - t) as f64 * 1e-9;
        }
        self.last_velocity = Some((stamp_ns, speed_mps));
        let valid = speed_mps >= MIN_SPEED_MPS
            && angles.is_some_and(|a| {
                stamp_ns.saturating_sub(a.wheel_stamp_ns) <= STALE_WHEELS_NS
                    && a.left_rad.is_finite()
                    && a.right_rad.is_finite()
            });
        let Some(angles) = angles.filter(|_| valid) else {
            self.stretch = None;
            return out;
        };
        // The rear axle's course: the antenna's less the lever arm's share (section 2.2).
        let [lx, ly] = self.claims.antenna_m;
        let r = if yaw_rate_radps.is_finite() { yaw_rate_radps } else { 0.0 };
        let course_rad =
            course_rad.filter(|c| c.is_finite()).map(|c| c - libm::atan2(r * lx, speed_mps - r * ly));
        // And its speed: the antenna's is |(v - r ly, r lx)|.
        let along = speed_mps * speed_mps - (r * lx) * (r * lx);
        let speed_mps = if along > 0.0 { sqrt(along) + r * ly } else { speed_mps };
        let epoch = Epoch { stamp_ns, speed_mps, course_rad, angles, gyro_rad: self.gyro_at(stamp_ns) };
        let Some(mut stretch) = self.stretch.filter(|s| {
            stamp_ns > s.last.stamp_ns && stamp_ns.saturating_sub(s.last.stamp_ns) <= MAX_EPOCH_GAP_NS
        }) else {
            self.begin(epoch);
            return out;
        };
        let last = stretch.last;
        let dt_s = (stamp_ns - last.stamp_ns) as f64 * 1e-9;
        let (a, b) = (last.angles, epoch.angles);
        let (dl, dr) = (b.left_rad - a.left_rad, b.right_rad - a.right_rad);
        let r = self.claims.wheel_radius_m;
        let wheel_m = 0.5 * (dl + dr) * r;
        let course = match (last.course_rad, epoch.course_rad) {
            (Some(c0), Some(c1)) if stretch.sums.course_rad.is_finite() => wrap_angle(c1 - c0),
            _ => f64::NAN,
        };
        // Reversing (signed wheels), a course step no car turns (a GNSS glitch that would
        // wrap), or wheels no axle turns (a sensor stuck, or one catching up after it): the
        // stretch ends here.
        let apart = fabs(dr - dl) > MAX_WHEELS_APART * (fabs(dl) + fabs(dr)) + WHEEL_SLACK_RAD;
        if wheel_m < 0.0 || fabs(course) > MAX_YAW_RATE_RADPS * dt_s + 0.5 || apart {
            self.begin(epoch);
            return out;
        }
        let gyro = match (last.gyro_rad, epoch.gyro_rad) {
            (Some(g0), Some(g1)) => g1 - g0,
            _ => f64::NAN,
        };
        let s = &mut stretch.sums;
        s.wheel_m += wheel_m;
        s.gnss_m += 0.5 * (last.speed_mps + speed_mps) * dt_s;
        s.wheel_yaw_rad += (dr - dl) * r / self.claims.track_m;
        s.course_rad += course;
        s.gyro_rad += gyro;
        s.time_s += dt_s;
        self.driving_s += dt_s;
        stretch.last = epoch;
        let keep = s.time_s - stretch.row_at_s >= self.spacing_s;
        if keep {
            stretch.row_at_s = s.time_s;
            if s.time_s - stretch.piece_at_s >= PIECE_S {
                // A new piece of the stretch: its rows get their own constant and slope.
                stretch.piece_at_s = s.time_s;
                self.segments = self.segments.wrapping_add(1);
                s.segment = self.segments;
            }
            self.keep(*s);
        }
        self.stretch = Some(stretch);
        if keep {
            self.kept += 1;
            if self.kept.is_multiple_of(EVALUATE_EVERY) {
                if self.nothing_to_judge() && self.driving_s >= MIN_DRIVING_S {
                    if self.pending.len == PENDING {
                        self.settle();
                    }
                    self.pending.rows[self.pending.len] = self.len as u8;
                    self.pending.len += 1;
                } else {
                    self.evaluate(&mut out);
                }
            }
        }
        out
    }

    /// A new stretch begins at `epoch`: its first row, all sums zero.
    fn begin(&mut self, epoch: Epoch) {
        self.segments = self.segments.wrapping_add(1);
        let sums = Row {
            stretch: self.segments,
            segment: self.segments,
            course_rad: if epoch.course_rad.is_some() { 0.0 } else { f64::NAN },
            gyro_rad: if epoch.gyro_rad.is_some() { 0.0 } else { f64::NAN },
            ..Row::default()
        };
        self.stretch = Some(Stretch { last: epoch, sums, row_at_s: 0.0, piece_at_s: 0.0 });
        self.keep(sums);
    }

    /// Keep a row; when the store is full, every second row goes and rows are kept half as
    /// often from then on (the drive so far stays evenly covered).
    fn keep(&mut self, row: Row) {
        if self.len == CAPACITY {
            // The pending refits saw the rows as they are now.
            self.settle();
            for i in 0..CAPACITY / 2 {
                self.rows[i] = self.rows[2 * i + 1];
            }
            // Rows past `len` stay default: a snapshot keeps the rows in use only.
            self.rows[CAPACITY / 2..].fill(Kept::default());
            self.len = CAPACITY / 2;
            self.spacing_s *= 2.0;
        }
        self.rows[self.len] = Kept::of(&row);
        self.len += 1;
    }

    /// The rows kept so far.
    fn rows(&self) -> &[Kept] {
        &self.rows[..self.len]
    }

    /// Judge what can be judged now.
    fn evaluate(&mut self, out: &mut Findings) {
        if self.driving_s < MIN_DRIVING_S {
            return;
        }
        let Some((scale, scale_sigma)) = speed_scale(self.rows()) else { return };
        self.latest.blocks = self.len;
        self.latest.speed_scale = Some((scale, scale_sigma));
        let mut found = |f: Finding, all: &mut Findings| {
            all.push(f);
            out.push(f);
        };
        if !self.judged.speed {
            self.judged.speed = true;
            let far = |limit: f64| scale > limit || scale < 1.0 / limit;
            let severity = if far(SPEED_SCALE_ERROR) {
                Some(Severity::Error)
            } else if far(SPEED_SCALE_WARN) {
                Some(Severity::Warning)
            } else {
                None
            };
            if let Some(severity) = severity {
                let f = Finding::SpeedScale {
                    severity,
                    scale,
                    sigma: scale_sigma,
                    wheel_radius_m: self.claims.wheel_radius_m,
                    wheels: self.wheels,
                };
                found(f, &mut self.findings);
                if severity == Severity::Error {
                    // The rest of the check is no longer about this configuration.
                    self.judged = all_judged();
                    return;
                }
            }
        }
        if let Some(c) = self.claims.warm
            && !self.judged.warm_scale
        {
            let mean_m = 0.5 * (c.radius_right_m + c.radius_left_m);
            let calibration = mean_m / self.claims.wheel_radius_m;
            let tolerance = (WARM_SCALE_TOLERANCE * scale).max(MARGIN_SIGMAS * scale_sigma);
            self.judged.warm_scale = true;
            if fabs(calibration - scale) > tolerance {
                let f = Finding::WarmStart {
                    part: WarmPart::MeanRadius,
                    calibration: mean_m,
                    data: scale * self.claims.wheel_radius_m,
                    sigma: scale_sigma * self.claims.wheel_radius_m,
                };
                found(f, &mut self.findings);
                // Dropped: the rest of the calibration goes with it.
                self.judged.warm_differential = true;
                self.judged.warm_gyro = true;
            }
        }
        let yaw = yaw_fit(self.rows());
        let gyro = gyro_fit(self.rows());
        self.latest.fit_quality = [yaw.map(|f| (f.r2, f.spread)), gyro.map(|f| (f.r2, f.spread))];
        // Whether the course turned: by a fit alone, or confirmed by the other sensor (one
        // that does not follow the course is then the suspect, not the course).
        let yaw_turned = yaw.is_some_and(|f| f.sees_a_turn() || gyro.is_some_and(|g| g.confirms(g.p[0])));
        let gyro_turned =
            gyro.is_some_and(|f| f.sees_a_turn() || yaw.is_some_and(|y| y.confirms(y.p[0] * scale)));
        if let Some(fit) = yaw {
            let ((k, k_sigma), differential) = yaw_estimates(&fit, scale, self.claims.track_m);
            self.latest.track_ratio = Some((k, k_sigma));
            self.latest.differential = Some(differential);
            if !self.judged.yaw && yaw_turned {
                self.judge_yaw(k, k_sigma, &mut found);
            }
            if let Some(c) = self.claims.warm
                && !self.judged.warm_differential
                && self.judged.yaw
            {
                let mean_m = 0.5 * (c.radius_right_m + c.radius_left_m);
                let calibration = (c.radius_right_m - c.radius_left_m) / mean_m;
                let tolerance = WARM_DIFFERENTIAL_TOLERANCE.max(MARGIN_SIGMAS * differential.1);
                if fabs(calibration - differential.0) > tolerance {
                    self.judged.warm_differential = true;
                    self.judged.warm_gyro = true;
                    found(
                        Finding::WarmStart {
                            part: WarmPart::Differential,
                            calibration,
                            data: differential.0,
                            sigma: differential.1,
                        },
                        &mut self.findings,
                    );
                } else if differential.1 * MARGIN_SIGMAS < WARM_DIFFERENTIAL_TOLERANCE {
                    self.judged.warm_differential = true;
                }
            }
        }
        if let Some(fit) = gyro {
            let (a, a_sigma) = gyro_estimate(&fit);
            self.latest.gyro_scale = Some((a, a_sigma));
            if !self.judged.gyro && gyro_turned {
                self.judge_gyro(a, a_sigma, &mut found);
            }
            if let Some(g) = self.claims.warm.and_then(|c| c.gyro)
                && !self.judged.warm_gyro
                && self.judged.gyro
            {
                let tolerance = (WARM_GYRO_TOLERANCE * fabs(a)).max(MARGIN_SIGMAS * a_sigma);
                if fabs(g.scale - a) > tolerance {
                    self.judged.warm_gyro = true;
                    found(
                        Finding::WarmStart {
                            part: WarmPart::GyroScale,
                            calibration: g.scale,
                            data: a,
                            sigma: a_sigma,
                        },
                        &mut self.findings,
                    );
                } else if a_sigma * MARGIN_SIGMAS < WARM_GYRO_TOLERANCE {
                    self.judged.warm_gyro = true;
                }
            }
        }
    }

    /// The wheels' yaw over the course's, `k` (at the data's radius) with its sigma.
    fn judge_yaw(&mut self, k: f64, sigma: f64, found: &mut impl FnMut(Finding, &mut Findings)) {
        let m = MARGIN_SIGMAS * sigma;
        if k + m < MIN_WHEEL_YAW_RATIO {
            self.judged.yaw = true;
            found(Finding::WheelYaw { ratio: k, sigma }, &mut self.findings);
            return;
        }
        if k - m < MIN_WHEEL_YAW_RATIO {
            return; // not yet clear
        }
        // The effective track over the configured one, k, against an asymmetric band: tyre
        // scrub makes the effective track up to 10 % smaller than the geometric one.
        let (lo, hi) = (k - m, k + m);
        let beyond = |under: f64, over: f64| lo > 1.0 + over || hi < 1.0 - under;
        let severity = if beyond(TRACK_ERROR_UNDER, TRACK_ERROR_OVER) {
            Severity::Error
        } else if beyond(TRACK_WARN_UNDER, TRACK_WARN_OVER) {
            Severity::Warning
        } else {
            if lo >= 1.0 - TRACK_WARN_UNDER && hi <= 1.0 + TRACK_WARN_OVER {
                self.judged.yaw = true;
            }
            return;
        };
        self.judged.yaw = true;
        let tw = self.claims.track_m;
        found(
            Finding::Track { severity, configured_m: tw, data_m: k * tw, sigma_m: sigma * tw },
            &mut self.findings,
        );
    }

    /// The gyro's scale `a` with its sigma.
    fn judge_gyro(&mut self, a: f64, sigma: f64, found: &mut impl FnMut(Finding, &mut Findings)) {
        let m = MARGIN_SIGMAS * sigma;
        let (lo, hi) = (a - m, a + m);
        let severity = if hi < 1.0 / GYRO_SCALE_ERROR || lo > GYRO_SCALE_ERROR {
            Severity::Error
        } else if hi < 1.0 - GYRO_SCALE_WARN || lo > 1.0 + GYRO_SCALE_WARN {
            Severity::Warning
        } else {
            if lo >= 1.0 - GYRO_SCALE_WARN && hi <= 1.0 + GYRO_SCALE_WARN {
                self.judged.gyro = true;
            }
            return;
        };
        self.judged.gyro = true;
        found(Finding::GyroScale { severity, scale: a, sigma }, &mut self.findings);
    }
}

/// The speed scale over the increments between consecutive rows of a stretch: the ratio of
/// their sums, increments whose ratio is far from the median left out (GNSS velocity
/// trouble), and its sigma.
fn speed_scale(rows: &[Kept]) -> Option<(f64, f64)> {
    let mut ratios = [0.0; CAPACITY];
    let mut pairs = [(0.0, 0.0); CAPACITY];
    let mut n = 0;
    for w in rows.windows(2) {
        let (a, b) = (w[0].row(), w[1].row());
        let (dw, dg) = (b.wheel_m - a.wheel_m, b.gnss_m - a.gnss_m);
        if a.stretch == b.stretch && dw > 0.0 {
            ratios[n] = dg / dw;
            pairs[n] = (dw, dg);
            n += 1;
        }
    }
    if n < 10 {
        return None;
    }
    let mut sorted = ratios;
    let med = median(&mut sorted[..n]);
    let mut dev = [0.0; CAPACITY];
    for (d, r) in dev.iter_mut().zip(&ratios[..n]) {
        *d = fabs(r - med);
    }
    let spread = (median(&mut dev[..n]) * 1.4826).max(1e-4 * fabs(med));
    let (mut sg, mut sw, mut count) = (0.0, 0.0, 0.0);
    let inlier = |r: f64| fabs(r - med) <= SPEED_OUTLIER_SIGMAS * spread;
    for (r, (dw, dg)) in ratios[..n].iter().zip(&pairs[..n]) {
        if inlier(*r) {
            sg += dg;
            sw += dw;
            count += 1.0;
        }
    }
    if count < 5.0 || sw <= 0.0 {
        return None;
    }
    let scale = sg / sw;
    // The ratio of sums: var = sum e^2 / (sum w)^2 with e = g - s w.
    let mut e2 = 0.0;
    for (r, (dw, dg)) in ratios[..n].iter().zip(&pairs[..n]) {
        if inlier(*r) {
            e2 += (dg - scale * dw) * (dg - scale * dw);
        }
    }
    let sigma = sqrt(e2 * count / (count - 1.0).max(1.0)) / sw;
    Some((scale, sigma.max(1e-4 * scale)))
}

/// Wheel yaw = k course + beta travel (+ each stretch's own start).
fn yaw_fit(rows: &[Kept]) -> Option<Fit> {
    levels_fit(rows, |b| b.course_rad.is_finite().then_some(([b.course_rad, b.wheel_m], b.wheel_yaw_rad)))
}

/// Gyro integral = a course + b time (+ each stretch's own start).
fn gyro_fit(rows: &[Kept]) -> Option<Fit> {
    levels_fit(rows, |b| {
        (b.course_rad.is_finite() && b.gyro_rad.is_finite()).then_some(([b.course_rad, b.time_s], b.gyro_rad))
    })
}

/// The wheel yaw fit's effective track over the configured one (at the data's radius, speed
/// scale `scale`) and relative radius difference, each with its sigma.
fn yaw_estimates(fit: &Fit, scale: f64, track_m: f64) -> ((f64, f64), (f64, f64)) {
    let k = (fit.p[0] * scale, sqrt(fit.cov[0][0].max(0.0)) * scale);
    let differential = (-fit.p[1] * track_m, sqrt(fit.cov[1][1].max(0.0)) * track_m);
    (k, differential)
}

/// The gyro fit's scale with its sigma.
fn gyro_estimate(fit: &Fit) -> (f64, f64) {
    (fit.p[0], sqrt(fit.cov[0][0].max(0.0)))
}

/// Everything judged.
const fn all_judged() -> Judged {
    Judged {
        speed: true,
        yaw: true,
        gyro: true,
        position: true,
        warm_scale: true,
        warm_differential: true,
        warm_gyro: true,
    }
}

/// The median of `v` (reordered in place): a selection of the middle, the value the insertion
/// sort this always was gives ([`sorted_median`]), which it still is where a NaN (no order) or
/// a negative zero (equal to zero, so which of them is the median depends on the order) is in
/// `v`.
fn median(v: &mut [f64]) -> f64 {
    let n = v.len();
    if n <= 2 || v.iter().any(|x| x.is_nan() || (*x == 0.0 && x.is_sign_negative())) {
        return sorted_median(v);
    }
    let (below, mid, _) = v.select_nth_unstable_by(n / 2, |a, b| a.partial_cmp(b).unwrap_or(Ordering::Equal));
    let mid = *mid;
    if n % 2 == 1 {
        return mid;
    }
    let low = below.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    0.5 * (low + mid)
}

/// The median of `v` by sorting it in place (insertion sort: `v` is short).
fn sorted_median(v: &mut [f64]) -> f64 {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 && v[j - 1] > v[j] {
            v.swap(j - 1, j);
            j -= 1;
        }
    }
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Rows of a levels fit: the regressors, the regressand and the piece.
type Rows = [([f64; 2], f64, u32); CAPACITY];

/// `y = p0 x0 + p1_piece x1 + c_piece` over the rows that `row` takes: each piece of a stretch
/// (at most [`PIECE_S`] long) with its own constant (its sums start where it began) and its
/// own slope in `x1` (the radii's difference drifts with the road's crown and the tyres'
/// temperature, the gyro's bias walks), `p0` common. Fitted by [`irls`]; `p1` is the common
/// slope given `p0`, for the radii's mean difference. The covariance of `p` comes from a
/// jackknife over [`JACKKNIFE_GROUPS`] contiguous groups of rows (the residuals of levels are
/// correlated along a stretch: the wheels' slip and bumps random-walk their yaw). `None` with
/// too few rows, too little turn (the spread of `x0` beyond each piece's line in `x1`), or a
/// singular fit.
fn levels_fit(rows: &[Kept], row: impl Fn(&Row) -> Option<([f64; 2], f64)>) -> Option<Fit> {
    let mut taken: Rows = [([0.0; 2], 0.0, 0); CAPACITY];
    let mut n = 0;
    for r in rows {
        if let Some((x, y)) = row(&r.row()) {
            taken[n] = (x, y, r.segment);
            n += 1;
        }
    }
    if n < MIN_FIT_ROWS {
        return None;
    }
    let all = [true; CAPACITY];
    let (p, spread, r2) = irls(&taken[..n], &all[..n])?;
    if spread < MIN_TURN_SPREAD_RAD {
        return None;
    }
    let mut estimates = [[0.0; 2]; JACKKNIFE_GROUPS];
    for (g, e) in estimates.iter_mut().enumerate() {
        let mut keep = [false; CAPACITY];
        for (i, k) in keep[..n].iter_mut().enumerate() {
            *k = i * JACKKNIFE_GROUPS / n != g;
        }
        *e = irls(&taken[..n], &keep[..n])?.0;
    }
    let k = JACKKNIFE_GROUPS as f64;
    let mean =
        [estimates.iter().map(|e| e[0]).sum::<f64>() / k, estimates.iter().map(|e| e[1]).sum::<f64>() / k];
    let mut cov = [[0.0; 2]; 2];
    for e in &estimates {
        for i in 0..2 {
            for j in 0..2 {
                cov[i][j] += (k - 1.0) / k * (e[i] - mean[i]) * (e[j] - mean[j]);
            }
        }
    }
    Some(Fit { p, cov, r2, spread })
}

/// Per piece (rows of a piece are contiguous), the weighted least-squares line of `value(row)`
/// in `x1`: each row's residual from its piece's line into `out`.
fn detrend(rows: &[([f64; 2], f64, u32)], weights: &[f64], value: impl Fn(usize) -> f64, out: &mut [f64]) {
    let n = rows.len();
    let mut i = 0;
    while i < n {
        let piece = rows[i].2;
        let mut j = i;
        let (mut sw, mut sx, mut sv) = (0.0, 0.0, 0.0);
        while j < n && rows[j].2 == piece {
            let w = weights[j];
            sw += w;
            sx += w * rows[j].0[1];
            sv += w * value(j);
            j += 1;
        }
        let (mx, mv) = if sw > 0.0 { (sx / sw, sv / sw) } else { (0.0, 0.0) };
        let (mut sxx, mut sxv) = (0.0, 0.0);
        for k in i..j {
            let dx = rows[k].0[1] - mx;
            sxx += weights[k] * dx * dx;
            sxv += weights[k] * dx * (value(k) - mv);
        }
        let slope = if sxx > 1e-12 * (1.0 + mx * mx) * sw.max(1e-300) { sxv / sxx } else { 0.0 };
        for k in i..j {
            out[k] = if sw > 0.0 { value(k) - mv - slope * (rows[k].0[1] - mx) } else { 0.0 };
        }
        i = j;
    }
}

/// The fit of [`levels_fit`] over the rows that `keep` says, iteratively reweighted with Huber
/// weights at [`HUBER`] robust sigmas (the residuals' MAD): `p`, the RMS spread of `x0`
/// about each piece's line in `x1` (how much the pieces turned beyond a constant curvature),
/// and the weighted squared correlation of `x0` and `y` beyond those lines.
fn irls(rows: &[([f64; 2], f64, u32)], keep: &[bool]) -> Option<([f64; 2], f64, f64)> {
    let n = rows.len();
    let mut weights = [0.0; CAPACITY];
    for (w, k) in weights.iter_mut().zip(keep) {
        *w = if *k { 1.0 } else { 0.0 };
    }
    let (mut x0, mut y) = ([0.0; CAPACITY], [0.0; CAPACITY]);
    let mut k = 0.0;
    let mut spread = 0.0;
    let mut r2 = 0.0;
    for _ in 0..IRLS_ITERATIONS {
        detrend(rows, &weights[..n], |i| rows[i].0[0], &mut x0[..n]);
        detrend(rows, &weights[..n], |i| rows[i].1, &mut y[..n]);
        let (mut sxx, mut sxy, mut syy, mut sw) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            sxx += weights[i] * x0[i] * x0[i];
            sxy += weights[i] * x0[i] * y[i];
            syy += weights[i] * y[i] * y[i];
            sw += weights[i];
        }
        if !(sxx > 0.0 && sw > 0.0) {
            return None;
        }
        k = sxy / sxx;
        spread = sqrt(sxx / sw);
        r2 = if syy > 0.0 { sxy * sxy / (sxx * syy) } else { 0.0 };
        let mut res = [0.0; CAPACITY];
        let mut m = 0;
        for i in 0..n {
            if weights[i] > 0.0 {
                res[m] = fabs(y[i] - k * x0[i]);
                m += 1;
            }
        }
        let sigma = (median(&mut res[..m]) * 1.4826).max(1e-12);
        for i in 0..n {
            if keep[i] {
                let e = fabs(y[i] - k * x0[i]);
                weights[i] = if e <= HUBER * sigma { 1.0 } else { HUBER * sigma / e };
            }
        }
    }
    // The common slope in x1 given k: y - k x0 against x1, each piece with its own constant.
    let mut z = [0.0; CAPACITY];
    for i in 0..n {
        z[i] = rows[i].1 - k * rows[i].0[0];
    }
    let mut i = 0;
    let (mut sxx, mut sxz) = (0.0, 0.0);
    while i < n {
        let piece = rows[i].2;
        let mut j = i;
        let (mut sw, mut sx, mut sz) = (0.0, 0.0, 0.0);
        while j < n && rows[j].2 == piece {
            sw += weights[j];
            sx += weights[j] * rows[j].0[1];
            sz += weights[j] * z[j];
            j += 1;
        }
        if sw > 0.0 {
            for q in i..j {
                let dx = rows[q].0[1] - sx / sw;
                sxx += weights[q] * dx * dx;
                sxz += weights[q] * dx * (z[q] - sz / sw);
            }
        }
        i = j;
    }
    let slope = if sxx > 0.0 { sxz / sxx } else { f64::NAN };
    Some(([k, slope], spread, r2))
}

/// The rows in a snapshot: those up to the last one in use (the rest are default, see
/// [`ConfigCheck::keep`]), as a sequence; restored into the array, the rest default again.
#[cfg(feature = "serde")]
mod rows_serde {
    use serde::de::{Error, SeqAccess, Visitor};
    use serde::ser::SerializeSeq;

    use super::{CAPACITY, Kept};

    pub fn serialize<S: serde::Serializer>(rows: &[Kept; CAPACITY], s: S) -> Result<S::Ok, S::Error> {
        let n = rows.iter().rposition(|r| *r != Kept::default()).map_or(0, |i| i + 1);
        let mut seq = s.serialize_seq(Some(n))?;
        for r in &rows[..n] {
            seq.serialize_element(r)?;
        }
        seq.end()
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[Kept; CAPACITY], D::Error> {
        struct Rows;
        impl<'de> Visitor<'de> for Rows {
            type Value = [Kept; CAPACITY];
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "at most {CAPACITY} rows of the configuration check")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[Kept; CAPACITY], A::Error> {
                let mut out = [Kept::default(); CAPACITY];
                let mut i = 0;
                while let Some(r) = seq.next_element::<Kept>()? {
                    let slot = out.get_mut(i).ok_or_else(|| A::Error::invalid_length(i + 1, &self))?;
                    *slot = r;
                    i += 1;
                }
                Ok(out)
            }
        }
        d.deserialize_seq(Rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The deferred refits give the estimates that refits made when due give, at every epoch
    /// of a drive long enough for the store to thin its rows three times.
    #[test]
    fn deferred_refits_give_the_estimates_of_refits_made_when_due() {
        let claims = Claims { wheel_radius_m: 0.31, track_m: 1.5, antenna_m: [0.0, 0.0], warm: None };
        let mut check = ConfigCheck::new(claims);
        let mut expected = Latest::default();
        let mut rng = crate::rng::Rng::new(11);
        let (speed, radius, track) = (10.0, 0.31 * 1.01, 1.5 * 0.97);
        let (mut yaw, mut left, mut right, mut deferred) = (0.0, 0.0, 0.0, 0);
        for i in 0..1_000 * 60 * 30 {
            // A 1 kHz step: a weaving drive, the gyro at 100 Hz, GNSS velocity at 10 Hz.
            let t = f64::from(i) * 1e-3;
            let rate = 0.25 * libm::sin(t * core::f64::consts::TAU / 40.0) + 0.1 * libm::sin(t / 7.0);
            yaw += rate * 1e-3;
            left += (speed - rate * track / 2.0) * 1e-3 / radius;
            right += (speed + rate * track / 2.0) * 1e-3 / radius;
            let stamp_ns = i64::from(i) * 1_000_000;
            if i % 10 == 0 {
                check.push_gyro(stamp_ns, 1.02 * rate + 0.001 + 0.002 * rng.normal());
            }
            if i % 100 != 0 {
                continue;
            }
            let angles = WheelAngles { wheel_stamp_ns: stamp_ns, left_rad: left, right_rad: right };
            let course = yaw + 0.01 * rng.normal();
            let before = check.clone();
            check.push_velocity(stamp_ns, speed + 0.05 * rng.normal(), Some(course), Some(angles), rate);
            let due = check.kept != before.kept && check.kept.is_multiple_of(EVALUATE_EVERY);
            if due && check.pending.len > 0 {
                // Deferred (from now on every refit is): the refit made now, on the rows as
                // they are, over the estimates so far.
                deferred += 1;
                let mut eager = check.clone();
                eager.pending.len = 0;
                eager.latest = expected;
                eager.evaluate(&mut Findings::default());
                expected = eager.latest;
            } else if deferred == 0 {
                // Refits made when due, as before.
                expected = check.latest;
            }
            assert_eq!(check.latest(), expected, "{t} s");
        }
        assert!(
            deferred > 50 && check.spacing_s >= 8.0,
            "{deferred} refits deferred, spacing {}",
            check.spacing_s
        );
        #[cfg(feature = "serde")]
        {
            // A snapshot holds the estimates with the pending refits made: the check's bytes are
            // those of the check settled, and it restores to the same estimates.
            assert!(check.pending.len > 0);
            let mut settled = check.clone();
            settled.settle();
            let (mut a, mut b) = ([0_u8; 16_384], [0_u8; 16_384]);
            let a = postcard::to_slice(&check, &mut a).unwrap();
            let b = postcard::to_slice(&settled, &mut b).unwrap();
            assert_eq!(a, b);
            let restored: ConfigCheck = postcard::from_bytes(a).unwrap();
            assert_eq!(restored.latest(), check.latest());
            assert_eq!(restored.pending.len, 0);
        }
    }

    #[test]
    fn the_selected_median_is_the_insertion_sorts() {
        let mut rng = crate::rng::Rng::new(7);
        for n in 0..=CAPACITY {
            for mode in 0..3 {
                let mut v = [0.0; CAPACITY];
                for x in &mut v[..n] {
                    let r = rng.normal();
                    // Coarse values repeat (ties, as residuals of zero do), some of them -0.
                    *x = match mode {
                        0 => r,
                        1 => libm::round(r * 2.0),
                        _ => fabs(libm::round(r * 2.0)),
                    };
                }
                if n % 7 == 3 {
                    v[n / 3] = f64::NAN;
                }
                let mut sorted = v;
                let expected = sorted_median(&mut sorted[..n]);
                let got = median(&mut v[..n]);
                assert!(
                    got.to_bits() == expected.to_bits() || (got.is_nan() && expected.is_nan()),
                    "{n}: {got} {expected}"
                );
            }
        }
    }

    /// A count beyond its store, as a damaged or crafted snapshot with a matching CRC could
    /// carry, is refused when read back; nothing indexes past the store.
    #[cfg(feature = "serde")]
    #[test]
    fn counts_beyond_their_store_are_refused_when_read_back() {
        let mut buf = [0_u8; 16 * 1024];
        let mut check = ConfigCheck::new(Claims {
            wheel_radius_m: 0.31,
            track_m: 1.5,
            antenna_m: [0.0, 0.0],
            warm: None,
        });
        let ok = postcard::to_slice(&check, &mut buf).unwrap().to_vec();
        assert!(postcard::from_bytes::<ConfigCheck>(&ok).is_ok());
        check.len = CAPACITY + 1;
        let rows = postcard::to_slice(&check, &mut buf).unwrap().to_vec();
        assert!(postcard::from_bytes::<ConfigCheck>(&rows).is_err());
        check.len = 0;
        check.position_len = FIX_SAMPLES + 1;
        let ratios = postcard::to_slice(&check, &mut buf).unwrap().to_vec();
        assert!(postcard::from_bytes::<ConfigCheck>(&ratios).is_err());
        let findings = Findings { len: 9, items: [None; 8] };
        let bytes = postcard::to_slice(&findings, &mut buf).unwrap().to_vec();
        assert!(postcard::from_bytes::<Findings>(&bytes).is_err());
    }
}
