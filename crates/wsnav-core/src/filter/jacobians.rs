//! Every transition Jacobian and every measurement Jacobian, for every model, against central
//! differences of the model's own prediction, at random states and inputs (lever arms off the
//! axle, extrapolation times, gyro on and off).

use nalgebra::SVector;

use super::linear::Lin;
use super::model::{self, GyroTurn, Model, RADII, WheelTurn};
use super::observation::{
    GnssCourse, GnssPosition, GnssSpeed, Motion, Observation, WheelGyroYaw, WheelHeadingOffset,
};
use super::transition;
use super::{Fused, Gyro, GyroEquivalent, Wheelspeed, WheelspeedEquivalent};
use crate::rng::Rng;

const TRIALS: usize = 200;

/// Relative agreement, plus what rounding the value itself allows a difference over `step`.
fn tolerance(numeric: f64, analytic: f64, value: f64, step: f64) -> f64 {
    1e-4 * numeric.abs().max(analytic.abs()) + 4.0 * f64::EPSILON * (1.0 + value.abs()) / step
}

/// Compare `h`'s gradients with central differences of its values, relative tolerance.
fn check<const N: usize, const K: usize>(
    (model, what): (&str, &str),
    x: &SVector<f64, N>,
    h: impl Fn(&SVector<f64, N>) -> [Lin<N>; K],
) {
    let at = h(x);
    for i in 0..N {
        let step = 1e-5 * x[i].abs().max(0.1);
        let (mut up, mut down) = (*x, *x);
        up[i] += step;
        down[i] -= step;
        let (hu, hd) = (h(&up), h(&down));
        for k in 0..K {
            let numeric = (hu[k].value - hd[k].value) / (2.0 * step);
            let analytic = at[k].grad[i];
            assert!(
                (numeric - analytic).abs() <= tolerance(numeric, analytic, at[k].value, step),
                "{model} {what}: d h{k} / d x{i} = {analytic}, central difference {numeric} (x = {x:?})"
            );
        }
    }
}

fn random_state<M: Model, const N: usize>(rng: &mut Rng) -> SVector<f64, N> {
    let mut x = SVector::<f64, N>::zeros();
    x[0] = rng.uniform_in(-50.0, 50.0);
    x[1] = rng.uniform_in(-50.0, 50.0);
    x[2] = rng.uniform_in(-3.1, 3.1);
    for i in RADII..M::HEADING {
        x[i] = rng.uniform_in(0.28, 0.34);
    }
    if let Some(i) = model::track_index::<M>() {
        x[i] = rng.uniform_in(1.4, 1.7);
    }
    if N > M::HEADING {
        x[M::HEADING] = rng.uniform_in(0.95, 1.05);
        x[M::HEADING + 1] = rng.uniform_in(-0.02, 0.02);
    }
    if let Some(i) = M::WHEEL_OFFSET {
        x[i] = rng.uniform_in(-0.05, 0.05);
    }
    x
}

fn random_motion(rng: &mut Rng, gyro: bool) -> Motion {
    let base = rng.uniform_in(-5.0, 60.0);
    Motion {
        wheel_radps: WheelTurn {
            left_rad: base + rng.uniform_in(-3.0, 3.0),
            right_rad: base + rng.uniform_in(-3.0, 3.0),
        },
        gyro_radps: gyro.then(|| GyroTurn { angle_rad: rng.uniform_in(-1.0, 1.0), bias_s: 1.0 }),
        track_m: rng.uniform_in(1.4, 1.7),
        turn_radps: None,
    }
}

fn lever_arm(rng: &mut Rng) -> [f64; 2] {
    [rng.uniform_in(-2.0, 2.0), rng.uniform_in(-1.0, 1.0)]
}

