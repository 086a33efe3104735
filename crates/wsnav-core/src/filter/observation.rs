//! Measurement models as observations: each returns its prediction `h(x)` with its Jacobian (as
//! [`Lin`] rows, so the partials are those of the formula itself), its noise `R` and the
//! measured value, like adskalman's `ObservationModel`. One helper, [`apply_in`], owns the
//! chi-square gate, the re-acquisition after a long run of gated measurements, and the
//! innovation statistics.
//!
//! Adding a sensor is one new [`Observation`] here and one [`Measurement`](crate::measurement::Measurement)
//! variant (see ARCHITECTURE.md, "adding a measurement").

use nalgebra::{SMatrix, SVector, Vector1, Vector2};

use super::estimate::KeptStats;
use super::linear::Lin;
use super::model::{self, EAST, GyroTurn, Heading as _, Model, NORTH, WheelTurn, YAW};
use super::wrap_angle;
use crate::ekf::{Ekf, Update};
use crate::error::Result;
use crate::real::Real;

/// A measurement model of size `M` over `N` states.
pub trait Observation<const N: usize, const M: usize, S: Real = f64> {
    /// The predicted measurement `h(x)`, each component with its gradient (a row of `H`).
    fn predict(&self, x: &SVector<S, N>) -> [Lin<N, S>; M];
    /// The measured value `z`.
    fn measured(&self) -> SVector<S, M>;
    /// The measurement noise covariance `R`.
    fn noise(&self) -> SMatrix<S, M, M>;
    /// The innovation `z - h(x)` (angles override this to wrap).
    fn innovation(&self, predicted: &SVector<S, M>) -> SVector<S, M> {
        self.measured() - predicted
    }
}

/// Which statistics an update feeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) enum Kind {
    Position,
    Course,
    Speed,
    YawWindow,
    WheelHeading,
}

/// Re-acquisition: after measurements of one kind were gated for `after_s`, the states `reset`
/// are reopened to the innovation's size and the measurement is taken (GNSS is the reference).
#[derive(Debug)]
pub(crate) struct Reacquire<'a> {
    pub gated_since_ns: &'a mut super::MaybeNs,
    pub stamp_ns: i64,
    pub after_s: f64,
    pub reset: &'a [usize],
}

/// Predict, gate and update (paper eq. 28-31); see the module docs. `gate = None` takes the
/// measurement whatever its NIS. The result is in the filter's scalar `S` (its callers report
/// the NIS in `f64`).
pub(crate) fn apply_in<O: Observation<N, M, S>, const N: usize, const M: usize, S: Real>(
    ekf: &mut Ekf<N, S>,
    observation: &O,
    gate: Option<S>,
    reacquire: Option<Reacquire<'_>>,
    kind: Kind,
    stats: &mut KeptStats<S>,
) -> Result<Update<M, S>> {
    let (innovation, h) = linearise(ekf.state(), observation);
    let noise = observation.noise();
    let mut u = ekf.update(&innovation, &h, &noise, gate)?;
    if let Some(r) = reacquire {
        if u.accepted {
            *r.gated_since_ns = super::MaybeNs::NONE;
        } else {
            let since = r.gated_since_ns.get_or_insert(r.stamp_ns);
            // (In the filter's scalar: in f32 not in software f64 but for the bound's conversion
            // and a span beyond 2.1 s, `Real::seconds_of_ns`'s long path; in f64 `ns * 1e-9`.)
            if S::seconds_of_ns(r.stamp_ns.saturating_sub(since)) >= S::of(r.after_s) {
                let worst_noise = (0..M).map(|i| noise[(i, i)]).fold(S::zero(), S::max);
                ekf.reset_block(r.reset, innovation.norm_squared() + worst_noise)?;
                u = ekf.update(&innovation, &h, &noise, None)?;
                *r.gated_since_ns = super::MaybeNs::NONE;
                stats.reacquisitions += 1;
            }
        }
    }
    let (last_nis, counters) = match kind {
        Kind::Position => {
            (&mut stats.last_position_nis, Some((&mut stats.fixes_used, &mut stats.fixes_gated)))
        }
        Kind::Course => (&mut stats.last_course_nis, None),
        Kind::Speed => (&mut stats.last_speed_nis, None),
        Kind::YawWindow => {
            (&mut stats.last_yaw_nis, Some((&mut stats.yaw_windows_used, &mut stats.yaw_windows_gated)))
        }
        Kind::WheelHeading => (
            &mut stats.last_wheel_heading_nis,
            Some((&mut stats.wheel_heading_used, &mut stats.wheel_heading_gated)),
        ),
    };
    *last_nis = u.nis;
    if let Some((used, gated)) = counters {
        *if u.accepted { used } else { gated } += 1;
    }
    Ok(u)
}

