//! The fused filter and the paper's gyro filter in f32 as Cortex-M4F firmware: the image of
//! `main.rs` with the filters computing in single precision, the M4F's FPU's own.
#![no_std]
#![no_main]
// cortex-m-rt's entry point is an exported symbol.
#![allow(unsafe_code)]

mod firmware;

#[cortex_m_rt::entry]
fn main() -> ! {
    firmware::main::<true, f32>()
}
