//! The batch loop: a drive through `wsnav_core::session::Session` with the GIL released, and the
//! reference loop (`wsnav_sim::study::run_study`) the tests and benchmarks compare it with.

use std::path::PathBuf;
use std::time::Instant;

use nalgebra::Vector3;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use wsnav_core::filter::{Estimate, Stats};
use wsnav_core::geo::{self, EnuFrame, Geodetic};
use wsnav_core::metrics::{GnssOutage, OutageMetrics, OutageTracker, Pose, PoseError};
use wsnav_core::session::{
    FilterKind, MEASUREMENT_KINDS, Reference, Session, SessionOptions, StateSnapshot, Step, Summary, Truth,
};
use wsnav_core::tyre::{TyreConfig, TyreEvent};
use wsnav_core::{Calibration, Tuning};
use wsnav_io::config::RunConfig;
use wsnav_sim::study::{self, filter_config_for};

use crate::config::run_config;
use crate::drive::{Held, optional_array, sim_config};
use crate::error::{BindingError, Result};

/// The filter kind of a Python name.
pub fn filter_kind(name: &str) -> Result<FilterKind> {
    FilterKind::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = FilterKind::ALL.iter().map(|k| k.name()).collect();
        BindingError::input(format!("filter must be one of {names:?}, not {name:?}"))
    })
}

/// Estimates as columns.
#[derive(Debug, Default)]
pub struct Columns {
    stamp_ns: Vec<i64>,
    lat_deg: Vec<f64>,
    lon_deg: Vec<f64>,
    east_m: Vec<f64>,
    north_m: Vec<f64>,
    yaw_rad: Vec<f64>,
    speed_mps: Vec<f64>,
    yaw_rate_radps: Vec<f64>,
    radius_left_m: Vec<f64>,
    radius_right_m: Vec<f64>,
    gyro_scale: Vec<f64>,
    gyro_bias_radps: Vec<f64>,
    gnss_used: Vec<bool>,
    state: Vec<f64>,
    covariance_diagonal: Vec<f64>,
    state_len: usize,
    state_names: &'static [&'static str],
}

impl Columns {
    /// Append an estimate with its geodetic position and full state.
    pub fn push(&mut self, e: &Estimate, position: &Geodetic, state: &StateSnapshot) {
        self.stamp_ns.push(e.stamp_ns);
        self.lat_deg.push(position.lat_deg);
        self.lon_deg.push(position.lon_deg);
        self.east_m.push(e.east_m);
        self.north_m.push(e.north_m);
        self.yaw_rad.push(e.yaw_rad);
        self.speed_mps.push(e.speed_mps);
        self.yaw_rate_radps.push(e.yaw_rate_radps);
        self.radius_left_m.push(e.radius_left_m);
        self.radius_right_m.push(e.radius_right_m);
        self.gyro_scale.push(e.gyro_scale.unwrap_or(f64::NAN));
        self.gyro_bias_radps.push(e.gyro_bias_radps.unwrap_or(f64::NAN));
        self.gnss_used.push(e.gnss_used);
        self.state_len = state.state().len();
        self.state_names = e.state_names;
        self.state.extend_from_slice(state.state());
        self.covariance_diagonal.extend_from_slice(state.variances());
    }

    fn into_dict(self, out: &Bound<'_, PyDict>, state_len: usize, state_names: &[&str]) -> PyResult<()> {
        let py = out.py();
        let n = self.stamp_ns.len();
        out.set_item("stamp_ns", PyArray1::from_vec(py, self.stamp_ns))?;
        let floats = [
            ("lat_deg", self.lat_deg),
            ("lon_deg", self.lon_deg),
            ("east_m", self.east_m),
            ("north_m", self.north_m),
            ("yaw_rad", self.yaw_rad),
            ("speed_mps", self.speed_mps),
            ("yaw_rate_radps", self.yaw_rate_radps),
            ("radius_left_m", self.radius_left_m),
            ("radius_right_m", self.radius_right_m),
            ("gyro_scale", self.gyro_scale),
            ("gyro_bias_radps", self.gyro_bias_radps),
        ];
        for (k, v) in floats {
            out.set_item(k, PyArray1::from_vec(py, v))?;
        }
        out.set_item("gnss_used", PyArray1::from_vec(py, self.gnss_used))?;
        let matrix = |v: Vec<f64>| {
            Array2::from_shape_vec((n, state_len), v)
                .map_err(|e| BindingError { kind: crate::error::Kind::Numerical, message: e.to_string() })
        };
        out.set_item("state", matrix(self.state)?.into_pyarray(py))?;
        out.set_item("covariance_diagonal", matrix(self.covariance_diagonal)?.into_pyarray(py))?;
        out.set_item("state_names", state_names.to_vec())?;
        Ok(())
    }
}

