use std::collections::BTreeMap;
use std::path::PathBuf;

use wsnav_io::decode::{Header, JointState, Time};
use wsnav_io::schema::MessageType;
use wsnav_io::source::{Skipped, SourceItem};
use wsnav_io::{Error, SourceEvent};

/// A fresh path in the temp directory, unique per process and name.
pub fn temp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wsnav-io-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

/// Everything a source yields, split into measurements, skips and the final error.
pub fn drain(
    source: impl Iterator<Item = Result<SourceEvent, Error>>,
) -> (Vec<SourceItem>, Vec<Skipped>, Option<Error>) {
    let (mut items, mut skips, mut error) = (Vec::new(), Vec::new(), None);
    for event in source {
        match event {
            Ok(SourceEvent::Measurement(m)) => {
                assert!(error.is_none(), "event after the fatal error");
                items.push(m);
            }
            Ok(SourceEvent::Skipped(s)) => skips.push(s),
            Err(e) => {
                assert!(error.is_none(), "two fatal errors");
                error = Some(e);
            }
        }
    }
    (items, skips, error)
}

pub fn joint_state(stamp_ns: i64, names: &[&str], position: &[f64]) -> Vec<u8> {
    JointState {
        header: Header { stamp: Time::from_ns(stamp_ns), frame_id: String::new() },
        name: names.iter().map(|s| (*s).to_owned()).collect(),
        position: position.to_vec(),
        velocity: vec![],
        effort: vec![],
    }
    .encode(wsnav_io::cdr::Endian::Little)
}

/// A writer of hand-made ROS 2 logs.
pub struct RawLog {
    pub writer: mcap::Writer<std::io::BufWriter<std::fs::File>>,
}

impl RawLog {
    pub fn create(path: &std::path::Path, compression: Option<mcap::Compression>) -> Self {
        let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(compression)
            .chunk_size(Some(4096))
            .create(f)
            .unwrap();
        Self { writer }
    }

    pub fn channel(&mut self, topic: &str, kind: MessageType) -> u16 {
        let schema = self.writer.add_schema(kind.name(), "ros2msg", kind.definition().as_bytes()).unwrap();
        self.writer.add_channel(schema, topic, "cdr", &BTreeMap::new()).unwrap()
    }

    pub fn write(&mut self, channel_id: u16, log_time: u64, data: &[u8]) {
        let header =
            mcap::records::MessageHeader { channel_id, sequence: 0, log_time, publish_time: log_time };
        self.writer.write_to_known_channel(&header, data).unwrap();
    }

    pub fn finish(mut self) {
        self.writer.finish().unwrap();
    }
}
