//! The run: one reader thread decodes the input (a [`wsnav_io::Source`]) and hands batches of
//! measurements through bounded channels to one thread per filter ([`filter`]); the caller's
//! thread receives what the filters emit and pushes it into the sinks. With
//! [`RunSpec::threads`] false all of it runs on the caller's thread, a batch through every
//! filter in turn, and the sinks get the same calls in the same order.
//!
//! Order: the sinks get every filter's estimates by stamp, equal stamps in filter order, each
//! filter's own order kept ([`crate::sink::columns::merged_order`] is the same rule, for Python's
//! columns). Each filter says after every batch the stamp below which it will emit nothing more
//! (the batch's last stamp; nothing while it smooths), so that estimates are handed on as soon as
//! their order is settled: memory stays flat in log length (a few batches in flight) unless
//! smoothing or series for a report are asked for.
//!
//! Outage window: START and END are seconds from the earliest sensor header stamp (the first
//! measurement the source yields). A negative END counts back from the log's end in
//! header-stamp time, known without a second pass ([`log_end_ns`]).
//!
//! Outputs: before anything is opened for writing, every output is checked against every input
//! and every other output ([`crate::output::OutputPlan`]); each file sink writes a staged file
//! renamed into place once the run is over and the sink finished.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::Instant;

use wsnav_core::Calibration;
use wsnav_core::metrics::GnssOutage;
use wsnav_core::session::{FilterKind, Output, Reference, Session, SessionOptions};
use wsnav_core::tyre::TyreConfig;
use wsnav_io::clock::{OffsetOptions, SpeedSeries, estimate_offset};
use wsnav_io::recording::Alignment;
use wsnav_io::source::{Diagnostics, LogInfo, OpenOptions, Sensor, SourceItem};
use wsnav_io::truth::TruthReader;
use wsnav_io::{Source, SourceEvent};

use crate::error::{MissingSensor, RunError};
use crate::output::OutputPlan;
use crate::report::{FilterReport, RunReport};
use crate::sink::calibration::CalibrationSink;
use crate::sink::csv::CsvSink;
use crate::sink::events::EventsSink;
use crate::sink::series::SeriesSink;
use crate::sink::{Sink, SinkError, SinkEstimate};
use crate::spec::{Input, RunSpec, TruthInput, WarmStart, calibration_path};

mod filter;

use filter::{Emitted, FilterThread, TruthFeed, sensor_slot};

/// Measurements per batch handed from the reader to the filters.
pub const BATCH: usize = 4096;
/// Batches in flight per filter.
const IN_FLIGHT: usize = 8;
/// Skipped messages named (all are counted).
const KEPT_SKIPS: usize = 10;

/// Progress reports from the reader.
pub trait Progress: Send {
    /// The run starts: `total` messages when the input knows (0 otherwise).
    fn start(&mut self, _total: u64) {}
    /// Messages read so far, about every [`BATCH`].
    fn update(&mut self, read: u64);
    /// Reading is over.
    fn finish(&mut self);
}

/// No progress reports.
#[derive(Debug, Clone, Copy)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn update(&mut self, _read: u64) {}
    fn finish(&mut self) {}
}

/// An opened input.
pub struct Opened<'a> {
    /// The measurements.
    pub source: Box<dyn Source + 'a>,
    /// How the wheels were put on the GNSS clock, when they were.
    pub alignment: Option<Alignment>,
    /// The log's end in header-stamp time, when the input knows it better than its channels'
    /// last log times (a drive read from a log carries that log's).
    pub end_ns: Option<i64>,
}

impl core::fmt::Debug for Opened<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Opened").field("info", self.source.info()).finish_non_exhaustive()
    }
}

