//! Drives as numpy arrays per sensor stream: from the simulator, from MCAP logs (`wsnav-io`'s
//! `McapSource`, the one decoder), and back to one stamp-ordered measurement stream.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use wsnav_core::Tuning;
use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssSpeed, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_io::{McapSource, OpenOptions, Sensor, SourceEvent};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{self as sim, Scenario, SimConfig};

use crate::config::run_config;
use crate::error::{BindingError, Kind, Result};

/// What the two wheel columns hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WheelKind {
    /// Cumulative angles (rad).
    Angle,
    /// Angular rates (rad/s).
    Rate,
    /// Speeds over ground (m/s), divided by the nominal radius at run time
    /// ([`WheelSample::Speeds`]).
    SpeedMps,
}

impl WheelKind {
    /// The Python spelling.
    pub fn name(self) -> &'static str {
        match self {
            Self::Angle => "angle_rad",
            Self::Rate => "rate_radps",
            Self::SpeedMps => "speed_mps",
        }
    }

    /// Parse [`WheelKind::name`].
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "angle_rad" => Ok(Self::Angle),
            "rate_radps" => Ok(Self::Rate),
            "speed_mps" => Ok(Self::SpeedMps),
            _ => Err(BindingError::input(format!(
                "wheel_kind must be \"angle_rad\", \"rate_radps\" or \"speed_mps\", not {name:?}"
            ))),
        }
    }
}

/// Borrowed sensor streams, each sorted by stamp (checked on the Python side).
#[derive(Clone, Copy, Debug)]
pub struct Streams<'a> {
    pub wheel_stamp_ns: &'a [i64],
    pub wheel_left: &'a [f64],
    pub wheel_right: &'a [f64],
    pub wheel_kind: WheelKind,
    pub fix_stamp_ns: &'a [i64],
    pub fix_lat_deg: &'a [f64],
    pub fix_lon_deg: &'a [f64],
    pub fix_alt_m: &'a [f64],
    pub fix_sigma_east_m: &'a [f64],
    pub fix_sigma_north_m: &'a [f64],
    pub velocity_stamp_ns: &'a [i64],
    pub velocity_east_mps: &'a [f64],
    pub velocity_north_mps: &'a [f64],
    pub velocity_sigma_mps: &'a [f64],
    /// GNSS speeds without a course (a body-frame velocity's magnitude).
    pub speed_stamp_ns: &'a [i64],
    pub speed_mps: &'a [f64],
    pub speed_sigma_mps: &'a [f64],
    pub gyro_stamp_ns: &'a [i64],
    pub gyro_yaw_rate_radps: &'a [f64],
}

/// Stream indices in the tie order of equal stamps (the simulator's emission order).
const WHEELS: usize = 0;
const GYRO: usize = 1;
const FIX: usize = 2;
const VELOCITY: usize = 3;
const SPEED: usize = 4;
const STREAMS: usize = 5;

fn same_len(name: &str, stamps: usize, columns: &[(&str, usize)]) -> Result<()> {
    for (column, len) in columns {
        if *len != stamps {
            return Err(BindingError::input(format!(
                "{column} has {len} values but {name}_stamp_ns has {stamps}"
            )));
        }
    }
    Ok(())
}

