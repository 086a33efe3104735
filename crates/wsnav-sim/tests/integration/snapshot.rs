//! Snapshots of a running session (`wsnav_core::snapshot`): a session restored from a snapshot
//! taken anywhere in a drive continues bit for bit as the original, in `f64` and in `f32`; a
//! snapshot of another vehicle, configuration, version or scalar, or a damaged one, is refused
//! naming why; so is one of an older format version.

use proptest::prelude::*;
use wsnav_core::session::{AnyFilter, FilterKind, Reference, Scalar, Session, SessionOptions, Step};
use wsnav_core::snapshot::{self, CAPACITY};
use wsnav_core::tyre::TyreConfig;
use wsnav_core::{Error, Tuning, VehicleId};
use wsnav_sim::study::{filter_config_for, outage_for};
use wsnav_sim::{Drive, SimConfig, simulate};

fn drive(seed: u64, duration_s: f64) -> Drive {
    let mut sim = SimConfig::random_wide(seed);
    sim.duration_s = duration_s;
    simulate(sim).expect("valid random drive")
}

fn session(drive: &Drive, kind: FilterKind) -> Session {
    session_in(drive, kind, Scalar::F64)
}

fn session_in(drive: &Drive, kind: FilterKind, scalar: Scalar) -> Session {
    let config = filter_config_for(&drive.config, Tuning::default());
    // An outage in the second half, so that a split may fall before, inside or after it, and
    // the outage tracker's state is in the snapshot too.
    let d = drive.config.duration_s;
    let outage = outage_for(drive, 0.5 * d, 0.8 * d).expect("an outage inside the drive");
    let options = SessionOptions {
        outage: Some(outage),
        output_period_ns: 100_000_000,
        reference: Reference::Gnss,
        warm_start: None,
    };
    let mut s = Session::new_in(kind, scalar, config, options).expect("valid config");
    s.enable_tyre_monitor(TyreConfig::default());
    s
}

