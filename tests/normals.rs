//! Authored normals through every loader (OBJ `vn`, glTF `NORMAL`, PLY `nx ny nz`, 3D-FRONT
//! `normal`): each triangle carries the sum of its corner normals, transformed with the
//! geometry, so orientation can weigh them against its rays.

use crate::common;

use base64::Engine as _;
use common::fixture;
use gen_dataset::mesh::Mesh;
use gen_dataset::mesh::load::{Format, load_bytes};
use gen_dataset::run::source::front3d::{SceneJob, assemble};
use glam::DVec3;
use serde_json::json;
use std::path::Path;

/// The cosine between each triangle's authored normal and its geometric normal.
fn agreement(m: &Mesh) -> Vec<f64> {
    assert_eq!(m.faces.normals.len(), m.triangles.len());
    m.triangles
        .iter()
        .zip(&m.faces.normals)
        .map(|(t, n)| {
            let [a, b, c] = t.map(|v| DVec3::from(m.positions[v as usize].map(f64::from)));
            let g = (b - a).cross(c - a).normalize();
            g.dot(DVec3::from(n.map(f64::from)).normalize())
        })
        .collect()
}

/// A unit cube as OBJ quads with one `vn` per side, pointing out (or in with `inward`).
fn cube_obj(inward: bool) -> String {
    let mut s = String::new();
    for i in 0..8 {
        s += &format!("v {} {} {}\n", i & 1, i >> 1 & 1, i >> 2 & 1);
    }
    let sides = [
        ([1, 3, 4, 2], [0, 0, -1]),
        ([5, 6, 8, 7], [0, 0, 1]),
        ([1, 2, 6, 5], [0, -1, 0]),
        ([3, 7, 8, 4], [0, 1, 0]),
        ([1, 5, 7, 3], [-1, 0, 0]),
        ([2, 4, 8, 6], [1, 0, 0]),
    ];
    let sign = if inward { -1 } else { 1 };
    for (_, d) in &sides {
        s += &format!("vn {} {} {}\n", sign * d[0], sign * d[1], sign * d[2]);
    }
    for (n, (q, _)) in sides.iter().enumerate() {
        let vn = n + 1;
        s += &format!(
            "f {}//{vn} {}//{vn} {}//{vn} {}//{vn}\n",
            q[0], q[1], q[2], q[3]
        );
    }
    s
}

#[test]
fn obj_vertex_normals_follow_each_fan_triangle() {
    let out = load_bytes(
        Format::Obj,
        cube_obj(false).as_bytes(),
        Path::new("cube.obj"),
    )
    .unwrap();
    assert_eq!(out.mesh.triangles.len(), 12);
    assert!(out.mesh.signed_volume() > 0.0);
    assert!(
        agreement(&out.mesh).iter().all(|&c| c > 0.999),
        "{:?}",
        agreement(&out.mesh)
    );
    let inward = load_bytes(Format::Obj, cube_obj(true).as_bytes(), Path::new("in.obj")).unwrap();
    assert!(agreement(&inward.mesh).iter().all(|&c| c < -0.999));
    // `vt` in between and negative references resolve the same way.
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/-1 2/1/-1 3/1/-1\n";
    let m = load_bytes(Format::Obj, text.as_bytes(), Path::new("t.obj"))
        .unwrap()
        .mesh;
    assert_eq!(m.faces.normals, vec![[0.0, 0.0, 3.0]]);
}

#[test]
fn obj_without_usable_normals_has_none() {
    let plain = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let m = load_bytes(Format::Obj, plain.as_bytes(), Path::new("p.obj")).unwrap();
    assert!(m.mesh.faces.normals.is_empty());
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    // A broken `vn` or an out-of-range reference turns the file's normals off with a warning;
    // the geometry still loads.
    for text in [
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 x 1\nf 1//1 2//1 3//1\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//7\n",
    ] {
        let m = load_bytes(Format::Obj, text.as_bytes(), Path::new("bad.obj")).unwrap();
        assert_eq!(m.mesh.triangles.len(), 1);
        assert!(m.mesh.faces.normals.is_empty());
        assert!(
            m.warnings
                .iter()
                .any(|w| w.contains("bad.obj") && w.contains("vertex normals ignored")),
            "{:?}",
            m.warnings
        );
    }
    // The shared cloth has one `vn` for all faces, pointing down like its winding.
    let cloth = gen_dataset::mesh::load::load_path(&fixture("garments/cloth_z_up.obj")).unwrap();
    assert!(agreement(&cloth.mesh).iter().all(|&c| c > 0.99));
}

