//! `wsnav-cli simulate`: a simulated drive streamed into a ROS 2 MCAP log and a truth CSV.

use std::path::PathBuf;

use anyhow::Context as _;
use wsnav_core::geo::EnuFrame;
use wsnav_io::Ros2LogWriter;
use wsnav_io::truth::{TruthCsv, TruthRow};
use wsnav_run::simulate::SimOptions;
use wsnav_sim::{Scenario, SimEvent, Simulator};

use super::{Context, UsageError, progress_bar};

/// Arguments of `simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario: garage, garage-braking, wide-lot, commercial, spare-tyre, ticks-2000,
    /// antenna-cg, gyro-miscalibrated.
    #[arg(long)]
    pub scenario: String,
    /// Seed of every random process.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Drive length (s); default: the scenario's.
    #[arg(long)]
    pub duration: Option<f64>,
    /// The ROS 2 MCAP log to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the ground truth (rear-axle centre) as CSV.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Wheel encoder sample rate (Hz, 50..=1000).
    #[arg(long)]
    pub wheel_rate: Option<f64>,
    /// Encoder ticks per wheel revolution (>= 10).
    #[arg(long)]
    pub ticks: Option<u32>,
    /// GNSS fix and velocity rate (Hz, 1..=20).
    #[arg(long)]
    pub gnss_rate: Option<f64>,
    /// A slow puncture: the radius of WHEEL (left, right or both) falls by DROP_MM over
    /// DURATION_S from START_S on, e.g. left:300:60:0.5.
    #[arg(long, value_name = "WHEEL:START_S:DURATION_S:DROP_MM")]
    pub puncture: Option<String>,
    /// A tyre change at the first standstill from AT_S on: the radius of WHEEL steps by STEP_MM,
    /// e.g. right:750:0.8 (the paper's loops never stop: use stop-and-go).
    #[arg(long, value_name = "WHEEL:AT_S:STEP_MM", allow_hyphen_values = true)]
    pub tyre_change: Option<String>,
    /// True rear-left effective radius (m, 0.1..=1); default: the scenario's.
    #[arg(long, value_name = "M")]
    pub radius_left: Option<f64>,
    /// True rear-right effective radius (m, 0.1..=1); default: the scenario's.
    #[arg(long, value_name = "M")]
    pub radius_right: Option<f64>,
    /// True gyro scale factor a (r_meas = a r + b); default: the scenario's.
    #[arg(long, value_name = "A")]
    pub gyro_scale: Option<f64>,
    /// True initial gyro bias b (rad/s); default: the scenario's.
    #[arg(long, value_name = "RADPS", allow_hyphen_values = true)]
    pub gyro_bias: Option<f64>,
    /// Stamp of the first sample, seconds since the Unix epoch (default 1700000000).
    #[arg(long, value_name = "S")]
    pub start: Option<f64>,
    /// Write the vehicle's id into the log's metadata (record `vehicle`, key `id`), where
    /// `run --calibration-dir` finds it.
    #[arg(long, value_name = "ID")]
    pub vehicle_id: Option<String>,
}

/// The scenario by name, or a usage error listing the names.
pub fn scenario(name: &str) -> anyhow::Result<Scenario> {
    Ok(wsnav_run::simulate::scenario(name)?)
}

/// Write the log (and truth).
pub fn run(ctx: Context, args: &Args) -> anyhow::Result<()> {
    let options = SimOptions {
        scenario: args.scenario.clone(),
        seed: args.seed,
        duration_s: args.duration,
        wheel_rate_hz: args.wheel_rate,
        ticks_per_rev: args.ticks,
        gnss_rate_hz: args.gnss_rate,
        puncture: args.puncture.clone(),
        tyre_change: args.tyre_change.clone(),
        radius_left_m: args.radius_left,
        radius_right_m: args.radius_right,
        gyro_scale: args.gyro_scale,
        gyro_bias_radps: args.gyro_bias,
        start_s: args.start,
        vehicle_id: args.vehicle_id.clone(),
    };
    let config = options.config()?;
    for w in SimOptions::warnings(&config) {
        eprintln!("warning: simulate {}: {w}", args.scenario);
    }
    let frame = EnuFrame::new(config.origin);
    let expected =
        (config.duration_s * (config.wheel_rate_hz + config.gyro_rate_hz + 2.0 * config.gnss_rate_hz)) as u64;
    let sim =
        Simulator::new(config.clone()).map_err(|e| UsageError(format!("simulate {}: {e}", args.scenario)))?;
    // Outputs that never destroy data: checked against each other, staged, renamed into place.
    let mut plan = wsnav_run::output::OutputPlan::new();
    plan.output("--out", &args.out);
    if let Some(t) = &args.truth {
        plan.output("--truth", t);
    }
    plan.check()?;
    let staged_log = wsnav_run::output::Staged::create(&args.out)?;
    let mut log = Ros2LogWriter::new(&args.out, staged_log.file()?)?;
    if let Some(id) = &args.vehicle_id {
        log.write_metadata("vehicle", &std::collections::BTreeMap::from([("id".to_owned(), id.clone())]))?;
    }
    let staged_truth = args.truth.as_ref().map(|p| wsnav_run::output::Staged::create(p)).transpose()?;
    let mut truth = match (&args.truth, &staged_truth) {
        (Some(p), Some(s)) => Some(TruthCsv::new(p, s.file()?, config.origin)?),
        _ => None,
    };
    let mut bar = progress_bar(ctx);
    bar.start(expected);
    let (mut messages, mut truth_rows) = (0u64, 0u64);
    for event in sim {
        match event {
            SimEvent::Measurement(m) => {
                log.write(&m)?;
                messages += 1;
                if messages % 4096 == 0 {
                    bar.update(messages);
                }
            }
            SimEvent::Truth(t) => {
                if let Some(csv) = truth.as_mut() {
                    let p = frame.geodetic_from_east_north(t.east_m, t.north_m);
                    csv.write(&TruthRow {
                        stamp_ns: t.stamp_ns,
                        lat_deg: p.lat_deg,
                        lon_deg: p.lon_deg,
                        alt_m: f64::NAN,
                        east_m: t.east_m,
                        north_m: t.north_m,
                        yaw_rad: t.yaw_rad,
                        speed_mps: t.speed_mps,
                        yaw_rate_radps: t.yaw_rate_radps,
                        distance_m: t.distance_m,
                        radius_left_m: t.radius_left_m,
                        radius_right_m: t.radius_right_m,
                    })?;
                    truth_rows += 1;
                }
            }
        }
    }
    bar.finish();
    log.finish().context("cannot finish the log")?;
    staged_log.commit()?;
    if let (Some(csv), Some(staged)) = (truth, staged_truth) {
        csv.finish()?;
        staged.commit()?;
    }
    println!(
        "{}: {} messages, {:.1} s of the {} scenario (seed {})",
        args.out.display(),
        messages,
        config.duration_s,
        config.scenario.name(),
        config.seed
    );
    if let Some(p) = &args.truth {
        println!("{}: {truth_rows} truth samples", p.display());
    }
    Ok(())
}
