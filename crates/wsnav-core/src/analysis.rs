//! The paper's side analyses as small functions: quantisation versus white noise (section 3,
//! Fig. 5, eq. 15-18), differential radius sensitivity (eq. 37), the equivalent radius (eq. 46-47)
//! and the antenna placed over the CG (eq. 5-6).

use core::f64::consts::TAU;

use libm::{floor, sin, sqrt};

use crate::rng::Rng;

/// Inputs of the quantisation study (paper Fig. 3-5).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct QuantisationStudy {
    /// Mean wheel rate (rad/s). Paper: 24.
    pub mean_radps: f64,
    /// Amplitude of the sinusoid on top (rad/s). Paper: 12.
    pub amplitude_radps: f64,
    /// Frequency of the sinusoid (Hz).
    pub frequency_hz: f64,
    /// Sample rate (Hz). Paper Fig. 5: 50.
    pub rate_hz: f64,
    /// Encoder ticks per revolution. Paper: 100.
    pub ticks_per_rev: u32,
    /// Length of the run (s).
    pub duration_s: f64,
    /// Seed of the white-noise comparison sequence.
    pub seed: u64,
}

impl Default for QuantisationStudy {
    fn default() -> Self {
        Self {
            mean_radps: 24.0,
            amplitude_radps: 12.0,
            frequency_hz: 0.2,
            rate_hz: 50.0,
            ticks_per_rev: 100,
            duration_s: 60.0,
            seed: 1,
        }
    }
}

/// Results of [`quantisation_study`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct QuantisationResult {
    /// One encoder tick (rad).
    pub tick_rad: f64,
    /// Variance of the per-sample Euler-rate error epsilon_k (eq. 10), (rad/s)^2.
    pub rate_error_variance: f64,
    /// Largest |integral of the quantised Euler rate - true angle| over the run (rad); eq. 18
    /// bounds it by one tick.
    pub max_integrated_error_rad: f64,
    /// |integral| of one white sequence of the same variance at the end of the run (rad).
    pub white_integrated_error_end_rad: f64,
    /// The random-walk 1-sigma at the end of the run, `sqrt(t R dt)` (eq. 15 with P0 = 0), (rad).
    pub white_sigma_end_rad: f64,
}

/// Paper section 3: integrate the quantised Euler rate of a smooth wheel signal and compare with
/// a white sequence of the same variance.
pub fn quantisation_study(study: &QuantisationStudy) -> QuantisationResult {
    let tick = TAU / f64::from(study.ticks_per_rev.max(1));
    let dt = 1.0 / study.rate_hz;
    let steps = (study.duration_s * study.rate_hz) as u64;
    let w = TAU * study.frequency_hz;
    // True angle: integral of mean + amplitude sin(w t); random encoder phase of half a tick.
    let angle = |t: f64| study.mean_radps * t + study.amplitude_radps * (1.0 - libm::cos(w * t)) / w;
    let phase = 0.37 * tick;
    let quantised = |t: f64| floor((angle(t) + phase) / tick) * tick - phase;
    let (mut sum, mut sum2) = (0.0, 0.0);
    let mut max_integrated = 0.0_f64;
    let mut integral = quantised(0.0);
    for k in 1..=steps {
        let (t0, t1) = ((k - 1) as f64 * dt, k as f64 * dt);
        let euler = (quantised(t1) - quantised(t0)) / dt; // eq. 8 with quantised angles
        let truth = study.mean_radps + study.amplitude_radps * sin(w * t1);
        let eps = euler - truth; // eq. 10 (against the sampled rate)
        sum += eps;
        sum2 += eps * eps;
        integral += euler * dt; // eq. 17
        max_integrated = max_integrated.max((integral - angle(t1)).abs());
    }
    let n = steps.max(1) as f64;
    let variance = sum2 / n - (sum / n) * (sum / n);
    let mut rng = Rng::new(study.seed);
    let mut white = 0.0;
    for _ in 0..steps {
        white += sqrt(variance) * rng.normal() * dt; // eq. 11-12
    }
    QuantisationResult {
        tick_rad: tick,
        rate_error_variance: variance,
        max_integrated_error_rad: max_integrated,
        white_integrated_error_end_rad: white.abs(),
        white_sigma_end_rad: sqrt(study.duration_s * variance * dt), // eq. 15
    }
}

/// Paper Fig. 11's bound: the 1-sigma heading error (rad) after `t_s` if each rear wheel's
/// Euler-rate quantisation error were white with variance `rate_error_variance` ((rad/s)^2, see
/// [`QuantisationResult::rate_error_variance`]) at `sample_dt_s`: the yaw-rate error
/// `R (e_r - e_l) / tw` has variance `2 R^2 var / tw^2`, integrated as a random walk (eq. 15).
pub fn white_noise_heading_sigma_rad(
    rate_error_variance: f64,
    sample_dt_s: f64,
    radius_m: f64,
    track_m: f64,
    t_s: f64,
) -> f64 {
    let yaw_rate_variance = 2.0 * radius_m * radius_m * rate_error_variance / (track_m * track_m);
    sqrt(t_s * yaw_rate_variance * sample_dt_s)
}

