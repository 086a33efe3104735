//! Tyre events ([`wsnav_core::tyre`]) as JSON: one object per line (`run --events FILE.jsonl`),
//! the same objects Python's `result.events` holds.
//!
//! Fields: `stamp_ns` (filter time, ns), `kind` (`tyre_radius_drop`, `tyre_radius_recovered`,
//! `tyre_changed`, `radii_not_observable`), `wheel` (`rear_left`, `rear_right`, or `null` when
//! not observable or for a filter with one equivalent radius), `radius_change_m` (signed: a
//! drop is negative), `sigma_m` (its 1-sigma), `baseline_radius_m` (the radius the change is
//! measured from) and `filter`. Unknown numbers (not observable) are `null`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use wsnav_core::tyre::{TyreEvent, TyreEventKind};

use crate::Error;

fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// The JSON object of `event` of `filter`.
pub fn event_json(filter: &str, event: &TyreEvent) -> Value {
    json!({
        "stamp_ns": event.stamp_ns,
        "kind": event.kind.name(),
        "wheel": event.wheel.map(wsnav_core::tyre::Wheel::name),
        "radius_change_m": num(event.radius_change_m()),
        "sigma_m": num(event.sigma_m),
        "baseline_radius_m": num(event.baseline_m),
        "filter": filter,
    })
}

/// One line of text for a log panel or a summary.
pub fn event_text(filter: &str, event: &TyreEvent) -> String {
    let wheel = event.wheel.map_or("both rear wheels", wsnav_core::tyre::Wheel::name);
    match event.kind {
        TyreEventKind::RadiiNotObservable => {
            format!(
                "{filter}: radii not observable (no GNSS, a wheel sensor stuck or speeds gated while driving)"
            )
        }
        _ => format!(
            "{filter}: {} {wheel}: {:+.2} mm (sigma {:.2} mm) from {:.4} m",
            event.kind.name(),
            event.radius_change_m() * 1e3,
            event.sigma_m * 1e3,
            event.baseline_m
        ),
    }
}

/// Writes events as JSON lines.
#[derive(Debug)]
pub struct EventsWriter<W: Write = File> {
    file: PathBuf,
    out: BufWriter<W>,
}

impl EventsWriter<File> {
    /// Create (truncate) `path`.
    pub fn create(path: &Path) -> Result<Self, Error> {
        let f = File::create(path).map_err(|source| Error::Io {
            file: path.to_path_buf(),
            action: "create",
            source,
        })?;
        Ok(Self::new(path, f))
    }
}

impl<W: Write> EventsWriter<W> {
    /// Write into `out`, named `file` in errors.
    pub fn new(file: &Path, out: W) -> Self {
        Self { file: file.to_path_buf(), out: BufWriter::new(out) }
    }

    /// Write one event of `filter`.
    pub fn write(&mut self, filter: &str, event: &TyreEvent) -> Result<(), Error> {
        let mut line = event_json(filter, event).to_string();
        line.push('\n');
        self.out.write_all(line.as_bytes()).map_err(|source| Error::Io {
            file: self.file.clone(),
            action: "write",
            source,
        })
    }

    /// Flush; the writer back.
    pub fn finish(self) -> Result<W, Error> {
        let file = self.file;
        self.out.into_inner().map_err(|e| Error::Io { file, action: "write", source: e.into_error() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wsnav_core::tyre::Wheel;

    #[test]
    fn a_drop_is_a_negative_change_and_unknowns_are_null() {
        let drop = TyreEvent {
            stamp_ns: 5,
            kind: TyreEventKind::RadiusDrop,
            wheel: Some(Wheel::RearLeft),
            size_m: 5e-4,
            sigma_m: 1e-4,
            baseline_m: 0.31,
        };
        let v = event_json("gyro", &drop);
        assert_eq!(v["kind"], "tyre_radius_drop");
        assert_eq!(v["wheel"], "rear_left");
        assert_eq!(v["radius_change_m"], -5e-4);
        let none = TyreEvent {
            kind: TyreEventKind::RadiiNotObservable,
            wheel: None,
            size_m: f64::NAN,
            sigma_m: f64::NAN,
            baseline_m: f64::NAN,
            ..drop
        };
        let v = event_json("gyro", &none);
        assert!(v["wheel"].is_null() && v["radius_change_m"].is_null() && v["sigma_m"].is_null());
    }
}
