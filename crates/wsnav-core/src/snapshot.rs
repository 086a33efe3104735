//! Snapshots of a running filter or session (feature `serde`): the whole state (the EKF's state
//! and covariance, the wheel history and rate windows, gates, learnt noises, latency scan, tyre
//! monitor, statistics), so that a service keeps a vehicle's place in its drive across restarts
//! and a restored filter continues **bit for bit** as the original would have.
//!
//! Every state type implements serde's `Serialize` and `Deserialize`; this module adds the
//! compact byte form, written into a caller's buffer (no allocator):
//!
//! | bytes | what |
//! |---|---|
//! | 4 | magic `WSNS` |
//! | 1 | format version ([`VERSION`]) |
//! | 1 | what: 0 a [`Session`](crate::session::Session), 1 a bare [`Filter`](crate::Filter) |
//! | 1 | the filter kind (its index in [`FilterKind::ALL`]) |
//! | 1 | the scalar it computes in: 0 `f64`, 1 `f32` (since version 2) |
//! | 1 | the build's feature set ([`crate::FILTER_FEATURES`]): bit 0 `latency-scan`, bit 1 `reverse-undo` (since version 2) |
//! | 8 | the configuration's hash (FNV-1a 64 of its postcard encoding), little-endian |
//! | 1 + n | the vehicle id: its length, then its bytes |
//! | 4 | the body's length, little-endian |
//! | body | the state, postcard (varint integers, floats as their 8 or 4 bytes: exact) |
//! | 4 | CRC-32 of everything before it |
//!
//! Restoring checks each in turn and refuses with [`Error::Snapshot`] naming what differs: not a
//! snapshot, another format version (never misread), damaged, another vehicle's, taken with
//! another configuration, another filter kind, another scalar (an `f32` filter's snapshot is
//! not an `f64` filter's, nor the other way round), another feature set (the state of a build
//! with `latency-scan` or `reverse-undo` has fields one without lacks). A session recording a smoother (`alloc`) cannot
//! be snapshotted (the smoother's tape is the whole drive). One thing is not kept: the reason
//! of the first refused measurement of each kind (a static text); the restored summary keeps
//! its stamp and the counts, with [`Error::RefusedBeforeSnapshot`] as the reason.
//!
//! Version 3 changed the body: a batch of wheel steps whose covariance part is pending is kept
//! as its coefficients in the batch's basis (`filter::transition`), no longer as its rows; a
//! session's configuration check keeps its rows' levels in f32 ([`crate::check`]) and the
//! session no copies of what its summary reads from the filter, the trackers and the check; a
//! filter keeps the fused model's learnt gyro-bias walk (`filter::bias_walk`).
//! Version 4 changed the wheel history (`filter::window`: its stamps and angles in two arrays,
//! the angles in the filter's scalar, in an `f32` filter less a base that moves with the window,
//! which the body also holds) and added the wheel steps a filter has summed but not yet
//! propagated (a covariance batch's samples, summed until its end).
//! Version 5 changed the body's smaller parts: a warm start's calibration without the vehicle's
//! id (`filter::warm`), the fixes kept for the initialisation in the filter's scalar
//! (`filter::gnss`), the gyro-bias walk's stamps apart from its samples (`filter::bias_walk`);
//! the counters are kept in 32 bits but for the wheel samples (the same varints below 2^32).
//! Version 6 changed the wheel history's stamps (`filter::window`: `i32` offsets from a base
//! stamp, which the body holds before them) and five optional stamps of a filter (the same
//! bytes: `filter::MaybeNs` is written as the `Option<i64>` it stands for).
//! Version 7 changed the filter's layout for its state size (docs/firmware.md, "The state at
//! fw10"): the latest wheel sample kept once (in `filter::window`, no longer beside it), the
//! wheel history's older entries in a coarse ring without the latency scan, the EKF and what
//! only the initialisation reads (a warm start's calibration, the initialisation's fixes) as one
//! field (`filter::EkfSlot`), the gyro noise's estimate computed where it is read, and smaller
//! forms of the wheel health's and the radius-step watch's fields.
//! Version 8 changed it again (docs/firmware.md, "The state at fw11"): the wheel history
//! without the latency scan one ring of 11 entries at 20 ms (no coarse ring; with the scan
//! the same entries, without the coarse ring's two counts), the ENU frame's rotation as the
//! origin's four sines and cosines (`geo::EnuFrame`).
//! Version 9 added a field to the filter: the fused filter's weight of the gyro's turn in the
//! partials of its time update (`filter::Filter`'s `gyro_turn_weight`).
//! Version 10 keeps an f32 filter's cumulative wheel angles and gyro integral (the wheel
//! history's latest sample, the speed and yaw windows' starts, the summed wheel steps' start,
//! the gyro's integral) in f32 less the wheel history's base, as its entries were (`filter::window`),
//! and the gyro's held rate and the distance since the car last stood in f32; an f64 filter's
//! body is version 9's.
//! Version 11 added the yaw noise's path into position within a covariance batch: the summed
//! wheel steps' spread of it (`filter`'s `PendingWheels`) and the batch's carried terms
//! (`filter::transition::DeferredTransition`).
//! Version 12 keeps the learners in the filter's scalar (`filter::noise`, `filter::wheel_noise`,
//! `filter::bias_walk`, `filter::adaptive`): the gyro noise's sums (in an f32 filter their
//! means) and last samples, the gyro-bias walk's factor, the heading noise's scale and mean NIS,
//! and the wheel noise's running difference and distance (which were the filter's, in f64) with
//! its samples, in f32 from an origin that moves with them, and its times from a base stamp; and
//! the GNSS course's rate and the course it is taken from (`filter::gnss`).
//! Version 13 keeps an f32 filter's wheel health in f32 (the quiet turns of a wheel that may
//! have stuck, the last wheel rates) and its last raw wheel angles as they came (without whole
//! turns added: `filter::wheels`), and in f32 the filter's last wheel rates, the GNSS speed
//! window's sums and pending speed (`filter::window`), the gyro health's sums
//! (`filter::health`) and the NIS blocks of the warm start's and the radius step's watches
//! (`filter::warm`, `filter::step`); an f64 filter's body is version 12's.
//! Snapshots of versions 1 to 12 are refused, naming their version (their pending steps, wheel
//! history or learners cannot be continued as the build that wrote it would have: take the
//! snapshot again, or start the vehicle's filter afresh; a service opens that vehicle anew, warm
//! from its stored calibration). Builds before this one refuse a version-13 snapshot as another
//! format version.

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{Error, Result};
use crate::filter::Config;
use crate::session::{FilterKind, Scalar};

