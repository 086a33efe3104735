//! `wsnav.run`: a [`wsnav_run::RunSpec`] built from the Python arguments and run by the engine
//! (the CLI's), with the GIL released; its columns, report and warnings back as dicts. And the
//! reference loop (`wsnav_sim::study::run_study`) the tests and benchmarks compare it with.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use wsnav_core::filter::Stats;
use wsnav_core::geo::{EnuFrame, Geodetic};
use wsnav_core::metrics::{GnssOutage, OutageMetrics, OutageTracker, Pose, PoseError};
use wsnav_core::session::{FilterKind, MEASUREMENT_KINDS, Output, Summary};
use wsnav_core::tyre::TyreEvent;
use wsnav_core::{Calibration, Tuning};
use wsnav_io::truth::TruthRow;
use wsnav_run::sink::columns::{Columns, ColumnsSink, FilterColumns};
use wsnav_run::spec::{FilterChoice, OutageSpec, TruthInput, WarmStart, resolve_config};
use wsnav_run::{FilterReport, Input, NoProgress, Opened, RunReport, RunSpec};
use wsnav_sim::study::{self, filter_config_for};

use crate::config::explicit_config;
use crate::drive::{Held, optional_array};
use crate::error::{BindingError, Result};

/// The filter kind of a Python name.
pub fn filter_kind(name: &str) -> Result<FilterKind> {
    FilterKind::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = FilterKind::ALL.iter().map(|k| k.name()).collect();
        BindingError::input(format!("filter must be one of {names:?}, 'both' or 'all', not {name:?}"))
    })
}

/// Columns as numpy arrays in `out`.
fn columns_into(c: Columns, kind: FilterKind, out: &Bound<'_, PyDict>) -> PyResult<()> {
    let py = out.py();
    let n = c.len();
    let names = kind.state_names();
    out.set_item("stamp_ns", PyArray1::from_vec(py, c.stamp_ns))?;
    let floats = [
        ("lat_deg", c.lat_deg),
        ("lon_deg", c.lon_deg),
        ("alt_m", c.alt_m),
        ("east_m", c.east_m),
        ("north_m", c.north_m),
        ("yaw_rad", c.yaw_rad),
        ("speed_mps", c.speed_mps),
        ("yaw_rate_radps", c.yaw_rate_radps),
        ("radius_left_m", c.radius_left_m),
        ("radius_right_m", c.radius_right_m),
        ("gyro_scale", c.gyro_scale),
        ("gyro_bias_radps", c.gyro_bias_radps),
        ("sigma_yaw_rad", c.sigma_yaw_rad),
        ("nis", c.nis),
    ];
    for (k, v) in floats {
        out.set_item(k, PyArray1::from_vec(py, v))?;
    }
    out.set_item("gnss_used", PyArray1::from_vec(py, c.gnss_used))?;
    let sigmas: Vec<f64> = c.sigma_east_north_m.iter().flatten().copied().collect();
    let matrix = |v: Vec<f64>, k: usize| {
        Array2::from_shape_vec((n, k), v)
            .map_err(|e| BindingError::new(crate::error::Kind::Numerical, e.to_string()))
    };
    out.set_item("sigma_east_north_m", matrix(sigmas, 2)?.into_pyarray(py))?;
    out.set_item("state", matrix(c.state, names.len())?.into_pyarray(py))?;
    out.set_item("covariance_diagonal", matrix(c.covariance_diagonal, names.len())?.into_pyarray(py))?;
    out.set_item("state_names", names.to_vec())?;
    Ok(())
}

/// The paper's table as a dict (None when the outage was never seen).
pub fn metrics_dict(py: Python<'_>, m: Option<OutageMetrics>) -> PyResult<Option<Bound<'_, PyDict>>> {
    let Some(m) = m else { return Ok(None) };
    let d = PyDict::new(py);
    for (name, value) in m.fields() {
        d.set_item(name, value)?;
    }
    Ok(Some(d))
}

/// The statistics of `Stats::fields` that are not counters and whose name does not start with
/// `last_`.
const FLOAT_STATS: [&str; 3] =
    ["wheel_heading_noise_rad_per_sqrt_m", "heading_noise_scale", "gyro_bias_walk_factor"];

/// The filter's counters and statistics as a dict.
pub fn stats_dict<'py>(py: Python<'py>, s: &Stats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in s.fields() {
        // Counters as Python ints, statistics as floats (None before the first update). The
        // learnt noises and factors are statistics too: as ints they read 0.
        if name.starts_with("last_") || FLOAT_STATS.contains(&name) {
            d.set_item(name, value.is_finite().then_some(value))?;
        } else {
            d.set_item(name, value as u64)?;
        }
    }
    Ok(d)
}

