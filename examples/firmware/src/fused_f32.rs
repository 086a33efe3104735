//! The fused filter alone in f32 as Cortex-M4F firmware: the image the firmware goals are about
//! (flash, state, instructions per step).
#![no_std]
#![no_main]
// cortex-m-rt's entry point is an exported symbol.
#![allow(unsafe_code)]

mod firmware;

#[cortex_m_rt::entry]
fn main() -> ! {
    firmware::main::<false, f32>()
}
