//! The per-shape tables `surface/` and `samples/` (issue 14): surface point clouds on the mesh
//! by area, query points labelled by rules v1, unsigned distances, occupancy, near-surface
//! sigmas, determinism across threads and ranks, resume, and their rules in `check`.

use crate::common;

use common::{
    assert_ok, assert_same_dataset, brute_cells, fixture, load_fixture, mesh_distance, run,
    shape_rows, text, winding_number, write_obj,
};
use gen_dataset::dataset::params::Params;
use gen_dataset::dataset::read::{self, SampleRows, ShapeRow, SurfaceRows};
use gen_dataset::field::lattice::LatticeIndex;
use gen_dataset::geometry::{box_corner, box_triangles, closest_point_on_triangle};
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::normalise::Normalisation;
use gen_dataset::orient::{OrientMode, OrientParams};
use gen_dataset::run::process::{Labelled, label_mesh};
use glam::DVec3;
use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

/// Runs the binary quietly with `args` into `out`; asserts success.
fn generate(out: &Path, args: &[&str]) {
    let mut all: Vec<&str> = vec!["-o", out.to_str().unwrap(), "--progress", "quiet"];
    all.extend(args);
    assert_ok(&run(&all));
}

fn fix(rel: &str) -> String {
    fixture(rel).to_string_lossy().into_owned()
}

/// A shape's file of a per-shape table.
fn table_file(out: &Path, table: &str, row: &ShapeRow) -> PathBuf {
    let name = Path::new(&row.points_shard).file_name().unwrap();
    out.join(table).join(name)
}

/// Every shape's surface rows, by shape id.
fn surface_of(out: &Path) -> BTreeMap<String, SurfaceRows> {
    shape_rows(out)
        .into_iter()
        .map(|r| {
            let rows = read::read_surface(&table_file(out, "surface", &r), r.row_group as usize);
            (r.shape_id.clone(), rows.unwrap())
        })
        .collect()
}

/// Every shape's samples rows, by shape id.
fn samples_of(out: &Path) -> BTreeMap<String, SampleRows> {
    shape_rows(out)
        .into_iter()
        .map(|r| {
            let rows = read::read_samples(&table_file(out, "samples", &r), r.row_group as usize);
            (r.shape_id.clone(), rows.unwrap())
        })
        .collect()
}

/// Samples rows with their floats as bits, so NaN compares equal to itself.
fn sample_bits(s: &SampleRows) -> impl PartialEq + std::fmt::Debug {
    let b = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    (
        s.set.clone(),
        [
            b(&s.xyz[0]),
            b(&s.xyz[1]),
            b(&s.xyz[2]),
            b(&s.sdf),
            b(&s.udf),
        ],
        s.label.clone(),
        s.occupancy.clone(),
        s.sigma
            .iter()
            .map(|x| x.map(f32::to_bits))
            .collect::<Vec<_>>(),
    )
}

fn point(xyz: &[Vec<f32>; 3], r: usize) -> DVec3 {
    DVec3::new(xyz[0][r] as f64, xyz[1][r] as f64, xyz[2][r] as f64)
}

/// The parameters of a run at `depth` with the identity box and no re-orientation.
fn plain(depth: u8) -> Params {
    Params {
        depth,
        normalisation: Normalisation::Box {
            min: [-0.5; 3],
            max: [0.5; 3],
        },
        orientation: OrientParams {
            mode: OrientMode::None,
            ..OrientParams::default()
        },
        ..Params::default()
    }
}

/// What the library makes of `mesh` with `params`: the mesh every value is measured on.
fn measured(mesh: &Mesh, params: &Params) -> Labelled {
    label_mesh(mesh, params, "test").unwrap()
}

/// A closed axis-aligned box, outward winding, appended to `p` and `t`.
fn push_box(p: &mut Vec<DVec3>, t: &mut Vec<[u32; 3]>, lo: f64, hi: f64) {
    let base = p.len() as u32;
    let (l, h) = (DVec3::splat(lo), DVec3::splat(hi));
    p.extend((0..8).map(|i| box_corner(i, l, h)));
    t.extend(box_triangles().map(|f| f.map(|v| v + base)));
}