fn errors_dict<'py>(py: Python<'py>, errors: &[PoseError]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("stamp_ns", PyArray1::from_iter(py, errors.iter().map(|e| e.stamp_ns)))?;
    d.set_item("position_m", PyArray1::from_iter(py, errors.iter().map(|e| e.position_m)))?;
    d.set_item("heading_rad", PyArray1::from_iter(py, errors.iter().map(|e| e.heading_rad)))?;
    Ok(d)
}

/// A calibration as a dict: the fields of its JSON form (`wsnav_io::calibration`), so that it
/// can be handed back to `run(calibration=...)`, and the 1-sigma of each state beside them.
fn calibration_dict<'py>(py: Python<'py>, c: Option<&Calibration>) -> PyResult<Option<Bound<'py, PyDict>>> {
    let Some(c) = c else { return Ok(None) };
    let d = PyDict::new(py);
    let cov = c.radius_covariance_m2;
    d.set_item("vehicle", c.vehicle.as_str())?;
    d.set_item("stamp_ns", c.stamp_ns)?;
    d.set_item("radius_right_m", c.radius_right_m)?;
    d.set_item("radius_left_m", c.radius_left_m)?;
    d.set_item("radius_covariance_m2", cov.iter().map(|r| r.to_vec()).collect::<Vec<_>>())?;
    d.set_item("radius_right_sigma_m", cov[0][0].max(0.0).sqrt())?;
    d.set_item("radius_left_sigma_m", cov[1][1].max(0.0).sqrt())?;
    match &c.gyro {
        Some(g) => {
            let gd = PyDict::new(py);
            let gc = g.state_covariance;
            gd.set_item("scale", g.scale)?;
            gd.set_item("bias_radps", g.bias_radps)?;
            gd.set_item("state_covariance", gc.iter().map(|r| r.to_vec()).collect::<Vec<_>>())?;
            let (scale_sigma, bias_sigma_radps) = g.scale_and_bias_sigmas();
            gd.set_item("scale_sigma", scale_sigma)?;
            gd.set_item("bias_sigma_radps", bias_sigma_radps)?;
            gd.set_item("inv_scale_sigma", gc[0][0].max(0.0).sqrt())?;
            gd.set_item("bias_over_scale_sigma_radps", gc[1][1].max(0.0).sqrt())?;
            d.set_item("gyro", gd)?;
        }
        None => d.set_item("gyro", py.None())?,
    }
    match &c.track {
        Some(t) => {
            let td = PyDict::new(py);
            td.set_item("track_m", t.track_m)?;
            td.set_item("variance_m2", t.variance_m2)?;
            td.set_item("track_sigma_m", t.variance_m2.max(0.0).sqrt())?;
            d.set_item("track", td)?;
        }
        None => d.set_item("track", py.None())?,
    }
    Ok(Some(d))
}

/// A tyre event as a dict: the fields of `run --events` (`wsnav_io::events`).
fn event_dict<'py>(py: Python<'py>, filter: &str, e: &TyreEvent) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let num = |v: f64| v.is_finite().then_some(v);
    d.set_item("stamp_ns", e.stamp_ns)?;
    d.set_item("kind", e.kind.name())?;
    d.set_item("wheel", e.wheel.map(wsnav_core::tyre::Wheel::name))?;
    d.set_item("radius_change_m", num(e.radius_change_m()))?;
    d.set_item("sigma_m", num(e.sigma_m))?;
    d.set_item("baseline_radius_m", num(e.baseline_m))?;
    d.set_item("filter", filter)?;
    Ok(d)
}

