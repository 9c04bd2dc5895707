//! A dataset shape's mesh from its labels: reads the rows, finds the surface cells, meshes them.

use crate::dataset::lookup::{self, DatasetError};
use crate::dataset::params::Params;
use crate::dataset::read::{ShapePoints, ShapeRow};
use crate::field::marching::{self, Cells, Field, MarchError};
use crate::mesh::Mesh;
use crate::run::rebuild::{self, RebuildError};
use std::path::Path;

/// Errors of reconstructing a shape's mesh.
#[derive(Debug, thiserror::Error)]
pub enum ReconstructError {
    /// Reading the dataset failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Meshing failed.
    #[error(transparent)]
    March(#[from] MarchError),
    /// A schema 1.0.0 shape (no `surface` column) whose source cannot be rebuilt.
    #[error(
        "{0} (schema 1.0.0 rows have no `surface` column, so the surface cells are rebuilt from the source)"
    )]
    Rebuild(#[from] RebuildError),
}

/// A shape read back and meshed.
pub struct Reconstruction {
    /// The shape's row of the shapes table.
    pub row: ShapeRow,
    /// The parameters it was labelled with.
    pub params: Params,
    /// Its rows.
    pub points: ShapePoints,
    /// The mesh, in cube coordinates.
    pub mesh: Mesh,
    /// Seconds spent reading the rows.
    pub read_seconds: f64,
    /// Seconds spent meshing (marching cubes, and rebuilding the octree for schema 1.0.0).
    pub mesh_seconds: f64,
}

/// Reads shape `row` of the dataset at `root` and meshes it with `field`.
pub fn reconstruct(
    root: &Path,
    row: &ShapeRow,
    field: Field,
) -> Result<Reconstruction, ReconstructError> {
    reconstruct_with(root, row, field, &rebuild::Sources::for_dataset(root, None))
}

/// [`reconstruct`] with the `sources` a schema 1.0.0 shape's surface cells are rebuilt
/// from.
pub fn reconstruct_with(
    root: &Path,
    row: &ShapeRow,
    field: Field,
    sources: &rebuild::Sources,
) -> Result<Reconstruction, ReconstructError> {
    let t0 = std::time::Instant::now();
    let params = lookup::params(&root.join(&row.points_shard))?;
    let points = lookup::read_shape_points(root, row)?;
    let read_seconds = t0.elapsed().as_secs_f64();
    let t0 = std::time::Instant::now();
    let mesh = if points.labels.surface.is_empty() && !points.labels.is_empty() {
        let norm = rebuild::rebuild_with(row, &params, sources)?;
        let cells = rebuild::surface_cells(row, &norm, &params)?;
        marching::extract(
            &points.labels,
            row.depth,
            field,
            Cells::List(&cells),
            &row.shape_id,
        )?
    } else {
        marching::extract(
            &points.labels,
            row.depth,
            field,
            Cells::Column,
            &row.shape_id,
        )?
    };
    let mesh_seconds = t0.elapsed().as_secs_f64();
    Ok(Reconstruction {
        row: row.clone(),
        params,
        points,
        mesh,
        read_seconds,
        mesh_seconds,
    })
}

/// `mesh` mapped from the cube back to the source frame of `row` (`(p - offset) / scale`).
pub fn to_source_frame(mesh: &Mesh, row: &ShapeRow) -> Mesh {
    let mut out = mesh.clone();
    for p in &mut out.positions {
        for (c, o) in p.iter_mut().zip(row.offset) {
            *c = ((*c as f64 - o) / row.scale) as f32;
        }
    }
    out
}
