//! The filters a session runs, chosen by name at run time, and their state whatever its size.

use crate::calibration::Calibration;
use crate::error::Result;
use crate::filter::{
    Config, Estimate, Filter, Fused, FusedFilter, Gyro, GyroEquivalent, GyroEquivalentFilter, GyroFilter,
    Model, Outcome, Stats, Wheelspeed, WheelspeedEquivalent, WheelspeedEquivalentFilter, WheelspeedFilter,
    in_f64,
};
use crate::geo::{EnuFrame, Geodetic};
use crate::measurement::{Measurement, Stamped};

/// Which filter to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum FilterKind {
    /// Wheel-speed heading, individual radii (paper section 4).
    Wheelspeed,
    /// Gyro heading with scale and bias, individual radii (paper section 5).
    Gyro,
    /// Wheel-speed heading, one equivalent radius (eq. 46 baseline).
    WheelspeedEquivalent,
    /// Gyro heading, one equivalent radius (eq. 46 baseline).
    GyroEquivalent,
    /// Heading from the gyro and the wheels together, each weighted by its learnt noise, with
    /// the radii, the gyro's scale and bias and the effective track (beyond the paper). Without
    /// gyro samples it is the wheel-speed filter with the effective track.
    Fused,
}

impl FilterKind {
    /// All kinds: the fused filter, the paper's two, their baselines.
    pub const ALL: [Self; 5] =
        [Self::Fused, Self::Wheelspeed, Self::Gyro, Self::WheelspeedEquivalent, Self::GyroEquivalent];

    /// The paper's two filters (section 4 and 5), what `both` names.
    pub const PAPER: [Self; 2] = [Self::Wheelspeed, Self::Gyro];

    /// Name used on the command line and in Python.
    pub fn name(self) -> &'static str {
        match self {
            Self::Wheelspeed => crate::filter::Wheelspeed::NAME,
            Self::Gyro => crate::filter::Gyro::NAME,
            Self::WheelspeedEquivalent => crate::filter::WheelspeedEquivalent::NAME,
            Self::GyroEquivalent => crate::filter::GyroEquivalent::NAME,
            Self::Fused => crate::filter::Fused::NAME,
        }
    }

    /// Parse [`FilterKind::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The filter's state names, in order ([`Model::STATE_NAMES`]).
    pub const fn state_names(self) -> &'static [&'static str] {
        match self {
            Self::Wheelspeed => crate::filter::Wheelspeed::STATE_NAMES,
            Self::Gyro => crate::filter::Gyro::STATE_NAMES,
            Self::WheelspeedEquivalent => crate::filter::WheelspeedEquivalent::STATE_NAMES,
            Self::GyroEquivalent => crate::filter::GyroEquivalent::STATE_NAMES,
            Self::Fused => crate::filter::Fused::STATE_NAMES,
        }
    }

    /// True for the kinds that need a gyro (the fused filter uses one where it is, and runs
    /// on the wheels alone without).
    pub fn uses_gyro(self) -> bool {
        matches!(self, Self::Gyro | Self::GyroEquivalent)
    }

    /// True for the kinds that take a gyro's samples into their heading when there are any.
    pub fn takes_gyro(self) -> bool {
        self.uses_gyro() || self == Self::Fused
    }
}

/// The scalar a filter computes in (see [`crate::real`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Scalar {
    /// Double precision, the default.
    #[default]
    F64,
    /// Single precision (a single-precision FPU's): measurements, configuration and estimates
    /// stay `f64`; the smoother is for `f64` filters only. Snapshots say their scalar and
    /// restore in it only.
    F32,
}

impl Scalar {
    /// Both, the default first.
    pub const ALL: [Self; 2] = [Self::F64, Self::F32];

    /// The scalar `S` is.
    pub const fn of<S: crate::real::Real>() -> Self {
        if S::SINGLE { Self::F32 } else { Self::F64 }
    }