/// A session's counters beside the filter's: withheld, estimates, refused, latency.
fn summary_stats<'py>(py: Python<'py>, summary: &Summary) -> PyResult<Bound<'py, PyDict>> {
    let stats = stats_dict(py, &summary.stats)?;
    stats.set_item("gnss_withheld", summary.gnss_withheld)?;
    stats.set_item("estimates", summary.estimates)?;
    stats.set_item("refused", summary.refused_total())?;
    let (latency, latency_applied) = summary.gnss_velocity_latency_s;
    stats.set_item("gnss_velocity_latency_s", latency)?;
    stats.set_item("gnss_velocity_latency_applied_s", latency_applied)?;
    let first = summary.refused.iter().filter_map(|r| r.first).min_by_key(|(t, _)| *t);
    stats.set_item("first_refusal", first.map(|(t, e)| format!("measurement at {t} ns: {e}")))?;
    Ok(stats)
}

/// A filter's counters beside the session's: refusals by kind, Null Island.
fn stats_of<'py>(py: Python<'py>, f: &FilterReport) -> PyResult<Bound<'py, PyDict>> {
    let stats = summary_stats(py, &f.summary)?;
    let by_kind = PyDict::new(py);
    for (name, r) in MEASUREMENT_KINDS.iter().zip(&f.refused) {
        let k = PyDict::new(py);
        k.set_item("count", r.count)?;
        k.set_item("first_stamp_ns", r.first.as_ref().map(|(t, ..)| *t))?;
        k.set_item("first_error", r.first.as_ref().map(|(_, _, why)| why.clone()))?;
        by_kind.set_item(*name, k)?;
    }
    stats.set_item("refused_by_kind", by_kind)?;
    stats.set_item("null_island", f.null_island.count)?;
    stats.set_item("null_island_first_stamp_ns", f.null_island.first.as_ref().map(|(t, ..)| *t))?;
    Ok(stats)
}

/// One filter's result as the dict `wsnav.Result` is built from.
#[allow(
    clippy::option_option,
    reason = "the report's tyre_monitor: none, learning, or watching since a stamp"
)]
fn filter_dict<'py>(
    py: Python<'py>,
    summary: &Summary,
    stats: Bound<'py, PyDict>,
    columns: FilterColumns,
    tyre_monitor: Option<Option<i64>>,
    smoothing_failed: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = columns.kind;
    let d = PyDict::new(py);
    columns_into(columns.columns, kind, &d)?;
    match columns.forward {
        Some(forward) => {
            let f = PyDict::new(py);
            columns_into(forward, kind, &f)?;
            d.set_item("forward", f)?;
        }
        None => d.set_item("forward", py.None())?,
    }
    d.set_item("smoothing_failed", smoothing_failed)?;
    let events = PyList::empty(py);
    for e in &columns.events {
        events.append(event_dict(py, kind.name(), e)?)?;
    }
    d.set_item("events", events)?;
    // None without the monitor; else learning (since None) or watching since a stamp.
    match tyre_monitor {
        Some(since) => {
            let m = PyDict::new(py);
            m.set_item("state", if since.is_some() { "watching" } else { "learning" })?;
            m.set_item("since_ns", since)?;
            d.set_item("tyre_monitor", m)?;
        }
        None => d.set_item("tyre_monitor", py.None())?,
    }
    d.set_item("filter", kind.name())?;
    d.set_item("metrics", metrics_dict(py, summary.metrics)?)?;
    d.set_item("stats", stats)?;
    let calibration = PyDict::new(py);
    calibration.set_item("pre_outage", calibration_dict(py, summary.calibration_pre_outage.as_ref())?)?;
    calibration.set_item("post_outage", calibration_dict(py, summary.calibration_post_outage.as_ref())?)?;
    calibration.set_item("final", calibration_dict(py, summary.calibration.as_ref())?)?;
    d.set_item("calibration", calibration)?;
    d.set_item("errors", errors_dict(py, &columns.errors)?)?;
    d.set_item("origin", summary.origin.map(|o| (o.lat_deg, o.lon_deg, o.alt_m)))?;
    d.set_item("output_origin", columns.origin.map(|o| (o.lat_deg, o.lon_deg, o.alt_m)))?;
    d.set_item("outage_ns", summary.outage.map(|o| (o.start_ns, o.end_ns)))?;
    Ok(d)
}

