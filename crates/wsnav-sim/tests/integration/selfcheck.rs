//! Issue 20, the configuration check ([`wsnav_core::check`]) on simulated drives: each
//! misconfiguration of the table is found (the impossible ones as errors naming the
//! value the data imply, the implausible ones followed), and no correct setup raises anything:
//! the paper's scenarios and randomised drives (`SimConfig::random`, `random_wide`).

use wsnav_core::Calibration;
use wsnav_core::Tuning;
use wsnav_core::check::{Finding, Severity, WarmPart};
use wsnav_core::filter::Config;
use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_core::metrics::OutageMetrics;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions, Step};
use wsnav_sim::study::{filter_config_for, outage_for, run_with};
use wsnav_sim::{Drive, Scenario, SimConfig, simulate};

fn drive(scenario: Scenario, seed: u64, duration_s: f64) -> Drive {
    let mut sim = SimConfig::new(scenario, seed);
    sim.duration_s = duration_s;
    simulate(sim).unwrap()
}

/// Push `measurements` through a session of `kind`; the session at the end.
fn run(measurements: &[Stamped<Measurement>], kind: FilterKind, config: &Config) -> Session {
    let mut session = Session::new(kind, *config, SessionOptions::default()).unwrap();
    let mut step = Step::default();
    for m in measurements {
        session.push_into(m, &mut step);
    }
    session
}

/// The drive's measurements with `edit` applied (`None` drops one).
fn edited(drive: &Drive, edit: impl Fn(&Measurement) -> Option<Measurement>) -> Vec<Stamped<Measurement>> {
    drive
        .measurements
        .iter()
        .filter_map(|m| edit(&m.value).map(|value| Stamped { stamp_ns: m.stamp_ns, value }))
        .collect()
}

fn no_gyro(m: &Measurement) -> Option<Measurement> {
    (!matches!(m, Measurement::Gyro { .. })).then_some(*m)
}

fn findings(session: &Session) -> Vec<Finding> {
    session.findings().iter().copied().collect()
}

#[test]
fn exchanged_rear_wheels_are_an_error_with_and_without_a_gyro() {
    let d = drive(Scenario::Garage, 3, 90.0);
    let config = filter_config_for(&d.config, Tuning::default());
    let swap = |m: &Measurement| match *m {
        Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
            Some(Measurement::Wheels(WheelSample::Angles { left_rad: right_rad, right_rad: left_rad }))
        }
        other => Some(other),
    };
    let swapped = edited(&d, swap);
    let without_gyro: Vec<_> = swapped.iter().filter(|m| no_gyro(&m.value).is_some()).copied().collect();
    for (kind, ms) in
        [(FilterKind::Fused, &without_gyro), (FilterKind::Fused, &swapped), (FilterKind::Gyro, &swapped)]
    {
        let s = run(ms, kind, &config);
        let f =
            s.misconfigured().unwrap_or_else(|| panic!("{}: nothing found: {:?}", kind.name(), findings(&s)));
        println!("{}: {f:?}", kind.name());
        let Finding::WheelYaw { ratio, sigma } = f else { panic!("{f:?}") };
        assert!((ratio + 1.0).abs() < 0.1 && sigma < 0.1, "{ratio} +- {sigma}");
        // The gyro is not blamed: it agrees with the GNSS course.
        assert!(!findings(&s).iter().any(|f| matches!(f, Finding::GyroScale { .. })), "{:?}", findings(&s));
    }
}

