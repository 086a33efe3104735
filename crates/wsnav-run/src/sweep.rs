//! The outage sweep: how far off a car's estimate gets after N seconds without GNSS, measured on
//! one of its own logs. Software outages of each length slide across the log (every `step_s`
//! where one fits, after `warmup_s` of calibration, with [`REACQUIRE_S`] of GNSS after it), each
//! is one run of the engine ([`crate::run_source`]) over the log read once into memory, on
//! `jobs` threads, and each filter is scored against what the outage withheld (GNSS fixes, the
//! antenna's position) or a truth file.
//!
//! Scores, per filter and outage length, as P50, P80 and max over the outages:
//! - the error at [`CHECKPOINTS_S`] into the outage (m), and its growth since the cut: the error
//!   vector minus the one at the first reference inside the outage (the error at the cut is an
//!   offset the outage did not cause; re-aligning each outage would hide drift, so everything is
//!   compared in the filter's one frame);
//! - at the outage's end, the error and its growth as % of the distance driven (the paper's
//!   "% Error", section 7).
//!
//! The verdict ([`crate::verdict`]) ranks the filters by the P80 of the error's growth since the
//! cut at the outage's end (% of distance), of the longest length with at least
//! [`VERDICT_MIN_OUTAGES`] outages: the growth, because the error at the cut is the reference's
//! offset against the filters (GNSS noise, a truth file's clock or lever arm) as much as theirs,
//! and it is the same for every filter (a truth file 0.15 s off a log's clock puts 2.5 m on every
//! filter at highway speed, and ranks them by noise).

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use wsnav_core::metrics::PoseError;
use wsnav_core::session::FilterKind;
use wsnav_io::truth::TruthReader;

use crate::engine::{NoProgress, Opened, open_input};
use crate::error::RunError;
use crate::memory::{OwnedStreams, read_into};
use crate::sink::{Sink, SinkError, SinkEstimate};
use crate::spec::{Input, OutageSpec, RunSpec, TruthInput};
use crate::verdict::{Score, Verdict};

/// Seconds into the outage at which the error is scored (those shorter than the outage: its end
/// is scored apart).
pub const CHECKPOINTS_S: [f64; 4] = [10.0, 30.0, 60.0, 120.0];
/// GNSS is back for this long after each outage (s): the log must hold it.
pub const REACQUIRE_S: f64 = 2.0;
/// The verdict needs at least this many outages of a length.
pub const VERDICT_MIN_OUTAGES: usize = 3;

/// What to sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSpec {
    /// Outage lengths (s).
    pub lengths_s: Vec<f64>,
    /// Outage starts are this far apart (s).
    pub step_s: f64,
    /// The first outage starts this long after the log's first stamp (s): the calibration.
    pub warmup_s: f64,
    /// Runs at once (the pool's threads).
    pub jobs: usize,
}

impl Default for SweepSpec {
    fn default() -> Self {
        Self { lengths_s: CHECKPOINTS_S.to_vec(), step_s: 20.0, warmup_s: 30.0, jobs: 2 }
    }
}

impl SweepSpec {
    /// Check the values; the error names the option.
    pub fn validate(&self) -> Result<(), RunError> {
        let bad = |what: &str| Err(RunError::Usage(format!("sweep: {what}")));
        if self.lengths_s.is_empty() {
            return bad("--outage needs at least one length in seconds (e.g. 10,30,60,120)");
        }
        if self.lengths_s.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
            return bad("--outage lengths must be positive seconds");
        }
        if !(self.step_s.is_finite() && self.step_s > 0.0) {
            return bad("--step must be positive seconds");
        }
        if !(self.warmup_s.is_finite() && self.warmup_s >= 0.0) {
            return bad("--warmup must be zero or more seconds");
        }
        Ok(())
    }

    /// Parse `10,30,60,120` (seconds).
    pub fn parse_lengths(text: &str) -> Result<Vec<f64>, RunError> {
        text.split(',')
            .map(|t| {
                t.trim().parse::<f64>().map_err(|_| {
                    RunError::Usage(format!(
                        "--outage '{text}': expected lengths in seconds, e.g. 10,30,60,120"
                    ))
                })
            })
            .collect()
    }
}

/// What scored the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SweepReference {
    /// The GNSS fixes the outage withheld (the antenna's position), as the paper.
    WithheldGnss,
    /// A truth file (the rear-axle centre).
    Truth,
}