/// The heading a gyro's white noise alone leaves after `duration_s` of dead reckoning: its angle
/// random walk, `noise sqrt(duration / rate)` (rad, 1-sigma), for a gyro whose samples at
/// `rate_hz` each carry white noise of `noise_radps`. The floor under the gyro filter's heading
/// error in an outage (its bias and scale errors add to it).
pub fn angle_random_walk_rad(noise_radps: f64, rate_hz: f64, duration_s: f64) -> f64 {
    noise_radps * sqrt(duration_s / rate_hz)
}

/// Eq. 37: heading error (rad) integrated over `duration_s` from a differential radius error
/// `delta_radius_m` (R_r - R_l error) at `speed_mps` on wheels of `radius_m`.
pub fn differential_radius_heading_error_rad(
    delta_radius_m: f64,
    speed_mps: f64,
    radius_m: f64,
    track_m: f64,
    duration_s: f64,
) -> f64 {
    let wheel_rate = speed_mps / radius_m; // Omega_ws
    wheel_rate * delta_radius_m / track_m * duration_s
}

/// Eq. 46: the single radius that turns the mean rear wheel rate into the rear-axle speed,
/// `R_eq = 2 V / (Omega_r + Omega_l)`, with `Omega_r,l = (V +- r tw / 2) / R_r,l` (eq. 1-2).
pub fn equivalent_radius_m(
    radius_right_m: f64,
    radius_left_m: f64,
    speed_mps: f64,
    yaw_rate_radps: f64,
    track_m: f64,
) -> f64 {
    let omega_r = (speed_mps + 0.5 * yaw_rate_radps * track_m) / radius_right_m;
    let omega_l = (speed_mps - 0.5 * yaw_rate_radps * track_m) / radius_left_m;
    2.0 * speed_mps / (omega_r + omega_l)
}

/// Eq. 47 derived afresh from eq. 46:
/// `R_eq = 2 (1/R_r + 1/R_l + (r tw / 2V)(1/R_r - 1/R_l))^-1`.
/// The printed form lacks the `1 / 2V` on the yaw-rate terms (and is then not dimensionless).
pub fn equivalent_radius_closed_form_m(
    radius_right_m: f64,
    radius_left_m: f64,
    speed_mps: f64,
    yaw_rate_radps: f64,
    track_m: f64,
) -> f64 {
    let k = yaw_rate_radps * track_m / (2.0 * speed_mps);
    2.0 / (1.0 / radius_right_m + 1.0 / radius_left_m + k * (1.0 / radius_right_m - 1.0 / radius_left_m))
}

/// Distance error (m) over `duration_s` at `speed_mps` and a steady `yaw_rate_radps` when the
/// equivalent radius was calibrated driving straight (section 5's 5 mm and 5 cm examples).
pub fn equivalent_radius_distance_error_m(
    radius_right_m: f64,
    radius_left_m: f64,
    speed_mps: f64,
    yaw_rate_radps: f64,
    track_m: f64,
    duration_s: f64,
) -> f64 {
    let straight = equivalent_radius_m(radius_right_m, radius_left_m, speed_mps, 0.0, track_m);
    let turning = equivalent_radius_m(radius_right_m, radius_left_m, speed_mps, yaw_rate_radps, track_m);
    speed_mps * duration_s * (turning - straight).abs() / turning
}

/// Eq. 5: the speed a GNSS antenna `lever_x_m` ahead of the rear axle sees, minus the rear-axle
/// speed: `|V i + r b j| - V` (m/s). A filter that ignores the lever arm scales its radii by this.
pub fn antenna_speed_bias_mps(speed_mps: f64, yaw_rate_radps: f64, lever_x_m: f64) -> f64 {
    let lateral = yaw_rate_radps * lever_x_m;
    libm::hypot(speed_mps, lateral) - speed_mps
}

