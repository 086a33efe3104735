//! The clock alignment's unit tests.
use super::*;

#[test]
fn laps_tied_near_zero_are_said_quietly_far_from_zero_in_doubt() {
    let e = |offset_s: f64| OffsetEstimate {
        offset_ns: (offset_s * 1e9) as i64,
        sigma_s: 0.001,
        correlation: 1.0,
        runner_up: 1.0,
        residual_mps: 0.03,
        scale: 1.0,
        samples: 100,
        overlap_s: 200.0,
    };
    let near = e(0.12).to_string();
    assert!(e(0.12).ambiguous() && !e(0.12).in_doubt());
    assert!(!near.contains("ambiguous") && near.contains("laps repeat"), "{near}");
    assert!(e(18.0).in_doubt() && e(18.0).to_string().contains("ambiguous"));
    let clear = OffsetEstimate { runner_up: 0.5, ..e(0.12) };
    assert!(!clear.to_string().contains("laps"));
}
use wsnav_core::measurement::GnssVelocity;

/// A drive whose speed wanders (accelerations up to ~1 m/s^2).
fn speed(t: f64) -> f64 {
    12.0 + 3.0 * (t / 7.0).sin() + 1.5 * (t / 2.3).sin() + 0.8 * (t / 1.1 + 1.0).sin()
}

fn series(
    wheel_t0_ns: i64,
    gnss_t0_ns: i64,
    offset_s: f64,
    duration_s: f64,
    f: impl Fn(f64) -> f64,
) -> (SpeedSeries, SpeedSeries) {
    let mut w = SpeedSeries::new(0.3);
    let mut rng = wsnav_core::rng::Rng::new(7);
    for i in 0..(duration_s * 100.0) as i64 {
        let t = i as f64 * 0.01;
        let v = f(t) * 1.02; // a 2 % scale error
        w.push(&Stamped {
            stamp_ns: wheel_t0_ns + i * 10_000_000,
            value: Measurement::Wheels(WheelSample::Speeds { left_mps: v, right_mps: v }),
        });
    }
    let mut g = SpeedSeries::new(0.3);
    for i in 0..(duration_s * 10.0) as i64 {
        // GNSS epoch at GNSS time u sees the speed at wheel time u - offset.
        let u = i as f64 * 0.1;
        let v = f(u - offset_s) + 0.03 * rng.normal();
        g.push(&Stamped {
            stamp_ns: gnss_t0_ns + i * 100_000_000,
            value: Measurement::GnssVelocity(GnssVelocity {
                east_mps: v,
                north_mps: 0.0,
                sigma_mps: f64::NAN,
            }),
        });
    }
    (w, g)
}

#[test]
fn two_clocks_are_aligned_to_milliseconds() {
    // Wheel clock from boot, GNSS in UTC; the GNSS speed is 0.16 s late as well.
    let (boot, utc) = (46_408_000_000_000_i64, 1_533_226_488_000_000_000_i64);
    let (w, g) = series(boot, utc, 0.163, 120.0, speed);
    let e = estimate_offset(&w, &g, &OffsetOptions::two_clocks()).unwrap();
    let want = utc - boot + 163_000_000;
    assert!((e.offset_ns - want).abs() < 5_000_000, "{e} vs {want}");
    assert!(e.sigma_s < 0.01 && e.correlation > 0.9, "{e}");
}

#[test]
fn gps_time_for_utc_on_one_clock_is_found() {
    let (w, g) = series(1_000_000_000_000, 1_000_000_000_000, 18.0, 200.0, speed);
    let e = estimate_offset(&w, &g, &OffsetOptions::one_clock()).unwrap();
    assert!((e.offset_s() - 18.0).abs() < 0.005, "{e}");
}