impl SweepReference {
    /// As the verdict and the table say it.
    pub fn describe(self) -> &'static str {
        match self {
            Self::WithheldGnss => "against the GNSS fixes the outage withheld",
            Self::Truth => "against the truth file",
        }
    }
}

/// An error and its growth since the cut (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkpoint {
    /// The error (m).
    pub error_m: f64,
    /// The error vector's change since the first reference inside the outage (m).
    pub growth_m: f64,
}

/// One filter over one outage.
#[derive(Clone, Debug, PartialEq)]
pub struct OutageScore {
    /// The filter.
    pub kind: FilterKind,
    /// At [`CHECKPOINTS_S`] (None past the outage's end, or without a reference there).
    pub at: [Option<Checkpoint>; CHECKPOINTS_S.len()],
    /// At the outage's end.
    pub end: Option<Checkpoint>,
    /// The reference's path length over the outage (m).
    pub path_m: f64,
}

impl OutageScore {
    /// The error at the end as % of the distance driven.
    pub fn end_pct(&self) -> f64 {
        self.end.map_or(f64::NAN, |e| 100.0 * e.error_m / self.path_m)
    }

    /// The growth at the end as % of the distance driven.
    pub fn end_growth_pct(&self) -> f64 {
        self.end.map_or(f64::NAN, |e| 100.0 * e.growth_m / self.path_m)
    }
}

/// One outage of the sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Outage {
    /// Its length (s).
    pub length_s: f64,
    /// Its start, from the log's first stamp (s).
    pub start_s: f64,
    /// Each filter's score.
    pub scores: Vec<OutageScore>,
    /// Why the run failed, when it did (the other outages go on).
    pub failure: Option<String>,
}

/// P50, P80 and max of a figure over the outages, and how many had it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stat {
    /// Median.
    pub p50: f64,
    /// 80th percentile.
    pub p80: f64,
    /// Largest.
    pub max: f64,
    /// Outages with the figure.
    pub n: usize,
}

impl Stat {
    /// Over `values` (NaN ones left out); None without any.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let at = |p: f64| {
            let rank = p * (v.len() - 1) as f64;
            let (lo, hi) = (rank.floor() as usize, rank.ceil() as usize);
            v[lo] + (rank - lo as f64) * (v[hi] - v[lo])
        };
        Some(Self { p50: at(0.5), p80: at(0.8), max: v[v.len() - 1], n: v.len() })
    }
}

/// One filter's statistics at one length.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterStats {
    /// The filter.
    pub kind: FilterKind,
    /// The error and its growth at each checkpoint inside the length (m).
    pub at: [(Option<Stat>, Option<Stat>); CHECKPOINTS_S.len()],
    /// The error at the outage's end, % of distance.
    pub end_pct: Option<Stat>,
    /// Its growth since the cut, % of distance.
    pub end_growth_pct: Option<Stat>,
}

/// The statistics of one outage length.
#[derive(Clone, Debug, PartialEq)]
pub struct LengthStats {
    /// The length (s).
    pub length_s: f64,
    /// Outages of it that ran.
    pub outages: usize,
    /// Per filter.
    pub filters: Vec<FilterStats>,
}

/// What the sweep found.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepReport {
    /// The input's name.
    pub input: String,
    /// What scored it.
    pub reference: SweepReference,
    /// The log's span (s).
    pub log_s: f64,
    /// The sweep asked.
    pub spec: SweepSpec,
    /// The filters, in run order.
    pub kinds: Vec<FilterKind>,
    /// Every outage, by length then start.
    pub outages: Vec<Outage>,
    /// Per length.
    pub lengths: Vec<LengthStats>,
    /// The filter to use and why (None without enough outages).
    pub verdict: Option<Verdict>,
    /// Lengths that do not fit the log after the warm-up.
    pub too_long: Vec<f64>,
    /// The warnings of one run over the whole log with GNSS throughout (the configuration
    /// check's among them), as `run` words them.
    pub warnings: Vec<String>,
}

/// Collects each filter's errors against the reference.
#[derive(Default)]
struct Errors {
    by_filter: Vec<(FilterKind, Vec<PoseError>)>,
}

impl Sink for Errors {
    fn estimate(&mut self, _: &SinkEstimate<'_>) -> Result<(), SinkError> {
        Ok(())
    }

