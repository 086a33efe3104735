//! The configuration check ([`wsnav_core::check`]) over correct setups: what it measures on
//! randomised drives (`SimConfig::random` and `random_wide`) and the paper's scenarios, and
//! whether it raised anything. The thresholds of `check.rs` were chosen beyond the extremes
//! this prints.
//!
//! `cargo run --release -p wsnav-sim --example selfcheck -- FIRST_SEED COUNT [DURATION_S] [-v]`
//!
//! Each drive runs through a fused-filter session with the configuration a user of the car
//! would write (`study::filter_config_for`); printed per generator: the distribution (min, p1,
//! median, p99, max) of the speed scale, the track ratio, the gyro scale and the position
//! scale, their sigmas' medians, the drives where something was not judged, and every finding.
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use wsnav_core::Tuning;
use wsnav_core::check::Latest;
use wsnav_core::session::{FilterKind, Session, SessionOptions, Step};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Scenario, SimConfig, simulate};

struct Row {
    label: String,
    latest: Latest,
    findings: Vec<String>,
}

fn run(label: String, mut sim: SimConfig, duration_s: Option<f64>) -> Result<Row, String> {
    if let Some(d) = duration_s {
        if sim.route.is_some() {
            sim.stretch(d);
        } else {
            sim.duration_s = d;
        }
    }
    let drive = simulate(sim).map_err(|e| e.to_string())?;
    let config = filter_config_for(&drive.config, Tuning::default());
    let mut session =
        Session::new(FilterKind::Fused, config, SessionOptions::default()).map_err(|e| e.to_string())?;
    let mut step = Step::default();
    for m in &drive.measurements {
        session.push_into(m, &mut step);
    }
    let summary = session.summary();
    if std::env::var("BLOCKS").is_ok_and(|b| b == label) {
        for b in session.config_check().blocks_gathered() {
            println!("{:.3} {:.3} {:.4} {:.4} {:.4} {:.3}", b[0], b[1], b[2], b[3], b[4], b[5]);
        }
    }
    Ok(Row {
        label,
        latest: summary.check,
        findings: summary.findings.iter().map(|f| format!("{f:?}")).collect(),
    })
}

fn quantiles(mut v: Vec<f64>) -> String {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return "none".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "n {} min {:.4} p1 {:.4} p50 {:.4} p99 {:.4} max {:.4}",
        v.len(),
        v[0],
        q(0.01),
        q(0.5),
        q(0.99),
        v[v.len() - 1]
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let verbose = args.iter().any(|a| a == "-v");
    let nums: Vec<&String> = args.iter().filter(|a| !a.starts_with('-')).collect();
    let first: u64 = nums.first().and_then(|a| a.parse().ok()).unwrap_or(0);
    let count: u64 = nums.get(1).and_then(|a| a.parse().ok()).unwrap_or(20);
    let duration: Option<f64> = nums.get(2).and_then(|a| a.parse().ok());
    let mut jobs: Vec<(String, SimConfig)> = Vec::new();
    for seed in first..first + count {
        jobs.push((format!("random {seed}"), SimConfig::random(seed)));
        jobs.push((format!("random_wide {seed}"), SimConfig::random_wide(seed)));
    }
    if first == 0 {
        for s in Scenario::ALL {
            if s != Scenario::Random {
                jobs.push((format!("{} 1", s.name()), SimConfig::new(s, 1)));
            }
        }
    }
    let next = AtomicU64::new(0);
    let rows = Mutex::new(Vec::new());
    let threads = std::thread::available_parallelism().map_or(2, std::num::NonZero::get).min(2);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed) as usize;
                    let Some((label, sim)) = jobs.get(i).cloned() else { break };
                    match run(label.clone(), sim, duration) {
                        Ok(r) => rows.lock().unwrap().push(r),
                        Err(e) => eprintln!("{label}: {e}"),
                    }
                }
            });
        }
    });
    let mut rows = rows.into_inner().unwrap();
    rows.sort_by(|a, b| a.label.cmp(&b.label));
    let pick =
        |f: &dyn Fn(&Latest) -> Option<f64>| rows.iter().map(|r| f(&r.latest).unwrap_or(f64::NAN)).collect();
    println!("drives: {}", rows.len());
    println!("speed scale:     {}", quantiles(pick(&|l| l.speed_scale.map(|s| s.0))));
    println!("  sigma:         {}", quantiles(pick(&|l| l.speed_scale.map(|s| s.1))));
    println!("track ratio:     {}", quantiles(pick(&|l| l.track_ratio.map(|s| s.0))));
    println!("  sigma:         {}", quantiles(pick(&|l| l.track_ratio.map(|s| s.1))));
    println!("  |dev|/sigma:   {}", quantiles(pick(&|l| l.track_ratio.map(|s| (s.0 - 1.0).abs() / s.1))));
    println!("differential:    {}", quantiles(pick(&|l| l.differential.map(|s| s.0))));
    println!("  sigma:         {}", quantiles(pick(&|l| l.differential.map(|s| s.1))));
    println!("gyro scale:      {}", quantiles(pick(&|l| l.gyro_scale.map(|s| s.0))));
    println!("  sigma:         {}", quantiles(pick(&|l| l.gyro_scale.map(|s| s.1))));
    println!("position scale:  {}", quantiles(pick(&|l| l.position_scale)));
    for (i, name) in ["wheel yaw", "gyro"].iter().enumerate() {
        println!(
            "{name} fit r2:{}{}",
            " ".repeat(9 - name.len()),
            quantiles(pick(&|l| l.fit_quality[i].map(|q| q.0)))
        );
        println!("  course spread: {}", quantiles(pick(&|l| l.fit_quality[i].map(|q| q.1))));
    }
    let mut alarms = 0;
    for r in &rows {
        if verbose {
            println!("{}: {:?}", r.label, r.latest);
        }
        for f in &r.findings {
            alarms += 1;
            println!("FINDING {}: {f}", r.label);
        }
    }
    println!("findings: {alarms}");
}
