//! Issue 21 ("exact at the edges of the rules"): each reported case through the real
//! binary, its rows compared with an exact rational reference of rules v1
//! (`common::exact`) on the few cells involved.

use crate::common;

use common::exact::{self, Topology};
use common::{assert_ok, run, shape_rows, shard_files, text};
use gen_dataset::dataset::params::Params;
use gen_dataset::field::label::{INSIDE, NULL, OUTSIDE};
use gen_dataset::mesh::load::load_path;
use gen_dataset::mesh::normalise::Normalisation;
use gen_dataset::orient::{OrientMode, OrientParams};
use gen_dataset::run::process::{Labelled, label_mesh};
use std::path::Path;

/// What a case produced: the library's labelled mesh and the binary's rows.
struct Case {
    lib: Labelled,
    rows: gen_dataset::field::label::Labels,
    surface_cells: u64,
    out: std::path::PathBuf,
    _dir: tempfile::TempDir,
}

/// Writes `obj`, runs the binary on it (`--orient none --threads 2` and `args`), and
/// labels it in the library with the same parameters.
fn case(obj: &str, depth: u8, normalisation: Normalisation, args: &[&str]) -> Case {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("mesh.obj");
    std::fs::write(&file, obj).unwrap();
    let out = dir.path().join("out");
    let depth_s = depth.to_string();
    let mut a = vec![
        "-i",
        file.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--depth",
        &depth_s,
        "--threads",
        "2",
        "--orient",
        "none",
        "--progress",
        "quiet",
    ];
    a.extend_from_slice(args);
    assert_ok(&run(&a));
    let shapes = shape_rows(&out);
    assert_eq!(shapes.len(), 1);
    let pts = gen_dataset::dataset::read::read_points(&out.join(&shapes[0].points_shard), 0)
        .unwrap()
        .labels;
    let params = Params {
        depth,
        normalisation,
        orientation: OrientParams {
            mode: OrientMode::None,
            ..OrientParams::default()
        },
        ..Params::default()
    };
    let mesh = load_path(&file).unwrap().mesh;
    let lib = label_mesh(&mesh, &params, "mesh").unwrap();
    let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
    assert!(
        lib.labels.i == pts.i
            && lib.labels.j == pts.j
            && lib.labels.k == pts.k
            && lib.labels.label == pts.label
            && bits(&lib.labels.sdf) == bits(&pts.sdf),
        "library and binary rows differ"
    );
    Case {
        lib,
        rows: pts,
        surface_cells: shapes[0].surface_cells,
        out,
        _dir: dir,
    }
}

/// Compares every row with the exact reference: the same corners in the same order, the
/// same levels and null set, and for each signed corner the exact distance (to f32
/// rounding) and the label of the exact sign. Returns (signed corners, signs checked).
fn assert_rules(c: &Case, depth: u8) -> (usize, usize) {
    let pos: Vec<exact::V> = c
        .lib
        .normalised
        .positions
        .iter()
        .map(|&p| exact::v(p))
        .collect();
    let tris = &c.lib.normalised.triangles;
    let surface = exact::surface_cells(&pos, tris, depth);
    assert_eq!(surface.len() as u64, c.surface_cells, "surface cells");
    let rows = exact::leaf_corners(&surface, depth);
    let l = &c.rows;
    assert_eq!(l.len(), rows.len(), "row count");
    let topo = Topology::new(tris);
    let (mut signed, mut signs) = (0, 0);
    for (r, (corner, level)) in rows.iter().enumerate() {
        let got = [l.i[r], l.j[r], l.k[r]].map(u32::from);
        assert_eq!(&got, corner, "row {r}");
        assert_eq!(l.level[r], *level, "level of {corner:?}");
        let Some(want) = exact::signed_corner(*corner, depth, &surface, &pos, tris, &topo) else {
            assert_eq!(l.label[r], NULL, "{corner:?} touches no surface cell");
            assert!(l.sdf[r].is_nan());
            continue;
        };
        signed += 1;
        let sdf = l.sdf[r] as f64;
        let d = exact::sdf(&want);
        assert!(
            (sdf.abs() - d.abs()).abs() <= 1e-7 * (1.0 + d.abs()),
            "{corner:?}: |sdf| {sdf} vs exact {d}"
        );
        assert!(
            !(l.sdf[r] == 0.0 && l.sdf[r].is_sign_negative()),
            "{corner:?}: -0.0"
        );
        assert_eq!(
            l.label[r] == INSIDE,
            l.sdf[r] < 0.0,
            "{corner:?}: label and sdf sign"
        );
        if want.sign != 0 {
            let label = if want.sign < 0 { INSIDE } else { OUTSIDE };
            assert_eq!(
                l.label[r], label,
                "{corner:?}: label {} but the exact rule gives {label} (triangle {}, {:?})",
                l.label[r], want.triangle, want.feature
            );
            signs += 1;
        }
    }
    (signed, signs)
}

