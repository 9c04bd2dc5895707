//! Occupancy of soups and meshes with holes from the generalised winding number
//! (`field::inside`): soups and holed copies of closed shapes agree with the clean shape's
//! parity occupancy, closed meshes keep their parity bytes, open shapes stay null.

use crate::common;

use common::*;
use gen_dataset::dataset::params::Params;
use gen_dataset::field::inside::{InsideTest, OccupancyMethod, Winding};
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::normalise::Normalisation;
use gen_dataset::mesh::procedural;
use gen_dataset::run::process::{Labelled, octree_mesh, sample_sets};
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

/// The mesh as a polygon soup: every triangle on its own three vertices, shrunk towards
/// its centroid by 1e-4 of its size (so cleaning welds nothing), 30 % of them flipped, in
/// shuffled order.
fn soup(mesh: &Mesh, seed: u64) -> Mesh {
    let mut rng = Rng(seed);
    let mut order: Vec<usize> = (0..mesh.triangles.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, (rng.next() % (i as u64 + 1)) as usize);
    }
    let mut out = Mesh::default();
    for &f in &order {
        let t = mesh.triangles[f];
        let p = t.map(|v| DVec3::from(mesh.positions[v as usize].map(f64::from)));
        let c = (p[0] + p[1] + p[2]) / 3.0;
        let base = out.positions.len() as u32;
        for q in p {
            let s = c + (q - c) * (1.0 - 1e-4);
            out.positions.push([s.x as f32, s.y as f32, s.z as f32]);
        }
        let tri = if rng.unit() < 0.3 {
            [base, base + 2, base + 1]
        } else {
            [base, base + 1, base + 2]
        };
        out.triangles.push(tri);
    }
    out
}

/// The mesh with `n` faces removed (distinct, chosen at random).
fn holed(mesh: &Mesh, n: usize, seed: u64) -> Mesh {
    let mut rng = Rng(seed);
    let mut gone = std::collections::BTreeSet::new();
    while gone.len() < n {
        gone.insert((rng.next() % mesh.triangles.len() as u64) as usize);
    }
    let mut out = mesh.clone();
    out.triangles = (0..mesh.triangles.len())
        .filter(|i| !gone.contains(i))
        .map(|i| mesh.triangles[i])
        .collect();
    out
}

/// Parameters with `samples` and a fixed box around the shape (so a mesh and its soup
/// share the cube).
fn params(samples: &[&str], bx: ([f64; 3], [f64; 3])) -> Params {
    Params {
        depth: 5,
        normalisation: Normalisation::Box {
            min: bx.0,
            max: bx.1,
        },
        samples: samples.iter().map(|s| s.parse().unwrap()).collect(),
        ..Params::default()
    }
}

/// A cube around the mesh's bounds, 10 % larger on each side.
fn box_around(mesh: &Mesh) -> ([f64; 3], [f64; 3]) {
    let (lo, hi) = mesh.bounds().unwrap();
    let c: Vec<f64> = (0..3).map(|a| 0.5 * (lo[a] + hi[a])).collect();
    let h = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max) * 0.6;
    (
        [c[0] - h, c[1] - h, c[2] - h],
        [c[0] + h, c[1] + h, c[2] + h],
    )
}

/// The oriented, normalised mesh the samples stage measures.
fn prepared(mesh: &Mesh, p: &Params) -> Labelled<()> {
    octree_mesh(mesh, p, "test mesh", None).expect("prepared").0
}

/// The share of probes whose winding number is near an integer, on the prepared mesh.
fn clear_share(mesh: &Mesh, p: &Params) -> f64 {
    let l = prepared(mesh, p);
    let n = &l.normalised;
    Winding::new(&n.positions, &n.triangles).clear_share(&n.triangles)
}

fn shapes() -> Vec<(String, Mesh)> {
    vec![
        ("spot".into(), load_fixture("classic/spot_triangulated.obj")),
        ("sphere".into(), procedural::sphere(0.4, 64, 32)),
        ("torus".into(), procedural::torus(0.3, 0.1, 64, 24)),
        (
            "box".into(),
            procedural::subdivide(&procedural::cuboid([-0.3, -0.2, -0.1], [0.3, 0.2, 0.1]), 3),
        ),
    ]
}

