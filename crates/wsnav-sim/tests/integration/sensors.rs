//! Issue 12, wrong sensors: valid-looking wheel inputs that used to give a silently wrong answer.

use core::f64::consts::TAU;

use wsnav_core::Tuning;
use wsnav_core::geo::{EnuFrame, Geodetic};
use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_core::session::{FilterKind, Output, Reference, Session, SessionOptions, Summary};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Drive, Scenario, SimConfig, simulate};

const KINDS: [FilterKind; 2] = [FilterKind::Wheelspeed, FilterKind::Gyro];

fn run(drive: &Drive, measurements: &[Stamped<Measurement>], kind: FilterKind) -> (Vec<Output>, Summary) {
    let config = filter_config_for(&drive.config, Tuning::default());
    let options = SessionOptions { reference: Reference::Gnss, ..SessionOptions::default() };
    let mut session = Session::new(kind, config, options).unwrap();
    let outputs = measurements.iter().filter_map(|m| session.push(m).output).collect();
    (outputs, session.summary())
}

fn error_m(drive: &Drive, o: &Output) -> f64 {
    let t = drive.truth_at(o.estimate.stamp_ns).unwrap();
    let frame = EnuFrame::new(drive.config.origin);
    let p = frame.enu_from_geodetic(&Geodetic { alt_m: drive.config.origin.alt_m, ..o.position });
    (p.x - t.east_m).hypot(p.y - t.north_m)
}

fn map_wheels(drive: &Drive, f: impl Fn(i64, f64, f64) -> Option<(f64, f64)>) -> Vec<Stamped<Measurement>> {
    drive
        .measurements
        .iter()
        .filter_map(|m| match m.value {
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                let (l, r) = f(m.stamp_ns, left_rad, right_rad)?;
                Some(Stamped {
                    value: Measurement::Wheels(WheelSample::Angles { left_rad: l, right_rad: r }),
                    ..*m
                })
            }
            _ => Some(*m),
        })
        .collect()
}

/// 60 s of the garage at about `speed_mps`, 100 Hz wheels.
fn drive(speed_mps: f64) -> Drive {
    let mut sim = SimConfig::new(Scenario::Garage, 5);
    sim.duration_s = 60.0;
    sim.wheel_rate_hz = 100.0;
    sim.driving.cruise_speed_mps = speed_mps;
    simulate(sim).unwrap()
}

#[test]
fn wheel_angles_wrapped_modulo_two_pi_are_unwrapped() {
    let slow = drive(2.0);
    let t0 = slow.measurements[0].stamp_ns;
    for (rate_hz, every) in [(20, 5_i64), (100, 1)] {
        // A driver that publishes each angle modulo 2 pi, at `rate_hz`.
        let wrapped = map_wheels(&slow, |t, l, r| {
            ((t - t0) / 10_000_000 % every == 0).then(|| (l.rem_euclid(TAU), r.rem_euclid(TAU)))
        });
        let plain = map_wheels(&slow, |t, l, r| ((t - t0) / 10_000_000 % every == 0).then_some((l, r)));
        for kind in KINDS {
            let (out, summary) = run(&slow, &wrapped, kind);
            let (clean, clean_summary) = run(&slow, &plain, kind);
            let (end, end_clean) =
                (error_m(&slow, out.last().unwrap()), error_m(&slow, clean.last().unwrap()));
            println!(
                "{} {rate_hz} Hz: {} wraps unwrapped, distance {:.1} m (unwrapped input {:.1} m, truth {:.1} m), end error {end:.3} m ({end_clean:.3} m)",
                kind.name(),
                summary.stats.wheel_wraps,
                summary.distance_m,
                clean_summary.distance_m,
                slow.distance_m()
            );
            assert!(summary.stats.wheel_wraps > 10);
            assert!((summary.distance_m - clean_summary.distance_m).abs() < 0.5, "{summary:?}");
            assert!(end < end_clean + 0.1);
            let radius = out.last().unwrap().estimate.radius_left_m;
            assert!((radius - slow.config.vehicle.radius_left_m).abs() < 0.003, "left radius {radius}");
        }
    }
}

