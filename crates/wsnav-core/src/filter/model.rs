//! The state layouts, composed of parts: the pose `[east, north, yaw]` (always first), then a
//! radii part (two individual rear radii, or one equivalent radius, eq. 46), then a heading part
//! (the wheels, with no states of their own, or a gyro with `[1/a, b/a]`, eq. 38-41).
//!
//! Each part supplies its own motion as linear forms of the state ([`Lin`]): the radii part the
//! travel and the wheel-difference yaw of a wheel-angle increment (eq. 26-27), the gyro part
//! the yaw of a gyro-angle increment (eq. 39-41). The filter never asks which kind of model it
//! runs: it asks the heading part for a gyro yaw and, when there is none (no gyro, or a stale or
//! faulty one), takes the wheels' (a choice between two heading parts, not a flag). Every index
//! a part uses lies inside its own span, and the spans tile the state: [`Model::STATES`] is
//! checked against the filter's `N` at compile time, so no model can name a state it lacks.

use nalgebra::{SMatrix, SVector};

use super::config::Tuning;
use super::linear::Lin;
use crate::calibration::GyroCalibration;
use crate::ekf::Ekf;
use crate::error::Result;
use crate::real::Real;

/// Index of east (m) in every layout.
pub const EAST: usize = 0;
/// Index of north (m) in every layout.
pub const NORTH: usize = 1;
/// Index of yaw (rad) in every layout.
pub const YAW: usize = 2;
/// First index of the radii part in every layout.
pub const RADII: usize = 3;

/// The variance `sigma^2` of a tuned standard deviation, squared in the filter's scalar.
pub(crate) fn variance<S: Real>(sigma: f64) -> S {
    let sigma = S::of(sigma);
    sigma * sigma
}

/// Wheel-angle increments over an interval (rad), or wheel rates (rad/s) for an interval of 1 s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WheelTurn<S = f64> {
    /// Rear-left angle increment (rad).
    pub left_rad: S,
    /// Rear-right angle increment (rad).
    pub right_rad: S,
}

/// The raw gyro over an interval: its integral (rad) and the interval (s) the bias acts over.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GyroTurn<S = f64> {
    /// Integral of the raw gyro rate over the interval (rad).
    pub angle_rad: S,
    /// Duration over which the bias acts (s); 0 while standing, where the car cannot turn.
    pub bias_s: S,
}

impl WheelTurn {
    /// This turn in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> WheelTurn<S> {
        WheelTurn { left_rad: S::of(self.left_rad), right_rad: S::of(self.right_rad) }
    }
}

impl GyroTurn {
    /// This turn in the scalar `S`.
    pub fn to_scalar<S: Real>(&self) -> GyroTurn<S> {
        GyroTurn { angle_rad: S::of(self.angle_rad), bias_s: S::of(self.bias_s) }
    }
}

/// The rear radii.
pub trait Radii: Copy + core::fmt::Debug + Default + 'static {
    /// States of this part.
    const LEN: usize;
    /// True when the part tells the two radii apart, so that the wheel difference observes
    /// their difference (the eq. 43 wheel-versus-gyro measurement needs it).
    const INDIVIDUAL: bool;
    /// The right radius (m) as a linear form of the state.
    fn right<const N: usize, S: Real>(x: &SVector<S, N>) -> Lin<N, S>;
    /// The left radius (m) as a linear form of the state.
    fn left<const N: usize, S: Real>(x: &SVector<S, N>) -> Lin<N, S>;
    /// True when the part learns the effective track (a state after the radii).
    const TRACK: bool = false;
    /// The effective rear track (m) as a linear form of the state: the learnt one, or the
    /// configured `configured_m` for parts that do not learn it.
    fn track<const N: usize, S: Real>(_x: &SVector<S, N>, configured_m: S) -> Lin<N, S> {
        Lin::constant(configured_m)
    }
    /// Set the part's states from radii `[right, left]` with covariance `p2` (m^2).
    fn set<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        radii: [S; 2],
        p2: [[S; 2]; 2],
    );
}

