//! The library's error type: every failure names the file it concerns and what is wrong with it,
//! so that the binary can report it as is and count it per scan, and says what can be done about
//! it ([`Advice`]) in the library's terms, which the binary words as its flags.

pub mod decode;

use crate::core::kind::Kind;
use std::path::{Path, PathBuf};

/// A failure of lasermix's library code. Every variant that concerns a file carries its path;
/// what a user can do about it, where something can be done, is [`Error::advice`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written. The cause is printed, not exposed as `source`: an
    /// error chain prints it once.
    #[error("{}: {cause}", path.display())]
    Io {
        /// the file or folder
        path: PathBuf,
        /// what the operating system said
        cause: std::io::Error,
    },
    /// A point file whose size is not a whole number of point records.
    #[error("{}: size {size} bytes is not a multiple of the {record}-byte point record (truncated or not a point file)", path.display())]
    BadSize {
        /// the point file
        path: PathBuf,
        /// its size in bytes
        size: u64,
        /// the bytes of one point record
        record: usize,
    },
    /// A label file with another count of labels than its scan has points.
    #[error("{}: holds {labels} labels but its scan has {points} points", path.display())]
    CountMismatch {
        /// the label file
        path: PathBuf,
        /// the points of the scan
        points: usize,
        /// the labels in the file
        labels: usize,
    },
    /// A point with a NaN or infinite coordinate or intensity.
    #[error("{}: point {index} has a non-finite {field}", path.display())]
    NonFinite {
        /// the point file
        path: PathBuf,
        /// the point's index in the file
        index: usize,
        /// `coordinate` or `intensity`
        field: &'static str,
    },
    /// A raw label id that the dataset's label map does not have.
    #[error("{}: unknown raw label id {id} (not in the {map} label map)", path.display())]
    UnknownLabel {
        /// the label file
        path: PathBuf,
        /// the raw id
        id: u32,
        /// the label map's name
        map: String,
    },
    /// An MCAP recording whose bytes are not a valid recording.
    #[error("{}: {}{cause}", path.display(), if cause.over_budget() { "MCAP: " } else { "corrupt MCAP: " })]
    Mcap {
        /// the recording
        path: PathBuf,
        /// what is wrong with it
        cause: decode::McapError,
    },
    /// A point-cloud message of a recording that cannot be decoded.
    #[error("{}: bad PointCloud2 message {index} on {topic}: {cause}", path.display())]
    PointCloud {
        /// the recording
        path: PathBuf,
        /// the message's topic
        topic: String,
        /// the message's index on its topic
        index: usize,
        /// what is wrong with it
        cause: decode::MessageError,
    },
    /// A JSON file (a nuScenes table, a manifest, a record) that does not parse or fit its schema.
    #[error("{}: {message}", path.display())]
    Json {
        /// the file
        path: PathBuf,
        /// the parser's message
        message: String,
    },
    /// A root that holds no dataset lasermix reads.
    #[error("{}: not a dataset lasermix reads: {why}", path.display())]
    NotADataset {
        /// the root
        path: PathBuf,
        /// what was looked for and not found
        why: String,
    },
    /// A file or folder that is not what it must be.
    #[error("{}: {message}", path.display())]
    Invalid {
        /// the file or folder
        path: PathBuf,
        /// what is wrong with it
        message: String,
        /// what the user can do about it
        advice: Option<Advice>,
    },
    /// A labeled ratio that is not a percentage in (0, 100] with at most 6 decimals.
    #[error("ratio {value:?} is not a percentage in (0, 100] with at most 6 decimals (e.g. 33.333333 for a third; the labeled count is floor(N·p/100))")]
    BadRatio {
        /// the ratio as given
        value: String,
    },
    /// Two inputs that must agree do not, e.g. the sizes of two range images mixed together.
    #[error("{what} differ: {left} and {right}")]
    Mismatch {
        /// what differs
        what: &'static str,
        /// the first input's
        left: String,
        /// the second input's
        right: String,
    },
    /// ONNX Runtime could not be found or loaded, or refused a model.
    #[error("{message}")]
    Runtime {
        /// what went wrong
        message: String,
    },
    /// Something lasermix does for some kinds of dataset only.
    #[error("{what} exist for {supported} only, not for {}", dataset.name())]
    Unsupported {
        /// what was asked for
        what: &'static str,
        /// the dataset it was asked of
        dataset: Kind,
        /// the kinds that have it
        supported: &'static str,
    },
}

