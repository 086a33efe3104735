//! Streaming filters for analysts who write their own loops: one measurement at a time into a
//! core filter (`wsnav_core::session::AnyFilter`), state and covariance out as numpy arrays.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use wsnav_core::filter::{Estimate, Gyro, GyroEquivalent, Model, Outcome, Wheelspeed, WheelspeedEquivalent};
use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssVelocity, WheelSample};
use wsnav_core::session::{AnyFilter, FilterKind};

use crate::config::run_config;
use crate::error::{BindingError, Result};
use crate::run::stats_dict;

/// The Python spelling of an outcome.
pub fn outcome_name(o: Outcome) -> &'static str {
    o.name()
}

/// An estimate as a dict, with latitude and longitude from the filter's frame.
pub fn estimate_dict<'py>(py: Python<'py>, f: &AnyFilter, e: &Estimate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let g = f.geodetic(e);
    d.set_item("stamp_ns", e.stamp_ns)?;
    d.set_item("lat_deg", g.map_or(f64::NAN, |g| g.lat_deg))?;
    d.set_item("lon_deg", g.map_or(f64::NAN, |g| g.lon_deg))?;
    d.set_item("east_m", e.east_m)?;
    d.set_item("north_m", e.north_m)?;
    d.set_item("yaw_rad", e.yaw_rad)?;
    d.set_item("speed_mps", e.speed_mps)?;
    d.set_item("yaw_rate_radps", e.yaw_rate_radps)?;
    d.set_item("radius_left_m", e.radius_left_m)?;
    d.set_item("radius_right_m", e.radius_right_m)?;
    d.set_item("gyro_scale", e.gyro_scale)?;
    d.set_item("gyro_bias_radps", e.gyro_bias_radps)?;
    d.set_item("gnss_used", e.gnss_used)?;
    d.set_item("state_names", e.state_names.to_vec())?;
    let snapshot = f.snapshot();
    d.set_item("state", PyArray1::from_slice(py, snapshot.as_ref().map_or(&[][..], |s| s.state())))?;
    d.set_item(
        "covariance_diagonal",
        PyArray1::from_slice(py, snapshot.as_ref().map_or(&[][..], |s| s.variances())),
    )?;
    Ok(d)
}

/// The shared body of the four streaming classes.
#[derive(Debug)]
struct Inner {
    filter: AnyFilter,
}

impl Inner {
    fn new(kind: FilterKind, config: Option<&Bound<'_, PyDict>>) -> Result<Self> {
        let run = run_config(config, "config")?;
        Ok(Self { filter: AnyFilter::new(kind, run.filter)? })
    }

    fn push(&mut self, stamp_ns: i64, value: wsnav_core::measurement::Measurement) -> Result<&'static str> {
        let m = wsnav_core::measurement::Stamped { stamp_ns, value };
        Ok(outcome_name(self.filter.push(&m)?))
    }

    fn state<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.filter.with_state(|x, _| PyArray1::from_slice(py, x))
    }

    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some((n, flat)) = self.filter.with_state(|x, p| (x.len(), p.to_vec())) else { return Ok(None) };
        let a = Array2::from_shape_vec((n, n), flat)
            .map_err(|e| BindingError { kind: crate::error::Kind::Numerical, message: e.to_string() })?;
        Ok(Some(a.into_pyarray(py)))
    }
}

