//! The `wsnav-cli` binary at the process boundary: every command and option.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_io::Ros2LogWriter;

use crate::util::{cli, s};
use crate::util::{fixture, temp_path};

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(args: &[&str]) -> String {
    let o = cli(args);
    assert!(o.status.success(), "{args:?} failed: {}\n{}", stderr(&o), stdout(&o));
    stdout(&o)
}

/// A 40 s simulated garage drive (log and truth), made once per test process.
fn drive() -> &'static (PathBuf, PathBuf) {
    static DRIVE: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    DRIVE.get_or_init(|| {
        let (log, truth) = (temp_path("cli-drive.mcap"), temp_path("cli-truth.csv"));
        ok(&[
            "simulate",
            "--scenario",
            "garage",
            "--seed",
            "3",
            "--duration",
            "40",
            "--out",
            s(&log),
            "--truth",
            s(&truth),
        ]);
        (log, truth)
    })
}

/// A CSV's leading `#` line (truth files; empty for estimates, which have none), header and rows.
fn read_csv(path: &Path) -> (String, Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().peekable();
    let comment = lines.next_if(|l| l.starts_with('#')).unwrap_or_default().to_owned();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let rows = lines.map(|l| l.split(',').map(str::to_owned).collect()).collect();
    (comment, header, rows)
}

