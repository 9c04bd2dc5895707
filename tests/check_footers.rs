//! `check` reads each shard's footer once, however many shapes the shard holds (issue 36: it
//! used to reopen the points shard and reparse its whole footer for every shape, so a check
//! was quadratic in shapes per shard). Counted with `read::footers_read_under`, the
//! footers this process parsed of the files under a dataset's folder (other tests of the same
//! binary read other datasets beside these). The time itself is a benchmark
//! (`scripts/bench/check-scale.sh`), never a test.

use crate::common;

use gen_dataset::dataset::{check, lookup, read};
use gen_dataset::geometry::{box_corner, box_triangles};
use glam::DVec3;
use std::fs;
use std::path::{Path, PathBuf};

/// `n` small closed boxes of different sizes, one OBJ each, in `dir`.
fn boxes(dir: &Path, n: usize) {
    fs::create_dir_all(dir).unwrap();
    for s in 0..n {
        let hi = DVec3::new(
            1.0 + (s % 7) as f64 * 0.1,
            1.0 + (s % 5) as f64 * 0.2,
            1.0 + (s % 3) as f64 * 0.3,
        );
        let corners: Vec<DVec3> = (0..8).map(|v| box_corner(v, DVec3::ZERO, hi)).collect();
        let path = dir.join(format!("box{s:04}.obj"));
        common::write_obj(&path, &corners, &box_triangles());
    }
}

/// `shapes` boxes labelled at depth 4 with a surface cloud and two sample sets into `tmp/ds`.
fn dataset(tmp: &Path, shapes: usize) -> PathBuf {
    let (input, out) = (tmp.join("in"), tmp.join("ds"));
    boxes(&input, shapes);
    let o = common::run(&[
        "--input",
        input.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
        "--depth",
        "4",
        "--surface-points",
        "64",
        "--samples",
        "uniform:4,random:50",
    ]);
    common::assert_ok(&o);
    out
}

#[test]
fn check_reads_each_footer_once_however_many_shapes() {
    let tmp = tempfile::tempdir().unwrap();
    let shapes = 120;
    let out = dataset(tmp.path(), shapes);
    let mut files = 0;
    for table in ["points", "shapes", "surface", "samples"] {
        let n = common::shard_files(&out, table).len();
        assert_eq!(n, 1, "{table}: one shard of {shapes} shapes expected");
        files += n;
    }

    let before = read::footers_read_under(&out);
    let rep = check::check(&out).unwrap();
    let parsed = read::footers_read_under(&out) - before;
    assert!(rep.is_clean(), "{:?}", rep.problems);
    assert_eq!(rep.shapes, shapes);
    assert!(rep.manifest, "the run writes manifest.json");
    assert_eq!(
        parsed, files as u64,
        "check parsed {parsed} footers for {files} shard files of {shapes} shapes"
    );
}

/// `eval`, `mesh` and `preview` read a shape through `dataset::lookup`: a walk over every shape
/// of a shard parses its footer once, and a rewritten shard is opened again.
#[test]
fn a_walk_over_a_shards_shapes_reads_its_footer_once() {
    let tmp = tempfile::tempdir().unwrap();
    let out = dataset(tmp.path(), 60);
    let rows = lookup::shapes(&out).unwrap();
    assert_eq!(rows.len(), 60);
    let before = read::footers_read_under(&out);
    for row in &rows {
        lookup::params(&out.join(&row.points_shard)).unwrap();
        let pts = lookup::read_shape_points(&out, row).unwrap();
        assert_eq!(pts.labels.len() as u64, row.points);
    }
    assert_eq!(
        read::footers_read_under(&out) - before,
        1,
        "one points shard, one footer"
    );
    // Rewritten in place (a rerun with --overwrite): the cached footer is not used for it.
    let shard = out.join(&rows[0].points_shard);
    let bytes = fs::read(&shard).unwrap();
    fs::write(&shard, b"PAR1 not a parquet file any more").unwrap();
    assert!(lookup::read_shape_points(&out, &rows[0]).is_err());
    fs::write(&shard, bytes).unwrap();
    let again = lookup::read_shape_points(&out, &rows[0]).unwrap();
    assert_eq!(again.labels.len() as u64, rows[0].points);
}
