//! What makes a run not what it seems, as one typed list ([`RunReport::warnings`]) rendered
//! once: the CLI prints each as `warning: {w}` on stderr, Python warns `WsnavWarning(str(w))`,
//! Dask counts them. The text is written here, beside its variant, and nowhere else.

use core::fmt;

use wsnav_core::session::FilterKind;
use wsnav_io::decode::DecodeError;
use wsnav_io::source::Sensor;

use crate::report::{RunReport, secs};

/// Offsets above this (s) on one clock are not a receiver's latency but a clock error.
pub const LOUD_OFFSET_S: f64 = 0.5;

/// Estimates that start (or end) this long (s) after the first (before the last) stamp of the
/// log are named: the run covers less than it was asked to.
pub const UNCOVERED_S: f64 = 5.0;

/// A given time offset this far (s) from the speeds' estimate (and 5 of its sigmas) is named.
pub const FAR_OFFSET_S: f64 = 0.25;

/// Fixes (used or gated) before "most were gated" is said.
pub const MIN_FIXES_JUDGED: u64 = 20;

/// A filter's counter that says the run is not what it seems.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Counter {
    /// Wheel angle wraps unwrapped.
    WheelWraps,
    /// A wheel sensor stuck while the other turned.
    WheelStuck,
    /// The GNSS course turned round after a standstill with unsigned wheels.
    DirectionChanges,
    /// The warm-start calibration was reopened.
    CalibrationReopened,
    /// The gyro was declared faulty.
    GyroFaults,
    /// The wheel clock jumped back.
    ClockResets,
    /// The radii stepped across a standstill (a tyre changed) and were learnt again.
    RadiusSteps,
}

