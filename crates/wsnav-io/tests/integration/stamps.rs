//! The source's stamp guard and reorder buffer on hand-made logs: lone outliers, frozen
//! stamps, clock epochs, wrapped angles, schema layouts (issue 12; the CLI's view of each is in
//! `crates/wsnav-cli/tests/integration/silent.rs`).

use core::f64::consts::TAU;

use wsnav_core::measurement::{Measurement, WheelSample};
use wsnav_io::decode::{DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT, DecodeConfig};
use wsnav_io::schema::MessageType;
use wsnav_io::source::{Source, TopicConfig};
use wsnav_io::{McapSource, Sensor};

use crate::util::{RawLog, drain, joint_state, temp_path};

const NAMES: [&str; 2] = [DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT];
const T0: i64 = 1_700_000_000_000_000_000;

/// 100 Hz wheels for `n` samples; `stamp(i)` and `log(i)` give each message's header stamp and
/// log time, `angle(i)` its two angles.
fn wheels_log(
    name: &str,
    n: usize,
    stamp: impl Fn(usize) -> i64,
    log: impl Fn(usize) -> u64,
    angle: impl Fn(usize) -> [f64; 2],
) -> std::path::PathBuf {
    let path = temp_path(name);
    let mut raw = RawLog::create(&path, Some(mcap::Compression::Zstd));
    let ch = raw.channel("/joint_states", MessageType::JointState);
    for i in 0..n {
        raw.write(ch, log(i), &joint_state(stamp(i), &NAMES, &angle(i)));
    }
    raw.finish();
    path
}

fn at(i: usize) -> i64 {
    T0 + i as i64 * 10_000_000
}

#[test]
fn a_lone_stray_stamp_is_skipped_and_a_clock_jump_goes_through() {
    // Message 0 stamped 0; message 500 stamped in 2038 (log time sane); at 700 the clock jumps
    // an hour forward and stays.
    let stamp = |i: usize| match i {
        0 => 0,
        500 => i64::from(i32::MAX) * 1_000_000_000,
        i if i >= 700 => at(i) + 3_600_000_000_000,
        i => at(i),
    };
    let path = wheels_log("stamps-stray.mcap", 1000, stamp, |i| at(i) as u64, |i| [i as f64 * 0.1; 2]);
    let (items, skips, error) = drain(McapSource::open(&path, &TopicConfig::default()).unwrap());
    assert!(error.is_none());
    let skipped: Vec<u64> = skips.iter().map(|s| s.index).collect();
    assert_eq!(skipped, [0, 500]);
    assert!(skips.iter().all(|s| s.reason.summary() == "stray stamp (a lone outlier)"), "{skips:?}");
    assert_eq!(items.len(), 998);
    assert!(items.windows(2).all(|w| w[0].measurement.stamp_ns <= w[1].measurement.stamp_ns));
    assert_eq!(items.last().unwrap().measurement.stamp_ns, at(999) + 3_600_000_000_000);
}

#[test]
fn frozen_stamps_are_rebuilt_from_log_times_or_skipped() {
    let frozen = |i: usize| if (100..400).contains(&i) { at(100) } else { at(i) };
    // Log times go on: rebuilt, every message kept, on the true stamps (offset 1 ms).
    let path =
        wheels_log("stamps-frozen.mcap", 600, frozen, |i| (at(i) + 1_000_000) as u64, |i| [i as f64; 2]);
    let source = McapSource::open(&path, &TopicConfig::default()).unwrap();
    let mut source: Box<dyn Source> = Box::new(source);
    let (items, skips, _) = drain(source.by_ref());
    assert!(skips.is_empty(), "{skips:?}");
    let stamps: Vec<i64> = items.iter().map(|i| i.measurement.stamp_ns).collect();
    assert_eq!(stamps, (0..600).map(at).collect::<Vec<_>>());
    let d = source.diagnostics();
    assert_eq!(d.rebuilt_stamps.len(), 1);
    let r = &d.rebuilt_stamps[0];
    assert_eq!((r.topic.as_str(), r.count, r.first_index), ("/joint_states", 299, 101));
    assert_eq!(r.longest_frozen_ns, 299 * 10_000_000);
    // Log times frozen too: the first repeat goes through (a duplicate), the others are skipped.
    let path = wheels_log("stamps-frozen-log.mcap", 600, frozen, |i| frozen(i) as u64, |i| [i as f64; 2]);
    let (items, skips, _) = drain(McapSource::open(&path, &TopicConfig::default()).unwrap());
    assert_eq!(skips.len(), 298);
    assert!(skips.iter().all(|s| s.reason.summary() == "repeated stamp (frozen clock)"));
    assert_eq!(items.len(), 302);
}

