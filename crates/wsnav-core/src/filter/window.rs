//! A short, fixed-size history of cumulative wheel (and gyro) angles, for smooth rates; and the
//! GNSS speed window compared with the wheel travel over exactly the same interval.
//!
//! With 100 ticks/rev at 1 kHz a wheel moves 0 or 1 tick per sample, so per-sample rates are
//! useless for speed, extrapolation or the lever-arm terms; differences over ~0.2 s are not.

/// Decimation: an entry at most every this many ns (10 ms for the latency scan's grid)...
#[cfg(feature = "latency-scan")]
const SPACING_NS: i64 = 10_000_000;
/// ...and without it 20 ms: the same entries a rate over [`SPAN_NS`] reads, half as many.
#[cfg(not(feature = "latency-scan"))]
const SPACING_NS: i64 = 20_000_000;
/// Rates are taken over about this span (ns)...
pub(crate) const SPAN_NS: i64 = 200_000_000;
/// ...and not over less than this: a millisecond holds at most a tick (ns).
const MIN_SPAN_NS: i64 = 50_000_000;
/// Entries kept: a second of history at 10 ms, for the GNSS latency scan...
#[cfg(feature = "latency-scan")]
const LEN: usize = 100;
/// ...and without it, at 20 ms, the span of [`RateWindow::rates_in`] ([`SPAN_NS`]): entries are at
/// least [`SPACING_NS`] apart, so the `k`-th newest is at least `k - 1` spacings old, and the
/// 11th at least 0.2 s; the entry a rate over up to 0.2 s takes (the newest at least its span
/// old, [`RateWindow::rates_over`]) is among them whatever the sampling: the same rates as a
/// longer history at 20 ms. A rate over a longer span (the lever arm's over twice the GNSS
/// period, below 10 Hz or across a missed epoch, `filter/gnss.rs`) is the one over the oldest
/// entry, 0.2 s old or a little more.
#[cfg(not(feature = "latency-scan"))]
const LEN: usize = 1 + (SPAN_NS / SPACING_NS) as usize;
/// The ring's slots.
const SLOTS: usize = LEN;

use crate::real::Real;

/// Cumulative angles at one instant: in `f64` (`S = f64`) the angles themselves; as the filter
/// keeps them, in its scalar `S` less the window's base ([`RateWindow::relative`], in f32
/// [`REBASE_RAD`]), so that a wheel step adds and differences them in `S`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct Angles<S = f64> {
    pub stamp_ns: i64,
    pub left_rad: S,
    pub right_rad: S,
    pub gyro_rad: S,
}

/// In `f32` the filter's cumulative angles (the window's entries and latest sample, the speed
/// and yaw windows' starts, the summed wheel steps' start, the gyro integral) are kept less a
/// base (f64) that moves with the car: all move onto the latest sample's angles when one of
/// them is more than this far from the old base (rad, [`RateWindow::far`]), so that their
/// differences keep f32's micro-radians however far the car has driven. In `f64` the base
/// stays zero and the angles are the cumulative ones.
const REBASE_RAD: f64 = 16.0;

impl<S: Real> Angles<S> {
    /// These angles less `by` (a rebase: [`RateWindow::rebase`]).
    #[inline]
    pub fn shift(&mut self, by: [S; 3]) {
        self.left_rad -= by[0];
        self.right_rad -= by[1];
        self.gyro_rad -= by[2];
    }
}

/// Ring buffer of [`Angles`], decimated to [`SPACING_NS`]; the angles in `S` (less `base`, in
/// f32: [`REBASE_RAD`]).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(crate) struct RateWindow<S: Real = f64> {
    entries: Entries<S>,
    /// What the filter's (left, right, gyro) angles are taken from (rad): zero in f64.
    base: [f64; 3],
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<LEN, _>"))]
    len: usize,
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::below::<LEN, _>"))]
    head: usize,
    /// The latest wheel sample: the filter's own ([`RateWindow::latest`]), kept here once.
    latest: Option<Angles<S>>,
}

/// The ring slot before `slot` (one entry older).
#[cfg(feature = "latency-scan")]
#[inline]
fn back(slot: usize) -> usize {
    if slot == 0 { LEN - 1 } else { slot - 1 }
}

/// A sweep back through the history from the latest sample, as [`RateWindow::walk_grid`] walks
/// it: `k` the age of the newest entry at or before the time last sought (0: the latest sample),
/// `slot` its ring slot ([`RateWindow::slot`]`(k)`; the head at 0) and `stamp_ns` its stamp.
#[cfg(feature = "latency-scan")]
struct Sweep {
    k: usize,
    slot: usize,
    stamp_ns: i64,
}

#[cfg(feature = "latency-scan")]
impl Sweep {
    fn from_latest(head: usize, latest_ns: i64) -> Self {
        Self { k: 0, slot: head, stamp_ns: latest_ns }
    }

    /// Back to the newest of the `len` entries at or before `t_ns` (the sweep only moves back);
    /// false when `t_ns` is older than all of them.
    #[inline]
    fn back_to<S>(&mut self, t_ns: i64, len: usize, entries: &Entries<S>) -> bool {
        while self.k < len && self.stamp_ns > t_ns {
            self.k += 1;
            self.slot = back(self.slot);
            self.stamp_ns = entries.stamp_ns(self.slot);
        }
        // (Short of `len`, the loop stopped on an entry at or before `t_ns`.)
        !(self.k == len && self.stamp_ns > t_ns)
    }
}

/// The ring's stamps and angles, in two arrays (an `f32` entry beside a stamp would be padded).
/// The stamps are `i32` offsets from `base_ns` (2.1 s either side of it): the rates read
/// entries back to about 0.6 s before the latest sample (the lever arm's 0.4 s, the latency
/// scan's grid), and [`RateWindow::push`] moves the base to the entry it pushes when that
/// entry's offset would not fit, dropping the entries then more than `i32::MAX` ns older (see
/// there: which rates that changes).
#[derive(Clone, Copy, Debug)]
struct Entries<S> {
    /// What the stamps are offsets from (ns).
    base_ns: i64,
    offsets_ns: [i32; SLOTS],
    /// (left, right, gyro) less the window's base (rad).
    angles: [[S; 3]; SLOTS],
}

