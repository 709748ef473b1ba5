//! What a decoder found wrong with the bytes of a point-cloud format: the PointCloud2 and
//! foxglove.PointCloud messages, their field layouts, and MCAP recordings. These are the causes
//! the crate's [`Error`](super::Error) carries; the format modules re-export them where they are
//! raised (`input::formats::{pointcloud2, foxglove, fields, mcap}`).

use crate::core::limits::{CHUNK_RATIO_SLACK, MAX_CHUNK_RATIO};

// ---- PointCloud2 messages (input::formats::pointcloud2)
/// Why a PointCloud2 message's bytes cannot be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PointCloud2Error {
    /// a CDR message shorter than its 4-byte encapsulation header
    #[error("message shorter than its CDR encapsulation header ({len} bytes, needs 4)")]
    NoEncapsulation {
        /// the message's length in bytes
        len: usize,
    },
    /// a CDR encapsulation other than plain CDR (`00 00` big-endian, `00 01` little-endian); the
    /// value: its first two bytes
    #[error("unsupported CDR encapsulation {:#04x}{:02x}", .0[0], .0[1])]
    UnsupportedEncapsulation([u8; 2]),
    /// the message ends inside a value it declares
    #[error("message ends early (needs {needs} bytes at offset {offset}, has {len})")]
    Truncated {
        /// the bytes the value needs
        needs: usize,
        /// where the value starts, in bytes from the start of the message (CDR header included)
        offset: usize,
        /// the message's length in bytes
        len: usize,
    },
    /// a message declaring more than 1024 point fields (the count)
    #[error("implausible field count {0}")]
    TooManyFields(usize),
    /// a string that is not valid UTF-8
    #[error("a string field ({field}) is not UTF-8")]
    NotUtf8 {
        /// which string: `frame_id` or `field name`
        field: &'static str,
    },
}

// ---- foxglove.PointCloud messages (input::formats::foxglove)
/// Why a `foxglove.PointCloud` message's bytes cannot be decoded. Offsets count from the start of
/// the message.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FoxgloveError {
    /// a varint cut off by the end of the message (or of the embedded message holding it)
    #[error("protobuf varint at offset {offset} runs past the end")]
    VarintPastEnd {
        /// where the varint starts
        offset: usize,
    },
    /// a varint whose 10th byte still has its continuation bit set
    #[error("protobuf varint at offset {offset} longer than 10 bytes")]
    VarintTooLong {
        /// where the varint starts
        offset: usize,
    },
    /// a fixed-width or length-delimited value longer than what is left of its (embedded) message
    #[error(
        "protobuf field runs past the end (needs {needs} bytes at offset {offset}, has {len})"
    )]
    FieldPastEnd {
        /// the bytes the value needs (its fixed width or its declared length)
        needs: u64,
        /// where the value starts
        offset: usize,
        /// where the message (or the embedded message holding the value) ends
        len: usize,
    },
    /// a field of wire type 3 or 4 (groups) or 6 or 7 (undefined), which the reader does not read
    #[error("unsupported protobuf wire type {wire_type} at offset {offset}")]
    UnsupportedWireType {
        /// the wire type: the low 3 bits of the field's key
        wire_type: u64,
        /// where the field's key starts
        offset: usize,
    },
    /// a field `type` that is not a foxglove NumericType (1 to 8); the value: that type
    #[error("unknown foxglove NumericType {0}")]
    UnknownNumericType(u64),
    /// a string that is not valid UTF-8
    #[error("a string field ({field}) is not UTF-8")]
    NotUtf8 {
        /// which string: `frame_id` or `field name`
        field: &'static str,
    },
    /// a point_stride over `u32::MAX` (the value)
    #[error("point_stride {0} too large")]
    StrideTooLarge(u64),
    /// a field offset over `u32::MAX` (the value)
    #[error("field offset {0} too large")]
    OffsetTooLarge(u64),
    /// a point_stride of 0, or none given
    #[error("point_stride is 0")]
    ZeroStride,
    /// more points (data bytes / point_stride) than a `u32` holds (the count)
    #[error("too many points for one message ({0})")]
    TooManyPoints(usize),
    /// point_stride × points, the bytes of the single row, does not fit a `u32`
    #[error("point_stride {stride} × {points} points overflows")]
    RowOverflow {
        /// the point_stride, in bytes
        stride: u32,
        /// the points: data bytes / point_stride
        points: u32,
    },
}

