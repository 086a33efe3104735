//! Issue 12's property: random subsets of the hostile-input faults on random simulated drives,
//! through the path the CLI runs (a ROS 2 MCAP log written here, read by `wsnav-io`'s source,
//! filtered by `wsnav_run::run`, the CLI's engine). Every run either ends within its stated error bound
//! or its summary reports why (a counted reason or a warning), and some things hold always.
//!
//! Each case: a drive from [`SimConfig::random`] cut to 90 s (no GNSS outages: GNSS is on at the
//! end), and each fault with probability about 1/4:
//! - stray stamps: 1-3 copies of messages stamped 0 or 2038 (`i32::MAX` s);
//! - a frozen block: 3-20 s of wheel messages with one stamp, the log times going on or frozen
//!   (rebuilt only from steady log times: not when they are jittered);
//! - log times jittered within the reorder window (up to 1.5 s of the 2 s);
//! - log times late beyond it: 2-20 % of the messages read 3-10 s late;
//! - NaN altitudes on every fix; fixes at Null Island for the first 1-5 s;
//! - wheel angles modulo 2 pi (half the time declared in the config: the source unwraps them);
//!   one wheel stuck for 3-8 s;
//! - (rarely) the GNSS velocity in a body frame (`base_link`);
//! - and in the ignored [`a_gnss_time_offset_is_reported_or_corrected`] only: the GNSS stamps
//!   1-3 s late, which nothing reads yet (tens of metres off, unreported).
//!
//! Stated bound: the end error of each filter (its last estimate against the truth at its
//! stamp) is at most `2 m + 5 x` the drive's true GNSS sigma (white and Gauss-Markov), or 0.5 m
//! more than the same drive's without faults where that is larger. Faults the reader or the
//! core repairs (stray stamps, a block rebuilt from steady log times, jitter within the window,
//! NaN altitudes, Null Island fixes, wrapped angles) must keep the bound even though they are
//! reported. Always: the estimates of each filter come in stamp order, the summary's span is
//! the drive's, every stray stamp and every fix at Null Island is counted, wraps and body-frame
//! velocities are counted.
//!
//! "Reports why" is strict: the faulty run's summary must count more of some reason than the same
//! drive's clean run does (skipped messages by reason, rebuilt stamps, refusals by kind, Null
//! Island fixes, the core's counters, fixes gated, re-acquisitions, a filter never initialised),
//! not merely count something (random drives have multipath jumps, so fixes are gated anyway).
//!
//! `cargo test` runs [`cases`] cases (default 48, `PROPTEST_CASES` overrides) from a fixed seed
//! (`PROPTEST_SEED` overrides; `random` explores); about 20 s in release. `--nocapture` prints one
//! line per case.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestRunner};
use wsnav_core::Tuning;
use wsnav_core::geo::{EnuFrame, Geodetic};
use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_core::session::FilterKind;
use wsnav_core::session::Output;
use wsnav_io::cdr::Endian;
use wsnav_io::config::RunConfig;
use wsnav_io::decode::{
    DEFAULT_LEFT_JOINT, DEFAULT_RIGHT_JOINT, Header, Imu, JointState, NavSatFix, NavSatStatus, Time, Twist,
    TwistWithCovarianceStamped, Vector3,
};
use wsnav_io::schema::MessageType;
use wsnav_run::{Input, NoProgress, RunReport as RunOutcome, RunSpec, Sink, SinkEstimate};
use wsnav_sim::{SimConfig, simulate};

use crate::util::temp_path;

/// Cases: `PROPTEST_CASES`, default 48 (each simulates a 90 s drive and runs it twice).
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48)
}

/// `PROPTEST_SEED` (a number, or `random`), else a fixed seed: CI checks the same cases.
fn seed() -> RngSeed {
    match std::env::var("PROPTEST_SEED").as_deref() {
        Ok("random") => RngSeed::Random,
        Ok(v) => v.parse().unwrap_or(RngSeed::Fixed(DEFAULT_SEED)),
        Err(_) => RngSeed::Fixed(DEFAULT_SEED),
    }
}

const DEFAULT_SEED: u64 = 0x00FA_0175_1205;
const DURATION_S: f64 = 90.0;

