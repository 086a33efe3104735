//! Opening an MCAP log: the header, the summary (or a scan of a file without one), the channels
//! and their schemas, and which channel feeds which sensor.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use super::{RECORD_LIMIT, TopicConfig};
use crate::event::{ChannelInfo, LogInfo, RefusedChannel, Sensor};
use crate::linear::LinearReader;
use crate::records;
use crate::schema::{MESSAGE_ENCODING, MessageType, SCHEMA_ENCODING};
use crate::{Error, Result};

pub(super) fn io_err<'a>(file: &'a Path, action: &'static str) -> impl FnOnce(std::io::Error) -> Error + 'a {
    move |source| Error::Io { file: file.to_path_buf(), action, source }
}

/// Parse the MCAP header record that follows the magic: (profile, library).
pub(super) fn read_header_record(file: &mut File) -> Option<(String, String)> {
    let mut head = [0u8; 9];
    file.read_exact(&mut head).ok()?;
    let len = u64::from_le_bytes(head[1..9].try_into().ok()?);
    if head[0] != records::OP_HEADER || len > 1 << 20 {
        return None;
    }
    let mut body = vec![0u8; usize::try_from(len).ok()?];
    file.read_exact(&mut body).ok()?;
    let mut f = records::Fields::new(&body);
    let mut string = |what| {
        let n = f.u32(what).ok()? as usize;
        Some(String::from_utf8_lossy(f.take(n, what).ok()?).into_owned())
    };
    Some((string("profile")?, string("library")?))
}

/// The summary section the footer points to, parsed (`Ok(None)` when the footer says there is
/// none). Its bytes are bounded by the file; a CRC mismatch is an error.
pub(super) fn read_summary(
    file: &mut File,
    size: u64,
) -> core::result::Result<Option<records::Summary>, String> {
    let tail_len = records::FOOTER_AND_MAGIC_LEN as u64;
    if size < 8 + tail_len {
        return Err("the file is too short for a footer".into());
    }
    let footer_at = size - tail_len;
    let mut tail = vec![0u8; records::FOOTER_AND_MAGIC_LEN];
    file.seek(SeekFrom::Start(footer_at))
        .and_then(|_| file.read_exact(&mut tail))
        .map_err(|e| e.to_string())?;
    let Some((start, crc)) = records::footer(&tail)? else {
        return Ok(None);
    };
    if start < 8 || start > footer_at {
        return Err(format!("the footer puts the summary at byte {start}, outside the file"));
    }
    let len = usize::try_from(footer_at - start).ok().filter(|&n| n <= RECORD_LIMIT).ok_or_else(|| {
        format!("the summary of {} bytes is over the {RECORD_LIMIT}-byte limit", footer_at - start)
    })?;
    let mut section = vec![0u8; len];
    file.seek(SeekFrom::Start(start))
        .and_then(|_| file.read_exact(&mut section))
        .map_err(|e| e.to_string())?;
    if crc != 0 {
        // The CRC covers the summary and the footer up to its CRC field (MCAP spec, "Footer").
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&section);
        hasher.update(&tail[..1 + 8 + 16]);
        let got = hasher.finalize();
        if got != crc {
            return Err(format!(
                "summary CRC mismatch: the bytes hash to {got:#010x}, the footer says {crc:#010x}"
            ));
        }
    }
    records::summary(&section).map(Some)
}

pub(super) fn channel_info(c: &records::Channel, schemas: &BTreeMap<u16, records::Schema>) -> ChannelInfo {
    let schema = schemas.get(&c.schema_id);
    ChannelInfo {
        id: c.id,
        topic: c.topic.clone(),
        schema_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
        schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
        message_encoding: c.message_encoding.clone(),
        message_count: None,
        first_log_time_ns: None,
        last_log_time_ns: None,
        sensor: None,
    }
}

/// Channels whose `ros2msg` schema text has another field layout than the one decoded for
/// their type, with why.
pub(super) fn layout_problems(
    channels: &BTreeMap<u16, records::Channel>,
    schemas: &BTreeMap<u16, records::Schema>,
) -> BTreeMap<u16, String> {
    channels
        .values()
        .filter_map(|c| {
            let schema = schemas.get(&c.schema_id).filter(|s| s.encoding == SCHEMA_ENCODING)?;
            let problem = MessageType::from_name(&schema.name)?.layout_mismatch(&schema.data)?;
            Some((c.id, problem.to_string()))
        })
        .collect()
}