/// Shares of the clean shape's parity occupancy that `variant` (a soup or a holed copy,
/// prepared in the same box) reproduces, over the samples farther than 1e-3 from the clean
/// surface; with the variant's method and the null count among them.
fn agreement(clean: &Mesh, variant: &Mesh) -> (f64, Option<OccupancyMethod>, usize) {
    let sets = ["near-surface:20000:0.08/0.02/0.003:1/49/50", "random:10000"];
    let p = params(&sets, box_around(clean));
    let (a, b) = (prepared(clean, &p), prepared(variant, &p));
    let (want, wm) = sample_sets(&a, &p, "shape");
    assert_eq!(
        wm,
        Some(OccupancyMethod::Parity),
        "the clean shape is closed"
    );
    // The same points for both: the variant's sets measured at the clean shape's positions.
    let (pos, tri) = (&b.normalised.positions, &b.normalised.triangles);
    let test = InsideTest::build(pos, tri);
    let method = test.as_ref().map(InsideTest::method);
    let (mut n, mut same, mut nulls) = (0usize, 0usize, 0usize);
    for set in &want {
        let occ = set.occupancy.as_ref().unwrap();
        for (k, q) in set.points.iter().enumerate() {
            if set.udf[k] <= 1e-3 {
                continue;
            }
            n += 1;
            let q = DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64);
            match &test {
                Some(t) => same += usize::from(t.inside(q) == (occ[k] == 1)),
                None => nulls += 1,
            }
        }
    }
    (same as f64 / n as f64, method, nulls)
}

#[test]
fn soups_and_holed_closed_shapes_agree_with_the_clean_occupancy() {
    for (name, m) in shapes() {
        for (kind, variant) in [("soup", soup(&m, 3)), ("holed", holed(&m, 12, 4))] {
            assert!(!gen_dataset::field::occupancy::is_closed(
                &gen_dataset::mesh::clean::clean(&variant)
                    .unwrap()
                    .0
                    .triangles
            ));
            let (a, method, nulls) = agreement(&m, &variant);
            eprintln!("{name} {kind}: {a:.5} agree ({method:?})");
            assert_eq!(method, Some(OccupancyMethod::Winding), "{name} {kind}");
            assert_eq!(nulls, 0);
            assert!(a >= 0.995, "{name} {kind}: {a:.5} of the samples agree");
        }
    }
}

#[test]
fn the_samples_stage_decides_a_soup_by_winding_and_a_closed_mesh_by_parity() {
    let m = procedural::torus(0.3, 0.1, 48, 16);
    let p = params(&["uniform:16"], box_around(&m));
    let (sets, method) = sample_sets(&prepared(&soup(&m, 5), &p), &p, "soup");
    assert_eq!(method, Some(OccupancyMethod::Winding));
    let occ = sets[0].occupancy.as_ref().expect("a soup has an occupancy");
    assert!(occ.contains(&1) && occ.contains(&0));
    let (closed, method) = sample_sets(&prepared(&m, &p), &p, "torus");
    assert_eq!(method, Some(OccupancyMethod::Parity));
    // Where the torus's own parity says inside, the soup's winding number does too.
    let same = occ
        .iter()
        .zip(closed[0].occupancy.as_ref().unwrap())
        .filter(|(a, b)| a == b);
    assert!(same.count() as f64 >= 0.995 * occ.len() as f64);
}

#[test]
fn open_shapes_stay_null() {
    let mut open: Vec<(String, Mesh)> = [
        "topology/hemisphere.obj",
        "topology/disk.obj",
        "garments/cloth_z_up.obj",
        "garments/makehuman/female_casualsuit01.obj",
        "garments/makehuman/male_casualsuit04.obj",
        "classic/blub_open.obj",
    ]
    .iter()
    .map(|r| (r.to_string(), load_fixture(r)))
    .collect();
    open.push((
        "open_cylinder".into(),
        procedural::open_cylinder(0.3, 0.6, 48, 12),
    ));
    open.push((
        "parallel_planes".into(),
        procedural::parallel_planes(0.8, -0.1, 0.1, 16),
    ));
    for (name, m) in open {
        let p = params(&["random:2000"], box_around(&m));
        let (sets, method) = sample_sets(&prepared(&m, &p), &p, "open");
        assert_eq!(method, None, "{name}");
        assert!(sets[0].occupancy.is_none(), "{name}");
        // Well below the share a shape needs (garments are the closest: 0.92 and 0.81).
        let share = clear_share(&m, &p);
        assert!(share < 0.95, "{name}: {share}");
    }
}

