//! `McapSource::open` and a full iteration over mutated valid logs: bytes flipped in the header,
//! chunks and summary, truncations, duplicated and deleted records, record lengths set huge.
//! Never a panic; iteration terminates; it yields at most what was written (each yielded
//! measurement one that was written, in order); damage that is detectable (a truncation, a
//! flipped byte inside a chunk) ends the iteration with an error.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use proptest::prelude::*;
use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_io::schema::MessageType;
use wsnav_io::source::TopicConfig;
use wsnav_io::{McapSource, Ros2LogWriter, SourceEvent};

use super::config;
use crate::util::temp_path;

/// Measurements in stamp order: wheels at 100 Hz, gyro at 50 Hz, fix and velocity at 5 Hz.
fn measurements(n_wheels: i64) -> Vec<Stamped<Measurement>> {
    let mut out = Vec::new();
    for i in 0..n_wheels {
        let stamp_ns = 1_000_000_000 + i * 10_000_000;
        let x = i as f64 * 0.3;
        out.push(Stamped {
            stamp_ns,
            value: Measurement::Wheels(WheelSample::Angles { left_rad: x, right_rad: x * 1.001 }),
        });
        if i % 2 == 0 {
            out.push(Stamped { stamp_ns, value: Measurement::Gyro { yaw_rate_radps: 0.01 } });
        }
        if i % 20 == 0 {
            let position = Geodetic { lat_deg: 37.0, lon_deg: -122.0 + i as f64 * 1e-7, alt_m: 3.0 };
            out.push(Stamped {
                stamp_ns,
                value: Measurement::GnssFix(GnssFix { position, sigma_east_m: 0.5, sigma_north_m: 0.5 }),
            });
            out.push(Stamped {
                stamp_ns,
                value: Measurement::GnssVelocity(GnssVelocity {
                    east_mps: 10.0,
                    north_mps: 0.0,
                    sigma_mps: 0.1,
                }),
            });
        }
    }
    out
}

/// One base log: its bytes, the measurements in it, and the chunks' data ranges.
struct Base {
    name: &'static str,
    bytes: Vec<u8>,
    written: Vec<Stamped<Measurement>>,
    chunk_data: Vec<(usize, usize)>,
}

/// The same measurements as a small-chunk log through the plain mcap writer.
fn small_chunks(path: &std::path::Path, compression: Option<mcap::Compression>, ms: &[Stamped<Measurement>]) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(compression)
        .chunk_size(Some(1024))
        .create(f)
        .unwrap();
    let mut ids = BTreeMap::new();
    for m in ms {
        let (topic, kind) = match m.value {
            Measurement::Wheels(_) => ("/joint_states", MessageType::JointState),
            Measurement::GnssFix(_) => ("/gps/fix", MessageType::NavSatFix),
            Measurement::GnssVelocity(_) | Measurement::GnssSpeed(_) => {
                ("/gps/fix_velocity", MessageType::TwistWithCovarianceStamped)
            }
            Measurement::Gyro { .. } => ("/imu/data", MessageType::Imu),
        };
        let id = *ids.entry(topic).or_insert_with(|| {
            let s = w.add_schema(kind.name(), "ros2msg", kind.definition().as_bytes()).unwrap();
            w.add_channel(s, topic, "cdr", &BTreeMap::new()).unwrap()
        });
        let data = encode(m);
        let log_time = m.stamp_ns as u64;
        let header =
            mcap::records::MessageHeader { channel_id: id, sequence: 0, log_time, publish_time: log_time };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

/// The CDR payload `Ros2LogWriter` writes for `m` (read back from a one-message log).
fn encode(m: &Stamped<Measurement>) -> Vec<u8> {
    static N: AtomicU64 = AtomicU64::new(0);
    let path = temp_path(&format!("fuzz-encode-{}.mcap", N.fetch_add(1, Ordering::Relaxed)));
    let mut w = Ros2LogWriter::create(&path).unwrap();
    w.write(m).unwrap();
    w.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    mcap::MessageStream::new(&bytes).unwrap().next().unwrap().unwrap().data.into_owned()
}

fn chunk_data(bytes: &[u8]) -> Vec<(usize, usize)> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let start = c.compressed_data_offset().unwrap() as usize;
            (start, start + c.compressed_size as usize)
        })
        .collect()
}

