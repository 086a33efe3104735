//! WGS-84 geodesy: geodetic <-> ECEF <-> local ENU tangent plane.
//!
//! All angles in degrees at the API boundary, radians inside. The ENU frame is x east, y north,
//! z up, tangent to the ellipsoid at a chosen origin. Conversions are exact (closed form forward,
//! iterated to sub-micrometre backward), so the round trip is good to well under a millimetre
//! over tens of kilometres.

use libm::{atan2, cos, sin, sqrt};
use nalgebra::{Matrix3, Vector3};

use crate::real::{self, Real};

/// WGS-84 semi-major axis (m).
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// A point on or near the WGS-84 ellipsoid.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Geodetic {
    /// Latitude (degrees, north positive).
    pub lat_deg: f64,
    /// Longitude (degrees, east positive).
    pub lon_deg: f64,
    /// Height above the ellipsoid (m).
    pub alt_m: f64,
}

impl Geodetic {
    /// True when all three coordinates are finite and latitude/longitude are in range.
    pub fn is_valid(&self) -> bool {
        // By the bits of the magnitudes (non-negative doubles order as their bit patterns, and
        // NaN's lie above infinity's): the same test without software `f64` comparisons.
        let magnitude = |v: f64| v.to_bits() & !(1 << 63);
        magnitude(self.lat_deg) <= 90.0_f64.to_bits()
            && magnitude(self.lon_deg) <= 360.0_f64.to_bits()
            && magnitude(self.alt_m) < f64::INFINITY.to_bits()
    }
}

/// Earth-centred, Earth-fixed position (m) of a geodetic point.
pub fn ecef_from_geodetic(point: &Geodetic) -> Vector3<f64> {
    let lat = point.lat_deg.to_radians();
    let lon = point.lon_deg.to_radians();
    let (sin_lat, cos_lat) = (sin(lat), cos(lat));
    let n = WGS84_A_M / sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat);
    Vector3::new(
        (n + point.alt_m) * cos_lat * cos(lon),
        (n + point.alt_m) * cos_lat * sin(lon),
        (n * (1.0 - WGS84_E2) + point.alt_m) * sin_lat,
    )
}

/// Geodetic point of an ECEF position (m), by fixed-point iteration on latitude.
///
/// Converges to far below a micrometre in a few iterations anywhere but at the Earth's centre.
/// Eight iterations at most; it stops at a fixed point, where a latitude comes out equal to the
/// one it was computed from: an iteration reads its latitude only through `sin(lat)^2` and
/// `cos(lat)` (the same for `+0` and `-0`, the only equal values of different bits), so every
/// later iteration would give the same latitude and height again, bit for bit.
pub fn geodetic_from_ecef(ecef_m: &Vector3<f64>) -> Geodetic {
    let (x, y, z) = (ecef_m.x, ecef_m.y, ecef_m.z);
    let p = sqrt(x * x + y * y);
    let lon = atan2(y, x);
    let mut lat = atan2(z, p * (1.0 - WGS84_E2));
    let mut alt = 0.0;
    for _ in 0..8 {
        let sin_lat = sin(lat);
        let n = WGS84_A_M / sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat);
        let cos_lat = cos(lat);
        alt = if cos_lat.abs() > 1e-9 { p / cos_lat - n } else { z.abs() - n * (1.0 - WGS84_E2) };
        let next = atan2(z, p * (1.0 - WGS84_E2 * n / (n + alt)));
        #[expect(clippy::float_cmp, reason = "a fixed point is an equal latitude (see above)")]
        let settled = next == lat;
        lat = next;
        if settled {
            break;
        }
    }
    Geodetic { lat_deg: lat.to_degrees(), lon_deg: lon.to_degrees(), alt_m: alt }
}

/// A local east-north-up tangent frame at an origin.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct EnuFrame {
    origin: Geodetic,
    origin_ecef_m: Vector3<f64>,
    /// The origin's sine and cosine of latitude and of longitude: the rotation taking ECEF
    /// offsets into ENU is rebuilt from them where it is used ([`EnuFrame::enu_from_ecef`], the
    /// same products, so the same bits as one kept: 32 bytes instead of 72).
    sin_cos: [f64; 4],
}

