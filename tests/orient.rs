//! Visibility orientation on real meshes with faces flipped on purpose.

mod common;

use common::*;
use gen_dataset::field::label::{INSIDE, NULL};
use gen_dataset::field::octree::lattice_point;
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::clean::clean;
use gen_dataset::orient::{OrientParams, orient};
use glam::DVec3;

/// A small deterministic generator (splitmix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn flip_some(mesh: &Mesh, fraction: f64, only_from: usize, seed: u64) -> (Mesh, usize) {
    let mut rng = Rng(seed);
    let mut m = mesh.clone();
    let mut n = 0;
    for t in m.triangles.iter_mut().skip(only_from) {
        if rng.unit() < fraction {
            t.swap(1, 2);
            n += 1;
        }
    }
    (m, n)
}

/// Same cyclic order of the same vertices.
fn same_winding(a: [u32; 3], b: [u32; 3]) -> bool {
    (0..3).any(|r| a == [b[r], b[(r + 1) % 3], b[(r + 2) % 3]])
}

fn agreement(reference: &Mesh, oriented: &Mesh, from: usize) -> f64 {
    assert_eq!(reference.triangles.len(), oriented.triangles.len());
    let agree = reference.triangles[from..]
        .iter()
        .zip(&oriented.triangles[from..])
        .filter(|(a, b)| same_winding(**a, **b))
        .count();
    agree as f64 / (reference.triangles.len() - from) as f64
}

fn check_restores(rel: &str) {
    let (original, _) = clean(&load_fixture(rel)).unwrap();
    let (flipped, n) = flip_some(&original, 0.3, 0, 7);
    assert!(n as f64 > 0.25 * original.triangles.len() as f64);
    let (oriented, stats, _) = orient(&flipped, &OrientParams::default());
    let a = agreement(&original, &oriented, 0);
    assert!(
        a >= 0.995,
        "{rel}: {:.4} of faces agree with the original ({stats:?})",
        a
    );
    assert!(stats.flipped > 0);
}

#[test]
fn spot_with_30_percent_flipped() {
    check_restores("classic/spot_triangulated.obj");
}

#[test]
fn truck_with_30_percent_flipped() {
    check_restores("gltf/CesiumMilkTruck.glb");
}

#[test]
fn garment_with_30_percent_flipped() {
    check_restores("garments/makehuman/female_casualsuit01.obj");
}

/// Inside test that does not depend on winding: parity of crossings along three rays.
fn inside_by_parity(p: DVec3, bvh: &gen_dataset::geometry::bvh::RayBvh) -> bool {
    let dirs = [
        DVec3::new(0.5773, 0.5774, 0.5773),
        DVec3::new(-0.31, 0.84, -0.44),
        DVec3::new(0.12, -0.35, 0.93),
    ];
    let mut odd = 0;
    for d in dirs {
        let d = d.normalize();
        let mut crossings = 0;
        let mut t0 = 0.0f32;
        while let Some((_, t)) = bvh.ray_hit(p, d, t0, 10.0) {
            crossings += 1;
            t0 = t + 1e-6;
        }
        odd += crossings % 2;
    }
    odd >= 2
}

#[test]
fn torus3_in_signs_agree_with_an_inside_test_after_orientation() {
    let mesh = load_fixture("topology/torus3_in.obj");
    let depth = 6;
    let l = label_at(&mesh, depth);
    assert!(
        l.orient.flipped > 0,
        "torus3_in has inconsistent winding: {:?}",
        l.orient
    );
    let pos = &l.normalised.positions;
    let tris = &l.normalised.triangles;
    let bvh = gen_dataset::geometry::bvh::RayBvh::build(pos, tris);
    let mut checked = 0;
    for r in 0..l.labels.len() {
        if l.labels.label[r] == NULL {
            continue;
        }
        let c = corner(&l.labels, r);
        let p = lattice_point(c[0], c[1], c[2], depth);
        if mesh_distance(p, pos, tris) <= 1e-6 {
            continue;
        }
        assert_eq!(
            l.labels.label[r] == INSIDE,
            inside_by_parity(p, &bvh),
            "corner {c:?}"
        );
        checked += 1;
    }
    assert!(checked > 1000, "{checked}");
}

fn cube(centre: f32, half: f32, flipped: bool) -> Mesh {
    let mut m = gen_dataset::mesh::procedural::sphere(1.0, 4, 2);
    m.positions.clear();
    m.triangles.clear();
    for i in 0..8u32 {
        let s = |b: u32| if i >> b & 1 == 1 { half } else { -half };
        m.positions
            .push([centre + s(0), centre + s(1), centre + s(2)]);
    }
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    for q in quads {
        let (a, b) = ([q[0], q[1], q[2]], [q[0], q[2], q[3]]);
        for mut t in [a, b] {
            if flipped {
                t.swap(1, 2);
            }
            m.triangles.push(t);
        }
    }
    m
}

#[test]
fn box_inside_a_box_is_consistent() {
    let mut mesh = cube(0.0, 1.0, false);
    mesh.append(&cube(0.1, 0.4, true));
    let (cleaned, _) = clean(&mesh).unwrap();
    let (oriented, stats, _) = orient(&cleaned, &OrientParams::default());
    let part = |from: usize, to: usize| Mesh {
        positions: oriented.positions.clone(),
        triangles: oriented.triangles[from..to].to_vec(),
        ..Default::default()
    };
    assert!(part(0, 12).signed_volume() > 0.0, "outer box: {stats:?}");
    assert!(
        part(12, 24).signed_volume() > 0.0,
        "inner box not outward: {stats:?}"
    );
    assert_eq!(stats.unseen, 12, "the inner box is enclosed: {stats:?}");
}

