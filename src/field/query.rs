//! 3PSDF labels at any point: label rules v1 extended from the lattice corners to all of space.
//!
//! The leaves whose closed boxes contain a point `p` decide, as for a corner: one leaf for a
//! point inside a leaf, two on a face, up to eight at a corner. `p` is null iff none of
//! them is a surface cell; a point outside the cube touches no leaf and is null. Otherwise
//! its signed distance is computed by the same function as a corner's
//! ([`label::signed_at`]), among the triangles of the surface cells touching `p` (or on the
//! whole mesh with `global`). A lattice corner therefore gets exactly its row of
//! `points/`, and a point inside an empty leaf is null.
//!
//! Which finest cells touch `p` is decided exactly: `p` lies on lattice plane `i` iff
//! `p == -0.5 + i / 2^D` in `f64` (both sides exact). Surface cells are found by binary
//! search in their lattice keys, sorted once per shape.

use crate::field::label::{self, Closest, NULL, Signed, Surface};
use crate::field::octree::Octree;
use crate::geometry::closest_point_on_triangle;
use crate::geometry::vertices;
use glam::DVec3;

/// Labels points of one shape by rules v1.
pub struct QueryField<'a> {
    tree: &'a Octree,
    surface: &'a Surface<'a>,
    closest: Closest,
    cells: CellIndex,
    /// Bounding box of every triangle, to skip far ones in [`QueryField::unsigned_within`].
    bounds: Vec<(DVec3, DVec3)>,
}

/// Scratch space of one thread of queries.
#[derive(Default)]
pub struct Scratch {
    cells: Vec<u32>,
    tris: Vec<u32>,
}

#[inline]
fn key(i: u32, j: u32, k: u32) -> u64 {
    (k as u64) << 32 | (j as u64) << 16 | i as u64
}

/// Deepest level with a dense index of lattice lines (`4^D` entries: 4 MiB at depth 10).
const DENSE_MAX_DEPTH: u8 = 10;

/// The surface cells by lattice coordinates.
struct CellIndex {
    n: u32,
    /// Keys `(k, j, i)` of the surface cells, sorted, and the cell of each.
    keys: Vec<u64>,
    cell: Vec<u32>,
    /// Up to [`DENSE_MAX_DEPTH`]: `keys[line[j + n k]..line[j + n k + 1]]` are line `(j, k)`.
    line: Option<Vec<u32>>,
}

impl CellIndex {
    fn new(tree: &Octree) -> Self {
        let n = tree.resolution();
        let mut pairs: Vec<(u64, u32)> = tree
            .surface
            .iter()
            .enumerate()
            .map(|(c, m)| (key(m[0] as u32, m[1] as u32, m[2] as u32), c as u32))
            .collect();
        pairs.sort_unstable();
        let (keys, cell): (Vec<u64>, Vec<u32>) = pairs.into_iter().unzip();
        let line = (tree.depth <= DENSE_MAX_DEPTH).then(|| {
            let lines = n as usize * n as usize;
            let mut start = vec![0u32; lines + 1];
            for &k in &keys {
                let l = ((k >> 16) & 0xffff) as usize + n as usize * (k >> 32) as usize;
                start[l + 1] += 1;
            }
            for l in 1..start.len() {
                start[l] += start[l - 1];
            }
            start
        });
        Self {
            n,
            keys,
            cell,
            line,
        }
    }

    /// The surface cell with minimum corner `(i, j, k)`, if there is one.
    #[inline]
    fn find(&self, i: u32, j: u32, k: u32) -> Option<u32> {
        let want = key(i, j, k);
        let (s, e) = match &self.line {
            Some(line) => {
                let l = j as usize + self.n as usize * k as usize;
                (line[l] as usize, line[l + 1] as usize)
            }
            None => (0, self.keys.len()),
        };
        let run = &self.keys[s..e];
        let at = if run.len() <= 8 {
            run.iter().position(|&x| x == want)
        } else {
            run.binary_search(&want).ok()
        };
        at.map(|a| self.cell[s + a])
    }
}

