//! Measurements held in memory, one column set per sensor stream (Python's `wsnav.Drive`): a
//! borrowed [`Streams`] merged by stamp into a [`wsnav_io::Source`] ([`StreamsSource`]) that the
//! engine runs like any log, and the other way, a source read into [`OwnedStreams`]
//! ([`read_into`]).
//!
//! Equal stamps come in [`Measurement::rank`] order (wheels, gyro, fix, velocity and speed), as
//! every source yields them; within a stream, in the stream's order.

use std::path::PathBuf;

use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssSpeed, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_io::source::{ChannelInfo, LogInfo, Sensor, Skipped, SourceItem};
use wsnav_io::{Source, SourceEvent};

use crate::error::RunError;

/// What the two wheel columns hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WheelKind {
    /// Cumulative angles (rad).
    Angle,
    /// Angular rates (rad/s).
    Rate,
    /// Speeds over ground (m/s), divided by the nominal radius at run time.
    SpeedMps,
}

impl WheelKind {
    /// The Python spelling.
    pub fn name(self) -> &'static str {
        match self {
            Self::Angle => "angle_rad",
            Self::Rate => "rate_radps",
            Self::SpeedMps => "speed_mps",
        }
    }

    /// Parse [`WheelKind::name`].
    pub fn from_name(name: &str) -> Result<Self, RunError> {
        match name {
            "angle_rad" => Ok(Self::Angle),
            "rate_radps" => Ok(Self::Rate),
            "speed_mps" => Ok(Self::SpeedMps),
            _ => Err(RunError::Usage(format!(
                "wheel_kind must be \"angle_rad\", \"rate_radps\" or \"speed_mps\", not {name:?}"
            ))),
        }
    }
}

/// The streams, in tie order of equal stamps.
pub const STREAMS: [&str; 5] = ["wheel", "gyro", "fix", "velocity", "speed"];
const WHEELS: usize = 0;
const GYRO: usize = 1;
const FIX: usize = 2;
const VELOCITY: usize = 3;
const SPEED: usize = 4;

/// Borrowed sensor streams, each sorted by stamp.
#[derive(Clone, Copy, Debug)]
#[allow(missing_docs)]
pub struct Streams<'a> {
    pub wheel_stamp_ns: &'a [i64],
    pub wheel_left: &'a [f64],
    pub wheel_right: &'a [f64],
    pub wheel_kind: WheelKind,
    pub fix_stamp_ns: &'a [i64],
    pub fix_lat_deg: &'a [f64],
    pub fix_lon_deg: &'a [f64],
    pub fix_alt_m: &'a [f64],
    pub fix_sigma_east_m: &'a [f64],
    pub fix_sigma_north_m: &'a [f64],
    pub velocity_stamp_ns: &'a [i64],
    pub velocity_east_mps: &'a [f64],
    pub velocity_north_mps: &'a [f64],
    pub velocity_sigma_mps: &'a [f64],
    /// GNSS speeds without a course (a body-frame velocity's magnitude).
    pub speed_stamp_ns: &'a [i64],
    pub speed_mps: &'a [f64],
    pub speed_sigma_mps: &'a [f64],
    pub gyro_stamp_ns: &'a [i64],
    pub gyro_yaw_rate_radps: &'a [f64],
}

fn same_len(name: &str, stamps: usize, columns: &[(&str, usize)]) -> Result<(), RunError> {
    for (column, len) in columns {
        if *len != stamps {
            return Err(RunError::Usage(format!(
                "{column} has {len} values but {name}_stamp_ns has {stamps}"
            )));
        }
    }
    Ok(())
}

