//! Decompression of bag chunks: zstd and lz4 (MCAP), bz2 and lz4 (ROS 1), all pure Rust.

use std::io::Read;

/// Chunks larger than this once decompressed are refused as corrupt (a recorder writes chunks
/// of a few MB).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Decompresses one chunk. `codec` is the name the file gives ("" or "none" for stored
/// chunks); the output must be `expected` bytes long.
pub fn decompress(codec: &str, bytes: &[u8], expected: u64) -> Result<Vec<u8>, String> {
    if expected > MAX_CHUNK_BYTES {
        return Err(format!(
            "a chunk of {expected} bytes is beyond any recorder's"
        ));
    }
    let mut output = Vec::with_capacity(expected.min(64 << 20) as usize);
    let limit = expected + 1;
    let read = match codec {
        "" | "none" => return Ok(bytes.to_vec()),
        "zstd" => ruzstd::decoding::StreamingDecoder::new(bytes)
            .map_err(|error| format!("zstd: {error}"))?
            .take(limit)
            .read_to_end(&mut output),
        "lz4" => lz4_flex::frame::FrameDecoder::new(bytes)
            .take(limit)
            .read_to_end(&mut output),
        "bz2" => bzip2::read::MultiBzDecoder::new(bytes)
            .take(limit)
            .read_to_end(&mut output),
        other => return Err(format!("unknown chunk compression {other:?}")),
    };
    read.map_err(|error| format!("{codec}: {error}"))?;
    if output.len() as u64 != expected {
        return Err(format!(
            "{codec} chunk holds {} bytes, its header says {expected}",
            output.len()
        ));
    }
    Ok(output)
}

/// What a cut chunk still yields: its bytes decompressed up to the cut (stored chunks as
/// they are), at most `expected` bytes. A zstd chunk yields nothing: the decoder keeps its
/// window (usually the whole chunk) until the frame ends.
pub fn decompress_partial(codec: &str, bytes: &[u8], expected: u64) -> Vec<u8> {
    let limit = expected.min(MAX_CHUNK_BYTES);
    let mut output = Vec::new();
    let mut read_some = |mut reader: Box<dyn Read + '_>| {
        let mut buffer = [0u8; 4096];
        while (output.len() as u64) < limit {
            match reader.read(&mut buffer) {
                Ok(0) | Err(_) => break,
                Ok(n) => output.extend_from_slice(&buffer[..n]),
            }
        }
    };
    match codec {
        "" | "none" => return bytes[..bytes.len().min(limit as usize)].to_vec(),
        "zstd" => {
            if let Ok(decoder) = ruzstd::decoding::StreamingDecoder::new(bytes) {
                read_some(Box::new(decoder));
            }
        }
        "lz4" => read_some(Box::new(lz4_flex::frame::FrameDecoder::new(bytes))),
        "bz2" => read_some(Box::new(bzip2::read::MultiBzDecoder::new(bytes))),
        _ => {}
    }
    output.truncate(limit as usize);
    output
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_decompress_and_sizes_are_checked() {
        let data: Vec<u8> = (0..10_000u32)
            .flat_map(|v| (v % 97).to_le_bytes())
            .collect();
        let mut compressed = Vec::new();
        {
            let mut encoder = lz4_flex::frame::FrameEncoder::new(&mut compressed);
            std::io::Write::write_all(&mut encoder, &data).unwrap();
            encoder.finish().unwrap();
        }
        assert_eq!(
            decompress("lz4", &compressed, data.len() as u64).unwrap(),
            data
        );
        assert!(decompress("lz4", &compressed, 10).is_err());
        assert!(
            decompress(
                "lz4",
                &compressed[..compressed.len() / 2],
                data.len() as u64
            )
            .is_err()
        );
        assert!(decompress("zstd", b"not zstd", 4).is_err());
        let zstd = ruzstd::encoding::compress_to_vec(
            &data[..],
            ruzstd::encoding::CompressionLevel::Fastest,
        );
        assert_eq!(decompress("zstd", &zstd, data.len() as u64).unwrap(), data);
        let mut bz2 = Vec::new();
        {
            let mut encoder = bzip2::write::BzEncoder::new(&mut bz2, bzip2::Compression::fast());
            std::io::Write::write_all(&mut encoder, &data).unwrap();
            encoder.finish().unwrap();
        }
        assert_eq!(decompress("bz2", &bz2, data.len() as u64).unwrap(), data);
        assert_eq!(decompress("none", &data, data.len() as u64).unwrap(), data);
        // A cut stream yields what precedes the cut (bz2 and lz4 blocks), never more.
        let partial = decompress_partial(
            "lz4",
            &compressed[..compressed.len() * 3 / 4],
            data.len() as u64,
        );
        assert!(partial.len() < data.len() && data.starts_with(&partial));
        let partial = decompress_partial("bz2", &bz2[..bz2.len() / 2], data.len() as u64);
        assert!(data.starts_with(&partial));
        assert!(decompress("snappy", b"", 0).is_err());
    }
}
