//! The one run loop every adapter drives, sans IO: a filter chosen by name, a software GNSS
//! outage, ground truth interleaved by stamp, the paper's outage metrics, estimates decimated to
//! an output rate with their geodetic position, refusals counted, and one [`Summary`].
//!
//! The CLI (its threads and sinks), the Python module (its conversions) and the simulator's
//! studies all push through a [`Session`], so the same input gives the same numbers through
//! every face.

use libm::{atan2, hypot};

use crate::calibration::Calibration;
use crate::check::{Claims, ConfigCheck, Finding, Findings, Severity, WheelKind};
use crate::error::{Error, Result};
pub use crate::filter::GyroNoise;
use crate::filter::{Config, Estimate, Outcome, Stats};
use crate::geo::{EnuFrame, Geodetic};
use crate::measurement::{Measurement, Stamped};
use crate::metrics::{
    AccuracyTracker, AidedAccuracy, GnssOutage, OutageMetrics, OutageTracker, Pose, PoseError,
};
use crate::tyre::{RadiiSample, TyreConfig, TyreEvents, TyreMonitor};

/// `match` over the filters of an [`AnyFilter`], binding each as `$f`.
macro_rules! each {
    ($self:expr, $f:ident => $body:expr) => {
        match $self {
            AnyFilter::Wheelspeed($f) => $body,
            AnyFilter::Gyro($f) => $body,
            AnyFilter::WheelspeedEquivalent($f) => $body,
            AnyFilter::GyroEquivalent($f) => $body,
            AnyFilter::Fused($f) => $body,
            AnyFilter::WheelspeedF32($f) => $body,
            AnyFilter::GyroF32($f) => $body,
            AnyFilter::WheelspeedEquivalentF32($f) => $body,
            AnyFilter::GyroEquivalentF32($f) => $body,
            AnyFilter::FusedF32($f) => $body,
        }
    };
}

/// [`each!`] over the `f64` filters only (what the smoother records), `$other` for the `f32` ones.
#[cfg(feature = "alloc")]
macro_rules! each_f64 {
    ($self:expr, $f:ident => $body:expr, _ => $other:expr) => {
        match $self {
            AnyFilter::Wheelspeed($f) => $body,
            AnyFilter::Gyro($f) => $body,
            AnyFilter::WheelspeedEquivalent($f) => $body,
            AnyFilter::GyroEquivalent($f) => $body,
            AnyFilter::Fused($f) => $body,
            _ => $other,
        }
    };
}

mod filters;
pub use filters::{AnyFilter, FilterKind, STATE_CAPACITY, Scalar, StateSnapshot};

/// Where the outage metrics get their reference from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Reference {
    /// GNSS itself, as in the paper: the fixes and courses the outage removes from the filter.
    Gnss,
    /// Ground truth pushed with [`Session::push_truth`] (rear-axle centre).
    Truth,
}

/// Options of a session.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SessionOptions {
    /// GNSS removed in software inside this window (see [`GnssOutage::within_log`]).
    pub outage: Option<GnssOutage>,
    /// Minimum interval between returned estimates (ns); 0 returns one per wheel sample.
    pub output_period_ns: i64,
    /// Reference for the outage metrics.
    pub reference: Reference,
    /// Start from this calibration (a warm start) instead of the nominal values.
    pub warm_start: Option<Calibration>,
}

impl Default for SessionOptions {
    fn default() -> Self {
        Self { outage: None, output_period_ns: 100_000_000, reference: Reference::Gnss, warm_start: None }
    }
}

/// A ground-truth pose of the rear-axle centre.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Truth {
    /// Time (ns).
    pub stamp_ns: i64,
    /// Where the rear-axle centre was; a NaN height is taken as the ENU origin's.
    pub position: Geodetic,
    /// Yaw, counter-clockwise from east (rad); NaN when unknown.
    pub yaw_rad: f64,
}

/// An estimate ready for output.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Output {
    /// The estimate, its east and north in the output frame (the tangent plane at `origin`).
    pub estimate: Estimate,
    /// Its geodetic position (rear-axle centre, at the height of the latest fix): exact however
    /// far the car is from `origin`.
    pub position: Geodetic,
    /// The origin of the output frame: the configured origin or the first fix. (The filter keeps
    /// its own plane local and moves its origin with the car on long drives.)
    pub origin: Geodetic,
    /// NIS of the latest GNSS position update; `None` until there was one.
    pub nis: Option<f64>,
    /// The full state and its covariance diagonal.
    pub state: StateSnapshot,
}

