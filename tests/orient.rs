//! Visibility orientation on real meshes, scenes and polygon soups with faces flipped on
//! purpose: the labels after orientation against the labels of the authored mesh.

use crate::common;

use common::*;
use gen_dataset::dataset::params::Params;
use gen_dataset::field::label::{INSIDE, Labels, NULL, OUTSIDE};
use gen_dataset::field::octree::lattice_point;
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::clean::clean;
use gen_dataset::mesh::normalise::Normalisation;
use gen_dataset::mesh::procedural;
use gen_dataset::orient::{OrientMode, OrientParams, orient};
use gen_dataset::run::process::{Labelled, label_mesh};
use gen_dataset::run::source::front3d::{SceneJob, assemble};
use glam::DVec3;
use serde_json::Value;
use std::collections::HashMap;
use std::fs;
use std::path::Path;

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

/// Reverses about `fraction` of the faces from `only_from` on.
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

/// The mesh as a polygon soup: every triangle on its own three vertices, shrunk towards
/// its centroid by 1e-4 of its size, so no two triangles share an edge or a vertex.
fn soup(mesh: &Mesh) -> Mesh {
    let mut out = Mesh::default();
    for t in &mesh.triangles {
        let p = t.map(|v| DVec3::from(mesh.positions[v as usize].map(f64::from)));
        let c = (p[0] + p[1] + p[2]) / 3.0;
        let base = out.positions.len() as u32;
        for q in p {
            let s = c + (q - c) * (1.0 - 1e-4);
            out.positions.push([s.x as f32, s.y as f32, s.z as f32]);
        }
        out.triangles.push([base, base + 1, base + 2]);
    }
    out
}

/// Same cyclic order of the same vertices.
fn same_winding(a: [u32; 3], b: [u32; 3]) -> bool {
    (0..3).any(|r| a == [b[r], b[(r + 1) % 3], b[(r + 2) % 3]])
}

/// Share of the faces from `from` on with the winding of `reference`.
fn agreement(reference: &Mesh, oriented: &Mesh, from: usize) -> f64 {
    assert_eq!(reference.triangles.len(), oriented.triangles.len());
    let agree = reference.triangles[from..]
        .iter()
        .zip(&oriented.triangles[from..])
        .filter(|(a, b)| same_winding(**a, **b))
        .count();
    agree as f64 / (reference.triangles.len() - from) as f64
}

/// Labels `mesh` at `depth` in the fixed box `bx`, oriented by `orient` (as a scene when
/// `scene`).
fn labelled(
    mesh: &Mesh,
    depth: u8,
    bx: ([f64; 3], [f64; 3]),
    mode: OrientMode,
    scene: bool,
) -> Labelled {
    let params = Params {
        depth,
        normalisation: Normalisation::Box {
            min: bx.0,
            max: bx.1,
        },
        orientation: OrientParams {
            mode,
            scene,
            ..OrientParams::default()
        },
        ..Params::default()
    };
    label_mesh(mesh, &params, "test mesh").expect("labels")
}

/// A cube around the mesh's bounds, 5% larger on each side: the same lattice for a mesh
/// and its variants.
fn box_around(mesh: &Mesh) -> ([f64; 3], [f64; 3]) {
    let (lo, hi) = mesh.bounds().unwrap();
    let c: Vec<f64> = (0..3).map(|a| 0.5 * (lo[a] + hi[a])).collect();
    let h = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max) * 0.55;
    (
        [c[0] - h, c[1] - h, c[2] - h],
        [c[0] + h, c[1] + h, c[2] + h],
    )
}

/// Share of the signed corners of `reference` that `got` labels the same (a corner `got`
/// does not have counts as different).
fn label_agreement(reference: &Labels, got: &Labels) -> f64 {
    let index: HashMap<[u32; 3], u8> = (0..got.len())
        .map(|r| (corner(got, r), got.label[r]))
        .collect();
    let (mut signed, mut same) = (0usize, 0usize);
    for r in 0..reference.len() {
        if reference.label[r] == NULL {
            continue;
        }
        signed += 1;
        same += usize::from(index.get(&corner(reference, r)) == Some(&reference.label[r]));
    }
    same as f64 / signed.max(1) as f64
}

/// Orients a 30%-flipped copy (and, with `as_soup`, a soup) of `mesh` and returns the
/// share of the authored mesh's signed corners it labels the same, at `depth`.
fn restored_labels(mesh: &Mesh, as_soup: bool, depth: u8, seed: u64) -> f64 {
    let bx = box_around(mesh);
    let reference = labelled(mesh, depth, bx, OrientMode::None, false);
    let variant = if as_soup { soup(mesh) } else { mesh.clone() };
    let (flipped, n) = flip_some(&variant, 0.3, 0, seed);
    assert!(n as f64 > 0.2 * mesh.triangles.len() as f64);
    let got = labelled(&flipped, depth, bx, OrientMode::Visibility, false);
    let a = label_agreement(&reference.labels, &got.labels);
    eprintln!("agreement {a:.5} ({:?})", got.orient);
    a
}

