//! `wsnav-cli run`'s reader alone: every message of an MCAP file through `McapSource` (decode,
//! reorder), nothing else. `cargo run --release -p wsnav-benches --bin source_only -- FILE.mcap`

use wsnav_io::{McapSource, SourceEvent, TopicConfig};

fn main() {
    let path = std::env::args().nth(1).expect("usage: source_only FILE.mcap");
    let start = std::time::Instant::now();
    let (mut n, mut sum) = (0_u64, 0_i64);
    for event in McapSource::open(&path, &TopicConfig::default()).expect("open") {
        if let Ok(SourceEvent::Measurement(item)) = event {
            n += 1;
            sum = sum.wrapping_add(item.measurement.stamp_ns);
        }
    }
    println!("{n} measurements in {:.3} s (checksum {sum})", start.elapsed().as_secs_f64());
}
