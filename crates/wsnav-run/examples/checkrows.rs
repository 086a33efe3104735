//! Debug: the configuration check's rows on a candump + NMEA pair.
//! `cargo run --release -p wsnav-run --example checkrows -- CAN NMEA CONFIG`
use wsnav_core::session::{FilterKind, Session, SessionOptions, Step};
use wsnav_io::SourceEvent;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let config = wsnav_io::config::load(std::path::Path::new(&a[2])).unwrap();
    let (source, _) = wsnav_io::text_logs::open_text_logs(
        Some(a[0].as_ref()),
        Some(a[1].as_ref()),
        &config.topics,
        wsnav_io::recording::TimeOffset::Auto,
        config.filter.vehicle.wheel_radius_m,
        config.filter.tuning.gnss_position_sigma_m,
    )
    .unwrap();
    let mut s = Session::new(FilterKind::Fused, config.filter, SessionOptions::default()).unwrap();
    let mut step = Step::default();
    for e in source {
        if let Ok(SourceEvent::Measurement(i)) = e {
            s.push_into(&i.measurement, &mut step);
        }
    }
    for r in s.config_check().blocks_gathered() {
        println!("{:.0} {:.2} {:.2} {:.4} {:.4} {:.4} {:.2}", r[0], r[1], r[2], r[3], r[4], r[5], r[6]);
    }
    println!("{:?}", s.summary().check);
}