/// Open the spec's input: an MCAP log (moved onto its GNSS clock with a time offset), or text
/// logs (a candump + NMEA pair put on the NMEA clock).
pub fn open_input(spec: &RunSpec) -> Result<Opened<'static>, RunError> {
    let radius = spec.config.filter.vehicle.wheel_radius_m;
    match &spec.input {
        Input::TextLogs { can, nmea } => {
            if can.is_none() && nmea.is_none() {
                return Err(RunError::Usage(
                    "no input: give an MCAP log, or --can FILE.log and/or --nmea FILE.nmea".into(),
                ));
            }
            if can.is_some() && spec.config.topics.can.is_none() {
                return Err(RunError::Usage(
                    "--can needs a [can] table in --config (dbc, rear_left, rear_right; see docs/cli.md)"
                        .into(),
                ));
            }
            if spec.time_offset.is_some() && !(can.is_some() && nmea.is_some()) {
                return Err(RunError::Usage(
                    "--time-offset with text logs needs both --can and --nmea (two clocks)".into(),
                ));
            }
            let (source, alignment) = wsnav_io::text_logs::open_text_logs(
                can.as_deref(),
                nmea.as_deref(),
                &spec.config.topics,
                spec.time_offset.unwrap_or_default(),
                radius,
                spec.config.filter.tuning.gnss_position_sigma_m,
            )
            .map_err(RunError::Source)?;
            Ok(Opened { source: Box::new(source), alignment, end_ns: None })
        }
        Input::Log(log) => match spec.time_offset {
            None => {
                let options = OpenOptions::new().prefetch(spec.prefetch);
                let source = wsnav_io::source::open_with(log, &spec.config.topics, &options)
                    .map_err(RunError::Source)?;
                Ok(Opened { source, alignment: None, end_ns: None })
            }
            Some(offset) => {
                let (source, alignment) =
                    wsnav_io::aligned::open_aligned(log, &spec.config.topics, offset, radius)
                        .map_err(RunError::Source)?;
                Ok(Opened { source: Box::new(source), alignment: Some(alignment), end_ns: None })
            }
        },
        Input::Memory { name } => {
            Err(RunError::Usage(format!("{name}: measurements in memory are run with run_source, not run")))
        }
    }
}

/// True when the input has a gyro channel.
pub fn has_gyro(info: &LogInfo) -> bool {
    info.channel_of(Sensor::Imu).is_some()
}

/// Check that the input has what the filters need. A missing sensor is named with what the log
/// has instead: channels of its type in another encoding than CDR, channels refused for their
/// schema's layout.
fn check_sensors(info: &LogInfo, diagnostics: &Diagnostics, kinds: &[FilterKind]) -> Result<(), RunError> {
    let channels: Vec<String> =
        info.channels.iter().map(|c| format!("{} ({})", c.topic, c.schema_name)).collect();
    let refused = |sensor: Sensor| -> Vec<String> {
        let mut why: Vec<String> = info
            .channels
            .iter()
            .filter(|c| c.message_type().is_some_and(|k| sensor.accepts(k)) && c.message_encoding != "cdr")
            .map(|c| {
                format!(
                    "{} is {} but its messages are encoded as '{}', not CDR (wsnav reads ROS 2 CDR messages)",
                    c.topic, c.schema_name, c.message_encoding
                )
            })
            .collect();
        why.extend(
            diagnostics
                .refused_channels
                .iter()
                .filter(|r| r.sensor == sensor)
                .map(|r| format!("{} ({}) is refused: {}", r.topic, r.schema_name, r.why)),
        );
        why
    };
    let missing = |what: &str, sensor: Sensor, needed_by: Vec<FilterKind>| match &info.scan_error {
        // A damaged file: the channel may be in the part that could not be read.
        Some(e) => RunError::Source(wsnav_io::Error::Corrupt {
            file: info.file.clone(),
            offset: None,
            what: format!("reading stopped {e}, before a {what} channel was found"),
        }),
        None => RunError::MissingSensor(Box::new(MissingSensor {
            file: info.file.clone(),
            sensor: what.to_owned(),
            needed_by,
            refused: refused(sensor),
            channels: channels.clone(),
            hint: None,
        })),
    };
    if info.channel_of(Sensor::Wheels).is_none() {
        return Err(missing("wheel (wheels: sensor_msgs/msg/JointState)", Sensor::Wheels, Vec::new()));
    }
    if info.channel_of(Sensor::GnssFix).is_none() {
        return Err(missing("GNSS fix (gnss_fix: sensor_msgs/msg/NavSatFix)", Sensor::GnssFix, Vec::new()));
    }
    let gyro: Vec<FilterKind> = kinds.iter().copied().filter(|k| k.uses_gyro()).collect();
    if !gyro.is_empty() && info.channel_of(Sensor::Imu).is_none() {
        return Err(missing("IMU (imu: sensor_msgs/msg/Imu)", Sensor::Imu, gyro));
    }
    Ok(())
}

/// The log end in header-stamp time without a second pass: the last log time of the sensor
/// channels (from the summary, or from the scan of an unindexed file) plus the offset between
/// the first measurement's header stamp and its log time.
pub fn log_end_ns(info: &LogInfo, first: &SourceItem) -> i64 {
    let end_log = info
        .channels
        .iter()
        .filter(|c| c.sensor.is_some())
        .filter_map(|c| c.last_log_time_ns)
        .max()
        .or(info.end_log_time_ns)
        .unwrap_or(first.log_time_ns);
    let offset = first.measurement.stamp_ns - first.log_time_ns as i64;
    (end_log as i64).saturating_add(offset)
}

