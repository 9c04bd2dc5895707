//! The row-affecting parameters of a run, and their hash.

use crate::dataset::digest::sha256_hex;
use crate::dataset::schema::LABEL_SEMANTICS;
use crate::field::label::Closest;
use crate::field::samples::SampleSpec;
use crate::mesh::normalise::Normalisation;
use crate::orient::OrientParams;
use crate::views::ViewParams;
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
    /// Sizes of the surface point clouds written to `surface/` (sorted, distinct); none by
    /// default. Left out of the JSON when empty, like every parameter added later, so the
    /// hash of runs without it is unchanged.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub surface_points: Vec<u32>,
    /// Query point sets written to `samples/`, in the order given; none by default.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub samples: Vec<SampleSpec>,
    /// Rendered views written to `views/`; none by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub views: Option<ViewParams>,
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
            surface_points: Vec::new(),
            samples: Vec::new(),
            views: None,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_added_later_leave_earlier_hashes_alone() {
        let p = Params::default();
        let json = p.to_json();
        for key in ["surface_points", "samples", "allow_empty", "views"] {
            assert!(!json.contains(&format!("\"{key}\":")), "{key} in {json}");
        }
        let with = Params {
            surface_points: vec![300, 3000],
            samples: vec!["uniform:8".parse().unwrap()],
            ..Params::default()
        };
        assert_ne!(with.hash(), p.hash());
        let back: Params = serde_json::from_str(&with.to_json()).unwrap();
        assert_eq!(back, with);
        let old: Params = serde_json::from_str(&json).unwrap();
        assert_eq!(old, p);
    }
}
