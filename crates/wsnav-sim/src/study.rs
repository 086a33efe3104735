//! Simulated experiments: run filters over a simulated drive with a GNSS outage and score them
//! against ground truth (paper section 7). The CLI's `demo`, the Python `simulate`/`run` pair and
//! the proof tests all use this. Needs the `sim` feature (std).

use core::f64::consts::TAU;
use std::vec::Vec;

use crate::{Drive, Scenario, SimConfig, TruthSample};
use wsnav_core::error::Result;
use wsnav_core::filter::{Config, Estimate, Stats, Tuning, Vehicle};
use wsnav_core::geo::Geodetic;
use wsnav_core::metrics::{GnssOutage, OutageMetrics, PoseError};
use wsnav_core::session::{
    FilterKind, Reference, Scalar, Session, SessionOptions, StateSnapshot, Step, Summary, Truth,
};
use wsnav_core::smoother::Smoothed;

/// What one filter did over one drive.
#[derive(Clone, Debug)]
pub struct StudyResult {
    /// The filter.
    pub kind: FilterKind,
    /// The outage table against ground truth (None without an outage).
    pub metrics: Option<OutageMetrics>,
    /// The estimate at the end of the drive.
    pub final_estimate: Option<Estimate>,
    /// The estimate just before the outage began (calibration result).
    pub pre_outage_estimate: Option<Estimate>,
    /// Estimates at the output rate.
    pub estimates: Vec<Estimate>,
    /// The full state and covariance diagonal of each estimate.
    pub states: Vec<StateSnapshot>,
    /// Error against truth at every truth sample inside the outage.
    pub errors: Vec<PoseError>,
    /// The filter's counters.
    pub stats: Stats,
    /// Measurements the filter refused.
    pub refused: u64,
    /// The session's summary (all of the above and more).
    pub summary: Summary,
}

/// `base` with the overrides of a `name=value,...` list, as the examples read it from `TUNE=`
/// (experiments): an error names the entry that is not `name=value`, not a tuning field, or not
/// a number.
pub fn tuning_with(mut base: Tuning, spec: &str) -> core::result::Result<Tuning, std::string::String> {
    for kv in spec.split(',').filter(|s| !s.is_empty()) {
        let (name, value) = kv.split_once('=').ok_or_else(|| std::format!("{kv:?}: not name=value"))?;
        let field = base.field_mut(name).ok_or_else(|| std::format!("{name:?}: not a tuning field"))?;
        *field = value.parse().map_err(|_| std::format!("{kv:?}: {value:?} is not a number"))?;
    }
    Ok(base)
}

/// The filter configuration a user of this simulated car would write: the true track and lever
/// arm, a nominal 0.31 m radius, the encoder's tick, and the simulator's origin as ENU origin.
pub fn filter_config_for(sim: &SimConfig, tuning: Tuning) -> Config {
    Config {
        vehicle: Vehicle {
            track_m: sim.vehicle.track_m,
            wheel_radius_m: 0.31,
            antenna_m: sim.vehicle.antenna_m,
            ..Vehicle::default()
        },
        tuning: Tuning { wheel_tick_rad: TAU / f64::from(sim.ticks_per_rev), ..tuning },
        origin: Some(sim.origin),
    }
}

/// The outage `start_s .. end_s` from the drive's start; a negative end counts from its end.
pub fn outage_for(drive: &Drive, start_s: f64, end_s: f64) -> Result<GnssOutage> {
    let first = drive.measurements.first().map_or(0, |m| m.stamp_ns);
    let last = drive.measurements.last().map_or(0, |m| m.stamp_ns);
    GnssOutage::within_log(first, last, start_s, end_s)
}

/// One column of the paper's section-7 tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperRow {
    /// Position error (m).
    pub position_error_m: f64,
    /// Position error rate (m/s).
    pub position_error_rate_mps: f64,
    /// Position error / distance (%).
    pub position_error_pct: f64,
    /// Heading error (rad).
    pub heading_error_rad: f64,
    /// Heading error rate (rad/s).
    pub heading_error_rate_radps: f64,
    /// Heading error / heading change (%).
    pub heading_error_pct: f64,
}

impl PaperRow {
    /// The six figures in the paper's order.
    pub fn values(&self) -> [f64; 6] {
        [
            self.position_error_m,
            self.position_error_rate_mps,
            self.position_error_pct,
            self.heading_error_rad,
            self.heading_error_rate_radps,
            self.heading_error_pct,
        ]
    }
}

