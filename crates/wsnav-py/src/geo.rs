//! Geodesy for Python: WGS-84, ECEF and ENU through `wsnav_core::geo` (the core's formulas).

use nalgebra::Vector3;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyList;
use wsnav_core::geo::{self, EnuFrame, Geodetic};

use crate::error::{BindingError, Result};

fn slice<'a>(a: &'a numpy::PyReadonlyArray1<'_, f64>, key: &str) -> Result<&'a [f64]> {
    a.as_slice().map_err(|e| BindingError::input(format!("{key}: {e}")))
}

/// WGS-84 geodetic coordinates of ECEF positions (m), through `wsnav_core::geo`.
#[pyfunction]
pub fn _geodetic_from_ecef<'py>(
    py: Python<'py>,
    x_m: numpy::PyReadonlyArray1<'py, f64>,
    y_m: numpy::PyReadonlyArray1<'py, f64>,
    z_m: numpy::PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyList>> {
    let (x, y, z) = (slice(&x_m, "x_m")?, slice(&y_m, "y_m")?, slice(&z_m, "z_m")?);
    if x.len() != y.len() || x.len() != z.len() {
        return Err(BindingError::input("x_m, y_m and z_m must have the same length").into());
    }
    let g: Vec<Geodetic> =
        (0..x.len()).map(|i| geo::geodetic_from_ecef(&Vector3::new(x[i], y[i], z[i]))).collect();
    let lat = PyArray1::from_iter(py, g.iter().map(|p| p.lat_deg));
    let lon = PyArray1::from_iter(py, g.iter().map(|p| p.lon_deg));
    let alt = PyArray1::from_iter(py, g.iter().map(|p| p.alt_m));
    PyList::new(py, [lat.into_any(), lon.into_any(), alt.into_any()])
}

/// The tangent frame at an origin given in degrees and metres, which must be a valid point.
fn frame_at(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Result<EnuFrame> {
    let origin = Geodetic { lat_deg, lon_deg, alt_m };
    if !origin.is_valid() {
        return Err(BindingError::input("origin is not a valid geodetic point"));
    }
    Ok(EnuFrame::new(origin))
}

/// Three coordinate arrays as slices of one length.
fn same_len3<'a>(
    arrays: [(&'a numpy::PyReadonlyArray1<'_, f64>, &str); 3],
) -> Result<(&'a [f64], &'a [f64], &'a [f64])> {
    let [(a, an), (b, bn), (c, cn)] = arrays;
    let (a, b, c) = (slice(a, an)?, slice(b, bn)?, slice(c, cn)?);
    if a.len() != b.len() || a.len() != c.len() {
        return Err(BindingError::input("the three coordinate arrays must have the same length"));
    }
    Ok((a, b, c))
}

/// ENU coordinates (m) of geodetic points in the tangent frame at an origin; with
/// `vectors=True` the inputs are ECEF vectors (e.g. velocities) rotated into ENU instead.
#[pyfunction]
#[pyo3(signature = (a, b, c, origin_lat_deg, origin_lon_deg, origin_alt_m, vectors=false))]
#[allow(clippy::too_many_arguments)]
pub fn _enu<'py>(
    py: Python<'py>,
    a: numpy::PyReadonlyArray1<'py, f64>,
    b: numpy::PyReadonlyArray1<'py, f64>,
    c: numpy::PyReadonlyArray1<'py, f64>,
    origin_lat_deg: f64,
    origin_lon_deg: f64,
    origin_alt_m: f64,
    vectors: bool,
) -> PyResult<Bound<'py, PyList>> {
    let frame = frame_at(origin_lat_deg, origin_lon_deg, origin_alt_m)?;
    let (a, b, c) = same_len3([(&a, "a"), (&b, "b"), (&c, "c")])?;
    let enu: Vec<Vector3<f64>> = (0..a.len())
        .map(|i| {
            if vectors {
                frame.enu_from_ecef_vector(&Vector3::new(a[i], b[i], c[i]))
            } else {
                frame.enu_from_geodetic(&Geodetic { lat_deg: a[i], lon_deg: b[i], alt_m: c[i] })
            }
        })
        .collect();
    let e = PyArray1::from_iter(py, enu.iter().map(|v| v.x));
    let n = PyArray1::from_iter(py, enu.iter().map(|v| v.y));
    let u = PyArray1::from_iter(py, enu.iter().map(|v| v.z));
    PyList::new(py, [e.into_any(), n.into_any(), u.into_any()])
}

/// Geodetic points (lat, lon, alt) of ENU coordinates in the tangent frame at an origin, by
/// the core's geodesy.
#[pyfunction]
pub fn _geodetic_from_enu<'py>(
    py: Python<'py>,
    east_m: numpy::PyReadonlyArray1<'py, f64>,
    north_m: numpy::PyReadonlyArray1<'py, f64>,
    up_m: numpy::PyReadonlyArray1<'py, f64>,
    origin_lat_deg: f64,
    origin_lon_deg: f64,
    origin_alt_m: f64,
) -> PyResult<Bound<'py, PyList>> {
    let frame = frame_at(origin_lat_deg, origin_lon_deg, origin_alt_m)?;
    let (e, n, u) = same_len3([(&east_m, "east_m"), (&north_m, "north_m"), (&up_m, "up_m")])?;
    let g: Vec<Geodetic> =
        (0..e.len()).map(|i| frame.geodetic_from_enu(&Vector3::new(e[i], n[i], u[i]))).collect();
    let lat = PyArray1::from_iter(py, g.iter().map(|p| p.lat_deg));
    let lon = PyArray1::from_iter(py, g.iter().map(|p| p.lon_deg));
    let alt = PyArray1::from_iter(py, g.iter().map(|p| p.alt_m));
    PyList::new(py, [lat.into_any(), lon.into_any(), alt.into_any()])
}
