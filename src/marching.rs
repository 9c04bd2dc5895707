//! Marching cubes over a shape's surface cells: labels (or distances) back to a triangle mesh.
//!
//! Only the surface cells are meshed (every one of them has eight signed corners); a
//! cube of eight signed corners that is an empty leaf makes no faces. Which finest cells
//! are surface cells comes from the `surface` column (schema 1.1.0), or from a list of
//! cells the caller rebuilt from the source (older datasets).
//!
//! The case table is generated, not copied: on each cube face the crossings are joined
//! into segments (an ambiguous face, two inside corners on a diagonal, always separates
//! the inside corners, so two cubes sharing a face agree on it), the segments are
//! chained into closed loops and each loop is fanned into triangles. Segments run, seen
//! from outside the cube, from the crossing entering an inside corner to the one leaving
//! it, which orients every triangle with its normal towards the outside (label 1).
//! Vertices live on lattice edges and are shared by every cube using the edge, so the
//! mesh is welded; a closed surface gives a closed, consistently wound mesh.

use crate::label::{INSIDE, Labels, NULL};
use crate::lattice::{LatticeError, LatticeIndex};
use crate::mesh::Mesh;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Where a vertex is put on a cube edge whose corners have opposite labels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Field {
    /// At the edge midpoint, from the labels alone (what a 3-way classifier gives).
    #[default]
    Label,
    /// At the zero of the linear interpolation of the signed distances.
    Sdf,
}

/// Errors of meshing a shape.
#[derive(Debug, thiserror::Error)]
pub enum MarchError {
    /// The rows cannot be indexed.
    #[error("shape {shape}: {source}")]
    Lattice {
        /// The shape.
        shape: String,
        /// Why.
        source: LatticeError,
    },
    /// A surface cell lacks a signed corner.
    #[error(
        "shape {shape}: surface cell with minimum corner {cell:?} has no signed row at its corner {corner:?}"
    )]
    Corner {
        /// The shape.
        shape: String,
        /// Minimum corner of the cell.
        cell: [u32; 3],
        /// The corner without a signed row.
        corner: [u32; 3],
    },
    /// Neither a `surface` column nor a list of surface cells.
    #[error(
        "shape {0}: the rows have no `surface` column (schema 1.0.0) and no surface cells were given"
    )]
    NoSurface(String),
    /// The `surface` column has another length than the rows.
    #[error("shape {shape}: the `surface` column has {got} values for {rows} rows")]
    SurfaceLength {
        /// The shape.
        shape: String,
        /// Values.
        got: usize,
        /// Rows.
        rows: usize,
    },
}

/// Corner `c` of a cube: `(c & 1, c >> 1 & 1, c >> 2 & 1)`.
#[inline]
fn corner_offset(c: usize) -> [u32; 3] {
    [(c & 1) as u32, ((c >> 1) & 1) as u32, ((c >> 2) & 1) as u32]
}

/// The 12 cube edges as (lower corner, axis).
const EDGES: [(u8, u8); 12] = [
    (0, 0),
    (2, 0),
    (4, 0),
    (6, 0),
    (0, 1),
    (1, 1),
    (4, 1),
    (5, 1),
    (0, 2),
    (1, 2),
    (2, 2),
    (3, 2),
];

fn edge_between(p: usize, q: usize) -> usize {
    let (lo, hi) = (p.min(q), p.max(q));
    let axis = (hi ^ lo).trailing_zeros() as u8;
    EDGES
        .iter()
        .position(|&(c, a)| c as usize == lo && a == axis)
        .expect("corners of one edge")
}

/// Triangles (as three cube edges) of every inside-corner case `0..256`.
pub struct CaseTable {
    offsets: [u16; 257],
    tris: Vec<[u8; 3]>,
}

impl CaseTable {
    /// The triangles of `case` (bit `c` set iff corner `c` is inside).
    #[inline]
    pub fn triangles(&self, case: u8) -> &[[u8; 3]] {
        &self.tris[self.offsets[case as usize] as usize..self.offsets[case as usize + 1] as usize]
    }

