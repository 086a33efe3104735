//! `drive.bin`: a short simulated drive in a compact byte form, small enough to embed in flash,
//! decoded back to exactly the measurements the simulator emitted (the same `f64` bits).
//!
//! Written by the host tool (`wsnav-firmware-host write`, from `wsnav-sim`); this decoder is the
//! one both the firmware and the host replay use. All numbers little-endian.
//!
//! Header ([`HEADER_LEN`] bytes): the 8-byte [`MAGIC`], `ticks_per_rev: u32`,
//! `wheel_period_ns: u32`, `records: u32`, `start_ns: i64`, then `f64`s: `track_m`,
//! `wheel_radius_m`, `antenna_m[0]`, `antenna_m[1]`, origin `lat_deg`, `lon_deg`, `alt_m` (what
//! [`Header::config`] needs).
//!
//! Records, in stamp order. Each starts with a tag byte; `dt` is an unsigned LEB128 varint of
//! the stamp's increase (ns) over the previous record's, tick deltas are zigzag varints:
//! - `0x80 | (dl + 4) << 3 | (dr + 4)`: wheel angles one `wheel_period_ns` after the previous
//!   wheel sample, each wheel `-4..=3` encoder ticks on (one byte: the common case);
//! - `0x01 dt dl dr`: wheel angles, any step;
//! - `0x02 dt rate`: gyro yaw rate (`f64`);
//! - `0x03 dt lat lon alt sigma_east sigma_north`: GNSS fix (`f64`s);
//! - `0x04 dt east north sigma`: GNSS velocity (`f64`s).
//!
//! Wheel angles are encoder counts times `tick = TAU / ticks_per_rev`, exactly as the simulator
//! quantises them (`floor(..) * tick`), so the decoded angles are its bits.

use core::f64::consts::TAU;

use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::{Config, Tuning, Vehicle};

/// First bytes of a drive file (format version 1).
pub const MAGIC: [u8; 8] = *b"WSNVDRV1";
/// Header length (bytes).
pub const HEADER_LEN: usize = 8 + 4 + 4 + 4 + 8 + 7 * 8;
/// Tag of a one-byte wheel record (`TAG_WHEEL_SHORT | (dl + 4) << 3 | (dr + 4)`).
pub const TAG_WHEEL_SHORT: u8 = 0x80;
/// Tag of a general wheel record.
pub const TAG_WHEEL: u8 = 0x01;
/// Tag of a gyro record.
pub const TAG_GYRO: u8 = 0x02;
/// Tag of a GNSS fix record.
pub const TAG_FIX: u8 = 0x03;
/// Tag of a GNSS velocity record.
pub const TAG_VELOCITY: u8 = 0x04;

/// Why a drive file did not decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveError {
    /// It does not start with [`MAGIC`].
    Magic,
    /// It ends inside the header or a record.
    Truncated,
    /// A tag byte no record has.
    Tag(u8),
    /// A varint longer than 64 bits.
    Varint,
}

/// What the header says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Header {
    /// Encoder ticks per wheel revolution.
    pub ticks_per_rev: u32,
    /// Wheel sample period (ns) of the one-byte wheel records.
    pub wheel_period_ns: u32,
    /// Number of records.
    pub records: u32,
    /// Stamp the first record's `dt` counts from (ns).
    pub start_ns: i64,
    /// Rear track (m).
    pub track_m: f64,
    /// Nominal wheel radius (m).
    pub wheel_radius_m: f64,
    /// Antenna position in the body frame (m).
    pub antenna_m: [f64; 2],
    /// ENU origin.
    pub origin: Geodetic,
}

impl Header {
    /// The filters' configuration for this drive: default tuning, the encoder tick, the vehicle
    /// and origin the simulator used (as `wsnav_sim::study::filter_config_for` makes it).
    pub fn config(&self) -> Config {
        Config {
            vehicle: Vehicle {
                track_m: self.track_m,
                wheel_radius_m: self.wheel_radius_m,
                antenna_m: self.antenna_m,
                ..Vehicle::default()
            },
            tuning: Tuning { wheel_tick_rad: self.tick_rad(), ..Tuning::default() },
            origin: Some(self.origin),
        }
    }