#[test]
fn surface_points_lie_on_their_face_and_carry_its_normal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let inputs = [
        "classic/spot_triangulated.obj",
        "topology/hemisphere.obj",
        "garments/cloth_z_up.obj",
    ];
    let mut args = vec!["--depth", "5", "--surface-points", "3000,300"];
    let paths: Vec<String> = inputs.iter().map(|r| fix(r)).collect();
    for p in &paths {
        args.extend(["-i", p.as_str()]);
    }
    generate(&out, &args);
    let surface = surface_of(&out);
    assert_eq!(surface.len(), 3);
    for row in shape_rows(&out) {
        let rows = &surface[&row.shape_id];
        let params = Params {
            depth: 5,
            ..Params::default()
        };
        let l = measured(
            &load_fixture(row.source.split("fixtures/").nth(1).unwrap()),
            &params,
        );
        let (pos, tri) = (&l.normalised.positions, &l.normalised.triangles);
        let mut sets = rows.set.clone();
        sets.dedup();
        assert_eq!(sets, [300, 3000], "{}", row.shape_id);
        assert_eq!(rows.set.len(), 3300);
        for r in 0..rows.set.len() {
            let p = point(&rows.xyz, r);
            let f = rows.face[r] as usize;
            let [a, b, c] = tri[f].map(|v| pos[v as usize]);
            let (_, d2, _) = closest_point_on_triangle(p, a, b, c);
            assert!(
                d2.sqrt() < 1e-6,
                "{} row {r}: {} from its face",
                row.shape_id,
                d2.sqrt()
            );
            let n = l.normals.face[f].as_vec3().to_array();
            assert_eq!([rows.normal[0][r], rows.normal[1][r], rows.normal[2][r]], n);
        }
    }
}

#[test]
fn surface_shares_follow_the_areas() {
    // Two triangles apart, areas 1 : 9; which one a point is on is told by its height.
    let dir = tempfile::tempdir().unwrap();
    let p = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(0.1, 0.0, 0.0),
        DVec3::new(0.0, 0.1, 0.0),
        DVec3::new(0.0, 0.0, 0.2),
        DVec3::new(0.3, 0.0, 0.2),
        DVec3::new(0.0, 0.3, 0.2),
    ];
    let obj = dir.path().join("two.obj");
    write_obj(&obj, &p, &[[0, 1, 2], [3, 4, 5]]);
    let out = dir.path().join("out");
    let o = obj.to_string_lossy().into_owned();
    generate(
        &out,
        &[
            "-i",
            &o,
            "--box",
            "0.5",
            "--orient",
            "none",
            "--depth",
            "3",
            "--surface-points",
            "100000",
        ],
    );
    let rows = surface_of(&out).into_values().next().unwrap();
    let small = rows.xyz[2].iter().filter(|&&z| z < 0.1).count() as f64;
    let n = rows.xyz[2].len() as f64;
    assert_eq!(n, 100_000.0);
    let (e0, e1) = (0.1 * n, 0.9 * n);
    let chi2 = (small - e0).powi(2) / e0 + (n - small - e1).powi(2) / e1;
    assert!(
        chi2 < 10.83,
        "chi-square {chi2} with 1 dof (p = 0.001): {small} of {n} on the small one"
    );
}

const SETS: [&str; 6] = [
    "--surface-points",
    "100,1000",
    "--samples",
    "near-surface:3000:0.08/0.02/0.003:1/49/50,uniform:8",
    "--samples",
    "random:500",
];

fn hashes(out: &Path) -> Vec<(String, String)> {
    let mut v = Vec::new();
    for table in ["points", "surface", "samples"] {
        for f in common::shard_files(out, table) {
            let (h, _) = gen_dataset::dataset::manifest::hash_file(&f).unwrap();
            v.push((
                format!("{table}/{}", f.file_name().unwrap().to_string_lossy()),
                h,
            ));
        }
    }
    v
}

