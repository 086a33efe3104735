//! Ground truth and the run's option rules for Python: the one truth parser
//! (`wsnav_io::truth`), the file beside a log, and the option tables the faces are checked
//! against.

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use wsnav_core::geo::Geodetic;
use wsnav_io::truth::TruthReader;

use crate::error::{BindingError, Result};

/// Read a truth CSV (see `wsnav_io::truth` for the shapes it takes): `{"stamp_ns": ..., column:
/// array, ..., "origin": (lat, lon, alt) or None, "layout": "time 'stamp_ns' (ns), ..."}`.
/// `origin` places east/north columns when the file has no `# origin` line.
#[pyfunction]
#[pyo3(signature = (path, origin=None))]
pub fn _read_truth(
    py: Python<'_>,
    path: PathBuf,
    origin: Option<(f64, f64, f64)>,
) -> PyResult<Bound<'_, PyDict>> {
    type Get = fn(&wsnav_io::truth::TruthRow) -> f64;
    let origin = origin.map(|(lat_deg, lon_deg, alt_m)| Geodetic { lat_deg, lon_deg, alt_m });
    let (layout, file_origin, rows) =
        py.detach(move || -> Result<_> { Ok(TruthReader::open(&path, origin)?.read_all()?) })?;
    let d = PyDict::new(py);
    d.set_item("stamp_ns", PyArray1::from_iter(py, rows.iter().map(|r| r.stamp_ns)))?;
    let columns: [(&str, Get); 11] = [
        ("lat_deg", |r| r.lat_deg),
        ("lon_deg", |r| r.lon_deg),
        ("alt_m", |r| r.alt_m),
        ("east_m", |r| r.east_m),
        ("north_m", |r| r.north_m),
        ("yaw_rad", |r| r.yaw_rad),
        ("speed_mps", |r| r.speed_mps),
        ("yaw_rate_radps", |r| r.yaw_rate_radps),
        ("distance_m", |r| r.distance_m),
        ("radius_left_m", |r| r.radius_left_m),
        ("radius_right_m", |r| r.radius_right_m),
    ];
    for (k, f) in columns {
        let v: Vec<f64> = rows.iter().map(f).collect();
        // A column the file did not have is absent (None), not NaN everywhere.
        let had = match k {
            "lat_deg" | "lon_deg" => true,
            "alt_m" => layout.position.len() > 2,
            "yaw_rad" => layout.yaw.is_some(),
            "east_m" | "north_m" => layout.enu_origin.is_some() || v.iter().any(|x| !x.is_nan()),
            _ => layout.extras.iter().any(|e| e == k),
        };
        d.set_item(k, if had { Some(PyArray1::from_vec(py, v)) } else { None })?;
    }
    let o = file_origin.or(layout.enu_origin);
    d.set_item("origin", o.map(|o| (o.lat_deg, o.lon_deg, o.alt_m)))?;
    d.set_item("layout", layout.to_string())?;
    Ok(d)
}

/// The `<stem>.toml` beside a log that configures it, if there is one.
#[pyfunction]
pub fn _beside(path: PathBuf) -> Option<String> {
    wsnav_run::spec::beside(&path).map(|p| p.display().to_string())
}

/// The run options every face takes: `(spec field, CLI flag, Python keyword, unit, default)`.
#[pyfunction]
pub fn _run_options() -> Vec<(&'static str, &'static str, &'static str, &'static str, &'static str)> {
    wsnav_run::spec::OPTIONS.iter().map(|o| (o.spec, o.cli, o.python, o.unit, o.default)).collect()
}

/// The simulator's options: `(CLI flag, Python keyword, unit)`.
#[pyfunction]
pub fn _simulate_options() -> Vec<(&'static str, &'static str, &'static str)> {
    wsnav_run::simulate::SIM_OPTIONS.to_vec()
}

/// The default filters: `(with a gyro, without one)`.
#[pyfunction]
pub fn _default_filters() -> (Vec<&'static str>, Vec<&'static str>) {
    let d = wsnav_run::spec::DEFAULT_FILTERS;
    (d.with_gyro.iter().map(|k| k.name()).collect(), d.without_gyro.iter().map(|k| k.name()).collect())
}

/// The filters a filter option names (`both`, `all`, a list).
#[pyfunction]
pub fn _filters_of(text: &str) -> PyResult<Vec<&'static str>> {
    match wsnav_run::spec::FilterChoice::parse(text).map_err(BindingError::from)? {
        wsnav_run::spec::FilterChoice::Kinds(k) => Ok(k.iter().map(|k| k.name()).collect()),
        wsnav_run::spec::FilterChoice::Default => Ok(Vec::new()),
    }
}
