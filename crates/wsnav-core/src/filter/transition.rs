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
use super::model::{
    self, EAST, GyroTurn, Heading as _, Model, NORTH, RADII, Radii as _, WheelTurn, YAW, track_index,
    variance,
};
use crate::ekf::Ekf;
use crate::error::Result;
use crate::real::{self, Real};

/// Wheel steps whose covariance algebra is batched (see [`DeferredTransition`]): at 1 kHz wheels
/// 64 ms, within a 10 Hz GNSS period two batches (the second ended by the fix). Carried as it is
/// (`DeferredTransition::then_step`'s `carried`), the batch's yaw noise keeps the results near the
/// per-sample path's (`DEFERRED_STEPS = 1`): 16 samples were as near, 128 drift further.
pub(crate) const DEFERRED_STEPS: u32 = 64;

/// The next state and the top three rows of the step's Jacobian. `moved` is false when neither
/// wheel turned: then every term with the mid-step heading vanishes and the trigonometry is
/// skipped. `offset` is the fused layout's wheel-heading offset and its increment over the step
/// (the row of `F` it adds is the identity plus the increment's gradient).
///
/// The reference form, from the model's own `Lin` arithmetic (the Jacobian checks'); the filter
/// composes the same rows from a [`StepBasis`] ([`DeferredTransition::then_step`]).
#[cfg(test)]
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

/// Inputs of a step's travel: the right and the left wheel's increments (rad).
const TRAVEL_INPUTS: usize = 2;
/// Inputs of a step's yaw: the wheels' increments (rad) and the turn their track partial is taken
/// at (rad); the gyro's angle (rad) and bias time (s).
const YAW_INPUTS: usize = 5;
/// The first of the gyro's yaw inputs (the wheels' before it).
const GYRO_INPUTS: usize = 3;

/// A wheel step's travel and yaw per unit of its inputs. Both are linear in the inputs (the
/// wheel angle increments, the gyro's angle and bias time, the turn the track's partial is taken
/// at) with coefficients from states a wheel step does not move (radii, track, gyro scale and
/// bias; every measurement update, and every change of those states, flushes the batch first).
/// So a batch builds the basis once from the model's parts, and each step adds a few scalar
/// products of its inputs ([`DeferredTransition::then_step`]) instead of `N`-vector gradients:
/// the covariance algebra's cost per step no longer grows with the state (PX4's EKF2 likewise
/// accumulates its IMU's deltas between covariance predictions).
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepBasis<const N: usize, S = f64> {
    /// Travel per radian of the right and of the left wheel (eq. 27 times dt).
    travel: [Lin<N, S>; TRAVEL_INPUTS],
    /// Yaw per unit of each yaw input: the wheels' per radian of the right and of the left wheel
    /// (the track's partial taken at no turn) and that partial per radian turned (eq. 26,
    /// [`model::wheel_yaw`]); the gyro's per radian measured and per second of bias (eq. 39-41;
    /// zero without a gyro part).
    yaw: [Lin<N, S>; YAW_INPUTS],
    /// The heading part has a gyro.
    gyro: bool,
}

/// What one wheel step does: its values, and its inputs in a [`StepBasis`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepMotion<S> {
    /// Rear-axle travel (m).
    pub ds_m: S,
    /// Yaw change (rad).
    pub d_yaw_rad: S,
    /// The yaw is the gyro's (else the wheels').
    pub gyro_heading: bool,
    /// Fused: the wheels' yaw beyond the gyro's (rad; 0 when the wheels drive heading).
    pub increment_rad: S,
    /// Coefficients of the travel's gradient in the basis.
    travel: [S; TRAVEL_INPUTS],
    /// Coefficients of the yaw's gradient in the basis.
    yaw: [S; YAW_INPUTS],
    /// Coefficients of the offset increment's gradient in the basis.
    increment: [S; YAW_INPUTS],
}

/// What a step reads of its batch's [`StepBasis`]: the basis's values (its gradients only
/// [`DeferredTransition::rows`] reads, and builds the basis again for them), and whether the
/// heading part has a gyro.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BasisValues<S> {
    travel: [S; TRAVEL_INPUTS],
    yaw: [S; YAW_INPUTS],
    gyro: bool,
}

impl<const N: usize, S: Real> StepBasis<N, S> {
    /// The basis's values ([`BasisValues`]).
    fn values(&self) -> BasisValues<S> {
        BasisValues { travel: self.travel.map(|b| b.value), yaw: self.yaw.map(|b| b.value), gyro: self.gyro }
    }

    /// The basis at state `x` (`track_m` the configured track, where the model does not learn it).
    pub fn new<M: Model>(x: &SVector<S, N>, track_m: S) -> Self {
        let (zero, one) = (S::zero(), S::one());
        let turn = |right_rad, left_rad| WheelTurn { left_rad, right_rad };
        let travel = |right, left| model::travel::<M, N, S>(x, &turn(right, left));
        let wheels =
            |right, left, turned| model::wheel_yaw::<M, N, S>(x, &turn(right, left), track_m, Some(turned));
        let gyro = |angle_rad, bias_s| M::Heading::gyro_yaw(x, M::HEADING, &GyroTurn { angle_rad, bias_s });
        let none = || Lin::constant(zero);
        Self {
            travel: [travel(one, zero), travel(zero, one)],
            yaw: [
                wheels(one, zero, zero),
                wheels(zero, one, zero),
                wheels(zero, zero, one),
                gyro(one, zero).unwrap_or_else(none),
                gyro(zero, one).unwrap_or_else(none),
            ],
            gyro: gyro(zero, zero).is_some(),
        }
    }

