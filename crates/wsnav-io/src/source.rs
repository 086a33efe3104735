//! Sources: a log as a stream of the core's measurements in header-stamp order.
//!
//! Every source is a [`Source`]: an iterator of [`SourceEvent`]s (a
//! [`Stamped`]`<`[`Measurement`]`>` with where it came from, or a skipped message) that also
//! tells what is in the log ([`LogInfo`]: channels, counts, time span, which channel feeds which
//! [`Sensor`]). [`open`] opens a file as one. The one source today is [`McapSource`], a ROS 2
//! MCAP log; a new input format (a CAN candump log, an NMEA file) is a module with a type that
//! implements [`Source`] and an arm in [`open`].
//!
//! How [`McapSource`] reads: files with a summary and chunk index are read through the index in log-time order, chunks
//! decompressed and CRC-checked ahead on their own thread (`chunks`; or inline on the caller's
//! thread, [`OpenOptions::prefetch`]), a few in memory at a time
//! (more only where chunks overlap in time), so memory stays flat in log length. Files without a
//! usable summary (unfinished or truncated recordings, a summary that fails its CRC) are scanned
//! once at open to list their channels, then read linearly in file order (`linear`). Either way
//! the decoded measurements pass through a bounded reorder buffer keyed by header stamp (default
//! window 2 s of log time), so messages a little out of order in the file come out by stamp.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use wsnav_core::measurement::{Measurement, Stamped, WheelSample};

mod open;

pub use open::info;
use open::{map_sensors, open_inner};

use crate::chunks::{ChunkPlan, ChunkReader};
use crate::decode::{ChannelDecoder, DecodeConfig, DecodeError, velocity_frame_problem};
pub use crate::event::{
    ChannelInfo, Diagnostics, LogInfo, RebuiltStamps, RefusedChannel, Sensor, Skipped, Source, SourceEvent,
    SourceItem,
};
use crate::linear::LinearReader;
use crate::schema::MessageType;
use crate::{Error, Result};

/// The error type of [`McapSource`].
pub type SourceError = Error;

/// The largest record (a chunk, decompressed) believed: a corrupt size field must not make
/// the reader allocate exabytes. rosbag2 writes chunks of a few MB.
pub(crate) const RECORD_LIMIT: usize = 256 << 20;
/// The most decompressed chunk bytes held at once where chunks overlap in time.
const MERGE_LIMIT: usize = 512 << 20;

/// Default reorder window: 2 s of log time.
pub const DEFAULT_REORDER_WINDOW_NS: u64 = 2_000_000_000;

/// A header stamp this far (ns, 10 minutes) from its channel's previous one is looked at
/// twice: a lone outlier (the channel's next messages come back) is skipped, a clock jump or a
/// gap (they stay) is let through. Far more than messages are out of order in any file (that is
/// the reorder window's business), far less than a stamp of 0 or 2038 is off.
pub const STRAY_STAMP_NS: i64 = 600_000_000_000;
/// Messages of a channel held back to tell an outlier from a jump: the suspect and four after it.
const LOOKAHEAD: usize = 5;
/// Log time a held message waits at most for the messages after it (ns), counted from the
/// next message read (whose log time may be far from a stray's).
const HOLD_NS: u64 = 2_000_000_000;
/// A stamp this far (ns) before those already handed out is a clock set back for good (a new
/// epoch: what came before is handed out first), not a message read too late.
const EPOCH_NS: i64 = 3_600_000_000_000;

/// Which channels feed which sensor, and how messages are decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicConfig {
    /// Wheel topic; `None` finds the one JointState channel.
    pub wheels: Option<String>,
    /// GNSS fix topic; `None` finds the one NavSatFix channel.
    pub gnss_fix: Option<String>,
    /// GNSS velocity topic; `None` finds the one TwistWithCovarianceStamped/TwistStamped channel.
    pub gnss_velocity: Option<String>,
    /// IMU topic; `None` finds the one Imu channel.
    pub imu: Option<String>,
    /// Joint names, wheel field and IMU axis.
    pub decode: DecodeConfig,
    /// Reorder window (ns of log time): a message leaves the buffer once this much log time has
    /// been read after it and no message with an earlier stamp is waiting. 0 disables reordering.
    pub reorder_window_ns: u64,
    /// The `[can]` mapping: CAN frames (candump logs, `can_msgs/msg/Frame` channels) decoded
    /// through a DBC.
    pub can: Option<crate::can::CanConfig>,
}

