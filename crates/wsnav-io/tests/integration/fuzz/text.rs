//! The text inputs a car gives: candump lines, NMEA files and CAN frames through the RAV4's DBC,
//! arbitrary and mutated. Always a frame, a counted skip or an error; never a panic.

use proptest::prelude::*;
use wsnav_core::measurement::{Measurement, WheelSample};
use wsnav_io::can::CanDecoder;
use wsnav_io::nmea::{self, NmeaOptions};

use super::config;

/// Valid sentence bodies of every kind the reader takes (and one it ignores).
const BODIES: [&str; 7] = [
    "GPRMC,161448.299,A,3743.2598620,N,12228.3383180,W,15.20670,2.1356,020818,,,A",
    "GPGGA,161448.299,3743.2598620,N,12228.3383180,W,1,08,1.0,33.370,M,-29.9,M,,",
    "GPVTG,2.14,T,,M,15.207,N,28.163,K,A",
    "GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1",
    "GPGST,161448.299,1.0,2.0,1.0,0.0,0.5,0.7,1.5",
    "GNGGA,235959.90,0000.0000,S,00000.0000,E,2,12,0.6,-5.0,M,,M,,",
    "GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00",
];

/// Characters that stress the field parsers.
const NASTY: [char; 14] =
    [',', '*', '$', '.', '-', '+', 'e', 'N', '9', '0', ' ', '\u{e9}', '\u{1F697}', '\0'];

/// One edit of a sentence body: replace, insert or delete a character, or cut it short.
#[derive(Clone, Debug)]
enum Edit {
    Replace(usize, char),
    Insert(usize, char),
    Delete(usize),
    Cut(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    let c = prop::sample::select(NASTY.to_vec());
    prop_oneof![
        (any::<usize>(), c.clone()).prop_map(|(i, c)| Edit::Replace(i, c)),
        (any::<usize>(), c).prop_map(|(i, c)| Edit::Insert(i, c)),
        any::<usize>().prop_map(Edit::Delete),
        any::<usize>().prop_map(Edit::Cut),
    ]
}

fn apply(body: &str, edits: &[Edit]) -> String {
    let mut chars: Vec<char> = body.chars().collect();
    for e in edits {
        let n = chars.len().max(1);
        match *e {
            Edit::Replace(i, c) if !chars.is_empty() => chars[i % n] = c,
            Edit::Insert(i, c) => chars.insert(i % (chars.len() + 1), c),
            Edit::Delete(i) if !chars.is_empty() => {
                chars.remove(i % n);
            }
            Edit::Cut(i) => chars.truncate(i % n),
            _ => {}
        }
    }
    chars.into_iter().collect()
}

/// A line of the file: a mutated sentence with its checksum recomputed (so that the fields are
/// parsed), or left as it came (a checksum error, or no sentence at all).
fn line() -> impl Strategy<Value = String> {
    (0..BODIES.len(), prop::collection::vec(edit(), 0..4), any::<bool>()).prop_map(|(k, edits, fix_sum)| {
        let body = apply(BODIES[k], &edits);
        if fix_sum { nmea::sentence(&body) } else { format!("${body}*00") }
    })
}

fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let path = crate::util::temp_path(&format!("fuzz-{name}"));
    std::fs::write(&path, text).unwrap();
    path
}

