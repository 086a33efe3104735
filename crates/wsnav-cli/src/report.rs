//! The paper's table (section 7) for each filter, beside the paper's own numbers, as text,
//! Markdown and JSON; [`crate::plot`] draws it and writes the report directory (`--report DIR`).

use std::fmt::Write as _;

use serde_json::{Value, json};
use wsnav_core::Estimate;
use wsnav_core::metrics::{OutageMetrics, PoseError};
use wsnav_core::session::FilterKind;

pub use wsnav_sim::study::PaperRow;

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
    /// Tyre events, one line each (with `run --events`).
    pub events: Vec<String>,
}

impl FilterReport {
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
    /// The outage window (ns).
    pub outage_ns: Option<(i64, i64)>,
    /// Outage duration (s) and path length (m), from the first filter with metrics.
    pub outage_summary: Option<(f64, f64)>,
    /// The true calibration, when known.
    pub truth_calibration: Option<Calibration>,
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
}

fn fmt_num(v: f64) -> String {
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

impl Report {
    /// Column headers and rows of the table: per filter "ours" and, where the paper has
    /// numbers, "paper".
    fn grid(&self) -> (Vec<String>, Vec<Vec<String>>) {
        let mut head = vec!["metric".to_owned()];
        for f in &self.filters {
            head.push(f.kind.name().to_owned());
            if f.paper.is_some() {
                head.push(format!("paper {}", paper_name(f.kind)));
            }
        }
        let mut rows = Vec::new();
        for (i, label) in METRIC_LABELS.iter().enumerate() {
            let mut r = vec![(*label).to_owned()];
            for f in &self.filters {
                r.push(f.metrics.as_ref().map_or("-".to_owned(), |m| fmt_num(PaperRow::from(m).values()[i])));
                if let Some(p) = f.paper {
                    r.push(fmt_num(p.values()[i]));
                }
            }
            rows.push(r);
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

    /// The table as aligned text.
    pub fn table_text(&self) -> String {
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
        if let Some(bound) = self.angle_random_walk_text() {
            out.push_str(&bound);
            out.push('\n');
        }
        out.push_str(&self.smoothing_text());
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
                out.push_str(e);
                out.push('\n');
            }
        }
        out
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

    /// The table as Markdown.
    pub fn table_markdown(&self) -> String {
        let (head, rows) = self.grid();
        let mut out = format!("# {}\n\n", self.caption());
        let _ = writeln!(out, "| {} |", head.join(" | "));
        let _ = writeln!(
            out,
            "|{}",
            head.iter().enumerate().map(|(i, _)| if i == 0 { "---|" } else { "---:|" }).collect::<String>()
        );
        for r in rows {
            let _ = writeln!(out, "| {} |", r.join(" | "));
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
                    "paper": metrics(f.paper),
                    "calibration_at_outage": cal(f.calibration_at_outage),
                    "calibration_final": cal(f.calibration_final),
                })
            })
            .collect();
        json!({
            "title": self.title,
            "reference": self.reference,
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
}

/// The paper's name of a filter.
fn paper_name(kind: FilterKind) -> &'static str {
    match kind {
        FilterKind::Wheelspeed => "ABS",
        FilterKind::Gyro => "gyro",
        _ => kind.name(),
    }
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
