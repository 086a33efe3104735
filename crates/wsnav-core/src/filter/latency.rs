//! The GNSS velocity's latency against the wheels, learnt online.
//!
//! Receivers stamp velocities late (often 50-200 ms: the real RAV4 segment's u-blox is ~0.16 s
//! behind its CAN wheel speeds). Taken at face value, a late velocity reads low while the car
//! accelerates and high while it brakes, which the radii absorb for as long as the car keeps
//! accelerating: on the RAV4, radii 1.4-3 % low after 5 s, still rising at 35 s.
//!
//! The latency is found as a cross-correlation would find it, streaming: at every GNSS velocity,
//! the GNSS speed `z` is compared with the wheels' speed at the nominal radius `v_d` a candidate
//! latency `d` earlier (mean over up to 0.2 s around that time), for every `d` on a 10 ms grid up to
//! 0.4 s ([`LAGS`]; a larger offset is a clock problem, not latency). For each `d`, the sums
//! of `z^2`, `z v_d` and `v_d^2` (with a slow
//! forgetting) give the residual of the best scale, `sum z^2 - (sum z v_d)^2 / sum v_d^2`: the
//! scale is the radius, the latency is the `d` whose residual is smallest (refined by a
//! parabola through its neighbours). It is taken off velocity stamps once the fit is clear: the
//! minimum inside the grid, [`MIN_SAMPLES`] velocities with the speed changing, and the residual
//! there well below the residual at zero latency. Braking epochs are left out: the rear wheels
//! slip then and read slow, which a late GNSS would look like.
//!
//! The wheels' means are taken over history that exists, never extrapolated past the latest
//! wheel sample: the scan runs one GNSS epoch late, and at 20 Hz the next epoch comes 50 ms
//! after, before the wheels have covered the 0.1 s after the last; the mean's half-width is then
//! cut to what they cover (at every lag alike, and not below [`MIN_HALF_STEPS`]). And the scan
//! works on the velocity's own stamp, not on the stamp less the latency already applied: it
//! learns the whole latency, which stays applied, rather than what is left of it.

/// Candidate latencies: 0, 10, ..., this many times 10 ms.
pub(crate) const LAGS: usize = 41;
/// Grid step (ns).
pub(crate) const LAG_STEP_NS: i64 = 10_000_000;
/// Velocities with the speed changing before the latency is trusted.
pub(crate) const MIN_SAMPLES: u32 = 100;
/// The residual at the latency must be at most this fraction of the residual at zero.
pub(crate) const CLEAR_FIT: f64 = 0.6;
/// Latencies below this (s) are not applied: they cost little, and the fit cannot tell them
/// from noise (or from braking slip, which also shortens the wheels' speed while decelerating)...
pub(crate) const APPLY_MIN_S: f64 = super::UNAPPLIED_LATENCY_S;
/// ...and once applied, one is kept while it stays above this (s), so that it does not flicker.
pub(crate) const KEEP_MIN_S: f64 = 0.03;
/// Epochs where the wheels decelerate faster than this (m/s^2) are left out: braking slip.
pub(crate) const MAX_DECELERATION_MPS2: f64 = 0.3;
/// The wheels' mean speeds are taken over at least +-this many grid steps (a narrower window
/// holds too few ticks): an epoch whose wheel history reaches less far past it is not scanned.
pub(crate) const MIN_HALF_STEPS: usize = 4;
/// Forgetting per velocity (a few minutes of memory at 10 Hz).
const FORGETTING: f64 = 0.9995;

/// The scan; see the module docs.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub(crate) struct LatencyScan {
    zz: f64,
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    zv: [f64; LAGS],
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    vv: [f64; LAGS],
    /// Velocities whose speed differed from the previous one's (the scan needs change).
    samples: u32,
    last_z: Option<f64>,
}

impl Default for LatencyScan {
    fn default() -> Self {
        Self { zz: 0.0, zv: [0.0; LAGS], vv: [0.0; LAGS], samples: 0, last_z: None }
    }
}

