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

/// Streaming sums for [`GyroNoise`], and the angle random walk of the estimate from them
/// (computed where the sums change, at a gyro sample, not at every wheel step that reads it: on
/// a single-precision FPU its `f64` square root and divisions are software routines; the
/// estimate itself is computed where it is read, a run's summary, not kept). A snapshot holds
/// the sums only.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(from = "Sums", into = "Sums")
)]
pub(crate) struct GyroNoiseSums {
    sums: Sums,
    /// The angle random walk of [`Sums::estimate`] (rad^2/s), once [`SAMPLES_TO_TRUST`] samples
    /// were seen.
    random_walk_per_s: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Sums {
    /// The last two samples (stamp, rate).
    last: [super::MaybeAt; 2],
    second_differences_sq: f64,
    intervals_s: f64,
    n: u64,
}

impl From<Sums> for GyroNoiseSums {
    fn from(sums: Sums) -> Self {
        let estimate = sums.estimate();
        let random_walk_per_s = estimate
            .filter(|n| n.samples >= SAMPLES_TO_TRUST)
            .map(|n| n.noise_radps * n.noise_radps / n.rate_hz);
        Self { sums, random_walk_per_s }
    }
}

impl From<GyroNoiseSums> for Sums {
    fn from(sums: GyroNoiseSums) -> Self {
        sums.sums
    }
}

impl GyroNoiseSums {
    pub fn push(&mut self, stamp_ns: i64, rate_radps: f64) {
        if self.sums.push(stamp_ns, rate_radps) {
            *self = Self::from(self.sums);
        }
    }

    pub fn estimate(&self) -> Option<GyroNoise> {
        self.sums.estimate()
    }

    /// The angle random walk of the estimate (rad^2/s), once [`SAMPLES_TO_TRUST`] were seen.
    pub fn random_walk_per_s(&self) -> Option<f64> {
        self.random_walk_per_s
    }
}

impl Sums {
    /// Add a sample; true when the sums changed.
    fn push(&mut self, stamp_ns: i64, rate_radps: f64) -> bool {
        let mut changed = false;
        if let [Some((t1, r1)), Some((t2, r2))] = self.last.map(super::MaybeAt::get) {
            let (a, b) = (t2.saturating_sub(t1), stamp_ns.saturating_sub(t2));
            // Evenly spaced samples only (within 20 %): gaps are no measure of noise.
            if a > 0 && b > 0 && (a - b).abs() * 5 <= a {
                let d = rate_radps - 2.0 * r2 + r1;
                self.second_differences_sq += d * d;
                self.intervals_s += b as f64 * 1e-9;
                self.n += 1;
                changed = true;
            }
        }
        self.last = [self.last[1], super::MaybeAt::some(stamp_ns, rate_radps)];
        changed
    }

    fn estimate(&self) -> Option<GyroNoise> {
        (self.n >= 10).then(|| GyroNoise {
            noise_radps: libm::sqrt(self.second_differences_sq / self.n as f64 / 6.0),
            rate_hz: self.n as f64 / self.intervals_s,
            samples: self.n,
        })
    }
}