    /// One encoder tick (rad).
    pub fn tick_rad(&self) -> f64 {
        TAU / f64::from(self.ticks_per_rev)
    }
}

/// [`Header::config`] of the drive file `bytes`, as a constant: what a firmware's configuration
/// is (the images keep it in flash, [`crate::DriveConfig`]). Only for a drive of at least
/// [`HEADER_LEN`] bytes (shorter fails to compile); [`crate::replay`] checks that it is the
/// header's.
pub const fn header_config(bytes: &[u8]) -> Config {
    const fn f64_at(bytes: &[u8], at: usize) -> f64 {
        let mut b = [0_u8; 8];
        let mut i = 0;
        while i < 8 {
            b[i] = bytes[at + i];
            i += 1;
        }
        f64::from_le_bytes(b)
    }
    let ticks_per_rev = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    Config {
        vehicle: Vehicle {
            track_m: f64_at(bytes, 28),
            wheel_radius_m: f64_at(bytes, 36),
            antenna_m: [f64_at(bytes, 44), f64_at(bytes, 52)],
            ..Vehicle::DEFAULT
        },
        tuning: Tuning { wheel_tick_rad: TAU / ticks_per_rev as f64, ..Tuning::DEFAULT },
        origin: Some(Geodetic {
            lat_deg: f64_at(bytes, 60),
            lon_deg: f64_at(bytes, 68),
            alt_m: f64_at(bytes, 76),
        }),
    }
}

/// A byte cursor.
struct Cursor<'a> {
    bytes: &'a [u8],
}

impl Cursor<'_> {
    fn take<const K: usize>(&mut self) -> Result<[u8; K], DriveError> {
        let (head, rest) = self.bytes.split_first_chunk::<K>().ok_or(DriveError::Truncated)?;
        self.bytes = rest;
        Ok(*head)
    }

    fn u8(&mut self) -> Result<u8, DriveError> {
        Ok(self.take::<1>()?[0])
    }

    fn u32(&mut self) -> Result<u32, DriveError> {
        self.take().map(u32::from_le_bytes)
    }

    fn i64(&mut self) -> Result<i64, DriveError> {
        self.take().map(i64::from_le_bytes)
    }

    fn f64(&mut self) -> Result<f64, DriveError> {
        self.take().map(f64::from_le_bytes)
    }

    // (Not inlined: its unrolled loop was copied into each reader of a stamp or a tick delta.)
    #[inline(never)]
    fn varint(&mut self) -> Result<u64, DriveError> {
        let mut value = 0_u64;
        for shift in (0..64).step_by(7) {
            let byte = self.u8()?;
            value |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Ok(value);
            }
        }
        Err(DriveError::Varint)
    }

    fn zigzag(&mut self) -> Result<i64, DriveError> {
        let v = self.varint()?;
        Ok((v >> 1) as i64 ^ -((v & 1) as i64))
    }

    fn stamp(&mut self, previous_ns: i64) -> Result<i64, DriveError> {
        Ok(previous_ns.wrapping_add(self.varint()? as i64))
    }
}

/// A decoded drive file: its header and an iterator over its measurements.
#[derive(Clone, Debug)]
pub struct Drive<'a> {
    /// The header.
    pub header: Header,
    records: &'a [u8],
}

