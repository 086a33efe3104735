//! Tyre alerts from the radii (indirect tyre-pressure monitoring): a [`TyreMonitor`] watches a
//! filter's rear radius estimates for a lasting drop in either radius, or in both, against the
//! radii it learnt once the filter had calibrated, and for a step at a standstill (a tyre
//! changed). `no_std`, no allocation: the session feeds it (see
//! [`Session::enable_tyre_monitor`](crate::session::Session::enable_tyre_monitor)).
//!
//! # What it reads
//! Only the filter's radius estimate `r` and its 2 x 2 covariance `P` (right, left), twice a
//! second and after each GNSS speed window. Between two readings `a` and `b` the radii only
//! random-walk (`Q = q dt` per radius) and take measurement updates, so the updates' information
//! on the radii is, in information form, `I = P_b^-1 - (P_a + Q)^-1` and, relative to a
//! reference radius `l`, `z = P_b^-1 (r_b - l) - (P_a + Q)^-1 (r_a - l)`: what a direct
//! measurement `y = H r + n` of the radii would give (`H^T R^-1 H` and `H^T R^-1 (y - H l)`).
//! While the radii are at `l`, `z ~ N(0, I)`, and successive intervals are independent: these
//! are the *radius innovations*, free of the filter's lag (its prior takes minutes to give way).
//! Their actual spread is learnt (below), not assumed.
//!
//! # The test
//! Page's CUSUM on the log-likelihood ratio, for six hypotheses: the right radius, the left or
//! both dropped by `delta` (`s = -delta e_right`, `-delta e_left`, `-delta (1, 1)`), or risen
//! by it: `l = s^T z - s^T I s / 2`, `S = max(0, S + l)`, an alarm when `S > h`. Detection then
//! takes about `h / (s^T I s / 2)` of the information after the change, while changes under
//! `delta / 2` are not pursued (`delta` is at least [`TyreConfig::design_drop_m`] and four times
//! the baseline's own uncertainty along the hypothesis).
//!
//! *False-alarm rate*: while the radii are at the reference, `exp(l)` has mean 1 (it is a
//! likelihood ratio), so for each start time the running product is a non-negative martingale
//! and, by Ville's inequality, exceeds `e^h` with probability at most `e^-h`. The CUSUM alarms
//! by sample `n` only if one of the `n` start times does: `P(false alarm by n) <= n e^-h` per
//! hypothesis (Lorden's bound; the mean run length is at least `e^h`). With six hypotheses at
//! the monitor's rate of at most [`SAMPLES_PER_S`] per second and the default `h = 17` that is at
//! most `6 x 7200 x e^-17 = 1.8e-3` false alarms per hour of watched driving. The bound holds when
//! the whitened innovations are Gaussian at the scale the monitor learnt; each one's projection
//! is clipped to 3 sigma, which keeps `E[exp(l)] <= 1` for any symmetric distribution no wider
//! than that scale and bounds what one bad window (a speed bump, a multipath epoch) can add.
//!
//! *Scale*: the filters' noise models are deliberately wide (the gyro filter's eq. 43 yaw
//! window, for instance, allows for bumps), so the monitor learns the innovations' actual spread
//! while it learns the baseline: per axis (the mean radius and the difference), the mean of the
//! clipped squared normalised innovation, taken between 0.1 and 100 times the model's. It keeps
//! learning it, slowly, while no change is suspected.
//!
//! # When it watches
//! Only while the radii are observable: GNSS in use, moving faster than
//! [`TyreConfig::min_speed_mps`], not braking harder than [`TyreConfig::max_decel_mps2`], both
//! wheel sensors healthy, the filter not reopening its radii. Anything else is no information,
//! not a reason to guess; [`TyreEventKind::RadiiNotObservable`] says so once after
//! [`TyreConfig::not_observable_after_s`] of driving without it. Before watching it learns: once
//! the filter has calibrated (both radii's sigma under [`TyreConfig::settled_sigma_m`], and its
//! radii steady within a quarter of [`TyreConfig::design_drop_m`] over [`TyreConfig::settle_s`]
//! of observable driving: a filter still converging, however confident, would read as a slow
//! leak), the baseline is the least-squares radius of [`TyreConfig::learn_s`] of radius
//! innovations, over which the filter's radii must stay as steady (a spare tyre fitted before
//! the drive is simply what it learns).
//!
//! # Events and what follows them
//! An alarm reopens the radius variance at once along the hypothesis (one wheel, or both
//! together), so that the filter follows the change within seconds instead of minutes; the event
//! follows [`TyreConfig::report_after_s`] of observable driving later, once the filter has the
//! new radius and the evidence since the CUSUM started says which of the six hypotheses it is
//! (by 20:1, or after six times that wait): [`TyreEventKind::RadiusDrop`] with the drop from the
//! baseline and its sigma. A dropped wheel is then watched from its new level, for further drops
//! and for a rise ([`TyreEventKind::RadiusRecovered`]). A rise of a wheel that had not dropped is
//! taken silently as its new baseline ([`TyreMonitor::rebaselined`]). Any alarm within
//! [`TyreConfig::change_window_s`] of observable driving after a standstill of
//! [`TyreConfig::change_stop_s`] is a [`TyreEventKind::TyreChanged`] instead, its size the new
//! radius minus the old, and the new radius becomes the baseline.
//!
//! A change beyond the filter's gate on the GNSS speed (more than about 1 mm of mean radius at
//! 10 m/s, 2 mm at 5 m/s) would leave the radii unmeasured: speed windows gated for 20 s while
//! watching (or the filter reopening its radii because the GNSS contradicts them) raise an
//! alarm without a CUSUM behind it, which reopens the mean radius by 3 mm so that the filter
//! takes the speeds again; it is reported only if the evidence after it passes the CUSUM's
//! threshold on its own (else it was GNSS trouble, and is dropped silently). Speed windows gated
//! for [`TyreConfig::not_observable_after_s`] while driving with GNSS are said to be
//! [`TyreEventKind::RadiiNotObservable`] (as noisy GNSS velocities are), not guessed at. A wheel
//! of a both-wheels alarm that has not dropped by half the design drop (or its sigma) is not
//! reported, and a dropped wheel rising back, but not to within the design drop of its
//! baseline, is re-levelled silently (the filter had overshot), not 'recovered'. The monitor
//! starts watching only once it has learnt its baseline (3-6 minutes of driving with GNSS): a
//! change while it learns restarts the learning and ends up in the baseline, unreported.

