//! gen-dataset: turns triangle meshes into 3PSDF training data (inside / outside / null
//! labels with signed distances at the corners of an adaptive octree), written as
//! sharded, zstd-compressed Parquet.
//!
//! A shape flows source → load → clean → orient → normalise → octree → label → write;
//! `docs/ARCHITECTURE.md` draws it. The parts, lowest first: a part imports only the parts
//! above it in this list (`tests/architecture.rs` checks it).

// Exact predicates, BVHs, pseudo-normals.
pub mod geometry;

// The mesh type, loaders, clean, normalise, topology, export, procedural shapes.
pub mod mesh;

// The 3PSDF field: octree, labels, the lattice of rows, marching cubes.
pub mod field;

// Visibility orientation of faces.
pub mod orient;

// Rendered views: cameras, the rasteriser, materials and textures, PNG maps.
pub mod views;

// A dataset on disk: schema, parameters, shards written and read, manifest, check.
pub mod dataset;

// Sources, one shape's processing, the rank driver, pipeline files, progress.
pub mod run;

// Plans, ranks, status and finalize of distributed runs.
pub mod distributed;

// Back from the data: reconstruct, eval, preview, report.
pub mod inspect;
