//! candump log files (`candump -l`): one frame a line,
//! `(1533226488.228994) can0 0AA#1A2B3C4D5E6F7081`, decoded through the `[can]` mapping
//! ([`CanDecoder`]) into wheel samples and yaw rates, stamped with the log's own clock (the
//! seconds in parentheses, taken exactly to the nanosecond; often time since boot).
//!
//! Identifiers of 3 hex digits are standard (11-bit), of 8 digits extended (29-bit); `ID#R` is a
//! remote frame (no data, ignored), `ID##F<data>` a CAN FD frame (flags nibble, then data): one
//! with the identifier of a mapped classic-CAN message (8 bytes or fewer in the DBC) is another
//! bus's message, counted and skipped ([`CanError::FdFrame`]), not decoded as it. A
//! line that is none of these is counted and skipped ([`CanError::BadLine`]), and so is a mapped
//! frame shorter than its DBC length ([`CanError::ShortFrame`]); the reading goes on. Blank
//! lines are ignored.
//!
//! The whole file is read at open (only the mapped frames are kept, as measurements): a
//! candump + NMEA pair is aligned in time before it is run, which needs both in memory.

use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::Path;
use std::sync::Arc;

use wsnav_core::measurement::Stamped;

use crate::can::{CanDecoder, CanError, EXTENDED_FLAG, format_id};
use crate::event::{Sensor, Skipped, SourceItem};
use crate::reason::DecodeError;
use crate::recording::{ChannelSpec, Recording, sensor_of};
use crate::{Error, Result};

/// One parsed candump line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CandumpFrame<'a> {
    /// The time stamp (ns of the log's clock).
    pub stamp_ns: i64,
    /// The interface (`can0`).
    pub interface: &'a str,
    /// The identifier, bit 31 set for an extended frame.
    pub id: u32,
    /// A remote (RTR) frame: no data.
    pub remote: bool,
    /// A CAN FD frame (`ID##F<data>`).
    pub fd: bool,
    /// The data bytes (up to 8, or 64 for CAN FD).
    pub data: Vec<u8>,
}

/// Seconds with a decimal fraction, exactly to the nanosecond.
pub fn parse_seconds_ns(text: &str) -> Option<i64> {
    let (negative, t) = match text.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, text),
    };
    let (int, frac) = t.split_once('.').unwrap_or((t, ""));
    if int.is_empty() || !int.bytes().all(|b| b.is_ascii_digit()) || !frac.bytes().all(|b| b.is_ascii_digit())
    {
        return None;
    }
    if frac.len() > 9 {
        return None;
    }
    let sec: i64 = int.parse().ok()?;
    let mut nanos: i64 = if frac.is_empty() { 0 } else { frac.parse().ok()? };
    for _ in frac.len()..9 {
        nanos *= 10;
    }
    let ns = sec.checked_mul(1_000_000_000)?.checked_add(nanos)?;
    Some(if negative { -ns } else { ns })
}

fn hex_bytes(text: &str) -> Option<Vec<u8>> {
    if !text.len().is_multiple_of(2) || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    (0..text.len()).step_by(2).map(|i| u8::from_str_radix(&text[i..i + 2], 16).ok()).collect()
}

/// Parse one line of a candump log; `Ok(None)` for a blank line.
pub fn parse_line(line: &str) -> Result<Option<CandumpFrame<'_>>, String> {
    let line = line.trim();
    if line.is_empty() {
        return Ok(None);
    }
    let mut fields = line.split_ascii_whitespace();
    let (Some(stamp), Some(interface), Some(frame)) = (fields.next(), fields.next(), fields.next()) else {
        return Err("not `(seconds) interface ID#DATA`".into());
    };
    // Newer candump versions may append a direction flag (R or T).
    if let Some(extra) = fields.next()
        && !(matches!(extra, "R" | "T") && fields.next().is_none())
    {
        return Err(format!("unexpected text after the frame: '{extra}'"));
    }
    let stamp = stamp
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| format!("time stamp '{stamp}' is not (seconds)"))?;
    let stamp_ns = parse_seconds_ns(stamp)
        .ok_or_else(|| format!("time stamp '({stamp})' is not a number of seconds"))?;
    let (id_text, rest) = frame.split_once('#').ok_or_else(|| format!("frame '{frame}' has no '#'"))?;
    let id = match id_text.len() {
        3 => u32::from_str_radix(id_text, 16).ok().filter(|&id| id <= 0x7FF),
        8 => {
            u32::from_str_radix(id_text, 16).ok().filter(|&id| id <= 0x1FFF_FFFF).map(|id| id | EXTENDED_FLAG)
        }
        _ => None,
    }
    .ok_or_else(|| format!("identifier '{id_text}' is not 3 (standard) or 8 (extended) hex digits"))?;
    let fd_frame = rest.starts_with('#');
    let (remote, data) = if let Some(fd) = rest.strip_prefix('#') {
        // CAN FD: one hex digit of flags, then the data.
        let mut chars = fd.chars();
        if !chars.next().is_some_and(|c| c.is_ascii_hexdigit()) {
            return Err(format!("CAN FD frame '{frame}' has no flags digit"));
        }
        let data = hex_bytes(chars.as_str()).filter(|d| d.len() <= 64);
        (false, data.ok_or_else(|| format!("CAN FD data '{}' is not up to 64 hex bytes", chars.as_str()))?)
    } else if rest.starts_with('R') {
        (true, Vec::new())
    } else {
        let data = hex_bytes(rest).filter(|d| d.len() <= 8);
        (false, data.ok_or_else(|| format!("data '{rest}' is not up to 8 hex bytes"))?)
    };
    Ok(Some(CandumpFrame { stamp_ns, interface, id, remote, fd: fd_frame, data }))
}

