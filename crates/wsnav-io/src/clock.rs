//! The clock offset between the wheels and the GNSS, estimated by cross-correlating wheel speed
//! with GNSS speed over the log (sans IO: series in, an [`OffsetEstimate`] out).
//!
//! Convention: `GNSS time = wheel time + offset`. Between a candump log (its own clock, often
//! time since boot) and NMEA (UTC) the offset is mostly the difference of the clocks; on one
//! clock (an MCAP log) it is the GNSS latency relative to the wheels (positive: the GNSS speed
//! is late); either way it is the shift that lines the two speeds up, so both parts are
//! estimated together and cannot be told apart.
//!
//! Method. The wheel speed is the mean of the two wheels (magnitude; rates and angles at the
//! nominal radius), kept as distance and compared as the distance over a centred 0.1 s window
//! (quantised encoder angles need the window; a centred box delays nothing); the GNSS speed is
//! the magnitude of each velocity.
//! 1. coarse: the normalised correlation of the two accelerations (central differences over
//!    [`OffsetOptions::window_s`], which ignore the wheels' scale error from the nominal radius),
//!    both on a uniform grid (0.1 s, or coarser for long logs with wide search ranges), at every
//!    lag in the search range (the spans' overlap for two clocks, +-60 s on one clock). Peaks
//!    within 0.01 of the best are ties (a loop driven lap after lap at the same speeds): on one
//!    clock the one nearest zero is taken (and the estimate says `ambiguous`), on two it is an
//!    error;
//! 2. fine: around the coarse peak, GNSS speed = scale x wheel speed at `epoch - offset`, by
//!    least squares with a free scale at every GNSS epoch, lags 2 ms apart, and the vertex of a
//!    parabola fitted to the mean squared residual within 60 ms of the best lag (the residual
//!    ripples on the scale of the sample spacing). Only every fourth lag is scanned first, then
//!    every lag within 0.1 s of the best of those (the whole range if the best lands near that
//!    window's edge): the same best lag and parabola at about half the cost.
//!
//! Confidence: a block jackknife (the fine step repeated with each tenth of the log left out)
//! gives the 1-sigma of the offset; the residual, the scale, the peak acceleration correlation
//! and the best correlation more than 2 s away from the peak are reported beside it.
//!
//! A log too short (overlap under [`OffsetOptions::min_overlap_s`]), too steady (GNSS
//! acceleration with a standard deviation under 0.05 m/s^2: a drive at constant speed gives
//! nothing to line up), whose speeds do not match (peak correlation under 0.5) or, on two
//! clocks, that fits two offsets alike, is an error ([`ClockError`]) that says which.

use core::fmt;

use wsnav_core::measurement::{Measurement, Stamped, WheelSample};

/// Lag step of the fine search (s).
const FINE_STEP_S: f64 = 0.002;
/// Half-width of the fine search around the coarse peak (s).
const FINE_HALF_S: f64 = 0.25;
/// Blocks of the jackknife.
const JACKKNIFE_BLOCKS: usize = 10;
/// Below this standard deviation of the GNSS acceleration (m/s^2), a log is too steady.
const MIN_ACCEL_STD: f64 = 0.05;
/// Below this peak correlation, the speeds do not match.
const MIN_PEAK: f64 = 0.5;
/// Products the coarse search may take (lags x cells); a longer log or wider range gets a
/// coarser grid.
const COARSE_BUDGET: f64 = 1e7;
/// GNSS epochs the fine search takes at most (every k-th beyond): 6000 give the offset of an
/// hour-long log to a fraction of a millisecond.
const FINE_EPOCHS: usize = 6000;
/// Peaks within this of the best correlation are ties.
const TIE: f64 = 0.01;
/// On two clocks, a fit whose residual exceeds this (m/s) plus [`POOR_FIT_NOISES`] times the
/// GNSS speed's own noise is refused: the lever arm in turns and wheel slip leave a tenth or two
/// of a m/s, a wrong offset metres per second (the RAV4 pair: 0.066 m/s aligned, 1.9 m/s at an
/// offset 34 s wrong).
const POOR_FIT_MPS: f64 = 0.3;
/// See [`POOR_FIT_MPS`].
const POOR_FIT_NOISES: f64 = 5.0;
/// On one clock, a tie whose nearest-zero peak is within this (s) of zero is a GNSS latency, the
/// others a lap away: not a doubt worth saying (a loop driven lap after lap, a simulated drive).
const PLAUSIBLE_LATENCY_S: f64 = 1.0;

/// The wheel distance is kept every this (ns) at least.
const DISTANCE_STEP_NS: i64 = 20_000_000;
/// The wheel speed compared is the distance over this window (s), centred: quantised encoder
/// angles (a tick or none a millisecond) need it, and a centred box delays nothing.
const SPEED_WINDOW_S: f64 = 0.2;
/// Samples further apart than this (ns) are a gap: no distance is counted across it.
const GAP_NS: i64 = 500_000_000;

/// (stamp ns, value) pairs.
pub type Points = Vec<(i64, f64)>;

