//! One line per `SimConfig::random_wide` drive: its family and sensors (scratch for the
//! per-drive lists of docs/fused.md). `cargo run --release -p wsnav-sim --example drive_info -- FIRST COUNT`
use wsnav_sim::SimConfig;

fn main() {
    let a: Vec<u64> = std::env::args().skip(1).map(|s| s.parse().expect("a number")).collect();
    let (first, count) = (a.first().copied().unwrap_or(1), a.get(1).copied().unwrap_or(1));
    println!(
        "seed family gyro100 gyro_hz walk ticks wheel_hz gnss_hz slip bumpL bumpR crown white markov tau cruise outage_m antenna_x"
    );
    for seed in first..first + count {
        let c = SimConfig::random_wide(seed);
        let family = c.route.as_ref().map_or("paper", |r| r.family.name());
        println!(
            "{seed} {family} {:.4} {} {:.1e} {} {} {} {:.4} {:.3} {:.3} {:.1e} {:.2} {:.2} {:.0} {:.1} {:.0} {:.2}",
            c.gyro.noise_radps * (100.0 / c.gyro_rate_hz).sqrt(),
            c.gyro_rate_hz,
            c.gyro.bias_walk_radps_per_sqrt_s,
            c.ticks_per_rev,
            c.wheel_rate_hz,
            c.gnss_rate_hz,
            c.surface.micro_slip,
            c.surface.bump_extra_left_m,
            c.surface.bump_extra_right_m,
            c.surface.crown_radius_offset_m[0],
            c.gnss.white_m,
            c.gnss.markov_m,
            c.gnss.markov_tau_s,
            c.driving.cruise_speed_mps,
            wsnav_sim::study::wide_outage_length_m(seed),
            c.vehicle.antenna_m[0],
        );
    }
}