/// One warning of a run. Inputs and filters are named in the variants, so that the text says
/// where.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Warning {
    /// A configuration that was not used because one that wins was given.
    ConfigNotUsed {
        /// The file not used.
        unused: String,
        /// What was used instead.
        instead: String,
    },
    /// Messages skipped (undecodable, late, stray stamps, ...).
    Skipped {
        /// The input.
        input: String,
        /// How many.
        total: u64,
        /// The first few, `topic message N: why`.
        first: Vec<String>,
    },
    /// A channel that could be a sensor is refused for its layout.
    RefusedChannel {
        /// The input.
        input: String,
        /// Topic.
        topic: String,
        /// Schema.
        schema: String,
        /// Sensor.
        sensor: &'static str,
        /// Why.
        why: String,
    },
    /// Frozen header stamps rebuilt from log times.
    RebuiltStamps {
        /// The input.
        input: String,
        /// Topic.
        topic: String,
        /// How many.
        count: u64,
        /// The longest freeze (s).
        longest_s: f64,
        /// First message index.
        first_index: u64,
    },
    /// Messages later in the file than the reorder window reaches.
    Late {
        /// The input.
        input: String,
        /// How many were skipped.
        count: u64,
        /// The window in use (s).
        window_s: f64,
        /// The window that would place them (s).
        needed_s: f64,
    },
    /// Lone stamps far from their channel's others.
    StrayStamps {
        /// The input.
        input: String,
        /// How many.
        count: u64,
    },
    /// Stamps repeated (frozen clock) that could not be rebuilt.
    RepeatedStamps {
        /// The input.
        input: String,
        /// How many.
        count: u64,
    },
    /// A gyro filter read no gyro sample (an IMU channel without messages).
    NoGyroSample {
        /// The input.
        input: String,
        /// The filter.
        filter: FilterKind,
    },
    /// The fused filter read no gyro sample: it ran as the wheel-speed filter with the effective
    /// track.
    FusedWithoutGyro {
        /// The input.
        input: String,
    },
    /// Two filters' outputs are in different ENU frames.
    OriginsDiffer {
        /// The first filter.
        first: FilterKind,
        /// The other.
        other: FilterKind,
    },
    /// GNSS fixes at exactly (0, 0) refused.
    NullIsland {
        /// The filter.
        filter: FilterKind,
        /// How many.
        count: u64,
        /// `; first ... at ... s: why`.
        first: String,
    },
    /// Measurements of a kind refused.
    Refused {
        /// The filter.
        filter: FilterKind,
        /// The kind (`wheels`, `gyro`, `gnss_fix`, `gnss_velocity`).
        kind: &'static str,
        /// How many.
        count: u64,
        /// `; first ... at ... s: why`.
        first: String,
    },
    /// A counter of [`Counter`].
    Count {
        /// The filter.
        filter: FilterKind,
        /// Which.
        counter: Counter,
        /// How often.
        count: u64,
    },
    /// Smoothing failed; the forward estimates were written.
    SmoothingFailed {
        /// The filter.
        filter: FilterKind,
        /// Why.
        why: String,
    },
    /// The GNSS is far from the wheels in time on one clock.
    GnssOffset {
        /// The input.
        input: String,
        /// The offset (s, positive: GNSS late).
        offset_s: f64,
    },
    /// A filter gave no estimate at all.
    NoEstimates {
        /// The filter.
        filter: FilterKind,
        /// Why.
        why: String,
    },
    /// Estimates cover less of the log than asked: none at its start (or end).
    Uncovered {
        /// The filter.
        filter: FilterKind,
        /// Seconds from the first stamp to the first estimate (at the start), or from the last
        /// estimate to the last stamp (at the end).
        gap_s: f64,
        /// At the start (else at the end).
        at_start: bool,
        /// Why.
        why: String,
    },
    /// The configuration check found a configured value implausible (the filter followed the
    /// data), or a warm start's calibration disagreeing (dropped): [`crate::finding`].
    Check {
        /// The filter.
        filter: FilterKind,
        /// The finding in words.
        text: String,
    },
    /// A text log's own clock jumped back (a reboot): its parts are on two clocks.
    ClockJumped {
        /// The file.
        input: String,
        /// Where (`line N (61.2 s back)`), in file order.
        at: Vec<String>,
    },
    /// NMEA dates corrected for a GPS week rollover.
    WeekRollover {
        /// The file.
        input: String,
        /// The first date as written, `YYYY-MM-DD`.
        written: String,
        /// As corrected.
        corrected: String,
    },
    /// A given time offset far from the one the speeds say.
    TimeOffsetFar {
        /// The offset given (s).
        given_s: f64,
        /// The offset the speeds say (s), and its 1-sigma.
        estimate_s: f64,
        /// Its 1-sigma (s).
        sigma_s: f64,
    },
    /// Most GNSS fixes were gated: the filter's model and the GNSS disagree.
    MostFixesGated {
        /// The filter.
        filter: FilterKind,
        /// Gated fixes.
        gated: u64,
        /// Fixes used or gated.
        seen: u64,
    },
    /// Tyre events were asked for, and the monitor never left its learning phase.
    TyreMonitorLearning {
        /// The filter.
        filter: FilterKind,
        /// Seconds of log it ran over.
        duration_s: f64,
    },
    /// The truth file has no row inside the log (or none inside the outage).
    TruthUnused {
        /// Rows read.
        rows: u64,
        /// What the rows missed.
        what: &'static str,
    },
}

