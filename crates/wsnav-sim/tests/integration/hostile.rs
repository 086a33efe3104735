//! Hostile input on simulated drives: GNSS multipath jumps, wheel stalls and wraps, standing
//! still, a stuck gyro, clock jumps, duplicated stamps and long gaps. Nothing panics, nothing
//! diverges, and the filters recover.

use wsnav_core::Tuning;
use wsnav_core::filter::{Estimate, Stats, wrap_angle};
use wsnav_core::geo::EnuFrame;
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::metrics::GnssOutage;
use wsnav_core::rng::Rng;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_sim::study::{filter_config_for, noise_seed, wide_outage_length_m};
use wsnav_sim::{Drive, Scenario, SimConfig, TruthSample, simulate};

const KINDS: [FilterKind; 2] = [FilterKind::Wheelspeed, FilterKind::Gyro];
const S: i64 = 1_000_000_000;

fn garage() -> Drive {
    simulate(SimConfig::new(Scenario::Garage, 1)).expect("valid scenario")
}

fn t0(drive: &Drive) -> i64 {
    drive.config.start_ns
}

struct Run {
    estimates: Vec<Estimate>,
    stats: Stats,
    refused: usize,
}

fn run(
    drive: &Drive,
    measurements: &[Stamped<Measurement>],
    kind: FilterKind,
    outage: Option<GnssOutage>,
) -> Run {
    let config = filter_config_for(&drive.config, Tuning::default());
    let options = SessionOptions {
        outage,
        output_period_ns: 100_000_000,
        reference: Reference::Truth,
        warm_start: None,
    };
    let mut runner = Session::new(kind, config, options).unwrap();
    let mut estimates = Vec::new();
    let mut refused = 0;
    for m in measurements {
        let step = runner.push(m);
        estimates.extend(step.output.map(|o| o.estimate));
        refused += usize::from(step.refused.is_some());
        let finite = runner.filter().with_state(|x, p| {
            let n = x.len();
            x.iter().all(|v| v.is_finite()) && (0..n).all(|i| p[i * n + i].is_finite() && p[i * n + i] >= 0.0)
        });
        assert!(finite.is_none_or(|ok| ok));
    }
    for e in &estimates {
        assert!(e.east_m.is_finite() && e.north_m.is_finite() && e.yaw_rad.is_finite());
    }
    Run { estimates, stats: runner.filter().stats(), refused }
}

/// Position (m) and heading (rad) error of the estimate nearest `stamp_ns` against `truth`.
fn error_at(estimates: &[Estimate], truth: &dyn Fn(i64) -> TruthSample, stamp_ns: i64) -> (f64, f64) {
    let e = estimates.iter().min_by_key(|e| (e.stamp_ns - stamp_ns).abs()).expect("estimates");
    let t = truth(e.stamp_ns);
    (f64::hypot(e.east_m - t.east_m, e.north_m - t.north_m), wrap_angle(e.yaw_rad - t.yaw_rad).abs())
}

fn map_fixes(
    drive: &Drive,
    from_ns: i64,
    to_ns: i64,
    f: impl Fn(&mut GnssFix, &EnuFrame),
) -> Vec<Stamped<Measurement>> {
    let frame = EnuFrame::new(drive.config.origin);
    let mut out = drive.measurements.clone();
    for m in &mut out {
        if let (Measurement::GnssFix(fix), true) = (&mut m.value, (from_ns..to_ns).contains(&m.stamp_ns)) {
            f(fix, &frame);
        }
    }
    out
}