/// Run `spec`, pushing every estimate into `sinks` (and the files of `spec.outputs`) on the
/// caller's thread.
///
/// Returns the report even when the log ended in a fatal read error ([`RunReport::fatal`]) or
/// an output failed at the end ([`RunReport::output_errors`]); `Err` for problems before the
/// first estimate could be written (nothing is then written), a truth file that breaks off, or
/// a sink failing while the run goes on.
pub fn run(
    spec: &RunSpec,
    sinks: &mut [&mut dyn Sink],
    progress: &mut dyn Progress,
) -> Result<RunReport, RunError> {
    let opened = open_input(spec)?;
    run_source(spec, opened, sinks, progress)
}

/// The filters for `spec` on the opened input (the default ones decided by its gyro).
pub fn kinds_for(spec: &RunSpec, info: &LogInfo) -> Vec<FilterKind> {
    spec.filters.kinds(has_gyro(info))
}

/// Warm-start calibrations per filter, in `kinds` order.
fn warm_starts(spec: &RunSpec, kinds: &[FilterKind]) -> Result<(Vec<Option<Calibration>>, String), RunError> {
    match &spec.warm_start {
        WarmStart::None => Ok((vec![None; kinds.len()], String::new())),
        WarmStart::Given { calibrations, from } => Ok((
            kinds.iter().map(|k| calibrations.iter().find(|(kind, _)| kind == k).map(|(_, c)| *c)).collect(),
            from.clone(),
        )),
        WarmStart::File(file) => {
            let mut out = Vec::new();
            for &k in kinds {
                let path = calibration_path(file, k, kinds);
                let c = wsnav_io::calibration::read(&path).map_err(|error| RunError::Calibration {
                    option: "--calibration-in".into(),
                    kind: k,
                    error: Box::new(error),
                })?;
                out.push(Some(c));
            }
            Ok((out, format!("--calibration-in {}", file.display())))
        }
    }
}

/// The plan of a run's files: inputs, then outputs.
fn plan(spec: &RunSpec, kinds: &[FilterKind], info: &LogInfo) -> OutputPlan {
    let mut plan = OutputPlan::new();
    for (option, path) in spec.input.files() {
        plan.input(option, path);
    }
    if spec.input.files().is_empty() && !info.file.as_os_str().is_empty() && info.file.exists() {
        plan.input("the input", &info.file);
    }
    if let Some(TruthInput::File(p)) = &spec.truth {
        plan.input("--truth", p);
    }
    if let Some(p) = &spec.config_source.used {
        plan.input("--config", p);
    }
    if let Some(p) = &spec.config_source.unused {
        plan.input("the config beside the log", p);
    }
    if let Some(can) = &spec.config.topics.can {
        plan.input("the [can] DBC", &can.dbc);
    }
    if let WarmStart::File(file) = &spec.warm_start {
        for &k in kinds {
            plan.input("--calibration-in", &calibration_path(file, k, kinds));
        }
    }
    let o = &spec.outputs;
    if let Some(p) = &o.csv {
        plan.output("--csv", p);
    }
    if let Some(p) = &o.foxglove {
        plan.output("--out", p);
    }
    if let Some(p) = &o.events {
        plan.output("--events", p);
    }
    if let Some(file) = &o.calibration {
        for &k in kinds {
            plan.output("--calibration-out", &calibration_path(file, k, kinds));
        }
    }
    for (option, p) in &o.others {
        plan.output(option, p);
    }
    plan
}

/// The engine's own file sinks, from `spec.outputs`.
#[derive(Debug)]
enum FileSink {
    Csv(CsvSink),
    #[cfg(feature = "write")]
    Foxglove(Box<crate::sink::foxglove::FoxgloveSink>),
    Events(EventsSink),
    Calibration(CalibrationSink),
}

impl FileSink {
    fn sink(&mut self) -> &mut dyn Sink {
        match self {
            Self::Csv(s) => s,
            #[cfg(feature = "write")]
            Self::Foxglove(s) => &mut **s,
            Self::Events(s) => s,
            Self::Calibration(s) => s,
        }
    }

