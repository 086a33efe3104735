//! Real data: the comma2k19 RAV4 segment (`tests/data/comma2k19/`, MIT, comma.ai): its raw CAN
//! frames through opendbc's DBC, its u-blox fixes as NMEA (written by `make_nmea.py` there), and
//! the clock offset between the two estimated from the speeds alone.

use std::path::PathBuf;

use wsnav_core::measurement::{GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_io::can::{CanConfig, CanDecoder};
use wsnav_io::clock::{OffsetOptions, SpeedSeries, estimate_offset};
use wsnav_io::nmea::NmeaOptions;
use wsnav_io::source::Sensor;

pub fn segment(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/comma2k19").join(name)
}

pub fn rav4_can() -> CanConfig {
    CanConfig {
        dbc: segment("toyota_2017_pt.dbc"),
        bus: Some("can0".into()),
        rear_left: "WHEEL_SPEEDS.WHEEL_SPEED_RL".into(),
        rear_right: "WHEEL_SPEEDS.WHEEL_SPEED_RR".into(),
        yaw_rate: Some("KINEMATICS.YAW_RATE".into()),
        yaw_rate_negate: false,
        speed_unit: None,
        yaw_rate_unit: None,
        // The segment's frames went through numpy `S8` arrays, which drop trailing zero bytes
        // (28 WHEEL_SPEEDS and 60 KINEMATICS frames have 7 bytes); comma's own decoding padded them.
        pad_short_frames: true,
    }
}

/// Rows of a CSV with a header, as numbers.
pub fn csv(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(segment(name)).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_owned).collect();
    (header, lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect())
}

fn column(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap()
}

#[test]
fn frames_that_lost_trailing_zeros_are_short_unless_padded() {
    let strict = CanConfig { pad_short_frames: false, ..rav4_can() };
    let rec =
        wsnav_io::candump::read(&segment("raw_can_0aa_024.log"), &CanDecoder::new(&strict).unwrap(), None)
            .unwrap();
    let reasons: Vec<String> = rec.skipped.iter().map(|s| s.reason.to_string()).collect();
    assert_eq!(reasons.len(), 28 + 60);
    assert!(reasons[0].contains("has 7 data bytes, the DBC says 8"), "{}", reasons[0]);
    assert_eq!(rec.items.iter().filter(|i| i.sensor == Sensor::Wheels).count(), 4974 - 28);
}

#[test]
fn wheel_speeds_from_raw_can_equal_the_csvs_to_the_lsb() {
    let decoder = CanDecoder::new(&rav4_can()).unwrap();
    let rec = wsnav_io::candump::read(&segment("raw_can_0aa_024.log"), &decoder, Some("can0")).unwrap();
    assert!(rec.skipped.is_empty(), "{}", rec.skipped[0]);
    let wheels: Vec<(i64, f64, f64)> = rec
        .items
        .iter()
        .filter_map(|i| match i.measurement.value {
            Measurement::Wheels(WheelSample::Speeds { left_mps, right_mps }) => {
                Some((i.measurement.stamp_ns, left_mps, right_mps))
            }
            _ => None,
        })
        .collect();
    let (h, kmh) = csv("can_wheel_speeds_0xaa_kmh.csv");
    let (hm, mps) = csv("wheel_speeds.csv");
    assert_eq!(wheels.len(), kmh.len());
    assert_eq!(wheels.len(), mps.len());
    let (t, rl, rr) = (column(&h, "t_boot_s"), column(&h, "rl_kmh"), column(&h, "rr_kmh"));
    let (rlm, rrm) = (column(&hm, "rl_mps"), column(&hm, "rr_mps"));
    for ((w, k), m) in wheels.iter().zip(&kmh).zip(&mps) {
        assert_eq!(w.0, (k[t] * 1e6).round() as i64 * 1000);
        // Half an LSB (0.01 km/h) of the decoded km/h, and of the m/s rounded to 6 decimals.
        assert!((w.1 * 3.6 - k[rl]).abs() < 0.005 && (w.2 * 3.6 - k[rr]).abs() < 0.005, "{w:?} {k:?}");
        assert!((w.1 - m[rlm]).abs() < 1e-6 && (w.2 - m[rrm]).abs() < 1e-6, "{w:?} {m:?}");
    }
    let gyros: Vec<f64> = rec
        .items
        .iter()
        .filter_map(|i| match i.measurement.value {
            Measurement::Gyro { yaw_rate_radps } => Some(yaw_rate_radps.to_degrees()),
            _ => None,
        })
        .collect();
    let (hk, kin) = csv("can_kinematics_0x24.csv");
    assert_eq!(gyros.len(), kin.len());
    let yaw = column(&hk, "yaw_rate_deg_s");
    for (g, k) in gyros.iter().zip(&kin) {
        assert!((g - k[yaw]).abs() < 5e-4, "{g} {k:?}"); // the CSV has 3 decimals; the LSB is 0.244
    }
}

