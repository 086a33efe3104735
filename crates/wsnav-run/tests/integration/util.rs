//! Shared fixtures: simulated logs written once per test process.

use std::path::{Path, PathBuf};

use wsnav_io::Ros2LogWriter;
use wsnav_sim::{Scenario, SimConfig, SimEvent, Simulator};

/// A fresh path in this process's temp folder.
pub fn temp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("wsnav-run-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

/// Simulate `config` into an MCAP log at `path`.
pub fn write_log(path: &Path, config: SimConfig) {
    let mut w = Ros2LogWriter::create(path).expect("create the log");
    for event in Simulator::new(config).expect("valid scenario") {
        if let SimEvent::Measurement(m) = event {
            w.write(&m).expect("write");
        }
    }
    w.finish().expect("finish");
}

/// A 40 s garage drive (seed 1), written once.
pub fn garage() -> &'static PathBuf {
    static LOG: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    LOG.get_or_init(|| {
        let p = temp_path("garage-40s.mcap");
        let mut c = SimConfig::new(Scenario::Garage, 1);
        c.duration_s = 40.0;
        write_log(&p, c);
        p
    })
}
