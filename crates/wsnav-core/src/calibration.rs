//! A vehicle's calibration: the rear radii and the gyro's scale and bias with their covariances,
//! taken at the end of a drive so that the next drive starts from it (a warm start) instead of
//! calibrating again from nominal values.
//!
//! Plain data, no allocation. [`Calibration::to_bytes`] / [`Calibration::from_bytes`] give a
//! versioned, checksummed 147-byte encoding for firmware flash (version 2, with the effective
//! track; the 131 bytes of version 1, without it, still decode); the optional `serde` feature
//! gives its JSON form (whose `track` may be absent, as in files written before it existed).
//!
//! A warm start does not trust the calibration blindly: its covariance is inflated for the time
//! since it was taken and for what changes between drives (tyre temperature and load, the gyro's
//! turn-on bias), and a calibration whose radii or gyro the new drive's GNSS contradicts is
//! reopened to the cold-start uncertainty and learnt again (see [`crate::filter`]).

use core::fmt;

use crate::error::{Error, Result};

/// A vehicle's identity: up to 32 bytes of UTF-8 (a VIN, a fleet number).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct VehicleId {
    len: u8,
    bytes: [u8; VehicleId::CAPACITY],
}

impl VehicleId {
    /// Longest identity (bytes).
    pub const CAPACITY: usize = 32;
    /// No identity given (the default).
    pub const NONE: Self = Self { len: 0, bytes: [0; Self::CAPACITY] };

    /// The identity `id`; longer than [`VehicleId::CAPACITY`] bytes is an error.
    pub fn new(id: &str) -> Result<Self> {
        let src = id.as_bytes();
        if src.len() > Self::CAPACITY {
            return Err(Error::InvalidConfig { field: "vehicle id", reason: "longer than 32 bytes" });
        }
        let mut bytes = [0; Self::CAPACITY];
        bytes[..src.len()].copy_from_slice(src);
        Ok(Self { len: src.len() as u8, bytes })
    }

    /// The identity as text ("" when none was given).
    pub fn as_str(&self) -> &str {
        core::str::from_utf8(&self.bytes[..usize::from(self.len).min(Self::CAPACITY)]).unwrap_or("")
    }
}

impl fmt::Debug for VehicleId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl fmt::Display for VehicleId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The gyro part of a calibration (paper eq. 38, `r_meas = a r + b`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GyroCalibration {
    /// Scale `a`.
    pub scale: f64,
    /// Bias `b` (rad/s).
    pub bias_radps: f64,
    /// Covariance of the filter's gyro states `[1/a, b/a]` (rad/s for the second).
    pub state_covariance: [[f64; 2]; 2],
}

impl GyroCalibration {
    /// 1-sigmas of the scale `a` and the bias `b` (rad/s), from the covariance of the states
    /// `[u, w] = [1/a, b/a]` to first order: `a = 1/u`, `b = w/u`, so `da/du = -a^2` and
    /// `db/du = -a b`, `db/dw = a`.
    pub fn scale_and_bias_sigmas(&self) -> (f64, f64) {
        let (a, b) = (self.scale, self.bias_radps);
        let p = self.state_covariance;
        let var_a = a * a * a * a * p[0][0];
        let var_b = (b * a) * (b * a) * p[0][0] + a * a * p[1][1] - 2.0 * b * a * a * p[0][1];
        (libm::sqrt(var_a.max(0.0)), libm::sqrt(var_b.max(0.0)))
    }
}

/// The effective rear track of a calibration (wheel-speed and fused filters).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TrackCalibration {
    /// The effective track (m): what the wheel difference's yaw rate divides by (eq. 26).
    pub track_m: f64,
    /// Its variance (m^2).
    pub variance_m2: f64,
}

/// A vehicle's calibration; see the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize))]
pub struct Calibration {
    /// The vehicle it belongs to.
    pub vehicle: VehicleId,
    /// When it was taken (ns, the stamp of the estimate it came from).
    pub stamp_ns: i64,
    /// Right rear effective radius (m).
    pub radius_right_m: f64,
    /// Left rear effective radius (m).
    pub radius_left_m: f64,
    /// Covariance of `[right, left]` (m^2); with one equivalent radius all four entries are its
    /// variance.
    pub radius_covariance_m2: [[f64; 2]; 2],
    /// The gyro's scale and bias, from a gyro filter.
    pub gyro: Option<GyroCalibration>,
    /// The effective track, from a filter that learns it.
    #[cfg_attr(feature = "serde", serde(default))]
    pub track: Option<TrackCalibration>,
}