fn all_jacobians<M: Model, const N: usize>(seed: u64) {
    let mut rng = Rng::new(seed);
    for trial in 0..TRIALS {
        let x = random_state::<M, N>(&mut rng);
        let gyro = trial % 2 == 0;
        let motion = random_motion(&mut rng, gyro);
        let lever_arm_m = lever_arm(&mut rng);
        let tau_s = rng.uniform_in(-0.5, 0.5);
        let name = M::NAME;

        // Transition: one wheel step (eq. 19 / 41), both heading sources.
        let t = rng.uniform_in(1e-3, 0.05);
        let turn = WheelTurn {
            left_rad: motion.wheel_radps.left_rad * t,
            right_rad: motion.wheel_radps.right_rad * t,
        };
        let g = GyroTurn { angle_rad: rng.uniform_in(-0.05, 0.05), bias_s: t };
        let gyro_turn = gyro.then_some(g);
        let track = motion.track_m;
        // The fused layout's offset row: the wheels' turn beyond the gyro's (its own partials,
        // `turned = None`: the filter takes the track's at the gyro's turn, tested below).
        let increment = |x: &SVector<f64, N>, d_yaw: &Lin<N>, gyro_heading: bool| {
            M::WHEEL_OFFSET
                .filter(|_| gyro_heading)
                .map(|i| (i, model::wheel_yaw::<M, N>(x, &turn, track, None) - *d_yaw))
        };
        let next = |x: &SVector<f64, N>| {
            let ds = model::travel::<M, N>(x, &turn);
            let (d_yaw, gyro_heading) = model::yaw::<M, N>(x, &turn, gyro_turn.as_ref(), track, None);
            let offset = increment(x, &d_yaw, gyro_heading);
            let (next, f) = transition::step(x, &ds, &d_yaw, offset.as_ref().map(|(i, d)| (*i, d)), true);
            (next, f, offset)
        };
        let (_, f_at, offset_at) = next(&x);
        // F's top rows, and the offset's (the identity plus the increment's gradient).
        let offset_row = offset_at.map(|(i, d)| {
            let mut row = d.grad;
            row[i] += 1.0;
            (i, row)
        });
        let top = (0..3).map(|row| (row, f_at.row(row).transpose()));
        for (row, analytic_row) in top.chain(offset_row) {
            for j in 0..N {
                let step = 1e-5 * x[j].abs().max(0.1);
                let (mut up, mut down) = (x, x);
                up[j] += step;
                down[j] -= step;
                let numeric = (next(&up).0[row] - next(&down).0[row]) / (2.0 * step);
                let analytic = analytic_row[j];
                let tol = tolerance(numeric, analytic, next(&x).0[row], step);
                assert!((numeric - analytic).abs() <= tol, "{name} F[{row},{j}] = {analytic} vs {numeric}");
            }
        }

        let position = GnssPosition {
            antenna_enu_m: nalgebra::Vector2::zeros(),
            variance_m2: nalgebra::Vector2::new(1.0, 1.0),
            tau_s,
            motion,
            lever_arm_m,
            model: M::default(),
        };
        check((name, "GNSS position"), &x, |x| position.predict(x));
        let course = GnssCourse {
            course_rad: 0.0,
            variance_rad2: 1.0,
            tau_s,
            motion,
            lever_arm_m,
            model: M::default(),
        };
        check((name, "GNSS course"), &x, |x| course.predict(x));
        let window_s = rng.uniform_in(0.5, 2.0);
        let wheels =
            WheelTurn { left_rad: turn.left_rad / t * window_s, right_rad: turn.right_rad / t * window_s };
        let speed = GnssSpeed {
            speed_mps: 0.0,
            variance_m2ps2: 1.0,
            wheels,
            window_s,
            yaw_rate_radps: rng.uniform_in(-1.0, 1.0),
            excess_mps: rng.uniform_in(0.0, 0.1),
            lever_arm_m,
            model: M::default(),
        };
        check((name, "GNSS speed"), &x, |x| speed.predict(x));
        let yaw_window = WheelGyroYaw {
            wheels,
            gyro: GyroTurn { angle_rad: rng.uniform_in(-1.0, 1.0), bias_s: window_s },
            gyro_offset_rad: rng.uniform_in(-0.01, 0.01),
            track_m: track,
            variance_rad2: 1.0,
            model: M::default(),
        };
        check((name, "wheel-gyro yaw"), &x, |x| yaw_window.predict(x));
        if let Some(index) = M::WHEEL_OFFSET {
            let offset = WheelHeadingOffset { index, variance_rad2: 1e-5, model: M::default() };
            check((name, "wheel-heading offset"), &x, |x| offset.predict(x));
        }
    }
}

