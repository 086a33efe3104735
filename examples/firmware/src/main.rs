//! The filters as Cortex-M4F firmware (thumbv7em-none-eabihf), run under QEMU's mps2-an386:
//! replays the embedded drive ([`wsnav_firmware::DRIVE`]) through the fused filter and the
//! paper's gyro filter in f64, times every push, and prints the report over semihosting, then exits
//! QEMU (`-semihosting-config enable=on,target=native`). See `firmware.rs` for the clock.
#![no_std]
#![no_main]
// cortex-m-rt's entry point is an exported symbol.
#![allow(unsafe_code)]

mod firmware;

#[cortex_m_rt::entry]
fn main() -> ! {
    firmware::main::<true, f64>()
}