impl<S> Entries<S> {
    /// The stamp of the entry in ring slot `i` (ns): exactly the one pushed.
    #[inline]
    fn stamp_ns(&self, i: usize) -> i64 {
        self.base_ns.wrapping_add(i64::from(self.offsets_ns[i]))
    }
}

/// The window's entries in a snapshot: the stamps' base, then each entry's offset as its
/// difference from the one before (a varint of a few bytes; wrapping, so exact for any
/// offsets), and its angles in `S`.
#[cfg(feature = "serde")]
impl<S: Real + serde::Serialize> serde::Serialize for Entries<S> {
    fn serialize<Z: serde::Serializer>(&self, s: Z) -> Result<Z::Ok, Z::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(SLOTS + 1)?;
        t.serialize_element(&self.base_ns)?;
        let mut previous = 0i32;
        for (&offset_ns, [left, right, gyro]) in self.offsets_ns.iter().zip(&self.angles) {
            t.serialize_element(&(offset_ns.wrapping_sub(previous), left, right, gyro))?;
            previous = offset_ns;
        }
        t.end()
    }
}

#[cfg(feature = "serde")]
impl<'de, S: Real + serde::Deserialize<'de>> serde::Deserialize<'de> for Entries<S> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{Error, SeqAccess, Visitor};
        struct Seq<S>(core::marker::PhantomData<S>);
        impl<'de, S: Real + serde::Deserialize<'de>> Visitor<'de> for Seq<S> {
            type Value = Entries<S>;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "a base stamp and {SLOTS} window entries")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Entries<S>, A::Error> {
                let base_ns = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(0, &self))?;
                let mut out = Entries { base_ns, ..Entries::default() };
                let mut previous = 0i32;
                for i in 0..SLOTS {
                    let (delta, left, right, gyro): (i32, S, S, S) =
                        seq.next_element()?.ok_or_else(|| A::Error::invalid_length(i + 1, &self))?;
                    previous = previous.wrapping_add(delta);
                    out.offsets_ns[i] = previous;
                    out.angles[i] = [left, right, gyro];
                }
                Ok(out)
            }
        }
        d.deserialize_tuple(SLOTS + 1, Seq(core::marker::PhantomData))
    }
}

impl<S: Real> Default for Entries<S> {
    fn default() -> Self {
        Self { base_ns: 0, offsets_ns: [0; SLOTS], angles: [[S::zero(); 3]; SLOTS] }
    }
}

impl<S: Real> Default for RateWindow<S> {
    fn default() -> Self {
        Self { entries: Entries::default(), base: [0.0; 3], len: 0, head: 0, latest: None }
    }
}

/// Rates over the window, in the scalar they were taken in ([`RateWindow::rates_over`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(clippy::struct_field_names)] // the units are the names' point
pub(crate) struct Rates<T = f64> {
    pub left_radps: T,
    pub right_radps: T,
    /// Mean raw gyro rate over the same span (rad/s).
    pub gyro_radps: T,
}

impl<S: Real> RateWindow<S> {
    /// No entries and no latest sample; the base stays (the gyro integral is kept from it).
    pub fn clear(&mut self) {
        *self = Self { base: self.base, ..Self::default() };
    }

    /// The latest wheel sample (stamp, cumulative angles and the gyro integral at that stamp):
    /// the filter's last sample, which it keeps here only ([`Self::push`], [`Self::set_latest`]).
    #[inline]
    pub fn latest(&self) -> Option<Angles<S>> {
        self.latest
    }

    /// The latest sample `a` without an entry of it (yet: [`Self::push`] it after).
    #[inline]
    pub fn set_latest(&mut self, a: Angles<S>) {
        self.latest = Some(a);
    }

    /// Before a first latest sample (or the first after [`Self::clear`]), in f32, the wheels'
    /// base set to that sample's `left` and `right` angles (rad), so that it is kept as zeros
    /// exactly (nothing else holds wheel angles then); in f64 nothing.
    #[inline]
    pub fn set_wheel_base(&mut self, left: f64, right: f64) {
        if S::SINGLE && self.latest.is_none() {
            self.base[0] = left;
            self.base[1] = right;
        }
    }

    /// A first latest sample's wheel angles `left` and `right` (rad), before any latest sample
    /// (or the first after [`Self::clear`]), as the filter keeps them: in f32 the wheels' base
    /// set to them ([`Self::set_wheel_base`]) and the angles zeros, without software `f64`; in
    /// f64 the angles themselves.
    #[inline]
    pub fn start_wheels(&mut self, left: f64, right: f64) -> (S, S) {
        debug_assert!(self.latest.is_none());
        self.set_wheel_base(left, right);
        if S::SINGLE {
            (S::zero(), S::zero())
        } else {
            (self.relative_angle(0, left), self.relative_angle(1, right))
        }
    }

    /// The wheels' (left, right) base (rad): zero in f64.
    #[inline]
    pub fn wheel_base(&self) -> [f64; 2] {
        [self.base[0], self.base[1]]
    }

    /// Cumulative angle `v` of channel `c` (0 left, 1 right, 2 gyro) in `S`, less the base (in
    /// f64 `v` itself).
    #[inline]
    pub fn relative_angle(&self, c: usize, v: f64) -> S {
        S::of(v - self.base[c])
    }

    /// Angle `v` of channel `c` as [`Self::relative_angle`] gave it, as the cumulative angle
    /// (f64: in f64 `v` itself).
    #[inline]
    pub fn absolute_angle(&self, c: usize, v: S) -> f64 {
        if S::SINGLE { self.base[c] + v.to_f64() } else { v.to_f64() }
    }

    /// Cumulative angles `a` as the filter keeps them ([`Self::relative_angle`]).
    #[cfg(test)]
    pub fn relative(&self, a: &Angles) -> Angles<S> {
        Angles {
            stamp_ns: a.stamp_ns,
            left_rad: self.relative_angle(0, a.left_rad),
            right_rad: self.relative_angle(1, a.right_rad),
            gyro_rad: self.relative_angle(2, a.gyro_rad),
        }
    }

