//! The layout of an MCAP recording, checked before the `mcap` crate parses a byte of it: the
//! top-level records are walked (each must fit the file and the record budget), every chunk's
//! declared sizes are checked against its record, the budget and a compression-ratio bound, its
//! records are unpacked (never past the declared size) and walked, and every length-prefixed field
//! must fit its record ([`super::record_fields`]). The walk also notes where each Message record
//! lies ([`Placed`]), so that a message can later be read from its own chunk alone
//! ([`super::index`]).

use super::McapError;

pub use crate::core::limits::{CHUNK_RATIO_SLACK, MAX_CHUNK_RATIO};

pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
pub(crate) const OP_CHUNK: u8 = 0x06;
pub(crate) const OP_MESSAGE: u8 = 0x05;
pub(crate) const OP_DATA_END: u8 = 0x0F;

pub(crate) fn le_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

pub(crate) fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// Where a chunk lies in the file and what it declares.
pub(crate) struct ChunkSpan {
    pub offset: u64,
    pub end: u64,
    /// the bytes of its records once unpacked
    pub uncompressed: u64,
}

/// A Message record the walk met, in file order: where it lies and its header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Placed {
    /// the file offset of the Chunk record holding it; None: a top-level record
    pub chunk: Option<u64>,
    /// the offset of its record: in its chunk's unpacked records, or in the file
    pub record: u64,
    pub channel: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    /// the bytes of its payload
    pub len: u64,
}

/// What [`validate_layout`] found: the chunks, the largest record the reader may meet, and the
/// Message records of the data section (those before a top-level Data End record; the parser
/// skips any after it).
pub(crate) struct Layout {
    pub chunks: Vec<ChunkSpan>,
    pub record_limit: u64,
    pub messages: Vec<Placed>,
    /// whether a Data End record was walked: every message of the data section lies before it
    pub data_end: bool,
}

/// The header of a Message record (channel id, sequence, log and publish time), None when the
/// record is too short for one (the parser reports it).
fn place(chunk: Option<u64>, record: usize, body: &[u8]) -> Option<Placed> {
    (body.len() >= 22).then(|| Placed {
        chunk,
        record: record as u64,
        channel: u16::from_le_bytes([body[0], body[1]]),
        sequence: le_u32(body, 2),
        log_time: le_u64(body, 6),
        publish_time: le_u64(body, 14),
        len: body.len() as u64 - 22,
    })
}

/// The Message records of a chunk's unpacked `records` (already walked by
/// [`super::record_fields::check_chunk_records`]).
fn place_in_chunk(chunk: u64, records: &[u8], out: &mut Vec<Placed>) {
    let mut pos = 0;
    while pos + 9 <= records.len() {
        let op = records[pos];
        let len = le_u64(records, pos + 1) as usize;
        // a crafted length may not wrap the end of the range around
        let end = (pos + 9).checked_add(len);
        let Some(body) = end.and_then(|e| records.get(pos + 9..e)) else {
            return;
        };
        if op == OP_MESSAGE {
            out.extend(place(Some(chunk), pos, body));
        }
        pos += 9 + len;
    }
}

/// The opcode and body of the top-level record at byte `pos` (past the leading magic, before
/// the end of `bytes`): its 9-byte header must be there, and its body must fit both the file and
/// `budget`.
pub(crate) fn top_level_record(
    bytes: &[u8],
    pos: usize,
    budget: u64,
) -> Result<(u8, &[u8]), McapError> {
    let rest = bytes.len() - pos;
    if rest < 9 {
        return Err(McapError::RecordCutOff {
            offset: pos,
            left: rest,
        });
    }
    let op = bytes[pos];
    let len = le_u64(bytes, pos + 1);
    let available = (rest - 9) as u64;
    if len > available {
        return Err(McapError::RecordPastEnd {
            offset: pos,
            opcode: op,
            len,
            available,
        });
    }
    if len > budget {
        return Err(McapError::RecordOverBudget {
            offset: pos,
            opcode: op,
            len,
            budget,
        });
    }
    Ok((op, &bytes[pos + 9..pos + 9 + len as usize]))
}

/// Walks the top-level records of `bytes` without decompressing anything: every record must fit
/// the file and the budget, and every chunk's declared sizes must fit its record, the budget and
/// the compression-ratio bound; the file must end with the closing magic. A file without the
/// MCAP magic is left to the parser's own error.
pub(crate) fn validate_layout(bytes: &[u8], budget: u64) -> Result<Layout, McapError> {
    walk(bytes, budget, true)
}

/// [`validate_layout`] of the part of a damaged file before its damage, which ends after a
/// complete record with no closing magic.
pub(crate) fn validate_prefix(bytes: &[u8], budget: u64) -> Result<Layout, McapError> {
    walk(bytes, budget, false)
}

