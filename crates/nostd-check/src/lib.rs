//! Links wsnav-core into a `#![no_std]` static library and runs one filter step, so that the
//! whole filter path is compiled without std and without an allocator.
#![no_std]

use core::panic::PanicInfo;

use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_core::{Config, GyroFilter, WheelspeedFilter};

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
