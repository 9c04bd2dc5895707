//! The bad-input corpus (tests/bad/, each case with its exact expected outcome) and the bad
//! inputs that are made at test time: unreadable files, non-UTF-8 names, a folder without
//! meshes, a full disk, and 10 million tiny faces.

use crate::common;

use common::{bin, run_in, text};
use gen_dataset::dataset::read;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Failure rows of rank 0: shape id → (stage, error).
fn failures(out: &Path) -> BTreeMap<String, (String, String)> {
    let t = fs::read_to_string(out.join("failures/00000.jsonl")).unwrap();
    t.lines()
        .map(|l| {
            let v: Value = serde_json::from_str(l).unwrap();
            let s = |k: &str| v[k].as_str().unwrap().to_string();
            (s("shape_id"), (s("stage"), s("error")))
        })
        .collect()
}

/// A shapes row with the columns these tests need beyond [`read::ShapeRow`].
struct Shape {
    row: read::ShapeRow,
    faces_in: u64,
    warnings: String,
}

impl std::ops::Deref for Shape {
    type Target = read::ShapeRow;
    fn deref(&self) -> &read::ShapeRow {
        &self.row
    }
}

/// Shapes rows of every committed shapes shard: shape id → row.
fn shapes(out: &Path) -> BTreeMap<String, Shape> {
    use arrow_array::{Array, StringArray, UInt64Array};
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let mut map = BTreeMap::new();
    for p in common::shard_files(out, "shapes") {
        let rows = read::read_shapes(&p).unwrap();
        let reader = ParquetRecordBatchReaderBuilder::try_new(fs::File::open(&p).unwrap())
            .unwrap()
            .build()
            .unwrap();
        let mut extra = Vec::new();
        for b in reader {
            let b = b.unwrap();
            let col = |n: &str| b.column_by_name(n).unwrap().clone();
            let w = col("warnings");
            let w = w.as_any().downcast_ref::<StringArray>().unwrap();
            let f = col("faces_in");
            let f = f.as_any().downcast_ref::<UInt64Array>().unwrap();
            for r in 0..b.num_rows() {
                let warn = if w.is_null(r) { "" } else { w.value(r) };
                extra.push((f.value(r), warn.to_string()));
            }
        }
        for (row, (faces_in, warnings)) in rows.into_iter().zip(extra) {
            map.insert(
                row.shape_id.clone(),
                Shape {
                    row,
                    faces_in,
                    warnings,
                },
            );
        }
    }
    map
}

/// Checks one run against its section of tests/bad/expected.json: every failing case has a
/// failure row with exactly the expected stage and error, every other case is written with
/// exactly the expected warnings, and no case is an internal error (a caught panic).
fn check_against_expected(out: &Path, o: &Output, section: &str) -> BTreeMap<String, Shape> {
    let expected: Value =
        serde_json::from_str(&fs::read_to_string(root().join("tests/bad/expected.json")).unwrap())
            .unwrap();
    let cases = expected[section].as_object().unwrap();
    let fails = failures(out);
    let done = shapes(out);
    let stdout = String::from_utf8_lossy(&o.stdout);
    for (id, (stage, _)) in &fails {
        assert_ne!(stage, "internal", "{id} panicked: {fails:?}");
    }
    for (id, want) in cases {
        let stage = want["stage"].as_str().unwrap();
        if stage == "done" {
            let row = done
                .get(id)
                .unwrap_or_else(|| panic!("{section}: {id} is not written; failures: {fails:?}"));
            assert!(row.points > 0, "{id} has no rows");
            assert_eq!(
                row.warnings,
                want["warnings"].as_str().unwrap(),
                "{section}: warnings of {id}"
            );
            assert!(!fails.contains_key(id));
        } else {
            let (got_stage, got_error) = fails
                .get(id)
                .unwrap_or_else(|| panic!("{section}: {id} has no failure row: {}", text(o)));
            assert_eq!(got_stage, stage, "{section}: stage of {id}");
            assert_eq!(
                got_error,
                want["error"].as_str().unwrap(),
                "{section}: error of {id}"
            );
            assert!(
                stdout.contains(&format!("failed: {id} [{stage}]")),
                "{section}: {id} is not reported on stdout"
            );
            assert!(
                !done.contains_key(id),
                "{section}: {id} both failed and written"
            );
        }
    }
    assert_eq!(
        fails.len() + done.len(),
        cases.len(),
        "{section}: every case has exactly one outcome"
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(o));
    done
}