/// Wheel and GNSS speed over a log, as the estimator takes them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpeedSeries {
    nominal_radius_m: f64,
    /// Wheel distance (m, unsigned: the integral of the speed's magnitude): (stamp ns, m), at
    /// least [`DISTANCE_STEP_NS`] apart.
    distance: Vec<(i64, f64)>,
    /// GNSS speed (m/s): (stamp ns, speed).
    gnss: Vec<(i64, f64)>,
    /// The latest wheel sample: (stamp, speed m/s or NaN, angles) and the distance at it.
    last: Option<(i64, f64, f64, f64)>,
    total_m: f64,
}

impl SpeedSeries {
    /// An empty series; rates and angles are taken at `nominal_radius_m`.
    pub fn new(nominal_radius_m: f64) -> Self {
        Self { nominal_radius_m, ..Self::default() }
    }

    /// Add a measurement: wheel samples (as distance) and GNSS velocities (as speed) are kept,
    /// the rest ignored; non-finite values are dropped. Measurements in stamp order.
    pub fn push(&mut self, m: &Stamped<Measurement>) {
        match m.value {
            Measurement::Wheels(w) => {
                let r = self.nominal_radius_m;
                let (speed, left, right) = match w {
                    WheelSample::Speeds { left_mps, right_mps } => {
                        (f64::midpoint(left_mps, right_mps).abs(), 0.0, 0.0)
                    }
                    WheelSample::Rates { left_radps, right_radps } => {
                        (f64::midpoint(left_radps, right_radps).abs() * r, 0.0, 0.0)
                    }
                    WheelSample::Angles { left_rad, right_rad } => (f64::NAN, left_rad, right_rad),
                };
                if !(left.is_finite() && right.is_finite()) || !(speed.is_finite() || speed.is_nan()) {
                    return;
                }
                let t = m.stamp_ns;
                if let Some((t0, v0, l0, r0)) = self.last {
                    if t <= t0 {
                        return;
                    }
                    if t - t0 < GAP_NS {
                        let dt = (t - t0) as f64 * 1e-9;
                        let step = if speed.is_nan() {
                            (f64::midpoint(left - l0, right - r0) * r).abs()
                        } else if v0.is_finite() {
                            f64::midpoint(v0, speed) * dt
                        } else {
                            0.0
                        };
                        if step.is_finite() {
                            self.total_m += step;
                        }
                    }
                }
                self.last = Some((t, speed, left, right));
                if self.distance.last().is_none_or(|&(tl, _)| t - tl >= DISTANCE_STEP_NS) {
                    self.distance.push((t, self.total_m));
                }
            }
            Measurement::GnssVelocity(v) => self.push_gnss(m.stamp_ns, v.east_mps.hypot(v.north_mps)),
            Measurement::GnssSpeed(v) => self.push_gnss(m.stamp_ns, v.speed_mps),
            _ => {}
        }
    }

    fn push_gnss(&mut self, stamp_ns: i64, speed_mps: f64) {
        if speed_mps.is_finite() && self.gnss.last().is_none_or(|&(t, _)| stamp_ns > t) {
            self.gnss.push((stamp_ns, speed_mps));
        }
    }

    /// The wheel speeds (stamp ns, m/s: distance over a centred 0.1 s window) and the GNSS
    /// speeds (stamp ns, m/s).
    pub fn series(&self) -> (Points, &[(i64, f64)]) {
        let mut d = self.distance.clone();
        if let Some((t, ..)) = self.last
            && d.last().is_some_and(|&(tl, _)| tl < t)
        {
            d.push((t, self.total_m));
        }
        let rel = Rel::new(&d);
        let half = SPEED_WINDOW_S / 2.0;
        let (mut h1, mut h2) = (0, 0);
        let speeds = rel
            .t
            .iter()
            .zip(&d)
            .filter_map(|(&t, &(stamp, _))| {
                let a = rel.at(t - half, &mut h1, GAP_NS as f64 * 1e-9)?;
                let b = rel.at(t + half, &mut h2, GAP_NS as f64 * 1e-9)?;
                Some((stamp, (b - a) / SPEED_WINDOW_S))
            })
            .collect();
        (speeds, &self.gnss)
    }
}

/// Where to search and what to require.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OffsetOptions {
    /// Search offsets within +-this (s) of zero; `None`: every offset at which the two series
    /// overlap by at least `min_overlap_s` (two unrelated clocks).
    pub max_abs_offset_s: Option<f64>,
    /// The overlap needed (s).
    pub min_overlap_s: f64,
    /// The differentiation window (s).
    pub window_s: f64,
}

impl OffsetOptions {
    /// Two unrelated clocks (a candump log and NMEA): every overlapping offset.
    pub fn two_clocks() -> Self {
        Self { max_abs_offset_s: None, min_overlap_s: 20.0, window_s: 1.0 }
    }

    /// One clock (an MCAP log): the GNSS latency, or a clock error such as GPS time (18 s) for
    /// UTC, within +-60 s.
    pub fn one_clock() -> Self {
        Self { max_abs_offset_s: Some(60.0), ..Self::two_clocks() }
    }
}

/// The estimated offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OffsetEstimate {
    /// GNSS time = wheel time + this (ns).
    pub offset_ns: i64,
    /// 1-sigma of the offset (s), from a block jackknife.
    pub sigma_s: f64,
    /// The normalised correlation of the accelerations at the offset (coarse grid).
    pub correlation: f64,
    /// The best correlation more than 2 s from the offset (near `correlation`: ambiguous).
    pub runner_up: f64,
    /// RMS of GNSS speed minus `scale` times wheel speed at the offset (m/s).
    pub residual_mps: f64,
    /// GNSS speed over wheel speed (1 when the nominal radius is the true one).
    pub scale: f64,
    /// GNSS epochs compared.
    pub samples: usize,
    /// Overlap of the two series at the offset (s).
    pub overlap_s: f64,
}

