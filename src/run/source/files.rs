//! Plain mesh files, folders (recursive) and glob patterns.

use super::{Origin, ShapeJob, SourceError};
use crate::mesh::load::Format;
use std::path::{Path, PathBuf};

/// The shape jobs for `inputs`: each a mesh file, a folder (searched recursively for
/// mesh files) or a glob pattern. Shape ids are paths relative to the folder given
/// (a glob's literal prefix; a file's own folder), with `/` separators and the file
/// extension kept. The result is sorted by id.
pub fn files(inputs: &[String]) -> Result<Vec<ShapeJob>, SourceError> {
    let mut jobs: Vec<ShapeJob> = Vec::new();
    for input in inputs {
        let path = Path::new(input);
        if path.is_file() {
            if Format::from_path(path).is_none() {
                return Err(SourceError::NotAMesh(input.clone()));
            }
            let base = path.parent().unwrap_or(Path::new(""));
            jobs.push(job_for(base, path));
        } else if path.is_dir() {
            let mut found = Vec::new();
            walk(path, &mut found)?;
            if found.is_empty() {
                return Err(SourceError::NoMeshes(input.clone()));
            }
            jobs.extend(found.iter().map(|f| job_for(path, f)));
        } else if input.contains(['*', '?', '[']) {
            let paths = glob::glob(input).map_err(|e| SourceError::BadGlob {
                input: input.clone(),
                message: e.to_string(),
            })?;
            let base = literal_prefix(input);
            let mut found: Vec<PathBuf> = paths
                .filter_map(Result::ok)
                .filter(|p| p.is_file() && Format::from_path(p).is_some())
                .collect();
            if found.is_empty() {
                return Err(SourceError::NoMeshes(input.clone()));
            }
            found.sort();
            jobs.extend(found.iter().map(|f| job_for(&base, f)));
        } else {
            return Err(SourceError::NotFound(input.clone()));
        }
    }
    jobs.sort_by(|a, b| a.id.cmp(&b.id));
    for w in jobs.windows(2) {
        if w[0].id == w[1].id {
            return Err(SourceError::DuplicateId {
                id: w[0].id.clone(),
                first: w[0].origin.describe(),
                second: w[1].origin.describe(),
            });
        }
    }
    Ok(jobs)
}

fn job_for(base: &Path, file: &Path) -> ShapeJob {
    let rel = file.strip_prefix(base).unwrap_or(file);
    let id = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy())
        .collect::<Vec<_>>()
        .join("/");
    ShapeJob {
        id,
        origin: Origin::File(file.to_path_buf()),
        dataset: "files".to_string(),
        category: None,
    }
}

/// The folder part of a glob before its first wildcard.
fn literal_prefix(pattern: &str) -> PathBuf {
    let cut = pattern.find(['*', '?', '[']).unwrap_or(pattern.len());
    let lit = &pattern[..cut];
    match lit.rfind('/') {
        Some(i) => PathBuf::from(&lit[..=i]),
        None => PathBuf::new(),
    }
}

/// Mesh files under `dir`, recursively, sorted; hidden entries skipped.
fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), SourceError> {
    let rd = std::fs::read_dir(dir).map_err(|source| SourceError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        {
            continue;
        }
        if p.is_dir() {
            walk(&p, out)?;
        } else if Format::from_path(&p).is_some() {
            out.push(p);
        }
    }
    Ok(())
}