impl EnuFrame {
    /// The tangent frame at `origin`.
    pub fn new(origin: Geodetic) -> Self {
        let lat = origin.lat_deg.to_radians();
        let lon = origin.lon_deg.to_radians();
        let sin_cos = [sin(lat), cos(lat), sin(lon), cos(lon)];
        Self { origin, origin_ecef_m: ecef_from_geodetic(&origin), sin_cos }
    }

    /// The tangent frame at `origin` for a filter computing in `S`: in `f64`
    /// [`EnuFrame::new`]; in `f32` without software `f64` (a single-precision FPU's firmware
    /// links no `f64` sine or cosine for it): the origin's sines and cosines in `f32` (what the
    /// `_in` methods read) and no ECEF position (zero: no frame's origin is the Earth's centre).
    /// The `f64` methods of such a frame compute with the exact frame at its origin
    /// ([`EnuFrame::new`], rebuilt at each call), so they answer as for one made by `new`.
    pub fn new_in<S: Real>(origin: Geodetic) -> Self {
        if !S::SINGLE {
            return Self::new(origin);
        }
        // Each angle in two parts (its f32 and the rest), the sine and cosine of the first
        // corrected by the second: good to about an f32 ulp, where the f32 angle's alone would
        // leave its rounding, a relative error of tan(lat) 3e-8 in the cosine.
        let sin_cos = |deg: f64| {
            let rad = deg.to_radians();
            let hi = S::of(rad);
            let lo = S::of(rad - hi.to_f64());
            let (s, c) = real::sin_cos(hi);
            [(s + c * lo).to_f64(), (c - s * lo).to_f64()]
        };
        let ([sl, cl], [so, co]) = (sin_cos(origin.lat_deg), sin_cos(origin.lon_deg));
        Self { origin, origin_ecef_m: Vector3::zeros(), sin_cos: [sl, cl, so, co] }
    }

    /// True for a frame made by [`EnuFrame::new_in`] in `f32` (its ECEF position zero, by the
    /// bits: no `f64` comparison).
    #[inline]
    fn single(&self) -> bool {
        self.origin_ecef_m.iter().all(|v| v.to_bits() == 0)
    }

    /// Rotation taking ECEF offsets into ENU.
    #[inline]
    #[rustfmt::skip]
    fn enu_from_ecef(&self) -> Matrix3<f64> {
        let [sl, cl, so, co] = self.sin_cos;
        Matrix3::new(
            -so,       co,      0.0,
            -sl * co, -sl * so, cl,
             cl * co,  cl * so, sl,
        )
    }

    /// The frame's origin.
    pub fn origin(&self) -> Geodetic {
        self.origin
    }

    /// ENU position (m) of a geodetic point.
    pub fn enu_from_geodetic(&self, point: &Geodetic) -> Vector3<f64> {
        if self.single() {
            return Self::new(self.origin).enu_from_geodetic(point);
        }
        self.enu_from_ecef() * (ecef_from_geodetic(point) - self.origin_ecef_m)
    }

    /// [`Self::enu_from_geodetic`] in the scalar `S`: in `f64` the same (bit for bit); in `f32`
    /// without the software `f64` of sines, cosines and square roots of whole latitudes on an
    /// FPU of single precision, by the same closed form rewritten in the point's small
    /// differences from the origin (latitude, longitude and height, taken in `f64`: three
    /// subtractions). The ECEF difference's large terms cancel there exactly in the algebra
    /// (sines of half angles instead of `1 - cos`, `N sin(lat) - N0 sin(lat0)` through the
    /// differences of sine and of `N`), so each term is a product of a few factors rounded to
    /// `f32` and the result is good to about 1e-7 of the distance (0.2 mm at 2 km, where the
    /// filter re-anchors) plus 1e-7 of its square over the Earth's radius.
    pub fn enu_from_geodetic_in<S: Real>(&self, point: &Geodetic) -> Vector3<f64> {
        self.enu_in::<S>(point).map(Real::to_f64)
    }

    /// [`Self::enu_from_geodetic_in`] in `S` itself (in `f32` without the conversions to `f64`).
    pub fn enu_in<S: Real>(&self, point: &Geodetic) -> Vector3<S> {
        if !S::SINGLE {
            return self.enu_from_geodetic(point).map(S::of);
        }
        let o = &self.origin;
        let mut dlon_deg = point.lon_deg - o.lon_deg;
        if dlon_deg > 180.0 {
            dlon_deg -= 360.0;
        } else if dlon_deg < -180.0 {
            dlon_deg += 360.0;
        }
        let deg = S::of(core::f64::consts::PI / 180.0);
        let dlat_rad = S::of(point.lat_deg - o.lat_deg) * deg;
        let dlon_rad = S::of(dlon_deg) * deg;
        let [east, north, up] = self.enu_of_offsets(dlat_rad, dlon_rad, S::of(point.alt_m - o.alt_m));
        Vector3::new(east, north, up)
    }

