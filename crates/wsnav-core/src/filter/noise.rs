//! The gyro's white noise, learnt from its own samples: what the fused filter weights the gyro
//! by, and what adapters report.

use crate::real::{Real, sqrt};

/// A gyro's white noise, estimated from the log itself: the variance of second differences of
/// consecutive samples is `6 sigma^2` (the signal's own curvature over two sample periods is far
/// smaller), so no standstill is needed.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GyroNoise {
    /// White noise per sample, 1-sigma (rad/s).
    pub noise_radps: f64,
    /// Mean sample rate (Hz).
    pub rate_hz: f64,
    /// Samples the estimate is over.
    pub samples: u64,
}

impl GyroNoise {
    /// Its angle random walk over `duration_s` ([`crate::analysis::angle_random_walk_rad`]).
    pub fn angle_random_walk_rad(&self, duration_s: f64) -> f64 {
        crate::analysis::angle_random_walk_rad(self.noise_radps, self.rate_hz, duration_s)
    }
}

/// Samples after which the fused filter takes the learnt noise rather than the tuned one.
pub(crate) const SAMPLES_TO_TRUST: u64 = 200;

/// Streaming sums for [`GyroNoise`], in the filter's scalar `S`, and the angle random walk of
/// the estimate from them (computed where the sums change, at a gyro sample, not at every wheel
/// step that reads it; the estimate itself is computed where it is read, a run's summary, not
/// kept). A snapshot holds the sums only.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(
        from = "Sums<S>",
        into = "Sums<S>",
        bound(serialize = "S: Real + serde::Serialize", deserialize = "S: Real + serde::Deserialize<'de>")
    )
)]
pub(crate) struct GyroNoiseSums<S: Real = f64> {
    sums: Sums<S>,
    /// The angle random walk of [`Sums::estimate`] (rad^2/s), once [`SAMPLES_TO_TRUST`] samples
    /// were seen.
    random_walk_per_s: Option<S>,
}

/// In `f64` the sums of the squared second differences and of the intervals (s); in `f32` their
/// means (in `f32` a sum of a day's samples would round each new one to a fraction of itself).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
struct Sums<S: Real> {
    /// The last two samples (stamp, rate).
    last: [super::MaybeAt<S>; 2],
    second_differences_sq: S,
    intervals_s: S,
    n: u64,
}

impl<S: Real> Default for GyroNoiseSums<S> {
    fn default() -> Self {
        let sums = Sums {
            last: [super::MaybeAt::default(); 2],
            second_differences_sq: S::zero(),
            intervals_s: S::zero(),
            n: 0,
        };
        Self { sums, random_walk_per_s: None }
    }
}

impl<S: Real> From<Sums<S>> for GyroNoiseSums<S> {
    fn from(sums: Sums<S>) -> Self {
        let random_walk_per_s = (sums.n >= SAMPLES_TO_TRUST).then(|| {
            let (noise, rate) = sums.noise_and_rate();
            noise * noise / rate
        });
        Self { sums, random_walk_per_s }
    }
}

impl<S: Real> From<GyroNoiseSums<S>> for Sums<S> {
    fn from(sums: GyroNoiseSums<S>) -> Self {
        sums.sums
    }
}

impl<S: Real> GyroNoiseSums<S> {
    pub fn push(&mut self, stamp_ns: i64, rate_radps: S) {
        if self.sums.push(stamp_ns, rate_radps) {
            *self = Self::from(self.sums);
        }
    }

    pub fn estimate(&self) -> Option<GyroNoise> {
        self.sums.estimate()
    }

    /// The angle random walk of the estimate (rad^2/s), once [`SAMPLES_TO_TRUST`] were seen.
    pub fn random_walk_per_s(&self) -> Option<S> {
        self.random_walk_per_s
    }
}

