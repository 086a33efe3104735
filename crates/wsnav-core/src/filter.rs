//! The navigation filters: the paper's wheel-speed heading filter (section 4), its gyro filter
//! (section 5), and their single-equivalent-radius baselines (eq. 46-47), all one generic
//! [`Filter`] over a state [`Model`].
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
//! the mid-step yaw. Quantisation errors in `d_theta` then telescope: the integrated error stays
//! within a tick (paper section 3) instead of growing as a random walk.
//!
//! *GNSS* (eq. 21, 43) gives the antenna position, course and speed. The antenna sits at the lever
//! arm `(lx, ly)` from the rear-axle centre, so (paper section 2.2)
//! `p_ant = p + R(yaw) [lx, ly]` and `v_ant = R(yaw) [V - r ly, r lx]`: course
//! `yaw + atan2(r lx, V - r ly)` and speed `|v_ant|`.
//! The speed measurement compares the *mean* GNSS speed over a window of
//! [`Tuning::speed_window_s`] (trapezoid of the velocity fixes) with the wheel travel over
//! exactly that window, so the wheels' quantisation enters as a bounded error over the window
//! rather than as a per-sample rate (which at 100 ticks/rev and 1 kHz is 0 or 1 tick).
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

mod config;
mod model;
mod window;

use core::marker::PhantomData;

use libm::{atan2, cos, hypot, sin};
use nalgebra::{Matrix1, Matrix2, SMatrix, SVector, Vector1, Vector2};

pub use config::{Config, Tuning, Vehicle};
pub use model::{Gyro, GyroEquivalent, Model, Wheelspeed, WheelspeedEquivalent};
use window::{Angles, RateWindow};

use crate::ekf::Ekf;
use crate::error::{Error, Result};
use crate::geo::{EnuFrame, Geodetic};
use crate::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};

/// The paper's wheel-speed heading filter (section 4).
pub type WheelspeedFilter = Filter<5, Wheelspeed>;
/// The paper's gyro filter with scale and bias (section 5).
pub type GyroFilter = Filter<7, Gyro>;
/// Baseline: wheel-speed heading with one equivalent radius (eq. 46-47).
pub type WheelspeedEquivalentFilter = Filter<4, WheelspeedEquivalent>;
/// Baseline: gyro filter with one equivalent radius (eq. 46-47).
pub type GyroEquivalentFilter = Filter<6, GyroEquivalent>;

const EAST: usize = 0;
const NORTH: usize = 1;
const YAW: usize = 2;
/// A gyro older than this no longer drives heading; the gyro models fall back to the wheels.
const GYRO_STALE_NS: i64 = 500_000_000;
/// GNSS older than the last wheel sample by more than this is refused.
const MAX_GNSS_LATENCY_NS: i64 = 1_000_000_000;
/// An estimate counts as GNSS-aided when a GNSS update was accepted this recently.
const GNSS_USED_NS: i64 = 1_000_000_000;
/// A pending first fix older than this cannot initialise the filter.
const PENDING_FIX_NS: i64 = 2_000_000_000;
/// A wheel clock that jumps back by more than this was reset (a new log, a device reboot): the
/// filter re-anchors its clocks and keeps its state and calibration.
const CLOCK_RESET_NS: i64 = 1_000_000_000;
/// Distance-driven process noise is specified at this speed (m/s), the paper's ~10 m/s, so the
/// paper's per-second densities keep their meaning while standing still adds no noise.
const PROCESS_NOISE_SPEED_MPS: f64 = 10.0;
/// Wheels without a tick for this long mean the car is standing (ns).
const STANDING_NS: i64 = 200_000_000;
/// Over a wheel gap, position opens up as if the car drove this fast (m/s)...
const GAP_SPEED_MPS: f64 = 30.0;
/// ...and wheel heading as if it turned this fast (rad/s), up to pi.
const GAP_YAW_RATE_RADPS: f64 = 1.0;
/// Two gated yaw windows this close together declare the gyro faulty (stuck, saturated).
const GYRO_FAULT_NS: i64 = 1_500_000_000;
/// A faulty gyro is trusted again after its windows agree with the wheels for this long...
const GYRO_RECOVER_NS: i64 = 5_000_000_000;
/// ...over at least this much turning (rad), so that its scale has been seen to be right...
const GYRO_RECOVER_TURN_RAD: f64 = 0.3;
/// ...with windows whose mean NIS is at most this.
const GYRO_RECOVER_MEAN_NIS: f64 = 2.0;
/// One window this far off (NIS) declares the fault at once.
const GYRO_FAULT_NIS: f64 = 50.0;

fn pad(values: &[f64]) -> [f64; MAX_STATES] {
    let mut out = [0.0; MAX_STATES];
    for (o, v) in out.iter_mut().zip(values) {
        *o = *v;
    }
    out
}

fn sq(x: f64) -> f64 {
    x * x
}

fn ns_to_s(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

/// Wrap an angle to (-pi, pi].
pub fn wrap_angle(angle_rad: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let a = libm::fmod(angle_rad + PI, TAU);
    if a <= 0.0 { a + PI } else { a - PI }
}

/// What a push did.
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// Counters and the latest innovation statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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
    /// Latest position NIS (2 d.o.f.).
    pub last_position_nis: f64,
    /// Latest speed NIS (1 d.o.f.).
    pub last_speed_nis: f64,
    /// Latest course NIS (1 d.o.f.).
    pub last_course_nis: f64,
    /// Latest yaw-window NIS (1 d.o.f.).
    pub last_yaw_nis: f64,
}

/// The largest state of the four models.
pub const MAX_STATES: usize = 7;

