//! Outage metrics of the paper's section 7, as DESIGN.md defines them.
//!
//! GNSS is removed from `start` to `end`. At the end of the outage, against a reference (ground
//! truth where there is one, else GNSS as in the paper):
//! position error (m), error rate = error / outage duration (m/s), % error = error / path length
//! driven during the outage; heading error (rad), its rate (rad/s), and % heading error = heading
//! error / total heading change during the outage (the paper's commercial-loop figures, 0.57 rad
//! = 4.7 % over two laps, imply that denominator).
//!
//! [`OutageTracker`] is streaming and allocation-free: push estimates and reference poses in time
//! order, read [`OutageTracker::metrics`].

use libm::{cos, hypot, sin};

use crate::error::{Error, Result};
use crate::filter::wrap_angle;

/// A GNSS outage window `[start_ns, end_ns)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GnssOutage {
    /// First stamp without GNSS (ns).
    pub start_ns: i64,
    /// First stamp with GNSS again (ns).
    pub end_ns: i64,
}

impl GnssOutage {
    /// The outage from `start_s` to `end_s`, seconds after `log_start_ns`; a negative `end_s`
    /// counts back from `log_end_ns` (the CLI's `--gnss-outage START:END`).
    pub fn from_log_span(log_start_ns: i64, log_end_ns: i64, start_s: f64, end_s: f64) -> Result<Self> {
        if !(start_s.is_finite() && end_s.is_finite()) {
            return Err(Error::InvalidConfig {
                field: "gnss outage",
                reason: "start and end must be finite",
            });
        }
        let to_ns = |s: f64| (s * 1e9) as i64;
        let start_ns = log_start_ns.saturating_add(to_ns(start_s));
        let end_ns = if end_s < 0.0 {
            log_end_ns.saturating_add(to_ns(end_s))
        } else {
            log_start_ns.saturating_add(to_ns(end_s))
        };
        if end_ns <= start_ns {
            return Err(Error::InvalidConfig { field: "gnss outage", reason: "end must come after start" });
        }
        Ok(Self { start_ns, end_ns })
    }

    /// [`GnssOutage::from_log_span`], refused with [`Error::OutageOutsideLog`] unless the
    /// outage overlaps the log: an outage that withholds nothing would give no table and no
    /// word.
    pub fn within_log(log_start_ns: i64, log_end_ns: i64, start_s: f64, end_s: f64) -> Result<Self> {
        let outage = Self::from_log_span(log_start_ns, log_end_ns, start_s, end_s)?;
        if outage.start_ns >= log_end_ns || outage.end_ns <= log_start_ns {
            let s = |ns: i64| ns.saturating_sub(log_start_ns) as f64 * 1e-9;
            return Err(Error::OutageOutsideLog {
                start_s: s(outage.start_ns),
                end_s: s(outage.end_ns),
                log_duration_s: s(log_end_ns),
            });
        }
        Ok(outage)
    }

    /// True when `stamp_ns` falls inside the outage.
    pub fn contains(&self, stamp_ns: i64) -> bool {
        (self.start_ns..self.end_ns).contains(&stamp_ns)
    }

    /// Duration (s).
    pub fn duration_s(&self) -> f64 {
        self.end_ns.saturating_sub(self.start_ns) as f64 * 1e-9
    }
}

/// A planar pose in the ENU frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Time (ns).
    pub stamp_ns: i64,
    /// East (m).
    pub east_m: f64,
    /// North (m).
    pub north_m: f64,
    /// Yaw, counter-clockwise from east (rad); NaN when unknown (e.g. GNSS course while stopped).
    pub yaw_rad: f64,
}

/// The error of an estimate against a reference pose at the reference's time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseError {
    /// Time (ns).
    pub stamp_ns: i64,
    /// Horizontal position error (m).
    pub position_m: f64,
    /// Heading error, estimate minus reference, wrapped (rad); NaN when the reference has none.
    pub heading_rad: f64,
    /// The error as a vector, estimate minus reference, `[east, north]` (m) in the frame both are
    /// compared in: how it grew since the outage began is the difference of two of these.
    pub offset_m: [f64; 2],
}

