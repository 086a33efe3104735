//! SVG plots of a [`Report`] (plotters, SVG backend only: text is SVG `<text>`, no fonts needed).
//!
//! - `trajectory.svg`: the filters' tracks over the GNSS fixes (and the truth);
//! - `error_growth.svg`: position error over the outage;
//! - `heading_error.svg`: heading error over the outage against the white-noise 1-sigma bound
//!   (paper Fig. 11);
//! - `calibration.svg`: radius and gyro-parameter convergence.

use core::ops::Range;

use plotters::prelude::*;

use wsnav_core::metrics::PoseError;

use crate::report::Report;

const PALETTE: [RGBColor; 4] =
    [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];
const MAX_POINTS: usize = 4000;

type PlotResult = Result<(), String>;
type Draw = fn(&Report, &mut String) -> PlotResult;
/// Values of one estimate to plot in a panel: (series name, value).
type Getter = fn(&wsnav_core::Estimate) -> Vec<(&'static str, f64)>;

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Every `k`-th point so at most [`MAX_POINTS`] remain (the last one always kept).
fn thin<T: Copy>(points: &[T]) -> Vec<T> {
    let k = points.len().div_ceil(MAX_POINTS).max(1);
    let mut out: Vec<T> = points.iter().step_by(k).copied().collect();
    if let Some(&last) = points.last()
        && k > 1
        && points.len() % k != 1
    {
        out.push(last);
    }
    out
}

fn range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad)..(hi + pad)
}

/// The files of a report directory ([`write_report`]), in the order they are written.
pub const REPORT_FILES: [&str; 6] =
    ["table.md", "table.json", "trajectory.svg", "error_growth.svg", "heading_error.svg", "calibration.svg"];

/// Write `table.md`, `table.json` and the SVG plots into `dir` (created if needed), each file
/// staged and renamed into place ([`wsnav_run::output`]). Returns the files written.
pub fn write_report(
    report: &Report,
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, wsnav_run::output::OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| wsnav_run::output::OutputError::Io {
        file: dir.to_path_buf(),
        action: "create",
        source,
    })?;
    let mut written = Vec::new();
    let mut put = |name: &str, text: String| -> Result<(), wsnav_run::output::OutputError> {
        let path = dir.join(name);
        wsnav_run::output::write_file(&path, text.as_bytes())?;
        written.push(path);
        Ok(())
    };
    put(REPORT_FILES[0], report.table_markdown())?;
    put(REPORT_FILES[1], serde_json::to_string_pretty(&report.table_json()).unwrap_or_default() + "\n")?;
    for (name, svg) in all(report) {
        put(name, svg)?;
    }
    Ok(written)
}