impl Stats {
    /// Every counter and statistic by name, for adapters that print or export them.
    pub fn fields(&self) -> [(&'static str, f64); 15] {
        [
            ("wheel_samples", self.wheel_samples as f64),
            ("fixes_used", self.fixes_used as f64),
            ("fixes_gated", self.fixes_gated as f64),
            ("velocities_used", self.velocities_used as f64),
            ("velocities_gated", self.velocities_gated as f64),
            ("yaw_windows_used", self.yaw_windows_used as f64),
            ("yaw_windows_gated", self.yaw_windows_gated as f64),
            ("reacquisitions", self.reacquisitions as f64),
            ("gyro_faults", self.gyro_faults as f64),
            ("clock_resets", self.clock_resets as f64),
            ("gnss_duplicates", self.gnss_duplicates as f64),
            ("last_position_nis", self.last_position_nis),
            ("last_speed_nis", self.last_speed_nis),
            ("last_course_nis", self.last_course_nis),
            ("last_yaw_nis", self.last_yaw_nis),
        ]
    }
}

/// One estimate of the rear-axle centre, in the filter's ENU frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Time of the last wheel sample (ns).
    pub stamp_ns: i64,
    /// East (m).
    pub east_m: f64,
    /// North (m).
    pub north_m: f64,
    /// Yaw, counter-clockwise from east, wrapped to (-pi, pi] (rad).
    pub yaw_rad: f64,
    /// Speed over ~0.2 s of wheel travel (m/s).
    pub speed_mps: f64,
    /// Yaw rate, positive left (rad/s): corrected gyro for gyro models, wheel difference otherwise.
    pub yaw_rate_radps: f64,
    /// Left rear effective radius (m).
    pub radius_left_m: f64,
    /// Right rear effective radius (m).
    pub radius_right_m: f64,
    /// Gyro scale `a` of eq. 38 (gyro models).
    pub gyro_scale: Option<f64>,
    /// Gyro bias `b` of eq. 38 (rad/s, gyro models).
    pub gyro_bias_radps: Option<f64>,
    /// A GNSS update was accepted within the last second.
    pub gnss_used: bool,
    /// Number of states (the first `state_len` entries of `state` are used).
    pub state_len: usize,
    /// State names, in order ([`Model::STATE_NAMES`]).
    pub state_names: &'static [&'static str],
    /// The full state, in `state_names` order, zero-padded.
    pub state: [f64; MAX_STATES],
    /// The covariance diagonal, same order, zero-padded.
    pub covariance_diagonal: [f64; MAX_STATES],
}

#[derive(Clone, Copy, Debug)]
struct GyroClock {
    /// Latest raw gyro rate (rad/s), held until the next sample.
    held_radps: f64,
    /// Raw stamp of the latest sample (ns).
    sample_ns: i64,
    /// Time up to which `angle_rad` integrates (ns).
    integrated_ns: i64,
    /// Integral of the raw gyro rate up to `integrated_ns` (rad).
    angle_rad: f64,
}

impl GyroClock {
    fn angle_at(&self, stamp_ns: i64) -> f64 {
        self.angle_rad + self.held_radps * ns_to_s(stamp_ns.saturating_sub(self.integrated_ns))
    }
}

/// A speed window in progress: wheel angles at its start and the GNSS speed integrated since.
#[derive(Clone, Copy, Debug)]
struct SpeedWindow {
    start: Angles,
    /// Trapezoid integral of the GNSS speed since `start` (m).
    gnss_distance_m: f64,
    last_stamp_ns: i64,
    last_speed_mps: f64,
    /// Sum of the squared trapezoid weights of finished samples (s^2), and the last one's.
    sum_weight2_s2: f64,
    last_weight_s: f64,
}

impl SpeedWindow {
    fn start(start: Angles, speed_mps: f64) -> Self {
        Self {
            start,
            gnss_distance_m: 0.0,
            last_stamp_ns: start.stamp_ns,
            last_speed_mps: speed_mps,
            sum_weight2_s2: 0.0,
            last_weight_s: 0.0,
        }
    }

    /// Add a GNSS speed sample; false when the gap since the last one is too long.
    fn add(&mut self, stamp_ns: i64, speed_mps: f64, max_gap_s: f64) -> bool {
        let dt = ns_to_s(stamp_ns.saturating_sub(self.last_stamp_ns));
        if !(dt > 0.0 && dt <= max_gap_s) {
            return false;
        }
        self.gnss_distance_m += 0.5 * (self.last_speed_mps + speed_mps) * dt;
        let finished = self.last_weight_s + 0.5 * dt;
        self.sum_weight2_s2 += finished * finished;
        self.last_weight_s = 0.5 * dt;
        self.last_stamp_ns = stamp_ns;
        self.last_speed_mps = speed_mps;
        true
    }

    /// Variance factor of the integrated distance per unit speed variance (s^2).
    fn weight2_s2(&self) -> f64 {
        self.sum_weight2_s2 + self.last_weight_s * self.last_weight_s
    }
}

/// The covariance part of several wheel steps, applied at once: the composite transition
/// (identity but for its east, north and yaw rows, a form that products keep) and the summed
/// process noise. The mean is propagated at every step; this only batches the `P` algebra.
#[derive(Clone, Copy, Debug)]
struct DeferredTransition<const N: usize> {
    top_rows: SMatrix<f64, 3, N>,
    process_noise: SVector<f64, N>,
    steps: u32,
}

impl<const N: usize> DeferredTransition<N> {
    fn identity() -> Self {
        let mut top_rows = SMatrix::zeros();
        for i in 0..3 {
            top_rows[(i, i)] = 1.0;
        }
        Self { top_rows, process_noise: SVector::zeros(), steps: 0 }
    }

    /// Compose with one more step `F` (given by its top rows) and its `Q`: `Phi = F Phi`.
    fn then(&mut self, f: &SMatrix<f64, 3, N>, q: &SVector<f64, N>) {
        let a = self.top_rows;
        for j in 0..N {
            // F's left 3 x 3 block is [[1, 0, f_ey], [0, 1, f_ny], [0, 0, 1]].
            self.top_rows[(EAST, j)] = a[(EAST, j)] + f[(EAST, YAW)] * a[(YAW, j)];
            self.top_rows[(NORTH, j)] = a[(NORTH, j)] + f[(NORTH, YAW)] * a[(YAW, j)];
        }
        for j in 3..N {
            for i in 0..3 {
                self.top_rows[(i, j)] += f[(i, j)];
            }
        }
        // Q is added once at the end rather than carried through the later steps of the batch:
        // an error of order Q ds per batch, far below Q itself.
        self.process_noise += q;
        self.steps += 1;
    }
}

/// Apply the deferred covariance propagation; every measurement update starts with this.
fn flush<'a, const N: usize>(
    ekf: &'a mut Option<Ekf<N>>,
    deferred: &mut Option<DeferredTransition<N>>,
) -> Result<Option<&'a mut Ekf<N>>> {
    let Some(ekf) = ekf.as_mut() else { return Ok(None) };
    if let Some(d) = *deferred {
        let x = *ekf.state();
        ekf.predict_top_rows(&x, &d.top_rows, &d.process_noise)?;
        *deferred = None;
    }
    Ok(Some(ekf))
}

/// Wheel steps whose covariance algebra is batched (see [`DeferredTransition`]).
const DEFERRED_STEPS: u32 = 16;

/// Whether the gyro's yaw agrees with the wheels' (gyro models).
#[derive(Clone, Copy, Debug, Default)]
struct GyroHealth {
    faulty: bool,
    /// Start of the current run of gated (healthy) or consistent (faulty) windows.
    since_ns: Option<i64>,
    /// Wheel turning seen while faulty and consistent (rad).
    turn_rad: f64,
    /// Sum and count of the NIS of those windows.
    nis_sum: f64,
    windows: u32,
}

