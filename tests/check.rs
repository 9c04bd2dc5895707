//! `gen-dataset check` on a clean dataset and on datasets broken one way each.

use crate::common;

use arrow_array::{ArrayRef, Float32Array, RecordBatch, UInt8Array, UInt16Array};
use common::run as bin;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A small two-shape dataset at depth 5 (finalised, with a manifest).
fn dataset(dir: &Path) -> PathBuf {
    common::spot_and(dir, "topology/hemisphere.obj", 5)
}

/// Runs `check --json`, asserts it found exactly one problem, of `kind` (exit 1), and
/// returns the report.
fn only_problem(out: &Path, kind: &str) -> Value {
    let (code, kinds, v) = check(out);
    assert_eq!(code, 1);
    assert_eq!(kinds, vec![kind.to_string()], "{v:#}");
    v
}

/// The message of the first problem of a `check --json` report.
fn first_message(v: &Value) -> &str {
    v["problems"][0]["message"].as_str().unwrap()
}

/// Runs `check --json`; returns the exit code and the problem kinds.
fn check(out: &Path) -> (i32, Vec<String>, Value) {
    common::check_json(out, &[])
}

fn points_file(out: &Path) -> PathBuf {
    out.join("points/part-00000-000.parquet")
}

/// Rewrites a points shard keeping its metadata and row groups, after `edit` changes
/// the batch of each row group.
fn rewrite(path: &Path, edit: impl Fn(usize, RecordBatch) -> RecordBatch) {
    let f = fs::File::open(path).unwrap();
    let b = ParquetRecordBatchReaderBuilder::try_new(f).unwrap();
    let kv: Vec<KeyValue> = b
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .cloned()
        .unwrap_or_default();
    let groups = b.metadata().num_row_groups();
    let schema = b.schema().clone();
    let mut batches = Vec::new();
    for rg in 0..groups {
        let f = fs::File::open(path).unwrap();
        let r = ParquetRecordBatchReaderBuilder::try_new(f)
            .unwrap()
            .with_row_groups(vec![rg])
            .with_batch_size(1 << 30)
            .build()
            .unwrap();
        let parts: Vec<RecordBatch> = r.map(|x| x.unwrap()).collect();
        batches.push(arrow_select::concat::concat_batches(&schema, &parts).unwrap());
    }
    let props = WriterProperties::builder()
        .set_key_value_metadata(Some(kv))
        .build();
    let mut w = ArrowWriter::try_new(fs::File::create(path).unwrap(), schema, Some(props)).unwrap();
    for (rg, batch) in batches.into_iter().enumerate() {
        w.write(&edit(rg, batch)).unwrap();
        w.flush().unwrap();
    }
    w.close().unwrap();
}

/// `batch` with column `name` replaced by `col`.
fn with_column(batch: RecordBatch, name: &str, col: ArrayRef) -> RecordBatch {
    let idx = batch.schema().index_of(name).unwrap();
    let mut cols: Vec<ArrayRef> = batch.columns().to_vec();
    cols[idx] = col;
    RecordBatch::try_new(batch.schema(), cols).unwrap()
}

fn u8s(batch: &RecordBatch, name: &str) -> Vec<u8> {
    let c = batch.column_by_name(name).unwrap();
    let a = c.as_any().downcast_ref::<UInt8Array>().unwrap();
    a.values().to_vec()
}

/// The first null row of a batch.
fn first_null(batch: &RecordBatch) -> usize {
    u8s(batch, "label").iter().position(|&l| l == 2).unwrap()
}

#[test]
fn clean_dataset_passes_with_and_without_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let (code, kinds, v) = check(&out);
    assert_eq!((code, kinds.len()), (0, 0), "{v:#}");
    assert_eq!(v["manifest"], true);
    assert_eq!(v["shapes"], 2);
    assert!(v["rows"].as_u64().unwrap() > 1000);
    // Human output names the result.
    let o = bin(&["check", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("clean"));
    fs::remove_file(out.join("manifest.json")).unwrap();
    let (code, kinds, v) = check(&out);
    assert_eq!((code, kinds.len()), (0, 0), "{v:#}");
    assert_eq!(v["manifest"], false);
    assert!(!v["notes"].as_array().unwrap().is_empty());
}

#[test]
fn truncated_shard_is_unreadable() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let p = points_file(&out);
    let bytes = fs::read(&p).unwrap();
    fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let (code, kinds, v) = check(&out);
    assert_eq!(code, 1);
    assert!(kinds.contains(&"unreadable".into()), "{v:#}");
    assert!(kinds.contains(&"checksum".into()), "{v:#}");
    // The readable list names the file.
    let o = bin(&["check", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("[unreadable] points/part-00000-000.parquet"),
        "{text}"
    );
}

#[test]
fn checksum_mismatch_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    // Same rows and metadata, written again (other encoding, so other bytes).
    rewrite(&points_file(&out), |_, b| b);
    only_problem(&out, "checksum");
}

