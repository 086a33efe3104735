//! Why a run could not start, go on or write: one typed error for every face, its message
//! written once beside its variant (the CLI prints it, Python raises it).

use std::path::PathBuf;

use wsnav_core::session::FilterKind;

use crate::output::OutputError;

/// What kind of problem an error is: it decides the CLI's exit code and Python's exception class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorClass {
    /// A usage or configuration problem (CLI exit 2; Python `ConfigError`/`InputError`).
    Usage,
    /// An input that cannot be read, truncated or corrupt (CLI exit 3).
    Input,
    /// Anything else at run time: an output that cannot be written, nothing estimated (CLI
    /// exit 1).
    Runtime,
}

/// A sensor the filters need is not in the input.
#[derive(Clone, Debug, PartialEq)]
pub struct MissingSensor {
    /// The input.
    pub file: PathBuf,
    /// What is missing, with its message type: `wheel (wheels: sensor_msgs/msg/JointState)`.
    pub sensor: String,
    /// The filters that need it (empty: every filter).
    pub needed_by: Vec<FilterKind>,
    /// Why channels that could feed it were not taken (another encoding, a refused layout).
    pub refused: Vec<String>,
    /// The input's channels, `topic (type)`.
    pub channels: Vec<String>,
    /// A hint of what to give instead, when there is one.
    pub hint: Option<&'static str>,
}

impl core::fmt::Display for MissingSensor {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: ", self.file.display())?;
        if let Some(h) = self.hint {
            return f.write_str(h);
        }
        f.write_str("no ")?;
        if self.needed_by.is_empty() {
            write!(f, "{} channel; ", self.sensor)?;
        } else {
            let names: Vec<&str> = self.needed_by.iter().map(|k| k.name()).collect();
            // `IMU (imu: sensor_msgs/msg/Imu, needed by gyro)`
            let (head, tail) = self.sensor.split_once(')').unwrap_or((&self.sensor, ""));
            write!(f, "{head}, needed by {}){tail} channel; ", names.join(", "))?;
        }
        for r in &self.refused {
            write!(f, "{r}; ")?;
        }
        if self.channels.is_empty() {
            f.write_str("the log has: no channels")
        } else {
            write!(f, "the log has: {}", self.channels.join(", "))
        }
    }
}

/// A calibration a filter refused to start from.
#[derive(Clone, Debug, PartialEq)]
pub struct WarmStartRefused {
    /// Where the calibration came from (`--calibration-in FILE`, `--calibration-dir DIR`).
    pub from: String,
    /// The filter.
    pub kind: FilterKind,
    /// The vehicle the calibration belongs to.
    pub calibration_vehicle: String,
    /// The vehicle of this run (`[vehicle] id`).
    pub vehicle: String,
    /// Why.
    pub error: wsnav_core::Error,
}

/// The data contradict the configuration so plainly that the run stopped: the configuration
/// check's finding ([`wsnav_core::check`], [`crate::finding`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Misconfigured {
    /// The input.
    pub input: String,
    /// The filter whose check found it.
    pub filter: FilterKind,
    /// What was found.
    pub finding: wsnav_core::check::Finding,
    /// The key (or Python argument) to fix first.
    pub key: String,
    /// The finding in words, naming the key and the value the data imply.
    pub text: String,
    /// Seconds from the first stamp at which it was found.
    pub at_s: f64,
}

/// Why a run failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum RunError {
    /// An option of the run is invalid (its name and the value are in the message).
    Usage(String),
    /// The configuration is invalid (the key is named).
    Config(wsnav_io::config::ConfigError),
    /// Opening or mapping the input failed.
    Source(wsnav_io::Error),
    /// A sensor the filters need has no channel.
    MissingSensor(Box<MissingSensor>),
    /// The software GNSS outage does not fit the log.
    Outage {
        /// The window as asked (s).
        start_s: f64,
        /// Its end (s; negative: from the end of the log).
        end_s: f64,
        /// Why, naming the log's span.
        why: String,
    },
    /// A filter refused the calibration it was to start from (another vehicle's, or invalid).
    WarmStart(Box<WarmStartRefused>),
    /// A filter could not be built from the configuration.
    Filter {
        /// The filter.
        kind: FilterKind,
        /// Why.
        error: wsnav_core::Error,
    },
    /// The ground truth cannot be read.
    Truth(wsnav_io::Error),
    /// A calibration to start from cannot be read.
    Calibration {
        /// The option that names it (`--calibration-in`).
        option: String,
        /// The filter it is for.
        kind: FilterKind,
        /// Why.
        error: Box<wsnav_io::Error>,
    },
    /// The outputs clash with the inputs or each other, or cannot be opened: nothing written.
    Output(OutputError),
    /// An output failed while being written (the file it was to replace is untouched).
    Sink(wsnav_io::Error),
    /// The data contradict the configuration (wheels exchanged, a wrong unit or track): the
    /// run stopped, nothing written.
    Misconfigured(Box<Misconfigured>),
}