    /// The option of the sink's file.
    fn option(&self) -> &'static str {
        match self {
            Self::Csv(_) => "--csv",
            #[cfg(feature = "write")]
            Self::Foxglove(_) => "--out",
            Self::Events(_) => "--events",
            Self::Calibration(_) => "--calibration-out",
        }
    }

    /// Rename the sink's files into place: the calibration files with their filters.
    fn commit(self) -> Result<Vec<(PathBuf, FilterKind)>, crate::output::OutputError> {
        match self {
            Self::Csv(s) => s.commit().map(|()| Vec::new()),
            #[cfg(feature = "write")]
            Self::Foxglove(s) => s.commit().map(|()| Vec::new()),
            Self::Events(s) => s.commit().map(|()| Vec::new()),
            Self::Calibration(s) => s.commit(),
        }
    }
}

fn file_sinks(spec: &RunSpec, kinds: &[FilterKind]) -> Result<Vec<(FileSink, Option<PathBuf>)>, RunError> {
    let o = &spec.outputs;
    let mut out = Vec::new();
    if let Some(p) = &o.csv {
        out.push((FileSink::Csv(CsvSink::create(p, kinds, spec.smooth)?), Some(p.clone())));
    }
    if let Some(p) = &o.foxglove {
        #[cfg(feature = "write")]
        out.push((
            FileSink::Foxglove(Box::new(
                crate::sink::foxglove::FoxgloveSink::create(p).map_err(RunError::Sink)?,
            )),
            Some(p.clone()),
        ));
        #[cfg(not(feature = "write"))]
        return Err(RunError::Usage(format!(
            "--out {}: this build writes no MCAP (wsnav-run without its `write` feature)",
            p.display()
        )));
    }
    if let Some(p) = &o.events {
        out.push((FileSink::Events(EventsSink::create(p)?), Some(p.clone())));
    }
    if let Some(p) = &o.calibration {
        out.push((FileSink::Calibration(CalibrationSink::new(p, kinds)), None));
    }
    Ok(out)
}

type Batch = Arc<Vec<SourceItem>>;

/// What a filter thread sends: what it emitted, and the stamp below which it emits no more
/// estimates.
struct FromFilter {
    items: Vec<Emitted>,
    watermark: i64,
}

/// Run a batch through a filter: what it emitted, and its watermark.
fn filter_batch(t: &mut FilterThread, batch: &[SourceItem], smoothing: bool) -> FromFilter {
    let mut items = Vec::new();
    for item in batch {
        t.push(item, &mut items);
    }
    let watermark =
        if smoothing { i64::MIN } else { batch.last().map_or(i64::MIN, |i| i.measurement.stamp_ns) };
    FromFilter { items, watermark }
}

/// What a filter emits at its end (a smoothed run's whole series), moved out in batches.
fn tail_batches(tail: Vec<Emitted>) -> impl Iterator<Item = FromFilter> {
    let mut rest = tail.into_iter();
    core::iter::from_fn(move || {
        let items: Vec<Emitted> = rest.by_ref().take(BATCH).collect();
        (!items.is_empty()).then_some(FromFilter { items, watermark: i64::MIN })
    })
}

/// Skipped messages: counts by (topic, reason), and the first [`KEPT_SKIPS`].
struct Skips {
    counts: BTreeMap<(String, String), u64>,
    first: Vec<wsnav_io::source::Skipped>,
}

/// What the reader counted over the run.
struct ReaderOut {
    skips: Skips,
    /// Messages read, per sensor ([`sensor_slot`]).
    read: [u64; 4],
    /// The first and last measurement stamps, ns.
    span_ns: Option<(i64, i64)>,
    /// The read error that ended the log early.
    fatal: Option<wsnav_io::Error>,
    diagnostics: Diagnostics,
    /// The GNSS latency on the log's one clock (MCAP logs only).
    latency: Option<Result<wsnav_io::clock::OffsetEstimate, wsnav_io::clock::ClockError>>,
}

/// The reading side of a run: the source's measurements in batches of [`BATCH`], counted.
struct Reader<'s, 'p> {
    source: Box<dyn Source + 's>,
    batch: Vec<SourceItem>,
    speeds: Option<SpeedSeries>,
    skips: Skips,
    fatal: Option<wsnav_io::Error>,
    read: [u64; 4],
    span: Option<(i64, i64)>,
    count: u64,
    done: bool,
    progress: &'p mut dyn Progress,
}

