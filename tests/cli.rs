//! The real binary on small inputs: defaults, exit codes, failures, determinism, resume.

use crate::common;

use common::{fixture, text};
use gen_dataset::dataset::read;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Output;

fn run(args: &[&str], cwd: &Path) -> Output {
    common::run_in(cwd, args)
}

/// Shape ids of every shapes shard of a dataset, in file order.
fn shape_ids(out: &Path) -> Vec<String> {
    common::shape_rows(out)
        .into_iter()
        .map(|r| r.shape_id)
        .collect()
}

fn points_files(out: &Path) -> Vec<PathBuf> {
    common::shard_files(out, "points")
}

/// Runs `args` in `dir`, checks that it is a usage error (exit 2) whose message contains
/// `says`, and returns the message.
fn refused(dir: &Path, args: &[&str], says: &str) -> String {
    let o = run(args, dir);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(err.contains(says), "{args:?}: {err}");
    err
}

#[test]
fn help_explains_every_option() {
    let o = run(&["--help"], Path::new("."));
    assert!(o.status.success());
    let h = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--pipeline",
        "--input",
        "--output",
        "--depth",
        "--margin",
        "--box",
        "--closest",
        "--xyz",
        "--allow-empty",
        "--threads",
        "--in-flight",
        "--zstd-level",
        "--shard-size",
        "--overwrite",
        "--progress",
        "--rank",
        "--world",
        "Exit codes",
    ] {
        assert!(h.contains(flag), "--help does not mention {flag}:\n{h}");
    }
}

#[test]
fn demo_is_the_default_and_writes_dataset_in_the_working_directory() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["--depth", "5", "--progress", "log"], dir.path());
    assert!(o.status.success(), "{}", text(&o));
    let out = dir.path().join("dataset");
    assert!(out.join("manifest.json").is_file());
    assert!(out.join("completions/00000").is_file());
    let ids = shape_ids(&out);
    assert_eq!(
        ids,
        [
            "female_casualsuit01.obj",
            "hemisphere.obj",
            "open_cylinder",
            "parallel_planes",
            "sphere",
            "spot.obj",
            "torus"
        ]
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("7 shapes done, 0 failed"), "{stdout}");
    assert!(stdout.contains("points/s"), "{stdout}");
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["totals"]["shapes"], 7);
    assert_eq!(m["params"]["depth"], 5);
    // Every label occurs, and counts add up.
    let t = &m["totals"];
    let sum = t["inside"].as_u64().unwrap()
        + t["outside"].as_u64().unwrap()
        + t["null"].as_u64().unwrap();
    assert_eq!(sum, t["points"].as_u64().unwrap());
    assert!(t["inside"].as_u64().unwrap() > 0 && t["null"].as_u64().unwrap() > 0);
}

#[test]
fn a_broken_file_among_good_ones_fails_alone() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in");
    fs::create_dir_all(inputs.join("sub")).unwrap();
    fs::copy(fixture("topology/hemisphere.obj"), inputs.join("a.obj")).unwrap();
    fs::copy(fixture("gltf/nested.glb"), inputs.join("sub/c.glb")).unwrap();
    fs::write(
        inputs.join("b.obj"),
        b"\x00\x01garbage\xff not an obj\nf 1 2 3\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = run(
        &[
            "--depth",
            "5",
            "-i",
            inputs.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert_eq!(shape_ids(&out), ["a.obj", "sub/c.glb"]);
    let failures = fs::read_to_string(out.join("failures/00000.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = failures
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 1, "{failures}");
    assert_eq!(lines[0]["shape_id"], "b.obj");
    assert_eq!(lines[0]["stage"], "load");
    assert!(
        lines[0]["error"].as_str().unwrap().contains("b.obj"),
        "{failures}"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("failed: b.obj"));
}

#[test]
fn usage_and_output_errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["--depth", "0", "-o", "x"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("depth 0"));

    let o = run(&["--no-such-flag"], dir.path());
    assert_eq!(o.status.code(), Some(2));

    let p = dir.path().join("p.toml");
    fs::write(&p, "[octree]\ndepht = 5\n").unwrap();
    let o = run(&["--pipeline", p.to_str().unwrap()], dir.path());
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("p.toml") && err.contains("depht"), "{err}");

    let o = run(&["-i", "does/not/exist.obj"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("does/not/exist.obj"));

    // A non-empty folder that is not a dataset is refused.
    let foreign = dir.path().join("home");
    fs::create_dir_all(&foreign).unwrap();
    fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let o = run(
        &["--depth", "4", "-o", foreign.to_str().unwrap()],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("does not look like a gen-dataset output"));
}

#[test]
fn thread_count_does_not_change_the_rows() {
    let dir = tempfile::tempdir().unwrap();
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}"));
        let o = run(
            &[
                "--depth",
                "6",
                "--threads",
                threads,
                "--xyz",
                "-o",
                out.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert!(o.status.success(), "{}", text(&o));
        outputs.push(out);
    }
    let a = points_files(&outputs[0]);
    let b = points_files(&outputs[1]);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            fs::read(x).unwrap(),
            fs::read(y).unwrap(),
            "{x:?} differs from {y:?}"
        );
    }
}