    /// Angles `a` as the filter keeps them, as the cumulative angles ([`Self::absolute_angle`]).
    pub fn absolute(&self, a: &Angles<S>) -> Angles {
        Angles {
            stamp_ns: a.stamp_ns,
            left_rad: self.absolute_angle(0, a.left_rad),
            right_rad: self.absolute_angle(1, a.right_rad),
            gyro_rad: self.absolute_angle(2, a.gyro_rad),
        }
    }

    /// In f32, the latest sample's angles when one is more than [`REBASE_RAD`] from the base:
    /// what [`Self::rebase`] then moves everything by. Never in f64.
    #[inline]
    pub fn far(&self) -> Option<[S; 3]> {
        let a = self.latest.filter(|_| S::SINGLE)?;
        let v = [a.left_rad, a.right_rad, a.gyro_rad];
        v.iter().any(|x| x.abs() > S::of(REBASE_RAD)).then_some(v)
    }

    /// Moves the base by `by` ([`Self::far`]) and the entries and the latest sample by `-by`:
    /// the same cumulative angles, the latest's now zero. The filter moves its other angles
    /// by `-by` too ([`Angles::shift`]).
    #[inline(never)]
    pub fn rebase(&mut self, by: [S; 3]) {
        for (base, b) in self.base.iter_mut().zip(by) {
            *base += b.to_f64();
        }
        for k in 1..=self.entries_kept() {
            for (e, b) in self.entries.angles[self.slot(k)].iter_mut().zip(by) {
                *e -= b;
            }
        }
        if let Some(a) = self.latest.as_mut() {
            a.shift(by);
        }
    }

    /// The latest sample's stamp (ns): how far the history reaches without extrapolating.
    #[cfg(feature = "latency-scan")]
    pub fn latest_ns(&self) -> Option<i64> {
        self.latest.map(|a| a.stamp_ns)
    }

    /// The slot of the entry `k` back from `head` (`1` the newest), `k <= LEN`: `(head + LEN - k)
    /// % LEN` without the division (`head < LEN`, so the sum is below `2 LEN`).
    #[inline]
    fn slot(&self, k: usize) -> usize {
        debug_assert!(self.head < LEN && k <= self.entries_kept().max(1));
        let i = self.head + LEN - k;
        if i >= LEN { i - LEN } else { i }
    }

    /// The entries: `slot(1..=entries_kept())`, newest first.
    #[inline]
    fn entries_kept(&self) -> usize {
        self.len
    }

    /// The latest sample `a`, and an entry of it unless the newest is less than [`SPACING_NS`]
    /// older.
    ///
    /// An entry whose stamp is more than `i32::MAX` ns from the stamps' base (2.1 s) becomes the
    /// base, and the entries more than `i32::MAX` ns older than it are dropped: the history
    /// restarts across such a gap. No rate reads them otherwise: [`Self::rates_over`] takes the
    /// newest entry at least its span (0.2 s) old, else the oldest, less than a span plus one gap
    /// between entries before the latest, and the latency
    /// scan's grid reaches 0.61 s back; so the rates
    /// change only where two wheel samples are more than 1.5 s apart without being a gap
    /// ([`Tuning::max_wheel_gap_s`](super::Tuning::max_wheel_gap_s), 1 s by default, up to 60 s).
    /// There a rate was a mean over the gap itself; now there is none until the samples after
    /// it span 50 ms, as after a gap.
    ///
    /// Inlined into the wheel step, which pushes every sample: the spacing check; an entry is
    /// made out of line ([`Self::push_entry`]).
    #[expect(clippy::inline_always, reason = "measured: with #[inline] it stays a call (callgrind)")]
    #[inline(always)]
    pub fn push(&mut self, a: Angles<S>) {
        self.latest = Some(a);
        let last_ns = if self.len == 0 { None } else { Some(self.entries.stamp_ns(self.slot(1))) };
        if last_ns.is_some_and(|l| super::ns_since(a.stamp_ns, l) < SPACING_NS) {
            return;
        }
        self.push_entry(a);
    }

    /// [`Self::push`]'s entry of `a`, at least [`SPACING_NS`] after the newest.
    #[inline(never)]
    fn push_entry(&mut self, a: Angles<S>) {
        let offset = |base_ns: i64| a.stamp_ns.checked_sub(base_ns).and_then(|d| i32::try_from(d).ok());
        let offset_ns = match offset(self.entries.base_ns) {
            Some(o) if self.len > 0 => o,
            _ => {
                // This entry becomes the stamps' base; the entries too old for it are dropped.
                let new_base = a.stamp_ns;
                for k in 1..=self.entries_kept() {
                    let i = self.slot(k);
                    if let Some(o) = offset(self.entries.stamp_ns(i)).and_then(i32::checked_neg) {
                        self.entries.offsets_ns[i] = o;
                    } else {
                        self.len = k - 1;
                        break;
                    }
                }
                self.entries.base_ns = new_base;
                0
            }
        };
        let angles = [a.left_rad, a.right_rad, a.gyro_rad];
        self.entries.offsets_ns[self.head] = offset_ns;
        self.entries.angles[self.head] = angles;
        self.head = if self.head + 1 == LEN { 0 } else { self.head + 1 };
        self.len = (self.len + 1).min(LEN);
    }

    /// The entry at ring index `i` as cumulative angles (in f64 the stored ones).
    #[cfg(any(test, feature = "latency-scan"))]
    fn at_index(&self, i: usize) -> Angles {
        let [left_rad, right_rad, gyro_rad] = self.entries.angles[i];
        self.absolute(&Angles { stamp_ns: self.entries.stamp_ns(i), left_rad, right_rad, gyro_rad })
    }

