//! Writing MCAP recordings of point clouds (for `synth`-style test data, benchmarks and tests):
//! one channel per topic, messages in the chosen encoding, chunks compressed as chosen.

use super::{encode_message, McapError};
use crate::core::error::{Error, Result};
use crate::input::formats::fields::{Encoding, PointCloud2};
use std::path::Path;

fn corrupt(path: &Path, cause: McapError) -> Error {
    Error::Mcap {
        path: path.to_path_buf(),
        cause,
    }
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
    write_chunked(
        path,
        encoding,
        compression,
        Some(::mcap::WriteOptions::DEFAULT_CHUNK_SIZE),
        messages,
    )
}

/// [`write_compressed`] where a chunk is closed once it holds more than `chunk_size` uncompressed
/// bytes (`Some(1)`: one message per chunk, as recordings of full-size clouds are; None: one chunk).
pub fn write_chunked(
    path: &Path,
    encoding: Encoding,
    compression: Option<::mcap::Compression>,
    chunk_size: Option<u64>,
    messages: &[(String, u64, PointCloud2)],
) -> Result<()> {
    let (schema_name, schema_enc, msg_enc) = match encoding {
        Encoding::Cdr => ("sensor_msgs/msg/PointCloud2", "ros2msg", "cdr"),
        Encoding::Ros1 => ("sensor_msgs/PointCloud2", "ros1msg", "ros1"),
        Encoding::FoxgloveProtobuf => ("foxglove.PointCloud", "protobuf", "protobuf"),
    };
    let mut buf = std::io::Cursor::new(Vec::new());
    let err = |e: ::mcap::McapError| corrupt(path, McapError::Write(e));
    {
        let mut w = ::mcap::WriteOptions::new()
            .compression(compression)
            .chunk_size(chunk_size)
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
            w.write_to_known_channel(&header, &encode_message(msg, encoding))
                .map_err(err)?;
        }
        w.finish().map_err(err)?;
    }
    crate::core::atomic::write(path, &buf.into_inner())
}
