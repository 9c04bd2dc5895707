//! Criterion benches of rendered views (issue 15): 24 views at 224x224 with RGBA and depth
//! (the default maps), and with normals and 2x2 supersampling too, of spot subdivided once
//! (23,424 faces) and twice (93,696 faces) and of a 56,160-face sphere, on the normalised
//! mesh, cameras, texture decoding, rasterising, shading and PNG encoding inside the timing.
//! Run: `cargo bench --bench views` (numbers go to docs/PERFORMANCE.md; the rayon pool has
//! the machine's cores, 2 here).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use gen_dataset::mesh::normalise::{Normalisation, normalise};
use gen_dataset::views::{self, Maps, ViewMesh, ViewParams};
use std::path::Path;

fn spot() -> gen_dataset::mesh::Mesh {
    let p =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/classic/spot_triangulated.obj");
    gen_dataset::mesh::load::load_path(&p).unwrap().mesh
}

fn benches(c: &mut Criterion) {
    let base = spot();
    let meshes = [
        ("spot-1", gen_dataset::mesh::procedural::subdivide(&base, 1)),
        (
            "sphere",
            gen_dataset::mesh::procedural::sphere(0.5, 240, 118),
        ),
        ("spot-2", gen_dataset::mesh::procedural::subdivide(&base, 2)),
    ];
    let mut g = c.benchmark_group("views");
    g.sample_size(10);
    for (name, mesh) in &meshes {
        let n = normalise(mesh, &Normalisation::default()).unwrap();
        let faces = n.triangles.len();
        let m = ViewMesh {
            positions: &n.positions,
            triangles: &n.triangles,
            faces: &mesh.faces,
        };
        let default = ViewParams::default();
        let all = ViewParams {
            maps: Maps {
                rgb: true,
                depth: true,
                normal: true,
            },
            supersample: true,
            ..ViewParams::default()
        };
        for (what, p) in [
            ("24x224 rgb+depth", &default),
            ("24x224 all maps, 2x2", &all),
        ] {
            g.bench_with_input(
                BenchmarkId::new(what, format!("{name} {faces} faces")),
                p,
                |b, p| b.iter(|| views::render("bench", &m, false, p).unwrap()),
            );
        }
    }
    g.finish();
}

criterion_group!(views_benches, benches);
criterion_main!(views_benches);