    /// Cumulative (left, right) angles at `stamp_ns`, interpolated between the entries around it
    /// (a binary search: the entries are in time order); `None` outside the history. The test's
    /// reference for [`RateWindow::summed_angles_on_grid`].
    #[cfg(all(test, feature = "latency-scan"))]
    pub fn angles_at(&self, stamp_ns: i64) -> Option<(f64, f64)> {
        let latest = self.latest?;
        let entry = |k: usize| self.entry(k);
        if self.len == 0 || stamp_ns > latest.stamp_ns || stamp_ns < entry(self.len).stamp_ns {
            return None;
        }
        // The newest entry at or before `stamp_ns`: entries get older as k grows.
        let (mut lo, mut hi) = (0, self.len);
        while lo < hi {
            let mid = usize::midpoint(lo, hi);
            if entry(mid).stamp_ns <= stamp_ns { hi = mid } else { lo = mid + 1 }
        }
        let (e, after) = (entry(lo), entry(lo.saturating_sub(1)));
        let span = after.stamp_ns.saturating_sub(e.stamp_ns);
        if span <= 0 {
            return Some((e.left_rad, e.right_rad));
        }
        let f = stamp_ns.saturating_sub(e.stamp_ns) as f64 / span as f64;
        Some((
            e.left_rad + f * (after.left_rad - e.left_rad),
            e.right_rad + f * (after.right_rad - e.right_rad),
        ))
    }

    /// The grid `newest_ns - i step_ns` for `i = 0..K`, walked back through the history in one
    /// sweep: for each grid time `t` the history can place, `each(i, t, k)` with `k >= 1` the
    /// age of the entry at or before `t` ([`Self::entry`]; `k - 1` is the one after it, or the
    /// latest sample itself past it, where the last step's rate carries on). Stops where the
    /// history does not reach.
    #[cfg(feature = "latency-scan")]
    fn walk_grid<const K: usize>(
        &self,
        newest_ns: i64,
        step_ns: i64,
        mut each: impl FnMut(usize, i64, usize),
    ) {
        let Some(latest) = self.latest else { return };
        let mut k = 0; // entry(k) is the newest entry at or before the query, once found
        for i in 0..K {
            let t = newest_ns.saturating_sub(i as i64 * step_ns);
            if t > latest.stamp_ns && self.len == 0 {
                continue;
            }
            while k < self.len && self.entry(k).stamp_ns > t {
                k += 1;
            }
            if self.entry(k).stamp_ns > t {
                break; // older than the history
            }
            each(i, t, k.max(1));
        }
    }

    /// The sample `k` back from the latest (`k = 0`: the latest), `k <= len`; only where
    /// [`Self::latest`] is set.
    #[cfg(feature = "latency-scan")]
    fn entry(&self, k: usize) -> Angles {
        match (k, self.latest) {
            (0, Some(latest)) => self.absolute(&latest),
            _ => self.at_index(self.slot(k)),
        }
    }

    /// Summed (left + right) angles at `newest_ns - k step_ns` for `k = 0..K`, interpolated, in one
    /// sweep back through the history (extrapolated at the last step's rate past the latest
    /// sample); `NaN` where the history does not reach.
    ///
    /// The sweep of [`Self::walk_grid`] with the entries' stamps read directly, each pair of
    /// entries' sums taken once, not at every grid point between them, and the stamps'
    /// differences plain: the same operations on the same values, so the same bits as
    /// [`Self::summed_angles_on_grid_walked`] (the test's reference), for about a quarter of the
    /// instructions. Where a grid time would saturate, a product `i step` wrap or a difference
    /// of stamps not fit an `i64` ([`Self::differences_fit`]), or the history holds no entry,
    /// the walked sweep answers, saturating each.
    #[cfg(feature = "latency-scan")]
    pub fn summed_angles_on_grid<const K: usize>(&self, newest_ns: i64, step_ns: i64) -> [f64; K] {
        let Some(latest) = self.latest else { return [f64::NAN; K] };
        let latest_ns = latest.stamp_ns;
        let oldest_ns = i64::try_from(K.saturating_sub(1))
            .ok()
            .and_then(|last| last.checked_mul(step_ns))
            .and_then(|reach| newest_ns.checked_sub(reach))
            .filter(|_| step_ns >= 0);
        let plain = self.len > 0
            && oldest_ns.is_some_and(|oldest_ns| self.differences_fit(latest_ns, oldest_ns, newest_ns));
        if !plain {
            return self.summed_angles_on_grid_walked(newest_ns, step_ns);
        }
        let mut out = [f64::NAN; K];
        let (len, entries) = (self.len, &self.entries);
        // The sweep ([`Sweep`]): `k` the age of the newest entry at or before the grid time (0:
        // the latest sample), `slot` its ring slot, `s_ns` its stamp.
        let (mut k, mut slot, mut s_ns) = (0, self.head, latest_ns);
        // The pair (entry(pair), entry(pair - 1)) the grid point falls between: the older one's
        // stamp and summed angles, the span to the newer one and the newer less the older, summed
        // as `summed_angles_on_grid_walked` sums them (the newer one's sum is the older one's of
        // the pair before, when the sweep moves back by one entry).
        let mut pair = usize::MAX;
        let (mut e_ns, mut e_sum, mut span, mut span_f, mut rise) = (0_i64, 0.0, 0_i64, 0.0, 0.0);
        let mut t = newest_ns;
        for o in &mut out {
            while k < len && s_ns > t {
                k += 1;
                slot = back(slot);
                s_ns = entries.stamp_ns(slot);
            }
            // (Short of `len`, the loop stopped on an entry at or before `t`.)
            if s_ns > t {
                break; // older than the history
            }
            let kk = k.max(1);
            if kk != pair {
                let e = self.at_index(if k == 0 { back(self.head) } else { slot });
                let (after_ns, after_sum) = if kk == pair.wrapping_add(1) {
                    (e_ns, e_sum)
                } else {
                    let a = self.entry(kk - 1);
                    (a.stamp_ns, a.left_rad + a.right_rad)
                };
                e_ns = e.stamp_ns;
                e_sum = e.left_rad + e.right_rad;
                span = after_ns.wrapping_sub(e.stamp_ns);
                span_f = span as f64;
                rise = after_sum - e.left_rad - e.right_rad;
                pair = kk;
            }
            let f = if span > 0 { t.wrapping_sub(e_ns) as f64 / span_f } else { 0.0 };
            *o = e_sum + f * rise;
            // (Past the last grid time this may wrap: it is not read then.)
            t = t.wrapping_sub(step_ns);
        }
        out
    }