impl fmt::Display for Warning {
    #[allow(clippy::too_many_lines)]
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ConfigNotUsed { unused, instead } => write!(
                f,
                "config: {unused} (beside the log) is not used: {instead} was given and wins; the two differ"
            ),
            Self::Skipped { input, total, first } => {
                write!(f, "{input}: {total} messages skipped; first: {}", first.join("; "))
            }
            Self::RefusedChannel { input, topic, schema, sensor, why } => {
                write!(f, "{input}: {topic} ({schema}) is not read as {sensor}: {why}")
            }
            Self::RebuiltStamps { input, topic, count, longest_s, first_index } => write!(
                f,
                "{input}: {topic}: {count} header stamps rebuilt from the log times (the stamps stood still for up to \
                 {longest_s:.1} s, from message {first_index}: a frozen clock)"
            ),
            Self::Late { input, count, window_s, needed_s } => write!(
                f,
                "{input}: {count} messages came later in the file than the reorder window of {window_s:.1} s of log time \
                 reaches and were skipped (the outputs stay in stamp order); [input] reorder_window_s = {needed_s:.1} \
                 would place them"
            ),
            Self::StrayStamps { input, count } => write!(
                f,
                "{input}: {count} messages with a lone stamp far from their channel's others (stamped 0, or years away) \
                 were skipped; the log's time is that of the bulk of its stamps"
            ),
            Self::RepeatedStamps { input, count } => write!(
                f,
                "{input}: {count} messages repeated their channel's previous stamp (a frozen clock) and the log times \
                 could not rebuild them: skipped, a gap the filters bridge"
            ),
            Self::NoGyroSample { input, filter } => {
                write!(f, "{input}: {} read no gyro sample: its heading is the wheels' alone", filter.name())
            }
            Self::FusedWithoutGyro { input } => write!(
                f,
                "{input}: no gyro samples: fused is the wheel-speed filter with the effective track on this log"
            ),
            Self::OriginsDiffer { first, other } => write!(
                f,
                "{} and {} have different ENU origins; the CSV's east/north columns of {} are in its own frame",
                first.name(),
                other.name(),
                other.name()
            ),
            Self::NullIsland { filter, count, first } => write!(
                f,
                "{}: {count} GNSS fixes at latitude 0, longitude 0 exactly refused (Null Island: a receiver's default \
                 before it has a fix){first}",
                filter.name()
            ),
            Self::Refused { filter, kind, count, first } => {
                write!(f, "{}: {count} {kind} measurements refused{first}", filter.name())
            }
            Self::Count { filter, counter, count } => {
                let name = filter.name();
                match counter {
                    Counter::WheelWraps => write!(
                        f,
                        "{name}: {count} wheel angle wraps unwrapped (an angle jumped by whole turns where a small step \
                         was due: angles published modulo 2 pi?); set [joints] angle_wraps = true if they are"
                    ),
                    Counter::WheelStuck => write!(
                        f,
                        "{name}: a wheel sensor stuck while the other turned ({count} times); its turns were rebuilt \
                         from the other wheel and the yaw, speed updates held meanwhile"
                    ),
                    Counter::DirectionChanges => write!(
                        f,
                        "{name}: the GNSS course turned round after a standstill {count} times with unsigned wheels: \
                         taken as the car changing direction (yaw turned by pi)"
                    ),
                    Counter::CalibrationReopened => write!(
                        f,
                        "{name}: the calibration it started from was reopened {count} times: the GNSS contradicted it \
                         (another car's, a tyre changed), so it was learnt again"
                    ),
                    Counter::GyroFaults => write!(
                        f,
                        "{name}: the gyro disagreed with the wheels and was declared faulty {count} times; the wheels \
                         took over"
                    ),
                    Counter::RadiusSteps => write!(
                        f,
                        "{name}: the radii stepped across a standstill {count} times (the GNSS contradicted them for 15 s \
                         and more after the car stood: a tyre changed?); they were learnt again from the GNSS"
                    ),
                    Counter::ClockResets => {
                        write!(
                            f,
                            "{name}: the wheel clock jumped back {count} times; the filter restarted its clock"
                        )
                    }
                }
            }
            Self::SmoothingFailed { filter, why } => {
                write!(f, "{}: smoothing failed ({why}); the forward estimates were written", filter.name())
            }
            Self::GnssOffset { input, offset_s } => {
                let s = *offset_s;
                let hint = if (s.abs() - 18.0).abs() < 1.5 {
                    " (GPS time is 18 s ahead of UTC: is one stream stamped in GPS time?)"
                } else {
                    ""
                };
                write!(
                    f,
                    "{input}: the GNSS is {:.3} s {} the wheels{hint}; fixes are compared with wheel data from another \
                     moment (expect gated fixes and large errors): rerun with --time-offset auto (or --time-offset {s:.3})",
                    s.abs(),
                    if s > 0.0 { "late against" } else { "early against" }
                )
            }
            Self::NoEstimates { filter, why } => write!(f, "{}: no estimates: {why}", filter.name()),
            Self::Uncovered { filter, gap_s, at_start: true, why } => {
                write!(f, "{}: no estimates for the first {gap_s:.1} s of the log: {why}", filter.name())
            }
            Self::Uncovered { filter, gap_s, at_start: false, why } => {
                write!(f, "{}: no estimates for the last {gap_s:.1} s of the log: {why}", filter.name())
            }
            Self::Check { filter, text } => write!(f, "{}: {text}", filter.name()),
            Self::ClockJumped { input, at } => write!(
                f,
                "{input}: the log's own clock jumps back at {} (a device reboot?): the stamps after it are on another \
                 clock, which one time offset cannot put on the GNSS's; only the part that meets the GNSS is estimated: \
                 split the log there and run each part",
                at.join(", ")
            ),
            Self::WeekRollover { input, written, corrected } => write!(
                f,
                "{input}: the NMEA dates begin on {written}, before 2010: taken as a GPS week rollover (a receiver's \
                 10-bit week counter, 1024 weeks early) and stamped from {corrected} on"
            ),
            Self::TimeOffsetFar { given_s, estimate_s, sigma_s } => write!(
                f,
                "--time-offset {given_s:.3} is {:.3} s from the offset the wheel and GNSS speeds say ({estimate_s:.3} s +- \
                 {sigma_s:.3} s): fixes are compared with wheel data from another moment (expect gated fixes and large \
                 errors); rerun without --time-offset (the estimate is used) or with --time-offset {estimate_s:.3}",
                (given_s - estimate_s).abs()
            ),
            Self::MostFixesGated { filter, gated, seen } => write!(
                f,
                "{}: {gated} of {seen} GNSS fixes were gated: the filter's model and the GNSS disagree (a wrong time \
                 offset, lever arm, wheel mapping or unit?), so the estimates do not follow the GNSS",
                filter.name()
            ),
            Self::TyreMonitorLearning { filter, duration_s } => write!(
                f,
                "{}: the tyre monitor was still learning its baseline at the end of the drive ({duration_s:.0} s; it \
                 watches after 3-6 minutes of driving with GNSS): no tyre event could be raised on this drive",
                filter.name()
            ),
            Self::TruthUnused { rows, what } => {
                write!(f, "truth: {rows} rows read, {what}: nothing scored against it")
            }
        }
    }
}

