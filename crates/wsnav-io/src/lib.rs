//! wsnav-io: every log in and out. ROS 2 MCAP logs in, as the core's measurements in
//! header-stamp order; estimates out as CSV and as MCAP that Foxglove opens; the configuration
//! file shared by the CLI and Python.
//!
//! A library apart from the binary (as ripgrep's `grep-searcher` is apart from `rg`): the
//! `wsnav-cli` binary, the Python bindings and the benchmarks use it without the CLI's clap,
//! plotters or indicatif. Nothing here prints or exits: every problem is an [`Error`] value
//! naming the file, channel (topic), message index and what is wrong.
//!
//! Sources (logs in):
//! - [`source`]: the [`Source`] trait, what every source yields ([`SourceEvent`]: a
//!   [`wsnav_core::measurement::Stamped`] [`wsnav_core::measurement::Measurement`] in stamp
//!   order, or a skipped message), and [`McapSource`], reading a ROS 2 MCAP log (through the
//!   private `records` (MCAP record layouts), `chunks` (indexed reads on a prefetch thread),
//!   `linear` (unindexed or damaged files) and `decompress` (zstd, lz4) modules). [`source::open`] opens a log as a
//!   `Box<dyn Source>`; a new input format is a new module implementing [`Source`] and one arm
//!   there.
//! - [`candump`] (candump logs) and [`nmea`] (NMEA 0183 files): text logs read whole into a
//!   [`recording::Recording`]; [`text_logs::open_text_logs`] pairs a candump log with an NMEA
//!   file on the NMEA clock (UTC) as one [`recording::RecordingSource`], the clock offset
//!   estimated or given.
//! - [`can`]: the `[can]` mapping resolved against a DBC (`can-dbc`) into a
//!   [`can::CanDecoder`] (sans IO); it also decodes `can_msgs/msg/Frame` channels of MCAP logs.
//! - [`clock`]: the clock offset (or GNSS latency) between wheels and GNSS, estimated by
//!   cross-correlating their speeds (sans IO); [`aligned`]: an MCAP log with its wheels and
//!   gyro moved onto its GNSS clock.
//! - [`cdr`]: the CDR (XCDR1) reader and writer, little and big endian.
//! - [`schema`]: the ROS 2 message definitions (`ros2msg`) as rosbag2 stores them.
//! - [`decode`]: the one module that knows message layouts: CDR bytes to typed ROS messages,
//!   and those to core measurements, in the units the core takes (the one place units are
//!   settled: wheel `velocity` fields become rates in rad/s or, with `wheel_velocity_unit =
//!   "mps"`, speeds over ground in m/s).
//!
//! Sinks (logs out):
//! - `ros2_writer` (feature `write`): `Ros2LogWriter`, writing measurements as a ROS 2 MCAP log.
//! - `foxglove` (feature `write`): `FoxgloveWriter`, writing estimates as MCAP that Foxglove
//!   opens.
//! - [`csv`]: the estimate CSV file; [`truth`]: ground-truth CSV files, written and read (the
//!   one parser of truth files, for the CLI and Python).
//!
//! Features (both default): `write`, the two MCAP writers (the mcap crate; the Python wheel
//! builds without it); `zstd-c`, zstd chunks read through C libzstd, else through pure-Rust
//! ruzstd (nothing in C to compile, 4-6x slower to decompress). LZ4 chunks are read with
//! lz4_flex.
//!
//! Metadata: [`metadata`], the vehicle a log belongs to (its MCAP metadata record).
//!
//! Calibration files: [`calibration`], a vehicle's radii and gyro calibration as JSON.
//!
//! Configuration: [`config`], the TOML file (vehicle, topics, joints, input units, tuning,
//! origin, output rate), parsed once here for the CLI and Python alike.
//!
//! Time base: integer nanoseconds. A measurement's time (`stamp_ns`) is its message's header
//! stamp; the MCAP log time (`log_time_ns`) is kept beside it only to bound the reorder window
//! and to find the log's end.
//!
//! ```no_run
//! use wsnav_io::{Sensor, SourceEvent, TopicConfig};
//! let source = wsnav_io::source::open("drive.mcap", &TopicConfig::default())?;
//! let wheels = source.info().channel_of(Sensor::Wheels).map(|c| c.topic.clone());
//! println!("wheels from {wheels:?}");
//! for event in source {
//!     match event? {
//!         SourceEvent::Measurement(item) => { let _ = item.measurement; }
//!         SourceEvent::Skipped(skip) => { let _ = skip.reason; }
//!     }
//! }
//! # Ok::<(), wsnav_io::Error>(())
//! ```

use core::fmt;
use std::path::PathBuf;

pub mod aligned;
pub mod calibration;
pub mod can;
pub mod candump;
pub mod cdr;
mod chunks;
pub mod clock;
pub mod config;
pub mod csv;
pub mod decode;
mod decompress;
pub mod event;
pub mod events;
#[cfg(feature = "write")]
pub mod foxglove;
mod linear;
pub mod metadata;
pub mod nmea;
pub mod reason;
pub mod recording;
mod records;
#[cfg(feature = "write")]
pub mod ros2_writer;
pub mod schema;
pub mod source;
pub mod text_logs;
pub mod truth;