    /// Whether every difference of two stamps [`Self::summed_angles_on_grid`] takes fits in an
    /// `i64`: the entries' (the base plus an `i32` offset), the latest sample's and the grid's
    /// times (from `oldest_ns` to `newest_ns`) all lie within an interval whose length does.
    /// Then no difference of them saturates, and [`Self::summed_angles_on_grid`]'s plain sweep gives the
    /// same bits.
    #[cfg(feature = "latency-scan")]
    #[inline]
    fn differences_fit(&self, latest_ns: i64, oldest_ns: i64, newest_ns: i64) -> bool {
        const OFFSETS: i64 = 1 << 31;
        let base = self.entries.base_ns;
        let (Some(low), Some(high)) = (base.checked_sub(OFFSETS), base.checked_add(OFFSETS)) else {
            return false;
        };
        let low = low.min(latest_ns).min(oldest_ns);
        let high = high.max(latest_ns).max(newest_ns);
        high.checked_sub(low).is_some()
    }

    /// Points `at` (in increasing order, `< K`) of [`Self::summed_angles_on_grid`]'s grid, with
    /// `step_ns >= 0`: the same bits, without the points between. (The sweep's entry for a grid
    /// time is the newest one, from the latest back, at or before it: where it stops for one time
    /// is where a sweep from the start would stop, so the sweep can pass the others by.)
    #[cfg(feature = "latency-scan")]
    pub fn summed_angles_on_grid_at<const K: usize, const N: usize>(
        &self,
        newest_ns: i64,
        step_ns: i64,
        at: [usize; N],
    ) -> [f64; N] {
        debug_assert!(step_ns >= 0 && at.windows(2).all(|w| w[0] <= w[1]) && at.iter().all(|&i| i < K));
        let mut out = [f64::NAN; N];
        let Some(latest) = self.latest else { return out };
        let len = self.len;
        if len == 0 {
            let all: [f64; K] = self.summed_angles_on_grid_walked(newest_ns, step_ns);
            return at.map(|i| all[i]);
        }
        let mut sweep = Sweep::from_latest(self.head, latest.stamp_ns);
        for (&i, o) in at.iter().zip(out.iter_mut()) {
            let t = newest_ns.saturating_sub(i as i64 * step_ns);
            if !sweep.back_to(t, len, &self.entries) {
                break; // older than the history
            }
            let kk = sweep.k.max(1);
            let (e, after) = (self.entry(kk), self.entry(kk - 1));
            let span = after.stamp_ns.saturating_sub(e.stamp_ns);
            let f = if span > 0 { t.saturating_sub(e.stamp_ns) as f64 / span as f64 } else { 0.0 };
            *o = e.left_rad + e.right_rad + f * (after.left_rad + after.right_rad - e.left_rad - e.right_rad);
        }
        out
    }

    /// [`Self::summed_angles_on_grid`] through [`Self::walk_grid`], each grid point on its own.
    #[cfg(feature = "latency-scan")]
    pub fn summed_angles_on_grid_walked<const K: usize>(&self, newest_ns: i64, step_ns: i64) -> [f64; K] {
        let mut out = [f64::NAN; K];
        self.walk_grid::<K>(newest_ns, step_ns, |i, t, k| {
            let (e, after) = (self.entry(k), self.entry(k - 1));
            let span = after.stamp_ns.saturating_sub(e.stamp_ns);
            let f = if span > 0 { t.saturating_sub(e.stamp_ns) as f64 / span as f64 } else { 0.0 };
            out[i] =
                e.left_rad + e.right_rad + f * (after.left_rad + after.right_rad - e.left_rad - e.right_rad);
        });
        out
    }

    /// [`Self::summed_angles_on_grid`] less the latest sample's summed angles, in `T`: each entry's
    /// angles are taken from the latest's in f64 (they are cumulative, and large after a long
    /// drive) and the interpolation runs in `T` on those differences (a second of history: tens of
    /// radians, to micro-radians in f32). What the single-precision latency scan uses, where the
    /// differences of the grid are all it needs.
    #[cfg(feature = "latency-scan")]
    pub fn summed_angles_on_grid_from_latest<const K: usize, T: Real>(
        &self,
        newest_ns: i64,
        step_ns: i64,
    ) -> [T; K] {
        let mut out = [T::of(f64::NAN); K];
        let Some(latest) = self.latest.map(|a| self.absolute(&a)) else { return out };
        // The last two entries' summed angles from the latest's (k, value): consecutive grid
        // points share one.
        let mut memo = [(usize::MAX, T::zero()); 2];
        let mut from_latest = |k: usize| {
            if let Some(&(_, v)) = memo.iter().find(|m| m.0 == k) {
                return v;
            }
            let a = self.entry(k);
            let v = T::of(a.left_rad - latest.left_rad) + T::of(a.right_rad - latest.right_rad);
            memo = [memo[1], (k, v)];
            v
        };
        self.walk_grid::<K>(newest_ns, step_ns, |i, t, k| {
            let (e_ns, after_ns) = (self.entry(k).stamp_ns, self.entry(k - 1).stamp_ns);
            let span = after_ns.saturating_sub(e_ns);
            let f = if span > 0 {
                T::seconds_of_ns(t.saturating_sub(e_ns)) / T::seconds_of_ns(span)
            } else {
                T::zero()
            };
            let (e, after) = (from_latest(k), from_latest(k - 1));
            out[i] = e + f * (after - e);
        });
        out
    }

    /// The mean rates from the newest entry at least [`SPAN_NS`] old (or the oldest) to the
    /// latest, in `T` (in f32 the rates in `T`, see [`Self::rates_over`]).
    pub fn rates_in<T: Real>(&self) -> Option<Rates<T>> {
        self.rates_over::<T>(SPAN_NS)
    }

