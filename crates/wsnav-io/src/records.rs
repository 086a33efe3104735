//! MCAP record layouts (MCAP spec, "Records"), parsed from byte slices: the footer, the summary
//! section, chunk records and the messages inside them. Sans-IO: callers read the bytes, and
//! every length is checked against the slice it claims to lie in before anything is allocated.

use std::collections::BTreeMap;

/// The MCAP magic, at the start and at the end of a file.
pub(crate) const MAGIC: [u8; 8] = *b"\x89MCAP0\r\n";
/// Opcodes.
pub(crate) const OP_HEADER: u8 = 0x01;
pub(crate) const OP_FOOTER: u8 = 0x02;
pub(crate) const OP_SCHEMA: u8 = 0x03;
pub(crate) const OP_CHANNEL: u8 = 0x04;
pub(crate) const OP_MESSAGE: u8 = 0x05;
pub(crate) const OP_CHUNK: u8 = 0x06;
pub(crate) const OP_CHUNK_INDEX: u8 = 0x08;
pub(crate) const OP_STATISTICS: u8 = 0x0B;
/// A message record's fixed fields: channel id u16, sequence u32, log time u64, publish time u64.
pub(crate) const MESSAGE_HEADER_LEN: usize = 22;
/// The footer record (opcode, length, summary start u64, summary offset start u64, CRC u32)
/// and the closing magic.
pub(crate) const FOOTER_AND_MAGIC_LEN: usize = 1 + 8 + 20 + 8;

/// What is wrong, for the caller to place in a file.
pub(crate) type Parse<T> = Result<T, String>;

/// Little-endian fields of a record body, each read checked against its end.
pub(crate) struct Fields<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Fields<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, at: 0 }
    }

    /// Offset of the next byte.
    pub fn at(&self) -> usize {
        self.at
    }

    pub fn is_empty(&self) -> bool {
        self.at >= self.bytes.len()
    }

    pub fn take(&mut self, n: usize, what: &str) -> Parse<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            format!("{what} at byte {} needs {n} bytes, {} are left", self.at, self.bytes.len() - self.at)
        })?;
        let field = &self.bytes[self.at..end];
        self.at = end;
        Ok(field)
    }

    pub fn u8(&mut self, what: &str) -> Parse<u8> {
        Ok(self.take(1, what)?[0])
    }

    pub fn u16(&mut self, what: &str) -> Parse<u16> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    pub fn u32(&mut self, what: &str) -> Parse<u32> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    pub fn u64(&mut self, what: &str) -> Parse<u64> {
        let b = self.take(8, what)?;
        Ok(u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }

    /// A u64 byte length.
    pub fn len64(&mut self, what: &str) -> Parse<usize> {
        let n = self.u64(what)?;
        usize::try_from(n).map_err(|_| format!("{what} of {n} bytes"))
    }

    /// A string: u32 byte length, UTF-8 bytes.
    pub fn string(&mut self, what: &str) -> Parse<String> {
        let n = self.u32(what)? as usize;
        let bytes = self.take(n, what)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }

    /// A map or byte array: u32 byte length, then its bytes.
    pub fn prefixed(&mut self, what: &str) -> Parse<Fields<'a>> {
        let n = self.u32(what)? as usize;
        Ok(Fields::new(self.take(n, what)?))
    }

    /// One record: (opcode, body).
    pub fn record(&mut self) -> Parse<(u8, &'a [u8])> {
        let opcode = self.u8("opcode")?;
        let n = self.len64("record length")?;
        Ok((opcode, self.take(n, "record")?))
    }
}

/// The fields of a chunk record (op 0x06).
pub(crate) struct ChunkRecord<'a> {
    pub uncompressed_size: u64,
    pub uncompressed_crc: u32,
    pub compression: &'a str,
    pub records: &'a [u8],
}

/// Parse a whole chunk record, opcode and length prefix included.
pub(crate) fn chunk_record(record: &[u8]) -> Parse<ChunkRecord<'_>> {
    let mut outer = Fields::new(record);
    let (opcode, body) = outer.record()?;
    if opcode != OP_CHUNK {
        return Err(format!("opcode {opcode:#04x}, not a chunk ({OP_CHUNK:#04x})"));
    }
    if !outer.is_empty() {
        return Err(format!("record length {}, the chunk index gives {}", body.len(), record.len() - 9));
    }
    chunk_body(body)
}

