//! Issue 22, case 6: `gen-dataset status OUT | true` exited 101 with a broken-pipe panic.
//! Every verb that prints now exits quietly, with its usual exit code, when its stdout is a
//! pipe whose reader has already gone; a run whose stdout and stderr are both closed pipes
//! still completes its dataset.

use crate::common;

use common::bin;
use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

/// Runs the binary with `args`, its stdout a pipe whose reader is closed before it starts
/// (and its stderr too when `close_stderr`), within two minutes.
fn with_closed_pipe(args: &[&str], close_stderr: bool) -> Output {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut cmd = bin();
    cmd.args(args).stdout(writer.try_clone().unwrap());
    if close_stderr {
        cmd.stderr(writer);
    } else {
        drop(writer);
        cmd.stderr(Stdio::piped());
    }
    let mut child = cmd.spawn().unwrap();
    drop(cmd); // the parent's copies of the write ends
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(120) {
            child.kill().unwrap();
            panic!("{args:?} hangs on a closed pipe");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

fn assert_quiet(args: &[&str], o: &Output, code: i32) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{args:?}: {err}"
    );
    assert_ne!(o.status.code(), Some(101), "{args:?}: {err}");
    assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A demo dataset at depth 5 (made once per test binary) and one of its shape ids.
fn dataset() -> &'static (std::path::PathBuf, String) {
    static DS: std::sync::OnceLock<(std::path::PathBuf, String)> = std::sync::OnceLock::new();
    DS.get_or_init(|| {
        let ds = Path::new(env!("CARGO_TARGET_TMPDIR")).join("broken-pipe-ds");
        let _ = std::fs::remove_dir_all(&ds);
        let o = bin()
            .args(["--depth", "5", "-o", s(&ds), "--progress", "quiet"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", common::text(&o));
        let id = common::shape_rows(&ds)[0].shape_id.clone();
        (ds, id)
    })
}

/// Each `args` (with `{ds}`, `{id}` and `{tmp}` replaced) exits quietly with `code`.
fn quiet(cases: &[&[&str]], code: i32) {
    let (ds, id) = dataset();
    let tmp = tempfile::tempdir().unwrap();
    for case in cases {
        let args: Vec<String> = case
            .iter()
            .map(|a| {
                a.replace("{ds}", s(ds))
                    .replace("{id}", id)
                    .replace("{tmp}", s(tmp.path()))
            })
            .collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = with_closed_pipe(&args, false);
        assert_quiet(&args, &o, code);
    }
}

#[test]
fn generate_with_stdout_and_stderr_closed_completes_its_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    let args = ["--depth", "5", "-o", s(&ds), "--progress", "log"];
    let o = with_closed_pipe(&args, true);
    assert_eq!(o.status.code(), Some(0), "{:?}", o.status);
    let c = bin().args(["check", s(&ds)]).output().unwrap();
    assert!(c.status.success(), "{}", common::text(&c));
    quiet(
        &[&["--depth", "5", "-o", "{tmp}/again", "--progress", "log"]],
        0,
    );
}

#[test]
fn run_on_a_closed_pipe() {
    quiet(
        &[&["run", "--depth", "5", "-o", "{tmp}/ds", "--progress", "log"]],
        0,
    );
}

#[test]
fn plan_on_a_closed_pipe() {
    quiet(
        &[&["plan", "--depth", "5", "--world", "2", "-o", "{tmp}/p"]],
        0,
    );
}

#[test]
fn status_on_a_closed_pipe() {
    quiet(
        &[
            &["status", "{ds}"],
            &["status", "{ds}", "--json"],
            &["status", "{ds}", "--incomplete"],
        ],
        0,
    );
    // An error is still said on stderr, with exit 2.
    let args = ["status", "/no/such/dataset"];
    let o = with_closed_pipe(&args, false);
    assert_quiet(&args, &o, 2);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no such dataset folder"));
}

#[test]
fn finalize_on_a_closed_pipe() {
    quiet(&[&["finalize", "{ds}"]], 0);
}

#[test]
fn check_on_a_closed_pipe() {
    quiet(&[&["check", "{ds}"], &["check", "{ds}", "--json"]], 0);
}

#[test]
fn mesh_on_a_closed_pipe() {
    quiet(
        &[&[
            "mesh",
            "{ds}",
            "--shape",
            "{id}",
            "-o",
            "{tmp}/m.obj",
            "--stats",
        ]],
        0,
    );
}

#[test]
fn eval_on_a_closed_pipe() {
    quiet(
        &[&["eval", "{ds}", "--shape", "{id}", "--samples", "2000"]],
        0,
    );
}

#[test]
fn preview_on_a_closed_pipe() {
    quiet(
        &[&[
            "preview",
            "{ds}",
            "--shape",
            "{id}",
            "-o",
            "{tmp}/pics",
            "--size",
            "32",
        ]],
        0,
    );
}

#[test]
fn help_and_version_on_a_closed_pipe() {
    quiet(&[&["--help"], &["status", "--help"], &["--version"]], 0);
}
