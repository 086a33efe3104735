//! The engine over a simulated log: every face's order of estimates, outputs that never
//! destroy an input, and a run that says why nothing came out.

use wsnav_io::config::RunConfig;
use wsnav_run::sink::columns::{ColumnsSink, write_csv};
use wsnav_run::spec::{FilterChoice, OutageSpec};
use wsnav_run::{Input, NoProgress, RunError, RunSpec, Warning};

use crate::util::{garage, temp_path};

fn spec() -> RunSpec {
    RunSpec::new(Input::Log(garage().clone()), RunConfig::default())
}

#[test]
fn the_csv_of_columns_is_the_csv_sinks_byte_for_byte() {
    for filters in ["wheelspeed", "both", "all"] {
        let csv = temp_path(&format!("engine-{filters}.csv"));
        let mut s = spec();
        s.filters = FilterChoice::parse(filters).unwrap();
        s.outputs.csv = Some(csv.clone());
        s.outage = Some(OutageSpec::new(20.0, -5.0).unwrap());
        let mut columns = ColumnsSink::default();
        let report = wsnav_run::run(&s, &mut [&mut columns], &mut NoProgress).unwrap();
        assert_eq!(report.filters.len(), s.filters.kinds(true).len());
        let again = temp_path(&format!("engine-{filters}-columns.csv"));
        let refs: Vec<_> = columns.filters.iter().collect();
        write_csv(&again, &refs).unwrap();
        let (a, b) = (std::fs::read(&csv).unwrap(), std::fs::read(&again).unwrap());
        assert!(a.len() > 10_000, "{filters}: {} bytes", a.len());
        assert!(a == b, "{filters}: the two CSVs differ");
        // Rows by stamp, equal stamps in filter order.
        let text = String::from_utf8(a).unwrap();
        let stamps: Vec<i64> =
            text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
        assert!(stamps.windows(2).all(|w| w[0] <= w[1]), "{filters}: rows out of stamp order");
    }
}

#[test]
fn an_output_naming_an_input_writes_nothing() {
    let log = temp_path("engine-clash.mcap");
    std::fs::copy(garage(), &log).unwrap();
    let before = std::fs::read(&log).unwrap();
    let mut s = RunSpec::new(Input::Log(log.clone()), RunConfig::default());
    s.outputs.foxglove = Some(log.clone());
    let e = wsnav_run::run(&s, &mut [], &mut NoProgress).unwrap_err();
    assert!(matches!(e, RunError::Output(_)), "{e}");
    assert_eq!(e.class(), wsnav_run::ErrorClass::Usage);
    assert!(e.to_string().contains("--out") && e.to_string().contains("is the log"), "{e}");
    assert_eq!(std::fs::read(&log).unwrap(), before, "the log is untouched");
    // Two outputs in one file.
    let mut s = spec();
    let both = temp_path("engine-both.csv");
    s.outputs.csv = Some(both.clone());
    s.outputs.events = Some(both.clone());
    let e = wsnav_run::run(&s, &mut [], &mut NoProgress).unwrap_err().to_string();
    assert!(e.contains("--events") && e.contains("is --csv"), "{e}");
    assert!(!both.exists(), "nothing written");
}

#[test]
fn an_outage_over_the_whole_log_says_why_nothing_came_out() {
    let mut s = spec();
    s.outage = Some(OutageSpec::new(0.0, 1000.0).unwrap());
    let csv = temp_path("engine-nothing.csv");
    s.outputs.csv = Some(csv.clone());
    let report = wsnav_run::run(&s, &mut [], &mut NoProgress).unwrap();
    let why = report.nothing_estimated().expect("nothing came out");
    assert!(why.contains("covers the whole log"), "{why}");
    assert!(report.warnings().iter().any(|w| matches!(w, Warning::NoEstimates { .. })));
}

/// What a run wrote and reported, but its wall time.
fn outcome(mut s: RunSpec, name: &str) -> Vec<String> {
    let csv = temp_path(&format!("{name}.csv"));
    let events = temp_path(&format!("{name}.events.csv"));
    s.outputs.csv = Some(csv.clone());
    s.outputs.events = Some(events.clone());
    let mut columns = ColumnsSink::default();
    let report = match wsnav_run::run(&s, &mut [&mut columns], &mut NoProgress) {
        Ok(r) => r,
        Err(e) => return vec![e.to_string()],
    };
    let again = temp_path(&format!("{name}.columns.csv"));
    let refs: Vec<_> = columns.filters.iter().collect();
    write_csv(&again, &refs).unwrap();
    let read =
        |p: &std::path::Path| String::from_utf8_lossy(&std::fs::read(p).unwrap_or_default()).into_owned();
    vec![
        read(&csv),
        read(&events),
        read(&again),
        format!("{:?}", report.filters),
        format!("{:?} {:?} {:?} {:?}", report.read, report.skipped, report.span_ns, report.outage),
        format!("{:?} {:?} {:?}", report.fatal, report.latency, report.diagnostics),
        format!("{:?}", report.warnings()),
    ]
}

#[test]
fn one_thread_runs_as_the_threads_do_bit_for_bit() {
    let cut = temp_path("engine-cut.mcap");
    let bytes = std::fs::read(garage()).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    for filters in ["wheelspeed", "both", "all"] {
        for case in ["outage", "smooth", "tyre", "cut"] {
            let mut s = spec();
            s.filters = FilterChoice::parse(filters).unwrap();
            match case {
                "outage" => s.outage = Some(OutageSpec::new(20.0, -5.0).unwrap()),
                "smooth" => s.smooth = true,
                "tyre" => {
                    s.tyre_events = true;
                    s.collect_series = true;
                }
                _ => s.input = Input::Log(cut.clone()),
            }
            let mut one = s.clone();
            one.threads = false;
            let (a, b) = (
                outcome(s, &format!("threads-{filters}-{case}")),
                outcome(one, &format!("one-{filters}-{case}")),
            );
            assert!(a.len() > 1 || case == "cut", "{filters} {case}: {a:?}");
            if a.len() > 1 {
                assert!(a[0].len() > 10_000, "{filters} {case}: {} bytes", a[0].len());
            }
            for (x, y) in a.iter().zip(&b) {
                assert!(x == y, "{filters} {case}: the one-thread run differs:\n{x:.300}\n{y:.300}");
            }
            assert_eq!(a.len(), b.len());
        }
    }
}
