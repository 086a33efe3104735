//! `run` on a car's own recordings and on clocks that disagree: candump + NMEA pairs (the RAV4
//! segment in `tests/data/comma2k19/`), hostile candump and NMEA lines, and an MCAP whose GNSS is
//! stamped in GPS time (18 s ahead of the wheels).

use std::path::Path;

use crate::util::temp_path;
use crate::util::{cli, first_stamp_ns, s, segment, text};

/// The position error of `filter` in the outage table on stdout.
fn position_error(out: &str, column: usize) -> f64 {
    let line = out.lines().find(|l| l.starts_with("Position Error (m)")).unwrap_or_else(|| panic!("{out}"));
    line.split_whitespace().nth(3 + column).unwrap().parse().unwrap()
}

#[test]
fn the_rav4_pair_runs_on_the_nmea_clock_with_the_offset_estimated() {
    let (can, nmea, config) =
        (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"), segment("rav4.toml"));
    let csv = temp_path("rav4-pair.csv");
    let o = cli(&[
        "run",
        "--can",
        s(&can),
        "--nmea",
        s(&nmea),
        "--config",
        s(&config),
        "--gnss-outage",
        "40:60",
        "--csv",
        s(&csv),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert!(out.contains("clock: GNSS time = wheel time +1533180079.79"), "{out}");
    assert!(
        out.contains("fused: GNSS fixes used"),
        "default filter: fused, with the CAN yaw rate as its gyro\n{out}"
    );
    assert!(!err.contains("no gyro samples"), "{err}");
    // Estimates stamped in UTC (2018-08-02T16:14:48Z onwards).
    let first = first_stamp_ns(&csv);
    assert!((1_533_226_488_000_000_000..1_533_226_490_000_000_000).contains(&first), "{first}");
    // --gnss-outage counts from the first stamp on the GNSS clock (the first NMEA epoch, 81 ms
    // before the first wheel frame once aligned): the fixes withheld are those 40-60 s after it
    // (194; counted from the first wheel frame instead, 193).
    let tod_ms: Vec<i64> = std::fs::read_to_string(&nmea)
        .unwrap()
        .lines()
        .filter(|l| l.get(3..6) == Some("GGA"))
        .map(|l| {
            let t = l.split(',').nth(1).unwrap(); // hhmmss.sss
            let part = |r: core::ops::Range<usize>| t[r].parse::<i64>().unwrap();
            ((part(0..2) * 60 + part(2..4)) * 60 + part(4..6)) * 1000 + part(7..10)
        })
        .collect();
    let withheld = tod_ms.iter().filter(|&&t| (40_000..60_000).contains(&(t - tod_ms[0]))).count();
    assert_eq!(withheld, 194);
    assert!(out.contains(&format!("withheld (outage) {withheld},")), "{out}");
    // The offset given: the same clock line says so, and the estimate beside it.
    let o = cli(&[
        "run",
        "--can",
        s(&can),
        "--nmea",
        s(&nmea),
        "--config",
        s(&config),
        "--time-offset",
        "1533180079.6456",
    ]);
    let (out, _) = text(&o);
    assert!(out.contains("clock: GNSS time = wheel time +1533180079.646 s (given by --time-offset; the speeds say 1533180079.79"), "{out}");
}

#[test]
fn text_log_usage_errors_say_what_is_missing() {
    let (can, nmea, config) =
        (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"), segment("rav4.toml"));
    let cases: [(&[&str], &str); 4] = [
        (&["run"], "no input"),
        (&["run", "--can", s(&can)], "--can needs a [can] table"),
        (&["run", "x.mcap", "--nmea", s(&nmea)], "not both"),
        (&["run", "--nmea", s(&nmea), "--time-offset", "3"], "needs both --can and --nmea"),
    ];
    for (args, want) in cases {
        let o = cli(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {:?}", text(&o));
        assert!(text(&o).1.contains(want), "{args:?}: {:?}", text(&o));
    }
    // A candump log alone reads, but the filters cannot start without GNSS.
    let o = cli(&["run", "--can", s(&can), "--config", s(&config)]);
    assert_eq!(o.status.code(), Some(1), "{:?}", text(&o));
    assert!(text(&o).1.contains("a candump log alone has no GNSS"), "{:?}", text(&o));
    let o =
        cli(&["run", "--can", s(&can), "--nmea", s(&nmea), "--config", s(&config), "--time-offset", "soon"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A copy of the simulated log with the GNSS (fix and velocity) header stamps `shift_ns` later,
/// log times as recorded (a receiver's clock in GPS time, the recorder's in UTC).
fn gnss_shifted(from: &Path, to: &Path, shift_ns: i64) {
    use wsnav_io::decode::{NavSatFix, Time, TwistWithCovarianceStamped};
    let bytes = std::fs::read(from).unwrap();
    let f = std::io::BufWriter::new(std::fs::File::create(to).unwrap());
    let mut w = mcap::WriteOptions::new().profile("ros2").chunk_size(Some(64 * 1024)).create(f).unwrap();
    let mut channels = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        let id = *channels.entry(m.channel.id).or_insert_with(|| {
            let sid = w.add_schema(&schema.name, &schema.encoding, &schema.data).unwrap();
            w.add_channel(sid, &m.channel.topic, &m.channel.message_encoding, &m.channel.metadata).unwrap()
        });
        let e = wsnav_io::cdr::Endian::Little;
        let (data, log_time) = match schema.name.as_str() {
            "sensor_msgs/msg/NavSatFix" => {
                let mut x = NavSatFix::decode(&m.data).unwrap();
                x.header.stamp = Time::from_ns(x.header.stamp.to_ns() + shift_ns);
                (x.encode(e), m.log_time)
            }
            "geometry_msgs/msg/TwistWithCovarianceStamped" => {
                let mut x = TwistWithCovarianceStamped::decode(&m.data).unwrap();
                x.header.stamp = Time::from_ns(x.header.stamp.to_ns() + shift_ns);
                (x.encode(e), m.log_time)
            }
            _ => (m.data.to_vec(), m.log_time),
        };
        let header =
            mcap::records::MessageHeader { channel_id: id, sequence: 0, log_time, publish_time: log_time };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn gnss_in_gps_time_is_reported_loudly_and_corrected_on_request() {
    let (log, truth) = (temp_path("gps-time.mcap"), temp_path("gps-time-truth.csv"));
    // The commercial loop: its speed profile does not repeat (the garage's four equal sides do:
    // its offset is ambiguous by a side, and said to be).
    let o = cli(&[
        "simulate",
        "--scenario",
        "commercial",
        "--seed",
        "2",
        "--duration",
        "150",
        "--out",
        s(&log),
        "--truth",
        s(&truth),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    let shifted = temp_path("gps-time-shifted.mcap");
    gnss_shifted(&log, &shifted, 18_000_000_000);
    // As recorded: the latency line is ~0, no warning.
    let o = cli(&["run", s(&log), "--filter", "wheelspeed", "--gnss-outage", "100:-5"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let line = out
        .lines()
        .find(|l| l.starts_with("GNSS latency against the wheels:"))
        .unwrap_or_else(|| panic!("{out}"));
    let latency: f64 = line.split(':').nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    // The simulated GNSS has no latency; braking slip (the wheels turn slower while braking by
    // decel / (g x 30)) makes the wheel speed lead by about v / 294 s, ~20 ms here (0.000 s on
    // the garage, which coasts).
    println!("as recorded: {line}");
    assert!((0.0..0.035).contains(&latency), "{line}");
    assert!(!err.contains("warning"), "{err}");
    let good = position_error(&out, 0);
    // 18 s late: a warning on stderr naming the offset and the fix.
    let o = cli(&["run", s(&shifted), "--filter", "wheelspeed", "--gnss-outage", "100:-5"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let line = out.lines().find(|l| l.starts_with("GNSS latency against the wheels:")).unwrap();
    let est: f64 = line.split(':').nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    println!("GNSS 18 s late: {line}");
    assert!((est - 18.0 - latency).abs() < 0.005, "{line}");
    assert!(
        err.contains("warning:")
            && err.contains("18.0")
            && err.contains("GPS time")
            && err.contains("--time-offset auto"),
        "{err}"
    );
    let bad = position_error(&out, 0);
    let gated: u64 = out
        .lines()
        .find_map(|l| l.split("gated ").nth(1))
        .and_then(|t| t.split(',').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    // Corrected: wheels moved onto the GNSS clock by the given 18 s (the as-recorded run), or by
    // the estimate (which also takes out the slip's 20 ms).
    let corrected = |offset: &str| {
        let o = cli(&[
            "run",
            s(&shifted),
            "--filter",
            "wheelspeed",
            "--time-offset",
            offset,
            "--gnss-outage",
            "100:-5",
        ]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        assert!(out.contains("clock: GNSS time = wheel time +18.0"), "{out}");
        assert!(!err.contains("warning"), "{err}");
        position_error(&out, 0)
    };
    let (given, auto) = (corrected("18"), corrected("auto"));
    println!(
        "position error after 45 s without GNSS: as recorded {good:.3} m; GNSS 18 s late {bad:.3} m ({gated} fixes gated); --time-offset 18 {given:.3} m; --time-offset auto {auto:.3} m"
    );
    assert!((given - good).abs() < 0.01 * good, "{good} {given}");
    // The estimated offset also takes out the 20 ms of slip, so it may end closer than as recorded.
    assert!(auto < 1.15 * good && bad > 3.0 * good, "{good} {auto} {bad}");
}

/// The count of a skip reason in the summary (`  TOPIC: N (REASON)`).
fn skips(out: &str, reason: &str) -> u64 {
    out.lines()
        .filter(|l| l.ends_with(&format!("({reason})")))
        .map(|l| l.rsplit(": ").next().unwrap().split_whitespace().next().unwrap().parse::<u64>().unwrap())
        .sum()
}

fn read_counts(out: &str) -> String {
    out.lines().next().unwrap().split_once(" (").unwrap().1.to_owned()
}

/// Broken candump lines and short frames, NMEA checksum errors, no-fix sentences and non-NMEA
/// lines: each counted and skipped by reason, the run goes on with everything else (the counts
/// read are the clean pair's less exactly what was broken), and the message names the line.
#[test]
fn broken_lines_are_counted_and_skipped_and_nothing_else_is_lost() {
    let (can, nmea, config) =
        (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"), segment("rav4.toml"));
    let clean = cli(&["run", "--can", s(&can), "--nmea", s(&nmea), "--config", s(&config)]);
    let (clean_out, _) = text(&clean);
    let mut can_lines: Vec<String> =
        std::fs::read_to_string(&can).unwrap().lines().map(str::to_owned).collect();
    // Inserted: garbage, a truncated line, a bad identifier; and an 0xAA frame cut to 4 bytes.
    can_lines.insert(100, "garbage".into());
    can_lines.insert(200, "(46409.5) can0".into());
    can_lines.insert(300, "(46409.6) can0 0AAX#00".into());
    can_lines.insert(400, "(46410.0) can0 0AA#25B525B5".into());
    let mut nmea_lines: Vec<String> =
        std::fs::read_to_string(&nmea).unwrap().lines().map(str::to_owned).collect();
    let line_10 = nmea_lines[10].clone();
    nmea_lines[10] = line_10.replacen("3743.", "3744.", 1); // checksum no longer matches
    nmea_lines.insert(500, wsnav_io::nmea::sentence("GPGGA,161530.000,,,,,0,00,99.9,,M,,M,,"));
    nmea_lines.insert(501, wsnav_io::nmea::sentence("GPRMC,161530.000,V,,,,,,,020818,,,N"));
    nmea_lines.insert(700, "not a sentence".into());
    let (bad_can, bad_nmea) = (temp_path("broken.log"), temp_path("broken.nmea"));
    std::fs::write(&bad_can, can_lines.join("\n")).unwrap();
    std::fs::write(&bad_nmea, nmea_lines.join("\r\n")).unwrap();
    let o = cli(&["run", "--can", s(&bad_can), "--nmea", s(&bad_nmea), "--config", s(&config)]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}\n{err}");
    assert_eq!(skips(&out, "broken candump line"), 3, "{out}");
    // With pad_short_frames (rav4.toml) the 4-byte frame is taken as padded with zeros, like the
    // 7-byte ones: read, not skipped.
    assert_eq!(skips(&out, "NMEA checksum mismatch"), 1, "{out}");
    assert_eq!(skips(&out, "no fix (NMEA)"), 2, "{out}");
    assert_eq!(skips(&out, "not an NMEA sentence"), 1, "{out}");
    assert!(err.contains("broken.log message 100: line 101: not `(seconds) interface ID#DATA`"), "{err}");
    assert!(err.contains("broken.nmea message 10: line 11: checksum"), "{err}");
    // Everything else was read: one fix and one velocity fewer (line 11 was an epoch's GGA ...
    // or RMC), one wheel sample more (the padded 4-byte frame).
    let (clean_counts, counts) = (read_counts(&clean_out), read_counts(&out));
    assert_ne!(clean_counts, counts);
    assert!(counts.contains("wheels 4975") && counts.contains("imu 4974"), "{counts} vs {clean_counts}");
    assert!(counts.contains("gnss_fix 579") || counts.contains("gnss_fix 578"), "{counts}");
    // Without padding, the short frame is a counted skip too.
    let strict = temp_path("strict.toml");
    let text_config = std::fs::read_to_string(&config)
        .unwrap()
        .replace("pad_short_frames = true", "pad_short_frames = false");
    std::fs::write(
        &strict,
        text_config.replace(
            "dbc = \"toyota_2017_pt.dbc\"",
            &format!("dbc = \"{}\"", s(&segment("toyota_2017_pt.dbc"))),
        ),
    )
    .unwrap();
    let o = cli(&["run", "--can", s(&bad_can), "--nmea", s(&bad_nmea), "--config", s(&strict)]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert_eq!(skips(&out, "CAN frame shorter than its DBC length"), 28 + 60 + 1, "{out}");
    assert!(err.contains("has 4 data bytes, the DBC says 8"), "{err}");
}

/// NMEA across UTC midnight: the same drive with its UTC times moved so that midnight falls
/// in the middle (GGA of the new day before its RMC) gives the same estimates, a day later.
#[test]
fn a_drive_across_utc_midnight_runs_as_the_same_drive() {
    let (can, nmea, config) =
        (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"), segment("rav4.toml"));
    let lines: Vec<String> = std::fs::read_to_string(&nmea).unwrap().lines().map(str::to_owned).collect();
    let tod_ms = |t: &str| -> i64 {
        let (h, m, sec) = (&t[0..2], &t[2..4], &t[4..]);
        (h.parse::<i64>().unwrap() * 3600 + m.parse::<i64>().unwrap() * 60) * 1000
            + (sec.parse::<f64>().unwrap() * 1000.0).round() as i64
    };
    let fields =
        |l: &str| -> Vec<String> { l[1..l.find('*').unwrap()].split(',').map(str::to_owned).collect() };
    let midnight_at = tod_ms(&fields(&lines[600])[1]);
    let shift_ms = 86_400_000 - midnight_at; // epoch 300 (line 601) at 00:00:00.000 of 3 August
    let mut moved = Vec::new();
    for l in &lines {
        let mut f = fields(l);
        let t = tod_ms(&f[1]) + shift_ms;
        let (day, t) = (t / 86_400_000, t % 86_400_000);
        f[1] = format!("{:02}{:02}{:02}.{:03}", t / 3_600_000, t / 60_000 % 60, t / 1000 % 60, t % 1000);
        if f[0] == "GPRMC" && day == 1 {
            f[9] = "030818".into();
        }
        moved.push(wsnav_io::nmea::sentence(&f.join(",")));
    }
    // The first GGA of the new day comes before its RMC.
    let i = moved.iter().position(|l| l.contains(",000000.000,")).unwrap();
    moved.swap(i, i + 1);
    let path = temp_path("midnight.nmea");
    std::fs::write(&path, moved.join("\r\n")).unwrap();
    let run = |nmea: &Path, csv: &Path| {
        let o = cli(&[
            "run",
            "--can",
            s(&can),
            "--nmea",
            s(nmea),
            "--config",
            s(&config),
            "--gnss-outage",
            "40:60",
            "--filter",
            "wheelspeed",
            "--csv",
            s(csv),
        ]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        (out, std::fs::read_to_string(csv).unwrap())
    };
    let (out, csv) = run(&nmea, &temp_path("day.csv"));
    let (out_m, csv_m) = run(&path, &temp_path("midnight.csv"));
    assert!(out_m.contains("skipped messages: none"), "{out_m}");
    assert!((position_error(&out, 0) - position_error(&out_m, 0)).abs() < 1e-9);
    let stamps = |c: &str| -> Vec<i64> {
        c.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect()
    };
    let (a, b) = (stamps(&csv), stamps(&csv_m));
    assert_eq!(a.len(), b.len());
    assert!(b.windows(2).all(|w| w[0] < w[1]), "stamps keep increasing across midnight");
    let shift_ns = shift_ms * 1_000_000;
    assert!(a.iter().zip(&b).all(|(x, y)| y - x == shift_ns), "{} {}", a[0], b[0]);
    let midnight = 17_746 * 86_400_000_000_000_i64; // 2018-08-03T00:00:00Z
    assert!(b[0] < midnight && *b.last().unwrap() > midnight);
}

#[test]
fn unknown_dbc_signals_and_units_are_configuration_errors_naming_them() {
    let (can, nmea) = (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"));
    let base = std::fs::read_to_string(segment("rav4.toml"))
        .unwrap()
        .replace("dbc = \"toyota_2017_pt.dbc\"", &format!("dbc = \"{}\"", s(&segment("toyota_2017_pt.dbc"))));
    for (from, to, want) in [
        (
            "WHEEL_SPEEDS.WHEEL_SPEED_RL",
            "WHEEL_SPEEDS.WHEEL_SPEED_XL",
            "message WHEEL_SPEEDS has no signal WHEEL_SPEED_XL",
        ),
        ("KINEMATICS.YAW_RATE", "KINEMATIK.YAW_RATE", "message KINEMATIK is not in the DBC"),
        ("KINEMATICS.YAW_RATE", "KINEMATICS.ACCEL_Y", "signal KINEMATICS.ACCEL_Y has unit \"m/s^2\""),
    ] {
        let path = temp_path("bad-signal.toml");
        std::fs::write(&path, base.replace(from, to)).unwrap();
        let o = cli(&["run", "--can", s(&can), "--nmea", s(&nmea), "--config", s(&path)]);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(want) && err.contains("toyota_2017_pt.dbc"), "{err}");
    }
}

/// A pair too short to align is an error that says so (and what to give instead); the offset
/// given, the same pair runs.
#[test]
fn a_pair_too_short_to_align_says_so() {
    let (can, nmea, config) =
        (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"), segment("rav4.toml"));
    let head = |from: &Path, to: &Path, n: usize| {
        let text = std::fs::read_to_string(from).unwrap();
        std::fs::write(to, text.lines().take(n).collect::<Vec<_>>().join("\n")).unwrap();
    };
    let (short_can, short_nmea) = (temp_path("short.log"), temp_path("short.nmea"));
    head(&can, &short_can, 1200); // ~7 s
    head(&nmea, &short_nmea, 140); // ~7 s
    let o = cli(&["run", "--can", s(&short_can), "--nmea", s(&short_nmea), "--config", s(&config)]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("short.nmea: cannot put") && err.contains("too short") && err.contains("--time-offset"),
        "{err}"
    );
    let o = cli(&[
        "run",
        "--can",
        s(&short_can),
        "--nmea",
        s(&short_nmea),
        "--config",
        s(&config),
        "--time-offset",
        "1533180079.79",
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(text(&o).0.contains("given by --time-offset; no estimate beside it"), "{:?}", text(&o));
}