    /// Mean rates from the newest entry at least `span_ns` old (or the oldest) to the latest.
    /// The angles' differences in `S` (from the base in f32), the rates in `T`.
    pub fn rates_over<T: Real>(&self, span_ns: i64) -> Option<Rates<T>> {
        let latest = self.latest?;
        // The newest entry `k` back (1 the newest) with `latest - stamp >= span_ns`, else the
        // oldest (`k = entries_kept()`, the ring's): entries are at
        // least SPACING_NS apart in time order (`push`), so the test holds from some `k` on,
        // and a bisection finds that `k` (what walking back from the newest found, in a few
        // steps instead of up to SLOTS).
        if self.len == 0 {
            return None;
        }
        let old_enough =
            |k: usize| latest.stamp_ns.saturating_sub(self.entries.stamp_ns(self.slot(k))) >= span_ns;
        let (mut lo, mut hi) = (1, self.entries_kept());
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if old_enough(mid) { hi = mid } else { lo = mid + 1 }
        }
        let i = self.slot(lo);
        let span_ns = latest.stamp_ns.saturating_sub(self.entries.stamp_ns(i));
        if span_ns < MIN_SPAN_NS {
            return None;
        }
        let entry = self.entries.angles[i];
        let dt_s = T::seconds_of_ns(span_ns);
        let latest = [latest.left_rad, latest.right_rad, latest.gyro_rad];
        // (In f64 the cumulative angles' differences in f64, as ever.)
        let rate = |c: usize| T::of((latest[c] - entry[c]).to_f64()) / dt_s;
        Some(Rates { left_radps: rate(0), right_radps: rate(1), gyro_radps: rate(2) })
    }
}

/// A speed window in progress: wheel angles at its start, the GNSS speed integrated since, and
/// the lever arm's excess of antenna speed over along-track speed integrated the same way.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct SpeedWindow<S = f64> {
    pub start: Angles<S>,
    /// Trapezoid integral of the GNSS speed since `start` (m).
    pub gnss_distance_m: S,
    /// Trapezoid integral of the excess `|v_ant| - |v_along|` since `start` (m).
    pub excess_m: S,
    last_stamp_ns: i64,
    last_speed_mps: S,
    last_excess_mps: S,
    /// Sum of the squared trapezoid weights of finished samples (s^2), and the last one's.
    sum_weight2_s2: S,
    last_weight_s: S,
}

impl<S: Real> SpeedWindow<S> {
    pub fn start(start: Angles<S>, speed_mps: S, excess_mps: S) -> Self {
        Self {
            start,
            gnss_distance_m: S::zero(),
            excess_m: S::zero(),
            last_stamp_ns: start.stamp_ns,
            last_speed_mps: speed_mps,
            last_excess_mps: excess_mps,
            sum_weight2_s2: S::zero(),
            last_weight_s: S::zero(),
        }
    }

    /// Add a GNSS speed sample and its excess; false when the gap since the last one is too long.
    /// In the filter's scalar (a window's few seconds of samples need no more than f32's
    /// precision; in f64 the same operations as ever).
    pub fn add(&mut self, stamp_ns: i64, speed_mps: S, excess_mps: S, max_gap_s: f64) -> bool {
        let dt = S::seconds_of_ns(stamp_ns.saturating_sub(self.last_stamp_ns));
        if !(dt > S::zero() && dt <= S::of(max_gap_s)) {
            return false;
        }
        let half = S::of(0.5);
        self.gnss_distance_m += half * (self.last_speed_mps + speed_mps) * dt;
        self.excess_m += half * (self.last_excess_mps + excess_mps) * dt;
        let finished = self.last_weight_s + half * dt;
        self.sum_weight2_s2 += finished * finished;
        self.last_weight_s = half * dt;
        self.last_excess_mps = excess_mps;
        self.last_stamp_ns = stamp_ns;
        self.last_speed_mps = speed_mps;
        true
    }

    /// The latest GNSS speed added (m/s).
    pub fn last_speed_mps(&self) -> S {
        self.last_speed_mps
    }

