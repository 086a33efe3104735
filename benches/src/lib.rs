//! The benchmarks' shared floor: decompress and visit every message of an MCAP file with the
//! mcap crate alone (summary, chunk index, chunks in log-time order; no decoding). Used by the
//! `mcap_floor` binary (`scripts/bench-cli.sh`) and the `pipeline` criterion bench of `wsnav-cli`
//! (`crates/wsnav-cli/benches/pipeline.rs`).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

/// What the floor visited.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Visited {
    /// Messages.
    pub messages: u64,
    /// Message data bytes.
    pub bytes: u64,
    /// A checksum of log times and last data bytes, so that nothing is optimised away.
    pub checksum: u64,
}

/// Visit every message of `path` with the mcap crate alone.
pub fn mcap_floor(path: &Path) -> Result<Visited, String> {
    let mut file = File::open(path).map_err(|e| format!("open: {e}"))?;
    let size = file.metadata().map_err(|e| format!("stat: {e}"))?.len();
    let mut summary_reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    while let Some(event) = summary_reader.next_event() {
        match event.map_err(|e| format!("summary: {e}"))? {
            SummaryReadEvent::ReadRequest(n) => {
                let read = file.read(summary_reader.insert(n)).map_err(|e| format!("read: {e}"))?;
                summary_reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).map_err(|e| format!("seek: {e}"))?;
                summary_reader.notify_seeked(pos);
            }
        }
    }
    let summary = summary_reader.finish().ok_or("no summary")?;
    let mut reader = IndexedReader::new(&summary).map_err(|e| format!("index: {e}"))?;
    let (mut visited, mut buf) = (Visited::default(), Vec::new());
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| format!("chunk: {e}"))? {
            IndexedReadEvent::ReadChunkRequest { offset, length } => {
                buf.resize(length, 0);
                file.seek(SeekFrom::Start(offset))
                    .and_then(|_| file.read_exact(&mut buf))
                    .map_err(|e| format!("read: {e}"))?;
                reader.insert_chunk_record_data(offset, &buf).map_err(|e| format!("decompress: {e}"))?;
            }
            IndexedReadEvent::Message { header, data } => {
                visited.messages += 1;
                visited.bytes += data.len() as u64;
                visited.checksum = visited
                    .checksum
                    .wrapping_add(header.log_time ^ u64::from(data.last().copied().unwrap_or(0)));
            }
        }
    }
    Ok(visited)
}
