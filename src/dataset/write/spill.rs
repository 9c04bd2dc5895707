//! Where a points column chunk's encoded pages wait until its row group is written: in
//! memory, or (for a shape written plane by plane) an unlinked temporary file in the shard's
//! folder, so that such a shape does not hold its encoded column chunks in memory. The bytes
//! are the same either way.

use bytes::Bytes;
use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// Names the spill files of one process apart.
static SPILLS: AtomicU64 = AtomicU64::new(0);

/// The encoded pages of one column chunk so far.
pub enum PageSink {
    /// In memory.
    Memory(Vec<u8>),
    /// Appended to an unlinked temporary file.
    File(File),
}

impl PageSink {
    /// Pages kept in memory.
    pub fn memory() -> Self {
        PageSink::Memory(Vec::new())
    }

    /// Pages spilled to a new unlinked file in `dir`, named from `prefix` while it exists.
    pub fn spill(dir: &Path, prefix: &str) -> std::io::Result<Self> {
        let n = SPILLS.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!(".{prefix}-spill-{}-{n}.tmp", std::process::id()));
        let with_path = |e: std::io::Error| {
            std::io::Error::new(e.kind(), format!("spill file {}: {e}", path.display()))
        };
        let file = File::options()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(with_path)?;
        // Unlinked at once: the open file stays usable and nothing is left behind.
        std::fs::remove_file(&path).map_err(with_path)?;
        Ok(PageSink::File(file))
    }

    /// Bytes held in memory.
    pub fn memory_size(&self) -> usize {
        match self {
            PageSink::Memory(v) => v.capacity(),
            PageSink::File(_) => 0,
        }
    }

    /// The pages written, to read back (a file is rewound).
    pub fn into_reader(self) -> std::io::Result<Pages> {
        match self {
            PageSink::Memory(v) => Ok(Pages::Memory(Bytes::from(v))),
            PageSink::File(mut f) => {
                f.flush()?;
                f.seek(SeekFrom::Start(0))?;
                Ok(Pages::File(f))
            }
        }
    }
}

impl Write for PageSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            PageSink::Memory(v) => v.write(buf),
            PageSink::File(f) => f.write(buf),
        }
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        match self {
            PageSink::Memory(v) => {
                v.extend_from_slice(buf);
                Ok(())
            }
            PageSink::File(f) => f.write_all(buf),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            PageSink::Memory(_) => Ok(()),
            PageSink::File(f) => f.flush(),
        }
    }
}

/// A column chunk's pages, read back to be copied into the shard.
pub enum Pages {
    /// From memory.
    Memory(Bytes),
    /// From the spill file.
    File(File),
}
