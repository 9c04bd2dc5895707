//! Property tests (proptest) and bounded fuzzing: random triangle soups through the whole
//! labelling, the triangle–box test against an independent clipping reference, and the
//! loaders on arbitrary and mutated bytes.

use crate::common;

use common::{corner, exact, fixture, mesh_distance};
use gen_dataset::dataset::params::Params;
use gen_dataset::field::label::NULL;
use gen_dataset::field::octree::lattice_point;
use gen_dataset::geometry::{Aabb3, triangle_overlaps_box};
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::load::{Format, load_bytes};
use gen_dataset::mesh::normalise::Normalisation;
use gen_dataset::run::process::label_mesh;
use glam::DVec3;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use std::collections::HashSet;
use std::path::Path;

// ---------------------------------------------------------------------------------------
// Random soups through clean, orient, normalise, octree and label.

fn soup() -> impl Strategy<Value = Mesh> {
    (1usize..10).prop_flat_map(|n| {
        (
            prop::collection::vec(prop::array::uniform3(-1.0f32..1.0), 3 * n),
            // A random similarity: scale over 12 orders of magnitude, an offset, a rotation.
            -6i32..6,
            prop::array::uniform3(-100.0f32..100.0),
            prop::array::uniform4(-1.0f64..1.0),
        )
            .prop_map(|(pts, exp, off, q)| {
                let q = glam::DQuat::from_xyzw(q[0], q[1], q[2], q[3] + 1.5).normalize();
                let s = 10f64.powi(exp);
                let positions = pts
                    .iter()
                    .map(|p| {
                        let v = q * DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * s
                            + DVec3::new(off[0] as f64, off[1] as f64, off[2] as f64) * s;
                        [v.x as f32, v.y as f32, v.z as f32]
                    })
                    .collect::<Vec<_>>();
                let triangles = (0..pts.len() as u32 / 3)
                    .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
                    .collect();
                Mesh {
                    positions,
                    triangles,
                    ..Default::default()
                }
            })
    })
}

/// Lattice-aligned soups with the identity box: the octree's surface cells and their
/// triangle lists, the rows, the null set, every distance and every decidable sign equal the
/// exact rational reference of rules v1 (issue 21). The soup is drawn from `seed`.
fn lattice_soup_follows_the_exact_rules(depth: u8, seed: u64) -> Result<(), TestCaseError> {
    let mut runner = proptest::test_runner::TestRunner::new_with_rng(
        ProptestConfig::default(),
        proptest::test_runner::TestRng::from_seed(proptest::test_runner::RngAlgorithm::ChaCha, &{
            let mut s = [0u8; 32];
            s[..8].copy_from_slice(&seed.to_le_bytes());
            s
        }),
    );
    let verts = lattice_soup(depth).new_tree(&mut runner).unwrap().current();
    let mesh = Mesh {
        positions: verts.iter().map(|p| p.map(|x| x as f32)).collect(),
        triangles: (0..verts.len() as u32 / 3)
            .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
            .collect(),
        ..Default::default()
    };
    let params = Params {
        depth,
        normalisation: common::identity(),
        orientation: gen_dataset::orient::OrientParams {
            mode: gen_dataset::orient::OrientMode::None,
            ..Default::default()
        },
        ..Params::default()
    };
    let Ok(l) = label_mesh(&mesh, &params, "lattice soup") else {
        return Ok(()); // every face degenerate
    };
    // The identity box keeps lattice coordinates exact.
    for p in &l.normalised.positions {
        prop_assert!(
            verts.iter().any(|v| DVec3::from_array(*v) == *p),
            "{} moved",
            p
        );
    }
    let pos: Vec<exact::V> = l
        .normalised
        .positions
        .iter()
        .map(|&p| exact::v(p))
        .collect();
    let tris = &l.normalised.triangles;
    let surface = exact::surface_cells(&pos, tris, depth);
    let got: std::collections::BTreeMap<[u32; 3], Vec<u32>> = (0..l.tree.surface.len())
        .map(|c| {
            (
                l.tree.surface[c].map(u32::from),
                l.tree.cell_triangles(c).to_vec(),
            )
        })
        .collect();
    prop_assert_eq!(&got, &surface, "surface cells and their triangles");
    let rows = exact::leaf_corners(&surface, depth);
    prop_assert_eq!(rows.len(), l.labels.len());
    let topo = exact::Topology::new(tris);
    for (r, (c, level)) in rows.iter().enumerate() {
        prop_assert_eq!(corner(&l.labels, r), *c);
        prop_assert_eq!(l.labels.level[r], *level);
        let sdf = l.labels.sdf[r];
        match exact::signed_corner(*c, depth, &surface, &pos, tris, &topo) {
            None => prop_assert_eq!(l.labels.label[r], NULL),
            Some(want) => {
                let d = exact::sdf(&want);
                prop_assert!(
                    (sdf.abs() as f64 - d.abs()).abs() <= 1e-7 * (1.0 + d.abs()),
                    "{:?}: |sdf| {} vs exact {}",
                    c,
                    sdf,
                    d
                );
                prop_assert!(!(sdf == 0.0 && sdf.is_sign_negative()));
                if want.sign != 0 {
                    prop_assert_eq!(
                        l.labels.label[r] == 0,
                        want.sign < 0,
                        "{:?}: label {} vs exact sign {} ({:?} of {})",
                        c,
                        l.labels.label[r],
                        want.sign,
                        want.feature,
                        want.triangle
                    );
                }
            }
        }
    }
    Ok(())
}

