//! A run's report: the verdict, the paper's outage table (section 7) for each filter beside the
//! paper's own numbers and the accuracy while GNSS was used, every metric defined, as text,
//! Markdown, JSON and an HTML page ([`Report::page`]); [`crate::plot`] draws its charts and
//! writes the report directory.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{Value, json};
use wsnav_core::Estimate;
use wsnav_core::metrics::{AidedAccuracy, OutageMetrics, PoseError};
use wsnav_core::session::FilterKind;
use wsnav_core::tyre::{TyreEvent, TyreEventKind};
pub use wsnav_sim::study::PaperRow;

pub use crate::fleet::page as fleet_page;
use crate::html::{Page, Section, Table};

/// The table's rows, as the paper labels them.
pub const METRIC_LABELS: [&str; 6] = [
    "Position Error (m)",
    "Error Rate (m/s)",
    "% Error",
    "Heading Error (rad)",
    "Error Rate (rad/s)",
    "% Error (heading)",
];

const METRIC_KEYS: [&str; 6] = [
    "position_error_m",
    "position_error_rate_mps",
    "position_error_pct",
    "heading_error_rad",
    "heading_error_rate_radps",
    "heading_error_pct",
];

/// The rows of the accuracy while GNSS was used (against ground truth).
pub const ACCURACY_LABELS: [&str; 3] =
    ["With GNSS: RMS position (m)", "With GNSS: max position (m)", "With GNSS: RMS heading (rad)"];

/// The paper's numbers (section 7) for a scenario and filter: the wheel-speed (ABS) heading
/// filter and the gyro filter on the garage, wide-lot and commercial loops.
pub fn paper_numbers(scenario: &str, kind: FilterKind) -> Option<PaperRow> {
    let (abs, gyro) = wsnav_sim::study::paper_table(wsnav_sim::Scenario::from_name(scenario)?)?;
    match kind {
        FilterKind::Wheelspeed => Some(abs),
        FilterKind::Gyro => Some(gyro),
        _ => None,
    }
}

/// The calibration a filter reached, and the truth when known.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Calibration {
    /// Left rear radius (m).
    pub radius_left_m: f64,
    /// Right rear radius (m).
    pub radius_right_m: f64,
    /// Gyro scale `a` (gyro filters).
    pub gyro_scale: Option<f64>,
    /// Gyro bias `b` (rad/s, gyro filters).
    pub gyro_bias_radps: Option<f64>,
}

impl Calibration {
    /// The calibration of an estimate.
    pub fn of(e: &Estimate) -> Self {
        Self {
            radius_left_m: e.radius_left_m,
            radius_right_m: e.radius_right_m,
            gyro_scale: e.gyro_scale,
            gyro_bias_radps: e.gyro_bias_radps,
        }
    }
}

/// Everything the report says about one filter.
#[derive(Clone, Debug)]
pub struct FilterReport {
    /// The filter.
    pub kind: FilterKind,
    /// Its outage table.
    pub metrics: Option<OutageMetrics>,
    /// Its accuracy against ground truth while GNSS was used.
    pub accuracy: Option<AidedAccuracy>,
    /// The paper's numbers for it, when the paper has them.
    pub paper: Option<PaperRow>,
    /// Calibration when the outage began.
    pub calibration_at_outage: Option<Calibration>,
    /// Calibration at the end.
    pub calibration_final: Option<Calibration>,
    /// Estimates at the output rate (for the plots).
    pub estimates: Vec<Estimate>,
    /// Errors against the reference during the outage (for the plots).
    pub errors: Vec<PoseError>,
    /// In a smoothed run, the smoothed and the forward outputs' errors inside the outage, at the
    /// same reference epochs (empty otherwise).
    pub smoothed_errors: Vec<PoseError>,
    /// The forward errors at those epochs.
    pub forward_errors: Vec<PoseError>,
    /// Tyre events (with `run --events`), in time order.
    pub events: Vec<TyreEvent>,
}

impl FilterReport {
    /// A filter's report with nothing in it but its kind.
    pub fn new(kind: FilterKind) -> Self {
        Self {
            kind,
            metrics: None,
            accuracy: None,
            paper: None,
            calibration_at_outage: None,
            calibration_final: None,
            estimates: Vec::new(),
            errors: Vec::new(),
            smoothed_errors: Vec::new(),
            forward_errors: Vec::new(),
            events: Vec::new(),
        }
    }