/// A wheel-speed unit error: speeds from the encoders, 3.6 times too fast (km/h read as m/s).
#[test]
fn wheel_speeds_in_km_h_read_as_m_s_are_an_error() {
    let d = drive(Scenario::Garage, 5, 90.0);
    let config = filter_config_for(&d.config, Tuning::default());
    // The encoder angles as speeds (m/s at the nominal radius) over each 1 ms step, times 3.6.
    let mut last: Option<(i64, f64, f64)> = None;
    let mut speeds = Vec::new();
    for m in &d.measurements {
        match m.value {
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                if let Some((t, l, r)) = last
                    && m.stamp_ns - t >= 10_000_000
                {
                    let dt = (m.stamp_ns - t) as f64 * 1e-9;
                    let k = 3.6 * config.vehicle.wheel_radius_m / dt;
                    speeds.push(Stamped {
                        stamp_ns: m.stamp_ns,
                        value: Measurement::Wheels(WheelSample::Speeds {
                            left_mps: (left_rad - l) * k,
                            right_mps: (right_rad - r) * k,
                        }),
                    });
                    last = Some((m.stamp_ns, left_rad, right_rad));
                } else if last.is_none() {
                    last = Some((m.stamp_ns, left_rad, right_rad));
                }
            }
            _ => speeds.push(*m),
        }
    }
    let config = Config { tuning: Tuning { wheel_tick_rad: 0.0, ..config.tuning }, ..config };
    let s = run(&speeds, FilterKind::Fused, &config);
    let Some(Finding::SpeedScale { severity: Severity::Error, scale, .. }) = s.misconfigured() else {
        panic!("{:?}", findings(&s))
    };
    // 0.31 m nominal against the true ~0.316 m: 1.02 / 3.6.
    assert!((scale * 3.6 - 1.02).abs() < 0.02, "{scale}");
}

#[test]
fn a_track_far_from_the_cars_is_an_error_and_one_a_little_off_is_followed() {
    let d = drive(Scenario::Garage, 6, 120.0);
    let mut config = filter_config_for(&d.config, Tuning::default());
    config.vehicle.track_m = 1.0;
    let s = run(&d.measurements, FilterKind::Fused, &config);
    let Some(Finding::Track { severity: Severity::Error, configured_m, data_m, sigma_m }) = s.misconfigured()
    else {
        panic!("{:?}", findings(&s))
    };
    println!("track 1.0: the data say {data_m:.3} +- {sigma_m:.3} m");
    assert!((configured_m - 1.0).abs() < 1e-12 && (data_m - 1.6).abs() < 0.05, "{data_m}");
    // 15 % under the car's: a warning, and the filter takes the data's track.
    config.vehicle.track_m = 1.36;
    for kind in [FilterKind::Fused, FilterKind::Wheelspeed] {
        let s = run(&d.measurements, kind, &config);
        assert!(s.misconfigured().is_none(), "{:?}", findings(&s));
        let f = findings(&s);
        assert!(
            f.iter().any(|f| matches!(f, Finding::Track { severity: Severity::Warning, data_m, .. } if (data_m - 1.6).abs() < 0.05)),
            "{}: {f:?}",
            kind.name()
        );
        let summary = s.summary();
        assert_eq!(summary.stats.followed_data, 1);
        let (track, _) = summary.last.unwrap().track_and_sigma_m.unwrap();
        assert!((track - 1.6).abs() < 0.05, "{}: the filter's track {track}", kind.name());
    }
}

#[test]
fn a_gyro_in_deg_s_or_turning_the_other_way_is_an_error() {
    // Town: turns of up to 0.3 rad/s, 17 in deg/s (the filters refuse rates beyond 20 rad/s,
    // which the garage's tight corners give in deg/s: a refusal the run warns of).
    let d = drive(Scenario::Town, 7, 120.0);
    let config = filter_config_for(&d.config, Tuning::default());
    for (factor, want) in [(57.29578, 57.3 * 1.01), (-1.0, -1.01)] {
        let ms = edited(&d, |m| match *m {
            Measurement::Gyro { yaw_rate_radps } => {
                Some(Measurement::Gyro { yaw_rate_radps: yaw_rate_radps * factor })
            }
            other => Some(other),
        });
        // Gyro samples beyond 20 rad/s are refused by the filter: the deg/s ones of tight turns.
        let s = run(&ms, FilterKind::Fused, &config);
        let Some(Finding::GyroScale { severity: Severity::Error, scale, .. }) = s.misconfigured() else {
            panic!("{factor}: {:?} {:?} {:?}", findings(&s), s.summary().check, s.summary().refused)
        };
        assert!((scale / want - 1.0).abs() < 0.03, "{factor}: {scale}");
    }
}

