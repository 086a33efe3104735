//! Links wsnav-core into a `#![no_std]` static library and runs one filter step, so that the
//! whole filter path is compiled without std and without an allocator, and a snapshot of a
//! fused filter written into a stack buffer and restored (no allocator either).
#![no_std]

use core::panic::PanicInfo;

use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_core::{Config, FusedFilter, GyroFilter, WheelspeedFilter};

#[panic_handler]
fn panic(_: &PanicInfo<'_>) -> ! {
    loop {}
}

/// One wheel sample through both filters; returns 0 when both accepted it.
#[unsafe(no_mangle)]
pub extern "C" fn wsnav_nostd_smoke(stamp_ns: i64, left_rad: f64, right_rad: f64) -> i32 {
    let sample = Stamped { stamp_ns, value: Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) };
    let (Ok(mut ws), Ok(mut gyro)) = (WheelspeedFilter::new(Config::default()), GyroFilter::new(Config::default())) else {
        return 1;
    };
    match (ws.push(&sample), gyro.push(&sample)) {
        (Ok(_), Ok(_)) => 0,
        _ => 2,
    }
}

/// One wheel sample into a fused filter, snapshotted into a stack buffer and restored; returns
/// the snapshot's length, or -1 when any step failed.
#[unsafe(no_mangle)]
pub extern "C" fn wsnav_nostd_snapshot(stamp_ns: i64, left_rad: f64, right_rad: f64) -> i64 {
    let sample = Stamped { stamp_ns, value: Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) };
    let config = Config::default();
    let Ok(mut f) = FusedFilter::new(config) else { return -1 };
    if f.push(&sample).is_err() {
        return -1;
    }
    let mut buf = [0u8; wsnav_core::snapshot::CAPACITY];
    let Ok(len) = f.snapshot(&mut buf) else { return -1 };
    match FusedFilter::restore(&buf[..len], &config) {
        Ok(_) => len as i64,
        Err(_) => -1,
    }
}
