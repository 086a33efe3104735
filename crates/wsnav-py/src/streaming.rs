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
use wsnav_core::session::{AnyFilter, FilterKind};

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
    let snapshot = f.snapshot();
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
/// and every measurement pushed so far (`log`, 49 bytes each in the pickle), and unpickling
/// replays them into a new filter: the core is deterministic, so the replayed filter is the
/// same to the last bit (a test checks it), without a serialised form of the core's internals.
/// The log costs memory (about 56 bytes a measurement, 200 MB an hour of 1 kHz wheels), so a
/// filter keeps it only when made `picklable=True` (or unpickled); a long-running stream
/// without it stays flat.
#[derive(Clone, Debug)]
struct Inner {
    config: toml::Table,
    filter: AnyFilter,
    log: Option<Vec<Stamped<Measurement>>>,
    pushed: usize,
}

/// Bytes per logged measurement in a pickle: a tag, the stamp and five f64s.
const RECORD: usize = 1 + 8 + 5 * 8;

fn encode(m: &Stamped<Measurement>, out: &mut Vec<u8>) {
    let (tag, v): (u8, [f64; 5]) = match m.value {
        Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
            (0, [left_rad, right_rad, 0.0, 0.0, 0.0])
        }
        Measurement::Wheels(WheelSample::Rates { left_radps, right_radps }) => {
            (1, [left_radps, right_radps, 0.0, 0.0, 0.0])
        }
        Measurement::Wheels(WheelSample::Speeds { left_mps, right_mps }) => {
            (2, [left_mps, right_mps, 0.0, 0.0, 0.0])
        }
        Measurement::GnssFix(f) => {
            (3, [f.position.lat_deg, f.position.lon_deg, f.position.alt_m, f.sigma_east_m, f.sigma_north_m])
        }
        Measurement::GnssVelocity(g) => (4, [g.east_mps, g.north_mps, g.sigma_mps, 0.0, 0.0]),
        Measurement::Gyro { yaw_rate_radps } => (5, [yaw_rate_radps, 0.0, 0.0, 0.0, 0.0]),
        Measurement::GnssSpeed(s) => (6, [s.speed_mps, s.sigma_mps, 0.0, 0.0, 0.0]),
    };
    out.push(tag);
    out.extend_from_slice(&m.stamp_ns.to_le_bytes());
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn decode(record: &[u8]) -> Option<Stamped<Measurement>> {
    let stamp_ns = i64::from_le_bytes(record.get(1..9)?.try_into().ok()?);
    let mut v = [0.0; 5];
    for (i, x) in v.iter_mut().enumerate() {
        *x = f64::from_le_bytes(record.get(9 + 8 * i..17 + 8 * i)?.try_into().ok()?);
    }
    let value = match record.first()? {
        0 => Measurement::Wheels(WheelSample::Angles { left_rad: v[0], right_rad: v[1] }),
        1 => Measurement::Wheels(WheelSample::Rates { left_radps: v[0], right_radps: v[1] }),
        2 => Measurement::Wheels(WheelSample::Speeds { left_mps: v[0], right_mps: v[1] }),
        3 => Measurement::GnssFix(GnssFix {
            position: Geodetic { lat_deg: v[0], lon_deg: v[1], alt_m: v[2] },
            sigma_east_m: v[3],
            sigma_north_m: v[4],
        }),
        4 => Measurement::GnssVelocity(GnssVelocity { east_mps: v[0], north_mps: v[1], sigma_mps: v[2] }),
        5 => Measurement::Gyro { yaw_rate_radps: v[0] },
        6 => Measurement::GnssSpeed(GnssSpeed { speed_mps: v[0], sigma_mps: v[1] }),
        _ => return None,
    };
    Some(Stamped { stamp_ns, value })
}

impl Inner {
    fn new(kind: FilterKind, config: Option<&Bound<'_, PyDict>>, picklable: bool) -> Result<Self> {
        let table = match config {
            Some(d) => table_from_dict(d, "")?,
            None => toml::Table::new(),
        };
        Self::from_table(kind, table, picklable)
    }

    fn from_table(kind: FilterKind, config: toml::Table, picklable: bool) -> Result<Self> {
        let run = wsnav_io::config::from_table(config.clone(), "config")?;
        let log = picklable.then(Vec::new);
        Ok(Self { config, filter: AnyFilter::new(kind, run.filter)?, log, pushed: 0 })
    }

