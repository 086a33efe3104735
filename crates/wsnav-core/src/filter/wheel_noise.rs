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
//! The quantisation cancels only on average over the fraction of a tick each wheel turns in a
//! lag (`tick^2 {a} (1 - {a})` per wheel): at a speed held steady to a tick per half second the
//! two lags' parts differ, by either sign (docs/fused.md measures it; not corrected here).
//!
//! One density per metre, though micro-slip's walk per metre grows with speed (`4 tau k^2 v /
//! track^2`, [`super::adaptive`]): a line `q0 + q1 v` fitted by the same matching (a least
//! squares of each pair's excess on its distance and `integral v ds`, whose regressors go as `v`
//! and `v^2` and are nearly collinear; or through the density of all pairs and of the slower
//! ones) left the random drives' median as it was and their p90 worse (docs/fused.md).
//!
//! Why not from the wheel-heading updates' innovations? At a half-second cadence their
//! variance is the quantisation's (a 100-tick wheel turns the heading in steps of 0.01 rad),
//! and the slip noise, two orders smaller per update, cannot be told from it: a filter that
//! matched its noise to those innovations kept the tuned density on every road.

use crate::real::{Real, sqrt};

/// Samples of `D` kept: the long lag is `LONG - 1` updates (4 s at the default 0.5 s).
const LONG: usize = 9;
/// Weight of each sample pair in the running means (a memory of about 200 windows, 100 s: long
/// lags overlap, so fewer pairs are independent, and a shorter memory left the estimate +-60 %).
const WEIGHT: f64 = 0.005;
/// The least number of pairs at or beyond `2 / WEIGHT` (the running means' memory in pairs).
const PAIRS_FULL: u32 = {
    let whole = (2.0 / WEIGHT) as u32;
    if (whole as f64) < 2.0 / WEIGHT { whole + 1 } else { whole }
};
/// Pairs before the estimate is used.
const MIN_PAIRS: u32 = 20;
/// A squared change counts at most this many times the running mean over its lag (a bump, a
/// slide: the gate's business, not the noise's).
const CAP: f64 = 25.0;

/// How many times the variance of a mean of squared random-walk changes over `LONG - 1`
/// samples, one pair starting at every sample, exceeds that of as many independent pairs: two
/// changes `k` samples apart share `1 - k / (LONG - 1)` of their lag, and the squares of
/// Gaussians correlated by `rho` by `rho^2`, so `1 + 2 sum_k (1 - k / (LONG - 1))^2` (5.375).
const LONG_LAG_OVERLAP: f64 = {
    let lag = (LONG - 1) as f64;
    let mut sum = 1.0;
    let mut k = 1;
    while k < LONG - 1 {
        let rho = 1.0 - k as f64 / lag;
        sum += 2.0 * rho * rho;
        k += 1;
    }
    sum
};

/// One sample of the difference: `D` (rad), the distance driven (m) and the time (s) on the
/// stamps' clock; in `f32` each from the learner's origin ([`LIMITS`]).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Sample<S> {
    difference_rad: S,
    distance_m: S,
    time_s: S,
}

/// In `f32` the difference and the distance are kept from an origin that moves with them, and
/// the time from a base stamp: each moves onto the latest value when that is further than this
/// from it (rad, m, s), so that the lags' differences keep f32's precision however long the
/// drive. In `f64` the origin stays at the start (the base stamp zero): the samples are the
/// values themselves.
const LIMITS: [f64; 3] = [1.0, 256.0, 64.0];

/// Running means over the sample pairs of one lag.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Lag<S> {
    squared_rad2: S,
    distance_m: S,
    time_s: S,
}

impl<S: Real> Lag<S> {
    fn add(&mut self, a: &Sample<S>, b: &Sample<S>, weight: S) {
        let d = b.difference_rad - a.difference_rad;
        let squared =
            if self.squared_rad2 > S::zero() { (d * d).min(S::of(CAP) * self.squared_rad2) } else { d * d };
        self.squared_rad2 += weight * (squared - self.squared_rad2);
        self.distance_m += weight * ((b.distance_m - a.distance_m) - self.distance_m);
        self.time_s += weight * ((b.time_s - a.time_s) - self.time_s);
    }
}

