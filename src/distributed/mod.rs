//! Distributed runs: the [`plan`] every rank agrees on, [`rank`] detection and shares,
//! [`status`] of a dataset's ranks, and [`finalize`].
//!
//! May use every lower part, [`run`](crate::run) included.

pub mod finalize;
pub mod plan;
pub mod rank;
pub mod status;

use crate::dataset::manifest::ManifestError;
use plan::PlanError;

/// Errors of the distributed verbs: the dataset's record or the plan.
#[derive(Debug, thiserror::Error)]
pub enum DistributedError {
    /// The dataset's files (shards, completions, manifest) are unreadable or inconsistent.
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    /// The plan cannot be read, or the dataset contradicts it.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// Ranks are running: a manifest written now would be stale at their next commit.
    #[error(
        "{path}: rank(s) {ranks} are running ({holders}); finalize once they have ended \
         (a manifest written now, even with --allow-partial, would be stale at their next commit)"
    )]
    Running {
        /// The dataset directory.
        path: std::path::PathBuf,
        /// The running ranks, e.g. `1,3`.
        ranks: String,
        /// Their lock holders, e.g. `rank 1: pid 12 on node3`.
        holders: String,
    },
}
