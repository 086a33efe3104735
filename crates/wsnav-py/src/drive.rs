//! Drives as numpy arrays per sensor stream: from the simulator, from MCAP logs (`wsnav-io`'s
//! `McapSource`, the one decoder), and back to the engine's in-memory source
//! (`wsnav_run::memory`).

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use wsnav_core::Tuning;
use wsnav_io::{OpenOptions, Sensor};
pub use wsnav_run::memory::OwnedStreams;
use wsnav_run::memory::{Streams, WheelKind};
use wsnav_sim as sim;
use wsnav_sim::study::filter_config_for;

use crate::config::run_config;
use crate::error::{BindingError, Kind, Result};

/// Move `streams` into `dict` as numpy arrays (the keys `wsnav.Drive` takes).
pub fn streams_into_dict(streams: OwnedStreams, dict: &Bound<'_, PyDict>) -> PyResult<()> {
    let py = dict.py();
    let kind = streams.wheel_kind().map_err(BindingError::from)?;
    dict.set_item("wheel_kind", kind.name())?;
    let ints = [
        ("wheel_stamp_ns", streams.wheel_stamp_ns),
        ("fix_stamp_ns", streams.fix_stamp_ns),
        ("velocity_stamp_ns", streams.velocity_stamp_ns),
        ("speed_stamp_ns", streams.speed_stamp_ns),
        ("gyro_stamp_ns", streams.gyro_stamp_ns),
    ];
    for (k, v) in ints {
        dict.set_item(k, PyArray1::from_vec(py, v))?;
    }
    let floats = [
        ("wheel_left", streams.wheel_left),
        ("wheel_right", streams.wheel_right),
        ("fix_lat_deg", streams.fix_lat_deg),
        ("fix_lon_deg", streams.fix_lon_deg),
        ("fix_alt_m", streams.fix_alt_m),
        ("fix_sigma_east_m", streams.fix_sigma_east_m),
        ("fix_sigma_north_m", streams.fix_sigma_north_m),
        ("velocity_east_mps", streams.velocity_east_mps),
        ("velocity_north_mps", streams.velocity_north_mps),
        ("velocity_sigma_mps", streams.velocity_sigma_mps),
        ("speed_mps", streams.speed_mps),
        ("speed_sigma_mps", streams.speed_sigma_mps),
        ("gyro_yaw_rate_radps", streams.gyro_yaw_rate_radps),
    ];
    for (k, v) in floats {
        dict.set_item(k, PyArray1::from_vec(py, v))?;
    }
    Ok(())
}

/// Numpy arrays taken from a dict; kept alive while their slices are used.
pub struct Held<'py> {
    ints: Vec<(&'static str, PyReadonlyArray1<'py, i64>)>,
    floats: Vec<(&'static str, PyReadonlyArray1<'py, f64>)>,
    wheel_kind: WheelKind,
}

const INT_KEYS: [&str; 5] =
    ["wheel_stamp_ns", "fix_stamp_ns", "velocity_stamp_ns", "speed_stamp_ns", "gyro_stamp_ns"];
const FLOAT_KEYS: [&str; 13] = [
    "wheel_left",
    "wheel_right",
    "fix_lat_deg",
    "fix_lon_deg",
    "fix_alt_m",
    "fix_sigma_east_m",
    "fix_sigma_north_m",
    "velocity_east_mps",
    "velocity_north_mps",
    "velocity_sigma_mps",
    "speed_mps",
    "speed_sigma_mps",
    "gyro_yaw_rate_radps",
];

fn array<'py, T: numpy::Element>(dict: &Bound<'py, PyDict>, key: &str) -> Result<PyReadonlyArray1<'py, T>> {
    let item = dict
        .get_item(key)
        .map_err(|e| BindingError::input(e.to_string()))?
        .ok_or_else(|| BindingError::input(format!("missing stream {key}")))?;
    let array = item.cast::<PyArray1<T>>().map_err(|_| {
        BindingError::input(format!("{key} must be a 1-D numpy array of {}", std::any::type_name::<T>()))
    })?;
    let ro = array.try_readonly().map_err(|e| BindingError::input(format!("{key}: {e}")))?;
    if !ro.is_contiguous() {
        return Err(BindingError::input(format!("{key} must be contiguous")));
    }
    Ok(ro)
}