/// The innovation and `H` of `observation` at `x`.
pub(crate) fn linearise<O: Observation<N, M, S>, const N: usize, const M: usize, S: Real>(
    x: &SVector<S, N>,
    observation: &O,
) -> (SVector<S, M>, SMatrix<S, M, N>) {
    let rows = observation.predict(x);
    let predicted = SVector::<S, M>::from_fn(|i, _| rows[i].value);
    let h = SMatrix::<S, M, N>::from_fn(|i, j| rows[i].grad[j]);
    (observation.innovation(&predicted), h)
}

/// The motion the extrapolating models need, held fixed while linearising: the wheel rates
/// over the rate window (rad/s) and, when the gyro drives heading, its latest raw rate (rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Motion<S = f64> {
    /// Wheel rates (rad/s), as a turn over one second.
    pub wheel_radps: WheelTurn<S>,
    /// The raw gyro rate as a turn over one second, when the gyro drives heading.
    pub gyro_radps: Option<GyroTurn<S>>,
    /// Rear track (m).
    pub track_m: S,
    /// The yaw rate (rad/s) measured apart from the wheels (the gyro's, the GNSS course's), at
    /// which the wheel yaw rate's partial in a learnt track is taken ([`model::wheel_yaw`]).
    pub turn_radps: Option<S>,
}

impl Motion {
    /// This motion in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> Motion<S> {
        Motion {
            wheel_radps: self.wheel_radps.to_scalar(),
            gyro_radps: self.gyro_radps.map(|g| g.to_scalar()),
            track_m: S::of(self.track_m),
            turn_radps: self.turn_radps.map(S::of),
        }
    }
}

impl<S: Real> Motion<S> {
    /// Rear-axle speed (m/s, eq. 27).
    pub fn speed<M: Model, const N: usize>(&self, x: &SVector<S, N>) -> Lin<N, S> {
        model::travel::<M, N, S>(x, &self.wheel_radps)
    }

    /// Yaw rate (rad/s): the corrected gyro (eq. 39) or the wheel difference (eq. 26).
    pub fn yaw_rate<M: Model, const N: usize>(&self, x: &SVector<S, N>) -> Lin<N, S> {
        model::yaw::<M, N, S>(x, &self.wheel_radps, self.gyro_radps.as_ref(), self.track_m, self.turn_radps).0
    }
}

/// The antenna `R(yaw) [lx, ly]` from the rear-axle centre at `yaw` (ENU, m).
fn antenna_offset<const N: usize, S: Real>(yaw: Lin<N, S>, [lx, ly]: [S; 2]) -> (Lin<N, S>, Lin<N, S>) {
    let (s, c) = yaw.sin_cos();
    (c * lx - s * ly, s * lx + c * ly)
}

/// GNSS antenna position (paper eq. 21 with the lever arm of section 2.2): the rear-axle centre
/// extrapolated by `tau_s` along its path, plus the lever arm at the yaw of the fix time.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize, M: serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>, M: serde::Deserialize<'de>"
    ))
)]
pub struct GnssPosition<M, S = f64> {
    /// Antenna position of the fix (ENU, m).
    pub antenna_enu_m: Vector2<S>,
    /// East and north variances (m^2).
    pub variance_m2: Vector2<S>,
    /// Fix time minus filter time (s).
    pub tau_s: S,
    /// Motion over the extrapolation.
    pub motion: Motion<S>,
    /// Antenna lever arm `[x forward, y left]` (m).
    pub lever_arm_m: [S; 2],
    /// The state layout.
    pub model: M,
}

