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
//! the triangle the closest point was found on. A sum counts as cancelled when its length
//! is at most [`CANCELLED`] times the summed lengths of its terms: rounding leaves a
//! residue of about `1e-16` of them where the exact sum is zero, and normalising that
//! residue would give an arbitrary direction.

use crate::geometry::Feature;
use crate::geometry::vertices;
use glam::DVec3;
use rayon::prelude::*;

/// A normal sum whose length is at most this fraction of the summed lengths of its terms
/// has cancelled (its terms point in opposite directions up to rounding): far above the
/// rounding residue (about `1e-16`), far below any real fold (two faces at `1e-12` rad).
pub const CANCELLED: f64 = 1e-12;

/// The unit direction of `sum`, or zero when it has cancelled: `|sum| <= CANCELLED * mag`,
/// with `mag` the summed lengths of its terms.
#[inline]
fn direction(sum: DVec3, mag: f64) -> DVec3 {
    if sum.length() <= CANCELLED * mag {
        DVec3::ZERO
    } else {
        sum.normalize_or_zero()
    }
}

/// Pseudo-normals of one mesh.
#[derive(Clone, Debug, Default)]
pub struct PseudoNormals {
    /// Unit normal per triangle (zero for a degenerate triangle).
    pub face: Vec<DVec3>,
    /// Per triangle, how the pseudo-normal of its edges 0, 1, 2 is found (edge `e` runs
    /// from corner `e` to corner `(e + 1) % 3`): [`PseudoNormals::edge`] reads it.
    edges: Vec<[EdgeRecord; 3]>,
    /// The pseudo-normals of the edges shared by three faces or more (non-manifold), which
    /// cannot be summed on the fly from one other face.
    shared: Vec<DVec3>,
    /// Per vertex, the angle-weighted pseudo-normal.
    pub vertex: Vec<DVec3>,
}

/// How the pseudo-normal of one edge of a triangle is found, in 4 bytes instead of the 24
/// of the normal itself: the normal of a manifold edge is summed on the fly from the two
/// face normals, in the order the full table summed them (lower triangle slot first), so it
/// is bit-identical to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EdgeRecord(u32);

impl EdgeRecord {
    /// A boundary edge: used by this face alone.
    const BOUNDARY: u32 = u32::MAX;
    /// Set on an index into [`PseudoNormals::shared`].
    const SHARED: u32 = 1 << 31;

    /// The edge is shared with the face slot `other` (`3 * triangle + edge`) and no other.
    fn manifold(other: u32) -> Self {
        debug_assert!(other < Self::SHARED);
        Self(other)
    }

    /// The edge's normal is `shared[index]`.
    fn shared(index: u32) -> Self {
        debug_assert!(index < Self::SHARED);
        Self(index | Self::SHARED)
    }
}

