//! Snapshots of a running session (`wsnav_core::snapshot`): a session restored from a snapshot
//! taken anywhere in a drive continues bit for bit as the original; a snapshot of another
//! vehicle, configuration, version, or a damaged one is refused naming why.

use proptest::prelude::*;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions, Step};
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
    let mut s = Session::new(kind, config, options).expect("valid config");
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
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

    #[test]
    fn a_restored_session_continues_bit_for_bit(seed in 0u64..10_000, kind_at in 0usize..5, split in 0.02f64..0.98) {
        let drive = drive(seed, 60.0);
        let kind = FilterKind::ALL[kind_at];
        let at = ((drive.measurements.len() as f64) * split) as usize;
        // Replay to the split point, snapshot, and carry on both.
        let mut original = session(&drive, kind);
        let mut step = Step::default();
        for m in &drive.measurements[..at] {
            original.push_into(m, &mut step);
        }
        let mut buf = [0u8; CAPACITY];
        let len = original.snapshot(&mut buf).expect("a snapshot");
        let config = *original.filter().config();
        let mut restored = Session::restore(&buf[..len], &config).expect("restored");
        let a = trace(&mut original, &drive, at);
        let b = trace(&mut restored, &drive, at);
        prop_assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            prop_assert_eq!(x, y, "{} seed {}: step {} after the split at {} differs", kind.name(), seed, i, at);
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
    for kind in FilterKind::ALL {
        let mut s = session(&drive, kind);
        let mut step = Step::default();
        let mut longest = 0;
        let mut buf = [0u8; CAPACITY];
        for (i, m) in drive.measurements.iter().enumerate() {
            s.push_into(m, &mut step);
            if i % 5_000 == 0 {
                longest = longest.max(s.snapshot(&mut buf).expect("fits the capacity"));
            }
        }
        println!("{}: longest snapshot {longest} B", kind.name());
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
