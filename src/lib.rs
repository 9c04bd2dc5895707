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
//! Back from the data: [`check`] validates a dataset, [`marching`] meshes a shape's labels,
//! [`eval`] measures that mesh against the input ([`rebuild`]), [`preview`], [`render`] and
//! [`report`] draw pictures and an HTML page.

pub mod bvh;
pub mod check;
pub mod clean;
pub mod config;
pub mod dataset;
pub mod demo;
pub mod eval;
pub mod export;
pub mod geometry;
pub mod label;
pub mod lattice;
pub mod load;
pub mod lock;
pub mod manifest;
pub mod marching;
pub mod mesh;
pub mod normalise;
pub mod octree;
pub mod orient;
pub mod params;
pub mod picture;
pub mod plan;
pub mod preview;
pub mod procedural;
pub mod process;
pub mod progress;
pub mod pseudonormal;
pub mod rank;
pub mod read;
pub mod rebuild;
pub mod reconstruct;
pub mod render;
pub mod report;
pub mod run;
pub mod schema;
pub mod source;
pub mod status;
pub mod topology;
pub mod write;