/// Every step's outcome, bit for bit (Debug prints each float as its shortest exact decimal,
/// NaN as NaN).
fn trace(s: &mut Session, drive: &Drive, from: usize) -> Vec<String> {
    let mut step = Step::default();
    drive.measurements[from..]
        .iter()
        .map(|m| {
            s.push_into(m, &mut step);
            format!("{step:?}")
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    #[test]
    fn a_restored_session_continues_bit_for_bit(seed in 0u64..10_000, kind_at in 0usize..10, split in 0.02f64..0.98) {
        let drive = drive(seed, 60.0);
        // Every kind in both scalars.
        let kind = FilterKind::ALL[kind_at % 5];
        let scalar = Scalar::ALL[kind_at / 5];
        let at = ((drive.measurements.len() as f64) * split) as usize;
        // Replay to the split point, snapshot, and carry on both.
        let mut original = session_in(&drive, kind, scalar);
        let mut step = Step::default();
        for m in &drive.measurements[..at] {
            original.push_into(m, &mut step);
        }
        let mut buf = [0u8; CAPACITY];
        let len = original.snapshot(&mut buf).expect("a snapshot");
        let config = *original.filter().config();
        prop_assert_eq!(snapshot::peek(&buf[..len]).expect("a header").scalar, scalar);
        let mut restored = Session::restore_in(&buf[..len], scalar, &config).expect("restored");
        prop_assert_eq!(restored.filter().scalar(), scalar);
        let a = trace(&mut original, &drive, at);
        let b = trace(&mut restored, &drive, at);
        prop_assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            prop_assert_eq!(x, y, "{} in {} seed {}: step {} after the split at {} differs", kind.name(), scalar.name(), seed, i, at);
        }
        let (sa, sb) = (original.summary(), restored.summary());
        prop_assert_eq!(format!("{:?}", sa.stats), format!("{:?}", sb.stats));
        prop_assert_eq!(format!("{:?}", sa.calibration), format!("{:?}", sb.calibration));
        prop_assert_eq!(format!("{:?}", original.tyre_monitor()), format!("{:?}", restored.tyre_monitor()));
    }
}

#[test]
fn every_kind_fits_the_capacity_after_a_long_drive() {
    let drive = drive(7, 300.0);
    for (scalar, kind) in Scalar::ALL.into_iter().flat_map(|s| FilterKind::ALL.map(|k| (s, k))) {
        let mut s = session_in(&drive, kind, scalar);
        let mut f = AnyFilter::new_in(kind, scalar, *s.filter().config()).unwrap();
        let mut step = Step::default();
        let (mut longest, mut filter_longest) = (0, 0);
        let mut buf = [0u8; CAPACITY];
        for (i, m) in drive.measurements.iter().enumerate() {
            s.push_into(m, &mut step);
            let _ = f.push(m);
            if i % 5_000 == 0 {
                longest = longest.max(s.snapshot(&mut buf).expect("fits the capacity"));
                filter_longest = filter_longest.max(f.snapshot(&mut buf).expect("fits the capacity"));
            }
        }
        println!(
            "{} in {}: longest snapshot {longest} B (a bare filter's {filter_longest} B)",
            kind.name(),
            scalar.name()
        );
        // The filter's state is 6.5-8 KiB; the session adds the configuration check's fit rows.
        assert!(longest <= 14 * 1024, "{}: {longest} B", kind.name());
    }
}

#[test]
fn a_snapshot_is_refused_by_another_vehicle_configuration_version_or_when_damaged() {
    let drive = drive(3, 40.0);
    let mut s = session(&drive, FilterKind::Fused);
    let mut step = Step::default();
    for m in &drive.measurements[..drive.measurements.len() / 2] {
        s.push_into(m, &mut step);
    }
    let mut buf = [0u8; CAPACITY];
    let len = s.snapshot(&mut buf).unwrap();
    let bytes = &buf[..len];
    let config = *s.filter().config();
    let reason = |r: Result<Session, Error>| match r {
        Err(Error::Snapshot { reason }) => reason,
        other => panic!("not refused: {:?}", other.map(|_| ())),
    };
    let header = snapshot::peek(bytes).unwrap();
    assert_eq!((header.kind, header.session), (FilterKind::Fused, true));

    let mut other_car = config;
    other_car.vehicle.id = VehicleId::new("another car").unwrap();
    assert!(reason(Session::restore(bytes, &other_car)).contains("another vehicle"));
    let mut other_track = config;
    other_track.vehicle.track_m += 0.05;
    assert!(reason(Session::restore(bytes, &other_track)).contains("another configuration"));
    let mut newer = bytes.to_vec();
    newer[4] = snapshot::VERSION + 1;
    assert!(reason(Session::restore(&newer, &config)).contains("version"));
    let mut damaged = bytes.to_vec();
    damaged[len / 2] ^= 0x40;
    assert!(reason(Session::restore(&damaged, &config)).contains("damaged"));
    assert!(reason(Session::restore(&bytes[..len - 1], &config)).contains("truncated"));
    assert!(reason(Session::restore(b"not a snapshot", &config)).contains("not a wsnav snapshot"));
    let mut small = [0u8; 64];
    assert!(
        matches!(s.snapshot(&mut small), Err(Error::Snapshot { reason }) if reason.contains("too small"))
    );
    // And the untouched bytes still restore.
    assert!(Session::restore(bytes, &config).is_ok());
}

#[test]
fn a_bare_filter_snapshots_and_restores_too() {
    use wsnav_core::FusedFilter;
    use wsnav_core::measurement::Measurement;
    let drive = drive(11, 40.0);
    let config = filter_config_for(&drive.config, Tuning::default());
    let mut f = FusedFilter::new(config).unwrap();
    let half = drive.measurements.len() / 2;
    let push =
        |f: &mut FusedFilter, m: &wsnav_core::measurement::Stamped<Measurement>| format!("{:?}", f.push(m));
    for m in &drive.measurements[..half] {
        push(&mut f, m);
    }
    let mut buf = [0u8; CAPACITY];
    let len = f.snapshot(&mut buf).unwrap();
    let mut g = FusedFilter::restore(&buf[..len], &config).unwrap();
    for m in &drive.measurements[half..] {
        assert_eq!(push(&mut f, m), push(&mut g, m));
    }
    assert_eq!(format!("{:?}", f.estimate()), format!("{:?}", g.estimate()));
    // A session's snapshot is not a filter's.
    let s = session(&drive, FilterKind::Fused);
    let len = s.snapshot(&mut buf).unwrap();
    assert!(FusedFilter::restore(&buf[..len], s.filter().config()).is_err());
}

/// A snapshot's `(session, bare filter)` bytes in `scalar`, halfway through a drive.
fn halfway(drive: &Drive, scalar: Scalar) -> (Vec<u8>, Vec<u8>, wsnav_core::filter::Config) {
    let mut s = session_in(drive, FilterKind::Fused, scalar);
    let config = *s.filter().config();
    let mut f = AnyFilter::new_in(FilterKind::Fused, scalar, config).unwrap();
    let mut step = Step::default();
    for m in &drive.measurements[..drive.measurements.len() / 2] {
        s.push_into(m, &mut step);
        let _ = f.push(m);
    }
    let mut buf = [0u8; CAPACITY];
    let len = s.snapshot(&mut buf).unwrap();
    let session = buf[..len].to_vec();
    let len = f.snapshot(&mut buf).unwrap();
    (session, buf[..len].to_vec(), config)
}

fn refusal<T>(r: Result<T, Error>) -> &'static str {
    match r.map(drop) {
        Err(Error::Snapshot { reason }) => reason,
        Err(other) => panic!("refused, but not as a snapshot: {other:?}"),
        Ok(()) => panic!("not refused"),
    }
}