/// The byte form's version, written and read; any other refused.
pub const VERSION: u8 = 13;
/// The first version (no scalar byte, `f64` filters only): refused since version 3.
pub const VERSION_1: u8 = 1;
/// The version with the scalar and feature bytes and pending wheel steps as rows: refused since
/// version 3.
pub const VERSION_2: u8 = 2;
/// The version with a pending batch as coefficients, no summed wheel steps, and the wheel
/// history's angles in f64: refused since version 4.
pub const VERSION_3: u8 = 3;
/// The version with a warm start's calibration whole, the initialisation's fixes in f64 and the
/// gyro-bias walk's stamps in its samples: refused since version 5.
pub const VERSION_4: u8 = 4;
/// The version with the wheel history's stamps as `i64`: refused since version 6.
pub const VERSION_5: u8 = 5;
/// The version with the latest wheel sample kept twice, a warm start's calibration and the
/// initialisation's fixes beside the EKF: refused since version 7.
pub const VERSION_6: u8 = 6;
/// The version with the wheel history's coarse ring and the ENU frame's rotation whole:
/// refused since version 8.
pub const VERSION_7: u8 = 7;
/// The version without the fused filter's weight of the gyro's turn in its partials: refused
/// since version 9.
pub const VERSION_8: u8 = 8;
/// The version with an f32 filter's cumulative angles in f64: refused since version 10.
pub const VERSION_9: u8 = 9;
/// The version without the yaw noise's path into position within a covariance batch: refused
/// since version 11.
pub const VERSION_10: u8 = 10;
/// The version with the gyro noise's sums, the gyro-bias walk's factor, the heading noise and
/// the course's rate in f64, and the wheels' turn beyond the gyro and the distance driven kept
/// by the filter in f64: refused since version 12.
pub const VERSION_11: u8 = 11;
/// The version with an f32 filter's wheel health, last wheel rates, speed window, gyro health
/// and NIS watches in f64 and its last raw wheel angles unwrapped: refused since version 13.
pub const VERSION_12: u8 = 12;
/// The byte form's first four bytes.
pub const MAGIC: &[u8; 4] = b"WSNS";
/// A buffer this large holds the snapshot of any session or filter (bytes; tested with every
/// window full). After a 300 s drive a filter's is 5.2-6.4 KiB and a session's 10.6-11.7 KiB,
/// the configuration check's fit rows included (crates/wsnav-sim/tests/integration/snapshot.rs).
pub const CAPACITY: usize = 16 * 1024;

