//! Tyre alerts in normal driving: none. Runs the wheel-speed and gyro filters with the tyre
//! monitor over `SimConfig::random` drives (every route family, lever arms, GNSS 1-20 Hz with
//! multipath jumps, gyro grades, bumps, crown, braking, spare tyres in 4 %) with a GNSS outage of
//! a minute in every other drive, and over the paper's scenarios (garage, braking, wide lot,
//! commercial, spare tyre, 2000 ticks, antenna over the CG, miscalibrated gyro) an hour each,
//! with a two-minute outage every ten minutes, and counts the events.
//!
//! `cargo run --release -p wsnav-sim --example tyre_quiet -- [random drives] [paper hours]`
//! (defaults 40 and 0.5: 40 random drives stretched to 15 minutes each, 10 hours, and the eight
//! paper scenarios half an hour each, 4 hours). The random drives are stretched because the
//! monitor learns for minutes before it watches: most 200-600 s drives end before that.
use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_core::tyre::{TyreConfig, TyreEventKind};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Scenario, SimConfig, SimEvent, Simulator};

#[derive(Default)]
struct Tally {
    driven_s: f64,
    watched_s: f64,
    alerts: Vec<String>,
    not_observable: u64,
}

fn run(sim: &SimConfig, kind: FilterKind, label: &str, tally: &mut Tally) {
    let config = filter_config_for(sim, Tuning::default());
    let options = SessionOptions {
        outage: None,
        output_period_ns: 1_000_000_000,
        reference: Reference::Gnss,
        warm_start: None,
    };
    let mut session = Session::new(kind, config, options).expect("valid options");
    session.enable_tyre_monitor(TyreConfig::default());
    let (mut last_ns, mut watched_from) = (None, None);
    for event in Simulator::new(sim.clone()).expect("valid drive") {
        let SimEvent::Measurement(m) = event else { continue };
        let step = session.push(&m);
        last_ns = Some(m.stamp_ns);
        if watched_from.is_none()
            && session.tyre_monitor().is_some_and(wsnav_core::tyre::TyreMonitor::watching)
        {
            watched_from = Some(m.stamp_ns);
        }
        for e in step.tyre_events.iter() {
            if e.kind == TyreEventKind::RadiiNotObservable {
                tally.not_observable += 1;
            } else {
                let t = (e.stamp_ns - sim.start_ns) as f64 * 1e-9;
                tally.alerts.push(format!(
                    "{label} {}: {} {} at {t:.0} s, {:.0} um (sigma {:.0})",
                    kind.name(),
                    e.kind.name(),
                    e.wheel.map_or("axle", |w| w.name()),
                    e.size_m * 1e6,
                    e.sigma_m * 1e6
                ));
            }
        }
    }
    let end = last_ns.unwrap_or(sim.start_ns);
    tally.driven_s += (end - sim.start_ns) as f64 * 1e-9;
    tally.watched_s += watched_from.map_or(0.0, |w| (end - w) as f64 * 1e-9);
}

fn main() {
    let randoms: u64 = std::env::args().nth(1).map_or(40, |s| s.parse().expect("drives"));
    let paper_h: f64 = std::env::args().nth(2).map_or(0.5, |s| s.parse().expect("hours"));
    for kind in [FilterKind::Wheelspeed, FilterKind::Gyro] {
        let mut tally = Tally::default();
        for seed in 1..=randoms {
            let mut sim = SimConfig::random(seed);
            sim.stretch(900.0);
            if seed % 2 == 0 {
                let mid = 0.5 * sim.duration_s;
                sim.gnss_outages_s = vec![(mid, mid + 60.0)];
            }
            run(&sim, kind, &format!("random {seed}"), &mut tally);
        }
        for scenario in Scenario::PAPER {
            if paper_h <= 0.0 {
                break;
            }
            let mut sim = SimConfig::new(scenario, 1);
            sim.duration_s = paper_h * 3600.0;
            sim.truth_rate_hz = 1.0;
            sim.gnss_outages_s = (1..(paper_h * 6.0) as u32)
                .map(|k| (f64::from(k) * 600.0, f64::from(k) * 600.0 + 120.0))
                .collect();
            run(&sim, kind, scenario.name(), &mut tally);
        }
        println!(
            "{}: {:.1} h driven, {:.1} h watched, {} alerts or changes, {} not-observable notices",
            kind.name(),
            tally.driven_s / 3600.0,
            tally.watched_s / 3600.0,
            tally.alerts.len(),
            tally.not_observable
        );
        for a in &tally.alerts {
            println!("  {a}");
        }
    }
}
