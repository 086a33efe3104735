//! CAN frames to the core's measurements through a DBC: the `[can]` mapping of the
//! configuration (which signals are the rear wheel speeds and the optional yaw rate), resolved
//! against a DBC file (parsed by the `can-dbc` crate) into a [`CanDecoder`], sans IO.
//!
//! Signals are decoded as the DBC says: Intel (`@1`, little endian, start bit = least significant
//! bit) or Motorola (`@0`, big endian, start bit = most significant bit in the DBC's sawtooth
//! numbering) byte order; unsigned (`+`) or two's-complement signed (`-`); IEEE float and double
//! where `SIG_VALTYPE_` says so; then `physical = raw * factor + offset`. Standard (11-bit) and
//! extended (29-bit) identifiers are told apart as the DBC does (bit 31 of a `BO_` id marks an
//! extended one). A frame shorter than its DBC length is a [`CanError::ShortFrame`] (counted
//! and skipped by the readers, never a panic).
//!
//! Units come from the DBC unit strings: wheel speeds over ground in `km/h`, `kph`, `m/s` or
//! `mph` become [`WheelSample::Speeds`] (m/s); wheel rates in `rpm`, `rad/s` or `deg/s` become
//! [`WheelSample::Rates`] (rad/s); the yaw rate in `deg/s` or `rad/s` becomes
//! [`Measurement::Gyro`] (rad/s, counter-clockwise positive after `yaw_rate_sign`). Any other
//! unit is an error naming it, unless `[can] speed_unit` (or `yaw_rate_unit`) says what it is.
//!
//! When the two wheels are in different messages, a wheel sample is made at each frame of the
//! right wheel's message with the latest left wheel value.

use core::fmt;
use std::path::{Path, PathBuf};

use can_dbc::{ByteOrder, Dbc, MessageId, MultiplexIndicator, SignalExtendedValueType, ValueType};
use wsnav_core::measurement::{Measurement, WheelSample};

use crate::Error;

/// Bit 31 of a CAN identifier as the DBC, SocketCAN and this module write it: an extended
/// (29-bit) frame.
pub const EXTENDED_FLAG: u32 = 1 << 31;

/// The `[can]` table of the configuration, as written (resolved against the DBC by
/// [`CanDecoder::new`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CanConfig {
    /// The DBC file (a relative path in a config file is taken relative to that file).
    pub dbc: PathBuf,
    /// The candump interface (`can0`), or the MCAP topic of `can_msgs/msg/Frame`; `None`: the
    /// one interface or channel that carries the mapped frames.
    pub bus: Option<String>,
    /// Rear-left wheel signal, `MESSAGE.SIGNAL`.
    pub rear_left: String,
    /// Rear-right wheel signal, `MESSAGE.SIGNAL`.
    pub rear_right: String,
    /// The car's yaw-rate signal, `MESSAGE.SIGNAL`, used as the gyro.
    pub yaw_rate: Option<String>,
    /// True when the yaw-rate signal is positive turning right (`yaw_rate_sign = -1.0`).
    pub yaw_rate_negate: bool,
    /// The wheel signals' unit when the DBC's is missing or unknown (`km/h`, `m/s`, `rpm`, ...).
    pub speed_unit: Option<String>,
    /// The yaw-rate signal's unit when the DBC's is missing or unknown (`deg/s`, `rad/s`).
    pub yaw_rate_unit: Option<String>,
    /// Take a frame shorter than its DBC length as if padded with zero bytes, instead of
    /// skipping it (for logs that lost trailing zero bytes, as numpy `S8` arrays do).
    pub pad_short_frames: bool,
}