/// Optional array: `None` when the key is absent or `None`.
pub fn optional_array<'py, T: numpy::Element>(
    dict: &Bound<'py, PyDict>,
    key: &str,
) -> Result<Option<PyReadonlyArray1<'py, T>>> {
    match dict.get_item(key).map_err(|e| BindingError::input(e.to_string()))? {
        None => Ok(None),
        Some(v) if v.is_none() => Ok(None),
        Some(_) => array(dict, key).map(Some),
    }
}

/// A stream array of a drive dict; the speed stream (newer than the others) may be absent.
fn stream_array<'py, T: numpy::Element>(
    dict: &Bound<'py, PyDict>,
    key: &'static str,
) -> Result<Option<(&'static str, PyReadonlyArray1<'py, T>)>> {
    let a = if key.starts_with("speed") { optional_array(dict, key)? } else { Some(array(dict, key)?) };
    Ok(a.map(|a| (key, a)))
}

impl<'py> Held<'py> {
    /// Take the stream arrays out of `dict` (keys as [`streams_into_dict`] writes them).
    pub fn from_dict(dict: &Bound<'py, PyDict>) -> Result<Self> {
        let kind: String = dict
            .get_item("wheel_kind")
            .ok()
            .flatten()
            .and_then(|k| k.extract().ok())
            .ok_or_else(|| BindingError::input("missing wheel_kind"))?;
        Ok(Self {
            ints: INT_KEYS.iter().filter_map(|k| stream_array(dict, k).transpose()).collect::<Result<_>>()?,
            floats: FLOAT_KEYS
                .iter()
                .filter_map(|k| stream_array(dict, k).transpose())
                .collect::<Result<_>>()?,
            wheel_kind: WheelKind::from_name(&kind)?,
        })
    }

    fn int(&self, key: &str) -> &[i64] {
        self.ints.iter().find(|(k, _)| *k == key).and_then(|(_, a)| a.as_slice().ok()).unwrap_or(&[])
    }

    fn float(&self, key: &str) -> &[f64] {
        self.floats.iter().find(|(k, _)| *k == key).and_then(|(_, a)| a.as_slice().ok()).unwrap_or(&[])
    }

    /// The streams as slices (validated).
    pub fn streams(&self) -> Result<Streams<'_>> {
        let s = Streams {
            wheel_stamp_ns: self.int("wheel_stamp_ns"),
            wheel_left: self.float("wheel_left"),
            wheel_right: self.float("wheel_right"),
            wheel_kind: self.wheel_kind,
            fix_stamp_ns: self.int("fix_stamp_ns"),
            fix_lat_deg: self.float("fix_lat_deg"),
            fix_lon_deg: self.float("fix_lon_deg"),
            fix_alt_m: self.float("fix_alt_m"),
            fix_sigma_east_m: self.float("fix_sigma_east_m"),
            fix_sigma_north_m: self.float("fix_sigma_north_m"),
            velocity_stamp_ns: self.int("velocity_stamp_ns"),
            velocity_east_mps: self.float("velocity_east_mps"),
            velocity_north_mps: self.float("velocity_north_mps"),
            velocity_sigma_mps: self.float("velocity_sigma_mps"),
            speed_stamp_ns: self.int("speed_stamp_ns"),
            speed_mps: self.float("speed_mps"),
            speed_sigma_mps: self.float("speed_sigma_mps"),
            gyro_stamp_ns: self.int("gyro_stamp_ns"),
            gyro_yaw_rate_radps: self.float("gyro_yaw_rate_radps"),
        };
        s.validate()?;
        Ok(s)
    }
}

