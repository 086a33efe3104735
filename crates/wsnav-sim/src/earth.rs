//! A route laid out on the WGS-84 ellipsoid: latitude, longitude and heading integrated along the
//! path from its local east/north increments, so the vehicle drives on the surface.
//!
//! The route's own plane geometry (straights, clothoids, arcs) gives, over any stretch inside one
//! segment, the exact displacement in the route's frame. Turned by the accumulated meridian
//! convergence `gamma` (the route frame's north drifts from local north as a straight - a
//! geodesic - crosses meridians: d gamma = -sin(lat) d lon), it is the local east/north
//! displacement, and
//!
//! d lat = d north / (M + h),    d lon = d east / ((N + h) cos lat),
//!
//! with the meridian and prime-vertical radii of curvature M and N at the height h of the
//! origin. Each step is evaluated at its midpoint (two fixed-point passes), second order in the
//! slow variables: over the <= 20 m steps the error is far below a micrometre. Checkpoints every
//! <= 20 m and at every segment boundary hold (lat, lon, gamma); a pose anywhere is one step from
//! the checkpoint before it, so positions are continuous and the same from every caller.

use libm::{ceil, cos, sin, sqrt};
use std::vec::Vec;

use wsnav_core::geo::{WGS84_A_M, WGS84_E2};

use crate::track::Track;

/// Longest step between checkpoints (m).
const STEP_M: f64 = 20.0;

#[derive(Clone, Copy, Debug)]
struct Checkpoint {
    /// Arc length along the unrolled route (m).
    s_m: f64,
    /// Arc length within the lap (m).
    s_in_lap_m: f64,
    /// Segment holding the stretch from here to the next checkpoint.
    segment: usize,
    lat_rad: f64,
    lon_rad: f64,
    gamma_rad: f64,
}

/// Geodetic position and heading offset of the route at one arc length.
#[derive(Clone, Copy, Debug)]
#[expect(clippy::struct_field_names, reason = "units as suffixes, the house style")]
pub(crate) struct OnEarth {
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Local yaw minus the route's plane yaw (rad): the accumulated meridian convergence.
    pub gamma_rad: f64,
}

/// See the module docs.
#[derive(Clone, Debug)]
pub(crate) struct Earth {
    height_m: f64,
    checkpoints: Vec<Checkpoint>,
}

/// One midpoint step from `(lat, lon, gamma)` by the route-frame displacement `(de, dn)` (m).
fn step(from: OnEarth, de_m: f64, dn_m: f64, height_m: f64) -> OnEarth {
    let (mut dlat, mut dlon, mut dgamma) = (0.0, 0.0, 0.0);
    for _ in 0..2 {
        let lat = from.lat_rad + 0.5 * dlat;
        let gamma = from.gamma_rad + 0.5 * dgamma;
        let (sg, cg) = (sin(gamma), cos(gamma));
        let east = cg * de_m - sg * dn_m;
        let north = sg * de_m + cg * dn_m;
        let sl = sin(lat);
        let w = 1.0 - WGS84_E2 * sl * sl;
        let n = WGS84_A_M / sqrt(w);
        let m = WGS84_A_M * (1.0 - WGS84_E2) / (w * sqrt(w));
        dlat = north / (m + height_m);
        dlon = east / ((n + height_m) * cos(lat));
        dgamma = -sl * dlon;
    }
    OnEarth { lat_rad: from.lat_rad + dlat, lon_rad: from.lon_rad + dlon, gamma_rad: from.gamma_rad + dgamma }
}

impl Earth {
    /// Lay `track` out from `(lat0, lon0)` (rad) at height `height_m` over `total_m` of driving
    /// (a closed track is unrolled lap after lap).
    pub(crate) fn new(track: &Track, lat0_rad: f64, lon0_rad: f64, height_m: f64, total_m: f64) -> Self {
        let lap_m = track.length_m();
        let laps = if track.closed() { (ceil(total_m / lap_m) as usize).max(1) } else { 1 };
        let spans: Vec<(f64, f64)> = track.segment_spans().collect();
        let mut checkpoints = Vec::with_capacity(spans.len() * laps + (total_m / STEP_M) as usize + 1);
        let mut here = OnEarth { lat_rad: lat0_rad, lon_rad: lon0_rad, gamma_rad: 0.0 };
        for lap in 0..laps {
            let base = lap as f64 * lap_m;
            for (segment, &(s0, len)) in spans.iter().enumerate() {
                let steps = (ceil(len / STEP_M) as usize).max(1);
                let mut from = s0;
                for j in 1..=steps {
                    checkpoints.push(Checkpoint {
                        s_m: base + from,
                        s_in_lap_m: from,
                        segment,
                        lat_rad: here.lat_rad,
                        lon_rad: here.lon_rad,
                        gamma_rad: here.gamma_rad,
                    });
                    let to = if j == steps { s0 + len } else { s0 + len * j as f64 / steps as f64 };
                    let (de, dn) = track.displacement_in_segment(segment, from, to);
                    here = step(here, de, dn, height_m);
                    from = to;
                }
            }
        }
        // The end: a checkpoint in the last segment, at its end.
        let last = spans.len() - 1;
        checkpoints.push(Checkpoint {
            s_m: laps as f64 * lap_m,
            s_in_lap_m: spans[last].0 + spans[last].1,
            segment: last,
            lat_rad: here.lat_rad,
            lon_rad: here.lon_rad,
            gamma_rad: here.gamma_rad,
        });
        Self { height_m, checkpoints }
    }

