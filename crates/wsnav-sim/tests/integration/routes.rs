//! Routes beyond the paper's loops: the randomised generator, turning both ways, reversing,
//! stops, the ellipsoid layout of a 500 km highway, lever-armed GNSS, multipath jumps and tyre
//! events.

use nalgebra::Vector3;
use wsnav_core::geo::{EnuFrame, Geodetic, ecef_from_geodetic};
use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_sim::{
    Drive, GnssJump, Leg, Puncture, RearWheel, Route, RouteFamily, Scenario, SimConfig, SimEvent, Simulator,
    TruthSample, TyreChange, simulate,
};

/// Every number of an event, as bits (so that 0.0 and -0.0 differ and NaN equals itself).
fn bits(e: &SimEvent) -> Vec<u64> {
    let mut v = vec![e.stamp_ns() as u64];
    match e {
        SimEvent::Truth(t) => v.extend(
            [
                t.east_m,
                t.north_m,
                t.yaw_rad,
                t.speed_mps,
                t.yaw_rate_radps,
                t.distance_m,
                t.radius_left_m,
                t.radius_right_m,
                t.lat_deg,
                t.lon_deg,
                t.alt_m,
            ]
            .map(f64::to_bits),
        ),
        SimEvent::Measurement(m) => match m.value {
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                v.extend([left_rad, right_rad].map(f64::to_bits));
            }
            Measurement::Wheels(_) => v.push(1),
            Measurement::Gyro { yaw_rate_radps } => v.push(yaw_rate_radps.to_bits()),
            Measurement::GnssFix(f) => v.extend(
                [f.position.lat_deg, f.position.lon_deg, f.position.alt_m, f.sigma_east_m].map(f64::to_bits),
            ),
            Measurement::GnssVelocity(g) => {
                v.extend([g.east_mps, g.north_mps, g.sigma_mps].map(f64::to_bits));
            }
            Measurement::GnssSpeed(g) => v.extend([g.speed_mps, g.sigma_mps].map(f64::to_bits)),
        },
    }
    v
}

/// Bit-for-bit equality.
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

/// GNSS, gyro and surface without noise; the GNSS on the truth grid.
fn noiseless(mut c: SimConfig) -> SimConfig {
    c.gnss.white_m = 0.0;
    c.gnss.markov_m = 0.0;
    c.gnss.velocity_mps = 0.0;
    c.gnss_offset_ns = 0;
    c.gnss_jumps.clear();
    c.gyro.noise_radps = 0.0;
    c.gyro.bias_walk_radps_per_sqrt_s = 0.0;
    c.surface.micro_slip = 0.0;
    c
}

fn wheel_angles(drive: &Drive) -> Vec<(i64, f64, f64)> {
    drive
        .measurements
        .iter()
        .filter_map(|m| match m.value {
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                Some((m.stamp_ns, left_rad, right_rad))
            }
            _ => None,
        })
        .collect()
}

fn geodetic(t: &TruthSample) -> Geodetic {
    Geodetic { lat_deg: t.lat_deg, lon_deg: t.lon_deg, alt_m: t.alt_m }
}

/// The antenna's ECEF position (m) for a truth sample: the lever arm in the local east/north.
fn antenna_ecef(t: &TruthSample, lever_m: [f64; 2]) -> Vector3<f64> {
    let local = EnuFrame::new(geodetic(t));
    let (c, s) = (t.yaw_rad.cos(), t.yaw_rad.sin());
    let [x, y] = lever_m;
    ecef_from_geodetic(&local.geodetic_from_enu(&Vector3::new(c * x - s * y, s * x + c * y, 0.0)))
}

