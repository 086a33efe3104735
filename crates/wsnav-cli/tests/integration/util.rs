use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `wsnav-cli ARGS`, run to its end.
pub fn cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wsnav-cli")).args(args).output().expect("run wsnav-cli")
}

/// A run's stdout and stderr as text.
pub fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// A path as an argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The stamp (ns) of an estimate CSV's second row (its third line; the header is the first).
pub fn first_stamp_ns(csv: &Path) -> i64 {
    std::fs::read_to_string(csv).unwrap().lines().nth(2).unwrap().split(',').next().unwrap().parse().unwrap()
}

/// A file of the comma2k19 RAV4 segment (tests/data/comma2k19).
pub fn segment(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/comma2k19").join(name)
}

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
