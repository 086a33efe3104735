//! The navigation filters: the paper's wheel-speed heading filter (section 4), its gyro filter
//! (section 5), and their single-equivalent-radius baselines (eq. 46-47), all one generic
//! [`Filter`] over a state [`Model`] composed of parts ([`model`]).
//!
//! # Models, in the ENU / REP-103 convention
//! The paper measures heading from north (`E' = -V sin psi`); here yaw is counter-clockwise from
//! east, so `E' = V cos(yaw)`, `N' = V sin(yaw)` (paper psi = yaw - pi/2).
//!
//! *Propagation* at every wheel sample uses the wheel-angle increments `d_theta` since the last
//! sample, not a per-sample Euler rate: with `d_r = d_theta_r R_r`, `d_l = d_theta_l R_l`,
//! travel `ds = (d_r + d_l) / 2` (eq. 27 times dt) and heading change `d_yaw = (d_r - d_l) / tw`
//! (eq. 26 times dt) for the wheel-speed models, or `d_yaw = (1/a) G - (b/a) dt` (eq. 39-41,
//! `G` the integral of the raw gyro over the step) for the gyro models. Position advances along
//! the mid-step yaw ([`transition`]). Quantisation errors in `d_theta` then telescope: the
//! integrated error stays within a tick (paper section 3) instead of growing as a random walk.
//! The samples of a covariance batch ([`DeferredTransition`], 64 samples) are summed and
//! propagated in one such step (their increments add up exactly: the angles are cumulative; the
//! mid-step yaw is the sum's, within `ds d_yaw^2 / 24` of the samples' arcs). The sum is
//! propagated early where the step's kind changes (the gyro starts or stops driving heading, the
//! car sets off or stands) and wherever the state is read or moved: before a GNSS update, a yaw
//! window, a stuck wheel's rebuilt turn, a gap, a clock reset. A batch thus ends where it ended
//! with a step per sample and holds the same process noise (linear in `dt` and `|ds|`). An
//! estimate (a session's output) takes the sum on a copy, so the output period moves nothing.
//!
//! *GNSS* (eq. 21, 43) gives the antenna position, course and speed ([`observation`]). The
//! antenna sits at the lever arm `(lx, ly)` from the rear-axle centre, so (paper section 2.2)
//! `p_ant = p + R(yaw) [lx, ly]` and `v_ant = R(yaw) [V - r ly, r lx]`: course
//! `yaw + atan2(r lx, V - r ly)` and speed `|v_ant|`, where `V` and `r` are functions of the
//! radii (and of the gyro states), with their partials. The speed measurement compares the
//! *mean* GNSS speed over a window of [`Tuning::speed_window_s`] (trapezoid of the velocity
//! fixes) with the wheel travel over exactly that window, so the wheels' quantisation enters as
//! a bounded error over the window rather than as a per-sample rate (which at 100 ticks/rev and
//! 1 kHz is 0 or 1 tick).
//!
//! *Process noise* is the paper's `Q dt` (eq. 34, 36), except that position and wheel-speed
//! heading grow with the distance driven (the paper's densities at 10 m/s) rather than with time,
//! so a car standing still does not drift in its own covariance.
//!
//! *Robustness*: every update is chi-square gated; positions or courses gated for
//! [`Tuning::reacquire_after_s`] re-acquire on GNSS; a gyro whose yaw disagrees with the
//! wheels' is declared faulty and the wheels take over; clock resets, duplicated GNSS stamps,
//! counter wraps and gaps are handled where they arrive (see each `push_*`).
//!
//! *Wheel-differential yaw rate* (gyro models, eq. 43 and 45): over windows of
//! [`Tuning::yaw_window_s`], the wheel heading change `(d_theta_r R_r - d_theta_l R_l) / tw`
//! must equal the corrected gyro's `(1/a) G - (b/a) T`; the difference is a measurement of zero.
//! It calibrates the gyro against the wheels during GNSS outages too.

mod adaptive;
mod anchor;
mod bias_walk;
mod config;
mod estimate;
mod follow;
mod gnss;
mod health;
#[cfg(test)]
mod jacobians;
#[cfg(feature = "latency-scan")]
mod latency;
pub mod linear;
pub mod model;
mod noise;
pub mod observation;
#[cfg(test)]
mod sizes;
mod step;
pub(crate) mod transition;
mod warm;
mod wheel_noise;
mod wheels;
mod window;

use nalgebra::SVector;

pub use config::{Config, ConfigStore, Tuning, Vehicle};
pub use estimate::{Estimate, Outcome, Stats};
use model::{EAST, GyroTurn, Heading as _, NORTH, WheelTurn, YAW};
pub use model::{Fused, Gyro, GyroEquivalent, Model, Wheelspeed, WheelspeedEquivalent};
pub use noise::GyroNoise;
use observation::Motion;
use transition::{DEFERRED_STEPS, DeferredTransition, flush};
#[cfg(feature = "alloc")]
pub(crate) use warm::calibration_of;
use window::{Angles, RateWindow, SpeedWindow};

use crate::ekf::Ekf;
use crate::error::{Error, Result};
use crate::geo::{EnuFrame, Geodetic};
use crate::measurement::{Measurement, Stamped, WheelSample};
use crate::real::{self, Real};

/// The paper's wheel-speed heading filter (section 4), with the effective track learnt.
pub type WheelspeedFilter = Filter<6, Wheelspeed>;
/// The paper's gyro filter with scale and bias (section 5).
pub type GyroFilter = Filter<7, Gyro>;
/// Baseline: wheel-speed heading with one equivalent radius (eq. 46-47).
pub type WheelspeedEquivalentFilter = Filter<4, WheelspeedEquivalent>;
/// Baseline: gyro filter with one equivalent radius (eq. 46-47).
pub type GyroEquivalentFilter = Filter<6, GyroEquivalent>;
/// The fused filter (beyond the paper): heading from the gyro and the wheels together, each
/// weighted by its learnt noise, with the radii, the gyro's scale and bias and the effective
/// track ([`model::FusedHeading`]).
pub type FusedFilter = Filter<9, Fused>;

/// A gyro older than this no longer drives heading; the gyro models fall back to the wheels.
const GYRO_STALE_NS: i64 = 500_000_000;
/// An estimate counts as GNSS-aided when a GNSS update was accepted this recently.
const GNSS_USED_NS: i64 = 1_000_000_000;

/// `a.saturating_sub(b)` (ns), the overflow out of line: a subtraction and a branch where the
/// saturating form takes six instructions (a wheel sample takes several stamp differences).
#[expect(clippy::inline_always, reason = "measured: the wheel step's stamp differences (callgrind)")]
#[inline(always)]
pub(crate) fn ns_since(a: i64, b: i64) -> i64 {
    match a.checked_sub(b) {
        Some(d) => d,
        None => saturated_ns(a, b),
    }
}

/// [`ns_since`]'s overflow: the difference saturated.
#[cold]
#[inline(never)]
fn saturated_ns(a: i64, b: i64) -> i64 {
    a.saturating_sub(b)
}

/// Whether the last accepted GNSS update (`last_ns`) is at most `window_ns` before `stamp_ns`.
fn gnss_within(last_ns: MaybeNs, stamp_ns: i64, window_ns: i64) -> bool {
    last_ns.is_some_and(|t| stamp_ns.saturating_sub(t) <= window_ns)
}

/// An optional stamp (ns) in 8 bytes, where an `Option<i64>` takes 16: `i64::MIN` is none, so
/// a stamp of `i64::MIN` is kept as `i64::MIN + 1` (a nanosecond later, 292 years before
/// 1970: no clock gives it). In a snapshot it is the `Option<i64>` it stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct MaybeNs(i64);

impl Default for MaybeNs {
    fn default() -> Self {
        Self::NONE
    }
}

impl MaybeNs {
    pub const NONE: Self = Self(i64::MIN);

    /// `stamp_ns`, or `i64::MIN + 1` for `i64::MIN`.
    #[inline]
    pub fn some(stamp_ns: i64) -> Self {
        Self(stamp_ns.max(i64::MIN + 1))
    }

    #[inline]
    pub fn get(self) -> Option<i64> {
        if self.0 == i64::MIN { None } else { Some(self.0) }
    }

    #[inline]
    pub fn is_some_and(self, f: impl FnOnce(i64) -> bool) -> bool {
        self.get().is_some_and(f)
    }

