//! MCAP metadata records: the vehicle a log belongs to (the `id` entry of the record named
//! [`VEHICLE_METADATA`], as `simulate --vehicle-id` writes it), found through the summary's
//! metadata index, with this crate's own record reader (no mcap crate: the Python build reads
//! it too).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use crate::records::{FOOTER_AND_MAGIC_LEN, Fields, MAGIC, footer};
use crate::{Error, Result};

/// The metadata record that names the vehicle.
pub const VEHICLE_METADATA: &str = "vehicle";

const OP_METADATA: u8 = 0x0C;
const OP_METADATA_INDEX: u8 = 0x0D;
/// Largest summary section read for the metadata index (bytes).
const MAX_SUMMARY: u64 = 64 << 20;
/// Largest metadata record read (bytes).
const MAX_METADATA: u64 = 1 << 20;

/// The vehicle id of an MCAP log from its metadata. `Ok(None)` when the log has no summary (an
/// unfinished file), no such record or no `id`; an `Err` names the file and what is wrong.
pub fn vehicle_id(path: &Path) -> Result<Option<String>> {
    let io = |action: &'static str| move |source| Error::Io { file: path.to_path_buf(), action, source };
    let corrupt =
        |offset: Option<u64>, what: String| Error::Corrupt { file: path.to_path_buf(), offset, what };
    let mut file = File::open(path).map_err(io("open"))?;
    let len = file.metadata().map_err(io("stat"))?.len();
    let tail_len = FOOTER_AND_MAGIC_LEN as u64;
    if len < MAGIC.len() as u64 + tail_len {
        return Ok(None);
    }
    let mut read_at = |offset: u64, n: u64| -> Result<Vec<u8>> {
        let mut buf = vec![0; usize::try_from(n).map_err(|_| corrupt(Some(offset), format!("{n} bytes")))?];
        file.seek(SeekFrom::Start(offset)).and_then(|_| file.read_exact(&mut buf)).map_err(io("read"))?;
        Ok(buf)
    };
    let tail = read_at(len - tail_len, tail_len)?;
    let Ok(Some((summary_start, _crc))) = footer(&tail) else {
        return Ok(None); // no footer or no summary: nothing to look in
    };
    let summary_end = len - tail_len;
    if summary_start > summary_end {
        return Ok(None);
    }
    if summary_end - summary_start > MAX_SUMMARY {
        return Err(corrupt(
            Some(summary_start),
            format!("summary section of {} bytes: larger than 64 MiB", summary_end - summary_start),
        ));
    }
    let summary = read_at(summary_start, summary_end - summary_start)?;
    let mut f = Fields::new(&summary);
    let mut index = None;
    while !f.is_empty() {
        let at = summary_start + f.at() as u64;
        let (opcode, body) = f.record().map_err(|e| corrupt(Some(at), format!("summary section: {e}")))?;
        if opcode == OP_METADATA_INDEX {
            let mut b = Fields::new(body);
            let parsed = (|| -> core::result::Result<_, String> {
                let offset = b.u64("metadata offset")?;
                let length = b.u64("metadata length")?;
                let name = b.string("metadata name")?;
                Ok((offset, length, name))
            })();
            let (offset, length, name) =
                parsed.map_err(|e| corrupt(Some(at), format!("metadata index: {e}")))?;
            if name == VEHICLE_METADATA {
                index = Some((offset, length));
            }
        }
    }
    let Some((offset, length)) = index else {
        return Ok(None);
    };
    if length > MAX_METADATA || offset.checked_add(length).is_none_or(|end| end > summary_start) {
        return Err(corrupt(
            Some(offset),
            format!(
                "metadata index '{VEHICLE_METADATA}': {length} bytes at byte {offset}, outside the data section"
            ),
        ));
    }
    let bytes = read_at(offset, length)?;
    let bad = |what: String| corrupt(Some(offset), format!("metadata '{VEHICLE_METADATA}': {what}"));
    let mut f = Fields::new(&bytes);
    let (opcode, body) = f.record().map_err(bad)?;
    if opcode != OP_METADATA {
        return Err(bad(format!("the index points at record {opcode:#04x}, not a metadata record")));
    }
    let mut b = Fields::new(body);
    let _name = b.string("name").map_err(bad)?;
    let mut map = b.prefixed("entries").map_err(bad)?;
    while !map.is_empty() {
        let key = map.string("key").map_err(bad)?;
        let value = map.string("value").map_err(bad)?;
        if key == "id" {
            return Ok(Some(value).filter(|v| !v.is_empty()));
        }
    }
    Ok(None)
}
