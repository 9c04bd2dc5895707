//! Dataset layouts (ShapeNet v1/v2, MGN, 3D-FRONT) and the pipeline files, through the binary.

use crate::common;

use common::{assert_ok as ok, fixture, run, shape_rows as shapes};
use gen_dataset::dataset::read;
use gen_dataset::run::source::front3d::{SceneJob, assemble};
use std::fs;
use std::path::{Path, PathBuf};

/// (shape_id, category, dataset, warnings) of every shape.
fn table(out: &Path) -> Vec<(String, Option<String>, String, Option<String>)> {
    let mut rows = Vec::new();
    for f in common::shard_files(out, "shapes") {
        let b = read::read_all(&f).unwrap().unwrap();
        let s = |n: &str| {
            read::column::<arrow_array::StringArray>(&b, n, &f)
                .unwrap()
                .clone()
        };
        let (id, cat, ds, w) = (s("shape_id"), s("category"), s("dataset"), s("warnings"));
        use arrow_array::Array;
        for r in 0..b.num_rows() {
            rows.push((
                id.value(r).to_string(),
                (!cat.is_null(r)).then(|| cat.value(r).to_string()),
                ds.value(r).to_string(),
                (!w.is_null(r)).then(|| w.value(r).to_string()),
            ));
        }
    }
    rows
}

const TRUCK: &str = "02958343/6dc915d2efaf5edd205c875d905de4c4";
const STOOL: &str = "03001627/e6a27ced53cf9d5a6823331d2d47471f";
const CABINET: &str = "02933112/f30570f134f9c9c6aa45633aeb6c7a34";

#[test]
fn shapenet_v2_with_categories_and_the_pipeline_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let root = fixture("shapenet_v2");
    ok(&run(&[
        "--pipeline",
        "pipelines/shapenet.toml",
        "--input",
        root.to_str().unwrap(),
        "--depth",
        "4",
        "-o",
        out.to_str().unwrap(),
    ]));
    let t = table(&out);
    let ids: Vec<&str> = t.iter().map(|r| r.0.as_str()).collect();
    assert_eq!(ids, [CABINET, TRUCK, STOOL]);
    let cats: Vec<&str> = t.iter().map(|r| r.1.as_deref().unwrap()).collect();
    assert_eq!(cats, ["cabinet", "car", "chair"]);
    assert!(t.iter().all(|r| r.2 == "shapenet"));
    let rows = shapes(&out);
    assert!(
        rows[1]
            .source
            .ends_with("02958343/6dc915d2efaf5edd205c875d905de4c4/models/model_normalized.obj")
    );
    // Filters: a synset, an id list.
    let out2 = dir.path().join("o2");
    ok(&run(&[
        "--source",
        "shapenet",
        "-i",
        root.to_str().unwrap(),
        "--synset",
        "03001627",
        "-d",
        "3",
        "-o",
        out2.to_str().unwrap(),
    ]));
    assert_eq!(
        table(&out2).iter().map(|r| r.0.clone()).collect::<Vec<_>>(),
        [STOOL]
    );
    let ids_file = dir.path().join("ids.txt");
    fs::write(
        &ids_file,
        format!("# one per line\n{}\n", TRUCK.split('/').nth(1).unwrap()),
    )
    .unwrap();
    let out3 = dir.path().join("o3");
    ok(&run(&[
        "--source",
        "shapenet",
        "-i",
        root.to_str().unwrap(),
        "--ids",
        ids_file.to_str().unwrap(),
        "-d",
        "3",
        "-o",
        out3.to_str().unwrap(),
    ]));
    assert_eq!(
        table(&out3).iter().map(|r| r.0.clone()).collect::<Vec<_>>(),
        [TRUCK]
    );
}

