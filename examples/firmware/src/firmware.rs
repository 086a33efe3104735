//! The firmware both images share: the instruction clock, the output, the replay and the
//! exit, and the panic and HardFault handlers.
//!
//! Instructions are counted with SysTick on the processor clock: QEMU's `-icount shift=0` makes
//! each instruction one nanosecond of virtual time, and the MPS2 board's processor clock is
//! 25 MHz, so one SysTick count is 40 instructions. A known loop (`spin`) checks that ratio, and
//! the mean cost of reading the clock is measured and subtracted. (The DWT cycle counter is not
//! modelled by QEMU 7.2: its registers read as zero; build with `--features dwt` to see it.)
// The calibration loop's and the stack painter's inline assembly and raw pointers, and
// cortex-m-rt's HardFault handler.
#![allow(unsafe_code)]

use core::fmt::{self, Write};
use core::panic::PanicInfo;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{ExceptionFrame, exception};
use cortex_m_semihosting::{debug, hio};

use wsnav_core::Real;
use wsnav_firmware::Piece::{Hex, T, U};
use wsnav_firmware::{Clock, DRIVE, put, replay, write_report};

/// Virtual nanoseconds (= instructions under `-icount shift=0`) per SysTick count at the MPS2's
/// 25 MHz processor clock.
const NS_PER_TICK: u32 = 40;
/// SysTick is a 24-bit down-counter.
const SYST_MASK: u32 = 0x00ff_ffff;
/// Iterations of the calibration loop (two instructions each).
const SPIN: u32 = 50_000;
/// What the free stack is painted with before the replay, to find how deep it went.
const PAINT: u32 = 0x5717_ac4d;
/// Stack painted below the painter's own frame (bytes): far more than the replay needs.
const PAINTED: usize = 256 * 1024;

unsafe extern "C" {
    /// The lowest stack address (cortex-m-rt's link.x: the end of .bss and .uninit).
    static _stack_end: u32;
}

unsafe extern "C" {
    /// cortex-m-rt's handler of every exception and interrupt without its own.
    fn DefaultHandler();
}

/// The device's interrupt vectors (cortex-m-rt's `device` feature): the 32 of QEMU's mps2-an386
/// (its Cortex-M4's `num-irq`), every one DefaultHandler: the replay enables no interrupt. (A
/// generic Armv7-M table has 240: 832 B more flash.)
#[unsafe(link_section = ".vector_table.interrupts")]
#[unsafe(no_mangle)]
static __INTERRUPTS: [unsafe extern "C" fn(); 32] = [DefaultHandler; 32];

/// Paints the [`PAINTED`] bytes of stack below this function's frame (less a margin for the
/// frame itself); returns the painted range's top.
#[inline(never)]
fn paint_stack() -> usize {
    let sp: usize;
    // SAFETY: reads the stack pointer into a register.
    unsafe { core::arch::asm!("mov {}, sp", out(reg) sp, options(nomem, nostack)) };
    let top = (sp - 64) & !3;
    let bottom = (top - PAINTED).max(core::ptr::addr_of!(_stack_end) as usize);
    for p in (bottom..top).step_by(4) {
        // SAFETY: free stack below the live frames (no interrupt is enabled to use it), in RAM.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
    }
    top
}

/// Bytes of stack below `top` that were written since [`paint_stack`].
fn stack_used(top: usize) -> usize {
    let bottom = (top - PAINTED).max(core::ptr::addr_of!(_stack_end) as usize);
    // SAFETY: the painted range, in RAM.
    let lowest =
        (bottom..top).step_by(4).find(|&p| unsafe { core::ptr::read_volatile(p as *const u32) } != PAINT);
    lowest.map_or(0, |p| top - p)
}

/// Instructions from `SysTick`, less the mean cost of the two reads.
struct SysTickClock {
    overhead: u32,
}

impl Clock for SysTickClock {
    #[inline]
    fn start(&mut self) -> u32 {
        SYST::get_current()
    }

    #[inline]
    fn since(&mut self, start: u32) -> u32 {
        let ticks = start.wrapping_sub(SYST::get_current()) & SYST_MASK;
        (ticks * NS_PER_TICK).saturating_sub(self.overhead)
    }
}