#[test]
fn a_snapshot_is_refused_in_the_other_scalar_naming_both() {
    use wsnav_core::FusedFilter;
    use wsnav_core::filter::{Filter, Fused};
    let drive = drive(5, 40.0);
    let (s32, f32_, config) = halfway(&drive, Scalar::F32);
    let (s64, f64_, _) = halfway(&drive, Scalar::F64);
    assert_eq!(snapshot::peek(&s32).unwrap().scalar, Scalar::F32);
    assert_eq!(snapshot::peek(&f64_).unwrap().scalar, Scalar::F64);
    let f32_in_f64 = "an f32 filter's snapshot, not an f64 one's";
    let f64_in_f32 = "an f64 filter's snapshot, not an f32 one's";
    assert!(refusal(Session::restore_in(&s32, Scalar::F64, &config)).contains(f32_in_f64));
    assert!(refusal(Session::restore_in(&s64, Scalar::F32, &config)).contains(f64_in_f32));
    assert!(refusal(AnyFilter::restore_in(&f32_, Scalar::F64, &config)).contains(f32_in_f64));
    assert!(refusal(AnyFilter::restore_in(&f64_, Scalar::F32, &config)).contains(f64_in_f32));
    // The typed filters know their scalar.
    assert!(refusal(FusedFilter::restore(&f32_, &config)).contains(f32_in_f64));
    assert!(refusal(Filter::<9, Fused, f32>::restore(&f64_, &config)).contains(f64_in_f32));
    // Restored without saying, each comes back in its own.
    assert_eq!(Session::restore(&s32, &config).unwrap().filter().scalar(), Scalar::F32);
    assert_eq!(AnyFilter::restore(&f32_, &config).unwrap().scalar(), Scalar::F32);
    assert_eq!(AnyFilter::restore(&f64_, &config).unwrap().scalar(), Scalar::F64);
    // A header's scalar flipped (its CRC fixed) is found out by the body: never misread.
    for bytes in [&s32, &s64, &f32_, &f64_] {
        let mut flipped = bytes.clone();
        flipped[7] ^= 1;
        recrc(&mut flipped);
        let r = if bytes == &s32 || bytes == &s64 {
            Session::restore(&flipped, &config).map(|_| ())
        } else {
            AnyFilter::restore(&flipped, &config).map(|_| ())
        };
        assert!(refusal(r).contains("damaged"));
    }
    // Another build's feature set (latency-scan, reverse-undo) is refused as such.
    assert_eq!(snapshot::peek(&s64).unwrap().features, Some(snapshot::FEATURES));
    let mut other_build = s64.clone();
    other_build[8] ^= 1;
    recrc(&mut other_build);
    assert!(refusal(Session::restore(&other_build, &config)).contains("another feature set"));
}

