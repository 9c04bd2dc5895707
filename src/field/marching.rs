//! Marching cubes over a shape's surface cells: labels (or distances) back to a triangle mesh.
//!
//! Only the surface cells are meshed (every one of them has eight signed corners); a
//! cube of eight signed corners that is an empty leaf makes no faces. Which finest cells
//! are surface cells comes from the `surface` column (schema 1.1.0), or from a list of
//! cells the caller rebuilt from the source (older datasets); for predicted labels, which
//! have no `surface` column, every finest cell of eight signed, mixed corners is meshed
//! ([`Cells::Signed`], the 3PSDF rule).
//!
//! The case table is generated, not copied: on each cube face the crossings are joined
//! into segments (an ambiguous face, two inside corners on a diagonal, always separates
//! the inside corners, so two cubes sharing a face agree on it), the segments are
//! chained into closed loops and each loop is fanned into triangles. Segments run, seen
//! from outside the cube, from the crossing entering an inside corner to the one leaving
//! it, which orients every triangle with its normal towards the outside (label 1).
//! Vertices live on lattice edges and are shared by every cube using the edge, so the
//! mesh is welded; a closed surface gives a closed, consistently wound mesh.

use crate::field::label::{INSIDE, Labels, NULL};
use crate::field::lattice::{LatticeError, LatticeIndex};
use crate::mesh::Mesh;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU32, Ordering};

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
    edge_offsets: [u16; 257],
    edges: Vec<u8>,
}

impl CaseTable {
    /// The triangles of `case` (bit `c` set iff corner `c` is inside).
    #[inline]
    pub fn triangles(&self, case: u8) -> &[[u8; 3]] {
        &self.tris[self.offsets[case as usize] as usize..self.offsets[case as usize + 1] as usize]
    }

    /// The cube edges `case` crosses (each carries one vertex).
    #[inline]
    pub fn edges(&self, case: u8) -> &[u8] {
        &self.edges[self.edge_offsets[case as usize] as usize
            ..self.edge_offsets[case as usize + 1] as usize]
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
        let mut edge_offsets = [0u16; 257];
        let mut edges = Vec::new();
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
            edges.extend((0..12u8).filter(|&e| seen[e as usize]));
            edge_offsets[case + 1] = edges.len() as u16;
        }
        Self {
            offsets,
            tris,
            edge_offsets,
            edges,
        }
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
    /// Every finest cell whose eight corners are rows, all signed (the 3PSDF rule for
    /// predicted labels: a cell with a null or missing corner makes no faces). On the
    /// rows of a shape's octree these are its finest leaves; on a dense grid, every cell.
    Signed,
    /// The given cells (minimum corners), each meshed when its eight corners are rows,
    /// all signed: predicted labels on a shape's own surface cells.
    SignedList(&'a [[u16; 3]]),
}

/// A surface cell that makes faces: its case and the rows of its eight corners.
struct Cube {
    case: u8,
    rows: [u32; 8],
}

/// Meshes the surface cells of one shape (rows `labels` at depth `depth`), in cube
/// coordinates. `shape` names the shape in errors.
///
/// Runs in four passes: find the cubes that make faces (in parallel over lattice planes,
/// walking the four lattice lines of each row of cells together), mark the lattice edges
/// they cross (in parallel), number the marked edges in row order and place their
/// vertices, then emit the triangles. The output is the same whatever the thread count.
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
    let rows = labels.len();
    let cubes: Vec<Cube> = match cells {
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
            let planes: Vec<Result<Vec<Cube>, MarchError>> = (0..n)
                .into_par_iter()
                .map(|k| plane_cubes(labels, &index, k, shape, true))
                .collect();
            let mut all = Vec::new();
            for p in planes {
                all.extend(p?);
            }
            all
        }
        Cells::Signed => {
            let planes: Vec<Result<Vec<Cube>, MarchError>> = (0..n)
                .into_par_iter()
                .map(|k| plane_cubes(labels, &index, k, shape, false))
                .collect();
            let mut all = Vec::new();
            for p in planes {
                all.extend(p?);
            }
            all
        }
        Cells::SignedList(list) => list
            .par_iter()
            .filter_map(|c| {
                let [i, j, k] = c.map(u32::from);
                signed_cube(labels, index.cell_corners(i, j, k).ok()?)
            })
            .collect(),
        Cells::List(list) => {
            let found: Vec<Result<Option<Cube>, MarchError>> = list
                .par_iter()
                .map(|c| {
                    let [i, j, k] = c.map(u32::from);
                    let rs = index
                        .cell_corners(i, j, k)
                        .map_err(|corner| corner_error(shape, [i, j, k], corner))?;
                    cube_of(labels, [i, j, k], rs, shape)
                })
                .collect();
            let mut all = Vec::new();
            for c in found {
                all.extend(c?);
            }
            all
        }
    };
    let table = case_table();
    // Mark the crossed lattice edges: key = 3 * (row of the lower corner) + axis.
    let marks: Vec<AtomicU32> = (0..3 * rows).map(|_| AtomicU32::new(0)).collect();
    cubes.par_iter().for_each(|c| {
        for &e in table.edges(c.case) {
            let (lo, axis) = EDGES[e as usize];
            marks[3 * c.rows[lo as usize] as usize + axis as usize].store(1, Ordering::Relaxed);
        }
    });
    // Number them in key order and place their vertices.
    let h = 1.0 / n as f64;
    let mut ids: Vec<u32> = marks.into_iter().map(AtomicU32::into_inner).collect();
    let mut positions: Vec<[f32; 3]> = Vec::new();
    for (key, v) in ids.iter_mut().enumerate() {
        if *v == 0 {
            *v = u32::MAX;
            continue;
        }
        *v = positions.len() as u32;
        let (r, axis) = (key / 3, key % 3);
        let c = [labels.i[r], labels.j[r], labels.k[r]].map(u32::from);
        let t = match field {
            Field::Label => 0.5,
            Field::Sdf => {
                // The upper corner is the next lattice point along the axis.
                let mut q = c;
                q[axis] += 1;
                let a = labels.sdf[r] as f64;
                let b = index
                    .find(q[0], q[1], q[2])
                    .map_or(f64::NAN, |rq| labels.sdf[rq] as f64);
                let t = a / (a - b);
                if t.is_finite() {
                    t.clamp(0.0, 1.0)
                } else {
                    0.5
                }
            }
        };
        let mut p = c.map(|x| x as f64);
        p[axis] += t;
        positions.push(p.map(|x| (x * h - 0.5) as f32));
    }
    let total: usize = cubes.iter().map(|c| table.triangles(c.case).len()).sum();
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(total);
    for c in &cubes {
        for tri in table.triangles(c.case) {
            triangles.push(tri.map(|e| {
                let (lo, axis) = EDGES[e as usize];
                ids[3 * c.rows[lo as usize] as usize + axis as usize]
            }));
        }
    }
    Ok(Mesh {
        positions,
        triangles,
        ..Default::default()
    })
}

