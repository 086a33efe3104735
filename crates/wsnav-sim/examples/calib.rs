use wsnav_core::Tuning;
use wsnav_core::session::FilterKind;
use wsnav_sim::study::{filter_config_for, outage_for, paper_protocol, run_study};
use wsnav_sim::{Scenario, simulate};
fn main() {
    for sc in [Scenario::Garage, Scenario::Ticks2000, Scenario::SpareTyre, Scenario::GyroMiscalibrated] {
        for seed in 1..=5 {
            let (sim, (start, end)) = paper_protocol(sc, seed);
            let drive = simulate(sim).unwrap();
            let config = filter_config_for(&drive.config, Tuning::default());
            let outage = outage_for(&drive, start, end).unwrap();
            let rs = run_study(&drive, &FilterKind::ALL, &config, Some(outage), 1_000_000_000).unwrap();
            let v = drive.config.vehicle;
            let g = drive.config.gyro;
            print!("{:10} {seed}", sc.name());
            for r in &rs {
                let e = r.pre_outage_estimate.unwrap();
                let m = r.metrics.unwrap();
                print!(
                    " | {} dR {:+5.1}um Rm {:+5.0}um",
                    &r.kind.name()[..2],
                    ((e.radius_right_m - e.radius_left_m) - (v.radius_right_m - v.radius_left_m)) * 1e6,
                    (0.5 * (e.radius_right_m + e.radius_left_m) - 0.5 * (v.radius_right_m + v.radius_left_m))
                        * 1e6
                );
                if let (Some(a), Some(b)) = (e.gyro_scale, e.gyro_bias_radps) {
                    print!(" a {:+.3}% b {:+.1e}", (a / g.scale - 1.0) * 100.0, b - g.bias_radps);
                }
                print!(" {:.2}m", m.position_error_m);
            }
            println!();
        }
    }
}
