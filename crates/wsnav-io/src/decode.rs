//! The one module that knows ROS 2 message layouts: CDR bytes to typed messages (and back), and
//! typed messages to the core's [`Measurement`]s.
//!
//! Measurement time is the header stamp: `stamp_ns = sec * 1e9 + nanosec`.

use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssSpeed, GnssVelocity, Measurement, Stamped};

use crate::cdr::{CdrError, CdrReader, CdrWriter, Endian};
pub use crate::reason::{DecodeError, velocity_frame_problem};
use crate::schema::MessageType;

mod fixed;
pub use fixed::ChannelDecoder;
use fixed::{JointOffsets, SampleKind};

/// Default name of the rear-left wheel joint.
pub const DEFAULT_LEFT_JOINT: &str = "rear_left_wheel_joint";
/// Default name of the rear-right wheel joint.
pub const DEFAULT_RIGHT_JOINT: &str = "rear_right_wheel_joint";

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds in the second, `0..1e9`.
    pub nanosec: u32,
}

impl Time {
    /// The time in integer nanoseconds.
    pub fn to_ns(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// The time of `stamp_ns` (seconds saturate at the i32 range).
    pub fn from_ns(stamp_ns: i64) -> Self {
        let sec = stamp_ns.div_euclid(1_000_000_000);
        let nanosec = stamp_ns.rem_euclid(1_000_000_000) as u32;
        Self { sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32, nanosec }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// Measurement time.
    pub stamp: Time,
    /// Frame of the data.
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointState {
    /// Header.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions (rad), empty or one per name.
    pub position: Vec<f64>,
    /// Velocities (rad/s), empty or one per name.
    pub velocity: Vec<f64>,
    /// Efforts (N m), empty or one per name.
    pub effort: Vec<f64>,
}

/// `sensor_msgs/msg/NavSatStatus`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NavSatStatus {
    /// Fix status: -1 no fix, 0 fix, 1 SBAS, 2 GBAS.
    pub status: i8,
    /// Service bit mask: 1 GPS, 2 GLONASS, 4 COMPASS, 8 GALILEO.
    pub service: u16,
}

/// `sensor_msgs/msg/NavSatFix`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NavSatFix {
    /// Header.
    pub header: Header,
    /// Fix status.
    pub status: NavSatStatus,
    /// Latitude (deg).
    pub latitude: f64,
    /// Longitude (deg).
    pub longitude: f64,
    /// Altitude above the WGS-84 ellipsoid (m).
    pub altitude: f64,
    /// Position covariance (m^2), ENU, row major.
    pub position_covariance: [f64; 9],
    /// 0 unknown, 1 approximated, 2 diagonal known, 3 known.
    pub position_covariance_type: u8,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Linear velocity (m/s).
    pub linear: Vector3,
    /// Angular velocity (rad/s).
    pub angular: Vector3,
}

/// `geometry_msgs/msg/TwistWithCovarianceStamped` (the `TwistWithCovariance` flattened in).
#[derive(Clone, Debug, PartialEq)]
pub struct TwistWithCovarianceStamped {
    /// Header.
    pub header: Header,
    /// The twist.
    pub twist: Twist,
    /// Row-major 6x6 covariance over (x, y, z, rot x, rot y, rot z).
    pub covariance: [f64; 36],
}

/// `geometry_msgs/msg/TwistStamped`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TwistStamped {
    /// Header.
    pub header: Header,
    /// The twist.
    pub twist: Twist,
}

/// `sensor_msgs/msg/Imu`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Imu {
    /// Header.
    pub header: Header,
    /// Orientation.
    pub orientation: Quaternion,
    /// Orientation covariance; element 0 = -1 means "no orientation".
    pub orientation_covariance: [f64; 9],
    /// Angular velocity (rad/s).
    pub angular_velocity: Vector3,
    /// Angular velocity covariance.
    pub angular_velocity_covariance: [f64; 9],
    /// Linear acceleration (m/s^2).
    pub linear_acceleration: Vector3,
    /// Linear acceleration covariance.
    pub linear_acceleration_covariance: [f64; 9],
}

fn read_time(r: &mut CdrReader<'_>) -> Result<Time, CdrError> {
    Ok(Time { sec: r.i32("header.stamp.sec")?, nanosec: r.u32("header.stamp.nanosec")? })
}

