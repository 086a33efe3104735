//! The indexed read path (`src/chunks.rs`): chunks overlapping in time, every compression, and
//! damage inside a chunk caught by its CRC.

use wsnav_io::decode::{DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT};
use wsnav_io::schema::MessageType;
use wsnav_io::source::TopicConfig;
use wsnav_io::{Error, McapSource};

use crate::util::{RawLog, drain, joint_state, temp_path};

const NAMES: [&str; 2] = [DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT];
const N: u64 = 2000;

/// Wheel messages at log times 0, 2, 4, ... ms then 1, 3, 5, ... ms: the chunks of the second
/// half overlap the first half's in time. The header stamp equals the log time.
fn interleaved_log(name: &str, compression: Option<mcap::Compression>) -> std::path::PathBuf {
    let path = temp_path(name);
    let mut log = RawLog::create(&path, compression);
    let ch = log.channel("/joint_states", MessageType::JointState);
    for parity in [0, 1] {
        for i in (parity..N).step_by(2) {
            let t = 1_000_000_000 + i * 1_000_000;
            log.write(ch, t, &joint_state(t as i64, &NAMES, &[i as f64, -(i as f64)]));
        }
    }
    log.finish();
    path
}

#[test]
fn overlapping_chunks_come_out_in_log_time_order_with_every_compression() {
    for (name, compression) in [
        ("overlap-zstd.mcap", Some(mcap::Compression::Zstd)),
        ("overlap-lz4.mcap", Some(mcap::Compression::Lz4)),
        ("overlap-none.mcap", None),
    ] {
        let path = interleaved_log(name, compression);
        let summary = mcap::Summary::read(&std::fs::read(&path).unwrap()).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 10, "{name}: the test needs many chunks");
        // No reorder window: the order is the chunk merge's alone.
        let config = TopicConfig { reorder_window_ns: 0, ..TopicConfig::default() };
        let (items, skips, error) = drain(McapSource::open(&path, &config).unwrap());
        assert!(error.is_none() && skips.is_empty(), "{name}: {error:?} {skips:?}");
        let stamps: Vec<i64> = items.iter().map(|m| m.measurement.stamp_ns).collect();
        let expected: Vec<i64> = (0..N).map(|i| (1_000_000_000 + i * 1_000_000) as i64).collect();
        assert_eq!(stamps, expected, "{name}");
    }
}

/// The file offset and length of the records inside the middle chunk of an uncompressed log.
fn middle_chunk_records(bytes: &[u8]) -> (usize, usize, usize) {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.message_start_time);
    let mid = chunks.len() / 2;
    let c = &chunks[mid];
    (c.compressed_data_offset().unwrap() as usize, c.compressed_size as usize, mid)
}

