//! A discrete extended Kalman filter over `N` states, with measurement updates of any size `M`.
//!
//! The filter holds the state estimate `x` and its covariance `P`; the models live elsewhere and
//! hand it their results: the propagated state with its Jacobian (paper eq. 32-35, here as the
//! discrete transition `F`), or an innovation with its measurement Jacobian `H` (eq. 28-31).
//! The update uses the Joseph form `P = (I - K H) P (I - K H)^T + K R K^T`, which keeps `P`
//! symmetric positive semi-definite under rounding; `P` is re-symmetrised after every step. In
//! `f32` (`Real::SINGLE`) the same form is evaluated in factors (`joseph_first`: no `N x N x N`
//! product, the upper triangle mirrored); `f64` keeps the dense products, bit for bit.
//! Every failure (non-finite input, a non-invertible innovation covariance) is an `Err` that
//! leaves the filter exactly as it was.

use nalgebra::{Cholesky, SMatrix, SVector};

use crate::error::{Error, Result};
use crate::real::Real;
#[cfg(feature = "alloc")]
use crate::smoother::tape::Tape;

/// The outcome of a measurement update.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
pub struct Update<const M: usize, S = f64> {
    /// Innovation `y - h(x)` as passed in.
    pub innovation: SVector<S, M>,
    /// Normalised innovation squared `y^T S^-1 y` (chi-square with `M` degrees of freedom when
    /// the filter is consistent).
    pub nis: S,
    /// False when the chi-square gate rejected the measurement (the state is then unchanged).
    pub accepted: bool,
}

/// Extended Kalman filter state: estimate and covariance. See the module docs.
///
/// `Clone`, not `Copy`, in every build: with the `alloc` feature it may own a smoother's tape
/// (boxed, so that a filter that records nothing, as in a service holding thousands, stays small),
/// and a feature must not take a trait away. [`Ekf::untaped`] copies the state and covariance.
#[derive(Clone, Debug, PartialEq)]
pub struct Ekf<const N: usize, S = f64> {
    state: SVector<S, N>,
    covariance: SMatrix<S, N, N>,
    /// What a fixed-interval smoother needs of every step (only while one records this filter).
    #[cfg(feature = "alloc")]
    pub(crate) tape: Option<alloc::boxed::Box<Tape<N, S>>>,
}

/// An EKF as its state and the upper triangle of `P`, row by row (`P` is exactly symmetric:
/// re-symmetrised after every step), without a smoother's tape.
#[cfg(feature = "serde")]
impl<const N: usize, S: Real + serde::Serialize> serde::Serialize for Ekf<N, S> {
    fn serialize<Z: serde::Serializer>(&self, s: Z) -> core::result::Result<Z::Ok, Z::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(N + N * (N + 1) / 2)?;
        for v in self.state.iter() {
            t.serialize_element(v)?;
        }
        for i in 0..N {
            for j in i..N {
                t.serialize_element(&self.covariance[(i, j)])?;
            }
        }
        t.end()
    }
}

#[cfg(feature = "serde")]
impl<'de, const N: usize, S: Real + serde::Deserialize<'de>> serde::Deserialize<'de> for Ekf<N, S> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> core::result::Result<Self, D::Error> {
        struct Visitor<const N: usize, S>(core::marker::PhantomData<S>);
        impl<'de, const N: usize, S: Real + serde::Deserialize<'de>> serde::de::Visitor<'de> for Visitor<N, S> {
            type Value = Ekf<N, S>;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "an EKF of {N} states: the state and the covariance's upper triangle")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> core::result::Result<Ekf<N, S>, A::Error> {
                let mut next = |at: usize| {
                    seq.next_element::<S>()?.ok_or_else(|| serde::de::Error::invalid_length(at, &self))
                };
                let mut state = SVector::<S, N>::zeros();
                let mut covariance = SMatrix::<S, N, N>::zeros();
                for i in 0..N {
                    state[i] = next(i)?;
                }
                // The filter relies on a finite state ([`Ekf::set_state_rows`]): a snapshot's
                // must be too.
                if !all_finite(&state) {
                    return Err(serde::de::Error::custom("a non-finite state"));
                }
                let mut at = N;
                for i in 0..N {
                    for j in i..N {
                        let v = next(at)?;
                        covariance[(i, j)] = v;
                        covariance[(j, i)] = v;
                        at += 1;
                    }
                }
                Ok(Ekf {
                    state,
                    covariance,
                    #[cfg(feature = "alloc")]
                    tape: None,
                })
            }
        }
        d.deserialize_tuple(N + N * (N + 1) / 2, Visitor::<N, S>(core::marker::PhantomData))
    }
}

