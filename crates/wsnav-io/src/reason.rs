//! Why a message or a line gave no measurement ([`DecodeError`], [`NmeaError`]): what every
//! reader counts and skips, and what [`crate::event::Skipped`] carries. Apart from the readers,
//! so that the decoders and the text formats share it without importing each other.

use core::fmt;

use crate::cdr::CdrError;

/// Why a velocity frame cannot be read (the message of [`DecodeError::UnknownVelocityFrame`]).
pub fn velocity_frame_problem(frame: &str) -> String {
    format!(
        "GNSS velocity frame_id '{frame}' is neither an ENU frame (map, odom, enu, world, gps, empty) nor a body frame \
         (base_link, base_footprint); say which it is with [topics] gnss_velocity_frame = \"enu\" or \"body\""
    )
}

/// Why one message gave no measurement. Recoverable: the reader skips the message.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum DecodeError {
    /// The CDR payload is malformed.
    Cdr(CdrError),
    /// A configured joint is missing.
    NoJoint {
        /// The joint looked for.
        joint: String,
        /// The names in the message.
        names: Vec<String>,
    },
    /// A JointState array has a length other than the name array's.
    LengthMismatch {
        /// `position` or `velocity`.
        field: &'static str,
        /// Its length.
        len: usize,
        /// Length of `name`.
        names: usize,
    },
    /// Neither `position` nor `velocity` holds values (or the configured one is empty).
    NoWheelValues {
        /// The field looked at.
        field: &'static str,
    },
    /// NavSatFix with `status.status < 0`.
    NoFix {
        /// The status value.
        status: i8,
    },
    /// Header nanoseconds not below 1e9.
    BadStamp {
        /// The nanosec field.
        nanosec: u32,
    },
    /// A lone header stamp far from its channel's others (a handful of messages stamped 0, or
    /// in 2038, among a drive's): not the start or end of the log (see `source`).
    StrayStamp {
        /// The message's stamp (ns).
        stamp_ns: i64,
        /// The stamp of the channel's messages around it (ns).
        around_ns: i64,
    },
    /// The header stamp is the same as the channel's previous messages' (a frozen clock), and
    /// the log times cannot rebuild it.
    RepeatedStamp {
        /// The frozen stamp (ns).
        stamp_ns: i64,
        /// Messages in a row with this stamp so far.
        run: u64,
    },
    /// The message's stamp is before one already handed out: it came later in the file than
    /// the reorder window reaches (`[input] reorder_window_s`).
    Late {
        /// The message's stamp (ns).
        stamp_ns: i64,
        /// The latest stamp already handed out (ns).
        released_ns: i64,
        /// Log time between the message handed out and this one (ns): the window that would
        /// have placed it.
        needed_window_ns: u64,
    },
    /// A GNSS velocity whose `frame_id` is neither an ENU-like frame nor a body frame: the
    /// source ends with [`crate::Error::UnsupportedChannel`] naming it.
    UnknownVelocityFrame {
        /// The frame.
        frame: String,
    },
    /// A CAN frame (candump line, `can_msgs/msg/Frame`) that gave no measurement.
    Can(crate::can::CanError),
    /// An NMEA sentence that gave no measurement.
    Nmea(NmeaError),
}

impl DecodeError {
    /// A short name for the reason, for counting skips by reason ("malformed CDR", "joint
    /// missing", ...): the variant, without its fields.
    pub fn summary(&self) -> &'static str {
        match self {
            Self::Cdr(_) => "malformed CDR",
            Self::NoJoint { .. } => "joint missing",
            Self::LengthMismatch { .. } => "array length mismatch",
            Self::NoWheelValues { .. } => "no wheel values",
            Self::NoFix { .. } => "no fix (status < 0)",
            Self::BadStamp { .. } => "bad stamp",
            Self::StrayStamp { .. } => "stray stamp (a lone outlier)",
            Self::RepeatedStamp { .. } => "repeated stamp (frozen clock)",
            Self::Late { .. } => "out of order beyond the reorder window",
            Self::UnknownVelocityFrame { .. } => "unknown velocity frame",
            Self::Can(e) => e.summary(),
            Self::Nmea(e) => e.summary(),
        }
    }
}

