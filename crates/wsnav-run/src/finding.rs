//! The configuration check's findings ([`wsnav_core::check`]) in words, naming the key a user
//! fixes for the input at hand: the `[can]` signals of a CAN log, the `[joints]` and `[input]`
//! keys of a JointState log, the array arguments of a Python drive. Written once: the error a
//! run stops with ([`crate::RunError::Misconfigured`]) and the warnings it goes on with
//! ([`crate::Warning::Check`]) are these texts.

use core::fmt;

use wsnav_core::check::{Finding, Severity, WarmPart, WheelKind};
use wsnav_io::decode::{Axis, WheelVelocityUnit};

use crate::spec::{Input, RunSpec};

/// Where the wheels, the gyro and the GNSS of a run come from, for naming keys.
#[derive(Clone, Debug, PartialEq)]
pub enum Wiring {
    /// CAN frames through a DBC (a candump log, `can_msgs/msg/Frame` in MCAP).
    Can {
        /// `[can] rear_left`.
        rear_left: String,
        /// `[can] rear_right`.
        rear_right: String,
        /// `[can] speed_unit`, when set.
        speed_unit: Option<String>,
        /// `[can] yaw_rate`, when set.
        yaw_rate: Option<String>,
        /// `[can] yaw_rate_sign` is -1.
        yaw_rate_negated: bool,
        /// `[can] yaw_rate_unit`, when set.
        yaw_rate_unit: Option<String>,
    },
    /// ROS 2 messages (JointState, Imu, NavSatFix).
    Ros {
        /// `[joints] left`.
        left: String,
        /// `[joints] right`.
        right: String,
        /// JointState velocities are speeds in m/s (`[input] wheel_velocity_unit = "mps"`).
        velocity_mps: bool,
        /// `[input] imu_yaw_axis`.
        imu_axis: String,
    },
    /// Arrays handed to the run (a Python drive).
    Arrays,
}

impl Wiring {
    /// The wiring of `spec`'s input.
    pub fn of(spec: &RunSpec) -> Self {
        if let Some(w) = &spec.wiring {
            return w.clone();
        }
        if matches!(spec.input, Input::Memory { .. }) {
            return Self::Arrays;
        }
        let topics = &spec.config.topics;
        if let Some(c) = &topics.can {
            return Self::Can {
                rear_left: c.rear_left.clone(),
                rear_right: c.rear_right.clone(),
                speed_unit: c.speed_unit.clone(),
                yaw_rate: c.yaw_rate.clone(),
                yaw_rate_negated: c.yaw_rate_negate,
                yaw_rate_unit: c.yaw_rate_unit.clone(),
            };
        }
        let d = &topics.decode;
        let axis = match d.imu_axis.axis {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
        };
        Self::Ros {
            left: d.left_joint.clone(),
            right: d.right_joint.clone(),
            velocity_mps: d.wheel_velocity_unit == WheelVelocityUnit::Mps,
            imu_axis: format!("{}{axis}", if d.imu_axis.negate { "-" } else { "" }),
        }
    }
}

/// A finding in words, for the input's wiring.
#[derive(Clone, Copy, Debug)]
pub struct Described<'a> {
    /// What was found.
    pub finding: &'a Finding,
    /// Where the data came from.
    pub wiring: &'a Wiring,
}

impl Described<'_> {
    /// The key (or argument) to fix first, as config errors name theirs (`vehicle.track_m`,
    /// `can.rear_left`, Python's `wheel_left`).
    pub fn key(&self) -> String {
        let w = self.wiring;
        let key = match (self.finding, w) {
            (Finding::WheelYaw { .. }, Wiring::Can { .. }) => "can.rear_left",
            (Finding::WheelYaw { .. }, Wiring::Ros { .. }) => "joints.left",
            (
                Finding::WheelYaw { .. } | Finding::SpeedScale { wheels: WheelKind::Speeds, .. },
                Wiring::Arrays,
            ) => "wheel_left",
            (Finding::SpeedScale { wheels: WheelKind::Speeds, .. }, Wiring::Can { .. }) => "can.speed_unit",
            (Finding::SpeedScale { wheels: WheelKind::Speeds, .. }, Wiring::Ros { .. }) => {
                "input.wheel_velocity_unit"
            }
            (Finding::SpeedScale { .. }, _) => "vehicle.wheel_radius_m",
            (Finding::Track { .. }, _) => "vehicle.track_m",
            (Finding::GyroScale { scale, .. }, Wiring::Can { .. }) => {
                if *scale < 0.0 {
                    "can.yaw_rate_sign"
                } else {
                    "can.yaw_rate_unit"
                }
            }
            (Finding::GyroScale { .. }, Wiring::Ros { .. }) => "input.imu_yaw_axis",
            (Finding::GyroScale { .. }, Wiring::Arrays) => "gyro_yaw_rate_radps",
            (Finding::PositionScale { .. }, Wiring::Arrays) => "fix_lat_deg",
            (Finding::PositionScale { .. }, _) => "topics.gnss_fix",
            (Finding::WarmStart { .. }, _) => "calibration",
        };
        key.to_owned()
    }
}