impl<'a> Streams<'a> {
    /// Check that every column has its stream's length and every stream is sorted.
    pub fn validate(&self) -> Result<(), RunError> {
        same_len(
            "wheel",
            self.wheel_stamp_ns.len(),
            &[("wheel_left", self.wheel_left.len()), ("wheel_right", self.wheel_right.len())],
        )?;
        same_len(
            "fix",
            self.fix_stamp_ns.len(),
            &[
                ("fix_lat_deg", self.fix_lat_deg.len()),
                ("fix_lon_deg", self.fix_lon_deg.len()),
                ("fix_alt_m", self.fix_alt_m.len()),
                ("fix_sigma_east_m", self.fix_sigma_east_m.len()),
                ("fix_sigma_north_m", self.fix_sigma_north_m.len()),
            ],
        )?;
        same_len(
            "velocity",
            self.velocity_stamp_ns.len(),
            &[
                ("velocity_east_mps", self.velocity_east_mps.len()),
                ("velocity_north_mps", self.velocity_north_mps.len()),
                ("velocity_sigma_mps", self.velocity_sigma_mps.len()),
            ],
        )?;
        same_len(
            "speed",
            self.speed_stamp_ns.len(),
            &[("speed_mps", self.speed_mps.len()), ("speed_sigma_mps", self.speed_sigma_mps.len())],
        )?;
        same_len(
            "gyro",
            self.gyro_stamp_ns.len(),
            &[("gyro_yaw_rate_radps", self.gyro_yaw_rate_radps.len())],
        )?;
        for (s, name) in STREAMS.iter().enumerate() {
            let t = self.stamps(s);
            if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
                return Err(RunError::Usage(format!(
                    "{name}_stamp_ns is not sorted: index {} ({}) is before index {i} ({})",
                    i + 1,
                    t[i + 1],
                    t[i]
                )));
            }
        }
        Ok(())
    }

    fn stamps(&self, stream: usize) -> &'a [i64] {
        match stream {
            WHEELS => self.wheel_stamp_ns,
            GYRO => self.gyro_stamp_ns,
            FIX => self.fix_stamp_ns,
            VELOCITY => self.velocity_stamp_ns,
            SPEED => self.speed_stamp_ns,
            _ => &[],
        }
    }

    fn sensor(stream: usize) -> Sensor {
        match stream {
            WHEELS => Sensor::Wheels,
            GYRO => Sensor::Imu,
            FIX => Sensor::GnssFix,
            _ => Sensor::GnssVelocity,
        }
    }

    /// Earliest and latest sensor stamps (ns).
    pub fn span(&self) -> Option<(i64, i64)> {
        let firsts = (0..STREAMS.len()).filter_map(|s| self.stamps(s).first().copied());
        let lasts = (0..STREAMS.len()).filter_map(|s| self.stamps(s).last().copied());
        Some((firsts.min()?, lasts.max()?))
    }

    fn measurement(&self, stream: usize, i: usize) -> Stamped<Measurement> {
        let value = match stream {
            WHEELS => {
                let (l, r) = (self.wheel_left[i], self.wheel_right[i]);
                Measurement::Wheels(match self.wheel_kind {
                    WheelKind::Angle => WheelSample::Angles { left_rad: l, right_rad: r },
                    WheelKind::Rate => WheelSample::Rates { left_radps: l, right_radps: r },
                    WheelKind::SpeedMps => WheelSample::Speeds { left_mps: l, right_mps: r },
                })
            }
            GYRO => Measurement::Gyro { yaw_rate_radps: self.gyro_yaw_rate_radps[i] },
            FIX => Measurement::GnssFix(GnssFix {
                position: Geodetic {
                    lat_deg: self.fix_lat_deg[i],
                    lon_deg: self.fix_lon_deg[i],
                    alt_m: self.fix_alt_m[i],
                },
                sigma_east_m: self.fix_sigma_east_m[i],
                sigma_north_m: self.fix_sigma_north_m[i],
            }),
            VELOCITY => Measurement::GnssVelocity(GnssVelocity {
                east_mps: self.velocity_east_mps[i],
                north_mps: self.velocity_north_mps[i],
                sigma_mps: self.velocity_sigma_mps[i],
            }),
            _ => Measurement::GnssSpeed(GnssSpeed {
                speed_mps: self.speed_mps[i],
                sigma_mps: self.speed_sigma_mps[i],
            }),
        };
        Stamped { stamp_ns: self.stamps(stream)[i], value }
    }

    /// A source of these streams, named `name` (validated first).
    pub fn source(self, name: &str) -> Result<StreamsSource<'a>, RunError> {
        self.validate()?;
        let channels = (0..STREAMS.len())
            .filter(|&s| !self.stamps(s).is_empty())
            .enumerate()
            .map(|(id, s)| {
                let t = self.stamps(s);
                ChannelInfo {
                    id: id as u16,
                    topic: STREAMS[s].to_owned(),
                    schema_name: "drive".to_owned(),
                    schema_encoding: String::new(),
                    message_encoding: "memory".to_owned(),
                    message_count: Some(t.len() as u64),
                    first_log_time_ns: t.first().map(|&x| x.max(0) as u64),
                    last_log_time_ns: t.last().map(|&x| x.max(0) as u64),
                    sensor: Some(Self::sensor(s)),
                }
            })
            .collect();
        let span = self.span();
        let info = LogInfo {
            file: PathBuf::from(name),
            file_size: 0,
            profile: None,
            library: Some("wsnav memory".to_owned()),
            indexed: false,
            summary_problem: None,
            scan_error: None,
            message_count: Some((0..STREAMS.len()).map(|s| self.stamps(s).len() as u64).sum()),
            start_log_time_ns: span.map(|s| s.0.max(0) as u64),
            end_log_time_ns: span.map(|s| s.1.max(0) as u64),
            compressions: Vec::new(),
            channels,
        };
        Ok(StreamsSource { streams: self, next: [0; STREAMS.len()], info })
    }
}

