//! Takes one shape through every stage: load, clean, normalise, octree, label, and the
//! per-shape tables (surface point clouds, query samples) when the parameters ask for them.

use crate::dataset::params::Params;
use crate::dataset::write::TableRows;
use crate::dataset::write::hashing::sha256_hex;
use crate::dataset::write::points::{PointsChunks, PointsEncoding};
use crate::dataset::write::tables;
use crate::dataset::write::{
    Deferred, MemoryShare, Rows, ShapeOutput, ShapeRecord, Stage, StageTimes,
};
use crate::field::inside::{InsideTest, OccupancyMethod};
use crate::field::label::{self, Closest, Surface};
use crate::field::octree::{self, OctreeError};
use crate::field::query::QueryField;
use crate::field::samples::{self, Measure};
use crate::field::solids::Solids;
use crate::geometry::bvh::ClosestBvh;
use crate::geometry::pseudonormal::PseudoNormals;
use crate::mesh::clean::{self, CleanError};
use crate::mesh::load::{self, LoadError};
use crate::mesh::normalise::{self, NormaliseError};
use crate::run::memory;
use crate::run::source::{Origin, ShapeJob};
use sha2::{Digest, Sha256};
use std::path::Path;
use std::time::Instant;

/// Errors of processing one shape, by stage.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// Load failed.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// Clean failed.
    #[error("{file}: {source}")]
    Clean {
        /// Source of the shape.
        file: String,
        /// Cause.
        source: CleanError,
    },
    /// Normalise failed.
    #[error("{file}: {source}")]
    Normalise {
        /// Source of the shape.
        file: String,
        /// Cause.
        source: NormaliseError,
    },
    /// Octree failed.
    #[error("{file}: {source}")]
    Octree {
        /// Source of the shape.
        file: String,
        /// Cause.
        source: OctreeError,
    },
    /// No triangle lies in the cube, so every corner would be null: a fixed box that
    /// misses the shape (other units, another frame). Kept instead with `allow_empty`.
    #[error(
        "{file}: no surface cell: the shape lies outside {region}; its bounds are {bounds} \
         (source units), so every corner would be null (check the box and the units, or keep \
         such shapes with --allow-empty)"
    )]
    NoSurface {
        /// Source of the shape.
        file: String,
        /// The part of source space mapped to the cube (the box), in source units.
        region: String,
        /// The shape's bounding box in source units.
        bounds: String,
    },
    /// The views could not be rendered.
    #[error("{file}: rendering views: {source}")]
    Views {
        /// Source of the shape.
        file: String,
        /// Cause.
        source: crate::views::ViewError,
    },
    /// The shape's rows cannot be labelled within its share of `--max-memory`, even plane
    /// by plane.
    #[error("{file}: {message}")]
    Memory {
        /// Source of the shape.
        file: String,
        /// What is needed and the limit.
        message: String,
    },
    /// The loaded mesh is too big to clean, orient, normalise and build an octree of within
    /// its share of `--max-memory`, at any depth.
    #[error("{file}: {message}")]
    MeshMemory {
        /// Source of the shape.
        file: String,
        /// What is needed and the limit.
        message: String,
    },
    /// The rows of a per-shape table could not be assembled (a bug).
    #[error("{file}: building the per-shape tables: {message}")]
    Tables {
        /// Source of the shape.
        file: String,
        /// What failed.
        message: String,
    },
    /// The points rows could not be encoded (a bug, or zstd out of memory).
    #[error("{file}: encoding the points rows: {message}")]
    Encode {
        /// Source of the shape.
        file: String,
        /// What failed.
        message: String,
    },
}

impl ProcessError {
    /// The stage this error belongs to.
    pub fn stage(&self) -> Stage {
        match self {
            ProcessError::Load(_) => Stage::Load,
            ProcessError::Clean { .. } => Stage::Clean,
            ProcessError::Normalise { .. } => Stage::Normalise,
            ProcessError::Octree { .. } => Stage::Octree,
            // The normalisation put the shape outside the cube.
            ProcessError::NoSurface { .. } => Stage::Normalise,
            ProcessError::Memory { .. } => Stage::Label,
            // Cleaning is the first stage that would pass the limit.
            ProcessError::MeshMemory { .. } => Stage::Clean,
            ProcessError::Tables { .. } | ProcessError::Encode { .. } => Stage::Write,
            ProcessError::Views { .. } => Stage::Views,
        }
    }
}

