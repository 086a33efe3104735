//! `run --smooth` (issue 13: smoothed estimates with the forward ones beside them) and
//! `run --events` (tyre events as JSON lines, in the summary, the report and the MCAP).

use std::path::Path;
use std::sync::OnceLock;

use crate::util::temp_path;
use crate::util::{cli, s};

fn ok(args: &[&str]) -> String {
    let o = cli(args);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{args:?} failed: {}\n{out}", String::from_utf8_lossy(&o.stderr));
    out
}

/// Simulate once per process: `name` with the extra `simulate` options.
fn simulated(name: &str, extra: &[&str]) -> (std::path::PathBuf, std::path::PathBuf) {
    let (log, truth) = (temp_path(&format!("{name}.mcap")), temp_path(&format!("{name}-truth.csv")));
    let mut args = vec!["simulate", "--out", s(&log), "--truth", s(&truth)];
    args.extend_from_slice(extra);
    ok(&args);
    (log, truth)
}

/// A 120 s garage drive, GNSS to be removed from 40 s to 80 s.
fn gap_drive() -> &'static (std::path::PathBuf, std::path::PathBuf) {
    static DRIVE: OnceLock<(std::path::PathBuf, std::path::PathBuf)> = OnceLock::new();
    DRIVE.get_or_init(|| {
        simulated("smooth-gap", &["--scenario", "garage", "--seed", "2", "--duration", "120"])
    })
}

/// Rows of a CSV (after its origin line) as a header and string fields.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_owned).collect();
    (header, lines.map(|l| l.split(',').map(str::to_owned).collect()).collect())
}

fn topics_and_schemas(mcap: &Path) -> Vec<(String, String)> {
    let bytes = std::fs::read(mcap).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    summary.channels.values().map(|c| (c.topic.clone(), c.schema.as_ref().unwrap().name.clone())).collect()
}

#[test]
fn smoothing_writes_the_smoothed_estimates_with_the_forward_ones_beside_them() {
    let (log, truth) = gap_drive();
    let (plain, smooth, fox, dir) = (
        temp_path("smooth-plain.csv"),
        temp_path("smooth.csv"),
        temp_path("smooth-fox.mcap"),
        temp_path("smooth-report"),
    );
    let common = ["run", s(log), "--filter", "both", "--gnss-outage", "40:80", "--truth", s(truth)];
    let mut args = common.to_vec();
    args.extend_from_slice(&["--csv", s(&plain)]);
    ok(&args);
    let mut args = common.to_vec();
    args.extend_from_slice(&["--smooth", "--csv", s(&smooth), "--out", s(&fox), "--report", s(&dir)]);
    let out = ok(&args);
    assert!(out.contains("smoothed: peak position error inside the outage: forward"), "{out}");
    let (fh, forward_rows) = read_csv(&plain);
    let (sh, rows) = read_csv(&smooth);
    assert_eq!(rows.len(), forward_rows.len());
    // The header: the plain columns, then fwd_ of each value (not the stamp, the time or the
    // origin), then the origin and the filter.
    let values = fh.iter().position(|c| c == "origin_lat_deg").unwrap();
    assert_eq!(sh[..values], fh[..values]);
    assert_eq!(sh[sh.len() - 4..], fh[fh.len() - 4..]);
    assert_eq!(sh.last().unwrap(), "filter");
    for c in &fh[2..values] {
        assert!(sh.contains(&format!("fwd_{c}")), "fwd_{c} missing: {sh:?}");
    }
    assert_eq!(sh.len(), fh.len() + values - 2);
    // The fwd_ columns are the forward run's, digit for digit (recording changes nothing), and the
    // smoothed ones differ inside the outage.
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap();
    let (east, fwd_east, plain_east) = (col(&sh, "east_m"), col(&sh, "fwd_east_m"), col(&fh, "east_m"));
    // Each filter's rows in order (the filters' rows interleave differently: a smoothed run's
    // come at the end of the log).
    let by_filter = |rows: &[Vec<String>]| {
        let mut rows = rows.to_vec();
        rows.sort_by(|a, b| a.last().cmp(&b.last()));
        rows
    };
    let (rows, forward_rows) = (by_filter(&rows), by_filter(&forward_rows));
    let mut differ = 0;
    for (r, f) in rows.iter().zip(&forward_rows) {
        assert_eq!(r[0], f[0], "stamps");
        assert_eq!(r.last(), f.last(), "filters");
        assert_eq!(r[fwd_east], f[plain_east]);
        differ += usize::from(r[east] != r[fwd_east]);
    }
    assert!(differ > rows.len() / 4, "{differ} of {}", rows.len());
    let topics = topics_and_schemas(&fox);
    for f in ["wheelspeed", "gyro"] {
        for leaf in ["location", "pose", "estimate"] {
            for t in [format!("/wsnav/{f}/{leaf}"), format!("/wsnav/{f}/forward/{leaf}")] {
                assert!(topics.iter().any(|(topic, _)| *topic == t), "{t} missing: {topics:?}");
            }
        }
    }
    let table = std::fs::read_to_string(dir.join("table.md")).unwrap();
    assert!(
        table.contains("## Smoothed against forward") && table.contains("gyro: peak position error"),
        "{table}"
    );
    // The gyro filter's peak error inside the gap: smaller smoothed.
    let line = table.lines().find(|l| l.starts_with("gyro: peak")).unwrap();
    let numbers: Vec<f64> =
        line.split_whitespace().filter_map(|w| w.trim_end_matches(',').parse().ok()).collect();
    assert!(numbers.len() >= 2 && numbers[1] < numbers[0], "{line}");
}

