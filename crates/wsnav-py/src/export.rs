//! Export of run results in the CLI's formats, through the engine's writers (the CLI's own
//! code, `wsnav_run::sink::columns::write_csv`), so that a CSV written from Python is the one
//! `wsnav-cli run --csv` writes, byte for byte, staged and renamed into place as every output.

use std::path::PathBuf;

use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use wsnav_core::geo::Geodetic;
use wsnav_run::sink::columns::{Columns, FilterColumns};

use crate::error::{BindingError, Result};
use crate::run::filter_kind;

fn floats(d: &Bound<'_, PyDict>, key: &str, n: usize) -> Result<Vec<f64>> {
    match d.get_item(key).map_err(|e| BindingError::input(e.to_string()))? {
        Some(v) if !v.is_none() => {
            let a: PyReadonlyArray1<'_, f64> =
                v.extract().map_err(|_| BindingError::input(format!("{key} must be a float64 array")))?;
            let s = a.as_slice().map_err(|e| BindingError::input(format!("{key}: {e}")))?;
            if s.len() != n {
                return Err(BindingError::input(format!(
                    "{key} has {} values but stamp_ns has {n}",
                    s.len()
                )));
            }
            Ok(s.to_vec())
        }
        _ => Ok(vec![f64::NAN; n]),
    }
}

fn matrix(d: &Bound<'_, PyDict>, key: &str, n: usize, k: usize) -> Result<Vec<f64>> {
    match d.get_item(key).map_err(|e| BindingError::input(e.to_string()))? {
        Some(v) if !v.is_none() => {
            let a: PyReadonlyArray2<'_, f64> =
                v.extract().map_err(|_| BindingError::input(format!("{key} must be a 2-D float64 array")))?;
            if a.shape() != [n, k] {
                return Err(BindingError::input(format!("{key} must be {n} x {k}, not {:?}", a.shape())));
            }
            Ok(a.as_array().iter().copied().collect())
        }
        _ => Ok(vec![f64::NAN; n * k]),
    }
}

/// A result's columns (the keys of `wsnav.Result`) as the engine's.
fn columns_of(d: &Bound<'_, PyDict>, states: usize) -> Result<Columns> {
    let stamps: PyReadonlyArray1<'_, i64> = d
        .get_item("stamp_ns")
        .ok()
        .flatten()
        .ok_or_else(|| BindingError::input("no stamp_ns"))?
        .extract()
        .map_err(|_| BindingError::input("stamp_ns must be an int64 array"))?;
    let stamp_ns = stamps.as_slice().map_err(|e| BindingError::input(format!("stamp_ns: {e}")))?.to_vec();
    let n = stamp_ns.len();
    let used: PyReadonlyArray1<'_, bool> = d
        .get_item("gnss_used")
        .ok()
        .flatten()
        .ok_or_else(|| BindingError::input("no gnss_used"))?
        .extract()
        .map_err(|_| BindingError::input("gnss_used must be a bool array"))?;
    let gnss_used = used.as_slice().map_err(|e| BindingError::input(format!("gnss_used: {e}")))?.to_vec();
    if gnss_used.len() != n {
        return Err(BindingError::input("gnss_used and stamp_ns differ in length"));
    }
    let sigmas = matrix(d, "sigma_east_north_m", n, 2)?;
    Ok(Columns {
        stamp_ns,
        lat_deg: floats(d, "lat_deg", n)?,
        lon_deg: floats(d, "lon_deg", n)?,
        alt_m: floats(d, "alt_m", n)?,
        east_m: floats(d, "east_m", n)?,
        north_m: floats(d, "north_m", n)?,
        yaw_rad: floats(d, "yaw_rad", n)?,
        speed_mps: floats(d, "speed_mps", n)?,
        yaw_rate_radps: floats(d, "yaw_rate_radps", n)?,
        radius_left_m: floats(d, "radius_left_m", n)?,
        radius_right_m: floats(d, "radius_right_m", n)?,
        gyro_scale: floats(d, "gyro_scale", n)?,
        gyro_bias_radps: floats(d, "gyro_bias_radps", n)?,
        gnss_used,
        sigma_east_north_m: sigmas.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
        sigma_yaw_rad: floats(d, "sigma_yaw_rad", n)?,
        nis: floats(d, "nis", n)?,
        state: matrix(d, "state", n, states)?,
        covariance_diagonal: matrix(d, "covariance_diagonal", n, states)?,
    })
}