/// The paper's table as a dict (None when the outage was never seen).
pub fn metrics_dict(py: Python<'_>, m: Option<OutageMetrics>) -> PyResult<Option<Bound<'_, PyDict>>> {
    let Some(m) = m else { return Ok(None) };
    let d = PyDict::new(py);
    for (name, value) in m.fields() {
        d.set_item(name, value)?;
    }
    Ok(Some(d))
}

/// The filter's counters as a dict.
pub fn stats_dict<'py>(py: Python<'py>, s: &Stats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, value) in s.fields() {
        // Counters as Python ints, statistics as floats (None before the first update).
        if name.starts_with("last_") {
            d.set_item(name, value.is_finite().then_some(value))?;
        } else {
            d.set_item(name, value as u64)?;
        }
    }
    Ok(d)
}

fn errors_dict<'py>(py: Python<'py>, errors: &[PoseError]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("stamp_ns", PyArray1::from_iter(py, errors.iter().map(|e| e.stamp_ns)))?;
    d.set_item("position_m", PyArray1::from_iter(py, errors.iter().map(|e| e.position_m)))?;
    d.set_item("heading_rad", PyArray1::from_iter(py, errors.iter().map(|e| e.heading_rad)))?;
    Ok(d)
}

struct RunOutput {
    columns: Columns,
    /// In a smoothed run, the forward pass's columns (`columns` are then the smoothed ones), or
    /// why smoothing failed.
    forward: Option<std::result::Result<Columns, wsnav_core::Error>>,
    /// Tyre events (with `tyre_events`).
    events: Option<Vec<TyreEvent>>,
    errors: Vec<PoseError>,
    summary: Summary,
    /// GNSS fixes refused at latitude 0, longitude 0 exactly (counted in `summary.refused` too):
    /// how many, and the first one's stamp.
    null_island: (u64, Option<i64>),
    /// Refusals per kind besides those: how many, the first one's stamp and why.
    refused: [(u64, Option<(i64, wsnav_core::Error)>); 4],
    /// The ENU origin of the first output (the CSV's origin line).
    output_origin: Option<Geodetic>,
    elapsed_s: f64,
}

/// A calibration as a dict: the fields of its JSON form (`wsnav_io::calibration`), so that it
/// can be handed back to `run(calibration=...)`, and the 1-sigma of each state beside them.
fn calibration_dict<'py>(py: Python<'py>, c: Option<&Calibration>) -> PyResult<Option<Bound<'py, PyDict>>> {
    let Some(c) = c else { return Ok(None) };
    let d = PyDict::new(py);
    let cov = c.radius_covariance_m2;
    d.set_item("vehicle", c.vehicle.as_str())?;
    d.set_item("stamp_ns", c.stamp_ns)?;
    d.set_item("radius_right_m", c.radius_right_m)?;
    d.set_item("radius_left_m", c.radius_left_m)?;
    d.set_item("radius_covariance_m2", cov.iter().map(|r| r.to_vec()).collect::<Vec<_>>())?;
    d.set_item("radius_right_sigma_m", cov[0][0].max(0.0).sqrt())?;
    d.set_item("radius_left_sigma_m", cov[1][1].max(0.0).sqrt())?;
    match &c.gyro {
        Some(g) => {
            let gd = PyDict::new(py);
            let gc = g.state_covariance;
            gd.set_item("scale", g.scale)?;
            gd.set_item("bias_radps", g.bias_radps)?;
            gd.set_item("state_covariance", gc.iter().map(|r| r.to_vec()).collect::<Vec<_>>())?;
            let (scale_sigma, bias_sigma_radps) = g.scale_and_bias_sigmas();
            gd.set_item("scale_sigma", scale_sigma)?;
            gd.set_item("bias_sigma_radps", bias_sigma_radps)?;
            gd.set_item("inv_scale_sigma", gc[0][0].max(0.0).sqrt())?;
            gd.set_item("bias_over_scale_sigma_radps", gc[1][1].max(0.0).sqrt())?;
            d.set_item("gyro", gd)?;
        }
        None => d.set_item("gyro", py.None())?,
    }
    Ok(Some(d))
}

