//! The vehicle/topic/tuning configuration file (TOML), shared by the CLI and Python.
//!
//! Every key is optional; an unknown key is an error naming it, listing the keys of its table
//! and suggesting the nearest. [`KEYS`] lists every key with its type, unit and description, and
//! [`defaults`] gives their default values; `docs/config.md` in the repository is
//! [`markdown`]'s output (a test checks that it is current).
//!
//! ```toml
//! [vehicle]
//! id = "WVWZZZ1KZAW000001" # which car (a VIN, a fleet number): calibrations carry it
//! track_m = 1.6            # rear track width
//! wheel_radius_m = 0.31    # initial estimate of both radii
//! antenna_m = [0.0, 0.0]   # GNSS antenna from the rear-axle centre, x forward, y left
//! [topics]                 # default: found by message type when there is one channel of each
//! wheels = "/joint_states"
//! gnss_velocity_frame = "enu"  # or "body"; default: by each message's frame_id
//! [joints]
//! left = "rear_left_wheel_joint"
//! right = "rear_right_wheel_joint"
//! angle_wraps = false      # true: positions are modulo 2 pi, unwrapped on reading
//! [input]
//! wheel_field = "auto"     # "position" (rad), "velocity" (rad/s) or "auto"
//! wheel_velocity_unit = "radps"  # or "mps": speeds over ground, taken at wheel_radius_m
//! imu_yaw_axis = "z"       # "x", "y", "z", "-x", "-y", "-z"
//! ticks_per_rev = 100      # encoder resolution, for the quantisation noise model
//! [tuning]
//! preset = "default"       # or "paper"; individual fields of wsnav_core::Tuning may override
//! [origin]                 # default: the first accepted fix
//! lat_deg = 37.4275
//! lon_deg = -122.1697
//! alt_m = 30.0
//! allow_null_island = false  # true: an origin at exactly (0, 0) is meant
//! [output]
//! rate_hz = 10.0
//! [can]                    # CAN frames (candump logs, can_msgs/msg/Frame) through a DBC
//! dbc = "toyota_2017_pt.dbc"          # relative to the config file
//! bus = "can0"                        # candump interface, or the MCAP topic of can_msgs/Frame
//! rear_left = "WHEEL_SPEEDS.WHEEL_SPEED_RL"
//! rear_right = "WHEEL_SPEEDS.WHEEL_SPEED_RR"
//! yaw_rate = "KINEMATICS.YAW_RATE"    # optional: the car's yaw-rate sensor as the gyro
//! yaw_rate_sign = 1.0                 # +1 if the signal is positive turning left, -1 if right
//! speed_unit = "km/h"                 # optional: overrides the DBC's unit of the wheel signals
//! pad_short_frames = false            # true: frames shorter than the DBC's length padded with zeros
//! ```

use std::path::Path;

use serde::Deserialize;
use wsnav_core::geo::Geodetic;
use wsnav_core::{Config, Tuning, Vehicle};

use crate::decode::{DecodeConfig, ImuAxis, WheelField, WheelVelocityUnit};
use crate::source::TopicConfig;

/// Everything a run is configured with.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    /// The filter configuration.
    pub filter: Config,
    /// Which topics and fields carry the sensors, and in which units
    /// ([`DecodeConfig::wheel_velocity_unit`]).
    pub topics: TopicConfig,
    /// Estimates per second in the outputs.
    pub output_rate_hz: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self { filter: Config::default(), topics: TopicConfig::default(), output_rate_hz: 10.0 }
    }
}

impl RunConfig {
    /// The output period (ns) for [`wsnav_core::session::SessionOptions`].
    pub fn output_period_ns(&self) -> i64 {
        (1e9 / self.output_rate_hz) as i64
    }
}

/// A configuration problem: which key (dotted path) and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// Where the configuration came from (file path or "dict").
    pub origin: String,
    /// What is wrong, naming the key.
    pub message: String,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.origin, self.message)
    }
}