#[test]
fn shapenet_v1_layout_taxonomy_and_split_csv() {
    let dir = tempfile::tempdir().unwrap();
    let v1 = dir.path().join("ShapeNetCore.v1");
    for id in [TRUCK, STOOL, CABINET] {
        let d = v1.join(id);
        fs::create_dir_all(&d).unwrap();
        fs::copy(
            fixture("shapenet_v2")
                .join(id)
                .join("models/model_normalized.obj"),
            d.join("model.obj"),
        )
        .unwrap();
    }
    fs::create_dir_all(v1.join("03001627/no_model_here")).unwrap();
    fs::write(
        v1.join("taxonomy.json"),
        r#"[{"synsetId": "03001627", "name": "chair,seat", "children": [], "numInstances": 1}]"#,
    )
    .unwrap();
    let csv = dir.path().join("all.csv");
    fs::write(
        &csv,
        format!(
            "id,synsetId,subSynsetId,modelId,split\n1,3001627,3001627,{},train\n2,2958343,2958343,{},test\n3,3001627,3001627,no_model_here,train\n",
            STOOL.split('/').nth(1).unwrap(),
            TRUCK.split('/').nth(1).unwrap()
        ),
    )
    .unwrap();
    let out = dir.path().join("o");
    let o = run(&[
        "--source",
        "shapenet",
        "-i",
        v1.to_str().unwrap(),
        "--ids",
        csv.to_str().unwrap(),
        "--split",
        "train",
        "-d",
        "3",
        "-o",
        out.to_str().unwrap(),
    ]);
    // The model folder without a model file is a failed shape, the others are written.
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let t = table(&out);
    assert_eq!(t.len(), 1);
    assert_eq!(t[0].0, STOOL);
    assert_eq!(
        t[0].1.as_deref(),
        Some("chair"),
        "taxonomy.json's first name"
    );
    let failures = fs::read_to_string(out.join("failures/00000.jsonl")).unwrap();
    assert!(
        failures.contains("no_model_here") && failures.contains("model.obj"),
        "{failures}"
    );
}

#[test]
fn mgn_garments_subjects_and_bodies() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("mgn");
    let g = |n: &str| fixture("garments/makehuman").join(n);
    for (subject, files) in [
        (
            "125611494277906",
            vec![
                ("TShirtNoCoat.obj", g("female_casualsuit01.obj")),
                ("Pants.obj", g("male_casualsuit04.obj")),
                ("smpl_registered.obj", fixture("topology/hemisphere.obj")),
            ],
        ),
        (
            "125611520103063",
            vec![
                ("ShirtNoCoat.obj", g("male_casualsuit04.obj")),
                ("registration.pkl", fixture("topology/disk.obj")),
            ],
        ),
    ] {
        let d = root.join(subject);
        fs::create_dir_all(&d).unwrap();
        for (name, src) in files {
            fs::copy(src, d.join(name)).unwrap();
        }
    }
    let r = root.to_str().unwrap();
    let out = dir.path().join("g");
    ok(&run(&[
        "--pipeline",
        "pipelines/mgn.toml",
        "-i",
        r,
        "-d",
        "4",
        "-o",
        out.to_str().unwrap(),
    ]));
    let t = table(&out);
    let got: Vec<(&str, &str)> = t
        .iter()
        .map(|x| (x.0.as_str(), x.1.as_deref().unwrap()))
        .collect();
    assert_eq!(
        got,
        [
            ("125611494277906/Pants", "Pants"),
            ("125611494277906/TShirtNoCoat", "TShirtNoCoat"),
            ("125611520103063/ShirtNoCoat", "ShirtNoCoat")
        ]
    );
    let out = dir.path().join("s");
    ok(&run(&[
        "--source",
        "mgn",
        "-i",
        r,
        "--unit",
        "subject",
        "--include-body",
        "-d",
        "4",
        "-o",
        out.to_str().unwrap(),
    ]));
    let rows = shapes(&out);
    assert_eq!(
        rows.iter().map(|x| x.shape_id.as_str()).collect::<Vec<_>>(),
        ["125611494277906", "125611520103063"]
    );
    assert_eq!(
        rows[0].source.matches(';').count(),
        2,
        "garments and body of one subject: {}",
        rows[0].source
    );
}

fn scene_job(models: PathBuf, json: PathBuf, room: Option<String>) -> SceneJob {
    SceneJob {
        json,
        models,
        room,
        mesh_types: Vec::new(),
        strict: false,
        textures: None,
    }
}

