//! What `run` says about clocks: how the wheels were put on the GNSS clock, and the GNSS
//! latency against the wheels (loudly when it is over 0.5 s: a wrong clock, not a latency).

use wsnav_cli::pipeline::RunOutcome;
use wsnav_io::clock::OffsetEstimate;

/// Offsets above this (s) on one clock are not a receiver's latency but a clock error.
pub const LOUD_S: f64 = 0.5;

/// Print the clock lines of a run (stdout), and a warning (stderr) for a large GNSS offset on
/// one clock.
pub fn print_clock(o: &RunOutcome, input: &str) {
    if let Some(a) = &o.alignment {
        let how = match (&a.estimate, a.given) {
            (Some(e), false) => format!("estimated from wheel and GNSS speed: {e}"),
            (Some(e), true) => format!("given by --time-offset; the speeds say {e}"),
            (None, true) => "given by --time-offset; no estimate beside it".to_owned(),
            (None, false) => "estimated".to_owned(),
        };
        println!(
            "clock: GNSS time = wheel time {:+.3} s ({how}); estimates are stamped on the GNSS clock",
            a.offset_ns as f64 * 1e-9
        );
    }
    match &o.latency {
        Some(Ok(e)) => {
            println!("GNSS latency against the wheels: {e}");
            if e.offset_s().abs() > LOUD_S {
                warn_offset(e, input);
            }
        }
        Some(Err(e)) => println!("GNSS latency against the wheels: not estimated ({e})"),
        None => {}
    }
}

fn warn_offset(e: &OffsetEstimate, input: &str) {
    let s = e.offset_s();
    let hint = if (s.abs() - 18.0).abs() < 1.5 {
        " (GPS time is 18 s ahead of UTC: is one stream stamped in GPS time?)"
    } else {
        ""
    };
    eprintln!(
        "warning: {input}: the GNSS is {:.3} s {} the wheels{hint}; fixes are compared with wheel data from another moment (expect gated fixes and large errors): rerun with --time-offset auto (or --time-offset {s:.3})",
        s.abs(),
        if s > 0.0 { "late against" } else { "early against" }
    );
}
