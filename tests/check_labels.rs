//! `gen-dataset check` labels a sample of each shape's signed rows again on the rebuilt mesh
//! (label semantics 3, the solids' tie rule included): a box flush on a floor checks clean,
//! the same rows under the old tie rule or with two labels swapped do not, and the sample is
//! bounded per shape.

use crate::common;

use arrow_array::{Float32Array, RecordBatch, UInt8Array};
use common::{run as bin, text};
use gen_dataset::dataset::check_mesh::{LabelSample, picks};
use gen_dataset::dataset::read::read_shapes;
use gen_dataset::field::label::{INSIDE, Labels, NULL, OUTSIDE};
use gen_dataset::geometry::{box_corner, box_triangles};
use gen_dataset::mesh::load::load_path;
use glam::DVec3;
use std::path::{Path, PathBuf};
use std::sync::Arc;

const DEPTH: u8 = 6;

/// A floor (an open square sheet, two faces, facing up) with a closed box standing on it,
/// its bottom exactly in the floor plane: the corners just above the floor inside the box
/// tie between the floor and the box's bottom.
fn room(dir: &Path) -> PathBuf {
    let mut p: Vec<DVec3> = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
        .iter()
        .map(|&[x, z]| DVec3::new(x, 0.0, z))
        .collect();
    let mut t: Vec<[u32; 3]> = vec![[0, 2, 1], [0, 3, 2]];
    let (lo, hi) = (DVec3::new(-0.25, 0.0, -0.375), DVec3::new(0.375, 0.5, 0.25));
    p.extend((0..8).map(|v| box_corner(v, lo, hi)));
    t.extend(box_triangles().map(|tri| tri.map(|v| 4 + v)));
    let path = dir.join("room.obj");
    common::write_obj(&path, &p, &t);
    path
}

/// Labels `room.obj` at DEPTH into `dir/ds`.
fn dataset(dir: &Path) -> PathBuf {
    let out = dir.join("ds");
    let o = bin(&[
        "-i",
        room(dir).to_str().unwrap(),
        "--depth",
        &DEPTH.to_string(),
        "-o",
        out.to_str().unwrap(),
        "--progress",
        "quiet",
    ]);
    common::assert_ok(&o);
    out
}

use common::check_json as check;

fn points(out: &Path) -> PathBuf {
    out.join("points/part-00000-000.parquet")
}

/// A copy of dataset `out` at `to` without its manifest (whose checksums an edit breaks).
fn copy(out: &Path, to: &Path) -> PathBuf {
    let o = std::process::Command::new("cp")
        .args(["-r", out.to_str().unwrap(), to.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success());
    std::fs::remove_file(to.join("manifest.json")).unwrap();
    to.to_path_buf()
}

/// `batch` with its label and sdf columns replaced.
fn with_labels(batch: RecordBatch, label: Vec<u8>, sdf: Vec<f32>) -> RecordBatch {
    let schema = batch.schema();
    let mut cols = batch.columns().to_vec();
    cols[schema.index_of("label").unwrap()] = Arc::new(UInt8Array::from(label));
    cols[schema.index_of("sdf").unwrap()] = Arc::new(Float32Array::from(sdf));
    RecordBatch::try_new(schema, cols).unwrap()
}

/// The room's rows as the library labels them: with the solids (the run's rule) and
/// without (label semantics 2: every tie to the lowest index).
fn both_rules(dir: &Path) -> (Labels, Labels) {
    let mesh = load_path(&dir.join("room.obj")).unwrap().mesh;
    let l = common::label_at(&mesh, DEPTH);
    let old = common::labels_without_solids(&l);
    (l.labels, old)
}

#[test]
fn a_box_on_a_floor_checks_clean_and_the_old_tie_rule_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let (new, old) = both_rules(dir.path());
    let stored = gen_dataset::dataset::read::Shard::open(&points(&out))
        .unwrap()
        .points(0)
        .unwrap()
        .labels;
    assert_eq!(
        (stored.label.clone(), stored.sdf.len()),
        (new.label.clone(), new.len())
    );
    // The room has ties the rule decides: rows inside the box above the floor.
    let changed: Vec<usize> = (0..new.len())
        .filter(|&r| new.label[r] != old.label[r])
        .collect();
    assert!(changed.len() > 50, "{} rows at ties", changed.len());
    assert!(changed.iter().all(|&r| new.label[r] == INSIDE));
    let signed = new.counts()[0] + new.counts()[1];
    assert!(signed > 4096, "{signed} signed rows");

    // Clean, with the default sample (4096 rows) and with every signed row.
    let (code, kinds, v) = check(&out, &[]);
    assert_eq!((code, kinds.len()), (0, 0), "{v:#}");
    assert_eq!(v["relabelled"], 4096);
    let (code, kinds, v) = check(&out, &["--labels", "all"]);
    assert_eq!((code, kinds.len()), (0, 0), "{v:#}");
    assert_eq!(v["relabelled"].as_u64(), Some(signed));

    // The same rows under the old tie rule: found by the default sample.
    let semantics2 = copy(&out, &dir.path().join("semantics2"));
    common::rewrite_parquet(&points(&semantics2), |_, b| {
        with_labels(b, old.label.clone(), old.sdf.clone())
    });
    let (code, kinds, v) = check(&semantics2, &[]);
    assert_eq!(code, 1);
    assert!(kinds.contains(&"mesh_label".to_string()), "{v:#}");
    let p = v["problems"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["kind"] == "mesh_label")
        .unwrap();
    assert_eq!(p["shape"], "room.obj", "{p:#}");
    let msg = p["message"].as_str().unwrap();
    assert!(
        msg.contains("label 1 sdf") && msg.contains("the rebuilt mesh gives label 0 sdf -"),
        "{msg}"
    );
}