// ---- field layouts of point clouds (input::formats::fields)
/// Why a cloud's field layout cannot be converted to a scan.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    /// no field for a required coordinate
    #[error("no `{field}` field (fields: {})", present.join(", "))]
    MissingField {
        /// the coordinate: `x`, `y` or `z`
        field: &'static str,
        /// the names of the cloud's fields
        present: Vec<String>,
    },
    /// a field that is read (coordinate, intensity, ring or time) with a datatype outside 1 to 8
    #[error("field {field} has unknown datatype {datatype}")]
    UnknownDatatype {
        /// the field's name
        field: String,
        /// its PointField datatype
        datatype: u8,
    },
    /// a field that is read and does not fit in one point (offset + size over point_step)
    #[error(
        "field {field} (offset {offset}, {size} bytes) does not fit in point_step {point_step}"
    )]
    OutsidePoint {
        /// the field's name
        field: String,
        /// its byte offset in the point
        offset: u32,
        /// its size in bytes
        size: usize,
        /// the bytes of one point
        point_step: u32,
    },
    /// two of the x, y and z fields share bytes
    #[error("fields {a} (offset {a_offset}) and {b} (offset {b_offset}) overlap")]
    Overlap {
        /// the first coordinate: `x` or `y`
        a: &'static str,
        /// its byte offset in the point
        a_offset: usize,
        /// the second coordinate: `y` or `z`
        b: &'static str,
        /// its byte offset in the point
        b_offset: usize,
    },
    /// width × point_step, the bytes of a row's points, overflows `usize`
    #[error("width {width} × point_step {point_step} overflows")]
    RowOverflow {
        /// the points per row
        width: u32,
        /// the bytes of one point
        point_step: u32,
    },
    /// a row_step shorter than a row's points (width × point_step)
    #[error("row_step {row_step} is less than width {width} × point_step {point_step}")]
    RowStepTooSmall {
        /// the bytes from one row to the next
        row_step: u32,
        /// the points per row
        width: u32,
        /// the bytes of one point
        point_step: u32,
    },
    /// the bytes the rows span, (height − 1) × row_step + a row's points, overflow `usize`
    #[error("size of {height} rows with row_step {row_step} overflows")]
    SizeOverflow {
        /// the rows
        height: u32,
        /// the bytes from one row to the next
        row_step: u32,
    },
    /// data shorter than the rows it declares span
    #[error(
        "data holds {len} bytes but {height}×{width} points with row_step {row_step} need {need}"
    )]
    DataTooShort {
        /// the bytes of data
        len: usize,
        /// the rows
        height: u32,
        /// the points per row
        width: u32,
        /// the bytes from one row to the next
        row_step: u32,
        /// the bytes the rows span: (height − 1) × row_step + width × point_step
        need: usize,
    },
    /// a cloud whose decoded scan would take more bytes than the record budget
    #[error("{points} points would decode to {bytes} bytes, over the record budget of {budget}")]
    OverBudget {
        /// the points: height × width, non-finite ones included
        points: usize,
        /// the bytes of the scan: 16 per point, plus 2 with a ring and 4 with a time
        bytes: u64,
        /// the record budget, in bytes
        budget: u64,
    },
}

// ---- record fields of MCAP (input::formats::mcap::record_fields)
/// A field that does not fit its record.
#[derive(Debug, thiserror::Error)]
#[error("{what} of {len} bytes at byte {at} of the record, which holds {size}")]
pub struct FieldError {
    /// the field, in words (`the topic`, `the schema data`, ...)
    pub what: &'static str,
    /// the bytes it needs: its declared length, or the width of its length or fixed part
    pub len: u64,
    /// where it starts, in bytes from the start of the record's body
    pub at: usize,
    /// the bytes of the record's body (for an entry of a map, up to the map's end)
    pub size: usize,
}

