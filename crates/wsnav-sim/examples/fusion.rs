//! The fused filter against the paper's two and against single-sensor oracles, over randomised
//! drives with the widened sensor ranges of [`SimConfig::random_wide`]: GNSS is cut after
//! 120 s of calibration for 300-1200 m of driving (drawn per drive) and the filters are scored
//! against the truth at the end of the outage. Printed: for each filter (and for the
//! configurations a user gets wrong: the track from a spec sheet, rounded to 5 cm, and an
//! effective track 4-8 % under the configured one, as tyre scrub makes it) the median, p90 and
//! max of the % position error; the better of the paper's two chosen per drive after the fact;
//! and dead reckoning from the true state at the outage start on each sensor alone.
//!
//! `cargo run --release -p wsnav-sim --example fusion -- FIRST_SEED COUNT [-v] [--without EFFECTS]`
//!
//! With `-v`, one line per drive. `--without slip,bumps,crown,jumps,gyro-noise,quantisation,braking,gnss-markov`
//! takes those effects out of every drive (micro-slip, bumps, road crown, GNSS multipath jumps,
//! nine tenths of the gyro noise, coarse encoders: 2000 ticks, the braking slip's difference
//! between the two wheels, the GNSS fixes' correlated Gauss-Markov error: the white part and the
//! reported sigma stay), to see what limits each filter. Probes of the truth model beside those:
//! `lever-arm` (the antenna over the rear axle, in the filters' configuration too), `bias-walk`
//! (the gyro bias constant), `scale` (the gyro scale 1), `gnss-velocity` (a tenth of the GNSS
//! velocity noise, the reported sigma kept).
//! `TUNE="name=value,..."` sets tuning fields for every filter (experiments).
//! `BIAS=1` prints each drive's learnt gyro-bias walk factor of the fused filter (stderr); `TRACKS=1`
//! the learnt track at the cut against the true one; `TAIL=1` each filter's end-of-outage error
//! taken apart (see `tail`; it runs the true track only). `--seeds A,B,...` runs those seeds
//! instead of `FIRST_SEED COUNT` (which are then ignored but for the header). `--draws K` runs
//! each drive on K noise realisations (the same route, vehicle, sensors and outage; only the
//! simulator's noise seed changes, see `noise_seed`; the true track only) and reports, per drive,
//! each filter's RMS and mean error over the draws and the fused filter against the better paper
//! filter in expectation (`-v`: one line per drive, then one per draw; `TAIL`, `BIAS` and `TRACKS`
//! lines then name each draw by its noise seed, the drive's own for draw 0).
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use wsnav_core::Tuning;
use wsnav_core::rng::Rng;
use wsnav_core::session::FilterKind;
use wsnav_sim::study::{
    DeadReckoned, Oracle, dead_reckoning, filter_config_for, noise_seed, outage_for, run_study, tuning_with,
    wide_outage_length_m,
};
use wsnav_sim::{Drive, SimConfig, simulate};

/// Calibration before the outage (s).
const CALIBRATION_S: f64 = 120.0;
/// GNSS back before the drive ends (s).
const REACQUIRED_S: f64 = 5.0;

/// The rows of the table, in order.
const ROWS: [&str; 11] = [
    "wheelspeed",
    "gyro",
    "fused",
    "better of wheelspeed and gyro (per drive)",
    "dead reckoning, true wheels",
    "dead reckoning, true gyro",
    "better of the two dead reckonings",
    "wheelspeed, spec-sheet track (5 cm)",
    "fused, spec-sheet track (5 cm)",
    "wheelspeed, track 4-8 % off",
    "fused, track 4-8 % off",
];

/// One drive's set-up and its % errors, one per [`ROWS`] entry (NaN where a run failed).
struct Row {
    seed: u64,
    /// The noise draw ([`noise_seed`]); 0 without `--draws`.
    draw: u64,
    family: &'static str,
    gyro_noise_at_100_hz: f64,
    micro_slip: f64,
    ticks: u32,
    wheel_hz: f64,
    path_m: f64,
    pct: [f64; ROWS.len()],
    /// Heading error at the end of the outage (rad), per row.
    heading: [f64; ROWS.len()],
    failure: Option<String>,
}

