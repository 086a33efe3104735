//! The previous run loop, kept until every adapter drives a [`Session`](crate::session::Session), sans IO: pick a filter by name, cut GNSS during an outage, feed
//! the outage metrics with a reference, and decimate estimates to an output rate.
//!
//! The CLI, the Python module and the tests all drive a [`Runner`], so the same input gives the
//! same numbers through every face.

use libm::{atan2, hypot};

use crate::error::{Error, Result};
use crate::filter::Estimate;
use crate::filter::{Config, Outcome};
use crate::measurement::{Measurement, Stamped};
use crate::metrics::{GnssOutage, OutageMetrics, OutageTracker, Pose, PoseError};

pub use crate::session::{AnyFilter, FilterKind};

/// Where the outage metrics get their reference from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reference {
    /// GNSS itself, as in the paper: the fixes and courses the outage removes from the filter.
    Gnss,
    /// Ground truth pushed with [`Runner::push_truth`] (rear-axle centre).
    Truth,
}

/// Options of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// GNSS removed in software inside this window.
    pub outage: Option<GnssOutage>,
    /// Minimum interval between returned estimates (ns); 0 returns one per wheel sample.
    pub output_period_ns: i64,
    /// Reference for the outage metrics.
    pub reference: Reference,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { outage: None, output_period_ns: 100_000_000, reference: Reference::Gnss }
    }
}

/// What one push gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The filter's outcome; `None` when the runner withheld the measurement (outage).
    pub outcome: Option<Outcome>,
    /// An estimate, when one was due at this wheel sample.
    pub estimate: Option<Estimate>,
    /// The error against the reference, when a reference inside the outage was seen.
    pub error: Option<PoseError>,
}

/// Counts of what the runner withheld.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunCounts {
    /// GNSS messages withheld by the software outage.
    pub gnss_withheld: u64,
    /// Estimates returned.
    pub estimates: u64,
}

/// A filter in its loop; see the module docs.
#[derive(Clone, Debug)]
pub struct Runner {
    filter: AnyFilter,
    options: RunOptions,
    tracker: Option<OutageTracker>,
    next_output_ns: Option<i64>,
    last_course: Option<(i64, f64)>,
    counts: RunCounts,
}

impl Runner {
    /// A runner for a new filter of `kind`.
    pub fn new(kind: FilterKind, config: Config, options: RunOptions) -> Result<Self> {
        if options.output_period_ns < 0 {
            return Err(Error::InvalidConfig { field: "output period", reason: "must be non-negative" });
        }
        Ok(Self {
            filter: AnyFilter::new(kind, config)?,
            options,
            tracker: options.outage.map(OutageTracker::new),
            next_output_ns: None,
            last_course: None,
            counts: RunCounts::default(),
        })
    }

    /// The filter.
    pub fn filter(&self) -> &AnyFilter {
        &self.filter
    }

    /// The options.
    pub fn options(&self) -> &RunOptions {
        &self.options
    }

    /// What the runner withheld and returned.
    pub fn counts(&self) -> &RunCounts {
        &self.counts
    }

    /// The outage table, once the outage has been seen.
    pub fn metrics(&self) -> Option<OutageMetrics> {
        self.tracker.as_ref().and_then(OutageTracker::metrics)
    }

    /// Push a measurement. Errors are the filter's (the measurement was refused, the state is
    /// unchanged); the run can go on with the next one.
    #[inline]
    pub fn push(&mut self, m: &Stamped<Measurement>) -> Result<Step> {
        let is_gnss = matches!(m.value, Measurement::GnssFix(_) | Measurement::GnssVelocity(_));
        let in_outage = self.options.outage.is_some_and(|o| o.contains(m.stamp_ns));
        let mut step = Step { outcome: None, estimate: None, error: None };
        if is_gnss && self.options.reference == Reference::Gnss {
            step.error = self.gnss_reference(m);
        }
        if is_gnss && in_outage {
            self.counts.gnss_withheld += 1;
            return Ok(step);
        }
        let outcome = self.filter.push(m)?;
        step.outcome = Some(outcome);
        // A clock that jumped back (the filter re-anchors too) restarts the output grid.
        if self.next_output_ns.is_some_and(|t| {
            m.stamp_ns < t.saturating_sub(self.options.output_period_ns).saturating_sub(1_000_000_000)
        }) {
            self.next_output_ns = None;
        }
        let due = self.next_output_ns.is_none_or(|t| m.stamp_ns >= t);
        let estimate =
            if due && matches!(m.value, Measurement::Wheels(_)) { self.filter.estimate() } else { None };
        if let Some(estimate) = estimate {
            let period = self.options.output_period_ns;
            // A fixed grid; after a gap, restart it at this sample.
            let mut next = self.next_output_ns.unwrap_or(estimate.stamp_ns).saturating_add(period);
            if next <= estimate.stamp_ns {
                next = estimate.stamp_ns.saturating_add(period);
            }
            self.next_output_ns = Some(if period > 0 { next } else { estimate.stamp_ns });
            self.counts.estimates += 1;
            step.estimate = Some(estimate);
        }
        Ok(step)
    }

    /// Hand the tracker the current estimate, in the reference's point (antenna for GNSS).
    fn track_estimate(&mut self) {
        let (Some(tracker), Some(estimate)) = (self.tracker.as_mut(), self.filter.estimate()) else {
            return;
        };
        let (east_m, north_m) = match self.options.reference {
            Reference::Gnss => self.filter.antenna_position(&estimate),
            Reference::Truth => (estimate.east_m, estimate.north_m),
        };
        let pose = Pose { stamp_ns: estimate.stamp_ns, east_m, north_m, yaw_rad: estimate.yaw_rad };
        tracker.push_estimate(pose, estimate.speed_mps);
    }

    /// GNSS as the outage reference: fixes give the antenna position, velocities the course.
    fn gnss_reference(&mut self, m: &Stamped<Measurement>) -> Option<PoseError> {
        let min_speed = self.filter.config().tuning.course_min_speed_mps;
        match m.value {
            Measurement::GnssVelocity(v) => {
                if hypot(v.east_mps, v.north_mps) >= min_speed {
                    self.last_course = Some((m.stamp_ns, atan2(v.north_mps, v.east_mps)));
                }
                None
            }
            Measurement::GnssFix(f) => {
                if !self.options.outage.is_some_and(|o| o.contains(m.stamp_ns)) {
                    return None;
                }
                self.track_estimate();
                let tracker = self.tracker.as_mut()?;
                let frame = self.filter.frame()?;
                if !f.position.is_valid() {
                    return None;
                }
                let enu = frame.enu_from_geodetic(&f.position);
                let yaw_rad = match self.last_course {
                    Some((t, c)) if m.stamp_ns.saturating_sub(t).saturating_abs() <= 200_000_000 => c,
                    _ => f64::NAN,
                };
                tracker.push_reference(Pose { stamp_ns: m.stamp_ns, east_m: enu.x, north_m: enu.y, yaw_rad })
            }
            _ => None,
        }
    }

    /// Push a ground-truth pose of the rear-axle centre (used when the reference is
    /// [`Reference::Truth`]); returns the error when inside the outage.
    pub fn push_truth(&mut self, pose: Pose) -> Option<PoseError> {
        if self.options.reference != Reference::Truth
            || !self.options.outage.is_some_and(|o| o.contains(pose.stamp_ns))
        {
            return None;
        }
        self.track_estimate();
        self.tracker.as_mut()?.push_reference(pose)
    }
}
