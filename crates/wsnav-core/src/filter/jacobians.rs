//! Every transition Jacobian and every measurement Jacobian, for every model, against central
//! differences of the model's own prediction, at random states and inputs (lever arms off the
//! axle, extrapolation times, gyro on and off), in `f64` and in `f32` (with steps and
//! tolerances for its precision).

use nalgebra::SVector;

use super::linear::Lin;
use super::model::{self, GyroTurn, Model, RADII, WheelTurn};
use super::observation::{
    GnssCourse, GnssPosition, GnssSpeed, GnssTurn, Motion, Observation, WheelGyroYaw, WheelHeadingOffset,
};
use super::transition;
use super::{Fused, Gyro, GyroEquivalent, Wheelspeed, WheelspeedEquivalent};
use crate::real::Real;
use crate::rng::Rng;

const TRIALS: usize = 200;

/// The relative step of the central differences and their relative agreement: `1e-5` and
/// `1e-4` in `f64`; in `f32` (epsilon `1.2e-7`) a step near `eps^(1/3)` balances truncation
/// against rounding, and agreement to 1 % is what it allows.
fn step_and_agreement<S: Real>() -> (f64, f64) {
    if S::default_epsilon() < S::of(1e-10) { (1e-5, 1e-4) } else { (4e-3, 1e-2) }
}

/// Relative agreement, plus what rounding the value itself allows a difference over `step`.
fn tolerance<S: Real>(numeric: S, analytic: S, value: S, step: S) -> S {
    let agreement = S::of(step_and_agreement::<S>().1);
    agreement * numeric.abs().max(analytic.abs())
        + S::of(4.0) * S::default_epsilon() * (S::one() + value.abs()) / step
}

/// `x` moved by a relative step up and down in state `i`, and the step as represented.
fn moved<const N: usize, S: Real>(x: &SVector<S, N>, i: usize) -> (SVector<S, N>, SVector<S, N>, S) {
    let step = S::of(step_and_agreement::<S>().0) * x[i].abs().max(S::of(0.1));
    let (mut up, mut down) = (*x, *x);
    up[i] += step;
    down[i] -= step;
    let step = (up[i] - down[i]) * S::of(0.5);
    (up, down, step)
}

/// Compare `h`'s gradients with central differences of its values, relative tolerance.
fn check<const N: usize, const K: usize, S: Real>(
    (model, what): (&str, &str),
    x: &SVector<S, N>,
    h: impl Fn(&SVector<S, N>) -> [Lin<N, S>; K],
) {
    let at = h(x);
    for i in 0..N {
        let (up, down, step) = moved(x, i);
        let (hu, hd) = (h(&up), h(&down));
        for k in 0..K {
            let numeric = (hu[k].value - hd[k].value) / (S::of(2.0) * step);
            let analytic = at[k].grad[i];
            assert!(
                (numeric - analytic).abs() <= tolerance(numeric, analytic, at[k].value, step),
                "{model} {what}: d h{k} / d x{i} = {analytic}, central difference {numeric} (x = {x:?})"
            );
        }
    }
}

/// A uniform draw in `[lo, hi)`, in `S`.
fn uniform<S: Real>(rng: &mut Rng, lo: f64, hi: f64) -> S {
    S::of(rng.uniform_in(lo, hi))
}

fn random_state<M: Model, const N: usize, S: Real>(rng: &mut Rng) -> SVector<S, N> {
    let mut x = SVector::<S, N>::zeros();
    x[0] = uniform(rng, -50.0, 50.0);
    x[1] = uniform(rng, -50.0, 50.0);
    x[2] = uniform(rng, -3.1, 3.1);
    for i in RADII..M::HEADING {
        x[i] = uniform(rng, 0.28, 0.34);
    }
    if let Some(i) = model::track_index::<M>() {
        x[i] = uniform(rng, 1.4, 1.7);
    }
    if N > M::HEADING {
        x[M::HEADING] = uniform(rng, 0.95, 1.05);
        x[M::HEADING + 1] = uniform(rng, -0.02, 0.02);
    }
    if let Some(i) = M::WHEEL_OFFSET {
        x[i] = uniform(rng, -0.05, 0.05);
    }
    x
}

fn random_motion<S: Real>(rng: &mut Rng, gyro: bool) -> Motion<S> {
    let base = rng.uniform_in(-5.0, 60.0);
    Motion {
        wheel_radps: WheelTurn {
            left_rad: S::of(base + rng.uniform_in(-3.0, 3.0)),
            right_rad: S::of(base + rng.uniform_in(-3.0, 3.0)),
        },
        gyro_radps: gyro.then(|| GyroTurn { angle_rad: uniform(rng, -1.0, 1.0), bias_s: S::one() }),
        track_m: uniform(rng, 1.4, 1.7),
        turn_radps: None,
    }
}

fn lever_arm<S: Real>(rng: &mut Rng) -> [S; 2] {
    [uniform(rng, -2.0, 2.0), uniform(rng, -1.0, 1.0)]
}

