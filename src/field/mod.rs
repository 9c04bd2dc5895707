//! The 3PSDF field and back: the adaptive [`octree`] over the cube, the corner [`label`]s
//! (inside, outside, null, signed distance), the [`lattice`] index of a shape's rows, and
//! [`marching`] cubes from labels back to a mesh; beyond the corners, labels at any
//! [`query`] point, [`occupancy`] of closed shapes and the [`inside`] test of any shape
//! (parity, or the winding number for soups and holed meshes), the point sets of the other
//! trainers and baselines ([`samples`]: surface clouds, uniform, random, near-surface), and
//! the closed parts ([`solids`]) that decide exact ties between solids and sheets.
//!
//! May use: [`geometry`](crate::geometry), [`mesh`](crate::mesh).

pub mod inside;
pub mod label;
pub mod lattice;
pub mod marching;
pub mod occupancy;
pub mod octree;
pub mod query;
pub mod samples;
pub mod solids;