impl std::error::Error for ConfigError {}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct File {
    vehicle: Option<VehicleFile>,
    topics: Option<TopicsFile>,
    joints: Option<JointsFile>,
    input: Option<InputFile>,
    tuning: Option<toml::Table>,
    origin: Option<OriginFile>,
    output: Option<OutputFile>,
    can: Option<CanFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CanFile {
    dbc: String,
    bus: Option<String>,
    rear_left: String,
    rear_right: String,
    yaw_rate: Option<String>,
    yaw_rate_sign: Option<f64>,
    speed_unit: Option<String>,
    yaw_rate_unit: Option<String>,
    pad_short_frames: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(clippy::struct_field_names)] // the file's keys carry their units
struct VehicleFile {
    id: Option<String>,
    track_m: Option<f64>,
    wheel_radius_m: Option<f64>,
    antenna_m: Option<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TopicsFile {
    wheels: Option<String>,
    gnss_fix: Option<String>,
    gnss_velocity: Option<String>,
    imu: Option<String>,
    gnss_velocity_frame: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JointsFile {
    left: Option<String>,
    right: Option<String>,
    angle_wraps: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InputFile {
    wheel_field: Option<String>,
    wheel_velocity_unit: Option<String>,
    imu_yaw_axis: Option<String>,
    ticks_per_rev: Option<u32>,
    reorder_window_s: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct OriginFile {
    lat_deg: f64,
    lon_deg: f64,
    alt_m: Option<f64>,
    allow_null_island: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputFile {
    rate_hz: Option<f64>,
}

/// Read a configuration file.
pub fn load(path: &Path) -> Result<RunConfig, ConfigError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError { origin: origin.clone(), message: format!("cannot read: {e}") })?;
    let mut config = parse(&text, &origin)?;
    // A relative DBC path is relative to the config file.
    if let Some(can) = config.topics.can.as_mut()
        && can.dbc.is_relative()
        && let Some(dir) = path.parent()
    {
        can.dbc = dir.join(&can.dbc);
    }
    Ok(config)
}

/// Parse configuration text (TOML). `origin` names it in errors.
pub fn parse(text: &str, origin: &str) -> Result<RunConfig, ConfigError> {
    let err = |message: String| ConfigError { origin: origin.to_owned(), message };
    let file: File = toml::from_str(text).map_err(|e| {
        let message = toml::from_str::<toml::Table>(text)
            .ok()
            .and_then(|t| check_keys(&t).err())
            .unwrap_or_else(|| e.message().to_owned());
        err(message + &location(text, e.span()))
    })?;
    build(file).map_err(err)
}

/// Build from an already-parsed table (e.g. a Python dict converted to TOML values) with the
/// same keys as the file. `origin` names it in errors.
pub fn from_table(table: toml::Table, origin: &str) -> Result<RunConfig, ConfigError> {
    let err = |message: String| ConfigError { origin: origin.to_owned(), message };
    check_keys(&table).map_err(err)?;
    let file = File::deserialize(toml::Value::Table(table)).map_err(|e| err(e.message().to_owned()))?;
    build(file).map_err(err)
}

fn location(text: &str, span: Option<core::ops::Range<usize>>) -> String {
    span.map(|s| {
        let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
        format!(" (line {line})")
    })
    .unwrap_or_default()
}

fn tuning_from(table: &toml::Table) -> Result<Tuning, String> {
    let mut tuning = match table.get("preset").map(|v| v.as_str()) {
        None | Some(Some("default")) => Tuning::default(),
        Some(Some("paper")) => Tuning::paper(),
        Some(other) => return Err(format!("tuning.preset must be \"default\" or \"paper\", not {other:?}")),
    };
    for (key, value) in table.iter().filter(|(k, _)| k.as_str() != "preset") {
        let number = value
            .as_float()
            .or_else(|| value.as_integer().map(|i| i as f64))
            .ok_or_else(|| format!("tuning.{key} must be a number"))?;
        let (slot, scale) = tuning_field(&mut tuning, key).ok_or_else(|| unknown_key("tuning", key))?;
        *slot = number * scale;
    }
    Ok(tuning)
}

/// The tuning fields settable from a file, by name: [`Tuning::FIELDS`], and the names the
/// process-noise fields had before their units were spelt out (the distance-driven ones were per
/// square-root second at 10 m/s: they are converted).
fn tuning_field<'a>(t: &'a mut Tuning, key: &str) -> Option<(&'a mut f64, f64)> {
    const SQRT_10: f64 = 3.162_277_660_168_379_5;
    let (name, scale) = match key {
        "process_position_m" => ("process_position_m_per_sqrt_m", 1.0 / SQRT_10),
        "process_yaw_wheelspeed_rad" => ("process_yaw_wheelspeed_rad_per_sqrt_m", 1.0 / SQRT_10),
        "process_yaw_gyro_rad" => ("process_yaw_gyro_rad_per_sqrt_s", 1.0),
        "process_radius_m" => ("process_radius_m_per_sqrt_s", 1.0),
        "process_inv_gyro_scale" => ("process_inv_gyro_scale_per_sqrt_s", 1.0),
        "process_gyro_bias_radps" => ("process_gyro_bias_radps_per_sqrt_s", 1.0),
        other => (other, 1.0),
    };
    t.field_mut(name).map(|f| (f, scale))
}

fn build(file: File) -> Result<RunConfig, String> {
    let mut out = RunConfig::default();
    let mut vehicle = Vehicle::default();
    if let Some(v) = file.vehicle {
        vehicle.track_m = v.track_m.unwrap_or(vehicle.track_m);
        vehicle.wheel_radius_m = v.wheel_radius_m.unwrap_or(vehicle.wheel_radius_m);
        vehicle.antenna_m = v.antenna_m.unwrap_or(vehicle.antenna_m);
        if let Some(id) = v.id {
            vehicle.id = wsnav_core::VehicleId::new(&id)
                .map_err(|_| format!("vehicle.id {id:?} is longer than 32 bytes"))?;
        }
    }
    let mut tuning = match &file.tuning {
        Some(t) => tuning_from(t)?,
        None => Tuning::default(),
    };
    let mut decode = DecodeConfig::default();
    if let Some(j) = file.joints {
        decode.left_joint = j.left.unwrap_or(decode.left_joint);
        decode.right_joint = j.right.unwrap_or(decode.right_joint);
        decode.angle_wraps = j.angle_wraps.unwrap_or(false);
    }
    if decode.left_joint == decode.right_joint {
        return Err(format!(
            "joints.left and joints.right both map to the joint '{}': the two rear wheels must be two joints",
            decode.left_joint
        ));
    }
    if let Some(i) = file.input {
        if let Some(f) = i.wheel_field {
            decode.wheel_field = match f.as_str() {
                "auto" => WheelField::Auto,
                "position" => WheelField::Position,
                "velocity" => WheelField::Velocity,
                _ => return Err(format!("input.wheel_field must be auto, position or velocity, not {f:?}")),
            };
        }
        if let Some(u) = i.wheel_velocity_unit {
            decode.wheel_velocity_unit = match u.as_str() {
                "radps" => WheelVelocityUnit::Radps,
                "mps" => WheelVelocityUnit::Mps,
                _ => return Err(format!("input.wheel_velocity_unit must be radps or mps, not {u:?}")),
            };
        }
        if let Some(a) = i.imu_yaw_axis {
            decode.imu_axis = a.parse::<ImuAxis>().map_err(|e| format!("input.imu_yaw_axis: {e}"))?;
        }
        if let Some(t) = i.ticks_per_rev {
            if t == 0 {
                return Err("input.ticks_per_rev must be positive".into());
            }
            // Only a default: an explicit tuning.wheel_tick_rad wins.
            if !file.tuning.as_ref().is_some_and(|t| t.contains_key("wheel_tick_rad")) {
                tuning.wheel_tick_rad = core::f64::consts::TAU / f64::from(t);
            }
        }
        if let Some(w) = i.reorder_window_s {
            if !(w.is_finite() && (0.0..=3600.0).contains(&w)) {
                return Err(format!("input.reorder_window_s must be within 0..3600 s, not {w}"));
            }
            out.topics.reorder_window_ns = (w * 1e9) as u64;
        }
    }
    if let Some(t) = file.topics {
        if let Some(f) = t.gnss_velocity_frame {
            decode.velocity_frame = Some(f.parse().map_err(|e| format!("topics.{e}"))?);
        }
        out.topics.wheels = t.wheels;
        out.topics.gnss_fix = t.gnss_fix;
        out.topics.gnss_velocity = t.gnss_velocity;
        out.topics.imu = t.imu;
    }
    out.topics.decode = decode;
    if let Some(o) = &file.origin
        && o.lat_deg == 0.0
        && o.lon_deg == 0.0
        && o.allow_null_island != Some(true)
    {
        return Err(
            "origin.lat_deg = 0, origin.lon_deg = 0 is Null Island, a GNSS receiver's default before it has \
                    a fix, not a place to drive; set origin.allow_null_island = true if it is meant"
                .into(),
        );
    }
    if let Some(c) = file.can {
        let yaw_rate_negate = match c.yaw_rate_sign {
            None => false,
            Some(s) if (s - 1.0).abs() < 1e-12 => false,
            Some(s) if (s + 1.0).abs() < 1e-12 => true,
            Some(s) => return Err(format!("can.yaw_rate_sign must be 1.0 or -1.0, not {s}")),
        };
        for (key, v) in [
            ("can.rear_left", Some(&c.rear_left)),
            ("can.rear_right", Some(&c.rear_right)),
            ("can.yaw_rate", c.yaw_rate.as_ref()),
        ] {
            if let Some(v) = v
                && v.split_once('.').is_none_or(|(m, s)| m.is_empty() || s.is_empty())
            {
                return Err(format!("{key} = {v:?} must be MESSAGE.SIGNAL"));
            }
        }
        if c.dbc.is_empty() {
            return Err("can.dbc must name a DBC file".into());
        }
        if let (Some(yaw), Some(imu)) = (&c.yaw_rate, &out.topics.imu) {
            // Both would feed the one gyro, interleaved.
            return Err(format!(
                "can.yaw_rate = {yaw:?} and topics.imu = {imu:?} both give the gyro: keep one"
            ));
        }
        out.topics.can = Some(crate::can::CanConfig {
            dbc: c.dbc.into(),
            bus: c.bus,
            rear_left: c.rear_left,
            rear_right: c.rear_right,
            yaw_rate: c.yaw_rate,
            yaw_rate_negate,
            speed_unit: c.speed_unit,
            yaw_rate_unit: c.yaw_rate_unit,
            pad_short_frames: c.pad_short_frames.unwrap_or(false),
        });
    }
    let origin = file.origin.map(|o| Geodetic {
        lat_deg: o.lat_deg,
        lon_deg: o.lon_deg,
        alt_m: o.alt_m.unwrap_or(0.0),
    });
    if let Some(r) = file.output.and_then(|o| o.rate_hz) {
        if !(r.is_finite() && r > 0.0 && r <= 10_000.0) {
            return Err(format!("output.rate_hz must be in (0, 10000], not {r}"));
        }
        out.output_rate_hz = r;
    }
    out.filter = Config { vehicle, tuning, origin };
    out.filter.validate().map_err(|e| match e {
        // Numbers as they would be written in the file (1e150, not 151 digits).
        wsnav_core::Error::OutOfBounds { field, value, min, max, unit } => format!(
            "{field} = {} {unit} is outside its range {} ..= {} {unit}",
            short_number(value),
            short_number(min),
            short_number(max)
        ),
        other => other.to_string(),
    })?;
    Ok(out)
}

/// The shortest text that reads back as `v` (an exponent for very large or small values).
fn short_number(v: f64) -> String {
    if v.is_finite() { zmij::Buffer::new().format_finite(v).to_owned() } else { v.to_string() }
}

/// One key of the configuration file (or dict): its table, name, TOML type, unit and a one-line
/// description. The tuning table's keys are [`Tuning::FIELDS`] plus `preset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Key {
    /// The table (`vehicle`, `topics`, ...).
    pub table: &'static str,
    /// The key within it.
    pub name: &'static str,
    /// Its TOML type: `float`, `integer`, `string`, `bool`, `[float, float]`.
    pub kind: &'static str,
    /// Its unit, or "" for none.
    pub unit: &'static str,
    /// One line: what it is, and what an absent key means.
    pub doc: &'static str,
}

/// The tables, in file order, each with a one-line description.
pub const TABLES: &[(&str, &str)] = &[
    ("vehicle", "the car's geometry and identity"),
    ("topics", "which MCAP channels carry the sensors (default: found by message type, one channel of each)"),
    ("joints", "the rear wheels' joint names in sensor_msgs/JointState"),
    ("input", "how sensor messages are read"),
    ("tuning", "noise levels, initial uncertainties, gates and limits of the filters"),
    (
        "origin",
        "the ENU origin (default: the first accepted fix); lat_deg and lon_deg are required in the table",
    ),
    ("output", "estimates written"),
    (
        "can",
        "CAN frames (candump logs, can_msgs/msg/Frame) decoded through a DBC; dbc, rear_left and rear_right are required in the table",
    ),
];

const fn key(
    table: &'static str,
    name: &'static str,
    kind: &'static str,
    unit: &'static str,
    doc: &'static str,
) -> Key {
    Key { table, name, kind, unit, doc }
}

/// Every key outside `[tuning]`, in file order (the tuning keys are [`tuning_keys`]).
pub const KEYS: &[Key] = &[
    key(
        "vehicle",
        "id",
        "string",
        "",
        "which car (a VIN, a fleet number, at most 32 bytes): calibrations carry it; none by default",
    ),
    key("vehicle", "track_m", "float", "m", "rear track width"),
    key(
        "vehicle",
        "wheel_radius_m",
        "float",
        "m",
        "initial estimate of both rear wheel radii (and the nominal radius of wheel speeds in m/s)",
    ),
    key(
        "vehicle",
        "antenna_m",
        "[float, float]",
        "m",
        "GNSS antenna from the rear-axle centre, [x forward, y left]",
    ),
    key(
        "topics",
        "wheels",
        "string",
        "",
        "topic of the rear wheels' sensor_msgs/JointState; default: found by type",
    ),
    key("topics", "gnss_fix", "string", "", "topic of sensor_msgs/NavSatFix; default: found by type"),
    key(
        "topics",
        "gnss_velocity",
        "string",
        "",
        "topic of geometry_msgs/TwistWithCovarianceStamped or TwistStamped; default: found by type",
    ),
    key("topics", "imu", "string", "", "topic of sensor_msgs/Imu (the yaw gyro); default: found by type"),
    key(
        "topics",
        "gnss_velocity_frame",
        "string",
        "",
        "\"enu\" or \"body\" (a speed, not a vector); default: by each message's frame_id",
    ),
    key("joints", "left", "string", "", "rear-left wheel joint name"),
    key("joints", "right", "string", "", "rear-right wheel joint name"),
    key(
        "joints",
        "angle_wraps",
        "bool",
        "",
        "true: joint positions are modulo 2 pi and are unwrapped on reading",
    ),
    key(
        "input",
        "wheel_field",
        "string",
        "",
        "\"position\" (rad), \"velocity\" (rad/s) or \"auto\" (position when the log has it)",
    ),
    key(
        "input",
        "wheel_velocity_unit",
        "string",
        "",
        "\"radps\" or \"mps\" (speeds over ground, taken at vehicle.wheel_radius_m)",
    ),
    key("input", "imu_yaw_axis", "string", "", "the IMU axis that is the car's up: x, y, z, -x, -y, -z"),
    key(
        "input",
        "ticks_per_rev",
        "integer",
        "1/rev",
        "encoder resolution, for the quantisation noise model; sets tuning.wheel_tick_rad unless that is given",
    ),
    key(
        "input",
        "reorder_window_s",
        "float",
        "s",
        "how far back in time a message may arrive and still be put in stamp order",
    ),
    key("origin", "lat_deg", "float", "deg", "origin latitude (WGS-84)"),
    key("origin", "lon_deg", "float", "deg", "origin longitude (WGS-84)"),
    key("origin", "alt_m", "float", "m", "origin height above the ellipsoid; 0 when omitted"),
    key(
        "origin",
        "allow_null_island",
        "bool",
        "",
        "true: an origin at exactly (0, 0) is meant (refused otherwise); false when omitted",
    ),
    key("output", "rate_hz", "float", "Hz", "estimates per second in the outputs"),
    key("can", "dbc", "string", "", "the DBC file, relative to the config file"),
    key(
        "can",
        "bus",
        "string",
        "",
        "candump interface, or the MCAP topic of can_msgs/msg/Frame; default: every frame",
    ),
    key("can", "rear_left", "string", "", "rear-left wheel speed signal, MESSAGE.SIGNAL"),
    key("can", "rear_right", "string", "", "rear-right wheel speed signal, MESSAGE.SIGNAL"),
    key(
        "can",
        "yaw_rate",
        "string",
        "",
        "the car's yaw-rate signal as the gyro, MESSAGE.SIGNAL; default: no gyro",
    ),
    key(
        "can",
        "yaw_rate_sign",
        "float",
        "",
        "1.0 if the yaw-rate signal is positive turning left, -1.0 if right; 1.0 when omitted",
    ),
    key(
        "can",
        "speed_unit",
        "string",
        "",
        "overrides the DBC's unit of the wheel signals (km/h, kph, m/s, mph, rpm, rad/s, deg/s)",
    ),
    key(
        "can",
        "yaw_rate_unit",
        "string",
        "",
        "overrides the DBC's unit of the yaw-rate signal (deg/s, rad/s)",
    ),
    key(
        "can",
        "pad_short_frames",
        "bool",
        "",
        "true: frames shorter than the DBC's length are padded with zeros; false when omitted",
    ),
];

/// The `[tuning]` keys: `preset`, then [`Tuning::FIELDS`].
pub fn tuning_keys() -> Vec<Key> {
    let mut keys = vec![key(
        "tuning",
        "preset",
        "string",
        "",
        "\"default\" or \"paper\" (the paper's section-6 tables); the other keys override single values",
    )];
    keys.extend(Tuning::FIELDS.iter().map(|f| key("tuning", f.name, "float", f.unit, f.doc.trim())));
    keys
}

/// Every key, in file order.
pub fn all_keys() -> Vec<Key> {
    let mut keys = Vec::new();
    for (table, _) in TABLES {
        if *table == "tuning" {
            keys.extend(tuning_keys());
        } else {
            keys.extend(KEYS.iter().filter(|k| k.table == *table).copied());
        }
    }
    keys
}

/// The tuning keys accepted besides [`Tuning::FIELDS`]: the names the process-noise fields had
/// before their units were spelt out (not suggested, still read).
const TUNING_LEGACY: &[&str] = &[
    "process_position_m",
    "process_yaw_wheelspeed_rad",
    "process_yaw_gyro_rad",
    "process_radius_m",
    "process_inv_gyro_scale",
    "process_gyro_bias_radps",
];

/// The default of every key that has one, as a table of tables (`preset` "default" or
/// "paper"); a key without a default (a topic found by type, the origin, the CAN table) is
/// absent. [`from_table`] of it gives [`RunConfig::default`] (or the paper preset's).
pub fn defaults(preset: &str) -> Result<toml::Table, String> {
    let tuning = match preset {
        "default" => Tuning::default(),
        "paper" => Tuning::paper(),
        other => return Err(format!("preset must be \"default\" or \"paper\", not {other:?}")),
    };
    let run = RunConfig::default();
    let v = run.filter.vehicle;
    let d = &run.topics.decode;
    let f = toml::Value::Float;
    let s = |x: &str| toml::Value::String(x.to_owned());
    let table = |items: Vec<(&str, toml::Value)>| -> toml::Value {
        toml::Value::Table(items.into_iter().map(|(k, v)| (k.to_owned(), v)).collect())
    };
    let mut out = toml::Table::new();
    out.insert(
        "vehicle".into(),
        table(vec![
            ("track_m", f(v.track_m)),
            ("wheel_radius_m", f(v.wheel_radius_m)),
            ("antenna_m", toml::Value::Array(vec![f(v.antenna_m[0]), f(v.antenna_m[1])])),
        ]),
    );
    out.insert(
        "joints".into(),
        table(vec![
            ("left", s(&d.left_joint)),
            ("right", s(&d.right_joint)),
            ("angle_wraps", toml::Value::Boolean(d.angle_wraps)),
        ]),
    );
    let wheel_field = match d.wheel_field {
        WheelField::Auto => "auto",
        WheelField::Position => "position",
        WheelField::Velocity => "velocity",
    };
    let unit = match d.wheel_velocity_unit {
        WheelVelocityUnit::Radps => "radps",
        WheelVelocityUnit::Mps => "mps",
    };
    out.insert(
        "input".into(),
        table(vec![
            ("wheel_field", s(wheel_field)),
            ("wheel_velocity_unit", s(unit)),
            ("imu_yaw_axis", s("z")),
            ("reorder_window_s", f(run.topics.reorder_window_ns as f64 * 1e-9)),
        ]),
    );
    let mut t = toml::Table::new();
    t.insert("preset".into(), s(preset));
    for field in Tuning::FIELDS {
        t.insert(field.name.into(), f(tuning.field(field.name).unwrap_or(f64::NAN)));
    }
    out.insert("tuning".into(), toml::Value::Table(t));
    out.insert("output".into(), table(vec![("rate_hz", f(run.output_rate_hz))]));
    Ok(out)
}

/// The Levenshtein distance of two keys.
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let next = (row[j + 1] + 1).min(row[j] + 1).min(prev + usize::from(ca != *cb));
            prev = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

/// The candidate nearest `typed`: one it begins (the shortest such), else the closest within a
/// third of its length.
fn nearest<'a>(typed: &str, candidates: &[&'a str]) -> Option<&'a str> {
    if let Some(c) = candidates.iter().filter(|c| c.starts_with(typed)).min_by_key(|c| c.len()) {
        return Some(c);
    }
    let (best, d) = candidates.iter().map(|c| (*c, distance(typed, c))).min_by_key(|(_, d)| *d)?;
    (d <= (typed.chars().count() / 3).max(2)).then_some(best)
}

