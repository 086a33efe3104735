//! Logs read whole into memory (candump, NMEA) and their pairing: a [`Recording`] is one file's
//! measurements in stamp order with its skipped lines; recordings on different clocks are put on
//! one ([`Recording::shift`]) and merged ([`Recording::merge`]), and a [`RecordingSource`] hands
//! them out as any [`Source`] does.
//!
//! [`crate::text_logs::open_text_logs`] pairs a candump log and an NMEA file through these.

use std::path::Path;

use wsnav_core::measurement::Measurement;

use crate::clock::{self, OffsetEstimate};
use crate::event::{
    ChannelInfo, ClockJump, DateCorrection, Diagnostics, LogInfo, Sensor, Skipped, SourceEvent, SourceItem,
};
use crate::{Error, Result, Source};

/// The sensor a measurement feeds.
pub(crate) fn sensor_of(m: &Measurement) -> Sensor {
    match m {
        Measurement::Wheels(_) => Sensor::Wheels,
        Measurement::Gyro { .. } => Sensor::Imu,
        Measurement::GnssFix(_) => Sensor::GnssFix,
        Measurement::GnssVelocity(_) | Measurement::GnssSpeed(_) => Sensor::GnssVelocity,
    }
}

/// A channel of a text log: which sensor it feeds and how it is named.
#[derive(Clone, Debug)]
pub(crate) struct ChannelSpec {
    /// The sensor.
    pub sensor: Sensor,
    /// Its topic-like name (`can0/WHEEL_SPEEDS`, `nmea/GGA`).
    pub topic: String,
    /// Its message type (`WHEEL_SPEEDS`, `GGA`).
    pub schema_name: String,
    /// `dbc` or `nmea`.
    pub schema_encoding: &'static str,
}

/// One log's measurements in stamp order, read whole, with what was skipped.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Channels (one per sensor fed), counts and time span (log times are the stamps).
    pub info: LogInfo,
    /// The measurements, in stamp order (equal stamps in [`Measurement::rank`] order, then read
    /// order), numbered per sensor.
    pub items: Vec<SourceItem>,
    /// Lines or frames that gave no measurement, in file order.
    pub skipped: Vec<Skipped>,
    /// Where the file's own clock jumped back, in file order.
    pub clock_jumps: Vec<ClockJump>,
    /// Dates corrected (a GPS week rollover).
    pub date_corrections: Vec<DateCorrection>,
}

impl Recording {
    /// Sort `items`, number them per sensor and describe the channels.
    pub(crate) fn new(
        path: &Path,
        file_size: u64,
        library: &str,
        items: Vec<SourceItem>,
        skipped: Vec<Skipped>,
        channels: &[ChannelSpec],
    ) -> Self {
        let mut items = items;
        items.sort_by_key(|i| (i.measurement.stamp_ns, i.measurement.value.rank()));
        let mut info = LogInfo {
            file: path.to_path_buf(),
            file_size,
            profile: None,
            library: Some(library.to_owned()),
            indexed: false,
            summary_problem: None,
            scan_error: None,
            message_count: None,
            start_log_time_ns: None,
            end_log_time_ns: None,
            compressions: Vec::new(),
            channels: channels
                .iter()
                .enumerate()
                .map(|(i, c)| ChannelInfo {
                    id: i as u16,
                    topic: c.topic.clone(),
                    schema_name: c.schema_name.clone(),
                    schema_encoding: c.schema_encoding.to_owned(),
                    message_encoding: library.to_owned(),
                    message_count: Some(0),
                    first_log_time_ns: None,
                    last_log_time_ns: None,
                    sensor: Some(c.sensor),
                })
                .collect(),
        };
        let mut counts = [0u64; 4];
        for item in &mut items {
            let slot = Sensor::ALL.iter().position(|&s| s == item.sensor).unwrap_or(0);
            item.index = counts[slot];
            counts[slot] += 1;
        }
        info.channels.retain(|c| !c.topic.is_empty());
        for (i, c) in info.channels.iter_mut().enumerate() {
            c.id = i as u16;
        }
        let mut recording =
            Self { info, items, skipped, clock_jumps: Vec::new(), date_corrections: Vec::new() };
        recording.refresh_info();
        recording
    }