    /// The stamp, set to `stamp_ns` first where there is none (as [`Option::get_or_insert`]).
    #[inline]
    pub fn get_or_insert(&mut self, stamp_ns: i64) -> i64 {
        if self.0 == i64::MIN {
            *self = Self::some(stamp_ns);
        }
        self.0
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for MaybeNs {
    fn serialize<Z: serde::Serializer>(&self, s: Z) -> core::result::Result<Z::Ok, Z::Error> {
        self.get().serialize(s)
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for MaybeNs {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> core::result::Result<Self, D::Error> {
        Ok(Option::<i64>::deserialize(d)?.map_or(Self::NONE, Self::some))
    }
}
/// An optional stamped value `(stamp_ns, value)` in 16 bytes (for an `f32` value too: the stamp
/// is 8-aligned), where an `Option<(i64, f64)>` takes 24: the stamp a [`MaybeNs`] (so a stamp of `i64::MIN` is kept a
/// nanosecond later). In a snapshot it is the `Option<(i64, V)>` it stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MaybeAt<V = f64> {
    stamp_ns: MaybeNs,
    value: V,
}

impl<V: Real> Default for MaybeAt<V> {
    fn default() -> Self {
        Self { stamp_ns: MaybeNs::NONE, value: V::zero() }
    }
}

impl<V: Copy> MaybeAt<V> {
    #[inline]
    pub fn some(stamp_ns: i64, value: V) -> Self {
        Self { stamp_ns: MaybeNs::some(stamp_ns), value }
    }

    #[inline]
    pub fn get(self) -> Option<(i64, V)> {
        self.stamp_ns.get().map(|t| (t, self.value))
    }
}

#[cfg(feature = "serde")]
impl<V: Copy + serde::Serialize> serde::Serialize for MaybeAt<V> {
    fn serialize<Z: serde::Serializer>(&self, s: Z) -> core::result::Result<Z::Ok, Z::Error> {
        self.get().serialize(s)
    }
}

#[cfg(feature = "serde")]
impl<'de, V: Real + serde::Deserialize<'de>> serde::Deserialize<'de> for MaybeAt<V> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> core::result::Result<Self, D::Error> {
        Ok(Option::<(i64, V)>::deserialize(d)?.map_or_else(Self::default, |(t, v)| Self::some(t, v)))
    }
}

/// A wheel clock that jumps back by more than this was reset (a new log, a device reboot): the
/// filter re-anchors its clocks and keeps its state and calibration.
const CLOCK_RESET_NS: i64 = 1_000_000_000;
/// The least wheel heading noise the fused filter learns (rad/sqrt(m)): a perfect road.
const MIN_WHEEL_HEADING_RAD_PER_SQRT_M: f64 = 1e-5;
/// A GNSS course rate this old still gives the turn of the wheel yaw's partial in the track (ns).
const TURN_FROM_COURSE_NS: i64 = 2_000_000_000;
/// Wheels without a tick for this long mean the car is standing (ns).
const STANDING_NS: i64 = 200_000_000;
/// Over a wheel gap, position opens up as if the car drove this fast (m/s)...
const GAP_SPEED_MPS: f64 = 30.0;
/// ...and wheel heading as if it turned this fast (rad/s), up to pi.
const GAP_YAW_RATE_RADPS: f64 = 1.0;

fn sq(x: f64) -> f64 {
    x * x
}

/// A vector or matrix of the filter's scalar in `f64` (exact): where the filter reasons about its
/// state away from the time and measurement updates.
pub(crate) fn in_f64<const R: usize, const C: usize, S: Real>(
    m: &nalgebra::SMatrix<S, R, C>,
) -> nalgebra::SMatrix<f64, R, C> {
    m.map(Real::to_f64)
}

fn ns_to_s(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

/// [`wrap_angle`] of an `f64` angle for a filter in `S`: in `f32` in `f32` (a single-precision
/// firmware links no `f64` `fmod`).
fn wrap_angle_in<S: Real>(angle_rad: f64) -> f64 {
    if S::SINGLE { wrap_angle(S::of(angle_rad)).to_f64() } else { wrap_angle(angle_rad) }
}

/// The square root of an `f64` for a filter in `S`: in `f32` in `f32`.
fn sqrt_in<S: Real>(x: f64) -> f64 {
    if S::SINGLE { real::sqrt(S::of(x)).to_f64() } else { libm::sqrt(x) }
}

/// Wrap an angle to (-pi, pi].
pub fn wrap_angle<S: Real>(angle_rad: S) -> S {
    use core::f64::consts::{PI, TAU};
    let (pi, tau) = (S::of(PI), S::of(TAU));
    let a = real::fmod(angle_rad + pi, tau);
    if a <= S::zero() { a + pi } else { a - pi }
}

#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct GyroClock<S = f64> {
    /// Latest raw gyro rate (rad/s) in `S`, held past it until the next sample (which then
    /// integrates the interval as a trapezoid, `Filter::push_gyro`).
    held_radps: S,
    /// Raw stamp of the latest sample (ns).
    sample_ns: i64,
    /// Time up to which `angle_rad` integrates (ns).
    integrated_ns: i64,
    /// Integral of the raw gyro rate up to `integrated_ns` (rad), less the window's base as the
    /// filter's angles are kept ([`window::Angles`]: in f64 the integral).
    angle_rad: S,
}

impl<S: Real> GyroClock<S> {
    /// The integral at `stamp_ns`: the held rate's increment since `integrated_ns` (a gyro period
    /// at most, unless the gyro went quiet) added to the integral, in `S` (the same operations in
    /// f64): what a wheel step reads, and where a late or stale sample moves it.
    #[inline]
    fn angle_at(&self, stamp_ns: i64) -> S {
        let increment = self.held_radps * S::seconds_of_ns(ns_since(stamp_ns, self.integrated_ns));
        self.angle_rad + increment
    }
}

/// Wheel steps summed but not yet propagated: from the sample `from` (where the state is) to the
/// latest (`RateWindow::latest`), `samples` of them, one kind of step throughout (whether the gyro
/// drove heading, whether the car stood). They are propagated as one step where their batch
/// ([`DeferredTransition`], [`DEFERRED_STEPS`] samples) ends, where the kind changes, and
/// wherever the state is read or moved ([`Filter::flush_wheels`]): the batches end where they
/// end with a time update per sample, and hold the same process noise.
///
/// Their increments add up exactly (the angles are cumulative); the path does not: each step
/// moves `ds_k` along its own mid-step yaw `yaw_0 + a_k` (`a_k` the yaw turned before it plus half
/// its own), and with quantised wheels the yaw jumps by a tick's turn (12 mrad at 100 ticks/rev),
/// so the period's single mid-step yaw would move the position by up to half of that times the
/// distance, a different quantisation error each time (centimetres over an outage). The sums
/// `arc = [sum ds_k a_k, sum ds_k a_k^2]` give `sum ds_k cos(yaw_0 + a_k)` to `ds a^3 / 6`
/// ([`transition::advance`]).
///
/// The yaw's process noise of a sample is carried into position by the travel after it, as a
/// time update per sample carries it: `spread` keeps where in the step it fell
/// ([`DeferredTransition::then_step`]).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
struct PendingWheels<S = f64> {
    from: Angles<S>,
    samples: u32,
    fresh: bool,
    standing: bool,
    /// The yaw turned since `from` (rad).
    yaw_rad: S,
    arc: [S; 2],
    /// With `w_k` a sample's share of the step's yaw noise (its travel `|ds_k|`, or its time
    /// where the gyro drives heading) and `R_k` the travel after it, `[sum w_k, sum w_k R_k,
    /// sum w_k R_k^2]`.
    spread: [S; 3],
}

impl<S: Real> PendingWheels<S> {
    /// No steps yet from `from`, of the kind `fresh` and `standing` say, put in `slot` (once a
    /// run of steps: out of the per-sample path).
    #[cold]
    #[inline(never)]
    fn start(slot: &mut Option<Self>, from: Angles<S>, fresh: bool, standing: bool) -> &mut Self {
        slot.insert(PendingWheels {
            from,
            samples: 0,
            fresh,
            standing,
            yaw_rad: S::zero(),
            arc: [S::zero(); 2],
            spread: [S::zero(); 3],
        })
    }

    /// One more step of travel `ds` and yaw `d_yaw`, `share` its part of the yaw noise (see
    /// `spread`). (Inlined into the wheel step: with `#[inline]` it stays a call.)
    #[expect(clippy::inline_always, reason = "measured: with #[inline] it stays a call (callgrind)")]
    #[inline(always)]
    fn add(&mut self, ds: S, d_yaw: S, share: S) {
        // Every earlier sample has `ds` more travel after it; this one none.
        let w = &mut self.spread;
        w[2] += S::of(2.0) * ds * w[1] + ds * ds * w[0];
        w[1] += ds * w[0];
        w[0] += share;
        let a = self.yaw_rad + S::of(0.5) * d_yaw;
        let moved = ds * a;
        self.arc[0] += moved;
        self.arc[1] += moved * a;
        self.yaw_rad += d_yaw;
        self.samples += 1;
    }

    /// The travel after the samples, weighted by their share of the yaw noise: its mean and its
    /// mean square (m, m^2; zero without noise to spread).
    fn spread(&self) -> [S; 2] {
        let [w, w1, w2] = self.spread;
        if w > S::zero() { [w1 / w, w2 / w] } else { [S::zero(); 2] }
    }
}

/// What a time update reads of the filter besides its inputs (see [`Filter::step_noise`]).
#[derive(Clone, Copy, Debug)]
struct StepNoise<S> {
    track: S,
    gyro_variance_per_s: S,
    wheel_variance_per_m: Option<S>,
    turn_radps: Option<S>,
    gyro_turn_weight: Option<S>,
    heading_noise_scale: S,
    bias_walk_factor: S,
}

/// GNSS velocity latencies below this (s) are not applied (the latency scan cannot tell them from
/// noise, or from braking slip): how far every comparison of GNSS with the wheels may be off in
/// time, with or without the scan.
pub(crate) const UNAPPLIED_LATENCY_S: f64 = 0.05;

/// A stretch of driving between standstills: the filter where it began (without a tape), and its
/// length.
#[cfg(feature = "reverse-undo")]
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
struct Segment<const N: usize, S = f64> {
    start: Ekf<N, S>,
    travel_m: f64,
}

/// The filter's EKF once it initialised (on the first GNSS fix and course), and before that
/// what only the initialisation reads ([`Start`]). Nothing reads those once the EKF exists (a
/// dropped calibration, [`Filter::drop_calibration`], is the cold start's), so the two share
/// their bytes. Read as the `Option<Ekf>` it was ([`Self::as_ref`], [`Self::as_mut`]).
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
enum EkfSlot<const N: usize, S: Real = f64> {
    /// Not initialised yet.
    Starting(Start<S>),
    Running(Ekf<N, S>),
}

/// What the initialisation reads, kept until it: the calibration a warm start starts from
/// instead of the nominal values ([`Filter::warm_start`]), the latest fix, and with speeds but
/// no courses the fix the first course is taken from (`filter/gnss.rs`).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
struct Start<S: Real = f64> {
    pub warm: Option<warm::WarmStart>,
    pub pending_fix: Option<gnss::PendingFix<S>>,
    pub baseline_fix: Option<gnss::PendingFix<S>>,
}

impl<S: Real> Start<S> {
    /// A start from `warm` (none: the nominal values).
    pub fn from_warm(warm: Option<warm::WarmStart>) -> Self {
        Self { warm, pending_fix: None, baseline_fix: None }
    }
}

impl<const N: usize, S: Real> EkfSlot<N, S> {
    #[inline]
    pub fn as_ref(&self) -> Option<&Ekf<N, S>> {
        match self {
            Self::Running(ekf) => Some(ekf),
            Self::Starting(_) => None,
        }
    }