/// What one push gave.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Step {
    /// The filter's outcome; `None` when the measurement was withheld (outage) or refused.
    pub outcome: Option<Outcome>,
    /// Why the filter refused the measurement (the state is unchanged).
    pub refused: Option<Error>,
    /// An estimate, when one was due at this wheel sample.
    pub output: Option<Output>,
    /// The error against the GNSS reference, when a fix inside the outage was seen.
    pub error: Option<PoseError>,
    /// Tyre events of this push (with [`Session::enable_tyre_monitor`]).
    pub tyre_events: TyreEvents,
}

/// What happened to the GNSS fixes a filter saw.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FixCounts {
    /// Applied.
    pub used: u64,
    /// Rejected by the gate.
    pub gated: u64,
    /// Withheld by the software outage.
    pub withheld: u64,
    /// Valid but unused (before initialisation, duplicate stamps, ...).
    pub ignored: u64,
    /// Refused by the filter as invalid.
    pub refused: u64,
}

/// Refused measurements of one kind: how many, and the first one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Refusals {
    /// How many were refused.
    pub count: u64,
    /// The first refused measurement's stamp (ns) and why.
    #[cfg_attr(feature = "serde", serde(with = "crate::snapshot::first_refusal"))]
    pub first: Option<(i64, Error)>,
}

/// The measurement kinds, in [`Measurement::rank`] order, as [`Summary::refused`] indexes them.
pub const MEASUREMENT_KINDS: [&str; 4] = ["wheels", "gyro", "gnss_fix", "gnss_velocity"];

/// What a session did, at any moment.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Summary {
    /// The filter.
    pub kind: FilterKind,
    /// Its counters.
    pub stats: Stats,
    /// GNSS fix bookkeeping.
    pub fixes: FixCounts,
    /// GNSS messages (fixes and velocities) withheld by the software outage.
    pub gnss_withheld: u64,
    /// Estimates returned.
    pub estimates: u64,
    /// Refused measurements, per kind ([`MEASUREMENT_KINDS`]).
    pub refused: [Refusals; 4],
    /// The outage window, when one was asked for.
    pub outage: Option<GnssOutage>,
    /// The outage table, once the outage has been seen.
    pub metrics: Option<OutageMetrics>,
    /// Accuracy against ground truth while GNSS was used (outside the outage; after it, from the
    /// first fix used again), with the truth as the reference ([`Reference::Truth`]) once a truth
    /// sample met an estimate.
    pub accuracy: Option<AidedAccuracy>,
    /// The estimate when the outage began.
    pub pre_outage: Option<Estimate>,
    /// The calibration when the outage began: what the outage is driven on.
    pub calibration_pre_outage: Option<Calibration>,
    /// The calibration when the outage ended, before the first measurement after it (None while
    /// it lasts, and when the drive ends inside it).
    pub calibration_post_outage: Option<Calibration>,
    /// The latest calibration: what the next drive of this vehicle starts from.
    pub calibration: Option<Calibration>,
    /// The latest estimate.
    pub last: Option<Estimate>,
    /// Path length of the returned estimates (m).
    pub distance_m: f64,
    /// Origin of the filter's ENU frame.
    pub origin: Option<Geodetic>,
    /// The gyro's white noise, estimated from its samples (when the log has a gyro).
    pub gyro_noise: Option<GyroNoise>,
    /// The GNSS velocity's latency against the wheels (s), once clear, and what the filter takes
    /// off velocity stamps.
    pub gnss_velocity_latency_s: (Option<f64>, f64),
    /// What the configuration check found ([`crate::check`]), in the order found.
    pub findings: Findings,
    /// The check's latest estimates of the configured quantities.
    pub check: crate::check::Latest,
}

impl Summary {
    /// Refused measurements of every kind.
    pub fn refused_total(&self) -> u64 {
        self.refused.iter().map(|r| r.count).sum()
    }
}

/// What the session counts itself of its [`Summary`]; the rest (the filter's statistics,
/// estimate, calibration, frame, noises and latency, the trackers' metrics, the check's
/// estimates and findings: the check keeps each it makes, in the order made, as the session
/// did) [`Session::summary`] reads where it lives, so that a session does not carry a second
/// copy of each (1,232 bytes).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Tally {
    kind: FilterKind,
    fixes: FixCounts,
    gnss_withheld: u64,
    estimates: u64,
    refused: [Refusals; 4],
    outage: Option<GnssOutage>,
    pre_outage: Option<Estimate>,
    calibration_pre_outage: Option<Calibration>,
    calibration_post_outage: Option<Calibration>,
    distance_m: f64,
}

