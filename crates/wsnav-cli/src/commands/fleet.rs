//! `wsnav-cli run LOG... | DIR --out-dir OUT`: many logs on a rayon pool, one folder of
//! outputs per log, one fleet summary (`OUT/summary.csv`), per-vehicle warm starts.
//!
//! Each log runs `run`'s own spec ([`super::run::spec_of`]) through the engine, its output
//! options moved into `OUT/<folder>/` (the folder names are the engine's: safe and distinct,
//! [`wsnav_run::fleet::folder_names`]). With `--calibration-dir`, the logs of one vehicle form a
//! chain run in time order (each from the previous drive's calibration); chains run in parallel.
//! The whole set (folders, summary, vehicles) is written into a staging folder beside `OUT` and
//! moved into place at the end, so that `OUT` holds one night's run, never a mix of two.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context as _;
use rayon::prelude::*;
use wsnav_core::Calibration;
use wsnav_core::session::FilterKind;
use wsnav_run::fleet::{LogRun, LogStatus, Summary, calibration_file_name, vehicle_of};
use wsnav_run::spec::{ConfigNote, ConfigSource, WarmStart, resolve_config};
use wsnav_run::{RunReport, RunSpec};

use super::run::{Args, Preset};
use super::{Context, UsageError};

/// The fleet options of `run`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct FleetArgs {
    /// More logs: with them (or a directory of `*.mcap` logs), `run` runs a fleet.
    #[arg(value_name = "LOG", num_args = 0..)]
    pub more_logs: Vec<PathBuf>,
    /// Fleet output: OUT/<log stem>/ per log (the output options name files inside it) and
    /// OUT/summary.csv, one row per log and filter. An OUT that holds anything is refused
    /// unless --replace is given.
    #[arg(long, value_name = "OUT")]
    pub out_dir: Option<PathBuf>,
    /// Replace an existing --out-dir as a whole (its folders, summary and vehicles together),
    /// once the new run is complete.
    #[arg(long)]
    pub replace: bool,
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
    if args.fleet.jobs.is_some() || args.fleet.calibration_dir.is_some() || args.fleet.replace {
        return Err(UsageError(
            "--jobs, --replace and --calibration-dir run a fleet: give --out-dir OUT".into(),
        )
        .into());
    }
    Ok(())
}

/// One log of the fleet, before it runs.
#[derive(Debug)]
struct Plan {
    path: PathBuf,
    stem: String,
    folder: String,
    duplicate_of: Option<PathBuf>,
    config: Result<(wsnav_io::config::RunConfig, ConfigNote), String>,
    vehicle: Option<String>,
    start_ns: Option<u64>,
}

/// What one log gave.
#[derive(Debug)]
struct Done {
    plan: Plan,
    warm_start: Vec<(FilterKind, String)>,
    report: Option<RunReport>,
    status: LogStatus,
    warnings: usize,
    wall_s: f64,
}

/// An output option moved into the log's folder; an absolute path is refused (every log
/// would write it).
fn inside(dir: &Path, option: &str, file: Option<&PathBuf>) -> anyhow::Result<Option<PathBuf>> {
    match file {
        Some(f) if f.is_absolute() || f.components().any(|c| matches!(c, std::path::Component::ParentDir)) => {
            Err(UsageError(format!(
                "{option} {}: with --out-dir the output options name files inside each log's folder: give a relative name without ..",
                f.display()
            ))
            .into())
        }
        Some(f) => Ok(Some(dir.join(f))),
        None => Ok(None),
    }
}

/// The staging folder beside `out` for a new run.
fn staging(out: &Path) -> PathBuf {
    let name = out.file_name().map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    parent.join(format!(".{name}.wsnav-{}.tmp", std::process::id()))
}

/// True when `inner` is `outer` or inside it (both resolved).
fn within(inner: &Path, outer: &Path) -> bool {
    wsnav_run::output::resolve(inner).starts_with(wsnav_run::output::resolve(outer))
}

