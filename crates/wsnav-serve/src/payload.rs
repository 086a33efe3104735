//! What travels on the topics: the batch a vehicle publishes on `wsnav/<vehicle>/in` (a compact
//! binary form, documented in docs/service.md and below) and the JSON the service publishes on
//! `wsnav/<vehicle>/estimate` and `wsnav/<vehicle>/events`.
//!
//! A batch, little-endian throughout:
//!
//! | bytes | what |
//! |---|---|
//! | 3 | magic `WSB` |
//! | 1 | version, 1 |
//! | 1 | body kind: 0 samples, 1 candump lines, 2 NMEA sentences |
//! | 8 | `seq`: the vehicle's batch sequence number, u64, strictly increasing (from 1) |
//! | 4 | `drive`: the vehicle's drive (ignition cycle) number, u32; a new one starts a new session |
//! | 8 | `sent_ns`: the publisher's wall clock at publication (ns since the Unix epoch), i64, or 0 |
//! | ... | the body |
//!
//! Samples body: a u16 count, then that many records, each a u8 type, an i64 stamp (ns) and the
//! type's f64 fields: 1 wheel rates (left, right rad/s), 2 wheel speeds (left, right m/s), 3
//! wheel angles (left, right rad), 4 gyro (yaw rate rad/s), 5 GNSS fix (lat deg, lon deg, alt m,
//! sigma east m, sigma north m; NaN sigma: the configured default), 6 GNSS velocity (east m/s,
//! north m/s, sigma m/s), 7 GNSS speed (m/s, sigma m/s). Records in stamp order.
//!
//! Text bodies: UTF-8 lines, candump (`(seconds) can0 ID#DATA`, decoded through the configured
//! `[can]` DBC mapping) or NMEA 0183 (whole epochs: `GGA`/`RMC`/`VTG`/`GSA`/`GST`), both read by
//! wsnav-io's decoders; their stamps must be on one clock with the vehicle's other batches.

use core::fmt::Write as _;

use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssSpeed, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::session::Output;
use wsnav_core::tyre::TyreEvent;

/// A batch's first three bytes.
pub const MAGIC: &[u8; 3] = b"WSB";
/// The batch format's version.
pub const VERSION: u8 = 1;
/// Header length (bytes).
pub const HEADER_LEN: usize = 3 + 1 + 1 + 8 + 4 + 8;

/// What a batch carries.
#[derive(Clone, Debug, PartialEq)]
pub enum Body {
    /// Samples, decoded.
    Samples(Vec<Stamped<Measurement>>),
    /// candump lines.
    Candump(String),
    /// NMEA sentences.
    Nmea(String),
}

/// A decoded batch.
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    /// Per-vehicle sequence number (from 1).
    pub seq: u64,
    /// Drive number.
    pub drive: u32,
    /// Publication time on the publisher's clock (ns since the Unix epoch), 0 when unknown.
    pub sent_ns: i64,
    /// The body.
    pub body: Body,
}

/// Why a payload was dropped.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Malformed(pub String);

impl core::fmt::Display for Malformed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

fn bad(reason: impl Into<String>) -> Malformed {
    Malformed(reason.into())
}

/// Writes a batch header for `kind` (0, 1, 2) into `out`.
pub fn write_header(out: &mut Vec<u8>, kind: u8, seq: u64, drive: u32, sent_ns: i64) {
    out.extend_from_slice(MAGIC);
    out.push(VERSION);
    out.push(kind);
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&drive.to_le_bytes());
    out.extend_from_slice(&sent_ns.to_le_bytes());
}

/// Sets the `sent_ns` of an encoded batch (the publisher stamps it as it sends).
pub fn set_sent_ns(payload: &mut [u8], sent_ns: i64) {
    payload[17..25].copy_from_slice(&sent_ns.to_le_bytes());
}

/// Encodes a samples batch.
///
/// # Panics
/// With more than 65,535 samples.
pub fn encode_samples(seq: u64, drive: u32, sent_ns: i64, samples: &[Stamped<Measurement>]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + 2 + samples.len() * 25);
    write_header(&mut out, 0, seq, drive, sent_ns);
    let count = u16::try_from(samples.len()).expect("at most 65535 samples a batch");
    out.extend_from_slice(&count.to_le_bytes());
    for m in samples {
        let (kind, fields): (u8, &[f64]) = match m.value {
            Measurement::Wheels(WheelSample::Rates { left_radps, right_radps }) => {
                (1, &[left_radps, right_radps])
            }
            Measurement::Wheels(WheelSample::Speeds { left_mps, right_mps }) => (2, &[left_mps, right_mps]),
            Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) => (3, &[left_rad, right_rad]),
            Measurement::Gyro { yaw_rate_radps } => (4, &[yaw_rate_radps]),
            Measurement::GnssFix(f) => (
                5,
                &[f.position.lat_deg, f.position.lon_deg, f.position.alt_m, f.sigma_east_m, f.sigma_north_m],
            ),
            Measurement::GnssVelocity(v) => (6, &[v.east_mps, v.north_mps, v.sigma_mps]),
            Measurement::GnssSpeed(s) => (7, &[s.speed_mps, s.sigma_mps]),
        };
        out.push(kind);
        out.extend_from_slice(&m.stamp_ns.to_le_bytes());
        for f in fields {
            out.extend_from_slice(&f.to_le_bytes());
        }
    }
    out
}