    /// The gradient `sum_k c_k basis_k` of yaw coefficients `c`, with the travel's `t`, added to
    /// row `row` of `rows` (zero before): the terms in order, zero coefficients left out.
    fn add_gradient<const R: usize>(
        &self,
        rows: &mut SMatrix<S, R, N>,
        row: usize,
        t: &[S; TRAVEL_INPUTS],
        c: &[S; YAW_INPUTS],
    ) {
        // The model's parts do not depend on the pose: only the columns from RADII on.
        let mut add = |b: &Lin<N, S>, k: S| {
            if k != S::zero() {
                for j in RADII..N {
                    rows[(row, j)] += b.grad[j] * k;
                }
            }
        };
        for (b, &k) in self.travel.iter().zip(t) {
            add(b, k);
        }
        for (b, &k) in self.yaw.iter().zip(c) {
            add(b, k);
        }
    }
}

impl<S: Real> BasisValues<S> {
    /// One step of `turn`, with the gyro's turn `gyro` when it has one to give: then the yaw is
    /// the gyro part's, else the wheels' with the track's partial at `turned_rad` (their own
    /// turn when `None`), as in [`model::yaw`]. Fused, the offset moves by what the wheels
    /// turned beyond the gyro (eq. 26 minus eq. 39-41, the wheels' track partial at the gyro's
    /// turn).
    ///
    /// `gyro_weight`, when given (the fused filter), takes the gyro yaw's partial in `1/a` and
    /// the offset's in the track at the step's gyro and wheel turns weighted `w` and `1 - w`,
    /// deliberately not at the gyro's alone, whose noise the next wheel-heading innovation
    /// carries too and which so biased `1/a` and the track (the filter's `gyro_turn_weight`
    /// says why this weight takes it out): the values stay the measured gyro's and wheels'.
    #[inline]
    pub fn motion(
        &self,
        turn: &WheelTurn<S>,
        gyro: Option<&GyroTurn<S>>,
        turned_rad: Option<S>,
        gyro_weight: Option<S>,
    ) -> StepMotion<S> {
        let (r, l, zero) = (turn.right_rad, turn.left_rad, S::zero());
        let (ds_m, d_yaw_rad) = self.travel_and_yaw(turn, gyro);
        let wheels_rad = r * self.yaw[0] + l * self.yaw[1];
        match gyro.filter(|_| self.gyro) {
            Some(g) => {
                let (a, b) = (g.angle_rad, g.bias_s);
                // Standing (no gyro step at all) every partial stays zero.
                let standing = a == zero && b == zero;
                let (a, turned) = match gyro_weight.filter(|_| !standing) {
                    Some(w) => {
                        // The turn the partials are taken at, and the raw gyro angle that turns
                        // by it at the batch's scale and bias: `t = a yaw[3] + b yaw[4]`
                        // (yaw[3] = 1/a, yaw[4] = -b/a per second).
                        let t = w * d_yaw_rad + (S::one() - w) * wheels_rad;
                        ((t - b * self.yaw[4]) / self.yaw[3], t)
                    }
                    None => (a, d_yaw_rad),
                };
                StepMotion {
                    ds_m,
                    d_yaw_rad,
                    gyro_heading: true,
                    increment_rad: wheels_rad - d_yaw_rad,
                    travel: [r, l],
                    yaw: [zero, zero, zero, a, b],
                    increment: [r, l, turned, -a, -b],
                }
            }
            None => StepMotion {
                ds_m,
                d_yaw_rad,
                gyro_heading: false,
                increment_rad: zero,
                travel: [r, l],
                yaw: [r, l, turned_rad.unwrap_or(wheels_rad), zero, zero],
                increment: [zero; YAW_INPUTS],
            },
        }
    }

    /// The step's travel and yaw alone (those of [`Self::motion`], which takes them from here):
    /// what a summed wheel sample takes (`Filter`'s `PendingWheels`), without the step's
    /// coefficients. (Inlined into the wheel step, which takes it every sample: with `#[inline]`
    /// it stays a call.)
    #[expect(clippy::inline_always, reason = "measured: with #[inline] it stays a call (callgrind)")]
    #[inline(always)]
    pub fn travel_and_yaw(&self, turn: &WheelTurn<S>, gyro: Option<&GyroTurn<S>>) -> (S, S) {
        let (r, l) = (turn.right_rad, turn.left_rad);
        let ds_m = r * self.travel[0] + l * self.travel[1];
        let d_yaw_rad = match gyro.filter(|_| self.gyro) {
            Some(g) => g.angle_rad * self.yaw[3] + g.bias_s * self.yaw[4],
            None => r * self.yaw[0] + l * self.yaw[1],
        };
        (ds_m, d_yaw_rad)
    }
}

