//! `decode::measurement_from_cdr` (and each message's `decode`) on arbitrary bytes and on
//! mutated valid payloads of every `MessageType`: bit flips, truncations, length fields set
//! huge, insertions, deletions. Always `Ok` or `Err`, never a panic, and never an absurd
//! allocation (the test binary's allocator records the largest request; a sequence length of
//! 2^32 must not ask for 32 GB).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use proptest::prelude::*;
use wsnav_io::cdr::Endian;
use wsnav_io::decode::{
    CanFrame, ChannelDecoder, DecodeConfig, Header, Imu, JointState, NavSatFix, NavSatStatus, Quaternion,
    Time, Twist, TwistStamped, TwistWithCovarianceStamped, Vector3, WheelField, WheelVelocityUnit,
    measurement_from_cdr,
};
use wsnav_io::schema::MessageType;

use super::{config, wild_f64};

/// The system allocator, recording the largest single request per thread (tests run in
/// parallel; each checks its own thread).
struct Recording;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

fn record(size: usize) {
    let _ = LARGEST.try_with(|l| l.set(l.get().max(size)));
}

/// Forget this thread's allocations so far.
pub fn reset_largest_allocation() {
    let _ = LARGEST.try_with(|l| l.set(0));
}

// SAFETY: every call is forwarded unchanged to the system allocator.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Recording {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        record(layout.size());
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract is passed on.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        record(layout.size());
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        record(new_size);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Recording = Recording;

/// Decoding a payload of a few hundred bytes, or reading a log of a few hundred kB, must stay
/// far below this. It is 4 GiB + 1 MiB rather than less because of a known upstream issue
/// (`mcap::regressions::a_flipped_bit_in_a_summary_length_reserves_no_gigabytes`): mcap 0.26
/// reserves a record's declared u32 string length before reading it, so a flipped bit in the
/// summary makes it ask for up to 4 GiB (address space, never touched). Any larger request is
/// ours or a u64 length trusted somewhere.
pub const ABSURD_BYTES: usize = (1 << 32) + (1 << 20);

/// This thread's largest allocation since the last reset.
pub fn largest_allocation() -> usize {
    LARGEST.try_with(Cell::get).unwrap_or(0)
}

pub fn assert_no_absurd_allocation() {
    let largest = LARGEST.try_with(Cell::get).unwrap_or(0);
    assert!(largest < ABSURD_BYTES, "an allocation of {largest} bytes");
}

fn header(sec: i32, nanosec: u32, frame: &str) -> Header {
    Header { stamp: Time { sec, nanosec }, frame_id: frame.to_owned() }
}

fn header_strategy() -> impl Strategy<Value = Header> {
    (any::<i32>(), prop_oneof![4 => 0u32..1_000_000_000, 1 => any::<u32>()], "[a-z_]{0,12}")
        .prop_map(|(s, n, f)| header(s, n, &f))
}

fn joint_names() -> impl Strategy<Value = Vec<String>> {
    prop::collection::vec(
        prop::sample::select(vec!["rear_left_wheel_joint", "rear_right_wheel_joint", "front_left", "", "x"]),
        0..5,
    )
    .prop_map(|v| v.into_iter().map(str::to_owned).collect())
}

fn f64s(n: std::ops::Range<usize>) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(wild_f64(100.0), n)
}

fn arr<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    f64s(N..N + 1).prop_map(|v| v.try_into().unwrap())
}

fn v3() -> impl Strategy<Value = Vector3> {
    arr::<3>().prop_map(|[x, y, z]| Vector3 { x, y, z })
}

