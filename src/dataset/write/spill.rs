//! Spilling a shape's encoded pages to a temporary file while its row group is written, so
//! that a shape written plane by plane does not hold its whole encoded column chunks in memory.
//!
//! The Parquet writer keeps every finished page of a row group until the row group is
//! written out; a [`SpillFactory`] gives it, while [`SpillSwitch`] is on, a page store that
//! appends each page to an unlinked temporary file in the shard's folder and reads it back
//! when the chunk is copied into the shard. The pages are the same bytes either way.

use bytes::Bytes;
use parquet::arrow::arrow_writer::{
    InMemoryPageStore, PageKey, PageStore, PageStoreArgs, PageStoreFactory,
};
use parquet::errors::{ParquetError, Result};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Turns spilling on for the column writers created while it is on.
#[derive(Clone, Debug, Default)]
pub struct SpillSwitch(Arc<AtomicBool>);

impl SpillSwitch {
    /// Spill the pages of the column writers created from now on (`true`), or keep them
    /// in memory.
    pub fn set(&self, on: bool) {
        self.0.store(on, Ordering::SeqCst);
    }
}

/// Page stores for the points writer: in memory, or spilled to `dir` while the switch is on.
#[derive(Debug)]
pub struct SpillFactory {
    /// The switch.
    pub switch: SpillSwitch,
    /// Folder of the spill files (the shard's own, so on the same disk).
    pub dir: PathBuf,
    /// Names spill files apart.
    pub prefix: String,
    counter: AtomicU64,
}

impl SpillFactory {
    /// A factory spilling into `dir`, its files named from `prefix`, while `switch` is on.
    pub fn new(switch: SpillSwitch, dir: PathBuf, prefix: String) -> Self {
        Self {
            switch,
            dir,
            prefix,
            counter: AtomicU64::new(0),
        }
    }
}

impl PageStoreFactory for SpillFactory {
    fn create(&self, _args: &PageStoreArgs<'_>) -> Result<Box<dyn PageStore>> {
        if !self.switch.0.load(Ordering::SeqCst) {
            return Ok(Box::new(InMemoryPageStore::default()));
        }
        let n = self.counter.fetch_add(1, Ordering::Relaxed);
        let path = self.dir.join(format!(".{}-spill-{n}.tmp", self.prefix));
        let io = |e: std::io::Error| {
            ParquetError::General(format!("spill file {}: {e}", path.display()))
        };
        let file = File::options()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(io)?;
        // Unlinked at once: the open file stays usable and nothing is left behind.
        std::fs::remove_file(&path).map_err(io)?;
        Ok(Box::new(FilePageStore {
            file,
            end: 0,
            pages: Vec::new(),
        }))
    }
}

/// Pages appended to a file and read back by offset.
struct FilePageStore {
    file: File,
    end: u64,
    pages: Vec<(u64, usize)>,
}

impl PageStore for FilePageStore {
    fn put(&mut self, value: Bytes) -> Result<PageKey> {
        self.file.seek(SeekFrom::Start(self.end))?;
        self.file.write_all(&value)?;
        let key = PageKey::new(self.pages.len() as u64);
        self.pages.push((self.end, value.len()));
        self.end += value.len() as u64;
        Ok(key)
    }

    fn take(&mut self, key: PageKey) -> Result<Bytes> {
        let (offset, len) = self.pages[key.get() as usize];
        let mut buf = vec![0u8; len];
        self.file.seek(SeekFrom::Start(offset))?;
        self.file.read_exact(&mut buf)?;
        Ok(Bytes::from(buf))
    }
}
