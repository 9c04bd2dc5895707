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
//! times. The ray runs along `+z`; its parity is computed in `f64` with a consistent tie
//! rule, and when one of its tests came within rounding of a tie (a value below `1e-12` of
//! the size of its terms), two more rays (`+x`, `+y`) are cast and the majority of the
//! three is the answer. Tie rule: the
//! ray's foot `p` is tested against each projected edge with the edge's endpoints in a
//! fixed order (lower vertex index first), so the two triangles of an edge evaluate the
//! same expression and agree; an exact zero is decided by simulation of simplicity (`p`
//! moved by `(ε, ε²)` in the projection plane). A ray through an edge or a vertex of the
//! mesh is therefore counted once, never twice or not at all. A ray whose tests were all
//! clear of ties has the parity exact arithmetic would give; the vote covers the rest. A
//! point on the surface itself counts the triangles strictly beyond it.
//!
//! Each axis has a uniform grid over the projection of the mesh's bounding box (the `x` and
//! `y` ones are built when a vote first needs them): a cell
//! lists every triangle whose projected bounding box meets it, and a ray tests only the
//! triangles of the cell its foot is in (cells are found by the same monotone rounding as
//! the triangles' ranges, so no triangle that could be crossed is missed). The grid has
//! about one cell per triangle, and is made coarser if large triangles would make its
//! lists longer than 16 entries per triangle in all.

use crate::geometry::vertices;
use glam::DVec3;
use rayon::prelude::*;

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
    edges.par_sort_unstable();
    edges.chunk_by(|a, b| a == b).all(|run| run.len() % 2 == 0)
}

/// The triangles of a mesh bucketed by their projection along one axis.
struct AxisGrid {
    /// The ray axis; `u`, `v` are the projected axes.
    axis: usize,
    u: usize,
    v: usize,
    /// Minimum of the projected bounding box.
    lo: [f64; 2],
    /// Cells per unit length.
    scale: [f64; 2],
    /// Cells per side.
    side: usize,
    /// `items[start[c]..start[c + 1]]` are the triangles of cell `c = cu + side * cv`.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl AxisGrid {
    fn build(positions: &[DVec3], triangles: &[[u32; 3]], axis: usize) -> Self {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let bounds: Vec<([f64; 2], [f64; 2])> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = vertices(positions, *t);
                let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
                ([lo[u], lo[v]], [hi[u], hi[v]])
            })
            .collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for (l, h) in &bounds {
            for d in 0..2 {
                lo[d] = lo[d].min(l[d]);
                hi[d] = hi[d].max(h[d]);
            }
        }
        let faces = triangles.len().max(1);
        let mut side = ((faces as f64).sqrt().ceil() as usize).clamp(1, 4096);
        loop {
            let g = Self::empty(axis, u, v, lo, hi, side);
            let total: usize = bounds
                .iter()
                .map(|(l, h)| {
                    let (a, b) = (g.cell(l[0], 0), g.cell(h[0], 0));
                    let (c, d) = (g.cell(l[1], 1), g.cell(h[1], 1));
                    (b - a + 1) * (d - c + 1)
                })
                .sum();
            if total <= 16 * faces + side * side || side == 1 {
                return g.fill(&bounds, total);
            }
            side /= 2;
        }
    }

    fn empty(axis: usize, u: usize, v: usize, lo: [f64; 2], hi: [f64; 2], side: usize) -> Self {
        let scale = [0, 1].map(|d| {
            let ext = hi[d] - lo[d];
            if ext > 0.0 { side as f64 / ext } else { 0.0 }
        });
        Self {
            axis,
            u,
            v,
            lo,
            scale,
            side,
            start: Vec::new(),
            items: Vec::new(),
        }
    }

    /// The cell index along projected dimension `d` of coordinate `x`, clamped to the grid.
    /// Monotone in `x`, which is all the lookups need.
    #[inline]
    fn cell(&self, x: f64, d: usize) -> usize {
        let c = ((x - self.lo[d]) * self.scale[d]).floor();
        if c > 0.0 {
            (c as usize).min(self.side - 1)
        } else {
            0
        }
    }

    fn fill(mut self, bounds: &[([f64; 2], [f64; 2])], total: usize) -> Self {
        let cells = self.side * self.side;
        let mut start = vec![0u32; cells + 1];
        let range = |g: &Self, l: &[f64; 2], h: &[f64; 2]| {
            (
                (g.cell(l[0], 0), g.cell(h[0], 0)),
                (g.cell(l[1], 1), g.cell(h[1], 1)),
            )
        };
        for (l, h) in bounds {
            let ((a, b), (c, d)) = range(&self, l, h);
            for cv in c..=d {
                for cu in a..=b {
                    start[cu + self.side * cv + 1] += 1;
                }
            }
        }
        for c in 1..start.len() {
            start[c] += start[c - 1];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; total];
        for (t, (l, h)) in bounds.iter().enumerate() {
            let ((a, b), (c, d)) = range(&self, l, h);
            for cv in c..=d {
                for cu in a..=b {
                    let at = &mut fill[cu + self.side * cv];
                    items[*at as usize] = t as u32;
                    *at += 1;
                }
            }
        }
        self.start = start;
        self.items = items;
        self
    }

    /// The triangles whose projected bounding boxes may contain the foot of `p`'s ray.
    #[inline]
    fn candidates(&self, p: DVec3) -> &[u32] {
        let (x, y) = (p[self.u], p[self.v]);
        let inside = |x: f64, d: usize| {
            let c = (x - self.lo[d]) * self.scale[d];
            c >= 0.0 && c <= self.side as f64
        };
        if self.items.is_empty() || !inside(x, 0) || !inside(y, 1) {
            return &[];
        }
        let c = self.cell(x, 0) + self.side * self.cell(y, 1);
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// The inside test of one closed mesh.
pub struct Occupancy<'a> {
    positions: &'a [DVec3],
    triangles: &'a [[u32; 3]],
    /// The grids along x and y are built the first time a vote needs them (rarely).
    grids: [std::sync::OnceLock<AxisGrid>; 3],
}

