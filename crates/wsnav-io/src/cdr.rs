//! CDR (OMG XCDR1, "plain CDR"), the ROS 2 wire format: a 4-byte encapsulation header then the
//! fields, each primitive aligned to its own size (at most 8) relative to the byte after the header.
//!
//! The reader never panics on input: every short read, bad header or absurd length is a
//! [`CdrError`] value.

use core::fmt;

/// Encapsulation kind for little-endian plain CDR (`0x00 0x01`).
pub const CDR_LE: [u8; 2] = [0x00, 0x01];
/// Encapsulation kind for big-endian plain CDR (`0x00 0x00`).
pub const CDR_BE: [u8; 2] = [0x00, 0x00];

/// Byte order of a CDR payload.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Endian {
    /// Little endian (what every ROS 2 platform writes).
    #[default]
    Little,
    /// Big endian.
    Big,
}

/// What is wrong with a CDR payload.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CdrError {
    /// Fewer than 4 bytes: no encapsulation header.
    MissingHeader {
        /// Payload length (bytes).
        len: usize,
    },
    /// The encapsulation kind is not plain CDR LE/BE.
    UnsupportedEncapsulation {
        /// The two kind bytes.
        kind: [u8; 2],
    },
    /// The payload ends before a field does.
    Truncated {
        /// Field being read.
        field: &'static str,
        /// Offset (from the byte after the header) where the field starts.
        offset: usize,
        /// Bytes the field needs.
        needed: usize,
        /// Bytes left.
        remaining: usize,
    },
    /// A string whose last byte is not NUL, or whose length is 0.
    StringNotTerminated {
        /// Field being read.
        field: &'static str,
        /// Offset of the string's length prefix.
        offset: usize,
    },
    /// A string that is not UTF-8.
    StringNotUtf8 {
        /// Field being read.
        field: &'static str,
        /// Offset of the string's length prefix.
        offset: usize,
    },
    /// A sequence length larger than the bytes left could hold.
    SequenceTooLong {
        /// Field being read.
        field: &'static str,
        /// Declared element count.
        len: u32,
        /// Bytes left after the length prefix.
        remaining: usize,
    },
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MissingHeader { len } => {
                write!(f, "CDR payload of {len} bytes has no 4-byte encapsulation header")
            }
            Self::UnsupportedEncapsulation { kind } => write!(
                f,
                "unsupported CDR encapsulation {:#04x} {:#04x} (expected 0x00 0x01 CDR_LE or 0x00 0x00 CDR_BE)",
                kind[0], kind[1]
            ),
            Self::Truncated { field, offset, needed, remaining } => write!(
                f,
                "CDR payload truncated reading {field} at offset {offset}: needs {needed} bytes, {remaining} left"
            ),
            Self::StringNotTerminated { field, offset } => {
                write!(f, "CDR string {field} at offset {offset} is not NUL-terminated")
            }
            Self::StringNotUtf8 { field, offset } => {
                write!(f, "CDR string {field} at offset {offset} is not UTF-8")
            }
            Self::SequenceTooLong { field, len, remaining } => {
                write!(f, "CDR sequence {field} claims {len} elements but only {remaining} bytes are left")
            }
        }
    }
}

impl std::error::Error for CdrError {}

/// Reads fields from a CDR payload, tracking alignment. Borrowed strings point into the payload.
#[derive(Clone, Debug)]
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    endian: Endian,
}

impl<'a> CdrReader<'a> {
    /// Parse the encapsulation header (kind bytes, then two option bytes that are ignored).
    pub fn new(payload: &'a [u8]) -> Result<Self, CdrError> {
        let Some((header, body)) = payload.split_first_chunk::<4>() else {
            return Err(CdrError::MissingHeader { len: payload.len() });
        };
        let endian = match [header[0], header[1]] {
            CDR_LE => Endian::Little,
            CDR_BE => Endian::Big,
            kind => return Err(CdrError::UnsupportedEncapsulation { kind }),
        };
        Ok(Self { body, pos: 0, endian })
    }

    /// Byte order of the payload.
    pub fn endian(&self) -> Endian {
        self.endian
    }

    /// Offset of the next byte, relative to the byte after the header.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// Bytes left after the current position.
    pub fn remaining(&self) -> usize {
        self.body.len().saturating_sub(self.pos)
    }

    /// Align to `n` (1, 2, 4 or 8) bytes from the start of the body.
    fn align(&mut self, n: usize) {
        debug_assert!(n.is_power_of_two());
        self.pos = (self.pos + n - 1) & !(n - 1);
    }

    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        self.align(N.min(8));
        let bytes =
            self.body.get(self.pos..self.pos + N).and_then(|s| <[u8; N]>::try_from(s).ok()).ok_or(
                CdrError::Truncated { field, offset: self.pos, needed: N, remaining: self.remaining() },
            )?;
        self.pos += N;
        Ok(bytes)
    }

    /// An `uint8` / `byte` / `char`.
    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.take::<1>(field)?[0])
    }

    /// An `int8`.
    pub fn i8(&mut self, field: &'static str) -> Result<i8, CdrError> {
        Ok(i8::from_ne_bytes(self.take::<1>(field)?))
    }

    /// A `bool` (any non-zero byte is true).
    pub fn bool(&mut self, field: &'static str) -> Result<bool, CdrError> {
        Ok(self.u8(field)? != 0)
    }
}