impl ErrorClass {
    /// The CLI's exit code of the class (2 usage, 3 input, 1 the rest).
    pub fn exit_code(self) -> u8 {
        match self {
            Self::Usage => 2,
            Self::Input => 3,
            Self::Runtime => 1,
        }
    }
}

impl RunError {
    /// Its class (exit code, exception).
    pub fn class(&self) -> ErrorClass {
        match self {
            Self::Usage(_)
            | Self::Config(_)
            | Self::Outage { .. }
            | Self::WarmStart { .. }
            | Self::Misconfigured(_)
            | Self::Filter { .. } => ErrorClass::Usage,
            Self::Output(e) => e.class(),
            Self::Source(e) | Self::Truth(e) => io_class(e),
            Self::Calibration { error, .. } => io_class(error),
            Self::MissingSensor(_) | Self::Sink(_) => ErrorClass::Runtime,
        }
    }
}

/// The class of a wsnav-io error: a file that cannot be read or parsed is input; a mapping that
/// does not fit (ambiguous or unknown topics, a DBC) is usage.
pub fn io_class(e: &wsnav_io::Error) -> ErrorClass {
    use wsnav_io::Error as E;
    match e {
        E::NotMcap { .. }
        | E::Corrupt { .. }
        | E::Format { .. }
        | E::Truth { .. }
        | E::Calibration { .. } => ErrorClass::Input,
        E::Io { action, .. } if matches!(*action, "open" | "read" | "stat") => ErrorClass::Input,
        E::AmbiguousSensor { .. } | E::UnknownTopic { .. } | E::UnsupportedChannel { .. } | E::Dbc { .. } => {
            ErrorClass::Usage
        }
        _ => ErrorClass::Runtime,
    }
}

impl core::fmt::Display for RunError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Usage(what) => f.write_str(what),
            Self::Config(e) => e.fmt(f),
            Self::Source(e) | Self::Sink(e) => e.fmt(f),
            Self::Truth(e) => write!(f, "--truth: {e}"),
            Self::Calibration { option, kind, error } => write!(f, "{option} for {}: {error}", kind.name()),
            Self::MissingSensor(m) => m.fmt(f),
            Self::Outage { start_s, end_s, why } => write!(f, "--gnss-outage {start_s}:{end_s}: {why}"),
            Self::WarmStart(w) => write!(
                f,
                "{}: filter {}: cannot start from the calibration of vehicle '{}' (this run's vehicle.id: '{}'): {}",
                w.from,
                w.kind.name(),
                w.calibration_vehicle,
                w.vehicle,
                w.error
            ),
            Self::Filter { kind, error } => write!(f, "filter {}: {error}", kind.name()),
            Self::Output(e) => e.fmt(f),
            Self::Misconfigured(m) => write!(
                f,
                "{}: the configuration does not fit this drive (the {} filter's check, {:.1} s in; nothing written): {}",
                m.input,
                m.filter.name(),
                m.at_s,
                m.text
            ),
        }
    }
}

/// Transparent: the wrapped error's text is this error's text, so its cause is the wrapped
/// error's cause (never the wrapped error again: a chain printer would say it twice).
impl std::error::Error for RunError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Source(e) | Self::Truth(e) | Self::Sink(e) => e.source(),
            Self::Calibration { error, .. } => error.source(),
            Self::Output(e) => e.source(),
            _ => None,
        }
    }
}

impl From<wsnav_io::config::ConfigError> for RunError {
    fn from(e: wsnav_io::config::ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<OutputError> for RunError {
    fn from(e: OutputError) -> Self {
        Self::Output(e)
    }
}