#[test]
fn the_clock_offset_between_candump_and_nmea() {
    let decoder = CanDecoder::new(&rav4_can()).unwrap();
    let can = wsnav_io::candump::read(&segment("raw_can_0aa_024.log"), &decoder, Some("can0")).unwrap();
    let nmea = wsnav_io::nmea::read(&segment("gnss_ublox.nmea"), &NmeaOptions::default()).unwrap();
    assert!(nmea.skipped.is_empty(), "{:?}", nmea.skipped.first());
    let (h, fixes) = csv("gnss_ublox_fix.csv");
    let (tb, utc, speed, bearing) =
        (column(&h, "t_boot_s"), column(&h, "utc_ms"), column(&h, "speed_mps"), column(&h, "bearing_deg"));
    let mut implied: Vec<f64> = fixes.iter().map(|f| f[utc] * 1e-3 - f[tb]).collect();
    implied.sort_by(f64::total_cmp);
    let implied = implied[implied.len() / 2];
    let e = estimate_offset(&can.speed_series(0.36), &nmea.speed_series(0.36), &OffsetOptions::two_clocks())
        .unwrap();
    // On the boot clock alone (the fixes' t_boot_s): the GNSS latency against the wheels.
    let boot = can.speed_series(0.36);
    let mut gnss = SpeedSeries::new(0.36);
    for f in &fixes {
        let b = f[bearing].to_radians();
        gnss.push(&Stamped {
            stamp_ns: (f[tb] * 1e9).round() as i64,
            value: Measurement::GnssVelocity(GnssVelocity {
                east_mps: f[speed] * b.sin(),
                north_mps: f[speed] * b.cos(),
                sigma_mps: f64::NAN,
            }),
        });
    }
    let latency = estimate_offset(&boot, &gnss, &OffsetOptions::one_clock()).unwrap();
    println!("implied by the columns (median utc - t_boot): {implied:.4} s");
    println!("estimated candump -> NMEA: {e}  (minus implied: {:.4} s)", e.offset_s() - implied);
    println!("estimated GNSS latency on the boot clock: {latency}");
    // The u-blox speed is late against the wheels on either clock (a study found ~0.16 s), so
    // the offset the speeds give is the clocks' offset plus that latency: the clocks' offset is
    // recovered to 20 ms.
    assert!((e.offset_s() - implied - latency.offset_s()).abs() < 0.02);
    assert!((0.05..0.25).contains(&latency.offset_s()) && e.sigma_s < 0.05, "{latency} {e}");
}

