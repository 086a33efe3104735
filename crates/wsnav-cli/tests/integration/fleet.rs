//! `run LOG... | DIR --out-dir OUT`: per-log configs, a failing log among good ones, the
//! summary's columns, per-vehicle warm starts in time order, and the same numbers on any
//! number of jobs. Small simulated drives (30 s) keep it quick on two cores.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::util::temp_path;
use crate::util::{cli, s};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A fresh directory for one test.
fn dir(name: &str) -> PathBuf {
    let d = temp_path(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Simulate a 30 s garage drive into `path` with `extra` simulate options.
fn sim(path: &Path, seed: u64, extra: &[&str]) {
    let seed = seed.to_string();
    let mut args =
        vec!["simulate", "--scenario", "garage", "--duration", "30", "--seed", &seed, "--out", s(path)];
    args.extend_from_slice(extra);
    let o = cli(&args);
    assert!(o.status.success(), "simulate failed: {}", text(&o.stderr));
}

/// The summary CSV as rows of column -> value.
fn summary(out: &Path) -> (Vec<String>, Vec<BTreeMap<String, String>>) {
    let body = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = body.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let rows = lines
        .map(|l| {
            let fields = split_csv(l);
            assert_eq!(fields.len(), header.len(), "{l}");
            header.iter().cloned().zip(fields).collect()
        })
        .collect();
    (header, rows)
}

/// Split one CSV line (quoted fields with doubled quotes).
fn split_csv(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted, mut chars) =
        (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

fn num(row: &BTreeMap<String, String>, col: &str) -> f64 {
    row[col].parse().unwrap_or_else(|_| panic!("{col} = '{}' is not a number", row[col]))
}

fn rows_of<'a>(rows: &'a [BTreeMap<String, String>], log: &str) -> Vec<&'a BTreeMap<String, String>> {
    rows.iter().filter(|r| r["log"] == log).collect()
}

#[test]
fn per_log_configs_override_the_fleet_config() {
    let d = dir("fleet-configs");
    let (a, b) = (d.join("logs/a.mcap"), d.join("logs/b.mcap"));
    std::fs::create_dir_all(d.join("logs")).unwrap();
    sim(&a, 1, &[]);
    sim(&b, 2, &[]);
    std::fs::write(d.join("logs/a.toml"), "[output]\nrate_hz = 2.0\n").unwrap();
    let fleet_config = d.join("fleet.toml");
    std::fs::write(&fleet_config, "[output]\nrate_hz = 5.0\n").unwrap();
    let out = d.join("out");
    let o = cli(&[
        "run",
        s(&d.join("logs")),
        "--out-dir",
        s(&out),
        "--config",
        s(&fleet_config),
        "--filter",
        "wheelspeed",
        "--csv",
        "est.csv",
        "--events",
        "tyres.jsonl",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // Every output option names a file inside each log's folder, the events too.
    assert!(out.join("a/tyres.jsonl").is_file() && out.join("b/tyres.jsonl").is_file());
    let (_, rows) = summary(&out);
    let estimates = |log: &str| num(rows_of(&rows, log)[0], "estimates");
    // --config given: it wins over a.toml beside a (5 Hz for both, 30 s), which is named.
    assert!((estimates("a") - 150.0).abs() <= 2.0, "a: {}", estimates("a"));
    assert!((estimates("b") - 150.0).abs() <= 2.0, "b: {}", estimates("b"));
    assert!(out.join("a/est.csv").is_file() && out.join("b/est.csv").is_file());
    // Without --config, a's own file configures it (2 Hz).
    let out2 = d.join("out2");
    let o = cli(&["run", s(&d.join("logs")), "--out-dir", s(&out2), "--filter", "wheelspeed"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (_, rows) = summary(&out2);
    assert!((num(rows_of(&rows, "a")[0], "estimates") - 60.0).abs() <= 2.0);
    assert!((num(rows_of(&rows, "b")[0], "estimates") - 300.0).abs() <= 2.0);
    // The same rule for one log: what the user typed beats the file beside, which is named.
    let one = cli(&["run", s(&a), "--config", s(&fleet_config), "--filter", "wheelspeed"]);
    assert!(one.status.success());
    let err = text(&one.stderr);
    assert!(
        err.contains("a.toml (beside the log) is not used: --config") && err.contains("fleet.toml"),
        "{err}"
    );
    assert!(text(&one.stdout).contains("estimates: 150 per filter"), "{}", text(&one.stdout));
    let alone = cli(&["run", s(&a), "--filter", "wheelspeed"]);
    assert!(text(&alone.stdout).contains("estimates: 60 per filter"), "{}", text(&alone.stdout));
    assert!(text(&alone.stdout).contains("a.toml (beside the log)"), "{}", text(&alone.stdout));
}

#[test]
fn a_failing_log_does_not_stop_the_others() {
    let d = dir("fleet-failing");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    sim(&logs.join("good1.mcap"), 1, &[]);
    sim(&logs.join("good2.mcap"), 2, &[]);
    std::fs::write(logs.join("corrupt.mcap"), b"not an mcap file at all").unwrap();
    // A log without GNSS: a missing sensor (exit 1).
    let mut w = wsnav_io::Ros2LogWriter::create(logs.join("nognss.mcap")).unwrap();
    for i in 0..100i64 {
        let m = wsnav_core::measurement::Stamped {
            stamp_ns: 1_700_000_000_000_000_000 + i * 1_000_000,
            value: wsnav_core::measurement::Measurement::Wheels(
                wsnav_core::measurement::WheelSample::Angles {
                    left_rad: i as f64 * 0.01,
                    right_rad: i as f64 * 0.01,
                },
            ),
        };
        w.write(&m).unwrap();
    }
    w.finish().unwrap();
    let out = d.join("out");
    let o = cli(&["run", s(&logs), "--out-dir", s(&out), "--jobs", "2", "--csv", "est.csv"]);
    assert_eq!(o.status.code(), Some(3), "the worst code: {}", text(&o.stderr));
    let (_, rows) = summary(&out);
    for good in ["good1", "good2"] {
        let r = rows_of(&rows, good);
        assert_eq!(r.len(), 1, "the default: a fused row");
        assert!(r.iter().all(|r| r["status"] == "ok" && r["exit_code"] == "0"));
        assert!(out.join(good).join("est.csv").is_file());
    }
    let corrupt = rows_of(&rows, "corrupt");
    assert_eq!(
        (corrupt.len(), corrupt[0]["status"].as_str(), corrupt[0]["exit_code"].as_str()),
        (1, "failed", "3")
    );
    assert!(corrupt[0]["error"].contains("corrupt.mcap") && corrupt[0]["error"].contains("not an MCAP file"));
    let nognss = rows_of(&rows, "nognss");
    assert_eq!(nognss[0]["exit_code"], "1");
    assert!(nognss[0]["error"].contains("no GNSS fix"), "{}", nognss[0]["error"]);
    let stdout = text(&o.stdout);
    assert!(stdout.contains("4 logs (2 ok, 2 failed)"), "{stdout}");
    assert!(stdout.contains("failed: ") && stdout.contains("corrupt.mcap (exit 3)"), "{stdout}");
}

#[test]
fn the_summary_columns() {
    let d = dir("fleet-columns");
    let log = d.join("drive.mcap");
    sim(&log, 3, &["--radius-left", "0.3100", "--radius-right", "0.3125"]);
    let out = d.join("out");
    let o = cli(&[
        "run",
        s(&log),
        "--out-dir",
        s(&out),
        "--filter",
        "both",
        "--gnss-outage",
        "20:-3",
        "--calibration-out",
        "cal.json",
        "--report",
        "report",
        "--out",
        "est.mcap",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (header, rows) = summary(&out);
    let expected = "log,folder,path,vehicle,filter,status,exit_code,error,warnings,warm_start,start_ns,duration_s,\
        distance_m,messages,\
        estimates,fixes_used,fixes_gated,fixes_withheld,fixes_ignored,fixes_refused,velocities_used,velocities_gated,\
        reacquisitions,calibration_reopened,radius_left_m,radius_left_sigma_m,radius_right_m,radius_right_sigma_m,\
        gyro_scale,gyro_scale_sigma,gyro_bias_radps,gyro_bias_sigma_radps,track_m,track_sigma_m,gnss_latency_s,gnss_latency_sigma_s,\
        time_offset_s,outage_position_error_m,outage_position_error_rate_mps,outage_position_error_pct,\
        outage_heading_error_rad,outage_heading_error_rate_radps,outage_heading_error_pct,outage_duration_s,\
        outage_path_length_m,outage_heading_change_rad,recommended,wall_s";
    assert_eq!(header.join(","), expected);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows.iter().filter(|r| r["recommended"] == "1").count(), 1, "one filter recommended per log");
    for r in &rows {
        assert_eq!(r["status"], "ok");
        assert!((num(r, "duration_s") - 30.0).abs() < 0.1);
        assert!(num(r, "distance_m") > 100.0);
        assert!(num(r, "fixes_used") > 100.0);
        assert!(num(r, "fixes_withheld") > 0.0, "the outage withheld fixes");
        assert!((num(r, "radius_left_m") - 0.3100).abs() < 2e-3, "{}", r["radius_left_m"]);
        assert!((num(r, "radius_right_m") - 0.3125).abs() < 2e-3, "{}", r["radius_right_m"]);
        assert!(num(r, "radius_left_sigma_m") > 0.0 && num(r, "radius_right_sigma_m") > 0.0);
        assert!(num(r, "gnss_latency_s").abs() < 0.2 && num(r, "gnss_latency_sigma_s") >= 0.0);
        assert!(r["time_offset_s"].is_empty(), "no --time-offset");
        assert!(num(r, "outage_duration_s") > 5.0 && num(r, "outage_position_error_m") >= 0.0);
        assert!(num(r, "wall_s") > 0.0);
    }
    let gyro = rows.iter().find(|r| r["filter"] == "gyro").unwrap();
    assert!((num(gyro, "gyro_scale") - 1.0).abs() < 0.1 && num(gyro, "gyro_scale_sigma") > 0.0);
    assert!(!gyro["gyro_bias_sigma_radps"].is_empty());
    let wheel = rows.iter().find(|r| r["filter"] == "wheelspeed").unwrap();
    assert!(wheel["gyro_scale"].is_empty());
    // The wheel-speed filter learns the effective track (simulated at 1.6 m); the gyro filter's is the config's.
    assert!(
        (num(wheel, "track_m") - 1.6).abs() < 0.05 && num(wheel, "track_sigma_m") > 0.0,
        "{}",
        wheel["track_m"]
    );
    assert!(gyro["track_m"].is_empty());
    // The calibrations the summary shows are those written.
    let cal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("drive/cal.wheelspeed.json")).unwrap())
            .unwrap();
    assert_eq!(cal["radius_left_m"].as_f64().unwrap().to_bits(), num(wheel, "radius_left_m").to_bits());
    // Every output option lands in the log's folder.
    for f in
        ["drive/report/table.json", "drive/report/trajectory.svg", "drive/est.mcap", "drive/cal.gyro.json"]
    {
        assert!(out.join(f).is_file(), "{f}");
    }
    // No outage asked: no outage columns.
    let o = cli(&["run", s(&log), "--out-dir", s(&d.join("out2"))]);
    assert!(o.status.success());
    assert!(!summary(&d.join("out2")).0.iter().any(|c| c.starts_with("outage_")));
}

#[test]
fn warm_starts_follow_each_vehicle_in_time_order() {
    let d = dir("fleet-warm");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    // Vehicle A: names in the reverse of time order; vehicle B in its config.
    sim(&logs.join("a3.mcap"), 1, &["--vehicle-id", "A", "--start", "1700000000"]);
    sim(&logs.join("a2.mcap"), 2, &["--vehicle-id", "A", "--start", "1700001000"]);
    sim(&logs.join("a1.mcap"), 3, &["--vehicle-id", "A", "--start", "1700002000"]);
    sim(&logs.join("b1.mcap"), 4, &["--start", "1700000500"]);
    sim(&logs.join("b2.mcap"), 5, &["--start", "1700000600"]);
    for b in ["b1", "b2"] {
        std::fs::write(logs.join(format!("{b}.toml")), "[vehicle]\nid = \"B\"\n").unwrap();
    }
    let (out, cal) = (d.join("out"), d.join("cal"));
    let o = cli(&[
        "run",
        s(&logs),
        "--out-dir",
        s(&out),
        "--jobs",
        "2",
        "--calibration-dir",
        s(&cal),
        "--filter",
        "wheelspeed",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (_, rows) = summary(&out);
    let warm = |log: &str| rows_of(&rows, log)[0]["warm_start"].clone();
    let vehicle = |log: &str| rows_of(&rows, log)[0]["vehicle"].clone();
    assert_eq!([warm("a3"), warm("a2"), warm("a1")], [String::new(), "a3".into(), "a2".into()]);
    assert_eq!([warm("b1"), warm("b2")], [String::new(), "b1".into()]);
    assert_eq!([vehicle("a1"), vehicle("b2")], ["A".to_owned(), "B".to_owned()]);
    // Rows in the order the logs were named (the directory's name order).
    let order: Vec<&str> = rows.iter().map(|r| r["log"].as_str()).collect();
    assert_eq!(order, ["a1", "a2", "a3", "b1", "b2"]);
    // The directory holds each vehicle's latest calibration: a1's, the last drive of A.
    let a: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cal.join("A.wheelspeed.json")).unwrap()).unwrap();
    assert_eq!(a["vehicle"], "A");
    assert_eq!(
        a["radius_left_m"].as_f64().unwrap().to_bits(),
        num(rows_of(&rows, "a1")[0], "radius_left_m").to_bits()
    );
    // Per vehicle: the drives and the mean of their final radii.
    let body = std::fs::read_to_string(out.join("vehicles.csv")).unwrap();
    let mut lines = body.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let vehicles: Vec<BTreeMap<&str, &str>> =
        lines.map(|l| header.iter().copied().zip(l.split(',')).collect()).collect();
    assert_eq!(vehicles.len(), 2);
    assert_eq!(
        (vehicles[0]["vehicle"], vehicles[0]["drives"], vehicles[0]["first_log"], vehicles[0]["last_log"]),
        ("A", "3", "a3", "a1")
    );
    assert_eq!((vehicles[1]["vehicle"], vehicles[1]["drives"]), ("B", "2"));
    let mean: f64 =
        ["a1", "a2", "a3"].iter().map(|l| num(rows_of(&rows, l)[0], "radius_left_m")).sum::<f64>() / 3.0;
    let got: f64 = vehicles[0]["radius_left_mean_m"].parse().unwrap();
    assert!((got - mean).abs() < 1e-12, "{got} {mean}");
    assert!(vehicles[0]["radius_left_sem_m"].parse::<f64>().unwrap() > 0.0);
    // The next night starts from the directory.
    let o = cli(&[
        "run",
        s(&logs.join("a3.mcap")),
        "--out-dir",
        s(&d.join("out2")),
        "--calibration-dir",
        s(&cal),
        "--filter",
        "wheelspeed",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let (_, rows2) = summary(&d.join("out2"));
    assert!(rows2[0]["warm_start"].ends_with("A.wheelspeed.json"), "{}", rows2[0]["warm_start"]);
}

#[test]
fn the_same_numbers_on_one_job_or_two() {
    let d = dir("fleet-jobs");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    for i in 0..4 {
        sim(&logs.join(format!("d{i}.mcap")), i, &[]);
    }
    let run = |jobs: &str| {
        let out = d.join(format!("out{jobs}"));
        let o = cli(&["run", s(&logs), "--out-dir", s(&out), "--jobs", jobs]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let (_, mut rows) = summary(&out);
        for r in &mut rows {
            r.remove("wall_s");
        }
        rows
    };
    assert_eq!(run("1"), run("2"));
}

#[test]
fn fleet_usage_errors() {
    let d = dir("fleet-usage");
    let log = d.join("x.mcap");
    sim(&log, 1, &[]);
    let two = cli(&["run", s(&log), s(&log)]);
    assert_eq!(two.status.code(), Some(2));
    assert!(text(&two.stderr).contains("--out-dir"), "{}", text(&two.stderr));
    let jobs = cli(&["run", s(&log), "--jobs", "2"]);
    assert_eq!(jobs.status.code(), Some(2));
    let abs = cli(&["run", s(&log), "--out-dir", s(&d.join("o")), "--csv", "/tmp/x.csv"]);
    assert_eq!(abs.status.code(), Some(2));
    assert!(text(&abs.stderr).contains("inside each log's folder"), "{}", text(&abs.stderr));
    // The same log twice: counted once, the second row says so.
    let same = cli(&["run", s(&log), s(&log), "--out-dir", s(&d.join("o")), "--filter", "wheelspeed"]);
    assert_eq!(same.status.code(), Some(0), "{}", text(&same.stderr));
    assert!(text(&same.stdout).contains("(1 ok, 0 failed, 1 duplicate)"), "{}", text(&same.stdout));
    let (_, rows) = summary(&d.join("o"));
    assert_eq!(rows.len(), 2);
    assert_eq!((rows[0]["status"].as_str(), rows[1]["status"].as_str()), ("ok", "duplicate"));
    assert_eq!((rows[0]["folder"].as_str(), rows[1]["folder"].as_str()), ("x", "x~2"));
}

#[test]
fn a_warm_start_of_another_vehicle_fails_that_log_naming_the_directory() {
    let d = dir("fleet-refused-warm");
    let log = d.join("x.mcap");
    sim(&log, 1, &["--vehicle-id", "A"]);
    let cal = d.join("cal");
    let o = cli(&[
        "run",
        s(&log),
        "--out-dir",
        s(&d.join("out")),
        "--calibration-dir",
        s(&cal),
        "--filter",
        "wheelspeed",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let file = cal.join("A.wheelspeed.json");
    let json = std::fs::read_to_string(&file).unwrap().replace("\"A\"", "\"Z\"");
    std::fs::write(&file, json).unwrap();
    let o = cli(&[
        "run",
        s(&log),
        "--out-dir",
        s(&d.join("out2")),
        "--calibration-dir",
        s(&cal),
        "--filter",
        "wheelspeed",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let (_, rows) = summary(&d.join("out2"));
    let e = &rows[0]["error"];
    assert!(e.contains("--calibration-dir") && e.contains("'Z'") && e.contains("'A'"), "{e}");
}

// ---- issue 21: a fleet that never destroys or hides data ----

#[test]
fn stems_that_are_no_folder_names_stay_inside_out_dir() {
    let d = dir("fleet-odd-stems");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    for (seed, name) in ["...mcap", "..mcap", "a b.mcap", "a_b.mcap"].iter().enumerate() {
        sim(&logs.join(name), seed as u64 + 1, &[]);
    }
    let out = d.join("out");
    let o = cli(&["run", s(&logs), "--out-dir", s(&out), "--filter", "wheelspeed", "--csv", "summary.csv"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // Nothing beside OUT, and OUT/summary.csv is the fleet's, not a log's estimates.
    let beside: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(beside.len(), 2, "{beside:?}");
    let (header, rows) = summary(&out);
    assert_eq!(header[..2], ["log".to_owned(), "folder".to_owned()]);
    assert_eq!(rows.len(), 4);
    let folders: std::collections::BTreeSet<&str> = rows.iter().map(|r| r["folder"].as_str()).collect();
    assert_eq!(folders.len(), 4, "{folders:?}");
    for r in &rows {
        let f = &r["folder"];
        assert!(!f.starts_with('.') && !f.is_empty(), "{f}");
        assert!(out.join(f).join("summary.csv").is_file(), "{f}: its estimates");
    }
    // The renamed folders are said on stdout.
    assert!(
        text(&o.stdout).contains("folder: ") && text(&o.stdout).contains("not a safe folder name"),
        "{}",
        text(&o.stdout)
    );
}

#[test]
fn the_calibrations_of_car_slash_1_and_car_1_are_two_files() {
    let d = dir("fleet-ids");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    sim(&logs.join("a.mcap"), 1, &["--vehicle-id", "car/1"]);
    sim(&logs.join("b.mcap"), 2, &["--vehicle-id", "car_1"]);
    let cal = d.join("cal");
    let o = cli(&[
        "run",
        s(&logs),
        "--out-dir",
        s(&d.join("out")),
        "--calibration-dir",
        s(&cal),
        "--filter",
        "wheelspeed",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let files: Vec<String> = std::fs::read_dir(&cal)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(files.len(), 2, "{files:?}");
    let car1 = std::fs::read_to_string(cal.join("car_1.wheelspeed.json")).unwrap();
    assert!(car1.contains("\"car_1\""), "{car1}");
    let other = files.iter().find(|f| f.as_str() != "car_1.wheelspeed.json").unwrap();
    assert!(other.starts_with("car_1~"), "{other}");
    assert!(std::fs::read_to_string(cal.join(other)).unwrap().contains("\"car/1\""));
}

#[cfg(unix)]
#[test]
fn a_log_that_cannot_be_opened_is_a_failed_row_not_a_missing_one() {
    let d = dir("fleet-links");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    sim(&logs.join("good.mcap"), 1, &[]);
    std::os::unix::fs::symlink(logs.join("nowhere.mcap"), logs.join("dangling.mcap")).unwrap();
    std::os::unix::fs::symlink(logs.join("loop.mcap"), logs.join("loop.mcap")).unwrap();
    let out = d.join("out");
    let o = cli(&["run", s(&logs), "--out-dir", s(&out), "--filter", "wheelspeed"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("3 logs (1 ok, 2 failed)"), "{}", text(&o.stdout));
    let (_, rows) = summary(&out);
    for stem in ["dangling", "loop"] {
        let r = rows_of(&rows, stem);
        assert_eq!((r.len(), r[0]["status"].as_str()), (1, "failed"), "{stem}");
        assert!(r[0]["error"].contains(&format!("{stem}.mcap")), "{}", r[0]["error"]);
    }
}

#[test]
fn the_same_drive_twice_is_counted_once() {
    let d = dir("fleet-duplicate");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    sim(&logs.join("monday.mcap"), 1, &["--vehicle-id", "V"]);
    std::fs::copy(logs.join("monday.mcap"), logs.join("tuesday.mcap")).unwrap();
    let out = d.join("out");
    let o = cli(&[
        "run",
        s(&logs),
        "--out-dir",
        s(&out),
        "--calibration-dir",
        s(&d.join("cal")),
        "--filter",
        "wheelspeed",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("(1 ok, 0 failed, 1 duplicate)"), "{}", text(&o.stdout));
    let (_, rows) = summary(&out);
    let dup = rows_of(&rows, "tuesday");
    assert_eq!(dup[0]["status"], "duplicate");
    assert!(dup[0]["error"].contains("monday.mcap"), "{}", dup[0]["error"]);
    let vehicles = std::fs::read_to_string(out.join("vehicles.csv")).unwrap();
    let (h, r) = {
        let mut l = vehicles.lines();
        (l.next().unwrap().to_owned(), l.next().unwrap().to_owned())
    };
    let col = h.split(',').position(|c| c == "drives").unwrap();
    assert_eq!(r.split(',').nth(col), Some("1"), "{vehicles}");
    let ok = rows_of(&rows, "monday");
    let dist = h.split(',').position(|c| c == "distance_m").unwrap();
    // The same text: the one drive's distance, not doubled.
    assert_eq!(r.split(',').nth(dist).unwrap(), ok[0]["distance_m"], "{vehicles}");
}

#[test]
fn a_second_run_into_the_same_out_dir_is_refused_or_replaces_the_whole_set() {
    let d = dir("fleet-rerun");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    sim(&logs.join("a.mcap"), 1, &["--vehicle-id", "V"]);
    let out = d.join("out");
    let first = cli(&["run", s(&logs), "--out-dir", s(&out), "--filter", "wheelspeed"]);
    assert!(first.status.success(), "{}", text(&first.stderr));
    // The vehicle comes from the metadata without --calibration-dir too.
    let (_, rows) = summary(&out);
    assert_eq!(rows[0]["vehicle"], "V");
    assert!(out.join("vehicles.csv").is_file());
    let again = cli(&["run", s(&logs), "--out-dir", s(&out), "--filter", "wheelspeed"]);
    assert_eq!(again.status.code(), Some(2), "{}", text(&again.stderr));
    assert!(text(&again.stderr).contains("--replace"), "{}", text(&again.stderr));
    // Another night, another log without a vehicle: with --replace, no vehicles.csv of the first.
    std::fs::remove_file(logs.join("a.mcap")).unwrap();
    sim(&logs.join("b.mcap"), 2, &[]);
    let replaced = cli(&["run", s(&logs), "--out-dir", s(&out), "--filter", "wheelspeed", "--replace"]);
    assert!(replaced.status.success(), "{}", text(&replaced.stderr));
    let (_, rows) = summary(&out);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["log"], "b");
    assert!(!out.join("vehicles.csv").exists() && !out.join("a").exists(), "a mix of two nights");
}

#[test]
fn the_warm_start_named_is_the_file_each_filter_started_from() {
    let d = dir("fleet-warm-names");
    let logs = d.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    sim(&logs.join("a.mcap"), 1, &["--vehicle-id", "W"]);
    let cal = d.join("cal");
    let run = |out: &str| {
        let o = cli(&[
            "run",
            s(&logs),
            "--out-dir",
            s(&d.join(out)),
            "--calibration-dir",
            s(&cal),
            "--filter",
            "both",
        ]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        summary(&d.join(out)).1
    };
    run("out1");
    std::fs::remove_file(cal.join("W.gyro.json")).unwrap();
    let rows = run("out2");
    let of = |f: &str| rows.iter().find(|r| r["filter"] == f).unwrap()["warm_start"].clone();
    assert!(of("wheelspeed").ends_with("W.wheelspeed.json"), "{}", of("wheelspeed"));
    assert_eq!(of("gyro"), "", "the gyro filter started cold");
}