/// Parse the body of a chunk record.
pub(crate) fn chunk_body(body: &[u8]) -> Parse<ChunkRecord<'_>> {
    let mut f = Fields::new(body);
    let _message_start_time = f.u64("message start time")?;
    let _message_end_time = f.u64("message end time")?;
    let uncompressed_size = f.u64("uncompressed size")?;
    let uncompressed_crc = f.u32("uncompressed CRC")?;
    let n = f.u32("compression name length")? as usize;
    let compression = core::str::from_utf8(f.take(n, "compression name")?)
        .map_err(|_| "the compression name is not UTF-8".to_owned())?;
    let n = f.len64("records length")?;
    let records = f.take(n, "records")?;
    Ok(ChunkRecord { uncompressed_size, uncompressed_crc, compression, records })
}

/// A message in a chunk's records: where its data lies.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MessageAt {
    pub log_time_ns: u64,
    pub channel_id: u16,
    /// The message data, as a byte range of the records.
    pub data: (usize, usize),
}

/// A message record's body starting at `start` in its buffer.
pub(crate) fn message_at(body: &[u8], start: usize) -> Parse<MessageAt> {
    let Some(header) = body.first_chunk::<MESSAGE_HEADER_LEN>() else {
        return Err(format!("a message of {} bytes, under its {MESSAGE_HEADER_LEN}-byte header", body.len()));
    };
    let [c0, c1, _, _, _, _, t0, t1, t2, t3, t4, t5, t6, t7, ..] = *header;
    Ok(MessageAt {
        channel_id: u16::from_le_bytes([c0, c1]),
        log_time_ns: u64::from_le_bytes([t0, t1, t2, t3, t4, t5, t6, t7]),
        data: (start + MESSAGE_HEADER_LEN, start + body.len()),
    })
}

/// Visit every message record in a chunk's records, in file order; other records are skipped.
///
/// Each record's opcode and length are read with one bounds check; at the first record that
/// does not fit (or a message under its header) the checked field-by-field reading takes over
/// from that record, so that it is the one to say what is wrong.
pub(crate) fn for_each_message(records: &[u8], mut visit: impl FnMut(MessageAt)) -> Parse<()> {
    let mut at = 0;
    while at < records.len() {
        let Some(&[opcode, l0, l1, l2, l3, l4, l5, l6, l7]) = records.get(at..).and_then(<[u8]>::first_chunk)
        else {
            break;
        };
        let start = at + 9;
        let Some(end) = usize::try_from(u64::from_le_bytes([l0, l1, l2, l3, l4, l5, l6, l7]))
            .ok()
            .and_then(|n| start.checked_add(n))
            .filter(|&end| end <= records.len())
        else {
            break;
        };
        if opcode == OP_MESSAGE {
            let Some(header) = records.get(start..end).and_then(<[u8]>::first_chunk::<MESSAGE_HEADER_LEN>)
            else {
                break;
            };
            let [c0, c1, _, _, _, _, t0, t1, t2, t3, t4, t5, t6, t7, ..] = *header;
            visit(MessageAt {
                channel_id: u16::from_le_bytes([c0, c1]),
                log_time_ns: u64::from_le_bytes([t0, t1, t2, t3, t4, t5, t6, t7]),
                data: (start + MESSAGE_HEADER_LEN, end),
            });
        }
        at = end;
    }
    let mut f = Fields { bytes: records, at };
    while !f.is_empty() {
        let at = f.at();
        let (opcode, body) = f.record()?;
        if opcode == OP_MESSAGE {
            visit(message_at(body, f.at() - body.len()).map_err(|e| format!("record at byte {at}: {e}"))?);
        }
    }
    Ok(())
}

/// Where the footer says the summary lies: `(summary_start, summary_crc)`, `None` without a
/// summary. `tail` is the last [`FOOTER_AND_MAGIC_LEN`] bytes of the file.
pub(crate) fn footer(tail: &[u8]) -> Parse<Option<(u64, u32)>> {
    let (record, magic) = tail.split_at(tail.len().saturating_sub(8));
    if magic != MAGIC {
        return Err("the file does not end with the MCAP magic (unfinished or truncated?)".into());
    }
    let mut f = Fields::new(record);
    let (opcode, body) = f.record()?;
    if opcode != OP_FOOTER || body.len() != 20 {
        return Err(format!("no footer record before the closing magic (opcode {opcode:#04x})"));
    }
    let mut f = Fields::new(body);
    let summary_start = f.u64("summary start")?;
    let _summary_offset_start = f.u64("summary offset start")?;
    let crc = f.u32("summary CRC")?;
    Ok((summary_start != 0).then_some((summary_start, crc)))
}

