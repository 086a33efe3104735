//! A discrete extended Kalman filter over `N` states, with measurement updates of any size `M`.
//!
//! The filter holds the state estimate `x` and its covariance `P`; the models live elsewhere and
//! hand it their results: the propagated state with its Jacobian (paper eq. 32-35, here as the
//! discrete transition `F`), or an innovation with its measurement Jacobian `H` (eq. 28-31).
//! The update uses the Joseph form `P = (I - K H) P (I - K H)^T + K R K^T`, which keeps `P`
//! symmetric positive semi-definite under rounding; `P` is re-symmetrised after every step.
//! Every failure (non-finite input, a non-invertible innovation covariance) is an `Err` that
//! leaves the filter exactly as it was.

use nalgebra::{Cholesky, SMatrix, SVector};

use crate::error::{Error, Result};
#[cfg(feature = "alloc")]
use crate::smoother::tape::Tape;

/// The outcome of a measurement update.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Update<const M: usize> {
    /// Innovation `y - h(x)` as passed in.
    pub innovation: SVector<f64, M>,
    /// Normalised innovation squared `y^T S^-1 y` (chi-square with `M` degrees of freedom when
    /// the filter is consistent).
    pub nis: f64,
    /// False when the chi-square gate rejected the measurement (the state is then unchanged).
    pub accepted: bool,
}

/// Extended Kalman filter state: estimate and covariance. See the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ekf<const N: usize> {
    state: SVector<f64, N>,
    covariance: SMatrix<f64, N, N>,
    /// What a fixed-interval smoother needs of every step (only while one records this filter).
    #[cfg(feature = "alloc")]
    pub(crate) tape: Option<Tape<N>>,
}

/// An EKF as its state and the upper triangle of `P`, row by row (`P` is exactly symmetric:
/// re-symmetrised after every step), without a smoother's tape.
#[cfg(feature = "serde")]
impl<const N: usize> serde::Serialize for Ekf<N> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> core::result::Result<S::Ok, S::Error> {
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
impl<'de, const N: usize> serde::Deserialize<'de> for Ekf<N> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> core::result::Result<Self, D::Error> {
        struct Visitor<const N: usize>;
        impl<'de, const N: usize> serde::de::Visitor<'de> for Visitor<N> {
            type Value = Ekf<N>;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "an EKF of {N} states: the state and the covariance's upper triangle")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> core::result::Result<Ekf<N>, A::Error> {
                let mut next = |at: usize| {
                    seq.next_element::<f64>()?.ok_or_else(|| serde::de::Error::invalid_length(at, &self))
                };
                let mut state = SVector::<f64, N>::zeros();
                let mut covariance = SMatrix::<f64, N, N>::zeros();
                for i in 0..N {
                    state[i] = next(i)?;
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
        d.deserialize_tuple(N + N * (N + 1) / 2, Visitor::<N>)
    }
}

fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

fn symmetrise<const N: usize>(m: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let mean = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = mean;
            m[(j, i)] = mean;
        }
    }
}

impl<const N: usize> Ekf<N> {
    /// Smoother hook: a step that is not a measurement update is about to change the filter, and
    /// `link` is its Jacobian's effect on the tape's running product (see `smoother::tape`).
    #[cfg(feature = "alloc")]
    #[inline]
    fn record_motion(&mut self, link: impl FnOnce(&mut SMatrix<f64, N, N>)) {
        if let Some(tape) = self.tape.as_mut() {
            tape.before_motion(&self.state, &self.covariance);
            link(&mut tape.link);
        }
    }

    /// Without the `alloc` feature nothing records.
    #[cfg(not(feature = "alloc"))]
    #[inline]
    #[expect(clippy::unused_self, reason = "the same call as with the smoother's tape")]
    fn record_motion(&mut self, _link: impl FnOnce(&mut SMatrix<f64, N, N>)) {}

