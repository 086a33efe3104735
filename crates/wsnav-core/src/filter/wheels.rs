//! The rear wheel sensors' health: counters that wrap, and a sensor that sticks.
//!
//! *Wrapped angles*: some drivers publish each wheel's angle modulo 2 pi. A step of about
//! `-2 pi` (or `+2 pi`) where the wheel's recent rate says a small step was due is a wrap, not
//! 1.9 m of reversing: the wheel's angle is unwrapped (a running offset of whole turns) and the
//! wrap counted ([`Stats::wheel_wraps`](super::Stats)).
//!
//! *A stuck sensor*: a wheel whose angle (or speed) stops changing while the other wheel turns on
//! by more than any turn could explain (in the tightest turn a car can drive, the inner rear
//! wheel still turns 70 % as far as the outer) is declared stuck
//! ([`Stats::wheel_stuck`](super::Stats)). Until it moves again, its turn is rebuilt from the
//! good wheel and the yaw (`d_l R_l = d_r R_r - tw d_yaw`) the gyro gives, or without a gyro the
//! GNSS course's rate (held between courses, and zero in an outage, while heading opens up). The speed and eq. 43 updates, which would read the rebuilt wheel as a
//! measurement of its own radius, wait meanwhile.

use super::model::WheelTurn;
use crate::real::Real;

/// The good wheel turns this far while the other does not (rad) before the other is stuck:
/// at 100 ticks/rev a healthy inner wheel would have turned some 11 ticks.
pub(crate) const STUCK_ANGLE_RAD: f64 = 1.0;
/// For speed or rate inputs (a frozen value), the good wheel turns this far (rad): such values
/// repeat for a while at a steady speed.
pub(crate) const STUCK_RATE_RAD: f64 = 50.0;
/// A rate or speed input below minus this (rad/s) is a wheel turning backwards, not noise.
pub(crate) const SIGNED_RATE_RADPS: f64 = 0.5;
/// Yaw uncertainty growth while a wheel is stuck and no gyro gives yaw (rad/sqrt(s)).
pub(crate) const STUCK_YAW_RAD_PER_SQRT_S: f64 = 0.1;

/// What each wheel's sensor is doing, its sums and rates in the filter's scalar `S` (the step's
/// own arithmetic: in f64 the same operations as ever). Index 0 is left, 1 right.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(crate) struct WheelHealth<S: Real = f64> {
    /// Whole turns added to each wheel's raw angle (rad); in f32 none (zero): there the raw
    /// angles are differenced as they come and the turns go into the step alone.
    pub offset_rad: [f64; 2],
    /// How far the other wheel turned while this one did not (rad).
    quiet_rad: [S; 2],
    /// This wheel is stuck.
    pub stuck: [bool; 2],
    /// The last rate of each wheel (rate and speed inputs, rad/s), where `has_last_rate`.
    last_rate: [S; 2],
    /// The last raw angle of each wheel (angle inputs), where `has_last_angle`: in f64 unwrapped
    /// (plus `offset_rad`), in f32 as it came. The stored angles differ from it while a wheel
    /// is being rebuilt ([`Self::last_angle_rad`]).
    last_angle_rad: [f64; 2],
    /// (The two options' flags beside the other flags: 16 B less than two `Option<[f64; 2]>`.)
    has_last_rate: bool,
    has_last_angle: bool,
    /// The wheels have turned backwards at least once: they are signed, and say which way the car
    /// goes (unsigned ABS tick counts and CAN speeds never do).
    pub signed: bool,
}

impl<S: Real> Default for WheelHealth<S> {
    fn default() -> Self {
        Self {
            offset_rad: [0.0; 2],
            quiet_rad: [S::zero(); 2],
            stuck: [false; 2],
            last_rate: [S::zero(); 2],
            last_angle_rad: [0.0; 2],
            has_last_rate: false,
            has_last_angle: false,
            signed: false,
        }
    }
}

/// The same value, by its bits (a rate sensor repeating itself: `+0` and `-0` differ), for the
/// values a wheel's rate can be (never NaN: the inputs are finite).
#[inline]
fn same<S: Real>(a: S, b: S) -> bool {
    a == b && a.is_sign_negative() == b.is_sign_negative()
}

impl<S: Real> WheelHealth<S> {
    /// The last raw angle of each wheel, unwrapped (angle inputs).
    #[inline]
    pub fn last_angle_rad(&self) -> Option<[f64; 2]> {
        self.has_last_angle.then_some(self.last_angle_rad)
    }

    #[inline]
    pub fn set_last_angle_rad(&mut self, angle_rad: Option<[f64; 2]>) {
        self.has_last_angle = angle_rad.is_some();
        self.last_angle_rad = angle_rad.unwrap_or_default();
    }

    /// A wheel is stuck: its turns are being rebuilt.
    pub fn any_stuck(&self) -> bool {
        self.stuck[0] || self.stuck[1]
    }