#[test]
fn latitude_and_longitude_in_radians_are_an_error() {
    let d = drive(Scenario::Garage, 8, 90.0);
    let config = Config { origin: None, ..filter_config_for(&d.config, Tuning::default()) };
    let ms = edited(&d, |m| match *m {
        Measurement::GnssFix(mut f) => {
            f.position.lat_deg = f.position.lat_deg.to_radians();
            f.position.lon_deg = f.position.lon_deg.to_radians();
            Some(Measurement::GnssFix(f))
        }
        other => Some(other),
    });
    let s = run(&ms, FilterKind::Fused, &config);
    let Some(Finding::PositionScale { ratio }) = s.misconfigured() else { panic!("{:?}", findings(&s)) };
    assert!((ratio * 57.3 - 1.0).abs() < 0.1, "{ratio}");
}

/// The outage table of `kind` on `drive` with GNSS cut over `outage_s`, from `warm`.
fn outage(
    drive: &Drive,
    kind: FilterKind,
    warm: Option<Calibration>,
    outage_s: (f64, f64),
) -> (OutageMetrics, Session) {
    let config = filter_config_for(&drive.config, Tuning::default());
    let options = SessionOptions {
        outage: Some(outage_for(drive, outage_s.0, outage_s.1).unwrap()),
        output_period_ns: 1_000_000_000,
        reference: Reference::Truth,
        warm_start: warm,
    };
    let r = run_with(drive, kind, &config, options).unwrap();
    let mut session = Session::new(kind, config, options).unwrap();
    let mut step = Step::default();
    for m in &drive.measurements {
        session.push_into(m, &mut step);
    }
    (r.metrics.unwrap(), session)
}

#[test]
fn another_cars_calibration_is_dropped_for_a_cold_start() {
    // Yesterday's drive of this car: its calibration.
    let yesterday = drive(Scenario::Garage, 301, 230.0);
    let config = filter_config_for(&yesterday.config, Tuning::default());
    let today = drive(Scenario::Garage, 30, 230.0);
    for kind in [FilterKind::Wheelspeed, FilterKind::Fused] {
        let own = run_with(&yesterday, kind, &config, SessionOptions::default())
            .unwrap()
            .summary
            .calibration
            .unwrap();
        // The same model's car with its differential reversed (the same mean radius, no ids)...
        let reversed =
            Calibration { radius_left_m: own.radius_right_m, radius_right_m: own.radius_left_m, ..own };
        // ...and one whose radii are 10 % larger.
        let larger = Calibration {
            radius_left_m: own.radius_left_m * 1.1,
            radius_right_m: own.radius_right_m * 1.1,
            ..own
        };
        let (cold, _) = outage(&today, kind, None, (120.0, -5.0));
        let (warm, s) = outage(&today, kind, Some(own), (120.0, -5.0));
        assert_eq!(s.summary().stats.calibration_dropped, 0, "{}: {:?}", kind.name(), findings(&s));
        for (name, wrong, part) in
            [("reversed", reversed, WarmPart::Differential), ("larger", larger, WarmPart::MeanRadius)]
        {
            let (m, s) = outage(&today, kind, Some(wrong), (120.0, -5.0));
            let at = s.summary().calibration_pre_outage.unwrap();
            println!(
                "{} {name}: {:.2} m ({:.3} %) against cold {:.2} m, own {:.2} m; {:?}; radii at the outage {:.5} {:.5}, true {:.5} {:.5}",
                kind.name(),
                m.position_error_m,
                m.position_error_pct,
                cold.position_error_m,
                warm.position_error_m,
                findings(&s),
                at.radius_left_m,
                at.radius_right_m,
                today.config.vehicle.radius_left_m,
                today.config.vehicle.radius_right_m
            );
            assert!(
                findings(&s).iter().any(|f| matches!(f, Finding::WarmStart { part: p, .. } if *p == part)),
                "{} {name}: {:?}",
                kind.name(),
                findings(&s)
            );
            assert_eq!(s.summary().stats.calibration_dropped, 1);
            // As close as the correct setups: within a fifth of a per cent of the distance (a
            // 100 s outage; the cold and the own calibration's end 0.1-0.6 m off).
            assert!(m.position_error_pct < 0.2, "{} {name}", kind.name());
            let truth = today.config.vehicle;
            assert!((at.radius_left_m - truth.radius_left_m).abs() < 1e-4, "{} {name}: {at:?}", kind.name());
            assert!(
                (at.radius_right_m - truth.radius_right_m).abs() < 1e-4,
                "{} {name}: {at:?}",
                kind.name()
            );
        }
    }
}