/// Why a message cannot be decoded into a scan: its bytes (by its encoding), or its field layout.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MessageError {
    /// the bytes of a PointCloud2 message (CDR or ROS 1)
    #[error(transparent)]
    PointCloud2(#[from] PointCloud2Error),
    /// the bytes of a `foxglove.PointCloud` message
    #[error(transparent)]
    Foxglove(#[from] FoxgloveError),
    /// the field layout of the decoded cloud
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// a point with finite coordinates and a non-finite intensity (`point`: its index in the
    /// message, counting the points skipped for non-finite coordinates; `field`: the field read as
    /// the intensity)
    #[error("point {point} has a non-finite intensity (field `{field}`)")]
    NonFiniteIntensity {
        /// the point's index in the message, row by row, skipped points counted
        point: usize,
        /// the name of the field read as the intensity
        field: String,
    },
}

/// What is wrong with a recording: its layout (found before anything is decompressed), or what
/// the MCAP parser met. Offsets are byte offsets in the file.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    /// a top-level record whose 9-byte header (opcode, length) the file's end cuts off
    #[error("record at offset {offset} is cut off ({left} bytes left, a record header needs 9)")]
    RecordCutOff {
        /// where the record starts
        offset: usize,
        /// the bytes of the file from there on
        left: usize,
    },
    /// a file too short for the 8-byte magic that starts every recording (empty, or its start
    /// only)
    #[error("the file has {len} bytes, fewer than the 8 of the MCAP magic every recording starts with (it is empty or was cut off)")]
    NoMagic {
        /// the file's length
        len: usize,
    },
    /// a file that ends inside its closing magic
    #[error("the closing magic at offset {offset} is cut off ({left} of its 8 bytes)")]
    MagicCutOff {
        /// where the closing magic starts
        offset: usize,
        /// the bytes of it there are
        left: usize,
    },
    /// a file that ends after a complete record (or its leading magic), without the closing
    /// magic that ends every recording: it was cut off there
    #[error("the file ends at offset {offset}, where a record or the closing magic should follow (it was cut off)")]
    NoClosingMagic {
        /// the file's length
        offset: usize,
    },
    /// a top-level record claiming more bytes than the file has after its header
    #[error("record at offset {offset} (opcode {opcode:#04x}) claims {len} bytes, but the file has {available} after it")]
    RecordPastEnd {
        /// where the record starts
        offset: usize,
        /// the record's opcode
        opcode: u8,
        /// the bytes its header claims for its body
        len: u64,
        /// the bytes of the file after its header
        available: u64,
    },
    /// a top-level record longer than the record budget
    #[error("record at offset {offset} (opcode {opcode:#04x}) claims {len} bytes, over the record budget of {budget}")]
    RecordOverBudget {
        /// where the record starts
        offset: usize,
        /// the record's opcode
        opcode: u8,
        /// the bytes its header claims for its body
        len: u64,
        /// the record budget, in bytes
        budget: u64,
    },
    /// a Chunk record shorter than a chunk's 32-byte fixed header
    #[error("chunk at offset {offset} is {len} bytes, shorter than a chunk header")]
    ChunkHeaderCutOff {
        /// where the Chunk record starts
        offset: u64,
        /// the bytes of its body
        len: usize,
    },
    /// a chunk whose compression string runs past the end of its record
    #[error("chunk at offset {offset} names a compression of {len} bytes, past its end")]
    CompressionPastEnd {
        /// where the Chunk record starts
        offset: u64,
        /// the string's declared length in bytes
        len: usize,
    },
    /// a chunk whose record ends before the 8-byte length of its records
    #[error("chunk at offset {offset} ends before its records' length")]
    NoRecordsLength {
        /// where the Chunk record starts
        offset: u64,
    },
    /// a chunk whose records claim more bytes than its record holds after their length
    #[error("chunk at offset {offset} claims {len} bytes of records, but holds {room}")]
    RecordsPastEnd {
        /// where the Chunk record starts
        offset: u64,
        /// the declared bytes of its (compressed) records
        len: u64,
        /// the bytes its record holds after that length
        room: u64,
    },
    /// a chunk declaring more uncompressed bytes than the record budget
    #[error("chunk at offset {offset} declares {uncompressed} uncompressed bytes, over the record budget of {budget}")]
    ChunkOverBudget {
        /// where the Chunk record starts
        offset: u64,
        /// its declared uncompressed size in bytes
        uncompressed: u64,
        /// the record budget, in bytes
        budget: u64,
    },
    /// a compressed chunk declaring more than [`MAX_CHUNK_RATIO`] × its compressed bytes +
    /// [`CHUNK_RATIO_SLACK`] uncompressed (or any, from 0 compressed bytes)
    #[error("chunk at offset {offset} declares {uncompressed} uncompressed bytes from {compressed} compressed bytes (at most {MAX_CHUNK_RATIO}× + {CHUNK_RATIO_SLACK} is accepted)")]
    ChunkRatio {
        /// where the Chunk record starts
        offset: u64,
        /// its declared uncompressed size in bytes
        uncompressed: u64,
        /// the bytes of its compressed records
        compressed: u64,
    },
    /// a record inside a chunk longer than the record budget
    #[error("a record (opcode {opcode:#04x}) in the chunk at offset {chunk} claims {len} bytes, over the record budget of {budget}")]
    ChunkRecordOverBudget {
        /// where the Chunk record starts
        chunk: u64,
        /// the inner record's opcode
        opcode: u8,
        /// the bytes its header claims for its body
        len: u64,
        /// the record budget, in bytes
        budget: u64,
    },
    /// a record inside a chunk claiming more bytes than the chunk's unpacked records hold
    #[error("a record (opcode {opcode:#04x}) in the chunk at offset {chunk} claims {len} bytes, more than the chunk holds")]
    ChunkRecordTooLarge {
        /// where the Chunk record starts
        chunk: u64,
        /// the inner record's opcode
        opcode: u8,
        /// the bytes its header claims for its body
        len: u64,
    },
    /// a length-prefixed field longer than its record (checked before the parser allocates it)
    #[error("record at offset {offset} (opcode {opcode:#04x}): {error}")]
    Field {
        /// where the record starts
        offset: usize,
        /// the record's opcode
        opcode: u8,
        /// the field and how it overruns
        error: FieldError,
    },
    /// the same inside a chunk (`at`: the record's position in the chunk's decompressed records)
    #[error("chunk at offset {chunk}, record at byte {at} of its records (opcode {opcode:#04x}): {error}")]
    ChunkField {
        /// where the Chunk record starts
        chunk: u64,
        /// where the inner record starts, in the chunk's unpacked records
        at: usize,
        /// the inner record's opcode
        opcode: u8,
        /// the field and how it overruns
        error: FieldError,
    },
    /// a chunk whose records cannot be unpacked, or unpack to another size than it declares
    #[error("chunk at offset {chunk}: {message}")]
    Decompress {
        /// where the Chunk record starts
        chunk: u64,
        /// what went wrong (unknown compression, a zstd or lz4 error, no memory, the size)
        message: String,
    },
    /// a chunk whose records are not those its `uncompressed_crc` was taken of
    #[error("chunk at offset {chunk}: its records' CRC-32 is {computed:#010x}, the chunk records {stored:#010x} (the file is damaged)")]
    ChunkCrc {
        /// where the Chunk record starts
        chunk: u64,
        /// the CRC the chunk records
        stored: u32,
        /// the CRC of the records unpacked
        computed: u32,
    },
    /// the parser's error while it read the chunk at `chunk`
    #[error("chunk at offset {chunk}: {error}")]
    InChunk {
        /// where the Chunk record starts
        chunk: u64,
        /// the parser's error
        error: ::mcap::McapError,
    },
    /// the parser's error outside any chunk
    #[error("{0}")]
    Parse(::mcap::McapError),
    /// the writer's error
    #[error("{0}")]
    Write(::mcap::McapError),
    /// damage after the data section's Data End record: every message was read, and only the
    /// summary (the index and statistics the reader does without) or the closing magic is lost
    #[error(
        "{0}, past the end of its data section: every message is read (what follows it, the summary and the closing magic, lasermix does without)"
    )]
    AfterDataEnd(Box<McapError>),
    /// a message read from where it was listed is not there any more
    #[error("{}", match chunk {
        Some(c) => format!("the message listed at byte {record} of the records of the chunk at offset {c} is not there (the file changed since it was listed)"),
        None => format!("the message listed at offset {record} is not there (the file changed since it was listed)"),
    })]
    NotListed {
        /// where the Chunk record listed as holding it starts; None: a top-level record
        chunk: Option<u64>,
        /// where its record was listed: in the chunk's unpacked records, or in the file
        record: u64,
    },
}

impl McapError {
    /// Where a recording is cut off: the offset of the first top-level record that does not fit
    /// the file. The complete records before it can still be read.
    pub fn damage_offset(&self) -> Option<usize> {
        match self {
            McapError::RecordCutOff { offset, .. }
            | McapError::RecordPastEnd { offset, .. }
            | McapError::NoClosingMagic { offset }
            | McapError::MagicCutOff { offset, .. } => Some(*offset),
            McapError::AfterDataEnd(e) => e.damage_offset(),
            _ => None,
        }
    }
    /// Whether the recording is refused for a record over the reader's budget rather than for
    /// bytes that cannot be a recording: the file may be sound.
    pub fn over_budget(&self) -> bool {
        matches!(
            self,
            McapError::RecordOverBudget { .. }
                | McapError::ChunkOverBudget { .. }
                | McapError::ChunkRecordOverBudget { .. }
        )
    }
}