    /// Name used on the command line and in Python: `"f64"`, `"f32"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        }
    }

    /// Parse [`Scalar::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// One of the five filters, in one of the two scalars, chosen at run time.
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[expect(
    clippy::large_enum_variant,
    reason = "no_std and allocation-free: no Box; a session holds one filter, a few kB at most (the smoother's tape sizes the EKFs by their states)"
)]
pub enum AnyFilter {
    /// See [`WheelspeedFilter`].
    Wheelspeed(WheelspeedFilter),
    /// See [`GyroFilter`].
    Gyro(GyroFilter),
    /// See [`WheelspeedEquivalentFilter`].
    WheelspeedEquivalent(WheelspeedEquivalentFilter),
    /// See [`GyroEquivalentFilter`].
    GyroEquivalent(GyroEquivalentFilter),
    /// See [`FusedFilter`].
    Fused(FusedFilter),
    /// [`WheelspeedFilter`] in `f32`.
    WheelspeedF32(Filter<6, Wheelspeed, f32>),
    /// [`GyroFilter`] in `f32`.
    GyroF32(Filter<7, Gyro, f32>),
    /// [`WheelspeedEquivalentFilter`] in `f32`.
    WheelspeedEquivalentF32(Filter<4, WheelspeedEquivalent, f32>),
    /// [`GyroEquivalentFilter`] in `f32`.
    GyroEquivalentF32(Filter<6, GyroEquivalent, f32>),
    /// [`FusedFilter`] in `f32`.
    FusedF32(Filter<9, Fused, f32>),
}

/// The variant of `$kind` in `$scalar`, made by `$make`, an expression over `$F`, the variant's
/// filter type (`F::new(config)?`, `F::restore(bytes, config)?`).
macro_rules! build {
    ($scalar:expr, $kind:expr, $F:ident => $make:expr) => {
        match ($scalar, $kind) {
            (Scalar::F64, FilterKind::Wheelspeed) => {
                type $F = WheelspeedFilter;
                Self::Wheelspeed($make)
            }
            (Scalar::F64, FilterKind::Gyro) => {
                type $F = GyroFilter;
                Self::Gyro($make)
            }
            (Scalar::F64, FilterKind::WheelspeedEquivalent) => {
                type $F = WheelspeedEquivalentFilter;
                Self::WheelspeedEquivalent($make)
            }
            (Scalar::F64, FilterKind::GyroEquivalent) => {
                type $F = GyroEquivalentFilter;
                Self::GyroEquivalent($make)
            }
            (Scalar::F64, FilterKind::Fused) => {
                type $F = FusedFilter;
                Self::Fused($make)
            }
            (Scalar::F32, FilterKind::Wheelspeed) => {
                type $F = Filter<6, Wheelspeed, f32>;
                Self::WheelspeedF32($make)
            }
            (Scalar::F32, FilterKind::Gyro) => {
                type $F = Filter<7, Gyro, f32>;
                Self::GyroF32($make)
            }
            (Scalar::F32, FilterKind::WheelspeedEquivalent) => {
                type $F = Filter<4, WheelspeedEquivalent, f32>;
                Self::WheelspeedEquivalentF32($make)
            }
            (Scalar::F32, FilterKind::GyroEquivalent) => {
                type $F = Filter<6, GyroEquivalent, f32>;
                Self::GyroEquivalentF32($make)
            }
            (Scalar::F32, FilterKind::Fused) => {
                type $F = Filter<9, Fused, f32>;
                Self::FusedF32($make)
            }
        }
    };
}

impl AnyFilter {
    /// A new filter of `kind`.
    pub fn new(kind: FilterKind, config: Config) -> Result<Self> {
        Self::new_in(kind, Scalar::F64, config)
    }

    /// A new filter of `kind` computing in `scalar`.
    pub fn new_in(kind: FilterKind, scalar: Scalar, config: Config) -> Result<Self> {
        Ok(build!(scalar, kind, F => F::new(config)?))
    }

    /// [`AnyFilter::warm_start`] computing in `scalar`.
    pub fn warm_start_in(
        kind: FilterKind,
        scalar: Scalar,
        config: Config,
        calibration: &Calibration,
    ) -> Result<Self> {
        Ok(build!(scalar, kind, F => F::warm_start(config, calibration)?))
    }

    /// A new filter of `kind` that starts from `calibration` (see
    /// [`Filter::warm_start`](crate::filter::Filter::warm_start)).
    pub fn warm_start(kind: FilterKind, config: Config, calibration: &Calibration) -> Result<Self> {
        Self::warm_start_in(kind, Scalar::F64, config, calibration)
    }

    /// See [`Filter::snapshot`](crate::filter::Filter::snapshot): the same bytes as the
    /// filter's own, in either scalar.
    #[cfg(feature = "serde")]
    pub fn snapshot(&self, buf: &mut [u8]) -> Result<usize> {
        each!(self, f => f.snapshot(buf))
    }

    /// The filter of whichever kind and scalar a
    /// [`Filter::snapshot`](crate::filter::Filter::snapshot) (or [`AnyFilter::snapshot`]) was
    /// taken of, for `config`.
    #[cfg(feature = "serde")]
    pub fn restore(bytes: &[u8], config: &Config) -> Result<Self> {
        let header = crate::snapshot::peek(bytes)?;
        Ok(build!(header.scalar, header.kind, F => F::restore(bytes, config)?))
    }

