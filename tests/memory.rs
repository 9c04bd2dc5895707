//! `--max-memory`: shapes too big for their share are labelled and written plane by plane with
//! the bytes of the in-memory path; a shape that cannot fit even so fails with the limit in
//! its error while the others are written; bad sizes are refused.

use crate::common;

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

/// Without `--in-flight`, the bound is divided among the shapes listed, not among as many as
/// could be in flight (threads + 1): one `--input` has it all and goes plane by plane with
/// the bytes of the in-memory path; two have half each, and fail at 20 MB as they must.
#[test]
fn the_bound_is_divided_among_the_shapes_listed_not_the_shapes_that_could_be_in_flight() {
    let dir = tempfile::tempdir().unwrap();
    let one = &TWO[..1];
    let (whole, o) = label(dir.path(), "whole", one, &["--threads", "2"]);
    assert_ok(&o);
    let bound = ["--threads", "2", "--max-memory", "40M"];
    let (planes, o) = label(dir.path(), "planes", one, &bound);
    assert_ok(&o);
    assert_eq!(stats(&planes)["shapes_plane_by_plane"], 1);
    assert!(
        shard_bytes(&planes) == shard_bytes(&whole),
        "not the same bytes"
    );
    let (two, o) = label(dir.path(), "two", &TWO, &bound);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let lines = failures(&two);
    assert_eq!(lines.len(), 2, "{lines:?}");
    for f in &lines {
        let e = f["error"].as_str().unwrap();
        assert!(
            e.contains("its share 20.00 MB of --max-memory 40.00 MB (2 shapes in flight)"),
            "{e}"
        );
    }
}