fn read_header(r: &mut CdrReader<'_>) -> Result<Header, CdrError> {
    let stamp = read_time(r)?;
    Ok(Header { stamp, frame_id: r.string("header.frame_id")?.to_owned() })
}

/// Reads the header stamp and skips the frame id, without allocation.
fn read_header_stamp(r: &mut CdrReader<'_>) -> Result<Time, CdrError> {
    let stamp = read_time(r)?;
    r.string_bytes("header.frame_id")?;
    Ok(stamp)
}

fn write_header(w: &mut CdrWriter, h: &Header) {
    w.i32(h.stamp.sec);
    w.u32(h.stamp.nanosec);
    w.string(&h.frame_id);
}

fn read_vector3(r: &mut CdrReader<'_>, field: &'static str) -> Result<Vector3, CdrError> {
    Ok(Vector3 { x: r.f64(field)?, y: r.f64(field)?, z: r.f64(field)? })
}

fn write_vector3(w: &mut CdrWriter, v: &Vector3) {
    w.f64(v.x);
    w.f64(v.y);
    w.f64(v.z);
}

fn read_twist(r: &mut CdrReader<'_>) -> Result<Twist, CdrError> {
    Ok(Twist { linear: read_vector3(r, "twist.linear")?, angular: read_vector3(r, "twist.angular")? })
}

fn write_twist(w: &mut CdrWriter, t: &Twist) {
    write_vector3(w, &t.linear);
    write_vector3(w, &t.angular);
}

impl JointState {
    /// Decode a CDR payload.
    pub fn decode(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let header = read_header(&mut r)?;
        let name = r.string_sequence("name")?.into_iter().map(str::to_owned).collect();
        Ok(Self {
            header,
            name,
            position: r.f64_sequence("position")?,
            velocity: r.f64_sequence("velocity")?,
            effort: r.f64_sequence("effort")?,
        })
    }

    /// Encode as a CDR payload.
    pub fn encode(&self, endian: Endian) -> Vec<u8> {
        let mut w = CdrWriter::new(endian);
        write_header(&mut w, &self.header);
        w.string_sequence(&self.name);
        w.f64_sequence(&self.position);
        w.f64_sequence(&self.velocity);
        w.f64_sequence(&self.effort);
        w.into_bytes()
    }
}

impl NavSatFix {
    /// Decode a CDR payload.
    pub fn decode(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        Ok(Self {
            header: read_header(&mut r)?,
            status: NavSatStatus { status: r.i8("status.status")?, service: r.u16("status.service")? },
            latitude: r.f64("latitude")?,
            longitude: r.f64("longitude")?,
            altitude: r.f64("altitude")?,
            position_covariance: r.f64_array("position_covariance")?,
            position_covariance_type: r.u8("position_covariance_type")?,
        })
    }

    /// Encode as a CDR payload.
    pub fn encode(&self, endian: Endian) -> Vec<u8> {
        let mut w = CdrWriter::new(endian);
        write_header(&mut w, &self.header);
        w.i8(self.status.status);
        w.u16(self.status.service);
        w.f64(self.latitude);
        w.f64(self.longitude);
        w.f64(self.altitude);
        w.f64_array(&self.position_covariance);
        w.u8(self.position_covariance_type);
        w.into_bytes()
    }
}

impl TwistWithCovarianceStamped {
    /// Decode a CDR payload.
    pub fn decode(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        Ok(Self {
            header: read_header(&mut r)?,
            twist: read_twist(&mut r)?,
            covariance: r.f64_array("twist.covariance")?,
        })
    }

    /// Encode as a CDR payload.
    pub fn encode(&self, endian: Endian) -> Vec<u8> {
        let mut w = CdrWriter::new(endian);
        write_header(&mut w, &self.header);
        write_twist(&mut w, &self.twist);
        w.f64_array(&self.covariance);
        w.into_bytes()
    }
}

impl TwistStamped {
    /// Decode a CDR payload.
    pub fn decode(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        Ok(Self { header: read_header(&mut r)?, twist: read_twist(&mut r)? })
    }

