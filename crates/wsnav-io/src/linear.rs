//! A linear read of an MCAP file's data section, for files without a usable summary
//! (unfinished, truncated or damaged recordings): records in file order from the magic on,
//! chunks decompressed and CRC-checked, messages handed out as they lie in the file, until the
//! footer and closing magic, or the first damage, which becomes an error naming its byte.
//! Records it reads (definitions, messages, chunks) are bounded by the record limit and by the
//! bytes left in the file before anything is allocated for them; the rest (attachments,
//! indexes, metadata) are skipped unread, whatever their size.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use crate::decompress::Decompressor;
use crate::records::{self, Channel, Fields, Schema};
use crate::{Error, Result};

/// Messages of an MCAP file in file order; see the module docs.
pub(crate) struct LinearReader {
    path: PathBuf,
    file: BufReader<File>,
    size: u64,
    /// File offset of the next record.
    pos: u64,
    record_limit: usize,
    decompressor: Decompressor,
    /// The current record's body.
    record: Vec<u8>,
    /// The current chunk's decompressed records.
    chunk: Vec<u8>,
    /// Messages of the current chunk, or the one message record: byte ranges of `chunk` or of
    /// `record` (see `data_in_chunk`).
    messages: Vec<records::MessageAt>,
    next: usize,
    /// Whether `messages` point into `chunk` (else into `record`).
    data_in_chunk: bool,
    /// Schemas and channels seen so far.
    pub schemas: BTreeMap<u16, Schema>,
    pub channels: BTreeMap<u16, Channel>,
    done: bool,
    error: Option<Error>,
}

impl core::fmt::Debug for LinearReader {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LinearReader")
            .field("path", &self.path)
            .field("pos", &self.pos)
            .finish_non_exhaustive()
    }
}

impl LinearReader {
    /// Open `path` (its magic already checked by the caller) and start after the magic.
    pub fn open(path: &Path, record_limit: usize) -> Result<Self> {
        let io = |action| move |source| Error::Io { file: path.to_path_buf(), action, source };
        let mut file = File::open(path).map_err(io("open"))?;
        let size = file.metadata().map_err(io("stat"))?.len();
        let mut magic = [0u8; 8];
        file.read_exact(&mut magic).map_err(io("read"))?;
        Ok(Self {
            path: path.to_path_buf(),
            file: BufReader::with_capacity(1 << 20, file),
            size,
            pos: 8,
            record_limit,
            decompressor: Decompressor::new().map_err(io("start a zstd decompressor for"))?,
            record: Vec::new(),
            chunk: Vec::new(),
            messages: Vec::new(),
            next: 0,
            data_in_chunk: false,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            done: false,
            error: None,
        })
    }

    /// The next message `(channel id, log time ns, data)`, or `None` at the end or at the first
    /// damage, which [`take_error`](Self::take_error) then gives.
    pub fn next_message(&mut self) -> Option<(u16, u64, &[u8])> {
        while self.next >= self.messages.len() {
            if self.done {
                return None;
            }
            if let Err(e) = self.read_record() {
                // Nothing of a damaged record is handed out.
                self.messages.clear();
                self.error = Some(e);
                self.done = true;
            }
        }
        let m = self.messages[self.next];
        self.next += 1;
        let data = if self.data_in_chunk { &self.chunk } else { &self.record };
        Some((m.channel_id, m.log_time_ns, &data[m.data.0..m.data.1]))
    }

    /// The damage that ended reading, once.
    pub fn take_error(&mut self) -> Option<Error> {
        self.error.take()
    }