fn check_restores(rel: &str) {
    let (original, _) = clean(&load_fixture(rel)).unwrap();
    let (flipped, n) = flip_some(&original, 0.3, 0, 7);
    assert!(n as f64 > 0.25 * original.triangles.len() as f64);
    let (oriented, stats, _) = orient(&flipped, &OrientParams::default(), false);
    let a = agreement(&original, &oriented, 0);
    assert!(
        a >= 0.995,
        "{rel}: {a:.4} of faces agree with the original ({stats:?})"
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

#[test]
fn soups_of_closed_shapes_with_30_percent_flipped_are_repaired() {
    let (spot, _) = clean(&load_fixture("classic/spot_triangulated.obj")).unwrap();
    let sphere = procedural::sphere(0.4, 48, 24);
    let torus = procedural::torus(0.3, 0.1, 64, 24);
    for (name, mesh) in [("spot", &spot), ("sphere", &sphere), ("torus", &torus)] {
        let a = restored_labels(mesh, true, 7, 3);
        assert!(
            a >= 0.995,
            "{name} as a soup: {a:.4} of signed corners agree"
        );
    }
}

/// Big meshes take the ray tree built block by block (few rays into many faces): a
/// subdivided spot and a fine sphere as a soup, 30% of faces flipped, are repaired as the
/// small ones are.
#[test]
fn big_meshes_cast_their_rays_into_the_blocked_tree_and_are_repaired() {
    use gen_dataset::geometry::bvh::BLOCKED_FACES;
    let (spot, _) = clean(&load_fixture("classic/spot_triangulated.obj")).unwrap();
    let (spot3, _) = clean(&procedural::subdivide(&spot, 3)).unwrap();
    let sphere = soup(&procedural::sphere(0.4, 320, 240));
    for (name, mesh) in [("spot x3", &spot3), ("sphere soup", &sphere)] {
        let faces = mesh.triangles.len();
        assert!(faces > BLOCKED_FACES, "{name}: {faces} faces");
        let (flipped, n) = flip_some(mesh, 0.3, 0, 11);
        assert!(n as f64 > 0.25 * faces as f64);
        let (oriented, stats, _) = orient(&flipped, &OrientParams::default(), false);
        assert!(
            stats.rays < faces as u64,
            "{name}: few rays ({})",
            stats.rays
        );
        let a = agreement(mesh, &oriented, 0);
        assert!(a >= 0.995, "{name}: {a:.4} of faces agree ({stats:?})");
    }
}

#[test]
fn nested_boxes_soup_with_a_flipped_inner_box_is_repaired() {
    let mut mesh = cube(0.0, 1.0, false);
    mesh.append(&cube(0.1, 0.4, false));
    let bx = box_around(&mesh);
    let reference = labelled(&mesh, 6, bx, OrientMode::None, false);
    let mut variant = soup(&mesh);
    for t in &mut variant.triangles[12..] {
        t.swap(1, 2);
    }
    let got = labelled(&variant, 6, bx, OrientMode::Visibility, false);
    let a = label_agreement(&reference.labels, &got.labels);
    assert!(a >= 0.995, "{a:.4} ({:?})", got.orient);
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
    let mut m = procedural::cuboid([centre - half; 3], [centre + half; 3]);
    if flipped {
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
    }
    m
}

#[test]
fn box_inside_a_box_is_consistent() {
    let mut mesh = cube(0.0, 1.0, false);
    mesh.append(&cube(0.1, 0.4, true));
    let (cleaned, _) = clean(&mesh).unwrap();
    let (oriented, stats, _) = orient(&cleaned, &OrientParams::default(), false);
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
    assert_eq!(stats.by_volume, 12, "{stats:?}");
}

#[test]
fn double_sided_faces_become_one() {
    let (original, _) = clean(&load_fixture("classic/spot_triangulated.obj")).unwrap();
    let mut doubled = original.clone();
    for t in original.triangles.iter().step_by(10) {
        doubled.triangles.push([t[0], t[2], t[1]]);
    }
    let extra = doubled.triangles.len() - original.triangles.len();
    let (oriented, stats, _) = orient(&doubled, &OrientParams::default(), false);
    assert_eq!(stats.double_sided_removed as usize, extra);
    assert!(agreement(&original, &oriented, 0) >= 0.995);
}

#[test]
fn non_orientable_inputs_do_not_crash() {
    // The shared non-manifold "nonoriented edge" plane pair.
    let (m, _) = clean(&load_fixture("topology/nonoriented_edge.obj")).unwrap();
    let (o, _, _) = orient(&m, &OrientParams::default(), false);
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
    let (o, stats, _) = orient(&m, &OrientParams::default(), false);
    assert_eq!(o.triangles.len(), m.triangles.len());
    assert_eq!(stats.unseen, 0, "{stats:?}");
    // And the whole pipeline labels it.
    let l = label_at(&mobius, 5);
    assert!(l.labels.counts()[0] > 0 && l.labels.counts()[2] > 0);
}

/// A sinusoidal sheet (a wavy cloth), `n` x `n` quads over [-0.4, 0.4]^2 at height `z`.
fn wavy_sheet(n: u32, z: f32) -> Mesh {
    let mut m = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (
                -0.4 + 0.8 * i as f32 / n as f32,
                -0.4 + 0.8 * j as f32 / n as f32,
            );
            m.positions
                .push([x, y, z + 0.06 * (9.0 * x).sin() * (7.0 * y).cos()]);
        }
    }
    let id = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            m.triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            m.triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    m
}

#[test]
fn sheets_keep_their_winding_alone_and_beside_other_garments() {
    let (cloth, _) = clean(&load_fixture("garments/cloth_z_up.obj")).unwrap();
    let (o, stats, _) = orient(&cloth, &OrientParams::default(), false);
    assert_eq!(stats.flipped, 0, "cloth_z_up alone: {stats:?}");
    assert_eq!(agreement(&cloth, &o, 0), 1.0);
    for down in [false, true] {
        let mut sheet = wavy_sheet(29, 0.0);
        if down {
            for t in &mut sheet.triangles {
                t.swap(1, 2);
            }
        }
        let (alone, stats, _) = orient(&sheet, &OrientParams::default(), false);
        assert_eq!(
            stats.flipped, 0,
            "wavy sheet alone (down: {down}): {stats:?}"
        );
        assert_eq!(agreement(&sheet, &alone, 0), 1.0);
        // With the subject's other garment beside it, the sheet keeps its winding too.
        let garment = load_fixture("garments/makehuman/male_casualsuit04.obj");
        let mut subject = garment.clone();
        let (lo, hi) = garment.bounds().unwrap();
        let scale = (hi[1] - lo[1]) as f32;
        let moved = Mesh {
            positions: sheet
                .positions
                .iter()
                .map(|p| {
                    [
                        p[0] * scale + (hi[0] as f32 + 0.1 * scale),
                        p[2] * scale + 0.5 * (lo[1] + hi[1]) as f32,
                        p[1] * scale + 0.5 * (lo[2] + hi[2]) as f32,
                    ]
                })
                .collect(),
            ..sheet.clone()
        };
        subject.append(&moved);
        let (subject, _) = clean(&subject).unwrap();
        let (with, stats, _) = orient(&subject, &OrientParams::default(), false);
        let from = with.triangles.len() - sheet.triangles.len();
        let kept = with.triangles[from..]
            .iter()
            .zip(&subject.triangles[from..])
            .filter(|(a, b)| same_winding(**a, **b))
            .count();
        assert_eq!(
            kept,
            sheet.triangles.len(),
            "wavy sheet with its subject (down: {down}): {stats:?}"
        );
    }
}

