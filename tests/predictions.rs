//! Predictions back to meshes and scores (`mesh`/`eval --predictions`), and sources that
//! resolve from any folder or, moved, with `--sources` (issue 37).

use crate::common;

use arrow_array::{ArrayRef, Float32Array, RecordBatch, UInt8Array, UInt16Array};
use common::{run, run_in, text};
use gen_dataset::dataset::lookup;
use std::path::Path;
use std::sync::Arc;

/// Writes the labels of shape `id` of `out` (with `edit` applied) as a prediction file.
fn write_predictions(out: &Path, id: &str, path: &Path, edit: impl Fn(&mut Vec<u8>)) {
    let row = lookup::find_shape(out, id).unwrap();
    let l = lookup::read_shape_points(out, &row).unwrap().labels;
    let mut label = l.label.clone();
    edit(&mut label);
    let batch = RecordBatch::try_from_iter(vec![
        ("i", Arc::new(UInt16Array::from(l.i.clone())) as ArrayRef),
        ("j", Arc::new(UInt16Array::from(l.j.clone()))),
        ("k", Arc::new(UInt16Array::from(l.k.clone()))),
        ("label", Arc::new(UInt8Array::from(label))),
        ("sdf", Arc::new(Float32Array::from(l.sdf.clone()))),
    ])
    .unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(
        std::fs::File::create(path).unwrap(),
        batch.schema(),
        None,
    )
    .unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
}

fn demo(dir: &Path) -> std::path::PathBuf {
    let out = dir.join("demo");
    let o = run(&["run", "-o", out.to_str().unwrap(), "--depth", "6"]);
    assert!(o.status.success(), "{}", text(&o));
    out
}

fn mesh_bytes(out: &Path, id: &str, file: &Path, extra: &[&str]) -> Vec<u8> {
    let mut args = vec![
        "mesh",
        out.to_str().unwrap(),
        "--shape",
        id,
        "-o",
        file.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::read(file).unwrap()
}

#[test]
fn ground_truth_as_predictions_reproduces_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let out = demo(dir.path());
    for id in [
        "sphere",
        "spot.obj",
        "torus",
        "open_cylinder",
        "female_casualsuit01.obj",
    ] {
        let pred = dir.path().join("p.parquet");
        write_predictions(&out, id, &pred, |_| {});
        let p = pred.to_str().unwrap();
        for field in ["label", "sdf"] {
            let want = mesh_bytes(&out, id, &dir.path().join("a.obj"), &["--field", field]);
            let surface = mesh_bytes(
                &out,
                id,
                &dir.path().join("b.obj"),
                &["--field", field, "--predictions", p, "--cells", "surface"],
            );
            assert!(want == surface, "{id} {field}: --cells surface differs");
            let signed = mesh_bytes(
                &out,
                id,
                &dir.path().join("c.obj"),
                &["--field", field, "--predictions", p],
            );
            // The 3PSDF rule meshes every cell of eight signed, mixed corners: on a garment
            // a few empty finest leaves signed by their neighbours too.
            if id != "female_casualsuit01.obj" {
                assert!(want == signed, "{id} {field}: --cells signed differs");
            }
        }
    }
}

