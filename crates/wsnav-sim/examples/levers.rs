//! The paper's protocol on a scenario with the antenna moved and the GNSS error changed: mean
//! outage error and differential-radius error at the outage start over seeds, both filters.
//!
//! `cargo run --release -p wsnav-sim --example levers -- SCENARIO LX LY MARKOV_M TAU_S SEEDS [tuning.KEY=V ...] [gyro=mems]`
//!
//! e.g. `... -- garage 1.5 0 0.25 30 5` is the "antenna 1.5 m ahead, Gauss-Markov GNSS".
use wsnav_core::Tuning;
use wsnav_core::session::FilterKind;
use wsnav_sim::study::{filter_config_for, outage_for, paper_protocol, run_study};
use wsnav_sim::{Scenario, simulate};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize| args[i].parse::<f64>().expect("a number");
    let scenario = Scenario::from_name(&args[0]).expect("a scenario name");
    let (lx, ly, markov_m, tau_s, seeds) = (num(1), num(2), num(3), num(4), num(5) as u64);
    let mut tuning = Tuning::default();
    let mut mems = false;
    for kv in &args[6..] {
        let (k, v) = kv.split_once('=').expect("key=value");
        match k.strip_prefix("tuning.") {
            Some(field) => *tuning.field_mut(field).expect("a tuning field") = v.parse().expect("a number"),
            None if k == "gyro" && v == "mems" => mems = true,
            None => panic!("unknown {k}"),
        }
    }
    for kind in [FilterKind::Wheelspeed, FilterKind::Gyro] {
        let (mut pct, mut ddr, mut heading) = (0.0, 0.0, 0.0);
        for seed in 1..=seeds {
            let (mut sim, (a, b)) = paper_protocol(scenario, seed);
            sim.vehicle.antenna_m = [lx, ly];
            sim.gnss.markov_m = markov_m;
            sim.gnss.markov_tau_s = tau_s;
            if mems {
                sim.gyro.noise_radps = 0.03;
                sim.gyro.bias_radps = 0.02;
                sim.gyro.scale = 0.97;
            }
            let drive = simulate(sim).expect("valid");
            let config = filter_config_for(&drive.config, tuning);
            let outage = outage_for(&drive, a, b).expect("outage");
            let r = run_study(&drive, &[kind], &config, Some(outage), 1_000_000_000).expect("run").remove(0);
            let m = r.metrics.expect("table");
            let e = r.pre_outage_estimate.expect("initialised");
            let v = drive.config.vehicle;
            pct += m.position_error_pct / seeds as f64;
            heading += m.heading_error_rad / seeds as f64;
            ddr += ((e.radius_right_m - e.radius_left_m) - (v.radius_right_m - v.radius_left_m)).abs() * 1e6
                / seeds as f64;
        }
        println!(
            "{} {} lever [{lx}, {ly}] GM {markov_m} m / {tau_s} s: {pct:.3} %, heading {heading:.4} rad, |dDR| {ddr:.1} um",
            scenario.name(),
            kind.name()
        );
    }
}
