//! The chunks of an indexed MCAP file, read ahead on their own thread.
//!
//! A prefetch thread reads the chunks holding wanted channels in the order of their first log
//! time (from the summary's chunk index), decompresses them (zstd, lz4 or none), checks each
//! against the CRC-32 of its uncompressed records, and lists its messages of the wanted channels
//! by log time. [`ChunkReader`], on the caller's thread, merges those lists: messages come out in
//! log-time order even across chunks that overlap in time, and a chunk is held only while it
//! still has messages. Memory: the chunks in flight ([`AHEAD`]) plus the overlapping ones.
//!
//! The mcap crate's own indexed reader checks no chunk CRC; this one does, so a flipped byte in
//! a compressed chunk is a corrupt file rather than silently changed measurements.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use crate::{Error, Result};

/// Chunks decompressed ahead of the reader.
const AHEAD: usize = 2;
/// MCAP opcodes (MCAP spec, "Records").
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
/// A message record's fixed fields: channel id u16, sequence u32, log time u64, publish time u64.
const MESSAGE_HEADER_LEN: usize = 22;

/// One chunk to read, from the summary's chunk index.
#[derive(Clone, Debug)]
pub(crate) struct PlannedChunk {
    /// File offset of the chunk record (its opcode).
    pub offset: u64,
    /// Length of the whole record: opcode, length prefix and body.
    pub length: u64,
    /// The index's first message log time (ns).
    pub start_ns: u64,
}

/// What the prefetch thread reads.
#[derive(Debug)]
pub(crate) struct ChunkPlan {
    /// The file.
    pub path: PathBuf,
    /// The chunks, in the order they are needed (first log time, then file offset).
    pub chunks: Vec<PlannedChunk>,
    /// Wanted channels, by channel id.
    pub wanted: Vec<bool>,
    /// The largest chunk believed, compressed or not (bytes).
    pub record_limit: usize,
}

impl ChunkPlan {
    /// Plan the chunks that hold any wanted channel, in the order they are needed. A chunk whose
    /// index lists no channels (no message indexes written) is read anyway.
    pub fn new(
        path: PathBuf,
        index: &[mcap::records::ChunkIndex],
        wanted: Vec<bool>,
        record_limit: usize,
    ) -> Self {
        let is_wanted = |id: &u16| wanted.get(usize::from(*id)).copied().unwrap_or(false);
        let mut chunks: Vec<PlannedChunk> = index
            .iter()
            .filter(|c| c.message_index_offsets.is_empty() || c.message_index_offsets.keys().any(is_wanted))
            .map(|c| PlannedChunk {
                offset: c.chunk_start_offset,
                length: c.chunk_length,
                start_ns: c.message_start_time,
            })
            .collect();
        chunks.sort_by_key(|c| (c.start_ns, c.offset));
        Self { path, chunks, wanted, record_limit }
    }
}

/// A message of a wanted channel inside a chunk's decompressed records.
#[derive(Clone, Copy, Debug)]
struct MessageRef {
    log_time_ns: u64,
    channel_id: u16,
    /// The message data, as a range of the chunk's records.
    start: u32,
    end: u32,
}

/// A decompressed, checked chunk.
#[derive(Debug)]
struct Chunk {
    records: Vec<u8>,
    /// Wanted messages by log time (stable: file order among equal times).
    messages: Vec<MessageRef>,
    /// The next message to hand out.
    next: usize,
}

impl Chunk {
    fn next_log_time(&self) -> Option<u64> {
        self.messages.get(self.next).map(|m| m.log_time_ns)
    }
}

/// Messages of the planned chunks in log-time order, decompressed ahead on a thread.
#[derive(Debug)]
pub(crate) struct ChunkReader {
    chunks: Option<Receiver<Result<Chunk>>>,
    recycle: SyncSender<Vec<u8>>,
    thread: Option<JoinHandle<()>>,
    /// Chunks being merged.
    active: Vec<Chunk>,
    /// The next chunk, received but not yet merged.
    next: Option<Chunk>,
    /// A chunk in `active` has handed out its last message.
    exhausted: bool,
    /// The thread has sent everything (or failed).
    ended: bool,
    error: Option<Error>,
}

impl ChunkReader {
    /// Start the prefetch thread.
    pub fn spawn(plan: ChunkPlan) -> Result<Self> {
        let path = plan.path.clone();
        let (tx, rx) = sync_channel(AHEAD);
        let (recycle, spent) = sync_channel(AHEAD + 2);
        let thread = std::thread::Builder::new()
            .name("mcap-chunks".into())
            .spawn(move || prefetch(&plan, &tx, &spent))
            .map_err(|source| Error::Io { file: path, action: "start the chunk reader thread", source })?;
        Ok(Self {
            chunks: Some(rx),
            recycle,
            thread: Some(thread),
            active: Vec::new(),
            next: None,
            exhausted: false,
            ended: false,
            error: None,
        })
    }