impl<'a> Occupancy<'a> {
    /// The inside test of `(positions, triangles)`, or None when the mesh is not closed
    /// ([`is_closed`]): open shapes have no occupancy.
    pub fn build(positions: &'a [DVec3], triangles: &'a [[u32; 3]]) -> Option<Self> {
        if !is_closed(triangles) {
            return None;
        }
        let grids: [std::sync::OnceLock<AxisGrid>; 3] = Default::default();
        let _ = grids[2].set(AxisGrid::build(positions, triangles, 2));
        Some(Self {
            positions,
            triangles,
            grids,
        })
    }

    /// Whether `p` is inside: the parity along `+z`, or, when one of that ray's tests was
    /// within rounding of a tie, the majority of the parities along `+z`, `+x` and `+y`.
    pub fn inside(&self, p: DVec3) -> bool {
        let (z, unsure) = self.crossings_checked(p, 2);
        if !unsure {
            return z % 2 == 1;
        }
        let odd = [z, self.crossings(p, 0), self.crossings(p, 1)]
            .into_iter()
            .filter(|c| c % 2 == 1)
            .count();
        odd >= 2
    }

    /// The grid along `axis`, built on first use.
    fn grid(&self, axis: usize) -> &AxisGrid {
        self.grids[axis].get_or_init(|| AxisGrid::build(self.positions, self.triangles, axis))
    }

    /// The number of triangles the ray from `p` along `+axis` is tested against.
    pub fn candidates(&self, p: DVec3, axis: usize) -> usize {
        self.grid(axis).candidates(p).len()
    }

    /// How many times the ray from `p` along `+axis` (0 x, 1 y, 2 z) crosses the surface,
    /// with the tie rule of the module docs.
    pub fn crossings(&self, p: DVec3, axis: usize) -> u32 {
        self.crossings_checked(p, axis).0
    }

    /// [`Occupancy::crossings`], and whether a test was within rounding of a tie (so that
    /// exact arithmetic might have decided it the other way).
    fn crossings_checked(&self, p: DVec3, axis: usize) -> (u32, bool) {
        let g = self.grid(axis);
        debug_assert_eq!(g.axis, axis);
        let mut count = 0;
        let mut unsure = false;
        for &t in g.candidates(p) {
            let (crossed, near) = self.crosses(t as usize, p, axis);
            count += crossed as u32;
            unsure |= near;
        }
        (count, unsure)
    }

