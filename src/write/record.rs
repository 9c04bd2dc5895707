//! What the writer receives for one shape: its metadata row and its labelled corners.

use crate::clean::CleanStats;
use crate::label::Planes;
use crate::normalise::Transform;
use crate::orient::OrientStats;
use serde::{Deserialize, Serialize};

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
    /// Load to label, end to end.
    pub total: f64,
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
}

/// One processed shape.
#[derive(Clone, Debug)]
pub struct ShapeOutput {
    /// Its shapes-table row.
    pub record: ShapeRecord,
    /// Its labelled corners, as per-plane runs.
    pub labels: Planes,
}
