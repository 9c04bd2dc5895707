//! Connected parts of a mesh (faces joined by [`Adjacency`]), each with a consistent winding.
//!
//! A part is grown breadth first from its lowest face; every face gets its winding relative
//! to that first face (+1 as loaded agrees, -1 reversed), read across each joined edge. A
//! part is then oriented as a whole: all its faces keep their relative winding. On a
//! non-orientable surface (a Möbius strip) the search still ends, with one seam.

use super::adjacency::{Adjacency, NONE};
use crate::geometry::vertices;
use glam::DVec3;

/// One connected part.
pub struct Part {
    /// Its faces, ascending.
    pub faces: Vec<u32>,
    /// True when no edge of it is a boundary or non-manifold edge.
    pub closed: bool,
    /// Total length of its edges with no face across (boundary or non-manifold).
    pub open_length: f64,
    /// Its area.
    pub area: f64,
}

/// A part whose open edges are at most this long, relative to the square root of its
/// area, counts as nearly closed: its holes are small next to it (a sphere missing a
/// triangle, not a sheet or a garment).
pub const NEARLY_CLOSED: f64 = 0.25;

impl Part {
    /// Closed, or with holes small next to it (see [`NEARLY_CLOSED`]).
    pub fn nearly_closed(&self) -> bool {
        self.closed || self.open_length <= NEARLY_CLOSED * self.area.sqrt()
    }
}

/// Every part of a mesh, which part each face is in, and each face's winding relative to
/// its part's first face.
pub struct Parts {
    /// The parts, ordered by their first face.
    pub parts: Vec<Part>,
    /// Per face, the index of its part.
    pub part_of: Vec<u32>,
    /// Per face, +1 when its loaded winding agrees with its part's first face, else -1.
    pub relative: Vec<i8>,
}

impl Parts {
    /// Grows the parts of the mesh `pos`, `tris` over `adj`.
    pub fn build(adj: &Adjacency, pos: &[DVec3], tris: &[[u32; 3]]) -> Self {
        let n = adj.across.len();
        let mut part_of = vec![u32::MAX; n];
        let mut relative = vec![0i8; n];
        let mut parts = Vec::new();
        let mut queue = std::collections::VecDeque::new();
        for seed in 0..n {
            if part_of[seed] != u32::MAX {
                continue;
            }
            let k = parts.len() as u32;
            part_of[seed] = k;
            relative[seed] = 1;
            queue.push_back(seed as u32);
            let mut faces = Vec::new();
            let (mut open, mut open_length, mut area) = (0u64, 0.0, 0.0);
            while let Some(f) = queue.pop_front() {
                faces.push(f);
                let f = f as usize;
                open += u64::from(adj.open_slots[f]);
                let [a, b, c] = vertices(pos, tris[f]);
                area += 0.5 * (b - a).cross(c - a).length();
                for e in 0..3 {
                    let g = adj.across[f][e];
                    if g == NONE {
                        let (p, q) = (tris[f][e], tris[f][(e + 1) % 3]);
                        open_length += pos[p as usize].distance(pos[q as usize]);
                    }
                    if g == NONE || part_of[g as usize] != u32::MAX {
                        continue;
                    }
                    part_of[g as usize] = k;
                    let flip = if adj.same_direction[f][e] { -1 } else { 1 };
                    relative[g as usize] = relative[f] * flip;
                    queue.push_back(g);
                }
            }
            faces.sort_unstable();
            parts.push(Part {
                closed: open == 0,
                open_length,
                area,
                faces,
            });
        }
        Parts {
            parts,
            part_of,
            relative,
        }
    }
}

/// Signed volume of the faces `faces` (face `f` read with winding `sign(f)`, +1 as loaded)
/// measured from the centroid of their vertices: exact for a closed part, and for a nearly
/// closed one the volume with its holes closed by cones to that centroid (so it does not
/// depend on where the part is).
pub fn centred_volume(
    pos: &[DVec3],
    tris: &[[u32; 3]],
    faces: &[u32],
    sign: impl Fn(u32) -> i8,
) -> f64 {
    let mut c = DVec3::ZERO;
    for &f in faces {
        for v in tris[f as usize] {
            c += pos[v as usize];
        }
    }
    c /= (3 * faces.len()).max(1) as f64;
    faces
        .iter()
        .map(|&f| {
            let [a, b, d] = tris[f as usize].map(|v| pos[v as usize] - c);
            sign(f) as f64 * a.dot(b.cross(d)) / 6.0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_strip_with_reversed_faces_is_one_part_with_relative_windings() {
        // Four faces of a strip, the middle two reversed.
        let pos: Vec<DVec3> = (0..6)
            .map(|i| DVec3::new(i as f64 * 0.5, (i % 2) as f64, 0.0))
            .collect();
        let tris = [[0, 1, 2], [1, 2, 3], [2, 3, 4], [4, 3, 5]];
        let parts = Parts::build(&Adjacency::of(&pos, &tris), &pos, &tris);
        assert_eq!(parts.parts.len(), 1);
        assert_eq!(parts.relative, vec![1, -1, 1, 1]);
        assert!(!parts.parts[0].closed);
    }
}
