//! Writes a triangle mesh as Wavefront OBJ or binary PLY, chosen by the file extension.

use crate::mesh::Mesh;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Errors of writing a mesh file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The extension is neither `.obj` nor `.ply`.
    #[error("{0}: unknown mesh format (use a .obj or .ply file name)")]
    Format(PathBuf),
    /// Writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Writes `mesh` to `path` (`.obj` or `.ply`, binary little-endian); `comment` goes
/// into the file's header.
pub fn write_mesh(path: &Path, mesh: &Mesh, comment: &str) -> Result<(), ExportError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let io = |source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    };
    let write: fn(&mut BufWriter<File>, &Mesh, &str) -> std::io::Result<()> = match ext.as_str() {
        "obj" => write_obj,
        "ply" => write_ply,
        _ => return Err(ExportError::Format(path.to_path_buf())),
    };
    let mut w = BufWriter::new(File::create(path).map_err(io)?);
    write(&mut w, mesh, comment).map_err(io)?;
    w.flush().map_err(io)
}

fn write_obj(w: &mut BufWriter<File>, mesh: &Mesh, comment: &str) -> std::io::Result<()> {
    for line in comment.lines() {
        writeln!(w, "# {line}")?;
    }
    for p in &mesh.positions {
        writeln!(w, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for t in &mesh.triangles {
        writeln!(w, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}

fn write_ply(w: &mut BufWriter<File>, mesh: &Mesh, comment: &str) -> std::io::Result<()> {
    writeln!(w, "ply\nformat binary_little_endian 1.0")?;
    for line in comment.lines() {
        writeln!(w, "comment {line}")?;
    }
    writeln!(
        w,
        "element vertex {}\nproperty float x\nproperty float y\nproperty float z",
        mesh.positions.len()
    )?;
    writeln!(
        w,
        "element face {}\nproperty list uchar uint vertex_indices\nend_header",
        mesh.triangles.len()
    )?;
    for p in &mesh.positions {
        for c in p {
            w.write_all(&c.to_le_bytes())?;
        }
    }
    for t in &mesh.triangles {
        w.write_all(&[3u8])?;
        for v in t {
            w.write_all(&v.to_le_bytes())?;
        }
    }
    Ok(())
}