use libm::sqrt;

mod monitor;
pub use monitor::TyreMonitor;

/// The most samples per second the monitor takes (the session feeds it at 2 Hz and after each
/// GNSS speed window, at most one per 0.5 s).
pub const SAMPLES_PER_S: f64 = 2.0;

/// A rear wheel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Wheel {
    /// Rear left.
    RearLeft,
    /// Rear right.
    RearRight,
}

impl Wheel {
    /// `"rear_left"` or `"rear_right"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::RearLeft => "rear_left",
            Self::RearRight => "rear_right",
        }
    }
}

/// What a tyre event says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum TyreEventKind {
    /// A lasting drop of a radius from its baseline (or from its last level): a deflating tyre.
    RadiusDrop,
    /// A dropped radius is back at its baseline.
    RadiusRecovered,
    /// A step of a radius across a standstill: a tyre changed (the new radius is the baseline).
    TyreChanged,
    /// The radii have not been observable for a while of driving (no GNSS, a wheel sensor
    /// stuck, ...): the monitor cannot tell, and says so.
    RadiiNotObservable,
}

impl TyreEventKind {
    /// `"tyre_radius_drop"`, `"tyre_radius_recovered"`, `"tyre_changed"` or
    /// `"radii_not_observable"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::RadiusDrop => "tyre_radius_drop",
            Self::RadiusRecovered => "tyre_radius_recovered",
            Self::TyreChanged => "tyre_changed",
            Self::RadiiNotObservable => "radii_not_observable",
        }
    }
}

/// One tyre event.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TyreEvent {
    /// Filter time of the reading that made it (ns).
    pub stamp_ns: i64,
    /// What happened.
    pub kind: TyreEventKind,
    /// The wheel; `None` for [`TyreEventKind::RadiiNotObservable`], and for a filter with one
    /// equivalent radius (which cannot tell the wheels apart).
    pub wheel: Option<Wheel>,
    /// The size (m): a drop's radius lost from the baseline, a recovery's radius regained, a
    /// change's new radius minus the old (signed); NaN when not observable.
    pub size_m: f64,
    /// 1-sigma of the size (m); NaN when not observable.
    pub sigma_m: f64,
    /// The wheel's baseline radius the size is measured from (m): the learnt baseline for a
    /// drop, the level it recovered from for a recovery, the old tyre's for a change; NaN when
    /// not observable.
    pub baseline_m: f64,
}