/// The segment's frames as `can_msgs/msg/Frame` in an MCAP (our writer here; the foreign one is
/// in tests/test_comma2k19_can.py), read through the same mapping: the same measurements.
#[test]
fn can_msgs_frames_in_mcap_decode_as_the_candump_does() {
    use wsnav_io::decode::{CanFrame, Header, Time};
    use wsnav_io::schema::MessageType;
    let path = super::util::temp_path("rav4_can.mcap");
    let mut log = super::util::RawLog::create(&path, Some(mcap::Compression::Zstd));
    let can = log.channel("/can/rx", MessageType::CanFrame);
    let text = std::fs::read_to_string(segment("raw_can_0aa_024.log")).unwrap();
    let mut frames = 0;
    for line in text.lines() {
        let f = wsnav_io::candump::parse_line(line).unwrap().unwrap();
        let mut data = [0u8; 8];
        data[..f.data.len()].copy_from_slice(&f.data);
        let msg = CanFrame {
            header: Header { stamp: Time::from_ns(f.stamp_ns), frame_id: "can0".into() },
            id: f.id,
            dlc: f.data.len() as u8,
            data,
            ..CanFrame::default()
        };
        log.write(can, f.stamp_ns as u64, &msg.encode(wsnav_io::cdr::Endian::Little));
        frames += 1;
    }
    // A short frame and one with a dlc over 8: counted and skipped.
    let bad = |dlc: u8| CanFrame {
        header: Header { stamp: Time::from_ns(46_470_000_000_000), frame_id: String::new() },
        id: 0xAA,
        dlc,
        ..CanFrame::default()
    };
    log.write(can, 46_470_000_000_000, &bad(5).encode(wsnav_io::cdr::Endian::Little));
    log.write(can, 46_470_000_000_001, &bad(9).encode(wsnav_io::cdr::Endian::Big));
    log.finish();
    let config = wsnav_io::TopicConfig {
        can: Some(CanConfig { bus: Some("/can/rx".into()), pad_short_frames: false, ..rav4_can() }),
        ..wsnav_io::TopicConfig::default()
    };
    // A CAN yaw rate and an IMU topic would both feed the gyro: refused, naming both.
    let both = wsnav_io::TopicConfig { imu: Some("/imu".into()), ..config.clone() };
    let e = wsnav_io::McapSource::open(&path, &both).map(|_| ()).unwrap_err().to_string();
    assert!(
        e.contains(
            "topic '/imu' cannot be read as imu: [can] yaw_rate = \"KINEMATICS.YAW_RATE\" gives the gyro too"
        ),
        "{e}"
    );
    let source = wsnav_io::McapSource::open(&path, &config).unwrap();
    assert_eq!(source.info().channel_of(Sensor::Wheels).unwrap().topic, "/can/rx");
    assert_eq!(source.info().channel_of(Sensor::Imu).unwrap().topic, "/can/rx");
    let (items, skips, error) = super::util::drain(source);
    assert!(error.is_none());
    let decoder = CanDecoder::new(config.can.as_ref().unwrap()).unwrap();
    let rec = wsnav_io::candump::read(&segment("raw_can_0aa_024.log"), &decoder, None).unwrap();
    let got: Vec<_> = items.iter().map(|i| (i.sensor, i.measurement)).collect();
    let want: Vec<_> = rec.items.iter().map(|i| (i.sensor, i.measurement)).collect();
    assert_eq!(got, want);
    assert!(frames > 9900);
    // The 88 frames that lost a trailing zero byte, and the two bad ones.
    assert_eq!(skips.len(), rec.skipped.len() + 2);
    let last: Vec<String> = skips.iter().rev().take(2).map(|s| s.reason.to_string()).collect();
    assert!(last.iter().any(|r| r.contains("dlc 9 is over the 8")), "{last:?}");
    assert!(last.iter().any(|r| r.contains("has 5 data bytes, the DBC says 8")), "{last:?}");
}

#[test]
fn candump_files_without_the_mapped_frames_are_errors_naming_what_they_have() {
    let decoder = CanDecoder::new(&rav4_can()).unwrap();
    let read = |name: &str, text: &str, bus: Option<&str>| {
        let path = super::util::temp_path(name);
        std::fs::write(&path, text).unwrap();
        wsnav_io::candump::read(&path, &decoder, bus).map(|r| r.items.len()).map_err(|e| e.to_string())
    };
    let e = read("candump-empty.log", "", None).unwrap_err();
    assert!(e.contains("candump-empty.log") && e.contains("the file is empty"), "{e}");
    let e = read("candump-text.log", "hello\nworld\n", None).unwrap_err();
    assert!(e.contains("no line is a candump frame (2; first: line 1"), "{e}");
    // The RAV4's first 200 lines, every other one moved to can1.
    let text = std::fs::read_to_string(segment("raw_can_0aa_024.log")).unwrap();
    let two_buses: String = text
        .lines()
        .take(200)
        .enumerate()
        .map(|(i, l)| if i % 2 == 0 { l.replacen(" can0 ", " can1 ", 1) } else { l.to_owned() } + "\n")
        .collect();
    let e = read("candump-two.log", &two_buses, None).unwrap_err();
    assert!(e.contains("are on interfaces [\"can0\", \"can1\"]: set [can] bus"), "{e}");
    assert!(read("candump-two.log", &two_buses, Some("can1")).unwrap() > 0);
    let e = read("candump-two.log", &two_buses, Some("can2")).unwrap_err();
    assert!(e.contains("on interface can2; the log has: can0 (100 frames), can1 (100 frames)"), "{e}");
    let others = "(1.000000) can0 123#00\n(1.010000) can0 456#0102\n";
    let e = read("candump-others.log", others, None).unwrap_err();
    assert!(e.contains("no frame with the mapped identifiers") && e.contains("can0 (2 frames)"), "{e}");
}