impl OffsetEstimate {
    /// True when an offset more than 2 s away fits about as well (within 0.01 of correlation).
    pub fn ambiguous(&self) -> bool {
        self.runner_up >= self.correlation - TIE
    }

    /// True when [`Self::ambiguous`] and the offset taken is no plausible GNSS latency (more
    /// than a second from zero): the others may be the right one. Laps of a loop on one clock
    /// tie at whole laps from a latency near zero, which is then not in doubt.
    pub fn in_doubt(&self) -> bool {
        self.ambiguous() && self.offset_s().abs() > PLAUSIBLE_LATENCY_S
    }

    /// The offset in seconds.
    pub fn offset_s(&self) -> f64 {
        self.offset_ns as f64 * 1e-9
    }
}

impl fmt::Display for OffsetEstimate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:.3} s +- {:.3} s (1 sigma; speed residual {:.3} m/s at scale {:.4}; acceleration correlation {:.2}, next best {:.2} more than 2 s away; {} GNSS epochs over {:.0} s)",
            self.offset_s(),
            self.sigma_s,
            self.residual_mps,
            self.scale,
            self.correlation,
            self.runner_up,
            self.samples,
            self.overlap_s
        )?;
        if self.in_doubt() {
            f.write_str("; ambiguous: the speed profile repeats (laps?), the nearest to zero is taken")?;
        } else if self.ambiguous() {
            f.write_str("; the laps repeat the speed profile: the peak nearest zero is the latency")?;
        }
        Ok(())
    }
}

/// Why no offset could be estimated.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ClockError {
    /// Too little of the log to compare.
    TooShort {
        /// What there is (s of overlap, or epochs).
        what: String,
    },
    /// The speed barely changes: nothing to line up.
    TooSteady {
        /// Standard deviation of the GNSS acceleration (m/s^2).
        accel_std: f64,
        /// Over this long (s).
        duration_s: f64,
    },
    /// The stamps jump or have long gaps (a clock reset): the span is mostly empty.
    Gaps {
        /// Which series and how much of its span holds data.
        what: String,
    },
    /// Two offsets far apart fit as well (a drive that repeats its speed profile).
    Ambiguous {
        /// The two offsets (s).
        offsets_s: [f64; 2],
        /// Their correlation.
        correlation: f64,
    },
    /// The best offset leaves the speeds far apart (two clocks): the true one is not among those
    /// searched (the logs overlap by less than needed) or the logs are of different drives.
    PoorFit {
        /// RMS of GNSS speed minus scaled wheel speed at the best offset (m/s).
        residual_mps: f64,
        /// The GNSS speed's own noise (m/s), from its second differences.
        noise_mps: f64,
        /// The best offset (s).
        offset_s: f64,
        /// The overlap at it (s).
        overlap_s: f64,
    },
    /// No offset makes the speeds agree.
    NoMatch {
        /// The best correlation found.
        correlation: f64,
    },
}

impl fmt::Display for ClockError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooShort { what } => {
                write!(f, "the log is too short to align wheel and GNSS speed ({what})")
            }
            Self::TooSteady { accel_std, duration_s } => write!(
                f,
                "the log is too steady to align wheel and GNSS speed: the speed barely changes (acceleration standard deviation {accel_std:.3} m/s^2 over {duration_s:.0} s; needs {MIN_ACCEL_STD} m/s^2)"
            ),
            Self::Gaps { what } => write!(f, "the stamps jump or have long gaps ({what}): not aligned"),
            Self::Ambiguous { offsets_s, correlation } => write!(
                f,
                "wheel and GNSS speed line up equally well at offsets {:.3} s and {:.3} s (correlation {correlation:.3}): the drive repeats its speed profile",
                offsets_s[0], offsets_s[1]
            ),
            Self::PoorFit { residual_mps, noise_mps, offset_s, overlap_s } => write!(
                f,
                "wheel and GNSS speed do not line up: the best offset ({offset_s:.3} s, {overlap_s:.0} s of overlap) \
                 leaves them {residual_mps:.2} m/s apart (RMS; the GNSS speed's noise is {noise_mps:.2} m/s): the logs \
                 overlap by less than the 20 s needed, or are not of the same drive"
            ),
            Self::NoMatch { correlation } => write!(
                f,
                "wheel and GNSS speed do not line up at any offset (best correlation {correlation:.2}; needs {MIN_PEAK}): are they of the same drive?"
            ),
        }
    }
}

impl std::error::Error for ClockError {}

/// A series relative to its first stamp: (s, value).
struct Rel {
    t0_ns: i64,
    t: Vec<f64>,
    v: Vec<f64>,
}

impl Rel {
    fn new(points: &[(i64, f64)]) -> Self {
        let t0_ns = points.first().map_or(0, |p| p.0);
        Self {
            t0_ns,
            t: points.iter().map(|p| (p.0 - t0_ns) as f64 * 1e-9).collect(),
            v: points.iter().map(|p| p.1).collect(),
        }
    }

