//! Criterion benches of the samples stage (issue 14): 100,000 near-surface samples (NDF's
//! sigmas 0.08 / 0.02 / 0.003 in shares 1 / 49 / 50) with 3PSDF label, unsigned distance and
//! occupancy, on spot subdivided once (23,424 faces) and twice (93,696 faces) at depth 8,
//! the mesh's BVH and inside test built inside the timing; and the parts alone. The 3,000-
//! point surface cloud is benched next to the depth-8 octree build of the same mesh.
//! Run: `cargo bench --bench samples` (numbers go to docs/PERFORMANCE.md).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use gen_dataset::dataset::params::Params;
use gen_dataset::field::label::Surface;
use gen_dataset::field::inside::InsideTest;
use gen_dataset::field::query::{QueryField, Scratch};
use gen_dataset::field::samples::{self, Measure, SampleSpec};
use gen_dataset::geometry::bvh::ClosestBvh;
use gen_dataset::orient::{OrientMode, OrientParams};
use gen_dataset::run::process::{label_mesh_planes, shape_tables};
use glam::DVec3;
use std::path::Path;

fn spot() -> gen_dataset::mesh::Mesh {
    let p =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/classic/spot_triangulated.obj");
    gen_dataset::mesh::load::load_path(&p).unwrap().mesh
}

const NDF: &str = "near-surface:100000:0.08/0.02/0.003:1/49/50";

fn benches(c: &mut Criterion) {
    let base = spot();
    let mut g = c.benchmark_group("samples");
    g.sample_size(10);
    for levels in [1u32, 2] {
        let mesh = gen_dataset::mesh::procedural::subdivide(&base, levels);
        let faces = mesh.triangles.len();
        let spec: SampleSpec = NDF.parse().unwrap();
        let params = Params {
            depth: 8,
            orientation: OrientParams {
                mode: OrientMode::None,
                ..OrientParams::default()
            },
            samples: vec![spec.clone()],
            ..Params::default()
        };
        let l = label_mesh_planes(&mesh, &params, "spot").unwrap();
        // The whole stage as a run does it: BVH, inside test, points, every value, rows.
        g.bench_with_input(
            BenchmarkId::new("near_surface_100k", faces),
            &faces,
            |b, _| b.iter(|| shape_tables(&l, &params, "spot", "spot").unwrap()),
        );
        let (pos, tri) = (&l.normalised.positions, &l.normalised.triangles);
        let bvh = ClosestBvh::build(pos, tri);
        let occ = InsideTest::build(pos, tri).expect("spot is closed");
        let surface = Surface {
            positions: pos,
            triangles: tri,
            normals: &l.normals,
            bvh: Some(&bvh),
            solids: Some(&l.solids),
        };
        let field = QueryField::new(&l.tree, &surface, params.closest);
        let m = Measure {
            positions: pos,
            triangles: tri,
            field: &field,
            bvh: &bvh,
            occupancy: Some(&occ),
        };
        let (points, _) = samples::positions("spot", &spec, pos, tri);
        let pts: Vec<DVec3> = points
            .iter()
            .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
            .collect();
        g.bench_with_input(
            BenchmarkId::new("build_bvh_and_inside", faces),
            &faces,
            |b, _| b.iter(|| (ClosestBvh::build(pos, tri), InsideTest::build(pos, tri))),
        );
        g.bench_with_input(BenchmarkId::new("measure_100k", faces), &faces, |b, _| {
            b.iter(|| samples::measure_set(&spec, points.clone(), None, &m))
        });
        g.bench_with_input(BenchmarkId::new("positions", faces), &faces, |b, _| {
            b.iter(|| samples::positions("spot", &spec, pos, tri))
        });
        g.bench_with_input(BenchmarkId::new("label_1t", faces), &faces, |b, _| {
            b.iter(|| {
                let mut s = Scratch::default();
                pts.iter()
                    .map(|&p| field.label(p, &mut s).0 as u64)
                    .sum::<u64>()
            })
        });
        g.bench_with_input(BenchmarkId::new("udf_1t", faces), &faces, |b, _| {
            b.iter(|| {
                pts.iter()
                    .map(|&p| bvh.closest(p, pos, tri).unwrap().2)
                    .sum::<f64>()
            })
        });
        g.bench_with_input(BenchmarkId::new("occupancy_1t", faces), &faces, |b, _| {
            b.iter(|| pts.iter().filter(|&&p| occ.inside(p)).count())
        });
        g.bench_with_input(BenchmarkId::new("octree_d8", faces), &faces, |b, _| {
            b.iter(|| gen_dataset::field::octree::build(pos, tri, 8).unwrap())
        });
        g.bench_with_input(BenchmarkId::new("surface_3000", faces), &faces, |b, _| {
            b.iter(|| samples::surface_set("spot", 3000, pos, tri, &l.normals.face))
        });
    }
    g.finish();
}

criterion_group!(samples_benches, benches);
criterion_main!(samples_benches);