fn bases() -> &'static [Base] {
    static BASES: OnceLock<Vec<Base>> = OnceLock::new();
    BASES.get_or_init(|| {
        let written = measurements(300);
        let path = temp_path("fuzz-base-ros2.mcap");
        let mut w = Ros2LogWriter::create(&path).unwrap();
        for m in &written {
            w.write(m).unwrap();
        }
        w.finish().unwrap();
        let mut out = Vec::new();
        let bytes = std::fs::read(&path).unwrap();
        out.push(Base {
            name: "ros2-writer-zstd",
            chunk_data: chunk_data(&bytes),
            bytes,
            written: written.clone(),
        });
        for (name, c) in [("small-chunks-none", None), ("small-chunks-lz4", Some(mcap::Compression::Lz4))] {
            let path = temp_path(&format!("fuzz-base-{name}.mcap"));
            small_chunks(&path, c, &written);
            let bytes = std::fs::read(&path).unwrap();
            out.push(Base { name, chunk_data: chunk_data(&bytes), bytes, written: written.clone() });
        }
        for b in &out {
            let (items, error) = read(&b.bytes, "fuzz-base-check.mcap").expect("the base log opens");
            assert!(error.is_none(), "{}: {error:?}", b.name);
            assert_eq!(items, b.written, "{}", b.name);
        }
        out
    })
}

/// Top-level records after the magic: (start, end) of each (opcode, length, body).
fn records(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap());
        let Some(end) = usize::try_from(len).ok().and_then(|l| (at + 9).checked_add(l)) else {
            break;
        };
        if end > bytes.len() {
            break;
        }
        out.push((at, end));
        at = end;
    }
    out
}

#[derive(Clone, Debug)]
enum Mutation {
    /// XOR a byte anywhere.
    Flip(usize, u8),
    /// XOR a byte inside a chunk's (compressed) data: always detectable.
    FlipInChunk(usize, usize, u8),
    /// XOR a byte in the first 64 bytes (magic, header).
    FlipInHeader(usize, u8),
    /// XOR a byte in the last 25% (summary, footer).
    FlipInSummary(usize, u8),
    /// Cut the file: always detectable.
    Truncate(usize),
    /// Copy a top-level record right after itself.
    DuplicateRecord(usize),
    /// Remove a top-level record.
    DeleteRecord(usize),
    /// Set a top-level record's length field.
    RecordLength(usize, u64),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let huge = prop::sample::select(vec![
        u64::MAX,
        u64::MAX - 8,
        u64::MAX / 2,
        1 << 40,
        1 << 32,
        1 << 31,
        0,
        1,
        7,
        1 << 20,
    ]);
    prop_oneof![
        2 => (any::<usize>(), 1u8..=255).prop_map(|(i, m)| Mutation::Flip(i, m)),
        3 => (any::<usize>(), any::<usize>(), 1u8..=255).prop_map(|(c, i, m)| Mutation::FlipInChunk(c, i, m)),
        1 => (any::<usize>(), 1u8..=255).prop_map(|(i, m)| Mutation::FlipInHeader(i, m)),
        1 => (any::<usize>(), 1u8..=255).prop_map(|(i, m)| Mutation::FlipInSummary(i, m)),
        3 => any::<usize>().prop_map(Mutation::Truncate),
        1 => any::<usize>().prop_map(Mutation::DuplicateRecord),
        1 => any::<usize>().prop_map(Mutation::DeleteRecord),
        2 => (any::<usize>(), huge).prop_map(|(i, v)| Mutation::RecordLength(i, v)),
    ]
}

/// What a mutation promises about the outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Expect {
    /// Undetectable in general (e.g. a flipped statistics count): only the universal checks.
    Anything,
    /// Detectable damage: the open fails or iteration ends with an error.
    Error,
    /// A flipped byte in a chunk: an error, or exactly what was written (the flip changed
    /// nothing that is read, e.g. padding); never different measurements without an error.
    ErrorOrIntact,
    /// Records duplicated: each may be read once more.
    Duplicates,
}

