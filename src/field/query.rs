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

use crate::field::label::{self, Closest, NULL, Surface};
use crate::field::octree::Octree;
use glam::DVec3;

/// Labels points of one shape by rules v1.
pub struct QueryField<'a> {
    tree: &'a Octree,
    surface: &'a Surface<'a>,
    closest: Closest,
    /// `(k << 32 | j << 16 | i, surface cell)` for every surface cell, sorted.
    keys: Vec<(u64, u32)>,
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

impl<'a> QueryField<'a> {
    /// The field of `tree` over `surface`, closest points searched as `closest` says.
    pub fn new(tree: &'a Octree, surface: &'a Surface<'a>, closest: Closest) -> Self {
        let mut keys: Vec<(u64, u32)> = tree
            .surface
            .iter()
            .enumerate()
            .map(|(c, m)| (key(m[0] as u32, m[1] as u32, m[2] as u32), c as u32))
            .collect();
        keys.sort_unstable();
        Self {
            tree,
            surface,
            closest,
            keys,
        }
    }

    /// The finest cells along one axis whose closed extent contains coordinate `x`: one
    /// cell, two when `x` is on a lattice plane, none outside the cube.
    fn axis_cells(&self, x: f64) -> Option<(u32, u32)> {
        let n = self.tree.resolution();
        let h = 1.0 / n as f64;
        let plane = |i: i64| i as f64 * h - 0.5;
        if !(x >= -0.5 && x <= 0.5) {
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
                    if let Ok(at) = self.keys.binary_search_by_key(&key(i, j, k), |e| e.0) {
                        out.push(self.keys[at].1);
                    }
                }
            }
        }
    }

    /// The label (0 inside, 1 outside, 2 null) and signed distance (NaN iff null) at `p`.
    pub fn label(&self, p: DVec3, scratch: &mut Scratch) -> (u8, f32) {
        self.touching(p, &mut scratch.cells);
        if scratch.cells.is_empty() {
            return (NULL, f32::NAN);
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
        (s.label(), s.sdf as f32)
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
}