pub(super) fn info_from_summary(info: &mut LogInfo, summary: &records::Summary) {
    let mut channels: Vec<ChannelInfo> =
        summary.channels.values().map(|c| channel_info(c, &summary.schemas)).collect();
    channels.sort_by_key(|c| c.id);
    let stats = summary.statistics.as_ref();
    for c in &mut channels {
        if let Some(stats) = stats {
            c.message_count = Some(stats.channel_message_counts.get(&c.id).copied().unwrap_or(0));
        }
        for chunk in summary.chunk_indexes.iter().filter(|k| k.channels.contains(&c.id)) {
            c.first_log_time_ns = Some(
                c.first_log_time_ns.map_or(chunk.message_start_time, |t| t.min(chunk.message_start_time)),
            );
            c.last_log_time_ns =
                Some(c.last_log_time_ns.map_or(chunk.message_end_time, |t| t.max(chunk.message_end_time)));
        }
    }
    let mut compressions: Vec<String> = Vec::new();
    for chunk in &summary.chunk_indexes {
        if !compressions.contains(&chunk.compression) {
            compressions.push(chunk.compression.clone());
        }
    }
    if let Some(stats) = stats {
        info.message_count = Some(stats.message_count);
        if stats.message_count > 0 {
            info.start_log_time_ns = Some(stats.message_start_time);
            info.end_log_time_ns = Some(stats.message_end_time);
        }
    } else if !summary.chunk_indexes.is_empty() {
        info.start_log_time_ns = summary.chunk_indexes.iter().map(|c| c.message_start_time).min();
        info.end_log_time_ns = summary.chunk_indexes.iter().map(|c| c.message_end_time).max();
    }
    info.channels = channels;
    info.compressions = compressions;
}

/// Scan an unindexed file: channels, counts, exact first/last log times, and where it stops;
/// returns the channels' layout problems.
pub(super) fn scan(info: &mut LogInfo) -> Result<BTreeMap<u16, String>> {
    let mut reader = LinearReader::open(&info.file, RECORD_LIMIT)?;
    // Per channel id: (count, first, last log time).
    let mut seen: BTreeMap<u16, (u64, u64, u64)> = BTreeMap::new();
    let mut total = 0u64;
    while let Some((id, t, _)) = reader.next_message() {
        total += 1;
        let e = seen.entry(id).or_insert((0, t, t));
        *e = (e.0 + 1, e.1.min(t), e.2.max(t));
    }
    if let Some(e) = reader.take_error() {
        info.scan_error = Some(match e {
            Error::Corrupt { offset: Some(at), what, .. } => format!("at byte {at}: {what}"),
            other => other.to_string(),
        });
    }
    let mut channels: Vec<ChannelInfo> = reader
        .channels
        .values()
        .map(|c| {
            let counts = seen.get(&c.id);
            ChannelInfo {
                message_count: Some(counts.map_or(0, |c| c.0)),
                first_log_time_ns: counts.map(|c| c.1),
                last_log_time_ns: counts.map(|c| c.2),
                ..channel_info(c, &reader.schemas)
            }
        })
        .collect();
    channels.sort_by_key(|c| c.id);
    info.message_count = Some(total);
    info.start_log_time_ns = seen.values().map(|c| c.1).min();
    info.end_log_time_ns = seen.values().map(|c| c.2).max();
    info.channels = channels;
    Ok(layout_problems(&reader.channels, &reader.schemas))
}

