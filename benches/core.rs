//! Criterion benches of the core stages on the shared spot (5,856 faces):
//! octree build, labelling, one whole shape (clean to label, no orientation) at depths 7
//! and 8, and visibility orientation at its default settings.
//! Run: `cargo bench --bench core` (numbers go to docs/PERFORMANCE.md).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use gen_dataset::dataset::params::Params;
use gen_dataset::field::label::{Closest, Surface, label};
use gen_dataset::field::octree;
use gen_dataset::geometry::pseudonormal::PseudoNormals;
use gen_dataset::mesh::clean::clean;
use gen_dataset::mesh::normalise::{Normalisation, normalise};
use gen_dataset::orient::{OrientMode, OrientParams, orient};
use gen_dataset::run::process::label_mesh;
use std::path::Path;

fn spot() -> gen_dataset::mesh::Mesh {
    let p =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/classic/spot_triangulated.obj");
    gen_dataset::mesh::load::load_path(&p).unwrap().mesh
}

fn benches(c: &mut Criterion) {
    let mesh = spot();
    let (cleaned, _) = clean(&mesh).unwrap();
    let norm = normalise(&cleaned, &Normalisation::default()).unwrap();
    let normals = PseudoNormals::compute(&norm.positions, &norm.triangles);
    let mut g = c.benchmark_group("spot");
    g.sample_size(10);
    for depth in [7u8, 8] {
        g.bench_with_input(BenchmarkId::new("octree", depth), &depth, |b, &d| {
            b.iter(|| octree::build(&norm.positions, &norm.triangles, d).unwrap())
        });
        let tree = octree::build(&norm.positions, &norm.triangles, depth).unwrap();
        let surface = Surface {
            positions: &norm.positions,
            triangles: &norm.triangles,
            normals: &normals,
            bvh: None,
            solids: None,
        };
        g.bench_with_input(BenchmarkId::new("label", depth), &depth, |b, _| {
            b.iter(|| label(&tree, &surface, Closest::Local))
        });
        // The core stages only; orientation is benched on its own below.
        let params = Params {
            depth,
            orientation: OrientParams {
                mode: OrientMode::None,
                ..OrientParams::default()
            },
            ..Params::default()
        };
        g.bench_with_input(BenchmarkId::new("shape", depth), &depth, |b, _| {
            b.iter(|| label_mesh(&mesh, &params, "spot").unwrap())
        });
    }
    g.bench_function("orient/default", |b| {
        b.iter(|| orient(&cleaned, &OrientParams::default(), false))
    });
    g.finish();
}

criterion_group!(core, benches);
criterion_main!(core);
