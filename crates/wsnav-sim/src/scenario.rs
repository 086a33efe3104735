//! The named scenario families of the paper's section 7 (see DESIGN.md, "Scenario families").

use std::vec::Vec;

use super::track::DrivingStyle;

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
}

impl Scenario {
    /// Every scenario, in a fixed order.
    pub const ALL: [Scenario; 8] = [
        Self::Garage,
        Self::GarageBraking,
        Self::WideLot,
        Self::Commercial,
        Self::SpareTyre,
        Self::Ticks2000,
        Self::AntennaOverCg,
        Self::GyroMiscalibrated,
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
        }
    }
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
        },
        Scenario::WideLot => DrivingStyle {
            cruise_speed_mps: 10.5,
            lateral_accel_mps2: 3.8,
            throttle_accel_mps2: 1.0,
            coast_decel_mps2: 0.45,
            brake_decel_mps2: 1.6,
        },
        Scenario::Commercial => DrivingStyle {
            cruise_speed_mps: 12.8,
            lateral_accel_mps2: 3.5,
            throttle_accel_mps2: 1.2,
            coast_decel_mps2: 0.5,
            brake_decel_mps2: 2.8,
        },
        _ => DrivingStyle {
            cruise_speed_mps: 11.0,
            lateral_accel_mps2: 4.5,
            throttle_accel_mps2: 1.0,
            coast_decel_mps2: 0.45,
            brake_decel_mps2: 0.0,
        },
    }
}
