//! Tests of `load`: real fixtures (see tests/fixtures/CREDITS.md) and small files built here.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::load::{Format, LoadError, load_bytes, load_path};
use serde_json::{Value, json};

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(rel)
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Normal direction (unnormalised) of triangle `t`.
fn normal(m: &Mesh, t: [u32; 3]) -> [f64; 3] {
    let p = |i: u32| m.positions[i as usize].map(f64::from);
    let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

fn assert_bounds_close(got: Bounds, want: Bounds) {
    for a in 0..3 {
        for (g, w) in [(got.0[a], want.0[a]), (got.1[a], want.1[a])] {
            assert!(
                (g - w).abs() <= 1e-5 * (1.0 + w.abs()),
                "bounds differ on axis {a}: got {got:?}, want {want:?}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Independent glTF reference: the GLB is split and its JSON read with serde_json, node
// matrices are composed with the 4x4 helpers below (not glam), and vertex positions are read
// from the BIN chunk by hand. Only what the fixtures use is supported (float VEC3 positions,
// u16/u32 indices, TRIANGLES).

type M4 = [f64; 16]; // column-major, m[col * 4 + row]
type Bounds = ([f64; 3], [f64; 3]);

fn mul(a: &M4, b: &M4) -> M4 {
    let mut r = [0.0; 16];
    for c in 0..4 {
        for row in 0..4 {
            r[c * 4 + row] = (0..4).map(|k| a[k * 4 + row] * b[c * 4 + k]).sum();
        }
    }
    r
}

fn node_matrix(node: &Value) -> M4 {
    let arr = |k: &str, d: &[f64]| -> Vec<f64> {
        node.get(k)
            .and_then(Value::as_array)
            .map(|a| a.iter().map(|v| v.as_f64().unwrap()).collect())
            .unwrap_or_else(|| d.to_vec())
    };
    if node.get("matrix").is_some() {
        return arr("matrix", &[]).try_into().unwrap();
    }
    let t = arr("translation", &[0.0, 0.0, 0.0]);
    let q = arr("rotation", &[0.0, 0.0, 0.0, 1.0]);
    let s = arr("scale", &[1.0, 1.0, 1.0]);
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    // Rotation matrix of a unit quaternion, rows r0..r2.
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    // T * R * S: column c of the 3x3 part is R's column c times s[c].
    let mut m = [0.0; 16];
    for c in 0..3 {
        for row in 0..3 {
            m[c * 4 + row] = r[row][c] * s[c];
        }
    }
    m[12] = t[0];
    m[13] = t[1];
    m[14] = t[2];
    m[15] = 1.0;
    m
}

fn apply(m: &M4, p: [f64; 3]) -> [f64; 3] {
    let mut r = [0.0; 3];
    for (row, out) in r.iter_mut().enumerate() {
        *out = m[row] * p[0] + m[4 + row] * p[1] + m[8 + row] * p[2] + m[12 + row];
    }
    r
}

fn split_glb(bytes: &[u8]) -> (Value, &[u8]) {
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
    assert_eq!(&bytes[0..4], b"glTF");
    let json_len = u32_at(12);
    let json: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let bin_at = 20 + json_len;
    let bin_len = u32_at(bin_at);
    (json, &bytes[bin_at + 8..bin_at + 8 + bin_len])
}

/// Start byte and stride of accessor `a` in `bin`.
fn accessor_layout(j: &Value, a: usize, elem: usize) -> (usize, usize, usize) {
    let acc = &j["accessors"][a];
    let view = &j["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    let start = view["byteOffset"].as_u64().unwrap_or(0) + acc["byteOffset"].as_u64().unwrap_or(0);
    let stride = view["byteStride"].as_u64().map_or(elem, |s| s as usize);
    (
        start as usize,
        stride,
        acc["count"].as_u64().unwrap() as usize,
    )
}

/// World-space bounds of the referenced vertices of every node of scene 0, plus the bounds of
/// the same vertices with transforms ignored.
fn reference_bounds(path: &Path) -> (Bounds, Bounds) {
    let bytes = std::fs::read(path).unwrap();
    let (j, bin) = split_glb(&bytes);
    let f32_at = |i: usize| f64::from(f32::from_le_bytes(bin[i..i + 4].try_into().unwrap()));
    let mut world = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let mut local = world;
    let grow = |b: &mut Bounds, p: [f64; 3]| {
        for (a, &c) in p.iter().enumerate() {
            b.0[a] = b.0[a].min(c);
            b.1[a] = b.1[a].max(c);
        }
    };
    let identity: M4 = [
        1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.,
    ];
    let scene = j["scene"].as_u64().unwrap_or(0) as usize;
    let mut stack: Vec<(usize, M4)> = j["scenes"][scene]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| (n.as_u64().unwrap() as usize, identity))
        .collect();
    while let Some((n, parent)) = stack.pop() {
        let node = &j["nodes"][n];
        let m = mul(&parent, &node_matrix(node));
        if let Some(mesh) = node["mesh"].as_u64() {
            for prim in j["meshes"][mesh as usize]["primitives"].as_array().unwrap() {
                assert_eq!(prim["mode"].as_u64().unwrap_or(4), 4);
                let pa = prim["attributes"]["POSITION"].as_u64().unwrap() as usize;
                assert_eq!(j["accessors"][pa]["componentType"], 5126);
                let (ps, pstride, _) = accessor_layout(&j, pa, 12);
                let ia = prim["indices"].as_u64().unwrap() as usize;
                let isize = match j["accessors"][ia]["componentType"].as_u64().unwrap() {
                    5123 => 2,
                    5125 => 4,
                    t => panic!("index type {t}"),
                };
                let (is, istride, icount) = accessor_layout(&j, ia, isize);
                for k in 0..icount {
                    let at = is + k * istride;
                    let v = if isize == 2 {
                        u16::from_le_bytes([bin[at], bin[at + 1]]) as usize
                    } else {
                        u32::from_le_bytes(bin[at..at + 4].try_into().unwrap()) as usize
                    };
                    let b = ps + v * pstride;
                    let p = [f32_at(b), f32_at(b + 4), f32_at(b + 8)];
                    grow(&mut local, p);
                    grow(&mut world, apply(&m, p));
                }
            }
        }
        for c in node["children"].as_array().into_iter().flatten() {
            stack.push((c.as_u64().unwrap() as usize, m));
        }
    }
    (world, local)
}

fn check_world_bounds(rel: &str) {
    let path = fixture(rel);
    let loaded = load_path(&path).unwrap();
    let (world, local) = reference_bounds(&path);
    assert_bounds_close(loaded.mesh.bounds().unwrap(), world);
    // The transforms matter for this file: ignoring them gives different bounds.
    let diff = (0..3)
        .any(|a| (world.0[a] - local.0[a]).abs() > 1e-3 || (world.1[a] - local.1[a]).abs() > 1e-3);
    assert!(
        diff,
        "{rel}: world and local bounds coincide; the test would prove nothing"
    );
    assert_eq!(loaded.files, vec![path]);
}

#[test]
fn truck_world_transforms() {
    check_world_bounds("gltf/CesiumMilkTruck.glb");
    // The wheel mesh (mesh 1) is used by two nodes, so it appears twice.
    let bytes = std::fs::read(fixture("gltf/CesiumMilkTruck.glb")).unwrap();
    let (j, _) = split_glb(&bytes);
    let tris = |m: usize| -> u64 {
        j["meshes"][m]["primitives"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                j["accessors"][p["indices"].as_u64().unwrap() as usize]["count"]
                    .as_u64()
                    .unwrap()
                    / 3
            })
            .sum()
    };
    let loaded = load_path(&fixture("gltf/CesiumMilkTruck.glb")).unwrap();
    assert_eq!(loaded.mesh.face_count() as u64, tris(0) + 2 * tris(1));
}

#[test]
fn nested_world_transforms() {
    check_world_bounds("gltf/nested.glb");
}

#[test]
fn three_cube_instances() {
    let path = fixture("gltf/three_cubes_instances.gltf");
    let j: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let ia = j["meshes"][0]["primitives"][0]["indices"].as_u64().unwrap() as usize;
    let per_mesh = j["accessors"][ia]["count"].as_u64().unwrap() as usize / 3;
    let loaded = load_path(&path).unwrap();
    assert_eq!(per_mesh, 12);
    assert_eq!(loaded.mesh.face_count(), 3 * per_mesh);
    assert_eq!(loaded.files, vec![path.clone()]); // data: URI, no other file
    // Unit cubes [-1, 1]^3 translated by each node's translation.
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for n in j["nodes"].as_array().unwrap() {
        let t: Vec<f64> = n["translation"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        for a in 0..3 {
            lo[a] = lo[a].min(t[a] - 1.0);
            hi[a] = hi[a].max(t[a] + 1.0);
        }
    }
    assert_bounds_close(loaded.mesh.bounds().unwrap(), (lo, hi));
    assert!(loaded.mesh.signed_volume() > 0.0);
}

#[test]
fn triangle_glb_and_avocado() {
    let t = load_path(&fixture("gltf/triangle.glb")).unwrap();
    assert_eq!(t.mesh.face_count(), 1);
    let gltf = fixture("gltf/avocado/Avocado.gltf");
    let a = load_path(&gltf).unwrap();
    assert_eq!(a.mesh.face_count(), 2046 / 3);
    assert_eq!(a.files, vec![gltf, fixture("gltf/avocado/Avocado.bin")]);
    // Same GLB from memory.
    let bytes = std::fs::read(fixture("gltf/triangle.glb")).unwrap();
    let m = load_bytes(Format::Glb, &bytes, Path::new("embedded.glb")).unwrap();
    assert_eq!(m.mesh, t.mesh);
}

// ---------------------------------------------------------------------------------------------
// Small glTF documents built here, buffers as data: URIs.

/// A glTF with one mesh (one primitive of `mode`) and the given nodes/scenes JSON merged in.
fn build_gltf(positions: &[[f32; 3]], indices: Option<&[u32]>, mode: u32, extra: Value) -> Vec<u8> {
    let mut bin: Vec<u8> = positions
        .iter()
        .flatten()
        .flat_map(|f| f.to_le_bytes())
        .collect();
    let pos_len = bin.len();
    let mut accessors = vec![json!({
        "bufferView": 0, "componentType": 5126, "count": positions.len(), "type": "VEC3"
    })];
    let mut views = vec![json!({"buffer": 0, "byteOffset": 0, "byteLength": pos_len})];
    let mut prim = json!({"attributes": {"POSITION": 0}, "mode": mode});
    if let Some(idx) = indices {
        bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
        views.push(json!({"buffer": 0, "byteOffset": pos_len, "byteLength": idx.len() * 4}));
        accessors.push(
            json!({"bufferView": 1, "componentType": 5125, "count": idx.len(), "type": "SCALAR"}),
        );
        prim["indices"] = json!(1);
    }
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
        "bufferViews": views,
        "accessors": accessors,
        "meshes": [{"primitives": [prim]}],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
    });
    for (k, v) in extra.as_object().unwrap() {
        doc[k] = v.clone();
    }
    serde_json::to_vec(&doc).unwrap()
}

fn load_gltf(doc: &[u8]) -> Result<gen_dataset::mesh::load::Loaded, LoadError> {
    load_bytes(Format::Gltf, doc, Path::new("built.gltf"))
}

/// Unit cube [0, 1]^3, vertex i = (i & 1, i >> 1 & 1, i >> 2 & 1), triangles wound
/// counter-clockwise seen from outside (each face's cross product checked by hand).
fn cube() -> (Vec<[f32; 3]>, Vec<u32>) {
    let pos = (0..8u32)
        .map(|i| [(i & 1) as f32, (i >> 1 & 1) as f32, (i >> 2 & 1) as f32])
        .collect();
    #[rustfmt::skip]
    let idx = vec![
        0, 2, 3, 0, 3, 1, // z = 0, normal -z
        4, 5, 7, 4, 7, 6, // z = 1, normal +z
        0, 1, 5, 0, 5, 4, // y = 0, normal -y
        2, 6, 7, 2, 7, 3, // y = 1, normal +y
        0, 4, 6, 0, 6, 2, // x = 0, normal -x
        1, 3, 7, 1, 7, 5, // x = 1, normal +x
    ];
    (pos, idx)
}

#[test]
fn mirrored_node_keeps_outward_winding() {
    let (pos, idx) = cube();
    let plain = load_gltf(&build_gltf(&pos, Some(&idx), 4, json!({}))).unwrap();
    assert!((plain.mesh.signed_volume() - 1.0).abs() < 1e-9);

    let mirrored = build_gltf(
        &pos,
        Some(&idx),
        4,
        json!({"nodes": [{"mesh": 0, "scale": [-1, 1, 1]}]}),
    );
    let m = load_gltf(&mirrored).unwrap();
    assert!(
        m.mesh.signed_volume() > 0.0,
        "volume {}",
        m.mesh.signed_volume()
    );
    assert!((m.mesh.signed_volume() - 1.0).abs() < 1e-9);
    assert_eq!(
        m.mesh.bounds().unwrap(),
        ([-1.0, 0.0, 0.0], [0.0, 1.0, 1.0])
    );

    // Two mirrors down the hierarchy cancel: no reversal, still outward.
    let twice = build_gltf(
        &pos,
        Some(&idx),
        4,
        json!({"nodes": [{"children": [1], "scale": [-1, 1, 1]}, {"mesh": 0, "matrix": [1,0,0,0, 0,-1,0,0, 0,0,1,0, 0,0,0,1]}]}),
    );
    let t = load_gltf(&twice).unwrap();
    assert!((t.mesh.signed_volume() - 1.0).abs() < 1e-9);
    assert_eq!(
        t.mesh.bounds().unwrap(),
        ([-1.0, -1.0, 0.0], [0.0, 0.0, 1.0])
    );
}

#[test]
fn triangle_strip_and_fan() {
    // Strip over a quad: v0 (0,0) v1 (1,0) v2 (0,1) v3 (1,1). Triangle 0 = (0,1,2); triangle 1
    // is odd, so per the glTF spec it is (v1, v3, v2) rotated to (1,3,2): both face +z.
    let quad = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
    ];
    for indices in [Some(&[0u32, 1, 2, 3][..]), None] {
        let m = load_gltf(&build_gltf(&quad, indices, 5, json!({})))
            .unwrap()
            .mesh;
        assert_eq!(m.triangles, vec![[0, 1, 2], [1, 3, 2]]);
        for &t in &m.triangles {
            assert!(normal(&m, t)[2] > 0.0);
        }
    }
    // Fan around v0 over a square v0 (0,0) v1 (1,0) v2 (1,1) v3 (0,1): (0,1,2), (0,2,3), +z.
    let square = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    for indices in [Some(&[0u32, 1, 2, 3][..]), None] {
        let m = load_gltf(&build_gltf(&square, indices, 6, json!({})))
            .unwrap()
            .mesh;
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        for &t in &m.triangles {
            assert!(normal(&m, t)[2] > 0.0);
        }
    }
    // Points and lines are skipped with a warning; nothing else -> no triangles.
    let e = load_gltf(&build_gltf(&square, None, 1, json!({}))).unwrap_err();
    assert!(matches!(e, LoadError::NoTriangles { .. }), "{e}");
}

#[test]
fn scenes_default_all_and_none() {
    let (pos, idx) = cube();
    // No default scene: all scenes are taken.
    let doc = build_gltf(
        &pos,
        Some(&idx),
        4,
        json!({"scene": null, "scenes": [{"nodes": [0]}, {"nodes": [1]}],
               "nodes": [{"mesh": 0}, {"mesh": 0, "translation": [5, 0, 0]}]}),
    );
    let mut v: Value = serde_json::from_slice(&doc).unwrap();
    v.as_object_mut().unwrap().remove("scene");
    let m = load_gltf(&serde_json::to_vec(&v).unwrap()).unwrap();
    assert_eq!(m.mesh.face_count(), 24);
    // No scenes at all: every mesh once, untransformed.
    v.as_object_mut().unwrap().remove("scenes");
    let m = load_gltf(&serde_json::to_vec(&v).unwrap()).unwrap();
    assert_eq!(m.mesh.face_count(), 12);
    assert_eq!(m.mesh.bounds().unwrap(), ([0.0; 3], [1.0; 3]));
    // A node cycle is an error, not a hang.
    let cyc = build_gltf(
        &pos,
        Some(&idx),
        4,
        json!({"nodes": [{"mesh": 0, "children": [1]}, {"children": [0]}]}),
    );
    assert!(load_gltf(&cyc).unwrap_err().to_string().contains("cycle"));
}

#[test]
fn gltf_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();

    // Bad GLB magic.
    let p = write(
        dir.path(),
        "bad.glb",
        b"glTX\x02\0\0\0\x20\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0",
    );
    let e = load_path(&p).unwrap_err();
    let s = e.to_string();
    assert!(s.contains("bad.glb") && s.contains("magic"), "{s}");
    assert_eq!(e.path(), p);

    // Truncated GLB, and a header length below 12 (underflows in gltf's own GLB parser).
    let glb = std::fs::read(fixture("gltf/triangle.glb")).unwrap();
    for cut in [5, 12, 19, 30, glb.len() / 2, glb.len() - 1] {
        let e = load_bytes(Format::Glb, &glb[..cut], Path::new("cut.glb")).unwrap_err();
        assert!(e.to_string().starts_with("cut.glb: "), "{e}");
    }
    let mut short = glb.clone();
    short[8..12].copy_from_slice(&4u32.to_le_bytes());
    assert!(load_bytes(Format::Glb, &short, Path::new("short.glb")).is_err());

    // A .gltf whose .bin is missing: names both files.
    let gltf = write(
        dir.path(),
        "Avocado.gltf",
        std::fs::read(fixture("gltf/avocado/Avocado.gltf")).unwrap(),
    );
    let e = load_path(&gltf).unwrap_err();
    let s = e.to_string();
    assert!(matches!(e, LoadError::MissingBuffer { .. }), "{s}");
    assert!(
        s.contains("Avocado.gltf") && s.contains("Avocado.bin"),
        "{s}"
    );
    // The same document from memory: an external reference is an error.
    let e = load_bytes(
        Format::Gltf,
        &std::fs::read(&gltf).unwrap(),
        Path::new("mem.gltf"),
    )
    .unwrap_err();
    assert!(matches!(e, LoadError::ExternalReference { .. }), "{e}");

    // Draco and meshopt required.
    let (pos, idx) = cube();
    for (ext, codec) in [
        ("KHR_draco_mesh_compression", "Draco"),
        ("EXT_meshopt_compression", "meshopt"),
    ] {
        let doc = build_gltf(
            &pos,
            Some(&idx),
            4,
            json!({"extensionsUsed": [ext], "extensionsRequired": [ext]}),
        );
        let e = load_gltf(&doc).unwrap_err();
        let s = e.to_string();
        assert!(matches!(e, LoadError::Compressed { .. }), "{s}");
        assert!(
            s.contains("built.gltf") && s.contains(codec) && s.contains("not supported"),
            "{s}"
        );
    }
    // A harmless required extension is accepted (gltf's validating parser would reject it).
    let doc = build_gltf(
        &pos,
        Some(&idx),
        4,
        json!({"extensionsUsed": ["KHR_texture_transform"], "extensionsRequired": ["KHR_texture_transform"]}),
    );
    assert_eq!(load_gltf(&doc).unwrap().mesh.face_count(), 12);

    // Index out of range of the positions.
    let e = load_gltf(&build_gltf(&pos, Some(&[0, 1, 8]), 4, json!({}))).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("built.gltf") && s.contains("index 8") && s.contains("8 positions"),
        "{s}"
    );

    // Accessor larger than its buffer view, and a view beyond its buffer.
    let mut v: Value = serde_json::from_slice(&build_gltf(&pos, Some(&idx), 4, json!({}))).unwrap();
    v["accessors"][0]["count"] = json!(9);
    let s = load_gltf(&serde_json::to_vec(&v).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        s.contains("accessor 0") && s.contains("out of range of buffer view 0"),
        "{s}"
    );
    v["accessors"][0]["count"] = json!(8);
    v["bufferViews"][1]["byteLength"] = json!(4000);
    let s = load_gltf(&serde_json::to_vec(&v).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        s.contains("buffer view 1") && s.contains("out of range of buffer 0"),
        "{s}"
    );
    // Dangling references.
    v["bufferViews"][1]["byteLength"] = json!(144);
    v["nodes"][0]["mesh"] = json!(3);
    assert!(
        load_gltf(&serde_json::to_vec(&v).unwrap())
            .unwrap_err()
            .to_string()
            .contains("mesh 3 does not exist")
    );
    // Not JSON at all.
    assert!(
        load_gltf(b"{ nope")
            .unwrap_err()
            .to_string()
            .contains("invalid glTF JSON")
    );
}