const WHAT_SESSION: u8 = 0;
const WHAT_FILTER: u8 = 1;
/// Magic, version, what, kind, scalar, features, hash.
const FIXED_HEAD: usize = 4 + 1 + 1 + 1 + 1 + 1 + 8;

/// This build's feature set as the header's byte.
pub const FEATURES: u8 =
    if cfg!(feature = "latency-scan") { 1 } else { 0 } | if cfg!(feature = "reverse-undo") { 2 } else { 0 };
const SCALAR_F64: u8 = 0;
const SCALAR_F32: u8 = 1;

/// What a snapshot's header says, read without restoring it ([`peek`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// The filter kind.
    pub kind: FilterKind,
    /// The scalar the filter computes in.
    pub scalar: Scalar,
    /// The format version it was written in ([`VERSION`]: others are refused).
    pub version: u8,
    /// The feature set of the build that wrote it ([`FEATURES`]; always given since version 2,
    /// the only older versions being refused).
    pub features: Option<u8>,
    /// A session's snapshot (else a bare filter's).
    pub session: bool,
    /// The configuration's hash ([`config_hash`]).
    pub config_hash: u64,
    /// The vehicle.
    pub vehicle: crate::VehicleId,
}

/// FNV-1a 64 of a configuration's encoding: what a snapshot is tied to.
pub fn config_hash(config: &Config) -> u64 {
    postcard::serialize_with_flavor(config, Fnv(0xcbf2_9ce4_8422_2325)).unwrap_or(0)
}

/// Reads a snapshot's header (and checks its magic, version and CRC).
pub fn peek(bytes: &[u8]) -> Result<Header> {
    let (header, _) = split(bytes)?;
    Ok(header)
}

/// Writes `value`'s snapshot into `buf`; returns its length.
pub(crate) fn encode<T: Serialize>(
    value: &T,
    session: bool,
    kind: FilterKind,
    scalar: Scalar,
    config: &Config,
    buf: &mut [u8],
) -> Result<usize> {
    let too_small =
        Error::Snapshot { reason: "the buffer is too small (snapshot::CAPACITY bytes always suffice)" };
    let id = config.vehicle.id.as_str().as_bytes();
    let head = FIXED_HEAD + 1 + id.len() + 4;
    if buf.len() < head + 4 {
        return Err(too_small);
    }
    buf[..4].copy_from_slice(MAGIC);
    buf[4] = VERSION;
    buf[5] = if session { WHAT_SESSION } else { WHAT_FILTER };
    buf[6] = kind_index(kind);
    buf[7] = match scalar {
        Scalar::F64 => SCALAR_F64,
        Scalar::F32 => SCALAR_F32,
    };
    buf[8] = FEATURES;
    buf[9..17].copy_from_slice(&config_hash(config).to_le_bytes());
    buf[17] = id.len() as u8;
    buf[18..18 + id.len()].copy_from_slice(id);
    let body_at = head;
    let body_len = {
        let room = buf.len() - body_at - 4;
        let body = postcard::to_slice(value, &mut buf[body_at..body_at + room]).map_err(|e| match e {
            postcard::Error::SerializeBufferFull => too_small,
            _ => Error::Snapshot { reason: "the state could not be encoded" },
        })?;
        body.len()
    };
    let len_u32 = u32::try_from(body_len).map_err(|_| too_small)?;
    buf[body_at - 4..body_at].copy_from_slice(&len_u32.to_le_bytes());
    let end = body_at + body_len;
    let crc = crate::calibration::crc32(&buf[..end]);
    buf[end..end + 4].copy_from_slice(&crc.to_le_bytes());
    Ok(end + 4)
}

