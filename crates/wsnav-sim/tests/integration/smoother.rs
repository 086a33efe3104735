//! The fixed-interval smoother (issue 13, section 1): a GNSS gap bridged from both sides, the
//! smoothed covariance's consistency, frame moves and resets inside the smoothed interval, and
//! what it keeps. The one-hour timing is an ignored test (and the `smooth_hour` example).

use nalgebra::{Matrix3, Vector3};
use wsnav_core::Tuning;
use wsnav_core::filter::wrap_angle;
use wsnav_core::metrics::GnssOutage;
use wsnav_core::session::{FilterKind, Reference, SessionOptions};
use wsnav_core::smoother::Smoothed;
use wsnav_sim::study::{StudyResult, filter_config_for, run_smoothed};
use wsnav_sim::{Drive, Scenario, SimConfig, simulate};

const S: i64 = 1_000_000_000;
const KINDS: [FilterKind; 2] = [FilterKind::Wheelspeed, FilterKind::Gyro];

fn options(outage: Option<GnssOutage>) -> SessionOptions {
    SessionOptions { outage, output_period_ns: 100_000_000, reference: Reference::Truth, warm_start: None }
}

fn smooth(
    drive: &Drive,
    kind: FilterKind,
    tuning: &Tuning,
    outage: Option<GnssOutage>,
) -> (StudyResult, Smoothed) {
    let config = filter_config_for(&drive.config, *tuning);
    run_smoothed(drive, kind, &config, options(outage)).unwrap()
}

/// Position error (m) of an output against the truth.
fn error_m(drive: &Drive, o: &wsnav_core::session::Output) -> f64 {
    let t = drive.truth_at(o.estimate.stamp_ns).unwrap();
    f64::hypot(o.estimate.east_m - t.east_m, o.estimate.north_m - t.north_m)
}

/// The largest forward and smoothed position errors (m) inside `(from_s, to_s)` of the drive.
fn worst_in(drive: &Drive, s: &Smoothed, from_s: f64, to_s: f64) -> (f64, f64) {
    let t0 = drive.config.start_ns;
    let inside = |o: &&wsnav_core::session::Output| {
        let t = (o.estimate.stamp_ns - t0) as f64 * 1e-9;
        t > from_s && t < to_s
    };
    let worst = |outputs: &[wsnav_core::session::Output]| {
        outputs.iter().filter(inside).map(|o| error_m(drive, o)).fold(0.0, f64::max)
    };
    (worst(&s.forward), worst(&s.outputs))
}

/// A garage drive (230 s) with GNSS gone for the two minutes in the middle.
fn garage_gap(seed: u64) -> Drive {
    let mut sim = SimConfig::new(Scenario::Garage, seed);
    sim.gnss_outages_s = vec![(55.0, 175.0)];
    simulate(sim).unwrap()
}

#[test]
fn a_two_minute_gap_is_bridged_from_both_sides() {
    // Six garage drives, the paper's sensors. What is left inside the gap is what the wheels and
    // the gyro cannot tell: the yaw random walk of the differential micro-slip (wheel-speed
    // heading) or of the gyro's angle random walk, some 0.4-0.6 m at mid-gap, which no smoother
    // recovers (with process noise matched to the simulation the smoothed NEES is consistent
    // there and the errors the same). The calibration errors the forward pass drives the gap
    // on are found from both sides: the gyro filter's worst error falls 2.9x on average.
    for kind in KINDS {
        let (mut forward, mut smoothed) = (0.0, 0.0);
        for seed in 1..=6 {
            let drive = garage_gap(seed);
            let (r, s) = smooth(&drive, kind, &Tuning::default(), None);
            assert_eq!(s.outputs.len(), s.forward.len());
            assert_eq!(s.outputs.len(), r.estimates.len());
            assert_eq!(s.stats.breaks, 0);
            let (f, m) = worst_in(&drive, &s, 55.0, 175.0);
            println!("{} seed {seed}: worst in the gap forward {f:.3} m, smoothed {m:.3} m", kind.name());
            forward += f / 6.0;
            smoothed += m / 6.0;
        }
        println!(
            "{}: mean worst forward {forward:.3} m, smoothed {smoothed:.3} m ({:.1}x)",
            kind.name(),
            forward / smoothed
        );
        let (ratio, bound_m) = if kind == FilterKind::Gyro { (2.5, 0.6) } else { (1.4, 0.55) };
        assert!(forward / smoothed > ratio, "{}: {forward} / {smoothed}", kind.name());
        assert!(smoothed < bound_m, "{}: {smoothed}", kind.name());
    }
}