impl From<&OutageMetrics> for PaperRow {
    fn from(m: &OutageMetrics) -> Self {
        Self {
            position_error_m: m.position_error_m,
            position_error_rate_mps: m.position_error_rate_mps,
            position_error_pct: m.position_error_pct,
            heading_error_rad: m.heading_error_rad,
            heading_error_rate_radps: m.heading_error_rate_radps,
            heading_error_pct: m.heading_error_pct,
        }
    }
}

const fn row(p: f64, pr: f64, pp: f64, h: f64, hr: f64, hp: f64) -> PaperRow {
    PaperRow {
        position_error_m: p,
        position_error_rate_mps: pr,
        position_error_pct: pp,
        heading_error_rad: h,
        heading_error_rate_radps: hr,
        heading_error_pct: hp,
    }
}

/// The paper's published table for a scenario, `(ABS wheel-speed heading, gyro)`, where the
/// paper has one (sections 7.2.1, 7.2.3, 7.2.4).
pub fn paper_table(scenario: Scenario) -> Option<(PaperRow, PaperRow)> {
    match scenario {
        Scenario::Garage => {
            let r = row(6.0, 0.025, 0.3, 0.01, 3.5e-4, 0.25);
            Some((r, r))
        }
        Scenario::WideLot => {
            Some((row(31.0, 0.106, 1.04, 0.07, 2.8e-4, 0.4), row(8.0, 0.026, 0.27, 0.018, 7e-5, 0.1)))
        }
        Scenario::Commercial => {
            Some((row(185.0, 0.53, 4.6, 0.57, 1.6e-3, 4.7), row(90.0, 0.26, 2.3, 0.24, 7e-4, 2.0)))
        }
        _ => None,
    }
}

/// Calibration time before the outage in [`paper_protocol`] (s).
pub const CALIBRATION_S: f64 = 150.0;

/// The paper's protocol (section 7.2): the filters start from steady state (here: after
/// [`CALIBRATION_S`] of GNSS-aided driving on the same track), then GNSS is removed for the
/// scenario's drive and restored for its last 5 s. Returns the simulator configuration and the
/// outage as `(start_s, end_s)` for [`outage_for`].
pub fn paper_protocol(scenario: Scenario, seed: u64) -> (SimConfig, (f64, f64)) {
    let mut config = SimConfig::new(scenario, seed);
    config.duration_s += CALIBRATION_S;
    (config, (CALIBRATION_S, -5.0))
}

/// Calibration time before the outage in [`random_protocol`] (s).
pub const RANDOM_CALIBRATION_S: f64 = 120.0;
/// GNSS back for this long at the end of a [`random_protocol`] drive (s).
pub const RANDOM_REACQUIRED_S: f64 = 5.0;

/// The `distribution` example's protocol on [`SimConfig::random`]`(seed)`: GNSS cut after
/// [`RANDOM_CALIBRATION_S`] for 60-180 s (drawn from the seed on a stream of its own; shorter
/// when the drive is), the drive ending [`RANDOM_REACQUIRED_S`] after the outage. Returns the
/// simulator configuration and the outage as `(start_s, end_s)` for [`outage_for`].
pub fn random_protocol(seed: u64) -> (SimConfig, (f64, f64)) {
    let mut config = SimConfig::random(seed);
    let length_s = wsnav_core::rng::Rng::new(seed ^ 0x0d15_7b1b_u64.rotate_left(32)).uniform_in(60.0, 180.0);
    let end_s = (RANDOM_CALIBRATION_S + length_s).min(config.duration_s - RANDOM_REACQUIRED_S);
    config.duration_s = end_s + RANDOM_REACQUIRED_S;
    (config, (RANDOM_CALIBRATION_S, end_s))
}

/// The `fusion` example's outage on [`SimConfig::random_wide`]`(seed)`: the path driven without
/// GNSS (m), 300-1200 m drawn from the seed on a stream of its own.
pub fn wide_outage_length_m(seed: u64) -> f64 {
    wsnav_core::rng::Rng::new(seed ^ 0x0f05_ed00_u64.rotate_left(24)).uniform_in(300.0, 1200.0)
}

