//! The shards a checker has open: each file opened, and its footer parsed, once however many
//! of the checker's parts read it (the manifest's row counts, the shard pair, the per-shape
//! tables), then dropped with the shard set it belongs to.

use crate::dataset::read::{ShapeRow, Shard};
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// A file's value once read, or why it could not be read (the message names the file).
type Known<T> = Result<Rc<T>, String>;

/// The open shards of one shard set (a points shard and the files named after it), by path
/// relative to the dataset root. A file that cannot be opened is remembered with its error,
/// so it is tried once too.
pub(crate) struct Opened {
    root: PathBuf,
    shards: RefCell<HashMap<String, Known<Shard>>>,
    /// The rows of the shapes files read so far.
    shapes: RefCell<HashMap<String, Known<Vec<ShapeRow>>>>,
}

impl Opened {
    /// No shard open yet, for the dataset at `root`.
    pub(crate) fn new(root: &Path) -> Self {
        Opened {
            root: root.to_path_buf(),
            shards: RefCell::new(HashMap::new()),
            shapes: RefCell::new(HashMap::new()),
        }
    }

    /// The dataset root.
    pub(crate) fn root(&self) -> &Path {
        &self.root
    }

    /// The shard at `rel` (relative to the root), opened on first use; the error names the
    /// file.
    pub(crate) fn get(&self, rel: &str) -> Result<Rc<Shard>, String> {
        if let Some(known) = self.shards.borrow().get(rel) {
            return known.clone();
        }
        let opened = Shard::open(&self.root.join(rel))
            .map(Rc::new)
            .map_err(|e| e.to_string());
        self.shards
            .borrow_mut()
            .insert(rel.to_string(), opened.clone());
        opened
    }

    /// The rows of the shapes file at `rel`, read on first use.
    pub(crate) fn shapes(&self, rel: &str) -> Result<Rc<Vec<ShapeRow>>, String> {
        if let Some(known) = self.shapes.borrow().get(rel) {
            return known.clone();
        }
        let rows = self
            .get(rel)
            .and_then(|s| s.shapes().map(Rc::new).map_err(|e| e.to_string()));
        self.shapes
            .borrow_mut()
            .insert(rel.to_string(), rows.clone());
        rows
    }
}
