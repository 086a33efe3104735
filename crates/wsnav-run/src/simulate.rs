//! The simulator's options as every face takes them (feature `sim`): the CLI's `simulate` and
//! Python's `wsnav.simulate` build one [`SimOptions`] and get one [`wsnav_sim::SimConfig`] from
//! it, with the same names, units (a puncture's drop and a tyre change's step in mm) and checks.

use wsnav_sim::{Puncture, RearWheel, Scenario, SimConfig, TyreChange};

use crate::error::RunError;

/// What to simulate; `None` keeps the scenario's value.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimOptions {
    /// The scenario's name ([`Scenario::name`]).
    pub scenario: String,
    /// Seed of every random process.
    pub seed: u64,
    /// Drive length (s).
    pub duration_s: Option<f64>,
    /// Wheel encoder sample rate (Hz).
    pub wheel_rate_hz: Option<f64>,
    /// Encoder ticks per wheel revolution.
    pub ticks_per_rev: Option<u32>,
    /// GNSS fix and velocity rate (Hz).
    pub gnss_rate_hz: Option<f64>,
    /// A slow puncture, `WHEEL:START_S:DURATION_S:DROP_MM` (`left:300:60:0.5`).
    pub puncture: Option<String>,
    /// A tyre change at the first standstill from AT_S on, `WHEEL:AT_S:STEP_MM`.
    pub tyre_change: Option<String>,
    /// True rear-left effective radius (m).
    pub radius_left_m: Option<f64>,
    /// True rear-right effective radius (m).
    pub radius_right_m: Option<f64>,
    /// True gyro scale factor `a` (r_meas = a r + b).
    pub gyro_scale: Option<f64>,
    /// True initial gyro bias `b` (rad/s).
    pub gyro_bias_radps: Option<f64>,
    /// Stamp of the first sample, seconds since the Unix epoch.
    pub start_s: Option<f64>,
    /// The vehicle's id (the log's metadata, a drive's `config.vehicle.id`).
    pub vehicle_id: Option<String>,
}

/// The option names, as the CLI spells them (`--radius-left`) and Python does
/// (`radius_left_m`), and their units: checked against both faces by a test.
pub const SIM_OPTIONS: [(&str, &str, &str); 15] = [
    ("--scenario", "scenario", ""),
    ("--seed", "seed", ""),
    ("--duration", "duration_s", "s"),
    ("--wheel-rate", "wheel_rate_hz", "Hz"),
    ("--ticks", "ticks_per_rev", ""),
    ("--gnss-rate", "gnss_rate_hz", "Hz"),
    ("--puncture", "puncture", "WHEEL:s:s:mm"),
    ("--tyre-change", "tyre_change", "WHEEL:s:mm"),
    ("--radius-left", "radius_left_m", "m"),
    ("--radius-right", "radius_right_m", "m"),
    ("--gyro-scale", "gyro_scale", ""),
    ("--gyro-bias", "gyro_bias_radps", "rad/s"),
    ("--start", "start_s", "s"),
    ("--vehicle-id", "vehicle_id", ""),
    ("--out", "-", ""),
];

/// The scenario by name, or a usage error listing the names.
pub fn scenario(name: &str) -> Result<Scenario, RunError> {
    Scenario::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Scenario::ALL.iter().map(Scenario::name).collect();
        RunError::Usage(format!("unknown scenario '{name}'; one of: {}", names.join(", ")))
    })
}