macro_rules! read_prim {
    ($($name:ident: $t:ty, $n:literal;)*) => {
        impl CdrReader<'_> {
            $(
                #[doc = concat!("An aligned `", stringify!($t), "`.")]
                pub fn $name(&mut self, field: &'static str) -> Result<$t, CdrError> {
                    let b = self.take::<$n>(field)?;
                    Ok(match self.endian {
                        Endian::Little => <$t>::from_le_bytes(b),
                        Endian::Big => <$t>::from_be_bytes(b),
                    })
                }
            )*
        }
    };
}

read_prim! {
    u16: u16, 2; i16: i16, 2; u32: u32, 4; i32: i32, 4; u64: u64, 8; i64: i64, 8;
    f32: f32, 4; f64: f64, 8;
}

impl<'a> CdrReader<'a> {
    /// A `string`: u32 length including the terminating NUL, the bytes, the NUL.
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let offset = self.pos;
        let bytes = self.string_bytes(field)?;
        core::str::from_utf8(bytes).map_err(|_| CdrError::StringNotUtf8 { field, offset })
    }

    /// A string's bytes without its terminating NUL and without checking UTF-8: for strings
    /// that are only compared or skipped (frame ids, joint names), on the hot path.
    pub fn string_bytes(&mut self, field: &'static str) -> Result<&'a [u8], CdrError> {
        let len = self.u32(field)? as usize;
        let offset = self.pos - 4;
        let remaining = self.remaining();
        if len > remaining {
            return Err(CdrError::Truncated { field, offset: self.pos, needed: len, remaining });
        }
        let bytes = &self.body[self.pos..self.pos + len];
        let Some((&0, text)) = bytes.split_last() else {
            return Err(CdrError::StringNotTerminated { field, offset });
        };
        self.pos += len;
        Ok(text)
    }

    /// The u32 element count of a sequence, checked against the bytes left assuming each element
    /// takes at least `min_element_size` bytes.
    pub fn sequence_len(&mut self, field: &'static str, min_element_size: usize) -> Result<usize, CdrError> {
        let len = self.u32(field)?;
        let remaining = self.remaining();
        if (len as usize).saturating_mul(min_element_size.max(1)) > remaining {
            return Err(CdrError::SequenceTooLong { field, len, remaining });
        }
        Ok(len as usize)
    }

    /// A `float64[]` sequence.
    pub fn f64_sequence(&mut self, field: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.sequence_len(field, 8)?;
        (0..n).map(|_| self.f64(field)).collect()
    }

    /// A `float64[]` sequence without copying it: its length and a reader positioned at element 0.
    /// Use [`F64SeqView::get`] on the view to pick elements.
    pub fn f64_sequence_view(&mut self, field: &'static str) -> Result<F64SeqView<'a>, CdrError> {
        let n = self.sequence_len(field, 8)?;
        if n > 0 {
            self.align(8);
        }
        let bytes = self.body.get(self.pos..self.pos + n * 8).ok_or(CdrError::Truncated {
            field,
            offset: self.pos,
            needed: n * 8,
            remaining: self.remaining(),
        })?;
        let view = F64SeqView { bytes, endian: self.endian };
        self.pos += n * 8;
        Ok(view)
    }

    /// A `string[]` sequence, borrowed.
    pub fn string_sequence(&mut self, field: &'static str) -> Result<Vec<&'a str>, CdrError> {
        let n = self.sequence_len(field, 5)?;
        (0..n).map(|_| self.string(field)).collect()
    }

    /// A fixed `float64[N]` array.
    pub fn f64_array<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }
}

/// A borrowed `float64[]` in a CDR payload.
#[derive(Clone, Copy, Debug)]
pub struct F64SeqView<'a> {
    bytes: &'a [u8],
    endian: Endian,
}

impl F64SeqView<'_> {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.bytes.len() / 8
    }

    /// True when there are no elements.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Element `i`, or `None` past the end.
    pub fn get(&self, i: usize) -> Option<f64> {
        let b: [u8; 8] = self.bytes.get(i * 8..i * 8 + 8)?.try_into().ok()?;
        Some(match self.endian {
            Endian::Little => f64::from_le_bytes(b),
            Endian::Big => f64::from_be_bytes(b),
        })
    }

    /// All elements.
    pub fn to_vec(&self) -> Vec<f64> {
        (0..self.len()).filter_map(|i| self.get(i)).collect()
    }
}