/// (Not inlined: one unrolled copy for each size, not one for each call.)
#[inline(never)]
fn all_finite<const R: usize, const C: usize, S: Real>(m: &SMatrix<S, R, C>) -> bool {
    // Over the contiguous storage: nalgebra's matrix iterator (strides for views) was most of
    // the check's instructions where it was not unrolled (the same answer).
    finite(m.as_slice())
}

/// `v - v`: +0 for a finite `v`, NaN for an infinite or NaN one.
#[inline]
#[expect(clippy::eq_op, reason = "the difference itself is the test")]
fn zero_if_finite<S: Real>(v: S) -> S {
    v - v
}

/// Every value finite: `v - v` is +0 for a finite `v` and NaN for an infinite or NaN one, and a
/// sum of +0s is +0 while one NaN makes it NaN (the same answer as `is_finite` on each, without
/// a branch per value: four lanes the compiler can keep in vector registers).
#[inline]
fn finite<S: Real>(values: &[S]) -> bool {
    let mut lanes = [S::zero(); 4];
    let mut chunks = values.chunks_exact(4);
    for c in &mut chunks {
        for k in 0..4 {
            lanes[k] += zero_if_finite(c[k]);
        }
    }
    for (k, &v) in chunks.remainder().iter().enumerate() {
        lanes[k] += zero_if_finite(v);
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) == S::zero()
}

/// (Not inlined: one copy for its callers.)
#[inline(never)]
fn symmetrise<const N: usize, S: Real>(m: &mut SMatrix<S, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let mean = S::of(0.5) * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = mean;
            m[(j, i)] = mean;
        }
    }
}

/// The Joseph form `(I - K H) P (I - K H)^T + K R K^T` (eq. 31) without forming `I - K H` or
/// any `N x N x N` product, for the single-precision path: `A = (I - K H) P = P - K U^T` (with
/// `U = P H^T`, so `H P = U^T` as `P` is exactly symmetric), `B = A H^T`, and the result
/// `A - B K^T + (K R) K^T` computed for the upper triangle and mirrored, so exactly symmetric.
/// The same two congruence stages as the dense product (the error of the first is multiplied by
/// `(I - K H)^T` in the second), in `3 N^2 M / 2 + N M^2`-odd multiply-adds instead of about
/// `2 N^3`, and without copying `N x N` matrices about.
/// `joseph_first` makes `A`, `joseph_second` turns it into the result in place and says whether
/// that is finite (two functions, so that `A` is built where the result is kept: no copy).
fn joseph_first<const N: usize, const M: usize, S: Real>(
    p: &SMatrix<S, N, N>,
    ph_t: &SMatrix<S, N, M>,
    k: &SMatrix<S, N, M>,
) -> SMatrix<S, N, N> {
    SMatrix::<S, N, N>::from_fn(|i, j| {
        let mut v = p[(i, j)];
        for m in 0..M {
            v -= k[(i, m)] * ph_t[(j, m)];
        }
        v
    })
}

