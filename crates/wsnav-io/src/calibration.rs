//! Calibration files: a vehicle's [`Calibration`] (rear radii, gyro scale and bias, their
//! covariances, the vehicle it belongs to) as JSON, the core's serde form
//! (`wsnav-core`'s `serde` feature), so that the next drive of the car starts from it
//! (`run --calibration-in`, Python's `run(calibration=...)`).
//!
//! ```json
//! {
//!   "vehicle": "car-7",
//!   "stamp_ns": 1700000060000000000,
//!   "radius_right_m": 0.3162,
//!   "radius_left_m": 0.315,
//!   "radius_covariance_m2": [[1e-8, 2e-9], [2e-9, 1e-8]],
//!   "gyro": { "scale": 1.01, "bias_radps": 0.004, "state_covariance": [[1e-8, 0.0], [0.0, 1e-10]] }
//! }
//! ```
//!
//! `gyro` is `null` for the wheel-speed filters. Reading checks every value
//! ([`Calibration::validate`]); a bad file is [`Error::Calibration`] naming it.

use std::path::Path;

use wsnav_core::Calibration;

use crate::Error;

/// Read a calibration file.
pub fn read(path: &Path) -> Result<Calibration, Error> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        file: path.to_path_buf(),
        action: "read",
        source,
    })?;
    from_json(&text).map_err(|what| Error::Calibration { file: path.to_path_buf(), what })
}

/// A calibration from its JSON text; the error says what is wrong.
pub fn from_json(text: &str) -> Result<Calibration, String> {
    let c: Calibration = serde_json::from_str(text).map_err(|e| format!("not a wsnav calibration: {e}"))?;
    c.validate().map_err(|e| e.to_string())?;
    Ok(c)
}

/// The JSON text of a calibration (pretty-printed, with a final newline). Non-finite values
/// (a filter that never initialised its gyro) are `null`.
pub fn to_json(calibration: &Calibration) -> String {
    let mut text = serde_json::to_string_pretty(calibration).unwrap_or_default();
    text.push('\n');
    text
}

/// Write a calibration file (create or truncate).
pub fn write(path: &Path, calibration: &Calibration) -> Result<(), Error> {
    std::fs::write(path, to_json(calibration)).map_err(|source| Error::Io {
        file: path.to_path_buf(),
        action: "write",
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use wsnav_core::{GyroCalibration, TrackCalibration, VehicleId};

    fn sample() -> Calibration {
        Calibration {
            vehicle: VehicleId::new("car-7").unwrap(),
            stamp_ns: 1_700_000_060_000_000_000,
            radius_right_m: 0.3162,
            radius_left_m: 0.315,
            radius_covariance_m2: [[1e-8, 2e-9], [2e-9, 1e-8]],
            gyro: Some(GyroCalibration {
                scale: 1.01,
                bias_radps: 0.004,
                state_covariance: [[1e-8, 0.0], [0.0, 1e-10]],
            }),
            track: Some(TrackCalibration { track_m: 1.5731, variance_m2: 4e-6 }),
        }
    }

    #[test]
    fn json_round_trips_exactly() {
        let c = sample();
        assert_eq!(from_json(&to_json(&c)).unwrap(), c);
        let c = Calibration { gyro: None, ..c };
        let text = to_json(&c);
        assert!(text.contains("\"gyro\": null"), "{text}");
        assert_eq!(from_json(&text).unwrap(), c);
    }

    #[test]
    fn a_calibration_written_before_the_track_still_loads() {
        // What `run --calibration-out` wrote before the effective track was learnt: no "track".
        let c = Calibration { track: None, ..sample() };
        let text = to_json(&c);
        assert!(!text.contains("track"), "{text}");
        assert_eq!(from_json(&text).unwrap(), c);
        assert!(to_json(&sample()).contains("\"track_m\": 1.5731"));
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        assert!(from_json("{}").unwrap_err().contains("not a wsnav calibration"));
        assert!(from_json("[1, 2]").unwrap_err().contains("not a wsnav calibration"));
        let bad = to_json(&Calibration { radius_left_m: 3.0, ..sample() });
        assert!(
            from_json(&bad).unwrap_err().contains("calibration radius"),
            "{}",
            from_json(&bad).unwrap_err()
        );
        let dir = std::env::temp_dir().join(format!("wsnav-io-calibration-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("bad.json");
        std::fs::write(&p, "not json").unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("bad.json") && e.contains("not a wsnav calibration"), "{e}");
        write(&dir.join("good.json"), &sample()).unwrap();
        assert_eq!(read(&dir.join("good.json")).unwrap(), sample());
    }
}
