//! What the writer receives and keeps for one shape (its metadata row and labelled corners, or
//! its failure) and the counters of a rank.

use super::tables::TableRows;
use crate::field::label::{Labels, PlaneLabeller, Planes};
use crate::mesh::clean::CleanStats;
use crate::mesh::normalise::Transform;
use crate::orient::OrientStats;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// Seconds spent in each stage of one shape.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimes {
    /// Reading and parsing the source.
    pub load: f64,
    /// Welding and dropping faces.
    pub clean: f64,
    /// Re-orienting faces by visibility.
    pub orient: f64,
    /// Mapping into the cube and computing pseudo-normals.
    pub normalise: f64,
    /// Building the octree.
    pub octree: f64,
    /// Labelling the corners.
    pub label: f64,
    /// Load to label, end to end (the samples stage included).
    pub total: f64,
    /// Surface point clouds and query samples (`--surface-points`, `--samples`); zero and
    /// left out of the JSON without them.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub samples: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_zero_count(x: &u64) -> bool {
    *x == 0
}

impl StageTimes {
    /// Adds `other` stage by stage.
    pub fn add(&mut self, other: &StageTimes) {
        self.load += other.load;
        self.clean += other.clean;
        self.orient += other.orient;
        self.normalise += other.normalise;
        self.octree += other.octree;
        self.label += other.label;
        self.total += other.total;
        self.samples += other.samples;
    }
}

/// The shapes-table row of one shape, before the writer adds where its rows went.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShapeRecord {
    /// Shape id, unique in the dataset.
    pub shape_id: String,
    /// Where it came from (path, or `demo:NAME`).
    pub source: String,
    /// Dataset layout it was read from (`files`, `demo`, ...).
    pub dataset: String,
    /// Category, when the layout has one.
    pub category: Option<String>,
    /// Octree depth.
    pub depth: u8,
    /// Source-to-cube transform.
    pub transform: Transform,
    /// Corners per label: inside, outside, null.
    pub counts: [u64; 3],
    /// Surface cells of the octree.
    pub surface_cells: u64,
    /// Empty leaves of the octree.
    pub empty_leaves: u64,
    /// What cleaning did.
    pub clean: CleanStats,
    /// What orientation did.
    pub orient: OrientStats,
    /// Vertices outside the cube (fixed box only).
    pub vertices_outside_box: u64,
    /// Stage timings.
    pub times: StageTimes,
    /// SHA-256 of the source bytes (every file read, in order).
    pub source_sha256: String,
    /// Warnings (for example a missing material file).
    pub warnings: Vec<String>,
    /// How the samples' occupancy was decided: `parity` (closed mesh), `winding` (the
    /// winding number, `field::inside`), None without samples or when nothing decides it.
    pub occupancy_method: Option<&'static str>,
}

/// One processed shape.
#[derive(Debug)]
pub struct ShapeOutput {
    /// Its shapes-table row.
    pub record: ShapeRecord,
    /// Its labelled corners, as per-plane runs, or what labels them plane by plane.
    pub labels: Rows,
    /// Its rows of the per-shape tables the run writes (`surface`, `samples`), in any
    /// order; empty without them.
    pub tables: Vec<TableRows>,
}

/// The rows of a shape as the writer receives them: labelled, or to be labelled by the
/// writer a range of planes at a time within the shape's memory share (a shape whose rows
/// would not fit in memory at once).
#[derive(Debug)]
pub enum Rows {
    /// Every row, as per-plane runs.
    Planes(Planes),
    /// The labeller of a shape written plane by plane.
    Deferred(Box<Deferred>),
    /// Every row, already encoded into the points table's column chunks (by the worker,
    /// each range of planes while it labelled the next).
    Encoded {
        /// The chunks.
        chunks: Box<super::points::Encoded>,
        /// Rows per label: `[inside, outside, null]`.
        counts: [u64; 3],
    },
}

impl Rows {
    /// Rows held now, unencoded (none for a deferred shape or an encoded one).
    pub fn len(&self) -> usize {
        match self {
            Rows::Planes(p) => p.len(),
            Rows::Deferred(_) | Rows::Encoded { .. } => 0,
        }
    }

    /// True when no row is held now.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl From<Planes> for Rows {
    fn from(p: Planes) -> Self {
        Rows::Planes(p)
    }
}

impl From<Labels> for Rows {
    fn from(l: Labels) -> Self {
        Rows::Planes(l.into())
    }
}

/// A shape labelled plane by plane by the writer: its labeller, the bytes it holds
/// besides its rows, and the memory it may use.
#[derive(Debug)]
pub struct Deferred {
    /// The octree, its plane index and the surface.
    pub labeller: PlaneLabeller,
    /// Bytes held whatever the planes: mesh, normals, octree, plane index.
    pub fixed: u64,
    /// The memory the shape may use.
    pub limit: MemoryShare,
}

