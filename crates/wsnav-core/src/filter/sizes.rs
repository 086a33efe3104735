//! What one filter's RAM holds, field by field (`core::mem::size_of_val`), for the firmware
//! goal of a 2 KiB filter (docs/firmware.md). `cargo test -p wsnav-core --release
//! --no-default-features --lib sizes -- --nocapture` prints the firmware feature set's; on
//! x86-64 the sizes are thumbv7em's but for `usize` fields (8 bytes there, 4 here).

use super::Filter;
use super::config::Config;
use super::model::Fused;
use crate::real::Real;

/// `(field, bytes)` of a fused filter in `S`, largest first, and `size_of` of the whole.
fn fused_field_sizes<S: Real>() -> (std::vec::Vec<(&'static str, usize)>, usize) {
    let f = Filter::<9, Fused, S>::new(Config::default()).unwrap();
    macro_rules! sizes {
        ($($field:ident),* $(,)?) => { std::vec![$((stringify!($field), core::mem::size_of_val(&f.$field))),*] };
    }
    let mut v = sizes!(
        config,
        ekf,
        deferred,
        frame,
        up_m,
        pending,
        last_rates_radps,
        has_last_rates,
        last_motion_ns,
        gyro,
        window,
        speed_window,
        pending_speed,
        yaw_anchor,
        speeds_without_course,
        gated_since_ns,
        course_gated_since_ns,
        last_gnss_ns,
        last_fix_ns,
        last_velocity_ns,
        gyro_health,
        wheel_health,
        course_rate,
        reversed_courses,
        travel_since_standing_m,
        heading_noise,
        wheel_noise,
        bias_walk,
        gyro_turn_weight,
        gyro_noise,
        watch,
        step_watch,
        stats,
        model,
    );
    #[cfg(feature = "reverse-undo")]
    v.push(("segments", core::mem::size_of_val(&f.segments)));
    #[cfg(feature = "latency-scan")]
    v.extend([
        ("latency", core::mem::size_of_val(&f.latency)),
        ("latency_applied_s", core::mem::size_of_val(&f.latency_applied_s)),
    ]);
    v.sort_by_key(|f| core::cmp::Reverse(f.1));
    (v, core::mem::size_of::<Filter<9, Fused, S>>())
}

extern crate std;

/// A configuration in flash, as the firmware images keep theirs ([`super::ConfigStore`]).
#[derive(Clone, Copy, Debug)]
struct Flash;
static FLASH: Config = Config::DEFAULT;
impl super::ConfigStore for Flash {
    fn get(&self) -> &Config {
        &FLASH
    }
}

#[test]
fn fused_filter_fields_add_up_to_its_size() {
    for (name, (fields, total)) in [("f64", fused_field_sizes::<f64>()), ("f32", fused_field_sizes::<f32>())]
    {
        let sum: usize = fields.iter().map(|f| f.1).sum();
        std::println!("fused filter in {name}: {total} B, fields {sum} B (the rest: padding)");
        for (field, bytes) in &fields {
            std::println!("  {bytes:6} {field}");
        }
        assert!(sum <= total && total - sum < 64, "{sum} of {total}");
    }
    let (f64_flash, f32_flash) = (
        core::mem::size_of::<Filter<9, Fused, f64, Flash>>(),
        core::mem::size_of::<Filter<9, Fused, f32, Flash>>(),
    );
    std::println!(
        "with the configuration in flash (a zero-sized ConfigStore): f64 {f64_flash} B, f32 {f32_flash} B"
    );
    assert!(f32_flash + core::mem::size_of::<Config>() <= fused_field_sizes::<f32>().1);
}