#[test]
fn random_configs_validate_and_simulate() {
    let mut families = std::collections::BTreeSet::new();
    for seed in 0..300 {
        let mut c = SimConfig::random(seed);
        c.validate().unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        families.insert(c.route.as_ref().unwrap().family.name());
        // The first 15 s of every one; whole drives of a few below.
        c.duration_s = 15.0;
        let n = Simulator::new(c).unwrap().count();
        assert!(n > 15 * 50, "seed {seed}: {n} events");
    }
    assert_eq!(families.len(), RouteFamily::GENERATED.len());
    for seed in 40..52 {
        let c = SimConfig::random(seed);
        let family = c.route.as_ref().unwrap().family;
        let drive = simulate(c).unwrap();
        let t = drive.truth.last().unwrap();
        assert!((drive.duration_s() - drive.config.duration_s).abs() < 0.02);
        assert!(
            t.east_m.is_finite() && t.lat_deg.is_finite() && drive.distance_m() > 300.0,
            "{}",
            family.name()
        );
        assert!(drive.truth.windows(2).all(|w| w[1].distance_m >= w[0].distance_m));
    }
}

#[test]
fn same_seed_same_drive_bit_for_bit_other_seeds_differ() {
    let events = |seed| {
        let mut c = SimConfig::random(seed);
        c.duration_s = 60.0;
        Simulator::new(c).unwrap().map(|e| bits(&e)).collect::<Vec<_>>()
    };
    for seed in [3, 17, 123_456_789] {
        let (a, b) = (events(seed), events(seed));
        assert_eq!(a, b, "seed {seed}");
        let c = events(seed + 1);
        let same = a.iter().zip(&c).filter(|(x, y)| x == y).count();
        assert!(same < a.len() / 10, "seed {seed}: {same} of {} events equal", a.len());
    }
    assert_eq!(SimConfig::random(5), SimConfig::new(Scenario::Random, 5));
    assert_ne!(SimConfig::random(5), SimConfig::random(6));
}

#[test]
fn a_shorter_drive_is_the_start_of_the_longer_one() {
    // What the distribution study relies on when it cuts a drive 5 s after its outage.
    for seed in [21, 22, 23, 24, 25, 26] {
        let long = SimConfig::random(seed);
        let mut short = long.clone();
        short.duration_s = 0.5 * long.duration_s;
        let (a, b): (Vec<_>, Vec<_>) = (
            Simulator::new(short).unwrap().map(|e| bits(&e)).collect(),
            Simulator::new(long).unwrap().map(|e| bits(&e)).collect(),
        );
        assert!(a.len() < b.len());
        assert!(a.iter().zip(&b).all(|(x, y)| x == y), "seed {seed}");
    }
}

#[test]
fn town_routes_turn_both_ways() {
    let mut configs = vec![SimConfig::new(Scenario::Town, 1), SimConfig::new(Scenario::FigureEight, 1)];
    configs.extend(
        (0..200)
            .map(SimConfig::random)
            .filter(|c| c.route.as_ref().unwrap().family == RouteFamily::Town)
            .take(3),
    );
    for mut c in configs {
        c.wheel_rate_hz = 50.0;
        let name = c.route.as_ref().unwrap().family.name();
        let drive = simulate(c).unwrap();
        let left = drive.truth.iter().filter(|t| t.yaw_rate_radps > 0.2).count();
        let right = drive.truth.iter().filter(|t| t.yaw_rate_radps < -0.2).count();
        println!("{name}: {left} samples turning left, {right} turning right");
        assert!(left > 100 && right > 100, "{name}: {left} {right}");
    }
}