    /// [`AnyFilter::restore`] for a filter computing in `scalar`: a snapshot taken in the other
    /// is refused ([`Error::Snapshot`](crate::Error::Snapshot) naming both scalars).
    #[cfg(feature = "serde")]
    pub fn restore_in(bytes: &[u8], scalar: Scalar, config: &Config) -> Result<Self> {
        crate::snapshot::check_scalar(crate::snapshot::peek(bytes)?.scalar, scalar)?;
        Self::restore(bytes, config)
    }

    /// See [`Filter::calibration`](crate::filter::Filter::calibration).
    pub fn calibration(&self) -> Option<Calibration> {
        each!(self, f => f.calibration())
    }

    /// See [`Filter::gnss_velocity_latency_s`](crate::filter::Filter::gnss_velocity_latency_s).
    pub fn gnss_velocity_latency_s(&self) -> (Option<f64>, f64) {
        each!(self, f => f.gnss_velocity_latency_s())
    }

    /// Which filter this is.
    pub fn kind(&self) -> FilterKind {
        match self {
            Self::Wheelspeed(_) | Self::WheelspeedF32(_) => FilterKind::Wheelspeed,
            Self::Gyro(_) | Self::GyroF32(_) => FilterKind::Gyro,
            Self::WheelspeedEquivalent(_) | Self::WheelspeedEquivalentF32(_) => {
                FilterKind::WheelspeedEquivalent
            }
            Self::GyroEquivalent(_) | Self::GyroEquivalentF32(_) => FilterKind::GyroEquivalent,
            Self::Fused(_) | Self::FusedF32(_) => FilterKind::Fused,
        }
    }

    /// The scalar this filter computes in.
    pub fn scalar(&self) -> Scalar {
        match self {
            Self::Wheelspeed(_)
            | Self::Gyro(_)
            | Self::WheelspeedEquivalent(_)
            | Self::GyroEquivalent(_)
            | Self::Fused(_) => Scalar::F64,
            _ => Scalar::F32,
        }
    }

    /// See [`Filter::push`](crate::filter::Filter::push).
    pub fn push(&mut self, m: &Stamped<Measurement>) -> Result<Outcome> {
        each!(self, f => f.push(m))
    }

    /// See [`Filter::estimate`](crate::filter::Filter::estimate).
    pub fn estimate(&self) -> Option<Estimate> {
        each!(self, f => f.estimate())
    }

    /// See [`Filter::frame`](crate::filter::Filter::frame).
    pub fn frame(&self) -> Option<&EnuFrame> {
        each!(self, f => f.frame())
    }

    /// See [`Filter::gyro_noise`](crate::filter::Filter::gyro_noise).
    pub fn gyro_noise(&self) -> Option<crate::filter::GyroNoise> {
        each!(self, f => f.gyro_noise())
    }

    /// See [`Filter::stats`](crate::filter::Filter::stats).
    pub fn stats(&self) -> Stats {
        each!(self, f => f.stats())
    }

    /// See [`Filter::config`](crate::filter::Filter::config).
    pub fn config(&self) -> &Config {
        each!(self, f => f.config())
    }

    /// See [`Filter::wheel_sensor_stuck`](crate::filter::Filter::wheel_sensor_stuck).
    pub fn wheel_sensor_stuck(&self) -> bool {
        each!(self, f => f.wheel_sensor_stuck())
    }

    /// See [`Filter::wheel_angles_at`](crate::filter::Filter::wheel_angles_at).
    pub fn wheel_angles_at(&self, stamp_ns: i64) -> Option<crate::check::WheelAngles> {
        each!(self, f => f.wheel_angles_at(stamp_ns))
    }

    /// See [`Filter::follow_mean_radius`](crate::filter::Filter::follow_mean_radius).
    pub fn follow_mean_radius(&mut self, mean_m: f64) -> Result<()> {
        each!(self, f => f.follow_mean_radius(mean_m))
    }

    /// See [`Filter::follow_track`](crate::filter::Filter::follow_track).
    pub fn follow_track(&mut self, track_m: f64) -> Result<()> {
        each!(self, f => f.follow_track(track_m))
    }

    /// See [`Filter::follow_gyro_scale`](crate::filter::Filter::follow_gyro_scale).
    pub fn follow_gyro_scale(&mut self, scale: f64) -> Result<()> {
        each!(self, f => f.follow_gyro_scale(scale))
    }

    /// See [`Filter::restart_radii`](crate::filter::Filter::restart_radii).
    pub fn restart_radii(&mut self, mean_m: f64, difference: f64, sigma_m: f64) -> Result<()> {
        each!(self, f => f.restart_radii(mean_m, difference, sigma_m))
    }