fn eval_json(out: &Path, id: &str, pred: Option<&Path>, dir: &Path) -> serde_json::Value {
    let json = dir.join("e.json");
    let mut args = vec![
        "eval".to_string(),
        out.display().to_string(),
        "--shape".into(),
        id.into(),
        "-o".into(),
        json.display().to_string(),
    ];
    if let Some(p) = pred {
        args.extend(["--predictions".into(), p.display().to_string()]);
    }
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = run(&a);
    assert!(o.status.success(), "{}", text(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    v[0].clone()
}

#[test]
fn swapped_labels_score_lower_than_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let out = demo(dir.path());
    for id in ["spot.obj", "open_cylinder"] {
        let truth = dir.path().join("t.parquet");
        write_predictions(&out, id, &truth, |_| {});
        let noisy = dir.path().join("n.parquet");
        // 3 % of the signed corners flipped, deterministically spread.
        write_predictions(&out, id, &noisy, |l| {
            let signed: Vec<usize> = (0..l.len()).filter(|&r| l[r] != 2).collect();
            for (n, &r) in signed.iter().enumerate() {
                if (n * 37) % 100 < 3 {
                    l[r] = 1 - l[r];
                }
            }
        });
        let t = eval_json(&out, id, Some(&truth), dir.path());
        let n = eval_json(&out, id, Some(&noisy), dir.path());
        let g = eval_json(&out, id, None, dir.path());
        let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap();
        assert!(f(&t, "fscore") >= 0.99, "{id}: truth {t}");
        assert!(f(&n, "fscore") < f(&t, "fscore"), "{id}: {n} vs {t}");
        assert!(
            f(&n, "chamfer_l2") > f(&t, "chamfer_l2"),
            "{id}: {n} vs {t}"
        );
        assert!(f(&t, "chamfer_l1") > 0.0 && f(&t, "chamfer_l1") < 0.01);
        // f_score@tau: the paper's threshold (1% of the diagonal) is `fscore` at the default tau.
        let at = t["f_score@tau"].as_array().unwrap();
        assert_eq!(at.len(), 4, "{t}");
        assert_eq!(at[2]["threshold"], "1% diagonal");
        assert_eq!(f(&at[2], "fscore"), f(&t, "fscore"));
        assert!(f(&at[0], "fscore") <= f(&at[3], "fscore"), "{t}");
        // The truth as predictions scores as the dataset's own labels.
        assert_eq!(f(&t, "fscore"), f(&g, "fscore"), "{id}");
        assert_eq!(f(&t, "chamfer_l2"), f(&g, "chamfer_l2"), "{id}");
    }
}

/// A dataset made from `--input meshes/` in `work/`, two shapes with per-shape tables.
fn relative_dataset(dir: &Path) -> std::path::PathBuf {
    let work = dir.join("work");
    std::fs::create_dir_all(work.join("meshes/sub")).unwrap();
    for (f, to) in [
        ("topology/hemisphere.obj", "meshes/hemisphere.obj"),
        ("topology/torus3_in.obj", "meshes/sub/torus.obj"),
    ] {
        std::fs::copy(common::fixture(f), work.join(to)).unwrap();
    }
    let o = run_in(
        &work,
        &[
            "run",
            "--input",
            "meshes/",
            "-o",
            "ds",
            "--depth",
            "5",
            "--surface-points",
            "500",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let rows = common::shape_rows(&work.join("ds"));
    assert!(
        rows.iter().all(|r| r.source.starts_with("meshes/")),
        "{rows:?}"
    );
    work.join("ds")
}

#[test]
fn relative_sources_resolve_from_another_folder() {
    let dir = tempfile::tempdir().unwrap();
    let ds = relative_dataset(dir.path());
    let elsewhere = dir.path().join("elsewhere");
    std::fs::create_dir_all(&elsewhere).unwrap();
    let d = ds.to_str().unwrap();
    let o = run_in(&elsewhere, &["eval", d, "--samples", "2000"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = run_in(&elsewhere, &["check", d]);
    assert!(o.status.success(), "{}", text(&o));
    let s = text(&o);
    assert!(!s.contains("could not be rebuilt"), "{s}");

    // The meshes move: every shape fails naming the paths tried, until --sources.
    let moved = dir.path().join("moved/meshes2");
    std::fs::create_dir_all(moved.parent().unwrap()).unwrap();
    std::fs::rename(dir.path().join("work/meshes"), &moved).unwrap();
    let o = run_in(&elsewhere, &["eval", d, "--samples", "2000"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let s = text(&o);
    assert!(
        s.contains("not found (tried ") && s.contains("work/meshes/hemisphere.obj"),
        "{s}"
    );
    let o = run_in(&elsewhere, &["check", d]);
    assert!(text(&o).contains("could not be rebuilt"), "{}", text(&o));
    let m = moved.to_str().unwrap();
    let o = run_in(
        &elsewhere,
        &["eval", d, "--samples", "2000", "--sources", m],
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = run_in(&elsewhere, &["check", d, "--sources", m]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(!text(&o).contains("could not be rebuilt"), "{}", text(&o));
}

#[test]
fn bad_prediction_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = demo(dir.path());
    let pred = dir.path().join("p.parquet");
    write_predictions(&out, "sphere", &pred, |l| l[0] = 7);
    let o = run(&[
        "mesh",
        out.to_str().unwrap(),
        "--shape",
        "sphere",
        "--predictions",
        pred.to_str().unwrap(),
        "-o",
        dir.path().join("x.obj").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let s = text(&o);
    assert!(
        s.contains("p.parquet: predictions row 0: label 7 is not 0, 1 or 2"),
        "{s}"
    );
}