/// The rear radii `[right, left]` and their covariance (m, m^2), whatever the radii part.
pub fn radii_covariance<M: Model, const N: usize, S: Real>(
    x: &SVector<S, N>,
    p: &SMatrix<S, N, N>,
) -> ([S; 2], [[S; 2]; 2]) {
    let (r, l) = (M::Radii::right(x), M::Radii::left(x));
    let cov = |a: &Lin<N, S>, b: &Lin<N, S>| (a.grad.transpose() * p * b.grad)[(0, 0)];
    ([r.value, l.value], [[cov(&r, &r), cov(&r, &l)], [cov(&l, &r), cov(&l, &l)]])
}

/// Two individual radii `[R_r, R_l]` (paper section 4).
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Individual;
impl Radii for Individual {
    const LEN: usize = 2;
    const INDIVIDUAL: bool = true;
    fn right<const N: usize, S: Real>(x: &SVector<S, N>) -> Lin<N, S> {
        Lin::state(x, RADII)
    }
    fn left<const N: usize, S: Real>(x: &SVector<S, N>) -> Lin<N, S> {
        Lin::state(x, RADII + 1)
    }
    fn set<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        radii: [S; 2],
        p2: [[S; 2]; 2],
    ) {
        x[RADII] = radii[0];
        x[RADII + 1] = radii[1];
        for (i, row) in p2.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                p[(RADII + i, RADII + j)] = *v;
            }
        }
    }
}

/// Two individual radii and the effective track, `[R_r, R_l, tw]` (beyond the paper: a
/// spec-sheet track is centimetres off, and tyre scrub makes the track the wheel difference
/// implies differ from the geometric one; the GNSS course rate in turns observes it).
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct IndividualTrack;
/// Index of the effective track within [`IndividualTrack`] (from [`RADII`]).
const TRACK_IN_RADII: usize = 2;
impl Radii for IndividualTrack {
    const LEN: usize = 3;
    const INDIVIDUAL: bool = true;
    const TRACK: bool = true;
    fn right<const N: usize, S: Real>(x: &SVector<S, N>) -> Lin<N, S> {
        Lin::state(x, RADII)
    }
    fn left<const N: usize, S: Real>(x: &SVector<S, N>) -> Lin<N, S> {
        Lin::state(x, RADII + 1)
    }
    fn track<const N: usize, S: Real>(x: &SVector<S, N>, _configured_m: S) -> Lin<N, S> {
        Lin::state(x, RADII + TRACK_IN_RADII)
    }
    fn set<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        radii: [S; 2],
        p2: [[S; 2]; 2],
    ) {
        Individual::set(x, p, radii, p2);
    }
}

/// Index of the effective track in a layout whose radii part learns it.
pub const fn track_index<M: Model>() -> Option<usize> {
    if M::Radii::TRACK { Some(RADII + TRACK_IN_RADII) } else { None }
}

/// One equivalent radius `[R]` for both wheels (eq. 46-47 baseline).
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Equivalent;
impl Radii for Equivalent {
    const LEN: usize = 1;
    const INDIVIDUAL: bool = false;
    fn right<const N: usize, S: Real>(x: &SVector<S, N>) -> Lin<N, S> {
        Lin::state(x, RADII)
    }
    fn left<const N: usize, S: Real>(x: &SVector<S, N>) -> Lin<N, S> {
        Lin::state(x, RADII)
    }
    fn set<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        radii: [S; 2],
        p2: [[S; 2]; 2],
    ) {
        // The mean of the two, with the variance of that mean.
        x[RADII] = S::of(0.5) * (radii[0] + radii[1]);
        p[(RADII, RADII)] = S::of(0.25) * (p2[0][0] + p2[0][1] + p2[1][0] + p2[1][1]);
    }
}

