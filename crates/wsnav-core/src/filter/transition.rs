//! The time update over one wheel step (paper eq. 19 and 41 integrated over the step, eq. 32-35),
//! and the batching of its covariance algebra.
//!
//! With `ds` the rear-axle travel and `d_yaw` the yaw change of the step (both linear forms of
//! the state, from the model's parts), position advances along the mid-step yaw:
//! `E += ds cos(yaw + d_yaw / 2)`, `N += ds sin(yaw + d_yaw / 2)`, `yaw += d_yaw`. The
//! transition `F` is the identity but for these three rows.

use nalgebra::{SMatrix, SVector};

use super::config::Tuning;
use super::linear::Lin;
use super::model::{EAST, Heading as _, Model, NORTH, RADII, Radii as _, YAW};
use crate::ekf::Ekf;
use crate::error::Result;

/// Wheel steps whose covariance algebra is batched (see [`DeferredTransition`]).
pub(crate) const DEFERRED_STEPS: u32 = 16;

/// The next state and the top three rows of the step's Jacobian. `moved` is false when neither
/// wheel turned: then every term with the mid-step heading vanishes and the trigonometry is
/// skipped.
#[inline]
pub(crate) fn step<const N: usize>(
    x: &SVector<f64, N>,
    ds: &Lin<N>,
    d_yaw: &Lin<N>,
    moved: bool,
) -> (SVector<f64, N>, SMatrix<f64, 3, N>) {
    let yaw_mid = x[YAW] + 0.5 * d_yaw.value;
    let (s, c) = if moved { libm::sincos(yaw_mid) } else { (0.0, 0.0) };
    let mut next = *x;
    next[EAST] += ds.value * c;
    next[NORTH] += ds.value * s;
    next[YAW] += d_yaw.value;
    // F = d next / d x: d(ds cos(yaw_mid)) = cos d(ds) - ds sin (d yaw + d(d_yaw) / 2), etc.
    let mut f = SMatrix::<f64, 3, N>::zeros();
    f[(EAST, EAST)] = 1.0;
    f[(NORTH, NORTH)] = 1.0;
    f[(YAW, YAW)] = 1.0;
    f[(EAST, YAW)] = -ds.value * s;
    f[(NORTH, YAW)] = ds.value * c;
    for j in RADII..N {
        let (g_ds, g_yaw) = (ds.grad[j], 0.5 * d_yaw.grad[j]);
        f[(EAST, j)] += g_ds * c - ds.value * s * g_yaw;
        f[(NORTH, j)] += g_ds * s + ds.value * c * g_yaw;
        f[(YAW, j)] += d_yaw.grad[j];
    }
    (next, f)
}

/// Diagonal of `Q dt` (eq. 34, 36). Position and wheel-speed heading errors grow with the
/// distance travelled (`travel_m`; densities per square-root metre), so that standing still adds
/// none; gyro heading, radii and gyro parameters with time.
#[inline]
pub(crate) fn process_noise<M: Model, const N: usize>(
    t: &Tuning,
    dt_s: f64,
    travel_m: f64,
    gyro_heading: bool,
) -> SVector<f64, N> {
    let travel_m = travel_m.abs();
    let mut q = SVector::<f64, N>::zeros();
    q[EAST] = t.process_position_m_per_sqrt_m * t.process_position_m_per_sqrt_m * travel_m;
    q[NORTH] = q[EAST];
    q[YAW] = if gyro_heading {
        t.process_yaw_gyro_rad_per_sqrt_s * t.process_yaw_gyro_rad_per_sqrt_s * dt_s
    } else {
        t.process_yaw_wheelspeed_rad_per_sqrt_m * t.process_yaw_wheelspeed_rad_per_sqrt_m * travel_m
    };
    for i in RADII..RADII + M::Radii::LEN {
        q[i] = t.process_radius_m_per_sqrt_s * t.process_radius_m_per_sqrt_s * dt_s;
    }
    M::Heading::process_noise(&mut q, M::HEADING, t, dt_s);
    q
}

/// The covariance part of several wheel steps, applied at once: the composite transition
/// (identity but for its east, north and yaw rows, a form that products keep) and the summed
/// process noise. The mean is propagated at every step; this only batches the `P` algebra.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DeferredTransition<const N: usize> {
    top_rows: SMatrix<f64, 3, N>,
    process_noise: SVector<f64, N>,
    pub steps: u32,
}

impl<const N: usize> DeferredTransition<N> {
    pub fn identity() -> Self {
        let mut top_rows = SMatrix::zeros();
        for i in 0..3 {
            top_rows[(i, i)] = 1.0;
        }
        Self { top_rows, process_noise: SVector::zeros(), steps: 0 }
    }

    /// Compose with one more step `F` (given by its top rows) and its `Q`: `Phi = F Phi`.
    #[inline]
    pub fn then(&mut self, f: &SMatrix<f64, 3, N>, q: &SVector<f64, N>) {
        let a = self.top_rows;
        for j in 0..N {
            // F's left 3 x 3 block is [[1, 0, f_ey], [0, 1, f_ny], [0, 0, 1]].
            self.top_rows[(EAST, j)] = a[(EAST, j)] + f[(EAST, YAW)] * a[(YAW, j)];
            self.top_rows[(NORTH, j)] = a[(NORTH, j)] + f[(NORTH, YAW)] * a[(YAW, j)];
        }
        for j in 3..N {
            for i in 0..3 {
                self.top_rows[(i, j)] += f[(i, j)];
            }
        }
        // Q is added once at the end rather than carried through the later steps of the batch:
        // an error of order Q ds per batch, far below Q itself.
        self.process_noise += q;
        self.steps += 1;
    }

    /// The composite transition's east, north and yaw rows (the rest is the identity).
    #[cfg(feature = "alloc")]
    pub fn top_rows(&self) -> &SMatrix<f64, 3, N> {
        &self.top_rows
    }

    /// Apply to `ekf` (whose mean already is the propagated one).
    pub fn apply(&self, ekf: &mut Ekf<N>) -> Result<()> {
        let x = *ekf.state();
        ekf.predict_top_rows(&x, &self.top_rows, &self.process_noise)
    }
}

/// Apply the deferred covariance propagation; every measurement update starts with this.
pub(crate) fn flush<'a, const N: usize>(
    ekf: &'a mut Option<Ekf<N>>,
    deferred: &mut Option<DeferredTransition<N>>,
) -> Result<Option<&'a mut Ekf<N>>> {
    let Some(ekf) = ekf.as_mut() else { return Ok(None) };
    if let Some(d) = deferred {
        d.apply(ekf)?;
        *deferred = None;
    }
    Ok(Some(ekf))
}
