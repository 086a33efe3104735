//! `wsnav-cli run LOG.mcap`: the filters over a recorded drive; CSV, Foxglove MCAP and a report.

use std::path::PathBuf;

use anyhow::Context as _;
use wsnav_cli::pipeline::{self, EstimateOut, FilterOutcome, PipelineError, RunOutcome, RunSpec};
use wsnav_cli::report::{Calibration, FilterReport, Report, white_noise_sigma};
use wsnav_core::session::FilterKind;
use wsnav_io::csv::EstimateCsv;
use wsnav_io::recording::TimeOffset;
use wsnav_io::source::Sensor;
use wsnav_io::{EstimateRecord, FoxgloveWriter};

use super::{Context, InputError, UsageError, progress_bar};

/// Arguments of `run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The ROS 2 MCAP log (or give --can and/or --nmea instead).
    pub log: Option<PathBuf>,
    /// A candump log (`candump -l`), decoded through the config's [can] DBC mapping: rear
    /// wheels, and the car's yaw rate as the gyro.
    #[arg(long, value_name = "FILE.log")]
    pub can: Option<PathBuf>,
    /// An NMEA 0183 file (GGA, RMC/VTG, GSA/GST): GNSS stamped in UTC. With --can, the candump
    /// clock is put on it (the offset estimated from the speeds unless --time-offset gives it).
    #[arg(long, value_name = "FILE.nmea")]
    pub nmea: Option<PathBuf>,
    /// GNSS time minus wheel time, in seconds (a number, or `auto`: estimated from the speeds).
    /// With --can and --nmea it overrides the estimate; on an MCAP log it moves the wheels and
    /// gyro onto the GNSS clock (e.g. GNSS stamped in GPS time, 18 s ahead).
    #[arg(long, value_name = "S|auto", allow_hyphen_values = true)]
    pub time_offset: Option<String>,
    /// wheelspeed, gyro, wheelspeed-eq, gyro-eq, both (wheelspeed and gyro) or all; default:
    /// both when the log has an IMU, else wheelspeed.
    #[arg(long)]
    pub filter: Option<String>,
    /// Vehicle, topic and tuning configuration (TOML; keys in docs/cli.md).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Remove GNSS from START to END seconds after the first sensor header stamp; a negative
    /// END counts back from the end of the log (e.g. 150:-5).
    #[arg(long, value_name = "START:END", allow_hyphen_values = true)]
    pub gnss_outage: Option<String>,
    /// Write estimates as CSV (ENU origin on the leading `#` line).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write estimates as MCAP for Foxglove (LocationFix, PoseInFrame, wsnav estimate).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the table (Markdown, JSON) and SVG plots into this directory.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Ground truth CSV (as `simulate --truth` writes it): the outage reference instead of GNSS.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Estimates per second in the outputs (default: config [output] rate_hz, else 10).
    #[arg(long, value_name = "HZ")]
    pub output_rate: Option<f64>,
}

/// Parse `--filter`.
pub fn parse_filter(name: &str) -> anyhow::Result<Vec<FilterKind>> {
    Ok(match name {
        "both" => vec![FilterKind::Wheelspeed, FilterKind::Gyro],
        "all" => FilterKind::ALL.to_vec(),
        _ => vec![FilterKind::from_name(name).ok_or_else(|| {
            UsageError(format!(
                "unknown filter '{name}'; one of: wheelspeed, gyro, wheelspeed-eq, gyro-eq, both, all"
            ))
        })?],
    })
}

/// Parse `--time-offset S|auto`.
pub fn parse_time_offset(text: &str) -> anyhow::Result<TimeOffset> {
    if text.trim() == "auto" {
        return Ok(TimeOffset::Auto);
    }
    match text.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s.abs() < 1e10 => Ok(TimeOffset::Fixed((s * 1e9).round() as i64)),
        _ => Err(UsageError(format!("--time-offset '{text}': expected seconds (e.g. -18.0) or auto")).into()),
    }
}