/// The run's report as the dict `wsnav.run` reads: per filter, then what the run said.
pub(crate) fn report_dict<'py>(
    py: Python<'py>,
    report: &RunReport,
    columns: ColumnsSink,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let filters = PyList::empty(py);
    let mut columns = columns.filters;
    for f in &report.filters {
        let i = columns.iter().position(|c| c.kind == f.kind());
        let c = match i {
            Some(i) => columns.remove(i),
            None => FilterColumns {
                kind: f.kind(),
                columns: Columns::default(),
                forward: None,
                origin: None,
                errors: Vec::new(),
                events: Vec::new(),
            },
        };
        let failed = f.smoothing.as_ref().and_then(|s| s.failure.as_ref()).map(ToString::to_string);
        let monitor = if report.tyre_events { Some(f.tyre_monitor.flatten()) } else { None };
        filters.append(filter_dict(py, &f.summary, stats_of(py, f)?, c, monitor, failed)?)?;
    }
    d.set_item("filters", filters)?;
    let warnings: Vec<String> = report.warnings().iter().map(ToString::to_string).collect();
    d.set_item("warnings", warnings)?;
    d.set_item("summary", report.summary_text())?;
    match report.verdict() {
        Some(v) => {
            let scores = PyDict::new(py);
            for s in &v.ranked {
                scores.set_item(s.kind.name(), s.value)?;
            }
            d.set_item("verdict", (Some(v.kind.name()), v.to_string(), scores))?;
        }
        None => d.set_item("verdict", (None::<&str>, wsnav_run::verdict::NO_VERDICT, PyDict::new(py)))?,
    }
    d.set_item("nothing", report.nothing_estimated())?;
    d.set_item("fatal", report.fatal.as_ref().map(ToString::to_string))?;
    d.set_item("input", &report.input)?;
    d.set_item("span_ns", report.span_ns)?;
    d.set_item("loop_s", report.elapsed_s)?;
    let read = PyDict::new(py);
    for (k, v) in &report.read {
        read.set_item(*k, v)?;
    }
    d.set_item("read", read)?;
    let written: Vec<String> = report.written.iter().map(|(_, p, _)| p.display().to_string()).collect();
    d.set_item("written", written)?;
    Ok(d)
}

/// Truth rows from a dict of arrays (`stamp_ns`, `lat_deg`, `lon_deg`, `yaw_rad`; `alt_m`
/// optional).
fn truth_rows(d: &Bound<'_, PyDict>) -> Result<Arc<[TruthRow]>> {
    let t = optional_array::<i64>(d, "stamp_ns")?.ok_or_else(|| BindingError::input("truth: no stamp_ns"))?;
    let t = t.as_slice().map_err(|e| BindingError::input(format!("truth stamp_ns: {e}")))?;
    let column = |k: &str| -> Result<Vec<f64>> {
        match optional_array::<f64>(d, k)? {
            Some(a) => {
                let v = a.as_slice().map_err(|e| BindingError::input(format!("truth {k}: {e}")))?.to_vec();
                if v.len() != t.len() {
                    return Err(BindingError::input(format!(
                        "truth {k} has {} values but stamp_ns has {}",
                        v.len(),
                        t.len()
                    )));
                }
                Ok(v)
            }
            None => Ok(vec![f64::NAN; t.len()]),
        }
    };
    let (lat, lon, alt, yaw) = (column("lat_deg")?, column("lon_deg")?, column("alt_m")?, column("yaw_rad")?);
    Ok(t.iter()
        .enumerate()
        .map(|(i, &stamp_ns)| TruthRow {
            lat_deg: lat[i],
            lon_deg: lon[i],
            alt_m: alt[i],
            yaw_rad: yaw[i],
            ..TruthRow::at(stamp_ns)
        })
        .collect())
}

