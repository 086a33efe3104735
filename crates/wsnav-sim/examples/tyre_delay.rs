//! Tyre alerts: detection delay against the size of a slow puncture (issue 13). A garage drive
//! (the paper's sensors, GNSS throughout) loses `drop` of rear radius on the left tyre, or on
//! both, linearly from 300 s to 360 s, and drives on to 660 s; the wheel-speed and gyro filters
//! run with the tyre monitor. For each size, wheel set and filter over `seeds` drives: how many
//! were reported (the first alert, of the right kind and for the right wheels only), and the
//! delay of the first alert after the drop ended (negative: before it ended).
//!
//! `cargo run --release -p wsnav-sim --example tyre_delay -- [seeds] [sizes_mm,...] [plot.svg]`
//! (defaults 5 and 0.2,0.3,0.5,0.75,1,1.5,2; with a third argument, the median delays as an SVG
//! plot)
use std::fmt::Write as _;
use std::sync::Mutex;

use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_core::tyre::{TyreConfig, TyreEventKind, Wheel};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Puncture, RearWheel, Scenario, SimConfig, simulate};

const START_S: f64 = 300.0;
const END_S: f64 = 360.0;
const DURATION_S: f64 = 660.0;
const KINDS: [FilterKind; 2] = [FilterKind::Wheelspeed, FilterKind::Gyro];

/// One drive's outcome per filter: the delay of the first alert after the drop ended (s), and
/// whether it named the right wheels only.
type Outcome = [(Option<(f64, bool)>, String); 2];
/// The first alert's stamp and its events (kind, wheel).
type First = Option<(i64, Vec<(TyreEventKind, Option<Wheel>)>)>;

fn one(seed: u64, wheel: RearWheel, drop_m: f64) -> Outcome {
    let mut sim = SimConfig::new(Scenario::Garage, seed);
    sim.duration_s = DURATION_S;
    sim.tyres.puncture = Some(Puncture { wheel, start_s: START_S, duration_s: END_S - START_S, drop_m });
    let drive = simulate(sim).expect("a valid drive");
    let config = filter_config_for(&drive.config, Tuning::default());
    let options = SessionOptions {
        outage: None,
        output_period_ns: 1_000_000_000,
        reference: Reference::Truth,
        warm_start: None,
    };
    let expected: &[Wheel] = match wheel {
        RearWheel::Left => &[Wheel::RearLeft],
        RearWheel::Right => &[Wheel::RearRight],
        RearWheel::Both => &[Wheel::RearRight, Wheel::RearLeft],
    };
    KINDS.map(|kind| {
        let mut session = Session::new(kind, config, options).expect("valid options");
        session.enable_tyre_monitor(TyreConfig::default());
        let mut first: First = None;
        let mut wrong = false;
        let mut all = String::new();
        for m in &drive.measurements {
            for e in session.push(m).tyre_events.iter() {
                let _ = write!(
                    all,
                    " {:.0} s {} {} {:+.0} um;",
                    (e.stamp_ns - drive.config.start_ns) as f64 * 1e-9,
                    e.kind.name(),
                    e.wheel.map_or("-", Wheel::name),
                    e.radius_change_m() * 1e6
                );
                if e.kind == TyreEventKind::RadiiNotObservable {
                    continue;
                }
                match &mut first {
                    None => first = Some((e.stamp_ns, vec![(e.kind, e.wheel)])),
                    Some((t, v)) if *t == e.stamp_ns => v.push((e.kind, e.wheel)),
                    // Later events: further drops of the same wheels are fine, anything else not.
                    Some(_) => {
                        wrong |= e.kind != TyreEventKind::RadiusDrop
                            || !e.wheel.is_some_and(|w| expected.contains(&w));
                    }
                }
            }
        }
        let outcome = first.map(|(t, events)| {
            let right = events.len() == expected.len()
                && events.iter().all(|(k, w)| {
                    *k == TyreEventKind::RadiusDrop && w.is_some_and(|w| expected.contains(&w))
                });
            ((t - drive.config.start_ns) as f64 * 1e-9 - END_S, right && !wrong)
        });
        (outcome, all)
    })
}

