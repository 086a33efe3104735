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