impl<'a> QueryField<'a> {
    /// The field of `tree` over `surface`, closest points searched as `closest` says.
    pub fn new(tree: &'a Octree, surface: &'a Surface<'a>, closest: Closest) -> Self {
        let bounds = surface
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = vertices(surface.positions, *t);
                (a.min(b).min(c), a.max(b).max(c))
            })
            .collect();
        Self {
            tree,
            surface,
            closest,
            cells: CellIndex::new(tree),
            bounds,
        }
    }

    /// The finest cells along one axis whose closed extent contains coordinate `x`: one
    /// cell, two when `x` is on a lattice plane, none outside the cube.
    fn axis_cells(&self, x: f64) -> Option<(u32, u32)> {
        let n = self.tree.resolution();
        let h = 1.0 / n as f64;
        let plane = |i: i64| i as f64 * h - 0.5;
        if !(-0.5..=0.5).contains(&x) {
            return None;
        }
        let g = ((x + 0.5) * n as f64).floor() as i64;
        for i in [g - 1, g, g + 1] {
            if (0..=n as i64).contains(&i) && plane(i) == x {
                let lo = (i - 1).max(0) as u32;
                let hi = i.min(n as i64 - 1) as u32;
                return Some((lo, hi));
            }
        }
        // Strictly inside one cell: the c with plane(c) < x < plane(c + 1).
        let c = if x < plane(g) {
            g - 1
        } else if x > plane(g + 1) {
            g + 1
        } else {
            g
        };
        let c = c.clamp(0, n as i64 - 1) as u32;
        Some((c, c))
    }

    /// The surface cells whose closed boxes contain `p`, into `out` (cleared first).
    pub fn touching(&self, p: DVec3, out: &mut Vec<u32>) {
        out.clear();
        let (Some(x), Some(y), Some(z)) = (
            self.axis_cells(p.x),
            self.axis_cells(p.y),
            self.axis_cells(p.z),
        ) else {
            return;
        };
        for k in z.0..=z.1 {
            for j in y.0..=y.1 {
                for i in x.0..=x.1 {
                    out.extend(self.cells.find(i, j, k));
                }
            }
        }
    }

    /// The signed distance at `p` by rules v1, or None when `p` is null.
    pub fn signed(&self, p: DVec3, scratch: &mut Scratch) -> Option<Signed> {
        self.touching(p, &mut scratch.cells);
        if scratch.cells.is_empty() {
            return None;
        }
        let s = label::signed_at(
            self.tree,
            self.surface,
            self.closest,
            &scratch.cells,
            p,
            &mut scratch.tris,
        )
        .expect("a surface cell has at least one triangle");
        Some(s)
    }

    /// The label (0 inside, 1 outside, 2 null) and signed distance (NaN iff null) at `p`.
    pub fn label(&self, p: DVec3, scratch: &mut Scratch) -> (u8, f32) {
        match self.signed(p, scratch) {
            Some(s) => (s.label(), label::sdf_f32(s.sdf)),
            None => (NULL, f32::NAN),
        }
    }

    /// The distance from `p` to the whole mesh, given `near`: the signed distance of `p`
    /// (rules v1), whose closest point bounds the search to the surface cells meeting the
    /// ball of that radius about `p`. The mesh's closest point lies in that ball, so in one
    /// of those cells, and the value is the one
    /// [`ClosestBvh::closest`](crate::geometry::bvh::ClosestBvh::closest) gives (the same
    /// triangle test in the same arithmetic). None when the ball spans more than 4 cells
    /// per side (ask the BVH instead).
    pub fn unsigned_within(&self, p: DVec3, near: &Signed, scratch: &mut Scratch) -> Option<f64> {
        let n = self.tree.resolution();
        let h = 1.0 / n as f64;
        let bound = near.sdf.abs();
        // Cell ranges of the ball's box, a hair wider so rounding never drops a cell.
        let range = |x: f64| -> (i64, i64) {
            let lo = ((x - bound + 0.5) * n as f64 - 1e-6).floor() as i64;
            let hi = ((x + bound + 0.5) * n as f64 + 1e-6).floor() as i64;
            (lo.max(0), hi.min(n as i64 - 1))
        };
        let r = [range(p.x), range(p.y), range(p.z)];
        if r.iter().any(|(lo, hi)| hi - lo >= 4) {
            return None;
        }
        let tris = &mut scratch.tris;
        tris.clear();
        let slack = bound * (1.0 + 1e-9) + 1e-12;
        for k in r[2].0..=r[2].1 {
            for j in r[1].0..=r[1].1 {
                for i in r[0].0..=r[0].1 {
                    let lo = DVec3::new(i as f64, j as f64, k as f64) * h - DVec3::splat(0.5);
                    let gap = (lo - p).max(p - (lo + DVec3::splat(h))).max(DVec3::ZERO);
                    if gap.length_squared() > slack * slack {
                        continue;
                    }
                    if let Some(c) = self.cells.find(i as u32, j as u32, k as u32) {
                        tris.extend_from_slice(self.tree.cell_triangles(c as usize));
                    }
                }
            }
        }
        tris.sort_unstable();
        tris.dedup();
        let s = self.surface;
        let d2 = |t: u32| {
            let [a, b, c] = vertices(s.positions, s.triangles[t as usize]);
            closest_point_on_triangle(p, a, b, c).1
        };
        // Start from the local closest triangle; a triangle whose box is farther than the
        // best so far cannot be closer.
        let mut best = d2(near.triangle);
        for &t in tris.iter() {
            let (lo, hi) = self.bounds[t as usize];
            let gap = (lo - p).max(p - hi).max(DVec3::ZERO);
            if gap.length_squared() <= best {
                best = best.min(d2(t));
            }
        }
        Some(best.sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{label, octree};
    use crate::geometry::pseudonormal::PseudoNormals;

    #[test]
    fn corners_get_their_rows_and_empty_leaves_are_null() {
        let p = vec![
            DVec3::new(-0.3, -0.2, 0.01),
            DVec3::new(0.3, -0.25, 0.02),
            DVec3::new(0.0, 0.35, -0.03),
        ];
        let t = [[0u32, 1, 2]];
        let normals = PseudoNormals::compute(&p, &t);
        let surface = Surface {
            positions: &p,
            triangles: &t,
            normals: &normals,
            bvh: None,
            solids: None,
        };
        let depth = 4;
        let tree = octree::build(&p, &t, depth).unwrap();
        let rows = label::label(&tree, &surface, Closest::Local);
        let field = QueryField::new(&tree, &surface, Closest::Local);
        let mut s = Scratch::default();
        for r in 0..rows.len() {
            let q =
                octree::lattice_point(rows.i[r] as u32, rows.j[r] as u32, rows.k[r] as u32, depth);
            let (l, d) = field.label(q, &mut s);
            assert_eq!(l, rows.label[r], "row {r}");
            assert_eq!(d.to_bits(), rows.sdf[r].to_bits(), "row {r}");
        }
        for e in &tree.empty {
            let side = (1u32 << (depth - e.level)) as f64 / 16.0;
            let lo =
                octree::lattice_point(e.min[0] as u32, e.min[1] as u32, e.min[2] as u32, depth);
            let centre = lo + DVec3::splat(side * 0.37);
            assert_eq!(field.label(centre, &mut s).0, NULL);
        }
        assert_eq!(field.label(DVec3::new(0.6, 0.0, 0.0), &mut s).0, NULL);
        assert!(field.label(DVec3::new(0.0, 0.0, 0.0), &mut s).0 != NULL);
    }

    #[test]
    fn distance_within_the_local_ball_is_the_bvh_distance() {
        // A bumpy open sheet of 288 triangles, crossing many cells.
        let n = 12u32;
        let mut p = Vec::new();
        for y in 0..=n {
            for x in 0..=n {
                let (fx, fy) = (x as f64 / n as f64 - 0.5, y as f64 / n as f64 - 0.5);
                p.push(DVec3::new(
                    0.8 * fx,
                    0.8 * fy,
                    0.1 * (7.0 * fx).sin() * (5.0 * fy).cos(),
                ));
            }
        }
        let mut t = Vec::new();
        for y in 0..n {
            for x in 0..n {
                let v = y * (n + 1) + x;
                t.push([v, v + 1, v + n + 2]);
                t.push([v, v + n + 2, v + n + 1]);
            }
        }
        let normals = PseudoNormals::compute(&p, &t);
        let bvh = crate::geometry::bvh::ClosestBvh::build(&p, &t);
        let surface = Surface {
            positions: &p,
            triangles: &t,
            normals: &normals,
            bvh: Some(&bvh),
            solids: None,
        };
        let tree = octree::build(&p, &t, 6).unwrap();
        let field = QueryField::new(&tree, &surface, Closest::Local);
        let mut rng = crate::mesh::sample::Rng::from_names(&["within"]);
        let mut s = Scratch::default();
        let mut measured = 0;
        for _ in 0..20_000 {
            let q = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) - DVec3::splat(0.5);
            let q = q * DVec3::new(1.0, 1.0, 0.3);
            let Some(signed) = field.signed(q, &mut s) else {
                continue;
            };
            assert!(signed.sdf.abs() <= 3f64.sqrt() / 64.0 + 1e-12);
            let want = bvh.closest(q, &p, &t).unwrap().2.sqrt();
            if let Some(d) = field.unsigned_within(q, &signed, &mut s) {
                assert_eq!(d, want, "at {q}");
                measured += 1;
            }
        }
        assert!(measured > 1000, "{measured}");
    }
}
