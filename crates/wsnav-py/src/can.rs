//! CAN and NMEA logs for Python: `wsnav.read_can` (a candump log through the config's `[can]`
//! DBC mapping, an NMEA file beside it, put on one clock by `wsnav_io::recording`). MCAP logs
//! with `can_msgs/msg/Frame` need nothing here: `wsnav.read_mcap` decodes them through the same
//! config.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use wsnav_io::recording::TimeOffset;
use wsnav_io::text_logs::open_text_logs;

use crate::config::run_config;
use crate::drive::streams_into_dict;
use crate::error::{BindingError, Result};

/// Read a candump log and/or an NMEA file; see `wsnav.read_can`.
///
/// `config_path` (a TOML file, relative DBC paths taken from its folder) wins over `config` (a
/// dict). `time_offset_s`: `None` estimates the offset of a candump + NMEA pair.
#[pyfunction]
#[pyo3(signature = (can, nmea, config, config_origin, config_path, time_offset_s))]
pub fn _read_can<'py>(
    py: Python<'py>,
    can: Option<PathBuf>,
    nmea: Option<PathBuf>,
    config: Option<&Bound<'py, PyDict>>,
    config_origin: &str,
    config_path: Option<PathBuf>,
    time_offset_s: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let run = match &config_path {
        Some(p) => wsnav_io::config::load(p).map_err(BindingError::from)?,
        None => run_config(config, config_origin)?,
    };
    if can.is_none() && nmea.is_none() {
        return Err(BindingError::input("read_can needs a candump log or an NMEA file").into());
    }
    if can.is_some() && run.topics.can.is_none() {
        return Err(BindingError::config(
            "a candump log needs a [can] table in the config (dbc, rear_left, rear_right)",
        )
        .into());
    }
    let offset = match time_offset_s {
        None => TimeOffset::Auto,
        Some(s) if s.is_finite() => TimeOffset::Fixed((s * 1e9).round() as i64),
        Some(s) => return Err(BindingError::config(format!("time_offset_s must be finite, not {s}")).into()),
    };
    let (streams, skipped, alignment, end_ns) = py.detach(move || -> Result<_> {
        let (source, alignment) = open_text_logs(
            can.as_deref(),
            nmea.as_deref(),
            &run.topics,
            offset,
            run.filter.vehicle.wheel_radius_m,
            run.filter.tuning.gnss_position_sigma_m,
        )?;
        let read = wsnav_run::memory::read_into(Box::new(source));
        if let Some(e) = read.error {
            return Err(e.into());
        }
        Ok((read.streams, read.skipped, alignment, read.end_ns))
    })?;
    let out = PyDict::new(py);
    streams_into_dict(streams, &out)?;
    out.set_item("skipped", skipped)?;
    out.set_item("error", py.None())?;
    out.set_item("log_end_ns", end_ns)?;
    if let Some(a) = alignment {
        let clock = PyDict::new(py);
        clock.set_item("time_offset_ns", a.offset_ns)?;
        clock.set_item("given", a.given)?;
        if let Some(e) = a.estimate {
            clock.set_item("estimate_ns", e.offset_ns)?;
            clock.set_item("sigma_s", e.sigma_s)?;
            clock.set_item("correlation", e.correlation)?;
            clock.set_item("runner_up", e.runner_up)?;
            clock.set_item("residual_mps", e.residual_mps)?;
            clock.set_item("scale", e.scale)?;
            clock.set_item("samples", e.samples)?;
        }
        out.set_item("clock", clock)?;
    }
    Ok(out)
}