#[test]
fn tables_are_the_same_whatever_the_threads_and_ranks() {
    let dir = tempfile::tempdir().unwrap();
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    let mut args = vec!["--depth", "5"];
    args.extend(SETS);
    generate(&one, &[&args[..], &["--threads", "1"]].concat());
    generate(&two, &[&args[..], &["--threads", "2"]].concat());
    let h = hashes(&one);
    assert_eq!(h.len(), 3);
    assert_eq!(h, hashes(&two), "shards differ between 1 and 2 threads");
    // Two ranks of a plan, finalised: the same rows for every shape.
    let ranks = dir.path().join("ranks");
    let r = ranks.to_str().unwrap();
    assert_ok(&run(
        &[&["plan", "-o", r, "--world", "2"], &args[..]].concat()
    ));
    for rank in ["0", "1"] {
        assert_ok(&run(&["-o", r, "--rank", rank, "--progress", "quiet"]));
    }
    assert_ok(&run(&["finalize", r]));
    assert_same_dataset(&ranks, &one);
    let (a, b) = (surface_of(&ranks), surface_of(&one));
    assert_eq!(a, b, "surface rows differ between ranks and one process");
    let (a, b) = (samples_of(&ranks), samples_of(&one));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (id, s) in &a {
        assert_eq!(sample_bits(s), sample_bits(&b[id]), "samples of {id}");
    }
    // The manifest lists the tables with their totals; stats count their rows.
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("manifest.json")).unwrap()).unwrap();
    let shapes = m["totals"]["shapes"].as_u64().unwrap();
    assert_eq!(
        m["totals"]["tables"]["surface"].as_u64(),
        Some(1100 * shapes)
    );
    assert_eq!(
        m["totals"]["tables"]["samples"].as_u64(),
        Some(4012 * shapes)
    );
    let files = &m["shards"][0]["tables"];
    assert_eq!(files[0]["file"], "surface/part-00000-000.parquet");
    assert_eq!(files[1]["table"], "samples");
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(one.join("stats/00000.json")).unwrap())
            .unwrap();
    assert_eq!(stats["table_rows"]["samples"].as_u64(), Some(4012 * shapes));
    let c = run(&["check", one.to_str().unwrap()]);
    assert_ok(&c);
}

#[test]
fn points_rows_are_unchanged_by_the_tables() {
    let dir = tempfile::tempdir().unwrap();
    let (with, without) = (dir.path().join("with"), dir.path().join("without"));
    let ins = [
        "-i",
        &fix("classic/spot_triangulated.obj"),
        "-i",
        &fix("topology/hemisphere.obj"),
    ]
    .map(String::from);
    let ins: Vec<&str> = ins.iter().map(String::as_str).collect();
    generate(&without, &[&ins[..], &["--depth", "5"]].concat());
    generate(&with, &[&ins[..], &["--depth", "5"], &SETS[..]].concat());
    assert_same_dataset(&with, &without);
    assert!(!without.join("surface").exists() && !without.join("samples").exists());
    let m = std::fs::read_to_string(without.join("manifest.json")).unwrap();
    assert!(
        !m.contains("surface_points") && !m.contains("\"tables\""),
        "{m}"
    );
}

#[test]
fn query_points_on_lattice_corners_get_their_rows_of_points() {
    // uniform:16 centres are the odd lattice points of depth 5.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let (a, b, c) = (
        fix("classic/spot_triangulated.obj"),
        fix("topology/hemisphere.obj"),
        fix("garments/cloth_z_up.obj"),
    );
    generate(
        &out,
        &[
            "-i",
            &a,
            "-i",
            &b,
            "-i",
            &c,
            "--depth",
            "5",
            "--samples",
            "uniform:16",
        ],
    );
    let samples = samples_of(&out);
    let mut matched = 0;
    for row in shape_rows(&out) {
        let pts = read::read_points(&out.join(&row.points_shard), row.row_group as usize).unwrap();
        let index = LatticeIndex::new(&pts.labels, 5).unwrap();
        let s = &samples[&row.shape_id];
        assert_eq!(s.label.len(), 4096);
        for r in 0..s.label.len() {
            let ijk = [0, 1, 2].map(|a| (s.xyz[a][r] as f64 + 0.5) * 32.0);
            assert!(ijk.iter().all(|c| c.fract() == 0.0), "{ijk:?}");
            let [i, j, k] = ijk.map(|c| c as u32);
            match index.find(i, j, k) {
                Some(q) => {
                    assert_eq!(
                        s.label[r], pts.labels.label[q],
                        "{} at {ijk:?}",
                        row.shape_id
                    );
                    assert_eq!(
                        s.sdf[r].to_bits(),
                        pts.labels.sdf[q].to_bits(),
                        "{} at {ijk:?}",
                        row.shape_id
                    );
                    matched += 1;
                }
                // Not a leaf corner: inside or on the side of an empty leaf.
                None => assert_eq!(s.label[r], 2, "{} at {ijk:?}", row.shape_id),
            }
        }
    }
    assert!(
        matched > 1000,
        "only {matched} samples fell on corners with rows"
    );
}