    /// Encode as a CDR payload.
    pub fn encode(&self, endian: Endian) -> Vec<u8> {
        let mut w = CdrWriter::new(endian);
        write_header(&mut w, &self.header);
        write_twist(&mut w, &self.twist);
        w.into_bytes()
    }
}

impl Imu {
    /// Decode a CDR payload.
    pub fn decode(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let header = read_header(&mut r)?;
        let f = "orientation";
        let orientation = Quaternion { x: r.f64(f)?, y: r.f64(f)?, z: r.f64(f)?, w: r.f64(f)? };
        Ok(Self {
            header,
            orientation,
            orientation_covariance: r.f64_array("orientation_covariance")?,
            angular_velocity: read_vector3(&mut r, "angular_velocity")?,
            angular_velocity_covariance: r.f64_array("angular_velocity_covariance")?,
            linear_acceleration: read_vector3(&mut r, "linear_acceleration")?,
            linear_acceleration_covariance: r.f64_array("linear_acceleration_covariance")?,
        })
    }

    /// Encode as a CDR payload.
    pub fn encode(&self, endian: Endian) -> Vec<u8> {
        let mut w = CdrWriter::new(endian);
        write_header(&mut w, &self.header);
        let q = &self.orientation;
        for v in [q.x, q.y, q.z, q.w] {
            w.f64(v);
        }
        w.f64_array(&self.orientation_covariance);
        write_vector3(&mut w, &self.angular_velocity);
        w.f64_array(&self.angular_velocity_covariance);
        write_vector3(&mut w, &self.linear_acceleration);
        w.f64_array(&self.linear_acceleration_covariance);
        w.into_bytes()
    }
}

/// `can_msgs/msg/Frame`: one CAN frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CanFrame {
    /// Header (the stamp is the frame's time).
    pub header: Header,
    /// Identifier (11 or 29 bits; `is_extended` tells which).
    pub id: u32,
    /// A remote (RTR) frame.
    pub is_rtr: bool,
    /// A 29-bit identifier.
    pub is_extended: bool,
    /// An error frame.
    pub is_error: bool,
    /// Data length (0..=8).
    pub dlc: u8,
    /// Data bytes (the first `dlc` are the frame's).
    pub data: [u8; 8],
}

impl CanFrame {
    /// Decode a CDR payload.
    pub fn decode(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let header = read_header(&mut r)?;
        let id = r.u32("id")?;
        let (is_rtr, is_extended, is_error) =
            (r.bool("is_rtr")?, r.bool("is_extended")?, r.bool("is_error")?);
        let dlc = r.u8("dlc")?;
        let mut data = [0u8; 8];
        for b in &mut data {
            *b = r.u8("data")?;
        }
        Ok(Self { header, id, is_rtr, is_extended, is_error, dlc, data })
    }

    /// Encode as a CDR payload.
    pub fn encode(&self, endian: Endian) -> Vec<u8> {
        let mut w = CdrWriter::new(endian);
        write_header(&mut w, &self.header);
        w.u32(self.id);
        w.bool(self.is_rtr);
        w.bool(self.is_extended);
        w.bool(self.is_error);
        w.u8(self.dlc);
        for &b in &self.data {
            w.u8(b);
        }
        w.into_bytes()
    }
}

/// Decode a `can_msgs/msg/Frame` payload through a [`crate::can::CanDecoder`]: its header
/// stamp, its identifier (bit 31 set for an extended one) and up to two measurements (none for
/// frames the decoder does not read, remote and error frames). A `dlc` over 8 is an error.
pub fn can_measurements(
    payload: &[u8],
    decoder: &mut crate::can::CanDecoder,
) -> Result<(i64, u32, [Option<Measurement>; 2]), DecodeError> {
    let f = CanFrame::decode(payload)?;
    let stamp = stamp_ns(f.header.stamp)?;
    let id = if f.is_extended { (f.id & 0x1FFF_FFFF) | crate::can::EXTENDED_FLAG } else { f.id };
    if f.is_rtr || f.is_error || !decoder.wants(id) {
        return Ok((stamp, id, [None, None]));
    }
    if f.dlc > 8 {
        return Err(DecodeError::Can(crate::can::CanError::BadFrame {
            id,
            what: format!("dlc {} is over the 8 data bytes of can_msgs/msg/Frame", f.dlc),
        }));
    }
    Ok((stamp, id, decoder.decode(id, &f.data[..usize::from(f.dlc)])?))
}

