//! [`FoxgloveWriter`]: estimates as an MCAP file that Foxglove opens.
//!
//! Per filter `<f>` three JSON channels:
//! - `/wsnav/<f>/location`: `foxglove.LocationFix` (map panel),
//! - `/wsnav/<f>/pose`: `foxglove.PoseInFrame` in frame `enu` (yaw as a quaternion about z),
//! - `/wsnav/<f>/estimate`: `wsnav.Estimate` (stamp, full state with names, covariance
//!   diagonal, GNSS used, NIS).
//!
//! Smoothed runs write the smoothed estimates there and the forward pass on the same three
//! leaves under `/wsnav/<f>/forward/` ([`FoxgloveWriter::write_forward`]). Tyre events are
//! `foxglove.Log` messages on `/wsnav/events` ([`FoxgloveWriter::write_log`]).
//!
//! The writer takes the session's [`Output`] as it is: no copy, no allocation per estimate (the
//! JSON is written from borrowed fields).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::{Value, json};
use wsnav_core::session::Output;

use crate::{Error, Result};

/// JSON schema of `foxglove.LocationFix`.
pub const LOCATION_FIX_SCHEMA: &str = r#"{"title":"foxglove.LocationFix","description":"A navigation satellite fix for any Global Navigation Satellite System","type":"object","properties":{"timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"description":"Timestamp of the message"},"frame_id":{"type":"string","description":"Frame for the sensor. Latitude and longitude readings are at the origin of the frame."},"latitude":{"type":"number","description":"Latitude in degrees"},"longitude":{"type":"number","description":"Longitude in degrees"},"altitude":{"type":"number","description":"Altitude in meters"},"position_covariance":{"type":"array","items":{"type":"number"},"minItems":9,"maxItems":9,"description":"Position covariance (m^2) defined relative to a tangential plane through the reported position. The components are East, North, and Up (ENU), in row-major order."},"position_covariance_type":{"title":"foxglove.PositionCovarianceType","description":"If `position_covariance` is available, `position_covariance_type` must be set to indicate the type of covariance.","oneOf":[{"title":"UNKNOWN","const":0},{"title":"APPROXIMATED","const":1},{"title":"DIAGONAL_KNOWN","const":2},{"title":"KNOWN","const":3}]}}}"#;

/// JSON schema of `foxglove.PoseInFrame`.
pub const POSE_IN_FRAME_SCHEMA: &str = r#"{"title":"foxglove.PoseInFrame","description":"A timestamped pose for an object or reference frame in 3D space","type":"object","properties":{"timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"description":"Timestamp of pose"},"frame_id":{"type":"string","description":"Frame of reference for pose position and orientation"},"pose":{"title":"foxglove.Pose","description":"Pose in 3D space","type":"object","properties":{"position":{"title":"foxglove.Vector3","description":"Point denoting position in 3D space","type":"object","properties":{"x":{"type":"number","description":"x coordinate length"},"y":{"type":"number","description":"y coordinate length"},"z":{"type":"number","description":"z coordinate length"}}},"orientation":{"title":"foxglove.Quaternion","description":"Quaternion denoting orientation in 3D space","type":"object","properties":{"x":{"type":"number","description":"x value"},"y":{"type":"number","description":"y value"},"z":{"type":"number","description":"z value"},"w":{"type":"number","description":"w value"}}}}}}}"#;

/// JSON schema of the `wsnav.Estimate` channel.
pub const ESTIMATE_SCHEMA: &str = r#"{"title":"wsnav.Estimate","description":"One wsnav filter estimate: the full state, its covariance diagonal and GNSS statistics","type":"object","properties":{"timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}},"stamp_ns":{"type":"integer","description":"Estimate time (ns), the wheel-sample header stamp"},"filter":{"type":"string"},"lat_deg":{"type":"number"},"lon_deg":{"type":"number"},"alt_m":{"type":"number"},"east_m":{"type":"number"},"north_m":{"type":"number"},"yaw_rad":{"type":"number","description":"Yaw, counter-clockwise from east"},"speed_mps":{"type":["number","null"]},"yaw_rate_radps":{"type":["number","null"]},"state_names":{"type":"array","items":{"type":"string"}},"state":{"type":"array","items":{"type":["number","null"]}},"covariance_diagonal":{"type":"array","items":{"type":["number","null"]}},"gnss_used":{"type":"boolean","description":"A GNSS measurement updated the filter since the previous estimate"},"nis":{"type":["number","null"],"description":"Normalised innovation squared of the last GNSS update"}}}"#;

