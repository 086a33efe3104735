//! The filters in `f32` (a single-precision FPU's scalar) against `f64` on random drives: the
//! covariance stays positive definite and the end-of-outage error stays close to `f64`'s.

use nalgebra::Cholesky;
use wsnav_core::filter::{Filter, Fused, Model, Wheelspeed};
use wsnav_core::geo::EnuFrame;
use wsnav_core::measurement::Measurement;
use wsnav_core::{Real, Tuning};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Drive, SimConfig, simulate};

/// GNSS is cut for this long before the last 5 s of each drive (s).
const OUTAGE_S: f64 = 60.0;

/// The horizontal error (m) at the end of the outage of `drive` for the filter `M` in `S`, and
/// whether its covariance was symmetric positive definite there.
fn end_of_outage_error<const N: usize, M: Model, S: Real>(drive: &Drive) -> (f64, bool) {
    let config = filter_config_for(&drive.config, Tuning::default());
    let mut filter = Filter::<N, M, S>::new(config).unwrap();
    let first_ns = drive.measurements[0].stamp_ns;
    let end_ns = drive.truth.last().unwrap().stamp_ns - 5_000_000_000;
    let start_ns = end_ns - (OUTAGE_S * 1e9) as i64;
    assert!(start_ns > first_ns + 60_000_000_000, "the filter converges before the outage");
    for m in drive.measurements.iter().take_while(|m| m.stamp_ns <= end_ns) {
        let gnss = !matches!(m.value, Measurement::Wheels(_) | Measurement::Gyro { .. });
        if gnss && m.stamp_ns >= start_ns {
            continue;
        }
        let _ = filter.push(m);
    }
    let estimate = filter.estimate().unwrap();
    let truth = drive.truth_at(filter.time_ns().unwrap()).unwrap();
    let origin = EnuFrame::new(drive.config.origin);
    let at = origin.enu_from_geodetic(&filter.geodetic(&estimate).unwrap());
    let expected = origin.enu_from_geodetic(&wsnav_core::geo::Geodetic {
        lat_deg: truth.lat_deg,
        lon_deg: truth.lon_deg,
        alt_m: truth.alt_m,
    });
    let ekf = filter.ekf().unwrap();
    let p = *ekf.covariance();
    let positive = p == p.transpose() && Cholesky::new(p).is_some();
    (f64::hypot(at.x - expected.x, at.y - expected.y), positive)
}

fn quantiles(mut v: Vec<f64>) -> [f64; 3] {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    [at(0.5), at(0.9), at(1.0)]
}

#[test]
fn f32_keeps_the_covariance_positive_and_the_outage_error_of_f64() {
    let seeds = 1..=12_u64;
    for (name, run) in [
        (
            "fused",
            (|d: &Drive| (end_of_outage_error::<9, Fused, f64>(d), end_of_outage_error::<9, Fused, f32>(d)))
                as fn(&Drive) -> _,
        ),
        ("wheelspeed", |d: &Drive| {
            (end_of_outage_error::<6, Wheelspeed, f64>(d), end_of_outage_error::<6, Wheelspeed, f32>(d))
        }),
    ] {
        let (mut e64, mut e32) = (Vec::new(), Vec::new());
        for seed in seeds.clone() {
            let drive = simulate(SimConfig::random(seed)).unwrap();
            let ((a, pd64), (b, pd32)) = run(&drive);
            assert!(pd64 && pd32, "{name} seed {seed}: P not positive definite (f64 {pd64}, f32 {pd32})");
            println!("{name} seed {seed}: {:.0} s, f64 {a:.3} m, f32 {b:.3} m", drive.duration_s());
            e64.push(a);
            e32.push(b);
        }
        let (q64, q32) = (quantiles(e64), quantiles(e32));
        println!("{name}: end-of-outage error median/p90/max: f64 {q64:.3?} m, f32 {q32:.3?} m");
        assert!(q32[0] <= 1.1 * q64[0], "{name}: f32 median {} m against f64 {} m", q32[0], q64[0]);
    }
}

