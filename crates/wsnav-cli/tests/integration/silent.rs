//! Issue 12, "no silent wrong answers", at the process boundary: each hostile input either gives
//! the right result or makes the run say why not (a warning line on stderr, a counted reason in
//! the summary, an error naming what is wrong). The baseline drive: 60 s of the garage loop at
//! ~10 m/s, 10 Hz GNSS, 100 Hz wheels. docs/hostile-input.md lists each case with its test.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use wsnav_io::cdr::Endian;
use wsnav_io::decode::{Imu, NavSatFix, Time, Vector3};
use wsnav_io::schema::MessageType;

use crate::hostile::{
    Edit, Msg, cli, column, csv_header, edited_from, metres_between, run, s, skip_count, text,
};
use crate::util::temp_path;

/// The baseline drive (log, truth): garage, seed 4, 60 s, 100 Hz wheels; made once.
fn drive() -> &'static (PathBuf, PathBuf) {
    static DRIVE: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    DRIVE.get_or_init(|| {
        let (log, truth) = (temp_path("silent-drive.mcap"), temp_path("silent-truth.csv"));
        let o = cli(&[
            "simulate",
            "--scenario",
            "garage",
            "--seed",
            "4",
            "--duration",
            "60",
            "--wheel-rate",
            "100",
            "--out",
            s(&log),
            "--truth",
            s(&truth),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        (log, truth)
    })
}

/// A copy of the baseline drive with `edit` applied to every message.
fn edited(name: &str, edit: impl FnMut(&mut Msg, f64, u64) -> Edit) -> PathBuf {
    edited_from(&drive().0, name, edit)
}

/// Truth rows `(stamp_ns, lat_deg, lon_deg)` of a truth CSV, by stamp.
fn truth(path: &Path) -> Vec<(i64, f64, f64)> {
    let t = std::fs::read_to_string(path).unwrap();
    t.lines()
        .skip(2)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (v[0].parse().unwrap(), v[1].parse().unwrap(), v[2].parse().unwrap())
        })
        .collect()
}

/// Distance (m) of a CSV row's position from the truth at its stamp (nearest truth row).
fn error_m(row: &[String], truth: &[(i64, f64, f64)]) -> f64 {
    let t: i64 = row[0].parse().unwrap();
    let i = truth.partition_point(|r| r.0 < t).min(truth.len() - 1);
    let j = if i > 0 && (truth[i - 1].0 - t).abs() < (truth[i].0 - t).abs() { i - 1 } else { i };
    let est = (row[2].parse().unwrap_or(f64::NAN), row[3].parse().unwrap_or(f64::NAN));
    metres_between(est, (truth[j].1, truth[j].2))
}

/// The rows of one filter (the CSV of `run --filter both` has a `filter` column).
fn rows_of<'a>(rows: &'a [Vec<String>], log: &Path, filter: &str) -> Vec<&'a Vec<String>> {
    let header = csv_header(log);
    let col = header.iter().position(|h| h == "filter").unwrap();
    rows.iter().filter(|r| r[col] == filter).collect()
}

/// A warning line on stderr containing every needle.
fn warning<'a>(err: &'a str, needles: &[&str]) -> &'a str {
    err.lines()
        .find(|l| l.starts_with("warning:") && needles.iter().all(|n| l.contains(n)))
        .unwrap_or_else(|| panic!("no warning with {needles:?} in:\n{err}"))
}

/// A summary line's number after `key` (e.g. "gated ").
fn number_after(line: &str, key: &str) -> u64 {
    line.split(key).nth(1).unwrap().split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
}

fn filter_line<'a>(out: &'a str, filter: &str) -> &'a str {
    out.lines().find(|l| l.starts_with(&format!("{filter}: GNSS fixes used"))).unwrap()
}

fn config(name: &str, text: &str) -> PathBuf {
    let p = temp_path(name);
    std::fs::write(&p, text).unwrap();
    p
}

// ---- item 3: Null Island ----

#[test]
fn a_config_origin_at_null_island_is_an_error_unless_allowed() {
    let (log, _) = drive();
    let conf = config("silent-null-origin.toml", "[origin]\nlat_deg = 0\nlon_deg = 0\n");
    let (code, _, err, _) = run(log, &["--config", s(&conf)]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("silent-null-origin.toml") && err.contains("Null Island"), "{err}");
    assert!(err.contains("allow_null_island"), "{err}");
    let conf = config(
        "silent-null-origin-ok.toml",
        "[origin]\nlat_deg = 0\nlon_deg = 0\nallow_null_island = true\n",
    );
    let (code, _, err, _) = run(log, &["--config", s(&conf)]);
    assert!(!err.contains("Null Island"), "{err}");
    assert_ne!(code, Some(2), "{err}");
}