impl PseudoNormals {
    /// Computes every pseudo-normal of the mesh `(positions, triangles)`.
    pub fn compute(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let face: Vec<DVec3> = triangles
            .par_iter()
            .map(|t| {
                let [a, b, c] = vertices(positions, *t);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();

        // Vertex normals: angle-weighted sums, added in triangle order (so the bits do not
        // depend on the thread count); the angles of a block are computed in parallel.
        let mut vertex = vec![DVec3::ZERO; positions.len()];
        let mut weight = vec![0.0; positions.len()];
        const BLOCK: usize = 1 << 16;
        for (b, block) in triangles.chunks(BLOCK).enumerate() {
            let angles: Vec<[f64; 3]> = block
                .par_iter()
                .map(|t| {
                    let p = vertices(positions, *t);
                    std::array::from_fn(|k| {
                        let u = (p[(k + 1) % 3] - p[k]).normalize_or_zero();
                        let w = (p[(k + 2) % 3] - p[k]).normalize_or_zero();
                        u.dot(w).clamp(-1.0, 1.0).acos()
                    })
                })
                .collect();
            for ((t, n), a) in block.iter().zip(&face[b * BLOCK..]).zip(&angles) {
                let length = n.length();
                for k in 0..3 {
                    vertex[t[k] as usize] += *n * a[k];
                    weight[t[k] as usize] += a[k] * length;
                }
            }
        }
        vertex
            .par_iter_mut()
            .zip(&weight)
            .for_each(|(v, &m)| *v = direction(*v, m));

        let (edges, shared) = edge_records(triangles, &face, positions.len());
        Self {
            face,
            edges,
            shared,
            vertex,
        }
    }

    /// Pseudo-normals that are the face normals `face` everywhere: every edge and vertex
    /// pseudo-normal (of `vertices` vertices) is zero, so [`PseudoNormals::normal`] falls
    /// back to the face's normal (the sign rule of face normals only, for comparisons).
    pub fn faces_only(face: Vec<DVec3>, vertices: usize) -> Self {
        Self {
            edges: vec![[EdgeRecord::shared(0); 3]; face.len()],
            face,
            shared: vec![DVec3::ZERO],
            vertex: vec![DVec3::ZERO; vertices],
        }
    }

    /// The pseudo-normal of edge `e` (from corner `e` to corner `(e + 1) % 3`) of triangle
    /// `tri`: the normalised sum of the unit normals of every face using the edge, added in
    /// ascending face order; zero when the sum cancels.
    #[inline]
    pub fn edge(&self, tri: usize, e: usize) -> DVec3 {
        let r = self.edges[tri][e].0;
        if r == EdgeRecord::BOUNDARY {
            let n = self.face[tri];
            let (sum, mag) = (DVec3::ZERO + n, 0.0 + n.length());
            direction(sum, mag)
        } else if r & EdgeRecord::SHARED != 0 {
            self.shared[(r & !EdgeRecord::SHARED) as usize]
        } else {
            let (a, b) = (tri as u32 * 3 + e as u32, r);
            let (first, second) = if a < b { (a, b) } else { (b, a) };
            let (n1, n2) = (
                self.face[(first / 3) as usize],
                self.face[(second / 3) as usize],
            );
            let (sum, mag) = (DVec3::ZERO + n1 + n2, 0.0 + n1.length() + n2.length());
            direction(sum, mag)
        }
    }

    /// Bytes the pseudo-normals hold (their vectors' capacities).
    pub fn bytes(&self) -> u64 {
        (24 * (self.face.capacity() + self.shared.capacity() + self.vertex.capacity())
            + 12 * self.edges.capacity()) as u64
    }

    /// The pseudo-normal for a closest point on `feature` of triangle `tri` whose
    /// vertices are `corners`; the face normal when that pseudo-normal is zero.
    #[inline]
    pub fn normal(&self, tri: usize, corners: &[u32; 3], feature: Feature) -> DVec3 {
        let n = match feature {
            Feature::Face => return self.face[tri],
            Feature::Edge(e) => self.edge(tri, e as usize),
            Feature::Vertex(v) => self.vertex[corners[v as usize] as usize],
        };
        if n == DVec3::ZERO { self.face[tri] } else { n }
    }
}

/// The edge records of every triangle, and the normals of the edges of three faces or
/// more. Every face slot's undirected edge `(lower, upper)` is bucketed by its lower vertex
/// (a parallel counting sort) and each bucket sorted by `(upper, slot)`: the order a full
/// sort of the `(lower, upper, slot)` records gives, in linear time. The buckets are then
/// grouped by edge in that order, so the shared normals are numbered as a sort would.
fn edge_records(
    triangles: &[[u32; 3]],
    face: &[DVec3],
    vertices: usize,
) -> (Vec<[EdgeRecord; 3]>, Vec<DVec3>) {
    let (start, buckets) = edges_by_lower_vertex(triangles, vertices);
    let mut edges = vec![[EdgeRecord(EdgeRecord::BOUNDARY); 3]; triangles.len()];
    let mut shared = Vec::new();
    let mut set = |slot: u32, r: EdgeRecord| edges[(slot / 3) as usize][(slot % 3) as usize] = r;
    for w in start.windows(2) {
        let bucket = &buckets[w[0] as usize..w[1] as usize];
        for group in bucket.chunk_by(|a, b| a >> 32 == b >> 32) {
            let slot = |r: &u64| *r as u32;
            match group {
                [_] => {}
                [a, b] => {
                    set(slot(a), EdgeRecord::manifold(slot(b)));
                    set(slot(b), EdgeRecord::manifold(slot(a)));
                }
                _ => {
                    let (mut sum, mut mag) = (DVec3::ZERO, 0.0);
                    for r in group {
                        let n = face[(slot(r) / 3) as usize];
                        sum += n;
                        mag += n.length();
                    }
                    let index = EdgeRecord::shared(shared.len() as u32);
                    shared.push(direction(sum, mag));
                    for r in group {
                        set(slot(r), index);
                    }
                }
            }
        }
    }
    (edges, shared)
}

/// Every face slot's undirected edge, bucketed by its lower vertex: `start[v]..start[v + 1]`
/// of the second vector holds `upper << 32 | slot` for the edges whose lower vertex is `v`,
/// ascending (so by upper vertex, then slot).
fn edges_by_lower_vertex(triangles: &[[u32; 3]], vertices: usize) -> (Vec<u32>, Vec<u64>) {
    use std::sync::atomic::{AtomicU32, AtomicU64, Ordering::Relaxed};
    let edge = |t: &[u32; 3], e: usize| {
        let (a, b) = (t[e], t[(e + 1) % 3]);
        if a < b { (a, b) } else { (b, a) }
    };
    let count: Vec<AtomicU32> = (0..vertices).map(|_| AtomicU32::new(0)).collect();
    triangles.par_iter().for_each(|t| {
        for e in 0..3 {
            count[edge(t, e).0 as usize].fetch_add(1, Relaxed);
        }
    });
    let mut start = Vec::with_capacity(vertices + 1);
    let mut sum = 0u32;
    start.push(0);
    for c in &count {
        sum += c.load(Relaxed);
        start.push(sum);
    }
    // Cursors, reusing the counts: the order within a bucket is fixed by its sort below.
    count
        .par_iter()
        .zip(&start[..vertices])
        .for_each(|(c, &s)| c.store(s, Relaxed));
    let filled: Vec<AtomicU64> = (0..sum).map(|_| AtomicU64::new(0)).collect();
    triangles.par_iter().enumerate().for_each(|(ti, t)| {
        for e in 0..3 {
            let (lo, hi) = edge(t, e);
            let at = count[lo as usize].fetch_add(1, Relaxed);
            filled[at as usize].store((hi as u64) << 32 | (ti as u64 * 3 + e as u64), Relaxed);
        }
    });
    let mut buckets: Vec<u64> = filled.into_iter().map(AtomicU64::into_inner).collect();
    // Sort the buckets in parallel, a block of vertices at a time.
    const VERTICES: usize = 1 << 12;
    let mut blocks: Vec<&mut [u64]> = Vec::with_capacity(vertices.div_ceil(VERTICES));
    let mut rest = buckets.as_mut_slice();
    for b in (0..vertices).step_by(VERTICES) {
        let end = (b + VERTICES).min(vertices);
        let (block, tail) = rest.split_at_mut((start[end] - start[b]) as usize);
        blocks.push(block);
        rest = tail;
    }
    blocks.into_par_iter().enumerate().for_each(|(i, block)| {
        let first = i * VERTICES;
        let base = start[first];
        for v in first..(first + VERTICES).min(vertices) {
            block[(start[v] - base) as usize..(start[v + 1] - base) as usize].sort_unstable();
        }
    });
    (start, buckets)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The full per-triangle edge table the records replace: every edge's normal summed
    /// over its faces in ascending face-slot order (the code before the records).
    fn full_edge_table(triangles: &[[u32; 3]], face: &[DVec3]) -> Vec<[DVec3; 3]> {
        let mut records: Vec<(u32, u32, u32)> = Vec::new();
        for (ti, t) in triangles.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                records.push((a.min(b), a.max(b), ti as u32 * 3 + e as u32));
            }
        }
        records.sort_unstable();
        let mut edge = vec![[DVec3::ZERO; 3]; triangles.len()];
        let mut start = 0;
        while start < records.len() {
            let key = (records[start].0, records[start].1);
            let mut end = start;
            let (mut sum, mut mag) = (DVec3::ZERO, 0.0);
            while end < records.len() && (records[end].0, records[end].1) == key {
                let n = face[(records[end].2 / 3) as usize];
                sum += n;
                mag += n.length();
                end += 1;
            }
            let n = direction(sum, mag);
            for r in &records[start..end] {
                edge[(r.2 / 3) as usize][(r.2 % 3) as usize] = n;
            }
            start = end;
        }
        edge
    }