    /// The ENU position of the point `dlat_rad`, `dlon_rad` and `dh` (m) from the origin, in `S`
    /// ([`EnuFrame::enu_from_geodetic_in`]'s closed form).
    fn enu_of_offsets<S: Real>(&self, dlat_rad: S, dlon_rad: S, dh: S) -> [S; 3] {
        let (a, e2, one, two) = (S::of(WGS84_A_M), S::of(WGS84_E2), S::one(), S::of(2.0));
        // The origin's sine and cosine of latitude.
        let (s0, c0) = (S::of(self.sin_cos[0]), S::of(self.sin_cos[1]));
        // The sines of the half angles and of the angles (2 sin(x/2) cos(x/2)): two sines and
        // cosines instead of four sines.
        let (half_lat, half_lat_cos) = real::sin_cos(dlat_rad / two);
        let (half_lon, half_lon_cos) = real::sin_cos(dlon_rad / two);
        let (sdlat, sdlon) = (two * half_lat * half_lat_cos, two * half_lon * half_lon_cos);
        let (half_lat2, half_lon2) = (two * half_lat * half_lat, two * half_lon * half_lon);
        // sin(lat) - sin(lat0), cos(lat).
        let ds = c0 * sdlat - s0 * half_lat2;
        let (s, c) = (s0 + ds, c0 - c0 * half_lat2 - s0 * sdlat);
        let (r0, r) = (real::sqrt(one - e2 * s0 * s0), real::sqrt(one - e2 * s * s));
        // N - N0 and N sin(lat) - N0 sin(lat0).
        let n = a / r;
        let dn = a * e2 * ds * (s + s0) / (r * r0 * (r + r0));
        let dns = n * ds + dn * s0;
        let nh = n + S::of(self.origin.alt_m) + dh;
        let east = nh * c * sdlon;
        let north = nh * (sdlat + s0 * c * half_lon2) - e2 * c0 * dns;
        let up = dn + dh - nh * (half_lat2 + c0 * c * half_lon2) - e2 * s0 * dns;
        [east, north, up]
    }

    /// [`Self::geodetic_from_enu`] in the scalar `S`: in `f64` the same (bit for bit); in `f32`
    /// without software `f64` beyond adding the offsets to the origin: the closed form of
    /// [`Self::enu_from_geodetic_in`] inverted by fixed-point iteration on its derivatives at
    /// the origin (each step takes the error by about the distance over the Earth's radius, so
    /// six steps are exact to `f32` within tens of km and up to about 89.9 degrees of
    /// latitude), good to about 1e-7 of the distance, as the forward form.
    pub fn geodetic_from_enu_in<S: Real>(&self, enu_m: &Vector3<f64>) -> Geodetic {
        if !S::SINGLE {
            return self.geodetic_from_enu(enu_m);
        }
        let o = &self.origin;
        let (a, e2, one) = (S::of(WGS84_A_M), S::of(WGS84_E2), S::one());
        let (s0, c0) = (S::of(self.sin_cos[0]), S::of(self.sin_cos[1]));
        let r0 = real::sqrt(one - e2 * s0 * s0);
        let h0 = S::of(o.alt_m);
        // East by longitude and north by latitude at the origin: (N0 + h0) cos(lat0), M0 + h0.
        let east_per_rad = (a / r0 + h0) * c0;
        let north_per_rad = a * (one - e2) / (r0 * r0 * r0) + h0;
        let target = [S::of(enu_m.x), S::of(enu_m.y), S::of(enu_m.z)];
        let (mut dlat, mut dlon, mut dh) = (S::zero(), S::zero(), S::zero());
        for _ in 0..6 {
            let [east, north, up] = self.enu_of_offsets(dlat, dlon, dh);
            dlon += (target[0] - east) / east_per_rad;
            dlat += (target[1] - north) / north_per_rad;
            dh += target[2] - up;
        }
        let per_rad = S::of(180.0 / core::f64::consts::PI);
        let mut lon_deg = o.lon_deg + (dlon * per_rad).to_f64();
        if lon_deg > 180.0 {
            lon_deg -= 360.0;
        } else if lon_deg <= -180.0 {
            lon_deg += 360.0;
        }
        Geodetic { lat_deg: o.lat_deg + (dlat * per_rad).to_f64(), lon_deg, alt_m: o.alt_m + dh.to_f64() }
    }

