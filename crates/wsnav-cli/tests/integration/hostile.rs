//! Hostile input at the process boundary (`wsnav-cli run`): each case checks the exit code, that
//! the message names the file, topic, message index and what is wrong, and that what was computed
//! is still written. Policy (docs/hostile-input.md): a bad message is skipped with a counted
//! warning and a summary by reason; a bad file is an error (exit 3) after writing the estimates
//! made before the damage; implausible measurements are gated or refused by the filters.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use wsnav_io::cdr::Endian;
use wsnav_io::decode::{Imu, JointState, NavSatFix, Time, TwistWithCovarianceStamped};

use crate::util::temp_path;

/// Run the binary (`WSNAV_CLI_BIN` overrides which: to check a test against another build).
pub(crate) fn cli(args: &[&str]) -> Output {
    let bin = std::env::var_os("WSNAV_CLI_BIN").unwrap_or_else(|| env!("CARGO_BIN_EXE_wsnav-cli").into());
    Command::new(bin).args(args).output().expect("run wsnav-cli")
}

pub(crate) fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

pub(crate) fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 60 s simulated garage drive (log, truth), made once per test process.
fn drive() -> &'static (PathBuf, PathBuf) {
    static DRIVE: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    DRIVE.get_or_init(|| {
        let (log, truth) = (temp_path("hostile-drive.mcap"), temp_path("hostile-truth.csv"));
        let o = cli(&[
            "simulate",
            "--scenario",
            "garage",
            "--seed",
            "4",
            "--duration",
            "60",
            "--out",
            s(&log),
            "--truth",
            s(&truth),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        (log, truth)
    })
}

/// One decoded message of the drive.
#[derive(Debug, Clone)]
pub(crate) enum Msg {
    Joints(JointState),
    Fix(NavSatFix),
    Velocity(TwistWithCovarianceStamped),
    Imu(Imu),
}

impl Msg {
    pub(crate) fn stamp_ns(&self) -> i64 {
        match self {
            Self::Joints(m) => m.header.stamp.to_ns(),
            Self::Fix(m) => m.header.stamp.to_ns(),
            Self::Velocity(m) => m.header.stamp.to_ns(),
            Self::Imu(m) => m.header.stamp.to_ns(),
        }
    }

    pub(crate) fn set_stamp_ns(&mut self, ns: i64) {
        let t = Time::from_ns(ns);
        match self {
            Self::Joints(m) => m.header.stamp = t,
            Self::Fix(m) => m.header.stamp = t,
            Self::Velocity(m) => m.header.stamp = t,
            Self::Imu(m) => m.header.stamp = t,
        }
    }

    pub(crate) fn encode(&self) -> Vec<u8> {
        match self {
            Self::Joints(m) => m.encode(Endian::Little),
            Self::Fix(m) => m.encode(Endian::Little),
            Self::Velocity(m) => m.encode(Endian::Little),
            Self::Imu(m) => m.encode(Endian::Little),
        }
    }
}

/// What to do with one message: `t_s` is its stamp in seconds from the drive's first stamp,
/// `index` its index in its channel.
pub(crate) enum Edit {
    Keep,
    /// Replace the payload with these bytes.
    Raw(Vec<u8>),
    /// Also write this message after it (same channel).
    Then(Box<Msg>),
    /// Write it with this log time (ns) instead of its stamp.
    At(u64),
    /// Also write this message after it, with this log time (ns).
    ThenAt(Box<Msg>, u64),
    /// Leave it out.
    Drop,
}

/// A copy of the drive with `edit` applied to every message; log time = the (edited) stamp.
fn edited(name: &str, edit: impl FnMut(&mut Msg, f64, u64) -> Edit) -> PathBuf {
    edited_from(&drive().0, name, edit)
}

/// A copy of `log` with `edit` applied to every message; log time = the (edited) stamp unless
/// the edit says otherwise.
pub(crate) fn edited_from(
    log: &Path,
    name: &str,
    mut edit: impl FnMut(&mut Msg, f64, u64) -> Edit,
) -> PathBuf {
    let bytes = std::fs::read(log).unwrap();
    let path = temp_path(name);
    let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::WriteOptions::new().profile("ros2").chunk_size(Some(64 * 1024)).create(f).unwrap();
    let mut channels = std::collections::BTreeMap::new();
    let mut counts = std::collections::BTreeMap::new();
    let mut t0 = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        let id = *channels.entry(m.channel.id).or_insert_with(|| {
            let sid = w.add_schema(&schema.name, &schema.encoding, &schema.data).unwrap();
            w.add_channel(sid, &m.channel.topic, &m.channel.message_encoding, &m.channel.metadata).unwrap()
        });
        let mut msg = match schema.name.as_str() {
            "sensor_msgs/msg/JointState" => Msg::Joints(JointState::decode(&m.data).unwrap()),
            "sensor_msgs/msg/NavSatFix" => Msg::Fix(NavSatFix::decode(&m.data).unwrap()),
            "geometry_msgs/msg/TwistWithCovarianceStamped" => {
                Msg::Velocity(TwistWithCovarianceStamped::decode(&m.data).unwrap())
            }
            "sensor_msgs/msg/Imu" => Msg::Imu(Imu::decode(&m.data).unwrap()),
            other => panic!("unexpected schema {other}"),
        };
        let t0 = *t0.get_or_insert(msg.stamp_ns());
        let index = counts.entry(m.channel.id).or_insert(0u64);
        let t_s = (msg.stamp_ns() - t0) as f64 * 1e-9;
        let action = edit(&mut msg, t_s, *index);
        *index += 1;
        let mut write = |data: &[u8], stamp: i64| {
            let log_time = u64::try_from(stamp).unwrap_or(0);
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: 0,
                log_time,
                publish_time: log_time,
            };
            w.write_to_known_channel(&header, data).unwrap();
        };
        match action {
            Edit::Keep => write(&msg.encode(), msg.stamp_ns()),
            Edit::Raw(data) => write(&data, msg.stamp_ns()),
            Edit::Then(extra) => {
                write(&msg.encode(), msg.stamp_ns());
                write(&extra.encode(), extra.stamp_ns());
            }
            Edit::At(log_time) => write(&msg.encode(), log_time as i64),
            Edit::ThenAt(extra, log_time) => {
                write(&msg.encode(), msg.stamp_ns());
                write(&extra.encode(), log_time as i64);
            }
            Edit::Drop => {}
        }
    }
    w.finish().unwrap();
    path
}