#[test]
fn gnss_jumps_of_tens_of_metres_are_gated() {
    let drive = garage();
    let start = t0(&drive) + 100 * S;
    for jump_m in [10.0, 30.0, 100.0] {
        let jumped = map_fixes(&drive, start, start + 3 * S, |fix, frame| {
            let mut enu = frame.enu_from_geodetic(&fix.position);
            enu.x += jump_m * 0.6;
            enu.y -= jump_m * 0.8;
            fix.position = frame.geodetic_from_enu(&enu);
        });
        for kind in KINDS {
            let r = run(&drive, &jumped, kind, None);
            let (pos, _) = error_at(&r.estimates, &|t| drive.truth_at(t).unwrap(), start + 13 * S);
            let (during, _) = error_at(&r.estimates, &|t| drive.truth_at(t).unwrap(), start + 2 * S);
            println!(
                "{jump_m} m jump, {}: error {during:.3} m during, {pos:.3} m 10 s after; {} fixes gated",
                kind.name(),
                r.stats.fixes_gated
            );
            assert!(pos < 1.0 && during < 1.0, "{jump_m} m {}: {during} / {pos}", kind.name());
            assert!(r.stats.fixes_gated >= 29, "{}", r.stats.fixes_gated);
        }
    }
}

#[test]
fn a_gnss_shift_that_lasts_is_reacquired() {
    // Not multipath: the reference really moved (e.g. a datum change). After the re-acquisition
    // time the filter follows GNSS again.
    let drive = garage();
    let start = t0(&drive) + 100 * S;
    let shifted = map_fixes(&drive, start, i64::MAX, |fix, frame| {
        let mut enu = frame.enu_from_geodetic(&fix.position);
        enu.x += 40.0;
        fix.position = frame.geodetic_from_enu(&enu);
    });
    let r = run(&drive, &shifted, FilterKind::Gyro, None);
    let shifted_truth = |t: i64| {
        let mut s = drive.truth_at(t).unwrap();
        s.east_m += 40.0;
        s
    };
    let (pos, _) = error_at(&r.estimates, &shifted_truth, start + 30 * S);
    assert!(r.stats.reacquisitions >= 1 && pos < 1.0, "{pos} {:?}", r.stats);
}

fn map_wheels(drive: &Drive, f: impl Fn(i64, f64, f64) -> (f64, f64)) -> Vec<Stamped<Measurement>> {
    let mut out = drive.measurements.clone();
    for m in &mut out {
        if let Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) = &mut m.value {
            (*left_rad, *right_rad) = f(m.stamp_ns, *left_rad, *right_rad);
        }
    }
    out
}

#[test]
fn a_stalled_wheel_sensor_is_survived() {
    let drive = garage();
    let (a, b) = (t0(&drive) + 100 * S, t0(&drive) + 105 * S);
    let frozen = std::cell::Cell::new((0.0, 0.0));
    let stalled = map_wheels(&drive, |t, l, r| {
        if t < a {
            frozen.set((l, r));
            (l, r)
        } else if t < b {
            frozen.get()
        } else {
            (l, r)
        }
    });
    for kind in KINDS {
        let run = run(&drive, &stalled, kind, None);
        let truth = |t| drive.truth_at(t).unwrap();
        let (after, heading) = error_at(&run.estimates, &truth, b + 20 * S);
        println!("stall {}: {after:.3} m, {heading:.4} rad 20 s after; {:?}", kind.name(), run.stats);
        assert!(after < 1.0 && heading < 0.05, "{}: {after} m {heading} rad", kind.name());
    }
}

#[test]
fn a_wrapping_wheel_counter_costs_one_sample() {
    let drive = garage();
    // A 16-bit tick counter: the angle falls back by 65536 ticks every 65536 ticks.
    let span = 65_536.0 * core::f64::consts::TAU / 100.0;
    let wrapped = map_wheels(&drive, |_, l, r| (l % span, r % span));
    let clean = run(&drive, &drive.measurements, FilterKind::Wheelspeed, None);
    let r = run(&drive, &wrapped, FilterKind::Wheelspeed, None);
    let truth = |t| drive.truth_at(t).unwrap();
    let end = drive.measurements.last().unwrap().stamp_ns;
    let (e_wrapped, _) = error_at(&r.estimates, &truth, end);
    let (e_clean, _) = error_at(&clean.estimates, &truth, end);
    println!("wraps refused {} samples; error {e_wrapped:.3} m against {e_clean:.3} m", r.refused);
    assert!(r.refused >= 1 && r.refused <= 4, "{}", r.refused);
    assert!(e_wrapped < e_clean + 0.2);
}

