//! One of the paper's scenarios followed through its outage (the paper's protocol): per filter,
//! the heading error, its sigma, the gyro bias and scale errors and (fused) the wheel-heading
//! offset `d` and the learnt noise densities, every `EVERY_S` seconds.
//!
//! `cargo run --release -p wsnav-sim --example fused_probe -- SCENARIO [SEED] [EVERY_S]`
//!
//! With `wide` for the scenario, the drive is `SimConfig::random_wide(SEED)` with the outage of
//! the `fusion` example (120 s of calibration, then its 300-1200 m drawn per seed; a drive too
//! short for it is stretched as `fusion` stretches it). At the end: the speed (m/s) and the
//! simulated micro-slip's heading density at that speed (rad/sqrt(m)), to set against `q_w`.
//! A fourth argument `DRAW` runs that noise draw of the drive (`fusion --draws`: the same route,
//! vehicle, sensors and outage, another noise seed; 0 is the drive's own). `QUIET=1` takes every
//! effect `fusion --without` can take out of the `wide` drive (see `quieten`); `TICKS=N` gives its
//! encoders N ticks a revolution (`--without quantisation` is 2000). `TRACK=1` adds the fused
//! filter's track error (%), radii-difference error (um), the bias `b/a`'s z (its error over its
//! sigma), wheel-heading restarts and gated offsets and the gyro-turn weight `w` (recomputed from the
//! learnt noises and the state, at the true speed). `TUNE="name=value,..."` sets tuning fields
//! for every filter, as in `fusion`. The
//! header names the drive's sensors (gyro noise, lever arm, GNSS error model); each line ends
//! with the true yaw rate (rad/s).
use wsnav_core::Tuning;
use wsnav_core::session::{FilterKind, Reference, Session, SessionOptions};
use wsnav_sim::study::{filter_config_for, outage_for, paper_protocol, tuning_with};
use wsnav_sim::{Scenario, SimConfig, simulate};

