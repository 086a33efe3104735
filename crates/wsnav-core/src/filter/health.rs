//! The gyro models' wheel-differential yaw measurement (eq. 43, 45), and the gyro's health that
//! it watches: a gyro whose yaw disagrees with the wheels' is declared faulty (stuck, saturated,
//! disconnected), heading falls back to the wheels, and the gyro is trusted again once its
//! windows have agreed with the wheels for long enough, over enough turning.

use super::model::variance;
use super::model::{GyroTurn, Heading as _, Model, WheelTurn, wheel_yaw};
use super::observation::{self, Kind, WheelGyroYaw, WheelHeadingOffset};
use super::transition::flush;
use super::window::Angles;
use super::{Filter, Outcome, in_f64, sq};
use crate::ekf::{Ekf, Update};
use crate::error::Result;
use crate::real::{Real, sqrt};
use nalgebra::{SVector, Vector1};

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
/// The least 1-sigma of the fused filter's wheel-heading measurement (rad).
const MIN_WHEEL_LEVEL_RAD: f64 = 1e-4;

/// Whether the gyro's yaw agrees with the wheels', its sums in the filter's scalar `S` (in f64
/// the same operations as ever).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(super) struct GyroHealth<S: Real = f64> {
    pub faulty: bool,
    /// Start of the current run of gated (healthy) or consistent (faulty) windows.
    since_ns: super::MaybeNs,
    /// Wheel turning seen while faulty and consistent (rad).
    turn_rad: S,
    /// Sum and count of the NIS of those windows.
    nis_sum: S,
    windows: u32,
}

impl<S: Real> Default for GyroHealth<S> {
    fn default() -> Self {
        Self {
            faulty: false,
            since_ns: super::MaybeNs::NONE,
            turn_rad: S::zero(),
            nis_sum: S::zero(),
            windows: 0,
        }
    }
}

impl<S: Real> GyroHealth<S> {
    fn fault() -> Self {
        Self { faulty: true, ..Self::default() }
    }

    /// A window of a faulty gyro: recover once enough consistent windows have been seen.
    fn faulty_window(&mut self, anchor_ns: i64, now_ns: i64, nis: S, gate: S, wheel_turn_rad: S) {
        if nis > gate {
            *self = Self::fault();
            return;
        }
        let since = self.since_ns.get_or_insert(anchor_ns);
        self.turn_rad += wheel_turn_rad.abs();
        self.nis_sum += nis;
        self.windows += 1;
        // A healthy gyro's windows average a NIS of about 1; a stuck one that only scrapes under
        // the gate on straights does not.
        let mean_nis = self.nis_sum / S::of_i64(i64::from(self.windows));
        if now_ns.saturating_sub(since) >= GYRO_RECOVER_NS
            && self.turn_rad >= S::of(GYRO_RECOVER_TURN_RAD)
            && mean_nis <= S::of(GYRO_RECOVER_MEAN_NIS)
        {
            *self = Self::default();
        }
    }
}

impl<const N: usize, M: Model, S: Real, C: super::ConfigStore> Filter<N, M, S, C> {
    /// The wheel-differential yaw over a window is a measurement of the corrected gyro's yaw over
    /// the same window (eq. 43, 45), for models where [`Model::WHEELS_CALIBRATE_HEADING`].
    ///
    /// It also watches the gyro: two gated windows within [`GYRO_FAULT_NS`] declare it faulty:
    /// heading then comes from the wheels, and the gyro is trusted again once its windows have
    /// agreed with the wheels for [`GYRO_RECOVER_NS`] over [`GYRO_RECOVER_TURN_RAD`] of turning.
    ///
    /// The checks run at every wheel step, inlined there (`stuck` whether a wheel is stuck, as the
    /// step read it); a window that closes is [`Self::yaw_window_close`], out of line.
    #[expect(clippy::inline_always, reason = "measured: with #[inline] it stays a call (callgrind)")]
    #[inline(always)]
    pub(super) fn yaw_window_update(
        &mut self,
        now: Angles<S>,
        gyro_present: bool,
        stuck: bool,
    ) -> Result<Option<Outcome>> {
        if !M::WHEELS_CALIBRATE_HEADING || stuck {
            self.yaw_anchor = None;
            return Ok(None);
        }
        let Some(anchor) = self.yaw_anchor else {
            self.yaw_anchor = gyro_present.then_some(now);
            return Ok(None);
        };
        if !gyro_present {
            self.yaw_anchor = None;
            return Ok(None);
        }
        let elapsed_ns = now.stamp_ns.saturating_sub(anchor.stamp_ns);
        // Checked at every wheel step, in `S` (the same operations in f64); the window's
        // length when it closes in f64.
        if S::seconds_of_ns(elapsed_ns) < S::of(self.config.get().tuning.yaw_window_s) {
            return Ok(None);
        }
        self.yaw_window_close(now, anchor, elapsed_ns)
    }

