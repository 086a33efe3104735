//! What every source yields and tells, apart from the readers: the [`Source`] trait, its
//! events ([`SourceEvent`]: a [`SourceItem`] or a [`Skipped`] message), the [`Sensor`]s and
//! what a log holds ([`LogInfo`], [`Diagnostics`]). The MCAP reader ([`crate::source`]), the
//! text logs ([`crate::candump`], [`crate::nmea`], [`crate::recording`]) and the engine's
//! in-memory drives all speak it; none of them imports another for it.

use std::path::PathBuf;
use std::sync::Arc;

use wsnav_core::measurement::{Measurement, Stamped};

use crate::reason::DecodeError;
use crate::schema::MessageType;
use crate::{Error, Result};

/// The sensors wsnav reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Sensor {
    /// Rear wheel encoders (`sensor_msgs/msg/JointState`).
    Wheels,
    /// GNSS position (`sensor_msgs/msg/NavSatFix`).
    GnssFix,
    /// GNSS velocity (`geometry_msgs/msg/TwistWithCovarianceStamped` or `TwistStamped`).
    GnssVelocity,
    /// Yaw gyro (`sensor_msgs/msg/Imu`).
    Imu,
}

impl Sensor {
    /// All sensors.
    pub const ALL: [Self; 4] = [Self::Wheels, Self::GnssFix, Self::GnssVelocity, Self::Imu];

    /// The name used in configs and messages (`wheels`, `gnss_fix`, `gnss_velocity`, `imu`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Wheels => "wheels",
            Self::GnssFix => "gnss_fix",
            Self::GnssVelocity => "gnss_velocity",
            Self::Imu => "imu",
        }
    }

    /// Whether messages of `kind` can feed this sensor.
    pub fn accepts(self, kind: MessageType) -> bool {
        matches!(
            (self, kind),
            (Self::Wheels, MessageType::JointState)
                | (Self::GnssFix, MessageType::NavSatFix)
                | (Self::GnssVelocity, MessageType::TwistWithCovarianceStamped | MessageType::TwistStamped)
                | (Self::Imu, MessageType::Imu)
                | (Self::Wheels | Self::Imu, MessageType::CanFrame)
        )
    }
}

/// One channel of the log.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    /// MCAP channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Schema name (message type), empty when the channel has no schema.
    pub schema_name: String,
    /// Schema encoding (`ros2msg` for ROS 2).
    pub schema_encoding: String,
    /// Message encoding (`cdr` for ROS 2).
    pub message_encoding: String,
    /// Number of messages, when the summary statistics (or the scan) tell.
    pub message_count: Option<u64>,
    /// Earliest log time (ns). From the summary this is the start of the first chunk holding
    /// the channel (chunk granularity); from a scan it is exact.
    pub first_log_time_ns: Option<u64>,
    /// Latest log time (ns), with the same granularity as `first_log_time_ns`.
    pub last_log_time_ns: Option<u64>,
    /// The sensor this channel feeds, if any.
    pub sensor: Option<Sensor>,
}

impl ChannelInfo {
    /// The supported message type of the channel, if it is one.
    pub fn message_type(&self) -> Option<MessageType> {
        MessageType::from_name(&self.schema_name)
    }

    /// Mean message rate (Hz) over the channel's span, when known and the span is positive.
    pub fn rate_hz(&self) -> Option<f64> {
        let (n, a, b) = (self.message_count?, self.first_log_time_ns?, self.last_log_time_ns?);
        (b > a && n > 1).then(|| (n - 1) as f64 / ((b - a) as f64 * 1e-9))
    }
}

/// What [`McapSource::info`] tells about a log, without decoding messages.
#[derive(Clone, Debug, PartialEq)]
pub struct LogInfo {
    /// The file.
    pub file: PathBuf,
    /// File size (bytes).
    pub file_size: u64,
    /// Header profile (`ros2` for rosbag2 logs), when the header could be read.
    pub profile: Option<String>,
    /// Header library string.
    pub library: Option<String>,
    /// True when the file is read through its summary and chunk index.
    pub indexed: bool,
    /// Why the summary is not used (absent, unreadable), when it is not.
    pub summary_problem: Option<String>,
    /// The error a scan of an unindexed file stopped at (truncation, corruption).
    pub scan_error: Option<String>,
    /// Total message count, when known.
    pub message_count: Option<u64>,
    /// Earliest message log time (ns).
    pub start_log_time_ns: Option<u64>,
    /// Latest message log time (ns).
    pub end_log_time_ns: Option<u64>,
    /// Chunk compressions used (`zstd`, `lz4`, empty for none), from the chunk index.
    pub compressions: Vec<String>,
    /// Channels by id.
    pub channels: Vec<ChannelInfo>,
}

