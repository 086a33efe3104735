//! `sweep`: software outages slid across one log, scored, with a verdict: on the RAV4 segment
//! (candump + NMEA, tests/data/comma2k19) against the fixes the outages withheld and against the
//! segment's own ground truth (comma2k19's pose, read as it stands).

use std::path::PathBuf;
use std::process::{Command, Output};

use crate::util::temp_path;
use crate::util::{cli, s};

fn segment(name: &str) -> String {
    let p: PathBuf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/comma2k19").join(name);
    p.to_str().unwrap().to_owned()
}

fn rav4(extra: &[&str]) -> Output {
    let (can, nmea, config) =
        (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"), segment("rav4.toml"));
    let mut args =
        vec!["sweep", "--can", &can, "--nmea", &nmea, "--config", &config, "--step", "5", "--warmup", "20"];
    args.extend_from_slice(extra);
    cli(&args)
}

/// The `P50 / P80 / max` triples of `filter`'s line under the `length` heading.
fn triples(out: &str, length: &str, filter: &str) -> Vec<[f64; 3]> {
    let block = out.split(&format!("\n{length} s outages")).nth(1).unwrap_or_else(|| panic!("{out}"));
    let line = block.lines().find(|l| l.trim_start().starts_with(filter)).unwrap_or_else(|| panic!("{out}"));
    line.split([':', '(', ')'])
        .filter_map(|part| {
            let v: Vec<f64> = part
                .split('/')
                .map(|x| x.trim().trim_end_matches(['m', '%', ' ']).trim())
                .filter_map(|x| x.parse().ok())
                .collect();
            (v.len() == 3).then(|| [v[0], v[1], v[2]])
        })
        .collect()
}

#[test]
fn the_rav4_sweep_prints_p50_p80_and_max_per_filter_and_a_verdict() {
    let json = temp_path("rav4-sweep.json");
    let report = temp_path("rav4-sweep-report");
    let o = rav4(&["--outage", "10,20", "--json", s(&json), "--report", s(&report)]);
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("scored against the GNSS fixes the outage withheld"), "{out}");
    assert!(out.contains("10 s outages (6 of them)") && out.contains("20 s outages (4 of them)"), "{out}");
    for filter in ["fused", "wheelspeed", "gyro"] {
        // 20 s outages: the error and its growth at 10 s, then at the end: four triples.
        let t = triples(&out, "20", filter);
        assert_eq!(t.len(), 4, "{filter}: {t:?}\n{out}");
        for [p50, p80, max] in t {
            assert!(p50 >= 0.0 && p50 <= p80 && p80 <= max && max < 50.0, "{filter}: {p50} {p80} {max}");
        }
    }
    let verdict = out.lines().find(|l| l.starts_with("verdict: use ")).unwrap_or_else(|| panic!("{out}"));
    assert!(verdict.contains("P80 over 4 outages of 20 s") && verdict.contains('%'), "{verdict}");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["reference"], "withheld_gnss");
    assert_eq!(j["outages"].as_array().unwrap().len(), 10);
    assert_eq!(j["stats"][1]["filters"][0]["filter"], "fused");
    assert!(j["stats"][1]["filters"][0]["end_growth_pct"]["p80"].is_number(), "{}", j["stats"][1]);
    assert!(j["verdict"]["text"].as_str().unwrap().starts_with("use "));
    let svg = std::fs::read_to_string(report.join("sweep.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && (svg.contains("<polyline") || svg.contains("<path")),
        "sweep.svg draws nothing"
    );
    assert!(std::fs::read_to_string(report.join("sweep.md")).unwrap().contains("| fused |"));
    // The page: the verdict, a table per length (the verdict's filter emphasised), the plot.
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.contains("id=\"sweep\""));
    assert_eq!(html.matches("<table>").count(), 2, "a table per length");
    assert!(html.contains("class=\"chosen\"") && html.contains("<svg"));
    assert!(html.contains(j["verdict"]["text"].as_str().unwrap().split(':').next().unwrap()));
}

#[test]
fn run_sweep_puts_the_sweep_on_the_run_reports_page() {
    let report = temp_path("rav4-run-sweep-report");
    let (can, nmea, config) =
        (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"), segment("rav4.toml"));
    let o = Command::new(env!("CARGO_BIN_EXE_wsnav-cli"))
        .args(["run", "--can", &can, "--nmea", &nmea, "--config", &config, "--gnss-outage", "40:55"])
        .args(["--filter", "fused,both", "--report", s(&report), "--sweep", "10"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("outage sweep of") && out.contains("10 s outages ("), "{out}");
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    for id in ["verdict", "results", "trajectory", "sweep"] {
        assert!(html.contains(&format!("id=\"{id}\"")), "no #{id}");
    }
    assert!(report.join("sweep.svg").exists() && report.join("sweep.md").exists());
    // --sweep needs --report; not in a fleet.
    let o = Command::new(env!("CARGO_BIN_EXE_wsnav-cli"))
        .args(["run", "--can", &can, "--nmea", &nmea, "--config", &config, "--sweep", "10"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--report"));
    let o = Command::new(env!("CARGO_BIN_EXE_wsnav-cli"))
        .args([
            "run",
            "--can",
            &can,
            "--nmea",
            &nmea,
            "--config",
            &config,
            "--report",
            s(&report),
            "--sweep",
            "x",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn against_the_segments_own_ground_truth_the_growth_sets_the_verdict() {
    let truth = segment("ground_truth_pose.csv");
    let o = rav4(&["--outage", "20", "--truth", &truth]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("scored against the truth file"), "{out}");
    // The error at the cut is the truth's offset from the log (its clock and the receiver's
    // latency): metres on every filter; the growth since the cut is smaller than the error.
    for filter in ["fused", "gyro"] {
        let [at10, growth10, ..] = triples(&out, "20", filter)[..] else { panic!("{out}") };
        assert!(growth10[1] < at10[1], "{filter}: growth {growth10:?} against error {at10:?}");
    }
    assert!(out.contains("of the error's growth since the cut"), "{out}");
}

#[test]
fn bad_sweeps_are_usage_errors_and_outputs_never_overwrite_an_input() {
    let o = rav4(&["--outage", "10,x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--outage '10,x'"));
    // A length that does not fit the 60 s log after the warm-up is said, the others run.
    let o = rav4(&["--outage", "10,100"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && out.contains("100 s outages: none fits the 60 s log"), "{out}");
    // --json naming the candump input: refused, nothing written, the input intact.
    let can = segment("raw_can_0aa_024.log");
    let before = std::fs::metadata(&can).unwrap().len();
    let o = rav4(&["--outage", "10", "--json", &can]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::metadata(&can).unwrap().len(), before);
}
