//! The common message layouts read at fixed offsets ([`ChannelDecoder`]): the same results as
//! [`measurement_from_cdr`], with one bounds check where it checks field by field.

use wsnav_core::measurement::{Measurement, Stamped, WheelSample};

use super::{Axis, DecodeConfig, DecodeError, Time, measurement_from_cdr, wheels_and_layout};
use crate::cdr::Endian;
use crate::schema::MessageType;

/// Where a decoded JointState's values lie in its payload (byte offsets): the data of its three
/// `float64[]` sequences, and the two wheel values read.
pub(super) struct JointOffsets {
    pub(super) sequences: [(usize, usize); 3],
    pub(super) left_at: usize,
    pub(super) right_at: usize,
    pub(super) sample: SampleKind,
    pub(super) endian: Endian,
}

/// Which [`WheelSample`] a JointState's two values become.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) enum SampleKind {
    #[default]
    Angles,
    Rates,
    Speeds,
}

impl SampleKind {
    pub(super) fn sample(self, l: f64, r: f64) -> WheelSample {
        match self {
            Self::Angles => WheelSample::Angles { left_rad: l, right_rad: r },
            Self::Rates => WheelSample::Rates { left_radps: l, right_radps: r },
            Self::Speeds => WheelSample::Speeds { left_mps: l, right_mps: r },
        }
    }
}

/// `N` bytes of `payload` at `at`, if there are.
#[inline]
fn bytes_at<const N: usize>(payload: &[u8], at: usize) -> Option<[u8; N]> {
    payload.get(at..)?.first_chunk::<N>().copied()
}

#[inline]
fn f64_at(payload: &[u8], at: usize, endian: Endian) -> Option<f64> {
    let b = bytes_at::<8>(payload, at)?;
    Some(match endian {
        Endian::Little => f64::from_le_bytes(b),
        Endian::Big => f64::from_be_bytes(b),
    })
}

/// A header stamp at its payload offset 4 (`sec`, then `nanosec`), when `nanosec` is in range.
#[inline]
fn stamp_at(payload: &[u8], endian: Endian) -> Option<i64> {
    let (s, n) = (bytes_at::<4>(payload, 4)?, bytes_at::<4>(payload, 8)?);
    let t = match endian {
        Endian::Little => Time { sec: i32::from_le_bytes(s), nanosec: u32::from_le_bytes(n) },
        Endian::Big => Time { sec: i32::from_be_bytes(s), nanosec: u32::from_be_bytes(n) },
    };
    (t.nanosec < 1_000_000_000).then(|| t.to_ns())
}

/// `a == b` for slices of one length; up to 16 bytes in two overlapping word compares rather
/// than a `memcmp` call (the header, the sequence lengths between the data).
#[inline]
fn same_bytes(a: &[u8], b: &[u8]) -> bool {
    let n = a.len();
    if n != b.len() {
        return false;
    }
    let word = |s: &[u8], at: usize| bytes_at::<8>(s, at).map(u64::from_ne_bytes);
    let half = |s: &[u8], at: usize| bytes_at::<4>(s, at).map(u32::from_ne_bytes);
    match n {
        8..=16 => word(a, 0) == word(b, 0) && word(a, n - 8) == word(b, n - 8),
        4..8 => half(a, 0) == half(b, 0) && half(a, n - 4) == half(b, n - 4),
        _ => a == b,
    }
}

/// A JointState channel's layout, learned from its last message decoded the long way: a
/// message of the same length whose bytes are the same outside the stamp and the `float64[]`
/// data (encapsulation, frame id, names, sequence lengths, padding) parses the same way, so its
/// wheel values lie at the same offsets.
#[derive(Clone, Debug, Default)]
struct JointLayout {
    /// The message learned from.
    skeleton: Vec<u8>,
    /// The byte ranges a message must repeat, `same[..n_same]`.
    same: [(usize, usize); 5],
    n_same: usize,
    left_at: usize,
    right_at: usize,
    sample: SampleKind,
    endian: Endian,
}