#[test]
fn where_the_errors_are_the_calibration_the_gap_shrinks_five_fold_and_more() {
    // The same gap with quiet sensors (white GNSS of 1 cm, no micro-slip, 2000 ticks/rev, a 1 kHz
    // gyro of 0.016 rad/s per sample): the forward pass drifts on what it had calibrated before the
    // gap, and the smoother, which estimates the calibration from both sides, takes that out.
    let mut sim = SimConfig::new(Scenario::Garage, 1);
    sim.gnss_outages_s = vec![(55.0, 175.0)];
    sim.gnss.white_m = 0.01;
    sim.gnss.markov_m = 0.0;
    sim.gnss.velocity_mps = 0.005;
    sim.surface.micro_slip = 0.0;
    sim.ticks_per_rev = 2000;
    sim.gyro_rate_hz = 1000.0;
    sim.gyro.noise_radps = 0.0005 * 10f64.sqrt();
    sim.gyro.bias_walk_radps_per_sqrt_s = 0.0;
    let drive = simulate(sim).unwrap();
    for kind in KINDS {
        let (_, s) = smooth(&drive, kind, &Tuning::default(), None);
        let (f, m) = worst_in(&drive, &s, 55.0, 175.0);
        println!("{}: worst in the gap forward {f:.3} m, smoothed {m:.3} m ({:.1}x)", kind.name(), f / m);
        assert!(f / m > 5.0, "{}: {f} / {m}", kind.name());
    }
}

#[test]
fn the_smoothed_end_is_the_forward_end_and_never_less_certain() {
    let drive = garage_gap(2);
    for kind in KINDS {
        let (_, s) = smooth(&drive, kind, &Tuning::default(), None);
        let (f, m) = (s.forward.last().unwrap(), s.outputs.last().unwrap());
        assert!((f.estimate.east_m - m.estimate.east_m).abs() < 1e-9);
        assert!((f.estimate.north_m - m.estimate.north_m).abs() < 1e-9);
        assert!(wrap_angle(f.estimate.yaw_rad - m.estimate.yaw_rad).abs() < 1e-12);
        for (f, m) in s.forward.iter().zip(&s.outputs) {
            assert_eq!(f.estimate.stamp_ns, m.estimate.stamp_ns);
            for (vf, vm) in f.state.variances().iter().zip(m.state.variances()) {
                assert!(*vm <= vf * (1.0 + 1e-9) + 1e-18, "{}: {vm} > {vf}", kind.name());
            }
        }
        // The drive's calibration: the smoothed radii, a mean over the drive, no less certain
        // than the forward pass's at the end, and at the truth.
        let c = s.calibration.unwrap();
        let truth = &drive.config.vehicle;
        let sigma_right = c.radius_covariance_m2[0][0].sqrt();
        println!(
            "{}: smoothed radii {:.6} / {:.6} m (truth {:.6} / {:.6}), sigma {:.1} um",
            kind.name(),
            c.radius_right_m,
            c.radius_left_m,
            truth.radius_right_m,
            truth.radius_left_m,
            sigma_right * 1e6
        );
        assert!((c.radius_right_m - truth.radius_right_m).abs() < 4.0 * sigma_right);
        assert!((c.radius_left_m - truth.radius_left_m).abs() < 4.0 * c.radius_covariance_m2[1][1].sqrt());
        assert_eq!(c.gyro.is_some(), kind == FilterKind::Gyro);
    }
}

