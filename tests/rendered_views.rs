//! Rendered views (`--views`): depth lands on the mesh, the silhouette holds what is seen,
//! materials and textures (OBJ+MTL, GLB) give the right colours at the right pixels, the
//! bytes do not depend on the thread count, and scenes' cameras stand in the room air.

use crate::common;

use common::{fixture, run, shape_rows, shard_files};
use gen_dataset::dataset::params::Params;
use gen_dataset::dataset::read::{ViewRows, read_views};
use gen_dataset::geometry::bvh::ClosestBvh;
use gen_dataset::run::rebuild;
use gen_dataset::views::DEPTH_SCALE;
use gen_dataset::views::encode::decode;
use glam::{DMat3, DVec3};
use std::path::Path;

fn ok(args: &[&str]) {
    let o = run(args);
    assert!(o.status.success(), "{}", common::text(&o));
}

/// Every shape's views: (shape row, its view rows).
fn views(out: &Path) -> Vec<(gen_dataset::dataset::read::ShapeRow, ViewRows)> {
    let files = shard_files(out, "views");
    shape_rows(out)
        .into_iter()
        .map(|row| {
            let file = files
                .iter()
                .find(|f| {
                    f.file_name().unwrap().to_str()
                        == Path::new(&row.points_shard)
                            .file_name()
                            .and_then(|n| n.to_str())
                })
                .unwrap_or(&files[0])
                .clone();
            let v = read_views(&file, row.row_group as usize).unwrap();
            (row, v)
        })
        .collect()
}

struct Cam {
    k: [f64; 9],
    r: DMat3,
    t: DVec3,
}

impl Cam {
    fn new(k: [f64; 9], rt: [f64; 12]) -> Cam {
        let r = DMat3::from_cols_array(&[
            rt[0], rt[4], rt[8], rt[1], rt[5], rt[9], rt[2], rt[6], rt[10],
        ]);
        Cam {
            k,
            r,
            t: DVec3::new(rt[3], rt[7], rt[11]),
        }
    }
    /// Pixel coordinates and depth of world point `x`.
    fn project(&self, x: DVec3) -> (f64, f64, f64) {
        let c = self.r * x + self.t;
        (
            self.k[0] * c.x / c.z + self.k[2],
            self.k[4] * c.y / c.z + self.k[5],
            c.z,
        )
    }
    fn centre(&self) -> DVec3 {
        -(self.r.transpose() * self.t)
    }
    fn unproject(&self, u: f64, v: f64, z: f64) -> DVec3 {
        let c = DVec3::new(
            (u - self.k[2]) / self.k[0] * z,
            (v - self.k[5]) / self.k[4] * z,
            z,
        );
        self.r.transpose() * (c - self.t)
    }
}