impl Default for TopicConfig {
    fn default() -> Self {
        Self {
            wheels: None,
            gnss_fix: None,
            gnss_velocity: None,
            imu: None,
            decode: DecodeConfig::default(),
            reorder_window_ns: DEFAULT_REORDER_WINDOW_NS,
            can: None,
        }
    }
}

impl TopicConfig {
    /// The configured topic of a sensor.
    pub fn topic(&self, sensor: Sensor) -> Option<&str> {
        match sensor {
            Sensor::Wheels => self.wheels.as_deref(),
            Sensor::GnssFix => self.gnss_fix.as_deref(),
            Sensor::GnssVelocity => self.gnss_velocity.as_deref(),
            Sensor::Imu => self.imu.as_deref(),
        }
    }
}

/// Open the log at `path` as a [`Source`], channels mapped to sensors by `config`.
///
/// Every log is read as ROS 2 MCAP today ([`McapSource::open`], whose errors these are; a file
/// that is not MCAP is [`Error::NotMcap`]). A new format adds its arm here.
pub fn open(path: impl AsRef<Path>, config: &TopicConfig) -> Result<Box<dyn Source>> {
    open_with(path, config, &OpenOptions::default())
}

/// [`open`] with [`OpenOptions`].
pub fn open_with(
    path: impl AsRef<Path>,
    config: &TopicConfig,
    options: &OpenOptions,
) -> Result<Box<dyn Source>> {
    Ok(Box::new(McapSource::open_with(path, config, options)?))
}

/// How a log is read (not what is read: the events are the same with any options).
#[derive(Clone, Debug)]
#[non_exhaustive]
pub struct OpenOptions {
    /// Read and decompress an indexed file's chunks ahead on a thread of their own (the
    /// default: a single log reads faster). `false` does it on the caller's thread, when the
    /// next chunk is needed: one thread per log, for running many logs side by side on a pool
    /// of workers, where that extra thread would only compete with the other logs' workers.
    pub prefetch: bool,
}

impl Default for OpenOptions {
    fn default() -> Self {
        Self { prefetch: true }
    }
}

impl OpenOptions {
    /// The defaults (prefetch on).
    pub fn new() -> Self {
        Self::default()
    }

    /// Set [`prefetch`](Self::prefetch).
    #[must_use]
    pub fn prefetch(mut self, prefetch: bool) -> Self {
        self.prefetch = prefetch;
        self
    }
}

#[derive(Debug)]
struct ChannelSlot {
    sensor: Sensor,
    kind: MessageType,
    /// Decodes this channel's messages (and remembers their layout).
    decoder: ChannelDecoder,
    topic: Arc<str>,
    count: u64,
    guard: StampGuard,
    /// A CAN channel's frozen-stamp judgement, per frame identifier: a bus logger stamps frames
    /// in bursts (several identifiers, one stamp), which is no frozen clock; a stamp repeated
    /// by one identifier's frames is.
    can_guards: std::collections::BTreeMap<u32, StampGuard>,
}

impl ChannelSlot {
    /// Number the next message of this channel.
    #[inline]
    fn next_index(&mut self) -> u64 {
        self.count += 1;
        self.count - 1
    }

    /// Through the stamp guard into the reorder buffer (or held by the guard, counted in
    /// `held`).
    #[inline]
    fn queue(&mut self, item: SourceItem, reads: u64, reorder: &mut Reorder, held: &mut usize) {
        match self.guard.push(item, reads) {
            Some(item) => reorder.insert_fast(&self.topic, item),
            None => *held += 1,
        }
    }

    /// Message `index` skipped for `reason`, handed out at once.
    fn skip(&self, index: u64, log_time_ns: u64, reason: DecodeError, reorder: &mut Reorder) {
        reorder.ready.push_back(SourceEvent::Skipped(Skipped {
            sensor: self.sensor,
            topic: Arc::clone(&self.topic),
            index,
            log_time_ns,
            reason,
        }));
    }
}

/// What the guard makes of one message's stamp before the reorder buffer.
enum Decision {
    Accept(SourceItem),
    /// A lone outlier; the stamp around which the channel's others lie.
    Outlier(SourceItem, i64),
}