/// What a user can do about an error, in the terms of the library's options. The library's
/// messages name no command-line flag; the `lasermix` binary words each piece of advice as its
/// flags.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[non_exhaustive]
pub enum Advice {
    /// Drop the points with a non-finite coordinate or intensity (`LoadOptions::drop_invalid`).
    DropInvalid,
    /// Follow the symbolic links that lead outside the root, where the user trusts them.
    FollowSymlinks,
    /// A larger budget for one MCAP record (`max_record_bytes`).
    RecordBudget,
    /// Replace the previous outputs, or write into another folder.
    OverwriteOrElsewhere,
    /// Replace this shard's previous outputs (only them), or write into another folder.
    OverwriteShardOrElsewhere,
    /// Write into another folder.
    Elsewhere,
    /// Write into a folder outside every input.
    OutsideInputs,
    /// Move the file away, or write into another folder.
    MoveAwayOrElsewhere,
    /// Give every shard of a run the same shard count, or write into another folder.
    SameShardCountOrElsewhere,
    /// Give the shards of one run the same inputs and options, or write into another folder.
    SameOptionsOrElsewhere,
    /// Run the shards as shards, or write into another folder.
    RunAsShardsOrElsewhere,
    /// Write into another folder, or remove the other run's shard files.
    ElsewhereOrRemoveShards,
    /// Rerun the unfinished shard, replacing its outputs.
    RerunShard,
    /// Run the stopped writer again over its outputs, which starts it over.
    RerunOver,
    /// Wait for the other writer to end, or give each writer its own shard.
    WaitOrShard,
    /// Wait for the other writer to end, or write into another folder (a command without shards).
    WaitOrElsewhere,
    /// Name the shard of this process explicitly.
    GiveShard,
    /// Name the sensor the recordings were made with.
    GiveSensor,
    /// Convert or mix the recordings apart, or name their sensor.
    SeparateOrGiveSensor,
    /// A range image of at least `rows` rows (one row per beam), or the sensor's preset.
    RingRows {
        /// the rows needed
        rows: u32,
    },
    /// A range image of the model's size.
    ModelRange {
        /// the model's image height
        height: usize,
        /// the model's image width
        width: usize,
    },
    /// A larger budget for the tensors of one model run.
    BatchBudget,
    /// A larger budget for ONNX Runtime's memory.
    RunBudget,
    /// A longer timeout for one model run.
    RunTimeout,
    /// The batch size the model's batch axis is fixed at.
    ModelBatch,
    /// Name the subset to check against.
    GiveSubset,
}

/// An error kept as text where a failure is recorded (a cache manifest, a stats or eval record,
/// the recordings a listing left out), with what can be done about it. It is stored as its
/// message alone; one read back from a file has no advice.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Reported {
    /// the error's message
    pub message: String,
    /// what the user can do about it
    pub advice: Option<Advice>,
}

impl From<&Error> for Reported {
    fn from(e: &Error) -> Self {
        Reported {
            message: e.to_string(),
            advice: e.advice(),
        }
    }
}

impl From<String> for Reported {
    fn from(message: String) -> Self {
        Reported {
            message,
            advice: None,
        }
    }
}

impl std::fmt::Display for Reported {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl serde::Serialize for Reported {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(&self.message)
    }
}

impl<'de> serde::Deserialize<'de> for Reported {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        String::deserialize(d).map(Reported::from)
    }
}

/// A result whose error is the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A file or folder that could not be read or written ([`Error::Io`]).
    pub fn io(path: impl AsRef<Path>, cause: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            cause,
        }
    }
    /// A file or folder that is not what it must be.
    pub fn invalid(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Invalid {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
            advice: None,
        }
    }
    /// The same, with what the user can do about it.
    pub fn advised(path: impl AsRef<Path>, message: impl Into<String>, advice: Advice) -> Self {
        Error::Invalid {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
            advice: Some(advice),
        }
    }
    /// Whether this is a recording damaged only past the end of its data section, which loses
    /// no message ([`decode::McapError::AfterDataEnd`]).
    pub fn loses_no_message(&self) -> bool {
        matches!(
            self,
            Error::Mcap {
                cause: decode::McapError::AfterDataEnd(_),
                ..
            }
        )
    }
    /// What the user can do about this error, where something can be done.
    pub fn advice(&self) -> Option<Advice> {
        use decode::{LayoutError, McapError, MessageError};
        match self {
            Error::NonFinite { .. } => Some(Advice::DropInvalid),
            Error::Invalid { advice, .. } => *advice,
            Error::Mcap {
                cause:
                    McapError::RecordOverBudget { .. }
                    | McapError::ChunkOverBudget { .. }
                    | McapError::ChunkRecordOverBudget { .. },
                ..
            } => Some(Advice::RecordBudget),
            Error::PointCloud {
                cause: MessageError::NonFiniteIntensity { .. },
                ..
            } => Some(Advice::DropInvalid),
            Error::PointCloud {
                cause: MessageError::Layout(LayoutError::OverBudget { .. }),
                ..
            } => Some(Advice::RecordBudget),
            _ => None,
        }
    }
}