fn main() {
    let seeds: u64 = std::env::args().nth(1).map_or(5, |s| s.parse().expect("seeds"));
    let sizes_mm: Vec<f64> = std::env::args().nth(2).map_or_else(
        || vec![0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0],
        |s| s.split(',').map(|v| v.parse().expect("sizes in mm")).collect(),
    );
    let mut jobs = Vec::new();
    for &mm in &sizes_mm {
        for wheel in [RearWheel::Left, RearWheel::Both] {
            for seed in 1..=seeds {
                jobs.push((mm, wheel, seed));
            }
        }
    }
    let queue = Mutex::new(jobs.clone().into_iter());
    let results = Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism().map_or(2, usize::from);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let Some((mm, wheel, seed)) = queue.lock().expect("queue").next() else { break };
                    let outcome = one(seed, wheel, mm * 1e-3);
                    results.lock().expect("results").push(((mm, wheel, seed), outcome));
                }
            });
        }
    });
    let results = results.into_inner().expect("results");
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    let mut odd: Vec<String> = Vec::new();
    for ((mm, wheel, seed), o) in &results {
        for (i, kind) in KINDS.iter().enumerate() {
            if !o[i].0.is_some_and(|(_, ok)| ok) {
                odd.push(format!("{mm} mm {wheel:?} seed {seed} {}:{}", kind.name(), o[i].1));
            }
        }
    }
    odd.sort();
    println!("Drives missed or with wrong events:");
    for o in &odd {
        println!("  {o}");
    }
    println!();
    println!(
        "Slow puncture on a garage drive, {START_S:.0}-{END_S:.0} s, GNSS throughout, {seeds} seeds per row."
    );
    println!("Delay: first alert after the drop ended (s; negative = before it ended).\n");
    println!("| drop (mm) | wheels | filter | reported, right wheels | median delay (s) | worst delay (s) |");
    println!("|---:|---|---|---:|---:|---:|");
    for &mm in &sizes_mm {
        for wheel in [RearWheel::Left, RearWheel::Both] {
            for (i, kind) in KINDS.iter().enumerate() {
                let mut delays: Vec<f64> = Vec::new();
                let mut right = 0;
                for ((m, w, _), o) in &results {
                    if (*m - mm).abs() < 1e-12
                        && *w == wheel
                        && let Some((d, ok)) = o[i].0
                    {
                        delays.push(d);
                        right += usize::from(ok);
                    }
                }
                delays.sort_by(f64::total_cmp);
                let name = format!(
                    "{} {}",
                    kind.name(),
                    if wheel == RearWheel::Both { "both" } else { "one wheel" }
                );
                if let Some(d) = delays.get(delays.len() / 2) {
                    match curves.iter_mut().find(|(n, _)| *n == name) {
                        Some((_, pts)) => pts.push((mm, *d)),
                        None => curves.push((name, vec![(mm, *d)])),
                    }
                }
                let fmt = |v: Option<&f64>| v.map_or_else(|| "-".to_owned(), |d| format!("{d:+.0}"));
                println!(
                    "| {mm} | {} | {} | {}/{seeds}, {right} | {} | {} |",
                    if wheel == RearWheel::Both { "both" } else { "left" },
                    kind.name(),
                    delays.len(),
                    fmt(delays.get(delays.len() / 2)),
                    // A missed drive is worse than any delay.
                    if delays.len() < seeds as usize { "missed".to_owned() } else { fmt(delays.last()) },
                );
            }
        }
    }
    if let Some(path) = std::env::args().nth(3) {
        std::fs::write(&path, svg(&curves)).expect("write the plot");
        println!("\nplot: {path}");
    }
}

/// A small line plot of median delay (s after the drop ended) against drop size (mm), by hand.
fn svg(curves: &[(String, Vec<(f64, f64)>)]) -> String {
    let (w, h, left, right, top, bottom) = (720.0, 420.0, 70.0, 20.0, 40.0, 50.0);
    let pts = curves.iter().flat_map(|(_, p)| p.iter());
    let x_max = pts.clone().map(|p| p.0).fold(0.0, f64::max).max(0.1);
    let y_min = pts.clone().map(|p| p.1).fold(0.0, f64::min).min(-60.0);
    let y_max = pts.map(|p| p.1).fold(0.0, f64::max).max(180.0);
    let x = |v: f64| left + v / x_max * (w - left - right);
    let y = |v: f64| top + (y_max - v) / (y_max - y_min) * (h - top - bottom);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n"
    );
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"15\">Tyre alert: median delay after a 60 s slow puncture ends (garage, GNSS throughout)</text>",
        w / 2.0
    );
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">radius drop (mm)</text>",
        w / 2.0,
        h - 12.0
    );
    let _ = writeln!(
        s,
        "<text x=\"16\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {})\">delay after the drop ended (s)</text>",
        h / 2.0,
        h / 2.0
    );
    let mut tick = (y_min / 60.0).ceil() * 60.0;
    while tick <= y_max {
        let _ = writeln!(
            s,
            "<line x1=\"{left}\" x2=\"{}\" y1=\"{1}\" y2=\"{1}\" stroke=\"{2}\"/><text x=\"{3}\" y=\"{4}\" text-anchor=\"end\">{tick:.0}</text>",
            w - right,
            y(tick),
            if tick == 0.0 { "black" } else { "#ddd" },
            left - 6.0,
            y(tick) + 4.0
        );
        tick += 60.0;
    }
    let mut t = 0.0;
    while t <= x_max + 1e-9 {
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{t:.1}</text>",
            x(t),
            h - bottom + 16.0
        );
        t += 0.5;
    }
    for (i, (name, p)) in curves.iter().enumerate() {
        let color = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"][i % 4];
        let path: Vec<String> = p.iter().map(|(a, b)| format!("{:.1},{:.1}", x(*a), y(*b))).collect();
        let _ = writeln!(
            s,
            "<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"2\" points=\"{}\"/>",
            path.join(" ")
        );
        for (a, b) in p {
            let _ = writeln!(s, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{color}\"/>", x(*a), y(*b));
        }
        let ly = top + 16.0 + 16.0 * i as f64;
        let _ = writeln!(
            s,
            "<line x1=\"{0}\" x2=\"{1}\" y1=\"{ly}\" y2=\"{ly}\" stroke=\"{color}\" stroke-width=\"2\"/><text x=\"{2}\" y=\"{3}\">{name}</text>",
            w - 200.0,
            w - 180.0,
            w - 175.0,
            ly + 4.0
        );
    }
    s.push_str("</svg>\n");
    s
}