/// Loads the geometry of a job: the mesh, the source hash and warnings.
pub fn load_job(job: &ShapeJob) -> Result<(crate::mesh::Mesh, String, Vec<String>), LoadError> {
    match &job.origin {
        Origin::File(path) => {
            let mut h = Sha256::new();
            let loaded = load::load_path_hashed(path, &mut h)?;
            Ok((
                loaded.mesh,
                crate::dataset::write::hashing::hex(&h.finalize()),
                loaded.warnings,
            ))
        }
        Origin::Files(paths) => {
            let mut mesh = crate::mesh::Mesh::default();
            let mut h = Sha256::new();
            let mut warnings = Vec::new();
            for p in paths {
                let loaded = load::load_path_hashed(p, &mut h)?;
                mesh.append(&loaded.mesh);
                warnings.extend(loaded.warnings);
            }
            Ok((
                mesh,
                crate::dataset::write::hashing::hex(&h.finalize()),
                warnings,
            ))
        }
        Origin::Front3d(scene) => {
            let mut h = Sha256::new();
            let (mesh, _files, warnings) = crate::run::source::front3d::assemble(scene, &mut h)?;
            Ok((
                mesh,
                crate::dataset::write::hashing::hex(&h.finalize()),
                warnings,
            ))
        }
        Origin::Unusable { path, message } => Err(LoadError::Invalid {
            path: path.clone(),
            message: message.clone(),
        }),
        Origin::Embedded {
            name,
            format,
            bytes,
        } => {
            let loaded = load::load_bytes(*format, bytes, Path::new(name))?;
            Ok((loaded.mesh, sha256_hex(bytes), loaded.warnings))
        }
        Origin::Procedural { make, .. } => {
            let mesh = make();
            let mut h = Sha256::new();
            for p in &mesh.positions {
                for c in p {
                    h.update(c.to_le_bytes());
                }
            }
            for t in &mesh.triangles {
                for v in t {
                    h.update(v.to_le_bytes());
                }
            }
            Ok((
                mesh,
                crate::dataset::write::hashing::hex(&h.finalize()),
                Vec::new(),
            ))
        }
    }
}

/// A mesh taken through clean, normalise, octree and label, with every intermediate.
pub struct Labelled<L = label::Labels> {
    /// The cleaned mesh in cube coordinates.
    pub normalised: normalise::Normalised,
    /// Its pseudo-normals.
    pub normals: PseudoNormals,
    /// The closed part of each of its faces, from orientation (for exact ties).
    pub solids: Solids,
    /// Its octree.
    pub tree: octree::Octree,
    /// The labelled corners: one block ([`label::Labels`]) from [`label_mesh`], per-plane
    /// runs ([`label::Planes`]) from [`label_mesh_planes`].
    pub labels: L,
    /// What the source says per face (materials, UVs), face-parallel to `normalised`.
    pub faces: crate::mesh::FaceData,
    /// What cleaning did.
    pub clean: clean::CleanStats,
    /// What orientation did.
    pub orient: crate::orient::OrientStats,
    /// Stage timings (load excluded).
    pub times: StageTimes,
}

/// Cleans, normalises, builds the octree and labels `mesh`; `file` names it in errors.
pub fn label_mesh(
    mesh: &crate::mesh::Mesh,
    params: &Params,
    file: &str,
) -> Result<Labelled, ProcessError> {
    let l = label_mesh_planes(mesh, params, file)?;
    Ok(Labelled {
        normalised: l.normalised,
        normals: l.normals,
        solids: l.solids,
        tree: l.tree,
        labels: l.labels.concat(),
        faces: l.faces,
        clean: l.clean,
        orient: l.orient,
        times: l.times,
    })
}