    /// The rotation taking this frame's ENU directions into `other`'s, in `S` (in `f32` from
    /// the frames' sines and cosines of latitude and of their longitudes' difference: no
    /// software `f64` beyond that difference).
    pub fn turn_to_in<S: Real>(&self, other: &EnuFrame) -> Matrix3<S> {
        if !S::SINGLE {
            return (other.ecef_from_enu_rotation().transpose() * self.ecef_from_enu_rotation()).map(S::of);
        }
        let (s0, c0) = (S::of(self.sin_cos[0]), S::of(self.sin_cos[1]));
        let (s1, c1) = (S::of(other.sin_cos[0]), S::of(other.sin_cos[1]));
        let mut dlon_deg = other.origin.lon_deg - self.origin.lon_deg;
        if dlon_deg > 180.0 {
            dlon_deg -= 360.0;
        } else if dlon_deg < -180.0 {
            dlon_deg += 360.0;
        }
        let (so, co) = real::sin_cos(S::of(dlon_deg) * S::of(core::f64::consts::PI / 180.0));
        // The other frame's rotation at a longitude of dlon times this one's at 0, transposed.
        let zero = S::zero();
        #[rustfmt::skip]
        let other_r = Matrix3::new(
            -so,       co,      zero,
            -s1 * co, -s1 * so, c1,
             c1 * co,  c1 * so, s1,
        );
        #[rustfmt::skip]
        let this_t = Matrix3::new(
            zero, -s0, c0,
            S::one(), zero, zero,
            zero,  c0, s0,
        );
        other_r * this_t
    }

    /// Geodetic point of an ENU position (m).
    pub fn geodetic_from_enu(&self, enu_m: &Vector3<f64>) -> Geodetic {
        if self.single() {
            return Self::new(self.origin).geodetic_from_enu(enu_m);
        }
        geodetic_from_ecef(&(self.origin_ecef_m + self.enu_from_ecef().transpose() * enu_m))
    }

    /// Geodetic point of a horizontal ENU position (m), at the origin's height: where an
    /// estimate of the rear-axle centre is on the map.
    pub fn geodetic_from_east_north(&self, east_m: f64, north_m: f64) -> Geodetic {
        self.geodetic_from_enu(&Vector3::new(east_m, north_m, 0.0))
    }

    /// Rotate an ECEF vector (a velocity, an offset) into ENU, without translation.
    pub fn enu_from_ecef_vector(&self, ecef: &Vector3<f64>) -> Vector3<f64> {
        if self.single() {
            return Self::new(self.origin).enu_from_ecef_vector(ecef);
        }
        self.enu_from_ecef() * ecef
    }