impl From<CdrError> for DecodeError {
    fn from(e: CdrError) -> Self {
        Self::Cdr(e)
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Cdr(e) => e.fmt(f),
            Self::NoJoint { joint, names } => {
                write!(f, "JointState has no joint named '{joint}' (names: {names:?})")
            }
            Self::LengthMismatch { field, len, names } => {
                write!(f, "JointState {field} has {len} entries but name has {names}")
            }
            Self::NoWheelValues { field } => write!(f, "JointState {field} is empty"),
            Self::NoFix { status } => write!(f, "NavSatFix status {status} means no fix"),
            Self::BadStamp { nanosec } => {
                write!(f, "header stamp nanosec {nanosec} is not below 1000000000")
            }
            Self::StrayStamp { stamp_ns, around_ns } => write!(
                f,
                "header stamp {stamp_ns} ns is {:.0} s away from the channel's other stamps (around {around_ns} ns): a lone outlier",
                (*stamp_ns as f64 - *around_ns as f64).abs() * 1e-9
            ),
            Self::RepeatedStamp { stamp_ns, run } => write!(
                f,
                "header stamp {stamp_ns} ns repeated by {run} messages in a row (a frozen clock), and the log times cannot rebuild it"
            ),
            Self::Late { stamp_ns, released_ns, needed_window_ns } => write!(
                f,
                "stamp {stamp_ns} ns is {:.3} s before a stamp already handed out ({released_ns} ns): read {:.3} s of log time too late for the reorder window ([input] reorder_window_s)",
                (*released_ns as f64 - *stamp_ns as f64) * 1e-9,
                *needed_window_ns as f64 * 1e-9
            ),
            Self::UnknownVelocityFrame { frame } => write!(f, "{}", velocity_frame_problem(frame)),
            Self::Can(e) => e.fmt(f),
            Self::Nmea(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for DecodeError {}

/// Why one NMEA line gave no measurement (recoverable: counted and skipped).
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum NmeaError {
    /// The checksum after `*` is not the XOR of the sentence.
    Checksum {
        /// Line number (1-based).
        line: u64,
        /// The checksum written.
        written: String,
        /// The checksum of the text.
        computed: u8,
    },
    /// The line is not an NMEA sentence.
    NotSentence {
        /// Line number (1-based).
        line: u64,
    },
    /// A field cannot be read.
    Malformed {
        /// Line number (1-based).
        line: u64,
        /// The sentence type (`GGA`).
        sentence: String,
        /// What is wrong.
        what: String,
    },
    /// An `RMC` date unlike the dates of the `RMC`s before and after it (which agree): a
    /// corrupt sentence; the epoch's `RMC` is skipped, the date of the others kept.
    BadDate {
        /// Line number (1-based).
        line: u64,
        /// The date written (days since 1970-01-01).
        date_days: i64,
        /// The date of the sentences around it (days since 1970-01-01).
        around_days: i64,
    },
    /// The receiver had no fix (`GGA` quality 0, `RMC` status V, `VTG` mode N, `GSA` fix type 1).
    NoFix {
        /// Line number (1-based).
        line: u64,
        /// The sentence type.
        sentence: String,
        /// What it said.
        what: String,
    },
}

impl NmeaError {
    /// A short name for the reason, for counting skips by reason.
    pub fn summary(&self) -> &'static str {
        match self {
            Self::Checksum { .. } => "NMEA checksum mismatch",
            Self::NotSentence { .. } => "not an NMEA sentence",
            Self::Malformed { .. } => "malformed NMEA sentence",
            Self::NoFix { .. } => "no fix (NMEA)",
            Self::BadDate { .. } => "RMC date unlike its neighbours'",
        }
    }
}

impl fmt::Display for NmeaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Checksum { line, written, computed } => {
                write!(f, "line {line}: checksum *{written} does not match the sentence's {computed:02X}")
            }
            Self::NotSentence { line } => write!(f, "line {line}: not an NMEA sentence (no '$')"),
            Self::Malformed { line, sentence, what } => write!(f, "line {line}: {sentence}: {what}"),
            Self::NoFix { line, sentence, what } => write!(f, "line {line}: {sentence}: no fix ({what})"),
            Self::BadDate { line, date_days, around_days } => write!(
                f,
                "line {line}: RMC: date {} unlike the dates before and after it ({}): a corrupt sentence, skipped",
                crate::nmea::civil_date(*date_days),
                crate::nmea::civil_date(*around_days)
            ),
        }
    }
}

impl std::error::Error for NmeaError {}
