//! Label rules v1 checked against independent references on real and procedural meshes.

use crate::common;

use common::*;
use gen_dataset::field::label::{INSIDE, NULL, OUTSIDE};
use gen_dataset::field::octree::lattice_point;
use gen_dataset::geometry::pseudonormal::PseudoNormals;
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::procedural;
use gen_dataset::run::process::Labelled;
use glam::DVec3;
use rayon::prelude::*;
use std::collections::{HashMap, HashSet};

/// Checks a closed shape: signs against the winding number, |sdf| against the brute-force
/// local distance, nulls at least one cell from the surface. Returns the number of signed
/// corners whose sign was checked.
fn check_closed(mesh: &Mesh, depth: u8) -> usize {
    let l = label_at(mesh, depth);
    let pos = &l.normalised.positions;
    let tris = &l.normalised.triangles;
    let h = 1.0 / (1u64 << depth) as f64;
    let cells = brute_cells(pos, tris, depth);
    let near = box_buckets(pos, tris, depth);
    let rows: Vec<usize> = (0..l.labels.len()).collect();
    let checked: usize = rows
        .par_iter()
        .map(|&r| {
            let c = corner(&l.labels, r);
            let p = lattice_point(c[0], c[1], c[2], depth);
            let label = l.labels.label[r];
            let sdf = l.labels.sdf[r] as f64;
            if label == NULL {
                assert!(sdf.is_nan(), "null corner {c:?} has sdf {sdf}");
                assert!(
                    brute_local_distance(c, &cells, pos, tris, depth).is_none(),
                    "null corner {c:?} touches a surface cell"
                );
                let d = near_distance(c, &near, pos, tris, depth);
                assert!(d >= h * (1.0 - 1e-9), "null corner {c:?} is {d} from the surface (cell {h})");
                return 0;
            }
            let d = brute_local_distance(c, &cells, pos, tris, depth)
                .unwrap_or_else(|| panic!("signed corner {c:?} touches no surface cell"));
            assert!(
                (sdf.abs() - d).abs() <= 1e-5,
                "corner {c:?}: |sdf| {} vs brute-force local distance {d}",
                sdf.abs()
            );
            assert_eq!(label == INSIDE, sdf < 0.0, "label/sdf mismatch at {c:?}");
            if d <= 1e-6 {
                return 0;
            }
            let inside = winding_number(p, pos, tris) > 0.5;
            assert_eq!(
                label == INSIDE,
                inside,
                "corner {c:?} (sdf {sdf}) labelled {label} but the winding number says inside={inside}"
            );
            1
        })
        .sum();
    assert!(checked > 100, "too few signed corners checked: {checked}");
    checked
}

#[test]
fn closed_sphere_signs_distances_and_nulls() {
    check_closed(&procedural::sphere(0.4, 48, 24), 7);
}

#[test]
fn closed_torus_signs_distances_and_nulls() {
    check_closed(&procedural::torus(0.3, 0.1, 48, 24), 7);
}

#[test]
fn closed_spot_signs_distances_and_nulls() {
    check_closed(&load_fixture("classic/spot_triangulated.obj"), 7);
}

/// Each triangle under every finest cell its bounding box overlaps, widened by a cell on each
/// side (boxes only: no octree code and no triangle-box test).
fn box_buckets(pos: &[DVec3], tris: &[[u32; 3]], depth: u8) -> HashMap<[u32; 3], Vec<u32>> {
    let n = 1i64 << depth;
    let h = 1.0 / n as f64;
    let mut map: HashMap<[u32; 3], Vec<u32>> = HashMap::new();
    for (ti, t) in tris.iter().enumerate() {
        let [a, b, c] = t.map(|v| pos[v as usize]);
        let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
        let range = |l: f64, u: f64| {
            let s = (((l + 0.5) / h).floor() as i64 - 1).clamp(0, n - 1) as u32;
            let e = (((u + 0.5) / h).floor() as i64 + 1).clamp(0, n - 1) as u32;
            s..=e
        };
        for k in range(lo.z, hi.z) {
            for j in range(lo.y, hi.y) {
                for i in range(lo.x, hi.x) {
                    map.entry([i, j, k]).or_default().push(ti as u32);
                }
            }
        }
    }
    map
}

