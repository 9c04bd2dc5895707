//! Geometry: exact predicates and queries on triangles in `f64` (closest point, triangle-box
//! overlap), the BVHs over a mesh's triangles, and angle-weighted pseudo-normals.
//!
//! The lowest part: it imports no other part of the crate.

pub mod bvh;
pub mod exact;
pub mod point_triangle;
pub mod pseudonormal;
pub mod tri_box;

pub use point_triangle::{ExactDistance, Feature, certified_feature, closest_point_on_triangle};
pub use tri_box::{Aabb3, TriangleTest, triangle_overlaps_box};