/// The noise seed of draw `draw` of drive `seed` (`fusion --draws`): the drive's own seed for
/// draw 0 (so that draw 0 is the single run), another for each further draw. Only the noise
/// follows [`SimConfig::seed`] (the simulator's streams 1-7: micro-slip, braking slip, bump
/// sizes, encoder phases, gyro noise and bias walk, GNSS noise, multipath jumps' velocity
/// noise); the route, vehicle, sensors, their constant errors and the outage are drawn from
/// `seed` on streams of their own, and [`SimConfig::stretch`] regenerates the route from the
/// config's seed, so a caller sets it back to the drive's while it stretches.
pub fn noise_seed(seed: u64, draw: u64) -> u64 {
    if draw == 0 { seed } else { seed ^ 0x6a09_e667_f3bc_c909_u64.wrapping_mul(draw).rotate_left(29) }
}

/// Run `kinds` over `drive`, GNSS cut during `outage`, scored against the truth.
pub fn run_study(
    drive: &Drive,
    kinds: &[FilterKind],
    config: &Config,
    outage: Option<GnssOutage>,
    output_period_ns: i64,
) -> Result<Vec<StudyResult>> {
    run_study_in(drive, kinds, Scalar::F64, config, outage, output_period_ns)
}

/// [`run_study`] with the filters computing in `scalar` (`f32`: as on a single-precision FPU).
pub fn run_study_in(
    drive: &Drive,
    kinds: &[FilterKind],
    scalar: Scalar,
    config: &Config,
    outage: Option<GnssOutage>,
    output_period_ns: i64,
) -> Result<Vec<StudyResult>> {
    let options = SessionOptions { outage, output_period_ns, reference: Reference::Truth, warm_start: None };
    kinds.iter().map(|&kind| run_in(drive, kind, scalar, config, options)).collect()
}

/// A truth sample as the session takes it: the rear-axle centre on WGS-84.
pub fn truth_of(t: &TruthSample) -> Truth {
    let position = Geodetic { lat_deg: t.lat_deg, lon_deg: t.lon_deg, alt_m: t.alt_m };
    Truth { stamp_ns: t.stamp_ns, position, yaw_rad: t.yaw_rad }
}

/// Run one filter over `drive` with `options` (truth is pushed whatever the reference).
pub fn run_with(
    drive: &Drive,
    kind: FilterKind,
    config: &Config,
    options: SessionOptions,
) -> Result<StudyResult> {
    run_in(drive, kind, Scalar::F64, config, options)
}

/// [`run_with`] with the filter computing in `scalar`.
pub fn run_in(
    drive: &Drive,
    kind: FilterKind,
    scalar: Scalar,
    config: &Config,
    options: SessionOptions,
) -> Result<StudyResult> {
    let mut session = Session::new_in(kind, scalar, *config, options)?;
    let pushed = Pushed::drive(drive, &mut session);
    Ok(pushed.result(kind, &session.summary()))
}

/// Run one filter over `drive` with `options`, smoothing enabled: the forward result and the
/// smoothed run (the forward outputs beside the smoothed ones).
pub fn run_smoothed(
    drive: &Drive,
    kind: FilterKind,
    config: &Config,
    options: SessionOptions,
) -> Result<(StudyResult, Smoothed)> {
    let mut session = Session::new(kind, *config, options)?;
    session.enable_smoothing();
    let pushed = Pushed::drive(drive, &mut session);
    let smoothed = session.smooth()?;
    Ok((pushed.result(kind, &session.summary()), smoothed))
}

/// What a session gave while `drive` was pushed through it: the outputs and the truth errors.
struct Pushed {
    estimates: Vec<Estimate>,
    states: Vec<StateSnapshot>,
    errors: Vec<PoseError>,
}

impl Pushed {
    /// Push every measurement of `drive`, its truth interleaved, through `session`.
    fn drive(drive: &Drive, session: &mut Session) -> Self {
        let mut out = Self { estimates: Vec::new(), states: Vec::new(), errors: Vec::new() };
        let mut truth = drive.truth.iter().map(truth_of).peekable();
        let mut step = Step::default();
        for m in &drive.measurements {
            session.push_with_truth(m, &mut step, &mut truth, |e| out.errors.push(e));
            if let Some(o) = step.output {
                out.estimates.push(o.estimate);
                out.states.push(o.state);
            }
        }
        out
    }

    fn result(self, kind: FilterKind, summary: &Summary) -> StudyResult {
        StudyResult {
            kind,
            metrics: summary.metrics,
            final_estimate: summary.last,
            pre_outage_estimate: summary.pre_outage,
            estimates: self.estimates,
            states: self.states,
            errors: self.errors,
            stats: summary.stats,
            refused: summary.refused_total(),
            summary: *summary,
        }
    }
}