/// A filter in its loop; see the module docs.
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Session {
    filter: AnyFilter,
    options: SessionOptions,
    tracker: Option<OutageTracker>,
    /// With truth as the reference: the errors outside the outage.
    accuracy: Option<AccuracyTracker>,
    /// A GNSS fix was used after the outage ended (GNSS is back in the estimate).
    reacquired: bool,
    next_output_ns: Option<i64>,
    last_course: Option<(i64, f64)>,
    last_output: Option<(f64, f64)>,
    /// The frame of the outputs' east and north: the filter's first (the configured origin or
    /// the first fix). The filter's own frame moves with the car on long drives.
    output_frame: Option<EnuFrame>,
    summary: Tally,
    /// The recorder of the forward pass, once smoothing is enabled.
    #[cfg(feature = "alloc")]
    #[cfg_attr(feature = "serde", serde(skip))]
    smoother: Option<crate::smoother::Smoother>,
    /// The tyre monitor and its feed, once enabled.
    tyres: Option<TyreWatch>,
    /// The configuration check.
    check: ConfigCheck,
}

/// A tyre monitor and what the session keeps to feed it.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct TyreWatch {
    monitor: TyreMonitor,
    last_feed_ns: Option<i64>,
    /// The filter's count of reopened calibrations, and its last speed NIS, at the last look.
    reopened: u64,
    speed_nis_bits: u64,
    /// A speed window was gated, or applied, since the last feed.
    speed_gated: bool,
    speed_used: bool,
}

impl Session {
    /// A session for a new filter of `kind`.
    pub fn new(kind: FilterKind, config: Config, options: SessionOptions) -> Result<Self> {
        Self::new_in(kind, Scalar::F64, config, options)
    }

    /// A session for a new filter of `kind` computing in `scalar`.
    pub fn new_in(kind: FilterKind, scalar: Scalar, config: Config, options: SessionOptions) -> Result<Self> {
        if options.output_period_ns < 0 {
            return Err(Error::InvalidConfig { field: "output period", reason: "must be non-negative" });
        }
        let filter = match &options.warm_start {
            Some(c) => AnyFilter::warm_start_in(kind, scalar, config, c)?,
            None => AnyFilter::new_in(kind, scalar, config)?,
        };
        let claims = Claims {
            wheel_radius_m: config.vehicle.wheel_radius_m,
            track_m: config.vehicle.track_m,
            antenna_m: config.vehicle.antenna_m,
            warm: options.warm_start,
        };
        Ok(Self {
            check: ConfigCheck::new(claims),
            filter,
            options,
            tracker: options.outage.map(OutageTracker::new),
            accuracy: (options.reference == Reference::Truth).then(|| AccuracyTracker::new(options.outage)),
            reacquired: false,
            next_output_ns: None,
            last_course: None,
            last_output: None,
            output_frame: None,
            #[cfg(feature = "alloc")]
            smoother: None,
            tyres: None,
            summary: Tally {
                kind,
                fixes: FixCounts::default(),
                gnss_withheld: 0,
                estimates: 0,
                refused: [Refusals::default(); 4],
                outage: options.outage,
                pre_outage: None,
                calibration_pre_outage: None,
                calibration_post_outage: None,
                distance_m: 0.0,
            },
        })
    }

    /// The filter.
    pub fn filter(&self) -> &AnyFilter {
        &self.filter
    }

    /// Makes the configuration check's deferred refits now (once nothing is left to judge they
    /// wait until read): a caller that snapshots often, as a service does every few seconds,
    /// settles first, so that each snapshot does not make the newest of them again. Changes no
    /// output.
    pub fn settle(&mut self) {
        self.check.settle();
    }

    /// Writes this session's snapshot into `buf` (see [`crate::snapshot`]; a buffer of
    /// [`crate::snapshot::CAPACITY`] bytes always suffices) and returns its length: its whole
    /// state, so that [`Session::restore`] continues it bit for bit. A session recording a
    /// smoother is refused (its tape is the whole drive).
    #[cfg(feature = "serde")]
    pub fn snapshot(&self, buf: &mut [u8]) -> Result<usize> {
        #[cfg(feature = "alloc")]
        if self.smoother.is_some() {
            return Err(Error::Snapshot { reason: "a session recording a smoother cannot be snapshotted" });
        }
        crate::snapshot::encode(
            self,
            true,
            self.filter.kind(),
            self.filter.scalar(),
            self.filter.config(),
            buf,
        )
    }