fn all_jacobians<M: Model, const N: usize, S: Real>(seed: u64) {
    let mut rng = Rng::new(seed);
    for trial in 0..TRIALS {
        let x = random_state::<M, N, S>(&mut rng);
        let gyro = trial % 2 == 0;
        let motion = random_motion::<S>(&mut rng, gyro);
        let lever_arm_m = lever_arm::<S>(&mut rng);
        let tau_s = uniform(&mut rng, -0.5, 0.5);
        let name = M::NAME;

        // Transition: one wheel step (eq. 19 / 41), both heading sources.
        let t = uniform::<S>(&mut rng, 1e-3, 0.05);
        let turn = WheelTurn {
            left_rad: motion.wheel_radps.left_rad * t,
            right_rad: motion.wheel_radps.right_rad * t,
        };
        let g = GyroTurn { angle_rad: uniform(&mut rng, -0.05, 0.05), bias_s: t };
        let gyro_turn = gyro.then_some(g);
        let track = motion.track_m;
        // The fused layout's offset row: the wheels' turn beyond the gyro's (its own partials,
        // `turned = None`: the filter takes the track's at the gyro's turn, tested below).
        let increment = |x: &SVector<S, N>, d_yaw: &Lin<N, S>, gyro_heading: bool| {
            M::WHEEL_OFFSET
                .filter(|_| gyro_heading)
                .map(|i| (i, model::wheel_yaw::<M, N, _>(x, &turn, track, None) - *d_yaw))
        };
        let next = |x: &SVector<S, N>| {
            let ds = model::travel::<M, N, _>(x, &turn);
            let (d_yaw, gyro_heading) = model::yaw::<M, N, _>(x, &turn, gyro_turn.as_ref(), track, None);
            let offset = increment(x, &d_yaw, gyro_heading);
            let (next, f) = transition::step(x, &ds, &d_yaw, offset.as_ref().map(|(i, d)| (*i, d)), true);
            (next, f, offset)
        };
        let (_, f_at, offset_at) = next(&x);
        // F's top rows, and the offset's (the identity plus the increment's gradient).
        let offset_row = offset_at.map(|(i, d)| {
            let mut row = d.grad;
            row[i] += S::one();
            (i, row)
        });
        let top = (0..3).map(|row| (row, f_at.row(row).transpose()));
        for (row, analytic_row) in top.chain(offset_row) {
            for j in 0..N {
                let (up, down, step) = moved(&x, j);
                let numeric = (next(&up).0[row] - next(&down).0[row]) / (S::of(2.0) * step);
                let analytic = analytic_row[j];
                let tol = tolerance(numeric, analytic, next(&x).0[row], step);
                assert!((numeric - analytic).abs() <= tol, "{name} F[{row},{j}] = {analytic} vs {numeric}");
            }
        }

        let position = GnssPosition {
            antenna_enu_m: nalgebra::Vector2::zeros(),
            variance_m2: nalgebra::Vector2::new(S::one(), S::one()),
            tau_s,
            motion,
            lever_arm_m,
            model: M::default(),
        };
        check((name, "GNSS position"), &x, |x| position.predict(x));
        let course = GnssCourse {
            course_rad: S::zero(),
            variance_rad2: S::one(),
            tau_s,
            motion,
            lever_arm_m,
            model: M::default(),
        };
        check((name, "GNSS course"), &x, |x| course.predict(x));
        let turn_rate = GnssTurn { rate_radps: S::zero(), variance: S::one(), motion, model: M::default() };
        check((name, "GNSS course rate"), &x, |x| turn_rate.predict(x));
        let window_s = uniform::<S>(&mut rng, 0.5, 2.0);
        let wheels =
            WheelTurn { left_rad: turn.left_rad / t * window_s, right_rad: turn.right_rad / t * window_s };
        let speed = GnssSpeed {
            speed_mps: S::zero(),
            variance_m2ps2: S::one(),
            wheels,
            window_s,
            yaw_rate_radps: uniform(&mut rng, -1.0, 1.0),
            excess_mps: uniform(&mut rng, 0.0, 0.1),
            lever_arm_m,
            model: M::default(),
        };
        check((name, "GNSS speed"), &x, |x| speed.predict(x));
        let yaw_window = WheelGyroYaw {
            wheels,
            gyro: GyroTurn { angle_rad: uniform(&mut rng, -1.0, 1.0), bias_s: window_s },
            gyro_offset_rad: uniform(&mut rng, -0.01, 0.01),
            track_m: track,
            variance_rad2: S::one(),
            model: M::default(),
        };
        check((name, "wheel-gyro yaw"), &x, |x| yaw_window.predict(x));
        if let Some(index) = M::WHEEL_OFFSET {
            let offset = WheelHeadingOffset { index, variance_rad2: S::of(1e-5), model: M::default() };
            check((name, "wheel-heading offset"), &x, |x| offset.predict(x));
        }
    }
}