/// `run --filter both --csv` on `log`: (exit code, stdout, stderr, CSV data rows).
pub(crate) fn run(log: &Path, extra: &[&str]) -> (Option<i32>, String, String, Vec<Vec<String>>) {
    let csv = log.with_extension("csv");
    let _ = std::fs::remove_file(&csv);
    let mut args = vec!["run", s(log), "--filter", "both", "--csv", s(&csv)];
    args.extend_from_slice(extra);
    let o = cli(&args);
    let (out, err) = text(&o);
    let rows = std::fs::read_to_string(&csv)
        .map(|t| t.lines().skip(1).map(|l| l.split(',').map(str::to_owned).collect()).collect())
        .unwrap_or_default();
    (o.status.code(), out, err, rows)
}

pub(crate) fn column(rows: &[Vec<String>], header_index: usize) -> Vec<f64> {
    rows.iter().map(|r| r[header_index].parse().unwrap_or(f64::NAN)).collect()
}

/// Latitude, longitude, east and north are columns 2 to 5 (after `stamp_ns` and `time_utc`);
/// every written position is finite.
pub(crate) fn assert_positions_finite(rows: &[Vec<String>], what: &str) {
    assert!(!rows.is_empty(), "{what}: no estimates written");
    for c in [2, 3, 4, 5] {
        assert!(column(rows, c).iter().all(|v| v.is_finite()), "{what}: column {c} not finite");
    }
}

pub(crate) fn skip_count(out: &str, topic: &str, reason: &str) -> u64 {
    out.lines()
        .find(|l| l.trim_start().starts_with(&format!("{topic}:")) && l.contains(reason))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        .unwrap_or(0)
}

// ---- bad files: exit 3, the file and byte named, the estimates before the damage written ----