    /// The next message `(channel id, log time ns, data)`; `None` at the end or after a fatal
    /// error, which [`take_error`](Self::take_error) then gives. Every message of the chunks
    /// before a damaged one is handed out first.
    pub fn next_message(&mut self) -> Option<(u16, u64, &[u8])> {
        loop {
            if self.exhausted {
                self.exhausted = false;
                let recycle = &self.recycle;
                self.active.retain_mut(|c| {
                    let live = c.next < c.messages.len();
                    if !live {
                        // A full recycle queue just drops the buffer.
                        let _ = recycle.try_send(core::mem::take(&mut c.records));
                    }
                    live
                });
            }
            if self.next.is_none() && !self.ended {
                match self.chunks.as_ref().map(Receiver::recv) {
                    Some(Ok(Ok(chunk))) => self.next = Some(chunk),
                    Some(Ok(Err(e))) => {
                        self.error = Some(e);
                        self.ended = true;
                    }
                    Some(Err(_)) | None => self.ended = true,
                }
            }
            // The earliest waiting message; among equal log times the chunk merged first.
            let mut best: Option<(u64, usize)> = None;
            for (i, c) in self.active.iter().enumerate() {
                if let Some(t) = c.next_log_time()
                    && best.is_none_or(|(b, _)| t < b)
                {
                    best = Some((t, i));
                }
            }
            if let Some(next) = self.next.take() {
                match (next.next_log_time(), best) {
                    (Some(t), Some((b, _))) if t > b => self.next = Some(next),
                    (None, _) => continue,
                    _ => {
                        self.active.push(next);
                        continue;
                    }
                }
            }
            let (_, i) = best?;
            let c = &mut self.active[i];
            let m = c.messages[c.next];
            c.next += 1;
            self.exhausted = c.next == c.messages.len();
            return Some((m.channel_id, m.log_time_ns, &c.records[m.start as usize..m.end as usize]));
        }
    }

    /// The error that ended reading, once.
    pub fn take_error(&mut self) -> Option<Error> {
        self.error.take()
    }
}

impl Drop for ChunkReader {
    fn drop(&mut self) {
        // Closing the channel stops the thread at its next send.
        drop(self.chunks.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The prefetch thread: every planned chunk, or the first error.
fn prefetch(plan: &ChunkPlan, tx: &SyncSender<Result<Chunk>>, spent: &Receiver<Vec<u8>>) {
    let mut loader = match Loader::new(plan) {
        Ok(l) => l,
        Err(e) => {
            let _ = tx.send(Err(e));
            return;
        }
    };
    for planned in &plan.chunks {
        let chunk = loader.load(planned, spent.try_recv().unwrap_or_default());
        let failed = chunk.is_err();
        if tx.send(chunk).is_err() || failed {
            return;
        }
    }
}

struct Loader<'a> {
    plan: &'a ChunkPlan,
    file: File,
    zstd: zstd::bulk::Decompressor<'static>,
    /// The chunk record as read (reused).
    record: Vec<u8>,
}

impl<'a> Loader<'a> {
    fn new(plan: &'a ChunkPlan) -> Result<Self> {
        let io = |action| move |source| Error::Io { file: plan.path.clone(), action, source };
        Ok(Self {
            plan,
            file: File::open(&plan.path).map_err(io("open"))?,
            zstd: zstd::bulk::Decompressor::new().map_err(io("start a zstd decompressor for"))?,
            record: Vec::new(),
        })
    }

    /// Read, decompress, check and index one chunk into `records` (a spent buffer or new).
    fn load(&mut self, planned: &PlannedChunk, mut records: Vec<u8>) -> Result<Chunk> {
        let offset = planned.offset;
        let corrupt =
            |what: String| Error::Corrupt { file: self.plan.path.clone(), offset: Some(offset), what };
        let limit = self.plan.record_limit;
        let length = usize::try_from(planned.length).ok().filter(|&n| n <= limit).ok_or_else(|| {
            corrupt(format!(
                "the chunk index gives a chunk of {} bytes, over the {limit}-byte limit",
                planned.length
            ))
        })?;
        self.record.resize(length, 0);
        self.file
            .seek(SeekFrom::Start(offset))
            .and_then(|_| self.file.read_exact(&mut self.record))
            .map_err(|e| {
                corrupt(format!("cannot read the chunk of {length} bytes the index points to: {e}"))
            })?;
        let chunk =
            parse_chunk_record(&self.record).map_err(|what| corrupt(format!("bad chunk record: {what}")))?;
        let size =
            usize::try_from(chunk.uncompressed_size).ok().filter(|&n| n <= limit).ok_or_else(|| {
                corrupt(format!(
                    "chunk of {} bytes uncompressed, over the {limit}-byte limit",
                    chunk.uncompressed_size
                ))
            })?;
        records.clear();
        records.reserve_exact(size);
        match chunk.compression {
            "" => records.extend_from_slice(chunk.records),
            "zstd" => {
                self.zstd.decompress_to_buffer(chunk.records, &mut records).map_err(|e| {
                    corrupt(format!("zstd chunk does not decompress to its {size} bytes: {e}"))
                })?;
            }
            "lz4" => {
                let decoder = lz4::Decoder::new(chunk.records)
                    .map_err(|e| corrupt(format!("lz4 chunk does not decompress: {e}")))?;
                decoder
                    .take(size as u64 + 1)
                    .read_to_end(&mut records)
                    .map_err(|e| corrupt(format!("lz4 chunk does not decompress: {e}")))?;
            }
            other => {
                return Err(corrupt(format!(
                    "unsupported chunk compression '{other}' (wsnav reads zstd, lz4 and none)"
                )));
            }
        }
        if records.len() != size {
            return Err(corrupt(format!(
                "{} chunk decompresses to {} bytes, not the {size} its header gives",
                chunk.compression,
                records.len()
            )));
        }
        if chunk.uncompressed_crc != 0 {
            let crc = crc32fast::hash(&records);
            if crc != chunk.uncompressed_crc {
                return Err(corrupt(format!(
                    "chunk CRC mismatch: the records hash to {crc:#010x}, the chunk says {:#010x}",
                    chunk.uncompressed_crc
                )));
            }
        }
        let mut messages = index_messages(&records, &self.plan.wanted)
            .map_err(|what| corrupt(format!("in the chunk's records: {what}")))?;
        if !messages.is_sorted_by_key(|m| m.log_time_ns) {
            messages.sort_by_key(|m| m.log_time_ns);
        }
        Ok(Chunk { records, messages, next: 0 })
    }
}

/// The fields of a chunk record (MCAP spec, "Chunk (op=0x06)").
struct ChunkRecord<'a> {
    uncompressed_size: u64,
    uncompressed_crc: u32,
    compression: &'a str,
    records: &'a [u8],
}

/// Little-endian fields of a record body, each read checked against its end.
struct Fields<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Fields<'a> {
    fn take(&mut self, n: usize, what: &str) -> core::result::Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            format!("{what} at byte {} needs {n} bytes, {} are left", self.at, self.bytes.len() - self.at)
        })?;
        let field = &self.bytes[self.at..end];
        self.at = end;
        Ok(field)
    }

    fn u32(&mut self, what: &str) -> core::result::Result<u32, String> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&mut self, what: &str) -> core::result::Result<u64, String> {
        let b = self.take(8, what)?;
        Ok(u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }

    fn len(&mut self, what: &str) -> core::result::Result<usize, String> {
        let n = self.u64(what)?;
        usize::try_from(n).map_err(|_| format!("{what} of {n} bytes"))
    }
}

