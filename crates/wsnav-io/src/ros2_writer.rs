//! [`Ros2LogWriter`]: measurements to a ROS 2 MCAP log as rosbag2 writes one (profile `ros2`,
//! schema encoding `ros2msg` with the concatenated definitions, message encoding `cdr`, zstd
//! chunks, log time = publish time = header stamp). Streaming: memory stays flat.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use wsnav_core::measurement::{Measurement, Stamped, WheelSample};

use crate::cdr::{CdrWriter, Endian};
use crate::decode::{DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT, Time};
use crate::schema::{MESSAGE_ENCODING, MessageType, SCHEMA_ENCODING};
use crate::{Error, Result};

/// Topic of the wheel encoders.
pub const WHEELS_TOPIC: &str = "/joint_states";
/// Topic of the GNSS fixes.
pub const GNSS_FIX_TOPIC: &str = "/gps/fix";
/// Topic of the GNSS velocities.
pub const GNSS_VELOCITY_TOPIC: &str = "/gps/fix_velocity";
/// Topic of the IMU.
pub const IMU_TOPIC: &str = "/imu/data";

/// QoS profile rosbag2 stores with each channel (reliable, volatile, keep last).
const QOS_PROFILE: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";

/// Writes a ROS 2 MCAP log. Call [`Ros2LogWriter::finish`] to write the summary; a writer
/// dropped without it leaves a file without summary (still readable by [`crate::McapSource`]).
pub struct Ros2LogWriter {
    file: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// Channel id and message count for wheels, fix, velocity, imu.
    channels: [Option<(u16, u32)>; 4],
    buf: Vec<u8>,
    frame_id: String,
}

impl core::fmt::Debug for Ros2LogWriter {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Ros2LogWriter").field("file", &self.file).finish_non_exhaustive()
    }
}