/// A needle (three nearly collinear vertices, a hair's width across) whose face-region
/// weights came out of cancellation: its closest point was 0.035 off the true one, and the
/// corner's |sdf| 0.1803 instead of 0.1768.
#[test]
fn lattice_soup_depth_2_seed_11048389550080850275() {
    lattice_soup_follows_the_exact_rules(2, 11048389550080850275).unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// Never a panic; when labelling succeeds: lattice points unique, NaN exactly on nulls,
    /// nulls more than a cell from the surface, |sdf| at most sqrt(3) cells.
    #[test]
    fn random_soups_label_by_the_rules(mesh in soup(), depth in 2u8..7, fit in any::<bool>()) {
        let normalisation = if fit {
            Normalisation::default()
        } else {
            // A fixed box that cuts part of the soup off.
            let (lo, hi) = mesh.bounds().unwrap();
            let c = [0, 1, 2].map(|a| (lo[a] + hi[a]) / 2.0);
            let r = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max) * 0.4 + 1e-30;
            Normalisation::Box { min: c.map(|x| x - r), max: c.map(|x| x + r) }
        };
        let params = Params { depth, normalisation, ..Params::default() };
        let Ok(l) = label_mesh(&mesh, &params, "soup") else {
            return Ok(()); // a clean error (e.g. every face degenerate) is allowed
        };
        let h = 1.0 / (1u64 << depth) as f64;
        // The surface inside the cube (a fixed box cuts the rest off): each triangle clipped
        // to the cube, fan-triangulated.
        let cube = Aabb3::new(DVec3::splat(-0.5), DVec3::splat(0.5));
        let mut pos = Vec::new();
        let mut tris = Vec::new();
        for t in &l.normalised.triangles {
            let poly = clip(t.map(|v| l.normalised.positions[v as usize]), &cube);
            let base = pos.len() as u32;
            for k in 1..poly.len().saturating_sub(1) as u32 {
                tris.push([base, base + k, base + k + 1]);
            }
            pos.extend(poly);
        }
        let (pos, tris) = (&pos, &tris);
        let mut seen = HashSet::new();
        for r in 0..l.labels.len() {
            let c = corner(&l.labels, r);
            prop_assert!(seen.insert(c), "corner {:?} twice", c);
            let sdf = l.labels.sdf[r];
            let p = lattice_point(c[0], c[1], c[2], depth);
            if l.labels.label[r] == NULL {
                prop_assert!(sdf.is_nan());
                let d = mesh_distance(p, pos, tris);
                prop_assert!(d >= h * (1.0 - 1e-9), "null corner {:?} at {} (cell {})", c, d, h);
            } else {
                prop_assert!(!sdf.is_nan());
                prop_assert!((sdf.abs() as f64) <= 3f64.sqrt() * h * (1.0 + 1e-6),
                    "corner {:?}: |sdf| {} > sqrt(3) cells ({})", c, sdf, h);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Triangle–box overlap against polygon clipping.

/// Reference: clips the triangle against the six closed half-spaces of the box
/// (Sutherland–Hodgman) and reports whether anything is left.
fn clip_nonempty(tri: [DVec3; 3], bx: &Aabb3) -> bool {
    !clip(tri, bx).is_empty()
}

/// The polygon left of the triangle after clipping to the closed box (empty if none).
fn clip(tri: [DVec3; 3], bx: &Aabb3) -> Vec<DVec3> {
    let mut poly: Vec<DVec3> = tri.to_vec();
    for axis in 0..3 {
        for (sign, bound) in [(1.0, bx.min[axis]), (-1.0, bx.max[axis])] {
            // Keep sign * (p[axis] - bound) >= 0.
            let inside = |p: &DVec3| sign * (p[axis] - bound) >= 0.0;
            let mut next = Vec::with_capacity(poly.len() + 1);
            for i in 0..poly.len() {
                let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                let (ia, ib) = (inside(&a), inside(&b));
                if ia {
                    next.push(a);
                }
                if ia != ib {
                    let t = (bound - a[axis]) / (b[axis] - a[axis]);
                    let mut q = a + (b - a) * t;
                    q[axis] = bound;
                    next.push(q);
                }
            }
            poly = next;
            if poly.is_empty() {
                return poly;
            }
        }
    }
    poly
}

fn grown(bx: &Aabb3, e: f64) -> Aabb3 {
    Aabb3::new(bx.min - DVec3::splat(e), bx.max + DVec3::splat(e))
}

fn v3() -> impl Strategy<Value = DVec3> {
    prop::array::uniform3(-2.0f64..3.0).prop_map(DVec3::from_array)
}

/// A dyadic coordinate k/8 in [-1, 2]: exact in f64, so touching is exact.
fn dyadic() -> impl Strategy<Value = f64> {
    (-8i32..=16).prop_map(|k| k as f64 / 8.0)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, ..ProptestConfig::default() })]

    /// Random triangles and boxes: where the answer is robust (the same for the box shrunk
    /// and grown by 1e-9), the test agrees with clipping.
    #[test]
    fn tri_box_agrees_with_clipping(a in v3(), b in v3(), c in v3(),
                                    lo in v3(), size in prop::array::uniform3(0.01f64..2.0)) {
        let bx = Aabb3::new(lo, lo + DVec3::from_array(size));
        let inner = clip_nonempty([a, b, c], &grown(&bx, -1e-9));
        let outer = clip_nonempty([a, b, c], &grown(&bx, 1e-9));
        let got = triangle_overlaps_box(a, b, c, &bx);
        if inner {
            prop_assert!(got, "clipping finds an overlap deep inside, the test says none");
        }
        if !outer {
            prop_assert!(!got, "clipping finds no overlap even 1e-9 out, the test says overlap");
        }
    }

    /// Touching cases built exactly on the unit box: a triangle with a vertex, an edge or
    /// its whole face on the box surface and the rest outside overlaps (touching counts);
    /// pushed out by 2^-20 it does not.
    #[test]
    fn tri_box_touching_counts(axis in 0usize..3, upper in any::<bool>(),
                               u in prop::array::uniform3(dyadic()),
                               v in prop::array::uniform3(dyadic()),
                               w in prop::array::uniform3(dyadic()),
                               kind in 0usize..3, out in prop::array::uniform3(1i32..8)) {
        let bx = Aabb3::new(DVec3::ZERO, DVec3::ONE);
        let plane = if upper { 1.0 } else { 0.0 };
        let dir = if upper { 1.0 } else { -1.0 };
        // Points on the face (in-plane coordinates clamped to [0, 1]) or beyond the plane.
        let on_face = |p: [f64; 3]| {
            let mut q = DVec3::from_array(p.map(|x| x.clamp(0.0, 1.0)));
            q[axis] = plane;
            q
        };
        let beyond = |p: [f64; 3], k: i32| {
            let mut q = DVec3::from_array(p);
            q[axis] = plane + dir * k as f64 / 8.0;
            q
        };
        let (a, b, c) = match kind {
            0 => (on_face(u), beyond(v, out[1]), beyond(w, out[2])),
            1 => (on_face(u), on_face(v), beyond(w, out[2])),
            _ => (on_face(u), on_face(v), on_face(w)),
        };
        prop_assert!(triangle_overlaps_box(a, b, c, &bx), "{:?} {:?} {:?} touches", a, b, c);
        let mut push = DVec3::ZERO;
        push[axis] = dir * (2f64).powi(-20);
        prop_assert!(!triangle_overlaps_box(a + push, b + push, c + push, &bx),
            "{:?} {:?} {:?} pushed out still overlaps", a + push, b + push, c + push);
        // The reference agrees on both.
        prop_assert!(clip_nonempty([a, b, c], &bx));
        prop_assert!(!clip_nonempty([a + push, b + push, c + push], &bx));
    }
}

