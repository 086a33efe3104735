//! The `run` command's threads and sinks around one [`Session`] per filter.
//!
//! One reader thread decompresses and decodes (a [`wsnav_io::Source`], opened by
//! [`wsnav_io::source::open`]) and hands batches of measurements through bounded channels to one
//! thread per filter; the caller's thread receives the estimates, batch by batch in filter
//! order, and writes them. Memory stays flat in log length
//! (a few batches in flight) unless series for a report are asked for (estimates at the output
//! rate, GNSS fixes and the outage errors).
//!
//! Outage window: START and END are seconds from the earliest sensor header stamp (the first
//! measurement the source yields, as it yields in header-stamp order). A negative END counts
//! back from the log's end in header-stamp time, taken without a second pass as the last log
//! time of the sensor channels (from the summary, or from the scan of an unindexed file) plus
//! the offset between the first measurement's header stamp and its log time.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::Measurement;
use wsnav_core::metrics::{GnssOutage, PoseError};
use wsnav_core::session::{FilterKind, Output, Reference, Session, SessionOptions, Step, Summary, Truth};
use wsnav_core::tyre::{TyreConfig, TyreEvent};
use wsnav_core::{Calibration, Estimate};

use wsnav_io::clock::{ClockError, OffsetEstimate, OffsetOptions, SpeedSeries, estimate_offset};
use wsnav_io::config::RunConfig;
use wsnav_io::recording::{Alignment, TimeOffset};
use wsnav_io::source::{Diagnostics, LogInfo, Sensor, SourceItem};
use wsnav_io::truth::{TruthReader, TruthRow};
use wsnav_io::{Error, Source, SourceEvent};

/// Measurements per batch handed from the reader to the filters.
pub const BATCH: usize = 4096;
/// Batches in flight per filter.
const IN_FLIGHT: usize = 8;
/// Skipped-message warnings kept (all are counted).
const KEPT_WARNINGS: usize = 10;

/// What to run.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// The log.
    pub log: PathBuf,
    /// The filters, in output order.
    /// The filters (at least one).
    pub kinds: Vec<FilterKind>,
    /// Filter, topic and output configuration.
    pub config: RunConfig,
    /// The software GNSS outage, `(start_s, end_s)` (see the module docs).
    pub outage_s: Option<(f64, f64)>,
    /// Ground truth CSV: the outage reference instead of GNSS.
    pub truth: Option<PathBuf>,
    /// Keep series (estimates, GNSS track, errors) for plots.
    pub collect_series: bool,
    /// Per filter (in `kinds` order), the calibration it starts from (a warm start); empty or
    /// `None`: the nominal values.
    pub warm_start: Vec<Option<Calibration>>,
    /// A candump log (wheels, and a yaw rate, through the config's `[can]` DBC mapping)
    /// instead of `log`.
    pub can: Option<PathBuf>,
    /// An NMEA 0183 file (GNSS) instead of `log`, or beside `can`.
    pub nmea: Option<PathBuf>,
    /// Put the wheels on the GNSS clock: `None` keeps an MCAP log's one clock (the GNSS latency is
    /// estimated and reported at the end); a candump + NMEA pair is always aligned (`None` is
    /// `Auto` there).
    pub time_offset: Option<TimeOffset>,
    /// Smooth the log (fixed-interval, [`Session::smooth`]): the estimates come at the end of
    /// the log, smoothed, each with the forward one of its epoch ([`EstimateOut::forward`]).
    pub smooth: bool,
    /// Watch the rear radii for tyre events ([`wsnav_core::tyre`]); they are in
    /// [`FilterOutcome::events`].
    pub tyre_events: bool,
}

impl RunSpec {
    /// A spec for an MCAP log with no text logs and no clock change.
    pub fn mcap(log: PathBuf, kinds: Vec<FilterKind>, config: RunConfig) -> Self {
        Self {
            log,
            kinds,
            config,
            outage_s: None,
            truth: None,
            collect_series: false,
            can: None,
            nmea: None,
            time_offset: None,
            warm_start: Vec::new(),
            smooth: false,
            tyre_events: false,
        }
    }

