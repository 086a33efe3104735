//! `wsnav-cli sweep LOG --outage 10,30,60,120`: how far off the estimate gets after N seconds
//! without GNSS on this car, measured on its own log. A thin caller of
//! [`wsnav_run::sweep`]: the arguments become a [`RunSpec`] (as `run` builds it) and a
//! [`SweepSpec`]; the table goes to stdout, JSON and an SVG plot to files.

use std::path::PathBuf;

use anyhow::Context as _;
use plotters::prelude::*;
use wsnav_run::sweep::{CHECKPOINTS_S, SweepReport, SweepSpec};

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
    /// Write the sweep's plot (sweep.svg) and table (sweep.md) into this directory.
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
        out: None,
        report: None,
        truth: args.truth.clone(),
        output_rate: Some(10.0),
        calibration_in: None,
        calibration_out: None,
        smooth: false,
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
        for name in ["sweep.svg", "sweep.md"] {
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
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let svg = plot(&report)?;
        wsnav_run::output::write_file(&dir.join("sweep.svg"), svg.as_bytes())?;
        wsnav_run::output::write_file(&dir.join("sweep.md"), markdown(&report).as_bytes())?;
        eprintln!("report: sweep.svg, sweep.md in {}", dir.display());
    }
    Ok(())
}

/// The table as Markdown: per length and filter, the P50 / P80 / max of the growth since the cut
/// at each checkpoint (m) and of the error at the end (% of distance); the verdict under it.
pub fn markdown(r: &SweepReport) -> String {
    use std::fmt::Write as _;
    let mut t = String::new();
    let _ = writeln!(t, "# Outage sweep: {}\n", r.input);
    let _ = writeln!(
        t,
        "Outages every {:.0} s after {:.0} s of the {:.0} s log, scored {}; error growth since the cut \
         (m, P50 / P80 / max) at each time into the outage, and the error at its end (% of the distance driven).\n",
        r.spec.step_s,
        r.spec.warmup_s,
        r.log_s,
        r.reference.describe()
    );
    let stat = |s: Option<wsnav_run::sweep::Stat>| {
        s.map_or_else(|| "-".to_owned(), |s| format!("{:.2} / {:.2} / {:.2}", s.p50, s.p80, s.max))
    };
    for l in &r.lengths {
        let columns: Vec<f64> = CHECKPOINTS_S.iter().copied().filter(|c| *c < l.length_s).collect();
        let _ = writeln!(t, "## {:.0} s outages ({})\n", l.length_s, l.outages);
        let _ = write!(t, "| filter |");
        for c in &columns {
            let _ = write!(t, " growth at {c:.0} s (m) |");
        }
        let _ = writeln!(t, " end (% of distance) |");
        let _ = writeln!(t, "|---|{}---|", "---|".repeat(columns.len()));
        for f in &l.filters {
            let _ = write!(t, "| {} |", f.kind.name());
            for i in 0..columns.len() {
                let _ = write!(t, " {} |", stat(f.at[i].1));
            }
            let _ = writeln!(t, " {} |", stat(f.end_pct));
        }
        let _ = writeln!(t);
    }
    if let Some(v) = &r.verdict {
        let _ = writeln!(t, "**Verdict**: {v}");
    }
    t
}

/// One filter's curve: its name, (checkpoint s, P50 m) and (checkpoint s, P80 m).
type Curve = (String, Vec<(f64, f64)>, Vec<(f64, f64)>);

/// The growth since the cut against time into the outage, P50 (solid) and P80 (dashed) per
/// filter, at the checkpoints of the longest length.
pub fn plot(r: &SweepReport) -> anyhow::Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let longest =
            r.lengths.iter().filter(|l| l.outages > 0).max_by(|a, b| a.length_s.total_cmp(&b.length_s));
        let title = format!("Error growth without GNSS, {} ({})", r.input, r.reference.describe());
        let Some(l) = longest else {
            root.draw(&Text::new("no outage fits the log", (300, 240), ("sans-serif", 20)))?;
            root.present()?;
            drop(root);
            return Ok(svg);
        };
        let series: Vec<Curve> = l
            .filters
            .iter()
            .map(|f| {
                let points = |p80: bool| -> Vec<(f64, f64)> {
                    CHECKPOINTS_S
                        .iter()
                        .zip(&f.at)
                        .filter_map(|(c, (_, g))| g.map(|s| (*c, if p80 { s.p80 } else { s.p50 })))
                        .collect()
                };
                (f.kind.name().to_owned(), points(false), points(true))
            })
            .collect();
        let y_max = series
            .iter()
            .flat_map(|s| s.1.iter().chain(&s.2).map(|p| p.1))
            .filter(|y| y.is_finite())
            .fold(0.1_f64, f64::max);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..l.length_s, 0.0..y_max * 1.1)?;
        chart
            .configure_mesh()
            .x_desc("time into the outage (s)")
            .y_desc("error growth since the cut (m)")
            .draw()?;
        for (i, (name, p50, p80)) in series.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(p50.iter().copied(), color.stroke_width(2)))?
                .label(format!("{name} P50"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_series(DashedLineSeries::new(p80.iter().copied(), 6, 4, color.stroke_width(1)))?;
            chart.draw_series(p50.iter().map(|&(x, y)| Circle::new((x, y), 3, color.filled())))?;
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
        root.present()?;
    }
    Ok(svg)
}
