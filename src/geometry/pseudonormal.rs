//! Angle-weighted pseudo-normals (Bærentzen and Aanæs) of faces, edges and vertices.
//!
//! The sign of a signed distance is taken from the pseudo-normal of the feature the
//! closest point lies on:
//! - face: the unit face normal (right-handed winding);
//! - edge: the normalised sum of the unit normals of every face that uses the edge.
//!   A manifold edge has two such faces; a boundary edge has one, so its pseudo-normal is
//!   that face's normal; a non-manifold edge sums all of its faces;
//! - vertex: the normalised sum of the unit normals of its faces, each weighted by the
//!   face's interior angle at the vertex.
//!
//! When a sum cancels (for instance two coincident faces of opposite winding), the
//! pseudo-normal is zero and [`PseudoNormals::normal`] falls back to the face normal of
//! the triangle the closest point was found on.

use crate::geometry::Feature;
use glam::DVec3;

/// Pseudo-normals of one mesh.
#[derive(Clone, Debug, Default)]
pub struct PseudoNormals {
    /// Unit normal per triangle (zero for a degenerate triangle).
    pub face: Vec<DVec3>,
    /// Per triangle, the pseudo-normal of its edges 0, 1, 2 (edge `e` runs from corner
    /// `e` to corner `(e + 1) % 3`).
    pub edge: Vec<[DVec3; 3]>,
    /// Per vertex, the angle-weighted pseudo-normal.
    pub vertex: Vec<DVec3>,
}

impl PseudoNormals {
    /// Computes every pseudo-normal of the mesh `(positions, triangles)`.
    pub fn compute(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let face: Vec<DVec3> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| positions[v as usize]);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();

        // Vertex normals: angle-weighted sums.
        let mut vertex = vec![DVec3::ZERO; positions.len()];
        for (t, n) in triangles.iter().zip(&face) {
            let p = t.map(|v| positions[v as usize]);
            for k in 0..3 {
                let u = (p[(k + 1) % 3] - p[k]).normalize_or_zero();
                let w = (p[(k + 2) % 3] - p[k]).normalize_or_zero();
                let angle = u.dot(w).clamp(-1.0, 1.0).acos();
                vertex[t[k] as usize] += *n * angle;
            }
        }
        for v in &mut vertex {
            *v = v.normalize_or_zero();
        }

        // Edge normals: group the (undirected edge, triangle, slot) records.
        let mut records: Vec<(u32, u32, u32)> = Vec::with_capacity(triangles.len() * 3);
        for (ti, t) in triangles.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                records.push((lo, hi, (ti as u32) * 3 + e as u32));
            }
        }
        records.sort_unstable();
        let mut edge = vec![[DVec3::ZERO; 3]; triangles.len()];
        let mut start = 0;
        while start < records.len() {
            let key = (records[start].0, records[start].1);
            let mut end = start;
            let mut sum = DVec3::ZERO;
            while end < records.len() && (records[end].0, records[end].1) == key {
                sum += face[(records[end].2 / 3) as usize];
                end += 1;
            }
            let n = sum.normalize_or_zero();
            for r in &records[start..end] {
                edge[(r.2 / 3) as usize][(r.2 % 3) as usize] = n;
            }
            start = end;
        }
        Self { face, edge, vertex }
    }

    /// The pseudo-normal for a closest point on `feature` of triangle `tri` whose
    /// vertices are `corners`; the face normal when that pseudo-normal is zero.
    #[inline]
    pub fn normal(&self, tri: usize, corners: &[u32; 3], feature: Feature) -> DVec3 {
        let n = match feature {
            Feature::Face => return self.face[tri],
            Feature::Edge(e) => self.edge[tri][e as usize],
            Feature::Vertex(v) => self.vertex[corners[v as usize] as usize],
        };
        if n == DVec3::ZERO { self.face[tri] } else { n }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cube_corner_pseudo_normal_points_outward_diagonally() {
        // Unit cube, outward winding.
        let p: Vec<DVec3> = (0..8)
            .map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut tris = Vec::new();
        for q in quads {
            tris.push([q[0], q[1], q[2]]);
            tris.push([q[0], q[2], q[3]]);
        }
        let pn = PseudoNormals::compute(&p, &tris);
        let expect = DVec3::new(1.0, 1.0, 1.0).normalize();
        assert!((pn.vertex[7] - expect).length() < 1e-12, "{}", pn.vertex[7]);
        assert!((pn.vertex[0] + expect).length() < 1e-12, "{}", pn.vertex[0]);
        // Every edge normal has positive dot with its face normal; diagonal edges equal
        // the face normal.
        for (t, n) in pn.face.iter().enumerate() {
            for e in 0..3 {
                assert!(pn.edge[t][e].dot(*n) > 0.5);
            }
        }
    }

    #[test]
    fn boundary_edge_takes_its_face_normal_and_cancelling_falls_back() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y];
        let pn = PseudoNormals::compute(&p, &[[0, 1, 2]]);
        assert_eq!(pn.edge[0][0], DVec3::Z);
        let both = PseudoNormals::compute(&p, &[[0, 1, 2], [0, 2, 1]]);
        assert_eq!(both.edge[0][0], DVec3::ZERO);
        assert_eq!(both.normal(0, &[0, 1, 2], Feature::Edge(0)), DVec3::Z);
        assert_eq!(both.normal(1, &[0, 2, 1], Feature::Edge(0)), -DVec3::Z);
    }
}