/// Run the fleet.
#[allow(clippy::too_many_lines)]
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
    if args.sweep.is_some() {
        return Err(UsageError("--sweep is for one log: run wsnav-cli sweep LOG for each".into()).into());
    }
    let jobs = match args.fleet.jobs {
        Some(0) => return Err(UsageError("--jobs 0: at least 1".into()).into()),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, std::num::NonZero::get),
    };
    for (option, file) in
        [("--csv", &args.csv), ("--out", &args.out), ("--report", &args.report)].into_iter().chain([
            ("--calibration-out", &args.calibration_out),
            ("--events", &args.events),
            ("--parquet", &args.parquet),
        ])
    {
        inside(Path::new("."), option, file.as_ref())?;
    }
    let given: Vec<PathBuf> = args.log.iter().chain(&args.fleet.more_logs).cloned().collect();
    let logs = wsnav_run::fleet::collect_logs(&given)?;
    let occupied = std::fs::read_dir(&out_dir).is_ok_and(|mut d| d.next().is_some());
    if occupied && !args.fleet.replace {
        return Err(UsageError(format!(
            "--out-dir {} is not empty (a previous run's?): give --replace to replace it as a whole once this run is \
             complete, or another --out-dir",
            out_dir.display()
        ))
        .into());
    }
    if out_dir.exists() && !out_dir.is_dir() {
        return Err(UsageError(format!("--out-dir {} is a file, not a directory", out_dir.display())).into());
    }
    for l in &logs {
        if within(l, &out_dir) {
            return Err(UsageError(format!(
                "the log {} is inside --out-dir {}, which this run writes (and --replace replaces): move it out",
                l.display(),
                out_dir.display()
            ))
            .into());
        }
    }
    for (option, p) in [("--calibration-dir", &args.fleet.calibration_dir), ("--config", &args.config)] {
        if let Some(p) = p
            && within(p, &out_dir)
        {
            return Err(UsageError(format!(
                "{option} {} is inside --out-dir {}, which this run writes: give it a place of its own",
                p.display(),
                out_dir.display()
            ))
            .into());
        }
    }
    let stage = staging(&out_dir);
    let _ = std::fs::remove_dir_all(&stage);
    std::fs::create_dir_all(&stage).with_context(|| format!("cannot create {}", stage.display()))?;
    let stage_guard = RemoveOnDrop(Some(stage.clone()));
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
    let folders = wsnav_run::fleet::folder_names(&logs);
    let duplicates = pool.install(|| wsnav_run::fleet::duplicates(&logs));
    let plans: Vec<Plan> = pool.install(|| {
        logs.par_iter()
            .zip(folders.par_iter())
            .zip(duplicates.par_iter())
            .map(|((p, folder), dup)| plan(args, p, folder, dup.map(|i| logs[i].clone())))
            .collect()
    });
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
                let mut warm: Option<WarmChain> = None;
                for plan in chain {
                    let done = run_log(args, &stage, plan, &mut warm);
                    let n: u64 = done.report.as_ref().map_or(0, RunReport::messages);
                    let total = messages.fetch_add(n, Ordering::Relaxed) + n;
                    if let LogStatus::Failed { code, error } = &done.status {
                        failed.fetch_add(1, Ordering::Relaxed);
                        let _guard = warned.lock();
                        bar.println(&format!(
                            "wsnav-cli: {}: failed (exit {code}): {error}",
                            done.plan.path.display()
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
    done.sort_by_key(|d| order.get(d.plan.path.as_path()).copied().unwrap_or(usize::MAX));
    let mut summary = Summary::new(args.gnss_outage.is_some());
    for d in &done {
        summary.push(&LogRun {
            stem: &d.plan.stem,
            folder: &d.plan.folder,
            path: &d.plan.path,
            vehicle: d.plan.vehicle.as_deref(),
            warm_start: &d.warm_start,
            report: d.report.as_ref(),
            status: &d.status,
            warnings: d.warnings,
            wall_s: d.wall_s,
        });
    }
    let write = |name: &str, bytes: &[u8]| -> anyhow::Result<()> {
        wsnav_run::output::write_file(&stage.join(name), bytes).map_err(anyhow::Error::from)
    };
    write("summary.csv", &summary.csv_bytes())?;
    let vehicles = summary.vehicles();
    if vehicles.rows() > 0 {
        write("vehicles.csv", &vehicles.csv_bytes())?;
    }
    let title = out_dir
        .file_name()
        .map_or_else(|| out_dir.display().to_string(), |n| n.to_string_lossy().into_owned());
    write("index.html", wsnav_cli::report::fleet_page(&summary, &vehicles, &title).render().as_bytes())?;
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
            let path = stage.join(name);
            let file =
                std::fs::File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            wsnav_cli::fleet::write_parquet(table, file, &metadata)
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        }
    }
    // The whole set into place: the old one (if any) out, the new one in, the old one removed.
    let old = stage.with_extension("old");
    if out_dir.exists() {
        std::fs::rename(&out_dir, &old)
            .with_context(|| format!("cannot move the previous --out-dir {} aside", out_dir.display()))?;
    }
    std::fs::rename(&stage, &out_dir)
        .with_context(|| format!("cannot move the run into {}", out_dir.display()))?;
    drop(stage_guard);
    let _ = std::fs::remove_dir_all(&old);
    let wall = started.elapsed().as_secs_f64();
    let total_messages = messages.load(Ordering::Relaxed);
    let failed = failed.load(Ordering::Relaxed);
    let dups = done.iter().filter(|d| matches!(d.status, LogStatus::Duplicate { .. })).count();
    let log_s: f64 = done.iter().filter_map(|d| d.report.as_ref()?.duration_s()).sum::<f64>().max(0.0);
    let dup_text = match dups {
        0 => String::new(),
        1 => ", 1 duplicate".to_owned(),
        n => format!(", {n} duplicates"),
    };
    println!(
        "fleet: {} logs ({} ok, {failed} failed{dup_text}), {total_messages} messages, {:.0} s of logs in {wall:.2} s on {jobs} jobs ({:.0} messages/s, {:.0}x real time)",
        done.len(),
        done.len() - failed - dups,
        log_s,
        total_messages as f64 / wall.max(1e-9),
        log_s / wall.max(1e-9),
    );
    println!("summary: {} ({} rows)", out_dir.join("summary.csv").display(), summary.rows());
    if vehicles.rows() > 0 {
        println!(
            "vehicles: {} ({} rows: per vehicle and filter)",
            out_dir.join("vehicles.csv").display(),
            vehicles.rows()
        );
    }
    match summary.verdict() {
        Some(v) => println!("verdict: {v}"),
        None => {
            println!("verdict: none (give --gnss-outage START:END: only an outage tells the filters apart)");
        }
    }
    for (vehicle, v) in summary.vehicle_verdicts() {
        if let Some(v) = v {
            println!("  {vehicle}: {v}");
        }
    }
    println!("report: {} (open it in a browser)", out_dir.join("index.html").display());
    for d in &done {
        if d.plan.folder != d.plan.stem {
            println!(
                "folder: {} for {} (its stem '{}' is not a safe folder name, or another log's)",
                out_dir.join(&d.plan.folder).display(),
                d.plan.path.display(),
                d.plan.stem
            );
        }
        match &d.status {
            LogStatus::Failed { code, error } => {
                println!("failed: {} (exit {code}): {error}", d.plan.path.display());
            }
            LogStatus::Duplicate { of } => {
                println!(
                    "duplicate: {} has the content of {}: counted once",
                    d.plan.path.display(),
                    of.display()
                );
            }
            LogStatus::Ok => {}
        }
    }
    if failed > 0 {
        let code = done
            .iter()
            .filter_map(|d| match d.status {
                LogStatus::Failed { code, .. } => Some(code),
                _ => None,
            })
            .max()
            .unwrap_or(1);
        return Err(FleetFailed { code, failed, total: done.len() }.into());
    }
    Ok(())
}

/// Removes a folder when dropped, unless taken.
struct RemoveOnDrop(Option<PathBuf>);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        if let Some(p) = self.0.take()
            && p.exists()
        {
            let _ = std::fs::remove_dir_all(p);
        }
    }
}