impl From<crate::can::CanError> for DecodeError {
    fn from(e: crate::can::CanError) -> Self {
        Self::Can(e)
    }
}

/// Which JointState field the wheel samples come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WheelField {
    /// `position` when it is non-empty, else `velocity`.
    #[default]
    Auto,
    /// Always `position` (wheel angles).
    Position,
    /// Always `velocity` (wheel rates).
    Velocity,
}

/// What a JointState `velocity` holds (the `[input] wheel_velocity_unit` key).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WheelVelocityUnit {
    /// Wheel rates (rad/s), decoded as [`WheelSample::Rates`].
    #[default]
    Radps,
    /// Wheel speeds over ground (m/s), as CAN wheel-speed signals are, decoded as
    /// [`WheelSample::Speeds`] (the filters take them at the configured nominal radius).
    Mps,
}

/// A body axis of the IMU.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Axis {
    /// x.
    X,
    /// y.
    Y,
    /// z.
    #[default]
    Z,
}

/// Which IMU angular-velocity component is the vehicle's yaw rate (counter-clockwise positive).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ImuAxis {
    /// The component.
    pub axis: Axis,
    /// True when the component points down (yaw rate = minus the component).
    pub negate: bool,
}

impl core::str::FromStr for ImuAxis {
    type Err = String;

    /// `x`, `y`, `z`, optionally with a `+` or `-` sign: `-z` for an upside-down IMU.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        let (negate, rest) = match t.as_bytes().first() {
            Some(b'-') => (true, &t[1..]),
            Some(b'+') => (false, &t[1..]),
            _ => (false, t),
        };
        let axis = match rest {
            "x" | "X" => Axis::X,
            "y" | "Y" => Axis::Y,
            "z" | "Z" => Axis::Z,
            _ => return Err(format!("IMU axis '{s}' is not one of x, y, z, -x, -y, -z")),
        };
        Ok(Self { axis, negate })
    }
}

/// What the `frame_id` of a GNSS velocity means (the `[topics] gnss_velocity_frame` key).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VelocityFrame {
    /// `linear.x` east, `linear.y` north (m/s).
    Enu,
    /// A body frame (`linear.x` forward): the vector's magnitude is a speed, with no course.
    Body,
}

impl VelocityFrame {
    /// The frame a `frame_id` names: ENU-like world frames (empty, `map`, `odom`, `enu`,
    /// `world`, and the GNSS receiver frames `gps`, `gnss`, `navsat` in which the ROS GNSS
    /// drivers publish east/north velocities), body frames (`base_link`, `base_footprint`,
    /// `body`, `vehicle`), or `None` for anything else. A leading `/` and a tf prefix
    /// (`car1/base_link`) are ignored; case matters.
    pub fn of_frame_id(frame_id: &str) -> Option<Self> {
        let name = frame_id.rsplit('/').next().unwrap_or("");
        match name {
            "" | "map" | "odom" | "enu" | "world" | "gps" | "gnss" | "navsat" | "gps_link" | "gnss_link" => {
                Some(Self::Enu)
            }
            "base_link" | "base_footprint" | "body" | "vehicle" => Some(Self::Body),
            _ => None,
        }
    }
}

impl core::str::FromStr for VelocityFrame {
    type Err = String;

    /// `enu` or `body`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "enu" => Ok(Self::Enu),
            "body" => Ok(Self::Body),
            _ => Err(format!("gnss_velocity_frame must be \"enu\" or \"body\", not {s:?}")),
        }
    }
}

/// How ROS messages become measurements.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DecodeConfig {
    /// Rear-left wheel joint name.
    pub left_joint: String,
    /// Rear-right wheel joint name.
    pub right_joint: String,
    /// Which JointState field to use.
    pub wheel_field: WheelField,
    /// What the `velocity` field holds.
    pub wheel_velocity_unit: WheelVelocityUnit,
    /// The IMU yaw axis.
    pub imu_axis: ImuAxis,
    /// What GNSS velocity frames are; `None` decides by `frame_id`
    /// ([`VelocityFrame::of_frame_id`]).
    pub velocity_frame: Option<VelocityFrame>,
    /// Wheel angles are published modulo 2 pi: the source unwraps them (`[joints] angle_wraps`).
    pub angle_wraps: bool,
}