/// Parse `--gnss-outage START:END`.
pub fn parse_outage(text: &str) -> anyhow::Result<(f64, f64)> {
    let bad = || UsageError(format!("--gnss-outage '{text}': expected START:END in seconds, e.g. 150:-5"));
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let start: f64 = a.trim().parse().map_err(|_| bad())?;
    let end: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(start.is_finite() && end.is_finite()) || start < 0.0 {
        return Err(bad().into());
    }
    Ok((start, end))
}

fn record(o: &EstimateOut) -> EstimateRecord {
    let (e, p) = (&o.output.estimate, &o.output.position);
    EstimateRecord {
        stamp_ns: e.stamp_ns,
        lat_deg: p.lat_deg,
        lon_deg: p.lon_deg,
        alt_m: p.alt_m,
        east_m: e.east_m,
        north_m: e.north_m,
        yaw_rad: e.yaw_rad,
        speed_mps: e.speed_mps,
        yaw_rate_radps: e.yaw_rate_radps,
        state: o.output.state.state().to_vec(),
        state_names: e.state_names.iter().map(|s| (*s).to_owned()).collect(),
        covariance_diagonal: o.output.state.variances().to_vec(),
        gnss_used: e.gnss_used,
        nis: o.output.nis,
        sigma_east_m: e.sigma_east_north_m[0],
        sigma_north_m: e.sigma_east_north_m[1],
    }
}