impl Streams<'_> {
    /// Check that every column has its stream's length.
    pub fn validate(&self) -> Result<()> {
        same_len(
            "wheel",
            self.wheel_stamp_ns.len(),
            &[("wheel_left", self.wheel_left.len()), ("wheel_right", self.wheel_right.len())],
        )?;
        same_len(
            "fix",
            self.fix_stamp_ns.len(),
            &[
                ("fix_lat_deg", self.fix_lat_deg.len()),
                ("fix_lon_deg", self.fix_lon_deg.len()),
                ("fix_alt_m", self.fix_alt_m.len()),
                ("fix_sigma_east_m", self.fix_sigma_east_m.len()),
                ("fix_sigma_north_m", self.fix_sigma_north_m.len()),
            ],
        )?;
        same_len(
            "velocity",
            self.velocity_stamp_ns.len(),
            &[
                ("velocity_east_mps", self.velocity_east_mps.len()),
                ("velocity_north_mps", self.velocity_north_mps.len()),
                ("velocity_sigma_mps", self.velocity_sigma_mps.len()),
            ],
        )?;
        same_len(
            "speed",
            self.speed_stamp_ns.len(),
            &[("speed_mps", self.speed_mps.len()), ("speed_sigma_mps", self.speed_sigma_mps.len())],
        )?;
        same_len("gyro", self.gyro_stamp_ns.len(), &[("gyro_yaw_rate_radps", self.gyro_yaw_rate_radps.len())])
    }

    fn stamps(&self, stream: usize) -> &[i64] {
        match stream {
            WHEELS => self.wheel_stamp_ns,
            GYRO => self.gyro_stamp_ns,
            FIX => self.fix_stamp_ns,
            VELOCITY => self.velocity_stamp_ns,
            SPEED => self.speed_stamp_ns,
            _ => &[],
        }
    }

    /// Earliest and latest sensor stamps (ns), as the CLI's `--gnss-outage` counts from.
    pub fn span(&self) -> Option<(i64, i64)> {
        let firsts = (0..STREAMS).filter_map(|s| self.stamps(s).first().copied());
        let lasts = (0..STREAMS).filter_map(|s| self.stamps(s).last().copied());
        Some((firsts.min()?, lasts.max()?))
    }

    fn measurement(&self, stream: usize, i: usize) -> Stamped<Measurement> {
        let value = match stream {
            WHEELS => {
                let (l, r) = (self.wheel_left[i], self.wheel_right[i]);
                Measurement::Wheels(match self.wheel_kind {
                    WheelKind::Angle => WheelSample::Angles { left_rad: l, right_rad: r },
                    WheelKind::Rate => WheelSample::Rates { left_radps: l, right_radps: r },
                    WheelKind::SpeedMps => WheelSample::Speeds { left_mps: l, right_mps: r },
                })
            }
            GYRO => Measurement::Gyro { yaw_rate_radps: self.gyro_yaw_rate_radps[i] },
            FIX => Measurement::GnssFix(GnssFix {
                position: Geodetic {
                    lat_deg: self.fix_lat_deg[i],
                    lon_deg: self.fix_lon_deg[i],
                    alt_m: self.fix_alt_m[i],
                },
                sigma_east_m: self.fix_sigma_east_m[i],
                sigma_north_m: self.fix_sigma_north_m[i],
            }),
            VELOCITY => Measurement::GnssVelocity(GnssVelocity {
                east_mps: self.velocity_east_mps[i],
                north_mps: self.velocity_north_mps[i],
                sigma_mps: self.velocity_sigma_mps[i],
            }),
            _ => Measurement::GnssSpeed(GnssSpeed {
                speed_mps: self.speed_mps[i],
                sigma_mps: self.speed_sigma_mps[i],
            }),
        };
        Stamped { stamp_ns: self.stamps(stream)[i], value }
    }

    /// All measurements merged by stamp; equal stamps in the order wheels, gyro, fix, velocity.
    /// Call [`Streams::validate`] first.
    pub fn merged(&self) -> Merged<'_> {
        Merged { streams: *self, next: [0; STREAMS] }
    }
}

/// See [`Streams::merged`].
#[derive(Debug)]
pub struct Merged<'a> {
    streams: Streams<'a>,
    next: [usize; STREAMS],
}

impl Iterator for Merged<'_> {
    type Item = Stamped<Measurement>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut best: Option<(i64, usize)> = None;
        for stream in 0..STREAMS {
            if let Some(&t) = self.streams.stamps(stream).get(self.next[stream])
                && best.is_none_or(|(bt, _)| t < bt)
            {
                best = Some((t, stream));
            }
        }
        let (_, stream) = best?;
        let m = self.streams.measurement(stream, self.next[stream]);
        self.next[stream] += 1;
        Some(m)
    }
}

/// Streams in owned vectors, as read or simulated.
#[derive(Clone, Debug, Default)]
pub struct OwnedStreams {
    pub wheel_stamp_ns: Vec<i64>,
    pub wheel_left: Vec<f64>,
    pub wheel_right: Vec<f64>,
    pub wheel_kinds: [bool; 3],
    pub fix_stamp_ns: Vec<i64>,
    pub fix_lat_deg: Vec<f64>,
    pub fix_lon_deg: Vec<f64>,
    pub fix_alt_m: Vec<f64>,
    pub fix_sigma_east_m: Vec<f64>,
    pub fix_sigma_north_m: Vec<f64>,
    pub velocity_stamp_ns: Vec<i64>,
    pub velocity_east_mps: Vec<f64>,
    pub velocity_north_mps: Vec<f64>,
    pub velocity_sigma_mps: Vec<f64>,
    pub speed_stamp_ns: Vec<i64>,
    pub speed_mps: Vec<f64>,
    pub speed_sigma_mps: Vec<f64>,
    pub gyro_stamp_ns: Vec<i64>,
    pub gyro_yaw_rate_radps: Vec<f64>,
}