/// A valid payload of `kind` with arbitrary field values, in either byte order.
fn payload(kind: MessageType) -> BoxedStrategy<Vec<u8>> {
    let endian = prop::sample::select(vec![Endian::Little, Endian::Big]);
    match kind {
        MessageType::JointState => {
            (header_strategy(), joint_names(), f64s(0..5), f64s(0..5), f64s(0..3), endian)
                .prop_map(|(header, name, position, velocity, effort, e)| {
                    JointState { header, name, position, velocity, effort }.encode(e)
                })
                .boxed()
        }
        MessageType::NavSatFix => {
            (header_strategy(), any::<i8>(), any::<u16>(), arr::<3>(), arr::<9>(), any::<u8>(), endian)
                .prop_map(
                    |(
                        header,
                        status,
                        service,
                        [latitude, longitude, altitude],
                        position_covariance,
                        t,
                        e,
                    )| {
                        NavSatFix {
                            header,
                            status: NavSatStatus { status, service },
                            latitude,
                            longitude,
                            altitude,
                            position_covariance,
                            position_covariance_type: t,
                        }
                        .encode(e)
                    },
                )
                .boxed()
        }
        MessageType::TwistWithCovarianceStamped => (header_strategy(), v3(), v3(), arr::<36>(), endian)
            .prop_map(|(header, linear, angular, covariance, e)| {
                TwistWithCovarianceStamped { header, twist: Twist { linear, angular }, covariance }.encode(e)
            })
            .boxed(),
        MessageType::TwistStamped => (header_strategy(), v3(), v3(), endian)
            .prop_map(|(header, linear, angular, e)| {
                TwistStamped { header, twist: Twist { linear, angular } }.encode(e)
            })
            .boxed(),
        MessageType::Imu => {
            (header_strategy(), arr::<4>(), arr::<9>(), v3(), arr::<9>(), v3(), arr::<9>(), endian)
                .prop_map(|(header, [x, y, z, w], oc, av, avc, la, lac, e)| {
                    Imu {
                        header,
                        orientation: Quaternion { x, y, z, w },
                        orientation_covariance: oc,
                        angular_velocity: av,
                        angular_velocity_covariance: avc,
                        linear_acceleration: la,
                        linear_acceleration_covariance: lac,
                    }
                    .encode(e)
                })
                .boxed()
        }
        MessageType::CanFrame => {
            (header_strategy(), any::<u32>(), any::<[bool; 3]>(), any::<u8>(), any::<[u8; 8]>(), endian)
                .prop_map(|(header, id, [is_rtr, is_extended, is_error], dlc, data, e)| {
                    CanFrame { header, id, is_rtr, is_extended, is_error, dlc, data }.encode(e)
                })
                .boxed()
        }
    }
}

#[derive(Clone, Debug)]
enum Mutation {
    /// XOR the byte at (index mod len) with a non-zero mask.
    Flip(usize, u8),
    /// Keep the first (index mod (len + 1)) bytes.
    Truncate(usize),
    /// Overwrite 4 bytes at a 4-aligned body offset with a length-like value.
    Length(usize, u32),
    /// Insert bytes at (index mod (len + 1)).
    Insert(usize, Vec<u8>),
    /// Remove up to n bytes at (index mod len).
    Delete(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 1u8..=255).prop_map(|(i, m)| Mutation::Flip(i, m)),
        2 => any::<usize>().prop_map(Mutation::Truncate),
        3 => (any::<usize>(), prop::sample::select(vec![u32::MAX, 1 << 31, (1 << 31) - 1, 1 << 29, 1 << 16, 0, 1, 2, 9, 37]))
            .prop_map(|(i, v)| Mutation::Length(i, v)),
        1 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16)).prop_map(|(i, b)| Mutation::Insert(i, b)),
        1 => (any::<usize>(), 1usize..16).prop_map(|(i, n)| Mutation::Delete(i, n)),
    ]
}

