//! The run's output defaults, below [`driver`](super::driver), [`config`](super::config) and
//! [`process`](super::process), which all read them.

/// Default bound on the size of a points shard: 256 MiB.
pub const DEFAULT_SHARD_SIZE: u64 = 256 << 20;
/// Default zstd level.
pub const DEFAULT_ZSTD_LEVEL: i32 = 3;