fn check_passes(out: &Path) {
    let o = run(&["check", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
}

const CUBE: &str = "v 11.25 11.25 11.25\nv 27.5 11.25 11.25\nv 11.25 27.5 11.25\nv 27.5 27.5 11.25\n\
v 11.25 11.25 27.5\nv 27.5 11.25 27.5\nv 11.25 27.5 27.5\nv 27.5 27.5 27.5\n\
f 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\nf 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n";

#[test]
fn cube_faces_on_the_boundary_reach_their_cells_in_fit_and_box_mode() {
    for (normalisation, arg) in [
        (Normalisation::Fit { margin: 0.0 }, "--margin=0"),
        (
            Normalisation::Box {
                min: [11.25; 3],
                max: [27.5; 3],
            },
            "--box=11.25,11.25,11.25,27.5,27.5,27.5",
        ),
    ] {
        let c = case(CUBE, 3, normalisation, &[arg]);
        // Every vertex lands exactly on the cube's corners; none counts as outside.
        for p in &c.lib.normalised.positions {
            assert!(p.to_array().iter().all(|x| x.abs() == 0.5), "{arg}: {p}");
        }
        assert_eq!(c.lib.normalised.vertices_outside, 0, "{arg}");
        // The cube's shell of cells: 8^3 - 6^3.
        assert_eq!(c.surface_cells, 296, "{arg}");
        let (signed, signs) = assert_rules(&c, 3);
        // The plane i = 7 just inside the +x face: all 49 corners signed, inside.
        let plane: Vec<usize> = (0..c.rows.len()).filter(|&r| c.rows.i[r] == 7).collect();
        assert_eq!(plane.len(), 81);
        let inner = plane
            .iter()
            .filter(|&&r| (1..8).contains(&c.rows.j[r]) && (1..8).contains(&c.rows.k[r]))
            .filter(|&&r| c.rows.label[r] == INSIDE)
            .count();
        assert_eq!(inner, 49, "{arg}");
        assert!(
            signed > 600 && signs == signed,
            "{arg}: {signed} signed, {signs} signs"
        );
        check_passes(&c.out);
    }
}

#[test]
fn coincident_faces_of_opposite_winding_tie_to_the_lower_index() {
    let obj = "v 0.1 0.2 0.3\nv 0.9 0.1 0.35\nv 0.3 0.8 0.7\nf 1 2 3\nf 1 3 2\n";
    let c = case(obj, 4, Normalisation::default(), &[]);
    let (signed, signs) = assert_rules(&c, 4);
    assert_eq!(signed, 428);
    assert_eq!(signs, signed);
    // Every signed corner is decided by face 0's side of the plane.
    let n = c.lib.normals.face[0];
    let a = c.lib.normalised.positions[c.lib.normalised.triangles[0][0] as usize];
    for r in (0..c.rows.len()).filter(|&r| c.rows.label[r] != NULL) {
        let p = gen_dataset::field::octree::lattice_point(
            c.rows.i[r] as u32,
            c.rows.j[r] as u32,
            c.rows.k[r] as u32,
            4,
        );
        let side = n.dot(p - a);
        if side.abs() > 1e-12 {
            assert_eq!(c.rows.label[r] == INSIDE, side < 0.0, "row {r}");
        }
    }
    check_passes(&c.out);
}

#[test]
fn cancelled_edge_and_vertex_normals_take_the_face_normal() {
    let obj = "v 0.75 0.75 0.25\nv -0.5 0.5 -0.5\nv 0.75 -0.75 0.75\nf 2 3 1\nf 3 2 1\n";
    let (min, max) = ([-0.66, -0.79, -0.66], [0.93, 0.8, 0.93]);
    let c = case(
        obj,
        3,
        Normalisation::Box { min, max },
        &["--box=-0.66,-0.79,-0.66,0.93,0.8,0.93"],
    );
    let (signed, signs) = assert_rules(&c, 3);
    assert_eq!(signed, 196);
    assert_eq!(signs, signed);
    check_passes(&c.out);
}

#[test]
fn octree_splits_exactly_where_a_triangle_overlaps_without_widening() {
    // The widening split three octants this triangle misses by 5e-17: 125 rows, not 98.
    let c = case(
        "v -0.5 0.5 -0.75\nv 0.25 -0.75 -0.5\nv 0.5 -0.75 0.0\nf 1 2 3\n",
        2,
        Normalisation::default(),
        &[],
    );
    assert_eq!(c.rows.len(), 98);
    assert_rules(&c, 2);
    // The f64 test marked six finest cells this triangle misses by 1e-17.
    let c = case(
        "v 1.0 -0.75 0.75\nv -1.0 0.25 1.0\nv -0.5 -0.25 -0.75\nf 1 2 3\n",
        5,
        Normalisation::default(),
        &[],
    );
    assert_eq!(c.surface_cells, 643);
    assert_rules(&c, 5);
}

#[test]
fn a_subnormal_distance_is_stored_with_its_sign_and_check_accepts_it() {
    // A box with x in [-0.5, 1e-45]: the corners on x = 0 are 5e-46 inside.
    let mut obj = String::new();
    for i in 0..8 {
        let x = if i & 1 != 0 { "1e-45" } else { "-0.5" };
        let y = if i & 2 != 0 { "0.5" } else { "-0.5" };
        let z = if i & 4 != 0 { "0.5" } else { "-0.5" };
        obj += &format!("v {x} {y} {z}\n");
    }
    for [a, b, c] in gen_dataset::geometry::box_triangles() {
        obj += &format!(
            "f {} {} {}
",
            a + 1,
            b + 1,
            c + 1
        );
    }
    let c = case(
        &obj,
        3,
        Normalisation::Box {
            min: [-1.0; 3],
            max: [1.0; 3],
        },
        &["--box=-1,-1,-1,1,1,1"],
    );
    assert_rules(&c, 3);
    let tiny: Vec<f32> = (0..c.rows.len())
        .filter(|&r| c.rows.label[r] == INSIDE && c.rows.sdf[r].abs() < 1e-40)
        .map(|r| c.rows.sdf[r])
        .collect();
    assert!(!tiny.is_empty(), "the case needs corners 5e-46 inside");
    assert!(tiny.iter().all(|&s| s == -f32::from_bits(1)), "{tiny:?}");
    assert_eq!(shard_files(&c.out, "points").len(), 1);
    check_passes(&c.out);
}