    /// See [`Filter::drop_calibration`](crate::filter::Filter::drop_calibration).
    pub fn drop_calibration(&mut self) -> Result<()> {
        each!(self, f => f.drop_calibration())
    }

    /// See [`Filter::reopen_radii`](crate::filter::Filter::reopen_radii).
    pub fn reopen_radii(&mut self, variance_m2: [f64; 3]) -> Result<()> {
        each!(self, f => f.reopen_radii(variance_m2))
    }

    /// The state and covariance diagonal of the initialised filter.
    pub fn state_summary(&self) -> Option<StateSnapshot> {
        self.with_state(StateSnapshot::of)
    }

    /// [`Self::estimate`] and [`Self::state_summary`] from one copy of the EKF at the latest
    /// sample (each would take the summed wheel steps and the batched covariance on its own).
    pub fn estimate_and_state(&self) -> Option<(Estimate, StateSnapshot)> {
        each!(self, f => f.ekf().and_then(|e| {
            let state = StateSnapshot::of(in_f64(e.state()).as_slice(), in_f64(e.covariance()).as_slice());
            Some((f.estimate_of(&e)?, state))
        }))
    }

    /// `f(state, covariance)` of the initialised filter: the state in
    /// [`FilterKind::state_names`] order and the `n x n` covariance, column-major (it is
    /// symmetric, so row-major too), whatever the filter's size.
    pub fn with_state<R>(&self, f: impl FnOnce(&[f64], &[f64]) -> R) -> Option<R> {
        each!(self, filter => filter.ekf().map(|e| f(in_f64(e.state()).as_slice(), in_f64(e.covariance()).as_slice())))
    }

    /// Geodetic position of an estimate (see [`Filter::geodetic`](crate::filter::Filter::geodetic)).
    pub fn geodetic(&self, estimate: &Estimate) -> Option<Geodetic> {
        each!(self, f => f.geodetic(estimate))
    }

    /// Antenna position of an estimate (ENU, m).
    pub fn antenna_position(&self, estimate: &Estimate) -> (f64, f64) {
        each!(self, f => f.antenna_position(estimate))
    }
}

/// The largest state of the filters [`AnyFilter`] can hold, from their models.
pub const STATE_CAPACITY: usize = {
    let mut max = 0;
    let mut i = 0;
    while i < FilterKind::ALL.len() {
        let n = FilterKind::ALL[i].state_names().len();
        if n > max {
            max = n;
        }
        i += 1;
    }
    max
};

/// A filter's full state and covariance diagonal, whatever its size: what adapters export.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StateSnapshot {
    #[cfg_attr(feature = "serde", serde(deserialize_with = "crate::bounded::at_most::<STATE_CAPACITY, _>"))]
    len: usize,
    state: [f64; STATE_CAPACITY],
    variances: [f64; STATE_CAPACITY],
}

impl StateSnapshot {
    /// A snapshot of state `x` and the diagonal of its `n x n` covariance `p` (column-major).
    fn of(x: &[f64], p: &[f64]) -> Self {
        let n = x.len().min(STATE_CAPACITY);
        let mut s = Self { len: n, state: [0.0; STATE_CAPACITY], variances: [0.0; STATE_CAPACITY] };
        for i in 0..n {
            s.state[i] = x[i];
            s.variances[i] = p[i * x.len() + i];
        }
        s
    }

    /// A snapshot of `state` and `variances` (the first [`STATE_CAPACITY`] of each).
    pub fn from_slices(state: &[f64], variances: &[f64]) -> Self {
        let len = state.len().min(variances.len()).min(STATE_CAPACITY);
        let mut s = Self { len, state: [0.0; STATE_CAPACITY], variances: [0.0; STATE_CAPACITY] };
        s.state[..len].copy_from_slice(&state[..len]);
        s.variances[..len].copy_from_slice(&variances[..len]);
        s
    }

    /// The state, in the estimate's `state_names` order.
    pub fn state(&self) -> &[f64] {
        &self.state[..self.len]
    }

    /// The covariance diagonal, same order.
    pub fn variances(&self) -> &[f64] {
        &self.variances[..self.len]
    }

    /// The state called `name` in `names` (the filter's [`FilterKind::state_names`]) and its
    /// 1-sigma, if the filter has it (`"track_m"`: the effective track).
    pub fn named(&self, names: &[&str], name: &str) -> Option<(f64, f64)> {
        let i = names.iter().position(|n| *n == name).filter(|&i| i < self.len)?;
        Some((self.state[i], libm::sqrt(self.variances[i].max(0.0))))
    }
}