    /// The input's name, for messages: the log, or the text logs.
    pub fn input_name(&self) -> String {
        match (&self.can, &self.nmea) {
            (None, None) => self.log.display().to_string(),
            (Some(c), None) => c.display().to_string(),
            (None, Some(n)) => n.display().to_string(),
            (Some(c), Some(n)) => format!("{} + {}", c.display(), n.display()),
        }
    }
}

/// One estimate ready to be written.
#[derive(Clone, Copy, Debug)]
pub struct EstimateOut {
    /// Which filter.
    pub kind: FilterKind,
    /// The estimate with its geodetic position, output frame, NIS and full state (smoothed in a
    /// smoothed run).
    pub output: Output,
    /// In a smoothed run, the forward pass's estimate of the same epoch.
    pub forward: Option<Output>,
}

/// Refused measurements of one kind (or reason): how many, and the first.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Refused {
    /// How many.
    pub count: u64,
    /// The first: its stamp (ns), where it came from ("topic message N") and why.
    pub first: Option<(i64, String, String)>,
}

impl Refused {
    fn note(&mut self, stamp_ns: i64, what: impl FnOnce() -> (String, String)) {
        self.count += 1;
        if self.first.is_none() {
            let (at, why) = what();
            self.first = Some((stamp_ns, at, why));
        }
    }
}

/// What one filter did: the session's summary, and what the CLI keeps beside it.
#[derive(Clone, Debug)]
pub struct FilterOutcome {
    /// The session's summary (counters, fixes, refusals, the outage table, calibration).
    pub summary: Summary,
    /// Refused measurements by kind ([`wsnav_core::session::MEASUREMENT_KINDS`]), the fixes at
    /// Null Island apart (all are in the summary's counts).
    pub refused: [Refused; 4],
    /// GNSS fixes refused at latitude 0, longitude 0 exactly ([`wsnav_core::Error::NullIsland`]).
    pub null_island: Refused,
    /// Estimates at the output rate, in the output frame (with `collect_series`).
    pub estimates: Vec<Estimate>,
    /// Errors against the reference inside the outage (with `collect_series`).
    pub errors: Vec<PoseError>,
    /// GNSS fixes in the output frame, east/north (m) (with `collect_series`).
    pub gnss_track: Vec<(f64, f64)>,
    /// Truth in the output frame (with `collect_series` and a truth file).
    pub truth_track: Vec<(f64, f64)>,
    /// The last truth row seen (true radii at the end).
    pub truth_last: Option<TruthRow>,
    /// Tyre events (with [`RunSpec::tyre_events`]), in time order.
    pub events: Vec<TyreEvent>,
    /// In a smoothed run with an outage: the errors inside the outage against the reference
    /// (truth rows, else the withheld GNSS fixes), of the smoothed and of the forward outputs
    /// (each interpolated to the reference's stamp), `(smoothed, forward)`.
    pub smoothed_errors: Option<(Vec<PoseError>, Vec<PoseError>)>,
    /// Why smoothing failed, when it did (the forward estimates were written instead).
    pub smooth_error: Option<String>,
    /// In a smoothed run, the drive's smoothed calibration (see `wsnav_core::smoother`).
    pub smoothed_calibration: Option<Calibration>,
}

/// What a run gave.
#[derive(Debug)]
pub struct RunOutcome {
    /// The log's channels and sensor mapping.
    pub info: LogInfo,
    /// Per filter, in [`RunSpec::kinds`] order.
    pub filters: Vec<FilterOutcome>,
    /// Messages skipped, by (topic, reason).
    pub skipped: BTreeMap<(String, String), u64>,
    /// The first skipped messages named: "topic message N: why" (all are counted in `skipped`).
    pub skip_warnings: Vec<String>,
    /// Measurements read per sensor.
    pub read: BTreeMap<&'static str, u64>,
    /// What the source noticed beyond skipped messages (refused channels, rebuilt stamps, the
    /// reorder window late messages needed).
    pub diagnostics: Diagnostics,
    /// First and last header stamp read (ns).
    pub span_ns: Option<(i64, i64)>,
    /// The outage window used.
    pub outage: Option<GnssOutage>,
    /// The fatal read error that ended the log early (truncated or corrupt file).
    pub fatal: Option<Error>,
    /// How the wheels were put on the GNSS clock (a candump + NMEA pair, `--time-offset`).
    pub alignment: Option<Alignment>,
    /// The GNSS latency against the wheels on the log's one clock, estimated over the run (an
    /// MCAP log without `--time-offset`).
    pub latency: Option<Result<OffsetEstimate, ClockError>>,
}

