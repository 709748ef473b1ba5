//! What a decoder found wrong with the bytes of a point-cloud format: the PointCloud2 and
//! foxglove.PointCloud messages, their field layouts, and MCAP recordings. These are the causes
//! the crate's [`Error`](super::Error) carries; the format modules re-export them where they are
//! raised (`input::formats::{pointcloud2, foxglove, fields, mcap}`).

use crate::core::limits::{CHUNK_RATIO_SLACK, MAX_CHUNK_RATIO};

// ---- PointCloud2 messages (input::formats::pointcloud2)
/// Why a PointCloud2 message's bytes cannot be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PointCloud2Error {
    #[error("message shorter than its CDR encapsulation header ({len} bytes, needs 4)")]
    NoEncapsulation { len: usize },
    #[error("unsupported CDR encapsulation {:#04x}{:02x}", .0[0], .0[1])]
    UnsupportedEncapsulation([u8; 2]),
    #[error("message ends early (needs {needs} bytes at offset {offset}, has {len})")]
    Truncated {
        needs: usize,
        offset: usize,
        len: usize,
    },
    #[error("implausible field count {0}")]
    TooManyFields(usize),
    #[error("a string field ({field}) is not UTF-8")]
    NotUtf8 { field: &'static str },
}

// ---- foxglove.PointCloud messages (input::formats::foxglove)
/// Why a `foxglove.PointCloud` message's bytes cannot be decoded. Offsets count from the start of
/// the message.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FoxgloveError {
    #[error("protobuf varint at offset {offset} runs past the end")]
    VarintPastEnd { offset: usize },
    #[error("protobuf varint at offset {offset} longer than 10 bytes")]
    VarintTooLong { offset: usize },
    #[error(
        "protobuf field runs past the end (needs {needs} bytes at offset {offset}, has {len})"
    )]
    FieldPastEnd {
        needs: u64,
        offset: usize,
        len: usize,
    },
    #[error("unsupported protobuf wire type {wire_type} at offset {offset}")]
    UnsupportedWireType { wire_type: u64, offset: usize },
    #[error("unknown foxglove NumericType {0}")]
    UnknownNumericType(u64),
    #[error("a string field ({field}) is not UTF-8")]
    NotUtf8 { field: &'static str },
    #[error("point_stride {0} too large")]
    StrideTooLarge(u64),
    #[error("field offset {0} too large")]
    OffsetTooLarge(u64),
    #[error("point_stride is 0")]
    ZeroStride,
    #[error("too many points for one message ({0})")]
    TooManyPoints(usize),
    #[error("point_stride {stride} × {points} points overflows")]
    RowOverflow { stride: u32, points: u32 },
}

// ---- field layouts of point clouds (input::formats::fields)
/// Why a cloud's field layout cannot be converted to a scan.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error("no `{field}` field (fields: {})", present.join(", "))]
    MissingField {
        field: &'static str,
        present: Vec<String>,
    },
    #[error("field {field} has unknown datatype {datatype}")]
    UnknownDatatype { field: String, datatype: u8 },
    #[error(
        "field {field} (offset {offset}, {size} bytes) does not fit in point_step {point_step}"
    )]
    OutsidePoint {
        field: String,
        offset: u32,
        size: usize,
        point_step: u32,
    },
    #[error("fields {a} (offset {a_offset}) and {b} (offset {b_offset}) overlap")]
    Overlap {
        a: &'static str,
        a_offset: usize,
        b: &'static str,
        b_offset: usize,
    },
    #[error("width {width} × point_step {point_step} overflows")]
    RowOverflow { width: u32, point_step: u32 },
    #[error("row_step {row_step} is less than width {width} × point_step {point_step}")]
    RowStepTooSmall {
        row_step: u32,
        width: u32,
        point_step: u32,
    },
    #[error("size of {height} rows with row_step {row_step} overflows")]
    SizeOverflow { height: u32, row_step: u32 },
    #[error(
        "data holds {len} bytes but {height}×{width} points with row_step {row_step} need {need}"
    )]
    DataTooShort {
        len: usize,
        height: u32,
        width: u32,
        row_step: u32,
        need: usize,
    },
    #[error("{points} points would decode to {bytes} bytes, over the record budget of {budget}")]
    OverBudget {
        points: usize,
        bytes: u64,
        budget: u64,
    },
}

// ---- record fields of MCAP (input::formats::mcap::record_fields)
/// A field that does not fit its record.
#[derive(Debug, thiserror::Error)]
#[error("{what} of {len} bytes at byte {at} of the record, which holds {size}")]
pub struct FieldError {
    pub what: &'static str,
    pub len: u64,
    pub at: usize,
    pub size: usize,
}