#[test]
fn bad_files_corpus_gives_the_expected_error_for_every_case() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = run_in(
        root(),
        &[
            "-i",
            "tests/bad/files",
            "--depth",
            "5",
            "-o",
            out.to_str().unwrap(),
            "--progress",
            "quiet",
        ],
    );
    let done = check_against_expected(&out, &o, "files");
    assert!(done.len() >= 4 && failures(&out).len() >= 20);
    // A whole shape in enormous units is the same shape: same rows up to rounding on
    // touching cells (the scale is 0.9e-30 instead of 0.9).
    let (unit, huge) = (&done["good_tetrahedron.obj"], &done["huge_1e30_shape.obj"]);
    assert!(
        (huge.scale * 1e30 / 0.9 - 1.0).abs() < 1e-6,
        "{}",
        huge.scale
    );
    assert_eq!(huge.points, unit.points);
    assert_eq!(huge.counts[0], unit.counts[0]);
    let close = |a: u64, b: u64| (a as f64 - b as f64).abs() <= 0.02 * b as f64;
    assert!(close(huge.surface_cells, unit.surface_cells));
    // One far vertex drives the fit: the unit tetrahedron shrinks below a cell, leaving only
    // the long sliver face (documented in docs/RELIABILITY.md; use --box for such data).
    let outlier = &done["huge_1e30_outlier.obj"];
    assert!(outlier.scale < 1e-29);
    assert!(outlier.surface_cells < unit.surface_cells / 10);
    // A single triangle is an open sheet: signed corners on both sides, nulls around.
    let tri = &done["single_triangle.obj"];
    assert!(tri.counts.iter().all(|&c| c > 0), "{:?}", tri.counts);
    // The run is complete despite the failures.
    assert!(out.join("completions/00000").is_file());
    assert!(out.join("manifest.json").is_file());
}

fn front3d_corpus(strict: bool) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut args = vec![
        "--source",
        "3d-front",
        "-i",
        "tests/bad/front3d/scenes",
        "--models",
        "tests/bad/front3d/models",
        "--depth",
        "5",
        "-o",
        out.to_str().unwrap(),
        "--progress",
        "quiet",
    ];
    if strict {
        args.push("--strict");
    }
    let o = run_in(root(), &args);
    let section = if strict { "front3d_strict" } else { "front3d" };
    let done = check_against_expected(&out, &o, section);
    assert!(done.contains_key("good_scene"));
}

#[test]
fn bad_3d_front_scenes_warn_or_fail_as_documented() {
    front3d_corpus(false);
}

#[test]
fn bad_3d_front_scenes_with_strict_fail() {
    front3d_corpus(true);
}

const TETRA: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";

/// Whether this process can read a file whose permissions forbid it (root can).
fn permissions_bypassed(dir: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join("probe");
    fs::write(&p, "x").unwrap();
    fs::set_permissions(&p, fs::Permissions::from_mode(0o000)).unwrap();
    let readable = fs::read(&p).is_ok();
    fs::remove_file(&p).unwrap();
    readable
}