fn apply(base: &Base, m: &Mutation) -> (Vec<u8>, Expect) {
    let mut b = base.bytes.clone();
    let len = b.len();
    if len == 0 {
        return (b, Expect::Anything);
    }
    let expect = match *m {
        Mutation::Flip(i, x) => {
            b[i % len] ^= x;
            Expect::Anything
        }
        Mutation::FlipInChunk(c, i, x) => {
            let (s, e) = base.chunk_data[c % base.chunk_data.len()];
            if e > len {
                return (b, Expect::Anything);
            }
            b[s + i % (e - s)] ^= x;
            Expect::ErrorOrIntact
        }
        Mutation::FlipInHeader(i, x) => {
            b[i % len.min(64)] ^= x;
            Expect::Anything
        }
        Mutation::FlipInSummary(i, x) => {
            b[len - 1 - i % (len / 4).max(1)] ^= x;
            Expect::Anything
        }
        Mutation::Truncate(i) => {
            b.truncate(i % len);
            Expect::Error
        }
        Mutation::DuplicateRecord(i) => {
            let r = records(&b);
            let Some(&(s, e)) = r.get(i % r.len().max(1)) else { return (b, Expect::Anything) };
            let copy = b[s..e].to_vec();
            b.splice(e..e, copy);
            Expect::Duplicates
        }
        Mutation::DeleteRecord(i) => {
            let r = records(&b);
            let Some(&(s, e)) = r.get(i % r.len().max(1)) else { return (b, Expect::Anything) };
            b.drain(s..e);
            Expect::Anything
        }
        Mutation::RecordLength(i, v) => {
            let r = records(&b);
            let Some(&(s, _)) = r.get(i % r.len().max(1)) else { return (b, Expect::Anything) };
            b[s + 1..s + 9].copy_from_slice(&v.to_le_bytes());
            Expect::Anything
        }
    };
    (b, expect)
}

/// Open and drain `bytes` written to a temp file; `None` when the open fails. Asserts the
/// source's protocol: measurements and skips, then at most one error, then nothing; and a
/// bounded number of events.
fn read(bytes: &[u8], name: &str) -> Option<(Vec<Stamped<Measurement>>, Option<String>)> {
    let path: PathBuf = temp_path(name);
    super::cdr::reset_largest_allocation();
    std::fs::write(&path, bytes).unwrap();
    let source = McapSource::open(&path, &TopicConfig::default());
    let result = source.ok().map(|source| {
        let (mut items, mut events) = (Vec::new(), 0usize);
        let mut error = None;
        for event in source {
            events += 1;
            assert!(events <= 100_000, "iteration does not end");
            assert!(error.is_none(), "an event after the error");
            match event {
                Ok(SourceEvent::Measurement(m)) => items.push(m.measurement),
                Ok(SourceEvent::Skipped(_)) => {}
                Err(e) => {
                    let text = e.to_string();
                    assert!(text.contains(name), "the error names the file: {text}");
                    error = Some(text);
                }
            }
        }
        (items, error)
    });
    let _ = std::fs::remove_file(&path);
    super::cdr::assert_no_absurd_allocation();
    result
}

static CASE: AtomicU64 = AtomicU64::new(0);

