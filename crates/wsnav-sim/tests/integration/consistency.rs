//! Long-run soundness and statistical consistency.

use nalgebra::{Matrix3, SMatrix, SymmetricEigen, Vector3};
use wsnav_core::Tuning;
use wsnav_core::filter::wrap_angle;
use wsnav_core::metrics::GnssOutage;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Scenario, SimConfig, SimEvent, Simulator, simulate};

const S: i64 = 1_000_000_000;

#[test]
fn ten_hours_with_gnss_coming_and_going_keep_the_covariance_positive_definite() {
    // 10 h on the commercial loop (bumps, crown, braking) at 200 Hz wheels; GNSS lost for 2
    // minutes every 20 minutes and for 10 minutes once.
    let mut sim = SimConfig::new(Scenario::Commercial, 11);
    sim.duration_s = 36_000.0;
    sim.wheel_rate_hz = 200.0;
    sim.truth_rate_hz = 1.0;
    sim.gnss_outages_s = (1..30).map(|k| (f64::from(k) * 1200.0, f64::from(k) * 1200.0 + 120.0)).collect();
    sim.gnss_outages_s.push((20_000.0, 20_600.0));
    let config = filter_config_for(&sim, Tuning::default());
    for kind in [FilterKind::Wheelspeed, FilterKind::Gyro, FilterKind::Fused] {
        let mut runner = Session::new(
            kind,
            config,
            SessionOptions {
                outage: None,
                output_period_ns: 0,
                reference: Reference::Truth,
                warm_start: None,
            },
        )
        .unwrap();
        let (mut checks, mut worst_eigen, mut worst_error) = (0, f64::INFINITY, 0.0_f64);
        for event in Simulator::new(sim.clone()).unwrap() {
            match event {
                SimEvent::Measurement(m) => {
                    let _ = runner.push(&m);
                }
                SimEvent::Truth(t) if (t.stamp_ns - sim.start_ns) % (60 * S) == 0 => {
                    // Unused rows of the 9 x 9 are the identity, so the smallest eigenvalue is the filter's.
                    let Some((p, n)) = runner.filter().with_state(|x, p| {
                        let n = x.len();
                        (
                            SMatrix::<f64, 9, 9>::from_fn(|i, j| {
                                if i < n && j < n { p[i + j * n] } else { f64::from(u8::from(i == j)) }
                            }),
                            n,
                        )
                    }) else {
                        continue;
                    };
                    assert!((0..n).all(|i| (0..n).all(|j| p[(i, j)].to_bits() == p[(j, i)].to_bits())));
                    worst_eigen = worst_eigen.min(SymmetricEigen::new(p).eigenvalues.min());
                    let e = runner.filter().estimate().unwrap();
                    worst_error = worst_error.max(f64::hypot(e.east_m - t.east_m, e.north_m - t.north_m));
                    checks += 1;
                }
                SimEvent::Truth(_) => {}
            }
        }
        println!(
            "{}: {checks} checks, smallest eigenvalue {worst_eigen:.3e}, worst position error {worst_error:.2} m; {:?}",
            kind.name(),
            runner.filter().stats()
        );
        assert!(checks >= 590);
        assert!(worst_eigen > 0.0, "{}: {worst_eigen}", kind.name());
        // The worst moment is the end of the 10-minute outage (~7 km dead-reckoned): within the
        // paper's commercial-loop error rates (4.6 % wheel-speed heading, 2.3 % gyro; the fused
        // filter has the gyro, so the gyro's).
        let bound = if kind == FilterKind::Wheelspeed { 0.046 } else { 0.023 } * 600.0 * 12.0;
        assert!(worst_error < bound, "{}: {worst_error} m (bound {bound} m)", kind.name());
    }
}

/// Mean NEES of `[east, north, yaw]` every 10 s over `runs` seeded garage drives with GNSS cut
/// from 120 s to 180 s, GNSS errors white at the filter's assumed sigma.
fn mean_nees(kind: FilterKind, runs: u64) -> Vec<(i64, f64)> {
    let mut sums = [0.0; 25];
    for seed in 1..=runs {
        let mut sim = SimConfig::new(Scenario::Garage, seed);
        sim.duration_s = 240.0;
        sim.gnss.markov_m = 0.0;
        sim.gnss.white_m = sim.gnss.reported_sigma_m;
        let drive = simulate(sim).unwrap();
        let config = filter_config_for(&drive.config, Tuning::default());
        let t0 = drive.config.start_ns;
        let outage = GnssOutage { start_ns: t0 + 120 * S, end_ns: t0 + 180 * S };
        let options = SessionOptions {
            outage: Some(outage),
            output_period_ns: 0,
            reference: Reference::Truth,
            warm_start: None,
        };
        let mut runner = Session::new(kind, config, options).unwrap();
        let mut next = t0 + 10 * S;
        for m in &drive.measurements {
            let _ = runner.push(m);
            if m.stamp_ns < next {
                continue;
            }
            let p = runner.filter().with_state(|x, p| Matrix3::from_fn(|i, j| p[i + j * x.len()]));
            if let (Some(e), Some(p)) = (runner.filter().estimate(), p) {
                let t = drive.truth_at(e.stamp_ns).unwrap();
                let err = Vector3::new(
                    e.east_m - t.east_m,
                    e.north_m - t.north_m,
                    wrap_angle(e.yaw_rad - t.yaw_rad),
                );
                sums[((next - t0) / (10 * S)) as usize] +=
                    err.dot(&(p.try_inverse().unwrap() * err)) / runs as f64;
            }
            next += 10 * S;
        }
    }
    sums.iter().enumerate().skip(1).map(|(k, v)| (k as i64 * 10, *v)).collect()
}

#[test]
fn nees_is_not_overconfident_over_monte_carlo_runs() {
    // 20 runs x 3 d.o.f.: 20 * mean NEES ~ chi2(60); its 97.5 % quantile is 83.3, so a mean
    // above 4.17 would show overconfidence (two-sided 95 %: [2.02, 4.17]).
    const UPPER: f64 = 83.30 / 20.0;
    for kind in [FilterKind::Wheelspeed, FilterKind::Gyro, FilterKind::Fused] {
        let nees = mean_nees(kind, 20);
        println!("{} mean NEES every 10 s (GNSS cut 120-180 s): {nees:?}", kind.name());
        for &(t, v) in &nees {
            assert!(v < UPPER, "{} at {t} s: mean NEES {v}", kind.name());
        }
        // Aided, the filter is conservative but not absurdly so (mean NEES ~1.2 of 3).
        let aided: Vec<f64> = nees.iter().filter(|(t, _)| (30..120).contains(t)).map(|(_, v)| *v).collect();
        let mean = aided.iter().sum::<f64>() / aided.len() as f64;
        assert!(mean > 0.5, "{}: {mean}", kind.name());
    }
}