/// Why one CAN frame gave no measurement (recoverable: the reader counts and skips it).
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CanError {
    /// The frame has fewer data bytes than the DBC says the message has.
    ShortFrame {
        /// The message name.
        message: String,
        /// The frame's identifier (bit 31 set for an extended one).
        id: u32,
        /// Data bytes in the frame.
        len: usize,
        /// Data bytes the DBC gives the message.
        dbc_len: usize,
    },
    /// A line of a candump log that is not `(seconds) interface ID#DATA`.
    BadLine {
        /// Line number (1-based).
        line: u64,
        /// What is wrong.
        what: String,
    },
    /// A CAN FD frame (`ID##...` in candump) with the identifier of a mapped classic-CAN
    /// message (8 data bytes or fewer in the DBC): another message on another bus sharing the
    /// identifier, not decoded as this one.
    FdFrame {
        /// The message name.
        message: String,
        /// The frame's identifier.
        id: u32,
        /// Data bytes in the frame.
        len: usize,
    },
    /// A `can_msgs/msg/Frame` whose `dlc` exceeds its 8 data bytes, or an error/remote frame
    /// with a mapped identifier.
    BadFrame {
        /// The frame's identifier.
        id: u32,
        /// What is wrong.
        what: String,
    },
}

impl CanError {
    /// A short name for the reason, for counting skips by reason.
    pub fn summary(&self) -> &'static str {
        match self {
            Self::ShortFrame { .. } => "CAN frame shorter than its DBC length",
            Self::BadLine { .. } => "broken candump line",
            Self::FdFrame { .. } => "CAN FD frame on a classic-CAN message",
            Self::BadFrame { .. } => "bad CAN frame",
        }
    }
}

impl fmt::Display for CanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ShortFrame { message, id, len, dbc_len } => write!(
                f,
                "CAN frame {} ({message}) has {len} data bytes, the DBC says {dbc_len}",
                format_id(*id)
            ),
            Self::BadLine { line, what } => write!(f, "line {line}: {what}"),
            Self::FdFrame { message, id, len } => write!(
                f,
                "CAN frame {} is a CAN FD frame ({len} data bytes) but {message} is a classic-CAN message in the DBC: \
                 not decoded as it (another bus's frame with the same identifier?)",
                format_id(*id)
            ),
            Self::BadFrame { id, what } => write!(f, "CAN frame {}: {what}", format_id(*id)),
        }
    }
}

impl std::error::Error for CanError {}

/// An identifier as candump writes it: 3 hex digits, or 8 for an extended one.
pub fn format_id(id: u32) -> String {
    if id & EXTENDED_FLAG != 0 { format!("{:08X}", id & 0x1FFF_FFFF) } else { format!("{id:03X}") }
}

/// What a wheel signal's value is.
#[derive(Clone, Copy, Debug, PartialEq)]
enum WheelUnit {
    /// Speed over ground; multiply by this for m/s.
    Speed(f64),
    /// Angular rate; multiply by this for rad/s.
    Rate(f64),
}

/// A unit string of a wheel signal, case and blanks ignored.
fn wheel_unit(unit: &str) -> Option<WheelUnit> {
    let u: String = unit.chars().filter(|c| !c.is_whitespace()).collect::<String>().to_ascii_lowercase();
    Some(match u.as_str() {
        "km/h" | "kph" | "kmh" | "km/hr" => WheelUnit::Speed(1.0 / 3.6),
        "m/s" | "mps" => WheelUnit::Speed(1.0),
        "mph" => WheelUnit::Speed(0.447_04),
        "rpm" | "1/min" | "rev/min" => WheelUnit::Rate(core::f64::consts::TAU / 60.0),
        "rad/s" | "radps" => WheelUnit::Rate(1.0),
        "deg/s" | "°/s" | "degps" => WheelUnit::Rate(core::f64::consts::PI / 180.0),
        _ => return None,
    })
}

/// The factor to rad/s of a yaw-rate unit string.
fn yaw_unit(unit: &str) -> Option<f64> {
    let u: String = unit.chars().filter(|c| !c.is_whitespace()).collect::<String>().to_ascii_lowercase();
    match u.as_str() {
        "rad/s" | "radps" => Some(1.0),
        "deg/s" | "°/s" | "degps" => Some(core::f64::consts::PI / 180.0),
        _ => None,
    }
}

