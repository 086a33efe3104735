//! The fleet's page (`run DIR --out-dir OUT` writes `OUT/index.html`): the fleet's verdict, a row
//! per vehicle (its verdict, its drives, its calibration) and per log (its verdict, each
//! filter's outage error, its radii, how it ended), the rear radii per vehicle over its drives,
//! and the distribution of the outage error per filter. Everything comes from the fleet summary
//! ([`wsnav_run::fleet::Summary`]): the page says what `summary.csv` and `vehicles.csv` hold.

use std::collections::BTreeMap;

use wsnav_core::session::FilterKind;
use wsnav_run::fleet::Summary;

use crate::html::{Page, Section, Table};
use crate::plot::filter_style;
use crate::report::fmt_num;
use crate::svg::{Chart, Shape, Style};

/// The page of a fleet run: `summary` (a row per log and filter) and `vehicles` (per vehicle and
/// filter, [`Summary::vehicles`]); `title` names the run (the output folder).
pub fn page(summary: &Summary, vehicles: &Summary, title: &str) -> Page {
    let mut page = Page::new(&format!("{title}: wsnav fleet report"));
    let logs = log_rows(summary);
    let ok = logs.iter().filter(|l| l.status == "ok").count();
    page.lead.push(format!(
        "{} logs ({ok} ran through, {} failed, {} duplicates), {} vehicles; one row per log and filter in summary.csv, per vehicle and filter in vehicles.csv",
        logs.len(),
        logs.iter().filter(|l| l.status == "failed").count(),
        logs.iter().filter(|l| l.status == "duplicate").count(),
        logs.iter().filter_map(|l| l.vehicle.as_deref()).collect::<std::collections::BTreeSet<_>>().len(),
    ));
    let filters = filter_order(summary);
    match summary.verdict() {
        Some(v) => {
            page.verdict(&v.to_string());
        }
        None => {
            page.verdict(
                "no verdict: a fleet run without --gnss-outage has no figure that tells the filters apart (with GNSS every filter follows it): run it with --gnss-outage START:END",
            );
        }
    }
    page.push(vehicles_section(summary, vehicles, &filters));
    page.push(logs_section(summary, &logs, &filters));
    page.push(trends_section(summary));
    page.push(distribution_section(summary, &filters));
    page.push(Section::new("definitions", "What the figures are").definitions(definitions()));
    page
}

fn definitions() -> Vec<(String, String)> {
    vec![
        (
            "outage error (%)".to_owned(),
            "100 x the horizontal distance between the estimate (its antenna point) and the last withheld GNSS fix of the outage / the path length of the fixes during the outage: the paper's % Error, against GNSS (a fleet has no ground truth)".to_owned(),
        ),
        (
            "verdict".to_owned(),
            "the filter with the lowest figure (per log: its outage error; per vehicle and for the fleet: the median over the drives), the fused filter kept unless another beats it by more than 10 %".to_owned(),
        ),
        (
            "radius (mm)".to_owned(),
            "the rear wheel's effective rolling radius at the end of the drive (the filter's calibration), with its 1-sigma".to_owned(),
        ),
    ]
}

/// The filters in the summary's order.
fn filter_order(summary: &Summary) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in 0..summary.rows() {
        if let Some(f) = summary.text_at("filter", r)
            && !out.iter().any(|o| o == f)
        {
            out.push(f.to_owned());
        }
    }
    out
}

/// One log, over its rows.
#[derive(Debug)]
struct LogRow {
    log: String,
    vehicle: Option<String>,
    status: String,
    error: Option<String>,
    start_ns: Option<f64>,
    distance_m: Option<f64>,
    rows: Vec<usize>,
}

fn log_rows(summary: &Summary) -> Vec<LogRow> {
    let mut out: Vec<LogRow> = Vec::new();
    for r in 0..summary.rows() {
        let log = summary.text_at("log", r).unwrap_or_default().to_owned();
        let folder = summary.text_at("folder", r).unwrap_or_default().to_owned();
        match out.last_mut() {
            Some(l) if l.log == log && summary.text_at("folder", l.rows[0]) == Some(folder.as_str()) => {
                l.rows.push(r);
            }
            _ => out.push(LogRow {
                log,
                vehicle: summary.text_at("vehicle", r).map(str::to_owned),
                status: summary.text_at("status", r).unwrap_or("?").to_owned(),
                error: summary.text_at("error", r).map(str::to_owned),
                start_ns: summary.float_at("start_ns", r),
                distance_m: summary.float_at("distance_m", r),
                rows: vec![r],
            }),
        }
    }
    out
}

fn row_of(summary: &Summary, rows: &[usize], filter: &str) -> Option<usize> {
    rows.iter().copied().find(|&r| summary.text_at("filter", r) == Some(filter))
}

fn recommended_of(summary: &Summary, rows: &[usize]) -> Option<String> {
    rows.iter()
        .copied()
        .find(|&r| summary.float_at("recommended", r) == Some(1.0))
        .and_then(|r| summary.text_at("filter", r).map(str::to_owned))
}

fn mm(v: Option<f64>) -> String {
    v.map_or("-".to_owned(), |v| format!("{:.3}", v * 1e3))
}