impl TyreEvent {
    /// The signed change of the radius (m): negative for a drop, positive for a recovery, the
    /// new radius minus the old for a change; NaN when not observable.
    pub fn radius_change_m(&self) -> f64 {
        match self.kind {
            TyreEventKind::RadiusDrop => -self.size_m,
            _ => self.size_m,
        }
    }
}

/// The events of one reading (at most four).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TyreEvents {
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<4, _>"))]
    len: usize,
    events: [Option<TyreEvent>; 4],
}

impl TyreEvents {
    /// Empty again (writes nothing when already empty).
    pub(crate) fn clear(&mut self) {
        if self.len > 0 {
            *self = Self::default();
        }
    }

    fn push(&mut self, e: TyreEvent) {
        if let Some(slot) = self.events.get_mut(self.len) {
            *slot = Some(e);
            self.len += 1;
        }
    }

    /// The events, in the order they were made.
    pub fn iter(&self) -> impl Iterator<Item = &TyreEvent> {
        self.events.iter().take(self.len).flatten()
    }

    /// No events.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// How many.
    pub fn len(&self) -> usize {
        self.len
    }
}

/// The monitor's settings. Units in the names; [`TyreConfig::default`] is what the simulated
/// goals were met with.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TyreConfig {
    /// The smallest drop per wheel the test is designed for (m): drops under half of it are
    /// not pursued.
    pub design_drop_m: f64,
    /// CUSUM threshold `h` (nats): at most `6 x 7200 x e^-h` false alarms per hour.
    pub threshold_nats: f64,
    /// Observable driving before the filter counts as calibrated (s).
    pub settle_s: f64,
    /// Both radii's 1-sigma must be under this before learning starts (m).
    pub settled_sigma_m: f64,
    /// Observable driving the baseline is learnt over (s).
    pub learn_s: f64,
    /// Slower than this the radii are not watched (m/s).
    pub min_speed_mps: f64,
    /// Braking harder than this (m/s^2) slips the wheels: not watched.
    pub max_decel_mps2: f64,
    /// Driving without observable radii this long emits [`TyreEventKind::RadiiNotObservable`] (s).
    pub not_observable_after_s: f64,
    /// Time from an alarm to its event (s): the filter takes the new radius, the innovations
    /// tell the wheel.
    pub report_after_s: f64,
    /// A standstill at least this long may be a tyre change (s).
    pub change_stop_s: f64,
    /// Observable driving after a standstill within which a change is a tyre change (s).
    pub change_window_s: f64,
}

impl Default for TyreConfig {
    fn default() -> Self {
        Self {
            design_drop_m: 0.2e-3,
            threshold_nats: 17.0,
            settle_s: 60.0,
            settled_sigma_m: 1e-3,
            learn_s: 120.0,
            min_speed_mps: 3.0,
            max_decel_mps2: 1.0,
            not_observable_after_s: 10.0,
            report_after_s: 10.0,
            change_stop_s: 1.0,
            change_window_s: 30.0,
        }
    }
}

/// One reading of the filter, for [`TyreMonitor::push`] (its flags are the filter's, each
/// independent of the others).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[allow(clippy::struct_excessive_bools)]
pub struct RadiiSample {
    /// Filter time (ns).
    pub stamp_ns: i64,
    /// Rear radii `[right, left]` (m), as [`Calibration`](crate::Calibration) has them.
    pub radii_m: [f64; 2],
    /// Their covariance (m^2).
    pub covariance_m2: [[f64; 2]; 2],
    /// GNSS is in use.
    pub gnss_used: bool,
    /// Rear-axle speed (m/s).
    pub speed_mps: f64,
    /// A wheel sensor is stuck now (its turn is rebuilt: no measurement of its radius).
    pub wheel_stuck: bool,
    /// The filter reopened or reset its radii since the last reading (not at the monitor's
    /// asking).
    pub reopened: bool,
    /// A GNSS speed window was gated since the last reading.
    pub speed_gated: bool,
    /// A GNSS speed window was applied since the last reading.
    pub speed_used: bool,
}

/// What a reading gives: events, and the radius variance to reopen (m^2, added along
/// `[right, left]` and along both together).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TyreUpdate {
    /// Events of this reading.
    pub events: TyreEvents,
    /// Variance to add to the right and to the left radius (independently), and to both
    /// together (m^2); all zero when nothing is to be reopened.
    pub reopen_m2: [f64; 3],
}