/// The drive with the car standing still for `stop_s` at `at_s`: later stamps move on.
fn with_stop(
    drive: &Drive,
    at_s: i64,
    stop_s: i64,
    seed: u64,
) -> (Vec<Stamped<Measurement>>, impl Fn(i64) -> TruthSample + '_) {
    let at = t0(drive) + at_s * S;
    let shift = stop_s * S;
    let frame = EnuFrame::new(drive.config.origin);
    let here = drive.truth_at(at).unwrap();
    let gyro_bias = drive.config.gyro.bias_radps;
    let mut rng = Rng::new(seed);
    let mut out = Vec::new();
    let mut last_wheels = WheelSample::Angles { left_rad: 0.0, right_rad: 0.0 };
    for m in drive.measurements.iter().filter(|m| m.stamp_ns < at) {
        if let Measurement::Wheels(w) = m.value {
            last_wheels = w;
        }
        out.push(*m);
    }
    let antenna = frame.geodetic_from_enu(&nalgebra::Vector3::new(here.east_m, here.north_m, 0.0));
    for k in 0..stop_s * 1000 {
        let stamp_ns = at + k * 1_000_000;
        out.push(Stamped { stamp_ns, value: Measurement::Wheels(last_wheels) });
        if k % 10 == 0 {
            let yaw_rate_radps = gyro_bias + 0.01 * rng.normal();
            out.push(Stamped { stamp_ns, value: Measurement::Gyro { yaw_rate_radps } });
        }
        if k % 100 == 0 {
            let mut p = frame.enu_from_geodetic(&antenna);
            p.x += 0.05 * rng.normal();
            p.y += 0.05 * rng.normal();
            let fix =
                GnssFix { position: frame.geodetic_from_enu(&p), sigma_east_m: 0.06, sigma_north_m: 0.06 };
            out.push(Stamped { stamp_ns, value: Measurement::GnssFix(fix) });
            let v = GnssVelocity {
                east_mps: 0.02 * rng.normal(),
                north_mps: 0.02 * rng.normal(),
                sigma_mps: 0.02,
            };
            out.push(Stamped { stamp_ns, value: Measurement::GnssVelocity(v) });
        }
    }
    out.extend(
        drive
            .measurements
            .iter()
            .filter(|m| m.stamp_ns >= at)
            .map(|m| Stamped { stamp_ns: m.stamp_ns + shift, ..*m }),
    );
    let truth = move |t: i64| {
        if t < at {
            drive.truth_at(t).unwrap()
        } else if t < at + shift {
            TruthSample { stamp_ns: t, speed_mps: 0.0, yaw_rate_radps: 0.0, ..here }
        } else {
            let s = drive.truth_at(t - shift).unwrap();
            TruthSample { stamp_ns: t, ..s }
        }
    };
    (out, truth)
}

#[test]
fn standing_still_for_minutes_neither_drifts_nor_divides_by_zero() {
    let drive = garage();
    let (stopped, truth) = with_stop(&drive, 100, 300, 5);
    let at = t0(&drive) + 100 * S;
    // GNSS cut from the start of the stop to 60 s after it: the stop is dead-reckoned.
    let outage = GnssOutage { start_ns: at, end_ns: at + 360 * S };
    for kind in KINDS {
        let r = run(&drive, &stopped, kind, Some(outage));
        let start = r.estimates.iter().find(|e| e.stamp_ns >= at).unwrap();
        let end_of_stop = r.estimates.iter().rfind(|e| e.stamp_ns < at + 300 * S).unwrap();
        let drift = f64::hypot(end_of_stop.east_m - start.east_m, end_of_stop.north_m - start.north_m);
        let turn = wrap_angle(end_of_stop.yaw_rad - start.yaw_rad).abs();
        let (after, _) = error_at(&r.estimates, &truth, at + 360 * S);
        println!(
            "{}: drift {drift:.4} m, turn {turn:.5} rad over 300 s standing; {after:.2} m after 60 s more without GNSS",
            kind.name()
        );
        assert!(drift < 0.01 && turn < 0.005, "{}: {drift} m {turn} rad", kind.name());
        assert!(end_of_stop.speed_mps.abs() < 1e-9);
        assert!(after < 1.5, "{}: {after}", kind.name());
    }
}