/// [`label_mesh`] with the rows left as per-plane runs, as the writer takes them.
pub fn label_mesh_planes(
    mesh: &crate::mesh::Mesh,
    params: &Params,
    file: &str,
) -> Result<Labelled<label::Planes>, ProcessError> {
    let (l, bvh) = octree_mesh(mesh, params, file, None)?;
    let t = Instant::now();
    let surface = Surface {
        positions: &l.normalised.positions,
        triangles: &l.normalised.triangles,
        normals: &l.normals,
        bvh: bvh.as_ref(),
        solids: Some(&l.solids),
    };
    let labels = label::label_planes(&l.tree, &surface, params.closest);
    let mut times = l.times;
    times.label = t.elapsed().as_secs_f64();
    Ok(Labelled {
        normalised: l.normalised,
        normals: l.normals,
        solids: l.solids,
        tree: l.tree,
        labels,
        faces: l.faces,
        clean: l.clean,
        orient: l.orient,
        times,
    })
}

/// Cleans, orients, normalises and builds the octree of `mesh`, with the BVH global
/// closest points need; the octree stops with an error past `limit`'s share less the
/// mesh.
pub fn octree_mesh(
    mesh: &crate::mesh::Mesh,
    params: &Params,
    file: &str,
    limit: Option<&MemoryShare>,
) -> Result<(Labelled<()>, Option<ClosestBvh>), ProcessError> {
    let (cleaned, times) = clean_mesh(mesh, file)?;
    octree_cleaned(cleaned, times, params, file, limit)
}

/// The cleaned mesh, what cleaning did, and the stage times with `clean` filled in.
fn clean_mesh(
    mesh: &crate::mesh::Mesh,
    file: &str,
) -> Result<((crate::mesh::Mesh, clean::CleanStats), StageTimes), ProcessError> {
    let mut times = StageTimes::default();
    let t1 = Instant::now();
    let cleaned = clean::clean(mesh).map_err(|source| ProcessError::Clean {
        file: file.to_string(),
        source,
    })?;
    times.clean = t1.elapsed().as_secs_f64();
    Ok((cleaned, times))
}

/// [`octree_mesh`] from the cleaned mesh, which it takes: each stage's input is dropped as
/// soon as the next stage has its output, so a big mesh is never held twice.
fn octree_cleaned(
    (mesh, clean_stats): (crate::mesh::Mesh, clean::CleanStats),
    mut times: StageTimes,
    params: &Params,
    file: &str,
    limit: Option<&MemoryShare>,
) -> Result<(Labelled<()>, Option<ClosestBvh>), ProcessError> {
    let (mesh, solids, orient_stats, orient_s) =
        crate::orient::orient_with_solids(mesh, &params.orientation, false);
    times.orient = orient_s;
    let t2 = Instant::now();

    let norm = normalise::normalise(&mesh, &params.normalisation).map_err(|source| {
        ProcessError::Normalise {
            file: file.to_string(),
            source,
        }
    })?;
    // What is kept of the oriented mesh: its face data and, for the error of a shape that
    // misses the cube, its bounds.
    let source_bounds = bounds(&mesh);
    let faces = mesh.faces;
    drop(mesh.positions);
    drop(mesh.triangles);
    let normals = PseudoNormals::compute(&norm.positions, &norm.triangles);
    let bvh = (params.closest == Closest::Global)
        .then(|| ClosestBvh::build(&norm.positions, &norm.triangles));
    let t3 = Instant::now();
    times.normalise = (t3 - t2).as_secs_f64();

    // What the normalised mesh, its pseudo-normals and the BVH hold (not the loaded mesh's
    // peak, which `memory::mesh_fit` checked before cleaning).
    let normalised_bytes = memory::fixed_bytes(
        &norm.positions,
        &norm.triangles,
        &normals,
        bvh.as_ref(),
        &octree::Octree::default(),
        &label::PlaneIndex::default(),
        (0, crate::run::defaults::DEFAULT_ZSTD_LEVEL),
    );
    // The build holds more than its leaves for a while (parts being joined, thread-local
    // vectors, allocator slack): about 1.2x at depth 13 on a 100k-face scan, so its leaves
    // may take 3/4 of what the mesh leaves of the share.
    let max_tree = limit.map_or(u64::MAX, |l| {
        l.bytes().saturating_sub(normalised_bytes) / 4 * 3
    });
    let tree = octree::build_within(
        &norm.positions,
        &norm.triangles,
        params.depth,
        max_tree,
        || limit.map_or_else(String::new, ToString::to_string),
    )
    .map_err(|source| ProcessError::Octree {
        file: file.to_string(),
        source,
    })?;
    times.octree = t3.elapsed().as_secs_f64();
    if tree.surface.is_empty() && !params.allow_empty {
        let (lo, hi) = source_bounds;
        return Err(ProcessError::NoSurface {
            file: file.to_string(),
            region: cube_in_source(&params.normalisation, &norm.transform),
            bounds: bounds_text(lo, hi),
        });
    }
    let l = Labelled {
        normalised: norm,
        normals,
        solids,
        tree,
        labels: (),
        faces,
        clean: clean_stats,
        orient: orient_stats,
        times,
    };
    Ok((l, bvh))
}