#[test]
fn random_points_in_empty_leaves_are_null_and_in_surface_cells_signed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let (a, b) = (
        fix("classic/spot_triangulated.obj"),
        fix("garments/cloth_z_up.obj"),
    );
    generate(
        &out,
        &[
            "-i",
            &a,
            "-i",
            &b,
            "--depth",
            "5",
            "--samples",
            "random:20000",
            "--samples",
            "near-surface:20000:0.01",
        ],
    );
    let samples = samples_of(&out);
    for row in shape_rows(&out) {
        let pts = read::read_points(&out.join(&row.points_shard), row.row_group as usize).unwrap();
        let l = &pts.labels;
        // Surface cells from the points rows alone (bit 0 of a cell's minimum corner).
        let cells: HashSet<[u32; 3]> = (0..l.len())
            .filter(|&r| l.surface[r] & 1 == 1)
            .map(|r| [l.i[r] as u32, l.j[r] as u32, l.k[r] as u32])
            .collect();
        let s = &samples[&row.shape_id];
        let (mut null, mut signed) = (0, 0);
        for r in 0..s.label.len() {
            let u = [0, 1, 2].map(|a| (s.xyz[a][r] as f64 + 0.5) * 32.0);
            if u.iter().any(|c| c.fract() == 0.0) {
                continue; // on a lattice plane: more than one leaf touches it
            }
            if u.iter().any(|c| *c < 0.0 || *c > 32.0) {
                assert_eq!(s.label[r], 2, "outside the cube");
                continue;
            }
            let cell = u.map(|c| c.floor() as u32);
            if cells.contains(&cell) {
                assert!(
                    s.label[r] < 2 && !s.sdf[r].is_nan(),
                    "{} row {r} in surface cell {cell:?}",
                    row.shape_id
                );
                signed += 1;
            } else {
                assert!(
                    s.label[r] == 2 && s.sdf[r].is_nan(),
                    "{} row {r} in empty leaf {cell:?}",
                    row.shape_id
                );
                null += 1;
            }
        }
        assert!(
            null > 1000 && signed > 1000,
            "{}: {null} null, {signed} signed",
            row.shape_id
        );
    }
}

/// A torus inside the cube, as an OBJ, and the run's parameters for it.
fn torus(dir: &Path) -> (String, Mesh) {
    let t = gen_dataset::mesh::procedural::torus(0.3, 0.1, 40, 20);
    let pos: Vec<DVec3> = t
        .positions
        .iter()
        .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .collect();
    let path = dir.join("torus.obj");
    write_obj(&path, &pos, &t.triangles);
    let mesh = gen_dataset::mesh::load::load_path(&path).unwrap().mesh;
    (path.to_string_lossy().into_owned(), mesh)
}

#[test]
fn local_and_unsigned_distances_equal_brute_force() {
    let dir = tempfile::tempdir().unwrap();
    let (obj, mesh) = torus(dir.path());
    let out = dir.path().join("out");
    generate(
        &out,
        &[
            "-i",
            &obj,
            "--box",
            "0.5",
            "--orient",
            "none",
            "--depth",
            "5",
            "--samples",
            "random:3000,near-surface:3000:0.05/0.005",
        ],
    );
    let l = measured(&mesh, &plain(5));
    let (pos, tri) = (&l.normalised.positions, &l.normalised.triangles);
    let cells = brute_cells(pos, tri, 5);
    let s = samples_of(&out).into_values().next().unwrap();
    let mut local = 0;
    for r in 0..s.label.len() {
        let p = point(&s.xyz, r);
        let want = mesh_distance(p, pos, tri) as f32;
        assert_eq!(s.udf[r], want, "row {r} at {p}");
        let u = [p.x, p.y, p.z].map(|c| (c + 0.5) * 32.0);
        if s.label[r] == 2 || u.iter().any(|c| c.fract() == 0.0) {
            continue;
        }
        let cell = u.map(|c| c.floor() as u32);
        let tris = &cells[&cell];
        let d2 = tris
            .iter()
            .map(|&t| {
                let [a, b, c] = tri[t as usize].map(|v| pos[v as usize]);
                closest_point_on_triangle(p, a, b, c).1
            })
            .fold(f64::INFINITY, f64::min);
        assert_eq!(s.sdf[r].abs(), d2.sqrt() as f32, "row {r} at {p}");
        assert!(s.sdf[r].abs() >= s.udf[r]);
        local += 1;
    }
    assert!(local > 1000, "{local}");
}

/// Checks every sample's occupancy of the shape in `out` against `inside` (None: the point
/// is too close to call); returns the number checked.
fn occupancy_matches(s: &SampleRows, inside: impl Fn(DVec3) -> Option<bool>) -> usize {
    let mut checked = 0;
    for r in 0..s.label.len() {
        let p = point(&s.xyz, r);
        let got = s.occupancy[r].expect("a closed shape has an occupancy");
        if let Some(want) = inside(p) {
            assert_eq!(got == 1, want, "row {r} at {p} (udf {})", s.udf[r]);
            checked += 1;
        }
    }
    checked
}