/// One signal's layout and scaling, taken from the DBC.
#[derive(Clone, Debug, PartialEq)]
pub struct SignalLayout {
    /// Start bit, in the DBC's numbering.
    pub start_bit: u32,
    /// Size in bits (1..=64).
    pub size: u32,
    /// Intel (little endian) when true, Motorola (big endian) when false.
    pub little_endian: bool,
    /// Two's-complement signed.
    pub signed: bool,
    /// IEEE float (32 bits) or double (64 bits) instead of an integer.
    pub float: bool,
    /// Physical = raw * factor + offset.
    pub factor: f64,
    /// Physical = raw * factor + offset.
    pub offset: f64,
}

impl SignalLayout {
    /// The raw bits of the signal in `data`, least significant bit first in the result, or
    /// `None` when the signal does not lie within `data`.
    pub fn raw_bits(&self, data: &[u8]) -> Option<u64> {
        let mut value = 0u64;
        if self.little_endian {
            for i in 0..self.size {
                let pos = self.start_bit + i;
                let byte = *data.get((pos / 8) as usize)?;
                value |= u64::from((byte >> (pos % 8)) & 1) << i;
            }
        } else {
            // Most significant bit first, walking the sawtooth: down a byte's bits 7..0, then
            // on to bit 7 of the next byte.
            let (mut byte, mut bit) = (self.start_bit / 8, self.start_bit % 8);
            for _ in 0..self.size {
                let b = *data.get(byte as usize)?;
                value = (value << 1) | u64::from((b >> bit) & 1);
                if bit == 0 {
                    byte += 1;
                    bit = 7;
                } else {
                    bit -= 1;
                }
            }
        }
        Some(value)
    }

    /// The physical value of the signal in `data` (raw * factor + offset), or `None` when it
    /// does not lie within `data`.
    pub fn decode(&self, data: &[u8]) -> Option<f64> {
        let bits = self.raw_bits(data)?;
        let raw = if self.float {
            if self.size == 32 { f64::from(f32::from_bits(bits as u32)) } else { f64::from_bits(bits) }
        } else if self.signed && self.size < 64 && bits >> (self.size - 1) & 1 == 1 {
            // Sign-extend the two's-complement value.
            (bits | (u64::MAX << self.size)) as i64 as f64
        } else if self.signed {
            bits as i64 as f64
        } else {
            bits as f64
        };
        Some(raw * self.factor + self.offset)
    }
}

/// A mapped signal: its message, layout and unit conversion.
#[derive(Clone, Debug, PartialEq)]
struct Mapped {
    /// `MESSAGE.SIGNAL` as configured.
    name: String,
    /// Frame identifier (bit 31 set when extended).
    id: u32,
    message: String,
    dbc_len: usize,
    layout: SignalLayout,
}

/// The configured signals resolved against a DBC; decodes frames into measurements.
#[derive(Clone, Debug, PartialEq)]
pub struct CanDecoder {
    left: Mapped,
    right: Mapped,
    left_unit: WheelUnit,
    right_unit: WheelUnit,
    yaw: Option<(Mapped, f64)>,
    /// The latest left wheel value, when the wheels are in different messages.
    latest_left: Option<f64>,
    /// Where the DBC came from, for messages.
    dbc_file: PathBuf,
    pad_short_frames: bool,
}

fn dbc_err(file: &Path, what: String) -> Error {
    Error::Dbc { file: file.to_path_buf(), what }
}

/// Read and parse a DBC file (UTF-8, or a single-byte encoding read as Latin-1).
pub fn read_dbc(path: &Path) -> Result<Dbc, Error> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        file: path.to_path_buf(),
        action: "read",
        source,
    })?;
    let text =
        String::from_utf8(bytes).unwrap_or_else(|e| e.into_bytes().iter().map(|&b| char::from(b)).collect());
    Dbc::try_from(text.as_str()).map_err(|e| dbc_err(path, format!("cannot parse the DBC: {e}")))
}

impl CanDecoder {
    /// Read the DBC named by `config` and resolve the configured signals in it.
    ///
    /// Errors ([`Error::Dbc`]): the DBC does not parse; a configured `MESSAGE.SIGNAL` is not in
    /// it (the error lists the message's signals, or says the message is missing); a signal is
    /// multiplexed or wider than 64 bits; a unit is unknown and not given in the config.
    pub fn new(config: &CanConfig) -> Result<Self, Error> {
        let dbc = read_dbc(&config.dbc)?;
        Self::from_dbc(&dbc, config)
    }