#[test]
fn front3d_assembly_equals_the_reference() {
    let base = fixture("3dfront_mini");
    let json = base.join("3D-FRONT/ea3c673c-9ad3-5240-a86f-ef02dbac040d.json");
    use sha2::Digest;
    let mut hash = sha2::Sha256::new();
    let (mesh, files, warnings) = assemble(
        &scene_job(base.join("3D-FUTURE-model"), json, None),
        &mut hash,
    )
    .unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(files.len(), 5, "the JSON and four models: {files:?}");
    let mut want = sha2::Sha256::new();
    for f in &files {
        want.update(std::fs::read(f).unwrap());
    }
    assert_eq!(
        hash.finalize(),
        want.finalize(),
        "the digest covers the listed files, in order"
    );
    let reference = gen_dataset::mesh::load::load_path(&base.join("assembled_reference.obj"))
        .unwrap()
        .mesh;
    let (a, b) = (mesh.bounds().unwrap(), reference.bounds().unwrap());
    for k in 0..3 {
        assert!(
            (a.0[k] - b.0[k]).abs() < 1e-4 && (a.1[k] - b.1[k]).abs() < 1e-4,
            "{a:?} vs {b:?}"
        );
    }
    // Same vertex sets within 1e-4 (each vertex has a partner in the other set).
    let key = |p: [f32; 3]| p.map(|c| (c as f64 / 1e-4).round() as i64);
    let grid = |m: &gen_dataset::mesh::Mesh| -> std::collections::HashSet<[i64; 3]> {
        m.positions.iter().map(|&p| key(p)).collect()
    };
    let (ga, gb) = (grid(&mesh), grid(&reference));
    let near = |g: &std::collections::HashSet<[i64; 3]>, k: [i64; 3]| {
        (-1..=1).any(|x| {
            (-1..=1).any(|y| (-1..=1).any(|z| g.contains(&[k[0] + x, k[1] + y, k[2] + z])))
        })
    };
    assert!(
        ga.iter().all(|&k| near(&gb, k)),
        "a vertex of the assembly is not in the reference"
    );
    assert!(
        gb.iter().all(|&k| near(&ga, k)),
        "a reference vertex is missing from the assembly"
    );
    assert_eq!(mesh.triangles.len(), reference.triangles.len());
}