/// What drives heading besides the wheels.
pub trait Heading: Copy + core::fmt::Debug + Default + 'static {
    /// States of this part.
    const LEN: usize;
    /// True when the part's last state is the wheel-heading offset of the fused model (see
    /// [`FusedHeading`]).
    const WHEEL_OFFSET: bool = false;
    /// The place of the gyro bias `b/a` in this part, if it has one.
    const GYRO_BIAS: Option<usize> = None;
    /// The yaw of a gyro turn (rad, eq. 39-41) with this part's states at `at`; `None` when the
    /// part has no gyro, so the wheels drive heading.
    fn gyro_yaw<const N: usize, S: Real>(
        x: &SVector<S, N>,
        at: usize,
        gyro: &GyroTurn<S>,
    ) -> Option<Lin<N, S>>;
    /// Initial state and variance of the part's states.
    fn initialise<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        at: usize,
        t: &Tuning,
    );
    /// Process noise of the part's states over `dt_s` (paper eq. 34, 36).
    fn process_noise<const N: usize, S: Real>(q: &mut SVector<S, N>, at: usize, t: &Tuning, dt_s: S);
    /// Reopen the part's states to their initial variances, uncorrelated (after a gyro fault,
    /// when the calibration may have been dragged before the fault showed).
    fn reopen<const N: usize, S: Real>(ekf: &mut Ekf<N, S>, at: usize, t: &Tuning) -> Result<()>;
    /// Gyro scale `a` and bias `b` (rad/s) of eq. 38, for the gyro part.
    fn scale_and_bias<const N: usize, S: Real>(x: &SVector<S, N>, at: usize) -> Option<(S, S)>;
    /// The raw gyro integral (rad) a still car gives over `t_s`, `b t`, for the gyro part.
    fn still_angle_rad<const N: usize, S: Real>(x: &SVector<S, N>, at: usize, t_s: S) -> Option<S> {
        Self::scale_and_bias(x, at).map(|(_, bias)| bias * t_s)
    }
    /// The part's calibration, for the gyro part.
    fn calibration<const N: usize, S: Real>(
        x: &SVector<S, N>,
        p: &SMatrix<S, N, N>,
        at: usize,
    ) -> Option<GyroCalibration>;
    /// Start the part's states from a calibration, its covariance plus `inflation` on the
    /// diagonal (in the part's state units squared).
    fn warm<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        at: usize,
        calibration: &GyroCalibration,
        inflation: [S; 2],
    );
}

/// Heading from the wheel difference alone (paper section 4): no states.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WheelHeading;
impl Heading for WheelHeading {
    const LEN: usize = 0;
    fn gyro_yaw<const N: usize, S: Real>(_: &SVector<S, N>, _: usize, _: &GyroTurn<S>) -> Option<Lin<N, S>> {
        None
    }
    fn initialise<const N: usize, S: Real>(
        _: &mut SVector<S, N>,
        _: &mut SMatrix<S, N, N>,
        _: usize,
        _: &Tuning,
    ) {
    }
    fn process_noise<const N: usize, S: Real>(_: &mut SVector<S, N>, _: usize, _: &Tuning, _: S) {}
    fn reopen<const N: usize, S: Real>(_: &mut Ekf<N, S>, _: usize, _: &Tuning) -> Result<()> {
        Ok(())
    }
    fn scale_and_bias<const N: usize, S: Real>(_: &SVector<S, N>, _: usize) -> Option<(S, S)> {
        None
    }
    fn calibration<const N: usize, S: Real>(
        _: &SVector<S, N>,
        _: &SMatrix<S, N, N>,
        _: usize,
    ) -> Option<GyroCalibration> {
        None
    }
    fn warm<const N: usize, S: Real>(
        _: &mut SVector<S, N>,
        _: &mut SMatrix<S, N, N>,
        _: usize,
        _: &GyroCalibration,
        _: [S; 2],
    ) {
    }
}

