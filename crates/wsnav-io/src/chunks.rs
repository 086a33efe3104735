//! The chunks of an indexed MCAP file, read ahead on their own thread (or inline).
//!
//! Prefetch threads (or, with [`ChunkReader::inline`], the caller's thread when the merge needs
//! the next chunk) read the chunks holding wanted channels in the order of their first log time
//! (from the summary's chunk index), decompress them (zstd, lz4 or none), check each against the
//! CRC-32 of its uncompressed records, and list its messages of the wanted channels by log time.
//! With more than one core there are up to [`WORKERS`] such threads, chunk `i` of the plan going
//! to worker `i mod n`, each with its own bounded queue; the chunks are taken from the queues in
//! plan order, so the result (messages, errors and where they cut the log) does not depend on
//! how many workers there are. [`ChunkReader`], on the caller's thread, merges those lists:
//! messages come out in log-time order even across chunks that overlap in time, and a chunk is
//! held only while it still has messages. Memory: the chunks in flight (queued, [`AHEAD`] in all,
//! plus one being decompressed per worker) plus the overlapping ones.
//!
//! The mcap crate's own indexed reader checks no chunk CRC; this one does, so a flipped byte in
//! a compressed chunk is a corrupt file rather than silently changed measurements.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::decompress::Decompressor;
use crate::records::{self, Parse};
use crate::{Error, Result};

/// Chunks decompressed ahead of the reader, queued (over all workers).
const AHEAD: usize = 2;

/// Decompression threads at most (fewer on fewer cores, or for fewer chunks): on two cores the
/// reading then keeps up with the filters instead of adding to them.
const WORKERS: usize = 2;

/// Spent buffers waiting for reuse, shared by the workers.
type Spare = Arc<Mutex<Vec<Vec<u8>>>>;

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
    /// The most decompressed bytes the merge holds at once (chunks overlapping in time): beyond
    /// this a file is refused rather than read into memory (a small file of highly compressible
    /// chunks that all overlap could otherwise ask for gigabytes).
    pub merge_limit: usize,
}

