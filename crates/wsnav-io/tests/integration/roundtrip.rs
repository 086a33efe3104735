use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_io::decode::{DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT};
use wsnav_io::schema::MessageType;
use wsnav_io::source::{ChannelInfo, TopicConfig};
use wsnav_io::{Error, McapSource, Ros2LogWriter, Sensor};

use crate::util::{RawLog, drain, joint_state, temp_path};

const NAMES: [&str; 2] = [DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT];

fn drive() -> Vec<Stamped<Measurement>> {
    let mut out = Vec::new();
    for i in 0..2000_i64 {
        let stamp_ns = 1_000_000_000 + i * 1_000_000;
        let t = i as f64 * 1e-3;
        let wheels = if i < 1000 {
            WheelSample::Angles { left_rad: 30.0 * t, right_rad: 31.0 * t }
        } else {
            WheelSample::Rates { left_radps: 30.0, right_radps: 31.0 }
        };
        out.push(Stamped { stamp_ns, value: Measurement::Wheels(wheels) });
        if i % 10 == 3 {
            out.push(Stamped { stamp_ns, value: Measurement::Gyro { yaw_rate_radps: 0.01 * t } });
        }
        if i % 100 == 7 {
            let position = Geodetic { lat_deg: 37.4 + 1e-6 * t, lon_deg: -122.1, alt_m: 5.0 };
            let sigma = if i % 200 == 7 { 1.5 } else { f64::NAN };
            out.push(Stamped {
                stamp_ns,
                value: Measurement::GnssFix(GnssFix { position, sigma_east_m: sigma, sigma_north_m: sigma }),
            });
            out.push(Stamped {
                stamp_ns,
                value: Measurement::GnssVelocity(GnssVelocity {
                    east_mps: 9.0,
                    north_mps: -1.0,
                    sigma_mps: 0.1,
                }),
            });
        }
    }
    out
}

/// NaN != NaN, so compare through the bit patterns.
fn same(a: &Measurement, b: &Measurement) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

#[test]
fn writer_then_source_gives_identical_measurements() {
    let path = temp_path("roundtrip.mcap");
    let drive = drive();
    let mut w = Ros2LogWriter::create(&path).unwrap();
    for m in &drive {
        w.write(m).unwrap();
    }
    w.finish().unwrap();

    let source = McapSource::open(&path, &TopicConfig::default()).unwrap();
    let info = source.info().clone();
    assert!(info.indexed);
    assert_eq!(info.profile.as_deref(), Some("ros2"));
    assert_eq!(info.compressions, ["zstd"]);
    let by_sensor = |s: Sensor| info.channel_of(s).map(|c: &ChannelInfo| (c.topic.as_str(), c.message_count));
    assert_eq!(by_sensor(Sensor::Wheels), Some(("/joint_states", Some(2000))));
    assert_eq!(by_sensor(Sensor::GnssFix), Some(("/gps/fix", Some(20))));
    assert_eq!(by_sensor(Sensor::GnssVelocity), Some(("/gps/fix_velocity", Some(20))));
    assert_eq!(by_sensor(Sensor::Imu), Some(("/imu/data", Some(200))));
    let c = info.channel_of(Sensor::Imu).unwrap();
    assert_eq!(c.schema_name, "sensor_msgs/msg/Imu");
    assert_eq!(c.schema_encoding, "ros2msg");
    assert_eq!(c.message_encoding, "cdr");

    let (items, skips, error) = drain(source);
    assert!(error.is_none() && skips.is_empty(), "{error:?} {skips:?}");
    assert_eq!(items.len(), drive.len());
    for (got, want) in items.iter().zip(&drive) {
        assert_eq!(got.measurement.stamp_ns, want.stamp_ns);
        assert!(same(&got.measurement.value, &want.value), "{got:?} vs {want:?}");
        assert_eq!(got.log_time_ns, want.stamp_ns as u64);
    }
    let wheel_indexes: Vec<u64> =
        items.iter().filter(|i| i.sensor == Sensor::Wheels).map(|i| i.index).collect();
    assert_eq!(wheel_indexes, (0..2000).collect::<Vec<_>>());
}

