//! Criterion benches of the samples stage (issue 14): 100,000 near-surface samples (NDF's
//! sigmas 0.08 / 0.02 / 0.003 in shares 1 / 49 / 50) with 3PSDF label, unsigned distance and
//! occupancy, on spot subdivided once (23,424 faces) and twice (93,696 faces) at depth 8,
//! the mesh's BVH and inside test built inside the timing; and the parts alone. The 3,000-
//! point surface cloud is benched next to the depth-8 octree build of the same mesh.
//! The same on spot subdivided twice as a 30 %-flipped soup, whose occupancy is the winding
//! number's (`soup_*`).
//! Run: `cargo bench --bench samples` (numbers go to docs/PERFORMANCE.md).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use gen_dataset::dataset::params::Params;
use gen_dataset::field::inside::InsideTest;
use gen_dataset::field::label::Surface;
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
    winding(&mut g, &base);
    g.finish();
}

/// Spot subdivided twice (93,696 faces) as a polygon soup (every triangle on its own
/// vertices, shrunk by 1e-4, 30 % flipped), oriented as a run orients it: the occupancy is
/// the winding number's. The whole stage, the inside test's build (tree and probes), and
/// 100k winding-number occupancies on one thread.
fn winding(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    base: &gen_dataset::mesh::Mesh,
) {
    let mesh = gen_dataset::mesh::procedural::subdivide(base, 2);
    let mut soup = gen_dataset::mesh::Mesh::default();
    for (i, t) in mesh.triangles.iter().enumerate() {
        let p = t.map(|v| DVec3::from(mesh.positions[v as usize].map(f64::from)));
        let c = (p[0] + p[1] + p[2]) / 3.0;
        let b = soup.positions.len() as u32;
        for q in p {
            let s = c + (q - c) * (1.0 - 1e-4);
            soup.positions.push([s.x as f32, s.y as f32, s.z as f32]);
        }
        let flip = (i as u64).wrapping_mul(0x9E3779B97F4A7C15) % 10 < 3;
        soup.triangles.push(if flip {
            [b, b + 2, b + 1]
        } else {
            [b, b + 1, b + 2]
        });
    }
    let faces = soup.triangles.len();
    let spec: SampleSpec = NDF.parse().unwrap();
    let params = Params {
        depth: 8,
        samples: vec![spec.clone()],
        ..Params::default()
    };
    let l = label_mesh_planes(&soup, &params, "soup").unwrap();
    g.bench_with_input(
        BenchmarkId::new("soup_near_surface_100k", faces),
        &faces,
        |b, _| b.iter(|| shape_tables(&l, &params, "soup", "soup").unwrap()),
    );
    let (pos, tri) = (&l.normalised.positions, &l.normalised.triangles);
    g.bench_with_input(
        BenchmarkId::new("soup_build_inside", faces),
        &faces,
        |b, _| b.iter(|| InsideTest::build(pos, tri).expect("decided")),
    );
    let occ = InsideTest::build(pos, tri).expect("decided");
    assert!(matches!(occ, InsideTest::Winding(_)));
    let (points, _) = samples::positions("soup", &spec, pos, tri);
    let pts: Vec<DVec3> = points
        .iter()
        .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
        .collect();
    g.bench_with_input(
        BenchmarkId::new("soup_winding_1t", faces),
        &faces,
        |b, _| b.iter(|| pts.iter().filter(|&&p| occ.inside(p)).count()),
    );
}

criterion_group!(samples_benches, benches);
criterion_main!(samples_benches);
