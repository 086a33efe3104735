//! The wheel heading's process noise, matched to the GNSS course online.
//!
//! Tyre micro-slip and road texture make each rear wheel's rolling radius flicker: with a slip
//! noise of `k` (a fraction of speed) on each wheel and correlation time `tau`, the wheel yaw
//! rate carries a noise of about `sqrt(2) k v / track`, and the heading a random walk of
//! variance `4 tau (k v / track)^2` per second. That grows with speed and differs by tyre and
//! road by more than an order of magnitude (0.01-0.3 % slip: at 31 m/s the worst is ~0.1 rad/s
//! on a 1.4 m track), so no one density fits: the tuned one (`process_yaw_wheelspeed`) is right
//! for the paper's car, and on a rough highway lets the heading wander 0.15 rad between 1 Hz
//! fixes, which are then gated as outliers.
//!
//! Covariance matching: the course update's NIS has expectation 1 when its covariance is right.
//! A running mean of it (capped, so that one multipath velocity cannot run away with it) above
//! [`HIGH`] scales the yaw's process noise up, below [`LOW`] back down, never below the tuned
//! value. A consistent filter keeps the scale at 1, and with it every number it gave before.

/// Weight of each course NIS in the running mean (about ten updates of memory).
const WEIGHT: f64 = 0.05;
/// A course NIS counts at most this much (a multipath velocity, a gated course).
const NIS_CAP: f64 = 25.0;
/// The mean NIS above which the yaw process noise grows...
const HIGH: f64 = 4.0;
/// ...and below which it shrinks back towards the tuned density.
const LOW: f64 = 1.5;
/// Growth and shrinkage of the variance scale per course update.
const UP: f64 = 1.5;
const DOWN: f64 = 0.95;
/// The scale stays within this (the yaw noise density at most 30x the tuned one).
const MAX_SCALE: f64 = 900.0;

use crate::real::Real;

/// The variance scale of the wheel heading's process noise; see the module docs. In the
/// filter's scalar `S`.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct HeadingNoise<S = f64> {
    scale: S,
    mean_nis: S,
}

impl<S: Real> Default for HeadingNoise<S> {
    fn default() -> Self {
        Self { scale: S::one(), mean_nis: S::one() }
    }
}

impl<S: Real> HeadingNoise<S> {
    /// The factor on the tuned yaw process variance.
    pub fn scale(&self) -> S {
        self.scale
    }

    /// One course update's NIS (1 d.o.f.), accepted or gated.
    pub fn observe(&mut self, nis: S) {
        if !nis.is_finite() {
            return;
        }
        self.mean_nis += S::of(WEIGHT) * (nis.min(S::of(NIS_CAP)) - self.mean_nis);
        if self.mean_nis > S::of(HIGH) {
            self.scale = (self.scale * S::of(UP)).min(S::of(MAX_SCALE));
        } else if self.mean_nis < S::of(LOW) {
            self.scale = (self.scale * S::of(DOWN)).max(S::one());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_consistent_course_keeps_the_tuned_noise_and_a_noisy_one_opens_it_within_bounds() {
        let mut h = HeadingNoise::<f64>::default();
        // NIS of a consistent filter: chi-square(1) draws averaging 1 (here a fixed mix).
        for k in 0..1000 {
            h.observe([0.1, 0.5, 1.0, 2.4][k % 4]);
        }
        assert!((h.scale() - 1.0).abs() < 1e-12, "{}", h.scale());
        // Innovations 3x their sigma: the scale grows until it is capped or they fit.
        for _ in 0..50 {
            h.observe(9.0);
        }
        assert!(h.scale() > 100.0, "{}", h.scale());
        for _ in 0..200 {
            h.observe(100.0);
        }
        assert!((h.scale() - MAX_SCALE).abs() < 1e-9);
        // Consistent again: back to the tuned noise.
        for _ in 0..1000 {
            h.observe(0.2);
        }
        assert!((h.scale() - 1.0).abs() < 1e-12, "{}", h.scale());
        h.observe(f64::NAN);
        assert!((h.scale() - 1.0).abs() < 1e-12);
    }
}