fn every_jacobian_of_every_model<S: Real>() {
    all_jacobians::<Wheelspeed, 6, S>(1);
    all_jacobians::<WheelspeedEquivalent, 4, S>(2);
    all_jacobians::<Gyro, 7, S>(3);
    all_jacobians::<GyroEquivalent, 6, S>(4);
    all_jacobians::<Fused, 9, S>(5);
}

fn the_track_partial_is_taken_at_the_turn_given<S: Real>() {
    // On a straight (the car did not turn) the wheels' difference still turns while their radii
    // are wrong; the track's partial is taken at the turn measured apart from them (0 here), and
    // the value and every other partial are the wheels' own.
    let x = SVector::<S, 6>::from_column_slice(&[0.0, 0.0, 0.2, 0.312, 0.309, 1.55].map(S::of));
    let turn = WheelTurn { left_rad: S::of(3.0), right_rad: S::of(3.0) };
    let track_m = S::of(1.6);
    let own = model::wheel_yaw::<Wheelspeed, 6, S>(&x, &turn, track_m, None);
    let at_zero = model::wheel_yaw::<Wheelspeed, 6, S>(&x, &turn, track_m, Some(S::zero()));
    assert!(own.grad[5].abs() > S::of(1e-3), "{:?}", own.grad);
    assert!(at_zero.grad[5] == S::zero(), "{}", at_zero.grad[5]);
    assert!(at_zero.value == own.value);
    assert_eq!(at_zero.grad.rows(0, 5), own.grad.rows(0, 5));
    let turned = model::wheel_yaw::<Wheelspeed, 6, S>(&x, &turn, track_m, Some(S::of(0.1)));
    assert!((turned.grad[5] + S::of(0.1) / S::of(1.55)).abs() <= S::default_epsilon());
    // A part without a learnt track ignores it.
    let y = SVector::<S, 7>::from_column_slice(&[0.0, 0.0, 0.2, 0.312, 0.309, 1.0, 0.0].map(S::of));
    let gyro = model::wheel_yaw::<Gyro, 7, S>(&y, &turn, track_m, Some(S::of(0.1)));
    assert_eq!(gyro, model::wheel_yaw::<Gyro, 7, S>(&y, &turn, track_m, None));
}

fn the_lever_arm_course_term_moves_with_the_radii_and_the_gyro<S: Real>() {
    // The partials that were once missing: course against the radii (wheel heading) and against
    // the gyro states (gyro heading), with the antenna ahead of the axle.
    let motion = Motion {
        wheel_radps: WheelTurn { left_rad: S::of(30.0), right_rad: S::of(33.0) },
        gyro_radps: None,
        track_m: S::of(1.6),
        turn_radps: None,
    };
    let course = GnssCourse {
        course_rad: S::zero(),
        variance_rad2: S::one(),
        tau_s: S::zero(),
        motion,
        lever_arm_m: [S::of(1.5), S::zero()],
        model: Wheelspeed,
    };
    let x = SVector::<S, 6>::from_column_slice(&[0.0, 0.0, 0.1, 0.31, 0.31, 1.6].map(S::of));
    let [h] = course.predict(&x);
    assert!(h.grad[3] > S::of(0.1) && h.grad[4] < S::of(-0.1), "{:?}", h.grad);
    let motion = Motion { gyro_radps: Some(GyroTurn { angle_rad: S::of(0.5), bias_s: S::one() }), ..motion };
    let course = GnssCourse {
        course_rad: S::zero(),
        variance_rad2: S::one(),
        tau_s: S::zero(),
        motion,
        lever_arm_m: [S::of(1.5), S::zero()],
        model: Gyro,
    };
    let x = SVector::<S, 7>::from_column_slice(&[0.0, 0.0, 0.1, 0.31, 0.31, 1.0, 0.0].map(S::of));
    let [h] = course.predict(&x);
    assert!(h.grad[5] > S::of(0.01) && h.grad[6] < S::of(-0.01) && h.grad[3] != S::zero(), "{:?}", h.grad);
}

/// Each test in `f64` and in `f32`.
macro_rules! in_both_scalars {
    ($($name:ident => $f64_test:ident, $f32_test:ident;)*) => {$(
        #[test]
        fn $f64_test() {
            $name::<f64>();
        }
        #[test]
        fn $f32_test() {
            $name::<f32>();
        }
    )*};
}
in_both_scalars! {
    every_jacobian_of_every_model => every_jacobian_of_every_model_matches_central_differences_in_f64,
        every_jacobian_of_every_model_matches_central_differences_in_f32;
    the_track_partial_is_taken_at_the_turn_given => the_track_partial_is_taken_at_the_turn_given_in_f64,
        the_track_partial_is_taken_at_the_turn_given_in_f32;
    the_lever_arm_course_term_moves_with_the_radii_and_the_gyro =>
        the_lever_arm_course_term_moves_with_the_radii_and_the_gyro_in_f64,
        the_lever_arm_course_term_moves_with_the_radii_and_the_gyro_in_f32;
}