// ---------------------------------------------------------------------------------------
// Meshes on the lattice and on the cube's boundary, against the exact rational reference.

/// A coordinate on a lattice plane of the finest level `d` or of a coarser one, the cube's
/// boundary (+-0.5) included, sometimes just off it by one `f32` unit in the last place.
fn lattice_coord(d: u8) -> impl Strategy<Value = f64> {
    let n = 1i64 << d;
    (0..=n, 0u8..4, -1i8..=1).prop_map(move |(k, coarse, nudge)| {
        let step = 1i64 << coarse.min(d);
        let k = (k / step) * step;
        // Exact in f32 (the mesh's type); nudged by one f32 unit in the last place.
        let x = (-0.5 + k as f64 / n as f64) as f32;
        let x = if nudge == 0 || coarse != 0 {
            x
        } else if nudge > 0 {
            x.next_up().min(0.5)
        } else {
            x.next_down().max(-0.5)
        };
        x as f64
    })
}

/// A few triangles with lattice vertices (faces on lattice planes and on the boundary
/// are common), in the cube's own coordinates.
fn lattice_soup(d: u8) -> impl Strategy<Value = Vec<[f64; 3]>> {
    (1usize..5).prop_flat_map(move |n| {
        prop::collection::vec(prop::array::uniform3(lattice_coord(d)), 3 * n).prop_map(
            move |mut v| {
                // Make every other triangle axis-aligned: its third vertex shares a coordinate.
                for t in (0..v.len() / 3).step_by(2) {
                    let a = t % 3;
                    let x = v[3 * t][a];
                    v[3 * t + 1][a] = x;
                    v[3 * t + 2][a] = x;
                }
                v
            },
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// [`lattice_soup_follows_the_exact_rules`] on random soups.
    #[test]
    fn lattice_soups_follow_the_exact_rules(depth in 2u8..5, seed in any::<u64>()) {
        lattice_soup_follows_the_exact_rules(depth, seed)?;
    }

    /// The triangle-box test equals the exact 13-axis test on lattice triangles and cells,
    /// where touching is the rule rather than the exception.
    #[test]
    fn tri_box_is_exact_on_the_lattice(t in prop::array::uniform3(prop::array::uniform3(lattice_coord(3))),
                                       cell in prop::array::uniform3(0u32..8), level in 0u8..4) {
        let s = 1u32 << (3 - level);
        let cell = cell.map(|c| c / s * s);
        let bx = gen_dataset::field::octree::cell_box(cell, level, 3);
        let [a, b, c] = t.map(DVec3::from_array);
        let want = exact::tri_box(&[exact::v(a), exact::v(b), exact::v(c)], &exact::v(bx.min), &exact::v(bx.max));
        prop_assert_eq!(triangle_overlaps_box(a, b, c, &bx), want, "{:?} {:?} {:?} vs {:?}", a, b, c, bx);
    }

    /// Random (not lattice) triangles against random boxes: the same exact answer.
    #[test]
    fn tri_box_equals_the_rational_test(a in v3(), b in v3(), c in v3(),
                                        lo in v3(), size in prop::array::uniform3(0.01f64..2.0)) {
        let bx = Aabb3::new(lo, lo + DVec3::from_array(size));
        let want = exact::tri_box(&[exact::v(a), exact::v(b), exact::v(c)], &exact::v(bx.min), &exact::v(bx.max));
        prop_assert_eq!(triangle_overlaps_box(a, b, c, &bx), want);
    }
}

// ---------------------------------------------------------------------------------------
// Loaders on arbitrary and mutated bytes.

fn check_loaded(format: Format, bytes: &[u8]) -> Result<(), TestCaseError> {
    let name = Path::new("fuzz.bin");
    // load_bytes must return (not panic); a mesh it returns must be consistent.
    if let Ok(l) = load_bytes(format, bytes, name) {
        let n = l.mesh.positions.len();
        prop_assert!(!l.mesh.triangles.is_empty());
        prop_assert!(l.mesh.triangles.iter().flatten().all(|&i| (i as usize) < n));
    } else if let Err(e) = load_bytes(format, bytes, name) {
        prop_assert!(e.to_string().starts_with("fuzz.bin: "), "{}", e);
    }
    Ok(())
}

const FORMATS: [Format; 4] = [Format::Obj, Format::Gltf, Format::Glb, Format::Ply];

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn loaders_survive_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..512),
                                       f in 0usize..4) {
        check_loaded(FORMATS[f], &bytes)?;
    }

    /// Arbitrary bytes behind each format's own magic / header start.
    #[test]
    fn loaders_survive_arbitrary_bytes_after_a_valid_start(
        tail in prop::collection::vec(any::<u8>(), 0..512), f in 0usize..4) {
        let head: &[u8] = match FORMATS[f] {
            Format::Obj => b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf ",
            Format::Gltf => br#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":"data:,"#,
            Format::Glb => b"glTF\x02\x00\x00\x00\x40\x00\x00\x00\x20\x00\x00\x00JSON",
            Format::Ply => b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
        };
        let mut bytes = head.to_vec();
        bytes.extend(tail);
        check_loaded(FORMATS[f], &bytes)?;
    }
}

