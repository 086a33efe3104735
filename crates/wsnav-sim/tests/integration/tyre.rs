//! Tyre alerts from the radii (issue 13, section 2): a slow puncture reported for its wheel, both
//! tyres deflating, the filter following the change, a tyre changed at a stop, and silence in
//! normal driving, through a stuck wheel sensor and on the real RAV4 segment. The ten hours of
//! normal driving are the `tyre_quiet` example; here a shorter mix.

use std::path::Path;

use wsnav_core::Tuning;
use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_core::tyre::{TyreConfig, TyreEvent, TyreEventKind, Wheel};
use wsnav_core::{Config, Vehicle};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Drive, Puncture, RearWheel, Scenario, SimConfig, TyreChange, simulate};

const S: i64 = 1_000_000_000;
const KINDS: [FilterKind; 2] = [FilterKind::Wheelspeed, FilterKind::Gyro];

fn options() -> SessionOptions {
    SessionOptions {
        outage: None,
        output_period_ns: 1_000_000_000,
        reference: Reference::Truth,
        warm_start: None,
    }
}

/// Run `kind` with the tyre monitor over `measurements`; the events, and the session at the end.
fn watch(
    measurements: &[Stamped<Measurement>],
    kind: FilterKind,
    config: &Config,
    tyres: TyreConfig,
) -> (Vec<TyreEvent>, Session) {
    let mut session = Session::new(kind, *config, options()).unwrap();
    session.enable_tyre_monitor(tyres);
    let mut events = Vec::new();
    for m in measurements {
        events.extend(session.push(m).tyre_events.iter().copied());
    }
    (events, session)
}

fn alerts(events: &[TyreEvent]) -> Vec<TyreEvent> {
    events.iter().filter(|e| e.kind != TyreEventKind::RadiiNotObservable).copied().collect()
}

/// A garage drive of `duration_s` with a puncture of `drop_m` on `wheel` from 300 s to 360 s.
fn punctured(seed: u64, wheel: RearWheel, drop_m: f64, duration_s: f64) -> Drive {
    let mut sim = SimConfig::new(Scenario::Garage, seed);
    sim.duration_s = duration_s;
    sim.tyres.puncture = Some(Puncture { wheel, start_s: 300.0, duration_s: 60.0, drop_m });
    simulate(sim).unwrap()
}

fn seconds(drive: &Drive, stamp_ns: i64) -> f64 {
    (stamp_ns - drive.config.start_ns) as f64 * 1e-9
}

#[test]
fn half_a_millimetre_on_one_tyre_is_reported_for_that_wheel_within_two_minutes() {
    for (seed, wheel, name) in
        [(3, RearWheel::Left, Wheel::RearLeft), (4, RearWheel::Right, Wheel::RearRight)]
    {
        let drive = punctured(seed, wheel, 0.5e-3, 540.0);
        let config = filter_config_for(&drive.config, Tuning::default());
        for kind in KINDS {
            let (events, _) = watch(&drive.measurements, kind, &config, TyreConfig::default());
            let alerts = alerts(&events);
            let first = alerts.first().unwrap_or_else(|| panic!("{} seed {seed}: no alert", kind.name()));
            let t = seconds(&drive, first.stamp_ns);
            println!(
                "{} seed {seed}, 0.5 mm on {}: {} at {t:.1} s ({:+.1} s after the drop ended), {:.0} um (sigma {:.0}); {} alerts",
                kind.name(),
                name.name(),
                first.kind.name(),
                t - 360.0,
                first.size_m * 1e6,
                first.sigma_m * 1e6,
                alerts.len()
            );
            assert!(t <= 360.0 + 120.0, "{}: {t}", kind.name());
            assert!(
                alerts.iter().all(|e| e.kind == TyreEventKind::RadiusDrop && e.wheel == Some(name)),
                "{alerts:?}"
            );
            assert!(first.size_m > 2.0 * first.sigma_m);
        }
    }
}