#[test]
fn reversing_turns_the_wheels_backwards_and_the_gnss_course_round() {
    let mut c = noiseless(SimConfig::new(Scenario::Reversing, 2));
    c.duration_s = 40.0;
    c.gyro.bias_radps = 0.0;
    c.gyro.scale = 1.0;
    let drive = simulate(c).unwrap();
    let reversing: Vec<&TruthSample> = drive.truth.iter().filter(|t| t.speed_mps < -0.5).collect();
    assert!(reversing.len() > 200, "{}", reversing.len());
    let (first, last) = (reversing[0].stamp_ns, reversing.last().unwrap().stamp_ns);
    // Both encoders count down while reversing, and never down when driving forwards.
    let angles = wheel_angles(&drive);
    let during: Vec<_> = angles.iter().filter(|a| a.0 >= first && a.0 <= last).collect();
    let (a, b) = (during[0], during.last().unwrap());
    assert!(b.1 < a.1 - 5.0 && b.2 < a.2 - 5.0, "{a:?} {b:?}");
    for w in angles.windows(2) {
        let t = drive.truth_at(w[1].0).unwrap();
        if t.speed_mps > 0.1 {
            assert!(w[1].1 >= w[0].1 && w[1].2 >= w[0].2);
        }
    }
    // The yaw changes while reversing (the turn out of the space).
    let dyaw = reversing.last().unwrap().yaw_rad - reversing[0].yaw_rad;
    assert!(dyaw.abs() > 0.5, "{dyaw}");
    let (mut velocities, mut gyros) = (0, 0);
    for m in &drive.measurements {
        let Some(t) = drive.truth_at(m.stamp_ns) else { continue };
        match m.value {
            Measurement::GnssVelocity(v) if t.speed_mps < -0.5 => {
                let course = v.north_mps.atan2(v.east_mps);
                let off =
                    libm::remainder(course - (t.yaw_rad + core::f64::consts::PI), core::f64::consts::TAU);
                assert!(off.abs() < 1e-6, "course {course} yaw {}", t.yaw_rad);
                assert!((v.east_mps.hypot(v.north_mps) + t.speed_mps).abs() < 1e-9);
                velocities += 1;
            }
            Measurement::Gyro { yaw_rate_radps } if t.speed_mps < -0.5 => {
                // The gyro sees the true yaw rate: curvature x signed speed.
                assert!((yaw_rate_radps - t.yaw_rate_radps).abs() < 1e-12);
                gyros += 1;
            }
            _ => {}
        }
    }
    assert!(velocities > 20 && gyros > 200, "{velocities} {gyros}");
    // The yaw rate integrates to the yaw (close to the origin, the meridian convergence is nil).
    let mut yaw = drive.truth[0].yaw_rad;
    for w in drive.truth.windows(2) {
        yaw +=
            0.5 * (w[0].yaw_rate_radps + w[1].yaw_rate_radps) * (w[1].stamp_ns - w[0].stamp_ns) as f64 * 1e-9;
    }
    assert!((yaw - drive.truth.last().unwrap().yaw_rad).abs() < 1e-4);
}

#[test]
fn stop_and_go_stands_still_and_brakes_within_its_style() {
    let c = SimConfig::new(Scenario::StopAndGo, 3);
    let brake = c.driving.brake_decel_mps2;
    let drive = simulate(c).unwrap();
    let standing = drive.truth.iter().filter(|t| t.speed_mps == 0.0).count();
    let mut starts = 0;
    let mut hardest: f64 = 0.0;
    for w in drive.truth.windows(2) {
        if w[0].speed_mps == 0.0 && w[1].speed_mps > 0.0 {
            starts += 1;
        }
        let accel = (w[1].speed_mps - w[0].speed_mps) / 0.01;
        hardest = hardest.min(accel);
    }
    println!("{standing} samples standing, {starts} starts, hardest braking {hardest:.2} m/s^2");
    assert!(standing > 3000 && starts > 5);
    assert!(hardest > -brake - 0.05 && hardest < -brake + 0.5, "{hardest}");
}

#[test]
fn highway_speeds_and_curves() {
    let drive = simulate(SimConfig::new(Scenario::Highway, 4)).unwrap();
    let moving: Vec<_> = drive.truth.iter().filter(|t| t.speed_mps > 20.0).collect();
    assert!(moving.len() > 30_000);
    assert!(moving.iter().all(|t| t.speed_mps <= 33.0 + 1e-9));
    // Curvature of the curves: radius 500-2000 m.
    let curving: Vec<f64> =
        moving.iter().map(|t| t.yaw_rate_radps / t.speed_mps).filter(|k| k.abs() > 1e-5).collect();
    assert!(curving.iter().all(|k| k.abs() <= 1.0 / 500.0 + 1e-12));
    assert!(
        curving.iter().any(|k| *k > 1.0 / 2000.0 - 1e-6) && curving.iter().any(|k| *k < -1.0 / 2000.0 + 1e-6)
    );
    assert!((drive.distance_m() - 12_000.0).abs() < 1e-6, "{}", drive.distance_m());
}

