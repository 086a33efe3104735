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
//! decompressed and CRC-checked ahead on their own thread (`chunks`), a few in memory at a time
//! (more only where chunks overlap in time), so memory stays flat in log length. Files without a
//! usable summary (unfinished or truncated recordings, a summary that fails its CRC) are scanned
//! once at open to list their channels, then read linearly in file order (`linear`). Either way
//! the decoded measurements pass through a bounded reorder buffer keyed by header stamp (default
//! window 2 s of log time), so messages a little out of order in the file come out by stamp.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use wsnav_core::measurement::{Measurement, Stamped};

use crate::chunks::{ChunkPlan, ChunkReader};
use crate::decode::{DecodeConfig, DecodeError, measurement_from_cdr};
use crate::linear::LinearReader;
use crate::records;
use crate::schema::{MESSAGE_ENCODING, MessageType};
use crate::{Error, Result};

/// The error type of [`McapSource`].
pub type SourceError = Error;

/// The largest record (a chunk, decompressed) believed: a corrupt size field must not make
/// the reader allocate exabytes. rosbag2 writes chunks of a few MB.
const RECORD_LIMIT: usize = 256 << 20;
/// The most decompressed chunk bytes held at once where chunks overlap in time.
const MERGE_LIMIT: usize = 512 << 20;

/// Default reorder window: 2 s of log time.
pub const DEFAULT_REORDER_WINDOW_NS: u64 = 2_000_000_000;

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
}

/// Open the log at `path` as a [`Source`], channels mapped to sensors by `config`.
///
/// Every log is read as ROS 2 MCAP today ([`McapSource::open`], whose errors these are; a file
/// that is not MCAP is [`Error::NotMcap`]). A new format adds its arm here.
pub fn open(path: impl AsRef<Path>, config: &TopicConfig) -> Result<Box<dyn Source>> {
    Ok(Box::new(McapSource::open(path, config)?))
}

#[derive(Debug)]
struct ChannelSlot {
    sensor: Sensor,
    kind: MessageType,
    topic: Arc<str>,
    count: u64,
}

#[derive(Debug)]
struct Pending {
    /// [`Measurement::rank`](wsnav_core::measurement::Measurement::rank): the shared tie order.
    rank: u8,
    /// Read order.
    seq: u64,
    item: SourceItem,
}

impl Pending {
    /// The release order: stamp, then the shared sensor order, then read order.
    fn key(&self) -> (i64, u8, u64) {
        (self.item.measurement.stamp_ns, self.rank, self.seq)
    }
}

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
}

/// Decoding and reordering state, apart from the reader so both can be borrowed at once.
#[derive(Debug)]
struct Sink {
    slots: Vec<Option<ChannelSlot>>,
    decode: DecodeConfig,
    window_ns: u64,
    /// Pending measurements sorted by (stamp, rank, seq); nearly sorted input makes insertion O(1).
    pending: VecDeque<Pending>,
    /// Skipped messages, handed out as soon as they are read.
    ready: VecDeque<SourceEvent>,
    seq: u64,
    latest_log_time_ns: u64,
    /// The `[can]` DBC mapping, when a `can_msgs/msg/Frame` channel is read.
    can: Option<crate::can::CanDecoder>,
}

impl core::fmt::Debug for McapSource {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("McapSource").field("info", &self.info).finish_non_exhaustive()
    }
}

fn io_err<'a>(file: &'a Path, action: &'static str) -> impl FnOnce(std::io::Error) -> Error + 'a {
    move |source| Error::Io { file: file.to_path_buf(), action, source }
}

/// Parse the MCAP header record that follows the magic: (profile, library).
fn read_header_record(file: &mut File) -> Option<(String, String)> {
    let mut head = [0u8; 9];
    file.read_exact(&mut head).ok()?;
    let len = u64::from_le_bytes(head[1..9].try_into().ok()?);
    if head[0] != records::OP_HEADER || len > 1 << 20 {
        return None;
    }
    let mut body = vec![0u8; usize::try_from(len).ok()?];
    file.read_exact(&mut body).ok()?;
    let mut f = records::Fields::new(&body);
    let mut string = |what| {
        let n = f.u32(what).ok()? as usize;
        Some(String::from_utf8_lossy(f.take(n, what).ok()?).into_owned())
    };
    Some((string("profile")?, string("library")?))
}