fn walk(bytes: &[u8], budget: u64, closed: bool) -> Result<Layout, McapError> {
    let mut layout = Layout {
        chunks: Vec::new(),
        record_limit: 0,
        messages: Vec::new(),
        data_end: false,
    };
    let mut data_section = true;
    if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
        return Err(McapError::NoMagic { len: bytes.len() });
    }
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        layout.record_limit = budget.min(bytes.len() as u64);
        return Ok(layout);
    }
    let len = bytes.len();
    let mut pos = MAGIC.len();
    let mut magic_closes = false;
    while pos < len {
        let rest = len - pos;
        if rest == MAGIC.len() && &bytes[pos..] == MAGIC {
            magic_closes = true;
            break;
        }
        if rest < MAGIC.len() && MAGIC.starts_with(&bytes[pos..]) {
            return Err(McapError::MagicCutOff {
                offset: pos,
                left: rest,
            });
        }
        let (op, body) = top_level_record(bytes, pos, budget)?;
        if op == OP_CHUNK {
            let (span, records) = checked_chunk(pos as u64, body, budget)?;
            if data_section {
                place_in_chunk(pos as u64, &records, &mut layout.messages);
            }
            layout.chunks.push(span);
        } else {
            super::record_fields::check_record(op, body).map_err(|error| McapError::Field {
                offset: pos,
                opcode: op,
                error,
            })?;
            if op == OP_MESSAGE && data_section {
                layout.messages.extend(place(None, pos, body));
            }
            data_section &= op != OP_DATA_END;
        }
        pos += 9 + body.len();
    }
    layout.data_end = !data_section;
    if closed && !magic_closes {
        return Err(McapError::NoClosingMagic { offset: len });
    }
    // A record inside a chunk is no larger than its chunk's uncompressed bytes; any other record
    // no larger than the file.
    let largest_chunk = layout.chunks.iter().map(|c| c.uncompressed).max();
    layout.record_limit = budget.min((len as u64).max(largest_chunk.unwrap_or(0)));
    Ok(layout)
}

/// Checks one chunk's header (spec: start and end time, uncompressed size and CRC, compression
/// string, records byte array) against its record, the budget and the ratio bound.
fn check_chunk(offset: u64, body: &[u8], budget: u64) -> Result<ChunkSpan, McapError> {
    if body.len() < 32 {
        return Err(McapError::ChunkHeaderCutOff {
            offset,
            len: body.len(),
        });
    }
    let uncompressed = le_u64(body, 16);
    let comp_len = le_u32(body, 28) as usize;
    let Some(comp) = body.get(32..32 + comp_len) else {
        return Err(McapError::CompressionPastEnd {
            offset,
            len: comp_len,
        });
    };
    let at = 32 + comp_len;
    let Some(records_len) = (body.len() >= at + 8).then(|| le_u64(body, at)) else {
        return Err(McapError::NoRecordsLength { offset });
    };
    let room = (body.len() - at - 8) as u64;
    if records_len > room {
        return Err(McapError::RecordsPastEnd {
            offset,
            len: records_len,
            room,
        });
    }
    if uncompressed > budget {
        return Err(McapError::ChunkOverBudget {
            offset,
            uncompressed,
            budget,
        });
    }
    if !comp.is_empty()
        && uncompressed > 0
        && (records_len == 0
            || uncompressed > records_len.saturating_mul(MAX_CHUNK_RATIO) + CHUNK_RATIO_SLACK)
    {
        return Err(McapError::ChunkRatio {
            offset,
            uncompressed,
            compressed: records_len,
        });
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

/// Unpacks the records of a chunk whose header [`check_chunk`] accepted, into at most their
/// declared size, and checks them: every record and its length-prefixed fields must fit.
fn open_chunk(offset: u64, body: &[u8], budget: u64) -> Result<Vec<u8>, McapError> {
    let uncompressed = le_u64(body, 16);
    let comp_len = le_u32(body, 28) as usize;
    let comp = &body[32..32 + comp_len];
    let at = 32 + comp_len;
    let records_len = le_u64(body, at) as usize;
    let records = &body[at + 8..at + 8 + records_len];
    let size = if comp.is_empty() {
        records_len as u64
    } else {
        uncompressed
    };
    let plain = super::record_fields::decompress(comp, records, size).map_err(|message| {
        McapError::Decompress {
            chunk: offset,
            message,
        }
    })?;
    // the MCAP specification: a CRC-32 of the uncompressed records, 0 where none was taken
    let stored = le_u32(body, 24);
    if stored != 0 {
        let computed = crc32fast::hash(&plain);
        if computed != stored {
            return Err(McapError::ChunkCrc {
                chunk: offset,
                stored,
                computed,
            });
        }
    }
    use super::record_fields::ChunkProblem;
    super::record_fields::check_chunk_records(&plain).map_err(|p| match p {
        ChunkProblem::RecordTooLong { opcode, len, .. } if len > budget => {
            McapError::ChunkRecordOverBudget {
                chunk: offset,
                opcode,
                len,
                budget,
            }
        }
        ChunkProblem::RecordTooLong { opcode, len, .. } => McapError::ChunkRecordTooLarge {
            chunk: offset,
            opcode,
            len,
        },
        ChunkProblem::Field { at, opcode, error } => McapError::ChunkField {
            chunk: offset,
            at,
            opcode,
            error,
        },
    })?;
    Ok(plain)
}

/// [`check_chunk`], then [`open_chunk`]: a chunk's span and its checked, unpacked records.
pub(crate) fn checked_chunk(
    offset: u64,
    body: &[u8],
    budget: u64,
) -> Result<(ChunkSpan, Vec<u8>), McapError> {
    let span = check_chunk(offset, body, budget)?;
    let records = open_chunk(offset, body, budget)?;
    Ok((span, records))
}