#[test]
fn every_jacobian_of_every_model_matches_central_differences() {
    all_jacobians::<Wheelspeed, 6>(1);
    all_jacobians::<WheelspeedEquivalent, 4>(2);
    all_jacobians::<Gyro, 7>(3);
    all_jacobians::<GyroEquivalent, 6>(4);
    all_jacobians::<Fused, 9>(5);
}

#[test]
fn the_track_partial_is_taken_at_the_turn_given() {
    // On a straight (the car did not turn) the wheels' difference still turns while their radii
    // are wrong; the track's partial is taken at the turn measured apart from them (0 here), and
    // the value and every other partial are the wheels' own.
    let x = SVector::<f64, 6>::from_column_slice(&[0.0, 0.0, 0.2, 0.312, 0.309, 1.55]);
    let turn = WheelTurn { left_rad: 3.0, right_rad: 3.0 };
    let own = model::wheel_yaw::<Wheelspeed, 6>(&x, &turn, 1.6, None);
    let at_zero = model::wheel_yaw::<Wheelspeed, 6>(&x, &turn, 1.6, Some(0.0));
    assert!(own.grad[5].abs() > 1e-3, "{:?}", own.grad);
    assert!(at_zero.grad[5].abs() < f64::MIN_POSITIVE, "{}", at_zero.grad[5]);
    assert_eq!(at_zero.value.to_bits(), own.value.to_bits());
    assert_eq!(at_zero.grad.rows(0, 5), own.grad.rows(0, 5));
    let turned = model::wheel_yaw::<Wheelspeed, 6>(&x, &turn, 1.6, Some(0.1));
    assert!((turned.grad[5] + 0.1 / 1.55).abs() < 1e-15);
    // A part without a learnt track ignores it.
    let y = SVector::<f64, 7>::from_column_slice(&[0.0, 0.0, 0.2, 0.312, 0.309, 1.0, 0.0]);
    let gyro = model::wheel_yaw::<Gyro, 7>(&y, &turn, 1.6, Some(0.1));
    assert_eq!(gyro, model::wheel_yaw::<Gyro, 7>(&y, &turn, 1.6, None));
}

#[test]
fn the_lever_arm_course_term_moves_with_the_radii_and_the_gyro() {
    // The partials that were once missing: course against the radii (wheel heading) and against
    // the gyro states (gyro heading), with the antenna ahead of the axle.
    let motion = Motion {
        wheel_radps: WheelTurn { left_rad: 30.0, right_rad: 33.0 },
        gyro_radps: None,
        track_m: 1.6,
        turn_radps: None,
    };
    let course = GnssCourse {
        course_rad: 0.0,
        variance_rad2: 1.0,
        tau_s: 0.0,
        motion,
        lever_arm_m: [1.5, 0.0],
        model: Wheelspeed,
    };
    let x = SVector::<f64, 6>::from_column_slice(&[0.0, 0.0, 0.1, 0.31, 0.31, 1.6]);
    let [h] = course.predict(&x);
    assert!(h.grad[3] > 0.1 && h.grad[4] < -0.1, "{:?}", h.grad);
    let motion = Motion { gyro_radps: Some(GyroTurn { angle_rad: 0.5, bias_s: 1.0 }), ..motion };
    let course = GnssCourse {
        course_rad: 0.0,
        variance_rad2: 1.0,
        tau_s: 0.0,
        motion,
        lever_arm_m: [1.5, 0.0],
        model: Gyro,
    };
    let x = SVector::<f64, 7>::from_column_slice(&[0.0, 0.0, 0.1, 0.31, 0.31, 1.0, 0.0]);
    let [h] = course.predict(&x);
    assert!(h.grad[5] > 0.01 && h.grad[6] < -0.01 && h.grad[3] != 0.0, "{:?}", h.grad);
}