/// Ranges a shape's planes are split into at most when a worker encodes its rows
/// ([`label_and_encode`]): each range is encoded while the next is labelled.
const ENCODED_RANGES: u64 = 8;

/// The fewest rows (bound) a range holds: smaller shapes are labelled in fewer ranges, each
/// range's labelling ending in a wait for its slowest job.
const ENCODED_RANGE_ROWS: u64 = 1 << 22;

/// Labels a shape's planes a range at a time (at most [`ENCODED_RANGES`] ranges, each of at
/// least [`ENCODED_RANGE_ROWS`] rows by their bound) and encodes
/// each range into the points column chunks while the next is labelled, on the caller's
/// pool. The chunks' bytes are those the writer would encode from the whole rows (pages
/// are cut by row count); the label counts are in the result.
fn label_and_encode(
    tree: &crate::field::octree::Octree,
    index: &label::PlaneIndex,
    surface: &Surface<'_>,
    params: &Params,
    enc: &PointsEncoding,
    shape: &str,
) -> parquet::errors::Result<Rows> {
    let n = index.planes();
    let total: u64 = (0..n).map(|z| index.rows_bound(z)).sum();
    let step = total.div_ceil(ENCODED_RANGES).max(ENCODED_RANGE_ROWS);
    let (mut ranges, mut start, mut acc) = (Vec::new(), 0u32, 0u64);
    for z in 0..n {
        acc += index.rows_bound(z);
        if acc >= step || z + 1 == n {
            ranges.push(start..z + 1);
            (start, acc) = (z + 1, 0);
        }
    }
    let mut chunks = PointsChunks::new(&enc.schema, (shape, params.depth), enc.zstd_level, None)?;
    let mut counts = [0u64; 3];
    let mut pending: Option<label::Planes> = None;
    let mut push = |chunks: &mut PointsChunks, p: Option<label::Planes>| match p {
        Some(p) => {
            for (a, b) in counts.iter_mut().zip(p.counts()) {
                *a += b;
            }
            chunks.push(None, p.runs())
        }
        None => Ok(()),
    };
    for r in ranges {
        let before = pending.take();
        let (planes, pushed) = rayon::join(
            || index.label(tree, surface, params.closest, r),
            || push(&mut chunks, before),
        );
        pushed?;
        pending = Some(planes);
    }
    push(&mut chunks, pending)?;
    Ok(Rows::Encoded {
        chunks: Box::new(chunks.close(None)?),
        counts,
    })
}