/// Run the filters and write the outputs.
pub fn run(ctx: Context, args: &Args) -> anyhow::Result<()> {
    let mut config = match &args.config {
        Some(p) => wsnav_io::config::load(p)?,
        None => wsnav_io::config::RunConfig::default(),
    };
    if let Some(hz) = args.output_rate {
        if !(hz.is_finite() && hz > 0.0) {
            return Err(UsageError(format!("--output-rate {hz}: must be a positive number of Hz")).into());
        }
        config.output_rate_hz = hz;
    }
    let outage_s = args.gnss_outage.as_deref().map(parse_outage).transpose()?;
    let time_offset = args.time_offset.as_deref().map(parse_time_offset).transpose()?;
    let text_logs = args.can.is_some() || args.nmea.is_some();
    let log = match (&args.log, text_logs) {
        (Some(_), true) => {
            return Err(UsageError("give either an MCAP log or --can/--nmea files, not both".into()).into());
        }
        (None, false) => {
            return Err(UsageError(
                "no input: give an MCAP log, or --can FILE.log and/or --nmea FILE.nmea".into(),
            )
            .into());
        }
        (Some(l), false) => l.clone(),
        (None, true) => PathBuf::new(),
    };
    if text_logs && time_offset.is_some() && !(args.can.is_some() && args.nmea.is_some()) {
        return Err(UsageError(
            "--time-offset with text logs needs both --can and --nmea (two clocks)".into(),
        )
        .into());
    }
    if args.can.is_some() && config.topics.can.is_none() {
        return Err(UsageError(
            "--can needs a [can] table in --config (dbc, rear_left, rear_right; see docs/cli.md)".into(),
        )
        .into());
    }
    let kinds = if let Some(name) = &args.filter {
        parse_filter(name)?
    } else if text_logs {
        if args.can.is_some() && config.topics.can.as_ref().is_some_and(|c| c.yaw_rate.is_some()) {
            vec![FilterKind::Wheelspeed, FilterKind::Gyro]
        } else {
            vec![FilterKind::Wheelspeed]
        }
    } else {
        let source = wsnav_io::source::open(&log, &config.topics)?;
        if source.info().channel_of(Sensor::Imu).is_some() {
            vec![FilterKind::Wheelspeed, FilterKind::Gyro]
        } else {
            vec![FilterKind::Wheelspeed]
        }
    };
    let spec = RunSpec {
        outage_s,
        truth: args.truth.clone(),
        collect_series: args.report.is_some(),
        can: args.can.clone(),
        nmea: args.nmea.clone(),
        time_offset,
        ..RunSpec::mcap(log, kinds.clone(), config.clone())
    };
    let mut csv = match &args.csv {
        Some(p) => Some(EstimateCsv::create(p, &kinds)?),
        None => None,
    };
    let mut fox = match &args.out {
        Some(p) => Some(FoxgloveWriter::create(p)?),
        None => None,
    };
    let mut csv_origin: Option<(FilterKind, wsnav_core::geo::Geodetic)> = None;
    let mut origins_differ = false;
    let mut sink = |o: &EstimateOut| -> Result<(), wsnav_io::Error> {
        let origin_here = o.output.origin;
        match csv_origin {
            None => csv_origin = Some((o.kind, origin_here)),
            Some((kind, origin)) if !origins_differ && kind != o.kind && origin != origin_here => {
                eprintln!(
                    "warning: {} and {} have different ENU origins; the CSV's east/north columns of {} are in its own frame",
                    kind.name(),
                    o.kind.name(),
                    o.kind.name()
                );
                origins_differ = true;
            }
            Some(_) => {}
        }
        if let Some(c) = csv.as_mut() {
            c.write(o.kind, &o.output.estimate, &o.output.position, origin_here, o.output.state.variances())?;
        }
        if let Some(f) = fox.as_mut() {
            f.write(o.kind.name(), &record(o))?;
        }
        Ok(())
    };
    let mut progress = |total: u64| progress_bar(ctx, total);
    let result = pipeline::run(&spec, &mut progress, &mut sink);
    // Whatever was computed is written, even when the run failed part-way.
    let closed: anyhow::Result<()> = (|| {
        if let Some(c) = csv.take() {
            c.finish()?;
        }
        if let Some(f) = fox.take() {
            f.finish()?;
        }
        Ok(())
    })();
    let outcome = match result {
        Ok(o) => o,
        Err(PipelineError::Source(e)) => return Err(e.into()),
        Err(PipelineError::Truth(e)) => {
            return Err(InputError(anyhow::Error::new(e).context("--truth")).into());
        }
        Err(PipelineError::Config(what)) => return Err(UsageError(what).into()),
        Err(e) => return Err(e.into()),
    };
    closed?;
    let input = spec.input_name();
    print_summary(&outcome, std::path::Path::new(&input));
    super::clock::print_clock(&outcome, &input);
    let report = build_report(&outcome, &spec, args);
    if !report.filters.iter().all(|f| f.metrics.is_none()) {
        println!();
        print!("{}", report.table_text());
    }
    if let Some(dir) = &args.report {
        let files = report
            .write_dir(dir)
            .with_context(|| format!("cannot write the report into {}", dir.display()))?;
        eprintln!("report: {} files in {}", files.len(), dir.display());
    }
    if let Some(e) = outcome.fatal {
        let what = if args.csv.is_some() || args.out.is_some() {
            "; the outputs hold what was read before"
        } else {
            ""
        };
        return Err(InputError(anyhow::Error::new(e).context(format!("reading stopped early{what}"))).into());
    }
    Ok(())
}

fn print_summary(o: &RunOutcome, log: &std::path::Path) {
    let read: Vec<String> = o.read.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!("log: {} ({})", log.display(), read.join(", "));
    if let Some((a, b)) = o.span_ns {
        println!("duration: {:.1} s of sensor data", (b - a) as f64 * 1e-9);
    }
    if let Some(f) = o.filters.first() {
        println!("distance: {:.0} m ({} estimate)", f.summary.distance_m, f.summary.kind.name());
    }
    if let Some(outage) = o.outage {
        let t0 = o.span_ns.map_or(0, |s| s.0);
        println!(
            "GNSS outage: {:.1} .. {:.1} s from the first stamp ({:.1} s)",
            (outage.start_ns - t0) as f64 * 1e-9,
            (outage.end_ns - t0) as f64 * 1e-9,
            outage.duration_s()
        );
    }
    if o.skipped.is_empty() {
        println!("skipped messages: none");
    } else {
        println!("skipped messages:");
        for ((topic, reason), n) in &o.skipped {
            println!("  {topic}: {n} ({reason})");
        }
        let total: u64 = o.skipped.values().sum();
        eprintln!(
            "warning: {}: {total} messages skipped; first: {}",
            log.display(),
            o.skip_warnings.join("; ")
        );
    }
    for f in &o.filters {
        print_filter(f);
    }
}