    fn push(&mut self, stamp_ns: i64, value: Measurement) -> Result<&'static str> {
        let m = Stamped { stamp_ns, value };
        // Logged before the push: a refused measurement is replayed (and refused) again, so the
        // counters come back too.
        if let Some(log) = self.log.as_mut() {
            log.push(m);
        }
        self.pushed += 1;
        Ok(outcome_name(self.filter.push(&m)?))
    }

    /// The log's bytes for `__setstate__`; `None` when the filter keeps no log.
    fn state_bytes(&self) -> Option<Vec<u8>> {
        let log = self.log.as_ref()?;
        let mut out = Vec::with_capacity(log.len() * RECORD);
        for m in log {
            encode(m, &mut out);
        }
        Some(out)
    }

    fn restore(kind: FilterKind, config: toml::Table, log: &[u8]) -> Result<Self> {
        if !log.len().is_multiple_of(RECORD) {
            return Err(BindingError::input(format!(
                "filter state: {} bytes is not a whole number of {RECORD}-byte measurements",
                log.len()
            )));
        }
        let mut inner = Self::from_table(kind, config, true)?;
        let mut replayed = Vec::with_capacity(log.len() / RECORD);
        for (i, record) in log.chunks_exact(RECORD).enumerate() {
            let m = decode(record).ok_or_else(|| {
                BindingError::input(format!("filter state: measurement {i} has an unknown kind"))
            })?;
            replayed.push(m);
            // Refusals happened the first time too; they are part of the state.
            let _ = inner.filter.push(&m);
        }
        inner.pushed = replayed.len();
        inner.log = Some(replayed);
        Ok(inner)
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
    fn of(kind: FilterKind, config: Option<&Bound<'_, PyDict>>, picklable: bool) -> PyResult<Self> {
        Ok(Self { inner: Inner::new(kind, config, picklable)? })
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
    /// A filter of kind `filter` (`wsnav.FILTERS`). `picklable=True` keeps the measurements
    /// pushed, which a pickle replays (about 56 bytes each); copies work either way.
    #[new]
    #[pyo3(signature = (filter, config=None, *, picklable=false))]
    fn new(filter: &str, config: Option<&Bound<'_, PyDict>>, picklable: bool) -> PyResult<Self> {
        Self::of(crate::run::filter_kind(filter)?, config, picklable)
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
        stats_dict(py, self.inner.filter.stats())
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

    /// Pickle support: the configuration and the measurements pushed so far, replayed on
    /// unpickling (see the class docs).
    fn __getstate__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let this = slf.borrow();
        let Some(log) = this.inner.state_bytes() else {
            let name = slf.get_type().name().map_or_else(|_| "StreamingFilter".to_owned(), |n| n.to_string());
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "{name} is pickled by replaying the measurements pushed, which it keeps only when made with \
                 picklable=True (copy.deepcopy works without)"
            )));
        };
        let config = dict_from_table(py, &this.inner.config)?;
        PyTuple::new(py, [config.into_any(), PyBytes::new(py, &log).into_any()])
    }

    fn __setstate__(&mut self, state: &Bound<'_, PyTuple>) -> PyResult<()> {
        let bad =
            || BindingError::input("filter state must be (config dict, bytes) as __getstate__ gives it");
        if state.len() != 2 {
            return Err(bad().into());
        }
        let config = state.get_item(0)?;
        let config = config.cast::<PyDict>().map_err(|_| bad())?;
        let log = state.get_item(1)?;
        let log = log.cast::<PyBytes>().map_err(|_| bad())?;
        self.inner = Inner::restore(self.inner.filter.kind(), table_from_dict(config, "")?, log.as_bytes())?;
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

    /// Measurements pushed so far (what a pickle of a `picklable` filter replays).
    #[getter]
    fn measurement_count(&self) -> usize {
        self.inner.pushed
    }

    /// True when the filter keeps the measurements a pickle needs.
    #[getter]
    fn picklable(&self) -> bool {
        self.inner.log.is_some()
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
            /// `picklable=True` keeps the measurements pushed, which a pickle replays.
            #[new]
            #[pyo3(signature = (config=None, *, picklable=false))]
            fn new(
                config: Option<&Bound<'_, PyDict>>,
                picklable: bool,
            ) -> PyResult<PyClassInitializer<Self>> {
                Ok(PyClassInitializer::from(StreamingFilter::of($kind, config, picklable)?)
                    .add_subclass(Self))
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
