//! Exact geometric predicates and queries on triangles, in `f64`.

pub mod point_triangle;
pub mod tri_box;

pub use point_triangle::{Feature, closest_point_on_triangle};
pub use tri_box::{Aabb3, triangle_overlaps_box};
