//! Streaming filters for analysts who write their own loops: one measurement at a time into a
//! core filter (`wsnav_core::session::AnyFilter`), state and covariance out as numpy arrays.
//!
//! One class, [`StreamingFilter`] (`wsnav.StreamingFilter("gyro")`), holds every method; the
//! four named classes (`wsnav.WheelspeedFilter`, ...) are its subclasses with only their own
//! constructor, so that a new filter kind is one more line.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::types::{PyBytes, PyTuple};
use wsnav_core::filter::{Estimate, Outcome};
use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssSpeed, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::session::{AnyFilter, FilterKind, Scalar};

use crate::config::{dict_from_table, table_from_dict};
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
    let snapshot = f.state_summary();
    d.set_item("state", PyArray1::from_slice(py, snapshot.as_ref().map_or(&[][..], |s| s.state())))?;
    d.set_item(
        "covariance_diagonal",
        PyArray1::from_slice(py, snapshot.as_ref().map_or(&[][..], |s| s.variances())),
    )?;
    Ok(d)
}

/// The shared body of the streaming classes.
///
/// Copies (`copy.copy`, `copy.deepcopy`) clone the core filter. Pickles carry the configuration
/// and the core filter's snapshot (`wsnav_core::snapshot`: its whole state, 6.5-8 KiB whatever
/// the drive's length), and unpickling restores it: the restored filter continues to the last
/// bit as the original would have (tested), and the snapshot refuses a configuration other
/// than the one it was taken with.
#[derive(Clone, Debug)]
struct Inner {
    config: toml::Table,
    filter: AnyFilter,
    pushed: usize,
}

impl Inner {
    fn new(kind: FilterKind, config: Option<&Bound<'_, PyDict>>) -> Result<Self> {
        let table = match config {
            Some(d) => table_from_dict(d, "")?,
            None => toml::Table::new(),
        };
        Self::from_table(kind, table)
    }

    fn from_table(kind: FilterKind, config: toml::Table) -> Result<Self> {
        let run = wsnav_io::config::from_table(config.clone(), "config")?;
        Ok(Self { config, filter: AnyFilter::new(kind, run.filter)?, pushed: 0 })
    }

    fn push(&mut self, stamp_ns: i64, value: Measurement) -> Result<&'static str> {
        let m = Stamped { stamp_ns, value };
        self.pushed += 1;
        Ok(outcome_name(self.filter.push(&m)?))
    }

    /// The filter's snapshot, for `__getstate__`.
    fn snapshot_bytes(&self) -> Result<Vec<u8>> {
        let mut buf = vec![0; wsnav_core::snapshot::CAPACITY];
        let len = self.filter.snapshot(&mut buf)?;
        buf.truncate(len);
        Ok(buf)
    }

    /// The filter of `kind` a snapshot was taken of, under `config`, computing in `scalar` (a
    /// snapshot of the other scalar is refused).
    fn restore(
        kind: FilterKind,
        scalar: Scalar,
        config: toml::Table,
        snapshot: &[u8],
        pushed: usize,
    ) -> Result<Self> {
        let run = wsnav_io::config::from_table(config.clone(), "config")?;
        let filter = AnyFilter::restore_in(snapshot, scalar, &run.filter)?;
        if filter.kind() != kind {
            return Err(BindingError::input(format!(
                "filter state: a snapshot of the {} filter, not of the {} filter",
                filter.kind().name(),
                kind.name()
            )));
        }
        Ok(Self { config, filter, pushed })
    }

    fn state<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.filter.with_state(|x, _| PyArray1::from_slice(py, x))
    }

    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let Some((n, flat)) = self.filter.with_state(|x, p| (x.len(), p.to_vec())) else { return Ok(None) };
        let a = Array2::from_shape_vec((n, n), flat)
            .map_err(|e| BindingError::new(crate::error::Kind::Numerical, e.to_string()))?;
        Ok(Some(a.into_pyarray(py)))
    }
}

/// A core filter of any kind, one measurement at a time (`wsnav.StreamingFilter(name)`); the
/// subclasses name theirs.
#[pyclass(module = "wsnav._wsnav", subclass)]
#[derive(Debug)]
pub struct StreamingFilter {
    inner: Inner,
}

impl StreamingFilter {
    fn of(kind: FilterKind, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self { inner: Inner::new(kind, config)? })
    }
}

/// A new object of `slf`'s class holding `inner` (a copy or an unpickled filter).
fn same_class<'py>(slf: &Bound<'py, StreamingFilter>, inner: Inner) -> PyResult<Bound<'py, PyAny>> {
    let ty = slf.get_type();
    let new = if ty.is(slf.py().get_type::<StreamingFilter>()) {
        ty.call1((slf.borrow().inner.filter.kind().name(),))?
    } else {
        ty.call0()?
    };
    new.cast::<StreamingFilter>()?.borrow_mut().inner = inner;
    Ok(new)
}

