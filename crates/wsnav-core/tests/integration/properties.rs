//! Invariants of the EKF and the filters, as property tests (proptest).

use nalgebra::{Matrix2, SMatrix, SVector, SymmetricEigen};
use proptest::prelude::*;
use wsnav_core::ekf::Ekf;
use wsnav_core::geo::{EnuFrame, Geodetic};
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::session::{AnyFilter, FilterKind};
use wsnav_core::{Config, Real};

const ORIGIN: Geodetic = Geodetic { lat_deg: 37.4275, lon_deg: -122.1697, alt_m: 30.0 };

fn min_eigenvalue5(p: &SMatrix<f64, 5, 5>) -> f64 {
    SymmetricEigen::new(*p).eigenvalues.min()
}

fn min_eigenvalue7(p: &SMatrix<f64, 7, 7>) -> f64 {
    SymmetricEigen::new(*p).eigenvalues.min()
}

fn is_symmetric<const N: usize>(p: &SMatrix<f64, N, N>) -> bool {
    (0..N).all(|i| (0..N).all(|j| p[(i, j)].to_bits() == p[(j, i)].to_bits()))
}

prop_compose! {
    fn spd5()(l in proptest::collection::vec(-1.0..1.0f64, 25), d in proptest::collection::vec(0.01..2.0f64, 5)) -> SMatrix<f64, 5, 5> {
        let l = SMatrix::<f64, 5, 5>::from_iterator(l).lower_triangle();
        l * l.transpose() + SMatrix::from_diagonal(&SVector::<f64, 5>::from_iterator(d))
    }
}

/// One update of an EKF in `S` from `p` (given in f64), with `tolerance` the relative rounding
/// the scalar allows: the trace does not grow, `P` stays exactly symmetric and positive.
fn update_keeps_p_positive<S: Real>(
    p: &SMatrix<f64, 5, 5>,
    h: &[f64],
    r: &[f64],
    y: &[f64],
    tolerance: f64,
) -> Result<(), TestCaseError> {
    let mut ekf = Ekf::new(SVector::<S, 5>::zeros(), p.map(S::of)).unwrap();
    let h = SMatrix::<S, 2, 5>::from_iterator(h.iter().map(|&v| S::of(v)));
    let r = Matrix2::new(S::of(r[0]), S::zero(), S::zero(), S::of(r[1]));
    let before = ekf.covariance().trace().to_f64();
    ekf.update(&SVector::<S, 2>::new(S::of(y[0]), S::of(y[1])), &h, &r, None).unwrap();
    let after = ekf.covariance().map(Real::to_f64);
    prop_assert!(after.trace() <= before * (1.0 + tolerance));
    prop_assert!(is_symmetric(&after));
    prop_assert!(min_eigenvalue5(&after) >= -tolerance * before);
    Ok(())
}

proptest! {
    #[test]
    fn an_update_never_increases_the_trace_and_keeps_p_positive(
        p in spd5(),
        h in proptest::collection::vec(-2.0..2.0f64, 10),
        r in proptest::collection::vec(1e-4..1.0f64, 2),
        y in proptest::collection::vec(-5.0..5.0f64, 2),
    ) {
        update_keeps_p_positive::<f64>(&p, &h, &r, &y, 1e-12)?;
        // f32 (epsilon 1.2e-7): the Joseph form keeps P positive to within rounding of its trace.
        update_keeps_p_positive::<f32>(&p, &h, &r, &y, 1e-5)?;
    }
}

/// One random input step for the filters.
#[derive(Clone, Debug)]
enum Input {
    Wheels { dt_ms: u8, left_ticks: u8, right_ticks: u8 },
    Gyro { rate: f64 },
    Fix { east_noise: f64, north_noise: f64, sigma: f64 },
    Velocity { speed: f64, course: f64 },
}

fn input() -> impl Strategy<Value = Input> {
    prop_oneof![
        8 => (0u8..20, 0u8..4, 0u8..4).prop_map(|(dt_ms, left_ticks, right_ticks)| Input::Wheels { dt_ms, left_ticks, right_ticks }),
        2 => (-1.0..1.0f64).prop_map(|rate| Input::Gyro { rate }),
        1 => (-3.0..3.0f64, -3.0..3.0f64, -1.0..2.0f64).prop_map(|(east_noise, north_noise, sigma)| Input::Fix { east_noise, north_noise, sigma }),
        1 => (0.0..20.0f64, -4.0..4.0f64).prop_map(|(speed, course)| Input::Velocity { speed, course }),
    ]
}

/// A filter that has been initialised by a fix and a course, with its clock and wheel angles.
struct Rig {
    filter: AnyFilter,
    frame: EnuFrame,
    stamp_ns: i64,
    left_rad: f64,
    right_rad: f64,
}

impl Rig {
    fn new(kind: FilterKind) -> Self {
        let config = Config { origin: Some(ORIGIN), ..Config::default() };
        let mut rig = Self {
            filter: AnyFilter::new(kind, config).unwrap(),
            frame: EnuFrame::new(ORIGIN),
            stamp_ns: 1_000_000_000,
            left_rad: 0.0,
            right_rad: 0.0,
        };
        rig.push_wheels(1, 0, 0);
        rig.push(Measurement::Gyro { yaw_rate_radps: 0.0 }).unwrap();
        rig.push(Measurement::GnssFix(GnssFix { position: ORIGIN, sigma_east_m: 0.1, sigma_north_m: 0.1 }))
            .unwrap();
        let course = GnssVelocity { east_mps: 10.0, north_mps: 0.0, sigma_mps: 0.02 };
        assert_eq!(rig.push(Measurement::GnssVelocity(course)).unwrap(), wsnav_core::Outcome::Initialised);
        assert!(rig.filter.estimate().is_some());
        rig
    }