/// The outage's end: the first truth sample `length_m` past the start, if the drive gets there
/// with [`REACQUIRED_S`] to spare.
fn outage_end_s(drive: &Drive, length_m: f64) -> Option<f64> {
    let start_ns = drive.config.start_ns + (CALIBRATION_S * 1e9) as i64;
    let d0 = drive.truth_at(start_ns)?.distance_m;
    let end = drive.truth.iter().find(|t| t.stamp_ns > start_ns && t.distance_m - d0 >= length_m)?;
    let end_s = (end.stamp_ns - drive.config.start_ns) as f64 * 1e-9;
    (end_s + REACQUIRED_S <= drive.config.duration_s).then_some(end_s)
}

/// The three filters' % errors on `drive` with the track configured as `track_m`.
fn filters(drive: &Drive, end_s: f64, track_m: f64, kinds: &[FilterKind]) -> Result<Vec<(f64, f64)>, String> {
    let mut config = filter_config_for(&drive.config, tuning());
    config.vehicle.track_m = track_m;
    let outage = outage_for(drive, CALIBRATION_S, end_s).map_err(|e| e.to_string())?;
    let results = run_study(drive, kinds, &config, Some(outage), 1_000_000_000).map_err(|e| e.to_string())?;
    if std::env::var("BIAS").is_ok() {
        for r in results.iter().filter(|r| r.kind == FilterKind::Fused) {
            eprintln!(
                "bias seed {} track {track_m} factor {:.4}",
                drive.config.seed, r.stats.gyro_bias_walk_factor
            );
        }
    }
    if std::env::var("TAIL").is_ok() && (track_m - drive.config.vehicle.track_m).abs() < 1e-12 {
        for r in &results {
            tail(drive, r);
        }
    }
    if std::env::var("TRACKS").is_ok() {
        for r in &results {
            if let Some((t, sigma)) = r.pre_outage_estimate.and_then(|e| e.track_and_sigma_m) {
                let truth = drive.config.vehicle.track_m;
                eprintln!(
                    "track {} seed {} err% {:.3} sigma% {:.3} z {:.2}",
                    r.kind.name(),
                    drive.config.seed,
                    100.0 * (t - truth) / truth,
                    100.0 * sigma / truth,
                    (t - truth) / sigma
                );
            }
        }
    }
    results
        .iter()
        .map(|r| {
            r.metrics
                .map(|m| (m.position_error_pct, m.heading_error_rad))
                .ok_or_else(|| format!("{}: no outage table", r.kind.name()))
        })
        .collect()
}

