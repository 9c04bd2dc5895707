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
    for schema in [
        schema::points_schema(true),
        schema::shapes_schema(),
        schema::surface_schema(),
        schema::samples_schema(),
    ] {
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
            tables: Vec::new(),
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
        tables: Vec::new(),
    })
    .unwrap();
    w.write_shape(ShapeOutput {
        record: rec("b"),
        // Two runs: the writer must join them into one row group, in order.
        labels: Planes::from_runs(vec![rows(&b, 0..3), Labels::default(), rows(&b, 3..7)]).into(),
        tables: Vec::new(),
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

#[test]
fn per_shape_tables_round_trip_with_their_shard() {
    use gen_dataset::dataset::write::tables;
    use gen_dataset::field::samples::{SampleSet, SurfaceSet};
    let dir = tempfile::tempdir().unwrap();
    let layout = Layout::new(dir.path());
    let mut w = RankWriter::new(
        layout.clone(),
        WriterOptions {
            rank: 1,
            xyz: false,
            zstd_level: 3,
            shard_size: 1 << 30,
            metadata: vec![("k".into(), "v".into())],
            first_seq: 4,
            threads: 2,
            tables: vec![tables::surface_table(), tables::samples_table()],
        },
    )
    .unwrap();
    let surface = |n: u32| SurfaceSet {
        set: n,
        points: (0..n).map(|i| [i as f32, -(i as f32), 0.5]).collect(),
        normals: (0..n).map(|_| [0.0, 0.6, 0.8]).collect(),
        faces: (0..n).map(|i| i * 3).collect(),
    };
    let samples = |name: &str, n: usize, sigma: bool, occ: bool| SampleSet {
        set: name.into(),
        points: (0..n).map(|i| [i as f32 * 0.01, 0.0, -0.1]).collect(),
        sigma: sigma.then(|| vec![0.02; n]),
        label: (0..n).map(|i| (i % 3) as u8).collect(),
        sdf: (0..n)
            .map(|i| {
                if i % 3 == 2 {
                    f32::NAN
                } else {
                    0.001 * i as f32
                }
            })
            .collect(),
        udf: (0..n).map(|i| 0.001 * i as f32).collect(),
        occupancy: occ.then(|| (0..n).map(|i| (i % 2) as u8).collect()),
    };
    let a_surface = vec![surface(3), surface(5)];
    let a_samples = vec![
        samples("near-surface:4:0.02", 4, true, true),
        samples("uniform:2", 8, false, true),
    ];
    // Shape b has an open mesh (no occupancy) and no rows at all in one table.
    let b_samples = vec![samples("uniform:2", 8, false, false)];
    let lab = Labels {
        i: vec![0],
        j: vec![0],
        k: vec![0],
        level: vec![0],
        label: vec![2],
        sdf: vec![f32::NAN],
        surface: vec![0],
    };
    let rec = |id: &str| ShapeRecord {
        shape_id: id.into(),
        depth: 1,
        counts: [0, 0, 1],
        ..Default::default()
    };
    for (id, surf, samp) in [
        ("a", a_surface.clone(), a_samples.clone()),
        ("b", vec![], b_samples.clone()),
    ] {
        w.write_shape(ShapeOutput {
            record: rec(id),
            labels: lab.clone().into(),
            tables: vec![
                tables::surface_rows(id, &surf).unwrap(),
                tables::samples_rows(id, &samp).unwrap(),
            ],
        })
        .unwrap();
    }
    // A shape without the rows of a table the run writes is refused.
    let missing = w.write_shape(ShapeOutput {
        record: rec("c"),
        labels: lab.clone().into(),
        tables: Vec::new(),
    });
    assert!(
        missing
            .unwrap_err()
            .to_string()
            .contains("no rows for table surface")
    );
    let shards = w.finish().unwrap();
    let t = &shards[0].tables;
    assert_eq!(
        t.iter()
            .map(|f| (f.table.as_str(), f.file.as_str(), f.rows))
            .collect::<Vec<_>>(),
        [
            ("surface", "surface/part-00001-004.parquet", 8),
            ("samples", "samples/part-00001-004.parquet", 20)
        ]
    );
    for f in t {
        let path = dir.path().join(&f.file);
        let meta = read::file_meta(&path).unwrap();
        assert_eq!(
            meta.row_groups.len(),
            2,
            "{}: one row group per shape written",
            f.file
        );
        assert_eq!(meta.kv.get(schema::keys::TABLE), Some(&f.table));
        assert_eq!(meta.kv.get("k").map(String::as_str), Some("v"));
        let (sha, bytes) = gen_dataset::dataset::manifest::hash_file(&path).unwrap();
        assert_eq!((sha, bytes), (f.sha256.clone(), f.bytes));
    }
    let s = read::read_surface(&dir.path().join(&t[0].file), 0).unwrap();
    assert_eq!(s.set, [3, 3, 3, 5, 5, 5, 5, 5]);
    assert_eq!(s.face[4], 3);
    assert_eq!(s.xyz[1][4], -1.0);
    assert_eq!(s.normal[2][0], 0.8);
    assert!(s.shape_id.iter().all(|i| i == "a"));
    assert_eq!(
        read::read_surface(&dir.path().join(&t[0].file), 1)
            .unwrap()
            .set
            .len(),
        0
    );
    let a = read::read_samples(&dir.path().join(&t[1].file), 0).unwrap();
    assert_eq!(a.set[3], "near-surface:4:0.02");
    assert_eq!(a.set[4], "uniform:2");
    assert_eq!(a.sigma[0], Some(0.02));
    assert_eq!(a.sigma[5], None);
    assert_eq!(a.occupancy[1], Some(1));
    assert!(a.sdf[2].is_nan() && a.label[2] == 2);
    assert_eq!(a.udf[3], 0.003);
    let b = read::read_samples(&dir.path().join(&t[1].file), 1).unwrap();
    assert_eq!(b.label.len(), 8);
    assert!(b.occupancy.iter().all(Option::is_none));
    assert!(b.shape_id.iter().all(|i| i == "b"));
}
