//! MCAP recordings: PointCloud2 messages (`cdr` or `ros1` encoded) and `foxglove.PointCloud`
//! (protobuf) on chosen topics, one scan per message, in compressed (zstd, lz4) or plain chunks.
//! Corruption is an error naming the file. Nothing a file declares chooses what is allocated:
//! its top-level records are walked first (each must fit the file), every chunk's declared sizes
//! are checked against the file, the record budget and a compression-ratio bound, and records
//! inside chunks are read under the same budget.

use super::pointcloud2::{Encoding, PointCloud2};
use crate::error::{Error, Result};
use crate::scan::Scan;
use std::path::{Path, PathBuf};

/// The default record budget (`--max-record-bytes`): 512 MiB. No record of a recording (a
/// message, a chunk's compressed or uncompressed bytes) and no scan decoded from a message (its
/// points × the bytes per decoded point) may be larger; a file that declares more is refused with
/// an error naming the file and the offset. The largest real LiDAR messages (a 128-beam Ouster
/// at 2048 columns with every field) are under 20 MiB.
pub const DEFAULT_MAX_RECORD_BYTES: u64 = 512 << 20;

/// A compressed (zstd, lz4) chunk may declare at most this many uncompressed bytes per compressed
/// byte, plus [`CHUNK_RATIO_SLACK`]: real point clouds compress 2-10×, lz4 cannot pass 255×.
pub const MAX_CHUNK_RATIO: u64 = 1000;
/// What a compressed chunk may declare beyond [`MAX_CHUNK_RATIO`] × its compressed bytes (1 MiB),
/// for small, highly repetitive chunks.
pub const CHUNK_RATIO_SLACK: u64 = 1 << 20;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const OP_CHUNK: u8 = 0x06;

/// One PointCloud2 message of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct CloudMessage {
    pub topic: String,
    /// index among the messages of its topic
    pub index: usize,
    /// log time in nanoseconds
    pub log_time: u64,
}

fn encoding_of(ch: &::mcap::Channel) -> Option<Encoding> {
    let schema = ch.schema.as_ref()?;
    match (schema.name.as_str(), ch.message_encoding.as_str()) {
        ("foxglove.PointCloud", "protobuf") => Some(Encoding::FoxgloveProtobuf),
        (name, "cdr") if name.ends_with("PointCloud2") => Some(Encoding::Cdr),
        (name, "ros1") if name.ends_with("PointCloud2") => Some(Encoding::Ros1),
        _ => None,
    }
}

