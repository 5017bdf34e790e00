//! Chunk decompression in pure Rust, so the same code runs natively and on wasm32.

use std::io::Read;

/// Largest chunk rovmap will inflate (1 GiB); anything larger is treated as corrupt.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Inflates a chunk's records and checks them against the chunk's CRC
/// (`expected_crc == 0` means the writer did not compute one, as the spec allows).
pub(crate) fn decompress_chunk(
    compression: &str,
    compressed: &[u8],
    uncompressed_size: u64,
    expected_crc: u32,
) -> Result<Vec<u8>, String> {
    if uncompressed_size > MAX_CHUNK_BYTES {
        return Err(format!("declares {uncompressed_size} uncompressed bytes (limit {MAX_CHUNK_BYTES})"));
    }
    // The declared size is untrusted: reserve at most what a plausible
    // compression ratio allows; the buffer grows if the data really inflates.
    let plausible = (compressed.len() as u64).saturating_mul(32).saturating_add(1 << 16);
    let mut out = Vec::with_capacity(uncompressed_size.min(plausible) as usize);
    // Read one byte more than declared so that an over-long stream is detected.
    let limit = uncompressed_size + 1;
    match compression {
        "" => out.extend_from_slice(compressed),
        "zstd" => {
            let decoder =
                ruzstd::decoding::StreamingDecoder::new(compressed).map_err(|e| format!("zstd frame header: {e}"))?;
            decoder.take(limit).read_to_end(&mut out).map_err(|e| format!("zstd: {e}"))?;
        }
        "lz4" => {
            lz4_flex::frame::FrameDecoder::new(compressed)
                .take(limit)
                .read_to_end(&mut out)
                .map_err(|e| format!("lz4: {e}"))?;
        }
        other => return Err(format!("unsupported compression `{other}` (supported: zstd, lz4, none)")),
    }
    if out.len() as u64 != uncompressed_size {
        return Err(format!("inflates to {} bytes, header says {uncompressed_size}", out.len()));
    }
    if expected_crc != 0 {
        let crc = crc32fast::hash(&out);
        if crc != expected_crc {
            return Err(format!("CRC mismatch: header says {expected_crc:#010x}, data gives {crc:#010x}"));
        }
    }
    Ok(out)
}

/// Splits a chunk's (or the data section's) bytes into `(opcode, body)` records.
pub(crate) fn records(mut data: &[u8]) -> impl Iterator<Item = Result<(u8, &[u8]), String>> {
    let mut consumed = 0usize;
    std::iter::from_fn(move || {
        if data.is_empty() {
            return None;
        }
        let (&[opcode], rest) = data.split_first_chunk::<1>()?;
        let Some((len, rest)) = rest.split_first_chunk::<8>() else {
            data = &[];
            return Some(Err(format!("record header cut short at byte {consumed} of the chunk")));
        };
        let len = u64::from_le_bytes(*len);
        if len > rest.len() as u64 {
            data = &[];
            return Some(Err(format!(
                "record at byte {consumed} of the chunk claims {len} bytes, {} remain",
                rest.len()
            )));
        }
        let (body, rest) = rest.split_at(len as usize);
        data = rest;
        consumed += 9 + len as usize;
        Some(Ok((opcode, body)))
    })
}