/// As the derived form, except that a text form (JSON) leaves out a missing track, as the
/// calibration files written before the track was learnt do; a binary form (a snapshot) keeps
/// every field, since it cannot tell a field left out.
#[cfg(feature = "serde")]
impl serde::Serialize for Calibration {
    fn serialize<S: serde::Serializer>(&self, s: S) -> core::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let skip_track = s.is_human_readable() && self.track.is_none();
        let mut st = s.serialize_struct("Calibration", if skip_track { 6 } else { 7 })?;
        st.serialize_field("vehicle", &self.vehicle)?;
        st.serialize_field("stamp_ns", &self.stamp_ns)?;
        st.serialize_field("radius_right_m", &self.radius_right_m)?;
        st.serialize_field("radius_left_m", &self.radius_left_m)?;
        st.serialize_field("radius_covariance_m2", &self.radius_covariance_m2)?;
        st.serialize_field("gyro", &self.gyro)?;
        if skip_track {
            st.skip_field("track")?;
        } else {
            st.serialize_field("track", &self.track)?;
        }
        st.end()
    }
}

/// Encoding magic, then the version.
const MAGIC: &[u8; 4] = b"WSNC";
const VERSION: u8 = 2;
/// Flag bits of the encoding: a gyro part, a track part.
const HAS_GYRO: u8 = 1;
const HAS_TRACK: u8 = 2;

impl Calibration {
    /// Length of [`Calibration::to_bytes`] (version 2).
    pub const ENCODED_LEN: usize = 147;
    /// Length of the version 1 encoding (no track), which [`Calibration::from_bytes`] reads too.
    pub const ENCODED_LEN_V1: usize = 131;

