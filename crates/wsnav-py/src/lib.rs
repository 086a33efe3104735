//! `wsnav._wsnav`: the Python face of wsnav, over pyo3 and numpy.
//!
//! Conversions and batch loops only (STYLE.md): every number comes from `wsnav-core` through its
//! [`Session`](wsnav_core::session::Session), MCAP logs are decoded by `wsnav-io`'s `McapSource`
//! and configuration is parsed by `wsnav_io::config`, so Python, the CLI and Rust give the same
//! numbers for the same input. The public Python API lives in `python/wsnav/__init__.py`; this
//! module's underscore functions take and return dicts of numpy arrays.
//!
//! Errors: every Rust error becomes a [`error::BindingError`] and, through one `From` impl, a
//! `wsnav.WsnavError` subclass; nothing panics into Python.

// pyo3 extracts function arguments (numpy arrays, paths) by value.
#![allow(clippy::needless_pass_by_value)]

use pyo3::prelude::*;

mod can;
mod config;
mod drive;
mod error;
mod export;
mod fleet;
mod geo;
mod run;
mod streaming;
mod sweep;
mod truth;

/// The extension module.
#[pymodule]
fn _wsnav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    error::register(m)?;
    m.add_function(wrap_pyfunction!(config::_load_config, m)?)?;
    m.add_function(wrap_pyfunction!(config::_check_config, m)?)?;
    m.add_function(wrap_pyfunction!(config::_default_config, m)?)?;
    m.add_function(wrap_pyfunction!(config::_config_keys, m)?)?;
    m.add_function(wrap_pyfunction!(config::_config_markdown, m)?)?;
    m.add_function(wrap_pyfunction!(drive::_info, m)?)?;
    m.add_function(wrap_pyfunction!(export::_write_csv, m)?)?;
    m.add_function(wrap_pyfunction!(geo::_geodetic_from_enu, m)?)?;
    m.add_function(wrap_pyfunction!(drive::_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(drive::_read_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(can::_read_can, m)?)?;
    m.add_function(wrap_pyfunction!(run::_run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(run::_study_reference, m)?)?;
    m.add_function(wrap_pyfunction!(truth::_read_truth, m)?)?;
    m.add_function(wrap_pyfunction!(truth::_beside, m)?)?;
    m.add_function(wrap_pyfunction!(truth::_run_options, m)?)?;
    m.add_function(wrap_pyfunction!(truth::_simulate_options, m)?)?;
    m.add_function(wrap_pyfunction!(truth::_default_filters, m)?)?;
    m.add_function(wrap_pyfunction!(truth::_filters_of, m)?)?;
    m.add_function(wrap_pyfunction!(fleet::_fleet_logs, m)?)?;
    m.add_function(wrap_pyfunction!(fleet::_summary_header, m)?)?;
    m.add_function(wrap_pyfunction!(fleet::_duplicate_rows, m)?)?;
    m.add_function(wrap_pyfunction!(fleet::_run_log, m)?)?;
    m.add_function(wrap_pyfunction!(run::_outage_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(geo::_geodetic_from_ecef, m)?)?;
    m.add_function(wrap_pyfunction!(geo::_enu, m)?)?;
    m.add_class::<streaming::StreamingFilter>()?;
    m.add_class::<streaming::WheelspeedFilter>()?;
    m.add_class::<streaming::FusedFilter>()?;
    m.add_class::<streaming::GyroFilter>()?;
    m.add_class::<streaming::WheelspeedEquivalentFilter>()?;
    m.add_class::<streaming::GyroEquivalentFilter>()?;
    let names: Vec<&str> = wsnav_core::session::FilterKind::ALL.iter().map(|k| k.name()).collect();
    m.add("FILTERS", names)?;
    let gyro: Vec<&str> =
        wsnav_core::session::FilterKind::ALL.iter().filter(|k| k.uses_gyro()).map(|k| k.name()).collect();
    m.add("GYRO_FILTERS", gyro)?;
    let scenarios: Vec<&str> = wsnav_sim::Scenario::ALL.iter().map(wsnav_sim::Scenario::name).collect();
    m.add("SCENARIOS", scenarios)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