impl LatencyScan {
    /// One GNSS speed `z` (m/s) and the wheel speeds `v[i]` (m/s) `i` grid steps before it (NaN
    /// where the wheel history does not reach).
    pub fn push(&mut self, z: f64, v: &[f64; LAGS]) {
        if !z.is_finite() || v.iter().any(|x| !x.is_finite()) {
            return;
        }
        self.zz = self.zz * FORGETTING + z * z;
        for ((zv, vv), v) in self.zv.iter_mut().zip(&mut self.vv).zip(v) {
            *zv = *zv * FORGETTING + z * v;
            *vv = *vv * FORGETTING + v * v;
        }
        if self.last_z.is_some_and(|last| (z - last).abs() > 1e-3) {
            self.samples = self.samples.saturating_add(1);
        }
        self.last_z = Some(z);
    }

    fn residual(&self, i: usize) -> f64 {
        if self.vv[i] <= 0.0 { f64::INFINITY } else { self.zz - self.zv[i] * self.zv[i] / self.vv[i] }
    }

    /// The latency estimate (s), when the fit is clear (see the module docs).
    pub fn latency_s(&self) -> Option<f64> {
        if self.samples < MIN_SAMPLES {
            return None;
        }
        let residuals: [f64; LAGS] = core::array::from_fn(|i| self.residual(i));
        let (best, &r_best) = residuals.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
        let clear = r_best <= CLEAR_FIT * residuals[0];
        if best == 0 || best == LAGS - 1 || !clear {
            return None;
        }
        // A parabola through the minimum and its neighbours.
        let (a, b, c) = (residuals[best - 1], r_best, residuals[best + 1]);
        let curvature = a - 2.0 * b + c;
        let shift = if curvature > 0.0 { 0.5 * (a - c) / curvature } else { 0.0 };
        Some((best as f64 + shift.clamp(-0.5, 0.5)) * LAG_STEP_NS as f64 * 1e-9)
    }

    /// The latency to take off velocity stamps (s), given what is applied now: the estimate once
    /// clear and at least [`APPLY_MIN_S`] (or [`KEEP_MIN_S`] while one is applied), else 0.
    pub fn applied_s(&self, now_s: f64) -> f64 {
        let floor = if now_s > 0.0 { KEEP_MIN_S } else { APPLY_MIN_S };
        self.latency_s().filter(|d| *d >= floor).unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A speed profile with some life in it (m/s at `t` s).
    fn speed(t: f64) -> f64 {
        12.0 + 3.0 * libm::sin(0.4 * t) + 1.0 * libm::sin(1.3 * t)
    }

    #[test]
    fn a_late_gnss_speed_is_found_to_the_millisecond() {
        let mut scan = LatencyScan::default();
        for k in 0..600 {
            let t = f64::from(k) * 0.1;
            let z = 1.01 * speed(t - 0.16);
            let v: [f64; LAGS] = core::array::from_fn(|i| speed(t - i as f64 * 0.01));
            scan.push(z, &v);
        }
        let d = scan.latency_s().expect("a clear fit");
        assert!((d - 0.16).abs() < 0.002, "{d}");
        assert!((scan.applied_s(0.0) - d).abs() < 1e-12);
        // No latency: nothing applied.
        let mut none = LatencyScan::default();
        for k in 0..600 {
            let t = f64::from(k) * 0.1;
            let v: [f64; LAGS] = core::array::from_fn(|i| speed(t - i as f64 * 0.01));
            none.push(speed(t), &v);
        }
        assert!(none.applied_s(0.0).abs() < 1e-12, "{:?}", none.latency_s());
        // A constant speed says nothing.
        let mut flat = LatencyScan::default();
        for _ in 0..600 {
            flat.push(10.0, &[10.0; LAGS]);
        }
        assert_eq!(flat.latency_s(), None);
    }
}