impl Default for DecodeConfig {
    fn default() -> Self {
        Self {
            left_joint: DEFAULT_LEFT_JOINT.to_owned(),
            right_joint: DEFAULT_RIGHT_JOINT.to_owned(),
            wheel_field: WheelField::Auto,
            wheel_velocity_unit: WheelVelocityUnit::Radps,
            imu_axis: ImuAxis::default(),
            velocity_frame: None,
            angle_wraps: false,
        }
    }
}

fn stamp_ns(t: Time) -> Result<i64, DecodeError> {
    if t.nanosec >= 1_000_000_000 {
        return Err(DecodeError::BadStamp { nanosec: t.nanosec });
    }
    Ok(t.to_ns())
}

fn positive_finite(v: f64) -> Option<f64> {
    (v.is_finite() && v > 0.0).then_some(v)
}

/// Decode a message of type `kind` straight into a measurement, without allocating in the
/// common case.
pub fn measurement_from_cdr(
    kind: MessageType,
    payload: &[u8],
    config: &DecodeConfig,
) -> Result<Stamped<Measurement>, DecodeError> {
    match kind {
        MessageType::JointState => wheels_from_cdr(payload, config),
        MessageType::NavSatFix => {
            let m = NavSatFix::decode(payload)?;
            Ok(Stamped {
                stamp_ns: stamp_ns(m.header.stamp)?,
                value: Measurement::GnssFix(gnss_fix_from(&m)?),
            })
        }
        MessageType::TwistWithCovarianceStamped => {
            let m = TwistWithCovarianceStamped::decode(payload)?;
            let c = &m.covariance;
            let sigma_mps = match (positive_finite(c[0]), positive_finite(c[7])) {
                (Some(a), Some(b)) => f64::midpoint(a, b).sqrt(),
                _ => f64::NAN,
            };
            let value = velocity(&m.header.frame_id, m.twist.linear, sigma_mps, config)?;
            Ok(Stamped { stamp_ns: stamp_ns(m.header.stamp)?, value })
        }
        MessageType::TwistStamped => {
            let m = TwistStamped::decode(payload)?;
            let value = velocity(&m.header.frame_id, m.twist.linear, f64::NAN, config)?;
            Ok(Stamped { stamp_ns: stamp_ns(m.header.stamp)?, value })
        }
        MessageType::Imu => {
            let m = Imu::decode(payload)?;
            let w = m.angular_velocity;
            let v = match config.imu_axis.axis {
                Axis::X => w.x,
                Axis::Y => w.y,
                Axis::Z => w.z,
            };
            let yaw_rate_radps = if config.imu_axis.negate { -v } else { v };
            Ok(Stamped { stamp_ns: stamp_ns(m.header.stamp)?, value: Measurement::Gyro { yaw_rate_radps } })
        }
        MessageType::CanFrame => {
            let f = CanFrame::decode(payload)?;
            Err(DecodeError::Can(crate::can::CanError::BadFrame {
                id: f.id,
                what: "a can_msgs/msg/Frame gives measurements only through the [can] DBC mapping".into(),
            }))
        }
    }
}

/// A GNSS velocity by its frame: in an ENU frame east/north; in a body frame a speed (the
/// horizontal magnitude) with no course; anything else is [`DecodeError::UnknownVelocityFrame`],
/// unless the configuration says what it is.
fn velocity(
    frame_id: &str,
    linear: Vector3,
    sigma_mps: f64,
    config: &DecodeConfig,
) -> Result<Measurement, DecodeError> {
    match config.velocity_frame.or_else(|| VelocityFrame::of_frame_id(frame_id)) {
        Some(VelocityFrame::Enu) => {
            Ok(Measurement::GnssVelocity(GnssVelocity { east_mps: linear.x, north_mps: linear.y, sigma_mps }))
        }
        Some(VelocityFrame::Body) => {
            Ok(Measurement::GnssSpeed(GnssSpeed { speed_mps: linear.x.hypot(linear.y), sigma_mps }))
        }
        None => Err(DecodeError::UnknownVelocityFrame { frame: frame_id.to_owned() }),
    }
}