/// The paper's table for one filter and one outage (section 7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutageMetrics {
    /// Outage duration (s).
    pub duration_s: f64,
    /// Reference path length during the outage (m).
    pub path_length_m: f64,
    /// Total absolute heading change of the reference during the outage (rad).
    pub heading_change_rad: f64,
    /// Position error at the end of the outage (m).
    pub position_error_m: f64,
    /// Position error / duration (m/s).
    pub position_error_rate_mps: f64,
    /// Position error / path length (%).
    pub position_error_pct: f64,
    /// Absolute heading error at the end of the outage (rad).
    pub heading_error_rad: f64,
    /// Heading error / duration (rad/s).
    pub heading_error_rate_radps: f64,
    /// Heading error / total heading change (%).
    pub heading_error_pct: f64,
}

impl OutageMetrics {
    /// Every field by name, in the paper's order, for adapters that print or export the table.
    pub fn fields(&self) -> [(&'static str, f64); 9] {
        [
            ("position_error_m", self.position_error_m),
            ("position_error_rate_mps", self.position_error_rate_mps),
            ("position_error_pct", self.position_error_pct),
            ("heading_error_rad", self.heading_error_rad),
            ("heading_error_rate_radps", self.heading_error_rate_radps),
            ("heading_error_pct", self.heading_error_pct),
            ("duration_s", self.duration_s),
            ("path_length_m", self.path_length_m),
            ("heading_change_rad", self.heading_change_rad),
        ]
    }
}

/// Streaming computation of [`OutageMetrics`]; see the module docs.
#[derive(Clone, Copy, Debug)]
pub struct OutageTracker {
    outage: GnssOutage,
    estimate: Option<(Pose, f64)>,
    last_reference: Option<Pose>,
    path_length_m: f64,
    heading_change_rad: f64,
    last_error: Option<PoseError>,
    last_heading_error_rad: f64,
}

impl OutageTracker {
    /// A tracker for `outage`.
    pub fn new(outage: GnssOutage) -> Self {
        Self {
            outage,
            estimate: None,
            last_reference: None,
            path_length_m: 0.0,
            heading_change_rad: 0.0,
            last_error: None,
            last_heading_error_rad: f64::NAN,
        }
    }

    /// The outage window.
    pub fn outage(&self) -> GnssOutage {
        self.outage
    }

    /// Record the latest estimate (pose and speed, m/s). Only the newest is kept.
    pub fn push_estimate(&mut self, pose: Pose, speed_mps: f64) {
        if pose.east_m.is_finite() && pose.north_m.is_finite() {
            self.estimate = Some((pose, if speed_mps.is_finite() { speed_mps } else { 0.0 }));
        }
    }

    /// Record a reference pose; inside the outage, returns the estimate's error against it
    /// (the estimate extrapolated along its heading to the reference time).
    pub fn push_reference(&mut self, reference: Pose) -> Option<PoseError> {
        if !self.outage.contains(reference.stamp_ns)
            || !reference.east_m.is_finite()
            || !reference.north_m.is_finite()
        {
            return None;
        }
        if let Some(prev) = self.last_reference {
            self.path_length_m += hypot(reference.east_m - prev.east_m, reference.north_m - prev.north_m);
            if prev.yaw_rad.is_finite() && reference.yaw_rad.is_finite() {
                self.heading_change_rad += wrap_angle(reference.yaw_rad - prev.yaw_rad).abs();
            }
        }
        if reference.yaw_rad.is_finite() || self.last_reference.is_none() {
            self.last_reference = Some(reference);
        } else if let Some(prev) = self.last_reference.as_mut() {
            // Keep the last known heading; move the position on.
            *prev = Pose { yaw_rad: prev.yaw_rad, ..reference };
        }
        let (estimate, speed) = self.estimate?;
        let tau = reference.stamp_ns.saturating_sub(estimate.stamp_ns) as f64 * 1e-9;
        let east = estimate.east_m + speed * tau * cos(estimate.yaw_rad);
        let north = estimate.north_m + speed * tau * sin(estimate.yaw_rad);
        let heading_rad = wrap_angle(estimate.yaw_rad - reference.yaw_rad);
        let offset_m = [east - reference.east_m, north - reference.north_m];
        let error = PoseError {
            stamp_ns: reference.stamp_ns,
            position_m: hypot(offset_m[0], offset_m[1]),
            heading_rad,
            offset_m,
        };
        if heading_rad.is_finite() {
            self.last_heading_error_rad = heading_rad;
        }
        self.last_error = Some(error);
        Some(error)
    }