    /// The session a [`Session::snapshot`] was taken of, for the vehicle and configuration
    /// `config` (a snapshot of another vehicle or configuration, another format version or a
    /// damaged one is an [`Error::Snapshot`] naming which), in the scalar it was taken in.
    #[cfg(feature = "serde")]
    pub fn restore(bytes: &[u8], config: &Config) -> Result<Self> {
        let header = crate::snapshot::peek(bytes)?;
        let session: Self = crate::snapshot::decode(bytes, true, header.kind, header.scalar, config)?;
        // The body names its filter's kind and scalar too: they must be the header's (version 1
        // had no scalar byte: there the body's says it).
        let scalar_differs =
            header.version != crate::snapshot::VERSION_1 && session.filter.scalar() != header.scalar;
        if session.filter.kind() != header.kind || scalar_differs {
            return Err(Error::Snapshot { reason: "its header and its state disagree (damaged)" });
        }
        Ok(session)
    }

    /// [`Session::restore`] for a session computing in `scalar`: a snapshot taken in the other
    /// is refused ([`Error::Snapshot`] naming both scalars).
    #[cfg(feature = "serde")]
    pub fn restore_in(bytes: &[u8], scalar: Scalar, config: &Config) -> Result<Self> {
        let header = crate::snapshot::peek(bytes)?;
        if header.version != crate::snapshot::VERSION_1 {
            crate::snapshot::check_scalar(header.scalar, scalar)?;
        }
        let session = Self::restore(bytes, config)?;
        crate::snapshot::check_scalar(session.filter.scalar(), scalar)?;
        Ok(session)
    }

    /// The frame of the outputs' east and north, once there was an output.
    pub fn output_frame(&self) -> Option<&EnuFrame> {
        self.output_frame.as_ref()
    }

    /// The options.
    pub fn options(&self) -> &SessionOptions {
        &self.options
    }

    /// What the session did so far.
    pub fn summary(&self) -> Summary {
        let Tally {
            kind,
            fixes,
            gnss_withheld,
            estimates,
            refused,
            outage,
            pre_outage,
            calibration_pre_outage,
            calibration_post_outage,
            distance_m,
        } = self.summary;
        Summary {
            kind,
            stats: self.filter.stats(),
            fixes,
            gnss_withheld,
            estimates,
            refused,
            outage,
            metrics: self.tracker.as_ref().and_then(OutageTracker::metrics),
            accuracy: self.accuracy.as_ref().and_then(AccuracyTracker::accuracy),
            pre_outage,
            calibration_pre_outage,
            calibration_post_outage,
            calibration: self.filter.calibration(),
            last: self.filter.estimate(),
            distance_m,
            origin: self.filter.frame().map(EnuFrame::origin),
            gyro_noise: self.filter.gyro_noise(),
            gnss_velocity_latency_s: self.filter.gnss_velocity_latency_s(),
            findings: *self.check.findings(),
            check: self.check.latest(),
        }
    }

    /// Push a measurement. A refusal is counted and reported in the step (the filter is
    /// unchanged) and the run goes on with the next measurement.
    #[inline]
    pub fn push(&mut self, m: &Stamped<Measurement>) -> Step {
        let mut step = Step::default();
        self.push_into(m, &mut step);
        step
    }