// ---------------------------------------------------------------------------------------------
// OBJ

#[test]
fn obj_spot_face_count() {
    let path = fixture("classic/spot_triangulated.obj");
    let text = std::fs::read_to_string(&path).unwrap();
    let faces = text.lines().filter(|l| l.starts_with("f ")).count();
    let vertices = text.lines().filter(|l| l.starts_with("v ")).count();
    let loaded = load_path(&path).unwrap();
    assert_eq!(loaded.mesh.face_count(), faces);
    assert_eq!(loaded.mesh.positions.len(), vertices);
    assert_eq!(loaded.files, vec![path]);
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    assert!(loaded.mesh.signed_volume() > 0.0);
}

#[test]
fn obj_fixtures_with_groups() {
    for (rel, faces) in [
        ("topology/cube_soup.obj", 12),
        ("topology/hemisphere.obj", 640),
    ] {
        let m = load_path(&fixture(rel)).unwrap().mesh;
        assert_eq!(m.face_count(), faces, "{rel}");
    }
}

#[test]
fn obj_quad_negative_indices_and_groups() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "quad.obj",
        "# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/0/1 3//1 4\n\
         o second\ng part\nv 0 0 1\nv 1 0 1\nv 1 1 1\nf -3 -2 -1\nl 1 2 3\np 1\nf 1 2\n",
    );
    let l = load_path(&p).unwrap();
    assert_eq!(
        l.mesh.face_count(),
        3,
        "quad -> 2 triangles, plus one triangle"
    );
    for &t in &l.mesh.triangles {
        assert!(normal(&l.mesh, t)[2] > 0.0);
    }
    let (lo, hi) = l.mesh.bounds().unwrap();
    assert_eq!((lo, hi), ([0.0; 3], [1.0; 3]));
    assert!(
        l.warnings.iter().any(|w| w.contains("fewer than three")),
        "{:?}",
        l.warnings
    );
    // Same from memory.
    let b = load_bytes(
        Format::Obj,
        &std::fs::read(&p).unwrap(),
        Path::new("quad.obj"),
    )
    .unwrap();
    assert_eq!(b.mesh, l.mesh);
}