#[test]
fn front3d_rooms_missing_models_and_the_pipeline_file() {
    let dir = tempfile::tempdir().unwrap();
    let base = fixture("3dfront_mini");
    // A copy of the scene with a second room (the same children), and a model folder
    // missing the footstool.
    let scenes = dir.path().join("3D-FRONT");
    fs::create_dir_all(&scenes).unwrap();
    let text = fs::read_to_string(base.join("3D-FRONT/ea3c673c-9ad3-5240-a86f-ef02dbac040d.json"))
        .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut room2 = v["scene"]["room"][0].clone();
    room2["instanceid"] = "Bedroom-2".into();
    room2["type"] = "Bedroom".into();
    v["scene"]["room"].as_array_mut().unwrap().push(room2);
    fs::write(scenes.join("two_rooms.json"), v.to_string()).unwrap();
    let models = dir.path().join("models");
    for e in fs::read_dir(base.join("3D-FUTURE-model")).unwrap() {
        let e = e.unwrap();
        if e.file_name() == "963815bf-a8a3-5256-9b68-e8cd8837cdc5" || !e.path().is_dir() {
            continue;
        }
        let d = models.join(e.file_name());
        fs::create_dir_all(&d).unwrap();
        fs::copy(e.path().join("raw_model.obj"), d.join("raw_model.obj")).unwrap();
    }
    let out = dir.path().join("rooms");
    ok(&run(&[
        "--pipeline",
        "pipelines/3d-front.toml",
        "-i",
        scenes.to_str().unwrap(),
        "--models",
        models.to_str().unwrap(),
        "--unit",
        "room",
        "-d",
        "5",
        "-o",
        out.to_str().unwrap(),
    ]));
    let t = table(&out);
    let got: Vec<(&str, &str)> = t
        .iter()
        .map(|x| (x.0.as_str(), x.1.as_deref().unwrap()))
        .collect();
    assert_eq!(
        got,
        [
            ("two_rooms/LivingRoom-1", "LivingRoom"),
            ("two_rooms/Bedroom-2", "Bedroom")
        ]
    );
    assert!(t.iter().all(|x| x.2 == "3d-front"));
    let w = t[0].3.as_deref().unwrap_or("");
    assert!(
        w.contains("963815bf-a8a3-5256-9b68-e8cd8837cdc5"),
        "missing model reported: {w:?}"
    );
    // Strict: the scenes fail instead.
    let out = dir.path().join("strict");
    let o = run(&[
        "--source",
        "3d-front",
        "-i",
        scenes.to_str().unwrap(),
        "--models",
        models.to_str().unwrap(),
        "--strict",
        "-d",
        "4",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let f = fs::read_to_string(out.join("failures/00000.jsonl")).unwrap();
    assert!(f.contains("963815bf") && f.contains("strict"), "{f}");
    // Missing --models is a usage error.
    let o = run(&[
        "--source",
        "3d-front",
        "-i",
        scenes.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--models"));
}

#[test]
fn demo_and_files_pipeline_files_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ok(&run(&[
        "--pipeline",
        "pipelines/demo.toml",
        "-d",
        "3",
        "-o",
        out.to_str().unwrap(),
    ]));
    assert_eq!(shapes(&out).len(), 7);
    let out = dir.path().join("files");
    let input = fixture("topology");
    ok(&run(&[
        "--pipeline",
        "pipelines/files.toml",
        "-i",
        input.to_str().unwrap(),
        "-d",
        "3",
        "-o",
        out.to_str().unwrap(),
    ]));
    assert_eq!(shapes(&out).len(), 5);
    // A key the source kind does not take is an error naming it.
    let o = run(&["--pipeline", "pipelines/demo.toml", "--models", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("models"));
    let o = run(&["--pipeline", "pipelines/demo.toml", "--textures", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("textures"));
}

/// `eval` on a 3D-FRONT dataset: results (Chamfer, F-score) per shape, read from eval.json.
fn eval_scene(out: &Path, extra: &[&str]) -> (bool, String, Vec<serde_json::Value>) {
    let mut args = vec!["eval", out.to_str().unwrap(), "--samples", "20000"];
    args.extend(extra);
    let o = run(&args);
    let results = fs::read(out.join("eval.json"))
        .ok()
        .and_then(|b| serde_json::from_slice::<Vec<serde_json::Value>>(&b).ok())
        .unwrap_or_default();
    (o.status.success(), common::text(&o), results)
}

#[test]
fn eval_rebuilds_3d_front_scenes_and_rooms_with_their_model_folder() {
    let dir = tempfile::tempdir().unwrap();
    // The dataset's own layout: 3D-FRONT/ and 3D-FUTURE-model/ side by side.
    let root = dir.path().join("data");
    common::layouts::copy_tree(&fixture("3dfront_mini"), &root);
    let (scenes, models) = (root.join("3D-FRONT"), root.join("3D-FUTURE-model"));
    let generate = |out: &Path, unit: &str| {
        ok(&run(&[
            "--source",
            "3d-front",
            "-i",
            scenes.to_str().unwrap(),
            "--models",
            models.to_str().unwrap(),
            "--unit",
            unit,
            "-d",
            "6",
            "-o",
            out.to_str().unwrap(),
        ]))
    };
    for unit in ["scene", "room"] {
        let out = dir.path().join(unit);
        generate(&out, unit);
        let (ok, text, results) = eval_scene(&out, &[]);
        assert!(ok, "{unit}: {text}");
        assert!(!results.is_empty(), "{unit}: {text}");
        for r in &results {
            let (c, f) = (
                r["chamfer_l2"].as_f64().unwrap(),
                r["fscore"].as_f64().unwrap(),
            );
            assert!(c < 1e-3 && f > 0.8, "{unit}: {r:#}");
        }
    }
    // Moved away from its models: eval says to give --models; with it, the same figures.
    let out = dir.path().join("scene");
    let (_, _, before) = eval_scene(&out, &[]);
    let moved = dir.path().join("moved");
    fs::create_dir_all(&moved).unwrap();
    fs::rename(&models, moved.join("models")).unwrap();
    fs::remove_file(out.join("eval.json")).unwrap();
    let (ok, text, _) = eval_scene(&out, &[]);
    assert!(!ok && text.contains("--models DIR"), "{text}");
    let m = moved.join("models");
    let (ok, text, after) = eval_scene(&out, &["--models", m.to_str().unwrap()]);
    assert!(ok, "{text}");
    assert_eq!(before[0]["chamfer_l2"], after[0]["chamfer_l2"]);
    // A model folder with other contents is reported as a changed source.
    let empty = dir.path().join("empty");
    fs::create_dir_all(&empty).unwrap();
    let (ok, text, _) = eval_scene(&out, &["--models", empty.to_str().unwrap()]);
    assert!(!ok && text.contains("has changed"), "{text}");
    // `--mesh-types` must match the run's: a floor-only rebuild is another mesh.
    let (ok, text, _) = eval_scene(
        &out,
        &["--models", m.to_str().unwrap(), "--mesh-types", "Floor"],
    );
    assert!(!ok && text.contains("differs"), "{text}");
}