#[test]
fn a_stuck_gyro_is_detected_and_the_wheels_take_over() {
    let drive = garage();
    let stuck_from = t0(&drive) + 120 * S;
    let mut stuck = drive.measurements.clone();
    for m in &mut stuck {
        if let (Measurement::Gyro { yaw_rate_radps }, true) = (&mut m.value, m.stamp_ns >= stuck_from) {
            *yaw_rate_radps = 0.2;
        }
    }
    let outage = GnssOutage { start_ns: t0(&drive) + 150 * S, end_ns: t0(&drive) + 225 * S };
    let gyro = run(&drive, &stuck, FilterKind::Gyro, Some(outage));
    let wheels = run(&drive, &stuck, FilterKind::Wheelspeed, Some(outage));
    let truth = |t| drive.truth_at(t).unwrap();
    let (e_gyro, h_gyro) = error_at(&gyro.estimates, &truth, outage.end_ns - S);
    let (e_wheels, _) = error_at(&wheels.estimates, &truth, outage.end_ns - S);
    println!(
        "stuck gyro: gyro filter {e_gyro:.2} m {h_gyro:.4} rad, wheel-speed filter {e_wheels:.2} m; faults {}",
        gyro.stats.gyro_faults
    );
    assert!(gyro.stats.gyro_faults >= 1);
    // On the wheels, the gyro filter has the differential radius it learnt against the gyro
    // (eq. 43) and from 30 s of courses since the fault, not the wheel-speed filter's: ~8 um
    // against ~4 um here, 3.9 m against 1.0 m after 75 s (0.5 % of the 750 m driven).
    assert!(e_gyro < 4.0 * e_wheels + 1.0, "{e_gyro} vs {e_wheels}");
}

fn shift_after(drive: &Drive, at_s: i64, shift_ns: i64) -> Vec<Stamped<Measurement>> {
    let at = t0(drive) + at_s * S;
    drive
        .measurements
        .iter()
        .map(|m| if m.stamp_ns >= at { Stamped { stamp_ns: m.stamp_ns + shift_ns, ..*m } } else { *m })
        .collect()
}

#[test]
fn clock_jumps_of_years_either_way_are_survived() {
    let drive = garage();
    let years = 3 * 365 * 86_400 * S;
    let at = t0(&drive) + 100 * S;
    for shift in [years, -years] {
        let jumped = shift_after(&drive, 100, shift);
        for kind in KINDS {
            let r = run(&drive, &jumped, kind, None);
            // Stamps before the jump are the drive's own; after it, shifted by `shift`.
            let truth =
                |t: i64| drive.truth_at(if (t0(&drive)..at).contains(&t) { t } else { t - shift }).unwrap();
            let last = r.estimates.last().unwrap();
            let (end, heading) = error_at(&r.estimates, &truth, last.stamp_ns);
            println!(
                "clock jump {:+} years, {}: {end:.3} m {heading:.4} rad at the end; resets {}",
                shift / (365 * 86_400 * S),
                kind.name(),
                r.stats.clock_resets
            );
            assert!(end < 1.0 && heading < 0.05, "{}: {end} {heading}", kind.name());
            assert!(r.estimates.len() > 2000);
        }
    }
}

#[test]
fn duplicated_gnss_messages_change_nothing() {
    let drive = garage();
    let mut doubled = Vec::new();
    for m in &drive.measurements {
        doubled.push(*m);
        if matches!(m.value, Measurement::GnssFix(_) | Measurement::GnssVelocity(_)) {
            doubled.push(*m);
        }
    }
    for kind in KINDS {
        let once = run(&drive, &drive.measurements, kind, None);
        let twice = run(&drive, &doubled, kind, None);
        assert_eq!(once.estimates, twice.estimates);
        assert_eq!(twice.stats.gnss_duplicates as usize, doubled.len() - drive.measurements.len());
    }
}