/// The clock in file order: a stamp more than this before the previous one is a reset.
const RESET_NS: i64 = 1_000_000_000;

/// Read a candump log through `decoder`: the mapped frames of interface `bus` (or, when `None`,
/// of the one interface that carries them) as measurements on the log's clock.
///
/// Errors: the file cannot be read; it has no candump line at all ([`Error::Format`]); the
/// mapped frames are on more than one interface and no `bus` is set, or not on `bus`
/// ([`Error::Format`], naming the interfaces). Broken lines and short frames are counted in
/// [`Recording::skipped`].
pub fn read(path: &Path, decoder: &CanDecoder, bus: Option<&str>) -> Result<Recording> {
    let file = std::fs::File::open(path).map_err(|source| Error::Io {
        file: path.to_path_buf(),
        action: "open",
        source,
    })?;
    let file_size = file.metadata().map_or(0, |m| m.len());
    let name: Arc<str> = Arc::from(
        path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned()),
    );
    let mut reader = std::io::BufReader::new(file);
    // Per interface: the decoder state and the measurements (decoded per interface, so that two
    // buses never pair each other's wheels).
    let mut per_bus: BTreeMap<String, (CanDecoder, Vec<SourceItem>, Vec<Skipped>)> = BTreeMap::new();
    let mut skipped: Vec<Skipped> = Vec::new();
    let mut frames = 0u64;
    let mut interfaces: BTreeMap<String, u64> = BTreeMap::new();
    let mut line = String::new();
    let mut line_no = 0u64;
    let mut previous_ns: Option<i64> = None;
    let mut clock_jumps = Vec::new();
    loop {
        line.clear();
        let n = reader.read_line(&mut line).map_err(|source| Error::Io {
            file: path.to_path_buf(),
            action: "read",
            source,
        })?;
        if n == 0 {
            break;
        }
        line_no += 1;
        let frame = match parse_line(&line) {
            Ok(Some(f)) => f,
            Ok(None) => continue,
            Err(what) => {
                skipped.push(Skipped {
                    sensor: Sensor::Wheels,
                    topic: Arc::clone(&name),
                    index: line_no - 1,
                    log_time_ns: 0,
                    reason: DecodeError::Can(CanError::BadLine { line: line_no, what }),
                });
                continue;
            }
        };
        frames += 1;
        if let Some(p) = previous_ns
            && frame.stamp_ns < p.saturating_sub(RESET_NS)
        {
            clock_jumps.push(crate::event::ClockJump {
                topic: name.to_string(),
                line: line_no,
                back_ns: p.saturating_sub(frame.stamp_ns),
            });
        }
        previous_ns = Some(frame.stamp_ns);
        *interfaces.entry(frame.interface.to_owned()).or_default() += 1;
        if !decoder.wants(frame.id) || bus.is_some_and(|b| b != frame.interface) {
            continue;
        }
        let entry = per_bus
            .entry(frame.interface.to_owned())
            .or_insert_with(|| (decoder.clone(), Vec::new(), Vec::new()));
        let skip = |reason: CanError| Skipped {
            sensor: Sensor::Wheels,
            topic: Arc::clone(&name),
            index: line_no - 1,
            log_time_ns: frame.stamp_ns.max(0) as u64,
            reason: DecodeError::Can(reason),
        };
        if frame.remote {
            continue;
        }
        if frame.fd
            && let Some(message) = entry.0.classic_message(frame.id)
        {
            let reason =
                CanError::FdFrame { message: message.to_owned(), id: frame.id, len: frame.data.len() };
            entry.2.push(skip(reason));
            continue;
        }
        match entry.0.decode(frame.id, &frame.data) {
            Ok(ms) => {
                for m in ms.into_iter().flatten() {
                    entry.1.push(SourceItem {
                        sensor: sensor_of(&m),
                        index: 0, // numbered per sensor in stamp order by Recording::new
                        log_time_ns: frame.stamp_ns.max(0) as u64,
                        measurement: Stamped { stamp_ns: frame.stamp_ns, value: m },
                    });
                }
            }
            Err(e) => entry.2.push(skip(e)),
        }
    }
    if frames == 0 {
        return Err(Error::Format {
            file: path.to_path_buf(),
            what: if skipped.is_empty() {
                "the file is empty".to_owned()
            } else {
                format!("no line is a candump frame ({}; first: {})", skipped.len(), skipped[0].reason)
            },
        });
    }
    let ids: Vec<String> = decoder.ids().into_iter().map(format_id).collect();
    let (interface, (_, items, bus_skips)) = match (bus, per_bus.len()) {
        (_, 0) => {
            let seen: Vec<String> = interfaces.iter().map(|(i, n)| format!("{i} ({n} frames)")).collect();
            return Err(Error::Format {
                file: path.to_path_buf(),
                what: format!(
                    "no frame with the mapped identifiers {ids:?}{}; the log has: {}",
                    bus.map(|b| format!(" on interface {b}")).unwrap_or_default(),
                    seen.join(", ")
                ),
            });
        }
        (None, n) if n > 1 => {
            let names: Vec<&str> = per_bus.keys().map(String::as_str).collect();
            return Err(Error::Format {
                file: path.to_path_buf(),
                what: format!(
                    "the mapped identifiers {ids:?} are on interfaces {names:?}: set [can] bus to one of them"
                ),
            });
        }
        _ => match per_bus.pop_first() {
            Some(one) => one,
            None => return Err(Error::Format { file: path.to_path_buf(), what: "no interface".into() }),
        },
    };
    skipped.extend(bus_skips);
    skipped.sort_by_key(|s| s.index);
    let (wheels_message, yaw_message) = decoder.message_names();
    let spec = |sensor, message: &str| ChannelSpec {
        sensor,
        topic: format!("{interface}/{message}"),
        schema_name: message.to_owned(),
        schema_encoding: "dbc",
    };
    let mut channels = vec![spec(Sensor::Wheels, wheels_message)];
    channels.extend(yaw_message.map(|m| spec(Sensor::Imu, m)));
    let mut recording = Recording::new(path, file_size, "candump", items, skipped, &channels);
    recording.clock_jumps = clock_jumps;
    Ok(recording)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_parse_as_candump_writes_them() {
        let f = parse_line("(1533226488.228994) can0 0AA#1A2B3C4D5E6F7081\n").unwrap().unwrap();
        assert_eq!(f.stamp_ns, 1_533_226_488_228_994_000);
        assert_eq!((f.interface, f.id, f.remote), ("can0", 0xAA, false));
        assert_eq!(f.data, [0x1A, 0x2B, 0x3C, 0x4D, 0x5E, 0x6F, 0x70, 0x81]);
        let f = parse_line("(46408.5) vcan1 18FEF115#0102 T").unwrap().unwrap();
        assert_eq!((f.stamp_ns, f.id, f.data.len()), (46_408_500_000_000, 0x18FE_F115 | EXTENDED_FLAG, 2));
        assert!(parse_line("(1.0) can0 123#R").unwrap().unwrap().remote);
        assert_eq!(parse_line("(1.0) can0 123#").unwrap().unwrap().data, Vec::<u8>::new());
        assert_eq!(parse_line("(1.0) can0 123##1AABB").unwrap().unwrap().data, [0xAA, 0xBB]);
        assert_eq!(parse_line("   \n").unwrap(), None);
        for bad in [
            "(1.0) can0",
            "1.0 can0 123#00",
            "(1.x) can0 123#00",
            "(1.0) can0 1234#00",
            "(1.0) can0 800#00",
            "(1.0) can0 123#0",
            "(1.0) can0 123#00112233445566778899",
            "(1.0) can0 123#zz",
            "(1.0) can0 123-00",
            "(1.0) can0 123#00 extra",
            "(1.0) can0 123##",
        ] {
            assert!(parse_line(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn seconds_are_exact() {
        assert_eq!(parse_seconds_ns("0.000000001"), Some(1));
        assert_eq!(parse_seconds_ns("12"), Some(12_000_000_000));
        assert_eq!(parse_seconds_ns("-1.5"), Some(-1_500_000_000));
        assert_eq!(parse_seconds_ns("1.0000000001"), None);
        assert_eq!(parse_seconds_ns("99999999999999999999"), None);
        assert_eq!(parse_seconds_ns(".5"), None);
    }
}