impl RunReport {
    /// Every warning of the run, in the order the CLI prints them.
    pub fn warnings(&self) -> Vec<Warning> {
        let mut w = Vec::new();
        let input = self.input.clone();
        if let (Some(unused), Some(instead)) = (&self.config.unused, &self.config.instead) {
            w.push(Warning::ConfigNotUsed { unused: unused.display().to_string(), instead: instead.clone() });
        }
        if !self.skipped.is_empty() {
            w.push(Warning::Skipped {
                input: input.clone(),
                total: self.skipped.values().sum(),
                first: self
                    .skipped_first
                    .iter()
                    .map(|s| format!("{} message {}: {}", s.topic, s.index, s.reason))
                    .collect(),
            });
        }
        self.source_warnings(&mut w);
        if self.read_none(Sensor::Imu) {
            for f in self.filters.iter().filter(|f| f.kind().uses_gyro()) {
                w.push(Warning::NoGyroSample { input: input.clone(), filter: f.kind() });
            }
            if self.filters.iter().any(|f| f.kind() == FilterKind::Fused) {
                w.push(Warning::FusedWithoutGyro { input: input.clone() });
            }
        }
        if let Some(first) = self.filters.first()
            && let Some(origin) = first.output_origin
            && let Some(other) =
                self.filters[1..].iter().find(|f| f.output_origin.is_some_and(|o| o != origin))
        {
            w.push(Warning::OriginsDiffer { first: first.kind(), other: other.kind() });
        }
        let t0 = self.span_ns.map_or(0, |s| s.0);
        for f in &self.filters {
            self.filter_warnings(&mut w, f, t0);
        }
        match (&self.alignment, &self.latency) {
            // A given offset: what the speeds say beside it (text logs), or what is left after it
            // (an MCAP log moved onto its GNSS clock).
            (Some(a), latency) if a.given => {
                let estimate = match (&a.estimate, latency) {
                    (Some(e), _) => Some((e.offset_s(), e.sigma_s, e.ambiguous())),
                    (None, Some(Ok(e))) => {
                        Some((a.offset_ns as f64 * 1e-9 + e.offset_s(), e.sigma_s, e.ambiguous()))
                    }
                    _ => None,
                };
                let given_s = a.offset_ns as f64 * 1e-9;
                if let Some((estimate_s, sigma_s, false)) = estimate
                    && (given_s - estimate_s).abs() > FAR_OFFSET_S.max(5.0 * sigma_s)
                {
                    w.push(Warning::TimeOffsetFar { given_s, estimate_s, sigma_s });
                }
            }
            (_, Some(Ok(e))) if e.offset_s().abs() > LOUD_OFFSET_S => {
                w.push(Warning::GnssOffset { input: input.clone(), offset_s: e.offset_s() });
            }
            _ => {}
        }
        if self.truth
            && self.outage.is_some()
            && self.filters.iter().any(|f| f.first_output.is_some())
            && self.filters.iter().all(|f| f.summary.metrics.is_none())
        {
            let rows = self.filters.first().map_or(0, |f| f.truth_rows);
            let what = if rows == 0 {
                "none at or before the log's last stamp (another clock? seconds against nanoseconds?)"
            } else {
                "none inside the outage met an estimate"
            };
            w.push(Warning::TruthUnused { rows, what });
        }
        w
    }

