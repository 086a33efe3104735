//! [`RunReport`]: what a run did, for every face: the log, what was read and skipped, per
//! filter its [`FilterReport`] (the session's summary and what the engine kept beside it); its
//! warnings ([`RunReport::warnings`]) and the summary the CLI prints ([`RunReport::summary_text`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use wsnav_core::geo::Geodetic;
use wsnav_core::metrics::{GnssOutage, PoseError};
use wsnav_core::session::{FilterKind, MEASUREMENT_KINDS, Summary};
use wsnav_core::tyre::TyreEvent;
use wsnav_core::{Calibration, Estimate};
use wsnav_io::clock::{ClockError, OffsetEstimate};
use wsnav_io::recording::Alignment;
use wsnav_io::source::{Diagnostics, LogInfo, Sensor, Skipped};
use wsnav_io::truth::TruthRow;

use crate::spec::{ConfigNote, RunSpec};

/// Refused measurements of one kind (or reason): how many, and the first.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Refused {
    /// How many.
    pub count: u64,
    /// The first: its stamp (ns), where it came from ("topic message N") and why.
    pub first: Option<(i64, String, String)>,
}

/// What the report plots: estimates at the output rate (the forward ones in a smoothed run),
/// errors against the reference, the GNSS and truth tracks (with [`RunSpec::collect_series`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Estimates at the output rate, in the output frame.
    pub estimates: Vec<Estimate>,
    /// Errors against the reference inside the outage.
    pub errors: Vec<PoseError>,
    /// GNSS fixes in the output frame, east/north (m).
    pub gnss_track: Vec<(f64, f64)>,
    /// Truth in the output frame (with a truth file), points 0.5 m apart.
    pub truth_track: Vec<(f64, f64)>,
    /// The truth's rear radii over time, `(stamp_ns, left, right)` (m), every 0.5 s, when the
    /// truth has them (a simulated drive's truth file).
    pub truth_radii: Vec<(i64, f64, f64)>,
}

/// Why smoothing gave nothing (the forward estimates were written instead).
#[derive(Clone, Debug, PartialEq)]
pub enum SmoothFailure {
    /// The core's smoother refused.
    Core(wsnav_core::Error),
    /// It gave another number of estimates than the forward pass.
    Count {
        /// Smoothed estimates.
        smoothed: usize,
        /// Forward ones.
        forward: usize,
    },
}

impl core::fmt::Display for SmoothFailure {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Core(e) => e.fmt(f),
            Self::Count { smoothed, forward } => {
                write!(f, "{smoothed} smoothed estimates for {forward} forward ones")
            }
        }
    }
}

/// What smoothing gave.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Smoothing {
    /// The drive's smoothed calibration.
    pub calibration: Option<Calibration>,
    /// With an outage: the errors inside it against the reference (truth rows, else the
    /// withheld GNSS fixes) of the smoothed and of the forward outputs, `(smoothed, forward)`.
    pub errors: Option<(Vec<PoseError>, Vec<PoseError>)>,
    /// Why it failed, when it did.
    pub failure: Option<SmoothFailure>,
}

impl Smoothing {
    pub(crate) fn failed(failure: SmoothFailure) -> Self {
        Self { failure: Some(failure), ..Self::default() }
    }
}

