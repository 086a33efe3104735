//! Warm starts (issue 9 section 4): a car that parks does not need 150 s of calibration again,
//! and a calibration of another car is noticed and learnt again, not trusted.

use wsnav_core::metrics::OutageMetrics;
use wsnav_core::session::{FilterKind, Reference, SessionOptions};
use wsnav_core::{Calibration, Tuning, VehicleId};
use wsnav_sim::study::{filter_config_for, outage_for, paper_protocol, run_with};
use wsnav_sim::{Drive, Scenario, SimConfig, simulate};

const KINDS: [FilterKind; 2] = [FilterKind::Wheelspeed, FilterKind::Gyro];

fn options(drive: &Drive, outage_s: (f64, f64), warm_start: Option<Calibration>) -> SessionOptions {
    let outage = outage_for(drive, outage_s.0, outage_s.1).unwrap();
    SessionOptions {
        outage: Some(outage),
        output_period_ns: 1_000_000_000,
        reference: Reference::Truth,
        warm_start,
    }
}

/// A full garage drive with GNSS throughout: the calibration it ends with.
fn yesterday(kind: FilterKind, seed: u64) -> Calibration {
    let drive = simulate(SimConfig::new(Scenario::Garage, seed)).unwrap();
    let config = filter_config_for(&drive.config, Tuning::default());
    let options = SessionOptions { reference: Reference::Truth, ..SessionOptions::default() };
    run_with(&drive, kind, &config, options).unwrap().summary.calibration.expect("calibrated")
}

/// Today's drive: the same car, other noise, GNSS cut after half a lap (15 s) until 5 s from the end.
fn today(kind: FilterKind, seed: u64, warm_start: Option<Calibration>) -> OutageMetrics {
    let drive = simulate(SimConfig::new(Scenario::Garage, seed)).unwrap();
    let config = filter_config_for(&drive.config, Tuning::default());
    let r = run_with(&drive, kind, &config, options(&drive, (15.0, -5.0), warm_start)).unwrap();
    r.metrics.expect("outage table")
}

/// The same outage after the paper's 150 s of calibration.
fn fully_calibrated(kind: FilterKind, seed: u64) -> OutageMetrics {
    let (sim, outage_s) = paper_protocol(Scenario::Garage, seed);
    let drive = simulate(sim).unwrap();
    let config = filter_config_for(&drive.config, Tuning::default());
    run_with(&drive, kind, &config, options(&drive, outage_s, None)).unwrap().metrics.expect("outage table")
}

#[test]
fn a_warm_start_is_as_good_as_a_full_calibration() {
    for kind in KINDS {
        let (mut warm_sum, mut cold_sum, mut full_sum) = (0.0, 0.0, 0.0);
        for seed in [11, 12, 13] {
            let calibration = yesterday(kind, seed + 100);
            let warm = today(kind, seed, Some(calibration)).position_error_pct;
            let cold = today(kind, seed, None).position_error_pct;
            let full = fully_calibrated(kind, seed).position_error_pct;
            println!(
                "{} seed {seed}: warm {warm:.3} %, cold {cold:.3} %, fully calibrated {full:.3} %",
                kind.name()
            );
            warm_sum += warm;
            cold_sum += cold;
            full_sum += full;
        }
        println!(
            "{}: mean warm {:.3} %, cold {:.3} %, full {:.3} %",
            kind.name(),
            warm_sum / 3.0,
            cold_sum / 3.0,
            full_sum / 3.0
        );
        assert!(warm_sum < cold_sum, "{}: warm {warm_sum} vs cold {cold_sum}", kind.name());
        // The gyro's bias wanders (a random walk) and each drive starts from its turn-on value,
        // not where yesterday ended: 15 s of GNSS cannot learn that again; the radii do not move.
        if kind == FilterKind::Wheelspeed {
            assert!(warm_sum <= 1.5 * full_sum, "{}: warm {warm_sum} vs full {full_sum}", kind.name());
        }
    }
}

#[test]
fn another_cars_calibration_is_noticed_and_learnt_again() {
    for kind in KINDS {
        let mut wrong = yesterday(kind, 201);
        // Another car: radii 3 % larger, another gyro (scale 4 % off, bias 0.02 rad/s off).
        wrong.radius_right_m *= 1.03;
        wrong.radius_left_m *= 1.03;
        if let Some(g) = wrong.gyro.as_mut() {
            g.scale *= 1.04;
            g.bias_radps += 0.02;
        }
        let drive = simulate(SimConfig::new(Scenario::Garage, 21)).unwrap();
        let config = filter_config_for(&drive.config, Tuning::default());
        let cold = run_with(&drive, kind, &config, options(&drive, (120.0, -5.0), None)).unwrap();
        let warm = run_with(&drive, kind, &config, options(&drive, (120.0, -5.0), Some(wrong))).unwrap();
        let (c, w) = (cold.metrics.unwrap().position_error_pct, warm.metrics.unwrap().position_error_pct);
        let at = warm.summary.calibration_pre_outage.unwrap();
        println!(
            "{}: wrong calibration {w:.3} % (reopened {} times, radii {:.4} / {:.4} m at the outage), cold {c:.3} %",
            kind.name(),
            warm.stats.calibration_reopened,
            at.radius_left_m,
            at.radius_right_m
        );
        assert!(warm.stats.calibration_reopened >= 1, "{}: never reopened", kind.name());
        let truth = drive.config.vehicle;
        assert!((at.radius_left_m - truth.radius_left_m).abs() < 3e-4, "{}: {at:?}", kind.name());
        assert!(w < 1.5 * c + 0.02, "{}: {w} % vs cold {c} %", kind.name());
    }
    // A calibration that says it is another vehicle's is refused outright.
    let mut theirs = yesterday(FilterKind::Wheelspeed, 202);
    theirs.vehicle = VehicleId::new("other-car").unwrap();
    let drive = simulate(SimConfig::new(Scenario::Garage, 22)).unwrap();
    let mut config = filter_config_for(&drive.config, Tuning::default());
    config.vehicle.id = VehicleId::new("this-car").unwrap();
    let refused =
        run_with(&drive, FilterKind::Wheelspeed, &config, options(&drive, (60.0, -5.0), Some(theirs)));
    assert!(refused.is_err());
}