#[test]
fn a_log_truncated_anywhere_exits_3_and_keeps_the_estimates_before_the_cut() {
    let (log, _) = drive();
    let bytes = std::fs::read(log).unwrap();
    for frac in [0.0005, 0.1, 0.35, 0.8, 0.999] {
        let cut = ((bytes.len() as f64) * frac) as usize;
        let path = temp_path(&format!("hostile-cut-{cut}.mcap"));
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let (code, _, err, rows) = run(&path, &[]);
        assert_eq!(code, Some(3), "cut at {frac}: {err}");
        let line = err.lines().find(|l| l.starts_with("wsnav-cli: error:")).unwrap();
        assert!(line.contains(&format!("hostile-cut-{cut}.mcap")), "{line}");
        assert!(line.contains("corrupt or truncated"), "{line}");
        if frac >= 0.35 {
            assert!(line.contains("at byte") && line.contains("outputs hold what was read"), "{line}");
            assert_positions_finite(&rows, "truncated");
            // About frac of 60 s at 10 Hz per filter.
            assert!(rows.len() as f64 > 2.0 * 600.0 * (frac - 0.15), "cut at {frac}: {} rows", rows.len());
        }
    }
}

#[test]
fn a_corrupt_chunk_exits_3_naming_the_file_and_offset_after_writing_what_came_before() {
    let (log, _) = drive();
    let mut bytes = std::fs::read(log).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[summary.chunk_indexes.len() * 2 / 3];
    let mid = (chunk.compressed_data_offset().unwrap() + chunk.compressed_size / 2) as usize;
    for b in &mut bytes[mid..mid + 32] {
        *b ^= 0xa5;
    }
    let path = temp_path("hostile-bad-chunk.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let (code, _, err, rows) = run(&path, &[]);
    assert_eq!(code, Some(3), "{err}");
    let line = err.lines().find(|l| l.starts_with("wsnav-cli: error:")).unwrap();
    assert!(line.contains("hostile-bad-chunk.mcap") && line.contains("at byte"), "{line}");
    assert_positions_finite(&rows, "corrupt chunk");
}

#[test]
fn empty_garbage_and_non_mcap_files_exit_3_naming_the_file() {
    let cases: [(&str, &[u8], &str); 4] = [
        ("hostile-empty.mcap", b"", "the file is empty"),
        (
            "hostile-garbage.mcap",
            &[0xde, 0xad, 0xbe, 0xef, 0x00, 0xff, 0x13, 0x37, 0x42, 0x42],
            "not the MCAP magic",
        ),
        ("hostile-text.mcap", b"timestamp,left,right\n1,2,3\n", "not the MCAP magic"),
        ("hostile-png.mcap", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR", "not the MCAP magic"),
    ];
    for (name, bytes, why) in cases {
        let path = temp_path(name);
        std::fs::write(&path, bytes).unwrap();
        for command in ["run", "info"] {
            let o = cli(&[command, s(&path)]);
            let (_, err) = text(&o);
            assert_eq!(o.status.code(), Some(3), "{command} {name}: {err}");
            assert!(err.contains(name) && err.contains("not an MCAP file") && err.contains(why), "{err}");
            assert_eq!(err.lines().count(), 1, "{err}");
        }
    }
}

/// A damaged file cut before any sensor channel: exit 3 (it is damaged), not exit 1 ("no wheel
/// channel"). Fixed in pipeline.rs's sensor check.
#[test]
fn a_log_cut_before_its_channels_exits_3_not_missing_sensor() {
    let (log, _) = drive();
    let bytes = std::fs::read(log).unwrap();
    let path = temp_path("hostile-cut-header.mcap");
    std::fs::write(&path, &bytes[..200]).unwrap();
    let (code, _, err, _) = run(&path, &[]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("hostile-cut-header.mcap") && err.contains("before a wheel"), "{err}");
}

// ---- bad channels and messages ----

#[test]
fn an_unknown_message_type_on_a_configured_topic_is_a_usage_error_naming_topic_and_type() {
    let path = temp_path("hostile-unknown-type.mcap");
    let mut log = crate::util::RawLog::create(&path, None);
    let schema = log.writer.add_schema("std_msgs/msg/String", "ros2msg", b"string data\n").unwrap();
    let id =
        log.writer.add_channel(schema, "/joint_states", "cdr", &std::collections::BTreeMap::new()).unwrap();
    log.write(id, 1, &[0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
    log.finish();
    let conf = temp_path("hostile-unknown-type-config.toml"); // not <stem>.toml: that would be the log's own config
    std::fs::write(&conf, "[topics]\nwheels = \"/joint_states\"\n").unwrap();
    let o = cli(&["run", s(&path), "--filter", "wheelspeed", "--config", s(&conf)]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for needle in ["hostile-unknown-type.mcap", "/joint_states", "std_msgs/msg/String", "wheels"] {
        assert!(err.contains(needle), "missing {needle}: {err}");
    }
    // Without a config the channel is simply not a wheel channel: exit 1 naming what is there.
    let o = cli(&["run", s(&path), "--filter", "wheelspeed"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("/joint_states (std_msgs/msg/String)"), "{err}");
}

#[test]
fn bad_messages_are_skipped_counted_by_reason_and_named_by_index() {
    // Every 50th JointState without the rear-right joint, every 70th with a short position
    // array, every 30th fix without a fix, every 40th IMU message truncated, and two JointState
    // payloads that are garbage.
    let path = edited("hostile-bad-messages.mcap", |m, _, i| match m {
        Msg::Joints(j) if i == 7 || i == 9 => Edit::Raw(vec![0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, 1, 2, 3]),
        Msg::Joints(j) if i % 50 == 3 => {
            j.name.truncate(1);
            j.position.truncate(1);
            Edit::Keep
        }
        Msg::Joints(j) if i % 70 == 5 => {
            j.position.truncate(1);
            Edit::Keep
        }
        Msg::Fix(f) if i % 30 == 29 => {
            f.status.status = -1;
            Edit::Keep
        }
        Msg::Imu(imu) if i % 40 == 1 => {
            let mut b = imu.encode(Endian::Little);
            b.truncate(b.len() - 10);
            Edit::Raw(b)
        }
        _ => Edit::Keep,
    });
    let (code, out, err, rows) = run(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_positions_finite(&rows, "bad messages");
    assert!(skip_count(&out, "/joint_states", "malformed CDR") == 2, "{out}");
    assert!(skip_count(&out, "/joint_states", "joint missing") > 100, "{out}");
    assert!(skip_count(&out, "/joint_states", "array length mismatch") > 50, "{out}");
    assert!(skip_count(&out, "/gps/fix", "no fix") >= 19, "{out}");
    assert!(skip_count(&out, "/imu/data", "malformed CDR") > 50, "{out}");
    let warning = err.lines().find(|l| l.contains("messages skipped")).expect("a skip warning");
    for needle in [
        "hostile-bad-messages.mcap",
        "/joint_states message 3: JointState has no joint named 'rear_right_wheel_joint'",
        "/joint_states message 7: CDR",
        "/joint_states message 5: JointState position has 1 entries but name has 2",
    ] {
        assert!(warning.contains(needle), "missing '{needle}' in {warning}");
    }
}

/// NaN and infinity in every field of every message type: fields the filters use make the
/// measurement refused (counted, named by topic and index), fields they do not use (orientation,
/// acceleration, covariances) change nothing; nothing crashes and the estimates stay finite.
#[test]
fn non_finite_values_in_every_field_are_refused_or_ignored() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let path = edited(&format!("hostile-nonfinite-{bad}.mcap"), |m, t, i| {
            if t < 8.0 {
                return Edit::Keep; // let the filters initialise
            }
            // Cycle through the fields, one field per message.
            match m {
                Msg::Joints(j) if i % 25 == 0 => {
                    let k = (i / 25) as usize % 4;
                    match k {
                        0 => j.position[0] = bad,
                        1 => j.position[1] = bad,
                        2 => j.velocity = vec![bad, bad],
                        _ => j.effort = vec![bad, bad],
                    }
                }
                Msg::Fix(f) if i % 3 == 0 => match (i / 3) % 6 {
                    0 => f.latitude = bad,
                    1 => f.longitude = bad,
                    2 => f.altitude = bad,
                    3 => f.position_covariance = [bad; 9],
                    4 => f.position_covariance[0] = bad,
                    _ => f.position_covariance[4] = bad,
                },
                Msg::Velocity(v) if i % 3 == 0 => match (i / 3) % 5 {
                    0 => v.twist.linear.x = bad,
                    1 => v.twist.linear.y = bad,
                    2 => v.twist.linear.z = bad,
                    3 => v.twist.angular = wsnav_io::decode::Vector3 { x: bad, y: bad, z: bad },
                    _ => v.covariance = [bad; 36],
                },
                Msg::Imu(imu) if i % 10 == 0 => match (i / 10) % 6 {
                    0 => imu.angular_velocity.z = bad,
                    1 => imu.angular_velocity.x = bad,
                    2 => imu.orientation.w = bad,
                    3 => imu.linear_acceleration.x = bad,
                    4 => imu.angular_velocity_covariance = [bad; 9],
                    _ => imu.orientation_covariance = [bad; 9],
                },
                _ => {}
            }
            Edit::Keep
        });
        let (code, out, err, rows) = run(&path, &[]);
        assert_eq!(code, Some(0), "{bad}: {err}");
        assert_positions_finite(&rows, "non-finite");
        let warning = err.lines().find(|l| l.contains("measurements refused")).expect("refusals named");
        assert!(warning.contains("message ") && warning.contains('/'), "{warning}");
        // The filters went on: fixes used well beyond the refused ones.
        let used: Vec<u64> = out
            .lines()
            .filter_map(|l| l.split("GNSS fixes used ").nth(1)?.split(',').next()?.parse().ok())
            .collect();
        assert!(used.len() == 2 && used.iter().all(|&u| u > 100), "{bad}: {out}");
    }
}

/// A negative or zero covariance (or type UNKNOWN) falls back to the configured sigma: the
/// estimates are the same in the three logs.
#[test]
fn a_negative_or_zero_covariance_falls_back_to_the_configured_sigma() {
    let mut csvs = Vec::new();
    for (name, cov, kind) in [("unknown", 1.0, 0u8), ("negative", -4.0, 2), ("zero", 0.0, 2)] {
        let path = edited(&format!("hostile-cov-{name}.mcap"), |m, _, _| {
            match m {
                Msg::Fix(f) => {
                    f.position_covariance = [cov, 0., 0., 0., cov, 0., 0., 0., cov];
                    f.position_covariance_type = kind;
                }
                Msg::Velocity(v) => {
                    v.covariance[0] = if kind == 0 { f64::NAN } else { cov };
                    v.covariance[7] = if kind == 0 { f64::NAN } else { cov };
                }
                _ => {}
            }
            Edit::Keep
        });
        let (code, _, err, rows) = run(&path, &[]);
        assert_eq!(code, Some(0), "{name}: {err}");
        assert_positions_finite(&rows, name);
        csvs.push(rows);
    }
    assert_eq!(csvs[0], csvs[1], "negative covariance differs from the fallback");
    assert_eq!(csvs[0], csvs[2], "zero covariance differs from the fallback");
}

// ---- time ----

#[test]
fn time_backwards_duplicates_gaps_and_clock_jumps_never_break_the_run() {
    type Shift = fn(f64, i64) -> Option<i64>;
    const MINUTE: i64 = 60_000_000_000;
    const YEAR: i64 = 365 * 86_400_000_000_000;
    let minute = MINUTE;
    let cases: [(&str, Shift); 4] = [
        // Every 100th message half a second in the past.
        ("backwards", |_, ns| Some(ns)),
        ("duplicates", |_, ns| Some(ns)),
        // Three minutes with no data at all from 30 s on.
        ("gap", |t, ns| (t >= 30.0).then_some(ns + 3 * MINUTE)),
        // The clock jumps 3 years forward at 30 s.
        ("clock-jump", |t, ns| (t >= 30.0).then_some(ns + 3 * YEAR)),
    ];
    for (name, shift) in cases {
        let path = edited(&format!("hostile-time-{name}.mcap"), |m, t, i| {
            let ns = m.stamp_ns();
            match name {
                "backwards" if i % 100 == 50 => m.set_stamp_ns(ns - 500_000_000),
                "duplicates" if i % 100 == 50 => {
                    // The same message again, same stamp.
                    let copy = match m {
                        Msg::Joints(j) => Msg::Joints(j.clone()),
                        Msg::Fix(f) => Msg::Fix(f.clone()),
                        Msg::Velocity(v) => Msg::Velocity(v.clone()),
                        Msg::Imu(imu) => Msg::Imu(imu.clone()),
                    };
                    return Edit::Then(Box::new(copy));
                }
                _ => {
                    if let Some(n) = shift(t, ns) {
                        m.set_stamp_ns(n);
                    }
                }
            }
            Edit::Keep
        });
        let (code, out, err, rows) = run(&path, &[]);
        assert_eq!(code, Some(0), "{name}: {err}\n{out}");
        assert_positions_finite(&rows, name);
        let stamps: Vec<i64> =
            rows.iter().filter(|r| r.last().unwrap() == "gyro").map(|r| r[0].parse().unwrap()).collect();
        assert!(stamps.windows(2).all(|w| w[0] <= w[1]), "{name}: output stamps go backwards");
        if name == "clock-jump" || name == "gap" {
            // Estimates after the jump: the filters recovered.
            let late = stamps.iter().filter(|&&t| t > stamps[0] + 2 * minute).count();
            assert!(late > 100, "{name}: {late} estimates after the jump");
        }
    }
}

// ---- implausible but well-formed measurements ----

pub(crate) fn csv_header(log: &Path) -> Vec<String> {
    let t = std::fs::read_to_string(log.with_extension("csv")).unwrap();
    t.lines().next().unwrap().split(',').map(str::to_owned).collect()
}

/// Truth position (lat, lon) at the row whose stamp is nearest `stamp_ns`.
fn truth_at(stamp_ns: i64) -> (f64, f64) {
    let (_, truth) = drive();
    let t = std::fs::read_to_string(truth).unwrap();
    let mut best = (i64::MAX, 0.0, 0.0);
    for l in t.lines().skip(2) {
        let v: Vec<&str> = l.split(',').collect();
        let ns: i64 = v[0].parse().unwrap();
        if (ns - stamp_ns).abs() < best.0 {
            best = ((ns - stamp_ns).abs(), v[1].parse().unwrap(), v[2].parse().unwrap());
        }
    }
    (best.1, best.2)
}

pub(crate) fn metres_between(a: (f64, f64), b: (f64, f64)) -> f64 {
    let north = (a.0 - b.0).to_radians() * 6_378_137.0;
    let east = (a.1 - b.1).to_radians() * 6_378_137.0 * a.0.to_radians().cos();
    east.hypot(north)
}

/// Multipath: GNSS jumps 10-100 m for 3 s. The jumps are gated (counted in the summary) and the
/// position 10 s after the jump is within 1 m of the truth (garage drive).
#[test]
fn gnss_jumps_of_10_to_100_m_are_gated_and_leave_the_estimate_within_1_m() {
    for jump_m in [10.0, 30.0, 100.0] {
        let (mut first_fix, mut jump_at) = (None, None);
        let path = edited(&format!("hostile-jump-{jump_m}.mcap"), |m, t, _| {
            if let Msg::Fix(f) = m {
                first_fix.get_or_insert(f.header.stamp.to_ns());
                if (30.0..33.0).contains(&t) {
                    jump_at.get_or_insert(f.header.stamp.to_ns());
                    // North-east by jump_m.
                    let d = jump_m / 2f64.sqrt() / 6_378_137.0;
                    f.latitude += d.to_degrees();
                    f.longitude += (d / f.latitude.to_radians().cos()).to_degrees();
                }
            }
            Edit::Keep
        });
        let (code, out, err, rows) = run(&path, &[]);
        assert_eq!(code, Some(0), "{err}");
        for filter in ["wheelspeed", "gyro"] {
            let line = out.lines().find(|l| l.starts_with(&format!("{filter}: GNSS fixes used"))).unwrap();
            let gated: u64 = line.split("gated ").nth(1).unwrap().split(',').next().unwrap().parse().unwrap();
            assert!(gated >= 10, "{jump_m} m: {filter}: {line}");
        }
        let header = csv_header(&path);
        let filter_col = header.iter().position(|h| h == "filter").unwrap();
        let after = jump_at.unwrap() + 3_000_000_000 + 10_000_000_000;
        for filter in ["wheelspeed", "gyro"] {
            let row = rows
                .iter()
                .filter(|r| r[filter_col] == filter)
                .min_by_key(|r| (r[0].parse::<i64>().unwrap() - after).abs())
                .unwrap();
            let est = (row[2].parse().unwrap(), row[3].parse().unwrap());
            let error = metres_between(est, truth_at(row[0].parse().unwrap()));
            assert!(error < 1.0, "{jump_m} m jump: {filter} is {error:.2} m off 10 s after it");
        }
    }
}

/// A wheel counter that stalls (sensor failure: one wheel frozen for 5 s), that wraps (angles
/// modulo 2^16 ticks of 100 per turn), a gyro stuck at a constant for 10 s.
#[test]
fn stalled_or_wrapping_wheels_and_a_stuck_gyro_never_break_the_run() {
    let tick = core::f64::consts::TAU / 100.0;
    let wrap = 65_536.0 * tick;
    let mut frozen = None;
    let cases: Vec<(&str, PathBuf)> = vec![
        (
            "stall",
            edited("hostile-wheel-stall.mcap", |m, t, _| {
                if let Msg::Joints(j) = m
                    && (30.0..35.0).contains(&t)
                {
                    let f = *frozen.get_or_insert(j.position[1]);
                    j.position[1] = f;
                }
                Edit::Keep
            }),
        ),
        (
            "wrap",
            edited("hostile-wheel-wrap.mcap", |m, _, _| {
                if let Msg::Joints(j) = m {
                    for p in &mut j.position {
                        *p = (*p + wrap - 100.0).rem_euclid(wrap);
                    }
                }
                Edit::Keep
            }),
        ),
        (
            "stuck-gyro",
            edited("hostile-gyro-stuck.mcap", |m, t, _| {
                if let Msg::Imu(imu) = m
                    && (25.0..35.0).contains(&t)
                {
                    imu.angular_velocity.z = 0.3;
                }
                Edit::Keep
            }),
        ),
    ];
    for (name, path) in cases {
        let (code, out, err, rows) = run(&path, &[]);
        assert_eq!(code, Some(0), "{name}: {err}\n{out}");
        assert_positions_finite(&rows, name);
        let last = rows.iter().rev().find(|r| r.last().unwrap() == "gyro").unwrap();
        let error = metres_between(
            (last[2].parse().unwrap(), last[3].parse().unwrap()),
            truth_at(last[0].parse().unwrap()),
        );
        assert!(error < 5.0, "{name}: the gyro filter ends {error:.1} m off with GNSS present");
    }
}

/// The vehicle stands still for 3 minutes (wheels constant, GNSS at the same place, zero
/// velocity, the gyro at its bias): no drift while stopped, no division by zero, and the drive
/// goes on afterwards.
#[test]
fn standing_still_for_minutes_does_not_drift() {
    let minute = 60_000_000_000i64;
    let stop_s = 20.0;
    let (mut last_joint, mut last_fix, mut last_imu) = (None, None, None);
    let path = edited("hostile-standstill.mcap", |m, t, _| {
        // Up to and including the stamp of the stop, so the standing fix is where the wheels
        // stopped (the fixes come at 10 Hz on the wheels' 1 kHz grid).
        if t <= stop_s + 1e-6 {
            match m {
                Msg::Joints(j) => last_joint = Some(j.clone()),
                Msg::Fix(f) => last_fix = Some(f.clone()),
                Msg::Imu(i) => last_imu = Some(i.clone()),
                Msg::Velocity(_) => {}
            }
            return Edit::Keep;
        }
        // The rest of the drive 3 minutes later (the stop is spliced in below).
        m.set_stamp_ns(m.stamp_ns() + 3 * minute);
        Edit::Keep
    });
    let stopped =
        splice_standstill(&path, &last_joint.unwrap(), &last_fix.unwrap(), &last_imu.unwrap(), 3 * minute);
    // With GNSS: the standing fixes may pull the estimate once (the fix is noisy), no more.
    // Without GNSS (withheld over the stop): pure dead reckoning must not move at all.
    for (outage, limit_m) in [(None, 1.5), (Some("21:190"), 0.01)] {
        let extra: Vec<&str> = outage.map(|o| vec!["--gnss-outage", o]).unwrap_or_default();
        let (code, out, err, rows) = run(&stopped, &extra);
        assert_eq!(code, Some(0), "{err}\n{out}");
        assert_positions_finite(&rows, "standing still");
        let header = csv_header(&stopped);
        let filter_col = header.iter().position(|h| h == "filter").unwrap();
        let start: i64 = rows[0][0].parse().unwrap();
        for filter in ["wheelspeed", "gyro"] {
            let during: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r[filter_col] == filter)
                .filter(|r| {
                    let t = (r[0].parse::<i64>().unwrap() - start) as f64 * 1e-9;
                    t > stop_s + 2.0 && t < stop_s + 169.0
                })
                .map(|r| (r[4].parse().unwrap(), r[5].parse().unwrap()))
                .collect();
            assert!(during.len() > 1000, "{filter}: {} estimates while stopped", during.len());
            let (e0, n0) = during[0];
            let drift = during.iter().map(|&(e, n)| (e - e0).hypot(n - n0)).fold(0.0, f64::max);
            assert!(drift < limit_m, "{filter} ({outage:?}): moved {drift:.3} m while standing still");
        }
        // The drive goes on after the stop.
        let last: i64 = rows.last().unwrap()[0].parse().unwrap();
        assert!((last - start) as f64 * 1e-9 > stop_s + 200.0, "no estimates after the stop");
    }
}

/// `log` with a standstill of `duration_ns` spliced in after the messages before the stop.
fn splice_standstill(
    log: &Path,
    joint: &JointState,
    fix: &NavSatFix,
    imu: &Imu,
    duration_ns: i64,
) -> PathBuf {
    let bytes = std::fs::read(log).unwrap();
    let out = log.with_file_name("hostile-standstill-spliced.mcap");
    let f = std::io::BufWriter::new(std::fs::File::create(&out).unwrap());
    let mut w = mcap::WriteOptions::new().profile("ros2").chunk_size(Some(64 * 1024)).create(f).unwrap();
    let mut channels = std::collections::BTreeMap::new();
    let mut by_topic = std::collections::BTreeMap::new();
    let stop_ns = joint.header.stamp.to_ns();
    let mut spliced = false;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        let id = *channels.entry(m.channel.id).or_insert_with(|| {
            let sid = w.add_schema(&schema.name, &schema.encoding, &schema.data).unwrap();
            w.add_channel(sid, &m.channel.topic, &m.channel.message_encoding, &m.channel.metadata).unwrap()
        });
        by_topic.insert(m.channel.topic.clone(), id);
        if !spliced && m.log_time > stop_ns as u64 + 1_000_000_000 && by_topic.len() == 4 {
            spliced = true;
            let (mut j, mut f, mut g) = (joint.clone(), fix.clone(), imu.clone());
            let mut v = TwistWithCovarianceStamped {
                header: fix.header.clone(),
                twist: wsnav_io::decode::Twist::default(),
                covariance: [0.0; 36],
            };
            v.covariance[0] = 0.01;
            v.covariance[7] = 0.01;
            g.angular_velocity.z = 0.0;
            let mut t = stop_ns + 10_000_000;
            while t < stop_ns + duration_ns {
                let mut put = |topic: &str, data: Vec<u8>| {
                    let header = mcap::records::MessageHeader {
                        channel_id: by_topic[topic],
                        sequence: 0,
                        log_time: t as u64,
                        publish_time: t as u64,
                    };
                    w.write_to_known_channel(&header, &data).unwrap();
                };
                j.header.stamp = Time::from_ns(t);
                put("/joint_states", j.encode(Endian::Little));
                if (t - stop_ns) % 20_000_000 == 0 {
                    g.header.stamp = Time::from_ns(t);
                    put("/imu/data", g.encode(Endian::Little));
                }
                if (t - stop_ns) % 100_000_000 == 0 {
                    f.header.stamp = Time::from_ns(t);
                    v.header.stamp = Time::from_ns(t);
                    put("/gps/fix", f.encode(Endian::Little));
                    put("/gps/fix_velocity", v.encode(Endian::Little));
                }
                t += 10_000_000;
            }
        }
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
    }
    w.finish().unwrap();
    out
}
