//! The configuration's keys as data ([`KEYS`], [`tuning_keys`], [`defaults`]): the checks of
//! unknown keys with the nearest suggested, and `docs/config.md` ([`markdown`]).

use wsnav_core::Tuning;

use super::RunConfig;
use crate::decode::{WheelField, WheelVelocityUnit};

/// The shortest text that reads back as `v` (an exponent for very large or small values).
pub(crate) fn short_number(v: f64) -> String {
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
pub(super) const TUNING_LEGACY: &[&str] = &[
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
pub(super) fn unknown_key(table: &str, typed: &str) -> String {
    let names: Vec<&str> = if table == "tuning" {
        core::iter::once("preset").chain(Tuning::FIELDS.iter().map(|f| f.name)).collect()
    } else {
        KEYS.iter().filter(|k| k.table == table).map(|k| k.name).collect()
    };
    let hint = nearest(typed, &names).map_or_else(String::new, |n| format!(" (did you mean {table}.{n}?)"));
    format!("unknown key {table}.{typed}{hint}; the keys of [{table}] are: {}", names.join(", "))
}

/// Every table and key of `table` known, or what is wrong with the first that is not.
pub(super) fn check_keys(table: &toml::Table) -> Result<(), String> {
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

pub(super) fn defaults_paper() -> toml::Table {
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

/// True when `dotted` (`vehicle.track_m`) is a key of the file.
pub(super) fn is_key(dotted: &str) -> bool {
    let Some((table, name)) = dotted.split_once('.') else { return false };
    all_keys().iter().any(|k| k.table == table && k.name == name)
}
