//! The named scenarios: the paper's section-7 families and stress cases (see DESIGN.md,
//! "Scenario families"), the route families beyond the paper's tracks, and the randomised one.

use std::vec::Vec;

use super::track::DrivingStyle;
use crate::{Route, RouteFamily, SimConfig};

/// A named drive: track, driving style, surface and sensor set-up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Scenario {
    /// Flat smooth garage roof, ~85 x 75 m loop at ~10 m/s, coasting into turns (no braking).
    Garage,
    /// The garage driven with braking before every turn (longitudinal slip of the rear wheels).
    GarageBraking,
    /// A larger lot (~150 x 100 m), occasional drainage bumps, rougher surface, some braking.
    WideLot,
    /// The outer loop of a commercial complex (~2 km lap, one right turn), speed bumps with wheel
    /// hop, road crown on the straights, braking for the turns, ~12-14 m/s.
    Commercial,
    /// The garage with a spare tyre: right rear radius 5 cm smaller than the left.
    SpareTyre,
    /// The garage with 2000 ticks/rev encoders instead of 100.
    Ticks2000,
    /// The garage with the GNSS antenna 1.4 m forward of the rear axle (over the CG).
    AntennaOverCg,
    /// The garage with a gyro whose scale is 2 % off (1.02) and bias 0.01 rad/s.
    GyroMiscalibrated,
    /// A town grid on the ellipsoid: blocks of 60-200 m, left and right turns, stops at some
    /// intersections, speed humps, road crown; 420 s from rest at up to 12 m/s.
    Town,
    /// A 12 km highway stretch at 25-33 m/s with gentle curves of radius 500-2000 m, expansion
    /// joints and road crown ([`SimConfig::highway`] for other lengths).
    Highway,
    /// Stop-and-go traffic: moves of 15-120 m at up to 9 m/s, braking at 3 m/s^2 to a standstill,
    /// dwells of 2-30 s; 360 s.
    StopAndGo,
    /// Reversing out of a parking space (a few metres backwards at 1.5 m/s with a turn), then a
    /// town drive; 300 s.
    Reversing,
    /// A figure of eight with lobes of radius 15-35 m, turning right and left in turn; 300 s from
    /// rest on a smooth surface.
    FigureEight,
    /// Everything drawn from the seed: [`SimConfig::random`].
    Random,
}

impl Scenario {
    /// The paper's eight (its tracks and stress cases), in a fixed order: what the README's
    /// results table iterates.
    pub const PAPER: [Scenario; 8] = [
        Self::Garage,
        Self::GarageBraking,
        Self::WideLot,
        Self::Commercial,
        Self::SpareTyre,
        Self::Ticks2000,
        Self::AntennaOverCg,
        Self::GyroMiscalibrated,
    ];

    /// Every scenario, in a fixed order: the paper's eight, then the route families, then
    /// [`Scenario::Random`].
    pub const ALL: [Scenario; 14] = [
        Self::Garage,
        Self::GarageBraking,
        Self::WideLot,
        Self::Commercial,
        Self::SpareTyre,
        Self::Ticks2000,
        Self::AntennaOverCg,
        Self::GyroMiscalibrated,
        Self::Town,
        Self::Highway,
        Self::StopAndGo,
        Self::Reversing,
        Self::FigureEight,
        Self::Random,
    ];