impl<'s, 'p> Reader<'s, 'p> {
    fn new(
        source: Box<dyn Source + 's>,
        batch: Vec<SourceItem>,
        mut speeds: Option<SpeedSeries>,
        skips: Skips,
        fatal: Option<wsnav_io::Error>,
        progress: &'p mut dyn Progress,
    ) -> Self {
        if let Some(s) = speeds.as_mut() {
            for i in &batch {
                s.push(&i.measurement);
            }
        }
        let mut read = [0u64; 4];
        let mut span = None;
        for item in &batch {
            read[sensor_slot(item.sensor)] += 1;
            span = Some((item.measurement.stamp_ns, item.measurement.stamp_ns));
        }
        let count = batch.len() as u64;
        Self { source, batch, speeds, skips, fatal, read, span, count, done: false, progress }
    }

    /// The next batch (the last one may be short), `None` at the end or after a fatal error.
    fn next_batch(&mut self) -> Option<Vec<SourceItem>> {
        if self.done {
            return None;
        }
        if self.fatal.is_none() {
            for event in self.source.by_ref() {
                match event {
                    Ok(SourceEvent::Measurement(item)) => {
                        if let Some(s) = self.speeds.as_mut() {
                            s.push(&item.measurement);
                        }
                        self.read[sensor_slot(item.sensor)] += 1;
                        let t = item.measurement.stamp_ns;
                        self.span = Some(self.span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
                        self.batch.push(item);
                        self.count += 1;
                        if self.batch.len() == BATCH {
                            self.progress.update(self.count);
                            return Some(core::mem::replace(&mut self.batch, Vec::with_capacity(BATCH)));
                        }
                    }
                    Ok(SourceEvent::Skipped(s)) => {
                        note_skip(&mut self.skips.counts, &mut self.skips.first, s);
                    }
                    Err(e) => {
                        self.fatal = Some(e);
                        break;
                    }
                }
            }
        }
        self.done = true;
        self.progress.finish();
        let last = core::mem::take(&mut self.batch);
        (!last.is_empty()).then_some(last)
    }

    fn finish(self) -> ReaderOut {
        if !self.done {
            self.progress.finish();
        }
        ReaderOut {
            latency: self.speeds.map(|s| estimate_offset(&s, &s, &OffsetOptions::one_clock())),
            diagnostics: self.source.diagnostics(),
            skips: self.skips,
            read: self.read,
            span_ns: self.span,
            fatal: self.fatal,
        }
    }
}

/// A run on the caller's thread ([`RunSpec::threads`] false): a filter's next output, when
/// none is pending, reads the next batch and runs it through every filter in turn.
struct Inline<'s, 'p> {
    reader: Reader<'s, 'p>,
    filters: Vec<FilterThread>,
    pending: Vec<VecDeque<FromFilter>>,
    outcomes: Vec<Result<FilterReport, wsnav_io::Error>>,
    smoothing: bool,
    done: bool,
}

impl Inline<'_, '_> {
    fn step(&mut self) {
        if let Some(batch) = self.reader.next_batch() {
            for (t, p) in self.filters.iter_mut().zip(&mut self.pending) {
                p.push_back(filter_batch(t, &batch, self.smoothing));
            }
        } else {
            for (t, p) in self.filters.drain(..).zip(&mut self.pending) {
                let (outcome, tail) = t.finish();
                p.extend(tail_batches(tail));
                self.outcomes.push(outcome);
            }
            self.done = true;
        }
    }

    /// Filter `i`'s next output, `None` once it is done.
    fn recv(&mut self, i: usize) -> Option<FromFilter> {
        while self.pending[i].is_empty() && !self.done {
            self.step();
        }
        self.pending[i].pop_front()
    }

