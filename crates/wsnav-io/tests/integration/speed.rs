//! Read speed of `McapSource` against the floor of visiting raw messages with the mcap crate.
//! Not a timed test; run by hand:
//! `cargo test -p wsnav-io --release --test integration speed -- --ignored --nocapture`

use std::io::{Read, Seek, SeekFrom};
use std::time::Instant;

use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader};
use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_io::source::TopicConfig;
use wsnav_io::{McapSource, Ros2LogWriter, SourceEvent};

use crate::util::temp_path;

const N: i64 = 1_000_000;

fn floor_indexed(path: &std::path::Path) -> (usize, usize) {
    let mut file = std::fs::File::open(path).unwrap();
    let summary = mcap::Summary::read(&std::fs::read(path).unwrap()).unwrap().unwrap();
    let mut reader = IndexedReader::new(&summary).unwrap();
    let (mut count, mut bytes, mut buf) = (0, 0, Vec::new());
    while let Some(event) = reader.next_event() {
        match event.unwrap() {
            IndexedReadEvent::ReadChunkRequest { offset, length } => {
                file.seek(SeekFrom::Start(offset)).unwrap();
                buf.resize(length, 0);
                file.read_exact(&mut buf).unwrap();
                reader.insert_chunk_record_data(offset, &buf).unwrap();
            }
            IndexedReadEvent::Message { data, .. } => {
                count += 1;
                bytes += data.len();
            }
        }
    }
    (count, bytes)
}

fn floor_stream(path: &std::path::Path) -> (usize, usize) {
    let all = std::fs::read(path).unwrap();
    let (mut count, mut bytes) = (0, 0);
    for m in mcap::MessageStream::new(&all).unwrap() {
        count += 1;
        bytes += m.unwrap().data.len();
    }
    (count, bytes)
}

#[test]
#[ignore = "benchmark; run by hand in release"]
fn speed_against_the_mcap_floor() {
    let path = temp_path("speed.mcap");
    let t = Instant::now();
    let mut w = Ros2LogWriter::create(&path).unwrap();
    for i in 0..N {
        let x = i as f64 * 0.03;
        w.write(&Stamped {
            stamp_ns: 1_000_000_000 + i * 1_000_000,
            value: Measurement::Wheels(WheelSample::Angles { left_rad: x, right_rad: x * 1.01 }),
        })
        .unwrap();
    }
    w.finish().unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    eprintln!("write {N} JointState: {:.3} s, {:.1} MB", t.elapsed().as_secs_f64(), size as f64 / 1e6);

    for round in 0..3 {
        let t = Instant::now();
        let (n, _) = floor_indexed(&path);
        let floor_idx = t.elapsed().as_secs_f64();
        assert_eq!(n as i64, N);
        let t = Instant::now();
        let (n, _) = floor_stream(&path);
        let floor_stream = t.elapsed().as_secs_f64();
        assert_eq!(n as i64, N);
        let t = Instant::now();
        let mut sum = 0.0;
        let mut count = 0;
        for event in McapSource::open(&path, &TopicConfig::default()).unwrap() {
            if let SourceEvent::Measurement(m) = event.unwrap() {
                if let Measurement::Wheels(WheelSample::Angles { left_rad, .. }) = m.measurement.value {
                    sum += left_rad;
                }
                count += 1;
            }
        }
        let ours = t.elapsed().as_secs_f64();
        assert_eq!(count, N);
        assert!(sum > 0.0);
        eprintln!(
            "round {round}: floor IndexedReader {floor_idx:.3} s, floor MessageStream (whole file in memory) {floor_stream:.3} s, \
             McapSource decode+reorder {ours:.3} s, ratio {:.2}x / {:.2}x, {:.1} M msg/s",
            ours / floor_idx,
            ours / floor_stream,
            N as f64 / ours / 1e6
        );
    }
}