/// Restores a `T` from `bytes`, checking that it is a snapshot of this kind and scalar, of
/// `config`'s vehicle and of `config` itself.
pub(crate) fn decode<T: DeserializeOwned>(
    bytes: &[u8],
    session: bool,
    kind: FilterKind,
    scalar: Scalar,
    config: &Config,
) -> Result<T> {
    let (header, body) = split(bytes)?;
    check_scalar(header.scalar, scalar)?;
    if header.features.is_some_and(|f| f != FEATURES) {
        return Err(Error::Snapshot {
            reason: "taken by a build with another feature set (latency-scan, reverse-undo differ)",
        });
    }
    if header.session != session {
        return Err(Error::Snapshot {
            reason: if session {
                "a bare filter's snapshot, not a session's"
            } else {
                "a session's snapshot, not a bare filter's"
            },
        });
    }
    if header.vehicle != config.vehicle.id {
        return Err(Error::Snapshot {
            reason: "another vehicle's (its vehicle id differs from the configuration's)",
        });
    }
    if header.config_hash != config_hash(config) {
        return Err(Error::Snapshot {
            reason: "taken with another configuration (vehicle geometry, tuning or origin differ)",
        });
    }
    if header.kind != kind {
        return Err(Error::Snapshot { reason: "a snapshot of another filter kind" });
    }
    let damaged = Error::Snapshot { reason: "its state does not decode (damaged)" };
    match postcard::take_from_bytes(body) {
        Ok((value, [])) => Ok(value),
        _ => Err(damaged),
    }
}

/// Refuses a snapshot taken in another scalar than `wanted`, naming both.
pub(crate) fn check_scalar(got: Scalar, wanted: Scalar) -> Result<()> {
    match (got, wanted) {
        (Scalar::F32, Scalar::F64) => {
            Err(Error::Snapshot { reason: "an f32 filter's snapshot, not an f64 one's (restore it in f32)" })
        }
        (Scalar::F64, Scalar::F32) => {
            Err(Error::Snapshot { reason: "an f64 filter's snapshot, not an f32 one's (restore it in f64)" })
        }
        _ => Ok(()),
    }
}

