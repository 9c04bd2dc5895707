//! Occupancy (inside or outside) for closed shapes: when a shape counts as closed, and a
//! ray-parity inside test with exact tie-breaking and a vote of three rays.
//!
//! **Closed**: every undirected edge of the cleaned mesh is used by an even number of
//! triangles (two for a manifold edge; four or more where sheets meet along an edge). That
//! is exactly the condition under which the parity of a ray's crossings does not depend on
//! the ray (the surface is a cycle mod 2), so "inside" is well defined, with or without
//! self-intersections, and whatever the winding: an inner shell is a cavity, as in the
//! occupancy of OccNet and IF-Net (ray parity). An edge used once (a boundary) or three
//! times makes the shape open, and its occupancy null.
//!
//! **Inside**: a point is inside iff a ray from it crosses the surface an odd number of
//! times. Rays run along `+z`, `+x` and `+y`; each one's parity is computed in `f64` with
//! a consistent tie rule, and the majority of the three is the answer. Tie rule: the
//! ray's foot `p` is tested against each projected edge with the edge's endpoints in a
//! fixed order (lower vertex index first), so the two triangles of an edge evaluate the
//! same expression and agree; an exact zero is decided by simulation of simplicity (`p`
//! moved by `(ε, ε²)` in the projection plane). A ray through an edge or a vertex of the
//! mesh is therefore counted once, never twice or not at all. The vote covers what
//! rounding near a vertex could still get wrong on one ray. A point on the surface itself
//! counts the triangles strictly beyond it.
//!
//! Rays are traversed over an obvhs BVH whose `f32` boxes are rounded outwards from the
//! `f64` triangles, so no crossing is ever pruned by rounding.

use glam::DVec3;
use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{Bvh2, builder::build_bvh2},
};
use std::time::Duration;

/// True when every undirected edge of `triangles` is used by an even number of triangles
/// (and there is at least one triangle): the mesh bounds a volume (see the module docs).
pub fn is_closed(triangles: &[[u32; 3]]) -> bool {
    if triangles.is_empty() {
        return false;
    }
    let mut edges: Vec<u64> = Vec::with_capacity(triangles.len() * 3);
    for t in triangles {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            edges.push((lo as u64) << 32 | hi as u64);
        }
    }
    edges.sort_unstable();
    edges.chunk_by(|a, b| a == b).all(|run| run.len() % 2 == 0)
}

/// The inside test of one closed mesh.
pub struct Occupancy<'a> {
    positions: &'a [DVec3],
    triangles: &'a [[u32; 3]],
    bvh: Bvh2,
}

impl<'a> Occupancy<'a> {
    /// The inside test of `(positions, triangles)`, or None when the mesh is not closed
    /// ([`is_closed`]): open shapes have no occupancy.
    pub fn build(positions: &'a [DVec3], triangles: &'a [[u32; 3]]) -> Option<Self> {
        if !is_closed(triangles) {
            return None;
        }
        let boxes: Vec<Aabb> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| positions[v as usize]);
                let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
                let down = |x: f64| (x as f32).next_down();
                let up = |x: f64| (x as f32).next_up();
                Aabb::new(
                    glam::Vec3A::new(down(lo.x), down(lo.y), down(lo.z)),
                    glam::Vec3A::new(up(hi.x), up(hi.y), up(hi.z)),
                )
            })
            .collect();
        let mut t = Duration::ZERO;
        let bvh = build_bvh2(&boxes, BvhBuildParams::fast_build(), &mut t);
        Some(Self {
            positions,
            triangles,
            bvh,
        })
    }

    /// Whether `p` is inside: the majority of the parities along `+z`, `+x` and `+y`.
    pub fn inside(&self, p: DVec3) -> bool {
        let mut stack = Vec::with_capacity(64);
        let odd = [2usize, 0, 1]
            .into_iter()
            .filter(|&a| self.crossings(p, a, &mut stack) % 2 == 1)
            .count();
        odd >= 2
    }

    /// How many times the ray from `p` along `+axis` (0 x, 1 y, 2 z) crosses the surface,
    /// with the tie rule of the module docs. `stack` is scratch space.
    pub fn crossings(&self, p: DVec3, axis: usize, stack: &mut Vec<u32>) -> u32 {
        let nodes = &self.bvh.nodes;
        if nodes.is_empty() {
            return 0;
        }
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let hits = |n: u32| {
            let b = nodes[n as usize].aabb();
            let (lo, hi) = (b.min.as_dvec3(), b.max.as_dvec3());
            lo[u] <= p[u] && p[u] <= hi[u] && lo[v] <= p[v] && p[v] <= hi[v] && hi[axis] > p[axis]
        };
        let mut count = 0;
        stack.clear();
        if hits(0) {
            stack.push(0);
        }
        while let Some(n) = stack.pop() {
            let node = &nodes[n as usize];
            if node.is_leaf() {
                for slot in node.first_index..node.first_index + node.prim_count {
                    let t = self.bvh.primitive_indices[slot as usize] as usize;
                    if self.crosses(t, p, axis) {
                        count += 1;
                    }
                }
                continue;
            }
            for c in [node.first_index, node.first_index + 1] {
                if hits(c) {
                    stack.push(c);
                }
            }
        }
        count
    }

    /// Whether the ray from `p` along `+axis` crosses triangle `t` strictly beyond `p`.
    #[inline]
    fn crosses(&self, t: usize, p: DVec3, axis: usize) -> bool {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let tri = self.triangles[t];
        let q = tri.map(|i| self.positions[i as usize]);
        if q[0][axis].max(q[1][axis]).max(q[2][axis]) <= p[axis] {
            return false;
        }
        // w[k]: the directed orientation of p against edge k (v_k -> v_k+1), which is the
        // barycentric weight of the opposite vertex v_k+2.
        let mut w = [0.0f64; 3];
        let mut sign = 0.0;
        for k in 0..3 {
            let (i0, i1) = (tri[k], tri[(k + 1) % 3]);
            let (lo, hi, flip) = if i0 < i1 {
                (i0, i1, 1.0)
            } else {
                (i1, i0, -1.0)
            };
            let (a, b) = (self.positions[lo as usize], self.positions[hi as usize]);
            let o = (b[u] - a[u]) * (p[v] - a[v]) - (b[v] - a[v]) * (p[u] - a[u]);
            let s = flip
                * if o != 0.0 {
                    o.signum()
                } else {
                    tie(a, b, u, v)
                };
            if s == 0.0 || (k > 0 && s != sign) {
                return false;
            }
            sign = s;
            w[k] = flip * o;
        }
        let total = w[0] + w[1] + w[2];
        let above = w[0] * (q[2][axis] - p[axis])
            + w[1] * (q[0][axis] - p[axis])
            + w[2] * (q[1][axis] - p[axis]);
        // The crossing's coordinate minus p's is above / total.
        total != 0.0 && above != 0.0 && (above > 0.0) == (total > 0.0)
    }
}

