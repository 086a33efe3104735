//! The charts of a [`Report`] ([`charts`]) and the report directory ([`write_report`]):
//!
//! - `index.html`: the whole report on one page (the verdict, the table with its definitions,
//!   every chart inline);
//! - `table.md`, `table.json`: the table, the verdict and the definitions;
//! - `trajectory.svg`: the filters' tracks over the GNSS fixes and the truth, equal scales,
//!   the outage thick with its start and end marked, and a zoom on the outage's end;
//! - `error_growth.svg`: position error through the outage;
//! - `heading_error.svg`: heading error through the outage, beside the gyro's angle random walk
//!   and the white-noise bound of eq. 15 (paper Fig. 11);
//! - `calibration.svg`: radii, gyro scale and bias, effective track over the drive, with the
//!   truth and the outage;
//! - `tyre_events.svg`: the tyre events on a timeline.
//!
//! Every chart that has nothing to show says why instead (no outage, no gyro, no events watched).

use std::path::{Path, PathBuf};

use wsnav_core::Estimate;
use wsnav_core::metrics::PoseError;
use wsnav_core::session::FilterKind;
use wsnav_core::tyre::TyreEventKind;

use crate::report::{Report, event_kind_text};
use crate::svg::{Chart, Shape, Style};

/// The files of a report directory ([`write_report`]), in the order they are written.
pub const REPORT_FILES: [&str; 8] = [
    "index.html",
    "table.md",
    "table.json",
    "trajectory.svg",
    "error_growth.svg",
    "heading_error.svg",
    "calibration.svg",
    "tyre_events.svg",
];

/// Each filter's colour and dash pattern, the same in every chart (and in `wsnav.plot`).
pub const FILTER_STYLES: [(FilterKind, &str, Option<&str>); 5] = [
    (FilterKind::Fused, "#e6550d", None),
    (FilterKind::Wheelspeed, "#1f77b4", Some("7 3")),
    (FilterKind::Gyro, "#9c27b0", Some("2 2")),
    (FilterKind::WheelspeedEquivalent, "#2ca02c", Some("9 3 2 3")),
    (FilterKind::GyroEquivalent, "#8c564b", Some("4 4")),
];

/// The truth's colour.
pub const TRUTH_COLOR: &str = "#000000";
/// The GNSS fixes' colour.
pub const GNSS_COLOR: &str = "#9a9a9a";
/// The outage's shading.
pub const OUTAGE_SHADE: &str = "#fde9c9";

/// A filter's line style.
pub fn filter_style(kind: FilterKind) -> Style {
    let (color, dash) =
        FILTER_STYLES.iter().find(|(k, ..)| *k == kind).map_or(("#555555", None), |(_, c, d)| (*c, *d));
    Style { color, width: 1.6, dash, opacity: 1.0 }
}

/// Every chart of a report.
#[derive(Clone, Debug)]
pub struct Charts {
    /// The whole drive.
    pub trajectory: Chart,
    /// The outage's end, close up.
    pub zoom: Chart,
    /// Position error through the outage.
    pub error_growth: Chart,
    /// Heading error through the outage.
    pub heading_error: Chart,
    /// One panel per calibration quantity.
    pub calibration: Vec<Chart>,
    /// The tyre events.
    pub tyre_events: Chart,
}

/// The charts of `report`.
pub fn charts(report: &Report) -> Charts {
    let (trajectory, zoom) = trajectory(report);
    Charts {
        trajectory,
        zoom,
        error_growth: error_growth(report),
        heading_error: heading_error(report),
        calibration: calibration(report),
        tyre_events: tyre_events(report),
    }
}

