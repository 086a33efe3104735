//! `wsnav-cli simulate`: a simulated drive streamed into a ROS 2 MCAP log and a truth CSV.

use std::path::PathBuf;

use anyhow::Context as _;
use wsnav_core::geo::EnuFrame;
use wsnav_io::Ros2LogWriter;
use wsnav_io::truth::{TruthCsv, TruthRow};
use wsnav_sim::{Puncture, RearWheel, Scenario, SimConfig, SimEvent, Simulator, TyreChange};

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

/// `WHEEL:numbers...` of `--puncture` / `--tyre-change`.
fn wheel_and_numbers(option: &str, text: &str, count: usize) -> anyhow::Result<(RearWheel, Vec<f64>)> {
    let bad = || {
        UsageError(format!(
            "--{option} '{text}': expected left|right|both followed by {count} numbers, ':'-separated"
        ))
    };
    let mut parts = text.split(':');
    let wheel = match parts.next().map(str::trim) {
        Some("left") => RearWheel::Left,
        Some("right") => RearWheel::Right,
        Some("both") => RearWheel::Both,
        _ => return Err(bad().into()),
    };
    let numbers: Vec<f64> =
        parts.map(|p| p.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    if numbers.len() != count || !numbers.iter().all(|v| v.is_finite()) {
        return Err(bad().into());
    }
    Ok((wheel, numbers))
}

/// The scenario by name, or a usage error listing the names.
pub fn scenario(name: &str) -> anyhow::Result<Scenario> {
    Scenario::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Scenario::ALL.iter().map(Scenario::name).collect();
        UsageError(format!("unknown scenario '{name}'; one of: {}", names.join(", "))).into()
    })
}

/// Write the log (and truth).
pub fn run(ctx: Context, args: &Args) -> anyhow::Result<()> {
    let mut config = SimConfig::new(scenario(&args.scenario)?, args.seed);
    if let Some(d) = args.duration {
        config.duration_s = d;
    }
    if let Some(r) = args.wheel_rate {
        config.wheel_rate_hz = r;
    }
    if let Some(t) = args.ticks {
        config.ticks_per_rev = t;
    }
    if let Some(r) = args.gnss_rate {
        config.gnss_rate_hz = r;
    }
    if let Some(text) = &args.puncture {
        let (wheel, v) = wheel_and_numbers("puncture", text, 3)?;
        config.tyres.puncture =
            Some(Puncture { wheel, start_s: v[0], duration_s: v[1], drop_m: v[2] * 1e-3 });
    }
    if let Some(text) = &args.tyre_change {
        let (wheel, v) = wheel_and_numbers("tyre-change", text, 2)?;
        config.tyres.change = Some(TyreChange { wheel, at_s: v[0], step_m: v[1] * 1e-3 });
    }
    if let Some(r) = args.radius_left {
        config.vehicle.radius_left_m = r;
    }
    if let Some(r) = args.radius_right {
        config.vehicle.radius_right_m = r;
    }
    if let Some(a) = args.gyro_scale {
        config.gyro.scale = a;
    }
    if let Some(b) = args.gyro_bias {
        config.gyro.bias_radps = b;
    }
    if let Some(s) = args.start {
        if !(s.is_finite() && (0.0..4e9).contains(&s)) {
            return Err(UsageError(format!("--start {s}: seconds since the Unix epoch, 0..4e9")).into());
        }
        config.start_ns = (s * 1e9).round() as i64;
    }
    let frame = EnuFrame::new(config.origin);
    let expected =
        (config.duration_s * (config.wheel_rate_hz + config.gyro_rate_hz + 2.0 * config.gnss_rate_hz)) as u64;
    let sim =
        Simulator::new(config.clone()).map_err(|e| UsageError(format!("simulate {}: {e}", args.scenario)))?;
    let mut log = Ros2LogWriter::create(&args.out)?;
    if let Some(id) = &args.vehicle_id {
        wsnav_core::VehicleId::new(id).map_err(|e| UsageError(format!("--vehicle-id '{id}': {e}")))?;
        log.write_metadata("vehicle", &std::collections::BTreeMap::from([("id".to_owned(), id.clone())]))?;
    }
    let mut truth = match &args.truth {
        Some(p) => {
            let file = std::fs::File::create(p).map_err(|source| wsnav_io::Error::Io {
                file: p.clone(),
                action: "create",
                source,
            })?;
            Some(TruthCsv::new(p, file, config.origin)?)
        }
        None => None,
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
    if let Some(csv) = truth {
        csv.finish()?;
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