/// xorshift64*: a tiny seeded generator, so the mutation loop is the same on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Mutates valid files of every format (bit flips, byte overwrites with interesting values,
/// truncation, duplicated and deleted ranges) a fixed number of times per seed: never a panic.
#[test]
fn loaders_survive_mutated_fixtures() {
    let ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    let mut ply_bin = ply.to_vec();
    for f in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        ply_bin.extend(f.to_le_bytes());
    }
    ply_bin.push(3);
    for i in [0i32, 1, 2] {
        ply_bin.extend(i.to_le_bytes());
    }
    let seeds: Vec<(Format, Vec<u8>)> = vec![
        (
            Format::Glb,
            std::fs::read(fixture("gltf/triangle.glb")).unwrap(),
        ),
        (
            Format::Glb,
            std::fs::read(fixture("gltf/nested.glb")).unwrap(),
        ),
        (
            Format::Gltf,
            std::fs::read(fixture("gltf/three_cubes_instances.gltf")).unwrap(),
        ),
        (
            Format::Obj,
            std::fs::read(fixture("topology/disk.obj")).unwrap(),
        ),
        (Format::Ply, ply_bin),
        (
            Format::Ply,
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
                .to_vec(),
        ),
    ];
    let interesting: [u8; 8] = [0, 0xff, 0x7f, 0x80, b'\n', b' ', b'-', b'9'];
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut loaded = 0usize;
    for (format, base) in &seeds {
        for _ in 0..300 {
            let mut b = base.clone();
            for _ in 0..1 + rng.below(4) {
                let at = rng.below(b.len());
                match rng.below(5) {
                    0 => b[at] ^= 1 << rng.below(8),
                    1 => b[at] = interesting[rng.below(interesting.len())],
                    2 => b.truncate(at),
                    3 => {
                        let end = (at + 1 + rng.below(16)).min(b.len());
                        let chunk = b[at..end].to_vec();
                        b.splice(at..at, chunk);
                    }
                    _ => {
                        let end = (at + 1 + rng.below(16)).min(b.len());
                        b.drain(at..end);
                    }
                }
                if b.is_empty() {
                    break;
                }
            }
            let r = std::panic::catch_unwind(|| check_loaded(*format, &b));
            assert!(
                r.as_ref().is_ok_and(|x| x.is_ok()),
                "{format:?} mutation failed ({} bytes): {:?}",
                b.len(),
                r.map(|x| x.err())
            );
            loaded += load_bytes(*format, &b, Path::new("m")).is_ok() as usize;
        }
    }
    // Some mutations keep the file usable (e.g. a flipped bit in a coordinate).
    assert!(
        loaded > 0,
        "no mutated file loaded: the mutations are too destructive"
    );
}
