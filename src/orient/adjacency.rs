//! Which faces continue which across their edges: shared manifold edges, and for polygon
//! soups the boundary edges that nearly coincide with exactly one other boundary edge.
//!
//! An edge used by exactly two faces joins them (found through the faces around each vertex). An edge used once is a boundary edge; a
//! soup (every triangle on its own vertices) has only those, so boundary edges are matched
//! geometrically too: two boundary edges whose endpoints lie within [`SOUP_TOLERANCE`] of
//! each other's (relative to the longer edge) join their faces, as if the soup had been
//! welded. An edge with more than one match, like an edge used by three or more faces, joins
//! nothing (non-manifold). The joins are only used to orient faces consistently; the mesh
//! itself is not changed.

use super::incidence::Incidence;
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// Endpoints of two soup edges closer than this times the longer edge's length match.
pub const SOUP_TOLERANCE: f64 = 1e-3;

/// No face across this slot.
pub const NONE: u32 = u32::MAX;

/// The faces across each edge slot of each face (slot `e` is the edge from corner `e` to
/// corner `e + 1`), and how their windings relate.
pub struct Adjacency {
    /// Per face and slot: the face across, or [`NONE`].
    pub across: Vec<[u32; 3]>,
    /// Per face and slot: true when the face across runs the shared edge the same way
    /// (their windings disagree: one of the two must flip to agree).
    pub same_direction: Vec<[bool; 3]>,
    /// Per face: slots with no face across (boundary or non-manifold edges).
    pub open_slots: Vec<u8>,
}

impl Adjacency {
    /// [`Adjacency::build`] with the incidence built here.
    pub fn of(pos: &[DVec3], tris: &[[u32; 3]]) -> Self {
        Self::build(pos, tris, &Incidence::build(tris, pos.len()))
    }

    /// Joins across shared manifold edges, then across matching soup edges; `inc` is the
    /// incidence of `tris` over the vertices of `pos`.
    pub fn build(pos: &[DVec3], tris: &[[u32; 3]], inc: &Incidence) -> Self {
        let mut adj = Adjacency {
            across: vec![[NONE; 3]; tris.len()],
            same_direction: vec![[false; 3]; tris.len()],
            open_slots: vec![0; tris.len()],
        };
        let boundary = adj.join_shared_edges(tris, inc);
        adj.join_soup_edges(pos, tris, &boundary);
        for (f, a) in adj.across.iter().enumerate() {
            adj.open_slots[f] = a.iter().filter(|&&g| g == NONE).count() as u8;
        }
        adj
    }

    fn link(&mut self, (f, e): (u32, usize), (g, k): (u32, usize), same: bool) {
        self.across[f as usize][e] = g;
        self.across[g as usize][k] = f;
        self.same_direction[f as usize][e] = same;
        self.same_direction[g as usize][k] = same;
    }

    /// Links faces across edges used exactly twice; returns the boundary edges (used once)
    /// as (face, slot). Each face finds the other faces of its edges among the faces around
    /// the edge's first vertex, in parallel.
    fn join_shared_edges(&mut self, tris: &[[u32; 3]], inc: &Incidence) -> Vec<(u32, usize)> {
        let found: Vec<[Across; 3]> = tris
            .par_iter()
            .enumerate()
            .map(|(f, t)| [0, 1, 2].map(|e| across(inc, tris, f as u32, t[e], t[(e + 1) % 3])))
            .collect();
        let mut boundary = Vec::new();
        for (f, slots) in found.iter().enumerate() {
            for (e, a) in slots.iter().enumerate() {
                match *a {
                    Across::Face(g, same) => {
                        self.across[f][e] = g;
                        self.same_direction[f][e] = same;
                    }
                    Across::Boundary => boundary.push((f as u32, e)),
                    Across::NonManifold => {}
                }
            }
        }
        boundary
    }

    /// Links boundary edges that nearly coincide with exactly one other boundary edge.
    fn join_soup_edges(&mut self, pos: &[DVec3], tris: &[[u32; 3]], boundary: &[(u32, usize)]) {
        let soup = SoupEdges::new(pos, tris, boundary);
        let Some(soup) = soup else { return };
        let matches: Vec<Option<(usize, bool)>> =
            (0..boundary.len()).map(|i| soup.only_match(i)).collect();
        for (i, m) in matches.iter().enumerate() {
            if let Some((j, same)) = *m {
                // Mutual matches only, linked once.
                if i < j && matches[j].map(|(k, _)| k) == Some(i) {
                    self.link(boundary[i], boundary[j], same);
                }
            }
        }
    }
}

/// Boundary edges hashed by their midpoints, for finding near-coincident pairs.
struct SoupEdges {
    ends: Vec<(DVec3, DVec3)>,
    faces: Vec<u32>,
    grid: HashMap<[i64; 3], Vec<u32>>,
    cell: f64,
}