#[test]
fn a_millimetre_on_both_tyres_is_reported_for_both_within_three_minutes_and_followed() {
    let drive = punctured(3, RearWheel::Both, 1e-3, 500.0);
    let config = filter_config_for(&drive.config, Tuning::default());
    let truth = drive.truth.last().unwrap();
    for kind in KINDS {
        let (events, session) = watch(&drive.measurements, kind, &config, TyreConfig::default());
        let alerts = alerts(&events);
        let first = alerts.first().expect("an alert");
        let t = seconds(&drive, first.stamp_ns);
        let both: Vec<_> = alerts.iter().filter(|e| e.stamp_ns == first.stamp_ns).map(|e| e.wheel).collect();
        assert!(t <= 360.0 + 180.0, "{}: {t}", kind.name());
        assert_eq!(both, [Some(Wheel::RearRight), Some(Wheel::RearLeft)]);
        assert!(alerts.iter().all(|e| e.kind == TyreEventKind::RadiusDrop));
        // The filter follows: 140 s after the drop ended its radii are within 0.1 mm (without the
        // monitor's reopening they are still 0.6 mm behind).
        let e = session.summary().last.unwrap();
        let (lag_left, lag_right) =
            (e.radius_left_m - truth.radius_left_m, e.radius_right_m - truth.radius_right_m);
        println!(
            "{}: 1 mm on both: {} at {t:.1} s ({:+.1} s after the end); radii 140 s after the end off by {:.0} / {:.0} um",
            kind.name(),
            first.kind.name(),
            t - 360.0,
            lag_left * 1e6,
            lag_right * 1e6
        );
        assert!(lag_left.abs() < 1e-4 && lag_right.abs() < 1e-4, "{lag_left} {lag_right}");
        let mut unwatched = Session::new(kind, config, options()).unwrap();
        for m in &drive.measurements {
            unwatched.push(m);
        }
        let e = unwatched.summary().last.unwrap();
        assert!(e.radius_left_m - truth.radius_left_m > 4e-4, "{}", e.radius_left_m - truth.radius_left_m);
    }
}

#[test]
fn normal_driving_raises_no_alert() {
    // A shorter mix than the tyre_quiet example's ten hours: a commercial half hour (bumps,
    // crown, braking) with two-minute outages, a spare tyre fitted from the start, a braking
    // garage, and random drives (lever arms, GNSS 1-20 Hz with multipath, gyro grades, routes),
    // every other one with a minute of outage.
    let mut drives = Vec::new();
    for (scenario, duration_s) in
        [(Scenario::Commercial, 1800.0), (Scenario::SpareTyre, 900.0), (Scenario::GarageBraking, 900.0)]
    {
        let mut sim = SimConfig::new(scenario, 2);
        sim.duration_s = duration_s;
        sim.gnss_outages_s = vec![(600.0, 720.0), (1200.0, 1320.0)];
        drives.push(sim);
    }
    for seed in 101..=110 {
        // Stretched to 15 minutes: a 200-600 s drive ends before the monitor has learnt.
        let mut sim = SimConfig::random(seed);
        sim.stretch(900.0);
        if seed % 2 == 0 {
            let mid = 0.5 * sim.duration_s;
            sim.gnss_outages_s = vec![(mid, mid + 60.0)];
        }
        drives.push(sim);
    }
    let mut watched = 0;
    for sim in drives {
        let name = sim.scenario.name();
        let seed = sim.seed;
        let drive = simulate(sim).unwrap();
        let config = filter_config_for(&drive.config, Tuning::default());
        for kind in KINDS {
            let (events, session) = watch(&drive.measurements, kind, &config, TyreConfig::default());
            let alerts = alerts(&events);
            let w = session.tyre_monitor().unwrap().watching();
            println!(
                "{name} {seed} {}: {:.0} s, watching {w}",
                kind.name(),
                seconds(&drive, drive.measurements.last().unwrap().stamp_ns)
            );
            watched += usize::from(w);
            assert!(alerts.is_empty(), "{name} {seed} {}: {alerts:?}", kind.name());
        }
    }
    assert!(watched >= 14, "{watched}");
}