/// The filters' columns as the engine's, from the dicts of `wsnav.Result`s.
fn filter_columns(filters: &Bound<'_, PyList>) -> PyResult<Vec<FilterColumns>> {
    let mut out = Vec::new();
    for item in filters.iter() {
        let d = item.cast::<PyDict>().map_err(|_| BindingError::input("each filter must be a dict"))?;
        let name: String = d
            .get_item("filter")?
            .ok_or_else(|| BindingError::input("no filter name"))?
            .extract()
            .map_err(|_| BindingError::input("filter must be a name"))?;
        let kind = filter_kind(&name)?;
        let states = kind.state_names().len();
        let origin: Option<(f64, f64, f64)> =
            d.get_item("output_origin")?.map(|o| o.extract()).transpose()?.flatten();
        let forward = match d.get_item("forward")? {
            Some(f) if !f.is_none() => {
                let f =
                    f.cast::<PyDict>().map_err(|_| BindingError::input("forward must be a dict"))?.clone();
                Some(columns_of(&f, states)?)
            }
            _ => None,
        };
        out.push(FilterColumns {
            kind,
            columns: columns_of(d, states)?,
            forward,
            origin: origin.map(|(lat_deg, lon_deg, alt_m)| Geodetic { lat_deg, lon_deg, alt_m }),
            errors: Vec::new(),
            events: Vec::new(),
        });
    }
    Ok(out)
}

/// Write results' estimates as the CLI's `--csv`: `filters` are dicts of each filter's columns
/// (a `wsnav.Result`'s), with `filter`, `output_origin` and `forward` (a smoothed run's forward
/// columns, or None); with several, the rows in the CLI's order and a `filter` column.
#[pyfunction]
pub fn _write_csv(py: Python<'_>, path: PathBuf, filters: &Bound<'_, PyList>) -> PyResult<()> {
    let out = filter_columns(filters)?;
    py.detach(move || -> Result<()> {
        let refs: Vec<&FilterColumns> = out.iter().collect();
        wsnav_run::sink::columns::write_csv(&path, &refs)?;
        Ok(())
    })?;
    Ok(())
}

/// The estimates as the CSV's typed columns (what `run --parquet` writes): a list of `(name,
/// type, array)`, the type one of `"stamp"` (int64 ns), `"time"` (the same stamps, a UTC time),
/// `"float"` (NaN empty), `"bool"` (a float array: 1, 0, NaN empty) and `"text"` (a list of str).
#[pyfunction]
pub fn _estimate_table<'py>(py: Python<'py>, filters: &Bound<'py, PyList>) -> PyResult<Bound<'py, PyList>> {
    use numpy::PyArray1;
    use wsnav_io::csv::{CellType, ColumnData};
    let out = filter_columns(filters)?;
    let refs: Vec<&FilterColumns> = out.iter().collect();
    let table = wsnav_run::sink::columns::estimate_table(&refs).map_err(BindingError::from)?;
    let list = PyList::empty(py);
    for (name, ty, data) in table.columns {
        let ty_name = match ty {
            CellType::Stamp => "stamp",
            CellType::Time => "time",
            CellType::Float => "float",
            CellType::Bool => "bool",
            CellType::Text => "text",
        };
        let values: Bound<'py, PyAny> = match data {
            ColumnData::Stamps(v) => PyArray1::from_vec(py, v).into_any(),
            ColumnData::Floats(v) => PyArray1::from_vec(py, v).into_any(),
            ColumnData::Flags(v) => {
                PyArray1::from_iter(py, v.iter().map(|b| b.map_or(f64::NAN, f64::from))).into_any()
            }
            ColumnData::Texts(v) => PyList::new(py, v)?.into_any(),
        };
        list.append((name, ty_name, values))?;
    }
    Ok(list)
}