/// "unknown key T.K; the keys of [T] are ...; did you mean ...?"
fn unknown_key(table: &str, typed: &str) -> String {
    let names: Vec<&str> = if table == "tuning" {
        core::iter::once("preset").chain(Tuning::FIELDS.iter().map(|f| f.name)).collect()
    } else {
        KEYS.iter().filter(|k| k.table == table).map(|k| k.name).collect()
    };
    let hint = nearest(typed, &names).map_or_else(String::new, |n| format!(" (did you mean {table}.{n}?)"));
    format!("unknown key {table}.{typed}{hint}; the keys of [{table}] are: {}", names.join(", "))
}

/// Every table and key of `table` known, or what is wrong with the first that is not.
fn check_keys(table: &toml::Table) -> Result<(), String> {
    let tables: Vec<&str> = TABLES.iter().map(|(t, _)| *t).collect();
    for (name, value) in table {
        if !tables.contains(&name.as_str()) {
            let hint = nearest(name, &tables).map_or_else(String::new, |n| format!(" (did you mean [{n}]?)"));
            return Err(format!("unknown table [{name}]{hint}; the tables are: {}", tables.join(", ")));
        }
        let Some(inner) = value.as_table() else { continue };
        for k in inner.keys() {
            let known = if name == "tuning" {
                k == "preset"
                    || Tuning::FIELDS.iter().any(|f| f.name == k)
                    || TUNING_LEGACY.contains(&k.as_str())
            } else {
                KEYS.iter().any(|key| key.table == name && key.name == k)
            };
            if !known {
                return Err(unknown_key(name, k));
            }
        }
    }
    Ok(())
}

