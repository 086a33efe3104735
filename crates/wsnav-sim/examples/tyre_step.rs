//! A tyre changed at a stop for one 2 % larger (issue 20): how fast the filters' radius follows,
//! and the tyre monitor's events. `cargo run --release -p wsnav-sim --example tyre_step -- [SEED] [STEP_MM]`
use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_core::tyre::TyreConfig;
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{RearWheel, Scenario, SimConfig, TyreChange, simulate};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let seed: u64 = a.first().and_then(|s| s.parse().ok()).unwrap_or(3);
    let step_mm: f64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(6.3);
    let mut sim = SimConfig::new(Scenario::StopAndGo, seed);
    sim.duration_s = 1100.0;
    sim.tyres.change = Some(TyreChange { wheel: RearWheel::Right, at_s: 750.0, step_m: step_mm * 1e-3 });
    let drive = simulate(sim).unwrap();
    let config = filter_config_for(&drive.config, Tuning::default());
    for kind in [FilterKind::Fused, FilterKind::Wheelspeed, FilterKind::Gyro] {
        let options = SessionOptions {
            reference: Reference::Truth,
            output_period_ns: 1_000_000_000,
            ..SessionOptions::default()
        };
        let mut s = Session::new(kind, config, options).unwrap();
        s.enable_tyre_monitor(TyreConfig::default());
        let mut next = 0.0;
        for m in &drive.measurements {
            let step = s.push(m);
            let t = (m.stamp_ns - drive.config.start_ns) as f64 * 1e-9;
            for e in step.tyre_events.iter() {
                println!("{} {t:.1} s: {:?}", kind.name(), e);
            }
            if t >= next && t > 700.0 {
                next = t + 10.0;
                let truth = drive.truth_at(m.stamp_ns).unwrap();
                if let Some(c) = s.summary().calibration {
                    let sd = c.radius_covariance_m2[0][0].sqrt();
                    println!(
                        "{} {t:.0} s: right {:+.2} mm (sigma {:.3} mm), left {:+.2} mm; speed {:.1}; steps {} reopened {}",
                        kind.name(),
                        (c.radius_right_m - truth.radius_right_m) * 1e3,
                        sd * 1e3,
                        (c.radius_left_m - truth.radius_left_m) * 1e3,
                        truth.speed_mps,
                        s.summary().stats.radius_steps,
                        s.summary().stats.calibration_reopened
                    );
                }
            }
        }
        println!("{}: {:?}", kind.name(), s.summary().fixes);
    }
}