    /// Peak position error inside the outage, `(forward, smoothed)` (m), in a smoothed run.
    pub fn smoothing_peaks(&self) -> Option<(f64, f64)> {
        let peak = |e: &[PoseError]| e.iter().map(|e| e.position_m).fold(f64::NAN, f64::max);
        (!self.smoothed_errors.is_empty()).then(|| (peak(&self.forward_errors), peak(&self.smoothed_errors)))
    }
}

/// A whole report.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// What was run (scenario or log name).
    pub title: String,
    /// The reference of the table: "truth" or "GNSS".
    pub reference: String,
    /// Lines that say what was run (log, duration, distance, filters, outage, reference).
    pub lead: Vec<String>,
    /// The first stamp of the run (ns): time zero of the plots' time axes.
    pub t0_ns: Option<i64>,
    /// The outage window (ns).
    pub outage_ns: Option<(i64, i64)>,
    /// Outage duration (s) and path length (m), from the first filter with metrics.
    pub outage_summary: Option<(f64, f64)>,
    /// The true calibration, when known (the last truth row's radii; a simulation's gyro).
    pub truth_calibration: Option<Calibration>,
    /// The true radii over time, `(stamp_ns, left, right)` (m), when the truth has them.
    pub truth_radii: Vec<(i64, f64, f64)>,
    /// The filters.
    pub filters: Vec<FilterReport>,
    /// GNSS fixes in the ENU frame (m).
    pub gnss_track: Vec<(f64, f64)>,
    /// Ground truth in the ENU frame (m).
    pub truth_track: Vec<(f64, f64)>,
    /// White-noise 1-sigma bound of the heading error over the outage: (s since start, rad).
    pub white_noise_sigma: Vec<(f64, f64)>,
    /// What the white-noise curve is, for the plot legend.
    pub white_noise_label: String,
    /// The gyro's white noise, estimated from the log: its angle random walk over the outage is
    /// the floor under the gyro filter's heading error.
    pub gyro_noise: Option<wsnav_core::session::GyroNoise>,
    /// True when tyre events were watched for (`run --events`).
    pub tyre_events_watched: bool,
    /// More sections for the HTML page, after the report's own (another command's: the outage
    /// sweep's table and plot).
    pub sections: Vec<Section>,
}

/// A number for a table: four significant digits or so, `-` when not finite.
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return "-".to_owned();
    }
    let a = v.abs();
    if a == 0.0 {
        "0".to_owned()
    } else if !(1e-3..1e4).contains(&a) {
        format!("{v:.2e}")
    } else if a >= 100.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.4}")
    }
}

/// The paper's name of a filter.
fn paper_name(kind: FilterKind) -> &'static str {
    match kind {
        FilterKind::Wheelspeed => "ABS",
        FilterKind::Gyro => "gyro",
        _ => kind.name(),
    }
}

impl Report {
    /// True when the reference is ground truth.
    pub fn against_truth(&self) -> bool {
        self.reference == "truth"
    }