/// A truth column: its key and its field.
type Column = (&'static str, fn(&sim::TruthSample) -> f64);

/// Simulate a drive; see `wsnav.simulate` (the options are the CLI's `simulate`'s,
/// [`wsnav_run::simulate::SimOptions`]).
#[pyfunction]
#[pyo3(signature = (scenario, seed, duration_s=None, wheel_rate_hz=None, ticks_per_rev=None, gnss_rate_hz=None, puncture=None, tyre_change=None, radius_left_m=None, radius_right_m=None, gyro_scale=None, gyro_bias_radps=None, start_s=None, vehicle_id=None))]
#[allow(clippy::too_many_arguments)]
pub fn _simulate<'py>(
    py: Python<'py>,
    scenario: &str,
    seed: u64,
    duration_s: Option<f64>,
    wheel_rate_hz: Option<f64>,
    ticks_per_rev: Option<u32>,
    gnss_rate_hz: Option<f64>,
    puncture: Option<String>,
    tyre_change: Option<String>,
    radius_left_m: Option<f64>,
    radius_right_m: Option<f64>,
    gyro_scale: Option<f64>,
    gyro_bias_radps: Option<f64>,
    start_s: Option<f64>,
    vehicle_id: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = wsnav_run::simulate::SimOptions {
        scenario: scenario.to_owned(),
        seed,
        duration_s,
        wheel_rate_hz,
        ticks_per_rev,
        gnss_rate_hz,
        puncture,
        tyre_change,
        radius_left_m,
        radius_right_m,
        gyro_scale,
        gyro_bias_radps,
        start_s,
        vehicle_id: vehicle_id.clone(),
    };
    let config = options.config().map_err(BindingError::from)?;
    let warnings = wsnav_run::simulate::SimOptions::warnings(&config);
    let (streams, drive) = py.detach(move || -> Result<_> {
        let drive = sim::simulate(config).map_err(|e| BindingError::new(Kind::Input, e.to_string()))?;
        let mut streams = OwnedStreams::default();
        for m in &drive.measurements {
            streams.push(m);
        }
        Ok((streams, drive))
    })?;
    let out = PyDict::new(py);
    streams_into_dict(streams, &out)?;
    out.set_item("warnings", warnings)?;
    let t = &drive.truth;
    out.set_item("truth_stamp_ns", PyArray1::from_iter(py, t.iter().map(|s| s.stamp_ns)))?;
    let columns: [Column; 11] = [
        ("truth_east_m", |s| s.east_m),
        ("truth_north_m", |s| s.north_m),
        ("truth_yaw_rad", |s| s.yaw_rad),
        ("truth_speed_mps", |s| s.speed_mps),
        ("truth_yaw_rate_radps", |s| s.yaw_rate_radps),
        ("truth_distance_m", |s| s.distance_m),
        ("truth_radius_left_m", |s| s.radius_left_m),
        ("truth_radius_right_m", |s| s.radius_right_m),
        ("truth_lat_deg", |s| s.lat_deg),
        ("truth_lon_deg", |s| s.lon_deg),
        ("truth_alt_m", |s| s.alt_m),
    ];
    for (k, f) in columns {
        out.set_item(k, PyArray1::from_iter(py, t.iter().map(f)))?;
    }
    // The configuration a user of this simulated car would write (core's choice).
    let fc = filter_config_for(&drive.config, Tuning::default());
    let vehicle = PyDict::new(py);
    if let Some(id) = &vehicle_id {
        vehicle.set_item("id", id)?;
    }
    vehicle.set_item("track_m", fc.vehicle.track_m)?;
    vehicle.set_item("wheel_radius_m", fc.vehicle.wheel_radius_m)?;
    vehicle.set_item("antenna_m", fc.vehicle.antenna_m.to_vec())?;
    let tuning = PyDict::new(py);
    tuning.set_item("wheel_tick_rad", fc.tuning.wheel_tick_rad)?;
    let config = PyDict::new(py);
    config.set_item("vehicle", vehicle)?;
    config.set_item("tuning", tuning)?;
    if let Some(o) = fc.origin {
        let origin = PyDict::new(py);
        origin.set_item("lat_deg", o.lat_deg)?;
        origin.set_item("lon_deg", o.lon_deg)?;
        origin.set_item("alt_m", o.alt_m)?;
        config.set_item("origin", origin)?;
    }
    out.set_item("config", config)?;
    let c = &drive.config;
    let truth = PyDict::new(py);
    truth.set_item("scenario", c.scenario.name())?;
    truth.set_item("seed", c.seed)?;
    truth.set_item("duration_s", c.duration_s)?;
    truth.set_item("wheel_rate_hz", c.wheel_rate_hz)?;
    truth.set_item("ticks_per_rev", c.ticks_per_rev)?;
    truth.set_item("gnss_rate_hz", c.gnss_rate_hz)?;
    truth.set_item("track_m", c.vehicle.track_m)?;
    truth.set_item("radius_left_m", c.vehicle.radius_left_m)?;
    truth.set_item("radius_right_m", c.vehicle.radius_right_m)?;
    truth.set_item("antenna_m", c.vehicle.antenna_m.to_vec())?;
    truth.set_item("gyro_scale", c.gyro.scale)?;
    truth.set_item("gyro_bias_radps", c.gyro.bias_radps)?;
    truth.set_item("origin_lat_deg", c.origin.lat_deg)?;
    truth.set_item("origin_lon_deg", c.origin.lon_deg)?;
    truth.set_item("origin_alt_m", c.origin.alt_m)?;
    truth.set_item("start_ns", c.start_ns)?;
    truth.set_item("vehicle_id", vehicle_id)?;
    out.set_item("vehicle_truth", truth)?;
    Ok(out)
}