/// The rows of a shape with its octree built: labelled now when they fit in `limit`'s
/// share (or without a limit), and encoded too with `encode`; left to the writer to label
/// plane by plane when only that fits, else the error naming the limit. Adds the
/// labelling time to `times`.
fn shape_rows(
    l: Labelled<()>,
    bvh: Option<ClosestBvh>,
    params: &Params,
    (limit, encode): (Option<&MemoryShare>, Option<&PointsEncoding>),
    (file, shape): (&str, &str),
) -> Result<(Rows, f64), ProcessError> {
    let t = Instant::now();
    let index = label::PlaneIndex::new(&l.tree);
    let (norm, normals) = (l.normalised, l.normals);
    let fixed = memory::fixed_bytes(
        &norm.positions,
        &norm.triangles,
        &normals,
        bvh.as_ref(),
        &l.tree,
        &index,
        (
            crate::dataset::schema::points_schema(params.xyz)
                .fields()
                .len(),
            // Without `encode` the rows go to a writer of the default level.
            encode.map_or(crate::run::defaults::DEFAULT_ZSTD_LEVEL, |e| e.zstd_level),
        ),
    );
    let fit = limit.map_or(memory::Fit::Whole, |lim| {
        memory::fit(&index, fixed, lim, rayon::current_num_threads())
    });
    match fit {
        memory::Fit::Whole => {
            let surface = Surface {
                positions: &norm.positions,
                triangles: &norm.triangles,
                normals: &normals,
                bvh: bvh.as_ref(),
                solids: Some(&l.solids),
            };
            let rows = match encode {
                Some(enc) => label_and_encode(&l.tree, &index, &surface, params, enc, shape)
                    .map_err(|e| ProcessError::Encode {
                        file: file.to_string(),
                        message: e.to_string(),
                    })?,
                None => {
                    Rows::Planes(index.label(&l.tree, &surface, params.closest, 0..index.planes()))
                }
            };
            Ok((rows, t.elapsed().as_secs_f64()))
        }
        memory::Fit::PlaneByPlane => {
            let labeller = label::PlaneLabeller::new(
                l.tree,
                index,
                norm.positions,
                norm.triangles,
                normals,
                bvh,
                l.solids,
                params.closest,
            );
            let limit = *limit.expect("a limit when plane by plane");
            let deferred = Deferred {
                labeller,
                fixed,
                limit,
            };
            Ok((
                Rows::Deferred(Box::new(deferred)),
                t.elapsed().as_secs_f64(),
            ))
        }
        memory::Fit::Over(message) => Err(ProcessError::Memory {
            file: file.to_string(),
            message,
        }),
    }
}

/// Processes one shape with no memory bound. A 3D-FRONT shape is oriented as a scene
/// whatever `params` says.
pub fn process(job: &ShapeJob, params: &Params) -> Result<ShapeOutput, ProcessError> {
    process_within(job, params, None, None)
}

/// Processes one shape within `limit` (its share of `--max-memory`): its rows labelled at
/// once when they fit (and with `encode`, encoded into the points column chunks as they
/// are labelled), else left to the writer to label plane by plane, else an error naming
/// the limit ([`memory::fit`]).
pub fn process_within(
    job: &ShapeJob,
    params: &Params,
    limit: Option<&MemoryShare>,
    encode: Option<&PointsEncoding>,
) -> Result<ShapeOutput, ProcessError> {
    let file = job.origin.describe();
    let t0 = Instant::now();
    let (mesh, source_sha256, warnings) = load_job(job)?;
    let load = t0.elapsed().as_secs_f64();
    let scene_params;
    let params = if matches!(job.origin, Origin::Front3d(_)) && !params.orientation.scene {
        let mut p = params.clone();
        p.orientation.scene = true;
        scene_params = p;
        &scene_params
    } else {
        params
    };
    if let Some(share) = limit {
        memory::mesh_fit(&mesh, params.closest == Closest::Global, share).map_err(|message| {
            ProcessError::MeshMemory {
                file: file.clone(),
                message,
            }
        })?;
    }
    let (cleaned, times) = clean_mesh(&mesh, &file)?;
    drop(mesh);
    let (l, bvh) = octree_cleaned(cleaned, times, params, &file, limit)?;
    let mut times = l.times;
    times.load = load;
    let t5 = Instant::now();
    let (tables, view_warnings, occupancy_method) = shape_tables(&l, params, &job.id, &file)?;
    times.samples = t5.elapsed().as_secs_f64();
    let mut warnings = warnings;
    warnings.extend(box_warnings(&l, params));
    warnings.extend(view_warnings);
    let mut record = ShapeRecord {
        shape_id: job.id.clone(),
        source: file.clone(),
        dataset: job.dataset.clone(),
        category: job.category.clone(),
        depth: params.depth,
        transform: l.normalised.transform,
        counts: [0; 3],
        surface_cells: l.tree.surface.len() as u64,
        empty_leaves: l.tree.empty.len() as u64,
        clean: l.clean,
        orient: l.orient,
        vertices_outside_box: l.normalised.vertices_outside as u64,
        times,
        source_sha256,
        warnings,
        occupancy_method: occupancy_method.map(OccupancyMethod::name),
    };
    let (labels, label_s) = shape_rows(l, bvh, params, (limit, encode), (&file, &job.id))?;
    match &labels {
        Rows::Planes(p) => record.counts = p.counts(),
        Rows::Encoded { counts, .. } => record.counts = *counts,
        Rows::Deferred(_) => {}
    }
    record.times.label = label_s;
    record.times.total = t0.elapsed().as_secs_f64();
    Ok(ShapeOutput {
        record,
        labels,
        tables,
    })
}