/// Eq. 6: longitudinal dead-reckoning error growth (m/s) from radius errors `delta_radius_*_m`
/// at wheel rates `omega_*_radps`.
pub fn longitudinal_error_rate_mps(
    omega_right_radps: f64,
    delta_radius_right_m: f64,
    omega_left_radps: f64,
    delta_radius_left_m: f64,
) -> f64 {
    0.5 * (omega_right_radps * delta_radius_right_m + omega_left_radps * delta_radius_left_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantisation_error_is_bounded_while_white_noise_grows() {
        // Paper Fig. 5: 24 rad/s + 12 rad/s sinusoid, 100 ticks/rev, 50 Hz.
        let r = quantisation_study(&QuantisationStudy::default());
        assert!(r.max_integrated_error_rad < r.tick_rad, "{r:?}");
        // The white sequence's 1-sigma after 60 s is many ticks.
        assert!(r.white_sigma_end_rad > 3.0 * r.tick_rad, "{r:?}");
        // sqrt(t) growth: four times as long, twice the sigma.
        let long =
            quantisation_study(&QuantisationStudy { duration_s: 240.0, ..QuantisationStudy::default() });
        assert!((long.white_sigma_end_rad / r.white_sigma_end_rad - 2.0).abs() < 0.1);
        assert!(long.max_integrated_error_rad < long.tick_rad);
        // And one realisation of the white walk is of the size of its sigma, not of a tick.
        assert!(long.white_integrated_error_end_rad > long.max_integrated_error_rad);
    }

    #[test]
    fn the_white_noise_heading_bound_grows_as_the_square_root_of_time() {
        let r = quantisation_study(&QuantisationStudy { rate_hz: 1000.0, ..QuantisationStudy::default() });
        let at = |t| white_noise_heading_sigma_rad(r.rate_error_variance, 1e-3, 0.3, 1.6, t);
        assert!((at(400.0) / at(100.0) - 2.0).abs() < 1e-12);
        // The same walk as the wheel angle's, scaled by sqrt(2) R / tw.
        let wheel = (100.0 * r.rate_error_variance * 1e-3).sqrt();
        assert!((at(100.0) - wheel * 2.0_f64.sqrt() * 0.3 / 1.6).abs() < 1e-12);
    }

    #[test]
    fn one_millimetre_of_differential_radius_is_six_radians_in_five_minutes() {
        // Eq. 37 example: 1 mm, 10 m/s, 300 s (paper: "6 rad"); Omega = 10 / 0.3 rad/s.
        let e = differential_radius_heading_error_rad(0.001, 10.0, 0.3, 1.6, 300.0);
        assert!((e - 6.25).abs() < 1e-9, "{e}");
    }

    #[test]
    fn equivalent_radius_closed_form_matches_definition() {
        for &(rr, rl, v, r) in &[(0.30, 0.305, 10.0, 0.75), (0.30, 0.35, 10.0, -0.5), (0.31, 0.31, 5.0, 1.0)]
        {
            let a = equivalent_radius_m(rr, rl, v, r, 1.6);
            let b = equivalent_radius_closed_form_m(rr, rl, v, r, 1.6);
            assert!((a - b).abs() < 1e-12, "{a} {b}");
        }
        // Equal radii: no yaw-rate dependence. Zero yaw rate: the parallel combination.
        assert!((equivalent_radius_m(0.3, 0.3, 10.0, 0.8, 1.6) - 0.3).abs() < 1e-12);
        let parallel = 2.0 / (1.0 / 0.3 + 1.0 / 0.35);
        assert!((equivalent_radius_m(0.3, 0.35, 10.0, 0.0, 1.6) - parallel).abs() < 1e-12);
    }

    #[test]
    fn equivalent_radius_shift_and_distance_error_match_the_paper_where_it_is_consistent() {
        // Section 5: 5 mm apart, 10 m/s, parking-lot turning (0.75 rad/s, an ~13 m radius).
        let base = equivalent_radius_m(0.300, 0.305, 10.0, 0.0, 1.6);
        let shift = (equivalent_radius_m(0.300, 0.305, 10.0, 0.75, 1.6) - base).abs();
        assert!((shift - 0.15e-3).abs() < 0.01e-3, "shift {shift}"); // paper: 0.15 mm
        let small = equivalent_radius_distance_error_m(0.300, 0.305, 10.0, 0.75, 1.6, 300.0);
        let large = equivalent_radius_distance_error_m(0.300, 0.350, 10.0, 0.75, 1.6, 300.0);
        // Paper: 0.5 m and 15 m. Its own 0.15 mm shift over 3 km gives 1.5 m, not 0.5 m; the 5 cm
        // case (shift ~1.4 mm) gives ~14 m, matching its 15 m.
        assert!((small - 1.5).abs() < 0.1, "5 mm: {small} m");
        assert!((large - 14.0).abs() < 1.5, "5 cm: {large} m");
    }

    #[test]
    fn antenna_over_the_cg_biases_speed_by_about_8_cm_per_second() {
        // Eq. 5-6: a 1.4 m lever arm at 10 m/s in the garage's 11 m corners (r = 0.9 rad/s).
        let bias = antenna_speed_bias_mps(10.0, 0.9, 1.4);
        assert!((bias - 0.08).abs() < 0.005, "{bias}");
        // Radii calibrated on that speed are too large by bias / V; eq. 6 turns that into the
        // same longitudinal error growth.
        let (radius, speed) = (0.3, 10.0);
        let delta = radius * bias / speed;
        let rate = longitudinal_error_rate_mps(speed / radius, delta, speed / radius, delta);
        assert!((rate - bias).abs() < 1e-12);
        // Over the rear axle there is no bias.
        assert!(antenna_speed_bias_mps(10.0, 0.9, 0.0).abs() < 1e-15);
    }
}