/// Writes a CDR payload (header included), little or big endian.
#[derive(Clone, Debug)]
pub struct CdrWriter {
    buf: Vec<u8>,
    endian: Endian,
}

impl CdrWriter {
    /// A payload with the encapsulation header for `endian` and zero option bytes.
    pub fn new(endian: Endian) -> Self {
        Self::with_buffer(Vec::with_capacity(64), endian)
    }

    /// Like [`CdrWriter::new`], reusing `buf` (cleared first) to avoid allocation.
    pub fn with_buffer(mut buf: Vec<u8>, endian: Endian) -> Self {
        buf.clear();
        let kind = match endian {
            Endian::Little => CDR_LE,
            Endian::Big => CDR_BE,
        };
        buf.extend_from_slice(&[kind[0], kind[1], 0, 0]);
        Self { buf, endian }
    }

    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// An `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// An `int8`.
    pub fn i8(&mut self, v: i8) {
        self.buf.extend_from_slice(&v.to_ne_bytes());
    }

    /// A `bool`.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// A `string` (length with NUL, bytes, NUL).
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A sequence length prefix.
    pub fn sequence_len(&mut self, n: usize) {
        self.u32(n as u32);
    }

    /// A `float64[]` sequence.
    pub fn f64_sequence(&mut self, values: &[f64]) {
        self.sequence_len(values.len());
        for &v in values {
            self.f64(v);
        }
    }

    /// A `string[]` sequence.
    pub fn string_sequence<S: AsRef<str>>(&mut self, values: &[S]) {
        self.sequence_len(values.len());
        for v in values {
            self.string(v.as_ref());
        }
    }

    /// A fixed `float64[N]` array.
    pub fn f64_array(&mut self, values: &[f64]) {
        for &v in values {
            self.f64(v);
        }
    }

    /// The finished payload.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    /// The payload so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf
    }
}

macro_rules! write_prim {
    ($($name:ident: $t:ty;)*) => {
        impl CdrWriter {
            $(
                #[doc = concat!("An aligned `", stringify!($t), "`.")]
                pub fn $name(&mut self, v: $t) {
                    self.align(size_of::<$t>());
                    match self.endian {
                        Endian::Little => self.buf.extend_from_slice(&v.to_le_bytes()),
                        Endian::Big => self.buf.extend_from_slice(&v.to_be_bytes()),
                    }
                }
            )*
        }
    };
}

write_prim! { u16: u16; i16: i16; u32: u32; i32: i32; u64: u64; i64: i64; f32: f32; f64: f64; }

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact round trips are the point
mod tests {
    use super::*;

    #[test]
    fn primitives_round_trip_both_endians() {
        for endian in [Endian::Little, Endian::Big] {
            let mut w = CdrWriter::new(endian);
            w.u8(7);
            w.f64(1.5);
            w.i8(-3);
            w.u16(513);
            w.string("ab");
            w.i32(-9);
            w.f64_sequence(&[1.0, 2.0]);
            w.string_sequence(&["x", "yz"]);
            let bytes = w.into_bytes();
            let mut r = CdrReader::new(&bytes).unwrap();
            assert_eq!(r.endian(), endian);
            assert_eq!(r.u8("a").unwrap(), 7);
            assert_eq!(r.f64("b").unwrap(), 1.5);
            assert_eq!(r.i8("c").unwrap(), -3);
            assert_eq!(r.u16("d").unwrap(), 513);
            assert_eq!(r.string("e").unwrap(), "ab");
            assert_eq!(r.i32("f").unwrap(), -9);
            assert_eq!(r.f64_sequence("g").unwrap(), vec![1.0, 2.0]);
            assert_eq!(r.string_sequence("h").unwrap(), vec!["x", "yz"]);
            assert_eq!(r.remaining(), 0);
        }
    }

    #[test]
    fn alignment_is_relative_to_the_byte_after_the_header() {
        let mut w = CdrWriter::new(Endian::Little);
        w.u8(1);
        w.f64(2.0);
        // 1 byte + 7 padding + 8 bytes after the 4-byte header.
        assert_eq!(w.as_bytes().len(), 4 + 16);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(matches!(CdrReader::new(&[0, 1]), Err(CdrError::MissingHeader { len: 2 })));
        assert!(matches!(CdrReader::new(&[0, 7, 0, 0]), Err(CdrError::UnsupportedEncapsulation { .. })));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b']).unwrap();
        assert!(matches!(r.string("s"), Err(CdrError::StringNotTerminated { .. })));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 0, 0, 0, 0]).unwrap();
        assert!(matches!(r.string("s"), Err(CdrError::StringNotTerminated { .. })));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, 0]).unwrap();
        assert!(matches!(r.f64_sequence("q"), Err(CdrError::SequenceTooLong { .. })));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1]).unwrap();
        assert!(matches!(r.f64("q"), Err(CdrError::Truncated { .. })));
    }
}