    fn pose_error(&mut self, kind: FilterKind, error: &PoseError) -> Result<(), SinkError> {
        match self.by_filter.iter_mut().find(|(k, _)| *k == kind) {
            Some((_, v)) => v.push(*error),
            None => self.by_filter.push((kind, vec![*error])),
        }
        Ok(())
    }
}

/// The score of one filter's errors inside the outage `[start_ns, end_ns)`.
fn score(kind: FilterKind, errors: &[PoseError], start_ns: i64, path_m: f64) -> OutageScore {
    let first = errors.first();
    let growth = |e: &PoseError| {
        first.map_or(f64::NAN, |f| (e.offset_m[0] - f.offset_m[0]).hypot(e.offset_m[1] - f.offset_m[1]))
    };
    let checkpoint = |e: &PoseError| Checkpoint { error_m: e.position_m, growth_m: growth(e) };
    let at = CHECKPOINTS_S.map(|c| {
        let t = start_ns.saturating_add((c * 1e9) as i64);
        errors.iter().find(|e| e.stamp_ns >= t).map(checkpoint)
    });
    OutageScore { kind, at, end: errors.last().map(checkpoint), path_m }
}

/// Run the sweep of `sweep` over the input of `spec` (its filters, config, truth and time
/// offset; its outage and outputs are ignored: each outage is the sweep's, and nothing is
/// written).
pub fn sweep(spec: &RunSpec, sweep: &SweepSpec) -> Result<SweepReport, RunError> {
    sweep.validate()?;
    sweep_opened(spec, open_input(spec)?, sweep)
}

/// [`sweep`] over an input already opened (a Python drive's streams; `spec.input` names it).
pub fn sweep_opened(spec: &RunSpec, opened: Opened<'_>, sweep: &SweepSpec) -> Result<SweepReport, RunError> {
    sweep.validate()?;
    let name = spec.input_name();
    let read = read_into(opened.source);
    if let Some(e) = read.error {
        return Err(RunError::Source(e));
    }
    let streams = read.streams;
    let alignment = opened.alignment;
    let span = streams_span(&streams).ok_or_else(|| RunError::Usage(format!("{name}: no measurements")))?;
    let end_ns = read.end_ns.unwrap_or(span.1).max(span.1);
    let log_s = (end_ns - span.0) as f64 * 1e-9;
    let truth = match &spec.truth {
        Some(TruthInput::File(path)) => {
            let origin = spec.config.filter.origin;
            let (_, _, rows) =
                TruthReader::open(path, origin).and_then(TruthReader::read_all).map_err(RunError::Source)?;
            Some(TruthInput::Rows(rows.into()))
        }
        other => other.clone(),
    };
    let reference = if truth.is_some() { SweepReference::Truth } else { SweepReference::WithheldGnss };
    let mut windows = Vec::new();
    let mut too_long = Vec::new();
    for &length in &sweep.lengths_s {
        let mut start = sweep.warmup_s;
        let before = windows.len();
        while start + length + REACQUIRE_S <= log_s {
            windows.push((length, start));
            start += sweep.step_s;
        }
        if windows.len() == before {
            too_long.push(length);
        }
    }
    let mut base = spec.clone();
    base.wiring = Some(crate::finding::Wiring::of(spec));
    base.input = Input::Memory { name: name.clone() };
    base.truth = truth;
    base.outputs = crate::spec::Outputs::default();
    base.collect_series = false;
    base.smooth = false;
    base.time_offset = None;
    let wheel_kind = streams.wheel_kind()?;
    // The whole log once with GNSS throughout: the configuration check judges the setup as
    // `run` does (an impossible one stops the sweep with its error; its warnings and the run's
    // others go with the report), before any outage is scored on it.
    let warnings = {
        let source = streams.streams(wheel_kind).source(&name)?;
        let opened = Opened { source: Box::new(source), alignment, end_ns: Some(end_ns) };
        let whole = crate::engine::run_source(&base, opened, &mut [], &mut NoProgress)?;
        whole.warnings().iter().map(ToString::to_string).collect()
    };
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Outage, Vec<FilterKind>)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..sweep.jobs.clamp(1, 64) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(length_s, start_s)) = windows.get(i) else { break };
                    let (outage, kinds) = run_one(&base, &streams, wheel_kind, end_ns, length_s, start_s);
                    results
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .push((i, outage, kinds));
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_else(std::sync::PoisonError::into_inner);
    results.sort_by_key(|r| r.0);
    let kinds = results.iter().find(|r| !r.2.is_empty()).map(|r| r.2.clone()).unwrap_or_default();
    let outages: Vec<Outage> = results.into_iter().map(|r| r.1).collect();
    if let Some(failed) =
        outages.iter().find(|o| o.failure.is_some()).filter(|_| outages.iter().all(|o| o.failure.is_some()))
    {
        return Err(RunError::Usage(format!(
            "{name}: no outage of the sweep ran; the first: {}",
            failed.failure.as_deref().unwrap_or("")
        )));
    }
    let lengths = stats(&sweep.lengths_s, &kinds, &outages);
    let verdict = lengths
        .iter()
        .rev()
        .find(|l| l.outages >= VERDICT_MIN_OUTAGES)
        .and_then(|l| {
            let scores: Vec<Score> = l
                .filters
                .iter()
                .map(|f| Score { kind: f.kind, value: f.end_growth_pct.map_or(f64::NAN, |s| s.p80) })
                .collect();
            let figure = format!(
                "P80 over {} outages of {:.0} s of the error's growth since the cut at the outage's end (% of the \
                 distance driven)",
                l.outages, l.length_s
            );
            Verdict::new(&scores, &figure, " %", reference.describe())
        });
    Ok(SweepReport {
        input: name,
        reference,
        log_s,
        spec: sweep.clone(),
        kinds,
        outages,
        lengths,
        verdict,
        too_long,
        warnings,
    })
}