    fn generate() -> Self {
        // Faces: (axis, side) with corners counter-clockwise seen from outside.
        let mut faces: Vec<[usize; 4]> = Vec::new();
        for a in 0..3 {
            let (u, v) = ((a + 1) % 3, (a + 2) % 3);
            for s in 0..2 {
                let at = |du: usize, dv: usize| (s << a) | (du << u) | (dv << v);
                let ccw = [at(0, 0), at(1, 0), at(1, 1), at(0, 1)];
                faces.push(if s == 1 {
                    ccw
                } else {
                    [ccw[0], ccw[3], ccw[2], ccw[1]]
                });
            }
        }
        let mut offsets = [0u16; 257];
        let mut tris = Vec::new();
        for case in 0..256usize {
            let inside = |c: usize| case >> c & 1 == 1;
            let mut next = [usize::MAX; 12];
            for f in &faces {
                for q in 0..4 {
                    // A crossing entering inside corner f[q] pairs with the one leaving it.
                    let (prev, cur, succ) = (f[(q + 3) % 4], f[q], f[(q + 1) % 4]);
                    if inside(cur) && !inside(prev) && !inside(succ) {
                        next[edge_between(prev, cur)] = edge_between(cur, succ);
                    }
                }
                // Two adjacent inside corners: one segment from the edge entering the
                // pair to the edge leaving it.
                for q in 0..4 {
                    let (p0, a, b, p3) = (f[(q + 3) % 4], f[q], f[(q + 1) % 4], f[(q + 2) % 4]);
                    if inside(a) && inside(b) && !inside(p0) && !inside(p3) {
                        next[edge_between(p0, a)] = edge_between(b, p3);
                    }
                }
                // Three inside corners: the segment cuts off the outside one.
                for q in 0..4 {
                    let out = f[q];
                    let (succ, prev) = (f[(q + 1) % 4], f[(q + 3) % 4]);
                    if !inside(out) && inside(succ) && inside(prev) && inside(f[(q + 2) % 4]) {
                        next[edge_between(out, succ)] = edge_between(prev, out);
                    }
                }
            }
            let mut seen = [false; 12];
            for start in 0..12 {
                if next[start] == usize::MAX || seen[start] {
                    continue;
                }
                let mut lp = vec![start];
                seen[start] = true;
                let mut e = next[start];
                while e != start {
                    assert!(e != usize::MAX && !seen[e], "case {case}: broken loop");
                    seen[e] = true;
                    lp.push(e);
                    e = next[e];
                }
                for t in 1..lp.len() - 1 {
                    tris.push([lp[0] as u8, lp[t] as u8, lp[t + 1] as u8]);
                }
            }
            offsets[case + 1] = tris.len() as u16;
        }
        Self { offsets, tris }
    }
}

/// The case table, generated once.
pub fn case_table() -> &'static CaseTable {
    static TABLE: OnceLock<CaseTable> = OnceLock::new();
    TABLE.get_or_init(CaseTable::generate)
}

/// The surface cells of a shape: from the rows' `surface` column, or given.
pub enum Cells<'a> {
    /// Bit 0 of the `surface` column marks a cell's minimum corner.
    Column,
    /// Minimum corners of the surface cells (e.g. from a rebuilt octree).
    List(&'a [[u16; 3]]),
}