#[test]
fn obj_missing_and_broken_mtl_warn() {
    let dir = tempfile::tempdir().unwrap();
    let body = "v 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl red\nf 1 2 3\n";
    let p = write(dir.path(), "m.obj", format!("mtllib missing.mtl\n{body}"));
    let l = load_path(&p).unwrap();
    assert_eq!(l.mesh.face_count(), 1);
    assert_eq!(l.files, vec![p]);
    assert!(
        l.warnings
            .iter()
            .any(|w| w.contains("missing.mtl") && w.contains("materials ignored")),
        "{:?}",
        l.warnings
    );
    // A .mtl that tobj 4.0.5 would panic on (colour with two values).
    write(dir.path(), "broken.mtl", "newmtl red\nKd 1 0\n");
    let p = write(dir.path(), "b.obj", format!("mtllib broken.mtl\n{body}"));
    let l = load_path(&p).unwrap();
    assert!(
        l.warnings.iter().any(|w| w.contains("broken.mtl")),
        "{:?}",
        l.warnings
    );
    // A good .mtl: no warning.
    write(dir.path(), "good.mtl", "newmtl red\nKd 1 0 0\n");
    let p = write(dir.path(), "g.obj", format!("mtllib good.mtl\n{body}"));
    assert!(load_path(&p).unwrap().warnings.is_empty());
}