#[test]
fn a_changed_byte_in_an_uncompressed_chunk_is_a_crc_error_after_every_earlier_message() {
    let path = temp_path("crc-good.mcap");
    let mut log = RawLog::create(&path, None);
    let ch = log.channel("/joint_states", MessageType::JointState);
    for i in 0..N {
        let t = 1_000_000_000 + i * 1_000_000;
        log.write(ch, t, &joint_state(t as i64, &NAMES, &[i as f64, 0.0]));
    }
    log.finish();
    let mut bytes = std::fs::read(&path).unwrap();
    let full = drain(McapSource::open(&path, &TopicConfig::default()).unwrap()).0;
    let (at, len, mid) = middle_chunk_records(&bytes);
    // The last byte of the chunk's last message: a wheel angle's top byte, still a valid message.
    bytes[at + len - 1] ^= 0x01;
    let bad = temp_path("crc-bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let (items, _, error) = drain(McapSource::open(&bad, &TopicConfig::default()).unwrap());
    let error = error.expect("a CRC mismatch is an error");
    assert!(matches!(error, Error::Corrupt { offset: Some(_), .. }), "{error:?}");
    let text = error.to_string();
    assert!(text.contains("crc-bad.mcap") && text.contains("CRC mismatch"), "{text}");
    // Everything in the chunks before the damaged one, unchanged, and nothing after it.
    assert!(!items.is_empty() && items.len() < full.len(), "{} of {}", items.len(), full.len());
    assert_eq!(items[..], full[..items.len()]);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut starts: Vec<u64> = summary.chunk_indexes.iter().map(|c| c.message_start_time).collect();
    starts.sort_unstable();
    let last = items.last().unwrap().log_time_ns;
    assert!(last < starts[mid], "a message of the damaged chunk was handed out");
}

#[test]
fn a_chunk_index_pointing_at_no_chunk_is_an_error_naming_the_offset() {
    let path = interleaved_log("index-good.mcap", Some(mcap::Compression::Zstd));
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // The last chunk in the file zeroed, the summary intact: its index entry points at no chunk.
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let last = chunks.last().unwrap();
    let (start, end) =
        (last.chunk_start_offset as usize, (last.chunk_start_offset + last.chunk_length) as usize);
    let mut damaged = bytes.clone();
    damaged[start..end].fill(0);
    let bad = temp_path("index-bad.mcap");
    std::fs::write(&bad, &damaged).unwrap();
    let (items, _, error) = drain(McapSource::open(&bad, &TopicConfig::default()).unwrap());
    let text = error.expect("a zeroed chunk is an error").to_string();
    assert!(text.contains("index-bad.mcap") && text.contains(&format!("byte {start}")), "{text}");
    assert!(text.contains("not a chunk"), "{text}");
    assert!(!items.is_empty());
}

#[test]
fn a_chunk_whose_wanted_messages_start_late_does_not_hold_back_a_later_chunk() {
    // Chunk 1: wheels at 0 and 10 ms; chunk 2: another topic at 1 ms, wheels at 100 ms;
    // chunk 3: wheels at 5 ms. The merge must bound chunk 2 by its index start (1 ms), not by
    // its first wheel message, or the 5 ms message would come out after the 10 ms one.
    let path = temp_path("late-wanted.mcap");
    let mut log = RawLog::create(&path, Some(mcap::Compression::Zstd));
    let wheels = log.channel("/joint_states", MessageType::JointState);
    let schema = log.writer.add_schema("std_msgs/msg/String", "ros2msg", b"string data").unwrap();
    let other =
        log.writer.add_channel(schema, "/chatter", "cdr", &std::collections::BTreeMap::new()).unwrap();
    let wheel = |t: u64| joint_state(ms(t) as i64, &NAMES, &[t as f64, 0.0]);
    log.write(wheels, ms(0), &wheel(0));
    log.write(wheels, ms(10), &wheel(10));
    log.writer.flush().unwrap();
    log.write(other, ms(1), &[0, 1, 0, 0, 1, 0, 0, 0, 0]);
    log.write(wheels, ms(100), &wheel(100));
    log.writer.flush().unwrap();
    log.write(wheels, ms(5), &wheel(5));
    log.finish();
    let summary = mcap::Summary::read(&std::fs::read(&path).unwrap()).unwrap().unwrap();
    assert_eq!(summary.chunk_indexes.len(), 3);
    let config = TopicConfig { reorder_window_ns: 0, ..TopicConfig::default() };
    let (items, _, error) = drain(McapSource::open(&path, &config).unwrap());
    assert!(error.is_none(), "{error:?}");
    let stamps: Vec<i64> = items.iter().map(|m| m.measurement.stamp_ns).collect();
    assert_eq!(stamps, [0, 5, 10, 100].map(|t| ms(t) as i64));
}

/// The wheel angle written as a message's id, read back.
fn ids(items: &[wsnav_io::source::SourceItem]) -> Vec<i64> {
    items
        .iter()
        .map(|m| match m.measurement.value {
            wsnav_core::measurement::Measurement::Wheels(wsnav_core::measurement::WheelSample::Angles {
                left_rad,
                ..
            }) => left_rad as i64,
            _ => -1,
        })
        .collect()
}

/// 1 s plus `t` ms, in ns.
fn ms(t: u64) -> u64 {
    1_000_000_000 + t * 1_000_000
}

/// A wheel log with one chunk per group of `(log time ms, id)` messages; stamps equal log
/// times and the id rides in the left wheel angle (read back by [`ids`]).
fn chunked_log(name: &str, chunks: &[&[(u64, i32)]]) -> std::path::PathBuf {
    let path = temp_path(name);
    let mut log = RawLog::create(&path, None);
    let ch = log.channel("/joint_states", MessageType::JointState);
    for chunk in chunks {
        for &(t, id) in *chunk {
            log.write(ch, ms(t), &joint_state(ms(t) as i64, &NAMES, &[f64::from(id), 0.0]));
        }
        log.writer.flush().unwrap();
    }
    log.finish();
    path
}

#[test]
fn equal_log_times_in_two_chunks_come_out_in_file_order() {
    // Chunk A (first in the file): 5, 10; chunk B: 3, 10. B starts earlier, so it is planned
    // first, but at 10 ms A's message comes first, as in the file.
    let path = chunked_log("ties.mcap", &[&[(5, 1), (10, 2)], &[(3, 3), (10, 4)]]);
    let config = TopicConfig { reorder_window_ns: 0, ..TopicConfig::default() };
    let (items, _, error) = drain(McapSource::open(&path, &config).unwrap());
    assert!(error.is_none(), "{error:?}");
    assert_eq!(ids(&items), [3, 1, 2, 4]);
}

#[test]
fn a_summary_without_its_channels_or_schemas_is_read_by_a_scan() {
    for (channels, schemas) in [(false, false), (true, false)] {
        let path = temp_path(&format!("no-repeated-{channels}-{schemas}.mcap"));
        let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .repeat_channels(channels)
            .repeat_schemas(schemas)
            .create(f)
            .unwrap();
        let kind = MessageType::JointState;
        let schema = w.add_schema(kind.name(), "ros2msg", kind.definition().as_bytes()).unwrap();
        let ch = w.add_channel(schema, "/joint_states", "cdr", &std::collections::BTreeMap::new()).unwrap();
        for i in 0..10_u64 {
            let header = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 0,
                log_time: ms(i),
                publish_time: ms(i),
            };
            w.write_to_known_channel(&header, &joint_state(ms(i) as i64, &NAMES, &[i as f64, 0.0])).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let source = McapSource::open(&path, &TopicConfig::default()).unwrap();
        assert!(!source.info().indexed, "channels {channels}, schemas {schemas}");
        let problem = source.info().summary_problem.clone().unwrap_or_default();
        assert!(problem.contains("channels"), "{problem}");
        let (items, _, error) = drain(source);
        assert!(error.is_none(), "{error:?}");
        assert_eq!(ids(&items), (0..10).collect::<Vec<i64>>(), "channels {channels}, schemas {schemas}");
    }
}

/// A log's bytes with one chunk index's `chunk_length` replaced, and the summary CRC zeroed so
/// that the summary is still used.
fn with_chunk_length(bytes: &[u8], chunk: &mcap::records::ChunkIndex, length: u64) -> Vec<u8> {
    let mut needle = chunk.chunk_start_offset.to_le_bytes().to_vec();
    needle.extend_from_slice(&chunk.chunk_length.to_le_bytes());
    let summary_start = bytes.len() / 2;
    let at = summary_start
        + bytes[summary_start..].windows(needle.len()).position(|w| w == needle).expect("the chunk index");
    let mut out = bytes.to_vec();
    out[at + 8..at + 16].copy_from_slice(&length.to_le_bytes());
    let crc_at = out.len() - 8 - 4;
    out[crc_at..crc_at + 4].fill(0);
    out
}

#[test]
fn a_chunk_length_past_the_end_of_the_file_is_an_error_before_any_allocation() {
    let path = interleaved_log("length-good.mcap", Some(mcap::Compression::Zstd));
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.message_start_time);
    let bad = temp_path("length-bad.mcap");
    std::fs::write(&bad, with_chunk_length(&bytes, &chunks[1], 250 << 20)).unwrap();
    let source = McapSource::open(&bad, &TopicConfig::default()).unwrap();
    assert!(source.info().indexed, "{:?}", source.info().summary_problem);
    let (items, _, error) = drain(source);
    let text = error.expect("a chunk past the end is an error").to_string();
    assert!(text.contains("length-bad.mcap") && text.contains("past the end of the"), "{text}");
    assert!(!items.is_empty() && items.iter().all(|m| m.log_time_ns < chunks[1].message_start_time));
}

