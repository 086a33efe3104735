//! The GNSS half of the filter: initialisation on the first fix and course, and the position,
//! course and speed updates (paper eq. 21, with the lever arm of section 2.2).

use libm::atan2;
use nalgebra::{SMatrix, SVector, Vector2};

#[cfg(feature = "latency-scan")]
use super::latency;
use super::model::variance;
use super::model::{EAST, GyroTurn, Heading as _, NORTH, WheelTurn, YAW};
use super::observation::{self, GnssCourse, GnssPosition, GnssSpeed, GnssTurn, Kind, Motion, Reacquire};
use super::transition::flush;
use super::window::{self, Angles, SpeedWindow};
use super::{Filter, Model, Outcome, ns_to_s, sq, wrap_angle};
use crate::ekf::Ekf;
use crate::error::{Error, Result};
use crate::geo::EnuFrame;
use crate::measurement::{self, GnssFix, GnssVelocity};
use crate::real::{self, Real};

/// GNSS older than the last wheel sample by more than this is refused.
const MAX_GNSS_LATENCY_NS: i64 = 1_000_000_000;
/// GNSS course is compared with the yaw only while the wheels say the car moves at least this
/// fast, forwards or backwards (m/s).
const MIN_COURSE_WHEEL_SPEED_MPS: f64 = 1.0;
/// A course this far from the predicted one (rad) points the other way...
const REVERSED_COURSE_RAD: f64 = 2.5;
/// ...and this many in a row, with unsigned wheels, mean the car changed direction...
const REVERSED_COURSES: u32 = 3;
/// ...when they come within this distance of a standstill (m).
const DIRECTION_CHANGE_WITHIN_M: f64 = 30.0;
/// Cars back up briefly: of the stretches of driving before and after a change of direction of
/// unsigned wheels, the one before is taken to be the one driven backwards when it was shorter
/// than this (m), else the one after.
#[cfg(feature = "reverse-undo")]
const BACKED_UP_AT_MOST_M: f64 = 50.0;
/// A change of the applied GNSS latency by more than this (s) reopens the radii's scale.
#[cfg(feature = "latency-scan")]
const LATENCY_REOPENS_S: f64 = 0.03;
/// The GNSS velocity's timing uncertainty (s) in the course: the latency the scan leaves
/// unapplied ([`super::UNAPPLIED_LATENCY_S`]; without the scan, none is applied).
const COURSE_TIMING_S: f64 = super::UNAPPLIED_LATENCY_S;
/// No car turns harder than this: speed times the wheels' yaw rate beyond the GNSS course's rate
/// (m/s^2). Beyond it the radii's difference has the wheels turn the car round between courses.
const MAX_TURN_MISMATCH_MPS2: f64 = 15.0;
/// With speeds but no courses, two fixes this far apart (m) give the first course.
const FIX_BASELINE_M: f64 = 5.0;
/// A pending first fix older than this cannot initialise the filter.
const PENDING_FIX_NS: i64 = 2_000_000_000;

/// The latest GNSS speed sample, fed to the speed window at the next epoch (one epoch late, so
/// that wheel rates centred on it exist).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(super) struct PendingSpeed<S = f64> {
    angles: Angles<S>,
    speed_mps: S,
}

impl<S: Real> PendingSpeed<S> {
    /// Its angles less `by` (a rebase of the filter's angles).
    pub(super) fn shift(&mut self, by: [S; 3]) {
        self.angles.shift(by);
    }
}

/// A complete speed window, with its end.
struct ClosedWindow<S> {
    window: SpeedWindow<S>,
    end: Angles<S>,
}

/// The GNSS course's rate, over a baseline of at least [`COURSE_RATE_BASELINE_NS`]: consecutive
/// courses 50 ms apart differ by their noise (0.1-0.4 rad/s at 20 Hz), and their rate would
/// correlate with the next course's innovation. In the filter's scalar `S`.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(super) struct CourseRate<S: Real = f64> {
    /// The course the rate is taken from: stamp (ns) and course (rad).
    base: super::MaybeAt<S>,
    /// The latest course's stamp (ns).
    latest_ns: i64,
    /// The latest rate (rad/s) and its stamp (ns).
    pub rate: super::MaybeAt<S>,
}

impl<S: Real> Default for CourseRate<S> {
    fn default() -> Self {
        Self { base: super::MaybeAt::default(), latest_ns: 0, rate: super::MaybeAt::default() }
    }
}

/// Courses at least this far apart give [`CourseRate`] (ns).
const COURSE_RATE_BASELINE_NS: i64 = 1_000_000_000;
/// A gap between courses longer than this starts [`CourseRate`] again (ns).
const COURSE_RATE_MAX_GAP_NS: i64 = 1_500_000_000;