/// `TAIL=1`: one drive's end-of-outage error taken apart, per filter (stderr, one line each;
/// the run with the true track only). All parts are % of the outage's path, projected on the
/// direction of the final error, so that `cut + along + cross = end`:
/// - `cut`: the position error at the cut; `along` / `cross`: the growth in the outage, step by
///   step (truth samples), along the true path (speed scale, radii) and across it (heading);
///   `cross` splits into `hcut` (the heading error at the cut held over the path) and `hgrow`
///   (the heading error grown since);
/// - `p_bias`, `p_scale`, `p_radii`, `p_track`: the cross-track error that each calibration
///   error at the cut alone would make over this outage (the gyro's effective bias `b/a_est a -
///   b_est/a_est`, the true bias walk included; its scale; the rear radii; the track), against the
///   true yaw rate, speed and radii of every truth sample;
/// - `s_arw`, `s_walk`, `s_wheel`: the 1-sigma cross-track error of the sensors' noise alone over
///   this outage (the simulated gyro's white noise and bias walk; the wheels at the filter's learnt
///   heading density), and `own_sigma`: the filter's own 2-D position sigma at the end;
/// - the calibration errors at the cut with their z (error / the filter's sigma; the radii
///   difference's from the two radii's variances alone, without their covariance, which the
///   estimates do not carry), the learnt wheel-heading density and gyro-bias walk factor (with
///   the simulated one's), and the fused filter's wheel-heading restarts and offset updates used
///   and gated. The radii are scored against the truth's momentary radii (road crown included,
///   bumps not).
fn tail(drive: &Drive, r: &wsnav_sim::study::StudyResult) {
    let errs = &r.errors;
    let (Some(first), Some(last)) = (errs.first(), errs.last()) else { return };
    let names = r.kind.state_names();
    let Some(cut) = r.estimates.iter().rposition(|e| e.stamp_ns <= first.stamp_ns) else { return };
    // Each state and its variance; a state the filter does not have reads as the truth.
    let a = drive.config.gyro.scale;
    let tw_true = drive.config.vehicle.track_m;
    let Some(t0) = drive.truth_at(first.stamp_ns) else { return };
    let state = |n: &str, truth: f64| {
        names
            .iter()
            .position(|m| *m == n)
            .map_or((truth, 0.0), |i| (r.states[cut].state()[i], r.states[cut].variances()[i]))
    };
    let (rr, var_rr) = state("radius_right_m", t0.radius_right_m);
    let (rl, var_rl) = state("radius_left_m", t0.radius_left_m);
    let (tw, var_tw) = state("track_m", tw_true);
    let (ia, var_ia) = state("inv_gyro_scale", 1.0 / a);
    let (ba, var_ba) = state("gyro_bias_over_scale_radps", t0.gyro_bias_radps / a);
    let (_, var_yaw) = state("yaw_rad", 0.0);
    let e_end = last.offset_m;
    let n_end = e_end[0].hypot(e_end[1]).max(1e-12);
    let u = [e_end[0] / n_end, e_end[1] / n_end];
    let dot = |p: [f64; 2]| p[0] * u[0] + p[1] * u[1];
    let psi_cut = first.heading_rad;
    let (mut along, mut cross, mut h_cut, mut h_grow, mut path) = (0.0, 0.0, 0.0, 0.0, 0.0);
    // Heading errors (rad) each calibration error alone has run up, and their cross-track (m).
    let (mut g_bias, mut g_scale, mut w_radii, mut w_track) = (0.0, 0.0, 0.0, 0.0);
    let (mut p_bias, mut p_scale, mut p_radii, mut p_track) = (0.0, 0.0, 0.0, 0.0);
    let truths: Vec<_> = errs.iter().filter_map(|e| drive.truth_at(e.stamp_ns)).collect();
    if truths.len() != errs.len() {
        return;
    }
    for (w, t) in errs.windows(2).zip(truths.windows(2)) {
        let dp = [t[1].east_m - t[0].east_m, t[1].north_m - t[0].north_m];
        let ds = dp[0].hypot(dp[1]);
        let th = if ds > 1e-9 { [dp[0] / ds, dp[1] / ds] } else { [t[0].yaw_rad.cos(), t[0].yaw_rad.sin()] };
        let nh = [-th[1], th[0]];
        let de = [w[1].offset_m[0] - w[0].offset_m[0], w[1].offset_m[1] - w[0].offset_m[1]];
        let across = ds * dot(nh);
        along += (de[0] * th[0] + de[1] * th[1]) * dot(th);
        cross += (de[0] * nh[0] + de[1] * nh[1]) * dot(nh);
        h_cut += psi_cut * across;
        h_grow += (w[0].heading_rad - psi_cut) * across;
        p_bias += g_bias * across;
        p_scale += g_scale * across;
        p_radii += w_radii * across;
        p_track += w_track * across;
        path += ds;
        let dt = (w[1].stamp_ns - w[0].stamp_ns) as f64 * 1e-9;
        let yr = t[0].yaw_rate_radps;
        // The corrected gyro `r_meas / a_est - b_est / a_est` against the truth, `r_meas = a r + b`.
        g_bias += (t[0].gyro_bias_radps * ia - ba) * dt;
        g_scale += (a * ia - 1.0) * yr * dt;
        // The wheels' `(R_r W_r - R_l W_l) / tw` at the cut's radii and track.
        let (vr, vl) = (t[0].speed_mps + yr * tw_true / 2.0, t[0].speed_mps - yr * tw_true / 2.0);
        let (wr, wl) = (vr / t[0].radius_right_m, vl / t[0].radius_left_m);
        w_track += ((t[0].radius_right_m * wr - t[0].radius_left_m * wl) / tw - yr) * dt;
        w_radii += ((rr - t[0].radius_right_m) * wr - (rl - t[0].radius_left_m) * wl) / tw * dt;
    }
    // The noises' cross-track variance: a unit heading step at `t` moves the end by the path
    // still to go, J(t); a unit bias step by K(t), the integral of J from t to the end.
    let s_end = truths.last().map_or(0.0, |t| t.distance_m);
    let arw2 = drive.config.gyro.noise_radps.powi(2) / drive.config.gyro_rate_hz;
    let walk2 = drive.config.gyro.bias_walk_radps_per_sqrt_s.powi(2);
    let wheel2 = r.stats.wheel_heading_noise_rad_per_sqrt_m.powi(2);
    let (mut var_arw, mut var_walk, mut var_wheel, mut k) = (0.0, 0.0, 0.0, 0.0);
    for t in truths.windows(2).rev() {
        let dt = (t[1].stamp_ns - t[0].stamp_ns) as f64 * 1e-9;
        let j = s_end - t[0].distance_m;
        k += j * dt;
        if t[0].speed_mps.abs() > 0.05 {
            var_arw += arw2 * j * j * dt;
            var_walk += walk2 * k * k * dt;
        }
        if wheel2.is_finite() {
            var_wheel += wheel2 * j * j * (t[1].distance_m - t[0].distance_m);
        }
    }
    let own = r.estimates.iter().rev().find(|e| e.stamp_ns <= last.stamp_ns);
    let own_sigma = own.map_or(f64::NAN, |e| e.sigma_east_north_m[0].hypot(e.sigma_east_north_m[1]));
    let pct = |m: f64| 100.0 * m / path.max(1e-9);
    let z = |err: f64, var: f64| if var > 0.0 { err / var.sqrt() } else { f64::NAN };
    let d_r = (rr - rl) - (t0.radius_right_m - t0.radius_left_m);
    eprintln!(
        "tail {} seed {} end% {:.3} cut% {:.3} along% {:.3} cross% {:.3} hcut% {:.3} hgrow% {:.3} \
         p_bias% {:.3} p_scale% {:.3} p_radii% {:.3} p_track% {:.3} s_arw% {:.3} s_walk% {:.3} \
         s_wheel% {:.3} own_sigma% {:.3} head_cut_mrad {:.2} head_end_mrad {:.2} sig_yaw_cut_mrad {:.2} \
         bias_urad {:.1} z_bias {:.2} scale_ppm {:.0} z_inv_scale {:.2} d_radii_mm {:.4} z_d_radii {:.2} \
         track_pct {:.3} z_track {:.2} q_w {:.2e} walk {:.3} true_walk {:.3} restarts {} wh_used {} wh_gated {} \
         gyro_faults {}",
        r.kind.name(),
        drive.config.seed,
        pct(n_end),
        pct(dot(first.offset_m)),
        pct(along),
        pct(cross),
        pct(h_cut),
        pct(h_grow),
        pct(p_bias),
        pct(p_scale),
        pct(p_radii),
        pct(p_track),
        pct(var_arw.sqrt()),
        pct(var_walk.sqrt()),
        pct(var_wheel.sqrt()),
        pct(own_sigma),
        1e3 * psi_cut,
        1e3 * last.heading_rad,
        1e3 * var_yaw.sqrt(),
        1e6 * (t0.gyro_bias_radps * ia - ba),
        z(ba - t0.gyro_bias_radps / a, var_ba),
        1e6 * (a * ia - 1.0),
        z(ia - 1.0 / a, var_ia),
        1e3 * d_r,
        z(d_r, var_rr + var_rl),
        100.0 * (tw - tw_true) / tw_true,
        z(tw - tw_true, var_tw),
        r.stats.wheel_heading_noise_rad_per_sqrt_m,
        r.stats.gyro_bias_walk_factor,
        (drive.config.gyro.bias_walk_radps_per_sqrt_s / 5e-5).powi(2),
        r.stats.wheel_heading_restarts,
        r.stats.wheel_heading_used,
        r.stats.wheel_heading_gated,
        r.stats.gyro_faults,
    );
}