    /// [`Session::push`], the step written into `step` (every field): a loop that reuses one
    /// step does not copy its ~600 bytes out at every measurement.
    #[inline]
    pub fn push_into(&mut self, m: &Stamped<Measurement>, step: &mut Step) {
        let is_fix = matches!(m.value, Measurement::GnssFix(_));
        let is_gnss = is_fix || matches!(m.value, Measurement::GnssVelocity(_) | Measurement::GnssSpeed(_));
        let in_outage = self.options.outage.is_some_and(|o| o.contains(m.stamp_ns));
        if let Some(o) = self.options.outage
            && m.stamp_ns >= o.end_ns
            && self.summary.calibration_post_outage.is_none()
            && self.summary.pre_outage.is_some()
        {
            self.summary.calibration_post_outage = self.filter.calibration();
        }
        step.outcome = None;
        step.refused = None;
        step.output = None;
        step.error = None;
        step.tyre_events.clear();
        if is_gnss && self.options.reference == Reference::Gnss {
            step.error = self.gnss_reference(m);
        }
        if is_gnss && in_outage {
            self.summary.gnss_withheld += 1;
            if is_fix {
                self.summary.fixes.withheld += 1;
            }
        } else {
            if let Measurement::Gyro { yaw_rate_radps } = m.value {
                // Every gyro sample, also one the filter refuses (see `check`).
                self.check.push_gyro(m.stamp_ns, yaw_rate_radps);
            }
            let pushed = self.filter.push(m);
            #[cfg(feature = "alloc")]
            if let Some(s) = self.smoother.as_mut() {
                each_f64!(&mut self.filter, f => s.observe(f, false), _ => {});
            }
            match pushed {
                Ok(outcome) => {
                    step.outcome = Some(outcome);
                    match m.value {
                        // The wheels only name the check's keys: not through `feed_check`'s frame
                        // at every sample.
                        Measurement::Wheels(w) => self.check.note_wheels(wheel_kind(&w)),
                        Measurement::Gyro { .. } => {}
                        _ => self.feed_check(m),
                    }
                    if is_fix {
                        let f = &mut self.summary.fixes;
                        match outcome {
                            Outcome::Accepted { .. } | Outcome::Initialised => {
                                f.used += 1;
                                self.reacquired |=
                                    self.options.outage.is_some_and(|o| m.stamp_ns >= o.end_ns);
                            }
                            Outcome::Gated { .. } => f.gated += 1,
                            _ => f.ignored += 1,
                        }
                    }
                    // (The output is built only when due: at the other wheel samples only the
                    // None written above touches the step's 330-byte field.)
                    if matches!(m.value, Measurement::Wheels(_)) && self.output_is_due(m.stamp_ns) {
                        step.output = self.output_due();
                        #[cfg(feature = "alloc")]
                        if let (Some(s), Some(o)) = (self.smoother.as_mut(), step.output.as_ref()) {
                            each_f64!(&mut self.filter, f => s.mark(f, o), _ => {});
                        }
                    }
                }
                Err(e) => {
                    let r = &mut self.summary.refused[usize::from(m.value.rank())];
                    r.count += 1;
                    r.first.get_or_insert((m.stamp_ns, e));
                    if is_fix {
                        self.summary.fixes.refused += 1;
                    }
                    step.refused = Some(e);
                }
            }
        }
        if self.tyres.is_some() {
            step.tyre_events = self.watch_tyres();
        }
        if self.summary.pre_outage.is_none() && self.options.outage.is_some_and(|o| m.stamp_ns >= o.start_ns)
        {
            self.summary.pre_outage = self.filter.estimate();
            self.summary.calibration_pre_outage = self.filter.calibration();
        }
    }

    /// The first finding of the configuration check that says the configuration cannot be
    /// this car's ([`Severity::Error`]): a run should stop here and say so.
    pub fn misconfigured(&self) -> Option<Finding> {
        self.check.findings().error()
    }

    /// The configuration check.
    pub fn config_check(&self) -> &ConfigCheck {
        &self.check
    }

    /// The configuration check's findings so far.
    pub fn findings(&self) -> &Findings {
        self.check.findings()
    }