    #[inline]
    pub fn as_mut(&mut self) -> Option<&mut Ekf<N, S>> {
        match self {
            Self::Running(ekf) => Some(ekf),
            Self::Starting(_) => None,
        }
    }

    #[inline]
    pub fn is_some(&self) -> bool {
        matches!(self, Self::Running(_))
    }

    #[inline]
    pub fn is_none(&self) -> bool {
        !self.is_some()
    }

    /// What the initialisation reads, while the filter has not initialised.
    fn start(&self) -> Option<&Start<S>> {
        match self {
            Self::Starting(start) => Some(start),
            Self::Running(_) => None,
        }
    }

    /// The warm start's calibration, while the filter has not initialised.
    pub fn warm(&self) -> Option<warm::WarmStart> {
        self.start().and_then(|s| s.warm)
    }

    /// The fix kept for the initialisation (none once initialised).
    pub fn pending_fix(&self) -> Option<gnss::PendingFix<S>> {
        self.start().and_then(|s| s.pending_fix)
    }

    /// The fix the first course is taken from (none once initialised).
    pub fn baseline_fix(&self) -> Option<gnss::PendingFix<S>> {
        self.start().and_then(|s| s.baseline_fix)
    }

    /// Keep `fix` for the initialisation (nothing once initialised: nothing reads it).
    pub fn set_pending_fix(&mut self, fix: Option<gnss::PendingFix<S>>) {
        if let Self::Starting(start) = self {
            start.pending_fix = fix;
        }
    }

    /// Keep `fix` as the first course's baseline (nothing once initialised).
    pub fn set_baseline_fix(&mut self, fix: Option<gnss::PendingFix<S>>) {
        if let Self::Starting(start) = self {
            start.baseline_fix = fix;
        }
    }
}

/// A navigation filter over the state layout `M` with `N = M::STATES` states. See the module
/// docs for the models; push measurements in time order, read [`Filter::estimate`].
///
/// `S` is the scalar the EKF and the models compute in (`f64`, or `f32` for a single-precision
/// FPU); measurements, configuration and estimates are `f64` at its edges. `C` is where the
/// configuration lives ([`ConfigStore`]: in the filter, the default, or in flash).
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize, M: serde::Serialize, C: serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>, M: serde::Deserialize<'de>, C: serde::Deserialize<'de>"
    ))
)]
pub struct Filter<const N: usize, M: Model, S: Real = f64, C: ConfigStore = Config> {
    config: C,
    /// The EKF once initialised; before, what the initialisation reads ([`EkfSlot`]).
    ekf: EkfSlot<N, S>,
    /// Covariance propagation not yet applied to `ekf`; flushed before anything reads `P`.
    deferred: Option<DeferredTransition<N, S, M>>,
    frame: Option<EnuFrame>,
    /// Height of the latest fix in the frame (m): where outputs are placed on the map.
    up_m: f64,
    /// Wheel steps summed since the state's time, not yet propagated.
    pending: Option<PendingWheels<S>>,
    /// Last wheel rates, for integrating rate inputs (trapezoid), where `has_last_rates`
    /// ([`Filter::last_rates`]: the flag apart, 8 B less than an `Option`), in `S`.
    last_rates_radps: (S, S),
    has_last_rates: bool,
    /// Last wheel sample with any wheel movement (ns).
    last_motion_ns: i64,
    gyro: Option<GyroClock<S>>,
    window: RateWindow<S>,
    speed_window: Option<SpeedWindow<S>>,
    pending_speed: Option<gnss::PendingSpeed<S>>,
    yaw_anchor: Option<Angles<S>>,
    /// Speeds without courses were pushed: the first course is taken between two fixes, from
    /// this one.
    speeds_without_course: bool,
    gated_since_ns: MaybeNs,
    course_gated_since_ns: MaybeNs,
    last_gnss_ns: MaybeNs,
    last_fix_ns: MaybeNs,
    last_velocity_ns: MaybeNs,
    gyro_health: health::GyroHealth<S>,
    wheel_health: wheels::WheelHealth<S>,
    /// The GNSS course's rate: for a wheel that has stuck where no gyro gives yaw, and the turn
    /// of the wheel yaw's partial in a learnt track.
    course_rate: gnss::CourseRate<S>,
    /// GNSS courses in a row that pointed opposite the predicted one.
    reversed_courses: u32,
    /// Distance driven since the car last stood (m), in `S` (it says whether the car has just set
    /// off); infinite before it was seen standing.
    travel_since_standing_m: S,
    /// The filter where the current and the previous stretch of driving between standstills began
    /// (or where it initialised), and how far each went: what unsigned wheels reversing undo.
    #[cfg(feature = "reverse-undo")]
    segments: [Option<Segment<N, S>>; 2],
    /// The wheel heading's process noise scale, matched to the course innovations.
    heading_noise: adaptive::HeadingNoise<S>,
    /// The fused filter's wheel-heading noise, learnt from the wheels' and the gyro's headings
    /// (with what the wheels turned beyond the gyro and the distance driven, its samples).
    wheel_noise: wheel_noise::WheelNoise<S>,
    /// The fused filter's gyro-bias walk, matched to its GNSS-aided bias estimate.
    bias_walk: bias_walk::BiasWalk<S>,
    /// The fused filter's weight `w` of the gyro's turn, beside `1 - w` of the wheels', in the
    /// turn at which its time update takes the heading's partial in `1/a` and the wheel-heading
    /// offset's in the track ([`transition::BasisValues::motion`]); set for the next yaw window
    /// as one closes. Taken at the gyro's turn alone, `G = a r + b T + N`, those partials carry
    /// the window's gyro noise `N`, which the window's wheel-heading innovation carries too
    /// (`d` predicted `W - N / a`): the gain for `1/a`, `-G P_aa / S`, times that innovation
    /// moved `1/a` by `-P_aa sigma_N^2 / (a S)` on average at every window, always one way (the
    /// track by `-P_tt sigma_N^2 / (a^2 tw S)`), and on straights with fine encoders (`S`
    /// small) the scale ran 33 % off. The wheels' turn over the window carries their noise into
    /// the same innovation with the opposite sign: their walk `sigma_w^2` and their quantisation
    /// at both ends, `(1 + K) sigma_q^2` (`K` the offset's gain: the update leaves `(1 - K)` of
    /// the quantisation at the window's start in the offset). So the turn `w G + (1 - w) W`
    /// with `w = V_w / (sigma_N^2 + V_w)`, `V_w = sigma_w^2 + (1 + K) sigma_q^2`, correlates
    /// with the innovation by `w sigma_N^2 - (1 - w) V_w = 0`: the expected step of `1/a` and of
    /// the track vanishes (to first order), with no lag in turns, and where the wheels are
    /// coarse (`V_w` large) it stays near the gyro's. `None` before a first window: then the
    /// gyro's turn alone, as the paper's gyro filter (whose eq. 43 windows keep the tuned wheel
    /// yaw noise in `S`, so the term is negligible there).
    gyro_turn_weight: Option<S>,
    /// The gyro's white noise, learnt from its samples.
    gyro_noise: noise::GyroNoiseSums<S>,
    /// The GNSS velocity's latency against the wheels, and the part taken off stamps.
    #[cfg(feature = "latency-scan")]
    latency: latency::LatencyScan,
    #[cfg(feature = "latency-scan")]
    latency_applied_s: f64,
    watch: warm::Watch<S>,
    /// The first stretch after a standstill, watched for a radius step (a tyre changed).
    step_watch: step::StepWatch<S>,
    stats: estimate::KeptStats<S>,
    model: M,
}

impl<const N: usize, M: Model, S: Real> Filter<N, M, S> {
    /// A filter with `config`; it initialises itself on the first GNSS fix and course.
    pub fn new(config: Config) -> Result<Self> {
        Self::with_config(config)
    }
}