/// The calibration a run starts from: JSON text (a dict from Python) or a file.
fn warm_start(json: Option<&str>, path: Option<PathBuf>) -> Result<Option<Calibration>> {
    match (json, path) {
        (Some(text), _) => wsnav_io::calibration::from_json(text)
            .map(Some)
            .map_err(|e| BindingError::input(format!("calibration: {e}"))),
        (None, Some(p)) => wsnav_io::calibration::read(&p)
            .map(Some)
            .map_err(|e| BindingError::input(format!("calibration: {e}"))),
        (None, None) => Ok(None),
    }
}

fn outage_from(span: Option<(i64, i64)>, gnss_outage_s: Option<(f64, f64)>) -> Result<Option<GnssOutage>> {
    let Some((start_s, end_s)) = gnss_outage_s else { return Ok(None) };
    let (first, last) =
        span.ok_or_else(|| BindingError::input("gnss_outage_s: the drive has no measurements"))?;
    GnssOutage::within_log(first, last, start_s, end_s).map(Some).map_err(|e| {
        let mut message = e.to_string();
        if !message.contains("spans") {
            // Every refusal names the drive's span, so the fix is plain.
            let span_s = (last - first) as f64 * 1e-9;
            message = format!(
                "{message} ({start_s}, {end_s}) on a drive that spans 0..{span_s:.1} s from its first stamp"
            );
        }
        BindingError::input(message).context("gnss_outage_s")
    })
}

fn output_config(
    config: Option<&Bound<'_, PyDict>>,
    origin: &str,
    output_rate_hz: Option<f64>,
) -> Result<RunConfig> {
    let mut run = run_config(config, origin)?;
    if let Some(r) = output_rate_hz {
        if !(r.is_finite() && r > 0.0 && r <= 10_000.0) {
            return Err(BindingError::input(format!("output_rate_hz must be in (0, 10000], not {r}")));
        }
        run.output_rate_hz = r;
    }
    Ok(run)
}