fn corner_error(shape: &str, cell: [u32; 3], corner: usize) -> MarchError {
    let o = corner_offset(corner);
    MarchError::Corner {
        shape: shape.to_string(),
        cell,
        corner: [cell[0] + o[0], cell[1] + o[1], cell[2] + o[2]],
    }
}

/// The cube of cell `cell` with corner rows `rs`, or `None` when it makes no faces.
fn cube_of(
    labels: &Labels,
    cell: [u32; 3],
    rs: [usize; 8],
    shape: &str,
) -> Result<Option<Cube>, MarchError> {
    let mut case = 0u8;
    for (c, &r) in rs.iter().enumerate() {
        match labels.label[r] {
            NULL => return Err(corner_error(shape, cell, c)),
            INSIDE => case |= 1 << c,
            _ => {}
        }
    }
    Ok((case != 0 && case != 255).then(|| Cube {
        case,
        rows: rs.map(|r| r as u32),
    }))
}

/// The face-making cells with minimum corner on plane `k`: with `surface`, the surface
/// cells of the `surface` column (a missing or null corner is an error); without, every
/// cell whose eight corners are rows, all signed (others are skipped). Each lattice line
/// of the plane is walked together with its three neighbours.
fn plane_cubes(
    labels: &Labels,
    index: &LatticeIndex<'_>,
    k: u32,
    shape: &str,
    surface: bool,
) -> Result<Vec<Cube>, MarchError> {
    let n = index.resolution();
    let mut out = Vec::new();
    for j in 0..n {
        let (s0, e0) = index.line(j, k);
        if surface && !(s0..e0).any(|r| labels.surface[r] & 1 != 0) {
            continue;
        }
        let lines = [
            index.line(j + 1, k),
            index.line(j, k + 1),
            index.line(j + 1, k + 1),
        ];
        let mut cursor = lines.map(|l| l.0);
        for r in s0..e0 {
            if surface && labels.surface[r] & 1 == 0 {
                continue;
            }
            let i = labels.i[r] as u32;
            let cell = [i, j, k];
            match cell_rows(labels, r, e0, &lines, &mut cursor) {
                Ok(rs) if surface => out.extend(cube_of(labels, cell, rs, shape)?),
                Ok(rs) => out.extend(signed_cube(labels, rs)),
                Err(corner) if surface => return Err(corner_error(shape, cell, corner)),
                Err(_) => {}
            }
        }
    }
    Ok(out)
}

/// The rows of the eight corners of the cell whose minimum corner is row `r` (its line
/// ends at `e0`; `lines` are the three neighbouring lines, `cursor` walks them), or the
/// first corner without a row.
fn cell_rows(
    labels: &Labels,
    r: usize,
    e0: usize,
    lines: &[(usize, usize); 3],
    cursor: &mut [usize; 3],
) -> Result<[usize; 8], usize> {
    let i = labels.i[r] as u32;
    let mut rs = [0usize; 8];
    rs[0] = r;
    if r + 1 >= e0 || labels.i[r + 1] as u32 != i + 1 {
        return Err(1);
    }
    rs[1] = r + 1;
    for (l, &(_, end)) in lines.iter().enumerate() {
        let c = &mut cursor[l];
        while *c < end && (labels.i[*c] as u32) < i {
            *c += 1;
        }
        let base = 2 * (l + 1);
        if *c >= end || labels.i[*c] as u32 != i {
            return Err(base);
        }
        if *c + 1 >= end || labels.i[*c + 1] as u32 != i + 1 {
            return Err(base + 1);
        }
        rs[base] = *c;
        rs[base + 1] = *c + 1;
    }
    Ok(rs)
}

/// The cube of corner rows `rs` when all eight are signed and mixed.
fn signed_cube(labels: &Labels, rs: [usize; 8]) -> Option<Cube> {
    let mut case = 0u8;
    for (c, &r) in rs.iter().enumerate() {
        match labels.label[r] {
            NULL => return None,
            INSIDE => case |= 1 << c,
            _ => {}
        }
    }
    (case != 0 && case != 255).then(|| Cube {
        case,
        rows: rs.map(|r| r as u32),
    })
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