/// The header and the body of a checked snapshot.
fn split(bytes: &[u8]) -> Result<(Header, &[u8])> {
    let bad = |reason| Error::Snapshot { reason };
    if bytes.len() < 4 || &bytes[..4] != MAGIC {
        return Err(bad("not a wsnav snapshot (no WSNS magic)"));
    }
    if bytes.len() < 5 {
        return Err(bad("truncated"));
    }
    let version = bytes[4];
    let fixed = match version {
        VERSION => FIXED_HEAD,
        VERSION_12 => {
            return Err(bad(
                "an older snapshot format version (12: this build reads version 13, which keeps an f32 filter's wheel health, speed window and NIS watches in f32); take the snapshot again or start afresh",
            ));
        }
        VERSION_11 => {
            return Err(bad(
                "an older snapshot format version (11: this build reads version 13, which keeps the learners and the GNSS course's rate in the filter's scalar); take the snapshot again or start afresh",
            ));
        }
        VERSION_10 => {
            return Err(bad(
                "an older snapshot format version (10: this build reads version 13, which keeps the yaw noise's path into position within a covariance batch); take the snapshot again or start afresh",
            ));
        }
        VERSION_9 => {
            return Err(bad(
                "an older snapshot format version (9: this build reads version 13, which keeps an f32 filter's cumulative wheel angles in another form); take the snapshot again or start afresh",
            ));
        }
        VERSION_8 => {
            return Err(bad(
                "an older snapshot format version (8: this build reads version 13, which keeps the fused filter's weight of the gyro's turn beside its learners); take the snapshot again or start afresh",
            ));
        }
        VERSION_7 => {
            return Err(bad(
                "an older snapshot format version (7: this build reads version 13, which keeps the wheel history and the ENU frame in another form); take the snapshot again or start afresh",
            ));
        }
        VERSION_6 => {
            return Err(bad(
                "an older snapshot format version (6: this build reads version 13, which keeps the wheel history, the filter's start and some learners in another form); take the snapshot again or start afresh",
            ));
        }
        VERSION_5 => {
            return Err(bad(
                "an older snapshot format version (5: this build reads version 13, which keeps the wheel history's stamps in another form); take the snapshot again or start afresh",
            ));
        }
        VERSION_1 | VERSION_2 | VERSION_3 | VERSION_4 => {
            return Err(bad(
                "an older snapshot format version (1 to 4: this build reads version 13, which keeps pending wheel steps, the wheel history and the learners in another form); take the snapshot again or start afresh",
            ));
        }
        _ => return Err(bad("another snapshot format version (this build reads version 13)")),
    };
    if bytes.len() < fixed + 1 {
        return Err(bad("truncated"));
    }
    let id_len = usize::from(bytes[fixed]);
    let body_at = fixed + 1 + id_len + 4;
    if bytes.len() < body_at + 4 {
        return Err(bad("truncated"));
    }
    let mut len = [0; 4];
    len.copy_from_slice(&bytes[body_at - 4..body_at]);
    let body_len = u32::from_le_bytes(len) as usize;
    let end = body_at
        .checked_add(body_len)
        .filter(|&e| e + 4 == bytes.len())
        .ok_or(bad("truncated, or trailing bytes"))?;
    let mut crc = [0; 4];
    crc.copy_from_slice(&bytes[end..end + 4]);
    if u32::from_le_bytes(crc) != crate::calibration::crc32(&bytes[..end]) {
        return Err(bad("damaged (its CRC-32 does not match)"));
    }
    let kind = *FilterKind::ALL.get(usize::from(bytes[6])).ok_or(bad("an unknown filter kind"))?;
    let session = match bytes[5] {
        WHAT_SESSION => true,
        WHAT_FILTER => false,
        _ => return Err(bad("neither a session's nor a filter's")),
    };
    let scalar = match bytes[7] {
        SCALAR_F64 => Scalar::F64,
        SCALAR_F32 => Scalar::F32,
        _ => return Err(bad("an unknown scalar (neither f64 nor f32)")),
    };
    let mut hash = [0; 8];
    hash.copy_from_slice(&bytes[fixed - 8..fixed]);
    let id = core::str::from_utf8(&bytes[fixed + 1..fixed + 1 + id_len])
        .map_err(|_| bad("its vehicle id is not UTF-8"))?;
    let vehicle = crate::VehicleId::new(id).map_err(|_| bad("its vehicle id is too long"))?;
    let features = Some(bytes[8]);
    let header =
        Header { kind, scalar, version, features, session, config_hash: u64::from_le_bytes(hash), vehicle };
    Ok((header, &bytes[body_at..end]))
}

fn kind_index(kind: FilterKind) -> u8 {
    FilterKind::ALL.iter().position(|k| *k == kind).unwrap_or(0) as u8
}

/// A postcard flavor that hashes the bytes instead of storing them (FNV-1a 64).
struct Fnv(u64);
impl postcard::ser_flavors::Flavor for Fnv {
    type Output = u64;
    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        self.0 = (self.0 ^ u64::from(data)).wrapping_mul(0x0000_0100_0000_01b3);
        Ok(())
    }
    fn finalize(self) -> postcard::Result<u64> {
        Ok(self.0)
    }
}

/// `Estimate::state_names` as the index of its model's names.
pub(crate) mod state_names {
    use crate::session::FilterKind;

    pub fn serialize<S: serde::Serializer>(names: &&'static [&'static str], s: S) -> Result<S::Ok, S::Error> {
        let i = FilterKind::ALL
            .iter()
            .position(|k| core::ptr::eq(k.state_names(), *names) || k.state_names() == *names);
        s.serialize_u8(i.map_or(u8::MAX, |i| i as u8))
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<&'static [&'static str], D::Error> {
        let i: u8 = serde::Deserialize::deserialize(d)?;
        Ok(FilterKind::ALL.get(usize::from(i)).map_or(&[], |k| k.state_names()))
    }
}

/// A summary's first refusal: its stamp kept, its reason not (a static text).
pub(crate) mod first_refusal {
    use crate::error::Error;

    #[expect(clippy::ref_option, reason = "serde's `with` hands the field by reference")]
    pub fn serialize<S: serde::Serializer>(first: &Option<(i64, Error)>, s: S) -> Result<S::Ok, S::Error> {
        serde::Serialize::serialize(&first.map(|(t, _)| t), s)
    }

    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<(i64, Error)>, D::Error> {
        let t: Option<i64> = serde::Deserialize::deserialize(d)?;
        Ok(t.map(|t| (t, Error::RefusedBeforeSnapshot)))
    }
}