    /// The reference in words.
    pub fn reference_text(&self) -> &'static str {
        if self.against_truth() { "ground truth" } else { "the withheld GNSS fixes and courses" }
    }

    /// Which filter to use, by [`wsnav_run::verdict::of_run`].
    pub fn verdict(&self) -> Option<wsnav_run::Verdict> {
        let figures: Vec<wsnav_run::verdict::RunFigures> = self
            .filters
            .iter()
            .map(|f| wsnav_run::verdict::RunFigures {
                kind: f.kind,
                metrics: f.metrics,
                accuracy: f.accuracy,
            })
            .collect();
        wsnav_run::verdict::of_run(&figures, self.against_truth())
    }

    /// The verdict's sentence, or why there is none.
    pub fn verdict_text(&self) -> String {
        self.verdict().map_or_else(|| wsnav_run::verdict::NO_VERDICT.to_owned(), |v| v.to_string())
    }

    /// True when some filter has an outage table.
    pub fn has_outage_table(&self) -> bool {
        self.filters.iter().any(|f| f.metrics.is_some())
    }

    fn has_accuracy(&self) -> bool {
        self.filters.iter().any(|f| f.accuracy.is_some())
    }

    /// Column headers and rows of the table: per filter "ours" and, where the paper has
    /// numbers, "paper"; the outage rows when there was an outage, the accuracy rows when there
    /// was truth.
    fn grid(&self) -> (Vec<String>, Vec<Vec<String>>) {
        let mut head = vec!["metric".to_owned()];
        for f in &self.filters {
            head.push(f.kind.name().to_owned());
            if f.paper.is_some() {
                head.push(format!("paper {}", paper_name(f.kind)));
            }
        }
        let mut rows = Vec::new();
        if self.has_outage_table() {
            for (i, label) in METRIC_LABELS.iter().enumerate() {
                let mut r = vec![(*label).to_owned()];
                for f in &self.filters {
                    r.push(
                        f.metrics.as_ref().map_or("-".to_owned(), |m| fmt_num(PaperRow::from(m).values()[i])),
                    );
                    if let Some(p) = f.paper {
                        r.push(fmt_num(p.values()[i]));
                    }
                }
                rows.push(r);
            }
        }
        if self.has_accuracy() {
            for (i, label) in ACCURACY_LABELS.iter().enumerate() {
                let mut r = vec![(*label).to_owned()];
                for f in &self.filters {
                    r.push(f.accuracy.map_or("-".to_owned(), |a| {
                        fmt_num([a.position_rms_m, a.position_max_m, a.heading_rms_rad][i])
                    }));
                    if f.paper.is_some() {
                        r.push("-".to_owned());
                    }
                }
                rows.push(r);
            }
        }
        (head, rows)
    }

    /// The header line above the table.
    pub fn caption(&self) -> String {
        let mut s = format!("{}: outage table against {}", self.title, self.reference);
        if let Some((d, l)) = self.outage_summary {
            let _ = write!(s, " ({d:.1} s without GNSS, {l:.0} m driven)");
        }
        s
    }

    /// Why there is no table, when there is none.
    pub fn no_table_text(&self) -> Option<String> {
        if self.has_outage_table() || self.has_accuracy() {
            return None;
        }
        Some(if self.outage_ns.is_some() {
            format!(
                "{}: no outage table: no reference sample inside the outage met an estimate (the filters had not started, or the reference has no sample there)",
                self.title
            )
        } else {
            format!(
                "{}: no outage table: this run had no GNSS outage; give --gnss-outage START:END (e.g. 60:-5) to remove GNSS in software and score the filters, and --truth to score them against ground truth",
                self.title
            )
        })
    }

    /// What each figure is: the reference, what is divided by what. The outage's duration,
    /// length and heading change are the first filter's with a table (the same reference for
    /// every filter).
    pub fn definitions(&self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        let m = self.filters.iter().find_map(|f| f.metrics);
        let reference = self.reference_text();
        if let Some(m) = m {
            let point = if self.against_truth() {
                "the rear-axle centre against the truth's"
            } else {
                "the antenna (the estimate moved by the lever arm) against the withheld GNSS fix"
            };
            out.push((
                "Position Error (m)".to_owned(),
                format!(
                    "horizontal distance from the estimate to {reference} at the last reference sample of the outage: {point}"
                ),
            ));
            out.push((
                "Error Rate (m/s)".to_owned(),
                format!("position error / outage duration ({:.1} s)", m.duration_s),
            ));
            out.push((
                "% Error".to_owned(),
                format!(
                    "100 x position error / path length of the reference during the outage ({:.0} m)",
                    m.path_length_m
                ),
            ));
            out.push((
                "Heading Error (rad)".to_owned(),
                format!(
                    "|estimated yaw - reference yaw| at the outage's end ({})",
                    if self.against_truth() {
                        "the truth's yaw"
                    } else {
                        "the GNSS course, from the velocity"
                    }
                ),
            ));
            out.push((
                "Error Rate (rad/s)".to_owned(),
                format!("heading error / outage duration ({:.1} s)", m.duration_s),
            ));
            let mut heading = format!(
                "100 x heading error / the reference's total heading change during the outage (the sum of |yaw change| between its samples: {:.2} rad here)",
                m.heading_change_rad
            );
            if !self.against_truth() {
                let _ = write!(
                    heading,
                    ". Against GNSS that sum includes the course noise of every fix: on a nearly straight road it is mostly noise (here {:.2} rad over {:.0} m), so this percentage comes out small; read the heading error in rad, or score against ground truth",
                    m.heading_change_rad, m.path_length_m
                );
            }
            out.push(("% Error (heading)".to_owned(), heading));
        }
        if self.has_accuracy() {
            out.push((
                "With GNSS".to_owned(),
                "accuracy while GNSS was used: the error of the estimate against every ground-truth sample outside the outage (after it, from the first fix used again; the whole drive when there is no outage), as RMS and max of the horizontal distance (m) and the RMS heading error (rad); it includes the start-up transient".to_owned(),
            ));
        } else if m.is_some() {
            out.push((
                "With GNSS".to_owned(),
                "the accuracy while GNSS was used needs ground truth (--truth FILE, Python truth=): against GNSS itself it would only measure the receiver's noise".to_owned(),
            ));
        }
        if self.filters.iter().any(|f| f.paper.is_some()) {
            out.push((
                "paper ABS, paper gyro".to_owned(),
                "the paper's section 7 numbers for the wheel-speed (ABS) and gyro filters on this scenario: a 1998 minivan on a real lot, not this drive".to_owned(),
            ));
        }
        out
    }

    /// The definitions in one short paragraph for the terminal.
    fn definitions_text(&self) -> String {
        let Some(m) = self.filters.iter().find_map(|f| f.metrics) else { return String::new() };
        let mut s = format!(
            "metrics against {}: position error = distance to the reference at the outage's end; error rate = it / {:.1} s; \
             % error = it / {:.0} m driven in the outage; heading error = |yaw - reference yaw| at the end; \
             % error (heading) = it / {:.2} rad of summed reference heading change",
            self.reference_text(),
            m.duration_s,
            m.path_length_m,
            m.heading_change_rad
        );
        if !self.against_truth() {
            s.push_str(
                " (GNSS course noise adds to that sum: on a straight road the percentage reads small)",
            );
        }
        if self.has_accuracy() {
            s.push_str("; with GNSS = against every truth sample outside the outage");
        }
        s.push('\n');
        s
    }

    /// The table as aligned text, with the verdict and the definitions.
    pub fn table_text(&self) -> String {
        if let Some(t) = self.no_table_text() {
            return t + "\n";
        }
        let (head, rows) = self.grid();
        let mut widths: Vec<usize> = head.iter().map(String::len).collect();
        for r in &rows {
            for (w, c) in widths.iter_mut().zip(r) {
                *w = (*w).max(c.len());
            }
        }
        let mut out = self.caption() + "\n";
        let line = |cells: &[String], out: &mut String| {
            for (i, (c, w)) in cells.iter().zip(&widths).enumerate() {
                if i == 0 {
                    let _ = write!(out, "{c:<w$}");
                } else {
                    let _ = write!(out, "  {c:>w$}");
                }
            }
            out.push('\n');
        };
        line(&head, &mut out);
        for r in &rows {
            line(r, &mut out);
        }
        out.push_str(&self.definitions_text());
        if let Some(bound) = self.angle_random_walk_text() {
            out.push_str(&bound);
            out.push('\n');
        }
        out.push_str(&self.smoothing_text());
        let _ = writeln!(out, "verdict: {}", self.verdict_text());
        out
    }

    /// Smoothed against forward: each filter's peak error inside the outage (empty when the run
    /// was not smoothed).
    pub fn smoothing_text(&self) -> String {
        let mut out = String::new();
        for f in &self.filters {
            if let Some((fwd, smoothed)) = f.smoothing_peaks() {
                let _ = writeln!(
                    out,
                    "{}: peak position error inside the outage: forward {fwd:.3} m, smoothed {smoothed:.3} m ({:.1}x)",
                    f.kind.name(),
                    fwd / smoothed
                );
            }
        }
        out
    }

    /// The tyre events, one line each (empty when there were none or none were watched for).
    pub fn events_text(&self) -> String {
        let mut out = String::new();
        for f in &self.filters {
            for e in &f.events {
                let _ = writeln!(
                    out,
                    "{:.1} s: {}",
                    self.seconds(e.stamp_ns),
                    wsnav_io::events::event_text(f.kind.name(), e)
                );
            }
        }
        out
    }

    /// Seconds of `stamp_ns` since [`Report::t0_ns`].
    pub fn seconds(&self, stamp_ns: i64) -> f64 {
        stamp_ns.saturating_sub(self.t0()) as f64 * 1e-9
    }

    /// Time zero of the plots: [`Report::t0_ns`], else the first estimate.
    pub fn t0(&self) -> i64 {
        self.t0_ns
            .or_else(|| self.filters.iter().filter_map(|f| f.estimates.first()).map(|e| e.stamp_ns).min())
            .unwrap_or(0)
    }

    /// The gyro's angle random walk over the outage, the floor under the gyro filter's heading
    /// error, when the log has a gyro and there was an outage.
    pub fn angle_random_walk_text(&self) -> Option<String> {
        let (g, (duration_s, _)) = (self.gyro_noise?, self.outage_summary?);
        Some(format!(
            "gyro angle random walk over the outage: {:.4} rad (1-sigma; gyro noise {:.4} rad/s per sample at {:.0} Hz, estimated from the log)",
            g.angle_random_walk_rad(duration_s),
            g.noise_radps,
            g.rate_hz
        ))
    }

    /// The calibration as aligned text.
    pub fn calibration_text(&self) -> String {
        let mut out = String::from("calibration (at outage start / final");
        if self.truth_calibration.is_some() {
            out.push_str(" / truth");
        }
        out.push_str("):\n");
        let t = self.truth_calibration;
        let cell = |a: Option<f64>, b: Option<f64>, c: Option<f64>, digits: usize| {
            let f = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.digits$}"));
            let mut s = format!("{} / {}", f(a), f(b));
            if t.is_some() {
                let _ = write!(s, " / {}", f(c));
            }
            s
        };
        for f in &self.filters {
            let (a, b) = (f.calibration_at_outage, f.calibration_final);
            let _ = writeln!(
                out,
                "  {:<14} radius left m {}   radius right m {}",
                f.kind.name(),
                // Micrometres matter: 1 um of differential radius is ~6 mrad of heading per 300 s.
                cell(a.map(|c| c.radius_left_m), b.map(|c| c.radius_left_m), t.map(|c| c.radius_left_m), 6),
                cell(
                    a.map(|c| c.radius_right_m),
                    b.map(|c| c.radius_right_m),
                    t.map(|c| c.radius_right_m),
                    6
                ),
            );
            if b.is_some_and(|c| c.gyro_scale.is_some()) {
                let _ = writeln!(
                    out,
                    "  {:<14} gyro scale {}   gyro bias rad/s {}",
                    "",
                    cell(
                        a.and_then(|c| c.gyro_scale),
                        b.and_then(|c| c.gyro_scale),
                        t.and_then(|c| c.gyro_scale),
                        4
                    ),
                    cell(
                        a.and_then(|c| c.gyro_bias_radps),
                        b.and_then(|c| c.gyro_bias_radps),
                        t.and_then(|c| c.gyro_bias_radps),
                        5
                    ),
                );
            }
        }
        out
    }

    /// The table as Markdown, with the verdict and the definitions.
    pub fn table_markdown(&self) -> String {
        let mut out = format!("# {}\n\n**Verdict:** {}\n\n", self.caption(), self.verdict_text());
        if let Some(t) = self.no_table_text() {
            let _ = writeln!(out, "{t}");
        } else {
            let (head, rows) = self.grid();
            let _ = writeln!(out, "| {} |", head.join(" | "));
            let _ = writeln!(
                out,
                "|{}",
                head.iter()
                    .enumerate()
                    .map(|(i, _)| if i == 0 { "---|" } else { "---:|" })
                    .collect::<String>()
            );
            for r in rows {
                let _ = writeln!(out, "| {} |", r.join(" | "));
            }
            out.push('\n');
            for (term, what) in self.definitions() {
                let _ = writeln!(out, "- **{term}**: {what}");
            }
        }
        if let Some(bound) = self.angle_random_walk_text() {
            let _ = writeln!(out, "\n{bound}");
        }
        let smoothing = self.smoothing_text();
        if !smoothing.is_empty() {
            let _ = write!(out, "\n## Smoothed against forward\n\n{smoothing}");
        }
        let events = self.events_text();
        if !events.is_empty() {
            let _ = write!(out, "\n## Tyre events\n\n```\n{events}```\n");
        }
        out.push_str("\n```\n");
        out.push_str(&self.calibration_text());
        out.push_str("```\n");
        out
    }

    /// The table as JSON.
    pub fn table_json(&self) -> Value {
        let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        let metrics = |r: Option<PaperRow>| {
            r.map_or(Value::Null, |r| {
                let mut m = serde_json::Map::new();
                for (k, v) in METRIC_KEYS.iter().zip(r.values()) {
                    m.insert((*k).to_owned(), num(v));
                }
                Value::Object(m)
            })
        };
        let cal = |c: Option<Calibration>| {
            c.map_or(Value::Null, |c| {
                json!({
                    "radius_left_m": num(c.radius_left_m),
                    "radius_right_m": num(c.radius_right_m),
                    "gyro_scale": c.gyro_scale.map_or(Value::Null, num),
                    "gyro_bias_radps": c.gyro_bias_radps.map_or(Value::Null, num),
                })
            })
        };
        let filters: Vec<Value> = self
            .filters
            .iter()
            .map(|f| {
                json!({
                    "filter": f.kind.name(),
                    "metrics": metrics(f.metrics.as_ref().map(PaperRow::from)),
                    "duration_s": f.metrics.map_or(Value::Null, |m| num(m.duration_s)),
                    "path_length_m": f.metrics.map_or(Value::Null, |m| num(m.path_length_m)),
                    "heading_change_rad": f.metrics.map_or(Value::Null, |m| num(m.heading_change_rad)),
                    "accuracy_with_gnss": f.accuracy.map_or(Value::Null, |a| json!({
                        "samples": a.samples,
                        "position_rms_m": num(a.position_rms_m),
                        "position_max_m": num(a.position_max_m),
                        "heading_rms_rad": num(a.heading_rms_rad),
                        "heading_max_rad": num(a.heading_max_rad),
                    })),
                    "paper": metrics(f.paper),
                    "calibration_at_outage": cal(f.calibration_at_outage),
                    "calibration_final": cal(f.calibration_final),
                })
            })
            .collect();
        let verdict = self.verdict();
        json!({
            "title": self.title,
            "reference": self.reference,
            "verdict": verdict.as_ref().map_or(Value::Null, |v| json!({
                "filter": v.kind.name(),
                "text": v.to_string(),
                "figure": v.figure,
                "reference": v.reference,
                "fused_beaten": v.fused_beaten,
            })),
            "verdict_text": self.verdict_text(),
            "definitions": self.definitions().into_iter().map(|(k, v)| json!({"metric": k, "definition": v})).collect::<Vec<_>>(),
            "outage_ns": self.outage_ns.map_or(Value::Null, |(a, b)| json!([a, b])),
            "truth_calibration": cal(self.truth_calibration),
            "filters": filters,
            "gyro_angle_random_walk": match (self.gyro_noise, self.outage_summary) {
                (Some(g), Some((duration_s, _))) => json!({
                    "heading_sigma_rad": num(g.angle_random_walk_rad(duration_s)),
                    "gyro_noise_radps": num(g.noise_radps),
                    "gyro_rate_hz": num(g.rate_hz),
                }),
                _ => Value::Null,
            },
        })
    }

    /// The results table for the HTML page (the verdict's filter emphasised).
    fn results_table(&self) -> Table {
        let (head, rows) = self.grid();
        // One row per filter reads better on a page: transpose.
        let mut t = Table::new(
            core::iter::once("filter".to_owned()).chain(rows.iter().map(|r| r[0].clone())).collect(),
        );
        for (col, name) in head.iter().enumerate().skip(1) {
            t.rows.push(core::iter::once(name.clone()).chain(rows.iter().map(|r| r[col].clone())).collect());
        }
        if let Some(v) = self.verdict() {
            t.highlight = t.rows.iter().position(|r| r[0] == v.kind.name()).into_iter().collect();
        }
        t.caption = Some(self.caption());
        t
    }

    /// The report as one HTML page: the verdict, the table with its definitions, the plots
    /// ([`crate::plot`]), the tyre events, the calibration, then [`Report::sections`].
    pub fn page(&self) -> Page {
        let mut page = Page::new(&format!("{}: wsnav report", self.title));
        page.lead.clone_from(&self.lead);
        page.verdict(&self.verdict_text());
        let mut results = Section::new("results", "Results");
        match self.no_table_text() {
            Some(t) => results = results.text(&t),
            None => {
                results = results.table(self.results_table()).definitions(self.definitions());
            }
        }
        if let Some(bound) = self.angle_random_walk_text() {
            results = results.text(&bound);
        }
        let smoothing = self.smoothing_text();
        if !smoothing.is_empty() {
            results = results.pre(&smoothing);
        }
        page.push(results);
        let plots = crate::plot::charts(self);
        page.push(
            Section::new("trajectory", "Trajectory")
                .text("Equal scales on both axes. Each filter's track is thin where it had GNSS and thick through the outage (circle: where GNSS was cut, cross: where it came back); the truth dashed black, the GNSS fixes grey. The second panel zooms on the outage's end.")
                .svg(plots.trajectory.render())
                .svg(plots.zoom.render()),
        );
        page.push(
            Section::new("outage", "Error growth through the outage")
                .svg(plots.error_growth.render())
                .svg(plots.heading_error.render()),
        );
        let mut calibration = Section::new("calibration", "Calibration")
            .text("The learnt calibration over the drive, the truth dashed where it is known, the GNSS outage shaded; the y ranges are set by the values after the first quarter of the drive (the start-up transient is clipped, and each panel says so).");
        for c in &plots.calibration {
            calibration = calibration.svg(c.render());
        }
        calibration = calibration.pre(&self.calibration_text());
        page.push(calibration);
        let mut tyres = Section::new("tyres", "Tyre events").svg(plots.tyre_events.render());
        let events = self.events_text();
        if !events.is_empty() {
            tyres = tyres.pre(&events);
        }
        page.push(tyres);
        for s in &self.sections {
            page.push(s.clone());
        }
        page
    }

    /// The report of a run through the engine: `title` names it (the log's file name).
    pub fn from_run(o: &wsnav_run::RunReport, spec: &wsnav_run::RunSpec, title: &str) -> Self {
        let truth = spec.truth.is_some();
        let mut report = Report {
            title: title.to_owned(),
            reference: if truth { "truth" } else { "GNSS" }.to_owned(),
            outage_ns: o.outage.map(|w| (w.start_ns, w.end_ns)),
            t0_ns: o.span_ns.map(|s| s.0),
            tyre_events_watched: spec.tyre_events,
            ..Report::default()
        };
        for f in &o.filters {
            let s = &f.summary;
            report.gyro_noise = report.gyro_noise.or(s.gyro_noise);
            if report.outage_summary.is_none() {
                report.outage_summary = s.metrics.map(|m| (m.duration_s, m.path_length_m));
            }
            if report.truth_calibration.is_none() {
                report.truth_calibration =
                    f.truth_last.filter(|t| t.radius_left_m.is_finite()).map(|t| Calibration {
                        radius_left_m: t.radius_left_m,
                        radius_right_m: t.radius_right_m,
                        gyro_scale: None,
                        gyro_bias_radps: None,
                    });
            }
            let series = f.series.clone().unwrap_or_default();
            let smoothed = f.smoothing.as_ref().and_then(|s| s.errors.clone()).unwrap_or_default();
            report.filters.push(FilterReport {
                kind: s.kind,
                metrics: s.metrics,
                accuracy: s.accuracy,
                paper: None,
                calibration_at_outage: s.pre_outage.as_ref().map(Calibration::of),
                calibration_final: s.last.as_ref().map(Calibration::of),
                estimates: series.estimates,
                errors: series.errors,
                smoothed_errors: smoothed.0,
                forward_errors: smoothed.1,
                events: f.events.clone(),
            });
        }
        if let Some(f) = o.filters.first() {
            if let Some(series) = &f.series {
                report.gnss_track.clone_from(&series.gnss_track);
                report.truth_track.clone_from(&series.truth_track);
                report.truth_radii.clone_from(&series.truth_radii);
            }
            let rate = o
                .info
                .channel_of(wsnav_io::source::Sensor::Wheels)
                .and_then(wsnav_io::source::ChannelInfo::rate_hz);
            if let (Some(outage), Some(rate), Some((a, b))) = (o.outage, rate, o.span_ns) {
                let duration_s = (b - a) as f64 * 1e-9;
                let vehicle = &spec.config.filter.vehicle;
                let mean_radps = f.summary.distance_m / duration_s / vehicle.wheel_radius_m;
                let tick = spec.config.filter.tuning.wheel_tick_rad;
                report.white_noise_sigma = white_noise_sigma(
                    tick,
                    rate,
                    mean_radps,
                    vehicle.wheel_radius_m,
                    vehicle.track_m,
                    outage.duration_s(),
                    40,
                );
                let ticks = (core::f64::consts::TAU / tick).round() as u32;
                report.white_noise_label = white_noise_label(ticks, rate);
            }
        }
        report.lead = run_lead(o, spec);
        report
    }
}

