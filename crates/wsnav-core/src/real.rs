//! The scalar the filters compute in: `f64` (the default everywhere) or `f32` (a single-precision
//! FPU such as the Cortex-M4F's, where every `f64` operation is a software routine).
//!
//! [`Real`] is nalgebra's [`RealField`] plus the two conversions the filters need at their
//! edges: constants are written as `f64` literals and taken with [`Real::of`] (exact in `f64`,
//! so `f64` arithmetic is unchanged; rounded to nearest in `f32`), and results leave through
//! [`Real::to_f64`] (exact for both).

use nalgebra::RealField;

/// A floating-point scalar the filters run in: `f32` or `f64`. See the module docs.
pub trait Real: RealField + Copy {
    /// `value` rounded to this scalar: exact for `f64`, to nearest for `f32`.
    fn of(value: f64) -> Self;

    /// This value as an `f64` (exact).
    fn to_f64(self) -> f64;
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