/// Read an MCAP log; see `wsnav.read_mcap`.
#[pyfunction]
#[pyo3(signature = (path, config, config_origin, prefetch=true))]
pub fn _read_mcap<'py>(
    py: Python<'py>,
    path: PathBuf,
    config: Option<&Bound<'py, PyDict>>,
    config_origin: &str,
    prefetch: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let run = run_config(config, config_origin)?;
    let decode = run.topics.decode.clone();
    let (read, topics) = py.detach(move || -> Result<_> {
        let options = OpenOptions::new().prefetch(prefetch);
        let source = wsnav_io::source::open_with(&path, &run.topics, &options)?;
        // What auto-detection (or the config) chose: topic per sensor.
        let topics: Vec<(&'static str, Option<String>)> = Sensor::ALL
            .iter()
            .map(|s| (s.name(), source.info().channel_of(*s).map(|c| c.topic.clone())))
            .collect();
        Ok((wsnav_run::memory::read_into(source), topics))
    })?;
    let out = PyDict::new(py);
    streams_into_dict(read.streams, &out)?;
    out.set_item("skipped", read.skipped)?;
    out.set_item("error", read.error.map(|e| e.to_string()))?;
    out.set_item("log_end_ns", read.end_ns)?;
    let used = PyDict::new(py);
    for (sensor, topic) in topics {
        used.set_item(sensor, topic)?;
    }
    used.set_item("left_joint", &decode.left_joint)?;
    used.set_item("right_joint", &decode.right_joint)?;
    out.set_item("topics", used)?;
    Ok(out)
}

/// What `wsnav-cli info` prints, as a dict; see `wsnav.info`.
#[pyfunction]
#[pyo3(signature = (path, config, config_origin))]
pub fn _info<'py>(
    py: Python<'py>,
    path: PathBuf,
    config: Option<&Bound<'py, PyDict>>,
    config_origin: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let run = run_config(config, config_origin)?;
    // As the CLI: the sensor mapping needs an opened source; when that fails (ambiguous
    // channels, say) the channels are still listed, with why.
    let (info, problem) = py.detach(move || -> Result<_> {
        match wsnav_io::source::open(&path, &run.topics) {
            Ok(source) => Ok((source.info().clone(), None)),
            Err(
                e @ (wsnav_io::Error::AmbiguousSensor { .. }
                | wsnav_io::Error::UnknownTopic { .. }
                | wsnav_io::Error::UnsupportedChannel { .. }),
            ) => Ok((wsnav_io::source::info(&path)?, Some(e.to_string()))),
            Err(e) => Err(e.into()),
        }
    })?;
    let d = PyDict::new(py);
    d.set_item("file", info.file.display().to_string())?;
    d.set_item("size_bytes", info.file_size)?;
    d.set_item("profile", info.profile.as_deref())?;
    d.set_item("library", info.library.as_deref())?;
    d.set_item("indexed", info.indexed)?;
    d.set_item("summary_problem", info.summary_problem.as_deref())?;
    d.set_item("compressions", info.compressions.clone())?;
    d.set_item("message_count", info.message_count)?;
    d.set_item("start_log_time_ns", info.start_log_time_ns)?;
    d.set_item("end_log_time_ns", info.end_log_time_ns)?;
    d.set_item("duration_s", info.duration_s())?;
    let channels = pyo3::types::PyList::empty(py);
    for c in &info.channels {
        let ch = PyDict::new(py);
        ch.set_item("id", c.id)?;
        ch.set_item("topic", &c.topic)?;
        ch.set_item("type", &c.schema_name)?;
        ch.set_item("schema_encoding", &c.schema_encoding)?;
        ch.set_item("encoding", &c.message_encoding)?;
        ch.set_item("messages", c.message_count)?;
        ch.set_item("first_log_time_ns", c.first_log_time_ns)?;
        ch.set_item("last_log_time_ns", c.last_log_time_ns)?;
        ch.set_item("rate_hz", c.rate_hz())?;
        ch.set_item("sensor", c.sensor.map(Sensor::name))?;
        channels.append(ch)?;
    }
    d.set_item("channels", channels)?;
    let missing: Vec<&str> =
        Sensor::ALL.iter().filter(|s| info.channel_of(**s).is_none()).map(|s| s.name()).collect();
    d.set_item("sensors_without_channel", missing)?;
    d.set_item("mapping_problem", problem)?;
    d.set_item("scan_error", info.scan_error.as_deref())?;
    Ok(d)
}