/// `QUIET=1`: every effect `fusion --without` can take out, out (micro-slip, bumps, crown, GNSS
/// jumps, nine tenths of the gyro noise, coarse encoders, the braking slip's difference).
fn quieten(c: &mut SimConfig) {
    c.surface.micro_slip = 1e-6;
    c.surface.bump_extra_left_m = 0.0;
    c.surface.bump_extra_right_m = 0.0;
    c.surface.bump_extra_sigma_m = 0.0;
    c.surface.crown_radius_offset_m = [0.0, 0.0];
    c.gnss_jumps.clear();
    c.gyro.noise_radps *= 0.1;
    c.ticks_per_rev = 2000;
    c.surface.brake_slip_differential = 0.0;
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let name = a.first().map_or("commercial", String::as_str);
    let seed: u64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let every_s: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let draw: u64 = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let (drive, (start, end)) = if name == "wide" {
        let mut sim = SimConfig::random_wide(seed);
        let quiet = std::env::var("QUIET").is_ok();
        if quiet {
            quieten(&mut sim);
        }
        let ticks: Option<u32> = std::env::var("TICKS").ok().map(|t| t.parse().expect("TICKS=N"));
        if let Some(t) = ticks {
            sim.ticks_per_rev = t;
        }
        let noise = wsnav_sim::study::noise_seed(seed, draw);
        sim.seed = noise;
        let length_m = wsnav_sim::study::wide_outage_length_m(seed);
        // As the fusion example: a drive too short for the outage is stretched (its route
        // regenerated at 1.6 times the duration, up to four times).
        let mut found = None;
        for _ in 0..4 {
            let drive = simulate(sim.clone()).expect("valid drive");
            let start_ns = drive.config.start_ns + 120_000_000_000;
            let d0 = drive.truth_at(start_ns).expect("the drive reaches 120 s").distance_m;
            let end = drive.truth.iter().find(|t| t.stamp_ns > start_ns && t.distance_m - d0 >= length_m);
            if let Some(end) = end.map(|t| t.stamp_ns) {
                let end_s = (end - drive.config.start_ns) as f64 * 1e-9;
                if end_s + 5.0 <= drive.config.duration_s {
                    found = Some((drive, (120.0, end_s)));
                    break;
                }
            }
            let duration = sim.duration_s * 1.6;
            sim.seed = seed;
            sim.stretch(duration);
            sim.seed = noise;
            if quiet {
                quieten(&mut sim);
            }
            if let Some(t) = ticks {
                sim.ticks_per_rev = t;
            }
        }
        found.expect("the drive covers the outage after stretching")
    } else {
        let scenario = Scenario::from_name(name).expect("SCENARIO");
        let (sim, outage) = paper_protocol(scenario, seed);
        (simulate(sim).expect("valid scenario"), outage)
    };
    let scenario = drive.config.scenario;
    let config = filter_config_for(&drive.config, tuning());
    let outage = outage_for(&drive, start, end).expect("outage");
    let kinds = [FilterKind::Fused, FilterKind::Gyro, FilterKind::Wheelspeed];
    let options = SessionOptions {
        outage: Some(outage),
        output_period_ns: 100_000_000,
        reference: Reference::Truth,
        warm_start: None,
    };
    let mut sessions: Vec<Session> =
        kinds.iter().map(|&k| Session::new(k, config, options).expect("a session")).collect();
    let scale = drive.config.gyro.scale;
    println!(
        "{} seed {seed}: outage {start}..{end} s, gyro scale {scale}, gyro {} Hz ({:.4} rad/s per sample), \
         wheels {} Hz, antenna {:?} m, GNSS {} Hz (white {:.3} m, Gauss-Markov {:.3} m over {:.0} s, velocity \
         {:.3} m/s)",
        scenario.name(),
        drive.config.gyro_rate_hz,
        drive.config.gyro.noise_radps,
        drive.config.wheel_rate_hz,
        drive.config.vehicle.antenna_m,
        drive.config.gnss_rate_hz,
        drive.config.gnss.white_m,
        drive.config.gnss.markov_m,
        drive.config.gnss.markov_tau_s,
        drive.config.gnss.velocity_mps
    );
    println!(
        "{:>6} {:>4} | fused: {:>7} {:>6} {:>7} {:>7} {:>7} {:>8} {:>8} walk | gyro: {:>7} {:>6} {:>7} {:>7} \
         | wheelspeed: head mr sig mr - - | v m/s q_slip r rad/s",
        "t s",
        "gnss",
        "head mr",
        "sig mr",
        "bias ur",
        "scale pp",
        "d mrad",
        "q_w",
        "q_g",
        "head mr",
        "sig mr",
        "bias ur",
        "scale pp"
    );
    let mut next = 0.0;
    for m in &drive.measurements {
        for s in &mut sessions {
            s.push(m);
        }
        let t = (m.stamp_ns - drive.config.start_ns) as f64 * 1e-9;
        if t < next {
            continue;
        }
        let Some(truth) = drive.truth_at(m.stamp_ns) else { continue };
        let mut cells = Vec::new();
        let mut gnss = false;
        for (k, s) in kinds.iter().zip(&sessions) {
            let Some(e) = s.filter().estimate() else { continue };
            gnss = e.gnss_used;
            let head = (e.yaw_rad - truth.yaw_rad + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            let bias = e.gyro_bias_radps.map_or(f64::NAN, |b| b - truth.gyro_bias_radps);
            let sc = e.gyro_scale.map_or(f64::NAN, |a| a / scale - 1.0);
            cells.push(format!(
                "{:>7.2} {:>6.2} {:>7.1} {:>8.0}",
                head * 1e3,
                e.sigma_yaw_rad * 1e3,
                bias * 1e6,
                sc * 1e6
            ));
            if *k == FilterKind::Fused {
                let d =
                    s.filter().with_state(|x, _| x.last().copied().unwrap_or(f64::NAN)).unwrap_or(f64::NAN);
                let st = s.filter().stats();
                let qg = s.filter().gyro_noise().map_or(f64::NAN, |g| g.angle_random_walk_rad(1.0));
                if std::env::var("TRACK").is_ok() {
                    let tw = s.filter().with_state(|x, _| x[5]).unwrap_or(f64::NAN);
                    let rd = s.filter().with_state(|x, _| x[3] - x[4]).unwrap_or(f64::NAN);
                    // The bias `b/a` against the truth's over its own sigma.
                    let zb = s
                        .filter()
                        .with_state(|x, p| (x[7] - truth.gyro_bias_radps / scale) / p[7 * x.len() + 7].sqrt())
                        .unwrap_or(f64::NAN);
                    let v = drive.config.vehicle;
                    // The gyro-turn weight `w` of the next window's partials of `1/a` and the
                    // track (`filter/health.rs`), recomputed here from what the filter shows: the
                    // gyro's `sigma_N^2` over a window, the wheels' walk over its metres at the
                    // true speed and their quantisation `(1 + K) sigma_q^2`.
                    let t = &config.tuning;
                    let win = t.yaw_window_s;
                    let w = s
                        .filter()
                        .with_state(|x, p| {
                            let n = x.len();
                            let level = (x[3] * x[3] + x[4] * x[4]) * t.wheel_tick_rad * t.wheel_tick_rad
                                / 12.0
                                / (x[5] * x[5]);
                            let p_dd = p[(n - 1) * n + n - 1];
                            let walk =
                                st.wheel_heading_noise_rad_per_sqrt_m.powi(2) * truth.speed_mps.abs() * win;
                            let wheels = walk + (1.0 + p_dd / (p_dd + level)) * level;
                            wheels / (qg * qg * t.fused_gyro_noise_factor * win + wheels)
                        })
                        .unwrap_or(f64::NAN);
                    cells.push(format!(
                        "tw% {:>6.2} dR_um {:>6.1} zb {:>5.2} rs {:>3} g {:>3} w {:>5.3}",
                        (tw / v.track_m - 1.0) * 100.0,
                        (rd - (v.radius_right_m - v.radius_left_m)) * 1e6,
                        zb,
                        st.wheel_heading_restarts,
                        st.wheel_heading_gated,
                        w
                    ));
                }
                cells.push(format!(
                    "{:>7.2} {:>8.2e} {:>8.2e} {:>6.3}",
                    d * 1e3,
                    st.wheel_heading_noise_rad_per_sqrt_m,
                    qg,
                    st.gyro_bias_walk_factor
                ));
            }
        }
        next = t + every_s;
        if cells.len() < 3 {
            continue;
        }
        // The simulated micro-slip's heading walk per metre at this speed (adaptive.rs:
        // `4 tau (k v / track)^2` per second, over `v` metres), as a density.
        let sf = drive.config.surface;
        let track = drive.config.vehicle.track_m;
        let q_true = 4.0 * sf.micro_slip_tau_s * sf.micro_slip * sf.micro_slip * truth.speed_mps.abs()
            / (track * track);
        println!(
            "{t:>6.1} {:>4} | {} | {} {:>5.1} {:>8.2e} r {:>7.4}",
            gnss,
            cells[..2].join(" "),
            cells[2..].join(" "),
            truth.speed_mps,
            q_true.sqrt(),
            truth.yaw_rate_radps
        );
    }
}

/// Tuning overrides from `TUNE="name=value,..."` (experiments), as in `fusion`.
fn tuning() -> Tuning {
    tuning_with(Tuning::default(), &std::env::var("TUNE").unwrap_or_default()).expect("TUNE")
}