#[test]
fn a_stuck_wheel_sensor_hands_over_to_the_other_wheel() {
    let d = drive(10.0);
    let t0 = d.measurements[0].stamp_ns;
    let from = t0 + 10_000_000_000;
    // The left wheel's angle stops changing from 10 s on.
    let frozen = d
        .measurements
        .iter()
        .find_map(|m| match m.value {
            Measurement::Wheels(WheelSample::Angles { left_rad, .. }) if m.stamp_ns >= from => Some(left_rad),
            _ => None,
        })
        .unwrap();
    let stuck = map_wheels(&d, |t, l, r| Some((if t < from { l } else { frozen }, r)));
    for kind in KINDS {
        let (out, summary) = run(&d, &stuck, kind);
        let end = error_m(&d, out.last().unwrap());
        let worst = out.iter().map(|o| error_m(&d, o)).fold(0.0, f64::max);
        println!(
            "{}: stuck {} time(s); fixes used {}, gated {}; end error {end:.2} m, worst {worst:.2} m",
            kind.name(),
            summary.stats.wheel_stuck,
            summary.fixes.used,
            summary.fixes.gated
        );
        assert_eq!(summary.stats.wheel_stuck, 1);
        assert!(summary.fixes.gated < 20, "{summary:?}");
        assert!(end < 1.0 && worst < 3.0, "{end} / {worst}");
    }
}

/// A drive that starts by backing up at 5 m/s for 60 m, stops, then drives a block forward.
fn reversing_start() -> Drive {
    use wsnav_sim::{Leg, Route, RouteFamily};
    let mut sim = SimConfig::new(Scenario::Town, 7);
    sim.driving.reverse_speed_mps = 5.0;
    sim.wheel_rate_hz = 100.0;
    sim.route = Some(Route {
        family: RouteFamily::Custom,
        legs: vec![
            Leg::Gear { reverse: true },
            Leg::Straight { length_m: 60.0 },
            Leg::Stop { dwell_s: 2.0 },
            Leg::Gear { reverse: false },
            Leg::Straight { length_m: 120.0 },
            Leg::Turn { angle_rad: 1.57, radius_m: 15.0, clothoid_m: 5.0 },
            Leg::Straight { length_m: 150.0 },
            Leg::Turn { angle_rad: -1.57, radius_m: 15.0, clothoid_m: 5.0 },
            Leg::Straight { length_m: 300.0 },
        ],
        closed: false,
        start_yaw_rad: 0.7,
        start_at_rest: false,
    });
    sim.duration_s = 70.0;
    simulate(sim).unwrap()
}

#[test]
fn a_drive_that_starts_backing_up_is_initialised_the_right_way_round() {
    let d = reversing_start();
    assert!(d.truth.iter().take(500).all(|t| t.speed_mps <= 0.0), "the drive starts backing up");
    assert!(d.truth[300].speed_mps < -2.0, "{:?}", d.truth[300]);
    // Signed wheel angles (as the simulator's encoders), and unsigned wheel speeds (as CAN gives).
    let unsigned: Vec<_> = {
        let mut last: Option<(i64, f64, f64)> = None;
        let v = d.config.vehicle;
        d.measurements
            .iter()
            .filter_map(|m| match m.value {
                Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                    let out = last.map(|(t, l, r)| {
                        let dt = (m.stamp_ns - t) as f64 * 1e-9;
                        let speeds = WheelSample::Speeds {
                            left_mps: ((left_rad - l) / dt * v.radius_left_m).abs(),
                            right_mps: ((right_rad - r) / dt * v.radius_right_m).abs(),
                        };
                        Stamped { value: Measurement::Wheels(speeds), ..*m }
                    });
                    last = Some((m.stamp_ns, left_rad, right_rad));
                    out
                }
                _ => Some(*m),
            })
            .collect()
    };
    for (input, measurements) in [("signed angles", d.measurements.clone()), ("unsigned speeds", unsigned)] {
        for kind in KINDS {
            let (out, summary) = run(&d, &measurements, kind);
            let end = error_m(&d, out.last().unwrap());
            let t = d.truth_at(out.last().unwrap().estimate.stamp_ns).unwrap();
            let heading =
                wsnav_core::filter::wrap_angle(out.last().unwrap().estimate.yaw_rad - t.yaw_rad).abs();
            println!(
                "{input}, {}: fixes used {}, gated {}; direction changes {}; end error {end:.2} m, heading {heading:.3} rad",
                kind.name(),
                summary.fixes.used,
                summary.fixes.gated,
                summary.stats.direction_changes
            );
            assert!(summary.fixes.gated < 30, "{summary:?}");
            assert!(end < 1.0 && heading < 0.05, "{end} m, {heading} rad");
        }
    }
}

