//! Reading one message of an MCAP recording from where it was listed: the recording is walked and
//! checked once when it is listed ([`super::layout`]), each message keeps its place
//! ([`MessageAt`]: its chunk's file offset and its record's offset in the chunk's unpacked
//! records), and reading it then checks and unpacks that one chunk only, under the same rules
//! (the record must fit the file and the budget, the chunk's declared sizes and compression ratio,
//! its records and their fields), so that reading every message of a recording of M messages
//! costs work linear in M. Nothing listed is trusted: a file changed since then is checked anew
//! where it is read, and a record that is no longer the listed message is an error.

use super::layout::{checked_chunk, le_u64, top_level_record, Placed, MAGIC, OP_CHUNK, OP_MESSAGE};
use super::McapError;
use crate::input::formats::fields::Encoding;

/// Where a message lies in its recording, and what its record said when the recording was listed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MessageAt {
    /// the file offset of the Chunk record holding it; None: a top-level record (an unchunked file)
    pub chunk: Option<u64>,
    /// the offset of the Message record: in the chunk's unpacked records, or in the file
    pub record: u64,
    /// the id of the message's channel, as its record gave it
    pub channel: u16,
    /// the message's log time in nanoseconds, as its record gave it
    pub log_time: u64,
    /// the bytes of its payload
    pub len: u64,
    /// how its payload is decoded (its channel's schema and message encoding)
    pub encoding: Encoding,
}

impl MessageAt {
    pub(crate) fn new(p: &Placed, encoding: Encoding) -> MessageAt {
        MessageAt {
            chunk: p.chunk,
            record: p.record,
            channel: p.channel,
            log_time: p.log_time,
            len: p.len,
            encoding,
        }
    }
}

/// The body of the top-level record at `offset`, which must be of `opcode` and fit the file and
/// the budget.
fn top_record(bytes: &[u8], offset: u64, opcode: u8, budget: u64) -> Result<&[u8], McapError> {
    let moved = McapError::NotListed {
        chunk: None,
        record: offset,
    };
    let pos = match usize::try_from(offset) {
        Ok(p) if p >= MAGIC.len() && p <= bytes.len() => p,
        _ => return Err(moved),
    };
    let (op, body) = top_level_record(bytes, pos, budget)?;
    if op != opcode {
        return Err(moved);
    }
    Ok(body)
}

/// The body of the record starting at byte `at` of a chunk's checked records, None when no record
/// starts there.
fn record_in(records: &[u8], at: u64) -> Option<(u8, &[u8])> {
    let mut pos = 0usize;
    while pos + 9 <= records.len() {
        let len = le_u64(records, pos + 1) as usize;
        // a crafted length may not wrap the end of the range around
        let body = records.get(pos + 9..(pos + 9).checked_add(len)?)?;
        if pos as u64 == at {
            return Some((records[pos], body));
        }
        if pos as u64 > at {
            return None;
        }
        pos += 9 + len;
    }
    None
}

/// The payload of a Message record, parsed by the `mcap` crate, when it is the listed message.
fn payload<'a>(body: &'a [u8], at: &MessageAt) -> Option<&'a [u8]> {
    match ::mcap::parse_record(OP_MESSAGE, body) {
        Ok(::mcap::records::Record::Message {
            header,
            data: std::borrow::Cow::Borrowed(data),
        }) if header.channel_id == at.channel
            && header.log_time == at.log_time
            && data.len() as u64 == at.len =>
        {
            Some(data)
        }
        _ => None,
    }
}

/// Reads the message at `at` of the recording `bytes` and hands its payload to `f`; no record
/// larger than `budget` is read.
pub(crate) fn read_at<R>(
    bytes: &[u8],
    at: &MessageAt,
    budget: u64,
    f: impl FnOnce(&[u8]) -> R,
) -> Result<R, McapError> {
    let moved = McapError::NotListed {
        chunk: at.chunk,
        record: at.record,
    };
    let Some(chunk) = at.chunk else {
        let body = top_record(bytes, at.record, OP_MESSAGE, budget)?;
        return payload(body, at).map(f).ok_or(moved);
    };
    let body = top_record(bytes, chunk, OP_CHUNK, budget).map_err(|e| match e {
        McapError::NotListed { .. } => McapError::NotListed {
            chunk: at.chunk,
            record: at.record,
        },
        e => e,
    })?;
    let (span, records) = checked_chunk(chunk, body, budget)?;
    if records.len() as u64 != span.uncompressed {
        return Err(McapError::Decompress {
            chunk,
            message: format!(
                "its records unpack to {} bytes, not the {} it declares",
                records.len(),
                span.uncompressed
            ),
        });
    }
    match record_in(&records, at.record) {
        Some((OP_MESSAGE, body)) => payload(body, at).map(f).ok_or(moved),
        _ => Err(moved),
    }
}