#[test]
fn a_slow_puncture_is_written_as_a_json_line_in_the_summary_report_and_mcap() {
    // Half a millimetre off the left rear tyre from 300 s to 360 s of a garage drive.
    let (log, _) = simulated(
        "puncture",
        &["--scenario", "garage", "--seed", "3", "--duration", "480", "--puncture", "left:300:60:0.5"],
    );
    let (events, fox, dir) =
        (temp_path("puncture.jsonl"), temp_path("puncture-fox.mcap"), temp_path("puncture-report"));
    let out = ok(&[
        "run",
        s(&log),
        "--filter",
        "both",
        "--events",
        s(&events),
        "--out",
        s(&fox),
        "--report",
        s(&dir),
    ]);
    assert!(out.contains("tyre events:") && out.contains("tyre_radius_drop rear_left"), "{out}");
    let text = std::fs::read_to_string(&events).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    for f in ["wheelspeed", "gyro"] {
        let first =
            lines.iter().find(|e| e["filter"] == f).unwrap_or_else(|| panic!("{f}: no event in {text}"));
        assert_eq!(first["kind"], "tyre_radius_drop", "{first}");
        assert_eq!(first["wheel"], "rear_left", "{first}");
        let t_s = (first["stamp_ns"].as_i64().unwrap() - 1_700_000_000_000_000_000) as f64 * 1e-9;
        assert!((300.0..=480.0).contains(&t_s), "{t_s}");
        let change = first["radius_change_m"].as_f64().unwrap();
        let sigma = first["sigma_m"].as_f64().unwrap();
        assert!(change < 0.0 && change > -1e-3 && sigma > 0.0 && sigma < -change, "{first}");
        assert!((first["baseline_radius_m"].as_f64().unwrap() - 0.315).abs() < 1e-3, "{first}");
    }
    assert!(lines.iter().all(|e| e["wheel"] != "rear_right"), "{text}");
    let topics = topics_and_schemas(&fox);
    assert!(topics.contains(&("/wsnav/events".to_owned(), "foxglove.Log".to_owned())), "{topics:?}");
    let table = std::fs::read_to_string(dir.join("table.md")).unwrap();
    assert!(table.contains("## Tyre events") && table.contains("tyre_radius_drop rear_left"), "{table}");
}

#[test]
fn a_drive_without_a_tyre_event_writes_an_empty_events_file() {
    let (log, _) = gap_drive();
    let events = temp_path("quiet.jsonl");
    let out = ok(&["run", s(log), "--filter", "gyro", "--events", s(&events)]);
    assert!(out.contains("tyre events: 0"), "{out}");
    assert_eq!(std::fs::read_to_string(&events).unwrap(), "");
}