/// The faults of one case; see the module docs.
#[derive(Clone, Debug)]
struct Faults {
    /// (which sensor, where in the drive 0..1, stamped in 2038 rather than 0).
    stray: Vec<(usize, f64, bool)>,
    /// (start s, length s, log times going on).
    frozen: Option<(f64, f64, bool)>,
    jitter_within: bool,
    /// (fraction of messages, delay s).
    late: Option<(f64, f64)>,
    nan_alt: bool,
    null_island_s: Option<f64>,
    /// Angles modulo 2 pi: `Some(declared)`, `declared` when the config says so
    /// (`[joints] angle_wraps`: the source unwraps them).
    wraps: Option<bool>,
    /// (left wheel, start s, length s).
    stuck: Option<(bool, f64, f64)>,
    gnss_offset_s: Option<f64>,
    body_frame: bool,
}

impl Faults {
    /// Only faults the reader or the core repairs: the bound must hold.
    fn repaired_only(&self) -> bool {
        self.frozen.is_none_or(|f| f.2 && !self.jitter_within)
            && self.late.is_none()
            && self.stuck.is_none()
            && self.gnss_offset_s.is_none()
    }
}

/// The faults; `gnss_offset`: the GNSS stamps late in every case (see
/// [`a_gnss_time_offset_is_reported_or_corrected`]), else never.
fn faults(gnss_offset: bool) -> impl Strategy<Value = Faults> {
    let p = 0.25;
    (
        prop_oneof![3 => Just(vec![]), 1 => prop::collection::vec((0usize..4, 0.0..1.0f64, any::<bool>()), 1..=3)],
        prop::option::weighted(p, (5.0..60.0f64, 3.0..20.0f64, any::<bool>())),
        prop::bool::weighted(p),
        prop::option::weighted(p, (0.02..0.2f64, 3.0..10.0f64)),
        prop::bool::weighted(p),
        prop::option::weighted(p, 1.0..5.0f64),
        prop::option::weighted(p, any::<bool>()),
        prop::option::weighted(p, (any::<bool>(), 10.0..70.0f64, 3.0..8.0f64)),
        (1.0..3.0f64).prop_map(move |s| gnss_offset.then_some(s)),
        prop::bool::weighted(0.08),
    )
        .prop_map(
            |(stray, frozen, jitter_within, late, nan_alt, null_island_s, wraps, stuck, gnss_offset_s, body_frame)| {
                Faults {
                    stray,
                    frozen,
                    jitter_within,
                    late,
                    nan_alt,
                    null_island_s,
                    wraps,
                    stuck,
                    gnss_offset_s,
                    body_frame,
                }
            },
        )
}

/// One message of the log, as written.
struct Message {
    /// Sensor slot: 0 wheels, 1 fix, 2 velocity, 3 IMU.
    slot: usize,
    stamp_ns: i64,
    log_time_ns: u64,
    payload: Msg,
}

enum Msg {
    Joints([f64; 2]),
    Fix(Geodetic, f64),
    Velocity([f64; 2], f64),
    Gyro(f64),
}

const TOPICS: [(&str, MessageType); 4] = [
    ("/joint_states", MessageType::JointState),
    ("/gps/fix", MessageType::NavSatFix),
    ("/gps/fix_velocity", MessageType::TwistWithCovarianceStamped),
    ("/imu/data", MessageType::Imu),
];

fn messages(measurements: &[Stamped<Measurement>]) -> Vec<Message> {
    measurements
        .iter()
        .filter_map(|m| {
            let (slot, payload) = match m.value {
                Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                    (0, Msg::Joints([left_rad, right_rad]))
                }
                Measurement::GnssFix(f) => (1, Msg::Fix(f.position, f.sigma_east_m)),
                Measurement::GnssVelocity(v) => (2, Msg::Velocity([v.east_mps, v.north_mps], v.sigma_mps)),
                Measurement::Gyro { yaw_rate_radps } => (3, Msg::Gyro(yaw_rate_radps)),
                Measurement::Wheels(_) | Measurement::GnssSpeed(_) => return None,
            };
            Some(Message { slot, stamp_ns: m.stamp_ns, log_time_ns: m.stamp_ns as u64, payload })
        })
        .collect()
}