#[test]
fn out_of_order_stamps_within_the_window_come_out_sorted() {
    let path = temp_path("out_of_order.mcap");
    let mut log = RawLog::create(&path, Some(mcap::Compression::Lz4));
    let ch = log.channel("/joint_states", MessageType::JointState);
    // Stamps jitter up to 0.5 s behind the log time; ties must keep file order.
    let mut expected = Vec::new();
    for i in 0..3000_u64 {
        let log_time = 10_000_000_000 + i * 1_000_000;
        let lag = (i * 7919 % 500) * 1_000_000;
        let stamp = (log_time - lag) as i64;
        log.write(ch, log_time, &joint_state(stamp, &NAMES, &[i as f64, 0.0]));
        expected.push((stamp, i));
    }
    log.finish();
    expected.sort_by_key(|&(stamp, i)| (stamp, i));

    let (items, _, error) = drain(McapSource::open(&path, &TopicConfig::default()).unwrap());
    assert!(error.is_none());
    let got: Vec<(i64, u64)> = items.iter().map(|m| (m.measurement.stamp_ns, m.index)).collect();
    assert_eq!(got, expected);

    // Without a window nothing is reordered, and what comes out of order is skipped as late:
    // the output is in stamp order always.
    let config = TopicConfig { reorder_window_ns: 0, ..TopicConfig::default() };
    let source = McapSource::open(&path, &config).unwrap();
    let (items, skips, _) = drain(source);
    assert!(items.windows(2).all(|w| w[0].measurement.stamp_ns <= w[1].measurement.stamp_ns), "stamp order");
    assert!(skips.iter().all(|s| s.reason.summary() == "out of order beyond the reorder window"));
    assert_eq!(items.len() + skips.len(), 3000);
    assert!(skips.len() > 1000, "{} late", skips.len());
}

#[test]
fn uncompressed_chunks_read_and_skips_name_the_message() {
    let path = temp_path("uncompressed.mcap");
    let mut log = RawLog::create(&path, None);
    let ch = log.channel("/wheels", MessageType::JointState);
    log.write(ch, 1, &joint_state(1, &NAMES, &[1.0, 2.0]));
    log.write(ch, 2, &joint_state(2, &["a", "b"], &[1.0, 2.0]));
    log.write(ch, 3, &joint_state(3, &NAMES, &[1.0]));
    log.write(ch, 4, &[0, 1, 0, 0, 9]);
    log.write(ch, 5, &joint_state(5, &NAMES, &[5.0, 6.0]));
    log.finish();
    let (items, skips, error) = drain(McapSource::open(&path, &TopicConfig::default()).unwrap());
    assert!(error.is_none());
    assert_eq!(items.iter().map(|m| m.index).collect::<Vec<_>>(), [0, 4]);
    let reasons: Vec<String> = skips.iter().map(ToString::to_string).collect();
    assert_eq!(
        reasons[0],
        "/wheels message 1 skipped: JointState has no joint named 'rear_left_wheel_joint' (names: [\"a\", \"b\"])"
    );
    assert_eq!(reasons[1], "/wheels message 2 skipped: JointState position has 1 entries but name has 2");
    assert!(reasons[2].starts_with("/wheels message 3 skipped: CDR payload truncated"), "{}", reasons[2]);
}

fn two_wheel_channels() -> std::path::PathBuf {
    let path = temp_path("two_wheels.mcap");
    let mut log = RawLog::create(&path, Some(mcap::Compression::Zstd));
    let a = log.channel("/left/joint_states", MessageType::JointState);
    let b = log.channel("/right/joint_states", MessageType::JointState);
    let fix = log.channel("/fix", MessageType::NavSatFix);
    log.write(a, 1, &joint_state(1, &NAMES, &[1.0, 2.0]));
    log.write(b, 2, &joint_state(2, &NAMES, &[3.0, 4.0]));
    let _ = fix;
    log.finish();
    path
}