/// The next state over one step `m` from `x` (eq. 19 / 41 integrated over the step: position
/// along the mid-step heading), and that heading's sine and cosine. `moved` is false when
/// neither wheel turned: then every term with the mid-step heading vanishes and the
/// trigonometry is skipped. `offset` is the fused layout's wheel-heading offset. `arc` is given
/// for several steps summed into `m`: their path's sums (see the filter's `PendingWheels`), along
/// which position then advances instead; then the Jacobian's yaw column, that of the steps'
/// own product (`-dN, dE`), is returned too.
#[inline]
pub(crate) fn advance<const N: usize, S: Real>(
    x: &SVector<S, N>,
    m: &StepMotion<S>,
    offset: Option<usize>,
    moved: bool,
    arc: Option<[S; 2]>,
) -> (SVector<S, N>, (S, S), Option<[S; 2]>) {
    let mut next = *x;
    let mut f_yaw = None;
    let (s, c) = match arc {
        Some([a1, a2]) if moved => {
            // Summed steps (`Filter`'s `PendingWheels`): sum ds_k (cos, sin)(yaw_0 + a_k), with
            // a1 = sum ds_k a_k and a2 = sum ds_k a_k^2, to the third order in a_k; the
            // Jacobian's heading the mid-step one, rotated from yaw_0 to the same order.
            let (s0, c0) = real::sin_cos(x[YAW]);
            let half = S::of(0.5);
            let east = m.ds_m * c0 - a1 * s0 - half * a2 * c0;
            let north = m.ds_m * s0 + a1 * c0 - half * a2 * s0;
            next[EAST] += east;
            next[NORTH] += north;
            f_yaw = Some([-north, east]);
            let h = half * m.d_yaw_rad;
            let h2 = half * h * h;
            (s0 + h * c0 - h2 * s0, c0 - h * s0 - h2 * c0)
        }
        _ => {
            let yaw_mid = x[YAW] + S::of(0.5) * m.d_yaw_rad;
            let (s, c) = if moved { real::sin_cos(yaw_mid) } else { (S::zero(), S::zero()) };
            next[EAST] += m.ds_m * c;
            next[NORTH] += m.ds_m * s;
            (s, c)
        }
    };
    next[YAW] += m.d_yaw_rad;
    if let Some(i) = offset {
        next[i] += m.increment_rad;
    }
    (next, (s, c), f_yaw)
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
/// `Phi` (the identity but for its east, north and yaw rows, and the fused layout's offset row,
/// a form that products keep) and the summed process noise. The mean is propagated at every
/// step; this only batches the `P` algebra.
///
/// The rows are kept as coefficients in the batch's [`StepBasis`]: with `F` of step `k` from
/// [`step`], `Phi_yaw = e_yaw + sum_k g_yaw,k` and `Phi_east = e_east + sum_k f_ey,k Phi_yaw,k-1
/// + sum_k (cos g_ds,k - ds sin g_yaw,k / 2)` (north alike), every gradient a combination of
/// the basis; [`DeferredTransition::rows`] forms them from the basis built again at the state
/// it is applied at (the states the basis is built from, the model's parts, do not move within a
/// batch: the same, bit for bit), so that the batch keeps only the basis's values, not its
/// gradients (7 `Lin<N, S>`, 280 B in f32).
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        into = "Kept<N, S>",
        from = "Kept<N, S>",
        bound(serialize = "S: Real + serde::Serialize", deserialize = "S: Real + serde::Deserialize<'de>")
    )
)]
pub(crate) struct DeferredTransition<const N: usize, S, M: Model> {
    sums: Sums<S>,
    process_noise: SVector<S, N>,
    /// The covariance of the yaw's and the offset's process noise.
    process_noise_yaw_offset: S,
    /// The wheel samples of the batch (a step of summed samples counts each).
    pub steps: u32,
    /// The configured track the basis is built with (m).
    track_m: S,
    /// The batch's basis's values, built when it opens; none in a restored batch until its
    /// next step builds them again.
    values: Option<BasisValues<S>>,
    /// The yaw's process noise carried into position by the travel after it within the batch
    /// ([`Self::then_step`]): `P`'s east-east, east-north, north-north, east-yaw and north-yaw
    /// terms, then (fused) the east- and north-offset ones, added where the batch is applied.
    carried: [S; CARRIED],
    model: core::marker::PhantomData<M>,
}

/// The terms of [`DeferredTransition`]'s `carried`.
const CARRIED: usize = 7;

/// The coefficients of [`DeferredTransition`]'s rows in its basis.
#[derive(Clone, Copy, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
struct Sums<S> {
    /// The east and north rows' yaw entries, `sum_k f_ey,k` and `sum_k f_ny,k`.
    east_north_yaw: [S; 2],
    /// The east and north rows' travel coefficients.
    east_north_travel: [[S; TRAVEL_INPUTS]; 2],
    /// The east and north rows' yaw coefficients.
    east_north_yaw_inputs: [[S; YAW_INPUTS]; 2],
    /// The yaw row's coefficients (the sum of the steps' yaw gradients).
    yaw: [S; YAW_INPUTS],
    /// The offset row's coefficients (the sum of the steps' increments' gradients).
    increment: [S; YAW_INPUTS],
}

impl<S: Real> Sums<S> {
    /// The yaw inputs' part of a step (see [`DeferredTransition::then_step`]): the columns
    /// `FROM..LIVE` (the others' yaw sums are +0) of the east and north rows, the step's own
    /// inputs (nonzero only in `LO..HI`, within those columns) into those rows and the yaw row.
    #[inline]
    #[expect(clippy::needless_range_loop, reason = "one column index into three arrays")]
    fn add_yaw_inputs<const FROM: usize, const LIVE: usize, const LO: usize, const HI: usize>(
        &mut self,
        f_yaw: [S; 2],
        f_yaw_inputs: [S; 2],
        inputs: &[S; YAW_INPUTS],
    ) {
        for row in 0..2 {
            for k in FROM..LIVE {
                let mut t = f_yaw[row] * self.yaw[k];
                if (LO..HI).contains(&k) {
                    t += f_yaw_inputs[row] * inputs[k];
                }
                self.east_north_yaw_inputs[row][k] += t;
            }
        }
        for k in LO..HI {
            self.yaw[k] += inputs[k];
        }
    }
}