#[test]
fn unreadable_files_fail_alone_with_the_os_error() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    fs::set_permissions(dir.path(), fs::Permissions::from_mode(0o777)).unwrap();
    let inputs = dir.path().join("in");
    fs::create_dir(&inputs).unwrap();
    fs::write(inputs.join("good.obj"), TETRA).unwrap();
    fs::write(inputs.join("locked.obj"), TETRA).unwrap();
    fs::set_permissions(inputs.join("locked.obj"), fs::Permissions::from_mode(0o000)).unwrap();
    // A dangling symlink is unreadable for everybody, root included.
    std::os::unix::fs::symlink(inputs.join("gone.obj"), inputs.join("dangling.obj")).unwrap();
    let out = dir.path().join("out");
    let args = [
        "-i",
        inputs.to_str().unwrap(),
        "--depth",
        "4",
        "-o",
        out.to_str().unwrap(),
        "--progress",
        "quiet",
    ];
    // As root, permissions do not stop reading: run the worker as `nobody` with setpriv when
    // it exists, else check only the dangling link and say so.
    let as_root = permissions_bypassed(dir.path());
    let setpriv = Path::new("/usr/bin/setpriv");
    let o = if !as_root {
        bin().args(args).output().unwrap()
    } else if setpriv.exists() {
        Command::new(setpriv)
            .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
            .arg(env!("CARGO_BIN_EXE_gen-dataset"))
            .args(args)
            .output()
            .unwrap()
    } else {
        eprintln!(
            "SKIPPED the permission case: running as root without setpriv; only the dangling symlink is checked"
        );
        fs::remove_file(inputs.join("locked.obj")).unwrap();
        bin().args(args).output().unwrap()
    };
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let fails = failures(&out);
    let (stage, err) = &fails["dangling.obj"];
    assert_eq!(stage, "load");
    assert_eq!(
        err,
        &format!(
            "{}: cannot read: No such file or directory (os error 2)",
            inputs.join("dangling.obj").display()
        )
    );
    if inputs.join("locked.obj").exists() {
        let (stage, err) = &fails["locked.obj"];
        assert_eq!(stage, "load");
        assert_eq!(
            err,
            &format!(
                "{}: cannot read: Permission denied (os error 13)",
                inputs.join("locked.obj").display()
            )
        );
    }
    assert_eq!(shapes(&out).keys().collect::<Vec<_>>(), ["good.obj"]);
}

#[test]
fn paths_with_spaces_and_non_utf8_bytes_are_read_and_named() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in put");
    fs::create_dir(&inputs).unwrap();
    let good = inputs.join(OsStr::from_bytes(b"my mesh \xff.obj"));
    let bad = inputs.join(OsStr::from_bytes(b"bad \xfe name.obj"));
    fs::write(&good, TETRA).unwrap();
    fs::write(&bad, "v 0 0 0\nf 1 2 3\n").unwrap();
    let out = dir.path().join("out dir");
    let o = bin()
        .args(["-i", inputs.to_str().unwrap(), "--depth", "4", "-o"])
        .arg(&out)
        .args(["--progress", "quiet"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    // Ids and sources are the names with invalid bytes replaced by U+FFFD.
    let done = shapes(&out);
    assert_eq!(done.keys().collect::<Vec<_>>(), ["my mesh \u{FFFD}.obj"]);
    assert_eq!(
        done["my mesh \u{FFFD}.obj"].source,
        good.to_string_lossy().as_ref()
    );
    let fails = failures(&out);
    let (stage, err) = &fails["bad \u{FFFD} name.obj"];
    assert_eq!(stage, "load");
    assert_eq!(
        err,
        &format!(
            "{}: face 1 (line 2) refers to vertex 2 but the file has 1 vertices",
            bad.to_string_lossy()
        )
    );
}

#[test]
fn a_folder_without_meshes_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("nothing here");
    fs::create_dir(&empty).unwrap();
    fs::write(empty.join("README.txt"), "no meshes").unwrap();
    fs::write(dir.path().join("good.obj"), TETRA).unwrap();
    let out = dir.path().join("out");
    for inputs in [vec![&empty], vec![&dir.path().join("good.obj"), &empty]] {
        let mut c = bin();
        for i in inputs {
            c.arg("-i").arg(i);
        }
        let o = c.arg("-o").arg(&out).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!(
                "input {}: no .obj, .gltf, .glb or .ply file found",
                empty.display()
            )),
            "{err}"
        );
        assert!(!out.join("points").exists(), "nothing is written");
    }
}

