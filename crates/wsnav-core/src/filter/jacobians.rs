//! Every transition Jacobian and every measurement Jacobian, for every model, against central
//! differences of the model's own prediction, at random states and inputs (lever arms off the
//! axle, extrapolation times, gyro on and off).

use nalgebra::SVector;

use super::linear::Lin;
use super::model::{self, GyroTurn, Model, RADII, WheelTurn};
use super::observation::{GnssCourse, GnssPosition, GnssSpeed, Motion, Observation, WheelGyroYaw};
use super::transition;
use super::{Gyro, GyroEquivalent, Wheelspeed, WheelspeedEquivalent};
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
    if N > M::HEADING {
        x[M::HEADING] = rng.uniform_in(0.95, 1.05);
        x[M::HEADING + 1] = rng.uniform_in(-0.02, 0.02);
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
        let next = |x: &SVector<f64, N>| {
            let ds = model::travel::<M, N>(x, &turn);
            let (d_yaw, _) = model::yaw::<M, N>(x, &turn, gyro_turn.as_ref(), track);
            transition::step(x, &ds, &d_yaw, true)
        };
        let (_, f_at) = next(&x);
        for row in 0..3 {
            for j in 0..N {
                let step = 1e-5 * x[j].abs().max(0.1);
                let (mut up, mut down) = (x, x);
                up[j] += step;
                down[j] -= step;
                let numeric = (next(&up).0[row] - next(&down).0[row]) / (2.0 * step);
                let analytic = f_at[(row, j)];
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
    }
}

#[test]
fn every_jacobian_of_every_model_matches_central_differences() {
    all_jacobians::<Wheelspeed, 5>(1);
    all_jacobians::<WheelspeedEquivalent, 4>(2);
    all_jacobians::<Gyro, 7>(3);
    all_jacobians::<GyroEquivalent, 6>(4);
}

#[test]
fn the_lever_arm_course_term_moves_with_the_radii_and_the_gyro() {
    // The partials that were once missing: course against the radii (wheel heading) and against
    // the gyro states (gyro heading), with the antenna ahead of the axle.
    let motion =
        Motion { wheel_radps: WheelTurn { left_rad: 30.0, right_rad: 33.0 }, gyro_radps: None, track_m: 1.6 };
    let course = GnssCourse {
        course_rad: 0.0,
        variance_rad2: 1.0,
        tau_s: 0.0,
        motion,
        lever_arm_m: [1.5, 0.0],
        model: Wheelspeed,
    };
    let x = SVector::<f64, 5>::new(0.0, 0.0, 0.1, 0.31, 0.31);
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
