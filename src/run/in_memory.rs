//! Labels a mesh held in memory (positions and triangles from a caller such as the Python
//! binding): the rows, per-shape sets and statistics a CLI run writes for the same mesh.
//!
//! The mesh goes through the stages of [`process`](crate::run::process::process) after
//! loading (clean, orient, normalise, octree, label, and the surface clouds and query sets
//! the parameters ask for), so the same mesh and [`Params`] give the same rows as a run of
//! the binary on a file holding it.

use crate::dataset::params::Params;
use crate::dataset::write::StageTimes;
use crate::field::label::Labels;
use crate::field::samples::{SampleSet, SurfaceSet};
use crate::mesh::Mesh;
use crate::mesh::load::LoadError;
use crate::mesh::normalise::Transform;
use crate::run::process::{self, Labelled, ProcessError};
use crate::run::source::front3d::{self, SceneJob};
use crate::views::{View, ViewMesh};
use sha2::{Digest, Sha256};
use std::path::Path;
use std::time::Instant;

/// A mesh labelled in memory: what a run would write for it, as plain columns.
#[derive(Debug)]
pub struct InMemory {
    /// The octree depth the rows are at.
    pub depth: u8,
    /// The rows of the points table, in the order a shard holds them.
    pub labels: Labels,
    /// Source to cube (`p_cube = scale * p + offset`).
    pub transform: Transform,
    /// The surface point clouds (`surface/`), one per size of `params.surface_points`.
    pub surface: Vec<SurfaceSet>,
    /// The query sets (`samples/`), one per `params.samples`, in that order.
    pub samples: Vec<SampleSet>,
    /// The rendered views (`views/`) when `params.views` asks for them, as a run renders
    /// them (cameras seeded from the shape id; a mesh in memory has no materials, so the
    /// neutral one).
    pub views: Vec<View>,
    /// The statistics the shapes table records for the shape, as a JSON object: `counts`
    /// (inside, outside, null), `surface_cells`, `empty_leaves`, `vertices_outside_box`,
    /// `clean` and `orient` (the counters of those stages), `seconds` (per stage) and
    /// `warnings`.
    pub stats: serde_json::Value,
}

impl InMemory {
    /// The cube position of every row, `(i, j, k) / 2^D - 0.5` in f64 rounded once to f32,
    /// exactly as the writer fills the `x`, `y`, `z` columns.
    pub fn xyz(&self) -> Vec<[f32; 3]> {
        let h = 1.0 / (1u64 << self.depth) as f64;
        let at = |c: u16| (c as f64 * h - 0.5) as f32;
        let l = &self.labels;
        (0..l.len())
            .map(|r| [at(l.i[r]), at(l.j[r]), at(l.k[r])])
            .collect()
    }
}

/// Labels `mesh` (positions in source units, triangles indexing them, optionally authored
/// face normals in `mesh.faces.normals`) with `params`, as a run labels a loaded shape.
/// `shape_id` seeds the surface clouds and query sets as a run's shape id does; `name`
/// stands for the file in error messages. A bad mesh is the [`ProcessError`] a run would
/// record for it.
pub fn label(
    mesh: &Mesh,
    params: &Params,
    shape_id: &str,
    name: &str,
) -> Result<InMemory, ProcessError> {
    let t0 = Instant::now();
    let l = process::label_mesh(mesh, params, name)?;
    let t1 = Instant::now();
    let surface = process::surface_sets(&l, params, shape_id);
    let (samples, occupancy) = process::sample_sets(&l, params, shape_id);
    let (views, view_warnings) = render_views(&l, params, shape_id, name)?;
    let mut times = l.times;
    times.samples = t1.elapsed().as_secs_f64();
    times.total = t0.elapsed().as_secs_f64();
    let warnings = [process::box_warnings(&l, params), view_warnings].concat();
    let stats = serde_json::json!({
        "counts": l.labels.counts(),
        "surface_cells": l.tree.surface.len() as u64,
        "empty_leaves": l.tree.empty.len() as u64,
        "vertices_outside_box": l.normalised.vertices_outside as u64,
        "clean": l.clean,
        "orient": l.orient,
        "seconds": seconds(&times),
        "warnings": warnings,
        "occupancy_method": occupancy.map(|m| m.name()),
    });
    Ok(InMemory {
        depth: params.depth,
        transform: l.normalised.transform,
        labels: l.labels,
        surface,
        samples,
        views,
        stats,
    })
}

/// The views `params.views` asks for of a labelled mesh, and the warnings of rendering.
fn render_views(
    l: &Labelled,
    params: &Params,
    shape_id: &str,
    name: &str,
) -> Result<(Vec<View>, Vec<String>), ProcessError> {
    let Some(v) = &params.views else {
        return Ok((Vec::new(), Vec::new()));
    };
    let mesh = ViewMesh {
        positions: &l.normalised.positions,
        triangles: &l.normalised.triangles,
        faces: &l.faces,
    };
    crate::views::render(shape_id, &mesh, params.orientation.scene, v).map_err(|source| {
        ProcessError::Views {
            file: name.to_string(),
            source,
        }
    })
}

/// The stage timings without the load stage (nothing is loaded).
fn seconds(t: &StageTimes) -> serde_json::Value {
    serde_json::json!({
        "clean": t.clean,
        "orient": t.orient,
        "normalise": t.normalise,
        "octree": t.octree,
        "label": t.label,
        "samples": t.samples,
        "total": t.total,
    })
}

/// Loads `path` as a run reads it: a mesh file by its extension, or, with `models` (the
/// 3D-FUTURE model folder), a 3D-FRONT scene JSON assembled as one mesh, as
/// `--source 3d-front` does (furniture placed, every architecture type, missing models
/// skipped).
pub fn load(path: &Path, models: Option<&Path>) -> Result<Mesh, LoadError> {
    let name = path.to_string_lossy();
    if name.starts_with("demo:") || name.starts_with("procedural:") {
        let job = crate::run::source::demo::jobs()
            .into_iter()
            .find(|j| j.origin.describe() == name)
            .ok_or_else(|| LoadError::Invalid {
                path: path.to_path_buf(),
                message: "not a built-in demo shape of this version".into(),
            })?;
        return Ok(process::load_job(&job)?.0);
    }
    match models {
        None => Ok(crate::mesh::load::load_path(path)?.mesh),
        Some(models) => {
            let job = SceneJob {
                json: path.to_path_buf(),
                models: models.to_path_buf(),
                room: None,
                mesh_types: Vec::new(),
                strict: false,
                textures: None,
            };
            let (mesh, _, _) = front3d::assemble(&job, &mut Sha256::new())?;
            Ok(mesh)
        }
    }
}