    /// Resolve the configured signals in an already-parsed DBC (`config.dbc` only names it).
    pub fn from_dbc(dbc: &Dbc, config: &CanConfig) -> Result<Self, Error> {
        let file = config.dbc.as_path();
        let left = resolve(dbc, file, "rear_left", &config.rear_left)?;
        let right = resolve(dbc, file, "rear_right", &config.rear_right)?;
        let wheel = |m: &Mapped, unit: &str| -> Result<WheelUnit, Error> {
            let given = config.speed_unit.as_deref();
            match given {
                Some(u) => wheel_unit(u).ok_or_else(|| {
                    dbc_err(file, format!("[can] speed_unit \"{u}\" is not one of km/h, kph, m/s, mph, rpm, rad/s, deg/s"))
                }),
                None => wheel_unit(unit).ok_or_else(|| {
                    dbc_err(
                        file,
                        format!(
                            "signal {} has unit \"{unit}\", which is not a wheel speed (km/h, kph, m/s, mph) or rate (rpm, rad/s, deg/s); set [can] speed_unit",
                            m.name
                        ),
                    )
                }),
            }
        };
        let left_unit = wheel(&left, &signal_unit(dbc, &left))?;
        let right_unit = wheel(&right, &signal_unit(dbc, &right))?;
        if matches!(left_unit, WheelUnit::Speed(_)) != matches!(right_unit, WheelUnit::Speed(_)) {
            return Err(dbc_err(file, "the rear wheel signals must both be speeds or both be rates".into()));
        }
        let yaw = match &config.yaw_rate {
            None => None,
            Some(name) => {
                let m = resolve(dbc, file, "yaw_rate", name)?;
                let unit = signal_unit(dbc, &m);
                let factor = match config.yaw_rate_unit.as_deref() {
                    Some(u) => yaw_unit(u).ok_or_else(|| {
                        dbc_err(file, format!("[can] yaw_rate_unit \"{u}\" is not one of deg/s, rad/s"))
                    })?,
                    None => yaw_unit(&unit).ok_or_else(|| {
                        dbc_err(
                            file,
                            format!(
                                "signal {name} has unit \"{unit}\", which is not a yaw rate (deg/s, rad/s); set [can] yaw_rate_unit"
                            ),
                        )
                    })?,
                };
                Some((m, if config.yaw_rate_negate { -factor } else { factor }))
            }
        };
        Ok(Self {
            left,
            right,
            left_unit,
            right_unit,
            yaw,
            latest_left: None,
            dbc_file: file.to_path_buf(),
            pad_short_frames: config.pad_short_frames,
        })
    }

    /// The DBC file.
    pub fn dbc_file(&self) -> &Path {
        &self.dbc_file
    }

