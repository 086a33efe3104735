//! Filter throughput on a simulated garage drive (measurements per second), for timing and
//! callgrind comparisons: `cargo run --release -p wsnav-sim --example speed -- FILTER [REPS]`.
use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Session, SessionOptions, Step};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Scenario, SimConfig, simulate};
fn main() {
    let mut sim = SimConfig::new(Scenario::Garage, 1);
    sim.duration_s = 120.0;
    let drive = simulate(sim).expect("valid scenario");
    let config = filter_config_for(&drive.config, Tuning::default());
    let kind =
        FilterKind::from_name(&std::env::args().nth(1).expect("a filter name")).expect("a filter name");
    let reps: usize = std::env::args().nth(2).map_or(1, |s| s.parse().expect("a count"));
    let t = std::time::Instant::now();
    for _ in 0..reps {
        let mut s = Session::new(kind, config, SessionOptions::default()).expect("valid config");
        let mut step = Step::default();
        for m in &drive.measurements {
            s.push_into(m, &mut step);
            std::hint::black_box(&step);
        }
        // As a run ends (the report's configuration check line).
        std::hint::black_box(s.summary());
    }
    let rate = (drive.measurements.len() * reps) as f64 / t.elapsed().as_secs_f64() / 1e6;
    println!("{} {rate:.1} M/s", kind.name());
}
