//! Chunk decompression, shared by the indexed (`chunks`) and linear (`linear`) reads: zstd,
//! lz4 (LZ4 frames, as MCAP writers store them) and none, the records then checked against the
//! chunk's uncompressed size and CRC-32.
//!
//! zstd goes through C libzstd (the `zstd` crate) with the `zstd-c` feature (the CLI and the
//! Python wheel: the fastest read), else through ruzstd: pure Rust, no C library to compile, but
//! 4-6x slower to decompress (read_mcap 2.6x slower). lz4 is always lz4_flex, pure Rust and as
//! fast as the C liblz4 on MCAP chunks (1.6-1.8 GB/s, one core).

use std::io::Read;

use crate::records::{ChunkRecord, Parse};

/// The decoder state kept from chunk to chunk (one per reading thread).
pub(crate) struct Decompressor {
    #[cfg(feature = "zstd-c")]
    zstd: zstd::bulk::Decompressor<'static>,
    /// Boxed: its state is near a kilobyte, and it is moved about in the chunk feed.
    #[cfg(not(feature = "zstd-c"))]
    zstd: Box<ruzstd::decoding::FrameDecoder>,
}

impl core::fmt::Debug for Decompressor {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let zstd = if cfg!(feature = "zstd-c") { "libzstd" } else { "ruzstd" };
        f.debug_struct("Decompressor").field("zstd", &zstd).finish_non_exhaustive()
    }
}

impl Decompressor {
    /// A new decompressor; only libzstd's context allocation can fail.
    #[cfg_attr(not(feature = "zstd-c"), allow(clippy::unnecessary_wraps))]
    pub fn new() -> std::io::Result<Self> {
        Ok(Self {
            #[cfg(feature = "zstd-c")]
            zstd: zstd::bulk::Decompressor::new()?,
            #[cfg(not(feature = "zstd-c"))]
            zstd: Box::new(ruzstd::decoding::FrameDecoder::new()),
        })
    }

    /// Decompress a chunk's records into `out` (a spent buffer or new) and check them against
    /// the chunk's size and CRC-32. The output never takes over `limit` bytes (ruzstd also keeps
    /// the window a frame declares, at most its default 128 MiB).
    pub fn decompress(&mut self, chunk: &ChunkRecord<'_>, out: &mut Vec<u8>, limit: usize) -> Parse<()> {
        let size =
            usize::try_from(chunk.uncompressed_size).ok().filter(|&n| n <= limit).ok_or_else(|| {
                format!(
                    "chunk of {} bytes uncompressed, over the {limit}-byte limit",
                    chunk.uncompressed_size
                )
            })?;
        // A spent buffer much larger than this chunk is dropped, not kept alive in the merge.
        if out.capacity() > 2 * size.max(1 << 20) {
            *out = Vec::new();
        }
        out.clear();
        out.reserve_exact(size);
        match chunk.compression {
            "" => out.extend_from_slice(chunk.records),
            "zstd" => {
                #[cfg(feature = "zstd-c")]
                zstd_c(&mut self.zstd, chunk.records, out, size)?;
                #[cfg(not(feature = "zstd-c"))]
                zstd_rust(&mut self.zstd, chunk.records, out, size)?;
            }
            "lz4" => {
                lz4_flex::frame::FrameDecoder::new(chunk.records)
                    .take(size as u64 + 1)
                    .read_to_end(out)
                    .map_err(|e| format!("lz4 chunk does not decompress: {e}"))?;
            }
            other => {
                return Err(format!(
                    "unsupported chunk compression '{other}' (wsnav reads zstd, lz4 and none)"
                ));
            }
        }
        if out.len() != size {
            return Err(format!(
                "{} chunk decompresses to {} bytes, not the {size} its header gives",
                chunk.compression,
                out.len()
            ));
        }
        if chunk.uncompressed_crc != 0 {
            let crc = crc32fast::hash(out);
            if crc != chunk.uncompressed_crc {
                return Err(format!(
                    "chunk CRC mismatch: the records hash to {crc:#010x}, the chunk says {:#010x}",
                    chunk.uncompressed_crc
                ));
            }
        }
        Ok(())
    }
}