/// The distance from corner `c` to the mesh when it is under one cell (`mesh_distance` by
/// brute force, on fewer triangles), else at least one cell (infinity when no box is near).
/// A point of a triangle closer than a cell lies in one of the eight cells around the corner,
/// so that triangle is in their [`box_buckets`]: the ones skipped are farther than a cell.
/// (The brute force over every triangle took most of the closed-shape tests' time: most
/// corners are null.)
fn near_distance(
    c: [u32; 3],
    buckets: &HashMap<[u32; 3], Vec<u32>>,
    pos: &[DVec3],
    tris: &[[u32; 3]],
    depth: u8,
) -> f64 {
    let p = lattice_point(c[0], c[1], c[2], depth);
    let mut best = f64::INFINITY;
    for d in 0..8u32 {
        let off = [d & 1, (d >> 1) & 1, (d >> 2) & 1];
        if (0..3).any(|a| c[a] < off[a]) {
            continue;
        }
        let cell = [c[0] - off[0], c[1] - off[1], c[2] - off[2]];
        for &t in buckets.get(&cell).map_or(&[][..], Vec::as_slice) {
            let [a, b, cc] = tris[t as usize].map(|v| pos[v as usize]);
            best = best.min(gen_dataset::geometry::closest_point_on_triangle(p, a, b, cc).1);
        }
    }
    best.sqrt()
}

/// No signed corner farther than √3 cells from the surface, and null corners on both
/// sides of the surface just beyond its rim.
fn check_open(rel: &str, depth: u8) {
    let mesh = load_fixture(rel);
    let l = label_at(&mesh, depth);
    let pos = &l.normalised.positions;
    let tris = &l.normalised.triangles;
    let h = 1.0 / (1u64 << depth) as f64;
    let bvh = gen_dataset::geometry::bvh::ClosestBvh::build(pos, tris);
    let rim = boundary_edges(tris);
    assert!(!rim.is_empty(), "{rel} has no boundary");
    let mut sides = [0usize; 2];
    for r in 0..l.labels.len() {
        let c = corner(&l.labels, r);
        let p = lattice_point(c[0], c[1], c[2], depth);
        let (t, q, d2, _) = bvh.closest(p, pos, tris).unwrap();
        let d = d2.sqrt();
        if l.labels.label[r] != NULL {
            assert!(
                d <= 3f64.sqrt() * h * (1.0 + 1e-9),
                "{rel}: signed corner {c:?} is {d} away"
            );
            continue;
        }
        // A null corner whose closest point is on the rim, within 3 cells: which side?
        if d > 3.0 * h {
            continue;
        }
        let tri = tris[t as usize];
        let on_rim = rim.iter().any(|&(a, b, _)| {
            let (pa, pb) = (pos[a as usize], pos[b as usize]);
            tri.contains(&a) && tri.contains(&b) && {
                let e = pb - pa;
                let s = ((q - pa).dot(e) / e.length_squared()).clamp(0.0, 1.0);
                (pa + e * s - q).length() < 1e-9
            }
        });
        if on_rim {
            let n = l.normals.face[t as usize];
            sides[(n.dot(p - q) >= 0.0) as usize] += 1;
        }
    }
    assert!(
        sides[0] > 0 && sides[1] > 0,
        "{rel}: null corners beyond the rim on each side: {sides:?}"
    );
}

#[test]
fn open_disk() {
    check_open("topology/disk.obj", 6);
}

#[test]
fn open_hemisphere() {
    check_open("topology/hemisphere.obj", 6);
}

#[test]
fn open_blub() {
    check_open("classic/blub_open.obj", 6);
}

#[test]
fn parallel_planes_are_separated_by_a_null_layer() {
    // Depth 5 (h = 1/32), identity normalisation: planes at 16.75 h and 19.25 h above the
    // cube's floor, 2.5 cells apart; lattice plane k = 18 touches only empty cells.
    let depth = 5u8;
    let h = 1.0 / 32.0;
    let z0 = -0.5 + 16.75 * h;
    let z1 = -0.5 + 19.25 * h;
    let mesh = procedural::parallel_planes(0.5, z0, z1, 4);
    // Winding as built (both normals +z): visibility would turn the lower sheet down.
    let params = gen_dataset::dataset::params::Params {
        depth,
        normalisation: identity(),
        orientation: gen_dataset::orient::OrientParams {
            mode: gen_dataset::orient::OrientMode::None,
            ..Default::default()
        },
        ..Default::default()
    };
    let l = gen_dataset::run::process::label_mesh(&mesh, &params, "planes").unwrap();
    let mut columns = 0;
    for i in 10..=22u16 {
        for j in 10..=22u16 {
            let at = |k: u16| {
                (0..l.labels.len())
                    .find(|&r| l.labels.i[r] == i && l.labels.j[r] == j && l.labels.k[r] == k)
                    .map(|r| l.labels.label[r])
            };
            assert_eq!(at(17), Some(OUTSIDE), "({i},{j},17) above the lower plane");
            assert_eq!(at(18), Some(NULL), "({i},{j},18) between the planes");
            assert_eq!(at(19), Some(INSIDE), "({i},{j},19) below the upper plane");
            columns += 1;
        }
    }
    assert_eq!(columns, 169);
}