/// Why a message cannot be decoded into a scan: its bytes (by its encoding), or its field layout.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MessageError {
    #[error(transparent)]
    PointCloud2(#[from] PointCloud2Error),
    #[error(transparent)]
    Foxglove(#[from] FoxgloveError),
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// a point with finite coordinates and a non-finite intensity (`point`: its index in the
    /// message, counting the points skipped for non-finite coordinates; `field`: the field read as
    /// the intensity)
    #[error("point {point} has a non-finite intensity (field `{field}`)")]
    NonFiniteIntensity { point: usize, field: String },
}

/// What is wrong with a recording: its layout (found before anything is decompressed), or what
/// the MCAP parser met. Offsets are byte offsets in the file.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    #[error("record at offset {offset} is cut off ({left} bytes left, a record header needs 9)")]
    RecordCutOff { offset: usize, left: usize },
    #[error("record at offset {offset} (opcode {opcode:#04x}) claims {len} bytes, but the file has {available} after it")]
    RecordPastEnd {
        offset: usize,
        opcode: u8,
        len: u64,
        available: u64,
    },
    #[error("record at offset {offset} (opcode {opcode:#04x}) claims {len} bytes, over the record budget of {budget}")]
    RecordOverBudget {
        offset: usize,
        opcode: u8,
        len: u64,
        budget: u64,
    },
    #[error("chunk at offset {offset} is {len} bytes, shorter than a chunk header")]
    ChunkHeaderCutOff { offset: u64, len: usize },
    #[error("chunk at offset {offset} names a compression of {len} bytes, past its end")]
    CompressionPastEnd { offset: u64, len: usize },
    #[error("chunk at offset {offset} ends before its records' length")]
    NoRecordsLength { offset: u64 },
    #[error("chunk at offset {offset} claims {len} bytes of records, but holds {room}")]
    RecordsPastEnd { offset: u64, len: u64, room: u64 },
    #[error("chunk at offset {offset} declares {uncompressed} uncompressed bytes, over the record budget of {budget}")]
    ChunkOverBudget {
        offset: u64,
        uncompressed: u64,
        budget: u64,
    },
    #[error("chunk at offset {offset} declares {uncompressed} uncompressed bytes from {compressed} compressed bytes (at most {MAX_CHUNK_RATIO}× + {CHUNK_RATIO_SLACK} is accepted)")]
    ChunkRatio {
        offset: u64,
        uncompressed: u64,
        compressed: u64,
    },
    #[error("a record (opcode {opcode:#04x}) in the chunk at offset {chunk} claims {len} bytes, over the record budget of {budget}")]
    ChunkRecordOverBudget {
        chunk: u64,
        opcode: u8,
        len: u64,
        budget: u64,
    },
    #[error("a record (opcode {opcode:#04x}) in the chunk at offset {chunk} claims {len} bytes, more than the chunk holds")]
    ChunkRecordTooLarge { chunk: u64, opcode: u8, len: u64 },
    /// a length-prefixed field longer than its record (checked before the parser allocates it)
    #[error("record at offset {offset} (opcode {opcode:#04x}): {error}")]
    Field {
        offset: usize,
        opcode: u8,
        error: FieldError,
    },
    /// the same inside a chunk (`at`: the record's position in the chunk's decompressed records)
    #[error("chunk at offset {chunk}, record at byte {at} of its records (opcode {opcode:#04x}): {error}")]
    ChunkField {
        chunk: u64,
        at: usize,
        opcode: u8,
        error: FieldError,
    },
    #[error("chunk at offset {chunk}: {message}")]
    Decompress { chunk: u64, message: String },
    /// the parser's error while it read the chunk at `chunk`
    #[error("chunk at offset {chunk}: {error}")]
    InChunk {
        chunk: u64,
        error: ::mcap::McapError,
    },
    /// the parser's error outside any chunk
    #[error("{0}")]
    Parse(::mcap::McapError),
    /// the writer's error
    #[error("{0}")]
    Write(::mcap::McapError),
    /// a message read from where it was listed is not there any more
    #[error("{}", match chunk {
        Some(c) => format!("the message listed at byte {record} of the records of the chunk at offset {c} is not there (the file changed since it was listed)"),
        None => format!("the message listed at offset {record} is not there (the file changed since it was listed)"),
    })]
    NotListed { chunk: Option<u64>, record: u64 },
}

impl McapError {
    /// Where a recording is cut off: the offset of the first top-level record that does not fit
    /// the file. The complete records before it can still be read.
    pub fn damage_offset(&self) -> Option<usize> {
        match self {
            McapError::RecordCutOff { offset, .. } | McapError::RecordPastEnd { offset, .. } => {
                Some(*offset)
            }
            _ => None,
        }
    }
}