/// The shipped 3dfront_mini scene folder.
fn front_mini() -> std::path::PathBuf {
    fixture("3dfront_mini")
}

const SCENE_JSON: &str = "3D-FRONT/ea3c673c-9ad3-5240-a86f-ef02dbac040d.json";

fn assemble_scene(root: &Path) -> Mesh {
    let job = SceneJob {
        json: root.join(SCENE_JSON),
        models: root.join("3D-FUTURE-model"),
        room: None,
        mesh_types: Vec::new(),
        strict: true,
        textures: None,
    };
    let mut h = <sha2::Sha256 as sha2::Digest>::new();
    assemble(&job, &mut h).expect("scene assembles").0
}

/// Faces of the architecture the scene's room uses (its first faces, the floor first) and
/// the floor's height (Y up) and faces.
fn architecture(root: &Path) -> (usize, (f64, usize)) {
    let v: Value =
        serde_json::from_str(&fs::read_to_string(root.join(SCENE_JSON)).unwrap()).unwrap();
    let refs = v["scene"]["room"][0]["children"].as_array().unwrap();
    let mut faces = 0;
    let mut floor = (f64::NAN, 0);
    for m in v["mesh"].as_array().unwrap() {
        if !refs.iter().any(|c| c["ref"] == m["uid"]) {
            continue;
        }
        let n = m["faces"].as_array().unwrap().len() / 3;
        if m["type"] == "Floor" {
            assert_eq!(faces, 0, "the floor comes first");
            floor = (m["xyz"].as_array().unwrap()[1].as_f64().unwrap(), n);
        }
        faces += n;
    }
    (faces, floor)
}

/// A copy of the scene folder in `dir` with its furniture models written as soups with
/// 30% of their faces flipped, the first wall's winding reversed (its stored normals
/// kept), and, with `open`, the ceiling and all walls but the first removed.
fn scene_variant(dir: &Path, open: bool) -> std::path::PathBuf {
    let root = dir.join("scene");
    fs::create_dir_all(root.join("3D-FRONT")).unwrap();
    let src = front_mini();
    let mut v: Value =
        serde_json::from_str(&fs::read_to_string(src.join(SCENE_JSON)).unwrap()).unwrap();
    let mut first_wall = None;
    let mut removed = Vec::new();
    for m in v["mesh"].as_array_mut().unwrap() {
        let ty = m["type"].as_str().unwrap().to_string();
        let uid = m["uid"].as_str().unwrap().to_string();
        if ty.starts_with("Wall") && first_wall.is_none() {
            first_wall = Some(uid);
            let faces = m["faces"].as_array_mut().unwrap();
            for t in faces.chunks_mut(3) {
                t.swap(1, 2);
            }
        } else if open && (ty.starts_with("Wall") || ty == "Ceiling") {
            removed.push(uid);
        }
    }
    assert!(first_wall.is_some());
    for room in v["scene"]["room"].as_array_mut().unwrap() {
        let children = room["children"].as_array_mut().unwrap();
        children.retain(|c| !removed.iter().any(|r| c["ref"] == r.as_str()));
    }
    fs::write(root.join(SCENE_JSON), serde_json::to_string(&v).unwrap()).unwrap();
    let models = src.join("3D-FUTURE-model");
    for (i, e) in fs::read_dir(&models).unwrap().enumerate() {
        let e = e.unwrap();
        let out = root.join("3D-FUTURE-model").join(e.file_name());
        if !e.path().is_dir() {
            fs::copy(e.path(), &out).unwrap();
            continue;
        }
        fs::create_dir_all(&out).unwrap();
        let model = gen_dataset::mesh::load::load_path(&e.path().join("raw_model.obj"))
            .unwrap()
            .mesh;
        let (flipped, _) = flip_some(&soup(&model), 0.3, 0, 100 + i as u64);
        let mut text = String::new();
        for p in &flipped.positions {
            text.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
        }
        for t in &flipped.triangles {
            text.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
        }
        fs::write(out.join("raw_model.obj"), text).unwrap();
    }
    root
}

/// Signed corners of the room air just above the floor (within two finest cells, the floor
/// their closest face) and at least four cells from every furniture face: the share
/// labelled outside.
fn room_air_outside(
    l: &Labelled,
    arch_faces: usize,
    (floor_y, floor_faces): (f64, usize),
    depth: u8,
) -> (f64, usize) {
    use gen_dataset::geometry::bvh::ClosestBvh;
    let t = &l.normalised.transform;
    let floor = floor_y * t.scale + t.offset[1];
    let h = 1.0 / (1u64 << depth) as f64;
    let pos = &l.normalised.positions;
    let all = &l.normalised.triangles;
    fn distance<'a>(pos: &'a [DVec3], tris: &'a [[u32; 3]]) -> impl Fn(DVec3) -> f64 + 'a {
        let bvh = ClosestBvh::build(pos, tris);
        move |p| {
            bvh.closest(p, pos, tris)
                .map_or(f64::INFINITY, |c| c.2.sqrt())
        }
    }
    let (to_furniture, to_floor, to_rest) = (
        distance(pos, &all[arch_faces..]),
        distance(pos, &all[..floor_faces]),
        distance(pos, &all[floor_faces..]),
    );
    let (mut n, mut out) = (0usize, 0usize);
    for r in 0..l.labels.len() {
        if l.labels.label[r] == NULL {
            continue;
        }
        let c = corner(&l.labels, r);
        let p = lattice_point(c[0], c[1], c[2], depth);
        if !(p.y > floor + 1e-9 && p.y <= floor + 2.0 * h + 1e-9) {
            continue;
        }
        if to_furniture(p) < 4.0 * h || to_rest(p) < to_floor(p) {
            continue;
        }
        n += 1;
        out += usize::from(l.labels.label[r] == OUTSIDE);
    }
    (out as f64 / n.max(1) as f64, n)
}