    /// Rotate an ENU vector (e.g. a covariance axis or a velocity) into ECEF.
    pub fn ecef_from_enu_rotation(&self) -> Matrix3<f64> {
        if self.single() {
            return Self::new(self.origin).ecef_from_enu_rotation();
        }
        self.enu_from_ecef().transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validity_by_bits_is_the_range_test() {
        let coordinate = [
            0.0,
            -0.0,
            45.0,
            -90.0,
            90.0,
            90.000_000_1,
            -90.000_000_1,
            360.0,
            -360.0,
            360.1,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for lat_deg in coordinate {
            for lon_deg in coordinate {
                for alt_m in [0.0, -100.0, f64::INFINITY, f64::NAN] {
                    let p = Geodetic { lat_deg, lon_deg, alt_m };
                    let want = lat_deg.is_finite()
                        && lon_deg.is_finite()
                        && alt_m.is_finite()
                        && lat_deg.abs() <= 90.0
                        && lon_deg.abs() <= 360.0;
                    assert_eq!(p.is_valid(), want, "{p:?}");
                }
            }
        }
    }

    /// The conversion that stops at a fixed point gives the bits of all eight iterations, over
    /// latitudes, longitudes and heights from the poles to the equator (signed zeros included),
    /// and near the Earth's centre.
    #[test]
    fn geodetic_from_ecef_stops_at_its_fixed_point_with_the_bits_of_eight_iterations() {
        fn eight(ecef_m: &Vector3<f64>) -> Geodetic {
            let (x, y, z) = (ecef_m.x, ecef_m.y, ecef_m.z);
            let p = sqrt(x * x + y * y);
            let lon = atan2(y, x);
            let mut lat = atan2(z, p * (1.0 - WGS84_E2));
            let mut alt = 0.0;
            for _ in 0..8 {
                let sin_lat = sin(lat);
                let n = WGS84_A_M / sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat);
                alt = if cos(lat).abs() > 1e-9 { p / cos(lat) - n } else { z.abs() - n * (1.0 - WGS84_E2) };
                lat = atan2(z, p * (1.0 - WGS84_E2 * n / (n + alt)));
            }
            Geodetic { lat_deg: lat.to_degrees(), lon_deg: lon.to_degrees(), alt_m: alt }
        }
        let bits = |g: Geodetic| [g.lat_deg.to_bits(), g.lon_deg.to_bits(), g.alt_m.to_bits()];
        let same = |e: Vector3<f64>| assert_eq!(bits(geodetic_from_ecef(&e)), bits(eight(&e)), "{e:?}");
        for i in 0..=180 {
            let lat_deg = -90.0 + f64::from(i) * 0.999_7;
            for lon_deg in [-179.9, -122.1697, -0.0, 0.0, 13.4, 90.0, 180.0] {
                for alt_m in [-430.0, 0.0, 30.0, 8_848.0, 4e5] {
                    same(ecef_from_geodetic(&Geodetic { lat_deg, lon_deg, alt_m }));
                }
            }
        }
        for z in [0.0, -0.0, 1.0, -1.0] {
            same(Vector3::new(6_378_137.0, 0.0, z));
            same(Vector3::new(0.0, 0.0, z));
            same(Vector3::new(-0.0, 1e3, z));
        }
        same(Vector3::new(0.0, 0.0, 6_356_752.3));
        same(Vector3::new(1e-3, -2e-3, -6_356_800.0));
    }

    #[test]
    fn round_trip_is_sub_millimetre_over_tens_of_km() {
        let origin = Geodetic { lat_deg: 37.4275, lon_deg: -122.1697, alt_m: 30.0 };
        let frame = EnuFrame::new(origin);
        for &(e, n, u) in &[(0.0, 0.0, 0.0), (30_000.0, -25_000.0, 120.0), (-40_000.0, 40_000.0, -50.0)] {
            let enu = Vector3::new(e, n, u);
            let back = frame.enu_from_geodetic(&frame.geodetic_from_enu(&enu));
            assert!((back - enu).norm() < 1e-4, "{back} vs {enu}");
        }
    }

    #[test]
    fn known_ecef_point() {
        // Equator, prime meridian, on the ellipsoid: x = a.
        let ecef = ecef_from_geodetic(&Geodetic { lat_deg: 0.0, lon_deg: 0.0, alt_m: 0.0 });
        assert!((ecef.x - WGS84_A_M).abs() < 1e-9 && ecef.y.abs() < 1e-9 && ecef.z.abs() < 1e-9);
        // North pole: z = b.
        let pole = ecef_from_geodetic(&Geodetic { lat_deg: 90.0, lon_deg: 0.0, alt_m: 0.0 });
        let b = WGS84_A_M * (1.0 - WGS84_F);
        assert!((pole.z - b).abs() < 1e-6);
        let g = geodetic_from_ecef(&Vector3::new(0.0, 0.0, b + 10.0));
        assert!((g.lat_deg - 90.0).abs() < 1e-9 && (g.alt_m - 10.0).abs() < 1e-6);
    }

    #[test]
    fn the_single_precision_enu_is_the_f64_one_to_0_2_mm_and_2e_7_of_the_distance() {
        let origins =
            [(37.4275, -122.1697, 30.0), (0.0, 179.99, 0.0), (-62.0, 10.0, 1500.0), (89.5, 45.0, 0.0)];
        for &(lat, lon, alt) in &origins {
            let frame = EnuFrame::new(Geodetic { lat_deg: lat, lon_deg: lon, alt_m: alt });
            for &(e, n, u) in
                &[(0.0, 0.0, 0.0), (2_000.0, -1_500.0, 20.0), (-4_000.0, 3_000.0, -50.0), (300.0, 10.0, 1.0)]
            {
                let p = frame.geodetic_from_enu(&Vector3::new(e, n, u));
                let want = frame.enu_from_geodetic(&p);
                assert_eq!(frame.enu_from_geodetic_in::<f64>(&p), want);
                let got = frame.enu_from_geodetic_in::<f32>(&p);
                let d = got - want;
                let tolerance = 2e-4 + 2e-7 * want.norm();
                assert!(d.x.abs() < tolerance && d.y.abs() < tolerance, "{lat} {lon}: {got} vs {want}");
                assert!(d.z.abs() < 2.0 * tolerance, "{lat} {lon}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn the_single_precision_frame_s_inverse_and_turn_are_the_f64_ones_to_0_2_mm_and_2e_7_of_the_distance() {
        let origins = [
            (37.4275, -122.1697, 30.0),
            (0.0, 179.99, 0.0),
            (-62.0, 10.0, 1500.0),
            (80.0, -179.995, 0.0),
            (89.5, 45.0, 0.0),
        ];
        for &(lat, lon, alt) in &origins {
            let origin = Geodetic { lat_deg: lat, lon_deg: lon, alt_m: alt };
            let exact = EnuFrame::new(origin);
            let single = EnuFrame::new_in::<f32>(origin);
            assert_eq!(EnuFrame::new_in::<f64>(origin), exact);
            // Its f64 methods are the exact frame's.
            let enu = Vector3::new(1_234.5, -987.25, 3.5);
            assert_eq!(single.geodetic_from_enu(&enu), exact.geodetic_from_enu(&enu));
            let p = exact.geodetic_from_enu(&enu);
            assert_eq!(single.enu_from_geodetic(&p), exact.enu_from_geodetic(&p));
            assert_eq!(single.ecef_from_enu_rotation(), exact.ecef_from_enu_rotation());
            assert_eq!(single.enu_from_ecef_vector(&enu), exact.enu_from_ecef_vector(&enu));
            for &(e, n, u) in
                &[(0.0, 0.0, 0.0), (2_000.0, -1_500.0, 20.0), (-4_000.0, 3_000.0, -50.0), (300.0, 10.0, 1.0)]
            {
                let enu = Vector3::new(e, n, u);
                let want = exact.geodetic_from_enu(&enu);
                assert_eq!(exact.geodetic_from_enu_in::<f64>(&enu), want);
                for frame in [exact, single] {
                    let got = frame.geodetic_from_enu_in::<f32>(&enu);
                    // Back through the exact frame: within a millimetre (1e-7 of 5 km is 0.5 mm).
                    let back = exact.enu_from_geodetic(&got);
                    assert!((back - enu).norm() < 2e-4 + 2e-7 * enu.norm(), "{lat} {lon}: {back} vs {enu}");
                    assert!(
                        (got.lon_deg - want.lon_deg).abs() < 1e-6 && got.lon_deg.abs() <= 180.0,
                        "{got:?}"
                    );
                }
                // The turn to a frame at this point: the exact frames' rotation to 1e-6.
                let other = EnuFrame::new(want);
                let turn = single.turn_to_in::<f32>(&EnuFrame::new_in::<f32>(want)).map(f64::from);
                let turn_exact = other.ecef_from_enu_rotation().transpose() * exact.ecef_from_enu_rotation();
                assert_eq!(exact.turn_to_in::<f64>(&other), turn_exact);
                assert!((turn - turn_exact).abs().max() < 1e-6, "{lat} {lon}: {turn} vs {turn_exact}");
            }
        }
    }

    #[test]
    fn one_degree_of_latitude_is_about_111_km() {
        let frame = EnuFrame::new(Geodetic { lat_deg: 45.0, lon_deg: 10.0, alt_m: 0.0 });
        let p = frame.enu_from_geodetic(&Geodetic { lat_deg: 45.001, lon_deg: 10.0, alt_m: 0.0 });
        // Meridian radius of curvature at 45 deg: 6367381.8 m -> 111.132 m per 0.001 deg.
        assert!((p.y - 111.132).abs() < 0.01, "{}", p.y);
        assert!(p.x.abs() < 1e-6);
    }
}