/// `docs/config.md`: every table and key with its type, default, unit and description.
pub fn markdown() -> String {
    use core::fmt::Write as _;
    let defaults = defaults("default").unwrap_or_default();
    let paper = defaults_paper();
    let mut out = String::from(
        "# Configuration\n\n\
         <!-- Generated from crates/wsnav-io/src/config.rs (wsnav_io::config::markdown); do not edit.\n     \
         Regenerate: WSNAV_BLESS=1 cargo test -p wsnav-io --lib config -->\n\n\
         The CLI reads this file with `--config vehicle.toml`; Python takes the same keys as a nested dict\n\
         (`wsnav.run(drive, config={\"tuning\": {\"preset\": \"paper\"}})`), and\n\
         `wsnav.default_config()` / `wsnav.describe_config()` give the tables below as data. Every key is\n\
         optional unless its table says otherwise; an unknown key is an error that lists the keys of its\n\
         table and suggests the nearest one. A default of `-` means: none (see the description).\n",
    );
    for (table, what) in TABLES {
        let _ = write!(out, "\n## `[{table}]`\n\n{}{}.\n\n", what[..1].to_uppercase(), &what[1..]);
        let paper_col = *table == "tuning";
        out.push_str(if paper_col {
            "| key | type | default | paper | unit | description |\n|---|---|---|---|---|---|\n"
        } else {
            "| key | type | default | unit | description |\n|---|---|---|---|---|\n"
        });
        let keys: Vec<Key> = all_keys().into_iter().filter(|k| k.table == *table).collect();
        for k in keys {
            let cell = |t: &toml::Table| {
                t.get(*table)
                    .and_then(|v| v.get(k.name))
                    .map_or_else(|| "-".to_owned(), |v| format!("`{}`", value_text(v)))
            };
            let unit = if k.unit.is_empty() { "-" } else { k.unit };
            let doc = k.doc.replace('|', "\\|");
            if paper_col {
                let _ = writeln!(
                    out,
                    "| `{}` | {} | {} | {} | {unit} | {doc} |",
                    k.name,
                    k.kind,
                    cell(&defaults),
                    cell(&paper)
                );
            } else {
                let _ = writeln!(out, "| `{}` | {} | {} | {unit} | {doc} |", k.name, k.kind, cell(&defaults));
            }
        }
    }
    out
}

