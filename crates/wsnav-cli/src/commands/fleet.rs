//! `wsnav-cli run LOG... | DIR --out-dir OUT`: many logs on a rayon pool, one folder of
//! outputs per log, one fleet summary (`OUT/summary.csv`), per-vehicle warm starts.
//!
//! Each log runs `run`'s own code ([`super::run::execute`]), with its output options moved into
//! `OUT/<stem>/`. With `--calibration-dir`, the logs of one vehicle form a chain run in time
//! order (each from the previous drive's calibration); chains run in parallel.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context as _;
use rayon::prelude::*;
use wsnav_cli::fleet::{LogRun, Summary, calibration_file_name, vehicle_from_metadata};
use wsnav_core::Calibration;
use wsnav_core::session::FilterKind;

use super::run::{Args, Executed, Preset};
use super::{Context, UsageError};

/// The fleet options of `run`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct FleetArgs {
    /// More logs: with them (or a directory of `*.mcap` logs), `run` runs a fleet.
    #[arg(value_name = "LOG", num_args = 0..)]
    pub more_logs: Vec<PathBuf>,
    /// Fleet output: OUT/<log stem>/ per log (the output options name files inside it) and
    /// OUT/summary.csv, one row per log and filter.
    #[arg(long, value_name = "OUT")]
    pub out_dir: Option<PathBuf>,
    /// Logs run at once (default: the available cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Per-vehicle warm starts: DIR/<vehicle>.<filter>.json, read before a vehicle's first
    /// log and written after each; a vehicle's logs run in time order.
    #[arg(long, value_name = "DIR")]
    pub calibration_dir: Option<PathBuf>,
}

/// The fleet ended with failed logs: the worst exit code among them.
#[derive(Debug)]
pub struct FleetFailed {
    /// The worst exit code of the failed logs.
    pub code: u8,
    /// How many failed.
    pub failed: usize,
    /// Of how many.
    pub total: usize,
}

impl core::fmt::Display for FleetFailed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} of {} logs failed (see the summary)", self.failed, self.total)
    }
}

impl std::error::Error for FleetFailed {}

/// True when `run` is to run a fleet: `--out-dir`, more than one log, or a directory.
pub fn is_fleet(args: &Args) -> bool {
    args.fleet.out_dir.is_some()
        || !args.fleet.more_logs.is_empty()
        || args.log.as_ref().is_some_and(|p| p.is_dir())
}

/// The fleet options make no sense for one log without `--out-dir`.
pub fn refuse_fleet_options(args: &Args) -> anyhow::Result<()> {
    if args.fleet.jobs.is_some() || args.fleet.calibration_dir.is_some() {
        return Err(UsageError("--jobs and --calibration-dir run a fleet: give --out-dir OUT".into()).into());
    }
    Ok(())
}

/// The config of a log: `<stem>.toml` beside it when there is one, else `--config`.
pub fn config_path(log: Option<&Path>, config: Option<&Path>) -> Option<PathBuf> {
    if let Some(log) = log {
        let beside = log.with_extension("toml");
        if log.extension().is_some_and(|e| e != "toml") && beside.is_file() {
            return Some(beside);
        }
    }
    config.map(Path::to_path_buf)
}

/// One log of the fleet, before it runs.
#[derive(Debug)]
struct Plan {
    path: PathBuf,
    stem: String,
    config: Result<wsnav_io::config::RunConfig, anyhow::Error>,
    vehicle: Option<String>,
    start_ns: Option<u64>,
}

/// What one log gave.
#[derive(Debug)]
struct Done {
    stem: String,
    path: PathBuf,
    vehicle: Option<String>,
    warm_start: Option<String>,
    executed: Option<Executed>,
    error: Option<(u8, String)>,
    wall_s: f64,
}

/// The logs named: files as given, directories' `*.mcap` files in name order.
fn collect_logs(args: &Args) -> anyhow::Result<Vec<PathBuf>> {
    let mut logs = Vec::new();
    for p in args.log.iter().chain(&args.fleet.more_logs) {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("cannot list {}", p.display()))
                .map_err(super::InputError)?
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|f| f.is_file() && f.extension().is_some_and(|e| e == "mcap"))
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(UsageError(format!("{}: no *.mcap logs in this directory", p.display())).into());
            }
            logs.extend(found);
        } else {
            logs.push(p.clone());
        }
    }
    if logs.is_empty() {
        return Err(UsageError("no logs: give LOG... or a directory of *.mcap logs".into()).into());
    }
    Ok(logs)
}

