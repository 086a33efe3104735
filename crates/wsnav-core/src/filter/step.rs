//! A radius step across a standstill (a tyre changed, a wheel swapped): after the car stood for
//! [`STEP_STOP_NS`] or longer, the innovations of its next [`STEP_WATCH_WINDOWS`] GNSS speed
//! windows (two minutes of driving) are watched, and a lasting inconsistency reopens the radii to the cold-start uncertainty, so that
//! the filter takes the new radius within a minute instead of never.
//!
//! Why: a calibrated filter's radii are sure to a few hundredths of a millimetre, so a tyre 2 %
//! larger (6 mm) puts every GNSS speed window and course (or the gyro's yaw window) beyond the
//! gate: gated, they teach the filter nothing, and the radius stays 6 mm off for as long as one
//! drives. Per kind (the speed windows: the mean radius; the heading updates: the radii's
//! difference), blocks of at least [`STEP_BLOCK_UPDATES`] updates spanning [`STEP_BLOCK_S`]
//! keep their mean NIS (gated ones included): a consistent filter's is about 1; above
//! [`STEP_MEAN_NIS`] ([`super::warm::WATCH_MEAN_NIS`]) in [`STEP_BLOCKS`] blocks in a row
//! (15 s or more: a GNSS multipath episode lasts seconds) the radii have stepped. Consistent
//! blocks of both kinds end the watch early.
//!
//! A speed window is judged against what the speed model knows less well than a calibrated
//! radius ([`step_nis`]): the GNSS speed's timing, which the latency scan leaves unapplied below
//! [`super::UNAPPLIED_LATENCY_S`] (`a dt` while the speed changes, and braking slip, which reads
//! the same way), is added to its innovation variance; a window in a turn is no evidence (the
//! lever arm's excess). A radius step puts `v dR / R` into every window, steady ones on a
//! straight included, where nothing else does; the windows after a standstill are setting off
//! and braking for the next stop. Judged at the bare innovation variance, the first two minutes
//! after a stop-and-go stop read as a tyre change and the radii were reopened (random drives
//! 2070, 2093 and 2098 of `distribution -- 2000 100`, seconds to a minute before their outages:
//! 0.36 -> 12.8 % on 2070).

use super::model::{Model, RADII, Radii as _};
use super::observation::Kind;
use super::transition::flush;
use super::{Filter, sq};
use crate::error::Result;
use crate::real::Real;

/// A standstill at least this long (ns) may have been a tyre change.
pub(super) const STEP_STOP_NS: i64 = 2_000_000_000;
/// Speed windows after it that are watched (one a second of driving with GNSS: two minutes).
const STEP_WATCH_WINDOWS: u32 = 120;
/// Updates per block, at least...
const STEP_BLOCK_UPDATES: u32 = 8;
/// ...over at least this long (s).
const STEP_BLOCK_S: f64 = 5.0;
/// A block whose mean NIS exceeds this is inconsistent.
const STEP_MEAN_NIS: f64 = super::warm::WATCH_MEAN_NIS;
/// Inconsistent blocks in a row of one kind that make a step.
const STEP_BLOCKS: u32 = 3;
/// Consistent blocks of each kind that end the watch.
const STEP_CONFIRMING: u32 = 2;
/// Timing of the GNSS speed the speed model may be off by (s): what the latency scan leaves
/// unapplied.
const STEP_TIMING_S: f64 = super::UNAPPLIED_LATENCY_S;
/// A speed window turning faster than this (rad/s) is no step evidence: 5 cm/s across a 1 m
/// lever arm.
const STEP_MAX_TURN_RADPS: f64 = 0.05;

/// The NIS a speed window with innovation `innovation_mps` at `nis` counts as step evidence, its
/// GNSS speed changing at `speed_change_mps2` and turning at `turn_radps`; `None` in a turn (see
/// the module docs). The turn is one measured apart from the wheels (the GNSS course's rate;
/// `None` where there is none, near a standstill, where the lever arm's excess is small): a
/// stepped radius turns the wheels' yaw on every straight (6 mm on one wheel: 0.08 rad/s at
/// 10 m/s), which would hide the step. In the filter's scalar (in f64 the same operations).
pub(super) fn step_nis<S: Real>(
    innovation_mps: S,
    nis: S,
    speed_change_mps2: S,
    turn_radps: Option<S>,
) -> Option<S> {
    if turn_radps.is_some_and(|r| r.abs() > S::of(STEP_MAX_TURN_RADPS)) || !nis.is_finite() {
        return None;
    }
    let y2 = innovation_mps * innovation_mps;
    if y2 == S::zero() || nis <= S::zero() {
        return Some(S::zero());
    }
    let timing = speed_change_mps2 * S::of(STEP_TIMING_S);
    Some(y2 / (y2 / nis + timing * timing))
}