#[test]
fn obj_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "oor.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n",
    );
    let e = load_path(&p).unwrap_err();
    assert!(
        matches!(
            e,
            LoadError::FaceIndex {
                face: 2,
                line: Some(5),
                vertex: 9,
                vertex_count: 3,
                ..
            }
        ),
        "{e}"
    );
    let s = e.to_string();
    assert!(
        s.contains("oor.obj")
            && s.contains("face 2 (line 5) refers to vertex 9 but the file has 3 vertices"),
        "{s}"
    );
    for bad in ["f 0 1 2", "f -4 1 2", "f 1/1 x 3"] {
        let p = write(
            dir.path(),
            "bad.obj",
            format!("v 0 0 0\nv 1 0 0\nv 0 1 0\n{bad}\n"),
        );
        let s = load_path(&p).unwrap_err().to_string();
        assert!(
            s.contains("bad.obj") && s.contains("face 1 (line 4)"),
            "{s}"
        );
    }
    // Inputs tobj 4.0.5 alone panics on (debug) or rejects: a negative texture reference out
    // of range, colours on only some vertices, a bare `usemtl`.
    let p = write(
        dir.path(),
        "tobj.obj",
        "v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nusemtl\nf 1/-5 2/1 3/1\n",
    );
    assert_eq!(load_path(&p).unwrap().mesh.face_count(), 1);
    let p = write(dir.path(), "pos.obj", "v 0 zero 0\n");
    assert!(load_path(&p).unwrap_err().to_string().contains("line 1"));

    let p = write(dir.path(), "empty.obj", "");
    let e = load_path(&p).unwrap_err();
    assert!(matches!(e, LoadError::Empty { .. }));
    assert!(e.to_string().contains("empty.obj"));
    let p = write(dir.path(), "points.obj", "v 0 0 0\nv 1 0 0\np 1 2\nl 1 2\n");
    let e = load_path(&p).unwrap_err();
    assert!(matches!(e, LoadError::NoTriangles { .. }), "{e}");
    assert!(e.to_string().contains("points.obj: no triangles"));

    let e = load_path(&dir.path().join("nope.obj")).unwrap_err();
    assert!(matches!(e, LoadError::Io { .. }) && e.to_string().contains("nope.obj"));
    let e = load_path(Path::new("mesh.stl")).unwrap_err();
    assert!(matches!(e, LoadError::UnknownFormat { .. }) && e.to_string().contains("mesh.stl"));
}