#[test]
fn depth_unprojects_onto_the_mesh_and_seen_surface_points_fall_inside_the_silhouette() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let spot = fixture("classic/spot_triangulated.obj");
    let blub = fixture("classic/blub_open.obj");
    ok(&[
        "-i",
        spot.to_str().unwrap(),
        "-i",
        blub.to_str().unwrap(),
        "-d",
        "5",
        "-o",
        out.to_str().unwrap(),
        "--views",
        "5",
        "--view-size",
        "96",
        "--view-maps",
        "rgb,depth,normal",
    ]);
    // `check` rebuilds each mesh and measures the same rule.
    let o = run(&["check", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", common::text(&o));
    let all = views(&out);
    assert_eq!(all.len(), 2);
    for (row, v) in all {
        let mesh = rebuild::rebuild(&row, &Params::default()).unwrap();
        let bvh = ClosestBvh::build(&mesh.positions, &mesh.triangles);
        let dist = |p: DVec3| {
            let (_, _, d2, _) = bvh.closest(p, &mesh.positions, &mesh.triangles).unwrap();
            d2.sqrt()
        };
        assert_eq!(v.view, (0..5).collect::<Vec<u32>>());
        for i in 0..5 {
            let cam = Cam::new(v.k[i], v.rt[i]);
            let depth = decode(v.depth[i].as_ref().unwrap()).unwrap();
            let image = decode(v.image[i].as_ref().unwrap()).unwrap();
            assert_eq!((image.width, image.height), (96, 96));
            let d = depth.u16s();
            let (mut seen, mut probed) = (0, 0);
            for (p, &raw) in d.iter().enumerate() {
                let (u, w) = ((p % 96) as f64, (p / 96) as f64);
                let alpha = image.data[p * 4 + 3];
                assert_eq!(
                    raw > 0,
                    alpha > 0,
                    "{}: view {i} pixel {p}: depth and alpha agree",
                    row.shape_id
                );
                if raw == 0 {
                    continue;
                }
                let z = raw as f64 / DEPTH_SCALE;
                let x = cam.unproject(u, w, z);
                let footprint = z / cam.k[0];
                assert!(
                    dist(x) <= 0.5 * footprint,
                    "{}: view {i} pixel ({u}, {w}): {:.2e} from the mesh",
                    row.shape_id,
                    dist(x)
                );
                probed += 1;
            }
            // Surface points (face centroids) that pass the depth test are in the silhouette.
            for t in &mesh.triangles {
                let c = t.iter().map(|&k| mesh.positions[k as usize]).sum::<DVec3>() / 3.0;
                let (u, w, z) = cam.project(c);
                let (pu, pw) = (u.round(), w.round());
                if !(0.0..96.0).contains(&pu) || !(0.0..96.0).contains(&pw) {
                    continue;
                }
                let p = pw as usize * 96 + pu as usize;
                let stored = d[p] as f64 / DEPTH_SCALE;
                let passes = d[p] == 0 || z <= stored + 2.0 * z / cam.k[0];
                if !passes {
                    continue;
                }
                seen += 1;
                // The point's pixel, or one next to it (a point within a pixel of the
                // outline may fall where the pixel centre's ray just misses), is covered.
                let covered = (-1i64..=1).any(|dy| {
                    (-1i64..=1).any(|dx| {
                        let (x, y) = (pu as i64 + dx, pw as i64 + dy);
                        (0..96).contains(&x)
                            && (0..96).contains(&y)
                            && image.data[(y * 96 + x) as usize * 4 + 3] > 0
                    })
                });
                assert!(
                    covered,
                    "{}: view {i}: a seen surface point at ({u:.1}, {w:.1}) is outside the silhouette",
                    row.shape_id
                );
            }
            assert!(
                probed > 100 && seen > 10,
                "{}: {probed} depth pixels, {seen} seen points",
                row.shape_id
            );
        }
    }
}

/// A 64x64 texture in four quadrants: red top left, green top right, blue bottom left,
/// white bottom right (RGB rows top to bottom, as images store them).
fn checker() -> Vec<u8> {
    let mut px = Vec::with_capacity(64 * 64 * 3);
    for y in 0..64 {
        for x in 0..64 {
            px.extend(match (x < 32, y < 32) {
                (true, true) => [255, 0, 0],
                (false, true) => [0, 255, 0],
                (true, false) => [0, 0, 255],
                (false, false) => [255, 255, 255],
            });
        }
    }
    px
}

/// RGB8 pixels `w` by `h` as a PNG file's bytes.
fn png_rgb(w: u32, h: u32, px: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(px).unwrap();
    out
}

/// The checker as a PNG.
fn checker_png() -> Vec<u8> {
    png_rgb(64, 64, &checker())
}

/// The checker as a JPEG (a fixture: the crates here decode JPEG, none encodes it).
fn checker_jpeg() -> Vec<u8> {
    std::fs::read(common::fixture("textures/checker.jpg")).unwrap()
}

/// The quad `[-1, 1]^2` at z = 0 with OBJ UVs (v up), facing +z, with `mtl` lines.
fn quad_obj(dir: &Path, name: &str, mtl: Option<&str>) -> std::path::PathBuf {
    let mut s = String::new();
    if let Some(m) = mtl {
        std::fs::write(dir.join(format!("{name}.mtl")), m).unwrap();
        s += &format!("mtllib {name}.mtl\nusemtl look\n");
    }
    s += "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
          f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";
    let p = dir.join(format!("{name}.obj"));
    std::fs::write(&p, s).unwrap();
    p
}

/// The same quad as a GLB whose texture is a PNG in its binary chunk (glTF UVs: v down).
fn quad_glb(dir: &Path, png: &[u8]) -> std::path::PathBuf {
    quad_glb_with(dir, png, "quad", "", None)
}

/// The quad as `NAME.glb`: `info` is added to its `baseColorTexture` object (e.g.
/// `,"texCoord":1`), `uv1` is a `TEXCOORD_1` set.
fn quad_glb_with(
    dir: &Path,
    png: &[u8],
    name: &str,
    info: &str,
    uv1: Option<[[f32; 2]; 4]>,
) -> std::path::PathBuf {
    let mut bin: Vec<u8> = Vec::new();
    for p in [
        [-1f32, -1.0, 0.0],
        [1.0, -1.0, 0.0],
        [1.0, 1.0, 0.0],
        [-1.0, 1.0, 0.0],
    ] {
        p.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for uv in [[0f32, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]] {
        uv.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend(i.to_le_bytes());
    }
    // TEXCOORD_1 (zeros without `uv1`) after the indices, 4-byte aligned.
    bin.extend([0u8; 4]);
    let uv1_at = bin.len();
    for uv in uv1.unwrap_or([[0.0; 2]; 4]) {
        uv.iter().for_each(|c| bin.extend(c.to_le_bytes()));
    }
    let image_at = bin.len();
    bin.extend(png);
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let attr1 = if uv1.is_some() {
        r#","TEXCOORD_1":3"#
    } else {
        ""
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1{attr1}}},"indices":2,"material":0}}]}}],
"materials":[{{"name":"look","pbrMetallicRoughness":{{"baseColorTexture":{{"index":0{info}}}}}}}],
"textures":[{{"source":0}}],"images":[{{"bufferView":4,"mimeType":"image/png"}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-1,-1,0],"max":[1,1,0]}},
{{"bufferView":1,"componentType":5126,"count":4,"type":"VEC2"}},{{"bufferView":2,"componentType":5123,"count":6,"type":"SCALAR"}},
{{"bufferView":3,"componentType":5126,"count":4,"type":"VEC2"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":32}},
{{"buffer":0,"byteOffset":80,"byteLength":12}},{{"buffer":0,"byteOffset":{uv1_at},"byteLength":32}},
{{"buffer":0,"byteOffset":{image_at},"byteLength":{}}}],
"buffers":[{{"byteLength":{}}}]}}"#,
        png.len(),
        bin.len()
    );
    let mut j = json.into_bytes();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend(((12 + 8 + j.len() + 8 + bin.len()) as u32).to_le_bytes());
    glb.extend((j.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&j);
    glb.extend((bin.len() as u32).to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend(&bin);
    let p = dir.join(format!("{name}.glb"));
    std::fs::write(&p, glb).unwrap();
    p
}

/// The one RGBA view of `mesh` seen head-on from +z: (width, pixels).
fn front_view(dir: &Path, mesh: &Path) -> (usize, Vec<u8>) {
    let out = dir.join(format!(
        "out-{}",
        mesh.file_name().unwrap().to_string_lossy()
    ));
    ok(&[
        "-i",
        mesh.to_str().unwrap(),
        "-d",
        "4",
        "-o",
        out.to_str().unwrap(),
        "--views",
        "1",
        "--view-ring",
        "--view-elevation",
        "0,0",
        "--view-azimuth",
        "0,0",
        "--view-size",
        "64",
        "--view-maps",
        "rgb",
        "--orient",
        "none",
    ]);
    let (_, v) = views(&out).remove(0);
    let img = decode(v.image[0].as_ref().unwrap()).unwrap();
    (img.width as usize, img.data)
}

/// The colour at the centre of each image quadrant (TL, TR, BL, BR).
fn quadrants(w: usize, px: &[u8]) -> [[u8; 4]; 4] {
    let at = |x: usize, y: usize| {
        let i = (y * w + x) * 4;
        [px[i], px[i + 1], px[i + 2], px[i + 3]]
    };
    let (a, b) = (w * 3 / 8 + 1, w * 5 / 8 - 1);
    [at(a, a), at(b, a), at(a, b), at(b, b)]
}

/// `c`'s channel `k` clearly dominates the others.
fn dominant(c: [u8; 4], k: usize) -> bool {
    (0..3).all(|i| i == k || c[k] as u32 > 3 * c[i] as u32 + 20)
}

#[test]
fn a_textured_quad_shows_its_texture_at_the_right_pixels_from_obj_mtl_png_jpeg_and_glb() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("checker.png"), checker_png()).unwrap();
    std::fs::write(d.join("checker.jpg"), checker_jpeg()).unwrap();
    let png = quad_obj(
        d,
        "png",
        Some("newmtl look\nKd 1 1 1\nmap_Kd checker.png\n"),
    );
    let jpg = quad_obj(
        d,
        "jpg",
        Some("newmtl look\nKd 1 1 1\nmap_Kd checker.jpg\n"),
    );
    let glb = quad_glb(d, &checker_png());
    for mesh in [png, jpg, glb] {
        let (w, px) = front_view(d, &mesh);
        let [tl, tr, bl, br] = quadrants(w, &px);
        let name = mesh.display();
        assert!(dominant(tl, 0), "{name}: top left {tl:?} is not red");
        assert!(dominant(tr, 1), "{name}: top right {tr:?} is not green");
        assert!(dominant(bl, 2), "{name}: bottom left {bl:?} is not blue");
        assert!(
            br[..3].iter().all(|&c| c > 180),
            "{name}: bottom right {br:?} is not white"
        );
        assert!(
            [tl, tr, bl, br].iter().all(|c| c[3] == 255),
            "{name}: the quad is opaque"
        );
        assert_eq!(&px[..4], &[0, 0, 0, 0], "{name}: the corner is background");
    }
    // Kd alone colours the quad; no material at all gives the neutral grey.
    let blue = quad_obj(d, "kd", Some("newmtl look\nKd 0 0 1\n"));
    let (w, px) = front_view(d, &blue);
    assert!(
        quadrants(w, &px).iter().all(|&c| dominant(c, 2)),
        "Kd 0 0 1 is blue"
    );
    let bare = quad_obj(d, "bare", None);
    let (w, px) = front_view(d, &bare);
    for c in quadrants(w, &px) {
        let grey = c[0].abs_diff(c[1]) <= 1 && c[1].abs_diff(c[2]) <= 1;
        assert!(
            grey && (190..=240).contains(&c[0]),
            "neutral grey, found {c:?}"
        );
    }
}