impl SoupEdges {
    /// `None` when there is nothing to match (fewer than two edges, or all of zero length).
    fn new(pos: &[DVec3], tris: &[[u32; 3]], boundary: &[(u32, usize)]) -> Option<Self> {
        if boundary.len() < 2 {
            return None;
        }
        let ends: Vec<(DVec3, DVec3)> = boundary
            .iter()
            .map(|&(f, e)| {
                let t = tris[f as usize];
                (pos[t[e] as usize], pos[t[(e + 1) % 3] as usize])
            })
            .collect();
        let longest = ends.iter().map(|(a, b)| a.distance(*b)).fold(0.0, f64::max);
        let cell = 2.0 * SOUP_TOLERANCE * longest;
        if !(cell > 0.0 && cell.is_finite()) {
            return None;
        }
        let mut soup = SoupEdges {
            faces: boundary.iter().map(|b| b.0).collect(),
            grid: HashMap::with_capacity(boundary.len()),
            ends,
            cell,
        };
        for i in 0..soup.ends.len() {
            let k = soup.key(i);
            soup.grid.entry(k).or_default().push(i as u32);
        }
        Some(soup)
    }

    fn key(&self, i: usize) -> [i64; 3] {
        let (a, b) = self.ends[i];
        ((a + b) * 0.5 / self.cell).floor().as_i64vec3().to_array()
    }

    /// The one boundary edge of another face that edge `i` nearly coincides with, and
    /// whether it runs the same way; `None` when there is none or more than one.
    fn only_match(&self, i: usize) -> Option<(usize, bool)> {
        let (a, b) = self.ends[i];
        let k = self.key(i);
        let mut found = None;
        for d in neighbour_offsets() {
            let cell = [k[0] + d[0], k[1] + d[1], k[2] + d[2]];
            for &j in self.grid.get(&cell).into_iter().flatten() {
                let j = j as usize;
                if self.faces[j] == self.faces[i] {
                    continue;
                }
                let (c, e) = self.ends[j];
                let tol = SOUP_TOLERANCE * a.distance(b).max(c.distance(e));
                let opposite = a.distance(e) <= tol && b.distance(c) <= tol;
                let same = a.distance(c) <= tol && b.distance(e) <= tol;
                if opposite || same {
                    if found.is_some() {
                        return None;
                    }
                    found = Some((j, same && !opposite));
                }
            }
        }
        found
    }
}

fn neighbour_offsets() -> impl Iterator<Item = [i64; 3]> {
    (0..27).map(|n| [n % 3 - 1, n / 3 % 3 - 1, n / 9 - 1])
}

/// What lies across one edge of a face.
#[derive(Clone, Copy)]
enum Across {
    /// Exactly one other face, and whether it runs the edge the same way.
    Face(u32, bool),
    /// No other face.
    Boundary,
    /// Two or more other faces.
    NonManifold,
}

/// The faces other than `f` that use the edge from `a` to `b`, found among the faces around
/// `a`.
fn across(inc: &Incidence, tris: &[[u32; 3]], f: u32, a: u32, b: u32) -> Across {
    let mut found = Across::Boundary;
    for &g in inc.of(a) {
        if g == f {
            continue;
        }
        let t = tris[g as usize];
        let Some(k) = (0..3).find(|&k| t[k] == a) else {
            continue;
        };
        let same = t[(k + 1) % 3] == b;
        if !same && t[(k + 2) % 3] != b {
            continue;
        }
        if !matches!(found, Across::Boundary) {
            return Across::NonManifold;
        }
        found = Across::Face(g, same);
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_soup(flip_second: bool, gap: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        // Two triangles of a unit square on their own vertices, the second shifted by `gap`.
        let g = DVec3::splat(gap);
        let pos = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 0.0) + g,
            DVec3::new(1.0, 1.0, 0.0) + g,
            DVec3::new(0.0, 1.0, 0.0) + g,
        ];
        let second = if flip_second { [3, 5, 4] } else { [3, 4, 5] };
        (pos, vec![[0, 1, 2], second])
    }

    #[test]
    fn soup_edges_within_tolerance_join_with_their_winding_relation() {
        let (pos, tris) = square_soup(false, 1e-5);
        let adj = Adjacency::of(&pos, &tris);
        assert_eq!(adj.across[0][2], 1);
        assert!(!adj.same_direction[0][2]);
        let (pos, tris) = square_soup(true, 1e-5);
        let adj = Adjacency::of(&pos, &tris);
        assert_eq!(adj.across[0][2], 1);
        assert!(adj.same_direction[0][2]);
        assert_eq!(adj.open_slots, vec![2, 2]);
    }

    #[test]
    fn soup_edges_beyond_tolerance_stay_apart() {
        let (pos, tris) = square_soup(false, 1e-2);
        let adj = Adjacency::of(&pos, &tris);
        assert_eq!(adj.open_slots, vec![3, 3]);
    }

    #[test]
    fn shared_edges_join_and_three_faces_on_an_edge_join_nothing() {
        let pos = vec![DVec3::ZERO; 5];
        let adj = Adjacency::of(&pos, &[[0, 1, 2], [1, 0, 3]]);
        assert_eq!(adj.across[0][0], 1);
        assert!(!adj.same_direction[0][0]);
        let adj = Adjacency::of(&pos, &[[0, 1, 2], [1, 0, 3], [0, 1, 4]]);
        assert!(adj.across.iter().all(|a| a[0] == NONE));
    }
}