fn encode(m: &Message, frame_id: &str) -> Vec<u8> {
    let header = Header { stamp: Time::from_ns(m.stamp_ns), frame_id: frame_id.to_owned() };
    match &m.payload {
        Msg::Joints([l, r]) => JointState {
            header,
            name: vec![DEFAULT_LEFT_JOINT.into(), DEFAULT_RIGHT_JOINT.into()],
            position: vec![*l, *r],
            velocity: vec![],
            effort: vec![],
        }
        .encode(Endian::Little),
        Msg::Fix(p, sigma) => NavSatFix {
            header,
            status: NavSatStatus { status: 0, service: 1 },
            latitude: p.lat_deg,
            longitude: p.lon_deg,
            altitude: p.alt_m,
            position_covariance: [
                sigma * sigma,
                0.0,
                0.0,
                0.0,
                sigma * sigma,
                0.0,
                0.0,
                0.0,
                4.0 * sigma * sigma,
            ],
            position_covariance_type: 2,
        }
        .encode(Endian::Little),
        Msg::Velocity([e, n], sigma) => {
            let mut covariance = [0.0; 36];
            (covariance[0], covariance[7]) = (sigma * sigma, sigma * sigma);
            let linear = if frame_id == "base_link" {
                Vector3 { x: e.hypot(*n), y: 0.0, z: 0.0 }
            } else {
                Vector3 { x: *e, y: *n, z: 0.0 }
            };
            TwistWithCovarianceStamped {
                header,
                twist: Twist { linear, angular: Vector3::default() },
                covariance,
            }
            .encode(Endian::Little)
        }
        Msg::Gyro(rate) => Imu {
            header,
            orientation_covariance: [-1.0, 0., 0., 0., 0., 0., 0., 0., 0.],
            angular_velocity: Vector3 { x: 0.0, y: 0.0, z: *rate },
            ..Imu::default()
        }
        .encode(Endian::Little),
    }
}

fn write_log(path: &Path, messages: &[Message], body_frame: bool) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(256 * 1024))
        .create(f)
        .unwrap();
    let ids: Vec<u16> = TOPICS
        .iter()
        .map(|(topic, kind)| {
            let s = w.add_schema(kind.name(), "ros2msg", kind.definition().as_bytes()).unwrap();
            w.add_channel(s, topic, "cdr", &BTreeMap::new()).unwrap()
        })
        .collect();
    for m in messages {
        let frame = if m.slot == 2 && body_frame { "base_link" } else { "" };
        let header = mcap::records::MessageHeader {
            channel_id: ids[m.slot],
            sequence: 0,
            log_time: m.log_time_ns,
            publish_time: m.log_time_ns,
        };
        w.write_to_known_channel(&header, &encode(m, frame)).unwrap();
    }
    w.finish().unwrap();
}

/// A tiny deterministic generator for the faults' own draws (proptest drew their parameters).
struct Draw(u64);