const OCCUPANCY_SETS: &str = "random:3000,near-surface:6000:0.02/0.003";

#[test]
fn occupancy_of_spot_and_a_torus_is_the_winding_number_s() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("spot");
    let spot = fix("classic/spot_triangulated.obj");
    generate(
        &out,
        &["-i", &spot, "--depth", "5", "--samples", OCCUPANCY_SETS],
    );
    let params = Params {
        depth: 5,
        ..Params::default()
    };
    let l = measured(&load_fixture("classic/spot_triangulated.obj"), &params);
    let s = samples_of(&out).into_values().next().unwrap();
    let (pos, tri) = (&l.normalised.positions, &l.normalised.triangles);
    // The generalised winding number, brute force: 0 outside and +-1 inside a closed mesh.
    let call = |w: f64| {
        (w.abs() > 0.9)
            .then_some(true)
            .or((w.abs() < 0.1).then_some(false))
    };
    let n = occupancy_matches(&s, |p| call(winding_number(p, pos, tri)));
    assert!(n >= 8990, "{n}");

    let (obj, mesh) = torus(dir.path());
    let out = dir.path().join("torus");
    generate(
        &out,
        &[
            "-i",
            &obj,
            "--box",
            "0.5",
            "--depth",
            "5",
            "--samples",
            OCCUPANCY_SETS,
        ],
    );
    let l = measured(
        &mesh,
        &Params {
            depth: 5,
            normalisation: plain(5).normalisation,
            ..Params::default()
        },
    );
    let (pos, tri) = (&l.normalised.positions, &l.normalised.triangles);
    let s = samples_of(&out).into_values().next().unwrap();
    let n = occupancy_matches(&s, |p| call(winding_number(p, pos, tri)));
    assert!(n >= 8990, "{n}");
    let inside = s.occupancy.iter().filter(|o| **o == Some(1)).count();
    assert!(inside > 1000, "{inside} points inside the torus");
}

#[test]
fn nested_boxes_are_a_shell_around_a_cavity() {
    let dir = tempfile::tempdir().unwrap();
    let (mut p, mut t) = (Vec::new(), Vec::new());
    push_box(&mut p, &mut t, -0.4, 0.4);
    push_box(&mut p, &mut t, -0.2, 0.2);
    let obj = dir.path().join("nested.obj");
    write_obj(&obj, &p, &t);
    let out = dir.path().join("out");
    let o = obj.to_string_lossy().into_owned();
    generate(
        &out,
        &[
            "-i",
            &o,
            "--box",
            "0.5",
            "--depth",
            "5",
            "--samples",
            OCCUPANCY_SETS,
        ],
    );
    let s = samples_of(&out).into_values().next().unwrap();
    // Inside the outer box and outside the inner one, by coordinates.
    let n = occupancy_matches(&s, |q| {
        let m = q.abs().max_element();
        ((m - 0.4).abs() > 1e-6 && (m - 0.2).abs() > 1e-6).then_some(m < 0.4 && m > 0.2)
    });
    assert!(n >= 8990, "{n}");
    let cavity = (0..s.label.len())
        .filter(|&r| point(&s.xyz, r).abs().max_element() < 0.19)
        .count();
    assert!(cavity > 100, "{cavity} points in the cavity");
}

#[test]
fn open_shapes_have_null_occupancy() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let (a, b, c) = (
        fix("classic/spot_triangulated.obj"),
        fix("topology/hemisphere.obj"),
        fix("classic/blub_open.obj"),
    );
    generate(
        &out,
        &[
            "-i",
            &a,
            "-i",
            &b,
            "-i",
            &c,
            "--depth",
            "4",
            "--samples",
            "random:500",
        ],
    );
    for (id, s) in samples_of(&out) {
        let nulls = s.occupancy.iter().filter(|o| o.is_none()).count();
        if id.contains("spot") {
            assert_eq!(nulls, 0, "spot is closed");
        } else {
            assert_eq!(nulls, 500, "{id} is open");
        }
    }
}