impl TyreUpdate {
    /// Something to reopen.
    pub fn reopens(&self) -> bool {
        self.reopen_m2.iter().any(|v| *v > 0.0)
    }
}

/// 2 x 2 symmetric helpers on `[[a, b], [b, c]]`.
type M2 = [[f64; 2]; 2];
type V2 = [f64; 2];

fn mul(m: &M2, v: &V2) -> V2 {
    [m[0][0] * v[0] + m[0][1] * v[1], m[1][0] * v[0] + m[1][1] * v[1]]
}

fn dot(a: &V2, b: &V2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn quad(m: &M2, v: &V2) -> f64 {
    dot(v, &mul(m, v))
}

fn add(a: &M2, b: &M2) -> M2 {
    [[a[0][0] + b[0][0], a[0][1] + b[0][1]], [a[1][0] + b[1][0], a[1][1] + b[1][1]]]
}

fn sub(a: &M2, b: &M2) -> M2 {
    [[a[0][0] - b[0][0], a[0][1] - b[0][1]], [a[1][0] - b[1][0], a[1][1] - b[1][1]]]
}

/// Inverse of a symmetric 2 x 2 in the (mean, difference) basis; with `one_d` only the mean.
fn inverse(m: &M2, one_d: bool) -> Option<M2> {
    if one_d {
        return (m[0][0] > 0.0).then(|| [[1.0 / m[0][0], 0.0], [0.0, 0.0]]);
    }
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    (det > 0.0 && m[0][0] > 0.0 && det.is_finite())
        .then(|| [[m[1][1] / det, -m[0][1] / det], [-m[1][0] / det, m[0][0] / det]])
}

/// Radii `[right, left]` to (mean, difference right - left), and back.
fn to_cd(r: &V2) -> V2 {
    [0.5 * (r[0] + r[1]), r[0] - r[1]]
}

fn cov_to_cd(p: &M2) -> M2 {
    // T P T^T with T = [[1/2, 1/2], [1, -1]].
    let (a, b, c) = (p[0][0], 0.5 * (p[0][1] + p[1][0]), p[1][1]);
    let cc = 0.25 * (a + 2.0 * b + c);
    let cd = 0.5 * (a - c);
    let dd = a - 2.0 * b + c;
    [[cc, cd], [cd, dd]]
}

fn cov_from_cd(p: &M2) -> M2 {
    // T^-1 P T^-T with T^-1 = [[1, 1/2], [1, -1/2]].
    let (cc, cd, dd) = (p[0][0], 0.5 * (p[0][1] + p[1][0]), p[1][1]);
    let rr = cc + cd + 0.25 * dd;
    let ll = cc - cd + 0.25 * dd;
    let rl = cc - 0.25 * dd;
    [[rr, rl], [rl, ll]]
}

/// The hypotheses' directions in (mean, difference): a unit drop of the right, the left, both.
const DIRECTIONS: [V2; 3] = [[0.5, 1.0], [0.5, -1.0], [1.0, 0.0]];
/// Which wheels each hypothesis concerns (right, left).
const WHEELS: [[bool; 2]; 3] = [[true, false], [false, true], [true, true]];
/// Clip of a whitened innovation's projection (sigma).
const CLIP: f64 = 3.0;
/// `E[min(chi2_1, CLIP^2)]`: what the clipped squared innovation averages to at scale 1.
const CLIPPED_CHI2_MEAN: f64 = 0.995;
/// Bounds of the learnt scale, relative to the model's.
const SCALE_RANGE: (f64, f64) = (0.1, 100.0);
/// Readings per block of the scale (10 s).
const SCALE_BLOCK: u32 = 20;
/// Blocks before the learnt scale is used.
const SCALE_MIN_BLOCKS: u32 = 6;
/// Weight of a new block in the scale once learnt (about twenty minutes of blocks), and the
/// blocks that are then in memory.
const SCALE_FORGET: f64 = 1.0 / 120.0;
const SCALE_MEMORY_BLOCKS: u32 = 120;
/// A classification is clear when the best hypothesis beats the next by this (nats, 20:1).
const CLEAR_NATS: f64 = 3.0;
/// Speed windows gated this long in a row (s) leave the radii unmeasured.
const GATED_UNOBSERVABLE_S: f64 = 3.0;
/// Speed windows gated this long in a row (s) while watching raise an alarm that reopens the
/// mean radius.
const GATED_REOPEN_S: f64 = 20.0;
/// The mean radius reopened when the GNSS speeds stay gated (1-sigma, m).
const GATED_REOPEN_M: f64 = 3e-3;
/// Time in which a not-observable state is forgotten once observable again (s).
const OBSERVABLE_AGAIN_S: f64 = 5.0;

/// One block of the scale's learning: per axis, the summed innovations and information.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Block {
    z: V2,
    info: V2,
    samples: u32,
}

