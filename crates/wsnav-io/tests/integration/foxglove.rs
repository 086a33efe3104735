use wsnav_core::Estimate;
use wsnav_core::geo::Geodetic;
use wsnav_core::session::{Output, StateSnapshot};
use wsnav_io::FoxgloveWriter;

use crate::util::temp_path;

#[test]
fn estimates_are_written_as_foxglove_json_channels() {
    let path = temp_path("estimates.mcap");
    let mut w = FoxgloveWriter::create(&path).unwrap();
    for i in 0..10_i64 {
        let names: &'static [&'static str] =
            &["east_m", "north_m", "yaw_rad", "radius_right_m", "radius_left_m"];
        let r = Output {
            estimate: Estimate {
                stamp_ns: 1_000_000_000 + i * 100_000_000,
                east_m: i as f64,
                north_m: 0.0,
                yaw_rad: core::f64::consts::FRAC_PI_2,
                speed_mps: 10.0,
                yaw_rate_radps: f64::NAN,
                radius_left_m: 0.3,
                radius_right_m: 0.3,
                gyro_scale: None,
                gyro_bias_radps: None,
                track_and_sigma_m: None,
                gnss_used: i % 2 == 0,
                sigma_east_north_m: [2.0, 2.0],
                sigma_yaw_rad: 0.1,
                state_names: names,
            },
            position: Geodetic { lat_deg: 37.0, lon_deg: -122.0, alt_m: 3.0 },
            origin: Geodetic { lat_deg: 37.0, lon_deg: -122.0, alt_m: 3.0 },
            nis: (i % 2 == 0).then_some(1.5),
            state: StateSnapshot::from_slices(&[i as f64, 0.0, 1.0, 0.3, 0.3], &[1.0; 5]),
        };
        w.write("wheelspeed", &r).unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/wsnav/wheelspeed/location" => {
                assert_eq!(schema.name, "foxglove.LocationFix");
                assert_eq!(v["latitude"], 37.0);
                assert_eq!(v["position_covariance"][0], 4.0);
                assert_eq!(v["position_covariance_type"], 2);
                assert_eq!(v["timestamp"]["sec"], 1);
            }
            "/wsnav/wheelspeed/pose" => {
                assert_eq!(schema.name, "foxglove.PoseInFrame");
                assert_eq!(v["frame_id"], "enu");
                let z = v["pose"]["orientation"]["z"].as_f64().unwrap();
                assert!((z - core::f64::consts::FRAC_PI_4.sin()).abs() < 1e-12);
            }
            "/wsnav/wheelspeed/estimate" => {
                assert_eq!(schema.name, "wsnav.Estimate");
                assert_eq!(v["state"].as_array().unwrap().len(), 5);
                assert!(v["yaw_rate_radps"].is_null());
                assert_eq!(v["state_names"][3], "radius_right_m");
            }
            other => panic!("unexpected topic {other}"),
        }
        *seen.entry(m.channel.topic.clone()).or_default() += 1;
    }
    assert_eq!(seen.values().copied().collect::<Vec<_>>(), [10, 10, 10]);
}