#[pymethods]
impl StreamingFilter {
    /// A filter of kind `filter` (`wsnav.FILTERS`). Copies and pickles work (a pickle is the
    /// filter's snapshot, a few KiB).
    #[new]
    #[pyo3(signature = (filter, config=None))]
    fn new(filter: &str, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Self::of(crate::run::filter_kind(filter)?, config)
    }

    /// Cumulative rear wheel angles (rad, forward positive); returns the outcome.
    #[pyo3(signature = (stamp_ns, *, left_rad, right_rad))]
    fn push_wheels(&mut self, stamp_ns: i64, left_rad: f64, right_rad: f64) -> PyResult<&'static str> {
        Ok(self.inner.push(stamp_ns, Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }))?)
    }

    /// Rear wheel angular rates (rad/s); returns the outcome.
    #[pyo3(signature = (stamp_ns, *, left_radps, right_radps))]
    fn push_wheel_rates(
        &mut self,
        stamp_ns: i64,
        left_radps: f64,
        right_radps: f64,
    ) -> PyResult<&'static str> {
        Ok(self.inner.push(stamp_ns, Measurement::Wheels(WheelSample::Rates { left_radps, right_radps }))?)
    }

    /// Rear wheel speeds over ground (m/s, e.g. from CAN), taken at the configured nominal
    /// radius `vehicle.wheel_radius_m`; returns the outcome.
    #[pyo3(signature = (stamp_ns, *, left_mps, right_mps))]
    fn push_wheel_speeds(&mut self, stamp_ns: i64, left_mps: f64, right_mps: f64) -> PyResult<&'static str> {
        Ok(self.inner.push(stamp_ns, Measurement::Wheels(WheelSample::Speeds { left_mps, right_mps }))?)
    }

    /// A GNSS fix (antenna position, WGS-84); None (or NaN) sigmas use the configured default.
    #[pyo3(signature = (stamp_ns, *, lat_deg, lon_deg, alt_m=0.0, sigma_east_m=None, sigma_north_m=None))]
    fn push_gnss_fix(
        &mut self,
        stamp_ns: i64,
        lat_deg: f64,
        lon_deg: f64,
        alt_m: f64,
        sigma_east_m: Option<f64>,
        sigma_north_m: Option<f64>,
    ) -> PyResult<&'static str> {
        let fix = GnssFix {
            position: Geodetic { lat_deg, lon_deg, alt_m },
            sigma_east_m: sigma_east_m.unwrap_or(f64::NAN),
            sigma_north_m: sigma_north_m.unwrap_or(f64::NAN),
        };
        Ok(self.inner.push(stamp_ns, Measurement::GnssFix(fix))?)
    }

    /// A GNSS velocity (antenna, ENU, m/s); a None (or NaN) sigma uses the configured default.
    #[pyo3(signature = (stamp_ns, *, east_mps, north_mps, sigma_mps=None))]
    fn push_gnss_velocity(
        &mut self,
        stamp_ns: i64,
        east_mps: f64,
        north_mps: f64,
        sigma_mps: Option<f64>,
    ) -> PyResult<&'static str> {
        let v = GnssVelocity { east_mps, north_mps, sigma_mps: sigma_mps.unwrap_or(f64::NAN) };
        Ok(self.inner.push(stamp_ns, Measurement::GnssVelocity(v))?)
    }

    /// A GNSS speed without a course (m/s: a velocity given in the body frame, its magnitude);
    /// a None (or NaN) sigma uses the configured default.
    #[pyo3(signature = (stamp_ns, *, speed_mps, sigma_mps=None))]
    fn push_gnss_speed(
        &mut self,
        stamp_ns: i64,
        speed_mps: f64,
        sigma_mps: Option<f64>,
    ) -> PyResult<&'static str> {
        let s = GnssSpeed { speed_mps, sigma_mps: sigma_mps.unwrap_or(f64::NAN) };
        Ok(self.inner.push(stamp_ns, Measurement::GnssSpeed(s))?)
    }

    /// A raw yaw gyro rate (rad/s, counter-clockwise positive); returns the outcome.
    #[pyo3(signature = (stamp_ns, *, yaw_rate_radps))]
    fn push_gyro(&mut self, stamp_ns: i64, yaw_rate_radps: f64) -> PyResult<&'static str> {
        Ok(self.inner.push(stamp_ns, Measurement::Gyro { yaw_rate_radps })?)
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
        self.inner.filter.kind().state_names().to_vec()
    }

    /// The filter's name, as `wsnav.run(filter=...)` takes it.
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.filter.kind().name()
    }

    /// The current estimate as a dict, or None before initialisation.
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.inner.filter.estimate().map(|e| estimate_dict(py, &self.inner.filter, &e)).transpose()
    }

    /// Counters and the latest innovation statistics.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        stats_dict(py, &self.inner.filter.stats())
    }

    fn __copy__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let inner = slf.borrow().inner.clone();
        same_class(slf, inner)
    }

    #[pyo3(signature = (_memo=None))]
    fn __deepcopy__<'py>(
        slf: &Bound<'py, Self>,
        _memo: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inner = slf.borrow().inner.clone();
        same_class(slf, inner)
    }

    /// Pickle support: the configuration, the filter's snapshot and the count of measurements
    /// pushed (see the class docs).
    fn __getstate__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let this = slf.borrow();
        let snapshot = this.inner.snapshot_bytes()?;
        let config = dict_from_table(py, &this.inner.config)?;
        PyTuple::new(
            py,
            [
                config.into_any(),
                PyBytes::new(py, &snapshot).into_any(),
                this.inner.pushed.into_pyobject(py)?.into_any(),
            ],
        )
    }

    fn __setstate__(&mut self, state: &Bound<'_, PyTuple>) -> PyResult<()> {
        let bad = || {
            BindingError::input(
                "filter state must be (config dict, snapshot bytes, count) as __getstate__ gives it",
            )
        };
        if state.len() != 3 {
            return Err(bad().into());
        }
        let config = state.get_item(0)?;
        let config = config.cast::<PyDict>().map_err(|_| bad())?;
        let snapshot = state.get_item(1)?;
        let snapshot = snapshot.cast::<PyBytes>().map_err(|_| bad())?;
        let pushed: usize = state.get_item(2)?.extract().map_err(|_| bad())?;
        self.inner = Inner::restore(
            self.inner.filter.kind(),
            self.inner.filter.scalar(),
            table_from_dict(config, "")?,
            snapshot.as_bytes(),
            pushed,
        )?;
        Ok(())
    }

    /// Pickles (every protocol) rebuild from the class's constructor, then `__setstate__`.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, pyo3::types::PyType>, Bound<'py, PyTuple>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let state = Self::__getstate__(slf)?;
        let ty = slf.get_type();
        let args = if ty.is(py.get_type::<Self>()) {
            PyTuple::new(py, [slf.borrow().inner.filter.kind().name()])?
        } else {
            PyTuple::empty(py)
        };
        Ok((ty, args, state))
    }

    /// Measurements pushed so far (refused ones too).
    #[getter]
    fn measurement_count(&self) -> usize {
        self.inner.pushed
    }

    fn __repr__(slf: &Bound<'_, Self>) -> String {
        let name = slf.get_type().name().map_or_else(|_| "StreamingFilter".to_owned(), |n| n.to_string());
        let init = if slf.borrow().inner.filter.estimate().is_some() { "True" } else { "False" };
        format!("{name}(initialised={init})")
    }
}

