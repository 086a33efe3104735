//! The README's results table: the paper's eight scenarios ([`Scenario::PAPER`]), every filter,
//! the paper's protocol (150 s of calibration, then GNSS removed until 5 s before the end), mean
//! over seeds, beside the paper.
//!
//! `cargo run --release -p wsnav-sim --example results -- [seeds] [paper] [--wide] [--scalar f32]`:
//! `paper` runs the paper's tuning; `--wide` prints one row per scenario, a column per filter (the
//! README's table), instead of a row per scenario and filter; `--scalar f32` runs the filters in
//! single precision. `TUNE="name=value,..."` sets tuning fields (experiments).
use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Scalar};
use wsnav_sim::study::{
    filter_config_for, outage_for, paper_protocol, paper_table, run_study_in, tuning_with,
};
use wsnav_sim::{Scenario, simulate};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seeds: u64 = args.first().map_or(5, |s| s.parse().expect("seed count"));
    let base = if args.iter().any(|a| a == "paper") { Tuning::paper() } else { Tuning::default() };
    // `TUNE="name=value,..."` sets tuning fields (experiments).
    let tuning = tuning_with(base, &std::env::var("TUNE").unwrap_or_default()).expect("TUNE");
    let wide = args.iter().any(|a| a == "--wide");
    let scalar = args.iter().position(|a| a == "--scalar").map_or(Scalar::F64, |i| {
        args.get(i + 1).and_then(|s| Scalar::from_name(s)).expect("--scalar f64|f32")
    });
    if wide {
        let names: Vec<&str> = FilterKind::ALL.iter().map(|k| k.name()).collect();
        println!("| scenario | {} | paper: ABS | paper: gyro |", names.join(" | "));
        println!("|---|{}---|---|", "---|".repeat(names.len()));
    } else {
        println!(
            "| scenario | filter | position error (m) | % of distance | heading error (rad) | paper: position (m) | paper: % | paper: heading (rad) |"
        );
        println!("|---|---|---|---|---|---|---|---|");
    }
    for scenario in Scenario::PAPER {
        let mut sums = [[0.0_f64; 3]; FilterKind::ALL.len()];
        for seed in 1..=seeds {
            let (sim, (start, end)) = paper_protocol(scenario, seed);
            let drive = simulate(sim).expect("valid scenario");
            let config = filter_config_for(&drive.config, tuning);
            let outage = outage_for(&drive, start, end).expect("outage inside the drive");
            let results =
                run_study_in(&drive, &FilterKind::ALL, scalar, &config, Some(outage), 1_000_000_000)
                    .expect("valid");
            for (sum, r) in sums.iter_mut().zip(&results) {
                let m = r.metrics.expect("outage table");
                sum[0] += m.position_error_m / seeds as f64;
                sum[1] += m.position_error_pct / seeds as f64;
                sum[2] += m.heading_error_rad / seeds as f64;
            }
        }
        let paper = paper_table(scenario);
        if wide {
            let cells: Vec<String> =
                sums.iter().map(|[p, pct, _]| format!("{p:.2} m ({pct:.3} %)")).collect();
            let (abs, gyro) = paper.map_or((String::new(), String::new()), |(a, g)| {
                (
                    format!("{} m ({} %)", a.position_error_m, a.position_error_pct),
                    format!("{} m ({} %)", g.position_error_m, g.position_error_pct),
                )
            });
            println!("| {} | {} | {abs} | {gyro} |", scenario.name(), cells.join(" | "));
            continue;
        }
        for (kind, sum) in FilterKind::ALL.iter().zip(sums) {
            let published = match (kind, paper) {
                (FilterKind::Wheelspeed, Some((abs, _))) => Some(abs),
                (FilterKind::Gyro, Some((_, gyro))) => Some(gyro),
                _ => None,
            };
            let [p, pct, h] = sum;
            let (pp, ppct, ph) = published.map_or((String::new(), String::new(), String::new()), |r| {
                (
                    format!("{}", r.position_error_m),
                    format!("{}", r.position_error_pct),
                    format!("{}", r.heading_error_rad),
                )
            });
            println!(
                "| {} | {} | {p:.2} | {pct:.3} | {h:.4} | {pp} | {ppct} | {ph} |",
                scenario.name(),
                kind.name()
            );
        }
    }
}
