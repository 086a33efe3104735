//! Warm starts from a [`Calibration`], the calibration a filter hands back, and the watch that
//! reopens a calibration the innovations contradict (another car's calibration, a tyre changed,
//! a gyro swapped).
//!
//! A warm start takes the calibration's radii and gyro states with their covariance, inflated by
//! what changes between drives ([`Tuning::warm_radius_sigma_m`] on both radii together,
//! [`Tuning::warm_differential_sigma_m`] on their difference, the gyro's
//! [`Tuning::warm_inv_gyro_scale_sigma`] and [`Tuning::warm_gyro_bias_sigma_radps`]) and by the
//! process noise over the time since the calibration was taken (common-mode radius and gyro
//! states, capped at the cold-start uncertainty).
//!
//! After a warm start, the watch keeps, for the speed and the eq. 43 yaw-window updates, the mean
//! NIS of blocks of [`WATCH_UPDATES`] updates (gated ones included). A consistent filter's mean is
//! about 1; above [`WATCH_MEAN_NIS`] (a chi-square(8) / 8 tail probability below 1e-9) the
//! calibration is not this car's, or no longer: all of it is reopened to the cold-start
//! uncertainty and learnt again from GNSS. [`WATCH_CONFIRMING_BLOCKS`] consistent blocks of both
//! kinds confirm the calibration and end the watch (changes during a drive are a tyre monitor's
//! to find, not this start-up check's: braking slip would trip it).

use nalgebra::{SMatrix, SVector};

use super::model::{self, Heading as _, Model, RADII, Radii as _, radii_covariance};
use super::observation::Kind;
use super::{Filter, sq};
use crate::calibration::{Calibration, GyroCalibration, TrackCalibration};
use crate::error::{Error, Result};
use crate::real::Real;

/// Updates per block of the watch.
pub(crate) const WATCH_UPDATES: u32 = 8;
/// A block whose mean NIS exceeds this reopens the calibration.
pub(crate) const WATCH_MEAN_NIS: f64 = 10.0;
/// Consistent blocks of a kind that confirm the warm start's calibration for that kind.
pub(crate) const WATCH_CONFIRMING_BLOCKS: u32 = 2;
/// A calibration older than this (or from the future) counts as taken just now: the clocks of
/// the two drives do not share an epoch.
const MAX_ELAPSED_S: f64 = 10.0 * 365.25 * 86_400.0;

/// A warm start's calibration as the filter keeps it: the [`Calibration`] without the
/// vehicle's id (40 B), which [`Filter::warm_start`] checks once and nothing reads after.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(super) struct WarmStart {
    stamp_ns: i64,
    radius_right_m: f64,
    radius_left_m: f64,
    radius_covariance_m2: [[f64; 2]; 2],
    gyro: Option<GyroCalibration>,
    track: Option<TrackCalibration>,
}

impl From<&Calibration> for WarmStart {
    fn from(c: &Calibration) -> Self {
        Self {
            stamp_ns: c.stamp_ns,
            radius_right_m: c.radius_right_m,
            radius_left_m: c.radius_left_m,
            radius_covariance_m2: c.radius_covariance_m2,
            gyro: c.gyro,
            track: c.track,
        }
    }
}

/// Running NIS blocks of the updates that calibrate, speed (the radii) and the eq. 43 yaw
/// window (the gyro), while a warm start's calibration is unconfirmed.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(super) struct Watch<S: Real = f64> {
    /// The sum of NIS of the current block, per kind: speed, yaw window (in the filter's scalar).
    sums: [S; 2],
    /// Updates in the current block (at most [`WATCH_UPDATES`]) and consistent blocks so far
    /// (at most [`WATCH_CONFIRMING_BLOCKS`]), per kind: bytes beside the sums (32 B, not 48).
    updates: [u8; 2],
    confirmed: [u8; 2],
    armed: bool,
}

impl<S: Real> Default for Watch<S> {
    fn default() -> Self {
        Self { sums: [S::zero(); 2], updates: [0; 2], confirmed: [0; 2], armed: false }
    }
}