    /// Check that every value is finite and physical; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let radius_ok = |r: f64| r.is_finite() && r > 0.05 && r < 2.0;
        if !radius_ok(self.radius_right_m) || !radius_ok(self.radius_left_m) {
            return Err(Error::InvalidConfig {
                field: "calibration radius",
                reason: "must be in (0.05, 2) m",
            });
        }
        let c = &self.radius_covariance_m2;
        if !(c.iter().flatten().all(|v| v.is_finite()) && c[0][0] >= 0.0 && c[1][1] >= 0.0) {
            return Err(Error::InvalidConfig {
                field: "calibration radius covariance",
                reason: "must be finite with a non-negative diagonal",
            });
        }
        if let Some(g) = &self.gyro {
            let c = &g.state_covariance;
            if !(g.scale.is_finite()
                && (0.5..=2.0).contains(&g.scale)
                && g.bias_radps.is_finite()
                && g.bias_radps.abs() < 1.0)
            {
                return Err(Error::InvalidConfig {
                    field: "calibration gyro",
                    reason: "scale must be in 0.5..2 and bias within 1 rad/s",
                });
            }
            if !(c.iter().flatten().all(|v| v.is_finite()) && c[0][0] >= 0.0 && c[1][1] >= 0.0) {
                return Err(Error::InvalidConfig {
                    field: "calibration gyro covariance",
                    reason: "must be finite with a non-negative diagonal",
                });
            }
        }
        if let Some(t) = &self.track
            && !(t.track_m.is_finite() && t.track_m > 0.1 && t.track_m < 10.0 && t.variance_m2 >= 0.0)
        {
            return Err(Error::InvalidConfig {
                field: "calibration track",
                reason: "must be in (0.1, 10) m with a non-negative variance",
            });
        }
        Ok(())
    }

    /// The versioned byte encoding: magic `WSNC`, version (2), flags (bit 0 a gyro part, bit 1
    /// a track part), the vehicle id, every value little-endian (radii, gyro, track: absent
    /// parts as NaN), and a CRC-32 of all that.
    pub fn to_bytes(&self) -> [u8; Self::ENCODED_LEN] {
        let mut out = [0u8; Self::ENCODED_LEN];
        let mut w = Writer { out: &mut out, at: 0 };
        w.bytes(MAGIC);
        let flags =
            if self.gyro.is_some() { HAS_GYRO } else { 0 } | if self.track.is_some() { HAS_TRACK } else { 0 };
        w.bytes(&[VERSION, flags, self.vehicle.len]);
        w.bytes(&self.vehicle.bytes);
        w.bytes(&self.stamp_ns.to_le_bytes());
        let c = &self.radius_covariance_m2;
        for v in [self.radius_right_m, self.radius_left_m, c[0][0], c[0][1], c[1][1]] {
            w.bytes(&v.to_le_bytes());
        }
        let g = self.gyro.unwrap_or(GyroCalibration {
            scale: f64::NAN,
            bias_radps: f64::NAN,
            state_covariance: [[f64::NAN; 2]; 2],
        });
        let c = &g.state_covariance;
        for v in [g.scale, g.bias_radps, c[0][0], c[0][1], c[1][1]] {
            w.bytes(&v.to_le_bytes());
        }
        let t = self.track.unwrap_or(TrackCalibration { track_m: f64::NAN, variance_m2: f64::NAN });
        for v in [t.track_m, t.variance_m2] {
            w.bytes(&v.to_le_bytes());
        }
        let crc = crc32(&w.out[..w.at]);
        w.bytes(&crc.to_le_bytes());
        out
    }

    /// Decode [`Calibration::to_bytes`] (version 2) or a version 1 encoding (no track): a wrong
    /// length, magic, version or checksum, or values out of range, is an error that says which.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let bad = |reason| Error::InvalidConfig { field: "calibration bytes", reason };
        if bytes.len() < 5 || &bytes[..4] != MAGIC {
            return Err(bad("no WSNC magic"));
        }
        let length = match bytes[4] {
            1 => Self::ENCODED_LEN_V1,
            VERSION => Self::ENCODED_LEN,
            _ => return Err(bad("unknown version")),
        };
        if bytes.len() != length {
            return Err(bad(if length == Self::ENCODED_LEN {
                "not 147 bytes long (version 2)"
            } else {
                "not 131 bytes long (version 1)"
            }));
        }
        let (body, crc) = bytes.split_at(length - 4);
        if crc32(body).to_le_bytes() != crc {
            return Err(bad("checksum mismatch"));
        }
        let id_len = usize::from(bytes[6]);
        let mut r = Reader { bytes, at: 7 };
        let id = r.take::<32>();
        let vehicle = core::str::from_utf8(&id[..id_len.min(32)])
            .map_err(|_| bad("vehicle id is not UTF-8"))
            .and_then(VehicleId::new)?;
        let stamp_ns = i64::from_le_bytes(r.take::<8>());
        let mut f = || f64::from_le_bytes(r.take::<8>());
        let (radius_right_m, radius_left_m, rr, rl, ll) = (f(), f(), f(), f(), f());
        let (scale, bias_radps, ss, sb, bb) = (f(), f(), f(), f(), f());
        let gyro = (bytes[5] & HAS_GYRO != 0).then_some(GyroCalibration {
            scale,
            bias_radps,
            state_covariance: [[ss, sb], [sb, bb]],
        });
        let track = if length == Self::ENCODED_LEN {
            let (track_m, variance_m2) = (f(), f());
            (bytes[5] & HAS_TRACK != 0).then_some(TrackCalibration { track_m, variance_m2 })
        } else {
            None
        };
        let calibration = Self {
            vehicle,
            stamp_ns,
            radius_right_m,
            radius_left_m,
            radius_covariance_m2: [[rr, rl], [rl, ll]],
            gyro,
            track,
        };
        calibration.validate()?;
        Ok(calibration)
    }
}

struct Writer<'a> {
    out: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.out[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    /// The next `K` bytes; callers have checked the total length.
    fn take<const K: usize>(&mut self) -> [u8; K] {
        let mut out = [0; K];
        out.copy_from_slice(&self.bytes[self.at..self.at + K]);
        self.at += K;
        out
    }
}

/// CRC-32 (IEEE 802.3, reflected, as zlib), bitwise: no table, no allocation (the firmware's
/// form: a few bytes of code).
#[cfg(not(feature = "std"))]
pub(crate) fn crc32(data: &[u8]) -> u32 {
    crc32_bitwise(data)
}

