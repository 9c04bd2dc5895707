//! Mesh loading: format detection, the shared result and error types, and dispatch to the
//! OBJ, glTF/GLB and PLY readers.
//!
//! Every loader returns one [`Mesh`] in source units (for glTF: with the node transforms of
//! the scene applied), plus the list of files it read and non-fatal warnings. Bad input is
//! reported as a [`LoadError`] naming the file; no loader panics on malformed data.

mod gltf;
mod obj;
mod obj_fast;
mod ply;
pub mod quote;

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

use crate::mesh::Mesh;

/// Input formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// Wavefront OBJ (`.obj`).
    Obj,
    /// glTF 2.0 JSON (`.gltf`), with buffers in `data:` URIs or external files.
    Gltf,
    /// Binary glTF 2.0 (`.glb`).
    Glb,
    /// Stanford PLY (`.ply`), ASCII or binary.
    Ply,
}

impl Format {
    /// The format for `path`, judged by its extension (case-insensitive), or `None` when the
    /// extension is missing or not one of `obj`, `gltf`, `glb`, `ply`.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "obj" => Some(Format::Obj),
            "gltf" => Some(Format::Gltf),
            "glb" => Some(Format::Glb),
            "ply" => Some(Format::Ply),
            _ => None,
        }
    }
}

/// What a loader returns.
#[derive(Clone, Debug, Default)]
pub struct Loaded {
    /// The triangles, positions in source units (glTF: world space of the scene).
    pub mesh: Mesh,
    /// Every file read, main file first (e.g. the `.gltf` then its `.bin` files). Material
    /// libraries (`.mtl`) are not listed; they do not contribute geometry. Empty for
    /// [`load_bytes`] except for the name passed in.
    pub files: Vec<PathBuf>,
    /// Non-fatal problems, e.g. `model.mtl: cannot read (No such file...), materials ignored`.
    pub warnings: Vec<String>,
}

/// Why a mesh could not be loaded. Every variant names the file; `Display` says what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The extension is not one of the supported formats.
    #[error("{path}: unknown mesh format (expected .obj, .gltf, .glb or .ply)")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The file has zero bytes.
    #[error("{path}: the file is empty")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file was read but holds no triangles (e.g. only points or lines, or no faces).
    #[error("{path}: no triangles ({detail})")]
    NoTriangles {
        /// The file.
        path: PathBuf,
        /// What the file holds instead.
        detail: String,
    },
    /// A face refers to a vertex that does not exist (OBJ and PLY).
    #[error(
        "{path}: face {face}{at} refers to vertex {vertex} but the file has {vertex_count} vertices",
        at = line_suffix(*line)
    )]
    FaceIndex {
        /// The file.
        path: PathBuf,
        /// 1-based number of the face in the file.
        face: usize,
        /// 1-based line number, when the format is line-based.
        line: Option<usize>,
        /// The vertex reference as written in the file (OBJ: 1-based or negative; PLY: 0-based).
        vertex: i64,
        /// Number of vertices the reference is checked against.
        vertex_count: usize,
    },
    /// The content is malformed (syntax, structure, out-of-range references).
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, with location information where available.
        message: String,
    },
    /// A glTF buffer file referenced by `path` cannot be read.
    #[error("{path}: buffer {index} refers to {buffer}, which cannot be read: {source}")]
    MissingBuffer {
        /// The `.gltf` file.
        path: PathBuf,
        /// Index of the buffer in the glTF document.
        index: usize,
        /// The referenced file, resolved against the directory of `path`.
        buffer: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// In-memory input ([`load_bytes`]) refers to an external file.
    #[error(
        "{path}: refers to external file '{}', which cannot be resolved for in-memory input",
        quote::quote(.uri)
    )]
    ExternalReference {
        /// The name given to [`load_bytes`].
        path: PathBuf,
        /// The reference as written in the file.
        uri: String,
    },
    /// The glTF file needs mesh decompression that is not supported.
    #[error("{path}: the file needs {codec} decoding ({extension}), which is not supported")]
    Compressed {
        /// The file.
        path: PathBuf,
        /// Human name of the codec, `Draco` or `meshopt`.
        codec: &'static str,
        /// The glTF extension name.
        extension: String,
    },
}

fn line_suffix(line: Option<usize>) -> String {
    line.map(|l| format!(" (line {l})")).unwrap_or_default()
}

impl LoadError {
    /// The file the error is about (for [`LoadError::MissingBuffer`]: the `.gltf` file).
    pub fn path(&self) -> &Path {
        match self {
            LoadError::Io { path, .. }
            | LoadError::UnknownFormat { path }
            | LoadError::Empty { path }
            | LoadError::NoTriangles { path, .. }
            | LoadError::FaceIndex { path, .. }
            | LoadError::Invalid { path, .. }
            | LoadError::MissingBuffer { path, .. }
            | LoadError::ExternalReference { path, .. }
            | LoadError::Compressed { path, .. } => path,
        }
    }