/// The calibration of `vehicle` in the state `x` with covariance `p` of layout `M`, taken at
/// `stamp_ns`: the radii, the gyro states and the track with their covariances.
pub(crate) fn calibration_of<M: Model, const N: usize, S: Real>(
    vehicle: crate::calibration::VehicleId,
    stamp_ns: i64,
    x: &SVector<S, N>,
    p: &SMatrix<S, N, N>,
) -> Calibration {
    let ([right, left], c) = radii_covariance::<M, N, _>(x, p);
    Calibration {
        vehicle,
        stamp_ns,
        radius_right_m: right.to_f64(),
        radius_left_m: left.to_f64(),
        radius_covariance_m2: c.map(|row| row.map(Real::to_f64)),
        gyro: M::Heading::calibration(x, p, M::HEADING),
        track: model::track_index::<M>().map(|i| crate::calibration::TrackCalibration {
            track_m: x[i].to_f64(),
            variance_m2: p[(i, i)].to_f64(),
        }),
    }
}

impl<const N: usize, M: Model, S: Real> Filter<N, M, S> {
    /// A filter that starts from `calibration` instead of the nominal radii and a unit gyro. A
    /// calibration of another vehicle (both ids given and different) is refused.
    pub fn warm_start(config: super::Config, calibration: &Calibration) -> Result<Self> {
        Self::warm_start_with(config, calibration)
    }
}

impl<const N: usize, M: Model, S: Real, C: super::ConfigStore> Filter<N, M, S, C> {
    /// [`Filter::warm_start`] with the configuration `config` holds ([`super::ConfigStore`]).
    pub fn warm_start_with(config: C, calibration: &Calibration) -> Result<Self> {
        calibration.validate()?;
        let (ours, theirs) = (config.get().vehicle.id.as_str(), calibration.vehicle.as_str());
        if !ours.is_empty() && !theirs.is_empty() && ours != theirs {
            return Err(Error::InvalidConfig { field: "calibration", reason: "belongs to another vehicle" });
        }
        let mut filter = Self::with_config(config)?;
        filter.ekf = super::EkfSlot::Starting(super::Start::from_warm(Some(WarmStart::from(calibration))));
        filter.watch.armed = true;
        Ok(filter)
    }

    /// The calibration now: radii, gyro states and track with their covariance, for this vehicle.
    pub fn calibration(&self) -> Option<Calibration> {
        let ekf = self.ekf()?;
        Some(calibration_of::<M, N, _>(
            self.config.get().vehicle.id,
            self.time_ns()?,
            ekf.state(),
            ekf.covariance(),
        ))
    }