/// Run a filter over a drive's streams; see `wsnav.run`.
#[pyfunction]
#[pyo3(signature = (streams, filter, config, config_origin, gnss_outage_s, output_rate_hz, reference, calibration_json=None, calibration_path=None, smooth=false, tyre_events=false))]
#[allow(clippy::too_many_arguments)]
pub fn _run<'py>(
    py: Python<'py>,
    streams: &Bound<'py, PyDict>,
    filter: &str,
    config: Option<&Bound<'py, PyDict>>,
    config_origin: &str,
    gnss_outage_s: Option<(f64, f64)>,
    output_rate_hz: Option<f64>,
    reference: &str,
    calibration_json: Option<&str>,
    calibration_path: Option<PathBuf>,
    smooth: bool,
    tyre_events: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = filter_kind(filter)?;
    let run = output_config(config, config_origin, output_rate_hz)?;
    let warm = warm_start(calibration_json, calibration_path)?;
    let held = Held::from_dict(streams)?;
    let s = held.streams()?;
    let truth_stamp = optional_array::<i64>(streams, "truth_stamp_ns")?;
    let truth_cols = ["truth_east_m", "truth_north_m", "truth_yaw_rad"]
        .iter()
        .map(|k| optional_array::<f64>(streams, k))
        .collect::<Result<Vec<_>>>()?;
    let reference = match reference {
        "gnss" => Reference::Gnss,
        "truth" => Reference::Truth,
        _ => {
            return Err(BindingError::input(format!(
                "reference must be \"gnss\" or \"truth\", not {reference:?}"
            ))
            .into());
        }
    };
    let truth: Option<(&[i64], [&[f64]; 3])> = match (&truth_stamp, &truth_cols[..]) {
        (Some(t), [Some(e), Some(n), Some(y)]) => {
            let t = t.as_slice().map_err(|e| BindingError::input(e.to_string()))?;
            let cols = [slice(e, "truth_east_m")?, slice(n, "truth_north_m")?, slice(y, "truth_yaw_rad")?];
            for (k, c) in ["truth_east_m", "truth_north_m", "truth_yaw_rad"].iter().zip(cols) {
                if c.len() != t.len() {
                    return Err(BindingError::input(format!(
                        "{k} has {} values but truth_stamp_ns has {}",
                        c.len(),
                        t.len()
                    ))
                    .into());
                }
            }
            Some((t, cols))
        }
        _ => None,
    };
    if reference == Reference::Truth && truth.is_none() {
        return Err(BindingError::input(
            "reference=\"truth\" needs truth_stamp_ns, truth_east_m, truth_north_m and truth_yaw_rad",
        )
        .into());
    }
    let geodetic_cols = ["truth_lat_deg", "truth_lon_deg", "truth_alt_m"]
        .iter()
        .map(|k| optional_array::<f64>(streams, k))
        .collect::<Result<Vec<_>>>()?;
    let geodetic_truth: Option<[&[f64]; 3]> = match (truth, &geodetic_cols[..]) {
        (Some((t, _)), [Some(a), Some(b), Some(c)]) => {
            let cols = [slice(a, "truth_lat_deg")?, slice(b, "truth_lon_deg")?, slice(c, "truth_alt_m")?];
            cols.iter().all(|c| c.len() == t.len()).then_some(cols)
        }
        _ => None,
    };
    // Truth east/north are in the frame of the configured origin.
    // Geodetic truth (truth_lat_deg / _lon_deg / _alt_m beside them) needs no frame.
    let truth_frame = match (truth, run.filter.origin) {
        (Some(_), Some(o)) => Some(EnuFrame::new(o)),
        (Some(_), None) if reference == Reference::Truth && geodetic_truth.is_none() => {
            return Err(BindingError::input(
                "truth_east_m / truth_north_m need the ENU origin they are in: set config origin",
            )
            .into());
        }
        _ => None,
    };
    let outage = outage_from(s.span(), gnss_outage_s)?;
    let options =
        SessionOptions { outage, output_period_ns: run.output_period_ns(), reference, warm_start: warm };
    let mut session = Session::new(kind, run.filter, options).map_err(|e| {
        let e = BindingError::from(e);
        match warm {
            Some(c) => e.context(&format!(
                "calibration of vehicle '{}' (config vehicle.id '{}')",
                c.vehicle, run.filter.vehicle.id
            )),
            None => e,
        }
    })?;
    if smooth {
        session.enable_smoothing();
    }
    if tyre_events {
        session.enable_tyre_monitor(TyreConfig::default());
    }
    let out = py.detach(move || {
        let start = Instant::now();
        let mut columns = Columns::default();
        let mut errors = Vec::new();
        let mut events = tyre_events.then(Vec::new);
        // Geodetic truth where the drive has it (simulated drives), else east/north in the
        // configured origin's frame.
        let usable = geodetic_truth.is_some() || truth_frame.is_some();
        let poses = truth.filter(|_| usable).into_iter().flat_map(move |(t, [e, n, y])| {
            (0..t.len()).map(move |i| Truth {
                stamp_ns: t[i],
                position: match (geodetic_truth, &truth_frame) {
                    (Some([lat, lon, alt]), _) => {
                        Geodetic { lat_deg: lat[i], lon_deg: lon[i], alt_m: alt[i] }
                    }
                    (None, Some(frame)) => frame.geodetic_from_enu(&Vector3::new(e[i], n[i], 0.0)),
                    (None, None) => Geodetic { lat_deg: f64::NAN, lon_deg: f64::NAN, alt_m: f64::NAN },
                },
                yaw_rad: y[i],
            })
        });
        let mut poses = poses.peekable();
        let mut null_island = (0, None);
        let mut refused = [(0, None); 4];
        let mut output_origin = None;
        let mut step = Step::default();
        for m in s.merged() {
            session.push_with_truth(&m, &mut step, &mut poses, |e| errors.push(e));
            if let Some(o) = step.output {
                output_origin.get_or_insert(o.origin);
                columns.push(&o.estimate, &o.position, &o.state);
            }
            if let Some(events) = events.as_mut() {
                events.extend(step.tyre_events.iter().copied());
            }
            match step.refused {
                Some(wsnav_core::Error::NullIsland) => {
                    null_island.0 += 1;
                    null_island.1.get_or_insert(m.stamp_ns);
                }
                Some(e) => {
                    let r = &mut refused[usize::from(m.value.rank())];
                    r.0 += 1;
                    r.1.get_or_insert((m.stamp_ns, e));
                }
                None => {}
            }
            errors.extend(step.error);
        }
        let forward = smooth.then(|| {
            session.smooth().map(|s| {
                let mut smoothed = Columns::default();
                for o in &s.outputs {
                    smoothed.push(&o.estimate, &o.position, &o.state);
                }
                core::mem::replace(&mut columns, smoothed)
            })
        });
        RunOutput {
            columns,
            forward,
            events,
            errors,
            summary: session.summary(),
            null_island,
            refused,
            output_origin,
            elapsed_s: start.elapsed().as_secs_f64(),
        }
    });
    drop(held);
    result_dict(py, kind, out)
}