/// The learner; see the module docs. In the filter's scalar `S` (`f32`: from an origin,
/// [`LIMITS`]). It keeps `D` and the distance driven as they grow, step by step
/// ([`WheelNoise::add`]), and takes a sample of them at a wheel-heading update.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(crate) struct WheelNoise<S: Real = f64> {
    samples: [Sample<S>; LONG],
    /// What the wheels turned beyond the gyro (rad), never corrected, and the distance driven
    /// (m), since the start (in `f32` from the origin).
    now: [S; 2],
    /// The stamp the samples' times are from (ns): zero in f64.
    base_ns: i64,
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<LONG, _>"))]
    len: usize,
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::below::<LONG, _>"))]
    head: usize,
    short: Lag<S>,
    long: Lag<S>,
    pairs: u32,
}

impl<S: Real> Default for WheelNoise<S> {
    fn default() -> Self {
        let zero = Sample { difference_rad: S::zero(), distance_m: S::zero(), time_s: S::zero() };
        let lag = Lag { squared_rad2: S::zero(), distance_m: S::zero(), time_s: S::zero() };
        Self {
            samples: [zero; LONG],
            now: [S::zero(); 2],
            base_ns: 0,
            len: 0,
            head: 0,
            short: lag,
            long: lag,
            pairs: 0,
        }
    }
}

impl<S: Real> WheelNoise<S> {
    /// Forget the samples (the difference was restarted: a gap, a fault), keeping the means.
    pub fn break_chain(&mut self) {
        self.len = 0;
    }

    /// A wheel step's part of `D` (what the wheels turned beyond the gyro, rad) and its distance
    /// (m, unsigned). In `f32`, `D` or the distance further than four times its [`LIMITS`] from
    /// the origin moves it (the samples with it) onto the value now: an `f32` sum far from its
    /// origin would round the steps away (a stretch without wheel-heading updates, a gyro fault).
    #[inline]
    pub fn add(&mut self, increment_rad: S, distance_m: S) {
        self.now[0] += increment_rad;
        self.now[1] += distance_m.abs();
        if S::SINGLE {
            for (c, limit) in LIMITS[..2].iter().enumerate() {
                if self.now[c].abs() > S::of(4.0 * limit) {
                    self.move_origin(c);
                }
            }
        }
    }

    /// `f32`: the origin of `D` (`c` 0) or of the distance (1) onto the value now.
    #[cold]
    fn move_origin(&mut self, c: usize) {
        let shift = self.now[c];
        for k in 1..=self.len {
            let e = &mut self.samples[(self.head + LONG - k) % LONG];
            if c == 0 {
                e.difference_rad -= shift;
            } else {
                e.distance_m -= shift;
            }
        }
        self.now[c] = S::zero();
    }