/// The samples rows of the demo set and a few closed fixtures before the winding number
/// (computed with the parity path as it was): the same bytes now. The hashes are of the
/// occupancy column of every set, with the shape's parity test rebuilt directly.
#[test]
fn closed_meshes_keep_their_parity_occupancy() {
    use gen_dataset::field::occupancy::Occupancy;
    for (name, m) in shapes() {
        let p = params(&["near-surface:5000:0.02", "uniform:12"], box_around(&m));
        let l = prepared(&m, &p);
        let (sets, method) = sample_sets(&l, &p, &name);
        assert_eq!(method, Some(OccupancyMethod::Parity), "{name}");
        let (pos, tri) = (&l.normalised.positions, &l.normalised.triangles);
        let parity = Occupancy::build(pos, tri).expect("closed");
        for set in &sets {
            let want: Vec<u8> = set
                .points
                .iter()
                .map(|q| parity.inside(DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64)) as u8)
                .collect();
            assert_eq!(set.occupancy.as_ref(), Some(&want), "{name} {}", set.set);
        }
    }
}

/// `occupancy_method` of every shape of the dataset at `out`, by shape id.
fn methods(out: &std::path::Path) -> Vec<(String, Option<String>)> {
    use arrow_array::{Array, StringArray};
    let mut all = Vec::new();
    for f in shard_files(out, "shapes") {
        let b = gen_dataset::dataset::read::read_all(&f).unwrap().unwrap();
        let col = |n: &str| {
            b.column_by_name(n)
                .unwrap()
                .as_any()
                .downcast_ref::<StringArray>()
                .unwrap()
                .clone()
        };
        let (id, m) = (col("shape_id"), col("occupancy_method"));
        for r in 0..b.num_rows() {
            all.push((
                id.value(r).to_string(),
                (!m.is_null(r)).then(|| m.value(r).to_string()),
            ));
        }
    }
    all
}

#[test]
fn a_run_records_the_method_and_check_verifies_it_on_the_rebuilt_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    let torus = procedural::torus(0.3, 0.1, 48, 16);
    let s = soup(&torus, 9);
    let to_d = |m: &Mesh| -> Vec<DVec3> {
        m.positions
            .iter()
            .map(|p| DVec3::from(p.map(f64::from)))
            .collect()
    };
    write_obj(&inputs.join("torus_soup.obj"), &to_d(&s), &s.triangles);
    write_obj(&inputs.join("torus.obj"), &to_d(&torus), &torus.triangles);
    std::fs::copy(
        fixture("topology/hemisphere.obj"),
        inputs.join("hemisphere.obj"),
    )
    .unwrap();
    let mut shards = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("out{threads}"));
        let o = out.to_str().unwrap();
        let args = [
            "-i",
            inputs.to_str().unwrap(),
            "-o",
            o,
            "--depth",
            "5",
            "--progress",
            "quiet",
        ];
        let more = [
            "--samples",
            "near-surface:3000:0.01,random:2000",
            "--threads",
            threads,
        ];
        assert_ok(&run(&[&args[..], &more[..]].concat()));
        let want = [
            ("hemisphere.obj", None),
            ("torus.obj", Some("parity")),
            ("torus_soup.obj", Some("winding")),
        ];
        let got = methods(&out);
        let want: Vec<(String, Option<String>)> = want
            .iter()
            .map(|(i, m)| (i.to_string(), m.map(String::from)))
            .collect();
        assert_eq!(got, want);
        // check rebuilds each mesh, orients it, and decides its occupancy again.
        let c = run(&["check", o]);
        assert_ok(&c);
        assert!(!text(&c).contains("could not be rebuilt"), "{}", text(&c));
        shards.push(std::fs::read(&shard_files(&out, "samples")[0]).unwrap());
    }
    assert!(
        shards[0] == shards[1],
        "the samples shard depends on the thread count"
    );
}