fn vehicles_section(summary: &Summary, vehicles: &Summary, filters: &[String]) -> Section {
    let mut s = Section::new("vehicles", "Vehicles");
    if vehicles.rows() == 0 {
        return s.text(
            "No vehicle ran through (a vehicle is the config's [vehicle] id, else the log's metadata).",
        );
    }
    let with_outage = summary.column("outage_position_error_pct").is_some();
    let mut head = vec!["vehicle".to_owned(), "drives".to_owned(), "use".to_owned()];
    if with_outage {
        head.extend(filters.iter().map(|f| format!("{f}: median outage error (%)")));
    }
    head.extend([
        "left radius (mm)".to_owned(),
        "right radius (mm)".to_owned(),
        "from the filter".to_owned(),
    ]);
    let mut t = Table::new(head).caption("one row per vehicle: its verdict, the median of each filter's outage error over its drives, and its last drive's radii (of the filter it should use, else the first)");
    let mut by_vehicle: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for r in 0..vehicles.rows() {
        if let Some(v) = vehicles.text_at("vehicle", r) {
            by_vehicle.entry(v.to_owned()).or_default().push(r);
        }
    }
    for (v, rows) in &by_vehicle {
        let chosen = recommended_of(vehicles, rows);
        let drives = rows.first().and_then(|&r| vehicles.float_at("drives", r)).map_or(0, |d| d as i64);
        let mut cells = vec![v.clone(), drives.to_string(), chosen.clone().unwrap_or_else(|| "-".to_owned())];
        if with_outage {
            for f in filters {
                cells.push(
                    row_of(vehicles, rows, f)
                        .and_then(|r| vehicles.float_at("outage_position_error_pct_median", r))
                        .map_or("-".to_owned(), fmt_num),
                );
            }
        }
        let r = chosen.as_deref().and_then(|c| row_of(vehicles, rows, c)).or(rows.first().copied());
        let radius = |name: &str, sigma: &str| {
            r.map_or("-".to_owned(), |r| {
                format!("{} ± {}", mm(vehicles.float_at(name, r)), mm(vehicles.float_at(sigma, r)))
            })
        };
        cells.push(radius("last_radius_left_m", "last_radius_left_sigma_m"));
        cells.push(radius("last_radius_right_m", "last_radius_right_sigma_m"));
        cells.push(r.and_then(|r| vehicles.text_at("filter", r)).unwrap_or("-").to_owned());
        t.rows.push(cells);
    }
    s = s.table(t);
    if !with_outage {
        s = s.text("Without --gnss-outage there is no outage error, so no verdict per vehicle.");
    }
    s
}

fn logs_section(summary: &Summary, logs: &[LogRow], filters: &[String]) -> Section {
    let with_outage = summary.column("outage_position_error_pct").is_some();
    let mut head =
        vec!["log".to_owned(), "vehicle".to_owned(), "status".to_owned(), "distance (m)".to_owned()];
    if with_outage {
        head.push("use".to_owned());
        head.extend(filters.iter().map(|f| format!("{f}: outage error (%)")));
    }
    head.extend(["left radius (mm)".to_owned(), "right radius (mm)".to_owned(), "warnings".to_owned()]);
    let mut t = Table::new(head).caption("one row per log (summary.csv has one per log and filter); radii of the filter to use, else the first");
    let mut failures = Vec::new();
    for l in logs {
        let mut cells = vec![
            l.log.clone(),
            l.vehicle.clone().unwrap_or_else(|| "-".to_owned()),
            l.status.clone(),
            l.distance_m.map_or("-".to_owned(), |d| format!("{d:.0}")),
        ];
        let chosen = recommended_of(summary, &l.rows);
        if with_outage {
            cells.push(chosen.clone().unwrap_or_else(|| "-".to_owned()));
            for f in filters {
                cells.push(
                    row_of(summary, &l.rows, f)
                        .and_then(|r| summary.float_at("outage_position_error_pct", r))
                        .map_or("-".to_owned(), fmt_num),
                );
            }
        }
        let r = chosen.as_deref().and_then(|c| row_of(summary, &l.rows, c)).unwrap_or(l.rows[0]);
        cells.push(mm(summary.float_at("radius_left_m", r)));
        cells.push(mm(summary.float_at("radius_right_m", r)));
        cells.push(summary.float_at("warnings", r).map_or("-".to_owned(), |w| format!("{w:.0}")));
        t.rows.push(cells);
        if let Some(e) = &l.error {
            failures.push(format!("{}: {e}", l.log));
        }
    }
    let mut s = Section::new("logs", "Logs").table(t);
    if !failures.is_empty() {
        s = s.text("Logs that failed or were not run:").pre(&failures.join("\n"));
    }
    s
}