fn run(seed: u64, draw: u64, without: Without, true_track_only: bool) -> Row {
    let mut config = SimConfig::random_wide(seed);
    without.apply(&mut config);
    let noise = noise_seed(seed, draw);
    config.seed = noise;
    let family = config.route.as_ref().map_or("paper", |r| r.family.name());
    let length_m = wide_outage_length_m(seed);
    let mut row = Row {
        seed,
        draw,
        family,
        gyro_noise_at_100_hz: config.gyro.noise_radps * (100.0 / config.gyro_rate_hz).sqrt(),
        micro_slip: config.surface.micro_slip,
        ticks: config.ticks_per_rev,
        wheel_hz: config.wheel_rate_hz,
        path_m: 0.0,
        pct: [f64::NAN; ROWS.len()],
        heading: [f64::NAN; ROWS.len()],
        failure: None,
    };
    // Long enough for the outage: stretch the drive (its route regenerated) until it is.
    let mut drive = None;
    for _ in 0..4 {
        let d = match simulate(config.clone()) {
            Ok(d) => d,
            Err(e) => {
                row.failure = Some(e.to_string());
                return row;
            }
        };
        if let Some(end_s) = outage_end_s(&d, length_m) {
            drive = Some((d, end_s));
            break;
        }
        let duration = config.duration_s * 1.6;
        config.seed = seed;
        config.stretch(duration);
        config.seed = noise;
        without.apply(&mut config);
    }
    let Some((drive, end_s)) = drive else {
        row.failure = Some(format!("the drive never covers {length_m:.0} m after {CALIBRATION_S} s"));
        return row;
    };
    let track = drive.config.vehicle.track_m;
    let spec_sheet = (track / 0.05).round() * 0.05;
    let scrub = 1.0 + Rng::new(seed ^ 0x5c2b).uniform_in(0.04, 0.08);
    let start_ns = drive.config.start_ns + (CALIBRATION_S * 1e9) as i64;
    let end_ns = drive.config.start_ns + (end_s * 1e9) as i64;
    let oracle = |source| dead_reckoning(&drive, start_ns, end_ns, source);
    let (wheels, gyro) = (oracle(Oracle::Wheels), oracle(Oracle::Gyro));
    row.path_m = wheels.map_or(f64::NAN, |d| d.path_m);
    let pct = |d: Option<DeadReckoned>| d.map_or(f64::NAN, |d| d.position_error_pct());
    row.pct[4] = pct(wheels);
    row.pct[5] = pct(gyro);
    row.pct[6] = row.pct[4].min(row.pct[5]);
    let heading = |d: Option<DeadReckoned>| d.map_or(f64::NAN, |d| d.heading_error_rad);
    row.heading[4] = heading(wheels);
    row.heading[5] = heading(gyro);
    row.heading[6] = row.heading[4].min(row.heading[5]);
    let both = [FilterKind::Wheelspeed, FilterKind::Gyro, FilterKind::Fused];
    let pair = [FilterKind::Wheelspeed, FilterKind::Fused];
    let runs = [
        (track, &both[..], [0, 1, 2]),
        (spec_sheet, &pair[..], [7, 8, 8]),
        (track * scrub, &pair[..], [9, 10, 10]),
    ];
    let runs = if true_track_only || std::env::var("TAIL").is_ok() { &runs[..1] } else { &runs[..] };
    for &(track_m, kinds, slots) in runs {
        match filters(&drive, end_s, track_m, kinds) {
            Ok(pcts) => {
                for (slot, (p, h)) in slots.iter().zip(pcts) {
                    row.pct[*slot] = p;
                    row.heading[*slot] = h.abs();
                }
            }
            Err(e) => row.failure = Some(e),
        }
    }
    row.pct[3] = row.pct[0].min(row.pct[1]);
    row.heading[3] = row.heading[0].min(row.heading[1]);
    row
}