#[test]
fn a_gap_of_minutes_is_bridged() {
    let drive = garage();
    let (a, b) = (t0(&drive) + 60 * S, t0(&drive) + 180 * S);
    let gapped: Vec<_> =
        drive.measurements.iter().copied().filter(|m| !(a..b).contains(&m.stamp_ns)).collect();
    for kind in KINDS {
        let r = run(&drive, &gapped, kind, None);
        let (after, heading) = error_at(&r.estimates, &|t| drive.truth_at(t).unwrap(), b + 5 * S);
        println!("2-minute gap, {}: {after:.3} m {heading:.4} rad 5 s after", kind.name());
        assert!(after < 1.0 && heading < 0.05, "{}: {after} {heading}", kind.name());
    }
}

#[test]
fn stamps_near_the_start_of_time_are_not_read_as_time_going_backwards() {
    // A filter clock near i64::MIN: the GNSS latency allowance (1 s) once wrapped around there,
    // refusing every later fix as "time went backwards" (and overflowing in debug builds).
    let mut f = wsnav_core::filter::WheelspeedFilter::new(wsnav_core::filter::Config::default()).unwrap();
    let t = i64::MIN + 10;
    f.push_wheels(t, &WheelSample::Angles { left_rad: 0.0, right_rad: 0.0 }).unwrap();
    let fix = GnssFix {
        position: wsnav_core::geo::Geodetic { lat_deg: 37.4, lon_deg: -122.1, alt_m: 10.0 },
        sigma_east_m: 1.0,
        sigma_north_m: 1.0,
    };
    let outcome = f.push_gnss_fix(t + 5, &fix);
    assert!(outcome.is_ok(), "{outcome:?}");
}

/// Seed 50 of `fusion --draws` (a highway drive on a slippery surface, 0.3 % micro-slip), on its
/// noise draw 3: the wheels' yaw over a gyro-health window walks by more than eq. 43's tuned
/// rate noise, so a window that left the fused filter's learnt wheel density out took the healthy
/// gyro for a faulty one in the outage and followed the wheels (16.4 % of the distance off at
/// its end; with the density counted, no fault and 0.15 %).
#[test]
fn a_healthy_gyro_on_a_slippery_highway_is_not_taken_for_a_faulty_one() {
    const CALIBRATION_S: f64 = 120.0;
    const SEED: u64 = 50;
    let mut config = SimConfig::random_wide(SEED);
    // `fusion`'s noise draw 3 (only the noise follows `SimConfig::seed`) and its outage.
    config.seed = noise_seed(SEED, 3);
    let length_m = wide_outage_length_m(SEED);
    let drive = simulate(config).expect("a valid random drive");
    let start_ns = t0(&drive) + (CALIBRATION_S * 1e9) as i64;
    let d0 = drive.truth_at(start_ns).expect("truth at the cut").distance_m;
    let end_ns = drive
        .truth
        .iter()
        .find(|t| t.stamp_ns > start_ns && t.distance_m - d0 >= length_m)
        .expect("the drive covers the outage")
        .stamp_ns;
    assert!(
        end_ns + 5 * S <= t0(&drive) + (drive.config.duration_s * 1e9) as i64,
        "GNSS back before the end"
    );
    let outage = GnssOutage { start_ns, end_ns };
    let fused = run(&drive, &drive.measurements, FilterKind::Fused, Some(outage));
    let truth = |t| drive.truth_at(t).unwrap();
    let (error_m, heading_rad) = error_at(&fused.estimates, &truth, end_ns);
    let pct = 100.0 * error_m / length_m;
    println!(
        "slippery highway: fused {pct:.3} % of {length_m:.0} m, heading {heading_rad:.4} rad; gyro faults {}",
        fused.stats.gyro_faults
    );
    assert_eq!(fused.stats.gyro_faults, 0);
    assert!(pct < 1.0, "{pct} %");
}