fn rav4_decoder() -> CanDecoder {
    CanDecoder::new(&crate::comma2k19::rav4_can()).unwrap()
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn nmea_files_of_mutated_sentences_read_or_fail_cleanly(
        lines in prop::collection::vec(line(), 1..40),
        crlf in any::<bool>(),
    ) {
        let text = lines.join(if crlf { "\r\n" } else { "\n" });
        let path = temp_file("mutated.nmea", &text);
        match nmea::read(&path, &NmeaOptions::default()) {
            Ok(r) => {
                // What is read is a place on the earth and a finite velocity.
                for i in &r.items {
                    match i.measurement.value {
                        // (A NaN altitude is "no altitude", which the filters take.)
                        Measurement::GnssFix(f) => prop_assert!(
                            f.position.lat_deg.abs() <= 90.0
                                && f.position.lon_deg.abs() <= 180.0
                                && !f.position.alt_m.is_infinite(),
                            "{:?}", i.measurement
                        ),
                        Measurement::GnssVelocity(v) => {
                            prop_assert!(v.east_mps.is_finite() && v.north_mps.is_finite(), "{:?}", i.measurement);
                        }
                        other => prop_assert!(false, "NMEA gave {other:?}"),
                    }
                }
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn candump_lines_of_any_text_parse_or_are_refused(
        line in prop_oneof![
            ".{0,80}",
            "\\([0-9]{1,12}\\.[0-9]{0,8}\\) [a-z0-9]{0,6} [0-9A-Fa-f]{0,9}#[0-9A-Fa-fR]{0,20}[ a-z]{0,4}",
        ],
    ) {
        if let Ok(Some(frame)) = wsnav_io::candump::parse_line(&line) {
            prop_assert!(frame.data.len() <= 8, "{line:?}: {} bytes", frame.data.len());
        }
    }

    #[test]
    fn can_frames_of_any_length_decode_or_are_counted(
        id in prop_oneof![Just(0xAA_u32), Just(0x24_u32), any::<u32>()],
        data in prop::collection::vec(any::<u8>(), 0..12),
    ) {
        let mut decoder = rav4_decoder();
        if let Ok(measurements) = decoder.decode(id, &data) {
            for m in measurements.into_iter().flatten() {
                let finite = match m {
                    Measurement::Wheels(WheelSample::Speeds { left_mps, right_mps }) => {
                        left_mps.is_finite() && right_mps.is_finite()
                    }
                    Measurement::Gyro { yaw_rate_radps } => yaw_rate_radps.is_finite(),
                    _ => false,
                };
                prop_assert!(finite, "{id:#x} {data:02x?}: {m:?}");
            }
        }
    }
}

/// Found by `nmea_files_of_mutated_sentences_read_or_fail_cleanly`: a non-ASCII character where
/// the talker belongs panicked on a byte slice inside it. Now it is a sentence the reader does
/// not take, as a `GSV`: nothing read from it, and the valid sentence after it still read.
#[test]
fn regression_a_non_ascii_talker_is_not_a_panic() {
    for body in ["\u{1F697}P", "G\u{e9}GGA", "\u{e9}PGGA,161448.299"] {
        let text = format!("{}\n{}\n", nmea::sentence(body), nmea::sentence(BODIES[1]));
        let path = temp_file("non-ascii.nmea", &text);
        let r = nmea::read(&path, &NmeaOptions::default()).unwrap();
        assert_eq!(r.items.len(), 1, "{body:?}: {:?}", r.items);
        assert!(matches!(r.items[0].measurement.value, Measurement::GnssFix(_)));
        std::fs::remove_file(&path).unwrap();
    }
}

/// A DBC with the two wheel signals laid out as given: `(start, length, order @0/@1, signed,
/// factor, offset)` each, the message `dlc` bytes long, the unit `unit`.
fn wheel_dbc(dlc: u32, unit: &str, signals: [(u32, u32, u8, bool, &str, &str); 2]) -> String {
    let sg = |name: &str, (start, len, order, signed, factor, offset): (u32, u32, u8, bool, &str, &str)| {
        let sign = if signed { '-' } else { '+' };
        format!(" SG_ {name} : {start}|{len}@{order}{sign} ({factor},{offset}) [0|0] \"{unit}\" XXX\n")
    };
    format!(
        "VERSION \"\"\n\nBS_:\n\nBU_: XXX\n\nBO_ 170 WHEEL_SPEEDS: {dlc} XXX\n{}{}",
        sg("WHEEL_SPEED_RL", signals[0]),
        sg("WHEEL_SPEED_RR", signals[1])
    )
}

fn signal() -> impl Strategy<Value = (u32, u32, u8, bool, &'static str, &'static str)> {
    let number = prop::sample::select(vec!["1", "0.01", "-0.5", "0", "1e300", "-1e-300", "65535"]);
    (0..80_u32, 0..70_u32, 0..2_u8, any::<bool>(), number.clone(), number)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn dbc_signal_layouts_of_any_shape_resolve_or_are_refused(
        dlc in 0..10_u32,
        unit in prop::sample::select(vec!["km/h", "m/s", "rpm", "deg/s", "", "furlong"]),
        left in signal(),
        right in signal(),
        frames in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..10), 1..8),
    ) {
        let path = temp_file("layout.dbc", &wheel_dbc(dlc, unit, [left, right]));
        let config = wsnav_io::can::CanConfig {
            dbc: path.clone(),
            yaw_rate: None,
            ..crate::comma2k19::rav4_can()
        };
        if let Ok(mut decoder) = CanDecoder::new(&config) {
            for data in &frames {
                // A value, or a counted error (a short frame); never a panic. Values past f64
                // (factor 1e300) are the filters' to refuse as non-finite.
                let _ = decoder.decode(170, data);
            }
        }
        std::fs::remove_file(&path).unwrap();
    }
}

#[test]
fn the_layout_dbc_of_the_fuzz_target_resolves_when_sane() {
    let sane = (38, 15, 0, false, "0.01", "-67.67");
    let path = temp_file("sane.dbc", &wheel_dbc(8, "km/h", [(54, 15, 0, false, "0.01", "-67.67"), sane]));
    let config =
        wsnav_io::can::CanConfig { dbc: path.clone(), yaw_rate: None, ..crate::comma2k19::rav4_can() };
    let mut decoder = CanDecoder::new(&config).unwrap();
    let [wheels, _] = decoder.decode(170, &[0x25, 0xB5, 0x25, 0xB5, 0x25, 0xA0, 0x25, 0x8D]).unwrap();
    assert!(matches!(wheels, Some(Measurement::Wheels(WheelSample::Speeds { .. }))), "{wheels:?}");
    std::fs::remove_file(&path).unwrap();
}