#[derive(Clone, Copy, Debug)]
struct PendingFix {
    stamp_ns: i64,
    antenna_enu_m: Vector2<f64>,
    variance_m2: Vector2<f64>,
}

/// A navigation filter over the state layout `M` with `N = M::STATES` states. See the module
/// docs for the models; push measurements in time order, read [`Filter::estimate`].
#[derive(Clone, Debug)]
pub struct Filter<const N: usize, M: Model> {
    config: Config,
    ekf: Option<Ekf<N>>,
    /// Covariance propagation not yet applied to `ekf`; flushed before anything reads `P`.
    deferred: Option<DeferredTransition<N>>,
    frame: Option<EnuFrame>,
    /// Last wheel sample: stamp and cumulative angles (and the gyro integral at that stamp).
    wheels: Option<Angles>,
    /// Last wheel rates, for integrating rate inputs (trapezoid).
    last_rates: Option<(f64, f64)>,
    /// Last wheel sample with any wheel movement (ns).
    last_motion_ns: i64,
    gyro: Option<GyroClock>,
    window: RateWindow,
    speed_window: Option<SpeedWindow>,
    yaw_anchor: Option<Angles>,
    pending_fix: Option<PendingFix>,
    gated_since_ns: Option<i64>,
    course_gated_since_ns: Option<i64>,
    last_gnss_ns: Option<i64>,
    last_fix_ns: Option<i64>,
    last_velocity_ns: Option<i64>,
    gyro_health: GyroHealth,
    stats: Stats,
    _model: PhantomData<M>,
}