#[test]
fn a_stuck_wheel_sensor_is_not_a_deflation() {
    // The left encoder stops reporting new angles for 20 s at 400 s while the car drives on.
    let mut sim = SimConfig::new(Scenario::Garage, 6);
    sim.duration_s = 600.0;
    let mut drive = simulate(sim).unwrap();
    let t0 = drive.config.start_ns;
    let mut held = None;
    for m in &mut drive.measurements {
        if let Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) = m.value
            && (t0 + 400 * S..t0 + 420 * S).contains(&m.stamp_ns)
        {
            let l = *held.get_or_insert(left_rad);
            m.value = Measurement::Wheels(WheelSample::Angles { left_rad: l, right_rad });
        }
    }
    let config = filter_config_for(&drive.config, Tuning::default());
    for kind in KINDS {
        let (events, session) = watch(&drive.measurements, kind, &config, TyreConfig::default());
        assert!(session.summary().stats.wheel_stuck >= 1);
        assert!(session.tyre_monitor().unwrap().watching());
        let alerts = alerts(&events);
        println!(
            "{}: stuck left sensor: {} events {:?}",
            kind.name(),
            events.len(),
            events.iter().map(|e| e.kind.name()).collect::<Vec<_>>()
        );
        assert!(alerts.is_empty(), "{}: {alerts:?}", kind.name());
    }
}

#[test]
fn a_tyre_changed_at_a_stop_is_its_own_event_and_the_new_baseline() {
    // Stop and go: after 750 s, at the first standstill, the right tyre is changed for one
    // 0.8 mm larger (within the filter's gate on the speed; larger steps are said to be
    // unobservable until the filter has them).
    let mut sim = SimConfig::new(Scenario::StopAndGo, 3);
    sim.duration_s = 1100.0;
    sim.tyres.change = Some(TyreChange { wheel: RearWheel::Right, at_s: 750.0, step_m: 0.8e-3 });
    let drive = simulate(sim).unwrap();
    let config = filter_config_for(&drive.config, Tuning::default());
    for kind in KINDS {
        let (events, session) = watch(&drive.measurements, kind, &config, TyreConfig::default());
        let alerts = alerts(&events);
        println!("{}: {alerts:?}", kind.name());
        assert_eq!(alerts.len(), 1, "{}: {alerts:?}", kind.name());
        let e = alerts[0];
        assert_eq!((e.kind, e.wheel), (TyreEventKind::TyreChanged, Some(Wheel::RearRight)));
        assert!((e.size_m - 0.8e-3).abs() < 0.3e-3, "{}", e.size_m);
        let baseline = session.tyre_monitor().unwrap().baseline_m().unwrap();
        assert!((baseline[0] - e.size_m - drive.config.vehicle.radius_right_m).abs() < 0.2e-3);
    }
}

#[test]
fn gnss_gone_while_driving_is_said_once_not_guessed() {
    let mut sim = SimConfig::new(Scenario::Garage, 7);
    sim.duration_s = 600.0;
    sim.tyres.puncture =
        Some(Puncture { wheel: RearWheel::Left, start_s: 400.0, duration_s: 60.0, drop_m: 1e-3 });
    sim.gnss_outages_s = vec![(380.0, 600.0)];
    let drive = simulate(sim).unwrap();
    let config = filter_config_for(&drive.config, Tuning::default());
    for kind in KINDS {
        let (events, _) = watch(&drive.measurements, kind, &config, TyreConfig::default());
        let kinds: Vec<_> = events.iter().map(|e| e.kind).collect();
        // The puncture in the outage is not seen: the monitor says it cannot see, once.
        assert_eq!(kinds, [TyreEventKind::RadiiNotObservable], "{}", kind.name());
        assert!(seconds(&drive, events[0].stamp_ns) < 395.0);
    }
}

