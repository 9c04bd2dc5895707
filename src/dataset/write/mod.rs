//! Writes a rank's output: points and shapes shards (Parquet, zstd), failures, stats, completion.
//!
//! Layout (`docs` and `schemas/README.md` describe it for users):
//! ```text
//! OUT/points/part-RRRRR-SSS.parquet   labelled corners, one row group per shape
//! OUT/shapes/part-RRRRR-SSS.parquet   one row per shape of the points shard with the same name
//! OUT/surface/part-RRRRR-SSS.parquet  per-shape tables (with --surface-points, --samples):
//! OUT/samples/part-RRRRR-SSS.parquet  one row group per shape, as in the points shard
//! OUT/failures/RRRRR.jsonl            shapes that could not be processed
//! OUT/stats/RRRRR.json                counters and stage timings of the rank
//! OUT/completions/RRRRR               written last, when everything above is durable
//! ```
//! Every file is written under a temporary name (`.NAME.tmp`) and renamed once complete;
//! a shard set (points, the per-shape [`tables`], shapes) counts as committed once its
//! shapes file exists (it is renamed last).

pub mod chunk;
pub mod deferred;
pub mod error;
pub mod files;
pub mod hashing;
pub mod hybrid;
pub mod points;
pub mod record;
pub mod shard;
pub mod spill;
pub mod tables;

pub use error::WriteError;
pub use files::{Layout, write_atomic};
pub use record::{
    Deferred, MemoryShare, RankStats, Rows, ShapeFailure, ShapeOutput, ShapeRecord, Stage,
    StageTimes,
};
pub use shard::{Guard, RankWriter, ShardInfo, WriterOptions, remove_manifest};
pub use tables::{TableFile, TableRows, TableSpec};
