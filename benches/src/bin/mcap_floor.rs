//! The floor of `wsnav-cli run`: decompress and visit every message of an MCAP file with the
//! mcap crate alone (summary, chunk index, chunks in log-time order; no decoding).
//! `cargo run --release -p wsnav-benches --bin mcap_floor -- FILE.mcap`

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};

use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

fn main() {
    let path = std::env::args().nth(1).expect("usage: mcap_floor FILE.mcap");
    let mut file = File::open(&path).expect("open");
    let size = file.metadata().expect("stat").len();
    let mut summary_reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    while let Some(event) = summary_reader.next_event() {
        match event.expect("summary") {
            SummaryReadEvent::ReadRequest(n) => {
                let read = file.read(summary_reader.insert(n)).expect("read");
                summary_reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).expect("seek");
                summary_reader.notify_seeked(pos);
            }
        }
    }
    let summary = summary_reader.finish().expect("no summary");
    let mut reader = IndexedReader::new(&summary).expect("index");
    let (mut count, mut bytes, mut checksum, mut buf) = (0u64, 0u64, 0u64, Vec::new());
    while let Some(event) = reader.next_event() {
        match event.expect("chunk") {
            IndexedReadEvent::ReadChunkRequest { offset, length } => {
                file.seek(SeekFrom::Start(offset)).expect("seek");
                buf.resize(length, 0);
                file.read_exact(&mut buf).expect("read");
                reader.insert_chunk_record_data(offset, &buf).expect("decompress");
            }
            IndexedReadEvent::Message { header, data } => {
                count += 1;
                bytes += data.len() as u64;
                checksum =
                    checksum.wrapping_add(header.log_time ^ u64::from(data.last().copied().unwrap_or(0)));
            }
        }
    }
    println!("{count} messages, {bytes} bytes (checksum {checksum})");
}