/// One of the RAV4 CSVs: its header's columns and the rows.
fn csv(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/comma2k19").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap()
}

#[test]
fn the_real_rav4_segment_raises_no_alert() {
    // tests/data/comma2k19 as tests/test_comma2k19.py configures it: CAN rear wheel speeds
    // (m/s), the CAN yaw rate as the gyro, u-blox fixes (1 m assumed) and velocities from speed
    // and bearing. Sixty seconds are less than the monitor's calibration and learning (3 minutes
    // by default: with the defaults it never watches here), so it runs with 10 s of each and a
    // 1 mm design drop (its radii must then be steady within 0.25 mm, not 0.05 mm, over the 10 s):
    // it then watches the last half of the segment.
    let ns = |t_s: f64| (t_s * 1e9).round() as i64;
    let mut measurements = Vec::new();
    let (h, rows) = csv("wheel_speeds.csv");
    let (t, l, r) = (column(&h, "t_boot_s"), column(&h, "rl_mps"), column(&h, "rr_mps"));
    for row in &rows {
        let value = Measurement::Wheels(WheelSample::Speeds { left_mps: row[l], right_mps: row[r] });
        measurements.push(Stamped { stamp_ns: ns(row[t]), value });
    }
    let (h, rows) = csv("can_kinematics_0x24.csv");
    let (t, y) = (column(&h, "t_boot_s"), column(&h, "yaw_rate_deg_s"));
    for row in &rows {
        measurements.push(Stamped {
            stamp_ns: ns(row[t]),
            value: Measurement::Gyro { yaw_rate_radps: row[y].to_radians() },
        });
    }
    let (h, rows) = csv("gnss_ublox_fix.csv");
    let c = |n| column(&h, n);
    let (t, lat, lon, alt, speed, bearing) =
        (c("t_boot_s"), c("lat_deg"), c("lon_deg"), c("alt_m"), c("speed_mps"), c("bearing_deg"));
    for row in &rows {
        let position = Geodetic { lat_deg: row[lat], lon_deg: row[lon], alt_m: row[alt] };
        let fix = GnssFix { position, sigma_east_m: f64::NAN, sigma_north_m: f64::NAN };
        measurements.push(Stamped { stamp_ns: ns(row[t]), value: Measurement::GnssFix(fix) });
        let b = row[bearing].to_radians();
        let v = GnssVelocity {
            east_mps: row[speed] * b.sin(),
            north_mps: row[speed] * b.cos(),
            sigma_mps: f64::NAN,
        };
        measurements.push(Stamped { stamp_ns: ns(row[t]), value: Measurement::GnssVelocity(v) });
    }
    measurements.sort_by_key(|m| (m.stamp_ns, m.value.rank()));
    let mut config = Config {
        vehicle: Vehicle { track_m: 1.62, wheel_radius_m: 0.36, ..Vehicle::default() },
        ..Config::default()
    };
    config.tuning.wheel_tick_rad = 0.0;
    config.tuning.gnss_position_sigma_m = 1.0;
    config.tuning.gnss_speed_sigma_mps = 0.05;
    config.tuning.gnss_course_sigma_rad = 0.01;
    let quick = TyreConfig {
        settle_s: 10.0,
        learn_s: 10.0,
        settled_sigma_m: 5e-3,
        design_drop_m: 1e-3,
        ..TyreConfig::default()
    };
    for kind in KINDS {
        let (events, session) = watch(&measurements, kind, &config, quick);
        let monitor = session.tyre_monitor().unwrap();
        println!(
            "{}: RAV4: {} events, watching {}, statistic {:.2}: {events:?} {:?}",
            kind.name(),
            events.len(),
            monitor.watching(),
            monitor.statistic(),
            session.summary().stats
        );
        assert_eq!(session.summary().refused_total(), 0);
        assert!(monitor.watching(), "{}: the monitor never watched", kind.name());
        assert!(alerts(&events).is_empty(), "{}: {events:?}", kind.name());
    }
}

