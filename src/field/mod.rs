//! The 3PSDF field and back: the adaptive [`octree`] over the cube, the corner [`label`]s
//! (inside, outside, null, signed distance), the [`lattice`] index of a shape's rows, and
//! [`marching`] cubes from labels back to a mesh.
//!
//! May use: [`geometry`](crate::geometry), [`mesh`](crate::mesh).

pub mod label;
pub mod lattice;
pub mod marching;
pub mod octree;