    /// Whether the ray from `p` along `+axis` crosses triangle `t` strictly beyond `p`, and
    /// whether that was decided by a value within rounding of zero.
    #[inline]
    fn crosses(&self, t: usize, p: DVec3, axis: usize) -> (bool, bool) {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let tri = self.triangles[t];
        let q = vertices(self.positions, tri);
        if q[0][axis].max(q[1][axis]).max(q[2][axis]) <= p[axis] {
            return (false, false);
        }
        // w[k]: the directed orientation of p against edge k (v_k -> v_k+1), which is the
        // barycentric weight of the opposite vertex v_k+2; m[k] bounds its magnitude.
        let mut w = [0.0f64; 3];
        let mut m = [0.0f64; 3];
        let mut signs = [0.0f64; 3];
        let mut near = [false; 3];
        for k in 0..3 {
            let (i0, i1) = (tri[k], tri[(k + 1) % 3]);
            let (lo, hi, flip) = if i0 < i1 {
                (i0, i1, 1.0)
            } else {
                (i1, i0, -1.0)
            };
            let (a, b) = (self.positions[lo as usize], self.positions[hi as usize]);
            let (x, y) = ((b[u] - a[u]) * (p[v] - a[v]), (b[v] - a[v]) * (p[u] - a[u]));
            let o = x - y;
            m[k] = x.abs() + y.abs();
            near[k] = o.abs() <= TIE * m[k];
            signs[k] = flip
                * if o != 0.0 {
                    o.signum()
                } else {
                    tie(a, b, u, v)
                };
            w[k] = flip * o;
            // Two edges surely on opposite sides, or an edge projecting to a point: missed.
            let surely_apart = (0..k).any(|j| !near[j] && !near[k] && signs[j] != signs[k]);
            if surely_apart || (signs[k] == 0.0 && !near[k]) {
                return (false, false);
            }
        }
        let unsure = near.iter().any(|&n| n);
        if signs[0] == 0.0 || signs[0] != signs[1] || signs[1] != signs[2] {
            return (false, unsure);
        }
        let total = w[0] + w[1] + w[2];
        let d = [
            q[2][axis] - p[axis],
            q[0][axis] - p[axis],
            q[1][axis] - p[axis],
        ];
        let above = w[0] * d[0] + w[1] * d[1] + w[2] * d[2];
        let scale: f64 = (0..3).map(|k| (w[k].abs() + m[k]) * d[k].abs()).sum();
        // The crossing's coordinate minus p's is above / total.
        let crossed = total != 0.0 && above != 0.0 && (above > 0.0) == (total > 0.0);
        (crossed, unsure || above.abs() <= TIE * scale)
    }
}

/// Relative size below which a computed orientation or crossing height may have the
/// wrong sign (the rounding of these expressions is a few units of 2^-53 of their terms).
const TIE: f64 = 1e-12;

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
        let (l, h) = (DVec3::splat(lo), DVec3::splat(hi));
        let p = (0..8)
            .map(|i| crate::geometry::box_corner(i, l, h))
            .collect();
        (p, crate::geometry::box_triangles().to_vec())
    }

    #[test]
    fn rays_through_edges_and_vertices_count_once() {
        let (p, t) = cube(-0.25, 0.25);
        let occ = Occupancy::build(&p, &t).expect("a cube is closed");
        // Feet of z rays inside the square, two of them on the diagonal edge the top and
        // bottom faces are split along: one crossing from inside, two from below.
        for (x, y) in [(0.0, 0.0), (0.1, 0.1), (-0.1, 0.2)] {
            assert_eq!(occ.crossings(DVec3::new(x, y, 0.0), 2), 1);
            assert_eq!(occ.crossings(DVec3::new(x, y, -1.0), 2), 2);
        }
        // Feet on the outline (an edge or a vertex of the box): the ray grazes the side
        // faces and the tie rule counts the top and bottom faces both or neither.
        for (x, y) in [(0.25, 0.0), (0.25, 0.25), (-0.25, -0.25), (-0.25, 0.1)] {
            let below = occ.crossings(DVec3::new(x, y, -1.0), 2);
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