impl OwnedStreams {
    /// Append a measurement to its stream; the wheel kind is the sample's.
    pub fn push(&mut self, m: &Stamped<Measurement>) {
        match m.value {
            Measurement::Wheels(w) => {
                self.wheel_stamp_ns.push(m.stamp_ns);
                let (l, r, kind) = match w {
                    WheelSample::Angles { left_rad, right_rad } => (left_rad, right_rad, 0),
                    WheelSample::Rates { left_radps, right_radps } => (left_radps, right_radps, 1),
                    WheelSample::Speeds { left_mps, right_mps } => (left_mps, right_mps, 2),
                };
                self.wheel_left.push(l);
                self.wheel_right.push(r);
                self.wheel_kinds[kind] = true;
            }
            Measurement::Gyro { yaw_rate_radps } => {
                self.gyro_stamp_ns.push(m.stamp_ns);
                self.gyro_yaw_rate_radps.push(yaw_rate_radps);
            }
            Measurement::GnssFix(f) => {
                self.fix_stamp_ns.push(m.stamp_ns);
                self.fix_lat_deg.push(f.position.lat_deg);
                self.fix_lon_deg.push(f.position.lon_deg);
                self.fix_alt_m.push(f.position.alt_m);
                self.fix_sigma_east_m.push(f.sigma_east_m);
                self.fix_sigma_north_m.push(f.sigma_north_m);
            }
            Measurement::GnssVelocity(v) => {
                self.velocity_stamp_ns.push(m.stamp_ns);
                self.velocity_east_mps.push(v.east_mps);
                self.velocity_north_mps.push(v.north_mps);
                self.velocity_sigma_mps.push(v.sigma_mps);
            }
            Measurement::GnssSpeed(v) => {
                self.speed_stamp_ns.push(m.stamp_ns);
                self.speed_mps.push(v.speed_mps);
                self.speed_sigma_mps.push(v.sigma_mps);
            }
        }
    }

    /// The one wheel kind of the stream.
    pub fn wheel_kind(&self) -> Result<WheelKind> {
        match self.wheel_kinds {
            [_, false, false] => Ok(WheelKind::Angle),
            [false, true, false] => Ok(WheelKind::Rate),
            [false, false, true] => Ok(WheelKind::SpeedMps),
            _ => Err(BindingError {
                kind: Kind::Mcap,
                message: "wheel samples mix positions and velocities; set input.wheel_field".into(),
            }),
        }
    }