/// zstd frames into `out` (empty, `size` bytes reserved) with libzstd (also in the tests, to
/// compare with ruzstd: the `zstd` crate is a dev-dependency).
#[cfg(any(test, feature = "zstd-c"))]
fn zstd_c(
    zstd: &mut zstd::bulk::Decompressor<'static>,
    input: &[u8],
    out: &mut Vec<u8>,
    size: usize,
) -> Parse<()> {
    zstd.decompress_to_buffer(input, out)
        .map_err(|e| format!("zstd chunk does not decompress to its {size} bytes: {e}"))?;
    Ok(())
}

/// zstd frames into `out` (empty, `size` bytes reserved) with ruzstd: at most `size` bytes
/// written, and the frame's content checksum, when it has one, checked (as libzstd does).
#[cfg(any(test, not(feature = "zstd-c")))]
fn zstd_rust(
    zstd: &mut ruzstd::decoding::FrameDecoder,
    input: &[u8],
    out: &mut Vec<u8>,
    size: usize,
) -> Parse<()> {
    let failed =
        |e: &dyn core::fmt::Display| format!("zstd chunk does not decompress to its {size} bytes: {e}");
    out.clear(); // (the tests pass spent buffers)
    out.resize(size, 0);
    let written = zstd.decode_all(input, out).map_err(|e| failed(&e))?;
    out.truncate(written);
    // After decode_all these are the last frame's: MCAP writers put a chunk in one frame, and
    // the chunk's CRC-32, when it has one, covers all of them.
    if let (Some(stored), Some(computed)) = (zstd.get_checksum_from_data(), zstd.get_calculated_checksum())
        && stored != computed
    {
        return Err(failed(&format_args!(
            "content checksum {computed:#010x}, the frame says {stored:#010x}"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record<'a>(compression: &'a str, records: &'a [u8], uncompressed: &[u8]) -> ChunkRecord<'a> {
        ChunkRecord {
            uncompressed_size: uncompressed.len() as u64,
            uncompressed_crc: crc32fast::hash(uncompressed),
            compression,
            records,
        }
    }

    /// Records as a chunk holds them: repetitive, with some variety.
    fn sample() -> Vec<u8> {
        (0..200_000_u32).flat_map(|i| [(i % 251) as u8, (i / 1000) as u8, 7, 0]).collect()
    }

    /// zstd frames as the mcap crate's writer makes them (a streaming encoder, so the frame
    /// header gives no content size), with and without a content checksum.
    fn zstd_frame(data: &[u8], checksum: bool) -> Vec<u8> {
        use std::io::Write;
        let mut e = zstd::stream::Encoder::new(Vec::new(), 3).unwrap();
        e.include_checksum(checksum).unwrap();
        e.write_all(data).unwrap();
        e.finish().unwrap()
    }

    #[test]
    fn ruzstd_and_libzstd_decompress_the_same_chunk_alike() {
        let data = sample();
        for checksum in [false, true] {
            let frame = zstd_frame(&data, checksum);
            let mut rust = Vec::with_capacity(data.len());
            zstd_rust(&mut ruzstd::decoding::FrameDecoder::new(), &frame, &mut rust, data.len()).unwrap();
            assert!(rust == data, "ruzstd, checksum {checksum}");
            let mut c = Vec::with_capacity(data.len());
            zstd_c(&mut zstd::bulk::Decompressor::new().unwrap(), &frame, &mut c, data.len()).unwrap();
            assert!(c == rust, "libzstd, checksum {checksum}");
            // And through the path this build reads with (the `zstd-c` feature's choice).
            let mut out = Vec::new();
            Decompressor::new()
                .unwrap()
                .decompress(&record("zstd", &frame, &data), &mut out, 1 << 30)
                .unwrap();
            assert!(out == data);
        }
    }

    #[test]
    fn damaged_zstd_is_an_error_in_both_decoders() {
        let data = sample();
        let frame = zstd_frame(&data, true);
        let mut d = Decompressor::new().unwrap();
        let mut out = Vec::new();
        // Truncated, a flipped byte in the content checksum, more content than the header's size:
        // errors, never a panic.
        let e =
            d.decompress(&record("zstd", &frame[..frame.len() / 2], &data), &mut out, 1 << 30).unwrap_err();
        assert!(e.contains("zstd chunk does not decompress"), "{e}");
        let mut bad_sum = frame.clone();
        *bad_sum.last_mut().unwrap() ^= 1;
        let chunk = ChunkRecord { uncompressed_crc: 0, ..record("zstd", &bad_sum, &data) };
        let e = d.decompress(&chunk, &mut out, 1 << 30).unwrap_err();
        assert!(e.contains("checksum") || e.contains("Checksum"), "{e}");
        let e = zstd_rust(&mut ruzstd::decoding::FrameDecoder::new(), &bad_sum, &mut out, data.len())
            .unwrap_err();
        assert!(e.contains("content checksum"), "{e}");
        let short = ChunkRecord { uncompressed_size: 1000, ..record("zstd", &frame, &data) };
        assert!(d.decompress(&short, &mut out, 1 << 30).is_err());
        assert!(zstd_rust(&mut ruzstd::decoding::FrameDecoder::new(), &frame, &mut out, 1000).is_err());
        // A byte flipped anywhere: an error or (a byte the decoders ignore) the same records.
        for at in (0..frame.len()).step_by(37) {
            let mut flipped = frame.clone();
            flipped[at] ^= 0x5a;
            if d.decompress(&record("zstd", &flipped, &data), &mut out, 1 << 30).is_ok() {
                assert!(out == data, "byte {at}");
            }
            // ruzstd in every build (no panic; the CRC is checked above, not here).
            let _ = zstd_rust(&mut ruzstd::decoding::FrameDecoder::new(), &flipped, &mut out, data.len());
        }
    }

    #[test]
    fn lz4_frames_of_the_mcap_writer_decompress_and_damage_is_an_error() {
        use std::io::Write;
        let data = sample();
        let mut e = lz4::EncoderBuilder::new()
            .block_checksum(lz4::liblz4::BlockChecksum::NoBlockChecksum)
            .build(Vec::new())
            .unwrap();
        e.write_all(&data).unwrap();
        let (frame, r) = e.finish();
        r.unwrap();
        let mut d = Decompressor::new().unwrap();
        let mut out = Vec::new();
        d.decompress(&record("lz4", &frame, &data), &mut out, 1 << 30).unwrap();
        assert!(out == data);
        let e =
            d.decompress(&record("lz4", &frame[..frame.len() / 2], &data), &mut out, 1 << 30).unwrap_err();
        assert!(e.contains("lz4"), "{e}");
        let short = ChunkRecord { uncompressed_size: 1000, ..record("lz4", &frame, &data) };
        let e = d.decompress(&short, &mut out, 1 << 30).unwrap_err();
        assert!(e.contains("not the 1000 its header gives"), "{e}");
        for at in (0..frame.len()).step_by(37) {
            let mut flipped = frame.clone();
            flipped[at] ^= 0x5a;
            if d.decompress(&record("lz4", &flipped, &data), &mut out, 1 << 30).is_ok() {
                assert!(out == data, "byte {at}");
            }
        }
    }

    #[test]
    fn a_spent_buffer_far_larger_than_the_chunk_is_not_kept() {
        let chunk =
            ChunkRecord { uncompressed_size: 3, uncompressed_crc: 0, compression: "", records: &[1, 2, 3] };
        let mut d = Decompressor::new().unwrap();
        let mut big = Vec::with_capacity(100 << 20);
        d.decompress(&chunk, &mut big, 1 << 30).unwrap();
        assert_eq!(big, [1, 2, 3]);
        assert!(big.capacity() < 1 << 20, "{} bytes kept for 3", big.capacity());
        // One of similar size is reused.
        let mut similar = Vec::with_capacity(1000);
        d.decompress(&chunk, &mut similar, 1 << 30).unwrap();
        assert_eq!(similar.capacity(), 1000);
    }
}