    /// The frame identifiers this decoder reads (bit 31 set for extended ones).
    pub fn ids(&self) -> Vec<u32> {
        let mut ids = vec![self.left.id, self.right.id];
        ids.extend(self.yaw.as_ref().map(|(m, _)| m.id));
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// True when frames with identifier `id` feed a measurement.
    pub fn wants(&self, id: u32) -> bool {
        id == self.left.id || id == self.right.id || self.yaw.as_ref().is_some_and(|(m, _)| m.id == id)
    }

    /// The mapped message of identifier `id` when the DBC makes it classic CAN (8 data bytes or
    /// fewer): a CAN FD frame with that identifier is not it.
    pub fn classic_message(&self, id: u32) -> Option<&str> {
        [&self.left, &self.right]
            .into_iter()
            .chain(self.yaw.as_ref().map(|(m, _)| m))
            .find(|m| m.id == id && m.dbc_len <= 8)
            .map(|m| m.message.as_str())
    }

    /// True when the yaw rate is mapped.
    pub fn has_yaw_rate(&self) -> bool {
        self.yaw.is_some()
    }

    /// The message names: (wheels message, yaw-rate message).
    pub fn message_names(&self) -> (&str, Option<&str>) {
        (&self.right.message, self.yaw.as_ref().map(|(m, _)| m.message.as_str()))
    }

    /// Decode one frame: up to two measurements (a wheel sample and a yaw rate, when both are in
    /// the message); none for frames this decoder does not read. `id` carries bit 31 for an
    /// extended frame.
    pub fn decode(&mut self, id: u32, data: &[u8]) -> Result<[Option<Measurement>; 2], CanError> {
        let mut out = [None, None];
        if !self.wants(id) {
            return Ok(out);
        }
        let short = |m: &Mapped| CanError::ShortFrame {
            message: m.message.clone(),
            id,
            len: data.len(),
            dbc_len: m.dbc_len,
        };
        let need = [&self.left, &self.right]
            .into_iter()
            .chain(self.yaw.as_ref().map(|(m, _)| m))
            .filter(|m| m.id == id)
            .max_by_key(|m| m.dbc_len);
        let Some(need) = need else { return Ok(out) };
        let mut padded = [0u8; 64];
        let data = if data.len() >= need.dbc_len {
            data
        } else if self.pad_short_frames && need.dbc_len <= padded.len() {
            padded[..data.len()].copy_from_slice(data);
            &padded[..need.dbc_len]
        } else {
            return Err(short(need));
        };
        let value = |m: &Mapped| m.layout.decode(data).ok_or_else(|| short(m));
        if id == self.left.id && self.left.id != self.right.id {
            self.latest_left = Some(value(&self.left)?);
        }
        if id == self.right.id {
            let left = if self.left.id == id { Some(value(&self.left)?) } else { self.latest_left };
            let right = value(&self.right)?;
            if let Some(left) = left {
                let sample = match (self.left_unit, self.right_unit) {
                    (WheelUnit::Speed(a), WheelUnit::Speed(b)) => {
                        WheelSample::Speeds { left_mps: left * a, right_mps: right * b }
                    }
                    (WheelUnit::Rate(a), WheelUnit::Rate(b)) => {
                        WheelSample::Rates { left_radps: left * a, right_radps: right * b }
                    }
                    // Refused at construction.
                    _ => return Ok(out),
                };
                out[0] = Some(Measurement::Wheels(sample));
            }
        }
        if let Some((m, factor)) = &self.yaw
            && m.id == id
        {
            out[1] = Some(Measurement::Gyro { yaw_rate_radps: value(m)? * factor });
        }
        Ok(out)
    }
}

fn signal_unit(dbc: &Dbc, m: &Mapped) -> String {
    let (message, signal) = m.name.split_once('.').unwrap_or(("", ""));
    dbc.messages
        .iter()
        .find(|x| x.name == message)
        .and_then(|x| x.signals.iter().find(|s| s.name == signal))
        .map(|s| s.unit.clone())
        .unwrap_or_default()
}

/// Find `MESSAGE.SIGNAL` in the DBC.
fn resolve(dbc: &Dbc, file: &Path, key: &str, name: &str) -> Result<Mapped, Error> {
    let Some((message_name, signal_name)) = name.split_once('.') else {
        return Err(dbc_err(file, format!("[can] {key} = \"{name}\" must be MESSAGE.SIGNAL")));
    };
    let Some(message) = dbc.messages.iter().find(|m| m.name == message_name) else {
        let mut names: Vec<&str> = dbc.messages.iter().map(|m| m.name.as_str()).collect();
        names.sort_unstable();
        let shown = names.iter().take(40).copied().collect::<Vec<_>>().join(", ");
        return Err(dbc_err(
            file,
            format!("[can] {key}: message {message_name} is not in the DBC (messages: {shown})"),
        ));
    };
    let Some(signal) = message.signals.iter().find(|s| s.name == signal_name) else {
        let names: Vec<&str> = message.signals.iter().map(|s| s.name.as_str()).collect();
        return Err(dbc_err(
            file,
            format!(
                "[can] {key}: message {message_name} has no signal {signal_name} (signals: {})",
                names.join(", ")
            ),
        ));
    };
    if !matches!(signal.multiplexer_indicator, MultiplexIndicator::Plain) {
        return Err(dbc_err(
            file,
            format!("[can] {key}: signal {name} is multiplexed, which wsnav does not decode"),
        ));
    }
    let float = match dbc.extended_value_type_for_signal(message.id, signal_name) {
        Some(SignalExtendedValueType::IEEEfloat32Bit) if signal.size == 32 => true,
        Some(SignalExtendedValueType::IEEEdouble64bit) if signal.size == 64 => true,
        Some(SignalExtendedValueType::IEEEfloat32Bit | SignalExtendedValueType::IEEEdouble64bit) => {
            return Err(dbc_err(file, format!("[can] {key}: float signal {name} has {} bits", signal.size)));
        }
        _ => false,
    };
    if signal.size == 0 || signal.size > 64 {
        return Err(dbc_err(
            file,
            format!("[can] {key}: signal {name} has {} bits (1 to 64 are decoded)", signal.size),
        ));
    }
    let id = match message.id {
        MessageId::Standard(id) => u32::from(id),
        MessageId::Extended(id) => id | EXTENDED_FLAG,
    };
    Ok(Mapped {
        name: name.to_owned(),
        id,
        message: message.name.clone(),
        dbc_len: usize::try_from(message.size).unwrap_or(usize::MAX),
        layout: SignalLayout {
            start_bit: signal.start_bit as u32,
            size: signal.size as u32,
            little_endian: signal.byte_order == ByteOrder::LittleEndian,
            signed: signal.value_type == ValueType::Signed,
            float,
            factor: signal.factor,
            offset: signal.offset,
        },
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // decoded values are exact multiples of their factors
mod tests {
    use super::*;

    const DBC: &str = r#"VERSION ""

BS_:

BU_: XXX

BO_ 170 WHEEL_SPEEDS: 8 XXX
 SG_ WHEEL_SPEED_RR : 38|15@0+ (0.01,-67.67) [0|0] "km/h" XXX
 SG_ WHEEL_SPEED_RL : 54|15@0+ (0.01,-67.67) [0|0] "km/h" XXX

BO_ 36 KINEMATICS: 8 XXX
 SG_ YAW_RATE : 1|10@0+ (0.244,-125) [0|65535] "deg/s" XXX

BO_ 2566844693 EXT_WHEELS: 8 XXX
 SG_ RL : 0|16@1- (0.1,0) [0|0] "rpm" XXX
 SG_ RR : 16|16@1- (0.1,0) [0|0] "rpm" XXX
 SG_ ODD : 32|8@1+ (1,0) [0|0] "furlong/fortnight" XXX

BO_ 300 LEFT_ONLY: 4 XXX
 SG_ L : 7|16@0- (0.5,1) [0|0] "m/s" XXX

BO_ 301 RIGHT_ONLY: 2 XXX
 SG_ R : 0|16@1+ (0.5,1) [0|0] "m/s" XXX
"#;

    fn config(left: &str, right: &str) -> CanConfig {
        CanConfig {
            dbc: "test.dbc".into(),
            bus: None,
            rear_left: left.into(),
            rear_right: right.into(),
            yaw_rate: None,
            yaw_rate_negate: false,
            speed_unit: None,
            yaw_rate_unit: None,
            pad_short_frames: false,
        }
    }

    fn decoder(c: &CanConfig) -> Result<CanDecoder, Error> {
        CanDecoder::from_dbc(&Dbc::try_from(DBC).unwrap(), c)
    }

    #[test]
    fn intel_layout_reads_lsb_first() {
        let l = SignalLayout {
            start_bit: 4,
            size: 12,
            little_endian: true,
            signed: false,
            float: false,
            factor: 1.0,
            offset: 0.0,
        };
        // bits 4..16 of 0xABCD (little endian bytes CD AB): 0xABC
        assert_eq!(l.raw_bits(&[0xCD, 0xAB]), Some(0xABC));
        assert_eq!(l.raw_bits(&[0xCD]), None);
        let s = SignalLayout { signed: true, ..l };
        assert_eq!(s.decode(&[0xCD, 0xAB]), Some(f64::from(0xABC_i32 - 0x1000)));
    }

    #[test]
    fn motorola_layout_reads_the_sawtooth() {
        // Start bit 7 (MSB of byte 0), 16 bits: bytes 0 and 1 big endian.
        let l = SignalLayout {
            start_bit: 7,
            size: 16,
            little_endian: false,
            signed: false,
            float: false,
            factor: 1.0,
            offset: 0.0,
        };
        assert_eq!(l.raw_bits(&[0x12, 0x34]), Some(0x1234));
        // Start bit 3, 12 bits: the low nibble of byte 0, then byte 1.
        let l = SignalLayout { start_bit: 3, size: 12, ..l };
        assert_eq!(l.raw_bits(&[0xA5, 0x3C]), Some(0x53C));
        let s = SignalLayout { signed: true, ..l };
        assert_eq!(s.decode(&[0xAF, 0xFF]), Some(-1.0));
    }

    #[test]
    fn toyota_wheel_speeds_and_yaw_rate() {
        let mut c = config("WHEEL_SPEEDS.WHEEL_SPEED_RL", "WHEEL_SPEEDS.WHEEL_SPEED_RR");
        c.yaw_rate = Some("KINEMATICS.YAW_RATE".into());
        let mut d = decoder(&c).unwrap();
        assert_eq!(d.ids(), vec![36, 170]);
        // The first 0xAA frame of the comma2k19 segment: RL 28.46 km/h, RR 28.65 km/h.
        let [w, g] = d.decode(0xAA, &[0x25, 0xB5, 0x25, 0xB5, 0x25, 0xA0, 0x25, 0x8D]).unwrap();
        let Some(Measurement::Wheels(WheelSample::Speeds { left_mps, right_mps })) = w else {
            panic!("{w:?}")
        };
        assert!((left_mps * 3.6 - 28.46).abs() < 1e-9 && (right_mps * 3.6 - 28.65).abs() < 1e-9);
        assert_eq!(g, None);
        // A frame the decoder does not read gives nothing; a short one is an error.
        assert_eq!(d.decode(0x25, &[0; 8]).unwrap(), [None, None]);
        let e = d.decode(0xAA, &[0x25; 5]).unwrap_err();
        assert_eq!(e.to_string(), "CAN frame 0AA (WHEEL_SPEEDS) has 5 data bytes, the DBC says 8");
        // Padded with zeros when asked (a log that lost trailing zero bytes).
        let mut p = decoder(&CanConfig { pad_short_frames: true, ..c.clone() }).unwrap();
        let full = p.decode(0xAA, &[0x26, 0x1A, 0x26, 0x19, 0x25, 0xFE, 0x26, 0x00]).unwrap();
        assert_eq!(p.decode(0xAA, &[0x26, 0x1A, 0x26, 0x19, 0x25, 0xFE, 0x26]).unwrap(), full);
        // Yaw rate raw 512 -> 0.928 deg/s.
        let [_, g] = d.decode(0x24, &[0x02, 0x00, 0, 0, 0, 0, 0, 0]).unwrap();
        let Some(Measurement::Gyro { yaw_rate_radps }) = g else { panic!() };
        assert!((yaw_rate_radps.to_degrees() - (512.0 * 0.244 - 125.0)).abs() < 1e-9);
        c.yaw_rate_negate = true;
        let mut d = decoder(&c).unwrap();
        let [_, g] = d.decode(0x24, &[0x02, 0x00, 0, 0, 0, 0, 0, 0]).unwrap();
        assert_eq!(g, Some(Measurement::Gyro { yaw_rate_radps: -yaw_rate_radps }));
    }

    #[test]
    fn extended_ids_signed_intel_rpm() {
        let mut d = decoder(&config("EXT_WHEELS.RL", "EXT_WHEELS.RR")).unwrap();
        let id = 0x18FE_F115 | EXTENDED_FLAG;
        assert_eq!(d.ids(), vec![id]);
        // Not the same frame with a standard id.
        assert_eq!(d.decode(0x0115, &[0; 8]).unwrap(), [None, None]);
        // RL = -10 (0xFFF6) -> -1.0 rpm, RR = 600 -> 60 rpm.
        let [w, _] = d.decode(id, &[0xF6, 0xFF, 0x58, 0x02, 0, 0, 0, 0]).unwrap();
        let tau = core::f64::consts::TAU;
        assert_eq!(
            w,
            Some(Measurement::Wheels(WheelSample::Rates { left_radps: -tau / 60.0, right_radps: tau }))
        );
    }

    #[test]
    fn wheels_in_two_messages_pair_the_latest_left() {
        let mut d = decoder(&config("LEFT_ONLY.L", "RIGHT_ONLY.R")).unwrap();
        assert_eq!(d.decode(301, &[4, 0]).unwrap(), [None, None]);
        // L: Motorola signed 16 bits at start 7: 0xFFFE = -2 -> -2 * 0.5 + 1 = 0.0
        assert_eq!(d.decode(300, &[0xFF, 0xFE, 0, 0]).unwrap(), [None, None]);
        let [w, _] = d.decode(301, &[4, 0]).unwrap();
        assert_eq!(w, Some(Measurement::Wheels(WheelSample::Speeds { left_mps: 0.0, right_mps: 3.0 })));
    }

    #[test]
    fn unit_strings_of_the_dbc_scale_to_si() {
        use core::f64::consts::PI;
        // (unit, a value in it, that value in m/s or rad/s)
        let speeds = [
            ("km/h", 36.0, 10.0),
            ("kph", 36.0, 10.0),
            ("KM/H", 36.0, 10.0),
            ("m/s", 10.0, 10.0),
            ("mph", 100.0, 44.704),
        ];
        for (unit, value, si) in speeds {
            let Some(WheelUnit::Speed(f)) = wheel_unit(unit) else { panic!("{unit}") };
            assert!((value * f - si).abs() < 1e-12, "{unit}: {}", value * f);
        }
        let rates =
            [("rpm", 60.0, 2.0 * PI), ("rad/s", 1.0, 1.0), ("deg/s", 180.0, PI), ("deg / s", 180.0, PI)];
        for (unit, value, si) in rates {
            let Some(WheelUnit::Rate(f)) = wheel_unit(unit) else { panic!("{unit}") };
            assert!((value * f - si).abs() < 1e-12, "{unit}: {}", value * f);
        }
        for (unit, value, si) in [("rad/s", 0.5, 0.5), ("deg/s", 90.0, PI / 2.0), ("Deg/S", 90.0, PI / 2.0)] {
            assert!((value * yaw_unit(unit).unwrap() - si).abs() < 1e-12, "{unit}");
        }
        for unit in ["", "m/s^2", "km", "furlong/fortnight"] {
            assert_eq!(wheel_unit(unit), None, "{unit}");
        }
        assert_eq!(yaw_unit("km/h"), None);
    }

    #[test]
    fn unknown_signals_and_units_are_named() {
        let e = decoder(&config("WHEEL_SPEEDS.WHEEL_SPEED_XX", "WHEEL_SPEEDS.WHEEL_SPEED_RR")).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("no signal WHEEL_SPEED_XX") && text.contains("WHEEL_SPEED_RL"), "{text}");
        let e = decoder(&config("NOPE.A", "WHEEL_SPEEDS.WHEEL_SPEED_RR")).unwrap_err();
        assert!(e.to_string().contains("message NOPE is not in the DBC"), "{e}");
        let e = decoder(&config("WHEEL_SPEEDS", "WHEEL_SPEEDS.WHEEL_SPEED_RR")).unwrap_err();
        assert!(e.to_string().contains("MESSAGE.SIGNAL"), "{e}");
        let e = decoder(&config("EXT_WHEELS.ODD", "EXT_WHEELS.ODD")).unwrap_err();
        assert!(
            e.to_string().contains("\"furlong/fortnight\"") && e.to_string().contains("speed_unit"),
            "{e}"
        );
        let mut c = config("EXT_WHEELS.ODD", "EXT_WHEELS.ODD");
        c.speed_unit = Some("km/h".into());
        assert!(decoder(&c).is_ok());
        let e = decoder(&config("EXT_WHEELS.RL", "WHEEL_SPEEDS.WHEEL_SPEED_RR")).unwrap_err();
        assert!(e.to_string().contains("both be speeds or both be rates"), "{e}");
    }
}