    /// Hand the configuration check what it compares (see [`crate::check`]) and act on its
    /// findings: the filter follows the data where the configuration was implausible, and drops
    /// a warm start's calibration that disagrees with the data.
    fn feed_check(&mut self, m: &Stamped<Measurement>) {
        let found = match m.value {
            // The wheels name the check's keys in `push_into`, at every sample; the gyro feeds
            // nothing here.
            Measurement::Wheels(_) | Measurement::Gyro { .. } => return,
            Measurement::GnssVelocity(v) => {
                let speed = hypot(v.east_mps, v.north_mps);
                let min = self.filter.config().tuning.course_min_speed_mps;
                let course = (speed >= min).then(|| atan2(v.north_mps, v.east_mps));
                let angles = self.filter.wheel_angles_at(m.stamp_ns);
                let yaw_rate = self.filter.estimate().map_or(0.0, |e| e.yaw_rate_radps);
                self.check.push_velocity(m.stamp_ns, speed, course, angles, yaw_rate)
            }
            Measurement::GnssSpeed(v) => {
                let angles = self.filter.wheel_angles_at(m.stamp_ns);
                self.check.push_velocity(m.stamp_ns, v.speed_mps, None, angles, 0.0)
            }
            Measurement::GnssFix(f) => {
                let mut found = Findings::default();
                if let Some(x) = self.check.push_fix(m.stamp_ns, f.position.lat_deg, f.position.lon_deg) {
                    found = Findings::of(x);
                }
                found
            }
        };
        for f in found.iter() {
            // A refusal here (a non-finite state) leaves the filter as it was.
            let _ = match *f {
                Finding::SpeedScale { severity: Severity::Warning, scale, wheel_radius_m, .. } => {
                    self.filter.follow_mean_radius(scale * wheel_radius_m)
                }
                Finding::Track { severity: Severity::Warning, data_m, .. } => {
                    self.filter.follow_track(data_m)
                }
                Finding::GyroScale { severity: Severity::Warning, scale, .. } => {
                    self.filter.follow_gyro_scale(scale)
                }
                Finding::WarmStart { .. } => {
                    let dropped = self.filter.drop_calibration();
                    // The radii from the first stretch of driving, which the check has already.
                    let latest = self.check.latest();
                    let radius = self.filter.config().vehicle.wheel_radius_m;
                    match (dropped, latest.speed_scale, latest.differential) {
                        (Ok(()), Some((scale, _)), Some((difference, _))) => self.filter.restart_radii(
                            scale * radius,
                            difference,
                            self.filter.config().tuning.initial_radius_sigma_m,
                        ),
                        (r, ..) => r,
                    }
                }
                _ => Ok(()),
            };
        }
    }

    /// Watch the rear radii for tyre events from here on ([`crate::tyre`]); each [`Step`] then
    /// carries the events of its push, and a detected change reopens the filter's radii.
    pub fn enable_tyre_monitor(&mut self, config: TyreConfig) {
        let equivalent =
            matches!(self.filter.kind(), FilterKind::WheelspeedEquivalent | FilterKind::GyroEquivalent);
        let process = self.filter.config().tuning.process_radius_m_per_sqrt_s;
        self.tyres = Some(TyreWatch {
            monitor: TyreMonitor::new(config, process, equivalent),
            last_feed_ns: None,
            reopened: self.filter.stats().calibration_reopened,
            speed_nis_bits: self.filter.stats().last_speed_nis.to_bits(),
            speed_gated: false,
            speed_used: false,
        });
    }

    /// The tyre monitor, once enabled.
    pub fn tyre_monitor(&self) -> Option<&TyreMonitor> {
        self.tyres.as_ref().map(|t| &t.monitor)
    }

    /// Feed the tyre monitor every half second of filter time (see [`crate::tyre`]).
    fn watch_tyres(&mut self) -> TyreEvents {
        let Some(w) = self.tyres.as_mut() else { return TyreEvents::default() };
        let stats = self.filter.stats();
        let nis_bits = stats.last_speed_nis.to_bits();
        if nis_bits != w.speed_nis_bits {
            w.speed_nis_bits = nis_bits;
            let gated = stats.last_speed_nis > self.filter.config().tuning.scalar_gate_nis;
            w.speed_gated |= gated;
            w.speed_used |= !gated;
        }
        let Some(now_ns) = self
            .filter
            .estimate()
            .map(|e| e.stamp_ns)
            .filter(|&t| w.last_feed_ns.is_none_or(|l| t.saturating_sub(l) >= 500_000_000 || t < l))
        else {
            return TyreEvents::default();
        };
        let (Some(e), Some(c)) = (self.filter.estimate(), self.filter.calibration()) else {
            return TyreEvents::default();
        };
        let reopened = stats.calibration_reopened;
        let sample = RadiiSample {
            stamp_ns: now_ns,
            radii_m: [c.radius_right_m, c.radius_left_m],
            covariance_m2: c.radius_covariance_m2,
            gnss_used: e.gnss_used,
            speed_mps: e.speed_mps,
            wheel_stuck: self.filter.wheel_sensor_stuck(),
            reopened: reopened != w.reopened,
            speed_gated: core::mem::take(&mut w.speed_gated),
            speed_used: core::mem::take(&mut w.speed_used),
        };
        w.last_feed_ns = Some(now_ns);
        w.reopened = reopened;
        let update = w.monitor.push(&sample);
        if update.reopens() {
            // A refusal here (a non-finite covariance) leaves the filter as it was.
            let _ = self.filter.reopen_radii(update.reopen_m2);
        }
        update.events
    }