/// Encodes a text batch (kind 1 candump, 2 NMEA).
pub fn encode_text(kind: u8, seq: u64, drive: u32, sent_ns: i64, text: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + text.len());
    write_header(&mut out, kind, seq, drive, sent_ns);
    out.extend_from_slice(text.as_bytes());
    out
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], Malformed> {
        let end = self.at + N;
        let slice =
            self.bytes.get(self.at..end).ok_or_else(|| bad(format!("truncated at byte {}", self.at)))?;
        self.at = end;
        Ok(slice.try_into().expect("N bytes"))
    }
    fn u8(&mut self) -> Result<u8, Malformed> {
        Ok(self.take::<1>()?[0])
    }
    fn i64(&mut self) -> Result<i64, Malformed> {
        Ok(i64::from_le_bytes(self.take()?))
    }
    fn f64(&mut self) -> Result<f64, Malformed> {
        Ok(f64::from_le_bytes(self.take()?))
    }
}

/// Decodes a batch; a payload that is not one is [`Malformed`] saying why.
pub fn decode(bytes: &[u8]) -> Result<Batch, Malformed> {
    if bytes.len() < HEADER_LEN || &bytes[..3] != MAGIC {
        return Err(bad(format!("not a wsnav batch (no WSB magic, or shorter than {HEADER_LEN} bytes)")));
    }
    if bytes[3] != VERSION {
        return Err(bad(format!("batch format version {} (this service reads {VERSION})", bytes[3])));
    }
    let mut r = Reader { bytes, at: 5 };
    let seq = u64::from_le_bytes(r.take()?);
    let drive = u32::from_le_bytes(r.take()?);
    let sent_ns = r.i64()?;
    if seq == 0 {
        return Err(bad("sequence number 0 (they start at 1)"));
    }
    let text = || {
        core::str::from_utf8(&bytes[HEADER_LEN..])
            .map(str::to_owned)
            .map_err(|_| bad("text body is not UTF-8"))
    };
    let body = match bytes[4] {
        0 => {
            let count = u16::from_le_bytes(r.take()?);
            let mut samples = Vec::with_capacity(usize::from(count));
            for i in 0..count {
                let kind = r.u8()?;
                let stamp_ns = r.i64()?;
                let value = match kind {
                    1 => Measurement::Wheels(WheelSample::Rates {
                        left_radps: r.f64()?,
                        right_radps: r.f64()?,
                    }),
                    2 => Measurement::Wheels(WheelSample::Speeds { left_mps: r.f64()?, right_mps: r.f64()? }),
                    3 => Measurement::Wheels(WheelSample::Angles { left_rad: r.f64()?, right_rad: r.f64()? }),
                    4 => Measurement::Gyro { yaw_rate_radps: r.f64()? },
                    5 => Measurement::GnssFix(GnssFix {
                        position: Geodetic { lat_deg: r.f64()?, lon_deg: r.f64()?, alt_m: r.f64()? },
                        sigma_east_m: r.f64()?,
                        sigma_north_m: r.f64()?,
                    }),
                    6 => Measurement::GnssVelocity(GnssVelocity {
                        east_mps: r.f64()?,
                        north_mps: r.f64()?,
                        sigma_mps: r.f64()?,
                    }),
                    7 => Measurement::GnssSpeed(GnssSpeed { speed_mps: r.f64()?, sigma_mps: r.f64()? }),
                    k => return Err(bad(format!("record {i}: unknown sample type {k}"))),
                };
                samples.push(Stamped { stamp_ns, value });
            }
            if r.at != bytes.len() {
                return Err(bad(format!("{} bytes after the last record", bytes.len() - r.at)));
            }
            Body::Samples(samples)
        }
        1 => Body::Candump(text()?),
        2 => Body::Nmea(text()?),
        k => return Err(bad(format!("unknown body kind {k}"))),
    };
    Ok(Batch { seq, drive, sent_ns, body })
}

