//! [`Lin`]: a value with its gradient over the `N` states (forward-mode differentiation).
//!
//! Every measurement model and every state-part function is written once, as arithmetic on
//! `Lin` values, and its Jacobian row comes out of the same arithmetic: a model cannot be
//! changed without its partials following (the lever-arm course term once lacked its radius
//! partials because they were written by hand). The tests compare each gradient with central
//! differences.

use core::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

use libm::{atan2, cos, hypot, sin};
use nalgebra::SVector;

/// A value and its partial derivatives with respect to the `N` states.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[must_use]
pub struct Lin<const N: usize> {
    /// The value.
    pub value: f64,
    /// Its gradient, d value / d x.
    pub grad: SVector<f64, N>,
}

impl<const N: usize> Lin<N> {
    /// A value that does not depend on the state.
    pub fn constant(value: f64) -> Self {
        Self { value, grad: SVector::zeros() }
    }

    /// State `index` of `x` itself; an index past the state is a constant 0 (never reached: the
    /// model layouts are checked at compile time).
    pub fn state(x: &SVector<f64, N>, index: usize) -> Self {
        let mut grad = SVector::<f64, N>::zeros();
        let Some(g) = grad.get_mut(index) else { return Self::constant(0.0) };
        *g = 1.0;
        Self { value: x[index], grad }
    }

    /// `f(self)` given `f` and its derivative at `self`.
    fn chain(self, value: f64, derivative: f64) -> Self {
        Self { value, grad: self.grad * derivative }
    }

    /// Sine.
    pub fn sin(self) -> Self {
        self.chain(sin(self.value), cos(self.value))
    }

    /// Cosine.
    pub fn cos(self) -> Self {
        self.chain(cos(self.value), -sin(self.value))
    }

    /// `atan2(self, x)`, the angle of the vector `(x, self)`.
    pub fn atan2(self, x: Self) -> Self {
        let y = self;
        let r2 = x.value * x.value + y.value * y.value;
        if r2 == 0.0 {
            return Self::constant(0.0);
        }
        Self { value: atan2(y.value, x.value), grad: (y.grad * x.value - x.grad * y.value) / r2 }
    }

    /// `sqrt(self^2 + other^2)`; its gradient is taken as 0 at the origin.
    pub fn hypot(self, other: Self) -> Self {
        let value = hypot(self.value, other.value);
        if value == 0.0 {
            return Self::constant(0.0);
        }
        Self { value, grad: (self.grad * self.value + other.grad * other.value) / value }
    }

    /// `|self|` (its gradient is taken as that of `self` at 0).
    pub fn abs(self) -> Self {
        if self.value < 0.0 { -self } else { self }
    }

    /// `self / divisor` for a divisor that does not depend on the state.
    pub fn over(self, divisor: f64) -> Self {
        Self { value: self.value / divisor, grad: self.grad / divisor }
    }
}

impl<const N: usize> Div for Lin<N> {
    type Output = Self;
    /// `self / divisor` for a divisor that depends on the state (quotient rule); a zero
    /// divisor gives 0, as [`Lin::atan2`] does at the origin (never reached: a track is
    /// validated positive).
    fn div(self, divisor: Self) -> Self {
        let d = divisor.value;
        if d == 0.0 {
            return Self::constant(0.0);
        }
        let value = self.value / d;
        Self { value, grad: (self.grad - divisor.grad * value) / d }
    }
}

impl<const N: usize> Add for Lin<N> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self { value: self.value + o.value, grad: self.grad + o.grad }
    }
}

impl<const N: usize> AddAssign for Lin<N> {
    fn add_assign(&mut self, o: Self) {
        self.value += o.value;
        self.grad += o.grad;
    }
}

impl<const N: usize> Sub for Lin<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self { value: self.value - o.value, grad: self.grad - o.grad }
    }
}

impl<const N: usize> Neg for Lin<N> {
    type Output = Self;
    fn neg(self) -> Self {
        Self { value: -self.value, grad: -self.grad }
    }
}

impl<const N: usize> Mul<f64> for Lin<N> {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self { value: self.value * k, grad: self.grad * k }
    }
}

impl<const N: usize> Mul for Lin<N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self { value: self.value * o.value, grad: self.grad * o.value + o.grad * self.value }
    }
}

impl<const N: usize> Add<f64> for Lin<N> {
    type Output = Self;
    fn add(self, k: f64) -> Self {
        Self { value: self.value + k, ..self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// Central differences of `f` at `x` against the gradient `f` computes.
    fn check<const N: usize>(x: &SVector<f64, N>, f: impl Fn(&SVector<f64, N>) -> Lin<N>) {
        let at = f(x);
        for i in 0..N {
            let h = 1e-6 * x[i].abs().max(1e-3);
            let (mut up, mut down) = (*x, *x);
            up[i] += h;
            down[i] -= h;
            let numeric = (f(&up).value - f(&down).value) / (2.0 * h);
            let scale = numeric.abs().max(at.grad[i].abs()).max(1e-9);
            assert!(
                (numeric - at.grad[i]).abs() <= 1e-6 * scale + 1e-10,
                "d/dx{i}: {numeric} vs {}",
                at.grad[i]
            );
        }
    }

    #[test]
    fn gradients_match_central_differences() {
        let x = Vector3::new(0.7, -1.3, 2.1);
        check(&x, |x| {
            let (a, b, c) = (Lin::state(x, 0), Lin::state(x, 1), Lin::state(x, 2));
            (a * b + c.sin() - (a * 2.0).cos() + b.atan2(c + 1.0) + a.hypot(c) - b.over(3.0) + a / (c + 4.0))
                * c
        });
    }

    #[test]
    fn degenerate_points_are_finite() {
        let x = Vector3::zeros();
        let a = Lin::state(&x, 0);
        assert_eq!(a.atan2(a).value.to_bits(), 0.0_f64.to_bits());
        assert_eq!(a.hypot(a).grad, Vector3::zeros());
        assert_eq!(Lin::state(&x, 9), Lin::constant(0.0));
    }
}
