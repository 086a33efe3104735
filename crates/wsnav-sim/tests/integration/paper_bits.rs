//! The paper's eight scenarios stay bit-identical as the simulator grows: every event of each
//! whole default drive is hashed and compared with the hash recorded before routes, the
//! ellipsoid layout and the randomised generator were added (commit "sim: hashes of the
//! paper's eight drives").

use wsnav_core::measurement::{Measurement, WheelSample};
use wsnav_sim::{Scenario, SimConfig, SimEvent, Simulator};

/// FNV-1a over 64-bit words.
struct Fnv(u64);

impl Fnv {
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f(&mut self, x: f64) {
        self.word(x.to_bits());
    }
}

/// Hash of every field the events had when the hashes were recorded.
fn hash(config: SimConfig) -> (u64, usize) {
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    let mut n = 0;
    for e in Simulator::new(config).expect("valid scenario") {
        n += 1;
        h.word(e.stamp_ns() as u64);
        match e {
            SimEvent::Truth(t) => {
                h.word(0);
                for x in [
                    t.east_m,
                    t.north_m,
                    t.yaw_rad,
                    t.speed_mps,
                    t.yaw_rate_radps,
                    t.distance_m,
                    t.radius_left_m,
                    t.radius_right_m,
                ] {
                    h.f(x);
                }
            }
            SimEvent::Measurement(m) => match m.value {
                Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                    h.word(1);
                    h.f(left_rad);
                    h.f(right_rad);
                }
                Measurement::Wheels(_) => h.word(2),
                Measurement::Gyro { yaw_rate_radps } => {
                    h.word(3);
                    h.f(yaw_rate_radps);
                }
                Measurement::GnssFix(f) => {
                    h.word(4);
                    for x in [
                        f.position.lat_deg,
                        f.position.lon_deg,
                        f.position.alt_m,
                        f.sigma_east_m,
                        f.sigma_north_m,
                    ] {
                        h.f(x);
                    }
                }
                Measurement::GnssVelocity(v) => {
                    h.word(5);
                    for x in [v.east_mps, v.north_mps, v.sigma_mps] {
                        h.f(x);
                    }
                }
                Measurement::GnssSpeed(v) => {
                    h.word(6);
                    h.f(v.speed_mps);
                    h.f(v.sigma_mps);
                }
            },
        }
    }
    (h.0, n)
}

#[test]
fn the_papers_eight_drives_are_bit_identical() {
    let mut failures = Vec::new();
    for (scenario, seed, expected) in RECORDED {
        let got = hash(SimConfig::new(scenario, seed));
        println!("(Scenario::{scenario:?}, {seed}, ({:#018x}, {})),", got.0, got.1);
        if got != expected {
            failures.push(scenario.name());
        }
    }
    assert!(failures.is_empty(), "drives changed: {failures:?}");
}

#[test]
fn a_paper_track_with_other_sensors_is_bit_identical() {
    // Not the defaults: every sensor stream at another rate, a lever arm, outages.
    let mut c = SimConfig::new(Scenario::Commercial, 9);
    c.duration_s = 120.0;
    c.wheel_rate_hz = 200.0;
    c.gnss_rate_hz = 5.0;
    c.gnss_offset_ns = 12_345_678;
    c.gyro_rate_hz = 50.0;
    c.truth_rate_hz = 20.0;
    c.vehicle.antenna_m = [1.5, 0.5];
    c.gnss_outages_s = vec![(30.0, 50.0)];
    let got = hash(c);
    println!("{:#018x}, {}", got.0, got.1);
    assert_eq!(got, (0x0350_7e9d_6520_a812, 33_403));
}

/// `(scenario, seed, (hash, events))` of the whole default drive.
const RECORDED: [(Scenario, u64, (u64, usize)); 8] = [
    (Scenario::Garage, 1, (0x210c_6609_5e55_5d3b, 280_603)),
    (Scenario::GarageBraking, 2, (0xffa8_7ff6_bf38_9325, 280_603)),
    (Scenario::WideLot, 3, (0x0695_16d7_3264_86cd, 366_003)),
    (Scenario::Commercial, 4, (0xf7fc_1699_a21b_874a, 427_003)),
    (Scenario::SpareTyre, 5, (0x0377_020a_2f99_ecc7, 280_603)),
    (Scenario::Ticks2000, 6, (0x707d_b669_6b98_36c2, 280_603)),
    (Scenario::AntennaOverCg, 7, (0x158e_3442_c4a7_ef34, 280_603)),
    (Scenario::GyroMiscalibrated, 8, (0x7e80_580b_c50f_c3b5, 280_603)),
];