#[cfg_attr(feature = "std", allow(dead_code))]
fn crc32_bitwise(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = crc32_bit(crc);
        }
    }
    !crc
}

/// One bit of the reflected CRC-32 (polynomial 0xEDB88320): the step both forms are made of.
const fn crc32_bit(crc: u32) -> u32 {
    if crc & 1 == 1 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 }
}

/// CRC-32 (IEEE 802.3, reflected, as zlib) eight bytes a step ("slicing by 8", from tables
/// made at compile time: 8 KiB, `std` builds only; the firmware keeps the bitwise loop): ~10x
/// the bitwise loop's speed, which a service restoring and snapshotting a session every batch
/// (~10 KiB each way, the CRC checked twice on a restore) notices. The same value.
#[cfg(feature = "std")]
pub(crate) fn crc32(data: &[u8]) -> u32 {
    let t = &CRC32_SLICES;
    let mut crc = !0u32;
    let mut chunks = data.chunks_exact(8);
    for c in &mut chunks {
        let lo = crc ^ u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        let hi = u32::from_le_bytes([c[4], c[5], c[6], c[7]]);
        crc = t[7][(lo & 0xFF) as usize]
            ^ t[6][((lo >> 8) & 0xFF) as usize]
            ^ t[5][((lo >> 16) & 0xFF) as usize]
            ^ t[4][(lo >> 24) as usize]
            ^ t[3][(hi & 0xFF) as usize]
            ^ t[2][((hi >> 8) & 0xFF) as usize]
            ^ t[1][((hi >> 16) & 0xFF) as usize]
            ^ t[0][(hi >> 24) as usize];
    }
    for &b in chunks.remainder() {
        crc = (crc >> 8) ^ t[0][((crc ^ u32::from(b)) & 0xFF) as usize];
    }
    !crc
}

/// `[0]`: the CRC-32 of each byte value (eight bitwise steps from it); `[k]`: of the byte
/// followed by k zero bytes.
#[cfg(feature = "std")]
static CRC32_SLICES: [[u32; 256]; 8] = {
    let mut t = [[0u32; 256]; 8];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = crc32_bit(c);
            k += 1;
        }
        t[0][i] = c;
        i += 1;
    }
    let mut k = 1;
    while k < 8 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev >> 8) ^ t[0][(prev & 0xFF) as usize];
            i += 1;
        }
        k += 1;
    }
    t
};

/// A vehicle id as its text.
#[cfg(feature = "serde")]
impl serde::Serialize for VehicleId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> core::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

