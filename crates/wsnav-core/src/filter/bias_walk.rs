//! The fused filter's gyro-bias random walk, matched to how its GNSS-aided bias estimate moves.
//!
//! The tuned walk (`process_gyro_bias_radps_per_sqrt_s`) decides how far an outage lets the
//! wheels' heading move the bias: too large, and the wheels' slow errors (bumps, crown, slip in
//! turns) are taken for bias; too small, and a wandering bias is not followed. Over a lag of
//! GNSS-aided driving a consistent filter's bias estimate moves by what its updates took off
//! its variance: `E[(b_end - b_start)^2] = P_start + Q L - P_end` (the corrections of a
//! consistent filter are uncorrelated, and the bias has no other dynamics). A walk tuned too
//! large makes corrections that chase noise and revert, a walk too small corrections that keep
//! one sign for as long as the filter lags, so the ratio of the two sides over a lag longer
//! than a few corrections says which (covariance matching on the state's corrections, as
//! Mohamed and Schwarz 1999 match Q to `K C K^T`). Without GNSS the bias moves by the wheels
//! alone: those lags are not used.

use crate::real::Real;

/// A sample is GNSS-aided when the last GNSS measurement is at most this old (ns).
pub(crate) const AIDED_WITHIN_NS: i64 = 1_500_000_000;
/// Spacing of the samples (ns).
const SPACING_NS: i64 = 5_000_000_000;
/// Samples kept: the lag is `LAG - 1` spacings (20 s).
const LAG: usize = 5;
/// Each lag moves the factor by this fraction of its ratio's excess over 1.
const GAIN: f64 = 0.1;
/// Bounds of the factor on the tuned variance: the walk between half and twice the tuned one.
/// Lower, the bias grew stiff enough that radii the tyre monitor reopened at a stop took the
/// whole heading disagreement at once (docs/fused.md).
const MIN_FACTOR: f64 = 0.25;
const MAX_FACTOR: f64 = 4.0;

/// One sample: the bias estimate (rad/s, `b/a`), its variance, the tuned walk's variance added
/// since the start at the factor then in force (in the filter's scalar), and the stamp (kept
/// apart, in [`BiasWalk::stamps_ns`]: beside three `f32` an `i64` would be padded to 24 B).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Sample<S> {
    bias: S,
    variance: S,
    added: S,
}

/// The learner; see the module docs.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(crate) struct BiasWalk<S: Real = f64> {
    samples: [Sample<S>; LAG],
    /// The samples' stamps (ns).
    stamps_ns: [i64; LAG],
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<LAG, _>"))]
    len: usize,
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::below::<LAG, _>"))]
    head: usize,
    /// The factor on the tuned walk's variance.
    factor: S,
}

impl<S: Real> Default for BiasWalk<S> {
    fn default() -> Self {
        let zero = Sample { bias: S::zero(), variance: S::zero(), added: S::zero() };
        Self { samples: [zero; LAG], stamps_ns: [0; LAG], len: 0, head: 0, factor: S::one() }
    }
}

impl<S: Real> BiasWalk<S> {
    /// The factor on the tuned walk's variance (1 until lags were seen).
    pub fn factor(&self) -> S {
        self.factor
    }

    /// The bias estimate `bias` (its variance `variance`) at `stamp_ns`, GNSS-aided or not;
    /// `tuned_per_s` is the tuned walk's variance per second. In the filter's scalar.
    pub fn push(&mut self, bias: S, variance: S, stamp_ns: i64, aided: bool, tuned_per_s: S) {
        if !aided || !bias.is_finite() || !variance.is_finite() {
            self.len = 0;
            return;
        }
        let (last, last_ns) =
            (self.samples[(self.head + LAG - 1) % LAG], self.stamps_ns[(self.head + LAG - 1) % LAG]);
        if self.len > 0 && stamp_ns.saturating_sub(last_ns) < SPACING_NS {
            return;
        }
        let added = if self.len > 0 {
            last.added + self.factor * tuned_per_s * S::of_i64(stamp_ns.saturating_sub(last_ns)) * S::of(1e-9)
        } else {
            S::zero()
        };
        let sample = Sample { bias, variance, added };
        if self.len >= LAG - 1 {
            // The sample `LAG - 1` spacings back (the k-th latest is at `head - k`).
            let first = self.samples[(self.head + 1) % LAG];
            let removed = first.variance + (added - first.added) - variance;
            if removed > S::zero() {
                let ratio = (bias - first.bias) * (bias - first.bias) / removed;
                self.factor = (self.factor * (S::one() + S::of(GAIN) * (ratio - S::one())))
                    .clamp(S::of(MIN_FACTOR), S::of(MAX_FACTOR));
            }
        }
        self.samples[self.head] = sample;
        self.stamps_ns[self.head] = stamp_ns;
        self.head = (self.head + 1) % LAG;
        self.len = (self.len + 1).min(LAG);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A scalar Kalman filter of a random-walk bias measured at 10 Hz, its walk the tuned one
    /// times the learner's factor: the factor goes to the true walk's share of the tuned one,
    /// read 15-30 % low (0.87 for the right walk, 2.2-3.1 for four times it: a lag of 20 s sees
    /// only part of a lagging filter's correlated corrections).
    fn learnt_factor(true_per_s: f64, tuned_per_s: f64, seed: u64) -> f64 {
        let (dt_s, r) = (0.1, 1e-6);
        let mut rng = Rng::new(seed);
        let mut learner = BiasWalk::<f64>::default();
        let (mut truth, mut estimate, mut p) = (0.0, 0.0, 1e-6);
        for k in 0..20_000_i64 {
            truth += libm::sqrt(true_per_s * dt_s) * rng.normal();
            p += learner.factor() * tuned_per_s * dt_s;
            let gain = p / (p + r);
            estimate += gain * (truth + libm::sqrt(r) * rng.normal() - estimate);
            p *= 1.0 - gain;
            if k % 5 == 0 {
                learner.push(estimate, p, k * 100_000_000, true, tuned_per_s);
            }
        }
        learner.factor()
    }

    #[test]
    fn the_walk_is_matched_to_the_estimates_moves() {
        let tuned = 2.5e-9; // (5e-5 rad/s)^2 per second
        for seed in 1..=3 {
            // A walk a fifth of the tuned one (in sigma): the factor goes down to its floor.
            let low = learnt_factor(tuned / 25.0, tuned, seed);
            assert!((MIN_FACTOR..0.3).contains(&low), "{low}");
            // Half the tuned variance: about a half.
            let half = learnt_factor(tuned / 2.0, tuned, seed);
            assert!((0.3..0.8).contains(&half), "{half}");
            // The tuned walk: the factor stays about 1.
            let right = learnt_factor(tuned, tuned, seed);
            assert!((0.5..2.0).contains(&right), "{right}");
            // A walk twice the tuned one (in sigma): up to about 4.
            let high = learnt_factor(4.0 * tuned, tuned, seed);
            assert!(high > 2.0, "{high}");
        }
    }

    #[test]
    fn unaided_stretches_are_not_used() {
        let mut learner = BiasWalk::<f64>::default();
        for k in 0..100_i64 {
            // Large moves of the bias without GNSS: the wheels' doing, not the walk's.
            learner.push(1e-3 * (k % 2) as f64, 1e-9, k * 5_000_000_000, false, 2.5e-9);
        }
        assert!((learner.factor() - 1.0).abs() < 1e-12);
    }
}