/// All plots: (file name, SVG text). A plot that cannot be drawn becomes an SVG saying why.
pub fn all(report: &Report) -> Vec<(&'static str, String)> {
    let plots: [(&'static str, Draw); 4] = [
        (REPORT_FILES[2], trajectory),
        (REPORT_FILES[3], error_growth),
        (REPORT_FILES[4], heading_error),
        (REPORT_FILES[5], calibration),
    ];
    plots
        .into_iter()
        .map(|(name, draw)| {
            let mut svg = String::new();
            if let Err(e) = draw(report, &mut svg) {
                svg = format!(
                    "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"600\" height=\"60\"><text x=\"10\" y=\"30\">{name}: {}</text></svg>\n",
                    e.replace('<', "&lt;").replace('&', "&amp;")
                );
            }
            (name, svg)
        })
        .collect()
}

fn trajectory(report: &Report, svg: &mut String) -> PlotResult {
    let root = SVGBackend::with_string(svg, (900, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut xs: Vec<f64> = report.gnss_track.iter().map(|p| p.0).collect();
    let mut ys: Vec<f64> = report.gnss_track.iter().map(|p| p.1).collect();
    for f in &report.filters {
        xs.extend(f.estimates.iter().map(|e| e.east_m));
        ys.extend(f.estimates.iter().map(|e| e.north_m));
    }
    xs.extend(report.truth_track.iter().map(|p| p.0));
    ys.extend(report.truth_track.iter().map(|p| p.1));
    let (mut xr, mut yr) = (range(xs.into_iter()), range(ys.into_iter()));
    // Equal scales on both axes.
    let (w, h) = (xr.end - xr.start, yr.end - yr.start);
    if w > h {
        let c = 0.5 * (yr.start + yr.end);
        yr = (c - w / 2.0)..(c + w / 2.0);
    } else {
        let c = 0.5 * (xr.start + xr.end);
        xr = (c - h / 2.0)..(c + h / 2.0);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{}: trajectory", report.title), ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr, yr)
        .map_err(err)?;
    chart.configure_mesh().x_desc("east (m)").y_desc("north (m)").draw().map_err(err)?;
    let grey = RGBColor(160, 160, 160);
    chart
        .draw_series(thin(&report.gnss_track).into_iter().map(|p| Circle::new(p, 1, grey.filled())))
        .map_err(err)?
        .label("GNSS fixes")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, grey.filled()));
    if !report.truth_track.is_empty() {
        chart
            .draw_series(LineSeries::new(thin(&report.truth_track), BLACK.stroke_width(1)))
            .map_err(err)?
            .label("truth")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    }
    for (i, f) in report.filters.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = f.estimates.iter().map(|e| (e.east_m, e.north_m)).collect();
        chart
            .draw_series(LineSeries::new(thin(&pts), color.stroke_width(1)))
            .map_err(err)?
            .label(f.kind.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

fn outage_start_ns(report: &Report) -> i64 {
    report.outage_ns.map_or_else(
        || report.filters.iter().filter_map(|f| f.errors.first()).map(|e| e.stamp_ns).min().unwrap_or(0),
        |(a, _)| a,
    )
}

fn series_plot(
    svg: &mut String,
    title: &str,
    y_desc: &str,
    series: &[(String, Vec<(f64, f64)>)],
    bound: Option<(&str, &[(f64, f64)])>,
) -> PlotResult {
    let root = SVGBackend::with_string(svg, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let all = series.iter().flat_map(|(_, s)| s.iter());
    let xr = range(all.clone().map(|p| p.0));
    let mut top = range(all.map(|p| p.1)).end;
    if let Some((_, b)) = bound {
        top = top.max(range(b.iter().map(|p| p.1)).end);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(xr, 0.0..top.max(1e-9))
        .map_err(err)?;
    chart.configure_mesh().x_desc("time since the outage began (s)").y_desc(y_desc).draw().map_err(err)?;
    for (i, (name, pts)) in series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(thin(pts), color.stroke_width(1)))
            .map_err(err)?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    if let Some((label, b)) = bound {
        chart
            .draw_series(LineSeries::new(b.iter().copied(), BLACK.stroke_width(2)))
            .map_err(err)?
            .label(label)
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// Per filter, `value` of each outage error against seconds since the outage began (non-finite
/// values left out).
fn error_series(report: &Report, value: impl Fn(&PoseError) -> f64) -> Vec<(String, Vec<(f64, f64)>)> {
    let t0 = outage_start_ns(report);
    let points = |errors: &[PoseError]| -> Vec<(f64, f64)> {
        errors
            .iter()
            .map(|e| ((e.stamp_ns - t0) as f64 * 1e-9, value(e)))
            .filter(|(_, v)| v.is_finite())
            .collect()
    };
    let mut series = Vec::new();
    for f in &report.filters {
        series.push((f.kind.name().to_owned(), points(&f.errors)));
        if !f.smoothed_errors.is_empty() {
            series.push((format!("{} smoothed", f.kind.name()), points(&f.smoothed_errors)));
        }
    }
    series
}

fn error_growth(report: &Report, svg: &mut String) -> PlotResult {
    let series = error_series(report, |e| e.position_m);
    series_plot(
        svg,
        &format!("{}: position error during the outage (vs {})", report.title, report.reference),
        "position error (m)",
        &series,
        None,
    )
}

fn heading_error(report: &Report, svg: &mut String) -> PlotResult {
    let series = error_series(report, |e| e.heading_rad.abs());
    let bound = (!report.white_noise_sigma.is_empty())
        .then_some((report.white_noise_label.as_str(), report.white_noise_sigma.as_slice()));
    series_plot(
        svg,
        &format!("{}: heading error vs white-noise bound (Fig. 11)", report.title),
        "|heading error| (rad)",
        &series,
        bound,
    )
}

fn calibration(report: &Report, svg: &mut String) -> PlotResult {
    let root = SVGBackend::with_string(svg, (900, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((3, 1));
    let t0 = report.filters.iter().filter_map(|f| f.estimates.first()).map(|e| e.stamp_ns).min().unwrap_or(0);
    let t = |ns: i64| (ns - t0) as f64 * 1e-9;
    let getters: [(&str, Getter); 3] = [
        ("wheel radius (m)", |e| vec![("left", e.radius_left_m), ("right", e.radius_right_m)]),
        ("gyro scale a", |e| e.gyro_scale.map(|a| vec![("", a)]).unwrap_or_default()),
        ("gyro bias b (rad/s)", |e| e.gyro_bias_radps.map(|b| vec![("", b)]).unwrap_or_default()),
    ];
    for (panel, (desc, get)) in panels.iter().zip(getters) {
        let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
        for f in &report.filters {
            let mut by_name: Vec<(&'static str, Vec<(f64, f64)>)> = Vec::new();
            for e in &f.estimates {
                for (name, v) in get(e) {
                    if let Some(s) = by_name.iter_mut().find(|(n, _)| *n == name) {
                        s.1.push((t(e.stamp_ns), v));
                    } else {
                        by_name.push((name, vec![(t(e.stamp_ns), v)]));
                    }
                }
            }
            for (name, pts) in by_name {
                let label = if name.is_empty() {
                    f.kind.name().to_owned()
                } else {
                    format!("{} {name}", f.kind.name())
                };
                series.push((label, pts));
            }
        }
        let all = series.iter().flat_map(|(_, s)| s.iter());
        let xr = range(all.clone().map(|p| p.0));
        let yr = range(all.map(|p| p.1));
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{}: {desc}", report.title), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(80)
            .build_cartesian_2d(xr, yr)
            .map_err(err)?;
        chart.configure_mesh().x_desc("time (s)").y_desc(desc).draw().map_err(err)?;
        for (i, (name, pts)) in series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(thin(pts), color.stroke_width(1)))
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(err)?;
        }
    }
    root.present().map_err(err)
}