impl<const N: usize, M: Model> Filter<N, M> {
    /// A filter with `config`; it initialises itself on the first GNSS fix and course.
    pub fn new(config: Config) -> Result<Self> {
        const { assert!(N == M::STATES, "N must equal Model::STATES") };
        config.validate()?;
        Ok(Self {
            config,
            ekf: None,
            deferred: None,
            frame: config.origin.map(EnuFrame::new),
            wheels: None,
            last_rates: None,
            last_motion_ns: 0,
            gyro: None,
            window: RateWindow::default(),
            speed_window: None,
            yaw_anchor: None,
            pending_fix: None,
            gated_since_ns: None,
            course_gated_since_ns: None,
            last_gnss_ns: None,
            last_fix_ns: None,
            last_velocity_ns: None,
            gyro_health: GyroHealth::default(),
            stats: Stats::default(),
            _model: PhantomData,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The ENU frame (set by the configured origin or the first accepted fix).
    pub fn frame(&self) -> Option<&EnuFrame> {
        self.frame.as_ref()
    }

    /// The underlying EKF, once initialised, with all pending time updates applied.
    pub fn ekf(&self) -> Option<Ekf<N>> {
        let mut ekf = self.ekf?;
        if let Some(d) = self.deferred {
            let x = *ekf.state();
            ekf.predict_top_rows(&x, &d.top_rows, &d.process_noise).ok()?;
        }
        Some(ekf)
    }

    /// Counters and innovation statistics.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// Time of the last wheel sample (ns).
    pub fn time_ns(&self) -> Option<i64> {
        self.wheels.map(|w| w.stamp_ns)
    }

    /// Push any measurement.
    pub fn push(&mut self, m: &Stamped<Measurement>) -> Result<Outcome> {
        match m.value {
            Measurement::Wheels(w) => self.push_wheels(m.stamp_ns, &w),
            Measurement::GnssFix(f) => self.push_gnss_fix(m.stamp_ns, &f),
            Measurement::GnssVelocity(v) => self.push_gnss_velocity(m.stamp_ns, &v),
            Measurement::Gyro { yaw_rate_radps } => self.push_gyro(m.stamp_ns, yaw_rate_radps),
        }
    }

    fn radii(x: &SVector<f64, N>) -> (f64, f64) {
        (x[M::RADIUS_RIGHT], x[M::RADIUS_LEFT])
    }

    /// A gyro sample is recent enough to hold (gyro models).
    fn gyro_recent(&self, stamp_ns: i64) -> bool {
        M::GYRO && self.gyro.is_some_and(|g| stamp_ns.saturating_sub(g.sample_ns) <= GYRO_STALE_NS)
    }

    /// The gyro drives heading: recent and not declared faulty.
    fn gyro_fresh(&self, stamp_ns: i64) -> bool {
        self.gyro_recent(stamp_ns) && !self.gyro_health.faulty
    }

    /// Rear-axle speed (m/s) and yaw rate (rad/s) over the recent window.
    fn speed_and_yaw_rate(&self) -> (f64, f64) {
        let (Some(ekf), Some(r)) = (self.ekf.as_ref(), self.window.rates()) else {
            return (0.0, 0.0);
        };
        let x = ekf.state();
        let (rr, rl) = Self::radii(x);
        let speed = 0.5 * (r.right_radps * rr + r.left_radps * rl);
        let now = self.time_ns().unwrap_or(0);
        let yaw_rate = if self.gyro_fresh(now) {
            let held = self.gyro.map_or(0.0, |g| g.held_radps);
            x[M::INV_GYRO_SCALE] * held - x[M::GYRO_BIAS_OVER_SCALE]
        } else {
            (r.right_radps * rr - r.left_radps * rl) / self.config.vehicle.track_m
        };
        (speed, yaw_rate)
    }

    /// Cumulative angles extrapolated from the last wheel sample to `stamp_ns`.
    fn angles_at(&self, stamp_ns: i64) -> Option<Angles> {
        let w = self.wheels?;
        let dt = ns_to_s(stamp_ns.saturating_sub(w.stamp_ns));
        let (l, r) = self.window.rates().map_or((0.0, 0.0), |r| (r.left_radps, r.right_radps));
        Some(Angles {
            stamp_ns,
            left_rad: w.left_rad + l * dt,
            right_rad: w.right_rad + r * dt,
            gyro_rad: self.gyro.map_or(w.gyro_rad, |g| g.angle_at(stamp_ns)),
        })
    }

    /// Push a raw gyro yaw rate (rad/s). It is held until the next sample and integrated.
    pub fn push_gyro(&mut self, stamp_ns: i64, yaw_rate_radps: f64) -> Result<Outcome> {
        if !yaw_rate_radps.is_finite() {
            return Err(Error::NonFinite { field: "gyro yaw rate" });
        }
        if yaw_rate_radps.abs() >= 20.0 {
            return Err(Error::OutOfRange { field: "gyro yaw rate", value: yaw_rate_radps });
        }
        let wheel_ns = self.time_ns().unwrap_or(i64::MIN);
        match self.gyro.as_mut() {
            None => {
                self.gyro = Some(GyroClock {
                    held_radps: yaw_rate_radps,
                    sample_ns: stamp_ns,
                    integrated_ns: stamp_ns.max(wheel_ns),
                    angle_rad: self.wheels.map_or(0.0, |w| w.gyro_rad),
                });
            }
            Some(g) if stamp_ns < g.sample_ns.saturating_sub(CLOCK_RESET_NS) => {
                // The gyro's clock was reset: start its integral again from here.
                *g = GyroClock {
                    held_radps: yaw_rate_radps,
                    sample_ns: stamp_ns,
                    integrated_ns: stamp_ns,
                    angle_rad: g.angle_rad,
                };
            }
            Some(g) => {
                if stamp_ns < g.sample_ns {
                    return Err(Error::TimeWentBackwards { stamp_ns, filter_ns: g.sample_ns });
                }
                // Integrate the held rate up to this sample (or up to the last wheel sample if
                // this one arrives late), then hold the new rate.
                let until = stamp_ns.max(g.integrated_ns);
                g.angle_rad = g.angle_at(until);
                g.integrated_ns = until;
                g.sample_ns = stamp_ns;
                g.held_radps = yaw_rate_radps;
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
        let sample = &sample.at_nominal_radius(self.config.vehicle.wheel_radius_m);
        let tuning = &self.config.tuning;
        let gyro_rad = |s: &Self| s.gyro.map_or(0.0, |g| g.angle_at(stamp_ns));
        let Some(prev) = self.wheels else {
            let (left_rad, right_rad) = match *sample {
                WheelSample::Angles { left_rad, right_rad } => (left_rad, right_rad),
                WheelSample::Rates { left_radps, right_radps } => {
                    self.last_rates = Some((left_radps, right_radps));
                    (0.0, 0.0)
                }
                WheelSample::Speeds { .. } => (0.0, 0.0),
            };
            let at = Angles { stamp_ns, left_rad, right_rad, gyro_rad: gyro_rad(self) };
            self.last_motion_ns = stamp_ns;
            self.wheels = Some(at);
            self.window.push(at);
            return Ok(Outcome::Waiting);
        };
        if stamp_ns < prev.stamp_ns.saturating_sub(CLOCK_RESET_NS) {
            // The clock was reset: the car is where it was, only the time base changed.
            self.wheels = None;
            self.last_rates = None;
            self.window.clear();
            self.speed_window = None;
            self.yaw_anchor = None;
            self.last_fix_ns = None;
            self.last_velocity_ns = None;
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
        if stamp_ns == prev.stamp_ns {
            return Ok(Outcome::Unused);
        }
        let dt_s = ns_to_s(stamp_ns.saturating_sub(prev.stamp_ns));
        let (d_left, d_right, angles) = match *sample {
            WheelSample::Angles { left_rad, right_rad } => {
                (left_rad - prev.left_rad, right_rad - prev.right_rad, (left_rad, right_rad))
            }
            WheelSample::Rates { left_radps, right_radps } => {
                let (l0, r0) = self.last_rates.unwrap_or((left_radps, right_radps));
                self.last_rates = Some((left_radps, right_radps));
                let (dl, dr) = (0.5 * (l0 + left_radps) * dt_s, 0.5 * (r0 + right_radps) * dt_s);
                (dl, dr, (prev.left_rad + dl, prev.right_rad + dr))
            }
            WheelSample::Speeds { .. } => (0.0, 0.0, (prev.left_rad, prev.right_rad)),
        };
        let g_now = gyro_rad(self);
        let at = Angles { stamp_ns, left_rad: angles.0, right_rad: angles.1, gyro_rad: g_now };
        let max_step = tuning.max_wheel_rate_radps * dt_s;
        if d_left.abs() > max_step || d_right.abs() > max_step {
            self.rebase_wheels(at);
            let value = if d_left.abs() > d_right.abs() { d_left } else { d_right };
            return Err(Error::OutOfRange { field: "wheel angle step (rad)", value });
        }
        if dt_s > tuning.max_wheel_gap_s {
            // No wheel data for too long: where the car went is unknown. Heading follows the
            // gyro where it drives heading; position (and wheel heading) open up by what a car
            // could have done meanwhile, so the next GNSS fix and course are taken at once.
            let fresh = self.gyro_fresh(stamp_ns);
            let d_gyro = g_now - prev.gyro_rad;
            self.rebase_wheels(at);
            if self.ekf.is_some() {
                self.propagate(0.0, 0.0, dt_s, d_gyro, dt_s, fresh)?;
            }
            if let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? {
                let p = ekf.covariance();
                let (pos, yaw) = (p[(EAST, EAST)].max(p[(NORTH, NORTH)]), p[(YAW, YAW)]);
                ekf.reset_block(&[EAST, NORTH], pos + sq(dt_s * GAP_SPEED_MPS))?;
                if !fresh {
                    ekf.reset_block(
                        &[YAW],
                        (yaw + sq(dt_s * GAP_YAW_RATE_RADPS)).min(sq(core::f64::consts::PI)),
                    )?;
                }
            }
            return Ok(Outcome::Propagated);
        }
        let d_gyro = g_now - prev.gyro_rad;
        let fresh = self.gyro_fresh(stamp_ns);
        // Rear wheels that have not moved for STANDING_NS: the car is standing and cannot turn,
        // whatever the gyro's residual bias says.
        if d_left != 0.0 || d_right != 0.0 {
            self.last_motion_ns = stamp_ns;
        }
        let standing = stamp_ns.saturating_sub(self.last_motion_ns) >= STANDING_NS;
        if self.ekf.is_some() {
            let d_gyro = if standing { 0.0 } else { d_gyro };
            let bias_dt_s = if standing { 0.0 } else { dt_s };
            self.propagate(d_left, d_right, dt_s, d_gyro, bias_dt_s, fresh)?;
        }
        self.wheels = Some(at);
        self.window.push(at);
        self.stats.wheel_samples += 1;
        let mut outcome = if self.ekf.is_some() { Outcome::Propagated } else { Outcome::Waiting };
        // With one equivalent radius the wheel difference carries no usable yaw (section 5: such
        // systems use the gyro alone for heading), so only the two-radius gyro model has eq. 43.
        if M::GYRO && M::TWO_RADII && self.ekf.is_some() {
            outcome = self.yaw_window_update(at, self.gyro_recent(stamp_ns))?.unwrap_or(outcome);
        }
        Ok(outcome)
    }

    fn rebase_wheels(&mut self, at: Angles) {
        self.wheels = Some(at);
        self.window.clear();
        self.window.push(at);
        self.speed_window = None;
        self.yaw_anchor = None;
    }

    /// Diagonal of `Q dt` (eq. 34, 36). Position and wheel-speed heading errors grow with the
    /// distance travelled (`travel_m`, at [`PROCESS_NOISE_SPEED_MPS`] the paper's densities);
    /// gyro heading, radii and gyro parameters with time.
    fn process_noise(t: &Tuning, dt_s: f64, travel_m: f64, gyro_heading: bool) -> SVector<f64, N> {
        let travel_s = travel_m.abs() / PROCESS_NOISE_SPEED_MPS;
        let mut q = SVector::<f64, N>::zeros();
        q[EAST] = sq(t.process_position_m) * travel_s;
        q[NORTH] = q[EAST];
        q[YAW] = if gyro_heading {
            sq(t.process_yaw_gyro_rad) * dt_s
        } else {
            sq(t.process_yaw_wheelspeed_rad) * travel_s
        };
        q[M::RADIUS_RIGHT] = sq(t.process_radius_m) * dt_s;
        q[M::RADIUS_LEFT] = q[M::RADIUS_RIGHT];
        if M::GYRO {
            q[M::INV_GYRO_SCALE] = sq(t.process_inv_gyro_scale) * dt_s;
            q[M::GYRO_BIAS_OVER_SCALE] = sq(t.process_gyro_bias_radps) * dt_s;
        }
        q
    }

    /// Time update over one wheel step (paper eq. 19/41 integrated over the step, eq. 32-35).
    fn propagate(
        &mut self,
        d_left: f64,
        d_right: f64,
        dt_s: f64,
        d_gyro: f64,
        bias_dt_s: f64,
        gyro: bool,
    ) -> Result<()> {
        let track = self.config.vehicle.track_m;
        let tuning = &self.config.tuning;
        let Some(ekf) = self.ekf.as_mut() else { return Ok(()) };
        let x = *ekf.state();
        let (rr, rl) = Self::radii(&x);
        let ds = 0.5 * (d_right * rr + d_left * rl); // eq. 27 * dt
        // d_yaw and its partial derivatives by (R_r, R_l, 1/a, b/a).
        let (d_yaw, dyaw_drr, dyaw_drl, dyaw_dinv, dyaw_dbias) = if gyro {
            let (inv_a, b_over_a) = (x[M::INV_GYRO_SCALE], x[M::GYRO_BIAS_OVER_SCALE]);
            (inv_a * d_gyro - b_over_a * bias_dt_s, 0.0, 0.0, d_gyro, -bias_dt_s) // eq. 39-41
        } else {
            ((d_right * rr - d_left * rl) / track, d_right / track, -d_left / track, 0.0, 0.0) // eq. 26
        };
        let yaw_mid = x[YAW] + 0.5 * d_yaw;
        // Without wheel travel every term with the mid-step heading vanishes: skip the trig.
        let (s, c) =
            if ds == 0.0 && d_left == 0.0 && d_right == 0.0 { (0.0, 0.0) } else { libm::sincos(yaw_mid) };
        let mut next = x;
        next[EAST] += ds * c;
        next[NORTH] += ds * s;
        next[YAW] += d_yaw;
        // Transition Jacobian F = d next / d x: the identity but for the east, north and yaw rows.
        let mut f = SMatrix::<f64, 3, N>::zeros();
        f[(EAST, EAST)] = 1.0;
        f[(NORTH, NORTH)] = 1.0;
        f[(YAW, YAW)] = 1.0;
        f[(EAST, YAW)] = -ds * s;
        f[(NORTH, YAW)] = ds * c;
        let mut add_column = |col: usize, d_ds: f64, d_dyaw: f64| {
            f[(EAST, col)] += d_ds * c - ds * s * 0.5 * d_dyaw;
            f[(NORTH, col)] += d_ds * s + ds * c * 0.5 * d_dyaw;
            f[(YAW, col)] += d_dyaw;
        };
        // With one equivalent radius both wheels' partials land in the same column.
        add_column(M::RADIUS_RIGHT, 0.5 * d_right, dyaw_drr);
        add_column(M::RADIUS_LEFT, 0.5 * d_left, dyaw_drl);
        if M::GYRO {
            add_column(M::INV_GYRO_SCALE, 0.0, dyaw_dinv);
            add_column(M::GYRO_BIAS_OVER_SCALE, 0.0, dyaw_dbias);
        }
        let q = Self::process_noise(tuning, dt_s, ds, gyro);
        if !(-core::f64::consts::PI..=core::f64::consts::PI).contains(&next[YAW]) {
            next[YAW] = wrap_angle(next[YAW]);
        }
        ekf.set_state(&next)?;
        let deferred = self.deferred.get_or_insert_with(DeferredTransition::identity);
        deferred.then(&f, &q);
        if deferred.steps >= DEFERRED_STEPS {
            flush(&mut self.ekf, &mut self.deferred)?;
        }
        Ok(())
    }

    /// Gyro models: the wheel-differential yaw over a window is a measurement of the corrected
    /// gyro's yaw over the same window (eq. 43, 45).
    ///
    /// It also watches the gyro: two gated windows within [`GYRO_FAULT_NS`] declare it faulty
    /// (stuck, saturated, disconnected): heading then comes from the wheels, and the gyro is
    /// trusted again once its windows have agreed with the wheels for [`GYRO_RECOVER_NS`] over
    /// [`GYRO_RECOVER_TURN_RAD`] of turning.
    fn yaw_window_update(&mut self, now: Angles, gyro_present: bool) -> Result<Option<Outcome>> {
        let tuning = &self.config.tuning;
        let track = self.config.vehicle.track_m;
        let Some(anchor) = self.yaw_anchor else {
            self.yaw_anchor = gyro_present.then_some(now);
            return Ok(None);
        };
        if !gyro_present {
            self.yaw_anchor = None;
            return Ok(None);
        }
        let t_s = ns_to_s(now.stamp_ns.saturating_sub(anchor.stamp_ns));
        if t_s < tuning.yaw_window_s {
            return Ok(None);
        }
        self.yaw_anchor = Some(now);
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(None) };
        let x = *ekf.state();
        let (rr, rl) = Self::radii(&x);
        let (dl, dr) = (now.left_rad - anchor.left_rad, now.right_rad - anchor.right_rad);
        let dg = now.gyro_rad - anchor.gyro_rad;
        let wheel_yaw = (dr * rr - dl * rl) / track;
        let gyro_yaw = x[M::INV_GYRO_SCALE] * dg - x[M::GYRO_BIAS_OVER_SCALE] * t_s;
        let mut h = SMatrix::<f64, 1, N>::zeros();
        h[M::RADIUS_RIGHT] += dr / track;
        h[M::RADIUS_LEFT] -= dl / track;
        h[M::INV_GYRO_SCALE] = -dg;
        h[M::GYRO_BIAS_OVER_SCALE] = t_s;
        let r_mean = 0.5 * (rr + rl);
        let quantisation = 2.0 * sq(tuning.wheel_tick_rad) / 6.0 * sq(r_mean) / sq(track);
        let noise = Matrix1::new(sq(tuning.yaw_rate_sigma_radps * t_s) + quantisation);
        let innovation = Vector1::new(gyro_yaw - wheel_yaw);
        let health = &mut self.gyro_health;
        if health.faulty {
            let nis = ekf.nis(&innovation, &h, &noise)?;
            self.stats.last_yaw_nis = nis;
            if nis <= tuning.scalar_gate_nis {
                let since = *health.since_ns.get_or_insert(anchor.stamp_ns);
                health.turn_rad += wheel_yaw.abs();
                health.nis_sum += nis;
                health.windows += 1;
                // A healthy gyro's windows average a NIS of about 1; a stuck one that only
                // scrapes under the gate on straights does not.
                let mean_nis = health.nis_sum / f64::from(health.windows);
                if now.stamp_ns.saturating_sub(since) >= GYRO_RECOVER_NS
                    && health.turn_rad >= GYRO_RECOVER_TURN_RAD
                    && mean_nis <= GYRO_RECOVER_MEAN_NIS
                {
                    *health = GyroHealth::default();
                }
            } else {
                *health = GyroHealth { faulty: true, ..GyroHealth::default() };
            }
            return Ok(Some(Outcome::Gated { nis }));
        }
        let u = ekf.update(&innovation, &h, &noise, Some(tuning.scalar_gate_nis))?;
        self.stats.last_yaw_nis = u.nis;
        if u.accepted {
            self.stats.yaw_windows_used += 1;
            return Ok(Some(Outcome::Accepted { nis: u.nis }));
        }
        self.stats.yaw_windows_gated += 1;
        // Two gated windows close together, or one far off, declare the fault.
        let repeated = health.since_ns.is_some_and(|t| now.stamp_ns.saturating_sub(t) <= GYRO_FAULT_NS);
        health.since_ns = Some(now.stamp_ns);
        if repeated || u.nis > GYRO_FAULT_NIS {
            *health = GyroHealth { faulty: true, ..GyroHealth::default() };
            self.stats.gyro_faults += 1;
            // The gyro calibration may have been dragged before the fault showed: reopen it.
            ekf.reset_block(&[M::INV_GYRO_SCALE], sq(tuning.initial_inv_gyro_scale_sigma))?;
            ekf.reset_block(&[M::GYRO_BIAS_OVER_SCALE], sq(tuning.initial_gyro_bias_sigma_radps))?;
        }
        Ok(Some(Outcome::Gated { nis: u.nis }))
    }

    fn check_gnss_time(&self, stamp_ns: i64) -> Result<()> {
        match self.time_ns() {
            Some(t) if stamp_ns < t.saturating_sub(MAX_GNSS_LATENCY_NS) => {
                Err(Error::TimeWentBackwards { stamp_ns, filter_ns: t })
            }
            _ => Ok(()),
        }
    }

    /// Push a GNSS position fix (paper eq. 21, with the antenna lever arm of section 2.2).
    pub fn push_gnss_fix(&mut self, stamp_ns: i64, fix: &GnssFix) -> Result<Outcome> {
        let p = fix.position;
        if !(p.lat_deg.is_finite() && p.lon_deg.is_finite() && p.alt_m.is_finite()) {
            return Err(Error::NonFinite { field: "GNSS fix position" });
        }
        if !p.is_valid() {
            return Err(Error::OutOfRange { field: "GNSS fix latitude/longitude", value: p.lat_deg });
        }
        self.check_gnss_time(stamp_ns)?;
        if self.last_fix_ns.is_some_and(|t| stamp_ns <= t) {
            self.stats.gnss_duplicates += 1;
            return Ok(Outcome::Unused);
        }
        self.last_fix_ns = Some(stamp_ns);
        let tuning = &self.config.tuning;
        let sigma = |s: f64| if s.is_finite() && s > 0.0 { s } else { tuning.gnss_position_sigma_m };
        let variance = Vector2::new(sq(sigma(fix.sigma_east_m)), sq(sigma(fix.sigma_north_m)));
        let frame = *self.frame.get_or_insert_with(|| EnuFrame::new(p));
        let enu = frame.enu_from_geodetic(&p);
        let antenna_enu_m = Vector2::new(enu.x, enu.y);
        if self.ekf.is_none() {
            self.pending_fix = Some(PendingFix { stamp_ns, antenna_enu_m, variance_m2: variance });
            return Ok(Outcome::Waiting);
        }
        self.position_update(stamp_ns, antenna_enu_m, variance)
    }

    fn position_update(&mut self, stamp_ns: i64, z: Vector2<f64>, variance: Vector2<f64>) -> Result<Outcome> {
        let [lx, ly] = self.config.vehicle.antenna_m;
        let tuning = &self.config.tuning;
        let (speed, yaw_rate) = self.speed_and_yaw_rate();
        let tau = ns_to_s(stamp_ns.saturating_sub(self.time_ns().unwrap_or(stamp_ns)));
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(Outcome::Waiting) };
        let x = *ekf.state();
        // Predicted antenna position at the fix time: extrapolate by tau along the path.
        let yaw = x[YAW];
        let yaw_at = yaw + yaw_rate * tau;
        let (s, c) = (sin(yaw), cos(yaw));
        let (sa, ca) = (sin(yaw_at), cos(yaw_at));
        let predicted = Vector2::new(
            x[EAST] + speed * tau * c + lx * ca - ly * sa,
            x[NORTH] + speed * tau * s + lx * sa + ly * ca,
        );
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, EAST)] = 1.0;
        h[(1, NORTH)] = 1.0;
        h[(0, YAW)] = -speed * tau * s - lx * sa - ly * ca;
        h[(1, YAW)] = speed * tau * c + lx * ca - ly * sa;
        let noise = Matrix2::from_diagonal(&variance);
        let innovation = z - predicted;
        let mut u = ekf.update(&innovation, &h, &noise, Some(tuning.position_gate_nis))?;
        if !u.accepted {
            let since = *self.gated_since_ns.get_or_insert(stamp_ns);
            if ns_to_s(stamp_ns.saturating_sub(since)) >= tuning.reacquire_after_s {
                // GNSS has disagreed for too long: trust it again (paper: GNSS is the reference).
                ekf.reset_block(&[EAST, NORTH], innovation.norm_squared() + variance.max())?;
                u = ekf.update(&innovation, &h, &noise, None)?;
                self.stats.reacquisitions += 1;
            }
        }
        self.stats.last_position_nis = u.nis;
        if u.accepted {
            self.gated_since_ns = None;
            self.last_gnss_ns = Some(stamp_ns);
            self.stats.fixes_used += 1;
            Ok(Outcome::Accepted { nis: u.nis })
        } else {
            self.stats.fixes_gated += 1;
            Ok(Outcome::Gated { nis: u.nis })
        }
    }

    /// Push a GNSS velocity: course above [`Tuning::course_min_speed_mps`]; and once a window of
    /// [`Tuning::speed_window_s`] is complete, the mean GNSS speed over it (trapezoid) against the
    /// wheel travel over exactly that interval (eq. 21).
    pub fn push_gnss_velocity(&mut self, stamp_ns: i64, velocity: &GnssVelocity) -> Result<Outcome> {
        if !(velocity.east_mps.is_finite() && velocity.north_mps.is_finite()) {
            return Err(Error::NonFinite { field: "GNSS velocity" });
        }
        let speed_g = hypot(velocity.east_mps, velocity.north_mps);
        if speed_g > 150.0 {
            return Err(Error::OutOfRange { field: "GNSS speed (m/s)", value: speed_g });
        }
        self.check_gnss_time(stamp_ns)?;
        if self.last_velocity_ns.is_some_and(|t| stamp_ns <= t) {
            self.stats.gnss_duplicates += 1;
            return Ok(Outcome::Unused);
        }
        self.last_velocity_ns = Some(stamp_ns);
        let tuning = &self.config.tuning;
        let sigma_v = if velocity.sigma_mps.is_finite() && velocity.sigma_mps > 0.0 {
            velocity.sigma_mps
        } else {
            tuning.gnss_speed_sigma_mps
        };
        let course_g = atan2(velocity.north_mps, velocity.east_mps);
        // Extend the speed window; close it once it is long enough.
        let now = self.angles_at(stamp_ns);
        let mut closed = None;
        let mut window = self.speed_window.take();
        let extended = window.as_mut().is_some_and(|w| w.add(stamp_ns, speed_g, tuning.speed_window_max_s));
        self.speed_window = match (window, now) {
            (Some(w), Some(now)) if extended => {
                if ns_to_s(stamp_ns.saturating_sub(w.start.stamp_ns)) >= tuning.speed_window_s {
                    closed = Some(w);
                    Some(SpeedWindow::start(now, speed_g))
                } else {
                    Some(w)
                }
            }
            (_, now) => now.map(|at| SpeedWindow::start(at, speed_g)),
        };
        if self.ekf.is_none() {
            return self.try_initialise(stamp_ns, speed_g, course_g, sigma_v);
        }
        let mut outcome = Outcome::Unused;
        let mut merge = |o: Outcome| {
            outcome = match (outcome, o) {
                (Outcome::Accepted { nis: a }, Outcome::Accepted { nis: b }) => {
                    Outcome::Accepted { nis: a.max(b) }
                }
                (Outcome::Accepted { nis }, _) | (_, Outcome::Accepted { nis }) => Outcome::Accepted { nis },
                (_, o) => o,
            };
        };
        if speed_g >= tuning.course_min_speed_mps {
            merge(self.course_update(stamp_ns, course_g, speed_g, sigma_v)?);
        }
        if let (Some(w), Some(now)) = (closed, now) {
            merge(self.speed_update(&w, &now, sigma_v)?);
        }
        match outcome {
            Outcome::Accepted { .. } => {
                self.stats.velocities_used += 1;
                self.last_gnss_ns = Some(stamp_ns);
            }
            Outcome::Gated { .. } => self.stats.velocities_gated += 1,
            _ => {}
        }
        Ok(outcome)
    }

    fn course_update(&mut self, stamp_ns: i64, course_g: f64, speed_g: f64, sigma_v: f64) -> Result<Outcome> {
        let [lx, ly] = self.config.vehicle.antenna_m;
        let tuning = &self.config.tuning;
        let (speed, yaw_rate) = self.speed_and_yaw_rate();
        if speed <= 0.0 {
            return Ok(Outcome::Unused); // reversing or stopped: course is not the heading
        }
        let tau = ns_to_s(stamp_ns.saturating_sub(self.time_ns().unwrap_or(stamp_ns)));
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(Outcome::Waiting) };
        let x = *ekf.state();
        // Antenna course = yaw + atan2(r lx, V - r ly) (section 2.2), extrapolated by tau.
        let predicted = x[YAW] + yaw_rate * tau + atan2(yaw_rate * lx, speed - yaw_rate * ly);
        let mut h = SMatrix::<f64, 1, N>::zeros();
        h[YAW] = 1.0;
        let sigma_from_velocity = sigma_v / speed_g;
        let noise = Matrix1::new(sq(tuning.gnss_course_sigma_rad) + sq(sigma_from_velocity));
        let innovation = Vector1::new(wrap_angle(course_g - predicted));
        let mut u = ekf.update(&innovation, &h, &noise, Some(tuning.scalar_gate_nis))?;
        if u.accepted {
            self.course_gated_since_ns = None;
        } else {
            let since = *self.course_gated_since_ns.get_or_insert(stamp_ns);
            if ns_to_s(stamp_ns.saturating_sub(since)) >= tuning.reacquire_after_s {
                // GNSS course has disagreed for too long: trust it again.
                ekf.reset_block(&[YAW], sq(innovation[0]) + noise[(0, 0)])?;
                u = ekf.update(&innovation, &h, &noise, None)?;
                self.course_gated_since_ns = None;
                self.stats.reacquisitions += 1;
            }
        }
        self.stats.last_course_nis = u.nis;
        Ok(if u.accepted { Outcome::Accepted { nis: u.nis } } else { Outcome::Gated { nis: u.nis } })
    }

    fn speed_update(&mut self, window: &SpeedWindow, now: &Angles, sigma_v: f64) -> Result<Outcome> {
        let [lx, ly] = self.config.vehicle.antenna_m;
        let track = self.config.vehicle.track_m;
        let tuning = &self.config.tuning;
        let anchor = window.start;
        let t_s = ns_to_s(now.stamp_ns.saturating_sub(anchor.stamp_ns));
        if t_s <= 0.0 {
            return Ok(Outcome::Unused);
        }
        let gyro = self.gyro_fresh(now.stamp_ns);
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(Outcome::Waiting) };
        let x = *ekf.state();
        let (rr, rl) = Self::radii(&x);
        let (dl, dr) = (now.left_rad - anchor.left_rad, now.right_rad - anchor.right_rad);
        let z = window.gnss_distance_m / t_s; // mean GNSS speed over the window (trapezoid)
        let v = 0.5 * (dr * rr + dl * rl) / t_s; // mean rear-axle speed from the wheels
        if v.abs() < 0.2 && z < 0.2 {
            return Ok(Outcome::Unused);
        }
        let (r, dr_drr, dr_drl) = if gyro {
            let dg = now.gyro_rad - anchor.gyro_rad;
            ((x[M::INV_GYRO_SCALE] * dg - x[M::GYRO_BIAS_OVER_SCALE] * t_s) / t_s, 0.0, 0.0)
        } else {
            ((dr * rr - dl * rl) / (track * t_s), dr / (track * t_s), -dl / (track * t_s))
        };
        // Antenna speed |R(yaw) [V - r ly, r lx]| and its partials.
        let (along, across) = (v - r * ly, r * lx);
        let predicted = hypot(along, across).max(1e-6);
        let dh_dv = along / predicted;
        let dh_dr = (-along * ly + across * lx) / predicted;
        let mut h = SMatrix::<f64, 1, N>::zeros();
        h[M::RADIUS_RIGHT] += dh_dv * 0.5 * dr / t_s + dh_dr * dr_drr;
        h[M::RADIUS_LEFT] += dh_dv * 0.5 * dl / t_s + dh_dr * dr_drl;
        // Quantisation: each wheel's travel is off by up to a tick (variance tick^2 / 6 for the
        // difference of two uniform errors), both wheels averaged.
        let r_mean = 0.5 * (rr + rl);
        let quantisation = sq(tuning.wheel_tick_rad) / 6.0 * r_mean * r_mean / (2.0 * t_s * t_s);
        let noise = Matrix1::new(sigma_v * sigma_v * window.weight2_s2() / (t_s * t_s) + quantisation);
        let u = ekf.update(&Vector1::new(z - predicted), &h, &noise, Some(tuning.scalar_gate_nis))?;
        self.stats.last_speed_nis = u.nis;
        Ok(if u.accepted { Outcome::Accepted { nis: u.nis } } else { Outcome::Gated { nis: u.nis } })
    }

