//! MCAP recordings: PointCloud2 messages (`cdr` or `ros1` encoded) and `foxglove.PointCloud`
//! (protobuf) on chosen topics, one scan per message, in compressed (zstd, lz4) or plain chunks.
//! Corruption is an error naming the file.

use super::pointcloud2::{Encoding, PointCloud2};
use crate::error::{Error, Result};
use crate::scan::Scan;
use std::path::{Path, PathBuf};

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

/// Visits every PointCloud2 message on `topics` (all PointCloud2 topics when empty), in file order.
fn for_each_cloud(
    path: &Path,
    topics: &[String],
    mut visit: impl FnMut(CloudMessage, Encoding, &[u8]) -> Result<bool>,
) -> Result<()> {
    let bytes = super::map_file(path)?;
    let run = || -> Result<()> {
        let stream = ::mcap::MessageStream::new(&bytes).map_err(|e| corrupt(path, e))?;
        let mut counts: std::collections::HashMap<String, usize> = Default::default();
        for msg in stream {
            let msg = msg.map_err(|e| corrupt(path, e))?;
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

/// Lists the PointCloud2 messages of a recording.
pub fn list(path: &Path, topics: &[String]) -> Result<Vec<CloudMessage>> {
    let mut out = Vec::new();
    for_each_cloud(path, topics, |m, _, _| {
        out.push(m);
        Ok(true)
    })?;
    Ok(out)
}

fn decode(path: &Path, meta: &CloudMessage, enc: Encoding, data: &[u8]) -> Result<(Scan, usize)> {
    PointCloud2::decode(data, enc)
        .and_then(|m| m.to_scan())
        .map_err(|message| Error::PointCloud {
            path: PathBuf::from(path),
            topic: meta.topic.clone(),
            index: meta.index,
            message,
        })
}

/// Reads message `index` of `topic` as a scan; the second value counts skipped non-finite points.
pub fn read_scan(path: &Path, topic: &str, index: usize) -> Result<(Scan, usize)> {
    let mut found = None;
    for_each_cloud(path, &[topic.to_string()], |m, enc, data| {
        if m.index == index {
            found = Some(decode(path, &m, enc, data)?);
            return Ok(false);
        }
        Ok(true)
    })?;
    found.ok_or_else(|| Error::invalid(path, format!("no message {index} on topic {topic}")))
}

/// Reads every PointCloud2 message on `topics` as scans, in file order.
pub fn read_all(path: &Path, topics: &[String]) -> Result<Vec<(CloudMessage, Scan, usize)>> {
    let mut out = Vec::new();
    for_each_cloud(path, topics, |m, enc, data| {
        let (scan, skipped) = decode(path, &m, enc, data)?;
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