/// A schema (from the summary or the data section).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Schema {
    pub name: String,
    pub encoding: String,
    /// The definition text (lossy UTF-8; empty when absent or unreadable).
    pub data: String,
}

impl Schema {
    /// A schema record's body: (id, schema).
    pub fn parse(f: &mut Fields<'_>) -> Parse<(u16, Self)> {
        let id = f.u16("schema id")?;
        let name = f.string("schema name")?;
        let encoding = f.string("schema encoding")?;
        // The text is only checked against the decoder's layout: a damaged one is no text.
        let data = f
            .u32("schema data length")
            .and_then(|n| f.take(n as usize, "schema data"))
            .map(|b| String::from_utf8_lossy(b).into_owned())
            .unwrap_or_default();
        Ok((id, Self { name, encoding, data }))
    }
}

/// A channel (from the summary or the data section).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Channel {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
}

impl Channel {
    /// A channel record's body.
    pub fn parse(f: &mut Fields<'_>) -> Parse<Self> {
        let id = f.u16("channel id")?;
        let schema_id = f.u16("schema id")?;
        let topic = f.string("topic")?;
        let message_encoding = f.string("message encoding")?;
        Ok(Self { id, schema_id, topic, message_encoding })
    }
}

/// The statistics record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Statistics {
    pub message_count: u64,
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub channel_message_counts: BTreeMap<u16, u64>,
}

/// One chunk index record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct ChunkIndex {
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub chunk_start_offset: u64,
    pub chunk_length: u64,
    /// Channels with messages in the chunk (the keys of its message index offsets).
    pub channels: Vec<u16>,
    pub compression: String,
}

/// What wsnav reads of a summary section.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct Summary {
    pub schemas: BTreeMap<u16, Schema>,
    pub channels: BTreeMap<u16, Channel>,
    pub statistics: Option<Statistics>,
    pub chunk_indexes: Vec<ChunkIndex>,
}