impl<const N: usize, M: Model, S: Real, C: ConfigStore> Filter<N, M, S, C> {
    /// A filter with the configuration `config` holds ([`ConfigStore`]: e.g. a `static` in
    /// flash), as [`Filter::new`].
    pub fn with_config(config: C) -> Result<Self> {
        const {
            assert!(N == M::STATES, "N must equal Model::STATES");
            assert!(M::STATE_NAMES.len() == N, "one state name per state");
        };
        config.get().validate()?;
        let frame = config.get().origin.map(EnuFrame::new_in::<S>);
        Ok(Self {
            config,
            ekf: EkfSlot::Starting(Start::from_warm(None)),
            deferred: None,
            frame,
            up_m: 0.0,
            pending: None,
            last_rates_radps: (S::zero(), S::zero()),
            has_last_rates: false,
            last_motion_ns: 0,
            gyro: None,
            window: RateWindow::default(),
            speed_window: None,
            pending_speed: None,
            yaw_anchor: None,
            speeds_without_course: false,
            gated_since_ns: MaybeNs::NONE,
            course_gated_since_ns: MaybeNs::NONE,
            last_gnss_ns: MaybeNs::NONE,
            last_fix_ns: MaybeNs::NONE,
            last_velocity_ns: MaybeNs::NONE,
            gyro_health: health::GyroHealth::default(),
            wheel_health: wheels::WheelHealth::default(),
            course_rate: gnss::CourseRate::default(),
            reversed_courses: 0,
            travel_since_standing_m: S::of(f64::INFINITY),
            #[cfg(feature = "reverse-undo")]
            segments: [None, None],
            heading_noise: adaptive::HeadingNoise::default(),
            wheel_noise: wheel_noise::WheelNoise::default(),
            bias_walk: bias_walk::BiasWalk::default(),
            gyro_turn_weight: None,
            gyro_noise: noise::GyroNoiseSums::default(),
            #[cfg(feature = "latency-scan")]
            latency: latency::LatencyScan::default(),
            #[cfg(feature = "latency-scan")]
            latency_applied_s: 0.0,
            watch: warm::Watch::default(),
            step_watch: step::StepWatch::default(),
            stats: estimate::KeptStats::default(),
            model: M::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        self.config.get()
    }

    /// Writes this filter's snapshot into `buf` and returns its length (see
    /// [`crate::snapshot`]): [`Filter::restore`] continues it bit for bit.
    #[cfg(feature = "serde")]
    pub fn snapshot(&self, buf: &mut [u8]) -> Result<usize>
    where
        Self: serde::Serialize,
    {
        crate::snapshot::encode(
            self,
            false,
            Self::kind(),
            crate::session::Scalar::of::<S>(),
            self.config.get(),
            buf,
        )
    }

    /// The filter a [`Filter::snapshot`] was taken of, for the vehicle and configuration
    /// `config`, in this filter's scalar; anything else (another scalar's snapshot too) is an
    /// [`Error::Snapshot`](crate::Error::Snapshot) naming why.
    #[cfg(feature = "serde")]
    pub fn restore(bytes: &[u8], config: &Config) -> Result<Self>
    where
        Self: serde::de::DeserializeOwned,
    {
        let filter: Self =
            crate::snapshot::decode(bytes, false, Self::kind(), crate::session::Scalar::of::<S>(), config)?;
        // A store outside the filter (flash) is not in the snapshot: it must be `config` too.
        if filter.config.get() != config {
            return Err(Error::Snapshot {
                reason: "taken with another configuration (vehicle geometry, tuning or origin differ)",
            });
        }
        Ok(filter)
    }

    #[cfg(feature = "serde")]
    fn kind() -> crate::session::FilterKind {
        crate::session::FilterKind::from_name(M::NAME).unwrap_or(crate::session::FilterKind::Fused)
    }

    /// The ENU frame (set by the configured origin or the first accepted fix).
    pub fn frame(&self) -> Option<&EnuFrame> {
        self.frame.as_ref()
    }

    /// The underlying EKF, once initialised, with all pending time updates applied.
    pub fn ekf(&self) -> Option<Ekf<N, S>> {
        self.ekf_now()
    }

    /// Counters and innovation statistics.
    pub fn stats(&self) -> Stats {
        self.stats.stats()
    }

    /// The gyro's white noise, learnt from the samples pushed (after ten evenly spaced ones).
    pub fn gyro_noise(&self) -> Option<GyroNoise> {
        self.gyro_noise.estimate()
    }

    /// The GNSS velocity's latency against the wheels (s), once the fit is clear, and what is
    /// taken off velocity stamps (0 until then, and for latencies under 20 ms). Without the
    /// `latency-scan` feature, `(None, 0.0)`: nothing is learnt or taken off.
    pub fn gnss_velocity_latency_s(&self) -> (Option<f64>, f64) {
        #[cfg(feature = "latency-scan")]
        return (self.latency.latency_s(), self.latency_applied_s);
        #[cfg(not(feature = "latency-scan"))]
        (None, 0.0)
    }

    /// Time of the last wheel sample (ns).
    pub fn time_ns(&self) -> Option<i64> {
        self.window.latest().map(|w| w.stamp_ns)
    }

    /// Push any measurement.
    #[inline]
    pub fn push(&mut self, m: &Stamped<Measurement>) -> Result<Outcome> {
        // (By reference: a wheel sample is not copied to be passed on.)
        match &m.value {
            Measurement::Wheels(w) => self.push_wheels(m.stamp_ns, w),
            Measurement::GnssFix(f) => self.push_gnss_fix(m.stamp_ns, f),
            Measurement::GnssVelocity(v) => self.push_gnss_velocity(m.stamp_ns, v),
            Measurement::GnssSpeed(v) => self.push_gnss_speed(m.stamp_ns, v),
            Measurement::Gyro { yaw_rate_radps } => self.push_gyro(m.stamp_ns, *yaw_rate_radps),
        }
    }

    /// A gyro sample is recent enough to hold.
    fn gyro_recent(&self, stamp_ns: i64) -> bool {
        self.gyro.is_some_and(|g| ns_since(stamp_ns, g.sample_ns) <= GYRO_STALE_NS)
    }

    /// The gyro may drive heading: recent and not declared faulty. Whether it does is the
    /// heading part's to say (the wheel-speed models have no gyro states).
    fn gyro_fresh(&self, stamp_ns: i64) -> bool {
        self.gyro_recent(stamp_ns) && !self.gyro_health.faulty
    }

    /// The motion the extrapolating GNSS models hold fixed: the wheel rates over the rate window
    /// and the latest raw gyro rate while it drives heading (nothing before the window has rates).
    fn motion(&self) -> Motion<S> {
        self.motion_at(self.window.rates_in::<S>())
    }

    /// [`Self::motion`] from these wheel rates.
    /// (In `S`, where the window's rates are and the models take them.)
    fn motion_at(&self, rates: Option<window::Rates<S>>) -> Motion<S> {
        let track_m = S::of(self.config.get().vehicle.track_m);
        let Some(r) = rates else {
            let still = WheelTurn { left_rad: S::zero(), right_rad: S::zero() };
            return Motion { wheel_radps: still, gyro_radps: None, track_m, turn_radps: None };
        };
        let now = self.time_ns().unwrap_or(0);
        let gyro = self.gyro.filter(|_| self.gyro_fresh(now));
        Motion {
            wheel_radps: WheelTurn { left_rad: r.left_radps, right_rad: r.right_radps },
            gyro_radps: gyro.map(|g| GyroTurn { angle_rad: g.held_radps, bias_s: S::one() }),
            track_m,
            turn_radps: self.turn_radps(),
        }
    }

    /// The yaw rate (rad/s) measured apart from the wheels, for the wheel yaw's partial in a
    /// learnt track ([`model::wheel_yaw`]): the GNSS course's rate since the course before
    /// (held between courses, as recent as [`TURN_FROM_COURSE_NS`]; gyro models take the
    /// gyro's turn where they propagate).
    fn turn_radps(&self) -> Option<S> {
        let now = self.time_ns()?;
        self.course_rate
            .rate
            .get()
            .filter(|(t, _)| now.saturating_sub(*t) <= TURN_FROM_COURSE_NS)
            .map(|(_, r)| r)
    }

    /// Rear-axle speed (m/s) and yaw rate (rad/s) over the recent window, `motion` being
    /// [`Self::motion`].
    fn speed_and_yaw_rate(&self, motion: &Motion<S>) -> (S, S) {
        let Some(ekf) = self.ekf.as_ref() else { return (S::zero(), S::zero()) };
        let x = ekf.state();
        (motion.speed::<M, N>(x).value, motion.yaw_rate::<M, N>(x).value)
    }

    /// The speed and yaw rate an estimate reports: [`Self::speed_and_yaw_rate`], but in the first
    /// samples of a rate sensor (wheel speeds or rates, before the window spans its minimum: the
    /// filter starts from a fix a few samples in) from the latest sample's rates, so that the
    /// first estimate does not say the car stands while its wheels read 8 m/s. Encoder angles
    /// have no rate in a sample or two (a tick is all of it): there the window's span is waited
    /// for. Only what is reported; the propagation keeps its span.
    fn reported_speed_and_yaw_rate(&self) -> (f64, f64) {
        let (speed, yaw_rate) = self.reported_speed_and_yaw_rate_in();
        (speed.to_f64(), yaw_rate.to_f64())
    }

    /// [`Self::reported_speed_and_yaw_rate`] in `S`.
    fn reported_speed_and_yaw_rate_in(&self) -> (S, S) {
        let Some(ekf) = self.ekf.as_ref() else { return (S::zero(), S::zero()) };
        let rates = match (self.window.rates_in::<S>(), self.last_rates()) {
            (Some(r), _) => Some(r),
            (None, Some((left_radps, right_radps))) => {
                Some(window::Rates { left_radps, right_radps, gyro_radps: S::zero() })
            }
            (None, None) => None,
        };
        let motion = self.motion_at(rates);
        let x = ekf.state();
        (motion.speed::<M, N>(x).value, motion.yaw_rate::<M, N>(x).value)
    }

    /// The last wheel rates of rate inputs (rad/s), left and right.
    #[inline]
    fn last_rates(&self) -> Option<(S, S)> {
        self.has_last_rates.then_some(self.last_rates_radps)
    }

    #[inline]
    fn set_last_rates(&mut self, rates_radps: Option<(S, S)>) {
        self.has_last_rates = rates_radps.is_some();
        self.last_rates_radps = rates_radps.unwrap_or((S::zero(), S::zero()));
    }

    /// Cumulative angles extrapolated from the last wheel sample to `stamp_ns`.
    fn angles_at(&self, stamp_ns: i64) -> Option<Angles<S>> {
        self.angles_at_with(stamp_ns, self.window.rates_in::<S>())
    }

    /// [`Self::angles_at`] with the window's rates (`rates_in::<S>()`) already taken.
    fn angles_at_with(&self, stamp_ns: i64, rates: Option<window::Rates<S>>) -> Option<Angles<S>> {
        let w = self.window.latest()?;
        let gap_ns = stamp_ns.saturating_sub(w.stamp_ns);
        let (l, r) = rates.map_or((S::zero(), S::zero()), |r| (r.left_radps, r.right_radps));
        // The angles turned since the last sample, added to the angles, in `S` (in f64 this is
        // f64's own arithmetic).
        let dt = S::seconds_of_ns(gap_ns);
        Some(Angles {
            stamp_ns,
            left_rad: w.left_rad + l * dt,
            right_rad: w.right_rad + r * dt,
            gyro_rad: self.gyro.map_or(w.gyro_rad, |g| g.angle_at(stamp_ns)),
        })
    }

    /// Push a raw gyro yaw rate (rad/s). It is held until the next sample, which integrates the
    /// interval between the two as a trapezoid.
    ///
    /// (Not inlined: in [`Filter::push`] its frame would be every wheel sample's.)
    #[inline(never)]
    pub fn push_gyro(&mut self, stamp_ns: i64, yaw_rate_radps: f64) -> Result<Outcome> {
        if !yaw_rate_radps.is_finite() {
            return Err(Error::NonFinite { field: "gyro yaw rate" });
        }
        if yaw_rate_radps.abs() >= 20.0 {
            return Err(Error::OutOfRange { field: "gyro yaw rate", value: yaw_rate_radps });
        }
        let wheel_ns = self.time_ns().unwrap_or(i64::MIN);
        self.gyro_noise.push(stamp_ns, S::of(yaw_rate_radps));
        match self.gyro.as_mut() {
            None => {
                self.gyro = Some(GyroClock {
                    held_radps: S::of(yaw_rate_radps),
                    sample_ns: stamp_ns,
                    integrated_ns: stamp_ns.max(wheel_ns),
                    angle_rad: self.window.latest().map_or(S::zero(), |w| w.gyro_rad),
                });
            }
            Some(g) if stamp_ns < g.sample_ns.saturating_sub(CLOCK_RESET_NS) => {
                // The gyro's clock was reset: start its integral again from here.
                *g = GyroClock {
                    held_radps: S::of(yaw_rate_radps),
                    sample_ns: stamp_ns,
                    integrated_ns: stamp_ns,
                    angle_rad: g.angle_rad,
                };
            }
            Some(g) => {
                if stamp_ns < g.sample_ns {
                    return Err(Error::TimeWentBackwards { stamp_ns, filter_ns: g.sample_ns });
                }
                // Integrate up to this sample (or up to the last wheel sample if this one
                // arrives late), then hold the new rate. Between two samples the rate is taken
                // linear (trapezoid): a held rate lags the turn by half a gyro period (10 ms at
                // 50 Hz: 2.5 mrad against the wheels over a window whose yaw rate rises by
                // 0.25 rad/s, ten times their quantisation at 2000 ticks a revolution).
                let until = stamp_ns.max(g.integrated_ns);
                let span_ns = stamp_ns.saturating_sub(g.sample_ns);
                if stamp_ns > g.integrated_ns && span_ns <= GYRO_STALE_NS {
                    // (The rate where the integral stands: the held sample's, but after the
                    // first sample, whose integral starts at the first wheel sample.)
                    let step_ns = stamp_ns.saturating_sub(g.integrated_ns);
                    if S::SINGLE {
                        // In f32 the interval's increment is taken in f32 (a gyro period's turn).
                        let (held, rate) = (g.held_radps, S::of(yaw_rate_radps));
                        let from = if g.integrated_ns == g.sample_ns {
                            held
                        } else {
                            let f =
                                S::seconds_of_ns(g.integrated_ns - g.sample_ns) / S::seconds_of_ns(span_ns);
                            held + (rate - held) * f
                        };
                        g.angle_rad += S::of(0.5) * (from + rate) * S::seconds_of_ns(step_ns);
                    } else {
                        let from = if g.integrated_ns == g.sample_ns {
                            g.held_radps.to_f64()
                        } else {
                            let f = (g.integrated_ns - g.sample_ns) as f64 / span_ns as f64;
                            let held = g.held_radps.to_f64();
                            held + (yaw_rate_radps - held) * f
                        };
                        g.angle_rad += S::of(0.5 * (from + yaw_rate_radps) * step_ns as f64 * 1e-9);
                    }
                } else {
                    g.angle_rad = g.angle_at(until);
                }
                g.integrated_ns = until;
                g.sample_ns = stamp_ns;
                g.held_radps = S::of(yaw_rate_radps);
            }
        }
        Ok(Outcome::Propagated)
    }

    /// Push a rear-wheel sample: propagates the state (and, for gyro models, may apply the
    /// wheel-differential yaw measurement).
    ///
    /// A step faster than [`Tuning::max_wheel_rate_radps`] (a glitch or a counter wrap) is an
    /// `OutOfRange` error; the sample then becomes the new reference, so the next step is clean.
    pub fn push_wheels(&mut self, stamp_ns: i64, sample: &WheelSample) -> Result<Outcome> {
        if !sample.is_finite() {
            return Err(Error::NonFinite { field: "wheel sample" });
        }
        // Rate and speed inputs as rates in `S` (a speed at the nominal radius, as
        // [`WheelSample::at_nominal_radius`] takes it: in f64 its quotient).
        let rates_in = match *sample {
            WheelSample::Angles { .. } => None,
            WheelSample::Rates { left_radps, right_radps } => Some([S::of(left_radps), S::of(right_radps)]),
            WheelSample::Speeds { left_mps, right_mps } => {
                let radius = S::of(self.config.get().vehicle.wheel_radius_m);
                Some([S::of(left_mps) / radius, S::of(right_mps) / radius])
            }
        };
        let gyro_rad = |s: &Self| s.gyro.map_or(S::zero(), |g| g.angle_at(stamp_ns));
        if let Some(by) = self.window.far() {
            self.rebase_angles(by);
        }
        let Some(prev) = self.window.latest() else {
            // (In f32 the raw angles: the wheels' base is set to them, and they are kept as zeros.)
            let (left_rad, right_rad) = match *sample {
                WheelSample::Angles { left_rad, right_rad } if S::SINGLE => (left_rad, right_rad),
                WheelSample::Angles { left_rad, right_rad } => {
                    let offset = self.wheel_health.offset_rad;
                    (left_rad + offset[0], right_rad + offset[1])
                }
                WheelSample::Rates { .. } | WheelSample::Speeds { .. } => (0.0, 0.0),
            };
            if let Some([l, r]) = rates_in {
                self.set_last_rates(Some((l, r)));
            }
            let (left, right) = self.window.start_wheels(left_rad, right_rad);
            let at = Angles { stamp_ns, left_rad: left, right_rad: right, gyro_rad: gyro_rad(self) };
            self.wheel_health.set_last_angle_rad(
                matches!(sample, WheelSample::Angles { .. }).then_some([left_rad, right_rad]),
            );
            self.last_motion_ns = stamp_ns;
            self.window.push(at);
            if let Some(by) = self.window.far() {
                self.rebase_angles(by);
            }
            return Ok(Outcome::Waiting);
        };
        // (Time going on, the usual case, is one comparison: a reset is a step back too.)
        if stamp_ns <= prev.stamp_ns {
            if stamp_ns < prev.stamp_ns.saturating_sub(CLOCK_RESET_NS) {
                // The clock was reset: the car is where it was, only the time base changed.
                self.flush_wheels()?;
                self.set_last_rates(None);
                self.window.clear();
                self.speed_window = None;
                self.pending_speed = None;
                self.yaw_anchor = None;
                self.last_fix_ns = MaybeNs::NONE;
                self.last_velocity_ns = MaybeNs::NONE;
                self.stats.clock_resets += 1;
                if let Some(g) = self.gyro.as_mut() {
                    g.integrated_ns = stamp_ns;
                    g.sample_ns = g.sample_ns.min(stamp_ns);
                }
                return self.push_wheels(stamp_ns, sample);
            }
            if stamp_ns < prev.stamp_ns {
                return Err(Error::TimeWentBackwards { stamp_ns, filter_ns: prev.stamp_ns });
            }
            return Ok(Outcome::Unused);
        }
        // The step's length, in `S` where the step's own arithmetic is.
        let dt = S::seconds_of_ns(ns_since(stamp_ns, prev.stamp_ns));
        // The most a wheel turns in the step, in `S` (the wrap check's and the glitch check's).
        let max_step = S::of(self.config.get().tuning.max_wheel_rate_radps) * dt;
        let (mut step, rates) = match *sample {
            WheelSample::Angles { left_rad, right_rad } => {
                let h = &mut self.wheel_health;
                let w = &self.window;
                let last = h.last_angle_rad();
                // Each wheel's step since its last raw angle, in `S`. In f64 the unwrapped angles'
                // difference (the raw angle plus its whole turns, less the last or the latest
                // sample's cumulative angle); in f32 the raw angles differenced once in f64 and
                // converted (without a last raw angle, less the base and the latest sample's angle).
                // (f64: `last` the unwrapped angle the step starts from.)
                let (mut d, last) = if S::SINGLE {
                    let (from, from_s) = match last {
                        Some(last) => (last, [S::zero(); 2]),
                        None => (w.wheel_base(), [prev.left_rad, prev.right_rad]),
                    };
                    (
                        [S::of(left_rad - from[0]) - from_s[0], S::of(right_rad - from[1]) - from_s[1]],
                        [0.0; 2],
                    )
                } else {
                    let raw = [left_rad + h.offset_rad[0], right_rad + h.offset_rad[1]];
                    let last = last.unwrap_or_else(|| {
                        [w.absolute_angle(0, prev.left_rad), w.absolute_angle(1, prev.right_rad)]
                    });
                    ([S::of(raw[0] - last[0]), S::of(raw[1] - last[1])], last)
                };
                // A counter that wraps modulo 2 pi: where a small step was due, unwrap it; once it
                // is known to wrap, also a step across a gap long enough to hide whole turns.
                let wraps = self.stats.wheel_wraps > 0 && max_step > S::of(core::f64::consts::PI);
                if wraps || d.iter().any(|x| x.abs() > S::of(core::f64::consts::PI)) {
                    let expected = self
                        .window
                        .rates_in::<S>()
                        .map_or([d[1], d[0]], |r| [r.left_radps * dt, r.right_radps * dt]);
                    for i in 0..2 {
                        let turns = wheels::WheelHealth::unwrap_step(d[i], expected[i], wraps);
                        if turns != S::zero() {
                            if !S::SINGLE {
                                h.offset_rad[i] += turns.to_f64();
                            }
                            d[i] += turns;
                            self.stats.wheel_wraps += 1;
                        }
                    }
                }
                h.set_last_angle_rad(Some(if S::SINGLE {
                    [left_rad, right_rad]
                } else {
                    [last[0] + d[0].to_f64(), last[1] + d[1].to_f64()]
                }));
                (WheelTurn { left_rad: d[0], right_rad: d[1] }, None)
            }
            WheelSample::Rates { .. } | WheelSample::Speeds { .. } => {
                let [left_radps, right_radps] = rates_in.unwrap_or([S::zero(); 2]);
                let (l0, r0) = self.last_rates().unwrap_or((left_radps, right_radps));
                self.set_last_rates(Some((left_radps, right_radps)));
                let half = S::of(0.5);
                let turn = WheelTurn {
                    left_rad: half * (l0 + left_radps) * dt,
                    right_rad: half * (r0 + right_radps) * dt,
                };
                (turn, rates_in)
            }
        };
        if self.wheel_health.watch(&step, rates) {
            // What the windows hold since the sensor stuck is wrong.
            self.stats.wheel_stuck += 1;
            self.speed_window = None;
            self.pending_speed = None;
            self.yaw_anchor = None;
        }
        // (Nothing below moves the wheels' health: read once.)
        let stuck = self.wheel_health.any_stuck();
        let g_now = gyro_rad(self);
        // Nothing below moves the gyro's clock or its health before the yaw window reads them.
        let gyro_recent = self.gyro_recent(stamp_ns);
        let fresh = gyro_recent && !self.gyro_health.faulty;
        let d_gyro = g_now - prev.gyro_rad;
        let mut stuck_yaw_noise = S::zero();
        if stuck {
            // The rebuilt turn reads the state, and its steps are propagated one by one.
            self.flush_wheels()?;
        }
        if stuck && let Some(x) = self.ekf.as_ref().map(Ekf::state) {
            // (The models' values at the state in S: in f32 not in software f64.)
            // (The rebuilt turn in `S` too: in f64 the same operations.)
            let gyro = fresh.then_some(GyroTurn { angle_rad: d_gyro, bias_s: dt });
            // The yaw: the gyro's, else the GNSS course's rate (held between courses).
            let d_yaw = gyro.and_then(|g| M::Heading::gyro_yaw(x, M::HEADING, &g)).map_or_else(
                || {
                    stuck_yaw_noise = S::of(sq(wheels::STUCK_YAW_RAD_PER_SQRT_S)) * dt;
                    self.course_rate.rate.get().map_or(S::zero(), |(_, rate)| rate * dt)
                },
                |y| y.value,
            );
            let track = model::track::<M, N, _>(x, S::of(self.config.get().vehicle.track_m));
            step = self.wheel_health.repair(&step, model::radii::<M, N, _>(x), track, d_yaw);
        }
        // The angles in `S`, from the base (in f64 the cumulative angles, as ever).
        let at = Angles {
            stamp_ns,
            left_rad: prev.left_rad + step.left_rad,
            right_rad: prev.right_rad + step.right_rad,
            gyro_rad: g_now,
        };
        // The step's own arithmetic is in `S` (the same operations in f64).
        if step.left_rad.abs() > max_step || step.right_rad.abs() > max_step {
            self.flush_wheels()?;
            // A step beyond the scalar's range (a finite f64 over f32's) would put a non-finite
            // angle in the history and every later window: the history keeps its last sample
            // then, as for a dropped one (the health's last angle or rate has moved on).
            if at.left_rad.is_finite() && at.right_rad.is_finite() {
                self.rebase_wheels(at);
            }
            let value =
                if step.left_rad.abs() > step.right_rad.abs() { step.left_rad } else { step.right_rad };
            return Err(Error::OutOfRange { field: "wheel angle step (rad)", value: value.to_f64() });
        }
        if dt > S::of(self.config.get().tuning.max_wheel_gap_s) {
            let gyro = GyroTurn { angle_rad: d_gyro, bias_s: dt };
            return self.bridge_gap(at, dt, fresh.then_some(gyro));
        }
        // Rear wheels that have not moved for STANDING_NS: the car is standing and cannot turn,
        // whatever the gyro's residual bias says.
        let moved = step.left_rad != S::zero() || step.right_rad != S::zero();
        if moved {
            let stood_ns = ns_since(stamp_ns, self.last_motion_ns);
            if stood_ns >= step::STEP_STOP_NS {
                self.step_watch.set_off(stood_ns);
            }
            self.last_motion_ns = stamp_ns;
        }
        // (Moved, the wheels last moved now: not standing.)
        let standing = !moved && ns_since(stamp_ns, self.last_motion_ns) >= STANDING_NS;
        if standing {
            self.travel_since_standing_m = S::zero();
            // The gyro's heading stands still with the car: a lag of the wheel-noise learner
            // across the stop would count the gyro's noise over time it did not integrate.
            self.wheel_noise.break_chain();
        } else {
            if self.travel_since_standing_m == S::zero() {
                self.start_segment()?;
            }
            let step_m = S::of(0.5)
                * (step.left_rad.abs() + step.right_rad.abs())
                * S::of(self.config.get().vehicle.wheel_radius_m);
            self.travel_since_standing_m += step_m;
            #[cfg(feature = "reverse-undo")]
            if let Some(s) = self.segments[0].as_mut() {
                s.travel_m += step_m.to_f64();
            }
        }
        // The steps of a batch are summed while they are of one kind ([`PendingWheels`]), else
        // (a stuck wheel's rebuilt turns) each is propagated.
        let mut batch_over = false;
        if self.ekf.is_some() {
            let gyro = if standing {
                GyroTurn { angle_rad: S::zero(), bias_s: S::zero() }
            } else {
                GyroTurn { angle_rad: d_gyro, bias_s: dt }
            };
            if stuck {
                self.flush_wheels()?;
                self.propagate(&step, dt, fresh.then_some(gyro), stuck_yaw_noise, (1, None, None))?;
            } else {
                if self.pending.is_some_and(|p| p.fresh != fresh || p.standing != standing) {
                    self.flush_wheels()?;
                }
                let gyro = fresh.then_some(gyro);
                // The batch's basis's values where they are built (every sample but a batch's
                // first), inline; else the batch opened (or its values built) first.
                let (ds, d_yaw) = match self.deferred.as_ref().and_then(DeferredTransition::values) {
                    Some(v) => v.travel_and_yaw(&step, gyro.as_ref()),
                    None => self.travel_and_yaw(&step, gyro),
                };
                let batched = self.deferred.as_ref().map_or(0, |d| d.steps);
                let p = match self.pending.as_mut() {
                    Some(p) => p,
                    None => PendingWheels::start(&mut self.pending, prev, fresh, standing),
                };
                // The yaw noise is the gyro's (with time) where it drives heading, else the
                // wheels' (with travel): `transition::process_noise`.
                let share = if fresh && M::Heading::LEN > 0 { dt } else { ds.abs() };
                p.add(ds, d_yaw, share);
                batch_over = batched + p.samples >= DEFERRED_STEPS;
            }
        }
        if batch_over {
            // The batch's last sample: its steps propagated (to the latest sample, now this one),
            // and its covariance applied.
            self.window.set_latest(at);
            self.flush_wheels()?;
        }
        // The latest sample now, and its history entry.
        self.window.push(at);
        self.stats.wheel_samples += 1;
        let mut outcome = if self.ekf.is_some() { Outcome::Propagated } else { Outcome::Waiting };
        if self.ekf.is_some() {
            outcome = self.yaw_window_update(at, gyro_recent, stuck)?.unwrap_or(outcome);
        }
        Ok(outcome)
    }

    /// No wheel data for longer than [`Tuning::max_wheel_gap_s`]: where the car went is unknown.
    /// Heading follows the gyro where it drives heading; position (and wheel heading) open up by
    /// what a car could have done meanwhile, so the next GNSS fix and course are taken at once.
    /// (In `S`, `dt` the gap (s): in f64 the same operations.)
    fn bridge_gap(&mut self, at: Angles<S>, dt: S, gyro: Option<GyroTurn<S>>) -> Result<Outcome> {
        self.flush_wheels()?;
        self.rebase_wheels(at);
        let gyro_heading = self.ekf.as_ref().is_some_and(|e| {
            gyro.as_ref().and_then(|g| M::Heading::gyro_yaw(e.state(), M::HEADING, g)).is_some()
        });
        if self.ekf.is_some() {
            let still = WheelTurn { left_rad: S::zero(), right_rad: S::zero() };
            self.propagate(&still, dt, gyro, S::zero(), (1, None, None))?;
        }
        self.flush_wheels()?;
        if let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? {
            let p = ekf.covariance();
            let (pos, yaw) = (p[(EAST, EAST)].max(p[(NORTH, NORTH)]), p[(YAW, YAW)]);
            let (east, turn) = (dt * S::of(GAP_SPEED_MPS), dt * S::of(GAP_YAW_RATE_RADPS));
            ekf.reset_block(&[EAST, NORTH], pos + east * east)?;
            if !gyro_heading {
                let opened = (yaw + turn * turn).min(S::of(sq(core::f64::consts::PI)));
                ekf.reset_block(&[YAW], opened)?;
            }
        }
        // The wheels did not see the gap: their heading starts again from the filter's.
        self.restart_wheel_heading_here()?;
        Ok(Outcome::Propagated)
    }

    /// The fused filter's wheel heading starts again from the filter's (after a gap, a change of
    /// direction): see [`model::FusedHeading`].
    fn restart_wheel_heading_here(&mut self) -> Result<()> {
        let Some(i) = M::WHEEL_OFFSET else { return Ok(()) };
        self.flush_wheels()?;
        let level = self.wheel_level_variance();
        self.flush_wheels()?;
        if let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? {
            Self::restart_wheel_heading(ekf, i, level)?;
            self.stats.wheel_heading_restarts += 1;
        }
        self.wheel_noise.break_chain();
        Ok(())
    }

    /// The car sets off (or the filter initialises): a new stretch of driving begins here. The
    /// batched covariance is applied here in every build (where a batch ends moves the results),
    /// and the stretch's start kept with `reverse-undo`.
    fn start_segment(&mut self) -> Result<()> {
        self.flush_wheels()?;
        let flushed = flush(&mut self.ekf, &mut self.deferred)?;
        #[cfg(feature = "reverse-undo")]
        if let Some(ekf) = flushed {
            let before = self.segments[0].take();
            self.segments = [Some(Segment { start: ekf.untaped(), travel_m: 0.0 }), before];
        }
        #[cfg(not(feature = "reverse-undo"))]
        let _ = flushed;
        Ok(())
    }

    /// In f32, every angle the filter keeps moved onto a new base ([`RateWindow::rebase`]):
    /// `by` the latest sample's angles ([`RateWindow::far`]).
    #[cold]
    #[inline(never)]
    fn rebase_angles(&mut self, by: [S; 3]) {
        self.window.rebase(by);
        if let Some(p) = self.pending.as_mut() {
            p.from.shift(by);
        }
        if let Some(w) = self.speed_window.as_mut() {
            w.start.shift(by);
        }
        if let Some(p) = self.pending_speed.as_mut() {
            p.shift(by);
        }
        if let Some(a) = self.yaw_anchor.as_mut() {
            a.shift(by);
        }
        if let Some(g) = self.gyro.as_mut() {
            g.angle_rad -= by[2];
        }
    }

    fn rebase_wheels(&mut self, at: Angles<S>) {
        self.window.clear();
        self.window.push(at);
        self.speed_window = None;
        self.pending_speed = None;
        self.yaw_anchor = None;
    }

    /// Time update over one wheel step (paper eq. 19/41 integrated over the step, eq. 32-35):
    /// the mean now, the covariance batched ([`DeferredTransition`]). `extra_yaw_variance` opens
    /// the yaw when nothing gives it (a stuck wheel and no gyro). The step is `samples` wheel
    /// samples summed ([`PendingWheels`], with their `arc` and the `spread` of their yaw noise; 1
    /// and `None` a sample's own).
    fn propagate(
        &mut self,
        turn: &WheelTurn<S>,
        dt: S,
        gyro: Option<GyroTurn<S>>,
        extra_yaw_variance: S,
        (samples, arc, spread): (u32, Option<[S; 2]>, Option<[S; 2]>),
    ) -> Result<()> {
        let noise = self.step_noise();
        let Some(ekf) = self.ekf.as_mut() else { return Ok(()) };
        let motion = Self::step_into(
            &self.config.get().tuning,
            ekf,
            &mut self.deferred,
            &noise,
            turn,
            dt,
            gyro,
            extra_yaw_variance,
            (samples, arc, spread),
        )?;
        if M::WHEEL_OFFSET.is_some() {
            self.wheel_noise.add(motion.increment_rad, motion.ds_m);
        }
        if self.deferred.is_some_and(|d| d.steps >= DEFERRED_STEPS) {
            flush(&mut self.ekf, &mut self.deferred)?;
        }
        Ok(())
    }

    /// What a time update reads of the filter besides its inputs.
    fn step_noise(&self) -> StepNoise<S> {
        StepNoise {
            track: S::of(self.config.get().vehicle.track_m),
            gyro_variance_per_s: self.gyro_heading_variance_per_s(),
            wheel_variance_per_m: self.wheel_heading_variance_per_m(),
            turn_radps: self.turn_radps(),
            gyro_turn_weight: self.gyro_turn_weight,
            heading_noise_scale: self.heading_noise.scale(),
            bias_walk_factor: self.bias_walk.factor(),
        }
    }

    /// [`Self::propagate`]'s mean and batched covariance, on `ekf` and `deferred`: the step's
    /// motion.
    #[expect(clippy::too_many_arguments, reason = "the filter's parts a time update moves, borrowed apart")]
    #[inline]
    fn step_into(
        tuning: &Tuning,
        ekf: &mut Ekf<N, S>,
        deferred: &mut Option<DeferredTransition<N, S, M>>,
        noise: &StepNoise<S>,
        turn: &WheelTurn<S>,
        dt: S,
        gyro: Option<GyroTurn<S>>,
        extra_yaw_variance: S,
        (samples, arc, spread): (u32, Option<[S; 2]>, Option<[S; 2]>),
    ) -> Result<transition::StepMotion<S>> {
        let track = noise.track;
        let x = *ekf.state();
        let deferred = deferred.get_or_insert_with(|| DeferredTransition::open(&x, track));
        // eq. 27 * dt; eq. 26 or 39-41 (and the fused offset's increment, eq. 26 minus 39-41).
        let motion = deferred.motion(
            &x,
            turn,
            gyro.as_ref(),
            noise.turn_radps.map(|r| r * dt),
            noise.gyro_turn_weight,
        );
        let gyro_heading = motion.gyro_heading;
        let moved = turn.left_rad != S::zero() || turn.right_rad != S::zero();
        let (mut next, mid_heading, f_yaw) = transition::advance(&x, &motion, M::WHEEL_OFFSET, moved, arc);
        let mut q = transition::process_noise::<M, N, _>(tuning, dt, motion.ds_m, gyro_heading);
        // Standing, the gyro's step is nothing (the car cannot turn): neither is its heading noise.
        let standing = gyro.is_some_and(|g| g.angle_rad == S::zero() && g.bias_s == S::zero());
        if gyro_heading && standing {
            q[YAW] = S::zero();
        }
        if !gyro_heading {
            q[YAW] *= noise.heading_noise_scale;
        }
        let mut q_yaw_offset = S::zero();
        if let Some(i) = M::WHEEL_OFFSET
            && gyro_heading
            && !standing
        {
            // psi takes the gyro's noise, psi_w = psi + d the wheels' (model::FusedHeading).
            let q_gyro = noise.gyro_variance_per_s * dt;
            let q_wheels = noise.wheel_variance_per_m.map_or_else(
                || transition::wheel_heading_variance(tuning, motion.ds_m),
                |q| q * motion.ds_m.abs(),
            );
            q[YAW] = q_gyro;
            q[i] = q_wheels + q_gyro;
            q_yaw_offset = -q_gyro;
        }
        if let Some(b) = M::FUSED_GYRO_BIAS {
            q[b] *= noise.bias_walk_factor;
        }
        q[YAW] += extra_yaw_variance;
        let pi = S::of(core::f64::consts::PI);
        if !(-pi..=pi).contains(&next[YAW]) {
            next[YAW] = wrap_angle(next[YAW]);
        }
        // Only the pose (and the fused offset) moved: the rest is the checked state's.
        match M::WHEEL_OFFSET {
            Some(i) => ekf.set_state_rows(&next, &[EAST, NORTH, YAW, i])?,
            None => ekf.set_state_rows(&next, &[EAST, NORTH, YAW])?,
        }
        deferred.then_step(&motion, mid_heading, &q, q_yaw_offset, (samples, f_yaw, spread));
        Ok(motion)
    }

    /// One wheel step's travel and yaw in the batch's basis (opened here if it is not yet), for
    /// [`PendingWheels::add`].
    #[inline]
    fn travel_and_yaw(&mut self, turn: &WheelTurn<S>, gyro: Option<GyroTurn<S>>) -> (S, S) {
        let track = S::of(self.config.get().vehicle.track_m);
        let Some(ekf) = self.ekf.as_ref() else { return (S::zero(), S::zero()) };
        let x = ekf.state();
        let deferred = match self.deferred.as_mut() {
            Some(d) => d,
            None => Self::open_batch(&mut self.deferred, x, track),
        };
        deferred.travel_and_yaw(x, turn, gyro.as_ref())
    }

    /// A new covariance batch at `x` (once a batch: out of the per-sample path).
    #[cold]
    #[inline(never)]
    fn open_batch<'a>(
        deferred: &'a mut Option<DeferredTransition<N, S, M>>,
        x: &SVector<S, N>,
        track: S,
    ) -> &'a mut DeferredTransition<N, S, M> {
        deferred.insert(DeferredTransition::open(x, track))
    }