/// A small tmpfs mounted for the test, unmounted on drop.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Option<Tmpfs> {
        fs::create_dir_all(dir).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| Tmpfs(dir.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// What a failed write must leave: no completion, no manifest, no temporary file and no
/// points shard without its shapes file; every shapes file that is there reads back.
fn assert_nothing_looks_complete(out: &Path) {
    assert!(!out.join("completions/00000").exists());
    assert!(!out.join("manifest.json").exists());
    for d in ["points", "shapes", "failures", "stats", "completions"] {
        for e in fs::read_dir(out.join(d)).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.ends_with(".tmp"), "{d}/{name} is left behind");
            if d == "points" {
                assert!(
                    out.join("shapes").join(&name).exists(),
                    "points/{name} has no shapes file"
                );
            }
            if d == "shapes" {
                read::read_shapes(&out.join(d).join(&name)).unwrap();
            }
        }
    }
}

fn full_disk_args(out: &Path) -> Vec<String> {
    let spot = common::fixture("classic/spot_triangulated.obj");
    vec![
        "-i".into(),
        spot.to_string_lossy().into_owned(),
        "--depth".into(),
        "8".into(),
        "--orient".into(),
        "none".into(),
        "-o".into(),
        out.to_string_lossy().into_owned(),
        "--progress".into(),
        "quiet".into(),
    ]
}

#[test]
fn a_full_disk_is_a_clear_error_and_leaves_no_shard_that_looks_complete() {
    let dir = tempfile::tempdir().unwrap();
    // 1. A real full file system, when this process may mount one (root in a container).
    let mnt = dir.path().join("mnt");
    match Tmpfs::mount(&mnt, "256k") {
        Some(_fs) => {
            let out = mnt.join("out");
            let o = common::output_within(bin().args(full_disk_args(&out)), LIMIT);
            assert_eq!(o.status.code(), Some(2), "{}", text(&o));
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(
                err.contains("writing the dataset failed")
                    && err.contains("No space left on device")
                    && err.contains(&out.join("points").display().to_string()),
                "{err}"
            );
            // The cause as the system says it, once, not behind Parquet's `External:`.
            assert!(!err.contains("External:"), "{err}");
            assert_eq!(err.matches("No space left on device").count(), 1, "{err}");
            assert_nothing_looks_complete(&out);
        }
        None => eprintln!("SKIPPED the tmpfs case: mount is not permitted here"),
    }
    // 2. A file-size limit (RLIMIT_FSIZE): works for any user. No `trap '' XFSZ`: the
    // binary ignores SIGXFSZ itself, so the write fails with EFBIG instead of the signal
    // killing the process (exit 153, no message, the lock and a temporary file left).
    let out = dir.path().join("limited");
    let cmd = "ulimit -f 256; exec \"$0\" \"$@\"; echo exec failed >&2; exit 99";
    let o = common::output_within(
        Command::new("sh")
            .args(["-c", cmd, env!("CARGO_BIN_EXE_gen-dataset")])
            .args(full_disk_args(&out)),
        LIMIT,
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("writing the dataset failed")
            && err.contains("File too large")
            && err.contains(&out.join("points").display().to_string()),
        "{err}"
    );
    assert_nothing_looks_complete(&out);
    assert!(
        fs::read_dir(out.join("locks")).unwrap().next().is_none(),
        "the lock is released"
    );
    // With room again, a rerun completes.
    let o = bin().args(full_disk_args(&out)).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(shapes(&out).len(), 1);
}

/// 35 small shapes for runs with many shards: the topology fixtures, seven copies each.
fn many_shapes(dir: &Path) -> PathBuf {
    let inputs = dir.join("many");
    fs::create_dir_all(&inputs).unwrap();
    for e in fs::read_dir(common::fixture("topology")).unwrap() {
        let p = e.unwrap().path();
        let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
        for k in 0..7 {
            fs::copy(&p, inputs.join(format!("{stem}_{k}.obj"))).unwrap();
        }
    }
    inputs
}