/// `n` iterations of `subs; bne`: 2 n instructions (plus the two of the set-up).
#[inline(never)]
fn spin(n: u32) {
    // SAFETY: a register-only loop; it touches no memory and no stack.
    unsafe {
        core::arch::asm!("1:", "subs {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
}

/// Output collected in RAM and written with one semihosting call.
struct Buffer {
    bytes: [u8; 16 * 1024],
    len: usize,
}

impl Write for Buffer {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let end = self.len + s.len();
        self.bytes.get_mut(self.len..end).ok_or(fmt::Error)?.copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

#[cfg(feature = "dwt")]
fn dwt_probe(out: &mut Buffer, cp: &mut cortex_m::Peripherals) -> fmt::Result {
    use cortex_m::peripheral::DWT;
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();
    let before = DWT::cycle_count();
    spin(SPIN);
    let after = DWT::cycle_count();
    let yes_no = |b: bool| if b { "true" } else { "false" };
    put(
        out,
        &[
            T("dwt: has cycle counter "),
            T(yes_no(DWT::has_cycle_counter())),
            T(", enabled "),
            T(yes_no(DWT::cycle_counter_enabled())),
            T(", CYCCNT over the "),
            U(u64::from(2 * SPIN)),
            T("-instruction loop: "),
            U(u64::from(after.wrapping_sub(before))),
            T("\n"),
        ],
    )
}

/// With `--features trace`: the clock also logs each push's instructions, in push order.
#[cfg(feature = "trace")]
struct Tracing<'a> {
    clock: SysTickClock,
    log: &'a mut [u32],
    len: usize,
}

#[cfg(feature = "trace")]
impl Clock for Tracing<'_> {
    fn start(&mut self) -> u32 {
        self.clock.start()
    }

    fn since(&mut self, start: u32) -> u32 {
        let n = self.clock.since(start);
        if let Some(slot) = self.log.get_mut(self.len) {
            *slot = n;
            self.len += 1;
        }
        n
    }
}

/// Prints the trace: `trace FILTER KIND INSTRUCTIONS`, one line a push.
#[cfg(feature = "trace")]
fn print_trace<const GYRO: bool>(log: &[u32]) -> fmt::Result {
    use wsnav_firmware::drive::Drive;
    let Ok(mut stdout) = hio::hstdout() else { return Err(fmt::Error) };
    let Ok(drive) = Drive::parse(DRIVE) else { return Err(fmt::Error) };
    let filters: &[&str] = if GYRO { &["fused", "gyro"] } else { &["fused"] };
    let mut entries = log.iter();
    for m in drive.measurements().flatten() {
        let kind = match m.value {
            wsnav_core::measurement::Measurement::Wheels(_) => "wheels",
            wsnav_core::measurement::Measurement::Gyro { .. } => "gyro",
            wsnav_core::measurement::Measurement::GnssFix(_) => "fix",
            _ => "velocity",
        };
        for filter in filters {
            let Some(n) = entries.next() else { return Ok(()) };
            put(&mut stdout, &[T("trace "), T(filter), T(" "), T(kind), T(" "), U(u64::from(*n)), T("\n")])?;
        }
    }
    Ok(())
}

fn run<const GYRO: bool, S: Real>(out: &mut Buffer) -> fmt::Result {
    let Some(mut cp) = cortex_m::Peripherals::take() else { return out.write_str("no peripherals\n") };
    cp.SYST.set_clock_source(SystClkSource::Core);
    cp.SYST.set_reload(SYST_MASK);
    cp.SYST.clear_current();
    cp.SYST.enable_counter();
    #[cfg(feature = "dwt")]
    dwt_probe(out, &mut cp)?;

    let mut clock = SysTickClock { overhead: 0 };
    let reads = 4096_u32;
    let mut sum = 0_u64;
    for _ in 0..reads {
        let t = clock.start();
        sum += u64::from(clock.since(t));
    }
    clock.overhead = ((sum + u64::from(reads / 2)) / u64::from(reads)) as u32;
    let t = clock.start();
    spin(SPIN);
    let measured = clock.since(t);
    put(
        out,
        &[
            T("clock: SysTick at the 25 MHz processor clock, "),
            U(u64::from(NS_PER_TICK)),
            T(" instructions a count; reading it costs "),
            U(u64::from(clock.overhead)),
            T(" instructions (subtracted); a "),
            U(u64::from(2 * SPIN + 2)),
            T("-instruction loop measured "),
            U(u64::from(measured)),
            T("\n"),
        ],
    )?;

    #[cfg(feature = "trace")]
    #[allow(clippy::large_stack_arrays)] // 48 KiB of the board's 4 MiB, in a diagnostic build
    let mut log = [0_u32; 12 * 1024];
    #[cfg(feature = "trace")]
    let mut clock = Tracing { clock, log: &mut log, len: 0 };
    let top = paint_stack();
    let result = replay::<GYRO, S>(DRIVE, &mut clock);
    let stack = stack_used(top);
    #[cfg(feature = "trace")]
    print_trace::<GYRO>(&clock.log[..clock.len])?;
    match result {
        Ok(report) => {
            write_report(out, &report, true)?;
            put(
                out,
                &[
                    T("stack: replay() and the pushes it makes used "),
                    U(stack as u64),
                    T(" B below its caller's frame\n"),
                ],
            )
        }
        Err(e) => put(out, &[T("replay failed: "), T(e.describe()), T("\n")]),
    }
}

/// Replays the drive in the scalar `S` (through the gyro filter too with `GYRO`), prints the
/// report and exits QEMU.
pub fn main<const GYRO: bool, S: Real>() -> ! {
    let mut out = Buffer { bytes: [0; 16 * 1024], len: 0 };
    let ok = run::<GYRO, S>(&mut out).is_ok();
    if let Ok(mut stdout) = hio::hstdout() {
        let _ = stdout.write_all(&out.bytes[..out.len]);
        if !ok {
            let _ = stdout.write_str("output truncated\n");
        }
    }
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &PanicInfo<'_>) -> ! {
    if let Ok(mut stderr) = hio::hstderr() {
        // Where, without the message: formatting it would link core::fmt into the image.
        let _ = match info.location() {
            Some(at) => put(
                &mut stderr,
                &[
                    T("panic at "),
                    T(at.file()),
                    T(":"),
                    U(u64::from(at.line())),
                    T(":"),
                    U(u64::from(at.column())),
                    T("\n"),
                ],
            ),
            None => stderr.write_str("panic\n"),
        };
    }
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    if let Ok(mut stderr) = hio::hstderr() {
        let _ = put(&mut stderr, &[T("hard fault at pc 0x"), Hex(u64::from(frame.pc()), 8), T("\n")]);
    }
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