#[test]
fn octree_surface_cells_equal_brute_force_and_corners_are_unique() {
    for (rel, mesh) in [
        ("hemisphere", load_fixture("topology/hemisphere.obj")),
        ("cube_soup", load_fixture("topology/cube_soup.obj")),
        ("sphere", procedural::sphere(0.3, 16, 8)),
    ] {
        let depth = 5;
        let l = label_at(&mesh, depth);
        let pos = &l.normalised.positions;
        let tris = &l.normalised.triangles;
        // Brute force over every finest cell, against every triangle.
        let mut brute = HashSet::new();
        let mut pairs = HashSet::new();
        for k in 0..32 {
            for j in 0..32 {
                for i in 0..32 {
                    let bx = gen_dataset::field::octree::cell_box([i, j, k], depth, depth);
                    for (ti, t) in tris.iter().enumerate() {
                        let [a, b, c] = t.map(|v| pos[v as usize]);
                        if gen_dataset::geometry::triangle_overlaps_box(a, b, c, &bx) {
                            brute.insert([i, j, k]);
                            pairs.insert(([i, j, k], ti as u32));
                        }
                    }
                }
            }
        }
        let tree: HashSet<[u32; 3]> = l.tree.surface.iter().map(|c| c.map(|v| v as u32)).collect();
        assert_eq!(
            tree.len(),
            l.tree.surface.len(),
            "{rel}: a surface cell twice"
        );
        assert_eq!(tree, brute, "{rel}: surface cells differ from brute force");
        let mut tree_pairs = HashSet::new();
        for c in 0..l.tree.surface.len() {
            for &t in l.tree.cell_triangles(c) {
                tree_pairs.insert((l.tree.surface[c].map(|v| v as u32), t));
            }
        }
        assert_eq!(tree_pairs, pairs, "{rel}: cell triangle lists differ");
        let corners: HashSet<[u32; 3]> =
            (0..l.labels.len()).map(|r| corner(&l.labels, r)).collect();
        assert_eq!(
            corners.len(),
            l.labels.len(),
            "{rel}: duplicate lattice points"
        );
        // Leaves tile the cube, and every leaf corner is a row.
        let mut vol = l.tree.surface.len() as u64;
        for e in &l.tree.empty {
            let s = 1u64 << (depth - e.level);
            vol += s * s * s;
            for d in 0..8u32 {
                let c = [0, 1, 2].map(|a| e.min[a] as u32 + ((d >> a) & 1) * s as u32);
                assert!(
                    corners.contains(&c),
                    "{rel}: corner {c:?} of an empty leaf missing"
                );
            }
        }
        assert_eq!(vol, 32 * 32 * 32);
    }
}

#[test]
fn sharp_wedge_needs_pseudo_normals() {
    let mesh = procedural::wedge(15.0, 1.0, 0.6);
    let depth = 6;
    let l: Labelled = label_at(&mesh, depth);
    let pos = &l.normalised.positions;
    let tris = &l.normalised.triangles;
    // Face normals only: zero edge and vertex pseudo-normals fall back to face normals.
    let face_only = PseudoNormals::faces_only(l.normals.face.clone(), pos.len());
    let cells = brute_cells(pos, tris, depth);
    let surface = gen_dataset::field::label::Surface {
        positions: pos,
        triangles: tris,
        normals: &face_only,
        bvh: None,
        solids: None,
    };
    let (mut wrong_with_faces, mut checked) = (0, 0);
    for r in 0..l.labels.len() {
        if l.labels.label[r] == NULL {
            continue;
        }
        let c = corner(&l.labels, r);
        let p = lattice_point(c[0], c[1], c[2], depth);
        if mesh_distance(p, pos, tris) <= 1e-6 {
            continue;
        }
        let inside = winding_number(p, pos, tris) > 0.5;
        assert_eq!(
            l.labels.label[r] == INSIDE,
            inside,
            "pseudo-normal sign wrong at {c:?}"
        );
        checked += 1;
        // The same closest-point search with face normals only.
        let mut cand: Vec<u32> = Vec::new();
        for d in 0..8u32 {
            let off = [d & 1, (d >> 1) & 1, (d >> 2) & 1];
            if (0..3).all(|a| c[a] >= off[a])
                && let Some(list) = cells.get(&[c[0] - off[0], c[1] - off[1], c[2] - off[2]])
            {
                cand.extend(list);
            }
        }
        cand.sort_unstable();
        cand.dedup();
        let s = surface.signed_among(p, cand.into_iter()).unwrap();
        if (s.sdf < 0.0) != inside {
            wrong_with_faces += 1;
        }
    }
    assert!(checked > 100);
    assert!(
        wrong_with_faces > 0,
        "face normals alone were never wrong: the test does not exercise the sharp edge"
    );
}

