//! Rebuilds a shape's cleaned, normalised input from the `source` its shapes row records.
//!
//! `demo:NAME` and `procedural:NAME` come from the built-in demo set; anything else is a
//! file path as it was given to the run (relative paths resolve against the current
//! folder). The source's SHA-256 and the normalisation transform are compared with the
//! shapes row, so a moved or edited source is reported instead of silently used.

use crate::dataset::params::Params;
use crate::dataset::read::ShapeRow;
use crate::field::octree::{self, OctreeError};
use crate::mesh::clean::{self, CleanError};
use crate::mesh::load::LoadError;
use crate::mesh::normalise::{self, NormaliseError, Normalised};
use crate::run::process::load_job;
use crate::run::source::demo;
use crate::run::source::{Origin, ShapeJob};
use std::path::PathBuf;

/// Errors of rebuilding a shape's input.
#[derive(Debug, thiserror::Error)]
pub enum RebuildError {
    /// `demo:NAME` / `procedural:NAME` names no built-in shape.
    #[error("shape {shape}: source {source_name} is not a built-in demo shape of this version")]
    UnknownBuiltin {
        /// Shape id.
        shape: String,
        /// Recorded source.
        source_name: String,
    },
    /// Loading failed.
    #[error("shape {shape}: {source}")]
    Load {
        /// Shape id.
        shape: String,
        /// Cause.
        source: LoadError,
    },
    /// The source's bytes differ from those the dataset was made from.
    #[error(
        "shape {shape}: source {source_name} has changed since the dataset was written (SHA-256 {found}…, recorded {recorded}…)"
    )]
    Changed {
        /// Shape id.
        shape: String,
        /// Recorded source.
        source_name: String,
        /// Hash now (first 12 hex digits).
        found: String,
        /// Hash recorded (first 12 hex digits).
        recorded: String,
    },
    /// Cleaning failed.
    #[error("shape {shape}: {source}")]
    Clean {
        /// Shape id.
        shape: String,
        /// Cause.
        source: CleanError,
    },
    /// Normalising failed.
    #[error("shape {shape}: {source}")]
    Normalise {
        /// Shape id.
        shape: String,
        /// Cause.
        source: NormaliseError,
    },
    /// The rebuilt transform differs from the recorded one.
    #[error(
        "shape {shape}: rebuilt transform (scale {scale}) differs from the recorded one (scale {recorded})"
    )]
    Transform {
        /// Shape id.
        shape: String,
        /// Rebuilt scale.
        scale: f64,
        /// Recorded scale.
        recorded: f64,
    },
    /// Building the octree failed.
    #[error("shape {shape}: {source}")]
    Octree {
        /// Shape id.
        shape: String,
        /// Cause.
        source: OctreeError,
    },
}

/// The job that reads the recorded `source` again.
pub fn job_for(row: &ShapeRow) -> Result<ShapeJob, RebuildError> {
    let src = row.source.as_str();
    if src.starts_with("demo:") || src.starts_with("procedural:") {
        return demo::jobs()
            .into_iter()
            .find(|j| j.origin.describe() == src)
            .ok_or_else(|| RebuildError::UnknownBuiltin {
                shape: row.shape_id.clone(),
                source_name: src.into(),
            });
    }
    // Several files of one shape (an MGN subject) are recorded joined by ';'. A 3D-FRONT
    // scene also needs its model folder, which the shapes table does not record.
    let origin = if src.contains(';') {
        Origin::Files(src.split(';').map(PathBuf::from).collect())
    } else if src.ends_with(".json") || src.contains(".json#") {
        return Err(RebuildError::Load {
            shape: row.shape_id.clone(),
            source: LoadError::Invalid {
                path: PathBuf::from(src.split('#').next().unwrap_or(src)),
                message: "a 3D-FRONT scene cannot be rebuilt from the shapes table alone \
                          (its 3D-FUTURE model folder is not recorded); eval does not support scenes yet"
                    .into(),
            },
        });
    } else {
        Origin::File(PathBuf::from(src))
    };
    Ok(ShapeJob {
        id: row.shape_id.clone(),
        origin,
        dataset: String::new(),
        category: None,
    })
}

/// The cleaned mesh in cube coordinates, as the run that wrote `row` labelled it.
pub fn rebuild(row: &ShapeRow, params: &Params) -> Result<Normalised, RebuildError> {
    let shape = || row.shape_id.clone();
    let job = job_for(row)?;
    let (mesh, sha, _) = load_job(&job).map_err(|source| RebuildError::Load {
        shape: shape(),
        source,
    })?;
    if !row.source_sha256.is_empty() && sha != row.source_sha256 {
        return Err(RebuildError::Changed {
            shape: shape(),
            source_name: row.source.clone(),
            found: sha.chars().take(12).collect(),
            recorded: row.source_sha256.chars().take(12).collect(),
        });
    }
    let (mesh, _) = clean::clean(&mesh).map_err(|source| RebuildError::Clean {
        shape: shape(),
        source,
    })?;
    let norm = normalise::normalise(&mesh, &params.normalisation).map_err(|source| {
        RebuildError::Normalise {
            shape: shape(),
            source,
        }
    })?;
    let t = norm.transform;
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()));
    if !close(t.scale, row.scale) || (0..3).any(|a| !close(t.offset[a], row.offset[a])) {
        return Err(RebuildError::Transform {
            shape: shape(),
            scale: t.scale,
            recorded: row.scale,
        });
    }
    Ok(norm)
}

/// The surface cells (minimum corners) of the rebuilt input's octree at `params.depth`.
pub fn surface_cells(
    row: &ShapeRow,
    norm: &Normalised,
    params: &Params,
) -> Result<Vec<[u16; 3]>, RebuildError> {
    let tree = octree::build(&norm.positions, &norm.triangles, params.depth).map_err(|source| {
        RebuildError::Octree {
            shape: row.shape_id.clone(),
            source,
        }
    })?;
    Ok(tree.surface)
}

/// Rebuilds shapes from their recorded sources for `check`, which then measures the
/// per-shape tables against the meshes (surface points on them, distances, occupancy).
pub struct Rebuilder;

impl crate::dataset::check_tables::MeshSource for Rebuilder {
    fn mesh(
        &self,
        row: &ShapeRow,
        params: &Params,
    ) -> Result<(Vec<glam::DVec3>, Vec<[u32; 3]>), String> {
        let n = rebuild(row, params).map_err(|e| e.to_string())?;
        Ok((n.positions, n.triangles))
    }
}
