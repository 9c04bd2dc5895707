//! The writer's errors, below every module of the writer that returns them.

use std::path::PathBuf;

/// Errors of the writer.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// A file could not be created, written or renamed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// Parquet encoding failed, or writing its bytes (an I/O error is shown as the system
    /// says it, without Parquet's `External:`; the error is in the message, not a source,
    /// so a chain of causes does not repeat it).
    #[error("{path}: {}", crate::dataset::parquet_cause(error))]
    Parquet {
        /// The file.
        path: PathBuf,
        /// What failed.
        error: parquet::errors::ParquetError,
    },
    /// Building an Arrow batch failed.
    #[error("building the Arrow batch for {shape}: {source}")]
    Arrow {
        /// The shape.
        shape: String,
        /// What failed.
        source: arrow_schema::ArrowError,
    },
    /// A bad option.
    #[error("{0}")]
    Option(String),
    /// The writer's [`Guard`](super::shard::Guard) refused to go on (the worker lost the rank's lock).
    #[error("{0}")]
    Stopped(String),
    /// A shape written plane by plane would pass its memory share: that shape fails
    /// (stage label), nothing of it is written, and the run goes on.
    #[error("{message}")]
    OverLimit {
        /// The shape.
        shape: String,
        /// What would not fit, and the limit.
        message: String,
    },
}
