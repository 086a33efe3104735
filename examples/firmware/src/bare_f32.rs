//! The fused filter alone in f32 with nothing around it: no drive, no decoder, no report, no
//! formatting (the panic and fault handlers only stop). Not run: it is the flash of the filter
//! itself (docs/firmware.md), against the measured image's (`wsnav-firmware-fused-f32`, which
//! adds the embedded drive, its decoder, the timing, the report and core::fmt). Its
//! measurements come through `core::hint::black_box`, so the optimiser keeps every push's code,
//! and the estimate goes out through it. Built only with `--features bare`:
//!   cargo build --release --manifest-path examples/firmware/Cargo.toml \
//!       --target thumbv7em-none-eabihf --features bare --bin wsnav-firmware-bare-f32
#![no_std]
#![no_main]
// cortex-m-rt's entry point and exception handler are exported symbols.
#![allow(unsafe_code)]

use core::hint::black_box;
use core::panic::PanicInfo;

use cortex_m_rt::{ExceptionFrame, exception};
use wsnav_core::filter::Fused;
use wsnav_core::measurement::{Measurement, Stamped};
use wsnav_core::{Config, Filter};

unsafe extern "C" {
    /// cortex-m-rt's handler of every exception and interrupt without its own.
    fn DefaultHandler();
}

/// The device's interrupt vectors (cortex-m-rt's `device` feature): the 32 of QEMU's mps2-an386
/// (its Cortex-M4's `num-irq`), every one DefaultHandler: the image enables no interrupt. (A
/// generic Armv7-M table has 240: 832 B more flash.)
#[unsafe(link_section = ".vector_table.interrupts")]
#[unsafe(no_mangle)]
static __INTERRUPTS: [unsafe extern "C" fn(); 32] = [DefaultHandler; 32];

#[cortex_m_rt::entry]
fn main() -> ! {
    if let Ok(mut filter) = Filter::<9, Fused, f32>::new(black_box(Config::default())) {
        while !black_box(false) {
            let m = black_box(Stamped { stamp_ns: 0, value: Measurement::Gyro { yaw_rate_radps: 0.0 } });
            black_box(filter.push(&m).is_ok());
            black_box(filter.estimate());
        }
    }
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(_: &PanicInfo<'_>) -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

#[exception]
unsafe fn HardFault(_: &ExceptionFrame) -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}