/// With a `[can]` mapping and no wheel topic configured, the `can_msgs/msg/Frame` channel
/// feeds the wheels, and the gyro when a yaw rate is mapped (a second entry for the channel):
/// the channel named by `[can] bus` (a topic, starting with `/`), else the one such channel.
pub(super) fn map_can_channels(info: &mut LogInfo, config: &TopicConfig) -> Result<()> {
    let Some(can) = &config.can else { return Ok(()) };
    if config.wheels.is_some() {
        return Ok(());
    }
    if let (Some(yaw), Some(imu)) = (&can.yaw_rate, &config.imu) {
        // Both would feed the one gyro, interleaved (the config parser refuses this too).
        return Err(Error::UnsupportedChannel {
            file: info.file.clone(),
            sensor: "imu",
            topic: imu.clone(),
            what: format!("[can] yaw_rate = {yaw:?} gives the gyro too: keep one"),
        });
    }
    let is_can = |c: &ChannelInfo| c.message_type() == Some(MessageType::CanFrame);
    let chosen = if let Some(topic) = can.bus.as_deref().filter(|b| b.starts_with('/')) {
        let Some(i) = info.channels.iter().position(|c| c.topic == topic) else {
            return Err(Error::UnknownTopic {
                file: info.file.clone(),
                sensor: "can (bus)",
                topic: topic.to_owned(),
                available: info.channels.iter().map(|c| c.topic.clone()).collect(),
            });
        };
        if !is_can(&info.channels[i]) || info.channels[i].message_encoding != MESSAGE_ENCODING {
            return Err(Error::UnsupportedChannel {
                file: info.file.clone(),
                sensor: "can (bus)",
                topic: topic.to_owned(),
                what: format!(
                    "message type '{}' is not can_msgs/msg/Frame in cdr",
                    info.channels[i].schema_name
                ),
            });
        }
        i
    } else {
        let candidates: Vec<usize> = (0..info.channels.len())
            .filter(|&i| is_can(&info.channels[i]) && info.channels[i].message_encoding == MESSAGE_ENCODING)
            .collect();
        let with_messages: Vec<usize> =
            candidates.iter().copied().filter(|&i| info.channels[i].message_count != Some(0)).collect();
        match (candidates.len(), with_messages.len()) {
            (0, _) => return Ok(()),
            (1, _) => candidates[0],
            (_, 1) => with_messages[0],
            _ => {
                return Err(Error::AmbiguousSensor {
                    file: info.file.clone(),
                    sensor: "can (bus)",
                    candidates: candidates.iter().map(|&i| info.channels[i].topic.clone()).collect(),
                });
            }
        }
    };
    info.channels[chosen].sensor = Some(Sensor::Wheels);
    if can.yaw_rate.is_some() {
        let gyro = ChannelInfo { sensor: Some(Sensor::Imu), ..info.channels[chosen].clone() };
        info.channels.push(gyro);
    }
    Ok(())
}

/// Choose the channel of each sensor; a channel whose schema layout is not the decoder's is an
/// error when configured, and refused (not a candidate) when found by type.
pub(super) fn map_sensors(
    info: &mut LogInfo,
    config: &TopicConfig,
    layout: &BTreeMap<u16, String>,
) -> Result<Vec<RefusedChannel>> {
    let mut refused = Vec::new();
    map_can_channels(info, config)?;
    for sensor in Sensor::ALL {
        if info.channel_of(sensor).is_some() {
            continue; // a CAN channel already feeds it
        }
        let chosen = if let Some(topic) = config.topic(sensor) {
            let Some(i) = info.channels.iter().position(|c| c.topic == topic) else {
                return Err(Error::UnknownTopic {
                    file: info.file.clone(),
                    sensor: sensor.name(),
                    topic: topic.to_owned(),
                    available: info.channels.iter().map(|c| c.topic.clone()).collect(),
                });
            };
            let c = &info.channels[i];
            let what = match c.message_type() {
                Some(kind) if sensor.accepts(kind) => None,
                _ => Some(format!(
                    "message type '{}' is not one wsnav reads as {}",
                    c.schema_name,
                    sensor.name()
                )),
            };
            let what = what.or_else(|| {
                (c.message_encoding != MESSAGE_ENCODING)
                    .then(|| format!("message encoding '{}' is not '{MESSAGE_ENCODING}'", c.message_encoding))
            });
            let what =
                what.or_else(|| layout.get(&c.id).map(|p| format!("message type '{}': {p}", c.schema_name)));
            if let Some(what) = what {
                return Err(Error::UnsupportedChannel {
                    file: info.file.clone(),
                    sensor: sensor.name(),
                    topic: topic.to_owned(),
                    what,
                });
            }
            Some(i)
        } else {
            let mut candidates: Vec<usize> = (0..info.channels.len())
                .filter(|&i| {
                    let c = &info.channels[i];
                    c.sensor.is_none()
                        && c.message_encoding == MESSAGE_ENCODING
                        && c.message_type().is_some_and(|k| sensor.accepts(k) && k != MessageType::CanFrame)
                })
                .collect();
            candidates.retain(|&i| {
                let c = &info.channels[i];
                let Some(why) = layout.get(&c.id) else { return true };
                refused.push(RefusedChannel {
                    topic: c.topic.clone(),
                    schema_name: c.schema_name.clone(),
                    sensor,
                    why: why.clone(),
                });
                false
            });
            let with_messages: Vec<usize> =
                candidates.iter().copied().filter(|&i| info.channels[i].message_count != Some(0)).collect();
            match (candidates.len(), with_messages.len()) {
                (0, _) => None,
                (1, _) => Some(candidates[0]),
                (_, 1) => Some(with_messages[0]),
                _ => {
                    return Err(Error::AmbiguousSensor {
                        file: info.file.clone(),
                        sensor: sensor.name(),
                        candidates: candidates.iter().map(|&i| info.channels[i].topic.clone()).collect(),
                    });
                }
            }
        };
        if let Some(i) = chosen {
            info.channels[i].sensor = Some(sensor);
        }
    }
    Ok(refused)
}

