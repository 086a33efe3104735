//! The gyro's white noise, learnt from its own samples: what the fused filter weights the gyro
//! by, and what adapters report.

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

/// Streaming sums for [`GyroNoise`].
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct GyroNoiseSums {
    /// The last two samples (stamp, rate).
    last: [Option<(i64, f64)>; 2],
    second_differences_sq: f64,
    intervals_s: f64,
    n: u64,
}

impl GyroNoiseSums {
    pub fn push(&mut self, stamp_ns: i64, rate_radps: f64) {
        if let [Some((t1, r1)), Some((t2, r2))] = self.last {
            let (a, b) = (t2.saturating_sub(t1), stamp_ns.saturating_sub(t2));
            // Evenly spaced samples only (within 20 %): gaps are no measure of noise.
            if a > 0 && b > 0 && (a - b).abs() * 5 <= a {
                let d = rate_radps - 2.0 * r2 + r1;
                self.second_differences_sq += d * d;
                self.intervals_s += b as f64 * 1e-9;
                self.n += 1;
            }
        }
        self.last = [self.last[1], Some((stamp_ns, rate_radps))];
    }

    pub fn estimate(&self) -> Option<GyroNoise> {
        (self.n >= 10).then(|| GyroNoise {
            noise_radps: libm::sqrt(self.second_differences_sq / self.n as f64 / 6.0),
            rate_hz: self.n as f64 / self.intervals_s,
            samples: self.n,
        })
    }
}