/// Run the engine; see `wsnav.run`. The input is a drive's streams (`streams`), an MCAP log
/// (`log`) or text logs (`can`, `nmea`). `config` is laid over nothing: it is the explicit
/// configuration (a dict) and `config_path` a file, either of which beats a `<stem>.toml`
/// beside a log.
#[pyfunction]
#[pyo3(signature = (*, streams=None, log=None, can=None, nmea=None, filter=None, config=None, config_origin="config", config_path=None, gnss_outage_s=None, output_rate_hz=None, truth=None, calibration_json=None, calibration_path=None, smooth=false, tyre_events=false, time_offset_s=None, csv=None, events_path=None, prefetch=true, end_ns=None, name="drive", report=None, parquet=None, sweep_s=None, scalar="f64"))]
#[allow(clippy::too_many_arguments)]
pub fn _run<'py>(
    py: Python<'py>,
    streams: Option<&Bound<'py, PyDict>>,
    log: Option<PathBuf>,
    can: Option<PathBuf>,
    nmea: Option<PathBuf>,
    filter: Option<&str>,
    config: Option<&Bound<'py, PyDict>>,
    config_origin: &str,
    config_path: Option<PathBuf>,
    gnss_outage_s: Option<(f64, f64)>,
    output_rate_hz: Option<f64>,
    truth: Option<&Bound<'py, PyDict>>,
    calibration_json: Option<&str>,
    calibration_path: Option<PathBuf>,
    smooth: bool,
    tyre_events: bool,
    time_offset_s: Option<&Bound<'py, PyAny>>,
    csv: Option<PathBuf>,
    events_path: Option<PathBuf>,
    prefetch: bool,
    end_ns: Option<i64>,
    name: &str,
    report: Option<PathBuf>,
    parquet: Option<PathBuf>,
    sweep_s: Option<Vec<f64>>,
    scalar: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let scalar = wsnav_core::session::Scalar::from_name(scalar)
        .ok_or_else(|| BindingError::input(format!("scalar must be \"f64\" or \"f32\", not {scalar:?}")))?;
    let sweep = match (sweep_s, &report) {
        (None, _) => None,
        (Some(_), None) => {
            return Err(BindingError::input(
                "sweep_s= puts the outage sweep on the report's page: give report= too (or call wsnav.sweep)",
            )
            .into());
        }
        (Some(lengths_s), Some(_)) => {
            let s = wsnav_run::sweep::SweepSpec {
                lengths_s,
                jobs: std::thread::available_parallelism().map_or(2, std::num::NonZero::get),
                ..wsnav_run::sweep::SweepSpec::default()
            };
            s.validate()
                .map_err(|e| BindingError::input(e.to_string().replace("sweep: --outage", "sweep_s=")))?;
            Some(s)
        }
    };
    let mut spec = input_spec(
        streams.is_some(),
        (log, can, nmea),
        filter,
        (config, config_origin, config_path),
        truth,
        time_offset_s,
        name,
    )?;
    if let Some(hz) = output_rate_hz {
        spec.set_output_rate_hz(hz).map_err(|e| BindingError::input(format!("output_rate_hz: {e}")))?;
    }
    spec.outage =
        gnss_outage_s.map(|(a, b)| OutageSpec::new(a, b)).transpose().map_err(BindingError::from)?;
    spec.warm_start = match (calibration_json, calibration_path) {
        (Some(text), _) => {
            let c = wsnav_io::calibration::from_json(text).map_err(|e| {
                BindingError::new(crate::error::Kind::Calibration, format!("calibration: {e}"))
            })?;
            WarmStart::Given {
                calibrations: FilterKind::ALL.map(|k| (k, c)).to_vec(),
                from: "calibration".into(),
            }
        }
        (None, Some(p)) => {
            let c =
                wsnav_io::calibration::read(&p).map_err(|e| BindingError::from(e).context("calibration"))?;
            WarmStart::Given {
                calibrations: FilterKind::ALL.map(|k| (k, c)).to_vec(),
                from: format!("calibration {}", p.display()),
            }
        }
        (None, None) => WarmStart::None,
    };
    spec.smooth = smooth;
    spec.scalar = scalar;
    spec.tyre_events = tyre_events;
    spec.outputs.csv = csv;
    spec.outputs.events = events_path;
    spec.prefetch = prefetch;
    if let Some(p) = parquet {
        // Written by Python (pyarrow) after the run; checked against the inputs here.
        spec.outputs.others.push(("parquet".to_owned(), p));
    }
    if let Some(dir) = &report {
        spec.collect_series = true;
        for file in wsnav_report::plot::REPORT_FILES {
            spec.outputs.others.push(("report".to_owned(), dir.join(file)));
        }
        if sweep.is_some() {
            for file in wsnav_report::sweep::SECTION_FILES {
                spec.outputs.others.push(("report".to_owned(), dir.join(file)));
            }
        }
    }
    let held = streams.map(Held::from_dict).transpose()?;
    let spec = &spec;
    let sweep = sweep.as_ref();
    // The sweep after the run, over the same input (not when the run estimated nothing).
    let wanted = |run: &wsnav_run::RunReport| {
        sweep.filter(|_| run.nothing_estimated().is_none() && run.output_errors.is_empty())
    };
    let out = if let Some(held) = &held {
        let s = held.streams()?;
        py.detach(move || -> Result<_> {
            let mut columns = ColumnsSink::default();
            let opened = Opened { source: Box::new(s.source(name)?), alignment: None, end_ns };
            let report = wsnav_run::run_source(spec, opened, &mut [&mut columns], &mut NoProgress)?;
            let swept = match wanted(&report) {
                Some(sw) => {
                    let opened = Opened { source: Box::new(s.source(name)?), alignment: None, end_ns };
                    Some(wsnav_run::sweep::sweep_opened(spec, opened, sw)?)
                }
                None => None,
            };
            Ok((report, columns, swept))
        })?
    } else {
        py.detach(move || -> Result<_> {
            let mut columns = ColumnsSink::default();
            let report = wsnav_run::run(spec, &mut [&mut columns], &mut NoProgress)?;
            let swept = wanted(&report).map(|sw| wsnav_run::sweep::sweep(spec, sw)).transpose()?;
            Ok((report, columns, swept))
        })?
    };
    drop(held);
    let (run, columns, swept) = out;
    if let Some(e) = run.output_errors.first() {
        return Err(BindingError::from(clone_io(e)).into());
    }
    if let Some(dir) = &report {
        let title = match &spec.input {
            Input::Log(p) => wsnav_report::report::title_of(p),
            _ => run.input.clone(),
        };
        let mut page = wsnav_report::report::Report::from_run(&run, spec, &title);
        if let Some(s) = &swept {
            page.sections.push(wsnav_report::sweep::section(s));
        }
        py.detach(|| -> std::result::Result<(), wsnav_run::output::OutputError> {
            wsnav_report::plot::write_report(&page, dir)?;
            if let Some(s) = &swept {
                wsnav_report::sweep::write_files(s, dir)?;
            }
            Ok(())
        })
        .map_err(BindingError::from)?;
    }
    let d = report_dict(py, &run, columns)?;
    if let Some(s) = &swept {
        d.set_item("sweep_json", s.to_json_text())?;
        d.set_item("sweep_table", s.table())?;
    }
    Ok(d)
}