/// The run's failures, in job order (sorted paths).
fn failures(out: &Path) -> Vec<Value> {
    std::fs::read_to_string(out.join("failures/00000.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A byte count as `human_bytes` prints it (`512 B`, `597.60 kB`, `26.61 MB`, `2.00 GB`).
fn parse_bytes(t: &str) -> u64 {
    let (n, unit) = t.trim().split_once(' ').unwrap_or_else(|| panic!("{t:?}"));
    let scale = match unit {
        "B" => 1.0,
        "kB" => 1e3,
        "MB" => 1e6,
        "GB" => 1e9,
        _ => panic!("unit of {t:?}"),
    };
    (n.parse::<f64>().unwrap_or_else(|_| panic!("{t:?}")) * scale).round() as u64
}

/// The text of `e` between `before` and `after`.
fn between<'a>(e: &'a str, before: &str, after: &str) -> &'a str {
    let rest = &e[e
        .find(before)
        .unwrap_or_else(|| panic!("{before:?} in {e}"))
        + before.len()..];
    &rest[..rest
        .find(after)
        .unwrap_or_else(|| panic!("{after:?} in {e}"))]
}

/// What each of `inputs` needs to be labelled plane by plane, as the run itself estimates
/// it: the mesh, octree, plane index and column writers plus the largest plane, from the
/// errors of a run whose 20 MB share fits every octree here but no shape's labelling
/// (each failure is the one found before labelling, which reports both figures, printed
/// to 10 kB). By shape id, in job order.
fn plane_by_plane_needs(dir: &Path, inputs: &[&str]) -> Vec<(String, u64)> {
    let args = ["--threads", "2", "--in-flight", "1", "--max-memory", "20M"];
    let (out, o) = label(dir, "probe", inputs, &args);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let lines = failures(&out);
    assert_eq!(
        lines.len(),
        inputs.len(),
        "every shape fails at 20 MB: {lines:?}"
    );
    lines
        .iter()
        .map(|f| {
            let e = f["error"].as_str().unwrap();
            assert_eq!(f["stage"], "label", "{f}");
            let fixed = between(e, "plane index take ", " with the column writers");
            let peak = between(e, "needs up to ", " to label");
            let id = f["shape_id"].as_str().unwrap().to_string();
            (id, parse_bytes(fixed) + parse_bytes(peak))
        })
        .collect()
}

/// Runs `inputs` with `--max-memory limit` (bytes, a multiple of 10 kB) and one shape in
/// flight; checks that exactly `failing` failed at stage label naming the limit, that every
/// error contains `says`, and that the other shapes were written with the rows of a run
/// without a bound. Returns the failures.
fn over_the_limit(
    dir: &Path,
    inputs: &[&str],
    limit: u64,
    failing: &str,
    says: &str,
) -> Vec<Value> {
    assert_eq!(limit % 10_000, 0);
    let bound = limit.to_string();
    let args = ["--threads", "2", "--in-flight", "1", "--max-memory", &bound];
    let (out, o) = label(dir, "over", inputs, &args);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let lines = failures(&out);
    let ids: Vec<&str> = lines
        .iter()
        .map(|f| f["shape_id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, [failing], "{lines:?}");
    let named = format!("--max-memory {:.2} MB", limit as f64 / 1e6);
    for f in &lines {
        assert_eq!(f["stage"], "label", "{f}");
        let e = f["error"].as_str().unwrap();
        assert!(
            e.contains(&named) && e.contains("even plane by plane"),
            "{e}"
        );
        assert!(e.contains(says), "{e}");
        assert!(e.contains(f["source"].as_str().unwrap()), "{e}");
    }
    let mut written: Vec<String> = common::shape_rows(&out)
        .into_iter()
        .map(|r| r.shape_id)
        .collect();
    written.sort();
    let mut others: Vec<&str> = inputs
        .iter()
        .map(|i| i.rsplit('/').next().unwrap())
        .filter(|&i| i != failing)
        .collect();
    others.sort();
    assert_eq!(written, others);
    // The others' rows are those of a run without a bound.
    let rest: Vec<&str> = inputs
        .iter()
        .copied()
        .filter(|i| !i.ends_with(failing))
        .collect();
    let (alone, o) = label(dir, "alone", &rest, &[]);
    assert_ok(&o);
    common::assert_same_dataset(&out, &alone);
    lines
}

/// Rounds `b` down (`up` false) or up to a multiple of 10 kB, 20 kB beyond: past the
/// rounding of the two printed figures a need is made of.
fn past_rounding(b: u64, up: bool) -> u64 {
    if up {
        (b + 20_000).div_ceil(10_000) * 10_000
    } else {
        (b - 20_000) / 10_000 * 10_000
    }
}

/// Spot and the disk, and between them (in job order) the cube soup, whose largest plane
/// (a face of the cube lies in it) makes it need far more than they do plane by plane.
const OVER: [&str; 3] = [
    "classic/spot_triangulated.obj",
    "topology/cube_soup.obj",
    "topology/disk.obj",
];

/// The cube soup's need plane by plane as the run estimates it, checked to be at least
/// 1.3 times the others' (they are then written with room to spare at any limit near it,
/// whatever the estimate's constants: 44 MB against 28 MB when this was written).
fn cube_soup_need(dir: &Path) -> u64 {
    let needs = plane_by_plane_needs(dir, &OVER);
    let cube = needs.iter().find(|(i, _)| i == "cube_soup.obj").unwrap().1;
    for (id, need) in &needs {
        assert!(
            id == "cube_soup.obj" || 13 * need < 10 * cube,
            "the others must need far less than the cube soup: {needs:?}"
        );
    }
    cube
}

#[test]
fn a_shape_over_the_limit_before_labelling_fails_with_the_limit_while_the_others_are_written() {
    let dir = tempfile::tempdir().unwrap();
    // Just below the cube soup's need: it fails before any corner is labelled.
    let limit = past_rounding(cube_soup_need(dir.path()), false);
    over_the_limit(
        dir.path(),
        &OVER,
        limit,
        "cube_soup.obj",
        "the mesh, octree and plane index take",
    );
}

#[test]
fn a_shape_over_the_limit_found_by_the_writer_fails_with_the_limit_while_the_others_are_written() {
    let dir = tempfile::tempdir().unwrap();
    // Just above the cube soup's need: it passes the check before labelling and goes to
    // the writer, where its largest plane no longer fits once the rows of the planes
    // before it are encoded (they hold megabytes; the limit leaves it tens of kB). The
    // disk is written after it.
    let limit = past_rounding(cube_soup_need(dir.path()), true);
    let lines = over_the_limit(
        dir.path(),
        &OVER,
        limit,
        "cube_soup.obj",
        "and the rows encoded so far",
    );
    let e = lines[0]["error"].as_str().unwrap();
    let planes: u32 = between(e, "planes 0..", ")").parse().unwrap();
    assert!(planes > 0, "found after some planes were encoded: {e}");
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

#[test]
fn the_column_writers_are_counted_at_the_run_s_zstd_level() {
    // zstd's context grows with the level: about 1.3 MB a column at the default level 3 and
    // 9.7 MB at 19. The disk fails at 20 MB either way; the figure its error gives for the
    // mesh, octree, plane index and column writers must grow by the contexts of its columns
    // (at least eight), not stay that of the default level.
    let dir = tempfile::tempdir().unwrap();
    let fixed = |level: &str| {
        let args = [
            "--threads",
            "2",
            "--in-flight",
            "1",
            "--max-memory",
            "20M",
            "--zstd-level",
            level,
        ];
        let (out, o) = label(
            dir.path(),
            &format!("level{level}"),
            &["topology/disk.obj"],
            &args,
        );
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        let lines = failures(&out);
        assert_eq!(lines.len(), 1, "{lines:?}");
        let e = lines[0]["error"].as_str().unwrap();
        parse_bytes(between(e, "plane index take ", " with the column writers"))
    };
    let (default, high) = (fixed("3"), fixed("19"));
    assert!(
        high >= default + 8 * 8_000_000,
        "level 19: {high} B, level 3: {default} B"
    );
}

/// An OBJ height field of `n` by `n` quads (`2 n²` triangles) at `path`.
fn grid_obj(path: &Path, n: usize) {
    let mut s = String::with_capacity(60 * n * n);
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
            s += &format!(
                "v {x:.5} {y:.5} {:.5}\n",
                0.1 * (7.0 * x).sin() * (5.0 * y).cos()
            );
        }
    }
    let at = |i: usize, j: usize| j * (n + 1) + i + 1;
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            s += &format!("f {a} {b} {c}\nf {a} {c} {d}\n");
        }
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_mesh_too_big_for_its_share_at_any_depth_fails_before_cleaning_while_the_others_are_written() {
    // 204,800 faces and 103,041 vertices: about 29.7 MB to clean, orient, normalise and
    // build an octree of (135 bytes a face, 20 a vertex), over 24 MB whatever the depth. The disk
    // needs about 15 MB at depth 5 (its column writers, mostly) and is written.
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("grid.obj");
    grid_obj(&grid, 320);
    let out = dir.path().join("out");
    let o = run(&[
        "-i",
        grid.to_str().unwrap(),
        "-i",
        fixture("topology/disk.obj").to_str().unwrap(),
        "--depth",
        "5",
        "--in-flight",
        "1",
        "--max-memory",
        "24M",
        "--progress",
        "quiet",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let lines = failures(&out);
    assert_eq!(lines.len(), 1, "{lines:?}");
    let (f, e) = (&lines[0], lines[0]["error"].as_str().unwrap());
    assert_eq!(f["stage"], "clean", "{f}");
    assert!(
        e.contains("grid.obj")
            && e.contains("204800 faces")
            && e.contains("--max-memory 24.00 MB")
            && e.contains("at any depth"),
        "{e}"
    );
    let need = parse_bytes(between(e, "need about ", " at any depth"));
    assert!((29_000_000..30_500_000).contains(&need), "{e}");
    let s = stats(&out);
    assert_eq!(
        (&s["shapes_done"], &s["shapes_failed"]),
        (&1.into(), &1.into()),
        "{s}"
    );
    // The same grid passes the check with room to spare and is labelled.
    let roomy = dir.path().join("roomy");
    let o = run(&[
        "-i",
        grid.to_str().unwrap(),
        "--depth",
        "5",
        "--max-memory",
        "200M",
        "--progress",
        "quiet",
        "-o",
        roomy.to_str().unwrap(),
    ]);
    assert_ok(&o);
}
