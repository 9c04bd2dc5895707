//! Repairs what breaks the later stages: welds identical vertices, drops degenerate and duplicated faces.

use crate::mesh::Mesh;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::collections::hash_map::Entry;

/// What cleaning changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CleanStats {
    /// Vertices before cleaning.
    pub vertices_in: u64,
    /// Vertices kept (referenced and distinct).
    pub vertices_out: u64,
    /// Faces before cleaning.
    pub faces_in: u64,
    /// Faces kept.
    pub faces_out: u64,
    /// Faces dropped because two of their corners are the same vertex after welding,
    /// or their area is exactly zero.
    pub degenerate: u64,
    /// Faces dropped because an earlier face has the same three vertices in the same
    /// cyclic order.
    pub duplicate: u64,
    /// Face pairs kept that have the same three vertices in opposite order
    /// (double-sided geometry; the orientation stage merges them).
    pub opposite_pairs: u64,
}

impl CleanStats {
    /// Vertices merged into another at the same position, or unreferenced.
    pub fn vertices_removed(&self) -> u64 {
        self.vertices_in - self.vertices_out
    }
}

/// Errors of cleaning.
#[derive(Debug, thiserror::Error)]
pub enum CleanError {
    /// A face uses a vertex with a NaN or infinite coordinate.
    #[error(
        "face {} uses vertex {} (both counted from 1 in load order), whose position {value:?} is not finite",
        face + 1,
        vertex + 1
    )]
    NonFinite {
        /// Index of the vertex (0-based).
        vertex: u32,
        /// Its position.
        value: [f32; 3],
        /// A face that uses it (0-based).
        face: usize,
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {vertex} but there are {count} vertices")]
    IndexOutOfRange {
        /// Face index.
        face: usize,
        /// Bad vertex index.
        vertex: u32,
        /// Number of vertices.
        count: usize,
    },
    /// Nothing is left after cleaning.
    #[error("no faces left after cleaning ({0} faces in, all degenerate or duplicated)")]
    NothingLeft(u64),
}

/// Cleans `mesh`: welds vertices whose positions are bit-identical (with `-0.0 == 0.0`),
/// drops unreferenced vertices, degenerate faces and repeated faces. Face order is kept.
pub fn clean(mesh: &Mesh) -> Result<(Mesh, CleanStats), CleanError> {
    let mut stats = CleanStats {
        vertices_in: mesh.positions.len() as u64,
        faces_in: mesh.triangles.len() as u64,
        ..Default::default()
    };
    let count = mesh.positions.len();
    let key = |p: [f32; 3]| p.map(|c| if c == 0.0 { 0u32 } else { c.to_bits() });
    let mut remap: Vec<u32> = vec![u32::MAX; count];
    let mut by_pos: HashMap<[u32; 3], u32> = HashMap::with_capacity(count);
    let mut positions: Vec<[f32; 3]> = Vec::with_capacity(count);
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(mesh.triangles.len());
    let mut seen: HashMap<[u32; 3], bool> = HashMap::with_capacity(mesh.triangles.len());
    let mut kept_faces: Vec<u32> = Vec::with_capacity(mesh.triangles.len());
    for (f, t) in mesh.triangles.iter().enumerate() {
        let mut out = [0u32; 3];
        for (slot, &v) in t.iter().enumerate() {
            if v as usize >= count {
                return Err(CleanError::IndexOutOfRange {
                    face: f,
                    vertex: v,
                    count,
                });
            }
            if remap[v as usize] == u32::MAX {
                let p = mesh.positions[v as usize];
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(CleanError::NonFinite {
                        vertex: v,
                        value: p,
                        face: f,
                    });
                }
                let id = match by_pos.entry(key(p)) {
                    Entry::Occupied(e) => *e.get(),
                    Entry::Vacant(e) => {
                        positions.push(p);
                        *e.insert(positions.len() as u32 - 1)
                    }
                };
                remap[v as usize] = id;
            }
            out[slot] = remap[v as usize];
        }
        if out[0] == out[1] || out[1] == out[2] || out[0] == out[2] || zero_area(&positions, out) {
            stats.degenerate += 1;
            continue;
        }
        let canon = canonical(out);
        match seen.entry(canon) {
            Entry::Occupied(_) => {
                stats.duplicate += 1;
                continue;
            }
            Entry::Vacant(e) => {
                e.insert(true);
            }
        }
        if seen.contains_key(&canonical([out[0], out[2], out[1]])) {
            stats.opposite_pairs += 1;
        }
        triangles.push(out);
        kept_faces.push(f as u32);
    }
    // Vertices referenced only by dropped faces stay; drop them too.
    let mut used = vec![false; positions.len()];
    for t in &triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    if used.iter().any(|u| !u) {
        let mut new_index = vec![u32::MAX; positions.len()];
        let mut kept = Vec::with_capacity(positions.len());
        for (i, p) in positions.iter().enumerate() {
            if used[i] {
                new_index[i] = kept.len() as u32;
                kept.push(*p);
            }
        }
        for t in &mut triangles {
            *t = t.map(|v| new_index[v as usize]);
        }
        positions = kept;
    }
    stats.vertices_out = positions.len() as u64;
    stats.faces_out = triangles.len() as u64;
    if triangles.is_empty() {
        return Err(CleanError::NothingLeft(stats.faces_in));
    }
    Ok((
        Mesh {
            positions,
            triangles,
            faces: mesh.faces.select(&kept_faces),
        },
        stats,
    ))
}

/// The rotation of `t` that starts with its smallest index (winding kept).
fn canonical(t: [u32; 3]) -> [u32; 3] {
    let m = if t[0] <= t[1] && t[0] <= t[2] {
        0
    } else if t[1] <= t[2] {
        1
    } else {
        2
    };
    [t[m], t[(m + 1) % 3], t[(m + 2) % 3]]
}

fn zero_area(p: &[[f32; 3]], t: [u32; 3]) -> bool {
    let [a, b, c] = t.map(|v| p[v as usize].map(f64::from));
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let n = [
        u[1] * w[2] - u[2] * w[1],
        u[2] * w[0] - u[0] * w[2],
        u[0] * w[1] - u[1] * w[0],
    ];
    n == [0.0; 3]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welds_and_drops() {
        // Two triangles of a square as a soup, plus a duplicate, a reversed copy,
        // a collinear face and a face with a repeated vertex.
        let mesh = Mesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [-0.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
                [2.0, 0.0, 0.0],
                [9.0, 9.0, 9.0],
            ],
            triangles: vec![
                [0, 1, 2],
                [3, 4, 5],
                [1, 2, 0],
                [0, 2, 1],
                [0, 1, 6],
                [0, 0, 5],
            ],
            ..Default::default()
        };
        let (m, s) = clean(&mesh).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 1]]);
        assert_eq!(s.duplicate, 1);
        assert_eq!(s.degenerate, 2);
        assert_eq!(s.opposite_pairs, 1);
        assert_eq!(s.vertices_removed(), 4);
    }

    #[test]
    fn rejects_bad_vertices() {
        let mesh = Mesh {
            positions: vec![[0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            ..Default::default()
        };
        let e = clean(&mesh).unwrap_err().to_string();
        assert!(
            e.contains("face 1 uses vertex 2") && e.contains("not finite"),
            "{e}"
        );
        let mesh = Mesh {
            positions: vec![[0.0; 3]],
            triangles: vec![[0, 0, 0]],
            ..Default::default()
        };
        assert!(matches!(clean(&mesh), Err(CleanError::NothingLeft(1))));
    }
}
