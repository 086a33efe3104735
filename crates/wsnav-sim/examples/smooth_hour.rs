//! Smoothing a one-hour log: time and memory (the budget: under 1/1000 of real time,
//! 3.6 s, within 200 MB).
//!
//! `cargo run --release -p wsnav-sim --example smooth_hour -- [hours] [filter]`
//!
//! The drive streams from the simulator (commercial loop: bumps, crown, braking; 1 kHz wheels,
//! 100 Hz gyro, 10 Hz GNSS with a 2-minute outage every 10 minutes) into a session with smoothing
//! enabled and 10 Hz output; the log is not held in memory, so the peak resident set is the
//! session's (the filter, the smoother's nodes, the forward and smoothed outputs).
use std::time::Instant;

use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Scenario, SimConfig, SimEvent, Simulator};

/// Peak resident set of this process (kB), from /proc (Linux); 0 elsewhere.
fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

fn main() {
    let hours: f64 = std::env::args().nth(1).map_or(1.0, |s| s.parse().expect("hours"));
    let kind = std::env::args()
        .nth(2)
        .map_or(FilterKind::Gyro, |s| FilterKind::from_name(&s).expect("a filter name"));
    let mut sim = SimConfig::new(Scenario::Commercial, 1);
    sim.duration_s = hours * 3600.0;
    sim.truth_rate_hz = 1.0;
    sim.gnss_outages_s =
        (1..(hours * 6.0) as u32).map(|k| (f64::from(k) * 600.0, f64::from(k) * 600.0 + 120.0)).collect();
    let config = filter_config_for(&sim, Tuning::default());
    let options = SessionOptions {
        outage: None,
        output_period_ns: 100_000_000,
        reference: Reference::Gnss,
        warm_start: None,
    };
    let mut session = Session::new(kind, config, options).expect("valid options");
    if std::env::var("NO_SMOOTH").is_err() {
        session.enable_smoothing();
    }
    let before_kb = peak_rss_kb();
    let (mut forward_s, mut outputs) = (0.0, 0_u64);
    for event in Simulator::new(sim).expect("valid drive") {
        if let SimEvent::Measurement(m) = event {
            let t = Instant::now();
            let step = session.push(&m);
            forward_s += t.elapsed().as_secs_f64();
            outputs += u64::from(step.output.is_some());
        }
    }
    let t = Instant::now();
    let Ok(smoothed) = session.smooth() else {
        println!("forward pass alone {forward_s:.2} s");
        return;
    };
    let backward_s = t.elapsed().as_secs_f64();
    let stats = smoothed.stats;
    println!(
        "{} over {hours} h: {outputs} outputs, {} nodes ({} update runs), {:.1} MB kept by the smoother",
        kind.name(),
        stats.nodes,
        stats.update_runs,
        stats.bytes as f64 / 1e6
    );
    println!(
        "forward pass with recording {forward_s:.2} s, backward pass {backward_s:.2} s: {:.2} s in all = 1/{:.0} of real time",
        forward_s + backward_s,
        hours * 3600.0 / (forward_s + backward_s)
    );
    println!(
        "peak resident set {:.0} MB ({:.0} MB before the drive; the simulator's own plan included)",
        peak_rss_kb() as f64 / 1024.0,
        before_kb as f64 / 1024.0
    );
}