impl ChunkPlan {
    /// Plan the chunks that hold any wanted channel, in the order they are needed. A chunk whose
    /// index lists no channels (no message indexes written) is read anyway.
    pub fn new(
        path: PathBuf,
        index: &[records::ChunkIndex],
        wanted: Vec<bool>,
        record_limit: usize,
        merge_limit: usize,
    ) -> Self {
        let is_wanted = |id: &u16| wanted.get(usize::from(*id)).copied().unwrap_or(false);
        let mut chunks: Vec<PlannedChunk> = index
            .iter()
            .filter(|c| c.channels.is_empty() || c.channels.iter().any(is_wanted))
            .map(|c| PlannedChunk {
                offset: c.chunk_start_offset,
                length: c.chunk_length,
                start_ns: c.message_start_time,
            })
            .collect();
        chunks.sort_by_key(|c| (c.start_ns, c.offset));
        Self { path, chunks, wanted, record_limit, merge_limit }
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
    /// The index's first log time: no message of this chunk or a later one is earlier.
    start_ns: u64,
    /// File offset of the chunk record: among equal log times, file order.
    offset: u64,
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

/// Where the chunks come from: prefetch threads, or loaded on the caller's thread.
#[derive(Debug)]
enum Feed {
    Threads {
        /// Worker `w`'s chunks (plan indexes `w`, `w + n`, ...), in plan order.
        chunks: Vec<Receiver<Result<Chunk>>>,
        /// Plan index of the next chunk to take.
        next: usize,
        /// Spent buffers to decompress into (at most [`AHEAD`] + 2).
        spare: Spare,
        threads: Vec<JoinHandle<()>>,
    },
    Inline {
        plan: ChunkPlan,
        /// Opened at the first chunk (so that an open error comes where the thread's would).
        loader: Option<Loader>,
        /// The next planned chunk to load.
        next: usize,
        /// An error was handed out: nothing more.
        failed: bool,
        /// Spent buffers to decompress into (at most [`AHEAD`] + 2, as the thread's queue).
        spare: Vec<Vec<u8>>,
    },
}

impl Feed {
    /// The next chunk; `None` when every chunk was sent, or after an error.
    fn recv(&mut self) -> Option<Result<Chunk>> {
        match self {
            Feed::Threads { chunks, next, .. } => {
                let chunk = chunks.get(*next % chunks.len().max(1))?.recv().ok()?;
                *next += 1;
                Some(chunk)
            }
            Feed::Inline { plan, loader, next, failed, spare } => {
                if *failed || *next >= plan.chunks.len() {
                    return None;
                }
                let l = match loader {
                    Some(l) => l,
                    None => match Loader::new(plan) {
                        Ok(l) => loader.insert(l),
                        Err(e) => {
                            *failed = true;
                            return Some(Err(e));
                        }
                    },
                };
                let chunk = l.load(plan, &plan.chunks[*next], spare.pop().unwrap_or_default());
                *next += 1;
                *failed = chunk.is_err();
                Some(chunk)
            }
        }
    }

    /// Give back a spent buffer for reuse (dropped when enough are waiting).
    fn recycle(&mut self, buffer: Vec<u8>) {
        match self {
            Feed::Threads { spare, .. } => {
                // Enough waiting (or a worker panicked holding the lock): the buffer is dropped.
                if let Ok(mut spare) = spare.lock()
                    && spare.len() < AHEAD + 2
                {
                    spare.push(buffer);
                }
            }
            Feed::Inline { spare, .. } => {
                if spare.len() < AHEAD + 2 {
                    spare.push(buffer);
                }
            }
        }
    }
}

/// Messages of the planned chunks in log-time order, decompressed ahead on a thread (or
/// inline).
#[derive(Debug)]
pub(crate) struct ChunkReader {
    feed: Feed,
    /// Chunks being merged.
    active: Vec<Chunk>,
    /// The next chunk, received but not yet merged.
    next: Option<Chunk>,
    /// A chunk in `active` has handed out its last message.
    exhausted: bool,
    /// The thread has sent everything (or failed).
    ended: bool,
    /// Index start times of the planned chunks, in plan order; as many received so far. A
    /// thread that stops short is an error too.
    starts: Vec<u64>,
    received: usize,
    /// After an error: only messages before the damaged chunk's start are still handed out.
    cutoff_ns: Option<u64>,
    /// Bytes of the buffers in `active` (capacity), and their limit.
    held: usize,
    merge_limit: usize,
    path: PathBuf,
    error: Option<Error>,
}

impl ChunkReader {
    /// Start the prefetch threads: one per core up to [`WORKERS`], and no more than chunks.
    pub fn spawn(plan: ChunkPlan) -> Result<Self> {
        let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
        Self::spawn_workers(plan, cores.min(WORKERS))
    }

    /// Start `workers` prefetch threads (at least one; no more than chunks).
    fn spawn_workers(plan: ChunkPlan, workers: usize) -> Result<Self> {
        let (path, merge_limit) = (plan.path.clone(), plan.merge_limit);
        let starts = plan.chunks.iter().map(|c| c.start_ns).collect();
        let n = workers.min(plan.chunks.len()).max(1);
        let plan = Arc::new(plan);
        let spare: Spare = Arc::default();
        let mut chunks = Vec::with_capacity(n);
        let mut threads = Vec::with_capacity(n);
        for w in 0..n {
            let (tx, rx) = sync_channel((AHEAD / n).max(1));
            let (plan, spare) = (Arc::clone(&plan), Arc::clone(&spare));
            let name = if n == 1 { "mcap-chunks".to_string() } else { format!("mcap-chunks-{w}") };
            let spawned = std::thread::Builder::new()
                .name(name)
                .spawn(move || prefetch(&plan, w, n, &tx, &spare))
                .map_err(|source| Error::Io {
                    file: path.clone(),
                    action: "start the chunk reader thread",
                    source,
                });
            match spawned {
                Ok(t) => {
                    chunks.push(rx);
                    threads.push(t);
                }
                Err(e) => {
                    // The workers started stop at their first send (their queues are closed).
                    drop(chunks);
                    for t in threads {
                        let _ = t.join();
                    }
                    return Err(e);
                }
            }
        }
        let feed = Feed::Threads { chunks, next: 0, spare, threads };
        Ok(Self::with_feed(feed, path, merge_limit, starts))
    }

    /// No thread: each chunk is read and decompressed on the caller's thread when the merge
    /// needs it. The same messages in the same order, and the same errors, as [`spawn`](Self::spawn).
    pub fn inline(plan: ChunkPlan) -> Self {
        let (path, merge_limit) = (plan.path.clone(), plan.merge_limit);
        let starts = plan.chunks.iter().map(|c| c.start_ns).collect();
        let feed = Feed::Inline { plan, loader: None, next: 0, failed: false, spare: Vec::new() };
        Self::with_feed(feed, path, merge_limit, starts)
    }

    fn with_feed(feed: Feed, path: PathBuf, merge_limit: usize, starts: Vec<u64>) -> Self {
        Self {
            feed,
            active: Vec::new(),
            next: None,
            exhausted: false,
            ended: false,
            starts,
            received: 0,
            cutoff_ns: None,
            held: 0,
            merge_limit,
            path,
            error: None,
        }
    }

    /// The next message `(channel id, log time ns, data)`; `None` at the end or after a fatal
    /// error, which [`take_error`](Self::take_error) then gives. Every message earlier in log
    /// time than a damaged chunk is handed out first, none later.
    pub fn next_message(&mut self) -> Option<(u16, u64, &[u8])> {
        loop {
            if self.exhausted {
                self.exhausted = false;
                let (feed, held) = (&mut self.feed, &mut self.held);
                self.active.retain_mut(|c| {
                    let live = c.next < c.messages.len();
                    if !live {
                        *held -= c.records.capacity();
                        feed.recycle(core::mem::take(&mut c.records));
                    }
                    live
                });
            }
            if self.next.is_none() && !self.ended {
                match self.feed.recv() {
                    Some(Ok(chunk)) => {
                        self.next = Some(chunk);
                        self.received += 1;
                    }
                    Some(Err(e)) => {
                        self.fail(e);
                    }
                    None => {
                        self.ended = true;
                        if self.received < self.starts.len() {
                            // Only a panic ends the thread early without an error (a bug).
                            let what = format!(
                                "the chunk reader stopped after {} of {} chunks",
                                self.received,
                                self.starts.len()
                            );
                            self.fail(Error::Corrupt { file: self.path.clone(), offset: None, what });
                        }
                    }
                }
            }
            // The earliest waiting message; among equal log times the one earlier in the file.
            let mut best: Option<(u64, u64, usize)> = None;
            for (i, c) in self.active.iter().enumerate() {
                if let Some(t) = c.next_log_time()
                    && best.is_none_or(|b| (t, c.offset) < (b.0, b.1))
                {
                    best = Some((t, c.offset, i));
                }
            }
            // Chunks come by index start time, so nothing unread precedes `next.start_ns`. (The
            // waiting chunk is looked at in place, not moved out and back at every message.)
            let next_waits = self
                .next
                .as_ref()
                .is_some_and(|n| !n.messages.is_empty() && best.is_some_and(|(b, ..)| n.start_ns > b));
            if !next_waits && let Some(next) = self.next.take() {
                if next.messages.is_empty() {
                    continue;
                }
                if self.held + next.records.capacity() > self.merge_limit {
                    let what = format!(
                        "chunks overlapping in time here hold over {} bytes decompressed; \
                         wsnav does not read more than that at once",
                        self.merge_limit
                    );
                    self.drop_active();
                    self.fail(Error::Corrupt { file: self.path.clone(), offset: Some(next.offset), what });
                    return None;
                }
                self.held += next.records.capacity();
                self.active.push(next);
                continue;
            }
            let (t, _, i) = best?;
            if self.cutoff_ns.is_some_and(|cut| t >= cut) {
                self.drop_active();
                return None;
            }
            let c = &mut self.active[i];
            let m = c.messages[c.next];
            c.next += 1;
            self.exhausted = c.next == c.messages.len();
            return Some((m.channel_id, m.log_time_ns, &c.records[m.start as usize..m.end as usize]));
        }
    }

    fn drop_active(&mut self) {
        self.active.clear();
        self.held = 0;
    }

    /// End reading with `e`: what lies before the damaged (next unreceived) chunk in log time is
    /// still handed out, nothing after it.
    fn fail(&mut self, e: Error) {
        self.ended = true;
        self.cutoff_ns = Some(self.starts.get(self.received).copied().unwrap_or(0));
        self.error = Some(e);
    }

    /// The error that ended reading, once.
    pub fn take_error(&mut self) -> Option<Error> {
        self.error.take()
    }
}

impl Drop for ChunkReader {
    fn drop(&mut self) {
        if let Feed::Threads { chunks, threads, .. } = &mut self.feed {
            // Closing the queues stops each thread at its next send.
            chunks.clear();
            for t in threads.drain(..) {
                let _ = t.join();
            }
        }
    }
}

/// Prefetch worker `first` of `step`: planned chunks `first`, `first + step`, ..., or the first
/// error.
fn prefetch(plan: &ChunkPlan, first: usize, step: usize, tx: &SyncSender<Result<Chunk>>, spare: &Spare) {
    let mut loader = match Loader::new(plan) {
        Ok(l) => l,
        Err(e) => {
            let _ = tx.send(Err(e));
            return;
        }
    };
    for planned in plan.chunks.iter().skip(first).step_by(step) {
        let buffer = spare.lock().ok().and_then(|mut s| s.pop()).unwrap_or_default();
        let chunk = loader.load(plan, planned, buffer);
        let failed = chunk.is_err();
        if tx.send(chunk).is_err() || failed {
            return;
        }
    }
}

struct Loader {
    file: File,
    /// File size (bytes): no chunk lies past it.
    size: u64,
    decompressor: Decompressor,
    /// The chunk record as read (reused).
    record: Vec<u8>,
}

impl core::fmt::Debug for Loader {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Loader").field("size", &self.size).finish_non_exhaustive()
    }
}

impl Loader {
    fn new(plan: &ChunkPlan) -> Result<Self> {
        let io = |action| move |source| Error::Io { file: plan.path.clone(), action, source };
        let file = File::open(&plan.path).map_err(io("open"))?;
        Ok(Self {
            size: file.metadata().map_err(io("stat"))?.len(),
            file,
            decompressor: Decompressor::new().map_err(io("start a zstd decompressor for"))?,
            record: Vec::new(),
        })
    }