/// A cube as glTF with a NORMAL per vertex (pointing away from the centre), under `node`.
fn cube_gltf(node: serde_json::Value) -> Vec<u8> {
    let pos: Vec<[f32; 3]> = (0..8)
        .map(|i| [(i & 1) as f32, (i >> 1 & 1) as f32, (i >> 2 & 1) as f32])
        .collect();
    let nrm: Vec<[f32; 3]> = pos.iter().map(|p| p.map(|c| c - 0.5)).collect();
    #[rustfmt::skip]
    let idx: Vec<u32> = vec![
        0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4,
        2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5,
    ];
    let mut bin: Vec<u8> = pos.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
    bin.extend(nrm.iter().flatten().flat_map(|f| f.to_le_bytes()));
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    );
    let doc = json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 96},
            {"buffer": 0, "byteOffset": 96, "byteLength": 96},
            {"buffer": 0, "byteOffset": 192, "byteLength": 144}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5126, "count": 8, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5125, "count": 36, "type": "SCALAR"}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2}]}],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [node],
    });
    serde_json::to_vec(&doc).unwrap()
}

#[test]
fn gltf_normals_turn_with_the_node_transform_mirrors_included() {
    for node in [
        json!({"mesh": 0}),
        json!({"mesh": 0, "scale": [-1, 2, 0.5]}),
        json!({"mesh": 0, "rotation": [0.3826834, 0, 0, 0.9238795], "scale": [3, 1, -1]}),
    ] {
        let m = load_bytes(Format::Gltf, &cube_gltf(node.clone()), Path::new("c.gltf"))
            .unwrap()
            .mesh;
        assert!(m.signed_volume() > 0.0, "{node}");
        assert!(
            agreement(&m).iter().all(|&c| c > 0.3),
            "{node}: {:?}",
            agreement(&m)
        );
    }
}

#[test]
fn ply_vertex_normals_are_read() {
    let ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
               property float z\nproperty float nx\nproperty float ny\nproperty float nz\n\
               element face 1\nproperty list uchar int vertex_indices\nend_header\n\
               0 0 0 0 0 -1\n1 0 0 0 0 -1\n1 1 0 0 0 -1\n0 1 0 0 0 -1\n4 0 1 2 3\n";
    let m = load_bytes(Format::Ply, ply.as_bytes(), Path::new("q.ply"))
        .unwrap()
        .mesh;
    assert_eq!(m.triangles.len(), 2);
    assert!(
        agreement(&m).iter().all(|&c| c < -0.999),
        "{:?}",
        agreement(&m)
    );
    let plain = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                 property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
                 end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    let m = load_bytes(Format::Ply, plain.as_bytes(), Path::new("p.ply"))
        .unwrap()
        .mesh;
    assert!(m.faces.normals.is_empty());
}

#[test]
fn front3d_normals_are_kept_and_turned_with_each_placement() {
    // The shipped room: floor, walls and ceiling carry normals that agree with their
    // winding (they face into the room); the furniture OBJs carry none.
    let root = fixture("3dfront_mini");
    let job = SceneJob {
        json: root.join("3D-FRONT/ea3c673c-9ad3-5240-a86f-ef02dbac040d.json"),
        models: root.join("3D-FUTURE-model"),
        room: None,
        mesh_types: Vec::new(),
        strict: true,
        textures: None,
    };
    let mut h = <sha2::Sha256 as sha2::Digest>::new();
    let (m, _, _) = assemble(&job, &mut h).unwrap();
    let c = agreement(&m);
    assert!(c[..10].iter().all(|&x| x > 0.999), "{:?}", &c[..10]);
    assert!(m.faces.normals[10..].iter().all(|n| *n == [0.0; 3]));
    // A floor quad placed with a rotation and a mirroring scale: its normal turns with it.
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("models")).unwrap();
    let scene = json!({
        "mesh": [{
            "uid": "m0", "type": "Floor",
            "xyz": [0, 0, 0, 1, 0, 0, 1, 0, 1, 0, 0, 1],
            "normal": [0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0],
            "faces": [0, 2, 1, 0, 3, 2]
        }],
        "furniture": [],
        "scene": {"room": [{"instanceid": "r", "children": [
            {"ref": "m0", "pos": [1, 2, 3], "rot": [0.3826834, 0, 0, 0.9238795], "scale": [2, -1, 1]}
        ]}]}
    });
    let json_path = dir.path().join("s.json");
    std::fs::write(&json_path, serde_json::to_vec(&scene).unwrap()).unwrap();
    let job = SceneJob {
        json: json_path,
        models: dir.path().join("models"),
        room: None,
        mesh_types: Vec::new(),
        strict: true,
        textures: None,
    };
    let mut h = <sha2::Sha256 as sha2::Digest>::new();
    let (m, _, _) = assemble(&job, &mut h).unwrap();
    assert!(
        agreement(&m).iter().all(|&x| x > 0.999),
        "{:?}",
        agreement(&m)
    );
}