/// Meshes the surface cells of one shape (rows `labels` at depth `depth`), in cube
/// coordinates. `shape` names the shape in errors.
pub fn extract(
    labels: &Labels,
    depth: u8,
    field: Field,
    cells: Cells<'_>,
    shape: &str,
) -> Result<Mesh, MarchError> {
    let index = LatticeIndex::new(labels, depth).map_err(|source| MarchError::Lattice {
        shape: shape.to_string(),
        source,
    })?;
    let n = index.resolution();
    let h = 1.0 / n as f64;
    let table = case_table();
    let rows = labels.len();
    let mut vertex_of = vec![u32::MAX; 3 * rows];
    let mut mesh = Mesh::default();
    let mut cube = |r0: usize, mesh: &mut Mesh| -> Result<(), MarchError> {
        let (i, j, k) = (
            labels.i[r0] as u32,
            labels.j[r0] as u32,
            labels.k[r0] as u32,
        );
        let corner_err = |c: usize| {
            let o = corner_offset(c);
            MarchError::Corner {
                shape: shape.to_string(),
                cell: [i, j, k],
                corner: [i + o[0], j + o[1], k + o[2]],
            }
        };
        let rs = index.cell_corners(i, j, k).map_err(corner_err)?;
        let mut case = 0u8;
        for (c, &r) in rs.iter().enumerate() {
            let l = labels.label[r];
            if l == NULL {
                return Err(corner_err(c));
            }
            if l == INSIDE {
                case |= 1 << c;
            }
        }
        for tri in table.triangles(case) {
            let mut t = [0u32; 3];
            for (slot, &e) in t.iter_mut().zip(tri) {
                let (lo, axis) = EDGES[e as usize];
                let (lo, axis) = (lo as usize, axis as usize);
                let hi = lo | (1 << axis);
                let (rlo, rhi) = (rs[lo], rs[hi]);
                let key = 3 * rlo + axis;
                if vertex_of[key] == u32::MAX {
                    let tpos = match field {
                        Field::Label => 0.5,
                        Field::Sdf => {
                            let (a, b) = (labels.sdf[rlo] as f64, labels.sdf[rhi] as f64);
                            let t = a / (a - b);
                            if t.is_finite() {
                                t.clamp(0.0, 1.0)
                            } else {
                                0.5
                            }
                        }
                    };
                    let o = corner_offset(lo);
                    let mut p = [(i + o[0]) as f64, (j + o[1]) as f64, (k + o[2]) as f64];
                    p[axis] += tpos;
                    vertex_of[key] = mesh.positions.len() as u32;
                    mesh.positions.push(p.map(|c| (c * h - 0.5) as f32));
                }
                *slot = vertex_of[key];
            }
            mesh.triangles.push(t);
        }
        Ok(())
    };
    match cells {
        Cells::Column => {
            if labels.surface.is_empty() && rows > 0 {
                return Err(MarchError::NoSurface(shape.to_string()));
            }
            if labels.surface.len() != rows {
                return Err(MarchError::SurfaceLength {
                    shape: shape.to_string(),
                    got: labels.surface.len(),
                    rows,
                });
            }
            for r in 0..rows {
                if labels.surface[r] & 1 != 0 {
                    cube(r, &mut mesh)?;
                }
            }
        }
        Cells::List(list) => {
            for c in list {
                let (i, j, k) = (c[0] as u32, c[1] as u32, c[2] as u32);
                let r = index.find(i, j, k).ok_or_else(|| MarchError::Corner {
                    shape: shape.to_string(),
                    cell: [i, j, k],
                    corner: [i, j, k],
                })?;
                cube(r, &mut mesh)?;
            }
        }
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_case_closes_its_loops_and_faces_outwards() {
        let t = case_table();
        assert!(t.triangles(0).is_empty());
        assert!(t.triangles(255).is_empty());
        for case in 1..255u8 {
            let tris = t.triangles(case);
            assert!(!tris.is_empty(), "case {case} has no triangles");
            // Midpoint vertices; the summed area vector points from inside to outside.
            let mid = |e: u8| {
                let (c, a) = EDGES[e as usize];
                let mut p = corner_offset(c as usize).map(|v| v as f64);
                p[a as usize] += 0.5;
                p
            };
            let mut area = [0.0f64; 3];
            for tri in tris {
                let [a, b, c] = tri.map(mid);
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                area[0] += u[1] * v[2] - u[2] * v[1];
                area[1] += u[2] * v[0] - u[0] * v[2];
                area[2] += u[0] * v[1] - u[1] * v[0];
            }
            let (mut inside, mut outside) = ([0.0f64; 3], [0.0f64; 3]);
            for c in 0..8 {
                let o = corner_offset(c);
                let acc = if case >> c & 1 == 1 {
                    &mut inside
                } else {
                    &mut outside
                };
                for a in 0..3 {
                    acc[a] += o[a] as f64;
                }
            }
            let ni = case.count_ones() as f64;
            let no = 8.0 - ni;
            let dir: Vec<f64> = (0..3).map(|a| outside[a] / no - inside[a] / ni).collect();
            let dot: f64 = (0..3).map(|a| area[a] * dir[a]).sum();
            assert!(dot >= 0.0, "case {case}: faces point inwards");
            // The triangles use exactly the crossed edges.
            let mut used: Vec<u8> = tris.iter().flatten().copied().collect();
            used.sort_unstable();
            used.dedup();
            let crossed: Vec<u8> = (0..12u8)
                .filter(|&e| {
                    let (c, a) = EDGES[e as usize];
                    let hi = c | (1 << a);
                    (case >> c & 1) != (case >> hi & 1)
                })
                .collect();
            assert_eq!(used, crossed, "case {case}");
        }
    }
}