/// Per channel: frozen stamps rebuilt (or skipped), and lone outliers told from clock jumps by
/// looking at the messages after them.
#[derive(Debug, Default)]
struct StampGuard {
    /// The previous message's raw stamp and log time.
    prev: Option<(i64, u64)>,
    /// Log time minus stamp of the last message whose stamp moved (ns).
    offset: Option<i128>,
    /// How much that offset has been jumping about lately (a decaying maximum, ns), and the
    /// channel's recent stamp period (ns): log times can rebuild stamps only when the offset
    /// is steadier than half a period (receive times, not shuffled or jittered ones).
    offset_jitter_ns: i128,
    period_ns: i128,
    /// Messages in a row with the previous raw stamp, after the first.
    run: u64,
    /// Stamps rebuilt from log times, the first one's index, the longest frozen time (ns).
    rebuilt: u64,
    first_rebuilt: u64,
    longest_frozen_ns: i64,
    /// The last stamp let through (ns).
    last: Option<i64>,
    /// Messages held back: at the channel's start, and from a suspect stamp on.
    held: VecDeque<SourceItem>,
    /// Messages read (all channels) when the hold began, and the log time of the first one read
    /// after it: the hold's clock.
    hold_began: u64,
    wait_from_ns: Option<u64>,
}

fn near(a: i64, b: i64) -> bool {
    a.abs_diff(b) <= STRAY_STAMP_NS.unsigned_abs()
}

impl StampGuard {
    /// A frozen stamp: rebuilt from the log time where log times go on steadily
    /// (`Ok(Some(stamp))`), let through once (a duplicate), skipped from the third message with
    /// one stamp on.
    #[inline]
    fn repair(&mut self, stamp_ns: i64, log_time_ns: u64, index: u64) -> Result<Option<i64>, DecodeError> {
        let prev = self.prev.replace((stamp_ns, log_time_ns));
        match prev {
            Some((p, prev_log)) if p == stamp_ns => {
                self.run += 1;
                if let Some(offset) = self.offset
                    && log_time_ns > prev_log
                    && self.period_ns > 0
                    && 2 * self.offset_jitter_ns < self.period_ns
                {
                    let rebuilt =
                        (i128::from(log_time_ns) - offset).clamp(i64::MIN.into(), i64::MAX.into()) as i64;
                    if rebuilt > stamp_ns {
                        if self.rebuilt == 0 {
                            self.first_rebuilt = index;
                        }
                        self.rebuilt += 1;
                        self.longest_frozen_ns = self.longest_frozen_ns.max(rebuilt.saturating_sub(stamp_ns));
                        return Ok(Some(rebuilt));
                    }
                }
                if self.run >= 2 {
                    return Err(DecodeError::RepeatedStamp { stamp_ns, run: self.run + 1 });
                }
                Ok(None)
            }
            _ => {
                let offset = i128::from(log_time_ns) - i128::from(stamp_ns);
                if let (Some(before), Some((p, _))) = (self.offset, prev)
                    && self.run == 0
                {
                    let step = i128::from(stamp_ns) - i128::from(p);
                    self.period_ns =
                        if self.period_ns == 0 { step } else { (15 * self.period_ns + step) / 16 };
                    self.offset_jitter_ns = (offset - before).abs().max(self.offset_jitter_ns * 15 / 16);
                }
                self.run = 0;
                self.offset = Some(offset);
                Ok(None)
            }
        }
    }

    /// Let `item` through now, or hold it; `reads` counts the messages read so far.
    fn push(&mut self, item: SourceItem, reads: u64) -> Option<SourceItem> {
        let stamp = item.measurement.stamp_ns;
        if self.held.is_empty() {
            if self.last.is_some_and(|l| near(stamp, l)) {
                self.last = Some(stamp);
                return Some(item);
            }
            self.hold_began = reads;
            self.wait_from_ns = None;
        }
        self.held.push_back(item);
        None
    }