/// The part of a spec every binding builds the same way: the input (a drive's streams, a log, or
/// candump/NMEA files), the filters, the configuration with its one precedence rule, the truth
/// and the time offset.
#[allow(clippy::too_many_arguments)]
pub(crate) fn input_spec(
    has_streams: bool,
    (log, can, nmea): (Option<PathBuf>, Option<PathBuf>, Option<PathBuf>),
    filter: Option<&str>,
    (config, config_origin, config_path): (Option<&Bound<'_, PyDict>>, &str, Option<PathBuf>),
    truth: Option<&Bound<'_, PyDict>>,
    time_offset_s: Option<&Bound<'_, PyAny>>,
    name: &str,
) -> PyResult<RunSpec> {
    let input = match (has_streams, log, can, nmea) {
        (true, None, None, None) => Input::Memory { name: name.to_owned() },
        (false, Some(l), None, None) => Input::Log(l),
        (false, None, can, nmea) if can.is_some() || nmea.is_some() => Input::TextLogs { can, nmea },
        _ => return Err(BindingError::input("give one input: a drive, a log, or can/nmea files").into()),
    };
    let explicit = explicit_config(config, config_origin, config_path)?;
    let (run_config, note) = resolve_config(input.log(), explicit.as_ref()).map_err(BindingError::from)?;
    let mut spec = RunSpec::new(input, run_config);
    spec.config_source = note;
    spec.filters = match filter {
        Some(f) => FilterChoice::parse(f)
            .map_err(|_| filter_kind(f).err().unwrap_or_else(|| BindingError::input(f)))?,
        None => FilterChoice::Default,
    };
    spec.truth = truth.map(truth_rows).transpose()?.map(TruthInput::Rows);
    spec.time_offset = match time_offset_s {
        None => None,
        Some(v) if v.is_none() => None,
        Some(v) => Some(
            match v.extract::<String>() {
                Ok(text) => wsnav_run::spec::parse_time_offset(&text),
                Err(_) => wsnav_run::spec::time_offset_s(
                    v.extract::<f64>()
                        .map_err(|_| BindingError::input("time_offset_s must be seconds or \"auto\""))?,
                ),
            }
            .map_err(|e| BindingError::input(e.to_string()))?,
        ),
    };
    Ok(spec)
}

/// A wsnav-io error again (it is not `Clone`: its OS error is not): the same kind and text.
fn clone_io(e: &wsnav_io::Error) -> wsnav_io::Error {
    match e {
        wsnav_io::Error::Io { file, action, source } => wsnav_io::Error::Io {
            file: file.clone(),
            action,
            source: std::io::Error::new(source.kind(), source.to_string()),
        },
        other => wsnav_io::Error::Write { file: PathBuf::new(), topic: None, what: other.to_string() },
    }
}

/// The same drive through `wsnav_sim::study::run_study` alone (simulated in Rust, scored
/// against truth, the core's own loop): the reference for the 1e-9 test and the benchmark.
/// `loop_s` is the time of `run_study` only.
#[pyfunction]
#[pyo3(signature = (scenario="garage", seed=0, duration_s=None, filter="wheelspeed", gnss_outage_s=None, output_rate_hz=10.0))]
pub fn _study_reference<'py>(
    py: Python<'py>,
    scenario: &str,
    seed: u64,
    duration_s: Option<f64>,
    filter: &str,
    gnss_outage_s: Option<(f64, f64)>,
    output_rate_hz: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = filter_kind(filter)?;
    let sim =
        wsnav_run::simulate::SimOptions { scenario: scenario.into(), seed, duration_s, ..Default::default() }
            .config()
            .map_err(BindingError::from)?;
    if !(output_rate_hz.is_finite() && output_rate_hz > 0.0) {
        return Err(BindingError::input("output_rate_hz must be positive").into());
    }
    let period_ns = (1e9 / output_rate_hz) as i64;
    let (summary, columns, elapsed_s) = py.detach(move || -> Result<_> {
        let drive = wsnav_sim::simulate(sim).map_err(BindingError::from)?;
        let config = filter_config_for(&drive.config, Tuning::default());
        let outage = match gnss_outage_s {
            Some((a, b)) => Some(
                study::outage_for(&drive, a, b)
                    .map_err(|e| BindingError::from(e).context("gnss_outage_s"))?,
            ),
            None => None,
        };
        let start = Instant::now();
        let mut results = study::run_study(&drive, &[kind], &config, outage, period_ns)?;
        let elapsed_s = start.elapsed().as_secs_f64();
        let r = results.pop().ok_or_else(|| BindingError::input("no result"))?;
        let origin =
            config.origin.unwrap_or(Geodetic { lat_deg: f64::NAN, lon_deg: f64::NAN, alt_m: f64::NAN });
        let frame = config.origin.map(EnuFrame::new);
        let mut columns = Columns::default();
        for (e, state) in r.estimates.iter().zip(&r.states) {
            let position = frame.map_or(origin, |f| f.geodetic_from_east_north(e.east_m, e.north_m));
            columns.push(&Output { estimate: *e, position, origin, nis: None, state: *state });
        }
        let c = FilterColumns {
            kind,
            columns,
            forward: None,
            origin: config.origin,
            errors: r.errors,
            events: Vec::new(),
        };
        Ok((r.summary, c, elapsed_s))
    })?;
    let stats = summary_stats(py, &summary)?;
    let d = filter_dict(py, &summary, stats, columns, None, None)?;
    d.set_item("loop_s", elapsed_s)?;
    Ok(d)
}