/// Open `path` and list its channels without mapping sensors (cheap with a summary; a scan
/// without one).
pub fn info(path: impl AsRef<Path>) -> Result<LogInfo> {
    Ok(open_inner(path.as_ref())?.0)
}

pub(super) type Opened = (LogInfo, Option<records::Summary>, BTreeMap<u16, String>);

pub(super) fn open_inner(path: &Path) -> Result<Opened> {
    let mut file = File::open(path).map_err(io_err(path, "open"))?;
    let file_size = file.metadata().map_err(io_err(path, "stat"))?.len();
    let not_mcap = |reason: String| Error::NotMcap { file: path.to_path_buf(), reason };
    if file_size == 0 {
        return Err(not_mcap("the file is empty".into()));
    }
    let mut magic = [0u8; 8];
    let n = file.read(&mut magic).map_err(io_err(path, "read"))?;
    if n < 8 || magic != records::MAGIC {
        return Err(not_mcap(format!("it starts with {:02x?}, not the MCAP magic", &magic[..n])));
    }
    let header = read_header_record(&mut file);
    let mut info = LogInfo {
        file: path.to_path_buf(),
        file_size,
        profile: header.as_ref().map(|h| h.0.clone()),
        library: header.map(|h| h.1),
        indexed: false,
        summary_problem: None,
        scan_error: None,
        message_count: None,
        start_log_time_ns: None,
        end_log_time_ns: None,
        compressions: Vec::new(),
        channels: Vec::new(),
    };
    let summary = match read_summary(&mut file, file_size) {
        Ok(Some(s)) if s.statistics.as_ref().is_some_and(|st| st.message_count == 0) => Some(s),
        Ok(Some(s))
            if !s.chunk_indexes.is_empty()
                && !s.channels.is_empty()
                && s.chunk_indexes.iter().flat_map(|c| &c.channels).all(|id| s.channels.contains_key(id))
                && s.channels.values().all(|c| c.schema_id == 0 || s.schemas.contains_key(&c.schema_id)) =>
        {
            Some(s)
        }
        Ok(Some(s)) if s.chunk_indexes.is_empty() => {
            info.summary_problem = Some("the summary has no chunk index".into());
            None
        }
        Ok(Some(_)) => {
            info.summary_problem = Some(
                "the summary does not list the channels its chunks hold, or their schemas (written without repeated channels or schemas)"
                    .into(),
            );
            None
        }
        Ok(None) => {
            info.summary_problem = Some("the file has no summary section".into());
            None
        }
        Err(e) => {
            info.summary_problem = Some(format!("the summary cannot be used: {e}"));
            None
        }
    };
    let layout = if let Some(s) = &summary {
        info.indexed = true;
        info_from_summary(&mut info, s);
        layout_problems(&s.channels, &s.schemas)
    } else {
        scan(&mut info)?
    };
    Ok((info, summary, layout))
}
