//! What a planned shape's input files were at planning time (bytes, newest modification time), and the check that they still are.
//!
//! A plan is a contract: every rank processes the files as they were when the plan was
//! made. A file that changed since (rewritten, replaced, touched) fails its shape with an
//! error naming it, rather than being processed silently: its rows would not be the ones the
//! plan's other ranks and its costs assumed, and resuming could mix two versions. Restore
//! the file, or plan again into another output folder.

use crate::run::source::{Origin, ShapeJob};
use std::fs;
use std::path::{Path, PathBuf};
use std::time::UNIX_EPOCH;

/// A shape's files as planned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stamp {
    /// Bytes of the files (a glTF with its external buffers).
    pub bytes: u64,
    /// The newest modification time among them, in nanoseconds since 1970, when known.
    pub mtime_ns: Option<u64>,
}

/// The files a shape is read from, as far as its origin names them: a mesh file, several,
/// or a 3D-FRONT scene's JSON (its furniture models are not stamped). None for the demo set.
pub fn files_of(origin: &Origin) -> Vec<PathBuf> {
    match origin {
        Origin::File(p) => vec![p.clone()],
        Origin::Files(ps) => ps.clone(),
        Origin::Front3d(scene) => vec![scene.json.clone()],
        Origin::Embedded { .. } | Origin::Unusable { .. } | Origin::Procedural { .. } => Vec::new(),
    }
}

/// The files a mesh file's geometry is in: itself, and for a `.gltf` the external buffers
/// it names (a broken file is the loader's business: then only itself).
fn with_buffers(path: &Path) -> Vec<PathBuf> {
    let mut out = vec![path.to_path_buf()];
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf"))
        && let Ok(text) = fs::read_to_string(path)
        && let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
        && let Some(buffers) = v.get("buffers").and_then(|b| b.as_array())
    {
        let dir = path.parent().unwrap_or(Path::new(""));
        for b in buffers {
            if let Some(uri) = b.get("uri").and_then(|u| u.as_str())
                && !uri.starts_with("data:")
            {
                out.push(dir.join(uri));
            }
        }
    }
    out
}

/// The stamp of `paths`. The first file that cannot be inspected is an error (with its
/// path); a glTF's missing external buffer counts as 0 bytes (the loader names it).
pub fn stamp(paths: &[PathBuf]) -> Result<Stamp, (PathBuf, std::io::Error)> {
    let mut s = Stamp {
        bytes: 0,
        mtime_ns: None,
    };
    for p in paths {
        for (k, f) in with_buffers(p).into_iter().enumerate() {
            let m = match fs::metadata(&f) {
                Ok(m) => m,
                Err(_) if k > 0 => continue,
                Err(e) => return Err((f, e)),
            };
            s.bytes += m.len();
            let t = m
                .modified()
                .ok()
                .and_then(|t| t.duration_since(UNIX_EPOCH).ok())
                .map(|d| d.as_nanos() as u64);
            s.mtime_ns = s.mtime_ns.max(t);
        }
    }
    Ok(s)
}

fn when(ns: Option<u64>) -> String {
    match ns {
        Some(ns) => format!(
            "modified at unix time {}.{:09}",
            ns / 1_000_000_000,
            ns % 1_000_000_000
        ),
        None => "modification time unknown".into(),
    }
}

/// Ok when `job`'s files still have the `planned` size and (when recorded) modification
/// time; otherwise the error that fails the shape. A file that cannot be inspected now is
/// left to the loader, whose error names it.
pub fn check(job: &ShapeJob, planned: &Stamp) -> Result<(), String> {
    let files = files_of(&job.origin);
    if files.is_empty() {
        return Ok(());
    }
    let Ok(now) = stamp(&files) else {
        return Ok(());
    };
    let mtime_changed = planned.mtime_ns.is_some() && now.mtime_ns != planned.mtime_ns;
    if now.bytes == planned.bytes && !mtime_changed {
        return Ok(());
    }
    Err(format!(
        "{}: changed since it was planned (plan.json: {} bytes, {}; now: {} bytes, {}); \
         restore the file, or plan the changed inputs again into another --output",
        job.origin.describe(),
        planned.bytes,
        when(planned.mtime_ns),
        now.bytes,
        when(now.mtime_ns)
    ))
}