impl JointLayout {
    fn learn(&mut self, payload: &[u8], o: &JointOffsets) {
        self.skeleton.clear();
        self.skeleton.extend_from_slice(payload);
        self.n_same = 0;
        let mut from = 0;
        for (start, end) in core::iter::once((4, 12)).chain(o.sequences) {
            if start == end {
                continue;
            }
            if start > from {
                self.same[self.n_same] = (from, start);
                self.n_same += 1;
            }
            from = end;
        }
        if payload.len() > from {
            self.same[self.n_same] = (from, payload.len());
            self.n_same += 1;
        }
        (self.left_at, self.right_at, self.sample, self.endian) = (o.left_at, o.right_at, o.sample, o.endian);
    }

    /// The measurement of a message of the learned layout; `None` for anything else.
    #[inline]
    fn wheels(&self, payload: &[u8]) -> Option<Stamped<Measurement>> {
        if payload.len() != self.skeleton.len() || self.skeleton.is_empty() {
            return None;
        }
        for &(a, b) in self.same.get(..self.n_same)? {
            if !same_bytes(payload.get(a..b)?, self.skeleton.get(a..b)?) {
                return None;
            }
        }
        let stamp_ns = stamp_at(payload, self.endian)?;
        let (l, r) =
            (f64_at(payload, self.left_at, self.endian)?, f64_at(payload, self.right_at, self.endian)?);
        Some(Stamped { stamp_ns, value: Measurement::Wheels(self.sample.sample(l, r)) })
    }
}

/// `sensor_msgs/msg/Imu`'s fields after the frame id: orientation, three covariances and two
/// vectors, 37 `float64`s.
const IMU_TAIL_LEN: usize = 37 * 8;
/// `angular_velocity` in them (bytes): after the orientation (4) and its covariance (9).
const IMU_ANGULAR_VELOCITY_AT: usize = 13 * 8;

/// An Imu message read at its fixed offsets with one bounds check; `None` for anything the
/// long way would refuse (it then says why).
#[inline]
fn gyro_fixed(payload: &[u8], config: &DecodeConfig) -> Option<Stamped<Measurement>> {
    let endian = match bytes_at::<2>(payload, 0)? {
        crate::cdr::CDR_LE => Endian::Little,
        crate::cdr::CDR_BE => Endian::Big,
        _ => return None,
    };
    let body = payload.get(4..)?;
    let frame_len = match endian {
        Endian::Little => u32::from_le_bytes(bytes_at::<4>(body, 8)?),
        Endian::Big => u32::from_be_bytes(bytes_at::<4>(body, 8)?),
    } as usize;
    let (&0, frame) = body.get(12..)?.get(..frame_len)?.split_last()? else {
        return None;
    };
    core::str::from_utf8(frame).ok()?;
    let tail = body.get((12 + frame_len).next_multiple_of(8)..)?.first_chunk::<IMU_TAIL_LEN>()?;
    let w = |i: usize| f64_at(tail, IMU_ANGULAR_VELOCITY_AT + 8 * i, endian);
    let v = match config.imu_axis.axis {
        Axis::X => w(0)?,
        Axis::Y => w(1)?,
        Axis::Z => w(2)?,
    };
    let yaw_rate_radps = if config.imu_axis.negate { -v } else { v };
    Some(Stamped { stamp_ns: stamp_at(payload, endian)?, value: Measurement::Gyro { yaw_rate_radps } })
}

/// [`measurement_from_cdr`] for the messages of one channel, faster: the same result for
/// every payload, the common layouts read at fixed offsets (an Imu; a JointState of the layout
/// of the channel's previous one), everything else (and every error) the long way.
#[derive(Clone, Debug, Default)]
pub struct ChannelDecoder {
    joints: JointLayout,
}