/// CRC-32 as the snapshot's (IEEE, reflected), rewritten over all but the last four bytes.
fn recrc(bytes: &mut [u8]) {
    let end = bytes.len() - 4;
    let mut crc = !0u32;
    for &b in &bytes[..end] {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    bytes[end..].copy_from_slice(&(!crc).to_le_bytes());
}

/// The version-1 form of a snapshot: no scalar nor features byte.
fn as_version_1(bytes: &[u8]) -> Vec<u8> {
    let mut v1 = bytes.to_vec();
    v1[4] = 1;
    v1.drain(7..9);
    recrc(&mut v1);
    v1
}

/// Snapshots of versions 1 and 2 kept a pending batch of wheel steps as its rows, version 3 its
/// coefficients, the wheel history's angles in f64 and no summed wheel steps; version 4 keeps the
/// history's angles in the filter's scalar and the summed steps, version 5 the smaller parts
/// in another form (a warm start's calibration, the gyro-bias walk), version 6 the history's
/// stamps as offsets, version 7 the state cut of fw10, version 8 that of fw11 (docs/firmware.md),
/// version 9 adds the fused filter's weight of the gyro's turn, version 10 keeps an f32
/// filter's cumulative angles in f32, version 11 the yaw noise's path into position within a
/// covariance batch, version 12 the learners in the filter's scalar, version 13 an f32 filter's
/// wheel health in f32: the older ones are refused,
/// naming their version, never misread.
#[test]
fn a_snapshot_of_an_older_format_version_is_refused_naming_it() {
    assert_eq!(
        [
            snapshot::VERSION,
            snapshot::VERSION_12,
            snapshot::VERSION_11,
            snapshot::VERSION_10,
            snapshot::VERSION_9,
            snapshot::VERSION_8,
            snapshot::VERSION_7,
            snapshot::VERSION_6,
            snapshot::VERSION_5,
            snapshot::VERSION_4,
            snapshot::VERSION_3,
            snapshot::VERSION_2,
            snapshot::VERSION_1
        ],
        [13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1]
    );
    let drive = drive(9, 40.0);
    let (s64, f64_, config) = halfway(&drive, Scalar::F64);
    let older = |version: u8| {
        let mut old = s64.clone();
        old[4] = version;
        recrc(&mut old);
        old
    };
    for old in [
        older(12),
        older(11),
        older(10),
        older(9),
        older(8),
        older(7),
        older(6),
        older(5),
        older(4),
        older(3),
        older(2),
        as_version_1(&s64),
    ] {
        assert!(refusal(Session::restore(&old, &config)).contains("older snapshot format version"));
        assert!(snapshot::peek(&old).is_err());
    }
    assert!(refusal(Session::restore(&older(12), &config)).contains("(12: this build reads version 13"));
    assert!(refusal(Session::restore(&older(11), &config)).contains("(11: this build reads version 13"));
    assert!(refusal(Session::restore(&older(10), &config)).contains("(10: this build reads version 13"));
    assert!(refusal(Session::restore(&older(9), &config)).contains("(9: this build reads version 13"));
    assert!(refusal(Session::restore(&older(8), &config)).contains("(8: this build reads version 13"));
    assert!(refusal(Session::restore(&older(7), &config)).contains("(7: this build reads version 13"));
    assert!(refusal(Session::restore(&older(6), &config)).contains("(6: this build reads version 13"));
    assert!(refusal(Session::restore(&older(5), &config)).contains("(5: this build reads version 13"));
    assert!(refusal(AnyFilter::restore(&as_version_1(&f64_), &config)).contains("older snapshot format"));
    // A newer version is refused too.
    let mut v14 = s64.clone();
    v14[4] = 14;
    assert!(refusal(Session::restore(&v14, &config)).contains("version"));
}