/// What a snapshot keeps of a [`DeferredTransition`]: the sums (so that a restored filter
/// continues bit for bit) and the track, not the basis (built again from the state).
#[cfg(feature = "serde")]
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
#[serde(bound(serialize = "S: Real + serde::Serialize", deserialize = "S: Real + serde::Deserialize<'de>"))]
struct Kept<const N: usize, S> {
    sums: Sums<S>,
    process_noise: SVector<S, N>,
    process_noise_yaw_offset: S,
    carried: [S; CARRIED],
    steps: u32,
    track_m: S,
}

#[cfg(feature = "serde")]
impl<const N: usize, S: Real, M: Model> From<DeferredTransition<N, S, M>> for Kept<N, S> {
    fn from(d: DeferredTransition<N, S, M>) -> Self {
        Self {
            sums: d.sums,
            process_noise: d.process_noise,
            process_noise_yaw_offset: d.process_noise_yaw_offset,
            carried: d.carried,
            steps: d.steps,
            track_m: d.track_m,
        }
    }
}

#[cfg(feature = "serde")]
impl<const N: usize, S: Real, M: Model> From<Kept<N, S>> for DeferredTransition<N, S, M> {
    fn from(k: Kept<N, S>) -> Self {
        Self {
            sums: k.sums,
            process_noise: k.process_noise,
            process_noise_yaw_offset: k.process_noise_yaw_offset,
            carried: k.carried,
            steps: k.steps,
            track_m: k.track_m,
            values: None,
            model: core::marker::PhantomData,
        }
    }
}

impl<const N: usize, S: Real, M: Model> DeferredTransition<N, S, M> {
    /// No steps yet, at state `x` (the basis's, see [`StepBasis::new`]).
    ///
    /// (Kept out of line: inlined into the filter's cold `open_batch`, the basis was built there
    /// in full, not only the values the batch keeps, measured 86 instructions more a batch.)
    #[inline(never)]
    pub fn open(x: &SVector<S, N>, track_m: S) -> Self {
        let zero = S::zero();
        Self {
            sums: Sums {
                east_north_yaw: [zero; 2],
                east_north_travel: [[zero; TRAVEL_INPUTS]; 2],
                east_north_yaw_inputs: [[zero; YAW_INPUTS]; 2],
                yaw: [zero; YAW_INPUTS],
                increment: [zero; YAW_INPUTS],
            },
            process_noise: SVector::zeros(),
            process_noise_yaw_offset: zero,
            steps: 0,
            track_m,
            values: Some(StepBasis::new::<M>(x, track_m).values()),
            carried: [zero; CARRIED],
            model: core::marker::PhantomData,
        }
    }

    /// One step in the batch's basis ([`BasisValues::motion`]); a restored batch builds its
    /// basis's values again at `x` first.
    #[inline]
    pub fn motion(
        &mut self,
        x: &SVector<S, N>,
        turn: &WheelTurn<S>,
        gyro: Option<&GyroTurn<S>>,
        turned_rad: Option<S>,
        gyro_weight: Option<S>,
    ) -> StepMotion<S> {
        if let Some(v) = &self.values {
            return v.motion(turn, gyro, turned_rad, gyro_weight);
        }
        self.build_values(x).motion(turn, gyro, turned_rad, gyro_weight)
    }

    /// The batch's basis's values, once built (at every wheel sample of the batch but, in a
    /// restored batch, its first): what [`Self::travel_and_yaw`] reads, without the state.
    #[inline]
    pub fn values(&self) -> Option<&BasisValues<S>> {
        self.values.as_ref()
    }

    /// [`Self::motion`]'s travel and yaw alone ([`BasisValues::travel_and_yaw`]).
    #[inline]
    pub fn travel_and_yaw(
        &mut self,
        x: &SVector<S, N>,
        turn: &WheelTurn<S>,
        gyro: Option<&GyroTurn<S>>,
    ) -> (S, S) {
        if let Some(v) = &self.values {
            return v.travel_and_yaw(turn, gyro);
        }
        self.build_values(x).travel_and_yaw(turn, gyro)
    }

    /// A restored batch's basis's values, built again at `x` (once a batch: out of the
    /// per-sample path).
    #[cold]
    #[inline(never)]
    fn build_values(&mut self, x: &SVector<S, N>) -> BasisValues<S> {
        let v = StepBasis::new::<M>(x, self.track_m).values();
        self.values = Some(v);
        v
    }