/// Why a run could not start or go on.
#[derive(Debug)]
#[non_exhaustive]
pub enum PipelineError {
    /// Opening or mapping the log failed.
    Source(Error),
    /// A sensor the filters need has no channel.
    MissingSensor {
        /// The log.
        file: PathBuf,
        /// What is missing.
        what: String,
    },
    /// The outage window or the filter configuration is invalid.
    Config(String),
    /// A filter refused the calibration it was to start from (another vehicle's, or invalid).
    WarmStart {
        /// The filter.
        kind: FilterKind,
        /// The vehicle the calibration belongs to.
        calibration_vehicle: String,
        /// The vehicle of this run (`[vehicle] id`).
        vehicle: String,
        /// Why.
        error: wsnav_core::Error,
    },
    /// The truth file cannot be read.
    Truth(Error),
    /// The estimate sink failed (an output file).
    Output(Error),
}

impl core::fmt::Display for PipelineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Source(e) | Self::Truth(e) | Self::Output(e) => e.fmt(f),
            Self::MissingSensor { file, what } => write!(f, "{}: {what}", file.display()),
            Self::Config(what) => f.write_str(what),
            Self::WarmStart { kind, calibration_vehicle, vehicle, error } => write!(
                f,
                "filter {}: cannot start from the calibration of vehicle '{calibration_vehicle}' (this run's vehicle.id: '{vehicle}'): {error}",
                kind.name()
            ),
        }
    }
}

impl std::error::Error for PipelineError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Source(e) | Self::Truth(e) | Self::Output(e) => Some(e),
            _ => None,
        }
    }
}

/// Check that the log has what the filters need. A missing sensor is named with what the log
/// has instead: channels of its type in another encoding than CDR, channels refused for their
/// schema's layout.
fn check_sensors(
    info: &LogInfo,
    diagnostics: &Diagnostics,
    kinds: &[FilterKind],
) -> Result<(), PipelineError> {
    let topics: Vec<String> =
        info.channels.iter().map(|c| format!("{} ({})", c.topic, c.schema_name)).collect();
    let why_not = |sensor: Sensor| -> String {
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
        if why.is_empty() { String::new() } else { format!("{}; ", why.join("; ")) }
    };
    let missing = |what: &str, sensor: Sensor| match &info.scan_error {
        // A damaged file: the channel may be in the part that could not be read.
        Some(e) => PipelineError::Source(Error::Corrupt {
            file: info.file.clone(),
            offset: None,
            what: format!("reading stopped {e}, before a {what} channel was found"),
        }),
        None => PipelineError::MissingSensor {
            file: info.file.clone(),
            what: format!(
                "no {what} channel; {}the log has: {}",
                why_not(sensor),
                if topics.is_empty() { "no channels".to_owned() } else { topics.join(", ") }
            ),
        },
    };
    if info.channel_of(Sensor::Wheels).is_none() {
        return Err(missing("wheel (wheels: sensor_msgs/msg/JointState)", Sensor::Wheels));
    }
    if info.channel_of(Sensor::GnssFix).is_none() {
        return Err(missing("GNSS fix (gnss_fix: sensor_msgs/msg/NavSatFix)", Sensor::GnssFix));
    }
    if kinds.iter().any(|k| k.uses_gyro()) && info.channel_of(Sensor::Imu).is_none() {
        let names: Vec<&str> = kinds.iter().filter(|k| k.uses_gyro()).map(|k| k.name()).collect();
        return Err(missing(
            &format!("IMU (imu: sensor_msgs/msg/Imu, needed by {})", names.join(", ")),
            Sensor::Imu,
        ));
    }
    Ok(())
}

