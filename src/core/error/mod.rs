//! The library's one error type: every failure names the file it concerns and what is wrong with it,
//! so that the binary can report it as is and count it per scan.

pub mod decode;

use crate::core::kind::Kind;
use std::path::{Path, PathBuf};

/// A failure of lasermix's library code. Every variant that concerns a file carries its path.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The cause is printed, not exposed as `source`: an error chain prints it once.
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{}: size {size} bytes is not a multiple of the {record}-byte point record (truncated or not a point file)", path.display())]
    BadSize {
        path: PathBuf,
        size: u64,
        record: usize,
    },
    #[error("{}: holds {labels} labels but its scan has {points} points", path.display())]
    CountMismatch {
        path: PathBuf,
        points: usize,
        labels: usize,
    },
    #[error("{}: point {index} has a non-finite {field} (pass --drop-invalid to drop such points)", path.display())]
    NonFinite {
        path: PathBuf,
        /// the point's index in the file
        index: usize,
        /// `coordinate` or `intensity`
        field: &'static str,
    },
    #[error("{}: unknown raw label id {id} (not in the {map} label map)", path.display())]
    UnknownLabel { path: PathBuf, id: u32, map: String },
    #[error("{}: corrupt MCAP: {cause}", path.display())]
    Mcap {
        path: PathBuf,
        cause: decode::McapError,
    },
    #[error("{}: bad PointCloud2 message {index} on {topic}: {cause}", path.display())]
    PointCloud {
        path: PathBuf,
        topic: String,
        index: usize,
        cause: decode::MessageError,
    },
    #[error("{}: {message}", path.display())]
    Json { path: PathBuf, message: String },
    #[error("{}: not a dataset lasermix reads: {why}", path.display())]
    NotADataset { path: PathBuf, why: String },
    #[error("{}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
    /// A labeled ratio that is not a percentage in (0, 100] with at most 6 decimals.
    #[error("ratio {value:?} is not a percentage in (0, 100] with at most 6 decimals (e.g. 33.333333 for a third; the labeled count is floor(N·p/100))")]
    BadRatio { value: String },
    /// Two inputs that must agree do not, e.g. the sizes of two range images mixed together.
    #[error("{what} differ: {left} and {right}")]
    Mismatch {
        what: &'static str,
        left: String,
        right: String,
    },
    /// ONNX Runtime could not be found or loaded, or refused a model.
    #[error("{message}")]
    Runtime { message: String },
    /// Something lasermix does for some kinds of dataset only.
    #[error("{what} exist for {supported} only, not for {}", dataset.name())]
    Unsupported {
        what: &'static str,
        dataset: Kind,
        supported: &'static str,
    },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn io(path: impl AsRef<Path>, cause: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            cause,
        }
    }
    pub fn invalid(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Invalid {
            path: path.as_ref().to_path_buf(),
            message: message.into(),
        }
    }
}
