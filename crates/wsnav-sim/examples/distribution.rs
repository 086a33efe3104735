//! How the filters generalise: randomised drives ([`SimConfig::random`]), GNSS cut in software
//! for 60-180 s after 120 s of calibration (shorter where the drive is shorter) and re-acquired
//! for the last 5 s, scored against the truth at the end of the outage. Prints, per filter, the
//! median and 90th percentile of the % position error and of the heading error, then one line
//! per drive.
//!
//! `cargo run --release -p wsnav-sim --example distribution -- FIRST_SEED COUNT [axle]`
//!
//! With `axle`, every drive is run twice, with its antenna where the generator put it and with
//! the antenna over the rear axle (everything else the same, noise included), and the ratio of
//! the two errors is summarised: the lever arm's cost.
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use wsnav_core::Tuning;
use wsnav_core::session::FilterKind;
use wsnav_sim::study::{
    RANDOM_CALIBRATION_S as CALIBRATION_S, RANDOM_REACQUIRED_S as REACQUIRED_S, filter_config_for,
    outage_for, random_protocol, run_study, tuning_with,
};
use wsnav_sim::{Drive, simulate};

/// The filters compared.
const KINDS: [FilterKind; 2] = [FilterKind::Wheelspeed, FilterKind::Gyro];

/// One filter's score at the end of the outage.
#[derive(Clone, Copy, Debug)]
struct Score {
    position_error_pct: f64,
    heading_error_rad: f64,
}

/// The one place that uses the study API: run [`KINDS`] over `drive` with GNSS cut from
/// `start_s` to `end_s` (from the drive's start), scored against the truth.
fn score(drive: &Drive, start_s: f64, end_s: f64) -> Result<Vec<Score>, String> {
    let config = filter_config_for(&drive.config, tuning());
    let outage = outage_for(drive, start_s, end_s).map_err(|e| e.to_string())?;
    let results =
        run_study(drive, &KINDS, &config, Some(outage), 1_000_000_000).map_err(|e| e.to_string())?;
    results
        .iter()
        .map(|r| {
            let m = r.metrics.ok_or_else(|| format!("{}: no outage table", r.kind.name()))?;
            if std::env::var("WSNAV_DEBUG").is_ok() {
                eprintln!(
                    "{} latency {:?} reopened {}",
                    r.kind.name(),
                    r.summary.gnss_velocity_latency_s,
                    r.stats.calibration_reopened
                );
            }
            Ok(Score { position_error_pct: m.position_error_pct, heading_error_rad: m.heading_error_rad })
        })
        .collect()
}

/// One drive's set-up and result.
struct Row {
    seed: u64,
    family: &'static str,
    antenna_m: [f64; 2],
    /// Gyro grade: 0 automotive .. 1 cheap MEMS (noise density on the generator's log scale).
    grade: f64,
    outage_s: f64,
    path_m: f64,
    scores: Result<Vec<Score>, String>,
}

fn run(seed: u64, axle: bool) -> Row {
    let (mut config, (_, end_s)) = random_protocol(seed);
    if axle {
        config.vehicle.antenna_m = [0.0, 0.0];
    }
    let family = config.route.as_ref().map_or("paper", |r| r.family.name());
    let antenna_m = config.vehicle.antenna_m;
    let noise_at_100_hz = config.gyro.noise_radps * (100.0 / config.gyro_rate_hz).sqrt();
    let grade = (noise_at_100_hz / 0.003).log10();
    let (scores, path_m) = match simulate(config) {
        Ok(drive) => {
            let at = |s: f64| {
                drive.truth_at(drive.config.start_ns + (s * 1e9) as i64).map_or(0.0, |t| t.distance_m)
            };
            (score(&drive, CALIBRATION_S, end_s), at(end_s) - at(CALIBRATION_S))
        }
        Err(e) => (Err(e.to_string()), 0.0),
    };
    Row { seed, family, antenna_m, grade, outage_s: end_s - CALIBRATION_S, path_m, scores }
}

fn percentile(values: &mut [f64], p: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let rank = p * (values.len() - 1) as f64;
    let (lo, hi) = (rank.floor() as usize, rank.ceil() as usize);
    values[lo] + (rank - lo as f64) * (values[hi] - values[lo])
}