    fn try_initialise(
        &mut self,
        stamp_ns: i64,
        speed_g: f64,
        course_g: f64,
        sigma_v: f64,
    ) -> Result<Outcome> {
        let tuning = &self.config.tuning;
        let vehicle = self.config.vehicle;
        let Some(fix) = self.pending_fix else { return Ok(Outcome::Waiting) };
        let Some(wheel_ns) = self.time_ns() else { return Ok(Outcome::Waiting) };
        if speed_g < tuning.course_min_speed_mps
            || stamp_ns.saturating_sub(fix.stamp_ns).saturating_abs() > PENDING_FIX_NS
        {
            return Ok(Outcome::Waiting);
        }
        let [lx, ly] = vehicle.antenna_m;
        let yaw = course_g; // lever-arm course offset is unknown before the radii; small
        let (s, c) = (sin(yaw), cos(yaw));
        // Rear-axle centre at the last wheel sample.
        let back = ns_to_s(wheel_ns.saturating_sub(fix.stamp_ns)) * speed_g;
        let east = fix.antenna_enu_m.x - (lx * c - ly * s) + back * c;
        let north = fix.antenna_enu_m.y - (lx * s + ly * c) + back * s;
        let mut x = SVector::<f64, N>::zeros();
        x[EAST] = east;
        x[NORTH] = north;
        x[YAW] = wrap_angle(yaw);
        x[M::RADIUS_RIGHT] = vehicle.wheel_radius_m;
        x[M::RADIUS_LEFT] = vehicle.wheel_radius_m;
        let mut p = SMatrix::<f64, N, N>::zeros();
        let pos = sq(tuning.initial_position_sigma_m);
        p[(EAST, EAST)] = fix.variance_m2.x + pos;
        p[(NORTH, NORTH)] = fix.variance_m2.y + pos;
        p[(YAW, YAW)] =
            sq(tuning.initial_yaw_sigma_rad) + sq(tuning.gnss_course_sigma_rad) + sq(sigma_v / speed_g);
        p[(M::RADIUS_RIGHT, M::RADIUS_RIGHT)] = sq(tuning.initial_radius_sigma_m);
        p[(M::RADIUS_LEFT, M::RADIUS_LEFT)] = sq(tuning.initial_radius_sigma_m);
        if M::GYRO {
            x[M::INV_GYRO_SCALE] = 1.0;
            p[(M::INV_GYRO_SCALE, M::INV_GYRO_SCALE)] = sq(tuning.initial_inv_gyro_scale_sigma);
            p[(M::GYRO_BIAS_OVER_SCALE, M::GYRO_BIAS_OVER_SCALE)] = sq(tuning.initial_gyro_bias_sigma_radps);
        }
        self.ekf = Some(Ekf::new(x, p)?);
        self.pending_fix = None;
        self.last_gnss_ns = Some(stamp_ns);
        Ok(Outcome::Initialised)
    }