/// The first and last stamps of `streams`.
fn streams_span(s: &OwnedStreams) -> Option<(i64, i64)> {
    let all = [&s.wheel_stamp_ns, &s.gyro_stamp_ns, &s.fix_stamp_ns, &s.velocity_stamp_ns, &s.speed_stamp_ns];
    let first = all.iter().filter_map(|v| v.first()).min()?;
    let last = all.iter().filter_map(|v| v.last()).max()?;
    Some((*first, *last))
}

/// One outage: the engine over the streams with GNSS cut from `start_s` for `length_s`.
fn run_one(
    base: &RunSpec,
    streams: &OwnedStreams,
    wheel_kind: crate::memory::WheelKind,
    end_ns: i64,
    length_s: f64,
    start_s: f64,
) -> (Outage, Vec<FilterKind>) {
    let mut outage = Outage { length_s, start_s, scores: Vec::new(), failure: None };
    let mut spec = base.clone();
    spec.outage = match OutageSpec::new(start_s, start_s + length_s) {
        Ok(o) => Some(o),
        Err(e) => {
            outage.failure = Some(e.to_string());
            return (outage, Vec::new());
        }
    };
    let name = base.input_name();
    let source = match streams.streams(wheel_kind).source(&name) {
        Ok(s) => s,
        Err(e) => {
            outage.failure = Some(e.to_string());
            return (outage, Vec::new());
        }
    };
    let mut errors = Errors::default();
    let opened = Opened { source: Box::new(source), alignment: None, end_ns: Some(end_ns) };
    let report = match crate::engine::run_source(&spec, opened, &mut [&mut errors], &mut NoProgress) {
        Ok(r) => r,
        Err(e) => {
            outage.failure = Some(e.to_string());
            return (outage, Vec::new());
        }
    };
    let kinds: Vec<FilterKind> = report.filters.iter().map(crate::report::FilterReport::kind).collect();
    for f in &report.filters {
        let kind = f.kind();
        let Some(window) = f.summary.outage else { continue };
        let errors: &[PoseError] =
            errors.by_filter.iter().find(|(k, _)| *k == kind).map_or(&[], |(_, v)| v.as_slice());
        let inside: Vec<PoseError> = errors.iter().filter(|e| window.contains(e.stamp_ns)).copied().collect();
        let path_m = f.summary.metrics.map_or(f64::NAN, |m| m.path_length_m);
        outage.scores.push(score(kind, &inside, window.start_ns, path_m));
    }
    (outage, kinds)
}

