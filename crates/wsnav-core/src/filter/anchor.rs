//! Keeping the filter's plane local. The filter works in an ENU tangent plane, which is exact at
//! its origin and bends away from the Earth with distance (a point 100 km away lies ~800 m above
//! the plane, and positions taken in the plane are ~12 m off there). So once the car is more
//! than [`REANCHOR_M`] from the origin, the origin moves to the car's latest fix and the state
//! and covariance are carried across: position through the exact change of ENU frames (a 3D
//! rotation and translation, the car at the fix's height), yaw by the turn of the east axis
//! between the two frames (meridian convergence), `P = J P J^T`.

use libm::atan2;
use nalgebra::{SMatrix, Vector3};

use super::model::{EAST, Model, NORTH, YAW};
use super::transition::flush;
use super::{Filter, in_f64, wrap_angle};
use crate::error::Result;
use crate::geo::{EnuFrame, Geodetic};
use crate::real::{self, Real};

/// The frame moves once the car is this far from its origin (m): the plane's error at 2 km is
/// a tenth of a millimetre.
pub(crate) const REANCHOR_M: f64 = 2_000.0;

impl<const N: usize, M: Model, S: Real, C: super::ConfigStore> Filter<N, M, S, C> {
    /// Move the origin to `fix` (the latest fix, `fix_up_m` its height in the current frame)
    /// when the car is far from the current origin; true when it moved.
    pub(super) fn reanchor_near(&mut self, fix: &Geodetic, fix_up_m: f64) -> Result<bool> {
        // (The frame, 128 B, is copied only once it is to move.)
        let far = self.frame.is_some()
            && self.ekf.as_ref().is_some_and(|e| {
                let (east, north) = (e.state()[EAST], e.state()[NORTH]);
                if S::SINGLE {
                    // (In S: the same test but at the boundary, where either answer is right.)
                    east * east + north * north > S::of(REANCHOR_M * REANCHOR_M)
                } else {
                    libm::hypot(east.to_f64(), north.to_f64()) > REANCHOR_M
                }
            });
        if !far {
            return Ok(false);
        }
        let Some(old) = self.frame else { return Ok(false) };
        self.flush_wheels()?;
        let Some(ekf) = flush(&mut self.ekf, &mut self.deferred)? else {
            return Ok(false);
        };
        let new = EnuFrame::new_in::<S>(*fix);
        if S::SINGLE {
            // In S (a single-precision FPU's firmware links no f64 sine, cosine or arctangent
            // for it): the position through the geodetic point of the `_in` forms, the
            // directions through the frames' turn in S.
            let turn = old.turn_to_in::<S>(&new);
            let state = ekf.state();
            let enu = Vector3::new(state[EAST].to_f64(), state[NORTH].to_f64(), fix_up_m);
            let p = new.enu_from_geodetic_in::<S>(&old.geodetic_from_enu_in::<S>(&enu));
            let (s, c) = real::sin_cos(state[YAW]);
            let heading = turn * Vector3::new(c, s, S::zero());
            let mut next = *state;
            next[EAST] = S::of(p.x);
            next[NORTH] = S::of(p.y);
            next[YAW] = wrap_angle(real::atan2(heading.y, heading.x));
            let mut j = SMatrix::<S, N, N>::identity();
            j[(EAST, EAST)] = turn[(0, 0)];
            j[(NORTH, EAST)] = turn[(1, 0)];
            j[(EAST, NORTH)] = turn[(0, 1)];
            j[(NORTH, NORTH)] = turn[(1, 1)];
            ekf.transform(&next, &j)?;
            self.frame = Some(new);
            self.stats.frame_moves += 1;
            return Ok(true);
        }
        let x = in_f64(ekf.state());
        // New ENU of an old ENU vector (a position) and of an old ENU direction.
        let position =
            |e: f64, n: f64| new.enu_from_geodetic(&old.geodetic_from_enu(&Vector3::new(e, n, fix_up_m)));
        let rotate = |v: Vector3<f64>| new.enu_from_ecef_vector(&(old.ecef_from_enu_rotation() * v));
        let p = position(x[EAST], x[NORTH]);
        let (s, c) = libm::sincos(x[YAW]);
        let heading = rotate(Vector3::new(c, s, 0.0));
        let mut next = x;
        next[EAST] = p.x;
        next[NORTH] = p.y;
        next[YAW] = wrap_angle(atan2(heading.y, heading.x));
        // Horizontal displacements map through the rotation's horizontal block; yaw moves with
        // the frame's turn, whose derivative is 1 to the square of the plane's tilt.
        let east = rotate(Vector3::x());
        let north = rotate(Vector3::y());
        let mut j = SMatrix::<f64, N, N>::identity();
        j[(EAST, EAST)] = east.x;
        j[(NORTH, EAST)] = east.y;
        j[(EAST, NORTH)] = north.x;
        j[(NORTH, NORTH)] = north.y;
        ekf.transform(&next.map(S::of), &j.map(S::of))?;
        self.frame = Some(new);
        self.stats.frame_moves += 1;
        Ok(true)
    }
}
