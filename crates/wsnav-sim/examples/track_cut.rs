//! The learnt effective track's consistency at the cut, over the `distribution` example's drives:
//! per drive the wheel-speed (or another) filter's last estimate before GNSS is cut, its track
//! and sigma against the true track, then the rms of (error / sigma) and the counts beyond 2 and
//! 3 sigma. A faster [`track_probe`](track_probe.rs) over many seeds (nothing but the cut).
//!
//! `cargo run --release -p wsnav-sim --example track_cut -- FIRST_SEED COUNT [KIND]`
use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_sim::simulate;
use wsnav_sim::study::{filter_config_for, outage_for, random_protocol};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let first: u64 = a.first().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let count: u64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let kind = match a.get(2).map(String::as_str) {
        Some("gyro") => FilterKind::Gyro,
        Some("fused") => FilterKind::Fused,
        _ => FilterKind::Wheelspeed,
    };
    let (mut z2, mut n, mut beyond2, mut beyond3) = (0.0, 0_u32, 0, 0);
    let mut errors_mm = Vec::new();
    for seed in first..first + count {
        // The distribution example's drive: 120 s of calibration, an outage of 60-180 s.
        let (config, (start_s, end_s)) = random_protocol(seed);
        let drive = simulate(config).expect("a drive");
        let filter_config = filter_config_for(&drive.config, Tuning::default());
        let outage = outage_for(&drive, start_s, end_s).expect("an outage");
        let options =
            SessionOptions { outage: Some(outage), reference: Reference::Truth, ..Default::default() };
        let mut s = Session::new(kind, filter_config, options).expect("a session");
        let mut last = None;
        for m in &drive.measurements {
            let t = (m.stamp_ns - drive.config.start_ns) as f64 * 1e-9;
            if t >= start_s {
                break;
            }
            if let Some(o) = s.push(m).output {
                last = Some((t, o.estimate));
            }
        }
        let truth = drive.config.vehicle.track_m;
        let Some((t, e)) = last else { continue };
        let Some((track, sigma)) = e.track_and_sigma_m else {
            println!("{seed} {truth:.3} {t:.1} no track");
            continue;
        };
        let z = (track - truth) / sigma;
        println!(
            "{seed} {truth:.3} {t:.1} {track:.4} {:.1} {:+.1} {z:+.2}",
            sigma * 1e3,
            (track - truth) * 1e3
        );
        z2 += z * z;
        n += 1;
        beyond2 += usize::from(z.abs() > 2.0);
        beyond3 += usize::from(z.abs() > 3.0);
        errors_mm.push(((track - truth) * 1e3).abs());
    }
    errors_mm.sort_by(f64::total_cmp);
    let q = |p: f64| {
        errors_mm.get(((errors_mm.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN)
    };
    println!(
        "rms z {:.2} over {n}, beyond 2 sigma {beyond2}, beyond 3 sigma {beyond3}; |error| median {:.1} mm p90 {:.1} mm max {:.1} mm",
        (z2 / f64::from(n.max(1))).sqrt(),
        q(0.5),
        q(0.9),
        q(1.0)
    );
}