    fn span(&self) -> (f64, f64) {
        (self.t.first().copied().unwrap_or(0.0), self.t.last().copied().unwrap_or(0.0))
    }

    /// Linear interpolation at `t`, `None` outside or across a gap over `max_gap` s.
    fn at(&self, t: f64, hint: &mut usize, max_gap: f64) -> Option<f64> {
        let n = self.t.len();
        if n < 2 || t < self.t[0] || t > self.t[n - 1] {
            return None;
        }
        let mut i = (*hint).min(n - 2);
        // A few steps from the hint (sequential lookups), else a binary search.
        let mut steps = 0;
        while steps < 8 && i > 0 && self.t[i] > t {
            i -= 1;
            steps += 1;
        }
        while steps < 8 && i + 2 < n && self.t[i + 1] < t {
            i += 1;
            steps += 1;
        }
        if self.t[i] > t || (i + 2 < n && self.t[i + 1] < t) {
            i = self.t.partition_point(|&x| x < t).saturating_sub(1).min(n - 2);
        }
        *hint = i;
        let (ta, tb) = (self.t[i], self.t[i + 1]);
        if tb - ta > max_gap {
            return None;
        }
        let w = if tb > ta { (t - ta) / (tb - ta) } else { 0.0 };
        Some(self.v[i] + w * (self.v[i + 1] - self.v[i]))
    }
}

/// A series resampled on a uniform grid (NaN in gaps), for O(1) lookups at any time.
struct Uniform {
    t0: f64,
    dt: f64,
    v: Vec<f64>,
}

impl Uniform {
    fn new(s: &Rel, dt: f64, max_gap: f64) -> Self {
        let (a, b) = s.span();
        let n = ((b - a) / dt).floor() as usize + 1;
        let mut hint = 0;
        let v = (0..n).map(|k| s.at(a + k as f64 * dt, &mut hint, max_gap).unwrap_or(f64::NAN)).collect();
        Self { t0: a, dt, v }
    }

    /// Linear interpolation at `t`; `None` outside or in a gap.
    fn at(&self, t: f64) -> Option<f64> {
        let x = (t - self.t0) / self.dt;
        if x.is_nan() || x < 0.0 {
            return None;
        }
        let k = x as usize; // x >= 0: the floor (without the libm call)
        let (a, b) = (*self.v.get(k)?, *self.v.get(k + 1)?);
        let w = x - k as f64;
        let v = a + w * (b - a);
        v.is_finite().then_some(v)
    }
}

/// Normalised correlation of paired samples.
#[derive(Default)]
struct Corr {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
}

impl Corr {
    /// One pair (the reference [`coarse_correlations`] is tested against).
    #[cfg(test)]
    fn add(&mut self, x: f64, y: f64) {
        self.n += 1.0;
        self.sx += x;
        self.sy += y;
        self.sxx += x * x;
        self.syy += y * y;
        self.sxy += x * y;
    }

    fn value(&self) -> f64 {
        let vx = self.sxx - self.sx * self.sx / self.n;
        let vy = self.syy - self.sy * self.sy / self.n;
        let c = self.sxy - self.sx * self.sy / self.n;
        if vx <= 0.0 || vy <= 0.0 { 0.0 } else { c / (vx * vy).sqrt() }
    }
}

/// Lags at once in [`coarse_correlations`]: independent sums, so the compiler keeps them in
/// vector lanes.
const LAG_BLOCK: usize = 2;

/// One grid for [`coarse_correlations`]: the values with NaN as 0, their squares, and 1 where a
/// value is (0 where not), padded by `pad` cells of nothing on both sides.
struct Masked {
    v: Vec<f64>,
    vv: Vec<f64>,
    m: Vec<f64>,
}

impl Masked {
    fn new(x: &[f64], pad: usize) -> Self {
        let n = x.len() + 2 * pad;
        let mut out = Self { v: vec![0.0; n], vv: vec![0.0; n], m: vec![0.0; n] };
        for (k, &a) in x.iter().enumerate() {
            if a.is_finite() {
                (out.v[pad + k], out.vv[pad + k], out.m[pad + k]) = (a, a * a, 1.0);
            }
        }
        out
    }
}