    pub(crate) fn invalid(path: &Path, message: impl Into<String>) -> LoadError {
        LoadError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

/// Loads the mesh at `path`, choosing the reader by extension ([`Format::from_path`]).
///
/// External glTF buffers are resolved relative to the `.gltf` file; a `.mtl` referenced by an
/// OBJ is read for its materials (a missing or broken one gives a warning).
pub fn load_path(path: &Path) -> Result<Loaded, LoadError> {
    load_path_impl(path, None)
}

/// [`load_path`] that also feeds `hash` the bytes of every file it reads, in the order of
/// [`Loaded::files`], as they are read: the digest describes exactly the bytes that were
/// parsed, without reading any file twice.
pub fn load_path_hashed(path: &Path, hash: &mut Sha256) -> Result<Loaded, LoadError> {
    load_path_impl(path, Some(hash))
}

fn load_path_impl(path: &Path, hash: Option<&mut Sha256>) -> Result<Loaded, LoadError> {
    let format = Format::from_path(path).ok_or_else(|| LoadError::UnknownFormat {
        path: path.to_path_buf(),
    })?;
    let bytes = read_file(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let dir = path.parent().unwrap_or_else(|| Path::new(""));
    match hash {
        // glTF feeds the hash the buffers it reads after the file: in order, after it.
        Some(h) if matches!(format, Format::Gltf | Format::Glb) => {
            h.update(&bytes);
            load_impl(format, &bytes, path, Some(dir), Some(h))
        }
        // Otherwise the file is the only input: hashed on its own thread while it is parsed
        // (here, after it, when no thread can be started).
        Some(h) => {
            let mut hashed = false;
            let loaded = std::thread::scope(|s| {
                let hashing = std::thread::Builder::new()
                    .name("hash".into())
                    .spawn_scoped(s, || h.update(&bytes));
                let loaded = load_impl(format, &bytes, path, Some(dir), None);
                if let Ok(t) = hashing {
                    t.join().expect("hashing does not panic");
                    hashed = true;
                }
                loaded
            });
            if !hashed {
                h.update(&bytes);
            }
            loaded
        }
        None => load_impl(format, &bytes, path, Some(dir), None),
    }
}

/// Files from this size on are read in parallel pieces.
const PARALLEL_READ_BYTES: u64 = 16 << 20;

/// Bytes per piece of a parallel read.
const READ_PIECE_BYTES: usize = 4 << 20;

/// The whole of the file at `path`, as [`std::fs::read`] gives it. A big regular file is
/// read in pieces of [`READ_PIECE_BYTES`] in parallel (Unix): one core copies from the
/// page cache at well under the rate the parallel parser reads.
fn read_file(path: &Path) -> std::io::Result<Vec<u8>> {
    #[cfg(unix)]
    {
        use rayon::prelude::*;
        use std::io::{Read, Seek, SeekFrom};
        use std::os::unix::fs::FileExt;
        let mut file = std::fs::File::open(path)?;
        let meta = file.metadata()?;
        if meta.is_file() && meta.len() >= PARALLEL_READ_BYTES {
            let len = usize::try_from(meta.len()).map_err(std::io::Error::other)?;
            let mut bytes = vec![0u8; len];
            bytes
                .par_chunks_mut(READ_PIECE_BYTES)
                .enumerate()
                .try_for_each(|(i, piece)| {
                    file.read_exact_at(piece, (i * READ_PIECE_BYTES) as u64)
                })?;
            // Whatever was appended since the size was taken, as a plain read would see it.
            file.seek(SeekFrom::Start(len as u64))?;
            file.read_to_end(&mut bytes)?;
            return Ok(bytes);
        }
    }
    std::fs::read(path)
}

/// Loads a mesh held in memory, e.g. one embedded in the binary. `name` is used in messages and
/// as `files[0]`.
///
/// Works for OBJ (a `mtllib` gives a warning), GLB, PLY, and `.gltf` whose buffers are all
/// `data:` URIs; a glTF reference to an external file is [`LoadError::ExternalReference`].
pub fn load_bytes(format: Format, bytes: &[u8], name: &Path) -> Result<Loaded, LoadError> {
    load_impl(format, bytes, name, None, None)
}

/// Shared body of [`load_path`] and [`load_bytes`]; `dir` is `None` for in-memory input;
/// `hash`, when given, is fed the external files read after `bytes` (glTF buffers).
fn load_impl(
    format: Format,
    bytes: &[u8],
    name: &Path,
    dir: Option<&Path>,
    hash: Option<&mut Sha256>,
) -> Result<Loaded, LoadError> {
    if bytes.is_empty() {
        return Err(LoadError::Empty {
            path: name.to_path_buf(),
        });
    }
    let mut loaded = match format {
        Format::Obj => obj::load(bytes, name, dir)?,
        Format::Gltf | Format::Glb => gltf::load(bytes, name, dir, format == Format::Glb, hash)?,
        Format::Ply => ply::load(bytes, name)?,
    };
    loaded.files.insert(0, name.to_path_buf());
    check_mesh(&loaded.mesh, name, &mut loaded.warnings)?;
    Ok(loaded)
}

/// Final checks common to all formats: every index in range, non-finite positions reported.
fn check_mesh(mesh: &Mesh, name: &Path, warnings: &mut Vec<String>) -> Result<(), LoadError> {
    let n = mesh.positions.len();
    if let Some(t) = mesh
        .triangles
        .iter()
        .find(|t| t.iter().any(|&i| i as usize >= n))
    {
        return Err(LoadError::invalid(
            name,
            format!("internal error: triangle {t:?} is out of range of {n} positions"),
        ));
    }
    let bad = mesh
        .positions
        .iter()
        .filter(|p| p.iter().any(|c| !c.is_finite()))
        .count();
    if bad > 0 {
        warnings.push(format!(
            "{}: {bad} vertices have non-finite coordinates (NaN or infinite)",
            name.display()
        ));
    }
    Ok(())
}

/// Converts a vertex count to `u32` for use as an index base.
pub(crate) fn index_base(len: usize, name: &Path) -> Result<u32, LoadError> {
    u32::try_from(len).map_err(|_| {
        LoadError::invalid(
            name,
            format!("too many vertices ({len}) for 32-bit indices"),
        )
    })
}