const LIMIT: std::time::Duration = std::time::Duration::from_secs(120);

/// Plans `inputs` for 2 ranks into `out` and runs rank 1 on 2 threads with 200 KB shards
/// (a dozen shard pairs), within [`LIMIT`]; `wrap` runs the binary under `sh -c`.
fn rank_1_of_2(inputs: &Path, out: &Path, wrap: Option<&str>) -> Output {
    let o = bin()
        .args(["plan", "-i", inputs.to_str().unwrap(), "--depth", "7"])
        .args(["--world", "2", "-o", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let args = [
        "run",
        "-o",
        out.to_str().unwrap(),
        "--rank",
        "1",
        "--threads",
        "2",
        "--shard-size",
        "200KB",
        "--progress",
        "quiet",
    ];
    let mut cmd = match wrap {
        Some(script) => {
            let mut c = Command::new("sh");
            c.args(["-c", script, env!("CARGO_BIN_EXE_gen-dataset")]);
            c
        }
        None => bin(),
    };
    common::output_within(cmd.args(args), LIMIT)
}

/// What a rank that failed to write must leave: exit 2 with the cause and the file, the
/// lock released, no temporary file, no uncommitted points shard, readable shapes files,
/// and a status that does not say running.
fn assert_failed_cleanly(out: &Path, o: &Output, cause: &str) {
    assert_eq!(o.status.code(), Some(2), "{}", text(o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("writing the dataset failed")
            && err.contains(cause)
            && err.contains(&out.display().to_string()),
        "{err}"
    );
    assert_eq!(
        err.matches(cause).count(),
        1,
        "the cause is said once: {err}"
    );
    assert!(!err.contains("External:"), "{err}");
    assert!(
        fs::read_dir(out.join("locks")).unwrap().next().is_none(),
        "the lock is released"
    );
    for d in ["points", "shapes", "failures", "stats", "completions"] {
        for e in fs::read_dir(out.join(d)).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.ends_with(".tmp"), "{d}/{name} is left behind");
            if d == "points" {
                assert!(out.join("shapes").join(&name).exists(), "points/{name}");
            } else if d == "shapes" {
                read::read_shapes(&out.join(d).join(&name)).unwrap();
            }
        }
    }
    assert!(!out.join("completions/00001").exists());
    let st = bin()
        .args(["status", out.to_str().unwrap()])
        .output()
        .unwrap();
    let st = String::from_utf8_lossy(&st.stdout).into_owned();
    assert!(st.contains("0 running"), "{st}");
}

/// Issue 22, case 1: a write that fails while every token is out (the feeder waiting for
/// one) used to hang the rank forever, its lock's heartbeat going on. Now: exit 2, at any
/// point of the run (tmpfs sizes that fill up in the first, a middle and a late shard).
#[test]
fn full_disk_in_a_rank_of_many_shapes_exits_2_instead_of_hanging() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = many_shapes(dir.path());
    let mnt = dir.path().join("mnt");
    for size in ["300k", "550k", "800k", "1100k"] {
        let Some(fs) = Tmpfs::mount(&mnt, size) else {
            eprintln!("SKIPPED the tmpfs cases: mount is not permitted here");
            break;
        };
        let out = mnt.join("out");
        let o = rank_1_of_2(&inputs, &out, None);
        assert_failed_cleanly(&out, &o, "No space left on device");
        let committed = common::shard_files(&out, "shapes").len();
        // With room again, the rerun resumes and completes.
        let grown = Command::new("mount")
            .args(["-o", "remount,size=64m"])
            .arg(&mnt)
            .status()
            .unwrap();
        assert!(grown.success());
        let o = rank_1_of_2(&inputs, &out, None);
        assert_eq!(o.status.code(), Some(0), "{size}: {}", text(&o));
        assert!(out.join("completions/00001").is_file());
        assert!(common::shard_files(&out, "shapes").len() > committed);
        drop(fs);
    }
    // A file-size limit (RLIMIT_FSIZE) below one shard's size, with SIGXFSZ at its default
    // (kill the process) in the shell: the binary ignores it, so writes fail with EFBIG.
    let out = dir.path().join("limited");
    let o = rank_1_of_2(
        &inputs,
        &out,
        Some("trap - XFSZ; ulimit -f 200; exec \"$0\" \"$@\"; exit 99"),
    );
    assert_failed_cleanly(&out, &o, "File too large");
    // Without the limit, the rerun completes the rank.
    let o = rank_1_of_2(&inputs, &out, None);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(out.join("completions/00001").is_file());
}