    /// Variance factor of the integrated distance per unit speed variance (s^2).
    pub fn weight2_s2(&self) -> S {
        self.sum_weight2_s2 + self.last_weight_s * self.last_weight_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `rates_over`'s bisection finds the entry that walking back from the newest finds, for
    /// spans shorter and longer than the history, with uneven spacing and a wrapped ring.
    #[test]
    fn the_rate_base_is_the_walked_one() {
        let mut rng = crate::rng::Rng::new(3);
        let mut w = RateWindow::<f64>::default();
        let mut t = 0_i64;
        for step in 0..400 {
            t += 1_000_000 + (rng.normal().abs() * 6e6) as i64;
            let a = t as f64 * 1e-8;
            w.push(Angles { stamp_ns: t, left_rad: a, right_rad: 2.0 * a, gyro_rad: -a });
            let latest = w.latest.unwrap();
            for span_ns in [0, 5_000_000, 50_000_000, 200_000_000, 400_000_000, 2_000_000_000] {
                let mut walked = None;
                for k in 1..=w.entries_kept() {
                    let e = w.at_index(w.slot(k));
                    walked = Some(e);
                    if latest.stamp_ns - e.stamp_ns >= span_ns {
                        break;
                    }
                }
                let expected = walked.filter(|b| latest.stamp_ns - b.stamp_ns >= MIN_SPAN_NS).map(|b| {
                    let dt = (latest.stamp_ns - b.stamp_ns) as f64 * 1e-9;
                    (latest.left_rad - b.left_rad) / dt
                });
                let got = w.rates_over::<f64>(span_ns).map(|r| r.left_radps);
                assert_eq!(got.map(f64::to_bits), expected.map(f64::to_bits), "step {step}, span {span_ns}");
            }
        }
    }

    #[test]
    #[cfg(feature = "latency-scan")]
    fn angles_are_interpolated_inside_the_history_only() {
        let mut w = RateWindow::<f64>::default();
        for k in 0..300_i64 {
            let a = 0.01 * k as f64;
            w.push(Angles { stamp_ns: k * 5_000_000, left_rad: a, right_rad: 2.0 * a, gyro_rad: 0.0 });
        }
        // Entries every 10 ms; the latest sample at 1.495 s.
        for t_ms in [1495, 1490, 1487, 1000, 500] {
            let (l, r) = w.angles_at(t_ms * 1_000_000).unwrap();
            let want = 0.01 * t_ms as f64 / 5.0;
            assert!((l - want).abs() < 1e-9 && (r - 2.0 * want).abs() < 1e-9, "{t_ms} ms: {l} vs {want}");
        }
        assert_eq!(w.angles_at(1_496_000_000), None);
        assert_eq!(w.angles_at(100_000_000), None);
        // The grid sweep gives the same, summed.
        let grid: [f64; 200] = w.summed_angles_on_grid(1_495_000_000, 3_000_000);
        for (i, g) in grid.iter().enumerate() {
            let t = 1_495_000_000 - i as i64 * 3_000_000;
            match w.angles_at(t) {
                Some((l, r)) => assert!((g - (l + r)).abs() < 1e-9, "{i}"),
                None => assert!(g.is_nan(), "{i}"),
            }
        }
        // The same from the latest sample's angles, in f32.
        let from_latest: [f32; 200] = w.summed_angles_on_grid_from_latest(1_495_000_000, 3_000_000);
        let latest = grid[0];
        for (i, (g, r)) in grid.iter().zip(&from_latest).enumerate() {
            assert!(g.is_nan() == r.is_nan(), "{i}");
            assert!(g.is_nan() || (g - latest - f64::from(*r)).abs() < 1e-5, "{i}: {g} vs {r}");
        }
        // Past the latest sample (1.495 s), the last step's rate carries on.
        let ahead: [f64; 3] = w.summed_angles_on_grid(1_525_000_000, 10_000_000);
        for (i, g) in ahead.iter().enumerate() {
            let want = 3.0 * 0.01 * (1525 - 10 * i) as f64 / 5.0;
            assert!((g - want).abs() < 1e-9, "{i}: {g} vs {want}");
        }
    }

    /// The direct sweep gives the walked one's bits: grids reaching past the latest sample and
    /// past the oldest entry, uneven spacing, a wrapped ring, a latest sample older than the
    /// newest entry (stamps that went back) and an empty ring behind a latest sample.
    #[test]
    #[cfg(feature = "latency-scan")]
    fn the_direct_grid_sweep_is_the_walked_one() {
        let mut rng = crate::rng::Rng::new(7);
        let mut w = RateWindow::<f64>::default();
        let mut t = 1_000_000_000_i64;
        let (mut l, mut r) = (3.0, -2.0);
        let check = |w: &RateWindow<f64>, step: usize| {
            let Some(latest) = w.latest else { return };
            for (ahead_ns, step_ns) in [
                (0, 10_000_000),
                (100_000_000, 10_000_000),
                (37_000_000, 3_000_000),
                (-50_000_000, 7_000_000),
                (5_000_000, 25_000_000),
                (0, 0),
                (0, -10_000_000),
            ] {
                let newest = latest.stamp_ns + ahead_ns;
                let a: [f64; 61] = w.summed_angles_on_grid(newest, step_ns);
                let b: [f64; 61] = w.summed_angles_on_grid_walked(newest, step_ns);
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "step {step}, {ahead_ns} {step_ns}");
                if step_ns >= 0 {
                    let at = [0, 3, 3, 20, 40, 59, 60];
                    let c = w.summed_angles_on_grid_at::<61, 7>(newest, step_ns, at);
                    assert_eq!(
                        c.map(f64::to_bits),
                        at.map(|i| b[i].to_bits()),
                        "step {step}, {ahead_ns} {step_ns}"
                    );
                }
            }
            // Grid times that saturate, and grid times that do not whose differences from the
            // entries' stamps would (the saturating sweep, not the plain one).
            for (newest, step_ns) in [
                (i64::MIN + 7, 1_000_000),
                (-(1 << 62), 1 << 57),
                (i64::MIN + 1_000_000_000, 1_000_000),
                (i64::MAX - 5, 1_000_000),
                (-(1 << 62), 1_000_000),
            ] {
                let a: [f64; 61] = w.summed_angles_on_grid(newest, step_ns);
                let b: [f64; 61] = w.summed_angles_on_grid_walked(newest, step_ns);
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "step {step}, {newest} {step_ns}");
            }
        };
        for step in 0..3000 {
            let back = rng.normal() > 2.3;
            t += if back {
                -(rng.normal().abs() * 3e7) as i64
            } else {
                1_000_000 + (rng.normal().abs() * 4e6) as i64
            };
            l += 0.01 * rng.normal();
            r += 0.013 * rng.normal().abs();
            w.push(Angles { stamp_ns: t, left_rad: l, right_rad: r, gyro_rad: 0.0 });
            check(&w, step);
        }
        let lone = RateWindow::<f64> {
            latest: Some(Angles { stamp_ns: 5, left_rad: 1.0, right_rad: 2.0, gyro_rad: 0.0 }),
            ..Default::default()
        };
        check(&lone, usize::MAX);
    }

    /// Without the latency scan, the 20 ms ring gives a rate over up to 0.2 s from the entry a
    /// 20 ms history of any length gives (the same bits), and over more from its oldest entry:
    /// uneven sampling, gaps of up to 0.3 s.
    #[test]
    #[cfg(not(feature = "latency-scan"))]
    fn the_ring_keeps_the_rates_of_a_longer_history() {
        extern crate std;
        let mut rng = crate::rng::Rng::new(11);
        let mut w = RateWindow::<f64>::default();
        let mut history = std::vec::Vec::<Angles>::new();
        let mut t = 5_000_000_000_i64;
        for step in 0..20_000 {
            let gap =
                if rng.normal() > 2.5 { 300_000_000 } else { 1_000_000 + (rng.normal().abs() * 3e6) as i64 };
            t += gap;
            let a = t as f64 * 1e-8;
            let at = Angles { stamp_ns: t, left_rad: a, right_rad: 2.0 * a + rng.normal(), gyro_rad: -a };
            if history.last().is_none_or(|l| t - l.stamp_ns >= SPACING_NS) {
                history.push(at);
            }
            w.push(at);
            for span_ns in [0, 50_000_000, 120_000_000, SPAN_NS, 250_000_000, 400_000_000] {
                let got = w.rates_over::<f64>(span_ns).map(|r| r.right_radps);
                let kept = &history[history.len().saturating_sub(LEN)..];
                let from = kept.iter().rev().find(|e| t - e.stamp_ns >= span_ns).unwrap_or(&kept[0]);
                if span_ns <= SPAN_NS {
                    // The entry an unbounded history at the same spacing takes.
                    let longer = history.iter().rev().find(|e| t - e.stamp_ns >= span_ns);
                    assert_eq!(from.stamp_ns, longer.unwrap_or(&history[0]).stamp_ns, "step {step}");
                }
                let dt = (t - from.stamp_ns) as f64 * 1e-9;
                let want = (from.stamp_ns <= t - MIN_SPAN_NS).then(|| (at.right_rad - from.right_rad) / dt);
                assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "step {step}, span {span_ns}");
            }
        }
    }

    #[test]
    fn rates_over_quantised_samples_are_smooth() {
        let mut w = RateWindow::<f64>::default();
        let tick = core::f64::consts::TAU / 100.0;
        for k in 0..2000_i64 {
            let t = k * 1_000_000;
            let true_angle = 30.0 * (k as f64) * 1e-3; // 30 rad/s
            let q = libm::floor(true_angle / tick) * tick;
            w.push(Angles { stamp_ns: t, left_rad: q, right_rad: q, gyro_rad: 0.1 * k as f64 * 1e-3 });
        }
        let r = w.rates_in::<f64>().unwrap();
        // One tick over 0.2 s is 0.31 rad/s.
        assert!((r.left_radps - 30.0).abs() < 0.35, "{r:?}");
    }

    /// The stamps are `i32` offsets from a base that moves: every entry's stamp is the one pushed
    /// (far from zero, across rebases), and a gap of more than `i32::MAX` ns between two entries
    /// drops the entries before it: no rate over the gap, a rate again once the samples after it
    /// span 50 ms, and then the rate of those samples alone.
    #[test]
    fn stamps_are_kept_exactly_and_a_long_gap_restarts_the_history() {
        let mut w = RateWindow::<f64>::default();
        let start = 1_700_000_000_000_000_000_i64;
        let mut t = start;
        let mut pushed = [0_i64; 2_000];
        for k in 0..2_000_i64 {
            t += SPACING_NS + (k % 7) * 1_000_000;
            let a = Angles { stamp_ns: t, left_rad: k as f64, right_rad: 2.0 * k as f64, gyro_rad: 0.0 };
            w.push(a);
            pushed[k as usize] = t;
            for j in 1..=w.len {
                assert_eq!(w.at_index(w.slot(j)).stamp_ns, pushed[k as usize + 1 - j], "{k} {j}");
            }
        }
        assert!(w.rates_in::<f64>().is_some());
        // 3 s without an entry (a max_wheel_gap_s over 3 s lets it through).
        t += 3_000_000_000;
        w.push(Angles { stamp_ns: t, left_rad: 0.0, right_rad: 0.0, gyro_rad: 0.0 });
        assert_eq!(w.len, 1);
        assert!(w.rates_in::<f64>().is_none());
        for k in 1..=10_i64 {
            let a =
                Angles { stamp_ns: t + k * 10_000_000, left_rad: k as f64, right_rad: 0.0, gyro_rad: 0.0 };
            w.push(a);
        }
        let r = w.rates_in::<f64>().unwrap();
        assert!((r.left_radps - 100.0).abs() < 1e-9, "{r:?}");
        // An entry is dropped only when the one pushed is more than i32::MAX ns after it.
        let mut w = RateWindow::<f64>::default();
        let at = |stamp_ns: i64| Angles { stamp_ns, ..Angles::default() };
        for stamp_ns in [-5, 2_000_000_000, 2_147_483_642] {
            w.push(at(stamp_ns));
        }
        assert_eq!(w.len, 3);
        w.push(at(2_147_483_642 + SPACING_NS));
        assert_eq!((w.len, w.at_index(w.slot(w.len)).stamp_ns), (3, 2_000_000_000));
    }

    /// In f32, far into a drive (cumulative angles of 1e5 rad, a gyro integral of 1e3 rad), the
    /// rates are the f64 window's to 1e-5 rad/s (a few f32 ulps of 31 rad/s): the entries are
    /// kept less a base that moves with the window, across its rebases and a clear.
    #[test]
    fn the_f32_window_keeps_its_rates_far_into_a_drive() {
        let (mut w64, mut w32) = (RateWindow::<f64>::default(), RateWindow::<f32>::default());
        let tick = core::f64::consts::TAU / 100.0;
        for k in 0..20_000_i64 {
            let t = 1_000_000_000_000 + k * 1_000_000;
            let s = k as f64 * 1e-3;
            let left = libm::floor((1e5 + 30.0 * s + libm::sin(s)) / tick) * tick;
            let right = libm::floor((1e5 + 31.0 * s) / tick) * tick;
            let a = Angles { stamp_ns: t, left_rad: left, right_rad: right, gyro_rad: 1e3 - 0.3 * s };
            if k == 12_345 {
                w64.clear();
                w32.clear();
            }
            w64.push(a);
            // (As the filter keeps them: from the base, moved when far.)
            w32.set_wheel_base(a.left_rad, a.right_rad);
            w32.push(w32.relative(&a));
            if let Some(by) = w32.far() {
                w32.rebase(by);
            }
            for span_ns in [SPAN_NS, 400_000_000] {
                let (r64, r32) = (w64.rates_over::<f64>(span_ns), w32.rates_over::<f32>(span_ns));
                assert_eq!(r64.is_some(), r32.is_some(), "{k}");
                if let (Some(a), Some(b)) = (r64, r32) {
                    for (x, y) in [
                        (a.left_radps, b.left_radps),
                        (a.right_radps, b.right_radps),
                        (a.gyro_radps, b.gyro_radps),
                    ]
                    .map(|(x, y)| (x, f64::from(y)))
                    {
                        assert!((x - y).abs() < 1e-5, "{k}: {x} against {y}");
                    }
                }
            }
        }
    }
}