    /// Compose with one step `m` (`(s, c)` the sine and cosine of its mid-step heading, from
    /// [`advance`]), its `Q` and `q_yaw_offset`, the covariance of its yaw and offset noise:
    /// `Phi = F Phi`. The step is `samples` wheel samples summed (what `steps` counts), with
    /// `f_yaw` the yaw column [`advance`] gave them and `spread` the mean and mean square of the
    /// travel after each sample, weighted by its share of the yaw noise (`Filter`'s
    /// `PendingWheels`).
    #[inline]
    pub fn then_step(
        &mut self,
        m: &StepMotion<S>,
        (s, c): (S, S),
        q: &SVector<S, N>,
        q_yaw_offset: S,
        (samples, f_yaw, spread): (u32, Option<[S; 2]>, Option<[S; 2]>),
    ) {
        // F = d next / d x: d(ds cos(yaw_mid)) = cos d(ds) - ds sin (d yaw + d(d_yaw) / 2), etc.;
        // F's left 3 x 3 block is [[1, 0, f_ey], [0, 1, f_ny], [0, 0, 1]], so the east row gains
        // f_ey times the yaw row so far.
        let half = S::of(0.5) * m.ds_m;
        let f_yaw = f_yaw.unwrap_or([-m.ds_m * s, m.ds_m * c]);
        let f_travel = [c, s];
        let f_yaw_inputs = [-half * s, half * c];
        // Terms that are exactly zero are left out, the same sums to the bit: a wheel step's
        // gyro inputs, a gyro step's wheel inputs and, without a gyro part, the gyro columns
        // (their sums stay +0) are zero; every other factor is finite (the step's mean was), so
        // each left-out product is +-0, and adding +-0 changes no sum (a sum from +0 is never -0).
        let gyro_columns = self.values.is_none_or(|v| v.gyro);
        let sums = &mut self.sums;
        for row in 0..2 {
            sums.east_north_yaw[row] += f_yaw[row];
            for k in 0..TRAVEL_INPUTS {
                sums.east_north_travel[row][k] += f_travel[row] * m.travel[k];
            }
        }
        // Columns whose yaw sums are still +0 (no step of the batch had those inputs yet: the
        // wheels' in a batch of gyro steps, the gyro's in one of wheel steps) add +-0 too.
        let zero = |yaw: &[S]| yaw.iter().all(|&v| v == S::zero());
        let (f, i) = (f_yaw, f_yaw_inputs);
        match m.gyro_heading {
            false if !gyro_columns || zero(&sums.yaw[GYRO_INPUTS..]) => {
                sums.add_yaw_inputs::<0, GYRO_INPUTS, 0, GYRO_INPUTS>(f, i, &m.yaw);
            }
            false => sums.add_yaw_inputs::<0, YAW_INPUTS, 0, GYRO_INPUTS>(f, i, &m.yaw),
            true => {
                if zero(&sums.yaw[..GYRO_INPUTS]) {
                    sums.add_yaw_inputs::<GYRO_INPUTS, YAW_INPUTS, GYRO_INPUTS, YAW_INPUTS>(f, i, &m.yaw);
                } else {
                    sums.add_yaw_inputs::<0, YAW_INPUTS, GYRO_INPUTS, YAW_INPUTS>(f, i, &m.yaw);
                }
                for k in 0..YAW_INPUTS {
                    sums.increment[k] += m.increment[k];
                }
            }
        }
        // Q is added where the batch is applied rather than carried through its later steps,
        // but for the yaw part's path into position (`carried`): a later step moves position by
        // its travel across the heading, so the yaw noise of a sample becomes position noise
        // `Q_yaw R^2` and a yaw-position covariance `Q_yaw R` (`R` the travel after it): over a
        // GNSS period of wheel samples a few per cent of the yaw-position covariance the next
        // fix's gain reads, which a batch moved the results by (`distribution -- 2000 100`'s
        // wheel-speed heading median by 5 % at 16 samples). The other rows carry noise by their
        // gradients only (terms of order Q times a radius's or the gyro scale's share of a
        // step), left out. With `F`'s top-left block `A = [[1, 0, fe], [0, 1, fn], [0, 0, 1]]`,
        // the batch's noise so far goes to `A Q A^T`; the step's own, spread over its samples,
        // goes to the step's end.
        let [fe, fnn] = f_yaw;
        let (yy, yd) = (self.process_noise[YAW], self.process_noise_yaw_offset);
        let k = &mut self.carried;
        let two = S::of(2.0);
        k[0] += two * fe * k[3] + fe * fe * yy;
        k[2] += two * fnn * k[4] + fnn * fnn * yy;
        k[1] += fe * k[4] + fnn * k[3] + fe * fnn * yy;
        k[3] += fe * yy;
        k[4] += fnn * yy;
        k[5] += fe * yd;
        k[6] += fnn * yd;
        self.process_noise += q;
        self.process_noise_yaw_offset += q_yaw_offset;
        self.steps += samples;
        if let Some([m1, m2]) = spread {
            // A sample's yaw noise moves position by the travel `R` after it, across the step's
            // heading: `(-s, c) R`.
            let (q_y, q_yd) = (q[YAW], q_yaw_offset);
            k[0] += s * s * q_y * m2;
            k[2] += c * c * q_y * m2;
            k[1] -= s * c * q_y * m2;
            k[3] -= s * q_y * m1;
            k[4] += c * q_y * m1;
            k[5] -= s * q_yd * m1;
            k[6] += c * q_yd * m1;
        }
    }

    /// The rows of `Phi` that are not of the identity: east, north, yaw and (fused) the offset's
    /// (zero in a layout without the offset), at a state `x` of the batch (any: the basis is
    /// built again there, from the model's parts, which do not move within it).
    pub fn rows(&self, x: &SVector<S, N>) -> SMatrix<S, 4, N> {
        let b = &StepBasis::new::<M>(x, self.track_m);
        let mut rows = SMatrix::<S, 4, N>::zeros();
        let (sums, none) = (&self.sums, [S::zero(); TRAVEL_INPUTS]);
        for (row, i) in [EAST, NORTH].into_iter().enumerate() {
            b.add_gradient(&mut rows, row, &sums.east_north_travel[row], &sums.east_north_yaw_inputs[row]);
            rows[(row, i)] += S::one();
            rows[(row, YAW)] += sums.east_north_yaw[row];
        }
        b.add_gradient(&mut rows, 2, &none, &sums.yaw);
        rows[(2, YAW)] += S::one();
        if let Some(d) = M::WHEEL_OFFSET {
            b.add_gradient(&mut rows, 3, &none, &sums.increment);
            rows[(3, d)] += S::one();
        }
        rows
    }