#[test]
fn format_from_path() {
    assert_eq!(Format::from_path(Path::new("a/B.OBJ")), Some(Format::Obj));
    assert_eq!(Format::from_path(Path::new("x.Gltf")), Some(Format::Gltf));
    assert_eq!(Format::from_path(Path::new("x.glb")), Some(Format::Glb));
    assert_eq!(Format::from_path(Path::new("x.PLY")), Some(Format::Ply));
    assert_eq!(Format::from_path(Path::new("x.stl")), None);
    assert_eq!(Format::from_path(Path::new("obj")), None);
}

// ---------------------------------------------------------------------------------------------
// PLY: a tetrahedron (4 triangles, outward) plus a separate quad (1 face -> 2 triangles).

const TETRA: [[f32; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
];
const QUAD: [[f32; 3]; 4] = [
    [2.0, 0.0, 0.0],
    [3.0, 0.0, 0.0],
    [3.0, 1.5, 0.0],
    [2.0, 1.5, 0.0],
];
const FACES: [&[u32]; 5] = [
    &[0, 2, 1],
    &[0, 1, 3],
    &[0, 3, 2],
    &[1, 2, 3],
    &[4, 5, 6, 7],
];

fn ply_ascii(vertex_count: usize) -> String {
    let mut s = format!(
        "ply\nformat ascii 1.0\ncomment test\nelement vertex {vertex_count}\nproperty float x\nproperty float y\nproperty float z\n\
         element face 5\nproperty list uchar int vertex_indices\nend_header\n"
    );
    for p in TETRA.iter().chain(&QUAD) {
        s += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    for f in FACES {
        s += &format!(
            "{} {}\n",
            f.len(),
            f.iter()
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    s
}

/// Binary PLY with double coordinates, an extra colour property and element, and
/// `vertex_index` as a `uchar uint` list.
fn ply_binary(vertex_count: usize, big_endian: bool) -> Vec<u8> {
    let fmt = if big_endian {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut b = format!(
        "ply\nformat {fmt} 1.0\nelement vertex {vertex_count}\nproperty double x\nproperty double y\n\
         property double z\nproperty uchar red\nelement face 5\nproperty list uchar uint vertex_index\n\
         element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
    )
    .into_bytes();
    let f64b = |v: f64| {
        if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    let u32b = |v: u32| {
        if big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        }
    };
    for p in TETRA.iter().chain(&QUAD) {
        for c in p {
            b.extend(f64b(f64::from(*c)));
        }
        b.push(200);
    }
    for f in FACES {
        b.push(f.len() as u8);
        for &i in f {
            b.extend(u32b(i));
        }
    }
    b.extend(u32b(0));
    b.extend(u32b(1));
    b
}

#[test]
fn ply_ascii_and_binary_agree() {
    let dir = tempfile::tempdir().unwrap();
    let a = load_path(&write(dir.path(), "t.ply", ply_ascii(8))).unwrap();
    let le = load_path(&write(dir.path(), "le.ply", ply_binary(8, false))).unwrap();
    let be = load_bytes(Format::Ply, &ply_binary(8, true), Path::new("be.ply")).unwrap();
    assert_eq!(a.mesh.face_count(), 6);
    assert_eq!(a.mesh.positions.len(), 8);
    assert_eq!(a.mesh, le.mesh);
    assert_eq!(a.mesh, be.mesh);
    // Fan triangulation of the quad, winding kept (+z).
    assert_eq!(&a.mesh.triangles[4..], &[[4, 5, 6], [4, 6, 7]]);
    for &t in &a.mesh.triangles[4..] {
        assert!(normal(&a.mesh, t)[2] > 0.0);
    }
    // The tetrahedron alone is closed and outward: volume 1/6.
    let tet = Mesh {
        positions: a.mesh.positions.clone(),
        triangles: a.mesh.triangles[..4].to_vec(),
        ..Default::default()
    };
    assert!((tet.signed_volume() - 1.0 / 6.0).abs() < 1e-9);
}

#[test]
fn ply_lying_header_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in [
        ("lie.ply", ply_ascii(12).into_bytes()),
        ("lie_bin.ply", ply_binary(12, false)),
        ("huge.ply", ply_binary(usize::MAX / 2, false)),
    ] {
        let e = load_path(&write(dir.path(), name, bytes)).unwrap_err();
        assert!(
            e.to_string()
                .starts_with(&format!("{}", dir.path().join(name).display())),
            "{e}"
        );
    }
    // Face index beyond the vertices.
    let s = ply_ascii(8).replace("4 4 5 6 7", "4 4 5 6 8");
    let e = load_path(&write(dir.path(), "idx.ply", s)).unwrap_err();
    assert!(
        matches!(
            e,
            LoadError::FaceIndex {
                face: 5,
                vertex: 8,
                vertex_count: 8,
                ..
            }
        ),
        "{e}"
    );
    // Truncated and garbage input.
    let full = ply_binary(8, false);
    for cut in [3, 40, full.len() - 3] {
        assert!(load_bytes(Format::Ply, &full[..cut], Path::new("cut.ply")).is_err());
    }
    assert!(load_bytes(Format::Ply, b"not a ply\n", Path::new("x.ply")).is_err());
    // Points only.
    let pts = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n";
    assert!(matches!(
        load_bytes(Format::Ply, pts.as_bytes(), Path::new("p.ply")).unwrap_err(),
        LoadError::NoTriangles { .. }
    ));
}

#[test]
fn hashed_load_digests_every_file_it_read_in_order() {
    use sha2::{Digest, Sha256};
    let gltf = fixture("gltf/avocado/Avocado.gltf");
    let mut h = Sha256::new();
    let loaded = gen_dataset::mesh::load::load_path_hashed(&gltf, &mut h).unwrap();
    assert_eq!(
        loaded.files,
        vec![gltf.clone(), fixture("gltf/avocado/Avocado.bin")]
    );
    let mut want = Sha256::new();
    for f in &loaded.files {
        want.update(std::fs::read(f).unwrap());
    }
    assert_eq!(h.finalize(), want.finalize());
    // The same mesh as the plain loader.
    assert_eq!(load_path(&gltf).unwrap().mesh, loaded.mesh);
}

/// An OBJ of more than 16 MB (read in parallel pieces, hashed while it is parsed): the same
/// mesh as the bytes read plainly, and the digest of exactly its bytes; a PLY alike.
#[test]
fn a_big_file_read_in_pieces_gives_the_plain_read_mesh_and_digest() {
    use sha2::{Digest, Sha256};
    use std::fmt::Write as _;
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("# a strip of triangles, more than 16 MB\n");
    let n = 420_000;
    for i in 0..n {
        let x = i as f64 * 1e-5;
        writeln!(text, "v {x:.9} {:.9} 0.123456789", (i % 2) as f64 * 0.5).unwrap();
    }
    for i in 1..n - 1 {
        writeln!(text, "f {i} {} {}", i + 1, i + 2).unwrap();
    }
    assert!(text.len() > 24 << 20, "{} bytes", text.len());
    let obj = dir.path().join("big.obj");
    std::fs::write(&obj, &text).unwrap();
    // The hash goes on from what it was fed before (the parts of a multi-file shape).
    let mut h = Sha256::new();
    h.update(b"an earlier part");
    let loaded = gen_dataset::mesh::load::load_path_hashed(&obj, &mut h).unwrap();
    let plain = load_bytes(Format::Obj, text.as_bytes(), &obj).unwrap();
    assert!(loaded.mesh == plain.mesh, "hashed load");
    assert_eq!(loaded.mesh.triangles.len(), n - 2);
    let mut want = Sha256::new();
    want.update(b"an earlier part");
    want.update(text.as_bytes());
    assert_eq!(h.finalize(), want.finalize());
    assert!(load_path(&obj).unwrap().mesh == plain.mesh, "plain load");
    // Not UTF-8 past the first pieces: the careful path reads it, as before.
    let at = text.rfind("\nf ").unwrap() + 1;
    let mut bytes = text.into_bytes();
    bytes.splice(at..at, *b"# \xff\n");
    std::fs::write(&obj, &bytes).unwrap();
    let l = load_path(&obj).unwrap();
    assert!(l.mesh == plain.mesh, "careful path");
    assert_eq!(l.mesh.triangles.len(), n - 2);
}

#[test]
fn quoted_content_in_errors_is_escaped_and_cut() {
    // A corrupt file's "line" can be megabytes, or hold a terminal's escape sequences: the
    // error names the file and the line, quotes at most 80 characters of it with control
    // characters escaped, and says how long it was.
    let dir = tempfile::tempdir().unwrap();
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    let cases = [
        (
            "escape.obj",
            format!("{tri}v 0 \u{1b}[31m1 0\nf 1 2 3\n"),
            "line 4: cannot read vertex position 'v 0 \\u{1b}[31m1 0'",
        ),
        (
            "long_vertex.obj",
            format!("{tri}v {}\nf 1 2 3\n", "a1".repeat(500_000)),
            "line 4: cannot read vertex position 'v a1a1",
        ),
        (
            "long_reference.obj",
            format!("{tri}f 1 2 {}\n", "x".repeat(1_000_000)),
            "face 1 (line 4): cannot read vertex reference 'xxxx",
        ),
    ];
    for (name, text, says) in cases {
        let path = write(dir.path(), name, &text);
        let Err(e) = load_path(&path) else {
            panic!("{name} must be refused")
        };
        let e = e.to_string();
        assert!(e.contains(name) && e.contains(says), "{name}: {e}");
        assert!(!e.chars().any(char::is_control), "{name}: {e:?}");
        assert!(e.len() < 400, "{name}: {} bytes", e.len());
        if text.len() > 100_000 {
            let line = text.lines().nth(3).unwrap();
            let word = line.split_whitespace().last().unwrap();
            let len = if says.contains("reference") {
                word.len()
            } else {
                line.len()
            };
            assert!(e.ends_with(&format!("… ({len} bytes)'")), "{name}: {e}");
        }
    }
}
