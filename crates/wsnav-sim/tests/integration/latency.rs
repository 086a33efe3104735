//! The GNSS velocity latency scan on simulated drives: a latency put into the GNSS stamps is
//! learnt at every GNSS rate that leaves the scan its wheel history, and none is learnt where the
//! simulator has none (at 20 Hz the next epoch comes before the wheels have covered the scan's
//! window around the last one: the scan once extrapolated over the gap and learnt 40-70 ms).

use wsnav_core::Tuning;
use wsnav_core::measurement::{Measurement, Stamped};
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Drive, SimConfig, simulate};

/// A random drive of the distribution example at `rate_hz` GNSS, its first 240 s.
fn drive(seed: u64, rate_hz: f64) -> Drive {
    let mut config = SimConfig::random(seed);
    if (config.gnss_rate_hz - rate_hz).abs() > 1e-9 {
        config.gnss_rate_hz = rate_hz;
        config.gnss_offset_ns = 0;
    }
    config.duration_s = config.duration_s.min(240.0);
    simulate(config).expect("a drive")
}

/// The GNSS messages stamped `latency_ns` late (measured that long before their stamp).
fn late(drive: &Drive, latency_ns: i64) -> Vec<Stamped<Measurement>> {
    let mut out: Vec<_> = drive
        .measurements
        .iter()
        .map(|m| match m.value {
            Measurement::GnssFix(_) | Measurement::GnssVelocity(_) | Measurement::GnssSpeed(_) => {
                Stamped { stamp_ns: m.stamp_ns + latency_ns, ..*m }
            }
            _ => *m,
        })
        .collect();
    out.sort_by_key(|m| m.stamp_ns);
    out
}

/// The wheel-speed filter's (estimate, applied) latency (s) at the end of `measurements`.
fn learnt(drive: &Drive, measurements: &[Stamped<Measurement>]) -> (Option<f64>, f64) {
    let config = filter_config_for(&drive.config, Tuning::default());
    let options =
        SessionOptions { output_period_ns: 1_000_000_000, reference: Reference::Truth, ..Default::default() };
    let mut s = Session::new(FilterKind::Wheelspeed, config, options).unwrap();
    for m in measurements {
        let _ = s.push(m);
    }
    s.summary().gnss_velocity_latency_s
}

#[test]
fn a_gnss_latency_is_learnt_at_10_and_20_hz() {
    // (Once applied, the latency was learnt again on the corrected stamps, as ~0: here at
    // 10 Hz 79 ms of the 150 were kept.)
    for rate_hz in [10.0, 20.0] {
        let d = drive(2070, rate_hz);
        let (found, applied) = learnt(&d, &late(&d, 150_000_000));
        let found = found.unwrap_or(f64::NAN);
        assert!((found - 0.15).abs() < 0.015, "{rate_hz} Hz: {found}");
        assert!((applied - found).abs() < 0.02, "{rate_hz} Hz: {applied} {found}");
    }
}

#[test]
fn no_gnss_latency_is_invented_at_20_hz() {
    // These drives (all 20 Hz) learnt 49-66 ms from nothing, and applied it.
    for seed in [2010, 2021, 2043, 2044, 2070, 2087] {
        let d = drive(seed, 20.0);
        let (none, applied) = learnt(&d, &d.measurements);
        assert!(applied == 0.0 && none.is_none_or(|l| l < 0.03), "{seed}: {none:?} {applied}");
    }
}
