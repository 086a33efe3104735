//! Fleets for Python (`wsnav.dask`): the logs of a fleet and their folders and duplicates, one
//! log run to its summary rows, with the engine's rules ([`wsnav_run::fleet`]), so that Dask's
//! summary is the CLI's `OUT/summary.csv`, row for row and byte for byte (but `wall_s`).

use std::path::PathBuf;
use std::time::Instant;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use wsnav_run::fleet::{LogRun, LogStatus, Summary, Values, vehicle_of};
use wsnav_run::sink::columns::ColumnsSink;
use wsnav_run::spec::{FilterChoice, OutageSpec, resolve_config};
use wsnav_run::{Input, NoProgress, RunSpec};

use crate::config::explicit_config;
use crate::error::BindingError;

/// A log of a fleet: `(path, stem, folder, path of the earlier log with the same content or None)`.
type FleetLog = (String, String, String, Option<String>);

/// The logs of a fleet, directories expanded as the CLI does.
#[pyfunction]
pub fn _fleet_logs(paths: Vec<PathBuf>) -> PyResult<Vec<FleetLog>> {
    let logs = wsnav_run::fleet::collect_logs(&paths).map_err(BindingError::from)?;
    let folders = wsnav_run::fleet::folder_names(&logs);
    let dups = wsnav_run::fleet::duplicates(&logs);
    Ok(logs
        .iter()
        .zip(folders)
        .zip(dups)
        .map(|((p, folder), dup)| {
            (
                p.display().to_string(),
                wsnav_run::fleet::stem_of(p),
                folder,
                dup.map(|i| logs[i].display().to_string()),
            )
        })
        .collect())
}

/// A summary's rows as Python: `{"columns": [...], "rows": [[...], ...], "csv": the CSV lines
/// without the header}`.
fn summary_dict<'py>(py: Python<'py>, s: &Summary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let names: Vec<&str> = s.columns.iter().map(|c| c.name.as_str()).collect();
    d.set_item("columns", names)?;
    let rows = PyList::empty(py);
    for r in 0..s.rows() {
        let row = PyList::empty(py);
        for c in &s.columns {
            match &c.values {
                Values::Text(v) => row.append(v[r].clone())?,
                Values::Int(v) => row.append(v[r])?,
                Values::Float(v) => row.append(v[r])?,
            }
        }
        rows.append(row)?;
    }
    d.set_item("rows", rows)?;
    let csv = String::from_utf8_lossy(&s.csv_bytes()).into_owned();
    d.set_item("csv", csv.split_once('\n').map_or(String::new(), |(_, body)| body.to_owned()))?;
    d.set_item("header", csv.split_once('\n').map_or(csv.clone(), |(h, _)| h.to_owned()))?;
    Ok(d)
}

/// The summary header of a fleet (`with_outage`: with the outage columns).
#[pyfunction]
pub fn _summary_header(with_outage: bool) -> String {
    let s = Summary::new(with_outage);
    let names: Vec<&str> = s.columns.iter().map(|c| c.name.as_str()).collect();
    names.join(",")
}

/// The row of a log counted once (`of` has its content).
#[pyfunction]
pub fn _duplicate_rows<'py>(
    py: Python<'py>,
    path: PathBuf,
    stem: &str,
    folder: &str,
    of: PathBuf,
    with_outage: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let mut s = Summary::new(with_outage);
    let status = LogStatus::Duplicate { of };
    s.push(&LogRun {
        stem,
        folder,
        path: &path,
        vehicle: None,
        warm_start: &[],
        report: None,
        status: &status,
        warnings: 0,
        wall_s: 0.0,
    });
    summary_dict(py, &s)
}