/// GNSS velocities given only as speeds (a receiver's body-frame velocity): the filters start on
/// the course between two fixes and navigate on fixes and speeds alone, ending about where the
/// drive with full velocities ends.
#[test]
fn gnss_speeds_without_course_navigate_like_velocities() {
    use wsnav_core::measurement::GnssSpeed;
    let d = drive(8.0);
    let speeds: Vec<_> = d
        .measurements
        .iter()
        .map(|m| match m.value {
            Measurement::GnssVelocity(v) => Stamped {
                value: Measurement::GnssSpeed(GnssSpeed {
                    speed_mps: v.east_mps.hypot(v.north_mps),
                    sigma_mps: v.sigma_mps,
                }),
                ..*m
            },
            _ => *m,
        })
        .collect();
    for kind in KINDS {
        let (full_out, _) = run(&d, &d.measurements, kind);
        let (out, summary) = run(&d, &speeds, kind);
        let (end, full_end) = (error_m(&d, out.last().unwrap()), error_m(&d, full_out.last().unwrap()));
        println!(
            "{}: speeds only end {end:.3} m (velocities {full_end:.3} m); fixes used {}, gated {}",
            kind.name(),
            summary.fixes.used,
            summary.fixes.gated
        );
        assert!(summary.stats.speeds_without_course > 500, "{:?}", summary.stats);
        assert!(summary.fixes.gated <= 5, "{summary:?}");
        assert!(end < 0.3 && end < full_end + 0.15, "{end} m against {full_end} m");
        let worst = out.iter().skip(out.len() / 4).map(|o| error_m(&d, o)).fold(0.0, f64::max);
        assert!(worst < 0.5, "{}: {worst} m after the first quarter", kind.name());
    }
}

/// A random highway drive at 31.5 m/s whose tyres micro-slip (up to 0.3 % of speed on each
/// wheel): the wheels' heading wanders ~0.15 rad between its 1 Hz fixes. With the tuned yaw
/// noise alone the wheel-speed filter gated 38 of 90 fixes and ended 11 m off (72 m at worst
/// in the second half) with GNSS throughout; with the yaw noise matched to the course
/// innovations (`adaptive`) it ends 0.10 m off, 5.1 m at worst, 22 fixes gated.
#[test]
fn a_micro_slipping_highway_drive_stays_on_the_gnss() {
    let mut config = SimConfig::random(441_258_805_518_314_117);
    config.duration_s = 90.0;
    let d = simulate(config).unwrap();
    for kind in KINDS {
        let (out, summary) = run(&d, &d.measurements, kind);
        let end = error_m(&d, out.last().unwrap());
        let late_worst = out.iter().skip(out.len() / 2).map(|o| error_m(&d, o)).fold(0.0, f64::max);
        println!(
            "{}: end {end:.2} m, worst in the second half {late_worst:.2} m; fixes used {}, gated {}; heading noise scale {:.0}",
            kind.name(),
            summary.fixes.used,
            summary.fixes.gated,
            summary.stats.heading_noise_scale
        );
        assert!(end < 1.0, "{}: {end} m", kind.name());
        assert!(late_worst < 8.0, "{}: {late_worst} m", kind.name());
        assert!(summary.fixes.gated < 30, "{}: {summary:?}", kind.name());
    }
}

/// A spare tyre (50 mm smaller) on the highway with 1 Hz courses: the wheels' yaw rate at equal
/// radii is about half a turn per course, and the wheel-speed filter once settled on a radii's
/// difference that spun the yaw a whole turn per course, which the wrapped course innovation
/// cannot see (the `distribution` example's seed 2096, 112 % at the end of its outage). With
/// GNSS throughout, the radii's difference stays within 5 mm of the truth after 10 s (the spin
/// is ~92 mm; the 0.5 mm the filter reaches still costs ~30 mrad/s at 31 m/s: not asserted).
#[test]
fn a_spare_tyre_at_highway_speed_with_1_hz_courses_does_not_spin_the_yaw() {
    let mut config = SimConfig::random(2096);
    assert!(config.gnss_rate_hz <= 1.0, "the drive's GNSS runs at {} Hz", config.gnss_rate_hz);
    assert!((config.vehicle.radius_right_m - config.vehicle.radius_left_m).abs() > 0.04);
    config.duration_s = 60.0;
    let drive = simulate(config).unwrap();
    let filter_config = filter_config_for(&drive.config, Tuning::default());
    let options = SessionOptions { reference: Reference::Truth, ..Default::default() };
    let mut session = Session::new(FilterKind::Wheelspeed, filter_config, options).unwrap();
    let mut worst: f64 = 0.0;
    for m in &drive.measurements {
        let Some(o) = session.push(m).output else { continue };
        if (m.stamp_ns - drive.config.start_ns) < 10_000_000_000 {
            continue;
        }
        let truth = drive.truth_at(m.stamp_ns).unwrap();
        let e = o.estimate;
        let d = (e.radius_right_m - e.radius_left_m) - (truth.radius_right_m - truth.radius_left_m);
        worst = worst.max(d.abs());
    }
    // (A whole turn per course at 31 m/s is a difference ~92 mm off the truth.)
    assert!(worst < 0.005, "the radii's difference was {:.1} mm off the truth", worst * 1e3);
}
