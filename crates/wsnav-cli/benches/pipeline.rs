//! The `wsnav-cli run` engine (`wsnav_run::run`) on a small simulated log (60 s of the garage drive: 1 kHz
//! wheels, 100 Hz gyro, 10 Hz GNSS, ~67 k messages), against the floor of decompressing and
//! visiting every message with the mcap crate alone, in the same run:
//! `cargo bench -p wsnav-cli --bench pipeline`. The 1-hour end-to-end figures come from
//! `scripts/bench-cli.sh` (see docs/cli.md).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use wsnav_core::session::FilterKind;
use wsnav_io::config::RunConfig;
use wsnav_io::{McapSource, Ros2LogWriter, SourceEvent, TopicConfig};
use wsnav_run::{FilterChoice, Input, NoProgress, OutageSpec, RunSpec, Sink, SinkEstimate};
use wsnav_sim::{Scenario, SimConfig, SimEvent, Simulator};

fn write_log(path: &Path) -> u64 {
    let mut config = SimConfig::new(Scenario::Garage, 1);
    config.duration_s = 60.0;
    let mut w = Ros2LogWriter::create(path).expect("create the log");
    let mut n = 0;
    for event in Simulator::new(config).expect("valid scenario") {
        if let SimEvent::Measurement(m) = event {
            w.write(&m).expect("write");
            n += 1;
        }
    }
    w.finish().expect("finish");
    n
}

/// Counts the estimates.
struct Count(u64);

impl Sink for Count {
    fn estimate(&mut self, _e: &SinkEstimate<'_>) -> Result<(), wsnav_run::sink::SinkError> {
        self.0 += 1;
        Ok(())
    }
}

fn pipeline(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("wsnav-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let log = dir.join("garage-60s.mcap");
    let messages = write_log(&log);
    let mut group = c.benchmark_group("pipeline");
    group.throughput(Throughput::Elements(messages));
    group.sample_size(20);
    group.bench_function("floor: mcap IndexedReader visit", |b| {
        b.iter(|| black_box(wsnav_benches::mcap_floor(&log).expect("floor")));
    });
    group.bench_function("McapSource decode+reorder", |b| {
        b.iter(|| {
            let source = McapSource::open(&log, &TopicConfig::default()).expect("open");
            source.filter(|e| matches!(e, Ok(SourceEvent::Measurement(_)))).count()
        });
    });
    for (name, kinds) in [
        ("run --filter wheelspeed", vec![FilterKind::Wheelspeed]),
        ("run --filter both", vec![FilterKind::Wheelspeed, FilterKind::Gyro]),
    ] {
        let mut spec = RunSpec::new(Input::Log(log.clone()), RunConfig::default());
        spec.outage = Some(OutageSpec::new(30.0, -5.0).expect("a window"));
        spec.filters = FilterChoice::Kinds(kinds);
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut count = Count(0);
                let report = wsnav_run::run(&spec, &mut [&mut count], &mut NoProgress).expect("run");
                black_box((report.filters.len(), count.0))
            });
        });
    }
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, pipeline);
criterion_main!(benches);
