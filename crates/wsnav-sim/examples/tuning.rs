//! Compare tunings over scenarios and seeds with the paper's protocol (calibrate, then outage).
//!
//! `cargo run --release -p wsnav-sim --example tuning -- [seeds] [key=value ...]` where each
//! key is a `Tuning` field overriding the default (or `preset=paper`).
use wsnav_core::Tuning;
use wsnav_core::runner::FilterKind;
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
        let v: f64 = v.parse().unwrap();
        match k {
            "process_yaw_wheelspeed_rad" => tuning.process_yaw_wheelspeed_rad = v,
            "process_yaw_gyro_rad" => tuning.process_yaw_gyro_rad = v,
            "initial_radius_sigma_m" => tuning.initial_radius_sigma_m = v,
            "yaw_rate_sigma_radps" => tuning.yaw_rate_sigma_radps = v,
            "process_radius_m" => tuning.process_radius_m = v,
            "process_position_m" => tuning.process_position_m = v,
            "gnss_course_sigma_rad" => tuning.gnss_course_sigma_rad = v,
            "yaw_window_s" => tuning.yaw_window_s = v,
            "scalar_gate_nis" => tuning.scalar_gate_nis = v,
            "process_gyro_bias_radps" => tuning.process_gyro_bias_radps = v,
            "process_inv_gyro_scale" => tuning.process_inv_gyro_scale = v,
            _ => panic!("unknown {k}"),
        }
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