/// A shape's per-shape table rows, the warnings of rendering its views, and how its
/// samples' occupancy was decided.
pub type ShapeTables = (Vec<TableRows>, Vec<String>, Option<OccupancyMethod>);

/// The rows of the per-shape tables of a labelled shape (`surface_points`, `samples`),
/// measured (and its views rendered) on the same cleaned, oriented, normalised mesh as its
/// corners; none when the parameters ask for none. Also the warnings of rendering (e.g. a
/// texture that cannot be read), and how the samples' occupancy was decided (None without
/// samples, or when nothing decides it).
pub fn shape_tables<L>(
    l: &Labelled<L>,
    params: &Params,
    shape_id: &str,
    file: &str,
) -> Result<ShapeTables, ProcessError> {
    let mut view_warnings = Vec::new();
    let arrow = |source: arrow_schema::ArrowError| ProcessError::Tables {
        file: file.to_string(),
        message: source.to_string(),
    };
    let mut out = Vec::new();
    let mut method = None;
    if !params.surface_points.is_empty() {
        let sets = surface_sets(l, params, shape_id);
        out.push(tables::surface_rows(shape_id, &sets).map_err(arrow)?);
    }
    if !params.samples.is_empty() {
        let (sets, m) = sample_sets(l, params, shape_id);
        method = m;
        out.push(tables::samples_rows(shape_id, &sets).map_err(arrow)?);
    }
    if let Some(v) = &params.views {
        let mesh = crate::views::ViewMesh {
            positions: &l.normalised.positions,
            triangles: &l.normalised.triangles,
            faces: &l.faces,
        };
        let scene = params.orientation.scene;
        let (views, warnings) =
            crate::views::render(shape_id, &mesh, scene, v).map_err(|e| ProcessError::Views {
                file: file.to_string(),
                source: e,
            })?;
        out.push(tables::views_rows(shape_id, &views).map_err(arrow)?);
        view_warnings.extend(warnings);
    }
    Ok((out, view_warnings, method))
}

/// The surface point clouds of a labelled shape, one per size in `params.surface_points`
/// (seeded by `shape_id`).
pub fn surface_sets<L>(
    l: &Labelled<L>,
    params: &Params,
    shape_id: &str,
) -> Vec<samples::SurfaceSet> {
    let (positions, triangles) = (&l.normalised.positions, &l.normalised.triangles);
    params
        .surface_points
        .iter()
        .map(|&n| samples::surface_set(shape_id, n, positions, triangles, &l.normals.face))
        .collect()
}

/// The query sets of a labelled shape, one per `params.samples` (seeded by `shape_id`):
/// the BVH, the inside test and the sets' positions are made side by side, then every
/// value is measured in parallel. None (and nothing built) when there are no sets. Also how
/// the occupancy was decided ([`crate::field::inside`]: parity on a closed mesh, the winding
/// number where it decides, None otherwise).
pub fn sample_sets<L>(
    l: &Labelled<L>,
    params: &Params,
    shape_id: &str,
) -> (Vec<samples::SampleSet>, Option<OccupancyMethod>) {
    if params.samples.is_empty() {
        return (Vec::new(), None);
    }
    let (positions, triangles) = (&l.normalised.positions, &l.normalised.triangles);
    let drawn = || -> Vec<_> {
        params
            .samples
            .iter()
            .map(|spec| samples::positions(shape_id, spec, positions, triangles))
            .collect()
    };
    let (bvh, (occupancy, drawn)) = rayon::join(
        || ClosestBvh::build(positions, triangles),
        || rayon::join(|| InsideTest::build(positions, triangles), drawn),
    );
    let surface = Surface {
        positions,
        triangles,
        normals: &l.normals,
        bvh: Some(&bvh),
        solids: Some(&l.solids),
    };
    let field = QueryField::new(&l.tree, &surface, params.closest);
    let m = Measure {
        positions,
        triangles,
        field: &field,
        bvh: &bvh,
        occupancy: occupancy.as_ref(),
    };
    let sets = params
        .samples
        .iter()
        .zip(drawn)
        .map(|(spec, (points, sigma))| samples::measure_set(spec, points, sigma, &m))
        .collect();
    (sets, occupancy.as_ref().map(InsideTest::method))
}