#[test]
fn steady_or_short_logs_are_refused() {
    let (w, g) = series(0, 0, 0.0, 120.0, |_| 15.0);
    let e = estimate_offset(&w, &g, &OffsetOptions::two_clocks()).unwrap_err();
    assert!(e.to_string().contains("too steady"), "{e}");
    let (w, g) = series(0, 0, 0.0, 5.0, speed);
    let e = estimate_offset(&w, &g, &OffsetOptions::two_clocks()).unwrap_err();
    assert!(e.to_string().contains("too short"), "{e}");
}

#[test]
fn the_scouted_fine_scan_finds_what_the_full_scan_finds() {
    // The scan over every 2 ms lag, as fine_peak did before it scouted.
    let full = |x: &[(f64, f64)], w: &Uniform, center: f64, half_range: f64| {
        let cost = |o: f64| block_fits(x, w, o, x.len())[0].cost();
        let lags: Vec<(f64, f64)> = fine_lags(center, half_range).map(|o| (o, cost(o).0)).collect();
        let o = fine_vertex(&lags).unwrap();
        let (c, k, n) = cost(o);
        (o, c, k, n)
    };
    for (k, offset_s) in [0.0, 0.037, -0.081, 0.163, 0.5].into_iter().enumerate() {
        let wobble = move |t: f64| speed(t) + 0.4 * (t / (0.7 + 0.1 * k as f64)).sin();
        let (w, g) = series(0, 0, offset_s, 150.0, wobble);
        let wheels = Rel::new(&w.series().0);
        let wu = Uniform::new(&wheels, 0.01, 0.3);
        let gnss = Rel::new(&g.gnss);
        let x = gnss_speeds(&gnss);
        // Relative offsets (the wheel speeds start half a window late); the coarse peak is
        // within a grid step (0.1 s) of the offset, either side.
        let o_rel = offset_s - (gnss.t0_ns - wheels.t0_ns) as f64 * 1e-9;
        for center in [o_rel - 0.09, o_rel, o_rel + 0.07] {
            for half in [FINE_HALF_S, 0.4] {
                let (a, b) = (fine_peak(&x, &wu, center, half), full(&x, &wu, center, half));
                assert_eq!(a, b, "offset {offset_s} s, centre {center} s, half range {half} s");
                assert!((a.0 - o_rel).abs() < 0.005, "{a:?} vs {o_rel}");
            }
        }
    }
}

#[test]
fn the_blocked_coarse_scan_has_the_bits_of_the_pairwise_one() {
    // Gaps (NaN) of both grids at scattered cells, a negative value with a zero product, and
    // lag counts that leave a partial last block.
    let cells = 311;
    let grid = |seed: u64| -> Vec<f64> {
        let mut x = seed;
        (0..cells)
            .map(|k| {
                x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                let u = (x >> 11) as f64 / (1u64 << 53) as f64;
                if k % 17 == 3 || u < 0.05 {
                    f64::NAN
                } else if k % 29 == 0 {
                    -0.0
                } else {
                    3.0 * u - 1.2
                }
            })
            .collect()
    };
    let (aw, ag) = (grid(1), grid(2));
    for lags in [(-40_i64, 37_i64), (-3, 0), (0, 5), (5, 9), (-300, 300)] {
        let blocked = coarse_correlations(&aw, &ag, lags);
        assert_eq!(blocked.len() as i64, lags.1 - lags.0 + 1);
        for (j, c) in (lags.0..=lags.1).zip(&blocked) {
            let mut r = Corr::default();
            for (k, &a) in aw.iter().enumerate() {
                let Some(&b) = usize::try_from(k as i64 + j).ok().and_then(|i| ag.get(i)) else { continue };
                if a.is_finite() && b.is_finite() {
                    r.add(b, a);
                }
            }
            let bits = |c: &Corr| [c.n, c.sx, c.sy, c.sxx, c.syy, c.sxy].map(f64::to_bits);
            assert_eq!(bits(c), bits(&r), "lag {j} of {lags:?}");
        }
    }
}