    /// Read one record and queue its messages.
    fn read_record(&mut self) -> Result<()> {
        let at = self.pos;
        let path = self.path.clone();
        let corrupt = move |what: String| Error::Corrupt { file: path.clone(), offset: Some(at), what };
        self.messages.clear();
        self.next = 0;
        let left = self.size - self.pos;
        if left == 0 {
            self.done = true;
            return Err(corrupt(
                "the file ends here without a footer (an unfinished or truncated recording)".into(),
            ));
        }
        let mut head = [0u8; 9];
        if left < 9 {
            return Err(corrupt(format!("the file ends {left} bytes into a record header (truncated)")));
        }
        self.file.read_exact(&mut head).map_err(|e| corrupt(format!("cannot read a record header: {e}")))?;
        let opcode = head[0];
        let len =
            u64::from_le_bytes([head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8]]);
        if len > left - 9 {
            return Err(corrupt(format!(
                "record {opcode:#04x} of {len} bytes runs past the end of the file ({} bytes left; truncated?)",
                left - 9
            )));
        }
        let read = matches!(
            opcode,
            records::OP_SCHEMA
                | records::OP_CHANNEL
                | records::OP_MESSAGE
                | records::OP_CHUNK
                | records::OP_FOOTER
        );
        if !read {
            // Attachments, indexes, metadata: skipped unread, whatever their size.
            let skip =
                i64::try_from(len).map_err(|_| corrupt(format!("record {opcode:#04x} of {len} bytes")))?;
            self.file.seek_relative(skip).map_err(|e| corrupt(format!("cannot skip a record: {e}")))?;
            self.pos += 9 + len;
            return Ok(());
        }
        let limit = self.record_limit;
        let len = usize::try_from(len).ok().filter(|&n| n <= limit).ok_or_else(|| {
            corrupt(format!("record {opcode:#04x} of {len} bytes is over the {limit}-byte limit"))
        })?;
        self.record.resize(len, 0);
        self.file.read_exact(&mut self.record).map_err(|e| corrupt(format!("cannot read a record: {e}")))?;
        self.pos += 9 + len as u64;
        let what = |e: String| corrupt(format!("record {opcode:#04x}: {e}"));
        match opcode {
            records::OP_SCHEMA | records::OP_CHANNEL => {
                let body = core::mem::take(&mut self.record);
                let r = self.definition(opcode, &body);
                self.record = body;
                r.map_err(what)?;
            }
            records::OP_MESSAGE => {
                self.messages.push(records::message_at(&self.record, 0).map_err(what)?);
                self.data_in_chunk = false;
            }
            records::OP_CHUNK => {
                let chunk = records::chunk_body(&self.record).map_err(what)?;
                self.decompressor.decompress(&chunk, &mut self.chunk, limit).map_err(what)?;
                let inner = core::mem::take(&mut self.chunk);
                let r = self.chunk_records(&inner);
                self.chunk = inner;
                r.map_err(what)?;
                self.data_in_chunk = true;
            }
            // The summary after the data end is read through too: damage there is damage.
            records::OP_FOOTER => {
                self.done = true;
                let mut magic = [0u8; 8];
                let end = self.file.read_exact(&mut magic);
                if end.is_err() || magic != records::MAGIC || self.size != self.pos + 8 {
                    return Err(Error::Corrupt {
                        file: self.path.clone(),
                        offset: Some(self.pos),
                        what: "the footer is not followed by the closing magic and the end of the file"
                            .into(),
                    });
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn definition(&mut self, opcode: u8, body: &[u8]) -> records::Parse<()> {
        let mut f = Fields::new(body);
        if opcode == records::OP_SCHEMA {
            let (id, schema) = Schema::parse(&mut f)?;
            self.schemas.insert(id, schema);
        } else {
            let channel = Channel::parse(&mut f)?;
            self.channels.insert(channel.id, channel);
        }
        Ok(())
    }

    /// The records inside a chunk: definitions registered, messages queued.
    fn chunk_records(&mut self, data: &[u8]) -> records::Parse<()> {
        let mut f = Fields::new(data);
        while !f.is_empty() {
            let at = f.at();
            let (opcode, body) = f.record()?;
            match opcode {
                records::OP_SCHEMA | records::OP_CHANNEL => {
                    self.definition(opcode, body).map_err(|e| format!("in the chunk at byte {at}: {e}"))?;
                }
                records::OP_MESSAGE => {
                    let m = records::message_at(body, f.at() - body.len())
                        .map_err(|e| format!("in the chunk at byte {at}: {e}"))?;
                    self.messages.push(m);
                }
                _ => {}
            }
        }
        Ok(())
    }
}