fn defaults_paper() -> toml::Table {
    defaults("paper").unwrap_or_default()
}

/// A value as TOML writes it (floats in their shortest form).
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => {
            let t = short_number(*x);
            if t.contains(['.', 'e', 'E', 'i', 'n']) { t } else { format!("{t}.0") }
        }
        toml::Value::Array(a) => format!("[{}]", a.iter().map(value_text).collect::<Vec<_>>().join(", ")),
        other => other.to_string(),
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // values parsed from text compare exactly
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_default() {
        assert_eq!(parse("", "t").unwrap(), RunConfig::default());
    }

    #[test]
    fn full_file() {
        let c = parse(
            r#"
[vehicle]
track_m = 1.55
wheel_radius_m = 0.33
antenna_m = [1.2, -0.1]
[topics]
wheels = "/wheels"
imu = "/imu"
[joints]
left = "l"
right = "r"
[input]
wheel_field = "velocity"
wheel_velocity_unit = "mps"
imu_yaw_axis = "-y"
ticks_per_rev = 2000
[tuning]
preset = "paper"
gnss_position_sigma_m = 1.5
[origin]
lat_deg = 1.0
lon_deg = 2.0
[output]
rate_hz = 20
"#,
            "t",
        )
        .unwrap();
        assert_eq!(c.filter.vehicle.track_m, 1.55);
        assert_eq!(c.filter.vehicle.antenna_m, [1.2, -0.1]);
        assert_eq!(c.topics.wheels.as_deref(), Some("/wheels"));
        assert_eq!(c.topics.decode.left_joint, "l");
        assert_eq!(c.topics.decode.wheel_velocity_unit, WheelVelocityUnit::Mps);
        assert!(c.topics.decode.imu_axis.negate);
        assert!((c.filter.tuning.wheel_tick_rad - core::f64::consts::TAU / 2000.0).abs() < 1e-15);
        assert_eq!(c.filter.tuning.gnss_position_sigma_m, 1.5);
        assert_eq!(
            c.filter.tuning.process_yaw_wheelspeed_rad_per_sqrt_m,
            Tuning::paper().process_yaw_wheelspeed_rad_per_sqrt_m
        );
        assert_eq!(c.filter.origin.unwrap().lat_deg, 1.0);
        assert_eq!(c.output_period_ns(), 50_000_000);
    }

    #[test]
    fn table_form_matches_text_form() {
        let text = "[vehicle]\ntrack_m = 1.5\n[tuning]\npreset = \"paper\"\n";
        let table: toml::Table = toml::from_str(text).unwrap();
        assert_eq!(from_table(table, "dict").unwrap(), parse(text, "t").unwrap());
        let bad: toml::Table = toml::from_str("[vehicle]\nbogus = 1\n").unwrap();
        assert!(from_table(bad, "dict").unwrap_err().to_string().contains("bogus"));
    }

    #[test]
    fn null_island_one_joint_for_two_wheels_and_frames_are_named() {
        let e = parse("[origin]\nlat_deg = 0\nlon_deg = 0.0\n", "c.toml").unwrap_err().to_string();
        assert!(e.contains("Null Island") && e.contains("allow_null_island"), "{e}");
        let c =
            parse("[origin]\nlat_deg = 0.0\nlon_deg = 0.0\nallow_null_island = true\n", "c.toml").unwrap();
        assert_eq!(c.filter.origin.unwrap().lat_deg, 0.0);
        let e = parse("[joints]\nleft = \"j\"\nright = \"j\"\n", "c.toml").unwrap_err().to_string();
        assert!(e.contains("both map to the joint 'j'"), "{e}");
        let e = parse("[joints]\nright = \"rear_left_wheel_joint\"\n", "c.toml").unwrap_err().to_string();
        assert!(e.contains("both map"), "{e}");
        let c =
            parse("[joints]\nangle_wraps = true\n[topics]\ngnss_velocity_frame = \"body\"\n", "c").unwrap();
        assert!(c.topics.decode.angle_wraps);
        assert_eq!(c.topics.decode.velocity_frame, Some(crate::decode::VelocityFrame::Body));
        let e = parse("[topics]\ngnss_velocity_frame = \"ned\"\n", "c").unwrap_err().to_string();
        assert!(e.contains("topics.gnss_velocity_frame") && e.contains("ned"), "{e}");
        let c = parse("[vehicle]\nid = \"car-7\"\n", "c").unwrap();
        assert_eq!(c.filter.vehicle.id.as_str(), "car-7");
        assert!(parse(&format!("[vehicle]\nid = \"{}\"\n", "x".repeat(33)), "c").is_err());
    }

    #[test]
    fn can_table() {
        let text = "[can]\ndbc = \"t.dbc\"\nbus = \"can0\"\nrear_left = \"W.RL\"\nrear_right = \"W.RR\"\nyaw_rate = \"K.YAW\"\nyaw_rate_sign = -1.0\n";
        let c = parse(text, "t").unwrap().topics.can.unwrap();
        assert_eq!((c.bus.as_deref(), c.rear_left.as_str(), c.yaw_rate_negate), (Some("can0"), "W.RL", true));
        let e = parse(&text.replace("-1.0", "0.5"), "t").unwrap_err();
        assert!(e.to_string().contains("can.yaw_rate_sign"), "{e}");
        let e = parse(&format!("[topics]\nimu = \"/imu\"\n{text}"), "t").unwrap_err();
        assert!(e.to_string().contains("both give the gyro"), "{e}");
        let e = parse(&text.replace("W.RL", "RL"), "t").unwrap_err();
        assert!(e.to_string().contains("can.rear_left") && e.to_string().contains("MESSAGE.SIGNAL"), "{e}");
        let e = parse("[can]\ndbc = \"t.dbc\"\nrear_left = \"W.RL\"\n", "t").unwrap_err();
        assert!(e.to_string().contains("rear_right"), "{e}");
        let e = parse(&format!("{text}bogus = 1\n"), "t").unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
        let dir = std::env::temp_dir().join(format!("wsnav-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("car.toml"), text).unwrap();
        assert_eq!(load(&dir.join("car.toml")).unwrap().topics.can.unwrap().dbc, dir.join("t.dbc"));
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = parse("[vehicle]\ntrack = 1.6\n", "cfg.toml").unwrap_err();
        assert!(e.to_string().contains("track") && e.to_string().contains("cfg.toml"), "{e}");
        let e = parse("[tuning]\nbogus = 1.0\n", "cfg.toml").unwrap_err();
        assert!(e.to_string().contains("tuning.bogus"), "{e}");
        let e = parse("[wheels]\n", "cfg.toml").unwrap_err();
        assert!(e.to_string().contains("wheels"), "{e}");
        let e = parse("[vehicle]\ntrack_m = -1\n", "cfg.toml").unwrap_err();
        assert!(e.to_string().contains("track_m"), "{e}");
    }

    #[test]
    fn keys_are_the_parser_fields() {
        // serde's "expected one of" list of each table is exactly KEYS of that table.
        for (table, _) in TABLES.iter().filter(|(t, _)| *t != "tuning") {
            let text = format!("[{table}]\n__nope = 1\n");
            let file = toml::from_str::<File>(&text).err().unwrap().message().to_owned();
            let expected: Vec<&str> = file.split('`').skip(3).step_by(2).collect();
            let ours: Vec<&str> = KEYS.iter().filter(|k| k.table == *table).map(|k| k.name).collect();
            assert_eq!(expected, ours, "[{table}]: {file}");
        }
        let top = toml::from_str::<File>("[__nope]\n").err().unwrap().message().to_owned();
        let expected: Vec<&str> = top.split('`').skip(3).step_by(2).collect();
        assert_eq!(expected, TABLES.iter().map(|(t, _)| *t).collect::<Vec<_>>(), "{top}");
    }

    #[test]
    fn defaults_parse_back_to_the_defaults() {
        let d = from_table(defaults("default").unwrap(), "defaults").unwrap();
        assert_eq!(d, RunConfig::default());
        let p = from_table(defaults("paper").unwrap(), "defaults").unwrap();
        assert_eq!(p, parse("[tuning]\npreset = \"paper\"\n", "paper").unwrap());
        assert_ne!(p, d);
        // Every key with a default is a documented key.
        let keys = all_keys();
        for (table, v) in defaults("default").unwrap() {
            for k in v.as_table().unwrap().keys() {
                assert!(keys.iter().any(|key| key.table == table && key.name == k), "{table}.{k}");
            }
        }
        assert!(defaults("nope").is_err());
    }

    #[test]
    fn unknown_nested_keys_suggest_the_nearest() {
        let e = parse("[tuning]\nprocess_yaw_gyro = 0.01\n", "cfg.toml").unwrap_err().to_string();
        assert!(e.contains("unknown key tuning.process_yaw_gyro"), "{e}");
        assert!(e.contains("did you mean tuning.process_yaw_gyro_rad_per_sqrt_s?"), "{e}");
        assert!(e.contains("gnss_position_sigma_m,"), "{e}");
        let table: toml::Table = toml::from_str("[vehicle]\ntrack = 1.6\n").unwrap();
        let e = from_table(table, "dict").unwrap_err().to_string();
        assert!(
            e.contains("did you mean vehicle.track_m?")
                && e.contains("id, track_m, wheel_radius_m, antenna_m"),
            "{e}"
        );
        let e = parse("[tunning]\n", "cfg.toml").unwrap_err().to_string();
        assert!(e.contains("did you mean [tuning]?") && e.contains("(line 1)"), "{e}");
        let e = parse("[topics]\nwheel = \"/j\"\n", "cfg.toml").unwrap_err().to_string();
        assert!(e.contains("did you mean topics.wheels?") && e.contains("(line 2)"), "{e}");
        // Nothing near: no suggestion, still the list.
        let e = parse("[output]\nzzzzzzzz = 1\n", "cfg.toml").unwrap_err().to_string();
        assert!(!e.contains("did you mean") && e.contains("the keys of [output] are: rate_hz"), "{e}");
        // The old tuning names still read.
        assert!(parse("[tuning]\nprocess_radius_m = 1e-5\n", "cfg.toml").is_ok());
    }

    #[test]
    fn docs_config_md_is_current() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/config.md");
        let ours = markdown();
        if std::env::var_os("WSNAV_BLESS").is_some() {
            std::fs::write(&path, &ours).unwrap();
        }
        let file = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            file == ours,
            "docs/config.md is stale: regenerate with WSNAV_BLESS=1 cargo test -p wsnav-io --lib config"
        );
    }
}