    /// The current estimate, once initialised.
    pub fn estimate(&self) -> Option<Estimate> {
        let ekf = self.ekf()?;
        let stamp_ns = self.time_ns()?;
        let x = *ekf.state();
        let (speed_mps, yaw_rate_radps) = self.speed_and_yaw_rate();
        let (radius_right_m, radius_left_m) = Self::radii(&x);
        let (gyro_scale, gyro_bias_radps) = if M::GYRO {
            let inv_a = x[M::INV_GYRO_SCALE];
            (Some(1.0 / inv_a), Some(x[M::GYRO_BIAS_OVER_SCALE] / inv_a))
        } else {
            (None, None)
        };
        Some(Estimate {
            stamp_ns,
            east_m: x[EAST],
            north_m: x[NORTH],
            yaw_rad: wrap_angle(x[YAW]),
            speed_mps,
            yaw_rate_radps,
            radius_left_m,
            radius_right_m,
            gyro_scale,
            gyro_bias_radps,
            gnss_used: self.last_gnss_ns.is_some_and(|t| stamp_ns.saturating_sub(t) <= GNSS_USED_NS),
            state_len: N,
            state_names: M::STATE_NAMES,
            state: pad(x.as_slice()),
            covariance_diagonal: pad(ekf.covariance().diagonal().as_slice()),
        })
    }

    /// Geodetic position of an estimate (the rear-axle centre), at the frame's origin height.
    pub fn geodetic(&self, estimate: &Estimate) -> Option<Geodetic> {
        Some(self.frame.as_ref()?.geodetic_from_east_north(estimate.east_m, estimate.north_m))
    }

    /// Where the antenna of an estimate is (ENU, m): what GNSS would measure.
    pub fn antenna_position(&self, estimate: &Estimate) -> (f64, f64) {
        let [lx, ly] = self.config.vehicle.antenna_m;
        let (s, c) = (sin(estimate.yaw_rad), cos(estimate.yaw_rad));
        (estimate.east_m + lx * c - ly * s, estimate.north_m + lx * s + ly * c)
    }
}
