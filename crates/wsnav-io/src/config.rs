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

mod keys;

pub use keys::{KEYS, Key, TABLES, all_keys, defaults, markdown, tuning_keys};
use keys::{check_keys, short_number, unknown_key};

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
    /// The dotted key it is about (`vehicle.track_m`), when it is about one; the message names it
    /// too.
    pub key: Option<String>,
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
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        origin: origin.clone(),
        key: None,
        message: format!("cannot read: {e}"),
    })?;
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
    let err = |message: String| ConfigError { origin: origin.to_owned(), key: None, message };
    let file: File = toml::from_str(text).map_err(|e| {
        let table = toml::from_str::<toml::Table>(text).ok();
        let at = location(text, e.span());
        if let Some(unknown) = table.as_ref().and_then(|t| check_keys(t).err()) {
            return err(unknown + &at);
        }
        match table.as_ref().and_then(culprit) {
            Some(key) => ConfigError {
                origin: origin.to_owned(),
                message: format!("{key}: {}{at}", e.message()),
                key: Some(key),
            },
            None => err(e.message().to_owned() + &at),
        }
    })?;
    build(file).map_err(|m| keyed(origin, m))
}

/// A message of [`build`] as an error, its key taken from its start (`vehicle.id ...`).
fn keyed(origin: &str, message: String) -> ConfigError {
    let key =
        message.split([' ', ':']).next().filter(|w| w.contains('.') && keys::is_key(w)).map(str::to_owned);
    ConfigError { origin: origin.to_owned(), key, message }
}

/// The dotted key a deserialisation error is about: a required key that is missing, else the
/// key whose removal ends the error (a value of the wrong type), else a table that is no table.
fn culprit(table: &toml::Table) -> Option<String> {
    let missing = |e: &toml::de::Error| {
        let m = e.message();
        let start = m.find("missing field `")? + "missing field `".len();
        Some(m[start..].split('`').next()?.to_owned())
    };
    for (name, value) in table {
        let Some(inner) = value.as_table() else {
            return Some(name.clone());
        };
        let alone = |t: toml::Table| {
            File::deserialize(toml::Value::Table(toml::Table::from_iter([(
                name.clone(),
                toml::Value::Table(t),
            )])))
        };
        let Err(e) = alone(inner.clone()) else { continue };
        if let Some(field) = missing(&e) {
            return Some(format!("{name}.{field}"));
        }
        for k in inner.keys() {
            let mut without = inner.clone();
            without.remove(k);
            match alone(without) {
                Ok(_) => return Some(format!("{name}.{k}")),
                Err(e) if missing(&e).as_deref() == Some(k.as_str()) => return Some(format!("{name}.{k}")),
                Err(_) => {}
            }
        }
    }
    None
}

/// Build from an already-parsed table (e.g. a Python dict converted to TOML values) with the
/// same keys as the file. `origin` names it in errors.
pub fn from_table(table: toml::Table, origin: &str) -> Result<RunConfig, ConfigError> {
    let err = |message: String| ConfigError { origin: origin.to_owned(), key: None, message };
    check_keys(&table).map_err(err)?;
    let copy = table.clone();
    let file = File::deserialize(toml::Value::Table(table)).map_err(|e| match culprit(&copy) {
        Some(key) => ConfigError {
            origin: origin.to_owned(),
            message: format!("{key}: {}", e.message()),
            key: Some(key),
        },
        None => err(e.message().to_owned()),
    })?;
    build(file).map_err(|m| keyed(origin, m))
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
    fn a_value_of_the_wrong_type_names_its_key() {
        let table: toml::Table =
            toml::from_str("[vehicle]\ntrack_m = \"1.6\"\nwheel_radius_m = 0.3\n").unwrap();
        let e = from_table(table, "config").unwrap_err();
        assert_eq!(e.key.as_deref(), Some("vehicle.track_m"));
        assert!(e.to_string().contains("vehicle.track_m: invalid type: string \"1.6\""), "{e}");
        let e = parse("[output]\nrate_hz = 10.0\n[vehicle]\nantenna_m = [1.0]\n", "c.toml").unwrap_err();
        assert_eq!(e.key.as_deref(), Some("vehicle.antenna_m"), "{e}");
        let e = parse("[origin]\nlat_deg = 1.0\n", "c.toml").unwrap_err();
        assert_eq!(e.key.as_deref(), Some("origin.lon_deg"), "{e}");
        let e = parse("vehicle = 3\n", "c.toml").unwrap_err();
        assert_eq!(e.key.as_deref(), Some("vehicle"), "{e}");
        let e = parse("[input]\nreorder_window_s = -1.0\n", "c.toml").unwrap_err();
        assert_eq!(e.key.as_deref(), Some("input.reorder_window_s"), "{e}");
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
