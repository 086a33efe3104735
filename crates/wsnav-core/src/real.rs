//! The scalar the filters compute in: `f64` (the default everywhere) or `f32` (a single-precision
//! FPU such as the Cortex-M4F's, where every `f64` operation is a software routine).
//!
//! [`Real`] is nalgebra's [`RealField`] plus the two conversions the filters need at their
//! edges: constants are written as `f64` literals and taken with [`Real::of`] (exact in `f64`,
//! so `f64` arithmetic is unchanged; rounded to nearest in `f32`), and results leave through
//! [`Real::to_f64`] (exact for both).
//!
//! The elementary functions are libm's ([`Libm`], called as [`sin_cos`], [`atan2`], ...): the
//! same routine, so the same bits, on every target and with or without `std` (nalgebra's own
//! `sin` is the platform's under `std`), which keeps `f64` results as they were and lets a
//! firmware image match its host run bit for bit.

use nalgebra::RealField;

/// A floating-point scalar the filters run in: `f32` or `f64`. See the module docs.
pub trait Real: RealField + Libm + Copy {
    /// `value` rounded to this scalar: exact for `f64`, to nearest for `f32`.
    fn of(value: f64) -> Self;

    /// This value as an `f64` (exact).
    fn to_f64(self) -> f64;
}

/// libm's elementary functions for one scalar. Call them through this module's functions
/// ([`sin_cos`], ...): on a [`Real`] the method names would clash with nalgebra's.
pub trait Libm: Sized {
    /// Sine (rad).
    #[must_use]
    fn sin(self) -> Self;
    /// Cosine (rad).
    #[must_use]
    fn cos(self) -> Self;
    /// Sine and cosine (rad).
    #[must_use]
    fn sin_cos(self) -> (Self, Self);
    /// The angle of the vector `(x, self)` (rad).
    #[must_use]
    fn atan2(self, x: Self) -> Self;
    /// `sqrt(self^2 + other^2)` without overflow.
    #[must_use]
    fn hypot(self, other: Self) -> Self;
    /// Square root.
    #[must_use]
    fn sqrt(self) -> Self;
    /// Largest integer not above.
    #[must_use]
    fn floor(self) -> Self;
    /// Nearest integer, halves away from zero.
    #[must_use]
    fn round(self) -> Self;
    /// Remainder of `self / divisor`, with the sign of `self`.
    #[must_use]
    fn fmod(self, divisor: Self) -> Self;
}

macro_rules! libm_for {
    ($t:ty, $sin:ident, $cos:ident, $sincos:ident, $atan2:ident, $hypot:ident, $sqrt:ident, $floor:ident, $round:ident, $fmod:ident) => {
        impl Libm for $t {
            #[inline]
            fn sin(self) -> Self {
                libm::$sin(self)
            }
            #[inline]
            fn cos(self) -> Self {
                libm::$cos(self)
            }
            #[inline]
            fn sin_cos(self) -> (Self, Self) {
                libm::$sincos(self)
            }
            #[inline]
            fn atan2(self, x: Self) -> Self {
                libm::$atan2(self, x)
            }
            #[inline]
            fn hypot(self, other: Self) -> Self {
                libm::$hypot(self, other)
            }
            #[inline]
            fn sqrt(self) -> Self {
                libm::$sqrt(self)
            }
            #[inline]
            fn floor(self) -> Self {
                libm::$floor(self)
            }
            #[inline]
            fn round(self) -> Self {
                libm::$round(self)
            }
            #[inline]
            fn fmod(self, divisor: Self) -> Self {
                libm::$fmod(self, divisor)
            }
        }
    };
}
libm_for!(f64, sin, cos, sincos, atan2, hypot, sqrt, floor, round, fmod);
libm_for!(f32, sinf, cosf, sincosf, atan2f, hypotf, sqrtf, floorf, roundf, fmodf);

/// Sine (rad), libm's.
#[inline]
pub fn sin<S: Real>(angle_rad: S) -> S {
    Libm::sin(angle_rad)
}

/// Cosine (rad), libm's.
#[inline]
pub fn cos<S: Real>(angle_rad: S) -> S {
    Libm::cos(angle_rad)
}

/// Sine and cosine (rad), libm's.
#[inline]
pub fn sin_cos<S: Real>(angle_rad: S) -> (S, S) {
    Libm::sin_cos(angle_rad)
}

/// The angle of the vector `(x, y)` (rad), libm's.
#[inline]
pub fn atan2<S: Real>(y: S, x: S) -> S {
    Libm::atan2(y, x)
}

/// `sqrt(a^2 + b^2)`, libm's.
#[inline]
pub fn hypot<S: Real>(a: S, b: S) -> S {
    Libm::hypot(a, b)
}

/// Square root, libm's (correctly rounded, as IEEE 754 requires).
#[inline]
pub fn sqrt<S: Real>(x: S) -> S {
    Libm::sqrt(x)
}

/// Largest integer not above `x`.
#[inline]
pub fn floor<S: Real>(x: S) -> S {
    Libm::floor(x)
}

/// Nearest integer to `x`, halves away from zero.
#[inline]
pub fn round<S: Real>(x: S) -> S {
    Libm::round(x)
}

/// Remainder of `x / divisor`, with the sign of `x`.
#[inline]
pub fn fmod<S: Real>(x: S, divisor: S) -> S {
    Libm::fmod(x, divisor)
}

impl Real for f64 {
    #[inline]
    fn of(value: f64) -> Self {
        value
    }

    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
}

impl Real for f32 {
    #[inline]
    fn of(value: f64) -> Self {
        value as f32
    }

    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

#[cfg(test)]
mod tests {
    use super::Real;

    #[test]
    fn conversions_are_exact_in_f64_and_round_in_f32() {
        assert_eq!(f64::of(0.1).to_bits(), 0.1_f64.to_bits());
        assert_eq!(f32::of(0.1).to_bits(), 0.1_f32.to_bits());
        assert_eq!(0.1_f32.to_f64().to_bits(), f64::from(0.1_f32).to_bits());
        assert!(f32::of(1e300).is_infinite());
    }
}
