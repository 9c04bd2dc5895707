//! Procedural test shapes with known geometry: sphere, torus, open cylinder, parallel planes,
//! wedge, box.

use crate::geometry::{box_corner, box_triangles};
use crate::mesh::Mesh;
use crate::mesh::faces::FaceData;
use glam::DVec3;
use std::f64::consts::PI;

/// A closed axis-aligned box from `lo` to `hi`, 8 vertices and 12 triangles, outward winding
/// (corners numbered as in [`box_corner`]).
pub fn cuboid(lo: [f32; 3], hi: [f32; 3]) -> Mesh {
    let (l, h) = (
        DVec3::from(lo.map(f64::from)),
        DVec3::from(hi.map(f64::from)),
    );
    let mut m = Mesh::default();
    for i in 0..8 {
        m.positions.push(box_corner(i, l, h).as_vec3().to_array());
    }
    m.triangles.extend(box_triangles());
    m
}

/// A closed UV sphere of `radius` centred at the origin, `seg` segments around and
/// `rings` from pole to pole, outward winding.
pub fn sphere(radius: f64, seg: u32, rings: u32) -> Mesh {
    let mut m = Mesh::default();
    m.positions.push([0.0, 0.0, radius as f32]);
    for r in 1..rings {
        let th = PI * r as f64 / rings as f64;
        for s in 0..seg {
            let ph = 2.0 * PI * s as f64 / seg as f64;
            m.positions.push(
                [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()].map(|c| (c * radius) as f32),
            );
        }
    }
    m.positions.push([0.0, 0.0, -radius as f32]);
    let south = m.positions.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * seg + (s % seg);
    for s in 0..seg {
        m.triangles.push([0, ring(1, s), ring(1, s + 1)]);
        m.triangles
            .push([south, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    for r in 1..rings - 1 {
        for s in 0..seg {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r, s + 1),
                ring(r + 1, s),
                ring(r + 1, s + 1),
            );
            m.triangles.push([a, c, d]);
            m.triangles.push([a, d, b]);
        }
    }
    m
}

/// A closed torus about the z axis: tube centre radius `major`, tube radius `minor`.
pub fn torus(major: f64, minor: f64, seg: u32, tube: u32) -> Mesh {
    let mut m = Mesh::default();
    for s in 0..seg {
        let u = 2.0 * PI * s as f64 / seg as f64;
        for t in 0..tube {
            let v = 2.0 * PI * t as f64 / tube as f64;
            let r = major + minor * v.cos();
            m.positions
                .push([r * u.cos(), r * u.sin(), minor * v.sin()].map(|c| c as f32));
        }
    }
    let id = |s: u32, t: u32| (s % seg) * tube + (t % tube);
    for s in 0..seg {
        for t in 0..tube {
            let (a, b, c, d) = (id(s, t), id(s + 1, t), id(s, t + 1), id(s + 1, t + 1));
            m.triangles.push([a, b, d]);
            m.triangles.push([a, d, c]);
        }
    }
    m
}

/// An open cylinder (no caps) about the z axis, normals pointing away from the axis.
pub fn open_cylinder(radius: f64, height: f64, seg: u32, rows: u32) -> Mesh {
    let mut m = Mesh::default();
    for r in 0..=rows {
        let z = -height / 2.0 + height * r as f64 / rows as f64;
        for s in 0..seg {
            let u = 2.0 * PI * s as f64 / seg as f64;
            m.positions
                .push([radius * u.cos(), radius * u.sin(), z].map(|c| c as f32));
        }
    }
    let id = |r: u32, s: u32| r * seg + (s % seg);
    for r in 0..rows {
        for s in 0..seg {
            let (a, b, c, d) = (id(r, s), id(r, s + 1), id(r + 1, s), id(r + 1, s + 1));
            m.triangles.push([a, b, d]);
            m.triangles.push([a, d, c]);
        }
    }
    m
}

/// Two parallel squares of side `side` in the planes `z = z0` and `z = z1`, each split
/// into `n * n * 2` triangles, normals `+z`.
pub fn parallel_planes(side: f64, z0: f64, z1: f64, n: u32) -> Mesh {
    let mut m = Mesh::default();
    for z in [z0, z1] {
        let base = m.positions.len() as u32;
        for y in 0..=n {
            for x in 0..=n {
                m.positions.push(
                    [
                        -side / 2.0 + side * x as f64 / n as f64,
                        -side / 2.0 + side * y as f64 / n as f64,
                        z,
                    ]
                    .map(|c| c as f32),
                );
            }
        }
        for y in 0..n {
            for x in 0..n {
                let v = base + y * (n + 1) + x;
                m.triangles.push([v, v + 1, v + n + 2]);
                m.triangles.push([v, v + n + 2, v + n + 1]);
            }
        }
    }
    m
}

/// A closed triangular prism whose cross-section is an isosceles triangle with apex
/// angle `apex_deg` at the origin, opening towards `+x` to length `len`, extruded along
/// z over `[-depth/2, depth/2]`; outward winding. Its apex edge is a sharp feature.
pub fn wedge(apex_deg: f64, len: f64, depth: f64) -> Mesh {
    let half = (apex_deg / 2.0).to_radians();
    let (bx, by) = (len * half.cos(), len * half.sin());
    let z = depth / 2.0;
    let pts = [
        [0.0, 0.0, -z],
        [bx, -by, -z],
        [bx, by, -z],
        [0.0, 0.0, z],
        [bx, -by, z],
        [bx, by, z],
    ];
    let positions = pts.iter().map(|p| p.map(|c| c as f32)).collect();
    let triangles = vec![
        [0, 2, 1],
        [3, 4, 5],
        [0, 1, 4],
        [0, 4, 3],
        [1, 2, 5],
        [1, 5, 4],
        [2, 0, 3],
        [2, 3, 5],
    ];
    Mesh {
        positions,
        triangles,
        ..Default::default()
    }
}

/// Splits every triangle into four at its edge midpoints (shared midpoints are shared
/// vertices), keeping the surface and winding: `levels` rounds multiply the face count by
/// `4^levels`. Used to make large benchmark meshes from small real ones.
pub fn subdivide(mesh: &Mesh, levels: u32) -> Mesh {
    let mut m = mesh.clone();
    for _ in 0..levels {
        let mut mid: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
        let mut tris = Vec::with_capacity(m.triangles.len() * 4);
        for t in &m.triangles {
            let mut e = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let key = (a.min(b), a.max(b));
                e[k] = *mid.entry(key).or_insert_with(|| {
                    let (pa, pb) = (m.positions[a as usize], m.positions[b as usize]);
                    m.positions.push([0, 1, 2].map(|i| (pa[i] + pb[i]) * 0.5));
                    m.positions.len() as u32 - 1
                });
            }
            tris.push([t[0], e[0], e[2]]);
            tris.push([e[0], t[1], e[1]]);
            tris.push([e[2], e[1], t[2]]);
            tris.push([e[0], e[1], e[2]]);
        }
        m.triangles = tris;
        m.faces = subdivided_faces(&m.faces);
    }
    m
}

