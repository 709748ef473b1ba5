//! MCAP recordings: PointCloud2 messages (`cdr` or `ros1` encoded) and `foxglove.PointCloud`
//! (protobuf) on chosen topics, one scan per message, in compressed (zstd, lz4) or plain chunks.
//! Corruption is an error naming the file. Nothing a file declares chooses what is allocated:
//! before the `mcap` crate parses anything, the layout is checked (`layout`: every
//! record must fit the file and the record budget, every chunk its declared sizes and a
//! compression-ratio bound, and the records inside chunks likewise). Listing a recording walks it
//! once and notes each message's place ([`MessageAt`]); reading a listed message checks and
//! unpacks its own chunk only (`index`). Messages are decoded by their channel's
//! schema and encoding ([`decode_message`]): PointCloud2 by [`super::pointcloud2`],
//! foxglove.PointCloud by [`super::foxglove`], both into the shared cloud of [`super::fields`].

pub use super::fields::Encoding;
mod index;
mod layout;
pub mod record_fields;
mod write;

use super::fields::{Decoded, PointCloud2};
use super::pointcloud2::Wire;
use super::{foxglove, pointcloud2};
use crate::core::error::{Error, Result};
use crate::core::scan::Scan;
use std::path::{Path, PathBuf};

pub use super::DEFAULT_MAX_RECORD_BYTES;

pub use index::MessageAt;
use layout::{validate_layout, validate_prefix, Layout, MAGIC};
pub use layout::{CHUNK_RATIO_SLACK, MAX_CHUNK_RATIO};
pub use write::{write, write_chunked, write_compressed};

/// One PointCloud2 message of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct CloudMessage {
    /// the topic of the message's channel
    pub topic: String,
    /// index among the messages of its topic
    pub index: usize,
    /// log time in nanoseconds
    pub log_time: u64,
    /// where it lies, for [`read_message`] (None where the parser's view of the file and the
    /// checked layout's differ; the message is then read by streaming the file to it)
    pub at: Option<MessageAt>,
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

pub use crate::core::error::decode::MessageError;

/// Decodes a message payload by its encoding (the channel's schema and `message_encoding`).
pub fn decode_message(bytes: &[u8], encoding: Encoding) -> Result<PointCloud2, MessageError> {
    Ok(match encoding {
        Encoding::Cdr => pointcloud2::decode(bytes, Wire::Cdr)?,
        Encoding::Ros1 => pointcloud2::decode(bytes, Wire::Ros1)?,
        Encoding::FoxgloveProtobuf => foxglove::decode(bytes)?,
    })
}

/// Encodes a message in `encoding` (little-endian CDR for ROS 2), for writers and tests.
pub fn encode_message(msg: &PointCloud2, encoding: Encoding) -> Vec<u8> {
    match encoding {
        Encoding::Cdr => pointcloud2::encode(msg, Wire::Cdr),
        Encoding::Ros1 => pointcloud2::encode(msg, Wire::Ros1),
        Encoding::FoxgloveProtobuf => foxglove::encode(msg),
    }
}

pub use crate::core::error::decode::McapError;