/// For every lag `j` in `lags` (inclusive), the correlation of GNSS cell `k + j` against wheel
/// cell `k` over the pairs where both have a value, summed in ascending `k`. Pairs without a
/// value add exact zeros (a product with a 0 mask), so every sum has the bits of the one that
/// skips them; [`LAG_BLOCK`] lags go through the cells together.
fn coarse_correlations(wheel: &[f64], gnss: &[f64], lags: (i64, i64)) -> Vec<Corr> {
    let pad = lags.0.unsigned_abs().max(lags.1.unsigned_abs()) as usize + LAG_BLOCK;
    let (w, g) = (Masked::new(wheel, 0), Masked::new(gnss, pad));
    let count = usize::try_from(lags.1 - lags.0 + 1).unwrap_or(0);
    let mut out = Vec::with_capacity(count);
    for first in (0..count).step_by(LAG_BLOCK) {
        // GNSS index of wheel cell k at this block's first lag, in the padded grid.
        let j = lags.0 + first as i64;
        let base = (pad as i64 + j) as usize;
        // The wheel cells some lag of the block pairs with a GNSS cell; the rest add zeros only.
        let from = usize::try_from(-(j + LAG_BLOCK as i64 - 1)).unwrap_or(0).min(wheel.len());
        let to = usize::try_from(gnss.len() as i64 - j).unwrap_or(0).clamp(from, wheel.len());
        let mut acc = [[0.0_f64; LAG_BLOCK]; 6];
        // Wheel cell k against GNSS cells base + k .. base + k + LAG_BLOCK.
        let gnss_cells = (base + from)..(base + to + LAG_BLOCK - 1);
        let wheel_cells = w.v[from..to].iter().zip(&w.vv[from..to]).zip(&w.m[from..to]);
        let gnss_cells = g.v[gnss_cells.clone()]
            .windows(LAG_BLOCK)
            .zip(g.vv[gnss_cells.clone()].windows(LAG_BLOCK))
            .zip(g.m[gnss_cells].windows(LAG_BLOCK));
        for (((&a, &aa), &ma), ((b, bb), mb)) in wheel_cells.zip(gnss_cells) {
            for l in 0..LAG_BLOCK {
                // Corr::add(b, a), as the GNSS x against the wheels' y.
                acc[0][l] += ma * mb[l];
                acc[1][l] += b[l] * ma;
                acc[2][l] += a * mb[l];
                acc[3][l] += bb[l] * ma;
                acc[4][l] += aa * mb[l];
                acc[5][l] += b[l] * a;
            }
        }
        let [n, sx, sy, sxx, syy, sxy] = acc;
        let lanes = LAG_BLOCK.min(count - first);
        out.extend((0..lanes).map(|l| Corr {
            n: n[l],
            sx: sx[l],
            sy: sy[l],
            sxx: sxx[l],
            syy: syy[l],
            sxy: sxy[l],
        }));
    }
    out
}

/// Acceleration of a series on a uniform grid of step `h` from `start` (s): central differences
/// over `m` cells each side; NaN where the series has no value.
fn grid_accel(s: &Rel, start: f64, h: f64, cells: usize, m: usize, max_gap: f64) -> Vec<f64> {
    let mut hint = 0;
    let speed: Vec<f64> =
        (0..cells).map(|k| s.at(start + k as f64 * h, &mut hint, max_gap).unwrap_or(f64::NAN)).collect();
    (0..cells)
        .map(|k| {
            if k < m || k + m >= cells {
                return f64::NAN;
            }
            (speed[k + m] - speed[k - m]) / (2 * m) as f64 / h
        })
        .collect()
}

/// The GNSS epochs of the fine step: (epoch s, GNSS speed).
fn gnss_speeds(g: &Rel) -> Vec<(f64, f64)> {
    g.t.iter().copied().zip(g.v.iter().copied()).collect()
}

/// The white noise of GNSS speeds (m/s): the RMS of their second differences over sqrt(6)
/// (a smooth speed's second difference is its acceleration's change, small at 1-20 Hz).
fn speed_noise(speeds: &[(f64, f64)]) -> f64 {
    let d2: Vec<f64> = speeds.windows(3).map(|w| w[2].1 - 2.0 * w[1].1 + w[0].1).collect();
    if d2.is_empty() {
        return 0.0;
    }
    let mut sorted: Vec<f64> = d2.iter().map(|d| d.abs()).collect();
    sorted.sort_by(f64::total_cmp);
    // Robust: the median absolute second difference (1.4826 MAD), over sqrt(6).
    1.4826 * sorted[sorted.len() / 2] / 6f64.sqrt()
}

/// The GNSS accelerations over the window, at the epochs that have one: (epoch s, m/s^2).
fn gnss_accel(g: &Rel, half: f64, max_gap: f64) -> Vec<(f64, f64)> {
    let (mut h1, mut h2) = (0, 0);
    let mut out = Vec::with_capacity(g.t.len());
    for &u in &g.t {
        if let (Some(a), Some(b)) = (g.at(u - half, &mut h1, max_gap), g.at(u + half, &mut h2, max_gap)) {
            out.push((u, (b - a) / (2.0 * half)));
        }
    }
    out
}

/// The sums of the fit of GNSS speed = scale * wheel speed over some epochs.
#[derive(Clone, Copy, Default)]
struct Fit {
    sgw: f64,
    sww: f64,
    sgg: f64,
    n: usize,
}

impl Fit {
    fn add(&mut self, other: &Fit) {
        self.sgw += other.sgw;
        self.sww += other.sww;
        self.sgg += other.sgg;
        self.n += other.n;
    }

    /// (mean squared residual, scale, pairs).
    fn cost(&self) -> (f64, f64, usize) {
        if self.n < 3 || self.sww <= 0.0 {
            return (f64::INFINITY, f64::NAN, self.n);
        }
        let scale = self.sgw / self.sww;
        (((self.sgg - scale * self.sgw) / self.n as f64).max(0.0), scale, self.n)
    }
}