    /// The table, once at least one reference inside the outage met an estimate.
    pub fn metrics(&self) -> Option<OutageMetrics> {
        let e = self.last_error?;
        let duration_s = self.outage.duration_s();
        let heading = self.last_heading_error_rad.abs();
        let pct = |num: f64, den: f64| if den > 0.0 { 100.0 * num / den } else { f64::NAN };
        Some(OutageMetrics {
            duration_s,
            path_length_m: self.path_length_m,
            heading_change_rad: self.heading_change_rad,
            position_error_m: e.position_m,
            position_error_rate_mps: e.position_m / duration_s,
            position_error_pct: pct(e.position_m, self.path_length_m),
            heading_error_rad: heading,
            heading_error_rate_radps: heading / duration_s,
            heading_error_pct: pct(heading, self.heading_change_rad),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_drive_with_lateral_offset() {
        let outage = GnssOutage::from_log_span(0, 200_000_000_000, 10.0, -5.0).unwrap();
        assert_eq!(outage.end_ns, 195_000_000_000);
        let mut t = OutageTracker::new(outage);
        // Reference drives east at 10 m/s for the whole outage; the estimate is 1 m north of it
        // and 0.01 rad off.
        for k in 0..=2000 {
            let stamp_ns = 10_000_000_000 + k * 100_000_000 - 1;
            let x = 10.0 * (k as f64) * 0.1;
            t.push_estimate(Pose { stamp_ns, east_m: x, north_m: 1.0, yaw_rad: 0.01 }, 0.0);
            t.push_reference(Pose { stamp_ns, east_m: x, north_m: 0.0, yaw_rad: 0.0 });
        }
        let m = t.metrics().unwrap();
        assert!((m.duration_s - 185.0).abs() < 1e-9);
        assert!((m.position_error_m - 1.0).abs() < 1e-9);
        assert!((m.path_length_m - 1849.0).abs() < 1e-6, "{}", m.path_length_m);
        assert!((m.position_error_pct - 100.0 / 1849.0).abs() < 1e-9);
        assert!((m.heading_error_rad - 0.01).abs() < 1e-12);
        assert!(m.heading_error_pct.is_nan()); // no heading change
        assert!(
            t.push_reference(Pose { stamp_ns: 196_000_000_000, east_m: 0.0, north_m: 0.0, yaw_rad: 0.0 })
                .is_none()
        );
    }

    #[test]
    fn invalid_outages_are_errors() {
        assert!(GnssOutage::from_log_span(0, 10, 5.0, 4.0).is_err());
        assert!(GnssOutage::from_log_span(0, 10, f64::NAN, 4.0).is_err());
        let s = 1_000_000_000;
        assert!(GnssOutage::within_log(0, 60 * s, 10.0, -5.0).is_ok());
        for (a, b) in [(1000.0, 2000.0), (100.0, 200.0), (61.0, 62.0)] {
            let e = GnssOutage::within_log(0, 60 * s, a, b).unwrap_err();
            assert!(
                matches!(e, Error::OutageOutsideLog { log_duration_s, .. } if (log_duration_s - 60.0).abs() < 1e-9),
                "{e:?}"
            );
        }
        // A negative end before the log's start: outside too.
        assert!(GnssOutage::within_log(0, 60 * s, 0.0, -70.0).is_err());
    }
}