#[test]
fn a_100_km_drive_in_f32_moves_with_f64_to_the_millimetre() {
    // The position stays an offset from a frame origin that moves with the car (every 2 km, on
    // a fix), so f32 carries it to a fraction of a millimetre however far the drive (its step
    // there is 0.24 mm): at every wheel sample the f32 filter's step matches the f64 filter's
    // to under a centimetre (5 mm at worst on this drive).
    let drive = simulate(SimConfig::highway(3, 100.0)).unwrap();
    assert!(drive.distance_m() > 99_000.0);
    let config = filter_config_for(&drive.config, Tuning::default());
    let mut f64_filter = Filter::<9, Fused, f64>::new(config).unwrap();
    let mut f32_filter = Filter::<9, Fused, f32>::new(config).unwrap();
    let origin = EnuFrame::new(drive.config.origin);
    let enu = |f: &dyn Fn() -> Option<wsnav_core::geo::Geodetic>| f().map(|g| origin.enu_from_geodetic(&g));
    let (mut last, mut worst_step_m, mut worst_apart_m, mut steps) =
        (None::<nalgebra::Vector2<f64>>, 0.0_f64, 0.0_f64, 0_u64);
    for m in &drive.measurements {
        let _ = f64_filter.push(m);
        let _ = f32_filter.push(m);
        if !matches!(m.value, Measurement::Wheels(_)) {
            continue;
        }
        let a = enu(&|| f64_filter.estimate().and_then(|e| f64_filter.geodetic(&e)));
        let b = enu(&|| f32_filter.estimate().and_then(|e| f32_filter.geodetic(&e)));
        let (Some(a), Some(b)) = (a, b) else { continue };
        let apart: nalgebra::Vector2<f64> = (b - a).xy();
        worst_apart_m = worst_apart_m.max(apart.norm());
        if let Some(previous) = last {
            let step_m = (apart - previous).norm();
            worst_step_m = worst_step_m.max(step_m);
            steps += 1;
        }
        last = Some(apart);
    }
    println!(
        "100 km in f32: {steps} wheel steps, the f32 step at most {:.3} mm from the f64 one, the two at most {worst_apart_m:.3} m apart",
        worst_step_m * 1e3
    );
    assert!(steps > 1_000_000);
    assert!(worst_step_m < 0.01, "{worst_step_m} m");
}

#[test]
fn a_session_chooses_its_scalar_at_run_time() {
    use wsnav_core::session::{FilterKind, Reference, Scalar, Session, SessionOptions};
    let drive = simulate(SimConfig::random(5)).unwrap();
    let config = filter_config_for(&drive.config, Tuning::default());
    let options =
        SessionOptions { outage: None, output_period_ns: 0, reference: Reference::Gnss, warm_start: None };
    let run = |scalar: Scalar| {
        let mut session = Session::new_in(FilterKind::Fused, scalar, config, options).unwrap();
        assert_eq!(session.filter().scalar(), scalar);
        for m in &drive.measurements {
            session.push(m);
        }
        let e = session.filter().estimate().unwrap();
        (e.east_m, e.north_m, session.summary().estimates)
    };
    let (a, b) = (run(Scalar::F64), run(Scalar::F32));
    assert_eq!(a.2, b.2);
    assert!(f64::hypot(a.0 - b.0, a.1 - b.1) < 0.05, "{a:?} against {b:?}");
    assert_eq!(Scalar::from_name("f32"), Some(Scalar::F32));
    assert_eq!(Scalar::from_name("f16"), None);
}

#[test]
fn the_papers_scenarios_in_f32_end_their_outages_where_f64_does() {
    use wsnav_core::session::{FilterKind, Scalar};
    use wsnav_sim::Scenario;
    use wsnav_sim::study::{outage_for, paper_protocol, run_study_in};
    let kinds = [FilterKind::Fused, FilterKind::Wheelspeed, FilterKind::Gyro];
    for scenario in [Scenario::Garage, Scenario::WideLot, Scenario::Commercial] {
        // The paper's protocol (150 s of calibration, then GNSS cut until 5 s before the end);
        // the mean over three seeds of the error at the end of the outage, against the truth.
        let mut mean_m = [[0.0_f64; 2]; 3];
        for seed in 1..=3 {
            let (sim, (start, end)) = paper_protocol(scenario, seed);
            let drive = simulate(sim).unwrap();
            let config = filter_config_for(&drive.config, Tuning::default());
            let outage = outage_for(&drive, start, end).unwrap();
            for (s, scalar) in [Scalar::F64, Scalar::F32].into_iter().enumerate() {
                let results =
                    run_study_in(&drive, &kinds, scalar, &config, Some(outage), 1_000_000_000).unwrap();
                for (mean, r) in mean_m.iter_mut().zip(&results) {
                    mean[s] += r.metrics.unwrap().position_error_m / 3.0;
                }
            }
        }
        for (kind, [e64, e32]) in kinds.iter().zip(mean_m) {
            println!(
                "{} {}: mean end-of-outage error f64 {e64:.3} m, f32 {e32:.3} m",
                scenario.name(),
                kind.name()
            );
            assert!(e32 <= 1.1 * e64, "{} {}: f32 {e32} m against f64 {e64} m", scenario.name(), kind.name());
        }
    }
}