impl<S: Real> CourseRate<S> {
    fn push(&mut self, stamp_ns: i64, course_rad: S) {
        let gap = stamp_ns.saturating_sub(self.latest_ns);
        self.latest_ns = stamp_ns;
        match self.base.get() {
            Some((t, c)) if gap > 0 && gap <= COURSE_RATE_MAX_GAP_NS => {
                let span = stamp_ns.saturating_sub(t);
                if span >= COURSE_RATE_BASELINE_NS {
                    self.rate =
                        super::MaybeAt::some(stamp_ns, wrap_angle(course_rad - c) / S::seconds_of_ns(span));
                    self.base = super::MaybeAt::some(stamp_ns, course_rad);
                }
            }
            _ => {
                *self = Self {
                    base: super::MaybeAt::some(stamp_ns, course_rad),
                    latest_ns: stamp_ns,
                    rate: super::MaybeAt::default(),
                };
            }
        }
    }
}

/// A fix kept for the initialisation: its antenna ENU position and variances in the filter's
/// scalar (in f32 they are `f32` values already: the ENU in `S`, the variances squared in `S`;
/// so kept exactly, in 24 B instead of 40).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(super) struct PendingFix<S: Real = f64> {
    stamp_ns: i64,
    antenna_enu_m: Vector2<S>,
    variance_m2: Vector2<S>,
}

/// `s` is finite and above zero: by its bits (the positive finite doubles are the patterns 1 to
/// `0x7fef_ffff_ffff_ffff`), the same test as `s.is_finite() && s > 0.0` without software `f64`
/// comparisons.
fn positive_finite(s: f64) -> bool {
    (1..f64::INFINITY.to_bits()).contains(&s.to_bits())
}

impl<const N: usize, M: Model, S: Real, C: super::ConfigStore> Filter<N, M, S, C> {
    fn check_gnss_time(&self, stamp_ns: i64) -> Result<()> {
        match self.time_ns() {
            Some(t) if stamp_ns < t.saturating_sub(MAX_GNSS_LATENCY_NS) => {
                Err(Error::TimeWentBackwards { stamp_ns, filter_ns: t })
            }
            _ => Ok(()),
        }
    }

    /// GNSS time minus filter time (s): how far the GNSS models extrapolate.
    /// (In f32 in `S`: the models take it in `S`, and it is well within `i32` nanoseconds.)
    fn tau_in(&self, stamp_ns: i64) -> S {
        S::seconds_of_ns(stamp_ns.saturating_sub(self.time_ns().unwrap_or(stamp_ns)))
    }

