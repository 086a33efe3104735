//! The time update over one wheel step (paper eq. 19 and 41 integrated over the step, eq. 32-35),
//! and the batching of its covariance algebra.
//!
//! With `ds` the rear-axle travel and `d_yaw` the yaw change of the step (both linear forms of
//! the state, from the model's parts), position advances along the mid-step yaw:
//! `E += ds cos(yaw + d_yaw / 2)`, `N += ds sin(yaw + d_yaw / 2)`, `yaw += d_yaw`. The
//! transition `F` is the identity but for these three rows, and, in the fused layout, the row
//! of the wheel-heading offset `d += d_yaw_wheels - d_yaw` ([`super::model::FusedHeading`]).

use nalgebra::{SMatrix, SVector};

use super::config::Tuning;
use super::linear::Lin;
use super::model::{EAST, Heading as _, Model, NORTH, RADII, Radii as _, YAW, track_index, variance};
use crate::ekf::Ekf;
use crate::error::Result;
use crate::real::{self, Real};

/// Wheel steps whose covariance algebra is batched (see [`DeferredTransition`]).
pub(crate) const DEFERRED_STEPS: u32 = 16;

/// The next state and the top three rows of the step's Jacobian. `moved` is false when neither
/// wheel turned: then every term with the mid-step heading vanishes and the trigonometry is
/// skipped. `offset` is the fused layout's wheel-heading offset and its increment over the step
/// (the row of `F` it adds is the identity plus the increment's gradient).
#[inline]
pub(crate) fn step<const N: usize, S: Real>(
    x: &SVector<S, N>,
    ds: &Lin<N, S>,
    d_yaw: &Lin<N, S>,
    offset: Option<(usize, &Lin<N, S>)>,
    moved: bool,
) -> (SVector<S, N>, SMatrix<S, 3, N>) {
    let yaw_mid = x[YAW] + S::of(0.5) * d_yaw.value;
    let (s, c) = if moved { real::sin_cos(yaw_mid) } else { (S::zero(), S::zero()) };
    let mut next = *x;
    next[EAST] += ds.value * c;
    next[NORTH] += ds.value * s;
    next[YAW] += d_yaw.value;
    if let Some((i, d)) = offset {
        next[i] += d.value;
    }
    // F = d next / d x: d(ds cos(yaw_mid)) = cos d(ds) - ds sin (d yaw + d(d_yaw) / 2), etc.
    let mut f = SMatrix::<S, 3, N>::zeros();
    f[(EAST, EAST)] = S::one();
    f[(NORTH, NORTH)] = S::one();
    f[(YAW, YAW)] = S::one();
    f[(EAST, YAW)] = -ds.value * s;
    f[(NORTH, YAW)] = ds.value * c;
    for j in RADII..N {
        let (g_ds, g_yaw) = (ds.grad[j], S::of(0.5) * d_yaw.grad[j]);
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
pub(crate) fn process_noise<M: Model, const N: usize, S: Real>(
    t: &Tuning,
    dt_s: S,
    travel_m: S,
    gyro_heading: bool,
) -> SVector<S, N> {
    let travel_m = travel_m.abs();
    let mut q = SVector::<S, N>::zeros();
    q[EAST] = variance::<S>(t.process_position_m_per_sqrt_m) * travel_m;
    q[NORTH] = q[EAST];
    q[YAW] = if gyro_heading {
        variance::<S>(t.process_yaw_gyro_rad_per_sqrt_s) * dt_s
    } else {
        wheel_heading_variance(t, travel_m)
    };
    for i in RADII..RADII + M::Radii::LEN {
        q[i] = variance::<S>(t.process_radius_m_per_sqrt_s) * dt_s;
    }
    if let Some(i) = track_index::<M>() {
        q[i] = variance::<S>(t.process_track_m_per_sqrt_s) * dt_s;
    }
    M::Heading::process_noise(&mut q, M::HEADING, t, dt_s);
    q
}

/// The wheel heading's process variance over `travel_m` of driving (rad^2), before any adaptive
/// scale: the tuned density per square-root metre.
#[inline]
pub(crate) fn wheel_heading_variance<S: Real>(t: &Tuning, travel_m: S) -> S {
    variance::<S>(t.process_yaw_wheelspeed_rad_per_sqrt_m) * travel_m.abs()
}

/// The covariance part of several wheel steps, applied at once: the composite transition
/// (identity but for its east, north and yaw rows, a form that products keep) and the summed
/// process noise. The mean is propagated at every step; this only batches the `P` algebra.
///
/// In the fused layout the offset's row is carried too (`offset_row`, its index `offset`), and
/// the covariance of the yaw's and the offset's process noise (`process_noise_yaw_offset`).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub(crate) struct DeferredTransition<const N: usize, S = f64> {
    top_rows: SMatrix<S, 3, N>,
    offset: Option<usize>,
    offset_row: SVector<S, N>,
    process_noise: SVector<S, N>,
    process_noise_yaw_offset: S,
    pub steps: u32,
}

impl<const N: usize, S: Real> DeferredTransition<N, S> {
    /// No steps yet, for a layout whose wheel-heading offset (if any) is at `offset`.
    pub fn identity(offset: Option<usize>) -> Self {
        let mut top_rows = SMatrix::zeros();
        for i in 0..3 {
            top_rows[(i, i)] = S::one();
        }
        let mut offset_row = SVector::zeros();
        if let Some(i) = offset {
            offset_row[i] = S::one();
        }
        Self {
            top_rows,
            offset,
            offset_row,
            process_noise: SVector::zeros(),
            process_noise_yaw_offset: S::zero(),
            steps: 0,
        }
    }

    /// Compose with the fused layout's offset increment of one step (its gradient; the row of
    /// `F` is the identity plus it, and no other row of `F` depends on the offset) and the
    /// covariance of the step's yaw and offset noise. Call with [`DeferredTransition::then`].
    #[inline]
    pub fn then_offset(&mut self, increment_grad: &SVector<S, N>, q_yaw_offset: S) {
        // Phi' = F Phi: the offset row gains the increment's gradient, which is zero on the
        // pose and the offset, whose rows of Phi are the only ones not of the identity.
        self.offset_row += increment_grad;
        self.process_noise_yaw_offset += q_yaw_offset;
    }

    /// Compose with one more step `F` (given by its top rows) and its `Q`: `Phi = F Phi`.
    #[inline]
    pub fn then(&mut self, f: &SMatrix<S, 3, N>, q: &SVector<S, N>) {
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

    /// The composite transition as a whole matrix, and its inverse (the smoother's).
    #[cfg(feature = "alloc")]
    pub fn inverse(&self) -> Option<SMatrix<S, N, N>> {
        let mut phi = SMatrix::<S, N, N>::identity();
        for i in 0..3 {
            phi.set_row(i, &self.top_rows.row(i));
        }
        if let Some(d) = self.offset {
            phi.set_row(d, &self.offset_row.transpose());
        }
        phi.try_inverse().filter(|inv| inv.iter().all(|&v| v.is_finite()))
    }

    /// Apply to `ekf` (whose mean already is the propagated one).
    pub fn apply(&self, ekf: &mut Ekf<N, S>) -> Result<()> {
        let x = *ekf.state();
        match self.offset {
            None => ekf.predict_rows(&x, &[EAST, NORTH, YAW], &self.top_rows, &self.process_noise, None),
            Some(d) => {
                let mut rows = SMatrix::<S, 4, N>::zeros();
                rows.fixed_rows_mut::<3>(0).copy_from(&self.top_rows);
                rows.set_row(3, &self.offset_row.transpose());
                let cross = Some((YAW, d, self.process_noise_yaw_offset));
                ekf.predict_rows(&x, &[EAST, NORTH, YAW, d], &rows, &self.process_noise, cross)
            }
        }
    }
}

/// Apply the deferred covariance propagation; every measurement update starts with this.
pub(crate) fn flush<'a, const N: usize, S: Real>(
    ekf: &'a mut Option<Ekf<N, S>>,
    deferred: &mut Option<DeferredTransition<N, S>>,
) -> Result<Option<&'a mut Ekf<N, S>>> {
    let Some(ekf) = ekf.as_mut() else { return Ok(None) };
    if let Some(d) = deferred {
        d.apply(ekf)?;
        *deferred = None;
    }
    Ok(Some(ekf))
}