    fn push(&mut self, value: Measurement) -> wsnav_core::Result<wsnav_core::Outcome> {
        self.filter.push(&Stamped { stamp_ns: self.stamp_ns, value })
    }

    fn push_wheels(&mut self, dt_ms: u8, left_ticks: u8, right_ticks: u8) {
        let tick = core::f64::consts::TAU / 100.0;
        self.stamp_ns += i64::from(dt_ms) * 1_000_000;
        self.left_rad += f64::from(left_ticks) * tick;
        self.right_rad += f64::from(right_ticks) * tick;
        let _ = self.push(Measurement::Wheels(WheelSample::Angles {
            left_rad: self.left_rad,
            right_rad: self.right_rad,
        }));
    }

    fn apply(&mut self, input: &Input) {
        match *input {
            Input::Wheels { dt_ms, left_ticks, right_ticks } => {
                self.push_wheels(dt_ms, left_ticks, right_ticks);
            }
            Input::Gyro { rate } => {
                let _ = self.push(Measurement::Gyro { yaw_rate_radps: rate });
            }
            Input::Fix { east_noise, north_noise, sigma } => {
                let e = self.filter.estimate().unwrap();
                let p = nalgebra::Vector3::new(e.east_m + east_noise, e.north_m + north_noise, 0.0);
                let position = self.frame.geodetic_from_enu(&p);
                let _ = self.push(Measurement::GnssFix(GnssFix {
                    position,
                    sigma_east_m: sigma,
                    sigma_north_m: sigma,
                }));
            }
            Input::Velocity { speed, course } => {
                let v = GnssVelocity {
                    east_mps: speed * course.cos(),
                    north_mps: speed * course.sin(),
                    sigma_mps: f64::NAN,
                };
                let _ = self.push(Measurement::GnssVelocity(v));
            }
        }
    }

    fn covariance(&self) -> SMatrix<f64, 7, 7> {
        self.filter
            .with_state(|x, p| {
                let n = x.len();
                SMatrix::<f64, 7, 7>::from_fn(|i, j| if i < n && j < n { p[i + j * n] } else { 0.0 })
            })
            .unwrap()
    }

    fn snapshot(&self) -> String {
        format!("{:?}", self.filter)
    }
}

fn kinds() -> impl Strategy<Value = FilterKind> {
    prop::sample::select(FilterKind::ALL.to_vec())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn covariance_stays_symmetric_positive_semidefinite(kind in kinds(), inputs in proptest::collection::vec(input(), 1..400)) {
        let mut rig = Rig::new(kind);
        for i in &inputs {
            rig.apply(i);
            let p = rig.covariance();
            prop_assert!(is_symmetric(&p));
            prop_assert!(min_eigenvalue7(&p) >= -1e-9 * p.trace().max(1e-12), "{:?}", SymmetricEigen::new(p).eigenvalues);
            prop_assert!(p.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn non_finite_input_is_refused_without_touching_the_state(
        kind in kinds(),
        inputs in proptest::collection::vec(input(), 0..100),
        bad in prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
        which in 0usize..7,
    ) {
        let mut rig = Rig::new(kind);
        for i in &inputs {
            rig.apply(i);
        }
        let before = rig.snapshot();
        rig.stamp_ns += 1_000_000;
        let good = ORIGIN;
        let value = match which {
            0 => Measurement::Wheels(WheelSample::Angles { left_rad: bad, right_rad: rig.right_rad }),
            1 => Measurement::Wheels(WheelSample::Rates { left_radps: 1.0, right_radps: bad }),
            2 => Measurement::Gyro { yaw_rate_radps: bad },
            3 => Measurement::GnssFix(GnssFix { position: Geodetic { lat_deg: bad, ..good }, sigma_east_m: 0.1, sigma_north_m: 0.1 }),
            // A NaN altitude is legal ("no altitude") and taken; an infinite one is not.
            4 => Measurement::GnssFix(GnssFix { position: Geodetic { lon_deg: bad, ..good }, sigma_east_m: 0.1, sigma_north_m: 0.1 }),
            5 => Measurement::GnssVelocity(GnssVelocity { east_mps: bad, north_mps: 0.0, sigma_mps: 0.1 }),
            _ => Measurement::GnssVelocity(GnssVelocity { east_mps: 1.0, north_mps: bad, sigma_mps: 0.1 }),
        };
        prop_assert!(rig.push(value).is_err());
        prop_assert_eq!(before, rig.snapshot());
    }

    #[test]
    fn a_zero_time_step_changes_nothing(kind in kinds(), inputs in proptest::collection::vec(input(), 0..100), ticks in 0u8..5) {
        let mut rig = Rig::new(kind);
        for i in &inputs {
            rig.apply(i);
        }
        let before = rig.snapshot();
        rig.push_wheels(0, ticks, ticks);
        prop_assert_eq!(before, rig.snapshot());
    }
}