    /// Read, decompress, check and index one chunk into `buffer` (a spent one or new).
    fn load(&mut self, plan: &ChunkPlan, planned: &PlannedChunk, mut buffer: Vec<u8>) -> Result<Chunk> {
        let offset = planned.offset;
        let corrupt = |what: String| Error::Corrupt { file: plan.path.clone(), offset: Some(offset), what };
        let limit = plan.record_limit;
        let length = usize::try_from(planned.length).ok().filter(|&n| n <= limit).ok_or_else(|| {
            corrupt(format!(
                "the chunk index gives a chunk of {} bytes, over the {limit}-byte limit",
                planned.length
            ))
        })?;
        if offset.checked_add(planned.length).is_none_or(|end| end > self.size) {
            return Err(corrupt(format!(
                "the chunk index gives a chunk of {length} bytes here, past the end of the {}-byte file",
                self.size
            )));
        }
        self.record.resize(length, 0);
        self.file
            .seek(SeekFrom::Start(offset))
            .and_then(|_| self.file.read_exact(&mut self.record))
            .map_err(|e| {
                corrupt(format!("cannot read the chunk of {length} bytes the index points to: {e}"))
            })?;
        let chunk = records::chunk_record(&self.record)
            .map_err(|what| corrupt(format!("bad chunk record: {what}")))?;
        self.decompressor.decompress(&chunk, &mut buffer, limit).map_err(corrupt)?;
        let mut messages = index_messages(&buffer, &plan.wanted)
            .map_err(|what| corrupt(format!("in the chunk's records: {what}")))?;
        if !messages.is_sorted_by_key(|m| m.log_time_ns) {
            messages.sort_by_key(|m| m.log_time_ns);
        }
        Ok(Chunk { start_ns: planned.start_ns, offset, records: buffer, messages, next: 0 })
    }
}

/// The messages of wanted channels in a chunk's records, in file order.
fn index_messages(data: &[u8], wanted: &[bool]) -> Parse<Vec<MessageRef>> {
    let mut messages = Vec::new();
    records::for_each_message(data, |m| {
        if wanted.get(usize::from(m.channel_id)).copied().unwrap_or(false) {
            // Chunks are under the record limit (< 4 GiB), so offsets fit u32.
            messages.push(MessageRef {
                log_time_ns: m.log_time_ns,
                channel_id: m.channel_id,
                start: m.data.0 as u32,
                end: m.data.1 as u32,
            });
        }
    })?;
    Ok(messages)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four uncompressed chunks that all span 0..=1 ns, each with two 1 kB messages.
    fn overlapping_log() -> (PathBuf, records::Summary) {
        log("overlapping", 4, |_| [0, 1])
    }

    /// `chunks` uncompressed chunks, chunk `k` with two 1 kB messages at `times(k)` ns.
    fn log(name: &str, chunks: u64, times: impl Fn(u64) -> [u64; 2]) -> (PathBuf, records::Summary) {
        let path = std::env::temp_dir().join(format!("wsnav-chunks-unit-{name}-{}.mcap", std::process::id()));
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(std::io::BufWriter::new(File::create(&path).unwrap()))
            .unwrap();
        let ch = w.add_channel(0, "/t", "cdr", &std::collections::BTreeMap::new()).unwrap();
        for k in 0..chunks {
            for t in times(k) {
                let header = mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: 0,
                    log_time: t,
                    publish_time: t,
                };
                w.write_to_known_channel(&header, &[7; 1000]).unwrap();
            }
            w.flush().unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let bytes = std::fs::read(&path).unwrap();
        let (start, _) =
            records::footer(&bytes[bytes.len() - records::FOOTER_AND_MAGIC_LEN..]).unwrap().unwrap();
        let summary =
            records::summary(&bytes[start as usize..bytes.len() - records::FOOTER_AND_MAGIC_LEN]).unwrap();
        (path, summary)
    }

    fn read_all(
        path: &std::path::Path,
        summary: &records::Summary,
        merge_limit: usize,
    ) -> (usize, Option<String>) {
        let plan = || {
            ChunkPlan::new(
                path.to_path_buf(),
                &summary.chunk_indexes,
                vec![false, true],
                1 << 20,
                merge_limit,
            )
        };
        let mut out = Vec::new();
        let readers = [
            ChunkReader::inline(plan()),
            ChunkReader::spawn(plan()).unwrap(),
            ChunkReader::spawn_workers(plan(), 1).unwrap(),
            ChunkReader::spawn_workers(plan(), 2).unwrap(),
            ChunkReader::spawn_workers(plan(), 3).unwrap(),
        ];
        for mut reader in readers {
            let mut times = Vec::new();
            while let Some((_, t, _)) = reader.next_message() {
                times.push(t);
            }
            out.push((times, reader.take_error().map(|e| e.to_string())));
        }
        // The inline feed and any number of threads hand out the same messages and the same error.
        for other in &out[1..] {
            assert_eq!(other, &out[0]);
        }
        let (times, error) = out.swap_remove(0);
        (times.len(), error)
    }

    #[test]
    fn overlapping_chunks_over_the_merge_limit_are_an_error_not_memory() {
        let (path, summary) = overlapping_log();
        assert_eq!(summary.chunk_indexes.len(), 4);
        let (n, error) = read_all(&path, &summary, 1 << 20);
        assert_eq!((n, error.is_none()), (8, true));
        // Two chunks fit in 5 kB, the third does not; nothing at or after its start (0 ns) is
        // handed out.
        let (n, error) = read_all(&path, &summary, 5000);
        let text = error.expect("over the merge limit");
        assert!(text.contains("overlapping in time") && text.contains("5000 bytes"), "{text}");
        assert_eq!(n, 0);
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn a_damaged_chunk_cuts_the_log_at_its_start_whatever_the_workers() {
        // Seven chunks in sequence (chunk k at 10k and 10k + 1 ns), the fifth with a flipped byte.
        let (path, summary) = log("damaged", 7, |k| [10 * k, 10 * k + 1]);
        let (n, error) = read_all(&path, &summary, 1 << 20);
        assert_eq!((n, error), (14, None));
        let mut bytes = std::fs::read(&path).unwrap();
        let at = usize::try_from(summary.chunk_indexes[4].chunk_start_offset).unwrap() + 200;
        bytes[at] ^= 0x40;
        std::fs::write(&path, &bytes).unwrap();
        let (n, error) = read_all(&path, &summary, 1 << 20);
        let text = error.expect("a damaged chunk");
        assert!(text.contains("CRC") || text.contains("crc"), "{text}");
        // The four chunks before it, nothing from it or after.
        assert_eq!(n, 8);
        let _ = std::fs::remove_file(path);
    }
}