    fn source_warnings(&self, w: &mut Vec<Warning>) {
        let input = &self.input;
        let d = &self.diagnostics;
        for r in &d.refused_channels {
            w.push(Warning::RefusedChannel {
                input: input.clone(),
                topic: r.topic.clone(),
                schema: r.schema_name.clone(),
                sensor: r.sensor.name(),
                why: r.why.clone(),
            });
        }
        for r in &d.rebuilt_stamps {
            w.push(Warning::RebuiltStamps {
                input: input.clone(),
                topic: r.topic.clone(),
                count: r.count,
                longest_s: r.longest_frozen_ns as f64 * 1e-9,
                first_index: r.first_index,
            });
        }
        let count = |reason: &str| -> u64 {
            self.skipped.iter().filter(|((_, r), _)| r == reason).map(|(_, n)| n).sum()
        };
        if let Some(needed) = d.needed_reorder_window_ns {
            w.push(Warning::Late {
                input: input.clone(),
                count: count(
                    DecodeError::Late { stamp_ns: 0, released_ns: 0, needed_window_ns: 0 }.summary(),
                ),
                window_s: d.reorder_window_ns as f64 * 1e-9,
                needed_s: (needed as f64 * 1e-9 * 1.1).max(0.1).ceil(),
            });
        }
        if !d.clock_jumps.is_empty() {
            let mut by_file: Vec<(String, Vec<String>)> = Vec::new();
            for j in &d.clock_jumps {
                let at = format!("line {} ({:.1} s back)", j.line, j.back_ns as f64 * 1e-9);
                match by_file.iter_mut().find(|(f, _)| *f == j.topic) {
                    Some((_, v)) => v.push(at),
                    None => by_file.push((j.topic.clone(), vec![at])),
                }
            }
            for (input, at) in by_file {
                w.push(Warning::ClockJumped { input, at });
            }
        }
        for c in &d.date_corrections {
            w.push(Warning::WeekRollover {
                input: c.topic.clone(),
                written: wsnav_io::nmea::civil_date(c.written_days),
                corrected: wsnav_io::nmea::civil_date(c.corrected_days),
            });
        }
        let stray = count(DecodeError::StrayStamp { stamp_ns: 0, around_ns: 0 }.summary());
        if stray > 0 {
            w.push(Warning::StrayStamps { input: input.clone(), count: stray });
        }
        let frozen = count(DecodeError::RepeatedStamp { stamp_ns: 0, run: 0 }.summary());
        if frozen > 0 {
            w.push(Warning::RepeatedStamps { input: input.clone(), count: frozen });
        }
    }

    fn filter_warnings(&self, w: &mut Vec<Warning>, f: &crate::report::FilterReport, t0: i64) {
        let kind = f.kind();
        if let Some(sm) = &f.smoothing
            && let Some(why) = &sm.failure
        {
            w.push(Warning::SmoothingFailed { filter: kind, why: why.to_string() });
        }
        if f.null_island.count > 0 {
            w.push(Warning::NullIsland {
                filter: kind,
                count: f.null_island.count,
                first: Self::first_text(&f.null_island, t0),
            });
        }
        for (name, r) in Self::refusal_kinds().iter().zip(&f.refused) {
            if r.count > 0 {
                w.push(Warning::Refused {
                    filter: kind,
                    kind: name,
                    count: r.count,
                    first: Self::first_text(r, t0),
                });
            }
        }
        for finding in
            f.summary.findings.iter().filter(|x| x.severity() == wsnav_core::check::Severity::Warning)
        {
            let text = crate::finding::Described { finding, wiring: &self.wiring }.to_string();
            w.push(Warning::Check { filter: kind, text });
        }
        let st = &f.summary.stats;
        for (counter, count) in [
            (Counter::WheelWraps, if self.angle_wraps_declared { 0 } else { st.wheel_wraps }),
            (Counter::WheelStuck, st.wheel_stuck),
            (Counter::DirectionChanges, st.direction_changes),
            (Counter::CalibrationReopened, st.calibration_reopened),
            (Counter::GyroFaults, st.gyro_faults),
            (Counter::ClockResets, st.clock_resets),
            (Counter::RadiusSteps, st.radius_steps),
        ] {
            if count > 0 {
                w.push(Warning::Count { filter: kind, counter, count });
            }
        }
        let x = &f.summary.fixes;
        let seen = x.used + x.gated;
        if seen >= MIN_FIXES_JUDGED && 2 * x.gated > seen {
            w.push(Warning::MostFixesGated { filter: kind, gated: x.gated, seen });
        }
        if self.tyre_events && f.tyre_monitor == Some(None) && f.first_output.is_some() {
            w.push(Warning::TyreMonitorLearning {
                filter: kind,
                duration_s: self.duration_s().unwrap_or(0.0),
            });
        }
        self.coverage_warnings(w, f, t0);
    }

