//! The firmware's replay on the host: `wsnav-firmware-host` prints the same report as the
//! firmware (its `state` lines are what scripts/embedded.sh compares with QEMU's), from the same
//! embedded bytes and the same code ([`wsnav_firmware::replay`]), without instruction counts;
//! with `--fused-only`, the report of the `wsnav-firmware-fused` image; with `--f32`, the
//! filters in f32 (the `-f32` images).
//!
//! `wsnav-firmware-host write PATH` (with `--features write`) simulates the drive and writes it
//! in drive.bin's format ([`wsnav_firmware::drive`]): the garage loop (seed 1), 5 s from 60 s
//! into it (8.2 m/s at its start, 9.4 m/s at its end).
use std::process::ExitCode;

#[cfg(feature = "write")]
mod write;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        [] => replay::<true, f64>(),
        ["--fused-only"] => replay::<false, f64>(),
        ["--f32"] => replay::<true, f32>(),
        ["--fused-only", "--f32"] | ["--f32", "--fused-only"] => replay::<false, f32>(),
        #[cfg(feature = "write")]
        ["write", path] => match write::write(path) {
            Ok(len) => {
                println!("wrote {path}: {len} B");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("wsnav-firmware-host write: {e}");
                ExitCode::FAILURE
            }
        },
        _ => {
            eprintln!(
                "usage: wsnav-firmware-host [--fused-only] [--f32] | write PATH  (write needs --features write)"
            );
            ExitCode::from(2)
        }
    }
}

/// The firmware's replay on the host, its report on stdout.
fn replay<const GYRO: bool, S: wsnav_core::Real>() -> ExitCode {
    let report = match wsnav_firmware::replay::<GYRO, S>(wsnav_firmware::DRIVE, &mut wsnav_firmware::NoClock)
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("wsnav-firmware-host: replay failed: {e:?}");
            return ExitCode::FAILURE;
        }
    };
    let mut out = String::new();
    wsnav_firmware::write_report(&mut out, &report, false).expect("a String takes any text");
    print!("{out}");
    ExitCode::SUCCESS
}