    /// Unwrap a step of an angle input: `d` is the step of the unwrapped angles so far, `expected`
    /// the step the wheel's recent rate predicts, `wraps` true when the counter is known to wrap
    /// (then a step within half a turn may hide whole turns too). Returns the turns (rad) to add.
    pub fn unwrap_step(d: S, expected: S, wraps: bool) -> S {
        use core::f64::consts::{PI, TAU};
        if d.abs() <= S::of(PI) && !wraps {
            return S::zero();
        }
        let tau = S::of(TAU);
        let turns = crate::real::round((expected - d) / tau);
        let candidate = d + turns * tau;
        if turns != S::zero() && (candidate - expected).abs() < S::of(0.5 * PI) {
            turns * tau
        } else {
            S::zero()
        }
    }

    /// Watch for a stuck wheel. `turn` is this step's (raw) turn; `rates` the input rates for
    /// rate and speed inputs (`None` for angles). Returns true when a wheel became stuck now.
    ///
    /// In the filter's scalar: its comparisons and sums are the step's own arithmetic.
    #[inline]
    pub fn watch(&mut self, turn: &WheelTurn<S>, rates: Option<[S; 2]>) -> bool {
        let d = [turn.left_rad, turn.right_rad];
        let zero = S::zero();
        let last_rate = self.has_last_rate.then_some(self.last_rate);
        let (frozen, threshold) = match (rates, last_rate) {
            (Some(now), Some(before)) => ([same(now[0], before[0]), same(now[1], before[1])], STUCK_RATE_RAD),
            (Some(_), None) => ([false; 2], STUCK_RATE_RAD),
            (None, _) => ([d[0] == zero, d[1] == zero], STUCK_ANGLE_RAD),
        };
        self.has_last_rate = rates.is_some();
        self.last_rate = rates.unwrap_or([zero; 2]);
        // (Either below, as the lesser below: `min` takes the other of a NaN, which is below nothing.)
        let backwards = match rates {
            Some([l, r]) => l < -S::of(SIGNED_RATE_RADPS) || r < -S::of(SIGNED_RATE_RADPS),
            None => d[0] < zero || d[1] < zero,
        };
        self.signed |= backwards;
        let mut became = false;
        for i in 0..2 {
            let other = d[1 - i].abs();
            if frozen[i] && !frozen[1 - i] && other > zero {
                self.quiet_rad[i] += other;
                if !self.stuck[i] && self.quiet_rad[i] >= S::of(threshold) {
                    self.stuck[i] = true;
                    became = true;
                }
            } else if !frozen[i] {
                self.quiet_rad[i] = zero;
                self.stuck[i] = false;
            }
        }
        became
    }

    /// This step's turn with a stuck wheel rebuilt from the other and the yaw `d_yaw` (rad):
    /// `d_l R_l = d_r R_r - tw d_yaw`.
    pub fn repair(&self, turn: &WheelTurn<S>, radii: (S, S), track_m: S, d_yaw: S) -> WheelTurn<S> {
        let (rr, rl) = radii;
        match self.stuck {
            [true, false] => WheelTurn { left_rad: (turn.right_rad * rr - track_m * d_yaw) / rl, ..*turn },
            [false, true] => WheelTurn { right_rad: (turn.left_rad * rl + track_m * d_yaw) / rr, ..*turn },
            _ => *turn,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::TAU;

    #[test]
    fn wraps_are_whole_turns_where_a_small_step_was_due() {
        type WheelHealth = super::WheelHealth<f64>;
        assert!((WheelHealth::unwrap_step(-TAU + 0.3, 0.32, false) - TAU).abs() < 1e-12);
        assert!((WheelHealth::unwrap_step(TAU - 0.3, -0.32, false) + TAU).abs() < 1e-12);
        assert!(WheelHealth::unwrap_step(0.3, 0.32, false).abs() < 1e-12);
        // A real large step (1 Hz wheels on a motorway) is not a wrap.
        assert!(WheelHealth::unwrap_step(97.0, 96.5, false).abs() < 1e-12);
        // A gap of 0.2 s at 32 rad/s hides a turn in a counter known to wrap, not in another.
        assert!((WheelHealth::unwrap_step(0.1, 6.4, true) - TAU).abs() < 1e-12);
        assert!(WheelHealth::unwrap_step(0.1, 6.4, false).abs() < 1e-12);
        assert!(WheelHealth::unwrap_step(0.1, 0.12, true).abs() < 1e-12);
    }

    #[test]
    fn a_wheel_that_stops_while_the_other_turns_is_stuck_until_it_moves() {
        let mut h = WheelHealth::<f64>::default();
        let step = WheelTurn { left_rad: 0.0, right_rad: 0.063 };
        let became: u32 = (0..20).map(|_| u32::from(h.watch(&step, None))).sum();
        assert_eq!(became, 1);
        assert!(h.stuck[0] && !h.stuck[1]);
        let repaired = h.repair(&step, (0.31, 0.30), 1.6, 0.0);
        assert!((repaired.left_rad - 0.063 * 0.31 / 0.30).abs() < 1e-12);
        h.watch(&WheelTurn { left_rad: 0.06, right_rad: 0.063 }, None);
        assert!(!h.any_stuck());
        // Both wheels still: a standing car, nothing is stuck.
        let mut h = WheelHealth::<f64>::default();
        for _ in 0..100 {
            h.watch(&WheelTurn::<f64>::default(), None);
        }
        assert!(!h.any_stuck());
    }
}