/// The per-face data of the four children of every face, in [`subdivide`]'s order: the
/// parent's authored normal and material, and its texture coordinates at the children's
/// corners (midpoints of the parent's).
fn subdivided_faces(faces: &FaceData) -> FaceData {
    let parents = faces
        .normals
        .len()
        .max(faces.uvs.len())
        .max(faces.material.len());
    let repeated: Vec<u32> = (0..parents as u32).flat_map(|f| [f; 4]).collect();
    let mut out = faces.select(&repeated);
    let mid = |a: [f32; 2], b: [f32; 2]| [(a[0] + b[0]) * 0.5, (a[1] + b[1]) * 0.5];
    out.uvs = faces
        .uvs
        .iter()
        .flat_map(|&[a, b, c]| {
            let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
            [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
        })
        .collect();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subdividing_keeps_the_face_data_face_parallel() {
        let mut m = cuboid([0.0; 3], [1.0; 3]);
        let n = m.triangles.len();
        m.faces.normals = vec![[0.0, 0.0, 1.0]; n];
        m.faces.material = (0..n as u32).collect();
        m.faces.uvs = vec![[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]; n];
        let s = subdivide(&m, 2);
        assert_eq!(s.triangles.len(), 16 * n);
        assert_eq!(s.faces.normals.len(), 16 * n);
        assert_eq!(s.faces.material[..16], [0; 16]);
        assert_eq!(s.faces.material[16], 1);
        // The first grandchild keeps the parent's first corner and the quarter points.
        assert_eq!(s.faces.uvs[0], [[0.0, 0.0], [0.25, 0.0], [0.0, 0.25]]);
        assert!(
            subdivide(&cuboid([0.0; 3], [1.0; 3]), 1)
                .faces
                .uvs
                .is_empty()
        );
    }

    #[test]
    fn closed_shapes_have_outward_winding_and_right_volume() {
        let s = sphere(0.4, 64, 32);
        let v = s.signed_volume();
        let exact = 4.0 / 3.0 * PI * 0.4f64.powi(3);
        assert!(v > 0.97 * exact && v < exact, "{v} vs {exact}");
        let t = torus(0.3, 0.1, 64, 32);
        let exact = 2.0 * PI * PI * 0.3 * 0.1 * 0.1;
        let v = t.signed_volume();
        assert!(v > 0.97 * exact && v < exact * 1.001, "{v} vs {exact}");
        let w = wedge(15.0, 1.0, 0.5);
        let half = 7.5f64.to_radians();
        let exact = half.cos() * half.sin() * 0.5;
        assert!((w.signed_volume() - exact).abs() < 1e-6);
        let sub = subdivide(&s, 2);
        assert_eq!(sub.triangles.len(), s.triangles.len() * 16);
        assert!((sub.signed_volume() - s.signed_volume()).abs() < 1e-4);
    }
}
