//! Writes drive.bin: a window of a simulated drive in the format of [`wsnav_firmware::drive`],
//! checked by decoding it back to the simulator's measurements, bit for bit.
use core::f64::consts::TAU;

use wsnav_core::measurement::{Measurement, Stamped, WheelSample};
use wsnav_firmware::drive::{
    Drive, HEADER_LEN, MAGIC, TAG_FIX, TAG_GYRO, TAG_VELOCITY, TAG_WHEEL, TAG_WHEEL_SHORT,
};
use wsnav_sim::study::filter_config_for;
use wsnav_sim::{Scenario, SimConfig, simulate};

/// The window of the drive written (s from its start).
const WINDOW_S: (f64, f64) = (60.0, 65.0);

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8 & 0x7f) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn zigzag(out: &mut Vec<u8>, v: i64) {
    varint(out, ((v << 1) ^ (v >> 63)) as u64);
}

fn f64s(out: &mut Vec<u8>, xs: &[f64]) {
    for x in xs {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// The encoder count of a quantised wheel angle, checked to give back its bits.
fn ticks(angle_rad: f64, tick_rad: f64) -> Result<i64, String> {
    let k = (angle_rad / tick_rad).round() as i64;
    if (k as f64 * tick_rad).to_bits() == angle_rad.to_bits() {
        Ok(k)
    } else {
        Err(format!("wheel angle {angle_rad} is not a whole number of ticks"))
    }
}

/// Encodes `measurements` (stamp order) with the header; returns the bytes.
fn encode(
    measurements: &[Stamped<Measurement>],
    ticks_per_rev: u32,
    wheel_period_ns: u32,
    config: &wsnav_core::Config,
) -> Result<Vec<u8>, String> {
    let start_ns = measurements.first().ok_or("an empty window")?.stamp_ns;
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&ticks_per_rev.to_le_bytes());
    out.extend_from_slice(&wheel_period_ns.to_le_bytes());
    out.extend_from_slice(&u32::try_from(measurements.len()).map_err(|_| "too many records")?.to_le_bytes());
    out.extend_from_slice(&start_ns.to_le_bytes());
    let origin = config.origin.ok_or("the configuration has an origin")?;
    let v = &config.vehicle;
    f64s(
        &mut out,
        &[
            v.track_m,
            v.wheel_radius_m,
            v.antenna_m[0],
            v.antenna_m[1],
            origin.lat_deg,
            origin.lon_deg,
            origin.alt_m,
        ],
    );
    assert_eq!(out.len(), HEADER_LEN);
    let tick_rad = TAU / f64::from(ticks_per_rev);
    let (mut stamp_ns, mut wheel_ns, mut last_ticks) = (start_ns, start_ns, [0_i64; 2]);
    for m in measurements {
        let dt = u64::try_from(m.stamp_ns - stamp_ns).map_err(|_| "measurements out of stamp order")?;
        match m.value {
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => {
                let k = [ticks(left_rad, tick_rad)?, ticks(right_rad, tick_rad)?];
                let (dl, dr) = (k[0] - last_ticks[0], k[1] - last_ticks[1]);
                if m.stamp_ns == wheel_ns + i64::from(wheel_period_ns)
                    && (-4..4).contains(&dl)
                    && (-4..4).contains(&dr)
                {
                    out.push(TAG_WHEEL_SHORT | ((dl + 4) as u8) << 3 | (dr + 4) as u8);
                } else {
                    out.push(TAG_WHEEL);
                    varint(&mut out, dt);
                    zigzag(&mut out, dl);
                    zigzag(&mut out, dr);
                }
                last_ticks = k;
                wheel_ns = m.stamp_ns;
            }
            Measurement::Gyro { yaw_rate_radps } => {
                out.push(TAG_GYRO);
                varint(&mut out, dt);
                f64s(&mut out, &[yaw_rate_radps]);
            }
            Measurement::GnssFix(f) => {
                out.push(TAG_FIX);
                varint(&mut out, dt);
                let p = f.position;
                f64s(&mut out, &[p.lat_deg, p.lon_deg, p.alt_m, f.sigma_east_m, f.sigma_north_m]);
            }
            Measurement::GnssVelocity(v) => {
                out.push(TAG_VELOCITY);
                varint(&mut out, dt);
                f64s(&mut out, &[v.east_mps, v.north_mps, v.sigma_mps]);
            }
            other => return Err(format!("no record for {other:?}")),
        }
        stamp_ns = m.stamp_ns;
    }
    Ok(out)
}

/// Simulates, encodes, checks and writes the drive; returns its length.
pub fn write(path: &str) -> Result<usize, String> {
    let mut sim = SimConfig::new(Scenario::Garage, 1);
    sim.duration_s = WINDOW_S.1 + 1.0;
    let drive = simulate(sim).map_err(|e| format!("simulate: {e:?}"))?;
    let first = drive.measurements.first().ok_or("an empty drive")?.stamp_ns;
    let (from, to) = (first + (WINDOW_S.0 * 1e9) as i64, first + (WINDOW_S.1 * 1e9) as i64);
    let window: Vec<_> =
        drive.measurements.iter().filter(|m| (from..to).contains(&m.stamp_ns)).copied().collect();
    let config = filter_config_for(&drive.config, wsnav_core::Tuning::default());
    let period_ns = (1e9 / drive.config.wheel_rate_hz).round() as u32;
    let bytes = encode(&window, drive.config.ticks_per_rev, period_ns, &config)?;
    // Decoded, it is the simulator's window bit for bit, and its configuration is the study's.
    let decoded = Drive::parse(&bytes).map_err(|e| format!("decode: {e:?}"))?;
    let back: Vec<_> =
        decoded.measurements().collect::<Result<_, _>>().map_err(|e| format!("decode: {e:?}"))?;
    if back.len() != window.len()
        || back.iter().zip(&window).any(|(a, b)| format!("{a:?}") != format!("{b:?}"))
    {
        return Err("the decoded drive differs from the simulated one".into());
    }
    if format!("{:?}", decoded.header.config()) != format!("{config:?}") {
        return Err("the decoded configuration differs from the study's".into());
    }
    if let Some(t) = drive.truth.iter().find(|t| t.stamp_ns >= from) {
        eprintln!("window start: truth speed {:.2} m/s, yaw rate {:.3} rad/s", t.speed_mps, t.yaw_rate_radps);
    }
    std::fs::write(path, &bytes).map_err(|e| format!("{path}: {e}"))?;
    Ok(bytes.len())
}
