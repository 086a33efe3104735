//! The fused filter alone as Cortex-M4F firmware: the image of `main.rs` without the paper's
//! gyro filter, for the flash size of an image with one fused filter (f64).
#![no_std]
#![no_main]
// cortex-m-rt's entry point is an exported symbol.
#![allow(unsafe_code)]

mod firmware;

#[cortex_m_rt::entry]
fn main() -> ! {
    firmware::main::<false, f64>()
}
