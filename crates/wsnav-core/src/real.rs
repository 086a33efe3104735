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
    /// True for `f32`: there a filter may take a single-precision path of its own where the
    /// `f64` path keeps its arithmetic (and so its results) bit for bit.
    const SINGLE: bool;

    /// `value` rounded to this scalar: exact for `f64`, to nearest for `f32`.
    fn of(value: f64) -> Self;

    /// This value as an `f64` (exact).
    fn to_f64(self) -> f64;

    /// A duration of `ns` nanoseconds in seconds: `ns as f64 * 1e-9` in `f64`; in `f32` without
    /// software `f64` (where `ns` fits an `i32`, 2.1 s: a wheel step, a rate window), good to
    /// half an `f32` ulp after the conversion's.
    fn seconds_of_ns(ns: i64) -> Self;

    /// An integer as this scalar: `value as f64` in `f64`, `value as f32` in `f32` (rounded to
    /// nearest either way, with no software `f64` in `f32`).
    fn of_i64(value: i64) -> Self;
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
libm_for!(f32, sinf_f32, cosf_f32, sincosf_f32, atan2f, hypotf, sqrtf, floorf, roundf, fmodf);

/// f32 sine and cosine computed in f32 alone. libm's `sinf`, `cosf` and `sincosf` (musl's)
/// evaluate their kernels in `f64`, which on a single-precision FPU (the Cortex-M4F) is a
/// software routine per operation: a third of an f32 wheel step went there. This is Cephes'
/// `sinf`/`cosf`: the argument reduced by multiples of pi/4 in three f32 parts (exact for
/// |x| <= 8192) and a minimax polynomial on [-pi/4, pi/4] (peak relative error about 1 ulp,
/// like libm's to within an ulp); larger arguments are reduced in integers
/// ([`octant_of_large`]), so no `f64` routine is linked for them (libm's `sincosf` reduces them
/// through its `f64` `rem_pio2_large`). NaN and infinities give NaN.
fn sincos_in_f32(x: f32) -> (f32, f32) {
    const FOUR_OVER_PI: f32 = 1.273_239_5;
    const DP1: f32 = 0.785_156_25;
    const DP2: f32 = 2.418_756_5e-4;
    const DP3: f32 = 3.774_895e-8;
    let ax = x.abs();
    if !ax.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    // The octant, rounded up to even: r = |x| - j pi/4 lies in [-pi/4, pi/4].
    let (j, r) = if ax > 8192.0 {
        octant_of_large(ax)
    } else {
        let mut j = (FOUR_OVER_PI * ax) as u32;
        j += j & 1;
        let y = j as f32;
        (j, ((ax - y * DP1) - y * DP2) - y * DP3)
    };
    let z = r * r;
    let s = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let c = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    let (sin_ax, cos) = match j & 7 {
        0 => (s, c),
        2 => (c, -s),
        4 => (-s, -c),
        _ => (-c, s),
    };
    (if x.is_sign_negative() { -sin_ax } else { sin_ax }, cos)
}

/// `floor(4/pi 2^255)`, least significant 64 bits first: the bits of 4/pi the reduction of
/// [`octant_of_large`] reads.
const FOUR_OVER_PI_BITS: [u64; 4] =
    [0xfe51_63ab_debb_c561, 0xdb62_9599_3c43_9041, 0xfc27_57d1_f534_ddc0, 0xa2f9_836e_4e44_1529];

/// For a finite `ax > 8192`: the octant `j` (even, modulo 8) and `r = ax - j pi/4` in
/// [-pi/4, pi/4], by Payne and Hanek's reduction in integers: `ax` is `m 2^(e - 23)` with `m`
/// its 24-bit significand, and `m` times the 96 bits of 4/pi around `2^(23 - e)` (a
/// `u128` product) is `ax 4/pi` modulo 8 with 93 bits of fraction (the bits of 4/pi above
/// contribute multiples of 8, those below less than 2^-69). The fraction goes to f32 from its
/// top 63 bits: at least 34 significant bits however close `ax` is to a multiple of pi/4.
fn octant_of_large(ax: f32) -> (u32, f32) {
    const PI_4_OVER_2_63: f32 = core::f32::consts::FRAC_PI_4 / 9_223_372_036_854_775_808.0;
    let bits = ax.to_bits();
    let e = ((bits >> 23) & 0xff) as usize - 127;
    let m = u128::from((bits & 0x007f_ffff) | 0x0080_0000);
    // 4/pi 2^255 times ax is m 4/pi 2^(e - 23): its bit 278 - e is ax 4/pi's units; the
    // window starts 93 bits below them.
    let lo = 185 - e;
    let limb = |k: usize| u128::from(FOUR_OVER_PI_BITS.get(k).copied().unwrap_or(0));
    let (q, sh) = (lo / 64, lo % 64);
    let low = limb(q) | limb(q + 1) << 64;
    let window = if sh == 0 { low } else { (low >> sh) | limb(q + 2) << (128 - sh) };
    let product = (m * (window & ((1 << 96) - 1))) & ((1 << 96) - 1);
    let j = (product >> 93) as u32;
    let fraction = (product & ((1 << 93) - 1)) as i128;
    // Rounded up to even: an odd octant's fraction counts back from the next one.
    let (j, fraction) = if j & 1 == 1 { (j + 1, fraction - (1 << 93)) } else { (j, fraction) };
    let r = ((fraction >> 30) as i64) as f32 * PI_4_OVER_2_63;
    (j & 7, r)
}