impl LogInfo {
    /// Log duration (s), when known.
    pub fn duration_s(&self) -> Option<f64> {
        Some(self.end_log_time_ns?.saturating_sub(self.start_log_time_ns?) as f64 * 1e-9)
    }

    /// The channel feeding a sensor.
    pub fn channel_of(&self, sensor: Sensor) -> Option<&ChannelInfo> {
        self.channels.iter().find(|c| c.sensor == Some(sensor))
    }
}

/// A decoded measurement and where it came from (the sensor's topic is in [`LogInfo::channel_of`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SourceItem {
    /// The sensor.
    pub sensor: Sensor,
    /// Index of the message within its channel (0-based, in read order).
    pub index: u64,
    /// MCAP log time (ns).
    pub log_time_ns: u64,
    /// The measurement, stamped with the header stamp.
    pub measurement: Stamped<Measurement>,
}

/// A message that gave no measurement (recoverable: reading goes on).
#[derive(Clone, Debug, PartialEq)]
pub struct Skipped {
    /// The sensor.
    pub sensor: Sensor,
    /// The topic.
    pub topic: Arc<str>,
    /// Index of the message within its channel.
    pub index: u64,
    /// MCAP log time (ns).
    pub log_time_ns: u64,
    /// Why.
    pub reason: DecodeError,
}

impl core::fmt::Display for Skipped {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} message {} skipped: {}", self.topic, self.index, self.reason)
    }
}

/// What the source yields.
#[derive(Clone, Debug, PartialEq)]
pub enum SourceEvent {
    /// A measurement, in header-stamp order.
    Measurement(SourceItem),
    /// A message that was skipped, yielded when read (not reordered).
    Skipped(Skipped),
}

/// A log opened for reading, whatever its format.
///
/// Iteration yields `Ok` events, the measurements among them in header-stamp order (equal
/// stamps in [`Measurement::rank`] order, then read order) in the units the core takes
/// (settled once, at decode); then at most one `Err` (a truncated or corrupt file, after
/// everything before the damage has been yielded); then `None`. `Send`, so that a reader thread
/// can own it.
pub trait Source: Iterator<Item = Result<SourceEvent, Error>> + Send {
    /// The log's channels, counts, time span and sensor mapping, known at open.
    fn info(&self) -> &LogInfo;

    /// What the source noticed beyond single skipped messages, so far (complete once iteration
    /// has ended): channels refused, stamps rebuilt, the reorder window late messages needed.
    fn diagnostics(&self) -> Diagnostics {
        Diagnostics::default()
    }
}

/// A channel that could feed a sensor but is refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RefusedChannel {
    /// The topic.
    pub topic: String,
    /// Its schema name.
    pub schema_name: String,
    /// The sensor it would feed.
    pub sensor: Sensor,
    /// Why it is refused.
    pub why: String,
}

/// Header stamps of one channel rebuilt from the log times: the stamps were frozen (a block of
/// messages with one stamp) while the log times went on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RebuiltStamps {
    /// The topic.
    pub topic: String,
    /// Messages whose stamp was rebuilt.
    pub count: u64,
    /// Index of the first (in the channel).
    pub first_index: u64,
    /// The longest time a stamp stood still (ns).
    pub longest_frozen_ns: i64,
}

/// A log's own clock jumping back (a device rebooted mid-log: its boot clock started again).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClockJump {
    /// The file (or topic).
    pub topic: String,
    /// The line (1-based) or message index where the clock went back.
    pub line: u64,
    /// How far it went back (ns).
    pub back_ns: i64,
}

/// Dates of a text log corrected: a GPS receiver's week counter that rolled over (1024 weeks
/// early).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DateCorrection {
    /// The file.
    pub topic: String,
    /// The first date as written (days since 1970-01-01).
    pub written_days: i64,
    /// As corrected.
    pub corrected_days: i64,
}

/// See [`Source::diagnostics`].
#[derive(Clone, Debug, Default, PartialEq)]
#[non_exhaustive]
pub struct Diagnostics {
    /// Where a text log's own clock jumped back (read in file order): the stamps after it are
    /// on another clock than those before.
    pub clock_jumps: Vec<ClockJump>,
    /// Dates corrected for a GPS week rollover.
    pub date_corrections: Vec<DateCorrection>,
    /// Channels refused as a sensor (a schema whose field layout is not the one decoded).
    pub refused_channels: Vec<RefusedChannel>,
    /// Channels whose frozen stamps were rebuilt from log times.
    pub rebuilt_stamps: Vec<RebuiltStamps>,
    /// The reorder window in use (ns of log time).
    pub reorder_window_ns: u64,
    /// The reorder window that would have placed every message skipped as late (ns), when some
    /// were.
    pub needed_reorder_window_ns: Option<u64>,
}