/// What a dead-reckoning oracle drives on ([`dead_reckoning`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Oracle {
    /// Heading from the wheel difference with the true radii and track (eq. 26).
    Wheels,
    /// Heading from the gyro with its true scale and bias (eq. 39), distance from the wheels.
    Gyro,
}

/// How far a dead reckoning got from the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeadReckoned {
    /// Position error at the end (m).
    pub position_error_m: f64,
    /// Heading error at the end (rad).
    pub heading_error_rad: f64,
    /// Path length driven (m).
    pub path_m: f64,
}

impl DeadReckoned {
    /// Position error as % of the path.
    pub fn position_error_pct(&self) -> f64 {
        100.0 * self.position_error_m / self.path_m.max(1e-9)
    }
}

/// The best a single sensor can do without GNSS from `start_ns` to `end_ns`: dead reckoning
/// from the true pose at `start_ns` on the drive's own (quantised) wheel angles and gyro samples,
/// with the true radii, track and gyro scale and bias of that instant (nothing to learn), in the
/// tangent plane at the start. The oracle a fused filter is measured against.
pub fn dead_reckoning(drive: &Drive, start_ns: i64, end_ns: i64, source: Oracle) -> Option<DeadReckoned> {
    use wsnav_core::geo::EnuFrame;
    use wsnav_core::measurement::{Measurement, WheelSample};
    let t0 = drive.truth_at(start_ns)?;
    let t1 = drive.truth_at(end_ns)?;
    let frame = EnuFrame::new(Geodetic { lat_deg: t0.lat_deg, lon_deg: t0.lon_deg, alt_m: t0.alt_m });
    let (rl, rr, track) = (t0.radius_left_m, t0.radius_right_m, drive.config.vehicle.track_m);
    let (scale, bias) = (drive.config.gyro.scale, t0.gyro_bias_radps);
    let (mut east, mut north, mut yaw) = (0.0, 0.0, t0.yaw_rad);
    // The corrected gyro's yaw integrated up to `gyro_ns` (zero-order hold, as the filters).
    let (mut held_radps, mut gyro_ns, mut gyro_rad) = (None::<f64>, start_ns, 0.0);
    let mut last: Option<(f64, f64, f64)> = None; // wheel angles and the gyro integral there
    for m in drive.measurements.iter().filter(|m| m.stamp_ns >= start_ns && m.stamp_ns <= end_ns) {
        if let Some(r) = held_radps {
            gyro_rad += r * (m.stamp_ns - gyro_ns) as f64 * 1e-9;
        }
        gyro_ns = m.stamp_ns;
        match m.value {
            Measurement::Gyro { yaw_rate_radps } => held_radps = Some((yaw_rate_radps - bias) / scale),
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                if let Some((l0, r0, g0)) = last {
                    let (dl, dr) = ((left_rad - l0) * rl, (right_rad - r0) * rr);
                    let ds = 0.5 * (dl + dr);
                    let d_yaw = match source {
                        Oracle::Wheels => (dr - dl) / track,
                        Oracle::Gyro => gyro_rad - g0,
                    };
                    let mid = yaw + 0.5 * d_yaw;
                    east += ds * mid.cos();
                    north += ds * mid.sin();
                    yaw += d_yaw;
                }
                last = Some((left_rad, right_rad, gyro_rad));
            }
            _ => {}
        }
    }
    let end =
        frame.enu_from_geodetic(&Geodetic { lat_deg: t1.lat_deg, lon_deg: t1.lon_deg, alt_m: t0.alt_m });
    Some(DeadReckoned {
        position_error_m: libm::hypot(east - end.x, north - end.y),
        heading_error_rad: wsnav_core::filter::wrap_angle(yaw - t1.yaw_rad).abs(),
        path_m: t1.distance_m - t0.distance_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tuning_with_sets_the_named_fields_and_names_a_bad_entry() {
        let t = tuning_with(Tuning::default(), "yaw_window_s=1.5,,gnss_course_sigma_rad=0.01").unwrap();
        assert_eq!((t.yaw_window_s, t.gnss_course_sigma_rad), (1.5, 0.01));
        assert_eq!(tuning_with(Tuning::paper(), "").unwrap(), Tuning::paper());
        assert!(tuning_with(Tuning::default(), "yaw_window_s").unwrap_err().contains("not name=value"));
        assert!(
            tuning_with(Tuning::default(), "no_such=1")
                .unwrap_err()
                .contains("\"no_such\": not a tuning field")
        );
        assert!(tuning_with(Tuning::default(), "yaw_window_s=fast").unwrap_err().contains("is not a number"));
    }
}