/// Mean NEES of `[east, north, yaw]` over `seeds` at epochs every 10 s (index k: k * 10 s).
fn smoothed_nees(kind: FilterKind, tuning: &Tuning, matched_sensors: bool, seeds: u64) -> Vec<f64> {
    let mut sums = vec![0.0; 24];
    for seed in 1..=seeds {
        let mut sim = SimConfig::new(Scenario::Garage, seed);
        sim.duration_s = 240.0;
        sim.gnss.markov_m = 0.0;
        sim.gnss.white_m = sim.gnss.reported_sigma_m;
        if matched_sensors {
            sim.ticks_per_rev = 2000;
            sim.gyro_rate_hz = 1000.0;
            sim.gyro.noise_radps *= 10f64.sqrt();
        }
        let drive = simulate(sim).unwrap();
        let t0 = drive.config.start_ns;
        let outage = GnssOutage { start_ns: t0 + 60 * S, end_ns: t0 + 180 * S };
        let (_, s) = smooth(&drive, kind, tuning, Some(outage));
        for (o, c) in s.outputs.iter().zip(&s.pose_covariances) {
            let t = o.estimate.stamp_ns - t0;
            if t % (10 * S) >= 100_000_000 {
                continue;
            }
            let Some(sum) = sums.get_mut((t / (10 * S)) as usize) else { continue };
            let truth = drive.truth_at(o.estimate.stamp_ns).unwrap();
            let e = Vector3::new(
                o.estimate.east_m - truth.east_m,
                o.estimate.north_m - truth.north_m,
                wrap_angle(o.estimate.yaw_rad - truth.yaw_rad),
            );
            let p = Matrix3::from_fn(|i, j| c[i][j]);
            *sum += e.dot(&(p.try_inverse().unwrap() * e)) / seeds as f64;
        }
    }
    sums
}

#[test]
fn smoothed_covariances_are_consistent_where_the_model_is() {
    // 20 garage drives, GNSS gone from 60 s to 180 s. The smoother's covariance is the model's:
    // with process noise matched to the simulated sensors (position noise 1/20 of the default;
    // wheel-speed heading 0.16x, the differential micro-slip's; gyro heading 0.001 rad/sqrt(s),
    // its angle random walk; bias walk 1e-5 rad/s/sqrt(s), its own) and the errors the model has
    // no state for made small (2000 ticks/rev; a 1 kHz gyro, so that integrating the held rate lags
    // turns by 0.25 mrad, not 2.5), 20 x mean NEES ~ chi2(60): two-sided 95 % bounds [2.02, 4.17]
    // before, in the middle of and after the gap. (With the default tuning, tuned for the forward
    // pass, the smoothed NEES is 0.1-0.9 in the gap: as conservative as the forward pass's.)
    const BOUNDS: (f64, f64) = (40.48 / 20.0, 83.30 / 20.0);
    let d = Tuning::default();
    let matched = Tuning {
        process_position_m_per_sqrt_m: d.process_position_m_per_sqrt_m * 0.05,
        process_yaw_wheelspeed_rad_per_sqrt_m: d.process_yaw_wheelspeed_rad_per_sqrt_m * 0.16,
        process_yaw_gyro_rad_per_sqrt_s: 0.001,
        process_gyro_bias_radps_per_sqrt_s: 1e-5,
        ..d
    };
    for kind in KINDS {
        let nees = smoothed_nees(kind, &matched, true, 20);
        println!(
            "{} smoothed mean NEES every 10 s: {:?}",
            kind.name(),
            nees.iter().map(|v| (v * 100.0).round() / 100.0).collect::<Vec<_>>()
        );
        for t_s in [40, 120, 210] {
            let v = nees[t_s / 10];
            assert!((BOUNDS.0..=BOUNDS.1).contains(&v), "{} at {t_s} s: {v}", kind.name());
        }
        // Nowhere far off either.
        assert!(nees[3..23].iter().all(|v| (1.5..5.0).contains(v)), "{}: {nees:?}", kind.name());
    }
}

#[test]
fn frame_moves_inside_the_gap_are_carried_back() {
    // A highway drive: the filter's plane moves every 2 km, twice inside a two-minute gap at
    // 30 m/s; the smoother carries its corrections back through each change of frame.
    let mut sim = SimConfig::new(Scenario::Highway, 4);
    sim.duration_s = 400.0;
    sim.gnss_outages_s = vec![(200.0, 320.0)];
    let drive = simulate(sim).unwrap();
    for kind in KINDS {
        let (r, s) = smooth(&drive, kind, &Tuning::default(), None);
        assert!(r.stats.frame_moves >= 4, "{:?}", r.stats);
        assert_eq!(s.stats.breaks, 0);
        let (f, m) = worst_in(&drive, &s, 200.0, 320.0);
        let (fa, ma) = worst_in(&drive, &s, 20.0, 200.0);
        println!(
            "{}: {} frame moves; worst in the gap forward {f:.2} m, smoothed {m:.2} m; aided {fa:.3} / {ma:.3} m",
            kind.name(),
            r.stats.frame_moves
        );
        assert!(m < 0.6 * f, "{}: {m} vs {f}", kind.name());
        assert!(ma < 0.3, "{}: {ma}", kind.name());
    }
}