/// The fit at relative offset `o` (GNSS relative time = wheel relative time + o) over the
/// epochs `x`, summed per block of `block` epochs (one block: `block >= x.len()`; at most
/// [`JACKKNIFE_BLOCKS`] blocks).
fn block_fits(x: &[(f64, f64)], w: &Uniform, o: f64, block: usize) -> [Fit; JACKKNIFE_BLOCKS] {
    debug_assert!(x.len() <= block.max(1) * JACKKNIFE_BLOCKS, "epochs past the last block");
    let mut fits = [Fit::default(); JACKKNIFE_BLOCKS];
    for (fit, epochs) in fits.iter_mut().zip(x.chunks(block.max(1))) {
        for &(u, g) in epochs {
            if let Some(v) = w.at(u - o) {
                fit.sgw += g * v;
                fit.sww += v * v;
                fit.sgg += g * g;
                fit.n += 1;
            }
        }
    }
    fits
}

/// The fit over every block but `leave_out`.
fn fit_without(fits: &[Fit; JACKKNIFE_BLOCKS], leave_out: usize) -> Fit {
    let mut sum = Fit::default();
    for (b, f) in fits.iter().enumerate() {
        if b != leave_out {
            sum.add(f);
        }
    }
    sum
}

/// The offset that fits best among `lags` (each with its cost): the scan's best, then the
/// vertex of a parabola fitted by least squares to the cost within 60 ms of it (the cost
/// ripples on the scale of the sample spacing).
fn fine_vertex(lags: &[(f64, f64)]) -> Option<f64> {
    let (i, &(o, _)) = lags.iter().enumerate().min_by(|a, b| a.1.1.total_cmp(&b.1.1))?;
    // Least-squares parabola c(d) = p0 + p1 d + p2 d^2 in d = lag - o.
    let near: Vec<(f64, f64)> = lags
        .iter()
        .filter(|(l, c)| (l - o).abs() <= 0.06 + 1e-9 && c.is_finite())
        .map(|(l, c)| (l - o, *c))
        .collect();
    if near.len() < 5 || i == 0 || i + 1 == lags.len() {
        return Some(o);
    }
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for &(d, c) in &near {
        let p = [1.0, d, d * d];
        for a in 0..3 {
            for b in 0..3 {
                m[a][b] += p[a] * p[b];
            }
            r[a] += p[a] * c;
        }
    }
    match solve3(m, r) {
        Some([_, p1, p2]) if p2 > 0.0 => Some(o + (-p1 / (2.0 * p2)).clamp(-0.06, 0.06)),
        _ => Some(o),
    }
}

/// The lags of a scan 2 ms apart within `half_range` of `center` (s).
fn fine_lags(center: f64, half_range: f64) -> impl Iterator<Item = f64> {
    let steps = (half_range / FINE_STEP_S).round() as i64;
    (-steps..=steps).map(move |k| center + k as f64 * FINE_STEP_S)
}

/// The fine scan's lags first looked at: every this many (8 ms; not a divisor of the wheel
/// grid's 10 ms, so that the cost's ripple is not sampled at one phase only).
const SCOUT_STRIDE: usize = 4;
/// Around the scouts' best, the lags taken within this (s): the scan's best must then lie
/// [`SCOUT_SLACK_S`] or less from it, with every lag of its parabola (60 ms) taken.
const SCOUT_WINDOW_S: f64 = 0.1;
/// See [`SCOUT_WINDOW_S`].
const SCOUT_SLACK_S: f64 = SCOUT_WINDOW_S - 0.06 - 1e-6;

/// The costs of the fine scan at `lags`: every [`SCOUT_STRIDE`]-th lag, then every lag within
/// [`SCOUT_WINDOW_S`] of the best of those; NaN for the lags not taken. The scan's best and its
/// parabola then come out as over every lag (the cost is smooth on the scale of the stride: its
/// ripple is that of the 10 ms wheel grid, its well the width of the GNSS speed's changes), at
/// about half the cost; when the best lands near the window's edge, every lag is taken.
fn fine_costs(lags: &[f64], cost: impl Fn(f64) -> f64) -> Vec<f64> {
    let mut costs = vec![f64::NAN; lags.len()];
    let best = |costs: &[f64]| {
        costs
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.is_nan())
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
    };
    for i in (0..lags.len()).step_by(SCOUT_STRIDE).chain(lags.len().checked_sub(1)) {
        costs[i] = cost(lags[i]);
    }
    let Some(scout) = best(&costs) else { return costs };
    for (i, &o) in lags.iter().enumerate() {
        if costs[i].is_nan() && (o - lags[scout]).abs() <= SCOUT_WINDOW_S + 1e-9 {
            costs[i] = cost(o);
        }
    }
    if best(&costs).is_none_or(|i| (lags[i] - lags[scout]).abs() > SCOUT_SLACK_S) {
        for (i, &o) in lags.iter().enumerate() {
            if costs[i].is_nan() {
                costs[i] = cost(o);
            }
        }
    }
    costs
}

/// The offset near `center` (s) that fits best over every epoch: (offset, mean squared
/// residual, scale, pairs).
fn fine_peak(x: &[(f64, f64)], w: &Uniform, center: f64, half_range: f64) -> (f64, f64, f64, usize) {
    let cost = |o: f64| block_fits(x, w, o, x.len())[0].cost();
    let lags: Vec<f64> = fine_lags(center, half_range).collect();
    let costs = fine_costs(&lags, |o| cost(o).0);
    let lags: Vec<(f64, f64)> = lags.into_iter().zip(costs).collect();
    match fine_vertex(&lags) {
        Some(o) => {
            let (c, k, n) = cost(o);
            (o, c, k, n)
        }
        None => (center, f64::INFINITY, f64::NAN, 0),
    }
}