/// A tyre event as a dict: the fields of `run --events` (`wsnav_io::events`).
fn event_dict<'py>(py: Python<'py>, filter: &str, e: &TyreEvent) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let num = |v: f64| v.is_finite().then_some(v);
    d.set_item("stamp_ns", e.stamp_ns)?;
    d.set_item("kind", e.kind.name())?;
    d.set_item("wheel", e.wheel.map(wsnav_core::tyre::Wheel::name))?;
    d.set_item("radius_change_m", num(e.radius_change_m()))?;
    d.set_item("sigma_m", num(e.sigma_m))?;
    d.set_item("baseline_radius_m", num(e.baseline_m))?;
    d.set_item("filter", filter)?;
    Ok(d)
}

fn result_dict(py: Python<'_>, kind: FilterKind, out: RunOutput) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    let names = kind.state_names();
    out.columns.into_dict(&d, names.len(), names)?;
    match out.forward {
        Some(Ok(forward)) => {
            let f = PyDict::new(py);
            forward.into_dict(&f, names.len(), names)?;
            d.set_item("forward", f)?;
        }
        Some(Err(e)) => return Err(BindingError::from(e).context("smoothing").into()),
        None => d.set_item("forward", py.None())?,
    }
    let events = PyList::empty(py);
    for e in out.events.iter().flatten() {
        events.append(event_dict(py, kind.name(), e)?)?;
    }
    d.set_item("events", events)?;
    d.set_item("tyre_monitor", out.events.is_some())?;
    let summary = &out.summary;
    d.set_item("filter", kind.name())?;
    d.set_item("metrics", metrics_dict(py, summary.metrics)?)?;
    let stats = stats_dict(py, &summary.stats)?;
    stats.set_item("gnss_withheld", summary.gnss_withheld)?;
    stats.set_item("estimates", summary.estimates)?;
    stats.set_item("refused", summary.refused_total())?;
    let (latency, latency_applied) = summary.gnss_velocity_latency_s;
    stats.set_item("gnss_velocity_latency_s", latency)?;
    stats.set_item("gnss_velocity_latency_applied_s", latency_applied)?;
    let first = summary.refused.iter().filter_map(|r| r.first).min_by_key(|(t, _)| *t);
    stats.set_item("first_refusal", first.map(|(t, e)| format!("measurement at {t} ns: {e}")))?;
    let by_kind = PyDict::new(py);
    for (name, (count, first)) in MEASUREMENT_KINDS.iter().zip(&out.refused) {
        let k = PyDict::new(py);
        k.set_item("count", count)?;
        k.set_item("first_stamp_ns", first.map(|(t, _)| t))?;
        k.set_item("first_error", first.map(|(_, e)| e.to_string()))?;
        by_kind.set_item(*name, k)?;
    }
    stats.set_item("refused_by_kind", by_kind)?;
    stats.set_item("null_island", out.null_island.0)?;
    stats.set_item("null_island_first_stamp_ns", out.null_island.1)?;
    d.set_item("stats", stats)?;
    let calibration = PyDict::new(py);
    calibration.set_item("pre_outage", calibration_dict(py, summary.calibration_pre_outage.as_ref())?)?;
    calibration.set_item("post_outage", calibration_dict(py, summary.calibration_post_outage.as_ref())?)?;
    calibration.set_item("final", calibration_dict(py, summary.calibration.as_ref())?)?;
    d.set_item("calibration", calibration)?;
    d.set_item("errors", errors_dict(py, &out.errors)?)?;
    d.set_item("origin", summary.origin.map(|o| (o.lat_deg, o.lon_deg, o.alt_m)))?;
    d.set_item("output_origin", out.output_origin.map(|o| (o.lat_deg, o.lon_deg, o.alt_m)))?;
    d.set_item("outage_ns", summary.outage.map(|o| (o.start_ns, o.end_ns)))?;
    d.set_item("loop_s", out.elapsed_s)?;
    Ok(d)
}

