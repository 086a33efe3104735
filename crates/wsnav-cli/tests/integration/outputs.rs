//! Issue 21 at the process boundary: outputs that never destroy or hide data (an output that
//! is an input or another output, under any name, is refused before anything is written; a run
//! that fails leaves the file it would have replaced; a run that gives nothing, or nothing for
//! part of the log, says why), the OS's message said once, the outage window naming the log's
//! span, and the one config precedence rule.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::util::temp_path;
use crate::util::{cli, s, segment};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A 30 s simulated garage drive, made once per test process.
fn log() -> &'static PathBuf {
    static LOG: OnceLock<PathBuf> = OnceLock::new();
    LOG.get_or_init(|| {
        let p = temp_path("outputs-drive.mcap");
        let o = cli(&["simulate", "--scenario", "garage", "--duration", "30", "--out", s(&p)]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        p
    })
}

/// A copy of the drive of its own, for a test that could harm it.
fn copy(name: &str) -> PathBuf {
    let p = temp_path(name);
    std::fs::copy(log(), &p).unwrap();
    p
}

#[test]
fn an_output_that_is_the_input_is_refused_and_the_input_kept() {
    let input = copy("outputs-self.mcap");
    let before = std::fs::read(&input).unwrap();
    let o = cli(&["run", s(&input), "--out", s(&input)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("--out") && err.contains("is the log") && err.contains("nothing written"), "{err}");
    assert_eq!(std::fs::read(&input).unwrap(), before, "the log is untouched");
    // Under other names: a path with .., a symbolic link, a hard link.
    let dir = input.parent().unwrap();
    let dotted = dir.join("x/../outputs-self.mcap");
    std::fs::create_dir_all(dir.join("x")).unwrap();
    #[cfg(unix)]
    {
        let link = temp_path("outputs-link.csv");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(&input, &link).unwrap();
        let hard = temp_path("outputs-hard.csv");
        let _ = std::fs::remove_file(&hard);
        std::fs::hard_link(&input, &hard).unwrap();
        for out in [&dotted, &link, &hard] {
            let o = cli(&["run", s(&input), "--csv", s(out)]);
            assert_eq!(o.status.code(), Some(2), "{}: {}", out.display(), text(&o.stderr));
            assert_eq!(std::fs::read(&input).unwrap(), before, "{}", out.display());
        }
    }
}

#[test]
fn a_csv_naming_the_candump_input_is_refused() {
    let can = temp_path("outputs-can.log");
    std::fs::copy(segment("raw_can_0aa_024.log"), &can).unwrap();
    let before = std::fs::read(&can).unwrap();
    let o = cli(&[
        "run",
        "--can",
        s(&can),
        "--nmea",
        s(&segment("gnss_ublox.nmea")),
        "--config",
        s(&segment("rav4.toml")),
        "--csv",
        s(&can),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("--csv") && text(&o.stderr).contains("is --can"), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(&can).unwrap(), before, "the candump log is untouched");
}

#[test]
fn two_outputs_in_one_file_are_refused_and_nothing_is_written() {
    for (a, b) in [("--csv", "--events"), ("--csv", "--out")] {
        let out = temp_path(&format!("outputs-both{b}.csv"));
        let _ = std::fs::remove_file(&out);
        let o = cli(&["run", s(log()), a, s(&out), b, s(&out)]);
        assert_eq!(o.status.code(), Some(2), "{a} {b}: {}", text(&o.stderr));
        assert!(text(&o.stderr).contains(&format!("{b} {} is {a}", out.display())), "{}", text(&o.stderr));
        assert!(!out.exists(), "{a} {b}: nothing written");
    }
}

#[test]
fn a_failed_run_leaves_the_file_it_would_have_replaced() {
    let csv = temp_path("outputs-kept.csv");
    std::fs::write(&csv, "last night's estimates\n").unwrap();
    let truth = temp_path("outputs-bad-truth.csv");
    std::fs::write(&truth, "when,where\n1,2\n").unwrap();
    let o = cli(&["run", s(log()), "--csv", s(&csv), "--truth", s(&truth), "--gnss-outage", "10:-5"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("outputs-bad-truth.csv") && err.contains("no time column"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "last night's estimates\n", "no header-only CSV");
    let leftovers: Vec<_> = std::fs::read_dir(csv.parent().unwrap())
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().contains("outputs-kept.csv.wsnav"))
        .collect();
    assert!(leftovers.is_empty(), "a temporary file was left: {leftovers:?}");
    // A truth file in unix seconds and east/north is read, and says which columns it took.
    let good = temp_path("outputs-truth-seconds.csv");
    std::fs::write(&good, "t_unix,east_m,north_m\n1700000000.0,0,0\n").unwrap();
    let o = cli(&["run", s(log()), "--truth", s(&good), "--gnss-outage", "10:-5"]);
    let err = text(&o.stderr);
    assert!(err.contains("'east_m' and 'north_m' are in an ENU frame"), "{err}");
}

#[test]
fn a_run_that_gives_nothing_says_why_and_fails() {
    let csv = temp_path("outputs-nothing.csv");
    let o = cli(&["run", s(log()), "--gnss-outage", "0:1000", "--csv", s(&csv)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("no estimates") && err.contains("covers the whole log"), "{err}");
    // A time offset that leaves no overlap between the wheels and GNSS.
    let o = cli(&["run", s(log()), "--time-offset", "100", "--csv", s(&csv)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("no estimates") && err.contains("do not overlap"), "{err}");
}

#[test]
fn estimates_missing_at_the_start_are_named_smoothed_or_not() {
    // GNSS starts 10 s in: the filters (and the smoother) have nothing before it.
    let late = temp_path("outputs-late-gnss.mcap");
    let o = cli(&["simulate", "--scenario", "garage", "--duration", "30", "--out", s(&late)]);
    assert!(o.status.success());
    let edited = temp_path("outputs-late-gnss-edited.mcap");
    drop_gnss_before(&late, &edited, 10.0);
    for extra in [&[][..], &["--smooth"][..]] {
        let mut args = vec!["run", s(&edited)];
        args.extend_from_slice(extra);
        let o = cli(&args);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let err = text(&o.stderr);
        assert!(
            err.contains("no estimates for the first 1") && err.contains("first GNSS fix and course"),
            "{err}"
        );
        if !extra.is_empty() {
            assert!(err.contains("smoothing cannot reach back before it"), "{err}");
        }
    }
}

/// Copy a log without its GNSS messages before `t_s` seconds of log time.
fn drop_gnss_before(from: &Path, to: &Path, t_s: f64) {
    let bytes = std::fs::read(from).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(std::fs::File::create(to).unwrap()))
        .unwrap();
    let mut first = None;
    let mut ids = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let t0 = *first.get_or_insert(m.log_time);
        let gnss = m.channel.topic.contains("gps")
            || m.channel.topic.contains("gnss")
            || m.channel.topic.contains("fix");
        if gnss && (m.log_time - t0) as f64 * 1e-9 < t_s {
            continue;
        }
        let id = *ids.entry(m.channel.id).or_insert_with(|| w.add_channel_for(&m.channel));
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: 0,
            log_time: m.log_time,
            publish_time: m.log_time,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
    }
    w.finish().unwrap();
}

trait AddChannel {
    fn add_channel_for(&mut self, c: &mcap::Channel<'_>) -> u16;
}

impl<W: std::io::Write + std::io::Seek> AddChannel for mcap::Writer<W> {
    fn add_channel_for(&mut self, c: &mcap::Channel<'_>) -> u16 {
        let s = c.schema.as_ref().unwrap();
        let schema = self.add_schema(&s.name, &s.encoding, &s.data).unwrap();
        self.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata).unwrap()
    }
}

#[test]
fn the_os_message_is_said_once_and_the_outage_names_the_span() {
    let o = cli(&["run", s(&temp_path("outputs-missing.mcap"))]);
    assert_eq!(o.status.code(), Some(3));
    let err = text(&o.stderr);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    let short = temp_path("outputs-3s.mcap");
    let o = cli(&["simulate", "--scenario", "garage", "--duration", "3", "--out", s(&short)]);
    assert!(o.status.success());
    let o = cli(&["run", s(&short), "--gnss-outage", "20:-2"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("the log spans 0..3.0 s"), "{}", text(&o.stderr));
    // simulate: --out and --truth in one file are refused too.
    let same = temp_path("outputs-sim-same.csv");
    let o =
        cli(&["simulate", "--scenario", "garage", "--duration", "3", "--out", s(&same), "--truth", s(&same)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(!same.exists());
}
