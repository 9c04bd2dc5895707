//! Finds a written dataset's shapes and reads one shape back: its row, parameters and points.

use crate::dataset::params::Params;
use crate::dataset::read::{self, ReadError, ShapePoints, ShapeRow, Shard};
use crate::dataset::schema::keys;
use crate::dataset::write::files::is_temp_name;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Errors of opening a dataset or a shape in it.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The folder has no `shapes/` table.
    #[error("{0}: not a gen-dataset output (no shapes/ folder)")]
    NotADataset(PathBuf),
    /// A shard is unreadable.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// No shape with that id.
    #[error("{root}: no shape {id} (the dataset has {count} shapes)")]
    NoShape {
        /// Dataset folder.
        root: PathBuf,
        /// The id asked for.
        id: String,
        /// Shapes present.
        count: usize,
    },
    /// The points row group holds another shape.
    #[error("{path}: row group {row_group} holds shape {found}, not {expected}")]
    WrongShape {
        /// Points shard.
        path: PathBuf,
        /// Row group.
        row_group: u32,
        /// Expected id.
        expected: String,
        /// Found id.
        found: String,
    },
    /// The parameters in the shard metadata are missing or unreadable.
    #[error("{path}: metadata key {key}: {message}")]
    Params {
        /// The shard.
        path: PathBuf,
        /// The key.
        key: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// The committed shapes files of a dataset (`shapes/*.parquet`, no temporary files), sorted.
pub fn shapes_files(root: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    let dir = root.join("shapes");
    let rd = std::fs::read_dir(&dir).map_err(|_| DatasetError::NotADataset(root.into()))?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            !is_temp_name(&n) && n.ends_with(".parquet")
        })
        .map(|e| e.path())
        .collect();
    v.sort();
    Ok(v)
}

/// Every shape row of the dataset, in file order.
pub fn shapes(root: &Path) -> Result<Vec<ShapeRow>, DatasetError> {
    let mut out = Vec::new();
    for f in shapes_files(root)? {
        out.extend(read::read_shapes(&f)?);
    }
    Ok(out)
}

/// The row of shape `id`.
pub fn find_shape(root: &Path, id: &str) -> Result<ShapeRow, DatasetError> {
    let all = shapes(root)?;
    let count = all.len();
    all.into_iter()
        .find(|r| r.shape_id == id)
        .ok_or_else(|| DatasetError::NoShape {
            root: root.into(),
            id: id.into(),
            count,
        })
}

/// The points shard last read through this module, kept open: a walk over a shard's shapes
/// (`eval`, `mesh`, `preview` of many shapes) parses its footer once, not once per shape. It is
/// reopened when another file is asked for, or when this one's size or modification time
/// changed (a rerun rewrote it).
static LAST: Mutex<Option<(PathBuf, FileStamp, Arc<Shard>)>> = Mutex::new(None);

/// What tells a rewritten file from the one opened: its size and modification time.
type FileStamp = (u64, Option<std::time::SystemTime>);

/// The open points shard at `path`, from [`LAST`] when it is the same file.
fn shard(path: &Path) -> Result<Arc<Shard>, DatasetError> {
    let stamp = std::fs::metadata(path)
        .map(|m| (m.len(), m.modified().ok()))
        .map_err(|source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let mut last = LAST.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((p, s, shard)) = last.as_ref()
        && p == path
        && *s == stamp
    {
        return Ok(shard.clone());
    }
    let shard = Arc::new(Shard::open(path)?);
    *last = Some((path.to_path_buf(), stamp, shard.clone()));
    Ok(shard)
}

/// The rows of shapes `ids`, in the order asked, from one read of the shapes tables.
pub fn find_shapes(root: &Path, ids: &[String]) -> Result<Vec<ShapeRow>, DatasetError> {
    let all = shapes(root)?;
    let by_id: std::collections::HashMap<&str, &ShapeRow> =
        all.iter().map(|r| (r.shape_id.as_str(), r)).collect();
    ids.iter()
        .map(|id| {
            by_id
                .get(id.as_str())
                .map(|r| (*r).clone())
                .ok_or_else(|| DatasetError::NoShape {
                    root: root.into(),
                    id: id.clone(),
                    count: all.len(),
                })
        })
        .collect()
}

/// The row-affecting parameters a points shard was written with.
pub fn params(points: &Path) -> Result<Params, DatasetError> {
    let meta = shard(points)?.meta();
    let text = meta
        .kv
        .get(keys::PARAMS)
        .ok_or_else(|| DatasetError::Params {
            path: points.into(),
            key: keys::PARAMS,
            message: "missing".into(),
        })?;
    serde_json::from_str(text).map_err(|e| DatasetError::Params {
        path: points.into(),
        key: keys::PARAMS,
        message: e.to_string(),
    })
}

/// The points of `row`'s shape, checked to be that shape's.
pub fn read_shape_points(root: &Path, row: &ShapeRow) -> Result<ShapePoints, DatasetError> {
    let path = root.join(&row.points_shard);
    let pts = shard(&path)?.points(row.row_group as usize)?;
    if pts.shape_id != row.shape_id && !pts.labels.is_empty() {
        return Err(DatasetError::WrongShape {
            path,
            row_group: row.row_group,
            expected: row.shape_id.clone(),
            found: pts.shape_id,
        });
    }
    Ok(pts)
}