#[test]
fn after_a_damaged_chunk_nothing_later_in_log_time_is_handed_out() {
    // Chunk 1: 0 and 100 ms; chunk 2 (damaged): 50 ms. Only the message at 0 ms precedes the
    // damage in log time.
    let path = chunked_log("cut-good.mcap", &[&[(0, 1), (100, 2)], &[(50, 3)]]);
    let mut bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let second = summary.chunk_indexes.iter().max_by_key(|c| c.chunk_start_offset).unwrap();
    let end = (second.compressed_data_offset().unwrap() + second.compressed_size) as usize;
    bytes[end - 1] ^= 0x01;
    let bad = temp_path("cut-bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let config = TopicConfig { reorder_window_ns: 0, ..TopicConfig::default() };
    let (items, _, error) = drain(McapSource::open(&bad, &config).unwrap());
    assert!(error.expect("the CRC mismatch").to_string().contains("CRC mismatch"));
    assert_eq!(ids(&items), [1]);
}

#[test]
fn a_linear_read_skips_attachments_unread_and_reads_every_message() {
    let path = temp_path("attachment-full.mcap");
    let mut log = RawLog::create(&path, Some(mcap::Compression::Lz4));
    let ch = log.channel("/joint_states", MessageType::JointState);
    for t in 0..50_u64 {
        if t == 20 {
            log.writer.flush().unwrap();
            let data = vec![0xa5; 3 << 20];
            let attachment = mcap::Attachment {
                log_time: ms(t),
                create_time: ms(t),
                name: "calibration.bin".into(),
                media_type: "application/octet-stream".into(),
                data: std::borrow::Cow::Owned(data),
            };
            log.writer.attach(&attachment).unwrap();
        }
        log.write(ch, ms(t), &joint_state(ms(t) as i64, &NAMES, &[t as f64, 0.0]));
    }
    log.finish();
    // Cut inside the summary: read linearly, through the attachment.
    let bytes = std::fs::read(&path).unwrap();
    let cut = temp_path("attachment-cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 20]).unwrap();
    let source = McapSource::open(&cut, &TopicConfig::default()).unwrap();
    assert!(!source.info().indexed);
    let (items, _, error) = drain(source);
    assert_eq!(ids(&items), (0..50).collect::<Vec<i64>>());
    assert!(error.is_some(), "the cut summary is damage");
}