/// The block jackknife of the offset: per block of epochs left out, the best offset within
/// `half_range` of `center`, the scan's sums taken once per lag for every block.
fn jackknife(x: &[(f64, f64)], w: &Uniform, center: f64, half_range: f64) -> Vec<f64> {
    let block = x.len().div_ceil(JACKKNIFE_BLOCKS);
    let scan: Vec<(f64, [Fit; JACKKNIFE_BLOCKS])> =
        fine_lags(center, half_range).map(|o| (o, block_fits(x, w, o, block))).collect();
    (0..JACKKNIFE_BLOCKS)
        .map(|b| {
            let lags: Vec<(f64, f64)> =
                scan.iter().map(|(o, fits)| (*o, fit_without(fits, b).cost().0)).collect();
            fine_vertex(&lags).unwrap_or(center)
        })
        .collect()
}

/// Solve a 3x3 linear system (Cramer's rule); `None` when singular.
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    if d.abs() < 1e-300 {
        return None;
    }
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let mut a = m;
        for row in 0..3 {
            a[row][c] = r[row];
        }
        *o = det(a) / d;
    }
    Some(out)
}

/// Estimate the offset between the wheel speeds of `wheels` and the GNSS speeds of `gnss`
/// (the same series for a log on one clock); see the module docs.
pub fn estimate_offset(
    wheels: &SpeedSeries,
    gnss: &SpeedSeries,
    options: &OffsetOptions,
) -> Result<OffsetEstimate, ClockError> {
    let w = Rel::new(&wheels.series().0);
    let g = Rel::new(&gnss.gnss);
    if g.t.len() < 20 || w.t.len() < 20 {
        return Err(ClockError::TooShort {
            what: format!("{} GNSS speeds, {} wheel speed bins", g.t.len(), w.t.len()),
        });
    }
    let (wa, wb) = w.span();
    let (ga, gb) = g.span();
    // Everything below allocates by span (grids): a span mostly empty (a clock that jumped) is
    // refused rather than gridded.
    for (name, rel, step) in [("wheel", &w, DISTANCE_STEP_NS as f64 * 1e-9), ("GNSS", &g, 0.0)] {
        let (a, b) = rel.span();
        let spacing = if step > 0.0 {
            step
        } else {
            let mut d: Vec<f64> = rel.t.windows(2).map(|p| p[1] - p[0]).collect();
            d.sort_by(f64::total_cmp);
            d.get(d.len() / 2).copied().unwrap_or(0.0)
        };
        let covered = rel.t.len() as f64 * spacing;
        if b - a > 4.0 * covered + 60.0 {
            return Err(ClockError::Gaps {
                what: format!("{name} stamps span {:.0} s, {covered:.0} s of it with data", b - a),
            });
        }
    }
    // The wheel speed on a 10 ms grid (it is a 0.1 s window already): the fine search looks it
    // up at every GNSS epoch for every lag.
    let wu = Uniform::new(&w, 0.01, 0.3);
    // On one clock a short log is aligned on what it has (the search is +-60 s); two unrelated
    // clocks need the whole overlap: over less, wrong offsets fit about as well.
    let min_overlap = if options.max_abs_offset_s.is_some() {
        options.min_overlap_s.min(0.9 * (wb - wa)).min(0.9 * (gb - ga)).max(options.min_overlap_s.min(10.0))
    } else {
        options.min_overlap_s
    };
    if (wb - wa) < min_overlap.max(10.0) || (gb - ga) < min_overlap.max(10.0) {
        return Err(ClockError::TooShort {
            what: format!(
                "{:.1} s of wheel speed, {:.1} s of GNSS speed; needs {:.0} s",
                wb - wa,
                gb - ga,
                options.min_overlap_s
            ),
        });
    }
    // Offsets relative to the two t0s: GNSS rel = wheel rel + o_rel, o = base + o_rel.
    let base_s = (g.t0_ns - w.t0_ns) as f64 * 1e-9;
    let (lo, hi) = match options.max_abs_offset_s {
        Some(m) => (-m - base_s, m - base_s),
        None => (ga - wb + min_overlap, gb - wa - min_overlap),
    };
    let (lo, hi) = (lo.max(ga - wb + min_overlap), hi.min(gb - wa - min_overlap));
    if lo > hi {
        return Err(ClockError::TooShort {
            what: format!("the series overlap by less than {min_overlap:.0} s at every offset searched"),
        });
    }
    // GNSS at 1-2 Hz: samples a second apart are neighbours, and the accelerations are taken
    // over two of them (coarser: the jackknife's sigma says how much).
    let spacing = {
        let mut d: Vec<f64> = g.t.windows(2).map(|p| p[1] - p[0]).collect();
        d.sort_by(f64::total_cmp);
        d.get(d.len() / 2).copied().unwrap_or(0.1)
    };
    let gnss_gap = 0.6_f64.max(1.5 * spacing);
    let half = (options.window_s / 2.0).max(spacing);
    let x = gnss_accel(&g, half, gnss_gap);
    let duration = gb - ga;
    let accel_std = {
        let n = x.len() as f64;
        let mean = x.iter().map(|p| p.1).sum::<f64>() / n;
        (x.iter().map(|p| (p.1 - mean).powi(2)).sum::<f64>() / n).sqrt()
    };
    if x.len() < 20 {
        return Err(ClockError::TooShort { what: format!("{} GNSS epochs with neighbours", x.len()) });
    }
    if accel_std < MIN_ACCEL_STD {
        return Err(ClockError::TooSteady { accel_std, duration_s: duration });
    }
    // Coarse: uniform grids on a common relative time line (wheel rel time).
    let range = hi - lo;
    let longest = (wb - wa).max(gb - ga);
    let h = (range * longest / COARSE_BUDGET).sqrt().max(0.1);
    let m = ((half / h).round() as usize).max(1);
    let start = wa.min(ga - hi);
    let cells = (((wb.max(gb - lo)) - start) / h).ceil() as usize + 1;
    let aw = grid_accel(&w, start, h, cells, m, 0.3_f64.max(h));
    let ag = grid_accel(&g, start, h, cells, m, gnss_gap.max(h));
    let min_pairs = (min_overlap / h) as usize / 2;
    let mut best: Option<(f64, f64)> = None;
    let mut scores: Vec<(f64, f64)> = Vec::new();
    let lags = ((lo / h).floor() as i64, (hi / h).ceil() as i64);
    for (j, c) in (lags.0..=lags.1).zip(coarse_correlations(&aw, &ag, lags)) {
        if (c.n as usize) < min_pairs {
            continue;
        }
        let r = c.value();
        let o = j as f64 * h;
        scores.push((o, r));
        if best.is_none_or(|(_, br)| r > br) {
            best = Some((o, r));
        }
    }
    let Some((_, best_r)) = best else {
        return Err(ClockError::TooShort { what: "no offset leaves enough overlap".into() });
    };
    // Near ties (a drive that repeats its speed profile, laps of a loop): the local peaks within
    // TIE of the best. On one clock the one nearest zero is taken (clock errors are small); on
    // two, a tie is an error.
    let peaks: Vec<(f64, f64)> = (0..scores.len())
        .filter(|&i| {
            let r = scores[i].1;
            r >= best_r - TIE
                && (i == 0 || scores[i - 1].1 <= r)
                && (i + 1 == scores.len() || scores[i + 1].1 <= r)
        })
        .map(|i| scores[i])
        .collect();
    let (coarse, coarse_r) = if options.max_abs_offset_s.is_some() {
        peaks
            .iter()
            .copied()
            .min_by(|a, b| (a.0 + base_s).abs().total_cmp(&(b.0 + base_s).abs()))
            .unwrap_or((0.0, best_r))
    } else {
        let top = peaks.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((0.0, best_r));
        if let Some(other) = peaks.iter().find(|p| (p.0 - top.0).abs() > 2.0 + h) {
            return Err(ClockError::Ambiguous {
                offsets_s: [base_s + top.0, base_s + other.0],
                correlation: top.1,
            });
        }
        top
    };
    let runner_up = scores
        .iter()
        .filter(|(o, _)| (o - coarse).abs() > 2.0 + h)
        .map(|s| s.1)
        .fold(f64::NEG_INFINITY, f64::max);
    if coarse_r < MIN_PEAK {
        return Err(ClockError::NoMatch { correlation: coarse_r });
    }
    // Fine, around the coarse peak: the speeds themselves, with a free scale.
    let all = gnss_speeds(&g);
    let stride = all.len().div_ceil(FINE_EPOCHS).max(1);
    let speeds: Vec<(f64, f64)> = all.iter().copied().step_by(stride).collect();
    let (o_rel, cost, scale, n) = fine_peak(&speeds, &wu, coarse, FINE_HALF_S.max(1.5 * h));
    // Jackknife over contiguous blocks of GNSS epochs.
    let estimates = jackknife(&speeds, &wu, o_rel, 0.1);
    let mean = estimates.iter().sum::<f64>() / estimates.len() as f64;
    let k = estimates.len() as f64;
    let sigma_s = ((k - 1.0) / k * estimates.iter().map(|e| (e - mean).powi(2)).sum::<f64>()).sqrt();
    let offset_ns = (g.t0_ns - w.t0_ns).saturating_add((o_rel * 1e9).round() as i64);
    let overlap_s = (wb + o_rel).min(gb) - (wa + o_rel).max(ga);
    // Two clocks: the speeds must then agree to their noise. An offset that only lines up part
    // of the speed profile (the true one leaves less overlap than needed, and is not searched)
    // fits with a residual of metres per second.
    let noise = speed_noise(&all);
    if options.max_abs_offset_s.is_none() && cost.sqrt() > POOR_FIT_MPS + POOR_FIT_NOISES * noise {
        return Err(ClockError::PoorFit {
            residual_mps: cost.sqrt(),
            noise_mps: noise,
            offset_s: (offset_ns as f64) * 1e-9,
            overlap_s,
        });
    }
    Ok(OffsetEstimate {
        offset_ns,
        sigma_s,
        correlation: coarse_r,
        runner_up: if runner_up.is_finite() { runner_up } else { 0.0 },
        residual_mps: cost.sqrt(),
        scale,
        samples: n,
        overlap_s,
    })
}

#[cfg(test)]
mod tests;