/// One drive of a sweep: the findings on its correct setup.
fn alarms(sim: SimConfig) -> Vec<Finding> {
    let d = simulate(sim).unwrap();
    let config = filter_config_for(&d.config, Tuning::default());
    findings(&run(&d.measurements, FilterKind::Fused, &config))
}

/// No correct setup raises anything: the paper's scenarios and families at 230 s, and random
/// drives cut to 80 s (the check judges within its first 30-60 s of driving). The long version,
/// 200 seeds of each generator at full length, is `no_false_alarm_on_400_random_drives`.
#[test]
fn no_false_alarm_on_correct_setups() {
    let mut sims: Vec<(String, SimConfig)> = Vec::new();
    for seed in 0..12 {
        for (name, mut sim) in
            [("random", SimConfig::random(seed)), ("random_wide", SimConfig::random_wide(seed))]
        {
            sim.stretch(80.0);
            sims.push((format!("{name} {seed}"), sim));
        }
    }
    for s in [Scenario::Garage, Scenario::Commercial, Scenario::SpareTyre, Scenario::AntennaOverCg] {
        let mut sim = SimConfig::new(s, 2);
        sim.duration_s = 120.0;
        sims.push((s.name().to_owned(), sim));
    }
    let raised: Vec<String> = std::thread::scope(|scope| {
        let handles: Vec<_> = sims
            .chunks(sims.len().div_ceil(2))
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .flat_map(|(name, sim)| {
                            alarms(sim.clone()).into_iter().map(move |f| format!("{name}: {f:?}"))
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert!(raised.is_empty(), "{raised:#?}");
}

#[test]
#[ignore = "about 10 minutes on two cores: cargo test --release -p wsnav-sim -- --ignored no_false_alarm"]
fn no_false_alarm_on_400_random_drives() {
    let seeds: Vec<u64> = (0..200).collect();
    let raised: Vec<String> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .chunks(100)
            .map(|chunk| {
                scope.spawn(move || {
                    let mut out = Vec::new();
                    for &seed in chunk {
                        for (name, sim) in [
                            ("random", SimConfig::random(seed)),
                            ("random_wide", SimConfig::random_wide(seed)),
                        ] {
                            out.extend(alarms(sim).into_iter().map(|f| format!("{name} {seed}: {f:?}")));
                        }
                    }
                    out
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert!(raised.is_empty(), "{raised:#?}");
}

/// Real cars' effective tracks are 4-10 % under their spec sheet's (tyre scrub): a configured
/// track that much above the car's raises nothing (down to 0.85: the largest scrub and the
/// check's own scatter together); 22 % under or 12 % over is a warning the filter follows.
#[test]
fn a_spec_sheet_track_above_the_effective_one_raises_nothing() {
    let d = drive(Scenario::Garage, 12, 120.0);
    let base = filter_config_for(&d.config, Tuning::default());
    let truth_m = d.config.vehicle.track_m;
    for kind in [FilterKind::Fused, FilterKind::Wheelspeed] {
        for effective_over_nominal in [0.96, 0.93, 0.90, 0.85] {
            let mut config = base;
            config.vehicle.track_m = truth_m / effective_over_nominal;
            let s = run(&d.measurements, kind, &config);
            let f = findings(&s);
            println!(
                "{} at {effective_over_nominal}: {:?} {f:?}",
                kind.name(),
                s.summary().check.track_ratio
            );
            assert!(f.is_empty(), "{} at {effective_over_nominal}: {f:?}", kind.name());
            let (ratio, _) = s.summary().check.track_ratio.unwrap();
            assert!((ratio - effective_over_nominal).abs() < 0.01, "{ratio}");
        }
        for effective_over_nominal in [0.78, 1.12] {
            let mut config = base;
            config.vehicle.track_m = truth_m / effective_over_nominal;
            let s = run(&d.measurements, kind, &config);
            let f = findings(&s);
            assert!(
                matches!(f[..], [Finding::Track { severity: Severity::Warning, data_m, .. }] if (data_m - truth_m).abs() < 0.03),
                "{} at {effective_over_nominal}: {f:?}",
                kind.name()
            );
        }
    }
}

/// Two correct setups that once stopped the run (the CLI's fault property found them): stop
/// and go on a straight road, where the GNSS course's noise spreads 0.06 rad while neither the
/// wheels nor the gyro turn (their slopes of zero are no exchanged wheels and no dead gyro: the
/// fits are judged only where the sensor follows the course, r2 >= 0.95, or the course spreads
/// 0.5 rad, or the other sensor confirms the turn), and a wheel sensor stuck for 6 s that then
/// catches up at once. Here the filter rebuilds the stuck wheel and the levels fit absorbs the
/// catch-up; through the MCAP reader, with a frozen block before it, the catch-up read as a
/// wheel yaw 24 times the course's, which the check now leaves out (wheels turning apart by more
/// than half their summed turns end a stretch): `cli/faults`
/// `random_faults_on_random_drives_end_within_the_bound_or_say_why` holds that case.
#[test]
fn a_straight_stop_and_go_and_a_stuck_wheel_raise_nothing() {
    let mut sim = SimConfig::random(14_378_647_642_854_464_369);
    sim.duration_s = 90.0;
    sim.gnss_outages_s.clear();
    let d = simulate(sim).unwrap();
    let config = filter_config_for(&d.config, Tuning::default());
    for kind in [FilterKind::Fused, FilterKind::Wheelspeed, FilterKind::Gyro] {
        let s = run(&d.measurements, kind, &config);
        let f = findings(&s);
        let q = s.summary().check.fit_quality;
        println!("straight stop-and-go, {}: fit r2 and spread {q:?}", kind.name());
        assert!(f.is_empty(), "{}: {f:?}", kind.name());
    }
    let mut sim = SimConfig::random(14_842_474_986_172_350_316);
    sim.duration_s = 90.0;
    sim.gnss_outages_s.clear();
    let d = simulate(sim).unwrap();
    let config = filter_config_for(&d.config, Tuning::default());
    let t0 = d.measurements[0].stamp_ns;
    let (from, to) = (t0 + 51_300_000_000, t0 + 57_000_000_000);
    // Held, then 20 s of turns more at once (what the frozen block and the stuck sensor of the
    // property's case gave through the MCAP reader: 227 rad in one sample).
    let mut held = None;
    let stuck: Vec<Stamped<Measurement>> = d
        .measurements
        .iter()
        .map(|m| match m.value {
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) if m.stamp_ns >= from => {
                let right_rad =
                    if m.stamp_ns < to { *held.get_or_insert(right_rad) } else { right_rad + 120.0 };
                Stamped {
                    stamp_ns: m.stamp_ns,
                    value: Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }),
                }
            }
            _ => *m,
        })
        .collect();
    for kind in [FilterKind::Fused, FilterKind::Wheelspeed, FilterKind::Gyro] {
        let s = run(&stuck, kind, &config);
        assert!(s.summary().stats.wheel_stuck > 0, "{}: the stuck wheel unnoticed", kind.name());
        let f = findings(&s);
        assert!(f.is_empty(), "{} with a stuck wheel: {f:?}", kind.name());
        assert!(
            s.summary().check.track_ratio.is_some_and(|(k, _)| (k - 1.0).abs() < 0.05),
            "{:?}",
            s.summary().check
        );
    }
}
