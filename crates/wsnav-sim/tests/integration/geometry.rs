//! Issue 12, wrong geometry: valid inputs that used to give a silently wrong answer. The
//! baseline drive: 60 s at ~10 m/s on the garage loop, 10 Hz GNSS, 100 Hz wheels.

use nalgebra::Vector3;
use wsnav_core::Error;
use wsnav_core::Tuning;
use wsnav_core::geo::{EnuFrame, Geodetic};
use wsnav_core::measurement::{GnssFix, Measurement, Stamped};
use wsnav_core::session::{FilterKind, Output, Reference, Session, SessionOptions, Summary};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Drive, Scenario, SimConfig, simulate};

fn baseline() -> Drive {
    let mut sim = SimConfig::new(Scenario::Garage, 3);
    sim.duration_s = 60.0;
    sim.wheel_rate_hz = 100.0;
    simulate(sim).expect("valid scenario")
}

/// Run `measurements` through `kind`; the outputs and the summary.
fn run(
    drive: &Drive,
    measurements: &[Stamped<Measurement>],
    kind: FilterKind,
    origin: Option<Geodetic>,
) -> (Vec<Output>, Summary) {
    let mut config = filter_config_for(&drive.config, Tuning::default());
    config.origin = origin;
    let options = SessionOptions { reference: Reference::Gnss, ..SessionOptions::default() };
    let mut session = Session::new(kind, config, options).unwrap();
    let outputs = measurements.iter().filter_map(|m| session.push(m).output).collect();
    (outputs, session.summary())
}

/// Horizontal distance (m) between an output's geodetic position and the truth there.
fn error_m(drive: &Drive, o: &Output) -> f64 {
    let t = drive.truth_at(o.estimate.stamp_ns).unwrap();
    let frame = EnuFrame::new(drive.config.origin);
    let p = frame.enu_from_geodetic(&Geodetic { alt_m: drive.config.origin.alt_m, ..o.position });
    (p.x - t.east_m).hypot(p.y - t.north_m)
}

/// A point `distance_m` north of `origin` along its meridian (on the ellipsoid).
fn north_of(origin: Geodetic, distance_m: f64) -> Geodetic {
    let frame = EnuFrame::new(origin);
    // Step along the surface in 1 km hops so the point stays on the ellipsoid.
    let mut here = origin;
    let mut left = distance_m;
    while left > 0.0 {
        let hop = left.min(1000.0);
        let f = EnuFrame::new(here);
        here = f.geodetic_from_enu(&Vector3::new(0.0, hop, 0.0));
        here.alt_m = origin.alt_m;
        left -= hop;
    }
    let _ = frame;
    here
}

#[test]
fn the_answer_does_not_depend_on_how_far_the_origin_is() {
    let drive = baseline();
    for kind in [FilterKind::Wheelspeed, FilterKind::Gyro] {
        let (near, _) = run(&drive, &drive.measurements, kind, Some(drive.config.origin));
        let end_near = error_m(&drive, near.last().unwrap());
        for km in [10.0, 100.0, 500.0] {
            let far_origin = north_of(drive.config.origin, km * 1000.0);
            let (far, summary) = run(&drive, &drive.measurements, kind, Some(far_origin));
            assert_eq!(far.len(), near.len());
            assert!(summary.stats.frame_moves >= 1, "{km} km: the plane never moved");
            let worst = near
                .iter()
                .zip(&far)
                .map(|(a, b)| {
                    let f = EnuFrame::new(a.position);
                    let d = f.enu_from_geodetic(&Geodetic { alt_m: a.position.alt_m, ..b.position });
                    d.x.hypot(d.y)
                })
                .fold(0.0, f64::max);
            let end_far = error_m(&drive, far.last().unwrap());
            println!(
                "{} origin {km} km away: outputs within {worst:.4} m of the near origin's; end error {end_far:.3} m (near {end_near:.3} m)",
                kind.name()
            );
            assert!(worst < 0.01, "{km} km: {worst} m");
        }
    }
}

#[test]
fn fixes_without_altitude_are_taken() {
    let drive = baseline();
    let no_altitude: Vec<_> = drive
        .measurements
        .iter()
        .map(|m| match m.value {
            Measurement::GnssFix(f) => Stamped {
                value: Measurement::GnssFix(GnssFix {
                    position: Geodetic { alt_m: f64::NAN, ..f.position },
                    ..f
                }),
                ..*m
            },
            _ => *m,
        })
        .collect();
    for kind in [FilterKind::Wheelspeed, FilterKind::Gyro] {
        let (outputs, summary) = run(&drive, &no_altitude, kind, None);
        let (with, _) = run(&drive, &drive.measurements, kind, None);
        assert_eq!(summary.refused_total(), 0);
        assert_eq!(outputs.len(), with.len(), "the same estimates, altitude or not");
        let end = error_m(&drive, outputs.last().unwrap());
        println!(
            "{}: {} estimates, {} fixes used, end error {end:.3} m",
            kind.name(),
            outputs.len(),
            summary.fixes.used
        );
        assert!(summary.fixes.used > 500 && end < 0.5, "{summary:?}");
    }
}

#[test]
fn null_island_fixes_are_refused_and_named() {
    let drive = baseline();
    // A receiver's default before its first fix: lat 0, lon 0 with status FIX, for 5 s.
    let t0 = drive.measurements[0].stamp_ns;
    let island: Vec<_> = drive
        .measurements
        .iter()
        .map(|m| match m.value {
            Measurement::GnssFix(f) if m.stamp_ns < t0 + 5_000_000_000 => Stamped {
                value: Measurement::GnssFix(GnssFix {
                    position: Geodetic { lat_deg: 0.0, lon_deg: 0.0, alt_m: 0.0 },
                    ..f
                }),
                ..*m
            },
            _ => *m,
        })
        .collect();
    for kind in [FilterKind::Wheelspeed, FilterKind::Gyro] {
        let (outputs, summary) = run(&drive, &island, kind, None);
        let fixes = &summary.refused[2];
        assert_eq!(fixes.count, 50, "{summary:?}");
        assert_eq!(fixes.first.map(|f| f.1), Some(Error::NullIsland));
        let end = error_m(&drive, outputs.last().unwrap());
        println!("{}: {} Null Island fixes refused; end error {end:.3} m", kind.name(), fixes.count);
        assert!(end < 0.5 && summary.fixes.gated < 5, "{end} m, {summary:?}");
    }
}