impl<S: Real> Sums<S> {
    /// Add a sample; true when the sums changed.
    fn push(&mut self, stamp_ns: i64, rate_radps: S) -> bool {
        let mut changed = false;
        if let [Some((t1, r1)), Some((t2, r2))] = self.last.map(super::MaybeAt::get) {
            let (a, b) = (t2.saturating_sub(t1), stamp_ns.saturating_sub(t2));
            // Evenly spaced samples only (within 20 %): gaps are no measure of noise. (`|a - b|
            // <= a / 5` in integers is `5 |a - b| <= a`, without the product's overflow.)
            if a > 0 && b > 0 && (a - b).unsigned_abs() <= a.unsigned_abs() / 5 {
                let d = rate_radps - S::of(2.0) * r2 + r1;
                self.n += 1;
                if S::SINGLE {
                    let n = S::of_i64(i64::try_from(self.n).unwrap_or(i64::MAX));
                    self.second_differences_sq += (d * d - self.second_differences_sq) / n;
                    self.intervals_s += (S::seconds_of_ns(b) - self.intervals_s) / n;
                } else {
                    self.second_differences_sq += d * d;
                    self.intervals_s += S::seconds_of_ns(b);
                }
                changed = true;
            }
        }
        self.last = [self.last[1], super::MaybeAt::some(stamp_ns, rate_radps)];
        changed
    }

    /// The white noise per sample (rad/s) and the mean sample rate (Hz), from at least one
    /// sample.
    fn noise_and_rate(&self) -> (S, S) {
        if S::SINGLE {
            (sqrt(self.second_differences_sq / S::of(6.0)), S::one() / self.intervals_s)
        } else {
            let n = S::of_i64(i64::try_from(self.n).unwrap_or(i64::MAX));
            (sqrt(self.second_differences_sq / n / S::of(6.0)), n / self.intervals_s)
        }
    }

    fn estimate(&self) -> Option<GyroNoise> {
        (self.n >= 10).then(|| {
            let (noise, rate) = self.noise_and_rate();
            GyroNoise { noise_radps: noise.to_f64(), rate_hz: rate.to_f64(), samples: self.n }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Two intervals whose difference times five wraps an `i64` (to 4 ns here) are not evenly
    /// spaced: the spacing test takes no product.
    #[test]
    fn a_gap_near_the_stamps_range_is_not_even_spacing() {
        let mut sums = GyroNoiseSums::<f64>::default();
        for stamp_ns in [0, 10, 20 + 3_689_348_814_741_910_324] {
            sums.push(stamp_ns, 0.0);
        }
        assert_eq!(sums.sums.n, 0);
    }

    /// The f32 learner (running means) finds what the f64 one (sums) does, half a day of 100 Hz
    /// samples into a drive, where an f32 sum of the intervals (its ulp 3.9 ms at 40,000 s)
    /// would add each 10 ms as 11.7 ms.
    #[test]
    fn the_f32_gyro_noise_follows_the_f64_one_over_a_long_drive() {
        let mut rng = Rng::new(7);
        let (mut f64_sums, mut f32_sums) = (GyroNoiseSums::<f64>::default(), GyroNoiseSums::<f32>::default());
        let mut stamp_ns = 0_i64;
        for k in 0..4_000_000_u32 {
            stamp_ns += 10_000_000 + i64::from(k % 3) * 100_000;
            let rate = 0.1 * libm::sin(f64::from(k) * 1e-4) + 2e-3 * rng.normal();
            f64_sums.push(stamp_ns, rate);
            f32_sums.push(stamp_ns, rate as f32);
        }
        let (a, b) = (f64_sums.estimate().unwrap(), f32_sums.estimate().unwrap());
        assert_eq!(a.samples, b.samples);
        assert!((b.noise_radps / a.noise_radps - 1.0).abs() < 1e-3, "{b:?} against {a:?}");
        assert!((b.rate_hz / a.rate_hz - 1.0).abs() < 1e-4, "{b:?} against {a:?}");
        let (a, b) = (f64_sums.random_walk_per_s().unwrap(), f32_sums.random_walk_per_s().unwrap());
        assert!((f64::from(b) / a - 1.0).abs() < 2e-3, "{b} against {a}");
    }
}