/// What one filter did: the session's summary, and what the engine kept beside it.
#[derive(Clone, Debug)]
pub struct FilterReport {
    /// The session's summary (counters, fixes, refusals, the outage table, calibration).
    pub summary: Summary,
    /// Refused measurements by kind ([`MEASUREMENT_KINDS`]), the fixes at Null Island apart.
    pub refused: [Refused; 4],
    /// GNSS fixes refused at latitude 0, longitude 0 exactly.
    pub null_island: Refused,
    /// The truth rows pushed, and the last (true radii at the end).
    pub truth_rows: u64,
    /// The last truth row.
    pub truth_last: Option<TruthRow>,
    /// Tyre events (with [`RunSpec::tyre_events`]), in time order.
    pub events: Vec<TyreEvent>,
    /// In a smoothed run: what smoothing gave.
    pub smoothing: Option<Smoothing>,
    /// Stamps of the first and last estimate (ns).
    pub first_output: Option<i64>,
    /// See `first_output`.
    pub last_output: Option<i64>,
    /// The origin of the output frame (the first estimate's: the CSV's origin line).
    pub output_origin: Option<Geodetic>,
    /// The plots' series (with [`RunSpec::collect_series`]); the estimates and errors are the
    /// [`crate::sink::series::SeriesSink`]'s, filled in by the engine.
    pub series: Option<Series>,
    /// When the configuration check found the configuration impossible (its stamp, ns): the
    /// filter stopped there ([`crate::RunError::Misconfigured`]).
    pub misconfigured_at_ns: Option<i64>,
    /// With tyre events: the monitor at the end of the run, `Some(since_ns)` once it watches
    /// (its baseline learnt), `None` while it still learns.
    pub tyre_monitor: Option<Option<i64>>,
}

impl FilterReport {
    pub(crate) fn new(summary: &Summary, collect: bool) -> Self {
        Self {
            summary: *summary,
            refused: Default::default(),
            null_island: Refused::default(),
            truth_rows: 0,
            truth_last: None,
            events: Vec::new(),
            smoothing: None,
            first_output: None,
            last_output: None,
            output_origin: None,
            series: collect.then(Series::default),
            misconfigured_at_ns: None,
            tyre_monitor: None,
        }
    }

    /// The filter.
    pub fn kind(&self) -> FilterKind {
        self.summary.kind
    }

    /// The calibration to keep: the smoothed drive's, else the one at the end.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.smoothing.as_ref().and_then(|s| s.calibration.as_ref()).or(self.summary.calibration.as_ref())
    }
}