/// [`Streams`] as a [`Source`]: measurements merged by stamp.
#[derive(Debug)]
pub struct StreamsSource<'a> {
    streams: Streams<'a>,
    next: [usize; STREAMS.len()],
    info: LogInfo,
}

impl Iterator for StreamsSource<'_> {
    type Item = wsnav_io::Result<SourceEvent>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut best: Option<(i64, usize)> = None;
        for stream in 0..STREAMS.len() {
            if let Some(&t) = self.streams.stamps(stream).get(self.next[stream])
                && best.is_none_or(|(bt, _)| t < bt)
            {
                best = Some((t, stream));
            }
        }
        let (_, stream) = best?;
        let i = self.next[stream];
        let measurement = self.streams.measurement(stream, i);
        self.next[stream] += 1;
        Some(Ok(SourceEvent::Measurement(SourceItem {
            sensor: Streams::sensor(stream),
            index: i as u64,
            log_time_ns: measurement.stamp_ns.max(0) as u64,
            measurement,
        })))
    }
}

impl Source for StreamsSource<'_> {
    fn info(&self) -> &LogInfo {
        &self.info
    }
}

/// Streams in owned vectors, as read or simulated.
#[derive(Clone, Debug, Default, PartialEq)]
#[allow(missing_docs)]
pub struct OwnedStreams {
    pub wheel_stamp_ns: Vec<i64>,
    pub wheel_left: Vec<f64>,
    pub wheel_right: Vec<f64>,
    /// Which wheel kinds were seen (angle, rate, speed).
    pub wheel_kinds: [bool; 3],
    pub fix_stamp_ns: Vec<i64>,
    pub fix_lat_deg: Vec<f64>,
    pub fix_lon_deg: Vec<f64>,
    pub fix_alt_m: Vec<f64>,
    pub fix_sigma_east_m: Vec<f64>,
    pub fix_sigma_north_m: Vec<f64>,
    pub velocity_stamp_ns: Vec<i64>,
    pub velocity_east_mps: Vec<f64>,
    pub velocity_north_mps: Vec<f64>,
    pub velocity_sigma_mps: Vec<f64>,
    pub speed_stamp_ns: Vec<i64>,
    pub speed_mps: Vec<f64>,
    pub speed_sigma_mps: Vec<f64>,
    pub gyro_stamp_ns: Vec<i64>,
    pub gyro_yaw_rate_radps: Vec<f64>,
}