    /// Short kebab-case name, as the CLI and Python take it.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Garage => "garage",
            Self::GarageBraking => "garage-braking",
            Self::WideLot => "wide-lot",
            Self::Commercial => "commercial",
            Self::SpareTyre => "spare-tyre",
            Self::Ticks2000 => "ticks-2000",
            Self::AntennaOverCg => "antenna-cg",
            Self::GyroMiscalibrated => "gyro-miscalibrated",
            Self::Town => "town",
            Self::Highway => "highway",
            Self::StopAndGo => "stop-and-go",
            Self::Reversing => "reversing",
            Self::FigureEight => "figure-eight",
            Self::Random => "random",
        }
    }

    /// The scenario called `name` (see [`Scenario::name`]), or `None`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// One-line description for help texts and reports.
    pub fn description(&self) -> &'static str {
        match self {
            Self::Garage => "flat smooth garage roof loop at ~10 m/s, coasting into turns, ~2 km in 230 s",
            Self::GarageBraking => "garage loop with braking before every turn (rear wheel slip)",
            Self::WideLot => {
                "wide parking lot ~150 x 100 m, drainage bumps, rougher surface, some braking, 300 s"
            }
            Self::Commercial => {
                "commercial outer loop, 2 laps ~4 km in 350 s: speed bumps, road crown, braking"
            }
            Self::SpareTyre => "garage loop with the right rear radius 5 cm smaller (spare tyre)",
            Self::Ticks2000 => "garage loop with 2000 ticks/rev wheel encoders",
            Self::AntennaOverCg => "garage loop with the GNSS antenna 1.4 m ahead of the rear axle",
            Self::GyroMiscalibrated => "garage loop with gyro scale 1.02 and bias 0.01 rad/s",
            Self::Town => {
                "town grid on the ellipsoid, blocks of 60-200 m, left and right turns, stops at some \
                 intersections, speed humps and crown, from rest, up to 12 m/s, 420 s"
            }
            Self::Highway => {
                "12 km highway stretch at 25-33 m/s, gentle curves of radius 500-2000 m, expansion \
                 joints and crown, ~400 s"
            }
            Self::StopAndGo => {
                "stop-and-go traffic: moves of 15-120 m up to 9 m/s, braking at 3 m/s^2 to a \
                 standstill, dwells of 2-30 s, 360 s"
            }
            Self::Reversing => {
                "reversing a few metres out of a parking space with a turn (wheels turn backwards), \
                 then a town drive, 300 s"
            }
            Self::FigureEight => "figure of eight turning right then left, lobes of radius 15-35 m, 300 s",
            Self::Random => {
                "everything drawn from the seed: route family, lever arm, GNSS, gyro grade, wheels, \
                 surface (SimConfig::random)"
            }
        }
    }

    /// True for the paper's eight ([`Scenario::PAPER`]), laid out in the tangent plane.
    pub fn is_paper(&self) -> bool {
        Self::PAPER.contains(self)
    }
}

/// Seed of the fixed routes of the named route families (their noise follows the config's seed).
pub(crate) const FAMILY_ROUTE_SEED: u64 = 0x5eed_0000_0000_0001;

/// Length (m) of a route that cannot run out within `duration_s` at `top_mps`, with 10 minutes
/// to spare (for protocols that lengthen the drive, such as `study::paper_protocol`). The route
/// generators draw leg after leg, so a longer route only adds legs: the drive is the same.
pub(crate) fn route_length_m(duration_s: f64, top_mps: f64) -> f64 {
    (duration_s + 600.0) * top_mps + 200.0
}

/// Route, driving style, surface and duration of the named route families; sensors stay the
/// defaults of [`SimConfig::new`].
pub(crate) fn family_defaults(config: &mut SimConfig) {
    let town_style = DrivingStyle {
        cruise_speed_mps: 12.0,
        lateral_accel_mps2: 3.5,
        throttle_accel_mps2: 1.5,
        coast_decel_mps2: 0.45,
        brake_decel_mps2: 2.5,
        reverse_speed_mps: 1.5,
    };
    let town_surface = |config: &mut SimConfig| {
        config.surface.micro_slip = 0.001;
        config.surface.bump_extra_left_m = 0.02;
        config.surface.bump_extra_right_m = 0.015;
        config.surface.bump_extra_sigma_m = 0.006;
        config.surface.crown_radius_offset_m = [15e-6, -15e-6];
    };
    let family = match config.scenario {
        Scenario::Town => {
            config.duration_s = 420.0;
            config.driving = town_style;
            town_surface(config);
            RouteFamily::Town
        }
        Scenario::Highway => {
            config.set_highway(12.0);
            return;
        }
        Scenario::StopAndGo => {
            config.duration_s = 360.0;
            config.driving = DrivingStyle {
                cruise_speed_mps: 9.0,
                throttle_accel_mps2: 1.8,
                brake_decel_mps2: 3.0,
                ..town_style
            };
            town_surface(config);
            RouteFamily::StopAndGo
        }
        Scenario::Reversing => {
            config.duration_s = 300.0;
            config.driving = town_style;
            town_surface(config);
            RouteFamily::Reversing
        }
        Scenario::FigureEight => {
            config.duration_s = 300.0;
            config.driving = DrivingStyle {
                cruise_speed_mps: 10.0,
                lateral_accel_mps2: 4.0,
                throttle_accel_mps2: 1.2,
                brake_decel_mps2: 2.0,
                ..town_style
            };
            RouteFamily::FigureEight
        }
        _ => return,
    };
    let length_m = route_length_m(config.duration_s, config.driving.cruise_speed_mps);
    config.route = Some(Route::generate(family, FAMILY_ROUTE_SEED, length_m));
}