    /// Decide the held messages that can be decided: those near the last stamp let through at
    /// once; a suspect once four messages follow it, it waited [`HOLD_NS`], or the log ended.
    fn decide(&mut self, latest_log_ns: u64, reads: u64, end: bool, out: &mut Vec<Decision>) {
        if self.wait_from_ns.is_none() && reads > self.hold_began {
            self.wait_from_ns = Some(latest_log_ns);
        }
        let waited = self.wait_from_ns.is_some_and(|w| w.saturating_add(HOLD_NS) <= latest_log_ns);
        while let Some(front) = self.held.front() {
            let stamp = front.measurement.stamp_ns;
            let settled = self.last.is_some_and(|l| near(stamp, l));
            let ready = settled || end || self.held.len() >= LOOKAHEAD || waited;
            if !ready {
                return;
            }
            let around = match self.last {
                _ if settled => None,
                // The channel's first messages: the median of those held is the channel's time.
                None => {
                    let mut stamps: Vec<i64> = self.held.iter().map(|i| i.measurement.stamp_ns).collect();
                    stamps.sort_unstable();
                    let median = stamps[(stamps.len() - 1) / 2];
                    (!near(stamp, median)).then_some(median)
                }
                Some(last) => {
                    let back = self.held.iter().skip(1).any(|i| near(i.measurement.stamp_ns, last));
                    (back || (end && self.held.len() == 1)).then_some(last)
                }
            };
            let Some(item) = self.held.pop_front() else { return };
            if let Some(a) = around {
                out.push(Decision::Outlier(item, a));
            } else {
                self.last = Some(stamp);
                out.push(Decision::Accept(item));
            }
        }
    }
}

/// Wheel angles published modulo 2 pi, unwrapped in stamp order (`[joints] angle_wraps`): each
/// step gets the whole turns that bring it nearest the step the wheel's last rate predicts, so
/// a gap of several turns (messages dropped or skipped) keeps them while the speed holds.
#[derive(Debug, Default)]
struct AngleUnwrap {
    /// The last raw angles and their stamp (ns).
    last: Option<([f64; 2], i64)>,
    offset_rad: [f64; 2],
    /// Each wheel's rate over its last step (rad/s).
    rate_radps: [f64; 2],
}

/// Steps further apart than this (s) predict nothing: the speed may have changed.
const UNWRAP_RATE_HORIZON_S: f64 = 2.0;

impl AngleUnwrap {
    fn apply(&mut self, m: &mut Stamped<Measurement>) {
        use core::f64::consts::TAU;
        let Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) = &mut m.value else { return };
        let raw = [*left_rad, *right_rad];
        if !(raw[0].is_finite() && raw[1].is_finite()) {
            return;
        }
        if let Some((last, last_ns)) = self.last {
            let dt_s = m.stamp_ns.saturating_sub(last_ns) as f64 * 1e-9;
            for i in 0..2 {
                let d = raw[i] - last[i];
                let expected =
                    if dt_s > 0.0 && dt_s <= UNWRAP_RATE_HORIZON_S { self.rate_radps[i] * dt_s } else { 0.0 };
                let turns = ((expected - d) / TAU).round();
                self.offset_rad[i] += TAU * turns;
                if dt_s > 0.0 {
                    self.rate_radps[i] = (d + TAU * turns) / dt_s;
                }
            }
        }
        self.last = Some((raw, m.stamp_ns));
        *left_rad = raw[0] + self.offset_rad[0];
        *right_rad = raw[1] + self.offset_rad[1];
    }
}

#[derive(Debug)]
enum Reader {
    Indexed(Box<ChunkReader>),
    Linear(Box<LinearReader>),
    Done,
}

/// A ROS 2 MCAP log opened for reading; iterate it for [`SourceEvent`]s in header-stamp order.
///
/// Iteration yields `Ok` events, then at most one `Err` (a truncated or corrupt file, after
/// everything before the damage has been yielded), then `None`.
pub struct McapSource {
    info: LogInfo,
    reader: Reader,
    sink: Sink,
    fatal: Option<Error>,
    refused: Vec<RefusedChannel>,
}

/// Decoding and reordering state, apart from the reader so both can be borrowed at once.
#[derive(Debug)]
struct Sink {
    slots: Vec<Option<ChannelSlot>>,
    decode: DecodeConfig,
    reorder: Reorder,
    latest_log_time_ns: u64,
    /// Messages read, all channels.
    reads: u64,
    /// Messages held by the channels' stamp guards.
    held: usize,
    /// The guards have been told the log ended.
    finished: bool,
    /// A channel found unreadable while reading (a GNSS velocity frame nobody named).
    fatal: Option<Error>,
    file: PathBuf,
    /// The `[can]` DBC mapping, when a `can_msgs/msg/Frame` channel is read.
    can: Option<crate::can::CanDecoder>,
}