/// The names [`libm_for`] calls for `f32`'s sine and cosine: [`sincos_in_f32`].
mod libm {
    pub use ::libm::*;

    #[inline]
    pub fn sinf_f32(x: f32) -> f32 {
        super::sincos_in_f32(x).0
    }
    #[inline]
    pub fn cosf_f32(x: f32) -> f32 {
        super::sincos_in_f32(x).1
    }
    #[inline]
    pub fn sincosf_f32(x: f32) -> (f32, f32) {
        super::sincos_in_f32(x)
    }
}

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
    const SINGLE: bool = false;

    #[inline]
    fn of(value: f64) -> Self {
        value
    }

    #[inline]
    fn to_f64(self) -> f64 {
        self
    }

    #[inline]
    fn seconds_of_ns(ns: i64) -> Self {
        ns as f64 * 1e-9
    }

    #[inline]
    fn of_i64(value: i64) -> Self {
        value as f64
    }
}

/// [`Real::seconds_of_ns`] in `f32` beyond `i32` nanoseconds (2.1 s: rarely), through `f64`:
/// one copy of its software `f64`, not one where each duration is taken.
#[cold]
#[inline(never)]
fn seconds_of_long_ns(ns: i64) -> f32 {
    (ns as f64 * 1e-9) as f32
}

impl Real for f32 {
    const SINGLE: bool = true;

    #[inline]
    fn of(value: f64) -> Self {
        value as f32
    }

    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }

    #[inline]
    fn seconds_of_ns(ns: i64) -> Self {
        match i32::try_from(ns) {
            Ok(ns) => ns as f32 * 1e-9,
            Err(_) => seconds_of_long_ns(ns),
        }
    }

    #[inline]
    fn of_i64(value: i64) -> Self {
        value as f32
    }
}

#[cfg(test)]
mod tests {
    use super::Real;

    #[test]
    fn f32_sine_and_cosine_are_libm_s_to_an_ulp_or_two() {
        let ulp = |v: f32| f32::EPSILON * v.abs().max(f32::MIN_POSITIVE);
        let mut worst = 0.0_f32;
        for k in -200_000..=200_000 {
            let x = k as f32 * 1e-4 * core::f32::consts::PI;
            let (s, c) = super::sincos_in_f32(x);
            let (s64, c64) = ::libm::sincos(f64::from(x));
            // Against the f64 value: within 2 ulps of the result or 2^-24 absolute.
            for (got, want) in [(s, s64), (c, c64)] {
                let err = (f64::from(got) - want).abs() as f32;
                worst = worst.max(err / ulp(want as f32).max(f32::EPSILON * 0.5));
            }
        }
        assert!(worst <= 2.0, "{worst} ulps");
        assert!(super::sincos_in_f32(f32::NAN).0.is_nan());
        assert!(super::sincos_in_f32(f32::INFINITY).1.is_nan());
        // Past 8192 rad, the integer reduction: within 2 ulps of the f64 value or 2^-24, and an
        // ulp of libm's sincosf, at large arguments and the worst reduction case of f32
        // (16367173 2^72, nearest a multiple of pi/2).
        let mut large =
            [1e6_f32, -9000.5, 3.0e38, f32::MAX, 8192.001, 16_367_173.0 * 4_722_366_482_869_645_213_696.0]
                .to_vec();
        let mut seed = 0x9e37_79b9_u32;
        for _ in 0..200_000 {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            let x = f32::from_bits(seed & 0x7fff_ffff);
            if x.is_finite() && x > 8192.0 {
                large.push(x);
            }
        }
        let mut worst_large = 0.0_f32;
        for x in large {
            let (s64, c64) = ::libm::sincos(f64::from(x));
            let (s, c) = super::sincos_in_f32(x);
            for (got, want) in [(s, s64), (c, c64)] {
                let err = (f64::from(got) - want).abs() as f32;
                worst_large = worst_large.max(err / ulp(want as f32).max(f32::EPSILON * 0.5));
            }
            let (sf, cf) = ::libm::sincosf(x);
            assert!(
                (s - sf).abs() <= 2.0 * ulp(sf) && (c - cf).abs() <= 2.0 * ulp(cf),
                "{x}: {s} {sf} {c} {cf}"
            );
        }
        assert!(worst_large <= 2.0, "{worst_large} ulps past 8192 rad");
        assert!(super::sincos_in_f32(f32::NEG_INFINITY).0.is_nan());
        assert_eq!(super::sincos_in_f32(-0.0).0.to_bits(), (-0.0_f32).to_bits());
    }

    #[test]
    fn conversions_are_exact_in_f64_and_round_in_f32() {
        assert_eq!(f64::of(0.1).to_bits(), 0.1_f64.to_bits());
        assert_eq!(f32::of(0.1).to_bits(), 0.1_f32.to_bits());
        assert_eq!(0.1_f32.to_f64().to_bits(), f64::from(0.1_f32).to_bits());
        assert!(f32::of(1e300).is_infinite());
    }
}