fn corrupt(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Mcap {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn le_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// Where a chunk lies in the file and what it declares.
struct ChunkSpan {
    offset: u64,
    end: u64,
    uncompressed: u64,
}

/// What [`validate_layout`] found: the chunks, and the largest record the reader may meet.
struct Layout {
    chunks: Vec<ChunkSpan>,
    record_limit: u64,
}

/// Walks the top-level records of `bytes` without decompressing anything: every record must fit
/// the file and the budget, and every chunk's declared sizes must fit its record, the budget and
/// the compression-ratio bound. A file without the MCAP magic is left to the parser's own error.
fn validate_layout(path: &Path, bytes: &[u8], budget: u64) -> Result<Layout> {
    let bad = |m: String| corrupt(path, m);
    let over = |what: String, n: u64| {
        bad(format!(
            "{what} claims {n} bytes, over the --max-record-bytes budget of {budget}"
        ))
    };
    let mut layout = Layout {
        chunks: Vec::new(),
        record_limit: 0,
    };
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        layout.record_limit = budget.min(bytes.len() as u64);
        return Ok(layout);
    }
    let len = bytes.len();
    let mut pos = MAGIC.len();
    while pos < len {
        let rest = len - pos;
        if rest == MAGIC.len() && &bytes[pos..] == MAGIC {
            break;
        }
        if rest < 9 {
            return Err(bad(format!(
                "record at offset {pos} is cut off ({rest} bytes left, a record header needs 9)"
            )));
        }
        let op = bytes[pos];
        let body_len = le_u64(bytes, pos + 1);
        let avail = (rest - 9) as u64;
        if body_len > avail {
            return Err(bad(format!(
                "record at offset {pos} (opcode {op:#04x}) claims {body_len} bytes, but the file has {avail} after it"
            )));
        }
        if body_len > budget {
            return Err(over(
                format!("record at offset {pos} (opcode {op:#04x})"),
                body_len,
            ));
        }
        let body = &bytes[pos + 9..pos + 9 + body_len as usize];
        if op == OP_CHUNK {
            layout
                .chunks
                .push(check_chunk(path, pos as u64, body, budget)?);
        }
        pos += 9 + body_len as usize;
    }
    // A record inside a chunk is no larger than its chunk's uncompressed bytes; any other record
    // no larger than the file.
    let largest_chunk = layout.chunks.iter().map(|c| c.uncompressed).max();
    layout.record_limit = budget.min((len as u64).max(largest_chunk.unwrap_or(0)));
    Ok(layout)
}

/// Checks one chunk's header (spec: start and end time, uncompressed size and CRC, compression
/// string, records byte array) against its record, the budget and the ratio bound.
fn check_chunk(path: &Path, offset: u64, body: &[u8], budget: u64) -> Result<ChunkSpan> {
    let bad = |m: String| corrupt(path, format!("chunk at offset {offset} {m}"));
    if body.len() < 32 {
        return Err(bad(format!(
            "is {} bytes, shorter than a chunk header",
            body.len()
        )));
    }
    let uncompressed = le_u64(body, 16);
    let comp_len = le_u32(body, 28) as usize;
    let Some(comp) = body.get(32..32 + comp_len) else {
        return Err(bad(format!(
            "names a compression of {comp_len} bytes, past its end"
        )));
    };
    let at = 32 + comp_len;
    let Some(records_len) = (body.len() >= at + 8).then(|| le_u64(body, at)) else {
        return Err(bad("ends before its records' length".into()));
    };
    let room = (body.len() - at - 8) as u64;
    if records_len > room {
        return Err(bad(format!(
            "claims {records_len} bytes of records, but holds {room}"
        )));
    }
    if uncompressed > budget {
        return Err(bad(format!(
            "declares {uncompressed} uncompressed bytes, over the --max-record-bytes budget of {budget}"
        )));
    }
    if !comp.is_empty()
        && uncompressed > 0
        && (records_len == 0
            || uncompressed > records_len.saturating_mul(MAX_CHUNK_RATIO) + CHUNK_RATIO_SLACK)
    {
        return Err(bad(format!(
            "declares {uncompressed} uncompressed bytes from {records_len} compressed bytes (at most {MAX_CHUNK_RATIO}× + {CHUNK_RATIO_SLACK} is accepted)"
        )));
    }
    Ok(ChunkSpan {
        offset,
        end: offset + 9 + body.len() as u64,
        uncompressed: if comp.is_empty() {
            records_len
        } else {
            uncompressed
        },
    })
}

/// Reads `buf` and counts how far, so that an error of the parser can name the chunk it was in.
struct Tracked<'a> {
    buf: &'a [u8],
    pos: std::rc::Rc<std::cell::Cell<usize>>,
}

impl std::io::Read for Tracked<'_> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        let at = self.pos.get().min(self.buf.len());
        let n = out.len().min(self.buf.len() - at);
        out[..n].copy_from_slice(&self.buf[at..at + n]);
        self.pos.set(at + n);
        Ok(n)
    }
}