/// The lines that say what a run was.
fn run_lead(o: &wsnav_run::RunReport, spec: &wsnav_run::RunSpec) -> Vec<String> {
    let mut lead = Vec::new();
    let mut first = format!("input: {}", o.input);
    if let Some(d) = o.duration_s() {
        let _ = write!(first, ", {d:.1} s of sensor data");
    }
    if let Some(f) = o.filters.first() {
        let _ = write!(first, ", {:.0} m driven", f.summary.distance_m);
    }
    lead.push(first);
    let names: Vec<&str> = o.filters.iter().map(|f| f.kind().name()).collect();
    let t0 = o.span_ns.map_or(0, |s| s.0);
    let mut second = format!("filters: {}", names.join(", "));
    match o.outage {
        Some(w) => {
            let _ = write!(
                second,
                "; GNSS removed in software from {:.1} s to {:.1} s ({:.1} s)",
                (w.start_ns - t0) as f64 * 1e-9,
                (w.end_ns - t0) as f64 * 1e-9,
                w.duration_s()
            );
        }
        None => second.push_str("; no GNSS outage"),
    }
    let _ = write!(
        second,
        "; scored against {}",
        match &spec.truth {
            Some(wsnav_run::spec::TruthInput::File(p)) => format!("ground truth ({})", p.display()),
            Some(_) => "ground truth".to_owned(),
            None => "the withheld GNSS fixes (no truth given)".to_owned(),
        }
    );
    lead.push(second);
    lead
}