    /// The summed wheel steps' one time update ([`PendingWheels`]): their turn, length and gyro
    /// turn, from the cumulative angles (what the steps' own sums telescope to).
    fn pending_step(&self, p: &PendingWheels<S>) -> (WheelTurn<S>, S, Option<GyroTurn<S>>) {
        let to = self.window.latest().unwrap_or(p.from);
        let turn =
            WheelTurn { left_rad: to.left_rad - p.from.left_rad, right_rad: to.right_rad - p.from.right_rad };
        let dt = S::seconds_of_ns(to.stamp_ns.saturating_sub(p.from.stamp_ns));
        let gyro = if p.standing {
            GyroTurn { angle_rad: S::zero(), bias_s: S::zero() }
        } else {
            GyroTurn { angle_rad: to.gyro_rad - p.from.gyro_rad, bias_s: dt }
        };
        (turn, dt, p.fresh.then_some(gyro))
    }

    /// Propagate the summed wheel steps ([`PendingWheels`]) now: before anything reads or moves
    /// the state, so that it is at the latest wheel sample's time.
    pub(crate) fn flush_wheels(&mut self) -> Result<()> {
        let Some(p) = self.pending.take() else { return Ok(()) };
        let (turn, dt, gyro) = self.pending_step(&p);
        self.propagate(&turn, dt, gyro, S::zero(), (p.samples, Some(p.arc), Some(p.spread())))
    }

