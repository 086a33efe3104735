//! The estimators' outputs under review (as PX4's `test/change_indication/*.csv`): three of the
//! paper's scenarios and the real RAV4 segment, every filter, every column of the CSV at 1 Hz,
//! committed in `tests/golden/`. The test fails when they changed and names a copy of the new
//! output to compare; `WSNAV_BLESS=1` writes the new outputs over the committed ones, so that a
//! change of the numbers is a diff a reviewer reads.
//!
//! `WSNAV_BLESS=1 cargo test -p wsnav-run --release --test integration golden`

use std::path::{Path, PathBuf};

use wsnav_io::config::RunConfig;
use wsnav_run::spec::{ConfigSource, FilterChoice, OutageSpec, resolve_config};
use wsnav_run::{Input, NoProgress, RunSpec};
use wsnav_sim::{Scenario, SimConfig};

use crate::util::{temp_path, write_log};

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/comma2k19").join(name)
}

/// Run `spec` at 1 Hz with every filter into a CSV; its bytes, the command on the first line.
fn estimates(name: &str, mut spec: RunSpec, what: &str) -> Vec<u8> {
    let csv = temp_path(&format!("golden-{name}.csv"));
    spec.filters = FilterChoice::parse("all").unwrap();
    spec.set_output_rate_hz(1.0).unwrap();
    spec.outputs.csv = Some(csv.clone());
    let report = wsnav_run::run(&spec, &mut [], &mut NoProgress).unwrap();
    assert!(report.filters.iter().all(|f| f.summary.estimates > 30), "{name}: too few estimates");
    let mut out = format!(
        "# {what}; every filter at 1 Hz. Made by: WSNAV_BLESS=1 cargo test -p wsnav-run --release --test integration golden\n"
    )
    .into_bytes();
    out.extend(std::fs::read(&csv).unwrap());
    out
}

/// Compare with the committed file: the first differing line when it changed. Under
/// `WSNAV_BLESS` the new output replaces the committed file; otherwise the committed file is left
/// alone and the new output is written beside the test's temporary files, for a diff.
fn check(name: &str, bytes: &[u8]) -> Option<String> {
    let path = golden_dir().join(format!("{name}.csv"));
    let old = std::fs::read(&path).unwrap_or_default();
    if old == bytes {
        return None;
    }
    if std::env::var_os("WSNAV_BLESS").is_some() {
        std::fs::create_dir_all(golden_dir()).unwrap();
        std::fs::write(&path, bytes).unwrap();
        return None;
    }
    let new_path = temp_path(&format!("golden-new-{name}.csv"));
    std::fs::write(&new_path, bytes).unwrap();
    let (old, new) =
        (String::from_utf8_lossy(&old).into_owned(), String::from_utf8_lossy(bytes).into_owned());
    let line = old
        .lines()
        .zip(new.lines())
        .position(|(a, b)| a != b)
        .unwrap_or(old.lines().count().min(new.lines().count()));
    Some(format!(
        "{}: line {} changed (the new output: {}):\n  was {}\n  now {}",
        path.display(),
        line + 1,
        new_path.display(),
        old.lines().nth(line).unwrap_or("(none)"),
        new.lines().nth(line).unwrap_or("(none)")
    ))
}

#[test]
fn the_estimators_outputs_are_the_committed_ones() {
    let mut changed = Vec::new();
    for scenario in [Scenario::Garage, Scenario::WideLot, Scenario::Commercial] {
        let log = temp_path(&format!("golden-{}.mcap", scenario.name()));
        let mut c = SimConfig::new(scenario, 1);
        c.duration_s = 60.0;
        write_log(&log, c);
        let mut spec = RunSpec::new(Input::Log(log), RunConfig::default());
        spec.outage = Some(OutageSpec::new(30.0, -10.0).unwrap());
        let what = format!("{}, seed 1, 60 s; GNSS out from 30 s to 10 s before the end", scenario.name());
        changed.extend(check(scenario.name(), &estimates(scenario.name(), spec, &what)));
    }
    let (config, note) =
        resolve_config(None, Some(&ConfigSource::File(data("rav4.toml")))).expect("the RAV4's config");
    let input =
        Input::TextLogs { can: Some(data("raw_can_0aa_024.log")), nmea: Some(data("gnss_ublox.nmea")) };
    let mut spec = RunSpec::new(input, config);
    spec.config_source = note;
    spec.outage = Some(OutageSpec::new(40.0, -1.0).unwrap());
    let what =
        "the comma2k19 RAV4 (CAN + NMEA, tests/data/comma2k19); GNSS out from 40 s to 1 s before the end";
    changed.extend(check("rav4", &estimates("rav4", spec, what)));
    assert!(
        changed.is_empty(),
        "the estimators' outputs changed (accept with WSNAV_BLESS=1):\n{}",
        changed.join("\n")
    );
    let total: u64 = std::fs::read_dir(golden_dir())
        .unwrap()
        .filter_map(Result::ok)
        .filter_map(|e| e.metadata().ok())
        .map(|m| m.len())
        .sum();
    assert!(total < 1 << 20, "the golden files are {total} bytes: keep them well under 1 MB");
}