    /// Record from here on what [`Session::smooth`] needs (call it before the first push to smooth
    /// the whole log). Memory grows with the log: about 0.5-0.75 kB per GNSS epoch and per output
    /// (see [`crate::smoother`]).
    #[cfg(feature = "alloc")]
    pub fn enable_smoothing(&mut self) {
        if self.smoother.is_none() {
            self.smoother = Some(crate::smoother::Smoother::new(self.filter.kind().state_names().len()));
        }
    }

    /// The fixed-interval smoothed estimate at every output so far, beside the forward outputs
    /// (see [`crate::smoother::Smoothed`]); an error when smoothing was not enabled. Call it at
    /// the end of the log (pushing on afterwards is fine: the recording goes on).
    #[cfg(feature = "alloc")]
    pub fn smooth(&mut self) -> Result<crate::smoother::Smoothed> {
        let Some(s) = self.smoother.as_mut() else {
            return Err(Error::InvalidConfig { field: "smoothing", reason: "not enabled before the pushes" });
        };
        each_f64!(&mut self.filter, f => s.observe(f, true), _ => {});
        let vehicle = self.filter.config().vehicle.id;
        match self.filter {
            AnyFilter::Wheelspeed(_) => s.smooth::<6, crate::filter::Wheelspeed>(vehicle),
            AnyFilter::Fused(_) => s.smooth::<9, crate::filter::Fused>(vehicle),
            AnyFilter::Gyro(_) => s.smooth::<7, crate::filter::Gyro>(vehicle),
            AnyFilter::WheelspeedEquivalent(_) => s.smooth::<4, crate::filter::WheelspeedEquivalent>(vehicle),
            AnyFilter::GyroEquivalent(_) => s.smooth::<6, crate::filter::GyroEquivalent>(vehicle),
            _ => Err(Error::InvalidConfig { field: "smoothing", reason: "the smoother runs in f64 only" }),
        }
    }

    /// Push `m` ([`Session::push_into`] `step`), then every truth pose up to its stamp (truth
    /// after the measurement it is compared with); `on_error` gets each error against truth
    /// inside the outage.
    pub fn push_with_truth<I: Iterator<Item = Truth>>(
        &mut self,
        m: &Stamped<Measurement>,
        step: &mut Step,
        truth: &mut core::iter::Peekable<I>,
        mut on_error: impl FnMut(PoseError),
    ) {
        self.push_into(m, step);
        while let Some(t) = truth.next_if(|t| t.stamp_ns <= m.stamp_ns) {
            if let Some(e) = self.push_truth(&t) {
                on_error(e);
            }
        }
    }

    /// An output is due at this wheel sample (the decimation grid; a clock that jumped back
    /// restarts the grid here).
    #[inline]
    fn output_is_due(&mut self, stamp_ns: i64) -> bool {
        let period = self.options.output_period_ns;
        // A clock that jumped back (the filter re-anchors too) restarts the output grid.
        if self
            .next_output_ns
            .is_some_and(|t| stamp_ns < t.saturating_sub(period).saturating_sub(1_000_000_000))
        {
            self.next_output_ns = None;
        }
        self.next_output_ns.is_none_or(|t| stamp_ns >= t)
    }

    /// The decimated output at a wheel sample where one is due ([`Session::output_is_due`]).
    fn output_due(&mut self) -> Option<Output> {
        let period = self.options.output_period_ns;
        let (mut estimate, state) = self.filter.estimate_and_state()?;
        let filter_frame = *self.filter.frame()?;
        let frame = *self.output_frame.get_or_insert(filter_frame);
        let position = self.filter.geodetic(&estimate)?;
        if filter_frame != frame {
            let enu = frame.enu_from_geodetic(&position);
            (estimate.east_m, estimate.north_m) = (enu.x, enu.y);
        }
        // A fixed grid; after a gap, restart it at this sample.
        let mut next = self.next_output_ns.unwrap_or(estimate.stamp_ns).saturating_add(period);
        if next <= estimate.stamp_ns {
            next = estimate.stamp_ns.saturating_add(period);
        }
        self.next_output_ns = Some(if period > 0 { next } else { estimate.stamp_ns });
        self.summary.estimates += 1;
        let here = (estimate.east_m, estimate.north_m);
        if let Some((e, n)) = self.last_output {
            let step = hypot(here.0 - e, here.1 - n);
            if step.is_finite() {
                self.summary.distance_m += step;
            }
        }
        self.last_output = Some(here);
        let nis = self.filter.stats().last_position_nis;
        Some(Output {
            estimate,
            position,
            origin: frame.origin(),
            nis: nis.is_finite().then_some(nis),
            state,
        })
    }