    /// A filter at `state` with `covariance` (symmetrised). Non-finite input is an error.
    pub fn new(state: SVector<f64, N>, covariance: SMatrix<f64, N, N>) -> Result<Self> {
        if !all_finite(&state) {
            return Err(Error::NonFinite { field: "initial state" });
        }
        if !all_finite(&covariance) || (0..N).any(|i| covariance[(i, i)] < 0.0) {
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

    /// The state estimate `x`.
    pub fn state(&self) -> &SVector<f64, N> {
        &self.state
    }

    /// The state covariance `P`.
    pub fn covariance(&self) -> &SMatrix<f64, N, N> {
        &self.covariance
    }

    /// Overwrite the state without touching the covariance (the mean of a time update whose
    /// covariance part is applied later, see `predict_rows`).
    pub fn set_state(&mut self, state: &SVector<f64, N>) -> Result<()> {
        if !all_finite(state) {
            return Err(Error::NonFinite { field: "state" });
        }
        self.record_motion(|_| {});
        self.state = *state;
        Ok(())
    }

    /// Overwrite part of the state without touching the covariance (e.g. wrapping an angle).
    pub fn set_state_element(&mut self, index: usize, value: f64) -> Result<()> {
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
    pub fn reset_block(&mut self, indices: &[usize], variance: f64) -> Result<()> {
        if !(variance.is_finite() && variance >= 0.0) {
            return Err(Error::OutOfRange { field: "reset variance", value: variance });
        }
        // The reset states' errors become new, independent ones: rows of the Jacobian vanish.
        self.record_motion(|link| {
            for &i in indices.iter().filter(|&&i| i < N) {
                link.row_mut(i).fill(0.0);
            }
        });
        for &i in indices.iter().filter(|&&i| i < N) {
            for j in 0..N {
                self.covariance[(i, j)] = 0.0;
                self.covariance[(j, i)] = 0.0;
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
                let p = if j >= from { earlier.covariance[(i, j)] } else { 0.0 };
                self.covariance[(i, j)] = p;
                self.covariance[(j, i)] = p;
            }
        }
    }

    /// Re-express the filter in other coordinates: `x = new_state`, `P = J P J^T` with `J` the
    /// Jacobian of the change of coordinates (e.g. moving the ENU frame's origin).
    pub fn transform(&mut self, new_state: &SVector<f64, N>, jacobian: &SMatrix<f64, N, N>) -> Result<()> {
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
    pub fn inflate(&mut self, direction: &SVector<f64, N>, variance: f64) -> Result<()> {
        if !(variance.is_finite() && variance >= 0.0 && all_finite(direction)) {
            return Err(Error::OutOfRange { field: "inflation variance", value: variance });
        }
        self.record_motion(|_| {});
        self.covariance += direction * direction.transpose() * variance;
        symmetrise(&mut self.covariance);
        Ok(())
    }

    /// Time update: `x = next_state`, `P = F P F^T + Q` (paper eq. 32-35 in discrete form).
    pub fn predict(
        &mut self,
        next_state: &SVector<f64, N>,
        transition: &SMatrix<f64, N, N>,
        process_noise: &SMatrix<f64, N, N>,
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
        next_state: &SVector<f64, N>,
        rows: &[usize; K],
        transition_rows: &SMatrix<f64, K, N>,
        process_noise_diagonal: &SVector<f64, N>,
        process_noise_covariance: Option<(usize, usize, f64)>,
    ) -> Result<()> {
        let distinct = rows.iter().enumerate().all(|(a, &i)| i < N && !rows[..a].contains(&i));
        if !distinct {
            return Err(Error::InvalidConfig {
                field: "predict_rows",
                reason: "rows must be distinct states",
            });
        }
        if !all_finite(next_state) || !all_finite(transition_rows) || !all_finite(process_noise_diagonal) {
            return Err(Error::NonFinite { field: "prediction" });
        }
        let a = transition_rows * self.covariance; // K x N
        let block = a * transition_rows.transpose(); // K x K
        let slot = |j: usize| rows.iter().position(|&i| i == j);
        let mut p = self.covariance;
        for (s, &i) in rows.iter().enumerate() {
            for j in 0..N {
                let v = match slot(j) {
                    Some(t) => block[(s, t)],
                    None => a[(s, j)],
                };
                p[(i, j)] = v;
                p[(j, i)] = v;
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
        symmetrise(&mut p);
        if !all_finite(&p) {
            return Err(Error::Numerical { step: "covariance prediction" });
        }
        self.record_motion(|link| {
            let moved = transition_rows * *link;
            for (s, &i) in rows.iter().enumerate() {
                link.row_mut(i).copy_from(&moved.row(s));
            }
        });
        self.state = *next_state;
        self.covariance = p;
        Ok(())
    }

    /// The NIS `y^T S^-1 y` a measurement would have, without applying it.
    pub fn nis<const M: usize>(
        &self,
        innovation: &SVector<f64, M>,
        jacobian: &SMatrix<f64, M, N>,
        noise: &SMatrix<f64, M, M>,
    ) -> Result<f64> {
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
        innovation: &SVector<f64, M>,
        jacobian: &SMatrix<f64, M, N>,
        noise: &SMatrix<f64, M, M>,
        gate: Option<f64>,
    ) -> Result<Update<M>> {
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
        let i_kh = SMatrix::<f64, N, N>::identity() - k * h;
        let mut p_new = i_kh * p * i_kh.transpose() + k * noise * k.transpose(); // eq. 31, Joseph
        symmetrise(&mut p_new);
        if !all_finite(&state) || !all_finite(&p_new) {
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
    use super::*;
    use nalgebra::{Matrix1, Matrix2, RowVector2, Vector1, Vector2};

    #[test]
    fn scalar_update_matches_closed_form() {
        let mut ekf = Ekf::new(Vector1::new(1.0), Matrix1::new(4.0)).unwrap();
        let u = ekf.update(&Vector1::new(2.0), &Matrix1::new(1.0), &Matrix1::new(1.0), None).unwrap();
        // K = 4 / 5; x = 1 + 0.8 * 2; P = 4 * 1 / 5.
        assert!((ekf.state()[0] - 2.6).abs() < 1e-12);
        assert!((ekf.covariance()[(0, 0)] - 0.8).abs() < 1e-12);
        assert!((u.nis - 4.0 / 5.0).abs() < 1e-12 && u.accepted);
    }

    #[test]
    fn gate_rejects_without_touching_state() {
        let mut ekf = Ekf::new(Vector2::zeros(), Matrix2::identity()).unwrap();
        let before = ekf;
        let u = ekf
            .update(&Vector1::new(100.0), &RowVector2::new(1.0, 0.0), &Matrix1::new(1.0), Some(10.0))
            .unwrap();
        assert!(!u.accepted && u.nis > 10.0);
        assert_eq!(ekf, before);
    }

    #[test]
    fn singular_innovation_covariance_is_an_error_not_a_panic() {
        let mut ekf = Ekf::new(Vector2::zeros(), Matrix2::zeros()).unwrap();
        let before = ekf;
        let r = ekf.update(&Vector1::new(1.0), &RowVector2::new(1.0, 0.0), &Matrix1::new(0.0), None);
        assert!(matches!(r, Err(Error::Numerical { .. })));
        assert_eq!(ekf, before);
        let nan = ekf.update(&Vector1::new(f64::NAN), &RowVector2::new(1.0, 0.0), &Matrix1::new(1.0), None);
        assert!(matches!(nan, Err(Error::NonFinite { .. })));
        assert_eq!(ekf, before);
    }

    #[test]
    fn sparse_predict_matches_dense() {
        use nalgebra::{Matrix5, Vector5};
        let l = Matrix5::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1 + if i == j { 1.0 } else { 0.0 });
        let p0 = l * l.transpose();
        let mut f = Matrix5::identity();
        f[(0, 2)] = -0.3;
        f[(1, 2)] = 0.7;
        f[(0, 3)] = 0.01;
        f[(2, 4)] = -0.02;
        let q = Vector5::new(1e-3, 1e-3, 2e-4, 1e-9, 1e-9);
        let x = Vector5::new(1.0, 2.0, 0.3, 0.31, 0.32);
        let mut dense = Ekf::new(Vector5::zeros(), p0).unwrap();
        dense.predict(&x, &f, &Matrix5::from_diagonal(&q)).unwrap();
        let mut sparse = Ekf::new(Vector5::zeros(), p0).unwrap();
        let top: SMatrix<f64, 3, 5> = f.fixed_rows::<3>(0).into_owned();
        sparse.predict_rows(&x, &[0, 1, 2], &top, &q, None).unwrap();
        assert!((dense.covariance() - sparse.covariance()).norm() < 1e-12);
        assert_eq!(dense.state(), sparse.state());
        // Rows anywhere (the fused layout's offset is the last state), with a noise covariance.
        f[(4, 3)] = 0.2;
        f[(4, 0)] = 0.0;
        let mut q_full = Matrix5::from_diagonal(&q);
        q_full[(2, 4)] = -5e-5;
        q_full[(4, 2)] = -5e-5;
        let mut dense = Ekf::new(Vector5::zeros(), p0).unwrap();
        dense.predict(&x, &f, &q_full).unwrap();
        let mut sparse = Ekf::new(Vector5::zeros(), p0).unwrap();
        let mut rows = SMatrix::<f64, 4, 5>::zeros();
        for (s, i) in [0, 1, 2, 4].into_iter().enumerate() {
            rows.set_row(s, &f.row(i));
        }
        sparse.predict_rows(&x, &[0, 1, 2, 4], &rows, &q, Some((2, 4, -5e-5))).unwrap();
        assert!((dense.covariance() - sparse.covariance()).norm() < 1e-12);
        let twice = sparse.predict_rows(&x, &[0, 0, 2, 4], &rows, &q, None);
        assert!(matches!(twice, Err(Error::InvalidConfig { .. })));
    }

    #[test]
    fn predict_propagates_covariance() {
        let mut ekf = Ekf::new(Vector2::new(0.0, 1.0), Matrix2::identity()).unwrap();
        let f = Matrix2::new(1.0, 0.5, 0.0, 1.0);
        ekf.predict(&Vector2::new(0.5, 1.0), &f, &Matrix2::from_diagonal_element(0.1)).unwrap();
        let expected = f * f.transpose() + Matrix2::from_diagonal_element(0.1);
        assert!((ekf.covariance() - expected).norm() < 1e-12);
    }
}