/// The summary section the footer points to, parsed (`Ok(None)` when the footer says there is
/// none). Its bytes are bounded by the file; a CRC mismatch is an error.
fn read_summary(file: &mut File, size: u64) -> core::result::Result<Option<records::Summary>, String> {
    let tail_len = records::FOOTER_AND_MAGIC_LEN as u64;
    if size < 8 + tail_len {
        return Err("the file is too short for a footer".into());
    }
    let footer_at = size - tail_len;
    let mut tail = vec![0u8; records::FOOTER_AND_MAGIC_LEN];
    file.seek(SeekFrom::Start(footer_at))
        .and_then(|_| file.read_exact(&mut tail))
        .map_err(|e| e.to_string())?;
    let Some((start, crc)) = records::footer(&tail)? else {
        return Ok(None);
    };
    if start < 8 || start > footer_at {
        return Err(format!("the footer puts the summary at byte {start}, outside the file"));
    }
    let len = usize::try_from(footer_at - start).ok().filter(|&n| n <= RECORD_LIMIT).ok_or_else(|| {
        format!("the summary of {} bytes is over the {RECORD_LIMIT}-byte limit", footer_at - start)
    })?;
    let mut section = vec![0u8; len];
    file.seek(SeekFrom::Start(start))
        .and_then(|_| file.read_exact(&mut section))
        .map_err(|e| e.to_string())?;
    if crc != 0 {
        // The CRC covers the summary and the footer up to its CRC field (MCAP spec, "Footer").
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&section);
        hasher.update(&tail[..1 + 8 + 16]);
        let got = hasher.finalize();
        if got != crc {
            return Err(format!(
                "summary CRC mismatch: the bytes hash to {got:#010x}, the footer says {crc:#010x}"
            ));
        }
    }
    records::summary(&section).map(Some)
}

fn channel_info(c: &records::Channel, schemas: &BTreeMap<u16, records::Schema>) -> ChannelInfo {
    let schema = schemas.get(&c.schema_id);
    ChannelInfo {
        id: c.id,
        topic: c.topic.clone(),
        schema_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
        schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
        message_encoding: c.message_encoding.clone(),
        message_count: None,
        first_log_time_ns: None,
        last_log_time_ns: None,
        sensor: None,
    }
}

fn info_from_summary(info: &mut LogInfo, summary: &records::Summary) {
    let mut channels: Vec<ChannelInfo> =
        summary.channels.values().map(|c| channel_info(c, &summary.schemas)).collect();
    channels.sort_by_key(|c| c.id);
    let stats = summary.statistics.as_ref();
    for c in &mut channels {
        if let Some(stats) = stats {
            c.message_count = Some(stats.channel_message_counts.get(&c.id).copied().unwrap_or(0));
        }
        for chunk in summary.chunk_indexes.iter().filter(|k| k.channels.contains(&c.id)) {
            c.first_log_time_ns = Some(
                c.first_log_time_ns.map_or(chunk.message_start_time, |t| t.min(chunk.message_start_time)),
            );
            c.last_log_time_ns =
                Some(c.last_log_time_ns.map_or(chunk.message_end_time, |t| t.max(chunk.message_end_time)));
        }
    }
    let mut compressions: Vec<String> = Vec::new();
    for chunk in &summary.chunk_indexes {
        if !compressions.contains(&chunk.compression) {
            compressions.push(chunk.compression.clone());
        }
    }
    if let Some(stats) = stats {
        info.message_count = Some(stats.message_count);
        if stats.message_count > 0 {
            info.start_log_time_ns = Some(stats.message_start_time);
            info.end_log_time_ns = Some(stats.message_end_time);
        }
    } else if !summary.chunk_indexes.is_empty() {
        info.start_log_time_ns = summary.chunk_indexes.iter().map(|c| c.message_start_time).min();
        info.end_log_time_ns = summary.chunk_indexes.iter().map(|c| c.message_end_time).max();
    }
    info.channels = channels;
    info.compressions = compressions;
}