/// An estimate as the service publishes it (JSON on `wsnav/<vehicle>/estimate`). Floats are
/// written as their shortest exact decimal, so they read back bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EstimateMsg {
    /// The batch it came from.
    pub seq: u64,
    /// The batch's `sent_ns` (for the publisher's lag).
    pub sent_ns: i64,
    /// The estimate's time (ns, the vehicle's clock).
    pub t_ns: i64,
    /// Rear-axle centre, WGS-84 (deg, deg, m).
    pub lat_deg: f64,
    /// Longitude (deg).
    pub lon_deg: f64,
    /// Height (m, of the latest fix).
    pub alt_m: f64,
    /// East and north in the vehicle's output frame (m).
    pub east_m: f64,
    /// North (m).
    pub north_m: f64,
    /// Yaw, counter-clockwise from east (rad).
    pub yaw_rad: f64,
    /// Speed (m/s).
    pub speed_mps: f64,
    /// 1-sigma east and north (m).
    pub sigma_m: [f64; 2],
    /// Rear radii, left and right (m).
    pub radii_m: [f64; 2],
    /// A GNSS update was accepted within the last second.
    pub gnss_used: bool,
}

impl EstimateMsg {
    /// The message of an output of batch `seq`.
    pub fn of(o: &Output, seq: u64, sent_ns: i64) -> Self {
        let e = &o.estimate;
        Self {
            seq,
            sent_ns,
            t_ns: e.stamp_ns,
            lat_deg: o.position.lat_deg,
            lon_deg: o.position.lon_deg,
            alt_m: o.position.alt_m,
            east_m: e.east_m,
            north_m: e.north_m,
            yaw_rad: e.yaw_rad,
            speed_mps: e.speed_mps,
            sigma_m: e.sigma_east_north_m,
            radii_m: [e.radius_left_m, e.radius_right_m],
            gnss_used: e.gnss_used,
        }
    }

    /// Its JSON.
    ///
    /// # Panics
    /// Never: every field serialises (a non-finite float as `null`).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("an estimate serialises")
    }
}

/// A tyre event as JSON (`wsnav/<vehicle>/events`).
pub fn event_json(e: &TyreEvent, seq: u64) -> String {
    let mut s = String::with_capacity(160);
    let wheel = e.wheel.map_or("both", wsnav_core::tyre::Wheel::name);
    let _ = write!(
        s,
        "{{\"seq\":{seq},\"t_ns\":{},\"kind\":\"{}\",\"wheel\":\"{wheel}\",\"size_m\":{},\"sigma_m\":{},\"baseline_m\":{}}}",
        e.stamp_ns,
        e.kind.name(),
        json_f64(e.size_m),
        json_f64(e.sigma_m),
        json_f64(e.baseline_m)
    );
    s
}

fn json_f64(x: f64) -> String {
    if x.is_finite() { serde_json::to_string(&x).expect("a finite float") } else { "null".to_owned() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_round_trips() {
        let samples = vec![
            Stamped {
                stamp_ns: 10,
                value: Measurement::Wheels(WheelSample::Rates { left_radps: 1.5, right_radps: -2.0 }),
            },
            Stamped { stamp_ns: 11, value: Measurement::Gyro { yaw_rate_radps: 0.1 } },
            Stamped {
                stamp_ns: 12,
                value: Measurement::GnssFix(GnssFix {
                    position: Geodetic { lat_deg: 37.0, lon_deg: -122.0, alt_m: 30.0 },
                    sigma_east_m: f64::NAN,
                    sigma_north_m: 0.5,
                }),
            },
            Stamped {
                stamp_ns: 12,
                value: Measurement::GnssVelocity(GnssVelocity {
                    east_mps: 1.0,
                    north_mps: 2.0,
                    sigma_mps: 0.1,
                }),
            },
        ];
        let bytes = encode_samples(7, 2, 123, &samples);
        let b = decode(&bytes).expect("decodes");
        assert_eq!((b.seq, b.drive, b.sent_ns), (7, 2, 123));
        let Body::Samples(got) = b.body else { panic!("samples") };
        assert_eq!(format!("{got:?}"), format!("{samples:?}"));
        let text = encode_text(2, 3, 0, 0, "$GPGGA");
        assert_eq!(decode(&text).expect("text").body, Body::Nmea("$GPGGA".into()));
    }

    #[test]
    fn malformed_payloads_say_why() {
        assert!(decode(b"hello").unwrap_err().0.contains("magic"));
        let mut bytes = encode_samples(
            1,
            0,
            0,
            &[Stamped { stamp_ns: 1, value: Measurement::Gyro { yaw_rate_radps: 0.0 } }],
        );
        bytes.pop();
        assert!(decode(&bytes).unwrap_err().0.contains("truncated"));
        let mut bytes = encode_samples(1, 0, 0, &[]);
        bytes[3] = 9;
        assert!(decode(&bytes).unwrap_err().0.contains("version 9"));
        assert!(decode(&encode_samples(0, 0, 0, &[])).unwrap_err().0.contains("sequence number 0"));
    }
}