/// JSON schema of `foxglove.Log`.
pub const LOG_SCHEMA: &str = r#"{"title":"foxglove.Log","description":"A log message","type":"object","properties":{"timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}},"description":"Timestamp of log message"},"level":{"title":"foxglove.LogLevel","description":"Log level","oneOf":[{"title":"UNKNOWN","const":0},{"title":"DEBUG","const":1},{"title":"INFO","const":2},{"title":"WARNING","const":3},{"title":"ERROR","const":4},{"title":"FATAL","const":5}]},"message":{"type":"string","description":"Log message"},"name":{"type":"string","description":"Process or node name"},"file":{"type":"string","description":"Filename"},"line":{"type":"integer","minimum":0,"description":"Line number in the file"}}}"#;

/// `foxglove.Log` levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogLevel {
    /// 2.
    Info,
    /// 3.
    Warning,
}

fn timestamp(stamp_ns: i64) -> Value {
    let ns = stamp_ns.max(0);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

/// A finite number, or JSON `null`.
fn fin(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// `{"sec", "nsec"}` of a stamp (negative stamps as 0).
#[derive(Clone, Copy, Serialize)]
struct Stamp {
    sec: i64,
    nsec: i64,
}

impl Stamp {
    fn of(stamp_ns: i64) -> Self {
        let ns = stamp_ns.max(0);
        Self { sec: ns / 1_000_000_000, nsec: ns % 1_000_000_000 }
    }
}

/// Numbers, non-finite ones as `null`.
struct Finite<'a>(&'a [f64]);

impl Serialize for Finite<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> core::result::Result<S::Ok, S::Error> {
        s.collect_seq(self.0.iter().map(|&v| fin(v)))
    }
}

#[derive(Serialize)]
struct LocationFix {
    timestamp: Stamp,
    frame_id: &'static str,
    latitude: Option<f64>,
    longitude: Option<f64>,
    altitude: Option<f64>,
    position_covariance: [f64; 9],
    position_covariance_type: u8,
}

#[derive(Serialize)]
struct Xyz {
    x: Option<f64>,
    y: Option<f64>,
    z: f64,
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: Option<f64>,
    w: Option<f64>,
}

#[derive(Serialize)]
struct Pose {
    position: Xyz,
    orientation: Quaternion,
}

#[derive(Serialize)]
struct PoseInFrame {
    timestamp: Stamp,
    frame_id: &'static str,
    pose: Pose,
}

#[derive(Serialize)]
struct EstimateJson<'a> {
    timestamp: Stamp,
    stamp_ns: i64,
    filter: &'a str,
    lat_deg: Option<f64>,
    lon_deg: Option<f64>,
    alt_m: Option<f64>,
    east_m: Option<f64>,
    north_m: Option<f64>,
    yaw_rad: Option<f64>,
    speed_mps: Option<f64>,
    yaw_rate_radps: Option<f64>,
    state_names: &'a [&'a str],
    state: Finite<'a>,
    covariance_diagonal: Finite<'a>,
    gnss_used: bool,
    nis: Option<f64>,
}

/// Writes estimates of one or more filters to a Foxglove MCAP file (zstd chunks, JSON).
pub struct FoxgloveWriter {
    file: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    schemas: [u16; 3],
    /// filter name (or `<filter>/forward`) -> channel ids (location, pose, estimate)
    channels: BTreeMap<String, [u16; 3]>,
    /// The `/wsnav/events` channel, once written to.
    log_channel: Option<u16>,
    buf: Vec<u8>,
}