/// Scan an unindexed file: channels, counts, exact first/last log times, and where it stops.
fn scan(info: &mut LogInfo) -> Result<()> {
    let mut reader = LinearReader::open(&info.file, RECORD_LIMIT)?;
    // Per channel id: (count, first, last log time).
    let mut seen: BTreeMap<u16, (u64, u64, u64)> = BTreeMap::new();
    let mut total = 0u64;
    while let Some((id, t, _)) = reader.next_message() {
        total += 1;
        let e = seen.entry(id).or_insert((0, t, t));
        *e = (e.0 + 1, e.1.min(t), e.2.max(t));
    }
    if let Some(e) = reader.take_error() {
        info.scan_error = Some(match e {
            Error::Corrupt { offset: Some(at), what, .. } => format!("at byte {at}: {what}"),
            other => other.to_string(),
        });
    }
    let mut channels: Vec<ChannelInfo> = reader
        .channels
        .values()
        .map(|c| {
            let counts = seen.get(&c.id);
            ChannelInfo {
                message_count: Some(counts.map_or(0, |c| c.0)),
                first_log_time_ns: counts.map(|c| c.1),
                last_log_time_ns: counts.map(|c| c.2),
                ..channel_info(c, &reader.schemas)
            }
        })
        .collect();
    channels.sort_by_key(|c| c.id);
    info.message_count = Some(total);
    info.start_log_time_ns = seen.values().map(|c| c.1).min();
    info.end_log_time_ns = seen.values().map(|c| c.2).max();
    info.channels = channels;
    Ok(())
}

/// With a `[can]` mapping and no wheel topic configured, the `can_msgs/msg/Frame` channel
/// feeds the wheels, and the gyro when a yaw rate is mapped (a second entry for the channel):
/// the channel named by `[can] bus` (a topic, starting with `/`), else the one such channel.
fn map_can_channels(info: &mut LogInfo, config: &TopicConfig) -> Result<()> {
    let Some(can) = &config.can else { return Ok(()) };
    if config.wheels.is_some() {
        return Ok(());
    }
    let is_can = |c: &ChannelInfo| c.message_type() == Some(MessageType::CanFrame);
    let chosen = if let Some(topic) = can.bus.as_deref().filter(|b| b.starts_with('/')) {
        let Some(i) = info.channels.iter().position(|c| c.topic == topic) else {
            return Err(Error::UnknownTopic {
                file: info.file.clone(),
                sensor: "can (bus)",
                topic: topic.to_owned(),
                available: info.channels.iter().map(|c| c.topic.clone()).collect(),
            });
        };
        if !is_can(&info.channels[i]) || info.channels[i].message_encoding != MESSAGE_ENCODING {
            return Err(Error::UnsupportedChannel {
                file: info.file.clone(),
                sensor: "can (bus)",
                topic: topic.to_owned(),
                what: format!(
                    "message type '{}' is not can_msgs/msg/Frame in cdr",
                    info.channels[i].schema_name
                ),
            });
        }
        i
    } else {
        let candidates: Vec<usize> = (0..info.channels.len())
            .filter(|&i| is_can(&info.channels[i]) && info.channels[i].message_encoding == MESSAGE_ENCODING)
            .collect();
        let with_messages: Vec<usize> =
            candidates.iter().copied().filter(|&i| info.channels[i].message_count != Some(0)).collect();
        match (candidates.len(), with_messages.len()) {
            (0, _) => return Ok(()),
            (1, _) => candidates[0],
            (_, 1) => with_messages[0],
            _ => {
                return Err(Error::AmbiguousSensor {
                    file: info.file.clone(),
                    sensor: "can (bus)",
                    candidates: candidates.iter().map(|&i| info.channels[i].topic.clone()).collect(),
                });
            }
        }
    };
    info.channels[chosen].sensor = Some(Sensor::Wheels);
    if can.yaw_rate.is_some() && config.imu.is_none() {
        let gyro = ChannelInfo { sensor: Some(Sensor::Imu), ..info.channels[chosen].clone() };
        info.channels.push(gyro);
    }
    Ok(())
}

