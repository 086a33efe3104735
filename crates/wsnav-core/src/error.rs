//! The crate's error type.

use core::fmt;

/// Everything that can go wrong in `wsnav-core`. No function of this crate panics on input;
/// each failure is one of these, and a failed call leaves the filter state as it was.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// A measurement field is NaN or infinite.
    NonFinite {
        /// Which measurement field.
        field: &'static str,
    },
    /// A value is finite but outside its valid range (negative sigma, latitude of 100 deg, ...).
    OutOfRange {
        /// Which field.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A GNSS fix at latitude 0, longitude 0 exactly: a receiver's default before it has a fix.
    NullIsland,
    /// A measurement is older than the filter's current time.
    TimeWentBackwards {
        /// The measurement's stamp (ns).
        stamp_ns: i64,
        /// The filter's current time (ns).
        filter_ns: i64,
    },
    /// The innovation covariance could not be inverted, or the covariance became non-finite.
    Numerical {
        /// Which step failed.
        step: &'static str,
    },
    /// A configuration value outside its valid range.
    OutOfBounds {
        /// The field.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Smallest valid value.
        min: f64,
        /// Largest valid value.
        max: f64,
        /// The field's unit.
        unit: &'static str,
    },
    /// A software GNSS outage that does not overlap the log.
    OutageOutsideLog {
        /// Outage start, seconds from the log's first stamp.
        start_s: f64,
        /// Outage end, seconds from the log's first stamp.
        end_s: f64,
        /// The log's span (s).
        log_duration_s: f64,
    },
    /// A configuration value is invalid.
    InvalidConfig {
        /// The configuration field.
        field: &'static str,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// A snapshot that cannot be restored here ([`crate::snapshot`]): not one, another format
    /// version, damaged, another vehicle's or configuration's; or a buffer too small for one.
    Snapshot {
        /// What is wrong.
        reason: &'static str,
    },
    /// The reason of a measurement refused before a snapshot: a restored session keeps the
    /// first refusal's stamp and the counts, not its text.
    RefusedBeforeSnapshot,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite { field } => write!(f, "{field} is not finite"),
            Self::OutOfRange { field, value } => write!(f, "{field} = {value} is out of range"),
            Self::NullIsland => f.write_str(
                "GNSS fix at latitude 0, longitude 0 exactly: a receiver's default before it has a fix",
            ),
            Self::TimeWentBackwards { stamp_ns, filter_ns } => {
                write!(f, "measurement stamp {stamp_ns} ns is before the filter time {filter_ns} ns")
            }
            Self::Numerical { step } => write!(f, "numerical failure in {step}"),
            Self::OutageOutsideLog { start_s, end_s, log_duration_s } => write!(
                f,
                "GNSS outage {start_s:.1}..{end_s:.1} s is outside the log, which spans 0..{log_duration_s:.1} s \
                 from its first stamp"
            ),
            Self::OutOfBounds { field, value, min, max, unit } => {
                write!(f, "{field} = {value} {unit} is outside its range {min} ..= {max} {unit}")
            }
            Self::InvalidConfig { field, reason } => write!(f, "invalid {field}: {reason}"),
            Self::Snapshot { reason } => write!(f, "snapshot: {reason}"),
            Self::RefusedBeforeSnapshot => {
                f.write_str("refused before the snapshot this session was restored from")
            }
        }
    }
}

impl core::error::Error for Error {}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = core::result::Result<T, E>;
