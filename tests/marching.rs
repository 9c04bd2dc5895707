//! Labels back to meshes: closed shapes close, open ones keep their boundary, sheets stay apart.

use crate::common;

use common::{identity, label_at, label_with, load_fixture};
use gen_dataset::field::label::NULL;
use gen_dataset::field::lattice::LatticeIndex;
use gen_dataset::field::marching::{Cells, Field, extract};
use gen_dataset::inspect::eval::{self, Surface};
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::procedural;
use gen_dataset::mesh::topology::topology;
use gen_dataset::run::process::Labelled;
use std::collections::HashSet;

fn mesh_of(l: &Labelled, field: Field) -> Mesh {
    extract(&l.labels, l.tree.depth, field, Cells::Column, "test").expect("meshes")
}

fn input_surface(l: &Labelled) -> Surface {
    Surface::new(
        l.normalised.positions.clone(),
        l.normalised.triangles.clone(),
    )
    .expect("input has area")
}

#[test]
fn sphere_at_depth_7_is_closed_manifold_and_accurate() {
    let l = label_at(&procedural::sphere(0.5, 96, 48), 7);
    for field in [Field::Label, Field::Sdf] {
        let m = mesh_of(&l, field);
        assert!(m.positions.iter().flatten().all(|c| c.is_finite()));
        let t = topology(&m);
        assert!(t.is_closed_manifold(), "{field:?}: {t:?}");
        assert_eq!((t.euler, t.components), (2, 1), "{field:?}: {t:?}");
        assert!(m.signed_volume() > 0.0, "faces point outwards");
        let metrics = eval::compare(
            &Surface::from_mesh(&m).unwrap(),
            &input_surface(&l),
            50_000,
            eval::DEFAULT_TAU,
        );
        assert!(metrics.fscore >= 0.999, "{field:?}: {metrics:?}");
        // Vertices lie within a cell of the sphere (radius 0.45 once fitted).
        let h = 1.0 / 128.0;
        for p in &m.positions {
            let r = p.iter().map(|&c| (c as f64).powi(2)).sum::<f64>().sqrt();
            assert!((r - 0.45).abs() < h * 1.8, "vertex at radius {r}");
        }
    }
}

#[test]
fn open_disk_has_one_boundary_loop() {
    let l = label_at(&load_fixture("topology/disk.obj"), 7);
    let t = topology(&mesh_of(&l, Field::Sdf));
    assert_eq!(
        (t.boundary_loops, t.components, t.nonmanifold_edges),
        (1, 1, 0),
        "{t:?}"
    );
    assert_eq!(t.misoriented_edges, 0);
    assert_eq!(t.euler, 1, "a disk: {t:?}");
}

/// Finest cells that are not surface cells but have eight signed corners (what a mesher
/// that looked at signs alone would wrongly mesh).
fn empty_all_signed_cells(l: &Labelled) -> usize {
    let d = l.tree.depth;
    let index = LatticeIndex::new(&l.labels, d).unwrap();
    let surface: HashSet<[u16; 3]> = l.tree.surface.iter().copied().collect();
    let mut count = 0;
    for r in 0..l.labels.len() {
        let (i, j, k) = (l.labels.i[r], l.labels.j[r], l.labels.k[r]);
        if surface.contains(&[i, j, k]) {
            continue;
        }
        if let Ok(rows) = index.cell_corners(i as u32, j as u32, k as u32)
            && rows
                .iter()
                .all(|&q| l.labels.label[q] != NULL && l.labels.level[q] == d)
        {
            count += 1;
        }
    }
    count
}

#[test]
fn two_close_planes_give_two_sheets() {
    // Two squares 2.5 finest cells apart at depth 7 in the identity box: no null layer
    // between them, and empty finest cells with eight signed corners in the gap.
    let h = 1.0 / 128.0;
    let (z0, z1) = (0.3 * h, 2.8 * h);
    let l = label_with(&procedural::parallel_planes(0.6, z0, z1, 8), 7, identity());
    assert!(
        empty_all_signed_cells(&l) > 100,
        "the gap holds empty cells with signed corners"
    );
    let m = mesh_of(&l, Field::Sdf);
    let t = topology(&m);
    assert_eq!(
        (t.components, t.boundary_loops, t.nonmanifold_edges),
        (2, 2, 0),
        "{t:?}"
    );
    // Every vertex lies near one of the two planes, and both planes have vertices.
    let mut near = [0usize; 2];
    for p in &m.positions {
        let z = p[2] as f64;
        let (a, b) = ((z - z0).abs(), (z - z1).abs());
        assert!(a.min(b) < 0.75 * h, "stray vertex at z = {z}");
        near[if a < b { 0 } else { 1 }] += 1;
    }
    assert!(near[0] > 100 && near[1] > 100, "{near:?}");
}

#[test]
fn surface_column_gives_the_octree_surface_cells() {
    let l = label_at(&load_fixture("classic/spot_triangulated.obj"), 6);
    let from_column: Vec<[u16; 3]> = (0..l.labels.len())
        .filter(|&r| l.labels.surface[r] & 1 != 0)
        .map(|r| [l.labels.i[r], l.labels.j[r], l.labels.k[r]])
        .collect();
    let mut tree = l.tree.surface.clone();
    tree.sort_by_key(|c| (c[2], c[1], c[0]));
    assert_eq!(from_column, tree);
    // Null iff no surface bit.
    for r in 0..l.labels.len() {
        assert_eq!(l.labels.label[r] == NULL, l.labels.surface[r] == 0);
    }
    // Meshing from the list (the schema 1.0.0 path) gives the same mesh.
    let a = mesh_of(&l, Field::Label);
    let b = extract(
        &l.labels,
        6,
        Field::Label,
        Cells::List(&l.tree.surface),
        "t",
    )
    .unwrap();
    assert_eq!(topology(&a), topology(&b));
    assert_eq!(a.positions.len(), b.positions.len());
}