#[test]
fn the_shipped_room_keeps_its_air_outside() {
    let depth = 8;
    let root = front_mini();
    let scene = assemble_scene(&root);
    let (arch, floor) = architecture(&root);
    let bx = box_around(&scene);
    let authored = labelled(&scene, depth, bx, OrientMode::None, true);
    let oriented = labelled(&scene, depth, bx, OrientMode::Visibility, true);
    let (air, n) = room_air_outside(&oriented, arch, floor, depth);
    let same = label_agreement(&authored.labels, &oriented.labels);
    eprintln!(
        "room air outside {air:.4} of {n}; same as authored {same:.5}; {:?}",
        oriented.orient
    );
    assert!(n > 500, "{n} room-air corners");
    assert!(
        air >= 0.99,
        "{air:.4} of the room air above the floor is outside"
    );
    assert!(
        same >= 0.999,
        "{same:.5} of signed corners equal the authored labels"
    );
}

#[test]
fn soup_furniture_and_a_reversed_wall_are_repaired_in_a_room_and_an_open_corner() {
    let depth = 7;
    let authored_root = front_mini();
    for open in [false, true] {
        let dir = tempfile::tempdir().unwrap();
        let root = scene_variant(dir.path(), open);
        let variant = assemble_scene(&root);
        // The authored scene with the same architecture as the variant.
        let mut reference = assemble_scene(&authored_root);
        let (arch_all, _) = architecture(&authored_root);
        let (arch, floor) = architecture(&root);
        if open {
            let v: Value =
                serde_json::from_str(&fs::read_to_string(root.join(SCENE_JSON)).unwrap()).unwrap();
            let refs = v["scene"]["room"][0]["children"].as_array().unwrap();
            let arch_refs = refs
                .iter()
                .filter(|c| c["ref"].as_str().unwrap().starts_with("20"))
                .count();
            assert_eq!(arch_refs, 2, "floor and one wall");
            // Architecture faces of the variant: the ones whose mesh is still referenced.
            reference = Mesh {
                triangles: variant_architecture(&reference, &authored_root, &root, arch_all),
                ..reference
            };
        }
        let bx = box_around(&reference);
        let want = labelled(&reference, depth, bx, OrientMode::None, true);
        let got = labelled(&variant, depth, bx, OrientMode::Visibility, true);
        // Orientation's repair, measured with every exact tie to the lowest index (label
        // semantics 2): the furniture's ties with the floor then resolve alike. With the
        // tie rule they depend on which furniture parts are closed, and the reference
        // (`--orient none`) keeps the models' double-sided faces, which are open.
        let same = label_agreement(&labels_without_solids(&want), &labels_without_solids(&got));
        let with_solids = label_agreement(&want.labels, &got.labels);
        let (air, n) = room_air_outside(&got, arch, floor, depth);
        eprintln!(
            "open {open}: same {same:.5} (with the tie rule {with_solids:.5}; closed faces \
             {} of {} authored, {} of {} variant), room air outside {air:.4} of {n}; {:?}",
            want.solids.closed_faces(),
            want.normalised.triangles.len(),
            got.solids.closed_faces(),
            got.normalised.triangles.len(),
            got.orient
        );
        assert!(
            same >= 0.995,
            "open {open}: {same:.5} of signed corners agree"
        );
        assert!(
            with_solids >= 0.99,
            "open {open}: {with_solids:.5} of signed corners agree with the tie rule"
        );
    }
}

/// The authored scene's triangles without the architecture the variant removed.
fn variant_architecture(
    reference: &Mesh,
    authored: &Path,
    variant: &Path,
    arch: usize,
) -> Vec<[u32; 3]> {
    let read = |p: &Path| -> Value {
        serde_json::from_str(&fs::read_to_string(p.join(SCENE_JSON)).unwrap()).unwrap()
    };
    let (a, v) = (read(authored), read(variant));
    let refs: Vec<String> = v["scene"]["room"][0]["children"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["ref"].as_str().unwrap().to_string())
        .collect();
    let mut keep = Vec::new();
    let mut f = 0;
    for m in a["mesh"].as_array().unwrap() {
        let n = m["faces"].as_array().unwrap().len() / 3;
        let used = refs.iter().any(|r| m["uid"] == r.as_str());
        keep.extend(std::iter::repeat_n(used, n));
        f += n;
    }
    assert_eq!(f, arch);
    reference
        .triangles
        .iter()
        .enumerate()
        .filter(|(i, _)| *i >= arch || keep[*i])
        .map(|(_, t)| *t)
        .collect()
}

#[test]
fn authored_normals_decide_a_sheet_that_rays_leave_ambiguous() {
    // A wavy sheet alone is seen alike from both sides; normals stored against its winding
    // turn it, normals along it keep it.
    for against in [true, false] {
        let mut sheet = wavy_sheet(29, 0.0);
        let up = if against { -1.0 } else { 1.0 };
        sheet.faces.normals = vec![[0.0, 0.0, 3.0 * up]; sheet.triangles.len()];
        let (o, stats, _) = orient(&sheet, &OrientParams::default(), false);
        let n = sheet.triangles.len() as u64;
        assert_eq!(stats.by_normals, n, "against {against}: {stats:?}");
        assert_eq!(stats.flipped, if against { n } else { 0 }, "{stats:?}");
        assert_eq!(
            o.faces.normals, sheet.faces.normals,
            "the normals stay as stored"
        );
    }
}