impl<M: Copy> GnssPosition<M> {
    /// This measurement in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> GnssPosition<M, S> {
        GnssPosition {
            antenna_enu_m: self.antenna_enu_m.map(S::of),
            variance_m2: self.variance_m2.map(S::of),
            tau_s: S::of(self.tau_s),
            motion: self.motion.to_scalar(),
            lever_arm_m: self.lever_arm_m.map(S::of),
            model: self.model,
        }
    }
}

impl<M: Model, const N: usize, S: Real> Observation<N, 2, S> for GnssPosition<M, S> {
    fn predict(&self, x: &SVector<S, N>) -> [Lin<N, S>; 2] {
        let tau = self.tau_s;
        let speed = self.motion.speed::<M, N>(x);
        let yaw = Lin::state(x, YAW);
        let yaw_at = yaw + self.motion.yaw_rate::<M, N>(x) * tau;
        let (ae, an) = antenna_offset(yaw_at, self.lever_arm_m);
        let ahead = speed * tau;
        let (sin_yaw, cos_yaw) = yaw.sin_cos();
        [Lin::state(x, EAST) + ahead * cos_yaw + ae, Lin::state(x, NORTH) + ahead * sin_yaw + an]
    }
    fn measured(&self) -> SVector<S, 2> {
        self.antenna_enu_m
    }
    fn noise(&self) -> SMatrix<S, 2, 2> {
        SMatrix::from_diagonal(&self.variance_m2)
    }
}

/// GNSS course over ground (eq. 21): the antenna's course `yaw + atan2(r lx, V - r ly)`
/// (section 2.2), extrapolated by `tau_s`.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize, M: serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>, M: serde::Deserialize<'de>"
    ))
)]
pub struct GnssCourse<M, S = f64> {
    /// Measured course, counter-clockwise from east (rad).
    pub course_rad: S,
    /// Its variance (rad^2).
    pub variance_rad2: S,
    /// Fix time minus filter time (s).
    pub tau_s: S,
    /// Motion at the fix.
    pub motion: Motion<S>,
    /// Antenna lever arm `[x forward, y left]` (m).
    pub lever_arm_m: [S; 2],
    /// The state layout.
    pub model: M,
}

impl<M: Copy> GnssCourse<M> {
    /// This measurement in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> GnssCourse<M, S> {
        GnssCourse {
            course_rad: S::of(self.course_rad),
            variance_rad2: S::of(self.variance_rad2),
            tau_s: S::of(self.tau_s),
            motion: self.motion.to_scalar(),
            lever_arm_m: self.lever_arm_m.map(S::of),
            model: self.model,
        }
    }
}

impl<M: Model, const N: usize, S: Real> Observation<N, 1, S> for GnssCourse<M, S> {
    fn predict(&self, x: &SVector<S, N>) -> [Lin<N, S>; 1] {
        let [lx, ly] = self.lever_arm_m;
        let speed = self.motion.speed::<M, N>(x);
        let r = self.motion.yaw_rate::<M, N>(x);
        [Lin::state(x, YAW) + r * self.tau_s + (r * lx).atan2(speed - r * ly)]
    }
    fn measured(&self) -> SVector<S, 1> {
        Vector1::new(self.course_rad)
    }
    fn noise(&self) -> SMatrix<S, 1, 1> {
        SMatrix::from_element(self.variance_rad2)
    }
    fn innovation(&self, predicted: &SVector<S, 1>) -> SVector<S, 1> {
        Vector1::new(wrap_angle(self.course_rad - predicted[0]))
    }
}