fn corrupt(path: &Path, cause: McapError) -> Error {
    Error::Mcap {
        path: path.to_path_buf(),
        cause,
    }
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
fn parse_error(e: ::mcap::McapError, layout: &Layout, read: usize, budget: u64) -> McapError {
    let last = read.saturating_sub(1) as u64;
    let chunk = layout
        .chunks
        .iter()
        .find(|c| c.offset <= last && last < c.end);
    match (chunk, e) {
        (Some(c), ::mcap::McapError::RecordTooLarge { opcode, len }) if len > budget => {
            McapError::ChunkRecordOverBudget {
                chunk: c.offset,
                opcode,
                len,
                budget,
            }
        }
        (Some(c), ::mcap::McapError::RecordTooLarge { opcode, len }) => {
            McapError::ChunkRecordTooLarge {
                chunk: c.offset,
                opcode,
                len,
            }
        }
        (Some(c), error) => McapError::InChunk {
            chunk: c.offset,
            error,
        },
        (None, error) => McapError::Parse(error),
    }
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
    // a recording cut off (or damaged) at a top-level record is read up to that record: the
    // complete messages before the damage are visited, then the damage is the error; damage past
    // the data section's end loses no message, and says so
    // (checked on every read, never memoised: a file's size and timestamp do not prove its bytes)
    let (layout, end, damage) = match validate_layout(&bytes, budget) {
        Ok(l) => (l, bytes.len(), None),
        Err(e) => match e.damage_offset() {
            Some(at) if at > MAGIC.len() && at <= bytes.len() => {
                bytes.intact(path)?;
                let l = validate_prefix(&bytes[..at], budget).map_err(|e| corrupt(path, e))?;
                // the record cut off may be the Data End itself: the data section ended before it
                let e = if l.data_end || bytes.get(at) == Some(&layout::OP_DATA_END) {
                    McapError::AfterDataEnd(Box::new(e))
                } else {
                    e
                };
                (l, at, Some(e))
            }
            _ => {
                bytes.intact(path)?;
                return Err(corrupt(path, e));
            }
        },
    };
    let limit = usize::try_from(layout.record_limit).unwrap_or(usize::MAX);
    let read = std::rc::Rc::new(std::cell::Cell::new(0));
    let source = Tracked {
        buf: &bytes[..end],
        pos: read.clone(),
    };
    let options = ::mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(limit);
    let stream = ::mcap::io::MessageReader::new_with_options(source, options);
    let mut counts: std::collections::HashMap<String, usize> = Default::default();
    // the k-th message the parser yields is the k-th the layout placed, while their headers agree
    let mut placed = layout.messages.iter();
    let mut agree = true;
    // the chunks the parser entered (it unpacks each one it reads into) are counted as work
    let entered = |read: usize| {
        for c in layout.chunks.iter().filter(|c| (c.offset as usize) < read) {
            record_fields::count_chunk(c.uncompressed);
        }
    };
    let result = 'walk: {
        for msg in stream {
            let msg = match msg {
                Ok(m) => m,
                // the reader meets the end of the complete records: the damage is the error
                Err(_) if damage.is_some() => break,
                Err(e) => {
                    break 'walk Err(corrupt(path, parse_error(e, &layout, read.get(), budget)))
                }
            };
            let place = placed.next().filter(|p| {
                agree &= p.channel == msg.channel.id
                    && p.sequence == msg.sequence
                    && p.log_time == msg.log_time
                    && p.publish_time == msg.publish_time
                    && p.len == msg.data.len() as u64;
                agree
            });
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
                at: place.map(|p| MessageAt::new(p, enc)),
            };
            *n += 1;
            match visit(meta, enc, &msg.data) {
                Ok(true) => {}
                Ok(false) => break 'walk Ok(()),
                Err(e) => break 'walk Err(e),
            }
        }
        match damage {
            Some(e) => Err(corrupt(path, e)),
            None => Ok(()),
        }
    };
    entered(read.get());
    // a recording that shrank while read: that, not what its zeros made, is the error
    bytes.intact(path)?;
    result
}

/// The work the MCAP reader has done since the process started, over all threads: a cheap,
/// time-independent measure of what reading a recording costs (tests compare it between
/// recordings of different lengths). Counted only with the `work-counters` feature, which
/// `scripts/test` enables; no build for use has it.
#[cfg(feature = "work-counters")]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Work {
    /// chunks unpacked (decompressed, or copied when stored plain), by lasermix's checks or by the
    /// `mcap` crate's parser
    pub chunks_decompressed: u64,
    /// the uncompressed bytes of those chunks
    pub bytes_decompressed: u64,
}