impl Ros2LogWriter {
    /// Create (truncate) `path` and write the MCAP header.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let file = path.as_ref().to_path_buf();
        let f = File::create(&file).map_err(|source| Error::Io {
            file: file.clone(),
            action: "create",
            source,
        })?;
        Self::new(&file, f)
    }

    /// Write into `f` (named `file` in errors) and write the MCAP header.
    pub fn new(file: &Path, f: File) -> Result<Self> {
        let file = file.to_path_buf();
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("wsnav-io/", env!("CARGO_PKG_VERSION"), "; mcap-rust"))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(768 * 1024))
            .create(BufWriter::with_capacity(1 << 20, f))
            .map_err(|e| Error::Write { file: file.clone(), topic: None, what: e.to_string() })?;
        Ok(Self { file, writer, channels: [None; 4], buf: Vec::with_capacity(256), frame_id: String::new() })
    }

    fn channel(&mut self, slot: usize) -> Result<u16> {
        if let Some((id, _)) = self.channels[slot] {
            return Ok(id);
        }
        let (topic, kind) = SLOTS[slot];
        let err = |e: mcap::McapError| Error::Write {
            file: self.file.clone(),
            topic: Some(topic.into()),
            what: e.to_string(),
        };
        let schema = self
            .writer
            .add_schema(kind.name(), SCHEMA_ENCODING, kind.definition().as_bytes())
            .map_err(err)?;
        let metadata = BTreeMap::from([("offered_qos_profiles".to_owned(), QOS_PROFILE.to_owned())]);
        let id = self.writer.add_channel(schema, topic, MESSAGE_ENCODING, &metadata).map_err(err)?;
        self.channels[slot] = Some((id, 0));
        Ok(id)
    }

    /// Write one measurement on its topic (wheels on `/joint_states`, fixes on `/gps/fix`,
    /// velocities on `/gps/fix_velocity`, gyro rates on `/imu/data`). The stamp must not be
    /// negative (MCAP log times are unsigned).
    pub fn write(&mut self, m: &Stamped<Measurement>) -> Result<()> {
        let slot = match m.value {
            Measurement::Wheels(_) => 0,
            Measurement::GnssFix(_) => 1,
            Measurement::GnssVelocity(_) | Measurement::GnssSpeed(_) => 2,
            Measurement::Gyro { .. } => 3,
        };
        let topic = SLOTS[slot].0;
        let Ok(log_time) = u64::try_from(m.stamp_ns) else {
            return Err(Error::Write {
                file: self.file.clone(),
                topic: Some(topic.into()),
                what: format!("negative stamp {} ns", m.stamp_ns),
            });
        };
        let channel_id = self.channel(slot)?;
        let mut w = CdrWriter::with_buffer(core::mem::take(&mut self.buf), Endian::Little);
        let t = Time::from_ns(m.stamp_ns);
        w.i32(t.sec);
        w.u32(t.nanosec);
        // A speed without a course is a body-frame velocity, as a receiver in the car gives it.
        w.string(if matches!(m.value, Measurement::GnssSpeed(_)) { "base_link" } else { &self.frame_id });
        encode_body(&mut w, &m.value);
        self.buf = w.into_bytes();
        let entry = self.channels[slot].as_mut().map_or(0, |(_, n)| {
            *n = n.wrapping_add(1);
            *n
        });
        let header =
            mcap::records::MessageHeader { channel_id, sequence: entry, log_time, publish_time: log_time };
        self.writer.write_to_known_channel(&header, &self.buf).map_err(|e| Error::Write {
            file: self.file.clone(),
            topic: Some(topic.into()),
            what: e.to_string(),
        })
    }

    /// Write an MCAP metadata record `name` with `entries` (indexed in the summary), e.g. the
    /// `vehicle` record with its `id` that `wsnav-cli run --calibration-dir` reads.
    pub fn write_metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> Result<()> {
        let record = mcap::records::Metadata { name: name.to_owned(), metadata: entries.clone() };
        self.writer.write_metadata(&record).map_err(|e| Error::Write {
            file: self.file.clone(),
            topic: None,
            what: format!("metadata '{name}': {e}"),
        })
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

const SLOTS: [(&str, MessageType); 4] = [
    (WHEELS_TOPIC, MessageType::JointState),
    (GNSS_FIX_TOPIC, MessageType::NavSatFix),
    (GNSS_VELOCITY_TOPIC, MessageType::TwistWithCovarianceStamped),
    (IMU_TOPIC, MessageType::Imu),
];

fn square_or_zero(sigma: f64) -> f64 {
    if sigma.is_finite() && sigma > 0.0 { sigma * sigma } else { 0.0 }
}

/// A twist with covariance: linear `(x, y, 0)`, no angular part, `sigma` on the linear axes.
fn encode_twist(w: &mut CdrWriter, x: f64, y: f64, sigma: f64) {
    for v in [x, y, 0.0, 0.0, 0.0, 0.0] {
        w.f64(v);
    }
    let s = square_or_zero(sigma);
    let mut cov = [0.0; 36];
    cov[0] = s;
    cov[7] = s;
    cov[14] = s;
    w.f64_array(&cov);
}

/// The message body after the header.
fn encode_body(w: &mut CdrWriter, m: &Measurement) {
    match *m {
        Measurement::Wheels(sample) => {
            w.string_sequence(&[DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT]);
            match sample {
                WheelSample::Angles { left_rad, right_rad } => {
                    w.f64_sequence(&[left_rad, right_rad]);
                    w.f64_sequence(&[]);
                }
                // Speeds are written as they are: read them back with `wheel_velocity_unit = "mps"`.
                WheelSample::Rates { left_radps: left, right_radps: right }
                | WheelSample::Speeds { left_mps: left, right_mps: right } => {
                    w.f64_sequence(&[]);
                    w.f64_sequence(&[left, right]);
                }
            }
            w.f64_sequence(&[]);
        }
        Measurement::GnssFix(fix) => {
            w.i8(0); // STATUS_FIX
            w.u16(1); // SERVICE_GPS
            w.f64(fix.position.lat_deg);
            w.f64(fix.position.lon_deg);
            w.f64(fix.position.alt_m);
            let (e, n) = (square_or_zero(fix.sigma_east_m), square_or_zero(fix.sigma_north_m));
            let known = e > 0.0 && n > 0.0;
            // Vertical: twice the larger horizontal sigma, as receivers typically report.
            let up = 4.0 * e.max(n);
            let mut cov = [0.0; 9];
            if known {
                cov[0] = e;
                cov[4] = n;
                cov[8] = up;
            }
            w.f64_array(&cov);
            w.u8(if known { 2 } else { 0 }); // DIAGONAL_KNOWN or UNKNOWN
        }
        Measurement::GnssVelocity(v) => encode_twist(w, v.east_mps, v.north_mps, v.sigma_mps),
        Measurement::GnssSpeed(v) => encode_twist(w, v.speed_mps, 0.0, v.sigma_mps),
        Measurement::Gyro { yaw_rate_radps } => {
            w.f64_array(&[0.0, 0.0, 0.0, 1.0]);
            let mut no_orientation = [0.0; 9];
            no_orientation[0] = -1.0;
            w.f64_array(&no_orientation);
            w.f64_array(&[0.0, 0.0, yaw_rate_radps]);
            w.f64_array(&[0.0; 9]);
            w.f64_array(&[0.0; 3]);
            w.f64_array(&[0.0; 9]);
        }
    }
}