/// The GNSS course's rate over its baseline (rad/s) against the wheels' yaw rate (eq. 3): taken
/// only when the two disagree beyond what a car can turn ([`GnssCourse`]'s wrapped innovation
/// then cannot say how many turns the wheels' yaw made between courses).
#[derive(Clone, Copy, Debug)]
pub struct GnssTurn<M, S = f64> {
    /// The GNSS course's rate (rad/s).
    pub rate_radps: S,
    /// Its variance (rad^2/s^2).
    pub variance: S,
    /// The wheel rates (no gyro: the wheels drive heading).
    pub motion: Motion<S>,
    /// The state layout.
    pub model: M,
}

impl<M: Copy> GnssTurn<M> {
    /// This measurement in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> GnssTurn<M, S> {
        GnssTurn {
            rate_radps: S::of(self.rate_radps),
            variance: S::of(self.variance),
            motion: self.motion.to_scalar(),
            model: self.model,
        }
    }
}

impl<M: Model, const N: usize, S: Real> Observation<N, 1, S> for GnssTurn<M, S> {
    fn predict(&self, x: &SVector<S, N>) -> [Lin<N, S>; 1] {
        [self.motion.yaw_rate::<M, N>(x)]
    }
    fn measured(&self) -> SVector<S, 1> {
        Vector1::new(self.rate_radps)
    }
    fn noise(&self) -> SMatrix<S, 1, 1> {
        SMatrix::from_element(self.variance)
    }
}

/// GNSS speed over a window (eq. 21): the mean antenna speed over the window (trapezoid of the
/// GNSS speeds) against the mean along-track antenna speed `|v - r ly|` from the wheel travel
/// over exactly that window, plus the lever arm's mean excess `|v_ant| - |v - r ly|` (section
/// 2.2) taken epoch by epoch from rates centred on each GNSS sample.
///
/// The yaw rate `r` and the excess are held at their values from the state: the speed informs
/// the radii through `v` only. (Letting it inform the radii's difference through `r` reads any
/// disturbance that differs between turns and straights as a differential radius, amplified by
/// the lever arm: with the antenna 1.5 m ahead of the axle, a 0.1 % speed effect in turns became
/// ~100 um of differential radius and 0.3 rad of heading over a 215 s outage. And evaluating
/// `|v_ant|` at the window's mean `v` and `r` under-predicts the mean of `|v_ant|` in turns.)
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize, M: serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>, M: serde::Deserialize<'de>"
    ))
)]
pub struct GnssSpeed<M, S = f64> {
    /// Mean GNSS speed over the window (m/s).
    pub speed_mps: S,
    /// Its variance (m^2/s^2).
    pub variance_m2ps2: S,
    /// Wheel turn over the window (rad).
    pub wheels: WheelTurn<S>,
    /// Window length (s).
    pub window_s: S,
    /// Mean yaw rate over the window, held (rad/s).
    pub yaw_rate_radps: S,
    /// Mean excess of antenna speed over along-track speed, held (m/s).
    pub excess_mps: S,
    /// Antenna lever arm `[x forward, y left]` (m).
    pub lever_arm_m: [S; 2],
    /// The state layout.
    pub model: M,
}

impl<M: Copy> GnssSpeed<M> {
    /// This measurement in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> GnssSpeed<M, S> {
        GnssSpeed {
            speed_mps: S::of(self.speed_mps),
            variance_m2ps2: S::of(self.variance_m2ps2),
            wheels: self.wheels.to_scalar(),
            window_s: S::of(self.window_s),
            yaw_rate_radps: S::of(self.yaw_rate_radps),
            excess_mps: S::of(self.excess_mps),
            lever_arm_m: self.lever_arm_m.map(S::of),
            model: self.model,
        }
    }
}

impl<M: Model, const N: usize, S: Real> Observation<N, 1, S> for GnssSpeed<M, S> {
    fn predict(&self, x: &SVector<S, N>) -> [Lin<N, S>; 1] {
        let along = model::travel::<M, N, S>(x, &self.wheels).over(self.window_s)
            + -self.yaw_rate_radps * self.lever_arm_m[1];
        [along.abs() + self.excess_mps]
    }
    fn measured(&self) -> SVector<S, 1> {
        Vector1::new(self.speed_mps)
    }
    fn noise(&self) -> SMatrix<S, 1, 1> {
        SMatrix::from_element(self.variance_m2ps2)
    }
}