#[test]
fn closed_routes_come_back_lap_after_lap() {
    let mut c = noiseless(SimConfig::new(Scenario::FigureEight, 5));
    c.wheel_rate_hz = 50.0;
    let lap = Simulator::new(c.clone()).unwrap().lap_length_m();
    let drive = simulate(c).unwrap();
    let mut laps = 0;
    for w in drive.truth.windows(2) {
        let k = (w[1].distance_m / lap).floor();
        if k > (w[0].distance_m / lap).floor() {
            // Passing the start again: back at the origin (to the 10 ms truth step), same yaw mod 2 pi.
            assert!(w[1].east_m.hypot(w[1].north_m) < 0.11, "{:?}", w[1]);
            let dyaw = libm::remainder(w[1].yaw_rad - drive.truth[0].yaw_rad, core::f64::consts::TAU);
            assert!(dyaw.abs() < 0.02, "{dyaw}");
            laps += 1;
        }
    }
    assert!(laps >= 5, "{laps}");
}

#[test]
fn antenna_velocity_is_the_derivative_of_antenna_position_on_routes() {
    let mut configs = vec![
        SimConfig::new(Scenario::Town, 6),
        SimConfig::new(Scenario::Reversing, 6),
        SimConfig::new(Scenario::Highway, 6),
    ];
    configs.extend((0..6).map(SimConfig::random));
    for c in configs {
        let mut c = noiseless(c);
        c.duration_s = c.duration_s.min(60.0);
        c.truth_rate_hz = 1000.0;
        c.gnss_rate_hz = 5.0;
        c.vehicle.antenna_m = [1.5, -0.5];
        let lever = c.vehicle.antenna_m;
        let name = c.route.as_ref().unwrap().family.name();
        let drive = simulate(c).unwrap();
        let mut checked = 0;
        for m in &drive.measurements {
            let Measurement::GnssVelocity(v) = m.value else { continue };
            let (Some(t), Some(a), Some(b)) = (
                drive.truth_at(m.stamp_ns),
                drive.truth_at(m.stamp_ns - 1_000_000),
                drive.truth_at(m.stamp_ns + 1_000_000),
            ) else {
                continue;
            };
            let local = EnuFrame::new(geodetic(&t));
            let d = local.enu_from_ecef_vector(&(antenna_ecef(&b, lever) - antenna_ecef(&a, lever))) / 2e-3;
            assert!(
                (d.x - v.east_mps).abs() < 2e-3 && (d.y - v.north_mps).abs() < 2e-3,
                "{name}: derivative {d} velocity {v:?}"
            );
            checked += 1;
        }
        assert!(checked > 200, "{name}: {checked}");
    }
}