/// A receiver that reports (0, 0) until it has a fix: those fixes are refused and counted (one
/// warning line with the count), every later fix is used (none gated), the drive ends on truth.
#[test]
fn fixes_at_null_island_before_the_first_fix_are_refused_counted_and_the_rest_used() {
    let mut zeroed = 0;
    let path = edited("silent-null-fixes.mcap", |m, t, _| {
        if let Msg::Fix(f) = m
            && t < 3.0
        {
            (f.latitude, f.longitude) = (0.0, 0.0);
            zeroed += 1;
        }
        Edit::Keep
    });
    let (code, out, err, rows) = run(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    let truth = truth(&drive().1);
    for filter in ["wheelspeed", "gyro"] {
        let w =
            warning(&err, &[&format!("{filter}:"), "GNSS fixes at latitude 0, longitude 0 exactly refused"]);
        assert_eq!(number_after(w, &format!("{filter}: ")), zeroed, "{w}");
        let line = filter_line(&out, filter);
        assert_eq!(number_after(line, "gated "), 0, "{line}");
        assert!(number_after(line, "used ") + zeroed + 3 >= 600, "{line}");
        let last = rows_of(&rows, &path, filter).last().copied().unwrap().clone();
        let e = error_m(&last, &truth);
        assert!(e < 0.5, "{filter} ends {e:.2} m from truth");
    }
}

// ---- item 5 (and 17): stray stamps ----

/// One GNSS fix stamped 0 before the drive, one wheel message stamped 2^31 - 1 s in the middle:
/// both skipped with a counted reason; the log's start and span are the bulk's, the outage
/// window counts from it, and no CSV row is dated 1970 or 2038.
#[test]
fn a_lone_stray_stamp_does_not_move_the_start_or_end_of_the_log() {
    let mut done = (false, false);
    let path = edited("silent-stray.mcap", |m, t, _| match m {
        Msg::Fix(f) if !done.0 => {
            done.0 = true;
            let mut stray = f.clone();
            stray.header.stamp = Time { sec: 0, nanosec: 0 };
            // Written first: log time 0 too.
            Edit::Then(Box::new(Msg::Fix(stray)))
        }
        Msg::Joints(j) if t > 30.0 && !done.1 => {
            done.1 = true;
            let mut stray = j.clone();
            stray.header.stamp = Time { sec: i32::MAX, nanosec: 0 };
            // Received on time: a sane log time, the stamp in 2038.
            let log_time = j.header.stamp.to_ns() as u64;
            Edit::ThenAt(Box::new(Msg::Joints(stray)), log_time)
        }
        _ => Edit::Keep,
    });
    let (code, out, err, rows) = run(&path, &["--gnss-outage", "20:-5"]);
    assert_eq!(code, Some(0), "{err}");
    let duration: f64 = out
        .lines()
        .find_map(|l| l.strip_prefix("duration: "))
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((duration - 60.0).abs() < 0.5, "duration {duration} s\n{out}");
    assert_eq!(skip_count(&out, "/gps/fix", "stray stamp"), 1, "{out}");
    assert_eq!(skip_count(&out, "/joint_states", "stray stamp"), 1, "{out}");
    warning(&err, &["lone stamp far from their channel's others"]);
    let withheld = number_after(filter_line(&out, "gyro"), "withheld (outage) ");
    assert!(withheld > 300, "the outage withheld {withheld} fixes\n{out}");
    let stamps = column(&rows, 0);
    let (lo, hi) =
        (stamps.iter().copied().fold(f64::MAX, f64::min), stamps.iter().copied().fold(0.0, f64::max));
    assert!(hi - lo < 61e9, "CSV stamps span {:.0} s", (hi - lo) * 1e-9);
}

// ---- item 7: a block of messages with one stamp ----

/// 30 s of wheel messages all stamped with the block's first stamp. With the log times going on
/// (receive times), the stamps are rebuilt from them and the run says so; the estimates stay
/// on truth. With the log times frozen too, the repeats are skipped and counted.
#[test]
fn a_block_of_wheel_messages_with_one_stamp_is_rebuilt_from_log_times_or_counted() {
    let truth = truth(&drive().1);
    for sane_log_times in [true, false] {
        let mut frozen = None;
        let name = format!("silent-frozen-{sane_log_times}.mcap");
        let path = edited(&name, |m, t, _| {
            if let Msg::Joints(j) = m
                && (15.0..45.0).contains(&t)
            {
                let true_ns = j.header.stamp.to_ns();
                j.header.stamp = *frozen.get_or_insert(j.header.stamp);
                if sane_log_times {
                    return Edit::At(true_ns as u64);
                }
            }
            Edit::Keep
        });
        let (code, out, err, rows) = run(&path, &[]);
        assert_eq!(code, Some(0), "{err}");
        if sane_log_times {
            let w = warning(&err, &["/joint_states", "header stamps rebuilt from the log times"]);
            assert!(w.contains("2999 header stamps") && w.contains("30.0 s"), "{w}");
            for filter in ["wheelspeed", "gyro"] {
                let worst =
                    rows_of(&rows, &path, filter).iter().map(|r| error_m(r, &truth)).fold(0.0, f64::max);
                assert!(worst < 0.5, "{filter}: {worst:.2} m from truth at worst");
                let stamps: Vec<f64> =
                    rows_of(&rows, &path, filter).iter().map(|r| r[0].parse().unwrap()).collect();
                let gap = stamps.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
                assert!(gap < 0.2e9, "{filter}: a hole of {:.1} s in the estimates", gap * 1e-9);
            }
        } else {
            assert!(skip_count(&out, "/joint_states", "repeated stamp") >= 2990, "{out}");
            warning(&err, &["repeated their channel's previous stamp", "skipped"]);
        }
    }
}

// ---- item 8: log times shuffled ----

/// A tiny deterministic generator for the tests' shuffles.
fn xorshift(state: &mut u64) -> u64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    *state
}