/// Resolve a log's config and find its vehicle and start time.
fn plan(args: &Args, path: &Path, folder: &str, duplicate_of: Option<PathBuf>) -> Plan {
    let stem = wsnav_run::fleet::stem_of(path);
    let explicit = args.config.clone().map(ConfigSource::File);
    let config = resolve_config(Some(path), explicit.as_ref()).map_err(|e| e.to_string());
    let vehicle = config.as_ref().ok().and_then(|(c, _)| vehicle_of(path, c.filter.vehicle.id.as_str()));
    let mut start_ns = None;
    if args.fleet.calibration_dir.is_some()
        && let Ok((c, _)) = &config
    {
        // The time order of a vehicle's drives: the first log time (from the summary; a log
        // that cannot be opened fails when it runs).
        start_ns = wsnav_io::source::open(path, &c.topics).ok().and_then(|s| s.info().start_log_time_ns);
    }
    Plan {
        path: path.to_path_buf(),
        stem,
        folder: folder.to_owned(),
        duplicate_of,
        config,
        vehicle,
        start_ns,
    }
}

/// Group the plans: one chain per vehicle in time order (with warm starts), else one chain
/// per log; the longest chains first, so that the pool ends together. Duplicates run alone.
fn chains(plans: Vec<Plan>, by_vehicle: bool) -> Vec<Vec<Plan>> {
    let mut chains: Vec<Vec<Plan>> = Vec::new();
    let mut of_vehicle: BTreeMap<String, usize> = BTreeMap::new();
    for p in plans {
        match (by_vehicle && p.duplicate_of.is_none(), p.vehicle.clone()) {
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

/// A vehicle's calibrations so far, per filter, and where each came from (a drive's stem or a
/// calibration file).
type WarmChain = Vec<(FilterKind, Calibration, String)>;

/// Read a vehicle's calibrations from the calibration directory (the filters that have one).
fn read_vehicle(dir: &Path, vehicle: &str) -> anyhow::Result<WarmChain> {
    let mut out = Vec::new();
    for kind in FilterKind::ALL {
        let path = dir.join(calibration_file_name(vehicle, kind));
        if path.is_file() {
            let c = wsnav_io::calibration::read(&path)
                .map_err(|e| super::InputError(anyhow::anyhow!("--calibration-dir: {e}")))?;
            out.push((kind, c, path.display().to_string()));
        }
    }
    Ok(out)
}

/// Run one log into OUT/<folder>/; `warm` is its vehicle's calibrations so far, updated when
/// the log ran through.
fn run_log(args: &Args, out_dir: &Path, plan: Plan, warm: &mut Option<WarmChain>) -> Done {
    let started = Instant::now();
    let mut done =
        Done { plan, warm_start: Vec::new(), report: None, status: LogStatus::Ok, warnings: 0, wall_s: 0.0 };
    if let Some(of) = &done.plan.duplicate_of {
        done.status = LogStatus::Duplicate { of: of.clone() };
        return done;
    }
    let result = (|| -> anyhow::Result<(RunSpec, Args, RunReport)> {
        let (mut config, note) = done.plan.config.clone().map_err(UsageError)?;
        let dir = out_dir.join(&done.plan.folder);
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        if let Some(v) = &done.plan.vehicle
            && config.filter.vehicle.id.as_str().is_empty()
        {
            // The id from the log's metadata: the calibrations carry it.
            config.filter.vehicle.id = wsnav_core::VehicleId::new(v).map_err(|e| {
                UsageError(format!("{}: vehicle id '{v}' from its metadata: {e}", done.plan.path.display()))
            })?;
        }
        let cal_dir = args.fleet.calibration_dir.as_deref();
        let mut warm_start = None;
        if let (Some(v), Some(cal_dir)) = (&done.plan.vehicle, cal_dir) {
            if warm.is_none() {
                let cals = read_vehicle(cal_dir, v)?;
                if !cals.is_empty() {
                    *warm = Some(cals);
                }
            }
            if let Some(cals) = warm.as_ref() {
                done.warm_start = cals.iter().map(|(k, _, from)| (*k, from.clone())).collect();
                warm_start = Some(WarmStart::Given {
                    calibrations: cals.iter().map(|(k, c, _)| (*k, *c)).collect(),
                    from: format!("the vehicle's calibration in --calibration-dir {}", cal_dir.display()),
                });
            }
        }
        let mut a = args.clone();
        a.log = Some(done.plan.path.clone());
        a.fleet = FleetArgs::default();
        a.csv = inside(&dir, "--csv", args.csv.as_ref())?;
        a.out = inside(&dir, "--out", args.out.as_ref())?;
        a.report = inside(&dir, "--report", args.report.as_ref())?;
        a.calibration_out = inside(&dir, "--calibration-out", args.calibration_out.as_ref())?;
        a.events = inside(&dir, "--events", args.events.as_ref())?;
        a.parquet = inside(&dir, "--parquet", args.parquet.as_ref())?;
        let spec =
            super::run::spec_of(&a, Preset { config: Some((config, note)), warm_start, inline: true })?;
        let mut tables = super::run::Tables::of(&a);
        let report = super::run::execute(Context { progress: false }, &spec, &mut tables)?;
        tables.write(&a, &spec, &report)?;
        Ok((spec, a, report))
    })();
    match result {
        Ok((spec, a, mut report)) => {
            done.warnings = report.warnings().len();
            // The report directory and the end of a log cut short, as `run` does them.
            if let Err(e) = super::run::finish(&report, &spec, &a, false, None) {
                done.status = LogStatus::Failed {
                    code: crate::exit_code(&e),
                    error: format!("{e:#}").replace('\n', " "),
                };
            } else if let (Some(v), Some(cal_dir)) =
                (&done.plan.vehicle, args.fleet.calibration_dir.as_deref())
            {
                let cals: WarmChain = report
                    .filters
                    .iter()
                    .filter_map(|f| Some((f.kind(), f.summary.calibration?, done.plan.stem.clone())))
                    .collect();
                for (kind, c, _) in &cals {
                    let file = cal_dir.join(calibration_file_name(v, *kind));
                    let json = wsnav_io::calibration::to_json(c);
                    if let Err(e) = wsnav_run::output::write_file(&file, json.as_bytes()) {
                        done.status = LogStatus::Failed { code: 1, error: format!("--calibration-dir: {e}") };
                    }
                }
                if !cals.is_empty() {
                    // Filters that gave none keep the calibration they had.
                    let mut next = warm.take().unwrap_or_default();
                    for c in cals {
                        next.retain(|(k, ..)| *k != c.0);
                        next.push(c);
                    }
                    *warm = Some(next);
                }
            }
            // The series for the report are written: the summary keeps only the counts, so that
            // a fleet's memory does not grow with its logs' lengths.
            for f in &mut report.filters {
                f.series = None;
            }
            done.report = Some(report);
        }
        Err(e) => {
            done.status =
                LogStatus::Failed { code: crate::exit_code(&e), error: format!("{e:#}").replace('\n', " ") };
        }
    }
    done.wall_s = started.elapsed().as_secs_f64();
    done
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