#[test]
fn near_surface_offsets_have_the_requested_sigmas() {
    // A flat square at z = 0: a sample's z is its offset's normal component.
    let dir = tempfile::tempdir().unwrap();
    let p = [
        DVec3::new(-0.4, -0.4, 0.0),
        DVec3::new(0.4, -0.4, 0.0),
        DVec3::new(0.4, 0.4, 0.0),
        DVec3::new(-0.4, 0.4, 0.0),
    ];
    let obj = dir.path().join("square.obj");
    write_obj(&obj, &p, &[[0, 1, 2], [0, 2, 3]]);
    let out = dir.path().join("out");
    let o = obj.to_string_lossy().into_owned();
    let ndf = "near-surface:10000:0.08/0.02/0.003:1/49/50";
    generate(
        &out,
        &[
            "-i",
            &o,
            "--box",
            "0.5",
            "--orient",
            "none",
            "--depth",
            "3",
            "--samples",
            "near-surface:150000:0.08/0.02/0.003",
            "--samples",
            ndf,
        ],
    );
    let s = samples_of(&out).into_values().next().unwrap();
    for sigma in [0.08f32, 0.02, 0.003] {
        let z: Vec<f64> = (0..s.label.len())
            .filter(|&r| s.sigma[r] == Some(sigma) && s.set[r] != ndf)
            .map(|r| s.xyz[2][r] as f64)
            .collect();
        assert_eq!(z.len(), 50_000);
        let mean = z.iter().sum::<f64>() / z.len() as f64;
        let sd = (z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / z.len() as f64).sqrt();
        assert!(
            (sd / sigma as f64 - 1.0).abs() < 0.03,
            "sigma {sigma}: measured {sd}"
        );
        assert!(
            mean.abs() < 0.03 * sigma as f64,
            "sigma {sigma}: mean {mean}"
        );
    }
    // NDF's shares: 1 %, 49 %, 50 %.
    let count = |sigma: f32| {
        (0..s.label.len())
            .filter(|&r| s.set[r] == ndf && s.sigma[r] == Some(sigma))
            .count()
    };
    assert_eq!([count(0.08), count(0.02), count(0.003)], [100, 4900, 5000]);
    assert!(s.occupancy.iter().all(Option::is_none), "a square is open");
}

#[test]
fn a_killed_run_s_table_files_are_discarded_and_redone() {
    let dir = tempfile::tempdir().unwrap();
    let (clean, killed) = (dir.path().join("clean"), dir.path().join("killed"));
    let mut args = vec!["--depth", "4", "--shard-size", "1"];
    args.extend(SETS);
    generate(&clean, &args);
    generate(&killed, &args);
    // As a kill leaves it: the last shard set without its shapes file, a half-written table
    // file, and no completion marker or manifest.
    let last = common::shard_files(&killed, "shapes").pop().unwrap();
    let name = last.file_name().unwrap().to_string_lossy().into_owned();
    std::fs::remove_file(&last).unwrap();
    std::fs::remove_file(killed.join("completions/00000")).unwrap();
    std::fs::remove_file(killed.join("manifest.json")).unwrap();
    std::fs::write(
        killed.join("samples").join(".part-00000-099.parquet.tmp"),
        b"half",
    )
    .unwrap();
    assert!(killed.join("surface").join(&name).exists());
    let o = run(&[
        &["-o", killed.to_str().unwrap(), "--progress", "log"],
        &args[..],
    ]
    .concat());
    assert_ok(&o);
    assert!(text(&o).contains("already committed"), "{}", text(&o));
    assert_eq!(hashes(&killed), hashes(&clean));
    assert!(!killed.join("samples/.part-00000-099.parquet.tmp").exists());
    assert_ok(&run(&["check", killed.to_str().unwrap()]));
}

