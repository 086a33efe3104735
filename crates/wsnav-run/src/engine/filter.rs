//! One filter's thread: a [`Session`] fed the source's measurements, the truth interleaved by
//! stamp, what it emits (estimates, errors, tyre events) handed back in batches, and at the end
//! its [`FilterReport`] (and, smoothing, the smoothed estimates).

use std::sync::Arc;

use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::Measurement;
use wsnav_core::metrics::{GnssOutage, PoseError};
use wsnav_core::session::{Output, Reference, Session, Step, Truth};
use wsnav_core::tyre::TyreEvent;
use wsnav_io::source::{Sensor, SourceItem};
use wsnav_io::truth::{TruthReader, TruthRow};

use crate::report::{FilterReport, Refused, SmoothFailure, Smoothing};

/// What a filter hands the sinks, in the order it made them.
#[derive(Clone, Copy, Debug)]
#[expect(
    clippy::large_enum_variant,
    reason = "estimates are nearly all of it; a box each would allocate per estimate"
)]
pub(crate) enum Emitted {
    /// An estimate (smoothed, with the forward one, in a smoothed run).
    Estimate { output: Output, forward: Option<Output> },
    /// An error against the reference inside the outage.
    Error(PoseError),
    /// A tyre event.
    Event(TyreEvent),
}

/// Where truth rows come from.
pub(crate) enum TruthFeed {
    File(Box<std::iter::Peekable<TruthReader>>),
    Rows { rows: Arc<[TruthRow]>, next: usize },
}

impl TruthFeed {
    /// The next row at or before `upto_ns`.
    fn next_upto(&mut self, upto_ns: i64) -> Option<Result<TruthRow, wsnav_io::Error>> {
        match self {
            Self::File(r) => r.next_if(|row| row.as_ref().map_or(true, |row| row.stamp_ns <= upto_ns)),
            Self::Rows { rows, next } => {
                let row = rows.get(*next).filter(|r| r.stamp_ns <= upto_ns)?;
                *next += 1;
                Some(Ok(*row))
            }
        }
    }
}

/// What the outputs say about height when fixes carry none (NaN altitude): the filter takes
/// the origin's height for them (horizontal models do not need one), the outputs say unknown.
#[derive(Clone, Copy, Debug, Default)]
struct FixHeights {
    origin_unknown: Option<bool>,
    latest_unknown: bool,
    latest_finite_m: Option<f64>,
}

pub(crate) struct FilterThread {
    session: Session,
    /// The step of the latest push (reused: written in place).
    step: Step,
    /// Topic of each sensor (by [`sensor_slot`]), for warnings.
    topics: [Arc<str>; 4],
    pub(crate) report: FilterReport,
    truth: Option<TruthFeed>,
    truth_error: Option<wsnav_io::Error>,
    collect: bool,
    alt: FixHeights,
    /// Smoothing: the forward outputs as they would have been written, held to the end.
    smoothing: bool,
    held: Vec<Output>,
    /// Smoothing with an outage: the reference inside it (stamp, position, yaw or NaN).
    outage: Option<GnssOutage>,
    references: Vec<(i64, Geodetic, f64)>,
}

/// The index of a sensor in per-sensor arrays.
pub(crate) fn sensor_slot(sensor: Sensor) -> usize {
    match sensor {
        Sensor::Wheels => 0,
        Sensor::GnssFix => 1,
        Sensor::GnssVelocity => 2,
        Sensor::Imu => 3,
    }
}

impl FilterThread {
    pub(crate) fn new(
        session: Session,
        topics: [Arc<str>; 4],
        truth: Option<TruthFeed>,
        collect: bool,
        smoothing: bool,
        outage: Option<GnssOutage>,
    ) -> Self {
        let report = FilterReport::new(&session.summary(), collect);
        Self {
            session,
            step: Step::default(),
            topics,
            report,
            truth,
            truth_error: None,
            collect,
            alt: FixHeights::default(),
            smoothing,
            held: Vec::new(),
            outage,
            references: Vec::new(),
        }
    }

