//! [`Lin`]: a value with its gradient over the `N` states (forward-mode differentiation).
//!
//! Every measurement model and every state-part function is written once, as arithmetic on
//! `Lin` values, and its Jacobian row comes out of the same arithmetic: a model cannot be
//! changed without its partials following (the lever-arm course term once lacked its radius
//! partials because they were written by hand). The tests compare each gradient with central
//! differences.

use core::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

use nalgebra::SVector;

use crate::real::{self, Real};

/// A value and its partial derivatives with respect to the `N` states.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "S: Real + serde::Serialize",
        deserialize = "S: Real + serde::Deserialize<'de>"
    ))
)]
#[must_use]
pub struct Lin<const N: usize, S = f64> {
    /// The value.
    pub value: S,
    /// Its gradient, d value / d x.
    pub grad: SVector<S, N>,
}

impl<const N: usize, S: Real> Lin<N, S> {
    /// A value that does not depend on the state.
    pub fn constant(value: S) -> Self {
        Self { value, grad: SVector::zeros() }
    }

    /// State `index` of `x` itself; an index past the state is a constant 0 (never reached: the
    /// model layouts are checked at compile time).
    pub fn state(x: &SVector<S, N>, index: usize) -> Self {
        let mut grad = SVector::<S, N>::zeros();
        let Some(g) = grad.get_mut(index) else { return Self::constant(S::zero()) };
        *g = S::one();
        Self { value: x[index], grad }
    }

    /// `f(self)` given `f` and its derivative at `self`.
    fn chain(self, value: S, derivative: S) -> Self {
        Self { value, grad: self.grad * derivative }
    }

    /// Sine.
    pub fn sin(self) -> Self {
        self.chain(real::sin(self.value), real::cos(self.value))
    }

    /// Cosine.
    pub fn cos(self) -> Self {
        self.chain(real::cos(self.value), -real::sin(self.value))
    }

    /// Sine and cosine, [`Self::sin`] and [`Self::cos`] (the same bits): in f32 from one
    /// [`real::sin_cos`] (its routine gives both, and `sin` and `cos` each take it whole), in
    /// f64 from libm's `sin` and `cos`.
    pub fn sin_cos(self) -> (Self, Self) {
        let (s, c) = if S::SINGLE {
            real::sin_cos(self.value)
        } else {
            (real::sin(self.value), real::cos(self.value))
        };
        (self.chain(s, c), self.chain(c, -s))
    }

    /// `atan2(self, x)`, the angle of the vector `(x, self)`.
    pub fn atan2(self, x: Self) -> Self {
        let y = self;
        let r2 = x.value * x.value + y.value * y.value;
        if r2 == S::zero() {
            return Self::constant(S::zero());
        }
        Self { value: real::atan2(y.value, x.value), grad: (y.grad * x.value - x.grad * y.value) / r2 }
    }

    /// `sqrt(self^2 + other^2)`; its gradient is taken as 0 at the origin.
    pub fn hypot(self, other: Self) -> Self {
        let value = real::hypot(self.value, other.value);
        if value == S::zero() {
            return Self::constant(S::zero());
        }
        Self { value, grad: (self.grad * self.value + other.grad * other.value) / value }
    }

    /// `|self|` (its gradient is taken as that of `self` at 0).
    pub fn abs(self) -> Self {
        if self.value < S::zero() { -self } else { self }
    }

    /// `self / divisor` for a divisor that does not depend on the state.
    pub fn over(self, divisor: S) -> Self {
        Self { value: self.value / divisor, grad: self.grad / divisor }
    }
}

impl<const N: usize> Lin<N> {
    /// The direction `d` in the state along which [`crate::ekf::Ekf::inflate`]'s
    /// `P += v d d^T` adds exactly `v` to this function's variance (`g^T d d^T g = v` for
    /// `d = g / |g|^2`), in the filter's scalar: e.g. to reopen both radii together, or their
    /// difference.
    pub fn inflation_direction<S: Real>(&self) -> SVector<S, N> {
        (self.grad / self.grad.norm_squared()).map(S::of)
    }
}

impl<const N: usize, S: Real> Lin<N, S> {
    /// [`Lin::inflation_direction`] computed in `S` itself (an `f32` filter's, without software
    /// `f64`).
    pub fn inflation_direction_in(&self) -> SVector<S, N> {
        self.grad / self.grad.norm_squared()
    }
}

impl<const N: usize, S: Real> Div for Lin<N, S> {
    type Output = Self;
    /// `self / divisor` for a divisor that depends on the state (quotient rule); a zero
    /// divisor gives 0, as [`Lin::atan2`] does at the origin (never reached: a track is
    /// validated positive).
    fn div(self, divisor: Self) -> Self {
        let d = divisor.value;
        if d == S::zero() {
            return Self::constant(S::zero());
        }
        let value = self.value / d;
        Self { value, grad: (self.grad - divisor.grad * value) / d }
    }
}

