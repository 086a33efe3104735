//! Export of run results in the CLI's formats, through `wsnav-io`'s writers (the CLI's own code),
//! so that a CSV written from Python is the one `wsnav-cli run --csv` writes, byte for byte.

use std::path::PathBuf;

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use wsnav_core::Estimate;
use wsnav_core::geo::Geodetic;
use wsnav_io::csv::EstimateCsv;

use crate::error::{BindingError, Result};
use crate::run::filter_kind;

fn slice<'a, T: numpy::Element>(a: &'a PyReadonlyArray1<'_, T>, key: &str) -> Result<&'a [T]> {
    a.as_slice().map_err(|e| BindingError::input(format!("{key}: {e}")))
}

/// Write a result's estimates as the CLI's `--csv` (one filter: no `filter` column). The
/// arrays are the result's columns; `origin` the ENU origin of its east/north (the origin line).
#[pyfunction]
#[pyo3(signature = (path, filter, stamp_ns, position, motion, gnss_used, covariance_diagonal, origin))]
#[allow(clippy::too_many_arguments)]
pub fn _write_csv(
    py: Python<'_>,
    path: PathBuf,
    filter: &str,
    stamp_ns: PyReadonlyArray1<'_, i64>,
    position: PyReadonlyArray2<'_, f64>,
    motion: PyReadonlyArray2<'_, f64>,
    gnss_used: PyReadonlyArray1<'_, bool>,
    covariance_diagonal: PyReadonlyArray2<'_, f64>,
    origin: Option<(f64, f64, f64)>,
) -> PyResult<()> {
    let kind = filter_kind(filter)?;
    let stamps = slice(&stamp_ns, "stamp_ns")?;
    let used = slice(&gnss_used, "gnss_used")?;
    let n = stamps.len();
    let position = position.as_array();
    let motion = motion.as_array();
    let cov = covariance_diagonal.as_array();
    let names = kind.state_names();
    if position.shape() != [n, 2]
        || motion.shape() != [n, 9]
        || used.len() != n
        || cov.shape() != [n, names.len()]
    {
        return Err(BindingError::input(format!(
            "the columns must have {n} rows (position n x 2, motion n x 9, covariance n x {})",
            names.len()
        ))
        .into());
    }
    let origin = origin.map(|(lat_deg, lon_deg, alt_m)| Geodetic { lat_deg, lon_deg, alt_m });
    let rows: Vec<(Estimate, Geodetic, Vec<f64>)> = (0..n)
        .map(|i| {
            let m = |j: usize| motion[[i, j]];
            let opt = |v: f64| (!v.is_nan()).then_some(v);
            let estimate = Estimate {
                stamp_ns: stamps[i],
                east_m: m(0),
                north_m: m(1),
                yaw_rad: m(2),
                speed_mps: m(3),
                yaw_rate_radps: m(4),
                radius_left_m: m(5),
                radius_right_m: m(6),
                gyro_scale: opt(m(7)),
                gyro_bias_radps: opt(m(8)),
                gnss_used: used[i],
                sigma_east_north_m: [f64::NAN; 2],
                sigma_yaw_rad: f64::NAN,
                state_names: names,
            };
            let p = Geodetic { lat_deg: position[[i, 0]], lon_deg: position[[i, 1]], alt_m: 0.0 };
            (estimate, p, cov.row(i).to_vec())
        })
        .collect();
    py.detach(move || -> Result<()> {
        let mut csv = EstimateCsv::create(&path, &[kind], false)?;
        if !rows.is_empty() {
            let origin = origin.ok_or_else(|| BindingError::input("estimates without an origin"))?;
            for (e, p, c) in &rows {
                let output = wsnav_core::session::Output {
                    estimate: *e,
                    position: *p,
                    origin,
                    nis: None,
                    state: wsnav_core::session::StateSnapshot::from_slices(c, c),
                };
                csv.write(kind, &output, None)?;
            }
        }
        csv.finish()?;
        Ok(())
    })?;
    Ok(())
}