/// What a run did.
#[derive(Debug)]
#[allow(clippy::struct_excessive_bools, reason = "what the run was asked for, one flag each")]
pub struct RunReport {
    /// The input's name in messages.
    pub input: String,
    /// The log's channels and sensor mapping.
    pub info: LogInfo,
    /// Per filter, in output order.
    pub filters: Vec<FilterReport>,
    /// Messages skipped, by (topic, reason).
    pub skipped: BTreeMap<(String, String), u64>,
    /// The first skipped messages (all are counted in `skipped`).
    pub skipped_first: Vec<Skipped>,
    /// Measurements read per sensor.
    pub read: BTreeMap<&'static str, u64>,
    /// What the source noticed beyond skipped messages.
    pub diagnostics: Diagnostics,
    /// First and last header stamp read (ns).
    pub span_ns: Option<(i64, i64)>,
    /// The outage window used.
    pub outage: Option<GnssOutage>,
    /// The fatal read error that ended the log early (truncated or corrupt file).
    pub fatal: Option<wsnav_io::Error>,
    /// How the wheels were put on the GNSS clock.
    pub alignment: Option<Alignment>,
    /// The GNSS latency against the wheels on the log's one clock (an MCAP log without a time
    /// offset).
    pub latency: Option<Result<OffsetEstimate, ClockError>>,
    /// Where the configuration came from.
    pub config: ConfigNote,
    /// The output rate asked for (Hz).
    pub output_rate_hz: f64,
    /// True when the run was smoothed.
    pub smoothed: bool,
    /// True when tyre events were watched.
    pub tyre_events: bool,
    /// True when the reference was ground truth.
    pub truth: bool,
    /// True when wheel angle wraps are declared (`[joints] angle_wraps`).
    pub angle_wraps_declared: bool,
    /// Where the wheels, gyro and GNSS came from, for naming keys in the configuration check's
    /// findings.
    pub wiring: crate::finding::Wiring,
    /// The files written, renamed into place: the option that named each, and the filter of a
    /// calibration file.
    pub written: Vec<(&'static str, PathBuf, Option<FilterKind>)>,
    /// Outputs that failed at the end of the run (the others were written; a failed one left
    /// the file it was to replace untouched).
    pub output_errors: Vec<wsnav_io::Error>,
    /// Wall time of the run (s).
    pub elapsed_s: f64,
}

/// The configuration check's estimates, in one line (None before it had enough driving).
fn check_line(c: &wsnav_core::check::Latest) -> Option<String> {
    let (scale, sigma) = c.speed_scale?;
    let mut parts = vec![format!("GNSS/wheel speed {scale:.4} +- {sigma:.4}")];
    if let Some((k, s)) = c.track_ratio {
        parts.push(format!("effective/configured track {k:.3} +- {s:.3}"));
    }
    if let Some((d, s)) = c.differential {
        parts.push(format!("radius difference {:.3} % +- {:.3}", d * 100.0, s * 100.0));
    }
    if let Some((a, s)) = c.gyro_scale {
        parts.push(format!("gyro scale {a:.3} +- {s:.3}"));
    }
    if let Some(p) = c.position_scale {
        parts.push(format!("GNSS position/speed {p:.3}"));
    }
    Some(format!("{} ({} samples)", parts.join(", "), c.blocks))
}

/// Seconds from `t0_ns`.
pub(crate) fn secs(stamp_ns: i64, t0_ns: i64) -> f64 {
    stamp_ns.saturating_sub(t0_ns) as f64 * 1e-9
}

impl RunReport {
    pub(crate) fn new(spec: &RunSpec, info: LogInfo) -> Self {
        Self {
            input: spec.input_name(),
            info,
            filters: Vec::new(),
            skipped: BTreeMap::new(),
            skipped_first: Vec::new(),
            read: BTreeMap::new(),
            diagnostics: Diagnostics::default(),
            span_ns: None,
            outage: None,
            fatal: None,
            alignment: None,
            latency: None,
            config: spec.config_source.clone(),
            output_rate_hz: spec.config.output_rate_hz,
            smoothed: spec.smooth,
            tyre_events: spec.tyre_events,
            truth: spec.truth.is_some(),
            angle_wraps_declared: spec.config.topics.decode.angle_wraps,
            wiring: crate::finding::Wiring::of(spec),
            written: Vec::new(),
            output_errors: Vec::new(),
            elapsed_s: 0.0,
        }
    }

    /// Duration of the sensor data (s).
    pub fn duration_s(&self) -> Option<f64> {
        self.span_ns.map(|(a, b)| (b - a) as f64 * 1e-9)
    }

    /// Messages read.
    pub fn messages(&self) -> u64 {
        self.read.values().sum()
    }

    /// Which filter to use, by [`crate::verdict::of_run`] (None without an outage or truth).
    pub fn verdict(&self) -> Option<crate::Verdict> {
        let figures: Vec<crate::verdict::RunFigures> = self
            .filters
            .iter()
            .map(|f| crate::verdict::RunFigures {
                kind: f.kind(),
                metrics: f.summary.metrics,
                accuracy: f.summary.accuracy,
            })
            .collect();
        crate::verdict::of_run(&figures, self.truth)
    }

    /// The filter of `kind`.
    pub fn filter(&self, kind: FilterKind) -> Option<&FilterReport> {
        self.filters.iter().find(|f| f.kind() == kind)
    }