#[test]
fn truth_on_the_earth_over_a_500_km_highway() {
    // Noiseless GNSS on the truth grid with a lever arm; every fix, antenna offset removed, is
    // the truth's geodetic position to 1 mm; the speed integrates to the geodesic path length.
    let mut c = noiseless(SimConfig::highway(7, 500.0));
    c.wheel_rate_hz = 50.0;
    c.gyro_rate_hz = 1.0;
    c.gnss_rate_hz = 1.0;
    c.truth_rate_hz = 100.0;
    c.vehicle.antenna_m = [1.5, 0.5];
    let lever = c.vehicle.antenna_m;
    let frame = EnuFrame::new(c.origin);
    let (mut last, mut fixes, mut worst_mm) = (None::<TruthSample>, 0, 0.0_f64);
    let (mut integrated_m, mut geodesic_m, mut far_m) = (0.0, 0.0, 0.0_f64);
    let mut last_ecef = Vector3::zeros();
    for e in Simulator::new(c).unwrap() {
        match e {
            SimEvent::Truth(t) => {
                let ecef = ecef_from_geodetic(&geodetic(&t));
                if let Some(p) = last {
                    integrated_m +=
                        0.5 * (p.speed_mps + t.speed_mps) * (t.stamp_ns - p.stamp_ns) as f64 * 1e-9;
                    geodesic_m += (ecef - last_ecef).norm();
                }
                // The plane position is the geodetic truth's projection.
                let enu = frame.enu_from_geodetic(&geodetic(&t));
                assert!((enu.x - t.east_m).abs() < 1e-9 && (enu.y - t.north_m).abs() < 1e-9);
                far_m = far_m.max(t.east_m.hypot(t.north_m));
                last_ecef = ecef;
                last = Some(t);
            }
            SimEvent::Measurement(Stamped { stamp_ns, value: Measurement::GnssFix(f) }) => {
                let t = last.expect("truth first at equal stamps");
                assert_eq!(t.stamp_ns, stamp_ns);
                let at_antenna = EnuFrame::new(geodetic(&t)).enu_from_geodetic(&f.position);
                let (c, s) = (t.yaw_rad.cos(), t.yaw_rad.sin());
                let [x, y] = lever;
                let off = at_antenna - Vector3::new(c * x - s * y, s * x + c * y, 0.0);
                worst_mm = worst_mm.max(off.norm() * 1e3);
                fixes += 1;
            }
            SimEvent::Measurement(_) => {}
        }
    }
    let t = last.unwrap();
    println!(
        "{fixes} fixes, worst {worst_mm:.4} mm; route {:.4} m, speed integral {integrated_m:.4} m, geodesic {geodesic_m:.4} m; \
         {:.0} km from the origin, {:.0} m below its tangent plane",
        t.distance_m,
        far_m * 1e-3,
        -frame.enu_from_geodetic(&geodetic(&t)).z
    );
    assert!(fixes > 16_000);
    assert!(worst_mm < 1.0, "{worst_mm} mm");
    assert!((t.distance_m - 500_000.0).abs() < 1e-6);
    assert!((integrated_m - 500_000.0).abs() < 0.01, "{integrated_m}");
    assert!((geodesic_m - integrated_m).abs() < 0.01, "{geodesic_m} vs {integrated_m}");
    assert!(far_m > 300_000.0, "a trip that goes somewhere: {far_m}");
}

#[test]
fn the_paper_tracks_truth_is_on_the_plane_and_on_the_earth() {
    let mut c = SimConfig::new(Scenario::Commercial, 8);
    c.duration_s = 30.0;
    let frame = EnuFrame::new(c.origin);
    for t in simulate(c).unwrap().truth {
        let back = frame.geodetic_from_east_north(t.east_m, t.north_m);
        assert!((back.lat_deg - t.lat_deg).abs() < 1e-12 && (back.lon_deg - t.lon_deg).abs() < 1e-12);
        assert!((back.alt_m - t.alt_m).abs() < 1e-7);
    }
}

#[test]
fn multipath_jumps_offset_the_fixes_for_their_duration() {
    let mut c = noiseless(SimConfig::new(Scenario::Town, 9));
    c.duration_s = 30.0;
    c.gnss_jumps = vec![GnssJump {
        start_s: 10.0,
        duration_s: 4.0,
        offset_m: [12.0, -5.0],
        velocity_sigma_mps: 0.5,
        reported_sigma_m: Some(6.0),
    }];
    let drive = simulate(c).unwrap();
    let (mut jumped, mut clean) = (0, 0);
    for m in &drive.measurements {
        let t = drive.truth_at(m.stamp_ns).unwrap();
        let in_jump = (10.0..=14.0).contains(&((m.stamp_ns - drive.config.start_ns) as f64 * 1e-9));
        match m.value {
            Measurement::GnssFix(f) => {
                let d = EnuFrame::new(geodetic(&t)).enu_from_geodetic(&f.position);
                if in_jump {
                    assert!(
                        (d.x - 12.0).abs() < 1e-6 && (d.y + 5.0).abs() < 1e-6 && same(f.sigma_east_m, 6.0)
                    );
                    jumped += 1;
                } else {
                    assert!(d.norm() < 1e-6 && same(f.sigma_east_m, drive.config.gnss.reported_sigma_m));
                    clean += 1;
                }
            }
            Measurement::GnssVelocity(v) if !in_jump => {
                let (c, s) = (t.yaw_rad.cos(), t.yaw_rad.sin());
                assert!(
                    (v.east_mps - c * t.speed_mps).abs() < 1e-9
                        && (v.north_mps - s * t.speed_mps).abs() < 1e-9
                );
            }
            _ => {}
        }
    }
    assert_eq!(jumped, 41);
    assert!(clean > 200);
}