/// Run one log of a fleet as the CLI's fleet does (its config by the one precedence rule, its
/// vehicle from the config or the log's metadata), to its summary rows and, when it ran, the
/// result dict of `wsnav.run`: `(result or None, rows)`. `threads=false`: the reader and the
/// filters one after the other on the caller's thread (one core), `prefetch=false`: the
/// chunks decompressed there too.
#[pyfunction]
#[pyo3(signature = (path, stem, folder, filter=None, config=None, config_origin="config", config_path=None, gnss_outage_s=None, output_rate_hz=None, prefetch=false, threads=false))]
#[allow(clippy::too_many_arguments)]
pub fn _run_log<'py>(
    py: Python<'py>,
    path: PathBuf,
    stem: &str,
    folder: &str,
    filter: Option<&str>,
    config: Option<&Bound<'py, PyDict>>,
    config_origin: &str,
    config_path: Option<PathBuf>,
    gnss_outage_s: Option<(f64, f64)>,
    output_rate_hz: Option<f64>,
    prefetch: bool,
    threads: bool,
) -> PyResult<(Option<Bound<'py, PyDict>>, Bound<'py, PyDict>)> {
    let started = Instant::now();
    let explicit = explicit_config(config, config_origin, config_path)?;
    let with_outage = gnss_outage_s.is_some();
    let filter = filter.map(str::to_owned);
    let (vehicle, outcome) = py.detach(move || {
        let (config, note) = match resolve_config(Some(&path), explicit.as_ref()) {
            Ok(c) => c,
            Err(e) => return (None, Err((path, e.class().exit_code(), e.to_string()))),
        };
        let vehicle = vehicle_of(&path, config.filter.vehicle.id.as_str());
        let run = || -> Result<(RunSpec, wsnav_run::RunReport, ColumnsSink), wsnav_run::RunError> {
            let mut config = config;
            if let Some(v) = &vehicle
                && config.filter.vehicle.id.as_str().is_empty()
            {
                config.filter.vehicle.id = wsnav_core::VehicleId::new(v).map_err(|e| {
                    wsnav_run::RunError::Usage(format!(
                        "{}: vehicle id '{v}' from its metadata: {e}",
                        path.display()
                    ))
                })?;
            }
            let mut spec = RunSpec::new(Input::Log(path.clone()), config);
            spec.config_source = note;
            spec.prefetch = prefetch;
            spec.threads = threads;
            if let Some(hz) = output_rate_hz {
                spec.set_output_rate_hz(hz)?;
            }
            if let Some(f) = &filter {
                spec.filters = FilterChoice::parse(f)?;
            }
            spec.outage = gnss_outage_s.map(|(a, b)| OutageSpec::new(a, b)).transpose()?;
            let mut columns = ColumnsSink::default();
            let report = wsnav_run::run(&spec, &mut [&mut columns], &mut NoProgress)?;
            Ok((spec, report, columns))
        };
        match run() {
            Ok(done) => (vehicle, Ok(done)),
            Err(e) => (vehicle, Err((path, e.class().exit_code(), e.to_string()))),
        }
    });
    let wall_s = started.elapsed().as_secs_f64();
    let mut summary = Summary::new(with_outage);
    match outcome {
        Ok((spec, report, columns)) => {
            let status = match report.end(&spec) {
                Ok(()) => LogStatus::Ok,
                Err((class, error)) => LogStatus::Failed { code: class.exit_code(), error },
            };
            let path = spec.input.log().map(std::path::Path::to_path_buf).unwrap_or_default();
            summary.push(&LogRun {
                stem,
                folder,
                path: &path,
                vehicle: vehicle.as_deref(),
                warm_start: &[],
                report: Some(&report),
                status: &status,
                warnings: report.warnings().len(),
                wall_s,
            });
            let result = crate::run::report_dict(py, &report, columns)?;
            Ok((Some(result), summary_dict(py, &summary)?))
        }
        Err((path, code, error)) => {
            let status = LogStatus::Failed { code, error };
            summary.push(&LogRun {
                stem,
                folder,
                path: &path,
                vehicle: vehicle.as_deref(),
                warm_start: &[],
                report: None,
                status: &status,
                warnings: 0,
                wall_s,
            });
            Ok((None, summary_dict(py, &summary)?))
        }
    }
}