/// The parser's error, with the chunk it was reading when it failed (the last byte read lies in it).
fn parse_error(
    path: &Path,
    e: ::mcap::McapError,
    layout: &Layout,
    read: usize,
    budget: u64,
) -> Error {
    let last = read.saturating_sub(1) as u64;
    let chunk = layout
        .chunks
        .iter()
        .find(|c| c.offset <= last && last < c.end);
    let message = match (chunk, &e) {
        (Some(c), ::mcap::McapError::RecordTooLarge { opcode, len }) if *len > budget => format!(
            "a record (opcode {opcode:#04x}) in the chunk at offset {} claims {len} bytes, over the --max-record-bytes budget of {budget}",
            c.offset
        ),
        (Some(c), ::mcap::McapError::RecordTooLarge { opcode, len }) => format!(
            "a record (opcode {opcode:#04x}) in the chunk at offset {} claims {len} bytes, more than the chunk holds",
            c.offset
        ),
        (Some(c), _) => format!("chunk at offset {}: {e}", c.offset),
        (None, _) => e.to_string(),
    };
    corrupt(path, message)
}

/// Visits every PointCloud2 message on `topics` (all PointCloud2 topics when empty), in file
/// order, reading no record larger than `budget` bytes.
fn for_each_cloud(
    path: &Path,
    topics: &[String],
    budget: u64,
    mut visit: impl FnMut(CloudMessage, Encoding, &[u8]) -> Result<bool>,
) -> Result<()> {
    let bytes = super::map_file(path)?;
    let run = || -> Result<()> {
        let layout = validate_layout(path, &bytes, budget)?;
        let limit = usize::try_from(layout.record_limit).unwrap_or(usize::MAX);
        let read = std::rc::Rc::new(std::cell::Cell::new(0));
        let source = Tracked {
            buf: &bytes,
            pos: read.clone(),
        };
        let options =
            ::mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(limit);
        let stream = ::mcap::io::MessageReader::new_with_options(source, options);
        let mut counts: std::collections::HashMap<String, usize> = Default::default();
        for msg in stream {
            let msg = msg.map_err(|e| parse_error(path, e, &layout, read.get(), budget))?;
            let Some(enc) = encoding_of(&msg.channel) else {
                continue;
            };
            if !topics.is_empty() && !topics.iter().any(|t| *t == msg.channel.topic) {
                continue;
            }
            let n = counts.entry(msg.channel.topic.clone()).or_default();
            let meta = CloudMessage {
                topic: msg.channel.topic.clone(),
                index: *n,
                log_time: msg.log_time,
            };
            *n += 1;
            if !visit(meta, enc, &msg.data)? {
                break;
            }
        }
        Ok(())
    };
    // The decoder must never take the process down on a hostile file: a panic inside the
    // third-party parser is reported like any other corruption.
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(run)) {
        Ok(r) => r,
        Err(_) => Err(corrupt(path, "the MCAP parser rejected the file")),
    }
}

/// Lists the PointCloud2 messages of a recording under the default budget.
pub fn list(path: &Path, topics: &[String]) -> Result<Vec<CloudMessage>> {
    list_within(path, topics, None)
}

/// Lists the PointCloud2 messages of a recording, reading no record larger than `max_record_bytes`
/// (None: [`DEFAULT_MAX_RECORD_BYTES`]).
pub fn list_within(
    path: &Path,
    topics: &[String],
    max_record_bytes: Option<u64>,
) -> Result<Vec<CloudMessage>> {
    let mut out = Vec::new();
    let budget = max_record_bytes.unwrap_or(DEFAULT_MAX_RECORD_BYTES);
    for_each_cloud(path, topics, budget, |m, _, _| {
        out.push(m);
        Ok(true)
    })?;
    Ok(out)
}

fn decode(
    path: &Path,
    meta: &CloudMessage,
    enc: Encoding,
    data: &[u8],
    budget: u64,
) -> Result<(Scan, usize)> {
    PointCloud2::decode(data, enc)
        .and_then(|m| m.to_scan_within(budget))
        .map_err(|message| Error::PointCloud {
            path: PathBuf::from(path),
            topic: meta.topic.clone(),
            index: meta.index,
            message,
        })
}