/// A yaw gyro with scale and bias, `[1/a, b/a]` (paper section 5, `r_meas = a r + b`).
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GyroHeading;
impl Heading for GyroHeading {
    const LEN: usize = 2;
    const GYRO_BIAS: Option<usize> = Some(1);
    fn gyro_yaw<const N: usize, S: Real>(
        x: &SVector<S, N>,
        at: usize,
        gyro: &GyroTurn<S>,
    ) -> Option<Lin<N, S>> {
        // eq. 39-41: psi' = (1/a) r_meas - b/a, integrated over the turn.
        Some(Lin::state(x, at) * gyro.angle_rad - Lin::state(x, at + 1) * gyro.bias_s)
    }
    fn initialise<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        at: usize,
        t: &Tuning,
    ) {
        x[at] = S::one();
        x[at + 1] = S::zero();
        p[(at, at)] = variance(t.initial_inv_gyro_scale_sigma);
        p[(at + 1, at + 1)] = variance(t.initial_gyro_bias_sigma_radps);
    }
    fn process_noise<const N: usize, S: Real>(q: &mut SVector<S, N>, at: usize, t: &Tuning, dt_s: S) {
        q[at] = variance::<S>(t.process_inv_gyro_scale_per_sqrt_s) * dt_s;
        q[at + 1] = variance::<S>(t.process_gyro_bias_radps_per_sqrt_s) * dt_s;
    }
    fn reopen<const N: usize, S: Real>(ekf: &mut Ekf<N, S>, at: usize, t: &Tuning) -> Result<()> {
        ekf.reset_block(&[at], variance(t.initial_inv_gyro_scale_sigma))?;
        ekf.reset_block(&[at + 1], variance(t.initial_gyro_bias_sigma_radps))
    }
    fn scale_and_bias<const N: usize, S: Real>(x: &SVector<S, N>, at: usize) -> Option<(S, S)> {
        let inv_a = x[at];
        Some((S::one() / inv_a, x[at + 1] / inv_a))
    }
    fn calibration<const N: usize, S: Real>(
        x: &SVector<S, N>,
        p: &SMatrix<S, N, N>,
        at: usize,
    ) -> Option<GyroCalibration> {
        let (scale, bias_radps) = Self::scale_and_bias(x, at)?;
        let p = |i: usize, j: usize| p[(at + i, at + j)].to_f64();
        let state_covariance = [[p(0, 0), p(0, 1)], [p(1, 0), p(1, 1)]];
        Some(GyroCalibration { scale: scale.to_f64(), bias_radps: bias_radps.to_f64(), state_covariance })
    }
    fn warm<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        at: usize,
        calibration: &GyroCalibration,
        inflation: [S; 2],
    ) {
        let scale = S::of(calibration.scale);
        x[at] = S::one() / scale;
        x[at + 1] = S::of(calibration.bias_radps) / scale;
        for i in 0..2 {
            for j in 0..2 {
                p[(at + i, at + j)] = S::of(calibration.state_covariance[i][j]);
            }
            p[(at + i, at + i)] += inflation[i];
        }
    }
}

/// The fused model's heading part: the gyro's `[1/a, b/a]` (eq. 38-41) and the wheel-heading
/// offset `d = psi_w - psi` (rad): the heading the wheel difference alone would give (eq. 26,
/// integrated from the same start) minus the filter's heading, which the gyro drives.
///
/// Two heading sources, each a random walk of its own about the true heading (the gyro's angle
/// random walk; the wheels' slip, bumps and road), tied by one measurement: `d = 0` up to the
/// wheels' quantisation, which does not accumulate (paper section 3: the integrated wheel
/// angle is within a tick of the truth, however long the drive). So the update weights the two
/// by their noise, and the wheels, whose error is bounded, hold the heading over long outages
/// where a gyro's random walk grows, while the gyro carries it through bumps and turns. With `psi`
/// driven by the gyro (noise `q_g`) and `psi_w` by the wheels (noise `q_w`), `d` takes
/// `q_w + q_g` with a covariance `-q_g` to `psi` (see `transition`).
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FusedHeading;
impl Heading for FusedHeading {
    const LEN: usize = 3;
    const WHEEL_OFFSET: bool = true;
    const GYRO_BIAS: Option<usize> = GyroHeading::GYRO_BIAS;
    fn gyro_yaw<const N: usize, S: Real>(
        x: &SVector<S, N>,
        at: usize,
        gyro: &GyroTurn<S>,
    ) -> Option<Lin<N, S>> {
        GyroHeading::gyro_yaw(x, at, gyro)
    }
    fn initialise<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        at: usize,
        t: &Tuning,
    ) {
        GyroHeading::initialise(x, p, at, t);
        // The wheels start from the filter's heading: no offset, and no uncertainty in it
        // beyond the first wheel sample's quantisation (added where the filter knows its tick).
        x[at + 2] = S::zero();
        p[(at + 2, at + 2)] = S::zero();
    }
    fn process_noise<const N: usize, S: Real>(q: &mut SVector<S, N>, at: usize, t: &Tuning, dt_s: S) {
        // The offset's noise is the transition's (it depends on which source drives heading).
        GyroHeading::process_noise(q, at, t, dt_s);
    }
    fn reopen<const N: usize, S: Real>(ekf: &mut Ekf<N, S>, at: usize, t: &Tuning) -> Result<()> {
        GyroHeading::reopen(ekf, at, t)
    }
    fn scale_and_bias<const N: usize, S: Real>(x: &SVector<S, N>, at: usize) -> Option<(S, S)> {
        GyroHeading::scale_and_bias(x, at)
    }
    fn calibration<const N: usize, S: Real>(
        x: &SVector<S, N>,
        p: &SMatrix<S, N, N>,
        at: usize,
    ) -> Option<GyroCalibration> {
        GyroHeading::calibration(x, p, at)
    }
    fn warm<const N: usize, S: Real>(
        x: &mut SVector<S, N>,
        p: &mut SMatrix<S, N, N>,
        at: usize,
        calibration: &GyroCalibration,
        inflation: [S; 2],
    ) {
        GyroHeading::warm(x, p, at, calibration, inflation);
    }
}