    /// Geodetic position and meridian convergence at unrolled arc length `s_m` (held at the
    /// ends outside the laid-out stretch).
    pub(crate) fn at(&self, track: &Track, s_m: f64) -> OnEarth {
        let i = self.checkpoints.partition_point(|c| c.s_m <= s_m).saturating_sub(1);
        let c = &self.checkpoints[i];
        let from = OnEarth { lat_rad: c.lat_rad, lon_rad: c.lon_rad, gamma_rad: c.gamma_rad };
        let ds = s_m - c.s_m;
        if ds <= 0.0 || i + 1 == self.checkpoints.len() {
            return from;
        }
        let (de, dn) = track.displacement_in_segment(c.segment, c.s_in_lap_m, c.s_in_lap_m + ds);
        step(from, de, dn, self.height_m)
    }

    /// Number of checkpoints (memory check).
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.checkpoints.len()
    }
}

/// Geodetic point (deg, deg, m) of an ECEF position (m) in closed form (Vermeille 2004,
/// "Computing geodetic coordinates from geocentric coordinates", J. Geodesy 78): exact in exact
/// arithmetic, a few times cheaper than the fixed-point iteration of
/// [`wsnav_core::geo::geodetic_from_ecef`] and equal to it to far below a micrometre anywhere
/// within tens of km of the surface (not near the Earth's centre).
pub(crate) fn geodetic_from_ecef(x: f64, y: f64, z: f64) -> (f64, f64, f64) {
    let e4 = WGS84_E2 * WGS84_E2;
    let a2 = WGS84_A_M * WGS84_A_M;
    let rho2 = x * x + y * y;
    let p = rho2 / a2;
    let q = (1.0 - WGS84_E2) / a2 * z * z;
    let r = (p + q - e4) / 6.0;
    let s = e4 * p * q / (4.0 * r * r * r);
    let t = libm::cbrt(1.0 + s + sqrt(s * (2.0 + s)));
    let u = r * (1.0 + t + 1.0 / t);
    let v = sqrt(u * u + e4 * q);
    let w = WGS84_E2 * (u + v - q) / (2.0 * v);
    let k = sqrt(u + v + w * w) - w;
    let d = k * sqrt(rho2) / (k + WGS84_E2);
    let dz = libm::hypot(d, z);
    let lat = 2.0 * libm::atan2(z, d + dz);
    let lon = libm::atan2(y, x);
    let h = (k + WGS84_E2 - 1.0) / k * dz;
    (lat.to_degrees(), lon.to_degrees(), h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::route::Leg;
    use nalgebra::Vector3;
    use wsnav_core::geo::{Geodetic, ecef_from_geodetic};

    fn ecef(e: &Earth, s: OnEarth) -> Vector3<f64> {
        ecef_from_geodetic(&Geodetic {
            lat_deg: s.lat_rad.to_degrees(),
            lon_deg: s.lon_rad.to_degrees(),
            alt_m: e.height_m,
        })
    }

    #[test]
    fn closed_form_geodetic_matches_the_iteration() {
        let mut rng = wsnav_core::rng::Rng::new(3);
        for _ in 0..20_000 {
            let g = Geodetic {
                lat_deg: rng.uniform_in(-89.9, 89.9),
                lon_deg: rng.uniform_in(-180.0, 180.0),
                alt_m: rng.uniform_in(-500.0, 50_000.0),
            };
            let p = ecef_from_geodetic(&g);
            let (lat, lon, h) = geodetic_from_ecef(p.x, p.y, p.z);
            let it = wsnav_core::geo::geodetic_from_ecef(&p);
            // 1e-12 deg is 0.1 um on the ground.
            assert!((lat - it.lat_deg).abs() < 1e-12 && (lat - g.lat_deg).abs() < 1e-12, "{g:?} {lat}");
            assert!((lon - it.lon_deg).abs() < 1e-12, "{g:?} {lon}");
            assert!((h - it.alt_m).abs() < 1e-7 && (h - g.alt_m).abs() < 1e-7, "{g:?} {h} {}", it.alt_m);
        }
    }

    #[test]
    fn a_straight_is_a_geodesic_and_lengths_are_surface_lengths() {
        // 400 km north-east from 50 N: compare with the great-ellipse-free check that a
        // geodesic's Clairaut constant N cos(lat) sin(azimuth) is conserved, and that the
        // surface length of the path equals the route length.
        let legs = [Leg::Straight { length_m: 400_000.0 }];
        let (track, _) = Track::from_legs(0.7, &legs, false).unwrap();
        let earth = Earth::new(&track, 50_f64.to_radians(), 8_f64.to_radians(), 200.0, 400_000.0);
        assert!(earth.len() > 19_000 && earth.len() < 21_000);
        let clairaut = |s: f64| {
            let p = earth.at(&track, s);
            let azimuth = core::f64::consts::FRAC_PI_2 - (0.7 + p.gamma_rad);
            let sl = sin(p.lat_rad);
            let n = WGS84_A_M / sqrt(1.0 - WGS84_E2 * sl * sl);
            (n + 200.0) * cos(p.lat_rad) * sin(azimuth)
        };
        let c0 = clairaut(0.0);
        let (mut length, mut last) = (0.0, ecef(&earth, earth.at(&track, 0.0)));
        let mut s: f64 = 0.0;
        while s < 400_000.0 {
            s += 7.3;
            let p = ecef(&earth, earth.at(&track, s.min(400_000.0)));
            length += (p - last).norm();
            last = p;
            assert!((clairaut(s.min(400_000.0)) / c0 - 1.0).abs() < 1e-9);
        }
        assert!((length - 400_000.0).abs() < 1e-3, "{length}");
    }
}
