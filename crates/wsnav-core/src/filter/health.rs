//! The gyro models' wheel-differential yaw measurement (eq. 43, 45), and the gyro's health that
//! it watches: a gyro whose yaw disagrees with the wheels' is declared faulty (stuck, saturated,
//! disconnected), heading falls back to the wheels, and the gyro is trusted again once its
//! windows have agreed with the wheels for long enough, over enough turning.

use super::model::{GyroTurn, Heading as _, Model, WheelTurn, wheel_yaw};
use super::observation::{self, Kind, WheelGyroYaw};
use super::transition::flush;
use super::window::Angles;
use super::{Filter, Outcome, ns_to_s, sq};
use crate::error::Result;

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

/// Whether the gyro's yaw agrees with the wheels'.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct GyroHealth {
    pub faulty: bool,
    /// Start of the current run of gated (healthy) or consistent (faulty) windows.
    since_ns: Option<i64>,
    /// Wheel turning seen while faulty and consistent (rad).
    turn_rad: f64,
    /// Sum and count of the NIS of those windows.
    nis_sum: f64,
    windows: u32,
}

impl GyroHealth {
    fn fault() -> Self {
        Self { faulty: true, ..Self::default() }
    }

    /// A window of a faulty gyro: recover once enough consistent windows have been seen.
    fn faulty_window(&mut self, anchor_ns: i64, now_ns: i64, nis: f64, gate: f64, wheel_turn_rad: f64) {
        if nis > gate {
            *self = Self::fault();
            return;
        }
        let since = *self.since_ns.get_or_insert(anchor_ns);
        self.turn_rad += wheel_turn_rad.abs();
        self.nis_sum += nis;
        self.windows += 1;
        // A healthy gyro's windows average a NIS of about 1; a stuck one that only scrapes under
        // the gate on straights does not.
        let mean_nis = self.nis_sum / f64::from(self.windows);
        if now_ns.saturating_sub(since) >= GYRO_RECOVER_NS
            && self.turn_rad >= GYRO_RECOVER_TURN_RAD
            && mean_nis <= GYRO_RECOVER_MEAN_NIS
        {
            *self = Self::default();
        }
    }
}

impl<const N: usize, M: Model> Filter<N, M> {
    /// The wheel-differential yaw over a window is a measurement of the corrected gyro's yaw over
    /// the same window (eq. 43, 45), for models where [`Model::WHEELS_CALIBRATE_HEADING`].
    ///
    /// It also watches the gyro: two gated windows within [`GYRO_FAULT_NS`] declare it faulty:
    /// heading then comes from the wheels, and the gyro is trusted again once its windows have
    /// agreed with the wheels for [`GYRO_RECOVER_NS`] over [`GYRO_RECOVER_TURN_RAD`] of turning.
    pub(super) fn yaw_window_update(&mut self, now: Angles, gyro_present: bool) -> Result<Option<Outcome>> {
        if !M::WHEELS_CALIBRATE_HEADING || self.wheel_health.any_stuck() {
            self.yaw_anchor = None;
            return Ok(None);
        }
        let tuning = &self.config.tuning;
        let track_m = self.config.vehicle.track_m;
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
        let wheels = WheelTurn {
            left_rad: now.left_rad - anchor.left_rad,
            right_rad: now.right_rad - anchor.right_rad,
        };
        let (rr, rl) = super::model::radii::<M, N>(ekf.state());
        let r_mean = 0.5 * (rr + rl);
        // Quantisation: each wheel's travel is off by up to a tick (tick^2 / 6 per wheel).
        let quantisation = 2.0 * sq(tuning.wheel_tick_rad) / 6.0 * sq(r_mean) / sq(track_m);
        let measured = GyroTurn { angle_rad: now.gyro_rad - anchor.gyro_rad, bias_s: t_s };
        let still = wheels.left_rad == 0.0 && wheels.right_rad == 0.0;
        let observation = if still {
            // No tick on either wheel: the car did not turn, exactly. The window is a clean
            // measurement of the bias, good to the gyro's own angle random walk (no bumps, no
            // quantisation). Its model integral is a still gyro's, `(b/a) / (1/a) T`.
            let x = ekf.state();
            let angle_rad = M::Heading::still_angle_rad(x, M::HEADING, t_s).unwrap_or(measured.angle_rad);
            let still_gyro = GyroTurn { angle_rad, bias_s: t_s };
            let yaw = |g: &GyroTurn| M::Heading::gyro_yaw(x, M::HEADING, g).map_or(0.0, |y| y.value);
            WheelGyroYaw {
                wheels,
                gyro: still_gyro,
                gyro_offset_rad: yaw(&measured) - yaw(&still_gyro),
                track_m,
                variance_rad2: sq(tuning.process_yaw_gyro_rad_per_sqrt_s) * t_s,
                model: self.model,
            }
        } else {
            WheelGyroYaw {
                wheels,
                gyro: measured,
                gyro_offset_rad: 0.0,
                track_m,
                variance_rad2: sq(tuning.yaw_rate_sigma_radps * t_s) + quantisation,
                model: self.model,
            }
        };
        if self.gyro_health.faulty {
            let (innovation, h) = observation::linearise(ekf.state(), &observation);
            let noise = <WheelGyroYaw<M> as observation::Observation<N, 1>>::noise(&observation);
            let nis = ekf.nis(&innovation, &h, &noise)?;
            self.stats.last_yaw_nis = nis;
            let wheel_turn = wheel_yaw::<M, N>(ekf.state(), &wheels, track_m).value;
            let gate = tuning.scalar_gate_nis;
            self.gyro_health.faulty_window(anchor.stamp_ns, now.stamp_ns, nis, gate, wheel_turn);
            return Ok(Some(Outcome::Gated { nis }));
        }
        let gate = Some(tuning.scalar_gate_nis);
        let u = observation::apply(ekf, &observation, gate, None, Kind::YawWindow, &mut self.stats)?;
        if !u.accepted {
            // Two gated windows close together, or one far off, declare the fault.
            let health = &mut self.gyro_health;
            let repeated = health.since_ns.is_some_and(|t| now.stamp_ns.saturating_sub(t) <= GYRO_FAULT_NS);
            health.since_ns = Some(now.stamp_ns);
            if repeated || u.nis > GYRO_FAULT_NIS {
                *health = GyroHealth::fault();
                self.stats.gyro_faults += 1;
                // The gyro calibration may have been dragged before the fault showed: reopen it.
                M::Heading::reopen(ekf, M::HEADING, tuning)?;
            }
        }
        self.watch(Kind::YawWindow, u.nis)?;
        Ok(Some(if u.accepted { Outcome::Accepted { nis: u.nis } } else { Outcome::Gated { nis: u.nis } }))
    }
}