    /// The summary the CLI prints on stdout: what was read, each filter's counts and final
    /// calibration, the clock, the outage.
    pub fn summary_text(&self) -> String {
        let mut out = String::new();
        let read: Vec<String> = self.read.iter().map(|(k, v)| format!("{k} {v}")).collect();
        let _ = writeln!(out, "log: {} ({})", self.input, read.join(", "));
        if let Some(used) = &self.config.used {
            let how = if self.config.beside { " (beside the log)" } else { "" };
            let _ = writeln!(out, "config: {}{how}", used.display());
        }
        let duration_s = self.duration_s();
        if let Some(d) = duration_s {
            let _ = writeln!(out, "duration: {d:.1} s of sensor data");
        }
        if let Some(f) = self.filters.first() {
            let _ = writeln!(out, "distance: {:.0} m ({} estimate)", f.summary.distance_m, f.kind().name());
            self.output_rate_line(&mut out, f, duration_s);
        }
        let t0 = self.span_ns.map_or(0, |s| s.0);
        if let Some(outage) = self.outage {
            let _ = writeln!(
                out,
                "GNSS outage: {:.1} .. {:.1} s from the first stamp ({:.1} s)",
                secs(outage.start_ns, t0),
                secs(outage.end_ns, t0),
                outage.duration_s()
            );
        }
        if self.skipped.is_empty() {
            out.push_str("skipped messages: none\n");
        } else {
            out.push_str("skipped messages:\n");
            for ((topic, reason), n) in &self.skipped {
                let _ = writeln!(out, "  {topic}: {n} ({reason})");
            }
        }
        for f in &self.filters {
            self.filter_lines(&mut out, f, t0);
        }
        self.clock_lines(&mut out);
        out
    }

    /// Estimates come at wheel samples: wheels slower than the output rate give fewer.
    fn output_rate_line(&self, out: &mut String, f: &FilterReport, duration_s: Option<f64>) {
        let Some(d) = duration_s.filter(|&d| d > 0.0) else { return };
        let asked_hz = self.output_rate_hz;
        let rate = f.summary.estimates as f64 / d;
        let _ = write!(
            out,
            "estimates: {} per filter ({rate:.2} Hz; output rate {asked_hz} Hz)",
            f.summary.estimates
        );
        let wheels = self.read.get("wheels").copied().unwrap_or(0);
        let wheel_hz = wheels.saturating_sub(1) as f64 / d;
        if rate < 0.8 * asked_hz && wheel_hz < 0.8 * asked_hz {
            let _ = write!(
                out,
                ": fewer than asked, because estimates come at wheel samples and the wheels arrive at {wheel_hz:.2} Hz"
            );
        }
        out.push('\n');
    }

    fn filter_lines(&self, out: &mut String, f: &FilterReport, t0_ns: i64) {
        let (s, x) = (&f.summary, &f.summary.fixes);
        let _ = writeln!(
            out,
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
                let _ = write!(
                    out,
                    "  final: radius left {:.4} m, right {:.4} m",
                    e.radius_left_m, e.radius_right_m
                );
                if let (Some(a), Some(b)) = (e.gyro_scale, e.gyro_bias_radps) {
                    let _ = write!(out, ", gyro scale {a:.4}, bias {b:.5} rad/s");
                }
                if let Some((track_m, sigma_m)) = e.track_and_sigma_m {
                    let _ = write!(out, ", effective track {track_m:.3} m +- {sigma_m:.3} m");
                }
                out.push('\n');
            }
            None => out.push_str("  never initialised (no GNSS fix and course)\n"),
        }
        if let Some(line) = check_line(&s.check) {
            let _ = writeln!(out, "  configuration check: {line}");
        }
        if let Some(sm) = f.smoothing.as_ref().filter(|s| s.failure.is_none()) {
            out.push_str("  smoothed");
            if let Some((smoothed, forward)) = &sm.errors {
                let peak = |e: &[PoseError]| e.iter().map(|e| e.position_m).fold(f64::NAN, f64::max);
                let _ = write!(
                    out,
                    ": peak position error inside the outage: forward {:.3} m, smoothed {:.3} m",
                    peak(forward),
                    peak(smoothed)
                );
            }
            out.push('\n');
        }
        if self.tyre_events {
            let alerts = f
                .events
                .iter()
                .filter(|e| e.kind != wsnav_core::tyre::TyreEventKind::RadiiNotObservable)
                .count();
            let _ = writeln!(out, "  tyre events: {} ({alerts} alerts or changes)", f.events.len());
            for e in &f.events {
                let _ = writeln!(
                    out,
                    "    {:.1} s: {}",
                    secs(e.stamp_ns, t0_ns),
                    wsnav_io::events::event_text(s.kind.name(), e)
                );
            }
        }
        if s.stats.speeds_without_course > 0 {
            let _ = writeln!(
                out,
                "  {} GNSS velocities in a body frame were used as speeds, with no course (the first course from two fixes)",
                s.stats.speeds_without_course
            );
        }
        if let Some(t) = &f.truth_last
            && t.radius_left_m.is_finite()
        {
            let _ = writeln!(
                out,
                "  truth: radius left {:.4} m, right {:.4} m",
                t.radius_left_m, t.radius_right_m
            );
        }
        if s.stats.frame_moves > 0 {
            let _ = writeln!(
                out,
                "  ENU plane moved with the car {} times (beyond 2 km of its origin); the outputs stay in the first frame",
                s.stats.frame_moves
            );
        }
    }