#[test]
fn kill_9_during_a_run_with_tables_then_rerun_equals_a_clean_run() {
    let dir = tempfile::tempdir().unwrap();
    let (clean, killed) = (dir.path().join("clean"), dir.path().join("killed"));
    let mut args = vec!["--depth", "6", "--shard-size", "1", "--threads", "1"];
    args.extend(SETS);
    generate(&clean, &args);
    let mut child = common::bin()
        .args(
            [
                &["-o", killed.to_str().unwrap(), "--progress", "quiet"],
                &args[..],
            ]
            .concat(),
        )
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Killed once its second shard set is committed: the third is then being written.
    let second = killed.join("shapes/part-00000-001.parquet");
    let start = std::time::Instant::now();
    while !second.exists() && start.elapsed().as_secs() < 120 {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run ended before it could be killed");
    assert!(!killed.join("completions/00000").exists());
    generate(&killed, &args);
    assert_eq!(hashes(&killed), hashes(&clean));
    for table in ["points", "surface", "samples", "shapes"] {
        let names: Vec<String> = std::fs::read_dir(killed.join(table))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(
            names.iter().all(|n| !n.ends_with(".tmp")),
            "{table}: {names:?}"
        );
    }
    assert_ok(&run(&["check", killed.to_str().unwrap()]));
}

#[test]
fn a_pipeline_file_sets_the_tables_and_a_plan_carries_them() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("p.toml");
    std::fs::write(
        &toml,
        "[source]\nkind = \"demo\"\n[octree]\ndepth = 4\n[samples]\nsurface_points = [200]\nsets = [\"random:300\", \"uniform:4\"]\n",
    )
    .unwrap();
    let t = toml.to_str().unwrap();
    let out = dir.path().join("out");
    generate(&out, &["--pipeline", t]);
    for (_, s) in samples_of(&out) {
        assert_eq!(s.label.len(), 364);
    }
    assert!(surface_of(&out).values().all(|s| s.set == vec![200; 200]));
    let planned = dir.path().join("planned");
    let p = planned.to_str().unwrap();
    assert_ok(&run(&["plan", "--pipeline", t, "-o", p]));
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(planned.join("plan.json")).unwrap()).unwrap();
    assert_eq!(plan["params"]["surface_points"], serde_json::json!([200]));
    assert_eq!(
        plan["params"]["samples"],
        serde_json::json!(["random:300", "uniform:4"])
    );
    assert_ok(&run(&["-o", p, "--progress", "quiet"]));
    assert_eq!(samples_of(&planned).len(), samples_of(&out).len());
    let refused = run(&["-o", p, "--samples", "random:5", "--progress", "quiet"]);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused));
    assert!(text(&refused).contains("samples"), "{}", text(&refused));
}

#[test]
fn bad_sets_are_usage_errors() {
    for (args, want) in [
        (vec!["--samples", "gauss:3"], "near-surface:N:SIGMA"),
        (vec!["--samples", "near-surface:10:0.1/0.2:1"], "shares"),
        (vec!["--samples", "uniform:1000"], "outside"),
        (vec!["--surface-points", "0"], "outside"),
        (
            vec!["--samples", "random:5", "--samples", "random:5"],
            "twice",
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let mut all = vec!["-o", out.to_str().unwrap(), "--depth", "3"];
        all.extend(args.iter());
        let o = run(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(want), "{args:?}: {}", text(&o));
        assert!(!out.join("points").exists(), "{args:?} wrote output");
    }
}

/// Runs `check --json` (with `extra` flags); the exit code, the problem kinds and the report.
fn check(out: &Path, extra: &[&str]) -> (i32, Vec<String>, serde_json::Value) {
    let o = run(&[&["check", out.to_str().unwrap(), "--json"], extra].concat());
    let v: serde_json::Value =
        serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&o)));
    let mut kinds: Vec<String> = v["problems"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["kind"].as_str().unwrap().to_string())
        .collect();
    kinds.sort();
    kinds.dedup();
    (o.status.code().unwrap(), kinds, v)
}

/// `batch` with float column `name` changed by `f` at row `r`.
fn edit_f32(
    batch: arrow_array::RecordBatch,
    name: &str,
    r: usize,
    f: impl Fn(f32) -> f32,
) -> arrow_array::RecordBatch {
    use arrow_array::{Array, ArrayRef, Float32Array};
    let idx = batch.schema().index_of(name).unwrap();
    let col = batch
        .column(idx)
        .as_any()
        .downcast_ref::<Float32Array>()
        .unwrap();
    let mut v: Vec<Option<f32>> = col.iter().collect();
    v[r] = v[r].map(&f);
    let mut cols: Vec<ArrayRef> = batch.columns().to_vec();
    cols[idx] = std::sync::Arc::new(Float32Array::from(v));
    assert_eq!(cols[idx].len(), batch.num_rows());
    arrow_array::RecordBatch::try_new(batch.schema(), cols).unwrap()
}