fn check(base: &Base, mutations: &[Mutation]) -> Result<(), TestCaseError> {
    let mut bytes = base.bytes.clone();
    let mut expect = Expect::Anything;
    for m in mutations {
        let tmp = Base { name: base.name, bytes, written: Vec::new(), chunk_data: base.chunk_data.clone() };
        // Chunk ranges are those of the base: only meaningful for the first mutation.
        let (b, e) = if matches!(m, Mutation::FlipInChunk(..)) && expect != Expect::Anything {
            (tmp.bytes.clone(), Expect::Anything)
        } else {
            apply(&tmp, m)
        };
        bytes = b;
        expect = match (expect, e) {
            (Expect::Anything, e) if mutations.len() == 1 => e,
            (_, Expect::Duplicates) | (Expect::Duplicates, _) => Expect::Duplicates,
            _ => Expect::Anything,
        };
    }
    let name = format!("fuzz-mcap-{}.mcap", CASE.fetch_add(1, Ordering::Relaxed));
    if std::env::var_os("WSNAV_FUZZ_TRACE").is_some() {
        eprintln!("case {name}: base {}, {mutations:?}", base.name);
    }
    let Some((items, error)) = read(&bytes, &name) else {
        return Ok(());
    };
    // Each duplicated record (a chunk, in the worst case all of them) may be read once more.
    let copies = 1 + mutations.iter().filter(|m| matches!(m, Mutation::DuplicateRecord(_))).count();
    let limit = copies * base.written.len();
    prop_assert!(
        items.len() <= limit,
        "{}: {} measurements from {} written",
        base.name,
        items.len(),
        base.written.len()
    );
    if expect == Expect::Error {
        prop_assert!(
            error.is_some(),
            "{}: {mutations:?} read {} measurements and no error",
            base.name,
            items.len()
        );
    }
    if expect == Expect::ErrorOrIntact && error.is_none() {
        prop_assert!(
            items == base.written,
            "{}: {mutations:?} changed the measurements without an error",
            base.name
        );
    }
    if let [Mutation::Truncate(_)] = mutations {
        prop_assert_eq!(&items[..], &base.written[..items.len()], "a truncated log yields a prefix");
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn one_mutation_never_panics_and_detectable_damage_is_an_error(
        base in 0usize..3,
        m in mutation(),
    ) {
        check(&bases()[base], &[m])?;
    }

    #[test]
    fn several_mutations_never_panic(
        base in 0usize..3,
        ms in prop::collection::vec(mutation(), 2..6),
    ) {
        check(&bases()[base], &ms)?;
    }
}

#[test]
fn every_truncation_point_of_a_small_log_is_an_error() {
    let base = &bases()[1];
    let step = (base.bytes.len() / 300).max(1);
    for cut in (0..base.bytes.len()).step_by(step) {
        check(base, &[Mutation::Truncate(cut)]).unwrap();
    }
}

/// Failures the fuzzer found, as named tests with their minimal inputs. Those that still fail
/// are ignored with the bug named (the fix belongs in src/source.rs, not owned by these tests);
/// the crash cases run in a child process (this test binary, running only that test) so an
/// abort cannot take the test binary down. The two record-length cases panicked / aborted until
/// 081aa0e gave the mcap readers a record-length limit (they ran `wsnav-cli run` as the child
/// and checked its exit code 3 until the reader became `wsnav-io`); the damaged log without
/// sensor channels iterated nothing and no error until 33ac6f8.
mod regressions {
    use std::process::Command;

    use wsnav_io::{Error, McapSource, TopicConfig};

    use super::{Mutation, apply, bases, read, records};
    use crate::util::temp_path;

    /// The fuzzer's minimal input: the small-chunk uncompressed log with record number
    /// `11803988611956497780 mod n` given length `value`.
    fn record_length_case(value: u64, name: &str) -> std::path::PathBuf {
        let base = &bases()[1];
        let (bytes, _) = apply(base, &Mutation::RecordLength(11_803_988_611_956_497_780, value));
        let n = records(&base.bytes).len();
        let path = temp_path(name);
        std::fs::write(&path, &bytes).unwrap();
        eprintln!("record {} of {n} given length {value}", 11_803_988_611_956_497_780usize % n);
        path
    }

    /// Run the test `name` of this module in a child process and check that it passed; in that
    /// child (`WSNAV_TEST_CHILD` set), run `body`.
    fn in_child(name: &str, body: impl FnOnce()) {
        if std::env::var_os("WSNAV_TEST_CHILD").is_some() {
            body();
            return;
        }
        let test = format!("{}::{name}", module_path!().split_once("::").map_or(module_path!(), |p| p.1));
        let o = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", &test, "--nocapture", "--test-threads=1"])
            .env("WSNAV_TEST_CHILD", "1")
            .output()
            .unwrap();
        let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert!(
            o.status.success() && out.contains("1 passed"),
            "{test} in a child: {}\n{out}\n{err}",
            o.status
        );
    }

    /// Open and drain `path`: the error that ended it, which must be one the CLI exits 3 for
    /// (the file unreadable, not MCAP, truncated or corrupt) and name the file.
    fn final_error(path: &std::path::Path) -> Error {
        let e = match McapSource::open(path, &TopicConfig::default()) {
            Err(e) => e,
            Ok(source) => match source.last() {
                Some(Err(e)) => e,
                other => panic!("no error at the end: {other:?}"),
            },
        };
        assert!(matches!(e, Error::Corrupt { .. } | Error::NotMcap { .. } | Error::Io { .. }), "{e:?}");
        let name = path.file_name().unwrap().to_str().unwrap();
        assert!(e.to_string().contains(name), "{e}");
        e
    }

    #[test]
    fn a_record_length_of_u64_max_is_an_error_not_a_panic() {
        in_child("a_record_length_of_u64_max_is_an_error_not_a_panic", || {
            final_error(&record_length_case(u64::MAX, "regression-len-max.mcap"));
        });
    }

    #[test]
    fn a_record_length_of_2_pow_40_is_an_error_not_an_abort() {
        in_child("a_record_length_of_2_pow_40_is_an_error_not_an_abort", || {
            final_error(&record_length_case(1 << 40, "regression-len-2e40.mcap"));
        });
    }

    /// The minimal truncation: 439 bytes of the small-chunk log (header and schema records, no
    /// channel yet).
    #[test]
    fn a_damaged_log_without_sensor_channels_ends_with_an_error() {
        let base = &bases()[1];
        let path = temp_path("regression-cut-439.mcap");
        std::fs::write(&path, &base.bytes[..439]).unwrap();
        let source = McapSource::open(&path, &TopicConfig::default()).unwrap();
        assert!(source.info().scan_error.is_some());
        let last = source.last();
        assert!(matches!(last, Some(Err(_))), "{last:?}");
    }

    /// The fuzzer's case: the lz4 small-chunk log with bit 6 of one summary byte flipped (a
    /// length field). mcap 0.26's summary reader reserved the declared u32 length before reading
    /// it (1073741827 bytes here, up to 4 GiB); `src/records.rs` checks lengths against the
    /// summary's bytes first.
    #[test]
    fn a_flipped_bit_in_a_summary_length_reserves_no_gigabytes() {
        let base = &bases()[2];
        let (bytes, _) = apply(base, &Mutation::FlipInSummary(8_258_862_430_315_824_719, 64));
        super::super::cdr::reset_largest_allocation();
        let _ = read(&bytes, "regression-summary-bit.mcap");
        let largest = super::super::cdr::largest_allocation();
        assert!(largest < 64 << 20, "an allocation of {largest} bytes for a {} byte file", bytes.len());
        // libFuzzer's case (tests/fixtures/README.md): 4109694196 bytes requested.
        let fixture = crate::util::fixture("regression_chunk_index_string_4gb.mcap");
        super::super::cdr::reset_largest_allocation();
        let _ = read(&std::fs::read(fixture).unwrap(), "regression-libfuzz-oom.mcap");
        let largest = super::super::cdr::largest_allocation();
        assert!(largest < 64 << 20, "an allocation of {largest} bytes for the libFuzzer case");
    }

    /// The case a random seed found (session 2): a chunk duplicated twice, then the log cut,
    /// reads every copy: 3 x 480 measurements. The property's bound allowed only one duplicate;
    /// it now allows one more copy per duplication.
    #[test]
    fn two_duplicated_chunks_read_three_times_within_the_bound() {
        let base = &bases()[0];
        let ms = [
            Mutation::DuplicateRecord(2_566_888_245_558_295_715),
            Mutation::Truncate(4_394_818_500_727_094_237),
            Mutation::DuplicateRecord(5_706_909_519_450_289),
        ];
        super::check(base, &ms).unwrap();
    }

    /// A case a random seed found in the harness itself: a header flip after a cut to a few
    /// bytes indexed past the end (the mutation, not the reader, panicked).
    #[test]
    fn mutations_of_a_log_cut_to_a_few_bytes_stay_inside_it() {
        let base = &bases()[0];
        let ms = [
            Mutation::Truncate(3_318_680_064_340_241_331),
            Mutation::Flip(0, 1),
            Mutation::FlipInHeader(17_173_489_734, 1),
            Mutation::FlipInSummary(7, 1),
        ];
        super::check(base, &ms).unwrap();
    }

    /// The fuzzer's case: one byte of the zstd chunk of the `Ros2LogWriter` log flipped
    /// (FlipInChunk(0, 14843139751265633081, 41)); mcap's IndexedReader checks no chunk CRC and
    /// handed out changed measurements, `src/chunks.rs` does. The search below finds such a byte
    /// whatever zstd's exact output is.
    #[test]
    fn a_flipped_byte_in_a_compressed_chunk_is_an_error() {
        let base = &bases()[0];
        let (s, e) = base.chunk_data[0];
        let step = ((e - s) / 200).max(1);
        for at in (s..e).step_by(step) {
            let mut bytes = base.bytes.clone();
            bytes[at] ^= 0x29;
            if let Some((items, None)) = read(&bytes, "regression-flip.mcap") {
                assert!(items == base.written, "byte {at} ^ 41 changed the measurements without an error");
            }
        }
    }
}