#[cfg(feature = "serde")]
impl<'de> serde::Deserialize<'de> for VehicleId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> core::result::Result<VehicleId, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = VehicleId;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str("a vehicle id of at most 32 bytes")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> core::result::Result<VehicleId, E> {
                VehicleId::new(v).map_err(E::custom)
            }
        }
        d.deserialize_str(Visitor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table's CRC (std builds) equals the bitwise definition on every length and byte value.
    #[test]
    fn crc32_by_table_is_the_bitwise_crc32() {
        // zlib's check value (both forms share one step: this pins the step itself).
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32_bitwise(b"123456789"), 0xCBF4_3926);
        let data: [u8; 600] = core::array::from_fn(|i| (i * 7 + i / 256) as u8);
        for n in 0..data.len() {
            assert_eq!(crc32(&data[..n]), crc32_bitwise(&data[..n]), "{n} bytes");
        }
    }

    #[test]
    fn gyro_sigmas_are_the_states_covariance_carried_through_a_and_b() {
        // u = 1/a, w = b/a with a correlated covariance: the first-order sigmas equal J P J^T
        // with the Jacobian of (a, b) = (1/u, w/u) taken by central differences.
        let (u, w) = (1.0 / 1.02, 0.003 / 1.02);
        let p = [[4e-6, -1e-8], [-1e-8, 9e-10]];
        let g = GyroCalibration { scale: 1.0 / u, bias_radps: w / u, state_covariance: p };
        let h = 1e-7;
        let ab = |u: f64, w: f64| [1.0 / u, w / u];
        let (up, um, wp, wm) = (ab(u + h, w), ab(u - h, w), ab(u, w + h), ab(u, w - h));
        let jac = |k: usize| [(up[k] - um[k]) / (2.0 * h), (wp[k] - wm[k]) / (2.0 * h)];
        let var = |j: [f64; 2]| j[0] * j[0] * p[0][0] + 2.0 * j[0] * j[1] * p[0][1] + j[1] * j[1] * p[1][1];
        let (sa, sb) = g.scale_and_bias_sigmas();
        assert!((sa - libm::sqrt(var(jac(0)))).abs() < 1e-9 * sa, "{sa}");
        assert!((sb - libm::sqrt(var(jac(1)))).abs() < 1e-6 * sb, "{sb}");
    }

    fn sample() -> Calibration {
        Calibration {
            vehicle: VehicleId::new("RAV4-b0c9d2329ad1606b").unwrap(),
            stamp_ns: 1_533_226_488_228_994_000,
            radius_right_m: 0.3162,
            radius_left_m: 0.3150,
            radius_covariance_m2: [[4e-8, 3.9e-8], [3.9e-8, 4e-8]],
            gyro: Some(GyroCalibration {
                scale: 1.01,
                bias_radps: 0.004,
                state_covariance: [[1e-6, 1e-9], [1e-9, 1e-8]],
            }),
            track: Some(TrackCalibration { track_m: 1.5731, variance_m2: 4e-6 }),
        }
    }

    #[test]
    fn bytes_round_trip_exactly() {
        let c = sample();
        assert_eq!(Calibration::from_bytes(&c.to_bytes()).unwrap(), c);
        let no_gyro = Calibration { gyro: None, vehicle: VehicleId::default(), ..c };
        assert_eq!(Calibration::from_bytes(&no_gyro.to_bytes()).unwrap(), no_gyro);
        let no_track = Calibration { track: None, ..c };
        assert_eq!(Calibration::from_bytes(&no_track.to_bytes()).unwrap(), no_track);
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926); // the standard check value
    }

    #[test]
    fn version_1_bytes_still_decode_without_a_track() {
        // Version 1: the same layout without the track's 16 bytes (what firmware flashed before).
        let c = Calibration { track: None, ..sample() };
        let v2 = c.to_bytes();
        let mut v1 = [0u8; Calibration::ENCODED_LEN_V1];
        v1[..Calibration::ENCODED_LEN_V1 - 4].copy_from_slice(&v2[..Calibration::ENCODED_LEN_V1 - 4]);
        v1[4] = 1;
        let crc = crc32(&v1[..Calibration::ENCODED_LEN_V1 - 4]);
        v1[Calibration::ENCODED_LEN_V1 - 4..].copy_from_slice(&crc.to_le_bytes());
        assert_eq!(Calibration::from_bytes(&v1).unwrap(), c);
        // A version 1 header on version 2 bytes (or the other way round) is refused, not misread.
        let mut wrong = v2;
        wrong[4] = 1;
        assert!(Calibration::from_bytes(&wrong).is_err());
        let mut wrong = v1;
        wrong[4] = 2;
        assert!(Calibration::from_bytes(&wrong).is_err());
    }

    #[test]
    fn damaged_bytes_are_errors_that_say_why() {
        let good = sample().to_bytes();
        let reason = |b: &[u8]| match Calibration::from_bytes(b) {
            Err(Error::InvalidConfig { reason, .. }) => reason,
            other => panic!("{other:?}"),
        };
        assert_eq!(reason(&good[..100]), "not 147 bytes long (version 2)");
        assert_eq!(reason(&good[..3]), "no WSNC magic");
        let mut b = good;
        b[0] = b'X';
        assert_eq!(reason(&b), "no WSNC magic");
        let mut b = good;
        b[4] = 9;
        assert_eq!(reason(&b), "unknown version");
        for i in 5..Calibration::ENCODED_LEN {
            let mut b = good;
            b[i] ^= 0x10;
            assert!(Calibration::from_bytes(&b).is_err(), "byte {i}");
        }
    }

    #[test]
    fn vehicle_ids_are_bounded() {
        assert_eq!(VehicleId::new("fleet-17").unwrap().as_str(), "fleet-17");
        assert!(VehicleId::new("0123456789abcdef0123456789abcdef!").is_err());
    }
}
