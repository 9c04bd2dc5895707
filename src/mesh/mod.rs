//! Meshes: the triangle mesh every stage passes along (positions, triangles, and what the
//! source says about each face: [`faces`]), and what is done to one before it is labelled:
//! [`load`] (OBJ, glTF/GLB, PLY), [`clean`], [`normalise`], [`topology`] counts, [`export`]
//! and [`procedural`] shapes, and area-weighted surface [`sample`]s.
//!
//! May use: [`geometry`](crate::geometry).

pub mod clean;
pub mod export;
pub mod faces;
pub mod load;
pub mod normalise;
pub mod procedural;
pub mod sample;
pub mod topology;

pub use faces::{FaceData, Material, TextureRef, corner_normal_sum};

/// An indexed triangle mesh in the coordinates of the stage that holds it.
///
/// Loaders produce it in source units; `normalise` maps it into the cube
/// `[-0.5, 0.5]^3`. Triangles index `positions`; winding is counter-clockwise
/// seen from the side the face normal points to.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Triangles as three indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
    /// What the source says about each face beyond its corners, face-parallel to
    /// `triangles`; every stage that drops, reorders or flips faces keeps it in step.
    pub faces: FaceData,
}

impl Mesh {
    /// Number of triangles.
    pub fn face_count(&self) -> usize {
        self.triangles.len()
    }

    /// Appends `other`, offsetting its indices.
    pub fn append(&mut self, other: &Mesh) {
        self.faces
            .append(self.triangles.len(), &other.faces, other.triangles.len());
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }

    /// Axis-aligned bounds of the vertices referenced by triangles, or `None`
    /// when there are no triangles.
    pub fn bounds(&self) -> Option<([f64; 3], [f64; 3])> {
        use rayon::prelude::*;
        if self.triangles.is_empty() {
            return None;
        }
        // Minima and maxima do not depend on the order they are taken in: in parallel.
        let empty = || ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        let join = |(lo, hi): ([f64; 3], [f64; 3]), (l, h): ([f64; 3], [f64; 3])| {
            (
                std::array::from_fn(|a| lo[a].min(l[a])),
                std::array::from_fn(|a| hi[a].max(h[a])),
            )
        };
        let bounds = self
            .triangles
            .par_chunks(1 << 14)
            .map(|chunk| {
                let (mut lo, mut hi) = empty();
                for &v in chunk.iter().flatten() {
                    let p = self.positions[v as usize];
                    for a in 0..3 {
                        lo[a] = lo[a].min(p[a] as f64);
                        hi[a] = hi[a].max(p[a] as f64);
                    }
                }
                (lo, hi)
            })
            .reduce(empty, join);
        Some(bounds)
    }

    /// Signed volume (positive for a closed mesh with outward winding).
    pub fn signed_volume(&self) -> f64 {
        let mut v = 0.0;
        for t in &self.triangles {
            let a = self.positions[t[0] as usize].map(f64::from);
            let b = self.positions[t[1] as usize].map(f64::from);
            let c = self.positions[t[2] as usize].map(f64::from);
            v += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]);
        }
        v / 6.0
    }
}