#[test]
fn a_reset_breaks_the_interval_for_the_reset_states_only() {
    // The wheels go silent for 3 s in mid-drive (a gap the filter bridges by reopening position):
    // what comes after does not flow back through the reopened position, so the smoothed path
    // before the gap is what it is without the rest of the drive, while the radii, which the
    // reset kept, still smooth across it.
    let mut sim = SimConfig::new(Scenario::Garage, 5);
    sim.duration_s = 200.0;
    let mut drive = simulate(sim).unwrap();
    let t0 = drive.config.start_ns;
    let (gap_from, gap_to) = (t0 + 100 * S, t0 + 103 * S);
    drive.measurements.retain(|m| {
        !(matches!(m.value, wsnav_core::measurement::Measurement::Wheels(_))
            && (gap_from..gap_to).contains(&m.stamp_ns))
    });
    let mut head = drive.clone();
    head.measurements.retain(|m| m.stamp_ns < gap_from);
    for kind in KINDS {
        let (r, whole) = smooth(&drive, kind, &Tuning::default(), None);
        let (_, before) = smooth(&head, kind, &Tuning::default(), None);
        assert_eq!(whole.stats.breaks, 0, "{:?}", r.stats);
        let n = before.outputs.len() - 20;
        let (a, b) = (&whole.outputs[n], &before.outputs[n]);
        // Position: only the mild coupling through yaw and radii, which the reset kept.
        let moved =
            f64::hypot(a.estimate.east_m - b.estimate.east_m, a.estimate.north_m - b.estimate.north_m);
        let radius_change = (a.estimate.radius_left_m - b.estimate.radius_left_m).abs();
        println!(
            "{}: before the wheel gap, the rest of the drive moves the smoothed position {moved:.4} m and the left radius {:.2} um",
            kind.name(),
            radius_change * 1e6
        );
        assert!(moved < 0.05, "{}: {moved}", kind.name());
        assert!(whole.outputs.iter().all(|o| o.estimate.east_m.is_finite()));
    }
}

#[test]
#[ignore = "timing: run with --ignored in release (or the smooth_hour example)"]
fn an_hour_is_smoothed_in_a_thousandth_of_real_time() {
    use std::time::Instant;
    use wsnav_core::session::Session;
    use wsnav_sim::{SimEvent, Simulator};
    let mut sim = SimConfig::new(Scenario::Commercial, 1);
    sim.duration_s = 3600.0;
    sim.truth_rate_hz = 1.0;
    sim.gnss_outages_s = (1..6).map(|k| (f64::from(k) * 600.0, f64::from(k) * 600.0 + 120.0)).collect();
    let config = filter_config_for(&sim, Tuning::default());
    let mut session = Session::new(FilterKind::Gyro, config, options(None)).unwrap();
    session.enable_smoothing();
    let mut busy_s = 0.0;
    for event in Simulator::new(sim).unwrap() {
        if let SimEvent::Measurement(m) = event {
            let t = Instant::now();
            session.push(&m);
            busy_s += t.elapsed().as_secs_f64();
        }
    }
    let t = Instant::now();
    let s = session.smooth().unwrap();
    busy_s += t.elapsed().as_secs_f64();
    println!("an hour: {busy_s:.2} s, {:.0} MB kept, {:?}", s.stats.bytes as f64 / 1e6, s.stats);
    assert!(busy_s < 3.6, "{busy_s} s");
    assert!(s.stats.bytes < 200_000_000, "{} B", s.stats.bytes);
}

#[test]
fn recording_leaves_the_forward_pass_as_it_was() {
    use wsnav_sim::study::run_with;
    let mut sim = SimConfig::new(Scenario::Random, 7);
    sim.duration_s = 120.0;
    let drive = simulate(sim).unwrap();
    for kind in FilterKind::ALL {
        let config = filter_config_for(&drive.config, Tuning::default());
        let plain = run_with(&drive, kind, &config, options(None)).unwrap();
        let (recorded, s) = run_smoothed(&drive, kind, &config, options(None)).unwrap();
        assert_eq!(plain.estimates, recorded.estimates, "{}", kind.name());
        assert_eq!(plain.states, recorded.states, "{}", kind.name());
        assert_eq!(s.forward.iter().map(|o| o.estimate).collect::<Vec<_>>(), plain.estimates);
    }
}
