use std::path::PathBuf;

/// A fresh path in the temp directory, unique per process and name.
pub fn temp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wsnav-cli-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A fixture of `wsnav-io`'s tests (one copy of each, with its provenance in the README there).
pub fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../wsnav-io/tests/fixtures").join(name)
}

/// A writer of hand-made ROS 2 logs (a copy of the one in `wsnav-io`'s tests, with what the
/// CLI's tests use).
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

    pub fn write(&mut self, channel_id: u16, log_time: u64, data: &[u8]) {
        let header =
            mcap::records::MessageHeader { channel_id, sequence: 0, log_time, publish_time: log_time };
        self.writer.write_to_known_channel(&header, data).unwrap();
    }

    pub fn finish(mut self) {
        self.writer.finish().unwrap();
    }
}
