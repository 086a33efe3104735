//! Scratch: run every filter over a scenario and print the outage table.
use wsnav_core::runner::FilterKind;
use wsnav_core::sim::{simulate, Scenario, SimConfig};
use wsnav_core::study::{filter_config_for, outage_for, run_study};
use wsnav_core::Tuning;

fn main() {
    let name = std::env::args().nth(1).unwrap_or_else(|| "garage".into());
    let start: f64 = std::env::args().nth(2).map_or(55.0, |s| s.parse().unwrap());
    let scenario = Scenario::from_name(&name).unwrap();
    let drive = simulate(SimConfig::new(scenario, 1)).unwrap();
    let config = filter_config_for(&drive.config, Tuning::default());
    let outage = outage_for(&drive, start, -5.0).unwrap();
    let t = std::time::Instant::now();
    let results = run_study(&drive, &FilterKind::ALL, &config, Some(outage), 100_000_000).unwrap();
    eprintln!("{} measurements, {:.2} s", drive.measurements.len(), t.elapsed().as_secs_f64());
    let v = drive.config.vehicle;
    for r in results {
        let m = r.metrics.unwrap();
        let pre = r.pre_outage_estimate.unwrap();
        println!(
            "{:14} pos {:7.2} m ({:5.2} %) head {:.4} rad | pre: dR {:+.1} um Rl err {:+.1} um a {:?} b {:?} | gated fix {} vel {} yaw {} refused {}",
            r.kind.name(), m.position_error_m, m.position_error_pct, m.heading_error_rad,
            ((pre.radius_right_m - pre.radius_left_m) - (v.radius_right_m - v.radius_left_m)) * 1e6,
            (pre.radius_left_m - v.radius_left_m) * 1e6,
            pre.gyro_scale, pre.gyro_bias_radps, r.stats.fixes_gated, r.stats.velocities_gated, r.stats.yaw_windows_gated, r.refused
        );
    }
}
