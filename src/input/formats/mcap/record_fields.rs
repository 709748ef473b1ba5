//! The length-prefixed fields inside MCAP records (strings, byte arrays, maps), checked against
//! their record before the `mcap` crate parses it: the crate allocates a field's declared length
//! before it finds that the record is shorter, so a 4-byte length of 0xFFFFFFFF in a 100-byte
//! file would cost 4 GiB. Records inside chunks are checked too, compressed chunks after a
//! decompression bounded by their (already checked) declared size.

pub use crate::core::error::decode::FieldError;

/// A cursor over one record's body.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn fixed(&mut self, n: usize, what: &'static str) -> Result<(), FieldError> {
        self.take(n as u64, what).map(|_| ())
    }
    fn take(&mut self, n: u64, what: &'static str) -> Result<&[u8], FieldError> {
        let room = self.body.len() - self.at;
        if n > room as u64 {
            return Err(FieldError {
                what,
                len: n,
                at: self.at,
                size: self.body.len(),
            });
        }
        let s = &self.body[self.at..self.at + n as usize];
        self.at += n as usize;
        Ok(s)
    }
    fn len_u32(&mut self, what: &'static str) -> Result<u64, FieldError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)
    }
    /// a string or byte array with a u32 length
    fn bytes32(&mut self, what: &'static str) -> Result<(), FieldError> {
        let n = self.len_u32(what)?;
        self.take(n, what).map(|_| ())
    }
    /// a byte array with a u64 length
    fn bytes64(&mut self, what: &'static str) -> Result<(), FieldError> {
        let b = self.take(8, what)?;
        let n = u64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
        self.take(n, what).map(|_| ())
    }
    /// a map<string, string>: its u32 byte length, then each key and value within it
    fn string_map(&mut self, what: &'static str) -> Result<(), FieldError> {
        let n = self.len_u32(what)?;
        let start = self.at;
        self.take(n, what)?;
        let mut inner = Fields {
            body: &self.body[..start + n as usize],
            at: start,
        };
        while inner.at < inner.body.len() {
            inner.bytes32(what)?;
            inner.bytes32(what)?;
        }
        Ok(())
    }
}

/// Checks the length-prefixed fields of a record of `opcode` (MCAP spec, version 0) against
/// `body`. Records without such fields, and unknown opcodes, pass.
pub fn check_record(opcode: u8, body: &[u8]) -> Result<(), FieldError> {
    let mut f = Fields { body, at: 0 };
    match opcode {
        // Header: profile, library
        0x01 => {
            f.bytes32("the profile")?;
            f.bytes32("the library")
        }
        // Schema: id, name, encoding, data
        0x03 => {
            f.fixed(2, "the schema id")?;
            f.bytes32("the schema name")?;
            f.bytes32("the schema encoding")?;
            f.bytes32("the schema data")
        }
        // Channel: id, schema id, topic, message encoding, metadata
        0x04 => {
            f.fixed(4, "the channel ids")?;
            f.bytes32("the topic")?;
            f.bytes32("the message encoding")?;
            f.string_map("the channel metadata")
        }
        // Message index: channel id, records
        0x07 => {
            f.fixed(2, "the channel id")?;
            f.bytes32("the message index")
        }
        // Chunk index: times, offset, length, message index offsets, ..., compression
        0x08 => {
            f.fixed(32, "the chunk index times and offsets")?;
            f.bytes32("the message index offsets")?;
            f.fixed(8, "the message index length")?;
            f.bytes32("the compression")
        }
        // Attachment: times, name, media type, data, crc
        0x09 => {
            f.fixed(16, "the attachment times")?;
            f.bytes32("the attachment name")?;
            f.bytes32("the media type")?;
            f.bytes64("the attachment data")
        }
        // Attachment index: offset, length, times, data size, name, media type
        0x0A => {
            f.fixed(40, "the attachment index fields")?;
            f.bytes32("the attachment name")?;
            f.bytes32("the media type")
        }
        // Statistics: counts and times, then the channel message counts
        0x0B => {
            f.fixed(42, "the statistics counts")?;
            f.bytes32("the channel message counts")
        }
        // Metadata: name, metadata
        0x0C => {
            f.bytes32("the metadata name")?;
            f.string_map("the metadata")
        }
        // Metadata index: offset, length, name
        0x0D => {
            f.fixed(16, "the metadata index offsets")?;
            f.bytes32("the metadata name")
        }
        _ => Ok(()),
    }
}

/// What is wrong inside a chunk's records.
#[derive(Debug)]
pub enum ChunkProblem {
    /// the record at `at` claims `len` bytes, more than the chunk holds after it
    RecordTooLong {
        /// the record's start, in bytes from the start of the chunk's records
        at: usize,
        /// the record's opcode
        opcode: u8,
        /// the body length its header declares, in bytes
        len: u64,
    },
    /// a field of the record at `at` does not fit it
    Field {
        /// the record's start, in bytes from the start of the chunk's records
        at: usize,
        /// the record's opcode
        opcode: u8,
        /// the field that does not fit, and where it lies in the record's body
        error: FieldError,
    },
}