#[test]
fn two_swapped_labels_are_named_and_the_sample_is_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let labels = gen_dataset::dataset::read::Shard::open(&points(&out))
        .unwrap()
        .points(0)
        .unwrap()
        .labels;
    let signed: Vec<usize> = (0..labels.len())
        .filter(|&r| labels.label[r] != NULL)
        .collect();
    let sampled: Vec<usize> = picks(signed.len(), LabelSample::DEFAULT)
        .into_iter()
        .map(|s| signed[s])
        .collect();
    // One inside and one outside row of the sample change sides (distances negated), so
    // the counts per label stay and every row rule still holds.
    let first = |l: u8| *sampled.iter().find(|&&r| labels.label[r] == l).unwrap();
    let (a, b) = (first(INSIDE), first(OUTSIDE));
    let flipped = copy(&out, &dir.path().join("flipped"));
    let (mut label, mut sdf) = (labels.label.clone(), labels.sdf.clone());
    for r in [a, b] {
        label[r] = 1 - label[r];
        sdf[r] = -sdf[r];
    }
    common::rewrite_parquet(&points(&flipped), |_, batch| {
        with_labels(batch, label.clone(), sdf.clone())
    });
    let (code, kinds, v) = check(&flipped, &[]);
    assert_eq!((code, kinds), (1, vec!["mesh_label".to_string()]), "{v:#}");
    let msg = v["problems"][0]["message"].as_str().unwrap();
    let r = a.min(b);
    let at = format!(
        "row {r} at ({}, {}, {}): label {} sdf {}",
        labels.i[r], labels.j[r], labels.k[r], label[r], sdf[r]
    );
    assert!(
        msg.starts_with("2 times; first: ") && msg.contains(&at),
        "{msg}\n{at}"
    );
    assert!(
        msg.contains(&format!("the rebuilt mesh gives label {}", labels.label[r])),
        "{msg}"
    );

    // Bounded per shape: what --labels says, none by the rows only (then a swap is missed).
    let (code, _, v) = check(&out, &["--labels", "10"]);
    assert_eq!((code, v["relabelled"].as_u64()), (0, Some(10)), "{v:#}");
    let (code, kinds, v) = check(&flipped, &["--rows-only"]);
    assert_eq!(
        (code, kinds.len(), v["relabelled"].as_u64()),
        (0, 0, Some(0)),
        "{v:#}"
    );
    let o = bin(&["check", out.to_str().unwrap(), "--labels", "some"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("neither a count of rows nor all"),
        "{}",
        text(&o)
    );
    let rows = read_shapes(&out.join("shapes/part-00000-000.parquet")).unwrap();
    assert_eq!(rows.len(), 1);
}