    /// Move the streams into `dict` as numpy arrays.
    pub fn into_dict(self, dict: &Bound<'_, PyDict>) -> PyResult<()> {
        let py = dict.py();
        let kind = self.wheel_kind()?;
        dict.set_item("wheel_kind", kind.name())?;
        let ints = [
            ("wheel_stamp_ns", self.wheel_stamp_ns),
            ("fix_stamp_ns", self.fix_stamp_ns),
            ("velocity_stamp_ns", self.velocity_stamp_ns),
            ("speed_stamp_ns", self.speed_stamp_ns),
            ("gyro_stamp_ns", self.gyro_stamp_ns),
        ];
        for (k, v) in ints {
            dict.set_item(k, PyArray1::from_vec(py, v))?;
        }
        let floats = [
            ("wheel_left", self.wheel_left),
            ("wheel_right", self.wheel_right),
            ("fix_lat_deg", self.fix_lat_deg),
            ("fix_lon_deg", self.fix_lon_deg),
            ("fix_alt_m", self.fix_alt_m),
            ("fix_sigma_east_m", self.fix_sigma_east_m),
            ("fix_sigma_north_m", self.fix_sigma_north_m),
            ("velocity_east_mps", self.velocity_east_mps),
            ("velocity_north_mps", self.velocity_north_mps),
            ("velocity_sigma_mps", self.velocity_sigma_mps),
            ("speed_mps", self.speed_mps),
            ("speed_sigma_mps", self.speed_sigma_mps),
            ("gyro_yaw_rate_radps", self.gyro_yaw_rate_radps),
        ];
        for (k, v) in floats {
            dict.set_item(k, PyArray1::from_vec(py, v))?;
        }
        Ok(())
    }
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
    /// Take the stream arrays out of `dict` (keys as [`OwnedStreams::into_dict`] writes them).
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

/// The simulator configuration of the Python arguments (`None`: the scenario's default).
pub fn sim_config(
    scenario: &str,
    seed: u64,
    duration_s: Option<f64>,
    wheel_rate_hz: Option<f64>,
    ticks_per_rev: Option<u32>,
    gnss_rate_hz: Option<f64>,
) -> Result<SimConfig> {
    let names: Vec<&str> = Scenario::ALL.iter().map(Scenario::name).collect();
    let scenario = Scenario::from_name(scenario)
        .ok_or_else(|| BindingError::input(format!("scenario must be one of {names:?}, not {scenario:?}")))?;
    let mut c = SimConfig::new(scenario, seed);
    if let Some(d) = duration_s {
        c.duration_s = d;
    }
    if let Some(r) = wheel_rate_hz {
        c.wheel_rate_hz = r;
    }
    if let Some(t) = ticks_per_rev {
        c.ticks_per_rev = t;
    }
    if let Some(r) = gnss_rate_hz {
        c.gnss_rate_hz = r;
    }
    c.validate().map_err(|e| BindingError { kind: Kind::Input, message: e.to_string() })?;
    Ok(c)
}

/// A truth column: its key and its field.
type Column = (&'static str, fn(&sim::TruthSample) -> f64);

/// Simulate a drive; see `wsnav.simulate`.
#[pyfunction]
#[pyo3(signature = (scenario, seed, duration_s, wheel_rate_hz, ticks_per_rev, gnss_rate_hz, puncture=None, tyre_change=None))]
#[allow(clippy::too_many_arguments)]
pub fn _simulate<'py>(
    py: Python<'py>,
    scenario: &str,
    seed: u64,
    duration_s: Option<f64>,
    wheel_rate_hz: Option<f64>,
    ticks_per_rev: Option<u32>,
    gnss_rate_hz: Option<f64>,
    puncture: Option<(String, f64, f64, f64)>,
    tyre_change: Option<(String, f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut config = sim_config(scenario, seed, duration_s, wheel_rate_hz, ticks_per_rev, gnss_rate_hz)?;
    let wheel = |name: &str, what: &str| match name {
        "left" => Ok(sim::RearWheel::Left),
        "right" => Ok(sim::RearWheel::Right),
        "both" => Ok(sim::RearWheel::Both),
        _ => Err(BindingError::input(format!(
            "{what}: wheel must be \"left\", \"right\" or \"both\", not {name:?}"
        ))),
    };
    if let Some((w, start_s, duration_s, drop_m)) = puncture {
        let wheel = wheel(&w, "puncture")?;
        config.tyres.puncture = Some(sim::Puncture { wheel, start_s, duration_s, drop_m });
    }
    if let Some((w, at_s, step_m)) = tyre_change {
        let wheel = wheel(&w, "tyre_change")?;
        config.tyres.change = Some(sim::TyreChange { wheel, at_s, step_m });
    }
    config.validate().map_err(|e| BindingError { kind: Kind::Input, message: e.to_string() })?;
    let (streams, drive) = py.detach(move || -> Result<_> {
        let drive =
            sim::simulate(config).map_err(|e| BindingError { kind: Kind::Input, message: e.to_string() })?;
        let mut streams = OwnedStreams::default();
        for m in &drive.measurements {
            streams.push(m);
        }
        Ok((streams, drive))
    })?;
    let out = PyDict::new(py);
    streams.into_dict(&out)?;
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
    let (streams, skipped, error, topics) = py.detach(move || -> Result<_> {
        let options = OpenOptions::new().prefetch(prefetch);
        let source = McapSource::open_with(&path, &run.topics, &options)?;
        // What auto-detection (or the config) chose: topic per sensor.
        let topics: Vec<(&'static str, Option<String>)> =
            Sensor::ALL.iter().map(|s| (s.name(), source.topic_of(*s).map(str::to_owned))).collect();
        let mut streams = OwnedStreams::default();
        let mut skipped = Vec::new();
        let mut error = None;
        for event in source {
            match event {
                Ok(SourceEvent::Measurement(item)) => streams.push(&item.measurement),
                Ok(SourceEvent::Skipped(s)) => {
                    skipped.push(format!("{} message {}: {}", s.topic, s.index, s.reason));
                }
                Err(e) => {
                    error = Some(e.to_string());
                    break;
                }
            }
        }
        Ok((streams, skipped, error, topics))
    })?;
    let out = PyDict::new(py);
    streams.into_dict(&out)?;
    out.set_item("skipped", skipped)?;
    out.set_item("error", error)?;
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
