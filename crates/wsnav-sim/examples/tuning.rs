//! Compare tunings over scenarios and seeds with the paper's protocol (calibrate, then outage).
//!
//! `cargo run --release -p wsnav-sim --example tuning -- [seeds] [key=value ...]` where each
//! key is a `Tuning` field overriding the default (or `preset=paper`).
use wsnav_core::Tuning;
use wsnav_core::session::FilterKind;
use wsnav_sim::study::{filter_config_for, outage_for, paper_protocol, run_study};
use wsnav_sim::{Scenario, simulate};

fn main() {
    let mut args = std::env::args().skip(1);
    let seeds: u64 = args.next().map_or(3, |s| s.parse().unwrap());
    let mut tuning = Tuning::default();
    for kv in args {
        let (k, v) = kv.split_once('=').unwrap();
        if k == "preset" {
            tuning = if v == "paper" { Tuning::paper() } else { Tuning::default() };
            continue;
        }
        *tuning.field_mut(k).unwrap_or_else(|| panic!("unknown tuning field {k}")) = v.parse().unwrap();
    }
    let kinds = [FilterKind::Wheelspeed, FilterKind::Gyro, FilterKind::GyroEquivalent];
    println!("{:20} {:>22} {:>22} {:>22}", "scenario (mean/max %)", "wheelspeed", "gyro", "gyro-eq");
    for scenario in Scenario::PAPER {
        let mut sums = [(0.0_f64, 0.0_f64); 3];
        for seed in 1..=seeds {
            let (sim, (start, end)) = paper_protocol(scenario, seed);
            let drive = simulate(sim).unwrap();
            let config = filter_config_for(&drive.config, tuning);
            let outage = outage_for(&drive, start, end).unwrap();
            let results = run_study(&drive, &kinds, &config, Some(outage), 1_000_000_000).unwrap();
            for (s, r) in sums.iter_mut().zip(&results) {
                let pct = r.metrics.map_or(f64::NAN, |m| m.position_error_pct);
                s.0 += pct / seeds as f64;
                s.1 = s.1.max(pct);
            }
        }
        print!("{:20}", scenario.name());
        for (mean, max) in sums {
            print!(" {mean:>10.3} / {max:>9.3}");
        }
        println!();
    }
}