/// The sign of the orientation of `p + (ε, ε²)` against the edge `a -> b` when that of `p`
/// is exactly zero (simulation of simplicity); zero for an edge that projects to a point.
#[inline]
fn tie(a: DVec3, b: DVec3, u: usize, v: usize) -> f64 {
    let first = a[v] - b[v];
    if first != 0.0 {
        return first.signum();
    }
    let second = b[u] - a[u];
    if second != 0.0 { second.signum() } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed axis-aligned box as 12 triangles, outward winding.
    fn cube(lo: f64, hi: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let p: Vec<DVec3> = (0..8)
            .map(|i| {
                let c = |b: u32| if i >> b & 1 == 1 { hi } else { lo };
                DVec3::new(c(0), c(1), c(2))
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        (p, t)
    }

    #[test]
    fn rays_through_edges_and_vertices_count_once() {
        let (p, t) = cube(-0.25, 0.25);
        let occ = Occupancy::build(&p, &t).expect("a cube is closed");
        let mut stack = Vec::new();
        // Feet of z rays inside the square, two of them on the diagonal edge the top and
        // bottom faces are split along: one crossing from inside, two from below.
        for (x, y) in [(0.0, 0.0), (0.1, 0.1), (-0.1, 0.2)] {
            assert_eq!(occ.crossings(DVec3::new(x, y, 0.0), 2, &mut stack), 1);
            assert_eq!(occ.crossings(DVec3::new(x, y, -1.0), 2, &mut stack), 2);
        }
        // Feet on the outline (an edge or a vertex of the box): the ray grazes the side
        // faces and the tie rule counts the top and bottom faces both or neither.
        for (x, y) in [(0.25, 0.0), (0.25, 0.25), (-0.25, -0.25), (-0.25, 0.1)] {
            let below = occ.crossings(DVec3::new(x, y, -1.0), 2, &mut stack);
            assert!(below == 0 || below == 2, "({x}, {y}): {below} crossings");
        }
        assert!(occ.inside(DVec3::new(0.1, -0.2, 0.05)));
        assert!(!occ.inside(DVec3::new(0.3, 0.0, 0.0)));
        assert!(!occ.inside(DVec3::new(0.0, 0.0, 0.26)));
    }

    #[test]
    fn open_and_closed() {
        let (p, t) = cube(0.0, 1.0);
        assert!(is_closed(&t));
        assert!(!is_closed(&t[1..]));
        assert!(!is_closed(&[]));
        assert!(Occupancy::build(&p, &t[2..]).is_none());
        // Two boxes sharing nothing, one inside the other: the inner one is a cavity.
        let (mut p2, mut t2) = cube(-0.4, 0.4);
        let (pi, ti) = cube(-0.2, 0.2);
        let base = p2.len() as u32;
        p2.extend(pi);
        t2.extend(ti.iter().map(|t| t.map(|v| v + base)));
        let occ = Occupancy::build(&p2, &t2).unwrap();
        assert!(occ.inside(DVec3::new(0.3, 0.0, 0.0)));
        assert!(!occ.inside(DVec3::new(0.0, 0.05, 0.0)));
        assert!(!occ.inside(DVec3::new(0.5, 0.0, 0.0)));
    }
}