    /// No estimates, or none for part of the log: why.
    fn coverage_warnings(&self, w: &mut Vec<Warning>, f: &crate::report::FilterReport, t0: i64) {
        let kind = f.kind();
        let Some((first, last)) = self.span_ns else { return };
        let Some((a, b)) = f.first_output.zip(f.last_output) else {
            w.push(Warning::NoEstimates { filter: kind, why: self.why_none(f) });
            return;
        };
        let start_gap = secs(a, first);
        if start_gap > UNCOVERED_S {
            let why = if self.outage.is_some_and(|o| o.start_ns <= first.saturating_add(1_000_000_000)) {
                "the GNSS outage began before the filter had its first fix and course; it started when GNSS came back"
                    .to_owned()
            } else {
                format!(
                    "the filter starts at its first GNSS fix and course ({:.1} s after the first stamp){}",
                    secs(a, t0),
                    if self.smoothed { "; smoothing cannot reach back before it" } else { "" }
                )
            };
            w.push(Warning::Uncovered { filter: kind, gap_s: start_gap, at_start: true, why });
        }
        let end_gap = secs(last, b);
        let wheels_end = self.info.channel_of(Sensor::Wheels).is_some();
        if end_gap > UNCOVERED_S && wheels_end {
            w.push(Warning::Uncovered {
                filter: kind,
                gap_s: end_gap,
                at_start: false,
                why: "estimates come at wheel samples, and the wheels end before the other sensors"
                    .to_owned(),
            });
        }
    }

    /// Why a filter gave no estimate.
    pub(crate) fn why_none(&self, f: &crate::report::FilterReport) -> String {
        let x = &f.summary.fixes;
        if self.read.get("wheels").copied().unwrap_or(0) == 0 {
            return "no wheel sample was read".to_owned();
        }
        if self.read.get("gnss_fix").copied().unwrap_or(0) == 0 {
            return "no GNSS fix was read".to_owned();
        }
        if let (Some(o), Some((a, b))) = (self.outage, self.span_ns)
            && o.start_ns <= a
            && o.end_ns > b
        {
            return format!(
                "the GNSS outage ({:.1} .. {:.1} s) covers the whole log (0 .. {:.1} s): no fix reached the filter",
                secs(o.start_ns, a),
                secs(o.end_ns, a),
                secs(b, a)
            );
        }
        if let Some(al) = &self.alignment
            && x.used == 0
        {
            return format!(
                "no GNSS fix met the wheels in time after moving the wheels by {:+.3} s onto the GNSS clock (used 0, \
                 ignored {}, withheld {}): the streams do not overlap; check --time-offset",
                al.offset_ns as f64 * 1e-9,
                x.ignored,
                x.withheld
            );
        }
        if x.used == 0 {
            return format!(
                "no GNSS fix was used ({} refused, {} gated, {} withheld by the outage, {} ignored: before the wheels, or \
                 without a course)",
                x.refused, x.gated, x.withheld, x.ignored
            );
        }
        "the filter never initialised (no GNSS fix and course)".to_owned()
    }

    /// When no filter gave any estimate: why (the first filter's reason). The CLI exits non-zero
    /// then; Python warns.
    pub fn nothing_estimated(&self) -> Option<String> {
        if self.filters.is_empty() || self.filters.iter().any(|f| f.first_output.is_some()) {
            return None;
        }
        Some(self.filters.first().map_or_else(String::new, |f| self.why_none(f)))
    }
}
