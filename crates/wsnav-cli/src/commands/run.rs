//! `wsnav-cli run LOG.mcap`: the filters over a recorded drive; CSV, Foxglove MCAP and a report.
//!
//! A thin caller of the run engine ([`wsnav_run`]): the arguments become a [`RunSpec`], the
//! engine runs it and writes the outputs, and this prints the [`RunReport`] (the summary on
//! stdout, the warnings on stderr) and writes the report directory.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use wsnav_cli::report::Report;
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
    /// Vehicle, topic and tuning configuration (TOML): every key, its unit and default are in
    /// docs/config.md. Wins over a `<stem>.toml` beside the log.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Remove GNSS from START to END seconds after the first sensor header stamp; a negative
    /// END counts back from the end of the log (e.g. 150:-5).
    #[arg(long, value_name = "START:END", allow_hyphen_values = true)]
    pub gnss_outage: Option<String>,
    /// Write estimates as CSV (a header row, then one row per estimate: stamp_ns, time_utc,
    /// ..., the ENU origin in origin_lat_deg/origin_lon_deg/origin_alt_m; see docs/cli.md).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write estimates as Parquet: the CSV's columns, typed (time_utc a UTC timestamp,
    /// gnss_used boolean, empty cells null); pandas.read_parquet reads it.
    #[arg(long, value_name = "FILE.parquet")]
    pub parquet: Option<PathBuf>,
    /// Write estimates as MCAP for Foxglove (LocationFix, PoseInFrame, wsnav estimate).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the report into this directory: index.html (the verdict, the table and every plot
    /// on one page, for a browser), table.md, table.json and one SVG per plot.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// With --report: also run the outage sweep over the log (outages of these lengths in
    /// seconds, every 20 s after 30 s, as `wsnav-cli sweep --outage`) and put its table and plot
    /// on the report's page (and sweep.svg, sweep.md beside it).
    #[arg(long, value_name = "S,S,...")]
    pub sweep: Option<String>,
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
    /// The scalar the filters compute in: f64 (the default) or f32 (as on a single-precision
    /// FPU such as a Cortex-M4F's; measurements and outputs stay f64; not with --smooth).
    #[arg(long, value_name = "f64|f32")]
    pub scalar: Option<String>,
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
    if let Some(name) = &args.scalar {
        spec.scalar = wsnav_core::session::Scalar::from_name(name)
            .ok_or_else(|| UsageError(format!("--scalar {name}: give f64 or f32")))?;
    }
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
    if let Some(p) = &args.parquet {
        if cfg!(not(feature = "parquet")) {
            return Err(
                UsageError("--parquet: this wsnav-cli was built without the parquet feature".into()).into()
            );
        }
        spec.outputs.others.push(("--parquet".to_owned(), p.clone()));
    }
    if let Some(dir) = &args.report {
        for name in wsnav_cli::plot::REPORT_FILES {
            spec.outputs.others.push(("--report".to_owned(), dir.join(name)));
        }
        if args.sweep.is_some() {
            for name in wsnav_report::sweep::SECTION_FILES {
                spec.outputs.others.push(("--report".to_owned(), dir.join(name)));
            }
        }
    }
    Ok(spec)
}

/// The sweep `--sweep` asks for (None without it); a usage error without --report or with
/// lengths that are not seconds.
pub fn sweep_of(args: &Args) -> anyhow::Result<Option<wsnav_run::sweep::SweepSpec>> {
    let Some(text) = &args.sweep else { return Ok(None) };
    if args.report.is_none() {
        return Err(UsageError(
            "--sweep puts the outage sweep on the report's page: give --report DIR too (or run wsnav-cli sweep for the table alone)"
                .into(),
        )
        .into());
    }
    let lengths_s =
        text.split(',').map(|t| t.trim().parse::<f64>()).collect::<Result<Vec<f64>, _>>().map_err(|_| {
            UsageError(format!("--sweep '{text}': expected outage lengths in seconds, e.g. 10,30,60,120"))
        })?;
    let sweep = wsnav_run::sweep::SweepSpec {
        lengths_s,
        jobs: std::thread::available_parallelism().map_or(2, std::num::NonZero::get),
        ..wsnav_run::sweep::SweepSpec::default()
    };
    sweep.validate().map_err(|e| UsageError(e.to_string().replace("--outage", "--sweep")))?;
    Ok(Some(sweep))
}