    /// Recompute counts and time spans from the items (log times are the stamps).
    fn refresh_info(&mut self) {
        let stamp = |i: &SourceItem| i.measurement.stamp_ns.max(0) as u64;
        for c in &mut self.info.channels {
            let of: Vec<u64> = self.items.iter().filter(|i| Some(i.sensor) == c.sensor).map(stamp).collect();
            c.message_count = Some(of.len() as u64);
            c.first_log_time_ns = of.first().copied();
            c.last_log_time_ns = of.last().copied();
        }
        self.info.message_count = Some(self.items.len() as u64);
        self.info.start_log_time_ns = self.items.first().map(stamp);
        self.info.end_log_time_ns = self.items.last().map(stamp);
        for item in &mut self.items {
            item.log_time_ns = stamp(item);
        }
    }

    /// Add `offset_ns` to every stamp (onto another clock).
    pub fn shift(&mut self, offset_ns: i64) {
        for item in &mut self.items {
            item.measurement.stamp_ns = item.measurement.stamp_ns.saturating_add(offset_ns);
        }
        for s in &mut self.skipped {
            s.log_time_ns = s.log_time_ns.saturating_add_signed(offset_ns);
        }
        self.refresh_info();
    }

    /// Merge two recordings on one clock: items by stamp (then rank, then `self` before
    /// `other`), channels renumbered, the file of `self` named.
    #[must_use]
    pub fn merge(mut self, other: Self) -> Self {
        let n = self.info.channels.len() as u16;
        self.info.channels.extend(other.info.channels.into_iter().map(|mut c| {
            c.id += n;
            c
        }));
        self.info.file_size += other.info.file_size;
        let lib = [self.info.library.take(), other.info.library]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join(" + ");
        self.info.library = Some(lib);
        self.items.extend(other.items);
        // A stable sort keeps self's items before other's at equal (stamp, rank).
        self.items.sort_by_key(|i| (i.measurement.stamp_ns, i.measurement.value.rank()));
        self.skipped.extend(other.skipped);
        self.clock_jumps.extend(other.clock_jumps);
        self.date_corrections.extend(other.date_corrections);
        self.refresh_info();
        self
    }

    /// The speed series the clock-offset estimator compares (see [`clock::SpeedSeries`]).
    pub fn speed_series(&self, nominal_radius_m: f64) -> clock::SpeedSeries {
        let mut s = clock::SpeedSeries::new(nominal_radius_m);
        for item in &self.items {
            s.push(&item.measurement);
        }
        s
    }

    /// This recording as a [`Source`].
    pub fn into_source(self) -> RecordingSource {
        RecordingSource {
            info: self.info,
            skipped: self.skipped.into_iter(),
            items: self.items.into_iter(),
            clock_jumps: self.clock_jumps,
            date_corrections: self.date_corrections,
        }
    }
}

/// A [`Recording`] as a [`Source`]: its skipped lines first, then its measurements in stamp order.
#[derive(Debug)]
pub struct RecordingSource {
    info: LogInfo,
    skipped: std::vec::IntoIter<Skipped>,
    items: std::vec::IntoIter<SourceItem>,
    clock_jumps: Vec<ClockJump>,
    date_corrections: Vec<DateCorrection>,
}

impl Source for RecordingSource {
    fn info(&self) -> &LogInfo {
        &self.info
    }

    fn diagnostics(&self) -> Diagnostics {
        Diagnostics {
            clock_jumps: self.clock_jumps.clone(),
            date_corrections: self.date_corrections.clone(),
            ..Diagnostics::default()
        }
    }
}

impl Iterator for RecordingSource {
    type Item = Result<SourceEvent, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(s) = self.skipped.next() {
            return Some(Ok(SourceEvent::Skipped(s)));
        }
        self.items.next().map(|i| Ok(SourceEvent::Measurement(i)))
    }
}

/// How the wheel clock (a candump log's) is put on the GNSS clock.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum TimeOffset {
    /// Estimated by cross-correlating wheel speed with GNSS speed.
    #[default]
    Auto,
    /// Given: GNSS time = wheel time + this (ns).
    Fixed(i64),
}

/// How the streams of a pair of text logs were put on one clock.
#[derive(Clone, Debug, PartialEq)]
pub struct Alignment {
    /// The offset applied to the candump stamps (ns): GNSS time = wheel time + offset.
    pub offset_ns: i64,
    /// The estimate, when it was estimated (or estimated beside a given offset, for the report).
    pub estimate: Option<OffsetEstimate>,
    /// True when the offset was given (`--time-offset S`).
    pub given: bool,
}