/// The legend of the white-noise curve.
pub fn white_noise_label(ticks_per_rev: u32, rate_hz: f64) -> String {
    format!("white-noise 1-sigma, eq. 15 ({ticks_per_rev} ticks/rev at {rate_hz:.0} Hz)")
}

/// The white-noise 1-sigma heading curve of paper Fig. 11 over `duration_s`: the quantisation
/// error variance of an encoder of `tick_rad` sampled at `rate_hz` on a wheel turning at
/// `mean_radps` ([`wsnav_core::analysis::quantisation_study`]), turned into a heading random
/// walk through the radius and track ([`wsnav_core::analysis::white_noise_heading_sigma_rad`],
/// eq. 15), at `points` durations.
pub fn white_noise_sigma(
    tick_rad: f64,
    rate_hz: f64,
    mean_radps: f64,
    radius_m: f64,
    track_m: f64,
    duration_s: f64,
    points: usize,
) -> Vec<(f64, f64)> {
    use wsnav_core::analysis::{QuantisationStudy, quantisation_study, white_noise_heading_sigma_rad};
    if !(tick_rad > 0.0 && rate_hz > 0.0 && mean_radps.is_finite() && duration_s > 0.0) {
        return Vec::new();
    }
    let study = QuantisationStudy {
        mean_radps,
        amplitude_radps: 0.5 * mean_radps,
        rate_hz,
        ticks_per_rev: (core::f64::consts::TAU / tick_rad).round() as u32,
        duration_s: 60.0,
        ..QuantisationStudy::default()
    };
    let variance = quantisation_study(&study).rate_error_variance;
    let points = points.max(2);
    (0..=points)
        .map(|k| {
            let t = duration_s * k as f64 / points as f64;
            (t, white_noise_heading_sigma_rad(variance, 1.0 / rate_hz, radius_m, track_m, t))
        })
        .collect()
}

/// A tyre event's kind in words.
pub fn event_kind_text(kind: TyreEventKind) -> &'static str {
    match kind {
        TyreEventKind::RadiusDrop => "radius drop",
        TyreEventKind::RadiusRecovered => "radius recovered",
        TyreEventKind::TyreChanged => "tyre changed",
        TyreEventKind::RadiiNotObservable => "radii not observable",
    }
}

/// The file name of a report's input, for its title.
pub fn title_of(input: &Path) -> String {
    input.file_name().map_or_else(|| input.display().to_string(), |n| n.to_string_lossy().into_owned())
}