/// Parse the records of a summary section (`bytes` from the summary start to the footer).
pub(crate) fn summary(bytes: &[u8]) -> Parse<Summary> {
    let mut out = Summary::default();
    let mut records = Fields::new(bytes);
    while !records.is_empty() {
        let at = records.at();
        let (opcode, body) = records.record()?;
        let mut f = Fields::new(body);
        let parsed: Parse<()> = (|| {
            match opcode {
                OP_SCHEMA => {
                    let (id, schema) = Schema::parse(&mut f)?;
                    out.schemas.insert(id, schema);
                }
                OP_CHANNEL => {
                    let channel = Channel::parse(&mut f)?;
                    out.channels.insert(channel.id, channel);
                }
                OP_STATISTICS => {
                    let message_count = f.u64("message count")?;
                    f.take(2 + 4 * 4, "record counts")?;
                    let message_start_time = f.u64("message start time")?;
                    let message_end_time = f.u64("message end time")?;
                    let mut counts = f.prefixed("channel message counts")?;
                    let mut channel_message_counts = BTreeMap::new();
                    while !counts.is_empty() {
                        let id = counts.u16("channel id")?;
                        channel_message_counts.insert(id, counts.u64("message count")?);
                    }
                    out.statistics = Some(Statistics {
                        message_count,
                        message_start_time,
                        message_end_time,
                        channel_message_counts,
                    });
                }
                OP_CHUNK_INDEX => {
                    let message_start_time = f.u64("message start time")?;
                    let message_end_time = f.u64("message end time")?;
                    let chunk_start_offset = f.u64("chunk start offset")?;
                    let chunk_length = f.u64("chunk length")?;
                    let mut offsets = f.prefixed("message index offsets")?;
                    let mut channels = Vec::new();
                    while !offsets.is_empty() {
                        channels.push(offsets.u16("channel id")?);
                        offsets.u64("message index offset")?;
                    }
                    let _message_index_length = f.u64("message index length")?;
                    let compression = f.string("compression")?;
                    out.chunk_indexes.push(ChunkIndex {
                        message_start_time,
                        message_end_time,
                        chunk_start_offset,
                        chunk_length,
                        channels,
                        compression,
                    });
                }
                _ => {}
            }
            Ok(())
        })();
        parsed.map_err(|what| format!("record {opcode:#04x} at summary byte {at}: {what}"))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn written(compression: Option<mcap::Compression>) -> Vec<u8> {
        let mut w = mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(Some(64))
            .create(std::io::Cursor::new(Vec::new()))
            .unwrap();
        let schema = w.add_schema("pkg/msg/T", "ros2msg", b"int32 x").unwrap();
        let ch = w.add_channel(schema, "/t", "cdr", &BTreeMap::new()).unwrap();
        for i in 0..20_u64 {
            let header =
                mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: i, publish_time: i };
            w.write_to_known_channel(&header, &[i as u8; 9]).unwrap();
        }
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    #[test]
    fn the_magic_is_the_mcap_crates() {
        assert_eq!(MAGIC, mcap::MAGIC);
    }

    #[test]
    fn the_summary_agrees_with_the_mcap_crate() {
        for compression in [None, Some(mcap::Compression::Zstd), Some(mcap::Compression::Lz4)] {
            let bytes = written(compression);
            let theirs = mcap::Summary::read(&bytes).unwrap().unwrap();
            let tail = &bytes[bytes.len() - FOOTER_AND_MAGIC_LEN..];
            let (start, _) = footer(tail).unwrap().unwrap();
            let ours = summary(&bytes[start as usize..bytes.len() - FOOTER_AND_MAGIC_LEN]).unwrap();
            assert_eq!(ours.chunk_indexes.len(), theirs.chunk_indexes.len());
            for (a, b) in ours.chunk_indexes.iter().zip(&theirs.chunk_indexes) {
                assert_eq!(
                    (a.message_start_time, a.message_end_time, a.chunk_start_offset, a.chunk_length),
                    (b.message_start_time, b.message_end_time, b.chunk_start_offset, b.chunk_length)
                );
                assert_eq!(a.channels, b.message_index_offsets.keys().copied().collect::<Vec<_>>());
                assert_eq!(a.compression, b.compression);
            }
            let stats = ours.statistics.unwrap();
            let their_stats = theirs.stats.unwrap();
            assert_eq!(stats.message_count, their_stats.message_count);
            assert_eq!(stats.channel_message_counts, their_stats.channel_message_counts);
            assert_eq!((stats.message_start_time, stats.message_end_time), (0, 19));
            let ch = &ours.channels[&1];
            assert_eq!((ch.topic.as_str(), ch.message_encoding.as_str()), ("/t", "cdr"));
            assert_eq!(ours.schemas[&ch.schema_id].name, "pkg/msg/T");
        }
    }

    #[test]
    fn every_message_is_found_in_the_chunks() {
        let bytes = written(None);
        let theirs = mcap::Summary::read(&bytes).unwrap().unwrap();
        let mut seen = Vec::new();
        for c in &theirs.chunk_indexes {
            let record =
                &bytes[c.chunk_start_offset as usize..(c.chunk_start_offset + c.chunk_length) as usize];
            let chunk = chunk_record(record).unwrap();
            for_each_message(chunk.records, |m| {
                seen.push((m.log_time_ns, chunk.records[m.data.0..m.data.1].to_vec()));
            })
            .unwrap();
        }
        let expected: Vec<(u64, Vec<u8>)> = (0..20_u64).map(|i| (i, vec![i as u8; 9])).collect();
        assert_eq!(seen, expected);
    }

    #[test]
    fn lengths_past_the_bytes_are_errors_not_allocations() {
        // A string claiming 4 GiB inside a 10-byte channel record.
        let mut body = vec![1, 0, 0, 0];
        body.extend_from_slice(&u32::MAX.to_le_bytes());
        body.extend_from_slice(b"ab");
        let mut record = vec![OP_CHANNEL];
        record.extend_from_slice(&(body.len() as u64).to_le_bytes());
        record.extend_from_slice(&body);
        let e = summary(&record).unwrap_err();
        assert!(e.contains("topic") && e.contains("4294967295 bytes"), "{e}");
        // A record claiming more than the section holds.
        let e = summary(&[OP_SCHEMA, 0xff, 0xff, 0xff, 0xff, 0, 0, 0, 0]).unwrap_err();
        assert!(e.contains("record"), "{e}");
        assert!(chunk_record(&[OP_FOOTER, 0, 0, 0, 0, 0, 0, 0, 0]).is_err());
    }
}