/// Choose the channel of each sensor.
fn map_sensors(info: &mut LogInfo, config: &TopicConfig) -> Result<()> {
    map_can_channels(info, config)?;
    for sensor in Sensor::ALL {
        if info.channel_of(sensor).is_some() {
            continue; // a CAN channel already feeds it
        }
        let chosen = if let Some(topic) = config.topic(sensor) {
            let Some(i) = info.channels.iter().position(|c| c.topic == topic) else {
                return Err(Error::UnknownTopic {
                    file: info.file.clone(),
                    sensor: sensor.name(),
                    topic: topic.to_owned(),
                    available: info.channels.iter().map(|c| c.topic.clone()).collect(),
                });
            };
            let c = &info.channels[i];
            let what = match c.message_type() {
                Some(kind) if sensor.accepts(kind) => None,
                _ => Some(format!(
                    "message type '{}' is not one wsnav reads as {}",
                    c.schema_name,
                    sensor.name()
                )),
            };
            let what = what.or_else(|| {
                (c.message_encoding != MESSAGE_ENCODING)
                    .then(|| format!("message encoding '{}' is not '{MESSAGE_ENCODING}'", c.message_encoding))
            });
            if let Some(what) = what {
                return Err(Error::UnsupportedChannel {
                    file: info.file.clone(),
                    sensor: sensor.name(),
                    topic: topic.to_owned(),
                    what,
                });
            }
            Some(i)
        } else {
            let candidates: Vec<usize> = (0..info.channels.len())
                .filter(|&i| {
                    let c = &info.channels[i];
                    c.sensor.is_none()
                        && c.message_encoding == MESSAGE_ENCODING
                        && c.message_type().is_some_and(|k| sensor.accepts(k) && k != MessageType::CanFrame)
                })
                .collect();
            let with_messages: Vec<usize> =
                candidates.iter().copied().filter(|&i| info.channels[i].message_count != Some(0)).collect();
            match (candidates.len(), with_messages.len()) {
                (0, _) => None,
                (1, _) => Some(candidates[0]),
                (_, 1) => Some(with_messages[0]),
                _ => {
                    return Err(Error::AmbiguousSensor {
                        file: info.file.clone(),
                        sensor: sensor.name(),
                        candidates: candidates.iter().map(|&i| info.channels[i].topic.clone()).collect(),
                    });
                }
            }
        };
        if let Some(i) = chosen {
            info.channels[i].sensor = Some(sensor);
        }
    }
    Ok(())
}

/// Open `path` and list its channels without mapping sensors (cheap with a summary; a scan
/// without one).
pub fn info(path: impl AsRef<Path>) -> Result<LogInfo> {
    Ok(open_inner(path.as_ref())?.0)
}

fn open_inner(path: &Path) -> Result<(LogInfo, Option<records::Summary>)> {
    let mut file = File::open(path).map_err(io_err(path, "open"))?;
    let file_size = file.metadata().map_err(io_err(path, "stat"))?.len();
    let not_mcap = |reason: String| Error::NotMcap { file: path.to_path_buf(), reason };
    if file_size == 0 {
        return Err(not_mcap("the file is empty".into()));
    }
    let mut magic = [0u8; 8];
    let n = file.read(&mut magic).map_err(io_err(path, "read"))?;
    if n < 8 || magic != mcap::MAGIC {
        return Err(not_mcap(format!("it starts with {:02x?}, not the MCAP magic", &magic[..n])));
    }
    let header = read_header_record(&mut file);
    let mut info = LogInfo {
        file: path.to_path_buf(),
        file_size,
        profile: header.as_ref().map(|h| h.0.clone()),
        library: header.map(|h| h.1),
        indexed: false,
        summary_problem: None,
        scan_error: None,
        message_count: None,
        start_log_time_ns: None,
        end_log_time_ns: None,
        compressions: Vec::new(),
        channels: Vec::new(),
    };
    let summary = match read_summary(&mut file, file_size) {
        Ok(Some(s)) if s.statistics.as_ref().is_some_and(|st| st.message_count == 0) => Some(s),
        Ok(Some(s))
            if !s.chunk_indexes.is_empty()
                && !s.channels.is_empty()
                && s.chunk_indexes.iter().flat_map(|c| &c.channels).all(|id| s.channels.contains_key(id))
                && s.channels.values().all(|c| c.schema_id == 0 || s.schemas.contains_key(&c.schema_id)) =>
        {
            Some(s)
        }
        Ok(Some(s)) if s.chunk_indexes.is_empty() => {
            info.summary_problem = Some("the summary has no chunk index".into());
            None
        }
        Ok(Some(_)) => {
            info.summary_problem = Some(
                "the summary does not list the channels its chunks hold, or their schemas (written without repeated channels or schemas)"
                    .into(),
            );
            None
        }
        Ok(None) => {
            info.summary_problem = Some("the file has no summary section".into());
            None
        }
        Err(e) => {
            info.summary_problem = Some(format!("the summary cannot be used: {e}"));
            None
        }
    };
    if let Some(s) = &summary {
        info.indexed = true;
        info_from_summary(&mut info, s);
    } else {
        scan(&mut info)?;
    }
    Ok((info, summary))
}

