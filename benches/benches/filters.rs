//! Filter throughput on a simulated garage drive (1 kHz wheels, 100 Hz gyro, 10 Hz GNSS):
//! each of the four filters through the shared session, against the floor of visiting every
//! measurement, in the same run. `cargo bench -p wsnav-benches --bench filters`.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Session, SessionOptions};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Scenario, SimConfig, simulate};

fn filters(c: &mut Criterion) {
    let mut sim = SimConfig::new(Scenario::Garage, 1);
    sim.duration_s = 60.0;
    let drive = simulate(sim).expect("valid scenario");
    let config = filter_config_for(&drive.config, Tuning::default());
    let mut group = c.benchmark_group("filters");
    group.throughput(Throughput::Elements(drive.measurements.len() as u64));
    group.sample_size(20);
    group.bench_function("floor: visit every measurement", |b| {
        b.iter(|| drive.measurements.iter().map(|m| black_box(m).stamp_ns).fold(0_i64, i64::wrapping_add));
    });
    for kind in FilterKind::ALL {
        group.bench_function(kind.name(), |b| {
            b.iter(|| {
                let mut session =
                    Session::new(kind, config, SessionOptions::default()).expect("valid config");
                for m in &drive.measurements {
                    let _ = black_box(session.push(m));
                }
                session.filter().estimate()
            });
        });
    }
    group.finish();
}

criterion_group!(benches, filters);
criterion_main!(benches);