#[cfg(feature = "write")]
pub use foxglove::FoxgloveWriter;
#[cfg(feature = "write")]
pub use ros2_writer::Ros2LogWriter;
pub use source::{McapSource, OpenOptions, Sensor, Source, SourceEvent, TopicConfig};

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;

/// Everything that can go wrong reading or writing logs. Each variant names the file.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// The operating system refused an operation on the file.
    Io {
        /// The file.
        file: PathBuf,
        /// What was being done ("open", "read", "write", ...).
        action: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is empty or does not start with the MCAP magic.
    NotMcap {
        /// The file.
        file: PathBuf,
        /// What was found instead.
        reason: String,
    },
    /// The file is truncated or corrupt; messages before the damage have been yielded.
    Corrupt {
        /// The file.
        file: PathBuf,
        /// Byte offset where the problem was found, when known.
        offset: Option<u64>,
        /// What is wrong.
        what: String,
    },
    /// Two or more channels could be a sensor and no topic was configured for it.
    AmbiguousSensor {
        /// The file.
        file: PathBuf,
        /// The sensor (`wheels`, `gnss_fix`, `gnss_velocity`, `imu`).
        sensor: &'static str,
        /// The candidate topics.
        candidates: Vec<String>,
    },
    /// A configured topic is not in the file.
    UnknownTopic {
        /// The file.
        file: PathBuf,
        /// The sensor.
        sensor: &'static str,
        /// The configured topic.
        topic: String,
        /// The topics in the file.
        available: Vec<String>,
    },
    /// A configured topic carries a schema or encoding wsnav cannot decode as that sensor.
    UnsupportedChannel {
        /// The file.
        file: PathBuf,
        /// The sensor.
        sensor: &'static str,
        /// The topic.
        topic: String,
        /// What is wrong (schema name or encoding).
        what: String,
    },
    /// A calibration file is not a valid calibration.
    Calibration {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// A DBC file cannot be used for the `[can]` mapping (it does not parse, a configured
    /// signal is not in it, a unit is unknown).
    Dbc {
        /// The DBC file.
        file: PathBuf,
        /// What is wrong, naming the signal, message or unit.
        what: String,
    },
    /// A text log (candump, NMEA) holds nothing of its format, or its frames are not where the
    /// config says.
    Format {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The streams of a log cannot be put on one clock (too short, too steady, ambiguous).
    Unaligned {
        /// The file (the GNSS one of a pair).
        file: PathBuf,
        /// Why, and what to do.
        what: String,
    },
    /// A ground-truth file cannot be read: what is missing or wrong ([`truth::TruthProblem`]).
    Truth {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        problem: truth::TruthProblem,
    },
    /// A measurement could not be written.
    Write {
        /// The file.
        file: PathBuf,
        /// The topic, when one was being written.
        topic: Option<String>,
        /// What is wrong.
        what: String,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { file, action, source } => {
                write!(f, "{}: cannot {action}: {source}", file.display())
            }
            Self::NotMcap { file, reason } => {
                write!(f, "{}: not an MCAP file: {reason}", file.display())
            }
            Self::Corrupt { file, offset: Some(o), what } => {
                write!(f, "{}: corrupt or truncated at byte {o}: {what}", file.display())
            }
            Self::Corrupt { file, offset: None, what } => {
                write!(f, "{}: corrupt or truncated: {what}", file.display())
            }
            Self::AmbiguousSensor { file, sensor, candidates } => write!(
                f,
                "{}: {sensor} is ambiguous: channels {candidates:?} all fit; name one in the topic config",
                file.display()
            ),
            Self::UnknownTopic { file, sensor, topic, available } => write!(
                f,
                "{}: topic '{topic}' configured for {sensor} is not in the file (topics: {available:?})",
                file.display()
            ),
            Self::UnsupportedChannel { file, sensor, topic, what } => {
                write!(f, "{}: topic '{topic}' cannot be read as {sensor}: {what}", file.display())
            }
            Self::Calibration { file, what }
            | Self::Dbc { file, what }
            | Self::Format { file, what }
            | Self::Unaligned { file, what } => write!(f, "{}: {what}", file.display()),
            Self::Truth { file, problem } => write!(f, "{}: truth: {problem}", file.display()),
            Self::Write { file, topic: Some(t), what } => {
                write!(f, "{}: cannot write {t}: {what}", file.display())
            }
            Self::Write { file, topic: None, what } => write!(f, "{}: cannot write: {what}", file.display()),
        }
    }
}

/// The operating system's message is part of [`Error::Io`]'s text, so it is no cause beside it
/// (a chain printer such as anyhow's `{:#}` would say it twice); match the variant for its
/// `source`.
impl std::error::Error for Error {}