#[test]
fn double_sided_faces_become_one() {
    let (original, _) = clean(&load_fixture("classic/spot_triangulated.obj")).unwrap();
    let mut doubled = original.clone();
    for t in original.triangles.iter().step_by(10) {
        doubled.triangles.push([t[0], t[2], t[1]]);
    }
    let extra = doubled.triangles.len() - original.triangles.len();
    let (oriented, stats, _) = orient(&doubled, &OrientParams::default());
    assert_eq!(stats.double_sided_removed as usize, extra);
    assert!(agreement(&original, &oriented, 0) >= 0.995);
}

#[test]
fn non_orientable_inputs_do_not_crash() {
    // The shared non-manifold "nonoriented edge" plane pair.
    let (m, _) = clean(&load_fixture("topology/nonoriented_edge.obj")).unwrap();
    let (o, _, _) = orient(&m, &OrientParams::default());
    assert_eq!(o.triangles.len(), m.triangles.len());
    // A Möbius strip: every face is decided once; one seam is necessarily inconsistent.
    let (n, w) = (48u32, 4u32);
    let mut mobius = Mesh::default();
    for i in 0..n {
        let u = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..=w {
            let v = -0.3 + 0.6 * j as f64 / w as f64;
            let r = 1.0 + v * (u / 2.0).cos();
            mobius
                .positions
                .push([r * u.cos(), r * u.sin(), v * (u / 2.0).sin()].map(|c| c as f32));
        }
    }
    let id = |i: u32, j: u32| (i % n) * (w + 1) + j;
    for i in 0..n {
        for j in 0..w {
            // The strip closes with a half twist: the last column meets the first reversed.
            let (a, b) = if i + 1 == n {
                (id(0, w - j), id(0, w - j - 1))
            } else {
                (id(i + 1, j), id(i + 1, j + 1))
            };
            mobius.triangles.push([id(i, j), a, b]);
            mobius.triangles.push([id(i, j), b, id(i, j + 1)]);
        }
    }
    let (m, _) = clean(&mobius).unwrap();
    let (o, stats, _) = orient(&m, &OrientParams::default());
    assert_eq!(o.triangles.len(), m.triangles.len());
    assert_eq!(stats.unseen, 0, "{stats:?}");
    // And the whole pipeline labels it.
    let l = label_at(&mobius, 5);
    assert!(l.labels.counts()[0] > 0 && l.labels.counts()[2] > 0);
}

/// Fraction of the faces of nearly closed parts (at most 10% boundary edges) that lie in
/// parts of positive volume (measured from each part's centroid, holes closed by cones):
/// outward-facing parts.
fn outward_fraction(mesh: &Mesh) -> f64 {
    let (mut outward, mut all) = (0usize, 0usize);
    for part in gen_dataset::orient::parts::parts(&mesh.triangles) {
        if part.boundary_fraction > 0.1 {
            continue;
        }
        let pos: Vec<DVec3> = mesh
            .positions
            .iter()
            .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
            .collect();
        let v = gen_dataset::orient::parts::centred_volume(&pos, &mesh.triangles, &part.faces, &[]);
        all += part.faces.len();
        if v > 0.0 {
            outward += part.faces.len();
        }
    }
    outward as f64 / all as f64
}

#[test]
fn scene_furniture_is_restored_from_interior_viewpoints() {
    // The assembled 3dfront_mini room: its first 10 faces are architecture, the rest
    // furniture. Some of its furniture parts are modelled inside out, so "restored" means:
    // flipped faces come back to the orientation the unflipped scene gets, and nearly
    // closed furniture parts end up outward.
    let (mut original, _) = clean(&load_fixture("3dfront_mini/assembled_reference.obj")).unwrap();
    original.triangles = gen_dataset::orient::double_sided::merge(&original.triangles).0;
    let arch = 10;
    let (flipped, n) = flip_some(&original, 0.3, arch, 11);
    assert!(n > 1000);
    let (reference, _, _) = orient(&original, &OrientParams::default());
    let (oriented, stats, _) = orient(&flipped, &OrientParams::default());
    assert!(stats.interior_viewpoints > 0, "{stats:?}");
    let back = agreement(&reference, &oriented, arch);
    let source = outward_fraction(&original);
    let after = outward_fraction(&oriented);
    eprintln!(
        "flipped faces back: {back:.4}; outward nearly-closed faces: source {source:.3}, \
         oriented {after:.3} ({stats:?})"
    );
    assert!(back >= 0.99, "{back} ({stats:?})");
    assert!(after >= 0.99, "{after}");
    // The source's furniture is outward (all its votes are front votes), so the flipped
    // faces must come back to the source's winding too.
    let source_agreement = agreement(&original, &oriented, arch);
    assert!(source_agreement >= 0.99, "{source_agreement}");
    // The interior viewpoints see faces the exterior views cannot.
    let exterior_only = OrientParams {
        interior: false,
        ..OrientParams::default()
    };
    let (_, s2, _) = orient(&flipped, &exterior_only);
    assert!(stats.unseen < s2.unseen, "{stats:?} vs {s2:?}");
}
