//! What the configuration check ([`crate::check`]) asks of a filter: the wheel angles it
//! compares with GNSS, the data's value taken where the configuration was implausible (the
//! filter follows the data), and a warm start's calibration dropped for a cold start.

use super::model::{self, Heading as _, Model, RADII, Radii as _};
use super::transition::flush;
use super::{EAST, Filter, NORTH, YAW, in_f64, sq};
use crate::check::WheelAngles;
use crate::error::Result;
use crate::real::Real;

/// Position variance (m^2) and yaw variance (rad^2) a dropped calibration reopens the pose by:
/// the next GNSS fix and course are taken whatever the old calibration made of the pose.
const DROPPED_POSE_M2: f64 = 100.0;
const DROPPED_YAW_RAD2: f64 = 0.1;

impl<const N: usize, M: Model, S: Real, C: super::ConfigStore> Filter<N, M, S, C> {
    /// The cumulative rear wheel angles (rad; wheel speeds at the nominal radius), extrapolated
    /// from the last wheel sample to `stamp_ns`: what the configuration check compares with GNSS.
    pub fn wheel_angles_at(&self, stamp_ns: i64) -> Option<WheelAngles> {
        let w = self.window.latest()?;
        let a = self.window.absolute(&self.angles_at(stamp_ns)?);
        Some(WheelAngles { wheel_stamp_ns: w.stamp_ns, left_rad: a.left_rad, right_rad: a.right_rad })
    }

    /// Take the mean rear radius (m) the data imply, keeping the radii's difference, at the
    /// cold-start uncertainty (the configured radius was implausible).
    pub fn follow_mean_radius(&mut self, mean_m: f64) -> Result<()> {
        let cold = sq(self.config.get().tuning.initial_radius_sigma_m);
        if !(mean_m.is_finite() && mean_m > 0.0) {
            return Ok(());
        }
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        let mut x = in_f64(ekf.state());
        let (r, l) = model::radii::<M, N, _>(&x);
        let shift = mean_m - 0.5 * (r + l);
        let len = if M::Radii::INDIVIDUAL { 2 } else { 1 };
        for i in RADII..RADII + len {
            x[i] += shift;
        }
        ekf.set_state(&x.map(S::of))?;
        for i in RADII..RADII + len {
            ekf.reset_block(&[i], S::of(cold))?;
        }
        self.stats.followed_data += 1;
        Ok(())
    }

    /// Start the radii again from the data's mean radius (m) and relative difference
    /// `(R_r - R_l) / R`, at `sigma_m` per radius, uncorrelated (after a dropped calibration:
    /// the configuration check has both from the first stretch of driving).
    pub fn restart_radii(&mut self, mean_m: f64, difference: f64, sigma_m: f64) -> Result<()> {
        if !(mean_m.is_finite() && mean_m > 0.0 && difference.is_finite() && sigma_m.is_finite()) {
            return Ok(());
        }
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        let mut x = in_f64(ekf.state());
        if M::Radii::INDIVIDUAL {
            x[RADII] = mean_m * (1.0 + 0.5 * difference);
            x[RADII + 1] = mean_m * (1.0 - 0.5 * difference);
        } else {
            x[RADII] = mean_m;
        }
        ekf.set_state(&x.map(S::of))?;
        for i in RADII..RADII + if M::Radii::INDIVIDUAL { 2 } else { 1 } {
            ekf.reset_block(&[i], S::of(sq(sigma_m)))?;
        }
        Ok(())
    }

    /// Take the effective track (m) the data imply, at the cold-start uncertainty, where the
    /// filter learns it (the configured track was implausible).
    pub fn follow_track(&mut self, track_m: f64) -> Result<()> {
        let Some(i) = model::track_index::<M>() else { return Ok(()) };
        if !(track_m.is_finite() && track_m > 0.0) {
            return Ok(());
        }
        let cold = sq(self.config.get().tuning.initial_track_sigma_m);
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        ekf.set_state_element(i, S::of(track_m))?;
        ekf.reset_block(&[i], S::of(cold))?;
        self.stats.followed_data += 1;
        Ok(())
    }

    /// Take the gyro scale the data imply, at the cold-start uncertainty, where the filter has
    /// gyro states (the gyro's scale was implausible).
    pub fn follow_gyro_scale(&mut self, scale: f64) -> Result<()> {
        if M::Heading::LEN == 0 || !(scale.is_finite() && scale.abs() > 1e-3) {
            return Ok(());
        }
        let t = self.config.get().tuning;
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        let at = M::HEADING;
        // Keep the bias b: the states are [1/a, b/a].
        let bias = M::Heading::scale_and_bias(&in_f64(ekf.state()), at).map_or(0.0, |(_, b)| b);
        ekf.set_state_element(at, S::of(1.0 / scale))?;
        ekf.set_state_element(at + 1, S::of(bias / scale))?;
        M::Heading::reopen(ekf, at, &t)?;
        self.stats.followed_data += 1;
        Ok(())
    }

    /// Drop the warm start's calibration: the radii, track and gyro states back to their
    /// cold-start values and uncertainties, and the pose reopened so that the next GNSS fix and
    /// course are taken (the calibration disagreed with the data: another car's).
    pub fn drop_calibration(&mut self) -> Result<()> {
        if let super::EkfSlot::Starting(start) = &mut self.ekf {
            start.warm = None;
        }
        self.watch = super::warm::Watch::default();
        let stamp_ns = self.time_ns().unwrap_or(0);
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        let mut x = *ekf.state();
        // The cold values from the configuration (no warm start any more), in `S`.
        let mut cold_x = x;
        let mut cold_p = *ekf.covariance();
        self.initial_calibration(&mut cold_x, &mut cold_p, stamp_ns);
        let Some(ekf) = self.ekf.as_mut() else { return Ok(()) };
        let heading_end = M::HEADING + M::Heading::LEN - usize::from(M::WHEEL_OFFSET.is_some());
        for i in RADII..heading_end {
            x[i] = cold_x[i];
        }
        ekf.set_state(&x)?;
        for i in RADII..heading_end {
            ekf.reset_block(&[i], cold_p[(i, i)])?;
        }
        let p = in_f64(ekf.covariance());
        let pos = p[(EAST, EAST)].max(p[(NORTH, NORTH)]) + DROPPED_POSE_M2;
        ekf.reset_block(&[EAST, NORTH], S::of(pos))?;
        ekf.reset_block(&[YAW], S::of(p[(YAW, YAW)] + DROPPED_YAW_RAD2))?;
        self.stats.calibration_dropped += 1;
        Ok(())
    }
}