impl<'a> Drive<'a> {
    /// Reads the header; the records decode as they are iterated.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, DriveError> {
        let mut c = Cursor { bytes };
        if c.take::<8>()? != MAGIC {
            return Err(DriveError::Magic);
        }
        let ticks_per_rev = c.u32()?;
        let wheel_period_ns = c.u32()?;
        let records = c.u32()?;
        let start_ns = c.i64()?;
        let track_m = c.f64()?;
        let wheel_radius_m = c.f64()?;
        let antenna_m = [c.f64()?, c.f64()?];
        let origin = Geodetic { lat_deg: c.f64()?, lon_deg: c.f64()?, alt_m: c.f64()? };
        let header = Header {
            ticks_per_rev,
            wheel_period_ns,
            records,
            start_ns,
            track_m,
            wheel_radius_m,
            antenna_m,
            origin,
        };
        Ok(Self { header, records: c.bytes })
    }

    /// The measurements, in stamp order.
    pub fn measurements(&self) -> Measurements<'a> {
        Measurements {
            cursor: Cursor { bytes: self.records },
            stamp_ns: self.header.start_ns,
            wheel_ns: self.header.start_ns,
            ticks: [0, 0],
            tick_rad: self.header.tick_rad(),
            period_ns: i64::from(self.header.wheel_period_ns),
        }
    }
}

/// The iterator of [`Drive::measurements`]; it stops at the first error, which it yields.
pub struct Measurements<'a> {
    cursor: Cursor<'a>,
    stamp_ns: i64,
    wheel_ns: i64,
    ticks: [i64; 2],
    tick_rad: f64,
    period_ns: i64,
}

impl core::fmt::Debug for Measurements<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Measurements").field("left", &self.cursor.bytes.len()).finish_non_exhaustive()
    }
}

impl Measurements<'_> {
    fn wheels(&mut self, stamp_ns: i64, dl: i64, dr: i64) -> Stamped<Measurement> {
        self.ticks[0] += dl;
        self.ticks[1] += dr;
        self.wheel_ns = stamp_ns;
        let left_rad = self.ticks[0] as f64 * self.tick_rad;
        let right_rad = self.ticks[1] as f64 * self.tick_rad;
        Stamped { stamp_ns, value: Measurement::Wheels(WheelSample::Angles { left_rad, right_rad }) }
    }

    fn record(&mut self) -> Result<Stamped<Measurement>, DriveError> {
        let c = &mut self.cursor;
        let tag = c.u8()?;
        let m = match tag {
            TAG_WHEEL_SHORT..=0xbf => {
                let stamp_ns = self.wheel_ns + self.period_ns;
                self.wheels(stamp_ns, i64::from((tag >> 3) & 7) - 4, i64::from(tag & 7) - 4)
            }
            TAG_WHEEL => {
                let stamp_ns = c.stamp(self.stamp_ns)?;
                let (dl, dr) = (c.zigzag()?, c.zigzag()?);
                self.wheels(stamp_ns, dl, dr)
            }
            TAG_GYRO => {
                let stamp_ns = c.stamp(self.stamp_ns)?;
                Stamped { stamp_ns, value: Measurement::Gyro { yaw_rate_radps: c.f64()? } }
            }
            TAG_FIX => {
                let stamp_ns = c.stamp(self.stamp_ns)?;
                let position = Geodetic { lat_deg: c.f64()?, lon_deg: c.f64()?, alt_m: c.f64()? };
                let fix = GnssFix { position, sigma_east_m: c.f64()?, sigma_north_m: c.f64()? };
                Stamped { stamp_ns, value: Measurement::GnssFix(fix) }
            }
            TAG_VELOCITY => {
                let stamp_ns = c.stamp(self.stamp_ns)?;
                let v = GnssVelocity { east_mps: c.f64()?, north_mps: c.f64()?, sigma_mps: c.f64()? };
                Stamped { stamp_ns, value: Measurement::GnssVelocity(v) }
            }
            other => return Err(DriveError::Tag(other)),
        };
        self.stamp_ns = m.stamp_ns;
        Ok(m)
    }
}

impl Iterator for Measurements<'_> {
    type Item = Result<Stamped<Measurement>, DriveError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.cursor.bytes.is_empty() {
            return None;
        }
        let item = self.record();
        if item.is_err() {
            self.cursor.bytes = &[];
        }
        Some(item)
    }
}