/// See [`joseph_first`].
fn joseph_second<const N: usize, const M: usize, S: Real>(
    a: &mut SMatrix<S, N, N>,
    h: &SMatrix<S, M, N>,
    k: &SMatrix<S, N, M>,
    noise: &SMatrix<S, M, M>,
) -> bool {
    #[expect(clippy::op_ref, reason = "by reference: `*a` would copy the N x N matrix")]
    let b = &*a * h.transpose(); // N x M
    let kr = k * noise; // N x M
    // In place: entry (i, j), i <= j, reads row i's upper part of `A` (not yet overwritten) and
    // writes the lower part's (j, i), which no later entry reads.
    // `probe` stays zero while every result is finite (as in `finite`).
    let mut probe = S::zero();
    for j in 0..N {
        for i in 0..=j {
            let mut v = a[(i, j)];
            for m in 0..M {
                v -= b[(i, m)] * k[(j, m)];
            }
            for m in 0..M {
                v += kr[(i, m)] * k[(j, m)];
            }
            probe += zero_if_finite(v);
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
    }
    probe == S::zero()
}

impl<const N: usize, S: Real> Ekf<N, S> {
    /// Smoother hook: a step that is not a measurement update is about to change the filter, and
    /// `link` is its Jacobian's effect on the tape's running product (see `smoother::tape`).
    #[cfg(feature = "alloc")]
    #[inline]
    fn record_motion(&mut self, link: impl FnOnce(&mut SMatrix<S, N, N>)) {
        if let Some(tape) = self.tape.as_mut() {
            tape.before_motion(&self.state, &self.covariance);
            link(&mut tape.link);
        }
    }

    /// Without the `alloc` feature nothing records.
    #[cfg(not(feature = "alloc"))]
    #[inline]
    #[expect(clippy::unused_self, reason = "the same call as with the smoother's tape")]
    fn record_motion(&mut self, _link: impl FnOnce(&mut SMatrix<S, N, N>)) {}

    /// A filter at `state` with `covariance` (symmetrised). Non-finite input is an error.
    pub fn new(state: SVector<S, N>, covariance: SMatrix<S, N, N>) -> Result<Self> {
        if !all_finite(&state) {
            return Err(Error::NonFinite { field: "initial state" });
        }
        if !all_finite(&covariance) || (0..N).any(|i| covariance[(i, i)] < S::zero()) {
            return Err(Error::NonFinite { field: "initial covariance" });
        }
        let mut covariance = covariance;
        symmetrise(&mut covariance);
        Ok(Self {
            state,
            covariance,
            #[cfg(feature = "alloc")]
            tape: None,
        })
    }

    /// This filter's state and covariance, without a smoother's tape (a copy that records nothing).
    #[must_use]
    pub fn untaped(&self) -> Self {
        Self {
            state: self.state,
            covariance: self.covariance,
            #[cfg(feature = "alloc")]
            tape: None,
        }
    }

    /// The state estimate `x`.
    pub fn state(&self) -> &SVector<S, N> {
        &self.state
    }

    /// The state covariance `P`.
    pub fn covariance(&self) -> &SMatrix<S, N, N> {
        &self.covariance
    }

    /// Overwrite the state without touching the covariance (the mean of a time update whose
    /// covariance part is applied later, see `predict_rows`).
    pub fn set_state(&mut self, state: &SVector<S, N>) -> Result<()> {
        if !all_finite(state) {
            return Err(Error::NonFinite { field: "state" });
        }
        self.record_motion(|_| {});
        self.state = *state;
        Ok(())
    }

    /// [`Ekf::set_state`] for a `state` that differs from the current one only in `rows`: only
    /// those are checked (the rest is the current state's, finite: every way in checks it).
    #[inline]
    pub fn set_state_rows<const K: usize>(&mut self, state: &SVector<S, N>, rows: &[usize; K]) -> Result<()> {
        debug_assert!((0..N).all(|i| rows.contains(&i) || state[i] == self.state[i]));
        // As in `finite`.
        let mut sum = S::zero();
        for &i in rows {
            sum += zero_if_finite(state[i]);
        }
        if sum != S::zero() {
            return Err(Error::NonFinite { field: "state" });
        }
        self.record_motion(|_| {});
        self.state = *state;
        Ok(())
    }

    /// Overwrite part of the state without touching the covariance (e.g. wrapping an angle).
    pub fn set_state_element(&mut self, index: usize, value: S) -> Result<()> {
        if !value.is_finite() {
            return Err(Error::NonFinite { field: "state element" });
        }
        self.record_motion(|_| {});
        if let Some(x) = self.state.get_mut(index) {
            *x = value;
        }
        Ok(())
    }

    /// Replace the covariance of the states `indices` by `variance` on the diagonal, with their
    /// correlations removed: used to re-acquire after the gate has rejected GNSS for too long.
    #[inline(never)]
    pub fn reset_block(&mut self, indices: &[usize], variance: S) -> Result<()> {
        if !(variance.is_finite() && variance >= S::zero()) {
            return Err(Error::OutOfRange { field: "reset variance", value: variance.to_f64() });
        }
        // The reset states' errors become new, independent ones: rows of the Jacobian vanish.
        self.record_motion(|link| {
            for &i in indices.iter().filter(|&&i| i < N) {
                link.row_mut(i).fill(S::zero());
            }
        });
        for &i in indices.iter().filter(|&&i| i < N) {
            for j in 0..N {
                self.covariance[(i, j)] = S::zero();
                self.covariance[(j, i)] = S::zero();
            }
            self.covariance[(i, i)] = variance;
        }
        Ok(())
    }

    /// Take the states `from..N` (their mean and covariance block) back from an earlier copy of
    /// this filter, with their correlations to the other states removed: what was learnt since
    /// about those states is forgotten.
    pub fn restore_tail(&mut self, earlier: &Self, from: usize) {
        for i in from..N {
            self.state[i] = earlier.state[i];
            for j in 0..N {
                let p = if j >= from { earlier.covariance[(i, j)] } else { S::zero() };
                self.covariance[(i, j)] = p;
                self.covariance[(j, i)] = p;
            }
        }
    }

    /// Re-express the filter in other coordinates: `x = new_state`, `P = J P J^T` with `J` the
    /// Jacobian of the change of coordinates (e.g. moving the ENU frame's origin).
    pub fn transform(&mut self, new_state: &SVector<S, N>, jacobian: &SMatrix<S, N, N>) -> Result<()> {
        if !all_finite(new_state) || !all_finite(jacobian) {
            return Err(Error::NonFinite { field: "change of coordinates" });
        }
        let mut p = jacobian * self.covariance * jacobian.transpose();
        symmetrise(&mut p);
        if !all_finite(&p) {
            return Err(Error::Numerical { step: "change of coordinates" });
        }
        self.record_motion(|link| *link = jacobian * *link);
        self.state = *new_state;
        self.covariance = p;
        Ok(())
    }

    /// Add `variance` along `direction`, `P += variance d d^T`: uncertainty added to one
    /// combination of states (e.g. both radii together) while every other is kept.
    pub fn inflate(&mut self, direction: &SVector<S, N>, variance: S) -> Result<()> {
        if !(variance.is_finite() && variance >= S::zero() && all_finite(direction)) {
            return Err(Error::OutOfRange { field: "inflation variance", value: variance.to_f64() });
        }
        self.record_motion(|_| {});
        self.covariance += direction * direction.transpose() * variance;
        symmetrise(&mut self.covariance);
        Ok(())
    }

    /// Time update: `x = next_state`, `P = F P F^T + Q` (paper eq. 32-35 in discrete form).
    pub fn predict(
        &mut self,
        next_state: &SVector<S, N>,
        transition: &SMatrix<S, N, N>,
        process_noise: &SMatrix<S, N, N>,
    ) -> Result<()> {
        if !all_finite(next_state) || !all_finite(transition) || !all_finite(process_noise) {
            return Err(Error::NonFinite { field: "prediction" });
        }
        let mut p = transition * self.covariance * transition.transpose() + process_noise;
        symmetrise(&mut p);
        if !all_finite(&p) {
            return Err(Error::Numerical { step: "covariance prediction" });
        }
        self.record_motion(|link| *link = transition * *link);
        self.state = *next_state;
        self.covariance = p;
        Ok(())
    }

    /// Time update for a transition that is the identity except in the `K` rows `rows` (the
    /// navigation filters' case: only east, north and yaw, and in the fused layout the
    /// wheel-heading offset, depend on other states), with a diagonal `Q` plus, optionally, one
    /// covariance `(i, j, q_ij)` between two states' noise. Gives the same result as
    /// [`Ekf::predict`] at a fraction of the cost: with `F_s` those rows and `A = F_s P`,
    /// `P_ss = A F_s^T`, `P_sr = A_r`, `P_rr` unchanged. `rows` must be distinct and below `N`.
    pub fn predict_rows<const K: usize>(
        &mut self,
        next_state: &SVector<S, N>,
        rows: &[usize; K],
        transition_rows: &SMatrix<S, K, N>,
        process_noise_diagonal: &SVector<S, N>,
        process_noise_covariance: Option<(usize, usize, S)>,
    ) -> Result<()> {
        let distinct = rows.iter().enumerate().all(|(a, &i)| i < N && !rows[..a].contains(&i));
        if !distinct {
            return Err(Error::InvalidConfig {
                field: "predict_rows",
                reason: "rows must be distinct states",
            });
        }
        if !all_finite(next_state) {
            return Err(Error::NonFinite { field: "prediction" });
        }
        self.predict_rows_here(rows, transition_rows, process_noise_diagonal, process_noise_covariance)?;
        self.state = *next_state;
        Ok(())
    }

    /// [`Ekf::predict_rows`] with the state where it is (`next_state` the state itself, which is
    /// finite: every way of setting it checks that) and `rows` known to be distinct states (the
    /// covariance batch's constant rows): its covariance, the transition rows and the noise
    /// checked, without checking the state again or copying it onto itself. `predict_rows` is
    /// its checks of the rows and the state, this, then the new state.
    pub(crate) fn predict_rows_here<const K: usize>(
        &mut self,
        rows: &[usize; K],
        transition_rows: &SMatrix<S, K, N>,
        process_noise_diagonal: &SVector<S, N>,
        process_noise_covariance: Option<(usize, usize, S)>,
    ) -> Result<()> {
        debug_assert!(rows.iter().enumerate().all(|(a, &i)| i < N && !rows[..a].contains(&i)));
        if !all_finite(transition_rows) || !all_finite(process_noise_diagonal) {
            return Err(Error::NonFinite { field: "prediction" });
        }
        #[expect(clippy::op_ref, reason = "by reference: the value would copy P")]
        let a = transition_rows * &self.covariance; // K x N
        let block = a * transition_rows.transpose(); // K x K
        // Only the rows `rows` and their columns change, and `P` is exactly symmetric before
        // (re-symmetrised after every step): writing those, then the noise, and symmetrising the
        // block gives what re-symmetrising the whole `P` would, bit for bit.
        let mut p = self.covariance;
        for (s, &i) in rows.iter().enumerate() {
            for j in 0..N {
                p[(i, j)] = a[(s, j)];
                p[(j, i)] = a[(s, j)];
            }
        }
        for (s, &i) in rows.iter().enumerate() {
            for (t, &j) in rows.iter().enumerate() {
                p[(i, j)] = block[(s, t)];
            }
        }
        for i in 0..N {
            p[(i, i)] += process_noise_diagonal[i];
        }
        if let Some((i, j, q)) = process_noise_covariance.filter(|&(i, j, _)| i < N && j < N && i != j) {
            if !q.is_finite() {
                return Err(Error::NonFinite { field: "prediction" });
            }
            p[(i, j)] += q;
            p[(j, i)] += q;
        }
        for (s, &i) in rows.iter().enumerate() {
            for &j in &rows[s + 1..] {
                let mean = S::of(0.5) * (p[(i, j)] + p[(j, i)]);
                p[(i, j)] = mean;
                p[(j, i)] = mean;
            }
        }
        // The rest of `P` was finite before and only its diagonal gained (finite) noise.
        // Row `i` is column `i` (both written from `a`, the block symmetrised), contiguous.
        let changed_finite = rows.iter().all(|&i| finite(p.column(i).as_slice()));
        if !changed_finite || !(0..N).all(|i| p[(i, i)].is_finite()) {
            return Err(Error::Numerical { step: "covariance prediction" });
        }
        self.record_motion(|link| {
            let moved = transition_rows * *link;
            for (s, &i) in rows.iter().enumerate() {
                link.row_mut(i).copy_from(&moved.row(s));
            }
        });
        self.covariance = p;
        Ok(())
    }

    /// Add `v` to `P` at `(i, j)` and `(j, i)` (once on the diagonal) for each `(i, j, v)`: noise
    /// terms that are not on the diagonal nor the one cross term of [`Self::predict_rows_here`]
    /// (a covariance batch's, `filter::transition`). `P` stays exactly symmetric.
    pub(crate) fn add_covariance(&mut self, terms: &[(usize, usize, S)]) -> Result<()> {
        if terms.iter().any(|&(i, j, v)| i >= N || j >= N || !v.is_finite()) {
            return Err(Error::NonFinite { field: "prediction" });
        }
        for &(i, j, v) in terms {
            self.covariance[(i, j)] += v;
            if i != j {
                self.covariance[(j, i)] += v;
            }
        }
        Ok(())
    }

    /// The NIS `y^T S^-1 y` a measurement would have, without applying it.
    pub fn nis<const M: usize>(
        &self,
        innovation: &SVector<S, M>,
        jacobian: &SMatrix<S, M, N>,
        noise: &SMatrix<S, M, M>,
    ) -> Result<S> {
        if !all_finite(innovation) || !all_finite(jacobian) || !all_finite(noise) {
            return Err(Error::NonFinite { field: "measurement" });
        }
        let mut s = jacobian * self.covariance * jacobian.transpose() + noise;
        symmetrise(&mut s);
        let chol = Cholesky::new(s).ok_or(Error::Numerical { step: "innovation covariance" })?;
        Ok(innovation.dot(&chol.solve(innovation)))
    }

    /// Measurement update with innovation `y - h(x)`, Jacobian `H` and noise covariance `R`
    /// (paper eq. 28-31, Joseph form). With `gate = Some(g)`, a measurement whose NIS exceeds `g`
    /// is rejected: the result says so and the filter is unchanged.
    pub fn update<const M: usize>(
        &mut self,
        innovation: &SVector<S, M>,
        jacobian: &SMatrix<S, M, N>,
        noise: &SMatrix<S, M, M>,
        gate: Option<S>,
    ) -> Result<Update<M, S>> {
        if !all_finite(innovation) || !all_finite(jacobian) || !all_finite(noise) {
            return Err(Error::NonFinite { field: "measurement" });
        }
        let h = jacobian;
        let p = &self.covariance;
        let ph_t = p * h.transpose(); // N x M
        let mut s = h * ph_t + noise; // innovation covariance, M x M
        symmetrise(&mut s);
        let chol = Cholesky::new(s).ok_or(Error::Numerical { step: "innovation covariance" })?;
        let nis = innovation.dot(&chol.solve(innovation));
        if !nis.is_finite() {
            return Err(Error::Numerical { step: "innovation covariance" });
        }
        if gate.is_some_and(|g| nis > g) {
            return Ok(Update { innovation: *innovation, nis, accepted: false });
        }
        // K = P H^T S^-1, computed as (S^-1 H P)^T since S and P are symmetric (eq. 29).
        let k = chol.solve(&ph_t.transpose()).transpose(); // N x M
        let state = self.state + k * innovation; // eq. 30
        // (Assigned in each branch, not returned as a pair: that would copy the matrix.)
        let mut p_new;
        let finite;
        if S::SINGLE {
            // f32: the same Joseph form in O(N^2 M) (`joseph_first`); f64 keeps its products.
            p_new = joseph_first(p, &ph_t, &k);
            finite = joseph_second(&mut p_new, h, &k, noise);
        } else {
            let i_kh = SMatrix::<S, N, N>::identity() - k * h;
            p_new = i_kh * p * i_kh.transpose() + k * noise * k.transpose(); // eq. 31, Joseph
            symmetrise(&mut p_new);
            finite = all_finite(&p_new);
        }
        if !finite || !all_finite(&state) {
            return Err(Error::Numerical { step: "measurement update" });
        }
        #[cfg(feature = "alloc")]
        if let Some(tape) = self.tape.as_mut() {
            tape.before_update(&self.state, &self.covariance);
        }
        self.state = state;
        self.covariance = p_new;
        Ok(Update { innovation: *innovation, nis, accepted: true })
    }
}

#[cfg(test)]
mod tests {
    /// The branchless check answers as `is_finite` on every value, at every length and place.
    #[test]
    fn finite_is_every_value_finite() {
        let odd = [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN];
        let plain = [0.0, -0.0, 1.5, -2.0, f64::MAX, -f64::MAX, f64::MIN_POSITIVE, 5e-324];
        let plain_single = [0.0, -0.0, 1.5, -2.0, f32::MAX, -f32::MAX, f32::MIN_POSITIVE, 1e-45];
        for len in 0..11 {
            let values: [f64; 10] = core::array::from_fn(|i| plain[i % plain.len()]);
            let singles: [f32; 10] = core::array::from_fn(|i| plain_single[i % plain_single.len()]);
            assert!(super::finite(&values[..len]) && super::finite(&singles[..len]));
            for at in 0..len {
                for &v in &odd {
                    let (mut bad, mut bad_single) = (values, singles);
                    (bad[at], bad_single[at]) = (v, v as f32);
                    assert!(!super::finite(&bad[..len]), "{bad:?}");
                    assert!(!super::finite(&bad_single[..len]), "{bad_single:?}");
                }
            }
        }
    }

    use super::*;
    use nalgebra::{Matrix1, Matrix2, Matrix5, RowVector2, Vector1, Vector2, Vector5};

    /// Each test is a function generic over the scalar, run once in `f64` and once in `f32`.
    macro_rules! for_both_scalars {
        ($($name:ident),* $(,)?) => {
            mod f64_runs { $(#[test] fn $name() { super::$name::<f64>(); })* }
            mod f32_runs { $(#[test] fn $name() { super::$name::<f32>(); })* }
        };
    }
    for_both_scalars!(
        scalar_update_matches_closed_form,
        gate_rejects_without_touching_state,
        singular_innovation_covariance_is_an_error_not_a_panic,
        sparse_predict_matches_dense,
        predict_propagates_covariance,
        long_random_run_stays_symmetric_positive_definite,
        factored_joseph_is_the_dense_one,
    );

    /// A tolerance for values of order one: `1e-12` in `f64`, a few `f32` ulps in `f32`.
    fn tolerance<S: Real>() -> S {
        S::of(1e-12).max(S::of(2e-6))
    }

    fn v<S: Real>(value: f64) -> S {
        S::of(value)
    }

    fn scalar_update_matches_closed_form<S: Real>() {
        let mut ekf = Ekf::new(Vector1::new(v::<S>(1.0)), Matrix1::new(v(4.0))).unwrap();
        let u =
            ekf.update(&Vector1::new(v(2.0)), &Matrix1::new(v(1.0)), &Matrix1::new(v(1.0)), None).unwrap();
        // K = 4 / 5; x = 1 + 0.8 * 2; P = 4 * 1 / 5.
        assert!((ekf.state()[0] - v(2.6)).abs() < tolerance());
        assert!((ekf.covariance()[(0, 0)] - v(0.8)).abs() < tolerance());
        assert!((u.nis - v(4.0 / 5.0)).abs() < tolerance() && u.accepted);
    }

    fn gate_rejects_without_touching_state<S: Real>() {
        let mut ekf = Ekf::<2, S>::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let before = ekf.untaped();
        let u = ekf
            .update(
                &Vector1::new(v(100.0)),
                &RowVector2::new(v(1.0), v(0.0)),
                &Matrix1::new(v(1.0)),
                Some(v(10.0)),
            )
            .unwrap();
        assert!(!u.accepted && u.nis > v(10.0));
        assert_eq!(ekf, before);
    }

    fn singular_innovation_covariance_is_an_error_not_a_panic<S: Real>() {
        let mut ekf = Ekf::<2, S>::new(Vector2::zeros(), Matrix2::zeros()).unwrap();
        let before = ekf.untaped();
        let h = RowVector2::new(v(1.0), v(0.0));
        let r = ekf.update(&Vector1::new(v(1.0)), &h, &Matrix1::new(v(0.0)), None);
        assert!(matches!(r, Err(Error::Numerical { .. })));
        assert_eq!(ekf, before);
        let nan = ekf.update(&Vector1::new(v(f64::NAN)), &h, &Matrix1::new(v(1.0)), None);
        assert!(matches!(nan, Err(Error::NonFinite { .. })));
        assert_eq!(ekf, before);
    }

    fn sparse_predict_matches_dense<S: Real>() {
        let l = Matrix5::<S>::from_fn(|i, j| {
            v(((i * 7 + j * 3) % 5) as f64 * 0.1 + if i == j { 1.0 } else { 0.0 })
        });
        let p0 = l * l.transpose();
        let mut f = Matrix5::<S>::identity();
        f[(0, 2)] = v(-0.3);
        f[(1, 2)] = v(0.7);
        f[(0, 3)] = v(0.01);
        f[(2, 4)] = v(-0.02);
        let q = Vector5::new(v(1e-3), v(1e-3), v(2e-4), v(1e-9), v(1e-9));
        let x = Vector5::new(v(1.0), v(2.0), v(0.3), v(0.31), v(0.32));
        let mut dense = Ekf::new(Vector5::zeros(), p0).unwrap();
        dense.predict(&x, &f, &Matrix5::from_diagonal(&q)).unwrap();
        let mut sparse = Ekf::new(Vector5::zeros(), p0).unwrap();
        let top: SMatrix<S, 3, 5> = f.fixed_rows::<3>(0).into_owned();
        sparse.predict_rows(&x, &[0, 1, 2], &top, &q, None).unwrap();
        assert!((dense.covariance() - sparse.covariance()).norm() < tolerance());
        assert_eq!(dense.state(), sparse.state());
        // Rows anywhere (the fused layout's offset is the last state), with a noise covariance.
        f[(4, 3)] = v(0.2);
        f[(4, 0)] = v(0.0);
        let mut q_full = Matrix5::from_diagonal(&q);
        q_full[(2, 4)] = v(-5e-5);
        q_full[(4, 2)] = v(-5e-5);
        let mut dense = Ekf::new(Vector5::zeros(), p0).unwrap();
        dense.predict(&x, &f, &q_full).unwrap();
        let mut sparse = Ekf::new(Vector5::zeros(), p0).unwrap();
        let mut rows = SMatrix::<S, 4, 5>::zeros();
        for (s, i) in [0, 1, 2, 4].into_iter().enumerate() {
            rows.set_row(s, &f.row(i));
        }
        sparse.predict_rows(&x, &[0, 1, 2, 4], &rows, &q, Some((2, 4, v(-5e-5)))).unwrap();
        assert!((dense.covariance() - sparse.covariance()).norm() < tolerance());
        let twice = sparse.predict_rows(&x, &[0, 0, 2, 4], &rows, &q, None);
        assert!(matches!(twice, Err(Error::InvalidConfig { .. })));
    }

    /// `joseph_first` and `joseph_second` (the f32 path of `update`) against the dense Joseph form in f64, on
    /// random SPD covariances and gains, for one and two measurement rows.
    fn factored_joseph_is_the_dense_one<S: Real>() {
        fn case<const M: usize, S: Real>(rng: &mut crate::rng::Rng) {
            let l = SMatrix::<f64, 9, 9>::from_fn(|i, j| rng.normal() + if i == j { 3.0 } else { 0.0 });
            let p64 = l * l.transpose();
            let h64 =
                SMatrix::<f64, M, 9>::from_fn(|_, _| if rng.normal() > 0.5 { 0.0 } else { rng.normal() });
            let r64 = SMatrix::<f64, M, M>::from_diagonal_element(0.1 + rng.normal().abs());
            let k64 = SMatrix::<f64, 9, M>::from_fn(|_, _| 0.3 * rng.normal());
            let i_kh = SMatrix::<f64, 9, 9>::identity() - k64 * h64;
            let dense = i_kh * p64 * i_kh.transpose() + k64 * r64 * k64.transpose();
            let (p, h, r, k) = (p64.map(S::of), h64.map(S::of), r64.map(S::of), k64.map(S::of));
            let mut factored = joseph_first(&p, &(p * h.transpose()), &k);
            let finite = joseph_second(&mut factored, &h, &k, &r);
            assert!(finite);
            assert_eq!(factored, factored.transpose());
            let error = (factored.map(S::to_f64) - dense).norm() / dense.norm();
            assert!(error < 1e-6_f64.max(S::of(1e-12).to_f64()), "relative error {error}");
        }
        let mut rng = crate::rng::Rng::new(11);
        for _ in 0..50 {
            case::<1, S>(&mut rng);
            case::<2, S>(&mut rng);
        }
        let nan = SMatrix::<S, 2, 2>::from_element(S::of(f64::NAN));
        let i = SMatrix::<S, 2, 2>::identity();
        assert!(!joseph_second(&mut joseph_first(&i, &i, &i), &i, &nan, &i));
    }

    fn predict_propagates_covariance<S: Real>() {
        let mut ekf = Ekf::new(Vector2::new(v::<S>(0.0), v(1.0)), Matrix2::identity()).unwrap();
        let f = Matrix2::new(v(1.0), v(0.5), v(0.0), v(1.0));
        ekf.predict(&Vector2::new(v(0.5), v(1.0)), &f, &Matrix2::from_diagonal_element(v(0.1))).unwrap();
        let expected = f * f.transpose() + Matrix2::from_diagonal_element(v(0.1));
        assert!((ekf.covariance() - expected).norm() < tolerance());
    }

    /// A navigation-like filter (position, yaw, two slowly varying parameters) over 20,000
    /// steps of random motion and precise position fixes: the Joseph form keeps `P` exactly
    /// symmetric and positive definite in either scalar, with no floor or repair.
    fn long_random_run_stays_symmetric_positive_definite<S: Real>() {
        let mut rng = crate::rng::Rng::new(7);
        let x0 = Vector5::new(v(0.0), v(0.0), v(0.0), v(0.3), v(0.3));
        let p0 = Matrix5::from_diagonal(&Vector5::new(v(1e2), v(1e2), v(1.0), v(1e-4), v(1e-4)));
        let mut ekf = Ekf::<5, S>::new(x0, p0).unwrap();
        let q = Vector5::new(v(1e-6), v(1e-6), v(1e-7), v(1e-12), v(1e-12));
        for k in 0..20_000 {
            let x = *ekf.state();
            let (dt, w_right, w_left) = (v::<S>(1e-3), v::<S>(30.0 + 5.0 * rng.normal()), v::<S>(30.0));
            let speed = (w_right * x[3] + w_left * x[4]) * v(0.5);
            let (sin, cos) = crate::real::sin_cos(x[2]);
            let mut rows = SMatrix::<S, 3, 5>::zeros();
            rows[(0, 0)] = v(1.0);
            rows[(1, 1)] = v(1.0);
            rows[(2, 2)] = v(1.0);
            rows[(0, 2)] = -speed * sin * dt;
            rows[(1, 2)] = speed * cos * dt;
            rows[(0, 3)] = w_right * cos * dt * v(0.5);
            rows[(0, 4)] = w_left * cos * dt * v(0.5);
            rows[(1, 3)] = w_right * sin * dt * v(0.5);
            rows[(1, 4)] = w_left * sin * dt * v(0.5);
            rows[(2, 3)] = w_right * dt / v(1.5);
            rows[(2, 4)] = -w_left * dt / v(1.5);
            let mut next = x;
            next[0] += speed * cos * dt;
            next[1] += speed * sin * dt;
            next[2] += (w_right * x[3] - w_left * x[4]) * dt / v(1.5);
            ekf.predict_rows(&next, &[0, 1, 2], &rows, &q, None).unwrap();
            if k % 100 == 0 {
                let h = SMatrix::<S, 2, 5>::from_fn(|i, j| if i == j { v(1.0) } else { v(0.0) });
                let y = Vector2::new(v(0.02 * rng.normal()), v(0.02 * rng.normal()));
                let noise = Matrix2::from_diagonal_element(v(4e-4));
                ekf.update(&y, &h, &noise, None).unwrap();
                let p = ekf.covariance();
                assert_eq!(*p, p.transpose());
                assert!(Cholesky::new(*p).is_some(), "P not positive definite at step {k}");
            }
        }
    }
}
