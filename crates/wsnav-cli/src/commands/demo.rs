//! `wsnav-cli demo`: the built-in default. The garage drive under the paper's protocol
//! (calibration with GNSS, then the drive without GNSS until 5 s before the end), all four
//! filters, the paper's table beside the paper's numbers, and the calibration.

use std::path::PathBuf;

use wsnav_cli::report::{
    Calibration, FilterReport, Report, paper_numbers, white_noise_label, white_noise_sigma,
};
use wsnav_core::Tuning;
use wsnav_core::geo::EnuFrame;
use wsnav_core::measurement::Measurement;
use wsnav_core::session::FilterKind;
use wsnav_sim::simulate;
use wsnav_sim::study::{filter_config_for, outage_for, paper_protocol, run_study};

use super::simulate::scenario;
use super::{Context, UsageError};

/// Arguments of `demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Seed of the simulated drive.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Scenario (garage, wide-lot, commercial have paper numbers).
    #[arg(long, default_value = "garage")]
    pub scenario: String,
    /// Length of the drive without GNSS after the 150 s calibration (s); default: the
    /// scenario's (a quicker look, not the paper's protocol).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Write the report into this directory: index.html (the verdict, the table and every plot
    /// on one page, for a browser), table.md, table.json and one SVG per plot.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Run the demo.
pub fn run(_ctx: Context, args: &Args) -> anyhow::Result<()> {
    let scenario = scenario(&args.scenario)?;
    let (mut sim, (start_s, end_s)) = paper_protocol(scenario, args.seed);
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > -end_s) {
            return Err(UsageError(format!("--duration {d}: must be more than {} s", -end_s)).into());
        }
        sim.duration_s = start_s + d;
    }
    let config = filter_config_for(&sim, Tuning::default());
    let drive = simulate(sim.clone())?;
    let outage = outage_for(&drive, start_s, end_s)?;
    let results = run_study(&drive, &FilterKind::ALL, &config, Some(outage), 100_000_000)?;
    let frame = EnuFrame::new(sim.origin);
    let collect = args.report.is_some();
    let mut report = Report {
        title: format!("{} (seed {})", scenario.name(), args.seed),
        reference: "truth".to_owned(),
        outage_ns: Some((outage.start_ns, outage.end_ns)),
        t0_ns: drive.measurements.first().map(|m| m.stamp_ns),
        truth_calibration: Some(Calibration {
            radius_left_m: sim.vehicle.radius_left_m,
            radius_right_m: sim.vehicle.radius_right_m,
            gyro_scale: Some(sim.gyro.scale),
            gyro_bias_radps: Some(sim.gyro.bias_radps),
        }),
        lead: vec![
            format!(
                "the simulated {} drive (seed {}), {:.0} s, {:.0} m; the paper's protocol: calibrated with GNSS for {start_s:.0} s, then GNSS removed in software until {:.0} s before the end",
                scenario.name(),
                args.seed,
                drive.duration_s(),
                drive.distance_m(),
                -end_s
            ),
            "every filter, scored against the simulator's ground truth".to_owned(),
        ],
        ..Report::default()
    };
    for r in results {
        report.gyro_noise = report.gyro_noise.or(r.summary.gyro_noise);
        if report.outage_summary.is_none() {
            report.outage_summary = r.metrics.map(|m| (m.duration_s, m.path_length_m));
        }
        report.filters.push(FilterReport {
            metrics: r.metrics,
            accuracy: r.summary.accuracy,
            paper: paper_numbers(scenario.name(), r.kind),
            calibration_at_outage: r.pre_outage_estimate.as_ref().map(Calibration::of),
            calibration_final: r.final_estimate.as_ref().map(Calibration::of),
            estimates: if collect { r.estimates } else { Vec::new() },
            errors: if collect { r.errors } else { Vec::new() },
            ..FilterReport::new(r.kind)
        });
    }
    print!("{}", report.table_text());
    println!();
    print!("{}", report.calibration_text());
    if let Some(dir) = &args.report {
        for m in &drive.measurements {
            if let Measurement::GnssFix(f) = m.value {
                let p = frame.enu_from_geodetic(&f.position);
                report.gnss_track.push((p.x, p.y));
            }
        }
        let mut last_ns = i64::MIN;
        for t in &drive.truth {
            if t.stamp_ns - last_ns >= 500_000_000 {
                report.truth_radii.push((t.stamp_ns, t.radius_left_m, t.radius_right_m));
                last_ns = t.stamp_ns;
            }
        }
        report.truth_track = drive
            .truth
            .iter()
            .step_by(((sim.truth_rate_hz / 10.0) as usize).max(1))
            .map(|t| (t.east_m, t.north_m))
            .collect();
        let mean_radps = drive.distance_m() / drive.duration_s() / config.vehicle.wheel_radius_m;
        report.white_noise_sigma = white_noise_sigma(
            config.tuning.wheel_tick_rad,
            sim.wheel_rate_hz,
            mean_radps,
            config.vehicle.wheel_radius_m,
            config.vehicle.track_m,
            outage.duration_s(),
            40,
        );
        report.white_noise_label = white_noise_label(sim.ticks_per_rev, sim.wheel_rate_hz);
        let files = wsnav_cli::plot::write_report(&report, dir)?;
        eprintln!(
            "report: {} files in {} (open {} in a browser)",
            files.len(),
            dir.display(),
            dir.join("index.html").display()
        );
    }
    Ok(())
}
