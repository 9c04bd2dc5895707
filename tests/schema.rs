//! The schema files in schemas/ equal the code, and every column survives a Parquet round trip.

use gen_dataset::dataset::read;
use gen_dataset::dataset::schema;
use gen_dataset::dataset::write::{Layout, RankWriter, ShapeOutput, ShapeRecord, WriterOptions};
use gen_dataset::field::label::{Labels, Planes};
use std::path::Path;

/// Rows `r` of `l`.
fn rows(l: &Labels, r: std::ops::Range<usize>) -> Labels {
    Labels {
        i: l.i[r.clone()].to_vec(),
        j: l.j[r.clone()].to_vec(),
        k: l.k[r.clone()].to_vec(),
        level: l.level[r.clone()].to_vec(),
        label: l.label[r.clone()].to_vec(),
        sdf: l.sdf[r.clone()].to_vec(),
        surface: l.surface[r].to_vec(),
    }
}

#[test]
fn schema_files_match_the_code() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas");
    for (name, expected) in schema::golden_files() {
        let path = dir.join(name);
        if std::env::var_os("UPDATE_GOLDEN").is_some() {
            std::fs::write(&path, &expected).unwrap();
        }
        let found = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e} (run with UPDATE_GOLDEN=1 to create)",
                path.display()
            )
        });
        assert_eq!(
            found,
            expected,
            "{} differs from the code; if the change is intended, bump SCHEMA_VERSION, \
             rerun with UPDATE_GOLDEN=1 and document the columns in schemas/README.md",
            path.display()
        );
    }
    // Every column of the code is documented in the README.
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for schema in [schema::points_schema(true), schema::shapes_schema()] {
        for f in schema.fields() {
            assert!(
                readme.contains(&format!("`{}`", f.name())),
                "schemas/README.md does not document column `{}`",
                f.name()
            );
        }
    }
}

#[test]
fn every_column_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let layout = Layout::new(dir.path());
    let mut w = RankWriter::new(
        layout.clone(),
        WriterOptions {
            rank: 3,
            xyz: true,
            zstd_level: 3,
            shard_size: 1 << 30,
            metadata: vec![("k".into(), "v".into())],
            first_seq: 0,
            threads: 2,
        },
    )
    .unwrap();
    let labels = |n: usize, off: u16| Labels {
        i: (0..n as u16).map(|v| v + off).collect(),
        j: (0..n as u16).map(|v| v * 2).collect(),
        k: (0..n as u16).map(|v| 256 - v).collect(),
        level: (0..n).map(|v| (v % 9) as u8).collect(),
        label: (0..n).map(|v| (v % 3) as u8).collect(),
        sdf: (0..n)
            .map(|v| {
                if v % 3 == 2 {
                    f32::NAN
                } else {
                    v as f32 * 1e-3 - 0.01
                }
            })
            .collect(),
        surface: (0..n).map(|v| (v * 37 % 256) as u8).collect(),
    };
    let rec = |id: &str| ShapeRecord {
        shape_id: id.into(),
        source: format!("/data/{id}.obj"),
        dataset: "files".into(),
        category: Some("chair".into()),
        depth: 8,
        counts: [1, 2, 3],
        source_sha256: "ab".repeat(32),
        warnings: vec!["w1".into(), "w2".into()],
        ..Default::default()
    };
    let a = labels(20, 0);
    let b = labels(7, 100);
    w.write_shape(ShapeOutput {
        record: rec("a"),
        labels: a.clone().into(),
    })
    .unwrap();
    w.write_shape(ShapeOutput {
        record: rec("b"),
        // Two runs: the writer must join them into one row group, in order.
        labels: Planes::from_runs(vec![rows(&b, 0..3), Labels::default(), rows(&b, 3..7)]),
    })
    .unwrap();
    let shards = w.finish().unwrap();
    assert_eq!(shards.len(), 1);
    assert_eq!(shards[0].points, "points/part-00003-000.parquet");
    assert_eq!(shards[0].rows, 27);
    let points = dir.path().join(&shards[0].points);
    let meta = read::file_meta(&points).unwrap();
    assert_eq!(meta.row_groups, vec![20, 7], "one row group per shape");
    assert_eq!(meta.kv.get("k").map(String::as_str), Some("v"));
    assert_eq!(
        meta.kv.get(schema::keys::TABLE).map(String::as_str),
        Some("points")
    );
    for (rg, (id, want)) in [("a", &a), ("b", &b)].into_iter().enumerate() {
        let got = read::read_points(&points, rg).unwrap();
        assert_eq!(got.shape_id, id);
        assert_eq!(got.labels.i, want.i);
        assert_eq!(got.labels.j, want.j);
        assert_eq!(got.labels.k, want.k);
        assert_eq!(got.labels.level, want.level);
        assert_eq!(got.labels.label, want.label);
        assert_eq!(got.labels.surface, want.surface);
        for (x, y) in got.labels.sdf.iter().zip(&want.sdf) {
            assert!(x.to_bits() == y.to_bits(), "{x} vs {y}");
        }
        let xyz = got.xyz.expect("xyz columns");
        for (r, (x, z)) in xyz[0].iter().zip(&xyz[2]).enumerate() {
            assert_eq!(*x, (want.i[r] as f64 / 256.0 - 0.5) as f32);
            assert_eq!(*z, (want.k[r] as f64 / 256.0 - 0.5) as f32);
        }
    }
    let shapes = read::read_shapes(&dir.path().join(&shards[0].shapes)).unwrap();
    assert_eq!(shapes.len(), 2);
    assert_eq!(shapes[1].shape_id, "b");
    assert_eq!(shapes[1].row_group, 1);
    assert_eq!(shapes[1].points_shard, "points/part-00003-000.parquet");
    assert_eq!(shapes[0].counts, [1, 2, 3]);
    let (sha, bytes) = gen_dataset::dataset::manifest::hash_file(&points).unwrap();
    assert_eq!(sha, shards[0].points_sha256);
    assert_eq!(bytes, shards[0].points_bytes);
    // The shapes table keeps category and warnings.
    let batch = read::read_all(&dir.path().join(&shards[0].shapes))
        .unwrap()
        .unwrap();
    let cat = read::column::<arrow_array::StringArray>(&batch, "category", Path::new("s")).unwrap();
    assert_eq!(cat.value(0), "chair");
    let warn =
        read::column::<arrow_array::StringArray>(&batch, "warnings", Path::new("s")).unwrap();
    assert_eq!(warn.value(0), "w1\nw2");
    assert!(read::read_points(&points, 2).is_err());
}
