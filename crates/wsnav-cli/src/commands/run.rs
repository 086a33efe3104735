//! `wsnav-cli run LOG.mcap`: the filters over a recorded drive; CSV, Foxglove MCAP and a report.

use std::path::PathBuf;

use anyhow::Context as _;
use wsnav_cli::pipeline::{self, EstimateOut, FilterOutcome, PipelineError, Refused, RunOutcome, RunSpec};
use wsnav_cli::report::{Calibration, FilterReport, Report, white_noise_sigma};
use wsnav_core::session::{FilterKind, MEASUREMENT_KINDS};
use wsnav_io::csv::{EstimateCsv, Row};
use wsnav_io::foxglove::LogLevel;
use wsnav_io::recording::TimeOffset;
use wsnav_io::source::Sensor;
use wsnav_io::{EstimateRecord, FoxgloveWriter};

use super::{Context, InputError, UsageError, progress_bar};

/// Arguments of `run`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The ROS 2 MCAP log (or give --can and/or --nmea instead); a directory, or more logs
    /// after it, run a fleet (needs --out-dir). A `<stem>.toml` beside a log is its config
    /// and overrides --config.
    pub log: Option<PathBuf>,
    #[command(flatten)]
    pub fleet: super::fleet::FleetArgs,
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
    /// Start from this calibration (JSON, as --calibration-out writes it); with more than one
    /// filter, FILE.<filter>.json for each (FILE.wheelspeed.json, FILE.gyro.json).
    #[arg(long, value_name = "FILE.json")]
    pub calibration_in: Option<PathBuf>,
    /// Write each filter's calibration at the end of the log (JSON); with more than one filter,
    /// FILE.<filter>.json for each.
    #[arg(long, value_name = "FILE.json")]
    pub calibration_out: Option<PathBuf>,
    /// Smooth the whole log (fixed-interval RTS): the CSV, MCAP and report carry the smoothed
    /// estimates, the forward ones beside them (CSV `fwd_` columns, MCAP
    /// /wsnav/<filter>/forward/...); the calibration out is the smoothed drive's.
    #[arg(long)]
    pub smooth: bool,
    /// Watch the rear radii for tyre events and write them, one JSON object per line (see
    /// docs/cli.md); also in the summary, the report and the MCAP (/wsnav/events).
    #[arg(long, value_name = "FILE.jsonl")]
    pub events: Option<PathBuf>,
}

/// The calibration file of `kind` for `--calibration-in/--calibration-out FILE`: FILE itself
/// for one filter, else FILE.<filter>.json (FILE's `.json` replaced).
pub fn calibration_path(file: &std::path::Path, kind: FilterKind, kinds: &[FilterKind]) -> PathBuf {
    if kinds.len() == 1 {
        return file.to_path_buf();
    }
    let stem = if file.extension().is_some_and(|e| e == "json") {
        file.with_extension("")
    } else {
        file.to_path_buf()
    };
    let mut name = stem.into_os_string();
    name.push(format!(".{}.json", kind.name()));
    PathBuf::from(name)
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
    if a.trim().starts_with('-') {
        return Err(UsageError(format!(
            "--gnss-outage '{text}': START cannot be negative: START counts seconds from the first stamp of the \
             log; only END may count back from its end (e.g. 150:-5 ends 5 s before the end)"
        ))
        .into());
    }
    let start: f64 = a.trim().parse().map_err(|_| bad())?;
    let end: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(start.is_finite() && end.is_finite()) {
        return Err(bad().into());
    }
    Ok((start, end))
}

fn record(o: &wsnav_core::session::Output) -> EstimateRecord {
    let (e, p) = (&o.estimate, &o.position);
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
        state: o.state.state().to_vec(),
        state_names: e.state_names.iter().map(|s| (*s).to_owned()).collect(),
        covariance_diagonal: o.state.variances().to_vec(),
        gnss_used: e.gnss_used,
        nis: o.nis,
        sigma_east_m: e.sigma_east_north_m[0],
        sigma_north_m: e.sigma_east_north_m[1],
    }
}