fn percentile(values: &mut [f64], p: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let rank = p * (values.len() - 1) as f64;
    let (lo, hi) = (rank.floor() as usize, rank.ceil() as usize);
    values[lo] + (rank - lo as f64) * (values[hi] - values[lo])
}

/// The effects `--without` takes out of every drive.
#[derive(Clone, Copy, Debug, Default)]
#[allow(clippy::struct_excessive_bools)] // one flag per effect
struct Without {
    slip: bool,
    bumps: bool,
    crown: bool,
    jumps: bool,
    gyro_noise: bool,
    quantisation: bool,
    braking: bool,
    gnss_markov: bool,
    lever_arm: bool,
    bias_walk: bool,
    scale: bool,
    gnss_velocity: bool,
}

impl Without {
    fn parse(list: &str) -> Self {
        let mut w = Self::default();
        for effect in list.split(',').filter(|e| !e.is_empty()) {
            match effect {
                "slip" => w.slip = true,
                "bumps" => w.bumps = true,
                "crown" => w.crown = true,
                "jumps" => w.jumps = true,
                "gyro-noise" => w.gyro_noise = true,
                "quantisation" => w.quantisation = true,
                "braking" => w.braking = true,
                "gnss-markov" => w.gnss_markov = true,
                "lever-arm" => w.lever_arm = true,
                "bias-walk" => w.bias_walk = true,
                "scale" => w.scale = true,
                "gnss-velocity" => w.gnss_velocity = true,
                other => panic!("--without: unknown effect {other:?}"),
            }
        }
        w
    }