    /// The composite transition as a whole matrix, and its inverse (the smoother's), at a state
    /// `x` of the batch ([`Self::rows`]).
    #[cfg(feature = "alloc")]
    pub fn inverse(&self, x: &SVector<S, N>) -> Option<SMatrix<S, N, N>> {
        let rows = self.rows(x);
        let mut phi = SMatrix::<S, N, N>::identity();
        for (s, i) in [EAST, NORTH, YAW].into_iter().chain(M::WHEEL_OFFSET).enumerate() {
            phi.set_row(i, &rows.row(s));
        }
        phi.try_inverse().filter(|inv| inv.iter().all(|&v| v.is_finite()))
    }

    /// Apply to `ekf` (whose mean already is the propagated one).
    pub fn apply(&self, ekf: &mut Ekf<N, S>) -> Result<()> {
        let rows = self.rows(ekf.state());
        let k = &self.carried;
        let position = [
            (EAST, EAST, k[0]),
            (EAST, NORTH, k[1]),
            (NORTH, NORTH, k[2]),
            (EAST, YAW, k[3]),
            (NORTH, YAW, k[4]),
        ];
        match M::WHEEL_OFFSET {
            None => {
                // A plain copy (a view's `into_owned` went through nalgebra's strided iterator).
                let top = SMatrix::<S, 3, N>::from_fn(|i, j| rows[(i, j)]);
                ekf.predict_rows_here(&[EAST, NORTH, YAW], &top, &self.process_noise, None)?;
                ekf.add_covariance(&position)
            }
            Some(d) => {
                let cross = Some((YAW, d, self.process_noise_yaw_offset));
                ekf.predict_rows_here(&[EAST, NORTH, YAW, d], &rows, &self.process_noise, cross)?;
                ekf.add_covariance(&position)?;
                ekf.add_covariance(&[(EAST, d, k[5]), (NORTH, d, k[6])])
            }
        }
    }
}

/// The reference form of [`DeferredTransition`]: the top rows of `Phi` composed from whole
/// steps' `F` ([`step`]), as the filter did before the basis.
#[cfg(test)]
#[derive(Clone, Copy, Debug)]
pub(crate) struct ReferenceTransition<const N: usize, S> {
    pub top_rows: SMatrix<S, 3, N>,
    pub offset_row: SVector<S, N>,
}

#[cfg(test)]
impl<const N: usize, S: Real> ReferenceTransition<N, S> {
    pub fn identity(offset: Option<usize>) -> Self {
        let mut top_rows = SMatrix::zeros();
        for i in 0..3 {
            top_rows[(i, i)] = S::one();
        }
        let mut offset_row = SVector::zeros();
        if let Some(i) = offset {
            offset_row[i] = S::one();
        }
        Self { top_rows, offset_row }
    }

    /// `Phi = F Phi` for a step's `F` (its top rows) and its offset increment's gradient.
    pub fn then(&mut self, f: &SMatrix<S, 3, N>, increment_grad: Option<&SVector<S, N>>) {
        let a = self.top_rows;
        for j in 0..N {
            self.top_rows[(EAST, j)] = a[(EAST, j)] + f[(EAST, YAW)] * a[(YAW, j)];
            self.top_rows[(NORTH, j)] = a[(NORTH, j)] + f[(NORTH, YAW)] * a[(YAW, j)];
        }
        for j in 3..N {
            for i in 0..3 {
                self.top_rows[(i, j)] += f[(i, j)];
            }
        }
        if let Some(g) = increment_grad {
            self.offset_row += g;
        }
    }
}