fn print_filter(f: &FilterOutcome) {
    let (s, x) = (&f.summary, &f.summary.fixes);
    println!(
        "{}: GNSS fixes used {}, gated {}, withheld (outage) {}, ignored {}, refused {}; velocities used {}, gated {}; reacquisitions {}",
        s.kind.name(),
        x.used,
        x.gated,
        x.withheld,
        x.ignored,
        x.refused,
        s.stats.velocities_used,
        s.stats.velocities_gated,
        s.stats.reacquisitions
    );
    match &s.last {
        Some(e) => {
            print!("  final: radius left {:.4} m, right {:.4} m", e.radius_left_m, e.radius_right_m);
            if let (Some(a), Some(b)) = (e.gyro_scale, e.gyro_bias_radps) {
                print!(", gyro scale {a:.4}, bias {b:.5} rad/s");
            }
            println!();
        }
        None => println!("  never initialised (no GNSS fix and course)"),
    }
    if let Some(t) = &f.truth_last
        && t.radius_left_m.is_finite()
    {
        println!("  truth: radius left {:.4} m, right {:.4} m", t.radius_left_m, t.radius_right_m);
    }
    let refused = s.refused_total();
    if refused > 0 {
        eprintln!(
            "warning: {}: {refused} measurements refused; first: {}",
            s.kind.name(),
            f.warnings.join("; ")
        );
    }
}

fn build_report(o: &RunOutcome, spec: &RunSpec, args: &Args) -> Report {
    let input = args.log.as_ref().or(args.can.as_ref()).or(args.nmea.as_ref()).cloned().unwrap_or_default();
    let title =
        input.file_name().map_or_else(|| input.display().to_string(), |n| n.to_string_lossy().into_owned());
    let mut report = Report {
        title,
        reference: if spec.truth.is_some() { "truth" } else { "GNSS" }.to_owned(),
        outage_ns: o.outage.map(|w| (w.start_ns, w.end_ns)),
        ..Report::default()
    };
    for f in &o.filters {
        let s = &f.summary;
        if report.outage_summary.is_none() {
            report.outage_summary = s.metrics.map(|m| (m.duration_s, m.path_length_m));
        }
        if report.truth_calibration.is_none() {
            report.truth_calibration =
                f.truth_last.filter(|t| t.radius_left_m.is_finite()).map(|t| Calibration {
                    radius_left_m: t.radius_left_m,
                    radius_right_m: t.radius_right_m,
                    gyro_scale: None,
                    gyro_bias_radps: None,
                });
        }
        report.filters.push(FilterReport {
            kind: s.kind,
            metrics: s.metrics,
            paper: None,
            calibration_at_outage: s.pre_outage.as_ref().map(Calibration::of),
            calibration_final: s.last.as_ref().map(Calibration::of),
            estimates: f.estimates.clone(),
            errors: f.errors.clone(),
        });
    }
    if let Some(f) = o.filters.first() {
        report.gnss_track.clone_from(&f.gnss_track);
        report.truth_track.clone_from(&f.truth_track);
        let rate = o.info.channel_of(Sensor::Wheels).and_then(wsnav_io::source::ChannelInfo::rate_hz);
        if let (Some(outage), Some(rate), Some((a, b))) = (o.outage, rate, o.span_ns) {
            let duration_s = (b - a) as f64 * 1e-9;
            let mean_radps = f.summary.distance_m / duration_s / spec.config.filter.vehicle.wheel_radius_m;
            report.white_noise_sigma = white_noise_sigma(
                spec.config.filter.tuning.wheel_tick_rad,
                rate,
                mean_radps,
                spec.config.filter.vehicle.wheel_radius_m,
                spec.config.filter.vehicle.track_m,
                outage.duration_s(),
                40,
            );
            let ticks = (core::f64::consts::TAU / spec.config.filter.tuning.wheel_tick_rad).round() as u32;
            report.white_noise_label = super::demo::white_noise_label(ticks, rate);
        }
    }
    report
}