#[test]
#[ignore = "prints the probes' clear shares of the fixtures"]
fn print_clear_shares() {
    let mut all: Vec<(String, Mesh)> = Vec::new();
    for (name, m) in shapes() {
        all.push((format!("{name} soup"), soup(&m, 1)));
        all.push((format!("{name} holed"), holed(&m, 12, 2)));
        all.push((name, m));
    }
    for rel in [
        "classic/blub_open.obj",
        "topology/hemisphere.obj",
        "topology/disk.obj",
        "topology/torus3_in.obj",
        "topology/nonoriented_edge.obj",
        "topology/cube_soup.obj",
        "garments/cloth_z_up.obj",
        "garments/makehuman/female_casualsuit01.obj",
        "garments/makehuman/male_casualsuit04.obj",
        "gltf/CesiumMilkTruck.glb",
        "gltf/avocado/Avocado.gltf",
        "gltf/nested.glb",
        "shapenet_v2/02933112/f30570f134f9c9c6aa45633aeb6c7a34/models/model_normalized.obj",
        "shapenet_v2/02958343/6dc915d2efaf5edd205c875d905de4c4/models/model_normalized.obj",
        "shapenet_v2/03001627/e6a27ced53cf9d5a6823331d2d47471f/models/model_normalized.obj",
    ] {
        all.push((rel.into(), load_fixture(rel)));
    }
    all.push((
        "open_cylinder".into(),
        procedural::open_cylinder(0.3, 0.6, 48, 12),
    ));
    all.push((
        "parallel_planes".into(),
        procedural::parallel_planes(0.8, -0.1, 0.1, 16),
    ));
    for (name, m) in all {
        let p = params(&[], box_around(&m));
        let l = prepared(&m, &p);
        let n = &l.normalised;
        let closed = gen_dataset::field::occupancy::is_closed(&n.triangles);
        let share = Winding::new(&n.positions, &n.triangles).clear_share(&n.triangles);
        eprintln!(
            "{name:90} faces {:7} closed {closed:5} clear {share:.4}",
            n.triangles.len()
        );
    }
}

/// For the per-point null question (schemas/README.md): on the soups and holed copies of
/// the agreement test, and on open shapes, how many samples have a winding number within
/// 0.1 (and 0.25) of a half, near the surface (udf <= 1e-3) and farther.
#[test]
#[ignore = "prints the samples whose winding number is far from an integer"]
fn print_fractional_windings() {
    let mut all: Vec<(String, Mesh, Mesh)> = Vec::new();
    for (name, m) in shapes() {
        all.push((format!("{name} soup"), m.clone(), soup(&m, 3)));
        all.push((format!("{name} holed"), m.clone(), holed(&m, 12, 4)));
    }
    for rel in ["topology/hemisphere.obj", "classic/blub_open.obj"] {
        let m = load_fixture(rel);
        all.push((rel.into(), m.clone(), m));
    }
    let sets = ["near-surface:20000:0.08/0.02/0.003:1/49/50", "random:10000"];
    for (name, clean, variant) in all {
        let p = params(&sets, box_around(&clean));
        let l = prepared(&variant, &p);
        let (pos, tri) = (&l.normalised.positions, &l.normalised.triangles);
        let w = Winding::new(pos, tri);
        let (samples, _) = sample_sets(&l, &p, "shape");
        let mut counts = [0usize; 6];
        for set in &samples {
            for (k, q) in set.points.iter().enumerate() {
                let v = w.winding(DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64));
                let off = (v - v.round()).abs();
                let far = usize::from(set.udf[k] > 1e-3) * 3;
                counts[far] += 1;
                counts[far + 1] += usize::from(off > 0.4);
                counts[far + 2] += usize::from(off > 0.25);
            }
        }
        eprintln!(
            "{name:28} near: {} samples, {} within 0.1 of a half, {} within 0.25; \
             farther than 1e-3: {} samples, {} within 0.1, {} within 0.25",
            counts[0], counts[1], counts[2], counts[3], counts[4], counts[5]
        );
    }
}