/// A state layout: the pose, a [`Radii`] part and a [`Heading`] part. `N` of
/// [`Filter`](super::Filter) must equal [`Model::STATES`]; the filter checks this at compile time.
pub trait Model: Copy + core::fmt::Debug + Default + 'static {
    /// The radii part, at [`RADII`].
    type Radii: Radii;
    /// The heading part, at [`Model::HEADING`].
    type Heading: Heading;
    /// Short name used by adapters (`"wheelspeed"`, `"gyro"`, ...).
    const NAME: &'static str;
    /// State names, in order, with units.
    const STATE_NAMES: &'static [&'static str];
    /// First index of the heading part.
    const HEADING: usize = RADII + Self::Radii::LEN;
    /// State size.
    const STATES: usize = Self::HEADING + Self::Heading::LEN;
    /// The wheel difference calibrates the heading part (eq. 43, 45): the heading part has states
    /// to calibrate, and the radii part tells the two wheels apart (with one equivalent radius
    /// the wheel difference carries no usable yaw: section 5, such systems use the gyro alone).
    const WHEELS_CALIBRATE_HEADING: bool = Self::Radii::INDIVIDUAL && Self::Heading::LEN > 0;
    /// Index of the wheel-heading offset, in the fused layout ([`FusedHeading`]).
    const WHEEL_OFFSET: Option<usize> =
        if Self::Heading::WHEEL_OFFSET { Some(Self::HEADING + Self::Heading::LEN - 1) } else { None };
    /// Index of the gyro bias `b/a` in the fused layout, whose walk is learnt
    /// ([`super::bias_walk`]); the paper's gyro filter keeps the tuned walk.
    const FUSED_GYRO_BIAS: Option<usize> = match (Self::Heading::WHEEL_OFFSET, Self::Heading::GYRO_BIAS) {
        (true, Some(i)) => Some(Self::HEADING + i),
        _ => None,
    };
}

/// Wheel-speed heading filter, paper section 4, eq. 19-27, with the effective track learnt:
/// `[E, N, yaw, R_r, R_l, tw]`.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Wheelspeed;
impl Model for Wheelspeed {
    type Radii = IndividualTrack;
    type Heading = WheelHeading;
    const NAME: &'static str = "wheelspeed";
    const STATE_NAMES: &'static [&'static str] =
        &["east_m", "north_m", "yaw_rad", "radius_right_m", "radius_left_m", "track_m"];
}

/// The fused filter (beyond the paper): heading from the gyro and the wheel difference
/// together, each weighted by its own noise ([`FusedHeading`]), the effective track learnt:
/// `[E, N, yaw, R_r, R_l, tw, 1/a, b/a, d]`.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Fused;
impl Model for Fused {
    type Radii = IndividualTrack;
    type Heading = FusedHeading;
    const NAME: &'static str = "fused";
    const STATE_NAMES: &'static [&'static str] = &[
        "east_m",
        "north_m",
        "yaw_rad",
        "radius_right_m",
        "radius_left_m",
        "track_m",
        "inv_gyro_scale",
        "gyro_bias_over_scale_radps",
        "wheel_yaw_offset_rad",
    ];
}

/// Wheel-speed heading with one equivalent radius (eq. 46-47 baseline): `[E, N, yaw, R]`.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct WheelspeedEquivalent;
impl Model for WheelspeedEquivalent {
    type Radii = Equivalent;
    type Heading = WheelHeading;
    const NAME: &'static str = "wheelspeed-eq";
    const STATE_NAMES: &'static [&'static str] = &["east_m", "north_m", "yaw_rad", "radius_m"];
}