/// A named subclass of [`StreamingFilter`]: its constructor only.
macro_rules! streaming_filter {
    ($name:ident, $kind:expr, $doc:literal) => {
        #[doc = $doc]
        #[pyclass(module = "wsnav._wsnav", extends = StreamingFilter)]
        #[derive(Debug)]
        pub struct $name;

        #[pymethods]
        impl $name {
            /// A filter with `config` (a dict of the CLI's TOML tables).
            #[new]
            #[pyo3(signature = (config=None))]
            fn new(config: Option<&Bound<'_, PyDict>>) -> PyResult<PyClassInitializer<Self>> {
                Ok(PyClassInitializer::from(StreamingFilter::of($kind, config)?).add_subclass(Self))
            }
        }
    };
}

streaming_filter!(
    FusedFilter,
    FilterKind::Fused,
    "The fused filter: heading from the gyro and the wheel difference together, each weighted by \
     its learnt noise, with the radii, the gyro's scale and bias and the effective track; one \
     measurement at a time. Without gyro samples it is the wheel-speed filter with the effective track.\n\n\
     >>> import wsnav\n>>> f = wsnav.FusedFilter()\n>>> print(*f.state_names[-4:])\n\
     track_m inv_gyro_scale gyro_bias_over_scale_radps wheel_yaw_offset_rad\n"
);
streaming_filter!(
    WheelspeedFilter,
    FilterKind::Wheelspeed,
    "The paper's wheel-speed heading filter (section 4), one measurement at a time.\n\n\
     >>> import wsnav\n>>> f = wsnav.WheelspeedFilter()\n>>> f.push_wheels(0, left_rad=0.0, right_rad=0.0)\n'waiting'\n\
     >>> f.state is None\nTrue\n"
);
streaming_filter!(
    GyroFilter,
    FilterKind::Gyro,
    "The paper's gyro filter with gyro scale and bias states (section 5), one measurement at a time."
);
streaming_filter!(
    WheelspeedEquivalentFilter,
    FilterKind::WheelspeedEquivalent,
    "Baseline: wheel-speed heading with one equivalent radius (eq. 46-47)."
);
streaming_filter!(
    GyroEquivalentFilter,
    FilterKind::GyroEquivalent,
    "Baseline: gyro filter with one equivalent radius (eq. 46-47)."
);