/// Apply the deferred covariance propagation; every measurement update starts with this.
pub(super) fn flush<'a, const N: usize, S: Real, M: Model>(
    ekf: &'a mut super::EkfSlot<N, S>,
    deferred: &mut Option<DeferredTransition<N, S, M>>,
) -> Result<Option<&'a mut Ekf<N, S>>> {
    let Some(ekf) = ekf.as_mut() else { return Ok(None) };
    if let Some(d) = deferred {
        d.apply(ekf)?;
        *deferred = None;
    }
    Ok(Some(ekf))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{Fused, Gyro, GyroEquivalent, Wheelspeed, WheelspeedEquivalent};
    use crate::rng::Rng;

    /// A batch of random steps (the gyro's yaw or the wheels', the track partial at a given turn
    /// or their own, the gyro's partials at its and the wheels' turn weighted or its own, some
    /// standing) composed from the basis gives the rows and the state that whole steps' `F` from
    /// the model's `Lin` arithmetic ([`step`], the Jacobian checks') give, with the weighted turn
    /// put in those two columns: the gradients are linear in the step's inputs for every model.
    fn basis_composes_as_whole_steps<M: Model, const N: usize>(seed: u64) {
        let mut rng = Rng::new(seed);
        for _ in 0..50 {
            let mut x = SVector::<f64, N>::zeros();
            x[YAW] = rng.uniform_in(-3.1, 3.1);
            for i in RADII..N {
                x[i] = rng.uniform_in(0.28, 0.34);
            }
            if let Some(i) = track_index::<M>() {
                x[i] = rng.uniform_in(1.4, 1.7);
            }
            if N > M::HEADING {
                x[M::HEADING] = rng.uniform_in(0.95, 1.05);
                x[M::HEADING + 1] = rng.uniform_in(-0.02, 0.02);
            }
            let track_m = rng.uniform_in(1.4, 1.7);
            let x_open = x;
            let mut deferred = DeferredTransition::<N, f64, M>::open(&x, track_m);
            // The same steps with every partial at the step's own turn, for the columns the
            // partials' turn does not touch.
            let mut plain = DeferredTransition::<N, f64, M>::open(&x, track_m);
            let mut reference = ReferenceTransition::<N, f64>::identity(M::WHEEL_OFFSET);
            let mut x_ref = x;
            for k in 0..DEFERRED_STEPS {
                let moved = k % 7 != 3;
                let base = if moved { rng.uniform_in(-0.01, 0.06) } else { 0.0 };
                let turn = WheelTurn {
                    left_rad: base * if moved { 1.0 + rng.uniform_in(-0.1, 0.1) } else { 0.0 },
                    right_rad: base,
                };
                let gyro =
                    (k % 3 != 0).then(|| GyroTurn { angle_rad: rng.uniform_in(-0.01, 0.01), bias_s: 1e-3 });
                let turned = (k % 2 == 0).then(|| rng.uniform_in(-0.01, 0.01));
                // The gyro's partials at its turn and the wheels' weighted (the fused filter's).
                let weight = (k % 4 < 2).then(|| rng.uniform_in(0.0, 1.0));
                let m = deferred.motion(&x, &turn, gyro.as_ref(), turned, weight);
                let (next, mid, _) = advance(&x, &m, M::WHEEL_OFFSET, moved, None);
                deferred.then_step(&m, mid, &SVector::zeros(), 0.0, (1, None, None));
                let m_plain = plain.motion(&x, &turn, gyro.as_ref(), turned, None);
                assert_eq!(advance(&x, &m_plain, M::WHEEL_OFFSET, moved, None).0, next);
                plain.then_step(&m_plain, mid, &SVector::zeros(), 0.0, (1, None, None));
                // The reference step, as the filter took it before the basis.
                let ds = model::travel::<M, N, _>(&x_ref, &turn);
                let (mut d_yaw, gyro_heading) =
                    model::yaw::<M, N, _>(&x_ref, &turn, gyro.as_ref(), track_m, turned);
                // With a weight `w`, the partials' turn is `t = w gyro + (1 - w) wheels`: the gyro
                // yaw's partial in `1/a` the raw angle that turns by `t` (`(t + (b/a) T) / (1/a)`),
                // and the offset's in the track `-t / tw`.
                let wheels = model::wheel_yaw::<M, N, _>(&x_ref, &turn, track_m, None).value;
                let partial = weight.filter(|_| gyro_heading).map(|w| w * d_yaw.value + (1.0 - w) * wheels);
                if let (Some(t), Some(g)) = (partial, gyro.as_ref()) {
                    d_yaw.grad[M::HEADING] = (t + g.bias_s * x_ref[M::HEADING + 1]) / x_ref[M::HEADING];
                }
                let increment = M::WHEEL_OFFSET.filter(|_| gyro_heading).map(|i| {
                    let at = partial.unwrap_or(d_yaw.value);
                    (i, model::wheel_yaw::<M, N, _>(&x_ref, &turn, track_m, Some(at)) - d_yaw)
                });
                let (next_ref, f) =
                    step(&x_ref, &ds, &d_yaw, increment.as_ref().map(|(i, d)| (*i, d)), moved);
                reference.then(&f, increment.as_ref().map(|(_, d)| &d.grad));
                assert_eq!(m.gyro_heading, gyro_heading);
                assert!((next - next_ref).amax() < 1e-12, "{}: {next} vs {next_ref}", M::NAME);
                (x, x_ref) = (next, next_ref);
            }
            let rows = deferred.rows(&x);
            assert_eq!(rows.map(f64::to_bits), deferred.rows(&x_open).map(f64::to_bits));
            // Only the columns of `1/a` and of the track depend on the partials' turn: every
            // other column is the plain batch's (the one `step`'s central differences check).
            let plain_rows = plain.rows(&x);
            for j in (0..N).filter(|&j| j != M::HEADING && Some(j) != track_index::<M>()) {
                assert_eq!(rows.column(j), plain_rows.column(j), "{} column {j}", M::NAME);
            }
            let top = rows.fixed_rows::<3>(0).into_owned();
            assert!(
                (top - reference.top_rows).amax() < 1e-12,
                "{}: {top} vs {}",
                M::NAME,
                reference.top_rows
            );
            if M::WHEEL_OFFSET.is_some() {
                let offset = rows.row(3).transpose();
                assert!((offset - reference.offset_row).amax() < 1e-12, "{}", M::NAME);
            }
        }
    }

    /// A batch kept by a snapshot applies before its next step as the original would, and after
    /// it (its basis built again) continues bit for bit.
    #[cfg(feature = "serde")]
    #[test]
    fn a_kept_batch_applies_and_continues_bit_for_bit() {
        let mut x =
            SVector::<f64, 9>::from_fn(|i, _| [1.0, 2.0, 0.3, 0.31, 0.309, 1.55, 1.01, 0.002, 0.01][i]);
        let mut a = DeferredTransition::<9, f64, Fused>::open(&x, 1.6);
        let step = |d: &mut DeferredTransition<9, f64, Fused>, x: &SVector<f64, 9>, k: f64| {
            let turn = WheelTurn { left_rad: 0.02 + 1e-4 * k, right_rad: 0.021 };
            let gyro = GyroTurn { angle_rad: 1e-3 * k, bias_s: 1e-3 };
            let m = d.motion(x, &turn, Some(&gyro), None, None);
            let (next, mid, _) = advance(x, &m, Fused::WHEEL_OFFSET, true, None);
            d.then_step(&m, mid, &SVector::from_element(1e-9), -1e-10, (1, None, None));
            next
        };
        for k in 0..5 {
            x = step(&mut a, &x, f64::from(k));
        }
        let mut buf = [0u8; 4096];
        let bytes = postcard::to_slice(&a, &mut buf).unwrap();
        let mut b: DeferredTransition<9, f64, Fused> = postcard::from_bytes(bytes).unwrap();
        assert!(b.values.is_none());
        assert_eq!(a.rows(&x).map(f64::to_bits), b.rows(&x).map(f64::to_bits));
        let (xa, xb) = (step(&mut a, &x, 5.0), step(&mut b, &x, 5.0));
        assert_eq!(xa.map(f64::to_bits), xb.map(f64::to_bits));
        assert_eq!(a.rows(&xa).map(f64::to_bits), b.rows(&xb).map(f64::to_bits));
    }

    /// The yaw noise a batch carries into position: with the pose's noise alone, a batch of
    /// single-sample steps gives the covariance of a time update per sample (the per-sample
    /// path, `DEFERRED_STEPS = 1`) to rounding, and one step of the samples summed (the filter's
    /// `PendingWheels`, with the spread of its yaw noise) to 2e-6 of the covariance's change over
    /// 64 samples (4e-3 without the spread).
    #[test]
    fn a_batch_carries_its_yaw_noise_as_a_step_per_sample_does() {
        type M = Wheelspeed;
        let tuning = Tuning::default();
        let mut x = SVector::<f64, 6>::from_fn(|i, _| [3.0, -2.0, 0.7, 0.31, 0.309, 1.55][i]);
        // No prior covariance to speak of: the summed step's own rows move a prior's yaw and
        // radii by the step's turn to first order (the yaw inputs' sums at the mid-step
        // heading), which is not what this checks.
        let p0 = SMatrix::<f64, 6, 6>::identity() * 1e-12;
        let (x0, track_m, dt) = (x, 1.6, 1e-3);
        // The pose's noise alone: what the other rows carry by their gradients is left out.
        let pose_noise = |dt: f64, ds: f64| {
            let mut q = process_noise::<M, 6, f64>(&tuning, dt, ds, false);
            q.fixed_rows_mut::<3>(RADII).fill(0.0);
            q
        };
        let mut per_sample = Ekf::new(x, p0).unwrap();
        let mut batch = DeferredTransition::<6, f64, M>::open(&x, track_m);
        // The summed step's inputs, as `PendingWheels` keeps them.
        let (mut turned, mut arc, mut spread) = (0.0, [0.0; 2], [0.0; 3]);
        let mut sum = WheelTurn { left_rad: 0.0, right_rad: 0.0 };
        for _ in 0..64 {
            // Even samples: the summed step's gradient rows are then the samples' own (uneven
            // ones move them by their unevenness, an approximation of the sum, not of the noise).
            let turn = WheelTurn { left_rad: 0.033 * 0.995, right_rad: 0.033 };
            let m = batch.motion(&x, &turn, None, None, None);
            let (next, mid, _) = advance(&x, &m, None, true, None);
            let q = pose_noise(dt, m.ds_m);
            batch.then_step(&m, mid, &q, 0.0, (1, None, None));
            let mut one = DeferredTransition::<6, f64, M>::open(&x, track_m);
            one.then_step(&m, mid, &q, 0.0, (1, None, None));
            per_sample.set_state_rows(&next, &[EAST, NORTH, YAW]).unwrap();
            one.apply(&mut per_sample).unwrap();
            let [w, w1, w2] = &mut spread;
            *w2 += 2.0 * m.ds_m * *w1 + m.ds_m * m.ds_m * *w;
            *w1 += m.ds_m * *w;
            *w += m.ds_m.abs();
            let a = turned + 0.5 * m.d_yaw_rad;
            arc[0] += m.ds_m * a;
            arc[1] += m.ds_m * a * a;
            turned += m.d_yaw_rad;
            sum.left_rad += turn.left_rad;
            sum.right_rad += turn.right_rad;
            x = next;
        }
        let mut batched = Ekf::new(x, p0).unwrap();
        batch.apply(&mut batched).unwrap();
        let scale = (per_sample.covariance() - p0).amax();
        let err = |e: &Ekf<6, f64>| (e.covariance() - per_sample.covariance()).amax() / scale;
        assert!(err(&batched) < 1e-12, "a batch of samples: {}", err(&batched));
        // One step of the samples summed, with and without the spread of their yaw noise.
        let summed = |spread: Option<[f64; 2]>| {
            let mut d = DeferredTransition::<6, f64, M>::open(&x0, track_m);
            let m = d.motion(&x0, &sum, None, None, None);
            let (next, mid, f_yaw) = advance(&x0, &m, None, true, Some(arc));
            assert!((next - x).amax() < 1e-7, "{}", (next - x).amax());
            let q = pose_noise(64.0 * dt, m.ds_m);
            d.then_step(&m, mid, &q, 0.0, (64, f_yaw, spread));
            let mut e = Ekf::new(next, p0).unwrap();
            d.apply(&mut e).unwrap();
            err(&e)
        };
        let moments = [spread[1] / spread[0], spread[2] / spread[0]];
        let (with, without) = (summed(Some(moments)), summed(None));
        assert!(with < 1e-5 && with < without / 1000.0, "summed: {with} with the spread, {without} without");
    }

    #[test]
    fn basis_composes_as_whole_steps_for_every_model() {
        basis_composes_as_whole_steps::<Wheelspeed, 6>(1);
        basis_composes_as_whole_steps::<WheelspeedEquivalent, 4>(2);
        basis_composes_as_whole_steps::<Gyro, 7>(3);
        basis_composes_as_whole_steps::<GyroEquivalent, 6>(4);
        basis_composes_as_whole_steps::<Fused, 9>(5);
    }
}