impl<const N: usize, S: Real> Add for Lin<N, S> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self { value: self.value + o.value, grad: self.grad + o.grad }
    }
}

impl<const N: usize, S: Real> AddAssign for Lin<N, S> {
    fn add_assign(&mut self, o: Self) {
        self.value += o.value;
        self.grad += o.grad;
    }
}

impl<const N: usize, S: Real> Sub for Lin<N, S> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self { value: self.value - o.value, grad: self.grad - o.grad }
    }
}

impl<const N: usize, S: Real> Neg for Lin<N, S> {
    type Output = Self;
    fn neg(self) -> Self {
        Self { value: -self.value, grad: -self.grad }
    }
}

impl<const N: usize, S: Real> Mul<S> for Lin<N, S> {
    type Output = Self;
    fn mul(self, k: S) -> Self {
        Self { value: self.value * k, grad: self.grad * k }
    }
}

impl<const N: usize, S: Real> Mul for Lin<N, S> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self { value: self.value * o.value, grad: self.grad * o.value + o.grad * self.value }
    }
}

impl<const N: usize, S: Real> Add<S> for Lin<N, S> {
    type Output = Self;
    fn add(self, k: S) -> Self {
        Self { value: self.value + k, ..self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// Central differences of `f` at `x` against the gradient `f` computes, in `S`: steps and
    /// tolerances scale with the scalar's precision (`eps^(1/3)` is the step of least total
    /// error for central differences; `1e-6` relative in `f64`, `2e-2` in `f32`).
    pub(crate) fn check<const N: usize, S: Real>(x: &SVector<S, N>, f: impl Fn(&SVector<S, N>) -> Lin<N, S>) {
        let f64_scalar = S::default_epsilon() < S::of(1e-10);
        let (step, relative, absolute) = if f64_scalar { (1e-6, 1e-6, 1e-10) } else { (3e-3, 2e-2, 1e-4) };
        let at = f(x);
        for i in 0..N {
            let h = S::of(step) * x[i].abs().max(S::of(1e-3));
            let (mut up, mut down) = (*x, *x);
            up[i] += h;
            down[i] -= h;
            let h = (up[i] - down[i]) * S::of(0.5); // the step as represented
            let numeric = (f(&up).value - f(&down).value) / (S::of(2.0) * h);
            let scale = numeric.abs().max(at.grad[i].abs()).max(S::of(1e-9));
            assert!(
                (numeric - at.grad[i]).abs() <= S::of(relative) * scale + S::of(absolute),
                "d/dx{i}: {numeric} vs {}",
                at.grad[i]
            );
        }
    }

    fn gradients_match_central_differences<S: Real>() {
        let x = Vector3::new(S::of(0.7), S::of(-1.3), S::of(2.1));
        check(&x, |x| {
            let (a, b, c) = (Lin::state(x, 0), Lin::state(x, 1), Lin::state(x, 2));
            (a * b + c.sin() - (a * S::of(2.0)).cos() + b.atan2(c + S::one()) + a.hypot(c)
                - b.over(S::of(3.0))
                + a / (c + S::of(4.0)))
                * c
        });
    }

    #[test]
    fn gradients_match_central_differences_in_f64() {
        gradients_match_central_differences::<f64>();
    }

    #[test]
    fn gradients_match_central_differences_in_f32() {
        gradients_match_central_differences::<f32>();
    }

    fn sin_cos_is_sin_and_cos<S: Real>() {
        for k in -40..=40 {
            let x = Vector3::new(S::of(f64::from(k) * 0.37), S::of(0.5), S::zero());
            let a = Lin::state(&x, 0) * S::of(1.5) + Lin::state(&x, 1);
            let (s, c) = a.sin_cos();
            let bits = |l: Lin<3, S>| (l.value.to_f64().to_bits(), l.grad.map(|g| g.to_f64().to_bits()));
            assert_eq!(bits(s), bits(a.sin()));
            assert_eq!(bits(c), bits(a.cos()));
        }
    }

    #[test]
    fn sin_cos_is_sin_and_cos_bit_for_bit() {
        sin_cos_is_sin_and_cos::<f64>();
        sin_cos_is_sin_and_cos::<f32>();
    }

    #[test]
    fn degenerate_points_are_finite() {
        let x = Vector3::<f64>::zeros();
        let a = Lin::state(&x, 0);
        assert_eq!(a.atan2(a).value.to_bits(), 0.0_f64.to_bits());
        assert_eq!(a.hypot(a).grad, Vector3::zeros());
        assert_eq!(Lin::state(&x, 9), Lin::<3, f64>::constant(0.0));
        let a32 = Lin::state(&Vector3::<f32>::zeros(), 0);
        assert_eq!(a32.atan2(a32).value.to_bits(), 0.0_f32.to_bits());
    }
}