impl McapSource {
    /// Open a log and map its channels to sensors (see [`TopicConfig`]).
    ///
    /// Errors: the file cannot be opened, is empty or not MCAP, a configured topic is missing or
    /// of the wrong type, or a sensor is ambiguous. A truncated file opens; iteration then yields
    /// what can be read and ends with the error.
    pub fn open(path: impl AsRef<Path>, config: &TopicConfig) -> Result<Self, SourceError> {
        let path = path.as_ref();
        let (mut info, summary) = open_inner(path)?;
        map_sensors(&mut info, config)?;
        let max_id = info.channels.iter().map(|c| usize::from(c.id)).max().unwrap_or(0);
        let mut slots: Vec<Option<ChannelSlot>> = (0..=max_id).map(|_| None).collect();
        for c in &info.channels {
            if let (Some(sensor), Some(kind)) = (c.sensor, c.message_type()) {
                slots[usize::from(c.id)] =
                    Some(ChannelSlot { sensor, kind, topic: Arc::from(c.topic.as_str()), count: 0 });
            }
        }
        let reader = if info.channels.iter().all(|c| c.sensor.is_none()) {
            Reader::Done
        } else if let Some(summary) = &summary {
            let wanted: Vec<bool> = slots.iter().map(Option::is_some).collect();
            let plan =
                ChunkPlan::new(path.to_path_buf(), &summary.chunk_indexes, wanted, RECORD_LIMIT, MERGE_LIMIT);
            Reader::Indexed(Box::new(ChunkReader::spawn(plan)?))
        } else {
            Reader::Linear(Box::new(LinearReader::open(path, RECORD_LIMIT)?))
        };
        let sink = Sink {
            slots,
            decode: config.decode.clone(),
            window_ns: config.reorder_window_ns,
            pending: VecDeque::with_capacity(4096),
            ready: VecDeque::new(),
            seq: 0,
            latest_log_time_ns: 0,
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
        Ok(Self { info, reader, sink, fatal })
    }

    /// Channels, counts, time span and the sensor mapping.
    pub fn info(&self) -> &LogInfo {
        &self.info
    }

    /// The topic feeding a sensor, if any channel does.
    pub fn topic_of(&self, sensor: Sensor) -> Option<&str> {
        self.info.channel_of(sensor).map(|c| c.topic.as_str())
    }

    /// Read raw messages until something is queued. Returns false at the end or a fatal error.
    fn fill(&mut self) -> bool {
        loop {
            if let Some((channel_id, log_time_ns, data)) = self.reader.next_message() {
                self.sink.accept(channel_id, log_time_ns, data);
                if self.sink.has_output() {
                    return true;
                }
            } else {
                // Called again after the end: keep the error already taken.
                if let Some(e) = self.reader.take_error() {
                    self.fatal = Some(e);
                }
                self.reader = Reader::Done;
                return false;
            }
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
        if matches!(self.slots.get(usize::from(channel_id)), Some(Some(s)) if s.kind == MessageType::CanFrame)
        {
            self.accept_can(channel_id, log_time_ns, data);
            return;
        }
        let Some(Some(slot)) = self.slots.get_mut(usize::from(channel_id)) else {
            return;
        };
        let index = slot.count;
        slot.count += 1;
        let sensor = slot.sensor;
        match measurement_from_cdr(slot.kind, data, &self.decode) {
            Ok(measurement) => {
                let item = SourceItem { sensor, index, log_time_ns, measurement };
                let pending = Pending { rank: measurement.value.rank(), seq: self.seq, item };
                self.seq += 1;
                let key = pending.key();
                let mut at = self.pending.len();
                while at > 0 && self.pending[at - 1].key() > key {
                    at -= 1;
                }
                if at == self.pending.len() {
                    self.pending.push_back(pending);
                } else {
                    self.pending.insert(at, pending);
                }
            }
            Err(reason) => {
                self.ready.push_back(SourceEvent::Skipped(Skipped {
                    sensor,
                    topic: Arc::clone(&slot.topic),
                    index,
                    log_time_ns,
                    reason,
                }));
            }
        }
        self.latest_log_time_ns = self.latest_log_time_ns.max(log_time_ns);
    }

    /// Decode one `can_msgs/msg/Frame` through the DBC mapping: up to two measurements (wheels,
    /// gyro), each fed to its sensor.
    fn accept_can(&mut self, channel_id: u16, log_time_ns: u64, data: &[u8]) {
        let (Some(Some(slot)), Some(decoder)) =
            (self.slots.get_mut(usize::from(channel_id)), self.can.as_mut())
        else {
            return;
        };
        let index = slot.count;
        slot.count += 1;
        match crate::decode::can_measurements(data, decoder) {
            Ok((stamp_ns, measurements)) => {
                for value in measurements.into_iter().flatten() {
                    let sensor =
                        if matches!(value, Measurement::Gyro { .. }) { Sensor::Imu } else { Sensor::Wheels };
                    let item =
                        SourceItem { sensor, index, log_time_ns, measurement: Stamped { stamp_ns, value } };
                    let pending = Pending { rank: value.rank(), seq: self.seq, item };
                    self.seq += 1;
                    let key = pending.key();
                    let mut at = self.pending.len();
                    while at > 0 && self.pending[at - 1].key() > key {
                        at -= 1;
                    }
                    self.pending.insert(at, pending);
                }
            }
            Err(reason) => self.ready.push_back(SourceEvent::Skipped(Skipped {
                sensor: slot.sensor,
                topic: Arc::clone(&slot.topic),
                index,
                log_time_ns,
                reason,
            })),
        }
        self.latest_log_time_ns = self.latest_log_time_ns.max(log_time_ns);
    }

    /// The oldest pending measurement, once the reorder window has passed it.
    fn pop_released(&mut self) -> Option<SourceItem> {
        let front = self.pending.front()?;
        if front.item.log_time_ns.saturating_add(self.window_ns) > self.latest_log_time_ns {
            return None;
        }
        self.pending.pop_front().map(|p| p.item)
    }

    /// Something can be handed out now.
    fn has_output(&self) -> bool {
        !self.ready.is_empty()
            || self
                .pending
                .front()
                .is_some_and(|f| f.item.log_time_ns.saturating_add(self.window_ns) <= self.latest_log_time_ns)
    }
}

impl Source for McapSource {
    fn info(&self) -> &LogInfo {
        &self.info
    }
}

impl Iterator for McapSource {
    type Item = Result<SourceEvent, SourceError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(e) = self.sink.ready.pop_front() {
                return Some(Ok(e));
            }
            if let Some(item) = self.sink.pop_released() {
                return Some(Ok(SourceEvent::Measurement(item)));
            }
            if !self.fill() && !self.sink.has_output() {
                if let Some(p) = self.sink.pending.pop_front() {
                    return Some(Ok(SourceEvent::Measurement(p.item)));
                }
                return self.fatal.take().map(Err);
            }
        }
    }
}