    /// Hand the tracker the current estimate, in the reference's point (antenna for GNSS).
    fn track_estimate(&mut self) {
        let Some(estimate) = self.filter.estimate() else { return };
        if self.tracker.is_none() && self.accuracy.is_none() {
            return;
        }
        let (east_m, north_m) = match self.options.reference {
            Reference::Gnss => self.filter.antenna_position(&estimate),
            Reference::Truth => (estimate.east_m, estimate.north_m),
        };
        let pose = Pose { stamp_ns: estimate.stamp_ns, east_m, north_m, yaw_rad: estimate.yaw_rad };
        if let Some(tracker) = self.tracker.as_mut() {
            tracker.push_estimate(pose, estimate.speed_mps);
        }
        if let Some(accuracy) = self.accuracy.as_mut() {
            accuracy.push_estimate(pose, estimate.speed_mps);
        }
    }

    /// GNSS as the outage reference: fixes give the antenna position, velocities the course.
    fn gnss_reference(&mut self, m: &Stamped<Measurement>) -> Option<PoseError> {
        let min_speed = self.filter.config().tuning.course_min_speed_mps;
        match m.value {
            Measurement::GnssVelocity(v) => {
                if hypot(v.east_mps, v.north_mps) >= min_speed {
                    self.last_course = Some((m.stamp_ns, atan2(v.north_mps, v.east_mps)));
                }
                None
            }
            Measurement::GnssFix(f) => {
                if !self.options.outage.is_some_and(|o| o.contains(m.stamp_ns)) || !f.position.is_valid() {
                    return None;
                }
                self.track_estimate();
                let frame = self.filter.frame()?;
                let enu = frame.enu_from_geodetic(&f.position);
                let yaw_rad = match self.last_course {
                    Some((t, c)) if m.stamp_ns.saturating_sub(t).saturating_abs() <= 200_000_000 => c,
                    _ => f64::NAN,
                };
                self.tracker.as_mut()?.push_reference(Pose {
                    stamp_ns: m.stamp_ns,
                    east_m: enu.x,
                    north_m: enu.y,
                    yaw_rad,
                })
            }
            _ => None,
        }
    }

    /// Push a ground-truth pose of the rear-axle centre (used when the reference is
    /// [`Reference::Truth`]); returns the error when inside the outage. Outside it (after the
    /// outage, once a fix was used again), the error goes into the accuracy while GNSS is used
    /// ([`Summary::accuracy`]).
    pub fn push_truth(&mut self, truth: &Truth) -> Option<PoseError> {
        if self.options.reference != Reference::Truth
            || !truth.position.lat_deg.is_finite()
            || !truth.position.lon_deg.is_finite()
        {
            return None;
        }
        let inside = self.options.outage.is_some_and(|o| o.contains(truth.stamp_ns));
        self.track_estimate();
        let frame = self.filter.frame()?;
        let alt_m =
            if truth.position.alt_m.is_finite() { truth.position.alt_m } else { frame.origin().alt_m };
        let enu = frame.enu_from_geodetic(&Geodetic { alt_m, ..truth.position });
        let pose = Pose { stamp_ns: truth.stamp_ns, east_m: enu.x, north_m: enu.y, yaw_rad: truth.yaw_rad };
        if !inside {
            // After the outage, from the first fix used again: until then the estimate is
            // still the outage's.
            let back = self.reacquired || self.options.outage.is_none_or(|o| truth.stamp_ns < o.end_ns);
            if let Some(a) = self.accuracy.as_mut().filter(|_| back) {
                a.push_reference(pose);
            }
            return None;
        }
        self.tracker.as_mut()?.push_reference(pose)
    }
}

/// The kind of a wheel sample, for the configuration check's keys.
fn wheel_kind(w: &crate::measurement::WheelSample) -> WheelKind {
    match w {
        crate::measurement::WheelSample::Angles { .. } => WheelKind::Angles,
        crate::measurement::WheelSample::Rates { .. } => WheelKind::Rates,
        crate::measurement::WheelSample::Speeds { .. } => WheelKind::Speeds,
    }
}
