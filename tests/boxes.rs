//! A fixed `--box` through the real binary: the flag takes one value and leaves the flags after
//! it alone; vertices outside the box are warned about per shape and in the run's summary; a
//! shape the box misses is a failed shape (stage normalise, the box and its bounds named)
//! unless `--allow-empty` keeps it.

use crate::common;

use arrow_array::{Array, StringArray, UInt64Array};
use common::{bin, fixture, run_in, text};
use gen_dataset::dataset::read;
use std::fs;
use std::path::{Path, PathBuf};

/// One row of the shapes table: id, counts, surface cells, vertices outside, warnings.
struct Row {
    id: String,
    counts: [u64; 3],
    surface_cells: u64,
    outside: u64,
    warnings: Option<String>,
}

fn rows(out: &Path) -> Vec<Row> {
    let mut rows = Vec::new();
    for f in common::shard_files(out, "shapes") {
        let b = read::read_all(&f).unwrap().unwrap();
        let s = |n: &str| read::column::<StringArray>(&b, n, &f).unwrap().clone();
        let u = |n: &str| read::column::<UInt64Array>(&b, n, &f).unwrap().clone();
        let (id, w) = (s("shape_id"), s("warnings"));
        let (inside, outside, null) = (u("inside"), u("outside"), u("null"));
        let (cells, vout) = (u("surface_cells"), u("vertices_outside_box"));
        for r in 0..b.num_rows() {
            rows.push(Row {
                id: id.value(r).to_string(),
                counts: [inside.value(r), outside.value(r), null.value(r)],
                surface_cells: cells.value(r),
                outside: vout.value(r),
                warnings: (!w.is_null(r)).then(|| w.value(r).to_string()),
            });
        }
    }
    rows
}

/// Writes `dir/name`: the OBJ `src` moved by `dx` along x; returns the path and the moved
/// vertices.
fn moved_obj(src: &Path, dx: f64, dir: &Path, name: &str) -> (PathBuf, Vec<[f64; 3]>) {
    let mut verts = Vec::new();
    let mut out = String::new();
    for line in fs::read_to_string(src).unwrap().lines() {
        if let Some(rest) = line.strip_prefix("v ") {
            let v: Vec<f64> = rest
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            let p = [v[0] + dx, v[1], v[2]];
            out += &format!("v {} {} {}\n", p[0], p[1], p[2]);
            verts.push(p);
        } else {
            out += line;
            out += "\n";
        }
    }
    let path = dir.join(name);
    fs::write(&path, out).unwrap();
    (path, verts)
}

/// The numbers of `[a, b, c]..[d, e, f]` following `after` in `message`.
fn bounds_after(message: &str, after: &str) -> Vec<f64> {
    let start = message
        .find(after)
        .unwrap_or_else(|| panic!("{after:?} in {message}"))
        + after.len();
    let rest = &message[start..];
    let end = rest
        .find("] ")
        .or_else(|| rest.find("])"))
        .unwrap_or(rest.len() - 1)
        + 1;
    rest[..end]
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter(|s| !s.is_empty() && *s != "." && *s != "..")
        .map(|s| s.trim_matches('.').parse().unwrap())
        .collect()
}