impl OwnedStreams {
    /// Append a measurement to its stream.
    pub fn push(&mut self, m: &Stamped<Measurement>) {
        match m.value {
            Measurement::Wheels(w) => {
                self.wheel_stamp_ns.push(m.stamp_ns);
                let (l, r, kind) = match w {
                    WheelSample::Angles { left_rad, right_rad } => (left_rad, right_rad, 0),
                    WheelSample::Rates { left_radps, right_radps } => (left_radps, right_radps, 1),
                    WheelSample::Speeds { left_mps, right_mps } => (left_mps, right_mps, 2),
                };
                self.wheel_left.push(l);
                self.wheel_right.push(r);
                self.wheel_kinds[kind] = true;
            }
            Measurement::Gyro { yaw_rate_radps } => {
                self.gyro_stamp_ns.push(m.stamp_ns);
                self.gyro_yaw_rate_radps.push(yaw_rate_radps);
            }
            Measurement::GnssFix(f) => {
                self.fix_stamp_ns.push(m.stamp_ns);
                self.fix_lat_deg.push(f.position.lat_deg);
                self.fix_lon_deg.push(f.position.lon_deg);
                self.fix_alt_m.push(f.position.alt_m);
                self.fix_sigma_east_m.push(f.sigma_east_m);
                self.fix_sigma_north_m.push(f.sigma_north_m);
            }
            Measurement::GnssVelocity(v) => {
                self.velocity_stamp_ns.push(m.stamp_ns);
                self.velocity_east_mps.push(v.east_mps);
                self.velocity_north_mps.push(v.north_mps);
                self.velocity_sigma_mps.push(v.sigma_mps);
            }
            Measurement::GnssSpeed(v) => {
                self.speed_stamp_ns.push(m.stamp_ns);
                self.speed_mps.push(v.speed_mps);
                self.speed_sigma_mps.push(v.sigma_mps);
            }
        }
    }

    /// The streams as slices, the wheels of `wheel_kind` ([`OwnedStreams::wheel_kind`]).
    pub fn streams(&self, wheel_kind: WheelKind) -> Streams<'_> {
        Streams {
            wheel_stamp_ns: &self.wheel_stamp_ns,
            wheel_left: &self.wheel_left,
            wheel_right: &self.wheel_right,
            wheel_kind,
            fix_stamp_ns: &self.fix_stamp_ns,
            fix_lat_deg: &self.fix_lat_deg,
            fix_lon_deg: &self.fix_lon_deg,
            fix_alt_m: &self.fix_alt_m,
            fix_sigma_east_m: &self.fix_sigma_east_m,
            fix_sigma_north_m: &self.fix_sigma_north_m,
            velocity_stamp_ns: &self.velocity_stamp_ns,
            velocity_east_mps: &self.velocity_east_mps,
            velocity_north_mps: &self.velocity_north_mps,
            velocity_sigma_mps: &self.velocity_sigma_mps,
            speed_stamp_ns: &self.speed_stamp_ns,
            speed_mps: &self.speed_mps,
            speed_sigma_mps: &self.speed_sigma_mps,
            gyro_stamp_ns: &self.gyro_stamp_ns,
            gyro_yaw_rate_radps: &self.gyro_yaw_rate_radps,
        }
    }

    /// The one wheel kind of the stream (angles when there are no wheels).
    pub fn wheel_kind(&self) -> Result<WheelKind, RunError> {
        match self.wheel_kinds {
            [_, false, false] => Ok(WheelKind::Angle),
            [false, true, false] => Ok(WheelKind::Rate),
            [false, false, true] => Ok(WheelKind::SpeedMps),
            _ => Err(RunError::Usage(
                "wheel samples mix positions and velocities; set input.wheel_field".into(),
            )),
        }
    }
}

/// What [`read_into`] read.
#[derive(Debug, Default)]
pub struct Read {
    /// The measurements.
    pub streams: OwnedStreams,
    /// The skipped messages, `topic message N: why`.
    pub skipped: Vec<String>,
    /// The error reading stopped at (a truncated or corrupt file), after what came before.
    pub error: Option<wsnav_io::Error>,
    /// The log's end in header-stamp time, as the engine takes it for a negative outage END.
    pub end_ns: Option<i64>,
}

/// Read a whole source into streams.
pub fn read_into(mut source: Box<dyn Source + '_>) -> Read {
    let info = source.info().clone();
    let mut out = Read::default();
    for event in source.by_ref() {
        match event {
            Ok(SourceEvent::Measurement(item)) => {
                if out.end_ns.is_none() {
                    out.end_ns = Some(crate::engine::log_end_ns(&info, &item));
                }
                out.streams.push(&item.measurement);
            }
            Ok(SourceEvent::Skipped(s)) => out.skipped.push(skipped_text(&s)),
            Err(e) => {
                out.error = Some(e);
                break;
            }
        }
    }
    out
}

/// `topic message N: why`.
pub fn skipped_text(s: &Skipped) -> String {
    format!("{} message {}: {}", s.topic, s.index, s.reason)
}