/// The same drive through `wsnav_sim::study::run_study` alone (simulated in Rust, scored
/// against truth, the core's own loop): the reference for the 1e-9 test and the benchmark.
/// `loop_s` is the time of `run_study` only.
#[pyfunction]
#[pyo3(signature = (scenario="garage", seed=0, duration_s=None, filter="wheelspeed", gnss_outage_s=None, output_rate_hz=10.0))]
pub fn _study_reference<'py>(
    py: Python<'py>,
    scenario: &str,
    seed: u64,
    duration_s: Option<f64>,
    filter: &str,
    gnss_outage_s: Option<(f64, f64)>,
    output_rate_hz: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = filter_kind(filter)?;
    let sim = sim_config(scenario, seed, duration_s, None, None, None)?;
    let run = output_config(None, "reference", Some(output_rate_hz))?;
    let result = py.detach(move || -> Result<_> {
        let drive = wsnav_sim::simulate(sim).map_err(BindingError::from)?;
        let config = filter_config_for(&drive.config, Tuning::default());
        let outage = match gnss_outage_s {
            Some((a, b)) => Some(
                study::outage_for(&drive, a, b)
                    .map_err(|e| BindingError::from(e).context("gnss_outage_s"))?,
            ),
            None => None,
        };
        let start = Instant::now();
        let mut results = study::run_study(&drive, &[kind], &config, outage, run.output_period_ns())?;
        let elapsed_s = start.elapsed().as_secs_f64();
        let r = results.pop().ok_or_else(|| BindingError::input("no result"))?;
        let frame = config.origin.map(EnuFrame::new);
        let mut columns = Columns::default();
        for (e, state) in r.estimates.iter().zip(&r.states) {
            let position = frame
                .map_or(Geodetic { lat_deg: f64::NAN, lon_deg: f64::NAN, alt_m: f64::NAN }, |f| {
                    f.geodetic_from_east_north(e.east_m, e.north_m)
                });
            columns.push(e, &position, state);
        }
        Ok(RunOutput {
            columns,
            forward: None,
            events: None,
            errors: r.errors,
            summary: r.summary,
            null_island: (0, None),
            refused: [(0, None); 4],
            output_origin: config.origin,
            elapsed_s,
        })
    })?;
    result_dict(py, kind, result)
}

