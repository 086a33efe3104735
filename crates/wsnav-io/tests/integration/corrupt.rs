use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_io::source::TopicConfig;
use wsnav_io::{Error, McapSource, Ros2LogWriter};

use crate::util::{drain, temp_path};

fn wheels_log(name: &str, n: i64) -> (std::path::PathBuf, Vec<u8>) {
    let path = temp_path(name);
    let mut w = Ros2LogWriter::create(&path).unwrap();
    for i in 0..n {
        let x = i as f64 * 0.01;
        w.write(&Stamped {
            stamp_ns: 1 + i * 1_000_000,
            value: Measurement::Wheels(WheelSample::Angles { left_rad: x, right_rad: x }),
        })
        .unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

#[test]
fn a_truncated_file_yields_what_it_can_then_an_error_naming_the_file() {
    let (_, bytes) = wheels_log("full.mcap", 100_000);
    let full = drain(McapSource::open(temp_path("full.mcap"), &TopicConfig::default()).unwrap()).0;
    assert_eq!(full.len(), 100_000);
    let mut got_some = false;
    for frac in [0.02, 0.3, 0.5, 0.77, 0.99] {
        let cut = (bytes.len() as f64 * frac) as usize;
        let path = temp_path(&format!("cut_{cut}.mcap"));
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let source = McapSource::open(&path, &TopicConfig::default()).unwrap();
        assert!(!source.info().indexed);
        assert!(source.info().scan_error.is_some());
        let (items, _, error) = drain(source);
        let error = error.expect("a truncated file ends with an error");
        assert!(matches!(error, Error::Corrupt { .. }));
        let text = error.to_string();
        assert!(text.contains(&path.display().to_string()), "{text}");
        assert!(items.len() <= full.len());
        if frac < 0.9 {
            assert!(items.len() < full.len(), "cut at {frac}");
        }
        got_some |= !items.is_empty();
        for (a, b) in items.iter().zip(&full) {
            assert_eq!(a.measurement, b.measurement);
        }
    }
    assert!(got_some);
    // Cut inside the summary: every message is still there.
    let path = temp_path("cut_summary.mcap");
    std::fs::write(&path, &bytes[..bytes.len() - 40]).unwrap();
    let (items, _, error) = drain(McapSource::open(&path, &TopicConfig::default()).unwrap());
    assert_eq!(items.len(), full.len());
    assert!(error.is_some());
}

#[test]
fn a_corrupt_chunk_keeps_what_was_read() {
    let (path, mut bytes) = wheels_log("to_corrupt.mcap", 100_000);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    let mid = (chunk.compressed_data_offset().unwrap() + chunk.compressed_size / 2) as usize;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let bad = path.with_file_name("corrupted.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let (items, _, error) = drain(McapSource::open(&bad, &TopicConfig::default()).unwrap());
    let error = error.expect("corruption is reported");
    assert!(error.to_string().contains("corrupted.mcap"), "{error}");
    assert!(!items.is_empty() && items.len() < 100_000, "{}", items.len());
}

#[test]
fn empty_garbage_and_missing_files_are_clear_errors() {
    let empty = temp_path("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let e = McapSource::open(&empty, &TopicConfig::default()).unwrap_err();
    assert!(e.to_string().ends_with("not an MCAP file: the file is empty"), "{e}");
    let garbage = temp_path("garbage.mcap");
    std::fs::write(&garbage, b"hello, this is not an mcap file at all").unwrap();
    let e = McapSource::open(&garbage, &TopicConfig::default()).unwrap_err();
    assert!(matches!(e, Error::NotMcap { .. }) && e.to_string().contains("garbage.mcap"), "{e}");
    let short = temp_path("short.mcap");
    std::fs::write(&short, &mcap::MAGIC[..5]).unwrap();
    assert!(matches!(McapSource::open(&short, &TopicConfig::default()), Err(Error::NotMcap { .. })));
    let magic_only = temp_path("magic_only.mcap");
    std::fs::write(&magic_only, mcap::MAGIC).unwrap();
    let source = McapSource::open(&magic_only, &TopicConfig::default()).unwrap();
    assert!(source.info().channels.is_empty());
    let e = McapSource::open(temp_path("does-not-exist.mcap"), &TopicConfig::default()).unwrap_err();
    assert!(matches!(e, Error::Io { action: "open", .. }), "{e}");
}