#[test]
fn a_clock_set_back_for_good_hands_out_the_old_epoch_first() {
    // From message 300 on, stamps three years earlier: no message is "late".
    let year = 365 * 86_400_000_000_000_i64;
    let stamp = |i: usize| if i >= 300 { at(i) - 3 * year } else { at(i) };
    let path = wheels_log("stamps-epoch.mcap", 600, stamp, |i| at(i) as u64, |i| [i as f64; 2]);
    let (items, skips, _) = drain(McapSource::open(&path, &TopicConfig::default()).unwrap());
    assert!(skips.is_empty(), "{skips:?}");
    let indexes: Vec<u64> = items.iter().map(|i| i.index).collect();
    assert_eq!(indexes, (0..600).collect::<Vec<_>>());
}

#[test]
fn angles_that_wrap_are_unwrapped_when_the_config_says_so() {
    let true_angle = |i: usize| [i as f64 * 0.3, i as f64 * 0.31];
    let path = wheels_log(
        "stamps-wraps.mcap",
        500,
        at,
        |i| at(i) as u64,
        |i| {
            let [l, r] = true_angle(i);
            [l.rem_euclid(TAU), r.rem_euclid(TAU)]
        },
    );
    let config = TopicConfig {
        decode: DecodeConfig { angle_wraps: true, ..DecodeConfig::default() },
        ..TopicConfig::default()
    };
    let (items, _, _) = drain(McapSource::open(&path, &config).unwrap());
    for (i, item) in items.iter().enumerate() {
        let Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) = item.measurement.value else {
            panic!("{item:?}")
        };
        let [l, r] = true_angle(i);
        assert!((left_rad - l).abs() < 1e-9 && (right_rad - r).abs() < 1e-9, "{i}: {left_rad} {right_rad}");
    }
}

/// Messages dropped where the wheels turned more than half a turn between two left: the
/// unwrapping keeps the whole turns the wheels' rate predicts.
#[test]
fn angles_that_wrap_across_a_gap_keep_their_turns() {
    let true_angle = |i: usize| [i as f64 * 0.9, i as f64 * 0.95];
    let kept = |i: usize| !(200..205).contains(&i);
    let path = temp_path("stamps-wraps-gap.mcap");
    let mut raw = RawLog::create(&path, None);
    let ch = raw.channel("/joint_states", MessageType::JointState);
    for i in (0..400).filter(|&i| kept(i)) {
        let [l, r] = true_angle(i);
        raw.write(ch, at(i) as u64, &joint_state(at(i), &NAMES, &[l.rem_euclid(TAU), r.rem_euclid(TAU)]));
    }
    raw.finish();
    let config = TopicConfig {
        decode: DecodeConfig { angle_wraps: true, ..DecodeConfig::default() },
        ..TopicConfig::default()
    };
    let (items, _, _) = drain(McapSource::open(&path, &config).unwrap());
    let last = items.last().unwrap();
    let Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) = last.measurement.value else {
        panic!("{last:?}")
    };
    let [l, r] = true_angle(399);
    assert!((left_rad - l).abs() < 1e-6 && (right_rad - r).abs() < 1e-6, "{left_rad} {right_rad} vs {l} {r}");
}

#[test]
fn a_schema_of_another_layout_is_refused_as_a_sensor() {
    let path = temp_path("stamps-layout.mcap");
    let mut raw = RawLog::create(&path, None);
    let text = MessageType::Imu
        .definition()
        .replace("MSG: geometry_msgs/Vector3\nfloat64 x", "MSG: geometry_msgs/Vector3\nfloat32 x");
    let schema = raw.writer.add_schema("sensor_msgs/msg/Imu", "ros2msg", text.as_bytes()).unwrap();
    raw.writer.add_channel(schema, "/imu", "cdr", &std::collections::BTreeMap::new()).unwrap();
    let ch = raw.channel("/joint_states", MessageType::JointState);
    raw.write(ch, 1, &joint_state(1, &NAMES, &[0.0, 0.0]));
    raw.finish();
    let source = McapSource::open(&path, &TopicConfig::default()).unwrap();
    assert!(source.info().channel_of(Sensor::Imu).is_none());
    let d = source.diagnostics();
    assert_eq!(d.refused_channels.len(), 1);
    assert_eq!(d.refused_channels[0].sensor, Sensor::Imu);
    assert!(
        d.refused_channels[0].why.contains("'angular_velocity.x:float32' in the log"),
        "{:?}",
        d.refused_channels
    );
    let config = TopicConfig { imu: Some("/imu".into()), ..TopicConfig::default() };
    let e = McapSource::open(&path, &config).unwrap_err().to_string();
    assert!(e.contains("topic '/imu' cannot be read as imu") && e.contains("float32"), "{e}");
}