#[test]
fn channels_are_found_by_type_and_ambiguity_is_an_error() {
    let path = two_wheel_channels();
    let err = McapSource::open(&path, &TopicConfig::default()).unwrap_err();
    assert!(
        matches!(&err, Error::AmbiguousSensor { sensor: "wheels", candidates, .. }
        if candidates == &["/left/joint_states", "/right/joint_states"]),
        "{err}"
    );
    assert!(err.to_string().contains("wheels is ambiguous"), "{err}");

    let config = TopicConfig { wheels: Some("/right/joint_states".into()), ..TopicConfig::default() };
    let source = McapSource::open(&path, &config).unwrap();
    assert_eq!(source.topic_of(Sensor::Wheels), Some("/right/joint_states"));
    // The NavSatFix channel has no messages but is still the one candidate.
    assert_eq!(source.topic_of(Sensor::GnssFix), Some("/fix"));
    assert_eq!(source.topic_of(Sensor::Imu), None);
    let (items, _, _) = drain(source);
    assert_eq!(items.len(), 1);
    assert_eq!(
        items[0].measurement.value,
        Measurement::Wheels(WheelSample::Angles { left_rad: 3.0, right_rad: 4.0 })
    );

    let config = TopicConfig { wheels: Some("/nope".into()), ..TopicConfig::default() };
    let err = McapSource::open(&path, &config).unwrap_err();
    assert!(err.to_string().contains("topic '/nope' configured for wheels is not in the file"), "{err}");
    let config = TopicConfig {
        wheels: Some("/left/joint_states".into()),
        imu: Some("/fix".into()),
        ..TopicConfig::default()
    };
    let err = McapSource::open(&path, &config).unwrap_err();
    assert!(
        err.to_string().contains("message type 'sensor_msgs/msg/NavSatFix' is not one wsnav reads as imu"),
        "{err}"
    );
}

/// Wheel speeds (m/s) written as JointState velocities come back as speeds with
/// `wheel_velocity_unit = "mps"` (the units are settled once, at decode) and as rates without
/// it; through `source::open`, the pipeline's way in, as through `McapSource`.
#[test]
fn wheel_velocities_in_mps_are_decoded_as_speeds() {
    let path = temp_path("speeds.mcap");
    let speeds: Vec<Stamped<Measurement>> = (0..100_i64)
        .map(|i| Stamped {
            stamp_ns: 1_000_000_000 + i * 10_000_000,
            value: Measurement::Wheels(WheelSample::Speeds {
                left_mps: 10.0 + i as f64 * 0.01,
                right_mps: 10.5,
            }),
        })
        .collect();
    let mut w = Ros2LogWriter::create(&path).unwrap();
    for m in &speeds {
        w.write(m).unwrap();
    }
    w.finish().unwrap();

    let mps = wsnav_io::config::parse("[input]\nwheel_velocity_unit = \"mps\"\n", "test").unwrap().topics;
    let source = wsnav_io::source::open(&path, &mps).unwrap();
    assert_eq!(source.info().channel_of(Sensor::Wheels).map(|c| c.topic.as_str()), Some("/joint_states"));
    let (items, skips, error) = drain(source);
    assert!(error.is_none() && skips.is_empty(), "{error:?} {skips:?}");
    let got: Vec<Stamped<Measurement>> = items.iter().map(|i| i.measurement).collect();
    assert_eq!(got, speeds);

    let (items, _, _) = drain(McapSource::open(&path, &TopicConfig::default()).unwrap());
    assert_eq!(items.len(), speeds.len());
    for (got, want) in items.iter().zip(&speeds) {
        let Measurement::Wheels(WheelSample::Speeds { left_mps, right_mps }) = want.value else {
            unreachable!()
        };
        let rates = WheelSample::Rates { left_radps: left_mps, right_radps: right_mps };
        assert_eq!(got.measurement.value, Measurement::Wheels(rates));
    }
}
