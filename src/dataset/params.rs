//! The row-affecting parameters of a run, and their hash.

use crate::dataset::schema::LABEL_SEMANTICS;
use crate::dataset::write::hashing::sha256_hex;
use crate::field::label::Closest;
use crate::mesh::normalise::Normalisation;
use crate::orient::OrientParams;
use serde::{Deserialize, Serialize};

/// Everything that changes the rows a shape produces. Two runs with equal `Params`
/// write equal rows for equal inputs; the hash of its canonical JSON is stored in every
/// shard and in the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Octree depth `D` (`(2^D)^3` finest cells).
    pub depth: u8,
    /// Face re-orientation before labelling.
    pub orientation: OrientParams,
    /// Source-to-cube mapping.
    pub normalisation: Normalisation,
    /// Where closest points are searched.
    pub closest: Closest,
    /// Whether the `x`, `y`, `z` columns are written.
    pub xyz: bool,
    /// Label semantics version.
    pub label_semantics: String,
    /// Whether a shape with no surface cell (no triangle in the cube: every corner null,
    /// e.g. a fixed box that misses it) is kept, with a warning, instead of failing. It
    /// decides which shapes have rows, so it is recorded with the rest; left out of the
    /// JSON when false, so that the hash of every earlier run's parameters is unchanged.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub allow_empty: bool,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            depth: 8,
            orientation: OrientParams::default(),
            normalisation: Normalisation::default(),
            closest: Closest::Local,
            xyz: false,
            label_semantics: LABEL_SEMANTICS.to_string(),
            allow_empty: false,
        }
    }
}

impl Params {
    /// Canonical JSON (field order as declared).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("params serialise")
    }

    /// SHA-256 of [`Params::to_json`], hex.
    pub fn hash(&self) -> String {
        sha256_hex(self.to_json().as_bytes())
    }
}