/// Gyro filter, paper section 5, eq. 38-45: `[E, N, yaw, R_r, R_l, 1/a, b/a]`.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Gyro;
impl Model for Gyro {
    type Radii = Individual;
    type Heading = GyroHeading;
    const NAME: &'static str = "gyro";
    const STATE_NAMES: &'static [&'static str] = &[
        "east_m",
        "north_m",
        "yaw_rad",
        "radius_right_m",
        "radius_left_m",
        "inv_gyro_scale",
        "gyro_bias_over_scale_radps",
    ];
}

/// Gyro filter with one equivalent radius (eq. 46-47 baseline): `[E, N, yaw, R, 1/a, b/a]`.
#[derive(Clone, Copy, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GyroEquivalent;
impl Model for GyroEquivalent {
    type Radii = Equivalent;
    type Heading = GyroHeading;
    const NAME: &'static str = "gyro-eq";
    const STATE_NAMES: &'static [&'static str] =
        &["east_m", "north_m", "yaw_rad", "radius_m", "inv_gyro_scale", "gyro_bias_over_scale_radps"];
}

/// The rear radii `(right, left)` (m) of a state.
pub fn radii<M: Model, const N: usize, S: Real>(x: &SVector<S, N>) -> (S, S) {
    (M::Radii::right(x).value, M::Radii::left(x).value)
}

/// The effective track (m): the learnt one, or `configured_m` where the model does not learn it.
pub fn track<M: Model, const N: usize, S: Real>(x: &SVector<S, N>, configured_m: S) -> S {
    M::Radii::track(x, configured_m).value
}

/// Rear-axle travel of a wheel turn, `(d_theta_r R_r + d_theta_l R_l) / 2` (eq. 27 times dt);
/// for wheel rates, the rear-axle speed.
pub fn travel<M: Model, const N: usize, S: Real>(x: &SVector<S, N>, w: &WheelTurn<S>) -> Lin<N, S> {
    (M::Radii::right(x) * w.right_rad + M::Radii::left(x) * w.left_rad) * S::of(0.5)
}

/// Yaw of a wheel turn from the wheel difference, `(d_theta_r R_r - d_theta_l R_l) / tw`
/// (eq. 26 times dt); for wheel rates, the wheels' yaw rate (eq. 3). `track_m` is the configured
/// track, which a radii part that learns it ignores.
///
/// With a learnt track, `turned_rad` (when given) is the turn the partial in the track is taken
/// at, `-turned / tw`, in place of the wheels' own: a turn measured by something that does not
/// depend on the radii (the gyro's, the GNSS course's). While the radii's difference is still
/// wrong the wheels turn on every straight, and a partial taken there would tie the track to
/// turns never driven: every later course or wheel-heading innovation would move it (on a
/// straight highway it ran 20 % off). The value is the wheels' either way.
pub fn wheel_yaw<M: Model, const N: usize, S: Real>(
    x: &SVector<S, N>,
    w: &WheelTurn<S>,
    track_m: S,
    turned_rad: Option<S>,
) -> Lin<N, S> {
    let difference = M::Radii::right(x) * w.right_rad - M::Radii::left(x) * w.left_rad;
    if !M::Radii::TRACK {
        return difference.over(track_m);
    }
    let track = M::Radii::track(x, track_m);
    let mut yaw = difference / track;
    if let (Some(turned), Some(i)) = (turned_rad, track_index::<M>()) {
        yaw.grad[i] = -turned / track.value;
    }
    yaw
}

/// The yaw of an interval: the gyro part's when it has a gyro turn to give, else the wheels'
/// (with `turned_rad` as in [`wheel_yaw`]). The flag says which one it was (the yaw's process
/// noise depends on it).
pub fn yaw<M: Model, const N: usize, S: Real>(
    x: &SVector<S, N>,
    w: &WheelTurn<S>,
    gyro: Option<&GyroTurn<S>>,
    track_m: S,
    turned_rad: Option<S>,
) -> (Lin<N, S>, bool) {
    match gyro.and_then(|g| M::Heading::gyro_yaw(x, M::HEADING, g)) {
        Some(y) => (y, true),
        None => (wheel_yaw::<M, N, S>(x, w, track_m, turned_rad), false),
    }
}