    /// The summed wheel steps ([`PendingWheels`]), where there are any, taken onto `ekf` and
    /// `deferred` (copies of the filter's: the filter itself moves nothing), as
    /// [`Self::flush_wheels`] takes them.
    fn pending_onto(
        &self,
        ekf: &mut Ekf<N, S>,
        deferred: &mut Option<DeferredTransition<N, S, M>>,
    ) -> Result<()> {
        let Some(p) = self.pending.as_ref() else { return Ok(()) };
        let (turn, dt, gyro) = self.pending_step(p);
        let noise = self.step_noise();
        Self::step_into(
            &self.config.get().tuning,
            ekf,
            deferred,
            &noise,
            &turn,
            dt,
            gyro,
            S::zero(),
            (p.samples, Some(p.arc), Some(p.spread())),
        )
        .map(|_| ())
    }

    /// The EKF at the latest wheel sample, the summed steps ([`PendingWheels`]) and the batched
    /// covariance applied, on a copy.
    fn ekf_now(&self) -> Option<Ekf<N, S>> {
        let mut ekf = self.ekf.as_ref()?.untaped();
        let mut deferred = self.deferred;
        self.pending_onto(&mut ekf, &mut deferred).ok()?;
        if let Some(d) = deferred {
            d.apply(&mut ekf).ok()?;
        }
        Some(ekf)
    }

