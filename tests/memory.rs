//! `--max-memory`: shapes too big for their share are labelled and written plane by plane with
//! the bytes of the in-memory path; a shape that cannot fit even so fails with the limit in
//! its error while the others are written; bad sizes are refused.

mod common;

use common::{assert_ok, fixture, run, shard_files, text};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Labels `inputs` (fixtures) at depth 8 with `--xyz` and a surface point set into
/// `dir/name`, with `args` added; returns the folder and the run's output.
fn label(
    dir: &Path,
    name: &str,
    inputs: &[&str],
    args: &[&str],
) -> (PathBuf, std::process::Output) {
    let out = dir.join(name);
    let mut all: Vec<String> = Vec::new();
    for i in inputs {
        all.extend(["-i".into(), fixture(i).to_str().unwrap().to_string()]);
    }
    for a in [
        "--depth",
        "8",
        "--xyz",
        "--surface-points",
        "64",
        "--progress",
        "quiet",
        "-o",
        out.to_str().unwrap(),
    ]
    .iter()
    .chain(args)
    {
        all.push(a.to_string());
    }
    let refs: Vec<&str> = all.iter().map(String::as_str).collect();
    let o = run(&refs);
    (out, o)
}

/// The rank's stats.
fn stats(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("stats/00000.json")).unwrap()).unwrap()
}

/// The bytes of every committed shard of the data tables, by table and name.
fn shard_bytes(out: &Path) -> Vec<(String, Vec<u8>)> {
    ["points", "surface"]
        .iter()
        .flat_map(|t| shard_files(out, t))
        .map(|p| {
            let name = p.strip_prefix(out).unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

const TWO: [&str; 2] = ["classic/spot_triangulated.obj", "topology/disk.obj"];

#[test]
fn plane_by_plane_gives_the_bytes_of_the_in_memory_path_at_1_and_2_threads() {
    let dir = tempfile::tempdir().unwrap();
    let (whole, o) = label(dir.path(), "whole", &TWO, &["--threads", "2"]);
    assert_ok(&o);
    assert_eq!(
        stats(&whole).get("shapes_plane_by_plane"),
        None,
        "the default bound holds these shapes whole"
    );
    let want = shard_bytes(&whole);
    assert_eq!(want.len(), 2, "{want:?}");
    for threads in ["1", "2"] {
        let name = format!("planes-{threads}");
        // 40 MB for one shape in flight: less than either shape needs at once, more than
        // its mesh, octree, column writers and largest plane.
        let (planes, o) = label(
            dir.path(),
            &name,
            &TWO,
            &[
                "--threads",
                threads,
                "--in-flight",
                "1",
                "--max-memory",
                "40M",
            ],
        );
        assert_ok(&o);
        assert_eq!(
            stats(&planes)["shapes_plane_by_plane"],
            2,
            "both shapes must go plane by plane at {threads} threads"
        );
        let got = shard_bytes(&planes);
        assert_eq!(got.len(), want.len());
        for ((gn, gb), (wn, wb)) in got.iter().zip(&want) {
            assert_eq!(gn, wn);
            assert!(gb == wb, "{gn} differs at {threads} threads");
        }
        common::assert_same_dataset(&planes, &whole);
        let check = run(&["check", planes.to_str().unwrap()]);
        assert_ok(&check);
    }
}

#[test]
fn a_shape_over_the_limit_fails_with_the_limit_while_the_others_are_written() {
    let dir = tempfile::tempdir().unwrap();
    let three = [
        "classic/spot_triangulated.obj",
        "topology/disk.obj",
        "classic/blub_open.obj",
    ];
    // 28.3 MB: the disk fits (plane by plane); spot does not even plane by plane (found
    // before labelling), nor blub (found by the writer after some planes). (30 MB before the
    // pseudo-normals shrank to their real size in the estimate: blub fits in 30 MB now.)
    let (out, o) = label(
        dir.path(),
        "over",
        &three,
        &[
            "--threads",
            "2",
            "--in-flight",
            "1",
            "--max-memory",
            "28.3M",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let failures = std::fs::read_to_string(out.join("failures/00000.jsonl")).unwrap();
    let lines: Vec<Value> = failures
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let ids: Vec<&str> = lines
        .iter()
        .map(|f| f["shape_id"].as_str().unwrap())
        .collect();
    // In job order (sorted paths).
    assert_eq!(
        ids,
        ["blub_open.obj", "spot_triangulated.obj"],
        "{failures}"
    );
    for f in &lines {
        assert_eq!(f["stage"], "label", "{f}");
        let e = f["error"].as_str().unwrap();
        assert!(
            e.contains("--max-memory 28.30 MB") && e.contains("even plane by plane"),
            "{e}"
        );
        assert!(e.contains(f["source"].as_str().unwrap()), "{e}");
    }
    let written: Vec<String> = common::shape_rows(&out)
        .into_iter()
        .map(|r| r.shape_id)
        .collect();
    assert_eq!(written, ["disk.obj"]);
    // The disk's rows are those of a run without a bound.
    let (alone, o) = label(dir.path(), "alone", &["topology/disk.obj"], &[]);
    assert_ok(&o);
    common::assert_same_dataset(&out, &alone);
}

#[test]
fn a_deep_octree_over_the_limit_fails_at_the_octree_stage() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("deep");
    let o = run(&[
        "-i",
        fixture("classic/spot_triangulated.obj").to_str().unwrap(),
        "--depth",
        "13",
        "--orient",
        "none",
        "--max-memory",
        "200M",
        "--in-flight",
        "1",
        "--progress",
        "quiet",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let f: Value = serde_json::from_str(
        std::fs::read_to_string(out.join("failures/00000.jsonl"))
            .unwrap()
            .trim(),
    )
    .unwrap();
    assert_eq!(f["stage"], "octree", "{f}");
    let e = f["error"].as_str().unwrap();
    assert!(
        e.contains("depth-13 octree") && e.contains("--max-memory 200.00 MB"),
        "{e}"
    );
}

#[test]
fn bad_max_memory_values_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    for (value, says) in [
        ("lots", "expected a number"),
        ("2X", "unknown unit"),
        ("0", "at least 1 byte"),
        ("512K", "less than 1 MB"),
        ("-1G", "expected a number"),
    ] {
        let flag = format!("--max-memory={value}");
        let o = run(&[
            "-i",
            fixture("topology/disk.obj").to_str().unwrap(),
            &flag,
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{value}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("--max-memory") && err.contains(says),
            "{value}: {err}"
        );
        assert!(!out.join("points").exists(), "{value}: nothing is written");
    }
    let p = dir.path().join("p.toml");
    std::fs::write(&p, "[run]\nmax_memory = \"2 parsecs\"\n").unwrap();
    let o = run(&[
        "--pipeline",
        p.to_str().unwrap(),
        "-i",
        fixture("topology/disk.obj").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("[run] max_memory"), "{err}");
}