/// The log end in header-stamp time; see the module docs.
fn log_end_ns(info: &LogInfo, first: &SourceItem) -> i64 {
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

type Batch = Arc<Vec<SourceItem>>;

struct FilterThread {
    session: Session,
    /// The step of the latest push (reused: written in place).
    step: Step,
    /// Topic of each sensor (by [`sensor_slot`]), for warnings.
    topics: [String; 4],
    out: FilterOutcome,
    truth: Option<std::iter::Peekable<TruthReader>>,
    truth_error: Option<Error>,
    collect: bool,
    /// Heights of the fixes the filter took: the first (its origin's, unless one is
    /// configured), whether the latest had none (NaN), the latest finite one.
    alt: FixHeights,
    /// Smoothing: the forward outputs as they would have been written, held to the end.
    smoothing: bool,
    held: Vec<Output>,
    /// Smoothing with an outage: the reference inside it (stamp, position, yaw or NaN).
    outage: Option<GnssOutage>,
    references: Vec<(i64, Geodetic, f64)>,
}

/// What the outputs say about height when fixes carry none (NaN altitude): the filter takes
/// the origin's height for them (horizontal models do not need one), the outputs say unknown.
#[derive(Clone, Copy, Debug, Default)]
struct FixHeights {
    origin_unknown: Option<bool>,
    latest_unknown: bool,
    latest_finite_m: Option<f64>,
}

impl FilterThread {
    fn push(&mut self, item: &SourceItem, sink: &mut Vec<EstimateOut>) {
        let m = &item.measurement;
        self.session.push_into(m, &mut self.step);
        let step = &self.step;
        self.out.events.extend(step.tyre_events.iter().copied());
        if self.smoothing
            && self.session.options().reference != Reference::Truth
            && let Measurement::GnssFix(fix) = m.value
            && fix.position.is_valid()
            && self.outage.is_some_and(|o| o.contains(m.stamp_ns))
        {
            self.references.push((m.stamp_ns, fix.position, f64::NAN));
        }
        if let Some(e) = step.refused {
            let topic = self.topics[sensor_slot(item.sensor)].as_str();
            let what = || (format!("{topic} message {}", item.index), e.to_string());
            if e == wsnav_core::Error::NullIsland {
                self.out.null_island.note(m.stamp_ns, what);
            } else {
                self.out.refused[usize::from(m.value.rank())].note(m.stamp_ns, what);
            }
        } else if let Measurement::GnssFix(fix) = m.value
            && step.outcome.is_some()
        {
            let alt = fix.position.alt_m;
            self.alt.origin_unknown.get_or_insert(!alt.is_finite());
            self.alt.latest_unknown = !alt.is_finite();
            if alt.is_finite() {
                self.alt.latest_finite_m = Some(alt);
            }
        }
        if self.collect {
            self.out.errors.extend(step.error);
            if let (Measurement::GnssFix(fix), Some(frame)) = (m.value, self.session.output_frame())
                && fix.position.is_valid()
            {
                let p = frame.enu_from_geodetic(&fix.position);
                self.out.gnss_track.push((p.x, p.y));
            }
        }
        if let Some(mut output) = step.output {
            if self.collect {
                self.out.estimates.push(output.estimate);
            }
            if self.alt.latest_unknown {
                output.position.alt_m = self.alt.latest_finite_m.unwrap_or(f64::NAN);
            }
            if self.alt.origin_unknown == Some(true) && self.session.filter().config().origin.is_none() {
                output.origin.alt_m = f64::NAN;
            }
            if self.smoothing {
                self.held.push(output);
            } else {
                sink.push(EstimateOut { kind: self.session.filter().kind(), output, forward: None });
            }
        }
        if self.truth.is_some() {
            self.push_truth(m.stamp_ns);
        }
    }

    fn push_truth(&mut self, upto_ns: i64) {
        let Some(truth) = self.truth.as_mut() else {
            return;
        };
        while let Some(row) = truth.next_if(|r| r.as_ref().map_or(true, |r| r.stamp_ns <= upto_ns)) {
            let row = match row {
                Ok(r) => r,
                Err(e) => {
                    self.truth_error = Some(e);
                    self.truth = None;
                    return;
                }
            };
            self.out.truth_last = Some(row);
            let position = Geodetic { lat_deg: row.lat_deg, lon_deg: row.lon_deg, alt_m: f64::NAN };
            if self.smoothing && self.outage.is_some_and(|o| o.contains(row.stamp_ns)) {
                self.references.push((row.stamp_ns, position, row.yaw_rad));
            }
            if self.collect
                && let Some(frame) = self.session.output_frame()
            {
                let p = frame.enu_from_geodetic(&Geodetic { alt_m: frame.origin().alt_m, ..position });
                if self.out.truth_track.last().is_none_or(|&(e, n)| (e - p.x).hypot(n - p.y) >= 0.5) {
                    self.out.truth_track.push((p.x, p.y));
                }
            }
            if let Some(e) =
                self.session.push_truth(&Truth { stamp_ns: row.stamp_ns, position, yaw_rad: row.yaw_rad })
                && self.collect
            {
                self.out.errors.push(e);
            }
        }
    }

    /// The outcome, and in a smoothed run the estimates to write.
    fn finish(mut self) -> (Result<FilterOutcome, Error>, Vec<EstimateOut>) {
        if self.truth.is_some() {
            self.push_truth(i64::MAX);
        }
        if let Some(e) = self.truth_error.take() {
            return (Err(e), Vec::new());
        }
        let tail = if self.smoothing { self.smoothed() } else { Vec::new() };
        self.out.summary = self.session.summary();
        (Ok(self.out), tail)
    }

    /// The smoothed estimates beside the held forward ones (the forward ones alone when
    /// smoothing fails), and the errors inside the outage.
    fn smoothed(&mut self) -> Vec<EstimateOut> {
        let kind = self.session.filter().kind();
        let held = core::mem::take(&mut self.held);
        let smoothed = match self.session.smooth() {
            Ok(s) if s.outputs.len() == held.len() => s,
            Ok(s) => {
                self.out.smooth_error =
                    Some(format!("{} smoothed estimates for {} forward ones", s.outputs.len(), held.len()));
                return held.into_iter().map(|output| EstimateOut { kind, output, forward: None }).collect();
            }
            Err(e) => {
                self.out.smooth_error = Some(e.to_string());
                return held.into_iter().map(|output| EstimateOut { kind, output, forward: None }).collect();
            }
        };
        self.out.smoothed_calibration = smoothed.calibration;
        let outs: Vec<EstimateOut> = smoothed
            .outputs
            .into_iter()
            .zip(held)
            .map(|(mut output, forward)| {
                // The heights as the forward pass wrote them (fixes without one, see FixHeights).
                output.position.alt_m = forward.position.alt_m;
                output.origin.alt_m = forward.origin.alt_m;
                EstimateOut { kind, output, forward: Some(forward) }
            })
            .collect();
        if let (Some(frame), false) = (self.session.output_frame(), self.references.is_empty()) {
            let refs: Vec<(i64, f64, f64, f64)> = self
                .references
                .iter()
                .map(|(t, g, yaw)| {
                    let p = frame.enu_from_geodetic(&Geodetic { alt_m: frame.origin().alt_m, ..*g });
                    (*t, p.x, p.y, *yaw)
                })
                .collect();
            let smoothed_errors = errors_against(&refs, outs.iter().map(|o| &o.output));
            let forward_errors = errors_against(&refs, outs.iter().filter_map(|o| o.forward.as_ref()));
            self.out.smoothed_errors = Some((smoothed_errors, forward_errors));
        }
        if self.collect {
            self.out.estimates = outs.iter().filter_map(|o| o.forward.map(|f| f.estimate)).collect();
        }
        outs
    }
}

/// The errors of `outputs` (in stamp order) against each reference `(stamp, east, north, yaw
/// or NaN)` within their span: position interpolated linearly between the two outputs around
/// it, heading the nearer one's.
fn errors_against<'a>(
    refs: &[(i64, f64, f64, f64)],
    outputs: impl Iterator<Item = &'a Output>,
) -> Vec<PoseError> {
    let outputs: Vec<&Output> = outputs.collect();
    let mut errors = Vec::new();
    for &(t, east, north, yaw) in refs {
        let i = outputs.partition_point(|o| o.estimate.stamp_ns < t);
        let (Some(b), Some(a)) = (outputs.get(i), i.checked_sub(1).and_then(|j| outputs.get(j))) else {
            continue;
        };
        let (a, b) = (&a.estimate, &b.estimate);
        let span = (b.stamp_ns - a.stamp_ns) as f64;
        let w = if span > 0.0 { (t - a.stamp_ns) as f64 / span } else { 0.0 };
        let e = a.east_m + w * (b.east_m - a.east_m);
        let n = a.north_m + w * (b.north_m - a.north_m);
        let near = if w < 0.5 { a } else { b };
        errors.push(PoseError {
            stamp_ns: t,
            position_m: (e - east).hypot(n - north),
            heading_rad: wsnav_core::filter::wrap_angle(near.yaw_rad - yaw),
        });
    }
    errors
}