/// Per vehicle, its rear radii at the end of each drive (the recommended filter's, else the
/// first filter's), against the drive's start.
fn trends_section(summary: &Summary) -> Section {
    let mut s = Section::new("trends", "Rear radii per vehicle, drive by drive");
    let logs = log_rows(summary);
    let mut by_vehicle: BTreeMap<String, Vec<&LogRow>> = BTreeMap::new();
    for l in logs.iter().filter(|l| l.status == "ok") {
        if let Some(v) = &l.vehicle {
            by_vehicle.entry(v.clone()).or_default().push(l);
        }
    }
    if by_vehicle.is_empty() {
        return s.text("No vehicle ran through: the trends need a vehicle id ([vehicle] id in the config, or the log's metadata).");
    }
    s = s.text("Each point is one drive's final calibration, with its 1-sigma; a step is a tyre changed or inflated, a slope a slow puncture or wear.");
    let t_first = logs.iter().filter_map(|l| l.start_ns).fold(f64::INFINITY, f64::min);
    for (v, mut drives) in by_vehicle {
        drives.sort_by(|a, b| a.start_ns.partial_cmp(&b.start_ns).unwrap_or(core::cmp::Ordering::Equal));
        let mut c = Chart::new(
            &format!("trend-{v}"),
            &format!("{v}: rear radii at the end of each drive"),
            1000.0,
            300.0,
        );
        c.axes("drive start (days since the fleet's first drive)", "radius (mm)");
        for (side, color, shape) in [("left", "#1f77b4", Shape::Circle), ("right", "#d62728", Shape::Square)]
        {
            let mut pts = Vec::new();
            for l in &drives {
                let chosen = recommended_of(summary, &l.rows);
                let r = chosen.as_deref().and_then(|c| row_of(summary, &l.rows, c)).unwrap_or(l.rows[0]);
                let (Some(x), Some(y)) = (l.start_ns, summary.float_at(&format!("radius_{side}_m"), r))
                else {
                    continue;
                };
                let day = (x - t_first) * 1e-9 / 86_400.0;
                let sigma = summary.float_at(&format!("radius_{side}_sigma_m"), r).unwrap_or(0.0);
                c.line(
                    "",
                    &[(day, (y - sigma) * 1e3), (day, (y + sigma) * 1e3)],
                    Style::solid(color).width(1.0),
                );
                c.marker(&format!("{side} rear"), (day, y * 1e3), shape, Style::solid(color), 8.0);
                pts.push((day, y * 1e3));
            }
            c.line("", &pts, Style::solid(color).width(1.0).opacity(0.6));
        }
        if drives.len() == 1 {
            c.note("one drive: the trend needs more");
        }
        s = s.svg(c.render());
    }
    s
}

/// The outage error of every log, per filter: a dot per log, the median a diamond.
fn distribution_section(summary: &Summary, filters: &[String]) -> Section {
    let s = Section::new("distribution", "Outage error per filter, over the logs");
    if summary.column("outage_position_error_pct").is_none() {
        return s.text(
            "No outage error: run the fleet with --gnss-outage START:END to score the filters on every log.",
        );
    }
    let mut c = Chart::new(
        "distribution",
        "position error at the outage's end, % of the distance driven without GNSS (one dot per log)",
        1000.0,
        120.0 + 36.0 * filters.len() as f64,
    );
    c.axes("outage error (% of distance)", "");
    c.y_categories(filters.to_vec());
    let mut t = Table::new(vec![
        "filter".to_owned(),
        "logs".to_owned(),
        "median (%)".to_owned(),
        "p90 (%)".to_owned(),
        "max (%)".to_owned(),
    ])
    .caption("the distribution over the logs of each filter's outage error");
    let mut all = Vec::new();
    for (i, f) in filters.iter().enumerate() {
        let mut v: Vec<f64> = (0..summary.rows())
            .filter(|&r| summary.text_at("filter", r) == Some(f.as_str()))
            .filter_map(|r| summary.float_at("outage_position_error_pct", r))
            .collect();
        v.sort_by(f64::total_cmp);
        let kind = FilterKind::from_name(f).unwrap_or(FilterKind::Fused);
        let style = filter_style(kind);
        let pts: Vec<(f64, f64)> = v.iter().map(|x| (*x, i as f64)).collect();
        c.points("", &pts, Style { opacity: 0.7, ..style }, 3.5);
        let q = |p: f64| -> f64 {
            if v.is_empty() {
                return f64::NAN;
            }
            let k = (p * (v.len() - 1) as f64).round() as usize;
            v[k.min(v.len() - 1)]
        };
        let med = if v.is_empty() {
            f64::NAN
        } else if v.len() % 2 == 1 {
            v[v.len() / 2]
        } else {
            0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2])
        };
        c.marker("median", (med, i as f64), Shape::Diamond, Style::solid(style.color), 13.0);
        t.rows.push(vec![
            f.clone(),
            v.len().to_string(),
            fmt_num(med),
            fmt_num(q(0.9)),
            fmt_num(v.last().copied().unwrap_or(f64::NAN)),
        ]);
        all.extend(v);
    }
    let max = all.iter().copied().fold(0.0, f64::max);
    c.x_range(0.0, if max > 0.0 { max * 1.08 } else { 1.0 });
    if let Some(v) = summary.verdict() {
        t.highlight = t.rows.iter().position(|r| r[0] == v.kind.name()).into_iter().collect();
    }
    s.svg(c.render()).table(t)
}