    fn apply(self, c: &mut SimConfig) {
        if self.slip {
            c.surface.micro_slip = 1e-6;
        }
        if self.bumps {
            c.surface.bump_extra_left_m = 0.0;
            c.surface.bump_extra_right_m = 0.0;
            c.surface.bump_extra_sigma_m = 0.0;
        }
        if self.crown {
            c.surface.crown_radius_offset_m = [0.0, 0.0];
        }
        if self.jumps {
            c.gnss_jumps.clear();
        }
        if self.gyro_noise {
            c.gyro.noise_radps *= 0.1;
        }
        if self.quantisation {
            c.ticks_per_rev = 2000;
        }
        if self.braking {
            c.surface.brake_slip_differential = 0.0;
        }
        if self.gnss_markov {
            c.gnss.markov_m = 0.0;
        }
        if self.lever_arm {
            c.vehicle.antenna_m = [0.0, 0.0];
        }
        if self.bias_walk {
            c.gyro.bias_walk_radps_per_sqrt_s = 0.0;
        }
        if self.scale {
            c.gyro.scale = 1.0;
        }
        if self.gnss_velocity {
            c.gnss.velocity_mps *= 0.1;
        }
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let first: u64 = args.next().map_or(1, |s| s.parse().expect("FIRST_SEED"));
    let count: u64 = args.next().map_or(100, |s| s.parse().expect("COUNT"));
    let (mut verbose, mut without) = (false, Without::default());
    let mut seeds: Option<Vec<u64>> = None;
    let mut draws: Option<u64> = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "-v" => verbose = true,
            "--seeds" => {
                seeds = Some(
                    args.next()
                        .expect("--seeds A,B,..")
                        .split(',')
                        .map(|s| s.parse().expect("a seed"))
                        .collect(),
                );
            }
            "--draws" => {
                draws = Some(args.next().and_then(|k| k.parse::<u64>().ok()).expect("--draws K").max(1));
            }
            "--without" => without = Without::parse(&args.next().expect("--without EFFECTS")),
            other => panic!("unknown argument {other:?}"),
        }
    }
    let start = std::time::Instant::now();
    let k = draws.unwrap_or(1);
    let next = AtomicU64::new(0);
    let rows = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..std::thread::available_parallelism().map_or(2, std::num::NonZero::get) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let (n, draw) = (i / k, i % k);
                    let seed = match &seeds {
                        Some(list) => match list.get(n as usize) {
                            Some(&s) => s,
                            None => break,
                        },
                        None if n >= count => break,
                        None => first + n,
                    };
                    let row = run(seed, draw, without, draws.is_some());
                    rows.lock().expect("no panics while holding it").push(row);
                }
            });
        }
    });
    let mut rows = rows.into_inner().expect("threads done");
    rows.sort_by_key(|r| (r.seed, r.draw));
    if let Some(k) = draws {
        expectation(&rows, k, first, count, start.elapsed().as_secs_f64(), verbose);
        return;
    }
    let scored: Vec<&Row> = rows.iter().filter(|r| r.failure.is_none()).collect();
    println!(
        "{count} random drives (SimConfig::random_wide) from seed {first}: GNSS cut after {CALIBRATION_S:.0} s for 300-1200 m, \
         back for the last {REACQUIRED_S:.0} s, scored against the truth at the end of the outage; {} scored, {:.0} s",
        scored.len(),
        start.elapsed().as_secs_f64()
    );
    println!();
    println!(
        "| at the end of the outage | % of distance: median | p90 | max | heading (mrad): median | p90 | max |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (i, name) in ROWS.iter().enumerate() {
        let stats = |f: &dyn Fn(&Row) -> f64| {
            let mut v: Vec<f64> = scored.iter().map(|r| f(r)).filter(|p| p.is_finite()).collect();
            let max = v.iter().copied().fold(f64::NAN, f64::max);
            (percentile(&mut v, 0.5), percentile(&mut v, 0.9), max)
        };
        let (p50, p90, max) = stats(&|r| r.pct[i]);
        let (h50, h90, hmax) = stats(&|r| 1e3 * r.heading[i]);
        println!("| {name} | {p50:.2} | {p90:.2} | {max:.2} | {h50:.1} | {h90:.1} | {hmax:.1} |");
    }
    let ratios: Vec<f64> = scored.iter().map(|r| r.pct[2] / r.pct[3].max(1e-9)).collect();
    let within = ratios.iter().filter(|q| **q <= 1.1).count();
    let worst = scored.iter().zip(&ratios).max_by(|a, b| a.1.total_cmp(b.1));
    println!();
    println!(
        "fused within 1.1x of the better of the paper's two on {within} of {} drives{}",
        ratios.len(),
        worst.map_or(String::new(), |(r, q)| format!("; worst {q:.2}x (seed {})", r.seed))
    );
    for r in rows.iter().filter(|r| r.failure.is_some()) {
        println!("seed {} failed: {}", r.seed, r.failure.as_deref().unwrap_or(""));
    }
    if verbose {
        println!();
        print!(
            "{:>6} {:13} {:>7} {:>7} {:>5} {:>5} {:>6}",
            "seed", "family", "gyro", "slip", "ticks", "Hz", "path"
        );
        for i in 0..ROWS.len() {
            print!(" {:>6}", format!("r{i}"));
        }
        println!();
        for r in &scored {
            print!(
                "{:>6} {:13} {:>7.4} {:>7.5} {:>5} {:>5.0} {:>6.0}",
                r.seed, r.family, r.gyro_noise_at_100_hz, r.micro_slip, r.ticks, r.wheel_hz, r.path_m
            );
            for p in r.pct {
                print!(" {p:>6.2}");
            }
            print!("  heading mrad:");
            for h in r.heading.iter().take(7) {
                print!(" {:>5.1}", 1e3 * h);
            }
            println!();
        }
    }
}