/// Per cent, signed.
fn pct(ratio: f64) -> f64 {
    (ratio - 1.0) * 100.0
}

impl fmt::Display for Described<'_> {
    #[allow(clippy::too_many_lines)]
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let w = self.wiring;
        match *self.finding {
            Finding::WheelYaw { ratio, sigma } => {
                let (left, right) = match w {
                    Wiring::Can { rear_left, rear_right, .. } => (
                        format!("[can] rear_left = \"{rear_left}\""),
                        format!("rear_right = \"{rear_right}\""),
                    ),
                    Wiring::Ros { left, right, .. } => {
                        (format!("[joints] left = \"{left}\""), format!("right = \"{right}\""))
                    }
                    Wiring::Arrays => ("wheel_left".to_owned(), "wheel_right".to_owned()),
                };
                if ratio < 0.0 {
                    write!(
                        f,
                        "rear_left and rear_right look exchanged: the wheel yaw rate is the GNSS course rate times \
                         {ratio:.2} (+- {sigma:.2}); exchange {left} and {right}"
                    )
                } else {
                    write!(
                        f,
                        "the rear wheels hardly turn apart in turns: the wheel yaw rate is the GNSS course rate times \
                         {ratio:.2} (+- {sigma:.2}), a rear axle's is 1: are {left} and {right} one wheel, or not \
                         rear wheels?"
                    )
                }
            }
            Finding::SpeedScale { severity, scale, sigma, wheel_radius_m, wheels } => {
                let implied_m = scale * wheel_radius_m;
                let speeds = wheels == WheelKind::Speeds;
                let fast = 1.0 / scale;
                write!(
                    f,
                    "the GNSS speed is {scale:.3} (+- {sigma:.3}) times the wheel speed at vehicle.wheel_radius_m = \
                     {wheel_radius_m} m"
                )?;
                if speeds {
                    write!(f, ": the wheel speeds read {fast:.2} times the GNSS speed")?;
                    let hint = if (fast - 3.6).abs() < 0.2 {
                        " (km/h read as m/s)"
                    } else if (fast - 1.0 / 3.6).abs() < 0.02 {
                        " (m/s read as km/h)"
                    } else if (fast - 1.609).abs() < 0.06 {
                        " (mph read as km/h)"
                    } else if (fast - 2.237).abs() < 0.08 {
                        " (mph read as m/s)"
                    } else {
                        ""
                    };
                    f.write_str(hint)?;
                    match w {
                        Wiring::Can { speed_unit: Some(u), .. } => {
                            write!(f, "; check [can] speed_unit = \"{u}\"")?;
                        }
                        Wiring::Can { rear_left, .. } => {
                            write!(f, "; check the DBC's unit of {rear_left} (or set [can] speed_unit)")?;
                        }
                        Wiring::Ros { .. } => {
                            f.write_str("; check [input] wheel_velocity_unit = \"mps\" (JointState velocities in m/s)")?;
                        }
                        Wiring::Arrays => write!(
                            f,
                            "; wheel_left and wheel_right (wheel_kind \"speed_mps\") take m/s{}",
                            if (fast - 3.6).abs() < 0.2 { ": divide km/h by 3.6" } else { "" }
                        )?,
                    }
                } else {
                    write!(f, ": the wheels turn as if their radius were {implied_m:.3} m")?;
                    let key = match w {
                        Wiring::Arrays => {
                            "; check vehicle.wheel_radius_m, and that wheel_left and wheel_right are in rad (rad/s)"
                        }
                        _ => {
                            "; check vehicle.wheel_radius_m (and [input] ticks_per_rev, wheel_velocity_unit)"
                        }
                    };
                    f.write_str(key)?;
                }
                if severity == Severity::Warning {
                    write!(f, "; the filter takes the data's radius ({implied_m:.3} m)")?;
                }
                Ok(())
            }
            Finding::Track { severity, configured_m, data_m, sigma_m } => {
                write!(
                    f,
                    "vehicle.track_m = {configured_m} m, but the wheels imply an effective track of {data_m:.2} m (+- \
                     {sigma_m:.2} m, {:+.0} %)",
                    pct(data_m / configured_m)
                )?;
                if severity == Severity::Warning {
                    write!(f, "; the filter takes {data_m:.2} m")
                } else {
                    write!(f, "; set vehicle.track_m = {data_m:.2}")
                }
            }
            Finding::GyroScale { severity, scale, sigma } => {
                let (unit, sign) = match w {
                    Wiring::Can { yaw_rate_unit, yaw_rate_negated, yaw_rate, .. } => (
                        format!(
                            "check [can] yaw_rate_unit{} (the DBC's unit of {})",
                            yaw_rate_unit.as_ref().map(|u| format!(" = \"{u}\"")).unwrap_or_default(),
                            yaw_rate.as_deref().unwrap_or("the yaw rate")
                        ),
                        format!(
                            "set [can] yaw_rate_sign = {} (now {})",
                            if *yaw_rate_negated { "1.0" } else { "-1.0" },
                            if *yaw_rate_negated { "-1.0" } else { "1.0" }
                        ),
                    ),
                    Wiring::Ros { imu_axis, .. } => (
                        "the IMU's angular velocity must be rad/s".to_owned(),
                        format!(
                            "set [input] imu_yaw_axis = \"{}\" (now \"{imu_axis}\": the IMU is mounted upside down?)",
                            imu_axis.strip_prefix('-').map_or_else(|| format!("-{imu_axis}"), str::to_owned)
                        ),
                    ),
                    Wiring::Arrays => (
                        "gyro_yaw_rate_radps takes rad/s".to_owned(),
                        "gyro_yaw_rate_radps is counter-clockwise positive: negate it".to_owned(),
                    ),
                };
                write!(f, "the gyro's yaw rate is the GNSS course rate times {scale:.3} (+- {sigma:.3})")?;
                if scale < 0.0 {
                    write!(f, ": it turns the other way; {sign}")
                } else if severity == Severity::Error {
                    let hint = if (scale - 57.3).abs() < 5.0 {
                        " (deg/s read as rad/s)"
                    } else if (scale - 1.0 / 57.3).abs() < 0.003 {
                        " (rad/s read as deg/s)"
                    } else {
                        ""
                    };
                    write!(f, "{hint}: a gyro's scale is within a few per cent of 1; {unit}")
                } else {
                    write!(f, " ({:+.0} % from 1); the filter takes the data's scale", pct(scale))
                }
            }
            Finding::PositionScale { ratio } => {
                write!(
                    f,
                    "the GNSS positions move {ratio:.3} times as far as the GNSS speed says the car drove{}",
                    if (ratio - 1.0 / 57.3).abs() < 0.005 {
                        ": latitude and longitude in radians?"
                    } else {
                        ""
                    }
                )?;
                match w {
                    Wiring::Arrays => f.write_str("; fix_lat_deg and fix_lon_deg take degrees"),
                    _ => f.write_str("; check the GNSS positions' units (degrees)"),
                }
            }
            Finding::WarmStart { part, calibration, data, sigma } => {
                let (what, unit, digits) = match part {
                    WarmPart::MeanRadius => ("mean rear radius", " m", 4),
                    WarmPart::Differential => ("relative radius difference (right - left) / mean", "", 4),
                    WarmPart::GyroScale => ("gyro scale", "", 4),
                };
                write!(
                    f,
                    "the calibration it started from disagrees with the GNSS: its {what} is {calibration:.digits$}{unit}, \
                     the drive's {data:.digits$}{unit} (+- {sigma:.digits$}): another car's calibration, or a tyre \
                     changed; dropped, the filter started cold"
                )
            }
        }
    }
}