/// The warnings a shape gets when the normalisation leaves part or all of it outside the
/// cube: vertices outside the box (cut off), and no surface cell at all (kept only with
/// `allow_empty`).
pub(crate) fn box_warnings<L>(l: &Labelled<L>, params: &Params) -> Vec<String> {
    let n = &l.normalised;
    if n.vertices_outside == 0 && !l.tree.surface.is_empty() {
        return Vec::new();
    }
    let region = cube_in_source(&params.normalisation, &n.transform);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &n.positions {
        let q = n.transform.invert(*p).to_array();
        for a in 0..3 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    let bounds = bounds_text(lo, hi);
    let mut out = Vec::new();
    if n.vertices_outside > 0 {
        out.push(format!(
            "{} of {} vertices lie outside {region} and are cut off by the cube; the shape's bounds are {bounds} (source units)",
            n.vertices_outside,
            n.positions.len()
        ));
    }
    if l.tree.surface.is_empty() {
        out.push(format!(
            "no surface cell: the shape lies outside {region} (its bounds are {bounds}, source units) and every corner is null; kept by allow_empty"
        ));
    }
    out
}

/// The part of source space that `mode` maps onto the cube `[-0.5, 0.5]^3`, in words.
fn cube_in_source(
    mode: &crate::mesh::normalise::Normalisation,
    t: &normalise::Transform,
) -> String {
    use crate::mesh::normalise::Normalisation;
    let lo = t.invert(glam::DVec3::splat(-0.5)).to_array();
    let hi = t.invert(glam::DVec3::splat(0.5)).to_array();
    let cube = bounds_text(lo, hi);
    match *mode {
        Normalisation::Box { min, max } => {
            let given = bounds_text(min, max);
            if given == cube {
                format!("the box {given}")
            } else {
                format!("the box {given} (padded to the cube {cube})")
            }
        }
        Normalisation::Fit { margin } => format!("the cube {cube} (fitted, margin {margin})"),
    }
}

/// [`crate::mesh::Mesh::bounds`] (zero for a mesh without faces), in parallel: a minimum and
/// a maximum do not depend on the order they are taken in.
fn bounds(mesh: &crate::mesh::Mesh) -> ([f64; 3], [f64; 3]) {
    use rayon::prelude::*;
    if mesh.triangles.is_empty() {
        return Default::default();
    }
    let p = &mesh.positions;
    mesh.triangles
        .par_iter()
        .fold(
            || ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
            |(mut lo, mut hi), t| {
                for &v in t {
                    for a in 0..3 {
                        lo[a] = lo[a].min(p[v as usize][a] as f64);
                        hi[a] = hi[a].max(p[v as usize][a] as f64);
                    }
                }
                (lo, hi)
            },
        )
        .reduce(
            || ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
            |(a, b), (c, d)| {
                (
                    std::array::from_fn(|k| a[k].min(c[k])),
                    std::array::from_fn(|k| b[k].max(d[k])),
                )
            },
        )
}

/// `[x, y, z]..[x, y, z]` with at most six decimals.
fn bounds_text(lo: [f64; 3], hi: [f64; 3]) -> String {
    let num = |x: f64| {
        let s = format!("{x:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_string()
        } else {
            s.to_string()
        }
    };
    let p = |v: [f64; 3]| format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]));
    format!("{}..{}", p(lo), p(hi))
}
