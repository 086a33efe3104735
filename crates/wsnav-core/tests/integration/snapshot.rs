//! Snapshots in whatever feature set the core is built with (the firmware's too: run with
//! `--no-default-features --features serde`): every kind in both scalars, split along a
//! synthetic drive, snapshot into a stack buffer, restored, continues bit for bit; and the
//! other scalar's snapshot is refused.
#![cfg(feature = "serde")]

use wsnav_core::geo::{EnuFrame, Geodetic};
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::session::{AnyFilter, FilterKind, Scalar};
use wsnav_core::snapshot::{self, CAPACITY};
use wsnav_core::{Config, Error};

const ORIGIN: Geodetic = Geodetic { lat_deg: 37.4275, lon_deg: -122.1697, alt_m: 30.0 };

/// A minute on a wide circle at 10 m/s: wheels and gyro at 100 Hz, fix and velocity at 10 Hz.
fn drive(config: &Config) -> Vec<Stamped<Measurement>> {
    let frame = EnuFrame::new(ORIGIN);
    let (v, w) = (10.0, 0.05);
    let (track, r) = (config.vehicle.track_m, config.vehicle.wheel_radius_m * 1.01);
    let mut out = Vec::new();
    for i in 0..6_000i64 {
        let t = i as f64 * 0.01;
        let stamp_ns = 1_000_000_000 + i * 10_000_000;
        let left_rad = (v - w * track / 2.0) * t / r;
        let right_rad = (v + w * track / 2.0) * t / r;
        out.push(Stamped {
            stamp_ns,
            value: Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }),
        });
        out.push(Stamped { stamp_ns, value: Measurement::Gyro { yaw_rate_radps: w * 1.02 + 0.001 } });
        if i % 10 == 0 {
            let yaw = w * t;
            let (east, north) = (v / w * yaw.sin(), v / w * (1.0 - yaw.cos()));
            let position = frame.geodetic_from_east_north(east, north);
            out.push(Stamped {
                stamp_ns,
                value: Measurement::GnssFix(GnssFix { position, sigma_east_m: 0.5, sigma_north_m: 0.5 }),
            });
            let velocity =
                GnssVelocity { east_mps: v * yaw.cos(), north_mps: v * yaw.sin(), sigma_mps: 0.05 };
            out.push(Stamped { stamp_ns, value: Measurement::GnssVelocity(velocity) });
        }
    }
    out
}

#[test]
fn every_kind_in_both_scalars_continues_bit_for_bit_after_a_restore() {
    let config = Config { origin: Some(ORIGIN), ..Config::default() };
    let drive = drive(&config);
    for scalar in Scalar::ALL {
        for kind in FilterKind::ALL {
            for split in [1, drive.len() / 3, drive.len() * 4 / 5] {
                let mut a = AnyFilter::new_in(kind, scalar, config).unwrap();
                for m in &drive[..split] {
                    let _ = a.push(m);
                }
                let mut buf = [0u8; CAPACITY];
                let len = a.snapshot(&mut buf).unwrap();
                assert_eq!(snapshot::peek(&buf[..len]).unwrap().scalar, scalar);
                let mut b = AnyFilter::restore_in(&buf[..len], scalar, &config).unwrap();
                assert_eq!((b.kind(), b.scalar()), (kind, scalar));
                for (i, m) in drive[split..].iter().enumerate() {
                    let (x, y) = (format!("{:?}", a.push(m)), format!("{:?}", b.push(m)));
                    assert_eq!(x, y, "{} in {}: step {i} after {split}", kind.name(), scalar.name());
                }
                assert_eq!(format!("{:?}", a.estimate()), format!("{:?}", b.estimate()));
                assert!(a.estimate().is_some());
                let other = if scalar == Scalar::F64 { Scalar::F32 } else { Scalar::F64 };
                let refused = AnyFilter::restore_in(&buf[..len], other, &config);
                assert!(
                    matches!(refused, Err(Error::Snapshot { reason }) if reason.contains(scalar.name()) && reason.contains(other.name()))
                );
            }
        }
    }
}