#[test]
fn views_are_the_same_bytes_at_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let spot = fixture("classic/spot_triangulated.obj");
    let garment = fixture("garments/makehuman/female_casualsuit01.obj");
    let mut files = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}"));
        ok(&[
            "-i",
            spot.to_str().unwrap(),
            "-i",
            garment.to_str().unwrap(),
            "-d",
            "5",
            "-o",
            out.to_str().unwrap(),
            "--views",
            "6",
            "--view-size",
            "64",
            "--view-maps",
            "rgb,depth,normal",
            "--view-supersample",
            "--threads",
            threads,
        ]);
        let f = shard_files(&out, "views");
        assert_eq!(f.len(), 1);
        files.push(std::fs::read(&f[0]).unwrap());
    }
    assert!(
        files[0] == files[1],
        "views/ differs between 1 and 2 threads"
    );
}

#[test]
fn a_garment_and_a_3d_front_room_render_and_the_room_cameras_stand_in_its_air() {
    let dir = tempfile::tempdir().unwrap();
    let garment = fixture("garments/makehuman/male_casualsuit04.obj");
    let out = dir.path().join("garment");
    ok(&[
        "-i",
        garment.to_str().unwrap(),
        "-d",
        "5",
        "-o",
        out.to_str().unwrap(),
        "--views",
        "3",
        "--view-size",
        "64",
    ]);
    let (_, v) = views(&out).remove(0);
    let img = decode(v.image[0].as_ref().unwrap()).unwrap();
    assert!(
        img.data.chunks(4).filter(|p| p[3] > 0).count() > 100,
        "the garment is seen"
    );

    let (scenes, models) = (dir.path().join("scenes"), dir.path().join("models"));
    common::layouts::front3d(&scenes, &models);
    let out = dir.path().join("room");
    ok(&[
        "--source",
        "3d-front",
        "-i",
        scenes.to_str().unwrap(),
        "--models",
        models.to_str().unwrap(),
        "-d",
        "5",
        "-o",
        out.to_str().unwrap(),
        "--views",
        "6",
        "--view-size",
        "64",
    ]);
    let o = run(&["check", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", common::text(&o));
    let json = std::fs::read_dir(&scenes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let job = gen_dataset::run::source::front3d::SceneJob {
        json,
        models: models.clone(),
        room: None,
        mesh_types: Vec::new(),
        strict: false,
        textures: None,
    };
    let mut hash = <sha2::Sha256 as sha2::Digest>::new();
    let (scene, _, _) = gen_dataset::run::source::front3d::assemble(&job, &mut hash).unwrap();
    let (scene, _) = gen_dataset::mesh::clean::clean(&scene).unwrap();
    let mesh = gen_dataset::mesh::normalise::normalise(&scene, &Default::default()).unwrap();
    let rows = views(&out);
    assert_eq!(rows.len(), 1);
    for (row, v) in rows {
        assert!(
            (mesh.transform.scale - row.scale).abs() < 1e-9,
            "the same frame"
        );
        let bvh = ClosestBvh::build(&mesh.positions, &mesh.triangles);
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for p in &mesh.positions {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        for i in 0..v.view.len() {
            let c = Cam::new(v.k[i], v.rt[i]).centre();
            let (_, _, d2, _) = bvh.closest(c, &mesh.positions, &mesh.triangles).unwrap();
            assert!(
                c.cmpgt(lo).all() && c.cmplt(hi).all(),
                "view {i}: camera {c} outside the room {lo}..{hi}"
            );
            assert!(
                d2.sqrt() > 0.01,
                "view {i}: camera {c} is {:.1e} from a surface",
                d2.sqrt()
            );
            let depth = decode(v.depth[i].as_ref().unwrap()).unwrap().u16s();
            let seen = depth.iter().filter(|&&z| z > 0).count();
            assert!(
                seen * 2 > depth.len(),
                "view {i}: the room fills most of the image ({seen} pixels)"
            );
        }
    }
}

/// The 3D-FRONT mini scene in `dir`, its floor material (`3000/0`) textured by the URL
/// `.../floorhash/texture.png` when `textured`; returns (scenes, models).
fn front_scene(dir: &Path, textured: bool) -> (std::path::PathBuf, std::path::PathBuf) {
    let (scenes, models) = (dir.join("scenes"), dir.join("models"));
    common::layouts::front3d(&scenes, &models);
    if textured {
        let json = std::fs::read_dir(&scenes)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let mut v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        for m in v["material"].as_array_mut().unwrap() {
            if m["uid"] == "3000/0" {
                m["texture"] = "https://example.com/tex/floorhash/texture.png".into();
            }
        }
        std::fs::write(&json, serde_json::to_vec(&v).unwrap()).unwrap();
    }
    (scenes, models)
}

/// Pixels of `out`'s views (RGBA) seen (alpha > 0) and "clearly red" or "warm" (r > g > b
/// with a margin), summed over all views.
fn room_colours(out: &Path) -> (usize, usize, usize) {
    let (_, v) = views(out).remove(0);
    let (mut seen, mut red, mut warm) = (0, 0, 0);
    for png in v.image.iter().flatten() {
        let img = decode(png).unwrap();
        for p in img.data.chunks(4).filter(|p| p[3] > 0) {
            seen += 1;
            red += usize::from(p[0] > 100 && p[1] < 40 && p[2] < 40);
            warm += usize::from(p[0] > p[1] + 3 && p[1] > p[2] + 3);
        }
    }
    (seen, red, warm)
}

#[test]
fn front3d_floors_and_walls_take_their_json_colours_and_textures() {
    let dir = tempfile::tempdir().unwrap();
    let (scenes, models) = front_scene(&dir.path().join("plain"), false);
    let job = |textures: Option<std::path::PathBuf>, scenes: &Path, models: &Path| {
        gen_dataset::run::source::front3d::SceneJob {
            json: std::fs::read_dir(scenes)
                .unwrap()
                .next()
                .unwrap()
                .unwrap()
                .path(),
            models: models.to_path_buf(),
            room: None,
            mesh_types: vec!["Floor".into()],
            strict: false,
            textures,
        }
    };
    let mut hash = <sha2::Sha256 as sha2::Digest>::new();
    let (floor, _, _) =
        gen_dataset::run::source::front3d::assemble(&job(None, &scenes, &models), &mut hash)
            .unwrap();
    let lin = gen_dataset::views::texture::srgb_to_linear;
    let want = [lin(210), lin(200), lin(190), 1.0];
    assert_eq!(floor.faces.material.len(), floor.triangles.len());
    let floor_faces = |m: &gen_dataset::mesh::Mesh| -> Vec<usize> {
        (0..m.triangles.len())
            .filter(|&f| m.faces.materials[m.faces.material[f] as usize].name == "Floor 3000/0")
            .collect()
    };
    let faces = floor_faces(&floor);
    assert!(!faces.is_empty(), "the floor has its own material");
    for &f in &faces {
        let mat = &floor.faces.materials[floor.faces.material[f] as usize];
        assert_eq!((mat.base_color, mat.texture.is_none()), (want, true));
        assert!(
            floor.faces.uvs[f].iter().any(|uv| *uv != [0.0, 0.0]),
            "uv read"
        );
    }

    let args = |scenes: &Path, models: &Path, out: &Path| {
        vec![
            "--source".to_string(),
            "3d-front".into(),
            "-i".into(),
            scenes.display().to_string(),
            "--models".into(),
            models.display().to_string(),
            "-d".into(),
            "4".into(),
            "-o".into(),
            out.display().to_string(),
            "--views".into(),
            "4".into(),
            "--view-size".into(),
            "48".into(),
        ]
    };
    let plain = dir.path().join("plain/out");
    let a = args(&scenes, &models, &plain);
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let (seen, red, warm) = room_colours(&plain);
    assert!(seen > 1000, "the room is seen ({seen} pixels)");
    assert_eq!(red, 0, "nothing is red without the texture");
    assert!(
        warm > 20,
        "the floor's warm colour (210, 200, 190) shows: {warm} pixels"
    );

    let (scenes, models) = front_scene(&dir.path().join("tex"), true);
    let textures = dir.path().join("tex/3D-FRONT-texture");
    std::fs::create_dir_all(textures.join("floorhash")).unwrap();
    std::fs::write(
        textures.join("floorhash/texture.png"),
        png_rgb(4, 4, &[230, 0, 0].repeat(16)),
    )
    .unwrap();
    let (floor, _, _) = gen_dataset::run::source::front3d::assemble(
        &job(Some(textures.clone()), &scenes, &models),
        &mut hash,
    )
    .unwrap();
    let f = floor_faces(&floor)[0];
    let mat = &floor.faces.materials[floor.faces.material[f] as usize];
    assert_eq!(
        mat.texture,
        Some(gen_dataset::mesh::TextureRef::File(
            textures.join("floorhash/texture.png")
        ))
    );
    let out = dir.path().join("tex/out");
    let mut a = args(&scenes, &models, &out);
    a.extend(["--textures".into(), textures.display().to_string()]);
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let (_, red, _) = room_colours(&out);
    assert!(red > 20, "the red floor texture shows: {red} pixels");

    // A texture named but missing: the colour is used and the shape records a warning.
    std::fs::remove_dir_all(textures.join("floorhash")).unwrap();
    let out = dir.path().join("tex/missing");
    let mut a = args(&scenes, &models, &out);
    a.extend(["--textures".into(), textures.display().to_string()]);
    ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let (_, red, warm) = room_colours(&out);
    assert_eq!(red, 0);
    assert!(warm > 20, "{warm}");
    let (_, _, warnings) = gen_dataset::run::source::front3d::assemble(
        &job(Some(textures.clone()), &scenes, &models),
        &mut hash,
    )
    .unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("floorhash") && w.contains("not found")),
        "{warnings:?}"
    );
}

#[test]
fn gltf_texture_transform_and_texcoord_1_choose_the_texels() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let png = checker_png();
    // (glb, expected quadrant colours TL, TR, BL, BR: 0 red, 1 green, 2 blue, 3 white)
    let mirror = r#","extensions":{"KHR_texture_transform":{"offset":[1,0],"scale":[-1,1]}}"#;
    // 90 degrees with offset (1, 0): u' = 1 - v, v' = u (the extension's GLSL matrices).
    let quarter =
        r#","extensions":{"KHR_texture_transform":{"offset":[1,0],"rotation":1.5707963267948966}}"#;
    let mirrored_uvs = [[1f32, 1.0], [0.0, 1.0], [0.0, 0.0], [1.0, 0.0]];
    let second_set = r#","extensions":{"KHR_texture_transform":{"texCoord":1}}"#;
    let cases = [
        (quad_glb_with(d, &png, "mirror", mirror, None), [1, 0, 3, 2]),
        (
            quad_glb_with(d, &png, "quarter", quarter, None),
            [1, 3, 0, 2],
        ),
        (
            quad_glb_with(d, &png, "uv1", r#","texCoord":1"#, Some(mirrored_uvs)),
            [1, 0, 3, 2],
        ),
        (
            quad_glb_with(d, &png, "uv1ext", second_set, Some(mirrored_uvs)),
            [1, 0, 3, 2],
        ),
        (
            quad_glb_with(d, &png, "uv0", "", Some(mirrored_uvs)),
            [0, 1, 2, 3],
        ),
    ];
    for (mesh, want) in cases {
        let (w, px) = front_view(d, &mesh);
        let got = quadrants(w, &px);
        for (q, (c, k)) in got.iter().zip(want).enumerate() {
            let is = if k == 3 {
                c[..3].iter().all(|&x| x > 180)
            } else {
                dominant(*c, k)
            };
            assert!(
                is,
                "{}: quadrant {q} is {c:?}, want colour {k}",
                mesh.display()
            );
        }
    }
    // A malformed transform is a warning and is not applied.
    let bad = r#","extensions":{"KHR_texture_transform":{"scale":"big"}}"#;
    let mesh = quad_glb_with(d, &png, "bad", bad, None);
    let loaded = gen_dataset::mesh::load::load_path(&mesh).unwrap();
    assert!(
        loaded
            .warnings
            .iter()
            .any(|w| w.contains("KHR_texture_transform scale")),
        "{:?}",
        loaded.warnings
    );
    let (w, px) = front_view(d, &mesh);
    let [tl, tr, bl, _] = quadrants(w, &px);
    assert!(dominant(tl, 0) && dominant(tr, 1) && dominant(bl, 2));
}

#[test]
fn preview_report_shows_a_few_stored_views_of_each_shape() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ds");
    ok(&[
        "-i",
        fixture("classic/spot_triangulated.obj").to_str().unwrap(),
        "-i",
        fixture("topology/disk.obj").to_str().unwrap(),
        "--depth",
        "5",
        "--views",
        "6",
        "--view-size",
        "32",
        "-o",
        out.to_str().unwrap(),
        "--progress",
        "quiet",
    ]);
    let pics = dir.path().join("report");
    let o = run(&[
        "preview",
        out.to_str().unwrap(),
        "--report",
        "-o",
        pics.to_str().unwrap(),
        "--size",
        "32",
        "--samples",
        "500",
    ]);
    assert!(o.status.success(), "{}", common::text(&o));
    let html = std::fs::read_to_string(pics.join("index.html")).unwrap();
    let stored = views(&out);
    assert_eq!(stored.len(), 2);
    let mut shown = std::collections::BTreeMap::new();
    for part in html.split("<img class=\"view\" src=\"").skip(1) {
        let target = &part[..part.find('"').unwrap()];
        let png = std::fs::read(pics.join(target)).unwrap();
        // The picture is a stored view's RGBA image, byte for byte.
        let (sub, file) = target.split_once('/').unwrap();
        let index: u32 = file
            .strip_prefix("view_")
            .and_then(|f| f.strip_suffix(".png"))
            .unwrap()
            .parse()
            .unwrap();
        let same = stored.iter().any(|(row, rows)| {
            sub.starts_with(row.shape_id.split('.').next().unwrap())
                && rows
                    .view
                    .iter()
                    .position(|&v| v == index)
                    .is_some_and(|r| rows.image[r].as_deref() == Some(&png[..]))
        });
        assert!(same, "{target} is not that shape's stored view {index}");
        *shown.entry(sub.to_string()).or_insert(0) += 1;
    }
    assert_eq!(shown.len(), 2, "both shapes show views: {shown:?}");
    assert!(
        shown.values().all(|&n| n == 4),
        "four of the six views of each shape: {shown:?}"
    );
}