/// The statistics per length and filter.
fn stats(lengths_s: &[f64], kinds: &[FilterKind], outages: &[Outage]) -> Vec<LengthStats> {
    lengths_s
        .iter()
        .map(|&length_s| {
            let of_length: Vec<&Outage> = outages
                .iter()
                .filter(|o| o.length_s.to_bits() == length_s.to_bits() && o.failure.is_none())
                .collect();
            let filters = kinds
                .iter()
                .map(|&kind| {
                    let scores: Vec<&OutageScore> =
                        of_length.iter().filter_map(|o| o.scores.iter().find(|s| s.kind == kind)).collect();
                    let at = core::array::from_fn(|i| {
                        if CHECKPOINTS_S[i] >= length_s {
                            return (None, None);
                        }
                        let points: Vec<Checkpoint> = scores.iter().filter_map(|s| s.at[i]).collect();
                        (
                            Stat::of(points.iter().map(|c| c.error_m)),
                            Stat::of(points.iter().map(|c| c.growth_m)),
                        )
                    });
                    FilterStats {
                        kind,
                        at,
                        end_pct: Stat::of(scores.iter().map(|s| s.end_pct())),
                        end_growth_pct: Stat::of(scores.iter().map(|s| s.end_growth_pct())),
                    }
                })
                .collect();
            LengthStats { length_s, outages: of_length.len(), filters }
        })
        .collect()
}

