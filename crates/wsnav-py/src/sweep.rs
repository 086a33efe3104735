//! `wsnav.sweep`: the engine's outage sweep ([`wsnav_run::sweep`]) over a drive or a log, with
//! the GIL released; the report back as the CLI's JSON (a dict) and its table.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use wsnav_run::Opened;
use wsnav_run::sweep::SweepSpec;

use crate::drive::Held;
use crate::error::Result;
use crate::run::input_spec;

/// Sweep software outages across a drive or a log; see `wsnav.sweep`. Returns
/// `{"json": <the CLI's --json>, "table": <the CLI's stdout>}`.
#[pyfunction]
#[pyo3(signature = (*, streams=None, log=None, can=None, nmea=None, filter=None, config=None, config_origin="config", config_path=None, truth=None, time_offset_s=None, lengths_s=None, step_s=20.0, warmup_s=30.0, jobs=None, name="drive"))]
#[allow(clippy::too_many_arguments)]
pub fn _sweep<'py>(
    py: Python<'py>,
    streams: Option<&Bound<'py, PyDict>>,
    log: Option<PathBuf>,
    can: Option<PathBuf>,
    nmea: Option<PathBuf>,
    filter: Option<&str>,
    config: Option<&Bound<'py, PyDict>>,
    config_origin: &str,
    config_path: Option<PathBuf>,
    truth: Option<&Bound<'py, PyDict>>,
    time_offset_s: Option<&Bound<'py, PyAny>>,
    lengths_s: Option<Vec<f64>>,
    step_s: f64,
    warmup_s: f64,
    jobs: Option<usize>,
    name: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let spec = input_spec(
        streams.is_some(),
        (log, can, nmea),
        filter.or(Some("fused,both")),
        (config, config_origin, config_path),
        truth,
        time_offset_s,
        name,
    )?;
    let sweep = SweepSpec {
        lengths_s: lengths_s.unwrap_or_else(|| SweepSpec::default().lengths_s),
        step_s,
        warmup_s,
        jobs: jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, std::num::NonZero::get)),
    };
    let held = streams.map(Held::from_dict).transpose()?;
    let spec = &spec;
    let report = match &held {
        Some(held) => {
            let s = held.streams()?;
            py.detach(move || -> Result<_> {
                let opened = Opened { source: Box::new(s.source(name)?), alignment: None, end_ns: None };
                Ok(wsnav_run::sweep::sweep_opened(spec, opened, &sweep)?)
            })?
        }
        None => py.detach(move || -> Result<_> { Ok(wsnav_run::sweep::sweep(spec, &sweep)?) })?,
    };
    drop(held);
    let d = PyDict::new(py);
    d.set_item("json", report.to_json_text())?;
    d.set_item("table", report.table())?;
    Ok(d)
}