/// `--draws K`: each drive run on `K` noise draws ([`noise_seed`]), true track only; per drive
/// each filter's RMS and mean end-of-outage error % over the draws, and the fused filter's RMS
/// against the better paper filter's (the one of the two with the smaller RMS on that drive).
fn expectation(rows: &[Row], k: u64, first: u64, count: u64, elapsed_s: f64, verbose: bool) {
    // Per drive: [wheelspeed, gyro, fused] RMS and mean, and the single draws' within-1.1x count
    // against the better of the two on that draw (what one `fusion` run scores).
    struct Drive {
        seed: u64,
        family: &'static str,
        gyro: f64,
        ticks: u32,
        rms: [f64; 3],
        mean: [f64; 3],
        draws: usize,
        within_single: usize,
        within_fixed: usize,
    }
    let mut drives: Vec<Drive> = Vec::new();
    let (mut failed, mut moved) = (0, 0);
    for group in rows.chunk_by(|a, b| a.seed == b.seed) {
        let ok: Vec<&Row> = group
            .iter()
            .filter(|r| r.failure.is_none() && r.pct[..3].iter().all(|p| p.is_finite()))
            .collect();
        failed += group.len() - ok.len();
        // The truth (route, speed profile, outage) must not move with the noise seed.
        moved += usize::from(ok.iter().any(|r| r.path_m.to_bits() != ok[0].path_m.to_bits()));
        if ok.is_empty() {
            continue;
        }
        let n = ok.len() as f64;
        let rms = core::array::from_fn(|i| (ok.iter().map(|r| r.pct[i] * r.pct[i]).sum::<f64>() / n).sqrt());
        let mean = core::array::from_fn(|i| ok.iter().map(|r| r.pct[i]).sum::<f64>() / n);
        let within_single = ok.iter().filter(|r| r.pct[2] <= 1.1 * r.pct[3]).count();
        // Against the draw of the filter with the smaller RMS on this drive.
        let b = usize::from(rms[0] > rms[1]);
        let within_fixed = ok.iter().filter(|r| r.pct[2] <= 1.1 * r.pct[b]).count();
        let r0 = ok[0];
        drives.push(Drive {
            seed: r0.seed,
            family: r0.family,
            gyro: r0.gyro_noise_at_100_hz,
            ticks: r0.ticks,
            rms,
            mean,
            draws: ok.len(),
            within_single,
            within_fixed,
        });
    }
    println!(
        "{count} random drives (SimConfig::random_wide) from seed {first}, {k} noise draws each (the route, vehicle, \
         sensors and outage of the seed; only the noise seed changes): {} drives scored, {failed} draws failed, \
         {moved} drives whose outage path differs between draws, {elapsed_s:.0} s",
        drives.len()
    );
    println!();
    println!(
        "| per drive over the draws, % of distance | RMS: median | p90 | max | mean: median | p90 | max |"
    );
    println!("|---|---|---|---|---|---|---|");
    let better = |d: &Drive| d.rms[0].min(d.rms[1]);
    let better_mean = |d: &Drive| if d.rms[0] <= d.rms[1] { d.mean[0] } else { d.mean[1] };
    let stats = |f: &dyn Fn(&Drive) -> f64| {
        let mut v: Vec<f64> = drives.iter().map(f).collect();
        let max = v.iter().copied().fold(f64::NAN, f64::max);
        (percentile(&mut v, 0.5), percentile(&mut v, 0.9), max)
    };
    let names = ["wheelspeed", "gyro", "fused"];
    for (i, name) in names.iter().enumerate() {
        let (a, b, c) = stats(&|d| d.rms[i]);
        let (e, f, g) = stats(&|d| d.mean[i]);
        println!("| {name} | {a:.3} | {b:.3} | {c:.3} | {e:.3} | {f:.3} | {g:.3} |");
    }
    let (a, b, c) = stats(&better);
    let (e, f, g) = stats(&better_mean);
    println!(
        "| the better paper filter (smaller RMS on the drive) | {a:.3} | {b:.3} | {c:.3} | {e:.3} | {f:.3} | {g:.3} |"
    );
    let ratio = |d: &Drive| d.rms[2] / better(d).max(1e-12);
    let (a, b, c) = stats(&ratio);
    let within = drives.iter().filter(|d| ratio(d) <= 1.1).count();
    let better_than_both = drives.iter().filter(|d| ratio(d) <= 1.0).count();
    let draws: usize = drives.iter().map(|d| d.draws).sum();
    let single: usize = drives.iter().map(|d| d.within_single).sum();
    println!();
    println!(
        "fused RMS within 1.1x of the better paper filter's on {within} of {} drives (below it on {better_than_both}); \
         ratio fused RMS / better RMS: median {a:.3}, p90 {b:.3}, max {c:.3}",
        drives.len()
    );
    // What the single-draw score would be if each drive's errors were independent 2-D Gaussians
    // of these RMS (|e|^2 exponential): P(|e_f| > 1.1 |e_p|) = 1 / (1 + 1.21 rms_p^2 / rms_f^2).
    let p2d: f64 = drives.iter().map(|d| 1.0 / (1.0 + 1.21 / ratio(d).powi(2))).sum();
    let p1d: f64 = drives.iter().map(|d| 1.0 - core::f64::consts::FRAC_2_PI * (1.1 / ratio(d)).atan()).sum();
    let fixed: usize = drives.iter().map(|d| d.within_fixed).sum();
    println!(
        "single draws: fused within 1.1x of the better of the two on that draw in {single} of {draws} ({:.1} %), \
         of the drive's better-RMS filter's draw in {fixed} ({:.1} %); that filter's draw lost by 1.1x if the errors \
         were independent Gaussians of these RMS: {:.1} % (2-D), {:.1} % (1-D), observed {:.1} %",
        100.0 * single as f64 / draws as f64,
        100.0 * fixed as f64 / draws as f64,
        100.0 * p2d / drives.len() as f64,
        100.0 * p1d / drives.len() as f64,
        100.0 * (draws - fixed) as f64 / draws as f64
    );
    if verbose {
        println!();
        println!(
            "{:>6} {:13} {:>7} {:>5} | rms: {:>6} {:>6} {:>6} | mean: {:>6} {:>6} {:>6} | {:>6} {:>7}",
            "seed",
            "family",
            "gyro",
            "ticks",
            "ws",
            "gyro",
            "fused",
            "ws",
            "gyro",
            "fused",
            "ratio",
            "single"
        );
        for d in &drives {
            println!(
                "{:>6} {:13} {:>7.4} {:>5} | rms: {:>6.3} {:>6.3} {:>6.3} | mean: {:>6.3} {:>6.3} {:>6.3} | {:>6.3} {:>3}/{:<3}",
                d.seed,
                d.family,
                d.gyro,
                d.ticks,
                d.rms[0],
                d.rms[1],
                d.rms[2],
                d.mean[0],
                d.mean[1],
                d.mean[2],
                ratio(d),
                d.within_single,
                d.draws
            );
        }
        println!();
        println!("{:>6} {:>5} {:>7} {:>7} {:>7}", "seed", "draw", "ws", "gyro", "fused");
        for r in rows.iter().filter(|r| r.failure.is_none()) {
            println!("{:>6} {:>5} {:>7.3} {:>7.3} {:>7.3}", r.seed, r.draw, r.pct[0], r.pct[1], r.pct[2]);
        }
    }
}

/// Tuning overrides from `TUNE="name=value,..."` (experiments).
fn tuning() -> Tuning {
    tuning_with(Tuning::default(), &std::env::var("TUNE").unwrap_or_default()).expect("TUNE")
}