    /// The vertices and triangles of a triangulated OBJ fixture (`v` and `f` lines only).
    fn fixture(name: &str) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures")
            .join(name);
        let text = std::fs::read_to_string(&path).expect("fixture");
        let (mut p, mut t) = (Vec::new(), Vec::new());
        for line in text.lines() {
            let mut w = line.split_whitespace();
            match w.next() {
                Some("v") => {
                    let c: Vec<f64> = w.take(3).map(|x| x.parse().expect("number")).collect();
                    p.push(DVec3::new(c[0], c[1], c[2]));
                }
                Some("f") => {
                    let v: Vec<u32> = w
                        .map(|x| x.split('/').next().unwrap().parse::<u32>().unwrap() - 1)
                        .collect();
                    // A fan over polygons, as the loader triangulates them.
                    for k in 1..v.len() - 1 {
                        t.push([v[0], v[k], v[k + 1]]);
                    }
                }
                _ => {}
            }
        }
        (p, t)
    }

    #[test]
    fn edge_records_give_the_full_tables_normals_bit_for_bit() {
        let mut meshes: Vec<(String, Vec<DVec3>, Vec<[u32; 3]>)> = [
            "classic/spot_triangulated.obj",
            "classic/blub_open.obj",
            "garments/cloth_z_up.obj",
            "garments/makehuman/female_casualsuit01.obj",
        ]
        .iter()
        .map(|n| {
            let (p, t) = fixture(n);
            (n.to_string(), p, t)
        })
        .collect();
        // Non-manifold edges (three and four faces on edge 0-1), a repeated face, opposite
        // twins that cancel, and a degenerate face.
        let p = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::Y,
            DVec3::Z,
            DVec3::new(0.3, -1.0, 0.2),
            DVec3::new(0.5, 0.0, 0.0),
        ];
        let t = vec![
            [0, 1, 2],
            [1, 0, 3],
            [0, 1, 4],
            [1, 0, 2],
            [2, 3, 4],
            [3, 2, 4],
            [0, 5, 1],
            [2, 3, 4],
        ];
        meshes.push(("hand-made".to_string(), p, t));
        let mut kinds = [0usize; 3];
        for (name, p, t) in &meshes {
            let pn = PseudoNormals::compute(p, t);
            let want = full_edge_table(t, &pn.face);
            for (ti, w) in want.iter().enumerate() {
                for (e, want) in w.iter().enumerate() {
                    let got = pn.edge(ti, e);
                    let bits = |v: DVec3| v.to_array().map(f64::to_bits);
                    assert_eq!(bits(got), bits(*want), "{name}: triangle {ti} edge {e}");
                    let r = pn.edges[ti][e].0;
                    kinds[if r == EdgeRecord::BOUNDARY {
                        0
                    } else if r & EdgeRecord::SHARED != 0 {
                        1
                    } else {
                        2
                    }] += 1;
                }
            }
        }
        assert!(
            kinds.iter().all(|&k| k > 0),
            "every kind of record: {kinds:?}"
        );
    }

    #[test]
    fn faces_only_falls_back_to_the_face_normal_everywhere() {
        let (p, t) = fixture("classic/spot_triangulated.obj");
        let full = PseudoNormals::compute(&p, &t);
        let only = PseudoNormals::faces_only(full.face.clone(), p.len());
        for (ti, tri) in t.iter().enumerate().step_by(7) {
            for f in [
                Feature::Face,
                Feature::Edge(ti as u8 % 3),
                Feature::Vertex((ti as u8 + 1) % 3),
            ] {
                assert_eq!(only.normal(ti, tri, f), full.face[ti]);
            }
        }
    }

    #[test]
    fn cube_corner_pseudo_normal_points_outward_diagonally() {
        // Unit cube, outward winding.
        let p: Vec<DVec3> = (0..8)
            .map(|i| crate::geometry::box_corner(i, DVec3::ZERO, DVec3::ONE))
            .collect();
        let tris = crate::geometry::box_triangles().to_vec();
        let pn = PseudoNormals::compute(&p, &tris);
        let expect = DVec3::new(1.0, 1.0, 1.0).normalize();
        assert!((pn.vertex[7] - expect).length() < 1e-12, "{}", pn.vertex[7]);
        assert!((pn.vertex[0] + expect).length() < 1e-12, "{}", pn.vertex[0]);
        // Every edge normal has positive dot with its face normal; diagonal edges equal
        // the face normal.
        for (t, n) in pn.face.iter().enumerate() {
            for e in 0..3 {
                assert!(pn.edge(t, e).dot(*n) > 0.5);
            }
        }
    }

    #[test]
    fn a_rounding_residue_counts_as_cancelled() {
        // Two coincident faces of opposite winding, given from different first vertices:
        // their unit normals cancel only up to rounding (issue 21's mesh, mapped as
        // `--box=-0.66,-0.79,-0.66,0.93,0.8,0.93` maps it).
        let (lo, hi) = (DVec3::new(-0.66, -0.79, -0.66), DVec3::new(0.93, 0.8, 0.93));
        let scale = 1.0 / (hi - lo).max_element();
        let offset = -(lo + hi) * 0.5 * scale;
        let p: Vec<DVec3> = [
            [0.75f32, 0.75, 0.25],
            [-0.5, 0.5, -0.5],
            [0.75, -0.75, 0.75],
        ]
        .iter()
        .map(|v| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64) * scale + offset)
        .collect();
        let pn = PseudoNormals::compute(&p, &[[1, 2, 0], [2, 1, 0]]);
        // Without the threshold, some sum would be a residue normalised to a unit vector.
        let angle = |t: [usize; 3], k: usize| {
            let u = (p[t[(k + 1) % 3]] - p[t[k]]).normalize();
            let w = (p[t[(k + 2) % 3]] - p[t[k]]).normalize();
            u.dot(w).clamp(-1.0, 1.0).acos()
        };
        let residues = [
            pn.face[0] + pn.face[1],
            pn.face[0] * angle([1, 2, 0], 0) + pn.face[1] * angle([2, 1, 0], 1),
            pn.face[0] * angle([1, 2, 0], 1) + pn.face[1] * angle([2, 1, 0], 0),
            pn.face[0] * angle([1, 2, 0], 2) + pn.face[1] * angle([2, 1, 0], 2),
        ];
        assert!(
            residues
                .iter()
                .any(|r| *r != DVec3::ZERO && r.length() < 1e-14),
            "the test needs a rounding residue: {residues:?}"
        );
        for e in 0..3 {
            assert_eq!(pn.edge(0, e), DVec3::ZERO);
            assert_eq!(pn.normal(0, &[1, 2, 0], Feature::Edge(e as u8)), pn.face[0]);
        }
        for v in 0..3 {
            assert_eq!(pn.vertex[v], DVec3::ZERO);
        }
        // A real fold, however sharp in practice, keeps its direction.
        let q = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 1e-6),
        ];
        let fold = PseudoNormals::compute(&q, &[[0, 1, 2], [1, 0, 3]]);
        assert!(fold.edge(0, 0).length() > 0.99);
    }

    #[test]
    fn boundary_edge_takes_its_face_normal_and_cancelling_falls_back() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y];
        let pn = PseudoNormals::compute(&p, &[[0, 1, 2]]);
        assert_eq!(pn.edge(0, 0), DVec3::Z);
        let both = PseudoNormals::compute(&p, &[[0, 1, 2], [0, 2, 1]]);
        assert_eq!(both.edge(0, 0), DVec3::ZERO);
        assert_eq!(both.normal(0, &[0, 1, 2], Feature::Edge(0)), DVec3::Z);
        assert_eq!(both.normal(1, &[0, 2, 1], Feature::Edge(0)), -DVec3::Z);
    }
}