/// Write the report directory (see the module docs) into `dir` (created if needed), each file
/// staged and renamed into place ([`wsnav_run::output`]). Returns the files written.
pub fn write_report(report: &Report, dir: &Path) -> Result<Vec<PathBuf>, wsnav_run::output::OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| wsnav_run::output::OutputError::Io {
        file: dir.to_path_buf(),
        action: "create",
        source,
    })?;
    let c = charts(report);
    let files: [(&str, String); 8] = [
        (REPORT_FILES[0], report.page().render()),
        (REPORT_FILES[1], report.table_markdown()),
        (REPORT_FILES[2], serde_json::to_string_pretty(&report.table_json()).unwrap_or_default() + "\n"),
        (REPORT_FILES[3], crate::svg::stack(&[c.trajectory, c.zoom])),
        (REPORT_FILES[4], c.error_growth.render()),
        (REPORT_FILES[5], c.heading_error.render()),
        (REPORT_FILES[6], crate::svg::stack(&c.calibration)),
        (REPORT_FILES[7], c.tyre_events.render()),
    ];
    let mut written = Vec::new();
    for (name, text) in files {
        let path = dir.join(name);
        wsnav_run::output::write_file(&path, text.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

/// What an outage chart shows without an outage.
fn no_outage(report: &Report) -> String {
    if report.outage_ns.is_some() {
        "no error inside the outage: no reference sample there met an estimate (the filters had not started, or the reference had no sample in the outage)".to_owned()
    } else {
        "no GNSS outage in this run, so no error growth to show: give --gnss-outage START:END (Python gnss_outage_s=(start, end)) to remove GNSS in software, and --truth to score against ground truth".to_owned()
    }
}

fn in_outage(report: &Report, stamp_ns: i64) -> bool {
    report.outage_ns.is_some_and(|(a, b)| (a..b).contains(&stamp_ns))
}

/// The estimates of the drive (thin) and through the outage (thick), their start and end.
fn trajectory(report: &Report) -> (Chart, Chart) {
    let mut full =
        Chart::new("trajectory", &format!("{}: trajectory (east-north, m)", report.title), 1000.0, 640.0);
    full.axes("east (m)", "north (m)").equal_aspect();
    let mut zoom = Chart::new("trajectory-zoom", "the outage's end, close up (m)", 1000.0, 460.0);
    zoom.axes("east (m)", "north (m)").equal_aspect();
    if report.filters.iter().all(|f| f.estimates.is_empty()) {
        full.message("no estimates to draw (the report was made without the run's series)");
        zoom.message("no estimates to draw");
        return (full, zoom);
    }
    full.points("GNSS fixes", &report.gnss_track, Style::solid(GNSS_COLOR).opacity(0.55), 1.3);
    let grey = Style::solid("#222222");
    let mut ends: Vec<(FilterKind, (f64, f64))> = Vec::new();
    for f in &report.filters {
        let style = filter_style(f.kind);
        let all: Vec<(f64, f64)> = f.estimates.iter().map(|e| (e.east_m, e.north_m)).collect();
        full.line(f.kind.name(), &all, Style { width: 1.0, opacity: 0.8, ..style });
        let out: Vec<&Estimate> = f.estimates.iter().filter(|e| in_outage(report, e.stamp_ns)).collect();
        let pts: Vec<(f64, f64)> = out.iter().map(|e| (e.east_m, e.north_m)).collect();
        full.line("", &pts, Style { width: 3.0, ..style });
        if let (Some(a), Some(b)) = (out.first(), out.last()) {
            full.marker(
                "GNSS cut (circle)",
                (a.east_m, a.north_m),
                Shape::Circle,
                Style::solid("#ffffff"),
                10.0,
            );
            full.marker("GNSS back (cross)", (b.east_m, b.north_m), Shape::Cross, grey, 11.0);
            ends.push((f.kind, (b.east_m, b.north_m)));
        }
    }
    if !report.truth_track.is_empty() {
        full.line("truth", &report.truth_track, Style::solid(TRUTH_COLOR).width(1.1).dashed("5 3"));
    }
    if report.outage_ns.is_none() {
        full.note("no GNSS outage in this run (--gnss-outage START:END removes GNSS in software)");
    }
    // The zoom: around the verdict's filter's end of the outage (else the first filter's), wide
    // enough for its error three times over.
    let chosen = report.verdict().map(|v| v.kind);
    let centre = ends.iter().find(|(k, _)| Some(*k) == chosen).or(ends.first()).copied();
    let Some((kind, (cx, cy))) = centre else {
        zoom.message(&no_outage(report));
        return (full, zoom);
    };
    // Wide enough for every filter whose error is within 6x the centred one's.
    let error_of = |k: FilterKind| {
        report.filters.iter().find(|f| f.kind == k).and_then(|f| f.metrics).map(|m| m.position_error_m)
    };
    let centred = error_of(kind).unwrap_or(1.0);
    let widest = report
        .filters
        .iter()
        .filter_map(|f| f.metrics.map(|m| m.position_error_m))
        .filter(|e| *e <= 6.0 * centred.max(0.2))
        .fold(centred, f64::max);
    let half = (1.2 * (widest + centred)).clamp(1.5, 200.0);
    zoom.x_range(cx - 1.6 * half, cx + 1.6 * half).y_range(cy - half, cy + half);
    let near = |p: &(f64, f64)| (p.0 - cx).abs() < 6.0 * half && (p.1 - cy).abs() < 6.0 * half;
    // The stretch around the outage's end only (a loop passes the same place every lap).
    let (from_ns, to_ns) =
        report.outage_ns.map_or((i64::MIN, i64::MAX), |(_, b)| (b - 20_000_000_000, b + 5_000_000_000));
    let fixes: Vec<(f64, f64)> = report.gnss_track.iter().copied().filter(near).collect();
    zoom.points("GNSS fixes", &fixes, Style::solid(GNSS_COLOR).opacity(0.7), 2.2);
    let mut outside = Vec::new();
    for f in &report.filters {
        let style = filter_style(f.kind);
        let pts: Vec<(f64, f64)> = f
            .estimates
            .iter()
            .filter(|e| (from_ns..=to_ns).contains(&e.stamp_ns))
            .map(|e| (e.east_m, e.north_m))
            .collect();
        zoom.line(f.kind.name(), &pts, Style { width: 2.2, ..style });
        if let Some((_, end)) = ends.iter().find(|(k, _)| *k == f.kind) {
            zoom.marker("", *end, Shape::Cross, Style::solid(style.color), 13.0);
            if (end.0 - cx).abs() > 1.6 * half || (end.1 - cy).abs() > half {
                let m = f.metrics.map_or(f64::NAN, |m| m.position_error_m);
                outside.push(format!("{} ({m:.1} m off)", f.kind.name()));
            }
        }
    }
    let truth: Vec<(f64, f64)> = report.truth_track.iter().copied().filter(near).collect();
    if !truth.is_empty() {
        zoom.line("truth", &truth, Style::solid(TRUTH_COLOR).width(1.4).dashed("5 3"));
    }
    zoom.note(&format!(
        "the last 20 s of the outage and 5 s after; crosses: each filter's last estimate before GNSS came back (centred on {}'s)",
        kind.name()
    ));
    if !outside.is_empty() {
        zoom.note(&format!("outside this view: {}", outside.join(", ")));
    }
    (full, zoom)
}

/// The top of a y axis that shows every series but those far above the rest (which leave the
/// plot, named): `peaks` are each series' largest value.
fn robust_top(peaks: &[(String, f64)]) -> (f64, Vec<String>) {
    let mut sorted: Vec<f64> = peaks.iter().map(|p| p.1).filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let Some(&max) = sorted.last() else { return (1.0, Vec::new()) };
    // Drop the largest while it is more than 6x the next: it would flatten the others.
    let mut top = max;
    while sorted.len() >= 2 {
        let (a, b) = (sorted[sorted.len() - 1], sorted[sorted.len() - 2]);
        if a > 6.0 * b && b > 0.0 {
            sorted.pop();
            top = b;
        } else {
            break;
        }
    }
    let top = if top > 0.0 { top * 1.12 } else { 1.0 };
    let clipped = peaks.iter().filter(|p| p.1 > top).map(|p| format!("{} (up to {:.3})", p.0, p.1)).collect();
    (top, clipped)
}

/// Per filter (and its smoothed run), `value` of each outage error against seconds since the
/// outage began (non-finite values left out).
/// One error curve: the filter, whether it is the smoothed run's, and (s since the cut, value).
type ErrorCurve = (FilterKind, bool, Vec<(f64, f64)>);

fn error_series(report: &Report, value: impl Fn(&PoseError) -> f64) -> Vec<ErrorCurve> {
    let t0 = report
        .outage_ns
        .map(|o| o.0)
        .or_else(|| report.filters.iter().filter_map(|f| f.errors.first()).map(|e| e.stamp_ns).min());
    let Some(t0) = t0 else { return Vec::new() };
    let points = |errors: &[PoseError]| -> Vec<(f64, f64)> {
        errors
            .iter()
            .map(|e| ((e.stamp_ns - t0) as f64 * 1e-9, value(e)))
            .filter(|(_, v)| v.is_finite())
            .collect()
    };
    let mut out = Vec::new();
    for f in &report.filters {
        out.push((f.kind, false, points(&f.errors)));
        if !f.smoothed_errors.is_empty() {
            out.push((f.kind, true, points(&f.smoothed_errors)));
        }
    }
    out.retain(|s| !s.2.is_empty());
    out
}

/// Draw the error series; the y axis' top (the far larger ones leave the plot) and their names.
fn draw_errors(chart: &mut Chart, series: &[ErrorCurve], unit: &str) -> (f64, Vec<String>) {
    let peaks: Vec<(String, f64)> = series
        .iter()
        .map(|(k, smoothed, pts)| {
            let name = if *smoothed { format!("{} smoothed", k.name()) } else { k.name().to_owned() };
            (name, pts.iter().map(|p| p.1).fold(0.0, f64::max))
        })
        .collect();
    let (top, clipped) = robust_top(&peaks);
    for ((kind, smoothed, pts), (name, _)) in series.iter().zip(&peaks) {
        let style = filter_style(*kind);
        let style = if *smoothed { Style { width: 1.2, opacity: 0.6, ..style } } else { style };
        let end = pts.last().copied().unwrap_or((0.0, 0.0));
        chart.line(&format!("{name}: {} {unit} at the end", fmt_end(end.1)), pts, style);
    }
    chart.y_range(0.0, top);
    (top, clipped)
}

fn fmt_end(v: f64) -> String {
    crate::report::fmt_num(v)
}

fn error_growth(report: &Report) -> Chart {
    let mut c = Chart::new(
        "error-growth",
        &format!("position error through the outage, against {}", report.reference_text()),
        1000.0,
        420.0,
    );
    c.axes("time since GNSS was cut (s)", "position error (m)");
    let series = error_series(report, |e| e.position_m);
    if series.is_empty() {
        c.message(&no_outage(report));
        return c;
    }
    let (_, clipped) = draw_errors(&mut c, &series, "m");
    if !clipped.is_empty() {
        c.note(&format!("leaving the plot (to keep the others readable): {}", clipped.join(", ")));
    }
    c
}

fn heading_error(report: &Report) -> Chart {
    let mut c = Chart::new(
        "heading-error",
        &format!("|heading error| through the outage, against {}", report.reference_text()),
        1000.0,
        440.0,
    );
    c.axes("time since GNSS was cut (s)", "|heading error| (rad)");
    let series = error_series(report, |e| e.heading_rad.abs());
    if series.is_empty() {
        let why = if report.outage_ns.is_some() && !report.against_truth() {
            "no heading error inside the outage: the GNSS reference had no course there (a course needs a GNSS velocity above the minimum speed)".to_owned()
        } else if report.outage_ns.is_some() {
            "no heading error inside the outage: the truth has no yaw".to_owned()
        } else {
            no_outage(report)
        };
        c.message(&why);
        return c;
    }
    let (mut y_top, clipped) = draw_errors(&mut c, &series, "rad");
    // The gyro's angle random walk: the floor under the gyro filters' heading error.
    if let (Some(g), Some((duration_s, _))) = (report.gyro_noise, report.outage_summary) {
        let arw: Vec<(f64, f64)> = (0..=60)
            .map(|k| {
                let t = duration_s * f64::from(k) / 60.0;
                (t, g.angle_random_walk_rad(t))
            })
            .collect();
        y_top = y_top.max(arw.last().map_or(0.0, |p| p.1) * 1.05);
        c.line("gyro angle random walk, 1-sigma", &arw, Style::solid("#666666").width(1.2).dashed("6 3"));
    }
    if let Some(&(_, wn_end)) = report.white_noise_sigma.last() {
        if wn_end <= 3.0 * y_top {
            y_top = y_top.max(wn_end * 1.05);
            c.note("white-noise bound: the heading error eq. 15 predicts if the wheels' quantisation error were white");
        } else {
            c.note(&format!(
                "the white-noise bound of eq. 15 leaves the plot ({wn_end:.2} rad at the outage's end): the quantisation error is not white (paper section 3), so the filters stay far below it"
            ));
        }
        c.line(
            &report.white_noise_label,
            &report.white_noise_sigma,
            Style::solid("#999999").width(1.2).dashed("2 3"),
        );
    }
    if !clipped.is_empty() {
        c.note(&format!("leaving the plot: {}", clipped.join(", ")));
    }
    c.y_range(0.0, y_top);
    c
}

/// One calibration quantity: its name, unit, the smallest span of its y axis, and how to read
/// it from an estimate.
struct Quantity {
    id: &'static str,
    title: &'static str,
    min_span: f64,
    value: fn(&Estimate) -> Option<f64>,
    truth: Option<f64>,
    /// Only the filters with one equivalent radius (Some(true)), only the others (Some(false)).
    equivalent: Option<bool>,
}

fn calibration(report: &Report) -> Vec<Chart> {
    let t0 = report.t0();
    let t = |ns: i64| (ns - t0) as f64 * 1e-9;
    let truth = report.truth_calibration;
    let quantities = [
        Quantity {
            id: "cal-left",
            title: "left rear radius (m)",
            min_span: 4e-4,
            value: |e| Some(e.radius_left_m),
            truth: truth.map(|c| c.radius_left_m),
            equivalent: Some(false),
        },
        Quantity {
            id: "cal-right",
            title: "right rear radius (m)",
            min_span: 4e-4,
            value: |e| Some(e.radius_right_m),
            truth: truth.map(|c| c.radius_right_m),
            equivalent: Some(false),
        },
        Quantity {
            id: "cal-scale",
            title: "gyro scale a",
            min_span: 2e-3,
            value: |e| e.gyro_scale,
            truth: truth.and_then(|c| c.gyro_scale),
            equivalent: None,
        },
        Quantity {
            id: "cal-bias",
            title: "gyro bias b (rad/s)",
            min_span: 2e-4,
            value: |e| e.gyro_bias_radps,
            truth: truth.and_then(|c| c.gyro_bias_radps),
            equivalent: None,
        },
        Quantity {
            id: "cal-track",
            title: "effective track (m)",
            min_span: 5e-3,
            value: |e| e.track_and_sigma_m.map(|t| t.0),
            truth: None,
            equivalent: None,
        },
        Quantity {
            id: "cal-equivalent",
            title: "equivalent rear radius (m), one for both wheels",
            min_span: 4e-4,
            value: |e| Some(e.radius_left_m),
            truth: None,
            equivalent: Some(true),
        },
    ];
    let mut charts = Vec::new();
    for q in quantities {
        let series: Vec<(FilterKind, Vec<(f64, f64)>)> = report
            .filters
            .iter()
            .filter(|f| q.equivalent.is_none_or(|eq| eq == is_equivalent(f.kind)))
            .map(|f| {
                (f.kind, f.estimates.iter().filter_map(|e| Some((t(e.stamp_ns), (q.value)(e)?))).collect())
            })
            .filter(|(_, pts): &(FilterKind, Vec<(f64, f64)>)| !pts.is_empty())
            .collect();
        if series.is_empty() {
            continue;
        }
        let mut c = Chart::new(q.id, &format!("calibration: {}", q.title), 1000.0, 300.0);
        c.axes("time (s)", q.title);
        if let Some((a, b)) = report.outage_ns {
            c.span("GNSS outage", t(a), t(b), OUTAGE_SHADE);
        }
        for (kind, pts) in &series {
            c.line(kind.name(), pts, filter_style(*kind));
        }
        // The truth: over time where it is known (radii), else a constant.
        let truth_pts: Vec<(f64, f64)> = match q.id {
            "cal-left" if !report.truth_radii.is_empty() => {
                report.truth_radii.iter().map(|r| (t(r.0), r.1)).collect()
            }
            "cal-right" if !report.truth_radii.is_empty() => {
                report.truth_radii.iter().map(|r| (t(r.0), r.2)).collect()
            }
            _ => match q.truth {
                Some(v) if v.is_finite() => {
                    let (lo, hi) = series
                        .iter()
                        .flat_map(|s| s.1.iter().map(|p| p.0))
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
                    vec![(lo, v), (hi, v)]
                }
                _ => Vec::new(),
            },
        };
        if !truth_pts.is_empty() {
            c.line("truth", &truth_pts, Style::solid(TRUTH_COLOR).width(1.3).dashed("5 3"));
        }
        // The y range from the steady state: the values after the first quarter of the drive.
        let (x_lo, x_hi) = series
            .iter()
            .flat_map(|s| s.1.iter().map(|p| p.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
        let late = x_lo + 0.25 * (x_hi - x_lo);
        let steady = series
            .iter()
            .flat_map(|s| s.1.iter().filter(|p| p.0 >= late).map(|p| p.1))
            .chain(truth_pts.iter().map(|p| p.1))
            .filter(|v| v.is_finite());
        let (lo, hi) = steady.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        if lo.is_finite() {
            let span = (hi - lo).max(q.min_span);
            let mid = 0.5 * (lo + hi);
            let (ylo, yhi) = (mid - 0.62 * span, mid + 0.62 * span);
            c.y_range(ylo, yhi);
            let clipped = series.iter().any(|s| s.1.iter().any(|p| p.1 < ylo || p.1 > yhi));
            if clipped {
                c.note("the start-up transient is clipped: the y range is the steady state's (after the first quarter of the drive)");
            }
        }
        charts.push(c);
    }
    if charts.is_empty() {
        let mut c = Chart::new("cal", "calibration", 1000.0, 200.0);
        c.message("no estimates to draw (the report was made without the run's series)");
        charts.push(c);
    }
    charts
}

fn is_equivalent(kind: FilterKind) -> bool {
    matches!(kind, FilterKind::WheelspeedEquivalent | FilterKind::GyroEquivalent)
}

fn tyre_events(report: &Report) -> Chart {
    // The first filter on top.
    let names: Vec<String> = report.filters.iter().rev().map(|f| f.kind.name().to_owned()).collect();
    let rows = names.len();
    let mut c = Chart::new(
        "tyre-events",
        "tyre events on the drive's timeline",
        1000.0,
        130.0 + 30.0 * names.len() as f64,
    );
    c.axes("time (s)", "");
    if !report.tyre_events_watched {
        c.message("tyre events were not watched for in this run: give --events FILE.jsonl (Python events=True) to watch the rear radii for drops, recoveries and tyre changes");
        return c;
    }
    let t0 = report.t0();
    let t = |ns: i64| (ns - t0) as f64 * 1e-9;
    c.y_categories(names);
    let end =
        report.filters.iter().filter_map(|f| f.estimates.last()).map(|e| t(e.stamp_ns)).fold(0.0, f64::max);
    c.x_range(0.0, end.max(1.0));
    if let Some((a, b)) = report.outage_ns {
        c.span("GNSS outage", t(a), t(b), OUTAGE_SHADE);
    }
    let mut any = false;
    for (row, f) in report.filters.iter().enumerate() {
        for e in &f.events {
            any = true;
            let (shape, color) = match e.kind {
                TyreEventKind::RadiusDrop => (Shape::Triangle, "#d62728"),
                TyreEventKind::RadiusRecovered => (Shape::Circle, "#2ca02c"),
                TyreEventKind::TyreChanged => (Shape::Square, "#1f77b4"),
                TyreEventKind::RadiiNotObservable => (Shape::Diamond, "#bbbbbb"),
            };
            let at = (t(e.stamp_ns), (rows - 1 - row) as f64);
            c.marker(event_kind_text(e.kind), at, shape, Style::solid(color), 11.0);
            if e.kind != TyreEventKind::RadiiNotObservable {
                let wheel =
                    e.wheel.map_or("both", |w| if w.name() == "rear_left" { "left" } else { "right" });
                c.label(at, &format!("{:+.2} mm {wheel}", e.radius_change_m() * 1e3), "#333333");
            }
        }
    }
    if !any {
        c.note(
            "no tyre event on this drive (watched by every filter's monitor once it had learnt its baseline)",
        );
    }
    c
}