/// The stem of a log (its folder under OUT).
fn stem_of(p: &Path) -> String {
    p.file_stem().map_or_else(|| p.display().to_string(), |s| s.to_string_lossy().into_owned())
}

/// An output option moved into the log's folder; an absolute path is refused (every log
/// would write it).
fn inside(dir: &Path, option: &str, file: Option<&PathBuf>) -> anyhow::Result<Option<PathBuf>> {
    match file {
        Some(f) if f.is_absolute() => Err(UsageError(format!(
            "{option} {}: with --out-dir the output options name files inside each log's folder: give a relative name",
            f.display()
        ))
        .into()),
        Some(f) => Ok(Some(dir.join(f))),
        None => Ok(None),
    }
}

/// Run the fleet.
pub fn run(ctx: Context, args: &Args) -> anyhow::Result<()> {
    let Some(out_dir) = args.fleet.out_dir.clone() else {
        return Err(
            UsageError("several logs or a directory: give --out-dir OUT for their outputs".into()).into()
        );
    };
    if args.can.is_some() || args.nmea.is_some() {
        return Err(UsageError("--can/--nmea take one recording: run them without --out-dir".into()).into());
    }
    if args.truth.is_some() {
        return Err(UsageError("--truth is one log's ground truth: not with --out-dir".into()).into());
    }
    let jobs = match args.fleet.jobs {
        Some(0) => return Err(UsageError("--jobs 0: at least 1".into()).into()),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, std::num::NonZero::get),
    };
    for (option, file) in [("--csv", &args.csv), ("--out", &args.out), ("--report", &args.report)]
        .into_iter()
        .chain([("--calibration-out", &args.calibration_out), ("--events", &args.events)])
    {
        inside(Path::new("."), option, file.as_ref())?;
    }
    let logs = collect_logs(args)?;
    let mut seen: BTreeMap<String, &PathBuf> = BTreeMap::new();
    for l in &logs {
        if let Some(other) = seen.insert(stem_of(l), l) {
            return Err(UsageError(format!(
                "{} and {} have the same stem: their outputs would share OUT/{}/",
                other.display(),
                l.display(),
                stem_of(l)
            ))
            .into());
        }
    }
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create --out-dir {}", out_dir.display()))?;
    if let Some(dir) = &args.fleet.calibration_dir {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create --calibration-dir {}", dir.display()))?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("fleet-{i}"))
        .build()
        .context("cannot start the worker threads")?;
    let started = Instant::now();
    let plans: Vec<Plan> = pool.install(|| logs.par_iter().map(|p| plan(args, p)).collect());
    let chains = chains(plans, args.fleet.calibration_dir.is_some());
    let bar = Bar::new(ctx, logs.len() as u64);
    let messages = AtomicU64::new(0);
    let failed = AtomicUsize::new(0);
    let warned = Mutex::new(());
    let results: Vec<Vec<Done>> = pool.install(|| {
        chains
            .into_par_iter()
            .map(|chain| {
                let mut out = Vec::with_capacity(chain.len());
                let mut warm: Option<(String, Vec<(FilterKind, Calibration)>)> = None;
                for plan in chain {
                    let done = run_log(args, &out_dir, plan, &mut warm);
                    let n: u64 = done.executed.as_ref().map_or(0, |e| e.outcome.read.values().sum());
                    let total = messages.fetch_add(n, Ordering::Relaxed) + n;
                    if let Some((code, e)) = &done.error {
                        failed.fetch_add(1, Ordering::Relaxed);
                        let _guard = warned.lock();
                        bar.println(&format!(
                            "wsnav-cli: {}: failed (exit {code}): {e}",
                            done.path.display()
                        ));
                    }
                    bar.advance(total, started);
                    out.push(done);
                }
                out
            })
            .collect()
    });
    bar.finish();
    let mut done: Vec<Done> = results.into_iter().flatten().collect();
    let order: BTreeMap<&Path, usize> = logs.iter().enumerate().map(|(i, p)| (p.as_path(), i)).collect();
    done.sort_by_key(|d| order.get(d.path.as_path()).copied().unwrap_or(usize::MAX));
    let mut summary = Summary::new(args.gnss_outage.is_some());
    for d in &done {
        summary.push(&LogRun {
            stem: &d.stem,
            path: &d.path,
            vehicle: d.vehicle.as_deref(),
            warm_start: d.warm_start.as_deref(),
            outcome: d.executed.as_ref().map(|e| &e.outcome),
            error: d.error.as_ref().map(|(c, e)| (*c, e.as_str())),
            wall_s: d.wall_s,
        });
    }
    let csv_path = out_dir.join("summary.csv");
    let write = || -> std::io::Result<()> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&csv_path)?);
        summary.write_csv(&mut f)?;
        std::io::Write::flush(&mut f)
    };
    write().with_context(|| format!("cannot write {}", csv_path.display()))?;
    let vehicles = summary.vehicles();
    let vehicles_path = out_dir.join("vehicles.csv");
    if vehicles.rows() > 0 {
        let write = || -> std::io::Result<()> {
            let mut f = std::io::BufWriter::new(std::fs::File::create(&vehicles_path)?);
            vehicles.write_csv(&mut f)?;
            std::io::Write::flush(&mut f)
        };
        write().with_context(|| format!("cannot write {}", vehicles_path.display()))?;
    }
    #[cfg(feature = "parquet")]
    {
        let metadata = vec![
            ("wsnav.command".to_owned(), std::env::args().collect::<Vec<_>>().join(" ")),
            ("wsnav.version".to_owned(), env!("CARGO_PKG_VERSION").to_owned()),
        ];
        for (table, name) in [(&summary, "summary.parquet"), (&vehicles, "vehicles.parquet")] {
            if table.rows() == 0 && name == "vehicles.parquet" {
                continue;
            }
            let path = out_dir.join(name);
            let file =
                std::fs::File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            table
                .write_parquet(file, &metadata)
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let total_messages = messages.load(Ordering::Relaxed);
    let failed = failed.load(Ordering::Relaxed);
    let log_s: f64 = done
        .iter()
        .filter_map(|d| d.executed.as_ref()?.outcome.span_ns)
        .map(|(a, b)| (b - a) as f64 * 1e-9)
        .sum::<f64>()
        .max(0.0); // an empty sum is -0
    println!(
        "fleet: {} logs ({} ok, {failed} failed), {total_messages} messages, {:.0} s of logs in {wall:.2} s on {jobs} jobs ({:.0} messages/s, {:.0}x real time)",
        done.len(),
        done.len() - failed,
        log_s,
        total_messages as f64 / wall.max(1e-9),
        log_s / wall.max(1e-9),
    );
    println!("summary: {} ({} rows)", csv_path.display(), summary.rows());
    if vehicles.rows() > 0 {
        println!("vehicles: {} ({} rows: per vehicle and filter)", vehicles_path.display(), vehicles.rows());
    }
    for d in done.iter().filter(|d| d.error.is_some()) {
        if let Some((code, e)) = &d.error {
            println!("failed: {} (exit {code}): {e}", d.path.display());
        }
    }
    if failed > 0 {
        let code = done.iter().filter_map(|d| d.error.as_ref().map(|(c, _)| *c)).max().unwrap_or(1);
        return Err(FleetFailed { code, failed, total: done.len() }.into());
    }
    Ok(())
}

/// Load a log's config and find its vehicle and start time.
fn plan(args: &Args, path: &Path) -> Plan {
    let stem = stem_of(path);
    let config = match config_path(Some(path), args.config.as_deref()) {
        Some(p) => wsnav_io::config::load(&p).map_err(anyhow::Error::from),
        None => Ok(wsnav_io::config::RunConfig::default()),
    };
    let mut vehicle =
        config.as_ref().ok().map(|c| c.filter.vehicle.id.as_str().to_owned()).filter(|s| !s.is_empty());
    let mut start_ns = None;
    if args.fleet.calibration_dir.is_some() && config.is_ok() {
        if vehicle.is_none() {
            vehicle = vehicle_from_metadata(path).ok().flatten();
        }
        // The time order of a vehicle's drives: the first log time (from the summary; a log
        // that cannot be opened fails when it runs).
        let topics = config.as_ref().map(|c| c.topics.clone()).unwrap_or_default();
        start_ns = wsnav_io::source::open(path, &topics).ok().and_then(|s| s.info().start_log_time_ns);
    }
    Plan { path: path.to_path_buf(), stem, config, vehicle, start_ns }
}

/// Group the plans: one chain per vehicle in time order (with warm starts), else one chain
/// per log; the longest chains first, so that the pool ends together.
fn chains(plans: Vec<Plan>, by_vehicle: bool) -> Vec<Vec<Plan>> {
    let mut chains: Vec<Vec<Plan>> = Vec::new();
    let mut of_vehicle: BTreeMap<String, usize> = BTreeMap::new();
    for p in plans {
        match (by_vehicle, p.vehicle.clone()) {
            (true, Some(v)) => {
                let i = *of_vehicle.entry(v).or_insert_with(|| {
                    chains.push(Vec::new());
                    chains.len() - 1
                });
                chains[i].push(p);
            }
            _ => chains.push(vec![p]),
        }
    }
    for c in &mut chains {
        c.sort_by(|a, b| a.start_ns.cmp(&b.start_ns).then_with(|| a.stem.cmp(&b.stem)));
    }
    chains.sort_by_key(|c| std::cmp::Reverse(c.len()));
    chains
}

/// Read a vehicle's calibrations from the calibration directory (the filters that have one).
fn read_vehicle(dir: &Path, vehicle: &str) -> anyhow::Result<Vec<(FilterKind, Calibration)>> {
    let mut out = Vec::new();
    for kind in FilterKind::ALL {
        let path = dir.join(calibration_file_name(vehicle, kind));
        if path.is_file() {
            let c = wsnav_io::calibration::read(&path)
                .map_err(|e| super::InputError(anyhow::Error::new(e).context("--calibration-dir")))?;
            out.push((kind, c));
        }
    }
    Ok(out)
}

/// Run one log into OUT/<stem>/; `warm` is its vehicle's calibration so far (the drive it
/// came from and the calibrations), updated when the log ran through.
fn run_log(
    args: &Args,
    out_dir: &Path,
    plan: Plan,
    warm: &mut Option<(String, Vec<(FilterKind, Calibration)>)>,
) -> Done {
    let started = Instant::now();
    let Plan { path, stem, config, vehicle, .. } = plan;
    let mut done = Done {
        stem: stem.clone(),
        path: path.clone(),
        vehicle: vehicle.clone(),
        warm_start: None,
        executed: None,
        error: None,
        wall_s: 0.0,
    };
    let result = (|| -> anyhow::Result<Executed> {
        let mut config = config?;
        let dir = out_dir.join(&stem);
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let cal_dir = args.fleet.calibration_dir.as_deref().filter(|_| vehicle.is_some());
        if let (Some(v), Some(_)) = (&vehicle, cal_dir)
            && config.filter.vehicle.id.as_str().is_empty()
        {
            // The id from the log's metadata: the calibrations carry it.
            config.filter.vehicle.id = wsnav_core::VehicleId::new(v).map_err(|e| {
                UsageError(format!("{}: vehicle id '{v}' from its metadata: {e}", path.display()))
            })?;
        }
        let mut warm_start = None;
        if let (Some(v), Some(cal_dir)) = (&vehicle, cal_dir) {
            if warm.is_none() {
                let cals = read_vehicle(cal_dir, v)?;
                if !cals.is_empty() {
                    *warm = Some((
                        format!("{}", cal_dir.join(calibration_file_name(v, cals[0].0)).display()),
                        cals,
                    ));
                }
            }
            if let Some((from, cals)) = warm.as_ref() {
                done.warm_start = Some(from.clone());
                warm_start = Some(cals.clone());
            }
        }
        let mut a = args.clone();
        a.log = Some(path.clone());
        // Not a fleet any more; the calibration directory only names itself in errors.
        a.fleet = FleetArgs { calibration_dir: args.fleet.calibration_dir.clone(), ..FleetArgs::default() };
        a.csv = inside(&dir, "--csv", args.csv.as_ref())?;
        a.out = inside(&dir, "--out", args.out.as_ref())?;
        a.report = inside(&dir, "--report", args.report.as_ref())?;
        a.calibration_out = inside(&dir, "--calibration-out", args.calibration_out.as_ref())?;
        a.events = inside(&dir, "--events", args.events.as_ref())?;
        let quiet = Context { progress: false };
        let executed = super::run::execute(quiet, &a, Preset { config: Some(config), warm_start })?;
        Ok(executed)
    })();
    match result {
        Ok(mut executed) => {
            if let Err(e) = finish_log(&executed, args, out_dir, &stem) {
                done.error = Some((crate::exit_code(&e), format!("{e:#}").replace('\n', " ")));
            } else if let (Some(v), Some(cal_dir)) = (&vehicle, args.fleet.calibration_dir.as_deref()) {
                let cals: Vec<(FilterKind, Calibration)> = executed
                    .outcome
                    .filters
                    .iter()
                    .filter_map(|f| Some((f.summary.kind, f.summary.calibration?)))
                    .collect();
                for (kind, c) in &cals {
                    let file = cal_dir.join(calibration_file_name(v, *kind));
                    if let Err(e) = wsnav_io::calibration::write(&file, c) {
                        done.error = Some((1, format!("--calibration-dir: {e}")));
                    }
                }
                if !cals.is_empty() {
                    *warm = Some((stem.clone(), cals));
                }
            }
            // The series for the report are written: the summary keeps only the counts, so that
            // a fleet's memory does not grow with its logs' lengths.
            for f in &mut executed.outcome.filters {
                f.estimates = Vec::new();
                f.errors = Vec::new();
                f.gnss_track = Vec::new();
                f.truth_track = Vec::new();
            }
            done.executed = Some(executed);
        }
        Err(e) => done.error = Some((crate::exit_code(&e), format!("{e:#}").replace('\n', " "))),
    }
    done.wall_s = started.elapsed().as_secs_f64();
    done
}

/// The report, the calibration files and the end of a log cut short, as `run` does them.
fn finish_log(executed: &Executed, args: &Args, out_dir: &Path, stem: &str) -> anyhow::Result<()> {
    let dir = out_dir.join(stem);
    let Executed { outcome, spec, kinds } = executed;
    if let Some(report_dir) = inside(&dir, "--report", args.report.as_ref())? {
        let mut a = args.clone();
        a.log = Some(spec.log.clone());
        let report = super::run::build_report(outcome, spec, &a);
        report
            .write_dir(&report_dir)
            .with_context(|| format!("cannot write the report into {}", report_dir.display()))?;
    }
    if let Some(file) = inside(&dir, "--calibration-out", args.calibration_out.as_ref())? {
        super::run::write_calibrations(&file, outcome, kinds)?;
    }
    match &outcome.fatal {
        Some(e @ wsnav_io::Error::UnsupportedChannel { .. }) => Err(UsageError(e.to_string()).into()),
        Some(e) => Err(super::InputError(anyhow::anyhow!("reading stopped early: {e}")).into()),
        None => Ok(()),
    }
}

/// The fleet's progress bar (logs done of total, messages/s, ETA) on a terminal; else nothing.
struct Bar(Option<indicatif::ProgressBar>);

impl Bar {
    fn new(ctx: Context, total: u64) -> Self {
        if !ctx.progress {
            return Self(None);
        }
        let bar =
            indicatif::ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::stderr());
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} logs, {msg} (ETA {eta})",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message("0 messages/s");
        Self(Some(bar))
    }

    fn advance(&self, messages: u64, started: Instant) {
        if let Some(b) = &self.0 {
            let rate = messages as f64 / started.elapsed().as_secs_f64().max(1e-9);
            b.set_message(format!("{rate:.0} messages/s"));
            b.inc(1);
        }
    }

    fn println(&self, line: &str) {
        match &self.0 {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}