fn parse_chunk_record(record: &[u8]) -> core::result::Result<ChunkRecord<'_>, String> {
    let mut f = Fields { bytes: record, at: 0 };
    let opcode = f.take(1, "opcode")?[0];
    if opcode != OP_CHUNK {
        return Err(format!("opcode {opcode:#04x}, not a chunk ({OP_CHUNK:#04x})"));
    }
    let body_len = f.len("record length")?;
    if body_len != record.len() - 9 {
        return Err(format!("record length {body_len}, the chunk index gives {}", record.len() - 9));
    }
    let _message_start_time = f.u64("message start time")?;
    let _message_end_time = f.u64("message end time")?;
    let uncompressed_size = f.u64("uncompressed size")?;
    let uncompressed_crc = f.u32("uncompressed CRC")?;
    let n = f.u32("compression name length")? as usize;
    let compression = core::str::from_utf8(f.take(n, "compression name")?)
        .map_err(|_| "the compression name is not UTF-8".to_owned())?;
    let n = f.len("records length")?;
    let records = f.take(n, "records")?;
    Ok(ChunkRecord { uncompressed_size, uncompressed_crc, compression, records })
}

/// The messages of wanted channels in a chunk's records, in file order.
fn index_messages(records: &[u8], wanted: &[bool]) -> core::result::Result<Vec<MessageRef>, String> {
    let mut messages = Vec::new();
    let mut f = Fields { bytes: records, at: 0 };
    while f.at < records.len() {
        let at = f.at;
        let opcode = f.take(1, "opcode")?[0];
        let n = f.len("record length")?;
        let body_start = f.at;
        let body = f.take(n, "record")?;
        if opcode != OP_MESSAGE {
            continue;
        }
        if body.len() < MESSAGE_HEADER_LEN {
            return Err(format!(
                "the message record at byte {at} has {} bytes, under its {MESSAGE_HEADER_LEN}-byte header",
                body.len()
            ));
        }
        let channel_id = u16::from_le_bytes([body[0], body[1]]);
        if !wanted.get(usize::from(channel_id)).copied().unwrap_or(false) {
            continue;
        }
        let log_time_ns = u64::from_le_bytes(body[6..14].try_into().unwrap_or_default());
        // Chunks are under the record limit (< 4 GiB), so offsets fit u32.
        let start =
            u32::try_from(body_start + MESSAGE_HEADER_LEN).map_err(|_| "chunk over 4 GiB".to_owned())?;
        let end = u32::try_from(body_start + n).map_err(|_| "chunk over 4 GiB".to_owned())?;
        messages.push(MessageRef { log_time_ns, channel_id, start, end });
    }
    Ok(messages)
}