    /// The fused filter's wheel heading noise (rad^2/m): learnt ([`wheel_noise`], with the
    /// gyro's own angle random walk taken off) once enough driving was seen, times
    /// [`Tuning::fused_wheel_noise_factor`], at least [`MIN_WHEEL_HEADING_RAD_PER_SQRT_M`] squared.
    fn wheel_heading_variance_per_m(&self) -> Option<S> {
        let gyro = self
            .gyro_random_walk_per_s()
            .unwrap_or_else(|| S::of(sq(self.config.get().tuning.process_yaw_gyro_rad_per_sqrt_s)));
        let floor = S::of(sq(MIN_WHEEL_HEADING_RAD_PER_SQRT_M));
        self.wheel_noise
            .variance_per_m(gyro, floor)
            .map(|q| q * S::of(self.config.get().tuning.fused_wheel_noise_factor))
    }

    /// The angle random walk of the gyro's white noise learnt from its samples (rad^2/s), once
    /// [`noise::SAMPLES_TO_TRUST`] were seen.
    fn gyro_random_walk_per_s(&self) -> Option<S> {
        self.gyro_noise.random_walk_per_s()
    }

    /// The fused filter's gyro heading noise (rad^2/s): the learnt angle random walk
    /// ([`Filter::gyro_random_walk_per_s`]) times [`Tuning::fused_gyro_noise_factor`], at least
    /// the floor; the tuned [`Tuning::process_yaw_gyro_rad_per_sqrt_s`] before enough samples.
    fn gyro_heading_variance_per_s(&self) -> S {
        let t = &self.config.get().tuning;
        self.gyro_random_walk_per_s().map_or_else(
            || S::of(sq(t.process_yaw_gyro_rad_per_sqrt_s)),
            |q| {
                (q * S::of(t.fused_gyro_noise_factor)).max(S::of(sq(t.fused_gyro_noise_floor_rad_per_sqrt_s)))
            },
        )
    }