impl ChannelDecoder {
    /// A decoder that has seen no message.
    pub fn new() -> Self {
        Self::default()
    }

    /// Decode a message of type `kind`, as [`measurement_from_cdr`] does. `config` must be the
    /// same at every call: the layout learned from one message holds for the next under it.
    #[inline]
    pub fn decode(
        &mut self,
        kind: MessageType,
        payload: &[u8],
        config: &DecodeConfig,
    ) -> Result<Stamped<Measurement>, DecodeError> {
        match kind {
            MessageType::JointState => {
                if let Some(m) = self.joints.wheels(payload) {
                    return Ok(m);
                }
                let (m, offsets) = wheels_and_layout(payload, config)?;
                self.joints.learn(payload, &offsets);
                Ok(m)
            }
            MessageType::Imu => match gyro_fixed(payload, config) {
                Some(m) => Ok(m),
                None => measurement_from_cdr(kind, payload, config),
            },
            _ => measurement_from_cdr(kind, payload, config),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{header, joints};
    use super::super::{Imu, Vector3, wheels_from_cdr};
    use super::*;

    #[test]
    fn the_channel_decoder_reads_a_learned_joint_layout_at_its_offsets() {
        let cfg = DecodeConfig::default();
        let mut d = ChannelDecoder::new();
        let first = joints(vec![1.0, 2.0], vec![]).encode(Endian::Little);
        assert_eq!(d.decode(MessageType::JointState, &first, &cfg), wheels_from_cdr(&first, &cfg));
        // Encapsulation, frame id and names, then the velocity and effort counts after the data.
        assert_eq!(d.joints.n_same, 3);
        let mut next = joints(vec![-3.5, 4.25], vec![]);
        next.header.stamp = Time { sec: 7, nanosec: 9 };
        let next = next.encode(Endian::Little);
        assert_eq!(d.joints.wheels(&next), wheels_from_cdr(&next, &cfg).ok());
        // A bad stamp in the learned layout is the long way's error.
        let mut bad = next.clone();
        bad[8..12].copy_from_slice(&1_000_000_000u32.to_le_bytes());
        assert_eq!(d.joints.wheels(&bad), None);
        assert_eq!(
            d.decode(MessageType::JointState, &bad, &cfg),
            Err(DecodeError::BadStamp { nanosec: 1_000_000_000 })
        );
        // Another layout (velocities, big endian) is learned in its turn.
        let other = joints(vec![], vec![5.0, 6.0]).encode(Endian::Big);
        assert_eq!(d.decode(MessageType::JointState, &other, &cfg), wheels_from_cdr(&other, &cfg));
        assert_eq!(d.joints.wheels(&other), wheels_from_cdr(&other, &cfg).ok());
        assert_eq!(d.joints.wheels(&next), None);
    }

    #[test]
    fn the_channel_decoder_reads_an_imu_at_fixed_offsets() {
        let imu = Imu {
            header: header(1),
            angular_velocity: Vector3 { x: 0.1, y: 0.2, z: 0.3 },
            ..Default::default()
        };
        for e in [Endian::Little, Endian::Big] {
            let p = imu.encode(e);
            for s in ["z", "-y", "x"] {
                let cfg = DecodeConfig { imu_axis: s.parse().unwrap(), ..DecodeConfig::default() };
                let slow = measurement_from_cdr(MessageType::Imu, &p, &cfg);
                assert_eq!(gyro_fixed(&p, &cfg), Some(slow.clone().unwrap()));
                assert_eq!(ChannelDecoder::new().decode(MessageType::Imu, &p, &cfg), slow);
                for cut in 0..p.len() {
                    assert_eq!(gyro_fixed(&p[..cut], &cfg), None);
                }
            }
        }
        // A frame id that is not UTF-8: the long way says so.
        let mut p = imu.encode(Endian::Little);
        p[16] = 0xff;
        assert_eq!(gyro_fixed(&p, &DecodeConfig::default()), None);
    }
}