#[test]
fn global_closest_uses_the_whole_mesh() {
    let mesh = load_fixture("classic/spot_triangulated.obj");
    let depth = 6;
    let params = gen_dataset::dataset::params::Params {
        depth,
        closest: gen_dataset::field::label::Closest::Global,
        ..Default::default()
    };
    let l = gen_dataset::run::process::label_mesh(&mesh, &params, "spot").unwrap();
    let local = label_at(&mesh, depth);
    let pos = &l.normalised.positions;
    let tris = &l.normalised.triangles;
    // Same corners and the same null set as the local rule.
    assert_eq!(l.labels.i, local.labels.i);
    assert_eq!(l.labels.k, local.labels.k);
    assert_eq!(
        l.labels
            .label
            .iter()
            .map(|&x| x == NULL)
            .collect::<Vec<_>>(),
        local
            .labels
            .label
            .iter()
            .map(|&x| x == NULL)
            .collect::<Vec<_>>()
    );
    let rows: Vec<usize> = (0..l.labels.len())
        .filter(|&r| l.labels.label[r] != NULL)
        .collect();
    let checked: usize = rows
        .par_iter()
        .map(|&r| {
            let c = corner(&l.labels, r);
            let p = lattice_point(c[0], c[1], c[2], depth);
            let d = mesh_distance(p, pos, tris);
            let sdf = l.labels.sdf[r] as f64;
            assert!((sdf.abs() - d).abs() <= 1e-6, "{c:?}: |sdf| {sdf} vs {d}");
            if d > 1e-6 {
                let inside = winding_number(p, pos, tris) > 0.5;
                assert_eq!(l.labels.label[r] == INSIDE, inside, "{c:?}");
            }
            1
        })
        .sum();
    assert!(checked > 1000);
}

/// SHA-256 of a shape's rows as the columns' little-endian bytes, one column after another:
/// `i`, `j`, `k` (u16), `level`, `label` (u8), `sdf` (f32), `surface` (u8).
fn rows_sha256(l: &gen_dataset::field::label::Labels) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for c in [&l.i, &l.j, &l.k] {
        c.iter().for_each(|v| h.update(v.to_le_bytes()));
    }
    h.update(&l.level);
    h.update(&l.label);
    l.sdf.iter().for_each(|v| h.update(v.to_le_bytes()));
    h.update(&l.surface);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Label semantics 3 changes only exact ties between solids and sheets: shapes without
/// them keep every row. The hashes are of the points shards written by the binary before
/// the rule (label semantics 2, `gen-dataset run -i FIXTURE --depth D`, hashed by columns
/// as [`rows_sha256`] does), and the rule switched off (no solids) gives the same rows.
#[test]
fn shapes_without_ties_between_solids_and_sheets_keep_their_semantics_2_rows() {
    for (rel, depth, rows, want) in [
        (
            "classic/spot_triangulated.obj",
            8,
            484308,
            "877412fbc179c25bcf53e4a0c0ea27aedb99293d633f2603f3d8d483f1412018",
        ),
        (
            "classic/blub_open.obj",
            7,
            75465,
            "9566a12ac7d63e53686d07c56795b634046deebb9933625d80b74beff2ef3941",
        ),
        (
            "topology/cube_soup.obj",
            7,
            262695,
            "be49fc65ed38613288bdf4983f01af2c736bad3b3aadf5b55751bc35e10452b9",
        ),
        (
            "topology/torus3_in.obj",
            7,
            29759,
            "984887ee860e7dd0c0deb13a5f075a7604f1974033ce6465beecd1c6d373df8c",
        ),
        (
            "topology/nonoriented_edge.obj",
            7,
            41963,
            "224c4aec83c82e02972089b6cc0c206bc898335af691549cd33c17db57160f02",
        ),
        (
            "garments/makehuman/female_casualsuit01.obj",
            7,
            42724,
            "79625e39e277d713f2dbe3f27fbac05a14c2dac698b1c4953cd17930802c7cc0",
        ),
    ] {
        let l = label_at(&load_fixture(rel), depth);
        assert_eq!(l.labels.len(), rows, "{rel}");
        assert_eq!(rows_sha256(&l.labels), want, "{rel}");
        let without = common::labels_without_solids(&l);
        assert_eq!(rows_sha256(&without), want, "{rel} without solids");
    }
}