#[test]
fn wrong_row_count_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let mpath = out.join("manifest.json");
    let mut m: Value = serde_json::from_str(&fs::read_to_string(&mpath).unwrap()).unwrap();
    let rows = m["shards"][0]["rows"].as_u64().unwrap();
    m["shards"][0]["rows"] = (rows + 1).into();
    fs::write(&mpath, serde_json::to_string(&m).unwrap()).unwrap();
    only_problem(&out, "row_count");
}

#[test]
fn older_label_semantics_say_to_regenerate() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let mpath = out.join("manifest.json");
    let mut m: Value = serde_json::from_str(&fs::read_to_string(&mpath).unwrap()).unwrap();
    m["label_semantics"] = "2".into();
    fs::write(&mpath, serde_json::to_string(&m).unwrap()).unwrap();
    let v = only_problem(&out, "version");
    let msg = first_message(&v);
    assert!(
        msg.contains("older than 3") && msg.contains("semantics 3") && msg.contains("regenerate"),
        "{msg}"
    );
    m["label_semantics"] = "4".into();
    fs::write(&mpath, serde_json::to_string(&m).unwrap()).unwrap();
    let v = only_problem(&out, "version");
    assert!(first_message(&v).contains("newer"), "{v:#}");
}

#[test]
fn shape_twice_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    fs::remove_file(out.join("manifest.json")).unwrap();
    for t in ["points", "shapes"] {
        fs::copy(
            out.join(format!("{t}/part-00000-000.parquet")),
            out.join(format!("{t}/part-00000-001.parquet")),
        )
        .unwrap();
    }
    let (code, kinds, v) = check(&out);
    assert_eq!(code, 1);
    assert!(kinds.contains(&"duplicate_shape".into()), "{v:#}");
    assert_eq!(
        kinds.iter().filter(|k| *k == "duplicate_shape").count(),
        2,
        "both shapes are listed: {v:#}"
    );
}

#[test]
fn missing_rank_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    fs::remove_file(out.join("manifest.json")).unwrap();
    let cpath = out.join("completions/00000");
    let mut c: Value = serde_json::from_str(&fs::read_to_string(&cpath).unwrap()).unwrap();
    c["world"] = 2.into();
    fs::write(&cpath, serde_json::to_string(&c).unwrap()).unwrap();
    let v = only_problem(&out, "missing_rank");
    assert!(first_message(&v).contains("rank 1 of 2"), "{v:#}");
}

#[test]
fn label_3_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    fs::remove_file(out.join("manifest.json")).unwrap();
    rewrite(&points_file(&out), |rg, b| {
        if rg != 1 {
            return b;
        }
        let mut l = u8s(&b, "label");
        let r = first_null(&b);
        l[r] = 3;
        with_column(b, "label", Arc::new(UInt8Array::from(l)))
    });
    let (code, kinds, v) = check(&out);
    assert_eq!(code, 1);
    assert!(kinds.contains(&"label".into()), "{v:#}");
    let p = &v["problems"].as_array().unwrap()[0];
    assert!(p["shape"].as_str().is_some(), "{v:#}");
}

#[test]
fn null_row_with_finite_sdf_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    fs::remove_file(out.join("manifest.json")).unwrap();
    rewrite(&points_file(&out), |rg, b| {
        if rg != 0 {
            return b;
        }
        let r = first_null(&b);
        let c = b.column_by_name("sdf").unwrap();
        let mut s = c
            .as_any()
            .downcast_ref::<Float32Array>()
            .unwrap()
            .values()
            .to_vec();
        s[r] = 0.25;
        with_column(b, "sdf", Arc::new(Float32Array::from(s)))
    });
    let v = only_problem(&out, "sdf");
    assert!(first_message(&v).contains("null but has sdf 0.25"), "{v:#}");
}

#[test]
fn lattice_point_out_of_range_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    fs::remove_file(out.join("manifest.json")).unwrap();
    rewrite(&points_file(&out), |rg, b| {
        if rg != 0 {
            return b;
        }
        // The last row (largest k) moved past 2^5 keeps the (k, j, i) order.
        let c = b.column_by_name("k").unwrap();
        let mut k = c
            .as_any()
            .downcast_ref::<UInt16Array>()
            .unwrap()
            .values()
            .to_vec();
        let last = k.len() - 1;
        assert_eq!(k[last], 32);
        k[last] = 40;
        with_column(b, "k", Arc::new(UInt16Array::from(k)))
    });
    only_problem(&out, "range");
}

#[test]
fn surface_bit_off_a_cell_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    fs::remove_file(out.join("manifest.json")).unwrap();
    rewrite(&points_file(&out), |rg, b| {
        if rg != 0 {
            return b;
        }
        let mut s = u8s(&b, "surface");
        let r = s.iter().position(|&m| m & 1 != 0).unwrap();
        s[r] &= !1;
        with_column(b, "surface", Arc::new(UInt8Array::from(s)))
    });
    let (code, kinds, v) = check(&out);
    assert_eq!(code, 1);
    assert!(kinds.contains(&"surface".into()), "{v:#}");
}

#[test]
fn not_a_dataset_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let o = bin(&["check", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a gen-dataset output"));
}