    fn clock_lines(&self, out: &mut String) {
        if let Some(a) = &self.alignment {
            let how = match (&a.estimate, a.given) {
                (Some(e), false) => format!("estimated from wheel and GNSS speed: {e}"),
                (Some(e), true) => format!("given by --time-offset; the speeds say {e}"),
                (None, true) => "given by --time-offset; no estimate beside it".to_owned(),
                (None, false) => "estimated".to_owned(),
            };
            let _ = writeln!(
                out,
                "clock: GNSS time = wheel time {:+.3} s ({how}); estimates are stamped on the GNSS clock",
                a.offset_ns as f64 * 1e-9
            );
        }
        match &self.latency {
            Some(Ok(e)) => {
                let _ = writeln!(out, "GNSS latency against the wheels: {e}");
            }
            Some(Err(e)) => {
                let _ = writeln!(out, "GNSS latency against the wheels: not estimated ({e})");
            }
            None => {}
        }
    }

    /// The first refused measurement of a kind, for messages.
    pub(crate) fn first_text(r: &Refused, t0_ns: i64) -> String {
        r.first.as_ref().map_or_else(String::new, |(t, at, why)| {
            format!("; first {at} at {:.3} s: {why}", secs(*t, t0_ns))
        })
    }

    /// The sensor of an IMU channel read nothing.
    pub(crate) fn read_none(&self, sensor: Sensor) -> bool {
        self.read.get(sensor.name()).is_none_or(|&n| n == 0)
    }

    /// How the run ended for its caller: `Ok`, or the class and line of a failure at its end
    /// (an output that could not be written, a log cut short by damage: what was read before is
    /// written; no estimate at all). The CLI exits with it, the fleet's summary rows say it.
    pub fn end(&self, spec: &RunSpec) -> Result<(), (crate::ErrorClass, String)> {
        use crate::ErrorClass;
        if let Some(e) = self.output_errors.first() {
            return Err((ErrorClass::Runtime, e.to_string()));
        }
        if let Some(e) = &self.fatal {
            if matches!(e, wsnav_io::Error::UnsupportedChannel { .. }) {
                // A channel the decoder cannot read as its sensor (a GNSS velocity frame nobody
                // named): a configuration matter, not a damaged file.
                return Err((ErrorClass::Usage, e.to_string()));
            }
            let what = if spec.outputs.csv.is_some() || spec.outputs.foxglove.is_some() {
                "; the outputs hold what was read before"
            } else {
                ""
            };
            return Err((ErrorClass::Input, format!("reading stopped early{what}: {e}")));
        }
        if let Some(why) = self.nothing_estimated() {
            return Err((ErrorClass::Runtime, format!("{}: no estimates: {why}", self.input)));
        }
        Ok(())
    }

    /// The refusal kinds, named.
    pub(crate) fn refusal_kinds() -> [&'static str; 4] {
        MEASUREMENT_KINDS
    }
}