    pub(crate) fn kind_name(&self) -> &'static str {
        self.report.summary.kind.name()
    }

    pub(crate) fn push(&mut self, item: &SourceItem, out: &mut Vec<Emitted>) {
        if self.report.misconfigured_at_ns.is_some() {
            // The configuration check found the configuration impossible: the run stops.
            return;
        }
        let m = &item.measurement;
        self.session.push_into(m, &mut self.step);
        if self.session.misconfigured().is_some() {
            self.report.misconfigured_at_ns = Some(m.stamp_ns);
        }
        let step = &self.step;
        for e in step.tyre_events.iter() {
            self.report.events.push(*e);
            out.push(Emitted::Event(*e));
        }
        if self.smoothing
            && self.session.options().reference != Reference::Truth
            && let Measurement::GnssFix(fix) = m.value
            && fix.position.is_valid()
            && self.outage.is_some_and(|o| o.contains(m.stamp_ns))
        {
            self.references.push((m.stamp_ns, fix.position, f64::NAN));
        }
        if let Some(e) = step.refused {
            let topic = &self.topics[sensor_slot(item.sensor)];
            let what = || (format!("{topic} message {}", item.index), e.to_string());
            if e == wsnav_core::Error::NullIsland {
                self.report.null_island.note(m.stamp_ns, what);
            } else {
                self.report.refused[usize::from(m.value.rank())].note(m.stamp_ns, what);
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
        if let Some(e) = step.error {
            out.push(Emitted::Error(e));
        }
        if self.collect
            && let (Measurement::GnssFix(fix), Some(frame)) = (m.value, self.session.output_frame())
            && fix.position.is_valid()
            && let Some(series) = self.report.series.as_mut()
        {
            let p = frame.enu_from_geodetic(&fix.position);
            series.gnss_track.push((p.x, p.y));
        }
        if let Some(mut output) = step.output {
            if self.alt.latest_unknown {
                output.position.alt_m = self.alt.latest_finite_m.unwrap_or(f64::NAN);
            }
            if self.alt.origin_unknown == Some(true) && self.session.filter().config().origin.is_none() {
                output.origin.alt_m = f64::NAN;
            }
            self.report.first_output.get_or_insert(output.estimate.stamp_ns);
            self.report.last_output = Some(output.estimate.stamp_ns);
            self.report.output_origin.get_or_insert(output.origin);
            if self.smoothing {
                self.held.push(output);
            } else {
                out.push(Emitted::Estimate { output, forward: None });
            }
        }
        if self.truth.is_some() {
            self.push_truth(m.stamp_ns, out);
        }
    }

    fn push_truth(&mut self, upto_ns: i64, out: &mut Vec<Emitted>) {
        let Some(truth) = self.truth.as_mut() else {
            return;
        };
        while let Some(row) = truth.next_upto(upto_ns) {
            let row = match row {
                Ok(r) => r,
                Err(e) => {
                    self.truth_error = Some(e);
                    self.truth = None;
                    return;
                }
            };
            self.report.truth_rows += 1;
            self.report.truth_last = Some(row);
            // A truth file without heights (NaN) is scored at the origin's height.
            let position = row.position();
            if self.smoothing && self.outage.is_some_and(|o| o.contains(row.stamp_ns)) {
                self.references.push((row.stamp_ns, position, row.yaw_rad));
            }
            if let (Some(frame), Some(series)) = (self.session.output_frame(), self.report.series.as_mut()) {
                let p = frame.enu_from_geodetic(&Geodetic { alt_m: frame.origin().alt_m, ..position });
                if series.truth_track.last().is_none_or(|&(e, n)| (e - p.x).hypot(n - p.y) >= 0.5) {
                    series.truth_track.push((p.x, p.y));
                }
                if row.radius_left_m.is_finite()
                    && row.radius_right_m.is_finite()
                    && series.truth_radii.last().is_none_or(|r| row.stamp_ns - r.0 >= 500_000_000)
                {
                    series.truth_radii.push((row.stamp_ns, row.radius_left_m, row.radius_right_m));
                }
            }
            if let Some(e) =
                self.session.push_truth(&Truth { stamp_ns: row.stamp_ns, position, yaw_rad: row.yaw_rad })
            {
                out.push(Emitted::Error(e));
            }
        }
    }

    /// The report, the last truth errors and, in a smoothed run, the estimates to write.
    pub(crate) fn finish(mut self) -> (Result<FilterReport, wsnav_io::Error>, Vec<Emitted>) {
        let mut tail = Vec::new();
        if self.truth.is_some() {
            self.push_truth(i64::MAX, &mut tail);
        }
        if let Some(e) = self.truth_error.take() {
            return (Err(e), Vec::new());
        }
        if self.smoothing {
            self.smoothed(&mut tail);
        }
        self.report.summary = self.session.summary();
        self.report.tyre_monitor =
            self.session.tyre_monitor().map(wsnav_core::tyre::TyreMonitor::watching_since_ns);
        (Ok(self.report), tail)
    }

    /// The smoothed estimates beside the held forward ones (the forward ones alone when
    /// smoothing fails), and the errors inside the outage.
    fn smoothed(&mut self, tail: &mut Vec<Emitted>) {
        let held = core::mem::take(&mut self.held);
        let forward_only = |held: Vec<Output>, tail: &mut Vec<Emitted>| {
            tail.extend(held.into_iter().map(|output| Emitted::Estimate { output, forward: None }));
        };
        let smoothed = match self.session.smooth() {
            Ok(s) if s.outputs.len() == held.len() => s,
            Ok(s) => {
                self.report.smoothing = Some(Smoothing::failed(SmoothFailure::Count {
                    smoothed: s.outputs.len(),
                    forward: held.len(),
                }));
                return forward_only(held, tail);
            }
            Err(e) => {
                self.report.smoothing = Some(Smoothing::failed(SmoothFailure::Core(e)));
                return forward_only(held, tail);
            }
        };
        let start = tail.len();
        tail.extend(smoothed.outputs.into_iter().zip(held).map(|(mut output, forward)| {
            // The heights as the forward pass wrote them (fixes without one, see FixHeights).
            output.position.alt_m = forward.position.alt_m;
            output.origin.alt_m = forward.origin.alt_m;
            Emitted::Estimate { output, forward: Some(forward) }
        }));
        let mut smoothing = Smoothing { calibration: smoothed.calibration, errors: None, failure: None };
        if let (Some(frame), false) = (self.session.output_frame(), self.references.is_empty()) {
            let refs: Vec<(i64, f64, f64, f64)> = self
                .references
                .iter()
                .map(|(t, g, yaw)| {
                    let p = frame.enu_from_geodetic(&Geodetic { alt_m: frame.origin().alt_m, ..*g });
                    (*t, p.x, p.y, *yaw)
                })
                .collect();
            let outs = || {
                tail[start..].iter().filter_map(|e| match e {
                    Emitted::Estimate { output, forward } => Some((output, forward.as_ref())),
                    _ => None,
                })
            };
            let smoothed_errors = errors_against(&refs, outs().map(|(o, _)| o));
            let forward_errors = errors_against(&refs, outs().filter_map(|(_, f)| f));
            smoothing.errors = Some((smoothed_errors, forward_errors));
        }
        self.report.smoothing = Some(smoothing);
    }
}

impl Refused {
    pub(crate) fn note(&mut self, stamp_ns: i64, what: impl FnOnce() -> (String, String)) {
        self.count += 1;
        if self.first.is_none() {
            let (at, why) = what();
            self.first = Some((stamp_ns, at, why));
        }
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
            offset_m: [e - east, n - north],
        });
    }
    errors
}
