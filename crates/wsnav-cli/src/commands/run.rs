//! `wsnav-cli run LOG.mcap`: the filters over a recorded drive; CSV, Foxglove MCAP and a report.
//!
//! A thin caller of the run engine ([`wsnav_run`]): the arguments become a [`RunSpec`], the
//! engine runs it and writes the outputs, and this prints the [`RunReport`] (the summary on
//! stdout, the warnings on stderr) and writes the report directory.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use wsnav_cli::report::{Calibration, FilterReport, Report, white_noise_sigma};
use wsnav_io::source::Sensor;
use wsnav_run::spec::{ConfigSource, FilterChoice, OutageSpec, WarmStart, parse_time_offset, resolve_config};
use wsnav_run::{Input, RunReport, RunSpec};

use super::{Context, InputError, UsageError, progress_bar};

/// Arguments of `run`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The ROS 2 MCAP log (or give --can and/or --nmea instead); a directory, or more logs
    /// after it, run a fleet (needs --out-dir). A `<stem>.toml` beside a log is its config
    /// unless --config is given (which wins; the file beside is then named when they differ).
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
    /// fused, wheelspeed, gyro, wheelspeed-eq, gyro-eq, both (wheelspeed and gyro), all, or
    /// several separated by commas; default: fused (without gyro samples, the wheel-speed
    /// filter with the effective track).
    #[arg(long)]
    pub filter: Option<String>,
    /// Vehicle, topic and tuning configuration (TOML; keys in docs/config.md); wins over a
    /// `<stem>.toml` beside the log.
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
    /// Ground truth CSV (as `simulate --truth` writes it, or any with a time and a position
    /// column: see docs/cli.md): the outage reference instead of GNSS.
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

/// What the fleet (`run LOG... --out-dir OUT`) hands one log's run besides its arguments.
#[derive(Debug, Default)]
pub struct Preset {
    /// The log's configuration, already resolved (and its vehicle id set), with its note.
    pub config: Option<(wsnav_io::config::RunConfig, wsnav_run::spec::ConfigNote)>,
    /// The vehicle's calibrations (a warm start from its previous drive), and where they came
    /// from; filters without one start cold. Overrides --calibration-in.
    pub warm_start: Option<WarmStart>,
    /// Read the log's chunks inline (the fleet: one thread per log).
    pub inline: bool,
}

/// The spec of `args` (one log).
pub fn spec_of(args: &Args, preset: Preset) -> anyhow::Result<RunSpec> {
    let text_logs = args.can.is_some() || args.nmea.is_some();
    let input = match (&args.log, text_logs) {
        (Some(_), true) => {
            return Err(UsageError("give either an MCAP log or --can/--nmea files, not both".into()).into());
        }
        (None, false) => {
            return Err(UsageError(
                "no input: give an MCAP log, or --can FILE.log and/or --nmea FILE.nmea".into(),
            )
            .into());
        }
        (Some(l), false) => Input::Log(l.clone()),
        (None, true) => Input::TextLogs { can: args.can.clone(), nmea: args.nmea.clone() },
    };
    let (config, note) = match preset.config {
        Some(c) => c,
        None => resolve_config(input.log(), args.config.clone().map(ConfigSource::File).as_ref())?,
    };
    let mut spec = RunSpec::new(input, config);
    spec.config_source = note;
    if let Some(hz) = args.output_rate {
        spec.set_output_rate_hz(hz)?;
    }
    spec.outage = args.gnss_outage.as_deref().map(OutageSpec::parse).transpose()?;
    spec.time_offset = args.time_offset.as_deref().map(parse_time_offset).transpose()?;
    spec.filters = match &args.filter {
        Some(name) => FilterChoice::parse(name)?,
        None => FilterChoice::Default,
    };
    spec.truth = args.truth.clone().map(wsnav_run::spec::TruthInput::File);
    spec.collect_series = args.report.is_some();
    spec.smooth = args.smooth;
    spec.tyre_events = args.events.is_some();
    spec.warm_start = match (preset.warm_start, &args.calibration_in) {
        (Some(w), _) => w,
        (None, Some(file)) => WarmStart::File(file.clone()),
        (None, None) => WarmStart::None,
    };
    spec.prefetch = !preset.inline;
    spec.outputs.csv.clone_from(&args.csv);
    spec.outputs.foxglove.clone_from(&args.out);
    spec.outputs.events.clone_from(&args.events);
    spec.outputs.calibration.clone_from(&args.calibration_out);
    if let Some(dir) = &args.report {
        for name in wsnav_cli::plot::REPORT_FILES {
            spec.outputs.others.push(("--report".to_owned(), dir.join(name)));
        }
    }
    Ok(spec)
}