    /// A sample of `D` and the distance driven at a wheel-heading update at `stamp_ns`, while
    /// the car moves.
    pub fn push(&mut self, stamp_ns: i64) {
        let mut time_s = S::seconds_of_ns(stamp_ns.saturating_sub(self.base_ns));
        if S::SINGLE {
            if self.len == 0 {
                // No samples to keep: the origins onto this one.
                self.now = [S::zero(); 2];
                self.base_ns = stamp_ns;
                time_s = S::zero();
            } else {
                for (c, &limit) in LIMITS[..2].iter().enumerate() {
                    if self.now[c].abs() > S::of(limit) {
                        self.move_origin(c);
                    }
                }
                if time_s.abs() > S::of(LIMITS[2]) {
                    for k in 1..=self.len {
                        self.samples[(self.head + LONG - k) % LONG].time_s -= time_s;
                    }
                    self.base_ns = stamp_ns;
                    time_s = S::zero();
                }
            }
        }
        let sample = Sample { difference_rad: self.now[0], distance_m: self.now[1], time_s };
        if self.len >= 1 {
            let weight = S::of(WEIGHT).max(S::one() / S::of_i64(i64::from(self.pairs) + 1));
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
    /// (`gyro_rad2_per_s`), once enough pairs were seen; at least `floor`, and at least what
    /// the pairs seen can resolve ([`WheelNoise::resolution_rad2`]).
    pub fn variance_per_m(&self, gyro_rad2_per_s: S, floor: S) -> Option<S> {
        let metres = self.long.distance_m - self.short.distance_m;
        if self.pairs < MIN_PAIRS || metres <= S::one() {
            return None;
        }
        let excess = (self.long.squared_rad2 - self.short.squared_rad2)
            - gyro_rad2_per_s * (self.long.time_s - self.short.time_s);
        Some((excess.max(self.resolution_rad2()) / metres).max(floor))
    }

    /// The 1-sigma of the excess (rad^2): each mean of squared Gaussian changes is off by
    /// `sqrt(2 / n)` of itself over `n` independent pairs (the running means remember about
    /// `2 / WEIGHT` pairs), and the long lags, one starting at every sample, overlap: their
    /// squares' mean varies [`LONG_LAG_OVERLAP`] times as much. Where the wheels' part is
    /// smaller than this (a quiet road under a noisy gyro: the gyro's part, taken off, dwarfs
    /// it), the excess is as often below zero as not, and a density clamped to the floor would
    /// trust the wheels without limit; the wheels are taken as noisy as the data cannot
    /// exclude instead.
    fn resolution_rad2(&self) -> S {
        let n = pairs_counted::<S>(self.pairs);
        let long = self.long.squared_rad2 * sqrt(S::of(2.0 * LONG_LAG_OVERLAP) / n);
        let short = self.short.squared_rad2 * sqrt(S::of(2.0) / n);
        sqrt(long * long + short * short)
    }
}

/// The pairs [`WheelNoise::resolution_rad2`] counts, `min(pairs, 2 / WEIGHT)`, by an integer
/// compare against [`PAIRS_FULL`]: the same value in `S` (in f32 with no software `f64`).
fn pairs_counted<S: Real>(pairs: u32) -> S {
    if pairs < PAIRS_FULL { S::of_i64(i64::from(pairs)) } else { S::of(2.0 / WEIGHT) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The count of pairs by the integer cap is the `f64` minimum's, in `f64` and rounded in f32.
    #[test]
    fn the_pairs_cap_in_integers_is_the_f64_minimum() {
        for pairs in (0..2000).chain([u32::MAX - 1, u32::MAX]) {
            let min = f64::from(pairs).min(2.0 / WEIGHT);
            assert_eq!(pairs_counted::<f64>(pairs).to_bits(), min.to_bits(), "{pairs}");
            assert_eq!(pairs_counted::<f32>(pairs).to_bits(), f32::of(min).to_bits(), "{pairs}");
        }
    }
    use crate::rng::Rng;

    /// Feeds `noise` the change of `D` and of the distance since the last call (`last`) as ten
    /// wheel steps, then a sample at `time_s`.
    fn feed<S: Real>(noise: &mut WheelNoise<S>, last: &mut [f64; 2], d: f64, distance: f64, time_s: f64) {
        let (dd, ds) = ((d - last[0]) / 10.0, (distance - last[1]) / 10.0);
        for _ in 0..10 {
            noise.add(S::of(dd), S::of(ds));
        }
        *last = [d, distance];
        noise.push((time_s * 1e9).round() as i64);
    }

    #[test]
    fn a_random_walk_under_quantisation_is_found_per_metre() {
        // Wheels with 2e-6 rad^2/m at 10 m/s, a gyro with 1e-6 rad^2/s, a quantisation of
        // 0.005 rad on every sample (far larger than a half second's walk, 1.05e-5 rad^2).
        let (q_w, q_g, quantum) = (2e-6, 1e-6, 0.005);
        let mut rng = Rng::new(3);
        let mut noise = WheelNoise::<f64>::default();
        let (mut walk, mut distance, mut time) = (0.0, 0.0, 0.0);
        let mut last = [0.0; 2];
        // The running estimate over 100 s of windows is noisy (long lags overlap): its mean over
        // the drive is the density.
        let (mut sum, mut n) = (0.0, 0.0);
        for k in 0..40_000 {
            walk += libm::sqrt(q_w * 5.0 + q_g * 0.5) * rng.normal();
            distance += 5.0;
            time += 0.5;
            let d = walk + quantum * rng.uniform_in(-0.5, 0.5) * libm::sqrt(12.0);
            feed(&mut noise, &mut last, d, distance, time);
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
        let mut quiet = WheelNoise::<f64>::default();
        let mut last = [0.0; 2];
        for k in 0..1000 {
            let d = quantum * rng.uniform_in(-0.5, 0.5);
            feed(&mut quiet, &mut last, d, 5.0 * f64::from(k), 0.5 * f64::from(k));
        }
        assert!(quiet.variance_per_m(0.0, 1e-9).unwrap() < 0.2 * q_w);
    }

    /// Wheels without slip under a noisy gyro: the wheels' part is far below what the pairs can
    /// resolve once the gyro's is taken off, so the excess is as often below zero as not. The
    /// density is then what the data cannot exclude, never the floor (which would trust the
    /// wheels without limit), and still well below the gyro's own noise per metre.
    #[test]
    fn an_unresolved_density_is_the_resolution_not_the_floor() {
        let (q_g, speed_mps, floor) = (1e-4, 10.0, 1e-10);
        let mut rng = Rng::new(11);
        let mut noise = WheelNoise::<f64>::default();
        let (mut walk, mut distance, mut time) = (0.0, 0.0, 0.0);
        let (mut lowest, mut highest, mut below_zero) = (f64::INFINITY, 0.0_f64, 0);
        let mut last = [0.0; 2];
        for k in 0..20_000 {
            walk += libm::sqrt(q_g * 0.5) * rng.normal();
            distance += 0.5 * speed_mps;
            time += 0.5;
            feed(&mut noise, &mut last, walk, distance, time);
            if k >= 1000 && k % 20 == 0 {
                let metres = (noise.long.distance_m - noise.short.distance_m).to_f64();
                let excess = (noise.long.squared_rad2 - noise.short.squared_rad2).to_f64()
                    - q_g * (noise.long.time_s - noise.short.time_s).to_f64();
                below_zero += usize::from(excess < 0.0);
                let density = noise.variance_per_m(q_g, floor).unwrap();
                assert!(density >= noise.resolution_rad2() / metres, "{density} at {k}");
                (lowest, highest) = (lowest.min(density), highest.max(density));
            }
        }
        // The clamp this replaces: a negative excess gave the floor.
        assert!(below_zero > 100, "the excess was below zero {below_zero} times of 950");
        assert!(lowest > 1e3 * floor, "{lowest}");
        assert!(highest < q_g / speed_mps, "{highest} against the gyro's {} per metre", q_g / speed_mps);
    }

    /// In f32, a day into a drive and over 20 km (the cumulative values far past f32's
    /// millimetres), the learner finds what the f64 one does: its samples are kept from an
    /// origin that moves with them.
    #[test]
    fn the_f32_learner_follows_the_f64_one_far_into_a_drive() {
        let mut rng = Rng::new(5);
        let (mut f64_noise, mut f32_noise) = (WheelNoise::<f64>::default(), WheelNoise::<f32>::default());
        let (mut walk, mut distance, mut time) = (3.0, 0.0, 86_400.0);
        let (mut last64, mut last32) = ([3.0, 0.0], [3.0, 0.0]);
        for k in 0..4_000 {
            walk += libm::sqrt(2e-6 * 5.0 + 1e-6 * 0.5) * rng.normal();
            distance += 5.0;
            time += 0.5;
            let d = walk + 0.005 * rng.uniform_in(-0.5, 0.5) * libm::sqrt(12.0);
            feed(&mut f64_noise, &mut last64, d, distance, time);
            feed(&mut f32_noise, &mut last32, d, distance, time);
            if k % 1000 == 999 {
                f64_noise.break_chain();
                f32_noise.break_chain();
            }
            if k >= 100 {
                let (a, b) = (f64_noise.variance_per_m(1e-6, 1e-12), f32_noise.variance_per_m(1e-6, 1e-12));
                let (a, b) = (a.unwrap(), f64::from(b.unwrap()));
                assert!((b / a - 1.0).abs() < 1e-3, "{k}: f32 {b} against f64 {a}");
            }
        }
    }
}