impl Draw {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What the faults did, for the checks: strays inserted (that are read as strays), fixes zeroed.
#[derive(Debug, Default)]
struct Applied {
    strays: u64,
    zeroed: u64,
}

fn apply(faults: &Faults, messages: &mut Vec<Message>, seed: u64) -> Applied {
    use core::f64::consts::TAU;
    let mut applied = Applied::default();
    let t0 = messages.first().map_or(0, |m| m.stamp_ns);
    let t = |m: &Message| (m.stamp_ns - t0) as f64 * 1e-9;
    let mut draw = Draw(seed | 1);
    if let Some((start, len, sane)) = faults.frozen {
        let mut frozen = None;
        for m in messages.iter_mut().filter(|m| m.slot == 0 && (start..start + len).contains(&t(m))) {
            let stamp = *frozen.get_or_insert(m.stamp_ns);
            if !sane {
                m.log_time_ns = stamp as u64;
            }
            m.stamp_ns = stamp;
        }
    }
    if let Some((left, start, len)) = faults.stuck {
        let mut held = None;
        for m in messages.iter_mut().filter(|m| m.slot == 0) {
            let tm = t(m);
            if let Msg::Joints(a) = &mut m.payload
                && (start..start + len).contains(&tm)
            {
                let i = usize::from(!left);
                a[i] = *held.get_or_insert(a[i]);
            }
        }
    }
    for m in messages.iter_mut() {
        let tm = t(m);
        match &mut m.payload {
            Msg::Joints(a) if faults.wraps.is_some() => *a = a.map(|x| x.rem_euclid(TAU)),
            Msg::Fix(p, _) => {
                if faults.nan_alt {
                    p.alt_m = f64::NAN;
                }
                if faults.null_island_s.is_some_and(|s| tm < s) {
                    (p.lat_deg, p.lon_deg) = (0.0, 0.0);
                    applied.zeroed += 1;
                }
            }
            _ => {}
        }
        if let Some(offset) = faults.gnss_offset_s
            && matches!(m.slot, 1 | 2)
        {
            m.stamp_ns += (offset * 1e9) as i64;
            m.log_time_ns += (offset * 1e9) as u64;
        }
        if faults.jitter_within {
            m.log_time_ns += (draw.unit() * 1.5e9) as u64;
        }
        if let Some((fraction, delay)) = faults.late
            && draw.unit() < fraction
        {
            m.log_time_ns += (delay * 1e9) as u64;
        }
    }
    for &(slot, at, future) in &faults.stray {
        let candidates: Vec<usize> = (0..messages.len()).filter(|&i| messages[i].slot == slot).collect();
        let Some(&i) = candidates.get(((candidates.len() as f64) * at) as usize) else { continue };
        let original = &messages[i];
        let payload = match &original.payload {
            Msg::Joints(a) => Msg::Joints(*a),
            Msg::Fix(p, s) => Msg::Fix(*p, *s),
            Msg::Velocity(v, s) => Msg::Velocity(*v, *s),
            Msg::Gyro(r) => Msg::Gyro(*r),
        };
        let stamp_ns = if future { i64::from(i32::MAX) * 1_000_000_000 } else { 0 };
        let stray = Message { slot, stamp_ns, log_time_ns: original.log_time_ns, payload };
        messages.insert(i + 1, stray);
        applied.strays += 1;
    }
    applied
}

/// What a run gave: the outcome, each filter's last estimate, whether each filter's estimates
/// came in stamp order.
struct Ran {
    outcome: RunOutcome,
    last: std::collections::HashMap<FilterKind, Output>,
    in_order: bool,
}

/// Keeps each filter's last estimate and checks their order.
struct Last {
    last: std::collections::HashMap<FilterKind, Output>,
    in_order: bool,
}

impl Sink for Last {
    fn estimate(&mut self, e: &SinkEstimate<'_>) -> Result<(), wsnav_run::sink::SinkError> {
        if let Some(prev) = self.last.get(&e.kind) {
            self.in_order &= prev.estimate.stamp_ns <= e.output.estimate.stamp_ns;
        }
        self.last.insert(e.kind, *e.output);
        Ok(())
    }
}

fn run_log(log: &Path, sim: &SimConfig, angle_wraps: bool) -> Ran {
    let mut config = RunConfig {
        filter: wsnav_sim::study::filter_config_for(sim, Tuning::default()),
        ..RunConfig::default()
    };
    config.topics.decode.angle_wraps = angle_wraps;
    let mut spec = RunSpec::new(Input::Log(log.to_path_buf()), config);
    spec.filters = wsnav_run::FilterChoice::Kinds(vec![FilterKind::Wheelspeed, FilterKind::Gyro]);
    let mut sink = Last { last: std::collections::HashMap::new(), in_order: true };
    let outcome = wsnav_run::run(&spec, &mut [&mut sink], &mut NoProgress).expect("the run starts");
    Ran { outcome, last: sink.last, in_order: sink.in_order }
}

/// The end error (m) of each filter against the truth at its last estimate's stamp; infinite
/// for a filter that never gave one.
fn end_errors(ran: &Ran, drive: &wsnav_sim::Drive) -> Vec<(FilterKind, f64)> {
    [FilterKind::Wheelspeed, FilterKind::Gyro]
        .into_iter()
        .map(|k| {
            let e = ran.last.get(&k).and_then(|o| {
                let truth = drive.truth_at(o.estimate.stamp_ns)?;
                let at = Geodetic { lat_deg: truth.lat_deg, lon_deg: truth.lon_deg, alt_m: truth.alt_m };
                let p = EnuFrame::new(at).enu_from_geodetic(&Geodetic { alt_m: truth.alt_m, ..o.position });
                Some(p.x.hypot(p.y))
            });
            (k, e.unwrap_or(f64::INFINITY))
        })
        .collect()
}

/// Every counted reason or warning the CLI's summary would show, by what it counts.
fn reasons(o: &RunOutcome) -> BTreeMap<String, u64> {
    let mut out: BTreeMap<String, u64> = BTreeMap::new();
    let mut add = |what: String, n: u64| {
        if n > 0 {
            *out.entry(what).or_default() += n;
        }
    };
    for ((topic, reason), n) in &o.skipped {
        add(format!("skipped on {topic} ({reason})"), *n);
    }
    for r in &o.diagnostics.rebuilt_stamps {
        add(format!("stamps rebuilt on {}", r.topic), r.count);
    }
    for r in &o.diagnostics.refused_channels {
        add(format!("{} refused", r.topic), 1);
    }
    // The end-of-run latency estimate, warned about above 0.5 s (a clock error).
    if let Some(Ok(e)) = &o.latency {
        add("GNSS offset against the wheels over 0.5 s".into(), u64::from(e.offset_s().abs() > 0.5));
    }
    for f in &o.filters {
        let s = &f.summary;
        let name = s.kind.name();
        add(format!("{name} never initialised"), u64::from(s.last.is_none()));
        add(format!("{name}: fixes at Null Island"), f.null_island.count);
        for (kind, r) in wsnav_core::session::MEASUREMENT_KINDS.iter().zip(&f.refused) {
            add(format!("{name}: {kind} refused"), r.count);
        }
        let st = &s.stats;
        for (what, n) in [
            ("wheel wraps", st.wheel_wraps),
            ("wheel stuck", st.wheel_stuck),
            ("direction changes", st.direction_changes),
            ("calibration reopened", st.calibration_reopened),
            ("gyro faults", st.gyro_faults),
            ("clock resets", st.clock_resets),
            ("reacquisitions", st.reacquisitions),
            ("fixes gated", s.fixes.gated),
            ("velocities gated", st.velocities_gated),
        ] {
            add(format!("{name}: {what}"), n);
        }
    }
    out
}

/// The reasons the faulty run counts more of than the clean one.
fn more(faulty: &BTreeMap<String, u64>, clean: &BTreeMap<String, u64>) -> Vec<String> {
    faulty
        .iter()
        .filter(|(k, n)| **n > clean.get(*k).copied().unwrap_or(0))
        .map(|(k, n)| format!("{n} {k} (clean {})", clean.get(k).copied().unwrap_or(0)))
        .collect()
}

fn skipped(o: &RunOutcome, reason: &str) -> u64 {
    o.skipped.iter().filter(|((_, r), _)| r.starts_with(reason)).map(|(_, n)| n).sum()
}

fn case(seed: u64, faults: &Faults, dir: &Path) -> Result<String, TestCaseError> {
    let mut sim = SimConfig::random(seed);
    sim.duration_s = DURATION_S;
    sim.gnss_outages_s.clear();
    let drive = simulate(sim.clone()).map_err(|e| TestCaseError::fail(format!("simulate: {e}")))?;
    let clean_log = dir.join(format!("clean-{seed}.mcap"));
    let faulty_log = dir.join(format!("faulty-{seed}.mcap"));
    let mut msgs = messages(&drive.measurements);
    write_log(&clean_log, &msgs, false);
    let applied = apply(faults, &mut msgs, seed);
    write_log(&faulty_log, &msgs, faults.body_frame);
    let clean = run_log(&clean_log, &sim, false);
    let ran = run_log(&faulty_log, &sim, faults.wraps == Some(true));
    if std::env::var_os("WSNAV_FAULTS_KEEP").is_none() {
        let _ = std::fs::remove_file(&clean_log);
        let _ = std::fs::remove_file(&faulty_log);
    }

    let gnss_sigma = sim.gnss.white_m.hypot(sim.gnss.markov_m);
    let clean_errors = end_errors(&clean, &drive);
    let errors = end_errors(&ran, &drive);
    let why = more(&reasons(&ran.outcome), &reasons(&clean.outcome));
    let o = &ran.outcome;
    // Always.
    prop_assert!(ran.in_order, "estimates out of stamp order");
    if let Some((a, b)) = o.span_ns {
        let span_s = (b - a) as f64 * 1e-9;
        prop_assert!(span_s < DURATION_S + 4.0, "the summary's span is {span_s} s");
    }
    prop_assert_eq!(skipped(o, "stray stamp"), applied.strays, "strays counted");
    for f in &o.filters {
        if f.summary.last.is_some() {
            // Every fix at Null Island reaches the filter, except those skipped as late.
            let name = f.summary.kind.name();
            if faults.late.is_none() {
                prop_assert_eq!(f.null_island.count, applied.zeroed, "{} Null Island fixes", name);
            } else {
                prop_assert!(
                    f.null_island.count <= applied.zeroed,
                    "{name}: more Null Island fixes than made"
                );
            }
        }
        if faults.wraps == Some(false) && f.summary.last.is_some() {
            prop_assert!(f.summary.stats.wheel_wraps > 0, "wraps not counted");
        }
    }
    if faults.body_frame {
        for f in &o.filters {
            prop_assert!(
                f.summary.stats.speeds_without_course > 0,
                "body-frame velocities not taken as speeds"
            );
        }
    }
    if let Some((_, _, sane)) = faults.frozen {
        // Rebuilt from the log times when they are receive times (steady), else counted.
        let rebuilt = !o.diagnostics.rebuilt_stamps.is_empty();
        if sane && !faults.jitter_within && faults.late.is_none() {
            prop_assert!(rebuilt, "a frozen block with steady log times not rebuilt");
        } else {
            prop_assert!(
                rebuilt || skipped(o, "repeated stamp") > 0,
                "a frozen block neither rebuilt nor counted"
            );
        }
    }
    // Within the bound, or a reason; repaired faults keep the bound.
    let mut line = format!("seed {seed:>20} sigma {gnss_sigma:.2} m:");
    for ((kind, e), (_, clean_e)) in errors.iter().zip(&clean_errors) {
        let bound = (2.0 + 5.0 * gnss_sigma).max(clean_e + 0.5);
        let within = *e <= bound;
        let _ = write!(line, " {} {e:.2} m (clean {clean_e:.2}, bound {bound:.2})", kind.name());
        if faults.repaired_only() {
            prop_assert!(
                within,
                "{}: {e:.2} m with repaired faults only, bound {bound:.2}; {faults:?}",
                kind.name()
            );
        } else {
            prop_assert!(
                within || !why.is_empty(),
                "{}: {e:.2} m beyond {bound:.2} and no reason the clean run lacks; seed {seed}, {faults:?}",
                kind.name()
            );
        }
    }
    Ok(format!("{line}; faults {faults:?}; reasons {why:?}"))
}

fn run_cases(name: &str, gnss_offset: bool) {
    let dir: PathBuf = temp_path(name);
    std::fs::create_dir_all(&dir).unwrap();
    let mut runner = TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        rng_seed: seed(),
        ..Config::default()
    });
    let result = runner.run(&(any::<u64>(), faults(gnss_offset)), |(seed, faults)| {
        let line = case(seed, &faults, &dir)?;
        println!("{line}");
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

#[test]
fn random_faults_on_random_drives_end_within_the_bound_or_say_why() {
    run_cases("faults", false);
}

/// The same with the GNSS stamps 1-3 s late in every case. A consistent lag is neither gated
/// nor refused (the drive ends tens of metres off: 31 m on seed 3247735261053554440 with 1.0 s);
/// the run's end-of-log latency estimate says so (`run --time-offset auto` corrects it) where
/// the speed changes enough to align wheel and GNSS speed. Not on every random drive: seed
/// 10224045801029982405 with 1.0 s ends 29 m off, and the estimate fails on the clean log too
/// (best acceleration correlation 0.28, needs 0.5), which `run` prints on stdout only.
#[test]
#[ignore = "the speed cross-correlation cannot align every random 90 s drive (seed 10224045801029982405: correlation 0.28): GNSS 1 s late ends 29 m off, said on stdout only"]
fn a_gnss_time_offset_is_reported_or_corrected() {
    run_cases("faults-offset", true);
}