impl core::fmt::Debug for FoxgloveWriter {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("FoxgloveWriter").field("file", &self.file).finish_non_exhaustive()
    }
}

impl FoxgloveWriter {
    /// Create (truncate) `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let file = path.as_ref().to_path_buf();
        let f = File::create(&file).map_err(|source| Error::Io {
            file: file.clone(),
            action: "create",
            source,
        })?;
        Self::new(&file, f)
    }

    /// Write into `f` (named `file` in errors).
    pub fn new(file: &Path, f: File) -> Result<Self> {
        let file = file.to_path_buf();
        let err = |e: mcap::McapError| Error::Write { file: file.clone(), topic: None, what: e.to_string() };
        let mut writer = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("wsnav-io/", env!("CARGO_PKG_VERSION"), "; mcap-rust"))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::with_capacity(1 << 20, f))
            .map_err(err)?;
        let mut schemas = [0u16; 3];
        for (slot, (name, text)) in schemas.iter_mut().zip([
            ("foxglove.LocationFix", LOCATION_FIX_SCHEMA),
            ("foxglove.PoseInFrame", POSE_IN_FRAME_SCHEMA),
            ("wsnav.Estimate", ESTIMATE_SCHEMA),
        ]) {
            *slot = writer.add_schema(name, "jsonschema", text.as_bytes()).map_err(err)?;
        }
        Ok(Self {
            file,
            writer,
            schemas,
            channels: BTreeMap::new(),
            log_channel: None,
            buf: Vec::with_capacity(1024),
        })
    }

    fn channels_of(&mut self, filter: &str) -> Result<[u16; 3]> {
        if let Some(ids) = self.channels.get(filter) {
            return Ok(*ids);
        }
        let mut ids = [0u16; 3];
        for (i, leaf) in ["location", "pose", "estimate"].into_iter().enumerate() {
            let topic = format!("/wsnav/{filter}/{leaf}");
            ids[i] =
                self.writer.add_channel(self.schemas[i], &topic, "json", &BTreeMap::new()).map_err(|e| {
                    Error::Write { file: self.file.clone(), topic: Some(topic.clone()), what: e.to_string() }
                })?;
        }
        self.channels.insert(filter.to_owned(), ids);
        Ok(ids)
    }

    /// Write one estimate of `filter` (a topic-safe name such as `wheelspeed` or `gyro`) on its
    /// three channels.
    pub fn write(&mut self, filter: &str, o: &Output) -> Result<()> {
        self.write_on(filter, filter, o)
    }

    /// Write one forward-pass estimate of `filter` beside the smoothed ones: on
    /// `/wsnav/<filter>/forward/{location,pose,estimate}`.
    pub fn write_forward(&mut self, filter: &str, o: &Output) -> Result<()> {
        let key = format!("{filter}/forward");
        self.write_on(&key, filter, o)
    }

    /// Write a `foxglove.Log` message on `/wsnav/events` (`name` the process or filter).
    pub fn write_log(&mut self, stamp_ns: i64, level: LogLevel, name: &str, message: &str) -> Result<()> {
        let write_err = |file: &PathBuf, e: &dyn core::fmt::Display| Error::Write {
            file: file.clone(),
            topic: Some("/wsnav/events".to_owned()),
            what: e.to_string(),
        };
        let id = if let Some(id) = self.log_channel {
            id
        } else {
            let schema = self
                .writer
                .add_schema("foxglove.Log", "jsonschema", LOG_SCHEMA.as_bytes())
                .map_err(|e| write_err(&self.file, &e))?;
            let id = self
                .writer
                .add_channel(schema, "/wsnav/events", "json", &BTreeMap::new())
                .map_err(|e| write_err(&self.file, &e))?;
            self.log_channel = Some(id);
            id
        };
        let level = match level {
            LogLevel::Info => 2,
            LogLevel::Warning => 3,
        };
        let value = json!({
            "timestamp": timestamp(stamp_ns),
            "level": level,
            "message": message,
            "name": name,
            "file": "",
            "line": 0,
        });
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, &value).map_err(|e| write_err(&self.file, &e))?;
        let log_time = u64::try_from(stamp_ns).unwrap_or(0);
        let header =
            mcap::records::MessageHeader { channel_id: id, sequence: 0, log_time, publish_time: log_time };
        self.writer.write_to_known_channel(&header, &self.buf).map_err(|e| write_err(&self.file, &e))
    }

    fn write_on(&mut self, key: &str, filter: &str, o: &Output) -> Result<()> {
        let ids = self.channels_of(key)?;
        let (e, p) = (&o.estimate, &o.position);
        let t = Stamp::of(e.stamp_ns);
        let log_time = u64::try_from(e.stamp_ns).unwrap_or(0);
        let var = |s: f64| if s.is_finite() && s > 0.0 { s * s } else { 0.0 };
        let (ve, vn) = (var(e.sigma_east_north_m[0]), var(e.sigma_east_north_m[1]));
        let half = e.yaw_rad / 2.0;
        let location = LocationFix {
            timestamp: t,
            frame_id: "enu",
            latitude: fin(p.lat_deg),
            longitude: fin(p.lon_deg),
            altitude: fin(p.alt_m),
            position_covariance: [ve, 0.0, 0.0, 0.0, vn, 0.0, 0.0, 0.0, 4.0 * ve.max(vn)],
            position_covariance_type: if ve > 0.0 && vn > 0.0 { 2 } else { 0 },
        };
        let pose = PoseInFrame {
            timestamp: t,
            frame_id: "enu",
            pose: Pose {
                position: Xyz { x: fin(e.east_m), y: fin(e.north_m), z: 0.0 },
                orientation: Quaternion { x: 0.0, y: 0.0, z: fin(half.sin()), w: fin(half.cos()) },
            },
        };
        let estimate = EstimateJson {
            timestamp: t,
            stamp_ns: e.stamp_ns,
            filter,
            lat_deg: fin(p.lat_deg),
            lon_deg: fin(p.lon_deg),
            alt_m: fin(p.alt_m),
            east_m: fin(e.east_m),
            north_m: fin(e.north_m),
            yaw_rad: fin(e.yaw_rad),
            speed_mps: fin(e.speed_mps),
            yaw_rate_radps: fin(e.yaw_rate_radps),
            state_names: e.state_names,
            state: Finite(o.state.state()),
            covariance_diagonal: Finite(o.state.variances()),
            gnss_used: e.gnss_used,
            nis: o.nis.and_then(fin),
        };
        for (i, &channel_id) in ids.iter().enumerate() {
            self.buf.clear();
            let written = match i {
                0 => serde_json::to_writer(&mut self.buf, &location),
                1 => serde_json::to_writer(&mut self.buf, &pose),
                _ => serde_json::to_writer(&mut self.buf, &estimate),
            };
            written.map_err(|e| Error::Write {
                file: self.file.clone(),
                topic: Some(format!("/wsnav/{filter}")),
                what: e.to_string(),
            })?;
            let header =
                mcap::records::MessageHeader { channel_id, sequence: 0, log_time, publish_time: log_time };
            self.writer.write_to_known_channel(&header, &self.buf).map_err(|e| Error::Write {
                file: self.file.clone(),
                topic: Some(format!("/wsnav/{filter}")),
                what: e.to_string(),
            })?;
        }
        Ok(())
    }

    /// Write the summary and close the file.
    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().map_err(|e| Error::Write {
            file: self.file.clone(),
            topic: None,
            what: e.to_string(),
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_are_valid_json() {
        for s in [LOCATION_FIX_SCHEMA, POSE_IN_FRAME_SCHEMA, ESTIMATE_SCHEMA] {
            let v: Value = serde_json::from_str(s).unwrap();
            assert_eq!(v["type"], "object");
        }
    }
}