/// A closed box room [-2, 2] x [0, 3] x [-2, 2] facing inwards (one welded part, no stored
/// normals) with a box of furniture on its floor, as OBJ text.
fn box_room_obj(soup_flipped: bool) -> String {
    let mut room = cube(0.0, 1.0, true);
    for p in &mut room.positions {
        *p = [2.0 * p[0], 1.5 * p[1] + 1.5, 2.0 * p[2]];
    }
    let mut chair = cube(0.0, 0.4, false);
    for p in &mut chair.positions {
        *p = [p[0] + 0.5, p[1] + 0.4, p[2] - 0.3];
    }
    let mut scene = room.clone();
    scene.append(&chair);
    if soup_flipped {
        scene = flip_some(&soup(&scene), 0.3, 0, 5).0;
    }
    let mut text = String::new();
    for p in &scene.positions {
        text.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
    }
    for t in &scene.triangles {
        text.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    text
}

#[test]
fn scene_flag_turns_a_plain_room_file_towards_its_air() {
    let dir = tempfile::tempdir().unwrap();
    for soup in [false, true] {
        let input = dir.path().join(format!("room-{soup}.obj"));
        fs::write(&input, box_room_obj(soup)).unwrap();
        let depth = 6;
        let mut outside_ok = [0usize; 2];
        for scene in [true, false] {
            let out = dir.path().join(format!("out-{soup}-{scene}"));
            let d = depth.to_string();
            let mut args = vec![
                "-i",
                input.to_str().unwrap(),
                "--depth",
                &d,
                "-o",
                out.to_str().unwrap(),
                "--progress",
                "quiet",
            ];
            if scene {
                args.push("--scene");
            }
            assert_ok(&run(&args));
            let row = &shape_rows(&out)[0];
            let shapes = dataset_shapes(&out);
            let l = &shapes.values().next().unwrap().labels;
            // Every signed corner within the room's walls, two cells from the chair.
            let h = 1.0 / (1u64 << depth) as f64;
            let (mut n, mut out_air) = (0usize, 0usize);
            for r in 0..l.len() {
                if l.label[r] == NULL {
                    continue;
                }
                let c = corner(l, r);
                let p = lattice_point(c[0], c[1], c[2], depth);
                let s = (p - DVec3::from(row.offset)) / row.scale;
                let inside_room = s.x.abs() < 2.0 - 1e-6
                    && s.z.abs() < 2.0 - 1e-6
                    && s.y > 1e-6
                    && s.y < 3.0 - 1e-6;
                let chair = (s - DVec3::new(0.5, 0.4, -0.3)).abs().max_element();
                if !inside_room || chair < 0.4 + 2.0 * h / row.scale {
                    continue;
                }
                n += 1;
                out_air += usize::from(l.label[r] == OUTSIDE);
            }
            assert!(n > 1000, "{n}");
            outside_ok[usize::from(scene)] = out_air * 1000 / n;
        }
        assert!(
            outside_ok[1] >= 995,
            "soup {soup}: with --scene only {}‰ of the room air is outside",
            outside_ok[1]
        );
        assert!(
            outside_ok[0] <= 100,
            "soup {soup}: as an object the room turns outwards ({}‰ of its air outside)",
            outside_ok[0]
        );
    }
}

#[test]
fn at_most_one_percent_of_the_faces_of_the_fixtures_are_unseen() {
    let mut all = vec![
        "classic/spot_triangulated.obj",
        "classic/blub_open.obj",
        "gltf/CesiumMilkTruck.glb",
        "garments/makehuman/female_casualsuit01.obj",
        "garments/makehuman/male_casualsuit04.obj",
        "garments/cloth_z_up.obj",
    ];
    let shapenet: Vec<String> = fs::read_dir(fixture("shapenet_v2"))
        .unwrap()
        .map(|s| s.unwrap().path())
        .filter(|s| s.is_dir())
        .flat_map(|s| fs::read_dir(s).unwrap())
        .map(|m| {
            let p = m.unwrap().path().join("models/model_normalized.obj");
            p.strip_prefix(fixture(""))
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    all.extend(shapenet.iter().map(String::as_str));
    for rel in all {
        let (m, _) = clean(&load_fixture(rel)).unwrap();
        let (_, s, _) = orient(&m, &OrientParams::default(), false);
        assert!(
            s.unseen as f64 <= 0.01 * m.triangles.len() as f64,
            "{rel}: {} of {} faces unseen ({s:?})",
            s.unseen,
            m.triangles.len()
        );
    }
    let scene = assemble_scene(&front_mini());
    let (m, _) = clean(&scene).unwrap();
    let (_, s, _) = orient(&m, &OrientParams::default(), true);
    assert!(
        s.unseen as f64 <= 0.01 * m.triangles.len() as f64,
        "3dfront_mini: {} of {} faces unseen ({s:?})",
        s.unseen,
        m.triangles.len()
    );
}

/// A rectangle sheet with corner `o` and sides `u`, `v`, as an n x n grid.
fn sheet(o: DVec3, u: DVec3, v: DVec3, n: u32) -> Mesh {
    let mut m = Mesh::default();
    for j in 0..=n {
        for i in 0..=n {
            let p = o + u * (i as f64 / n as f64) + v * (j as f64 / n as f64);
            m.positions.push([p.x as f32, p.y as f32, p.z as f32]);
        }
    }
    let at = |i: u32, j: u32| j * (n + 1) + i;
    for j in 0..n {
        for i in 0..n {
            m.triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            m.triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    m
}

/// The mesh with its faces in a shuffled order.
fn shuffled(mesh: &Mesh, seed: u64) -> Mesh {
    let mut rng = Rng(seed);
    let mut m = mesh.clone();
    for i in (1..m.triangles.len()).rev() {
        let j = (rng.next() % (i as u64 + 1)) as usize;
        m.triangles.swap(i, j);
    }
    m
}

/// A uniform number in `[a, b)`.
fn range(rng: &mut Rng, a: f64, b: f64) -> f64 {
    a + (b - a) * rng.unit()
}

/// A random room: its shell of sheets and its furniture boxes, with its size.
struct Room {
    mesh: Mesh,
    size: DVec3,
    boxes: Vec<(DVec3, DVec3)>,
}

/// A random box room of size 3-8 x 2.4-3.2 x 3-8 (Y up) with its floor, ceiling and walls
/// as separate 6 x 6 sheets, 3D-FRONT style (no ceiling in about 3 rooms in 10, one wall
/// missing in 3 in 10), and 2-7 furniture boxes (closed, subdivided twice, not
/// overlapping), most on the floor and some against a wall.
fn random_room(seed: u64) -> Room {
    let mut rng = Rng(seed);
    let size = DVec3::new(
        range(&mut rng, 3.0, 8.0),
        range(&mut rng, 2.4, 3.2),
        range(&mut rng, 3.0, 8.0),
    );
    let mut mesh = Mesh::default();
    let n = 6;
    let (x, y, z) = (DVec3::X * size.x, DVec3::Y * size.y, DVec3::Z * size.z);
    let no_ceiling = rng.unit() < 0.3;
    let missing_wall = if rng.unit() < 0.3 {
        (rng.next() % 4) as usize
    } else {
        9
    };
    mesh.append(&sheet(DVec3::ZERO, x, z, n));
    if !no_ceiling {
        mesh.append(&sheet(y, x, z, n));
    }
    let walls = [
        (DVec3::ZERO, x, y),
        (z, x, y),
        (DVec3::ZERO, z, y),
        (x, z, y),
    ];
    for (w, (o, u, v)) in walls.iter().enumerate() {
        if w != missing_wall {
            mesh.append(&sheet(*o, *u, *v, n));
        }
    }
    let mut boxes = Vec::new();
    let k = 2 + rng.next() % 6;
    for _ in 0..k {
        let s = DVec3::new(
            range(&mut rng, 0.3, 1.5),
            range(&mut rng, 0.3, 1.8),
            range(&mut rng, 0.3, 1.5),
        );
        let lo = DVec3::new(
            range(&mut rng, 0.0, size.x - s.x),
            if rng.unit() < 0.7 {
                0.0
            } else {
                range(&mut rng, 0.0, 1.0)
            },
            range(&mut rng, 0.0, size.z - s.z),
        );
        // Some against a wall.
        let lo = if rng.unit() < 0.3 {
            DVec3::new(0.0, lo.y, lo.z)
        } else {
            lo
        };
        let hi = lo + s;
        if boxes
            .iter()
            .any(|&(a, b): &(DVec3, DVec3)| lo.cmplt(b).all() && a.cmplt(hi).all())
        {
            continue;
        }
        let c = procedural::cuboid(lo.as_vec3().to_array(), hi.as_vec3().to_array());
        mesh.append(&procedural::subdivide(&c, 2));
        boxes.push((lo, hi));
    }
    Room { mesh, size, boxes }
}

/// Of room `r`'s signed corners in `l` (labelled at `depth`): the room air's (two cells
/// from every box) and their share outside, and the boxes' (half a cell in, two cells from
/// the room's shell, where a box face coplanar with the floor or a wall leaves the side to
/// the rules' tie) and their share inside.
fn room_shares(l: &Labelled, r: &Room, depth: u8) -> ((usize, f64), (usize, f64)) {
    let t = &l.normalised.transform;
    let h = 1.0 / (1u64 << depth) as f64 / t.scale;
    let (mut air, mut air_out, mut solid, mut solid_in) = (0usize, 0usize, 0usize, 0usize);
    for row in 0..l.labels.len() {
        if l.labels.label[row] == NULL {
            continue;
        }
        let c = corner(&l.labels, row);
        let s = (lattice_point(c[0], c[1], c[2], depth) - DVec3::from(t.offset)) / t.scale;
        let to_shell = s.min(r.size - s).min_element();
        if to_shell <= 0.5 * h {
            continue;
        }
        // The corner's signed distance to the nearest box's boundary (Chebyshev).
        let to_box = r
            .boxes
            .iter()
            .map(|&(lo, hi)| (lo - s).max(s - hi).max_element())
            .fold(f64::INFINITY, f64::min);
        if to_box < -0.5 * h && to_shell > 2.0 * h {
            solid += 1;
            solid_in += usize::from(l.labels.label[row] == INSIDE);
        } else if to_box >= 2.0 * h {
            air += 1;
            air_out += usize::from(l.labels.label[row] == OUTSIDE);
        }
    }
    let share = |k: usize, n: usize| k as f64 / n.max(1) as f64;
    ((air, share(air_out, air)), (solid, share(solid_in, solid)))
}

#[test]
fn random_rooms_as_flipped_soups_keep_their_air_outside_and_their_furniture_inside() {
    // 24 rooms never seen before, each as a shuffled soup with 40% of its faces flipped,
    // oriented as a scene: the room air's corners must be outside and the boxes' inside.
    let depth = 7u8;
    for seed in 0..24u64 {
        let r = random_room(seed);
        let input = shuffled(&flip_some(&soup(&r.mesh), 0.4, 0, seed + 1000).0, seed);
        let params = Params {
            depth,
            orientation: OrientParams {
                mode: OrientMode::Visibility,
                scene: true,
                ..OrientParams::default()
            },
            ..Params::default()
        };
        let l = label_mesh(&input, &params, "room").expect("labels");
        let ((air, out), (solid, inside)) = room_shares(&l, &r, depth);
        assert!(air > 1000 && solid > 100, "seed {seed}: {air} {solid}");
        assert!(
            out > 0.99 && inside > 0.99,
            "seed {seed}: {out:.4} of {air} air corners outside, {inside:.4} of {solid} box corners inside"
        );
    }
}

/// A piece of furniture: a box of half extents `half` (x, z) and height `half.y * 2`,
/// standing with its bottom centre at `base`, turned by `angle` (radians) about +Y; `kind`
/// 0 on the floor, 1 with its back in a wall, 2 turned, 3 on another piece, 4 raised.
#[derive(Clone, Copy, Debug)]
struct Piece {
    base: DVec3,
    half: DVec3,
    angle: f64,
    kind: usize,
}

impl Piece {
    /// The piece's frame: `p` relative to its bottom centre, turned back by its angle.
    fn local(&self, p: DVec3) -> DVec3 {
        let d = p - self.base;
        let (s, c) = self.angle.sin_cos();
        DVec3::new(c * d.x - s * d.z, d.y, s * d.x + c * d.z)
    }

    /// Chebyshev signed distance from `p` to the box (negative inside).
    fn distance(&self, p: DVec3) -> f64 {
        let l = self.local(p) - DVec3::new(0.0, self.half.y, 0.0);
        (l.abs() - self.half).max_element()
    }

    /// Its axis-aligned bounds.
    fn bounds(&self) -> (DVec3, DVec3) {
        let (s, c) = self.angle.sin_cos();
        let r = DVec3::new(
            (c * self.half.x).abs() + (s * self.half.z).abs(),
            self.half.y,
            (s * self.half.x).abs() + (c * self.half.z).abs(),
        );
        let (lo, hi) = (self.base - r, self.base + r);
        let top = self.base.y + 2.0 * self.half.y;
        (
            DVec3::new(lo.x, self.base.y, lo.z),
            DVec3::new(hi.x, top, hi.z),
        )
    }

    /// Its mesh: a closed cuboid subdivided twice, outward; an unturned piece keeps its
    /// bounds exactly (a bottom at y = 0, a back at x = 0 stay in the floor and the wall).
    fn mesh(&self) -> Mesh {
        if self.angle == 0.0 {
            let (lo, hi) = self.bounds();
            let c = procedural::cuboid(lo.as_vec3().to_array(), hi.as_vec3().to_array());
            return procedural::subdivide(&c, 2);
        }
        let h = self.half;
        let c = procedural::cuboid(
            [-h.x as f32, 0.0, -h.z as f32],
            [h.x as f32, (2.0 * h.y) as f32, h.z as f32],
        );
        let mut m = procedural::subdivide(&c, 2);
        let (s, co) = self.angle.sin_cos();
        for v in &mut m.positions {
            let [x, y, z] = v.map(f64::from);
            let p = DVec3::new(co * x + s * z, y, -s * x + co * z) + self.base;
            *v = [p.x as f32, y as f32 + self.base.y as f32, p.z as f32];
        }
        m
    }
}

/// A furnished room: [`random_room`]'s shell (sheets facing the room air when `facing_air`,
/// else as `sheet` winds them) with 3-8 pieces of furniture: flush with the floor, some with
/// their back in the wall `x = 0`, some standing on another piece, some turned about the
/// vertical, a few raised off the floor. Pieces do not overlap (they may touch).
fn furnished_room(seed: u64, facing_air: bool) -> (Mesh, DVec3, Vec<Piece>) {
    let mut rng = Rng(seed);
    let size = DVec3::new(
        range(&mut rng, 3.0, 8.0),
        range(&mut rng, 2.4, 3.2),
        range(&mut rng, 3.0, 8.0),
    );
    let (x, y, z) = (DVec3::X * size.x, DVec3::Y * size.y, DVec3::Z * size.z);
    let mut mesh = Mesh::default();
    // `sheet` winds u x v: the floor, the wall z = size.z and the wall x = 0 face away
    // from the room.
    let shell = [
        (DVec3::ZERO, x, z, true),
        (y, x, z, false),
        (DVec3::ZERO, x, y, false),
        (z, x, y, true),
        (DVec3::ZERO, z, y, true),
        (x, z, y, false),
    ];
    for (o, u, v, away) in shell {
        let mut s = sheet(o, u, v, 6);
        if facing_air && away {
            s.triangles.iter_mut().for_each(|t| t.swap(1, 2));
        }
        mesh.append(&s);
    }
    let mut pieces: Vec<Piece> = Vec::new();
    let k = 3 + rng.next() % 6;
    for _ in 0..k * 3 {
        if pieces.len() as u64 >= k {
            break;
        }
        let half = DVec3::new(
            range(&mut rng, 0.2, 0.75),
            range(&mut rng, 0.2, 0.9),
            range(&mut rng, 0.2, 0.75),
        );
        let kind = rng.next() % 10;
        let mut piece = Piece {
            base: DVec3::new(
                range(&mut rng, half.x, size.x - half.x),
                0.0,
                range(&mut rng, half.z, size.z - half.z),
            ),
            half,
            angle: 0.0,
            kind: 0,
        };
        match kind {
            // Back in the wall x = 0.
            0..=2 => (piece.base.x, piece.kind) = (half.x, 1),
            // Turned about the vertical, on the floor.
            3 | 4 => (piece.angle, piece.kind) = (range(&mut rng, 0.1, 1.4), 2),
            // On top of an unturned piece, within its footprint.
            5 | 6 => {
                let Some(below) = pieces.iter().rev().find(|p| p.angle == 0.0).copied() else {
                    continue;
                };
                piece.half.x = piece.half.x.min(below.half.x * 0.8);
                piece.half.z = piece.half.z.min(below.half.z * 0.8);
                piece.base = DVec3::new(
                    below.base.x,
                    (below.base.y + 2.0 * below.half.y) as f32 as f64,
                    below.base.z,
                );
                piece.kind = 3;
            }
            // Raised off the floor.
            7 => (piece.base.y, piece.kind) = (range(&mut rng, 0.1, 1.0), 4),
            _ => {}
        }
        let (lo, hi) = piece.bounds();
        let inside_room = lo.cmpge(DVec3::ZERO).all() && hi.cmplt(size).all();
        let overlaps = pieces.iter().any(|p| {
            let (a, b) = p.bounds();
            lo.cmplt(b).all() && a.cmplt(hi).all()
        });
        if inside_room && !overlaps {
            mesh.append(&piece.mesh());
            pieces.push(piece);
        }
    }
    (mesh, size, pieces)
}

/// Per piece, its signed corners strictly inside it (a thousandth of a cell in) and the
/// share labelled inside; and the room air's signed corners (inside the room, two cells
/// from every piece) with the share labelled outside.
fn furniture_shares(
    l: &Labelled,
    labels: &Labels,
    size: DVec3,
    pieces: &[Piece],
    depth: u8,
) -> (Vec<(usize, f64)>, (usize, f64)) {
    let t = &l.normalised.transform;
    let h = 1.0 / (1u64 << depth) as f64 / t.scale;
    let mut inside = vec![(0usize, 0usize); pieces.len()];
    let (mut air, mut air_out) = (0usize, 0usize);
    for row in 0..labels.len() {
        if labels.label[row] == NULL {
            continue;
        }
        let c = corner(labels, row);
        let s = (lattice_point(c[0], c[1], c[2], depth) - DVec3::from(t.offset)) / t.scale;
        if s.min(size - s).min_element() <= 0.5 * h {
            continue;
        }
        let d: Vec<f64> = pieces.iter().map(|p| p.distance(s)).collect();
        if let Some(k) = d.iter().position(|&d| d < -1e-3 * h) {
            inside[k].0 += 1;
            inside[k].1 += usize::from(labels.label[row] == INSIDE);
        } else if d.iter().all(|&d| d >= 2.0 * h) {
            air += 1;
            air_out += usize::from(labels.label[row] == OUTSIDE);
        }
    }
    let share = |k: usize, n: usize| k as f64 / n.max(1) as f64;
    (
        inside.iter().map(|&(n, k)| (n, share(k, n))).collect(),
        (air, share(air_out, air)),
    )
}

#[test]
fn furniture_on_floors_in_walls_stacked_and_turned_is_inside_down_to_the_contact() {
    // Rooms never seen before, each three ways: oriented by visibility as authored, as a
    // shuffled soup with 40% of its faces flipped, and not oriented at all with its
    // sheets facing the room (the solids from the mesh's own closed parts). Every piece's
    // signed corners inside it must be inside (at least 99% each), the room air outside.
    let depth = 7u8;
    let (mut pieces_seen, mut kinds, mut semantics2_worst) = (0usize, [0usize; 5], 1.0f64);
    let (mut worst, mut worst_air) = (1.0f64, 1.0f64);
    for seed in 0..12u64 {
        for variant in 0..3 {
            let (mesh, size, pieces) = furnished_room(seed + 500, variant == 2);
            let input = match variant {
                1 => shuffled(&flip_some(&soup(&mesh), 0.4, 0, seed + 2000).0, seed),
                _ => mesh,
            };
            let mode = if variant == 2 {
                OrientMode::None
            } else {
                OrientMode::Visibility
            };
            let params = Params {
                depth,
                orientation: OrientParams {
                    mode,
                    scene: true,
                    ..OrientParams::default()
                },
                ..Params::default()
            };
            let l = label_mesh(&input, &params, "room").expect("labels");
            let (boxes, (air, out)) = furniture_shares(&l, &l.labels, size, &pieces, depth);
            let at = format!("seed {seed}, variant {variant}");
            assert!(air > 1000, "{at}: {air} air corners");
            assert!(out > 0.99, "{at}: {out:.4} of {air} air corners outside");
            worst_air = worst_air.min(out);
            for (k, &(n, share)) in boxes.iter().enumerate() {
                worst = worst.min(share);
                assert!(n >= 8, "{at}: piece {k} {:?} has {n} corners", pieces[k]);
                assert!(
                    share >= 0.99,
                    "{at}: piece {k} {:?}: {share:.4} of {n} inside corners inside",
                    pieces[k]
                );
            }
            let old = labels_without_solids(&l);
            let (old_boxes, _) = furniture_shares(&l, &old, size, &pieces, depth);
            for (p, (_, s)) in pieces.iter().zip(old_boxes) {
                semantics2_worst = semantics2_worst.min(s);
                kinds[p.kind] += 1;
            }
            pieces_seen += pieces.len();
        }
    }
    eprintln!(
        "{pieces_seen} pieces {kinds:?}: worst piece {worst:.4} inside (semantics 2: \
         {semantics2_worst:.4}), worst room air {worst_air:.4} outside"
    );
    // Every kind of piece was there, and the rule was needed: the lowest-index rule loses
    // a piece's bottom layer.
    assert!(
        kinds.iter().all(|&n| n >= 3),
        "pieces by kind {kinds:?} of {pieces_seen}"
    );
    assert!(
        semantics2_worst < 0.9,
        "semantics 2 at worst {semantics2_worst:.3}"
    );
}

#[test]
fn closed_parts_are_solids_and_sheets_and_double_sided_faces_are_not() {
    use gen_dataset::orient::orient_with_solids;
    // A floor sheet (32 faces), a closed box on it, and a soup of a second box.
    let mut m = sheet(
        DVec3::new(-1.0, 0.0, -1.0),
        DVec3::X * 2.0,
        DVec3::Z * 2.0,
        4,
    );
    let floor = m.triangles.len();
    m.append(&procedural::subdivide(
        &procedural::cuboid([-0.5, 0.0, -0.5], [0.0, 0.5, 0.0]),
        1,
    ));
    let boxed = m.triangles.len();
    m.append(&soup(&procedural::cuboid([0.2, 0.0, 0.2], [0.6, 0.3, 0.6])));
    let (m, _) = clean(&m).unwrap();
    for mode in [OrientMode::Visibility, OrientMode::None] {
        let params = OrientParams {
            mode,
            ..OrientParams::default()
        };
        let (o, solids, _, _) = orient_with_solids(m.clone(), &params, false);
        assert_eq!(o.triangles.len(), m.triangles.len());
        let part = |f: usize| solids.part(f as u32);
        assert!((0..floor).all(|f| part(f).is_none()), "{mode:?}: the floor");
        let first = part(floor).expect("the box is a solid");
        assert!((floor..boxed).all(|f| part(f) == Some(first)), "{mode:?}");
        let second = part(boxed).expect("the soup box is a solid");
        assert_ne!(first, second);
        assert!((boxed..m.triangles.len()).all(|f| part(f) == Some(second)));
    }
    // Double-sided faces kept by --orient none: every edge of the doubled box is used four
    // times, so no face is on a closed part.
    let c = procedural::cuboid([0.0; 3], [1.0; 3]);
    let mut doubled = c.clone();
    let mut back = c.clone();
    back.triangles.iter_mut().for_each(|t| t.swap(1, 2));
    doubled.append(&back);
    let (doubled, _) = clean(&doubled).unwrap();
    let none = OrientParams {
        mode: OrientMode::None,
        ..OrientParams::default()
    };
    let (o, solids, _, _) = orient_with_solids(doubled, &none, false);
    assert_eq!(o.triangles.len(), 24);
    assert!(solids.is_empty(), "{solids:?}");
}