/// Track geometry of a scenario: polygon (ENU m, counter-clockwise), corner radius (m), clothoid
/// length (m), bump positions as fractions of the lap.
pub(crate) struct Layout {
    pub vertices: Vec<[f64; 2]>,
    pub radius_m: f64,
    pub clothoid_m: f64,
    pub bump_fractions: Vec<f64>,
}

pub(crate) fn layout(scenario: Scenario) -> Layout {
    match scenario {
        Scenario::WideLot => Layout {
            vertices: std::vec![[-75.0, -50.0], [75.0, -50.0], [75.0, 50.0], [-75.0, 50.0]],
            radius_m: 14.0,
            clothoid_m: 7.0,
            bump_fractions: std::vec![0.09, 0.41, 0.62, 0.88],
        },
        Scenario::Commercial => Layout {
            vertices: std::vec![
                [-350.0, -160.0],
                [350.0, -160.0],
                [350.0, 40.0],
                [50.0, 40.0],
                [50.0, 160.0],
                [-350.0, 160.0],
            ],
            radius_m: 16.0,
            clothoid_m: 8.0,
            bump_fractions: std::vec![0.05, 0.14, 0.30, 0.45, 0.58, 0.72, 0.86, 0.95],
        },
        _ => Layout {
            vertices: std::vec![[-47.5, -40.0], [47.5, -40.0], [47.5, 40.0], [-47.5, 40.0]],
            radius_m: 13.0,
            clothoid_m: 6.0,
            bump_fractions: Vec::new(),
        },
    }
}

pub(crate) fn driving_style(scenario: Scenario) -> DrivingStyle {
    match scenario {
        Scenario::GarageBraking => DrivingStyle {
            cruise_speed_mps: 11.0,
            lateral_accel_mps2: 4.0,
            throttle_accel_mps2: 1.2,
            coast_decel_mps2: 0.45,
            brake_decel_mps2: 2.5,
            reverse_speed_mps: 1.5,
        },
        Scenario::WideLot => DrivingStyle {
            cruise_speed_mps: 10.5,
            lateral_accel_mps2: 3.8,
            throttle_accel_mps2: 1.0,
            coast_decel_mps2: 0.45,
            brake_decel_mps2: 1.6,
            reverse_speed_mps: 1.5,
        },
        Scenario::Commercial => DrivingStyle {
            cruise_speed_mps: 12.8,
            lateral_accel_mps2: 3.5,
            throttle_accel_mps2: 1.2,
            coast_decel_mps2: 0.5,
            brake_decel_mps2: 2.8,
            reverse_speed_mps: 1.5,
        },
        _ => DrivingStyle {
            cruise_speed_mps: 11.0,
            lateral_accel_mps2: 4.5,
            throttle_accel_mps2: 1.0,
            coast_decel_mps2: 0.45,
            brake_decel_mps2: 0.0,
            reverse_speed_mps: 1.5,
        },
    }
}