/// The gyro models' wheel-differential yaw (eq. 43, 45): over a window, the wheel heading change
/// `(d_theta_r R_r - d_theta_l R_l) / tw` minus the corrected gyro's `(1/a) G - (b/a) T` is a
/// measurement of zero.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize, M: serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>, M: serde::Deserialize<'de>"
    ))
)]
pub struct WheelGyroYaw<M, S = f64> {
    /// Wheel turn over the window (rad).
    pub wheels: WheelTurn<S>,
    /// Gyro turn over the window, as the model's partials take it (see `gyro_offset_rad`).
    pub gyro: GyroTurn<S>,
    /// What the measured gyro integral adds beyond `gyro`, held: `(1/a) (G - G_model)` (rad).
    /// Zero but for a still window, whose model integral is the one a still gyro gives, so that
    /// the scale's partial does not carry the window's own gyro noise (which is in the
    /// innovation too, and would bias `1/a`).
    pub gyro_offset_rad: S,
    /// Rear track (m).
    pub track_m: S,
    /// Variance of the difference (rad^2).
    pub variance_rad2: S,
    /// The state layout.
    pub model: M,
}

impl<M: Copy> WheelGyroYaw<M> {
    /// This measurement in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> WheelGyroYaw<M, S> {
        WheelGyroYaw {
            wheels: self.wheels.to_scalar(),
            gyro: self.gyro.to_scalar(),
            gyro_offset_rad: S::of(self.gyro_offset_rad),
            track_m: S::of(self.track_m),
            variance_rad2: S::of(self.variance_rad2),
            model: self.model,
        }
    }
}

impl<M: Model, const N: usize, S: Real> Observation<N, 1, S> for WheelGyroYaw<M, S> {
    fn predict(&self, x: &SVector<S, N>) -> [Lin<N, S>; 1] {
        let wheel = model::wheel_yaw::<M, N, S>(x, &self.wheels, self.track_m, None);
        let gyro = M::Heading::gyro_yaw(x, M::HEADING, &self.gyro).unwrap_or(wheel) + self.gyro_offset_rad;
        [wheel - gyro]
    }
    fn measured(&self) -> SVector<S, 1> {
        Vector1::zeros()
    }
    fn noise(&self) -> SMatrix<S, 1, 1> {
        SMatrix::from_element(self.variance_rad2)
    }
}

/// The fused filter's wheel heading ([`model::FusedHeading`]): the offset `d = psi_w - psi`
/// between the heading the wheels integrated and the filter's is a measurement of zero, noisy by
/// the wheels' quantisation at this instant alone (it does not accumulate).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize, M: serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>, M: serde::Deserialize<'de>"
    ))
)]
pub struct WheelHeadingOffset<M, S = f64> {
    /// Index of the offset in the state.
    pub index: usize,
    /// The wheels' heading variance from their quantisation (rad^2).
    pub variance_rad2: S,
    /// The state layout.
    pub model: M,
}

impl<M: Copy> WheelHeadingOffset<M> {
    /// This measurement in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> WheelHeadingOffset<M, S> {
        WheelHeadingOffset { index: self.index, variance_rad2: S::of(self.variance_rad2), model: self.model }
    }
}

impl<M: Model, const N: usize, S: Real> Observation<N, 1, S> for WheelHeadingOffset<M, S> {
    fn predict(&self, x: &SVector<S, N>) -> [Lin<N, S>; 1] {
        [Lin::state(x, self.index)]
    }
    fn measured(&self) -> SVector<S, 1> {
        Vector1::zeros()
    }
    fn noise(&self) -> SMatrix<S, 1, 1> {
        SMatrix::from_element(self.variance_rad2)
    }
}