/// Peak resident set of a running child, from /proc (VmHWM only grows, so the last value
/// read before the child exits is a lower bound of its peak, within the polling interval).
fn wait_with_peak_rss(child: &mut std::process::Child) -> (std::process::ExitStatus, u64) {
    let status_file = format!("/proc/{}/status", child.id());
    let mut peak_kib = 0u64;
    loop {
        if let Ok(s) = fs::read_to_string(&status_file)
            && let Some(l) = s.lines().find(|l| l.starts_with("VmHWM:"))
        {
            let kib: u64 = l.split_whitespace().nth(1).unwrap().parse().unwrap();
            peak_kib = peak_kib.max(kib);
        }
        if let Some(st) = child.try_wait().unwrap() {
            return (st, peak_kib);
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// Writes a binary PLY height field of `n` x `n` quads (`2 n^2` tiny triangles).
fn write_grid_ply(path: &Path, n: u32) {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(fs::File::create(path).unwrap());
    let verts = (n + 1) * (n + 1);
    write!(
        f,
        "ply\nformat binary_little_endian 1.0\nelement vertex {verts}\nproperty float x\n\
         property float y\nproperty float z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        2 * n * n
    )
    .unwrap();
    for i in 0..=n {
        for j in 0..=n {
            let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
            let z = 0.1 * (6.0 * x).sin() * (5.0 * y).cos();
            for c in [x, y, z] {
                f.write_all(&c.to_le_bytes()).unwrap();
            }
        }
    }
    for i in 0..n {
        for j in 0..n {
            let v = |a: u32, b: u32| (a * (n + 1) + b) as i32;
            let (a, b, c, d) = (v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1));
            for t in [[a, b, c], [a, c, d]] {
                f.write_all(&[3]).unwrap();
                for x in t {
                    f.write_all(&x.to_le_bytes()).unwrap();
                }
            }
        }
    }
    f.flush().unwrap();
}

#[test]
fn ten_million_tiny_faces_complete_in_bounded_memory() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("grid.ply");
    let n = 2237; // 2 * 2237^2 = 10,008,338 faces
    write_grid_ply(&ply, n);
    let file_mib = fs::metadata(&ply).unwrap().len() >> 20;
    let out = dir.path().join("out");
    let mut child = bin()
        .args([
            "-i",
            ply.to_str().unwrap(),
            "--depth",
            "6",
            "--orient",
            "none",
        ])
        .args([
            "--threads",
            "2",
            "-o",
            out.to_str().unwrap(),
            "--progress",
            "quiet",
        ])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let (status, peak_kib) = wait_with_peak_rss(&mut child);
    assert!(status.success());
    let row = &shapes(&out)["grid.ply"];
    assert_eq!(row.faces_in, 2 * (n as u64) * (n as u64));
    // Bounded: the whole mesh is in memory once in a few forms (f32 and f64 positions,
    // indices, pseudo-normals, triangle lists of the cells), about 250 bytes per face here;
    // 600 bytes per face would mean a copy per stage is kept or something grows per cell.
    let per_face = peak_kib as f64 * 1024.0 / row.faces_in as f64;
    eprintln!(
        "10M faces: file {file_mib} MiB, peak RSS {} MiB, {per_face:.0} B/face",
        peak_kib >> 10
    );
    assert!(peak_kib > 0, "no RSS was read");
    assert!(
        per_face < 600.0,
        "peak RSS {} MiB ({per_face:.0} B/face)",
        peak_kib >> 10
    );
}