    /// Push a GNSS position fix (paper eq. 21, with the antenna lever arm of section 2.2).
    pub fn push_gnss_fix(&mut self, stamp_ns: i64, fix: &GnssFix) -> Result<Outcome> {
        let mut p = fix.position;
        // A NaN altitude is legal ("no altitude"): the horizontal models do not need it.
        if !(p.lat_deg.is_finite() && p.lon_deg.is_finite()) || p.alt_m.is_infinite() {
            return Err(Error::NonFinite { field: "GNSS fix position" });
        }
        if p.lat_deg == 0.0 && p.lon_deg == 0.0 {
            return Err(Error::NullIsland);
        }
        if p.alt_m.is_nan() {
            p.alt_m = self.frame.map_or(0.0, |f| f.origin().alt_m);
        }
        if !p.is_valid() {
            return Err(Error::OutOfRange { field: "GNSS fix latitude/longitude", value: p.lat_deg });
        }
        self.check_gnss_time(stamp_ns)?;
        // (Accepted: the state at the latest wheel sample, the summed wheel steps propagated.)
        self.flush_wheels()?;
        if self.last_fix_ns.is_some_and(|t| stamp_ns <= t) {
            self.stats.gnss_duplicates += 1;
            return Ok(Outcome::Unused);
        }
        self.last_fix_ns = super::MaybeNs::some(stamp_ns);
        let tuning = &self.config.get().tuning;
        // The fix's position and variance in `S`, where the observation takes them (in f32 not
        // through f64; in f64 the same values).
        let sigma = |s: f64| if positive_finite(s) { s } else { tuning.gnss_position_sigma_m };
        let variance_m2 =
            Vector2::new(variance::<S>(sigma(fix.sigma_east_m)), variance::<S>(sigma(fix.sigma_north_m)));
        // The fix in the frame, again in the new one when the frame moves to it.
        let mut enu = self.frame.get_or_insert_with(|| EnuFrame::new_in::<S>(p)).enu_in::<S>(&p);
        if self.reanchor_near(&p, enu.z.to_f64())? {
            enu = self.frame.unwrap_or_else(|| EnuFrame::new_in::<S>(p)).enu_in::<S>(&p);
        }
        self.up_m = enu.z.to_f64();
        let antenna_enu_m = Vector2::new(enu.x, enu.y);
        if self.ekf.is_none() {
            let fix = PendingFix { stamp_ns, antenna_enu_m, variance_m2 };
            self.ekf.set_pending_fix(Some(fix));
            return self.initialise_from_fixes(fix);
        }
        let observation = GnssPosition {
            antenna_enu_m,
            variance_m2,
            tau_s: self.tau_in(stamp_ns),
            motion: self.motion(),
            lever_arm_m: self.config.get().vehicle.antenna_m.map(S::of),
            model: self.model,
        };
        let gate = Some(self.config.get().tuning.position_gate_nis);
        let after_s = self.config.get().tuning.reacquire_after_s;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(Outcome::Waiting) };
        let reacquire =
            Reacquire { gated_since_ns: &mut self.gated_since_ns, stamp_ns, after_s, reset: &[EAST, NORTH] };
        let u = observation::apply_in(
            ekf,
            &observation,
            gate.map(S::of),
            Some(reacquire),
            Kind::Position,
            &mut self.stats,
        )?;
        let nis = u.nis.to_f64();
        if u.accepted {
            self.last_gnss_ns = super::MaybeNs::some(stamp_ns);
            Ok(Outcome::Accepted { nis })
        } else {
            Ok(Outcome::Gated { nis })
        }
    }

    /// Push a GNSS velocity: course above [`Tuning::course_min_speed_mps`](super::Tuning); and
    /// once a window of [`Tuning::speed_window_s`](super::Tuning) is complete, the mean GNSS speed
    /// over it (trapezoid) against the wheel travel over exactly that interval (eq. 21).
    pub fn push_gnss_velocity(&mut self, stamp_ns: i64, velocity: &GnssVelocity) -> Result<Outcome> {
        if !(velocity.east_mps.is_finite() && velocity.north_mps.is_finite()) {
            return Err(Error::NonFinite { field: "GNSS velocity" });
        }
        let (speed, course) = if S::SINGLE {
            // In S (f32's hypot computes in f64): a speed under 150 m/s cannot overflow.
            let (east, north) = (S::of(velocity.east_mps), S::of(velocity.north_mps));
            (real::sqrt(east * east + north * north), real::atan2(north, east))
        } else {
            let (east, north) = (velocity.east_mps, velocity.north_mps);
            (S::of(libm::hypot(east, north)), S::of(atan2(north, east)))
        };
        self.push_speed(stamp_ns, speed, Some(course), velocity.sigma_mps)
    }

    /// Push a GNSS speed without a course (a body-frame velocity's magnitude): the speed window
    /// as for a velocity, no course update. With only such speeds, the filter initialises on the
    /// course between two fixes.
    pub fn push_gnss_speed(&mut self, stamp_ns: i64, speed: &measurement::GnssSpeed) -> Result<Outcome> {
        if !speed.speed_mps.is_finite() {
            return Err(Error::NonFinite { field: "GNSS speed" });
        }
        if speed.speed_mps < 0.0 {
            return Err(Error::OutOfRange { field: "GNSS speed (m/s)", value: speed.speed_mps });
        }
        self.speeds_without_course = true;
        self.stats.speeds_without_course += 1;
        self.push_speed(stamp_ns, S::of(speed.speed_mps), None, speed.sigma_mps)
    }

    fn push_speed(&mut self, stamp_ns: i64, speed: S, course: Option<S>, sigma_mps: f64) -> Result<Outcome> {
        // The speed and course in `S` (the checks, the window, the course update: in f64 the
        // same comparisons and operations).
        if speed > S::of(150.0) {
            return Err(Error::OutOfRange { field: "GNSS speed (m/s)", value: speed.to_f64() });
        }
        self.check_gnss_time(stamp_ns)?;
        // (Accepted: the state at the latest wheel sample, the summed wheel steps propagated.)
        self.flush_wheels()?;
        if self.last_velocity_ns.is_some_and(|t| stamp_ns <= t) {
            self.stats.gnss_duplicates += 1;
            return Ok(Outcome::Unused);
        }
        self.last_velocity_ns = super::MaybeNs::some(stamp_ns);
        let tuning = self.config.get().tuning;
        let sigma_v = if positive_finite(sigma_mps) { sigma_mps } else { tuning.gnss_speed_sigma_mps };
        // The velocity was measured its latency before its stamp (see `latency`).
        #[cfg(feature = "latency-scan")]
        let stamp_ns = {
            let latency_s = self.latency.applied_s(self.latency_applied_s);
            if (latency_s - self.latency_applied_s).abs() > LATENCY_REOPENS_S {
                // The radii were learnt from speeds taken at the wrong time: let them move again.
                self.latency_applied_s = latency_s;
                self.reopen_radius_scale()?;
            }
            stamp_ns.saturating_sub((latency_s * 1e9) as i64)
        };
        let course = course.filter(|_| speed >= S::of(tuning.course_min_speed_mps));
        match course {
            Some(c) => self.course_rate.push(stamp_ns, c),
            None => self.course_rate = CourseRate::default(),
        }
        // The window's rates, once for the epoch: the speed window's angles and the course's
        // motion read the same history (no wheel sample comes between them).
        let rates = self.window.rates_in::<S>();
        let closed = self.extend_speed_window(stamp_ns, speed, rates);
        if self.ekf.is_none() {
            return match course {
                Some(course) => self.try_initialise(stamp_ns, speed, course, sigma_v),
                None => Ok(Outcome::Waiting),
            };
        }
        let mut outcome = Outcome::Unused;
        if let Some(course) = course {
            outcome = outcome.merge(self.course_update(stamp_ns, course, speed, sigma_v, rates)?);
        }
        if let Some(closed) = closed {
            outcome = outcome.merge(self.speed_update(&closed, sigma_v)?);
        }
        match outcome {
            Outcome::Accepted { .. } => {
                self.stats.velocities_used += 1;
                self.last_gnss_ns = super::MaybeNs::some(stamp_ns);
            }
            Outcome::Gated { .. } => self.stats.velocities_gated += 1,
            _ => {}
        }
        Ok(outcome)
    }

    /// The course's error from timing in a turn (rad^2), the same at every epoch of a steady
    /// turn, for a course predicted from the wheels (a gyro-driven model's yaw rate is the
    /// gyro's latest): the velocity may be up to [`COURSE_TIMING_S`] late, which reads the
    /// course `yaw rate x timing` behind; and the lever arm's course offset
    /// `atan2(r lx, v - r ly)` is taken from wheel rates over the last [`window::SPAN_NS`],
    /// half that old, so while the offset changes (turning in and out: the GNSS course's rate
    /// apart from the yaw rate) the prediction is that change times the rates' age behind.
    fn course_timing_variance(&self, motion: &Motion<S>, yaw_rate: S) -> S {
        if M::Heading::LEN > 0 && motion.gyro_radps.is_some() {
            return S::zero();
        }
        let [lx, ly] = self.config.get().vehicle.antenna_m;
        let offset_rate = if lx == 0.0 && ly == 0.0 {
            S::zero()
        } else {
            self.turn_radps().map_or(S::zero(), |c| c - yaw_rate)
        };
        let rates_age_s = 0.5 * ns_to_s(window::SPAN_NS);
        let (a, b) = (yaw_rate * S::of(COURSE_TIMING_S), offset_rate * S::of(COURSE_TIMING_S + rates_age_s));
        a * a + b * b
    }

    /// The wheels' yaw rate against the GNSS course's rate, when wheels drive heading: a
    /// radii's difference far off (a spare tyre, ~50 mm, at highway speed) has the wheels turn
    /// the car by about a turn between two 1 Hz courses, and the course's wrapped innovation
    /// cannot tell that from no turn at all: the filter can settle on a difference that spins
    /// the yaw a whole turn per course. A car cannot turn that hard
    /// ([`MAX_TURN_MISMATCH_MPS2`]): reopen the radii's difference, take the course's rate as a
    /// measurement of the wheels' yaw rate (linear in the radii: no gate, no ambiguity) and
    /// reopen the yaw, which the next course gives. `Some` when it did, in place of the course.
    fn untangle_spin(
        &mut self,
        motion: &Motion<S>,
        speed: S,
        yaw_rate: S,
        course_variance: S,
    ) -> Result<Option<Outcome>> {
        use super::model::Radii as _;
        let gyro_heading = M::Heading::LEN > 0 && motion.gyro_radps.is_some();
        if !M::Radii::INDIVIDUAL || gyro_heading || self.wheel_health.any_stuck() {
            return Ok(None);
        }
        let Some(turn) = self.turn_radps() else { return Ok(None) };
        if (speed * (yaw_rate - turn)).abs() <= S::of(MAX_TURN_MISMATCH_MPS2) {
            return Ok(None);
        }
        let reopened = 2.0 * sq(self.config.get().tuning.initial_radius_sigma_m);
        // The rate is the difference of two courses at least a second apart.
        let observation = GnssTurn {
            rate_radps: turn,
            variance: S::of(2.0) * course_variance,
            motion: *motion,
            model: self.model,
        };
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(Some(Outcome::Waiting)) };
        // (In S: in f32 not in software f64; in f64 the same values.)
        let x = ekf.state();
        let direction = (M::Radii::right(x) - M::Radii::left(x)).inflation_direction_in();
        ekf.inflate(&direction, S::of(reopened))?;
        let u = observation::apply_in(ekf, &observation, None, None, Kind::Course, &mut self.stats)?;
        ekf.reset_block(&[YAW], S::of(sq(core::f64::consts::PI)))?;
        self.stats.reacquisitions += 1;
        Ok(Some(Outcome::Accepted { nis: u.nis.to_f64() }))
    }

    fn course_update(
        &mut self,
        stamp_ns: i64,
        course_g: S,
        speed_g: S,
        sigma_v: f64,
        rates: Option<window::Rates<S>>,
    ) -> Result<Outcome> {
        let tuning = &self.config.get().tuning;
        // One motion for the course's speed, yaw rate, timing variance and model (`rates`: the
        // window's, as `Self::motion` takes them).
        let motion = self.motion_at(rates);
        let (speed, yaw_rate) = self.speed_and_yaw_rate(&motion);
        if speed.abs() < S::of(MIN_COURSE_WHEEL_SPEED_MPS) {
            // Stopped or about to: which way the car points is not in its course. (Backing up,
            // the model's course is the yaw turned by pi: atan2 of a backward velocity.)
            return Ok(Outcome::Unused);
        }
        // The velocity's share of the course's variance, in `S` (in f32 not in software f64).
        let share = S::of(sigma_v) / speed_g;
        let course_variance = if S::SINGLE {
            let sigma = S::of(tuning.gnss_course_sigma_rad);
            sigma * sigma + share * share
        } else {
            S::of(sq(tuning.gnss_course_sigma_rad)) + share * share
        };
        if let Some(outcome) = self.untangle_spin(&motion, speed, yaw_rate, course_variance)? {
            return Ok(outcome);
        }
        let tuning = &self.config.get().tuning;
        // (In `S` once, for the innovation and the update.)
        let observation = GnssCourse {
            course_rad: course_g,
            variance_rad2: course_variance + self.course_timing_variance(&motion, yaw_rate),
            tau_s: self.tau_in(stamp_ns),
            motion,
            lever_arm_m: self.config.get().vehicle.antenna_m.map(S::of),
            model: self.model,
        };
        let gate = Some(tuning.scalar_gate_nis);
        let after_s = tuning.reacquire_after_s;
        let signed = self.wheel_health.signed;
        let level = self.wheel_level_variance();
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(Outcome::Waiting) };
        // Unsigned wheels (ABS tick counts, CAN speeds) cannot tell forward from backward: a
        // course that keeps pointing opposite the predicted one says the car changed direction.
        // Take it that it now drives forward (cars back up briefly): turn the yaw round.
        // (The innovation's value only, in `S`: in f32 not the model's gradient in software f64.)
        let innovation_rad = observation::linearise(ekf.state(), &observation).0[0];
        // A car changes direction only from a standstill.
        let just_started = self.travel_since_standing_m < S::of(DIRECTION_CHANGE_WITHIN_M);
        if !signed
            && just_started
            && innovation_rad.abs() > S::of(REVERSED_COURSE_RAD)
            && speed_g >= S::of(tuning.course_min_speed_mps)
        {
            self.reversed_courses += 1;
            if self.reversed_courses >= REVERSED_COURSES {
                // (In `S`: in f64 the same operations.)
                let mut x = *ekf.state();
                x[YAW] = wrap_angle(x[YAW] + S::of(core::f64::consts::PI));
                ekf.set_state(&x)?;
                // Since it last stood, the car went the other way than the filter took it.
                let p = ekf.covariance();
                let back = S::of(2.0) * self.travel_since_standing_m;
                let opened = p[(EAST, EAST)].max(p[(NORTH, NORTH)]) + back * back;
                ekf.reset_block(&[EAST, NORTH], opened)?;
                // Driven backwards with the yaw turned round, the wheels' yaw rate (and the lever
                // arm) had the wrong sign: forget the calibration learnt over that stretch.
                #[cfg(feature = "reverse-undo")]
                {
                    let backwards = match &self.segments {
                        [_, Some(before)] if before.travel_m < BACKED_UP_AT_MOST_M => Some(before),
                        [now, _] => now.as_ref(),
                    };
                    if let Some(s) = backwards {
                        ekf.restore_tail(&s.start, super::model::RADII);
                    }
                }
                if let Some(i) = M::WHEEL_OFFSET {
                    // The wheels' heading turned the wrong way too: start it again from here.
                    Self::restart_wheel_heading(ekf, i, level)?;
                    self.stats.wheel_heading_restarts += 1;
                    self.wheel_noise.break_chain();
                }
                self.reversed_courses = 0;
                self.stats.direction_changes += 1;
            }
        } else {
            self.reversed_courses = 0;
        }
        let reacquire =
            Reacquire { gated_since_ns: &mut self.course_gated_since_ns, stamp_ns, after_s, reset: &[YAW] };
        let u = observation::apply_in(
            ekf,
            &observation,
            gate.map(S::of),
            Some(reacquire),
            Kind::Course,
            &mut self.stats,
        )?;
        if innovation_rad.abs() <= S::of(REVERSED_COURSE_RAD) {
            // (A course pointing the other way is a change of direction, not a radius.)
            self.watch_step(Kind::Course, Some(u.nis), stamp_ns)?;
        }
        self.heading_noise.observe(u.nis);
        self.stats.heading_noise_scale = self.heading_noise.scale();
        let nis = u.nis.to_f64();
        Ok(if u.accepted { Outcome::Accepted { nis } } else { Outcome::Gated { nis } })
    }

    /// Feed the speed window one epoch late: the previous epoch's sample, with the lever arm's
    /// excess of antenna speed over along-track speed taken from wheel (or gyro) rates centred on
    /// it. Returns the window and its end when it is complete.
    fn extend_speed_window(
        &mut self,
        stamp_ns: i64,
        speed_mps: S,
        rates: Option<window::Rates<S>>,
    ) -> Option<ClosedWindow<S>> {
        let now = self.angles_at_with(stamp_ns, rates)?;
        let previous = self.pending_speed.replace(PendingSpeed { angles: now, speed_mps });
        let p = previous.filter(|p| p.angles.stamp_ns < stamp_ns)?;
        // Rates over [p - gap, now] are centred on p.
        let span_ns = 2 * stamp_ns.saturating_sub(p.angles.stamp_ns);
        #[cfg(feature = "latency-scan")]
        self.scan_latency(&p, span_ns.min(400_000_000));
        let excess_mps = self.lever_arm_excess(span_ns.min(400_000_000));
        let tuning = &self.config.get().tuning;
        let mut window = self.speed_window.take();
        let extended = window
            .as_mut()
            .is_some_and(|w| w.add(p.angles.stamp_ns, p.speed_mps, excess_mps, tuning.speed_window_max_s));
        let start = SpeedWindow::start(p.angles, p.speed_mps, excess_mps);
        let mut closed = None;
        self.speed_window = Some(match window {
            Some(w) if extended => {
                // (In `S`: in f64 the same operations.)
                let span_s = S::seconds_of_ns(p.angles.stamp_ns.saturating_sub(w.start.stamp_ns));
                if span_s < S::of(tuning.speed_window_s) {
                    w
                } else {
                    closed = Some(ClosedWindow { window: w, end: p.angles });
                    start
                }
            }
            _ => start,
        });
        closed
    }

    /// Compare the GNSS speed of epoch `p` with the wheels' speed at the nominal radius up to half
    /// a second earlier (see `latency`): mean speeds over 0.2 s around each candidate time,
    /// from the wheel history.
    ///
    /// The means are taken only over wheel history that exists: the window around lag 0 reaches
    /// past `p` by its half-width, and when the next GNSS epoch comes sooner than that (20 Hz:
    /// 50 ms later) the wheels have not got there yet. The half-width is then cut to what the
    /// history covers, at every lag alike. (Extrapolating the last wheel step's rate over the
    /// gap instead read the speeds near lag 0 with the noise of a tick per millisecond, or as a
    /// standstill, and the scan learnt a spurious 40-70 ms latency from the clean lags beyond.)
    #[cfg(feature = "latency-scan")]
    fn scan_latency(&mut self, p: &PendingSpeed<S>, span_ns: i64) {
        // Mean speeds over up to 0.2 s (2 HALF grid steps) around each candidate time, from one
        // sweep of summed angles on a 10 ms grid from up to 0.1 s after the epoch back.
        const HALF: usize = 10;
        const GRID: usize = latency::LAGS + 2 * HALF;
        // On the velocity's own stamp: `p` is on the stamp less the latency applied (as the
        // filter takes it), and the scan must see the whole latency, not what is left of it
        // (else, once applied, it learns ~0 and the applied latency decays). When the applied
        // latency has just changed, `p` was moved by the previous one: one epoch off.
        let stamp_ns = p.angles.stamp_ns.saturating_add((self.latency_applied_s * 1e9) as i64);
        let Some(latest_ns) = self.window.latest_ns() else { return };
        let reach = latest_ns.saturating_sub(stamp_ns) / latency::LAG_STEP_NS;
        let half = usize::try_from(reach).unwrap_or(0).min(HALF);
        if half < latency::MIN_HALF_STEPS {
            return;
        }
        let newest = stamp_ns.saturating_add(half as i64 * latency::LAG_STEP_NS);
        let scale = 0.5 * self.config.get().vehicle.wheel_radius_m
            / (2.0 * half as f64 * latency::LAG_STEP_NS as f64 * 1e-9);
        // Braking slips the wheels (they read slow while decelerating), which a late GNSS would
        // mimic: braking epochs are left out. The deceleration is taken across the whole scan,
        // from its first and last lags' speeds: a choice by a candidate lag inside it would
        // favour that lag through its noise.
        let braking = |v_first: f64, v_last: f64| {
            (v_last - v_first) / ((latency::LAGS - 1) as f64 * latency::LAG_STEP_NS as f64 * 1e-9)
                > latency::MAX_DECELERATION_MPS2
        };
        let v: [f64; latency::LAGS] = if S::SINGLE {
            // In f32, the grid's differences in f32 (the f64 path below is kept bit for bit).
            let angles: [S; GRID] =
                self.window.summed_angles_on_grid_from_latest(newest, latency::LAG_STEP_NS);
            let scale = S::of(scale);
            core::array::from_fn(|i| ((angles[i] - angles[i + 2 * half]) * scale).to_f64())
        } else {
            // A braking epoch is left out on the four grid points its deceleration takes (the
            // same bits as the whole grid's) before the whole grid is swept.
            let last = latency::LAGS - 1;
            let [a0, b0, a1, b1] = self.window.summed_angles_on_grid_at::<GRID, 4>(
                newest,
                latency::LAG_STEP_NS,
                [0, 2 * half, last, last + 2 * half],
            );
            if braking((a0 - b0) * scale, (a1 - b1) * scale) {
                return;
            }
            let angles: [f64; GRID] = self.window.summed_angles_on_grid(newest, latency::LAG_STEP_NS);
            core::array::from_fn(|i| (angles[i] - angles[i + 2 * half]) * scale)
        };
        if braking(v[0], v[latency::LAGS - 1])
            || p.speed_mps.to_f64() < self.config.get().tuning.course_min_speed_mps
        {
            // (And near a standstill the GNSS speed, a magnitude, reads its noise.)
            return;
        }
        // The antenna's speed beyond the axle's (the lever arm in turns) is no latency either.
        let excess_mps = self.lever_arm_excess(span_ns).to_f64();
        self.latency.push(p.speed_mps.to_f64() - excess_mps, &v.map(f64::abs));
    }

    /// The lever arm's excess `|R(yaw) [v - r ly, r lx]| - |v - r ly|` (m/s) at the mean speed
    /// and yaw rate over the last `span_ns` of wheel (and gyro) history: what the lever arm adds
    /// to the antenna's speed beyond its along-track part (section 2.2).
    /// (In `S`: in f64 the same operations.)
    fn lever_arm_excess(&self, span_ns: i64) -> S {
        let [lx, ly] = self.config.get().vehicle.antenna_m;
        if lx == 0.0 && ly == 0.0 {
            return S::zero();
        }
        let (Some(ekf), Some(r)) = (self.ekf.as_ref(), self.window.rates_over::<S>(span_ns)) else {
            return S::zero();
        };
        let now = self.time_ns().unwrap_or(0);
        // (Values only, in `S`: in f32 not the models' gradients in software f64.)
        let motion = Motion {
            wheel_radps: WheelTurn { left_rad: r.left_radps, right_rad: r.right_radps },
            gyro_radps: self
                .gyro_fresh(now)
                .then_some(GyroTurn { angle_rad: r.gyro_radps, bias_s: S::one() }),
            track_m: S::of(self.config.get().vehicle.track_m),
            turn_radps: None,
        };
        let x = ekf.state();
        let (v, yaw_rate) = (motion.speed::<M, N>(x).value, motion.yaw_rate::<M, N>(x).value);
        let along = v - yaw_rate * S::of(ly);
        real::hypot(along, yaw_rate * S::of(lx)) - along.abs()
    }

    fn speed_update(&mut self, closed: &ClosedWindow<S>, sigma_v: f64) -> Result<Outcome> {
        let (window, end) = (&closed.window, &closed.end);
        if self.wheel_health.any_stuck() {
            return Ok(Outcome::Unused); // a rebuilt wheel is no measurement of its radius
        }
        let tuning = &self.config.get().tuning;
        let anchor = window.start;
        // The window's angles differenced in `S` (from the wheel history's base; in f64 the
        // cumulative angles), the rest in `S` too (in f32 not in software f64; in f64 the same
        // operations as ever).
        let t_s = S::seconds_of_ns(end.stamp_ns.saturating_sub(anchor.stamp_ns));
        if t_s <= S::zero() {
            return Ok(Outcome::Unused);
        }
        let gyro = self
            .gyro_fresh(end.stamp_ns)
            .then_some(GyroTurn { angle_rad: end.gyro_rad - anchor.gyro_rad, bias_s: t_s });
        let wheels = WheelTurn {
            left_rad: end.left_rad - anchor.left_rad,
            right_rad: end.right_rad - anchor.right_rad,
        };
        let track_m = self.config.get().vehicle.track_m;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(Outcome::Waiting) };
        let z = window.gnss_distance_m / t_s; // mean GNSS speed over the window (trapezoid)
        // The window's travel (mean rear-axle speed), its yaw and the radii at the state: their
        // values only (the models' gradients are not used here).
        let (travel_m, yaw_rad, (rr, rl)) = {
            let x = ekf.state();
            let travel = super::model::travel::<M, N, _>(x, &wheels).value;
            let (yaw, _) = super::model::yaw::<M, N, _>(x, &wheels, gyro.as_ref(), S::of(track_m), None);
            (travel, yaw.value, super::model::radii::<M, N, _>(x))
        };
        let v = travel_m / t_s; // mean rear-axle speed
        if v.abs() < S::of(0.2) && z < S::of(0.2) {
            return Ok(Outcome::Unused);
        }
        // Quantisation: each wheel's travel is off by up to a tick (variance tick^2 / 6 for the
        // difference of two uniform errors), both wheels averaged.
        let r_mean = S::of(0.5) * (rr + rl);
        let quantisation =
            variance::<S>(tuning.wheel_tick_rad) / S::of(6.0) * r_mean * r_mean / (S::of(2.0) * t_s * t_s);
        let observation = GnssSpeed {
            speed_mps: z,
            variance_m2ps2: variance::<S>(sigma_v) * window.weight2_s2() / (t_s * t_s) + quantisation,
            wheels,
            window_s: t_s,
            yaw_rate_radps: yaw_rad / t_s,
            excess_mps: window.excess_m / t_s,
            lever_arm_m: self.config.get().vehicle.antenna_m.map(S::of),
            model: self.model,
        };
        let gate = Some(tuning.scalar_gate_nis);
        let u =
            observation::apply_in(ekf, &observation, gate.map(S::of), None, Kind::Speed, &mut self.stats)?;
        // The GNSS speed's change over the window: its end against its mean (linear in time).
        let speed_change_mps2 = S::of(2.0) * (window.last_speed_mps() - z) / t_s;
        // (In `S`: in f64 the same operations.)
        let step_nis = super::step::step_nis(u.innovation[0], u.nis, speed_change_mps2, self.turn_radps());
        self.watch(Kind::Speed, u.nis, step_nis)?;
        let nis = u.nis.to_f64();
        Ok(if u.accepted { Outcome::Accepted { nis } } else { Outcome::Gated { nis } })
    }

    /// With speeds but no courses, the course is the direction between two fixes at least
    /// [`FIX_BASELINE_M`] apart and at most [`PENDING_FIX_NS`] apart in time.
    fn initialise_from_fixes(&mut self, fix: PendingFix<S>) -> Result<Outcome> {
        if !self.speeds_without_course {
            return Ok(Outcome::Waiting);
        }
        let base = match self.ekf.baseline_fix() {
            Some(b) if fix.stamp_ns.saturating_sub(b.stamp_ns) <= PENDING_FIX_NS => b,
            _ => {
                self.ekf.set_baseline_fix(Some(fix));
                return Ok(Outcome::Waiting);
            }
        };
        // In `S`, where the fixes are (in f32 not in software f64; in f64 the same operations).
        let d = fix.antenna_enu_m - base.antenna_enu_m;
        let length_m = real::sqrt(d.norm_squared());
        let dt_s = S::seconds_of_ns(fix.stamp_ns.saturating_sub(base.stamp_ns));
        if length_m < S::of(FIX_BASELINE_M) || dt_s <= S::zero() {
            return Ok(Outcome::Waiting);
        }
        self.ekf.set_baseline_fix(None);
        // The course across the baseline is as uncertain as both ends across it.
        let speed_mps = length_m / dt_s;
        let spread_m = real::sqrt((base.variance_m2 + fix.variance_m2).max());
        // (In `S`: no f64 arctangent in a single-precision firmware; in f64 libm's as ever.)
        let course_rad = real::atan2(d.y, d.x);
        let course_sigma_rad = spread_m / length_m;
        let outcome = self.try_initialise(
            fix.stamp_ns,
            speed_mps,
            course_rad,
            (speed_mps * course_sigma_rad).to_f64(),
        )?;
        if outcome == Outcome::Waiting {
            self.ekf.set_baseline_fix(Some(fix));
        }
        Ok(outcome)
    }

    fn try_initialise(&mut self, stamp_ns: i64, speed: S, course_g: S, sigma_v: f64) -> Result<Outcome> {
        let tuning = &self.config.get().tuning;
        let vehicle = self.config.get().vehicle;
        let Some(fix) = self.ekf.pending_fix() else { return Ok(Outcome::Waiting) };
        let Some(wheel_ns) = self.time_ns() else { return Ok(Outcome::Waiting) };
        if speed < S::of(tuning.course_min_speed_mps)
            || stamp_ns.saturating_sub(fix.stamp_ns).saturating_abs() > PENDING_FIX_NS
        {
            return Ok(Outcome::Waiting);
        }
        let [lx, ly] = vehicle.antenna_m;
        // The car drives along the course, or backs along it when the (signed) wheels turn
        // backwards. The lever-arm course offset is unknown before the radii; small.
        let reversing = self.window.rates_in::<S>().is_some_and(|r| r.left_radps + r.right_radps < S::zero());
        let yaw = if reversing { course_g + S::of(core::f64::consts::PI) } else { course_g };
        // The initial state and covariance in `S` (in f32 not in software f64; in f64 the same
        // operations as ever).
        let (s, c) = real::sin_cos(yaw);
        let (sc, cc) = real::sin_cos(course_g);
        let (lx, ly) = (S::of(lx), S::of(ly));
        // Rear-axle centre at the last wheel sample.
        let ahead = S::seconds_of_ns(wheel_ns.saturating_sub(fix.stamp_ns)) * speed;
        let mut x = SVector::<S, N>::zeros();
        x[EAST] = fix.antenna_enu_m.x - (lx * c - ly * s) + ahead * cc;
        x[NORTH] = fix.antenna_enu_m.y - (lx * s + ly * c) + ahead * sc;
        x[YAW] = wrap_angle(yaw);
        let mut p = SMatrix::<S, N, N>::zeros();
        let pos = variance::<S>(tuning.initial_position_sigma_m);
        p[(EAST, EAST)] = fix.variance_m2.x + pos;
        p[(NORTH, NORTH)] = fix.variance_m2.y + pos;
        let course = S::of(sigma_v) / speed;
        p[(YAW, YAW)] = variance::<S>(tuning.initial_yaw_sigma_rad)
            + variance::<S>(tuning.gnss_course_sigma_rad)
            + course * course;
        self.initial_calibration(&mut x, &mut p, stamp_ns);
        let ekf = Ekf::new(x, p)?;
        #[cfg(feature = "reverse-undo")]
        {
            self.segments = [Some(super::Segment { start: ekf.untaped(), travel_m: 0.0 }), None];
        }
        // (The initialisation's fixes and calibration go with the slot's start.)
        self.ekf = super::EkfSlot::Running(ekf);
        self.last_gnss_ns = super::MaybeNs::some(stamp_ns);
        Ok(Outcome::Initialised)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn positive_finite_is_finite_and_above_zero() {
        let values = [
            0.0,
            -0.0,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            1.0,
            -1.0,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        for s in values {
            assert_eq!(super::positive_finite(s), s.is_finite() && s > 0.0, "{s}");
        }
    }
}