/// Running information sums (in the (mean, difference) basis, relative to the level).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Sums {
    info: M2,
    vector: V2,
    samples: u32,
}

impl Sums {
    fn add(&mut self, info: &M2, z: &V2) {
        self.info = add(&self.info, info);
        self.vector = [self.vector[0] + z[0], self.vector[1] + z[1]];
        self.samples += 1;
    }

    /// The least-squares shift from the level, `(mean, difference)`, and its covariance.
    fn shift(&self, one_d: bool) -> Option<(V2, M2)> {
        let cov = inverse(&self.info, one_d)?;
        Some((mul(&cov, &self.vector), cov))
    }

    /// Largest log-likelihood ratio of a shift along `u` (a positive multiple of it; nats).
    fn shift_llr(&self, u: &V2) -> f64 {
        let a = dot(u, &self.vector);
        let i = quad(&self.info, u);
        if a > 0.0 && i > 0.0 { a * a / (2.0 * i) } else { 0.0 }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
enum Phase {
    /// Waiting for the filter to calibrate: observable driving so far (s), and the filter's
    /// radii (mean, difference) when that began.
    Settling { observable_s: f64, since: Option<V2> },
    /// Learning the baseline: information sums relative to `reference` (the filter's radii when
    /// learning began).
    Learning { reference: V2, sums: Sums, observable_s: f64 },
    /// Watching.
    Watching,
}

/// An alarm waiting to be reported.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Alarm {
    /// Evidence since the alarm's CUSUM last started.
    sums: Sums,
    /// Observable driving since the alarm (s).
    observable_s: f64,
    /// Wheel sets (right, left, both) reopened for so far.
    reopened: [bool; 3],
    /// Within a change window after a standstill.
    at_stop: bool,
    /// Raised by the CUSUM (else by the filter: its speeds gated, its radii reopened; such an
    /// alarm must earn the CUSUM's threshold from the evidence that follows it).
    tested: bool,
}

/// Hypothesis `k` with size `delta` (m) as a shift in (mean, difference): drops of the right,
/// the left, both (`k` = 0, 1, 2), then rises of the same.
fn hypothesis(k: usize, delta: f64) -> V2 {
    let v = DIRECTIONS[k % 3];
    let sign = if k < 3 { -delta } else { delta };
    [sign * v[0], sign * v[1]]
}

fn from_cd(x: &V2) -> V2 {
    [x[0] + 0.5 * x[1], x[0] - 0.5 * x[1]]
}

/// `z = P_b^-1 (x_b - l) - P_a'^-1 (x_a - l)`.
fn relative(post_inv: &M2, prior_inv: &M2, x: &V2, x_a: &V2, level: &V2) -> V2 {
    let b = mul(post_inv, &[x[0] - level[0], x[1] - level[1]]);
    let a = mul(prior_inv, &[x_a[0] - level[0], x_a[1] - level[1]]);
    [b[0] - a[0], b[1] - a[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bases_round_trip() {
        let p = [[4e-10, 1e-10], [1e-10, 9e-10]];
        let back = cov_from_cd(&cov_to_cd(&p));
        for i in 0..2 {
            for j in 0..2 {
                assert!((back[i][j] - p[i][j]).abs() < 1e-24);
            }
        }
        let r = [0.31, 0.30];
        let cd = to_cd(&r);
        assert!((cd[0] + 0.5 * cd[1] - r[0]).abs() < 1e-15 && (cd[0] - 0.5 * cd[1] - r[1]).abs() < 1e-15);
    }

    #[test]
    fn the_clipped_chi2_mean_is_right() {
        // E[min(Z^2, 9)] = 1 - 2 (c phi(c) + (1 - Phi(c))) + 2 c^2 (1 - Phi(c)), c = 3.
        let (phi, tail) = (0.004_431_848_4, 0.001_349_898);
        let m = 1.0 - 2.0 * (3.0 * phi + tail) + 2.0 * 9.0 * tail;
        assert!((m - CLIPPED_CHI2_MEAN).abs() < 1e-3, "{m}");
    }
}