fn slice<'a>(a: &'a numpy::PyReadonlyArray1<'_, f64>, key: &str) -> Result<&'a [f64]> {
    a.as_slice().map_err(|e| BindingError::input(format!("{key}: {e}")))
}

/// The outage table from explicit estimate and reference series, through the core's
/// `OutageTracker`: estimates up to each reference stamp are pushed before it.
#[pyfunction]
#[pyo3(signature = (stamp_ns, east_m, north_m, yaw_rad, speed_mps, reference_stamp_ns, reference_east_m, reference_north_m, reference_yaw_rad, outage_start_ns, outage_end_ns))]
#[allow(clippy::too_many_arguments)]
pub fn _outage_metrics<'py>(
    py: Python<'py>,
    stamp_ns: numpy::PyReadonlyArray1<'py, i64>,
    east_m: numpy::PyReadonlyArray1<'py, f64>,
    north_m: numpy::PyReadonlyArray1<'py, f64>,
    yaw_rad: numpy::PyReadonlyArray1<'py, f64>,
    speed_mps: numpy::PyReadonlyArray1<'py, f64>,
    reference_stamp_ns: numpy::PyReadonlyArray1<'py, i64>,
    reference_east_m: numpy::PyReadonlyArray1<'py, f64>,
    reference_north_m: numpy::PyReadonlyArray1<'py, f64>,
    reference_yaw_rad: numpy::PyReadonlyArray1<'py, f64>,
    outage_start_ns: i64,
    outage_end_ns: i64,
) -> PyResult<Bound<'py, PyDict>> {
    if outage_end_ns <= outage_start_ns {
        return Err(BindingError::input("outage_s: end must come after start").into());
    }
    let t = stamp_ns.as_slice().map_err(|e| BindingError::input(format!("stamp_ns: {e}")))?;
    let (e, n, y, v) = (
        slice(&east_m, "east_m")?,
        slice(&north_m, "north_m")?,
        slice(&yaw_rad, "yaw_rad")?,
        slice(&speed_mps, "speed_mps")?,
    );
    let rt =
        reference_stamp_ns.as_slice().map_err(|e| BindingError::input(format!("reference_stamp_ns: {e}")))?;
    let (re, rn, ry) = (
        slice(&reference_east_m, "reference_east_m")?,
        slice(&reference_north_m, "reference_north_m")?,
        slice(&reference_yaw_rad, "reference_yaw_rad")?,
    );
    for (k, len) in [("east_m", e.len()), ("north_m", n.len()), ("yaw_rad", y.len()), ("speed_mps", v.len())]
    {
        if len != t.len() {
            return Err(
                BindingError::input(format!("{k} has {len} values but stamp_ns has {}", t.len())).into()
            );
        }
    }
    for (k, len) in
        [("reference_east_m", re.len()), ("reference_north_m", rn.len()), ("reference_yaw_rad", ry.len())]
    {
        if len != rt.len() {
            return Err(BindingError::input(format!(
                "{k} has {len} values but reference_stamp_ns has {}",
                rt.len()
            ))
            .into());
        }
    }
    let mut tracker = OutageTracker::new(GnssOutage { start_ns: outage_start_ns, end_ns: outage_end_ns });
    let mut errors = Vec::new();
    let mut i = 0;
    for j in 0..rt.len() {
        while i < t.len() && t[i] <= rt[j] {
            tracker.push_estimate(Pose { stamp_ns: t[i], east_m: e[i], north_m: n[i], yaw_rad: y[i] }, v[i]);
            i += 1;
        }
        if let Some(err) =
            tracker.push_reference(Pose { stamp_ns: rt[j], east_m: re[j], north_m: rn[j], yaw_rad: ry[j] })
        {
            errors.push(err);
        }
    }
    let d = PyDict::new(py);
    d.set_item("metrics", metrics_dict(py, tracker.metrics())?)?;
    d.set_item("errors", errors_dict(py, &errors)?)?;
    Ok(d)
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
