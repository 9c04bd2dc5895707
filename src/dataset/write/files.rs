//! File names of the output layout, and the write-to-temporary-then-rename rule.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Every per-shape table, in the order a shard set writes them.
pub const TABLES: [&str; 3] = ["surface", "samples", "views"];

/// Names of every output file of a dataset directory.
#[derive(Clone, Debug)]
pub struct Layout {
    /// The dataset directory.
    pub root: PathBuf,
}

impl Layout {
    /// A layout rooted at `root`.
    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    /// File name (no folder) of shard `seq` of `rank`.
    pub fn shard_name(rank: u32, seq: u32) -> String {
        format!("part-{rank:05}-{seq:03}.parquet")
    }

    /// `points/part-RRRRR-SSS.parquet`.
    pub fn points(&self, rank: u32, seq: u32) -> PathBuf {
        self.root.join("points").join(Self::shard_name(rank, seq))
    }

    /// `shapes/part-RRRRR-SSS.parquet`.
    pub fn shapes(&self, rank: u32, seq: u32) -> PathBuf {
        self.root.join("shapes").join(Self::shard_name(rank, seq))
    }

    /// `TABLE/part-RRRRR-SSS.parquet`: the shard of a per-shape table (`surface`,
    /// `samples`) that goes with points shard `seq`.
    pub fn table(&self, table: &str, rank: u32, seq: u32) -> PathBuf {
        self.root.join(table).join(Self::shard_name(rank, seq))
    }

    /// The folders of a shard set's data files, which its shapes file commits: `points`
    /// and every per-shape table ([`TABLES`]).
    pub fn data_dirs() -> Vec<&'static str> {
        std::iter::once("points").chain(TABLES).collect()
    }

    /// `failures/RRRRR.jsonl`.
    pub fn failures(&self, rank: u32) -> PathBuf {
        self.root.join("failures").join(format!("{rank:05}.jsonl"))
    }

    /// `stats/RRRRR.json`.
    pub fn stats(&self, rank: u32) -> PathBuf {
        self.root.join("stats").join(format!("{rank:05}.json"))
    }

    /// `completions/RRRRR`.
    pub fn completion(&self, rank: u32) -> PathBuf {
        self.root.join("completions").join(format!("{rank:05}"))
    }

    /// `manifest.json`.
    pub fn manifest(&self) -> PathBuf {
        self.root.join("manifest.json")
    }

    /// Creates the sub-folders.
    pub fn create_dirs(&self) -> io::Result<()> {
        for d in ["points", "shapes", "failures", "stats", "completions"] {
            fs::create_dir_all(self.root.join(d))?;
        }
        Ok(())
    }
}

/// The temporary name a file is written under before it is renamed to `path`.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp"))
}

/// True for names made by [`temp_path`].
pub fn is_temp_name(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// Writes `bytes` to `path` atomically: temporary file, fsync, rename.
/// On failure (a full disk) the temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = temp_path(path);
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}