#[test]
fn check_finds_broken_tables() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good");
    let (a, b) = (
        fix("classic/spot_triangulated.obj"),
        fix("topology/hemisphere.obj"),
    );
    generate(
        &good,
        &[&["-i", &a, "-i", &b, "--depth", "5"], &SETS[..]].concat(),
    );
    let (code, kinds, v) = check(&good, &[]);
    assert_eq!((code, kinds.len()), (0, 0), "{v:#}");
    let case = |name: &str, damage: &dyn Fn(&Path)| -> (i32, Vec<String>, serde_json::Value) {
        let copy = dir.path().join(name);
        let o = std::process::Command::new("cp")
            .args(["-r", good.to_str().unwrap(), copy.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success());
        damage(&copy);
        check(&copy, &[])
    };
    let surface = |d: &Path| d.join("surface/part-00000-000.parquet");
    let samples = |d: &Path| d.join("samples/part-00000-000.parquet");
    // A surface point moved off the mesh (the manifest's checksum then differs too).
    let (code, kinds, _) = case("off", &|d| {
        common::rewrite_parquet(&surface(d), |rg, b| {
            if rg == 0 {
                edit_f32(b, "x", 7, |x| x + 0.01)
            } else {
                b
            }
        })
    });
    assert_eq!(
        (code, kinds.clone()),
        (1, vec!["checksum".to_string(), "off_mesh".into()]),
        "{kinds:?}"
    );
    // A negative unsigned distance; a label against its sdf; a wrong udf.
    let (_, kinds, _) = case("negative", &|d| {
        common::rewrite_parquet(&samples(d), |rg, b| {
            if rg == 1 {
                edit_f32(b, "udf", 0, |_| -1.0)
            } else {
                b
            }
        })
    });
    assert!(kinds.contains(&"distance".to_string()), "{kinds:?}");
    let (_, kinds, v) = case("sign", &|d| {
        common::rewrite_parquet(&samples(d), |_, b| {
            let sdf = b
                .column_by_name("sdf")
                .unwrap()
                .as_any()
                .downcast_ref::<arrow_array::Float32Array>()
                .unwrap()
                .clone();
            let r = (0..sdf.len())
                .find(|&r| !sdf.value(r).is_nan() && sdf.value(r) != 0.0)
                .unwrap();
            edit_f32(b, "sdf", r, |x| -x)
        })
    });
    assert!(kinds.contains(&"sdf".to_string()), "{v:#}");
    let (_, kinds, _) = case("udf", &|d| {
        common::rewrite_parquet(&samples(d), |rg, b| {
            if rg == 0 {
                edit_f32(b, "udf", 5, |x| x * 1.5 + 1e-3)
            } else {
                b
            }
        })
    });
    assert!(kinds.contains(&"off_mesh".to_string()), "{kinds:?}");
    // An occupancy flipped on spot (closed).
    let spot_rg = shape_rows(&good)
        .iter()
        .find(|r| r.shape_id.contains("spot"))
        .unwrap()
        .row_group as usize;
    let (_, kinds, v) = case("occupancy", &|d| {
        common::rewrite_parquet(&samples(d), |rg, b| {
            if rg != spot_rg {
                return b;
            }
            use arrow_array::{Array, ArrayRef, UInt8Array};
            let idx = b.schema().index_of("occupancy").unwrap();
            let col = b.column(idx).as_any().downcast_ref::<UInt8Array>().unwrap();
            let mut v: Vec<Option<u8>> = col.iter().collect();
            v[0] = v[0].map(|o| 1 - o);
            let mut cols: Vec<ArrayRef> = b.columns().to_vec();
            cols[idx] = std::sync::Arc::new(UInt8Array::from(v));
            arrow_array::RecordBatch::try_new(b.schema(), cols).unwrap()
        })
    });
    assert!(kinds.contains(&"occupancy".to_string()), "{v:#}");
    // A missing table file; an uncommitted one; a temporary one.
    let (_, kinds, _) = case("missing", &|d| std::fs::remove_file(surface(d)).unwrap());
    assert!(kinds.contains(&"missing_file".to_string()), "{kinds:?}");
    let (_, kinds, _) = case("orphan", &|d| {
        std::fs::copy(samples(d), d.join("samples/part-00000-001.parquet")).unwrap();
        std::fs::write(d.join("surface/.part-00000-001.parquet.tmp"), b"x").unwrap();
    });
    assert_eq!(kinds, vec!["temp_file".to_string(), "uncommitted".into()]);
    // By the rows alone, the point off the mesh is not seen, and a note says so.
    let copy = dir.path().join("rows-only");
    std::process::Command::new("cp")
        .args(["-r", good.to_str().unwrap(), copy.to_str().unwrap()])
        .output()
        .unwrap();
    std::fs::remove_file(copy.join("manifest.json")).unwrap();
    common::rewrite_parquet(&surface(&copy), |rg, b| {
        if rg == 0 {
            edit_f32(b, "x", 7, |x| x + 0.01)
        } else {
            b
        }
    });
    let (code, kinds, v) = check(&copy, &["--rows-only"]);
    assert_eq!((code, kinds.len()), (0, 0), "{v:#}");
    assert!(v["notes"].to_string().contains("rows only"), "{v:#}");
    let (code, kinds, _) = check(&copy, &[]);
    assert_eq!((code, kinds), (1, vec!["off_mesh".to_string()]));
}