fn main() {
    let mut args = std::env::args().skip(1);
    let first: u64 = args.next().map_or(1000, |s| s.parse().expect("FIRST_SEED"));
    let count: u64 = args.next().map_or(50, |s| s.parse().expect("COUNT"));
    let compare_axle = args.next().as_deref() == Some("axle");
    let start = std::time::Instant::now();
    let next = AtomicU64::new(first);
    let rows = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| {
                loop {
                    let seed = next.fetch_add(1, Ordering::Relaxed);
                    if seed >= first + count {
                        break;
                    }
                    let row = (run(seed, false), compare_axle.then(|| run(seed, true)));
                    rows.lock().expect("no panics while holding it").push(row);
                }
            });
        }
    });
    let mut pairs = rows.into_inner().expect("threads done");
    pairs.sort_by_key(|r| r.0.seed);
    if compare_axle {
        println!(
            "lever arm against the axle, {count} random drives from seed {first} (error with the drawn antenna / error over the axle):"
        );
        println!();
        println!("| filter | median | p90 | max | drives within 1.25x |");
        println!("|---|---|---|---|---|");
        for (i, kind) in KINDS.iter().enumerate() {
            let mut ratios: Vec<f64> = pairs
                .iter()
                .filter_map(|(a, b)| {
                    let (a, b) = (a.scores.as_ref().ok()?[i], b.as_ref()?.scores.as_ref().ok()?[i]);
                    Some(a.position_error_pct / b.position_error_pct.max(1e-9))
                })
                .collect();
            let within = ratios.iter().filter(|r| **r <= 1.25).count();
            let n = ratios.len();
            let max = ratios.iter().copied().fold(0.0, f64::max);
            println!(
                "| {} | {:.2} | {:.2} | {max:.2} | {within} of {n} |",
                kind.name(),
                percentile(&mut ratios, 0.5),
                percentile(&mut ratios, 0.9)
            );
        }
        return;
    }
    let rows: Vec<Row> = pairs.into_iter().map(|(a, _)| a).collect();
    println!(
        "{count} random drives from seed {first}: GNSS cut after {CALIBRATION_S:.0} s for 60-180 s (as the drive allows), back for the last {REACQUIRED_S:.0} s; {:.0} s",
        start.elapsed().as_secs_f64()
    );
    println!();
    println!("| filter | drives | % position error: median | p90 | heading error (rad): median | p90 |");
    println!("|---|---|---|---|---|---|");
    for (i, kind) in KINDS.iter().enumerate() {
        let scored: Vec<Score> = rows.iter().filter_map(|r| r.scores.as_ref().ok().map(|s| s[i])).collect();
        let mut pct: Vec<f64> = scored.iter().map(|s| s.position_error_pct).collect();
        let mut heading: Vec<f64> = scored.iter().map(|s| s.heading_error_rad).collect();
        println!(
            "| {} | {} | {:.3} | {:.3} | {:.4} | {:.4} |",
            kind.name(),
            scored.len(),
            percentile(&mut pct, 0.5),
            percentile(&mut pct, 0.9),
            percentile(&mut heading, 0.5),
            percentile(&mut heading, 0.9)
        );
    }
    println!();
    print!(
        "{:>6} {:13} {:>13} {:>10} {:>7} {:>7}",
        "seed", "family", "lever arm m", "gyro", "cut s", "path m"
    );
    for kind in KINDS {
        print!(" {:>13} {:>9}", format!("{} %", kind.name()), "head rad");
    }
    println!();
    for r in &rows {
        let label = if r.grade < 1.0 / 3.0 {
            "auto"
        } else if r.grade < 2.0 / 3.0 {
            "mid"
        } else {
            "mems"
        };
        print!(
            "{:>6} {:13} {:>+6.2},{:>+5.2} {label:>5} {:.2} {:>7.0} {:>7.0}",
            r.seed, r.family, r.antenna_m[0], r.antenna_m[1], r.grade, r.outage_s, r.path_m
        );
        match &r.scores {
            Ok(scores) => {
                for s in scores {
                    print!(" {:>13.3} {:>9.4}", s.position_error_pct, s.heading_error_rad);
                }
            }
            Err(e) => print!(" failed: {e}"),
        }
        println!();
    }
}

/// Tuning overrides from `TUNE="name=value,..."` (experiments).
fn tuning() -> Tuning {
    tuning_with(Tuning::default(), &std::env::var("TUNE").unwrap_or_default()).expect("TUNE")
}
