//! The rendered views (`views/`) a report shows of a shape: a few of its stored PNGs, copied
//! as they are into the shape's picture folder.

use crate::dataset::lookup;
use crate::dataset::read::{self, ShapeRow};
use std::path::{Path, PathBuf};

/// Views shown per shape (fewer when the shape has fewer).
pub const REPORT_VIEWS: usize = 4;

/// Errors of reading a shape's views for a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportViewsError {
    /// The dataset's parameters or the views shard could not be read.
    #[error(transparent)]
    Dataset(#[from] lookup::DatasetError),
    /// The views shard could not be read.
    #[error(transparent)]
    Read(#[from] read::ReadError),
    /// The row group holds another shape's views.
    #[error("{path}: row group {row_group} holds views of {found:?}, not {expected:?}")]
    WrongShape {
        /// The views shard.
        path: PathBuf,
        /// Its row group.
        row_group: u32,
        /// The shape asked for.
        expected: String,
        /// The shape found.
        found: String,
    },
    /// A picture could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// `count` view indices spread evenly over `n` (all of them when `n <= count`).
pub fn spread(n: usize, count: usize) -> Vec<usize> {
    if n <= count {
        return (0..n).collect();
    }
    (0..count).map(|i| i * n / count).collect()
}

/// Writes up to `count` of `row`'s views (spread over them) into `dir` as `view_N.png`
/// (N: the view index): the RGBA image, or the normal map, or the depth map, whichever the
/// dataset stores first in that order. Returns the file names, none when the dataset was
/// generated without `--views`.
pub fn write_views(
    root: &Path,
    row: &ShapeRow,
    dir: &Path,
    count: usize,
) -> Result<Vec<String>, ReportViewsError> {
    let points = root.join(&row.points_shard);
    if lookup::params(&points)?.views.is_none() {
        return Ok(Vec::new());
    }
    let name = Path::new(&row.points_shard)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let path = root.join("views").join(name);
    let rows = read::read_views(&path, row.row_group as usize)?;
    if let Some(found) = rows.shape_id.iter().find(|id| **id != row.shape_id) {
        return Err(ReportViewsError::WrongShape {
            path,
            row_group: row.row_group,
            expected: row.shape_id.clone(),
            found: found.clone(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|source| ReportViewsError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for r in spread(rows.view.len(), count) {
        let png = [&rows.image[r], &rows.normal[r], &rows.depth[r]]
            .into_iter()
            .find_map(|m| m.as_ref());
        let Some(png) = png else { continue };
        let file = format!("view_{}.png", rows.view[r]);
        let p = dir.join(&file);
        std::fs::write(&p, png).map_err(|source| ReportViewsError::Io { path: p, source })?;
        out.push(file);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::spread;

    #[test]
    fn spread_takes_evenly_spaced_views() {
        assert_eq!(spread(24, 4), vec![0, 6, 12, 18]);
        assert_eq!(spread(3, 4), vec![0, 1, 2]);
        assert_eq!(spread(5, 4), vec![0, 1, 2, 3]);
        assert!(spread(0, 4).is_empty());
    }
}