#[test]
fn shards_rotate_and_rerun_resumes_or_refuses() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o_str = out.to_str().unwrap();
    let o = run(
        &["--depth", "4", "--shard-size", "1", "-o", o_str],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    // One shape per shard with a 1-byte bound.
    assert_eq!(points_files(&out).len(), 7);
    for p in points_files(&out) {
        assert_eq!(read::file_meta(&p).unwrap().row_groups.len(), 1);
    }
    // A rerun with the same parameters has nothing to do.
    let o = run(
        &["--depth", "4", "--shard-size", "1", "-o", o_str],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("0 shapes done, 0 failed, 7 already done"));
    assert_eq!(points_files(&out).len(), 7);
    // Remove one committed pair and leave a stray temporary file: the rerun redoes only that shape.
    fs::remove_file(out.join("shapes/part-00000-003.parquet")).unwrap();
    fs::write(out.join("points/.part-00000-009.parquet.tmp"), b"half").unwrap();
    let o = run(
        &["--depth", "4", "--shard-size", "1", "-o", o_str],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("1 shapes done, 0 failed, 6 already done"),
        "{}",
        text(&o)
    );
    assert!(!out.join("points/.part-00000-009.parquet.tmp").exists());
    let mut ids = shape_ids(&out);
    ids.sort();
    assert_eq!(ids.len(), 7);
    ids.dedup();
    assert_eq!(ids.len(), 7);
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["totals"]["shapes"], 7);
    assert_eq!(m["shards"].as_array().unwrap().len(), 7);
    // Other parameters are refused, then accepted with --overwrite.
    let o = run(&["--depth", "5", "-o", o_str], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("other parameters"));
    let o = run(&["--depth", "5", "--overwrite", "-o", o_str], dir.path());
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(points_files(&out).len(), 1);
}