    /// [`Self::yaw_window_update`]'s window from `anchor` to `now` (`elapsed_ns` apart), which
    /// closes now: the measurement and the gyro's health.
    #[inline(never)]
    fn yaw_window_close(
        &mut self,
        now: Angles<S>,
        anchor: Angles<S>,
        elapsed_ns: i64,
    ) -> Result<Option<Outcome>> {
        let track_m = self.config.get().vehicle.track_m;
        // The window in `S` (in f32 not in software f64; in f64 the same operations as ever),
        // from the angles differenced in `S` (from the wheel history's base; in f64 the
        // cumulative angles).
        let t_s = S::seconds_of_ns(elapsed_ns);
        self.yaw_anchor = Some(now);
        // The state at `now`: the summed wheel steps propagated.
        self.flush_wheels()?;
        let tuning = &self.config.get().tuning;
        let level = self.wheel_level_variance();
        // The fused filter's learnt wheel-heading density (rad^2/m): the wheels' own walk over
        // the window, beside eq. 43's tuned rate noise (below).
        let wheel_density =
            if M::WHEEL_OFFSET.is_some() { self.wheel_heading_variance_per_m() } else { None };
        // A still window measures the bias to the gyro's own noise: the learnt one in the fused
        // filter, the tuned heading density in the paper's.
        let still_variance_per_s = if M::WHEEL_OFFSET.is_some() {
            self.gyro_heading_variance_per_s()
        } else {
            S::of(sq(tuning.process_yaw_gyro_rad_per_sqrt_s))
        };
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else { return Ok(None) };
        let wheels = WheelTurn {
            left_rad: now.left_rad - anchor.left_rad,
            right_rad: now.right_rad - anchor.right_rad,
        };
        // The models' values at the state.
        let x = ekf.state();
        let (rr, rl) = super::model::radii::<M, N, _>(x);
        let r_mean = S::of(0.5) * (rr + rl);
        let track_now = super::model::track::<M, N, _>(x, S::of(track_m));
        // Quantisation: each wheel's travel is off by up to a tick (tick^2 / 6 per wheel).
        let quantisation = S::of(2.0) * variance::<S>(tuning.wheel_tick_rad) / S::of(6.0) * (r_mean * r_mean)
            / (track_now * track_now);
        let measured = GyroTurn { angle_rad: now.gyro_rad - anchor.gyro_rad, bias_s: t_s };
        let still = wheels.left_rad == S::zero() && wheels.right_rad == S::zero();
        // The fused filter's travel over a moving window (m), for the wheels' walk by its learnt
        // density and for the weight below (the paper's filters need neither).
        let travel_m = if M::WHEEL_OFFSET.is_some() && !still {
            super::model::travel::<M, N, _>(x, &wheels).value.abs()
        } else {
            S::zero()
        };
        let observation = if still {
            // No tick on either wheel: the car did not turn, exactly. The window is a clean
            // measurement of the bias, good to the gyro's own angle random walk (no bumps, no
            // quantisation). Its model integral is a still gyro's, `(b/a) / (1/a) T`.
            let angle_rad = M::Heading::still_angle_rad(x, M::HEADING, t_s).unwrap_or(measured.angle_rad);
            let still_gyro = GyroTurn { angle_rad, bias_s: t_s };
            let yaw = |g: &GyroTurn<S>| M::Heading::gyro_yaw(x, M::HEADING, g).map_or(S::zero(), |y| y.value);
            WheelGyroYaw {
                wheels,
                gyro: still_gyro,
                gyro_offset_rad: yaw(&measured) - yaw(&still_gyro),
                track_m: S::of(track_m),
                variance_rad2: still_variance_per_s * t_s,
                model: self.model,
            }
        } else {
            WheelGyroYaw {
                wheels,
                gyro: measured,
                gyro_offset_rad: S::zero(),
                track_m: S::of(track_m),
                // In the fused filter the window's wheel yaw also walks by the density it learnt
                // over the metres driven (micro-slip, bumps: `wheel_noise`): where that walk is
                // larger than eq. 43's tuned rate noise (a slippery road at speed), leaving it out
                // took a healthy gyro for a faulty one, and its heading for the wheels'.
                variance_rad2: {
                    let rate = S::of(tuning.yaw_rate_sigma_radps) * t_s;
                    rate * rate + quantisation + wheel_density.map_or(S::zero(), |q| q * travel_m)
                },
                model: self.model,
            }
        };
        if let Some(d) = M::WHEEL_OFFSET.filter(|_| !still) {
            // The next window's weight of the gyro's turn in the partials of `1/a` and of the
            // track (the filter's `gyro_turn_weight`), from this window's noises: the gyro's
            // `sigma_N^2`, and the wheels' walk over the metres driven and their quantisation at
            // both ends, `(1 + K) sigma_q^2` with the offset's gain `K` now.
            let walk = wheel_density
                .unwrap_or_else(|| S::of(sq(tuning.process_yaw_wheelspeed_rad_per_sqrt_m)))
                * travel_m;
            let p_dd = ekf.covariance()[(d, d)];
            let level = S::of(level);
            let wheels_variance = walk + (S::one() + p_dd / (p_dd + level)) * level;
            let gyro_variance = still_variance_per_s * t_s;
            let total = gyro_variance + wheels_variance;
            self.gyro_turn_weight = (total > S::zero()).then(|| wheels_variance / total);
        }
        let gate = tuning.scalar_gate_nis;
        // (The window's NIS and the gyro's health in `S`: in f64 the same operations.)
        if self.gyro_health.faulty {
            let nis = Self::window_nis(ekf, &observation)?;
            self.stats.last_yaw_nis = nis;
            let wheel_turn = wheel_yaw::<M, N, _>(ekf.state(), &wheels, S::of(track_m), None).value;
            self.gyro_health.faulty_window(anchor.stamp_ns, now.stamp_ns, nis, S::of(gate), wheel_turn);
            return Ok(Some(Outcome::Gated { nis: nis.to_f64() }));
        }
        let fused = M::WHEEL_OFFSET.filter(|_| !still);
        let u = if fused.is_some() {
            // The fused filter takes the wheels' heading as a heading (`wheel_heading_update`),
            // not as eq. 43's calibration; the window's NIS still watches the gyro's health.
            let nis = Self::window_nis(ekf, &observation)?;
            self.stats.last_yaw_nis = nis;
            Update { innovation: Vector1::zeros(), nis, accepted: nis <= S::of(gate) }
        } else {
            observation::apply_in(
                ekf,
                &observation,
                Some(S::of(gate)),
                None,
                Kind::YawWindow,
                &mut self.stats,
            )?
        };
        let nis = u.nis.to_f64();
        if !u.accepted {
            // Two gated windows close together, or one far off, declare the fault.
            let health = &mut self.gyro_health;
            let repeated = health.since_ns.is_some_and(|t| now.stamp_ns.saturating_sub(t) <= GYRO_FAULT_NS);
            health.since_ns = super::MaybeNs::some(now.stamp_ns);
            if repeated || u.nis > S::of(GYRO_FAULT_NIS) {
                *health = GyroHealth::fault();
                self.stats.gyro_faults += 1;
                // The gyro calibration may have been dragged before the fault showed: reopen it.
                M::Heading::reopen(ekf, M::HEADING, tuning)?;
                if let Some(i) = fused {
                    // And the offset the faulty gyro ran up is no measure of the wheels.
                    Self::restart_wheel_heading(ekf, i, level)?;
                    self.wheel_noise.break_chain();
                }
                return Ok(Some(Outcome::Gated { nis }));
            }
        }
        if let Some(i) = fused {
            return self.wheel_heading_update(i, now.stamp_ns).map(Some);
        }
        self.watch(Kind::YawWindow, u.nis, Some(u.nis))?;
        Ok(Some(if u.accepted { Outcome::Accepted { nis } } else { Outcome::Gated { nis } }))
    }