fn bounds_of(verts: &[[f64; 3]]) -> Vec<f64> {
    let mut b = vec![
        f64::INFINITY,
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for v in verts {
        for a in 0..3 {
            b[a] = b[a].min(v[a]);
            b[a + 3] = b[a + 3].max(v[a]);
        }
    }
    b
}

/// Three shapes for the box `[-1.5, 1.5]^3`: spot inside it, spot moved 1.2 along x (partly
/// outside), spot moved 100 along x (missed). Returns the inputs and the moved shapes' vertices.
struct Inputs {
    inside: PathBuf,
    partly: PathBuf,
    missed: PathBuf,
    partly_verts: Vec<[f64; 3]>,
    missed_verts: Vec<[f64; 3]>,
}

fn inputs(dir: &Path) -> Inputs {
    let spot = fixture("classic/spot_triangulated.obj");
    let (partly, partly_verts) = moved_obj(&spot, 1.2, dir, "partly.obj");
    let (missed, missed_verts) = moved_obj(&spot, 100.0, dir, "missed.obj");
    Inputs {
        inside: spot,
        partly,
        missed,
        partly_verts,
        missed_verts,
    }
}

const HALF: f64 = 1.5;

/// Vertices outside `[-HALF, HALF]^3`, counted here; none may sit on the boundary, so the
/// count does not depend on rounding there.
fn outside_count(verts: &[[f64; 3]]) -> u64 {
    for v in verts {
        for c in v {
            assert!(
                (c.abs() - HALF).abs() > 1e-6,
                "vertex {v:?} on the box's boundary"
            );
        }
    }
    verts
        .iter()
        .filter(|v| v.iter().any(|c| c.abs() > HALF))
        .count() as u64
}

#[test]
fn box_swallowed_the_flags_after_it() {
    // The README's example: flags after --box (negative numbers in it) are flags.
    let dir = tempfile::tempdir().unwrap();
    let scene = fixture("gltf/three_cubes_instances.gltf");
    let o = run_in(
        dir.path(),
        &[
            "--depth",
            "5",
            "--input",
            scene.to_str().unwrap(),
            "--box",
            "-5,-5,-5,5,5,5",
            "--xyz",
            "--threads",
            "2",
            "-o",
            "out",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let out = dir.path().join("out");
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let b = &m["params"]["normalisation"]["box"];
    assert_eq!(b["min"], serde_json::json!([-5.0, -5.0, -5.0]), "{m}");
    assert_eq!(b["max"], serde_json::json!([5.0, 5.0, 5.0]), "{m}");
    assert_eq!(m["params"]["xyz"], true, "--xyz after --box was seen");
    let stats: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("stats/00000.json")).unwrap()).unwrap();
    assert_eq!(stats["threads"], 2, "--threads after --box was seen");
    // The missing list is an error naming the flag, not a list made of the next flag.
    let o = run_in(dir.path(), &["--box", "--xyz", "-o", "x"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--xyz is a flag"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_box_that_misses_a_shape_fails_it_and_the_others_are_written() {
    let dir = tempfile::tempdir().unwrap();
    let i = inputs(dir.path());
    let o = run_in(
        dir.path(),
        &[
            "-i",
            i.inside.to_str().unwrap(),
            "-i",
            i.partly.to_str().unwrap(),
            "-i",
            i.missed.to_str().unwrap(),
            "--box",
            "1.5",
            "--depth",
            "5",
            "-o",
            "out",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "some shapes failed: {}", text(&o));
    let out = dir.path().join("out");
    let failures = fs::read_to_string(out.join("failures/00000.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = failures
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 1, "{failures}");
    let f = &lines[0];
    assert_eq!(f["shape_id"], "missed.obj");
    assert_eq!(f["stage"], "normalise");
    let msg = f["error"].as_str().unwrap();
    assert!(
        msg.contains("the box [-1.5, -1.5, -1.5]..[1.5, 1.5, 1.5]"),
        "{msg}"
    );
    assert!(msg.contains("--allow-empty"), "{msg}");
    let got = bounds_after(msg, "bounds are ");
    let want = bounds_of(&i.missed_verts);
    assert_eq!(got.len(), 6, "{msg}");
    for (g, w) in got.iter().zip(&want) {
        assert!(
            (g - w).abs() < 1e-5,
            "bounds {got:?}, the mesh's {want:?}: {msg}"
        );
    }
    // The other two are written; the partly outside one says how much is cut off.
    let rows = rows(&out);
    let ids: Vec<&str> = rows.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["partly.obj", "spot_triangulated.obj"]);
    let (partly, spot) = (&rows[0], &rows[1]);
    assert_eq!(spot.outside, 0);
    assert_eq!(spot.warnings, None);
    let n = outside_count(&i.partly_verts);
    assert!(n > 0 && n < i.partly_verts.len() as u64);
    assert_eq!(partly.outside, n);
    let w = partly.warnings.as_deref().expect("a warning");
    let want = format!(
        "{n} of {} vertices lie outside the box [-1.5, -1.5, -1.5]..[1.5, 1.5, 1.5]",
        i.partly_verts.len()
    );
    assert!(w.contains(&want), "{w}\nwanted: {want}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("2 shapes done, 1 failed"), "{stdout}");
    assert!(
        stdout.contains(&format!(
            "warning: 1 shape has vertices outside the box ({n} vertices in all)"
        )),
        "{stdout}"
    );
    assert!(
        stdout.contains("failed: missed.obj [normalise]"),
        "{stdout}"
    );
}

#[test]
fn allow_empty_keeps_a_missed_shape_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let i = inputs(dir.path());
    let (partly, missed) = (i.partly.to_str().unwrap(), i.missed.to_str().unwrap());
    let check = |out: &Path, o: &std::process::Output| {
        assert!(o.status.success(), "{}", text(o));
        let rows = rows(out);
        let ids: Vec<&str> = rows.iter().map(|r| r.id.as_str()).collect();
        assert_eq!(ids, ["missed.obj", "partly.obj"], "{}", text(o));
        let m = &rows[0];
        assert_eq!(m.surface_cells, 0);
        assert_eq!((m.counts[0], m.counts[1]), (0, 0), "no signed corner");
        assert!(m.counts[2] > 0);
        assert_eq!(m.outside, i.missed_verts.len() as u64);
        let w = m.warnings.as_deref().unwrap();
        assert!(
            w.contains("no surface cell") && w.contains("kept by allow_empty"),
            "{w}"
        );
        assert!(
            w.contains(&format!("{} of {} vertices", m.outside, m.outside)),
            "{w}"
        );
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(stdout.contains("2 shapes done, 0 failed"), "{stdout}");
        assert!(
            stdout.contains("warning: 1 shape has no surface cell"),
            "{stdout}"
        );
        let total = m.outside + rows[1].outside;
        assert!(
            stdout.contains(&format!(
                "warning: 2 shapes have vertices outside the box ({total} vertices in all)"
            )),
            "{stdout}"
        );
        let man: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
        assert_eq!(
            man["params"]["allow_empty"], true,
            "recorded with the parameters"
        );
        // The run's own output passes `check`: a kept empty shape is no problem there.
        let c = bin()
            .args(["check", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(c.status.success(), "check: {}", text(&c));
    };
    let o = run_in(
        dir.path(),
        &[
            "-i",
            partly,
            "-i",
            missed,
            "--box",
            "1.5",
            "--allow-empty",
            "-d",
            "5",
            "-o",
            "flag",
        ],
    );
    check(&dir.path().join("flag"), &o);
    // The pipeline file's key does the same.
    let p = dir.path().join("p.toml");
    fs::write(
        &p,
        "[normalise]\nmode = \"box\"\nbox = [-1.5, -1.5, -1.5, 1.5, 1.5, 1.5]\nallow_empty = true\n",
    )
    .unwrap();
    let o = run_in(
        dir.path(),
        &[
            "--pipeline",
            p.to_str().unwrap(),
            "-i",
            partly,
            "-i",
            missed,
            "-d",
            "5",
            "-o",
            "file",
        ],
    );
    check(&dir.path().join("file"), &o);
    // A plan carries it to its workers.
    let o = run_in(
        dir.path(),
        &[
            "plan",
            "-i",
            partly,
            "-i",
            missed,
            "--box",
            "1.5",
            "--allow-empty",
            "-d",
            "5",
            "-o",
            "planned",
        ],
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = run_in(dir.path(), &["run", "-o", "planned"]);
    check(&dir.path().join("planned"), &o);
    // Without the key, the parameters (and their hash) are those of earlier versions.
    let o = run_in(
        dir.path(),
        &["-i", partly, "--box", "1.5", "-d", "5", "-o", "plain"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let man = fs::read_to_string(dir.path().join("plain/manifest.json")).unwrap();
    assert!(!man.contains("allow_empty"), "{man}");
}