/// The GNSS fix of a NavSatFix: `status < 0` is an error (no fix); sigmas from the covariance
/// diagonal when its type is not UNKNOWN and the values are finite and positive, else NaN.
pub fn gnss_fix_from(m: &NavSatFix) -> Result<GnssFix, DecodeError> {
    if m.status.status < 0 {
        return Err(DecodeError::NoFix { status: m.status.status });
    }
    let sigma = |v: f64| {
        if m.position_covariance_type == 0 {
            f64::NAN
        } else {
            positive_finite(v).map_or(f64::NAN, f64::sqrt)
        }
    };
    Ok(GnssFix {
        position: Geodetic { lat_deg: m.latitude, lon_deg: m.longitude, alt_m: m.altitude },
        sigma_east_m: sigma(m.position_covariance[0]),
        sigma_north_m: sigma(m.position_covariance[4]),
    })
}

fn wheels_from_cdr(payload: &[u8], config: &DecodeConfig) -> Result<Stamped<Measurement>, DecodeError> {
    wheels_and_layout(payload, config).map(|(m, _)| m)
}

fn wheels_and_layout(
    payload: &[u8],
    config: &DecodeConfig,
) -> Result<(Stamped<Measurement>, JointOffsets), DecodeError> {
    let mut r = CdrReader::new(payload)?;
    let stamp = read_header_stamp(&mut r)?;
    let n = r.sequence_len("name", 5)?;
    let (mut left, mut right) = (None, None);
    for i in 0..n {
        let name = r.string_bytes("name")?;
        if left.is_none() && name == config.left_joint.as_bytes() {
            left = Some(i);
        } else if right.is_none() && name == config.right_joint.as_bytes() {
            right = Some(i);
        }
    }
    // A sequence's data, as payload offsets (the body starts after the 4-byte header).
    let mut data = |field| {
        let view = r.f64_sequence_view(field)?;
        let end = r.position() + 4;
        Ok::<_, CdrError>((view, (end - view.len() * 8, end)))
    };
    let (position, p) = data("position")?;
    let (velocity, v) = data("velocity")?;
    let (_, e) = data("effort")?;
    let (Some(li), Some(ri)) = (left, right) else {
        let joint = if left.is_none() { &config.left_joint } else { &config.right_joint };
        let names = JointState::decode(payload).map(|m| m.name).unwrap_or_default();
        return Err(DecodeError::NoJoint { joint: joint.clone(), names });
    };
    let use_position = match config.wheel_field {
        WheelField::Auto => !position.is_empty(),
        WheelField::Position => true,
        WheelField::Velocity => false,
    };
    let (field, values, at) =
        if use_position { ("position", position, p.0) } else { ("velocity", velocity, v.0) };
    if values.is_empty() {
        return Err(DecodeError::NoWheelValues { field });
    }
    if values.len() != n {
        return Err(DecodeError::LengthMismatch { field, len: values.len(), names: n });
    }
    let (l, rr) = (values.get(li).unwrap_or(f64::NAN), values.get(ri).unwrap_or(f64::NAN));
    let sample = match (use_position, config.wheel_velocity_unit) {
        (true, _) => SampleKind::Angles,
        (false, WheelVelocityUnit::Radps) => SampleKind::Rates,
        (false, WheelVelocityUnit::Mps) => SampleKind::Speeds,
    };
    let measurement =
        Stamped { stamp_ns: stamp_ns(stamp)?, value: Measurement::Wheels(sample.sample(l, rr)) };
    let offsets = JointOffsets {
        sequences: [p, v, e],
        left_at: at + li * 8,
        right_at: at + ri * 8,
        sample,
        endian: r.endian(),
    };
    Ok((measurement, offsets))
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact round trips are the point
mod tests {
    use super::*;
    use wsnav_core::measurement::WheelSample;

    pub(super) fn header(ns: i64) -> Header {
        Header { stamp: Time::from_ns(ns), frame_id: "base_link".into() }
    }

    pub(super) fn joints(position: Vec<f64>, velocity: Vec<f64>) -> JointState {
        JointState {
            header: header(1_500_000_001),
            name: vec![DEFAULT_LEFT_JOINT.into(), DEFAULT_RIGHT_JOINT.into()],
            position,
            velocity,
            effort: vec![],
        }
    }

    #[test]
    fn every_type_round_trips_in_both_endians() {
        let fix = NavSatFix {
            header: header(5),
            status: NavSatStatus { status: 0, service: 1 },
            latitude: 37.4,
            longitude: -122.1,
            altitude: 12.5,
            position_covariance: [1., 0., 0., 0., 4., 0., 0., 0., 9.],
            position_covariance_type: 2,
        };
        let mut cov = [0.0; 36];
        cov[0] = 0.01;
        cov[7] = 0.04;
        let twc = TwistWithCovarianceStamped {
            header: header(6),
            twist: Twist {
                linear: Vector3 { x: 1., y: 2., z: 3. },
                angular: Vector3 { x: 4., y: 5., z: 6. },
            },
            covariance: cov,
        };
        let ts = TwistStamped { header: header(7), twist: twc.twist };
        let imu = Imu {
            header: header(8),
            orientation: Quaternion { x: 0., y: 0., z: 0., w: 1. },
            orientation_covariance: [-1., 0., 0., 0., 0., 0., 0., 0., 0.],
            angular_velocity: Vector3 { x: 0.1, y: 0.2, z: 0.3 },
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration: Vector3 { x: 0., y: 0., z: 9.8 },
            linear_acceleration_covariance: [0.0; 9],
        };
        let js = joints(vec![1.0, 2.0], vec![]);
        for e in [Endian::Little, Endian::Big] {
            assert_eq!(NavSatFix::decode(&fix.encode(e)).unwrap(), fix);
            assert_eq!(TwistWithCovarianceStamped::decode(&twc.encode(e)).unwrap(), twc);
            assert_eq!(TwistStamped::decode(&ts.encode(e)).unwrap(), ts);
            assert_eq!(Imu::decode(&imu.encode(e)).unwrap(), imu);
            assert_eq!(JointState::decode(&js.encode(e)).unwrap(), js);
        }
    }

    #[test]
    fn truncation_at_every_length_is_an_error() {
        let payloads = [
            joints(vec![1.0, 2.0], vec![3.0, 4.0]).encode(Endian::Little),
            NavSatFix { header: header(1), ..Default::default() }.encode(Endian::Big),
            Imu { header: header(1), ..Default::default() }.encode(Endian::Little),
        ];
        let cfg = DecodeConfig::default();
        for (p, kind) in
            payloads.iter().zip([MessageType::JointState, MessageType::NavSatFix, MessageType::Imu])
        {
            assert!(measurement_from_cdr(kind, p, &cfg).is_ok());
            for cut in 0..p.len() {
                assert!(measurement_from_cdr(kind, &p[..cut], &cfg).is_err(), "{kind:?} cut at {cut}");
            }
        }
        let p =
            TwistWithCovarianceStamped { header: header(1), twist: Twist::default(), covariance: [0.0; 36] }
                .encode(Endian::Little);
        for cut in 0..p.len() {
            assert!(TwistWithCovarianceStamped::decode(&p[..cut]).is_err());
        }
        let p = joints(vec![1.0, 2.0], vec![]).encode(Endian::Little);
        for cut in 0..p.len() {
            assert!(JointState::decode(&p[..cut]).is_err());
        }
    }

    #[test]
    fn joint_state_maps_to_angles_rates_or_speeds() {
        let cfg = DecodeConfig::default();
        let m = measurement_from_cdr(
            MessageType::JointState,
            &joints(vec![1.0, 2.0], vec![3.0, 4.0]).encode(Endian::Little),
            &cfg,
        )
        .unwrap();
        assert_eq!(m.stamp_ns, 1_500_000_001);
        assert_eq!(m.value, Measurement::Wheels(WheelSample::Angles { left_rad: 1.0, right_rad: 2.0 }));
        let m = measurement_from_cdr(
            MessageType::JointState,
            &joints(vec![], vec![3.0, 4.0]).encode(Endian::Big),
            &cfg,
        )
        .unwrap();
        assert_eq!(m.value, Measurement::Wheels(WheelSample::Rates { left_radps: 3.0, right_radps: 4.0 }));
        let vel = DecodeConfig { wheel_field: WheelField::Velocity, ..DecodeConfig::default() };
        let m = measurement_from_cdr(
            MessageType::JointState,
            &joints(vec![1.0, 2.0], vec![3.0, 4.0]).encode(Endian::Little),
            &vel,
        )
        .unwrap();
        assert_eq!(m.value, Measurement::Wheels(WheelSample::Rates { left_radps: 3.0, right_radps: 4.0 }));
        let mps = DecodeConfig { wheel_velocity_unit: WheelVelocityUnit::Mps, ..vel };
        let m = measurement_from_cdr(
            MessageType::JointState,
            &joints(vec![1.0, 2.0], vec![3.0, 4.0]).encode(Endian::Little),
            &mps,
        )
        .unwrap();
        assert_eq!(m.value, Measurement::Wheels(WheelSample::Speeds { left_mps: 3.0, right_mps: 4.0 }));
        // Positions stay angles whatever the velocity unit.
        let auto = DecodeConfig { wheel_field: WheelField::Auto, ..mps };
        let m = measurement_from_cdr(
            MessageType::JointState,
            &joints(vec![1.0, 2.0], vec![3.0, 4.0]).encode(Endian::Little),
            &auto,
        )
        .unwrap();
        assert_eq!(m.value, Measurement::Wheels(WheelSample::Angles { left_rad: 1.0, right_rad: 2.0 }));
    }

    #[test]
    fn joint_state_errors_name_the_problem() {
        let cfg = DecodeConfig { left_joint: "fl".into(), ..DecodeConfig::default() };
        let e = measurement_from_cdr(
            MessageType::JointState,
            &joints(vec![1.0, 2.0], vec![]).encode(Endian::Little),
            &cfg,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "JointState has no joint named 'fl' (names: [\"rear_left_wheel_joint\", \"rear_right_wheel_joint\"])"
        );
        let e = measurement_from_cdr(
            MessageType::JointState,
            &joints(vec![1.0], vec![]).encode(Endian::Little),
            &DecodeConfig::default(),
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "JointState position has 1 entries but name has 2");
        let e = measurement_from_cdr(
            MessageType::JointState,
            &joints(vec![], vec![]).encode(Endian::Little),
            &DecodeConfig::default(),
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "JointState velocity is empty");
    }

    #[test]
    fn nav_sat_fix_sigmas_and_no_fix() {
        let mut m = NavSatFix {
            header: header(1),
            status: NavSatStatus { status: 0, service: 1 },
            position_covariance: [4., 0., 0., 0., 9., 0., 0., 0., 1.],
            position_covariance_type: 2,
            ..Default::default()
        };
        let f = gnss_fix_from(&m).unwrap();
        assert_eq!((f.sigma_east_m, f.sigma_north_m), (2.0, 3.0));
        m.position_covariance_type = 0;
        assert!(gnss_fix_from(&m).unwrap().sigma_east_m.is_nan());
        m.position_covariance_type = 1;
        m.position_covariance[4] = f64::INFINITY;
        assert!(gnss_fix_from(&m).unwrap().sigma_north_m.is_nan());
        m.status.status = -1;
        assert_eq!(gnss_fix_from(&m).unwrap_err(), DecodeError::NoFix { status: -1 });
    }

    #[test]
    fn imu_axis_is_configurable() {
        let imu = Imu {
            header: header(1),
            angular_velocity: Vector3 { x: 0.1, y: 0.2, z: 0.3 },
            ..Default::default()
        };
        let p = imu.encode(Endian::Little);
        for (s, want) in [("z", 0.3), ("-z", -0.3), ("+x", 0.1), ("-y", -0.2)] {
            let cfg = DecodeConfig { imu_axis: s.parse().unwrap(), ..DecodeConfig::default() };
            let m = measurement_from_cdr(MessageType::Imu, &p, &cfg).unwrap();
            assert_eq!(m.value, Measurement::Gyro { yaw_rate_radps: want });
        }
        assert!("w".parse::<ImuAxis>().is_err());
    }

    #[test]
    fn time_conversions() {
        assert_eq!(Time::from_ns(-1), Time { sec: -1, nanosec: 999_999_999 });
        assert_eq!(Time::from_ns(-1).to_ns(), -1);
        assert_eq!(Time { sec: 3, nanosec: 7 }.to_ns(), 3_000_000_007);
    }
}