/// The reorder buffer and what it hands out.
#[derive(Debug)]
struct Reorder {
    window_ns: u64,
    /// Pending measurements sorted by [`release_key`], equal keys in read order; nearly sorted
    /// input makes insertion O(1).
    pending: VecDeque<SourceItem>,
    /// Skipped messages, handed out as soon as they are read (and a clock epoch's last
    /// measurements, handed out before the next epoch's).
    ready: VecDeque<SourceEvent>,
    /// The stamp and log time of the latest measurement handed out.
    last_released: Option<(i64, u64)>,
    /// The reorder window that would have placed every late message (ns).
    needed_window_ns: Option<u64>,
    /// `Some` when wheel angles wrap modulo 2 pi (`[joints] angle_wraps`).
    unwrap: Option<AngleUnwrap>,
}

impl core::fmt::Debug for McapSource {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("McapSource").field("info", &self.info).finish_non_exhaustive()
    }
}

impl McapSource {
    /// Open a log and map its channels to sensors (see [`TopicConfig`]).
    ///
    /// Errors: the file cannot be opened, is empty or not MCAP, a configured topic is missing or
    /// of the wrong type, or a sensor is ambiguous. A truncated file opens; iteration then yields
    /// what can be read and ends with the error.
    pub fn open(path: impl AsRef<Path>, config: &TopicConfig) -> Result<Self, SourceError> {
        Self::open_with(path, config, &OpenOptions::default())
    }

    /// [`open`](Self::open) with [`OpenOptions`]: the same events, read with or without the
    /// chunk prefetch thread.
    pub fn open_with(
        path: impl AsRef<Path>,
        config: &TopicConfig,
        options: &OpenOptions,
    ) -> Result<Self, SourceError> {
        let path = path.as_ref();
        let (mut info, summary, layout) = open_inner(path)?;
        let refused = map_sensors(&mut info, config, &layout)?;
        let max_id = info.channels.iter().map(|c| usize::from(c.id)).max().unwrap_or(0);
        let mut slots: Vec<Option<ChannelSlot>> = (0..=max_id).map(|_| None).collect();
        for c in &info.channels {
            if let (Some(sensor), Some(kind)) = (c.sensor, c.message_type()) {
                slots[usize::from(c.id)] = Some(ChannelSlot {
                    sensor,
                    kind,
                    decoder: ChannelDecoder::new(),
                    topic: Arc::from(c.topic.as_str()),
                    count: 0,
                    guard: StampGuard::default(),
                    can_guards: std::collections::BTreeMap::new(),
                });
            }
        }
        let reader = if info.channels.iter().all(|c| c.sensor.is_none()) {
            Reader::Done
        } else if let Some(summary) = &summary {
            let wanted: Vec<bool> = slots.iter().map(Option::is_some).collect();
            let plan =
                ChunkPlan::new(path.to_path_buf(), &summary.chunk_indexes, wanted, RECORD_LIMIT, MERGE_LIMIT);
            Reader::Indexed(Box::new(if options.prefetch {
                ChunkReader::spawn(plan)?
            } else {
                ChunkReader::inline(plan)
            }))
        } else {
            Reader::Linear(Box::new(LinearReader::open(path, RECORD_LIMIT)?))
        };
        let sink = Sink {
            slots,
            decode: config.decode.clone(),
            reorder: Reorder {
                window_ns: config.reorder_window_ns,
                pending: VecDeque::with_capacity(4096),
                ready: VecDeque::new(),
                last_released: None,
                needed_window_ns: None,
                unwrap: config.decode.angle_wraps.then(AngleUnwrap::default),
            },
            latest_log_time_ns: 0,
            reads: 0,
            held: 0,
            finished: false,
            fatal: None,
            file: path.to_path_buf(),
            can: match &config.can {
                Some(c)
                    if info.channels.iter().any(|ch| {
                        ch.sensor.is_some() && ch.message_type() == Some(MessageType::CanFrame)
                    }) =>
                {
                    Some(crate::can::CanDecoder::new(c)?)
                }
                _ => None,
            },
        };
        // With nothing to read, a damage the scan found is still the stream's end.
        let fatal = match (&reader, &info.scan_error) {
            (Reader::Done, Some(what)) => {
                Some(Error::Corrupt { file: path.to_path_buf(), offset: None, what: what.clone() })
            }
            _ => None,
        };
        Ok(Self { info, reader, sink, fatal, refused })
    }