fn mutate(bytes: &mut Vec<u8>, m: &Mutation) {
    let len = bytes.len();
    match m {
        Mutation::Flip(i, mask) if len > 0 => bytes[i % len] ^= mask,
        Mutation::Truncate(i) => bytes.truncate(i % (len + 1)),
        Mutation::Length(i, v) if len >= 8 => {
            // Offsets are aligned relative to the byte after the 4-byte header.
            let at = 4 + (i % ((len - 4) / 4)) * 4;
            bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        Mutation::Insert(i, b) => {
            let at = i % (len + 1);
            bytes.splice(at..at, b.iter().copied());
        }
        Mutation::Delete(i, n) if len > 0 => {
            let at = i % len;
            bytes.drain(at..(at + n).min(len));
        }
        _ => {}
    }
}

fn decode_configs() -> [DecodeConfig; 4] {
    [
        DecodeConfig::default(),
        DecodeConfig { wheel_field: WheelField::Velocity, ..DecodeConfig::default() },
        DecodeConfig {
            wheel_field: WheelField::Velocity,
            wheel_velocity_unit: WheelVelocityUnit::Mps,
            ..DecodeConfig::default()
        },
        DecodeConfig {
            left_joint: "x".into(),
            right_joint: String::new(),
            wheel_field: WheelField::Position,
            wheel_velocity_unit: WheelVelocityUnit::Radps,
            imu_axis: "-x".parse().unwrap(),
            velocity_frame: Some(wsnav_io::decode::VelocityFrame::Body),
            angle_wraps: true,
        },
    ]
}

/// Every decoder on `bytes`: each must return (the result itself does not matter).
fn decode_everything(bytes: &[u8]) {
    reset_largest_allocation();
    for kind in MessageType::ALL {
        for c in &decode_configs() {
            let _ = measurement_from_cdr(kind, bytes, c);
        }
    }
    let _ = JointState::decode(bytes);
    let _ = NavSatFix::decode(bytes);
    let _ = TwistWithCovarianceStamped::decode(bytes);
    let _ = TwistStamped::decode(bytes);
    let _ = Imu::decode(bytes);
    let _ = CanFrame::decode(bytes);
    assert_no_absurd_allocation();
}

fn kind() -> impl Strategy<Value = MessageType> {
    prop::sample::select(MessageType::ALL.to_vec())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn arbitrary_bytes_never_panic(
        prefix in prop::sample::select(vec![vec![], vec![0u8, 1, 0, 0], vec![0u8, 0, 0, 0], vec![0u8, 1]]),
        tail in prop::collection::vec(any::<u8>(), 0..600),
    ) {
        let mut bytes = prefix;
        bytes.extend(tail);
        decode_everything(&bytes);
    }

    #[test]
    fn valid_payloads_decode_as_their_own_type((kind, bytes) in kind().prop_flat_map(|k| (Just(k), payload(k)))) {
        // The measurement may still be refused (no fix, bad stamp, missing joint), never the CDR.
        match kind {
            MessageType::JointState => prop_assert!(JointState::decode(&bytes).is_ok()),
            MessageType::NavSatFix => prop_assert!(NavSatFix::decode(&bytes).is_ok()),
            MessageType::TwistWithCovarianceStamped => prop_assert!(TwistWithCovarianceStamped::decode(&bytes).is_ok()),
            MessageType::TwistStamped => prop_assert!(TwistStamped::decode(&bytes).is_ok()),
            MessageType::Imu => prop_assert!(Imu::decode(&bytes).is_ok()),
            MessageType::CanFrame => prop_assert!(CanFrame::decode(&bytes).is_ok()),
        }
        if let Err(e) = measurement_from_cdr(kind, &bytes, &DecodeConfig::default()) {
            prop_assert!(!matches!(e, wsnav_io::decode::DecodeError::Cdr(_)), "{e}");
        }
    }

    #[test]
    fn mutated_valid_payloads_never_panic(
        (bytes, mutations) in kind().prop_flat_map(|k| (payload(k), prop::collection::vec(mutation(), 1..5))),
    ) {
        let mut bytes = bytes;
        for m in &mutations {
            mutate(&mut bytes, m);
            decode_everything(&bytes);
        }
    }
}

/// What the channel decoder and `measurement_from_cdr` make of `bytes` (as text: NaN values
/// compare equal), the decoder having seen the messages before.
fn both_ways(
    decoder: &mut ChannelDecoder,
    kind: MessageType,
    bytes: &[u8],
    c: &DecodeConfig,
) -> (String, String) {
    (format!("{:?}", decoder.decode(kind, bytes, c)), format!("{:?}", measurement_from_cdr(kind, bytes, c)))
}

/// A JointState the default configurations read: both wheel joints among up to five names (in
/// any order), positions or velocities (or both) for each, any efforts, in either byte order.
fn wheel_payload() -> impl Strategy<Value = Vec<u8>> {
    let names = (
        prop::collection::vec(
            prop::sample::select(vec!["front_left", "x", "", "rear_left_wheel_joint"]),
            0..4,
        ),
        any::<prop::sample::Index>(),
        any::<prop::sample::Index>(),
    )
        .prop_map(|(mut names, a, b)| {
            names.insert(a.index(names.len() + 1), "rear_left_wheel_joint");
            names.insert(b.index(names.len() + 1), "rear_right_wheel_joint");
            names.into_iter().map(str::to_owned).collect::<Vec<_>>()
        });
    (header_strategy(), names, 0u8..3, f64s(0..3), prop::sample::select(vec![Endian::Little, Endian::Big]))
        .prop_flat_map(|(header, name, fields, effort, e)| {
            let n = name.len();
            let (np, nv) = match fields {
                0 => (n, 0),
                1 => (0, n),
                _ => (n, n),
            };
            (Just((header, name, effort, e)), f64s(np..np + 1), f64s(nv..nv + 1))
        })
        .prop_map(|((header, name, effort, e), position, velocity)| {
            JointState { header, name, position, velocity, effort }.encode(e)
        })
}

/// Message after message on one channel decoder (which reads the common layouts at fixed
/// offsets and remembers a JointState's), the same result as the long way: valid payloads,
/// their values or stamp overwritten (the layout kept, or not where the bytes land outside
/// the values), and mutated (the layout broken).
fn agrees(
    kind: MessageType,
    payloads: &[Vec<u8>],
    edits: &[(usize, [u8; 8])],
    mutations: &[Mutation],
) -> Result<(), TestCaseError> {
    for c in &decode_configs() {
        let mut decoder = ChannelDecoder::new();
        for p in payloads {
            let (fast, slow) = both_ways(&mut decoder, kind, p, c);
            prop_assert_eq!(fast, slow);
            for (at, value) in edits {
                if p.len() < 12 {
                    continue;
                }
                // The stamp (4..12), then any 8 bytes from it on.
                for at in [4, 4 + at % (p.len() - 11)] {
                    let mut bytes = p.clone();
                    bytes[at..at + 8].copy_from_slice(value);
                    let (fast, slow) = both_ways(&mut decoder, kind, &bytes, c);
                    prop_assert_eq!(fast, slow);
                }
            }
            let mut bytes = p.clone();
            for m in mutations {
                mutate(&mut bytes, m);
                let (fast, slow) = both_ways(&mut decoder, kind, &bytes, c);
                prop_assert_eq!(fast, slow);
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn the_channel_decoder_agrees_with_the_long_way(
        (kind, payloads, edits, mutations) in kind().prop_flat_map(|k| (
            Just(k),
            prop::collection::vec(payload(k), 1..3),
            prop::collection::vec((any::<usize>(), any::<[u8; 8]>()), 1..6),
            prop::collection::vec(mutation(), 0..4),
        )),
    ) {
        agrees(kind, &payloads, &edits, &mutations)?;
    }

    #[test]
    fn the_channel_decoder_agrees_with_the_long_way_on_wheel_messages(
        payloads in prop::collection::vec(wheel_payload(), 1..3),
        edits in prop::collection::vec((any::<usize>(), any::<[u8; 8]>()), 1..6),
        mutations in prop::collection::vec(mutation(), 0..4),
    ) {
        agrees(MessageType::JointState, &payloads, &edits, &mutations)?;
    }
}

/// A JointState whose name sequence claims 2^32 - 1 elements: an error, no 32 GB allocation.
#[test]
fn huge_sequence_lengths_are_errors_without_allocation() {
    let js = JointState {
        header: header(1, 2, "base"),
        name: vec!["rear_left_wheel_joint".into(), "rear_right_wheel_joint".into()],
        position: vec![1.0, 2.0],
        velocity: vec![3.0, 4.0],
        effort: vec![],
    };
    let good = js.encode(Endian::Little);
    for at in (4..good.len() - 3).step_by(4) {
        for v in [u32::MAX, 1 << 31, (1 << 29) + 1] {
            let mut bad = good.clone();
            bad[at..at + 4].copy_from_slice(&v.to_le_bytes());
            decode_everything(&bad);
        }
    }
    // Payload offsets: CDR header 0..4, stamp 4..12, frame_id length 12..16, "base\0" 16..21,
    // padding to 24, then the name count.
    let mut bad = good.clone();
    bad[24..28].copy_from_slice(&u32::MAX.to_le_bytes());
    let e = measurement_from_cdr(MessageType::JointState, &bad, &DecodeConfig::default()).unwrap_err();
    assert!(e.to_string().contains("name") && e.to_string().contains("4294967295"), "{e}");
    assert!(JointState::decode(&bad).is_err());
}
