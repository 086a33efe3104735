//! A log on one clock whose GNSS is off against its wheels (GPS time for UTC, 18 s; a receiver's
//! latency): [`AlignedSource`] moves the wheels and the gyro onto the GNSS clock, streaming, and
//! [`open_aligned`] opens an MCAP log so, with the offset given or estimated by a first pass
//! over the log ([`crate::clock::estimate_offset`] with [`OffsetOptions::one_clock`]).

use std::collections::VecDeque;
use std::path::Path;

use crate::clock::{OffsetOptions, SpeedSeries, estimate_offset};
use crate::recording::{Alignment, TimeOffset};
use crate::source::{Diagnostics, LogInfo, Sensor, SourceEvent, SourceItem, TopicConfig};
use crate::{Error, Result, Source};

fn is_gnss(sensor: Sensor) -> bool {
    matches!(sensor, Sensor::GnssFix | Sensor::GnssVelocity)
}

/// A source whose wheel and gyro stamps (and log times) are moved by `offset_ns` (GNSS time =
/// wheel time + offset), merged back into stamp order with the GNSS. Holds about `|offset|` of
/// measurements in memory.
pub struct AlignedSource<S> {
    inner: S,
    info: LogInfo,
    offset_ns: i64,
    gnss: VecDeque<SourceItem>,
    other: VecDeque<SourceItem>,
    /// The latest stamp read from `inner` (every later item has a stamp at least this).
    latest_ns: i64,
    done: bool,
    fatal: Option<Error>,
}

impl<S> core::fmt::Debug for AlignedSource<S> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("AlignedSource").field("offset_ns", &self.offset_ns).finish_non_exhaustive()
    }
}

impl<S: Source> AlignedSource<S> {
    /// Wrap `inner`, moving its wheels and gyro by `offset_ns`.
    pub fn new(inner: S, offset_ns: i64) -> Self {
        let mut info = inner.info().clone();
        for c in &mut info.channels {
            if c.sensor.is_some_and(|s| !is_gnss(s)) {
                let shift = |t: Option<u64>| t.map(|t| t.saturating_add_signed(offset_ns));
                c.first_log_time_ns = shift(c.first_log_time_ns);
                c.last_log_time_ns = shift(c.last_log_time_ns);
            }
        }
        Self {
            inner,
            info,
            offset_ns,
            gnss: VecDeque::new(),
            other: VecDeque::new(),
            latest_ns: i64::MIN,
            done: false,
            fatal: None,
        }
    }

    /// The next item in stamp order, once no later read can come before it.
    fn release(&mut self) -> Option<SourceItem> {
        let shift_other = self.offset_ns;
        // Lower bounds of the stamps still to come, per kind (the inner source is in stamp order).
        let future_gnss = if self.done { i64::MAX } else { self.latest_ns };
        let future_other = if self.done { i64::MAX } else { self.latest_ns.saturating_add(shift_other) };
        let g = self.gnss.front().map(|i| (i.measurement.stamp_ns, i.measurement.value.rank()));
        let o = self.other.front().map(|i| (i.measurement.stamp_ns, i.measurement.value.rank()));
        match (g, o) {
            // Each queue is in stamp order, so its head bounds what is still to come of it.
            (Some(g), Some(o)) if o <= g => self.other.pop_front(),
            (Some(_), Some(_)) => self.gnss.pop_front(),
            (Some(g), None) => (g.0 < future_other).then(|| self.gnss.pop_front()).flatten(),
            (None, Some(o)) => (o.0 <= future_gnss).then(|| self.other.pop_front()).flatten(),
            (None, None) => None,
        }
    }
}

impl<S: Source> Source for AlignedSource<S> {
    fn info(&self) -> &LogInfo {
        &self.info
    }

    fn diagnostics(&self) -> Diagnostics {
        self.inner.diagnostics()
    }
}

impl<S: Source> Iterator for AlignedSource<S> {
    type Item = Result<SourceEvent>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(item) = self.release() {
                return Some(Ok(SourceEvent::Measurement(item)));
            }
            if self.done {
                return self.fatal.take().map(Err);
            }
            match self.inner.next() {
                Some(Ok(SourceEvent::Measurement(mut item))) => {
                    self.latest_ns = self.latest_ns.max(item.measurement.stamp_ns);
                    if is_gnss(item.sensor) {
                        self.gnss.push_back(item);
                    } else {
                        item.measurement.stamp_ns = item.measurement.stamp_ns.saturating_add(self.offset_ns);
                        item.log_time_ns = item.log_time_ns.saturating_add_signed(self.offset_ns);
                        self.other.push_back(item);
                    }
                }
                Some(Ok(skip @ SourceEvent::Skipped(_))) => return Some(Ok(skip)),
                Some(Err(e)) => {
                    self.fatal = Some(e);
                    self.done = true;
                }
                None => self.done = true,
            }
        }
    }
}

/// The wheel and GNSS speeds of a source, read to its end (a first pass); the error that ended
/// it early, if any, is returned beside them.
pub fn speed_series(source: impl Source, nominal_radius_m: f64) -> (SpeedSeries, Option<Error>) {
    let mut s = SpeedSeries::new(nominal_radius_m);
    for event in source {
        match event {
            Ok(SourceEvent::Measurement(item)) => s.push(&item.measurement),
            Ok(SourceEvent::Skipped(_)) => {}
            Err(e) => return (s, Some(e)),
        }
    }
    (s, None)
}

/// Open an MCAP log with its wheels and gyro moved onto its GNSS clock: by a given offset, or
/// (`TimeOffset::Auto`) by the one a first pass over the log estimates (its errors, a log too
/// short or too steady to align, are [`Error::Unaligned`]).
pub fn open_aligned(
    path: &Path,
    config: &TopicConfig,
    offset: TimeOffset,
    nominal_radius_m: f64,
) -> Result<(AlignedSource<Box<dyn Source>>, Alignment)> {
    let alignment = match offset {
        TimeOffset::Fixed(ns) => Alignment { offset_ns: ns, estimate: None, given: true },
        TimeOffset::Auto => {
            let (series, _) = speed_series(crate::source::open(path, config)?, nominal_radius_m);
            let estimate = estimate_offset(&series, &series, &OffsetOptions::one_clock()).map_err(|e| {
                Error::Unaligned {
                    file: path.to_path_buf(),
                    what: format!("--time-offset auto: {e}; give the offset in seconds instead"),
                }
            })?;
            Alignment { offset_ns: estimate.offset_ns, estimate: Some(estimate), given: false }
        }
    };
    let source = crate::source::open(path, config)?;
    Ok((AlignedSource::new(source, alignment.offset_ns), alignment))
}

/// A boxed source is a source (what [`crate::source::open`] returns can be wrapped).
impl<S: Source + ?Sized> Source for Box<S> {
    fn info(&self) -> &LogInfo {
        (**self).info()
    }

    fn diagnostics(&self) -> Diagnostics {
        (**self).diagnostics()
    }
}
