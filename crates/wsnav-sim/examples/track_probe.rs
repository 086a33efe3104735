//! One drive of the `distribution` example, followed: the wheel-speed (or another) filter's
//! learnt effective track and its sigma, the radii's errors against the truth and the heading
//! error, every `EVERY_S` seconds; the radius steps and the followed data as they count up.
//!
//! `cargo run --release -p wsnav-sim --example track_probe -- SEED [KIND] [EVERY_S]`
use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_sim::simulate;
use wsnav_sim::study::{filter_config_for, outage_for, random_protocol};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let seed: u64 = a.first().and_then(|s| s.parse().ok()).expect("SEED");
    let kind = match a.get(1).map(String::as_str) {
        Some("gyro") => FilterKind::Gyro,
        Some("fused") => FilterKind::Fused,
        _ => FilterKind::Wheelspeed,
    };
    let every_s: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(5.0);
    // The distribution example's drive: 120 s of calibration, an outage of 60-180 s, 5 s back.
    let (config, (start_s, end_s)) = random_protocol(seed);
    let drive = simulate(config).expect("a drive");
    if std::env::var("PROBE_CONFIG").is_ok() {
        let c = &drive.config;
        println!(
            "gnss {} Hz velocity {} m/s (reported {}), antenna {:?}, wheels {} ticks at {} Hz, micro-slip {}",
            c.gnss_rate_hz,
            c.gnss.velocity_mps,
            c.gnss.reported_sigma_mps,
            c.vehicle.antenna_m,
            c.ticks_per_rev,
            c.wheel_rate_hz,
            c.surface.micro_slip
        );
    }
    let filter_config = filter_config_for(&drive.config, Tuning::default());
    let outage = outage_for(&drive, start_s, end_s).expect("an outage");
    let options = SessionOptions {
        outage: Some(outage),
        output_period_ns: 100_000_000,
        reference: Reference::Truth,
        warm_start: None,
    };
    let mut s = Session::new(kind, filter_config, options).expect("a session");
    println!(
        "seed {seed} {}: track {:.3} m, outage {start_s:.0}-{end_s:.0} s",
        kind.name(),
        drive.config.vehicle.track_m
    );
    println!(
        "{:>6} {:>5} {:>7} {:>6} {:>9} {:>9} {:>8} {:>8} {:>7} {:>5} {:>4}",
        "t s", "gnss", "track", "sig mm", "dR mm", "Rmean mm", "head mr", "yawr", "v", "steps", "fol"
    );
    let mut next = 0.0;
    let mut counts = (0, 0);
    // PROBE_NIS="T0,T1": every speed and course NIS between T0 and T1 (s).
    let nis_span: Option<(f64, f64)> = std::env::var("PROBE_NIS").ok().and_then(|v| {
        let (a, b) = v.split_once(',')?;
        Some((a.parse().ok()?, b.parse().ok()?))
    });
    let mut last_nis = (f64::NAN, f64::NAN);
    for m in &drive.measurements {
        let step = s.push(m);
        let t = (m.stamp_ns - drive.config.start_ns) as f64 * 1e-9;
        let stats = s.summary().stats;
        let changed = (stats.radius_steps, stats.followed_data) != counts;
        counts = (stats.radius_steps, stats.followed_data);
        if let Some((t0, t1)) = nis_span {
            let nis = (stats.last_speed_nis, stats.last_course_nis);
            if t >= t0
                && t <= t1
                && (nis.0.to_bits() != last_nis.0.to_bits() || nis.1.to_bits() != last_nis.1.to_bits())
            {
                let truth = drive.truth_at(m.stamp_ns).expect("truth");
                let e = s.filter().estimate().expect("an estimate");
                println!(
                    "  nis {t:>7.2}: speed {:>8.2} course {:>8.2}  v {:>5.2} yawr {:>6.3} track {:.4} sigma {:.1} mm steps {}",
                    nis.0,
                    nis.1,
                    truth.speed_mps,
                    truth.yaw_rate_radps,
                    e.track_and_sigma_m.map_or(f64::NAN, |t| t.0),
                    e.track_and_sigma_m.map_or(f64::NAN, |t| t.1 * 1e3),
                    stats.radius_steps
                );
            }
            last_nis = nis;
        }
        let Some(o) = step.output else { continue };
        if t < next && !changed {
            continue;
        }
        if !changed {
            next = t + every_s;
        }
        let e = o.estimate;
        let truth = drive.truth_at(m.stamp_ns).expect("truth");
        let (track, sigma) = e.track_and_sigma_m.unwrap_or((f64::NAN, f64::NAN));
        let d_r = (e.radius_right_m - e.radius_left_m) - (truth.radius_right_m - truth.radius_left_m);
        let mean =
            0.5 * (e.radius_right_m + e.radius_left_m) - 0.5 * (truth.radius_right_m + truth.radius_left_m);
        let head = (e.yaw_rad - truth.yaw_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        println!(
            "{t:>6.1} {:>5} {track:>7.4} {:>6.1} {:>9.4} {:>9.4} {:>8.2} {:>8.3} {:>7.2} {:>5} {:>4} {:>6.2}{}",
            e.gnss_used,
            sigma * 1e3,
            d_r * 1e3,
            mean * 1e3,
            head * 1e3,
            truth.yaw_rate_radps,
            truth.speed_mps,
            stats.radius_steps,
            stats.followed_data,
            e.sigma_yaw_rad * 1e3,
            if changed { "  <- changed" } else { "" }
        );
    }
    let summary = s.summary();
    println!(
        "radius steps {}, calibration reopened {}, GNSS velocity latency {:?} s",
        summary.stats.radius_steps, summary.stats.calibration_reopened, summary.gnss_velocity_latency_s
    );
}