/// What the fleet (`run LOG... --out-dir OUT`) hands one log's run besides its arguments.
#[derive(Debug, Default)]
pub struct Preset {
    /// The log's configuration, already loaded (and its vehicle id set).
    pub config: Option<wsnav_io::config::RunConfig>,
    /// The vehicle's calibrations by filter (a warm start from its previous drive); filters
    /// without one start cold. Overrides --calibration-in.
    pub warm_start: Option<Vec<(FilterKind, wsnav_core::Calibration)>>,
}

/// One log run: its outcome, what ran, and the filters.
#[derive(Debug)]
pub struct Executed {
    /// What the pipeline gave.
    pub outcome: RunOutcome,
    /// What ran.
    pub spec: RunSpec,
    /// The filters, in output order.
    pub kinds: Vec<FilterKind>,
}

/// Run the filters and write the outputs.
pub fn run(ctx: Context, args: &Args) -> anyhow::Result<()> {
    if super::fleet::is_fleet(args) {
        return super::fleet::run(ctx, args);
    }
    super::fleet::refuse_fleet_options(args)?;
    let done = execute(ctx, args, Preset::default())?;
    finish(done, args)
}

/// Run one log's filters and write its estimates (CSV, MCAP); the summary, report and
/// calibrations are [`finish`]'s (or the fleet's).
pub fn execute(ctx: Context, args: &Args, preset: Preset) -> anyhow::Result<Executed> {
    let mut config = match preset.config {
        Some(c) => c,
        None => match super::fleet::config_path(args.log.as_deref(), args.config.as_deref()) {
            Some(p) => {
                if args.config.as_deref() != Some(p.as_path()) {
                    let instead = if args.config.is_some() { ", instead of --config" } else { "" };
                    eprintln!("config: {} (beside the log{instead})", p.display());
                }
                wsnav_io::config::load(&p)?
            }
            None => wsnav_io::config::RunConfig::default(),
        },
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
    let warm_from_fleet = preset.warm_start.is_some();
    let warm_start = match (preset.warm_start, &args.calibration_in) {
        (Some(cals), _) => {
            kinds.iter().map(|k| cals.iter().find(|(kind, _)| kind == k).map(|(_, c)| *c)).collect()
        }
        (None, Some(file)) => kinds
            .iter()
            .map(|&k| {
                let path = calibration_path(file, k, &kinds);
                wsnav_io::calibration::read(&path).map(Some).map_err(|e| {
                    InputError(anyhow::Error::new(e).context(format!("--calibration-in for {}", k.name())))
                })
            })
            .collect::<Result<Vec<_>, _>>()?,
        (None, None) => Vec::new(),
    };
    let spec = RunSpec {
        outage_s,
        truth: args.truth.clone(),
        collect_series: args.report.is_some(),
        warm_start,
        smooth: args.smooth,
        tyre_events: args.events.is_some(),
        can: args.can.clone(),
        nmea: args.nmea.clone(),
        time_offset,
        ..RunSpec::mcap(log, kinds.clone(), config.clone())
    };
    let mut csv = match &args.csv {
        Some(p) if args.smooth => Some(EstimateCsv::create_smoothed(p, &kinds)?),
        Some(p) => Some(EstimateCsv::create(p, &kinds)?),
        None => None,
    };
    let mut events_out = match &args.events {
        Some(p) => Some(wsnav_io::events::EventsWriter::create(p)?),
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
        let row = |out: &wsnav_core::session::Output| -> (wsnav_core::Estimate, wsnav_core::geo::Geodetic) {
            (out.estimate, out.position)
        };
        if let Some(c) = csv.as_mut() {
            let (e, p) = row(&o.output);
            let smoothed =
                Row { estimate: &e, position: &p, covariance_diagonal: o.output.state.variances() };
            match &o.forward {
                Some(fwd) => {
                    let (fe, fp) = row(fwd);
                    let forward =
                        Row { estimate: &fe, position: &fp, covariance_diagonal: fwd.state.variances() };
                    c.write_smoothed(o.kind, origin_here, &smoothed, &forward)?;
                }
                None => c.write(o.kind, &e, &p, origin_here, o.output.state.variances())?,
            }
        }
        if let Some(f) = fox.as_mut() {
            f.write(o.kind.name(), &record(&o.output))?;
            if let Some(fwd) = &o.forward {
                f.write_forward(o.kind.name(), &record(fwd))?;
            }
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
        if let Ok(o) = &result {
            for f in &o.filters {
                let name = f.summary.kind.name();
                for e in &f.events {
                    if let Some(w) = events_out.as_mut() {
                        w.write(name, e)?;
                    }
                    if let Some(fox) = fox.as_mut() {
                        let level = if e.kind == wsnav_core::tyre::TyreEventKind::RadiiNotObservable {
                            LogLevel::Info
                        } else {
                            LogLevel::Warning
                        };
                        fox.write_log(e.stamp_ns, level, name, &wsnav_io::events::event_text(name, e))?;
                    }
                }
            }
        }
        if let Some(w) = events_out.take() {
            w.finish()?;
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
        Err(e @ PipelineError::WarmStart { .. }) if warm_from_fleet => {
            let dir = args
                .fleet
                .calibration_dir
                .as_deref()
                .map_or_else(String::new, |d| format!(" {}", d.display()));
            return Err(
                UsageError(format!("the vehicle's calibration in --calibration-dir{dir}: {e}")).into()
            );
        }
        Err(e @ PipelineError::WarmStart { kind, .. }) => {
            let file = args.calibration_in.as_deref().map(|f| calibration_path(f, kind, &kinds));
            let file = file.map_or_else(String::new, |f| format!("{}: ", f.display()));
            return Err(UsageError(format!("--calibration-in {file}{e}")).into());
        }
        Err(e) => return Err(e.into()),
    };
    closed?;
    Ok(Executed { outcome, spec, kinds })
}

/// The summary on stdout, the report, the calibrations, and the exit for a log cut short.
fn finish(done: Executed, args: &Args) -> anyhow::Result<()> {
    let Executed { outcome, spec, kinds } = done;
    let input = spec.input_name();
    print_summary(&outcome, std::path::Path::new(&input), &spec);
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
    if let Some(file) = &args.calibration_out {
        write_calibrations(file, &outcome, &kinds)?;
    }
    if let Some(e) = outcome.fatal {
        if matches!(e, wsnav_io::Error::UnsupportedChannel { .. }) {
            // A channel the decoder cannot read as its sensor (a GNSS velocity frame nobody
            // named): a configuration matter, not a damaged file.
            return Err(e.into());
        }
        let what = if args.csv.is_some() || args.out.is_some() {
            "; the outputs hold what was read before"
        } else {
            ""
        };
        return Err(InputError(anyhow::Error::new(e).context(format!("reading stopped early{what}"))).into());
    }
    Ok(())
}

/// Each filter's calibration at the end of the log, one file per filter.
pub(crate) fn write_calibrations(
    file: &std::path::Path,
    outcome: &RunOutcome,
    kinds: &[FilterKind],
) -> anyhow::Result<()> {
    for f in &outcome.filters {
        let kind = f.summary.kind;
        let path = calibration_path(file, kind, kinds);
        let Some(c) = f.smoothed_calibration.as_ref().or(f.summary.calibration.as_ref()) else {
            anyhow::bail!(
                "--calibration-out {}: {} never initialised (no GNSS fix and course): no calibration to write",
                path.display(),
                kind.name()
            );
        };
        wsnav_io::calibration::write(&path, c)?;
        eprintln!("calibration: {} ({})", path.display(), kind.name());
    }
    Ok(())
}

/// Seconds from `t0_ns`.
fn secs(stamp_ns: i64, t0_ns: i64) -> f64 {
    stamp_ns.saturating_sub(t0_ns) as f64 * 1e-9
}

fn print_summary(o: &RunOutcome, log: &std::path::Path, spec: &RunSpec) {
    let read: Vec<String> = o.read.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!("log: {} ({})", log.display(), read.join(", "));
    let duration_s = o.span_ns.map(|(a, b)| (b - a) as f64 * 1e-9);
    if let Some(d) = duration_s {
        println!("duration: {d:.1} s of sensor data");
    }
    if let Some(f) = o.filters.first() {
        println!("distance: {:.0} m ({} estimate)", f.summary.distance_m, f.summary.kind.name());
        print_output_rate(o, f, duration_s, spec.config.output_rate_hz);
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
    print_diagnostics(o, log);
    // An IMU channel with no message passes the channel check: the gyro filters then ran on the
    // wheels' heading alone.
    if o.read.get(Sensor::Imu.name()).is_none_or(|&n| n == 0) {
        for f in o.filters.iter().filter(|f| f.summary.kind.uses_gyro()) {
            eprintln!(
                "warning: {}: {} read no gyro sample: its heading is the wheels' alone",
                log.display(),
                f.summary.kind.name()
            );
        }
    }
    let t0 = o.span_ns.map_or(0, |s| s.0);
    for f in &o.filters {
        print_filter(f, t0, spec);
    }
}

/// Estimates come at wheel samples: wheels slower than the output rate give fewer, and the
/// summary says so.
fn print_output_rate(o: &RunOutcome, f: &FilterOutcome, duration_s: Option<f64>, asked_hz: f64) {
    let Some(d) = duration_s.filter(|&d| d > 0.0) else { return };
    let rate = f.summary.estimates as f64 / d;
    print!("estimates: {} per filter ({rate:.2} Hz; output rate {asked_hz} Hz)", f.summary.estimates);
    let wheels = o.read.get("wheels").copied().unwrap_or(0);
    let wheel_hz = wheels.saturating_sub(1) as f64 / d;
    if rate < 0.8 * asked_hz && wheel_hz < 0.8 * asked_hz {
        print!(
            ": fewer than asked, because estimates come at wheel samples and the wheels arrive at {wheel_hz:.2} Hz"
        );
    }
    println!();
}

/// What the source repaired or refused beyond single messages.
fn print_diagnostics(o: &RunOutcome, log: &std::path::Path) {
    let d = &o.diagnostics;
    for r in &d.refused_channels {
        eprintln!(
            "warning: {}: {} ({}) is not read as {}: {}",
            log.display(),
            r.topic,
            r.schema_name,
            r.sensor.name(),
            r.why
        );
    }
    for r in &d.rebuilt_stamps {
        eprintln!(
            "warning: {}: {}: {} header stamps rebuilt from the log times (the stamps stood still for up to {:.1} s, \
             from message {}: a frozen clock)",
            log.display(),
            r.topic,
            r.count,
            r.longest_frozen_ns as f64 * 1e-9,
            r.first_index
        );
    }
    let count =
        |reason: &str| -> u64 { o.skipped.iter().filter(|((_, r), _)| r == reason).map(|(_, n)| n).sum() };
    if let Some(needed) = d.needed_reorder_window_ns {
        eprintln!(
            "warning: {}: {} messages came later in the file than the reorder window of {:.1} s of log time reaches and \
             were skipped (the outputs stay in stamp order); [input] reorder_window_s = {:.1} would place them",
            log.display(),
            count(
                wsnav_io::decode::DecodeError::Late { stamp_ns: 0, released_ns: 0, needed_window_ns: 0 }
                    .summary()
            ),
            d.reorder_window_ns as f64 * 1e-9,
            (needed as f64 * 1e-9 * 1.1).max(0.1).ceil()
        );
    }
    let stray = count(wsnav_io::decode::DecodeError::StrayStamp { stamp_ns: 0, around_ns: 0 }.summary());
    if stray > 0 {
        eprintln!(
            "warning: {}: {stray} messages with a lone stamp far from their channel's others (stamped 0, or years away) \
             were skipped; the log's time is that of the bulk of its stamps",
            log.display()
        );
    }
    let frozen = count(wsnav_io::decode::DecodeError::RepeatedStamp { stamp_ns: 0, run: 0 }.summary());
    if frozen > 0 {
        eprintln!(
            "warning: {}: {frozen} messages repeated their channel's previous stamp (a frozen clock) and the log times \
             could not rebuild them: skipped, a gap the filters bridge",
            log.display()
        );
    }
}

fn print_filter(f: &FilterOutcome, t0_ns: i64, spec: &RunSpec) {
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
    if let Some(why) = &f.smooth_error {
        eprintln!("warning: {}: smoothing failed ({why}); the forward estimates were written", s.kind.name());
    } else if spec.smooth {
        print!("  smoothed");
        if let Some((smoothed, forward)) = &f.smoothed_errors {
            let peak = |e: &[wsnav_core::metrics::PoseError]| {
                e.iter().map(|e| e.position_m).fold(f64::NAN, f64::max)
            };
            print!(
                ": peak position error inside the outage: forward {:.3} m, smoothed {:.3} m",
                peak(forward),
                peak(smoothed)
            );
        }
        println!();
    }
    if spec.tyre_events {
        let alerts =
            f.events.iter().filter(|e| e.kind != wsnav_core::tyre::TyreEventKind::RadiiNotObservable).count();
        println!("  tyre events: {} ({alerts} alerts or changes)", f.events.len());
        for e in &f.events {
            println!(
                "    {:.1} s: {}",
                secs(e.stamp_ns, t0_ns),
                wsnav_io::events::event_text(s.kind.name(), e)
            );
        }
    }
    if s.stats.speeds_without_course > 0 {
        println!(
            "  {} GNSS velocities in a body frame were used as speeds, with no course (the first course from two fixes)",
            s.stats.speeds_without_course
        );
    }
    if let Some(t) = &f.truth_last
        && t.radius_left_m.is_finite()
    {
        println!("  truth: radius left {:.4} m, right {:.4} m", t.radius_left_m, t.radius_right_m);
    }
    let name = s.kind.name();
    let first = |r: &Refused| {
        r.first.as_ref().map_or_else(String::new, |(t, at, why)| {
            format!("; first {at} at {:.3} s: {why}", secs(*t, t0_ns))
        })
    };
    if f.null_island.count > 0 {
        eprintln!(
            "warning: {name}: {} GNSS fixes at latitude 0, longitude 0 exactly refused (Null Island: a receiver's \
             default before it has a fix){}",
            f.null_island.count,
            first(&f.null_island)
        );
    }
    for (kind, r) in MEASUREMENT_KINDS.iter().zip(&f.refused) {
        if r.count > 0 {
            eprintln!("warning: {name}: {} {kind} measurements refused{}", r.count, first(r));
        }
    }
    let st = &s.stats;
    if st.wheel_wraps > 0 && !spec.config.topics.decode.angle_wraps {
        eprintln!(
            "warning: {name}: {} wheel angle wraps unwrapped (an angle jumped by whole turns where a small step was due: \
             angles published modulo 2 pi?); set [joints] angle_wraps = true if they are",
            st.wheel_wraps
        );
    }
    if st.wheel_stuck > 0 {
        eprintln!(
            "warning: {name}: a wheel sensor stuck while the other turned ({} times); its turns were rebuilt from the \
             other wheel and the yaw, speed updates held meanwhile",
            st.wheel_stuck
        );
    }
    if st.direction_changes > 0 {
        eprintln!(
            "warning: {name}: the GNSS course turned round after a standstill {} times with unsigned wheels: taken as \
             the car changing direction (yaw turned by pi)",
            st.direction_changes
        );
    }
    if st.calibration_reopened > 0 {
        eprintln!(
            "warning: {name}: the calibration it started from was reopened {} times: the GNSS contradicted it \
             (another car's, a tyre changed), so it was learnt again",
            st.calibration_reopened
        );
    }
    if st.gyro_faults > 0 {
        eprintln!(
            "warning: {name}: the gyro disagreed with the wheels and was declared faulty {} times; the wheels took over",
            st.gyro_faults
        );
    }
    if st.clock_resets > 0 {
        eprintln!(
            "warning: {name}: the wheel clock jumped back {} times; the filter restarted its clock",
            st.clock_resets
        );
    }
    if st.frame_moves > 0 {
        println!(
            "  ENU plane moved with the car {} times (beyond 2 km of its origin); the outputs stay in the first frame",
            st.frame_moves
        );
    }
}

pub(crate) fn build_report(o: &RunOutcome, spec: &RunSpec, args: &Args) -> Report {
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
        report.gyro_noise = report.gyro_noise.or(s.gyro_noise);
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
            smoothed_errors: f.smoothed_errors.as_ref().map(|e| e.0.clone()).unwrap_or_default(),
            forward_errors: f.smoothed_errors.as_ref().map(|e| e.1.clone()).unwrap_or_default(),
            events: f.events.iter().map(|e| wsnav_io::events::event_text(s.kind.name(), e)).collect(),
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
