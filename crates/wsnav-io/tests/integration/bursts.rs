//! Issue 20: CAN frames in MCAP stamped in bursts. USB CAN adapters and comma's logger stamp the
//! frames that arrive together with one time: several frame identifiers share a stamp. That is
//! no frozen clock: a repeated stamp is judged per frame identifier (the RAV4 log lost 521 of
//! its 4,974 wheel-speed frames and 713 yaw-rate frames to it), and one identifier's frames that
//! do repeat their stamp are still caught.

use wsnav_io::Source as _;
use wsnav_io::can::CanConfig;
use wsnav_io::decode::{CanFrame, Header, Time};
use wsnav_io::schema::MessageType;
use wsnav_io::source::Sensor;

use super::comma2k19::{rav4_can, segment};

/// The RAV4 segment's frames as `can_msgs/msg/Frame`, stamped in 10 ms bursts, with three other
/// identifiers of the bus in each burst; `freeze` repeats the stamp of that many 0xAA frames in
/// a row from the 2000th on (a clock that did freeze).
fn bursts(name: &str, freeze: usize) -> (std::path::PathBuf, usize) {
    let path = super::util::temp_path(name);
    let mut log = super::util::RawLog::create(&path, Some(mcap::Compression::Zstd));
    let can = log.channel("/can/rx", MessageType::CanFrame);
    let text = std::fs::read_to_string(segment("raw_can_0aa_024.log")).unwrap();
    let frame = |stamp_ns: i64, id: u32, data: &[u8]| {
        let mut bytes = [0u8; 8];
        bytes[..data.len()].copy_from_slice(data);
        CanFrame {
            header: Header { stamp: Time::from_ns(stamp_ns), frame_id: "can0".into() },
            id,
            dlc: data.len() as u8,
            data: bytes,
            ..CanFrame::default()
        }
        .encode(wsnav_io::cdr::Endian::Little)
    };
    let (mut last_burst, mut wheel_frames, mut frozen_at) = (i64::MIN, 0, None::<i64>);
    for line in text.lines() {
        let f = wsnav_io::candump::parse_line(line).unwrap().unwrap();
        let mut burst = f.stamp_ns - f.stamp_ns.rem_euclid(10_000_000);
        if f.id == 0xAA {
            wheel_frames += 1;
            if wheel_frames >= 2000 && wheel_frames < 2000 + freeze {
                burst = *frozen_at.get_or_insert(burst);
            }
        }
        if burst != last_burst {
            for id in [0x0B4, 0x2C1, 0x3B7] {
                log.write(can, burst as u64, &frame(burst, id, &[1, 2, 3, 4, 5, 6, 7, 8]));
            }
            last_burst = burst;
        }
        // Received when it came: the log time is the frame's own.
        log.write(can, f.stamp_ns as u64, &frame(burst, f.id, &f.data));
    }
    log.finish();
    (path, wheel_frames)
}

fn config() -> wsnav_io::TopicConfig {
    wsnav_io::TopicConfig {
        can: Some(CanConfig { bus: Some("/can/rx".into()), ..rav4_can() }),
        ..wsnav_io::TopicConfig::default()
    }
}

#[test]
fn frames_stamped_in_bursts_are_all_read() {
    let (path, wheel_frames) = bursts("bursts.mcap", 0);
    let source = wsnav_io::McapSource::open(&path, &config()).unwrap();
    let (items, skips, error) = super::util::drain(source);
    assert!(error.is_none());
    let reasons: Vec<String> = skips.iter().map(|s| s.reason.to_string()).collect();
    assert!(skips.is_empty(), "{} skipped: {:?}", skips.len(), &reasons[..reasons.len().min(5)]);
    let wheels = items.iter().filter(|i| i.sensor == Sensor::Wheels).count();
    let gyro = items.iter().filter(|i| i.sensor == Sensor::Imu).count();
    assert_eq!((wheels, gyro), (wheel_frames, 4974), "every wheel and yaw-rate frame");
}

#[test]
fn one_identifiers_frozen_stamp_is_still_caught() {
    let (path, _) = bursts("bursts-frozen.mcap", 30);
    let source = wsnav_io::McapSource::open(&path, &config()).unwrap();
    let diagnostics_before = source.diagnostics();
    assert!(diagnostics_before.rebuilt_stamps.is_empty());
    let (_, skips, error) = super::util::drain(source);
    assert!(error.is_none());
    // The log times go on steadily: the frozen stamps are rebuilt from them (said in the
    // diagnostics), or skipped as repeated; either way not taken as they are.
    let repeated = skips.iter().filter(|s| s.reason.summary() == "repeated stamp (frozen clock)").count();
    let source = wsnav_io::McapSource::open(&path, &config()).unwrap();
    let mut source = source;
    for _ in source.by_ref() {}
    let rebuilt: u64 = source.diagnostics().rebuilt_stamps.iter().map(|r| r.count).sum();
    assert!(repeated as u64 + rebuilt >= 28, "repeated {repeated}, rebuilt {rebuilt}");
}