#[test]
fn a_slow_puncture_and_a_tyre_change_move_the_radii() {
    let mut c = noiseless(SimConfig::new(Scenario::StopAndGo, 10));
    c.duration_s = 200.0;
    c.tyres.puncture =
        Some(Puncture { wheel: RearWheel::Right, start_s: 20.0, duration_s: 60.0, drop_m: 0.004 });
    c.tyres.change = Some(TyreChange { wheel: RearWheel::Right, at_s: 100.0, step_m: 0.002 });
    let (left0, right0) = (c.vehicle.radius_left_m, c.vehicle.radius_right_m);
    let drive = simulate(c).unwrap();
    let at = |s: f64| drive.truth_at(drive.config.start_ns + (s * 1e9) as i64).unwrap();
    // Crown offsets on straights are 15 um: compare well above that.
    assert!((at(10.0).radius_right_m - right0).abs() < 2e-5);
    assert!((at(50.0).radius_right_m - (right0 - 0.002)).abs() < 2e-5);
    assert!((at(90.0).radius_right_m - (right0 - 0.004)).abs() < 2e-5);
    assert!(drive.truth.iter().all(|t| (t.radius_left_m - left0).abs() < 2e-5));
    // The change happens at the first standstill after 100 s, while standing.
    let changed = drive.truth.iter().find(|t| t.radius_right_m > right0 + 0.001).expect("tyre changed");
    assert!(same(changed.speed_mps, 0.0));
    assert!(changed.stamp_ns >= drive.config.start_ns + 100_000_000_000);
    assert!((drive.truth.last().unwrap().radius_right_m - (right0 + 0.002)).abs() < 2e-5);
    // Without tyre events the radii stay put.
    let plain = simulate(noiseless(SimConfig::new(Scenario::StopAndGo, 10))).unwrap();
    assert!(plain.truth.iter().all(|t| (t.radius_right_m - right0).abs() < 2e-5));
}

#[test]
fn a_hand_built_route_runs() {
    // Out of a garage box backwards, a stop, then around the block clockwise.
    let mut c = SimConfig::new(Scenario::Town, 11);
    c.route = Some(Route {
        family: RouteFamily::Custom,
        legs: vec![
            Leg::Gear { reverse: true },
            Leg::Straight { length_m: 4.0 },
            Leg::Stop { dwell_s: 2.0 },
            Leg::Gear { reverse: false },
            Leg::Straight { length_m: 50.0 },
            Leg::Turn { angle_rad: -1.57, radius_m: 10.0, clothoid_m: 3.0 },
            Leg::Bump,
            Leg::Straight { length_m: 80.0 },
            Leg::Cruise { speed_mps: 5.0 },
            Leg::Straight { length_m: 20.0 },
        ],
        closed: false,
        start_yaw_rad: 0.3,
        start_at_rest: true,
    });
    c.duration_s = 60.0;
    let drive = simulate(c.clone()).unwrap();
    let t = drive.truth.last().unwrap();
    assert!(same(t.speed_mps, 0.0), "rests at the end");
    assert!((t.distance_m - c.route.as_ref().unwrap().length_m()).abs() < 1e-6);
    assert!((t.distance_m - 172.7).abs() < 1e-6);
    assert!(drive.truth.iter().any(|t| t.speed_mps < -0.5));
    // A turn too tight for its clothoids is refused by name.
    if let Some(r) = c.route.as_mut() {
        r.legs.push(Leg::Turn { angle_rad: 0.1, radius_m: 10.0, clothoid_m: 3.0 });
    }
    match Simulator::new(c) {
        Err(wsnav_core::Error::InvalidConfig { field, .. }) => assert_eq!(field, "route.legs"),
        other => panic!("{other:?}"),
    }
}