    /// Channels, counts, time span and the sensor mapping.
    pub fn info(&self) -> &LogInfo {
        &self.info
    }

    /// The topic feeding a sensor, if any channel does.
    pub fn topic_of(&self, sensor: Sensor) -> Option<&str> {
        self.info.channel_of(sensor).map(|c| c.topic.as_str())
    }

    /// Read and queue one raw message. Returns false at the end or a fatal error.
    fn fill(&mut self) -> bool {
        if let Some((channel_id, log_time_ns, data)) = self.reader.next_message() {
            self.sink.accept(channel_id, log_time_ns, data);
            // Looked at before it is taken: `take` would move the (large) error slot every message.
            if self.sink.fatal.is_some()
                && let Some(e) = self.sink.fatal.take()
            {
                self.fatal = Some(e);
                self.reader = Reader::Done;
                return false;
            }
            true
        } else {
            // Called again after the end: keep the error already taken.
            if let Some(e) = self.reader.take_error() {
                self.fatal = Some(e);
            }
            self.reader = Reader::Done;
            false
        }
    }
}

impl Reader {
    /// The next raw message `(channel id, log time ns, data)`; `None` at the end or the damage.
    fn next_message(&mut self) -> Option<(u16, u64, &[u8])> {
        match self {
            Self::Indexed(chunks) => chunks.next_message(),
            Self::Linear(linear) => linear.next_message(),
            Self::Done => None,
        }
    }

    fn take_error(&mut self) -> Option<Error> {
        match self {
            Self::Indexed(chunks) => chunks.take_error(),
            Self::Linear(linear) => linear.take_error(),
            Self::Done => None,
        }
    }
}

impl Sink {
    /// Decode one raw message and queue the result.
    fn accept(&mut self, channel_id: u16, log_time_ns: u64, data: &[u8]) {
        // One slot lookup: a CAN channel goes its own way.
        let Some(Some(slot)) = self.slots.get_mut(usize::from(channel_id)) else {
            return;
        };
        if slot.kind == MessageType::CanFrame {
            self.accept_can(channel_id, log_time_ns, data);
            return;
        }
        let index = slot.next_index();
        let sensor = slot.sensor;
        self.latest_log_time_ns = self.latest_log_time_ns.max(log_time_ns);
        self.reads += 1;
        // Decoded, then the stamp guard's repair (only for a decoded message), without a
        // closure's `Result` in between.
        let decoded = match slot.decoder.decode(slot.kind, data, &self.decode) {
            Ok(mut measurement) => match slot.guard.repair(measurement.stamp_ns, log_time_ns, index) {
                Ok(stamp) => {
                    if let Some(stamp) = stamp {
                        measurement.stamp_ns = stamp;
                    }
                    let item = SourceItem { sensor, index, log_time_ns, measurement };
                    slot.queue(item, self.reads, &mut self.reorder, &mut self.held);
                    Ok(())
                }
                Err(e) => Err(e),
            },
            Err(e) => Err(e),
        };
        match decoded {
            Ok(()) => {}
            Err(DecodeError::UnknownVelocityFrame { frame }) => {
                self.fatal = Some(Error::UnsupportedChannel {
                    file: self.file.clone(),
                    sensor: sensor.name(),
                    topic: slot.topic.to_string(),
                    what: format!("message {index}: {}", velocity_frame_problem(&frame)),
                });
            }
            Err(reason) => slot.skip(index, log_time_ns, reason, &mut self.reorder),
        }
        if self.held > 0 {
            self.decide(false);
        }
    }

    /// Let the guards decide what they hold (`end`: the log ended, decide everything).
    fn decide(&mut self, end: bool) {
        let mut decisions = Vec::new();
        for slot in self.slots.iter_mut().flatten() {
            if slot.guard.held.is_empty() {
                continue;
            }
            let before = slot.guard.held.len();
            slot.guard.decide(self.latest_log_time_ns, self.reads, end, &mut decisions);
            self.held -= before - slot.guard.held.len();
            for d in decisions.drain(..) {
                match d {
                    Decision::Accept(item) => self.reorder.insert(&slot.topic, item),
                    Decision::Outlier(item, around_ns) => {
                        self.reorder.ready.push_back(SourceEvent::Skipped(Skipped {
                            sensor: item.sensor,
                            topic: Arc::clone(&slot.topic),
                            index: item.index,
                            log_time_ns: item.log_time_ns,
                            reason: DecodeError::StrayStamp {
                                stamp_ns: item.measurement.stamp_ns,
                                around_ns,
                            },
                        }));
                    }
                }
            }
        }
    }