/// Run one log.
pub fn run(ctx: Context, args: &Args) -> anyhow::Result<()> {
    super::fleet::refuse_fleet_options(args)?;
    let spec = spec_of(args, Preset::default())?;
    let sweep = sweep_of(args)?;
    let mut tables = Tables::of(args);
    let report = execute(ctx, &spec, &mut tables)?;
    tables.write(args, &spec, &report)?;
    // The sweep after the run (whose outputs are checked and written first), over the same
    // input, filters, config and truth; not when the run estimated nothing.
    let sweep = match sweep {
        Some(s) if report.nothing_estimated().is_none() => {
            eprintln!("sweep: outages of {} s across the log ...", args.sweep.as_deref().unwrap_or_default());
            Some(wsnav_run::sweep::sweep(&spec, &s)?)
        }
        _ => None,
    };
    finish(&report, &spec, args, true, sweep.as_ref())
}

/// The outputs the CLI writes itself from the run's estimates (`--parquet`).
#[derive(Debug, Default)]
pub struct Tables {
    #[cfg(feature = "parquet")]
    parquet: Option<wsnav_cli::parquet::ParquetSink>,
}

impl Tables {
    /// The sinks `args` asks for.
    pub fn of(args: &Args) -> Self {
        #[cfg(feature = "parquet")]
        {
            Self { parquet: args.parquet.as_ref().map(|_| wsnav_cli::parquet::ParquetSink::default()) }
        }
        #[cfg(not(feature = "parquet"))]
        {
            let _ = args;
            Self {}
        }
    }

    fn sinks(&mut self) -> Vec<&mut dyn wsnav_run::Sink> {
        let mut out: Vec<&mut dyn wsnav_run::Sink> = Vec::new();
        #[cfg(feature = "parquet")]
        if let Some(p) = self.parquet.as_mut() {
            out.push(p);
        }
        out
    }

    /// Write them after the run (not when it estimated nothing, as the CSV is not).
    pub fn write(&self, args: &Args, spec: &RunSpec, report: &RunReport) -> anyhow::Result<()> {
        #[cfg(feature = "parquet")]
        if let (Some(sink), Some(path)) = (&self.parquet, &args.parquet)
            && report.nothing_estimated().is_none()
        {
            sink.write(path, spec)?;
        }
        #[cfg(not(feature = "parquet"))]
        let _ = (args, spec, report);
        Ok(())
    }
}

/// Run a spec through the engine, with a progress bar on a terminal, `tables` among its sinks.
pub fn execute(ctx: Context, spec: &RunSpec, tables: &mut Tables) -> anyhow::Result<RunReport> {
    let mut bar = progress_bar(ctx);
    let mut sinks = tables.sinks();
    Ok(wsnav_run::run(spec, &mut sinks, &mut *bar)?)
}

/// After a run: the summary (stdout, when `print`), the warnings (stderr), the table, the report
/// directory, and the exit for a run that failed at its end (an output, nothing estimated, a log
/// cut short).
pub fn finish(
    report: &RunReport,
    spec: &RunSpec,
    args: &Args,
    print: bool,
    sweep: Option<&wsnav_run::sweep::SweepReport>,
) -> anyhow::Result<()> {
    if print {
        print!("{}", report.summary_text());
        for w in report.warnings() {
            eprintln!("warning: {w}");
        }
    }
    let mut table =
        build_report(report, spec, args.log.as_deref().or(args.can.as_deref()).or(args.nmea.as_deref()));
    if let Some(s) = sweep {
        table.sections.push(wsnav_report::sweep::section(s));
    }
    // The table when there is one (an outage, or truth); a run without either says so in its
    // report directory, not on every plain run's stdout.
    if print && table.no_table_text().is_none() {
        println!();
        print!("{}", table.table_text());
    }
    if let (Some(s), true) = (sweep, print) {
        println!();
        print!("{}", s.table());
    }
    if let Some(dir) = &args.report {
        let mut files = wsnav_cli::plot::write_report(&table, dir)
            .with_context(|| format!("cannot write the report into {}", dir.display()))?;
        if let Some(s) = sweep {
            files.extend(
                wsnav_report::sweep::write_files(s, dir)
                    .with_context(|| format!("cannot write the sweep into {}", dir.display()))?,
            );
        }
        if print {
            eprintln!(
                "report: {} files in {} (open {} in a browser)",
                files.len(),
                dir.display(),
                dir.join("index.html").display()
            );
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

/// The report (verdict, table and plots) of a run.
pub fn build_report(o: &RunReport, spec: &RunSpec, input: Option<&Path>) -> Report {
    let input = input.map(Path::to_path_buf).unwrap_or_default();
    Report::from_run(o, spec, &wsnav_cli::report::title_of(&input))
}