#[test]
fn glob_inputs_and_pipeline_file() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("meshes");
    fs::create_dir_all(&inputs).unwrap();
    fs::copy(fixture("topology/disk.obj"), inputs.join("disk.obj")).unwrap();
    fs::copy(fixture("gltf/triangle.glb"), inputs.join("tri.glb")).unwrap();
    fs::copy(fixture("topology/hemisphere.obj"), inputs.join("half.obj")).unwrap();
    let p = dir.path().join("p.toml");
    fs::write(
        &p,
        "[source]\nkind = \"files\"\ninputs = [\"meshes/*.obj\"]\n[octree]\ndepth = 4\n[output]\ndir = \"from-file\"\n",
    )
    .unwrap();
    let o = run(
        &["--pipeline", p.to_str().unwrap(), "--depth", "5"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let out = dir.path().join("from-file");
    assert_eq!(shape_ids(&out), ["disk.obj", "half.obj"]);
    let shapes = read::read_shapes(&out.join("shapes/part-00000-000.parquet")).unwrap();
    assert!(
        shapes.iter().all(|s| s.depth == 5),
        "the flag overrides the file"
    );
}

#[test]
fn boxes_that_are_not_finite_or_not_positive_are_refused_naming_the_flag() {
    // An infinite box used to reach the run: its shapes failed as "empty or inverted" and
    // the run then failed on its own manifest, where JSON wrote the infinity as null.
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("topology/disk.obj");
    let out = dir.path().join("x");
    let (i, o) = (input.to_str().unwrap(), out.to_str().unwrap());
    for (value, says) in [
        ("inf", "inf is not a finite number"),
        ("nan", "NaN is not a finite number"),
        ("-inf,0,0,1,1,1", "-inf is not a finite number"),
        ("0", "the half-size 0 must be greater than 0"),
        ("-2", "the half-size -2 must be greater than 0"),
        ("1e308", "its sides overflow"),
        ("-1e308,0,0,1e308,1,1", "its sides overflow"),
        ("0,0,0,1,0,1", "each max must be greater than its min"),
    ] {
        let flag = format!("--box={value}");
        let err = refused(dir.path(), &["-i", i, &flag, "-o", o], says);
        assert!(err.contains("--box"), "{value}: {err}");
        assert!(!out.exists(), "{value}: nothing is written");
    }
    let p = dir.path().join("p.toml");
    fs::write(
        &p,
        "[normalise]\nmode = \"box\"\nbox = [-1e308, 0.0, 0.0, 1e308, 1.0, 1.0]\n",
    )
    .unwrap();
    let pipeline = ["--pipeline", p.to_str().unwrap(), "-i", i, "-o", o];
    refused(dir.path(), &pipeline, "its sides overflow");
    assert!(!out.exists());
    let huge = run(
        &["-i", i, "--box=1e300", "--depth", "4", "-o", o],
        dir.path(),
    );
    assert_eq!(
        huge.status.code(),
        Some(0),
        "a huge finite box is a box: {}",
        text(&huge)
    );
}

#[test]
fn view_distances_that_are_not_numbers_or_negative_are_refused() {
    // NaN and negative distances used to fall back to the fitted one (0): NaN then reached
    // the manifest as null and the run failed on it, and -3 silently meant "fit".
    let dir = tempfile::tempdir().unwrap();
    let input = fixture("topology/disk.obj");
    let out = dir.path().join("x");
    let (i, o) = (input.to_str().unwrap(), out.to_str().unwrap());
    for (value, says) in [
        ("nan", "view distance NaN is not 0 (fit the cube)"),
        ("-3", "view distance -3.0 is not 0 (fit the cube)"),
        ("1e308", "view distance 1e308 is outside (0.9, 5.5]"),
    ] {
        let flag = format!("--view-distance={value}");
        refused(dir.path(), &["-i", i, "--views", "2", &flag, "-o", o], says);
        assert!(
            !out.join("manifest.json").exists(),
            "{value}: nothing is written"
        );
    }
}

#[test]
fn eval_and_preview_refuse_sample_counts_and_thresholds_that_measure_nothing() {
    // `--samples 0` was taken as 1, and a NaN, zero, negative or infinite `--tau` gave an
    // F-score of 0 or 1 whatever the meshes.
    let dir = tempfile::tempdir().unwrap();
    for (flag, says) in [
        ("--samples=0", "is not a point count >= 1"),
        ("--tau=nan", "is not a positive distance"),
        ("--tau=0", "is not a positive distance"),
        ("--tau=-0.01", "is not a positive distance"),
        ("--tau=inf", "is not a positive distance"),
    ] {
        // Checked before the dataset is read: the folder need not exist.
        refused(dir.path(), &["eval", "no-such-dataset", flag], says);
    }
    // The report's accuracy figures take the same count.
    let preview = ["preview", "no-such-dataset", "-o", "p", "--samples", "0"];
    refused(dir.path(), &preview, "is not a point count >= 1");
}

#[test]
fn a_mesh_given_as_the_first_word_gets_a_tip_to_use_input() {
    let dir = tempfile::tempdir().unwrap();
    // A path to a mesh (existing or not by its extension) where a verb goes.
    for arg in ["spot.obj", "Meshes/Car.GLB"] {
        let o = run(&[arg], dir.path());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(err.contains("unrecognized subcommand"), "{err}");
        assert!(
            err.contains(&format!("`gen-dataset --input {arg}`")),
            "{err}"
        );
        assert!(!dir.path().join("dataset").exists(), "nothing is labelled");
    }
    // An existing folder too; a word that is neither gets clap's error alone.
    fs::create_dir(dir.path().join("meshes")).unwrap();
    let o = run(&["meshes"], dir.path());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--input meshes"),
        "{}",
        text(&o)
    );
    let o = run(&["chek"], dir.path());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        err.contains("unrecognized subcommand") && !err.contains("--input"),
        "{err}"
    );
}
