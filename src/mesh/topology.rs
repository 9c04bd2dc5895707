//! Counts a triangle mesh's edges, boundary loops, components and Euler characteristic.

use crate::mesh::Mesh;
use serde::Serialize;
use std::collections::HashMap;

/// Topological counts of a triangle mesh.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Topology {
    /// Vertices used by a triangle.
    pub vertices: usize,
    /// Distinct undirected edges.
    pub edges: usize,
    /// Triangles.
    pub faces: usize,
    /// Edges used by exactly one triangle.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub nonmanifold_edges: usize,
    /// Interior edges whose two triangles traverse them in the same direction.
    pub misoriented_edges: usize,
    /// Closed loops formed by the boundary edges.
    pub boundary_loops: usize,
    /// Connected components (triangles sharing an edge).
    pub components: usize,
    /// `V - E + F`.
    pub euler: i64,
}

impl Topology {
    /// Closed (no boundary edge), manifold and consistently oriented.
    pub fn is_closed_manifold(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0 && self.misoriented_edges == 0
    }
}

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        parent[ra.max(rb) as usize] = ra.min(rb);
    }
}

/// Computes the [`Topology`] of `mesh`.
pub fn topology(mesh: &Mesh) -> Topology {
    // (min, max) -> (uses, forward uses, first face)
    let mut edges: HashMap<(u32, u32), (u32, u32, u32)> =
        HashMap::with_capacity(mesh.triangles.len() * 3 / 2 + 1);
    let mut used = vec![false; mesh.positions.len()];
    let mut face_parent: Vec<u32> = (0..mesh.triangles.len() as u32).collect();
    for (f, t) in mesh.triangles.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            used[a as usize] = true;
            let key = (a.min(b), a.max(b));
            let entry = edges.entry(key).or_insert((0, 0, f as u32));
            entry.0 += 1;
            if a < b {
                entry.1 += 1;
            }
            let first = entry.2;
            union(&mut face_parent, first, f as u32);
        }
    }
    let mut topo = Topology {
        vertices: used.iter().filter(|&&u| u).count(),
        edges: edges.len(),
        faces: mesh.triangles.len(),
        ..Default::default()
    };
    // Boundary loops: components of the graph of boundary edges.
    let mut vparent: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    let mut boundary_vertices = Vec::new();
    for (&(a, b), &(uses, forward, _)) in &edges {
        match uses {
            1 => {
                topo.boundary_edges += 1;
                union(&mut vparent, a, b);
                boundary_vertices.push(a);
                boundary_vertices.push(b);
            }
            2 => {
                if forward != 1 {
                    topo.misoriented_edges += 1;
                }
            }
            _ => topo.nonmanifold_edges += 1,
        }
    }
    let mut roots: Vec<u32> = boundary_vertices
        .iter()
        .map(|&v| find(&mut vparent, v))
        .collect();
    roots.sort_unstable();
    roots.dedup();
    topo.boundary_loops = roots.len();
    let mut froots: Vec<u32> = (0..mesh.triangles.len() as u32)
        .map(|f| find(&mut face_parent, f))
        .collect();
    froots.sort_unstable();
    froots.dedup();
    topo.components = froots.len();
    topo.euler = topo.vertices as i64 - topo.edges as i64 + topo.faces as i64;
    topo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tetrahedron_and_open_square() {
        let tet = Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
            ..Default::default()
        };
        let t = topology(&tet);
        assert_eq!((t.euler, t.components, t.boundary_loops), (2, 1, 0));
        assert!(t.is_closed_manifold());
        let square = Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
            ..Default::default()
        };
        let t = topology(&square);
        assert_eq!((t.boundary_edges, t.boundary_loops, t.euler), (4, 1, 1));
        let flipped = Mesh {
            triangles: vec![[0, 1, 2], [0, 3, 2]],
            ..square
        };
        assert_eq!(topology(&flipped).misoriented_edges, 1);
    }
}