    /// Read and run to the end (nothing is left when the dispatch has taken every output).
    fn finish(mut self) -> (ReaderOut, Vec<Result<FilterReport, wsnav_io::Error>>) {
        while !self.done {
            self.step();
        }
        (self.reader.finish(), self.outcomes)
    }
}

/// Run `spec` on an opened input (see [`run`]).
///
/// # Panics
/// When a reader or filter thread panicked (a bug).
#[allow(clippy::too_many_lines)]
pub fn run_source(
    spec: &RunSpec,
    opened: Opened<'_>,
    sinks: &mut [&mut dyn Sink],
    progress: &mut dyn Progress,
) -> Result<RunReport, RunError> {
    let started = Instant::now();
    let Opened { mut source, alignment, end_ns } = opened;
    let info = source.info().clone();
    let mut report = RunReport::new(spec, info.clone());
    report.alignment.clone_from(&alignment);
    if let Input::TextLogs { can: Some(_), nmea: None } = &spec.input
        && info.channel_of(Sensor::GnssFix).is_none()
    {
        return Err(RunError::MissingSensor(Box::new(MissingSensor {
            file: info.file.clone(),
            sensor: String::new(),
            needed_by: Vec::new(),
            refused: Vec::new(),
            channels: Vec::new(),
            hint: Some(
                "a candump log alone has no GNSS, and the filters need GNSS fixes to start: give --nmea FILE",
            ),
        })));
    }
    let kinds = kinds_for(spec, &info);
    check_sensors(&info, &source.diagnostics(), &kinds)?;
    plan(spec, &kinds, &info).check()?;
    let (warm, warm_from) = warm_starts(spec, &kinds)?;
    // The GNSS latency on the log's one clock (after a given offset: what is left of it).
    let speeds = matches!(spec.input, Input::Log(_))
        .then(|| SpeedSeries::new(spec.config.filter.vehicle.wheel_radius_m));
    let mut skipped: BTreeMap<(String, String), u64> = BTreeMap::new();
    let mut skipped_first = Vec::new();
    let mut fatal = None;
    // Read up to the first measurement: it fixes the outage window.
    let mut first_batch = Vec::with_capacity(BATCH);
    for event in source.by_ref() {
        match event {
            Ok(SourceEvent::Measurement(item)) => {
                first_batch.push(item);
                break;
            }
            Ok(SourceEvent::Skipped(s)) => note_skip(&mut skipped, &mut skipped_first, s),
            Err(e) => {
                fatal = Some(e);
                break;
            }
        }
    }
    let outage = match (spec.outage, first_batch.first()) {
        (Some(o), Some(first)) => {
            let start = first.measurement.stamp_ns;
            let end = end_ns.unwrap_or_else(|| log_end_ns(&info, first));
            let span =
                || format!("the log spans 0..{:.1} s from its first stamp", (end - start) as f64 * 1e-9);
            if let Some(why) = o.negative_start() {
                return Err(RunError::Outage {
                    start_s: o.start_s,
                    end_s: o.end_s,
                    why: format!("{why}; {}", span()),
                });
            }
            Some(GnssOutage::within_log(start, end, o.start_s, o.end_s).map_err(|e| {
                let mut why = e.to_string();
                if !why.contains("spans") {
                    why = format!("{why} ({})", span());
                }
                RunError::Outage { start_s: o.start_s, end_s: o.end_s, why }
            })?)
        }
        _ => None,
    };
    if spec.smooth && spec.scalar != wsnav_core::session::Scalar::F64 {
        return Err(RunError::Usage(format!("smoothing runs in f64 only, not in {}", spec.scalar.name())));
    }
    let reference = if spec.truth.is_some() { Reference::Truth } else { Reference::Gnss };
    let options = SessionOptions {
        outage,
        output_period_ns: spec.config.output_period_ns(),
        reference,
        warm_start: None,
    };
    let topics: [Arc<str>; 4] =
        Sensor::ALL.map(|s| Arc::from(info.channel_of(s).map_or("", |c| c.topic.as_str())));
    let mut threads = Vec::new();
    for (i, &kind) in kinds.iter().enumerate() {
        let warm_start = warm.get(i).copied().flatten();
        let mut session =
            Session::new_in(kind, spec.scalar, spec.config.filter, SessionOptions { warm_start, ..options })
                .map_err(|error| match warm_start {
                    Some(c) => RunError::WarmStart(Box::new(crate::error::WarmStartRefused {
                        from: warm_from.clone(),
                        kind,
                        calibration_vehicle: c.vehicle.to_string(),
                        vehicle: spec.config.filter.vehicle.id.to_string(),
                        error,
                    })),
                    None => RunError::Filter { kind, error },
                })?;
        if spec.smooth {
            session.enable_smoothing();
        }
        if spec.tyre_events {
            session.enable_tyre_monitor(TyreConfig::default());
        }
        let truth = match &spec.truth {
            Some(TruthInput::File(p)) => Some(TruthFeed::File(Box::new(
                TruthReader::open(p, spec.config.filter.origin).map_err(RunError::Truth)?.peekable(),
            ))),
            Some(TruthInput::Rows(rows)) => Some(TruthFeed::Rows { rows: Arc::clone(rows), next: 0 }),
            None => None,
        };
        threads.push(FilterThread::new(
            session,
            topics.clone(),
            truth,
            spec.collect_series,
            spec.smooth,
            outage,
        ));
    }
    // Every check passed: the outputs may be opened now.
    let mut files = file_sinks(spec, &kinds)?;
    let mut series = spec.collect_series.then(SeriesSink::default);
    let total: u64 =
        info.channels.iter().filter(|c| c.sensor.is_some()).filter_map(|c| c.message_count).sum();
    progress.start(total);
    let smoothing = spec.smooth;
    let mut reader = Reader::new(
        source,
        first_batch,
        speeds,
        Skips { counts: skipped, first: skipped_first },
        fatal,
        progress,
    );
    // The caller's thread: what the filters emit, in order, into the sinks.
    let mut all: Vec<&mut dyn Sink> = Vec::new();
    for (f, _) in &mut files {
        all.push(f.sink());
    }
    if let Some(s) = series.as_mut() {
        all.push(s);
    }
    for s in sinks.iter_mut() {
        all.push(&mut **s);
    }
    let result = if spec.threads {
        std::thread::scope(|scope| {
            let mut batch_txs: Vec<SyncSender<Batch>> = Vec::new();
            let mut out_rxs: Vec<Receiver<FromFilter>> = Vec::new();
            let mut handles = Vec::new();
            for mut t in threads {
                let (btx, brx) = sync_channel::<Batch>(IN_FLIGHT);
                let (otx, orx) = sync_channel::<FromFilter>(IN_FLIGHT);
                batch_txs.push(btx);
                out_rxs.push(orx);
                let name = format!("filter-{}", t.kind_name());
                handles.push(
                    std::thread::Builder::new()
                        .name(name)
                        .spawn_scoped(scope, move || {
                            for batch in brx {
                                if otx.send(filter_batch(&mut t, &batch, smoothing)).is_err() {
                                    break;
                                }
                            }
                            let (outcome, tail) = t.finish();
                            for m in tail_batches(tail) {
                                if otx.send(m).is_err() {
                                    break;
                                }
                            }
                            outcome
                        })
                        .expect("spawn a filter thread"),
                );
            }
            let reading = std::thread::Builder::new()
                .name("reader".into())
                .spawn_scoped(scope, move || {
                    while let Some(batch) = reader.next_batch() {
                        let b = Arc::new(batch);
                        if !batch_txs.iter().all(|tx| tx.send(Arc::clone(&b)).is_ok()) {
                            break;
                        }
                    }
                    reader.finish()
                })
                .expect("spawn the reader thread");
            let sink_error = dispatch(|i| out_rxs[i].recv().ok(), &kinds, &mut all);
            let reader_out = reading.join().expect("reader thread panicked");
            let filters: Vec<Result<FilterReport, wsnav_io::Error>> =
                handles.into_iter().map(|h| h.join().expect("filter thread panicked")).collect();
            (reader_out, filters, sink_error)
        })
    } else {
        // One thread: when the dispatch wants a filter's next output and none is pending, the
        // next batch is read and run through every filter in turn. Each filter hands the
        // dispatch the same outputs in the same order as on its thread, and the dispatch's
        // order depends on nothing else: the same results, bit for bit.
        let pending = threads.iter().map(|_| VecDeque::new()).collect();
        let mut inline =
            Inline { reader, filters: threads, pending, outcomes: Vec::new(), smoothing, done: false };
        let sink_error = dispatch(|i| inline.recv(i), &kinds, &mut all);
        let (reader_out, filters) = inline.finish();
        (reader_out, filters, sink_error)
    };
    let (reader_out, filters, sink_error) = result;
    if let Some(e) = sink_error {
        return Err(RunError::Sink(e));
    }
    for f in filters {
        report.filters.push(f.map_err(RunError::Truth)?);
    }
    if let Some(s) = series {
        for (kind, estimates, errors) in s.by_filter {
            if let Some(r) = report.filters.iter_mut().find(|f| f.kind() == kind)
                && let Some(series) = r.series.as_mut()
            {
                series.estimates = estimates;
                series.errors = errors;
            }
        }
    }
    let ReaderOut { skips, read, span_ns, fatal, diagnostics, latency } = reader_out;
    report.read =
        Sensor::ALL.iter().map(|&s| (s.name(), read[sensor_slot(s)])).filter(|(_, n)| *n > 0).collect();
    report.skipped = skips.counts;
    report.skipped_first = skips.first;
    report.diagnostics = diagnostics;
    report.span_ns = span_ns;
    report.outage = outage;
    report.fatal = fatal;
    report.latency = latency;
    report.elapsed_s = started.elapsed().as_secs_f64();
    if let Some(m) = misconfigured(&report) {
        return Err(RunError::Misconfigured(Box::new(m)));
    }
    // The end: each sink finishes; the files of those that did are renamed into place.
    for s in sinks.iter_mut() {
        if let Err(e) = s.finish(&report) {
            report.output_errors.push(e);
        }
    }
    for (mut f, path) in files {
        let option = f.option();
        match f.sink().finish(&report) {
            Ok(()) => match f.commit() {
                Ok(written) => {
                    report.written.extend(path.map(|p| (option, p, None)));
                    report.written.extend(written.into_iter().map(|(p, k)| (option, p, Some(k))));
                }
                Err(e) => report.output_errors.push(crate::sink::staged_error(e)),
            },
            Err(e) => report.output_errors.push(e),
        }
    }
    Ok(report)
}

/// The first filter's finding that the configuration cannot be this car's, in words.
fn misconfigured(report: &RunReport) -> Option<crate::error::Misconfigured> {
    let t0 = report.span_ns.map_or(0, |s| s.0);
    report.filters.iter().find_map(|f| {
        let finding = f.summary.findings.error()?;
        let d = crate::finding::Described { finding: &finding, wiring: &report.wiring };
        Some(crate::error::Misconfigured {
            input: report.input.clone(),
            filter: f.kind(),
            finding,
            key: d.key(),
            text: d.to_string(),
            at_s: crate::report::secs(f.misconfigured_at_ns.unwrap_or(t0), t0),
        })
    })
}

/// Receive what the filters emit (`recv(i)`: filter `i`'s next output, `None` once it is done),
/// round robin in filter order (a fixed order: the result does not depend on the threads'
/// timing), and hand it to the sinks: errors and events as they come, estimates by stamp
/// (equal stamps in filter order) once no filter can emit an earlier one. The first sink error
/// stops the handing on (the filters run to their end).
fn dispatch(
    mut recv: impl FnMut(usize) -> Option<FromFilter>,
    kinds: &[FilterKind],
    sinks: &mut [&mut dyn Sink],
) -> Option<SinkError> {
    let n = kinds.len();
    let mut queues: Vec<VecDeque<(Output, Option<Output>)>> = vec![VecDeque::new(); n];
    let mut watermark = vec![i64::MIN; n];
    let mut open = vec![true; n];
    let mut error: Option<SinkError> = None;
    let mut each = |f: &mut dyn FnMut(&mut dyn Sink) -> Result<(), SinkError>,
                    error: &mut Option<SinkError>| {
        if error.is_some() {
            return;
        }
        for s in sinks.iter_mut() {
            if let Err(e) = f(&mut **s) {
                *error = Some(e);
                return;
            }
        }
    };
    while open.iter().any(|&o| o) {
        for i in 0..n {
            if !open[i] {
                continue;
            }
            if let Some(FromFilter { items, watermark: w }) = recv(i) {
                for item in items {
                    match item {
                        Emitted::Estimate { output, forward } => queues[i].push_back((output, forward)),
                        Emitted::Error(e) => each(&mut |s| s.pose_error(kinds[i], &e), &mut error),
                        Emitted::Event(e) => each(&mut |s| s.tyre_event(kinds[i], &e), &mut error),
                    }
                }
                watermark[i] = watermark[i].max(w);
            } else {
                open[i] = false;
                watermark[i] = i64::MAX;
            }
            // Hand on every estimate whose place is settled.
            loop {
                let head = (0..n)
                    .filter_map(|f| queues[f].front().map(|(o, _)| (o.estimate.stamp_ns, f)))
                    .min_by_key(|&(t, f)| (t, f));
                let Some((t, f)) = head else { break };
                let settled = (0..n).all(|g| {
                    g == f || !queues[g].is_empty() || t < watermark[g] || (t == watermark[g] && f < g)
                });
                if !settled {
                    break;
                }
                let Some((output, forward)) = queues[f].pop_front() else { break };
                let e = SinkEstimate { kind: kinds[f], output: &output, forward: forward.as_ref() };
                each(&mut |s| s.estimate(&e), &mut error);
            }
        }
    }
    error
}

/// Count a skipped message by (topic, reason) and keep the first [`KEPT_SKIPS`].
fn note_skip(
    skipped: &mut BTreeMap<(String, String), u64>,
    first: &mut Vec<wsnav_io::source::Skipped>,
    s: wsnav_io::source::Skipped,
) {
    *skipped.entry((s.topic.to_string(), s.reason.summary().to_owned())).or_default() += 1;
    if first.len() < KEPT_SKIPS {
        first.push(s);
    }
}