/// `WHEEL:numbers...` of a puncture or tyre change.
fn wheel_and_numbers(option: &str, text: &str, count: usize) -> Result<(RearWheel, Vec<f64>), RunError> {
    let bad = || {
        RunError::Usage(format!(
            "{option} '{text}': expected the wheel (left, right or both) followed by {count} numbers, ':'-separated"
        ))
    };
    let mut parts = text.split(':');
    let wheel = match parts.next().map(str::trim) {
        Some("left") => RearWheel::Left,
        Some("right") => RearWheel::Right,
        Some("both") => RearWheel::Both,
        _ => return Err(bad()),
    };
    let numbers: Vec<f64> =
        parts.map(|p| p.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    if numbers.len() != count || !numbers.iter().all(|v| v.is_finite()) {
        return Err(bad());
    }
    Ok((wheel, numbers))
}

impl SimOptions {
    /// The simulator's configuration, checked.
    pub fn config(&self) -> Result<SimConfig, RunError> {
        let mut config = SimConfig::new(scenario(&self.scenario)?, self.seed);
        if let Some(d) = self.duration_s {
            config.duration_s = d;
        }
        if let Some(r) = self.wheel_rate_hz {
            config.wheel_rate_hz = r;
        }
        if let Some(t) = self.ticks_per_rev {
            config.ticks_per_rev = t;
        }
        if let Some(r) = self.gnss_rate_hz {
            config.gnss_rate_hz = r;
        }
        if let Some(text) = &self.puncture {
            let (wheel, v) = wheel_and_numbers("--puncture", text, 3)?;
            config.tyres.puncture =
                Some(Puncture { wheel, start_s: v[0], duration_s: v[1], drop_m: v[2] * 1e-3 });
        }
        if let Some(text) = &self.tyre_change {
            let (wheel, v) = wheel_and_numbers("--tyre-change", text, 2)?;
            config.tyres.change = Some(TyreChange { wheel, at_s: v[0], step_m: v[1] * 1e-3 });
        }
        if let Some(r) = self.radius_left_m {
            config.vehicle.radius_left_m = r;
        }
        if let Some(r) = self.radius_right_m {
            config.vehicle.radius_right_m = r;
        }
        if let Some(a) = self.gyro_scale {
            config.gyro.scale = a;
        }
        if let Some(b) = self.gyro_bias_radps {
            config.gyro.bias_radps = b;
        }
        if let Some(s) = self.start_s {
            if !(s.is_finite() && (0.0..4e9).contains(&s)) {
                return Err(RunError::Usage(format!("--start {s}: seconds since the Unix epoch, 0..4e9")));
            }
            config.start_ns = (s * 1e9).round() as i64;
        }
        if let Some(id) = &self.vehicle_id {
            wsnav_core::VehicleId::new(id)
                .map_err(|e| RunError::Usage(format!("--vehicle-id '{id}': {e}")))?;
        }
        config.validate().map_err(|e| RunError::Usage(format!("simulate {}: {e}", self.scenario)))?;
        Ok(config)
    }
}

impl SimOptions {
    /// What the drive of `config` will not have although it was asked for: a puncture or a tyre
    /// change after its end (the CLI's `simulate` and Python's `wsnav.simulate` warn).
    pub fn warnings(config: &SimConfig) -> Vec<String> {
        let end = config.duration_s;
        let mut out = Vec::new();
        if let Some(p) = config.tyres.puncture
            && p.start_s >= end
        {
            out.push(format!(
                "the puncture starts at {:.0} s, after the drive ends ({end:.0} s): the drive has none; give a longer \
                 duration (--duration, duration_s) of at least {:.0} s",
                p.start_s,
                p.start_s + p.duration_s + 120.0
            ));
        }
        if let Some(c) = config.tyres.change
            && c.at_s >= end
        {
            out.push(format!(
                "the tyre change is at the first standstill from {:.0} s on, after the drive ends ({end:.0} s): the \
                 drive has none; give a longer duration (--duration, duration_s)",
                c.at_s
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_puncture_is_in_millimetres() {
        let o = SimOptions {
            scenario: "garage".into(),
            puncture: Some("left:300:60:0.5".into()),
            ..Default::default()
        };
        let c = o.config().unwrap();
        let p = c.tyres.puncture.unwrap();
        assert!((p.drop_m - 0.5e-3).abs() < 1e-15 && p.wheel == RearWheel::Left);
        let bad = SimOptions {
            scenario: "garage".into(),
            puncture: Some("front:1:2:3".into()),
            ..Default::default()
        };
        assert!(bad.config().unwrap_err().to_string().contains("the wheel (left, right or both)"));
        assert!(SimOptions { scenario: "moon".into(), ..Default::default() }.config().is_err());
    }
}