/// Every message's log time shuffled at random over the whole drive: the file order says
/// nothing. With a reorder window of 0.5 s, the outputs stay in stamp order (they went
/// backwards, 115 fixes were gated and the distance doubled), what the window cannot place is
/// skipped, counted and named with the window that would place it; with that window the run is
/// right.
#[test]
fn log_times_shuffled_at_random_keep_the_outputs_in_stamp_order() {
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let path = edited("silent-shuffled.mcap", |m, t, _| {
        let t0 = m.stamp_ns() - (t * 1e9).round() as i64;
        Edit::At(t0 as u64 + xorshift(&mut rng) % 60_000_000_000)
    });
    let conf = config("silent-shuffled-short.toml", "[input]\nreorder_window_s = 0.5\n");
    let (code, out, err, rows) = run(&path, &["--config", s(&conf)]);
    assert_eq!(code, Some(0), "{err}");
    for filter in ["wheelspeed", "gyro"] {
        let stamps: Vec<i64> = rows_of(&rows, &path, filter).iter().map(|r| r[0].parse().unwrap()).collect();
        let back = stamps.windows(2).filter(|w| w[1] < w[0]).count();
        assert_eq!(back, 0, "{filter}: the CSV stamps go backwards {back} times");
        assert_eq!(number_after(filter_line(&out, filter), "gated "), 0, "{out}");
    }
    assert!(skip_count(&out, "/joint_states", "out of order beyond the reorder window") > 1000, "{out}");
    let w = warning(&err, &["later in the file than the reorder window of 0.5 s", "reorder_window_s = "]);
    let window: f64 =
        w.split("reorder_window_s = ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!((20.0..=80.0).contains(&window), "{w}");
    let distance: f64 = out
        .lines()
        .find_map(|l| l.strip_prefix("distance: "))
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(distance < 600.0, "distance {distance} m\n{out}");
    // With the window it asks for, everything is placed and the drive is right.
    let conf = config("silent-shuffled.toml", &format!("[input]\nreorder_window_s = {window}\n"));
    let (code, out, err, rows) = run(&path, &["--config", s(&conf)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(!out.contains("reorder window"), "{out}");
    let last = rows_of(&rows, &path, "gyro").last().copied().unwrap().clone();
    let e = error_m(&last, &truth(&drive().1));
    assert!(e < 0.5, "ends {e:.2} m from truth");
}

// ---- item 11: the frame of a GNSS velocity ----

fn with_velocity_frame(name: &str, frame: &str, body: bool) -> PathBuf {
    edited(name, |m, _, _| {
        if let Msg::Velocity(v) = m {
            frame.clone_into(&mut v.header.frame_id);
            if body {
                let speed = v.twist.linear.x.hypot(v.twist.linear.y);
                v.twist.linear = Vector3 { x: speed, y: 0.0, z: 0.0 };
            }
        }
        Edit::Keep
    })
}

/// `frame_id = base_link` with x = speed: a body frame, not read as east/north (which gave a
/// 40 m error and hundreds of fixes gated) but as a speed with no course: the filters start on
/// the course between two fixes, and the run says so. A frame that is neither is an error naming
/// it and the key that says what it is; an ENU frame is used as before.
#[test]
fn gnss_velocity_frames_are_read_from_frame_id() {
    let body = with_velocity_frame("silent-vel-body.mcap", "base_link", true);
    let (code, out, err, rows) = run(&body, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("GNSS velocities in a body frame were used as speeds, with no course"), "{out}");
    for filter in ["wheelspeed", "gyro"] {
        let line = filter_line(&out, filter);
        // One speed update per window of speeds (1 s), no course updates.
        assert!(number_after(line, "velocities used ") > 50, "{line}");
        assert!(number_after(line, "gated ") < 5, "{line}");
        let last = rows_of(&rows, &body, filter).last().copied().unwrap().clone();
        let e = error_m(&last, &truth(&drive().1));
        assert!(e < 1.0, "{filter}: ends {e:.2} m from truth");
    }
    let unknown = with_velocity_frame("silent-vel-camera.mcap", "camera_optical", false);
    let (code, _, err, _) = run(&unknown, &[]);
    assert_eq!(code, Some(2), "{err}");
    let line = err.lines().find(|l| l.starts_with("wsnav-cli: error:")).unwrap();
    for needle in ["silent-vel-camera.mcap", "/gps/fix_velocity", "'camera_optical'", "gnss_velocity_frame"] {
        assert!(line.contains(needle), "missing {needle}: {line}");
    }
    let conf = config("silent-vel-enu.toml", "[topics]\ngnss_velocity_frame = \"enu\"\n");
    let (code, out, err, rows) = run(&unknown, &["--config", s(&conf)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(number_after(filter_line(&out, "gyro"), "velocities used ") > 500, "{out}");
    let (_, _, _, plain) = run(&with_velocity_frame("silent-vel-map.mcap", "map", false), &[]);
    assert_eq!(rows, plain, "an ENU frame named or configured reads the same");
}

// ---- item 12: a schema with another field order ----

/// The drive with its Imu channel's schema (and messages) in another field order: linear
/// acceleration before angular velocity, under the standard name.
fn imu_reordered(name: &str) -> PathBuf {
    let bytes = std::fs::read(&drive().0).unwrap();
    let path = temp_path(name);
    let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::WriteOptions::new().profile("ros2").create(f).unwrap();
    let mut channels = BTreeMap::new();
    let swapped = MessageType::Imu.definition().replace(
        "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n\n\
         geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
        "geometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n\n\
         geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\n",
    );
    assert_ne!(swapped, MessageType::Imu.definition());
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        let is_imu = schema.name == "sensor_msgs/msg/Imu";
        let id = *channels.entry(m.channel.id).or_insert_with(|| {
            let data: &[u8] = if is_imu { swapped.as_bytes() } else { &schema.data };
            let sid = w.add_schema(&schema.name, &schema.encoding, data).unwrap();
            w.add_channel(sid, &m.channel.topic, &m.channel.message_encoding, &m.channel.metadata).unwrap()
        });
        let data = if is_imu {
            // The same message in the log's layout: acceleration where we read angular velocity.
            let mut imu = Imu::decode(&m.data).unwrap();
            imu.linear_acceleration = Vector3 { x: 0.4, y: -0.2, z: 9.81 };
            core::mem::swap(&mut imu.angular_velocity, &mut imu.linear_acceleration);
            imu.encode(Endian::Little)
        } else {
            m.data.to_vec()
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: 0,
            log_time: m.log_time,
            publish_time: m.log_time,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
    path
}

#[test]
fn an_imu_schema_in_another_field_order_is_refused_naming_both_fields() {
    let path = imu_reordered("silent-imu-order.mcap");
    let (code, _, err, _) = run(&path, &[]);
    assert_eq!(code, Some(1), "{err}");
    let line = err.lines().find(|l| l.starts_with("wsnav-cli: error:")).unwrap();
    for needle in [
        "no IMU (imu: sensor_msgs/msg/Imu, needed by gyro) channel",
        "/imu/data (sensor_msgs/msg/Imu) is refused",
        "'linear_acceleration.x:float64' in the log",
        "'angular_velocity.x:float64' in wsnav's definition",
    ] {
        assert!(line.contains(needle), "missing {needle}: {line}");
    }
    let conf = config("silent-imu-order-config.toml", "[topics]\nimu = \"/imu/data\"\n");
    let (code, _, err, _) = run(&path, &["--config", s(&conf)]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("/imu/data") && err.contains("'linear_acceleration.x:float64' in the log"), "{err}");
    // A wheel-speed run does not need it: it runs, and says the channel is not read.
    let o = cli(&["run", s(&path), "--filter", "wheelspeed"]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    warning(
        &err,
        &["/imu/data (sensor_msgs/msg/Imu) is not read as imu", "field 9 is 'linear_acceleration.x"],
    );
}

// ---- item 15: error messages that say what is wrong ----

#[test]
fn a_json_encoded_joint_state_channel_is_named_with_its_encoding() {
    for (encoding, schema_encoding, name) in
        [("json", "jsonschema", "sensor_msgs/msg/JointState"), ("ros1", "ros1msg", "sensor_msgs/JointState")]
    {
        let path = temp_path(&format!("silent-{encoding}-joints.mcap"));
        let mut log = crate::util::RawLog::create(&path, None);
        let schema = log.writer.add_schema(name, schema_encoding, b"{}").unwrap();
        let id = log.writer.add_channel(schema, "/joint_states", encoding, &BTreeMap::new()).unwrap();
        log.write(id, 1, b"{\"name\": []}");
        let fix = MessageType::NavSatFix;
        let schema = log.writer.add_schema(fix.name(), "ros2msg", fix.definition().as_bytes()).unwrap();
        let fid = log.writer.add_channel(schema, "/gps/fix", "cdr", &BTreeMap::new()).unwrap();
        log.write(
            fid,
            1,
            &NavSatFix { latitude: 37.0, longitude: -122.0, ..NavSatFix::default() }.encode(Endian::Little),
        );
        log.finish();
        let o = cli(&["run", s(&path), "--filter", "wheelspeed"]);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("no wheel"), "{err}");
        assert!(
            err.contains(&format!(
                "/joint_states is {name} but its messages are encoded as '{encoding}', not CDR"
            )),
            "{err}"
        );
    }
}

#[test]
fn one_joint_for_both_wheels_is_a_config_error_saying_so() {
    let conf = config(
        "silent-one-joint.toml",
        "[joints]\nleft = \"rear_left_wheel_joint\"\nright = \"rear_left_wheel_joint\"\n",
    );
    let (code, _, err, _) = run(&drive().0, &["--config", s(&conf)]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("silent-one-joint.toml")
            && err.contains("both map to the joint 'rear_left_wheel_joint'"),
        "{err}"
    );
}

#[test]
fn a_negative_outage_start_is_explained_and_minus_zero_is_no_exception() {
    for window in ["-10:20", "-0:-5", "-0.5:30"] {
        let (code, _, err, _) = run(&drive().0, &["--gnss-outage", window]);
        assert_eq!(code, Some(2), "{window}: {err}");
        assert!(
            err.contains("start cannot be negative") && err.contains("only the end may count back"),
            "{err}"
        );
        // The log's span is named (issue 21: it was not, beside Python's).
        assert!(err.contains("the log spans 0..60.0 s"), "{err}");
    }
}

// ---- items 13, 14: bounds and outage windows ----

#[test]
fn a_tuning_value_out_of_bounds_is_an_error_naming_its_range() {
    let conf = config("silent-tuning.toml", "[tuning]\ninitial_radius_sigma_m = 1e150\n");
    let (code, _, err, _) = run(&drive().0, &["--config", s(&conf)]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("initial_radius_sigma_m = 1e+150 m is outside its range 0.0 ..= 0.1 m"), "{err}");
    // At the top of every range that has a finite top, no negative or non-finite radius reaches the CSV.
    let text: String = wsnav_core::Tuning::FIELDS
        .iter()
        .filter(|f| f.name.starts_with("initial_radius") || f.name.starts_with("process_radius"))
        .map(|f| format!("{} = {}\n", f.name, f.max))
        .fold(String::from("[tuning]\n"), |t, line| t + &line);
    let conf = config("silent-tuning-max.toml", &text);
    let (code, _, err, rows) = run(&drive().0, &["--config", s(&conf)]);
    assert_eq!(code, Some(0), "{text}{err}");
    for c in [9, 10] {
        let radii = column(&rows, c);
        assert!(
            radii.iter().all(|r| r.is_finite() && *r > 0.0),
            "radius column {c}: {:?}",
            radii.iter().find(|r| !(r.is_finite() && **r > 0.0))
        );
    }
}

#[test]
fn an_outage_outside_the_log_is_an_error_naming_the_span() {
    let (code, _, err, _) = run(&drive().0, &["--gnss-outage", "1000:2000"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("1000.0..2000.0 s is outside the log") && err.contains("0..60.0 s"), "{err}");
}

// ---- item 17: fewer estimates than the output rate ----

#[test]
fn wheels_slower_than_the_output_rate_are_named_as_the_reason() {
    let path = edited("silent-wheels-1hz.mcap", |m, _, i| match m {
        Msg::Joints(_) if i % 100 != 0 => Edit::Drop,
        _ => Edit::Keep,
    });
    let (code, out, err, _) = run(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    let line = out.lines().find(|l| l.starts_with("estimates: ")).unwrap_or_else(|| panic!("{out}"));
    assert!(line.contains("output rate 10 Hz") && line.contains("wheels arrive at 1.0"), "{line}");
    let (_, out, _, _) = run(&drive().0, &[]);
    let line = out.lines().find(|l| l.starts_with("estimates: ")).unwrap();
    assert!(!line.contains("fewer"), "{line}");
}

// ---- item 2: fixes without altitude ----

#[test]
fn fixes_without_altitude_are_used_and_the_outputs_say_the_height_is_unknown() {
    let path = edited("silent-nan-alt.mcap", |m, _, _| {
        if let Msg::Fix(f) = m {
            f.altitude = f64::NAN;
        }
        Edit::Keep
    });
    let fox = path.with_extension("out.mcap");
    let (code, out, err, rows) = run(&path, &["--out", s(&fox)]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(number_after(filter_line(&out, "gyro"), "refused "), 0, "{out}");
    let header = csv_header(&path);
    let alt = header.iter().position(|h| h == "origin_alt_m").unwrap();
    assert!(rows.iter().all(|r| r[alt].is_empty()), "the origin's height is unknown: {:?}", rows[0]);
    let last = rows_of(&rows, &path, "gyro").last().copied().unwrap().clone();
    assert!(error_m(&last, &truth(&drive().1)) < 0.5);
    let bytes = std::fs::read(&fox).unwrap();
    let mut fixes = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic.ends_with("/fix")
            || m.channel.schema.as_ref().is_some_and(|s| s.name == "foxglove.LocationFix")
        {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert!(v["altitude"].is_null(), "{v}");
            fixes += 1;
        }
    }
    assert!(fixes > 100);
}

// ---- the core's counters, each one warning line ----

/// Wheel angles published modulo 2 pi: unwrapped (the run is the same as the unwrapped log's),
/// counted and named with the key that makes it explicit; with `[joints] angle_wraps = true`
/// the source unwraps them, silently.
#[test]
fn wrapped_wheel_angles_are_unwrapped_and_named() {
    use core::f64::consts::TAU;
    let path = edited("silent-wraps.mcap", |m, _, _| {
        if let Msg::Joints(j) = m {
            for p in &mut j.position {
                *p = p.rem_euclid(TAU);
            }
        }
        Edit::Keep
    });
    let (_, _, _, plain) = run(&drive().0, &[]);
    let (code, _, err, rows) = run(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    let w = warning(&err, &["wheelspeed:", "wheel angle wraps unwrapped", "angle_wraps = true"]);
    assert!(number_after(w, "wheelspeed: ") > 100, "{w}");
    let conf = config("silent-wraps.toml", "[joints]\nangle_wraps = true\n");
    let (code, _, err, explicit) = run(&path, &["--config", s(&conf)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("wraps"), "{err}");
    for r in [&rows, &explicit] {
        let (a, b) = (r.last().unwrap(), plain.last().unwrap());
        let d = metres_between(
            (a[2].parse().unwrap(), a[3].parse().unwrap()),
            (b[2].parse().unwrap(), b[3].parse().unwrap()),
        );
        assert!(d < 0.01, "{d} m from the unwrapped log's end");
    }
}

#[test]
fn a_stuck_wheel_is_named() {
    let mut frozen = None;
    let path = edited("silent-stuck.mcap", |m, t, _| {
        if let Msg::Joints(j) = m
            && (30.0..35.0).contains(&t)
        {
            j.position[1] = *frozen.get_or_insert(j.position[1]);
        }
        Edit::Keep
    });
    let (code, _, err, _) = run(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    for filter in ["wheelspeed", "gyro"] {
        warning(&err, &[&format!("{filter}:"), "a wheel sensor stuck while the other turned"]);
    }
}

/// Beyond 2 km of the origin the filter's plane moves with the car (the core's item 1): the run
/// says so on its summary, and the estimates stay on truth.
#[test]
fn a_long_drive_moves_the_plane_and_says_so() {
    let (log, truth_csv) = (temp_path("silent-highway.mcap"), temp_path("silent-highway-truth.csv"));
    let o = cli(&[
        "simulate",
        "--scenario",
        "highway",
        "--seed",
        "2",
        "--duration",
        "150",
        "--wheel-rate",
        "100",
        "--out",
        s(&log),
        "--truth",
        s(&truth_csv),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let (code, out, err, rows) = run(&log, &[]);
    assert_eq!(code, Some(0), "{err}");
    let line =
        out.lines().find(|l| l.contains("ENU plane moved with the car")).unwrap_or_else(|| panic!("{out}"));
    assert!(number_after(line, "car ") >= 1, "{line}");
    let last = rows_of(&rows, &log, "gyro").last().copied().unwrap().clone();
    let e = error_m(&last, &truth(&truth_csv));
    assert!(e < 1.0, "ends {e:.2} m from truth");
}

// ---- calibration files (issue 9): --calibration-out / --calibration-in ----

/// `run --filter FILTER --csv` (one filter: no `filter` column): (exit code, stderr, the
/// first CSV row by column name).
fn run_one(log: &Path, filter: &str, extra: &[&str]) -> (Option<i32>, String, BTreeMap<String, f64>) {
    let csv = log.with_extension(format!("{filter}.csv"));
    let mut args = vec!["run", s(log), "--filter", filter, "--csv", s(&csv)];
    args.extend_from_slice(extra);
    let o = cli(&args);
    let (_, err) = text(&o);
    let body = std::fs::read_to_string(&csv).unwrap_or_default();
    let mut lines = body.lines();
    let first = match (lines.next(), lines.next()) {
        (Some(h), Some(r)) => {
            h.split(',').map(str::to_owned).zip(r.split(',').map(|v| v.parse().unwrap_or(f64::NAN))).collect()
        }
        _ => BTreeMap::new(),
    };
    (o.status.code(), err, first)
}

#[test]
fn a_calibration_written_at_the_end_starts_the_next_drive() {
    let (log, _) = drive();
    let cal = temp_path("silent-cal.json");
    let o = cli(&["run", s(log), "--filter", "gyro", "--calibration-out", s(&cal)]);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("calibration: ") && err.contains("silent-cal.json (gyro)"), "{err}");
    let c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cal).unwrap()).unwrap();
    let left = c["radius_left_m"].as_f64().unwrap();
    assert!((left - 0.315).abs() < 2e-3, "{c}");
    assert!((c["gyro"]["scale"].as_f64().unwrap() - 1.01).abs() < 5e-3, "{c}");
    // The next drive of the car: another seed. Warm, it starts at the calibration, surer.
    let next = temp_path("silent-next.mcap");
    let o = cli(&[
        "simulate",
        "--scenario",
        "garage",
        "--seed",
        "8",
        "--duration",
        "30",
        "--wheel-rate",
        "100",
        "--out",
        s(&next),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let (code, err, warm) = run_one(&next, "gyro", &["--calibration-in", s(&cal)]);
    assert_eq!(code, Some(0), "{err}");
    let warm_left = warm["radius_left_m"];
    assert!((warm_left - left).abs() < 1e-3, "warm start at {warm_left}, calibration {left}");
    let (_, _, cold) = run_one(&next, "gyro", &[]);
    assert!((cold["radius_left_m"] - 0.31).abs() < 1e-9, "{cold:?}");
    let (w, c) = (warm["var_radius_left_m"], cold["var_radius_left_m"]);
    assert!(w < c, "warm variance {w} not below cold {c}");
}

#[test]
fn with_two_filters_each_has_its_calibration_file() {
    let (log, _) = drive();
    let cal = temp_path("silent-both.json");
    let o = cli(&["run", s(log), "--filter", "both", "--calibration-out", s(&cal)]);
    assert!(o.status.success(), "{:?}", text(&o));
    let (ws, gy) = (temp_path("silent-both.wheelspeed.json"), temp_path("silent-both.gyro.json"));
    let w: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&ws).unwrap()).unwrap();
    let g: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&gy).unwrap()).unwrap();
    assert!(w["gyro"].is_null() && g["gyro"].is_object(), "{w} {g}");
    assert!(!cal.exists());
    let (code, _, err, _) = run(log, &["--calibration-in", s(&cal)]);
    assert_eq!(code, Some(0), "{err}");
    std::fs::remove_file(&gy).unwrap();
    let (code, _, err, _) = run(log, &["--calibration-in", s(&cal)]);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("silent-both.gyro.json") && err.contains("--calibration-in for gyro"), "{err}");
}

#[test]
fn another_vehicles_calibration_is_refused_naming_the_file_and_both_vehicles() {
    let (log, _) = drive();
    let a = config("silent-car-a.toml", "[vehicle]\nid = \"car-A\"\n");
    let b = config("silent-car-b.toml", "[vehicle]\nid = \"car-B\"\n");
    let cal = temp_path("silent-car-a.json");
    let o = cli(&["run", s(log), "--filter", "wheelspeed", "--config", s(&a), "--calibration-out", s(&cal)]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(std::fs::read_to_string(&cal).unwrap().contains("\"vehicle\": \"car-A\""));
    let o = cli(&["run", s(log), "--filter", "wheelspeed", "--config", s(&b), "--calibration-in", s(&cal)]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for needle in ["silent-car-a.json", "vehicle 'car-A'", "vehicle.id: 'car-B'", "another vehicle"] {
        assert!(err.contains(needle), "missing {needle}: {err}");
    }
    // A file that is no calibration is an input error naming it.
    let bad = temp_path("silent-not-a-cal.json");
    std::fs::write(&bad, "{\"radius_left_m\": \"big\"}").unwrap();
    let o = cli(&["run", s(log), "--filter", "wheelspeed", "--calibration-in", s(&bad)]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("silent-not-a-cal.json: not a wsnav calibration"), "{err}");
}

/// Another car's calibration without ids (a spare tyre 5 cm small on the right): the GNSS
/// contradicts it, the core reopens it, and the run says so.
#[test]
fn a_calibration_the_drive_contradicts_is_reopened_and_named() {
    let spare = temp_path("silent-spare.mcap");
    let o = cli(&[
        "simulate",
        "--scenario",
        "spare-tyre",
        "--seed",
        "3",
        "--duration",
        "60",
        "--wheel-rate",
        "100",
        "--out",
        s(&spare),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let cal = temp_path("silent-spare.json");
    let o = cli(&["run", s(&spare), "--filter", "wheelspeed", "--calibration-out", s(&cal)]);
    assert!(o.status.success(), "{:?}", text(&o));
    let (code, err, _) = run_one(&drive().0, "wheelspeed", &["--calibration-in", s(&cal)]);
    assert_eq!(code, Some(0), "{err}");
    warning(&err, &["wheelspeed:", "the calibration it started from was reopened"]);
}

// ---- item 10: a drive that starts backing up ----

/// The reversing drive (log, truth): out of a parking space backwards at 1.5 m/s, then town.
fn reversing() -> &'static (PathBuf, PathBuf) {
    static DRIVE: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    DRIVE.get_or_init(|| {
        let (log, truth_csv) = (temp_path("silent-reversing.mcap"), temp_path("silent-reversing-truth.csv"));
        let o = cli(&[
            "simulate",
            "--scenario",
            "reversing",
            "--seed",
            "1",
            "--duration",
            "60",
            "--wheel-rate",
            "100",
            "--out",
            s(&log),
            "--truth",
            s(&truth_csv),
        ]);
        assert!(o.status.success(), "{:?}", text(&o));
        (log, truth_csv)
    })
}

/// The reversing drive with unsigned wheels (ABS tick counts: the angles only grow).
fn reversing_unsigned() -> PathBuf {
    let (mut prev, mut sum) = (None::<[f64; 2]>, [0.0; 2]);
    edited_from(&reversing().0, "silent-reversing-unsigned.mcap", |m, _, _| {
        if let Msg::Joints(j) = m {
            let now = [j.position[0], j.position[1]];
            if let Some(p) = prev {
                sum[0] += (now[0] - p[0]).abs();
                sum[1] += (now[1] - p[1]).abs();
            }
            prev = Some(now);
            j.position = sum.to_vec();
        }
        Edit::Keep
    })
}

/// Courses from 1 m/s: the filters initialise while the car backs up.
const EARLY_COURSE: &str = "[tuning]\ncourse_min_speed_mps = 1.0\n";

/// Signed wheels: the filters start the right way round and the drive ends on truth, also when
/// they initialise while backing up. Unsigned wheels initialised while backing up: the course
/// turning round after the standstill is taken as the change of direction, and the run says so.
#[test]
fn a_drive_that_starts_backing_up_ends_on_truth_and_a_direction_change_is_named() {
    let (log, truth_csv) = reversing();
    let truth = truth(truth_csv);
    let early = config("silent-early-course.toml", EARLY_COURSE);
    for extra in [vec![], vec!["--config", s(&early)]] {
        let (code, _, err, rows) = run(log, &extra);
        assert_eq!(code, Some(0), "{err}");
        for filter in ["wheelspeed", "gyro"] {
            let last = rows_of(&rows, log, filter).last().copied().unwrap().clone();
            let e = error_m(&last, &truth);
            assert!(e < 1.0, "{filter} {extra:?}: ends {e:.2} m from truth");
        }
    }
    let unsigned = reversing_unsigned();
    let (code, _, err, _) = run(&unsigned, &["--config", s(&early)]);
    assert_eq!(code, Some(0), "{err}");
    warning(&err, &["wheelspeed:", "the GNSS course turned round after a standstill"]);
}

/// Unsigned wheels, initialised while backing up: while the car backs up the filters take it to
/// drive forwards on a heading turned round, so the wheels' turn comes out mirrored and fixes
/// are gated; once the course turns round after the standstill, the yaw is turned round, the
/// calibration learnt backwards is forgotten, and from 15 s (5 s after setting off forwards)
/// every estimate uses GNSS and lies within 0.5 m of truth.
#[test]
fn unsigned_wheels_initialised_while_backing_up_end_on_truth() {
    let unsigned = reversing_unsigned();
    let early = config("silent-early-course-2.toml", EARLY_COURSE);
    let (code, _, err, rows) = run(&unsigned, &["--config", s(&early)]);
    assert_eq!(code, Some(0), "{err}");
    let truth = truth(&reversing().1);
    let used = csv_header(&unsigned).iter().position(|h| h == "gnss_used").unwrap();
    for filter in ["wheelspeed", "gyro"] {
        let rows = rows_of(&rows, &unsigned, filter);
        let t0: i64 = rows[0][0].parse().unwrap();
        let late: Vec<_> =
            rows.iter().filter(|r| r[0].parse::<i64>().unwrap() - t0 > 15_000_000_000).collect();
        assert!(late.len() > 300, "{filter}: {} estimates after 15 s", late.len());
        for r in late {
            assert_eq!(r[used], "1", "{filter}: GNSS not used at {}", r[0]);
            let e = error_m(r, &truth);
            assert!(e < 0.5, "{filter}: {e:.2} m from truth at {}", r[0]);
        }
    }
}

/// Wrapped wheel angles across a gap of dropped messages (0.2 s at 10 m/s: each wheel turns
/// 6.4 rad, a turn and a little): declared with `[joints] angle_wraps = true`, the source
/// unwraps from the wheels' rate and the drive ends where the unwrapped log's does.
#[test]
fn wrapped_angles_across_a_gap_keep_their_turns_when_declared() {
    use core::f64::consts::TAU;
    let path = edited("silent-wraps-gap.mcap", |m, t, _| match m {
        Msg::Joints(_) if (30.0..30.2).contains(&t) => Edit::Drop,
        Msg::Joints(j) => {
            for p in &mut j.position {
                *p = p.rem_euclid(TAU);
            }
            Edit::Keep
        }
        _ => Edit::Keep,
    });
    let gap = edited("silent-gap.mcap", |m, t, _| match m {
        Msg::Joints(_) if (30.0..30.2).contains(&t) => Edit::Drop,
        _ => Edit::Keep,
    });
    let (_, _, _, plain) = run(&gap, &[]);
    let conf = config("silent-wraps-gap.toml", "[joints]\nangle_wraps = true\n");
    let (code, _, err, rows) = run(&path, &["--config", s(&conf)]);
    assert_eq!(code, Some(0), "{err}");
    let (a, b) = (rows.last().unwrap(), plain.last().unwrap());
    let d = metres_between(
        (a[2].parse().unwrap(), a[3].parse().unwrap()),
        (b[2].parse().unwrap(), b[3].parse().unwrap()),
    );
    assert!(d < 0.01, "{d} m from the unwrapped log's end");
}

/// The same without the declaration: the core's unwrapping takes a step within half a turn as
/// it is, whatever the wheel's rate predicts, so across the gap each wheel loses a turn.
#[test]

fn wrapped_angles_across_a_gap_keep_their_turns_undeclared() {
    use core::f64::consts::TAU;
    let path = edited("silent-wraps-gap-2.mcap", |m, t, _| match m {
        Msg::Joints(_) if (30.0..30.2).contains(&t) => Edit::Drop,
        Msg::Joints(j) => {
            for p in &mut j.position {
                *p = p.rem_euclid(TAU);
            }
            Edit::Keep
        }
        _ => Edit::Keep,
    });
    let gap = edited("silent-gap-2.mcap", |m, t, _| match m {
        Msg::Joints(_) if (30.0..30.2).contains(&t) => Edit::Drop,
        _ => Edit::Keep,
    });
    let (_, _, _, plain) = run(&gap, &[]);
    let (code, _, err, rows) = run(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    for (a, b) in rows.iter().zip(&plain) {
        let d = metres_between(
            (a[2].parse().unwrap(), a[3].parse().unwrap()),
            (b[2].parse().unwrap(), b[3].parse().unwrap()),
        );
        assert!(d < 0.05, "{d} m from the unwrapped log's at {}", a[0]);
    }
}

#[test]
fn an_imu_channel_without_messages_is_said_for_the_gyro_filter() {
    // The simulated drive with its IMU channel registered but none of its messages written.
    let path =
        edited(
            "silent-imu-empty.mcap",
            |m, _, _| if matches!(m, Msg::Imu(_)) { Edit::Drop } else { Edit::Keep },
        );
    let (code, _, err, _) = run(&path, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("gyro read no gyro sample: its heading is the wheels' alone"), "{err}");
    assert!(!err.contains("wheelspeed read no gyro"), "{err}");
    // With its gyro, no such warning.
    let (code, _, err, _) = run(&drive().0, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("no gyro sample"), "{err}");
}