    /// The NIS of an eq. 43 window, not applied.
    fn window_nis(ekf: &Ekf<N, S>, observation: &WheelGyroYaw<M, S>) -> Result<S> {
        let (innovation, h) = observation::linearise(ekf.state(), observation);
        let noise = <WheelGyroYaw<M, S> as observation::Observation<N, 1, S>>::noise(observation);
        ekf.nis(&innovation, &h, &noise)
    }

    /// The fused filter's wheel heading (`model::FusedHeading`): the offset `d = psi_w - psi`
    /// is a measurement of zero, up to the wheels' quantisation now. An offset the gate rejects
    /// (a bump, a slide: the wheels' heading jumped) restarts the wheel heading from the filter's.
    fn wheel_heading_update(&mut self, offset: usize, stamp_ns: i64) -> Result<Outcome> {
        self.flush_wheels()?;
        let level = self.wheel_level_variance();
        self.wheel_noise.push(stamp_ns);
        let density = self.wheel_heading_variance_per_m();
        self.stats.wheel_heading_noise_rad_per_sqrt_m = density.map_or(S::of(f64::NAN), sqrt);
        let observation = WheelHeadingOffset { index: offset, variance_rad2: level, model: self.model };
        let gate = Some(self.config.get().tuning.scalar_gate_nis);
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(Outcome::Waiting);
        };
        let u = observation::apply_in(
            ekf,
            &observation.to_scalar(),
            gate.map(S::of),
            None,
            Kind::WheelHeading,
            &mut self.stats,
        )?;
        if !u.accepted {
            Self::restart_wheel_heading(ekf, offset, level)?;
            self.stats.wheel_heading_restarts += 1;
        }
        if let Some(b) = M::FUSED_GYRO_BIAS {
            let aided = super::gnss_within(self.last_gnss_ns, stamp_ns, super::bias_walk::AIDED_WITHIN_NS);
            self.bias_walk.push(
                ekf.state()[b],
                ekf.covariance()[(b, b)],
                stamp_ns,
                aided,
                S::of(sq(self.config.get().tuning.process_gyro_bias_radps_per_sqrt_s)),
            );
            self.stats.gyro_bias_walk_factor = self.bias_walk.factor();
        }
        self.watch(Kind::YawWindow, u.nis, Some(u.nis))?;
        let nis = u.nis.to_f64();
        Ok(if u.accepted { Outcome::Accepted { nis } } else { Outcome::Gated { nis } })
    }

    /// The wheels' heading starts again from the filter's: no offset, uncertain by the wheels'
    /// quantisation at the restart, uncorrelated with the rest.
    pub(super) fn restart_wheel_heading(ekf: &mut Ekf<N, S>, offset: usize, level_rad2: f64) -> Result<()> {
        ekf.set_state_element(offset, S::zero())?;
        ekf.reset_block(&[offset], S::of(level_rad2))
    }

    /// The variance of the wheels' heading at one instant from their quantisation (rad^2): each
    /// wheel's angle is within a tick (uniform, `tick^2 / 12`), through eq. 26 at the current
    /// radii and track; at least [`MIN_WHEEL_LEVEL_RAD`] squared (wheel speeds have no ticks).
    pub(super) fn wheel_level_variance(&self) -> f64 {
        let Some(e) = self.ekf.as_ref() else { return sq(MIN_WHEEL_LEVEL_RAD) };
        if S::SINGLE {
            // In f32 in `S` (a noise level: f32 is ample), not in software f64.
            let t = &self.config.get().tuning;
            let x = e.state();
            let (rr, rl) = super::model::radii::<M, N, _>(x);
            let track = super::model::track::<M, N, _>(x, S::of(self.config.get().vehicle.track_m));
            let tick = S::of(t.wheel_tick_rad);
            let level = (rr * rr + rl * rl) * (tick * tick / S::of(12.0)) / (track * track);
            return level.max(S::of(sq(MIN_WHEEL_LEVEL_RAD))).to_f64();
        }
        self.wheel_level_variance_at(&in_f64(e.state()))
    }

    /// [`Filter::wheel_level_variance`] at the state `x`.
    pub(super) fn wheel_level_variance_at<T: Real>(&self, x: &SVector<T, N>) -> T {
        let t = &self.config.get().tuning;
        let (rr, rl) = super::model::radii::<M, N, _>(x);
        let track = super::model::track::<M, N, _>(x, T::of(self.config.get().vehicle.track_m));
        let tick = T::of(t.wheel_tick_rad);
        ((rr * rr + rl * rl) * (tick * tick) / T::of(12.0) / (track * track))
            .max(T::of(sq(MIN_WHEEL_LEVEL_RAD)))
    }
}