/// Walks the records of a chunk's (decompressed) `records`: each must fit the chunk, and its
/// fields must fit the record. A record cut off by the chunk's end is left to the parser.
pub fn check_chunk_records(records: &[u8]) -> Result<(), ChunkProblem> {
    let mut pos = 0;
    while pos + 9 <= records.len() {
        let op = records[pos];
        let room = (records.len() - pos - 9) as u64;
        let len = u64::from_le_bytes(records[pos + 1..pos + 9].try_into().unwrap_or([0; 8]));
        if len > room {
            return Err(ChunkProblem::RecordTooLong {
                at: pos,
                opcode: op,
                len,
            });
        }
        let body = &records[pos + 9..pos + 9 + len as usize];
        check_record(op, body).map_err(|error| ChunkProblem::Field {
            at: pos,
            opcode: op,
            error,
        })?;
        pos += 9 + len as usize;
    }
    Ok(())
}

#[cfg(feature = "work-counters")]
static CHUNKS_DECOMPRESSED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
#[cfg(feature = "work-counters")]
static BYTES_DECOMPRESSED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Counts one chunk's decompression (or, for an uncompressed chunk, its records' copy) of `bytes`
/// bytes: ours in [`decompress`], and the `mcap` crate's while it streams a chunk. Only with the
/// `work-counters` feature (the tests' measure of work); a no-op otherwise.
#[inline(always)]
pub(crate) fn count_chunk(bytes: u64) {
    #[cfg(feature = "work-counters")]
    {
        use std::sync::atomic::Ordering::Relaxed;
        CHUNKS_DECOMPRESSED.fetch_add(1, Relaxed);
        BYTES_DECOMPRESSED.fetch_add(bytes, Relaxed);
    }
    let _ = bytes;
}

/// The chunks (and their uncompressed bytes) unpacked since the process started, over all
/// threads: [`crate::input::formats::mcap::work`].
#[cfg(feature = "work-counters")]
pub(crate) fn chunks_counted() -> (u64, u64) {
    use std::sync::atomic::Ordering::Relaxed;
    (
        CHUNKS_DECOMPRESSED.load(Relaxed),
        BYTES_DECOMPRESSED.load(Relaxed),
    )
}

/// Decompresses a chunk's records (`zstd`, `lz4` frames, or none) into at most `uncompressed`
/// bytes (what lies beyond is not decompressed; the parser judges a chunk that lies about its size).
pub fn decompress(compression: &[u8], data: &[u8], uncompressed: u64) -> Result<Vec<u8>, String> {
    use std::io::Read;
    count_chunk(uncompressed);
    let cap = uncompressed as usize;
    let mut out = Vec::new();
    out.try_reserve_exact(cap)
        .map_err(|_| format!("no memory for {cap} bytes"))?;
    match compression {
        b"" => out.extend_from_slice(&data[..data.len().min(cap)]),
        b"zstd" => {
            let d = zstd::stream::read::Decoder::new(data).map_err(|e| e.to_string())?;
            d.take(uncompressed)
                .read_to_end(&mut out)
                .map_err(|e| format!("zstd: {e}"))?;
        }
        b"lz4" => {
            let d = lz4::Decoder::new(data).map_err(|e| e.to_string())?;
            d.take(uncompressed)
                .read_to_end(&mut out)
                .map_err(|e| format!("lz4: {e}"))?;
        }
        other => {
            return Err(format!(
                "unknown compression {:?}",
                String::from_utf8_lossy(other)
            ))
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    fn s(x: &[u8]) -> Vec<u8> {
        let mut v = (x.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(x);
        v
    }
    #[test]
    fn fields_that_fit_pass_and_huge_lengths_are_refused() {
        let mut ok = vec![1, 0, 1, 0];
        ok.extend(s(b"/velodyne_points"));
        ok.extend(s(b"cdr"));
        let mut meta = s(b"k");
        meta.extend(s(b"v"));
        ok.extend(s(&meta));
        assert!(check_record(0x04, &ok).is_ok());
        let mut bad = vec![1, 0, 1, 0];
        bad.extend(0xFFFF_FFFFu32.to_le_bytes());
        bad.extend(b"abc");
        let e = check_record(0x04, &bad).unwrap_err();
        assert_eq!((e.what, e.len), ("the topic", 0xFFFF_FFFF));
        // a metadata entry whose key claims more than the map
        let mut m = vec![1, 0, 1, 0];
        m.extend(s(b"/t"));
        m.extend(s(b"cdr"));
        let mut inner = 0xFFFF_FFF0u32.to_le_bytes().to_vec();
        inner.extend(b"xx");
        m.extend(s(&inner));
        assert!(check_record(0x04, &m).is_err());
        assert!(check_record(0x01, &0xFFFF_FFFFu32.to_le_bytes()).is_err());
    }
}