/// A shape's share of the run's memory bound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryShare {
    /// The run's bound (`--max-memory`).
    pub max_memory: u64,
    /// Shapes in flight that divide it.
    pub in_flight: usize,
}

impl MemoryShare {
    /// Bytes one shape may use: the bound divided among the shapes in flight.
    pub fn bytes(&self) -> u64 {
        self.max_memory / self.in_flight.max(1) as u64
    }
}

impl fmt::Display for MemoryShare {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "its share {} of --max-memory {} ({} shape{} in flight)",
            human_bytes(self.bytes()),
            human_bytes(self.max_memory),
            self.in_flight,
            if self.in_flight == 1 { "" } else { "s" }
        )
    }
}

/// A byte count with a decimal unit: `512 B`, `1.5 MB`, `2.00 GB`.
pub fn human_bytes(b: u64) -> String {
    let units = [(1e12, "TB"), (1e9, "GB"), (1e6, "MB"), (1e3, "kB")];
    for (scale, unit) in units {
        if b as f64 >= scale {
            return format!("{:.2} {unit}", b as f64 / scale);
        }
    }
    format!("{b} B")
}

/// The stage a shape failed in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Reading or parsing the source.
    Load,
    /// Cleaning the mesh.
    Clean,
    /// Mapping into the cube.
    Normalise,
    /// Building the octree.
    Octree,
    /// Labelling corners.
    Label,
    /// Writing the shape's rows.
    Write,
    /// Rendering its views.
    Views,
    /// An internal error (a bug): the shape's processing panicked.
    Internal,
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Stage::Load => "load",
            Stage::Clean => "clean",
            Stage::Normalise => "normalise",
            Stage::Octree => "octree",
            Stage::Label => "label",
            Stage::Write => "write",
            Stage::Views => "views",
            Stage::Internal => "internal",
        };
        f.write_str(s)
    }
}

/// A shape that could not be processed: one line of the failure list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeFailure {
    /// The shape id.
    pub shape_id: String,
    /// Its source (file path or `demo:NAME`).
    pub source: String,
    /// The stage that failed.
    pub stage: Stage,
    /// What went wrong, for a person.
    pub error: String,
}

impl fmt::Display for ShapeFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} [{}]: {}", self.shape_id, self.stage, self.error)
    }
}

/// Counters and timings of one rank (`stats/RRRRR.json`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RankStats {
    /// Rank.
    pub rank: u32,
    /// World size.
    pub world: u32,
    /// Generator name and version.
    pub generator: String,
    /// Hash of the parameters.
    pub params_hash: String,
    /// Shapes assigned to the rank.
    pub shapes_planned: u64,
    /// Shapes written by this run.
    pub shapes_done: u64,
    /// Shapes that failed in this run.
    pub shapes_failed: u64,
    /// Shapes of this run labelled and written plane by plane, their rows too many for
    /// their share of `--max-memory` at once; left out of the JSON when none.
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub shapes_plane_by_plane: u64,
    /// Shapes skipped because an earlier run committed them.
    pub shapes_skipped: u64,
    /// Rows written by this run.
    pub points: u64,
    /// Rows per label written by this run: inside, outside, null.
    pub counts: [u64; 3],
    /// Seconds per stage, summed over the shapes of this run.
    pub stage_seconds: StageTimes,
    /// Seconds spent writing, summed.
    pub write_seconds: f64,
    /// Wall-clock seconds of the run.
    pub wall_seconds: f64,
    /// Rows per wall-clock second.
    pub points_per_second: f64,
    /// Worker threads.
    pub threads: usize,
    /// Shapes written by this run with vertices outside the box (cut off by the cube).
    #[serde(default)]
    pub shapes_outside_box: u64,
    /// The vertices outside the box of those shapes, summed.
    #[serde(default)]
    pub vertices_outside_box: u64,
    /// Shapes written by this run with no surface cell (every corner null), kept because
    /// `allow_empty` was set.
    #[serde(default)]
    pub shapes_empty: u64,
    /// Rows written by this run to each per-shape table (`surface`, `samples`); left out
    /// of the JSON when there are none.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub table_rows: BTreeMap<String, u64>,
}

impl RankStats {
    /// Counts a written shape's rows of the per-shape tables.
    pub fn count_tables(&mut self, tables: &[TableRows]) {
        for t in tables {
            *self.table_rows.entry(t.table.to_string()).or_default() += t.batch.num_rows() as u64;
        }
    }

    /// Counts a written shape's vertices outside the box and whether it is empty.
    pub fn count_box(&mut self, r: &ShapeRecord) {
        if r.vertices_outside_box > 0 {
            self.shapes_outside_box += 1;
            self.vertices_outside_box += r.vertices_outside_box;
        }
        if r.surface_cells == 0 {
            self.shapes_empty += 1;
        }
    }
}
