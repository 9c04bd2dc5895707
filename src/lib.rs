//! gen-dataset: turns triangle meshes into 3PSDF training data (inside / outside / null
//! labels with signed distances at the corners of an adaptive octree), written as
//! sharded, zstd-compressed Parquet.
//!
//! Stages, one module each: [`source`] (what to process) → [`load`] → [`clean`] → [`orient`] →
//! [`normalise`] → [`octree`] → [`label`] → [`write`](mod@write), driven by [`run`] through
//! [`process`] one shape at a time.
//!
//! Distributed runs: [`plan`] (the shape list every rank agrees on), [`rank`] (who am I,
//! which shapes are mine), [`lock`] (one live worker per rank), [`status`], and
//! [`manifest::finalize_dataset`].

pub mod bvh;
pub mod clean;
pub mod config;
pub mod demo;
pub mod geometry;
pub mod label;
pub mod load;
pub mod lock;
pub mod manifest;
pub mod mesh;
pub mod normalise;
pub mod octree;
pub mod orient;
pub mod params;
pub mod plan;
pub mod procedural;
pub mod process;
pub mod progress;
pub mod pseudonormal;
pub mod rank;
pub mod read;
pub mod run;
pub mod schema;
pub mod source;
pub mod status;
pub mod write;