/// Run one log.
pub fn run(ctx: Context, args: &Args) -> anyhow::Result<()> {
    super::fleet::refuse_fleet_options(args)?;
    let spec = spec_of(args, Preset::default())?;
    let report = execute(ctx, &spec)?;
    finish(&report, &spec, args, true)
}

/// Run a spec through the engine, with a progress bar on a terminal.
pub fn execute(ctx: Context, spec: &RunSpec) -> anyhow::Result<RunReport> {
    let mut bar = progress_bar(ctx);
    Ok(wsnav_run::run(spec, &mut [], &mut *bar)?)
}

/// After a run: the summary (stdout, when `print`), the warnings (stderr), the table, the report
/// directory, and the exit for a run that failed at its end (an output, nothing estimated, a log
/// cut short).
pub fn finish(report: &RunReport, spec: &RunSpec, args: &Args, print: bool) -> anyhow::Result<()> {
    if print {
        print!("{}", report.summary_text());
        for w in report.warnings() {
            eprintln!("warning: {w}");
        }
    }
    let table =
        build_report(report, spec, args.log.as_deref().or(args.can.as_deref()).or(args.nmea.as_deref()));
    if print && !table.filters.iter().all(|f| f.metrics.is_none()) {
        println!();
        print!("{}", table.table_text());
    }
    if let Some(dir) = &args.report {
        let files = wsnav_cli::plot::write_report(&table, dir)
            .with_context(|| format!("cannot write the report into {}", dir.display()))?;
        if print {
            eprintln!("report: {} files in {}", files.len(), dir.display());
        }
    }
    if print {
        for (_, p, kind) in &report.written {
            if let Some(k) = kind {
                eprintln!("calibration: {} ({})", p.display(), k.name());
            }
        }
    }
    report.end(spec).map_err(|(class, line)| match class {
        wsnav_run::ErrorClass::Usage => UsageError(line).into(),
        wsnav_run::ErrorClass::Input => InputError(anyhow::Error::msg(line)).into(),
        wsnav_run::ErrorClass::Runtime => anyhow::Error::msg(line),
    })
}

/// The report (table and plots) of a run.
pub fn build_report(o: &RunReport, spec: &RunSpec, input: Option<&Path>) -> Report {
    let input = input.map(Path::to_path_buf).unwrap_or_default();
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
        let series = f.series.clone().unwrap_or_default();
        let smoothed = f.smoothing.as_ref().and_then(|s| s.errors.clone()).unwrap_or_default();
        report.filters.push(FilterReport {
            kind: s.kind,
            metrics: s.metrics,
            paper: None,
            calibration_at_outage: s.pre_outage.as_ref().map(Calibration::of),
            calibration_final: s.last.as_ref().map(Calibration::of),
            estimates: series.estimates,
            errors: series.errors,
            smoothed_errors: smoothed.0,
            forward_errors: smoothed.1,
            events: f.events.iter().map(|e| wsnav_io::events::event_text(s.kind.name(), e)).collect(),
        });
    }
    if let Some(f) = o.filters.first() {
        if let Some(series) = &f.series {
            report.gnss_track.clone_from(&series.gnss_track);
            report.truth_track.clone_from(&series.truth_track);
        }
        let rate = o.info.channel_of(Sensor::Wheels).and_then(wsnav_io::source::ChannelInfo::rate_hz);
        if let (Some(outage), Some(rate), Some((a, b))) = (o.outage, rate, o.span_ns) {
            let duration_s = (b - a) as f64 * 1e-9;
            let vehicle = &spec.config.filter.vehicle;
            let mean_radps = f.summary.distance_m / duration_s / vehicle.wheel_radius_m;
            let tick = spec.config.filter.tuning.wheel_tick_rad;
            report.white_noise_sigma = white_noise_sigma(
                tick,
                rate,
                mean_radps,
                vehicle.wheel_radius_m,
                vehicle.track_m,
                outage.duration_s(),
                40,
            );
            let ticks = (core::f64::consts::TAU / tick).round() as u32;
            report.white_noise_label = super::demo::white_noise_label(ticks, rate);
        }
    }
    report
}