/// Reads message `index` of `topic` as a scan under the default budget; the second value counts
/// skipped non-finite points.
pub fn read_scan(path: &Path, topic: &str, index: usize) -> Result<(Scan, usize)> {
    read_scan_within(path, topic, index, None)
}

/// [`read_scan`] where no record read and no decoded scan may exceed `max_record_bytes` (None:
/// [`DEFAULT_MAX_RECORD_BYTES`]).
pub fn read_scan_within(
    path: &Path,
    topic: &str,
    index: usize,
    max_record_bytes: Option<u64>,
) -> Result<(Scan, usize)> {
    let mut found = None;
    let budget = max_record_bytes.unwrap_or(DEFAULT_MAX_RECORD_BYTES);
    for_each_cloud(path, &[topic.to_string()], budget, |m, enc, data| {
        if m.index == index {
            found = Some(decode(path, &m, enc, data, budget)?);
            return Ok(false);
        }
        Ok(true)
    })?;
    found.ok_or_else(|| Error::invalid(path, format!("no message {index} on topic {topic}")))
}

/// Reads every PointCloud2 message on `topics` as scans, in file order, under the default budget.
pub fn read_all(path: &Path, topics: &[String]) -> Result<Vec<(CloudMessage, Scan, usize)>> {
    let mut out = Vec::new();
    let budget = DEFAULT_MAX_RECORD_BYTES;
    for_each_cloud(path, topics, budget, |m, enc, data| {
        let (scan, skipped) = decode(path, &m, enc, data, budget)?;
        out.push((m, scan, skipped));
        Ok(true)
    })?;
    Ok(out)
}

/// Writes PointCloud2 messages to a new MCAP file (zstd chunks), one channel per topic.
pub fn write(
    path: &Path,
    encoding: Encoding,
    messages: &[(String, u64, PointCloud2)],
) -> Result<()> {
    write_compressed(path, encoding, Some(::mcap::Compression::Zstd), messages)
}

/// Writes PointCloud2 messages with the given chunk compression (None: uncompressed chunks).
pub fn write_compressed(
    path: &Path,
    encoding: Encoding,
    compression: Option<::mcap::Compression>,
    messages: &[(String, u64, PointCloud2)],
) -> Result<()> {
    let (schema_name, schema_enc, msg_enc) = match encoding {
        Encoding::Cdr => ("sensor_msgs/msg/PointCloud2", "ros2msg", "cdr"),
        Encoding::Ros1 => ("sensor_msgs/PointCloud2", "ros1msg", "ros1"),
        Encoding::FoxgloveProtobuf => ("foxglove.PointCloud", "protobuf", "protobuf"),
    };
    let mut buf = std::io::Cursor::new(Vec::new());
    let err = |e: ::mcap::McapError| corrupt(path, e);
    {
        let mut w = ::mcap::WriteOptions::new()
            .compression(compression)
            .create(&mut buf)
            .map_err(err)?;
        let schema = w.add_schema(schema_name, schema_enc, b"").map_err(err)?;
        let mut channels = std::collections::BTreeMap::new();
        for (seq, (topic, log_time, msg)) in messages.iter().enumerate() {
            let id = match channels.get(topic) {
                Some(id) => *id,
                None => {
                    let id = w
                        .add_channel(schema, topic, msg_enc, &Default::default())
                        .map_err(err)?;
                    channels.insert(topic.clone(), id);
                    id
                }
            };
            let header = ::mcap::records::MessageHeader {
                channel_id: id,
                sequence: seq as u32,
                log_time: *log_time,
                publish_time: *log_time,
            };
            w.write_to_known_channel(&header, &msg.encode(encoding))
                .map_err(err)?;
        }
        w.finish().map_err(err)?;
    }
    crate::atomic::write(path, &buf.into_inner())
}
