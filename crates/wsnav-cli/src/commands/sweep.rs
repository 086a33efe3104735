//! `wsnav-cli sweep LOG --outage 10,30,60,120`: how far off the estimate gets after N seconds
//! without GNSS on this car, measured on its own log. A thin caller of
//! [`wsnav_run::sweep`]: the arguments become a [`RunSpec`] (as `run` builds it) and a
//! [`SweepSpec`]; the table goes to stdout, JSON to a file, and the report (a page with the
//! verdict, the tables and the plot; the plot as SVG; the tables as Markdown) into a directory
//! ([`wsnav_report::sweep`], which Python's `wsnav.sweep(..., report=DIR)` shares).

use std::path::PathBuf;

use anyhow::Context as _;
use wsnav_run::sweep::SweepSpec;

use super::Context;
use super::run::{Preset, spec_of};

/// Arguments of `sweep`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// The ROS 2 MCAP log (or give --can and/or --nmea instead). A `<stem>.toml` beside it is
    /// its config unless --config is given.
    pub log: Option<PathBuf>,
    /// A candump log (`candump -l`), decoded through the config's [can] DBC mapping.
    #[arg(long, value_name = "FILE.log")]
    pub can: Option<PathBuf>,
    /// An NMEA 0183 file: GNSS stamped in UTC (with --can, the candump clock is put on it).
    #[arg(long, value_name = "FILE.nmea")]
    pub nmea: Option<PathBuf>,
    /// GNSS time minus wheel time, in seconds (or `auto`), as for `run`.
    #[arg(long, value_name = "S|auto", allow_hyphen_values = true)]
    pub time_offset: Option<String>,
    /// Vehicle, topic and tuning configuration (TOML; keys in docs/config.md).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The filters compared, as for `run` (a name, both, all, or several with commas);
    /// default: the fused filter and the paper's two.
    #[arg(long, default_value = "fused,both")]
    pub filter: String,
    /// Ground truth CSV: score against it instead of the fixes the outage withheld.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Outage lengths (s), comma-separated.
    #[arg(long, value_name = "S,S,...", default_value = "10,30,60,120")]
    pub outage: String,
    /// Outage starts are this far apart (s).
    #[arg(long, value_name = "S", default_value_t = 20.0)]
    pub step: f64,
    /// The first outage starts this long after the log's first stamp (s): the calibration.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub warmup: f64,
    /// Outages run at once (default: the available cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Write the sweep as JSON (every outage and the statistics).
    #[arg(long, value_name = "FILE.json")]
    pub json: Option<PathBuf>,
    /// Write the sweep's report into this directory: index.html (the verdict, the tables and
    /// the plot on one page, for a browser), sweep.svg (the plot) and sweep.md (the tables).
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
}

/// Run the sweep.
pub fn run(_ctx: Context, args: &Args) -> anyhow::Result<()> {
    let run_args = super::run::Args {
        log: args.log.clone(),
        fleet: super::fleet::FleetArgs::default(),
        can: args.can.clone(),
        nmea: args.nmea.clone(),
        time_offset: args.time_offset.clone(),
        filter: Some(args.filter.clone()),
        config: args.config.clone(),
        gnss_outage: None,
        csv: None,
        parquet: None,
        out: None,
        report: None,
        sweep: None,
        truth: args.truth.clone(),
        output_rate: Some(10.0),
        calibration_in: None,
        calibration_out: None,
        smooth: false,
        scalar: None,
        events: None,
    };
    let spec = spec_of(&run_args, Preset::default())?;
    // Every output checked against every input and every other output before the sweep runs.
    let mut plan = wsnav_run::output::OutputPlan::new();
    for (option, path) in spec.input.files() {
        plan.input(option, path);
    }
    for (option, path) in [("--truth", &args.truth), ("--config", &args.config)] {
        if let Some(p) = path {
            plan.input(option, p);
        }
    }
    if let Some(p) = &args.json {
        plan.output("--json", p);
    }
    if let Some(dir) = &args.report {
        for name in wsnav_report::sweep::SWEEP_FILES {
            plan.output("--report", &dir.join(name));
        }
    }
    plan.check()?;
    let sweep = SweepSpec {
        lengths_s: SweepSpec::parse_lengths(&args.outage)?,
        step_s: args.step,
        warmup_s: args.warmup,
        jobs: args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, std::num::NonZero::get)),
    };
    let report = wsnav_run::sweep::sweep(&spec, &sweep)?;
    print!("{}", report.table());
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(path) = &args.json {
        wsnav_run::output::write_file(path, report.to_json_text().as_bytes())?;
        eprintln!("sweep: {}", path.display());
    }
    if let Some(dir) = &args.report {
        let files = wsnav_report::sweep::write_report(&report, dir)
            .with_context(|| format!("cannot write the sweep's report into {}", dir.display()))?;
        eprintln!(
            "report: {} files in {} (open {} in a browser)",
            files.len(),
            dir.display(),
            dir.join("index.html").display()
        );
    }
    Ok(())
}