    /// The initial radii and gyro states: the warm start's, inflated, or the nominal ones.
    pub(super) fn initial_calibration<T: Real>(
        &self,
        x: &mut SVector<T, N>,
        p: &mut SMatrix<T, N, N>,
        stamp_ns: i64,
    ) {
        // The cold values and a warm start's inflation in `T` (the filter's scalar at the
        // initialisation: in f32 not in software f64; in f64 the same operations).
        let t = &self.config.get().tuning;
        let cold_radius = model::variance::<T>(t.initial_radius_sigma_m);
        for i in RADII..RADII + if M::Radii::INDIVIDUAL { 2 } else { 1 } {
            x[i] = T::of(self.config.get().vehicle.wheel_radius_m);
            p[(i, i)] = cold_radius;
        }
        let track = model::track_index::<M>();
        if let Some(i) = track {
            // The configured track is the prior of the effective one.
            x[i] = T::of(self.config.get().vehicle.track_m);
            p[(i, i)] = model::variance::<T>(t.initial_track_sigma_m);
        }
        M::Heading::initialise(x, p, M::HEADING, t);
        if let Some(i) = M::WHEEL_OFFSET {
            // The wheels' heading starts from the filter's, uncertain by their quantisation now.
            p[(i, i)] = self.wheel_level_variance_at(x);
        }
        let Some(c) = self.ekf.warm() else { return };
        if let (Some(i), Some(tc)) = (track, c.track) {
            x[i] = T::of(tc.track_m);
            p[(i, i)] = (T::of(tc.variance_m2) + T::of(sq(t.warm_track_sigma_m)))
                .min(T::of(sq(t.initial_track_sigma_m)));
        }
        let elapsed_s = T::seconds_of_ns(stamp_ns.saturating_sub(c.stamp_ns));
        let elapsed_s =
            if elapsed_s >= T::zero() && elapsed_s < T::of(MAX_ELAPSED_S) { elapsed_s } else { T::zero() };
        // Both radii together (c) and their difference (d): R_r = c + d/2, R_l = c - d/2.
        let common = (T::of(sq(t.warm_radius_sigma_m))
            + T::of(sq(t.process_radius_m_per_sqrt_s)) * elapsed_s)
            .min(T::of(sq(t.initial_radius_sigma_m)));
        let diff = T::of(sq(t.warm_differential_sigma_m));
        let mut p2 = c.radius_covariance_m2.map(|row| row.map(T::of));
        for (i, row) in p2.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v += common + if i == j { T::of(0.25) * diff } else { T::of(-0.25) * diff };
            }
        }
        M::Radii::set(x, p, [T::of(c.radius_right_m), T::of(c.radius_left_m)], p2);
        if let Some(g) = &c.gyro {
            let grow = |warm: f64, process: f64, cold: f64| {
                (T::of(sq(warm)) + T::of(sq(process)) * elapsed_s).min(T::of(sq(cold)))
            };
            let inflation = [
                grow(
                    t.warm_inv_gyro_scale_sigma,
                    t.process_inv_gyro_scale_per_sqrt_s,
                    t.initial_inv_gyro_scale_sigma,
                ),
                grow(
                    t.warm_gyro_bias_sigma_radps,
                    t.process_gyro_bias_radps_per_sqrt_s,
                    t.initial_gyro_bias_sigma_radps,
                ),
            ];
            M::Heading::warm(x, p, M::HEADING, g, inflation);
        }
    }

    /// Give both radii together their cold-start uncertainty again, keeping their difference
    /// (the wheel heading's calibration): after something that made the speeds mislead them.
    #[cfg(feature = "latency-scan")]
    pub(super) fn reopen_radius_scale(&mut self) -> Result<()> {
        let variance = sq(self.config.get().tuning.initial_radius_sigma_m);
        self.flush_wheels()?;
        let Some(ekf) = super::transition::flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        let x = super::in_f64(ekf.state());
        let common = (M::Radii::right(&x) + M::Radii::left(&x)) * 0.5;
        // Not counted as a reopened calibration: the latency that caused it is reported itself.
        ekf.inflate(&common.inflation_direction(), S::of(variance))?;
        Ok(())
    }

    /// Record an update's NIS while a warm start's calibration is unconfirmed; reopen all of it
    /// when a block's mean NIS is too large. `step_nis`: what the update counts as evidence of
    /// a radius step ([`super::step`]; `None`: none). In the filter's scalar (in f64 the same
    /// operations as ever).
    pub(super) fn watch(&mut self, kind: Kind, nis: S, step_nis: Option<S>) -> Result<()> {
        if let Some(t) = self.time_ns() {
            self.watch_step(kind, step_nis, t)?;
        }
        let slot = match kind {
            Kind::Speed => 0,
            Kind::YawWindow | Kind::WheelHeading => 1,
            Kind::Position | Kind::Course => return Ok(()),
        };
        let w = &mut self.watch;
        if !w.armed || u32::from(w.confirmed[slot]) >= WATCH_CONFIRMING_BLOCKS {
            return Ok(());
        }
        let (sum, n) = (&mut w.sums[slot], &mut w.updates[slot]);
        *sum += if nis.is_finite() { nis } else { S::zero() };
        *n = n.saturating_add(1);
        if u32::from(*n) < WATCH_UPDATES {
            return Ok(());
        }
        let mean = *sum / S::of_i64(i64::from(*n));
        (w.sums[slot], w.updates[slot]) = (S::zero(), 0);
        if mean <= S::of(WATCH_MEAN_NIS) {
            w.confirmed[slot] = w.confirmed[slot].saturating_add(1);
            return Ok(());
        }
        *w = Watch::default();
        let t = self.config.get().tuning;
        self.flush_wheels()?;
        let Some(ekf) = super::transition::flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        for i in RADII..M::HEADING {
            ekf.reset_block(&[i], S::of(sq(t.initial_radius_sigma_m)))?;
        }
        M::Heading::reopen(ekf, M::HEADING, &t)?;
        self.stats.calibration_reopened += 1;
        Ok(())
    }
}