    /// The smoother's hook ([`crate::smoother`]): the EKF it records on, and the wheel steps whose
    /// covariance part is still pending.
    ///
    /// With wheel steps summed but not yet propagated ([`PendingWheels`]), the batch is the one
    /// they would make now, and the mean theirs, on copies: recording moves nothing.
    #[cfg(feature = "alloc")]
    #[expect(clippy::type_complexity, reason = "the three parts, borrowed apart")]
    pub(crate) fn tape_parts(
        &mut self,
    ) -> Option<(&mut Ekf<N, S>, Option<DeferredTransition<N, S, M>>, Option<SVector<S, N>>)> {
        let mut deferred = self.deferred;
        let mut now = None;
        if let (Some(_), Some(ekf)) = (self.pending.as_ref(), self.ekf.as_ref()) {
            let mut copy = ekf.untaped();
            self.pending_onto(&mut copy, &mut deferred).ok()?;
            now = Some(*copy.state());
        }
        Some((self.ekf.as_mut()?, deferred, now))
    }

    /// The tyre monitor's hook ([`crate::tyre`]): a rear wheel sensor is stuck now, so its turn
    /// is rebuilt from the other wheel and the yaw and neither radius is measured.
    pub fn wheel_sensor_stuck(&self) -> bool {
        self.wheel_health.any_stuck()
    }

    /// The tyre monitor's hook ([`crate::tyre`]): add `variance_m2` to the right radius, to the
    /// left, and to both together (m^2, `Ekf::inflate` along each), so that the radii follow a
    /// detected change at once. With one equivalent radius, a wheel's share is half.
    pub fn reopen_radii(&mut self, variance_m2: [f64; 3]) -> Result<()> {
        use model::Radii as _;
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        // (The gradients in S: in f32 not in software f64; in f64 the same.)
        let x = ekf.state();
        let (right, left) = (M::Radii::right(x).grad, M::Radii::left(x).grad);
        let along = |r: f64, l: f64| {
            if M::Radii::INDIVIDUAL {
                right * S::of(r) + left * S::of(l)
            } else {
                right * S::of(0.5 * (r + l))
            }
        };
        for (direction, v) in [
            (along(1.0, 0.0), variance_m2[0]),
            (along(0.0, 1.0), variance_m2[1]),
            (along(1.0, 1.0), variance_m2[2]),
        ] {
            if v > 0.0 {
                ekf.inflate(&direction, S::of(v))?;
            }
        }
        Ok(())
    }

    /// The current estimate, once initialised.
    pub fn estimate(&self) -> Option<Estimate> {
        self.estimate_of(&self.ekf()?)
    }

    /// [`Self::estimate`] from `ekf`, the filter's [`Self::ekf`] (for a caller that reads both).
    pub(crate) fn estimate_of(&self, ekf: &Ekf<N, S>) -> Option<Estimate> {
        let stamp_ns = self.time_ns()?;
        // (The covariance's diagonal alone, not all of it in f64: 81 software conversions in f32.)
        let (x, p) = (&in_f64(ekf.state()), ekf.covariance());
        let sigma = |i: usize| sqrt_in::<S>(p[(i, i)].to_f64());
        let yaw_rad = wrap_angle_in::<S>(x[YAW]);
        Some(self.estimate_from(stamp_ns, x, sigma, self.reported_speed_and_yaw_rate(), yaw_rad))
    }

    /// [`Self::estimate`] in the filter's scalar `S`, with no conversion to `f64`: for a
    /// firmware that reads it in `f32` (a single-precision FPU, where each `f64` value is a
    /// software routine's). Every field is [`Self::estimate`]'s value in `S` (its `f64` value is
    /// the same, widened), but for the gyro scale and bias: their quotients are taken in `S`.
    pub fn estimate_in(&self) -> Option<Estimate<S>> {
        let ekf = self.ekf()?;
        let stamp_ns = self.time_ns()?;
        let (x, p) = (ekf.state(), ekf.covariance());
        let sigma = |i: usize| real::sqrt(p[(i, i)]);
        let yaw_rad = wrap_angle(x[YAW]);
        Some(self.estimate_from(stamp_ns, x, sigma, self.reported_speed_and_yaw_rate_in(), yaw_rad))
    }

    /// The estimate of state `x` (in `f64` or in `S`), its 1-sigmas by `sigma` (of a state's
    /// index), the reported speed and yaw rate and the wrapped yaw given.
    #[inline]
    fn estimate_from<T: Real>(
        &self,
        stamp_ns: i64,
        x: &SVector<T, N>,
        sigma: impl Fn(usize) -> T,
        (speed_mps, yaw_rate_radps): (T, T),
        yaw_rad: T,
    ) -> Estimate<T> {
        let (radius_right_m, radius_left_m) = model::radii::<M, N, _>(x);
        let scale_bias = M::Heading::scale_and_bias(x, M::HEADING);
        Estimate {
            stamp_ns,
            east_m: x[EAST],
            north_m: x[NORTH],
            yaw_rad,
            speed_mps,
            yaw_rate_radps,
            radius_left_m,
            radius_right_m,
            gyro_scale: scale_bias.map(|s| s.0),
            gyro_bias_radps: scale_bias.map(|s| s.1),
            track_and_sigma_m: model::track_index::<M>().map(|i| (x[i], sigma(i))),
            gnss_used: gnss_within(self.last_gnss_ns, stamp_ns, GNSS_USED_NS),
            sigma_east_north_m: [sigma(EAST), sigma(NORTH)],
            sigma_yaw_rad: sigma(YAW),
            state_names: M::STATE_NAMES,
        }
    }

    /// The state vector, in [`Model::STATE_NAMES`] order, once initialised: at the last time
    /// update, without the wheel steps summed since (an [`Filter::estimate`] or [`Filter::ekf`]
    /// takes those).
    pub fn state(&self) -> Option<&SVector<S, N>> {
        self.ekf.as_ref().map(Ekf::state)
    }

    /// Geodetic position of an estimate of this filter's current frame (the rear-axle centre),
    /// at the height of the latest fix (the frame's origin height before the first).
    pub fn geodetic(&self, estimate: &Estimate) -> Option<Geodetic> {
        let enu = nalgebra::Vector3::new(estimate.east_m, estimate.north_m, self.up_m);
        Some(self.frame.as_ref()?.geodetic_from_enu_in::<S>(&enu))
    }

    /// Where the antenna of an estimate is (ENU, m): what GNSS would measure.
    pub fn antenna_position(&self, estimate: &Estimate) -> (f64, f64) {
        let [lx, ly] = self.config.get().vehicle.antenna_m;
        let (s, c) = libm::sincos(estimate.yaw_rad);
        (estimate.east_m + lx * c - ly * s, estimate.north_m + lx * s + ly * c)
    }
}