/// Issue 20: a tyre changed at a stop for one 2 % larger (+6.3 mm on the right): beyond the
/// filter's gate on the GNSS speed, so its radius stayed 6 mm off for as long as one drove. The
/// innovations after the standstill reopen the radii: the radius is back within half a
/// millimetre within a minute of driving, the monitor says `tyre_changed` for the right wheel,
/// and a later outage ends as close as the same drive's without the change.
#[test]
fn a_tyre_two_per_cent_larger_after_a_stop_is_taken_within_a_minute() {
    let make = |step_m: f64| {
        let mut sim = SimConfig::new(Scenario::StopAndGo, 3);
        sim.duration_s = 1100.0;
        if step_m > 0.0 {
            sim.tyres.change = Some(TyreChange { wheel: RearWheel::Right, at_s: 750.0, step_m });
        }
        simulate(sim).unwrap()
    };
    let (changed, unchanged) = (make(0.02 * 0.3162), make(0.0));
    let config = filter_config_for(&changed.config, Tuning::default());
    for kind in [FilterKind::Fused, FilterKind::Wheelspeed, FilterKind::Gyro] {
        let outage = wsnav_sim::study::outage_for(&changed, 900.0, -5.0).unwrap();
        let options = SessionOptions { outage: Some(outage), ..options() };
        let mut results = Vec::new();
        for drive in [&changed, &unchanged] {
            let mut session = Session::new(kind, config, options).unwrap();
            session.enable_tyre_monitor(TyreConfig::default());
            let (mut events, mut driven_s, mut off_after_minute) = (Vec::new(), 0.0, f64::NAN);
            let mut truth = drive.truth.iter().peekable();
            let mut last_ns = 0;
            for m in &drive.measurements {
                let step = session.push(m);
                events.extend(step.tyre_events.iter().copied());
                while let Some(t) = truth.next_if(|t| t.stamp_ns <= m.stamp_ns) {
                    session.push_truth(&wsnav_sim::study::truth_of(t));
                    let t_s = seconds(drive, t.stamp_ns);
                    if t_s > 755.0 && t.speed_mps > 1.0 {
                        driven_s += (t.stamp_ns - last_ns) as f64 * 1e-9;
                    }
                    last_ns = t.stamp_ns;
                    if driven_s >= 60.0 && off_after_minute.is_nan() {
                        let c = session.summary().calibration.unwrap();
                        off_after_minute = c.radius_right_m - t.radius_right_m;
                        println!(
                            "{}: after a minute of driving ({t_s:.0} s) the right radius is {:+.3} mm off",
                            kind.name(),
                            off_after_minute * 1e3
                        );
                    }
                }
            }
            let m = session.summary().metrics.unwrap();
            results.push((m, events, off_after_minute, session.summary().stats.radius_steps));
        }
        let ((with, events, off, steps), (without, quiet, _, steps_without)) = (&results[0], &results[1]);
        println!(
            "{}: outage {:.2} m ({:.3} %) with the change, {:.2} m without; {steps} radius steps; {:?}",
            kind.name(),
            with.position_error_m,
            with.position_error_pct,
            without.position_error_m,
            alerts(events)
        );
        assert_eq!((*steps, *steps_without), (1, 0), "{}", kind.name());
        assert!(off.abs() < 0.5e-3, "{}: {off}", kind.name());
        let alerts_of = alerts;
        let alerts = alerts_of(events);
        assert_eq!(alerts.len(), 1, "{}: {alerts:?}", kind.name());
        assert_eq!((alerts[0].kind, alerts[0].wheel), (TyreEventKind::TyreChanged, Some(Wheel::RearRight)));
        assert!((alerts[0].size_m - 0.02 * 0.3162).abs() < 0.5e-3, "{}", alerts[0].size_m);
        assert!(alerts_of(quiet).is_empty(), "{}: {quiet:?}", kind.name());
        assert!(with.position_error_m < 1.5 * without.position_error_m + 2.0, "{}", kind.name());
    }
}