#[test]
fn help_lists_commands_and_exit_codes() {
    let top = ok(&["--help"]);
    for c in ["demo", "simulate", "run", "info", "Exit codes"] {
        assert!(top.contains(c), "{top}");
    }
    for c in ["demo", "simulate", "run", "info"] {
        let h = ok(&[c, "--help"]);
        assert!(h.contains("Exit codes") && h.contains("Usage"), "{c}: {h}");
    }
    // --config sends the reader to the page that lists the keys.
    for c in ["run", "sweep", "info"] {
        let h = ok(&[c, "--help"]);
        let line =
            h.lines().skip_while(|l| !l.trim_start().starts_with("--config")).take(3).collect::<String>();
        assert!(line.contains("docs/config.md"), "{c} --config: {line}");
    }
    let o = cli(&["run"]);
    assert_eq!(o.status.code(), Some(2), "missing LOG is a usage error");
    let o = cli(&["bogus"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn demo_prints_both_tables_beside_the_paper_and_writes_a_report() {
    let dir = temp_path("demo-report");
    let out = ok(&["demo", "--seed", "2", "--duration", "20", "--report", s(&dir)]);
    for needle in [
        "Position Error (m)",
        "Error Rate (m/s)",
        "Heading Error (rad)",
        "Error Rate (rad/s)",
        "wheelspeed",
        "gyro",
        "wheelspeed-eq",
        "gyro-eq",
        "paper ABS",
        "paper gyro",
        "6.00",
        "0.0250",
        "3.50e-4",
        "calibration",
        "gyro scale",
        "against truth",
    ] {
        assert!(out.contains(needle), "missing '{needle}' in\n{out}");
    }
    check_report(&dir, 5); // the fused filter, the paper's two, their equivalent-radius baselines
    let o = cli(&["demo", "--scenario", "nowhere"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nowhere"), "{}", stderr(&o));
}

fn check_report(dir: &Path, filters: usize) {
    for name in ["trajectory.svg", "error_growth.svg", "heading_error.svg", "calibration.svg"] {
        let svg = std::fs::read_to_string(dir.join(name)).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{name}");
        assert!(svg.contains("<polyline") || svg.contains("<path"), "{name} draws nothing");
        assert!(svg.contains("<text"), "{name} has no labels");
    }
    let md = std::fs::read_to_string(dir.join("table.md")).unwrap();
    assert!(md.contains("| Position Error (m) |"), "{md}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("table.json")).unwrap()).unwrap();
    assert_eq!(json["filters"].as_array().unwrap().len(), filters);
    assert!(json["filters"][0]["metrics"]["position_error_m"].is_number(), "{json}");
    assert!(json["verdict"]["filter"].is_string(), "a verdict: {json}");
    assert!(md.contains("**Verdict:** use "), "{md}");
    // One self-contained page: every chart inline, nothing fetched, no script.
    let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    for id in ["verdict", "results", "trajectory", "outage", "calibration", "tyres"] {
        assert!(html.contains(&format!("id=\"{id}\"")), "index.html has no #{id}");
    }
    assert!(html.matches("<svg").count() >= 6, "the charts are inline");
    let outside = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "").replace("url(#", "");
    for bad in ["<script", "<link", "src=", "http://", "https://", "url("] {
        assert!(!outside.contains(bad), "index.html has '{bad}'");
    }
    for term in ["Position Error (m)", "% Error (heading)", "path length"] {
        assert!(html.contains(term), "index.html does not define '{term}'");
    }
}

#[test]
fn simulate_writes_a_ros2_log_and_truth() {
    let (log, truth) = drive();
    let bytes = std::fs::read(log).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut topics: Vec<(String, String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let schema = c.schema.as_ref().unwrap();
            (c.topic.clone(), c.message_encoding.clone(), schema.name.clone(), schema.encoding.clone())
        })
        .collect();
    topics.sort();
    let names: Vec<&str> = topics.iter().map(|t| t.0.as_str()).collect();
    assert_eq!(names, ["/gps/fix", "/gps/fix_velocity", "/imu/data", "/joint_states"]);
    for (_, enc, _, schema_enc) in &topics {
        assert_eq!(enc, "cdr");
        assert_eq!(schema_enc, "ros2msg");
    }
    let stats = summary.stats.unwrap();
    assert!(stats.message_count > 40_000, "{}", stats.message_count);
    // Profile ros2 in the header.
    let header = mcap::MessageStream::new(&bytes).is_ok();
    assert!(header);
    assert!(bytes.windows(4).any(|w| w == b"ros2"));
    let (comment, header, rows) = read_csv(truth);
    assert!(comment.starts_with("# origin lat_deg="), "{comment}");
    assert_eq!(
        header,
        [
            "stamp_ns",
            "lat_deg",
            "lon_deg",
            "east_m",
            "north_m",
            "yaw_rad",
            "speed_mps",
            "yaw_rate_radps",
            "distance_m",
            "radius_left_m",
            "radius_right_m"
        ]
    );
    assert!(rows.len() > 100);
    // Options change the log.
    let small = temp_path("sim-options.mcap");
    let out = ok(&[
        "simulate",
        "--scenario",
        "wide-lot",
        "--duration",
        "5",
        "--wheel-rate",
        "100",
        "--ticks",
        "500",
        "--gnss-rate",
        "5",
        "--out",
        s(&small),
    ]);
    assert!(out.contains("messages"), "{out}");
    let info = wsnav_io::source::info(&small).unwrap();
    let wheels = info.channels.iter().find(|c| c.topic == "/joint_states").unwrap();
    assert!((wheels.rate_hz().unwrap() - 100.0).abs() < 2.0, "{:?}", wheels.rate_hz());
    let fix = info.channels.iter().find(|c| c.topic == "/gps/fix").unwrap();
    assert!((fix.rate_hz().unwrap() - 5.0).abs() < 0.5);
    let o = cli(&["simulate", "--scenario", "garage", "--wheel-rate", "5000", "--out", s(&small)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn the_summary_gives_the_learnt_effective_track_of_the_filters_that_learn_it() {
    let (log, _) = drive();
    for (filter, learns) in [("fused", true), ("wheelspeed", true), ("gyro", false)] {
        let out = ok(&["run", s(log), "--filter", filter]);
        let line = out.lines().find(|l| l.contains("final: radius left")).unwrap_or_else(|| panic!("{out}"));
        assert_eq!(line.contains("effective track 1."), learns, "{filter}: {line}");
    }
}

#[test]
fn run_each_filter_writes_csv_with_origin_columns() {
    let (log, _) = drive();
    for filter in ["wheelspeed", "gyro", "wheelspeed-eq", "gyro-eq"] {
        let csv = temp_path(&format!("run-{filter}.csv"));
        let out = ok(&["run", s(log), "--filter", filter, "--csv", s(&csv), "--output-rate", "5"]);
        assert!(out.contains("GNSS fixes used"), "{out}");
        assert!(out.contains("final: radius left"), "{out}");
        let (comment, header, rows) = read_csv(&csv);
        assert!(comment.is_empty(), "an estimate CSV has no comment line: {comment}");
        assert_eq!(
            &header[..11],
            wsnav_io::csv::ESTIMATE_COLUMNS[..11].iter().map(|c| (*c).to_owned()).collect::<Vec<_>>()
        );
        // The origin in every row, the same in all; the time readable beside the stamp.
        let origin = header.iter().position(|h| h == "origin_lat_deg").unwrap();
        assert!(
            rows.iter().all(|r| r[origin] == rows[0][origin] && r[origin].starts_with("37.")),
            "{:?}",
            rows[0]
        );
        assert_eq!(header[1], "time_utc");
        assert!(rows[0][1].starts_with("2023-11-14T22:13:2") && rows[0][1].ends_with('Z'), "{:?}", rows[0]);
        assert!(header.contains(&"gyro_scale".to_owned()) && header.contains(&"var_east_m".to_owned()));
        assert!(!header.contains(&"filter".to_owned()));
        // 5 Hz over ~40 s.
        assert!((150..=205).contains(&rows.len()), "{filter}: {} rows", rows.len());
        let gyro = header.iter().position(|h| h == "gyro_scale").unwrap();
        assert_eq!(filter.starts_with("gyro"), !rows[rows.len() - 1][gyro].is_empty(), "{filter}");
    }
}

#[test]
fn run_both_with_outputs_outage_and_report() {
    let (log, _) = drive();
    let (csv, fox, dir) = (temp_path("both.csv"), temp_path("both-fox.mcap"), temp_path("both-report"));
    let out = ok(&[
        "run",
        s(log),
        "--filter",
        "both",
        "--csv",
        s(&csv),
        "--out",
        s(&fox),
        "--report",
        s(&dir),
        "--gnss-outage",
        "20:-5",
    ]);
    for needle in
        ["distance:", "duration:", "skipped messages", "withheld (outage)", "against GNSS", "% Error"]
    {
        assert!(out.contains(needle), "missing '{needle}':\n{out}");
    }
    // The outage runs from 20 s to 5 s before the end: ~15 s.
    assert!(out.contains("(15.0 s)"), "{out}");
    let (_, header, rows) = read_csv(&csv);
    assert_eq!(header.last().unwrap(), "filter");
    let kinds: std::collections::BTreeSet<&str> = rows.iter().map(|r| r.last().unwrap().as_str()).collect();
    assert_eq!(kinds.into_iter().collect::<Vec<_>>(), ["gyro", "wheelspeed"]);
    assert!(header.contains(&"var_inv_gyro_scale".to_owned()));
    let bytes = std::fs::read(&fox).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut schemas: Vec<String> =
        summary.channels.values().map(|c| c.schema.as_ref().unwrap().name.clone()).collect();
    schemas.sort();
    schemas.dedup();
    assert!(schemas.contains(&"foxglove.LocationFix".to_owned()), "{schemas:?}");
    assert!(schemas.contains(&"foxglove.PoseInFrame".to_owned()), "{schemas:?}");
    let topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    assert!(topics.iter().any(|t| t.contains("wheelspeed")) && topics.iter().any(|t| t.contains("gyro")));
    assert!(summary.stats.unwrap().message_count > 500);
    check_report(&dir, 2);
}

#[test]
fn run_parquet_writes_the_csv_columns_typed() {
    let (log, _) = drive();
    let (csv, pq) = (temp_path("pq.csv"), temp_path("pq.parquet"));
    ok(&["run", s(log), "--filter", "both", "--gnss-outage", "20:-5", "--csv", s(&csv), "--parquet", s(&pq)]);
    let bytes = std::fs::read(&pq).unwrap();
    assert!(bytes.starts_with(b"PAR1") && bytes.ends_with(b"PAR1"), "a Parquet file");
    // The column names are in the footer's schema, in the CSV's order (tests/test_export.py
    // reads the values back with pyarrow against the CSV and Result.to_parquet).
    let (_, header, _) = read_csv(&csv);
    let text = String::from_utf8_lossy(&bytes);
    let mut at = 0;
    for name in &header {
        let found = text[at..].find(name.as_str()).unwrap_or_else(|| panic!("no column {name} in order"));
        at += found + name.len();
    }
    // Without the estimates (GNSS withheld everywhere) no file, as for the CSV.
    let none = temp_path("none.parquet");
    let o = cli(&["run", s(log), "--gnss-outage", "0:-0.001", "--parquet", s(&none)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!none.exists());
}

#[test]
fn run_against_truth_and_default_filters() {
    let (log, truth) = drive();
    let out = ok(&["run", s(log), "--gnss-outage", "20:35", "--truth", s(truth)]);
    assert!(out.contains("against truth"), "{out}");
    assert!(out.contains("(15.0 s)"), "{out}");
    assert!(out.contains("truth: radius left"), "{out}");
    // Default: the fused filter alone.
    assert!(out.contains("fused:") && !out.contains("wheelspeed:") && !out.contains("gyro:"), "{out}");
    let metric = out.lines().find(|l| l.starts_with("Position Error (m)")).unwrap();
    let values: Vec<f64> = metric.split_whitespace().filter_map(|v| v.parse().ok()).collect();
    assert_eq!(values.len(), 1, "{metric}");
    assert!(values.iter().all(|v| *v < 20.0), "{metric}");
    let o = cli(&["run", s(log), "--truth", "/nonexistent/truth.csv", "--gnss-outage", "1:2"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
}

#[test]
fn bad_options_and_config_are_usage_errors() {
    let (log, _) = drive();
    let conf = temp_path("bad.toml");
    std::fs::write(&conf, "[vehicle]\ntrack_m = 1.5\nwheel_radius = 0.3\n").unwrap();
    let o = cli(&["run", s(log), "--config", s(&conf)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("wheel_radius") && err.contains("bad.toml"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let good = temp_path("good.toml");
    std::fs::write(&good, "[vehicle]\ntrack_m = 1.6\n[output]\nrate_hz = 2.0\n").unwrap();
    let csv = temp_path("good.csv");
    ok(&["run", s(log), "--config", s(&good), "--filter", "wheelspeed", "--csv", s(&csv)]);
    let (_, _, rows) = read_csv(&csv);
    assert!((60..=82).contains(&rows.len()), "2 Hz: {}", rows.len());
    for bad in [
        vec!["--filter", "kalman"],
        vec!["--gnss-outage", "abc"],
        vec!["--gnss-outage", "30:10"],
        vec!["--output-rate", "0"],
    ] {
        let mut args = vec!["run", s(log)];
        args.extend(bad.iter().copied());
        let o = cli(&args);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
    }
}

#[test]
fn a_log_without_wheels_fails_naming_them() {
    let path = temp_path("no-wheels.mcap");
    let mut w = Ros2LogWriter::create(&path).unwrap();
    for i in 0..20 {
        let fix = GnssFix {
            position: Geodetic { lat_deg: 37.0, lon_deg: -122.0 + 1e-6 * f64::from(i), alt_m: 0.0 },
            sigma_east_m: 0.1,
            sigma_north_m: 0.1,
        };
        w.write(&Stamped {
            stamp_ns: 1_000_000_000 + i64::from(i) * 100_000_000,
            value: Measurement::GnssFix(fix),
        })
        .unwrap();
    }
    w.finish().unwrap();
    let o = cli(&["run", s(&path), "--filter", "wheelspeed"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("no-wheels.mcap") && err.contains("wheel") && err.contains("JointState"), "{err}");
    let o = cli(&[
        "run",
        &fixture("foreign_zstd.mcap").display().to_string(),
        "--filter",
        "gyro",
        "--config",
        "/nonexistent.toml",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn a_truncated_log_still_writes_the_csv_and_exits_3() {
    let (log, _) = drive();
    let bytes = std::fs::read(log).unwrap();
    let cut = temp_path("truncated.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let csv = temp_path("truncated.csv");
    let o = cli(&["run", s(&cut), "--filter", "wheelspeed", "--csv", s(&csv)]);
    assert_eq!(o.status.code(), Some(3), "{}\n{}", stderr(&o), stdout(&o));
    let err = stderr(&o);
    let error_lines: Vec<&str> = err.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(error_lines.len(), 1, "{err}");
    assert!(error_lines[0].contains("truncated.mcap"), "{err}");
    let (_, header, rows) = read_csv(&csv);
    assert!(header.contains(&"origin_lat_deg".to_owned()), "{header:?}");
    assert!(rows.len() > 50, "{} rows", rows.len());
    // Not MCAP at all.
    let junk = temp_path("junk.mcap");
    std::fs::write(&junk, b"hello, world").unwrap();
    let o = cli(&["info", s(&junk)]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let o = cli(&["run", "/nonexistent/drive.mcap"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
}

#[test]
fn info_and_run_on_the_foreign_fixture() {
    for name in ["foreign_zstd.mcap", "foreign_lz4.mcap"] {
        let path = fixture(name).display().to_string();
        let out = ok(&["info", &path]);
        for needle in [
            "mcap-ros2-support",
            "/joint_states",
            "sensor_msgs/msg/JointState",
            "sensor_msgs/msg/NavSatFix",
            "geometry_msgs/msg/TwistWithCovarianceStamped",
            "sensor_msgs/msg/Imu",
            "wheels",
            "gnss_fix",
            "gnss_velocity",
            "imu",
            "300",
        ] {
            assert!(out.contains(needle), "{name}: missing '{needle}' in\n{out}");
        }
        let csv = temp_path(&format!("{name}.csv"));
        let out = ok(&["run", &path, "--filter", "both", "--csv", s(&csv)]);
        assert!(out.contains("no fix"), "the no-fix message is reported as skipped:\n{out}");
        let (_, header, rows) = read_csv(&csv);
        assert!(header.contains(&"origin_lat_deg".to_owned()), "{header:?}");
        assert!(!rows.is_empty());
    }
}

/// The simulated drive copied with every log time a day after its header stamp (as a log
/// re-recorded or replayed later would have).
fn shifted_copy(from: &Path, to: &Path, shift_ns: u64) {
    let bytes = std::fs::read(from).unwrap();
    let f = std::io::BufWriter::new(std::fs::File::create(to).unwrap());
    let mut w = mcap::WriteOptions::new().profile("ros2").create(f).unwrap();
    let mut channels = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let id = *channels.entry(m.channel.id).or_insert_with(|| {
            let schema = m.channel.schema.as_ref().unwrap();
            let sid = w.add_schema(&schema.name, &schema.encoding, &schema.data).unwrap();
            w.add_channel(sid, &m.channel.topic, &m.channel.message_encoding, &m.channel.metadata).unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time + shift_ns,
            publish_time: m.publish_time + shift_ns,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn negative_outage_end_counts_in_header_stamps_when_log_time_differs() {
    let (log, _) = drive();
    let shifted = temp_path("shifted.mcap");
    shifted_copy(log, &shifted, 86_400_000_000_000);
    for path in [log.as_path(), shifted.as_path()] {
        let out = ok(&["run", s(path), "--filter", "wheelspeed", "--gnss-outage", "10:-5"]);
        assert!(out.contains("GNSS outage: 10.0 .. 35.0 s from the first stamp (25.0 s)"), "{out}");
        assert!(out.contains("Position Error (m)"), "{out}");
    }
}

/// A straight 30 s drive east at 10 m/s: wheels and gyro at 100 Hz, GNSS fix and velocity at
/// 10 Hz; the wheels as `wheels(speed_mps)`.
fn straight_drive(path: &Path, wheels: impl Fn(f64) -> WheelSample) {
    let mut w = Ros2LogWriter::create(path).unwrap();
    let deg_per_m = 1.0 / (111_320.0 * 37.0_f64.to_radians().cos());
    for i in 0..3000_i64 {
        let stamp_ns = 1_000_000_000 + i * 10_000_000;
        let t = i as f64 * 0.01;
        w.write(&Stamped { stamp_ns, value: Measurement::Wheels(wheels(10.0)) }).unwrap();
        w.write(&Stamped { stamp_ns, value: Measurement::Gyro { yaw_rate_radps: 0.0 } }).unwrap();
        if i % 10 == 0 {
            let position = Geodetic { lat_deg: 37.0, lon_deg: -122.0 + 10.0 * t * deg_per_m, alt_m: 0.0 };
            let fix = GnssFix { position, sigma_east_m: 0.5, sigma_north_m: 0.5 };
            w.write(&Stamped { stamp_ns, value: Measurement::GnssFix(fix) }).unwrap();
            let velocity = GnssVelocity { east_mps: 10.0, north_mps: 0.0, sigma_mps: 0.1 };
            w.write(&Stamped { stamp_ns, value: Measurement::GnssVelocity(velocity) }).unwrap();
        }
    }
    w.finish().unwrap();
}

/// `[input] wheel_velocity_unit = "mps"`: JointState velocities read as wheel speeds over ground
/// give exactly the estimates of the same wheels as rates (rad/s) at the nominal radius (a power
/// of two here, so that speed / radius is exact).
#[test]
fn wheel_speeds_in_mps_give_the_estimates_of_rates_at_the_nominal_radius() {
    let radius_m = 0.25;
    let (rates, speeds) = (temp_path("wheels-radps.mcap"), temp_path("wheels-mps.mcap"));
    straight_drive(&rates, |v| WheelSample::Rates { left_radps: v / radius_m, right_radps: v / radius_m });
    straight_drive(&speeds, |v| WheelSample::Speeds { left_mps: v, right_mps: v });
    let (conf_radps, conf_mps) = (temp_path("wheels-radps.toml"), temp_path("wheels-mps.toml"));
    let vehicle = format!("[vehicle]\nwheel_radius_m = {radius_m}\n");
    std::fs::write(&conf_radps, &vehicle).unwrap();
    std::fs::write(&conf_mps, format!("{vehicle}[input]\nwheel_velocity_unit = \"mps\"\n")).unwrap();
    let mut outputs = Vec::new();
    for (log, conf) in [(&rates, &conf_radps), (&speeds, &conf_mps)] {
        let csv = log.with_extension("csv");
        ok(&["run", s(log), "--filter", "all", "--config", s(conf), "--csv", s(&csv)]);
        outputs.push(std::fs::read_to_string(&csv).unwrap());
    }
    let (_, header, rows) = read_csv(&rates.with_extension("csv"));
    assert!(rows.len() > 4 * 250, "{} rows", rows.len());
    let speed = header.iter().position(|h| h == "speed_mps").unwrap();
    let last: f64 = rows.last().unwrap()[speed].parse().unwrap();
    assert!((last - 10.0).abs() < 0.1, "speed {last}");
    assert!(outputs[0] == outputs[1], "the m/s log's estimates differ from the rad/s log's");
}

#[test]
fn run_scalar_f32_runs_the_filters_in_single_precision() {
    // The same log in both scalars: the same estimates to within f32's rounding, the same rows;
    // an unknown scalar and smoothing in f32 are usage errors.
    let (log, _) = drive();
    let (a, b) = (temp_path("cli-scalar-f64.csv"), temp_path("cli-scalar-f32.csv"));
    ok(&["run", s(log), "--csv", s(&a)]);
    ok(&["run", s(log), "--scalar", "f32", "--csv", s(&b)]);
    let ((_, header, rows64), (_, _, rows32)) = (read_csv(&a), read_csv(&b));
    assert_eq!(rows64.len(), rows32.len());
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (east, north) = (column("east_m"), column("north_m"));
    let worst = rows64
        .iter()
        .zip(&rows32)
        .map(|(p, q)| {
            let at = |r: &Vec<String>, i: usize| r[i].parse::<f64>().unwrap();
            f64::hypot(at(p, east) - at(q, east), at(p, north) - at(q, north))
        })
        .fold(0.0, f64::max);
    assert!(worst < 0.05, "f32 {worst} m from f64");
    for (args, says) in [
        (&["--scalar", "f16"][..], "--scalar f16: give f64 or f32"),
        (&["--scalar", "f32", "--smooth"][..], "smoothing runs in f64 only"),
    ] {
        let o = cli(&[&["run", s(log)][..], args].concat());
        assert!(!o.status.success() && stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
    }
}
