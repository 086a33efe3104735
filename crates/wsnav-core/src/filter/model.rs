//! The four state layouts: the paper's two filters and their single-equivalent-radius baselines.

/// A state layout. `N` of [`Filter`](super::Filter) must equal [`Model::STATES`]; the filter
/// checks this at compile time.
///
/// State order: `[east_m, north_m, yaw_rad, radius_right_m, radius_left_m, inv_gyro_scale,
/// gyro_bias_over_scale_radps]`, without the left radius for the equivalent-radius models (the
/// single radius then serves both wheels) and without the last two for the wheel-speed models.
pub trait Model: Copy + core::fmt::Debug + Default + 'static {
    /// State size.
    const STATES: usize;
    /// Individual right and left radii (true) or one equivalent radius (false, eq. 46).
    const TWO_RADII: bool;
    /// Heading driven by a calibrated gyro (section 5) instead of the wheel difference (section 4).
    const GYRO: bool;
    /// Short name used by adapters (`"wheelspeed"`, `"gyro"`, ...).
    const NAME: &'static str;
    /// State names, in order, with units.
    const STATE_NAMES: &'static [&'static str];

    /// Index of the right-wheel radius.
    const RADIUS_RIGHT: usize = 3;
    /// Index of the left-wheel radius (the same as the right one for one equivalent radius).
    const RADIUS_LEFT: usize = if Self::TWO_RADII { 4 } else { 3 };
    /// Index of `1/a` (gyro models only).
    const INV_GYRO_SCALE: usize = Self::RADIUS_LEFT + 1;
    /// Index of `b/a` (gyro models only).
    const GYRO_BIAS_OVER_SCALE: usize = Self::RADIUS_LEFT + 2;
}

/// Wheel-speed heading filter, paper section 4, eq. 19-27: `[E, N, yaw, R_r, R_l]`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Wheelspeed;
impl Model for Wheelspeed {
    const STATES: usize = 5;
    const TWO_RADII: bool = true;
    const GYRO: bool = false;
    const NAME: &'static str = "wheelspeed";
    const STATE_NAMES: &'static [&'static str] =
        &["east_m", "north_m", "yaw_rad", "radius_right_m", "radius_left_m"];
}

/// Wheel-speed heading with one equivalent radius (eq. 46-47 baseline): `[E, N, yaw, R]`.
#[derive(Clone, Copy, Debug, Default)]
pub struct WheelspeedEquivalent;
impl Model for WheelspeedEquivalent {
    const STATES: usize = 4;
    const TWO_RADII: bool = false;
    const GYRO: bool = false;
    const NAME: &'static str = "wheelspeed-eq";
    const STATE_NAMES: &'static [&'static str] = &["east_m", "north_m", "yaw_rad", "radius_m"];
}

/// Gyro filter, paper section 5, eq. 38-45: `[E, N, yaw, R_r, R_l, 1/a, b/a]`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Gyro;
impl Model for Gyro {
    const STATES: usize = 7;
    const TWO_RADII: bool = true;
    const GYRO: bool = true;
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
pub struct GyroEquivalent;
impl Model for GyroEquivalent {
    const STATES: usize = 6;
    const TWO_RADII: bool = false;
    const GYRO: bool = true;
    const NAME: &'static str = "gyro-eq";
    const STATE_NAMES: &'static [&'static str] =
        &["east_m", "north_m", "yaw_rad", "radius_m", "inv_gyro_scale", "gyro_bias_over_scale_radps"];
}
