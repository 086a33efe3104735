//! The fused filter's wheel-heading noise, learnt from how the wheels' and the gyro's headings
//! drift apart (the structure function of their difference, as an Allan variance
//! characterises a gyro).
//!
//! Let `D(t)` be the heading the wheels turned (eq. 26) minus the heading the corrected gyro
//! turned (eq. 39-41), integrated since the start with the current calibration, never
//! corrected. Over a lag `L` it changes by the two sources' random walks, `(q_w s + q_g L)`
//! for `s` metres driven, plus the wheels' quantisation at both ends (`2 R_q`, whatever the
//! lag: it does not accumulate, paper section 3), plus calibration errors (bias times `L`,
//! radii difference times the distance: second order over a few seconds). So the mean squared
//! change over a long lag minus that over a short one is `q_w (s_L - s_l) + q_g (L - l)`: the
//! quantisation cancels, the gyro's part is known from its own samples ([`super::noise`]), and
//! what is left is the wheels' density per metre, `q_w` (micro-slip, road texture, bumps).
//!
//! Why not from the wheel-heading updates' innovations? At a half-second cadence their
//! variance is the quantisation's (a 100-tick wheel turns the heading in steps of 0.01 rad),
//! and the slip noise, two orders smaller per update, cannot be told from it: a filter that
//! matched its noise to those innovations kept the tuned density on every road.

/// Samples of `D` kept: the long lag is `LONG - 1` updates (4 s at the default 0.5 s).
const LONG: usize = 9;
/// Weight of each sample pair in the running means (a memory of about 200 windows, 100 s: long
/// lags overlap, so fewer pairs are independent, and a shorter memory left the estimate +-60 %).
const WEIGHT: f64 = 0.005;
/// Pairs before the estimate is used.
const MIN_PAIRS: u32 = 20;
/// A squared change counts at most this many times the running mean over its lag (a bump, a
/// slide: the gate's business, not the noise's).
const CAP: f64 = 25.0;

/// One sample of the difference: `D` (rad), the distance driven (m) and the time (s) since
/// the filter started.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Sample {
    difference_rad: f64,
    distance_m: f64,
    time_s: f64,
}

/// Running means over the sample pairs of one lag.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Lag {
    squared_rad2: f64,
    distance_m: f64,
    time_s: f64,
}

impl Lag {
    fn add(&mut self, a: &Sample, b: &Sample, weight: f64) {
        let d = b.difference_rad - a.difference_rad;
        let squared = if self.squared_rad2 > 0.0 { (d * d).min(CAP * self.squared_rad2) } else { d * d };
        self.squared_rad2 += weight * (squared - self.squared_rad2);
        self.distance_m += weight * ((b.distance_m - a.distance_m) - self.distance_m);
        self.time_s += weight * ((b.time_s - a.time_s) - self.time_s);
    }
}

/// The learner; see the module docs.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct WheelNoise {
    samples: [Sample; LONG],
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<LONG, _>"))]
    len: usize,
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::below::<LONG, _>"))]
    head: usize,
    short: Lag,
    long: Lag,
    pairs: u32,
}

impl WheelNoise {
    /// Forget the samples (the difference was restarted: a gap, a fault), keeping the means.
    pub fn break_chain(&mut self) {
        self.len = 0;
    }

    /// A sample of `D` at a wheel-heading update, while the car moves.
    pub fn push(&mut self, difference_rad: f64, distance_m: f64, time_s: f64) {
        let sample = Sample { difference_rad, distance_m, time_s };
        if self.len >= 1 {
            let weight = WEIGHT.max(1.0 / f64::from(self.pairs + 1));
            let last = self.samples[(self.head + LONG - 1) % LONG];
            if self.len >= LONG - 1 {
                let oldest = self.samples[(self.head + LONG - (LONG - 1)) % LONG];
                self.long.add(&oldest, &sample, weight);
                self.short.add(&last, &sample, weight);
                self.pairs = self.pairs.saturating_add(1);
            }
        }
        self.samples[self.head] = sample;
        self.head = (self.head + 1) % LONG;
        self.len = (self.len + 1).min(LONG);
    }

    /// The wheels' heading variance per metre driven (rad^2/m), given the gyro's per second
    /// (`gyro_rad2_per_s`), once enough pairs were seen; at least `floor`.
    pub fn variance_per_m(&self, gyro_rad2_per_s: f64, floor: f64) -> Option<f64> {
        let metres = self.long.distance_m - self.short.distance_m;
        if self.pairs < MIN_PAIRS || metres <= 1.0 {
            return None;
        }
        let excess = self.long.squared_rad2
            - self.short.squared_rad2
            - gyro_rad2_per_s * (self.long.time_s - self.short.time_s);
        Some((excess / metres).max(floor))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn a_random_walk_under_quantisation_is_found_per_metre() {
        // Wheels with 2e-6 rad^2/m at 10 m/s, a gyro with 1e-6 rad^2/s, a quantisation of
        // 0.005 rad on every sample (far larger than a half second's walk, 1.05e-5 rad^2).
        let (q_w, q_g, quantum) = (2e-6, 1e-6, 0.005);
        let mut rng = Rng::new(3);
        let mut noise = WheelNoise::default();
        let (mut walk, mut distance, mut time) = (0.0, 0.0, 0.0);
        // The running estimate over 100 s of windows is noisy (long lags overlap): its mean over
        // the drive is the density.
        let (mut sum, mut n) = (0.0, 0.0);
        for k in 0..40_000 {
            walk += libm::sqrt(q_w * 5.0 + q_g * 0.5) * rng.normal();
            distance += 5.0;
            time += 0.5;
            noise.push(walk + quantum * rng.uniform_in(-0.5, 0.5) * libm::sqrt(12.0), distance, time);
            if k >= 1000 && k % 50 == 0 {
                sum += noise.variance_per_m(q_g, 1e-9).unwrap();
                n += 1.0;
            }
        }
        let learnt = sum / n;
        assert!((learnt / q_w - 1.0).abs() < 0.1, "{learnt} against {q_w}");
        let now = noise.variance_per_m(q_g, 1e-9).unwrap();
        assert!((now / q_w - 1.0).abs() < 0.7, "{now} against {q_w}");
        // Without the gyro's part taken off, the wheels look worse by it.
        assert!(noise.variance_per_m(0.0, 1e-9).unwrap() > now);
        // A quiet road: the floor.
        let mut quiet = WheelNoise::default();
        for k in 0..1000 {
            quiet.push(quantum * rng.uniform_in(-0.5, 0.5), 5.0 * f64::from(k), 0.5 * f64::from(k));
        }
        assert!(quiet.variance_per_m(0.0, 1e-9).unwrap() < 0.2 * q_w);
    }
}