    /// The log time up to which everything has been seen: messages the guards hold are not yet.
    #[inline]
    fn horizon(&self) -> u64 {
        if self.held == 0 {
            return self.latest_log_time_ns;
        }
        self.slots
            .iter()
            .flatten()
            .filter_map(|s| s.guard.held.front())
            .map(|i| i.log_time_ns)
            .fold(self.latest_log_time_ns, u64::min)
    }

    /// Decode one `can_msgs/msg/Frame` through the DBC mapping: up to two measurements (wheels,
    /// gyro), each fed to its sensor.
    fn accept_can(&mut self, channel_id: u16, log_time_ns: u64, data: &[u8]) {
        let (Some(Some(slot)), Some(decoder)) =
            (self.slots.get_mut(usize::from(channel_id)), self.can.as_mut())
        else {
            return;
        };
        let index = slot.next_index();
        self.latest_log_time_ns = self.latest_log_time_ns.max(log_time_ns);
        self.reads += 1;
        // The frame's stamp goes through its identifier's guard once (frames the decoder does not
        // read need none); its measurements share it.
        let decoded =
            crate::decode::can_measurements(data, decoder).and_then(|(stamp_ns, id, measurements)| {
                if measurements.iter().all(Option::is_none) {
                    return Ok((stamp_ns, measurements));
                }
                let guard = slot.can_guards.entry(id).or_default();
                let stamp_ns = guard.repair(stamp_ns, log_time_ns, index)?.unwrap_or(stamp_ns);
                Ok((stamp_ns, measurements))
            });
        match decoded {
            Ok((stamp_ns, measurements)) => {
                for value in measurements.into_iter().flatten() {
                    let sensor =
                        if matches!(value, Measurement::Gyro { .. }) { Sensor::Imu } else { Sensor::Wheels };
                    let item =
                        SourceItem { sensor, index, log_time_ns, measurement: Stamped { stamp_ns, value } };
                    slot.queue(item, self.reads, &mut self.reorder, &mut self.held);
                }
            }
            Err(reason) => slot.skip(index, log_time_ns, reason, &mut self.reorder),
        }
        if self.held > 0 {
            self.decide(false);
        }
    }

    /// The oldest pending measurement, once the reorder window has passed it.
    fn pop_released(&mut self) -> Option<SourceItem> {
        // Checked here, inlined: most calls find nothing to release yet.
        if !self.reorder.releasable(self.horizon()) {
            return None;
        }
        self.reorder.pop()
    }

    /// Something can be handed out now.
    fn has_output(&self) -> bool {
        !self.reorder.ready.is_empty() || self.reorder.releasable(self.horizon())
    }
}

/// The release order: stamp, then the shared sensor order
/// ([`Measurement::rank`](wsnav_core::measurement::Measurement::rank)).
fn release_key(item: &SourceItem) -> (i64, u8) {
    (item.measurement.stamp_ns, item.measurement.value.rank())
}

impl Reorder {
    /// Insert by [`release_key`], after the entries of an equal key (read order). A message
    /// whose stamp is before one already handed out is skipped as late, unless the clock went
    /// back for good (more than [`EPOCH_NS`]): then the buffer (the old epoch) is handed out
    /// first.
    fn insert(&mut self, topic: &Arc<str>, item: SourceItem) {
        let stamp = item.measurement.stamp_ns;
        let reference =
            self.last_released.map(|r| r.0).or_else(|| self.pending.back().map(|p| p.measurement.stamp_ns));
        if reference.is_some_and(|r| stamp < r.saturating_sub(EPOCH_NS)) {
            while let Some(item) = self.pop() {
                self.ready.push_back(SourceEvent::Measurement(item));
            }
            self.last_released = None;
        } else if let Some((released_ns, released_log_ns)) = self.last_released
            && stamp < released_ns
        {
            let needed = item.log_time_ns.saturating_sub(released_log_ns);
            self.needed_window_ns = Some(self.needed_window_ns.map_or(needed, |n| n.max(needed)));
            self.ready.push_back(SourceEvent::Skipped(Skipped {
                sensor: item.sensor,
                topic: Arc::clone(topic),
                index: item.index,
                log_time_ns: item.log_time_ns,
                reason: DecodeError::Late { stamp_ns: stamp, released_ns, needed_window_ns: needed },
            }));
            return;
        }
        // After the last entry whose key is not greater: equal keys stay in read order.
        let key = release_key(&item);
        if self.pending.back().is_none_or(|b| release_key(b) <= key) {
            self.pending.push_back(item);
            return;
        }
        let at = self.pending.partition_point(|p| release_key(p) <= key);
        self.pending.insert(at, item);
    }