/// One kind's block (24 B: the block's start as a [`MaybeNs`](super::MaybeNs), the blocks in
/// bytes: at most [`STEP_BLOCKS`] bad ones in a row, and good ones saturating, only ever
/// compared with [`STEP_CONFIRMING`]).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Block<S = f64> {
    sum: S,
    updates: u32,
    since_ns: super::MaybeNs,
    bad_in_row: u8,
    good: u8,
}

impl<S: Real> Default for Block<S> {
    fn default() -> Self {
        Self { sum: S::zero(), updates: 0, since_ns: super::MaybeNs::NONE, bad_in_row: 0, good: 0 }
    }
}

/// The watch of the first stretch after a standstill; see the module docs.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(super) struct StepWatch<S: Real = f64> {
    /// Armed: the car set off after a long standstill; the speed windows since.
    armed: Option<u32>,
    /// Speed windows; heading updates (course, yaw window, wheel heading); their sums in the
    /// filter's scalar.
    blocks: [Block<S>; 2],
}

impl<S: Real> Default for StepWatch<S> {
    fn default() -> Self {
        Self { armed: None, blocks: [Block::default(); 2] }
    }
}

impl<S: Real> StepWatch<S> {
    /// The car sets off at `stamp_ns` after standing `stood_ns`.
    /// (A watch under way goes on: in stop-and-go traffic the stretches between stops are
    /// shorter than the evidence a step needs.)
    pub(super) fn set_off(&mut self, stood_ns: i64) {
        if stood_ns >= STEP_STOP_NS {
            match self.armed.as_mut() {
                Some(windows) => *windows = 0,
                None => *self = Self { armed: Some(0), ..Self::default() },
            }
        }
    }
}

impl<const N: usize, M: Model, S: Real, C: super::ConfigStore> Filter<N, M, S, C> {
    /// Record an update's NIS while the first stretch after a standstill is watched; reopen
    /// the radii when one kind has been inconsistent for [`STEP_BLOCKS`] blocks in a row. An
    /// update that is no evidence (`nis` `None`: a speed window in a turn, [`step_nis`]) still
    /// counts towards the watch's length, not into a block.
    /// (In the filter's scalar: in f64 the same operations as ever.)
    pub(super) fn watch_step(&mut self, kind: Kind, nis: Option<S>, stamp_ns: i64) -> Result<()> {
        let slot = match kind {
            Kind::Speed => 0,
            Kind::Course | Kind::YawWindow | Kind::WheelHeading => 1,
            Kind::Position => return Ok(()),
        };
        let w = &mut self.step_watch;
        let Some(windows) = w.armed.as_mut() else { return Ok(()) };
        if slot == 0 {
            *windows += 1;
            if *windows > STEP_WATCH_WINDOWS {
                w.armed = None;
                return Ok(());
            }
        }
        let Some(nis) = nis else { return Ok(()) };
        let b = &mut w.blocks[slot];
        b.sum += if nis.is_finite() { nis } else { S::zero() };
        b.updates += 1;
        let since = b.since_ns.get_or_insert(stamp_ns);
        if b.updates < STEP_BLOCK_UPDATES
            || S::seconds_of_ns(stamp_ns.saturating_sub(since)) < S::of(STEP_BLOCK_S)
        {
            return Ok(());
        }
        let mean = b.sum / S::of_i64(i64::from(b.updates));
        (b.sum, b.updates, b.since_ns) = (S::zero(), 0, super::MaybeNs::NONE);
        if mean <= S::of(STEP_MEAN_NIS) {
            b.bad_in_row = 0;
            b.good = b.good.saturating_add(1);
            if w.blocks.iter().all(|b| u32::from(b.good) >= STEP_CONFIRMING) {
                w.armed = None;
            }
            return Ok(());
        }
        b.bad_in_row = b.bad_in_row.saturating_add(1);
        if u32::from(b.bad_in_row) < STEP_BLOCKS {
            return Ok(());
        }
        *w = StepWatch::default();
        let cold = sq(self.config.get().tuning.initial_radius_sigma_m);
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(());
        };
        for i in RADII..RADII + if M::Radii::INDIVIDUAL { 2 } else { 1 } {
            ekf.reset_block(&[i], S::of(cold))?;
        }
        self.stats.radius_steps += 1;
        Ok(())
    }
}