impl SweepReport {
    /// The table the CLI prints: per length and filter, P50 / P80 / max of the error and its
    /// growth at each checkpoint (m) and at the end (% of distance), then the verdict.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut t = String::new();
        let _ = writeln!(
            t,
            "outage sweep of {} ({:.0} s): outages every {:.0} s after {:.0} s, GNSS back {REACQUIRE_S:.0} s after each; \
             scored {}",
            self.input,
            self.log_s,
            self.spec.step_s,
            self.spec.warmup_s,
            self.reference.describe()
        );
        let _ = writeln!(
            t,
            "error (growth since the cut), P50 / P80 / max: metres at 10/30/60/120 s into the outage, % of the distance \
             driven at its end; one frame throughout (never re-aligned per outage)"
        );
        let stat = |s: Option<Stat>, unit: &str| {
            s.map_or_else(|| "-".to_owned(), |s| format!("{:.2} / {:.2} / {:.2}{unit}", s.p50, s.p80, s.max))
        };
        for l in &self.lengths {
            let _ = writeln!(t, "\n{:.0} s outages ({} of them)", l.length_s, l.outages);
            for f in &l.filters {
                let _ = write!(t, "  {:13}", f.kind.name());
                for (i, c) in CHECKPOINTS_S.iter().enumerate() {
                    if *c < l.length_s {
                        let (e, g) = f.at[i];
                        let _ = write!(t, "  {c:.0} s: {} ({})", stat(e, " m"), stat(g, " m"));
                    }
                }
                let _ = writeln!(t, "  end: {} ({})", stat(f.end_pct, " %"), stat(f.end_growth_pct, " %"));
            }
        }
        for l in &self.too_long {
            let _ =
                writeln!(t, "\n{l:.0} s outages: none fits the {:.0} s log after the warm-up", self.log_s);
        }
        match &self.verdict {
            Some(v) => {
                let _ = writeln!(t, "\nverdict: {v}");
            }
            None => {
                let _ = writeln!(
                    t,
                    "\nverdict: none (fewer than {VERDICT_MIN_OUTAGES} outages of any length: a longer log, a shorter \
                     --step or shorter outages)"
                );
            }
        }
        t
    }

    /// [`SweepReport::to_json`] as indented text (what `sweep --json` writes).
    pub fn to_json_text(&self) -> String {
        serde_json::to_string_pretty(&self.to_json()).unwrap_or_default()
    }

    /// The report as JSON (stable keys; NaN as null).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::{Value, json};
        let num = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
        let stat = |s: Option<Stat>| {
            s.map_or(
                Value::Null,
                |s| json!({"p50": num(s.p50), "p80": num(s.p80), "max": num(s.max), "n": s.n}),
            )
        };
        let checkpoint = |c: Option<Checkpoint>| {
            c.map_or(Value::Null, |c| json!({"error_m": num(c.error_m), "growth_m": num(c.growth_m)}))
        };
        json!({
            "input": self.input,
            "reference": match self.reference { SweepReference::Truth => "truth", SweepReference::WithheldGnss => "withheld_gnss" },
            "reference_text": self.reference.describe(),
            "log_s": num(self.log_s),
            "lengths_s": self.spec.lengths_s,
            "step_s": self.spec.step_s,
            "warmup_s": self.spec.warmup_s,
            "checkpoints_s": CHECKPOINTS_S,
            "filters": self.kinds.iter().map(|k| k.name()).collect::<Vec<_>>(),
            "too_long_s": self.too_long,
            "warnings": self.warnings,
            "stats": self.lengths.iter().map(|l| json!({
                "length_s": l.length_s,
                "outages": l.outages,
                "filters": l.filters.iter().map(|f| json!({
                    "filter": f.kind.name(),
                    "at": CHECKPOINTS_S.iter().zip(&f.at).map(|(c, (e, g))| json!({
                        "t_s": c, "error_m": stat(*e), "growth_m": stat(*g),
                    })).collect::<Vec<_>>(),
                    "end_pct": stat(f.end_pct),
                    "end_growth_pct": stat(f.end_growth_pct),
                })).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "outages": self.outages.iter().map(|o| json!({
                "length_s": o.length_s,
                "start_s": o.start_s,
                "failure": o.failure,
                "scores": o.scores.iter().map(|s| json!({
                    "filter": s.kind.name(),
                    "at": s.at.iter().map(|c| checkpoint(*c)).collect::<Vec<_>>(),
                    "end": checkpoint(s.end),
                    "path_m": num(s.path_m),
                    "end_pct": num(s.end_pct()),
                    "end_growth_pct": num(s.end_growth_pct()),
                })).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "verdict": self.verdict.as_ref().map(|v| json!({
                "filter": v.kind.name(),
                "text": v.to_string(),
                "figure": v.figure,
                "ranked": v.ranked.iter().map(|s| json!({"filter": s.kind.name(), "value": num(s.value)})).collect::<Vec<_>>(),
            })),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_are_percentiles_of_the_finite_values() {
        let s = Stat::of([3.0, 1.0, f64::NAN, 2.0, 4.0, 5.0]).unwrap();
        assert_eq!((s.n, s.p50.to_bits(), s.max.to_bits()), (5, 3.0_f64.to_bits(), 5.0_f64.to_bits()));
        assert!((s.p80 - 4.2).abs() < 1e-12, "{}", s.p80);
        assert!(Stat::of([f64::NAN]).is_none());
    }

    #[test]
    fn growth_is_the_error_vector_since_the_cut() {
        // 1 m north at the cut, then 3 m east of that: error 3.16 m, growth 3 m.
        let e = |t_s: f64, east: f64, north: f64| PoseError {
            stamp_ns: (t_s * 1e9) as i64,
            position_m: east.hypot(north),
            heading_rad: 0.0,
            offset_m: [east, north],
        };
        let errors = [e(0.1, 0.0, 1.0), e(10.0, 1.0, 1.0), e(30.0, 3.0, 1.0)];
        let s = score(FilterKind::Fused, &errors, 0, 200.0);
        let at10 = s.at[0].unwrap();
        assert!((at10.error_m - 2.0_f64.sqrt()).abs() < 1e-12 && (at10.growth_m - 1.0).abs() < 1e-12);
        let end = s.end.unwrap();
        assert!(
            (end.growth_m - 3.0).abs() < 1e-12
                && (s.end_pct() - 100.0 * 10.0_f64.sqrt() / 200.0).abs() < 1e-12
        );
        assert!(s.at[2].is_none(), "no reference 60 s in");
    }

    #[test]
    fn bad_sweeps_name_the_option() {
        for (spec, option) in [
            (SweepSpec { lengths_s: vec![], ..SweepSpec::default() }, "--outage"),
            (SweepSpec { lengths_s: vec![-1.0], ..SweepSpec::default() }, "--outage"),
            (SweepSpec { step_s: 0.0, ..SweepSpec::default() }, "--step"),
            (SweepSpec { warmup_s: f64::NAN, ..SweepSpec::default() }, "--warmup"),
        ] {
            let e = spec.validate().unwrap_err().to_string();
            assert!(e.contains(option), "{e}");
        }
        assert_eq!(SweepSpec::parse_lengths("10, 20").unwrap(), [10.0, 20.0]);
        assert!(SweepSpec::parse_lengths("10,x").unwrap_err().to_string().contains("10,x"));
    }
}