    /// [`Self::insert`], its common case inlined: a stamp not before the last one handed out
    /// (so neither a new clock epoch nor late) whose key is not below the last pending one's
    /// goes to the back; anything else takes the full way.
    #[expect(
        clippy::inline_always,
        reason = "measured with the slot looked up once and the single match: 745 -> 716 instructions a message (callgrind, docs/cli.md)"
    )]
    #[inline(always)]
    fn insert_fast(&mut self, topic: &Arc<str>, item: SourceItem) {
        if let Some((released_ns, _)) = self.last_released
            && item.measurement.stamp_ns >= released_ns
            && self.pending.back().is_none_or(|b| release_key(b) <= release_key(&item))
        {
            self.pending.push_back(item);
            return;
        }
        self.insert(topic, item);
    }

    /// The front can go once the window has passed it: everything up to `horizon` (log time)
    /// has been seen.
    #[inline]
    fn releasable(&self, horizon: u64) -> bool {
        self.pending.front().is_some_and(|f| f.log_time_ns.saturating_add(self.window_ns) <= horizon)
    }

    /// Hand out the front (its caller has checked [`Self::releasable`], or empties the buffer:
    /// the log or a clock epoch ended); unwrapped when the wheels wrap, remembered as the latest.
    fn pop(&mut self) -> Option<SourceItem> {
        let mut item = self.pending.pop_front()?;
        if let Some(u) = self.unwrap.as_mut() {
            u.apply(&mut item.measurement);
        }
        self.last_released = Some((item.measurement.stamp_ns, item.log_time_ns));
        Some(item)
    }
}

impl Source for McapSource {
    fn info(&self) -> &LogInfo {
        &self.info
    }

    fn diagnostics(&self) -> Diagnostics {
        let rebuilt_stamps = self
            .sink
            .slots
            .iter()
            .flatten()
            .filter_map(|s| {
                // A CAN channel's guards are per identifier: one line for the channel.
                let guards = core::iter::once(&s.guard).chain(s.can_guards.values());
                let rebuilt: u64 = guards.clone().map(|g| g.rebuilt).sum();
                let first = guards.clone().filter(|g| g.rebuilt > 0).map(|g| g.first_rebuilt).min();
                let longest = guards.map(|g| g.longest_frozen_ns).max().unwrap_or(0);
                (rebuilt > 0).then(|| RebuiltStamps {
                    topic: s.topic.to_string(),
                    count: rebuilt,
                    first_index: first.unwrap_or(0),
                    longest_frozen_ns: longest,
                })
            })
            .collect();
        Diagnostics {
            clock_jumps: Vec::new(),
            date_corrections: Vec::new(),
            refused_channels: self.refused.clone(),
            rebuilt_stamps,
            reorder_window_ns: self.sink.reorder.window_ns,
            needed_reorder_window_ns: self.sink.reorder.needed_window_ns,
        }
    }
}

impl Iterator for McapSource {
    type Item = Result<SourceEvent, SourceError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if !self.sink.reorder.ready.is_empty()
                && let Some(e) = self.sink.reorder.ready.pop_front()
            {
                return Some(Ok(e));
            }
            if let Some(item) = self.sink.pop_released() {
                return Some(Ok(SourceEvent::Measurement(item)));
            }
            if !self.fill() && !self.sink.has_output() {
                if !self.sink.finished {
                    self.sink.finished = true;
                    self.sink.decide(true);
                    continue;
                }
                if let Some(item) = self.sink.reorder.pop() {
                    return Some(Ok(SourceEvent::Measurement(item)));
                }
                return self.fatal.take().map(Err);
            }
        }
    }
}