/// Progress reports from the reader: messages read so far, of `total` when known.
pub trait Progress: Send {
    /// Called about every [`BATCH`] messages.
    fn update(&mut self, read: u64);
    /// Called once at the end.
    fn finish(&mut self);
}

/// No progress reports.
#[derive(Debug, Clone, Copy)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn update(&mut self, _read: u64) {}
    fn finish(&mut self) {}
}

/// Run `spec`, handing every estimate to `sink` on the caller's thread.
///
/// Returns the outcome even when the log ended in a fatal read error ([`RunOutcome::fatal`]);
/// `Err` only for problems before the first measurement or a failing sink/truth file.
///
/// # Panics
/// When a reader or filter thread panicked (a bug).
pub fn run(
    spec: &RunSpec,
    progress: &mut dyn FnMut(u64) -> Box<dyn Progress>,
    sink: &mut dyn FnMut(&EstimateOut) -> Result<(), Error>,
) -> Result<RunOutcome, PipelineError> {
    let (mut source, alignment) = open_source(spec)?;
    let info = source.info().clone();
    if spec.can.is_some() && spec.nmea.is_none() && info.channel_of(Sensor::GnssFix).is_none() {
        return Err(PipelineError::MissingSensor {
            file: info.file.clone(),
            what:
                "a candump log alone has no GNSS, and the filters need GNSS fixes to start: give --nmea FILE"
                    .into(),
        });
    }
    check_sensors(&info, &source.diagnostics(), &spec.kinds)?;
    let mut speeds = (alignment.is_none() && spec.can.is_none() && spec.nmea.is_none())
        .then(|| SpeedSeries::new(spec.config.filter.vehicle.wheel_radius_m));
    let mut skipped: BTreeMap<(String, String), u64> = BTreeMap::new();
    let mut skip_warnings: Vec<String> = Vec::new();
    let mut fatal = None;
    // Read up to the first measurement: it fixes the outage window.
    let mut first_batch = Vec::with_capacity(BATCH);
    for event in source.by_ref() {
        match event {
            Ok(SourceEvent::Measurement(item)) => {
                first_batch.push(item);
                break;
            }
            Ok(SourceEvent::Skipped(s)) => note_skip(&mut skipped, &mut skip_warnings, &s),
            Err(e) => {
                fatal = Some(e);
                break;
            }
        }
    }
    let outage = match (spec.outage_s, first_batch.first()) {
        (Some((start_s, end_s)), Some(first)) => Some(
            GnssOutage::within_log(first.measurement.stamp_ns, log_end_ns(&info, first), start_s, end_s)
                .map_err(|e| PipelineError::Config(format!("--gnss-outage {start_s}:{end_s}: {e}")))?,
        ),
        _ => None,
    };
    let reference = if spec.truth.is_some() { Reference::Truth } else { Reference::Gnss };
    let options = SessionOptions {
        outage,
        output_period_ns: spec.config.output_period_ns(),
        reference,
        warm_start: None,
    };
    let mut threads = Vec::new();
    for (i, &kind) in spec.kinds.iter().enumerate() {
        let warm_start = spec.warm_start.get(i).copied().flatten();
        let mut session = Session::new(kind, spec.config.filter, SessionOptions { warm_start, ..options })
            .map_err(|error| match warm_start {
                Some(c) => PipelineError::WarmStart {
                    kind,
                    calibration_vehicle: c.vehicle.to_string(),
                    vehicle: spec.config.filter.vehicle.id.to_string(),
                    error,
                },
                None => PipelineError::Config(format!("filter {}: {error}", kind.name())),
            })?;
        if spec.smooth {
            session.enable_smoothing();
        }
        if spec.tyre_events {
            session.enable_tyre_monitor(TyreConfig::default());
        }
        let truth = match &spec.truth {
            Some(p) => Some(
                TruthReader::open(p, spec.config.filter.origin).map_err(PipelineError::Truth)?.peekable(),
            ),
            None => None,
        };
        threads.push(FilterThread {
            step: Step::default(),
            out: FilterOutcome {
                summary: session.summary(),
                refused: Default::default(),
                null_island: Refused::default(),
                estimates: Vec::new(),
                errors: Vec::new(),
                gnss_track: Vec::new(),
                truth_track: Vec::new(),
                truth_last: None,
                events: Vec::new(),
                smoothed_errors: None,
                smooth_error: None,
                smoothed_calibration: None,
            },
            session,
            topics: Sensor::ALL.map(|s| info.channel_of(s).map(|c| c.topic.clone()).unwrap_or_default()),
            truth,
            truth_error: None,
            collect: spec.collect_series,
            alt: FixHeights::default(),
            smoothing: spec.smooth,
            held: Vec::new(),
            outage,
            references: Vec::new(),
        });
    }
    let total: u64 =
        info.channels.iter().filter(|c| c.sensor.is_some()).filter_map(|c| c.message_count).sum();
    let mut bar = progress(total);
    let result = std::thread::scope(|scope| {
        let mut batch_txs: Vec<SyncSender<Batch>> = Vec::new();
        let mut out_rxs: Vec<Receiver<Vec<EstimateOut>>> = Vec::new();
        let mut handles = Vec::new();
        for mut t in threads {
            let (btx, brx) = sync_channel::<Batch>(IN_FLIGHT);
            let (otx, orx) = sync_channel::<Vec<EstimateOut>>(IN_FLIGHT);
            batch_txs.push(btx);
            out_rxs.push(orx);
            let name = format!("filter-{}", t.out.summary.kind.name());
            handles.push(
                std::thread::Builder::new()
                    .name(name)
                    .spawn_scoped(scope, move || {
                        for batch in brx {
                            let mut outs = Vec::new();
                            for item in batch.iter() {
                                t.push(item, &mut outs);
                            }
                            if otx.send(outs).is_err() {
                                break;
                            }
                        }
                        let (outcome, tail) = t.finish();
                        for chunk in tail.chunks(BATCH) {
                            if otx.send(chunk.to_vec()).is_err() {
                                break;
                            }
                        }
                        outcome
                    })
                    .expect("spawn a filter thread"),
            );
        }
        let reader = std::thread::Builder::new()
            .name("reader".into())
            .spawn_scoped(scope, move || {
                let mut batch = first_batch;
                if let Some(s) = speeds.as_mut() {
                    for i in &batch {
                        s.push(&i.measurement);
                    }
                }
                let mut count = batch.len() as u64;
                let mut span: Option<(i64, i64)> = None;
                let mut read = [0u64; 4];
                for item in &batch {
                    read[sensor_slot(item.sensor)] += 1;
                    span = Some((item.measurement.stamp_ns, item.measurement.stamp_ns));
                }
                let send = |batch: Vec<SourceItem>| {
                    let b = Arc::new(batch);
                    batch_txs.iter().all(|tx| tx.send(Arc::clone(&b)).is_ok())
                };
                if fatal.is_none() {
                    for event in source.by_ref() {
                        match event {
                            Ok(SourceEvent::Measurement(item)) => {
                                if let Some(s) = speeds.as_mut() {
                                    s.push(&item.measurement);
                                }
                                read[sensor_slot(item.sensor)] += 1;
                                let t = item.measurement.stamp_ns;
                                span = Some(span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
                                batch.push(item);
                                count += 1;
                                if batch.len() == BATCH {
                                    bar.update(count);
                                    let full = core::mem::replace(&mut batch, Vec::with_capacity(BATCH));
                                    if !send(full) {
                                        break;
                                    }
                                }
                            }
                            Ok(SourceEvent::Skipped(s)) => note_skip(&mut skipped, &mut skip_warnings, &s),
                            Err(e) => {
                                fatal = Some(e);
                                break;
                            }
                        }
                    }
                }
                if !batch.is_empty() {
                    send(batch);
                }
                bar.finish();
                let latency = speeds.map(|s| estimate_offset(&s, &s, &OffsetOptions::one_clock()));
                (skipped, skip_warnings, read, span, fatal, source.diagnostics(), latency)
            })
            .expect("spawn the reader thread");
        // The caller's thread: estimates in batch order, filters in spec order.
        let mut sink_error = None;
        let mut open: Vec<bool> = vec![true; out_rxs.len()];
        while open.iter().any(|&o| o) {
            for (i, rx) in out_rxs.iter().enumerate() {
                if !open[i] {
                    continue;
                }
                match rx.recv() {
                    Ok(outs) => {
                        if sink_error.is_none() {
                            for o in &outs {
                                if let Err(e) = sink(o) {
                                    sink_error = Some(e);
                                    break;
                                }
                            }
                        }
                    }
                    Err(_) => open[i] = false,
                }
            }
        }
        let (skipped, skip_warnings, read, span_ns, fatal, diagnostics, latency) =
            reader.join().expect("reader thread panicked");
        let filters: Vec<Result<FilterOutcome, Error>> =
            handles.into_iter().map(|h| h.join().expect("filter thread panicked")).collect();
        (skipped, skip_warnings, read, span_ns, fatal, diagnostics, filters, sink_error, latency)
    });
    let (skipped, skip_warnings, counts, span_ns, fatal, diagnostics, filters, sink_error, latency) = result;
    let read: BTreeMap<&'static str, u64> =
        Sensor::ALL.iter().map(|&s| (s.name(), counts[sensor_slot(s)])).filter(|(_, n)| *n > 0).collect();
    if let Some(e) = sink_error {
        return Err(PipelineError::Output(e));
    }
    let mut outcomes = Vec::new();
    for f in filters {
        outcomes.push(f.map_err(PipelineError::Truth)?);
    }
    Ok(RunOutcome {
        info,
        filters: outcomes,
        skipped,
        skip_warnings,
        read,
        diagnostics,
        span_ns,
        outage,
        fatal,
        alignment,
        latency,
    })
}

/// Open the spec's input: an MCAP log (moved onto its GNSS clock with a `time_offset`), or text
/// logs (a candump + NMEA pair put on the NMEA clock).
fn open_source(spec: &RunSpec) -> Result<(Box<dyn Source>, Option<Alignment>), PipelineError> {
    let radius = spec.config.filter.vehicle.wheel_radius_m;
    if spec.can.is_some() || spec.nmea.is_some() {
        let (source, alignment) = wsnav_io::recording::open_text_logs(
            spec.can.as_deref(),
            spec.nmea.as_deref(),
            &spec.config.topics,
            spec.time_offset.unwrap_or_default(),
            radius,
            spec.config.filter.tuning.gnss_position_sigma_m,
        )
        .map_err(PipelineError::Source)?;
        return Ok((Box::new(source), alignment));
    }
    match spec.time_offset {
        None => {
            Ok((wsnav_io::source::open(&spec.log, &spec.config.topics).map_err(PipelineError::Source)?, None))
        }
        Some(offset) => {
            let (source, alignment) =
                wsnav_io::aligned::open_aligned(&spec.log, &spec.config.topics, offset, radius)
                    .map_err(PipelineError::Source)?;
            Ok((Box::new(source), Some(alignment)))
        }
    }
}

fn sensor_slot(sensor: Sensor) -> usize {
    match sensor {
        Sensor::Wheels => 0,
        Sensor::GnssFix => 1,
        Sensor::GnssVelocity => 2,
        Sensor::Imu => 3,
    }
}

/// Count a skipped message by (topic, reason) and name the first [`KEPT_WARNINGS`].
fn note_skip(
    skipped: &mut BTreeMap<(String, String), u64>,
    warnings: &mut Vec<String>,
    s: &wsnav_io::source::Skipped,
) {
    *skipped.entry((s.topic.to_string(), s.reason.summary().to_owned())).or_default() += 1;
    if warnings.len() < KEPT_WARNINGS {
        warnings.push(format!("{} message {}: {}", s.topic, s.index, s.reason));
    }
}
