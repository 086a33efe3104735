//! Files written by another implementation: the PyPI `mcap-ros2-support` writer
//! (tests/fixtures/make_foreign.py).

use wsnav_core::measurement::{Measurement, WheelSample};
use wsnav_io::source::TopicConfig;
use wsnav_io::{McapSource, Sensor};

use crate::util::{drain, fixture};

const BASE_NS: i64 = 1_700_000_000_000_000_000;

fn check(name: &str) {
    let source = McapSource::open(fixture(name), &TopicConfig::default()).unwrap();
    let info = source.info();
    assert!(info.indexed);
    for (sensor, topic, count) in [
        (Sensor::Wheels, "/joint_states", 300),
        (Sensor::GnssFix, "/gps/fix", 15),
        (Sensor::GnssVelocity, "/gps/fix_velocity", 15),
        (Sensor::Imu, "/imu/data", 150),
    ] {
        let c = info.channel_of(sensor).unwrap();
        assert_eq!((c.topic.as_str(), c.message_count), (topic, Some(count)));
    }
    let (items, skips, error) = drain(source);
    assert!(error.is_none(), "{error:?}");
    assert_eq!(skips.len(), 1);
    assert_eq!(skips[0].to_string(), "/gps/fix message 7 skipped: NavSatFix status -1 means no fix");
    assert_eq!(items.len(), 300 + 14 + 15 + 150);
    // Header-stamp order across sensors although the IMU was logged 30 ms late.
    assert!(items.windows(2).all(|w| w[0].measurement.stamp_ns <= w[1].measurement.stamp_ns));
    for item in &items {
        let k = item.index as f64;
        let rel = item.measurement.stamp_ns - BASE_NS;
        match item.measurement.value {
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                assert_eq!(rel, item.index as i64 * 10_000_000);
                assert!((left_rad - 0.1 * k).abs() < 1e-12 && (right_rad - 0.101 * k).abs() < 1e-12);
            }
            Measurement::GnssFix(f) => {
                assert_eq!(rel, item.index as i64 * 200_000_000);
                assert!((f.position.lat_deg - (37.0 + 1e-6 * k)).abs() < 1e-12);
                assert!((f.position.lon_deg - (-122.0 + 2e-6 * k)).abs() < 1e-12);
                assert!((f.position.alt_m - (10.0 + 0.1 * k)).abs() < 1e-9);
                assert!((f.sigma_east_m - 0.5).abs() < 1e-12 && (f.sigma_north_m - 0.6).abs() < 1e-12);
            }
            Measurement::GnssVelocity(v) => {
                assert!((v.east_mps - (1.0 + 0.1 * k)).abs() < 1e-12 && (v.north_mps + 0.5).abs() < 1e-12);
                assert!((v.sigma_mps - 0.2).abs() < 1e-12);
            }
            Measurement::Gyro { yaw_rate_radps } => {
                assert_eq!(rel, item.index as i64 * 20_000_000);
                assert!((yaw_rate_radps - 0.01 * k).abs() < 1e-12);
            }
            Measurement::Wheels(WheelSample::Rates { .. } | WheelSample::Speeds { .. }) => {
                panic!("positions were given")
            }
            Measurement::GnssSpeed(_) => panic!("the velocity is in an ENU frame"),
        }
    }
}

#[test]
fn reads_the_zstd_file_of_the_python_writer() {
    check("foreign_zstd.mcap");
}

#[test]
fn reads_the_lz4_file_of_the_python_writer() {
    check("foreign_lz4.mcap");
}