/// See [`Work`].
#[cfg(feature = "work-counters")]
pub fn work() -> Work {
    let (chunks_decompressed, bytes_decompressed) = record_fields::chunks_counted();
    Work {
        chunks_decompressed,
        bytes_decompressed,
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
    match list_partial(path, topics, max_record_bytes) {
        (out, None) => Ok(out),
        (_, Some(e)) => Err(e),
    }
}

/// [`list_within`] that keeps what it read: the messages listed before an error (a truncated or
/// damaged recording), and the error.
pub fn list_partial(
    path: &Path,
    topics: &[String],
    max_record_bytes: Option<u64>,
) -> (Vec<CloudMessage>, Option<Error>) {
    let mut out = Vec::new();
    let budget = max_record_bytes.unwrap_or(DEFAULT_MAX_RECORD_BYTES);
    let r = for_each_cloud(path, topics, budget, |m, _, _| {
        out.push(m);
        Ok(true)
    });
    (out, r.err())
}

fn decode(
    path: &Path,
    topic: &str,
    index: usize,
    enc: Encoding,
    data: &[u8],
    budget: u64,
) -> Result<Decoded> {
    decode_message(data, enc)
        .and_then(|m| Ok(m.decode_within(budget)?))
        .map_err(|cause| Error::PointCloud {
            path: PathBuf::from(path),
            topic: topic.to_string(),
            index,
            cause,
        })
}

/// Reads message `index` of `topic` as a scan under the default budget; the second value counts
/// skipped non-finite points.
pub fn read_scan(path: &Path, topic: &str, index: usize) -> Result<(Scan, usize)> {
    read_scan_within(path, topic, index, None)
}

/// [`read_scan`] where no record read and no decoded scan may exceed `max_record_bytes` (None:
/// [`DEFAULT_MAX_RECORD_BYTES`]). The recording is checked and streamed up to the message; a
/// listed message is read more cheaply by [`read_message`].
pub fn read_scan_within(
    path: &Path,
    topic: &str,
    index: usize,
    max_record_bytes: Option<u64>,
) -> Result<(Scan, usize)> {
    read_message(path, topic, index, None, max_record_bytes).map(|d| (d.scan, d.skipped))
}

/// Reads message `index` of `topic` as a decoded cloud (the scan, the points skipped for
/// non-finite coordinates, the first non-finite intensity). With its place `at` from [`list`],
/// only the chunk holding it is checked and unpacked; without, the recording is checked and
/// streamed up to it. No record read and no decoded scan may exceed `max_record_bytes` (None:
/// [`DEFAULT_MAX_RECORD_BYTES`]).
pub fn read_message(
    path: &Path,
    topic: &str,
    index: usize,
    at: Option<&MessageAt>,
    max_record_bytes: Option<u64>,
) -> Result<Decoded> {
    let budget = max_record_bytes.unwrap_or(DEFAULT_MAX_RECORD_BYTES);
    if let Some(at) = at {
        let bytes = super::map_file(path)?;
        let decoded = index::read_at(&bytes, at, budget, |data| {
            decode(path, topic, index, at.encoding, data, budget)
        })
        .map_err(|e| corrupt(path, e));
        bytes.intact(path)?;
        return decoded?;
    }
    let mut found = None;
    let r = for_each_cloud(path, &[topic.to_string()], budget, |m, enc, data| {
        if m.index == index {
            found = Some(decode(path, topic, index, enc, data, budget)?);
            return Ok(false);
        }
        Ok(true)
    });
    if let Some(f) = found {
        return Ok(f);
    }
    r?;
    Err(Error::invalid(
        path,
        format!("no message {index} on topic {topic}"),
    ))
}

/// The error for a decoded message whose point `point` has a non-finite intensity read from
/// `field` ([`Decoded::non_finite_intensity`]), naming the file, the message and the point.
pub fn non_finite_intensity(
    path: &Path,
    topic: &str,
    index: usize,
    (point, field): (usize, String),
) -> Error {
    Error::PointCloud {
        path: path.to_path_buf(),
        topic: topic.to_string(),
        index,
        cause: MessageError::NonFiniteIntensity { point, field },
    }
}