macro_rules! streaming_filter {
    ($name:ident, $kind:expr, $model:ty, $doc:literal) => {
        #[doc = $doc]
        #[pyclass(module = "wsnav._wsnav")]
        #[derive(Debug)]
        pub struct $name {
            inner: Inner,
        }

        #[pymethods]
        impl $name {
            #[new]
            #[pyo3(signature = (config=None))]
            fn new(config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                Ok(Self { inner: Inner::new($kind, config)? })
            }

            /// Cumulative rear wheel angles (rad, forward positive); returns the outcome.
            #[pyo3(signature = (stamp_ns, *, left_rad, right_rad))]
            fn push_wheels(&mut self, stamp_ns: i64, left_rad: f64, right_rad: f64) -> PyResult<&'static str> {
                Ok(self.inner.push(stamp_ns, wsnav_core::measurement::Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }))?)
            }

            /// Rear wheel angular rates (rad/s); returns the outcome.
            #[pyo3(signature = (stamp_ns, *, left_radps, right_radps))]
            fn push_wheel_rates(&mut self, stamp_ns: i64, left_radps: f64, right_radps: f64) -> PyResult<&'static str> {
                Ok(self.inner.push(stamp_ns, wsnav_core::measurement::Measurement::Wheels(WheelSample::Rates { left_radps, right_radps }))?)
            }

            /// Rear wheel speeds over ground (m/s, e.g. from CAN), taken at the configured
            /// nominal radius `vehicle.wheel_radius_m`; returns the outcome.
            #[pyo3(signature = (stamp_ns, *, left_mps, right_mps))]
            fn push_wheel_speeds(&mut self, stamp_ns: i64, left_mps: f64, right_mps: f64) -> PyResult<&'static str> {
                Ok(self.inner.push(stamp_ns, wsnav_core::measurement::Measurement::Wheels(WheelSample::Speeds { left_mps, right_mps }))?)
            }

            /// A GNSS fix (antenna position, WGS-84); NaN sigmas use the configured default.
            #[pyo3(signature = (stamp_ns, *, lat_deg, lon_deg, alt_m=0.0, sigma_east_m=f64::NAN, sigma_north_m=f64::NAN))]
            fn push_gnss_fix(
                &mut self,
                stamp_ns: i64,
                lat_deg: f64,
                lon_deg: f64,
                alt_m: f64,
                sigma_east_m: f64,
                sigma_north_m: f64,
            ) -> PyResult<&'static str> {
                let fix = GnssFix { position: Geodetic { lat_deg, lon_deg, alt_m }, sigma_east_m, sigma_north_m };
                Ok(self.inner.push(stamp_ns, wsnav_core::measurement::Measurement::GnssFix(fix))?)
            }

            /// A GNSS velocity (antenna, ENU, m/s); a NaN sigma uses the configured default.
            #[pyo3(signature = (stamp_ns, *, east_mps, north_mps, sigma_mps=f64::NAN))]
            fn push_gnss_velocity(&mut self, stamp_ns: i64, east_mps: f64, north_mps: f64, sigma_mps: f64) -> PyResult<&'static str> {
                let v = GnssVelocity { east_mps, north_mps, sigma_mps };
                Ok(self.inner.push(stamp_ns, wsnav_core::measurement::Measurement::GnssVelocity(v))?)
            }

            /// A raw yaw gyro rate (rad/s, counter-clockwise positive); returns the outcome.
            #[pyo3(signature = (stamp_ns, *, yaw_rate_radps))]
            fn push_gyro(&mut self, stamp_ns: i64, yaw_rate_radps: f64) -> PyResult<&'static str> {
                Ok(self.inner.push(stamp_ns, wsnav_core::measurement::Measurement::Gyro { yaw_rate_radps })?)
            }

            /// The state vector (see `state_names`), or None before initialisation.
            #[getter]
            fn state<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
                self.inner.state(py)
            }

            /// The full state covariance (n x n), or None before initialisation.
            #[getter]
            fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
                self.inner.covariance(py)
            }

            /// Names of the state entries, in order.
            #[getter]
            fn state_names(&self) -> Vec<&'static str> {
                <$model as Model>::STATE_NAMES.to_vec()
            }

            /// The filter's name, as `wsnav.run(filter=...)` takes it.
            #[getter]
            fn name(&self) -> &'static str {
                $kind.name()
            }

            /// The current estimate as a dict, or None before initialisation.
            fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
                self.inner.filter.estimate().map(|e| estimate_dict(py, &self.inner.filter, &e)).transpose()
            }

            /// Counters and the latest innovation statistics.
            #[getter]
            fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                stats_dict(py, self.inner.filter.stats())
            }

            fn __repr__(&self) -> String {
                format!("{}(initialised={})", stringify!($name), if self.inner.filter.estimate().is_some() { "True" } else { "False" })
            }
        }
    };
}

streaming_filter!(
    WheelspeedFilter,
    FilterKind::Wheelspeed,
    Wheelspeed,
    "The paper's wheel-speed heading filter (section 4), one measurement at a time.\n\n\
     >>> import wsnav\n>>> f = wsnav.WheelspeedFilter()\n>>> f.push_wheels(0, left_rad=0.0, right_rad=0.0)\n'waiting'\n\
     >>> f.state is None\nTrue\n"
);
streaming_filter!(
    GyroFilter,
    FilterKind::Gyro,
    Gyro,
    "The paper's gyro filter with gyro scale and bias states (section 5), one measurement at a time."
);
streaming_filter!(
    WheelspeedEquivalentFilter,
    FilterKind::WheelspeedEquivalent,
    WheelspeedEquivalent,
    "Baseline: wheel-speed heading with one equivalent radius (eq. 46-47)."
);
streaming_filter!(
    GyroEquivalentFilter,
    FilterKind::GyroEquivalent,
    GyroEquivalent,
    "Baseline: gyro filter with one equivalent radius (eq. 46-47)."
);