fn slice<'a>(a: &'a numpy::PyReadonlyArray1<'_, f64>, key: &str) -> Result<&'a [f64]> {
    a.as_slice().map_err(|e| BindingError::input(format!("{key}: {e}")))
}

/// The outage table from explicit estimate and reference series, through the core's
/// `OutageTracker`: estimates up to each reference stamp are pushed before it.
#[pyfunction]
#[pyo3(signature = (stamp_ns, east_m, north_m, yaw_rad, speed_mps, reference_stamp_ns, reference_east_m, reference_north_m, reference_yaw_rad, outage_start_ns, outage_end_ns))]
#[allow(clippy::too_many_arguments)]
pub fn _outage_metrics<'py>(
    py: Python<'py>,
    stamp_ns: numpy::PyReadonlyArray1<'py, i64>,
    east_m: numpy::PyReadonlyArray1<'py, f64>,
    north_m: numpy::PyReadonlyArray1<'py, f64>,
    yaw_rad: numpy::PyReadonlyArray1<'py, f64>,
    speed_mps: numpy::PyReadonlyArray1<'py, f64>,
    reference_stamp_ns: numpy::PyReadonlyArray1<'py, i64>,
    reference_east_m: numpy::PyReadonlyArray1<'py, f64>,
    reference_north_m: numpy::PyReadonlyArray1<'py, f64>,
    reference_yaw_rad: numpy::PyReadonlyArray1<'py, f64>,
    outage_start_ns: i64,
    outage_end_ns: i64,
) -> PyResult<Bound<'py, PyDict>> {
    if outage_end_ns <= outage_start_ns {
        return Err(BindingError::input("outage_s: end must come after start").into());
    }
    let t = stamp_ns.as_slice().map_err(|e| BindingError::input(format!("stamp_ns: {e}")))?;
    let (e, n, y, v) = (
        slice(&east_m, "east_m")?,
        slice(&north_m, "north_m")?,
        slice(&yaw_rad, "yaw_rad")?,
        slice(&speed_mps, "speed_mps")?,
    );
    let rt =
        reference_stamp_ns.as_slice().map_err(|e| BindingError::input(format!("reference_stamp_ns: {e}")))?;
    let (re, rn, ry) = (
        slice(&reference_east_m, "reference_east_m")?,
        slice(&reference_north_m, "reference_north_m")?,
        slice(&reference_yaw_rad, "reference_yaw_rad")?,
    );
    for (k, len) in [("east_m", e.len()), ("north_m", n.len()), ("yaw_rad", y.len()), ("speed_mps", v.len())]
    {
        if len != t.len() {
            return Err(
                BindingError::input(format!("{k} has {len} values but stamp_ns has {}", t.len())).into()
            );
        }
    }
    for (k, len) in
        [("reference_east_m", re.len()), ("reference_north_m", rn.len()), ("reference_yaw_rad", ry.len())]
    {
        if len != rt.len() {
            return Err(BindingError::input(format!(
                "{k} has {len} values but reference_stamp_ns has {}",
                rt.len()
            ))
            .into());
        }
    }
    let mut tracker = OutageTracker::new(GnssOutage { start_ns: outage_start_ns, end_ns: outage_end_ns });
    let mut errors = Vec::new();
    let mut i = 0;
    for j in 0..rt.len() {
        while i < t.len() && t[i] <= rt[j] {
            tracker.push_estimate(Pose { stamp_ns: t[i], east_m: e[i], north_m: n[i], yaw_rad: y[i] }, v[i]);
            i += 1;
        }
        if let Some(err) =
            tracker.push_reference(Pose { stamp_ns: rt[j], east_m: re[j], north_m: rn[j], yaw_rad: ry[j] })
        {
            errors.push(err);
        }
    }
    let d = PyDict::new(py);
    d.set_item("metrics", metrics_dict(py, tracker.metrics())?)?;
    d.set_item("errors", errors_dict(py, &errors)?)?;
    Ok(d)
}
