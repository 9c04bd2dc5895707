//! Dataset trees as downloaded, made from the fixtures: the layouts that `tests/fixtures` does not
//! hold as they are (ShapeNetCore v1, the official split CSV, Multi-Garment Net), and copies of
//! those it does.

use super::fixture;
use std::fs;
use std::path::Path;

/// The ShapeNetCore v2 fixture's shape ids (`SYNSET/ID`): a truck, a stool, a cabinet.
pub const SHAPENET_IDS: [&str; 3] = [
    "02958343/6dc915d2efaf5edd205c875d905de4c4",
    "03001627/e6a27ced53cf9d5a6823331d2d47471f",
    "02933112/f30570f134f9c9c6aa45633aeb6c7a34",
];

/// Copies the folder `from` into `to`, recursively.
pub fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &dest);
        } else {
            fs::copy(e.path(), dest).unwrap();
        }
    }
}

/// `root`: ShapeNetCore v2 as downloaded (`SYNSET/ID/models/model_normalized.obj`).
pub fn shapenet_v2(root: &Path) {
    copy_tree(&fixture("shapenet_v2"), root);
}

/// `root`: ShapeNetCore v1 as downloaded (`SYNSET/ID/model.obj`, `taxonomy.json`), with the
/// v2 fixture's meshes.
pub fn shapenet_v1(root: &Path) {
    for id in SHAPENET_IDS {
        let d = root.join(id);
        fs::create_dir_all(&d).unwrap();
        let models = fixture("shapenet_v2").join(id).join("models");
        fs::copy(models.join("model_normalized.obj"), d.join("model.obj")).unwrap();
    }
    fs::write(
        root.join("taxonomy.json"),
        r#"[{"synsetId": "03001627", "name": "chair,seat", "children": [], "numInstances": 1}]"#,
    )
    .unwrap();
}

/// `path`: the official split CSV (`id,synsetId,subSynsetId,modelId,split`, synsets without
/// their leading zero as ShapeNet writes them): the stool in `train`, the others in `test`.
pub fn shapenet_split_csv(path: &Path) {
    let mut csv = String::from("id,synsetId,subSynsetId,modelId,split\n");
    for (n, id) in SHAPENET_IDS.iter().enumerate() {
        let (synset, model) = id.split_once('/').unwrap();
        let synset = synset.trim_start_matches('0');
        let split = if synset == "3001627" { "train" } else { "test" };
        csv += &format!("{},{synset},{synset},{model},{split}\n", n + 1);
    }
    fs::create_dir_all(path.parent().unwrap()).unwrap();
    fs::write(path, csv).unwrap();
}

/// `root`: Multi-Garment Net as downloaded (one folder per subject with garment OBJs and the
/// registered body), with the MakeHuman garments of the fixtures.
pub fn mgn(root: &Path) {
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
}

/// `scenes` and `models`: 3D-FRONT scene JSON files and the 3D-FUTURE model folder.
pub fn front3d(scenes: &Path, models: &Path) {
    copy_tree(&fixture("3dfront_mini/3D-FRONT"), scenes);
    copy_tree(&fixture("3dfront_mini/3D-FUTURE-model"), models);
}
